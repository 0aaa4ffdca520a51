"""The closed-loop feedback laws as CasADi functions (built once per model and structure when the
caller passes a :class:`gaitforge.memo.Memo`).

Single support (Westervelt, Grizzle, Chevallereau, Choi & Morris, *Feedback Control of Dynamic
Bipedal Robot Locomotion*, 2007, ch. 5): outputs ``y = q_a - h_d(s(q))`` on the actuated
coordinates; with the stance foot held, the accelerations are affine in the torques,
``q̈ = a0(q, v) + B(q) u`` (the Contact Algorithm of Hardt et al., eq. 9–10, with a Baumgarte
term of rate ``BAUMGARTE`` holding the foot on its anchor), so

    ÿ = J_y q̈ + J̇_y v = D u + (J_y a0 + J̇_y v),    D = J_y B   (the decoupling matrix).

``exact`` input–output linearisation solves ``ÿ = -kp y - kd ẏ`` for u; ``feedforward`` adds
``D⁻¹(-kp y - kd ẏ)`` to the optimum's torque ``u_ff(s)`` (identical on the orbit, no model-based
cancellation of the drift elsewhere; with zero gains it is the open-loop optimum).

Double support: both feet held leave three degrees of freedom for four actuators. The base
coordinates ``b = (phi, x - x_rear, y - y_rear)`` track the optimum's ``r(σ)``, σ = time since
heel strike over the planned double-support time. The torque is the optimum's ``u_ff(σ)`` plus
the smallest correction (least squares: the pseudo-inverse of ``C B``, C selecting the base
rows) that adds the base accelerations ``-kp (b - r) - kd (ḃ - ṙ)``. The optimum's own
accelerations are not used as a feed-forward: they are the least accurate part of a
Hermite–Simpson trajectory (piecewise linear, up to 50 rad/s² apart from the dynamics at the
knots in double support), while its torques are consistent with the dynamics by construction.

Every torque is saturated at ``±u_max`` after the law; the accelerations and contact forces are
those of the saturated torque (returned with the unsaturated one, so saturation is reported).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..memo import Memo, built
from . import bezier
from .design import root_indices

BAUMGARTE = 10.0
"""Rate (1/s) of the contact stabilisation ``-2 a J v - a² (c - c_ref)``: it only removes the
integrator's drift (the contact holds exactly in exact arithmetic)."""


def _affine_contact_dynamics(model, contacts, q, v, anchors):
    """``a0, B, f0, F`` with ``q̈ = a0 + B u``, ``f = f0 + F u`` (SX), contacts held at anchors."""
    M = mb.mass_matrix(model, q)
    h = mb.bias_forces(model, q, v)
    S = ca.DM(model.actuation)
    J = mb.contact_jacobian(model, q, list(contacts))
    Jdv = mb.contact_bias(model, q, v, list(contacts))
    pts = mb.contact_points(model, q)
    c = ca.vertcat(
        *[ca.vertcat(pts[model.contact_names.index(n), 0], pts[model.contact_names.index(n), 1]) for n in contacts]
    )
    a = BAUMGARTE
    rhs_c = -Jdv - 2 * a * ca.mtimes(J, v) - a**2 * (c - anchors)
    Y = ca.solve(M, ca.horzcat(-h, S, J.T))
    a_h, A_S, A_J = Y[:, 0], Y[:, 1 : 1 + S.shape[1]], Y[:, 1 + S.shape[1] :]
    L = ca.mtimes(J, A_J)
    f0 = ca.solve(L, rhs_c - ca.mtimes(J, a_h))
    F = -ca.solve(L, ca.mtimes(J, A_S))
    return a_h + ca.mtimes(A_J, f0), A_S + ca.mtimes(A_J, F), f0, F, pts


def _saturate(u, umax):
    return ca.fmin(ca.fmax(u, -umax), umax)


