"""The controller built from an optimum: the fit, the laws against the multibody engine."""

import json

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import design as ds
from gaitforge.control import export, reference
from gaitforge.control.law import friction_shift
from gaitforge.control.loop import ClosedLoop
from gaitforge.errors import InputError


def test_reference_cost_reproduces_the_saved_cost(ref50, ref12):
    # an independent route to eq. (4)-(5): the closed-form integral of the linear controls
    for r in (ref50, ref12):
        assert (r.integral_u2 + r.impulse**2) / r.step_length == pytest.approx(r.cost_per_m, rel=1e-9)


@pytest.mark.parametrize("phase_variable", ds.PHASE_VARIABLES)
def test_composite_constraints_pass_through_every_knot(ref50, model, phase_variable):
    d = ds.design_controller(ref50, model, phase_variable=phase_variable)
    assert ds.fit_error(d, ref50, model) < 1e-12 if phase_variable == "hip_x" else True
    loop = ClosedLoop(d, model)
    for q, v in zip(ref50.single.q, ref50.single.v):
        out = loop.single(q, v, np.zeros(2))
        assert np.max(np.abs(out.y)) < 1e-9
        assert np.max(np.abs(out.ydot)) < 1e-9  # the knot velocities lie on the constraint surface


def test_quintic_constraints_give_the_optimum_torques_at_every_knot(ref12, model):
    # the quintic curves carry the second derivatives of the model's dynamics under the
    # optimum's torques, so the exact law's torque at each knot is the optimum's: an
    # independent route through the contact dynamics (mb.constrained_dynamics) to the same u
    loop = ClosedLoop(ds.design_controller(ref12, model, representation="quintic"), model)
    for q, v, u in zip(ref12.single.q, ref12.single.v, ref12.single.u):
        out = loop.single(q, v, np.zeros(2))
        assert np.max(np.abs(out.y)) < 1e-9
        assert np.allclose(out.u, u[:4], atol=0.05)  # Baumgarte term on the knots' 1e-6 m drift
    qdd, _ = mb.constrained_dynamics(model, ref12.single.q[4], ref12.single.v[4], ref12.single.u[4, :4], ["foot1"])
    acc = ds.knot_accelerations(model, ref12.single.q[4:5], ref12.single.v[4:5], ref12.single.u[4:5])[0]
    assert np.allclose(acc, np.asarray(qdd, float).ravel(), atol=1e-8)


def test_landing_extension_is_c1_and_keeps_the_swing_foot_going_down(ref50, model):
    # past the planned touchdown the constraint is C¹ with the optimum at s = 1, and on the
    # posture it prescribes (the stance foot held, the phase advancing) the swing foot keeps
    # going down: reconstructed here independently by solving the stance foot's closure for
    # the torso angle and hip height at s = 1.1 (least squares on the contact points)
    from scipy.optimize import least_squares

    from gaitforge.control import bezier

    d = ds.design_controller(ref50, model)
    c = lambda s: bezier.curve(d.representation, d.alpha_single, s)  # noqa: E731
    h = 1e-6
    assert np.allclose((c(1.0) - c(1 - h)) / h, (c(1 + h) - c(1.0)) / h, atol=1e-3)
    q_end = ref50.single.q[-1]
    y_end = float(np.asarray(mb.contact_points(model, q_end), float)[1, 1])

    def foot2_height(s):
        q = q_end.copy()
        q[3:7] = c(s)
        q[1] = d.theta_plus + s * (d.theta_minus - d.theta_plus)  # hip_x: the phase variable

        def stance(z):
            q[[0, 2]] = z
            return np.asarray(mb.contact_points(model, q), float)[0]

        least_squares(stance, q_end[[0, 2]], xtol=1e-14, ftol=1e-14)
        return float(np.asarray(mb.contact_points(model, q), float)[1, 1])

    # the foot's height per unit s: the optimum's touchdown rate, then 0.05 m per unit s more
    # downward ramped in over 0.2 (landing_rate), integrated: Δ²·0.05/0.4 below the touchdown
    sdot = ref50.single.v[-1, 1] / (d.theta_minus - d.theta_plus)
    rate = float((np.asarray(mb.contact_jacobian(model, q_end, ["foot2"]), float) @ ref50.single.v[-1])[1]) / sdot
    for delta in (0.025, 0.05, 0.1):
        expected = y_end + rate * delta - 0.05 * delta**2 / (2 * ds.LANDING_RAMP)
        assert foot2_height(1 + delta) == pytest.approx(expected, abs=2e-5)
    assert foot2_height(1.1) < y_end - 1e-3
    d = ds.design_controller(ref50, model, landing_descent=0.0)  # every joint continued linearly
    assert foot2_height(1.1) > y_end + 0.01  # the plain continuation lifts the foot by centimetres


