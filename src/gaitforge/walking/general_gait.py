"""Solve, verify and report a gait of :class:`~.formulation_general.GeneralProblem`.

:class:`GeneralNLP` is the transcription of one structure (model, sequence, mesh, bounds,
objective), solved for any speed and step-length choice; a search builds each structure once in
the :class:`~gaitforge.memo.Memo` it creates and passes down (:func:`nlp_for`).
:func:`solve_general_gait` runs a small multistart over step-length guesses and continuations in
speed (the search of the five-link path of Hardt et al., "Obtaining Minimum Energy Biped Walking
Gaits with Symbolic Models and Numerical Optimal Control", in :mod:`gaitforge.walking.continuation`),
refines the mesh until the cost settles and verifies the kept gait: constraint violation, contact
drift of the held points, and interval-by-interval re-integration of the explicit contact
dynamics (:mod:`gaitforge.walking.verify`). :func:`speed_sweep` follows the optimum in speed as
the five-link path's sweep does (:mod:`gaitforge.walking.sweep`). Every gait reports the integral
of ``u^T u`` and the mechanical cost of transport whatever the objective.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..cache import Cache, key_fields
from ..errors import SolverError
from ..memo import Memo, built
from .collocate import Transcription
from .formulation_general import (
    GeneralFormulation,
    GeneralProblem,
    contact_dynamics,
    positive_part,
    torque_rate_integral,
)
from .guess_ik import ik_guess
from .mesh import finer
from .verify import integrate_intervals, interval_integrator, report

COST_SCALE_FLOOR = 1e-3


@dataclass(frozen=True)
class PhaseRecord:
    """Knot values of one phase: times from the step's start, ``q, v`` (N+1, nq), ``u``
    (N+1, nu), contact forces (N+1, one per held row, :func:`.formulation_general.held_rows`).

    ``duration_s`` is derived from ``t`` (a field, so that the saved gait carries it)."""

    name: str
    contacts: tuple
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    forces: np.ndarray
    duration_s: float = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "duration_s", float(self.t[-1] - self.t[0]))

    @property
    def duration(self) -> float:
        return self.duration_s


@dataclass(frozen=True)
class GeneralGait:
    """A solved gait with its verification (``success`` False: do not report its cost)."""

    problem: GeneralProblem
    nodes: tuple
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    step_length: float
    step_time: float
    impulse: float
    integral_u2: float
    cost_of_transport: float
    max_violation: float
    contact_drift: float
    resim_error: float
    phases: tuple
    mesh_converged: bool | None = None
    mesh_history: tuple = ()
    w: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    static: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)

    @property
    def integral_udot2(self) -> float:
        """``int udot^T udot dt`` over the step (N^2 m^2 / s), whatever the objective optimised."""
        return float(torque_rate_integral([ph.u for ph in self.phases], [ph.duration for ph in self.phases]))

    @property
    def cost_per_m(self) -> float:
        """Hardt et al.'s eq. (4)-(5) cost per metre, whatever the objective optimised."""
        return (self.integral_u2 + self.problem.impulse_weight * self.impulse**2) / self.step_length

    def summary(self) -> dict:
        pr = self.problem
        ok = self.success
        return {
            "status": self.status,
            "success": ok,
            "model": pr.model.name,
            "speed_m_per_min": pr.speed,
            "sequence": pr.sequence.name,
            "objective": pr.objective,
            "slope_rad": pr.slope,
            "case": ("liftoff" if pr.liftoff else "no-liftoff") + ("+ankle" if pr.foot_torque else ""),
            "formulation": "general",
            "nodes": list(self.nodes),
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "total_iterations": None,
            "total_solve_time_s": None,
            "objective_value": self.objective if ok else None,
            "cost_per_m": self.cost_per_m if ok else None,
            "integral_u2": self.integral_u2 if ok else None,
            "integral_udot2": self.integral_udot2 if ok else None,
            "cost_of_transport": self.cost_of_transport if ok else None,
            "step_length": self.step_length,
            "step_time": self.step_time,
            "impulse": self.impulse,
            "max_violation": self.max_violation,
            "contact_drift": self.contact_drift,
            "resim_error": self.resim_error,
            "mesh_converged": self.mesh_converged,
            "mesh_history": [list(m) for m in self.mesh_history],
            "phases": [
                {"name": ph.name, "contacts": list(ph.contacts), "duration_s": ph.duration} for ph in self.phases
            ],
        }


