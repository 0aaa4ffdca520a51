"""Description of a planar kinematic tree: bodies, joints, named contact points.

The model is data only (frozen dataclasses); the algorithms live in
:mod:`~gaitforge.multibody.kinematics`, :mod:`~gaitforge.multibody.dynamics`,
:mod:`~gaitforge.multibody.contact`, :mod:`~gaitforge.multibody.collision` and
:mod:`~gaitforge.multibody.reduced`. This is the tree-structured multibody system of Hardt et al.
(section 3.2: "the torso ... functions as the base of the tree-structured multibody
system").

Conventions (see ``docs/multibody.md``): the sagittal plane, x forward, y up, gravity along -y,
angles counterclockwise positive. Every body carries a frame; a joint places the child's frame
in the parent's frame. Generalised coordinates ``q`` are the joints' coordinates in the order the
bodies were added, and ``v = dq/dt``.

Joint types
-----------
``"floating"``  three coordinates (angle, x, y): the child frame's orientation and origin in the
                parent frame (only allowed on a body attached to the world).
``"revolute"``  one coordinate: a rotation about the joint's position; the child frame sits at
                ``position`` with orientation ``angle + q``.
``"prismatic"`` one coordinate: a translation along the unit ``axis`` (parent frame).
``"fixed"``     no coordinate: the child is welded to the parent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gaitforge.errors import InputError

JOINT_DOF = {"floating": 3, "revolute": 1, "prismatic": 1, "fixed": 0}


def _finite(value: float) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def _pair(value, what: str) -> tuple[float, float]:
    try:
        x, y = (float(c) for c in value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a pair of numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"{what} must be finite, got {value!r}")
    return (x, y)


@dataclass(frozen=True)
class Joint:
    """How a body is attached to its parent.

    Parameters
    ----------
    type : {"floating", "revolute", "prismatic", "fixed"}
    coordinates : tuple of str
        Names of the joint's generalised coordinates (3, 1, 1 or 0 of them).
    position : (float, float)
        The joint's location in the parent frame (the world frame for a root body).
    angle : float
        Orientation of the child frame relative to the parent frame at zero coordinates.
    axis : (float, float)
        Translation direction of a prismatic joint in the parent frame (normalised).
    actuated : bool
        Whether a motor acts on the joint's coordinates (columns of the actuation matrix S).
    """

    type: str
    coordinates: tuple[str, ...]
    position: tuple[float, float] = (0.0, 0.0)
    angle: float = 0.0
    axis: tuple[float, float] = (1.0, 0.0)
    actuated: bool = False

    @property
    def ndof(self) -> int:
        return JOINT_DOF[self.type]


@dataclass(frozen=True)
class Body:
    """A rigid link: mass, centre of mass and inertia in its own frame, and its joint.

    ``inertia`` is the moment of inertia about the centre of mass, about the axis out of the
    plane (kg m^2). ``parent`` is the name of the parent body, or ``None`` for the world.
    """

    name: str
    parent: str | None
    joint: Joint
    mass: float
    com: tuple[float, float]
    inertia: float


@dataclass(frozen=True)
class ContactPoint:
    """A named point fixed on a body (a foot, a heel, a toe), position in the body frame."""

    name: str
    body: str
    position: tuple[float, float]


@dataclass(frozen=True)
class Model:
    """A planar tree of rigid bodies with named contact points; validated on construction.

    Attributes derived from the description: ``nq`` = ``nv`` (number of generalised
    coordinates), ``joint_names`` (one name per coordinate, in ``q`` order),
    ``contact_names``, ``actuation`` (the nq x nu selection matrix S of the actuated
    coordinates), ``actuated_names``, ``total_mass``.

    >>> from gaitforge.models import five_link
    >>> m = five_link()
    >>> m.nq, m.joint_names, m.contact_names
    (7, ('phi', 'x', 'y', 'h1', 'k1', 'h2', 'k2'), ('foot1', 'foot2'))
    """

    name: str
    bodies: tuple[Body, ...]
    contacts: tuple[ContactPoint, ...] = ()
    gravity: float = 9.81

    def __post_init__(self):
        _validate(self)

    # --- derived structure (cached: the model is immutable) -----------------------------
    @cached_property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bodies)

    @cached_property
    def parent_index(self) -> tuple[int, ...]:
        """Index of each body's parent in ``bodies`` (-1 for the world)."""
        idx = {n: i for i, n in enumerate(self.body_names)}
        return tuple(-1 if b.parent is None else idx[b.parent] for b in self.bodies)

    @cached_property
    def q_index(self) -> tuple[tuple[int, ...], ...]:
        """For each body, the indices in ``q`` of its joint's coordinates."""
        out, k = [], 0
        for b in self.bodies:
            out.append(tuple(range(k, k + b.joint.ndof)))
            k += b.joint.ndof
        return tuple(out)

    @cached_property
    def dof_parent(self) -> tuple[int, ...]:
        """Parent of every coordinate in the tree of coordinates (-1 for none): the previous
        coordinate of the same joint, else the last coordinate of the nearest moving ancestor.
        Always smaller than the coordinate itself, so M has the sparsity of this tree."""
        out = [-1] * self.nq
        for i, idx in enumerate(self.q_index):
            p = self.parent_index[i]
            while p >= 0 and not self.q_index[p]:
                p = self.parent_index[p]
            prev = self.q_index[p][-1] if p >= 0 else -1
            for k in idx:
                out[k] = prev
                prev = k
        return tuple(out)

    @cached_property
    def nq(self) -> int:
        return sum(b.joint.ndof for b in self.bodies)

    @property
    def nv(self) -> int:
        return self.nq

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        """Name of every generalised coordinate, in ``q`` order."""
        return tuple(c for b in self.bodies for c in b.joint.coordinates)

    @cached_property
    def contact_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.contacts)

    @cached_property
    def actuated_names(self) -> tuple[str, ...]:
        return tuple(c for b in self.bodies if b.joint.actuated for c in b.joint.coordinates)

    @property
    def nu(self) -> int:
        return len(self.actuated_names)

    @property
    def actuation(self) -> np.ndarray:
        """Selection matrix S (nq x nu): generalised forces ``S @ u`` of actuator torques u."""
        S = np.zeros((self.nq, self.nu))
        for j, name in enumerate(self.actuated_names):
            S[self.joint_names.index(name), j] = 1.0
        return S

    @cached_property
    def total_mass(self) -> float:
        return float(sum(b.mass for b in self.bodies))

    def body_index(self, name: str) -> int:
        try:
            return self.body_names.index(name)
        except ValueError:
            raise InputError(f"unknown body {name!r} (model {self.name!r} has {', '.join(self.body_names)})") from None

    def contact(self, name: str) -> ContactPoint:
        for c in self.contacts:
            if c.name == name:
                return c
        raise InputError(f"unknown contact point {name!r} "
                         f"(model {self.name!r} has {', '.join(self.contact_names) or 'none'})")

    def coordinate_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise InputError(f"unknown coordinate {name!r} "
                             f"(model {self.name!r} has {', '.join(self.joint_names)})") from None

    def ancestors(self, body: int) -> tuple[int, ...]:
        """``body`` and its ancestors up to the root, nearest first."""
        chain = []
        while body >= 0:
            chain.append(body)
            body = self.parent_index[body]
        return tuple(chain)


