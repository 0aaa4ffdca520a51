"""Find a gait from nothing: default guesses, multi-start, continuation in speed, mesh refinement.

Hardt et al. (section 5.1) reached the full problem by an iterated process from
standing and small steps. Here the default kinematic guess (:mod:`.guess`) at the requested
speed already converges in most cases; when it does not, :func:`solve_gait` walks in speed from
an easy gait (slow, short steps) to the target, each solve initialised by the previous one.
Several starts are tried (step-length guesses, with and without an initial liftoff impulse,
since the impulse branch is only found from a nonzero impulse, docs/walking.md) and the best kept.
"""

from __future__ import annotations

import contextlib
import dataclasses
from typing import overload

import numpy as np

from . import mesh_worker
from .gait import P_SCALE, GaitSolution, SolverCache, nlp_for
from .guess import interpolate_gait, walking_guess
from .mesh import finer
from .problem import GaitProblem

EASY_SPEED = 12.0


def default_step_length(problem: GaitProblem) -> float:
    """Step-length guess (m): grows with speed like the optima (about 0.12 m at 12 m/min)."""
    if problem.step_length is not None:
        return problem.step_length
    b = problem.bounds
    p1 = 0.07 + 0.0045 * problem.speed
    lo = max(b.step_length_min, problem.speed_si * b.step_time_min) * 1.02
    hi = min(b.step_length_max, problem.speed_si * b.step_time_max, 0.9) * 0.98
    return float(np.clip(p1, lo, hi))


def as_guess(sol: GaitSolution, nodes=None):
    """A solution's knots as a guess ``([(q, v, u6), ...], (p1, p2))`` on ``nodes``."""
    phases = [(ph.q, ph.v, ph.u) for ph in sol.phases]
    times = [ph.t for ph in sol.phases]
    nodes = nodes or sol.nodes
    return interpolate_gait(phases, times, nodes), (sol.step_length, sol.impulse)


TIE = 1e-9
"""Relative cost difference below which two gaits count as equally cheap (the first is kept)."""


@overload
def better(a: GaitSolution | None, b: GaitSolution) -> GaitSolution: ...
@overload
def better(a: GaitSolution, b: GaitSolution | None) -> GaitSolution: ...
@overload
def better(a: GaitSolution | None, b: GaitSolution | None) -> GaitSolution | None: ...
def better(a, b):
    """The one rule for keeping the better of two gaits, used by every search in this package.

    A successful gait beats a failed or missing one; of two successful gaits ``b`` replaces
    ``a`` only when cheaper by more than :data:`TIE` (relative), so ties keep the earlier
    gait; with neither successful, ``a`` is kept (``b`` if ``a`` is None).
    """
    if b is None or not b.success:
        return a if a is not None else b
    if a is None or not a.success or b.cost_per_m < a.cost_per_m * (1 - TIE):
        return b
    return a


def totals(sol: GaitSolution) -> tuple[float, int]:
    """IPOPT seconds and iterations that led to ``sol`` (its own when no total is recorded)."""
    t = sol.total_solve_time_s if sol.total_solve_time_s is not None else sol.solve_time_s
    it = sol.total_iterations if sol.total_iterations is not None else sol.iterations
    return t, it


def starts_for(problem: GaitProblem, nodes, neighbours=(), nlp=None, dual=False):
    """Initial guesses ``(guess, p, warm)`` to try: neighbouring solutions first, then default
    guesses. A neighbour solved on the same transcription starts from its own decision vector
    (``warm``), primal only, or with ``dual`` primal-dual from its multipliers too.

    A primal start re-enters IPOPT's barrier at the default height and may leave the
    neighbour's branch for a cheaper one; a primal-dual start takes about half the iterations
    but stays on the neighbour's branch: use it to *follow* a branch.
    """
    out: list[tuple] = []
    for sol in neighbours:
        if sol is not None and sol.success:
            if nlp is not None and nlp.same_structure(sol) and problem.step_length is None:
                out.append((None, None, (sol, dual and sol.lam_g is not None)))
                continue
            g, p = as_guess(sol, nodes)
            p1 = problem.step_length if problem.step_length is not None else p[0]
            # carry the neighbour's shape at its step length but the target's timing
            out.append((g, (p1, p[1]), None))
    base = default_step_length(problem)
    factors = (1.0,) if problem.step_length is not None else (1.0, 0.6, 1.5)
    impulses = (0.0, 3.0) if problem.liftoff else (0.0,)
    for f in factors:
        p1 = default_step_length(problem.with_(step_length=None)) * f if problem.step_length is None else base
        b = problem.bounds
        p1 = float(np.clip(p1, max(b.step_length_min, problem.speed_si * b.step_time_min) * 1.02,
                           min(b.step_length_max, problem.speed_si * b.step_time_max) * 0.98))
        for imp in impulses:
            try:
                g = walking_guess(problem.speed_si, p1, nodes, b.r_max, b.single_support_fraction)
            except Exception:
                continue
            out.append((g, (p1, imp), None))
    return out