class GeneralNLP:
    """The transcription of one structure of :class:`GeneralProblem` (re-usable per speed).

    Parameters
    ----------
    problem : GeneralProblem
    nodes : tuple of int, optional
        Intervals per phase (default the problem's).
    options : dict, optional
        IPOPT options merged over the transcription's.
    memo : Memo, optional
        Where the per-phase contact functions are built once (a search passes its own).
    separated : bool
        Hermite-Simpson in separated form (the midpoint states are variables, as on the
        five-link path) or compressed (:class:`~.collocate.Transcription`).
    mapped : bool
        The NLP assembled from per-point Functions mapped over the mesh (default), or from the
        whole NLP's SX graph (:class:`~.collocate.Transcription`): the same rows and
        derivatives; the general path's dynamics are implicit in full coordinates, whose
        per-point derivatives are small, so the mapped build is the cheaper in time and memory
        (docs/walking.md, "Performance").
    store : TranscriptionStore, optional
        Where the built transcription (mapped only) is loaded from and saved to between
        processes (:func:`transcription_parts` its key); ``tr.build_time_s`` is then the
        loading time on a hit. The same NLP either way (``tests/walking/test_transcription_store.py``).
    """

    def __init__(self, problem: GeneralProblem, nodes=None, options=None, memo: Memo | None = None,
                 separated: bool = True, mapped: bool = True, store: TranscriptionStore | None = None):
        problem = problem.with_(nodes=tuple(nodes)) if nodes else problem
        self.problem = problem
        self.form = GeneralFormulation(problem, memo)
        self.nodes = self.form.nodes
        self._memo = memo
        self._dynamics: tuple | None = None
        self._integrators: tuple | None = None
        lo, hi, sc = self.form.param_bounds()
        w2 = problem.impulse_weight if problem.objective == "energy" else 0.0
        weight = problem.model.total_mass * problem.model.gravity
        per_weight = problem.objective == "cot"
        scale = (lambda J, p, s: J / (weight * p[0])) if per_weight else (lambda J, p, s: J / p[0])
        rate = {}

        def boundary(trajs, p, s):
            if problem.objective == "torque-rate":
                # the torque-rate cost needs the knots, which the transcription hands only to
                # the boundary constraints: taken here, added as the "terminal" cost below
                rate["J"] = torque_rate_integral([t.u for t in trajs], [t.duration for t in trajs])
            return self.form.boundary(trajs, p, s)

        def terminal(p, s):
            if problem.objective == "torque-rate" and "J" not in rate:
                raise RuntimeError("the transcription asked for the terminal cost before the boundary")
            return w2 * p[1] ** 2 + rate.get("J", 0.0)

        specs = self.form.phase_specs()

        def transcription(built: bytes | None = None) -> Transcription:
            return Transcription(specs, self.form.layout.n, lo, hi, sc, 2, boundary, terminal_cost=terminal,
                                 cost_transform=scale, objective_scale=lambda p, s: s[1], options=options,
                                 separated=separated, mapped=mapped, built=built)

        self.loaded = False   # whether the transcription came from ``store``
        if store is None or not mapped:
            self.tr = transcription()
        else:
            parts = transcription_parts(problem, self.nodes, separated, store.code)
            self.tr, self.loaded = store.cache.get_or_build(TRANSCRIPTION_KIND, parts, transcription,
                                                            Transcription.dump_built, transcription)
        self._report = _report_functions(self.form)

    @property
    def dynamics(self) -> tuple:
        """Each phase's explicit contact dynamics (:func:`.formulation_general.contact_dynamics`),
        for packing guesses and for the re-simulation: built on first use, since a solve from a
        stored start needs neither (docs/walking.md, "Performance")."""
        if self._dynamics is None:
            pr = self.problem
            self._dynamics = tuple(
                contact_dynamics(pr.model, tuple(ph.contacts), pr.foot_torque, pr.slope, memo=self._memo)
                for ph in self.form.seq.phases
            )
        return self._dynamics

    def prepare_verification(self) -> None:
        """Build now what packing a guess and verifying a solution need (:attr:`dynamics` and
        the interval integrators of :meth:`verify`), e.g. while this NLP waits for the gait it
        starts from."""
        self._interval_integrators()

    def _interval_integrators(self) -> tuple:
        """Per phase the interval integrator (:func:`.verify.interval_integrator`) of
        :func:`rhs_functions`, the ground anchors its parameters: built once per NLP, since
        building one took as long as the re-integration itself (docs/walking.md, "Performance")."""
        if self._integrators is None:
            fns = rhs_functions(self.form, self.dynamics)
            self._integrators = tuple(interval_integrator(F, F.size1_in(2)) for F in fns)
        return self._integrators

    def bounds_for(self, problem: GeneralProblem):
        lbw, ubw = self.tr.lbw.copy(), self.tr.ubw.copy()
        lo, hi = step_length_interval(problem)
        if problem.step_length is not None:
            lo = hi = problem.step_length
        sc = self.tr.p_scale
        lbw[0], ubw[0] = lo / sc[0], hi / sc[0]
        if not impulse_free(problem):
            ubw[1] = 0.0
        return lbw, ubw

    def solve(
        self, problem: GeneralProblem, w0, warm: GeneralGait | None = None, impulse: float | None = None,
        verify: bool = True, duals=None,
    ) -> GeneralGait:
        """Solve from the scaled guess ``w0``; with ``warm`` (a solution of this transcription)
        primal-dual from its multipliers (to follow its branch), or from ``duals`` = ``(lam_g,
        lam_x, scale)`` (a stored gait's, :mod:`.general_starts`); with ``impulse`` (N s) the
        release impulse held at that value. Without ``verify`` the re-simulation is left to
        :meth:`verify` (its error NaN until then): a search verifies only the gaits it keeps."""
        v = problem.speed_si
        empty = empty_step_bounds(problem)
        if empty:
            return failed_gait(problem, self.nodes, f"infeasible step bounds (no solve): {empty}")
        J0 = self.tr.cost(w0, [v, 1.0])
        s = np.array([v, max(COST_SCALE_FLOOR, abs(J0) if np.isfinite(J0) else 1e3)])
        lbw, ubw = self.bounds_for(problem)
        if impulse is not None:
            lbw[1] = ubw[1] = impulse / self.tr.p_scale[1]
        lam = (None, None)
        if warm is not None and warm.lam_g is not None:
            duals = (warm.lam_g, warm.lam_x, warm.static[1])
        if duals is not None:
            # IPOPT minimises J / s[1]: the multipliers scale with 1 / s[1]
            lam = (np.asarray(duals[0]) * duals[2] / s[1], np.asarray(duals[1]) * duals[2] / s[1])
        # the bounds of this solve only: the shared transcription is never modified
        res = self.tr.solve(w0, s, *lam, lbw=lbw, ubw=ubw)
        sol = self._finish(problem, res, s)
        return self.verify(sol) if verify else sol

    def verify(self, sol: GeneralGait) -> GeneralGait:
        """``sol`` (a solution of this transcription) with its interval-by-interval
        re-simulation error (:func:`gaitforge.walking.verify.integrate_intervals` with this NLP's
        kept integrators, the largest over the phases), if not yet known."""
        if not sol.success or not math.isnan(sol.resim_error):
            return sol
        p = sol.w[: self.tr.n_params] * self.tr.p_scale
        errors = [integrate_intervals(integ, ph.t - ph.t[0], np.hstack([ph.q, ph.v]), ph.u,
                                      ground_anchors(self.form, i, p))
                  for i, (integ, ph) in enumerate(zip(self._interval_integrators(), sol.phases))]
        return dataclasses.replace(sol, resim_error=report(errors).max_error)

    def guess(self, problem: GeneralProblem, step_length: float, clearance=None, impulse=0.0,
              shares=None) -> np.ndarray:
        """The scaled inverse-kinematics guess (:func:`.guess_ik.ik_guess`) at the problem's
        speed (``shares``: the phases' shares of the step time, default the guess's own)."""
        p, xs, us = ik_guess(self.form, step_length, clearance, speed_si=problem.speed_si, shares=shares)
        p[1] = impulse if impulse_free(problem) else 0.0
        # no torques yet: accelerations of the knots' own motion, not of the passive dynamics
        return self.pack_knots(p, xs, us, problem.speed_si, kinematic=True)

    def remesh(self, sol: GeneralGait) -> np.ndarray:
        """A guess on this mesh from a solution on another (knots resampled per phase)."""
        p = sol.w[: self.tr.n_params] * self.tr.p_scale
        return self._resampled([(ph.t, ph.q, ph.v, ph.u) for ph in sol.phases], p)

    def pack_knots(self, p, xs, us, speed_si: float, kinematic: bool = False) -> np.ndarray:
        """Scaled ``w`` from physical parameters ``p`` and per-phase knots ``xs[i] (N+1, nx)``,
        ``us[i] (N+1, nu)`` timed for the average speed ``speed_si`` (m/s): accelerations and
        forces from the explicit contact dynamics at every knot and at the midpoint states of
        the cubics through the knots (those states are variables in the separated form): a
        guess that satisfies the midpoint rows of the transcription, as the five-link path's.
        With ``kinematic`` the knot accelerations are the finite differences of the knot
        velocities instead (for a guess without torques, whose explicit accelerations would be
        those of a falling robot: from the inverse-kinematics guess of the five-link at 12 m/min
        on (15, 6) they lead to a dearer local optimum, docs/own_biped.md)."""
        zs = _algebraic_guess(self.form, self.dynamics, p, xs, us)
        if kinematic:
            zs = [np.hstack([_knot_rates(x[:, self.form.nq :], self._durations(p, speed_si)[i]), z[:, self.form.nq :]])
                  for i, (x, z) in enumerate(zip(xs, zs))]
        xms, zms = _midpoint_guess(self.form, self.dynamics, p, xs, us, zs, speed_si)
        return self.tr.pack(p, xs, us, zs, zms=zms, xms=xms if self.tr.separated else None)

    def from_knots(self, phases, step_length: float, impulse: float = 0.0) -> np.ndarray:
        """A guess on this mesh from any gait's knots ``[(t, q, v, u), ...]`` (one per phase of
        this sequence, in this model's coordinates): the ground points are where the held
        points are at each phase's first knot, the free shares the phases' durations; torque
        columns beyond this transcription's are dropped (the five-link path's ankle columns)."""
        form, L = self.form, self.form.layout
        p = np.zeros(L.n)
        p[0], p[1] = step_length, impulse
        total = sum(float(t[-1] - t[0]) for t, *_ in phases)
        for i, (t, q, _v, _u) in enumerate(phases):
            if isinstance(L.shares[i], int):
                p[L.shares[i]] = float(t[-1] - t[0]) / total
            pts = np.asarray(mb.contact_points(form.model, q[0]))
            for c, k in L.anchors[i].items():
                p[k] = pts[form.model.contact_names.index(c), 0]
        return self._resampled([(t, q, v, u[:, : form.nu[i]]) for i, (t, q, v, u) in enumerate(phases)], p)

    def _resampled(self, phases, p) -> np.ndarray:
        xs, us = [], []
        for (t, q, v, u), n in zip(phases, self.nodes):
            s_old = (t - t[0]) / max(float(t[-1] - t[0]), 1e-12)
            s_new = np.linspace(0, 1, n + 1)
            interp = lambda a: np.column_stack([np.interp(s_new, s_old, a[:, j]) for j in range(a.shape[1])])  # noqa: E731, B023
            xs.append(interp(np.hstack([q, v])))
            us.append(interp(u))
        # the speed of the knots' own timing: the step length over the step time
        speed_si = p[0] / max(sum(float(t[-1] - t[0]) for t, *_ in phases), 1e-12)
        return self.pack_knots(p, xs, us, speed_si)

    def _durations(self, p, speed_si: float) -> list[float]:
        """Phase durations (s) of parameters ``p`` at the average speed ``speed_si``."""
        return [float(self.form.layout.share(i, p)) * p[0] / speed_si for i in range(len(self.nodes))]

    def _finish(self, problem, res, s) -> GeneralGait:
        form = self.form
        p = res.p
        finite = bool(np.all(np.isfinite(res.w)))
        phases, t0 = [], 0.0
        for i, ph in enumerate(form.seq.phases):
            x, u = res.x[i], res.u[i]
            f = res.z[i][:, form.nq :] if res.z is not None and len(res.z[i]) else np.zeros((len(x), 0))
            phases.append(
                PhaseRecord(ph.name, tuple(ph.contacts), res.times[i] + t0, x[:, : form.nq], x[:, form.nq :], u, f)
            )
            t0 += res.times[i][-1]
        status = _clear_status(res.status)
        u2, cot = self._report(res, p, s) if finite else (np.nan, np.nan)
        drift = contact_drift(form, phases, p) if finite else np.inf
        resim = math.nan if res.success else math.inf  # known after verify()
        return GeneralGait(
            problem,
            self.nodes,
            res.success,
            status,
            res.iterations,
            res.solve_time_s,
            res.objective,
            float(p[0]),
            float(p[0] / problem.speed_si),
            float(p[1]),
            u2,
            cot,
            max(res.max_violation, drift),
            drift,
            resim,
            tuple(phases),
            w=res.w,
            static=s,
            lam_g=res.lam_g,
            lam_x=res.lam_x,
        )


