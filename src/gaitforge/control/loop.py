"""The controller in the loop: the feedback laws of :mod:`.law` evaluated for a given state,
with the design's coefficients bound, for the controller's model and (optionally) a different
simulated plant (a mass error).

:class:`ClosedLoop` is what the hybrid simulation calls: ``single(q, v, anchor)`` in single
support and ``double(sigma, q, v, anchors)`` in double support return the saturated torques,
the plant's accelerations and contact forces, the output errors and the contact points.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from ..errors import InputError
from ..hybrid.simulate import BufferedFunction, phase_functions
from ..memo import Memo
from .design import ControllerDesign, root_indices
from .law import (
    double_support_function,
    forces_admissible,
    friction_shift,
    load_distribution,
    plant_function,
    single_support_function,
)


@dataclass(frozen=True)
class LawOutput:
    """One evaluation of a law: ``qdd`` of the plant, saturated ``u``, unsaturated ``u_raw``,
    contact forces ``f`` (x, y per held point), output errors ``y``, ``ydot``, phase ``s`` (single
    support; NaN in double support) and every contact point ``points`` (n_contacts, 2)."""

    qdd: np.ndarray
    u: np.ndarray
    u_raw: np.ndarray
    f: np.ndarray
    y: np.ndarray
    ydot: np.ndarray
    s: float
    points: np.ndarray

    @property
    def saturated(self) -> bool:
        return bool(np.any(np.abs(self.u_raw - self.u) > 1e-9))


_CSE = {"cse": True}
"""CasADi's common-subexpression elimination: the law and the plant's dynamics build the same
mass matrix and contact terms; merged, a call costs half (measured in benchmarks/bench_execute.py)."""


def scaled_masses(model, factor: float):
    """The model with every link's mass and inertia multiplied by ``factor`` (a mass error)."""
    if not factor > 0:
        raise InputError(f"mass scale must be positive, got {factor}")
    bodies = tuple(replace(b, mass=b.mass * factor, inertia=b.inertia * factor) for b in model.bodies)
    return replace(model, bodies=bodies, name=f"{model.name} (masses x{factor:g})")


def _flat(x) -> np.ndarray:
    return np.asarray(x, float).ravel()


