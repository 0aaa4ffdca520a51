"""Mass matrix, bias forces, inverse and forward dynamics, energy, CasADi/NumPy agreement."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import MODEL_FACTORIES, random_state
from gaitforge import multibody as mb
from gaitforge.multibody import casadi_function
from gaitforge.multibody.model import ModelBuilder

N_STATES = 100


@pytest.mark.parametrize("name", ["five_link", "compass_gait", "seven_link", "five_link_variant"])
def test_mass_matrix_and_bias_match_sympy_lagrange(name, lagrange):
    # Independent route: sympy Lagrange equations from the model description (mb_lagrange.py).
    # Tolerance 1e-9 (the project's acceptance bound for the engine); observed ~1e-13, i.e. rounding
    # of entries of size ~1e2.
    model = MODEL_FACTORIES[name]()
    fM, fh = lagrange(name)
    rng = np.random.default_rng(7)
    errM = errh = 0.0
    for _ in range(N_STATES):
        q, v = random_state(model, rng, spread=3.0, speed=4.0)
        errM = max(errM, np.abs(np.asarray(fM(q), float) - mb.mass_matrix(model, q)).max())
        errh = max(errh, np.abs(np.asarray(fh(q, v), float).ravel() - mb.bias_forces(model, q, v)).max())
    assert errM < 1e-9 and errh < 1e-9, (errM, errh)


def test_mass_matrix_symmetric_positive_definite(model):
    rng = np.random.default_rng(1)
    for _ in range(N_STATES):
        q, _ = random_state(model, rng, spread=3.0)
        M = mb.mass_matrix(model, q)
        assert np.abs(M - M.T).max() < 1e-12
        assert np.linalg.eigvalsh(M).min() > 0


def test_kinetic_energy_body_sum_equals_quadratic_form(model):
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, v = random_state(model, rng)
        T = mb.kinetic_energy(model, q, v)[0]
        assert abs(T - 0.5 * v @ mb.mass_matrix(model, q) @ v) < 1e-10 * max(1.0, T)


def test_rnea_aba_and_crba_solve_agree(model):
    # Three algorithms: RNEA (inverse), CRBA + dense solve, ABA (recursive, no M formed).
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v = random_state(model, rng)
        tau = rng.normal(0, 20, model.nq)
        qdd = mb.forward_dynamics(model, q, v, tau)
        assert np.abs(mb.aba(model, q, v, tau) - qdd).max() < 1e-9
        assert np.abs(mb.rnea(model, q, v, qdd) - tau).max() < 1e-9


def test_gravity_forces_are_the_gradient_of_potential_energy(model):
    qs = ca.SX.sym("q", model.nq)
    dV = ca.Function("dV", [qs], [ca.gradient(mb.potential_energy(model, qs), qs)])
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, _ = random_state(model, rng)
        G = mb.gravity_forces(model, q)
        assert np.abs(G - np.array(dV(q)).ravel()).max() < 1e-10
        assert np.abs(G - mb.bias_forces(model, q, np.zeros(model.nq))).max() < 1e-12


def test_numpy_sx_and_mx_routes_agree(model):
    rng = np.random.default_rng(5)
    q, v = random_state(model, rng)
    tau = rng.normal(size=model.nq)
    for kind in (ca.SX, ca.MX):
        qs, vs, ts = kind.sym("q", model.nq), kind.sym("v", model.nq), kind.sym("t", model.nq)
        exprs = [mb.mass_matrix(model, qs), mb.bias_forces(model, qs, vs), mb.forward_dynamics(model, qs, vs, ts),
                 mb.contact_points(model, qs), mb.rnea(model, qs, vs, ts)]
        assert all(isinstance(e, kind) for e in exprs)
        f = ca.Function("f", [qs, vs, ts], exprs)
        out = f(q, v, tau)
        ref = [mb.mass_matrix(model, q), mb.bias_forces(model, q, v), mb.forward_dynamics(model, q, v, tau),
               mb.contact_points(model, q), mb.rnea(model, q, v, tau)]
        for o, r in zip(out, ref):
            # relative: a dense solve of an M with condition ~1e4 (the seven-link's light feet)
            assert np.abs(np.array(o).reshape(r.shape) - r).max() < 1e-10 * (1 + np.abs(r).max())


def test_actuator_torques_map_through_selection_matrix(model):
    rng = np.random.default_rng(6)
    q, v = random_state(model, rng)
    u = rng.normal(size=model.nu)
    assert np.allclose(mb.forward_dynamics(model, q, v, u), mb.forward_dynamics(model, q, v, model.actuation @ u))


def _energy_drift(model, seed=0, t_end=2.0):
    f = casadi_function(model, "forward_dynamics")
    zero = np.zeros(model.nq)
    n = model.nq
    rng = np.random.default_rng(seed)
    q0, v0 = random_state(model, rng, spread=0.8, speed=1.5)
    sol = solve_ivp(lambda t, z: np.concatenate([z[n:], np.array(f(z[:n], z[n:], zero)).ravel()]),
                    (0, t_end), np.concatenate([q0, v0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=False, t_eval=np.linspace(0, t_end, 201))
    assert sol.success
    T = np.array([mb.kinetic_energy(model, z[:n], z[n:])[0] for z in sol.y.T])
    V = np.array([mb.potential_energy(model, z[:n])[0] for z in sol.y.T])
    E = T + V
    # The potential's zero is arbitrary, so drift is measured against the largest kinetic
    # energy of the run, which bounds the energy exchanged between T and V.
    return np.abs(E - E[0]).max() / T.max()


@pytest.mark.parametrize("name", ["five_link", "seven_link"])
def test_passive_free_motion_conserves_energy(name):
    model = MODEL_FACTORIES[name]()
    assert _energy_drift(model) < 1e-8


def test_passive_motion_without_gravity_conserves_kinetic_energy():
    # Without gravity E = T, so the drift relative to T(0) is a strict test of the
    # Coriolis/centrifugal terms alone (h - G must satisfy the skew-symmetry of passivity).
    m0 = ModelBuilder("weightless", gravity=0.0).extend(MODEL_FACTORIES["five_link"]()).build()
    assert _energy_drift(m0, seed=3) < 1e-8


def test_every_public_function_gives_the_same_numbers_through_sx_and_mx():
    # The collocation code calls these on CasADi symbols: each must build, and agree with NumPy.
    model = MODEL_FACTORIES["five_link"]()
    rng = np.random.default_rng(8)
    q, v = random_state(model, rng, spread=0.5)
    u = rng.normal(size=model.nu)
    calls = {
        "contact_jacobian": lambda q, v, u: mb.contact_jacobian(model, q, ["foot2", "foot1"]),
        "contact_bias": lambda q, v, u: mb.contact_bias(model, q, v, ["foot1"]),
        "contact_velocities": lambda q, v, u: mb.contact_velocities(model, q, v),
        "body_angle": lambda q, v, u: mb.body_angle(model, q, "shank2"),
        "body_angle_jacobian": lambda q, v, u: mb.body_angle_jacobian(model, q, "shank2"),
        "constrained_dynamics": lambda q, v, u: mb.constrained_dynamics(model, q, v, u, ["foot1"])[0],
        "contact_forces": lambda q, v, u: mb.constrained_dynamics(model, q, v, u, ["foot1", "foot2"])[1],
        "impact_map": lambda q, v, u: mb.impact_map(model, q, v, ["foot1", "foot2"])[0],
        "impulse": lambda q, v, u: mb.impact_map(model, q, v, ["foot2"])[1],
        "impulse_velocity_jump": lambda q, v, u: mb.impulse_velocity_jump(model, q, v, "foot1", u[:2], ["foot2"]),
        "liftoff": lambda q, v, u: mb.liftoff_velocity_jump(model, q, v, "foot1", u[0]),
        "aba": lambda q, v, u: mb.aba(model, q, v, u),
        "kinetic_energy": lambda q, v, u: mb.kinetic_energy(model, q, v),
        "angular_momentum": lambda q, v, u: mb.angular_momentum(model, q, v, [0.1, 0.0]),
        "centre_of_mass": lambda q, v, u: mb.centre_of_mass(model, q),
        "body_poses": lambda q, v, u: mb.body_poses(model, q),
    }
    for name, call in calls.items():
        ref = np.asarray(call(q, v, u))
        for kind in (ca.SX, ca.MX):
            qs, vs, us = kind.sym("q", model.nq), kind.sym("v", model.nq), kind.sym("u", model.nu)
            expr = call(qs, vs, us[0] if name == "liftoff" else us)
            assert isinstance(expr, kind), name
            got = np.array(ca.Function("f", [qs, vs, us], [expr])(q, v, u))
            assert np.abs(got.reshape(ref.shape) - ref).max() < 1e-10 * (1 + np.abs(ref).max()), (name, kind)


def random_tree(seed: int, n_bodies: int = 6):
    """A random planar tree: branching, revolute/prismatic/fixed joints, offsets and angles."""
    rng = np.random.default_rng(seed)
    b = ModelBuilder(f"random{seed}", gravity=9.81)
    b.floating_base("b0", mass=rng.uniform(1, 5), com=tuple(rng.uniform(-0.3, 0.3, 2)), inertia=rng.uniform(0.05, 0.5))
    for i in range(1, n_bodies):
        kind = ["revolute", "revolute", "prismatic", "fixed"][rng.integers(4)]
        coords = () if kind == "fixed" else (f"c{i}",)
        b.body(f"b{i}", f"b{rng.integers(i)}", kind, coords, mass=rng.uniform(0.5, 3),
               com=tuple(rng.uniform(-0.3, 0.3, 2)),
               inertia=rng.uniform(0.01, 0.3), position=tuple(rng.uniform(-0.5, 0.5, 2)), angle=rng.uniform(-1, 1),
               axis=tuple(rng.uniform(-1, 1, 2)), actuated=kind != "fixed")
    b.contact("tip", f"b{n_bodies - 1}", tuple(rng.uniform(-0.5, 0.5, 2)))
    return b.build()


@pytest.mark.parametrize("seed", [1, 3])  # both have prismatic and fixed joints; 3 has a body below a fixed one
def test_random_trees_match_sympy_lagrange(seed):
    # Generality: any tree the builder accepts gets the same algorithms (prismatic and fixed
    # joints, joint offsets and angles, branching); checked against the sympy derivation.
    from mb_lagrange import derive

    model = random_tree(seed)
    fM, fh = derive(model)
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        q, v = random_state(model, rng)
        assert np.abs(np.asarray(fM(q), float) - mb.mass_matrix(model, q)).max() < 1e-9
        assert np.abs(np.asarray(fh(q, v), float).ravel() - mb.bias_forces(model, q, v)).max() < 1e-9
    tau = rng.normal(size=model.nq)
    assert np.abs(mb.aba(model, q, v, tau) - mb.forward_dynamics(model, q, v, tau)).max() < 1e-9
    qdd, _ = mb.constrained_dynamics(model, q, v, tau, ["tip"])
    assert np.abs(mb.contact_jacobian(model, q, ["tip"]) @ qdd + mb.contact_bias(model, q, v, ["tip"])).max() < 1e-10
    vp, _ = mb.impact_map(model, q, v, ["tip"])
    assert np.abs(mb.contact_velocities(model, q, vp, ["tip"])).max() < 1e-12
