"""Beyond the papers: passive dynamic walking, and the optimal gaits walked in closed loop.

Neither Khan & Chen nor Hardt et al. ask whether a gait is stable or whether a robot could
walk it. This pipeline shows what gaitforge adds, with the same paper-versus-gaitforge tables
where published numbers exist:

* ``beyond_passive``: the simplest walker of Garcia, Chatterjee, Ruina & Coleman, "The simplest
  walking model: stability, complexity, and scaling" (1998) — its fixed points, step period,
  Floquet multipliers and first period doubling against the published values, and Bhounsule's
  near-simplest check (M = 1000, m = 1) — and the compass gait of Goswami, Thuilot & Espiau,
  "A study of the passive gait of a compass-like biped robot: symmetry and chaos" (1998) at 3°
  with its bifurcation diagram in the slope (:mod:`gaitforge.hybrid`);
* ``beyond_closed_loop``: the five-link minimum-energy gaits of Hardt et al. executed over many
  steps by the virtual-constraint controller of Westervelt et al., *Feedback Control of Dynamic
  Bipedal Robot Locomotion* (2007) (:mod:`gaitforge.control`): measured against planned cost,
  speed and step length, tracking errors, closed-loop multipliers, the stride map after a push,
  an animation, and (full runs) the robustness margins: pushes, ground steps, mass errors;
* ``beyond_stability``: the open-loop Floquet multipliers of the 12 m/min optimum (replayed
  torques, :mod:`gaitforge.hybrid.replay`) beside the closed-loop ones;
* ``beyond_feet`` (:mod:`.feet`): Hardt et al.'s open question, where the speed of least energy
  per metre lies for a biped with feet (the seven-link with heel-toe feet against the five-link).

``ctx.quick`` solves the 12 m/min optimum only, walks it a few steps with a push, and skips the
closed-loop multipliers and robustness margins.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .stage import Comparison, Context, Stage, StageOutput, Table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

PAPER = "beyond"

GARCIA = "Garcia et al. (1998)"
BHOUNSULE = "Bhounsule, simplest-walker code"
GARCIA_SLOPE = 0.009
"""Garcia et al. (1998): the slope (rad) of their worked example."""
GARCIA_LONG = {"theta*": 0.2003109005, "theta'*": -0.1998324729}
"""Garcia et al. (1998): the long-period (stable) gait just after heel strike, to 10 digits."""
GARCIA_SHORT = {"theta*": 0.1939373696, "theta'*": -0.2038669273}
"""Garcia et al. (1998): the short-period (unstable) gait, to 10 digits."""
GARCIA_PERIOD = 3.8825
"""Garcia et al. (1998): step period of the long-period gait (dimensionless time)."""
GARCIA_MULTIPLIER = complex(-0.1901, 0.5576)
"""Garcia et al. (1998): the complex pair of the long-period gait (four digits)."""
GARCIA_MODULUS = 0.589
"""Garcia et al. (1998): |λ| of that pair (three digits)."""
GARCIA_SHORT_MULTIPLIERS = (4.004, 0.460)
"""Garcia et al. (1998): the short-period gait's real multipliers (three digits)."""
GARCIA_FLIP = 0.0151
"""Garcia et al. (1998): the long-period gait is stable for 0 < γ < 0.015, losing stability by
period doubling near γ = 0.0151."""
BHOUNSULE_STATE = (0.200161072169750, -0.199906060087682, 0.400322144339512, -0.015805473227965)
"""Bhounsule's simplest-walker tutorial code (M = 1000, m = 1, γ = 0.009): ``[θ, θ', φ, φ']``
just after heel strike, to 15 digits."""
COMPASS_SLOPE_DEG = 3.0
"""Goswami et al. (1998): the compass gait's nominal slope (degrees)."""

SPEEDS = (12.0, 50.0)
"""The Hardt et al. optima walked in closed loop (m/min): near the least energy per metre, and fast."""


def _abs_tol(value: float, tol: float) -> float:
    """An absolute tolerance as the relative one :class:`Comparison` carries."""
    return tol / abs(value)


