"""Optimal sinusoidal gait (Khan & Chen, section IV, eq. 6–13, Lemma 4.1, Theorem 4.1).

For a fixed amplitude ``α`` the gait ``q = Re[z e^{jωt}]``, ``z = α[1, β, -β, -1]`` needs the
input phasor (eq. 11) ``û = (K_o + G_o - N(α, β) + jωμJ - ω²J) z``. A quadratic objective
``(1/T)∫ [q; u]ᵀ Π [q; u] dt`` averages by Lemma 7.1 to ``½ [z; û]* Π(jω) [z; û]`` for any
Hermitian ``Π(jω) = F(-jω)ᵀ Φ F(jω)``; Table II's input torque (``Π = diag(0, I)``) and torque
rate (``Π = diag(0, ω² I)``) are built in. ``N`` does not depend on ``ω`` (the switch
``c(q')`` sees only the sign of ``q'``), so for each ``β`` one describing function serves every
frequency.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import optimize

from ..errors import InputError, SolverError
from .describing_function import DEFAULT_SAMPLES, describing_matrix
from .models import linear_matrices, mode_shape
from .params import Params, TwoLinkParams


@dataclass(frozen=True)
class Objective:
    """A Lemma 4.1 objective: ``Pi(omega, n)`` returns the Hermitian ``2n×2n`` ``Π(jω)``.

    ``trivial_at_zero`` marks objectives whose value vanishes at ``ω = 0`` for every gait (the
    torque rate); their optimum is the lowest *interior* local minimum, as in the paper.
    """

    name: str
    Pi: Callable[[float, int], np.ndarray]
    trivial_at_zero: bool = False

    @classmethod
    def from_filter(cls, name: str, F: Callable[[complex, int], np.ndarray], Phi, trivial_at_zero: bool = False):
        """``Π(jω) = F(-jω)ᵀ Φ F(jω)`` from a transfer matrix ``F(s, n)`` acting on ``[q; u]`` (Lemma 7.1).

        >>> rate = Objective.from_filter("rate", lambda s, n: np.hstack([np.zeros((n, n)), s * np.eye(n)]), np.eye(2))
        >>> np.real(np.diag(rate.Pi(3.0, 2))).tolist()
        [0.0, 0.0, 9.0, 9.0]
        """
        Phi = np.asarray(Phi, dtype=complex)
        if not np.allclose(Phi, Phi.conj().T):
            raise InputError(f"objective {name}: Phi must be Hermitian")

        def Pi(omega: float, n: int) -> np.ndarray:
            return np.asarray(F(-1j * omega, n)).T @ Phi @ np.asarray(F(1j * omega, n))

        return cls(name, Pi, trivial_at_zero)


def _torque_pi(omega: float, n: int) -> np.ndarray:
    Pi = np.zeros((2 * n, 2 * n), dtype=complex)
    Pi[n:, n:] = np.eye(n)
    return Pi


def _torque_rate_pi(omega: float, n: int) -> np.ndarray:
    # F(s) = [0, sI]: Π(jω) = F(-jω)ᵀ F(jω) = ω² on the input block
    Pi = np.zeros((2 * n, 2 * n), dtype=complex)
    Pi[n:, n:] = omega**2 * np.eye(n)
    return Pi


TORQUE = Objective("torque", _torque_pi)
TORQUE_RATE = Objective("torque-rate", _torque_rate_pi, trivial_at_zero=True)
OBJECTIVES = {o.name: o for o in (TORQUE, TORQUE_RATE)}


def get_objective(name: str | Objective) -> Objective:
    if isinstance(name, Objective):
        return name
    try:
        return OBJECTIVES[name]
    except KeyError:
        raise InputError(f"unknown objective {name!r} (choose {' or '.join(OBJECTIVES)})") from None


@dataclass(frozen=True)
class GaitProblem:
    """Eq. 6 with everything that does not depend on ``ω`` evaluated once per ``β``."""

    params: Params
    J: np.ndarray
    S: np.ndarray
    """``K_o + G_o`` (``N`` is added per ``β``)."""

    @classmethod
    def of(cls, p: Params) -> "GaitProblem":
        J, K, G = linear_matrices(p)
        return cls(p, J, K + G)

    def shape_and_n(self, beta: float | None, samples: int = DEFAULT_SAMPLES):
        z = mode_shape(self.params, beta).astype(complex)
        return z, describing_matrix(self.params, z, samples)


def input_phasor(problem: GaitProblem, omega, z, N) -> np.ndarray:
    """Eq. 11: ``û = (K_o+G_o-N + jωμJ - ω²J) z``; ``omega`` may be an array (``û`` then ``(len, n)``)."""
    mu = problem.params.mu
    omega = np.asarray(omega, dtype=float)
    Sz = (problem.S - N) @ z
    Jz = problem.J @ z
    return Sz + (1j * omega[..., None] * mu - omega[..., None] ** 2) * Jz


def cost_from_phasors(objective: Objective, omega: float, z, u) -> float:
    """Lemma 4.1 / 7.1: ``½ [z; û]* Π(jω) [z; û]`` (the period average of the quadratic form)."""
    n = len(z)
    Pi = objective.Pi(float(omega), n)
    if not np.allclose(Pi, Pi.conj().T, atol=1e-12 * max(1.0, np.abs(Pi).max())):
        raise InputError(f"objective {objective.name}: Pi(jw) must be Hermitian")
    w = np.concatenate([z, u])
    return float(0.5 * np.real(w.conj() @ Pi @ w))


def cost_curve(problem: GaitProblem, objective, omegas, beta=None, samples=DEFAULT_SAMPLES) -> np.ndarray:
    """Cost of eq. 6 over an array of frequencies at fixed ``β`` (vectorised for the built-ins)."""
    objective = get_objective(objective)
    z, N = problem.shape_and_n(beta, samples)
    omegas = np.asarray(omegas, dtype=float)
    U = input_phasor(problem, omegas, z, N)
    if objective is TORQUE:
        return 0.5 * np.sum(np.abs(U) ** 2, axis=-1)
    if objective is TORQUE_RATE:
        return 0.5 * omegas**2 * np.sum(np.abs(U) ** 2, axis=-1)
    return np.array([cost_from_phasors(objective, w, z, u) for w, u in zip(omegas, U)])


def gait_cost(problem: GaitProblem, objective, omega: float, beta=None, samples=DEFAULT_SAMPLES) -> float:
    """Cost of one gait ``(ω, β)`` through the general Lemma 4.1 route (any ``Π``)."""
    objective = get_objective(objective)
    z, N = problem.shape_and_n(beta, samples)
    u = input_phasor(problem, omega, z, N)
    return cost_from_phasors(objective, omega, z, u)


def stationary_frequency(problem: GaitProblem, beta=None, samples=DEFAULT_SAMPLES) -> float:
    """Closed-form torque optimum over ``ω`` at fixed ``β`` (``0`` if the stationary ``ω²`` < 0).

    ``½‖(A - ω²J)z‖² + ½ω²μ²‖Jz‖²`` (``A = K_o+G_o-N`` real) is a quadratic in ``w = ω²`` with
    minimiser ``w = Re⟨Jz, Az⟩/‖Jz‖² - μ²/2``: Theorem 4.1 (i) at ``μ = 0`` and (ii) as ``μ`` grows.
    """
    z, N = problem.shape_and_n(beta, samples)
    Az = (problem.S - N) @ z
    Jz = problem.J @ z
    w = float(np.real(np.vdot(Jz, Az)) / np.real(np.vdot(Jz, Jz)) - problem.params.mu**2 / 2)
    return float(np.sqrt(w)) if w > 0 else 0.0


@dataclass(frozen=True)
class OptimalGait:
    """The optimum of eq. 6: continuous ``omega_o``, ``beta_o``, ``cost``, and the grid values."""

    objective: str
    omega_o: float
    beta_o: float | None
    cost: float
    u_hat: np.ndarray
    z: np.ndarray
    omega_grid: float
    """Best point of a 0.1 rad/s frequency sweep (how the paper's Table III reads)."""
    beta_grid: float | None
    cost_grid: float
    trivial_zero: bool
    """True when ``ω = 0`` is another (trivial) optimum with zero cost (torque rate)."""


def _local_minima(values: np.ndarray, interior_only: bool) -> list[int]:
    idx = [i for i in range(1, len(values) - 1) if values[i] <= values[i - 1] and values[i] <= values[i + 1]]
    if not interior_only:
        if values[0] <= values[1]:
            idx.append(0)
        if values[-1] <= values[-2]:
            idx.append(len(values) - 1)
    return idx


def _best_frequency(prob, obj, z, N, w0, step, w_min, w_max):
    """Brent's method over ω at a fixed mode shape, in a window re-centred until interior.

    The window keeps the torque rate away from its trivial zero at ``ω = 0``.
    """

    def cost(w):
        u = input_phasor(prob, w, z, N)
        return cost_from_phasors(obj, w, z, u) if obj not in (TORQUE, TORQUE_RATE) else float(
            0.5 * np.sum(np.abs(u) ** 2) * (w * w if obj is TORQUE_RATE else 1.0))

    w = float(w0)
    for _ in range(200):
        lo, hi = max(w_min, w - 3 * step), min(w_max, w + 3 * step)
        r = optimize.minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-11})
        w, c = float(r.x), float(r.fun)
        for edge in (lo, hi):  # bounded Brent never lands on a bound: check them
            if abs(w - edge) < 1e-6 and cost(edge) <= c:
                w, c = edge, cost(edge)
        if not ((w - lo < 1e-8 and lo > w_min) or (hi - w < 1e-8 and hi < w_max)):
            return w, c
    raise SolverError("frequency optimisation did not settle in a basin", status="window limit")


