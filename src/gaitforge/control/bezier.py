"""Bézier polynomials for virtual constraints (Westervelt, Grizzle, Chevallereau, Choi & Morris,
*Feedback Control of Dynamic Bipedal Robot Locomotion*, 2007, ch. 6: the outputs are Bézier
polynomials of a normalised phase ``s`` in [0, 1]).

``b(s) = sum_k alpha_k C(M, k) s^k (1 - s)^(M - k)`` with coefficients ``alpha`` of shape
``(n_outputs, M + 1)``. Outside [0, 1] the polynomial is continued *linearly* with its end slope:
a phase that overshoots (the swing foot has not yet landed on a lower floor) then keeps the
last velocity of the motion instead of the polynomial's growing extrapolation. The same code
runs on NumPy arrays and on CasADi symbols (the closed-loop law differentiates it).
"""

from __future__ import annotations

from math import comb

import casadi as ca
import numpy as np

from ..errors import InputError


def _basis(s, degree: int):
    """Bernstein basis values (degree + 1,) at a scalar ``s`` (NumPy or CasADi)."""
    return [comb(degree, k) * s**k * (1 - s) ** (degree - k) for k in range(degree + 1)]


def _inside(alpha, s):
    degree = alpha.shape[1] - 1
    b = _basis(s, degree)
    if isinstance(s, (ca.SX, ca.MX)):
        return ca.mtimes(ca.DM(alpha) if isinstance(alpha, np.ndarray) else alpha, ca.vertcat(*b))
    return np.asarray(alpha) @ np.array(b)


def slope_coefficients(alpha):
    """Coefficients (n, M) of d b / d s (degree M - 1): ``M (alpha_{k+1} - alpha_k)``."""
    degree = alpha.shape[1] - 1
    return degree * (alpha[:, 1:] - alpha[:, :-1])


def evaluate(alpha, s):
    """b(s) (n,) for a scalar ``s``; linear continuation with the end slopes outside [0, 1].

    >>> a = np.array([[0.0, 1.0, 2.0]])          # the straight line b(s) = 2 s
    >>> float(evaluate(a, 0.25)[0]), float(evaluate(a, 1.5)[0]), float(evaluate(a, -1.0)[0])
    (0.5, 3.0, -2.0)
    """
    if alpha.shape[1] < 2:
        raise InputError("a Bézier polynomial needs degree >= 1")
    d = slope_coefficients(alpha)
    end0, end1 = alpha[:, 0], alpha[:, -1]
    if isinstance(s, (ca.SX, ca.MX)):
        a = ca.DM(alpha) if isinstance(alpha, np.ndarray) else alpha
        dd = ca.DM(d) if isinstance(d, np.ndarray) else d
        e0, e1 = a[:, 0], a[:, -1]
        lo = e0 + dd[:, 0] * s
        hi = e1 + dd[:, -1] * (s - 1)
        return ca.if_else(s < 0, lo, ca.if_else(s > 1, hi, _inside(a, s)))
    s = float(s)
    if s < 0:
        return end0 + d[:, 0] * s
    if s > 1:
        return end1 + d[:, -1] * (s - 1)
    return _inside(alpha, s)


def evaluate_many(alpha, s):
    """b at every entry of ``s`` (m,): an (m, n) array (NumPy only)."""
    return np.array([evaluate(alpha, si) for si in np.asarray(s, float)])


def fit(s, values, degree: int, fix_ends: bool = True, slopes=None):
    """Least-squares Bézier coefficients (n, degree + 1) through samples ``values`` (m, n) at ``s`` (m,).

    With ``fix_ends`` the first and last coefficients equal the values at the smallest and the
    largest ``s`` (a Bézier polynomial interpolates its end coefficients), so the fitted
    constraint starts and ends exactly where the optimum does (the impact maps are applied there).
    ``slopes`` = (d/ds at s = 0, d/ds at s = 1), each (n,), fixes the second and the
    second-to-last coefficients too (``b'(0) = M (alpha_1 - alpha_0)``): the optimum's own start
    velocity then lies on the constraint surface (y = 0 and ẏ = 0), the condition Westervelt et
    al. (ch. 6) impose for the invariance of the zero dynamics through the impact.
    """
    s = np.asarray(s, float)
    values = np.asarray(values, float)
    if values.ndim == 1:
        values = values[:, None]
    if degree < 1 or len(s) < degree + 1:
        raise InputError(f"a Bézier fit of degree {degree} needs at least {degree + 1} samples, got {len(s)}")
    B = np.array([_basis(si, degree) for si in s])
    if not fix_ends:
        return np.linalg.lstsq(B, values, rcond=None)[0].T
    i0, i1 = int(np.argmin(s)), int(np.argmax(s))
    head, tail = [values[i0]], [values[i1]]
    if slopes is not None:
        if degree < 4:
            raise InputError("a Bézier fit with fixed end slopes needs degree >= 4")
        head.append(values[i0] + np.asarray(slopes[0], float) / degree)
        tail.insert(0, values[i1] - np.asarray(slopes[1], float) / degree)
    k0, k1 = len(head), len(tail)
    rhs = values - B[:, :k0] @ np.array(head) - B[:, degree + 1 - k1 :] @ np.array(tail)
    inner = np.linalg.lstsq(B[:, k0 : degree + 1 - k1], rhs, rcond=None)[0]
    return np.vstack([*head, inner, *tail]).T


