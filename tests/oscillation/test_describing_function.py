"""Describing function: FFT route vs Bessel closed form vs adaptive quadrature."""

import numpy as np
import pytest

from gaitforge.oscillation.describing_function import (
    contact_df_full_stance,
    contact_fundamental,
    contact_fundamental_quad,
    contact_zone_angle,
    describing_matrix,
)
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams


@pytest.mark.parametrize("frac", [0.2, 0.6, 0.99])
def test_fft_matches_bessel_closed_form_in_full_stance(frac):
    p = TwoLinkParams()
    a = frac * contact_zone_angle(p)
    N = describing_matrix(p, np.array([a, -a], dtype=complex))
    ref = contact_df_full_stance(a, p.gamma, p.l, p.eps)
    # the c(q') switch makes the torque jump at the turning points: the mid-point FFT rule then
    # converges like 1/M^2 at worst; 2048 samples give ~1e-6 relative, 1e-5 leaves margin
    assert abs(N[0, 0] - ref) <= 1e-5 * abs(ref)
    assert abs(N[1, 1] - ref) <= 1e-5 * abs(ref)
    assert abs(N[0, 0].imag) < 1e-9 * abs(ref)  # symmetric stance window: no phase lag


@pytest.mark.parametrize(
    "p, qhat",
    [
        (TwoLinkParams(), np.array([0.7, -0.7])),
        (TwoLinkParams(), np.array([-0.5j, 0.5j])),
        (FourLinkParams(), 0.789 * np.array([1, 0.61, -0.61, -1.0])),
        (FourLinkParams(), 0.789 * np.exp(0.3j) * np.array([1, 0.4, -0.4, -1.0])),
    ],
)
def test_fft_matches_adaptive_quadrature(p, qhat):
    fft = contact_fundamental(p, qhat.astype(complex))
    quad = contact_fundamental_quad(p, qhat.astype(complex))
    # partial contact window: the torque has kinks (min(), c switch) -> O(1/M^2); 1e-4 relative
    np.testing.assert_allclose(fft, quad, rtol=0, atol=1e-4 * np.abs(quad).max())


def test_df_is_shift_invariant_and_real_for_symmetric_window():
    p = FourLinkParams()
    z = 0.789 * np.array([1, 0.6, -0.6, -1.0], dtype=complex)
    N1 = describing_matrix(p, z)
    N2 = describing_matrix(p, -1j * z)  # q = z sin(wt) instead of z cos(wt)
    np.testing.assert_allclose(N1, N2, atol=1e-10)
    assert np.abs(N1.imag).max() < 1e-10 * np.abs(N1.real).max()


def test_hysteresis_appears_for_asymmetric_phasing():
    """A shank and thigh out of phase move the stance window off the symmetric point: N is complex."""
    p = FourLinkParams()
    z = 0.789 * np.array([1, 0.6 * np.exp(0.8j), -0.6 * np.exp(0.8j), -1.0])
    N = describing_matrix(p, z)
    assert abs(N[0, 0].imag) > 1e-3 * abs(N[0, 0].real)
