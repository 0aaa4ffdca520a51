"""The general walking formulation against the five-link one, the engine and known limits."""

import dataclasses
import math

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.contact_sequence import ContactSequence, Phase
from gaitforge.errors import InputError
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.models import five_link
from gaitforge.multibody.model import ModelBuilder
from gaitforge.walking.biped import JointLimits, check_swap, default_sequence, feet, swap_map
from gaitforge.walking.events import SWAP
from gaitforge.walking.formulation_general import GeneralProblem, _slope_bias
from gaitforge.walking.general_gait import nlp_for, solve_general_gait

FIVE_LIMITS = JointLimits({"phi": (-0.8, 0.8), "h1": (-1.6, 1.6), "h2": (-1.6, 1.6), "k1": (-2.5, 0.0),
                           "k2": (-2.5, 0.0)})


def five_link_problem(speed=12.0, **kw):
    m = five_link()
    return GeneralProblem(m, default_sequence(m), speed=speed, limits=FIVE_LIMITS, r_max=0.999, r_min=0.55,
                          nodes=(10, 4), **kw)


def compass_problem(**kw):
    d = resolve_multibody_model("src/gaitforge/examples/compass_gait.toml")
    return GeneralProblem(d.model, default_sequence(d.model), speed=30.0,
                          limits=JointLimits(d.bounds.range, d.bounds.torque), ground_clearance=False, **kw)


def test_swap_is_the_five_link_permutation():
    m = five_link()
    F = swap_map(m, default_sequence(m))
    q = np.random.default_rng(1).uniform(-0.5, 0.5, 7)
    qn, vn = (np.asarray(a).ravel() for a in F(q, 2 * q))
    assert np.allclose(qn, q[list(SWAP)], atol=1e-14) and np.allclose(vn, 2 * q[list(SWAP)], atol=1e-14)


def test_compass_swap_exchanges_leg_poses():
    """Leg 1 is the compass gait's base, so the swap is (phi, h) -> (phi + h, -h), not a permutation."""
    pr = compass_problem()
    m = pr.model
    F = swap_map(m, pr.sequence)
    q = np.array([0.3, 0.1, 0.9, -0.5])
    qn = np.asarray(F(q, np.zeros(4))[0]).ravel()
    assert np.allclose(qn, [0.3 - 0.5, 0.1, 0.9, 0.5])
    P, Pn = mb.body_poses(m, q), mb.body_poses(m, qn)
    assert np.allclose(Pn[0], P[2]) and np.allclose(Pn[2], P[0])
    check_swap(m, pr.sequence)


def test_feet_and_default_sequences():
    assert feet(five_link()) == (("foot1",), ("foot2",))
    assert default_sequence(five_link()).name == "paper"
    assert compass_problem().sequence.name == "instantaneous transfer"  # double support is rigid
    from gaitforge.models import seven_link

    assert default_sequence(seven_link()).name == "heel-toe"


def _one_leg():
    b = ModelBuilder("hopper")
    b.floating_base("body", mass=5.0, inertia=0.1)
    b.body("leg", "body", "revolute", ("h",), mass=1.0, com=(0, -0.3), inertia=0.01, actuated=True)
    b.contact("foot", "leg", (0.0, -0.6))
    return b.build()


def test_models_that_cannot_walk_are_refused_in_one_line():
    with pytest.raises(InputError, match="two legs"):
        GeneralProblem(_one_leg(), ContactSequence("s", (Phase("p", ("foot",), 1.0),)))
    m = five_link()
    passive = dataclasses.replace(m, bodies=tuple(dataclasses.replace(
        b, joint=dataclasses.replace(b.joint, actuated=False)) for b in m.bodies))
    with pytest.raises(InputError, match="no actuated joint"):
        GeneralProblem(passive, default_sequence(m))
    with pytest.raises(InputError, match="unknown coordinate"):
        GeneralProblem(m, default_sequence(m), limits=JointLimits({"ankle9": (-1, 1)}))


