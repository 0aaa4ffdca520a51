"""N steps of a gait with any contact sequence under the per-phase law of :mod:`.sequence_law`.

Each step runs the gait's phases in order on the shared hybrid kernel
(:func:`gaitforge.hybrid.simulate.simulate_phase`, with the held points of the phase and the law
of :class:`.sequence_controller.PhaseLoop`). A phase whose transition brings new points down
(:meth:`gaitforge.contact_sequence.ContactSequence.transition`) ends when the first of them
touches the ground (a located event, armed once it is ``arm_share`` = 0.85 of its planned lead
ahead of the held points: the five-link controller's ``touchdown_min_phase``, as a graze of the
floor earlier in the swing is a scuff, measured but ignored); the inelastic impact map with the
next phase's points held follows (Hardt et al., *Obtaining Minimum Energy Biped Walking Gaits
with Symbolic Models and Numerical Optimal Control*, eq. 11, on the independent rows of a flat
foot: :func:`gaitforge.walking.formulation_general.held_impact`). A phase that only releases points
ends at its planned duration, or earlier when a released point's normal force reaches zero (an
early release); the liftoff impulse along the released leg follows when the phase has one (the
five-link's p2, section 3.4). After the last phase the legs are relabelled as the gait's sequence
defines it (its mirror pairs; :func:`gaitforge.walking.biped.swap_map`). Coordinates stay in the
world frame; every held point keeps the ground position where it touched down.

The result is the :class:`.execution.ExecutionResult` of the five-link controller, so that
:func:`.measures.measure` and the command line read it unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.integrate import simpson

from .. import multibody as mb
from ..errors import InputError
from ..hybrid.simulate import Ground, simulate_phase
from ..memo import Memo
from ..walking.formulation_general import held_impact, held_rows
from .execution import (
    ExecutionOptions,
    ExecutionResult,
    Push,
    Segment,
    StepRecord,
    fall_reason,
    kernel_options,
    push_free_jump,
)
from .sequence_controller import SequenceController, SequenceLawOptions
from .sequence_gait import SequenceGait

UNLOADED = 1.0
"""A held point with less normal force than this (N) is unloading, not slipping."""


class SequenceFall(Exception):
    """The biped fell: ``reason`` in words, ``t`` the time since the start."""

    def __init__(self, reason: str, t: float):
        super().__init__(reason)
        self.reason, self.t = reason, t


@dataclass
class _Step:
    """What one step accumulates over its phases."""

    w: float = 0.0
    error: float = 0.0
    sat: int = 0
    count: int = 0
    clearance: float = np.inf
    single: float = 0.0
    double: float = 0.0
    early: bool = False
    impulse: float = float("nan")
    segments: list = field(default_factory=list)


def _points(model, q) -> dict[str, np.ndarray]:
    return dict(zip(model.contact_names, np.asarray(mb.contact_points(model, q), float)))


def planned_lead(model, gait: SequenceGait, i: int) -> float:
    """How far (along x) the points touching down after phase ``i`` are ahead of its held points
    at the phase's last planned knot (the touchdown is armed at ``arm_share`` of it)."""
    ph, tr = gait.phases[i], gait.sequence.transition(i)
    p = _points(model, ph.q[-1])
    return min(p[c][0] - p[h][0] for c in tr.touchdown for h in ph.contacts)


NO_TOUCHDOWN = "the next contact never touched down (stalled or walked backwards)"
"""The fall reason of a phase whose planned touchdown never came."""


def _simulate(ctrl: SequenceController, i, q, v, held, ground, opts, arm_share: float, cut=(0.0, None), loop=None):
    """Phase ``i`` from ``(q, v)`` with its points held at ``held``: the kernel's result and the
    bound law. ``cut`` = (start, stop) splits the phase at a push: from ``start`` (s since the
    phase began; ``loop`` the law bound at the phase's start) to ``stop`` (None: the phase's own
    end; a time: watched for falls only)."""
    gait, plant = ctrl.gait, ctrl.plant
    ph, tr = gait.phases[i], gait.sequence.transition(i)
    if loop is None:
        anchors = np.concatenate([held[c] for c in ph.contacts])
        loop = ctrl.phase_loop(i, anchors, ctrl.correction_at(i, q, v, anchors))  # the kernel's PhaseFunctions
    start, stop = cut
    fns: Any = loop if start == 0.0 else Offset(loop, start)
    if stop is not None:
        res = simulate_phase(plant, q, v, ph.contacts, fns.control, ground, duration=stop - start,
                             options=kernel_options(opts, 0.0, stop - start), functions=fns)
    elif tr.touchdown:
        t_max = opts.time_factor * ph.duration - start
        kernel = kernel_options(opts, arm_share * planned_lead(ctrl.model, gait, i), t_max)
        res = simulate_phase(plant, q, v, ph.contacts, fns.control, ground, touchdown=tr.touchdown,
                             options=kernel, functions=fns)
    else:
        # every held point's unloading ends the phase: which one, and when, is judged by _ended
        rest = ph.duration - start
        res = simulate_phase(plant, q, v, ph.contacts, fns.control, ground, release=ph.contacts,
                             duration=rest, options=kernel_options(opts, 0.0, rest), functions=fns)
    return res, loop


