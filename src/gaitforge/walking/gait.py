"""Solve one minimum-energy periodic gait (Hardt et al., sections 3.4–5).

One step: liftoff of the rear leg (optionally with the impulse ``p2``), single support for
85 % of the step time, heel strike at step length ``p1``, double support to the next liftoff;
periodic with the legs relabelled and x shifted by ``p1``. The cost is eq. (4)–(5),
``J = (int u^T u dt + w p2^2) / p1`` in SI units (N^2 m^2 s per metre).

:class:`WalkingNLP` builds a transcription once per (formulation, ankle, mesh, bounds) and is
re-used for every speed, liftoff setting and step-length choice (these change only bounds and
static parameters). :func:`solve_gait` runs IPOPT, then verifies the result (constraint
violation including contact drift, interval-by-interval re-integration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import multibody as mb
from ..errors import InputError
from ..memo import Memo, built
from .collocate import Transcription
from .formulation_full import FullFormulation
from .problem import GaitProblem
from .verify import ResimReport, integrate_intervals, interval_integrator, report, resimulate

COST_SCALE_FLOOR = 10.0

P_SCALE = (0.2, 5.0)
"""Scales of the parameter variables ``w[0]`` (step length, m) and ``w[1]`` (liftoff impulse, N·s)."""


@dataclass(frozen=True)
class PhaseData:
    """Knot values of one phase in full coordinates."""

    t: np.ndarray      # (N+1,) time from the step's start
    q: np.ndarray      # (N+1, nq): nq = 7 on this five-link path (any nq: general_gait.PhaseRecord)
    v: np.ndarray      # (N+1, nq)
    u: np.ndarray      # (N+1, 6) here: hip1, knee1, hip2, knee2, ankle1, ankle2
    forces: np.ndarray  # (N+1, 2 * contacts)


@dataclass(frozen=True)
class GaitSolution:
    """A solved gait with its verification. ``success`` False means: do not report the cost."""

    problem: GaitProblem
    formulation: str
    nodes: tuple[int, int]
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    cost_per_m: float
    step_length: float
    impulse: float
    step_time: float
    max_violation: float
    contact_drift: float
    resim_error: float
    phases: tuple[PhaseData, PhaseData]
    mesh_converged: bool | None = None
    mesh_history: tuple = ()
    w: np.ndarray | None = field(default=None, repr=False)
    static: np.ndarray | None = field(default=None, repr=False)
    total_solve_time_s: float | None = None
    """IPOPT time summed over every start, relaxation and mesh level that led here."""
    total_iterations: int | None = None
    lam_g: np.ndarray | None = field(default=None, repr=False)
    """IPOPT's constraint and bound multipliers (of the problem scaled by ``static[1]``)."""
    lam_x: np.ndarray | None = field(default=None, repr=False)
    start: str = "search"
    """Where the coarse-mesh solve started: ``"search"`` (the default starts and continuations),
    ``"stored start"`` (a :class:`~.library.GaitLibrary` start) or ``"remembered"`` (the whole
    result recalled from the library)."""

    def summary(self) -> dict:
        """The JSON-able summary the CLI prints (its keys are part of the CLI's JSON output)."""
        return {
            "status": self.status, "success": self.success, "speed_m_per_min": self.problem.speed,
            "case": self.problem.case, "formulation": self.formulation, "nodes": list(self.nodes),
            "iterations": self.iterations, "solve_time_s": self.solve_time_s,
            "total_iterations": self.total_iterations, "total_solve_time_s": self.total_solve_time_s,
            "cost_per_m": self.cost_per_m if self.success else None,
            "step_length": self.step_length, "step_time": self.step_time, "impulse": self.impulse,
            "max_violation": self.max_violation, "contact_drift": self.contact_drift,
            "resim_error": self.resim_error, "mesh_converged": self.mesh_converged,
            "mesh_history": [list(m) for m in self.mesh_history], "start": self.start,
        }


def _model():
    from ..models import five_link

    return five_link()


def formulation_class(name: str, memo: Memo | None = None):
    """The formulation class for a :data:`~.problem.FORMULATIONS` name (the full-coordinate
    ones given ``memo`` for their dynamics Functions)."""
    import functools

    if name == "full":
        return functools.partial(FullFormulation, memo=memo)
    if name == "full-explicit":
        return functools.partial(FullFormulation, implicit=False, memo=memo)
    from .formulation_reduced import ReducedFormulation

    if name == "reduced-cartesian":
        return functools.partial(ReducedFormulation, hip_coordinates="cartesian")
    return ReducedFormulation