# --------------------------------------------------------------------------- passive walking
def _garcia_comparisons(long_gait, short_gait, flip) -> tuple[list[Comparison], list[list]]:
    """Garcia et al.'s numbers beside ours, with the tolerance each is quoted to."""
    pair = max(long_gait.multipliers, key=lambda z: z.imag)
    entries = [
        ("long-period gait θ*", GARCIA_LONG["theta*"], long_gait.x[0], 1e-9, "10 digits given"),
        ("long-period gait θ'*", GARCIA_LONG["theta'*"], long_gait.x[1], 1e-9, "10 digits given"),
        ("step period", GARCIA_PERIOD, long_gait.step_time, 5e-5, "5 digits given"),
        ("multiplier Re λ", GARCIA_MULTIPLIER.real, pair.real, 1e-4, "4 digits given"),
        ("multiplier Im λ", GARCIA_MULTIPLIER.imag, pair.imag, 1e-4, "4 digits given"),
        ("|λ| (long-period gait)", GARCIA_MODULUS, abs(pair), 5e-4, "3 digits given"),
        ("short-period gait θ*", GARCIA_SHORT["theta*"], short_gait.x[0], 1e-9, "10 digits given"),
        ("short-period gait θ'*", GARCIA_SHORT["theta'*"], short_gait.x[1], 1e-9, "10 digits given"),
    ]
    short = sorted(short_gait.multipliers.real, reverse=True)
    entries += [(f"short-period multiplier {k + 1}", p, o, 1e-3, "3 digits given")
                for k, (p, o) in enumerate(zip(GARCIA_SHORT_MULTIPLIERS, short))]
    entries.append(("first period doubling γ", GARCIA_FLIP, flip, 1e-4, "stable for 0 < γ < 0.015"))
    comps = [Comparison(f"simplest walker (limit m/M → 0): {q}", p, float(o), "rad" if "θ" in q or "γ" in q else "",
                        tolerance=_abs_tol(p, tol), remark=f"{GARCIA}; ±{tol:g} absolute ({why})")
             for q, p, o, tol, why in entries]
    rows = [[q, p, float(o), float(o) - p, tol, GARCIA] for q, p, o, tol, _ in entries]
    return comps, rows


def _bhounsule(walker_gait) -> tuple[list[Comparison], list[list]]:
    """Bhounsule's near-simplest fixed point against ours in Garcia's angles."""
    x = walker_gait.x
    ours = (x[0] + GARCIA_SLOPE, x[2], x[0] - x[1], x[2] - x[3])  # leg angles -> θ, θ', φ, φ'
    names = ("θ", "θ'", "φ", "φ'")
    comps = [Comparison(f"near-simplest walker (M = 1000, m = 1): {n}", p, float(o), tolerance=_abs_tol(p, 1e-8),
                        remark=f"{BHOUNSULE}; ±1e-8 absolute (15 digits given; our integration tolerance 1e-11)")
             for n, p, o in zip(names, BHOUNSULE_STATE, ours)]
    rows = [[f"near-simplest {n}", p, float(o), float(o) - p, 1e-8, BHOUNSULE]
            for n, p, o in zip(names, BHOUNSULE_STATE, ours)]
    return comps, rows


def _passive_slopes(quick: bool):
    limit = np.linspace(0.002, 0.019, 18 if quick else 69)
    compass_deg = np.linspace(1.0, 5.0, 17 if quick else 33)  # 0.5° steps lose the period-2 gait at 5°
    return limit, np.radians(compass_deg)


def _compass_rows(diagram) -> list[list]:
    rows = []
    for p in diagram.period_one.points:
        lam = p.multipliers
        rows.append([math.degrees(p.slope), p.slope, p.stance_angles[0], p.step_time, p.step_length,
                     float(np.max(np.abs(lam))), ", ".join(f"{z.real:.4f}{z.imag:+.4f}i" for z in lam), p.stable])
    return rows


def _passive_text(long_gait, near, flip, compass, diagram, flip2) -> str:
    """Prose for the passive stage: every number computed, every claim checked first."""
    c_flips = [b for b in diagram.period_one.bifurcations if b.kind == "period doubling"]
    assert long_gait.stable and near.stable and compass.stable, "the reference passive gaits must be stable"
    assert c_flips, "the compass branch must lose stability by period doubling in the slopes continued"
    assert all(p.stable == (p.slope < c_flips[0].slope) for p in diagram.period_one.points)
    lam = max(long_gait.multipliers, key=lambda z: z.imag)
    first, last = diagram.period_one.points[0], diagram.period_one.points[-1]
    second = (f" The period-2 gait doubles again at γ = {flip2:.6f} rad." if flip2 is not None else "")
    return (
        "Passive walkers have no actuation: they walk down a slope on gravity alone, and a gait is a fixed "
        "point of the stride map (Poincaré section just after heel strike). Fixed points by Newton's method, "
        "Floquet multipliers from the variational equations with saltation at each event "
        "(`gaitforge.hybrid`), continuation in the slope with flip detection.\n\n"
        f"**Simplest walker** (Garcia et al. 1998, γ = {GARCIA_SLOPE:g} rad): the long-period gait has step "
        f"period {long_gait.step_time:.6f} and multipliers {lam.real:.6f} ± {abs(lam.imag):.6f}i "
        f"(|λ| = {abs(lam):.6f}, stable); it loses stability by period doubling at γ = {flip:.6f} rad.{second} "
        "The finite-mass walker (M = 1000, m = 1) is computed on the multibody kernel, not the limit "
        f"equations; its multipliers have largest modulus {near.max_abs_multiplier:.6f}.\n\n"
        f"**Compass gait** (Goswami et al. 1998, m_H = 10 kg, m = 5 kg, l = 1 m) at {COMPASS_SLOPE_DEG:g}°: step "
        f"period {compass.step_time:.6f} s, step length {compass.step_length:.6f} m, largest |λ| = "
        f"{compass.max_abs_multiplier:.6f} (stable). Continued from {math.degrees(first.slope):g}° "
        f"to {math.degrees(last.slope):g}°, it is stable below a period doubling at "
        f"{math.degrees(c_flips[0].slope):.4f}° and unstable above it. No published digits of this gait are "
        "compared here; the table lists the computed gaits."
    )


