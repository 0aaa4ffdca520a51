"""Hermite–Simpson collocation checked on problems with known optima and by re-simulation."""

import casadi as ca
import numpy as np
import pytest

from gaitforge.errors import InputError
from gaitforge.walking.collocate import Boundary, PhaseSpec, Transcription, hermite_simpson_defect
from gaitforge.walking.mesh import refine_until_converged
from gaitforge.walking.verify import reintegrate_intervals, resimulate


def _double_integrator(n, T=1.0, scale=(1.0, 1.0, 1.0), separated=True):
    ph = PhaseSpec("di", 2, 1, n, lambda x, u, p, s: ca.vertcat(x[1], u[0]), lambda p, s: s[0],
                   [-10, -10], [10, 10], [-100], [100], scale[:2], scale[2:],
                   integrand=lambda x, u, p, s: ca.sumsqr(u))

    def bnd(tr, p, s):
        X = tr[0].x
        return [Boundary(ca.vertcat(X[0], X[-1] - ca.DM([1, 0])), np.zeros(4), np.zeros(4), "bc")]

    return Transcription([ph], 0, [], [], [], 1, bnd, separated=separated)


@pytest.mark.parametrize("n", [1, 3, 8])
def test_double_integrator_exact_on_any_mesh(n):
    # min int u^2 s.t. x'' = u, x(0)=0, x(T)=1, rest-to-rest: u = 6/T^2 - 12 t/T^3, J = 12/T^3.
    # The optimum is a cubic state with linear control, which Hermite-Simpson represents
    # exactly, so the discrete optimum equals the continuous one to solver tolerance.
    T = 1.3
    tr = _double_integrator(n)
    r = tr.solve(np.zeros(tr.n_w), [T])
    assert r.success
    assert r.objective == pytest.approx(12 / T**3, rel=1e-9)
    t = r.times[0]
    np.testing.assert_allclose(r.u[0][:, 0], 6 / T**2 - 12 * t / T**3, atol=1e-7)
    np.testing.assert_allclose(r.x[0][:, 0], 3 * (t / T) ** 2 - 2 * (t / T) ** 3, atol=1e-8)
    assert r.max_violation < 1e-8


def test_scaling_does_not_change_the_optimum():
    # Scaling is a change of variables: the physical optimum must not move.
    ta = _double_integrator(4)
    a = ta.solve(np.zeros(ta.n_w), [1.0])
    b = _double_integrator(4, scale=(0.1, 3.0, 10.0))
    rb = b.solve(np.zeros(b.n_w), [1.0])
    assert a.objective == pytest.approx(rb.objective, rel=1e-9)
    np.testing.assert_allclose(a.u[0], rb.u[0], atol=1e-6)


def test_pack_unpack_roundtrip():
    tr = _double_integrator(3, scale=(2.0, 0.5, 7.0))
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(4, 2)), rng.normal(size=(4, 1))
    p, xs, us = tr.unpack(tr.pack([], [x], [u]))
    np.testing.assert_allclose(xs[0], x)
    np.testing.assert_allclose(us[0], u)


def _swing_up(n):
    # Pendulum swing-up: theta'' = u - sin(theta), from rest at 0 to rest at pi in 3 s.
    f = lambda x, u, p, s: ca.vertcat(x[1], u[0] - ca.sin(x[0]))
    ph = PhaseSpec("sw", 2, 1, n, f, lambda p, s: 3.0, [-10, -10], [10, 10], [-5], [5], [1, 1], [1],
                   integrand=lambda x, u, p, s: ca.sumsqr(u))

    def bnd(tr, p, s):
        X = tr[0].x
        return [Boundary(ca.vertcat(X[0], X[-1] - ca.DM([np.pi, 0])), np.zeros(4), np.zeros(4))]

    return Transcription([ph], 0, [], [], [], 0, bnd)


def test_swing_up_resimulation_error_falls_fourth_order():
    # Hermite-Simpson has local error O(h^5) per interval: doubling N divides the largest
    # interval error by ~32 (we accept > 12 to allow pre-asymptotic behaviour).
    f = lambda x, u: np.array([x[1], u[0] - np.sin(x[0])])
    errs = []
    for n in (10, 20):
        tr = _swing_up(n)
        t = np.linspace(0, 3, n + 1)
        guess = tr.pack([], [np.column_stack([np.pi * t / 3, np.full(n + 1, np.pi / 3)])],
                        [np.zeros((n + 1, 1))])
        r = tr.solve(guess, [])
        assert r.success and r.max_violation < 1e-8
        errs.append(resimulate([f], r.times, r.x, r.u).max_error)
    assert errs[1] < 1e-4
    assert errs[0] / errs[1] > 12


def test_mesh_refinement_converges_on_swing_up():
    def solve(nodes, prev):
        tr = _swing_up(nodes[0])
        t = np.linspace(0, 3, nodes[0] + 1)
        guess = tr.pack([], [np.column_stack([np.pi * t / 3, np.full(len(t), np.pi / 3)])],
                        [np.zeros((len(t), 1))])
        return tr.solve(guess, [])

    st = refine_until_converged(solve, lambda r: r.objective, lambda r: r.success, (4,), tol=1e-3)
    assert st.converged and st.relative_change < 1e-3
    assert len(st.levels) >= 2


def test_hermite_simpson_defect_detects_wrong_state():
    f = lambda x, u: np.array([x[1], u[0]])
    d, _, _ = hermite_simpson_defect(f, np.zeros(2), np.array([1.1, 0.0]), np.array([6.0]),
                                     np.array([-6.0]), 1.0)
    assert abs(d[0]) > 0.05