class WalkingNLP:
    """A transcription of the step for one (formulation, ankle, mesh, bounds), re-usable."""

    def __init__(self, problem: GaitProblem, nodes=None, solver="ipopt", options=None, memo=None,
                 prebuild: str = "cold", compiled: bool = False):
        self.problem = problem
        # (SolverCache, this NLP's key in it): the cache whose memo stores this NLP's solves
        self._memo: SolverCache | None = memo[0] if memo is not None else None
        self._memo_tag = memo[1] if memo is not None else None
        self.nodes = tuple(nodes or problem.nodes)
        self.model = problem.model if problem.model is not None else _model()
        functions = self._memo.functions if self._memo is not None else None
        self.form = formulation_class(problem.formulation, functions)(self.model, problem, self.nodes)
        self._integrators: tuple | None = None
        self._points: Any = None
        b = problem.bounds
        self.tr = Transcription(
            self.form.phase_specs(), 2, [b.step_length_min, 0.0], [b.step_length_max, b.impulse_max],
            list(P_SCALE), 2, self.form.boundary,
            terminal_cost=lambda p, s: problem.impulse_weight * p[1] ** 2,
            cost_transform=lambda J, p, s: J / p[0],
            objective_scale=lambda p, s: s[1], solver=solver, options=options, prebuild=prebuild,
            mapped=problem.formulation == "full",  # only its per-point derivatives are small (docs/walking.md)
            compiled=compiled and problem.formulation == "full")
        self.compiled = self.tr.compiled

    def bounds_for(self, problem: GaitProblem):
        """Variable bounds with the per-solve parameter boxes (step length, impulse, step time)."""
        b = problem.bounds
        lbw, ubw = self.tr.lbw.copy(), self.tr.ubw.copy()
        v = problem.speed_si
        lo = max(b.step_length_min, v * b.step_time_min)
        hi = min(b.step_length_max, v * b.step_time_max)
        if problem.step_length is not None:
            lo = hi = problem.step_length
        lbw[0], ubw[0] = lo / P_SCALE[0], hi / P_SCALE[0]
        ubw[1] = (b.impulse_max if problem.liftoff else 0.0) / P_SCALE[1]
        return lbw, ubw

    def same_structure(self, sol: GaitSolution) -> bool:
        """Whether ``sol`` was solved on this very transcription (its ``w`` can warm-start us)."""
        pr = sol.problem
        return (sol.w is not None and len(sol.w) == self.tr.n_w and sol.nodes == self.nodes
                and pr.ankle == self.problem.ankle and pr.formulation == self.problem.formulation
                and pr.bounds == self.problem.bounds and pr.impulse_weight == self.problem.impulse_weight)

    def solve(self, problem: GaitProblem, guess_phases=None, p_guess=None, verify=True, w0=None,
              warm: GaitSolution | None = None, duals=None) -> GaitSolution:
        """Solve from a full-coordinate guess ``[(q, v, u6), (q, v, u6)]`` and ``(p1, p2)``, or
        from a scaled decision vector ``w0`` of this transcription (a primal warm start), or
        from a solution ``warm`` of this transcription, primal and dual: its multipliers (and,
        unless a guess or ``w0`` is given, its decision vector) start IPOPT in warm-start mode
        (the continuation step of a sweep). ``duals`` = ``(lam_g (n_g,), lam_x (n_w,), scale)``
        are such multipliers given directly, with the objective scale they belong to (a stored
        start's, :class:`~.library.StartTable`)."""
        if duals is not None and (len(duals[0]) != self.tr.n_g or len(duals[1]) != self.tr.n_w):
            raise InputError("a primal-dual start needs multipliers of the same transcription")
        if warm is not None:
            if not self.same_structure(warm) or warm.lam_g is None or warm.lam_x is None or warm.static is None:
                raise InputError("a primal-dual warm start needs a solution of the same transcription")
            duals = (warm.lam_g, warm.lam_x, warm.static[1])
            if w0 is None and guess_phases is None:
                w0 = warm.w
        if w0 is None:
            p0 = np.array([p_guess[0], p_guess[1] if problem.liftoff else 0.0])
            xs, us, zs = self.form.from_full(guess_phases, p0)
            w0 = self.tr.pack(p0, xs, us, zs, s=[problem.speed_si, 1.0])
        else:
            w0 = np.array(w0, float)
            p0 = w0[:2] * self.tr.p_scale
            if not problem.liftoff:
                w0[1] = 0.0
            self.form.from_full([], p0)  # lets a formulation record the step length
        v = problem.speed_si
        J0 = self.tr.cost(w0, [v, 1.0])
        s = np.array([v, max(COST_SCALE_FLOOR, abs(J0) if np.isfinite(J0) else 1e3)])
        lbw, ubw = self.bounds_for(problem)
        lam_g0 = lam_x0 = None
        if duals is not None:
            # IPOPT minimises J / s[1]: the multipliers scale with 1 / s[1]
            lam_g0, lam_x0 = duals[0] * (duals[2] / s[1]), duals[1] * (duals[2] / s[1])
        key = None
        memo = self._memo
        if memo is not None and memo.memo is not None:
            key = (self._memo_tag, problem, np.clip(w0, lbw, ubw).tobytes(), s.tobytes(), lbw.tobytes(), ubw.tobytes(),
                   None if lam_g0 is None or lam_x0 is None else (lam_g0.tobytes(), lam_x0.tobytes()))
            hit = memo.recall(key)
            if hit is not None:
                return self.verify(hit) if verify else hit
        res = self.tr.solve(w0, s, lam_g0, lam_x0, lbw=lbw, ubw=ubw)
        if key is not None and memo is not None:
            sol = self._finish(problem, res, s, False)
            memo.store(key, sol)
            return self.verify(sol) if verify else sol
        return self._finish(problem, res, s, verify)

    def verify(self, sol: GaitSolution) -> GaitSolution:
        """Add the interval-by-interval re-simulation error to a solution of this transcription."""
        import dataclasses

        if not sol.success or np.isfinite(sol.resim_error):
            return sol
        p, xs, us = self.tr.unpack(sol.w)
        times = [ph.t - sol.phases[0].t[0] for ph in sol.phases]
        times[1] = times[1] - times[1][0]
        return dataclasses.replace(sol, resim_error=self.resimulate(p, sol.static, times, xs, us).max_error)

    def resimulate(self, p, s, times, xs, us) -> ResimReport:
        """:func:`~.verify.resimulate` of a solution of this transcription (parameters ``p``,
        statics ``s``; per phase ``times (N+1,)``, ``xs (N+1, 14)``, ``us (N+1, nu)``). For a
        formulation with :meth:`rhs_functions` the interval integrators are built once, with
        ``p`` and ``s`` as their parameters, and kept by this NLP for its next solutions."""
        if not hasattr(self.form, "rhs_functions"):
            return resimulate(self.form.numeric_rhs(p, s), times, xs, us)
        integrators = self._interval_integrators()
        theta = np.concatenate([np.asarray(p, float).ravel(), np.asarray(s, float).ravel()])
        return report([integrate_intervals(integ, np.asarray(t, float), np.asarray(x, float),
                                           np.asarray(u, float), theta)
                       for integ, t, x, u in zip(integrators, times, xs, us)])

    def prepare_verification(self) -> None:
        """Build now what verifying a solution needs (the interval integrators of
        :meth:`resimulate`, the contact-points Function of the drift check), e.g. while this
        NLP waits for its guess; otherwise the first verification builds them."""
        self._contact_points()
        if hasattr(self.form, "rhs_functions"):
            self._interval_integrators()

    def _interval_integrators(self) -> tuple:
        """The interval integrators of both phases (built once per NLP)."""
        if self._integrators is None:
            fns = self.form.rhs_functions()
            if self.compiled:   # the right-hand sides in C too, with the Jacobian CVODES asks for
                from ..multibody.codegen import QUICK_FLAGS, compile_function

                fns = [compile_function(F, flags=QUICK_FLAGS, with_jacobian=True).function for F in fns]
            self._integrators = tuple(interval_integrator(F, 4) for F in fns)
        return self._integrators

    def _contact_points(self):
        """``q (nq, K) -> contact points (2 n_contacts, K)`` as one CasADi Function of many
        knots (built once per NLP: a verification's drift check is then one call, not one
        per knot)."""
        if self._points is None:
            import casadi as ca

            q = ca.SX.sym("q", self.model.nq)
            self._points = ca.Function("contact_points", [q], [ca.vec(mb.contact_points(self.model, q))])
        return self._points

    def _finish(self, problem, res, s, verify):
        p = res.p
        xs, us = res.x, res.u
        full = self.form.to_full(xs, us, p)
        forces = self.form.contact_forces(xs, us, p, s, res.z) if np.all(np.isfinite(res.w)) else [
            np.full((len(x), 2), np.nan) for x in xs]
        T1 = res.times[0][-1]
        phases = (PhaseData(res.times[0], *full[0], forces[0]),
                  PhaseData(res.times[1] + T1, *full[1], forces[1]))
        drift = contact_drift(self.model, phases, p[0], self._contact_points()) if res.success else float("inf")
        resim = float("inf")
        if verify and res.success:
            resim = self.resimulate(p, s, res.times, xs, us).max_error
        return GaitSolution(
            problem=problem, formulation=problem.formulation, nodes=self.nodes, success=res.success,
            status=res.status, iterations=res.iterations, solve_time_s=res.solve_time_s,
            cost_per_m=res.objective, step_length=float(p[0]), impulse=float(p[1]),
            step_time=float(p[0] / problem.speed_si), max_violation=max(res.max_violation, drift),
            contact_drift=drift, resim_error=resim, phases=phases, w=res.w, static=np.asarray(s, float),
            lam_g=res.lam_g, lam_x=res.lam_x)


