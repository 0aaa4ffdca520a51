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

from dataclasses import dataclass, field
from typing import Callable

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError, SolverError
from .models import contact_coordinates, contact_torque, knee_angles, linear_matrices
from .natural_oscillation import natural_oscillation
from .params import FourLinkParams, Params

KNEE_MODES = {"off": (0.0, False), "restoring": (-1.0, True), "restoring-shank": (-1.0, False), "printed": (+1.0, False)}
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


class _Modes:
    """Discrete state: per switch, side ``+1``/``-1`` or ``0`` (sliding on the surface)."""

    def __init__(self, stance_side, knee_side):
        self.stance = list(stance_side)  # +1: q' > 0 (swing, c = 0); -1: stance, c = 1
        self.knee = list(knee_side)  # +1: x > 0 (relay on); -1: relay off


def _system(p: Params, knee: str, u: Callable | None):
    J, K, G = linear_matrices(p)
    Jinv = np.linalg.inv(J)
    KG = K + G
    n = J.shape[0]
    contacts = contact_coordinates(p)
    ksign, joint = KNEE_MODES[knee]
    knees = _SHANK_THIGH if (isinstance(p, FourLinkParams) and ksign != 0.0) else ()

    def base(t, q, qd, modes):
        """Forces with every *non-sliding* switch at its mode value; sliding switches at 0."""
        c = [1.0 if s < 0 else 0.0 for s in modes.stance]
        f = -p.mu * J @ qd - KG @ q + contact_torque(p, q, qd, stance=c)
        for k, (i, j) in enumerate(knees):
            if modes.knee[k] > 0:
                f[i] += ksign * p.F_n
                if joint:
                    f[j] -= ksign * p.F_n
        if u is not None:
            f = f + u(t)
        return f

    def sliding_columns(q, modes):
        """Constraint rows A (q'' · a = 0) and torque columns B of the sliding switches."""
        A, B, which = [], [], []
        for k, (i, j) in enumerate(contacts):
            if modes.stance[k] == 0:
                a = np.zeros(n)
                a[i] = 1.0
                b = contact_torque(p, q, np.zeros(n), stance=[1.0 if kk == k else 0.0 for kk in range(len(contacts))])
                A.append(a)
                B.append(b)
                which.append(("stance", k))
        for k, (i, j) in enumerate(knees):
            if modes.knee[k] == 0:
                a = np.zeros(n)
                a[i], a[j] = 1.0, -1.0
                b = np.zeros(n)
                b[i] = ksign * p.F_n
                if joint:
                    b[j] = -ksign * p.F_n
                A.append(a)
                B.append(b)
                which.append(("knee", k))
        return np.array(A), np.array(B).T, which

    # fast path (no sliding switch): q'' = A [q; q'] + J⁻¹ (T_c + T_k + u), scalars for the torques
    A = Jinv @ np.hstack([-KG, -p.mu * J])
    two = not isinstance(p, FourLinkParams)
    l, gam, epsl = p.l, p.gamma, p.eps * p.l
    knee_vec = np.zeros((len(knees), n))
    for k, (i, j) in enumerate(knees):
        knee_vec[k, i] = ksign * p.F_n
        if joint:
            knee_vec[k, j] = -ksign * p.F_n
    knee_acc = knee_vec @ Jinv.T if len(knees) else knee_vec

    def accel(t, q, qd, modes):
        if 0 in modes.stance or 0 in modes.knee:
            f = base(t, q, qd, modes)
            Aq, B, which = sliding_columns(q, modes)
            theta = np.linalg.solve(Aq @ Jinv @ B, -Aq @ Jinv @ f)
            return Jinv @ (f + B @ theta), theta, which
        qdd = A @ np.concatenate([q, qd])
        for k, (i, j) in enumerate(contacts):
            if modes.stance[k] < 0:
                qi = q[i]
                h = l * (1.0 - math.cos(qi)) if two else l - 0.5 * l * (math.cos(qi) + math.cos(q[j]))
                if h < epsl:
                    qdd = qdd + Jinv[:, i] * (l * math.sin(qi) * gam * (epsl - h))
        for k in range(len(knees)):
            if modes.knee[k] > 0:
                qdd = qdd + knee_acc[k]
        if u is not None:
            qdd = qdd + Jinv @ u(t)
        return qdd, _EMPTY, []

    return n, contacts, knees, accel


