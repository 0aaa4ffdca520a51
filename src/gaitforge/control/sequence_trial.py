"""A closed-loop trial of a gait whose contact sequence the five-link controller has no laws for
(e.g. the seven-link's heel–toe gait): read the saved gait, execute it with the per-phase law of
:mod:`.sequence_execution`, measure, and (optionally) find the stride map's multipliers, returning
what :func:`.trial.run` returns so that the command line reports it the same way."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..memo import Memo
from .execution import ExecutionResult
from .measures import Measures, measure
from .sequence_controller import SequenceController
from .sequence_execution import execute_sequence_gait
from .sequence_gait import SequenceGait, sequence_gait_from_dict
from .sequence_measures import sequence_multipliers

FIVE_LINK_SEQUENCES = ([("foot1",)], [("foot1",), ("foot1", "foot2")])
"""The held contacts of the gaits the five-link controller has laws for (:mod:`.reference`)."""


def sequence_gait_file(path) -> SequenceGait | None:
    """The gait of a ``walk --save`` file whose phases' contacts are not one of
    :data:`FIVE_LINK_SEQUENCES`, else None (the five-link controller's file, or not a gait)."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None  # the five-link loader reports the problem in its own words
    phases = d.get("phase_data", d.get("phases")) if isinstance(d, dict) else None
    if not isinstance(phases, list) or not all(isinstance(p, dict) and "contacts" in p for p in phases):
        return None
    if [tuple(p["contacts"]) for p in phases] in FIVE_LINK_SEQUENCES:
        return None
    return sequence_gait_from_dict(d)


def torque_limits(model, path: str | None) -> tuple:
    """|u| bounds of ``model``'s actuators from a model file's ``[bounds.torque]`` (``path`` a
    ``.toml``), else () (the default 200 N·m each)."""
    if not path or not str(path).endswith(".toml"):
        return ()
    from ..modelfile.load import load_model

    desc = load_model(str(path))
    if not hasattr(desc, "bounds"):
        raise InputError(f"{path}: not a multibody model file")
    bounds = dict(desc.bounds.torque)
    return tuple(float(bounds.get(n, 200.0)) for n in model.actuated_names)


def run_sequence(
    gait: SequenceGait, model, steps: int = 20, with_multipliers: bool = True, torque_limit: tuple = (),
    memo: Memo | None = None,
) -> tuple[ExecutionResult, Measures, np.ndarray | None]:
    """Execute ``steps`` steps of ``gait`` on ``model`` and measure; the multipliers (None if it
    fell or ``with_multipliers`` is False) share the controller."""
    if steps < 1:
        raise InputError(f"--steps must be at least 1, got {steps}")
    ctrl = SequenceController(gait, model, torque_limit=tuple(torque_limit), memo=Memo() if memo is None else memo)
    res = execute_sequence_gait(gait, model, steps, controller=ctrl)
    lam = None
    if with_multipliers and not res.fell:
        got = sequence_multipliers(ctrl)
        lam = None if got is None else got[0]
    return res, measure(res, gait.planned), lam


def execute_sequence_file(path, model_arg: str | None = None, steps: int = 20, with_multipliers: bool = True):
    """``(result, measures, multipliers)`` of the gait file ``path`` when its contact sequence is
    one the five-link controller has no laws for (:func:`sequence_gait_file`), else None. The
    model is ``model_arg`` (a built-in name or a model file, whose torque bounds are used) or the
    gait's own ``"model"``."""
    gait = sequence_gait_file(path)
    if gait is None:
        return None
    from .trial import model_named

    name = model_arg or str(json.loads(Path(path).read_text()).get("model", "seven_link"))
    model = model_named(name)
    return run_sequence(gait, model, steps, with_multipliers, torque_limits(model, model_arg))
