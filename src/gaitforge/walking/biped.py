"""The walking description of any planar multibody model: feet, leg swap, joint limits.

A model can walk when its root body is a floating base, at least one joint is actuated and its
contact points fall into at least two feet. A *foot* is the set of contact points carried by
one branch of the tree below the root (the root itself counts as a branch: the compass gait's
leg 1 is its root). The *leg swap* of a symmetric gait (Hardt et al., "Obtaining Minimum Energy
Biped Walking Gaits with Symbolic Models and Numerical Optimal Control", section 3.6) maps a
state onto the state in which every body takes the pose of its mirror image; it is computed
from body poses, so it is a permutation of coordinates for a torso-based biped and the linear
map ``(phi, h) -> (phi + h, -h)`` for the compass gait whose base is leg 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..contact_sequence import ContactSequence, heel_toe, instantaneous_transfer, paper_sequence
from ..errors import InputError


@dataclass(frozen=True)
class JointLimits:
    """Per-coordinate ranges ``name -> (lo, hi)`` and torque bounds ``name -> |u| max``.

    Coordinates without a range are bounded only by the formulation's loose safety boxes;
    actuated coordinates without a torque bound get ``default_torque``.
    """

    range: Any = ()
    torque: Any = ()
    default_torque: float = 200.0

    def __post_init__(self):
        # stored as sorted tuples so that the limits (and the problems holding them) hash
        rng = dict(self.range)
        object.__setattr__(self, "range", tuple(sorted((k, (float(a), float(b))) for k, (a, b) in rng.items())))
        object.__setattr__(self, "torque", tuple(sorted((k, float(v)) for k, v in dict(self.torque).items())))
        for k, (a, b) in self.range:
            if not a < b:
                raise InputError(f"range of {k!r}: lower bound {a} must be below upper bound {b}")
        for k, v in self.torque:
            if not v > 0:
                raise InputError(f"torque bound of {k!r} must be positive, got {v}")

    @property
    def ranges(self) -> dict:
        return dict(self.range)

    def torque_of(self, name: str) -> float:
        return float(dict(self.torque).get(name, self.default_torque))


def floating_root(model) -> None:
    """Raise InputError unless the model's first body is a floating base."""
    if model.bodies[0].joint.type != "floating":
        raise InputError(f"model {model.name!r} cannot walk: its root body {model.bodies[0].name!r} "
                         "is not a floating base (joint = \"floating\")")


def _branch(model, body: int) -> int:
    """The child of the root whose subtree holds ``body`` (the root itself for the root)."""
    chain = model.ancestors(body)
    return chain[-2] if len(chain) >= 2 else chain[-1]


def feet(model) -> tuple[tuple[str, ...], ...]:
    """Contact points grouped into feet: one group per branch below the root, in model order.

    >>> from gaitforge.models import seven_link
    >>> feet(seven_link())
    (('heel1', 'toe1', 'ankle1'), ('heel2', 'toe2', 'ankle2'))
    """
    groups: dict[int, list[str]] = {}
    for c in model.contacts:
        groups.setdefault(_branch(model, model.body_index(c.body)), []).append(c.name)
    return tuple(tuple(v) for _, v in sorted(groups.items()))


def require_walkable(model, limits: JointLimits | None = None) -> None:
    """One InputError line saying why ``model`` cannot walk, before any solve."""
    floating_root(model)
    if model.nu == 0:
        raise InputError(f"model {model.name!r} cannot walk: no actuated joint ([model] actuated = [...])")
    groups = feet(model)
    if len(groups) < 2:
        raise InputError(f"model {model.name!r} cannot walk: it needs contact points on two legs, has "
                         f"{len(groups)} foot ({', '.join(model.contact_names) or 'no contact point'})")
    for kind in (j.type for b in model.bodies for j in (b.joint,)):
        if kind == "prismatic":
            raise InputError(f"model {model.name!r}: the walking problem does not handle prismatic joints")
    if limits is not None:
        for name in list(limits.ranges) + list(dict(limits.torque)):
            model.coordinate_index(name)
    _feet_reach_ground(model, groups, limits)


