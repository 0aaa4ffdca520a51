"""Poincaré section charts and the stride map built on the hybrid simulation.

A walking state with the stance foot at rest on the ground is fixed by the coordinates other
than the base position and their rates: the base position follows from the stance foot's
place, the base velocity from the foot being at rest (``J_c v = 0``, Hardt et al., eq. 7).
A :class:`SectionChart` maps these *section coordinates* ``x = (q_free, v_free)`` to a full
state and back; coordinates that the dynamics leave at rest (the hip body's decoupled rotation
of :mod:`gaitforge.hybrid.walkers`) can be frozen at given values.

The stride map ``x -> x_next`` (:class:`StrideMap`) runs one step of the contact sequence
(:func:`gaitforge.hybrid.simulate.simulate_step`) from the chart's state and reads the next
step's start in the same chart: its fixed points are periodic gaits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import numpy as np

from gaitforge.contact_sequence import ContactSequence
from gaitforge.errors import InputError
from gaitforge.hybrid.simulate import (
    Ground,
    PhaseFunctions,
    SimulationOptions,
    StepResult,
    phase_functions,
    simulate_step,
)
from gaitforge.multibody import contact_jacobian, contact_points
from gaitforge.multibody.model import Model


@dataclass(frozen=True)
class SectionChart:
    """Section coordinates of a floating-base model with one stance point at rest.

    Parameters
    ----------
    model : Model
        Its root body must have a floating joint ``(angle, x, y)``.
    stance : str
        The contact point held at ``anchor`` (the stance foot at the section).
    frozen : dict of coordinate name -> value
        Coordinates held at a value with zero rate (not section coordinates).
    anchor : (float, float)
        World position of the stance point.
    """

    model: Model
    stance: str
    frozen: tuple[tuple[str, float], ...] = ()
    anchor: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if self.model.bodies[0].joint.type != "floating":
            raise InputError(f"section chart: model {self.model.name!r} has no floating base")
        self.model.contact(self.stance)
        for name, _ in self.frozen:
            self.model.coordinate_index(name)

    @property
    def base(self) -> tuple[int, int]:
        x, y = self.model.q_index[0][1:3]
        return x, y

    @property
    def free(self) -> tuple[int, ...]:
        """Indices in ``q`` of the section coordinates."""
        fixed = set(self.base) | {self.model.coordinate_index(n) for n, _ in self.frozen}
        return tuple(i for i in range(self.model.nq) if i not in fixed)

    @property
    def names(self) -> tuple[str, ...]:
        jn = self.model.joint_names
        return tuple(jn[i] for i in self.free) + tuple(f"d{jn[i]}" for i in self.free)

    @property
    def dim(self) -> int:
        return 2 * len(self.free)

    def state(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Full ``(q, v)`` of section coordinates ``x`` (stance point at the anchor, at rest)."""
        x = np.asarray(x, float)
        free, base, m = list(self.free), list(self.base), self.model
        q, v = np.zeros(m.nq), np.zeros(m.nq)
        for n, val in self.frozen:
            q[m.coordinate_index(n)] = val
        q[free], v[free] = x[:len(free)], x[len(free):]
        k = m.contact_names.index(self.stance)
        q[base] = np.asarray(self.anchor) - contact_points(m, q)[k]
        J = np.asarray(contact_jacobian(m, q, (self.stance,)), float)
        v[base] = -J[:, free] @ v[free]
        return q, v

    def coordinates(self, q, v) -> np.ndarray:
        """Section coordinates of a full state (the base is dropped)."""
        free = list(self.free)
        return np.concatenate([np.asarray(q, float)[free], np.asarray(v, float)[free]])