def multistart(problem: GaitProblem, nodes=None, neighbours=(), max_starts=None, stop_on_first=False,
               verify=True, solver="ipopt", dual=False, cache: SolverCache | None = None) -> GaitSolution:
    """Solve from every start of :func:`starts_for`; return the best (verified) solution.

    ``cache`` (a :class:`~.gait.SolverCache` owned by the caller) keeps the transcription for
    the caller's next solves; without one the transcription is built for this call only.
    """
    nodes = tuple(nodes or problem.nodes)
    nlp = nlp_for(problem, nodes, solver, cache)
    best: GaitSolution | None = None
    starts = starts_for(problem, nodes, neighbours, nlp, dual=dual)
    if max_starts:
        starts = starts[:max_starts]
    total_time, total_iter = 0.0, 0
    for g, p, neighbour in starts:
        w0 = warm = None
        if neighbour is not None:
            nb, with_duals = neighbour
            warm, w0 = (nb, None) if with_duals else (None, nb.w)
        elif not problem.liftoff:
            # a cold start converges far faster with the impulse free (docs/walking.md,
            # "Measurements behind the solver settings"); its optimum then warm-starts the
            # impulse-free problem
            relaxed = nlp.solve(problem.with_(liftoff=True), g, p, verify=False)
            total_time += relaxed.solve_time_s
            total_iter += relaxed.iterations
            if relaxed.success:
                g, p, w0 = None, None, relaxed.w
        sol = nlp.solve(problem, g, p, verify=False, w0=w0, warm=warm)
        total_time += sol.solve_time_s
        total_iter += sol.iterations
        best = better(best, sol)
        if stop_on_first and best.success:
            break
    if best is None:
        raise RuntimeError(f"no start could be built for {problem.speed} m/min")
    if best.success and verify:
        best = nlp.verify(best)
    return dataclasses.replace(best, total_solve_time_s=total_time, total_iterations=total_iter)


def overshoot_continuation(problem: GaitProblem, nodes=None, overshoot: float = 0.2,
                           step: float = 4.0, cache: SolverCache | None = None) -> GaitSolution:
    """Continue in speed past ``problem.speed`` to ``(1 + overshoot)`` times it, then back.

    The way up is :func:`continuation` (primal starts, free to change branch); the way back
    follows the branch it ended on with primal-dual starts. Energy-optimal gaits have several
    branches at high speed and the impulse branch (long steps, strong liftoff push) is reached
    by continuation only from above: at 50 m/min the plain continuation ends at 1794 N^2 m s/m
    without impulse, this one at 1515 with a 12.5 N s push (mesh (10, 4)).
    """
    nodes = tuple(nodes or problem.nodes)
    cache = cache or SolverCache()
    top = problem.speed * (1.0 + overshoot)
    sol = continuation(problem.with_(speed=top), nodes, steps=max(1, int(np.ceil(abs(top - EASY_SPEED) / step))),
                       cache=cache)
    if not sol.success:
        return sol
    t, it = totals(sol)
    back = max(1, int(np.ceil((top - problem.speed) / step)))
    for v in np.linspace(top, problem.speed, back + 1)[1:]:
        sol = multistart(problem.with_(speed=float(v)), nodes, neighbours=(sol,), max_starts=1,
                         verify=False, dual=True, cache=cache)
        dt, dit = totals(sol)
        t, it = t + dt, it + dit
        if not sol.success:
            break
    if sol.success:
        sol = nlp_for(problem, nodes, cache=cache).verify(sol)
    return dataclasses.replace(sol, total_solve_time_s=t, total_iterations=it)


