"""The walking problem's optional touchdown and clearance bounds, and a start for them.

``WalkingBounds`` has four bounds that are off by default (:data:`OPTIONAL`): a least downward
swing-foot speed at heel strike, a largest swing-knee speed there, a friction margin of the stance
foot at the end of single support and a least mid-swing clearance profile. They ask for a gait a
controller can execute with some slack (docs/closed_loop.md, "Robust optima"); the optimum with
them is a perturbation of the minimum-energy gait of Hardt, Kreutz-Delgado, Helton & von Stryk,
*Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal
Control*, so :func:`solve_from_unbounded` starts it from that optimum rather than from the
default guesses: the search from the defaults found a different, much dearer branch with a shorter step at
50 m/min (docs/closed_loop.md, "Robust optima").
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from .gait import GaitSolution, SolverCache, nlp_for
from .problem import GaitProblem, WalkingBounds

ROBUST = {12.0: {"swing_clearance_min": 0.002}, 50.0: {"touchdown_speed_min": 0.2}}
"""The optional bounds of the robust optima of docs/closed_loop.md ("Robust optima") and of the
report's closed-loop stage, by speed (m/min)."""

OPTIONAL = ("touchdown_speed_min", "swing_knee_speed_max", "swing_clearance_min", "rear_impulse_min",
            "touchdown_friction_margin")
"""The optional bounds of :class:`~.problem.WalkingBounds`, each off at its default."""


def bounds_off(bounds: WalkingBounds) -> WalkingBounds:
    """``bounds`` with every optional bound at its default (off)."""
    defaults: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(WalkingBounds) if f.name in OPTIONAL}
    return dataclasses.replace(bounds, **defaults)


def has_optional(bounds: WalkingBounds) -> bool:
    """Whether any optional bound is on."""
    return bounds != bounds_off(bounds)


def solve_from_unbounded(problem: GaitProblem, mesh_tol: float | None = 0.01, max_levels: int = 3,
                         solver: str = "ipopt", cache: SolverCache | None = None,
                         library=None,
                         free: GaitSolution | None = None) -> tuple[GaitSolution, GaitSolution]:
    """The optimum of ``problem`` started from the optimum without its optional bounds.

    The problem without them is solved first (:func:`~.continuation.solve_gait`, with the
    library's stored start when there is one); its gait, interpolated on ``problem.nodes``,
    starts the bounded problem, whose mesh is then refined as :func:`~.continuation.solve_gait`
    refines (``free``: that optimum, already solved). If that solve fails the bounded problem is
    solved by :func:`~.continuation.solve_gait` from its default guesses. Returns
    ``(bounded, unbounded)``.
    """
    from .continuation import as_guess, refine_mesh, solve_gait

    cache = cache or SolverCache()
    if free is None:
        free = solve_gait(problem.with_(bounds=bounds_off(problem.bounds)), mesh_tol, max_levels, solver,
                          cache, library)
    if not has_optional(problem.bounds) or not free.success:
        return (free if not has_optional(problem.bounds) else solve_gait(problem, mesh_tol, max_levels, solver,
                                                                          cache)), free
    guess, p = as_guess(free, problem.nodes)
    refining = mesh_tol is not None and max_levels > 1
    sol = nlp_for(problem, problem.nodes, solver, cache).solve(problem, guess, p, verify=not refining)
    if not sol.success:
        return solve_gait(problem, mesh_tol, max_levels, solver, cache), free
    sol = dataclasses.replace(sol, start="the optimum without the optional bounds")
    result = refine_mesh(problem, sol, mesh_tol, max_levels, solver, cache)
    if result.success and not math.isfinite(result.resim_error):
        result = nlp_for(problem, result.nodes, solver, cache).verify(result)
    return result, free