def cone_projection(u, D, f0, F, mu):
    """The torque closest to ``u`` in the output-acceleration metric (``min |D (u' - u)|²``) that
    keeps the stance foot's force ``f0 + F u'`` (x, y) inside ``|f_t| <= mu f_n``: ``u`` itself
    when it is inside, else its projection onto the violated side of the cone (a least-squares
    problem with one active linear constraint, closed form). ``mu <= 0``: no guard. The outputs
    then lag their PD dynamics only while the exact law would slip the foot."""
    W = ca.solve(ca.mtimes(D.T, D), ca.DM.eye(D.shape[1]))
    ft, fn = f0[0] + ca.mtimes(F[0, :], u), f0[1] + ca.mtimes(F[1, :], u)
    side = ca.sign(ft)
    a = side * F[0, :] - mu * F[1, :]
    excess = side * ft - mu * fn
    proj = u - ca.mtimes(W, a.T) * excess / ca.mtimes(ca.mtimes(a, W), a.T)
    return ca.if_else(ca.logic_and(mu > 0, excess > 0), proj, u)


def load_projection(u, D, f0, F, f_min):
    """The torque closest to ``u`` in the output-acceleration metric (``min |D (u' - u)|²``) that
    keeps the stance foot's normal force ``f0[1] + F[1] u'`` at least ``f_min`` (N): ``u``
    itself when it does, else its projection onto ``f_n = f_min`` (one active linear
    constraint, closed form). ``f_min <= 0``: no guard. A single support that starts off its
    plan (the rear foot left at the heel strike) can ask for accelerations that pull on the
    floor; the guard gives up output tracking there rather than the contact."""
    W = ca.solve(ca.mtimes(D.T, D), ca.DM.eye(D.shape[1]))
    a = F[1, :]
    deficit = f_min - (f0[1] + ca.mtimes(a, u))
    proj = u + ca.mtimes(W, a.T) * deficit / ca.mtimes(ca.mtimes(a, W), a.T)
    return ca.if_else(ca.logic_and(f_min > 0, deficit > 0), proj, u)


def transient_correction(corr, blend, s):
    """``(c0 + c1 (s - s0)) b(w)``, ``w = (s - s0) / width``, ``b = 1 - 3 w² + 2 w³`` on [0, 1] and
    0 after: with ``c0 = y(s0)`` and ``c1 = dy/ds(s0)`` of the uncorrected outputs at the start of
    single support, the corrected outputs and their rates are zero there and the correction is
    gone (C¹) by ``s0 + width`` — the post-impact error is not answered by a PD transient (whose
    accelerations slip the stance foot) but blended out along the phase, the correction of
    Morris & Grizzle, "Hybrid invariant manifolds in systems with impulse effects with
    application to periodic locomotion in bipedal robots" (IEEE Trans. Automatic Control, 2009).
    ``corr`` (nu, 2) = [c0, c1], ``blend`` (2,) = (s0, width); CasADi symbols."""
    return (corr[:, 0] + corr[:, 1] * (s - blend[0])) * fade_out((s - blend[0]) / blend[1])


def fade_out(w):
    """``1 - 3 w² + 2 w³`` on [0, 1], 1 before, 0 after (C¹; CasADi symbol)."""
    return ca.if_else(w < 0, 1.0, ca.if_else(w > 1, 0.0, 1 - 3 * w**2 + 2 * w**3))


def single_support_function(
    model,
    kind: str,
    shape: tuple,
    ff_shape: tuple,
    phase_variable: str,
    linearisation: str,
    stance: str = "foot1",
    memo: Memo | None = None,
) -> ca.Function:
    """``(q, v, anchor, theta_range, alpha, ff, kp, kd, umax, correction, blend, guard) ->
    (qdd, u, u_raw, f, y, ydot, s, points)``.

    ``alpha`` and ``ff`` are the curves' coefficient matrices of shapes ``shape`` and ``ff_shape``
    (:func:`~.bezier.curve` of ``kind``), ``theta_range`` = (θ+, θ−). ``correction`` (nu, 2) and
    ``blend`` = (s0, width) add the transient term of :func:`transient_correction` to the
    constraint (zeros: none). ``guard`` = (cone, load): ``cone`` > 0 keeps the stance foot
    inside that friction cone (:func:`cone_projection`), ``load`` > 0 keeps its normal force at
    least that many newtons (:func:`load_projection`, applied first); zeros: the plain law.
    ``memo``: the caller's store of built functions
    (None: built afresh).
    """
    key = ("single_support_law", model, kind, tuple(shape), tuple(ff_shape), phase_variable, linearisation, stance)
    return built(
        memo, key, lambda: _single_support(model, kind, shape, ff_shape, phase_variable, linearisation, stance)
    )