def composite(knots, values, slopes) -> np.ndarray:
    """Pack a composite cubic Bézier curve: one cubic segment per knot interval, C¹, through
    ``values`` (n, m+1) with derivatives ``slopes`` (n, m+1) at ``knots`` (m+1,) — the control
    points of segment k are v_k, v_k + h m_k / 3, v_{k+1} - h m_{k+1} / 3, v_{k+1}.

    Returns the (1 + 2 n, m + 1) matrix [knots; values; slopes] that :func:`curve` reads.
    """
    knots = np.asarray(knots, float)
    if knots.ndim != 1 or len(knots) < 2 or np.any(np.diff(knots) <= 0):
        raise InputError("a composite Bézier curve needs at least two increasing knots")
    return np.vstack([knots[None, :], np.atleast_2d(values), np.atleast_2d(slopes)])


def _segment(P, k, s, n):
    s0, s1 = P[0, k], P[0, k + 1]
    h = s1 - s0
    tau = (s - s0) / h
    v0, v1 = P[1 : 1 + n, k], P[1 : 1 + n, k + 1]
    m0, m1 = P[1 + n :, k], P[1 + n :, k + 1]
    c = (v0, v0 + h * m0 / 3, v1 - h * m1 / 3, v1)
    b = _basis(tau, 3)
    return c[0] * b[0] + c[1] * b[1] + c[2] * b[2] + c[3] * b[3]


def composite_quintic(knots, values, slopes, curvatures) -> np.ndarray:
    """Pack a composite quintic Bézier curve: one quintic segment per knot interval, C², through
    ``values`` (n, m+1) with first and second derivatives ``slopes``, ``curvatures`` (n, m+1) at
    ``knots`` (m+1,) — the quintic Hermite segment; its control points are v_k, v_k + h m_k / 5,
    v_k + 2 h m_k / 5 + h² c_k / 20, and symmetrically from the right end.

    Returns the (1 + 3 n, m + 1) matrix [knots; values; slopes; curvatures] that :func:`curve`
    reads with ``kind="quintic"``.
    """
    P = composite(knots, values, slopes)
    c = np.atleast_2d(np.asarray(curvatures, float))
    if c.shape != ((P.shape[0] - 1) // 2, P.shape[1]):
        raise InputError("a composite quintic curve needs one curvature per value")
    return np.vstack([P, c])


def _segment5(P, k, s, n):
    s0, s1 = P[0, k], P[0, k + 1]
    h = s1 - s0
    tau = (s - s0) / h
    v0, v1 = P[1 : 1 + n, k], P[1 : 1 + n, k + 1]
    m0, m1 = P[1 + n : 1 + 2 * n, k], P[1 + n : 1 + 2 * n, k + 1]
    c0, c1 = P[1 + 2 * n :, k], P[1 + 2 * n :, k + 1]
    c = (
        v0,
        v0 + h * m0 / 5,
        v0 + 2 * h * m0 / 5 + h * h * c0 / 20,
        v1 - 2 * h * m1 / 5 + h * h * c1 / 20,
        v1 - h * m1 / 5,
        v1,
    )
    b = _basis(tau, 5)
    out = c[0] * b[0]
    for j in range(1, 6):
        out = out + c[j] * b[j]
    return out


def curve(kind: str, P, s):
    """Evaluate a ``"bezier"`` (P = alpha), ``"composite"`` (P from :func:`composite`) or
    ``"quintic"`` (P from :func:`composite_quintic`) curve at ``s``; all continue linearly with
    the end slope outside their knot range. NumPy or CasADi ``s``."""
    if kind == "bezier":
        return evaluate(P, s)
    rows = 3 if kind == "quintic" else 2
    seg = _segment5 if kind == "quintic" else _segment
    n = (P.shape[0] - 1) // rows
    m = P.shape[1] - 1
    if isinstance(s, (ca.SX, ca.MX)):
        P = ca.DM(P) if isinstance(P, np.ndarray) else P
        out = P[1 : 1 + n, 0] + P[1 + n : 1 + 2 * n, 0] * (s - P[0, 0])
        for k in range(m):
            out = ca.if_else(s >= P[0, k], seg(P, k, s, n), out)
        return ca.if_else(s > P[0, m], P[1 : 1 + n, m] + P[1 + n : 1 + 2 * n, m] * (s - P[0, m]), out)
    s = float(s)
    if s < P[0, 0]:
        return P[1 : 1 + n, 0] + P[1 + n : 1 + 2 * n, 0] * (s - P[0, 0])
    if s > P[0, m]:
        return P[1 : 1 + n, m] + P[1 + n : 1 + 2 * n, m] * (s - P[0, m])
    k = min(int(np.searchsorted(P[0], s, side="right")) - 1, m - 1)
    return seg(P, k, s, n)
