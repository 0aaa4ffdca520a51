"""Passive point-mass walkers whose leg swap is a coordinate permutation.

The hip is the floating base, ``q = (phi, x, y, a1, a2)``: ``phi`` the hip body's angle, ``(x, y)``
the hip, ``a1``, ``a2`` the legs' angles relative to the hip body (counterclockwise, zero when
the leg hangs straight down, positive when the foot is ahead of the hip). Swapping the legs is
then the permutation ``a1 <-> a2``, ``foot1 <-> foot2``.

Two choices are made here, both irrelevant to the walking dynamics:

* The hip body's rotation ``phi`` is a decoupled rotor: the hip joints are unactuated and pass
  no torque, and every force on the hip body acts through the hip, so ``phi'' = 0`` exactly and
  ``phi`` stays at its initial value (zero). Its inertia (default ``hip_mass * leg_length**2``)
  only keeps the mass matrix regular.
* Point masses have no rotational inertia, but a :class:`~gaitforge.multibody.Model` needs a
  positive one: each leg gets ``leg_inertia`` (default ``1e-9 * leg_mass * leg_length**2``),
  a relative change of the leg's inertia about the hip of 1e-9 (``tests/hybrid`` shows the fixed
  point moves by less than 1e-9 when it is raised tenfold).

Models: the near-simplest walker of Garcia, Chatterjee, Ruina & Coleman (1998), "The simplest
walking model: stability, complexity, and scaling" (hip mass M, point feet m, massless legs);
the compass gait of Goswami, Thuilot & Espiau (1998), "A study of the passive gait of a
compass-like biped robot: symmetry and chaos" (legs of mass m with the mass at distance b from
the hip, hip mass m_H).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from gaitforge.contact_sequence import ContactSequence, instantaneous_transfer
from gaitforge.errors import InputError
from gaitforge.multibody.model import Model, ModelBuilder

LEG_SWAP = (("a1", "a2"),)
"""Coordinate pairs exchanged by the leg swap of the hip-based walkers."""


def _positive(**values) -> None:
    for k, v in values.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{k} must be a positive number, got {v!r}")


def point_mass_walker(name: str, hip_mass: float, leg_mass: float, leg_length: float = 1.0,
                      leg_com: float | None = None, gravity: float = 9.81,
                      leg_inertia: float | None = None, hip_inertia: float | None = None) -> Model:
    """Two rigid legs with point masses, joined at a point hip mass (hip = floating base).

    Parameters
    ----------
    hip_mass, leg_mass : float
        Point masses at the hip and on each leg.
    leg_length : float
        Hip to foot.
    leg_com : float, optional
        Distance of each leg's point mass from the hip (default ``leg_length``: at the foot).
    leg_inertia, hip_inertia : float, optional
        Regularising inertias (see the module docstring).
    """
    leg_com = leg_length if leg_com is None else leg_com
    leg_inertia = 1e-9 * leg_mass * leg_length**2 if leg_inertia is None else leg_inertia
    hip_inertia = hip_mass * leg_length**2 if hip_inertia is None else hip_inertia
    _positive(hip_mass=hip_mass, leg_mass=leg_mass, leg_length=leg_length, leg_com=leg_com,
              gravity=gravity, leg_inertia=leg_inertia, hip_inertia=hip_inertia)
    b = ModelBuilder(name, gravity=gravity)
    b.floating_base("hip", mass=hip_mass, inertia=hip_inertia)
    for i in (1, 2):
        b.body(f"leg{i}", "hip", "revolute", f"a{i}", mass=leg_mass, com=(0.0, -leg_com),
               inertia=leg_inertia)
        b.contact(f"foot{i}", f"leg{i}", (0.0, -leg_length))
    return b.build()


def simplest_walker(hip_mass: float = 1000.0, foot_mass: float = 1.0, leg_length: float = 1.0,
                    gravity: float = 1.0, leg_inertia: float | None = None) -> Model:
    """Garcia et al. (1998)'s walker with a finite mass ratio: point hip mass M, point feet m,
    massless legs (defaults M = 1000, m = 1, l = 1, g = 1)."""
    return point_mass_walker("simplest_walker", hip_mass, foot_mass, leg_length, leg_length,
                             gravity, leg_inertia)


def goswami_compass(hip_mass: float = 10.0, leg_mass: float = 5.0, leg_length: float = 1.0,
                    leg_com: float = 0.5, gravity: float = 9.81,
                    leg_inertia: float | None = None) -> Model:
    """Goswami et al. (1998)'s compass gait: m_H = 10 kg, m = 5 kg at a = b = 0.5 m, l = 1 m."""
    return point_mass_walker("goswami_compass", hip_mass, leg_mass, leg_length, leg_com,
                             gravity, leg_inertia)


