"""Multi-phase Hermite–Simpson direct collocation, solved by IPOPT through CasADi.

This is the transcription DIRCOL uses (von Stryk 1993, cited as [15] in Hardt et al., seed
``003``, section 5): on every interval the state is a cubic Hermite polynomial fixed by the
values and the dynamics at both knots, the control is linear between knots, and the cubic is
required to satisfy the dynamics at the interval's midpoint (Simpson's rule). Each phase has
its own mesh; phases are joined by boundary constraints the caller writes.

Notes
-----
Dimensions (per phase ``i``): ``nx`` states, ``nu`` controls, ``N`` intervals (``N + 1`` knots),
``np`` parameters shared by all phases, ``ns`` static (non-decision) NLP parameters such as the
average speed. The decision vector is ordered as::

    w = [ p_1 .. p_np,
          phase 0: x_0, u_0, x_1, u_1, ..., x_N, u_N,   (knot-major, state before control)
          phase 1: x_0, u_0, ..., x_N, u_N,
          ... ]

so its length is ``np + sum_i (N_i + 1)(nx_i + nu_i)``. A phase with ``nz`` algebraic
variables (implicit dynamics) stores ``x_k, u_k, z_k`` at each knot and then the ``N``
midpoint values ``z_m0 .. z_m(N-1)`` after its last knot, adding ``(2 N + 1) nz`` entries. Every entry is *scaled*: the physical
value is ``scale * w`` with the per-variable scale vectors of :class:`PhaseSpec` and the
parameter scale, so that IPOPT sees variables of order one. On interval ``k`` of length
``h = T_i / N_i`` (``T_i`` the phase duration, a function of the parameters), with
``f_k = f(x_k, u_k)``::

    x_m = (x_k + x_{k+1}) / 2 + h (f_k - f_{k+1}) / 8          (cubic at the midpoint)
    u_m = (u_k + u_{k+1}) / 2                                   (linear control)
    0   = x_{k+1} - x_k - h (f_k + 4 f(x_m, u_m) + f_{k+1}) / 6 (Simpson defect)

The defects are divided by the state scale. The running cost ``L(x, u)`` is integrated by
Simpson's rule with the same midpoint values, which is exact for ``u^T u`` with linear ``u``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..errors import InputError

# CasADi loads its OpenBLAS (MUMPS's BLAS) with the first IPOPT solver. Its threads buy nothing
# on KKT systems of a few hundred rows and contend with a sweep's worker processes: one thread
# (unless the user chose otherwise) took the four-case sweep from 28.6 to 25.4 s (median of 3,
# 2 workers on 2 cores).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

Dynamics = Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX]
"""``f(x, u, p, s) -> xdot`` on CasADi SX (``p`` parameters, ``s`` static parameters)."""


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
    integrand: Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX] | None = None
    path: Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX] | None = None
    path_lb: Sequence[float] = ()
    path_ub: Sequence[float] = ()
    path_at_midpoints: bool = False
    nz: int = 0
    z_lb: Sequence[float] = ()
    z_ub: Sequence[float] = ()
    z_scale: Sequence[float] = ()
    residual: Callable | None = None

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


@dataclass(frozen=True)
class Trajectory:
    """Symbolic (while building) or numeric (after solving) knot values of one phase."""

    x: list          # N+1 state vectors
    u: list          # N+1 control vectors
    duration: object
    z: list = None   # N+1 algebraic vectors (None entries when the phase has none)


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
    w: np.ndarray = field(repr=False, default=None)
    lam_g: np.ndarray = field(repr=False, default=None)
    lam_x: np.ndarray = field(repr=False, default=None)
    z: list = None        # per phase: (N+1, nz) algebraic knot values


WARM_START_OPTIONS = {
    # a neighbour's multipliers are only useful if IPOPT neither resets them nor pushes the
    # start far inside its bounds (tested at 13-60 m/min in 3 m/min steps: 164 instead of 265
    # iterations, same costs; it also follows the neighbour's branch more strictly). Under the
    # adaptive barrier strategy mu_init made no measurable difference (1e-4 to 1e-1: the same
    # 133 iterations in 3.9 m/min steps); it is set small for the monotone strategy's sake.
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_bound_frac": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_frac": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
}
"""IPOPT options of :meth:`Transcription.warm_solver`."""


def hermite_simpson_defect(f, xk, xk1, uk, uk1, h):
    """Return ``(defect, x_mid, u_mid)`` of one Hermite–Simpson interval (DIRCOL's scheme).

    ``f(x, u)`` is the right-hand side. Works on NumPy arrays and CasADi expressions alike.

    >>> import numpy as np
    >>> f = lambda x, u: np.array([x[1], u[0]])      # double integrator
    >>> d, xm, um = hermite_simpson_defect(f, np.array([0., 0.]), np.array([1., 0.]),
    ...                                    np.array([6.]), np.array([-6.]), 1.0)
    >>> np.allclose(d, 0), xm.tolist(), um.tolist()  # x = 3t^2 - 2t^3 is exact on this mesh
    (True, [0.5, 1.5], [0.0])
    """
    fk = f(xk, uk)
    fk1 = f(xk1, uk1)
    xm = 0.5 * (xk + xk1) + h / 8.0 * (fk - fk1)
    um = 0.5 * (uk + uk1)
    fm = f(xm, um)
    defect = xk1 - xk - h / 6.0 * (fk + 4.0 * fm + fk1)
    return defect, xm, um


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
    solver : {"ipopt", "fatrop"}
    options : dict, optional
        Solver options merged over the defaults.
    """

    def __init__(self, phases, n_params, p_lb, p_ub, p_scale, n_static, boundary,
                 terminal_cost=None, cost_transform=None, objective_scale=1.0,
                 solver="ipopt", options=None, expand=True):
        self.phases = tuple(phases)
        self.n_params = int(n_params)
        self.n_static = int(n_static)
        self.p_scale = np.asarray(p_scale, float).reshape(-1)
        self.p_lb = np.asarray(p_lb, float).reshape(-1)
        self.p_ub = np.asarray(p_ub, float).reshape(-1)
        if np.any(self.p_lb > self.p_ub):
            raise InputError("a parameter lower bound exceeds its upper bound")
        self.solver_name = solver
        self._build(boundary, terminal_cost, cost_transform, objective_scale, options or {}, expand)

    # ------------------------------------------------------------------ building
    def _build(self, boundary, terminal_cost, cost_transform, objective_scale, options, expand):
        w_parts, lbw, ubw = [], [], []
        s = ca.SX.sym("s", self.n_static)
        pw = ca.SX.sym("p", self.n_params)
        p = pw * self.p_scale
        w_parts.append(pw)
        lbw.append(self.p_lb / self.p_scale)
        ubw.append(self.p_ub / self.p_scale)
        g, lbg, ubg, labels = [], [], [], []
        trajectories = []
        cost = 0
        self._slices = []
        offset = self.n_params
        for ph in self.phases:
            xs = np.asarray(ph.x_scale, float)
            us = np.asarray(ph.u_scale, float)
            T = ph.duration(p, s)
            h = T / ph.n_intervals
            X, U, Z = [], [], []
            start = offset
            nz = ph.nz
            zs = np.asarray(ph.z_scale, float) if nz else np.zeros(0)
            for k in range(ph.n_intervals + 1):
                xk = ca.SX.sym(f"{ph.name}_x{k}", ph.nx)
                uk = ca.SX.sym(f"{ph.name}_u{k}", ph.nu)
                zk = ca.SX.sym(f"{ph.name}_z{k}", nz)
                w_parts += [xk, uk, zk]
                lbw += [np.asarray(ph.x_lb, float) / xs, np.asarray(ph.u_lb, float) / us,
                        np.asarray(ph.z_lb, float).reshape(-1) / zs if nz else np.zeros(0)]
                ubw += [np.asarray(ph.x_ub, float) / xs, np.asarray(ph.u_ub, float) / us,
                        np.asarray(ph.z_ub, float).reshape(-1) / zs if nz else np.zeros(0)]
                X.append(xk * xs)
                U.append(uk * us)
                Z.append(zk * zs if nz else None)
                offset += ph.nx + ph.nu + nz
            ZM = []
            for k in range(ph.n_intervals if nz else 0):
                zk = ca.SX.sym(f"{ph.name}_zm{k}", nz)
                w_parts.append(zk)
                lbw.append(np.asarray(ph.z_lb, float).reshape(-1) / zs)
                ubw.append(np.asarray(ph.z_ub, float).reshape(-1) / zs)
                ZM.append(zk * zs)
                offset += nz
            self._slices.append((start, offset, ph.nx, ph.nu, ph.n_intervals, nz))
            if nz:
                f = lambda x, u, z, _ph=ph: _ph.dynamics(x, u, p, s, z)
                pathf = (lambda x, u, z, _ph=ph: _ph.path(x, u, p, s, z)) if ph.path else None
            else:
                f = lambda x, u, z, _ph=ph: _ph.dynamics(x, u, p, s)
                pathf = (lambda x, u, z, _ph=ph: _ph.path(x, u, p, s)) if ph.path else None
            F = [f(X[k], U[k], Z[k]) for k in range(ph.n_intervals + 1)]
            for k in range(ph.n_intervals):
                xm = 0.5 * (X[k] + X[k + 1]) + h / 8.0 * (F[k] - F[k + 1])
                um = 0.5 * (U[k] + U[k + 1])
                zm = ZM[k] if nz else None
                fm = f(xm, um, zm)
                d = X[k + 1] - X[k] - h / 6.0 * (F[k] + 4.0 * fm + F[k + 1])
                g.append(d / xs)
                lbg.append(np.zeros(ph.nx))
                ubg.append(np.zeros(ph.nx))
                labels += [f"{ph.name}: defect interval {k}"] * ph.nx
                if nz:
                    r = ph.residual(xm, um, zm, p, s)
                    g.append(r)
                    lbg.append(np.zeros(r.numel()))
                    ubg.append(np.zeros(r.numel()))
                    labels += [f"{ph.name}: algebraic residual at midpoint {k}"] * r.numel()
                if ph.integrand is not None:
                    cost = cost + h / 6.0 * (ph.integrand(X[k], U[k], p, s)
                                             + 4.0 * ph.integrand(xm, um, p, s)
                                             + ph.integrand(X[k + 1], U[k + 1], p, s))
                if pathf is not None and ph.path_at_midpoints:
                    e = pathf(xm, um, zm)
                    g.append(e)
                    lbg.append(np.asarray(ph.path_lb, float))
                    ubg.append(np.asarray(ph.path_ub, float))
                    labels += [f"{ph.name}: path at midpoint {k}"] * e.numel()
            for k in range(ph.n_intervals + 1):
                if nz:
                    r = ph.residual(X[k], U[k], Z[k], p, s)
                    g.append(r)
                    lbg.append(np.zeros(r.numel()))
                    ubg.append(np.zeros(r.numel()))
                    labels += [f"{ph.name}: algebraic residual at knot {k}"] * r.numel()
                if pathf is not None:
                    e = pathf(X[k], U[k], Z[k])
                    g.append(e)
                    lbg.append(np.asarray(ph.path_lb, float))
                    ubg.append(np.asarray(ph.path_ub, float))
                    labels += [f"{ph.name}: path at knot {k}"] * e.numel()
            trajectories.append(Trajectory(X, U, T, Z))
        for b in boundary(trajectories, p, s):
            g.append(b.expr)
            lbg.append(np.asarray(b.lb, float).reshape(-1))
            ubg.append(np.asarray(b.ub, float).reshape(-1))
            labels += [b.label] * b.expr.numel()
        if terminal_cost is not None:
            cost = cost + terminal_cost(p, s)
        if cost_transform is not None:
            cost = cost_transform(cost, p, s)
        w = ca.vertcat(*w_parts)
        G = ca.vertcat(*g)
        self.n_w = w.numel()
        self.n_g = G.numel()
        self.lbw = np.concatenate(lbw)
        self.ubw = np.concatenate(ubw)
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        self.g_labels = labels
        self._cost_fn = ca.Function("cost", [w, s], [cost])
        self._g_fn = ca.Function("g", [w, s], [G])
        scale = objective_scale(p, s) if callable(objective_scale) else objective_scale
        # common subexpressions merged (the same kinematics enter the dynamics, the contact
        # residuals and the path constraints of a knot): Hessian 3.6 -> 2.8 ms per evaluation,
        # a warm solve on (10, 4) 0.10 -> 0.085 s
        nlp = {"x": w, "p": s, "f": ca.cse(cost / scale), "g": ca.cse(G)}
        if self.solver_name == "ipopt":
            opts = {
                "ipopt.print_level": 0,
                "print_time": False,
                # IPOPT cuts a step back when an iterate leaves the dynamics' domain (NaN from
                # the inverse kinematics); CasADi's per-evaluation warning about it is noise
                "show_eval_warnings": False,
                "ipopt.sb": "yes",
                "ipopt.tol": 1e-8,
                "ipopt.constr_viol_tol": 1e-8,
                "ipopt.max_iter": 1000,
                "ipopt.mu_strategy": "adaptive",
                "ipopt.linear_solver": "mumps",
            }
        elif self.solver_name == "fatrop":
            opts = {"print_time": False, "show_eval_warnings": False, "structure_detection": "auto",
                    "fatrop.print_level": 0}
        else:
            raise InputError(f"unknown NLP solver {self.solver_name!r} (use ipopt or fatrop)")
        opts.update(options)
        self.solver = ca.nlpsol("collocation", self.solver_name, nlp, opts)
        self._nlp, self._opts, self._warm_solver = nlp, opts, None

    # ------------------------------------------------------------------ packing
    def pack(self, p, xs, us, zs=None, zms=None) -> np.ndarray:
        """Pack physical ``p``, per-phase knot arrays ``xs[i] (N+1, nx)``, ``us[i]`` and (phases
        with algebraic variables) ``zs[i] (N+1, nz)``, ``zms[i] (N, nz)`` into scaled ``w``."""
        w = np.empty(self.n_w)
        w[: self.n_params] = np.asarray(p, float) / self.p_scale
        for i, (ph, (a, b, nx, nu, n, nz)) in enumerate(zip(self.phases, self._slices)):
            x = np.asarray(xs[i], float).reshape(n + 1, nx) / np.asarray(ph.x_scale, float)
            u = np.asarray(us[i], float).reshape(n + 1, nu) / np.asarray(ph.u_scale, float)
            blocks = [x, u]
            if nz:
                zsc = np.asarray(ph.z_scale, float)
                z = np.zeros((n + 1, nz)) if zs is None else np.asarray(zs[i], float).reshape(n + 1, nz)
                blocks.append(z / zsc)
                zm = 0.5 * (z[:-1] + z[1:]) if zms is None else np.asarray(zms[i], float).reshape(n, nz)
            knots = np.hstack(blocks).reshape(-1)
            w[a:a + knots.size] = knots
            if nz:
                w[a + knots.size:b] = (zm / zsc).reshape(-1)
        return w

    def unpack(self, w, with_algebraic=False):
        """Inverse of :meth:`pack`: physical ``(p, xs, us)`` (and ``zs, zms`` if asked)."""
        w = np.asarray(w, float).reshape(-1)
        p = w[: self.n_params] * self.p_scale
        xs, us, zs, zms = [], [], [], []
        for ph, (a, b, nx, nu, n, nz) in zip(self.phases, self._slices):
            m = (n + 1) * (nx + nu + nz)
            blk = w[a:a + m].reshape(n + 1, nx + nu + nz)
            xs.append(blk[:, :nx] * np.asarray(ph.x_scale, float))
            us.append(blk[:, nx:nx + nu] * np.asarray(ph.u_scale, float))
            if nz:
                zsc = np.asarray(ph.z_scale, float)
                zs.append(blk[:, nx + nu:] * zsc)
                zms.append(w[a + m:b].reshape(n, nz) * zsc)
            else:
                zs.append(np.zeros((n + 1, 0)))
                zms.append(np.zeros((n, 0)))
        if with_algebraic:
            return p, xs, us, zs, zms
        return p, xs, us

    def violation(self, w, s) -> float:
        """Largest violation of any constraint or variable bound at scaled ``w`` (constraint units)."""
        gval = np.asarray(self._g_fn(w, s)).reshape(-1)
        v = np.concatenate([np.maximum(0, self.lbg - gval), np.maximum(0, gval - self.ubg),
                            np.maximum(0, self.lbw - w), np.maximum(0, w - self.ubw)])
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
    def warm_solver(self):
        """The same NLP with IPOPT in primal-dual warm-start mode (built on first use).

        IPOPT's options are fixed per solver instance, so a warm start needs a second one; it
        reuses the first one's derivative functions (``hess_lag``, ``jac_g``, ``grad_f``), so
        building it costs no second symbolic differentiation.
        """
        if self._warm_solver is None:
            if self.solver_name != "ipopt":
                raise InputError(f"primal-dual warm starts need ipopt, not {self.solver_name}")
            opts = dict(self._opts)
            opts.update(WARM_START_OPTIONS)
            opts.update(hess_lag=self.solver.get_function("nlp_hess_l"),
                        jac_g=self.solver.get_function("nlp_jac_g"),
                        grad_f=self.solver.get_function("nlp_grad_f"))
            self._warm_solver = ca.nlpsol("collocation_warm", "ipopt", self._nlp, opts)
        return self._warm_solver

    def solve(self, w0, s, lam_g0=None, lam_x0=None) -> CollocationResult:
        """Solve from the scaled initial guess ``w0`` with static parameters ``s``.

        With multipliers ``lam_g0`` and ``lam_x0`` (those of a neighbouring solve of this
        transcription) IPOPT starts primal-dual from them with a small barrier parameter
        (:data:`WARM_START_OPTIONS`): a continuation step then takes about half the iterations.
        """
        args = dict(x0=np.clip(w0, self.lbw, self.ubw), p=np.asarray(s, float).reshape(-1),
                    lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        solver = self.solver
        if lam_g0 is not None and lam_x0 is not None:
            args["lam_g0"] = lam_g0
            args["lam_x0"] = lam_x0
            solver = self.warm_solver()
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # evaluation errors (NaN in dynamics) surface here
            stats = solver.stats()
            elapsed = time.perf_counter() - t0
            w = np.asarray(w0, float)
            return self._result(w, s, False, f"error: {exc}".splitlines()[0][:120],
                                int(stats.get("iter_count", 0) or 0), elapsed, None, None)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        w = np.asarray(sol["x"]).reshape(-1)
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False))
        iters = int(stats.get("iter_count", -1) or 0)
        if self.solver_name == "fatrop":
            iters = int(stats.get("iterations", {}).get("iter", [iters])[-1]) if isinstance(
                stats.get("iterations"), dict) and stats["iterations"].get("iter") else iters
        return self._result(w, s, success, status, iters, elapsed,
                            np.asarray(sol["lam_g"]).reshape(-1), np.asarray(sol["lam_x"]).reshape(-1))

    def _result(self, w, s, success, status, iters, elapsed, lam_g, lam_x):
        p, xs, us, zs, _ = self.unpack(w, with_algebraic=True)
        s = np.asarray(s, float).reshape(-1)
        times = []
        for ph in self.phases:
            T = float(ca.evalf(ph.duration(ca.DM(p), ca.DM(s))))
            times.append(np.linspace(0.0, T, ph.n_intervals + 1))
        finite = np.all(np.isfinite(w))
        viol = self.violation(w, s) if finite else float("inf")
        obj = self.cost(w, s) if finite else float("nan")
        return CollocationResult(success, status, iters, elapsed, obj, p, times, xs, us, viol, w,
                                 lam_g, lam_x, zs)


def interpolate_knots(t_old, values, t_new):
    """Linear interpolation of knot values (rows) onto new knot times, for re-meshing guesses."""
    values = np.asarray(values, float)
    return np.column_stack([np.interp(t_new, t_old, values[:, j]) for j in range(values.shape[1])])
