"""Describing function of the contact torque (Khan & Chen, section III, eq. 4).

For a sinusoid ``q(t) = Re[q̂ e^{jωt}]`` the exact torque ``T_c(q, q')`` is periodic; its
first Fourier harmonic ``Re[T̂ e^{jωt}]`` defines the (complex, possibly hysteretic)
describing function. ``c(q')`` depends only on the sign of ``q'``, so ``T̂`` does not depend on
``ω``. The fundamental is computed by NumPy's real FFT of the torque sampled over one period.

Only ``N q̂ = T̂`` enters eq. 5 and eq. 11–13. We split the fundamental *diagonally*: the
torque on ``q_i`` is attributed to ``q_i`` itself, ``N_ii = T̂_i / q̂_i`` (see
``docs/khan_chen.md`` for why; other splits change the other eigenvalues, not ``ω_n``, ``β_n``
or the optimum).
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, optimize, special

from .models import contact_coordinates, contact_force, contact_torque, foot_height
from .params import Params, TwoLinkParams

DEFAULT_SAMPLES = 2048


def first_harmonic(torque, qhat, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Complex fundamental ``T̂`` of ``torque(q, q'/ω)`` along ``q = Re[q̂ e^{jθ}]``.

    ``torque`` maps arrays ``(n, M)`` of positions and velocities (per unit ω) to torques
    ``(n, M)``. Samples sit at the mid-points ``θ_k = 2π (k + ½)/M`` so that no sample lands on
    a turning point, where ``c(q')`` switches.

    >>> T = first_harmonic(lambda q, v: 3.0 * q + 2.0 * v, np.array([1.0 + 0j]))
    >>> np.round(T, 12).tolist()
    [(3+2j)]
    """
    qhat = np.asarray(qhat, dtype=complex)
    theta = 2 * np.pi * (np.arange(samples) + 0.5) / samples
    rot = np.exp(1j * theta)
    q = np.real(qhat[:, None] * rot[None, :])
    v = np.real(1j * qhat[:, None] * rot[None, :])
    T = np.asarray(torque(q, v), dtype=float)
    # rfft's bin 1 is sum T_k e^{-2πik/M}; undo the half-sample shift of the grid
    return 2.0 / samples * np.fft.rfft(T, axis=-1)[..., 1] * np.exp(-1j * np.pi / samples)


