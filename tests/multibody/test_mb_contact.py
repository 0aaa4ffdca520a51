"""Kinematics (Jacobians, J̇v, body angles) and the Contact Algorithm (eq. 7–10)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from conftest import MODEL_FACTORIES, model_contact_cases, random_state
from gaitforge import multibody as mb
from gaitforge.models import five_link


def test_contact_jacobian_and_bias_match_automatic_differentiation(model):
    # Independent route: CasADi AD of the contact positions (J = dp/dq, J̇v = d(Jv)/dq v).
    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    names = model.contact_names
    p = ca.vec(mb.contact_points(model, q).T)  # x, y per point, contact_names order
    J = ca.jacobian(p, q)
    f = ca.Function("f", [q, v], [J, ca.jtimes(ca.mtimes(J, v), q, v)])
    rng = np.random.default_rng(11)
    for _ in range(20):
        qn, vn = random_state(model, rng)
        J_ad, b_ad = (np.array(x) for x in f(qn, vn))
        assert np.abs(mb.contact_jacobian(model, qn, names) - J_ad).max() < 1e-12
        assert np.abs(mb.contact_bias(model, qn, vn, names) - b_ad.ravel()).max() < 1e-10
        assert np.abs(mb.contact_velocities(model, qn, vn, names) - J_ad @ vn).max() < 1e-12


def test_body_angle_and_its_jacobian(model):
    rng = np.random.default_rng(12)
    qs = ca.SX.sym("q", model.nq)
    for body in model.body_names:
        f = ca.Function("f", [qs], [ca.jacobian(mb.body_angle(model, qs, body), qs)])
        q, _ = random_state(model, rng)
        assert np.abs(mb.body_angle_jacobian(model, q, body) - np.array(f(q))).max() < 1e-14


def test_five_link_convention():
    # docs/multibody.md: q = (phi, x, y, h1, k1, h2, k2), angles CCW, thigh at h = 0 along the torso
    # pointing down, knee bends with k < 0 (foot moves back), torso centre 0.36 m above the hip.
    m = five_link()
    phi, x, y, h1, k1, h2, k2 = 0.1, 0.3, 0.9, 0.4, -0.7, -0.2, -0.1
    q = np.array([phi, x, y, h1, k1, h2, k2])
    def tip(h, k):
        a, b = phi + h, phi + h + k
        return [x + 0.5 * np.sin(a) + 0.5 * np.sin(b), y - 0.5 * np.cos(a) - 0.5 * np.cos(b)]
    assert np.allclose(mb.contact_points(m, q), [tip(h1, k1), tip(h2, k2)], atol=1e-15)
    assert np.isclose(mb.body_angle(m, q, "shank1")[0], phi + h1 + k1)
    poses = mb.body_poses(m, q)
    assert np.allclose(poses[0], [phi, x, y])
    # centres: torso 0.36 m up its axis (phi > 0 leans it back, -x), thighs and shanks mid-link
    def centre(h, k):
        a, b = phi + h, phi + h + k
        thigh = [x + 0.25 * np.sin(a), y - 0.25 * np.cos(a)]
        shank = [x + 0.5 * np.sin(a) + 0.25 * np.sin(b), y - 0.5 * np.cos(a) - 0.25 * np.cos(b)]
        return 7 * np.array(thigh) + 4 * np.array(shank)
    torso = 20 * np.array([x - 0.36 * np.sin(phi), y + 0.36 * np.cos(phi)])
    assert np.allclose(mb.centre_of_mass(m, q), (torso + centre(h1, k1) + centre(h2, k2)) / 42, atol=1e-15)
    assert m.total_mass == 42.0
    assert np.isclose(m.bodies[0].inertia, 20 * (0.36**2 + 0.12**2) / 5)
    assert np.allclose(m.actuation, np.vstack([np.zeros((3, 4)), np.eye(4)]))
    # a positive hip angle swings the leg forward (+x), a negative knee angle moves the foot back
    assert tip(0.3, 0)[0] > x and tip(0.0, -0.3)[0] < tip(0.0, 0.0)[0]


@pytest.mark.parametrize("name,contacts", model_contact_cases())
def test_constrained_accelerations_vanish_at_contacts_and_forces_match_kkt(name, contacts):
    model = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(13)
    worst_acc = worst_f = 0.0
    for _ in range(30):
        q, v = random_state(model, rng)
        tau = rng.normal(0, 30, model.nq)
        qdd, f = mb.constrained_dynamics(model, q, v, tau, contacts)
        J = mb.contact_jacobian(model, q, contacts)
        Jdv = mb.contact_bias(model, q, v, contacts)
        worst_acc = max(worst_acc, np.abs(J @ qdd + Jdv).max())
        # KKT system solved directly: [M -J^T; J 0] [qdd; f] = [tau - h; -J̇v]
        M, h = mb.mass_matrix(model, q), mb.bias_forces(model, q, v)
        k = J.shape[0]
        K = np.block([[M, -J.T], [J, np.zeros((k, k))]])
        sol = np.linalg.solve(K, np.concatenate([tau - h, -Jdv]))
        scale = 1 + np.abs(sol).max()
        worst_f = max(worst_f, np.abs(sol[model.nq:] - f).max() / scale, np.abs(sol[:model.nq] - qdd).max() / scale)
    assert worst_acc < 1e-10, worst_acc
    assert worst_f < 1e-11, worst_f


def test_standing_still_the_ground_carries_the_weight():
    # A symmetric double stance at rest, held by joint torques from a static balance
    # (S u + J^T f = G, minimum-norm solution): the Contact Algorithm must then find zero
    # accelerations and contact forces carrying exactly the weight m g.
    m = five_link()
    q = np.array([0.0, 0.0, np.cos(0.2), 0.2, 0.0, -0.2, 0.0])
    feet = ["foot1", "foot2"]
    G = mb.gravity_forces(m, q)
    J = mb.contact_jacobian(m, q, feet)
    # static: S u + J^T f = G with qdd = 0; unknowns (u, f), 8 of them, 7 equations: minimum norm
    A = np.hstack([m.actuation, J.T])
    x = np.linalg.lstsq(A, G, rcond=None)[0]
    u = x[:4]
    qdd, f = mb.constrained_dynamics(m, q, np.zeros(7), u, feet)
    assert np.abs(qdd).max() < 1e-9
    assert np.isclose(f[1] + f[3], 42 * 9.81, rtol=1e-12)
    assert abs(f[0] + f[2]) < 1e-9


def test_ankle_torque_is_a_pure_moment_on_the_shank():
    # A moment T on the shank equals a force couple, F at the tip and -F at the knee with
    # |F| * 0.5 m = T: as generalised forces J_w^T T = J_tip^T F - J_knee^T F.
    m = five_link()
    q = np.array([0.1, 0.0, 0.9, 0.3, -0.4, -0.2, -0.1])
    T = 3.0
    Jw = mb.body_angle_jacobian(m, q, "shank1").ravel()
    # points on the shank: its tip (foot1) and the knee; the couple's arm is the shank length
    Jtip = mb.contact_jacobian(m, q, ["foot1"])
    from gaitforge.multibody.model import ModelBuilder
    b = ModelBuilder("k").extend(m).contact("knee1", "shank1", (0.0, 0.0))
    Jknee = mb.contact_jacobian(b.build(), q, ["knee1"])
    ang = mb.body_angle(m, q, "shank1")[0]
    axis = np.array([np.sin(ang), -np.cos(ang)])  # knee -> tip
    F = T / 0.5 * np.array([-axis[1], axis[0]])  # perpendicular, CCW moment about the knee
    assert np.allclose(Jw * T, Jtip.T @ F - Jknee.T @ F, atol=1e-12)
