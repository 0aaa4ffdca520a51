"""The speed sweep started from the shipped stored starts, against the full search.

The stored starts are the optima of the full search (``make starts``); the sweep from them
re-solves every point (primal-dual from its own stored optimum, or primal from the nearest
stored speeds), re-simulates it and runs the mesh check. The independent route is the full
search from the default guesses: the sweep from stored starts must be no dearer at any point
(0.1 %, the issue's bar) and mesh-converged everywhere.
"""

import numpy as np
import pytest

from gaitforge.walking.library import StartTable, shipped_starts, structure_digest, sweep_starts
from gaitforge.walking.mesh import finer
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.sweep import CASES, DEFAULT_SPEEDS, StoredStarts, sweep

BASE = GaitProblem()
FINE = finer(BASE.nodes, 1.5)


def _starts(cases=CASES):
    starts = sweep_starts(BASE, cases, BASE.nodes, FINE)
    assert starts is not None and set(starts.coarse) == set(cases) == set(starts.fine)
    return starts


def test_stored_points_reproduce_their_optimum_and_others_start_from_neighbours():
    case = (False, False)
    starts = _starts((case,))
    table = starts.coarse[case]
    speeds = (float(table.speeds[2]), 15.0)   # one stored speed, one between two stored ones
    res = sweep(BASE, speeds, (case,), backward=False, starts=starts)
    stored, between = res.gaits[case]
    assert stored.success and stored.mesh_converged
    assert stored.cost_per_m == pytest.approx(table.costs[2], rel=1e-6)
    assert stored.iterations <= 10   # primal-dual from its own optimum: a confirmation
    assert between.success and between.mesh_converged
    lo, hi = np.interp(15.0, table.speeds, table.costs) * np.array([0.9, 1.1])
    assert lo < between.cost_per_m < hi


def test_starts_that_do_not_fit_are_not_used():
    other = GaitProblem(nodes=(8, 3))
    assert sweep_starts(other, CASES, other.nodes, finer(other.nodes, 1.5)) is None
    # a table of another layout is ignored: the point is searched instead
    t = shipped_starts(structure_digest(BASE, BASE.nodes))
    bad = StoredStarts({(False, False): StartTable(t.speeds, t.costs, t.w[:, :10])}, {})
    res = sweep(BASE, (13.71,), ((False, False),), backward=False, mesh_tol=None, starts=bad)
    plain = sweep(BASE, (13.71,), ((False, False),), backward=False, mesh_tol=None)
    a, b = res.gaits[(False, False)][0], plain.gaits[(False, False)][0]
    assert a.success and np.array_equal(a.w, b.w) and res.solves == plain.solves


@pytest.mark.slow
def test_the_sweep_from_stored_starts_is_no_dearer_than_the_search():
    fast = sweep(BASE, DEFAULT_SPEEDS, CASES, backward=False, workers=2, starts=_starts())
    full = sweep(BASE, DEFAULT_SPEEDS, CASES, workers=2)
    dearer = []
    for c in CASES:
        for v, a, b in zip(DEFAULT_SPEEDS, fast.gaits[c], full.gaits[c]):
            assert a is not None and a.success and a.mesh_converged, (c, v)
            if b is not None and b.success and a.cost_per_m > b.cost_per_m * (1 + 1e-3):
                dearer.append((c, v, a.cost_per_m, b.cost_per_m))
    assert not dearer, dearer
    assert fast.solves < full.solves / 2


def test_the_command_line_sweep_uses_the_stored_starts_unless_told_to_search(capsys):
    import json

    from gaitforge.cli import main

    argv = ["sweep", "--speeds", "13.71", "--cases", "no-liftoff", "--workers", "1", "--quiet", "--json"]
    assert main(argv) == 0
    stored = json.loads(capsys.readouterr().out)
    assert main(argv + ["--search"]) == 0
    searched = json.loads(capsys.readouterr().out)
    a, b = stored["rows"][0], searched["rows"][0]
    assert a["mesh_converged"] and b["mesh_converged"]
    assert a["cost_per_m"] == pytest.approx(b["cost_per_m"], rel=1e-3)   # the same optimum
    assert a["iterations"] <= 5   # primal-dual from the stored optimum: a confirmation
