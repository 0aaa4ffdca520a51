"""A closed-loop trial of a gait whose contact sequence the five-link controller has no laws for
(e.g. the seven-link's heel–toe gait): read the saved gait, execute it with the per-phase law of
:mod:`.sequence_execution`, measure, and (optionally) find the stride map's multipliers, returning
what :func:`.trial.run` returns so that the command line reports it the same way."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import multibody as mb
from ..errors import InputError
from ..hybrid.simulate import Ground
from ..memo import Memo
from .execution import ExecutionOptions, ExecutionResult, Push
from .loop import scaled_masses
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


@dataclass(frozen=True)
class SequenceWalker:
    """The per-phase law ``controller`` walking its gait from the optimum's first knot, as the
    robustness margins ask it (:class:`.robustness.Walker`): a mass error rebuilds the
    controller on the scaled plant (the laws on the nominal model, shared through the
    controller's memo)."""

    controller: SequenceController
    options: ExecutionOptions = ExecutionOptions()

    @property
    def step_length(self) -> float:
        return float(self.controller.gait.planned["step_length"])

    @property
    def has_double_support(self) -> bool:
        m = self.controller.model
        return any(len({m.contact(c).body for c in ph.contacts}) > 1 for ph in self.controller.gait.phases)

    def walk(self, steps, push: Push | None = None, ground: Ground = Ground(), mass_scale: float = 1.0,
             record: bool = False) -> ExecutionResult:
        c = self.controller
        if mass_scale != 1.0:
            c = SequenceController(c.gait, c.model, c.options, c.torque_limit, c.memo,
                                   plant=scaled_masses(c.model, mass_scale))
        return execute_sequence_gait(c.gait, c.model, steps, ground=ground, options=self.options, controller=c,
                                     record=record, push=push)

    def front_at(self, step: int) -> float | None:
        """x of the foremost point the gait's first phase holds at the start of step ``step``
        (0-based: the optimum's first knot; else where a flat run of ``step`` steps leaves it)."""
        c = self.controller
        if step == 0:
            q = c.gait.phases[0].q[0]
        else:
            flat = self.walk(step)
            if flat.fell or flat.final_q is None:
                return None
            q = flat.final_q
        pts = np.asarray(mb.contact_points(c.model, q), float)
        return float(max(pts[c.model.contact_names.index(p)][0] for p in c.gait.phases[0].contacts))


def run_sequence(
    gait: SequenceGait, model, steps: int = 20, with_multipliers: bool = True, torque_limit: tuple = (),
    memo: Memo | None = None, push: Push | None = None, ground: Ground = Ground(), mass_error: float = 0.0,
) -> tuple[ExecutionResult, Measures, np.ndarray | None]:
    """Execute ``steps`` steps of ``gait`` on ``model`` and measure, with an optional ``push``,
    ground steps and ``mass_error`` (the plant's masses scaled by 1 + it); the multipliers (None
    if it fell or ``with_multipliers`` is False) share the controller and its plant, as the
    five-link's (:func:`.trial.run`)."""
    if steps < 1:
        raise InputError(f"--steps must be at least 1, got {steps}")
    if mass_error and not -0.9 < mass_error:
        raise InputError(f"--mass-error must be above -0.9, got {mass_error}")
    plant = scaled_masses(model, 1.0 + mass_error) if mass_error else None
    ctrl = SequenceController(gait, model, torque_limit=tuple(torque_limit), memo=Memo() if memo is None else memo,
                              plant=plant)
    res = SequenceWalker(ctrl).walk(steps, push, ground, record=True)
    lam = None
    if with_multipliers and not res.fell:
        got = sequence_multipliers(ctrl)
        lam = None if got is None else got[0]
    return res, measure(res, gait.planned), lam


def execute_sequence_file(path, model_arg: str | None = None, steps: int = 20, with_multipliers: bool = True,
                          push=None, ground_step=None, mass_error: float = 0.0):
    """``(result, measures, multipliers)`` of the gait file ``path`` when its contact sequence is
    one the five-link controller has no laws for (:func:`sequence_gait_file`), else None. The
    model is ``model_arg`` (a built-in name or a model file, whose torque bounds are used) or the
    gait's own ``"model"``. ``push`` = (N·s, step from 1[, phase, support]) and ``ground_step``
    = (m, step from 1) as :func:`.trial.parse_push` and :func:`.trial.parse_at` return them."""
    loaded = load_sequence_file(path, model_arg)
    if loaded is None:
        return None
    gait, model, limit = loaded
    p = None if push is None else Push(push[0], push[1] - 1, *push[2:])
    ground = Ground()
    if ground_step is not None:
        from .robustness import ground_with_step

        h, k = ground_step
        found = ground_with_step(SequenceWalker(SequenceController(gait, model, torque_limit=limit, memo=Memo())),
                                 h, k - 1)
        if found is None:
            raise InputError(f"--ground-step: the biped fell before step {k} on flat ground")
        ground = found
    return run_sequence(gait, model, steps, with_multipliers, limit, push=p, ground=ground, mass_error=mass_error)


def load_sequence_file(path, model_arg: str | None = None):
    """``(gait, model, torque limits)`` of a gait file :func:`sequence_gait_file` accepts, else
    None (the model as :func:`execute_sequence_file` chooses it)."""
    gait = sequence_gait_file(path)
    if gait is None:
        return None
    from .trial import model_named

    name = model_arg or str(json.loads(Path(path).read_text()).get("model", "seven_link"))
    model = model_named(name)
    return gait, model, torque_limits(model, model_arg)


def sequence_margins(path, model_arg: str | None = None, **kw):
    """The robustness margins (:func:`.robustness.walker_margins`, keywords passed on) of the
    gait file ``path`` under the per-phase law, or None when the file is not such a gait."""
    from .robustness import walker_margins

    loaded = load_sequence_file(path, model_arg)
    if loaded is None:
        return None
    gait, model, limit = loaded
    return walker_margins(SequenceWalker(SequenceController(gait, model, torque_limit=limit, memo=Memo())), **kw)