def test_polynomial_fit_error_is_reported(ref50, model):
    d = ds.design_controller(ref50, model, representation="bezier", degree=8)
    assert 1e-3 < ds.fit_error(d, ref50, model) < 0.2


def test_single_support_law_matches_the_contact_algorithm(ref50, model, loop50):
    q = ref50.single.q[5]
    v = mb.impact_map(model, q, ref50.single.v[5], ["foot1"])[0]  # foot exactly at rest
    out = loop50.single(q, v, mb.contact_points(model, q)[0])  # and exactly at its anchor
    qdd, f = mb.constrained_dynamics(model, q, v, out.u, ["foot1"])
    assert np.allclose(out.qdd, qdd, atol=1e-8)
    assert np.allclose(out.f, f, atol=1e-7)


def test_feedforward_law_returns_the_optimum_on_the_orbit(ref50, model):
    loop = ClosedLoop(ds.design_controller(ref50, model, linearisation="feedforward"), model)
    for q, v, u in zip(ref50.single.q, ref50.single.v, ref50.single.u):
        assert np.allclose(loop.single(q, v, np.zeros(2)).u, u[:4], atol=1e-8)


def test_exact_law_imposes_the_pd_output_dynamics(ref50, model, loop50):
    # ÿ = -kp y - kd ẏ, checked by differentiating y along the plant's own accelerations
    # (finite differences of the output map, an independent route from the law's AD)
    q = ref50.single.q[6] + np.r_[0.0, 0.0, 0.0, 0.004, -0.002, 0.003, 0.002]
    q[1:3] -= mb.contact_points(model, q)[0]
    v = mb.impact_map(model, q, ref50.single.v[6] + 0.01, ["foot1"])[0]
    out = loop50.single(q, v, np.zeros(2))
    assert not out.saturated
    h = 1e-6
    lambda qq: loop50.single(qq, v, np.zeros(2)).y  # noqa: E731
    yd = lambda qq, vv: loop50.single(qq, vv, np.zeros(2)).ydot  # noqa: E731
    ydd = (
        yd(q + h * v + 0.5 * h * h * out.qdd, v + h * out.qdd) - yd(q - h * v + 0.5 * h * h * out.qdd, v - h * out.qdd)
    ) / (2 * h)
    g = loop50.design.gains_single
    assert np.allclose(ydd, -np.array(g.kp) * out.y - np.array(g.kd) * out.ydot, atol=1e-3)


def test_double_support_distribution_keeps_the_base_accelerations(ref50, model, loop50):
    # the first double-support knot: the optimum's rear foot is on its 0.8 cone (ratio 0.800)
    q = ref50.double.q[0]
    v = mb.impact_map(model, q, ref50.double.v[0], ["foot1", "foot2"])[0]
    anchors = mb.contact_points(model, q).ravel()
    f_opt = ref50.double.forces[0]
    assert abs(f_opt[0]) / f_opt[1] == pytest.approx(0.8, abs=1e-3)
    out = loop50.double(0.0, q, v, anchors)
    qdd, f = mb.constrained_dynamics(model, q, v, out.u, ["foot1", "foot2"])
    assert np.allclose(out.qdd, qdd, atol=1e-7)
    # the base accelerations are the PD's, whatever the null-space shift
    base = np.r_[qdd[0], qdd[1], qdd[2]]
    free = np.r_[out.qdd[0], out.qdd[1], out.qdd[2]]
    assert np.allclose(base, free, atol=1e-7)
    mu = loop50.design.friction * loop50.friction_margin
    for i in (0, 2):
        assert abs(out.f[i]) <= mu * out.f[i + 1] + 1e-6


