"""Nonlinear time simulation of Khan & Chen eq. 2 / eq. 3 with the exact switching torques.

``J q'' + μ J q' + (K_o + G_o) q = T_c(q, q') + T_k(q) + u(t)``. Both switches are
discontinuous: the stance switch ``c(q_i')`` of the contact torque and the knee relay ``s(x)``
(``x = q1 - q2``, ``q4 - q3``). The integrator (``scipy.integrate.solve_ivp``) never steps across
a switch: each mode is smooth, and terminal events stop the integration on every switching
surface, where the new mode is chosen by the direction of the flow. Where the flows on both sides
push into the surface the motion slides along it (Filippov): the switched torque is replaced by
the fraction of it that keeps the state on the surface (``c ∈ [0,1]``, or a knee held straight by
a fraction of ``F_n``), until that fraction leaves ``[0, 1]``.

``knee`` options: ``"off"`` leaves ``T_k`` out (as the describing-function model does);
``"restoring"`` (physical knee cap) opposes hyperextension with a *joint* torque ``F_n`` once
``q1 >= q2`` — ``-F_n`` on the shank and ``+F_n`` on the thigh, since ``q`` are absolute angles;
``"restoring-shank"`` puts ``-F_n`` on the shank entry only (eq. 3's layout with the sign
flipped); ``"printed"`` is eq. 3 as printed (``+F_n`` on the shank, which drives the knee further
into hyperextension). Eq. 3's torques on a single absolute angle are not conservative, so the
shank-only forms pump energy into the gait; see ``docs/khan_chen.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError, SolverError
from .models import contact_coordinates, contact_torque, knee_angles, linear_matrices
from .natural_oscillation import natural_oscillation
from .params import FourLinkParams, Params

KNEE_MODES = {"off": (0.0, False), "restoring": (-1.0, True), "restoring-shank": (-1.0, False),
              "printed": (+1.0, False)}
"""``knee`` option -> (sign of ``F_n``, applied as a joint torque on shank *and* thigh)."""
_SHANK_THIGH = ((0, 1), (3, 2))
_EMPTY = np.zeros(0)


@dataclass(frozen=True)
class SimulationResult:
    t: np.ndarray
    q: np.ndarray
    """``(n, len(t))`` on a uniform time grid."""
    qdot: np.ndarray
    status: str
    """``"completed"`` or ``"diverged"`` (a link passed ``q_limit``; the small-angle model is void)."""
    t_end: float
    knee: str
    n_switches: int
    n_slides: int
    events: list = field(default_factory=list)
    """``(t, kind, index, what)`` for every switch: kind ``"stance"``/``"knee"``."""


MAX_DURATION = 600.0
"""Longest simulation accepted (s): 300 000 samples at 500 Hz, about 20 MB of output, and with
the knee cap hundreds of switches per second to locate; ten minutes of simulated gait is far
beyond what the small-angle model of Khan & Chen, eqs. (2)–(3), is meant to describe."""
SWITCHES_PER_SECOND = 200
"""Chattering guard: more switches than ``20000 + 200 * duration`` stop the run (the knee-cap
gaits switch about 85 times per simulated second)."""


class _Modes:
    """Discrete state: per switch, side ``+1``/``-1`` or ``0`` (sliding on the surface)."""

    def __init__(self, stance_side, knee_side):
        self.stance = list(stance_side)  # +1: q' > 0 (swing, c = 0); -1: stance, c = 1
        self.knee = list(knee_side)  # +1: x > 0 (relay on); -1: relay off

    def with_side(self, kind: str, k: int, side: int) -> "_Modes":
        """A copy with switch ``(kind, k)`` set to ``side``."""
        stance, kn = list(self.stance), list(self.knee)
        (stance if kind == "stance" else kn)[k] = side
        return _Modes(stance, kn)


class _System:
    """Eq. 2/3 in first-order form for one knee option: ``accel(t, q, q', modes)``.

    ``contacts`` are the ``(i, j)`` coordinate pairs of the stance switches, ``knees`` the
    ``(shank, thigh)`` pairs of the knee relays (empty unless the knee torque is on).
    """

    def __init__(self, p: Params, knee: str, u: Callable | None):
        J, K, G = linear_matrices(p)
        self.p, self.u, self.J = p, u, J
        self.Jinv = np.linalg.inv(J)
        self.KG = K + G
        self.n = J.shape[0]
        self.contacts = contact_coordinates(p)
        self.ksign, self.joint = KNEE_MODES[knee]
        four = isinstance(p, FourLinkParams)
        self.knees = _SHANK_THIGH if (four and self.ksign != 0.0) else ()
        self.F_n = p.F_n if isinstance(p, FourLinkParams) else 0.0  # the two-link model has no knee
        # fast path (no sliding switch): q'' = A [q; q'] + J⁻¹ (T_c + T_k + u), scalars for the torques
        self.A = self.Jinv @ np.hstack([-self.KG, -p.mu * J])
        self.two = not isinstance(p, FourLinkParams)
        self.knee_acc = np.array([self._knee_vector(i, j) for i, j in self.knees]).reshape(len(self.knees), self.n)
        if len(self.knees):
            self.knee_acc = self.knee_acc @ self.Jinv.T

    def _knee_vector(self, i: int, j: int) -> np.ndarray:
        """The relay torque of one knee when on: ``±F_n`` on the shank (and ``∓F_n`` on the thigh)."""
        b = np.zeros(self.n)
        b[i] = self.ksign * self.F_n
        if self.joint:
            b[j] = -self.ksign * self.F_n
        return b

    def base_forces(self, t, q, qd, modes):
        """Forces with every *non-sliding* switch at its mode value; sliding switches at 0."""
        p = self.p
        c = [1.0 if s < 0 else 0.0 for s in modes.stance]
        f = -p.mu * self.J @ qd - self.KG @ q + contact_torque(p, q, qd, stance=c)
        for k, (i, j) in enumerate(self.knees):
            if modes.knee[k] > 0:
                f = f + self._knee_vector(i, j)
        if self.u is not None:
            f = f + self.u(t)
        return f

    def sliding_columns(self, q, modes):
        """Constraint rows A (q'' · a = 0) and torque columns B of the sliding switches."""
        A, B, which = [], [], []
        for k, (i, _) in enumerate(self.contacts):
            if modes.stance[k] == 0:
                a = np.zeros(self.n)
                a[i] = 1.0
                only_k = [1.0 if kk == k else 0.0 for kk in range(len(self.contacts))]
                A.append(a)
                B.append(contact_torque(self.p, q, np.zeros(self.n), stance=only_k))
                which.append(("stance", k))
        for k, (i, j) in enumerate(self.knees):
            if modes.knee[k] == 0:
                a = np.zeros(self.n)
                a[i], a[j] = 1.0, -1.0
                A.append(a)
                B.append(self._knee_vector(i, j))
                which.append(("knee", k))
        return np.array(A), np.array(B).T, which

    def accel(self, t, q, qd, modes):
        """``(q'', theta, which)``: theta are the Filippov fractions of the sliding switches ``which``."""
        if 0 in modes.stance or 0 in modes.knee:
            Jinv = self.Jinv
            f = self.base_forces(t, q, qd, modes)
            Aq, B, which = self.sliding_columns(q, modes)
            theta = np.linalg.solve(Aq @ Jinv @ B, -Aq @ Jinv @ f)
            return Jinv @ (f + B @ theta), theta, which
        return self._smooth_accel(t, q, qd, modes), _EMPTY, []

    def _smooth_accel(self, t, q, qd, modes):
        """The fast right-hand side with scalar contact torques (no switch sliding)."""
        p, Jinv = self.p, self.Jinv
        length, gam, epsl = p.l, p.gamma, p.eps * p.l
        qdd = self.A @ np.concatenate([q, qd])
        for k, (i, j) in enumerate(self.contacts):
            if modes.stance[k] < 0:
                qi = q[i]
                if self.two:
                    h = length * (1.0 - math.cos(qi))
                else:
                    h = length - 0.5 * length * (math.cos(qi) + math.cos(q[j]))
                if h < epsl:
                    qdd = qdd + Jinv[:, i] * (length * math.sin(qi) * gam * (epsl - h))
        for k in range(len(self.knees)):
            if modes.knee[k] > 0:
                qdd = qdd + self.knee_acc[k]
        if self.u is not None:
            qdd = qdd + Jinv @ self.u(t)
        return qdd


def _system(p: Params, knee: str, u: Callable | None) -> _System:
    return _System(p, knee, u)


def _side_flow(sys_: _System, t, q, qd, modes, kind, k, side):
    """Acceleration on ``side`` of switch ``(kind, k)``."""
    return sys_.accel(t, q, qd, modes.with_side(kind, k, side))[0]


def _check_inputs(knee: str, duration: float) -> None:
    if knee not in KNEE_MODES:
        raise InputError(f"unknown knee option {knee!r} (choose {', '.join(KNEE_MODES)})")
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if duration > MAX_DURATION:
        raise InputError(f"duration {duration:g} s is above the limit of {MAX_DURATION:g} s "
                         "(the output and the integration time grow with it; see docs/khan_chen.md)")


def _initial_state(p: Params, n: int, q0, qdot0) -> np.ndarray:
    """``[q; q']`` at t = 0; by default on the natural oscillation ``q = z sin ω_n t``."""
    if q0 is None or qdot0 is None:
        nat = natural_oscillation(p)
        q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
        qdot0 = nat.omega_n * nat.z if qdot0 is None else np.asarray(qdot0, float)
    y = np.concatenate([np.asarray(q0, float).ravel(), np.asarray(qdot0, float).ravel()])
    if y.shape != (2 * n,) or not np.all(np.isfinite(y)):
        raise InputError(f"initial state must be {2 * n} finite numbers")
    return y


def _initial_modes(sys_: _System, y: np.ndarray) -> _Modes:
    n = sys_.n

    def side(v, ahead):
        return 1 if (v > 0 or (v == 0 and ahead > 0)) else -1

    return _Modes(
        [side(y[n + i], 0.0) for i, _ in sys_.contacts],
        [side(knee_angles(y[:n])[k], y[n + i] - y[n + j]) for k, (i, j) in enumerate(sys_.knees)],
    )


def _terminal(fn, direction):
    fn.terminal, fn.direction = True, direction
    return fn


def _segment_events(sys_: _System, m: _Modes, t: float, y: np.ndarray, q_limit: float):
    """The terminal events of one smooth segment and their tags ``(kind, k, what)``."""
    n = sys_.n
    evs, tags = [], []
    for k, (i, _) in enumerate(sys_.contacts):
        if m.stance[k] != 0:
            evs.append(_terminal(lambda tt, yy, i=i: yy[n + i], -m.stance[k]))
            tags.append(("stance", k, "cross"))
    for k, (i, j) in enumerate(sys_.knees):
        if m.knee[k] != 0:
            evs.append(_terminal(lambda tt, yy, i=i, j=j: yy[i] - yy[j], -m.knee[k]))
            tags.append(("knee", k, "cross"))
    _, _, which = sys_.accel(t, y[:n], y[n:], m)
    for s, (kind, k) in enumerate(which):
        for bound, direction in ((0.0, -1), (1.0, +1)):
            evs.append(_terminal(lambda tt, yy, s=s, bound=bound: sys_.accel(tt, yy[:n], yy[n:], m)[1][s] - bound,
                                 direction))
            tags.append((kind, k, "leave-" + ("off" if bound == 0.0 else "on")))
    evs.append(_terminal(lambda tt, yy: q_limit - np.max(np.abs(yy[:n])), -1))
    tags.append(("limit", -1, "diverged"))
    return evs, tags


def _crossing_side(sys_: _System, t, q, qd, modes, kind, k, v_tol) -> int:
    """The side the flow enters at a crossing of switch ``(kind, k)``; 0 if both sides push in."""
    i, j = (sys_.contacts[k][0], None) if kind == "stance" else sys_.knees[k]
    if kind == "knee" and abs(qd[i] - qd[j]) > v_tol:
        return 1 if qd[i] - qd[j] > 0 else -1
    rate = (lambda a: a[i]) if kind == "stance" else (lambda a: a[i] - a[j])
    plus = rate(_side_flow(sys_, t, q, qd, modes, kind, k, +1))
    minus = rate(_side_flow(sys_, t, q, qd, modes, kind, k, -1))
    if plus >= 0 and minus > 0:
        return 1
    if minus <= 0 and plus < 0:
        return -1
    if minus > 0 >= plus:
        return 0
    return -getattr(modes, kind)[k]  # repulsive surface: keep moving the way we came


def _switch(sys_: _System, t, y, modes, tag, v_tol):
    """New modes (and the state, projected onto a surface it slides on) after event ``tag``."""
    kind, k, what = tag
    n = sys_.n
    if what != "cross":  # leave a sliding motion: fraction reached 0 (off side) or 1 (on side)
        if kind == "stance":  # c = 1 is the q' < 0 side
            return modes.with_side(kind, k, +1 if what == "leave-off" else -1), y, False
        return modes.with_side(kind, k, -1 if what == "leave-off" else +1), y, False
    q, qd = y[:n], y[n:]
    new = _crossing_side(sys_, t, q, qd, modes, kind, k, v_tol)
    if new == 0:
        y = y.copy()
        if kind == "knee":  # project onto the surface (removes a velocity < v_tol)
            i, j = sys_.knees[k]
            y[n + i] = y[n + j] = 0.5 * (qd[i] + qd[j])
        else:
            y[n + sys_.contacts[k][0]] = 0.0
    return modes.with_side(kind, k, new), y, new == 0


def _integrate_segment(sys_, m, t, y, duration, grid, evs, rtol, atol):
    n = sys_.n

    def rhs(tt, yy):
        return np.concatenate([yy[n:], sys_.accel(tt, yy[:n], yy[n:], m)[0]])

    t_eval = grid[grid <= duration] if t == 0.0 else grid[(grid > t) & (grid <= duration)]
    # a segment starts on a switching surface: a small first step keeps the solver from
    # jumping over a short excursion (a knee bounce lasts milliseconds) and mistaking the
    # return for a crossing at the start
    sol = solve_ivp(rhs, (t, duration), y, method="DOP853", t_eval=t_eval, events=evs, rtol=rtol, atol=atol,
                    first_step=None if t == 0.0 else min(1e-6, duration - t))
    if sol.status == -1:
        raise SolverError(f"{sys_.p.name}: integration failed at t={t:.4g} s", status=sol.message)
    return sol


def _samples(ts, ys, y, n):
    tt = np.concatenate(ts) if ts else np.array([0.0])
    yy = np.concatenate(ys, axis=1) if ys else y[:, None]
    keep = np.concatenate([[True], np.diff(tt) > 0])
    return tt[keep], yy[:, keep]


def simulate(
    p: Params,
    duration: float = 10.0,
    q0=None,
    qdot0=None,
    knee: str = "off",
    u: Callable | None = None,
    sample_rate: float = 500.0,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    q_limit: float = np.pi / 2,
    max_events: int | None = None,
    v_tol: float = 1e-6,
) -> SimulationResult:
    """Integrate Khan & Chen eq. 2/3 from ``(q0, qdot0)`` (``(n,)`` each; default: on the
    natural oscillation, ``q = z sin ω_n t``), one smooth segment between switches at a time.

    ``duration`` is at most :data:`MAX_DURATION`; ``max_events`` (default ``20000 + 200 *
    duration``) stops a chattering run.

    >>> from gaitforge.oscillation.params import TwoLinkParams
    >>> r = simulate(TwoLinkParams(mu=0.0), duration=1.0)
    >>> r.status, r.q.shape[0]
    ('completed', 2)
    """
    _check_inputs(knee, duration)
    max_events = int(20000 + SWITCHES_PER_SECOND * duration) if max_events is None else max_events
    sys_ = _system(p, knee, u)
    n = sys_.n
    y = _initial_state(p, n, q0, qdot0)
    modes = _initial_modes(sys_, y)
    grid = np.arange(0.0, duration + 0.5 / sample_rate, 1.0 / sample_rate)
    ts: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    events: list[tuple] = []  # (t, kind, k, what): every switch, in order
    t, status, n_slides = 0.0, "completed", 0
    while t < duration:
        if len(events) > max_events:
            raise SolverError(f"{p.name}: more than {max_events} switches (chattering?)", status="event limit")
        evs, tags = _segment_events(sys_, modes, t, y, q_limit)
        sol = _integrate_segment(sys_, modes, t, y, duration, grid, evs, rtol, atol)
        if np.size(sol.t):
            ts.append(np.asarray(sol.t))
            ys.append(np.asarray(sol.y).reshape(2 * n, -1))
        if sol.status == 0:
            break
        e = next(e for e in range(len(evs)) if sol.t_events[e].size)
        t, y = float(sol.t_events[e][0]), sol.y_events[e][0].copy()
        if tags[e][0] == "limit":
            status = "diverged"
            events.append((t, "limit", -1, "diverged"))
            break
        modes, y, slid = _switch(sys_, t, y, modes, tags[e], v_tol)
        n_slides += slid
        events.append((t, *tags[e]))
    tt, yy = _samples(ts, ys, y, n)
    return SimulationResult(tt, yy[:n], yy[n:], status, float(tt[-1]), knee,
                            len([e for e in events if e[3] == "cross"]), n_slides, events)


def dominant_frequency(t, x) -> float:
    """Angular frequency of the largest FFT peak of ``x(t)`` (uniform ``t``), Hann window,
    refined by parabolic interpolation of the log spectrum."""
    t = np.asarray(t, float)
    x = np.asarray(x, float) - np.mean(x)
    if len(t) < 8:
        raise InputError("need at least 8 samples for a spectrum")
    dt = float(np.mean(np.diff(t)))
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = 2 * np.pi * np.fft.rfftfreq(len(x), dt)
    k = int(np.argmax(spec[1:])) + 1
    if 1 <= k < len(spec) - 1 and np.all(spec[k - 1 : k + 2] > 0):
        a, b, c = np.log(spec[k - 1 : k + 2])
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        return float(freqs[k] + shift * (freqs[1] - freqs[0]))
    return float(freqs[k])


def summarize(res: SimulationResult, omega_n: float | None = None) -> dict:
    """Numbers a report needs: dominant frequency, amplitudes, knee hyperextension, switches."""
    out: dict[str, Any] = {"status": res.status, "t_end": res.t_end, "knee": res.knee,
                           "switches": res.n_switches, "slides": res.n_slides}
    if res.t.size >= 16:
        out["omega_dominant"] = dominant_frequency(res.t, res.q[0])
    half = res.t >= res.t[-1] / 2
    first = res.q[:, ~half] if (~half).any() else res.q
    out["amplitude_first_half"] = np.max(np.abs(first), axis=1)
    out["amplitude_second_half"] = np.max(np.abs(res.q[:, half]), axis=1)
    if res.q.shape[0] == 4:
        x = knee_angles(res.q)
        out["max_hyperextension"] = float(np.max(x))
    if omega_n is not None and "omega_dominant" in out:
        out["omega_n"] = omega_n
        out["relative_frequency_error"] = out["omega_dominant"] / omega_n - 1.0
    return out