def _single_support(model, kind, shape, ff_shape, phase_variable, linearisation, stance) -> ca.Function:
    nq, nu = model.nq, model.nu
    q, v = ca.SX.sym("q", nq), ca.SX.sym("v", nq)
    anchor, th = ca.SX.sym("anchor", 2), ca.SX.sym("theta_range", 2)
    alpha, ff = ca.SX.sym("alpha", *shape), ca.SX.sym("ff", *ff_shape)
    kp, kd, umax = ca.SX.sym("kp", nu), ca.SX.sym("kd", nu), ca.SX.sym("umax", nu)
    _, ix, iy = root_indices(model)
    dx, dy = q[ix] - anchor[0], q[iy] - anchor[1]
    theta = dx if phase_variable == "hip_x" else ca.atan2(dx, dy)
    s = (theta - th[0]) / (th[1] - th[0])
    idx = [model.coordinate_index(n) for n in model.actuated_names]
    corr, blend = ca.SX.sym("correction", nu, 2), ca.SX.sym("blend", 2)
    guard = ca.SX.sym("guard", 2)
    y = ca.vertcat(*[q[i] for i in idx]) - bezier.curve(kind, alpha, s) - transient_correction(corr, blend, s)
    Jy = ca.jacobian(y, q)
    ydot = ca.mtimes(Jy, v)
    Jdv_y = ca.mtimes(ca.jacobian(ydot, q), v)
    a0, B, f0, F, pts = _affine_contact_dynamics(model, (stance,), q, v, anchor)
    D = ca.mtimes(Jy, B)
    pd = -kp * y - kd * ydot
    if linearisation == "exact":
        u = ca.solve(D, pd - ca.mtimes(Jy, a0) - Jdv_y)
    else:
        u = bezier.curve(kind, ff, s) + ca.solve(D, pd)
    u = cone_projection(load_projection(u, D, f0, F, guard[1]), D, f0, F, guard[0])
    us = _saturate(u, umax)
    qdd = a0 + ca.mtimes(B, us)
    f = f0 + ca.mtimes(F, us)
    return ca.Function(
        "single_support_law",
        [q, v, anchor, th, alpha, ff, kp, kd, umax, corr, blend, guard],
        [qdd, us, u, f, y, ydot, s, ca.vec(pts.T)],
        ["q", "v", "anchor", "theta_range", "alpha", "ff", "kp", "kd", "umax", "correction", "blend", "guard"],
        ["qdd", "u", "u_raw", "f", "y", "ydot", "s", "points"],
    )


def double_support_function(
    model,
    kind: str,
    shape: tuple,
    ff_shape: tuple,
    rear: str = "foot1",
    front: str = "foot2",
    memo: Memo | None = None,
) -> ca.Function:
    """``(sigma, q, v, anchors, T, alpha, ff, kp, kd, umax, correction, shift) -> (a0, B, f0, F,
    u_ls, null, y, ydot, points)``.

    ``sigma`` = time since heel strike / T (the planned double-support time); ``anchors`` =
    (rear x, rear y, front x, front y); ``alpha`` (3, degree + 1) base coordinates relative to
    the rear foot, ``ff`` (nu, degree + 1) torques. The tracked reference is
    ``r(σ) + (c0 + c1 σ) b(σ) + Δ (1 - b(σ))`` (:func:`transient_correction` over the whole
    double support, ``b = 1 - 3σ² + 2σ³``): with ``correction`` = [c0, c1] (3, 2), the base's
    error and its σ-rate just after heel strike, it starts at the post-impact state (no PD
    transient), and with ``shift`` = Δ (3,), how far the front foot landed from where the
    optimum put it, it ends at the optimum's liftoff state relative to the *front* foot (the
    next stance foot), where the next single support starts on its constraint. Zeros: the
    optimum's motion relative to the rear foot, in time. ``memo``: the caller's store of built
    functions (None: built afresh).
    """
    key = ("double_support_law", model, kind, tuple(shape), tuple(ff_shape), rear, front)
    return built(memo, key, lambda: _double_support(model, kind, shape, ff_shape, rear, front))


