"""Periodic gaits by shooting on the stride map, and their Floquet multipliers.

A periodic gait is a fixed point ``x* = P(x*)`` of the stride map ``P`` on a Poincaré section
(the start of the contact sequence's first phase; for the passive walkers just after heel
strike and the leg swap). It is found by Newton's method on ``F(x) = P(x) - x``: full Newton
steps while each halves the residual (two or three stride evaluations from a continuation
predictor), else the globalised Newton of MINPACK's hybrid method (``scipy.optimize.root``,
``method="hybr"``) from the guess; the Jacobian ``DP`` is taken by central finite
differences of whole simulated steps (which keeps any controller, event and impact inside the
derivative; the step of ``h`` = 1e-6 against the integrator's 1e-11 tolerance gives about
eight correct digits of ``DP``; ``tests/hybrid`` checks it against Garcia et al.'s closed-form
limit map's derivative).

Floquet multipliers (the eigenvalues of the linearised stride map) are those of ``DP``
restricted to the section's tangent space. The section coordinates already leave out the
trivial directions of the full state: the base position (a shift along the ground is a
symmetry, multiplier 1, and the height follows from the stance foot on the ground), the base
velocity (the stance foot at rest) and frozen coordinates (the walkers' decoupled hip rotor,
multiplier 1). What remains is one more trivial direction per *section constraint*: every
stride ends with the new swing foot on the ground, so ``DP`` maps into the tangent space
``T`` of those constraints and has an eigenvalue 0 per constraint (a perturbation off the
section is removed in one step). With ``T`` an orthonormal basis, the multipliers are the
eigenvalues of ``T^T DP T``. The gait is (locally, orbitally) stable iff all ``|lambda| < 1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import null_space
from scipy.optimize import root

from gaitforge.errors import SolverError
from gaitforge.hybrid.simulate import StepResult


class NoGaitFound(SolverError):
    """The shooting found no periodic gait; the message says why (exit code 1)."""


def stride_jacobian(stride: Callable, x, h: float = 1e-6, fx=None) -> np.ndarray:
    """Central finite-difference Jacobian (dim, dim) of ``stride`` at ``x`` (relative steps
    ``h * max(1, |x_i|)``); NaNs where a perturbed step failed."""
    x = np.asarray(x, float)
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h * max(1.0, abs(x[i]))
        cols.append((stride(x + e) - stride(x - e)) / (2 * e[i]))
    return np.array(cols).T


def restricted_multipliers(J: np.ndarray, constraint_rows: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of ``T^T J T`` with ``T`` an orthonormal basis of the null space of the
    section constraints' gradient rows (k, dim); ``None`` or no rows: of ``J`` itself.

    Returns ``(multipliers, T)``, the multipliers sorted by decreasing modulus.
    """
    if constraint_rows is None or len(constraint_rows) == 0:
        T = np.eye(J.shape[0])
    else:
        T = null_space(np.atleast_2d(constraint_rows))
    lam = np.linalg.eigvals(T.T @ J @ T)
    return lam[np.argsort(-np.abs(lam), kind="stable")], T


class HasMultipliers:
    """``max_abs_multiplier`` and ``stable`` (all |λ| < 1) of a class with ``multipliers``."""

    multipliers: np.ndarray

    @property
    def max_abs_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers)))

    @property
    def stable(self) -> bool:
        return self.max_abs_multiplier < 1.0


@dataclass(frozen=True)
class PeriodicGait(HasMultipliers):
    """A fixed point of a stride map with its linearisation.

    ``x`` the section coordinates, ``step`` the simulated step from it, ``jacobian`` ``DP``
    (dim, dim), ``multipliers`` the Floquet multipliers on the section (sorted by modulus),
    ``residual`` ``max |P(x) - x|``, ``nfev`` the number of stride-map evaluations.
    """

    x: np.ndarray
    step: StepResult
    jacobian: np.ndarray
    multipliers: np.ndarray
    residual: float
    nfev: int

    @property
    def step_time(self) -> float:
        return self.step.step_time

    @property
    def step_length(self) -> float:
        return self.step.step_length


class _Counted:
    """A stride map that counts its evaluations and remembers the last failure."""

    def __init__(self, stride):
        self.stride, self.n, self.failure = stride, 0, None

    def __call__(self, x):
        self.n += 1
        res = self.stride.step(x)
        if not res.ok:
            self.failure = res.reason
            return np.full(len(x), np.nan)
        return self.stride.coordinates_after(res)