def _feet_reach_ground(model, groups, limits, samples: int = 300) -> None:
    """Every foot must come as low as the lowest point of the zero pose (the ground under a
    standing robot) within 5 % of the standing height, at some joint angles in range."""
    q0 = np.zeros(model.nq)
    pts0 = np.asarray(mb.contact_points(model, q0))
    root_y = float(np.asarray(mb.body_poses(model, q0))[0, 2])
    ground = float(pts0[:, 1].min())
    height = root_y - ground
    rng = np.random.default_rng(0)
    ranges = limits.ranges if limits is not None else {}
    lo = np.array([ranges.get(n, (-np.pi / 2, np.pi / 2))[0] for n in model.joint_names])
    hi = np.array([ranges.get(n, (-np.pi / 2, np.pi / 2))[1] for n in model.joint_names])
    qs = lo + rng.uniform(0, 1, (samples, model.nq)) * (hi - lo)
    qs[:, list(model.q_index[0])] = 0.0
    # one mapped call of the traced kinematics: point by point in Python took 20 ms per model
    heights = np.asarray(mb.casadi_function(model, "contact_points").map(samples)(qs.T))[:, 1::2]
    lowest = {c: min(float(heights[k].min()), pts0[k, 1]) for k, c in enumerate(model.contact_names)}
    for g in groups:
        if min(lowest[c] for c in g) > ground + 0.05 * height:
            raise InputError(f"model {model.name!r} cannot walk: foot {', '.join(g)} cannot reach the ground "
                             f"(it stays {min(lowest[c] for c in g) - ground:.3g} m above the other foot)")


def tree_path(model, a: str, b: str) -> tuple[int, ...]:
    """Body indices on the tree path from body ``a`` to body ``b`` (both included)."""
    ca_, cb = model.ancestors(model.body_index(a)), model.ancestors(model.body_index(b))
    common = next(x for x in ca_ if x in cb)
    up = ca_[: ca_.index(common) + 1]
    down = cb[: cb.index(common)]
    return tuple(up) + tuple(reversed(down))


def _first_pair(model, sequence):
    pairs = [(a, b) for a, b in sequence.mirror if a in model.contact_names and b in model.contact_names]
    if not pairs:
        raise InputError(f"contact sequence {sequence.name!r} pairs no contact points of {model.name!r}")
    return pairs[0]


def body_mirror(model, sequence: ContactSequence) -> tuple[int, ...]:
    """Mirror image of every body under the leg swap: the tree path between the bodies of the
    first mirrored contact pair, reversed; bodies off that path map onto themselves."""
    a, b = _first_pair(model, sequence)
    path = tree_path(model, model.contact(a).body, model.contact(b).body)
    out = list(range(len(model.bodies)))
    for i, j in zip(path, reversed(path)):
        out[i] = j
    return tuple(out)


def declared_pairing(model, mirror) -> tuple[tuple[str, str], ...]:
    """A declared leg-swap pairing ``{a: b, ...}`` of coordinates, checked and closed.

    Every name must be a joint coordinate; the map, with each pair read both ways, must be an
    involution (each coordinate paired with at most one other, never with itself). Returns the
    sorted pairs ``(a, b)`` with ``a < b`` (a hashable form for the problem).
    """
    full: dict[str, str] = {}
    for a, b in dict(mirror).items():
        for n in (a, b):
            if n not in model.joint_names:
                raise InputError(f"[walking] mirror: {n!r} is not a coordinate of {model.name!r} "
                                 f"(coordinates: {', '.join(model.joint_names)})")
        if a == b:
            raise InputError(f"[walking] mirror: {a!r} is paired with itself (leave it out: unpaired "
                             "coordinates keep their value)")
        for x, y in ((a, b), (b, a)):
            if full.get(x, y) != y:
                raise InputError(f"[walking] mirror is not an involution: {x!r} is paired with both "
                                 f"{full[x]!r} and {y!r}")
            full[x] = y
    return tuple(sorted((a, b) for a, b in full.items() if a < b))


def swap_map(model, sequence: ContactSequence, mirror=()):
    """``casadi.Function (q, v) -> (q', v')``: the leg swap.

    With a declared ``mirror`` pairing (:func:`declared_pairing`) the swap exchanges the paired
    coordinates and keeps the others. Otherwise it is computed from body poses: every body of
    ``q'`` takes the pose its mirror body has in ``q``: the floating root the mirror body's
    frame pose, a revolute joint the relative angle of the mirror bodies. ``v'`` is
    ``(dq'/dq) v``. A swap that does not bring the feet onto each other's places is caught by
    :func:`check_swap`.
    """
    q = ca.SX.sym("q", model.nq)
    v = ca.SX.sym("v", model.nq)
    if mirror:
        perm = list(range(model.nq))
        for a, b in mirror:
            ia, ib = model.coordinate_index(a), model.coordinate_index(b)
            perm[ia], perm[ib] = ib, ia
        qn = ca.vertcat(*[q[k] for k in perm])
        return ca.Function("swap", [q, v], [qn, ca.vertcat(*[v[k] for k in perm])], ["q", "v"],
                           ["q_swapped", "v_swapped"])
    mirror_b = body_mirror(model, sequence)
    poses = mb.body_poses(model, q)
    parts = []
    for i, body in enumerate(model.bodies):
        j = body.joint
        if j.type == "floating":
            parts += [poses[mirror_b[i], 0], poses[mirror_b[i], 1], poses[mirror_b[i], 2]]
        elif j.type == "revolute":
            p = model.parent_index[i]
            parent_angle = poses[mirror_b[p], 0] if p >= 0 else 0.0
            parts.append(poses[mirror_b[i], 0] - parent_angle - j.angle)
        elif j.type == "prismatic":
            raise InputError("the leg swap does not handle prismatic joints")
    qn = ca.vertcat(*parts)
    vn = ca.mtimes(ca.jacobian(qn, q), v)
    return ca.Function("swap", [q, v], [qn, vn], ["q", "v"], ["q_swapped", "v_swapped"])


