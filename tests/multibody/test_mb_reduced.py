"""The Reduced Dynamics Algorithm (Appendix 2–3) and the two-link inverse kinematics (eq. 14–16)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from conftest import MODEL_FACTORIES
from gaitforge import multibody as mb
from gaitforge.errors import InputError
from gaitforge.memo import Memo
from gaitforge.multibody import reduced as rd

# (model, held contacts): single support (5 DOF for the five-link), double support (3 DOF),
# and the seven-link held at its ankle point (the feet's ankle angles become independent).
CASES = [("five_link", ("foot1",)), ("five_link", ("foot1", "foot2")), ("five_link_variant", ("foot2",)),
         ("five_link_variant", ("foot2", "foot1")), ("seven_link", ("ankle1",)), ("seven_link", ("ankle2", "ankle1"))]


def _random_reduced(model, contacts, rng):
    """A random reachable ξ, ξ̇ and ground anchors for ``contacts``."""
    rc = rd.reduced_coordinates(model, contacts)
    leg = rc.legs[0]
    reach = leg.a1 + leg.a2
    while True:
        xi = rng.uniform(-0.8, 0.8, rc.n)
        xi[0] = rng.uniform(-0.4, 0.4)
        xi[1] = rng.uniform(0.6, 0.98) * reach
        xi[2] = np.pi / 2 + rng.uniform(-0.5, 0.5)
        anchors = np.array([rng.uniform(-1, 1), 0.0])
        if len(contacts) == 2:
            anchors = np.concatenate([anchors, anchors[:1] + rng.uniform(-0.5, 0.5), [0.0]])
        try:
            rd.full_state(model, contacts, xi, np.zeros(rc.n), anchors)
        except InputError:
            continue
        return xi, rng.uniform(-2, 2, rc.n), anchors


@pytest.mark.parametrize("name,contacts", CASES)
def test_reduced_accelerations_equal_constrained_accelerations_and_eq12(name, contacts):
    model = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(31)
    worst_map = worst_eq12 = 0.0
    memo = Memo()
    for _ in range(20):
        xi, xid, anchors = _random_reduced(model, contacts, rng)
        tau = model.actuation @ rng.normal(0, 20, model.nu)
        xdd, f = rd.reduced_forward_dynamics(model, contacts, xi, xid, tau, anchors)
        # (1) the full constrained accelerations mapped to ξ by differentiating the map
        #     ξ(q) twice: ξ̈ = dξ/dq qdd + d/dt(dξ/dq) v, evaluated by CasADi AD
        q, v = rd.full_state(model, contacts, xi, xid, anchors)
        qdd, fc = mb.constrained_dynamics(model, q, v, tau, contacts)
        qs, vs = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
        xis = rd.reduced_state(model, contacts, qs, vs, anchors)[0]
        Jx = ca.jacobian(xis, qs)
        g = ca.Function("g", [qs, vs], [Jx, ca.jtimes(ca.mtimes(Jx, vs), qs, vs)])
        A, b = (np.array(x) for x in g(q, v))
        mapped = A @ qdd + b.ravel()
        scale = 1 + np.abs(mapped).max()
        worst_map = max(worst_map, np.abs(xdd - mapped).max() / scale)
        assert np.allclose(f, fc, rtol=1e-9, atol=1e-9)
        # (2) the explicit reduced dynamics of eq. 12 (X^T M X ξ̈ = X^T(tau - h - M Ẋ ξ̇))
        x12 = rd.reduced_dynamics_eq12(model, contacts, xi, xid, tau, anchors, memo=memo)[0]
        worst_eq12 = max(worst_eq12, np.abs(xdd - x12).max() / scale)
    assert worst_map < 1e-9, worst_map
    assert worst_eq12 < 1e-9, worst_eq12
    assert memo.builds == 1 and memo.hits == 19
    # the memoised function is the one built afresh
    fresh = rd.reduced_dynamics_eq12(model, contacts, xi, xid, tau, anchors)[0]
    assert np.array_equal(fresh, x12)


@pytest.mark.parametrize("name,contacts", CASES)
def test_full_state_satisfies_the_contacts_and_round_trips(name, contacts):
    model = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(32)
    for _ in range(30):
        xi, xid, anchors = _random_reduced(model, contacts, rng)
        q, v = rd.full_state(model, contacts, xi, xid, anchors)
        pts = mb.contact_points(model, q)
        for n, c in enumerate(contacts):
            assert np.abs(pts[model.contact_names.index(c)] - anchors[2 * n:2 * n + 2]).max() < 1e-12
        assert np.abs(mb.contact_velocities(model, q, v, contacts)).max() < 1e-12
        rc = rd.reduced_coordinates(model, contacts)
        assert all(q[leg.knee] <= 0 for leg in rc.legs)  # eq. 15's branch: knees bend with k <= 0
        xi2, xid2 = rd.reduced_state(model, contacts, q, v, anchors)
        assert np.abs(xi2 - xi).max() < 1e-12 and np.abs(xid2 - xid).max() < 1e-12


def test_inverse_kinematics_round_trips_forward_kinematics():
    rng = np.random.default_rng(33)
    for _ in range(200):
        a1, a2 = rng.uniform(0.2, 0.8, 2)
        th1, th2 = rng.uniform(-np.pi, np.pi), -rng.uniform(1e-3, np.pi - 1e-3)
        x, y = a1 * np.cos(th1) + a2 * np.cos(th1 + th2), a1 * np.sin(th1) + a2 * np.sin(th1 + th2)
        s1, s2 = rd.two_link_ik(x, y, a1, a2)
        assert abs(s2 - th2) < 1e-7  # acos-type conditioning near the straight leg
        assert abs(np.angle(np.exp(1j * (s1 - th1)))) < 1e-7
        assert np.hypot(a1 * np.cos(s1) + a2 * np.cos(s1 + s2) - x, a1 * np.sin(s1) + a2 * np.sin(s1 + s2) - y) < 1e-12


def test_inverse_kinematics_out_of_reach_is_input_error():
    with pytest.raises(InputError, match="reach"):
        rd.two_link_ik(0.0, -1.01, 0.5, 0.5)
    with pytest.raises(InputError, match="reach"):
        rd.two_link_ik(0.0, -0.05, 0.5, 0.4)  # closer than |a1 - a2|
    m = MODEL_FACTORIES["five_link"]()
    with pytest.raises(InputError, match="reach"):
        rd.reduced_forward_dynamics(m, "foot1", [0, 1.2, 1.5, 0, 0], np.zeros(5), np.zeros(4), [0, 0])
    with pytest.raises(InputError, match="two-link"):
        rd.reduced_coordinates(MODEL_FACTORIES["seven_link"](), "toe1")
    from gaitforge.multibody.model import ModelBuilder
    b = ModelBuilder("two points on one shank").extend(m).contact("mid1", "shank1", (0.0, -0.3))
    with pytest.raises(InputError, match="same leg"):
        rd.reduced_coordinates(b.build(), ["foot1", "mid1"])
    with pytest.raises(InputError, match="two-link"):
        rd.reduced_coordinates(MODEL_FACTORIES["compass_gait"](), "foot1")  # leg 1 is the base


def test_reduced_dynamics_is_symbolic_too():
    m = MODEL_FACTORIES["five_link"]()
    xi, xid = ca.MX.sym("xi", 5), ca.MX.sym("xid", 5)
    xdd, f = rd.reduced_forward_dynamics(m, "foot1", xi, xid, np.zeros(4), [0.0, 0.0])
    fn = ca.Function("rda", [xi, xid], [xdd])
    x0 = np.array([0.05, 0.95, np.pi / 2 + 0.1, 0.4, -0.3])
    ref = rd.reduced_forward_dynamics(m, "foot1", x0, np.ones(5), np.zeros(4), [0.0, 0.0])[0]
    assert np.abs(np.array(fn(x0, np.ones(5))).ravel() - ref).max() < 1e-10


def test_passive_single_support_in_reduced_coordinates_conserves_energy():
    # The held foot does no work, so integrating the reduced ODE (ξ̇, ξ̈) with zero torques must
    # conserve the full model's energy; measured against the largest kinetic energy of the run
    # (the potential's zero is arbitrary). The biped falls over within the 0.4 s: a large motion.
    from scipy.integrate import solve_ivp

    m = MODEL_FACTORIES["five_link"]()
    f = mb.casadi_function(m, "reduced_forward_dynamics", ("foot1",))
    anc, zero = np.zeros(2), np.zeros(m.nq)
    z0 = np.array([0.05, 0.9, np.pi / 2 - 0.1, 0.4, -0.6, 0.3, 0.0, 0.5, -1.0, 0.5])
    sol = solve_ivp(lambda t, z: np.concatenate([z[5:], np.array(f(z[:5], z[5:], zero, anc)[0]).ravel()]),
                    (0, 0.4), z0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=np.linspace(0, 0.4, 41))
    assert sol.success
    T, E = [], []
    for z in sol.y.T:
        q, v = rd.full_state(m, "foot1", z[:5], z[5:], anc)
        T.append(mb.kinetic_energy(m, q, v)[0])
        E.append(T[-1] + mb.potential_energy(m, q)[0])
    assert np.abs(np.array(E) - E[0]).max() / max(T) < 1e-8
