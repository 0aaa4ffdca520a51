"""Multi-phase Hermite–Simpson direct collocation, solved by IPOPT through CasADi.

This is the transcription DIRCOL uses (von Stryk 1993, cited as [15] in Hardt et al., *Obtaining
Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal Control*, section
5; see also [Kelly2017] in docs/references.md): on every interval the state is a cubic Hermite polynomial fixed by the
values and the dynamics at both knots, the control is linear between knots, and the cubic is
required to satisfy the dynamics at the interval's midpoint (Simpson's rule). Each phase has
its own mesh; phases are joined by boundary constraints the caller writes.

Notes
-----
Dimensions (per phase ``i``): ``nx`` states, ``nu`` controls, ``nz`` algebraic variables
(implicit dynamics; 0 otherwise), ``N`` intervals (``N + 1`` knots), ``np`` parameters shared by
all phases, ``ns`` static (non-decision) NLP parameters such as the average speed. In the
default *separated* form (Betts 2010, *Practical Methods for Optimal Control and Estimation
Using Nonlinear Programming*, sec. 4.6.6) the midpoint state ``x_m`` of every interval is a
variable; in the *compressed* form (``separated=False``) it is eliminated. The decision vector
is ordered as::

    w = [ p_1 .. p_np,
          phase 0: x_0, u_0, z_0, x_1, u_1, z_1, ..., x_N, u_N, z_N,   (knots, knot-major)
                   x_m0, z_m0, x_m1, z_m1, ..., x_m(N-1), z_m(N-1),    (interval midpoints)
          phase 1: ...,
          ... ]

(``z`` entries only with ``nz > 0``, ``x_m`` entries only in the separated form), so its length
is ``np + sum_i [(N_i + 1)(nx_i + nu_i + nz_i) + N_i (s nx_i + nz_i)]`` with ``s`` 1 in the
separated form and 0 in the compressed one. Every entry is *scaled*: the physical value is
``scale * w`` with the per-variable scale vectors of :class:`PhaseSpec` and the parameter scale,
so that IPOPT sees variables of order one. On interval ``k`` of length ``h = T_i / N_i``
(``T_i`` the phase duration, a function of the parameters), with ``f_k = f(x_k, u_k)``::

    x_c = (x_k + x_{k+1}) / 2 + h (f_k - f_{k+1}) / 8          (cubic at the midpoint)
    u_m = (u_k + u_{k+1}) / 2                                   (linear control)
    0   = x_{k+1} - x_k - h (f_k + 4 f(x_m, u_m) + f_{k+1}) / 6 (Simpson defect)
    0   = x_m - x_c                                             (separated form only)

(the compressed form evaluates the defect at ``x_m = x_c``). The defects and interpolation rows
are divided by the state scale. The running cost ``L(x, u)`` is integrated by Simpson's rule
with the same midpoint values, which is exact for ``u^T u`` with linear ``u``. One function,
:func:`hermite_simpson_defect`, computes ``x_c``, ``u_m`` and the defect for the solver and the
tests alike. Both forms have the same solutions; the separated one makes every dynamics
evaluation a function of one point's variables, so the Hessian CasADi generates is about a
third the size (docs/walking.md, "Performance").

The constraint vector ``g`` is ordered phase by phase, then the caller's boundary rows::

    g = [ phase 0: for k = 0 .. N-1:  defect_k (nx rows),
                                      midpoint interpolation k (nx rows, separated form),
                                      algebraic residual at midpoint k (nr rows, if nz),
                                      path at midpoint k (npath rows, if path_at_midpoints);
                   for k = 0 .. N:    algebraic residual at knot k (nr rows, if nz),
                                      path at knot k (npath rows, if path);
          phase 1: ...,
          boundary rows in the order the boundary callable returns them ]

so its length is ``sum_i [N_i (1 + s) nx_i + (2 N_i + 1) nr_i + (N_i m_i + N_i + 1) npath_i] + nb``
with ``m_i`` 1 when the phase's path constraints hold at the midpoints (else 0), ``nr_i`` the
residual length, ``npath_i`` the path length and ``nb`` the boundary rows. ``g_labels`` names
every row (``"single: defect interval 3"``).

Two assemblies of the same NLP. The *symbolic* one (default) writes every row as one SX graph
of the whole decision vector and lets CasADi differentiate it. The *mapped* one
(``Transcription(mapped=True)``) writes one interval's rows and one knot's rows of each phase
as Functions of that point's variables, calls them through ``Function.map`` on the columns of
the knot-major layout above, and gives IPOPT the Jacobian and the Hessian of the Lagrangian
assembled from the points' own derivative blocks (differentiated once, on one point's
symbols; the blocks of a knot shared by two intervals, and of the parameters shared by all,
added): the same rows, bounds, labels and derivatives (to rounding), built in a fraction of
the time when the per-point derivatives are small (docs/walking.md, "Performance").
"""

from __future__ import annotations

import io
import signal
import threading
import time
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from ..errors import InputError

Dynamics = Callable[..., Any]
"""``f(x, u, p, s) -> xdot`` on CasADi SX (``p`` parameters, ``s`` static parameters), or
``f(x, u, p, s, z)`` for a phase with algebraic variables ``z``."""


@dataclass(frozen=True)
class PhaseSpec:
    """One phase of a multi-phase optimal control problem.

    ``duration(p, s)`` gives the phase length from the parameters; ``path(x, u, p, s)`` returns
    inequality expressions bounded by ``path_lb``/``path_ub`` at every knot (and at the
    midpoints when ``path_at_midpoints``); ``integrand(x, u, p, s)`` is the running cost.
    """

    name: str
    nx: int
    nu: int
    n_intervals: int
    dynamics: Dynamics
    duration: Callable[[ca.SX, ca.SX], ca.SX]
    x_lb: Sequence[float]
    x_ub: Sequence[float]
    u_lb: Sequence[float]
    u_ub: Sequence[float]
    x_scale: Sequence[float]
    u_scale: Sequence[float]
    integrand: Callable[..., Any] | None = None
    path: Callable[..., Any] | None = None
    path_lb: Sequence[float] = ()
    path_ub: Sequence[float] = ()
    path_at_midpoints: bool = False
    nz: int = 0
    z_lb: Sequence[float] = ()
    z_ub: Sequence[float] = ()
    z_scale: Sequence[float] = ()
    residual: Callable[..., Any] | None = None

    def __post_init__(self):
        if self.n_intervals < 1:
            raise InputError(f"phase {self.name}: n_intervals must be >= 1, got {self.n_intervals}")
        for label, vec, n in (("x_lb", self.x_lb, self.nx), ("x_ub", self.x_ub, self.nx),
                              ("u_lb", self.u_lb, self.nu), ("u_ub", self.u_ub, self.nu),
                              ("x_scale", self.x_scale, self.nx), ("u_scale", self.u_scale, self.nu)):
            if len(vec) != n:
                raise InputError(f"phase {self.name}: {label} has {len(vec)} entries, expected {n}")
        if np.any(np.asarray(self.x_lb) > np.asarray(self.x_ub)) or np.any(
            np.asarray(self.u_lb) > np.asarray(self.u_ub)
        ):
            raise InputError(f"phase {self.name}: a lower bound exceeds its upper bound")
        if self.nz and self.residual is None:
            raise InputError(f"phase {self.name}: {self.nz} algebraic variables need a residual")