def _clear_status(status: str) -> str:
    """IPOPT's return status, or for an exception CasADi raised before IPOPT's first iteration
    (its "Error in Function::call" text) what that means."""
    if "Error in Function::call" in status:
        return ("solver error: IPOPT stopped before its first iteration (CasADi could not evaluate the "
                "problem at the start guess or refused its bounds)")
    return status


def step_length_interval(problem: GeneralProblem) -> tuple[float, float]:
    """``(lo, hi)`` (m) of the free step length: its own bounds and the step-time bounds at
    the problem's speed (``p1 = v T``)."""
    v = problem.speed_si
    return (max(problem.step_length_min, v * problem.step_time_min),
            min(problem.step_length_max, v * problem.step_time_max))


def empty_step_bounds(problem: GeneralProblem) -> str:
    """Why no step length satisfies the step bounds at the problem's speed ("" if one does)."""
    lo, hi = step_length_interval(problem)
    if problem.step_length is not None or lo <= hi:
        return ""
    why_lo = ("step_length_min" if lo == problem.step_length_min
              else f"speed {problem.speed:g} m/min x step_time_min {problem.step_time_min:g} s")
    why_hi = ("step_length_max" if hi == problem.step_length_max
              else f"speed {problem.speed:g} m/min x step_time_max {problem.step_time_max:g} s")
    return (f"at {problem.speed:g} m/min the step length must be at least {lo:.4g} m ({why_lo}) and at most "
            f"{hi:.4g} m ({why_hi})")


