"""The Reduced Dynamics Algorithm (Hardt et al., Appendices 2–3, eqs. (12)–(16)).

With contact points held at fixed ground positions ("anchors"), the biped moves on a constraint
manifold. Its independent coordinates ξ are

* the base (torso) angle φ,
* the base frame origin (the hip) in polar coordinates (r, θ) about the first held contact
  point: hip = anchor_1 + r (cos θ, sin θ) — θ counterclockwise from the +x axis, so θ ≈ π/2
  with the hip above the foot (section 3.5: the leg-length constraint becomes the box r ≤ r_max),
* every other coordinate except the hip and knee of each held leg (single support, five-link:
  the swing leg's h2, k2 → 5 DOF; double support → 3 DOF).

The dependent hip and knee of each held leg follow from the two-link inverse kinematics of
Hardt et al., eqs. (14)–(16) (knee bent with k ≤ 0, the minus sign of eq. (15)), their
velocities from the contact condition J_c v = 0 (Hardt et al., eq. (13):
v_2 = -J_{c,2}^{-1} J_{c,1} v_1; the paper obtains the same unique solution with its Collision
Algorithm). The algorithm (Appendix 2): given ξ, ξ̇ and torques,
(1) recover (q, v), (2) solve the Contact Algorithm for qdd, (3) read ξ̈ off qdd — no reduced
mass matrix is formed. :func:`reduced_dynamics_eq12` builds the explicit reduced dynamics (Hardt et al., eq. (12))
X^T M X ξ̈ = X^T (tau - h - M Ẋ ξ̇) with X = dq/dξ by automatic differentiation, an independent
route used to check the algorithm.

A held leg must be a two-link chain: a thigh on a revolute joint of the floating base, a shank on
a revolute joint at (0, -a1) of the thigh, the contact point at (0, -a2) of the shank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from gaitforge.errors import InputError
from gaitforge.memo import Memo, built
from gaitforge.multibody._backend import CASADI, NUMPY, as_contacts, evaluate, generalized_forces, register
from gaitforge.multibody.contact import contact_terms, solve_contact
from gaitforge.multibody.kinematics import forward_pass, point_jacobian_rows, world_columns


@dataclass(frozen=True)
class Leg:
    """A held two-link leg: contact name, q indices of hip and knee, link lengths a1, a2."""

    contact: str
    hip: int
    knee: int
    a1: float
    a2: float
    hip_offset: tuple[float, float]


@dataclass(frozen=True)
class ReducedCoordinates:
    """Independent coordinates of ``model`` with ``contacts`` held (see module docstring).

    ``names`` lists ξ; ``independent`` the q index of each ξ entry (-1 for r and θ, which
    replace the base x and y).

    >>> from gaitforge.models import five_link
    >>> reduced_coordinates(five_link(), "foot1").names
    ('phi', 'r', 'theta', 'h2', 'k2')
    >>> reduced_coordinates(five_link(), ["foot1", "foot2"]).names
    ('phi', 'r', 'theta')
    """

    model: object
    contacts: tuple[str, ...]
    legs: tuple[Leg, ...]
    names: tuple[str, ...]
    independent: tuple[int, ...]

    @property
    def n(self) -> int:
        return len(self.names)


def _leg(model, contact: str) -> Leg:
    c = model.contact(contact)
    bad = (f"reduced coordinates: contact {contact!r} is not the tip of a two-link leg "
           "(thigh on the base, shank, point on the shank axis)")
    s = model.body_index(c.body)
    t = model.parent_index[s]
    if t < 0 or model.parent_index[t] != 0:
        raise InputError(bad)
    shank, thigh = model.bodies[s], model.bodies[t]
    if shank.joint.type != "revolute" or thigh.joint.type != "revolute" or shank.joint.angle or thigh.joint.angle:
        raise InputError(bad)
    kx, ky = shank.joint.position
    px, py = c.position
    if abs(kx) > 1e-12 or abs(px) > 1e-12 or not (ky < 0 and py < 0):
        raise InputError(bad)
    return Leg(contact, model.q_index[t][0], model.q_index[s][0], -ky, -py, tuple(thigh.joint.position))


def _reduced(model, contacts: tuple[str, ...]) -> ReducedCoordinates:
    root = model.bodies[0]
    if root.joint.type != "floating":
        raise InputError("reduced coordinates need a floating base (the torso) as the root body")
    if not 1 <= len(contacts) <= 2:
        raise InputError("reduced coordinates: hold one contact point (single support) or two (double support)")
    legs = tuple(_leg(model, c) for c in contacts)
    dependent = {i for leg in legs for i in (leg.hip, leg.knee)}
    if len(dependent) != 2 * len(legs):
        raise InputError(f"reduced coordinates: contacts {contacts!r} lie on the same leg")
    b0, bx, by = model.q_index[0]
    names, idx = [model.joint_names[b0], "r", "theta"], [b0, -1, -1]
    for k, name in enumerate(model.joint_names):
        if k not in (b0, bx, by) and k not in dependent:
            names.append(name)
            idx.append(k)
    return ReducedCoordinates(model, contacts, legs, tuple(names), tuple(idx))


def reduced_coordinates(model, contacts) -> ReducedCoordinates:
    """The independent coordinates ξ of ``model`` with ``contacts`` (one or two names) held.

    Hardt et al., Appendices 2–3; the choice is given in the module docstring.
    """
    return _reduced(model, as_contacts(model, contacts))


# ---- two-link inverse kinematics (Hardt et al., eqs. (14)–(16)) ---------------------------
def _two_link(B, x, y, a1, a2):
    D = (x * x + y * y - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    if not B.symbolic and not abs(D) <= 1.0:
        raise InputError(f"inverse kinematics: the foot is {math.hypot(x, y):.4g} m from the hip, "
                         f"outside the leg's reach [{abs(a1 - a2):.4g}, {a1 + a2:.4g}] m")
    th2 = B.atan2(-B.sqrt(1 - D * D), D)
    th1 = B.atan2(y, x) - B.atan2(a2 * B.sin(th2), a1 + a2 * B.cos(th2))
    return th1, th2


def two_link_ik(x, y, a1, a2):
    """Joint angles (θ1, θ2) of a two-link arm from the origin to (x, y) (Hardt et al., eqs. (14)–(16)).

    θ1 is the first link's angle from the +x axis, θ2 the second link's angle relative to
    the first, on the branch sin θ2 ≤ 0 (the knee bends one way, Hardt et al., eq. (15)). Raises
    :class:`~gaitforge.errors.InputError` when (x, y) is out of reach (|D| > 1, numeric input).

    >>> th1, th2 = two_link_ik(0.0, -0.9, 0.5, 0.5)
    >>> x = 0.5 * np.cos(th1) + 0.5 * np.cos(th1 + th2)
    >>> y = 0.5 * np.sin(th1) + 0.5 * np.sin(th1 + th2)
    >>> round(float(x), 12) + 0.0, round(float(y), 12), bool(th2 < 0)
    (0.0, -0.9, True)
    """
    sym = any(isinstance(a, (ca.SX, ca.MX)) for a in (x, y))
    return _two_link(CASADI if sym else NUMPY, x, y, float(a1), float(a2))


# ---- coordinate maps -----------------------------------------------------------------------
def _positions(B, rc, xi, anchors):
    model = rc.model
    q = [0.0] * model.nq
    b0, bx, by = model.q_index[0]
    j0 = model.bodies[0].joint
    phi, r, th = xi[0], xi[1], xi[2]
    ox, oy = anchors[0] + r * B.cos(th), anchors[1] + r * B.sin(th)
    q[b0], q[bx], q[by] = phi, ox - j0.position[0], oy - j0.position[1]
    for k, val in zip(rc.independent[3:], xi[3:]):
        q[k] = val
    base = j0.angle + phi
    cb, sb = B.cos(base), B.sin(base)
    for n, leg in enumerate(rc.legs):
        hx = ox + cb * leg.hip_offset[0] - sb * leg.hip_offset[1]
        hy = oy + sb * leg.hip_offset[0] + cb * leg.hip_offset[1]
        th1, th2 = _two_link(B, anchors[2 * n] - hx, anchors[2 * n + 1] - hy, leg.a1, leg.a2)
        rel = th1 + math.pi / 2 - base  # thigh frame angle (0 = along -y) relative to the base
        q[leg.hip] = B.atan2(B.sin(rel), B.cos(rel))
        q[leg.knee] = th2
    return q


def _velocities(B, rc, q, xi, xid):
    """Full v from ξ̇: base rates from the polar rates, held legs from J_c v = 0 (Hardt et al., eq. (13))."""
    model = rc.model
    v = [0.0] * model.nq
    b0, bx, by = model.q_index[0]
    r, th = xi[1], xi[2]
    c, s = B.cos(th), B.sin(th)
    v[b0] = xid[0]
    v[bx] = xid[1] * c - r * s * xid[2]
    v[by] = xid[1] * s + r * c * xid[2]
    for k, val in zip(rc.independent[3:], xid[3:]):
        v[k] = val
    fk = forward_pass(B, model, q)
    cols = world_columns(model, fk)
    for leg in rc.legs:
        cp = model.contact(leg.contact)
        jx, jy = point_jacobian_rows(model, fk, cols, model.body_index(cp.body), cp.position)
        bx_ = -sum(jx[k] * v[k] for k in range(model.nq) if k not in (leg.hip, leg.knee))
        by_ = -sum(jy[k] * v[k] for k in range(model.nq) if k not in (leg.hip, leg.knee))
        a, b, cc, d = jx[leg.hip], jx[leg.knee], jy[leg.hip], jy[leg.knee]
        det = a * d - b * cc
        v[leg.hip] = (d * bx_ - b * by_) / det
        v[leg.knee] = (a * by_ - cc * bx_) / det
    return v


def _sizes(model, contacts):
    rc = _reduced(model, contacts)
    return (rc.n, rc.n, 2 * len(contacts))


@register("full_state", ("xi", "xi_dot", "anchors"), _sizes, ("q", "v"))
def _full_state(B, model, contacts, xi, xid, anchors):
    rc = _reduced(model, contacts)
    q = _positions(B, rc, xi, anchors)
    return B.vector(q), B.vector(_velocities(B, rc, q, xi, xid))


@register("reduced_state", ("q", "v", "anchors"), lambda m, c: (m.nq, m.nq, 2 * len(c)), ("xi", "xi_dot"))
def _reduced_state(B, model, contacts, q, v, anchors):
    rc = _reduced(model, contacts)
    b0, bx, by = model.q_index[0]
    j0 = model.bodies[0].joint
    dx, dy = q[bx] + j0.position[0] - anchors[0], q[by] + j0.position[1] - anchors[1]
    r2 = dx * dx + dy * dy
    r = B.sqrt(r2)
    xi = [q[b0], r, B.atan2(dy, dx)] + [q[k] for k in rc.independent[3:]]
    xid = [v[b0], (dx * v[bx] + dy * v[by]) / r, (dx * v[by] - dy * v[bx]) / r2] + [v[k] for k in rc.independent[3:]]
    return B.vector(xi), B.vector(xid)


def _rda_sizes(model, contacts):
    rc = _reduced(model, contacts)
    return (rc.n, rc.n, model.nq, 2 * len(contacts))


@register("reduced_forward_dynamics", ("xi", "xi_dot", "tau", "anchors"), _rda_sizes, ("xi_ddot", "f_c"))
def _rda(B, model, contacts, xi, xid, tau, anchors):
    rc = _reduced(model, contacts)
    # step 1: dependent positions (Hardt et al., eqs. (14)–(16)) and velocities (Hardt et al., eq. (13))
    q = _positions(B, rc, xi, anchors)
    v = _velocities(B, rc, q, xi, xid)
    # step 2: the Contact Algorithm (Hardt et al., eqs. (9)–(10))
    M, h, J, bias = contact_terms(B, model, contacts, q, v)
    rhs = B.vector([t - hh for t, hh in zip(tau, h)])
    qdd, f = solve_contact(B, M, rhs, J, B.vector(bias), 2 * len(contacts), model.dof_parent)
    qdd = B.tolist(qdd)
    # step 3: read the independent accelerations off qdd (polar coordinates of the hip)
    b0, bx, by = model.q_index[0]
    r, th, rd, thd = xi[1], xi[2], xid[1], xid[2]
    c, s = B.cos(th), B.sin(th)
    ax, ay = qdd[bx], qdd[by]
    rdd = c * ax + s * ay + r * thd * thd
    thdd = (-s * ax + c * ay - 2 * rd * thd) / r
    return B.vector([qdd[b0], rdd, thdd] + [qdd[k] for k in rc.independent[3:]]), f


# ---- public API ------------------------------------------------------------------------------
def full_state(model, contacts, xi, xi_dot, anchors):
    """(q, v) from the independent coordinates ξ, ξ̇ (Reduced Dynamics Algorithm, step 1).

    Hardt et al., Appendix 2, step 1: dependent positions by eqs. (14)–(16), dependent
    velocities by eq. (13).

    Parameters
    ----------
    model : Model
        The multibody model (:class:`~gaitforge.multibody.model.Model`).
    contacts : str or sequence of str
        The k held contact points (one: single support, two: double support).
    xi, xi_dot : array_like, shape (n,)
        Independent coordinates and their rates, ``n = reduced_coordinates(model, contacts).n``.
    anchors : array_like, shape (2k,)
        Ground positions of the held points (x, y per point).

    Returns
    -------
    q, v : ndarray or casadi expression, shape (nq,) each
        The full state; the held points sit at ``anchors`` with zero velocity.
    """
    rc = reduced_coordinates(model, contacts)
    return evaluate(model, "full_state", (rc.contacts,), xi, xi_dot, anchors)


def reduced_state(model, contacts, q, v, anchors):
    """(ξ, ξ̇) of a full state (q, v) that satisfies the contact constraints.

    The inverse of :func:`full_state`: ``q``, ``v`` of shape (nq,), ``anchors`` (2k,); returns
    ξ and ξ̇ of shape (n,).
    """
    rc = reduced_coordinates(model, contacts)
    return evaluate(model, "reduced_state", (rc.contacts,), q, v, anchors)


def reduced_forward_dynamics(model, contacts, xi, xi_dot, tau, anchors):
    """Reduced Dynamics Algorithm (Hardt et al., Appendix 2): torques -> accelerations ξ̈.

    Step 1 recovers (q, v) (:func:`full_state`), step 2 solves the Contact Algorithm
    (:func:`~gaitforge.multibody.constrained_dynamics`, Hardt et al., eqs. (9)–(10)), step 3
    reads ξ̈ off q̈; no reduced mass matrix is formed. The state derivative of the reduced ODE
    is (ξ̇, ξ̈).

    Parameters
    ----------
    model : Model
        The multibody model (:class:`~gaitforge.multibody.model.Model`).
    contacts : str or sequence of str
        The k held contact points (one: single support, two: double support).
    xi, xi_dot : array_like, shape (n,)
        Independent coordinates and their rates.
    tau : array_like, shape (nq,) or (nu,)
        Generalised forces, or actuator torques mapped through ``model.actuation``.
    anchors : array_like, shape (2k,)
        Ground positions of the held points.

    Returns
    -------
    xi_ddot : ndarray or casadi expression, shape (n,)
        Independent accelerations.
    f_c : ndarray or casadi expression, shape (2k,)
        World-frame contact forces on the held points.

    >>> import numpy as np
    >>> from gaitforge.models import five_link
    >>> xi = np.array([0.05, 0.95, np.pi / 2 + 0.1, 0.4, -0.3])
    >>> xdd, f = reduced_forward_dynamics(five_link(), "foot1", xi, np.zeros(5), np.zeros(4), [0.0, 0.0])
    >>> xdd.shape, f.shape
    ((5,), (2,))
    """
    rc = reduced_coordinates(model, contacts)
    tau = generalized_forces(model, tau, "reduced_forward_dynamics")
    return evaluate(model, "reduced_forward_dynamics", (rc.contacts,), xi, xi_dot, tau, anchors)


def eq12_function(model, contacts) -> ca.Function:
    """``casadi.Function (xi, xi_dot, tau, anchors) -> (xi_ddot, M_xi, X)`` of Hardt et al., eq. (12)
    (see :func:`reduced_dynamics_eq12`), built afresh: a caller evaluating it often keeps it."""
    rc = _reduced(model, as_contacts(model, contacts))
    xi, xid = ca.SX.sym("xi", rc.n), ca.SX.sym("xi_dot", rc.n)
    tau, anc = ca.SX.sym("tau", model.nq), ca.SX.sym("anchors", 2 * len(contacts))
    q = CASADI.vector(_positions(CASADI, rc, CASADI.tolist(xi), CASADI.tolist(anc)))
    X = ca.jacobian(q, xi)
    v = ca.mtimes(X, xid)
    Xdot_xid = ca.jtimes(v, xi, xid)
    from gaitforge.multibody._backend import casadi_function

    M = casadi_function(model, "mass_matrix")(q)
    h = casadi_function(model, "bias_forces")(q, v)
    Mxi = ca.mtimes([X.T, M, X])
    rhs = ca.mtimes(X.T, tau - h - ca.mtimes(M, Xdot_xid))
    return ca.Function("reduced_eq12", [xi, xid, tau, anc], [ca.solve(Mxi, rhs), Mxi, X])


def reduced_dynamics_eq12(model, contacts, xi, xi_dot, tau, anchors, memo: Memo | None = None):
    """ξ̈ from the explicit reduced dynamics of Hardt et al., eq. (12).

    M_ξ ξ̈ = X^T (tau - h - M Ẋ ξ̇) with M_ξ = X^T M X and X = dq/dξ by automatic
    differentiation. Slower than :func:`reduced_forward_dynamics`; it exists as the independent
    route that checks the algorithm (and to expose M_ξ). Arguments as
    :func:`reduced_forward_dynamics`; ``memo`` (a :class:`gaitforge.memo.Memo`) keeps the
    built :func:`eq12_function` for repeated calls.

    Returns
    -------
    xi_ddot : shape (n,)
    M_xi : shape (n, n)
    X : shape (nq, n)
    """
    rc = reduced_coordinates(model, contacts)
    tau = generalized_forces(model, tau, "reduced_dynamics_eq12")
    f = built(memo, ("reduced_eq12", model, rc.contacts), lambda: eq12_function(model, rc.contacts))
    args = (xi, xi_dot, tau, anchors)
    if any(isinstance(a, (ca.SX, ca.MX)) for a in args):
        return f(*args)
    q, _ = full_state(model, rc.contacts, xi, xi_dot, anchors)  # numeric reach check (InputError)
    out = f(*[np.asarray(a, dtype=float).ravel() for a in args])
    return np.array(out[0]).ravel(), np.array(out[1]), np.array(out[2])
