"""The options that target the five-link optima's margins on a lower floor and a lighter plant
(docs/closed_loop.md, "What does not work yet"): the double-support prefix of the virtual
constraints, the C² landing extension and the stance-load guard. Each test checks the mechanism
against an independent route and fails without the option."""

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import bezier
from gaitforge.control import design as ds
from gaitforge.control.law import plant_function
from gaitforge.control.loop import ClosedLoop


def test_the_double_support_prefix_follows_the_planned_double_support(ref50, model):
    # before s = 0 the prefixed constraint passes through the optimum's double-support postures
    # seen from the front foot (legs swapped: an independent reconstruction from the knots); the
    # default curve (linear continuation) misses them by more than a tenth of a radian
    from gaitforge.contact_sequence import paper_sequence, swap_permutation

    perm = list(swap_permutation(model.joint_names, paper_sequence()))
    front = np.asarray(mb.contact_points(model, ref50.double.q[0]), float)[1]
    idx = [model.coordinate_index(a) for a in model.actuated_names]
    plain = ds.design_controller(ref50, model)
    pre = ds.design_controller(ref50, model, double_prefix=True)
    worst = {"plain": 0.0, "prefix": 0.0}
    for q in ref50.double.q[:-1]:
        qs = q[perm]
        s = (qs[1] - front[0] - pre.theta_plus) / (pre.theta_minus - pre.theta_plus)
        assert s < 0
        for name, d in (("plain", plain), ("prefix", pre)):
            err = np.max(np.abs(bezier.curve("composite", d.alpha_single, s) - qs[idx]))
            worst[name] = max(worst[name], float(err))
    assert worst["prefix"] < 1e-9
    assert worst["plain"] > 0.1
    # from s = 0 on the curves are the same
    for s in np.linspace(0.0, 1.0, 11):
        assert np.allclose(
            bezier.curve("composite", plain.alpha_single, s), bezier.curve("composite", pre.alpha_single, s)
        )


def _second_derivative(alpha, s, h=1e-5):
    c = lambda x: bezier.curve("composite", alpha, x)  # noqa: E731
    return (c(s + h) - 2 * c(s) + c(s - h)) / h**2


def test_the_landing_fade_makes_the_landing_extension_c2(ref50, model):
    # the constraint's second derivative just past the planned touchdown equals the one just
    # before it (finite differences of the curve, within the first knot interval) with
    # landing_fade; the default extension jumps there by more than 10 per unit s²
    jumps = {}
    for fade in (0.0, 2.0):
        d = ds.design_controller(ref50, model, landing_fade=fade)
        jumps[fade] = np.max(
            np.abs(_second_derivative(d.alpha_single, 1.0005) - _second_derivative(d.alpha_single, 0.9995))
        )
    assert jumps[0.0] > 10.0
    assert jumps[2.0] < 0.3 * jumps[0.0]


def test_the_load_guard_keeps_the_stance_foot_loaded(ref50, model):
    # the heel-strike state of the optimum with only the front foot held (what the plant does
    # when the rear foot leaves at the impact), legs swapped: the exact law pulls on the new
    # stance foot; with the load guard the plant's own normal force (an independent route: the
    # plant's constrained dynamics under the law's torque) is at the guard's floor, and on the
    # orbit (the start of single support) the guard changes nothing
    q, v = ref50.single.q[-1], ref50.single.v[-1]
    v = np.asarray(mb.impact_map(model, q, v, ["foot2"])[0], float).ravel()
    loop = ClosedLoop(ds.design_controller(ref50, model), model)
    q, v = loop.swap(q, v)
    anchor = np.asarray(mb.contact_points(model, q), float)[0]
    plant = plant_function(model, ("foot1",))
    plain = loop.single(q, v, anchor, loop.correction_at(q, v, anchor))
    assert plain.f[1] < 0
    guarded_loop = ClosedLoop(ds.design_controller(ref50, model, load_guard=50.0), model)
    out = guarded_loop.single(q, v, anchor, guarded_loop.correction_at(q, v, anchor))
    assert not out.saturated
    f = np.asarray(plant(q, v, out.u, anchor)[1]).ravel()
    assert f[1] == pytest.approx(50.0, abs=1e-6)
    q0, v0 = ref50.single.q[0], ref50.single.v[0]
    a, b = loop.single(q0, v0, np.zeros(2)), guarded_loop.single(q0, v0, np.zeros(2))
    assert np.allclose(a.u, b.u, atol=1e-9)