def _passive_figures(long_gait, limit_diagram, compass, compass_diagram) -> dict:
    from ..plotting.passive import figure_bifurcation, figure_multiplier_path, figure_multipliers

    refs = [(GARCIA, [GARCIA_MULTIPLIER, GARCIA_MULTIPLIER.conjugate()])]
    return {
        "beyond_simplest_multipliers": figure_multipliers(long_gait.multipliers,
                                                          f"simplest walker, γ = {GARCIA_SLOPE:g} rad", refs),
        "beyond_simplest_bifurcation": figure_bifurcation(limit_diagram, "simplest walker (m/M → 0)"),
        "beyond_simplest_multiplier_path": figure_multiplier_path(limit_diagram,
                                                                  "simplest walker: period-1 multipliers"),
        "beyond_compass_multipliers": figure_multipliers(compass.multipliers,
                                                         f"compass gait, {COMPASS_SLOPE_DEG:g}°"),
        "beyond_compass_bifurcation": figure_bifurcation(compass_diagram, "compass gait (Goswami et al.)"),
    }


def _run_passive(ctx: Context) -> StageOutput:
    from ..hybrid.passive import REFERENCE_GAITS, bifurcation_diagram, gait_at, resolve_walker
    from ..hybrid.periodic import find_periodic_gait
    from ..hybrid.simplest import LimitWalker

    limit_slopes, compass_slopes = _passive_slopes(ctx.quick)
    ctx.progress(0, 4, "simplest walker fixed points")
    long_gait = find_periodic_gait(LimitWalker(GARCIA_SLOPE), list(GARCIA_LONG.values()))
    short_gait = find_periodic_gait(LimitWalker(GARCIA_SLOPE), list(GARCIA_SHORT.values()))
    near = find_periodic_gait(resolve_walker("simplest_walker").make_stride(GARCIA_SLOPE),
                              REFERENCE_GAITS["simplest_walker"][1])
    ctx.progress(1, 4, "simplest walker bifurcation diagram")
    limit_diagram = bifurcation_diagram(resolve_walker("garcia_limit"), limit_slopes)
    flips = [b.slope for b in limit_diagram.period_one.bifurcations if b.kind == "period doubling"]
    flip = flips[0] if flips else float("nan")
    p2 = limit_diagram.period_two
    flip2 = next((b.slope for b in p2.bifurcations if b.kind == "period doubling"), None) if p2 else None
    ctx.progress(2, 4, "compass gait")
    compass_walker = resolve_walker("goswami_compass")
    compass = gait_at(compass_walker, math.radians(COMPASS_SLOPE_DEG))
    ctx.progress(3, 4, "compass bifurcation diagram")
    compass_diagram = bifurcation_diagram(compass_walker, compass_slopes)
    ctx.progress(4, 4, "done")
    comps, rows = _garcia_comparisons(long_gait, short_gait, flip)
    c2, r2 = _bhounsule(near)
    comps += c2
    rows += r2
    c_flip = next(b.slope for b in compass_diagram.period_one.bifurcations if b.kind == "period doubling")
    comps.append(Comparison(f"compass gait at {COMPASS_SLOPE_DEG:g}°: largest |λ|", "stable (|λ| < 1)",
                            compass.max_abs_multiplier, remark="Goswami et al. (1998): a stable passive gait"))
    comps.append(Comparison("compass gait: first period doubling", "period-doubling route to chaos",
                            math.degrees(c_flip), "deg", remark="Goswami et al. (1998) give the route, not the slope"))
    tables = [
        Table("beyond_passive_simplest", "Simplest walker: published versus gaitforge",
              ["quantity", "published", "gaitforge", "difference", "tolerance (absolute)", "source"], rows,
              note="Angles in rad, time in units of sqrt(l/g). θ: stance-leg angle from the slope normal, "
                   "φ: angle between the legs, just after heel strike."),
        Table("beyond_passive_compass", "Compass gait (Goswami et al. 1998): period-1 gaits across slopes",
              ["slope (deg)", "slope (rad)", "stance angle (rad)", "step period (s)", "step length (m)",
               "max |λ|", "multipliers", "stable"], _compass_rows(compass_diagram)),
    ]
    figures = _passive_figures(long_gait, limit_diagram, compass, compass_diagram)
    raw = {"simplest_long": {"x": long_gait.x, "step_time": long_gait.step_time, "multipliers": long_gait.multipliers},
           "simplest_short": {"x": short_gait.x, "multipliers": short_gait.multipliers},
           "near_simplest": {"x": near.x, "multipliers": near.multipliers},
           "simplest_flip": flip, "simplest_second_flip": flip2, "compass_flip": c_flip,
           "compass_3deg": {"x": compass.x, "step_time": compass.step_time, "step_length": compass.step_length,
                            "multipliers": compass.multipliers},
           "slopes": {"simplest": limit_slopes, "compass": compass_slopes}}
    raw = _complex_to_pairs(raw)
    return StageOutput(figures=figures, tables=tables, comparisons=comps, raw=raw,
                       text=_passive_text(long_gait, near, flip, compass, compass_diagram, flip2))