@dataclass(frozen=True)
class Trajectory:
    """Symbolic (while building) or numeric (after solving) knot values of one phase."""

    x: list          # N+1 state vectors
    u: list          # N+1 control vectors
    duration: object
    z: list | None = None   # N+1 algebraic vectors (None entries when the phase has none)


@dataclass(frozen=True)
class Boundary:
    """Extra constraints ``lb <= g <= ub`` coupling phases and parameters (junctions, periodicity)."""

    expr: ca.SX
    lb: np.ndarray
    ub: np.ndarray
    label: str = ""


@dataclass(frozen=True)
class CollocationResult:
    """A solved (or failed) transcription, in physical units."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    p: np.ndarray
    times: list           # per phase: knot times (relative to phase start)
    x: list               # per phase: (N+1, nx)
    u: list               # per phase: (N+1, nu)
    max_violation: float
    w: np.ndarray | None = field(repr=False, default=None)
    lam_g: np.ndarray | None = field(repr=False, default=None)
    lam_x: np.ndarray | None = field(repr=False, default=None)
    z: list | None = None        # per phase: (N+1, nz) algebraic knot values


WARM_START_OPTIONS = {
    # a neighbour's multipliers are only useful if IPOPT neither resets them nor pushes the
    # start far inside its bounds; mu_init is set small for the monotone strategy's sake (the
    # measurements are in docs/walking.md, "Measurements behind the solver settings")
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_bound_frac": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_frac": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    # no MC64 permutation and scaling of the KKT matrix by MUMPS: near a neighbour's optimum
    # the matrix is well conditioned and the analysis is a seventh of a warm solve's time
    # (docs/walking.md, "Performance", has the measurement)
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.mumps_scaling": 0,
}
"""IPOPT options of :meth:`Transcription.warm_solver`."""


def hermite_simpson_defect(f, xk, xk1, uk, uk1, h, zk=None, zk1=None, zm=None, fk=None, fk1=None, xm=None):
    """Return ``(defect, x_mid, u_mid)`` of one Hermite–Simpson interval (DIRCOL's scheme).

    ``f(x, u)`` (or ``f(x, u, z)`` when algebraic values ``zk``, ``zk1``, ``zm`` at the knots
    and the midpoint are given) is the right-hand side; ``h`` the interval length. With
    ``f_k = f(x_k, u_k)`` (von Stryk 1993 as used by Hardt et al., section 5)::

        x_m = (x_k + x_{k+1}) / 2 + h (f_k - f_{k+1}) / 8
        u_m = (u_k + u_{k+1}) / 2
        defect = x_{k+1} - x_k - h (f_k + 4 f(x_m, u_m) + f_{k+1}) / 6

    The defect vanishes when the exact solution is a cubic in time, and is ``O(h^5)`` per
    interval for smooth solutions. Works on NumPy arrays and CasADi expressions alike; it is
    the one implementation :class:`Transcription` uses. ``fk``, ``fk1`` are the knot values of
    ``f`` when the caller has them already (each knot's dynamics then enter the NLP once).

    With ``xm`` given (the *separated* form, Betts 2010, sec. 4.6.6), the midpoint state is a
    variable of its own: the defect evaluates ``f(xm, u_m)`` and the returned ``x_mid`` is
    still the cubic's midpoint, which the caller constrains equal to ``xm``. Both forms have
    the same solutions; the separated one keeps every dynamics evaluation a function of one
    point's variables, so its derivatives are smaller.

    >>> import numpy as np
    >>> f = lambda x, u: np.array([x[1], u[0]])      # double integrator
    >>> d, xm, um = hermite_simpson_defect(f, np.array([0., 0.]), np.array([1., 0.]),
    ...                                    np.array([6.]), np.array([-6.]), 1.0)
    >>> np.allclose(d, 0), xm.tolist(), um.tolist()  # x = 3t^2 - 2t^3 is exact on this mesh
    (True, [0.5, 1.5], [0.0])
    >>> d2, xc, _ = hermite_simpson_defect(f, np.array([0., 0.]), np.array([1., 0.]),
    ...                                    np.array([6.]), np.array([-6.]), 1.0, xm=xm)
    >>> np.allclose(d2, d), np.allclose(xc, xm)      # separated form at the same midpoint
    (True, True)
    """
    rhs = (lambda x, u, z: f(x, u)) if zm is None and zk is None else f
    fk = rhs(xk, uk, zk) if fk is None else fk
    fk1 = rhs(xk1, uk1, zk1) if fk1 is None else fk1
    x_cubic = 0.5 * (xk + xk1) + h / 8.0 * (fk - fk1)
    um = 0.5 * (uk + uk1)
    fm = rhs(x_cubic if xm is None else xm, um, zm)
    defect = xk1 - xk - h / 6.0 * (fk + 4.0 * fm + fk1)
    return defect, x_cubic, um


def simpson(fk, fm, fk1, h):
    """Simpson's rule ``h (f_k + 4 f_m + f_{k+1}) / 6`` on one interval (exact for cubics)."""
    return h / 6.0 * (fk + 4.0 * fm + fk1)


IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "print_time": False,
    # IPOPT cuts a step back when an iterate leaves the dynamics' domain (NaN from the inverse
    # kinematics); CasADi's per-evaluation warning about it is noise
    "show_eval_warnings": False,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-8,
    "ipopt.constr_viol_tol": 1e-8,
    "ipopt.max_iter": 1000,
    "ipopt.mu_strategy": "adaptive",
    "ipopt.linear_solver": "mumps",
}
"""IPOPT options of :class:`Transcription` (``options`` are merged over them)."""


class _NLPParts:
    """The decision vector, its bounds and the constraints of an NLP as they are assembled."""

    def __init__(self, w, lbw, ubw):
        self.w, self.lbw, self.ubw = list(w), list(lbw), list(ubw)
        self.g, self.lbg, self.ubg, self.labels = [], [], [], []
        self.size = sum(v.numel() for v in self.w)

    def variable(self, name, n, lb, ub, scale):
        """A new block of ``n`` scaled variables; returns its physical value ``scale * w``."""
        v = ca.SX.sym(name, n)
        self.w.append(v)
        self.lbw.append(np.asarray(lb, float).reshape(-1) / scale if n else np.zeros(0))
        self.ubw.append(np.asarray(ub, float).reshape(-1) / scale if n else np.zeros(0))
        self.size += n
        return v * scale

    def constrain(self, expr, lb, ub, label):
        """Add ``lb <= expr <= ub`` (``lb``, ``ub`` scalars or vectors) under ``label``."""
        n = expr.numel()
        self.g.append(expr)
        self.lbg.append(np.broadcast_to(np.asarray(lb, float).reshape(-1), (n,)).copy())
        self.ubg.append(np.broadcast_to(np.asarray(ub, float).reshape(-1), (n,)).copy())
        self.labels += [label] * n


def _phase_variables(ph: PhaseSpec, nlp: _NLPParts, separated: bool):
    """Create one phase's knot variables (``x_k, u_k, z_k`` knot-major), then per interval the
    midpoint state (separated form only) and the midpoint ``z``.

    Returns the physical ``(X, U, Z, XM, ZM)``: lists of ``N + 1`` knot vectors (``Z`` entries
    ``None`` without algebraic variables) and of ``N`` midpoint vectors (``XM`` entries None in
    the compressed form, ``ZM`` entries None without algebraic variables).
    """
    xs, us = np.asarray(ph.x_scale, float), np.asarray(ph.u_scale, float)
    zs = np.asarray(ph.z_scale, float) if ph.nz else np.zeros(0)
    X, U, Z = [], [], []
    for k in range(ph.n_intervals + 1):
        X.append(nlp.variable(f"{ph.name}_x{k}", ph.nx, ph.x_lb, ph.x_ub, xs))
        U.append(nlp.variable(f"{ph.name}_u{k}", ph.nu, ph.u_lb, ph.u_ub, us))
        zk = nlp.variable(f"{ph.name}_z{k}", ph.nz, ph.z_lb, ph.z_ub, zs)
        Z.append(zk if ph.nz else None)
    XM, ZM = [], []
    free = np.full(ph.nx, np.inf)
    for k in range(ph.n_intervals):
        # the compressed form leaves the midpoint state unbounded; so does the separated one
        xm = nlp.variable(f"{ph.name}_xm{k}", ph.nx, -free, free, xs) if separated else None
        zm = nlp.variable(f"{ph.name}_zm{k}", ph.nz, ph.z_lb, ph.z_ub, zs)
        XM.append(xm)
        ZM.append(zm if ph.nz else None)
    return X, U, Z, XM, ZM


def _phase_functions(ph: PhaseSpec, p, s):
    """``f(x, u, z)`` and ``path(x, u, z)`` of a phase with the parameters bound (``path`` None)."""
    dyn, pth = ph.dynamics, ph.path
    if ph.nz:
        def f(x, u, z):
            return dyn(x, u, p, s, z)

        def path(x, u, z):
            return pth(x, u, p, s, z)
    else:
        def f(x, u, z):
            return dyn(x, u, p, s)

        def path(x, u, z):
            return pth(x, u, p, s)
    return f, (path if pth is not None else None)


def _phase_constraints(ph: PhaseSpec, X, U, Z, XM, ZM, h, p, s, nlp: _NLPParts, cost=0):
    """Add one phase's constraints to ``nlp`` in the order of the module Notes; return ``cost``
    plus the phase's running cost (accumulated term by term, in mesh order).

    Per interval ``k`` (:func:`_interval_rows`): the ``nx`` Hermite–Simpson defects, in the
    separated form the ``nx`` rows ``x_m - cubic midpoint``, the algebraic residual and the path
    constraints at the midpoint; then per knot (:func:`_knot_rows`): the algebraic residual, the
    path constraints. The cost is the running cost by Simpson's rule on the same midpoints.
    """
    f, pathf = _phase_functions(ph, p, s)
    F = [f(X[k], U[k], Z[k]) for k in range(ph.n_intervals + 1)]
    for k in range(ph.n_intervals):
        cost = cost + _interval_rows(ph, f, pathf, (X[k], U[k], Z[k], F[k]), (X[k + 1], U[k + 1], Z[k + 1], F[k + 1]),
                                     XM[k], ZM[k], h, p, s, nlp, k)
    for k in range(ph.n_intervals + 1):
        _knot_rows(ph, pathf, X[k], U[k], Z[k], p, s, nlp, k)
    return cost


def _interval_rows(ph: PhaseSpec, f, pathf, knot, knot1, xm_var, zm, h, p, s, nlp: _NLPParts, k):
    """Add interval ``k``'s rows to ``nlp`` (``knot``, ``knot1`` = ``(x, u, z, f(x, u, z))`` of
    its two knots, ``xm_var`` the separated form's midpoint state or None); return its running
    cost by Simpson's rule (0 without an integrand).

    Rows: the ``nx`` Hermite–Simpson defects (:func:`hermite_simpson_defect`, divided by the
    state scale), in the separated form the ``nx`` rows ``x_m - cubic midpoint`` (same scale),
    the algebraic residual at the midpoint, the path constraints at the midpoint (if
    ``path_at_midpoints``).
    """
    (xk, uk, zk, fk), (xk1, uk1, zk1, fk1) = knot, knot1
    residual = ph.residual if ph.nz else None
    xs = np.asarray(ph.x_scale, float)
    d, x_cubic, um = hermite_simpson_defect(lambda x, u, z=None: f(x, u, z), xk, xk1, uk, uk1, h,
                                            zk=zk, zk1=zk1, zm=zm, fk=fk, fk1=fk1, xm=xm_var)
    nlp.constrain(d / xs, 0.0, 0.0, f"{ph.name}: defect interval {k}")
    xm = x_cubic
    if xm_var is not None:
        xm = xm_var
        nlp.constrain((xm - x_cubic) / xs, 0.0, 0.0, f"{ph.name}: midpoint interpolation interval {k}")
    if residual is not None:
        nlp.constrain(residual(xm, um, zm, p, s), 0.0, 0.0, f"{ph.name}: algebraic residual at midpoint {k}")
    if pathf is not None and ph.path_at_midpoints:
        nlp.constrain(pathf(xm, um, zm), ph.path_lb, ph.path_ub, f"{ph.name}: path at midpoint {k}")
    if ph.integrand is None:
        return 0
    return simpson(ph.integrand(xk, uk, p, s), ph.integrand(xm, um, p, s), ph.integrand(xk1, uk1, p, s), h)


def _knot_rows(ph: PhaseSpec, pathf, x, u, z, p, s, nlp: _NLPParts, k):
    """Add knot ``k``'s rows to ``nlp``: the algebraic residual, the path constraints."""
    if ph.nz and ph.residual is not None:
        nlp.constrain(ph.residual(x, u, z, p, s), 0.0, 0.0, f"{ph.name}: algebraic residual at knot {k}")
    if pathf is not None:
        nlp.constrain(pathf(x, u, z), ph.path_lb, ph.path_ub, f"{ph.name}: path at knot {k}")


@dataclass(frozen=True)
class _RowBlock:
    """Rows ``g(v)`` of one kind of point (an interval, a knot, the boundary) and their
    derivatives, as Functions of the point's own scaled variables ``args`` (the parameters ``p``
    and statics ``s`` last), for the mapped assembly of :class:`Transcription`.

    ``rows -> g``; ``jac -> (g, the nonzeros of dg/dv)``; ``hess(..., lam) -> the nonzeros of the
    upper triangle of d2(lam^T g)/dv2``, with ``v = [p, args]``; ``jac_rc``, ``hess_rc`` their
    (row, column) positions in ``v``'s numbering; ``bounds`` the rows' ``(lb, ub, labels)``.
    """

    rows: ca.Function
    jac: ca.Function
    hess: ca.Function
    jac_rc: tuple
    hess_rc: tuple
    bounds: tuple


def _nonzeros(expr):
    """The structural nonzeros of ``expr`` as a dense column, in CasADi's (column-major) order."""
    return ca.sparsity_cast(expr, ca.Sparsity.dense(expr.nnz(), 1))


def _row_block(name: str, args: list, pw, s, g, bounds: tuple, merge_derivatives: bool = True) -> _RowBlock:
    """The :class:`_RowBlock` of rows ``g`` (SX) in the variables ``args`` and ``pw``, common
    subexpressions merged in ``g`` and (``merge_derivatives``) in its derivatives."""
    g = ca.cse(g)
    merged = ca.cse if merge_derivatives else (lambda e: e)
    v = ca.vertcat(pw, *args)
    lam = ca.SX.sym("lam", g.numel())
    jac = ca.jacobian(g, v)
    hess = ca.triu(ca.hessian(ca.dot(lam, g), v)[0])
    inputs = [*args, pw, s]
    return _RowBlock(ca.Function(name, inputs, [g]), ca.Function(f"{name}_jac", inputs, [g, merged(_nonzeros(jac))]),
                     ca.Function(f"{name}_hess", inputs + [lam], [merged(_nonzeros(hess))]),
                     tuple(np.array(i, dtype=np.int64) for i in jac.sparsity().get_triplet()),
                     tuple(np.array(i, dtype=np.int64) for i in hess.sparsity().get_triplet()), bounds)


def _block_bounds(parts: _NLPParts) -> tuple:
    return (np.concatenate(parts.lbg) if parts.g else np.zeros(0),
            np.concatenate(parts.ubg) if parts.g else np.zeros(0), parts.labels)


def _point_blocks(ph: PhaseSpec, n_params: int, p_scale: np.ndarray, n_static: int, separated: bool):
    """``(interval, knot, interval_cost)`` of phase ``ph``: the :class:`_RowBlock` of one
    interval's rows (args: knot ``k``, knot ``k + 1``, midpoint ``k``, each scaled in the
    decision vector's order), of one knot's rows (None without any) and the Function of one
    interval's running cost, built once on symbols of one interval: the same rows as
    :func:`_phase_constraints` writes (:func:`_interval_rows`, :func:`_knot_rows`), with label
    templates (``{k}`` for the point's number)."""
    import dataclasses

    pw, s = ca.SX.sym("p", n_params), ca.SX.sym("s", n_static)
    p = pw * p_scale
    local = _NLPParts([], [], [])
    X, U, Z, XM, ZM = _phase_variables(dataclasses.replace(ph, n_intervals=1), local, separated)
    knot_a, knot_b, mid = ca.vertcat(*local.w[0:3]), ca.vertcat(*local.w[3:6]), ca.vertcat(*local.w[6:])
    f, pathf = _phase_functions(ph, p, s)
    h = ph.duration(p, s) / ph.n_intervals
    rows = _NLPParts([], [], [])
    cost = _interval_rows(ph, f, pathf, (X[0], U[0], Z[0], f(X[0], U[0], Z[0])),
                          (X[1], U[1], Z[1], f(X[1], U[1], Z[1])), XM[0], ZM[0], h, p, s, rows, "{k}")
    interval = _row_block("interval", [knot_a, knot_b, mid], pw, s, ca.vertcat(*rows.g), _block_bounds(rows))
    cost_fn = ca.Function("interval_cost", [knot_a, knot_b, mid, pw, s], [ca.SX(cost)])
    krows = _NLPParts([], [], [])
    _knot_rows(ph, pathf, X[0], U[0], Z[0], p, s, krows, "{k}")
    knot = _row_block("knot", [knot_a], pw, s, ca.vertcat(*krows.g), _block_bounds(krows)) if krows.g else None
    return interval, knot, cost_fn


def _repeated(bounds: tuple, n: int) -> tuple:
    """``(lb, ub, labels)`` of a block's rows repeated for points ``0 .. n-1``."""
    lb, ub, labels = bounds
    return np.tile(lb, n), np.tile(ub, n), [lab.format(k=k) for k in range(n) for lab in labels]


def _boundary_block(bnds: list, rest, pw, s) -> _RowBlock:
    """The :class:`_RowBlock` of the boundary rows ``bnds``, in the whole decision vector
    (``[pw, rest]``). Its derivatives' common subexpressions are not merged: the impact maps'
    second derivatives are large, and merging them took longer than the rest of the build."""
    lb, ub, labels = [], [], []
    for bnd in bnds:
        n = bnd.expr.numel()
        lb.append(np.broadcast_to(np.asarray(bnd.lb, float).reshape(-1), (n,)))
        ub.append(np.broadcast_to(np.asarray(bnd.ub, float).reshape(-1), (n,)))
        labels += [bnd.label] * n
    return _row_block("boundary", [rest], pw, s, ca.vertcat(*[bnd.expr for bnd in bnds]),
                      (np.concatenate(lb), np.concatenate(ub), labels), merge_derivatives=False)


class _MappedParts:
    """The rows of an NLP as mapped :class:`_RowBlock` calls, with their derivatives' nonzeros
    and those nonzeros' places in the whole NLP's Jacobian and Hessian (assembled by
    :meth:`jacobian` and :meth:`hessian`)."""

    def __init__(self, w, s, lam_f, lam_g):
        self.w, self.s, self.lam_f, self.lam_g = w, s, lam_f, lam_g
        self.g, self.g_jac, self.bounds, self.n_rows = [], [], [], 0
        self.jac, self.jac_rows, self.jac_cols = [], [], []
        self.hess, self.hess_rows, self.hess_cols = [], [], []

    def add(self, block: _RowBlock, args: list, cols: np.ndarray):
        """``block`` on the points whose arguments are the columns of ``args`` (MX, one column a
        point) and whose variables ``v`` are the decision vector's entries ``cols (points, len(v))``."""
        n, r = cols.shape[0], block.rows.size1_out(0)
        lam = ca.reshape(self.lam_g[self.n_rows:self.n_rows + r * n], r, n)
        fixed = [self.w[:block.rows.size1_in(len(args))], self.s]
        self.g.append(ca.vec(block.rows.map(n)(*args, *fixed)))
        self.bounds.append(_repeated(block.bounds, n))
        rows = self.n_rows + r * np.arange(n)[:, None] + block.jac_rc[0][None, :]
        g_jac, jac = block.jac.map(n)(*args, *fixed)   # the rows again, sharing their derivatives' work
        self.g_jac.append(ca.vec(g_jac))
        self._derivative(jac, rows, cols[:, block.jac_rc[1]], "jac")
        hr, hc = block.hess_rc
        self._derivative(block.hess.map(n)(*args, *fixed, lam), cols[:, hr], cols[:, hc], "hess")
        self.n_rows += r * n

    def add_objective(self, block: _RowBlock, n_w: int):
        """The objective's Hessian (``block``: the objective as one row of the whole ``w``)."""
        hr, hc = block.hess_rc
        cols = np.arange(n_w)
        self._derivative(block.hess(self.w[block.rows.size1_in(1):], self.w[:block.rows.size1_in(1)], self.s,
                                    self.lam_f), cols[hr][None, :], cols[hc][None, :], "hess")

    def _derivative(self, values, rows, cols, kind):
        getattr(self, kind).append(ca.vec(values))
        getattr(self, f"{kind}_rows").append(np.asarray(rows).reshape(-1))
        getattr(self, f"{kind}_cols").append(np.asarray(cols).reshape(-1))

    def jacobian(self, n_w: int):
        return _assembled(self.jac, self.jac_rows, self.jac_cols, self.n_rows, n_w)

    def hessian(self, n_w: int):
        return _assembled(self.hess, self.hess_rows, self.hess_cols, n_w, n_w)


def _assembled(values, rows, cols, n_rows, n_cols):
    """The sparse ``(n_rows, n_cols)`` MX matrix of the entries ``values`` (MX columns) at
    ``(rows, cols)``, entries at the same place added (a constant sparse matrix times the values;
    a reordering where no two share a place, as in the Jacobian)."""
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    keys = cols * n_rows + rows
    unique, first, where = np.unique(keys, return_index=True, return_inverse=True)
    sp = ca.Sparsity.triplet(n_rows, n_cols, (unique % n_rows).tolist(), (unique // n_rows).tolist())
    if len(unique) == len(keys):
        return ca.MX(sp, ca.vertcat(*values)[first.tolist()])
    adder = ca.DM(ca.Sparsity.triplet(len(unique), len(keys), where.tolist(), list(range(len(keys)))), 1.0)
    return ca.MX(sp, ca.mtimes(adder, ca.vertcat(*values)))


def _cubic_midpoint_function(ph: PhaseSpec, n_params: int, n_static: int) -> ca.Function:
    """``(x_k, u_k, z_k, x_k1, u_k1, z_k1, p, s) -> x_cubic``: the cubic's midpoint of one
    interval (to start the separated form's midpoint states from knot values)."""
    sym = ca.SX.sym
    xk, uk, zk = sym("xk", ph.nx), sym("uk", ph.nu), sym("zk", ph.nz)
    xk1, uk1, zk1 = sym("xk1", ph.nx), sym("uk1", ph.nu), sym("zk1", ph.nz)
    p, s = sym("p", n_params), sym("s", n_static)
    f, _ = _phase_functions(ph, p, s)
    h = ph.duration(p, s) / ph.n_intervals
    x_cubic = 0.5 * (xk + xk1) + h / 8.0 * (f(xk, uk, zk) - f(xk1, uk1, zk1))
    return ca.Function("cubic_midpoint", [xk, uk, zk, xk1, uk1, zk1, p, s], [x_cubic])


def single_threaded_blas() -> None:
    """Ask for one OpenBLAS thread (MUMPS's BLAS inside IPOPT) unless the user chose otherwise.

    Its threads buy nothing on KKT systems of a few thousand rows and contend with a sweep's
    worker processes (docs/walking.md, "Measurements behind the solver settings"). It must run
    before CasADi loads IPOPT, so entry points call it (``gaitforge walk``/``sweep``, the sweep's
    worker processes, the reproduce pipeline, the benchmarks), never an import.
    """
    import os

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


@contextmanager
def interrupt_guard():
    """Within this context, remember whether SIGINT arrived; yields ``interrupted() -> bool``.

    CasADi checks for Python signals inside IPOPT's callbacks; on SIGINT it catches the
    ``KeyboardInterrupt`` itself, logs ``KeyboardInterruptException`` and lets IPOPT return
    ``NonIpopt_Exception_Thrown`` as if the solve had failed. The handler installed here
    records the signal before raising, so the caller can re-raise after CasADi returns. Off
    the main thread (where Python cannot install handlers) or under a non-default SIGINT
    handler, nothing is installed and the status ``NonIpopt_Exception_Thrown`` with a pending
    interrupt cannot be told apart: then ``interrupted()`` is always False.
    """
    hits = []
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield lambda: False
        return

    def handler(signum, frame):
        hits.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(hits)
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hits:
        raise KeyboardInterrupt


class Transcription:
    """Build the NLP of a multi-phase problem once; solve it for many static parameters.

    Parameters
    ----------
    phases : sequence of PhaseSpec
    n_params : int
        Number of free parameters ``p`` (step length, impulse, ...).
    p_lb, p_ub, p_scale : array_like
        Bounds and scale of ``p``.
    n_static : int
        Number of static NLP parameters ``s`` (fixed per solve, e.g. the average speed).
    boundary : callable ``(trajectories, p, s) -> list[Boundary]``
        Junction, periodicity and event constraints.
    terminal_cost : callable ``(p, s) -> SX``, optional
        Added to the integrated running costs before ``cost_transform``.
    cost_transform : callable ``(J, p, s) -> SX``, optional
        Maps the raw cost (e.g. divides by the step length, eq. 4 of Hardt et al.).
    objective_scale : float or callable ``(p, s) -> SX``
        IPOPT minimises ``cost / objective_scale`` (scaling decides the iteration count); a
        callable lets the scale be a static parameter, set per solve from the initial guess.
    solver : {"ipopt"}
        The NLP solver (kept as a parameter for CasADi's other interior-point plugins).
    options : dict, optional
        Solver options merged over :data:`IPOPT_OPTIONS`.
    separated : bool
        Hermite–Simpson in separated form (default; the midpoint states are variables, see
        :func:`hermite_simpson_defect`) or compressed (the midpoint eliminated). Same
        solutions; the separated form's derivatives are a third the size, so it builds and
        iterates faster (docs/walking.md, "Performance").
    mapped : bool
        Assemble the NLP from per-point Functions mapped over the mesh, their derivatives from
        per-point blocks (module Notes), instead of differentiating the whole NLP's SX graph.
        Same rows and derivatives; the build is cheaper where one point's derivatives are small
        (the implicit full-coordinate dynamics), dearer where they are large (an explicit
        contact solve), since each block's common subexpressions are merged.
    built : bytes, optional
        A mapped NLP of the same phases saved by :meth:`dump_built` (the per-user cache of the
        general walking path): loaded instead of built (``boundary`` and the cost callables are
        then not called). A payload that does not fit ``phases`` raises ``ValueError``.
    compiled : bool
        Mapped assembly only: IPOPT evaluates the gradient of ``f``, the Jacobian of ``g`` and
        the Hessian of the Lagrangian through C code, generated and
        compiled once per content (:func:`gaitforge.multibody.codegen.compile_function`, seconds
        to a minute); where no C compiler works the CasADi VM stays and
        :attr:`compile_message` says why. The same functions, so the same solves to rounding.
    prebuild : {"cold", "warm"}
        Which IPOPT instance is built with the NLP: the default one (:attr:`solver`) or the
        primal-dual warm-start one (:meth:`warm_solver`), for a transcription whose first solve
        is known to start from multipliers. The other is built on first use from the first
        one's derivative functions (a tenth of the build), so a transcription that only ever
        warm-starts never pays for the second.

    Attributes
    ----------
    build_time_s : float
        Seconds spent building the NLP and its ``prebuild`` solver (and compiling, if asked).
    compile_message : str
        How ``compiled`` went ("compiled with cc -O1", why the VM stays, or "not asked").
    compiled : bool
        Whether IPOPT's derivative functions are the compiled ones.
    """

    def __init__(self, phases, n_params, p_lb, p_ub, p_scale, n_static, boundary,
                 terminal_cost=None, cost_transform=None, objective_scale=1.0,
                 solver="ipopt", options=None, separated=True, prebuild="cold", mapped=False, built=None,
                 compiled=False):
        self.phases = tuple(phases)
        self.separated = bool(separated)
        self.mapped = bool(mapped)
        self.n_params = int(n_params)
        self.n_static = int(n_static)
        self.p_scale = np.asarray(p_scale, float).reshape(-1)
        self.p_lb = np.asarray(p_lb, float).reshape(-1)
        self.p_ub = np.asarray(p_ub, float).reshape(-1)
        if np.any(self.p_lb > self.p_ub):
            raise InputError("a parameter lower bound exceeds its upper bound")
        if solver != "ipopt":
            raise InputError(f"unknown NLP solver {solver!r} (use ipopt)")
        if prebuild not in ("cold", "warm"):
            raise InputError(f"prebuild must be 'cold' or 'warm', got {prebuild!r}")
        self.solver_name = solver
        t0 = time.perf_counter()
        # a Ctrl-C inside CasADi's symbolic work surfaces as a RuntimeError: re-raised as the interrupt
        with interrupt_guard() as interrupted:
            try:
                if built is None:
                    self._build(boundary, terminal_cost, cost_transform, objective_scale, options or {})
                else:
                    self._load_built(built, options or {})
                self.compiled, self.compile_message = self._compile() if compiled else (False, "not asked")
                if prebuild == "warm":
                    self.warm_solver()
                else:
                    _ = self.solver
            except RuntimeError:
                if interrupted():
                    raise KeyboardInterrupt from None
                raise
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ building
    def _build(self, boundary, terminal_cost, cost_transform, objective_scale, options):
        s = ca.SX.sym("s", self.n_static)
        pw = ca.SX.sym("p", self.n_params)
        p = pw * self.p_scale
        nlp = _NLPParts([pw], [self.p_lb / self.p_scale], [self.p_ub / self.p_scale])
        trajectories, cost, self._slices = [], 0, []
        for ph in self.phases:
            start = nlp.size
            X, U, Z, XM, ZM = _phase_variables(ph, nlp, self.separated)
            self._slices.append((start, nlp.size, ph.nx, ph.nu, ph.n_intervals, ph.nz))
            T = ph.duration(p, s)
            if not self.mapped:
                cost = _phase_constraints(ph, X, U, Z, XM, ZM, T / ph.n_intervals, p, s, nlp, cost)
            trajectories.append(Trajectory(X, U, T, Z))
        if self.mapped:
            self._build_mapped(nlp, trajectories, pw, s, boundary, terminal_cost, cost_transform, objective_scale,
                               options)
            return
        for bnd in boundary(trajectories, p, s):
            nlp.constrain(bnd.expr, bnd.lb, bnd.ub, bnd.label)
        if terminal_cost is not None:
            cost = cost + terminal_cost(p, s)
        if cost_transform is not None:
            cost = cost_transform(cost, p, s)
        self._finish_build(nlp, p, s, cost, objective_scale, options)

    def _build_mapped(self, parts, trajectories, pw, s, boundary, terminal_cost, cost_transform, objective_scale,
                      options):
        """The same NLP assembled from per-point Functions mapped over the mesh (``mapped=True``).

        Every phase's interval and knot rows are one :class:`_RowBlock` each, called through
        ``Function.map`` on the decision vector's knot and midpoint columns (the layout of the
        module Notes makes them contiguous); their Jacobian and Hessian-of-Lagrangian blocks,
        differentiated once on one point's symbols, are mapped the same way and added into the
        NLP's sparse matrices (:class:`_MappedParts`), which IPOPT gets as ``jac_g`` and
        ``hess_lag``. The boundary rows and the objective are blocks of the whole decision
        vector, differentiated once each. The rows, their order, bounds and labels are those of
        the symbolic assembly, and so are the derivatives' values (to rounding).
        """
        p = pw * self.p_scale
        w_sx, rest = ca.vertcat(*parts.w), ca.vertcat(*parts.w[1:])
        blocks = [(_point_blocks(ph, self.n_params, self.p_scale, self.n_static, self.separated), sl)
                  for ph, sl in zip(self.phases, self._slices)]
        raw = ca.SX(0)
        for (_, _, cost_fn), (a, b, nx, nu, n, nz) in blocks:
            m = (n + 1) * (nx + nu + nz)
            knots = ca.reshape(w_sx[a:a + m], nx + nu + nz, n + 1)
            raw = raw + ca.sum2(cost_fn.map(n)(knots[:, :n], knots[:, 1:], ca.reshape(w_sx[a + m:b], -1, n), pw, s))
        bnds = list(boundary(trajectories, p, s))
        raw = raw + terminal_cost(p, s) if terminal_cost is not None else raw
        raw = cost_transform(raw, p, s) if cost_transform is not None else raw
        scale = objective_scale(p, s) if callable(objective_scale) else objective_scale
        objective = _row_block("objective", [rest], pw, s, raw / scale, (np.zeros(1), np.zeros(1), [""]))
        self._cost_fn = ca.Function("cost", [w_sx, s], [raw])
        n_g = sum(ib.rows.size1_out(0) * sl[4] + (kb.rows.size1_out(0) * (sl[4] + 1) if kb else 0)
                  for (ib, kb, _), sl in blocks) + sum(bnd.expr.numel() for bnd in bnds)
        w = ca.MX.sym("w", parts.size)
        mp = _MappedParts(w, ca.MX.sym("s", self.n_static), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g))
        for (interval, knot, _), sl in blocks:
            self._add_phase(mp, interval, knot, *sl)
        if bnds:
            mp.add(_boundary_block(bnds, rest, pw, s), [w[self.n_params:]], np.arange(parts.size)[None, :])
        mp.add_objective(objective, parts.size)
        self._finish_mapped(mp, objective.rows(w[self.n_params:], w[:self.n_params], mp.s), parts, options)

    def _add_phase(self, mp: _MappedParts, interval: _RowBlock, knot: _RowBlock | None, a, b, nx, nu, n, nz):
        """One phase's interval and knot blocks on the slice ``a:b`` of the decision vector."""
        nk = nx + nu + nz
        m = (n + 1) * nk
        nm = (b - a - m) // n
        w = mp.w
        knots = ca.reshape(w[a:a + m], nk, n + 1)
        params = np.arange(self.n_params)
        k = np.arange(n + 1)[:, None]
        own = a + k * nk + np.arange(nk)   # the knots' variables, one row a knot
        mids = a + m + k[:n] * nm + np.arange(nm)
        cols = np.hstack([np.broadcast_to(params, (n, self.n_params)), own[:n], own[1:], mids])
        mp.add(interval, [knots[:, :n], knots[:, 1:], ca.reshape(w[a + m:b], nm, n)], cols)
        if knot is not None:
            mp.add(knot, [knots], np.hstack([np.broadcast_to(params, (n + 1, self.n_params)), own]))

    def _finish_mapped(self, mp: _MappedParts, objective, parts, options):
        """Store the mapped NLP, its functions and the derivative functions IPOPT is given."""
        w, s = mp.w, mp.s
        G = ca.vertcat(*mp.g)
        self.n_w, self.n_g = w.numel(), G.numel()
        self.lbw, self.ubw = np.concatenate(parts.lbw), np.concatenate(parts.ubw)
        self.lbg = np.concatenate([bl[0] for bl in mp.bounds])
        self.ubg = np.concatenate([bl[1] for bl in mp.bounds])
        self.g_labels = [lab for bl in mp.bounds for lab in bl[2]]
        self._g_fn = ca.Function("g", [w, s], [G])
        opts = dict(IPOPT_OPTIONS)
        opts.update(options)
        self._nlp = {"x": w, "p": s, "f": objective, "g": G}
        self._nlp_fn = ca.Function("nlp", [w, s], [objective, G], ["x", "p"], ["f", "g"])
        self._derivatives = {
            "jac_g": ca.Function("nlp_jac_g", [w, s], [ca.vertcat(*mp.g_jac), mp.jacobian(self.n_w)], ["x", "p"],
                                 ["g", "jac_g_x"]),
            "hess_lag": ca.Function("nlp_hess_l", [w, s, mp.lam_f, mp.lam_g], [mp.hessian(self.n_w)],
                                    ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
        self._opts = opts
        self._solver = self._warm_solver = None

    def dump_built(self) -> bytes:
        """The built mapped NLP as bytes for ``Transcription(..., built=...)``: an ``.npz`` of
        the layout (phase slices), bounds and row labels, and the CasADi Functions IPOPT is
        given (``f, g``, the raw cost, ``jac_g``, ``hess_lag``; CasADi's serialisation,
        deflated at level 1: the impact maps' Hessians repeat themselves, a seventh the size)."""
        if not self.mapped:
            raise ValueError("only the mapped assembly is saved (its derivative functions are explicit)")
        ss = ca.StringSerializer()
        for f in (self._nlp_fn, self._cost_fn, self._derivatives["jac_g"], self._derivatives["hess_lag"]):
            ss.pack(f)
        out = io.BytesIO()
        np.savez(out, functions=np.frombuffer(zlib.compress(ss.encode().encode(), 1), np.uint8),
                 slices=np.array(self._slices, np.int64).reshape(-1, 6), lbw=self.lbw, ubw=self.ubw,
                 lbg=self.lbg, ubg=self.ubg, g_labels=np.array(self.g_labels, dtype=str))
        return out.getvalue()

    def _load_built(self, data: bytes, options) -> None:
        """The attributes :meth:`_finish_mapped` sets, from :meth:`dump_built`'s bytes."""
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            slices = [tuple(int(v) for v in row) for row in z["slices"]]
            dims = [(ph.nx, ph.nu, ph.n_intervals, ph.nz) for ph in self.phases]
            if not self.mapped or [(r[2], r[3], r[4], r[5]) for r in slices] != dims:
                raise ValueError("the saved NLP does not fit these phases")
            self._slices = slices
            self.lbw, self.ubw, self.lbg, self.ubg = (np.array(z[k], float) for k in ("lbw", "ubw", "lbg", "ubg"))
            self.g_labels = [str(v) for v in z["g_labels"]]
            ds = ca.StringDeserializer(zlib.decompress(z["functions"].tobytes()).decode())
        self._nlp_fn, self._cost_fn, jac_g, hess_lag = (ds.unpack() for _ in range(4))
        self.n_w, self.n_g = self._nlp_fn.size1_in(0), self._nlp_fn.size1_out(1)
        w, s = ca.MX.sym("w", self.n_w), ca.MX.sym("s", self.n_static)
        self._g_fn = ca.Function("g", [w, s], [self._nlp_fn(w, s)[1]])
        self._derivatives = {"jac_g": jac_g, "hess_lag": hess_lag}
        self._opts = {**IPOPT_OPTIONS, **options}
        self._solver = self._warm_solver = None

    def _compile(self) -> tuple[bool, str]:
        """Replace the functions IPOPT is given by compiled ones (``compiled=True``): whether
        they were, and how it went."""
        from ..multibody.codegen import QUICK_FLAGS, compile_function

        if not self.mapped:
            raise InputError("compiled=True needs the mapped assembly (mapped=True)")
        # f and g stay in the VM: IPOPT's interface differentiates them once more (the
        # multipliers of the parameters), which a compiled function cannot offer
        grad_f = self._nlp_fn.factory("nlp_grad_f", ["x", "p"], ["f", "grad:f:x"])
        parts = {"grad_f": grad_f, **self._derivatives}
        done = {k: compile_function(f, flags=QUICK_FLAGS) for k, f in parts.items()}
        failed = [c.message for c in done.values() if not c.compiled]
        if failed:
            return False, failed[0]
        self._derivatives = {k: c.function for k, c in done.items()}
        return True, next(iter(done.values())).message

    def _finish_build(self, parts, p, s, cost, objective_scale, options):
        """Concatenate the pieces, build the cost/constraint functions and the IPOPT solver."""
        w = ca.vertcat(*parts.w)
        G = ca.vertcat(*parts.g)
        self.n_w, self.n_g = w.numel(), G.numel()
        self.lbw, self.ubw = np.concatenate(parts.lbw), np.concatenate(parts.ubw)
        self.lbg, self.ubg = np.concatenate(parts.lbg), np.concatenate(parts.ubg)
        self.g_labels = parts.labels
        self._cost_fn = ca.Function("cost", [w, s], [cost])
        self._g_fn = ca.Function("g", [w, s], [G])
        scale = objective_scale(p, s) if callable(objective_scale) else objective_scale
        # common subexpressions merged: the same kinematics enter the dynamics, the contact
        # residuals and the path constraints of a knot (docs/walking.md, "Performance", has the timing)
        nlp = {"x": w, "p": s, "f": ca.cse(cost / scale), "g": ca.cse(G)}
        opts = dict(IPOPT_OPTIONS)
        opts.update(options)
        self._nlp_fn = ca.Function("nlp", [w, s], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
        self._nlp, self._opts = nlp, opts
        self._solver = self._warm_solver = None  # the IPOPT instances, built by prebuild or on first use

    # ------------------------------------------------------------------ packing
    def pack(self, p, xs, us, zs=None, zms=None, s=None, xms=None) -> np.ndarray:
        """Pack physical ``p``, per-phase knot arrays ``xs[i] (N+1, nx)``, ``us[i]`` and (phases
        with algebraic variables) ``zs[i] (N+1, nz)``, ``zms[i] (N, nz)`` into scaled ``w``.

        The separated form's midpoint states are ``xms[i] (N, nx)`` when given, else the cubic's
        midpoints from the knots when the static parameters ``s`` are given (the interval
        length depends on them), else the knots' averages.
        """
        w = np.empty(self.n_w)
        w[: self.n_params] = np.asarray(p, float) / self.p_scale
        for i, (ph, (a, b, nx, nu, n, nz)) in enumerate(zip(self.phases, self._slices)):
            x = np.asarray(xs[i], float).reshape(n + 1, nx)
            u = np.asarray(us[i], float).reshape(n + 1, nu)
            z = np.zeros((n + 1, nz)) if zs is None or not nz else np.asarray(zs[i], float).reshape(n + 1, nz)
            knots = np.hstack([x / np.asarray(ph.x_scale, float), u / np.asarray(ph.u_scale, float),
                               z / np.asarray(ph.z_scale, float) if nz else z]).reshape(-1)
            w[a:a + knots.size] = knots
            mids = []
            if self.separated:
                xm = (np.asarray(xms[i], float).reshape(n, nx) if xms is not None
                      else self._cubic_midpoints(i, x, u, z, p, s))
                mids.append(xm / np.asarray(ph.x_scale, float))
            if nz:
                zm = 0.5 * (z[:-1] + z[1:]) if zms is None else np.asarray(zms[i], float).reshape(n, nz)
                mids.append(zm / np.asarray(ph.z_scale, float))
            if mids:
                w[a + knots.size:b] = np.hstack(mids).reshape(-1)
        return w

    def _cubic_midpoints(self, i, x, u, z, p, s) -> np.ndarray:
        """``(N, nx)`` midpoint states of phase ``i`` from its knots (see :meth:`pack`)."""
        if s is None:
            return 0.5 * (x[:-1] + x[1:])
        ph = self.phases[i]
        fn = _cubic_midpoint_function(ph, self.n_params, self.n_static)
        mapped = fn.map(ph.n_intervals)
        xm = mapped(x[:-1].T, u[:-1].T, z[:-1].T, x[1:].T, u[1:].T, z[1:].T,
                    np.asarray(p, float), np.asarray(s, float).reshape(-1))
        return np.asarray(xm).T

    def unpack(self, w, with_algebraic=False):
        """Inverse of :meth:`pack`: physical ``(p, xs, us)`` (and ``zs, zms`` if asked)."""
        w = np.asarray(w, float).reshape(-1)
        p = w[: self.n_params] * self.p_scale
        xs, us, zs, zms = [], [], [], []
        nxm = self.separated
        for ph, (a, b, nx, nu, n, nz) in zip(self.phases, self._slices):
            m = (n + 1) * (nx + nu + nz)
            blk = w[a:a + m].reshape(n + 1, nx + nu + nz)
            xs.append(blk[:, :nx] * np.asarray(ph.x_scale, float))
            us.append(blk[:, nx:nx + nu] * np.asarray(ph.u_scale, float))
            mid = w[a + m:b].reshape(n, nx * nxm + nz)
            if nz:
                zsc = np.asarray(ph.z_scale, float)
                zs.append(blk[:, nx + nu:] * zsc)
                zms.append(mid[:, nx * nxm:] * zsc)
            else:
                zs.append(np.zeros((n + 1, 0)))
                zms.append(np.zeros((n, 0)))
        if with_algebraic:
            return p, xs, us, zs, zms
        return p, xs, us

    def midpoint_states(self, w) -> list[np.ndarray]:
        """The separated form's physical midpoint states ``(N, nx)`` per phase."""
        if not self.separated:
            raise ValueError("the compressed form has no midpoint state variables")
        w = np.asarray(w, float).reshape(-1)
        out = []
        for ph, (a, b, nx, nu, n, nz) in zip(self.phases, self._slices):
            mid = w[a + (n + 1) * (nx + nu + nz):b].reshape(n, nx + nz)
            out.append(mid[:, :nx] * np.asarray(ph.x_scale, float))
        return out

    def violation(self, w, s, lbw=None, ubw=None) -> float:
        """Largest violation of any constraint or variable bound at scaled ``w`` (constraint
        units); ``lbw``, ``ubw`` are the variable bounds of the solve (default: the built ones)."""
        lbw = self.lbw if lbw is None else lbw
        ubw = self.ubw if ubw is None else ubw
        gval = np.asarray(self._g_fn(w, s)).reshape(-1)
        v = np.concatenate([np.maximum(0, self.lbg - gval), np.maximum(0, gval - self.ubg),
                            np.maximum(0, lbw - w), np.maximum(0, w - ubw)])
        return float(v.max()) if v.size else 0.0

    def worst_constraint(self, w, s) -> tuple[float, str]:
        """The largest constraint violation and its label (for diagnostics)."""
        gval = np.asarray(self._g_fn(w, s)).reshape(-1)
        v = np.maximum(np.maximum(0, self.lbg - gval), np.maximum(0, gval - self.ubg))
        i = int(np.argmax(v)) if v.size else 0
        return (float(v[i]), self.g_labels[i]) if v.size else (0.0, "")

    def cost(self, w, s) -> float:
        return float(self._cost_fn(w, s))

    # ------------------------------------------------------------------ solving
    @property
    def solver(self):
        """The IPOPT instance of cold and primal starts (built on first use, see ``prebuild``)."""
        if self._solver is None:
            self._solver = self._nlpsol("collocation", self._opts, self._warm_solver)
        return self._solver

    def warm_solver(self):
        """The same NLP with IPOPT in primal-dual warm-start mode (built on first use).

        IPOPT's options are fixed per solver instance, so a warm start needs a second one; it
        reuses the first one's derivative functions (``hess_lag``, ``jac_g``, ``grad_f``), so
        building it costs no second symbolic differentiation.
        """
        if self._warm_solver is None:
            self._warm_solver = self._nlpsol("collocation_warm", {**self._opts, **WARM_START_OPTIONS}, self._solver)
        return self._warm_solver

    def _nlpsol(self, name, opts, other):
        """An IPOPT instance with ``opts``: differentiating the NLP, or with the derivative
        functions of the instance ``other`` when there is one (the same functions either way)."""
        if other is None and self.mapped:
            return ca.nlpsol(name, "ipopt", self._nlp_fn, {**opts, **self._derivatives})
        if other is None:
            return ca.nlpsol(name, "ipopt", self._nlp, opts)
        derivatives = {"hess_lag": "nlp_hess_l", "jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f"}
        return ca.nlpsol(name, "ipopt", self._nlp_fn,
                         {**opts, **{k: other.get_function(f) for k, f in derivatives.items()}})

    def solve(self, w0, s, lam_g0=None, lam_x0=None, lbw=None, ubw=None) -> CollocationResult:
        """Solve from the scaled initial guess ``w0`` with static parameters ``s``.

        ``lbw``, ``ubw`` (scaled, length ``n_w``) replace the variable bounds for this solve
        only (default: the bounds the phases were built with). With multipliers ``lam_g0`` and
        ``lam_x0`` (those of a neighbouring solve of this transcription) IPOPT starts
        primal-dual from them with a small barrier parameter (:data:`WARM_START_OPTIONS`): a
        continuation step then takes about half the iterations.

        Raises
        ------
        KeyboardInterrupt
            When SIGINT arrives during the solve. CasADi catches the interrupt inside IPOPT's
            callbacks, logs ``KeyboardInterruptException`` and returns the failed status
            ``NonIpopt_Exception_Thrown``; :func:`interrupt_guard` notices it and re-raises,
            so an interrupted solve is never reported as a failed start.
        """
        lbw = self.lbw if lbw is None else np.asarray(lbw, float)
        ubw = self.ubw if ubw is None else np.asarray(ubw, float)
        args = dict(x0=np.clip(w0, lbw, ubw), p=np.asarray(s, float).reshape(-1),
                    lbx=lbw, ubx=ubw, lbg=self.lbg, ubg=self.ubg)
        if lam_g0 is not None and lam_x0 is not None:
            args["lam_g0"] = lam_g0
            args["lam_x0"] = lam_x0
            solver = self.warm_solver()
        else:
            solver = self.solver
        t0 = time.perf_counter()
        with interrupt_guard() as interrupted:
            try:
                sol = solver(**args)
            except RuntimeError as exc:  # evaluation errors (NaN in dynamics) surface here
                sol, error = None, f"error: {exc}".splitlines()[0][:120]
        if interrupted():
            raise KeyboardInterrupt
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        iters = int(stats.get("iter_count", 0) or 0)
        if sol is None:
            return self._result(np.asarray(w0, float), s, False, error, iters, elapsed, None, None, lbw, ubw)
        w = np.asarray(sol["x"]).reshape(-1)
        status = str(stats.get("return_status", "unknown"))
        return self._result(w, s, bool(stats.get("success", False)), status, iters, elapsed,
                            np.asarray(sol["lam_g"]).reshape(-1), np.asarray(sol["lam_x"]).reshape(-1), lbw, ubw)

    def _result(self, w, s, success, status, iters, elapsed, lam_g, lam_x, lbw, ubw):
        p, xs, us, zs, _ = self.unpack(w, with_algebraic=True)
        s = np.asarray(s, float).reshape(-1)
        times = []
        for ph in self.phases:
            T = float(ca.evalf(ph.duration(ca.DM(p), ca.DM(s))))
            times.append(np.linspace(0.0, T, ph.n_intervals + 1))
        finite = np.all(np.isfinite(w))
        viol = self.violation(w, s, lbw, ubw) if finite else float("inf")
        obj = self.cost(w, s) if finite else float("nan")
        return CollocationResult(success, status, iters, elapsed, obj, p, times, xs, us, viol, w,
                                 lam_g, lam_x, zs)
