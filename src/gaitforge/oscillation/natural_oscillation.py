"""Natural oscillation (Khan & Chen, Definition 3.1, eq. 5).

``(K_o + G_o - N(α, β_n)) z_n = σ J z_n`` with ``σ = ω_n²`` real and ``z_n`` of the mode shape
``α[1, -1]`` (two-link) or ``α[1, β_n, -β_n, -1]`` (four-link). For the four-link model
``β_n`` is a fixed point: the ``β`` used to build ``N`` is the ``β`` of the eigenvector
returned. We find it by bracketing the residual ``β_eig(β) - β`` on a grid and refining with
Brent's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize

from ..errors import InputError
from .describing_function import DEFAULT_SAMPLES, describing_matrix
from .models import linear_matrices, mode_shape
from .params import Params, TwoLinkParams

SHAPE_TOL = 1e-6


@dataclass(frozen=True)
class NaturalOscillation:
    """Result of eq. 5. ``z`` is scaled so that ``z[0] = alpha``."""

    omega_n: float
    sigma: float
    beta_n: float | None
    z: np.ndarray
    N: np.ndarray
    residual: float
    """``‖(K+G-N - σJ) z‖ / ‖(K+G) z‖``: how well ``z`` solves eq. 5 (round-off when found)."""

    def four_link_beta(self) -> float:
        """``β_n`` of a four-link mode; the two-link mode ``[1, -1]`` has none (ValueError)."""
        if self.beta_n is None:
            raise ValueError("the two-link natural oscillation has no beta (its mode shape is [1, -1])")
        return self.beta_n


def stiffness(p: Params, beta: float | None = None, samples: int = DEFAULT_SAMPLES, knee_sign: float = 0.0):
    """``(J, K_o + G_o - N, N)`` with ``N`` evaluated on the mode shape of ``beta``.

    ``knee_sign`` (four-link only) adds the describing function of the knee relay ``T_k``
    (``+1`` as printed, ``-1`` restoring; FFT of the exact relay, split onto the shank entries).
    The default ``0`` leaves ``T_k`` out of eq. 4, as the paper's ``β_n = 0.61`` implies.
    """
    J, K, G = linear_matrices(p)
    z = mode_shape(p, beta).astype(complex)
    N = describing_matrix(p, z, samples)
    if knee_sign and not isinstance(p, TwoLinkParams):
        from .describing_function import first_harmonic
        from .models import knee_torque

        T = first_harmonic(lambda q, v: knee_torque(p, q, sign=knee_sign), z, samples)
        N = N + np.diag([T[0] / z[0], 0.0, 0.0, T[3] / z[3]])
    return J, K + G - N, N


def shaped_eigenpairs(p: Params, beta: float | None = None, samples: int = DEFAULT_SAMPLES, knee_sign: float = 0.0):
    """Real eigenpairs ``(σ, v)`` of eq. 5's pencil whose ``v`` has the required mode shape.

    Shape: ``v ∝ [1, -1]`` (two-link) or ``v ∝ [1, b, -b, -1]`` with ``b > 0`` (four-link).
    Returned ``v`` are scaled to ``v[0] = 1``. Returns a list of ``(σ, b or None, v)``.
    """
    J, S, N = stiffness(p, beta, samples, knee_sign)
    if np.max(np.abs(S.imag)) > 1e-9 * np.max(np.abs(S.real)):
        w, V = linalg.eig(S, J)
    else:
        w, V = linalg.eigh(S.real, J)
    out: list[tuple[float, float | None, np.ndarray]] = []
    for k in range(len(w)):
        v = np.asarray(V[:, k], dtype=complex)
        if abs(v[0]) < 1e-12 * np.linalg.norm(v):
            continue
        v = v / v[0]
        if abs(np.imag(w[k])) > 1e-9 * max(1.0, abs(w[k])) or np.max(np.abs(v.imag)) > SHAPE_TOL:
            continue
        v = v.real
        sig = float(np.real(w[k]))
        if isinstance(p, TwoLinkParams):
            if abs(v[1] + 1) < SHAPE_TOL:
                out.append((sig, None, v))
        else:
            b = v[1]
            if abs(v[3] + 1) < SHAPE_TOL and abs(v[2] + b) < SHAPE_TOL and b > 0:
                out.append((sig, float(b), v))
    return out


def _beta_of(p: Params, beta: float, samples: int, knee_sign: float = 0.0) -> float:
    """The eigenvector's ``β`` for ``N(α, β)``; ``nan`` if no pair of the shape exists."""
    pairs = shaped_eigenpairs(p, beta, samples, knee_sign)
    if not pairs:
        return float("nan")
    # one in-phase antisymmetric mode exists; if several, take the one closest to the input β
    return min(pairs, key=lambda s: abs(s[1] - beta))[1]


def natural_oscillation(
    p: Params,
    beta_range: tuple[float, float] = (0.05, 3.0),
    grid: int = 24,
    samples: int = DEFAULT_SAMPLES,
    knee_sign: float = 0.0,
) -> NaturalOscillation:
    """Natural frequency and mode shape of eq. 5 (Definition 3.1).

    Raises :class:`~gaitforge.errors.InputError` when no real eigenpair of the required shape
    with ``σ > 0`` exists (the model cannot oscillate naturally).

    >>> from gaitforge.oscillation.params import TwoLinkParams
    >>> nat = natural_oscillation(TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.7))
    >>> round(nat.omega_n, 3)
    9.897
    """
    if isinstance(p, TwoLinkParams):
        beta = None
    else:
        betas = np.geomspace(*beta_range, grid)
        res = np.array([_beta_of(p, b, samples, knee_sign) - b for b in betas])
        ok = np.isfinite(res)
        roots = []
        for a in range(grid - 1):
            if ok[a] and ok[a + 1] and res[a] * res[a + 1] <= 0:
                roots.append(
                    optimize.brentq(lambda b: _beta_of(p, b, samples, knee_sign) - b, betas[a], betas[a + 1],
                                    xtol=1e-12, rtol=1e-12)
                )
        if not roots:
            raise InputError(
                f"{p.name}: no real eigenpair of the shape alpha[1, beta, -beta, -1] with a consistent beta "
                f"in {beta_range} (no natural oscillation for these parameters)"
            )
        beta = roots[0]
    pairs = shaped_eigenpairs(p, beta, samples, knee_sign)
    if beta is not None:
        pairs = [min(pairs, key=lambda s: abs(s[1] - beta))] if pairs else []
    if not pairs:
        raise InputError(f"{p.name}: no real eigenpair of the shape alpha[1, -1] (no natural oscillation)")
    sigma, _, v = pairs[0]
    if sigma <= 0:
        raise InputError(
            f"{p.name}: the eigenvalue of the required mode shape is sigma={sigma:.4g} <= 0 "
            "(gravity and springs cannot hold a natural oscillation)"
        )
    J, S, N = stiffness(p, beta, samples, knee_sign)
    z = mode_shape(p, beta)
    r = np.linalg.norm((S - sigma * J) @ z) / np.linalg.norm((S + N) @ z)
    return NaturalOscillation(float(np.sqrt(sigma)), float(sigma), beta, z, N, float(r))