class Offset:
    """A bound phase law seen from a later start: the kernel's time ``t`` is ``start + t`` of the
    phase (the second piece of a phase split by a push)."""

    def __init__(self, loop, start: float):
        self.loop, self.start = loop, start

    def control(self, t, q, v):
        return self.loop.control(self.start + t, q, v)

    def __call__(self, q, v, u):
        return self.loop(q, v, u)

    def output(self, t, q, v) -> dict:
        return self.loop.output(self.start + t, q, v)


def push_phase(model, gait: SequenceGait, push: Push) -> tuple[int, float]:
    """``(phase index, time into it)`` of ``push`` in a step of ``gait``: at ``push.phase`` x the
    planned time of the one-foot phases from the step's start up to its first two-foot phase
    (``support="single"``, the swing of the other leg: for the heel–toe gait the flat foot and
    the toe pivot), or of the first two-foot phase (``"double"``, its heel strike): the five-link
    definitions of :class:`.execution.Push` on a longer sequence."""
    feet = [len({model.contact(c).body for c in ph.contacts}) for ph in gait.phases]
    if push.support == "double":
        if 2 not in feet:
            raise InputError("a push in double support: this gait has no phase on two feet")
        spans = [feet.index(2)]
    else:
        first_two = feet.index(2) if 2 in feet else len(feet)
        spans = list(range(first_two)) or [0]
    at = push.phase * sum(gait.phases[k].duration for k in spans)
    for k in spans:
        if at < gait.phases[k].duration or k == spans[-1]:
            return k, min(at, gait.phases[k].duration)
        at -= gait.phases[k].duration
    raise AssertionError("unreachable")


def pushed_velocity(model, q, v, impulse: float, contacts) -> np.ndarray:
    """Velocities after a horizontal impulse (N·s) on the torso's centre of mass with the phase's
    held ``contacts`` kept at rest: the five-link's free jump (:func:`.execution.push_free_jump`)
    and the inelastic projection on the held points' independent rows (eq. 11,
    :func:`gaitforge.walking.formulation_general.held_impact`)."""
    v1 = push_free_jump(model, q, v, impulse)
    return np.asarray(held_impact(model, q, v1, list(contacts))[0], float).ravel()


def _ended(gait: SequenceGait, i: int, res, end_tolerance: float, elapsed: float = 0.0) -> str | None:
    """``"planned"``, ``"early"`` (a released point unloaded first) or None (a fall) for phase
    ``i``'s kernel result. A point the next phase holds that unloads within the last
    ``end_tolerance`` of a phase ended by time ends it as planned: the optimum lets such a point
    unload exactly at the phase's end (the seven-link's toe at the end of its flat foot, where
    the torques jump and the next phase loads it again), which the closed loop meets a little
    early. ``elapsed``: the phase's time before ``res`` (the first piece of a pushed phase)."""
    ph, tr = gait.phases[i], gait.sequence.transition(i)
    if res.event == "slip" and abs(res.forces[-1][2 * ph.contacts.index(res.point) + 1]) < UNLOADED:
        # a foot's second point carries the foot's tangential share in proportion to its load
        # (:func:`.sequence_law.point_forces`): it reaches its cone's edge as it unloads
        res = replace(res, status="ok", event="release")
    if res.status not in ("ok", "lifted off"):
        return None
    if res.status == "lifted off":
        res = replace(res, status="ok", event="release")
    if tr.touchdown:
        return "planned" if res.event == "touchdown" else None
    if res.event == "duration":
        return "planned"
    if res.point in tr.release:
        return "early"
    late = elapsed + res.duration >= (1.0 - end_tolerance) * ph.duration
    return "planned" if late and res.point in gait.sequence.next_contacts(i) else None