def test_friction_shift_is_the_closest_feasible_point():
    # one foot: f = (5 + z, 10): |5 + z| <= 0.2 * 10 -> z in [-7, -3]
    assert friction_shift(np.array([5.0, 10.0]), np.array([1.0, 0.0]), 0.2) == pytest.approx(-3.0)
    assert friction_shift(np.array([1.0, 10.0]), np.array([1.0, 0.0]), 0.2) == 0.0


def test_controller_json_round_trip_is_exact(ref50, model, loop50, tmp_path):
    d = loop50.design
    q0, v0 = ref50.single.q[0], ref50.single.v[0]
    text = json.dumps(export.controller_to_dict(d, q0, v0))
    d2, q1, v1 = export.controller_from_dict(json.loads(text))
    for name in ("alpha_single", "ff_single", "alpha_double", "ff_double"):
        assert np.array_equal(getattr(d, name), getattr(d2, name))
    assert (d2.gains_single, d2.gains_double, d2.torque_limit, d2.phase_variable, d2.planned) == (
        d.gains_single,
        d.gains_double,
        d.torque_limit,
        d.phase_variable,
        d.planned,
    )
    assert np.array_equal(q0, q1) and np.array_equal(v0, v1)


def test_time_table_round_trip(ref50, model, tmp_path):
    path = tmp_path / "g.csv"
    export.write_time_table(path, ref50, model, 200.0)
    back = export.read_time_table(path, model)
    rows = export.sample(ref50, model, 200.0)
    assert np.array_equal(back.single.q, rows[0][2]) and np.array_equal(back.double.u, rows[1][4])
    assert back.step_length == ref50.step_length and back.impulse == ref50.impulse
    assert path.read_text().splitlines()[6] == ",".join(export.columns(model))


def test_bad_inputs_are_input_errors(model, tmp_path):
    with pytest.raises(InputError):
        reference.from_dict({"phases": "nope"})
    with pytest.raises(InputError):
        export.controller_from_dict({"format": "something else"})
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(InputError):
        export.read_time_table(tmp_path / "x.csv", model)


def test_transient_correction_zeroes_the_start_error(loop50, ref50, model):
    # a perturbed start of single support: with the correction the outputs and their rates
    # vanish there (the PD has nothing to answer), and they are the plain ones after the blend
    q, v = ref50.single.q[0].copy(), ref50.single.v[0].copy()
    idx = [model.coordinate_index(n) for n in model.actuated_names]
    q[idx] += 0.02
    v[idx] -= 0.1
    corr = loop50.correction_at(q, v, np.zeros(2))
    out = loop50.single(q, v, np.zeros(2), corr)
    assert np.max(np.abs(out.y)) < 1e-12 and np.max(np.abs(out.ydot)) < 1e-10
    plain = loop50.single(q, v, np.zeros(2))
    assert np.max(np.abs(plain.y)) == pytest.approx(0.02, rel=1e-6)
    qm = ref50.single.q[len(ref50.single.q) - 1]  # s = 1, past the default blend width (0.9) from s0 = 0
    a = loop50.single(qm, ref50.single.v[-1], np.zeros(2), corr).y
    b = loop50.single(qm, ref50.single.v[-1], np.zeros(2)).y
    assert np.allclose(a, b, atol=1e-12)


