"""Equations of motion of the Khan & Chen bipeds: linearised J, K_o, G_o and exact torques.

Implements eq. 2 (two-link) and eq. 3 (four-link):
``J q'' + mu J q' + (K_o + G_o) q = T_c(q, q') + T_k(q) + u``.
``J``, ``K_o``, ``G_o`` come from the small-angle Euler–Lagrange equations of the geometry in
:mod:`gaitforge.oscillation.params` (derivation in ``docs/khan_chen.md``); ``T_c`` and ``T_k``
are the paper's exact nonlinear torques.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .params import FourLinkParams, Params, TwoLinkParams


def gravity(p: Params) -> float:
    """Gravitational acceleration; the paper's ``g_o`` is ``g/2`` (Table I, 4.9 N/(kg rad))."""
    return 2.0 * p.g_o


def leg_link_matrices(m_s, c_s, I_s, m_t, c_t, I_t, L_t, g):
    """Linearised inertia and gravity of one two-link leg hanging from a fixed hip.

    Shank (mass ``m_s``, centre ``c_s`` below the knee, own inertia ``I_s``) below a thigh
    (``m_t``, ``c_t``, ``I_t``, length ``L_t``); coordinates ``(shank, thigh)`` absolute angles.
    Returns ``(J, G)`` (2×2): ``T = ½ q'ᵀ J q'``, ``V ≈ ½ qᵀ G q``.

    >>> J, G = leg_link_matrices(1.0, 0.5, 0.0, 20.0, 0.25, 0.0, 0.5, 9.8)
    >>> J.tolist(), G.round(6).tolist()
    ([[0.25, 0.25], [0.25, 1.5]], [[4.9, 0.0], [0.0, 53.9]])
    """
    J = np.array(
        [[m_s * c_s**2 + I_s, m_s * c_s * L_t], [m_s * c_s * L_t, m_t * c_t**2 + I_t + m_s * L_t**2]]
    )
    G = np.diag([m_s * g * c_s, (m_t * c_t + m_s * L_t) * g])
    return J, G


def difference_operator(n: int) -> np.ndarray:
    """``D`` with ``(D q)_i = q_i - q_{i+1}``: the relative joint angles of a chain.

    >>> difference_operator(3).tolist()
    [[1.0, -1.0, 0.0], [0.0, 1.0, -1.0]]
    """
    D = np.zeros((n - 1, n))
    for i in range(n - 1):
        D[i, i], D[i, i + 1] = 1.0, -1.0
    return D