def walker_sequence() -> ContactSequence:
    """Single support on ``foot1``; ``foot2``'s heel strike releases ``foot1``; legs swap."""
    return instantaneous_transfer("foot1", "foot2", LEG_SWAP)


WALKERS: dict[str, Callable[[], Model]] = {"simplest_walker": simplest_walker, "goswami_compass": goswami_compass}


# ---------------------------------------------------------------------------- compass gaits of other layouts
def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _rigid_group(model: Model, root: int) -> list[tuple[int, np.ndarray, float]]:
    """The bodies welded to body ``root`` (fixed joints), each with its frame's origin and
    angle in ``root``'s frame: ``[(index, origin (2,), angle), ...]``."""
    out = [(root, np.zeros(2), 0.0)]
    for i, origin, angle in out:
        for j, b in enumerate(model.bodies):
            if model.parent_index[j] == i and b.joint.type == "fixed":
                out.append((j, origin + _rot(angle) @ np.asarray(b.joint.position, float), angle + b.joint.angle))
    return out


def base_group(model: Model) -> set[int]:
    """Indices of the root body and the bodies welded to it."""
    return {i for i, _, _ in _rigid_group(model, 0)}


def _mass_properties(model: Model, group) -> tuple[float, np.ndarray, float]:
    """Mass, centre of mass (2,) and inertia about the frame origin of a rigid group."""
    mass = sum(model.bodies[i].mass for i, _, _ in group)
    first = sum(model.bodies[i].mass * (o + _rot(a) @ np.asarray(model.bodies[i].com, float)) for i, o, a in group)
    com = np.asarray(first, float) / mass
    inertia = sum(model.bodies[i].inertia + model.bodies[i].mass * float(np.sum(
        (o + _rot(a) @ np.asarray(model.bodies[i].com, float)) ** 2)) for i, o, a in group)
    return mass, com, float(inertia)


def _not_compass(model: Model, why: str) -> InputError:
    return InputError(f"model {model.name!r} is not a compass gait: {why}")


