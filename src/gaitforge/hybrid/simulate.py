"""Hybrid simulation: constrained dynamics between located events, impacts at touchdown.

A *phase* integrates the constrained equations of motion of Hardt et al. (eq. 7–10, the
Contact Algorithm: ``M qdd + h = S u + J_c^T f_c`` with the held points at rest) with SciPy's
``solve_ivp`` and stops at the first located event:

* ``touchdown`` — a named free point crosses the ground line (either way). It is *armed* only
  while the point is ``arm_distance`` ahead (along the ground, in +x) of every held point
  (disarmed again below half that), so the swing foot of a straight-legged walker passing the
  stance foot is not a heel strike. Such a foot moves *below* the ground line during most of
  its swing (the lower arc of its circle about the hip); that foot scuffing is ignored, as in
  Garcia et al. (1998), "The simplest walking model", and Goswami et al. (1998), "A study of
  the passive gait of a compass-like biped robot", whose heel strike is the geometric condition
  "swing foot on the ground line, ahead of the stance foot";
* ``release`` — a held point's normal force falls to zero (the point may leave the ground);
* ``fell`` — a body frame origin (hip, knees) goes below the ground;
* ``slipped`` — with a friction coefficient ``mu``: ``|f_t| = mu f_n`` at a held point;
* ``lifted off`` — an unscheduled release (a held point's normal force reaches zero);
* ``duration`` — a fixed phase duration has elapsed; ``timeout`` — ``t_max`` is reached.

:func:`simulate_step` runs the phases of a :class:`~gaitforge.contact_sequence.ContactSequence`:
at a touchdown the inelastic impact map (Hardt et al., eq. 11) with the next phase's contacts
held, at a release optionally the liftoff impulse along the leg (Hardt et al., section 3.4),
and at the end of the cycle the leg swap (a coordinate permutation) and a shift of the base so
that the new stance foot stands where the old one stood.

``control(t, q, v) -> u`` gives the actuator torques (``model.nu``), ``t`` the time since the
start of the phase; a tuple of callables gives one controller per phase; ``None`` is passive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from gaitforge.contact_sequence import ContactSequence, swap_permutation
from gaitforge.errors import InputError
from gaitforge.memo import Memo, built
from gaitforge.multibody import (
    body_poses,
    constrained_dynamics,
    contact_points,
    contact_velocities,
    forward_dynamics,
    impact_map,
    liftoff_velocity_jump,
)
from gaitforge.multibody.model import Model

Control = Callable[[float, np.ndarray, np.ndarray], np.ndarray | None]


@dataclass(frozen=True)
class Ground:
    """A straight ground line through the origin, optionally with height steps.

    Parameters
    ----------
    slope : float
        Angle of the ground (rad), uphill positive: the ground rises by ``tan(slope)`` per unit
        x. A passive walker walks *down* a slope gamma: ``Ground(slope=-gamma)``.
    steps : tuple of (x, dh)
        The ground rises by ``dh`` (negative: falls) for ``x >= x`` (vertical risers).
    """

    slope: float = 0.0
    steps: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        if not (math.isfinite(self.slope) and abs(self.slope) < math.pi / 2):
            raise InputError(f"ground slope must be a finite angle in (-pi/2, pi/2), got {self.slope!r}")

    @property
    def normal(self) -> np.ndarray:
        return np.array([-math.sin(self.slope), math.cos(self.slope)])

    @property
    def tangent(self) -> np.ndarray:
        return np.array([math.cos(self.slope), math.sin(self.slope)])

    def height(self, x: float) -> float:
        return x * math.tan(self.slope) + sum(dh for xs, dh in self.steps if x >= xs)

    def clearance(self, p) -> float:
        """Distance of point ``p`` above the ground, measured along the normal."""
        return (p[1] - self.height(p[0])) * math.cos(self.slope)

    @property
    def translation_invariant(self) -> bool:
        return not self.steps


@dataclass(frozen=True)
class PhaseResult:
    """One integrated phase: samples ``t`` (k,), ``q``, ``v`` (k, nq), ``u`` (k, nu), ``forces``
    (k, 2 n_held) world-frame contact forces; ``status`` ``"ok"`` or the failure, ``event`` what
    ended the phase (``"touchdown"``, ``"release"``, ``"duration"``, or the failure) and
    ``point`` the contact point (or body) concerned."""

    contacts: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    forces: np.ndarray
    status: str
    event: str
    point: str | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class StepResult:
    """A simulated step (one pass through the contact sequence).

    ``q_next``, ``v_next`` are the state after the transitions, the leg swap and the shift of
    the base by ``step`` (the new stance foot back at the old one's place): the start of the
    next step. ``pre_impact`` / ``post_impact`` hold ``(q, v)`` around each touchdown (in
    order); ``reason`` says in words why a failed step failed.
    """

    status: str
    reason: str
    phases: tuple[PhaseResult, ...]
    pre_impact: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    post_impact: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    q_next: np.ndarray | None = None
    v_next: np.ndarray | None = None
    step: np.ndarray | None = None
    step_time: float = float("nan")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def step_length(self) -> float:
        return float("nan") if self.step is None else float(np.hypot(*self.step))


@dataclass(frozen=True)
class SimulationOptions:
    """Tolerances and limits of the hybrid simulation (``rtol``/``atol`` of ``solve_ivp``'s
    ``method``, DOP853 by default, ``t_max`` per phase, ``arm_distance`` for touchdown arming,
    ``mu`` friction)."""

    rtol: float = 1e-11
    atol: float = 1e-11
    t_max: float = 20.0
    arm_distance: float = 1e-3
    mu: float | None = None
    max_step: float = np.inf
    method: str = "DOP853"
    """``solve_ivp``'s integrator: the order-8 DOP853 suits the smooth passive walkers; a
    right-hand side that is only piecewise smooth (a controller following composite curves)
    is integrated faster by a lower order (``"RK45"``)."""


class BufferedFunction:
    """A one-input, one-output ``casadi.Function`` evaluated through CasADi's zero-copy
    buffer (``Function.buffer``), skipping the ordinary Python call's conversion of its
    arguments to and from ``DM``, which dominates at this size."""

    def __init__(self, f: ca.Function):
        self.function = f
        self._in, self._out = np.zeros(f.size1_in(0)), np.zeros(f.size1_out(0))
        self._buffer, self._eval = f.buffer()
        # CasADi's stubs ask for the C size argument that the Python binding takes from the
        # buffer, and NumPy's stubs for Python 3.11 do not declare the buffer protocol
        self._buffer.set_arg(0, memoryview(self._in))  # type: ignore[call-arg, arg-type]
        self._buffer.set_res(0, memoryview(self._out))  # type: ignore[call-arg, arg-type]

    def __call__(self, x) -> np.ndarray:
        self._in[:] = x
        self._eval()
        return self._out.copy()


@dataclass(frozen=True)
class PhaseFunctions:
    """Compiled (CasADi) dynamics of one contact set, ``[q; v; tau] -> [qdd; f_c; points;
    origins]`` as one vector (one input and one output: the call overhead, not the arithmetic,
    dominates at this size)."""

    f: ca.Function
    nq: int
    S: np.ndarray
    n_forces: int
    n_points: int
    call: BufferedFunction = field(repr=False, compare=False)

    def __call__(self, q, v, u):
        tau = self.S @ u if self.S.shape[1] else np.zeros(self.nq)
        out = self.call(np.concatenate([q, v, tau]))
        n, k, p = self.nq, self.n_forces, self.n_points
        return out[:n], out[n:n + k], out[n + k:n + k + p], out[n + k + p:]


def phase_functions(model: Model, contacts: tuple[str, ...], memo: Memo | None = None) -> PhaseFunctions:
    """CasADi function of the constrained dynamics (Hardt et al., eq. 9–10), the contact
    points and the body frame origins for the contact set ``contacts``; ``memo``: the caller's
    store of built functions (None: built afresh)."""
    return built(memo, ("phase_functions", model, tuple(contacts)), lambda: _phase_functions(model, tuple(contacts)))


def _phase_functions(model: Model, contacts: tuple[str, ...]) -> PhaseFunctions:
    n = model.nq
    z = ca.SX.sym("z", 3 * n)
    q, v, tau = z[:n], z[n:2 * n], z[2 * n:]
    if contacts:
        qdd, f = constrained_dynamics(model, q, v, tau, contacts)
    else:
        qdd, f = forward_dynamics(model, q, v, tau), ca.SX(0, 1)
    pts = ca.vec(contact_points(model, q).T)
    origins = ca.vec(body_poses(model, q)[:, 1:].T)
    fn = ca.Function("phase", [z], [ca.vertcat(qdd, f, pts, origins)])
    return PhaseFunctions(fn, n, model.actuation, f.numel(), pts.numel(), BufferedFunction(fn))


def _controller(control, i: int) -> Control | None:
    if control is None or callable(control):
        return control
    return control[i]


def _torques(control, nu, t, q, v) -> np.ndarray:
    if control is None or nu == 0:
        return np.zeros(nu)
    u = control(t, q, v)
    return np.zeros(nu) if u is None else np.asarray(u, float).reshape(nu)


@dataclass(frozen=True)
class _Event:
    kind: str          # touchdown, arm, release, liftoff, slip, fall
    point: str | None
    fn: Callable


_STATUS = {"touchdown": "ok", "release": "ok", "duration": "ok", "timeout": "timeout",
           "fall": "fell", "slip": "slipped", "liftoff": "lifted off"}


def _event(kind, point, fn, direction):
    fn.terminal, fn.direction = True, direction
    return _Event(kind, point, fn)


def _phase_events(model, fns, contacts, control, ground, touchdown, armed, release, options):
    """Event functions ``g(t, y)`` of one phase (all terminal)."""
    n, nu, names = model.nq, model.nu, model.contact_names
    pidx = {c: names.index(c) for c in names}
    nrm, tan = ground.normal, ground.tangent
    held_idx = [pidx[c] for c in contacts]

    last = [None, None, None]  # solve_ivp asks every event at the same (t, y): evaluate once

    def evaluate(t, y):
        if t != last[0] or not np.array_equal(y[:2 * n], last[1]):
            q, v = y[:n], y[n:2 * n]
            last[:] = [t, y[:2 * n].copy(), fns(q, v, _torques(control, nu, t, q, v))]
        return last[2]

    def pt(out, c):
        k = pidx[c]
        return out[2][2 * k:2 * k + 2]

    events = []
    for c in touchdown:
        def ahead(t, y, c=c, margin=options.arm_distance * (1.0 if c not in armed else 0.5)):
            p = evaluate(t, y)[2].reshape(-1, 2)
            return min((p[pidx[c]] - p[h]) @ tan for h in held_idx) - margin
        if c in armed:
            events.append(_event("touchdown", c, lambda t, y, c=c: ground.clearance(pt(evaluate(t, y), c)), -1))
            events.append(_event("disarm", c, ahead, -1))
        else:
            events.append(_event("arm", c, ahead, 1))
    for j, c in enumerate(contacts):
        kind = "release" if c in release else "liftoff"
        events.append(_event(kind, c, lambda t, y, j=j: evaluate(t, y)[1][2 * j:2 * j + 2] @ nrm, -1))
        if options.mu is not None:
            def slip(t, y, j=j):
                f = evaluate(t, y)[1][2 * j:2 * j + 2]
                return abs(f @ tan) - options.mu * (f @ nrm)
            events.append(_event("slip", c, slip, 1))
    for b, body in enumerate(model.bodies):
        events.append(_event("fall", body.name,
                             lambda t, y, b=b: ground.clearance(evaluate(t, y)[3][2 * b:2 * b + 2]), -1))
    return events


def _ahead_at_start(model, q, contacts, point, ground, arm_distance) -> bool:
    p = dict(zip(model.contact_names, contact_points(model, q)))
    return all((p[point] - p[h]) @ ground.tangent >= arm_distance for h in contacts)


def simulate_phase(model: Model, q0, v0, contacts: Sequence[str], control: Control | None = None,
                   ground: Ground = Ground(), *, touchdown: Sequence[str] = (),
                   release: Sequence[str] = (), duration: float | None = None,
                   options: SimulationOptions = SimulationOptions(),
                   functions: PhaseFunctions | None = None) -> PhaseResult:
    """Integrate one phase with ``contacts`` held on the ground until the first event.

    Parameters
    ----------
    model : Model
    q0, v0 : (nq,) arrays
        Start state (consistent with the held contacts: at rest on the ground).
    contacts : sequence of str
        Contact points held during the phase (Hardt et al., eq. 7–10).
    control : callable ``(t, q, v) -> (nu,)`` or None
        Actuator torques, ``t`` the time since the phase's start (``None``: passive).
    ground : Ground
    touchdown : points whose touchdown ends the phase (armed once ``arm_distance`` ahead).
    release : held points whose normal force reaching zero ends the phase.
    duration : float, optional
        End the phase after this time instead (touchdown and release are then not watched).
    options : SimulationOptions

    Returns
    -------
    PhaseResult
        ``status == "ok"`` when a scheduled event (or the duration) ended the phase.
    """
    contacts = tuple(contacts)
    fns = functions or phase_functions(model, contacts)
    n, nu = model.nq, model.nu
    y0 = np.concatenate([np.asarray(q0, float), np.asarray(v0, float)])

    def rhs(t, y):
        q, v = y[:n], y[n:]
        return np.concatenate([v, fns(q, v, _torques(control, nu, t, q, v))[0]])

    start = _violated_at_start(fns, contacts, control, ground, y0, n, nu, tuple(release), options.mu)
    if start is not None:
        return _phase_result(model, fns, contacts, control, np.zeros(1), y0[None, :], *start)
    t, y, kind, point = integrate_phase(model, fns, rhs, y0, contacts, control, ground,
                                        tuple(touchdown), tuple(release), duration, options)
    return _phase_result(model, fns, contacts, control, t, y, kind, point)


def _violated_at_start(fns, contacts, control, ground, y0, n, nu, release, mu):
    """``(kind, point)`` of a held contact that already pulls on the ground (negative normal
    force) or is already outside its friction cone at the phase's first state, else None: the
    event functions see only sign changes, so a phase that starts past one would otherwise run
    on with a foot glued to the floor."""
    q, v = y0[:n], y0[n:]
    f = np.asarray(fns(q, v, _torques(control, nu, 0.0, q, v))[1], float).ravel()
    for j, c in enumerate(contacts):
        fn, ft = f[2 * j:2 * j + 2] @ ground.normal, f[2 * j:2 * j + 2] @ ground.tangent
        if fn < 0.0:
            return ("release" if c in release else "liftoff"), c
        if mu is not None and abs(ft) > mu * fn:
            return "slip", c
    return None


def integrate_phase(model, fns, rhs, y0, contacts, control, ground, touchdown, release,
                    duration, options):
    """The event loop of :func:`simulate_phase` on any state whose first ``2 nq`` entries
    are ``(q, v)`` (the variational equations append the sensitivities).

    Returns ``(t (k,), y (k, len(y0)), kind, point)``: the samples and what ended the phase.
    """
    n = model.nq
    armed = {c for c in touchdown if _ahead_at_start(model, y0[:n], contacts, c, ground, options.arm_distance)}
    t_end = options.t_max if duration is None else float(duration)
    t0, ts, ys = 0.0, [], []
    while True:
        events = _phase_events(model, fns, contacts, control, ground, touchdown, armed, release, options)
        sol = solve_ivp(rhs, (t0, t_end), y0, method=options.method, events=[e.fn for e in events],
                        rtol=options.rtol, atol=options.atol, max_step=options.max_step)
        ts.append(sol.t if not ts else sol.t[1:])
        ys.append(sol.y if not ys else sol.y[:, 1:])
        if sol.status == -1:
            kind, point = "integration failed", sol.message
            break
        fired = [(te[0], e) for te, e in zip(sol.t_events, events) if te.size]
        if sol.status == 0 or not fired:
            kind, point = ("duration" if duration is not None else "timeout"), None
            break
        _, ev = min(fired, key=lambda f: f[0])
        if ev.kind not in ("arm", "disarm"):
            kind, point = ev.kind, ev.point
            break
        (armed.add if ev.kind == "arm" else armed.discard)(ev.point)
        t0, y0 = float(sol.t[-1]), sol.y[:, -1]
    return np.concatenate(ts), np.concatenate(ys, axis=1).T, kind, point


def _phase_result(model, fns, contacts, control, t, y, kind, point) -> PhaseResult:
    n, nu = model.nq, model.nu
    u = np.array([_torques(control, nu, tk, yk[:n], yk[n:]) for tk, yk in zip(t, y)]).reshape(len(t), nu)
    forces = np.array([fns(yk[:n], yk[n:], uk)[1] for yk, uk in zip(y, u)]).reshape(len(t), -1)
    return PhaseResult(contacts, t, y[:, :n], y[:, n:], u, forces,
                       _STATUS.get(kind, kind), kind, point)


def _base_position_index(model: Model) -> tuple[int, int] | None:
    if model.bodies[0].joint.type != "floating":
        return None
    x, y = model.q_index[0][1:3]
    return x, y


def _describe_failure(res: PhaseResult, phase_name: str, t_offset: float) -> str:
    t = t_offset + res.t[-1]
    what = {"fell": f"fell at t = {t:.4g} ({res.point} below the ground)",
            "slipped": f"slipped at t = {t:.4g} (friction exceeded at {res.point})",
            "lifted off": f"{res.point} lifted off unexpectedly at t = {t:.4g}",
            "timeout": f"no event before t = {t:.4g} (t_max)"}
    return f"{what.get(res.status, f'{res.status}: {res.point}')} in phase {phase_name!r}"


def simulate_step(model: Model, q0, v0, sequence: ContactSequence, control=None,
                  ground: Ground = Ground(), *, durations: Sequence[float | None] | None = None,
                  impulses: Sequence[float] | None = None,
                  options: SimulationOptions = SimulationOptions(),
                  functions: Sequence[PhaseFunctions] | None = None) -> StepResult:
    """Simulate one pass through ``sequence``: phases, impacts, liftoff impulses, leg swap.

    Parameters
    ----------
    model : Model
    q0, v0 : (nq,) arrays
        State at the start of the sequence's first phase.
    sequence : ContactSequence
        Phases and transitions; a symmetric sequence ends with the leg swap
        (:func:`~gaitforge.contact_sequence.swap_permutation`).
    control : callable, tuple of callables (one per phase), or None (passive)
    ground : Ground
    durations : per phase, a fixed duration (s) or None (end the phase at its event:
        touchdown of the next phase's new points, else release of the points it drops).
    impulses : per phase, the magnitude (N s) of the liftoff impulse along the leg of the
        released point (Hardt et al., section 3.4), or 0.
    options : SimulationOptions
    functions : per phase, the :func:`phase_functions` of its contacts (built when omitted;
        pass them to simulate many steps without rebuilding).

    Returns
    -------
    StepResult
    """
    perm = swap_permutation(model.joint_names, sequence) if sequence.symmetric else tuple(range(model.nq))
    q, v = np.asarray(q0, float).copy(), np.asarray(v0, float).copy()
    anchor = sequence.phases[0].contacts[0]
    start = contact_points(model, q)[model.contact_names.index(anchor)]
    phases: list[PhaseResult] = []
    pre: list[tuple[np.ndarray, np.ndarray]] = []  # (q, v) before each impact
    post: list[tuple[np.ndarray, np.ndarray]] = []  # and after it
    elapsed = 0.0
    for i, ph in enumerate(sequence.phases):
        tr = sequence.transition(i)
        fixed = None if durations is None else durations[i]
        res = simulate_phase(model, q, v, ph.contacts, _controller(control, i), ground,
                             touchdown=tr.touchdown if fixed is None else (),
                             release=tr.release if not tr.touchdown else (),
                             duration=fixed, options=options,
                             functions=None if functions is None else functions[i])
        phases.append(res)
        if not res.status == "ok":
            return StepResult(res.status, _describe_failure(res, ph.name, elapsed), tuple(phases),
                              tuple(pre), tuple(post))
        elapsed += res.duration
        q, v = res.q[-1].copy(), res.v[-1].copy()
        if tr.touchdown:
            pre.append((q.copy(), v.copy()))
        v = _transition_velocity(model, q, v, ph.contacts, tr, 0.0 if impulses is None else impulses[i])
        if tr.touchdown:
            post.append((q.copy(), v.copy()))
    q, v, step = _swap_legs(model, q[list(perm)], v[list(perm)], anchor, start, ground)
    return StepResult("ok", "", tuple(phases), tuple(pre), tuple(post), q, v, step, elapsed)


def _swap_legs(model: Model, q, v, anchor: str, start, ground: Ground):
    """``(q, v, step)`` after the leg swap: ``step`` is how far the anchor point moved; on a
    ground that looks the same everywhere the floating base is shifted back by it, so that a
    periodic gait returns to its own state."""
    step = contact_points(model, q)[model.contact_names.index(anchor)] - start
    base = _base_position_index(model)
    if base is not None and ground.translation_invariant:
        q[list(base)] -= step
    return q, v, step


def _transition_velocity(model: Model, q, v, contacts: tuple[str, ...], tr, impulse: float) -> np.ndarray:
    """Velocity after the transition ``tr`` at the end of a phase on ``contacts``: the impact
    map when points touch down (Hardt et al., eq. 11), then the liftoff impulse along the
    released leg when ``impulse`` is not 0 (Hardt et al., section 3.4)."""
    held = tuple(c for c in contacts if c not in tr.release) + tr.touchdown
    if tr.touchdown:
        v = np.asarray(impact_map(model, q, v, held)[0], float).ravel()
    if tr.release and impulse:
        v = np.asarray(liftoff_velocity_jump(model, q, v, tr.release[0], impulse, held), float).ravel()
    return v


def released_normal_velocity(model: Model, q, v, points: Sequence[str], ground: Ground) -> np.ndarray:
    """Normal velocities of ``points`` (positive: leaving the ground) — a released foot must not
    move into the ground after a transfer."""
    pv = np.asarray(contact_velocities(model, q, v, tuple(points)), float).reshape(-1, 2)
    return pv @ ground.normal