def linear_matrices(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(J, K_o, G_o)`` of eq. 2 or eq. 3 for the parameters ``p``.

    >>> J, K, G = linear_matrices(TwoLinkParams(m=4.0, l=1.0, eps=0.05, alpha=0.7))
    >>> J.tolist(), K.tolist(), G.tolist()
    ([[1.0, 0.0], [0.0, 1.0]], [[50.0, -50.0], [-50.0, 50.0]], [[19.6, 0.0], [0.0, 19.6]])
    """
    try:
        J, K, G = _linear_matrices(p)
    except OverflowError:
        raise InputError(f"{p.name}: parameters overflow the linearised matrices "
                         "(a length or mass far out of scale)") from None
    return _checked(p, J, K, G)


def _checked(p: Params, J, K, G):
    """Refuse matrices eq. 5 cannot use: non-finite entries, or a J that is not numerically
    positive definite (a mass or length so small that the inertia is lost to round-off)."""
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(K)) and np.all(np.isfinite(G))):
        raise InputError(f"{p.name}: parameters give non-finite linearised matrices "
                         "(a length or mass far out of scale)")
    eig = np.linalg.eigvalsh(J)
    if not eig[0] > 1e-12 * eig[-1]:
        raise InputError(
            f"{p.name}: the inertia matrix J is singular (condition number above 1e12); "
            "a mass, length or b is too small compared with the others"
        )
    return J, K, G


def _linear_matrices(p: Params):
    g = gravity(p)
    if isinstance(p, TwoLinkParams):
        c, I_own = (p.l / 2, 0.0) if p.mass_layout == "point" else (p.l / 2, p.m * p.l**2 / 12)
        J = (p.m * c**2 + I_own) * np.eye(2)
        G = p.m * g * c * np.eye(2)
    elif isinstance(p, FourLinkParams):
        half = p.l / 2
        if p.mass_layout == "point":
            Jl, Gl = leg_link_matrices(p.m1, half, 0.0, p.m2, p.b, 0.0, half, g)
        else:
            Jl, Gl = leg_link_matrices(p.m1, half / 2, p.m1 * half**2 / 12,
                                       p.m2, half / 2, p.m2 * half**2 / 12, half, g)
        # right leg: (thigh R, shank R) order is the mirror of (shank L, thigh L)
        P = np.array([[0.0, 1.0], [1.0, 0.0]])
        J = np.zeros((4, 4))
        G = np.zeros((4, 4))
        J[:2, :2], G[:2, :2] = Jl, Gl
        J[2:, 2:], G[2:, 2:] = P @ Jl @ P, P @ Gl @ P
    else:  # pragma: no cover - guarded by the type
        raise TypeError(type(p))
    n = J.shape[0]
    if p.spring_layout == "relative":
        D = difference_operator(n)
        K = p.k_o * D.T @ D
    else:
        K = p.k_o * np.eye(n)
    return J, K, G


def contact_coordinates(p: Params) -> tuple[tuple[int, int], ...]:
    """``(i, j)`` pairs: torque on ``q_i`` from the foot whose height uses ``q_i`` and ``q_j``."""
    if isinstance(p, TwoLinkParams):
        return ((0, 0), (1, 1))
    return ((0, 1), (3, 2))


def foot_height(p: Params, qi, qj):
    """``h`` of section II: ``l(1 - cos q_i)`` (two-link), ``l - ½l cos q_i - ½l cos q_j`` (four-link)."""
    if isinstance(p, TwoLinkParams):
        return p.l * (1.0 - np.cos(qi))
    return p.l - 0.5 * p.l * np.cos(qi) - 0.5 * p.l * np.cos(qj)


def contact_force(p: Params, qi, qj):
    """``phi = -gamma min(h - eps l, 0)``: the spring's normal force, zero above ``eps l``."""
    return -p.gamma * np.minimum(foot_height(p, qi, qj) - p.eps * p.l, 0.0)


def stance_switch(qdot):
    """``c(x) = max(-sign x, 0)``: 1 while the leg moves backward (stance), else 0."""
    return (np.asarray(qdot) < 0).astype(float)


def contact_torque(p: Params, q, qdot, stance=None):
    """Exact ``T_c(q, q')`` of eq. 2/3 (vectorised: ``q`` of shape ``(n, ...)``).

    ``stance`` optionally overrides ``c(q')`` per contact coordinate (used by the simulator,
    which holds the switch constant between events).

    >>> p = TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.7)
    >>> T = contact_torque(p, np.array([0.1, -0.1]), np.array([-1.0, 1.0]))
    >>> round(float(T[0]), 4), float(abs(T[1]))   # left in stance (moving back), right swinging
    (22.4646, 0.0)
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    T = np.zeros(np.broadcast_shapes(q.shape, qdot.shape))
    for k, (i, j) in enumerate(contact_coordinates(p)):
        c = stance_switch(qdot[i]) if stance is None else stance[k]
        T[i] = p.l * np.sin(q[i]) * contact_force(p, q[i], q[j]) * c
    return T


def knee_angles(q):
    """Signed knee angles ``(q1 - q2, q4 - q3)``: positive = shank ahead of thigh (hyperextension)."""
    q = np.asarray(q, dtype=float)
    return np.array([q[0] - q[1], q[3] - q[2]])


def knee_torque(p: FourLinkParams, q, sign: float = -1.0, engaged=None):
    """Knee-cap torque ``T_k`` of eq. 3 on the shanks.

    ``sign=+1`` is the paper as printed (``+F_n`` once ``q1 >= q2``, which drives the knee
    further into hyperextension); ``sign=-1`` (default) is the restoring knee cap. ``engaged``
    optionally overrides the relay state per knee.
    """
    q = np.asarray(q, dtype=float)
    T = np.zeros(q.shape)
    on = (knee_angles(q) >= 0) if engaged is None else np.asarray(engaged, dtype=bool)
    T[0] = sign * p.F_n * on[0]
    T[3] = sign * p.F_n * on[1]
    return T


def mode_shape(p: Params, beta: float | None = None) -> np.ndarray:
    """``z = alpha [1, -1]`` or ``alpha [1, beta, -beta, -1]`` (section III).

    >>> mode_shape(FourLinkParams(m1=1.36, l=1.0, eps=0.05), 0.5).tolist()
    [0.789, 0.3945, -0.3945, -0.789]
    """
    if isinstance(p, TwoLinkParams):
        return p.alpha * np.array([1.0, -1.0])
    if beta is None:
        raise ValueError("the four-link mode shape needs beta")
    return p.alpha * np.array([1.0, beta, -beta, -1.0])


def link_points(p: Params, q) -> np.ndarray:
    """Joint positions for drawing: ``(legs, points, 2)`` from hip to foot, hip at the origin.

    >>> link_points(TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.7), [0.0, 0.0]).tolist()
    [[[0.0, 0.0], [0.0, -1.0]], [[0.0, 0.0], [0.0, -1.0]]]
    """
    q = np.asarray(q, dtype=float)
    if isinstance(p, TwoLinkParams):
        return np.array([[[0.0, 0.0], [p.l * np.sin(a), -p.l * np.cos(a)]] for a in q[:2]])
    legs = []
    for shank, thigh in ((0, 1), (3, 2)):
        knee = 0.5 * p.l * np.array([np.sin(q[thigh]), -np.cos(q[thigh])])
        foot = knee + 0.5 * p.l * np.array([np.sin(q[shank]), -np.cos(q[shank])])
        legs.append([[0.0, 0.0], knee, foot])
    return np.array(legs)