def test_landing_shaping_keeps_the_orbit_and_adds_the_landing_speed(ref50, model):
    from gaitforge.control import bezier

    plain = ds.design_controller(ref50, model)
    shaped = ds.design_controller(ref50, model, landing_speed=0.1, landing_start=0.8)
    P0, P1 = plain.alpha_single, shaped.alpha_single
    knots = P0[0]
    early = knots[knots <= 0.8]
    for s in np.r_[early, 1.0]:
        assert np.allclose(bezier.curve("composite", P0, s), bezier.curve("composite", P1, s), atol=1e-12)
    # at s = 1 the joint velocities on the constraint give the swing foot 0.1 m/s more descent
    idx = [model.coordinate_index(n) for n in model.actuated_names]
    q, v = ref50.single.q[-1], ref50.single.v[-1].copy()
    sdot = v[model.q_index[0][1]] / (plain.theta_minus - plain.theta_plus)
    n = len(idx)
    end = int(np.argmin(np.abs(knots - 1.0)))  # the knot s = 1 (the landing extension follows)
    dv = (P1[1 + n :, end] - P0[1 + n :, end]) * sdot  # the slope at s = 1
    v2 = v.copy()
    v2[idx] += dv
    vy0 = mb.contact_velocities(model, q, v, ["foot2"])[1]
    vy1 = mb.contact_velocities(model, q, v2, ["foot2"])[1]
    assert float(vy1 - vy0) == pytest.approx(-0.1, rel=1e-6)


def test_double_support_entry_starts_on_the_post_impact_state(ref50, model):
    # re-planned double support: the base error and its rate are zero just after heel strike,
    # and at the planned end the reference is the optimum's liftoff state moved with the front
    # foot (here landed 2 cm short)
    from gaitforge.control import bezier

    d = ds.design_controller(ref50, model, double_entry=True)
    loop = ClosedLoop(d, model)
    q = ref50.single.q[-1].copy()
    v = mb.impact_map(model, q, ref50.single.v[-1] + 0.05, ["foot1", "foot2"])[0]
    front = np.asarray(mb.contact_points(model, q), float)[1] - [0.02, 0.0]
    anchors = np.r_[0.0, 0.0, front]
    entry = loop.double_entry(q, v, anchors)
    out = loop.double(0.0, q, v, anchors, entry)
    assert np.max(np.abs(out.y)) < 1e-12 and np.max(np.abs(out.ydot)) < 1e-9
    qe = ref50.double.q[-1].copy()
    end = loop.double(1.0, qe, ref50.double.v[-1], anchors, entry)
    r1 = bezier.curve(d.representation, d.alpha_double, 1.0)
    shift = np.r_[0.0, front - [d.planned["step_length"], 0.0]]
    assert np.allclose(end.y, np.r_[qe[0], qe[1], qe[2]] - r1 - shift, atol=1e-9)


def test_cone_projection_keeps_the_foot_in_the_cone_and_is_the_law_inside(ref50, model):
    # a state whose exact-law torque would slip the stance foot on a 0.2 cone: the guarded law
    # puts the force on the cone's edge (the plant's own contact force, an independent route)
    q = ref50.single.q[2]
    v = mb.impact_map(model, q, ref50.single.v[2], ["foot1"])[0]
    anchor = mb.contact_points(model, q)[0]
    plain = ClosedLoop(ds.design_controller(ref50, model), model).single(q, v, anchor)
    mu = 0.5 * abs(plain.f[0]) / plain.f[1]
    guarded = ClosedLoop(ds.design_controller(ref50, model, cone_guard=mu), model).single(q, v, anchor)
    _, f = mb.constrained_dynamics(model, q, v, guarded.u, ["foot1"])
    f = np.asarray(f, float).ravel()
    assert abs(f[0]) == pytest.approx(mu * f[1], rel=1e-6)
    loose = ClosedLoop(ds.design_controller(ref50, model, cone_guard=10.0), model).single(q, v, anchor)
    assert np.allclose(loose.u, plain.u, atol=1e-12)