def test_reintegration_flags_an_inconsistent_knot():
    t = np.linspace(0, 1, 3)
    x = np.column_stack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2])
    x[2, 0] += 0.01
    err = reintegrate_intervals(lambda x, u: np.array([x[1], u[0]]), t, x, (6 - 12 * t)[:, None])
    assert err[0] < 1e-9 and err[1] == pytest.approx(0.01, rel=1e-6)


def test_bad_phase_spec_is_input_error():
    with pytest.raises(InputError):
        PhaseSpec("bad", 2, 1, 4, None, None, [0, 0], [-1, 1], [0], [1], [1, 1], [1])
    with pytest.raises(InputError):
        PhaseSpec("bad", 2, 1, 0, None, None, [0, 0], [1, 1], [0], [1], [1, 1], [1])


def test_hermite_simpson_defect_vanishes_for_cubic_trajectories():
    # x1 = a t^3 + b t^2 + c t + d, x2 = x1': x' = (x2, 6 a t + 2 b) with t as a third state.
    # The cubic Hermite interpolant through exact knot values is the trajectory itself and
    # Simpson's rule is exact for its quadratic derivative: the defect is zero on any interval.
    rng = np.random.default_rng(1)
    a, b, c, d = rng.normal(size=4)
    x = lambda t: np.array([a * t**3 + b * t**2 + c * t + d, 3 * a * t**2 + 2 * b * t + c, t])
    f = lambda s, u: np.array([s[1], 6 * a * s[2] + 2 * b, 1.0])
    for t0, h in ((0.0, 1.0), (-0.3, 0.07), (2.0, 3.5)):
        defect, xm, _ = hermite_simpson_defect(f, x(t0), x(t0 + h), np.zeros(1), np.zeros(1), h)
        np.testing.assert_allclose(defect, 0.0, atol=1e-12 * max(1.0, h**3))
        np.testing.assert_allclose(xm, x(t0 + h / 2), atol=1e-12 * max(1.0, h**3))


def test_hermite_simpson_defect_is_fifth_order_locally_on_an_analytic_ode():
    # x' = -x + sin t has x = (sin t - cos t) / 2 + C e^{-t}; with exact knot values the defect
    # of one interval is the local truncation error, O(h^5): halving h divides it by ~32
    # (fourth-order global convergence).
    x = lambda t: 0.5 * (np.sin(t) - np.cos(t)) + 0.7 * np.exp(-t)
    f = lambda s, u: np.array([-s[0] + np.sin(s[1]), 1.0])
    errs = [abs(hermite_simpson_defect(f, np.array([x(0.3), 0.3]), np.array([x(0.3 + h), 0.3 + h]),
                                       np.zeros(1), np.zeros(1), h)[0][0]) for h in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 4.7) and np.all(orders < 5.3), orders


@pytest.mark.parametrize("separated", [True, False])
def test_the_solver_uses_the_same_defect_and_the_notes_count_is_right(separated):
    # The transcription's constraint vector at the exact cubic solution of the double integrator
    # is zero in its defect rows (the solver's defects are hermite_simpson_defect's) and, in the
    # separated form, in its midpoint-interpolation rows (pack starts the midpoint states at the
    # cubic's midpoints); its length is the module Notes' count: N nx defects (+ N nx
    # interpolation rows) + the 4 boundary rows, and w holds (N + 1)(nx + nu) (+ N nx) entries.
    n, T, nx = 5, 1.0, 2
    tr = _double_integrator(n, separated=separated)
    t = np.linspace(0, T, n + 1)
    x = np.column_stack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2])
    u = (6 - 12 * t)[:, None]
    g = np.asarray(tr._g_fn(tr.pack([], [x], [u], s=[T]), [T])).reshape(-1)
    rows = 2 * nx if separated else nx
    assert tr.n_g == n * rows + 4 and tr.n_w == (n + 1) * (nx + 1) + (n * nx if separated else 0)
    np.testing.assert_allclose(g[: rows * n], 0.0, atol=1e-12)
    assert tr.g_labels[0] == "di: defect interval 0" and tr.g_labels[rows * n] == "bc"
    if separated:
        assert tr.g_labels[nx] == "di: midpoint interpolation interval 0"
        # the midpoint states are the exact solution's values at the interval midpoints
        tm = 0.5 * (t[:-1] + t[1:])
        xm = tr.midpoint_states(tr.pack([], [x], [u], s=[T]))[0]
        np.testing.assert_allclose(xm[:, 0], 3 * tm**2 - 2 * tm**3, atol=1e-12)


def test_separated_and_compressed_forms_have_the_same_optimum():
    # Two transcriptions of one problem (the midpoint state a variable, or eliminated) must
    # reach the same discrete optimum: a second derivation of the solver's NLP. The problem is
    # nonlinear (a pendulum swung up in fixed time) so that the midpoint matters.
    def pendulum(separated):
        ph = PhaseSpec("pend", 2, 1, 8, lambda x, u, p, s: ca.vertcat(x[1], -9.81 * ca.sin(x[0]) + u[0]),
                       lambda p, s: s[0], [-10, -20], [10, 20], [-50], [50], [1.0, 1.0], [1.0],
                       integrand=lambda x, u, p, s: ca.sumsqr(u))

        def bnd(tr, p, s):
            X = tr[0].x
            return [Boundary(ca.vertcat(X[0], X[-1] - ca.DM([np.pi / 2, 0])), np.zeros(4), np.zeros(4), "bc")]

        return Transcription([ph], 0, [], [], [], 1, bnd, separated=separated)

    results = [pendulum(sep).solve(np.zeros(pendulum(sep).n_w), [1.5]) for sep in (True, False)]
    assert all(r.success for r in results)
    assert results[0].objective == pytest.approx(results[1].objective, rel=1e-8)
    np.testing.assert_allclose(results[0].x[0], results[1].x[0], atol=1e-6)