def compass_from_model(model: Model, tol: float = 1e-9) -> Model:
    """The hip-based compass walker (:func:`point_mass_walker`'s layout, legs ``a1``, ``a2``
    with their own mass, centre of mass and inertia) of a compass gait written with leg 1 as
    the floating base (``examples/compass_gait.toml``): a base carrying one contact point and
    a hip mass welded at the hip, one revolute joint at the hip to a second, identical leg with
    the other contact point.

    The base's rigid group (the base and the bodies welded to it) must be a copy of leg 2
    (turned so that its foot is the base's contact point) plus a mass whose centre is at the
    hip. That mass becomes the walker's hip body; its own rotational inertia (in the file it
    turns with leg 1) goes with the hip body, a decoupled rotor in the walker (no torque at the
    hip joints), where it does not act: the two legs are mirror images, as a period-one gait
    with swapped legs needs. Anything else raises :class:`InputError` naming what differs.
    """
    if model.bodies[0].joint.type != "floating":
        raise _not_compass(model, "the root body has no floating joint")
    joints = [(j, b) for j, b in enumerate(model.bodies) if j and b.joint.type != "fixed"]
    if len(joints) != 1 or joints[0][1].joint.type != "revolute":
        raise _not_compass(model, f"it needs exactly one revolute joint between the legs, has "
                                  f"{', '.join(f'{b.name} ({b.joint.type})' for _, b in joints) or 'none'}")
    j2, leg2 = joints[0]
    base, swing = _rigid_group(model, 0), _rigid_group(model, j2)
    if model.parent_index[j2] not in {i for i, _, _ in base}:
        raise _not_compass(model, f"the hip joint of {leg2.name!r} is not on the base's rigid group")
    on = lambda group: [c for c in model.contacts if model.body_index(c.body) in {i for i, _, _ in group}]  # noqa: E731
    if len(on(base)) != 1 or len(on(swing)) != 1 or len(model.contacts) != 2:
        raise _not_compass(model, "it needs one contact point on each leg and no others")
    return _compass_walker_model(model, base, swing, on(base)[0], on(swing)[0], j2, tol)


def _frame_point(model: Model, group, contact) -> np.ndarray:
    for i, o, a in group:
        if model.bodies[i].name == contact.body:
            return o + _rot(a) @ np.asarray(contact.position, float)
    raise _not_compass(model, f"contact point {contact.name!r} is not on its leg")


def _compass_walker_model(model, base, swing, foot1, foot2, j2, tol) -> Model:
    """:func:`compass_from_model` once the two legs and their feet are found."""
    leg2 = model.bodies[j2]
    p_origin = dict((i, (o, a)) for i, o, a in base)[model.parent_index[j2]]
    hip = p_origin[0] + _rot(p_origin[1]) @ np.asarray(leg2.joint.position, float)
    m, c2, i2_origin = _mass_properties(model, swing)
    f2 = _frame_point(model, swing, foot2)
    f1 = _frame_point(model, base, foot1) - hip
    length = float(np.hypot(*f2))
    if abs(float(np.hypot(*f1)) - length) > tol * max(1.0, length):
        raise _not_compass(model, f"the legs differ in length (hip to {foot1.name} {np.hypot(*f1):.6g} m, "
                                  f"to {foot2.name} {length:.6g} m)")
    # leg 1 as a copy of leg 2 turned so that its foot is the base's contact point
    copy = _rot(math.atan2(f1[1], f1[0]) - math.atan2(f2[1], f2[0]))
    mass_b, com_b, i_b = _mass_properties(model, base)
    hip_mass = mass_b - m
    i_leg = i2_origin - m * float(c2 @ c2)    # about leg 2's centre of mass
    rest = (mass_b * com_b - m * (hip + copy @ c2)) / hip_mass if hip_mass > tol else None
    if rest is None or float(np.hypot(*(rest - hip))) > tol * max(1.0, length):
        raise _not_compass(model, "the base is not a copy of the other leg plus a mass at the hip")
    r_leg = hip + copy @ c2
    i_hip = i_b - i_leg - m * float(r_leg @ r_leg) - hip_mass * float(hip @ hip)
    if i_hip < -tol:
        raise _not_compass(model, "the base is not a copy of the other leg plus a mass at the hip (its inertia)")
    down = _rot(-math.pi / 2 - math.atan2(f2[1], f2[0]))   # leg frame with the foot straight down
    com = down @ c2
    b = ModelBuilder(model.name, gravity=model.gravity)
    b.floating_base("hip", mass=hip_mass, inertia=max(i_hip, 1e-9 * hip_mass * length**2))
    for k in (1, 2):
        b.body(f"leg{k}", "hip", "revolute", f"a{k}", mass=m, com=(float(com[0]), float(com[1])),
               inertia=max(i_leg, 1e-9 * m * length**2))
        b.contact(f"foot{k}", f"leg{k}", (0.0, -length))
    return b.build()