def continuation(problem: GaitProblem, nodes=None, steps: int = 4,
                 cache: SolverCache | None = None) -> GaitSolution:
    """Reach ``problem.speed`` from an easy gait at 12 m/min in ``steps`` speed increments."""
    nodes = tuple(nodes or problem.nodes)
    cache = cache or SolverCache()
    sol = multistart(problem.with_(speed=EASY_SPEED, step_length=None), nodes, stop_on_first=True,
                     verify=False, cache=cache)
    if not sol.success:
        return sol
    t, it = totals(sol)
    for v in np.linspace(EASY_SPEED, problem.speed, steps + 1)[1:]:
        target = problem.with_(speed=float(v))
        sol = multistart(target, nodes, neighbours=(sol,), max_starts=1, verify=False, cache=cache)
        dt, dit = totals(sol)
        t, it = t + dt, it + dit
        if not sol.success:
            return dataclasses.replace(sol, total_solve_time_s=t, total_iterations=it)
    sol = multistart(problem, nodes, neighbours=(sol,), max_starts=1, cache=cache)
    dt, dit = totals(sol)
    return dataclasses.replace(sol, total_solve_time_s=t + dt, total_iterations=it + dit)


def impulse_branch_start(problem: GaitProblem, nodes, cache: SolverCache | None = None):
    """One solve from a long-step, strong-impulse guess (None if the guess is impossible)."""
    b = problem.bounds
    p1 = min(2.0 * default_step_length(problem), 0.7, problem.speed_si * b.step_time_max)
    try:
        g = walking_guess(problem.speed_si, p1, nodes, b.r_max, b.single_support_fraction)
    except Exception:
        return None
    return nlp_for(problem, nodes, cache=cache).solve(problem, g, (p1, 12.0), verify=False)


def solve_gait(problem: GaitProblem, mesh_tol: float | None = 0.01, max_levels: int = 3,
               solver="ipopt", cache: SolverCache | None = None, library=None,
               concurrent: bool = False) -> GaitSolution:
    """A gait for ``problem`` from the default guesses (falling back on continuation in speed).

    With ``mesh_tol`` the mesh is refined (x1.5 intervals) until the cost changes by less than
    ``mesh_tol``; the result records its mesh history and whether it converged. With a
    :class:`~.library.GaitLibrary`, a remembered result of this very solve is returned as is,
    and a stored start within the library's radius replaces the search on the coarse mesh
    (:func:`search_gait`) when it converges; the result is then remembered and its coarse
    gait stored as a start. With ``concurrent`` (where :func:`.mesh_worker.available` and a
    core is idle, :func:`.mesh_worker.idle_core`) the first mesh check's NLP is built and
    solved in a forked process while this one solves the coarse mesh
    (:class:`~.mesh_worker.MeshCheckWorker`): the same result, sooner on two cores.
    """
    if library is not None:
        hit = library.recall(problem, mesh_tol, max_levels, solver)
        if hit is not None:
            return hit
    cache = cache or SolverCache()
    fine = finer(problem.nodes, 1.5)
    with contextlib.ExitStack() as stack:
        worker = None
        if concurrent and mesh_tol is not None and max_levels > 1 and mesh_worker.available() \
                and mesh_worker.idle_core():
            warm = library is not None and library.has_duals(problem, fine)
            worker = stack.enter_context(mesh_worker.MeshCheckWorker(problem, fine, solver,
                                                                     prebuild="warm" if warm else "cold"))
        # the coarse gait is verified only if it is the result (refinement refused or failed)
        refining = mesh_tol is not None and max_levels > 1
        sol = library_start(problem, library, solver, cache, verify=not refining) if library is not None else None
        if sol is None:
            sol = search_gait(problem, solver, cache)
        if library is not None:
            library.add_start(sol)
        result = refine_mesh(problem, sol, mesh_tol, max_levels, solver, cache, worker=worker, library=library)
    if result.success and not np.isfinite(result.resim_error):
        result = nlp_for(problem, result.nodes, solver, cache).verify(result)
    if library is not None:
        library.remember(result, mesh_tol, max_levels, solver)
    return result


def library_start(problem: GaitProblem, library, solver="ipopt", cache: SolverCache | None = None,
                  verify: bool = True):
    """The better solve (verified unless ``verify`` is False) from the library's nearest stored
    starts below and above the speed, or None (no start within its radius, or every such solve
    failed). The starts are
    primal, free to change branch: primal-dual ones (the table's multipliers) took half the
    iterations but stayed on a dearer branch at one of the sweep's points (docs/walking.md,
    "Performance")."""
    nlp = nlp_for(problem, problem.nodes, solver, cache)
    best, t, it = None, 0.0, 0
    for _, w in library.starts_for(problem, problem.nodes, nlp.tr.n_w):
        sol = nlp.solve(problem, w0=w, verify=False)
        t, it = t + sol.solve_time_s, it + sol.iterations
        best = better(best, sol)
    if best is None or not best.success:
        return None
    best = nlp.verify(best) if verify else best
    return dataclasses.replace(best, total_solve_time_s=t, total_iterations=it, start="stored start")


