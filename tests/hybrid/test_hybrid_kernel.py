"""The hybrid simulation kernel against independent routes: a hand-written compass gait
(Lagrange's equations and angular-momentum impact), energy conservation, events."""

import math

import compass_closed_form as cf
import numpy as np
import pytest

from gaitforge.errors import InputError
from gaitforge.hybrid import Ground, SimulationOptions, simulate_phase, simulate_step
from gaitforge.hybrid.passive import REFERENCE_GAITS
from gaitforge.hybrid.section import SectionChart, StrideMap
from gaitforge.hybrid.walkers import goswami_compass, simplest_walker, walker_sequence
from gaitforge.multibody import kinetic_energy, potential_energy

GAMMA = math.radians(3.0)
X_REF = np.array(REFERENCE_GAITS["goswami_compass"][1])


def compass_stride(gamma=GAMMA, model=None):
    chart = SectionChart(model or goswami_compass(), "foot1", (("phi", 0.0),))
    return StrideMap(chart, walker_sequence(), Ground(-gamma))


def test_ground_geometry_and_validation():
    g = Ground(slope=-0.1)
    assert g.clearance((1.0, -math.tan(0.1))) == pytest.approx(0.0, abs=1e-15)
    assert g.clearance((0.0, 1.0)) == pytest.approx(math.cos(0.1))
    assert Ground(0.0, steps=((0.5, 0.02),)).height(0.6) == pytest.approx(0.02)
    with pytest.raises(InputError):
        Ground(slope=2.0)


@pytest.mark.parametrize("x", [X_REF, X_REF + np.array([0.01, -0.005, 0.02, -0.03])])
def test_compass_stride_matches_closed_form(x):
    """Multibody kernel (recursive dynamics, Contact and Collision Algorithms, located events)
    vs the hand-written compass gait: the same next state and step time to 1e-8."""
    stride = compass_stride()
    res = stride.step(x)
    x_cf, t_cf = cf.stride(x, GAMMA)
    assert res.ok
    np.testing.assert_allclose(stride.coordinates_after(res), x_cf, atol=1e-8)
    assert res.step_time == pytest.approx(t_cf, abs=1e-8)


def test_passive_swing_conserves_energy():
    """No torque, no impact inside a phase: kinetic + potential energy is constant."""
    stride = compass_stride()
    q, v = stride.chart.state(X_REF)
    m = stride.chart.model
    ph = simulate_phase(m, q, v, ("foot1",), None, Ground(-GAMMA), touchdown=("foot2",))
    assert ph.status == "ok" and ph.event == "touchdown"
    E = [kinetic_energy(m, qk, vk) + potential_energy(m, qk) for qk, vk in zip(ph.q, ph.v)]
    assert np.ptp(E) < 1e-8 * abs(E[0])


def test_impact_loses_energy_and_releases_the_trailing_foot():
    stride = compass_stride()
    res = stride.step(X_REF)
    m = stride.chart.model
    (qm, vm), (qp, vp) = res.pre_impact[0], res.post_impact[0]
    assert kinetic_energy(m, qp, vp) < kinetic_energy(m, qm, vm)
    from gaitforge.hybrid.simulate import released_normal_velocity
    assert released_normal_velocity(m, qp, vp, ("foot1",), Ground(-GAMMA))[0] > 0


def test_step_shift_and_swap():
    """After the swap the new stance foot stands where the old one stood; the step vector
    runs along the slope."""
    res = compass_stride().step(X_REF)
    assert res.step[1] == pytest.approx(-math.tan(GAMMA) * res.step[0], abs=1e-12)
    from gaitforge.multibody import contact_points
    p = contact_points(goswami_compass(), res.q_next)
    np.testing.assert_allclose(p[0], [0.0, 0.0], atol=1e-12)


