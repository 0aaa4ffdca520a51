"""Sweeps over average speed for the four cases of section 6 of Hardt et al. (seed ``003``).

Energy objectives have several local optima at higher speeds (NOTES), so every case is swept
outward from a speed near 15 m/min (up, then down) and again downward from the top, each
point started from its neighbour in that direction (and, for the
liftoff cases, also from the neighbour with an impulse, and from the no-liftoff gait at the same
speed), keeping the cheapest verified solution. Liftoff cases also reach the top speed by a
continuation from 12 m/min, and the downward pass follows the impulse branch where it is not
the best. A start repeated on the same NLP is not re-solved (:func:`.gait.solve_memo`). After
the sweep every kept gait is re-solved on a 1.5x finer mesh; the point is *mesh-converged*
when the cost moved by less than ``mesh_tol``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .continuation import EASY_SPEED, as_guess, continuation, impulse_branch_start, multistart
from .gait import GaitSolution, nlp_for, solve_memo
from .mesh import finer
from .problem import GaitProblem

CASES = ((False, False), (False, True), (True, False), (True, True))
"""(liftoff, ankle) for the four cases, in the order the continuation needs them."""

ANCHOR_SPEED = 15.0
"""The sweep starts here (m/min): the default guess converges in few iterations near it."""

DEFAULT_SPEEDS = tuple(float(v) for v in np.linspace(6.0, 60.0, 15).round(2))


def case_label(liftoff: bool, ankle: bool) -> str:
    return ("liftoff" if liftoff else "no-liftoff") + ("+ankle" if ankle else "")


@dataclass(frozen=True)
class SweepResult:
    """Best gait per (case, speed); ``None`` where every start failed."""

    speeds: tuple[float, ...]
    cases: tuple[tuple[bool, bool], ...]
    gaits: dict
    total_time_s: float
    solves: int

    def table(self) -> list[dict]:
        rows = []
        for c in self.cases:
            for v, g in zip(self.speeds, self.gaits[c]):
                row = {"case": case_label(*c), "speed_m_per_min": v}
                if g is None or not g.success:
                    row.update(status=g.status if g else "not solved", cost_per_m=None)
                else:
                    row.update(g.summary())
                rows.append(row)
        return rows

    def costs(self, case) -> np.ndarray:
        return np.array([g.cost_per_m if g is not None and g.success else np.nan for g in self.gaits[case]])

    def step_lengths(self, case) -> np.ndarray:
        return np.array([g.step_length if g is not None and g.success else np.nan for g in self.gaits[case]])


def _pick(a, b):
    if b is None or not b.success:
        return a
    if a is None or not a.success or b.cost_per_m < a.cost_per_m * (1 - 1e-9):
        return b
    return a


def _search_group(base, speeds, cases, nodes, backward, mesh_tol):
    """Continuation search, verification and mesh check of a group of cases sharing the ankle
    setting (the unit of work of one process). Returns ``(gaits, solves)``."""
    gaits: dict = {}
    solves = 0
    for liftoff, ankle in cases:
        prob = [base.with_(speed=v, liftoff=liftoff, ankle=ankle, step_length=None) for v in speeds]
        best: list = [None] * len(speeds)
        # seeds from the already-swept case of the group at the same speed (no-liftoff -> liftoff)
        seeds = [[gaits[c][i] for c in gaits if (c[0] <= liftoff and c[1] == ankle)] for i in range(len(speeds))]
        # first pass: outward from the speed nearest ANCHOR_SPEED (where the default guess
        # converges fastest), up to the top, then down to the bottom, each from its neighbour
        a = int(np.argmin(np.abs(np.array(speeds) - ANCHOR_SPEED)))
        order = list(range(a, len(speeds))) + list(range(a - 1, -1, -1))
        prev = None
        chain = None     # the impulse branch, followed by continuation even where it is not the best
        for i in order:
            pr = prob[i]
            if i == a - 1:
                prev = best[a] if best[a] is not None and best[a].success else None
                chain = None
            neigh = [prev] + [s for s in seeds[i] if s is not None]
            neigh = [n for n in neigh if n is not None and n.success]
            if neigh:
                sol = multistart(pr, nodes, neighbours=neigh, max_starts=len(neigh), verify=False)
                solves += len(neigh)
                if liftoff:
                    nlp = nlp_for(pr, nodes)
                    src = chain if chain is not None else neigh[0]
                    if nlp.same_structure(src):
                        w0 = src.w.copy()
                        w0[1] = max(w0[1], 3.0 / nlp.tr.p_scale[1])
                        kick = nlp.solve(pr, w0=w0, verify=False)
                    else:
                        g, p = as_guess(src, nodes)
                        kick = nlp.solve(pr, g, (p[0], max(p[1], 3.0)), verify=False)
                    solves += 1
                    sol = _pick(sol, kick)
                    chain = kick if kick.success and kick.impulse > 0.5 else None
            else:
                sol = None
            if sol is None or not sol.success:
                sol = _pick(sol, multistart(pr, nodes, max_starts=2 if liftoff else 1, verify=False))
                solves += 2 if liftoff else 1
            if liftoff and i == len(speeds) - 1:
                # the impulse branch (long steps, strong push) is a separate local optimum that
                # continuation from slow gaits never reaches: one long-step, strong-impulse start
                # at the top speed; the downward pass then carries it as far as it is cheaper
                kick = impulse_branch_start(pr, nodes)
                solves += 1
                sol = _pick(sol, kick)
                # and a continuation in speed from 12 m/min with the impulse free (4 m/min steps):
                # the kicks above reach the impulse branch only from some neighbours (the fixed
                # full formulation's cheaper zero-impulse gaits above 40 m/min lead them elsewhere)
                steps = max(1, int(np.ceil(abs(pr.speed - EASY_SPEED) / 4.0)))
                cont = continuation(pr, nodes, steps=steps)
                solves += steps + 2
                sol = _pick(sol, cont)
            best[i] = sol
            prev = sol if sol.success else prev
        prev = None
        chain = None     # downward, the impulse branch is followed too where it is not the best
        for i in reversed(range(len(speeds)) if backward else ()):
            if prev is not None:
                neigh = [prev] + ([chain] if chain is not None and chain is not prev else [])
                sol = multistart(prob[i], nodes, neighbours=neigh, max_starts=len(neigh), verify=False)
                solves += len(neigh)
                best[i] = _pick(best[i], sol)
                if liftoff and chain is not None and chain is not prev:
                    c = multistart(prob[i], nodes, neighbours=(chain,), max_starts=1, verify=False)
                    chain = c if c.success and c.impulse > 0.5 else None
                elif liftoff:
                    chain = sol if sol.success and sol.impulse > 0.5 else None
            prev = best[i] if best[i] is not None and best[i].success else prev
        gaits[(liftoff, ankle)] = best
    for case in cases:
        gaits[case], n = _verify_case(base, speeds, case, gaits[case], nodes, mesh_tol)
        solves += n
    return gaits, solves


def _verify_case(base, speeds, case, best, nodes, mesh_tol, only=None):
    """Re-simulate and mesh-check the kept gaits of one case (indices ``only``, default all)."""
    best = list(best)
    solves = 0
    for i, v in enumerate(speeds):
        if only is not None and i not in only:
            continue
        pr = base.with_(speed=v, liftoff=case[0], ankle=case[1], step_length=None)
        g = best[i]
        if g is None or not g.success:
            continue
        g = nlp_for(pr, nodes).verify(g)
        if mesh_tol is not None and g.success:
            fine = finer(nodes, 1.5)
            guess, p = as_guess(g, fine)
            h = nlp_for(pr, fine).solve(pr, guess, p, verify=False)
            solves += 1
            conv = bool(h.success and abs(h.cost_per_m - g.cost_per_m) < mesh_tol * abs(h.cost_per_m))
            hist = ((*nodes, g.cost_per_m),) + (((*fine, h.cost_per_m),) if h.success else ())
            g = dataclasses.replace(g, mesh_converged=conv, mesh_history=hist)
        best[i] = g
    return best, solves


def _group_job(args):
    with solve_memo():
        return _search_group(*args)


def sweep(base: GaitProblem, speeds: Sequence[float] = DEFAULT_SPEEDS, cases=CASES, nodes=None,
          mesh_tol: float | None = 0.01, progress: Callable[[int, int, str], None] | None = None,
          backward: bool = True, workers: int = 1) -> SweepResult:
    """Sweep ``speeds`` (m/min) for ``cases`` = (liftoff, ankle) pairs with free step length.

    ``backward=False`` skips the downward pass (quicker, may keep a worse local optimum).
    ``workers=2`` runs the no-ankle and ankle case groups in two processes; the result is the
    same as with one (each group is searched the same way; only cross-seeding joins them).
    """
    with solve_memo():
        return _sweep(base, speeds, cases, nodes, mesh_tol, progress, backward, workers)


def _sweep(base, speeds, cases, nodes, mesh_tol, progress, backward, workers):
    t0 = time.perf_counter()
    nodes = tuple(nodes or base.nodes)
    speeds = tuple(float(v) for v in speeds)
    groups = [tuple(c for c in cases if c[1] == ankle) for ankle in (False, True)]
    groups = [g for g in groups if g]
    gaits: dict = {}
    solves = 0
    jobs = [(base, speeds, g, nodes, backward, mesh_tol) for g in groups]
    if workers > 1 and len(groups) > 1:
        import concurrent.futures as cf
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=min(workers, len(groups)),
                                    mp_context=mp.get_context("spawn")) as pool:
            results = list(pool.map(_group_job, jobs))
    else:
        results = []
        for k, job in enumerate(jobs):
            results.append(_group_job(job))
            if progress is not None:
                progress(k + 1, len(jobs) + 1, f"searched {', '.join(case_label(*c) for c in groups[k])}")
    for gd, n in results:
        gaits.update(gd)
        solves += n
    # cross-seeding: where another case found a cheaper gait at the same speed, start from it
    # (ankle torques dropped) — this is how the liftoff-impulse branch reaches the cases whose
    # own continuation stayed on the zero-impulse branch; an impulse-branch gait also seeds a
    # case that kept a zero-impulse gait even when it costs more there (ankle torques dropped,
    # it is a different branch that the ankles may make the cheaper one)
    changed = {c: set() for c in cases}
    for c in cases:
        for i, v in enumerate(speeds):
            mine = gaits[c][i]
            for other in cases:
                g = gaits[other][i]
                if other == c or g is None or not g.success or (other[0] and not c[0]):
                    continue
                other_branch = mine is not None and mine.success and g.impulse > 0.5 >= mine.impulse
                if mine is not None and mine.success and g.cost_per_m >= mine.cost_per_m and not other_branch:
                    continue
                pr = base.with_(speed=v, liftoff=c[0], ankle=c[1], step_length=None)
                nlp = nlp_for(pr, nodes)
                if nlp.same_structure(g):
                    sol = nlp.solve(pr, w0=g.w, verify=False)
                else:
                    guess, p = as_guess(g, nodes)
                    sol = nlp.solve(pr, guess, p, verify=False)
                solves += 1
                new = _pick(mine, sol)
                if new is not mine:
                    changed[c].add(i)
                mine = new
            gaits[c][i] = mine
    for c in cases:
        if changed[c]:
            gaits[c], n = _verify_case(base, speeds, c, gaits[c], nodes, mesh_tol, only=changed[c])
            solves += n
    ordered = {c: gaits[c] for c in cases}
    if progress is not None:
        progress(1, 1, "sweep done")
    return SweepResult(speeds, tuple(cases), ordered, time.perf_counter() - t0, solves)
