"""Property checks over random parameters (hypothesis; few examples, fast)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitforge.errors import InputError
from gaitforge.oscillation.describing_function import contact_df_full_stance, describing_matrix
from gaitforge.oscillation.natural_oscillation import natural_oscillation
from gaitforge.oscillation.optimal_gait import TORQUE, GaitProblem, gait_cost
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams, make_params


@settings(max_examples=25, deadline=None)
@given(frac=st.floats(0.05, 0.99), eps=st.floats(0.01, 0.2), gamma=st.floats(100.0, 1e5), length=st.floats(0.3, 2.0))
def test_df_fft_equals_bessel_closed_form(frac, eps, gamma, length):
    p = TwoLinkParams(m=5.0, l=length, eps=eps, gamma=gamma, alpha=0.5)
    a = frac * math.acos(1 - eps)
    N = describing_matrix(p, np.array([a, -a], dtype=complex))[0, 0]
    ref = contact_df_full_stance(a, gamma, length, eps)
    assert abs(N - ref) <= 2e-5 * abs(ref) + 1e-9


@settings(max_examples=15, deadline=None)
@given(k=st.floats(100.0, 800.0), m1=st.floats(0.5, 4.0), mu0=st.just(0.0))
def test_theorem_4_1_i_holds_across_four_link_models(k, m1, mu0):
    p = FourLinkParams(k_o=k, m1=m1, mu=mu0)
    try:
        nat = natural_oscillation(p)
    except InputError:
        return  # no natural oscillation for this model: nothing to check
    c = gait_cost(GaitProblem.of(p), TORQUE, nat.omega_n, nat.beta_n)
    assert c <= 1e-20 * (k * p.alpha) ** 2


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(["m", "l", "eps", "gamma", "k_o", "g_o", "alpha"]),
       value=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))))
def test_non_physical_parameters_are_input_errors(name, value):
    with pytest.raises(InputError):
        make_params("two-link", {name: value})
