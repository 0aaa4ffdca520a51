"""The gait library: remembered results, stored starts, and the shipped table."""

import dataclasses
import logging

import numpy as np
import pytest

from gaitforge.cache import Cache
from gaitforge.walking.continuation import library_start, search_gait, solve_gait
from gaitforge.walking.gait import SolverCache
from gaitforge.walking.library import (
    GAIT_KIND,
    GaitLibrary,
    StartTable,
    dump_solution,
    load_solution,
    result_parts,
    shipped_starts,
    structure_digest,
    structure_parts,
)
from gaitforge.walking.problem import GaitProblem, WalkingBounds

TIMING = ("solve_time_s", "total_solve_time_s", "start")


@pytest.fixture(scope="module")
def cache12():
    """One transcription cache and the 12 m/min coarse-mesh search (no library)."""
    cache = SolverCache()
    return cache, search_gait(GaitProblem(speed=12.0), cache=cache)


def _same_summary(a, b):
    sa, sb = a.summary(), b.summary()
    return {k: v for k, v in sa.items() if k not in TIMING} == {k: v for k, v in sb.items() if k not in TIMING}


def test_a_solution_survives_its_bytes_exactly(cache12):
    _, sol = cache12
    back = load_solution(dump_solution(sol), sol.problem)
    assert _same_summary(back, sol) and back.solve_time_s == sol.solve_time_s
    for name in ("w", "static", "lam_g", "lam_x"):
        np.testing.assert_array_equal(getattr(back, name), getattr(sol, name))
    for p, q in zip(back.phases, sol.phases):
        for f in dataclasses.fields(p):
            np.testing.assert_array_equal(getattr(p, f.name), getattr(q, f.name))


def test_results_with_and_without_the_library_are_identical(tmp_path, cache12):
    """The first run through the library solves and remembers; the second recalls the very same
    gait; a run without the library (today's search) gives the same numbers as both."""
    cache, _ = cache12
    lib = GaitLibrary(Cache(tmp_path), shipped=False)
    plain = solve_gait(GaitProblem(speed=12.0), mesh_tol=None, cache=cache)
    first = solve_gait(GaitProblem(speed=12.0), mesh_tol=None, cache=cache, library=lib)
    second = solve_gait(GaitProblem(speed=12.0), mesh_tol=None, cache=cache, library=lib)
    assert first.start == "search" and second.start == "remembered"
    assert _same_summary(plain, first) and _same_summary(first, second)
    np.testing.assert_array_equal(first.w, second.w)