def _double_support(model, kind, shape, ff_shape, rear, front) -> ca.Function:
    nq, nu = model.nq, model.nu
    sig, T = ca.SX.sym("sigma"), ca.SX.sym("T")
    q, v = ca.SX.sym("q", nq), ca.SX.sym("v", nq)
    anchors = ca.SX.sym("anchors", 4)
    alpha, ff = ca.SX.sym("alpha", *shape), ca.SX.sym("ff", *ff_shape)
    kp, kd, umax = ca.SX.sym("kp", 3), ca.SX.sym("kd", 3), ca.SX.sym("umax", nu)
    corr, shift = ca.SX.sym("correction", 3, 2), ca.SX.sym("shift", 3)
    ia, ix, iy = root_indices(model)
    whole = ca.DM([0.0, 1.0])  # the blend spans the whole double support
    r = bezier.curve(kind, alpha, sig) + transient_correction(corr, whole, sig) + shift * (1 - fade_out(sig))
    rdot = ca.jacobian(r, sig) / T
    b = ca.vertcat(q[ia], q[ix] - anchors[0], q[iy] - anchors[1])
    bdot = ca.vertcat(v[ia], v[ix], v[iy])
    y, ydot = b - r, bdot - rdot
    a0, B, f0, F, pts = _affine_contact_dynamics(model, (rear, front), q, v, anchors)
    rows = np.zeros((3, nq))
    rows[0, ia], rows[1, ix], rows[2, iy] = 1.0, 1.0, 1.0
    CB = ca.mtimes(ca.DM(rows), B)
    uff = bezier.curve(kind, ff, sig)
    u = uff + ca.mtimes(CB.T, ca.solve(ca.mtimes(CB, CB.T), -kp * y - kd * ydot))
    null = _null_vector(CB) if nu == 4 else ca.DM.zeros(nu)
    return ca.Function(
        "double_support_law",
        [sig, q, v, anchors, T, alpha, ff, kp, kd, umax, corr, shift],
        [a0, B, f0, F, u, null, y, ydot, ca.vec(pts.T)],
        ["sigma", "q", "v", "anchors", "T", "alpha", "ff", "kp", "kd", "umax", "correction", "shift"],
        ["a0", "B", "f0", "F", "u_ls", "null", "y", "ydot", "points"],
    )


def _null_vector(A):
    """A vector spanning the null space of a 3 x 4 matrix (signed 3 x 3 minors: A n = 0)."""
    cols = [A[:, j] for j in range(4)]
    minors = []
    for j in range(4):
        rest = [cols[k] for k in range(4) if k != j]
        minors.append((-1) ** j * ca.det(ca.horzcat(*rest)))
    n = ca.vertcat(*minors)
    return n / ca.norm_2(n)


def friction_shift(f_base, f_null, mu: float) -> float:
    """The multiple z of the null-space torque that keeps every held foot's force
    ``f_base + z f_null`` (x, y per foot) inside the cone |f_t| <= mu f_n, closest to z = 0;
    if no z does, the z that maximises the smallest margin (a one-dimensional linear program).
    """
    rows_a, rows_b = [], []
    for i in range(0, len(f_base), 2):
        for sgn in (1.0, -1.0):
            rows_a.append(mu * f_base[i + 1] - sgn * f_base[i])
            rows_b.append(mu * f_null[i + 1] - sgn * f_null[i])
    a, b = np.array(rows_a), np.array(rows_b)
    lo = max([-ai / bi for ai, bi in zip(a, b) if bi > 0], default=-np.inf)
    hi = min([-ai / bi for ai, bi in zip(a, b) if bi < 0], default=np.inf)
    if np.all(a[b == 0] >= 0) and lo <= hi:
        return float(min(max(0.0, lo), hi))
    cands = [-(a[i] - a[j]) / (b[i] - b[j]) for i in range(len(a)) for j in range(len(a)) if b[i] != b[j]]
    return float(max(cands or [0.0], key=lambda z: float(np.min(a + b * z))))


