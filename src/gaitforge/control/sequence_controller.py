"""The per-phase laws of :mod:`.sequence_law` bound to one planned gait: what the hybrid kernel
(:func:`gaitforge.hybrid.simulate.simulate_phase`) calls in each phase of a gait with any contact
sequence (:class:`.sequence_gait.SequenceGait`).

A :class:`SequenceController` holds, per phase, the law, its phase variable (:func:`.sequence_law.
phase_kind`), the optimum's curves and the gains; :meth:`SequenceController.phase_loop` binds them
to the held points' anchors and returns a :class:`PhaseLoop`, which answers both the kernel's
``control(t, q, v)`` and its dynamics ``functions(q, v, u)`` from one evaluation per state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..errors import InputError
from ..hybrid.simulate import BufferedFunction
from ..memo import Memo
from ..walking.biped import mobility, swap_map
from .design import root_indices
from .law import friction_shift
from .sequence_gait import SequenceGait
from .sequence_law import held_plant_function, knot_accelerations, phase_curves, phase_kind, phase_law_function


@dataclass(frozen=True)
class SequenceLawOptions:
    """Gains and regularisation of the per-phase law (:mod:`.sequence_law`).

    ``omega_time``: bandwidth (rad/s, critically damped: kp = ω², kd = 2ω) of the time-indexed
    phases (flat foot, two feet): 20, the five-link controller's double-support value
    (:data:`.design.DEFAULT_DOUBLE_OMEGA`). ``omega_pivot``: of the under-actuated phases with
    a geometric phase variable (toe or heel pivot): 40, the five-link's single-support value
    (:data:`.design.DEFAULT_SINGLE_OMEGA`). ``regularisation`` ε: weight of ``|u - u_opt|``
    against the output-acceleration error (N·m against rad/s²): 0.03, the value of the sweep in
    docs/feet_execution.md that walked the seven-link optimum at the smallest extra cost (it
    fixes the null direction of an over-actuated phase and damps the near-null one). ``blend``: the share of a
    phase over which the transient correction of the post-impact output error fades (0: none,
    a plain PD transient)."""

    omega_time: float = 20.0
    omega_pivot: float = 40.0
    linearisation: str = "exact"
    """``"exact"`` (the drift cancelled in every phase, the default), ``"feedforward"`` (in none)
    or ``"auto"``: exact unless the phase is over-actuated (:mod:`.sequence_law`)."""
    regularisation: float = 0.03
    regularisation_over: float | None = 0.2
    """ε of the over-actuated phases (two feet held; None: ``regularisation``). There D (rank 5
    for six outputs) has near-null directions that move the whole body about both feet, and with
    ε = 0.03 the least squares buys their accelerations with torques that unload a foot: the
    seven-link's 30 m/min optimum of ``gaitforge walk`` unloaded its rear toe 2 ms after the
    heel strike (181 N to 0) and fell in the heel pivot that followed 0.14 s early; 0.2 walks
    it (docs/feet_execution.md)."""
    blend: float = 0.5
    cone_guard: float = 0.95
    """A pivot's (one held point's) friction guard (:func:`.law.cone_projection`): the torque
    keeps it inside ``|f_t| <= cone_guard f_n``; 0.95 of the default floor's coefficient
    (:class:`.execution.ExecutionOptions` ``friction`` = 1), above the walking problem's 0.8,
    which the optimum meets at the end of its heel pivot (0 disables it)."""
    friction: float = 0.76
    """The cone ``|f_t| <= friction f_n`` an over-actuated phase's null-space torque keeps the
    held points in (:class:`PhaseLoop`): 0.95 x 0.8, the walking problem's cone with the
    five-link controller's margin (:attr:`.loop.ClosedLoop.friction_margin`); 0: no shift."""

    def __post_init__(self):
        if not (self.omega_time > 0 and self.omega_pivot > 0 and self.regularisation > 0 and 0 <= self.blend <= 1
                and (self.regularisation_over is None or self.regularisation_over > 0)
                and self.cone_guard >= 0 and self.friction >= 0):
            raise InputError("sequence law options: bandwidths and regularisation must be positive, blend in [0, 1]")
        if self.linearisation not in ("auto", "exact", "feedforward"):
            raise InputError(f"linearisation must be auto, exact or feedforward, got {self.linearisation!r}")


@dataclass(frozen=True)
class PhaseLaw:
    """One phase's law with its data: ``kind`` of phase variable, curves, span, gains."""

    contacts: tuple[str, ...]
    kind: str
    curve: np.ndarray
    torque: np.ndarray
    span: tuple[float, float]
    omega: float
    over_actuated: bool
    function: Any = field(repr=False, compare=False)
    plant: Any = field(repr=False, compare=False)