def _validate(model: Model) -> None:
    if not model.bodies:
        raise InputError(f"model {model.name!r} has no bodies")
    if not _finite(model.gravity):
        raise InputError(f"gravity must be a finite number, got {model.gravity!r}")
    seen: set[str] = set()
    coords: set[str] = set()
    for b in model.bodies:
        if b.name in seen:
            raise InputError(f"body name {b.name!r} is used twice")
        if b.parent is not None and b.parent not in seen:
            raise InputError(f"body {b.name!r}: parent {b.parent!r} is not defined before it")
        j = b.joint
        if j.type not in JOINT_DOF:
            raise InputError(f"body {b.name!r}: unknown joint type {j.type!r} (use {', '.join(JOINT_DOF)})")
        if j.type == "floating" and b.parent is not None:
            raise InputError(f"body {b.name!r}: a floating joint must attach to the world, not to {b.parent!r}")
        if len(j.coordinates) != j.ndof:
            raise InputError(f"body {b.name!r}: a {j.type} joint needs {j.ndof} coordinate name(s), "
                             f"got {len(j.coordinates)}")
        for coord in j.coordinates:
            if not isinstance(coord, str) or not coord or coord in coords:
                raise InputError(f"body {b.name!r}: coordinate name {coord!r} is empty or used twice")
            coords.add(coord)
        if not (_finite(b.mass) and b.mass > 0):
            raise InputError(f"body {b.name!r}: mass must be positive, got {b.mass!r}")
        if not (_finite(b.inertia) and b.inertia > 0):
            raise InputError(f"body {b.name!r}: inertia must be positive, got {b.inertia!r}")
        _pair(b.com, f"body {b.name!r}: com")
        _pair(j.position, f"body {b.name!r}: joint position")
        if not _finite(j.angle):
            raise InputError(f"body {b.name!r}: joint angle must be finite, got {j.angle!r}")
        if j.type == "prismatic":
            ax = _pair(j.axis, f"body {b.name!r}: prismatic axis")
            if math.hypot(*ax) < 1e-12:
                raise InputError(f"body {b.name!r}: prismatic axis must be non-zero")
        seen.add(b.name)
    names: set[str] = set()
    for c in model.contacts:
        if c.name in names:
            raise InputError(f"contact point name {c.name!r} is used twice")
        if c.body not in seen:
            raise InputError(f"contact point {c.name!r}: body {c.body!r} is not a body of the model")
        _pair(c.position, f"contact point {c.name!r}: position")
        names.add(c.name)


