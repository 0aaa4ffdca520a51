"""The general path's search (impulse branch) and its torque-rate objective."""

import sys
from pathlib import Path

import numpy as np
import pytest

from gaitforge.walking import general_gait as gg
from gaitforge.walking.biped import swap_map
from gaitforge.walking.continuation import overshoot_continuation
from gaitforge.walking.formulation_general import torque_rate_integral
from gaitforge.walking.problem import GaitProblem

sys.path.insert(0, str(Path(__file__).parent))
from test_general_formulation import compass_problem, five_link_problem  # noqa: E402


def test_five_link_impulse_branch_at_50_matches_the_five_link_search():
    """At 50 m/min the five-link code reaches the strong-impulse, long-step optimum by its
    overshoot continuation; the general path's impulse-branch start (impulse held at 12 N s,
    then freed) reaches the same optimum on the same (10, 4) mesh. Tolerance 0.2 %: the
    brief's bound; measured agreement is about 1e-6 (two transcriptions of one problem)."""
    old = overshoot_continuation(GaitProblem(speed=50.0, nodes=(10, 4)))
    new = gg.impulse_branch(five_link_problem(50.0), *gg.impulse_start(five_link_problem(50.0)))
    assert old.success and new.success
    assert old.impulse > 10.0 and new.impulse > 10.0  # the impulse branch, not the 1794 one
    assert new.objective == pytest.approx(old.cost_per_m, rel=2e-3)
    assert new.step_length == pytest.approx(old.step_length, rel=2e-3)
    # coarse (10, 4) mesh: 0.08 and 2e-5 (contact drift) measured
    assert new.resim_error < 0.2 and new.max_violation < 1e-4


@pytest.mark.slow
def test_five_link_at_50_solve_general_gait_matches_after_refinement():
    """The whole search with mesh refinement (the CLI's default) against the five-link path's;
    slow: the fast test above covers the branch, this one the default path end to end."""
    from gaitforge.walking.continuation import solve_gait

    old = solve_gait(GaitProblem(speed=50.0))
    new = gg.solve_general_gait(five_link_problem(50.0))
    assert new.mesh_converged and old.mesh_converged
    assert new.objective == pytest.approx(old.cost_per_m, rel=2e-3)


def test_torque_rate_integral_of_a_ramp():
    """u = a t on [0, T] (exact for the piecewise-linear knot control): a^2 T per component."""
    a, T = np.array([3.0, -2.0]), 0.7
    t = np.linspace(0, T, 6)
    assert torque_rate_integral([[a * ti for ti in t]], [T]) == pytest.approx(a @ a * T, rel=1e-12)
    # two phases: the sum of the parts
    assert torque_rate_integral([[a * ti for ti in t], [a * ti for ti in t]], [T, T]) == pytest.approx(2 * a @ a * T)


def test_torque_rate_optimum_is_smoother_and_costs_more_energy():
    """The compass gait at 30 m/min: the torque-rate optimum has the smaller integral of
    udot^2, the energy optimum the smaller integral of u^2 (each optimises its own), and the
    torque-rate gait's torque continues through the cycle's close (hip torque flips sign under
    the compass gait's swap (phi, h) -> (phi + h, -h))."""
    pr = compass_problem()
    energy = gg.solve_general_gait(pr, mesh_tol=None)
    rate = gg.solve_general_gait(pr.with_(objective="torque-rate"), mesh_tol=None)
    assert energy.success and rate.success
    assert rate.integral_udot2 < 0.9 * energy.integral_udot2
    assert energy.integral_u2 < 0.9 * rate.integral_u2
    assert rate.objective == pytest.approx(rate.integral_udot2 / rate.step_length, rel=1e-6)
    ph = rate.phases[-1]
    m = pr.model
    q_end = ph.q[-1]
    assert np.asarray(swap_map(m, pr.sequence)(q_end, np.zeros(m.nq))[0]).ravel()[3] == pytest.approx(-q_end[3])
    assert rate.phases[0].u[0] == pytest.approx(-ph.u[-1], abs=1e-6)
    assert rate.summary()["integral_udot2"] == rate.integral_udot2


def test_torque_rate_five_link_torques_continue_between_phases():
    """Five-link, 12 m/min, (10, 4): torques continue from single to double support and, through
    the permutation h1 <-> h2, k1 <-> k2, into the next step."""
    pr = five_link_problem(12.0)
    nlp = gg.nlp_for(pr)
    energy = nlp.solve(pr, nlp.guess(pr, 0.124))
    rate = gg.nlp_for(pr.with_(objective="torque-rate")).solve(pr.with_(objective="torque-rate"), energy.w)
    assert rate.success
    ss, ds = rate.phases
    assert np.allclose(ss.u[-1], ds.u[0], atol=1e-6)
    assert np.allclose(ss.u[0], ds.u[-1][[2, 3, 0, 1]], atol=1e-6)
    assert rate.integral_udot2 < energy.integral_udot2 and energy.integral_u2 < rate.integral_u2


def test_on_the_coarsest_mesh_both_transcriptions_share_the_lower_optimum():
    """At 12 m/min without impulse on (6, 2) the five-link path finds 501.1 N^2 m s per metre
    and the general path's default IK guess 509.5 (docs/own_biped.md). Started from the
    five-link path's optimum, the general transcription stays there (to 1e-5: the two
    transcriptions have this optimum in common), and started from its own 509.5 the five-link
    one moves to it: 509.5 is a second, worse local optimum of the general (implicit)
    transcription on that mesh, not a different answer of the discretisation."""
    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.gait import nlp_for as five_link_nlp
    from gaitforge.walking.guess import interpolate_gait

    fp = GaitProblem(speed=12.0, liftoff=False, nodes=(6, 2))
    old = multistart(fp, max_starts=1)
    pr = five_link_problem(12.0, liftoff=False).with_(nodes=(6, 2))
    nlp = gg.nlp_for(pr)
    new = nlp.solve(pr, nlp.guess(pr, 0.124))
    assert old.success and new.success
    assert old.cost_per_m == pytest.approx(501.1, abs=0.05)
    assert new.objective == pytest.approx(509.5, abs=0.05)
    shared = nlp.solve(pr, nlp.from_knots([(p.t, p.q, p.v, p.u) for p in old.phases], old.step_length))
    assert shared.success and shared.objective == pytest.approx(old.cost_per_m, rel=1e-5)
    guess = interpolate_gait([(p.q, p.v, np.hstack([p.u, np.zeros((len(p.t), 2))])) for p in new.phases],
                             [p.t for p in new.phases], (6, 2))
    back = five_link_nlp(fp, (6, 2)).solve(fp, guess, (new.step_length, 0.0))
    assert back.success and back.cost_per_m == pytest.approx(old.cost_per_m, rel=1e-5)
