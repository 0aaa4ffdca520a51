"""A closed-loop trial: load a gait, a time table or a controller file, build the controller,
execute and measure, so that the command line and the report stay thin."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..memo import Memo
from . import export, reference
from .design import ControllerDesign, design_controller
from .execution import ExecutionOptions, ExecutionResult, Push, execute, reference_start
from .loop import ClosedLoop, scaled_masses
from .measures import CLOSED_LOOP_MULTIPLIER_OPTIONS, Measures, measure, multipliers


def model_named(name: str):
    """A built-in multibody model by name, or the model of a model file (``.toml``)."""
    from ..models import MODELS

    if name.endswith(".toml"):
        from ..modelfile.load import load_model

        desc: Any = load_model(name)
        if not hasattr(desc, "model"):
            raise InputError(f"{name}: not a multibody model file")
        return desc.model
    if name not in MODELS:
        raise InputError(f"unknown model {name!r} (known: {', '.join(MODELS)})")
    factory: Any = MODELS[name]
    return factory()


@dataclass(frozen=True)
class Loaded:
    design: ControllerDesign
    reference: reference.GaitReference | None
    q0: np.ndarray
    v0: np.ndarray
    model: object


def load_any(path, model=None, representation: str = "auto") -> Loaded:
    """A saved gait (``walk --save``), a time table (``.csv``) or a controller file (whose
    curves are used as they are; ``representation`` is for the constraints built from a gait)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        model = model or model_named("five_link")
        ref = export.read_time_table(path, model)
        return Loaded(design_controller(ref, model, representation=representation), ref, *reference_start(ref), model)
    try:
        d = json.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not JSON: {exc.msg} at line {exc.lineno}") from None
    if isinstance(d, dict) and d.get("format") == export.FORMAT:
        design, q0, v0 = export.controller_from_dict(d)
        if q0 is None or v0 is None:
            raise InputError(f"controller file {path} has no start state")
        return Loaded(design, None, q0, v0, model or model_named(design.model_name))
    model = model or model_named(str(d.get("model", "five_link")) if isinstance(d, dict) else "five_link")
    ref = reference.from_dict(d)
    return Loaded(design_controller(ref, model, representation=representation), ref, *reference_start(ref), model)


def parse_at(text: str, what: str, cast=float) -> tuple[float, int]:
    """``VALUE@STEP`` (STEP counted from 1 on the command line)."""
    value, sep, step = text.partition("@")
    try:
        v, k = float(value), int(step) if sep else 3
    except ValueError:
        raise InputError(f"{what} expects VALUE@STEP, got {text!r}") from None
    if not np.isfinite(v) or k < 1:
        raise InputError(f"{what}: need a finite value and a step >= 1, got {text!r}")
    return v, k


def parse_push(text: str) -> tuple[float, int, float, str]:
    """``N_S@STEP[:PHASE]``: impulse (N·s), step (from 1), phase and support. PHASE is a
    fraction of the planned single-support time (``0.3``; default 0.5) or, prefixed by ``d``,
    of the planned double-support time (``d0.5``: mid double support, both feet held)."""
    head, _, phase = text.partition(":")
    impulse, step = parse_at(head, "--push")
    support = "double" if phase.startswith("d") else "single"
    try:
        frac = float(phase[1:] if support == "double" else phase) if phase else 0.5
    except ValueError:
        raise InputError(f"--push expects N_S@STEP[:PHASE] (PHASE 0.3 or d0.5), got {text!r}") from None
    if not 0.0 < frac < 1.0:
        raise InputError(f"--push: the phase must be strictly between 0 and 1, got {text!r}")
    return impulse, step, frac, support


def run(
    loaded: Loaded,
    steps=20,
    push=None,
    ground_step=None,
    mass_error=0.0,
    with_multipliers=True,
    options=ExecutionOptions(),
    memo: Memo | None = None,
) -> tuple[ExecutionResult, Measures, np.ndarray | None]:
    """Execute and measure; ``push`` = (N·s, step from 1[, phase, support]) as
    :func:`parse_push` returns, ``ground_step`` = (m, step from 1). The execution and the
    stride map share one store of built functions (``memo``, a new one when None)."""
    from ..hybrid.simulate import Ground

    memo = Memo() if memo is None else memo

    plant = scaled_masses(loaded.model, 1.0 + mass_error) if mass_error else None
    if mass_error and not -0.9 < mass_error:
        raise InputError(f"--mass-error must be above -0.9, got {mass_error}")
    loop = ClosedLoop(loaded.design, loaded.model, plant, memo=memo)
    ground = Ground()
    if ground_step is not None:
        h, k = ground_step
        flat = execute(loop, loaded.q0, loaded.v0, steps=k - 1, options=options, record=False) if k > 1 else None
        if flat is not None and flat.fell:
            raise InputError(f"--ground-step: the biped fell before step {k} on flat ground")
        x0 = 0.0 if flat is None or flat.final_anchor is None else float(flat.final_anchor[0])
        ground = Ground(steps=((x0 + 0.25 * loaded.design.planned.get("step_length", 0.1), h),))
    p = None if push is None else Push(push[0], push[1] - 1, *push[2:])
    res = execute(loop, loaded.q0, loaded.v0, steps=steps, ground=ground, push=p, options=options)
    lam = None
    if with_multipliers and not res.fell:
        out = closed_loop_multipliers(loaded, plant, memo)
        lam = None if out is None else out[0]
    return res, measure(res, loaded.design.planned), lam


def closed_loop_multipliers(loaded: Loaded, plant=None, memo: Memo | None = None):
    """The closed-loop stride map's multipliers under ``loaded``'s controller (three settling
    steps, :data:`.measures.CLOSED_LOOP_MULTIPLIER_OPTIONS`, whose notes say why rtol 1e-10):
    ``(lambdas by decreasing modulus, fixed point, residual)`` or None if it fell
    (:func:`.measures.multipliers`)."""
    return multipliers(
        ClosedLoop(loaded.design, loaded.model, plant, memo=memo),
        loaded.q0,
        loaded.v0,
        settle=3,
        options=CLOSED_LOOP_MULTIPLIER_OPTIONS,
    )


def execute_solution(sol, steps: int):
    """``(result, measures, multipliers)`` of a solved gait: the five-link controller's laws, or
    the per-phase law for a contact sequence it has none for (the seven-link's heel-toe gait)."""
    import dataclasses

    from .sequence_trial import FIVE_LINK_SEQUENCES, run_sequence

    model = sol.problem.model if sol.problem.model is not None else model_named("five_link")
    contacts = [tuple(p.contacts) for p in sol.phases if hasattr(p, "contacts")]
    if contacts and contacts not in FIVE_LINK_SEQUENCES:
        from .sequence_gait import sequence_gait_from_dict

        saved = {**sol.summary(), "phases": [dataclasses.asdict(p) for p in sol.phases]}
        limits = getattr(sol.problem, "limits", None)
        limit = () if limits is None else tuple(float(limits.torque_of(c)) for c in model.actuated_names)
        return run_sequence(sequence_gait_from_dict(saved), model, steps, torque_limit=limit)
    ref = reference.from_solution(sol)
    loaded = Loaded(design_controller(ref, model), ref, *reference_start(ref), model)
    return run(loaded, steps)