def test_slope_bias_is_the_gradient_of_the_tilted_potential():
    """h(q, 0) in the slope frame = dV/dq with V = m g (sin a x_com + cos a y_com), by
    central differences of the engine's centre of mass."""
    import casadi as ca

    m, a = five_link(), 0.07
    q = np.random.default_rng(2).uniform(-0.4, 0.4, 7)
    qs, vs = ca.SX.sym("q", 7), ca.SX.sym("v", 7)
    h = ca.Function("h", [qs, vs], [_slope_bias(m, qs, vs, a)])
    hq = np.asarray(h(q, np.zeros(7))).ravel()

    def V(x):
        c = mb.centre_of_mass(m, x)
        return m.total_mass * m.gravity * (math.sin(a) * c[0] + math.cos(a) * c[1])

    grad = np.array([(V(q + e) - V(q - e)) / 2e-6 for e in np.eye(7) * 1e-6])
    assert np.allclose(hq, grad, atol=1e-6)


def test_five_link_same_optimum_as_the_five_link_formulation():
    """At 12 m/min on the (10, 4) mesh the general transcription finds the optimum of the
    hand-written five-link one (walking/formulation_full.py) to 1e-4 relative."""
    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.problem import GaitProblem

    ref = multistart(GaitProblem(speed=12.0), (10, 4), stop_on_first=True)
    pr = five_link_problem()
    nlp = nlp_for(pr)
    sol = nlp.solve(pr, nlp.guess(pr, 0.125))
    assert sol.success
    assert sol.objective == pytest.approx(ref.cost_per_m, rel=1e-4)
    assert sol.step_length == pytest.approx(ref.step_length, rel=1e-3)
    # the reported integral of u^T u is the objective's own quadrature
    assert sol.integral_u2 + sol.impulse**2 == pytest.approx(sol.objective * sol.step_length, rel=1e-9)
    assert sol.resim_error < 1e-2 and sol.contact_drift < 1e-4


def test_compass_walks_level_and_downhill_cheaper():
    """The hip motor's least integral of u^2 falls towards zero as the slope approaches a
    passive-walking slope (about -0.02 rad at 30 m/min here)."""
    costs = {}
    for slope in (0.0, -0.01, -0.02):
        sol = solve_general_gait(compass_problem(slope=slope), mesh_tol=None)
        assert sol.success and sol.resim_error < 1e-3
        costs[slope] = sol.integral_u2
    assert costs[0.0] > 10 * costs[-0.01] > 10 * costs[-0.02]
    assert costs[-0.02] < 0.01 * costs[0.0]


def test_cost_of_transport_does_not_depend_on_the_smoothing():
    """The smoothed max(0, x) changes the optimal cost of transport by under 1 % between
    eps = 0.05 and 0.02 W (the default)."""
    a = solve_general_gait(compass_problem(objective="cot", cot_epsilon=0.05), mesh_tol=None)
    b = solve_general_gait(compass_problem(objective="cot", cot_epsilon=0.02), mesh_tol=None)
    assert a.success and b.success
    assert a.cost_of_transport == pytest.approx(b.cost_of_transport, rel=0.01)
    assert b.summary()["cost_of_transport"] == b.cost_of_transport


def test_a_foot_that_cannot_reach_the_ground_is_refused():
    m = five_link()
    short = dataclasses.replace(m, contacts=(m.contacts[0], dataclasses.replace(m.contacts[1], body="thigh2",
                                                                                position=(0.0, -0.1))))
    with pytest.raises(InputError, match="cannot reach the ground"):
        GeneralProblem(short, default_sequence(m), limits=FIVE_LIMITS)