def forces_admissible(f, mu: float, f_min: float, tol: float = 1e-9) -> bool:
    """Whether every held foot's force of ``f`` (x, y per foot) is inside its cone
    ``|f_t| <= mu f_n`` and carries at least ``f_min`` (N) of normal load."""
    f = np.asarray(f, float)
    return bool(np.all(np.abs(f[0::2]) <= mu * f[1::2] + tol) and np.all(f[1::2] >= f_min - tol))


def _contact_rows(f0, F, mu: float, f_min: float):
    """``(A, b)`` with ``A u >= b`` the cone sides and the load floor of every held foot for the
    forces ``f0 + F u`` (F: (2 k, nu))."""
    rows, rhs = [], []
    for i in range(0, len(f0), 2):
        for sgn in (1.0, -1.0):
            rows.append(mu * F[i + 1] - sgn * F[i])
            rhs.append(sgn * f0[i] - mu * f0[i + 1])
        rows.append(F[i + 1])
        rhs.append(f_min - f0[i + 1])
    return np.array(rows), np.array(rhs)


def load_distribution(u_ls, u_start, CB, f0, F, mu: float, f_min: float, limit) -> np.ndarray:
    """Double support as a torque distribution (a small quadratic program): the torque ``u``
    (nu,) closest to the law's ``u_ls`` in the base-acceleration metric,
    ``min |C B (u - u_ls)|² + 1e-6 |u - u_ls|²``, with every held foot inside its cone
    ``|f_t| <= mu f_n`` and loaded by at least ``f_min`` (N), ``f = f0 + F u``, and
    ``|u| <= limit``: the least squares of the base tracking under the contact constraints
    (the over-actuated double support of the five-link, Hardt et al. eq. 9–10 for the
    forces). Used when no multiple of the null-space torque (:func:`friction_shift`) keeps the
    rear foot loaded — after a heel strike that would pull it, the base tracking gives way
    instead of the foot. SciPy's SLSQP from ``u_start``; if it fails, ``u_start``.

    Shapes: ``u_ls, u_start`` (nu,), ``CB`` (3, nu), ``f0`` (2 k,), ``F`` (2 k, nu).
    """
    from scipy.optimize import minimize

    u_ls, u_start = np.asarray(u_ls, float), np.asarray(u_start, float)
    H = CB.T @ CB + 1e-6 * np.eye(len(u_ls))
    A, b = _contact_rows(np.asarray(f0, float), np.asarray(F, float), mu, f_min)
    lim = np.broadcast_to(np.asarray(limit, float), u_ls.shape)
    res = minimize(
        lambda u: (0.5 * (u - u_ls) @ H @ (u - u_ls), H @ (u - u_ls)),
        np.clip(u_start, -lim, lim),
        jac=True,
        method="SLSQP",
        bounds=list(zip(-lim, lim)),
        constraints=[dict(type="ineq", fun=lambda u: A @ u - b, jac=lambda u: A)],
        options=dict(maxiter=100, ftol=1e-10),
    )
    return np.asarray(res.x, float) if res.success else u_start


def plant_function(model, contacts: tuple[str, ...], memo: Memo | None = None) -> ca.Function:
    """``(q, v, u, anchors) -> (qdd, f, points)``: the plant's constrained dynamics with the
    actuator torques ``u`` (nu,) and the held ``contacts`` stabilised on ``anchors`` (2 k,).

    Used when the simulated biped differs from the controller's model (a mass error); otherwise
    the law's own accelerations (same model) are used. ``memo``: the caller's store of built
    functions (None: built afresh).
    """
    return built(memo, ("plant", model, tuple(contacts)), lambda: _plant(model, tuple(contacts)))


def _plant(model, contacts: tuple[str, ...]) -> ca.Function:
    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    u, anchors = ca.SX.sym("u", model.nu), ca.SX.sym("anchors", 2 * len(contacts))
    a0, B, f0, F, pts = _affine_contact_dynamics(model, contacts, q, v, anchors)
    return ca.Function(
        "plant",
        [q, v, u, anchors],
        [a0 + ca.mtimes(B, u), f0 + ca.mtimes(F, u), ca.vec(pts.T)],
        ["q", "v", "u", "anchors"],
        ["qdd", "f", "points"],
    )