@dataclass(frozen=True)
class StrideMap:
    """``x -> x_next``: one step of ``sequence`` from section coordinates ``x``.

    ``control``, ``durations``, ``impulses`` and ``options`` are passed to
    :func:`~gaitforge.hybrid.simulate.simulate_step`. Calling the map returns the next section
    coordinates (NaNs if the step failed); :meth:`step` returns the whole
    :class:`~gaitforge.hybrid.simulate.StepResult`.
    """

    chart: SectionChart
    sequence: ContactSequence
    ground: Ground = Ground()
    control: object = None
    durations: tuple | None = None
    impulses: tuple | None = None
    options: SimulationOptions = field(default_factory=SimulationOptions)

    @cached_property
    def functions(self) -> tuple[PhaseFunctions, ...]:
        """The compiled dynamics of each phase (built on first use, kept with the map)."""
        return tuple(phase_functions(self.chart.model, p.contacts) for p in self.sequence.phases)

    @cached_property
    def sensitivities(self):
        """The compiled variational equations (:mod:`gaitforge.hybrid.variational`)."""
        from gaitforge.hybrid.variational import compile_sensitivities
        return compile_sensitivities(self)

    def step(self, x) -> StepResult:
        q, v = self.chart.state(x)
        return simulate_step(self.chart.model, q, v, self.sequence, self.control, self.ground,
                             durations=self.durations, impulses=self.impulses, options=self.options,
                             functions=self.functions)

    def linearised(self, x) -> tuple[np.ndarray, np.ndarray, str]:
        """``(P(x), DP(x), reason)`` from the variational equations (torques may depend on
        time only; ``reason`` is empty unless the step failed)."""
        from gaitforge.hybrid.variational import stride_with_jacobian
        return stride_with_jacobian(self, x, self.sensitivities)

    def coordinates_after(self, res: StepResult) -> np.ndarray:
        """Section coordinates of the state after a (successful) step."""
        return self.chart.coordinates(res.q_next, res.v_next)

    def __call__(self, x) -> np.ndarray:
        res = self.step(x)
        if not res.ok:
            return np.full(self.chart.dim, np.nan)
        return self.coordinates_after(res)

    @property
    def section_points(self) -> tuple[str, ...]:
        """Points on the ground at the section besides the stance point: those released by
        the sequence's last transition, after the leg swap (the new swing foot)."""
        seq = self.sequence
        last = seq.transition(len(seq.phases) - 1)
        return tuple(seq.swap(c) for c in last.release) if seq.symmetric else last.release

    def stance_angle(self, x) -> float:
        """Angle (rad) of the stance leg (stance point to base origin, the hip) from the ground
        normal at ``x``, positive when the foot is ahead of the hip (Garcia et al.'s theta)."""
        q, _ = self.chart.state(x)
        d = q[list(self.chart.base)] - np.asarray(self.chart.anchor)
        return float(np.arctan2(-(d @ self.ground.tangent), d @ self.ground.normal))

    def constraint_rows(self, x) -> np.ndarray:
        """Gradient rows of the section constraints at ``x`` (:func:`section_constraints`)."""
        return section_constraints(self, x, self.section_points)


def post_impact_state(stride: StrideMap, x) -> tuple[StepResult, np.ndarray | None]:
    """One step from ``x``; the step's result and the section coordinates after it (None when
    the step failed)."""
    res = stride.step(x)
    nxt = stride.chart.coordinates(res.q_next, res.v_next) if res.ok else None
    return res, nxt


def section_constraints(stride: StrideMap, x, points: Sequence[str], h: float = 1e-7) -> np.ndarray:
    """Gradient (k, dim) of the ground clearance of ``points`` w.r.t. section coordinates —
    the rows of the section constraint (the points on the ground at the section)."""
    chart, ground = stride.chart, stride.ground
    names = chart.model.contact_names

    def clearance(xx):
        q, _ = chart.state(xx)
        p = contact_points(chart.model, q)
        return np.array([ground.clearance(p[names.index(c)]) for c in points])

    x = np.asarray(x, float)
    cols = [(clearance(x + h * e) - clearance(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.array(cols).T
