"""Stored multipliers: the table keeps them, and the mesh check they dual-start finds the
fine-mesh optimum the primal start finds (the independent route), in fewer iterations."""

import dataclasses

import numpy as np
import pytest

from gaitforge.cache import Cache
from gaitforge.walking.continuation import library_start, refine_mesh
from gaitforge.walking.gait import SolverCache
from gaitforge.walking.library import GaitLibrary, StartTable


def test_a_table_keeps_multipliers_through_bytes_and_merges():
    w = np.arange(6.0).reshape(2, 3)
    t = StartTable(np.array([10.0, 20.0]), np.array([1.0, 2.0]), w, np.ones((2, 4)), np.zeros((2, 3)),
                   np.array([5.0, 6.0]))
    back = StartTable.load(t.dump())
    assert back.duals(1)[2] == 6.0 and np.array_equal(back.lam_g, t.lam_g)
    more = back.with_gait(15.0, 1.5, np.ones(3))   # a gait without multipliers: a row of NaN
    assert list(more.speeds) == [10.0, 15.0, 20.0] and more.duals(1) is None and more.duals(2)[2] == 6.0
    plain = StartTable(np.array([30.0]), np.array([3.0]), np.ones((1, 3)))
    merged = plain.merged(t)
    assert merged.duals(merged.index(20.0))[2] == 6.0 and merged.duals(merged.index(30.0)) is None
    assert t.index(20.004, tol=0.01) == 1 and t.index(20.004) is None
    with pytest.raises(ValueError, match="multipliers"):
        StartTable.load(dataclasses.replace(t, lam_x=np.zeros((1, 3))).dump())


@pytest.mark.parametrize("speed, liftoff, ankle", [(30.0, True, False), (40.0, False, True)])
def test_the_dual_started_mesh_check_finds_the_primal_ones_optimum(tmp_path, speed, liftoff, ankle):
    from gaitforge.walking.problem import GaitProblem

    pr = GaitProblem(speed=speed, liftoff=liftoff, ankle=ankle)
    lib = GaitLibrary(Cache(tmp_path, enabled=False))
    cache = SolverCache()
    coarse = library_start(pr, lib, cache=cache)
    primal = refine_mesh(pr, coarse, cache=cache)
    dual = refine_mesh(pr, coarse, cache=cache, library=lib)
    assert primal.mesh_converged and dual.mesh_converged and dual.nodes == primal.nodes
    assert dual.cost_per_m == pytest.approx(primal.cost_per_m, rel=1e-7)
    assert dual.iterations < primal.iterations