def failed_gait(problem: GeneralProblem, nodes, status: str) -> GeneralGait:
    """A gait that was not solved, with the reason as its status."""
    nan = float("nan")
    return GeneralGait(problem, tuple(nodes), False, status, 0, 0.0, nan, nan, nan, nan, nan, nan,
                       math.inf, math.inf, math.inf, ())


def _explicit_algebraic(form, F, i, p, x, u) -> np.ndarray:
    """``(M, nq + forces)`` accelerations and forces of phase ``i`` at ``M`` states ``x`` and
    controls ``u`` from its explicit contact dynamics ``F`` (clipped like the bounds)."""
    cref = np.asarray(ca.evalf(form.cref(i, ca.DM(p)))).ravel()
    if len(x) == 0:
        return np.zeros((0, form.nq + F.size1_out(1)))
    mapped = F.map(len(x))
    qdd, f = mapped(x[:, : form.nq].T, x[:, form.nq :].T, np.asarray(u, float).T, np.tile(cref[:, None], len(x)))
    z = np.vstack([np.asarray(qdd), np.asarray(f)]).T
    return np.clip(np.nan_to_num(z), -40000, 40000)


def _knot_rates(a: np.ndarray, duration: float) -> np.ndarray:
    """``(N+1, n)`` time derivatives of knot values ``a`` spread evenly over ``duration`` s."""
    return np.gradient(a, np.linspace(0.0, duration, len(a)), axis=0)


def _algebraic_guess(form, dynamics, p, xs, us):
    """Per phase ``(N + 1, nz)`` knot accelerations and forces of a guess."""
    return [_explicit_algebraic(form, dynamics[i], i, p, np.asarray(xs[i]), us[i]) for i in range(len(dynamics))]


def _midpoint_guess(form, dynamics, p, xs, us, zs, speed_si: float):
    """Per phase the ``(N, nx)`` Hermite-Simpson midpoint states of the cubics through the knots
    (``x_c = (x_k + x_k+1) / 2 + h (f_k - f_k+1) / 8``, ``f = (v, qdd)``, ``h`` the interval at
    the average speed ``speed_si``; see :func:`.collocate.hermite_simpson_defect`) and the
    ``(N, nz)`` accelerations and forces there."""
    xms, zms = [], []
    for i, (x, u, z) in enumerate(zip(xs, us, zs)):
        x, u = np.asarray(x, float), np.asarray(u, float)
        h = float(form.layout.share(i, p)) * p[0] / speed_si / (len(x) - 1)
        f = np.hstack([x[:, form.nq :], z[:, : form.nq]])
        xm = 0.5 * (x[:-1] + x[1:]) + h / 8.0 * (f[:-1] - f[1:])
        xms.append(xm)
        zms.append(_explicit_algebraic(form, dynamics[i], i, p, xm, 0.5 * (u[:-1] + u[1:])))
    return xms, zms


def ground_anchors(form, i: int, p) -> np.ndarray:
    """The ground points ``(2 k,)`` of phase ``i``'s held contacts under parameters ``p``."""
    return np.asarray(ca.evalf(form.cref(i, ca.DM(p)))).ravel()


def rhs_functions(form, dynamics) -> list:
    """Per phase ``casadi.Function (x, u, cref) -> x'`` of the explicit contact dynamics
    ``dynamics`` (:func:`.formulation_general.contact_dynamics`), the ground anchors ``cref``
    (:func:`ground_anchors`) an input, so that one integrator serves every solution."""
    out = []
    for i, ph in enumerate(form.seq.phases):
        x, u = ca.SX.sym("x", 2 * form.nq), ca.SX.sym("u", form.nu[i])
        cref = ca.SX.sym("cref", 2 * len(ph.contacts))
        qdd = dynamics[i](x[: form.nq], x[form.nq :], u, cref)[0]
        out.append(ca.Function("f", [x, u, cref], [ca.vertcat(x[form.nq :], qdd)]))
    return out


def numeric_rhs(form, p, dynamics=None):
    """Per phase ``f(x, u)`` of the explicit contact dynamics with the ground anchors of ``p``
    built in (for :func:`.verify.resimulate`: the route :meth:`GeneralNLP.verify` is tested
    against); ``dynamics`` the phases' :func:`.formulation_general.contact_dynamics` (built
    here when not given)."""
    out = []
    for i, ph in enumerate(form.seq.phases):
        F = (dynamics[i] if dynamics is not None else
             contact_dynamics(form.model, tuple(ph.contacts), form.problem.foot_torque, form.problem.slope))
        x, u = ca.SX.sym("x", 2 * form.nq), ca.SX.sym("u", form.nu[i])
        cref = ca.DM(np.asarray(ca.evalf(form.cref(i, ca.DM(p)))).ravel())
        G = ca.Function("f", [x, u], [ca.vertcat(x[form.nq :], F(x[: form.nq], x[form.nq :], u, cref)[0])])
        fn = lambda x, u, G=G: np.asarray(G(x, u)).reshape(-1)  # noqa: E731
        fn.casadi = G
        out.append(fn)
    return out