def _swap_fault(model, sequence, F, q, tol, bodies: bool) -> str | None:
    """Why the swap ``F`` is wrong at ``q`` (None if it is right)."""
    qn = np.asarray(F(q, np.zeros(model.nq))[0]).ravel()
    if bodies:
        mirror = body_mirror(model, sequence)
        P, Pn = mb.body_poses(model, q), mb.body_poses(model, qn)
        # bodies off the mirrored path ride on their parent (the compass gait's hip mass on leg 1)
        path = sorted(set(tree_path(model, *(model.contact(c).body for c in _first_pair(model, sequence)))))
        bad = [model.bodies[i].name for i in path if np.max(np.abs(Pn[i] - P[mirror[i]])) > tol]
        if bad:
            return f"body {bad[0]!r} cannot take its mirror body's pose"
    ca_, cb = np.asarray(mb.contact_points(model, q)), np.asarray(mb.contact_points(model, qn))
    for a, b in sequence.mirror:
        if a in model.contact_names and b in model.contact_names:
            ia, ib = model.contact_names.index(a), model.contact_names.index(b)
            if np.max(np.abs(ca_[ia] - cb[ib])) > tol:
                return f"contact point {b!r} does not land where {a!r} was"
    return None


def check_swap(model, sequence: ContactSequence, tol: float = 1e-9, mirror=()) -> None:
    """Raise InputError (one line) unless the leg swap brings every contact point onto its
    mirror point's place (and, for the inferred swap, every mirrored body onto its mirror
    body's pose), at a random state."""
    q = np.random.default_rng(0).uniform(-0.4, 0.4, model.nq)
    fault = _swap_fault(model, sequence, swap_map(model, sequence, mirror), q, tol, bodies=not mirror)
    if fault is None:
        return
    if mirror:
        pairs = ", ".join(f"{a} = {b!r}" for a, b in mirror)
        raise InputError(f"model {model.name!r}: the declared [walking] mirror = {{{pairs}}} is not the leg swap "
                         f"of {sequence.name!r}: {fault}")
    raise InputError(f"model {model.name!r} is not symmetric under the inferred leg swap of {sequence.name!r}: "
                     f"{fault} (declare the pairing in [walking] mirror = {{h1 = \"h2\", ...}}, or use a "
                     "full-stride sequence)")


def mobility(model, contacts) -> int:
    """Degrees of freedom left with ``contacts`` held (nq - 2 per point; Jacobian rank)."""
    q = np.zeros(model.nq)
    q[[model.coordinate_index(c) for b in model.bodies for c in b.joint.coordinates
       if b.joint.type == "revolute"]] = 0.1
    if not contacts:
        return model.nq
    J = mb.contact_jacobian(model, q, list(contacts))
    return model.nq - int(np.linalg.matrix_rank(np.asarray(J), tol=1e-9))


def default_sequence(model, single_support: float = 0.85) -> ContactSequence:
    """The contact sequence a model walks with unless told otherwise.

    Two point feet: the paper's single + double support (Hardt et al., section 3.4) when the
    double-support phase leaves the robot a degree of freedom, else instantaneous transfer (the
    compass gait). Feet with heel and toe points: heel-toe.
    """
    require_walkable(model)
    groups = feet(model)
    f1, f2 = groups[0], groups[1]
    names = model.contact_names
    if all(f"{k}{i}" in names for k in ("heel", "toe") for i in (1, 2)):
        return heel_toe()
    a, b = f1[0], f2[0]
    if mobility(model, (a, b)) >= 1:
        return paper_sequence(a, b, single_support, coordinates=())
    return instantaneous_transfer(a, b)
