"""N steps of the hybrid simulation with the controller in the loop.

The step is the paper's sequence (Hardt et al., *Obtaining Minimum Energy Biped Walking Gaits
with Symbolic Models and Numerical Optimal Control*, section 3.4; shared vocabulary in
:mod:`gaitforge.contact_sequence`): single support on foot 1 until the swing foot 2 reaches the
ground (a located event), the inelastic heel-strike impact with both feet held (eq. 11), double
support for the planned time (or until the rear foot unloads), the liftoff of the rear foot with
the optimum's impulse p2 along its leg, and the leg swap. Models without a double-support
reference (compass gait) transfer support instantaneously at touchdown.

Coordinates stay in the world frame (no shift by the step length): the stance foot's position
(its *anchor*) is carried from step to step, so uneven ground and drift are seen as they are.
Every phase is integrated by the shared hybrid kernel (:func:`gaitforge.hybrid.simulate_phase`:
SciPy ``solve_ivp``, RK45 by default (:class:`ExecutionOptions`), with located events); this
module sequences the phases, applies the impact maps, pushes, the liftoff impulse and the leg
swap, and measures.

A fall ends the run with its time and reason, as the kernel located it: a body frame origin
(hip, knee) below the ground, a held foot unloaded (flight is not modelled) or slipping
(|f_t| > μ f_n), or no touchdown (stalled, or walking backwards).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import simpson

from .. import multibody as mb
from ..errors import InputError
from ..hybrid.simulate import Ground, SimulationOptions, phase_functions, simulate_phase
from .design import root_indices
from .loop import ClosedLoop
from .recontact import heel_strike, rear_foot_return


@dataclass(frozen=True)
class Push:
    """A horizontal impulse (N·s, + forward) on the torso's centre of mass in step ``step``
    (0-based): in its single support (``support="single"``) after ``phase`` x the planned
    single-support time, or in its double support (``"double"``) after ``phase`` x the planned
    double-support time since heel strike, both feet held (the kernel ends a phase at a
    duration, not at a state)."""

    impulse: float
    step: int
    phase: float = 0.5
    support: str = "single"

    def __post_init__(self):
        if self.support not in ("single", "double"):
            raise InputError(f"a push is in single or double support, got {self.support!r}")
        if not 0.0 < self.phase < 1.0:
            raise InputError(f"the push phase must be strictly between 0 and 1, got {self.phase}")


@dataclass(frozen=True)
class ExecutionOptions:
    """Integration method and tolerances of the kernel, the plant's friction and the stall limit.

    ``friction``: the simulated floor's Coulomb coefficient (a held foot slips when
    |f_t| > friction f_n). The optimum holds the walking problem's cone (0.8) as an *active*
    constraint at knots (12 m/min: the rear foot in double support; 50 m/min: at heel strike
    and liftoff), so a floor of exactly 0.8 would end a faithful execution on interpolation
    error; the default floor is 1.0 and the double-support torque distribution still keeps
    both feet inside 0.95 x 0.8 whenever it can (``ClosedLoop.friction_margin``).
    ``time_factor``: no touchdown within this many planned single-support times is a stall.
    ``rtol``/``atol``: 1e-6/1e-7 changed the 50 m/min closed-loop cost by 0.1 % against 1e-8/1e-9
    and halved the run time (the composite constraints are C¹, so the order-8 integrator
    shortens its steps at every knot).
    """

    rtol: float = 1e-6
    atol: float = 1e-7
    method: str = "RK45"
    """The kernel's integrator. The closed-loop right-hand side is only piecewise smooth (the
    composite constraints are C¹: their second derivative jumps at every knot), so DOP853's
    order 8 buys nothing and its steps shrink at every knot; RK45 at the same tolerances takes
    fewer evaluations (``benchmarks/bench_execute.py``) and gives the same cost per metre within
    the generated comparison of docs/closed_loop.md. The stride-map multipliers keep DOP853 at
    tight tolerances (:func:`.measures.multipliers`)."""
    friction: float = 1.0
    time_factor: float = 3.0
    release_load: float = 20.0
    """A rear foot on the edge of its friction cone with less normal load than this (N, 5 % of
    the five-link's weight) is lifted in double support instead of slipping."""
    impulse_tolerance: float = 1.0
    """A rear foot whose heel-strike impulse is below ``-impulse_tolerance`` (N·s) leaves the
    ground at the impact (support passes to the front foot at once). The optimal slow gaits land
    softly (12 m/min: impulses of 1e-4 and 9e-3 N·s at the optimum, -0.17 N·s on the rear foot
    in closed loop), so the sign of the rear impulse is a matter of millimetres per second
    there; a small pull is absorbed by the double-support load that follows (130–270 N on the
    rear foot: 1 N·s in under 10 ms), and the unloading event still ends double support if the
    rear force goes to zero. Each step reports its rear impulse (``rear_impulse``)."""
    recontact: bool = False
    """False (default): a heel strike whose two-foot impact would pull the rear foot (by more
    than ``impulse_tolerance``) releases it (:func:`.recontact.heel_strike`, unilateral
    contacts) and support passes to the front foot at once, the released foot becoming the
    swing foot. True: a foot either impact would pull is released, the controller brings it back
    down within the planned double-support time and the next impact follows (:func:`_settle`),
    until both feet are held; double support then runs its planned time, its reference
    re-planned from that state, and the next single support starts without the transient
    correction (:meth:`.ClosedLoop.correction_at`: from the state such a double support leaves,
    the corrected constraint's single support slipped within a tenth in s). Measured
    (docs/closed_loop.md, the recontact lines of the robust optima), it trades the 12 m/min
    step-down margins for step-up ones, hence off."""


@dataclass(frozen=True)
class StepRecord:
    """What one completed step measured (SI units)."""

    index: int
    t_start: float
    duration: float
    single_time: float
    double_time: float
    step_length: float
    integral_u2: float
    impulse: float
    max_tracking_error: float
    """Largest |y| of the virtual constraints in single support (rad)."""
    max_base_error: float
    """Largest |b - r| of the base tracking in double support (rad or m)."""
    saturated_fraction: float
    early_liftoff: bool
    min_clearance: float
    """Lowest swing-foot height above the ground in single support (m; negative: a scuff)."""
    rear_impulse: float
    """Normal impulse the two-foot heel-strike impact would put on the rear foot (N·s; NaN
    without double support). Below ``-impulse_tolerance`` it is a pull the ground cannot give,
    and the impact applied is the front foot's alone (:func:`.recontact.heel_strike`)."""
    start_q: np.ndarray
    start_v: np.ndarray
    anchor: np.ndarray
    impacts: int = 1
    """Impacts at the heel strike until both feet were held or the rear foot left (1: the
    two-foot impact; more: a foot the ground could not hold was released and came back down,
    :func:`_settle`; 0 without double support)."""


@dataclass(frozen=True)
class Segment:
    """Samples of one phase for figures: times, q, v, torques, largest output error."""

    step: int
    phase: str
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    error: np.ndarray


@dataclass(frozen=True)
class ExecutionResult:
    steps: tuple[StepRecord, ...]
    fell: bool
    fall_reason: str
    fall_time: float | None
    segments: tuple[Segment, ...] = ()
    ground: Ground = field(default_factory=Ground)
    final_q: np.ndarray | None = None
    final_v: np.ndarray | None = None
    final_anchor: np.ndarray | None = None

    @property
    def steps_completed(self) -> int:
        return len(self.steps)


class _Fall(Exception):
    def __init__(self, reason: str, t: float):
        super().__init__(reason)
        self.reason, self.t = reason, t


def push_free_jump(model, q, v, impulse: float) -> np.ndarray:
    """Velocities after a horizontal impulse (N·s) at the base body's centre of mass on the free
    body (nothing held): v + M⁻¹ Jᵀ P."""
    ia, ix, iy = root_indices(model)
    cx, cy = model.bodies[0].com
    phi = q[ia]
    Jx = np.zeros(model.nq)
    Jx[ix], Jx[ia] = 1.0, -cx * np.sin(phi) - cy * np.cos(phi)
    return v + np.linalg.solve(mb.mass_matrix(model, q), Jx * impulse)


def push_velocity_jump(model, q, v, impulse: float, held=("foot1",)) -> np.ndarray:
    """Velocities after a horizontal impulse (N·s) at the base body's centre of mass with the
    ``held`` feet kept at rest (the free jump :func:`push_free_jump`, then the inelastic
    projection, eq. 11)."""
    v1 = push_free_jump(model, q, v, impulse)
    return np.asarray(mb.impact_map(model, q, v1, list(held))[0], float).ravel()


def _integral(res) -> float:
    """∫ uᵀu dt over a phase's samples (Simpson's rule on the solver's non-uniform steps)."""
    if len(res.t) < 3:
        return float(np.sum(np.diff(res.t) * 0.5 * (np.sum(res.u[1:] ** 2, 1) + np.sum(res.u[:-1] ** 2, 1))))
    return float(simpson(np.sum(res.u**2, axis=1), x=res.t))


def kernel_options(opts: ExecutionOptions, arm: float, t_max: float) -> SimulationOptions:
    """The hybrid kernel's options for one phase of a closed-loop run."""
    return SimulationOptions(
        rtol=opts.rtol, atol=opts.atol, t_max=t_max, arm_distance=arm, mu=opts.friction, method=opts.method
    )


def fall_reason(res, where: str, index: int,
                timeout: str = "no touchdown: the swing foot never reached the ground (stalled or walked backwards)",
                ) -> str:
    """Why a kernel run ``res`` ended a walk, ``where`` (a phase's name) in step ``index + 1``."""
    what = {
        "fell": f"{res.point} went below the ground",
        "slipped": f"{res.point} slipped (friction cone left)",
        "lifted off": f"{res.point} unloaded (flight is not modelled)",
        "timeout": timeout,
    }
    return f"{what.get(res.status, f'{res.status} ({res.event}: {res.point})')} in {where} of step {index + 1}"


def _segment(loop, res, law, index, phase, t0, ground, stats):
    outs = [law(q, v) for q, v in zip(res.q, res.v)]
    seg = Segment(index, phase, t0 + res.t, res.q, res.v, res.u, np.array([np.max(np.abs(o.y)) for o in outs]))
    stats["error"] = max(stats["error"], float(seg.error.max()))
    stats["sat"] += sum(o.saturated for o in outs)
    stats["count"] += len(outs)
    if phase == "single":
        stats["clearance"] = min(stats["clearance"], min(ground.clearance(o.points[1]) for o in outs))
    stats["w"] += _integral(res)
    return seg


def _single_support(loop, q, v, anchor, ground, index, push, t0, opts, segs, fns, blend=True):
    """Single support on the kernel until touchdown (a push splits it in two); ``blend``: with
    the transient correction of :meth:`.ClosedLoop.correction_at` (else none)."""
    d = loop.design
    T_ss = d.planned.get("step_time", 1.0) - d.double_support_time
    arm = d.touchdown_min_phase * d.planned.get("step_length", 0.0)
    corr = loop.correction_at(q, v, anchor) if blend else None
    law = lambda q_, v_: loop.single(q_, v_, anchor, corr)  # noqa: E731
    phase = loop.single_phase(anchor, corr)
    control, fns = phase.control, phase
    stats, elapsed = dict(error=0.0, sat=0, count=0, clearance=np.inf, w=0.0), 0.0
    if push is not None and push.step == index and push.support == "single":
        res = simulate_phase(
            loop.plant,
            q,
            v,
            ("foot1",),
            control,
            ground,
            duration=push.phase * T_ss,
            options=kernel_options(opts, arm, T_ss),
            functions=fns,
        )
        segs.append(_segment(loop, res, law, index, "single", t0, ground, stats))
        if res.status != "ok":
            raise _Fall(fall_reason(res, "single support", index), t0 + res.t[-1])
        q, elapsed = res.q[-1], res.duration
        v = push_velocity_jump(loop.plant, q, res.v[-1], push.impulse)
    res = simulate_phase(
        loop.plant,
        q,
        v,
        ("foot1",),
        control,
        ground,
        touchdown=("foot2",),
        options=kernel_options(opts, arm, opts.time_factor * T_ss),
        functions=fns,
    )
    segs.append(_segment(loop, res, law, index, "single", t0 + elapsed, ground, stats))
    if res.status != "ok" or res.event != "touchdown":
        raise _Fall(fall_reason(res, "single support", index), t0 + elapsed + res.t[-1])
    return res.q[-1], res.v[-1], elapsed + res.duration, stats


def _double_support(loop, q, v, anchors, ground, index, t0, opts, segs, fns, push=None, start=0.0, entry=None):
    """Double support on the kernel for the planned time (from ``start`` s after heel strike),
    or until the rear foot unloads; a push in this step's double
    support splits it in two (the impulse with both feet held). ``entry``: the re-planned
    reference's (:meth:`.ClosedLoop.double_entry`; None: as the design says, at this state).

    The kernel watches the front foot's friction cone; the rear foot's is checked here on the
    samples: a rear foot about to slip while it carries less than ``opts.release_load`` (N) is
    lifted there (an early liftoff: a light foot on the edge of its cone is what the optimum
    leaves at 12 m/min, 8 N at mid double support), with more load it is a slip and a fall.
    """
    T = loop.design.double_support_time
    cuts = [start, T]
    if push is not None and push.step == index and push.support == "double" and push.phase * T > start:
        cuts = [start, push.phase * T, T]
    stats, elapsed, early = dict(error=0.0, w=0.0, sat=0, count=0), 0.0, False
    entry = loop.double_entry(q, v, anchors) if entry is None else entry
    for k in range(len(cuts) - 1):
        if k > 0:
            v = push_velocity_jump(loop.plant, q, v, push.impulse, held=("foot1", "foot2"))
        q, v, dt, early = _double_piece(
            loop, q, v, anchors, ground, index, t0, opts, segs, fns, (cuts[k], cuts[k + 1], entry), stats
        )
        elapsed += dt
        if early:
            break
    return q, v, elapsed, stats, early


def _double_piece(loop, q, v, anchors, ground, index, t0, opts, segs, fns, span, stats):
    """Double support over ``span`` = (start, stop, entry): from ``start`` to ``stop`` (s since
    heel strike) with the reference re-planned by ``entry`` (:meth:`.ClosedLoop.double_entry`);
    returns the end state, its duration and whether the rear foot was released (``stats``
    accumulates)."""
    T = loop.design.double_support_time
    start, stop, entry = span
    control = loop.double_torque(anchors, start, entry)
    kernel = SimulationOptions(
        rtol=opts.rtol, atol=opts.atol, t_max=stop - start, arm_distance=0.0, mu=None, method=opts.method
    )
    res = simulate_phase(
        loop.plant, q, v, ("foot1", "foot2"), control, ground, release=("foot1",), duration=stop - start,
        options=kernel, functions=fns,
    )
    outs = [loop.double((start + tk) / T, qk, vk, anchors, entry) for tk, qk, vk in zip(res.t, res.q, res.v)]
    end, early = len(res.t), res.event == "release"
    for k, o in enumerate(outs):
        bad = [j for j in (0, 2) if abs(o.f[j]) > opts.friction * o.f[j + 1] + 1e-9]
        if bad:
            if bad == [0] and o.f[1] < opts.release_load:
                end, early = k + 1, True
                break
            raise _Fall(
                f"foot{bad[-1] // 2 + 1} slipped (friction cone left) in double support of step {index + 1}",
                t0 + start + res.t[k],
            )
    err = np.array([np.max(np.abs(o.y)) for o in outs[:end]])
    segs.append(Segment(index, "double", t0 + start + res.t[:end], res.q[:end], res.v[:end], res.u[:end], err))
    if res.status != "ok" and end == len(res.t):
        raise _Fall(fall_reason(res, "double support", index), t0 + start + res.t[-1])
    cut = replace(res, t=res.t[:end], q=res.q[:end], v=res.v[:end], u=res.u[:end])
    stats["error"] = max(stats["error"], float(err.max()))
    stats["w"] += _integral(cut)
    stats["sat"] += sum(o.saturated for o in outs[:end])
    stats["count"] += end
    return res.q[end - 1], res.v[end - 1], cut.duration, early


MAX_IMPACTS = 6
"""Impacts at one heel strike after which feet still bouncing off the floor is a fall."""


def _settle(loop, q, v, anchors, ground, index, t0, opts, segs):
    """The heel strike with unilateral contacts (:func:`.recontact.heel_strike`) and, while it
    leaves one foot in the air, that foot's return and the next impact (``opts.recontact``).

    Returns ``(q, v, anchors, time, ∫uᵀu, both_held, rear_pull, impacts)``: the state once
    both feet are held (``both_held``; False: the rear foot left and support passed to the
    front foot), the time and effort of the flights, the first two-foot impact's normal impulse
    on the rear foot and the number of impacts."""
    hit = heel_strike(loop.plant, q, v, opts.impulse_tolerance, front=opts.recontact)
    first, elapsed, w, v = float(hit.bilateral[1]), 0.0, 0.0, hit.v
    for k in range(1, MAX_IMPACTS + 1):
        if len(hit.held) == 2:
            return q, v, anchors, elapsed, w, True, first, k
        if not opts.recontact:
            break
        q, v, dt, dw, landed = _one_foot_flight(loop, q, hit, anchors, ground, index, t0 + elapsed, opts, segs)
        elapsed, w = elapsed + dt, w + dw
        if not landed:
            if hit.held == ("foot2",):
                break
            raise _Fall(f"the front foot bounced off and did not come back down at the heel strike of step {index + 1}",
                        t0 + elapsed)
        anchors = np.asarray(mb.contact_points(loop.plant, q), float)[:2].ravel()
        hit = heel_strike(loop.plant, q, v, opts.impulse_tolerance)
        v = hit.v
    else:
        raise _Fall(f"the feet kept bouncing ({MAX_IMPACTS} impacts, never both held) at the heel strike of step "
                    f"{index + 1}", t0 + elapsed)
    return q, v, anchors, elapsed, w, False, first, k


def _one_foot_flight(loop, q, hit, anchors, ground, index, t0, opts, segs):
    """One foot held after an impact released the other, until the released foot comes back
    down (``(q, v, time, ∫uᵀu, True)``) or the planned double-support time passes
    (``(..., False)``). The rear foot in the air: the double-support law re-planned from this
    state with the rear foot's return (:func:`.recontact.rear_foot_return`); the front foot in
    the air: the single-support law about the rear foot (its landing extension brings the
    foot down again). Touchdown is armed behind the held foot too (a negative arming
    distance)."""
    held = hit.held[0]
    if held == "foot2":
        control = rear_foot_return(loop, q, anchors, loop.double_entry(q, hit.v, anchors, replan=True))
        fns, down = phase_functions(loop.plant, ("foot2",), loop.memo), "foot1"
    else:
        control, fns, down = loop.single_phase(anchors[:2]).control, loop.kernel_functions[0], "foot2"
    kernel = SimulationOptions(rtol=opts.rtol, atol=opts.atol, t_max=loop.design.double_support_time,
                               arm_distance=-1e3, mu=opts.friction, method=opts.method)
    res = simulate_phase(loop.plant, q, hit.v, (held,), control, ground, touchdown=(down,), options=kernel,
                         functions=fns)
    segs.append(Segment(index, "double", t0 + res.t, res.q, res.v, res.u, np.zeros(len(res.t))))
    if res.status not in ("ok", "timeout"):
        raise _Fall(fall_reason(res, f"double support ({down} in the air)", index), t0 + res.t[-1])
    return res.q[-1], res.v[-1], res.duration, _integral(res), res.event == "touchdown"


def _transfer(loop, q, v, anchor, ground, index, t0, opts, segs, fns, push=None):
    """Heel strike, double support, liftoff with p2, leg swap: returns the next step's start."""
    plant, d = loop.plant, loop.design
    front = np.asarray(mb.contact_points(plant, q), float)[1]
    info = dict(double_time=0.0, w=0.0, base_error=0.0, early=False, rear_impulse=float("nan"), sat=0, count=0,
                impacts=0)
    if loop.has_double_support:
        q, v, anchors, start, w_air, held, info["rear_impulse"], info["impacts"] = _settle(
            loop, q, v, np.concatenate([anchor, front]), ground, index, t0, opts, segs
        )
        front = anchors[2:]
        if not held:
            info.update(early=True, double_time=start, w=w_air)
        else:
            entry = loop.double_entry(q, v, anchors, replan=True) if start > 0 else None
            q, v, T, st, early = _double_support(
                loop, q, v, anchors, ground, index, t0 + start, opts, segs, fns, push, entry=entry
            )
            v = np.asarray(mb.impact_map(plant, q, v, ["foot1", "foot2"])[0], float).ravel()
            info.update(double_time=start + T, w=w_air + st["w"], base_error=st["error"], early=early,
                        sat=st["sat"], count=st["count"])
    else:
        v = np.asarray(mb.impact_map(plant, q, v, ["foot2"])[0], float).ravel()
    q, v = loop.swap(q, v)
    p2 = d.impulse if loop.has_double_support and not info["early"] else 0.0
    if p2 > 1e-6:  # the slow optima's impulse is zero up to the solver's tolerance
        from ..walking.events import liftoff_jump

        v, imp = (np.asarray(a, float).ravel() for a in liftoff_jump(plant, q, v, p2))
        if imp[1] < -opts.impulse_tolerance:
            raise _Fall(
                f"the liftoff impulse would pull the stance foot off the ground (step {index + 1})",
                t0 + info["double_time"],
            )
    info["p2"] = p2
    return q, v, front, info


def _start(model, q0, v0, anchor):
    q0, v0 = np.asarray(q0, float).copy(), np.asarray(v0, float).copy()
    if q0.shape != (model.nq,) or v0.shape != (model.nq,) or not np.all(np.isfinite(np.r_[q0, v0])):
        raise InputError(f"the start state needs {model.nq} finite positions and velocities")
    pts = np.asarray(mb.contact_points(model, q0), float)
    return q0, v0, (pts[0] if anchor is None else np.asarray(anchor, float))


def execute(
    loop: ClosedLoop,
    q0,
    v0,
    steps: int = 20,
    ground: Ground = Ground(),
    push: Push | None = None,
    options: ExecutionOptions = ExecutionOptions(),
    anchor=None,
    record: bool = True,
) -> ExecutionResult:
    """Walk ``steps`` steps from the start of single support ``(q0, v0)`` (foot 1 held).

    Parameters
    ----------
    loop : ClosedLoop (the controller, its model and the simulated plant)
    q0, v0 : (nq,) start state (world frame; foot 1 on the ground at ``anchor``)
    steps : number of steps to attempt
    ground : Ground (height changes)
    push : optional Push
    options : ExecutionOptions
    anchor : (2,) the stance foot's ground point (default: where foot 1 is in q0)
    record : keep every phase's samples (``segments``, for figures and export)

    Returns
    -------
    ExecutionResult : the completed steps (``StepRecord``), whether and why it fell.
    """
    if steps < 1:
        raise InputError(f"steps must be at least 1, got {steps}")
    if push is not None and push.support == "double" and not loop.has_double_support:
        raise InputError("a push in double support: this gait has no double support (instantaneous transfer)")
    q, v, anchor = _start(loop.plant, q0, v0, anchor)
    fns = loop.kernel_functions
    records: list[StepRecord] = []
    segs: list[Segment] = []
    t = 0.0
    try:
        for k in range(steps):
            qs, vs = q.copy(), v.copy()
            blend = not (options.recontact and records and records[-1].impacts > 1)
            q, v, T1, st = _single_support(loop, q, v, anchor, ground, k, push, t, options, segs, fns[0], blend)
            q, v, front, info = _transfer(loop, q, v, anchor, ground, k, t + T1, options, segs, fns[1], push)
            dur = T1 + info["double_time"]
            records.append(
                StepRecord(
                    k,
                    t,
                    dur,
                    T1,
                    info["double_time"],
                    float(front[0] - anchor[0]),
                    float(st["w"] + info["w"]),
                    info["p2"],
                    st["error"],
                    info["base_error"],
                    (st["sat"] + info["sat"]) / max(1, st["count"] + info["count"]),
                    info["early"],
                    float(st["clearance"]),
                    info["rear_impulse"],
                    qs,
                    vs,
                    anchor.copy(),
                    info["impacts"],
                )
            )
            anchor, t = front, t + dur
    except _Fall as fall:
        return ExecutionResult(tuple(records), True, fall.reason, fall.t, tuple(segs) if record else (), ground)
    return ExecutionResult(tuple(records), False, "", None, tuple(segs) if record else (), ground, q, v, anchor)


def reference_start(ref) -> tuple[np.ndarray, np.ndarray]:
    """The gait's own start of single support (after the liftoff impulse), foot 1 at the origin."""
    return ref.single.q[0].copy(), ref.single.v[0].copy()
