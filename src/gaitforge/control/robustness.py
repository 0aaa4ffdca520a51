"""Robustness margins of a closed-loop gait, each found by bisection on a pass/fail test.

* push: the largest horizontal impulse on the torso's centre of mass (N·s, forward; and
  backward) at a given step and phase of single support after which the biped still completes
  ``recover`` steps; the same in the middle of that step's double support (both feet held);
* ground step: the largest step down and step up of the ground (m), its edge a fraction
  ``edge`` of the planned step length ahead of the stance foot of a given step, walked over with
  ``recover`` steps after it;
* mass error: the largest uniform scaling error of every link's mass and inertia (heavier and
  lighter) that the controller, still using the nominal model, walks ``recover`` steps with.

Bisection assumes the pass/fail boundary is a single threshold (the pass set an interval
containing zero); the reported margin is the largest value *tested* that passed, so it is a
lower bound within ``tol`` of the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..hybrid.simulate import Ground
from ..memo import Memo
from .execution import ExecutionOptions, Push, execute
from .loop import ClosedLoop, scaled_masses

CAPS = dict(push=40.0, height=0.08, mass=0.2)
"""The largest value :func:`margins` tests (its first probe doubled ``grow - 1`` times): a margin
equal to its cap means at least that much."""


def bisect(passes, hi: float, tol: float, lo: float = 0.0, grow: int = 4) -> float:
    """Largest x in [lo, ...] with ``passes(x)`` by bisection; ``hi`` is doubled up to ``grow``
    times while it still passes. Returns ``lo`` if even the first probe fails at ``lo``."""
    if not passes(lo):
        return float("nan")
    for _ in range(grow):
        if not passes(hi):
            break
        lo, hi = hi, 2 * hi
    else:
        return lo
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if passes(mid) else (lo, mid)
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
        from dataclasses import asdict

        return asdict(self)


def push_survived(
    loop, q0, v0, impulse, step=2, phase=0.5, recover=10, options=ExecutionOptions(), support="single"
) -> bool:
    res = execute(
        loop, q0, v0, steps=step + 1 + recover, push=Push(impulse, step, phase, support), options=options,
        record=False,
    )
    return not res.fell


def ground_step_survived(loop, q0, v0, height, step=2, edge=0.25, recover=10, options=ExecutionOptions()) -> bool:
    """Walk ``step`` steps, then the ground changes by ``height`` at ``edge`` x the planned step
    length ahead of that step's stance foot (found by a first flat run)."""
    flat = execute(loop, q0, v0, steps=step, options=options, record=False)
    if flat.fell or flat.final_anchor is None:
        return False
    x_edge = float(flat.final_anchor[0] + edge * loop.design.planned.get("step_length", 0.1))
    res = execute(
        loop, q0, v0, steps=step + 1 + recover, ground=Ground(steps=((x_edge, height),)), options=options, record=False
    )
    return not res.fell


def mass_error_survived(loop, q0, v0, fraction, recover=10, options=ExecutionOptions()) -> bool:
    plant = scaled_masses(loop.model, 1.0 + fraction)
    other = ClosedLoop(loop.design, loop.model, plant, loop.friction_margin, memo=loop.memo)
    return not execute(other, q0, v0, steps=recover, options=options, record=False).fell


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
    """All margins (bisection tolerances: push N·s, height m, mass fraction). The mass-error
    probes rebuild the loop on each scaled plant: they share one store of built functions
    (``loop.memo``, or a new one), so the controller's laws are built once."""
    if loop.memo is None:
        loop = ClosedLoop(loop.design, loop.model, loop.plant, loop.friction_margin, memo=Memo())
    p = lambda s, sup="single", ph=phase: lambda x: push_survived(  # noqa: E731
        loop, q0, v0, s * x, step, ph, recover, options, sup
    )
    g = lambda s: lambda x: ground_step_survived(loop, q0, v0, s * x, step, edge, recover, options)  # noqa: E731
    m = lambda s: lambda x: mass_error_survived(loop, q0, v0, s * x, recover, options)  # noqa: E731
    return Margins(
        bisect(p(1), 5.0, tol_push),
        bisect(p(-1), 5.0, tol_push),
        bisect(p(1, "double", 0.5), 5.0, tol_push) if loop.has_double_support else float("nan"),
        bisect(p(-1, "double", 0.5), 5.0, tol_push) if loop.has_double_support else float("nan"),
        bisect(g(-1), 0.01, tol_height),
        bisect(g(1), 0.01, tol_height),
        bisect(m(1), 0.05, tol_mass, grow=3),
        min(bisect(m(-1), 0.05, tol_mass, grow=3), 0.9),
        dict(step=step, phase=phase, edge=edge, recover=recover, caps=CAPS),
    )