def test_fall_is_reported_with_time_and_body():
    """An unpowered five-link biped collapses: a knee (a body origin) reaches the ground."""
    from gaitforge.contact_sequence import paper_sequence
    from gaitforge.models import five_link
    m = five_link()
    q, v = SectionChart(m, "foot1").state(np.array([0.1, 0.3, -0.4, -0.1, -0.2, 0, 0, 0, 0, 0]))
    res = simulate_step(m, q, v, paper_sequence(coordinates=(("h1", "h2"), ("k1", "k2"))))
    assert res.status == "fell" and "fell at t =" in res.reason and "shank" in res.reason


def test_unscheduled_liftoff_is_reported():
    """A compass falling forward without stepping: the stance foot's normal force reaches
    zero (as for an inverted pendulum, before the hip could reach the ground)."""
    stride, x = compass_stride(), np.array([0.2 - GAMMA, -0.2 - GAMMA, -1.1, -0.4])
    for _ in range(5):
        res = stride.step(x)
        if not res.ok:
            break
        x = stride.coordinates_after(res)
    assert res.status == "lifted off" and "foot1 lifted off unexpectedly at t =" in res.reason


def test_friction_limit_is_watched():
    res = simulate_step(goswami_compass(), *compass_stride().chart.state(X_REF), walker_sequence(),
                        ground=Ground(-GAMMA), options=SimulationOptions(mu=0.05))
    assert res.status == "slipped" and "friction" in res.reason


def test_leg_inertia_regularisation_does_not_matter():
    """Point masses get 1e-9 m l^2 of inertia. Its effect on a step is linear in it: 1e-8
    moves the next state by about 1.4e-9, 1e-10 by a tenth of 1e-9's; so the default's own
    contribution is about 1.5e-10, below the 1e-8 of the published fixed point."""
    x = np.array(REFERENCE_GAITS["simplest_walker"][1])

    def step(eps):
        chart = SectionChart(simplest_walker(leg_inertia=eps), "foot1", (("phi", 0.0),))
        return StrideMap(chart, walker_sequence(), Ground(-0.009))(x)
    base, more, less = step(1e-9), step(1e-8), step(1e-10)
    assert np.max(np.abs(more - base)) < 2e-9
    assert np.max(np.abs(less - base)) < 3e-10
    # docs/passive_walking.md quotes the move and the default's own contribution (linear in eps)
    from doc_numbers import DocPage, check

    moved, own = DocPage("passive_walking.md").numbers(r"1e-8 moves the next state by ([\d.e-]+) — so the default "
                                                       r"contributes about ([\d.e-]+),")
    check(moved, np.max(np.abs(more - base)), "move of the next state for 1e-8")
    check(own, np.max(np.abs(more - base)) * 1e-9 / (1e-8 - 1e-9), "the default's contribution")


def test_hip_rotor_stays_at_rest():
    """The hip body's rotation is decoupled: phi and its rate stay zero through a step."""
    res = compass_stride().step(X_REF)
    assert max(np.max(np.abs(p.q[:, 0])) for p in res.phases) < 1e-12
    assert abs(res.v_next[0]) < 1e-12


def test_heel_strike_on_a_lower_step():
    """Ground with a height step: the swing foot strikes the lower level (later than on the
    plain slope), and the base is not shifted back (the ground is no longer invariant)."""
    plain = compass_stride().step(X_REF)
    x_step = 0.3                      # before the plain heel strike at 0.535 m
    ground = Ground(-GAMMA, steps=((x_step, -0.02),))
    res = simulate_step(goswami_compass(), *compass_stride().chart.state(X_REF), walker_sequence(),
                        ground=ground)
    assert res.ok and res.step_time > plain.step_time
    (q, _), = res.pre_impact
    from gaitforge.multibody import contact_points
    foot2 = contact_points(goswami_compass(), q)[1]
    assert foot2[0] > x_step and ground.clearance(foot2) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(contact_points(goswami_compass(), res.q_next)[0], foot2, atol=1e-12)
