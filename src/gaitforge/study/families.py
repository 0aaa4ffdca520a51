"""What one sweep point computes, for each model family (``gaitforge sweep --vary``).

The functions here are the ``fn`` that :func:`~gaitforge.study.execute.run_sweep` evaluates.
They take the point (``{name: value}``) and the model as TOML text — not a path and not a live
object — so that they pickle by reference, run unchanged on a Dask worker that cannot see the
caller's files, and have a stable ``repr`` for the sweep manifest (resume checks it).

* :func:`oscillation_point` — Khan & Chen: natural oscillation (Khan & Chen, eq. (5)) and the
  optimal gait (Khan & Chen, eqs. (6)–(13)) with the point's values overriding the model's
  parameters (paper symbols).
* :func:`walking_point` — Hardt et al.: one minimum-energy gait (Hardt et al., eqs. (4)–(5)); a
  point value names a :class:`~gaitforge.walking.problem.GaitProblem` field (``speed``, ``step_length``,
  ``impulse_weight``), a :class:`~gaitforge.walking.problem.WalkingBounds` field (``r_max``,
  ``hip_torque``, ...) or a model parameter (``torso_mass`` for a built-in, ``torso.mass`` for
  a file).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import SolverError

#: GaitProblem fields a sweep may vary (the booleans and the mesh are fixed per sweep).
PROBLEM_AXES = ("speed", "step_length", "impulse_weight")


def oscillation_params(point: dict[str, float], model_toml: str, source: str, objective: str = "torque"):
    """The model's parameters with the point's values overriding them (paper symbols); raises
    :class:`~gaitforge.errors.InputError` for an unknown name or a value out of its domain."""
    from ..modelfile import loads_model

    return loads_model(model_toml, source, point)


def oscillation_point(point: dict[str, float], model_toml: str, source: str,
                      objective: str = "torque") -> dict[str, Any]:
    """ω_n, β_n (Khan & Chen, eq. (5)) and the optimum ω_o, β_o, cost (Khan & Chen, eqs. (6)–(13))
    at one point.

    >>> from gaitforge.modelfile import dump_model, load_model
    >>> text = dump_model(load_model("two-link"))
    >>> r = oscillation_point({"k_o": 100.0}, text, "two-link")
    >>> round(r["omega_n"], 2)
    13.39
    """
    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.optimal_gait import optimal_gait

    params = oscillation_params(point, model_toml, source)
    nat = natural_oscillation(params)
    opt = optimal_gait(params, objective)
    return {
        "omega_n": nat.omega_n, "beta_n": nat.beta_n, "omega_o": opt.omega_o, "beta_o": opt.beta_o,
        "cost": opt.cost, "objective": opt.objective,
    }


def walking_problem(point: dict[str, float], model_toml: str, source: str,
                    problem: tuple[tuple[str, Any], ...] = ()):
    """The :class:`~gaitforge.walking.problem.GaitProblem` of one point; raises
    :class:`~gaitforge.errors.InputError` for an unknown name or a value out of its domain.

    ``problem`` holds the fixed :class:`GaitProblem` fields as ``(name, value)`` pairs (a tuple,
    so that its ``repr`` is stable); bounds given there are a tuple of pairs under ``"bounds"``.
    """
    from ..errors import InputError
    from ..modelfile import MultibodyDescription, loads_model, require_walkable, walking_bound_overrides
    from ..walking.problem import GaitProblem, WalkingBounds

    bound_names = {f.name for f in dataclasses.fields(WalkingBounds)}
    fixed = dict(problem)
    bounds = dict(fixed.pop("bounds", ()))
    problem_values = {k: v for k, v in point.items() if k in PROBLEM_AXES}
    bound_values = {k: v for k, v in point.items() if k in bound_names}
    model_values = {k: v for k, v in point.items() if k not in problem_values and k not in bound_values}
    desc = loads_model(model_toml, source, model_values)
    if not isinstance(desc, MultibodyDescription):
        raise InputError(f"{source}: an oscillation model, not a walking biped")
    require_walkable(desc, source)
    bounds = {**walking_bound_overrides(desc, source), **bounds, **bound_values}
    return GaitProblem(**{**fixed, **problem_values}, bounds=WalkingBounds(**bounds), model=desc.model)


WALKING_KEYS = ("status", "cost_per_m", "step_length", "step_time", "impulse", "iterations", "max_violation",
                "resim_error", "mesh_converged", "nodes")
"""What a walking point keeps of the gait's summary (no run time: the record is deterministic)."""


def walking_point(point: dict[str, float], model_toml: str, source: str,
                  problem: tuple[tuple[str, Any], ...] = ()) -> dict[str, Any]:
    """One minimum-energy gait (Hardt et al., eqs. (4)–(5)) at one point; raises if the solve fails.

    ``problem``: as :func:`walking_problem`.
    """
    from ..walking.continuation import solve_gait

    gp = walking_problem(point, model_toml, source, problem)
    sol = solve_gait(gp)
    if not sol.success:
        raise SolverError(f"gait at {gp.speed:g} m/min did not solve", status=sol.status)
    s = sol.summary()
    return {k: s[k] for k in WALKING_KEYS}