def _record_phase(ctrl, i, res, loop, step: _Step, index: int, t0: float, ground) -> None:
    """Accumulate phase ``i``'s samples into ``step``: ∫ uᵀu dt, largest |y|, saturation, the
    clearance of the points it waits for."""
    outs = [loop.output(tk, qk, vk) for tk, qk, vk in zip(res.t, res.q, res.v)]
    err = np.array([np.max(np.abs(o["y"])) for o in outs])
    step.segments.append(Segment(index, ctrl.gait.phases[i].name, t0 + res.t, res.q, res.v, res.u, err))
    step.error = max(step.error, float(err.max()))
    step.sat += sum(bool(np.any(np.abs(o["u_raw"] - o["u"]) > 1e-9)) for o in outs)
    step.count += len(outs)
    u2 = np.sum(res.u**2, axis=1)
    step.w += float(simpson(u2, x=res.t)) if len(res.t) > 2 else float(np.sum(np.diff(res.t) * u2[1:]))
    names = ctrl.model.contact_names
    for c in ctrl.gait.sequence.transition(i).touchdown:
        j = names.index(c)
        step.clearance = min(step.clearance, min(ground.clearance(o["points"][j]) for o in outs))
    one_foot = len({ctrl.model.contact(c).body for c in ctrl.gait.phases[i].contacts}) == 1
    if one_foot:
        step.single += res.duration
    else:
        step.double += res.duration


def _transition(ctrl, i, q, v, held, step: _Step, opts: ExecutionOptions, index: int, t: float):
    """The impact of the points touching down (held positions recorded) and the liftoff impulse
    of the released ones: the velocities after the transition at the end of phase ``i``."""
    gait, model = ctrl.gait, ctrl.plant
    tr, nxt = gait.sequence.transition(i), gait.sequence.next_contacts(i)
    if tr.touchdown:
        pts = _points(model, q)
        held.update({c: pts[c] for c in tr.touchdown})
        v_plus, imp = (np.asarray(a, float).ravel() for a in held_impact(model, q, v, list(nxt)))
        rows = held_rows(model, nxt)
        normal = min(imp[k] for k, r in enumerate(rows) if r % 2 == 1)
        step.impulse = normal if np.isnan(step.impulse) else min(step.impulse, normal)
        if normal < -opts.impulse_tolerance:
            raise SequenceFall(f"the impact of {', '.join(tr.touchdown)} would pull a held point off the ground "
                               f"({normal:.3g} N s) in step {index + 1}", t)
        v = v_plus
    for c in tr.release:
        held.pop(c, None)
    if tr.release and tr.impulse and gait.impulse > 1e-6:
        v = np.asarray(mb.liftoff_velocity_jump(model, q, v, tr.release[0], gait.impulse, tuple(nxt)), float).ravel()
    return v


def _run_phase(ctrl, i, q, v, held, ground, opts, index: int, t0: float, step: _Step, limits, push):
    """Phase ``i`` of step ``index`` from ``(q, v)`` at ``t0``, split at the push when ``push`` =
    (time into the phase, impulse) falls in it: the last kernel result, how the phase ended
    (:func:`_ended`) and its duration. A phase that ends before the push's time is pushed at
    its end."""
    res, loop = _simulate(ctrl, i, q, v, held, ground, opts, limits[0], (0.0, push[0]) if push else (0.0, None))
    _record_phase(ctrl, i, res, loop, step, index, t0, ground)
    elapsed = 0.0
    if push is not None and res.status == "ok":
        contacts = ctrl.gait.phases[i].contacts
        v_push = pushed_velocity(ctrl.plant, res.q[-1], res.v[-1], push[1], contacts)
        elapsed = res.duration
        if res.event == "duration":
            res, _ = _simulate(ctrl, i, res.q[-1], v_push, held, ground, opts, limits[0], (elapsed, None), loop)
            _record_phase(ctrl, i, res, Offset(loop, elapsed), step, index, t0 + elapsed, ground)
        else:
            res = replace(res, v=np.vstack([res.v[:-1], v_push]))
            elapsed = 0.0
    ended = _ended(ctrl.gait, i, res, limits[1], elapsed)
    if ended is None:
        failed = replace(res, status="lifted off") if res.event == "release" else res
        why = fall_reason(failed, f"the {ctrl.gait.phases[i].name} phase", index, NO_TOUCHDOWN)
        raise SequenceFall(why, t0 + elapsed + res.t[-1])
    return res, ended, elapsed + res.duration


