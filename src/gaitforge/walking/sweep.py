"""Sweeps over average speed for the four cases of section 6 of Hardt et al. (seed ``003``).

Energy objectives have several local optima at higher speeds (NOTES), so every case is swept
upward and then downward, each point started from its neighbour in that direction (and, for the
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

from .continuation import as_guess, multistart
from .gait import GaitSolution, nlp_for
from .mesh import finer
from .problem import GaitProblem

CASES = ((False, False), (False, True), (True, False), (True, True))
"""(liftoff, ankle) for the four cases, in the order the continuation needs them."""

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
          mesh_tol: float | None = 0.01, progress: Callable[[int, int, str], None] | None = None) -> SweepResult:
    """Sweep ``speeds`` (m/min) for ``cases`` = (liftoff, ankle) pairs with free step length."""
    t0 = time.perf_counter()
    nodes = tuple(nodes or base.nodes)
    speeds = tuple(float(v) for v in speeds)
    gaits: dict = {}
    solves = 0
    total = len(cases) * len(speeds)
    done = 0
    for liftoff, ankle in cases:
        prob = [base.with_(speed=v, liftoff=liftoff, ankle=ankle, step_length=None) for v in speeds]
        best: list = [None] * len(speeds)
        # seeds from already-swept cases at the same speed (no-liftoff -> liftoff, no ankle -> ankle)
        seeds = [[gaits[c][i] for c in gaits if (c[0] <= liftoff and c[1] <= ankle)] for i in range(len(speeds))]
        prev = None
        for i, pr in enumerate(prob):
            neigh = [prev] + [s for s in seeds[i] if s is not None]
            neigh = [n for n in neigh if n is not None and n.success]
            if neigh:
                sol = multistart(pr, nodes, neighbours=neigh, max_starts=len(neigh), verify=False)
                solves += len(neigh)
                if liftoff:
                    g, p = as_guess(neigh[0], nodes)
                    kick = nlp_for(pr, nodes).solve(pr, g, (p[0], max(p[1], 3.0)), verify=False)
                    solves += 1
                    sol = _pick(sol, kick)
            else:
                sol = None
            if sol is None or not sol.success:
                sol = _pick(sol, multistart(pr, nodes, max_starts=2 if liftoff else 1, verify=False))
                solves += 2 if liftoff else 1
            best[i] = sol
            prev = sol if sol.success else prev
        prev = None
        for i in reversed(range(len(speeds))):
            if prev is not None:
                sol = multistart(prob[i], nodes, neighbours=(prev,), max_starts=1, verify=False)
                solves += 1
                best[i] = _pick(best[i], sol)
            prev = best[i] if best[i] is not None and best[i].success else prev
        # verify and mesh-check the kept gaits
        for i, pr in enumerate(prob):
            g = best[i]
            if g is not None and g.success:
                guess, p = as_guess(g, nodes)
                g = nlp_for(pr, nodes).solve(pr, guess, p, verify=True)
                solves += 1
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
