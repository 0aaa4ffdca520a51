"""The general walking problem of a model file: its ``[bounds]``, ``[walking]`` and ``--set``.

Joint bounds come from the file's ``[bounds.range]`` and ``[bounds.torque]`` (a URDF's
``<limit>``); problem bounds that are not joint bounds (friction, reach, step length and time,
impulse) from ``[walking]`` and ``--set``, under the names of
:class:`~gaitforge.walking.problem.WalkingBounds`. The per-joint-kind names of that class
(``hip_torque``, ``knee_min``, ``torso_max``, ...) act on the coordinates whose names start
with ``h``, ``k``, ``a`` (hips, knees, ankles) and on ``phi`` (the torso), the naming of the
built-in bipeds; on a model without such a coordinate they are refused in one line.

Defaults the paper leaves open are those of the five-link problem, scaled to the model where
they are lengths: ``r_max`` is 0.999 and ``r_min`` 0.55 times the root-to-foot distance of the
zero pose (1 m for Table 1 of Hardt et al.), so that the five-link biped gets its own defaults;
a model whose legs cannot change length (the compass gait) gets no reach bound.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from .. import multibody as mb
from ..contact_sequence import instantaneous_transfer, paper_sequence
from ..errors import InputError
from .biped import JointLimits, declared_pairing, default_sequence, feet
from .formulation_general import GeneralProblem
from .problem import WalkingBounds

_KIND = {"hip": "h", "knee": "k", "ankle": "a", "torso": "phi"}
PROBLEM_FIELDS = ("friction", "impulse_max", "r_min", "r_max", "theta_max", "step_time_min", "step_time_max",
                  "step_length_min", "step_length_max", "touchdown_speed_min", "swing_clearance_min")
JOINT_FIELDS = ("hip_torque", "knee_torque", "ankle_torque", "knee_min", "knee_max", "hip_min", "hip_max",
                "torso_min", "torso_max")


def _coordinates_of(model, kind: str) -> list[str]:
    prefix = _KIND[kind]
    names = [c for b in model.bodies[1:] for c in b.joint.coordinates]
    if kind == "torso":
        return [model.joint_names[0]] if model.bodies[0].joint.type == "floating" else []
    return [c for c in names if c.startswith(prefix) and c != "phi"]


def leg_reach(model) -> float:
    """Largest distance root origin -> contact point in the zero pose (m)."""
    q0 = np.zeros(model.nq)
    pts = np.asarray(mb.contact_points(model, q0))
    root = np.asarray(mb.body_poses(model, q0))[0, 1:]
    return float(np.max(np.hypot(*(pts - root).T)))


def reach_varies(model) -> bool:
    """Whether any root-to-contact distance changes with the joints (a leg with a knee)."""
    rng = np.random.default_rng(0)
    d = []
    for q in rng.uniform(-0.5, 0.5, (4, model.nq)):
        pts = np.asarray(mb.contact_points(model, q))
        root = np.asarray(mb.body_poses(model, q))[0, 1:]
        d.append(np.hypot(*(pts - root).T))
    return bool(np.ptp(np.array(d), axis=0).max() > 1e-9)


def joint_limits(desc, values: Mapping[str, float], defaults: bool = True) -> JointLimits:
    """Ranges and torque bounds: five-link defaults by joint kind, the file's, then ``values``."""
    m = desc.model
    base = WalkingBounds()
    ranges, torques = {}, {}
    if defaults:
        for kind in ("hip", "knee", "torso"):
            for c in _coordinates_of(m, kind):
                ranges[c] = (getattr(base, f"{kind}_min"), getattr(base, f"{kind}_max"))
    ranges.update(desc.bounds.range)
    torques.update(desc.bounds.torque)
    for key, value in values.items():
        kind, _, what = key.partition("_")
        coords = _coordinates_of(m, kind)
        if not coords:
            raise InputError(f"{key}: model {m.name!r} has no {kind} coordinate (names starting with "
                             f"{_KIND[kind]!r})")
        for c in coords:
            if what == "torque":
                torques[c] = value
            else:
                lo, hi = ranges.get(c, (-np.pi, np.pi))
                ranges[c] = (value, hi) if what == "min" else (lo, value)
    return JointLimits(ranges, torques)


def sequence_for(model, name: str | None, single_support: float | None):
    """The named contact sequence on the model's feet (``None``: :func:`default_sequence`)."""
    groups = feet(model)
    if len(groups) < 2:
        return default_sequence(model)  # raises the one-line reason
    a, b = groups[0][0], groups[1][0]
    if name is None:
        seq = default_sequence(model, single_support if single_support is not None else 0.85)
    elif name == "paper":
        seq = paper_sequence(a, b, single_support if single_support is not None else 0.85, coordinates=())
    elif name == "instantaneous":
        seq = instantaneous_transfer(a, b)
    elif name == "heel-toe":
        from ..contact_sequence import heel_toe

        seq = heel_toe()
    else:
        raise InputError(f"unknown contact sequence {name!r} (paper, instantaneous, heel-toe)")
    return seq


def problem_from_description(desc, settings: Mapping[str, Any] | None = None, **problem) -> GeneralProblem:
    """A :class:`GeneralProblem` of a model file.

    ``settings`` are ``[walking]`` values with ``--set`` values merged over them (any
    :class:`WalkingBounds` name, ``sequence``, ``slope``, ``objective``, ``ground_clearance``);
    ``problem`` fields of :class:`GeneralProblem` (speed, step_length, liftoff, foot_torque,
    slope, objective, nodes, ...) override those.
    """
    s = dict(desc.walking)
    s.update(settings or {})
    known = set(PROBLEM_FIELDS) | set(JOINT_FIELDS) | {"speed", "step_length", "liftoff", "ankle", "sequence",
                                                        "slope", "objective", "ground_clearance",
                                                        "single_support_fraction", "mirror"}
    bad = sorted(set(s) - known)
    if bad:
        raise InputError(f"unknown walking setting {bad[0]!r} (known: {', '.join(sorted(known))})")
    m = desc.model
    limits = joint_limits(desc, {k: v for k, v in s.items() if k in JOINT_FIELDS and k != "ankle_torque"})
    reach = leg_reach(m)
    kw: dict[str, Any] = dict(r_max=0.999 * reach, r_min=0.55 * reach) if reach_varies(m) else {}
    kw.update({k: s[k] for k in PROBLEM_FIELDS if k in s})
    for k in ("speed", "step_length", "liftoff", "slope", "objective", "ground_clearance"):
        if k in s:
            kw[k] = s[k]
    if "mirror" in s:
        kw["mirror"] = declared_pairing(m, s["mirror"])
    if "ankle" in s:
        kw["foot_torque"] = bool(s["ankle"])
    hip = max((limits.torque_of(c) for c in _coordinates_of(m, "hip")), default=200.0)
    kw["ankle_torque"] = s.get("ankle_torque", 0.5 * hip)
    kw.update({k: v for k, v in problem.items() if v is not None})
    seq = kw.pop("sequence", None) or sequence_for(m, s.get("sequence"), s.get("single_support_fraction"))
    fields = {f.name for f in dataclasses.fields(GeneralProblem)}
    return GeneralProblem(m, seq, limits=limits, **{k: v for k, v in kw.items() if k in fields})
