"""Robustness margins of a closed-loop gait, each found by bisection on a pass/fail test.

* push: the largest horizontal impulse on the torso's centre of mass (N·s, forward; and
  backward) at a given step and phase of single support after which the biped still completes
  ``recover`` steps; the same in the middle of that step's double support (both feet held);
* ground step: the largest step down and step up of the ground (m), its edge a fraction
  ``edge`` of the planned step length ahead of the stance foot of a given step (its front
  point, for a foot with heel and toe), walked over with ``recover`` steps after it;
* mass error: the largest uniform scaling error of every link's mass and inertia (heavier and
  lighter) that the controller, still using the nominal model, walks ``recover`` steps with.

The tests run on a :class:`Walker`: the five-link controller (:class:`ClosedLoopWalker`) or the
per-phase law of a gait with any contact sequence (:class:`.sequence_trial.SequenceWalker`).

Bisection assumes the pass/fail boundary is a single threshold (the pass set an interval
containing zero); the reported margin is the largest value *tested* that passed, so it is a
lower bound within ``tol`` of the threshold (or, with a probe budget, within the last bracket).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from .. import multibody as mb
from ..hybrid.simulate import Ground
from ..memo import Memo
from .execution import ExecutionOptions, ExecutionResult, Push, execute
from .loop import ClosedLoop, scaled_masses

CAPS = dict(push=40.0, height=0.08, mass=0.2)
"""The largest value :func:`margins` tests (its first probe doubled ``grow - 1`` times): a margin
equal to its cap means at least that much."""


def bisect(passes, hi: float, tol: float, lo: float = 0.0, grow: int = 4, probes: int | None = None,
           check_lo: bool = True) -> float:
    """Largest x in [lo, ...] with ``passes(x)`` by bisection; ``hi`` is doubled up to ``grow``
    times while it still passes. Returns NaN if ``passes(lo)`` fails (not asked when
    ``check_lo`` is False: the caller knows it passes). ``probes``: at most this many calls of
    ``passes`` after ``lo``'s (a coarse bisection; None: until the bracket is within ``tol``)."""
    if check_lo and not passes(lo):
        return float("nan")
    budget = [np.inf if probes is None else probes]

    def probe(x):
        budget[0] -= 1
        return passes(x)

    for _ in range(grow):
        if budget[0] <= 0 or not probe(hi):
            break
        lo, hi = hi, 2 * hi
    else:
        return lo
    while hi - lo > tol and budget[0] > 0:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if probe(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class Margins:
    push_forward: float
    push_backward: float
    push_double_forward: float
    push_double_backward: float
    step_down: float
    step_up: float
    mass_heavier: float
    mass_lighter: float
    settings: dict

    def as_dict(self) -> dict:
        return asdict(self)


class Walker(Protocol):
    """What the margins need of a closed-loop gait: walk N steps from its start, perturbed."""

    @property
    def step_length(self) -> float: ...

    @property
    def has_double_support(self) -> bool: ...

    def walk(self, steps: int, push: Push | None = None, ground: Ground = Ground(),
             mass_scale: float = 1.0) -> ExecutionResult: ...

    def front_at(self, step: int) -> float | None:
        """x of the stance foot's front point at the start of step ``step`` (0-based) on flat
        ground, None if the biped falls before."""
        ...


@dataclass(frozen=True)
class ClosedLoopWalker:
    """The five-link controller ``loop`` from ``(q0, v0)``; a mass error rebuilds the loop on
    the scaled plant (sharing ``loop.memo``, so the laws are built once)."""

    loop: ClosedLoop
    q0: np.ndarray
    v0: np.ndarray
    options: ExecutionOptions = ExecutionOptions()

    @property
    def step_length(self) -> float:
        return float(self.loop.design.planned.get("step_length", 0.1))

    @property
    def has_double_support(self) -> bool:
        return bool(self.loop.has_double_support)

    def walk(self, steps, push=None, ground=Ground(), mass_scale=1.0) -> ExecutionResult:
        loop = self.loop
        if mass_scale != 1.0:
            loop = ClosedLoop(loop.design, loop.model, scaled_masses(loop.model, mass_scale), loop.friction_margin,
                              memo=loop.memo)
        return execute(loop, self.q0, self.v0, steps=steps, ground=ground, push=push, options=self.options,
                       record=False)

    def front_at(self, step: int) -> float | None:
        if step == 0:
            return float(np.asarray(mb.contact_points(self.loop.plant, self.q0), float)[0][0])
        flat = self.walk(step)
        return None if flat.fell or flat.final_anchor is None else float(flat.final_anchor[0])


def survives_push(walker: Walker, impulse, step=2, phase=0.5, recover=10, support="single") -> bool:
    """Whether ``walker`` completes ``recover`` steps after a push of ``impulse`` (N·s) in
    ``step`` (:class:`.execution.Push`)."""
    return not walker.walk(step + 1 + recover, push=Push(impulse, step, phase, support)).fell


def survives_ground_step(walker: Walker, height, step=2, edge=0.25, recover=10) -> bool:
    """Walk ``step`` steps, then the ground changes by ``height`` at ``edge`` x the planned step
    length ahead of that step's stance foot (found by a first flat run)."""
    ground = ground_with_step(walker, height, step, edge)
    return ground is not None and not walker.walk(step + 1 + recover, ground=ground).fell


def ground_with_step(walker: Walker, height: float, step: int, edge: float = 0.25) -> Ground | None:
    """The ground that changes by ``height`` (m) at ``edge`` x the planned step length ahead of
    the stance foot's front point at the start of step ``step`` (0-based; where a flat run of
    ``step`` steps leaves it), or None if that flat run falls."""
    x0 = walker.front_at(step)
    return None if x0 is None else Ground(steps=((x0 + edge * walker.step_length, height),))


def survives_mass_error(walker: Walker, fraction, recover=10) -> bool:
    """Whether ``walker`` walks ``recover`` steps on a plant with every mass scaled by 1 + fraction."""
    return not walker.walk(recover, mass_scale=1.0 + fraction).fell


def push_survived(
    loop, q0, v0, impulse, step=2, phase=0.5, recover=10, options=ExecutionOptions(), support="single"
) -> bool:
    return survives_push(ClosedLoopWalker(loop, q0, v0, options), impulse, step, phase, recover, support)


def ground_step_survived(loop, q0, v0, height, step=2, edge=0.25, recover=10, options=ExecutionOptions()) -> bool:
    return survives_ground_step(ClosedLoopWalker(loop, q0, v0, options), height, step, edge, recover)


def mass_error_survived(loop, q0, v0, fraction, recover=10, options=ExecutionOptions()) -> bool:
    return survives_mass_error(ClosedLoopWalker(loop, q0, v0, options), fraction, recover)


def walker_margins(
    walker: Walker, *, step=2, phase=0.5, edge=0.25, recover=10, tol_push=0.5, tol_height=0.002, tol_mass=0.01,
    probes: int | None = None,
) -> Margins:
    """All margins of ``walker`` (bisection tolerances: push N·s, height m, mass fraction;
    ``probes``: at most this many runs per margin after the unperturbed one, which all margins
    share). A walker that falls unperturbed has no margins (NaN)."""
    settings = dict(step=step, phase=phase, edge=edge, recover=recover, caps=CAPS)
    if probes is not None:
        settings["probes"] = probes
    if walker.walk(step + 1 + max(recover, 1)).fell:
        nan = float("nan")
        return Margins(nan, nan, nan, nan, nan, nan, nan, nan, settings)

    def b(passes, hi, tol, grow=4):
        return bisect(passes, hi, tol, grow=grow, probes=probes, check_lo=False)

    p = lambda s, sup="single": lambda x: survives_push(walker, s * x, step, phase, recover, sup)  # noqa: E731
    g = lambda s: lambda x: survives_ground_step(walker, s * x, step, edge, recover)  # noqa: E731
    m = lambda s: lambda x: survives_mass_error(walker, s * x, recover)  # noqa: E731
    double = walker.has_double_support
    return Margins(
        b(p(1), 5.0, tol_push),
        b(p(-1), 5.0, tol_push),
        b(p(1, "double"), 5.0, tol_push) if double else float("nan"),
        b(p(-1, "double"), 5.0, tol_push) if double else float("nan"),
        b(g(-1), 0.01, tol_height),
        b(g(1), 0.01, tol_height),
        b(m(1), 0.05, tol_mass, grow=3),
        min(b(m(-1), 0.05, tol_mass, grow=3), 0.9),
        settings,
    )


def margins(
    loop: ClosedLoop,
    q0,
    v0,
    *,
    step=2,
    phase=0.5,
    edge=0.25,
    recover=10,
    tol_push=0.5,
    tol_height=0.002,
    tol_mass=0.01,
    options=ExecutionOptions(),
) -> Margins:
    """All margins of the five-link controller (:func:`walker_margins`). The mass-error probes
    rebuild the loop on each scaled plant: they share one store of built functions
    (``loop.memo``, or a new one), so the controller's laws are built once."""
    if loop.memo is None:
        loop = ClosedLoop(loop.design, loop.model, loop.plant, loop.friction_margin, memo=Memo())
    return walker_margins(ClosedLoopWalker(loop, q0, v0, options), step=step, phase=phase, edge=edge,
                          recover=recover, tol_push=tol_push, tol_height=tol_height, tol_mass=tol_mass)
