"""Passive walkers by name or model file: their stride maps, gaits and bifurcation diagrams.

:func:`resolve_walker` turns a built-in name (``simplest_walker``: Garcia et al.'s walker with
M = 1000, m = 1; ``garcia_limit``: its m/M -> 0 limit equations; ``goswami_compass``) or a
multibody model file into a :class:`PassiveWalker`: a stride-map factory ``slope -> map``, and
a way to a first guess. A model file must have the hip as floating base with contact points
``foot1`` and ``foot2`` (see ``examples/simplest_walker.toml``; its leg swap pairs the
coordinates on the chains from the base to each foot), or be a compass gait with leg 1 as the
base (``examples/compass_gait.toml``), from whose bodies the hip-based walker is derived
(:func:`~gaitforge.hybrid.walkers.compass_from_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from gaitforge.contact_sequence import instantaneous_transfer
from gaitforge.errors import InputError
from gaitforge.hybrid.continuation import Branch, continue_in_slope, period_two_branch
from gaitforge.hybrid.periodic import NoGaitFound, PeriodicGait, find_periodic_gait
from gaitforge.hybrid.section import SectionChart, StrideMap
from gaitforge.hybrid.simplest import LimitWalker
from gaitforge.hybrid.simulate import Ground
from gaitforge.hybrid.walkers import WALKERS, base_group, compass_from_model
from gaitforge.multibody.model import Model

# Fixed points found once by this code (tests/hybrid checks them), used as continuation starts.
REFERENCE_GAITS = {
    "simplest_walker": (0.009, (0.191161072, -0.209161072, -0.199906060, -0.184100587)),
    "garcia_limit": (0.009, (0.2003109005, -0.1998324729)),
    "goswami_compass": (math.radians(3.0), (0.2186688, -0.32338856, -1.09238359, -0.37737395)),
}


@dataclass(frozen=True)
class PassiveWalker:
    """A walker: ``make_stride(slope)`` (slope downhill positive, rad), a reference gait
    ``(slope, x)`` to continue from (or None), the leg length and gravity that scale the
    heuristic first guesses, and the largest slope increment when continuing from the
    reference (the simplest walker's long- and short-period gaits differ by only 0.006 rad
    in theta, so its continuation takes small steps)."""

    name: str
    make_stride: Callable[[float], Any]
    reference: tuple[float, tuple] | None
    leg_length: float = 1.0
    gravity: float = 1.0
    model: Model | None = None
    continuation_step: float = 0.004


def leg_swap_pairs(model: Model, foot1: str = "foot1", foot2: str = "foot2") -> tuple[tuple[str, str], ...]:
    """Coordinate pairs on the chains from the floating base to each foot (the leg swap)."""
    def chain(foot):
        b = model.body_index(model.contact(foot).body)
        names = [c for i in reversed(model.ancestors(b)) if i != 0 for c in model.bodies[i].joint.coordinates]
        return names
    a, b = chain(foot1), chain(foot2)
    if len(a) != len(b) or not a or set(a) & set(b):
        raise InputError(f"model {model.name!r}: the leg swap is not a coordinate permutation "
                         f"(chains {a} and {b}); make the hip the floating base with one chain per leg")
    return tuple(zip(a, b))


def multibody_walker(model: Model, name: str | None = None, reference=None) -> PassiveWalker:
    """A passive walker from a hip-based multibody model with feet ``foot1``, ``foot2``, or
    from a compass gait with leg 1 as the base (a contact point on the base's rigid group:
    :func:`~gaitforge.hybrid.walkers.compass_from_model` derives the hip-based walker)."""
    if any(model.body_index(c.body) in base_group(model) for c in model.contacts):
        model = compass_from_model(model)
    for c in ("foot1", "foot2"):
        if c not in model.contact_names:
            raise InputError(f"model {model.name!r} needs contact points foot1 and foot2 (has "
                             f"{', '.join(model.contact_names) or 'none'})")
    if model.bodies[0].joint.type != "floating":
        raise InputError(f"model {model.name!r}: the root body must have a floating joint")
    pairs = leg_swap_pairs(model)
    seq = instantaneous_transfer("foot1", "foot2", pairs)
    root = model.bodies[0]
    # a base whose centre of mass is its joint is a decoupled rotor when no torque acts
    frozen = ((root.joint.coordinates[0], 0.0),) if tuple(root.com) == (0.0, 0.0) else ()
    if len(pairs) != 1 or not frozen:
        # the section's state and the first guesses are those of two leg angles
        raise InputError(f"model {model.name!r} is not a compass gait: the passive walker needs one joint per "
                         "leg and a base whose centre of mass is the hip (legs "
                         f"{', '.join('/'.join(p) for p in pairs)}; base centre of mass {tuple(root.com)})")
    chart = SectionChart(model, "foot1", frozen)
    foot = np.asarray(model.contact("foot1").position)
    return PassiveWalker(name or model.name, lambda s: StrideMap(chart, seq, Ground(-s)), reference,
                         float(np.hypot(*foot)), model.gravity, model)


def resolve_walker(spec: str) -> PassiveWalker:
    """A built-in walker name or a multibody model file (``.toml``)."""
    if spec == "garcia_limit":
        return PassiveWalker("garcia_limit", LimitWalker, REFERENCE_GAITS["garcia_limit"],
                             continuation_step=5e-4)
    if spec in WALKERS:
        w = multibody_walker(WALKERS[spec](), spec, REFERENCE_GAITS[spec])
        return replace(w, continuation_step=5e-4) if spec == "simplest_walker" else w
    from gaitforge.modelfile.load import is_model_file, load_model
    if not is_model_file(spec):
        raise InputError(f"unknown passive walker {spec!r} (built-in: garcia_limit, "
                         f"{', '.join(WALKERS)}; or a model file ending in .toml)")
    desc = load_model(spec)
    model = getattr(desc, "model", None)
    if model is None:
        raise InputError(f"{spec}: not a multibody model file")
    return multibody_walker(model)


def _heuristic_guesses(walker: PassiveWalker, slope: float):
    """Symmetric post-impact leg angles and stance rates scaled by sqrt(g/l)."""
    w = math.sqrt(walker.gravity / walker.leg_length)
    for th in (0.2, 0.25, 0.15, 0.3):
        for k in (1.0, 1.3):
            for c in (0.9, 0.35):
                yield np.array([th - slope, -th - slope, -k * th * w, -c * k * th * w])


def _settle(stride, x, steps: int = 8):
    for _ in range(steps):
        res = stride.step(x)
        if not res.ok:
            return None
        x = stride.coordinates_after(res)
    return x


def gait_at(walker: PassiveWalker, slope: float) -> PeriodicGait:
    """The period-1 gait at ``slope``: continued from the walker's reference gait, else from
    heuristic guesses (each first walked for a few steps)."""
    if walker.reference is not None:
        s0, x0 = walker.reference
        n = max(1, int(math.ceil(abs(slope - s0) / walker.continuation_step)))
        branch = continue_in_slope(walker.make_stride, np.linspace(s0, slope, n + 1), x0)
        if branch.points and branch.points[-1].slope == slope:
            return find_periodic_gait(walker.make_stride(slope), branch.points[-1].x)
        raise NoGaitFound(f"continuation from the reference gait at slope {s0:.4g} stopped: {branch.stopped}")
    stride, last = walker.make_stride(slope), "no guess tried"
    for guess in _heuristic_guesses(walker, slope):
        x = _settle(stride, guess)
        if x is None:
            last = stride.step(guess).reason or "a step failed"
            continue
        try:
            return find_periodic_gait(stride, x)
        except NoGaitFound as exc:
            last = str(exc)
    raise NoGaitFound(f"no periodic gait at slope {slope:.4g} from any heuristic guess (last: {last})")


@dataclass(frozen=True)
class BifurcationDiagram:
    period_one: Branch
    period_two: Branch | None


def bifurcation_diagram(walker: PassiveWalker, slopes, progress=None) -> BifurcationDiagram:
    """Continue the period-1 gait through ``slopes`` (increasing); past its first period
    doubling, continue the period-2 gait through the remaining slopes."""
    slopes = np.asarray(slopes, float)
    first = gait_at(walker, float(slopes[0]))
    p1 = continue_in_slope(walker.make_stride, slopes, first.x, progress=progress)
    flips = [b for b in p1.bifurcations if b.kind == "period doubling"]
    if not flips:
        return BifurcationDiagram(p1, None)
    after = slopes[slopes > flips[0].slope + 1e-9]
    p2 = period_two_branch(walker.make_stride, flips[0], p1, after) if after.size else None
    return BifurcationDiagram(p1, p2)