def _report_functions(form):
    """``(result, p, s) -> (int u^T u dt, cost of transport)`` by Simpson's rule on the
    Hermite-Simpson midpoints (the transcription's own quadrature)."""
    pr, m = form.problem, form.model
    weight = m.total_mass * m.gravity
    eps = pr.cot_epsilon

    def power_fn(i):
        x, u = ca.SX.sym("x", 2 * form.nq), ca.SX.sym("u", form.nu[i])
        q, v = x[: form.nq], x[form.nq :]
        pw = 0
        for j, c in enumerate(m.actuated_names):
            pw = pw + positive_part(u[j] * v[m.coordinate_index(c)], eps)
        if pr.foot_torque:
            for k, c in enumerate(form.seq.phases[i].contacts):
                pw = pw + positive_part(
                    u[m.nu + k] * ca.mtimes(mb.body_angle_jacobian(m, q, m.contact(c).body), v), eps
                )
        return ca.Function("power", [x, u], [pw])

    powers = [power_fn(i) for i in range(len(form.seq.phases))]

    def report(res, p, s):
        u2 = work = 0.0
        for i in range(len(form.seq.phases)):
            x, u, t = res.x[i], res.u[i], res.times[i]
            f = np.hstack([x[:, form.nq :], res.z[i][:, : form.nq]])
            for k in range(len(t) - 1):
                h = t[k + 1] - t[k]
                xm = 0.5 * (x[k] + x[k + 1]) + h / 8 * (f[k] - f[k + 1])
                um = 0.5 * (u[k] + u[k + 1])
                u2 += h / 6 * (u[k] @ u[k] + 4 * um @ um + u[k + 1] @ u[k + 1])
                work += h / 6 * float(powers[i](x[k], u[k]) + 4 * powers[i](xm, um) + powers[i](x[k + 1], u[k + 1]))
        return float(u2), float(work / (weight * p[0]))

    return report


def contact_drift(form, phases, p) -> float:
    """Largest distance of a held point from its ground point over all knots (m)."""
    worst = 0.0
    m = form.model
    for i, ph in enumerate(phases):
        for q in ph.q:
            pts = np.asarray(mb.contact_points(m, q))
            for c in ph.contacts:
                k = m.contact_names.index(c)
                worst = max(worst, float(np.hypot(pts[k, 0] - p[form.layout.anchors[i][c]], pts[k, 1])))
    return worst


MEMO_SIZE = 64
"""Objects (transcriptions and their contact functions) a search's own :class:`~gaitforge.memo.Memo`
keeps (least recently used go first)."""


def search_memo(memo: Memo | None, store: TranscriptionStore | None = None) -> Memo:
    """``memo``, or a new one (carrying ``store``) for a search that was given none (it builds
    each structure once)."""
    return Memo(MEMO_SIZE, store=store) if memo is None else memo


def structure_of(problem: GeneralProblem) -> GeneralProblem:
    """The problem as its transcription sees it: the speed (unless the step length is fixed),
    the step length and the liftoff choice are set per solve (the static parameters and the
    bounds of :meth:`GeneralNLP.solve`), so they are normalised away."""
    return problem.with_(speed=12.0 if problem.step_length is None else problem.speed, step_length=None,
                         liftoff=True)


TRANSCRIPTION_KIND = "transcription"
"""Cache kind of the general path's saved transcriptions (:class:`TranscriptionStore`)."""


@dataclass(frozen=True)
class TranscriptionStore:
    """Where :class:`GeneralNLP` keeps its built transcriptions between processes: a per-user
    :class:`~gaitforge.cache.Cache` (kind :data:`TRANSCRIPTION_KIND`) and the fingerprint of the
    code that builds them (:func:`~.library.code_fingerprint`, computed once by the caller), so
    that a changed formulation never loads an old NLP."""

    cache: Cache
    code: str


def transcription_parts(problem: GeneralProblem, nodes, separated: bool, code: str) -> dict:
    """Everything a transcription depends on: the normalised problem (:func:`structure_of`,
    the model by its content), the mesh, the Hermite-Simpson form, the code fingerprint."""
    return {"problem": key_fields(structure_of(problem), exclude=("nodes",)), "nodes": [int(n) for n in nodes],
            "separated": bool(separated), "assembly": "mapped", "code": code}


def nlp_for(problem: GeneralProblem, nodes=None, memo: Memo | None = None) -> GeneralNLP:
    """The :class:`GeneralNLP` for the problem's structure (speed and step are per solve):
    built once per ``memo`` (loaded from ``memo.store``, a :class:`TranscriptionStore`, where
    it holds one), or afresh without one."""
    key = ("general_nlp", structure_of(problem), tuple(nodes or problem.phase_nodes))
    store = memo.store if memo is not None and isinstance(memo.store, TranscriptionStore) else None
    return built(memo, key, lambda: GeneralNLP(problem, nodes, memo=memo, store=store))


def build_seconds(memo: Memo) -> float:
    """Seconds spent building (or loading) the transcriptions ``memo`` holds (what a command
    reports)."""
    return float(sum(v.tr.build_time_s for v in memo.values() if isinstance(v, GeneralNLP))
                 + sum(v.build_time_s for v in memo.values() if isinstance(v, BuiltElsewhere)))


def transcription_counts(memo: Memo) -> dict[str, int]:
    """``{"built": n, "loaded": m}``: how the transcriptions ``memo`` holds were obtained
    (loaded: from its :class:`TranscriptionStore`), a worker's included."""
    loaded = [v.loaded for v in memo.values() if isinstance(v, (GeneralNLP, BuiltElsewhere))]
    return {"built": loaded.count(False), "loaded": loaded.count(True)}


EASY_SPEED = 12.0
"""m/min: the speed continuation starts from (the five-link's cheapest region)."""


