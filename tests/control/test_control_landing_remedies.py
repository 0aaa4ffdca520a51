"""The remedies against early and late touchdowns: the double-support torque distribution that
keeps both feet loaded (``law.load_distribution``, ``double_min_load``) and the wider transient
blend (``blend_phase`` 0.9). One probe each way; the bisections are in docs/make_closed_loop.py."""

from itertools import combinations

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import export
from gaitforge.control.design import design_controller
from gaitforge.control.execution import execute, reference_start
from gaitforge.control.law import forces_admissible, load_distribution
from gaitforge.control.loop import ClosedLoop, scaled_masses
from gaitforge.control.robustness import ground_step_survived, mass_error_survived
from gaitforge.errors import InputError


def _rows(f0, F, mu, f_min, lim):
    """Every inequality ``A u >= b`` of the problem, written out independently of the law."""
    A, b = [], []
    for i in range(0, len(f0), 2):
        A += [mu * F[i + 1] - F[i], mu * F[i + 1] + F[i], F[i + 1]]
        b += [f0[i] - mu * f0[i + 1], -f0[i] - mu * f0[i + 1], f_min - f0[i + 1]]
    n = F.shape[1]
    A += list(np.eye(n)) + list(-np.eye(n))
    b += [-lim] * n + [-lim] * n
    return np.array(A), np.array(b)


def _active_set_minimum(u_ls, CB, f0, F, mu, f_min, lim):
    """The quadratic program's minimum by enumerating active sets (KKT systems with up to nu
    constraints as equalities, the feasible candidate of least objective)."""
    n = len(u_ls)
    H = CB.T @ CB + 1e-6 * np.eye(n)
    A, b = _rows(f0, F, mu, f_min, lim)
    best, best_u = np.inf, None
    for k in range(n + 1):
        for act in combinations(range(len(b)), k):
            Aa = A[list(act)]
            K = np.block([[H, -Aa.T], [Aa, np.zeros((k, k))]]) if k else H
            rhs = np.r_[H @ u_ls, b[list(act)]] if k else H @ u_ls
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                continue
            u = sol[:n]
            if np.all(A @ u >= b - 1e-7):
                val = (u - u_ls) @ H @ (u - u_ls)
                if val < best:
                    best, best_u = val, u
    return best_u


def test_load_distribution_is_the_quadratic_programs_minimum():
    rng = np.random.default_rng(3)
    for _ in range(5):
        CB = rng.normal(size=(3, 4))
        F = rng.normal(scale=20.0, size=(4, 4))
        f0 = np.array([10.0, -60.0, -20.0, 500.0])  # the rear foot pulled with the law's torque
        u_ls = rng.normal(scale=5.0, size=4)
        u = load_distribution(u_ls, u_ls, CB, f0, F, 0.76, 20.0, 200.0)
        ref = _active_set_minimum(u_ls, CB, f0, F, 0.76, 20.0, 200.0)
        assert ref is not None
        assert forces_admissible(f0 + F @ u, 0.76, 20.0, tol=1e-6)
        np.testing.assert_allclose(u, ref, atol=1e-4 * (1 + np.abs(ref).max()))


def test_forces_admissible_checks_cone_and_load():
    assert forces_admissible([10.0, 100.0, -50.0, 80.0], 0.8, 20.0)
    assert not forces_admissible([90.0, 100.0, 0.0, 80.0], 0.8, 20.0)  # outside the cone
    assert not forces_admissible([0.0, 10.0, 0.0, 80.0], 0.8, 20.0)  # under the load floor


@pytest.fixture(scope="module")
def lighter12(ref12, model):
    """The heel-strike state of the 12 m/min optimum's first step on a 2 % lighter plant."""
    loop = ClosedLoop(design_controller(ref12, model), model, scaled_masses(model, 0.98))
    res = execute(loop, *reference_start(ref12), steps=1)
    seg = res.segments[0]
    q, v = seg.q[-1], seg.v[-1]
    v = np.asarray(mb.impact_map(loop.plant, q, v, ["foot1", "foot2"])[0], float).ravel()
    anchors = np.r_[0.0, 0.0, np.asarray(mb.contact_points(loop.plant, q), float)[1]]
    return loop, q, v, anchors


def test_the_distribution_keeps_the_rear_foot_loaded_after_a_late_heel_strike(lighter12, ref12, model):
    loop, q, v, anchors = lighter12
    # the distribution holds the controller's model's forces (20 N, inside 0.95 x 0.8); the
    # lighter plant's own rear force under that torque is smaller but still a push
    predicted = ClosedLoop(loop.design, model).double(0.0, q, v, anchors).f
    mu = loop.design.friction * loop.friction_margin
    assert predicted[1] >= loop.design.double_min_load - 1e-3
    assert np.all(np.abs(predicted[0::2]) <= mu * predicted[1::2] + 1e-3)
    assert loop.double(0.0, q, v, anchors).f[1] > 0.0
    # the null-space shift alone pulls the rear foot there (the failure the distribution removes)
    plain = ClosedLoop(design_controller(ref12, model, double_min_load=0.0), model, loop.plant)
    assert plain.double(0.0, q, v, anchors).f[1] < 0.0


def test_a_lighter_plant_walks_at_12_m_per_min(ref12, model):
    q0, v0 = reference_start(ref12)
    assert mass_error_survived(ClosedLoop(design_controller(ref12, model), model), q0, v0, -0.02)
    before = ClosedLoop(design_controller(ref12, model, blend_phase=0.6, double_min_load=0.0), model)
    assert not mass_error_survived(before, q0, v0, -0.02)


def test_a_step_down_walks_at_12_and_a_step_up_at_50_m_per_min(ref12, ref50, model):
    q0, v0 = reference_start(ref12)
    assert ground_step_survived(ClosedLoop(design_controller(ref12, model), model), q0, v0, -0.001)
    q0, v0 = reference_start(ref50)
    assert ground_step_survived(ClosedLoop(design_controller(ref50, model), model), q0, v0, 0.002)


def test_double_min_load_round_trips_and_is_checked(ref50, model):
    d = design_controller(ref50, model, double_min_load=35.0)
    back, _, _ = export.controller_from_dict(export.controller_to_dict(d))
    assert back.double_min_load == 35.0
    with pytest.raises(InputError, match="double_min_load"):
        design_controller(ref50, model, double_min_load=-1.0)
