"""The speed of least energy per metre, from gaits solved on a grid of speeds.

Hardt et al., "Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical
Optimal Control", section 6, locate their five-link biped's cheapest speed (about 11.2 m/min, their
Figure 3) on a sweep, and compare it with the human optimum of their eq. (3),
E_m = 32/v + 0.005 v (cal/kg/m, v in m/min), whose minimum is at v = sqrt(32/0.005) = 80 m/min.
Between grid points the cost per metre is taken as a parabola in log cost through the cheapest
point and its two neighbours (a cost that changes by factors along the sweep is smoother in
log); at an end of the grid the grid point itself is reported, flagged as such.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

HUMAN_OPTIMUM = math.sqrt(32 / 0.005)
"""m/min: the speed of least energy per metre of Hardt et al.'s eq. (3), E_m = 32/v + 0.005 v."""


@dataclass(frozen=True)
class LeastCostSpeed:
    """Where a sweep's cost per metre is least."""

    speed: float
    """m/min: the vertex of the parabola in log cost (the grid point at an end of the grid)."""
    step_length: float
    """m: the step length there, interpolated linearly between the grid's gaits."""
    grid_speed: float
    """m/min: the cheapest grid point."""
    grid_cost_per_m: float
    """Its cost per metre."""
    interior: bool
    """False when the cheapest grid point is an end of the grid (the minimum may lie beyond)."""


def least_cost_speed(speeds: Sequence[float], costs: Sequence[float], steps: Sequence[float]) -> LeastCostSpeed:
    """The speed of least cost per metre of a sweep (see the module notes).

    Parameters
    ----------
    speeds : sequence of float, shape (n,)
        The grid (m/min), strictly increasing, n >= 1.
    costs : sequence of float, shape (n,)
        Cost per metre at each speed (positive).
    steps : sequence of float, shape (n,)
        Step length (m) at each speed.

    >>> v = [10.0, 20.0, 30.0]
    >>> r = least_cost_speed(v, [np.exp((x - 18.0) ** 2 / 100) for x in v], [0.1, 0.2, 0.3])
    >>> round(r.speed, 6), round(r.step_length, 6), r.grid_speed, r.interior
    (18.0, 0.18, 20.0, True)
    """
    v, c, s = (np.asarray(a, dtype=float) for a in (speeds, costs, steps))
    if not (v.ndim == 1 and v.shape == c.shape == s.shape and v.size >= 1):
        raise InputError("least_cost_speed: speeds, costs and steps must be equal-length sequences")
    if np.any(np.diff(v) <= 0) or np.any(c <= 0) or not np.all(np.isfinite(c)):
        raise InputError("least_cost_speed: speeds must increase and costs be positive and finite")
    k = int(np.argmin(c))
    interior = 0 < k < v.size - 1
    vmin = float(v[k])
    if interior:
        # a parabola through three points of log cost; its vertex lies between the neighbours
        a, b, _ = np.polyfit(v[k - 1 : k + 2], np.log(c[k - 1 : k + 2]), 2)
        vmin = float(np.clip(-b / (2 * a), v[k - 1], v[k + 1]))
    return LeastCostSpeed(vmin, float(np.interp(vmin, v, s)), float(v[k]), float(c[k]), interior)
