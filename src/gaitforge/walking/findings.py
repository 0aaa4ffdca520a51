"""The findings of Hardt et al. (section 6), computed from our sweeps.

* :func:`interior_minimum` — does energy per metre have an interior minimum in speed, where
  (the paper: about 12 m/min, step about 0.1 m)?
* :func:`step_length_fit` — least-squares line step = a + b v (the paper: roughly linear);
* :func:`liftoff_savings` — relative energy saved by the liftoff impulse, per speed;
* :func:`ankle_effect` — relative change from ankle torques, per speed;
* :func:`sensitivity` — the energy curve for several values of one modelling choice (the
  leg-length bound ``r_max``, the knee limit, a cost weight), to find which choice the paper's
  interior minimum depends on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .continuation import better, multistart
from .gait import GaitSolution, SolverCache
from .problem import GaitProblem


@dataclass(frozen=True)
class Minimum:
    """Where a sampled curve is lowest; ``interior`` False when the minimum is at an end."""

    interior: bool
    speed: float
    cost: float
    index: int


def interior_minimum(speeds, costs) -> Minimum:
    """Locate the minimum of ``costs(speeds)``; refine an interior one by a parabola through
    the three lowest neighbouring samples.

    >>> m = interior_minimum([6, 9, 12, 15, 18], [5.0, 3.2, 3.0, 3.4, 4.0])
    >>> m.interior, round(m.speed, 2)
    (True, 11.5)
    """
    v = np.asarray(speeds, float)
    c = np.asarray(costs, float)
    ok = np.isfinite(c)
    v, c = v[ok], c[ok]
    if len(c) == 0:
        return Minimum(False, float("nan"), float("nan"), -1)
    i = int(np.argmin(c))
    if i == 0 or i == len(c) - 1:
        return Minimum(False, float(v[i]), float(c[i]), i)
    a, b, cc = np.polyfit(v[i - 1:i + 2], c[i - 1:i + 2], 2)
    vs = -b / (2 * a) if a > 0 else v[i]
    vs = float(np.clip(vs, v[i - 1], v[i + 1]))
    return Minimum(True, vs, float(np.polyval([a, b, cc], vs)), i)


@dataclass(frozen=True)
class LinearFit:
    intercept: float
    slope: float
    r2: float
    n: int


def step_length_fit(speeds, steps) -> LinearFit:
    """Least-squares line ``step = intercept + slope * speed`` and its R^2.

    >>> f = step_length_fit([10, 20, 30], [0.1, 0.2, 0.3])
    >>> round(f.slope, 6), round(f.r2, 6)
    (0.01, 1.0)
    """
    v = np.asarray(speeds, float)
    s = np.asarray(steps, float)
    ok = np.isfinite(s)
    v, s = v[ok], s[ok]
    slope, intercept = np.polyfit(v, s, 1)
    resid = s - (intercept + slope * v)
    tot = np.sum((s - s.mean()) ** 2)
    return LinearFit(float(intercept), float(slope), float(1 - np.sum(resid**2) / tot) if tot > 0 else 1.0, len(v))


def relative_change(reference, other) -> np.ndarray:
    """(other - reference) / reference, elementwise (NaN where either failed)."""
    r = np.asarray(reference, float)
    o = np.asarray(other, float)
    return (o - r) / r


def liftoff_savings(res, ankle: bool = False) -> np.ndarray:
    """Fraction of energy saved by the liftoff impulse at each sweep speed."""
    return -relative_change(res.costs((False, ankle)), res.costs((True, ankle)))


def ankle_effect(res, liftoff: bool = False) -> np.ndarray:
    """Relative change of energy from allowing ankle torques, at each sweep speed."""
    return relative_change(res.costs((liftoff, False)), res.costs((liftoff, True)))


def set_r_max(problem: GaitProblem, value: float) -> GaitProblem:
    """The problem with the leg-length bound ``bounds.r_max`` set to ``value`` (the default
    modelling choice :func:`sensitivity` varies)."""
    return problem.with_(bounds=dataclasses.replace(problem.bounds, r_max=float(value)))


def sensitivity(base: GaitProblem, values: Sequence[float], speeds: Sequence[float],
                apply: Callable[[GaitProblem, float], GaitProblem] | None = None,
                progress=None, backward: bool = True, starts: int = 2) -> dict:
    """Energy curve ``{value: (speeds, costs, steps)}`` for each value of a modelling choice.

    ``apply(problem, value)`` returns the modified problem; the default is :func:`set_r_max`.
    Each curve is one continuation sweep upward (neighbour start plus one default start) and
    one downward pass, no-liftoff/no-ankle unless ``base`` says otherwise.
    """
    apply = set_r_max if apply is None else apply
    out = {}
    cache = SolverCache()
    total = len(values) * len(speeds)
    for n_val, val in enumerate(values):
        problems = [apply(base.with_(speed=float(v), step_length=None), val) for v in speeds]

        def report(i, pr, val=val, n_val=n_val):
            if progress:
                progress(n_val * len(speeds) + i + 1, total, f"{val} @ {pr.speed:g} m/min")

        best = _sweep_up(problems, starts, cache, report)
        if backward:
            best = _sweep_down(problems, best, cache)
        costs = np.array([b.cost_per_m if b.success else np.nan for b in best])
        steps = np.array([b.step_length if b.success else np.nan for b in best])
        out[val] = (np.asarray(speeds, float), costs, steps)
    return out


def _sweep_up(problems: Sequence[GaitProblem], starts: int, cache: SolverCache,
              report: Callable[[int, GaitProblem], None]) -> list[GaitSolution]:
    """Solve in order, each problem started from the last successful gait and ``starts - 1``
    default guesses."""
    best: list[GaitSolution] = []
    prev: GaitSolution | None = None
    for i, pr in enumerate(problems):
        sol = multistart(pr, neighbours=(prev,) if prev else (), max_starts=starts, verify=False, cache=cache)
        best.append(sol)
        prev = sol if sol.success else prev
        report(i, pr)
    return best


def _sweep_down(problems: Sequence[GaitProblem], best: list[GaitSolution],
                cache: SolverCache) -> list[GaitSolution]:
    """Resolve in reverse order from the next-faster gait; keep the better of the two."""
    best = list(best)
    prev: GaitSolution | None = None
    for i in reversed(range(len(problems))):
        if prev is not None:
            sol = multistart(problems[i], neighbours=(prev,), max_starts=1, verify=False, cache=cache)
            best[i] = better(best[i], sol) or best[i]
        prev = best[i] if best[i].success else prev
    return best
