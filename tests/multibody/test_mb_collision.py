"""The Collision Algorithm (eq. 11) and given impulses (the liftoff impulse)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import MODEL_FACTORIES, model_contact_cases, random_state
from gaitforge import multibody as mb
from gaitforge.models import five_link


def _linear_momentum(model, q, v):
    # from body COM velocities via AD-free finite sum: P = d/dt (m_total * com) = m J_com v
    eps = 1e-7
    c1, c0 = mb.centre_of_mass(model, q + eps * v), mb.centre_of_mass(model, q - eps * v)
    return model.total_mass * (c1 - c0) / (2 * eps)


@pytest.mark.parametrize("name,contacts", model_contact_cases())
def test_impact_stops_points_and_never_adds_energy(name, contacts):
    model = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(21)
    for _ in range(30):
        q, v = random_state(model, rng)
        vp, P = mb.impact_map(model, q, v, contacts)
        assert np.abs(mb.contact_velocities(model, q, vp, contacts)).max() < 1e-10
        T0, T1 = mb.kinetic_energy(model, q, v)[0], mb.kinetic_energy(model, q, vp)[0]
        assert T1 <= T0 * (1 + 1e-12)
        # the jump is the impulse through the contact Jacobian: M (v+ - v-) = J^T P
        M, J = mb.mass_matrix(model, q), mb.contact_jacobian(model, q, contacts)
        assert np.abs(M @ (vp - v) - J.T @ P).max() < 1e-9 * (1 + np.abs(P).max())
        # the loss is exactly the energy of the velocity jump (Carnot's theorem, inelastic)
        assert abs((T0 - T1) - 0.5 * (vp - v) @ M @ (vp - v)) < 1e-9 * max(1.0, T0)


@pytest.mark.parametrize("name", list(MODEL_FACTORIES))
def test_single_point_impact_conserves_angular_momentum_about_that_point(name):
    model = MODEL_FACTORIES[name]()
    point = model.contact_names[-1]
    rng = np.random.default_rng(22)
    for _ in range(30):
        q, v = random_state(model, rng)
        vp, P = mb.impact_map(model, q, v, [point])
        p = mb.contact_points(model, q)[model.contact_names.index(point)]
        L0, L1 = mb.angular_momentum(model, q, v, p)[0], mb.angular_momentum(model, q, vp, p)[0]
        assert abs(L1 - L0) < 1e-10 * (1 + abs(L0))
        # and the linear momentum changes by exactly the impulse
        assert np.allclose(_linear_momentum(model, q, vp) - _linear_momentum(model, q, v), P, atol=1e-6)
        # about another point it is not conserved (the test can fail)
        if np.abs(P).max() > 1e-3:
            other = p + np.array([0.0, 1.0])
            dL = mb.angular_momentum(model, q, vp, other)[0] - mb.angular_momentum(model, q, v, other)[0]
            assert abs(dL - P[0]) < 1e-8  # moment of the impulse about a point 1 m above: 1 m * P_x


def test_heel_strike_of_the_five_link_biped():
    # Swing foot strikes at x = 0.4 while foot 1 leaves the ground (only foot 2 impacts).
    m = five_link()
    q = np.array([0.05, 0.2, 0.92, -0.45, -0.05, 0.35, -0.1])
    v = np.array([0.1, 0.6, -0.1, 1.0, -0.5, -0.8, 0.3])
    vp, P = mb.impact_map(m, q, v, ["foot2"])
    assert P[1] > 0  # the ground pushes up
    assert np.abs(mb.contact_velocities(m, q, vp, ["foot2"])).max() < 1e-12


def test_liftoff_impulse_along_the_leg_with_the_other_foot_held():
    m = five_link()
    q = np.array([0.05, 0.2, 0.92, -0.45, -0.05, 0.35, -0.1])
    v = np.zeros(7)
    u = mb.leg_axis(m, q, "foot1")
    hip, foot = q[1:3], mb.contact_points(m, q)[0]
    assert np.allclose(u, (hip - foot) / np.linalg.norm(hip - foot))
    vp = mb.liftoff_velocity_jump(m, q, v, "foot1", 5.0, held=["foot2"])
    assert np.abs(mb.contact_velocities(m, q, vp, ["foot2"])).max() < 1e-12
    # free (nothing held): M dv = J^T P exactly, and P changes the linear momentum by P
    vf = mb.impulse_velocity_jump(m, q, v, "foot1", 5.0 * u)
    assert np.allclose(_linear_momentum(m, q, vf), 5.0 * u, atol=1e-6)
    # held: the held foot's reaction impulse plus the liftoff impulse make the momentum change
    J2 = mb.contact_jacobian(m, q, ["foot2"])
    M = mb.mass_matrix(m, q)
    J1 = mb.contact_jacobian(m, q, ["foot1"])
    lam = np.linalg.lstsq(J2.T, M @ vp - J1.T @ (5.0 * u), rcond=None)[0]
    assert np.abs(J2.T @ lam - (M @ vp - J1.T @ (5.0 * u))).max() < 1e-9
    assert np.allclose(_linear_momentum(m, q, vp), 5.0 * u + lam, atol=1e-6)


_angles = st.lists(st.floats(-2.5, 2.5), min_size=7, max_size=7)
_rates = st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7)


@settings(max_examples=60, deadline=None)
@given(_angles, _rates, st.sampled_from([("foot1",), ("foot2",), ("foot1", "foot2")]))
def test_impact_never_adds_kinetic_energy_property(q, v, contacts):
    m = MODEL_FACTORIES["five_link"]()
    q, v = np.array(q), np.array(v)
    J = mb.contact_jacobian(m, q, contacts)
    if np.linalg.svd(J, compute_uv=False).min() < 1e-6:  # coincident feet: Λ is singular
        return
    vp, _ = mb.impact_map(m, q, v, contacts)
    T0 = mb.kinetic_energy(m, q, v)[0]
    assert mb.kinetic_energy(m, q, vp)[0] <= T0 * (1 + 1e-12) + 1e-12
    assert np.abs(mb.contact_velocities(m, q, vp, contacts)).max() < 1e-9 * (1 + np.abs(v).max())