def test_five_link_ankle_case_matches_the_five_link_formulation():
    """The liftoff+ankle case at 20 m/min: point-foot moments on the held shanks (Hardt et al.,
    section 3.1) give the hand-written formulation's optimum on the (10, 4) mesh. Both
    multistarts start with and without an impulse: the default step without one reaches, on
    both paths, a second optimum 0.05 % dearer (507.77 against 507.51)."""
    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.general_gait import multistart_general, starts_for
    from gaitforge.walking.problem import GaitProblem

    ref = multistart(GaitProblem(speed=20.0, ankle=True), (10, 4))
    pr = five_link_problem(20.0, foot_torque=True, ankle_torque=100.0)
    sol = multistart_general(pr, starts=starts_for(pr)[:2])
    assert sol.success and ref.success
    assert sol.objective == pytest.approx(ref.cost_per_m, rel=1e-4)


def test_full_stride_gait_equals_two_symmetric_steps():
    """A full-stride sequence (four phases, no leg swap, closed on itself shifted by the stride)
    started from the symmetric optimum and its mirror image finds the same cost per metre: the
    swap-free closure and the swap closure describe the same periodic gait."""
    sym = five_link_problem()
    n1 = nlp_for(sym)
    s = n1.solve(sym, n1.guess(sym, 0.125))
    stride = ContactSequence("stride", (
        Phase("single 1", ("foot1",), 0.425), Phase("double 12", ("foot1", "foot2"), 0.075, impulse=True),
        Phase("single 2", ("foot2",), 0.425), Phase("double 21", ("foot2", "foot1"), 0.075, impulse=True)))
    fp = sym.with_(sequence=stride, nodes=(10, 4, 10, 4))
    n2 = nlp_for(fp)
    F, D = swap_map(sym.model, sym.sequence), s.step_length
    xs = [np.hstack([ph.q, ph.v]) for ph in s.phases]
    us = [ph.u for ph in s.phases]
    for ph in s.phases:
        qv = [tuple(np.asarray(a).ravel() for a in F(q, v)) for q, v in zip(ph.q, ph.v)]
        q2 = np.array([a for a, _ in qv])
        q2[:, 1] += D
        xs.append(np.hstack([q2, np.array([b for _, b in qv])]))
        us.append(ph.u[:, [2, 3, 0, 1]])
    L = n2.form.layout
    p = np.zeros(L.n)
    p[0], p[1] = 2 * D, s.impulse
    for i in (1, 2, 3):
        p[L.anchors[i]["foot2"]] = D
    p[L.anchors[3]["foot1"]] = 2 * D
    f = n2.solve(fp, n2.pack_knots(p, xs, us, fp.speed_si))
    assert f.success
    assert f.objective == pytest.approx(s.objective, rel=1e-6)
    assert f.step_length == pytest.approx(2 * s.step_length, rel=1e-5)


def test_clearance_rows_are_the_free_points_heights():
    """The swing clearance rows (one Function of the kinematics called per interior knot) are
    the heights of every contact point the phase does not hold, knot by knot, as the engine's
    numeric forward kinematics gives them (the independent route)."""
    import types

    import casadi as ca

    from gaitforge.walking.formulation_general import GeneralFormulation
    from gaitforge.walking.from_model import problem_from_description

    pr = problem_from_description(resolve_multibody_model("src/gaitforge/examples/seven_link.toml"), {}, speed=20.0)
    form = GeneralFormulation(pr)
    m, nq = pr.model, pr.model.nq
    knots = [ca.SX.sym(f"x{k}", 2 * nq) for k in range(6)]
    for i, phase in enumerate(form.seq.phases):
        free = [k for k, c in enumerate(m.contact_names) if c not in phase.contacts]
        rows = form._clearance(i, types.SimpleNamespace(x=knots))
        if not free:
            assert rows == []
            continue
        (bnd,) = rows
        assert bnd.expr.numel() == len(bnd.lb) == 4 * len(free)
        values = np.random.default_rng(i).uniform(-0.6, 0.6, (6, 2 * nq))
        got = np.asarray(ca.Function("rows", knots, [bnd.expr])(*values)).ravel()
        want = [mb.contact_points(m, x[:nq])[k, 1] for x in values[1:-1] for k in free]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
