"""The re-simulation check by two integrators, and memoised dynamics against fresh ones.

The walk's verification integrates every collocation interval with CVODES' Adams method
(``casadi.integrator``), so that a walk never imports SciPy's integrators; SciPy's DOP853
(``solve_ivp``) is the oracle. Both run at rtol = atol = 1e-10 and the errors they measure are
of order 1e-3 to 1e-2 (the collocation's own error), so they must agree to far better than the
errors themselves: 1e-8 absolute (each integrator's global error on states of order 10, about
1e-9 observed), i.e. 1e-5 of the smallest interval error measured here.
"""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from gaitforge.walking.continuation import multistart
from gaitforge.walking.formulation_full import FullFormulation
from gaitforge.walking.gait import SolverCache, WalkingNLP
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.verify import reintegrate_intervals, resimulate

NODES = (8, 3)


@pytest.fixture(scope="module")
def solved():
    cache = SolverCache()
    pr = GaitProblem(speed=20.0, ankle=True, nodes=NODES)
    sol = multistart(pr, max_starts=1, verify=False, cache=cache)
    assert sol.success
    return cache.nlp(pr), sol


def test_adams_and_dop853_give_the_same_interval_errors(solved):
    nlp, sol = solved
    p, xs, us = nlp.tr.unpack(sol.w)
    times = [ph.t - ph.t[0] for ph in sol.phases]
    fns = nlp.form.numeric_rhs(p, sol.static)
    for f, t, x, u in zip(fns, times, xs, us):
        adams = reintegrate_intervals(f, t, x, u, method="adams")
        dop = reintegrate_intervals(f, t, x, u, method="scipy")
        assert adams.max() > 1e-5  # a real error to compare, not two zeros
        np.testing.assert_allclose(adams, dop, rtol=0, atol=1e-8)
    # the NLP's own integrators (p and s as parameters, built once) give the same report
    ours = nlp.resimulate(p, sol.static, times, xs, us)
    oracle = resimulate(fns, times, xs, us, method="scipy")
    np.testing.assert_allclose(ours.per_phase, oracle.per_phase, rtol=0, atol=1e-8)
    assert (ours.worst_phase, ours.worst_interval) == (oracle.worst_phase, oracle.worst_interval)
    assert nlp.verify(dataclasses.replace(sol, resim_error=float("inf"))).resim_error == ours.max_error


def test_adams_route_on_the_exact_double_integrator_and_bad_method():
    t = np.linspace(0, 1, 5)
    x = np.column_stack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2])
    u = (6 - 12 * t)[:, None]
    import casadi as ca

    xs, us = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    f = lambda x, u: np.array([x[1], u[0]])  # noqa: E731
    f.casadi = ca.Function("f", [xs, us], [ca.vertcat(xs[1], us[0])])
    assert reintegrate_intervals(f, t, x, u).max() < 1e-9
    x_bad = x.copy()
    x_bad[2, 0] += 1e-3  # a knot off the true solution shows up in the intervals around it
    err = reintegrate_intervals(f, t, x_bad, u)
    assert err[1] == pytest.approx(1e-3, rel=1e-6) and err[2] > 1e-4
    with pytest.raises(ValueError, match="unknown re-integration method"):
        reintegrate_intervals(f, t, x, u, method="rk4")


def test_memoised_dynamics_build_the_same_nlp_as_fresh_ones(solved):
    nlp, sol = solved
    cache = SolverCache()
    a = cache.nlp(sol.problem)
    b = cache.nlp(sol.problem, nodes=(9, 4))  # another mesh: the dynamics Functions are re-used
    assert cache.functions.hits >= 1 and b is not a
    fresh = WalkingNLP(sol.problem, NODES)  # no cache: everything built afresh
    assert isinstance(fresh.form, FullFormulation) and fresh.form.memo is None
    s = np.asarray(sol.static)
    for other in (a, fresh):
        np.testing.assert_allclose(other.tr.cost(sol.w, s), nlp.tr.cost(sol.w, s), rtol=1e-12)
    ra = a.solve(sol.problem, w0=sol.w, verify=True)
    rf = fresh.solve(sol.problem, w0=sol.w, verify=True)
    assert ra.cost_per_m == pytest.approx(rf.cost_per_m, rel=1e-10)
    assert ra.resim_error == pytest.approx(rf.resim_error, rel=1e-9)


def test_a_walk_does_not_import_scipys_integrators(tmp_path):
    code = ("import sys; from gaitforge.cli import main; rc = main(['walk', '--speed', '12', '--json', "
            "'--nodes', '6', '--no-mesh-refine', '--no-cache']); "
            "print('scipy.integrate' in sys.modules, rc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False 0"
