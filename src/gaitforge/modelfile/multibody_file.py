"""Planar multibody bipeds (Hardt et al., section 3.2) read from and written to model files.

Schema (units SI: kg, m, kg m^2, rad, N m; see ``docs/model_files.md``)::

    [model]
    family = "multibody"
    name = "compass_gait"
    gravity = 9.81                    # m/s^2 along -y
    actuated = ["h"]                  # coordinates driven by a motor

    [[body]]
    name = "leg1"
    parent = "world"                  # or the name of another body
    joint = "floating"                # floating | revolute | prismatic | fixed
    coordinates = ["phi", "x", "y"]   # 3, 1, 1 or 0 names
    position = [0.0, 0.0]             # joint in the parent frame, m
    mass = 5.0
    com = [0.0, -0.5]                 # body frame, m
    shape = { length = 1.0, radius = 0.03 }   # uniform ellipsoid, or: inertia = 0.417

    [[contact]]
    name = "foot1"
    body = "leg1"
    position = [0.0, -1.0]

    [bounds.torque]                   # |u| <= value (N m; N for a prismatic joint)
    h = 50.0
    [bounds.range]                    # [lower, upper] of a coordinate (rad or m)
    h = [-1.5, 1.5]

    [walking]                         # hints for ``gaitforge walk`` (see WALKING_KEYS)
    speed = 12.0

Bodies may be listed in any order: each is moved after its parent (otherwise file order, which is
the order of ``q``). The tree must be connected: exactly one body hangs from the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..errors import InputError
from ..multibody.model import JOINT_DOF, Body, ContactPoint, Joint, Model, ellipsoid_inertia
from .checks import Source, show
from .toml_text import key_value

MODEL_KEYS = ("family", "name", "description", "gravity", "actuated")
BODY_KEYS = ("name", "parent", "joint", "coordinates", "position", "angle", "axis", "mass", "com",
             "inertia", "shape")
SHAPE_KEYS = ("length", "radius")
CONTACT_KEYS = ("name", "body", "position")
BOUNDS_KEYS = ("torque", "range")
WORLD = "world"

WALKING_KEYS = {
    "speed": "m/min, average walking speed",
    "step_length": "m, fixed step length (omit: optimised)",
    "liftoff": "true/false, allow the liftoff impulse",
    "ankle": "true/false, allow ankle torques",
    "friction": "1, Coulomb friction coefficient",
    "impulse_max": "N s, bound on the liftoff impulse",
    "r_min": "m, smallest stance foot to hip distance",
    "r_max": "m, largest stance foot to hip distance",
    "theta_max": "rad, largest polar angle of the hip about the stance foot",
    "step_time_min": "s",
    "step_time_max": "s",
    "step_length_min": "m",
    "step_length_max": "m",
    "single_support_fraction": "1, share of the step in single support",
    "touchdown_speed_min": "m/s, least downward swing-foot speed at heel strike (off unless set)",
    "swing_knee_speed_max": "rad/s, largest swing-knee speed at heel strike (off unless set)",
    "swing_clearance_min": "m, least mid-swing foot height, profile 4 tau (1 - tau) (off unless set)",
    "rear_impulse_min": "N s, least normal impulse of the rear foot at heel strike (off unless set)",
    "touchdown_friction_margin": "1, stance-foot friction margin at the end of single support (off unless set)",
    # the general walking problem (gaitforge.walking.formulation_general)
    "sequence": "contact sequence: paper, instantaneous or heel-toe",
    "slope": "rad, ground slope, uphill positive",
    "objective": "energy (Hardt et al., eq. 4-5), cot (mechanical cost of transport) or torque-rate",
    "ground_clearance": "true/false, keep points that are not held above the ground",
    "hip_torque": "N m", "knee_torque": "N m", "ankle_torque": "N m",
    "knee_min": "rad", "knee_max": "rad", "hip_min": "rad", "hip_max": "rad",
    "torso_min": "rad", "torso_max": "rad",
    "mirror": "table of coordinate pairs swapped by the leg swap, e.g. {h1 = \"h2\", k1 = \"k2\"}",
}
"""Keys of ``[walking]``; apart from the problem keys (speed, step_length, liftoff, ankle,
sequence, slope, objective, ground_clearance) they are fields of ``WalkingBounds``."""
_WALKING_CHOICES = {"sequence": ("paper", "instantaneous", "heel-toe"), "objective": ("energy", "cot", "torque-rate")}
_WALKING_SIGNED = ("slope", "knee_min", "knee_max", "hip_min", "hip_max", "torso_min", "torso_max")

_WALKING_FLAGS = ("liftoff", "ankle", "ground_clearance")
_WALKING_PAIRS = (("r_min", "r_max"), ("step_time_min", "step_time_max"), ("step_length_min", "step_length_max"))

OVERRIDE_FIELDS = ("mass", "inertia", "angle", "length", "radius")
"""Body fields an override ``BODY.FIELD=VALUE`` may set (``length``/``radius``: the shape)."""


@dataclass(frozen=True)
class Bounds:
    """Optional bounds of a multibody model file.

    ``torque`` maps an actuated coordinate to its symmetric bound ``|u| <= value`` (N m, or N
    for a prismatic joint); ``range`` maps a coordinate to ``(lower, upper)`` (rad or m).
    """

    torque: Mapping[str, float] = field(default_factory=dict)
    range: Mapping[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class MultibodyDescription:
    """What a multibody model file holds: the :class:`~gaitforge.multibody.Model`, its bounds
    and its ``[walking]`` hints (a dict of the keys in :data:`WALKING_KEYS`)."""

    model: Model
    bounds: Bounds = field(default_factory=Bounds)
    walking: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""


def _body_label(entry: Mapping[str, Any], i: int) -> str:
    name = entry.get("name")
    return f"body {name!r}" if isinstance(name, str) and name else f"body #{i + 1}"


def _array_of_tables(doc: Mapping[str, Any], key: str, src: Source) -> list[Mapping[str, Any]]:
    items = doc.get(key, [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        src.fail(f"[[{key}]]", f"{key} must be an array of tables [[{key}]], got {show(items)}")
    return items


def _read_body(entry: Mapping[str, Any], i: int, src: Source) -> dict[str, Any]:
    where = _body_label(entry, i)
    src.keys(entry, BODY_KEYS, where)
    name = src.string(src.require(entry, "name", where), where, "name")
    if name == WORLD:
        src.fail(where, f"name {WORLD!r} is reserved for the fixed world frame")
    parent = entry.get("parent", WORLD)
    src.string(parent, where, "parent")
    jtype = src.string(src.require(entry, "joint", where), where, "joint", tuple(JOINT_DOF))
    coords = entry.get("coordinates", [])
    if isinstance(coords, str):
        coords = [coords]
    if not isinstance(coords, list) or not all(isinstance(c, str) and c.strip() for c in coords):
        src.fail(where, f"coordinates must be a list of non-empty names, got {show(coords)}")
    if len(coords) != JOINT_DOF[jtype]:
        src.fail(where, f"a {jtype} joint needs {JOINT_DOF[jtype]} coordinate name(s), got {len(coords)}")
    mass = src.number(src.require(entry, "mass", where), where, "mass", positive=True, unit="kg")
    if ("inertia" in entry) == ("shape" in entry):
        src.fail(where, "give exactly one of inertia (kg m^2) or shape = { length, radius } (m)")
    if "inertia" in entry:
        inertia = src.number(entry["inertia"], where, "inertia", positive=True, unit="kg m^2")
    else:
        shape = src.table(entry["shape"], f"{where}: shape")
        src.keys(shape, SHAPE_KEYS, f"{where}: shape")
        length, radius = (src.number(src.require(shape, key, f"{where}: shape"), where, f"shape.{key}",
                                     positive=True, unit="m") for key in ("length", "radius"))
        inertia = ellipsoid_inertia(mass, length, radius)
        if not (math.isfinite(inertia) and inertia > 0):
            src.fail(where, f"shape gives inertia {inertia!r}; it must be a positive finite number")
    axis = src.pair(entry.get("axis", [1.0, 0.0]), where, "axis")
    if jtype == "prismatic" and math.hypot(*axis) < 1e-12:
        src.fail(where, "axis of a prismatic joint must be non-zero")
    return dict(
        name=name, parent=None if parent == WORLD else parent, type=jtype, coordinates=tuple(coords),
        position=src.pair(entry.get("position", [0.0, 0.0]), where, "position"),
        angle=src.number(entry.get("angle", 0.0), where, "angle", unit="rad"),
        axis=axis, mass=mass, com=src.pair(entry.get("com", [0.0, 0.0]), where, "com"), inertia=inertia,
    )


def _tree_order(bodies: list[dict[str, Any]], src: Source) -> list[dict[str, Any]]:
    """File order with every parent moved before its children; refuses anything but one tree."""
    by_name: dict[str, dict[str, Any]] = {}
    for b in bodies:
        if b["name"] in by_name:
            src.fail(f"body {b['name']!r}", "name is used twice")
        by_name[b["name"]] = b
    roots = [b["name"] for b in bodies if b["parent"] is None]
    for b in bodies:
        if b["parent"] is not None and b["parent"] not in by_name:
            src.fail(f"body {b['name']!r}", f"parent {b['parent']!r} is not a body of the model "
                     f"(bodies: {', '.join(by_name)}; or {WORLD!r})")
        if b["type"] == "floating" and b["parent"] is not None:
            src.fail(f"body {b['name']!r}", f"a floating joint must attach to {WORLD!r}, not to {b['parent']!r}")
    for b in bodies:
        chain, p = [b["name"]], b["parent"]
        while p is not None:
            if p in chain:
                src.fail(f"body {b['name']!r}", f"parents form a cycle {' -> '.join(chain + [p])} "
                         f"(the bodies must form a tree hanging from {WORLD!r})")
            chain.append(p)
            p = by_name[p]["parent"]
    if len(roots) != 1:
        src.fail("[[body]]", f"the bodies must form one connected tree: exactly one body has parent "
                 f"{WORLD!r}, found {len(roots)}{' (' + ', '.join(roots) + ')' if roots else ''}")
    ordered: list[dict[str, Any]] = []
    placed: set[str] = set()

    def place(b):
        if b["name"] in placed:
            return
        if b["parent"] is not None:
            place(by_name[b["parent"]])
        ordered.append(b)
        placed.add(b["name"])

    for b in bodies:
        place(b)
    return ordered


def _read_bounds(doc, coords, actuated, src) -> Bounds:
    table = src.table(doc.get("bounds", {}), "[bounds]")
    src.keys(table, BOUNDS_KEYS, "[bounds]")
    torque, ranges = {}, {}
    for key, value in src.table(table.get("torque", {}), "[bounds.torque]").items():
        where = f"bounds.torque.{key}"
        if key not in actuated:
            src.fail(where, f"{key!r} is not an actuated coordinate (actuated: {', '.join(actuated) or 'none'})")
        torque[key] = src.number(value, where, "torque bound", positive=True, unit="N m")
    for key, value in src.table(table.get("range", {}), "[bounds.range]").items():
        where = f"bounds.range.{key}"
        if key not in coords:
            src.fail(where, f"{key!r} is not a coordinate of the model (coordinates: {', '.join(coords)})")
        if not isinstance(value, list) or len(value) != 2:
            src.fail(where, f"must be [lower, upper], got {show(value)}")
        lo = src.number(value[0], where, "lower")
        hi = src.number(value[1], where, "upper")
        if not lo < hi:
            src.fail(where, f"lower bound must be below upper bound, got [{show(value[0])}, {show(value[1])}]")
        ranges[key] = (lo, hi)
    return Bounds(torque, ranges)


def _read_walking(doc, src) -> dict[str, Any]:
    table = src.table(doc.get("walking", {}), "[walking]")
    src.keys(table, tuple(WALKING_KEYS), "[walking]")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key == "mirror":  # the declared leg swap (gaitforge.walking.biped.declared_pairing)
            pairs = src.table(value, "[walking] mirror")
            out[key] = {a: src.string(b, "[walking] mirror", a) for a, b in pairs.items()}
        elif key in _WALKING_FLAGS:
            out[key] = src.boolean(value, "[walking]", key)
        elif key in _WALKING_CHOICES:
            out[key] = src.string(value, "[walking]", key, _WALKING_CHOICES[key])
        elif key in _WALKING_SIGNED:
            out[key] = src.number(value, "[walking]", key, unit="rad")
        else:
            out[key] = src.number(value, "[walking]", key, positive=True, unit=WALKING_KEYS[key].split(",")[0])
    for lo, hi in _WALKING_PAIRS:
        if lo in out and hi in out and not out[lo] < out[hi]:
            src.fail("[walking]", f"{lo} must be below {hi}, got {out[lo]!r} >= {out[hi]!r}")
    return out


def apply_overrides(doc: dict[str, Any], overrides: Mapping[str, Any], src: Source) -> dict[str, Any]:
    """Set ``gravity``, ``[walking]`` keys and ``BODY.FIELD`` (see :data:`OVERRIDE_FIELDS`)."""
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    bodies = [dict(b) for b in _array_of_tables(doc, "body", src)]
    doc["body"] = bodies
    for key, value in overrides.items():
        where = f"override {key}"
        if key == "gravity":
            doc["model"]["gravity"] = value
            continue
        if key in WALKING_KEYS:
            doc["walking"] = {**src.table(doc.get("walking", {}), "[walking]"), key: value}
            continue
        body_name, dot, fld = key.rpartition(".")
        matches = [b for b in bodies if b.get("name") == body_name]
        if not dot or not matches:
            names = ", ".join(str(b.get("name")) for b in bodies)
            src.fail(where, f"unknown parameter (use gravity, a [walking] key, or BODY.FIELD with BODY one of "
                     f"{names} and FIELD one of {', '.join(OVERRIDE_FIELDS)})")
        if fld not in OVERRIDE_FIELDS:
            src.fail(where, f"unknown body field {fld!r} (one of {', '.join(OVERRIDE_FIELDS)})")
        body = matches[0]
        if fld in ("length", "radius"):
            if not isinstance(body.get("shape"), dict):
                src.fail(where, f"body {body_name!r} has no shape to change")
            body["shape"] = {**body["shape"], fld: value}
        elif fld == "inertia" and "shape" in body:
            del body["shape"]
            body["inertia"] = value
        else:
            body[fld] = value
    return doc


def read(doc: Mapping[str, Any], src: Source) -> MultibodyDescription:
    """Check a parsed multibody model file and build its :class:`MultibodyDescription`."""
    src.keys(doc, ("model", "body", "contact", "bounds", "walking"), "")
    head = doc["model"]
    src.keys(head, MODEL_KEYS, "[model]")
    name = src.string(src.require(head, "name", "[model]"), "[model]", "name")
    gravity = src.number(head.get("gravity", 9.81), "[model]", "gravity", nonnegative=True, unit="m/s^2")
    description = head.get("description", "")
    if not isinstance(description, str):
        src.fail("[model]", f"description must be a string, got {show(description)}")
    entries = _array_of_tables(doc, "body", src)
    if not entries:
        src.fail("[[body]]", "the model needs at least one [[body]]")
    bodies = _tree_order([_read_body(e, i, src) for i, e in enumerate(entries)], src)
    coords: list[str] = []
    for b in bodies:
        for c in b["coordinates"]:
            if c in coords:
                src.fail(f"body {b['name']!r}", f"coordinate name {c!r} is used twice")
            coords.append(c)
    actuated = head.get("actuated", [])
    if not isinstance(actuated, list) or not all(isinstance(a, str) for a in actuated):
        src.fail("[model]", f"actuated must be a list of coordinate names, got {show(actuated)}")
    for a in actuated:
        if a not in coords:
            src.fail("[model]", f"actuated coordinate {a!r} is not a coordinate of the model "
                     f"(coordinates: {', '.join(coords) or 'none'})")
        if actuated.count(a) > 1:
            src.fail("[model]", f"actuated coordinate {a!r} is listed twice")
    for b in bodies:
        driven = [c for c in b["coordinates"] if c in actuated]
        if driven and len(driven) != len(b["coordinates"]):
            src.fail(f"body {b['name']!r}", f"actuate all coordinates of its {b['type']} joint or none, "
                     f"got {', '.join(driven)}")
    contacts = []
    names: set[str] = set()
    for i, e in enumerate(_array_of_tables(doc, "contact", src)):
        where = f"contact {e['name']!r}" if isinstance(e.get("name"), str) else f"contact #{i + 1}"
        src.keys(e, CONTACT_KEYS, where)
        cname = src.string(src.require(e, "name", where), where, "name")
        if cname in names:
            src.fail(where, "name is used twice")
        names.add(cname)
        body = src.string(src.require(e, "body", where), where, "body")
        if body not in {b["name"] for b in bodies}:
            known = ", ".join(b["name"] for b in bodies)
            src.fail(where, f"body {body!r} is not a body of the model (bodies: {known})")
        contacts.append(ContactPoint(cname, body, src.pair(e.get("position", [0.0, 0.0]), where, "position")))
    built = tuple(
        Body(b["name"], b["parent"], Joint(b["type"], b["coordinates"], b["position"], b["angle"], b["axis"],
                                            bool(b["coordinates"]) and b["coordinates"][0] in actuated),
             b["mass"], b["com"], b["inertia"])
        for b in bodies)
    try:
        model = Model(name, built, tuple(contacts), gravity)
    except InputError as exc:  # a rule of the model itself that the file checks above missed
        src.fail("[model]", str(exc))
    return MultibodyDescription(model, _read_bounds(doc, coords, model.actuated_names, src),
                                _read_walking(doc, src), description)


def _body_lines(b: Body) -> list[str]:
    j = b.joint
    rows: list[tuple[str, Any, str | None]] = [("name", b.name, None), ("parent", b.parent or WORLD, None),
                                               ("joint", j.type, None)]
    if j.coordinates:
        rows.append(("coordinates", list(j.coordinates), None))
    rows.append(("position", list(j.position), "m, joint in the parent frame"))
    if j.angle != 0.0:
        rows.append(("angle", j.angle, "rad, child frame at zero coordinates"))
    if j.type == "prismatic" or tuple(j.axis) != (1.0, 0.0):
        rows.append(("axis", list(j.axis), "translation direction (prismatic)"))
    rows += [("mass", b.mass, "kg"), ("com", list(b.com), "m, body frame"),
             ("inertia", b.inertia, "kg m^2, about the centre of mass")]
    return ["[[body]]"] + [key_value(k, v, c, width=36) for k, v, c in rows]


def dump(desc: MultibodyDescription) -> str:
    """TOML text of a multibody description (explicit inertias: it loads back equal)."""
    m = desc.model
    actuated = [c for b in m.bodies if b.joint.actuated for c in b.joint.coordinates]
    lines = ["# gaitforge model file: a planar multibody biped (Hardt et al., 'Obtaining Minimum Energy Biped",
             "# Walking Gaits with Symbolic Models and Numerical Optimal Control').",
             "# Units: kg, m, kg m^2, rad, N m; x forward, y up, angles counterclockwise.",
             "[model]", key_value("family", "multibody"), key_value("name", m.name)]
    if desc.description:
        lines.append(key_value("description", desc.description))
    lines += [key_value("gravity", float(m.gravity), "m/s^2 along -y", width=36),
              key_value("actuated", actuated, "coordinates driven by motors", width=36)]
    for b in m.bodies:
        lines += [""] + _body_lines(b)
    for c in m.contacts:
        lines += ["", "[[contact]]", key_value("name", c.name), key_value("body", c.body),
                  key_value("position", list(c.position), "m, body frame", width=36)]
    if desc.bounds.torque:
        lines += ["", "[bounds.torque]  # |u| <= value, N m"]
        lines += [key_value(k, float(v)) for k, v in desc.bounds.torque.items()]
    if desc.bounds.range:
        lines += ["", "[bounds.range]  # [lower, upper], rad (m for a prismatic joint)"]
        lines += [key_value(k, [float(lo), float(hi)]) for k, (lo, hi) in desc.bounds.range.items()]
    if desc.walking:
        lines += ["", "[walking]"]
        lines += [key_value(k, v if isinstance(v, bool) else float(v), WALKING_KEYS[k], width=36)
                  for k, v in desc.walking.items()]
    return "\n".join(lines) + "\n"
