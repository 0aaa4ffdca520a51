"""The optimal gait a controller is built from, read from a :class:`~gaitforge.walking.gait.GaitSolution`
or from the JSON that ``gaitforge walk --save`` writes: its summary plus the knots under
``"phases"`` (the five-link path) or under ``"phase_data"`` (the general walking problem, e.g.
the compass gait with single support and an instantaneous transfer; q = (phi, x, y, h)).

The step of Hardt et al., *Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and
Numerical Optimal Control* (section 3.4): single support on foot 1 (its foot at the origin),
heel strike of foot 2 at the step length, double support, liftoff of foot 1 with the impulse p2
along its leg, then the legs swap. Knots are in full coordinates ``q = (phi, x, y, h1, k1, h2, k2)``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class ReferencePhase:
    """Knots of one phase: times from the step's start (N+1,), q, v (N+1, nq), u (N+1, nu_gait),
    contact forces (N+1, 2 k)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    forces: np.ndarray

    def cubic(self):
        """Piecewise-cubic Hermite interpolant of (q, v) in time: the Hermite–Simpson state."""
        from scipy.interpolate import CubicHermiteSpline

        return CubicHermiteSpline(self.t, self.q, self.v, axis=0)


@dataclass(frozen=True)
class GaitReference:
    """The planned gait: its phases and the numbers execution is measured against."""

    single: ReferencePhase
    double: ReferencePhase | None
    step_length: float
    step_time: float
    impulse: float
    cost_per_m: float
    speed: float
    """Average speed in m/min (the walking problem's unit)."""
    case: str = ""

    @property
    def integral_u2(self) -> float:
        """∫ uᵀu dt over one step, from the knots (linear controls, as the collocation)."""
        total = 0.0
        for ph in (self.single, self.double):
            if ph is None:
                continue
            u0, u1, dt = ph.u[:-1], ph.u[1:], np.diff(ph.t)[:, None]
            total += float(np.sum(dt * (u0 * u0 + u0 * u1 + u1 * u1) / 3.0))
        return total

    @property
    def double_support_time(self) -> float:
        return 0.0 if self.double is None else float(self.double.t[-1] - self.double.t[0])


def _phase(d: dict, what: str) -> ReferencePhase:
    try:
        arrays = {k: np.asarray(d[k], float) for k in ("t", "q", "v", "u", "forces")}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"gait file: phase {what} lacks numeric t, q, v, u, forces ({exc})") from None
    n = len(arrays["t"])
    if n < 3 or any(len(a) != n for a in arrays.values()) or not all(np.all(np.isfinite(a)) for a in arrays.values()):
        raise InputError(f"gait file: phase {what} needs at least 3 finite knots of equal count")
    if np.any(np.diff(arrays["t"]) <= 0):
        raise InputError(f"gait file: phase {what} has non-increasing knot times")
    return ReferencePhase(**arrays)


def _general_phases(phases) -> list:
    """The knot phases of a gait of the general walking problem (each phase with its held
    ``contacts``): single support on foot 1, then optionally double support."""
    if not isinstance(phases, list) or not all(isinstance(p, dict) for p in phases):
        raise InputError("gait file: 'phase_data' must list the phases' knots")
    held = [tuple(p.get("contacts", ())) for p in phases]
    if held not in ([("foot1",)], [("foot1",), ("foot1", "foot2")]):
        raise InputError(
            f"gait file: contact sequence {' -> '.join('+'.join(h) for h in held)} is not supported by the "
            "controller (it has laws for single support on foot1, then double support with foot2 or an "
            "instantaneous transfer; a heel-toe gait needs flat-foot, toe-pivot and toe-heel laws: not implemented)"
        )
    return phases


def from_dict(d: dict) -> GaitReference:
    """A reference from the ``gaitforge walk --save`` JSON (one line :class:`InputError` if
    malformed): the five-link path's (knots under ``"phases"``) or the general walking
    problem's (knots under ``"phase_data"``, ``"phases"`` then only summarises them; or knots
    with their held ``"contacts"`` under ``"phases"``)."""
    if not isinstance(d, dict) or ("phases" not in d and "phase_data" not in d):
        raise InputError("gait file: not a saved gait (no 'phases'; write one with gaitforge walk --save)")
    if d.get("success") is False:
        raise InputError("gait file: the saved gait did not solve (success is false)")
    phases = d["phase_data"] if "phase_data" in d else d["phases"]
    if "phase_data" in d or (isinstance(phases, list) and any(isinstance(p, dict) and "contacts" in p for p in phases)):
        phases = _general_phases(phases)  # knots with their held contacts (the general problem's file)
    if not isinstance(phases, list) or not 1 <= len(phases) <= 2:
        raise InputError("gait file: 'phases' must list single support and (optionally) double support")
    single = _phase(phases[0], "single support")
    double = _phase(phases[1], "double support") if len(phases) == 2 else None
    try:
        nums = {k: float(d[k]) for k in ("step_length", "step_time", "impulse", "cost_per_m", "speed_m_per_min")}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"gait file: missing or non-numeric summary field ({exc})") from None
    if not all(math.isfinite(v) for v in nums.values()) or nums["step_length"] <= 0 or nums["step_time"] <= 0:
        raise InputError("gait file: step length and step time must be positive finite numbers")
    return GaitReference(
        single,
        double,
        nums["step_length"],
        nums["step_time"],
        nums["impulse"],
        nums["cost_per_m"],
        nums["speed_m_per_min"],
        str(d.get("case", "")),
    )


def from_solution(sol) -> GaitReference:
    """A reference from a successful :class:`~gaitforge.walking.gait.GaitSolution`."""
    if not sol.success:
        raise InputError(f"the gait did not solve ({sol.status}): nothing to execute")
    ph = [ReferencePhase(p.t, p.q, p.v, p.u, p.forces) for p in sol.phases]
    return GaitReference(
        ph[0],
        ph[1] if len(ph) > 1 else None,
        sol.step_length,
        sol.step_time,
        sol.impulse,
        sol.cost_per_m,
        sol.problem.speed,
        str(getattr(sol.problem, "case", "")),
    )


def load(path: str | Path) -> GaitReference:
    """Read a saved gait JSON file."""
    try:
        d = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError(f"cannot read gait file {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"gait file {path} is not JSON: {exc.msg} at line {exc.lineno}") from None
    return from_dict(d)