def _jacobian_route(stride, method: str):
    """``x -> (P(x), DP(x), reason)`` by the variational equations or finite differences."""
    if method == "variational":
        return stride.linearised
    if method != "fd":
        raise ValueError(f"unknown Jacobian method {method!r} (use 'variational' or 'fd')")

    def fd(x, h=1e-6):
        f = _Counted(stride)
        px = f(x)
        if not np.all(np.isfinite(px)):
            return px, np.full((len(x), len(x)), np.nan), f.failure
        J = stride_jacobian(f, x, h)
        return px, J, "" if np.all(np.isfinite(J)) else f"a perturbed step failed ({f.failure})"
    return fd


def find_periodic_gait(stride, guess, *, tol: float = 1e-10, xtol: float = 1e-8,
                       method: str = "variational",
                       maxfev: int = 100) -> PeriodicGait:
    """Newton shooting for a fixed point of ``stride`` from ``guess``.

    Parameters
    ----------
    stride : a stride map with ``step(x) -> StepResult``, ``coordinates_after(result)``,
        ``constraint_rows(x)`` and (for ``method="variational"``) ``linearised(x)``
        (see :class:`gaitforge.hybrid.section.StrideMap`)
    guess : (dim,) section coordinates
    tol : accepted ``max |P(x) - x|``
    method : ``"variational"`` (exact Jacobian, torques depending on time only) or ``"fd"``
        (central differences, any controller)

    Raises
    ------
    NoGaitFound
        The first step fails (with the reason: fell at t = ...), or Newton does not converge.
    """
    x0 = np.asarray(guess, float)
    first = stride.step(x0)
    if not first.ok:
        raise NoGaitFound(f"the step from the initial guess failed: {first.reason}")
    route, calls, failure = _jacobian_route(stride, method), [0], [""]

    last_J: list[np.ndarray | None] = [None]

    def fun(x):
        # a failed step gives MINPACK a large finite residual (it then shortens its step)
        # rather than NaNs, which it would propagate into the next iterate
        calls[0] += 1
        if np.all(np.isfinite(x)):
            px, J, why = route(x)
            failure[0] = why or failure[0]
            if np.all(np.isfinite(px)) and np.all(np.isfinite(J)):
                last_J[0] = J - np.eye(len(x))
                return px - x, last_J[0]
        big = np.full(len(x), 1e3)
        return big, last_J[0] if last_J[0] is not None else -np.eye(len(x))

    x = _newton_steps(fun, x0, tol)
    J_last = last_J[0]  # set whenever Newton converged: it needs a step that succeeded
    if x is not None and J_last is not None:
        return _gait(stride, x, J_last + np.eye(len(x)), calls[0])
    sol = root(fun, x0, jac=True, method="hybr", options={"xtol": xtol, "maxfev": maxfev})
    x = sol.x
    if not np.all(np.isfinite(x)):
        raise NoGaitFound(f"Newton's method diverged ({failure[0] or sol.message.strip()})")
    px, J, why = route(x)
    r = px - x
    if not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
        raise NoGaitFound(f"Newton's method left the region where a step succeeds ({why or failure[0]})")
    if np.max(np.abs(r)) > tol:
        raise NoGaitFound(f"Newton's method did not converge: |P(x) - x| = {np.max(np.abs(r)):.2e} "
                          f"after {calls[0]} steps ({' '.join(sol.message.split())})")
    return _gait(stride, x, J, calls[0] + 1)


def _newton_steps(fun, x, tol: float, max_steps: int = 8):
    """Full Newton steps while each at least halves the residual; the converged point, or
    None (then MINPACK's globalised hybrid method takes over from the start)."""
    r, A = fun(x)
    for _ in range(max_steps):
        if np.max(np.abs(r)) < tol:  # the last evaluation was at x: its Jacobian is current
            return x
        x_new = x - np.linalg.solve(A, r)
        r_new, A_new = fun(x_new)
        if not np.max(np.abs(r_new)) < 0.5 * np.max(np.abs(r)):
            return None
        x, r, A = x_new, r_new, A_new
    return None


def _gait(stride, x, J, nfev) -> PeriodicGait:
    step = stride.step(x)
    if not step.ok:
        raise NoGaitFound(f"the step failed: {step.reason}")
    lam, _ = restricted_multipliers(J, stride.constraint_rows(x))
    r = float(np.max(np.abs(stride.coordinates_after(step) - x)))
    return PeriodicGait(x, step, J, lam, r, nfev + 1)


def linearise(stride, x, method: str = "variational") -> PeriodicGait:
    """The Jacobian and Floquet multipliers of ``stride`` at ``x`` (a fixed point or not)."""
    x = np.asarray(x, float)
    px, J, why = _jacobian_route(stride, method)(x)
    if not np.all(np.isfinite(J)):
        raise NoGaitFound(f"the Jacobian is undefined: {why}")
    return _gait(stride, x, J, 1)
