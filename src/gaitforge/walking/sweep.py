"""Sweeps over average speed for the four cases of section 6 of Hardt et al. (seed ``003``).

Energy objectives have several local optima at higher speeds (NOTES), so every case is swept
outward from a speed near 15 m/min (up, then down) and again downward from the top, each
point started from its neighbour in that direction (and, for the
liftoff cases, also from the neighbour with an impulse, and from the no-liftoff gait at the same
speed), keeping the cheapest verified solution. After the sweep every kept gait is re-solved on a
1.5x finer mesh; the point is *mesh-converged* when the cost moved by less than ``mesh_tol``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .continuation import as_guess, impulse_branch_start, multistart
from .gait import GaitSolution, nlp_for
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


def sweep(base: GaitProblem, speeds: Sequence[float] = DEFAULT_SPEEDS, cases=CASES, nodes=None,
          mesh_tol: float | None = 0.01, progress: Callable[[int, int, str], None] | None = None,
          backward: bool = True) -> SweepResult:
    """Sweep ``speeds`` (m/min) for ``cases`` = (liftoff, ankle) pairs with free step length.

    ``backward=False`` skips the downward pass (quicker, may keep a worse local optimum)."""
    t0 = time.perf_counter()
    nodes = tuple(nodes or base.nodes)
    speeds = tuple(float(v) for v in speeds)
    gaits: dict = {}
    solves = 0
    total = 2 * len(cases) * len(speeds)   # search, then verify + mesh check, per point
    done = 0
    for liftoff, ankle in cases:
        prob = [base.with_(speed=v, liftoff=liftoff, ankle=ankle, step_length=None) for v in speeds]
        best: list = [None] * len(speeds)
        # seeds from already-swept cases at the same speed (no-liftoff -> liftoff, no ankle -> ankle)
        seeds = [[gaits[c][i] for c in gaits if (c[0] <= liftoff and c[1] <= ankle)] for i in range(len(speeds))]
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
            best[i] = sol
            prev = sol if sol.success else prev
            done += 1
            if progress is not None:
                progress(done, total, f"search {case_label(liftoff, ankle)} {pr.speed:g} m/min")
        prev = None
        for i in reversed(range(len(speeds)) if backward else ()):
            if prev is not None:
                sol = multistart(prob[i], nodes, neighbours=(prev,), max_starts=1, verify=False)
                solves += 1
                best[i] = _pick(best[i], sol)
            prev = best[i] if best[i] is not None and best[i].success else prev
        gaits[(liftoff, ankle)] = best
    # cross-seeding: where another case found a cheaper gait at the same speed, start from it
    # (ankle torques dropped) — this is how the liftoff-impulse branch reaches the cases whose
    # own continuation stayed on the zero-impulse branch
    for c in cases:
        for i, v in enumerate(speeds):
            mine = gaits[c][i]
            for other in cases:
                g = gaits[other][i]
                if other == c or g is None or not g.success or (other[0] and not c[0]):
                    continue
                if mine is not None and mine.success and g.cost_per_m >= mine.cost_per_m:
                    continue
                pr = base.with_(speed=v, liftoff=c[0], ankle=c[1], step_length=None)
                nlp = nlp_for(pr, nodes)
                if nlp.same_structure(g):
                    sol = nlp.solve(pr, w0=g.w, verify=False)
                else:
                    guess, p = as_guess(g, nodes)
                    sol = nlp.solve(pr, guess, p, verify=False)
                solves += 1
                mine = _pick(mine, sol)
            gaits[c][i] = mine
    for liftoff, ankle in cases:
        prob = [base.with_(speed=v, liftoff=liftoff, ankle=ankle, step_length=None) for v in speeds]
        best = gaits[(liftoff, ankle)]
        # verify and mesh-check the kept gaits
        for i, pr in enumerate(prob):
            g = best[i]
            if g is not None and g.success:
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
            done += 1
            if progress is not None:
                progress(done, total, f"{case_label(liftoff, ankle)} {pr.speed:g} m/min")
        gaits[(liftoff, ankle)] = best
    return SweepResult(speeds, tuple(cases), gaits, time.perf_counter() - t0, solves)