def default_step_length(problem: GeneralProblem) -> float:
    """Step-length guess (m): the five-link rule (0.07 + 0.0045 v m, v in m/min) scaled by the
    model's standing height, within the step bounds."""
    if problem.step_length is not None:
        return problem.step_length
    H = GeneralFormulation(problem).height
    v = problem.speed_si
    p1 = H * (0.07 + 0.0045 * problem.speed)
    lo = max(problem.step_length_min, v * problem.step_time_min) * 1.02
    hi = min(problem.step_length_max, v * problem.step_time_max, 0.9 * H) * 0.98
    return float(np.clip(p1, lo, hi))


def impulse_free(problem: GeneralProblem) -> bool:
    """Whether the release impulse ``p2`` is a free variable: liftoff allowed, the paper's
    energy objective (the other objectives would get the push for nothing), and a phase of
    the sequence that releases with an impulse (none in the heel-toe and instantaneous
    sequences: their impulse starts would repeat the no-impulse ones)."""
    return problem.liftoff and problem.objective == "energy" and any(ph.impulse for ph in problem.sequence.phases)


def starts_for(problem: GeneralProblem) -> list[tuple[float, float]]:
    """``(step length, impulse)`` guesses: three step lengths with and without an impulse, and
    the long-step, strong-impulse branch (the five-link's multistart, scaled by the model)."""
    p1 = default_step_length(problem)
    if problem.step_length is not None:
        return [(p1, 0.0)] + ([(p1, 3.0)] if impulse_free(problem) else [])
    v = problem.speed_si
    lo = max(problem.step_length_min, v * problem.step_time_min) * 1.02
    hi = min(problem.step_length_max, v * problem.step_time_max) * 0.98
    H = GeneralFormulation(problem).height
    impulses = (0.0, 3.0) if impulse_free(problem) else (0.0,)
    out = [(float(np.clip(p1 * f, lo, hi)), imp) for f in (1.0, 0.6, 1.5) for imp in impulses]
    if impulse_free(problem):
        out.append((float(np.clip(min(2 * p1, 0.7 * H), lo, hi)), 12.0 * problem.model.total_mass / 42.0))
    return out


def impulse_branch(problem: GeneralProblem, step_length: float, impulse: float,
                   memo: Memo | None = None) -> GeneralGait:
    """The long-step, strong-impulse branch: a solve with the release impulse held at
    ``impulse`` (step length free), then the impulse freed from there.

    A free impulse started from a cold guess falls to zero (the no-impulse branch is the
    nearer optimum from a kinematic guess); held for one solve, it lets the motion settle
    around the push, and the freed solve stays on the impulse branch. Hardt et al.'s five-link
    at 50 m/min reaches there the optimum the five-link code finds by its overshoot
    continuation (``test_five_link_impulse_branch_at_50``).
    """
    nlp = nlp_for(problem, memo=search_memo(memo))
    held = nlp.solve(problem, nlp.guess(problem, step_length, impulse=impulse), impulse=impulse, verify=False)
    if not held.success:
        return held
    return nlp.verify(nlp.solve(problem, held.w, verify=False))


def impulse_start(problem: GeneralProblem) -> tuple[float, float]:
    """``(step length, impulse)`` of the impulse branch's start: twice the default step (at most
    0.7 of the standing height) and 12 N s per 42 kg (the five-link's multistart, scaled)."""
    return starts_for(problem)[-1]


def _better(a: GeneralGait | None, b: GeneralGait) -> GeneralGait:
    if b.success and (a is None or not a.success or b.objective < a.objective):
        return b
    return a if a is not None else b


def multistart_general(problem: GeneralProblem, nodes=None, starts=None, memo: Memo | None = None) -> GeneralGait:
    """Best gait over the IK guesses of :func:`starts_for` (or the given ``(p1, p2)`` list)."""
    nlp = nlp_for(problem, nodes, search_memo(memo))
    best: GeneralGait | None = None
    for D, imp in starts or starts_for(problem):
        best = _better(best, nlp.solve(problem, nlp.guess(problem, D, impulse=imp), verify=False))
    if best is None:
        raise ValueError("multistart_general needs at least one start")
    return nlp.verify(best)


def easy_gait(problem: GeneralProblem, memo: Memo | None = None) -> GeneralGait:
    """The gait at :data:`EASY_SPEED` from the first two starts of :func:`starts_for`: where the
    continuations in speed start (one per search, shared by them)."""
    easy = problem.with_(speed=EASY_SPEED)
    return multistart_general(easy, starts=starts_for(easy)[:2], memo=memo)


def speed_continuation(
    problem: GeneralProblem, start: GeneralGait | None = None, step: float = 4.0, dual: bool = False,
    memo: Memo | None = None,
):
    """Follow the optimum in speed from :data:`EASY_SPEED` (or ``start``) to the problem's
    speed, each solve warm-started from the previous one on the same transcription (primal, or
    with ``dual`` primal-dual, which keeps to the branch)."""
    memo = search_memo(memo)
    nlp = nlp_for(problem, memo=memo)
    sol = start or easy_gait(problem, memo)
    if not sol.success:
        return sol
    n = max(1, int(np.ceil(abs(problem.speed - sol.problem.speed) / step)))
    for sp in np.linspace(sol.problem.speed, problem.speed, n + 1)[1:]:
        nxt = nlp.solve(problem.with_(speed=float(sp)), sol.w, warm=sol if dual else None, verify=False)
        if not nxt.success:
            return nxt
        sol = nxt
    return nlp.verify(sol)


def overshoot_continuation(problem: GeneralProblem, overshoot: float = 0.2, step: float = 4.0,
                           memo: Memo | None = None, start: GeneralGait | None = None):
    """Continue past the speed to ``(1 + overshoot)`` times it (from ``start``, default
    :func:`easy_gait`), then back on that branch (primal-dual): the five-link's impulse branch
    at high speed is reached only from above."""
    memo = search_memo(memo)
    up = speed_continuation(problem.with_(speed=problem.speed * (1 + overshoot)), start=start, step=step, memo=memo)
    if not up.success:
        return up
    return speed_continuation(problem, start=up, step=step, dual=True, memo=memo)


COT_START_EPSILON = 0.1
"""W: the smoothing of max(0, x) that a cost-of-transport solve starts from."""