def test_a_corrupted_entry_is_rebuilt_with_one_warning(tmp_path, cache12, caplog):
    cache, _ = cache12
    store = Cache(tmp_path)
    lib = GaitLibrary(store, shipped=False)
    pr = GaitProblem(speed=12.0)
    first = solve_gait(pr, mesh_tol=None, cache=cache, library=lib)
    from gaitforge.walking.library import code_fingerprint

    path = store.path(GAIT_KIND, store.key(GAIT_KIND, result_parts(pr, None, 3, "ipopt", code_fingerprint())))
    blob = bytearray(path.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    path.write_bytes(bytes(blob))
    with caplog.at_level(logging.WARNING, logger="gaitforge.cache"):
        again = solve_gait(pr, mesh_tol=None, cache=cache, library=lib)
    assert len([r for r in caplog.records if r.name == "gaitforge.cache"]) == 1
    # not recalled: solved again (from the start the first run stored at this speed)
    assert again.start == "stored start" and again.cost_per_m == pytest.approx(first.cost_per_m, rel=1e-6)
    assert solve_gait(pr, mesh_tol=None, cache=cache, library=lib).start == "remembered"


def test_the_key_changes_with_the_problem_and_the_structure_ignores_the_speed():
    a, b = GaitProblem(speed=12.0), GaitProblem(speed=13.0)
    c = GaitProblem(speed=12.0, bounds=dataclasses.replace(WalkingBounds(), friction=0.5))
    assert result_parts(a, 0.01, 3, "ipopt", "x") != result_parts(b, 0.01, 3, "ipopt", "x")
    assert result_parts(a, 0.01, 3, "ipopt", "x") != result_parts(a, 0.01, 3, "ipopt", "y")
    assert structure_parts(a, (10, 4)) == structure_parts(b, (10, 4))
    assert structure_digest(a, (10, 4)) != structure_digest(c, (10, 4))
    assert structure_digest(a, (10, 4)) != structure_digest(a, (15, 6))
    # a user's model enters by its content: one body 1 g heavier is another structure
    from gaitforge.models import five_link

    m = five_link()
    heavier = dataclasses.replace(m, bodies=(dataclasses.replace(m.bodies[0], mass=m.bodies[0].mass + 1e-3),
                                             *m.bodies[1:]))
    assert structure_digest(GaitProblem(model=m), (10, 4)) != structure_digest(GaitProblem(model=heavier), (10, 4))


def test_start_table_keeps_one_gait_per_speed_and_finds_the_nearest():
    t = StartTable.empty(3).with_gait(20.0, 2.0, np.ones(3)).with_gait(10.0, 1.0, np.zeros(3))
    t = t.with_gait(20.0, 3.0, 2 * np.ones(3))
    assert t.speeds.tolist() == [10.0, 20.0] and t.costs.tolist() == [1.0, 3.0]
    assert [v for v, _ in t.nearest(17.0, 4.0)] == [20.0] and t.nearest(15.0, 4.0) == []
    assert [v for v, _ in t.nearest(14.0, 6.0)] == [10.0, 20.0]   # one below, one above, nearest first
    assert [v for v, _ in t.nearest(10.0, 1.0)] == [10.0]
    assert StartTable.load(t.dump()).w.tolist() == t.w.tolist()
    with pytest.raises(ValueError):
        StartTable.load(StartTable(np.zeros(2), np.zeros(1), np.zeros((2, 3))).dump())


def test_a_stored_start_is_no_dearer_than_the_search(tmp_path, cache12):
    """At 14 m/min a start stored at 12 replaces the search (two starts, the impulse branch)
    and reaches the search's own optimum (to the solver's tolerance)."""
    cache, sol12 = cache12
    lib = GaitLibrary(Cache(tmp_path), shipped=False)
    lib.add_start(sol12)
    pr = GaitProblem(speed=14.0)
    stored = library_start(pr, lib, cache=cache)
    searched = search_gait(pr, cache=cache)
    assert stored is not None and stored.start == "stored start" and searched.success
    assert stored.cost_per_m <= searched.cost_per_m * (1 + 1e-6)
    assert library_start(GaitProblem(speed=30.0), lib, cache=cache) is None  # beyond the radius


def test_the_shipped_table_fits_the_transcription_and_holds_its_optima(tmp_path, cache12):
    """The shipped stored starts (the speed sweep's coarse-mesh optima) are for today's NLP:
    a transcription change that alters the layout must regenerate them (`make starts`). A
    stored gait re-solved at its own speed returns its own cost."""
    cache, sol12 = cache12
    pr = GaitProblem()
    table = shipped_starts(structure_digest(pr, pr.nodes))
    assert table is not None and len(table.speeds) >= 10
    assert table.w.shape[1] == len(sol12.w)
    i = len(table.speeds) // 2
    at = GaitProblem(speed=float(table.speeds[i]))
    again = library_start(at, GaitLibrary(Cache(tmp_path)), cache=cache)
    assert again is not None and again.cost_per_m == pytest.approx(table.costs[i], rel=1e-6)


def test_the_coarse_gait_is_verified_when_it_is_the_result(tmp_path):
    """The stored-start solve skips its verification when the mesh check follows (the result is
    then the finer mesh's, verified there); without refinement the coarse gait is the result and
    carries its re-simulation error, the same as a verification of it afterwards."""
    import dataclasses

    from gaitforge.walking.continuation import solve_gait
    from gaitforge.walking.gait import SolverCache, nlp_for

    cache = SolverCache()
    pr = GaitProblem(speed=31.0)
    coarse = solve_gait(pr, mesh_tol=None, cache=cache, library=GaitLibrary(Cache(tmp_path)))
    assert coarse.start == "stored start" and coarse.nodes == pr.nodes and np.isfinite(coarse.resim_error)
    unverified = dataclasses.replace(coarse, resim_error=float("inf"))
    assert nlp_for(pr, pr.nodes, cache=cache).verify(unverified).resim_error == coarse.resim_error