def _phase_law(model, ph, options, memo, plant_model=None) -> PhaseLaw:
    kind = phase_kind(model, ph.contacts)
    pts = np.asarray(mb.contact_points(model, ph.q[0]), float)
    anchors = np.concatenate([pts[model.contact_names.index(c)] for c in ph.contacts])
    knots = (ph.t, ph.q, ph.v, knot_accelerations(model, ph.contacts, ph.q, ph.v, ph.u, anchors, memo), ph.u)
    try:
        curve, torque, span = phase_curves(model, kind, knots, anchors[:2])
    except ValueError:  # the hip does not advance monotonically over the phase: index it by time
        kind = "time"
        curve, torque, span = phase_curves(model, kind, knots, anchors[:2])
    omega = options.omega_pivot if kind == "hip_x" else options.omega_time
    fn = phase_law_function(model, ph.contacts, kind, curve.shape[1], memo)
    over = mobility(model, ph.contacts) < model.nu
    plant = held_plant_function(model if plant_model is None else plant_model, ph.contacts, memo)
    return PhaseLaw(ph.contacts, kind, curve, torque, span, omega, over, fn, plant)


@dataclass
class SequenceController:
    """The laws of every phase of ``gait`` on ``model`` (the controller's and the plant's)."""

    gait: SequenceGait
    model: Any
    options: SequenceLawOptions = SequenceLawOptions()
    torque_limit: tuple = ()
    """|u_j| bounds (N·m, nu,); empty: 200 on every actuator (the five-link's bound, Hardt et
    al., section 3.5). A model file's ``[bounds.torque]`` gives the seven-link's (ankles 100)."""
    memo: Memo | None = field(default=None, repr=False, compare=False)
    plant: Any = None
    """The simulated model (None: ``model``): the same geometry with other masses (a mass error,
    :func:`.loop.scaled_masses`); the laws keep ``model``'s dynamics, the kernel integrates the
    plant's."""
    laws: tuple[PhaseLaw, ...] = field(init=False)

    def __post_init__(self):
        m = self.model
        for ph in self.gait.phases:
            missing = [c for c in ph.contacts if c not in m.contact_names]
            if missing or ph.q.shape[1] != m.nq or ph.u.shape[1] != m.nu:
                raise InputError(f"the gait's phase {ph.name!r} does not fit model {m.name!r} "
                                 f"({m.nq} coordinates, {m.nu} actuators, contacts {', '.join(m.contact_names)})")
        self.plant = m if self.plant is None else self.plant
        if self.plant.nq != m.nq or tuple(self.plant.contact_names) != tuple(m.contact_names):
            raise InputError(f"the plant {self.plant.name!r} does not have the controller model's coordinates and "
                             "contacts")
        plant = None if self.plant is m else self.plant
        self.laws = tuple(_phase_law(m, ph, self.options, self.memo, plant) for ph in self.gait.phases)
        self._swap = swap_map(m, self.gait.sequence) if self.gait.sequence.symmetric else None
        self.limit = np.asarray(self.torque_limit or (200.0,) * m.nu, float)
        if self.limit.shape != (m.nu,) or not np.all(self.limit > 0):
            raise InputError(f"torque_limit needs {m.nu} positive values")

    def swap(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """The leg relabelling at the end of a step (the sequence's mirror, inferred from body
        poses by :func:`gaitforge.walking.biped.swap_map`); identity for a full-stride gait."""
        if self._swap is None:
            return q, v
        qn, vn = self._swap(q, v)
        return np.asarray(qn, float).ravel(), np.asarray(vn, float).ravel()

    def phase_loop(self, i: int, anchors, correction=None) -> "PhaseLoop":
        """Phase ``i``'s closed loop about the held points' ``anchors`` (2 k,), torques saturated
        at :attr:`limit`; ``correction`` = (c (nu, 2), blend (2,)) from :meth:`correction_at`."""
        law, nu = self.laws[i], self.model.nu
        corr, blend = (np.zeros((nu, 2)), np.array([0.0, 1.0])) if correction is None else correction
        w = law.omega
        bound = [ca.DM(law.curve), ca.DM(law.torque), ca.DM(law.span), ca.DM([w * w] * nu), ca.DM([2 * w] * nu),
                 ca.DM(self.limit), ca.DM(self.regularisation(i)),
                 ca.DM(1.0 if self.cancels(i) else 0.0), ca.DM(self.options.cone_guard)]
        return PhaseLoop(law, self.model, np.asarray(anchors, float), bound, corr, blend, self.options.friction,
                         self.plant is self.model)

    def regularisation(self, i: int) -> float:
        """ε of phase ``i``'s least squares (:class:`SequenceLawOptions`)."""
        over = self.options.regularisation_over
        return self.options.regularisation if over is None or not self.laws[i].over_actuated else over

    def cancels(self, i: int) -> bool:
        """Whether phase ``i``'s law cancels the drift (the exact law)."""
        lin = self.options.linearisation
        return lin == "exact" or (lin == "auto" and not self.laws[i].over_actuated)

    def correction_at(self, i: int, q, v, anchors):
        """``(c, blend)`` of phase ``i`` starting at ``(q, v)``: the uncorrected outputs and their
        phase derivatives there (:func:`.law.transient_correction`), or None (no blend, or a
        geometric phase variable that does not advance)."""
        law = self.laws[i]
        if not self.options.blend > 0:
            return None
        out = self.phase_loop(i, anchors).output(0.0, q, v)
        _, ix, _ = root_indices(self.model)
        rate = 1.0 if law.kind == "time" else v[ix]
        sdot = rate / (law.span[1] - law.span[0])
        if not sdot > 1e-6:
            return None
        return np.column_stack([out["y"], out["ydot"] / sdot]), np.array([out["s"], self.options.blend])


class PhaseLoop:
    """One phase's law bound to numbers, as the kernel sees it: ``control(t, q, v) -> u`` and
    ``functions(q, v, u) -> (qdd, f, points, origins)`` (the interface of
    :class:`gaitforge.hybrid.simulate.PhaseFunctions`), both from one buffered evaluation of the
    law at the last state asked; a torque other than the law's there, or a plant other than the
    law's model (``same_plant`` False: a mass error), takes the plant's plain held dynamics.

    In an over-actuated phase with ``friction`` > 0 the torque is moved along the null space of
    the held dynamics (``B n = 0``: the internal force between the feet, no acceleration
    changes) by the multiple of :func:`.law.friction_shift` that keeps every held point inside
    ``|f_t| <= friction f_n`` when it can (zero when the law's forces already are): the
    five-link controller's torque distribution in double support."""

    def __init__(self, law: PhaseLaw, model, anchors, bound, corr, blend, friction: float = 0.0,
                 same_plant: bool = True):
        self.law, self.model, self.anchors, self._same = law, model, anchors, same_plant
        n, nu, k = model.nq, model.nu, len(law.contacts)
        t, q, v = ca.SX.sym("t"), ca.SX.sym("q", n), ca.SX.sym("v", n)
        outs = law.function(t, q, v, ca.DM(anchors), *bound, ca.DM(corr), ca.DM(blend))
        fused = ca.Function("phase_loop", [ca.vertcat(t, q, v)], [ca.vertcat(*outs)], {"cse": True})
        self._call = BufferedFunction(fused)
        sizes = [n, nu, nu, 2 * k, nu, nu, 1, 2 * len(model.contact_names), 2 * len(model.bodies),
                 n, n * nu, 2 * k, 2 * k * nu]
        self._cuts = np.cumsum(sizes)[:-1]
        self._shift = friction if law.over_actuated else 0.0
        self._limit = np.asarray(bound[5], float).ravel()
        self._key: bytes | None = None
        self._parts: list[np.ndarray] = []

    def _evaluate(self, t, q, v):
        key = np.r_[t, q, v].tobytes()
        if key != self._key:
            self._key = key
            self._parts = np.split(self._call(np.r_[t, q, v]), self._cuts)
            if self._shift > 0:
                self._shift_torque(self._parts)
        return self._parts

    def _shift_torque(self, p) -> None:
        """Move the law's torque along the held dynamics' null space (see the class)."""
        n, nu = self.model.nq, self.model.nu
        B, F = p[10].reshape(nu, n).T, p[12].reshape(nu, -1).T  # ca.vec is column-major
        null = np.linalg.svd(B)[2][-1]
        z = friction_shift(p[11] + F @ p[2], F @ null, self._shift)
        p[2] = p[2] + z * null
        p[1] = np.clip(p[2], -self._limit, self._limit)
        p[0], p[3] = p[9] + B @ p[1], p[11] + F @ p[1]

    def control(self, t, q, v) -> np.ndarray:
        return self._evaluate(t, q, v)[1]

    def __call__(self, q, v, u):
        parts = self._parts
        if (self._same and self._key is not None and self._key[8:] == np.r_[q, v].tobytes()
                and np.array_equal(u, parts[1])):
            return parts[0], parts[3], parts[7], parts[8]
        out = self.law.plant(q, v, u, self.anchors)
        return tuple(np.asarray(x, float).ravel() for x in out)

    def output(self, t, q, v) -> dict:
        """The law at ``(t, q, v)``: ``qdd, u, u_raw, f, y, ydot, s, points`` (n_contacts, 2)."""
        p = self._evaluate(t, q, v)
        names = ("qdd", "u", "u_raw", "f", "y", "ydot")
        return {**dict(zip(names, p[:6])), "s": float(p[6][0]), "points": p[7].reshape(-1, 2)}