def _solve_on(problem, w0, restarts: int = 2, memo: Memo | None = None):
    """Solve from ``w0``; an iteration-limited solve continues from where it stopped (the
    positive-power objective is slow near zero power, not wrong)."""
    nlp = nlp_for(problem, memo=memo)
    sol = nlp.solve(problem, w0, verify=False)
    for _ in range(restarts):
        if sol.success or "Maximum_Iterations" not in sol.status or not np.all(np.isfinite(sol.w)):
            break
        sol = nlp.solve(problem, sol.w, verify=False)
    return nlp.verify(sol)


def cot_from_energy(problem: GeneralProblem, energy: GeneralGait, max_solves: int = 8,
                    memo: Memo | None = None) -> GeneralGait:
    """The cost-of-transport optimum from the energy optimum: first at the smoothing
    :data:`COT_START_EPSILON`, then straight to ``problem.cot_epsilon``, halving the step in
    ``log eps`` after a failure (a cold start at small ``eps`` fails: the objective's
    curvature at zero power grows like 1/eps)."""
    if not energy.success:
        return energy
    memo = search_memo(memo)
    pr = problem.with_(cot_epsilon=max(COT_START_EPSILON, problem.cot_epsilon))
    sol = _solve_on(pr, energy.w, memo=memo)
    eps, target = pr.cot_epsilon, problem.cot_epsilon
    for _ in range(max_solves):
        if not sol.success or eps <= target * 1.0001:
            break
        trial = target
        while True:
            nxt = _solve_on(problem.with_(cot_epsilon=trial), sol.w, memo=memo)
            if nxt.success or trial / eps > 0.9:
                break
            trial = math.sqrt(trial * eps)
        if not nxt.success:
            return nxt
        sol, eps = nxt, trial
    return dataclasses.replace(sol, problem=problem) if sol.success and eps <= target * 1.0001 else sol


def solve_general_gait(
    problem: GeneralProblem, mesh_tol: float | None = 0.01, max_levels: int = 3, starts=None,
    memo: Memo | None = None,
) -> GeneralGait:
    """A verified gait: multistart on the problem's mesh, then x1.5 refinement until the
    objective changes by less than ``mesh_tol`` (relative). Step bounds that no step length
    meets at the speed give a failed gait at once, its status saying which bounds. ``memo``
    holds the transcriptions the search builds (a new one when not given)."""
    memo = search_memo(memo)
    empty = empty_step_bounds(problem)
    if empty:
        return failed_gait(problem, problem.phase_nodes, f"infeasible step bounds (no solve): {empty}")
    if problem.objective == "cot":
        energy = solve_general_gait(problem.with_(objective="energy"), None, starts=starts, memo=memo)
        sol = cot_from_energy(problem, energy, memo=memo)
    elif problem.objective == "torque-rate":
        energy = solve_general_gait(problem.with_(objective="energy"), None, starts=starts, memo=memo)
        sol = _solve_on(problem, energy.w, memo=memo) if energy.success else energy
    else:
        if starts is None:
            # as the five-link's solve_gait: two default starts, and the impulse branch's start
            # (by impulse_branch below where the impulse is free: as a plain start its free
            # impulse falls to zero, onto the branch the default starts reach)
            all_starts = starts_for(problem)
            branch = impulse_free(problem) and problem.step_length is None
            starts = all_starts[:2] + (all_starts[-1:] if len(all_starts) > 2 and not branch else [])
        sol = multistart_general(problem, None, starts, memo=memo)
        if impulse_free(problem) and problem.step_length is None:
            sol = _better(sol, impulse_branch(problem, *impulse_start(problem), memo=memo))
    if problem.objective == "energy" and problem.step_length is None and abs(problem.speed - EASY_SPEED) > 5.0:
        easy = easy_gait(problem, memo)
        sol = _better(sol, speed_continuation(problem, start=easy, memo=memo))
        if impulse_free(problem) and problem.speed > EASY_SPEED and not on_impulse_branch(sol):
            # the overshoot is the second route to the impulse branch: needed only where the
            # impulse-branch start did not reach it
            sol = _better(sol, overshoot_continuation(problem, memo=memo, start=easy))
    if not sol.success or mesh_tol is None:
        return sol
    return refine(problem, sol, mesh_tol, max_levels, memo)


def refine(problem, sol, mesh_tol, max_levels, memo: Memo | None = None, first_duals=None, worker=None):
    """``sol`` refined (x1.5 intervals, each level from the previous one's gait) until the
    objective changes by less than ``mesh_tol`` (at most ``max_levels`` meshes), verified.
    ``first_duals(nlp)``: multipliers ``(lam_g, lam_x, scale)`` for the first finer level's
    transcription (a stored gait's, :mod:`.general_starts`), or None; the primal start stays
    ``sol`` resampled. ``worker`` (a :class:`~.general_starts.FineMeshWorker` of the first
    finer mesh) solves and verifies that level instead of this process when it can, exactly
    as here (the same result, tested); every other level is solved here."""
    history = [(*sol.nodes, sol.objective)]
    converged = False
    for level in range(max_levels - 1):
        nodes = finer(sol.nodes, 1.5)
        nxt = None
        if worker is not None and level == 0 and nodes == worker.nodes:
            nxt = worker.solve(sol, memo, stored=first_duals is not None)
        if nxt is None:
            nlp = nlp_for(problem, nodes, memo)
            duals = first_duals(nlp) if first_duals is not None and level == 0 else None
            nxt = nlp.solve(problem, nlp.remesh(sol), verify=False, duals=duals)
        if not nxt.success:
            break
        history.append((*nxt.nodes, nxt.objective))
        change = abs(nxt.objective - sol.objective) / max(abs(nxt.objective), 1e-12)
        sol = nxt
        if change < mesh_tol:
            converged = True
            break
    if not np.isfinite(sol.resim_error):   # a gait solved here, or the coarse one
        sol = nlp_for(problem, sol.nodes, memo).verify(sol)
    return dataclasses.replace(sol, mesh_converged=converged, mesh_history=tuple(history))


