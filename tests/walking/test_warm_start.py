"""Primal-dual warm starts and the sweep's cross-seeding rule.

A warm start changes how IPOPT gets to an optimum, never which optimum the KKT conditions
define: each test checks that the warm route lands on the optimum the cold route finds (the
independent route) and that it is cheaper in iterations, the reason it exists.
"""

import dataclasses

import pytest

from gaitforge.errors import InputError
from gaitforge.walking.continuation import as_guess, multistart
from gaitforge.walking.gait import nlp_for
from gaitforge.walking.mesh import finer
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.sweep import seeds

NODES = (8, 3)


@pytest.fixture(scope="module")
def gait12():
    return multistart(GaitProblem(speed=12.0, liftoff=False, nodes=NODES), max_starts=1, verify=False)


def test_primal_dual_step_reaches_the_primal_optimum_in_fewer_iterations(gait12):
    # continuation step 12 -> 16 m/min: both starts must converge to the same KKT point
    # (cost to 1e-6: IPOPT's tol is 1e-8 on the scaled problem); the multipliers save
    # iterations (measured 7 vs 13 on this mesh)
    pr = GaitProblem(speed=16.0, liftoff=False, nodes=NODES)
    nlp = nlp_for(pr)
    primal = nlp.solve(pr, w0=gait12.w, verify=False)
    dual = nlp.solve(pr, warm=gait12, verify=False)
    assert primal.success and dual.success
    assert dual.cost_per_m == pytest.approx(primal.cost_per_m, rel=1e-6)
    assert dual.step_length == pytest.approx(primal.step_length, rel=1e-4)
    assert dual.iterations < primal.iterations
    assert dual.lam_g is not None and len(dual.lam_g) == nlp.tr.n_g


def test_multipliers_follow_the_objective_scale(gait12):
    # IPOPT minimises J / s[1]; a warm start from a solve with another scale must rescale the
    # multipliers: a solution restarted from itself converges at once either way
    pr = GaitProblem(speed=12.0, liftoff=False, nodes=NODES)
    nlp = nlp_for(pr)
    other = dataclasses.replace(gait12, static=gait12.static * [1.0, 3.0],
                                lam_g=gait12.lam_g * 3.0 ** -1, lam_x=gait12.lam_x * 3.0 ** -1)
    again = nlp.solve(pr, warm=other, verify=False)
    assert again.success and again.iterations <= 3
    assert again.cost_per_m == pytest.approx(gait12.cost_per_m, rel=1e-8)


def test_warm_start_from_another_transcription_is_refused(gait12):
    pr = GaitProblem(speed=12.0, liftoff=False, nodes=(10, 4))
    with pytest.raises(InputError, match="same transcription"):
        nlp_for(pr).solve(pr, warm=gait12)


def test_mesh_check_with_a_neighbours_multipliers_finds_the_same_fine_optimum(gait12):
    # the sweep's mesh check: primal from the interpolated coarse gait, dual from the previous
    # speed's fine-mesh solve; the fine optimum must be the one a primal-only solve finds
    # (measured 10 vs 14 iterations on the (12, 5) mesh)
    fine = finer(NODES, 1.5)
    pr12 = GaitProblem(speed=12.0, liftoff=False, nodes=fine)
    nlp = nlp_for(pr12)
    g, p = as_guess(gait12, fine)
    neighbour = nlp.solve(pr12, g, p, verify=False)
    coarse14 = multistart(GaitProblem(speed=14.0, liftoff=False, nodes=NODES), neighbours=(gait12,),
                          max_starts=1, verify=False, dual=True)
    pr14 = pr12.with_(speed=14.0)
    g, p = as_guess(coarse14, fine)
    plain = nlp.solve(pr14, g, p, verify=False)
    warm = nlp.solve(pr14, g, p, verify=False, warm=neighbour)
    assert plain.success and warm.success
    assert warm.cost_per_m == pytest.approx(plain.cost_per_m, rel=1e-6)
    assert warm.iterations < plain.iterations


class _G:
    """Just what :func:`seeds` reads of a gait."""

    def __init__(self, cost, impulse=0.0, success=True):
        self.cost_per_m, self.impulse, self.success = cost, impulse, success


@pytest.mark.parametrize("source_case, source, case, mine, expected", [
    # a restriction that is cheaper violates the bound: seed
    ((False, False), _G(100.0), (True, False), _G(110.0), True),
    ((False, False), _G(100.0), (False, True), _G(110.0), True),
    # a restriction that is dearer is no news
    ((False, False), _G(120.0), (True, False), _G(110.0), False),
    # ankle gaits are cheaper for having ankles: no bound on the cases without
    ((False, True), _G(90.0), (False, False), _G(110.0), False),
    ((True, True), _G(90.0), (True, False), _G(110.0), False),
    # ... unless on the impulse branch where this case is not: another branch, try it
    ((True, True), _G(130.0, impulse=12.0), (True, False), _G(110.0), True),
    ((True, True), _G(130.0, impulse=12.0), (True, False), _G(110.0, impulse=11.0), False),
    ((True, False), _G(130.0, impulse=12.0), (True, True), _G(110.0), True),
    # never a liftoff gait into an impulse-free case, never from itself or from a failure
    ((True, False), _G(50.0), (False, False), _G(110.0), False),
    ((True, False), _G(50.0), (True, False), _G(110.0), False),
    ((False, False), _G(50.0, success=False), (True, False), _G(110.0), False),
    # a case with no gait takes any seed it may use
    ((False, True), _G(90.0), (False, False), None, True),
])
def test_cross_seeding_rule(source_case, source, case, mine, expected):
    assert seeds(source_case, source, case, mine) is expected


def test_overshoot_continuation_reaches_the_impulse_branch_at_50_m_per_min():
    # `walk --speed 50` used to stop on the zero-impulse branch (1794 on this mesh) although the
    # sweep, coming down from 60 m/min, finds a gait with a strong liftoff push there. Going up
    # past the target and following the branch back must find that cheaper gait (measured 1514,
    # -16 %, p2 = 12.5 N s); 5 % separates it from the other branch. Both results are checked
    # the same way as every other gait (re-simulation, violation).
    from gaitforge.walking.continuation import continuation, overshoot_continuation

    pr = GaitProblem(speed=50.0, liftoff=True, nodes=(10, 4))
    plain = continuation(pr, steps=10)
    over = overshoot_continuation(pr)
    assert plain.success and over.success
    assert over.cost_per_m < 0.95 * plain.cost_per_m
    assert over.impulse > 5.0
    assert over.resim_error < 0.1 and over.max_violation < 1e-3
