"""Stored starts against the full search on the speed sweep's 60 points (slow).

Each point is started from its neighbours' stored optima only, as
:func:`~gaitforge.walking.continuation.library_start` does for a walk. (Primal-dual starts from
the stored multipliers failed this test: no-liftoff at 52.29 m/min stayed on a branch 4.8 %
dearer, so the walk's starts are primal.)
"""

import numpy as np
import pytest

from gaitforge.cache import Cache
from gaitforge.walking.continuation import library_start, search_gait
from gaitforge.walking.gait import SolverCache
from gaitforge.walking.library import GaitLibrary, StartTable, shipped_starts, structure_digest
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.sweep import CASES


class _LeaveOneOut(GaitLibrary):
    """The shipped table without the speed being solved (a start from a neighbour only)."""

    def table(self, problem, nodes):
        t = shipped_starts(structure_digest(problem, nodes))
        keep = ~np.isclose(t.speeds, problem.speed)
        duals = [None if a is None else a[keep] for a in (t.lam_g, t.lam_x, t.scale)]
        return StartTable(t.speeds[keep], t.costs[keep], t.w[keep], *duals)


def leave_one_out(tmp_path):
    """``(case, speed, library cost, sweep cost, search cost or None)`` at every sweep point:
    the search runs only where the neighbour's start is dearer than the sweep by over 0.1 %."""
    cache, rows = SolverCache(), []
    for liftoff, ankle in CASES:
        base = GaitProblem(liftoff=liftoff, ankle=ankle)
        table = shipped_starts(structure_digest(base, base.nodes))
        lib = _LeaveOneOut(Cache(tmp_path), shipped=False)
        for v, ref in zip(table.speeds, table.costs):
            pr = GaitProblem(speed=float(v), liftoff=liftoff, ankle=ankle)
            sol = library_start(pr, lib, cache=cache)
            cost = sol.cost_per_m if sol is not None else np.inf
            searched = search_gait(pr, cache=cache).cost_per_m if cost > ref * 1.001 else None
            rows.append((base.case, float(v), cost, float(ref), searched))
    return rows


@pytest.mark.slow
def test_a_neighbours_start_is_never_dearer_than_the_search(tmp_path):
    """The issue's bar: a stored start never gives a dearer optimum than today's search; where
    it is dearer than the sweep's own optimum (found with cross-seeding between cases), the
    search from the default starts is run and must not beat it by more than the tolerance."""
    rows = leave_one_out(tmp_path)
    worse = [r for r in rows if r[4] is not None and r[2] > r[4] * (1 + 1e-3)]
    assert not worse, worse
