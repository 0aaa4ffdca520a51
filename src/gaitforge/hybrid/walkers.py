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
