"""Table III, beta_n/beta_o, Theorem 4.1 and the optimiser against independent routes."""

import dataclasses

import numpy as np
import pytest

from gaitforge.errors import InputError
from gaitforge.oscillation.natural_oscillation import natural_oscillation, stiffness
from gaitforge.oscillation.optimal_gait import (
    TORQUE,
    TORQUE_RATE,
    GaitProblem,
    Objective,
    cost_curve,
    gait_cost,
    optimal_gait,
    stationary_frequency,
)
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams
from gaitforge.oscillation.studies import table_iii


@pytest.fixture(scope="module")
def rows():
    return table_iii()


def test_table_iii_within_one_percent(rows):
    # The acceptance bound: 1 % of the paper. Natural frequencies (and the two-link cost)
    # were the calibration targets; the optimal frequencies are predictions.
    for r in rows:
        wn, wt, wr = r.paper
        assert abs(r.omega_n / wn - 1) < 0.01, r
        assert abs(r.omega_o_torque / wt - 1) < 0.01, r
        assert abs(r.omega_o_rate / wr - 1) < 0.01, r


def test_table_iii_grid_values_match_paper_to_the_printed_digit(rows):
    # the paper's optima look like points of a 0.1 rad/s sweep: ours land on the same points
    for r in rows:
        assert r.grid_torque == pytest.approx(r.paper[1], abs=1e-9)
        assert r.grid_rate == pytest.approx(r.paper[2], abs=1e-9)


def test_beta_n_and_beta_o(rows):
    four = [r for r in rows if r.model == "four-link" and r.k_o == 250.0][0]
    # the paper: beta_o = beta_n = 0.61; the issue allows +-0.03
    assert four.beta_n == pytest.approx(0.61, abs=0.03)
    assert four.beta_o_torque == pytest.approx(0.61, abs=0.03)
    assert four.beta_o_rate == pytest.approx(0.61, abs=0.03)


@pytest.mark.parametrize("p", [TwoLinkParams(mu=0.0), FourLinkParams(mu=0.0), FourLinkParams(mu=0.0, k_o=500.0)])
def test_theorem_4_1_i_cost_zero_at_natural_oscillation(p):
    nat = natural_oscillation(p)
    prob = GaitProblem.of(p)
    for obj in (TORQUE, TORQUE_RATE):
        c = gait_cost(prob, obj, nat.omega_n, nat.beta_n)
        scale = 0.5 * np.sum(np.abs(prob.S @ nat.z) ** 2) * (nat.omega_n**2 if obj is TORQUE_RATE else 1)
        assert c <= 1e-24 * scale  # round-off: |u| ~ 1e-13 |(K+G)z|
    g = optimal_gait(p, "torque")
    assert g.omega_o == pytest.approx(nat.omega_n, rel=1e-6)
    if nat.beta_n is not None:
        assert g.beta_o == pytest.approx(nat.beta_n, abs=1e-5)


def test_eigenvector_has_mode_shape_and_fixed_point():
    nat = natural_oscillation(FourLinkParams())
    J, S, _ = stiffness(FourLinkParams(), nat.beta_n)
    # independent check: the residual of eq. 5 with the returned (sigma, z)
    assert np.linalg.norm((S.real - nat.sigma * J) @ nat.z) < 1e-10 * np.linalg.norm(S.real @ nat.z)
    assert nat.z[1] / nat.z[0] == pytest.approx(nat.beta_n, rel=1e-12)


def test_natural_frequency_by_resimulating_the_linear_model():
    """Independent route: integrate J q'' + (K+G-N) q = 0 from z and read the period off the FFT."""
    from scipy.integrate import solve_ivp

    p = FourLinkParams()
    nat = natural_oscillation(p)
    J, S, _ = stiffness(p, nat.beta_n)
    A = np.linalg.solve(J, S.real)
    T_end = 20.0
    sol = solve_ivp(lambda t, y: np.concatenate([y[4:], -A @ y[:4]]), (0, T_end), np.concatenate([nat.z, np.zeros(4)]),
                    t_eval=np.linspace(0, T_end, 2**14, endpoint=False), rtol=1e-10, atol=1e-12)
    x = sol.y[0]
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = 2 * np.pi * np.fft.rfftfreq(len(x), T_end / len(x))
    k = int(np.argmax(spec))
    # parabolic interpolation of the peak; the bin width is 0.31 rad/s, interpolation ~1e-3
    a, b, c = np.log(spec[k - 1 : k + 2])
    w = freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])
    assert w == pytest.approx(nat.omega_n, rel=2e-3)
    # and the mode shape is preserved: the solution stays proportional to z
    assert np.max(np.abs(sol.y[1] - nat.beta_n * sol.y[0])) < 1e-6