def _polish(prob, obj, w0, b0, step, w_min, w_max, db, beta_range, samples):
    """Continuous optimum over ``(ω, β)``: Brent over ``β`` of the Brent optimum over ``ω``.

    ``N`` depends on ``β`` only, so each outer evaluation costs one describing function and the
    inner search only small matrix products.
    """
    memo = {}

    def inner(b):
        z, N = prob.shape_and_n(float(b), samples)
        w, c = _best_frequency(prob, obj, z, N, memo.get("w", w0), step, w_min, w_max)
        memo["w"] = w
        memo[float(b)] = (w, c)
        return c

    b = float(b0)
    for _ in range(50):
        lo, hi = max(beta_range[0], b - 2 * db), min(beta_range[1], b + 2 * db)
        r = optimize.minimize_scalar(inner, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
        if not r.success:
            raise SolverError("mode-shape optimisation failed", status=str(r.message))
        b = float(r.x)
        if not ((b - lo < 1e-7 and lo > beta_range[0]) or (hi - b < 1e-7 and hi < beta_range[1])):
            break
    else:
        raise SolverError("mode-shape optimisation did not settle in a basin", status="window limit")
    inner(b)
    w, c = memo[b]
    return w, b, c


def _grid_value(prob, obj, omega_o, beta_o, step, beta_range, samples):
    """Best point of the ``step`` frequency grid next to the continuous optimum.

    For each grid frequency the cost is minimised over ``β`` (the paper sweeps ``β`` too) and
    ``β`` is then rounded to the two digits the paper prints.
    """
    k = np.floor(omega_o / step)
    cands = [w for w in (np.array([k - 1, k, k + 1, k + 2]) * step) if w >= 0]
    best = None
    for w in cands:
        if beta_o is None:
            b, c = None, float(cost_curve(prob, obj, [w], None, samples)[0])
        else:
            r = optimize.minimize_scalar(
                lambda b, w=w: float(cost_curve(prob, obj, [w], b, samples)[0]), bounds=beta_range, method="bounded"
            )
            b = float(np.round(r.x, 2))
            c = float(cost_curve(prob, obj, [w], b, samples)[0])
        if obj.trivial_at_zero and w == 0:
            continue
        if best is None or c < best[2]:
            best = (float(np.round(w, 10)), b, c)
    return best


def _best_grid_point(p, obj, surface, omega_max):
    """``(β index, ω index)`` of the lowest local minimum on the sweep (interior only for the torque rate)."""
    best = None
    for bi, row in enumerate(surface):
        for i in _local_minima(row, interior_only=obj.trivial_at_zero):
            if best is None or row[i] < surface[best[0], best[1]]:
                best = (bi, i)
    if best is None:
        raise SolverError(f"{p.name}: no interior local minimum of the {obj.name} cost below omega={omega_max}")
    return best


def _polish_two_link(p, prob, obj, omegas, wi, surface, samples):
    """Brent's method on ``ω`` between the sweep's neighbours of grid point ``wi``."""
    if wi == 0:
        return 0.0, float(surface[0, 0])
    res = optimize.minimize_scalar(
        lambda w: float(cost_curve(prob, obj, [w], None, samples)[0]),
        bounds=(omegas[wi - 1], omegas[min(wi + 1, len(omegas) - 1)]),
        method="bounded",
        options={"xatol": 1e-10},
    )
    if not res.success:
        raise SolverError(f"{p.name}: frequency optimisation failed", status=str(res.message))
    return float(res.x), float(res.fun)


def optimal_gait(
    p: Params,
    objective="torque",
    omega_max: float = 40.0,
    grid_step: float = 0.1,
    beta_range: tuple[float, float] = (0.05, 2.0),
    beta_grid: int = 40,
    samples: int = DEFAULT_SAMPLES,
) -> OptimalGait:
    """Optimum of eq. 6 over ``(ω, β)`` (two-link: over ``ω``): a 0.1 rad/s sweep, then SciPy.

    The sweep locates the basin (and gives the paper-style grid value); Brent's method
    (``scipy.optimize.minimize_scalar``) polishes it to the continuous optimum: over ``ω``
    (two-link), or nested over ``β`` and ``ω`` (four-link). For
    the torque rate the trivial zero-cost ``ω = 0`` is excluded and the lowest interior local
    minimum is returned, as in the paper.

    >>> from gaitforge.oscillation.params import TwoLinkParams
    >>> g = optimal_gait(TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.7))
    >>> round(g.omega_o, 3), round(g.omega_grid, 1)
    (9.891, 9.9)
    """
    obj = get_objective(objective)
    prob = GaitProblem.of(p)
    omegas = np.arange(0.0, omega_max + grid_step / 2, grid_step)
    two = isinstance(p, TwoLinkParams)
    beta_values = np.linspace(*beta_range, beta_grid)
    betas: list[float | None] = [None] if two else [float(b) for b in beta_values]
    surface = np.array([cost_curve(prob, obj, omegas, b, samples) for b in betas])
    bi, wi = _best_grid_point(p, obj, surface, omega_max)
    w_min = grid_step if obj.trivial_at_zero else 0.0
    if two:
        omega_o, cost = _polish_two_link(p, prob, obj, omegas, wi, surface, samples)
        beta_o = None
    else:
        omega_o, beta_o, cost = _polish(prob, obj, omegas[wi], float(beta_values[bi]), grid_step, w_min, omega_max,
                                        float(beta_values[1] - beta_values[0]), beta_range, samples)
    grid_w, bgrid, grid_cost = _grid_value(prob, obj, omega_o, beta_o, grid_step, beta_range, samples)
    z, N = prob.shape_and_n(beta_o, samples)
    u = input_phasor(prob, omega_o, z, N)
    return OptimalGait(obj.name, omega_o, beta_o, cost, u, z.real, grid_w, bgrid, grid_cost, obj.trivial_at_zero)