@dataclass(frozen=True)
class BuiltElsewhere:
    """A transcription built (or loaded) in a worker process for this memo's computation
    (:class:`~.general_starts.FineMeshWorker`): its seconds, for :func:`build_seconds`, and
    whether it was loaded, for :func:`transcription_counts`."""

    build_time_s: float
    loaded: bool = False


def require_success(sol: GeneralGait) -> GeneralGait:
    if not sol.success:
        raise SolverError(
            f"no gait for {sol.problem.model.name} at {sol.problem.speed} m/min", status=sol.status, result=sol
        )
    return sol


def sweep_starts(problem: GeneralProblem) -> list[tuple[float, float]]:
    """The fresh starts of a sweep point: the default step length, and 0.6 times it, without
    impulse; with a free impulse also the default step with 3 N s. (The five-link path's sweep
    starts every liftoff point from the no-liftoff gait at that speed; without that gait, the
    no-impulse starts of both step lengths stand in for it: from the default step and an
    impulse the five-link at 6 m/min settles above the no-impulse optimum, docs/own_biped.md.)"""
    starts = starts_for(problem)
    if not impulse_free(problem):
        return starts[:2]
    return [s for s in starts[:4] if s[1] == 0.0] + [starts[1]]


def speed_sweep(problem: GeneralProblem, speeds, mesh_tol: float | None = None, progress=None,
                memo: Memo | None = None) -> list:
    """Gaits at ``speeds`` (m/min), returned in the given order, by continuation in speed on
    the base mesh (the search of the five-link path's sweep, :mod:`gaitforge.walking.sweep`):

    1. *outward*: the speed nearest :data:`EASY_SPEED` from the fresh starts of
       :func:`sweep_starts`; from there up, then down, each point primal-dual from its
       neighbour's gait (it follows the branch; a failed neighbour start falls back on the
       fresh starts);
    2. with a free impulse, the top speed also from the impulse branch's start
       (:func:`impulse_branch`: the long-step, strong-push optimum that no neighbour start
       reaches there);
    3. *downward*: from the top, every point also from its upper neighbour's kept gait
       (primal-dual), the cheaper gait kept;

    then, with ``mesh_tol``, every point refined (x1.5) until its cost changes by less.
    ``progress(k, n, gait)`` is told each point's outward gait as it is known (outward order).
    """
    memo = search_memo(memo)
    order = sorted(range(len(speeds)), key=lambda k: float(speeds[k]))
    prs = [problem.with_(speed=float(speeds[k])) for k in order]
    best = _continued(prs, memo, progress)
    if prs and impulse_free(prs[-1]) and prs[-1].step_length is None:
        best[-1] = _better(best[-1], impulse_branch(prs[-1], *impulse_start(prs[-1]), memo=memo))
    _downward(prs, best, memo)
    if mesh_tol is not None:
        best = [refine(pr, g, mesh_tol, 3, memo) if g.success else g for pr, g in zip(prs, best)]
    out: list = [None] * len(prs)
    for k, pr, g in zip(order, prs, best):
        out[k] = nlp_for(pr, g.nodes, memo).verify(g) if g.success else g
    return out


def _continued(prs, memo: Memo, progress) -> list:
    """The outward pass of :func:`speed_sweep` over speed-sorted problems ``prs``."""
    n = len(prs)
    if not n:
        return []
    a = min(range(n), key=lambda k: abs(prs[k].speed - EASY_SPEED))
    best: list = [None] * n
    chain = None
    for done, k in enumerate(list(range(a, n)) + list(range(a - 1, -1, -1))):
        if k == a - 1:
            chain = None
        nb = best[k - 1] if k > a else best[k + 1] if k < a else None
        sol = _from_neighbour(prs[k], nb, memo) if nb is not None and nb.success else None
        if sol is None or not sol.success:
            sol = _better(sol, multistart_general(prs[k], starts=sweep_starts(prs[k]), memo=memo))
        elif nb is not None and impulse_free(prs[k]) and prs[k].step_length is None:
            kicked = _kick(prs[k], chain if chain is not None else nb, memo)
            chain = kicked if on_impulse_branch(kicked) else None
            sol = _better(sol, kicked)
        best[k] = sol
        if progress is not None:
            progress(done + 1, n, sol)
    return best


KICK_IMPULSE = 3.0
"""N s per 42 kg: a sweep point of a free-impulse problem is also started from its neighbour's
gait with the release impulse raised to at least this (scaled by the model's mass), a primal
start that can leave the neighbour's branch (the five-link path's sweep kicks by 3 N s)."""
IMPULSE_BRANCH = 0.5
"""N s per 42 kg: a gait with a larger release impulse is on the impulse branch, which the
kicks of :func:`speed_sweep` follow from point to point."""


def on_impulse_branch(sol: GeneralGait) -> bool:
    """Whether ``sol`` succeeded with a release impulse above :data:`IMPULSE_BRANCH` (per 42 kg)."""
    return sol.success and sol.impulse > IMPULSE_BRANCH * sol.problem.model.total_mass / 42.0


def _kick(pr: GeneralProblem, src: GeneralGait, memo: Memo) -> GeneralGait:
    """A primal solve at ``pr`` from ``src`` with its release impulse raised to :data:`KICK_IMPULSE`."""
    nlp = nlp_for(pr, memo=memo)
    w0 = np.array(src.w, float)
    w0[1] = max(w0[1], KICK_IMPULSE * pr.model.total_mass / 42.0 / nlp.tr.p_scale[1])
    return nlp.solve(pr, w0, verify=False)


def _from_neighbour(pr: GeneralProblem, nb: GeneralGait, memo: Memo) -> GeneralGait:
    """A solve at ``pr`` primal-dual from the gait ``nb`` of the same transcription."""
    return nlp_for(pr, memo=memo).solve(pr, nb.w, warm=nb, verify=False)


def _downward(prs, best: list, memo: Memo) -> None:
    """The downward pass of :func:`speed_sweep`: each point from its upper neighbour's kept gait
    (primal-dual), the cheaper kept."""
    for k in range(len(prs) - 2, -1, -1):
        if best[k + 1].success:
            best[k] = _better(best[k], _from_neighbour(prs[k], best[k + 1], memo))