def _step(ctrl, q, v, held, ground, opts, index: int, t0: float, segments: list, limits: tuple, push=None):
    """One pass through the sequence from ``(q, v)``; returns the relabelled end state, the held
    points after the relabelling and what the step measured (its phases' samples appended to
    ``segments``); ``limits`` = (arm_share, end_tolerance) of :func:`execute_sequence_gait`;
    ``push`` = (phase index, time into it, impulse) or None."""
    gait, step, t = ctrl.gait, _Step(segments=segments), t0
    for i in range(len(gait.phases)):
        here = push[1:] if push is not None and push[0] == i else None
        res, ended, dur = _run_phase(ctrl, i, q, v, held, ground, opts, index, t, step, limits, here)
        step.early |= ended == "early"
        q, t = res.q[-1], t + dur
        v = _transition(ctrl, i, q, res.v[-1], held, step, opts, index, t)
    q, v = ctrl.swap(q, v)
    held = {gait.sequence.swap(c): p for c, p in held.items()}
    return q, v, held, step, t - t0


def execute_sequence_gait(
    gait: SequenceGait,
    model,
    steps: int = 20,
    q0=None,
    v0=None,
    ground: Ground = Ground(),
    options: ExecutionOptions = ExecutionOptions(),
    law: SequenceLawOptions | None = None,
    torque_limit: tuple = (),
    record: bool = True,
    memo: Memo | None = None,
    controller: SequenceController | None = None,
    end_tolerance: float = 0.02,
    arm_share: float = 0.85,
    push: Push | None = None,
    plant=None,
) -> ExecutionResult:
    """Walk ``steps`` steps of ``gait`` in closed loop from ``(q0, v0)`` (default: the optimum's
    first knot), the first phase's points held where they stand in ``q0``.

    Parameters
    ----------
    gait : SequenceGait (:func:`.sequence_gait.sequence_gait_from_dict`)
    model : the multibody model of the controller (and of the plant unless ``plant`` is given)
    steps, ground, options : as :func:`.execution.execute` (``options.friction`` the floor's
        Coulomb coefficient, ``time_factor`` the stall limit in planned phase durations,
        ``impulse_tolerance`` the pull an impact may ask of a held point)
    law : the per-phase law's gains and regularisation (None: the defaults of
        :class:`.sequence_controller.SequenceLawOptions`)
    torque_limit : |u| bounds (nu,), default 200 N·m each
    controller : a :class:`.sequence_controller.SequenceController` already built (``law``,
        ``torque_limit`` and ``memo`` are then its own)
    end_tolerance : share of a time-ended phase at whose end a point the next phase holds may
        unload without it being a fall (:func:`_ended`)
    arm_share : a touchdown counts once the point is this share of its planned lead ahead of
        the held points (:func:`planned_lead`)
    push : a horizontal push on the torso (:class:`.execution.Push`; where in the step:
        :func:`push_phase`)
    plant : the simulated model when it is not ``model`` (a mass error,
        :func:`.loop.scaled_masses`; ignored with ``controller``, whose own plant is used)

    Returns
    -------
    ExecutionResult : steps completed (``StepRecord``: ``single_time`` the time on one foot,
        ``double_time`` on two, ``rear_impulse`` the smallest normal impulse on a held point at
        the step's impacts, ``max_base_error`` NaN), fall reason and time.
    """
    if steps < 1:
        raise InputError(f"steps must be at least 1, got {steps}")
    ctrl = controller or SequenceController(gait, model, law or SequenceLawOptions(), tuple(torque_limit), memo,
                                            plant)
    where = None if push is None else (*push_phase(model, gait, push), push.impulse)
    q = np.asarray(gait.phases[0].q[0] if q0 is None else q0, float).copy()
    v = np.asarray(gait.phases[0].v[0] if v0 is None else v0, float).copy()
    if q.shape != (model.nq,) or v.shape != (model.nq,) or not np.all(np.isfinite(np.r_[q, v])):
        raise InputError(f"the start state needs {model.nq} finite positions and velocities")
    start = _points(model, q)
    held = {c: start[c] for c in gait.phases[0].contacts}
    first = gait.phases[0].contacts[0]
    records: list[StepRecord] = []
    segs: list[Segment] = []
    t = 0.0
    try:
        for k in range(steps):
            qs, vs, anchor = q.copy(), v.copy(), held[first].copy()
            q, v, held, st, dur = _step(ctrl, q, v, held, ground, options, k, t, segs, (arm_share, end_tolerance),
                                        where if push is not None and push.step == k else None)
            records.append(StepRecord(
                k, t, dur, st.single, st.double, float(held[first][0] - anchor[0]), st.w, gait.impulse,
                st.error, float("nan"), st.sat / max(1, st.count), st.early, float(st.clearance), st.impulse,
                qs, vs, anchor,
            ))
            t += dur
    except SequenceFall as fall:
        return ExecutionResult(tuple(records), True, fall.reason, fall.t, tuple(segs) if record else (), ground)
    return ExecutionResult(tuple(records), False, "", None, tuple(segs) if record else (), ground, q, v,
                           held[first].copy())