def contact_drift(model, phases, step_length, points=None) -> float:
    """Largest distance of a stance foot from its nominal ground point over all knots.

    ``points`` (optional) is a CasADi Function ``q (nq,) -> vec(contact_points)`` (x of every
    contact, then y), evaluated on all knots of a phase at once; the same numbers as the
    knot-by-knot :func:`~gaitforge.multibody.contact_points` (tested)."""
    if points is not None:
        worst = 0.0
        for i, ph in enumerate(phases):
            xy = np.asarray(points.map(len(ph.q))(np.asarray(ph.q, float).T))
            k = xy.shape[0] // 2
            worst = max(worst, float(np.max(np.hypot(xy[0], xy[k]))))
            if i == 1:
                worst = max(worst, float(np.max(np.hypot(xy[1] - step_length, xy[k + 1]))))
        return worst
    worst = 0.0
    for i, ph in enumerate(phases):
        for q in ph.q:
            pts = mb.contact_points(model, q)
            worst = max(worst, float(np.hypot(*pts[0])))
            if i == 1:
                worst = max(worst, float(np.hypot(pts[1, 0] - step_length, pts[1, 1])))
    return worst


class SolverCache:
    """Transcriptions built for one search, and (with ``memo``) the solves already done on them.

    Building a :class:`WalkingNLP` costs seconds while a warm solve costs a tenth of one, so a
    search (a sweep, :func:`~.continuation.solve_gait`, a sensitivity study) creates one cache
    and passes it to everything it calls. Its stores are :class:`gaitforge.memo.Memo` objects
    (bounded, least recently used entries go first) that live as long as their owner: nothing
    is kept between searches.

    Parameters
    ----------
    max_nlps : int
        Transcriptions kept (one per formulation, ankle setting, mesh and bounds).
    memo : bool
        Keep solve results: IPOPT is deterministic, so a solve repeated on the same NLP from the
        same start (a sweep's cross-seeding often repeats one) returns the stored result.
    max_memo : int
        Solve results kept when ``memo``.
    compiled : bool
        The full formulation's NLPs built here evaluate through compiled C code
        (``WalkingNLP(compiled=True)``: IPOPT's functions and the re-simulation's right-hand
        sides, compiled once per content, about a minute the first time): a warm solve takes
        about half the time (docs/walking.md, "Performance").

    Attributes
    ----------
    nlps, functions, memo : Memo, Memo, Memo or None
        The transcriptions; the dynamics Functions their formulations share
        (:func:`~.formulation_full.contact_dynamics`); the solve results (None without ``memo``).
    """

    def __init__(self, max_nlps: int = 16, memo: bool = False, max_memo: int = 2048, compiled: bool = False):
        self.max_nlps, self.max_memo = int(max_nlps), int(max_memo)
        self.compiled = bool(compiled)
        self.nlps = Memo(self.max_nlps)
        self.functions = Memo(64)
        self.memo: Memo | None = Memo(self.max_memo) if memo else None

    @property
    def memo_hits(self) -> int:
        """Solves returned from :attr:`memo`."""
        return self.memo.hits if self.memo is not None else 0

    def nlp(self, problem: GaitProblem, nodes=None, solver="ipopt", prebuild: str = "cold") -> "WalkingNLP":
        """The transcription for the problem's structure (speed, liftoff, step are per solve);
        ``prebuild`` (:class:`~.collocate.Transcription`) applies when it is built here."""
        nodes = tuple(nodes or problem.nodes)
        key = (problem.formulation, problem.ankle, nodes, problem.bounds, problem.impulse_weight,
               problem.model, solver)
        return built(self.nlps, key, lambda: WalkingNLP(problem, nodes, solver, memo=(self, key), prebuild=prebuild,
                                                        compiled=self.compiled))

    def recall(self, key):
        """A stored solve (or None)."""
        if self.memo is None or key not in self.memo:
            return None
        return self.memo.get(key, lambda: None)

    def store(self, key, sol):
        if self.memo is not None:
            self.memo.get(key, lambda: sol)


def nlp_for(problem: GaitProblem, nodes=None, solver="ipopt", cache: SolverCache | None = None,
            prebuild: str = "cold") -> WalkingNLP:
    """The :class:`WalkingNLP` for the problem's structure: from ``cache`` if given, else new
    (``prebuild``: which IPOPT instance a new one builds first, :class:`~.collocate.Transcription`)."""
    if cache is None:
        return WalkingNLP(problem, tuple(nodes or problem.nodes), solver, prebuild=prebuild)
    return cache.nlp(problem, nodes, solver, prebuild)