def _complex_to_pairs(obj):
    """Complex arrays as ``[re, im]`` pairs, for JSON."""
    if isinstance(obj, dict):
        return {k: _complex_to_pairs(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray) and np.iscomplexobj(obj):
        return [[float(z.real), float(z.imag)] for z in obj]
    return obj


# --------------------------------------------------------------------------- closed loop
def _speeds(quick: bool) -> tuple[float, ...]:
    return SPEEDS[:1] if quick else SPEEDS


def _steps(quick: bool) -> tuple[int, int]:
    """Steps of the plain run and of the pushed run."""
    return (3, 5) if quick else (20, 10)


MARGIN_RECOVER = 10
"""Steps after a disturbance the biped must walk without falling for a margin's bisection to
count it as survived (the default of :func:`gaitforge.control.robustness.margins`)."""

PUSH = (-1.0, 1)
"""The push of the stride-map figure: N·s (backward), in single support of step 2 (0-based 1)."""


class SharedOptima:
    """The optima and closed-loop multipliers of one reproduce run, computed once each.

    The closed-loop and stability stages both need the 12 m/min optimum and its closed-loop
    multipliers. :func:`stages` creates one of these for the stages it returns, so the results
    live as long as the caller keeps those stages, and two callers never share them.
    """

    def __init__(self) -> None:
        from ..memo import Memo

        self._optima: dict[float, Any] = {}
        self._multipliers: dict[float, Any] = {}
        self.memo = Memo()
        """The controllers' built CasADi functions, shared by every execution of the run."""

    def optimum(self, speed: float):
        """The five-link minimum-energy gait of Hardt et al. at ``speed`` (m/min), liftoff
        allowed, no ankle torque, on a refined mesh."""
        if speed not in self._optima:
            from ..walking.continuation import solve_gait
            from ..walking.problem import GaitProblem

            sol = solve_gait(GaitProblem(speed=speed), mesh_tol=0.01)
            if not sol.success:
                raise RuntimeError(f"the {speed:g} m/min optimum did not solve ({sol.status})")
            self._optima[speed] = sol
        return self._optima[speed]

    def closed_loop_multipliers(self, speed: float):
        """Multipliers of the closed-loop stride map (sorted by modulus), fixed-point residual."""
        if speed not in self._multipliers:
            from ..control.measures import CLOSED_LOOP_MULTIPLIER_OPTIONS, multipliers

            # the settings of `gaitforge execute` and `stability --controller`: at a looser
            # tolerance the differences gave 0.08 or 0.16 for the 12 m/min optimum by turns
            loop, (q0, v0), _ = _loop(self.optimum(speed), self.memo)
            out = multipliers(loop, q0, v0, settle=3, options=CLOSED_LOOP_MULTIPLIER_OPTIONS)
            if out is None:
                raise RuntimeError(f"the {speed:g} m/min closed loop fell while its multipliers were computed")
            self._multipliers[speed] = (out[0], out[2])
        return self._multipliers[speed]


@dataclass(frozen=True)
class _WithOptima:
    """A stage's ``run(ctx)`` that reads the pipeline's :class:`SharedOptima`."""

    fn: Callable[[Context, SharedOptima], StageOutput]
    shared: SharedOptima

    def __call__(self, ctx: Context) -> StageOutput:
        return self.fn(ctx, self.shared)


def _loop(sol, memo=None):
    from ..control import reference

    return _loop_of_reference(reference.from_solution(sol), memo)


def _loop_of_reference(ref, memo=None):
    from ..control.design import design_controller
    from ..control.execution import reference_start
    from ..control.loop import ClosedLoop
    from ..models import five_link

    model = five_link()
    return ClosedLoop(design_controller(ref, model), model, memo=memo), reference_start(ref), model


def _walk(speed: float, quick: bool, progress, shared: SharedOptima) -> dict:
    """One optimum walked in closed loop: measures, and the pushed run for the stride map
    (picklable: the optimum's reference, not its solution). ``progress(k, label)``: k of 3."""
    from ..control import reference
    from ..control.execution import Push, execute
    from ..control.measures import measure

    progress(0, f"{speed:g} m/min: solving the optimum")
    sol = shared.optimum(speed)
    progress(1, f"{speed:g} m/min: walking")
    ref = reference.from_solution(sol)
    loop, start, _ = _loop_of_reference(ref, shared.memo)
    plain, pushed_steps = _steps(quick)
    q0, v0 = start
    res = execute(loop, q0, v0, steps=plain)
    if res.fell:
        raise RuntimeError(f"the {speed:g} m/min optimum fell in closed loop: {res.fall_reason}")
    pushed = execute(loop, q0, v0, steps=pushed_steps, push=Push(PUSH[0], PUSH[1]))
    lam = resid = None
    if not quick:
        progress(2, f"{speed:g} m/min: closed-loop multipliers")
        lam, resid = shared.closed_loop_multipliers(speed)
    return {"speed": speed, "reference": ref, "result": res, "pushed": pushed, "start": start,
            "measures": measure(res, loop.design.planned), "multipliers": lam, "residual": resid}


def _walk_both(speed: float, quick: bool, shared: SharedOptima, progress=lambda k, label: None) -> tuple[dict, dict]:
    """``(walk, robust walk)`` of the optimum of ``speed`` (:func:`_walk`, :func:`_robust_walk`)."""
    walk = _walk(speed, quick, progress, shared)
    progress(3, f"{speed:g} m/min: the robust optimum")
    return walk, _robust_walk(speed, quick, shared)


def _walk_alone(speed: float, quick: bool) -> tuple[dict, dict]:
    """:func:`_walk_both` in a worker process, on optima and built functions of its own."""
    return _walk_both(speed, quick, SharedOptima())


def _walk_speeds(speeds, quick: bool, shared: SharedOptima, progress) -> tuple[list, list]:
    """The walks and robust walks of every speed; with two, the second speed's in a worker
    process meanwhile (:func:`.workers.beside`: its progress is seen when it ends). The first
    speed's optimum and multipliers stay in ``shared`` for the stability stage."""
    from functools import partial

    from .workers import beside

    def mine(k):
        return partial(_walk_both, speeds[k], quick, shared, lambda j, label: progress(4 * k + j, label))

    if len(speeds) == 2:
        pairs = list(beside(mine(0), partial(_walk_alone, speeds[1], quick)))
    else:
        pairs = [mine(k)() for k in range(len(speeds))]
    return [w for w, _ in pairs], [r for _, r in pairs]


def _robust_walk(speed: float, quick: bool, shared: SharedOptima) -> dict:
    """The robust optimum of ``speed`` (the walking problem's optional bounds of
    :data:`gaitforge.walking.optional_bounds.ROBUST`, started from the optimum without them),
    walked as the optimum is. Its margins are docs/closed_loop.md's ("Robust optima",
    docs/make_robust_optima.py): their bisections would double the stage's time."""
    from ..control.execution import execute
    from ..control.measures import measure
    from ..walking.optional_bounds import ROBUST, solve_from_unbounded
    from ..walking.problem import GaitProblem, WalkingBounds

    free = shared.optimum(speed)
    sol, _ = solve_from_unbounded(GaitProblem(speed=speed, bounds=WalkingBounds(**ROBUST[speed])), free=free)
    if not sol.success:
        raise RuntimeError(f"the {speed:g} m/min robust optimum did not solve ({sol.status})")
    loop, (q0, v0), _ = _loop(sol, shared.memo)
    res = execute(loop, q0, v0, steps=_steps(quick)[0], record=False)
    return {"speed": speed, "bounds": ROBUST[speed], "cost": sol.cost_per_m, "free_cost": free.cost_per_m,
            "result": res, "measures": None if res.fell else measure(res, loop.design.planned)}


def _robust_rows(robust) -> list[list]:
    rows = []
    for r in robust:
        m = r["measures"]
        rows.append([r["speed"], ", ".join(f"{k} = {v:g}" for k, v in r["bounds"].items()), r["cost"],
                     100 * (r["cost"] / r["free_cost"] - 1), r["result"].steps_completed,
                     None if m is None else m.cost_per_m_measured])
    return rows


def _settled_state(result) -> np.ndarray:
    """The unpushed run's last step start, relative to its stance foot: the closed-loop orbit the
    pushed run is measured against (in the form :func:`figure_stride_convergence` uses)."""
    last = result.steps[-1]
    q = np.array(last.start_q, float)
    q[1] -= last.anchor[0]
    q[2] -= last.anchor[1]
    return np.r_[q, last.start_v]


def _measure_rows(walks) -> list[list]:
    rows = []
    for w in walks:
        m, lam = w["measures"], w["multipliers"]
        rows.append([w["speed"], m.steps_completed, m.cost_per_m_planned, m.cost_per_m_measured,
                     m.cost_per_m_measured / m.cost_per_m_planned - 1, m.speed_planned, m.speed_measured,
                     m.step_length_planned, m.step_length_measured, m.max_tracking_error, m.saturated_fraction,
                     m.min_clearance, None if lam is None else float(np.max(np.abs(lam)))])
    return rows


def _margins(walks, quick: bool, progress) -> dict:
    """Every robustness margin of each walked optimum (full runs only), by the bisections of
    :func:`gaitforge.control.robustness.margins` (pushes in single and double support of step 3,
    a ground step a quarter step ahead of step 3's stance foot, all link masses scaled), each
    counted as survived when :data:`MARGIN_RECOVER` more steps are walked; found in two worker
    processes (:func:`gaitforge.control.robustness.parallel_margins`). Label -> as_dict()."""
    if quick:
        return {}
    from functools import partial

    from ..control.robustness import parallel_margins

    walkers = {f"{w['speed']:g} m/min": partial(margin_walker, w["reference"])
               for w in walks}
    found = parallel_margins(walkers, workers=2, progress=progress, recover=MARGIN_RECOVER)
    return {label: m.as_dict() for label, m in found.items()}


def margin_walker(ref):
    """The five-link controller of the optimum ``ref`` walking from its start, with its own
    store of built functions: the walker :func:`gaitforge.control.robustness.margins` bisects
    (built in a worker process, whose jobs share it)."""
    from ..control.robustness import ClosedLoopWalker
    from ..memo import Memo

    loop, (q0, v0), _ = _loop_of_reference(ref, Memo())
    return ClosedLoopWalker(loop, q0, v0)


def _margin_rows(margins: dict) -> list[list]:
    return [[label, m["push_forward"], m["push_backward"], m["push_double_forward"], m["push_double_backward"],
             1000 * m["step_down"], 1000 * m["step_up"], 100 * m["mass_heavier"], 100 * m["mass_lighter"]]
            for label, m in margins.items()]


def _margin_text(margins: dict) -> str:
    """The margins as computed, and what a zero means (the smallest probe fell)."""
    parts = []
    for label, m in margins.items():
        parts.append(f"at {label} pushes of up to {m['push_forward']:.3g} N·s forward and {m['push_backward']:.3g} "
                     f"N·s backward in single support, {m['push_double_forward']:.3g} and "
                     f"{m['push_double_backward']:.3g} N·s in double support; a step down of "
                     f"{1000 * m['step_down']:.3g} mm and up of {1000 * m['step_up']:.3g} mm; all masses "
                     f"{100 * m['mass_heavier']:.3g} % heavier and {100 * m['mass_lighter']:.3g} % lighter")
    zeros = sorted({name for m in margins.values() for name, key in
                    (("step down", "step_down"), ("step up", "step_up"), ("a lighter biped", "mass_lighter"),
                     ("a forward push in double support", "push_double_forward")) if m[key] == 0.0})
    text = (f"Robustness (bisection; survived = {MARGIN_RECOVER} more steps walked): " + "; ".join(parts) + ".")
    if zeros:
        text += (f" A margin of 0 means the smallest probe already fell ({', '.join(zeros)}): "
                 "docs/closed_loop.md, \"What does not work yet\", says why.")
    return text


def _closed_loop_text(walks, margins: dict, quick: bool) -> str:
    """Prose for the closed-loop stage: computed numbers, claims asserted first."""
    parts = []
    for w in walks:
        m, res = w["measures"], w["result"]
        assert not res.fell and m.steps_completed == len(res.steps)
        rel = m.cost_per_m_measured / m.cost_per_m_planned - 1
        s = (f"At {w['speed']:g} m/min the controller walks all {m.steps_completed} steps; over the second half the "
             f"cost per metre is {m.cost_per_m_measured:.4g} against the optimum's {m.cost_per_m_planned:.4g} "
             f"({100 * rel:+.1f} %), the speed {m.speed_measured:.3g} m/min (planned {m.speed_planned:.3g}), the step "
             f"{m.step_length_measured:.3g} m (planned {m.step_length_planned:.3g}); the largest virtual-constraint "
             f"error is {m.max_tracking_error:.2g} rad.")
        if w["multipliers"] is not None:
            top = float(np.max(np.abs(w["multipliers"])))
            assert top < 1.0, "a walked gait must have a stable closed-loop stride map"
            s += (f" The closed-loop stride map's largest multiplier is |λ| = {top:.3g} (fixed point to "
                  f"{w['residual']:.1e}): the gait is locally exponentially stable.")
        parts.append(s)
    pushed = walks[-1]["pushed"]
    push = (f"After a backward push of {abs(PUSH[0]):g} N·s in step {PUSH[1] + 1} at {walks[-1]['speed']:g} m/min "
            + ("the biped walks on: " if not pushed.fell else f"the biped falls ({pushed.fall_reason}): ")
            + f"the figure shows each step's start state against the unpushed run's step "
            f"{walks[-1]['result'].steps_completed} (the settled orbit).")
    parts.append(push)
    if margins:
        parts.append(_margin_text(margins))
    if quick:
        parts.append("Quick run: the 12 m/min optimum only, a few steps, no closed-loop multipliers and no "
                     "robustness margins (full runs compute them).")
    head = ("The Hardt et al. optima (liftoff allowed, no ankle torque, mesh refined to a 1 % cost change) are "
            "executed on the hybrid simulation kernel by virtual constraints (Westervelt et al. 2007): the "
            "actuated joints follow the optimum as functions of the hip's distance to the stance foot, by "
            "input-output linearisation. Measures from the second half of the steps.")
    return "\n\n".join([head] + parts)


def gif_bytes(result, model=None) -> bytes:
    """The animation of a walked optimum (:func:`gaitforge.plotting.execution.write_execution_gif`;
    ``model`` None: the five-link) as the bytes of its GIF; empty if it has no frame."""
    import tempfile
    from pathlib import Path

    from ..models import five_link
    from ..plotting.execution import write_execution_gif

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "walk.gif"
        write_execution_gif(result, five_link() if model is None else model, path)
        return path.read_bytes() if path.exists() else b""


def _animations(walks) -> dict:
    """Each walked optimum's animation writer; two are rendered at once, the second in a worker
    process (:func:`.workers.beside`), so the runner only writes their bytes."""
    from functools import partial
    from pathlib import Path

    from .workers import beside

    if len(walks) == 2:
        gifs = list(beside(partial(gif_bytes, walks[0]["result"]), partial(gif_bytes, walks[1]["result"])))
    else:
        gifs = [gif_bytes(w["result"]) for w in walks]
    return {f"beyond_walk_{int(w['speed'])}": (lambda path, data=data: Path(path).write_bytes(data))
            for w, data in zip(walks, gifs)}


def _run_closed_loop(ctx: Context, shared: SharedOptima) -> StageOutput:
    from ..control.robustness import MARGIN_PROBES
    from ..plotting.execution import (
        figure_margins,
        figure_stride_convergence,
        figure_tracking_errors,
    )

    speeds = _speeds(ctx.quick)
    walked = 4 * len(speeds)
    total = walked + (0 if ctx.quick else len(speeds) * (1 + len(MARGIN_PROBES))) + 1
    walks, robust = _walk_speeds(speeds, ctx.quick, shared, lambda k, label: ctx.progress(k, total, label))
    margins = _margins(walks, ctx.quick, lambda done, n, label: ctx.progress(walked + done, total,
                                                                             f"robustness margins, {label}"))
    cols = ["speed (m/min)", "steps", "cost/m planned", "cost/m measured", "relative", "speed planned",
            "speed measured", "step planned (m)", "step measured (m)", "max tracking error (rad)",
            "saturated fraction", "min swing clearance (m)", "max |λ| closed loop"]
    tables = [Table("beyond_closed_loop", "Optimal gaits walked in closed loop: measured versus planned", cols,
                    _measure_rows(walks),
                    note="cost/m = (∫uᵀu dt + impulse²)/step length in N² m s, over the second half of the steps.")]
    if margins:
        tables.append(Table("beyond_margins", "Robustness margins (bisection)",
                            ["optimum", "push single fwd (N s)", "push single back (N s)", "push double fwd (N s)",
                             "push double back (N s)", "step down (mm)", "step up (mm)", "heavier (%)",
                             "lighter (%)"], _margin_rows(margins),
                            note=f"Largest perturbation after which {MARGIN_RECOVER} more steps are walked; pushes "
                                 "at mid single / double support of step 3, the ground step a quarter step ahead "
                                 "of step 3's stance foot, all link masses scaled (0: the smallest probe fell)."))
    tables.append(Table("beyond_robust_optima", "Robust optima (optional bounds of the walking problem) walked "
                        "in closed loop", ["speed (m/min)", "optional bounds", "cost/m planned", "premium (%)",
                                           "steps", "cost/m measured"], _robust_rows(robust),
                        note="Premium: cost per metre against the optimum without the bounds. Their robustness "
                             "margins: docs/closed_loop.md, \"Robust optima\"."))
    ctx.progress(total - 1, total, "rendering the animations")
    anims = _animations(walks)
    ctx.progress(total, total, "done")
    figures = {f"beyond_tracking_{int(w['speed'])}": figure_tracking_errors(w["result"]) for w in walks}
    if margins:
        figures["beyond_margins"] = figure_margins(margins)
    figures["beyond_push"] = figure_stride_convergence(walks[-1]["pushed"], _settled_state(walks[-1]["result"]),
                                                       push_step=PUSH[1] + 1)
    raw = {"measures": {str(w["speed"]): w["measures"].as_dict() for w in walks},
           "multipliers": {str(w["speed"]): _complex_to_pairs(w["multipliers"]) for w in walks
                           if w["multipliers"] is not None},
           "pushed_steps": {str(walks[-1]["speed"]): walks[-1]["pushed"].steps_completed},
           "margins": margins, "steps": _steps(ctx.quick),
           "robust": {str(r["speed"]): {"cost": r["cost"], "free_cost": r["free_cost"],
                                        "steps": r["result"].steps_completed} for r in robust}}
    return StageOutput(figures=figures, animations=anims, tables=tables, raw=raw,
                       text=_closed_loop_text(walks, margins, ctx.quick))


# --------------------------------------------------------------------------- open-loop stability
def _saved_gait(sol):
    from ..hybrid.replay import parse_saved_gait

    return parse_saved_gait({**sol.summary(), "phases": [dataclasses.asdict(p) for p in sol.phases]},
                            f"{sol.problem.speed:g} m/min optimum")


def figure_multiplier_moduli(series) -> Figure:
    """|λ| of each multiplier set, sorted, on a log scale against the unit circle's 1.
    ``series``: ``(label, multipliers)`` pairs."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.6))
    ax = fig.add_subplot(111)
    for (label, lam), marker in zip(series, ("o", "s", "^")):
        mod = np.sort(np.abs(np.asarray(lam, complex)))[::-1]
        ax.semilogy(np.arange(1, len(mod) + 1), np.maximum(mod, 1e-16), marker + "-", ms=4, label=label)
    ax.axhline(1.0, color="0.4", lw=0.8, ls="--", label="|λ| = 1")
    ax.set_xlabel("multiplier (sorted by modulus)")
    ax.set_ylabel("|λ|")
    ax.legend(fontsize=8)
    ax.set_title("Floquet multipliers of the 12 m/min optimum", fontsize=9)
    fig.tight_layout()
    return fig


def _run_stability(ctx: Context, shared: SharedOptima) -> StageOutput:
    from ..hybrid.replay import gait_stride_map, knot_monodromy
    from ..models import five_link

    speed = SPEEDS[0]
    ctx.progress(0, 3, f"{speed:g} m/min optimum")
    sol = shared.optimum(speed)
    ctx.progress(1, 3, "open-loop monodromy")
    model = five_link()
    gait = _saved_gait(sol)
    stride, x0 = gait_stride_map(model, gait)
    mono = knot_monodromy(stride, gait)
    step = stride.step(x0)
    closed = None
    if not ctx.quick:
        ctx.progress(2, 3, "closed-loop multipliers")
        closed = shared.closed_loop_multipliers(speed)[0]
    ctx.progress(3, 3, "done")
    assert not mono.stable, "the open-loop optimum is expected to be unstable (the torso is an inverted pendulum)"
    series = [("open loop (replayed torques)", mono.multipliers)]
    rows = [["open loop", k + 1, float(z.real), float(z.imag), float(abs(z))] for k, z in enumerate(mono.multipliers)]
    if closed is not None:
        series.append(("closed loop (virtual constraints)", closed))
        rows += [["closed loop", k + 1, float(z.real), float(z.imag), float(abs(z))] for k, z in enumerate(closed)]
    text = (f"Open loop, the {speed:g} m/min optimum's stride map linearised about its own knots (replayed torques, "
            f"variational equations per collocation interval, saltation at heel strike) has largest multiplier "
            f"|λ| = {mono.max_abs_multiplier:.3g}: unstable, as the torso balances like an inverted pendulum in single "
            f"support. A whole open-loop step from the gait's start "
            + ("completes" if step.ok else f"does not complete: it {step.reason}")
            + f" (the collocation's interval defect is {mono.interval_defect:.2g}).")
    if closed is not None:
        top = float(np.max(np.abs(closed)))
        assert top < 1.0 < mono.max_abs_multiplier
        text += f" Closed loop the largest multiplier is {top:.3g}: feedback makes the same gait stable."
    else:
        text += " The closed-loop multipliers beside them are computed in full runs only."
    table = Table("beyond_stability", f"Floquet multipliers of the {speed:g} m/min optimum, open and closed loop",
                  ["loop", "k", "Re λ", "Im λ", "|λ|"], rows,
                  note="Open loop: the knot monodromy restricted to the Poincaré section (gaitforge.hybrid.replay); "
                       "closed loop: central differences of the closed-loop stride map in the stance-foot chart "
                       "(gaitforge.control.measures); the open-loop chart leaves out the section constraint's "
                       f"direction ({len(mono.multipliers)} open-loop multipliers"
                       + ("" if closed is None else f", {len(closed)} closed-loop") + ").")
    comps = [Comparison(f"open-loop max |λ|, {speed:g} m/min optimum", None, mono.max_abs_multiplier,
                        remark="not in the paper: Hardt et al. optimise open-loop torques")]
    if closed is not None:
        comps.append(Comparison(f"closed-loop max |λ|, {speed:g} m/min optimum", None,
                                float(np.max(np.abs(closed))), remark="virtual constraints, default gains"))
    return StageOutput(figures={"beyond_stability_multipliers": figure_multiplier_moduli(series)}, tables=[table],
                       comparisons=comps, text=text,
                       raw={"open_loop": _complex_to_pairs(mono.multipliers), "interval_defect": mono.interval_defect,
                            "open_loop_step": "completes" if step.ok else step.reason,
                            "closed_loop": None if closed is None else _complex_to_pairs(closed)})


def stages() -> list[Stage]:
    """The section's stages; the closed-loop and stability stages share one :class:`SharedOptima`."""
    from .feet import stages as feet_stages

    shared = SharedOptima()
    return [
        Stage("beyond_passive", "Passive walking: the simplest walker and the compass gait", PAPER, _run_passive),
        Stage("beyond_closed_loop", "The optimal gaits walked in closed loop", PAPER,
              _WithOptima(_run_closed_loop, shared)),
        Stage("beyond_stability", "Open-loop versus closed-loop stability of the 12 m/min optimum", PAPER,
              _WithOptima(_run_stability, shared)),
        *feet_stages(),
    ]
