"""A generic per-phase control law for a gait with any contact sequence (CasADi functions, built
once per model and phase structure when the caller passes a :class:`gaitforge.memo.Memo`).

Outputs (Westervelt, Grizzle, Chevallereau, Choi & Morris, *Feedback Control of Dynamic Bipedal
Robot Locomotion*, 2007, ch. 5–6): ``y = q_a - h_d(s) - c(s)`` on the actuated joints, ``h_d``
the optimum's actuated trajectory in the phase as a composite cubic of the phase variable ``s``
(:func:`~.bezier.composite`: through the knots with the optimum's rates) and ``c`` the transient
correction of Morris & Grizzle that starts the outputs at zero (:func:`.law.transient_correction`).

The phase variable depends on how many degrees of freedom the held points leave
(:func:`phase_kind`):

* more than there are actuators (a toe or heel pivot: under-actuated by one) — ``s`` is the
  hip's horizontal position relative to the phase's first held point, normalised over the
  optimum's range in the phase (monotonic on a walking gait; the zero dynamics of Westervelt et
  al., ch. 5, is then the pivot's rotation);
* at most as many (a flat foot: fully actuated; two points on two feet: over-actuated) — the
  phase's normalised time ``s = t / T``. A geometric ``s`` would be a function of the actuated
  joints themselves there, so the outputs would vanish along the whole path and the motion along
  it would be left unregulated.

The held points' constrained dynamics (Hardt et al., *Obtaining Minimum Energy Biped Walking
Gaits with Symbolic Models and Numerical Optimal Control*, eq. 7–10, on the independent rows of
:func:`gaitforge.walking.formulation_general.held_rows`: a flat foot is held in three rows, not
four) are affine in the torques, ``q̈ = a0 + B u`` and ``λ = f0 + F u`` (a KKT solve of
``M q̈ + h = S u + Jᵀ λ``, ``J q̈ + J̇ v = 0``, with a Baumgarte term holding the points on their
anchors), so ``ÿ = D u + b``. The torque is

    u = u_opt(s) + (Dᵀ D + ε² I)⁻¹ Dᵀ (-kp y - kd ẏ - b - D u_opt(s)),

the least-squares solution of ``ÿ = -kp y - kd ẏ`` regularised towards the optimum's torque: exact
(up to ε) when D is invertible (fully actuated, or under-actuated by one with one output per
actuator), and in an over-actuated phase (D rank deficient: the outputs are kinematically
coupled through the closed chain) the torque closest to the optimum's among those that do best.
The reference ``h_d`` is a composite *quintic* through the knots with the optimum's rates and the
accelerations the model's held dynamics give the optimum's torques there (:func:`phase_curves`,
:func:`knot_accelerations`), not the collocation's own accelerations (the least accurate part of
a Hermite–Simpson trajectory): at zero error the law then returns the optimum's torque at every
knot, whatever ε. ε is not negligible: the smallest singular values of D (moving the whole body
about its feet) are of the order of ε, so the least squares trades a little acceleration there
for torque near the optimum's; docs/feet_execution.md gives the values and what ε = 0.01–0.1 did.
The *feed-forward* variant ``u = u_opt(s) + (Dᵀ D + ε² I)⁻¹ Dᵀ (-kp y - kd ẏ)`` (``cancel`` = 0,
the five-link controller's choice in double support, :mod:`.law`) is kept as an option. Either
law is then saturated at the torque bounds; accelerations and forces are the saturated torque's.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..memo import Memo, built
from ..walking.biped import mobility
from ..walking.formulation_general import held_rows
from . import bezier
from .design import root_indices
from .law import BAUMGARTE, cone_projection, transient_correction

PHASE_KINDS = ("time", "hip_x")


def phase_kind(model, contacts) -> str:
    """``"hip_x"`` when the held ``contacts`` leave more degrees of freedom than actuators
    (under-actuated: a geometric phase variable, the hybrid zero dynamics), else ``"time"``."""
    return "hip_x" if mobility(model, tuple(contacts)) > model.nu else "time"


def held_dynamics(model, contacts, q, v, anchors):
    """``(a0, B, f0, F)`` (SX) with ``q̈ = a0 + B u`` and ``λ = f0 + F u`` the forces on the held
    rows, the ``contacts`` held on ``anchors`` (2 k,: x, y per point) by a Baumgarte term."""
    rows = list(held_rows(model, contacts))
    n, nu = model.nq, model.nu
    M = mb.mass_matrix(model, q)
    h = mb.bias_forces(model, q, v)
    J = mb.contact_jacobian(model, q, list(contacts))[rows, :]
    Jdv = mb.contact_bias(model, q, v, list(contacts))[rows]
    pts = mb.contact_points(model, q)
    c = ca.vertcat(*[pts[model.contact_names.index(p), k] for p in contacts for k in (0, 1)])[rows]
    drift = -Jdv - 2 * BAUMGARTE * ca.mtimes(J, v) - BAUMGARTE**2 * (c - anchors[rows])
    kkt = ca.blockcat([[M, -J.T], [J, ca.DM.zeros(len(rows), len(rows))]])
    rhs = ca.horzcat(ca.vertcat(-h, drift), ca.vertcat(ca.DM(model.actuation), ca.DM.zeros(len(rows), nu)))
    X = ca.solve(kkt, rhs)
    return X[:n, 0], X[:n, 1:], X[n:, 0], X[n:, 1:]


def point_forces(model, contacts, lam):
    """World forces (x, y per held point, 2 k) from the forces ``lam`` on :func:`held_rows`: a
    point held in y only (the second point on a foot) gets the foot's tangential force in
    proportion to its normal force, so every point of a foot sees the foot's own ratio
    |f_t| / f_n (the kernel's friction and unloading events read points)."""
    rows = held_rows(model, contacts)
    at = {r: lam[k] for k, r in enumerate(rows)}
    out = []
    for j, p in enumerate(contacts):
        body = model.contact(p).body
        group = [i for i, c in enumerate(contacts) if model.contact(c).body == body]
        first, fn = group[0], at[2 * j + 1]
        if len(group) == 1:
            out += [at[2 * j], fn]
            continue
        total = sum(at[2 * i + 1] for i in group)
        share = ca.if_else(ca.fabs(total) > 1e-9, fn / total, 1.0 / len(group))
        out += [at[2 * first] * share, fn]
    return ca.vertcat(*out)


def phase_law_function(model, contacts, kind: str, n_knots: int, memo: Memo | None = None) -> ca.Function:
    """``(t, q, v, anchors, curve, torque, span, kp, kd, umax, eps, cancel, guard, correction, blend) ->
    (qdd, u, u_raw, f, y, ydot, s, points, origins, a0, B, f0, F)`` for one phase.

    ``t`` time since the phase's start; ``anchors`` (2 k,) the held points' ground positions;
    ``curve`` and ``torque`` (1 + 2 nu, n_knots) the composite cubics of the optimum's actuated
    joints and torques (:func:`~.bezier.composite`); ``span`` = (θ0, θ1) the phase variable's
    range (``kind="hip_x"``: hip x relative to the first held point) or (0, T) (``"time"``);
    ``eps`` the regularisation ε; ``cancel`` 1 for the exact law (the drift ``b`` cancelled), 0 for
    the feed-forward law ``u = u_opt + (DᵀD + ε² I)⁻¹ Dᵀ (-kp y - kd ẏ)``; ``guard`` > 0 keeps a single
    held point (a pivot) inside ``|f_t| <= guard f_n`` (:func:`.law.cone_projection`, the torque
    closest in output acceleration; 0: no guard); ``correction`` (nu, 2),
    ``blend`` (2,) the transient term of
    :func:`.law.transient_correction` (zeros: none). ``f`` (2 k,) world forces per held point
    (:func:`point_forces`), ``points`` and ``origins`` every contact point and body frame origin
    (flattened x, y); ``a0``, ``B`` (column-major) and ``f0``, ``F`` the affine maps
    ``q̈ = a0 + B u``, ``f = f0 + F u`` (F at the law's torque) for a torque other than the law's
    (the friction shift along the null space of an over-actuated phase)."""
    key = ("sequence_phase_law", model, tuple(contacts), kind, n_knots)
    return built(memo, key, lambda: _phase_law(model, tuple(contacts), kind, n_knots))


def _phase_variable(model, kind, t, q, anchors, span):
    _, ix, _ = root_indices(model)
    theta = t if kind == "time" else q[ix] - anchors[0]
    return (theta - span[0]) / (span[1] - span[0])


def _phase_law(model, contacts, kind, n_knots) -> ca.Function:
    n, nu, k = model.nq, model.nu, len(contacts)
    t, q, v = ca.SX.sym("t"), ca.SX.sym("q", n), ca.SX.sym("v", n)
    anchors = ca.SX.sym("anchors", 2 * k)
    curve, torque = ca.SX.sym("curve", 1 + 3 * nu, n_knots), ca.SX.sym("torque", 1 + 2 * nu, n_knots)
    span, eps, cancel, guard = ca.SX.sym("span", 2), ca.SX.sym("eps"), ca.SX.sym("cancel"), ca.SX.sym("guard")
    kp, kd, umax = ca.SX.sym("kp", nu), ca.SX.sym("kd", nu), ca.SX.sym("umax", nu)
    corr, blend = ca.SX.sym("correction", nu, 2), ca.SX.sym("blend", 2)
    s = _phase_variable(model, kind, t, q, anchors, span)
    qa = ca.vertcat(*[q[model.coordinate_index(c)] for c in model.actuated_names])
    y = qa - bezier.curve("quintic", curve, s) - transient_correction(corr, blend, s)
    ydot = ca.mtimes(ca.jacobian(y, q), v) + ca.jacobian(y, t)
    a0, B, f0, F = held_dynamics(model, contacts, q, v, anchors)
    Jy = ca.jacobian(y, q)
    D = ca.mtimes(Jy, B)
    b = ca.mtimes(Jy, a0) + ca.mtimes(ca.jacobian(ydot, q), v) + ca.jacobian(ydot, t)
    uff = bezier.curve("composite", torque, s)
    gap = -kp * y - kd * ydot - cancel * (b + ca.mtimes(D, uff))
    u = uff + ca.solve(ca.mtimes(D.T, D) + eps**2 * ca.DM.eye(nu), ca.mtimes(D.T, gap))
    if k == 1 and len(held_rows(model, contacts)) == 2:  # a pivot: the five-link's stance-foot guard
        u = cone_projection(u, D, f0, F, guard)
    us = ca.fmin(ca.fmax(u, -umax), umax)
    f = point_forces(model, contacts, f0 + ca.mtimes(F, us))
    pts = ca.vec(mb.contact_points(model, q).T)
    origins = ca.vec(mb.body_poses(model, q)[:, 1:].T)
    w = ca.SX.sym("w", nu)  # the point forces' torque map, for the null-space friction shift
    Fp = ca.substitute(ca.jacobian(point_forces(model, contacts, f0 + ca.mtimes(F, w)), w), w, u)
    return ca.Function(
        "sequence_phase_law",
        [t, q, v, anchors, curve, torque, span, kp, kd, umax, eps, cancel, guard, corr, blend],
        [a0 + ca.mtimes(B, us), us, u, f, y, ydot, s, pts, origins, a0, ca.vec(B), f - ca.mtimes(Fp, us), ca.vec(Fp)],
        ["t", "q", "v", "anchors", "curve", "torque", "span", "kp", "kd", "umax", "eps", "cancel", "guard",
         "correction", "blend"],
        ["qdd", "u", "u_raw", "f", "y", "ydot", "s", "points", "origins", "a0", "B", "f0", "F"],
    )


def held_plant_function(model, contacts, memo: Memo | None = None) -> ca.Function:
    """``(q, v, u, anchors) -> (qdd, f, points, origins)``: the plant's dynamics with ``contacts``
    held (:func:`held_dynamics`) under any torque ``u`` (nu,) — what the kernel asks when its
    torque is not the law's at that state."""
    key = ("sequence_held_plant", model, tuple(contacts))
    return built(memo, key, lambda: _held_plant(model, tuple(contacts)))


def _held_plant(model, contacts) -> ca.Function:
    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    u, anchors = ca.SX.sym("u", model.nu), ca.SX.sym("anchors", 2 * len(contacts))
    a0, B, f0, F = held_dynamics(model, contacts, q, v, anchors)
    return ca.Function(
        "sequence_held_plant",
        [q, v, u, anchors],
        [
            a0 + ca.mtimes(B, u),
            point_forces(model, contacts, f0 + ca.mtimes(F, u)),
            ca.vec(mb.contact_points(model, q).T),
            ca.vec(mb.body_poses(model, q)[:, 1:].T),
        ],
    )


def phase_curves(model, kind: str, knots, anchor) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The curves of one planned phase in its phase variable and the variable's span: the
    actuated joints' composite quintic (1 + 3 nu, N + 1; :func:`~.bezier.composite_quintic`,
    through the knots with the optimum's rates and accelerations) and the torques' composite
    cubic (1 + 2 nu, N + 1). ``knots`` = (t (N + 1,) since the phase's start, q, v, qdd (N + 1, nq),
    u (N + 1, nu)), ``qdd`` the accelerations the model's held dynamics give the optimum's torques
    (:func:`knot_accelerations`: the collocation's own accelerations are its least accurate part);
    ``anchor`` (2,) the first held point's planned ground position. Raises ValueError if a
    geometric variable is not strictly increasing over the knots (the caller then uses time)."""
    t, q, v, a, u = (np.asarray(x, float) for x in knots)
    ia = [model.coordinate_index(c) for c in model.actuated_names]
    _, ix, _ = root_indices(model)
    if kind == "time":
        theta, rate, accel = t - t[0], np.ones(len(t)), np.zeros(len(t))
    else:
        theta, rate, accel = q[:, ix] - anchor[0], v[:, ix], a[:, ix]
    span = (float(theta[0]), float(theta[-1]))
    s = (theta - span[0]) / (span[1] - span[0])
    if np.any(np.diff(s) <= 0):
        raise ValueError("the phase variable is not strictly increasing over the phase's knots")
    sdot, sddot = rate / (span[1] - span[0]), accel / (span[1] - span[0])
    slope = v[:, ia] / sdot[:, None]
    curvature = (a[:, ia] - slope * sddot[:, None]) / sdot[:, None] ** 2
    curve = bezier.composite_quintic(s, q[:, ia].T, slope.T, curvature.T)
    torque = bezier.composite(s, u.T, np.gradient(u, s, axis=0).T)
    return curve, torque, span


def knot_accelerations(model, contacts, q, v, u, anchors, memo: Memo | None = None) -> np.ndarray:
    """Accelerations (N + 1, nq) of the model's held dynamics (:func:`held_dynamics`) at the
    knots ``q``, ``v`` (N + 1, nq) under the torques ``u`` (N + 1, nu), the points on ``anchors``
    (2 k,)."""
    plant = held_plant_function(model, contacts, memo)
    return np.array([np.asarray(plant(qk, vk, uk, anchors)[0], float).ravel() for qk, vk, uk in zip(q, v, u)])