@dataclass
class ClosedLoop:
    """The design's laws bound to numbers, on ``model`` (controller) and ``plant`` (simulated)."""

    design: ControllerDesign
    model: Any
    """The controller's multibody model (:class:`gaitforge.multibody.Model`)."""
    plant: Any = None
    friction_margin: float = 0.95
    """The double-support torque distribution keeps |f_t| <= margin x friction x f_n."""
    memo: Memo | None = field(default=None, repr=False, compare=False)
    """The caller's store of built CasADi functions (the laws, the plant's dynamics): a
    computation that builds many loops (a robustness bisection over mass errors, a sweep) passes
    one; None builds them afresh."""
    _ss: ca.Function = field(init=False, repr=False)
    _ds: ca.Function | None = field(init=False, repr=False)

    def __post_init__(self):
        d, m = self.design, self.model
        if tuple(m.actuated_names) != tuple(d.actuated):
            raise InputError(
                f"the controller was designed for actuators {', '.join(d.actuated)}, "
                f"model {m.name!r} has {', '.join(m.actuated_names)}"
            )
        self.plant = self.plant if self.plant is not None else m
        self._same = self.plant is m
        memo = self.memo
        self._ss = single_support_function(
            m, d.representation, d.alpha_single.shape, d.ff_single.shape, d.phase_variable, d.linearisation, memo=memo
        )
        self._ds = (
            None
            if d.alpha_double is None
            else double_support_function(m, d.representation, d.alpha_double.shape, d.ff_double.shape, memo=memo)
        )
        self._ss_par = [
            ca.DM([d.theta_plus, d.theta_minus]),
            ca.DM(d.alpha_single),
            ca.DM(d.ff_single),
            ca.DM(d.gains_single.kp),
            ca.DM(d.gains_single.kd),
            ca.DM(d.torque_limit),
        ]
        if self._ds is not None:
            self._ds_par = [
                ca.DM(d.double_support_time),
                ca.DM(d.alpha_double),
                ca.DM(d.ff_double),
                ca.DM(d.gains_double.kp),
                ca.DM(d.gains_double.kd),
                ca.DM(d.torque_limit),
            ]
        self._plant1 = plant_function(self.plant, ("foot1",), memo)
        self._plant2 = plant_function(self.plant, ("foot1", "foot2"), memo)
        self.kernel_functions = (
            phase_functions(self.plant, ("foot1",), memo),
            phase_functions(self.plant, ("foot1", "foot2"), memo),
        )
        self._single_law, self._single_closed = self._single_buffers()
        self._perm, self._swap = _leg_swap(self.plant, self._ds is not None)
        self._double_law = self._double_buffer() if self._ds is not None else None

    def _single_buffers(self):
        """Two buffered functions of ``[q; v; anchor; vec(correction); blend]``: the law's outputs (:class:`LawOutput`
        order) and the kernel's closed-loop right-hand side ``[qdd; f; points; origins; u]``
        (law and the plant's constrained dynamics in one call, the parameters bound)."""
        n, nu = self.model.nq, self.model.nu
        q, v, anchor = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("anchor", 2)
        corr, blend = ca.SX.sym("correction", nu, 2), ca.SX.sym("blend", 2)
        guard = ca.DM([self.design.cone_guard, self.design.load_guard])
        qdd, u, u_raw, f, y, yd, s, pts = self._ss(q, v, anchor, *self._ss_par, corr, blend, guard)
        if not self._same:
            qdd, f, pts = self._plant1(q, v, u, anchor)
        z = ca.vertcat(q, v, anchor, ca.vec(corr), blend)
        law = ca.Function("single_law_vector", [z], [ca.vertcat(qdd, u, u_raw, f, y, yd, s, pts)], _CSE)
        kern = self.kernel_functions[0]
        closed = ca.vertcat(kern.f(ca.vertcat(q, v, ca.mtimes(ca.DM(kern.S), u))), u)
        return BufferedFunction(law), BufferedFunction(ca.Function("single_closed_loop", [z], [closed], _CSE))

    def _double_buffer(self):
        """Buffered ``[sigma; q; v; anchors; vec(correction); shift] -> [a0; vec(B); f0; vec(F);
        u_ls; null; y; ydot; points]``."""
        n = self.model.nq
        sig, q, v, anchors = ca.SX.sym("sigma"), ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("anchors", 4)
        corr, shift = ca.SX.sym("correction", 3, 2), ca.SX.sym("shift", 3)
        outs = self._ds(sig, q, v, anchors, *self._ds_par, corr, shift)
        z = ca.vertcat(sig, q, v, anchors, ca.vec(corr), shift)
        return BufferedFunction(ca.Function("double_law_vector", [z], [ca.vertcat(*[ca.vec(o) for o in outs])], _CSE))

    @property
    def has_double_support(self) -> bool:
        return self._ds is not None

    def swap(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """The leg swap at the end of a step (foot 2 becomes foot 1). With a double-support
        reference (the paper's sequence, Hardt et al. section 3.4) it is the coordinate
        permutation of the five-link's mirror pairs; without one (the instantaneous transfer
        of the compass gait) the map of :func:`gaitforge.walking.biped.swap_map`, inferred from
        body poses (for the compass gait ``(phi, h) -> (phi + h, -h)``)."""
        if self._perm is not None:
            return q[self._perm], v[self._perm]
        qn, vn = self._swap(q, v)
        return _flat(qn), _flat(vn)

    def single_phase(self, anchor, correction=None) -> "SinglePhase":
        """The controller and the plant's dynamics for the kernel in single support about the
        stance ``anchor``, evaluated together by one buffered call per state; ``correction``
        from :meth:`correction_at` (None: none)."""
        extra = np.concatenate([np.asarray(anchor, float), self._correction_vector(correction)])
        return SinglePhase(self._single_closed, self.kernel_functions[0], extra, self.model.nq)

    def _correction_vector(self, correction) -> np.ndarray:
        if correction is None:
            return np.r_[np.zeros(2 * self.model.nu), 0.0, 1.0]
        c, s0 = correction
        return np.r_[np.asarray(c, float).T.ravel(), s0, self.design.blend_phase]

    def correction_at(self, q, v, anchor):
        """``(c (nu, 2), s0)``: the uncorrected outputs and their phase derivatives at the start
        of single support ``(q, v)`` (:func:`.law.transient_correction`); None when the design
        blends nothing (``blend_phase`` = 0) or the phase does not advance."""
        if not self.design.blend_phase > 0:
            return None
        out = self.single(q, v, anchor)
        _, ix, iy = root_indices(self.model)
        dx, dy, vx, vy = q[ix] - anchor[0], q[iy] - anchor[1], v[ix], v[iy]
        rate = vx if self.design.phase_variable == "hip_x" else (vx * dy - dx * vy) / (dx * dx + dy * dy)
        sdot = rate / (self.design.theta_minus - self.design.theta_plus)
        if not sdot > 1e-6:
            return None
        return np.column_stack([out.y, out.ydot / sdot]), out.s

    def single_torque(self, anchor, correction=None):
        """``control(t, q, v) -> u`` for the kernel in single support about the stance ``anchor``."""
        return self.single_phase(anchor, correction).control

    def double_torque(self, anchors, offset: float = 0.0, entry=None):
        """``control(t, q, v) -> u`` for the kernel in double support (``offset + t`` since heel
        strike), memoised on the last state (the kernel asks the right-hand side and its events
        there)."""
        T, memo = self.design.double_support_time, [None, None]

        def control(t, q, v):
            key = (t, q.tobytes(), v.tobytes())
            if memo[0] != key:
                memo[:] = [key, self.double((offset + t) / T, q, v, anchors, entry).u]
            return memo[1]

        return control

    def single(self, q, v, anchor, correction=None) -> LawOutput:
        out = self._single_law(np.concatenate([q, v, anchor, self._correction_vector(correction)]))
        n, nu = self.model.nq, self.model.nu
        parts = np.split(out, np.cumsum([n, nu, nu, 2, nu, nu, 1]))
        qdd, u, u_raw, f, y, yd, s, pts = parts
        return LawOutput(qdd, u, u_raw, f, y, yd, float(s[0]), pts.reshape(-1, 2))

    def double_entry(self, q, v, anchors, replan: bool | None = None) -> np.ndarray | None:
        """``[vec(correction); shift]`` (9,) of the double-support reference just after heel
        strike (:func:`.law.double_support_function`), None if it is not re-planned (``replan``;
        None: as the design says)."""
        if not (self.design.double_entry if replan is None else replan):
            return None
        out = self.double(0.0, q, v, anchors)
        T = self.design.double_support_time
        step = np.asarray(anchors[2:], float) - np.asarray(anchors[:2], float)
        planned = np.array([self.design.planned.get("step_length", step[0]), 0.0])
        return np.r_[out.y, out.ydot * T, 0.0, step - planned]

    def double(self, sigma, q, v, anchors, entry=None) -> LawOutput:
        """Double support: least-squares torques, shifted along the null space of the base rows
        so that both feet stay inside the friction cone (with ``friction_margin``); if no shift
        keeps both feet inside it with ``design.double_min_load`` of normal load each, the
        torque distribution of :func:`.law.load_distribution` (base tracking given up in the
        least-squares sense, the contacts kept)."""
        n, nu = self.model.nq, self.model.nu
        out = self._double_law(np.concatenate([[sigma], q, v, anchors, np.zeros(9) if entry is None else entry]))
        a0, B, f0, F, u_ls, null, y, yd, pts = np.split(out, np.cumsum([n, n * nu, 4, 4 * nu, nu, nu, 3, 3]))
        B, F = B.reshape(nu, n).T, F.reshape(nu, 4).T  # ca.vec is column-major
        mu, lim = self.design.friction * self.friction_margin, np.asarray(self.design.torque_limit, float)
        u_raw = u_ls + friction_shift(f0 + F @ u_ls, F @ null, mu) * null
        f_min = self.design.double_min_load
        if f_min > 0 and not forces_admissible(f0 + F @ u_raw, mu, f_min):
            CB = B[list(root_indices(self.model))]
            u_raw = load_distribution(u_ls, u_raw, CB, f0, F, mu, f_min, lim)
        u = np.clip(u_raw, -lim, lim)
        qdd, f = a0 + B @ u, f0 + F @ u
        if not self._same:
            qdd, f, pts = (_flat(x) for x in self._plant2(q, v, u, anchors))
        return LawOutput(qdd, u, u_raw, f, y, yd, float("nan"), pts.reshape(-1, 2))


def _leg_swap(model, paper: bool):
    """``(permutation, None)`` for the paper's sequence, else ``(None, swap function)``."""
    from ..contact_sequence import instantaneous_transfer, paper_sequence, swap_permutation

    if paper:
        return list(swap_permutation(model.joint_names, paper_sequence())), None
    from ..walking.biped import swap_map

    return None, swap_map(model, instantaneous_transfer("foot1", "foot2"))


class SinglePhase:
    """The closed loop in single support as the kernel sees it: ``control(t, q, v) -> u`` and
    ``functions(q, v, u) -> (qdd, f, points, origins)`` (the kernel's
    :class:`~gaitforge.hybrid.simulate.PhaseFunctions` interface) answered from one evaluation
    of the fused law-and-dynamics function at the last state asked; a torque other than the
    law's falls back to the plain dynamics."""

    def __init__(self, closed: BufferedFunction, plain, extra: np.ndarray, nq: int):
        self._closed, self._plain, self._anchor = closed, plain, extra
        self._key, self._out = None, None
        n, k, p = nq, plain.n_forces, plain.n_points
        self._cuts = np.cumsum([n, k, p, len(closed._out) - n - k - p - plain.S.shape[1]])

    def _evaluate(self, q, v):
        key = q.tobytes() + v.tobytes()
        if key != self._key:
            self._key = key
            out, (a, b, c, d) = self._closed(np.concatenate([q, v, self._anchor])), self._cuts
            self._out = (out[:a], out[a:b], out[b:c], out[c:d], out[d:])
        return self._out

    def control(self, t, q, v) -> np.ndarray:
        return self._evaluate(q, v)[4]

    def __call__(self, q, v, u):
        out = self._evaluate(q, v)
        if np.array_equal(u, out[4]):
            return out[0], out[1], out[2], out[3]
        return self._plain(q, v, u)
