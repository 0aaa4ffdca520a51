"""Translate a multibody file's ``[bounds]`` and ``[walking]`` into the walking problem's terms.

The walking transcription (Hardt et al., section 3.5) has symmetric per-joint-kind
bounds (``WalkingBounds.hip_torque``, ``knee_min``, ...) on the five-link coordinate names
``phi, h1, k1, h2, k2`` (and ``a1, a2`` for ankles). This maps a file's per-coordinate bounds
onto those fields; a bound the walking problem cannot express is refused in one line rather
than silently dropped.
"""

from __future__ import annotations

from typing import Any

from ..errors import InputError
from .multibody_file import MultibodyDescription

_TORQUE = {"h1": "hip_torque", "h2": "hip_torque", "k1": "knee_torque", "k2": "knee_torque",
           "a1": "ankle_torque", "a2": "ankle_torque"}
_RANGE = {"h1": "hip", "h2": "hip", "k1": "knee", "k2": "knee", "phi": "torso"}
PROBLEM_KEYS = ("speed", "step_length", "liftoff", "ankle", "sequence", "slope", "objective", "ground_clearance")
"""``[walking]`` keys that belong to the gait problem, not to its bounds."""


def walking_bound_overrides(desc: MultibodyDescription, source: str = "model") -> dict[str, Any]:
    """``WalkingBounds`` field values implied by ``desc`` (to merge under ``--set`` overrides).

    >>> from gaitforge.modelfile import Bounds, MultibodyDescription
    >>> from gaitforge.models import five_link
    >>> d = MultibodyDescription(five_link(), Bounds({"h1": 150.0, "h2": 150.0}, {"k1": (-2.0, 0.0)}),
    ...                          {"friction": 0.6, "speed": 20.0})
    >>> walking_bound_overrides(d)
    {'hip_torque': 150.0, 'knee_min': -2.0, 'knee_max': 0.0, 'friction': 0.6}
    """
    out: dict[str, Any] = {}

    def put(key, value, origin):
        if key in out and out[key] != value:
            raise InputError(f"{source}: {origin}: the walking problem bounds both legs alike "
                             f"({key}); give the same value for both")
        out[key] = value

    for coord, value in desc.bounds.torque.items():
        if coord not in _TORQUE:
            raise InputError(f"{source}: bounds.torque.{coord}: the walking problem has no torque bound "
                             f"for {coord!r} (it knows {', '.join(sorted(set(_TORQUE)))})")
        put(_TORQUE[coord], value, f"bounds.torque.{coord}")
    for coord, (lo, hi) in desc.bounds.range.items():
        if coord not in _RANGE:
            raise InputError(f"{source}: bounds.range.{coord}: the walking problem has no range for "
                             f"{coord!r} (it knows {', '.join(sorted(set(_RANGE)))})")
        put(f"{_RANGE[coord]}_min", lo, f"bounds.range.{coord}")
        put(f"{_RANGE[coord]}_max", hi, f"bounds.range.{coord}")
    for key, value in desc.walking.items():
        if key not in PROBLEM_KEYS:
            out[key] = value
    return out


def require_walkable(desc: MultibodyDescription, source: str = "model") -> None:
    """Refuse, in one line, a model the walking transcription cannot handle.

    The transcription (``gaitforge.walking``) is written for the kinematics of the five-link
    biped: coordinates ``phi, x, y, h1, k1, h2, k2``, actuated hips and knees, 0.5 m thighs and
    shanks (its polar leg bound and inverse kinematics, eq. 14-16, assume them) and point feet
    ``foot1``, ``foot2`` at the shank tips. Masses, centres of mass, inertias and gravity are
    free: the walking problem reads them from the model.

    >>> from gaitforge.modelfile import load_model
    >>> require_walkable(load_model("five_link", {"torso_mass": 30}))
    >>> require_walkable(load_model("compass_gait"), "cg.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    gaitforge.errors.InputError: cg.toml: the walking ... bodies ... (this model has leg1, hip, leg2)
    """
    from ..models import five_link

    ref, m = five_link(), desc.model
    lead = f"{source}: the walking problem needs the five-link kinematics"
    if m.body_names != ref.body_names:
        raise InputError(f"{lead}: bodies {', '.join(ref.body_names)} (this model has {', '.join(m.body_names)})")
    for b, r in zip(m.bodies, ref.bodies):
        if (b.parent, b.joint) != (r.parent, r.joint):
            raise InputError(f"{lead}: body {b.name!r} must hang from {r.parent or 'world'!r} by "
                             f"{'an actuated' if r.joint.actuated else 'a'} {r.joint.type} joint "
                             f"({', '.join(r.joint.coordinates)}) at {r.joint.position} with angle {r.joint.angle}")
    for name in ("foot1", "foot2"):
        want = ref.contact(name)
        if name not in m.contact_names or m.contact(name) != want:
            raise InputError(f"{lead}: contact point {name!r} on body {want.body!r} at {want.position}")
