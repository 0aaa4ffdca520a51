"""What an execution measured, against the optimum it executes; the closed-loop stride map.

Steady state is the second half of the completed steps (at least one step). The cost per metre
is the walking problem's, Hardt et al. eq. (4)–(5): (∫ uᵀu dt + p2²) / step length, here summed
over the steady steps in simulation. The stride map is the state at the start of single support
(after the liftoff impulse and the leg swap: the gait's own initial state) to the same state one
step later, in the section coordinates of :class:`gaitforge.hybrid.section.SectionChart` (every
coordinate but the base position, and their rates; the stance foot at rest on its anchor). Its
Jacobian at the closed loop's own fixed point, by central finite differences, has the
multipliers λ; the gait is locally stable iff every |λ| < 1 (Westervelt, Grizzle, Chevallereau,
Choi & Morris, *Feedback Control of Dynamic Bipedal Robot Locomotion*, 2007, ch. 4: the method of
Poincaré sections for systems with impulse effects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hybrid.section import SectionChart
from .execution import ExecutionOptions, ExecutionResult, execute
from .loop import ClosedLoop


@dataclass(frozen=True)
class Measures:
    steps_completed: int
    fell: bool
    fall_reason: str
    fall_time: float | None
    cost_per_m_planned: float
    cost_per_m_measured: float | None
    integral_u2_planned: float
    integral_u2_measured: float | None
    speed_planned: float
    speed_measured: float | None
    """m/min, as the walking problem's speed."""
    step_length_planned: float
    step_length_measured: float | None
    max_tracking_error: float | None
    saturated_fraction: float | None
    min_clearance: float | None

    def as_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


def measure(result: ExecutionResult, planned: dict) -> Measures:
    """Steady-state numbers of ``result`` against the design's ``planned`` ones."""
    st = result.steps[len(result.steps) // 2 :]
    cost = u2 = speed = length = err = sat = clear = None
    if st:
        L = sum(s.step_length for s in st)
        T = sum(s.duration for s in st)
        cost = sum(s.integral_u2 + s.impulse**2 for s in st) / L
        u2 = sum(s.integral_u2 for s in st) / len(st)
        speed, length = 60.0 * L / T, L / len(st)
    if result.steps:
        err = max(s.max_tracking_error for s in result.steps)
        sat = float(np.mean([s.saturated_fraction for s in result.steps]))
        clear = min(s.min_clearance for s in result.steps)
    return Measures(
        result.steps_completed,
        result.fell,
        result.fall_reason,
        result.fall_time,
        planned.get("cost_per_m", float("nan")),
        cost,
        planned.get("integral_u2", float("nan")),
        u2,
        planned.get("speed", float("nan")),
        speed,
        planned.get("step_length", float("nan")),
        length,
        err,
        sat,
        clear,
    )


def _relative(loop, q, v, anchor):
    """State with the stance foot moved to the origin (the section is translation invariant)."""
    from .design import root_indices

    _, ix, iy = root_indices(loop.model)
    q = q.copy()
    q[ix] -= anchor[0]
    q[iy] -= anchor[1]
    return q, v


def stride_map(loop: ClosedLoop, chart: SectionChart, x, options: ExecutionOptions):
    """One closed-loop step from section coordinates ``x``; None if it fell."""
    q, v = chart.state(x)
    res = execute(loop, q, v, steps=1, options=options)
    if res.fell:
        return None
    qn, vn = _relative(loop, res.final_q, res.final_v, res.final_anchor)
    return chart.coordinates(qn, vn)


CLOSED_LOOP_MULTIPLIER_OPTIONS = ExecutionOptions(rtol=1e-10, atol=1e-11, method="DOP853")
"""Integration of the closed-loop stride map for its multipliers (three settling steps, central
differences of 1e-5): the differences need the integrator well below their step. At rtol 1e-8
the 50 m/min optimum's largest |λ| came out 1.75 (0.18 with a step of 1e-6, 2.4 with 1e-4)
while it walks 20 steps unperturbed, and the 12 m/min one's 0.30 with DOP853 (0.08 or 0.16 with
the default method, changing from run to run with the optimum's last digits); at rtol 1e-10 they
are 0.090 and 0.080, and six settling steps instead of three move them by less than 2e-4
(docs/closed_loop.md, "Stride map")."""


def multipliers(
    loop: ClosedLoop,
    q0,
    v0,
    settle: int = 6,
    delta: float = 1e-5,
    options: ExecutionOptions = ExecutionOptions(rtol=1e-9, atol=1e-10, method="DOP853"),
):
    """Multipliers of the closed-loop stride map at its fixed point, reached by ``settle``
    steps from ``(q0, v0)``. Returns ``(lambdas sorted by modulus, fixed point x*, residual
    |P(x*) - x*|)``, or ``None`` when the settling run (or a perturbed step) falls.
    """
    chart = SectionChart(loop.plant, "foot1")
    res = execute(loop, q0, v0, steps=settle, options=options)
    if res.fell:
        return None
    x = chart.coordinates(*_relative(loop, res.final_q, res.final_v, res.final_anchor))
    return map_multipliers(lambda y: stride_map(loop, chart, y, options), x, delta)


def map_multipliers(step_map, x, delta: float):
    """Eigenvalues of a stride map's Jacobian at ``x`` (n,) by central differences of step
    ``delta`` in each coordinate: ``(lambdas by decreasing modulus, x, residual |P(x) - x|)``, or
    None when ``step_map`` (x (n,) -> P(x) (n,), or None on a fall) falls at any of its 2n + 1
    evaluations."""
    px = step_map(x)
    if px is None:
        return None
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = delta
        plus, minus = step_map(x + e), step_map(x - e)
        if plus is None or minus is None:
            return None
        cols.append((plus - minus) / (2 * delta))
    lam = np.linalg.eigvals(np.column_stack(cols))
    return lam[np.argsort(-np.abs(lam))], x, float(np.max(np.abs(px - x)))


def integral_u2_by_phase(result: ExecutionResult) -> dict[str, np.ndarray]:
    """∫ u_j² dt per actuator j (nu,), per phase (``"single"``, ``"double"``), averaged over the
    steady steps (the second half) of a recorded ``result`` (Simpson's rule on the samples, as
    the step records): where a closed loop's extra cost goes."""
    from scipy.integrate import simpson

    steady = {s.index for s in result.steps[len(result.steps) // 2 :]}
    out: dict[str, np.ndarray] = {}
    for seg in result.segments:
        if seg.step not in steady or len(seg.t) < 2:
            continue
        w = simpson(seg.u**2, x=seg.t, axis=0) if len(seg.t) > 2 else np.diff(seg.t)[0] * np.mean(seg.u**2, axis=0)
        out[seg.phase] = out.get(seg.phase, 0.0) + w / max(1, len(steady))
    return out


def planned_u2_by_phase(ref) -> dict[str, np.ndarray]:
    """The optimum's ∫ u_j² dt per actuator and phase (linear controls between knots, as
    :attr:`~.reference.GaitReference.integral_u2`)."""
    out = {}
    for name, ph in (("single", ref.single), ("double", ref.double)):
        if ph is not None:
            u0, u1, dt = ph.u[:-1], ph.u[1:], np.diff(ph.t)[:, None]
            out[name] = np.sum(dt * (u0 * u0 + u0 * u1 + u1 * u1) / 3.0, axis=0)
    return out