def test_optimiser_matches_dense_grid_and_closed_form():
    for p in (TwoLinkParams(), FourLinkParams()):
        g = optimal_gait(p, "torque")
        prob = GaitProblem.of(p)
        omegas = np.linspace(g.omega_o - 0.5, g.omega_o + 0.5, 2001)
        betas = [None] if g.beta_o is None else np.linspace(g.beta_o - 0.05, g.beta_o + 0.05, 101)
        dense = min(cost_curve(prob, "torque", omegas, b).min() for b in betas)
        assert g.cost <= dense * (1 + 1e-9)
        assert g.cost == pytest.approx(dense, rel=1e-4)
        # closed-form stationary frequency at the optimal beta
        assert g.omega_o == pytest.approx(stationary_frequency(prob, g.beta_o), rel=1e-6)


def test_general_hermitian_objective_reproduces_builtin():
    """A user-supplied Pi (here: torque via F(s) = [0, I] written out) gives the built-in's value."""
    p = FourLinkParams()
    prob = GaitProblem.of(p)

    def Pi(omega, n):
        F = np.hstack([np.zeros((n, n)), np.eye(n)])
        return F.conj().T @ F

    mine = Objective("custom-torque", Pi)
    for w, b in [(5.0, 0.3), (13.6, 0.61), (20.0, 1.2)]:
        assert gait_cost(prob, mine, w, b) == pytest.approx(float(cost_curve(prob, "torque", [w], b)[0]), rel=1e-12)
    # and a mixed objective (q and u) is positive and differs
    mixed = Objective("mixed", lambda w, n: np.eye(2 * n))
    assert gait_cost(prob, mixed, 13.6, 0.61) > gait_cost(prob, mine, 13.6, 0.61)


def test_theorem_4_1_ii_optimal_frequency_falls_to_zero():
    for base in (TwoLinkParams(), FourLinkParams()):
        ws = [optimal_gait(dataclasses.replace(base, mu=mu), "torque").omega_o for mu in (0.5, 2.0, 5.0, 10.0, 30.0)]
        assert all(a > b for a, b in zip(ws[:-2], ws[1:-1]))
        assert ws[-1] == 0.0  # beyond mu ~ sqrt(2) w_n the optimum is at rest


def test_no_natural_oscillation_is_input_error():
    # a contact spring so stiff that K + G - N has a negative eigenvalue in the mode shape
    with pytest.raises(InputError, match="sigma"):
        natural_oscillation(TwoLinkParams(g_o=0.1, k_o=1e-3, gamma=1e5))
    # four-link with no consistent beta
    with pytest.raises(InputError, match="no real eigenpair|sigma"):
        natural_oscillation(FourLinkParams(g_o=0.1, k_o=1e-3, gamma=1e6))


def test_knee_relay_in_the_describing_function_destroys_beta_061():
    """Why eq. 4 leaves T_k out: with the relay's describing function no beta near 0.61 survives."""
    p = FourLinkParams()
    # restoring sign: no consistent in-phase mode at all
    with pytest.raises(InputError):
        natural_oscillation(p, knee_sign=-1.0)
    # printed sign: the only fixed point has the thigh swinging twice the shank
    nat = natural_oscillation(p, knee_sign=+1.0)
    assert nat.beta_n > 1.5


def test_objective_from_filter_matches_builtin_rate_and_optimises():
    """Lemma 7.1 route: F(s) = [0, sI], Phi = I is Table II's torque rate."""
    p = FourLinkParams()
    n = 4
    rate = Objective.from_filter("rate", lambda s, n: np.hstack([np.zeros((n, n)), s * np.eye(n)]), np.eye(n),
                                 trivial_at_zero=True)
    prob = GaitProblem.of(p)
    for w, b in [(4.0, 0.5), (13.6, 0.61)]:
        assert gait_cost(prob, rate, w, b) == pytest.approx(gait_cost(prob, TORQUE_RATE, w, b), rel=1e-12)
    g_custom = optimal_gait(p, rate, beta_grid=10)
    g_builtin = optimal_gait(p, "torque-rate", beta_grid=10)
    assert g_custom.omega_o == pytest.approx(g_builtin.omega_o, rel=1e-6)
    assert g_custom.beta_o == pytest.approx(g_builtin.beta_o, abs=1e-5)
    with pytest.raises(InputError):
        Objective.from_filter("bad", lambda s, n: np.eye(2 * n), np.array([[0, 1], [0, 0]]))