def _side_flow(accel, t, q, qd, modes, kind, k, side):
    """Acceleration of the switching function on ``side`` of switch ``(kind, k)``."""
    trial = _Modes(modes.stance, modes.knee)
    getattr(trial, kind)[k] = side
    qdd = accel(t, q, qd, trial)[0]
    return qdd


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
    max_events: int = 20000,
    v_tol: float = 1e-6,
) -> SimulationResult:
    """Integrate eq. 2/3 from ``(q0, qdot0)`` (default: on the natural oscillation, ``q = z sin ω_n t``).

    >>> from gaitforge.oscillation.params import TwoLinkParams
    >>> r = simulate(TwoLinkParams(mu=0.0), duration=1.0)
    >>> r.status, r.q.shape[0]
    ('completed', 2)
    """
    if knee not in KNEE_MODES:
        raise InputError(f"unknown knee option {knee!r} (choose {', '.join(KNEE_MODES)})")
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    n, contacts, knees, accel = _system(p, knee, u)
    if q0 is None or qdot0 is None:
        nat = natural_oscillation(p)
        q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
        qdot0 = nat.omega_n * nat.z if qdot0 is None else np.asarray(qdot0, float)
    y = np.concatenate([np.asarray(q0, float), np.asarray(qdot0, float)])
    if y.shape != (2 * n,) or not np.all(np.isfinite(y)):
        raise InputError(f"initial state must be {2 * n} finite numbers")

    def side(v, ahead):
        return 1 if (v > 0 or (v == 0 and ahead > 0)) else -1

    modes = _Modes(
        [side(y[n + i], 0.0) for i, _ in contacts],
        [side(knee_angles(y[:n])[k], y[n + i] - y[n + j]) for k, (i, j) in enumerate(knees)],
    )
    grid = np.arange(0.0, duration + 0.5 / sample_rate, 1.0 / sample_rate)
    ts, ys, events = [], [], []
    t = 0.0
    status = "completed"
    n_slides = 0

    while t < duration:
        if len(events) > max_events:
            raise SolverError(f"{p.name}: more than {max_events} switches (chattering?)", status="event limit")
        m = modes

        def rhs(tt, yy):
            return np.concatenate([yy[n:], accel(tt, yy[:n], yy[n:], m)[0]])

        evs, tags = [], []
        for k, (i, _) in enumerate(contacts):
            if m.stance[k] != 0:
                ev = (lambda tt, yy, i=i: yy[n + i])
                ev.terminal, ev.direction = True, -m.stance[k]
                evs.append(ev)
                tags.append(("stance", k, "cross"))
        for k, (i, j) in enumerate(knees):
            if m.knee[k] != 0:
                ev = (lambda tt, yy, i=i, j=j: yy[i] - yy[j])
                ev.terminal, ev.direction = True, -m.knee[k]
                evs.append(ev)
                tags.append(("knee", k, "cross"))
        _, _, which = accel(t, y[:n], y[n:], m)
        for s, (kind, k) in enumerate(which):
            for bound, direction in ((0.0, -1), (1.0, +1)):
                ev = (lambda tt, yy, s=s, bound=bound: accel(tt, yy[:n], yy[n:], m)[1][s] - bound)
                ev.terminal, ev.direction = True, direction
                evs.append(ev)
                tags.append((kind, k, "leave-" + ("off" if bound == 0.0 else "on")))
        lim = (lambda tt, yy: q_limit - np.max(np.abs(yy[:n])))
        lim.terminal, lim.direction = True, -1
        evs.append(lim)
        tags.append(("limit", -1, "diverged"))

        t_eval = grid[(grid > t) & (grid <= duration)]
        if t == 0.0:
            t_eval = grid[grid <= duration]
        # a segment starts on a switching surface: a small first step keeps the solver from
        # jumping over a short excursion (a knee bounce lasts milliseconds) and mistaking the
        # return for a crossing at the start
        sol = solve_ivp(rhs, (t, duration), y, method="DOP853", t_eval=t_eval, events=evs, rtol=rtol, atol=atol,
                        first_step=None if t == 0.0 else min(1e-6, duration - t))
        if sol.status == -1:
            raise SolverError(f"{p.name}: integration failed at t={t:.4g} s", status=sol.message)
        if np.size(sol.t):
            ts.append(np.asarray(sol.t))
            ys.append(np.asarray(sol.y).reshape(2 * n, -1))
        if sol.status == 0:
            break
        hit = [e for e in range(len(evs)) if sol.t_events[e].size]
        e = hit[0]
        t = float(sol.t_events[e][0])
        y = sol.y_events[e][0].copy()
        kind, k, what = tags[e]
        if kind == "limit":
            status = "diverged"
            events.append((t, "limit", -1, "diverged"))
            break
        q, qd = y[:n], y[n:]
        if what == "cross":
            # choose the side the flow enters; slide if both sides push into the surface
            i, j = (contacts[k][0], None) if kind == "stance" else knees[k]
            rate = (lambda a: a[i]) if kind == "stance" else (lambda a: a[i] - a[j])
            vel = 0.0 if kind == "stance" else qd[i] - qd[j]
            if kind == "knee" and abs(vel) > v_tol:
                new = 1 if vel > 0 else -1
            else:
                plus = rate(_side_flow(accel, t, q, qd, modes, kind, k, +1))
                minus = rate(_side_flow(accel, t, q, qd, modes, kind, k, -1))
                if plus >= 0 and minus > 0:
                    new = 1
                elif minus <= 0 and plus < 0:
                    new = -1
                elif minus > 0 >= plus:
                    new = 0
                else:  # repulsive surface: keep moving the way we came
                    new = -getattr(modes, kind)[k]
            if new == 0:
                n_slides += 1
                if kind == "knee":  # project onto the surface (removes a velocity < v_tol)
                    y[n + i] = y[n + j] = 0.5 * (qd[i] + qd[j])
                else:
                    y[n + i] = 0.0
            stance, kn = list(modes.stance), list(modes.knee)
            (stance if kind == "stance" else kn)[k] = new
            modes = _Modes(stance, kn)
        else:  # leave a sliding motion: fraction reached 0 (off side) or 1 (on side)
            stance, kn = list(modes.stance), list(modes.knee)
            if kind == "stance":  # c = 1 is the q' < 0 side
                stance[k] = +1 if what == "leave-off" else -1
            else:
                kn[k] = -1 if what == "leave-off" else +1
            modes = _Modes(stance, kn)
        events.append((t, kind, k, what))

    tt = np.concatenate(ts) if ts else np.array([0.0])
    yy = np.concatenate(ys, axis=1) if ys else y[:, None]
    keep = np.concatenate([[True], np.diff(tt) > 0])
    tt, yy = tt[keep], yy[:, keep]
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
    out = {"status": res.status, "t_end": res.t_end, "knee": res.knee, "switches": res.n_switches,
           "slides": res.n_slides}
    if res.t.size >= 16:
        out["omega_dominant"] = dominant_frequency(res.t, res.q[0])
    half = res.t >= res.t[-1] / 2
    out["amplitude_first_half"] = np.max(np.abs(res.q[:, ~half]), axis=1) if (~half).any() else np.max(np.abs(res.q), axis=1)
    out["amplitude_second_half"] = np.max(np.abs(res.q[:, half]), axis=1)
    if res.q.shape[0] == 4:
        x = knee_angles(res.q)
        out["max_hyperextension"] = float(np.max(x))
    if omega_n is not None and "omega_dominant" in out:
        out["omega_n"] = omega_n
        out["relative_frequency_error"] = out["omega_dominant"] / omega_n - 1.0
    return out