def search_gait(problem: GaitProblem, solver="ipopt", cache: SolverCache | None = None) -> GaitSolution:
    """The search on the problem's own mesh: two default starts, the impulse branch, and the
    continuations in speed from an easy gait when the speed is far from it."""
    cache = cache or SolverCache()
    sol = multistart(problem, problem.nodes, solver=solver, max_starts=2, cache=cache)
    t_total, it_total = totals(sol)
    if problem.liftoff and problem.step_length is None:
        # the impulse branch (long steps, strong push) is a separate local optimum
        s2 = impulse_branch_start(problem, problem.nodes, cache)
        if s2 is not None:
            t_total += s2.solve_time_s
            it_total += s2.iterations
            sol = better(sol, s2)
    # continuation in speed from an easy gait: finds the lower branch far from 12 m/min, and
    # rescues a start that wandered off (iteration limit, restoration failure); a problem IPOPT
    # proved locally infeasible from every start is reported as such at once
    if "Infeasible" not in sol.status and (not sol.success or abs(problem.speed - EASY_SPEED) > 5.0):
        steps = int(np.ceil(abs(problem.speed - EASY_SPEED) / 4.0))
        c = continuation(problem, problem.nodes, steps=max(1, steps), cache=cache)
        t_total, it_total = t_total + totals(c)[0], it_total + totals(c)[1]
        sol = better(sol, c)
        if problem.liftoff and problem.step_length is None and problem.speed > EASY_SPEED:
            o = overshoot_continuation(problem, problem.nodes, cache=cache)
            t_total, it_total = t_total + totals(o)[0], it_total + totals(o)[1]
            sol = better(sol, o)
    if sol.success and not np.isfinite(sol.resim_error):
        sol = nlp_for(problem, problem.nodes, solver, cache).verify(sol)
    return dataclasses.replace(sol, total_solve_time_s=t_total, total_iterations=it_total)


def refine_mesh(problem: GaitProblem, sol: GaitSolution, mesh_tol: float | None = 0.01, max_levels: int = 3,
                solver="ipopt", cache: SolverCache | None = None, worker=None, library=None) -> GaitSolution:
    """Re-solve on 1.5x finer meshes until the cost per metre moves by less than ``mesh_tol``.

    Each level starts from the previous one's gait interpolated; with a library, the first
    level also starts dual from the multipliers stored for the nearest speed on that mesh on
    the same branch (:meth:`~.library.GaitLibrary.mesh_check_duals`; at 30 m/min 14 instead
    of 67 iterations, the same fine optima, docs/walking.md "Performance"). ``worker`` (a
    :class:`~.mesh_worker.MeshCheckWorker` of the first finer mesh) solves that level instead
    of this process when it can; every other level is solved here."""
    if not sol.success or mesh_tol is None:
        return sol
    history = [(sol.nodes[0], sol.nodes[1], sol.cost_per_m)]
    converged = False
    current = sol
    total_t, total_it = totals(sol)
    for _ in range(max_levels - 1):
        nodes = finer(current.nodes, 1.5)
        g, p = as_guess(current, nodes)
        duals = None
        if library is not None and current is sol:
            duals = library.mesh_check_duals(problem, nodes, current.impulse, P_SCALE[1])
        nxt = None
        if worker is not None and tuple(nodes) == worker.nodes:
            nxt = worker.solve(g, p, duals)
        if nxt is None:
            nlp = nlp_for(problem, nodes, solver, cache, prebuild="warm" if duals is not None else "cold")
            if duals is not None and (len(duals[0]) != nlp.tr.n_g or len(duals[1]) != nlp.tr.n_w):
                duals = None
            nxt = nlp.solve(problem, g, p, verify=True, duals=duals)
        total_t += nxt.solve_time_s
        total_it += nxt.iterations
        if not nxt.success:
            break
        history.append((nodes[0], nodes[1], nxt.cost_per_m))
        change = abs(nxt.cost_per_m - current.cost_per_m) / abs(nxt.cost_per_m)
        current = nxt
        if change < mesh_tol:
            converged = True
            break
    return dataclasses.replace(current, mesh_converged=converged, mesh_history=tuple(history),
                               total_solve_time_s=total_t, total_iterations=total_it, start=sol.start)