def contact_fundamental(p: Params, qhat, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """``T̂_c`` for the phasor ``q̂`` (FFT route)."""
    return first_harmonic(lambda q, v: contact_torque(p, q, v), qhat, samples)


def describing_matrix(p: Params, qhat, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """``N`` with ``N q̂ = T̂_c``, split diagonally (``N_ii = T̂_i/q̂_i``), complex ``n×n``.

    >>> p = TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.2)
    >>> N = describing_matrix(p, np.array([0.2, -0.2]))
    >>> bool(abs(N[0, 0] - contact_df_full_stance(0.2, p.gamma, p.l, p.eps)) < 1e-9)
    True
    """
    qhat = np.asarray(qhat, dtype=complex)
    T = contact_fundamental(p, qhat, samples)
    N = np.zeros((qhat.size, qhat.size), dtype=complex)
    for i, _ in contact_coordinates(p):
        if qhat[i] != 0:
            N[i, i] = T[i] / qhat[i]
    return N


def contact_fundamental_quad(p: Params, qhat) -> np.ndarray:
    """``T̂_c`` by adaptive quadrature over the stance window (independent route to the FFT).

    Integrates ``(1/π) ∫ T(θ) e^{-jθ} dθ`` with ``scipy.integrate.quad`` on sub-intervals cut at
    the switch instants of ``c(q')`` and at the edges of the contact zone, located by ``brentq``.
    """
    qhat = np.asarray(qhat, dtype=complex)
    out = np.zeros(qhat.size, dtype=complex)
    for i, j in contact_coordinates(p):
        cuts = _switch_angles(p, qhat, i, j)

        def torque_i(theta, i=i):
            q, v = _phasor_state(qhat, theta)
            return contact_torque(p, q, v)[i]

        re, im = (_piecewise_integral(torque_i, weight, cuts) for weight in (np.cos, np.sin))
        out[i] = (re - 1j * im) / np.pi
    return out


def _phasor_state(qhat: np.ndarray, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """``q = Re[q̂ e^{jθ}]`` and ``q' / ω = Re[j q̂ e^{jθ}]``, each of shape ``(n,)``."""
    rot = np.exp(1j * theta)
    return np.real(qhat * rot), np.real(1j * qhat * rot)


def _switch_angles(p: Params, qhat: np.ndarray, i: int, j: int) -> np.ndarray:
    """Sorted phases in ``[0, 2π]`` where contact ``(i, j)`` switches: ``q_i' = 0`` or the foot
    crosses the spring's edge ``h = ε l``; located by ``brentq`` between the sign changes on a
    0.5° grid."""

    def kinks(theta):
        q, v = _phasor_state(qhat, theta)
        return v[i], foot_height(p, q[i], q[j]) - p.eps * p.l

    grid = np.linspace(0, 2 * np.pi, 721)
    vals = np.array([kinks(t) for t in grid])
    cuts = [0.0, 2 * np.pi]
    for col in range(2):
        s = vals[:, col]
        for a in np.nonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0)[0]:
            cuts.append(optimize.brentq(lambda t, col=col: kinks(t)[col], grid[a], grid[a + 1], xtol=1e-14))
    return np.unique(cuts)


def _piecewise_integral(f, weight, cuts: np.ndarray) -> float:
    """``∫ f(θ) weight(θ) dθ`` over ``[cuts[0], cuts[-1]]``, one ``quad`` per smooth piece."""
    return sum(integrate.quad(lambda t: f(t) * weight(t), a, b, epsabs=1e-12, epsrel=1e-12)[0]
               for a, b in zip(cuts[:-1], cuts[1:]))


def contact_df_full_stance(alpha: float, gamma: float, length: float, eps: float) -> float:
    """Closed form of the two-link describing function when the spring stays compressed.

    If ``alpha <= arccos(1 - eps)`` the foot never leaves the spring while ``c = 1``, so over the
    stance half period ``τ = γ l² sin q (cos q - 1 + ε)``; with ``q = α sin θ`` and
    ``∫₀^{2π} sin(a sin θ) sin θ dθ = 2π J₁(a)`` (half of it in the symmetric stance half),

    ``N(α) = γ l² [J₁(2α)/2 - (1 - ε) J₁(α)] / α``  (real: no phase lag).

    >>> round(contact_df_full_stance(1e-4, 5000.0, 1.0, 0.05), 3)   # → γ l² ε / 2 as α → 0
    125.0
    """
    if alpha > np.arccos(1 - eps):
        raise ValueError("closed form holds only while the foot stays in contact (alpha <= arccos(1-eps))")
    return float(gamma * length**2 * (special.j1(2 * alpha) / 2 - (1 - eps) * special.j1(alpha)) / alpha)


def contact_zone_angle(p: Params) -> float:
    """Two-link leg angle ``q*`` at which the spring just touches, ``l(1 - cos q*) = eps l``."""
    if not isinstance(p, TwoLinkParams):
        raise TypeError("contact_zone_angle is defined for the two-link model")
    return float(np.arccos(1 - p.eps))


def knee_relay_fundamental(F_n: float, amplitude: float) -> complex:
    """Fundamental of the printed knee relay ``s(x)`` for ``x = a sin θ``: ``-j·2F_n/π``.

    The relay is ``F_n`` for half the period whatever the amplitude, so its describing
    function ``2F_n/(π a)`` grows without bound as the knee amplitude shrinks (plus a constant
    ``F_n/2`` the sinusoidal model cannot hold). Used to document why eq. 4 leaves ``T_k`` out.
    """
    return complex(0.0, -2.0 * F_n / np.pi) if amplitude > 0 else 0j


__all__ = [
    "first_harmonic",
    "contact_fundamental",
    "describing_matrix",
    "contact_fundamental_quad",
    "contact_df_full_stance",
    "contact_zone_angle",
    "knee_relay_fundamental",
    "contact_force",
]
