"""The closed-loop stride map of a gait with any contact sequence and its multipliers.

The section is the start of a step (the first phase's points held at rest on the ground, e.g.
the seven-link's flat foot: heel and toe). Its coordinates are the coordinates other than the
base's that the held rows fix, and their rates (:class:`HeldSection`): a point foot (two rows)
fixes the base position, a flat foot (three rows, :func:`gaitforge.walking.formulation_general.
held_rows`) the base position and angle. The stride map runs one closed-loop step
(:func:`.sequence_execution.execute_sequence_gait`) and reads the next step's start in the same
chart, moved back to the section's anchor; the Jacobian at the closed loop's own fixed point by
central differences has the multipliers λ, the gait locally stable iff every |λ| < 1 (Westervelt,
Grizzle, Chevallereau, Choi & Morris, *Feedback Control of Dynamic Bipedal Robot Locomotion*,
2007, ch. 4: Poincaré sections of systems with impulse effects).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import multibody as mb
from ..errors import SolverError
from ..walking.formulation_general import held_rows
from .execution import ExecutionOptions
from .measures import map_multipliers
from .sequence_controller import SequenceController
from .sequence_execution import execute_sequence_gait


@dataclass(frozen=True)
class HeldSection:
    """Section coordinates of ``model`` with ``contacts`` held at ``anchors`` (2 k,)."""

    model: Any
    contacts: tuple[str, ...]
    anchors: np.ndarray

    @property
    def _rows(self) -> list[int]:
        return list(held_rows(self.model, self.contacts))

    @property
    def base(self) -> list[int]:
        """The coordinates the held rows fix: the base position, and its angle for three rows."""
        m = self.model
        ia, ix, iy = (m.coordinate_index(c) for c in m.bodies[0].joint.coordinates)
        return [ix, iy] + ([ia] if len(self._rows) == 3 else [])

    @property
    def free(self) -> list[int]:
        return [i for i in range(self.model.nq) if i not in self.base]

    def _residual(self, q) -> tuple[np.ndarray, np.ndarray]:
        m, rows = self.model, self._rows
        pts = np.asarray(mb.contact_points(m, q), float)
        c = np.concatenate([pts[m.contact_names.index(p)] for p in self.contacts])[rows]
        J = np.asarray(mb.contact_jacobian(m, q, list(self.contacts)), float)[rows]
        return c - np.asarray(self.anchors, float)[rows], J

    def state(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Full ``(q, v)`` of section coordinates ``x`` (Newton on the held rows for the base,
        the base rates from ``J v = 0``)."""
        x = np.asarray(x, float)
        free, base = self.free, self.base
        q, v = np.zeros(self.model.nq), np.zeros(self.model.nq)
        q[free], v[free] = x[: len(free)], x[len(free):]
        for _ in range(50):
            r, J = self._residual(q)
            if np.max(np.abs(r)) < 1e-13:
                break
            q[base] -= np.linalg.solve(J[:, base], r)
        else:
            raise SolverError("section chart: the held points cannot be placed on their anchors")
        _, J = self._residual(q)
        v[base] = -np.linalg.solve(J[:, base], J[:, free] @ v[free])
        return q, v

    def coordinates(self, q, v) -> np.ndarray:
        return np.concatenate([np.asarray(q, float)[self.free], np.asarray(v, float)[self.free]])


def section_of(ctrl: SequenceController) -> HeldSection:
    """The section at the start of ``ctrl``'s gait: its first phase's points where the optimum
    puts them at its first knot."""
    m, ph = ctrl.model, ctrl.gait.phases[0]
    pts = np.asarray(mb.contact_points(m, ph.q[0]), float)
    return HeldSection(m, ph.contacts, np.concatenate([pts[m.contact_names.index(c)] for c in ph.contacts]))


def _moved(ctrl, q, v, anchor, section: HeldSection):
    """The state moved so that the first held point's anchor is the section's (flat ground)."""
    _, ix, iy = (ctrl.model.coordinate_index(c) for c in ctrl.model.bodies[0].joint.coordinates)
    q = np.asarray(q, float).copy()
    q[ix] += section.anchors[0] - anchor[0]
    q[iy] += section.anchors[1] - anchor[1]
    return q, v


def stride_map(ctrl: SequenceController, section: HeldSection, x, options: ExecutionOptions):
    """One closed-loop step from section coordinates ``x``; None if it fell."""
    res = execute_sequence_gait(ctrl.gait, ctrl.model, 1, *section.state(x), options=options, record=False,
                                controller=ctrl)
    if res.fell:
        return None
    return section.coordinates(*_moved(ctrl, res.final_q, res.final_v, res.final_anchor, section))


def sequence_multipliers(
    ctrl: SequenceController,
    settle: int = 3,
    delta: float = 1e-4,
    options: ExecutionOptions = ExecutionOptions(rtol=1e-9, atol=1e-10),
):
    """Multipliers of the closed-loop stride map at its fixed point, reached by ``settle`` steps
    from the optimum's start. The tolerances are tight because the map is nearly constant (the
    time-indexed flat foot returns the state to the plan), so that the integrator's noise over
    ``delta`` would dominate it at looser ones (docs/feet_execution.md compares both). Returns
    ``(lambdas by decreasing modulus, fixed point x*, residual |P(x*) - x*|)``, or None when a run
    falls."""
    section = section_of(ctrl)
    ph = ctrl.gait.phases[0]
    res = execute_sequence_gait(ctrl.gait, ctrl.model, settle, ph.q[0], ph.v[0], options=options, record=False,
                                controller=ctrl)
    if res.fell:
        return None
    x = section.coordinates(*_moved(ctrl, res.final_q, res.final_v, res.final_anchor, section))
    return map_multipliers(lambda y: stride_map(ctrl, section, y, options), x, delta)
