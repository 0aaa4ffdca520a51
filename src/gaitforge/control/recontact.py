"""The heel strike with unilateral contacts, and the rear foot's return to the ground.

The inelastic impact of Hardt et al. (*Obtaining Minimum Energy Biped Walking Gaits with
Symbolic Models and Numerical Optimal Control*, eq. 11) holds every listed point at rest and
gives the impulses that do it; at a heel strike with both feet listed the impulse on the rear
foot can come out as a pull, which a floor cannot give. The rigid impact with unilateral
contacts (Westervelt, Grizzle, Chevallereau, Choi & Morris, *Feedback Control of Dynamic
Bipedal Robot Locomotion*, 2007, ch. 3) asks at every point for a normal impulse ≥ 0, a
post-impact normal velocity ≥ 0 and one of the two zero: when the two-foot impact would pull
the rear foot, the front foot's impact alone meets these conditions (the rear foot leaves
upward with no impulse; tested). :func:`heel_strike` is that map, for either foot.

Support does not have to pass to the front foot there: the rear foot leaves with the small
upward velocity of a nearly singular closed chain (both legs almost straight at a slow gait's
heel strike), and the controller can put it back. :func:`rear_foot_return` is the torque that
does it: the double-support law's, corrected in the least-squares sense so that the free rear
foot's acceleration is a critically damped return to a point just below where it left (the
point-acceleration rows of the front-foot-held dynamics, ``p̈ = J q̈ + J̇ v``, Hardt et al.,
eq. 9–10, are affine in the torque). The kernel then sees the rear foot touch down, and a
second, two-foot impact follows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..memo import Memo, built

RETURN_OMEGA = 40.0
"""Rate (rad/s) of the rear foot's critically damped return: the single-support outputs' (the
foot is then driven like a swing foot)."""
RETURN_DEPTH = 0.002
"""How far below its release point (m) the return aims: a critically damped approach to the
floor itself would never cross it, so the rear foot would not touch down."""


@dataclass(frozen=True)
class Impact:
    """A two-foot impact with unilateral contacts (SI units)."""

    v: np.ndarray
    """Post-impact velocities."""
    impulses: np.ndarray
    """The impulses applied (x, y per foot, rear ``foot1`` first; zero on a released foot)."""
    bilateral: np.ndarray
    """The impulses of the impact with both feet held (Hardt et al., eq. 11)."""
    held: tuple[str, ...]
    """The feet at rest after the impact: both, or the one the other's pull released."""


def heel_strike(plant, q, v, tolerance: float, front: bool = True) -> Impact:
    """The impact with both feet on the ground and unilateral contacts.

    Both feet held (Hardt et al., eq. 11) when neither normal impulse is below ``-tolerance``
    (N·s); otherwise the foot with the larger pull is released and the other's impact alone is
    applied, provided the released foot then moves up (the complementarity condition; if it
    does not, both feet stay held). A pull within the tolerance is kept: the double-support
    load that follows absorbs it (:class:`.execution.ExecutionOptions`). ``front=False``: only
    the rear foot is ever released."""
    v2, imp = (np.asarray(a, float).ravel() for a in mb.impact_map(plant, q, v, ["foot1", "foot2"]))
    if min(imp[1], imp[3] if front else np.inf) >= -tolerance:
        return Impact(v2, imp, imp, ("foot1", "foot2"))
    keep, free = ("foot2", 0) if imp[1] < imp[3] else ("foot1", 1)
    v1, imp1 = (np.asarray(a, float).ravel() for a in mb.impact_map(plant, q, v, [keep]))
    if normal_velocity(plant, q, v1, free) < 0.0:
        return Impact(v2, imp, imp, ("foot1", "foot2"))
    applied = np.r_[0.0, 0.0, imp1] if free == 0 else np.r_[imp1, 0.0, 0.0]
    return Impact(v1, applied, imp, (keep,))


def normal_velocity(model, q, v, foot: int) -> float:
    """Vertical velocity (m/s) of ``foot`` (0: ``foot1``, 1: ``foot2``) at ``(q, v)``."""
    J = np.asarray(mb.contact_jacobian(model, q, [("foot1", "foot2")[foot]]), float)
    return float((J @ np.asarray(v, float))[1])


def point_motion_function(model, point: str, memo: Memo | None = None) -> ca.Function:
    """``(q, v, qdd) -> (p, ṗ, p̈)`` of contact ``point`` (world frame): ``ṗ = J v``,
    ``p̈ = J q̈ + (∂(J v)/∂q) v``."""
    return built(memo, ("point_motion", model, point), lambda: _point_motion(model, point))


def _point_motion(model, point: str) -> ca.Function:
    n = model.nq
    q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("qdd", n)
    p = mb.contact_points(model, q)[model.contact_names.index(point), :].T
    J = ca.jacobian(p, q)
    pd = ca.mtimes(J, v)
    return ca.Function("point_motion", [q, v, a], [p, pd, ca.mtimes(J, a) + ca.mtimes(ca.jacobian(pd, q), v)])


@dataclass(frozen=True)
class RearFootReturn:
    """``control(t, q, v) -> u`` while the rear foot is off the ground after a heel strike."""

    base: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    """The double-support law's torque (the controller still commands double support)."""
    dynamics: Any
    """The plant's front-foot-held dynamics (:func:`gaitforge.hybrid.simulate.phase_functions`)."""
    motion: ca.Function
    """:func:`point_motion_function` of the rear foot."""
    release: np.ndarray
    """Where the rear foot left the ground (world, m)."""
    omega: float = RETURN_OMEGA
    depth: float = RETURN_DEPTH

    def __call__(self, t, q, v) -> np.ndarray:
        u0 = np.asarray(self.base(t, q, v), float)
        a0 = np.asarray(self.dynamics(q, v, u0)[0], float)
        cols = [np.asarray(self.dynamics(q, v, u0 + e)[0], float) - a0 for e in np.eye(len(u0))]
        p, pd, pdd0 = (np.asarray(x, float).ravel() for x in self.motion(q, v, a0))
        A = np.column_stack([np.asarray(self.motion(q, v, a0 + c)[2], float).ravel() - pdd0 for c in cols])
        target = self.release - np.array([0.0, self.depth])
        want = -self.omega**2 * (p - target) - 2.0 * self.omega * pd
        return u0 + np.linalg.lstsq(A, want - pdd0, rcond=None)[0]


def rear_foot_return(loop, q, anchors, entry) -> RearFootReturn:
    """The rear-foot return torque of ``loop`` (:class:`.ClosedLoop`) just after a heel strike
    that released the rear foot at configuration ``q``; ``entry``: the double-support
    reference's re-planning (:meth:`.ClosedLoop.double_entry`)."""
    from ..hybrid.simulate import phase_functions

    release = np.asarray(mb.contact_points(loop.plant, q), float)[0]
    return RearFootReturn(loop.double_torque(anchors, 0.0, entry), phase_functions(loop.plant, ("foot2",), loop.memo),
                          point_motion_function(loop.plant, "foot1", loop.memo), release)
