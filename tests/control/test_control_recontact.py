"""The heel strike with unilateral contacts (control.recontact) and the return of a foot it
released (control.execution): checked against the momentum balance across the impact, the
complementarity conditions, and the nominal gaits, whose heel strikes it must leave alone."""

from pathlib import Path

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import design as ds
from gaitforge.control import reference
from gaitforge.control.execution import ExecutionOptions, execute, reference_start
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.recontact import heel_strike, normal_velocity
from gaitforge.hybrid.simulate import Ground

DATA = Path(__file__).parent / "data"

STEP_UP = 0.001
"""A floor 1 mm higher from a quarter step ahead of step 3's stance foot: the robust 12 m/min
optimum's swing foot lands on it early and the two-foot impact would pull the rear foot."""


@pytest.fixture(scope="module")
def step_up(model):
    ref = reference.load(DATA / "gait12_robust.json")
    loop = ClosedLoop(ds.design_controller(ref, model), model)
    q0, v0 = reference_start(ref)
    flat = execute(loop, q0, v0, steps=2, record=False)
    ground = Ground(steps=((float(flat.final_anchor[0] + 0.25 * ref.step_length), STEP_UP),))
    return loop, q0, v0, ground


def _early_touchdown(loop, q0, v0, ground, options=ExecutionOptions()):
    res = execute(loop, q0, v0, steps=3, ground=ground, options=options)
    last = [s for s in res.segments if s.step == 2 and s.phase == "single"][-1]
    return res, last.q[-1], last.v[-1]


def _momentum(model, q, v, point):
    """Linear momentum (from the centre of mass's velocity, central differences) and the
    angular momentum about ``point``."""
    h = 1e-7
    com = lambda x: np.asarray(mb.centre_of_mass(model, x), float).ravel()  # noqa: E731
    mass = sum(b.mass for b in model.bodies)
    p = mass * (com(q + h * v) - com(q - h * v)) / (2 * h)
    return p, float(np.asarray(mb.angular_momentum(model, q, v, point), float).ravel()[0])


def test_an_impact_that_would_pull_the_rear_foot_releases_it(model, step_up):
    loop, q0, v0, ground = step_up
    _, q, v = _early_touchdown(loop, q0, v0, ground)
    hit = heel_strike(model, q, v, 1.0)
    # the two-foot map pulls the rear foot hard; the applied impact does not
    assert hit.bilateral[1] < -5.0 and hit.held == ("foot2",)
    assert hit.impulses[1] == 0.0 and hit.impulses[3] > 0.0
    # complementarity: the released foot moves up, the held one is at rest
    assert normal_velocity(model, q, hit.v, 0) > 0.0
    J2 = np.asarray(mb.contact_jacobian(model, q, ["foot2"]), float)
    assert np.abs(J2 @ hit.v).max() < 1e-9
    # independent route: the momentum balance across the impact (gravity is finite, the
    # impact instantaneous): linear momentum changes by the applied impulses, the angular
    # momentum about the front foot, the only point the floor pushes, is conserved
    front = np.asarray(mb.contact_points(model, q), float)[1]
    p0, l0 = _momentum(model, q, v, front)
    p1, l1 = _momentum(model, q, hit.v, front)
    assert np.allclose(p1 - p0, hit.impulses[2:], atol=1e-6)
    assert l1 == pytest.approx(l0, abs=1e-7)


def test_the_nominal_heel_strikes_hold_both_feet(model, ref12, ref50):
    for ref in (ref12, ref50):
        loop = ClosedLoop(ds.design_controller(ref, model), model)
        res = execute(loop, *reference_start(ref), steps=1)
        last = [s for s in res.segments if s.phase == "single"][-1]
        q, v = last.q[-1], last.v[-1]
        hit = heel_strike(model, q, v, 1.0)
        v2, imp = (np.asarray(a, float).ravel() for a in mb.impact_map(model, q, v, ["foot1", "foot2"]))
        assert hit.held == ("foot1", "foot2") and np.array_equal(hit.v, v2) and np.array_equal(hit.impulses, imp)
        assert res.steps[0].impacts == 1 and not res.steps[0].early_liftoff


def test_the_released_foot_comes_back_down_before_double_support(model, step_up):
    loop, q0, v0, ground = step_up
    res, _, _ = _early_touchdown(loop, q0, v0, ground, ExecutionOptions(recontact=True))
    st = res.steps[2]
    # the rear foot, then the front foot the next impact would have pulled, came back down:
    # double support then ran its planned time from where both feet were held
    assert st.impacts >= 3 and not st.early_liftoff
    assert st.double_time > loop.design.double_support_time
    # without the return (the default), support passes to the front foot at the heel strike
    old, _, _ = _early_touchdown(loop, q0, v0, ground)
    assert old.steps[2].early_liftoff and old.steps[2].double_time == 0.0 and old.steps[2].impacts == 1
    assert old.steps[2].rear_impulse == pytest.approx(st.rear_impulse)


def test_with_the_return_the_robust_12_m_min_optimum_walks_the_1_mm_step_up(step_up):
    # the step after the bounced heel strike starts without the transient correction (with it,
    # that single support slipped within a tenth in s); the default falls in that single support
    loop, q0, v0, ground = step_up
    assert not execute(loop, q0, v0, steps=13, ground=ground, record=False,
                       options=ExecutionOptions(recontact=True)).fell
    assert execute(loop, q0, v0, steps=13, ground=ground, record=False).fell
