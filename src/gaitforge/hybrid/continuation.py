"""Continuation of passive gaits in the slope, fold and period-doubling detection.

Natural-parameter continuation: the fixed point at the previous slopes predicts the next one
(secant extrapolation), Newton corrects it (:func:`gaitforge.hybrid.periodic.find_periodic_gait`).
Between two slopes a real Floquet multiplier passing -1 is a *period doubling* (flip), one
passing +1 (or the branch ending with a multiplier near +1) a *fold*, a complex pair leaving the
unit circle a Neimark–Sacker bifurcation. The flip slope is located by Brent's method on
``min real multiplier + 1``. Past a flip, the period-2 gait is a fixed point of the two-step
map ``P∘P`` started from the period-1 gait displaced along the flip eigenvector (Garcia et al.
1998, "The simplest walking model", fig. 4; Goswami et al. 1998, "A study of the passive gait
of a compass-like biped robot", fig. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from gaitforge.hybrid.periodic import NoGaitFound, PeriodicGait, find_periodic_gait, restricted_multipliers


@dataclass(frozen=True)
class BranchPoint:
    """One gait of a branch: ``slope`` (rad, downhill), section coordinates ``x``, Floquet
    multipliers, step time and length (per step; a period-2 point lists both steps'
    ``stance_angles``)."""

    slope: float
    x: np.ndarray
    multipliers: np.ndarray
    step_time: float
    step_length: float
    stance_angles: tuple[float, ...]
    period: int = 1

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


@dataclass(frozen=True)
class Bifurcation:
    kind: str            # "period doubling", "fold", "Neimark-Sacker"
    slope: float
    multiplier: complex


@dataclass(frozen=True)
class Branch:
    """A continued branch of gaits; ``stopped`` says why it ended early ("" if it did not)."""

    points: tuple[BranchPoint, ...]
    bifurcations: tuple[Bifurcation, ...]
    stopped: str = ""


class Iterated:
    """The ``k``-step map ``P^k`` of a stride map (same interface): fixed points are
    period-``k`` gaits."""

    def __init__(self, stride, k: int = 2):
        self.stride, self.k = stride, k

    def step(self, x):
        results, y = [], np.asarray(x, float)
        for _ in range(self.k):
            res = self.stride.step(y)
            results.append(res)
            if not res.ok:
                return res
            y = self.stride.coordinates_after(res)
        return replace(results[-1], phases=sum((r.phases for r in results), ()),
                       step_time=sum(r.step_time for r in results),
                       step=sum(r.step for r in results))

    def coordinates_after(self, res):
        return self.stride.coordinates_after(res)

    def constraint_rows(self, x):
        return self.stride.constraint_rows(x)

    def linearised(self, x):
        y, J = np.asarray(x, float), None
        for _ in range(self.k):
            y, Jk, why = self.stride.linearised(y)
            if why:
                return y, np.full((len(y), len(y)), np.nan), why
            J = Jk if J is None else Jk @ J
        return y, J, ""

    def stance_angle(self, x):
        return self.stride.stance_angle(x)


def _point(stride, slope, gait: PeriodicGait, period: int) -> BranchPoint:
    xs = [gait.x]
    base = stride.stride if isinstance(stride, Iterated) else stride
    for _ in range(period - 1):
        xs.append(base(xs[-1]))
    return BranchPoint(slope, gait.x, gait.multipliers, gait.step_time / period,
                       gait.step_length / period, tuple(base.stance_angle(x) for x in xs), period)


def _crossings(a: BranchPoint, b: BranchPoint) -> list[Bifurcation]:
    out = []
    ra = np.sort(a.multipliers.real[np.abs(a.multipliers.imag) < 1e-9])
    rb = np.sort(b.multipliers.real[np.abs(b.multipliers.imag) < 1e-9])
    if ra.size and rb.size and (ra[0] + 1) * (rb[0] + 1) < 0:
        out.append(Bifurcation("period doubling", 0.5 * (a.slope + b.slope), -1.0))
    if ra.size and rb.size and (ra[-1] - 1) * (rb[-1] - 1) < 0:
        out.append(Bifurcation("fold", 0.5 * (a.slope + b.slope), 1.0))
    ca = np.max(np.abs(a.multipliers[np.abs(a.multipliers.imag) > 1e-9]), initial=0)
    cb = np.max(np.abs(b.multipliers[np.abs(b.multipliers.imag) > 1e-9]), initial=0)
    if ca and cb and (ca - 1) * (cb - 1) < 0:
        out.append(Bifurcation("Neimark-Sacker", 0.5 * (a.slope + b.slope), complex(1)))
    return out


def continue_in_slope(make_stride: Callable[[float], object], slopes: Sequence[float] | np.ndarray, guess,
                      *, period: int = 1, locate: bool = True, progress=None) -> Branch:
    """Follow a gait through ``slopes`` (rad, downhill positive, in the order given).

    Parameters
    ----------
    make_stride : slope -> stride map (e.g. a :class:`~gaitforge.hybrid.section.StrideMap`)
    slopes : the slopes to visit; ``guess`` is a fixed-point guess at ``slopes[0]``
    period : 1, or 2 for the period-2 branch (fixed points of ``P∘P``)
    locate : locate flips by Brent's method (else at the midpoint of the bracketing slopes)
    progress : optional callable ``(i, n)`` called after each slope

    Returns
    -------
    Branch
        Continuation stops at the first slope where Newton fails; ``stopped`` says why.
    """
    points: list[BranchPoint] = []
    bifs: list[Bifurcation] = []
    stopped = ""
    x = np.asarray(guess, float)
    for i, s in enumerate(slopes):
        if len(points) >= 2:
            a, b = points[-2], points[-1]
            x = b.x + (b.x - a.x) * (s - b.slope) / (b.slope - a.slope)
        stride = make_stride(s) if period == 1 else Iterated(make_stride(s), period)
        try:
            gait = find_periodic_gait(stride, x)
        except NoGaitFound as exc:
            stopped = f"no gait at slope {s:.6g}: {exc}"
            if points and np.max(points[-1].multipliers.real) > 0.9:
                bifs.append(Bifurcation("fold", points[-1].slope, complex(np.max(points[-1].multipliers.real))))
            break
        points.append(_point(stride, s, gait, period))
        if len(points) >= 2:
            for bif in _crossings(points[-2], points[-1]):
                if bif.kind == "period doubling" and locate:
                    bif = replace(bif, slope=locate_flip(make_stride, points[-2], points[-1], period))
                bifs.append(bif)
        if progress is not None:
            progress(i + 1, len(slopes))
    return Branch(tuple(points), tuple(bifs), stopped)


def locate_flip(make_stride, a: BranchPoint, b: BranchPoint, period: int = 1, xtol: float = 1e-7) -> float:
    """Slope between ``a`` and ``b`` where the smallest real multiplier equals -1."""
    def h(s):
        t = (s - a.slope) / (b.slope - a.slope)
        stride = make_stride(s) if period == 1 else Iterated(make_stride(s), period)
        gait = find_periodic_gait(stride, (1 - t) * a.x + t * b.x)
        lam = gait.multipliers
        return float(np.min(lam.real[np.abs(lam.imag) < 1e-9], initial=np.inf)) + 1.0
    return brentq(h, a.slope, b.slope, xtol=xtol)


def period_two_guess(make_stride, point: BranchPoint, slope: float, amplitude: float = 0.02):
    """A guess for the period-2 gait at ``slope`` just past a flip: the period-1 gait at
    ``slope`` displaced by ``amplitude`` along the eigenvector of the multiplier nearest -1."""
    stride = make_stride(slope)
    gait = find_periodic_gait(stride, point.x)
    lam, T = restricted_multipliers(gait.jacobian, stride.constraint_rows(gait.x))
    w, V = np.linalg.eig(T.T @ gait.jacobian @ T)
    v = np.real(T @ V[:, np.argmin(np.abs(w + 1))])
    return gait.x + amplitude * v / np.max(np.abs(v))


def period_two_branch(make_stride, flip: Bifurcation, period_one: Branch, slopes: Sequence[float],
                      amplitude: float = 0.02) -> Branch:
    """Continue the period-2 gait born at ``flip`` through ``slopes`` (all past the flip)."""
    before = [p for p in period_one.points if p.slope <= slopes[0]]
    ref = before[-1] if before else period_one.points[-1]
    for amp in (amplitude, -amplitude, 2 * amplitude, amplitude / 4):
        guess = period_two_guess(make_stride, ref, slopes[0], amp)
        branch = continue_in_slope(make_stride, slopes, guess, period=2)
        if branch.points and abs(branch.points[0].stance_angles[0] - branch.points[0].stance_angles[1]) > 1e-6:
            return branch
    return Branch((), (), "the two-step map converged back onto the period-1 gait")