def ellipsoid_inertia(mass: float, length: float, radius: float) -> float:
    """Moment of inertia of a uniform ellipsoid about a transverse axis through its centre.

    Semi-axes a = length/2 along the link and b = radius across: I = m (a^2 + b^2) / 5
    (Hardt et al., Table 1: links "with a 3-dimensional elliptical shape and a uniform
    distribution of mass").

    >>> round(ellipsoid_inertia(20.0, 0.72, 0.12), 5)
    0.576
    """
    a = length / 2
    return mass * (a * a + radius * radius) / 5  # products, not powers: an absurd size gives inf, not OverflowError


@dataclass
class ModelBuilder:
    """Collects bodies and contact points, then builds a validated :class:`Model`.

    >>> b = ModelBuilder("pendulum")
    >>> _ = b.body("rod", None, "revolute", ("theta",), mass=1.0, com=(0.0, -0.5), inertia=0.1)
    >>> _ = b.contact("tip", "rod", (0.0, -1.0))
    >>> b.build().nq
    1
    """

    name: str
    gravity: float = 9.81
    _bodies: list[Body] = field(default_factory=list)
    _contacts: list[ContactPoint] = field(default_factory=list)

    def body(self, name: str, parent: str | None, joint_type: str, coordinates=(), *, mass: float,
             com=(0.0, 0.0), inertia: float, position=(0.0, 0.0), angle: float = 0.0,
             axis=(1.0, 0.0), actuated: bool = False) -> "ModelBuilder":
        """Add a body attached to ``parent`` (``None``: the world) by a joint of ``joint_type``."""
        if isinstance(coordinates, str):
            coordinates = (coordinates,)
        joint = Joint(joint_type, tuple(coordinates), tuple(position), angle, tuple(axis), actuated)
        self._bodies.append(Body(name, parent, joint, mass, tuple(com), inertia))
        return self

    def floating_base(self, name: str, *, mass: float, com=(0.0, 0.0), inertia: float,
                      coordinates=("phi", "x", "y")) -> "ModelBuilder":
        """Add the root body with a floating planar joint q = (angle, x, y) of its frame."""
        return self.body(name, None, "floating", coordinates, mass=mass, com=com, inertia=inertia)

    def extend(self, model: Model, contacts: bool = True) -> "ModelBuilder":
        """Start from an existing model's bodies (and, with ``contacts``, its contact points)."""
        self._bodies.extend(model.bodies)
        if contacts:
            self._contacts.extend(model.contacts)
        return self

    def contact(self, name: str, body: str, position=(0.0, 0.0)) -> "ModelBuilder":
        """Add a named point fixed on ``body`` at ``position`` (body frame)."""
        self._contacts.append(ContactPoint(name, body, tuple(position)))
        return self

    def build(self) -> Model:
        return Model(self.name, tuple(self._bodies), tuple(self._contacts), self.gravity)
