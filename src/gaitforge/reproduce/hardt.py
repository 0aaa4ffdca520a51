"""The Hardt et al. pipeline (section 6): sweeps, Figures 3–8, findings, sensitivity studies.

Hardt, Kreutz-Delgado, Helton & von Stryk, *Obtaining Minimum Energy Biped Walking Gaits with
Symbolic Models and Numerical Optimal Control* ([Hardt] in docs/references.md).

Every stage solves the paper's own problem, which has no friction cone (the paper's results are
obtained "when not expressly considering friction"): :data:`PAPER_BOUNDS` is
:class:`~gaitforge.walking.problem.WalkingBounds` with ``friction=None`` (only ``f_n >= 0`` at
the feet). Stages: the four-case speed sweep (Figures 3–4 and the table), the findings compared
with the paper's statements, the gaits at 12 and 50 m/min (Figures 5–8, stick figures, GIFs),
the ``r_max`` sensitivity study that locates the modelling choice behind the interior minimum,
and the friction study: the energy minimum's cost and step length versus the friction
coefficient of a cone the paper did not impose. ``ctx.quick`` uses a coarse mesh, fewer speeds
and no mesh check.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .stage import Comparison, Context, Stage, StageOutput, Table

PAPER = "hardt"


def _paper_bounds():
    from ..walking.problem import WalkingBounds

    return WalkingBounds(friction=None)


FRICTION_VALUES = (0.5, 0.6, 0.8, 1.0, None)
"""Friction coefficients of the friction study (``None``: no cone, the paper's problem)."""


def _speeds(quick: bool):
    return (6.0, 12.0, 25.0, 50.0) if quick else tuple(float(v) for v in np.linspace(6, 60, 15).round(2))


def _nodes(quick: bool):
    return (6, 3) if quick else (10, 4)


class SharedSweep:
    """The four-case sweep of one reproduce run, computed by the first stage that needs it.

    Several stages read the same sweep (the table and figures, the findings, the gaits at 12 and
    50 m/min). :func:`stages` creates one of these for the stages it returns, so the sweep lives
    as long as its caller keeps those stages, and two callers never share one.
    """

    def __init__(self) -> None:
        self._results: dict[bool, Any] = {}

    def get(self, ctx: Context):
        """The sweep of ``ctx``'s mode (quick or full), reporting its progress to ``ctx``."""
        if ctx.quick not in self._results:
            from ..walking.collocate import single_threaded_blas
            from ..walking.problem import GaitProblem
            from ..walking.sweep import sweep

            single_threaded_blas()   # the pipeline is an entry point: before IPOPT is first loaded
            quick = ctx.quick
            base = GaitProblem(nodes=_nodes(quick), bounds=_paper_bounds())
            self._results[quick] = sweep(base, _speeds(quick), nodes=_nodes(quick), mesh_tol=None if quick else 0.01,
                                         progress=ctx.progress, backward=not quick, workers=1 if quick else 2)
        return self._results[ctx.quick]


@dataclass(frozen=True)
class _WithSweep:
    """A stage's ``run(ctx)`` that reads the pipeline's :class:`SharedSweep`."""

    fn: Callable[[Context, SharedSweep], StageOutput]
    shared: SharedSweep

    def __call__(self, ctx: Context) -> StageOutput:
        return self.fn(ctx, self.shared)


def _run_sweep(ctx: Context, shared: SharedSweep) -> StageOutput:
    from ..plotting.walking import figure_energy, figure_step_length
    from ..walking.findings import step_length_fit

    res = shared.get(ctx)
    rows = res.table()
    cols = ["case", "speed_m_per_min", "status", "cost_per_m", "step_length", "step_time", "impulse",
            "iterations", "max_violation", "resim_error", "mesh_converged"]
    table = Table("hardt_sweep", "Minimum-energy gaits versus speed, four cases (free step length)", cols,
                  [[r.get(c) for c in cols] for r in rows],
                  note="cost_per_m = (int u^T u dt + p2^2)/p1 in N^2 m s; violation includes contact drift (m); "
                       "resim_error = largest end-of-interval state error of interval-by-interval re-integration.")
    allv = np.concatenate([np.array(res.speeds)] * len(res.cases))
    alls = np.concatenate([res.step_lengths(c) for c in res.cases])
    fit = step_length_fit(allv, alls)
    ok = [r for r in rows if r.get("cost_per_m") is not None]
    text = ("The paper's problem: no friction cone (only f_n >= 0 at the feet; the hardt_friction stage adds one). "
            f"Sweep of {len(res.speeds)} speeds x {len(res.cases)} cases: {len(ok)}/{len(rows)} solved, "
            f"{res.solves} NLP solves. Largest violation "
            f"{max((r['max_violation'] for r in ok), default=float('nan')):.1e}, largest re-simulation error "
            f"{max((r['resim_error'] for r in ok), default=float('nan')):.1e}. The cost is in N^2 m s per metre "
            "(SI torques), beside the human metabolic curve (cal/kg/m) only for its shape.")
    return StageOutput(figures={"hardt_fig3_energy": figure_energy(res),
                                "hardt_fig4_step_length": figure_step_length(res, (fit.intercept, fit.slope))},
                       tables=[table], raw={"rows": [{k: v for k, v in r.items() if "time_s" not in k} for r in rows]},
                       text=text)


def _run_findings(ctx: Context, shared: SharedSweep) -> StageOutput:
    from ..walking.findings import ankle_effect, interior_minimum, liftoff_savings, step_length_fit
    from ..walking.sweep import case_label

    res = shared.get(ctx)
    v = np.array(res.speeds)
    comps, rows = [], []
    for c in res.cases:
        m = interior_minimum(v, res.costs(c))
        step_at = float(np.interp(m.speed, v, res.step_lengths(c))) if np.isfinite(m.speed) else float("nan")
        comps.append(Comparison(f"speed of least energy per metre, {case_label(*c)}", 12.0, m.speed, "m/min",
                                remark=("interior minimum" if m.interior else "minimum at the end of the sweep")
                                + " (paper: about 12 m/min)"))
        comps.append(Comparison(f"step length at that speed, {case_label(*c)}", 0.1, step_at, "m",
                                remark="paper: about 0.1 m"))
        fit = step_length_fit(v, res.step_lengths(c))
        comps.append(Comparison(f"step length linear in speed (R^2), {case_label(*c)}", "roughly linear",
                                round(fit.r2, 4), remark=f"step = {fit.intercept:.3f} m + {fit.slope:.5f} m/(m/min) v"))
        rows.append([case_label(*c), m.interior, m.speed, m.cost, step_at, fit.intercept, fit.slope, fit.r2])
    for ankle in (False, True):
        sav = liftoff_savings(res, ankle)
        pos = [f"{s:g}" for s, x in zip(v, sav) if np.isfinite(x) and x > 0.01]
        comps.append(Comparison(f"liftoff impulse saves energy ({'with' if ankle else 'no'} ankle): mean saving",
                                "significant saving", float(np.nanmean(sav)),
                                remark=f"saves > 1 % at {', '.join(pos) or 'no'} m/min; range "
                                       f"{np.nanmin(sav):.1%} to {np.nanmax(sav):.1%}"))
    for liftoff in (False, True):
        eff = ankle_effect(res, liftoff)
        comps.append(Comparison(f"ankle torques change energy ({'with' if liftoff else 'no'} liftoff): mean |change|",
                                "small", float(np.nanmean(np.abs(eff))),
                                remark=f"range {np.nanmin(eff):.1%} to {np.nanmax(eff):.1%}"))
    table = Table("hardt_findings", "Findings per case", ["case", "interior minimum", "speed at minimum (m/min)",
                                                          "cost at minimum", "step at minimum (m)",
                                                          "step fit intercept (m)", "step fit slope (m per m/min)",
                                                          "R^2"], rows)
    text = ("Findings of section 6 computed from the sweep. The minimum's speed is refined by a parabola through "
            "the three lowest samples. The default leg-length bound r_max (see the sensitivity stage) is the "
            "modelling choice that produces the interior minimum; with r_max = leg length it disappears.")
    return StageOutput(tables=[table], comparisons=comps, text=text,
                       raw={"rows": [[str(x) if isinstance(x, (bool, np.bool_)) else x for x in r] for r in rows]})


def _run_gaits(ctx: Context, shared: SharedSweep) -> StageOutput:
    from ..plotting.walking import figure_trajectories, write_walk_gif
    from ..walking.sweep import CASES, case_label

    res = shared.get(ctx)
    v = np.array(res.speeds)
    from ..walking.continuation import multistart
    from ..walking.gait import SolverCache
    from ..walking.problem import GaitProblem

    picked = {}
    cache = SolverCache()
    done = 0
    for speed in (12.0, 50.0):
        for c in CASES:
            j = int(np.argmin(np.abs(v - speed)))
            neighbour = res.gaits[c][j]
            pr = GaitProblem(speed=speed, liftoff=c[0], ankle=c[1], nodes=_nodes(ctx.quick), bounds=_paper_bounds())
            if neighbour is not None and neighbour.success and abs(v[j] - speed) < 1e-9:
                sol = neighbour          # the sweep solved (and verified) this very gait
            else:
                sol = multistart(pr, _nodes(ctx.quick), neighbours=(neighbour,) if neighbour else (),
                                 max_starts=1 if neighbour is not None and neighbour.success else 2, cache=cache)
            picked[(speed, c)] = sol
            done += 1
            ctx.progress(done, 8, f"gait {speed:g} m/min {case_label(*c)}")
    figs = {}
    for lift, name in ((True, "hardt_fig5_hip"), (True, "hardt_fig6_heights")):
        kind = "hip" if "hip" in name else "heights"
        sols = {f"{s:g} m/min {'ankle' if a else 'no ankle'}": picked[(s, (lift, a))] for s in (12.0, 50.0)
                for a in (False, True)}
        figs[name] = figure_trajectories(sols, kind)
    for lift, name in ((False, "hardt_fig7_torques_no_liftoff"), (True, "hardt_fig8_torques_liftoff")):
        sols = {f"{s:g} m/min {'ankle' if a else 'no ankle'}": picked[(s, (lift, a))] for s in (12.0, 50.0)
                for a in (False, True)}
        figs[name] = figure_trajectories(sols, "torques")
    anims = {}
    for s in (12.0, 50.0):
        sol = picked[(s, (True, False))]
        if sol.success:
            steps = 2 if ctx.quick else 4
            anims[f"hardt_walk_{int(s)}"] = (lambda path, sol=sol, steps=steps: write_walk_gif(sol, path, steps=steps))
    rows = []
    for (s, c), sol in picked.items():
        u = np.vstack([p.u for p in sol.phases]) if sol.success else np.zeros((1, 6))
        b = sol.problem.bounds
        sat = int(np.sum(np.abs(u[:, :4]) > 0.99 * b.hip_torque))
        rows.append([s, case_label(*c), sol.status, sol.cost_per_m if sol.success else None, sol.step_length,
                     float(np.max(np.abs(u))), sat, sol.max_violation, sol.resim_error])
    table = Table("hardt_gaits_12_50", "Gaits shown in Figures 5-8",
                  ["speed", "case", "status", "cost_per_m", "step_length", "max |torque| (N m)",
                   "knots at torque bound", "max_violation", "resim_error"], rows)
    text = ("Figures 5-8: hip position/velocity, hip and knee heights and joint torques over normalised step "
            "time at 12 and 50 m/min. The paper reports torque saturation at 50 m/min without liftoff; the "
            "table counts knots at the bound.")
    return StageOutput(figures=figs, animations=anims, tables=[table], text=text, raw={"rows": rows})


def _run_sensitivity(ctx: Context) -> StageOutput:
    from ..plotting.walking import figure_sensitivity
    from ..walking.findings import interior_minimum, sensitivity
    from ..walking.problem import GaitProblem

    values: tuple[float, ...] = (0.99, 0.999) if ctx.quick else (0.99, 0.995, 0.998, 0.999, 1.0)
    speeds: tuple[float, ...] = (6.0, 12.0, 25.0) if ctx.quick else (4.0, 6.0, 9.0, 12.0, 16.0, 20.0, 30.0, 40.0)
    base = GaitProblem(liftoff=False, nodes=_nodes(ctx.quick), bounds=_paper_bounds())
    study = sensitivity(base, values, speeds, progress=ctx.progress, backward=not ctx.quick,
                        starts=1)
    rows, comps = [], []
    for val, (v, c, st) in study.items():
        m = interior_minimum(v, c)
        step = float(np.interp(m.speed, v, st)) if np.isfinite(m.speed) else None
        rows.append([val, m.interior, m.speed, m.cost, step])
        comps.append(Comparison(f"speed of least energy with r_max = {val} m (no liftoff, no ankle)", 12.0, m.speed,
                                "m/min", remark="interior" if m.interior else "at the sweep's end"))
    table = Table("hardt_sensitivity_rmax", "Energy minimum versus the leg-length bound r_max",
                  ["r_max (m)", "interior minimum", "speed at minimum (m/min)", "cost at minimum", "step (m)"], rows)
    text = ("With the stance leg allowed to straighten fully (r_max = leg length 1 m) the knee locks at its "
            "limit and carries the weight at no torque: slow walking is nearly free and energy per metre rises "
            "with speed. Any r_max below the leg length forces a bent stance knee, whose holding torque costs "
            "energy per unit time, i.e. a 1/v term per metre: the curve turns hyperbolic and the minimum moves "
            "to higher speed as r_max falls. The paper's reduced dynamics cannot represent a straight stance "
            "leg (the inverse kinematics eq. 14-16 is singular at D = 1), so its polar box r <= r_max must have "
            "had r_max below the leg length; the table shows which value puts the minimum near 12 m/min.")
    return StageOutput(figures={"hardt_sensitivity_rmax": figure_sensitivity(
        {k: (v[0], v[1]) for k, v in study.items()})}, tables=[table], comparisons=comps, text=text,
        raw={"study": {str(k): {"speeds": v[0], "costs": v[1], "steps": v[2]} for k, v in study.items()}})


def _friction_label(mu) -> str:
    return "none" if mu is None else f"{mu:g}"


def _run_friction(ctx: Context) -> StageOutput:
    """Cost and step length at the energy minimum versus the friction coefficient mu.

    One upward continuation per mu (no downward pass: the curves are smooth near their minimum
    and the stage must not lengthen the pipeline much), one start per point.
    """
    import dataclasses

    from ..walking.findings import interior_minimum, sensitivity
    from ..walking.problem import GaitProblem

    values: Sequence[Any] = (0.5, None) if ctx.quick else FRICTION_VALUES
    speeds = (8.0, 12.0, 16.0) if ctx.quick else (8.0, 10.0, 12.0, 14.0, 17.0)
    base = GaitProblem(liftoff=True, nodes=_nodes(ctx.quick), bounds=_paper_bounds())
    study = sensitivity(base, values, speeds, progress=ctx.progress, backward=False, starts=1,
                        apply=lambda pr, mu: pr.with_(bounds=dataclasses.replace(pr.bounds, friction=mu)))
    rows = []
    for mu, (v, c, st) in study.items():
        m = interior_minimum(v, c)
        step = float(np.interp(m.speed, v, st)) if np.isfinite(m.speed) else None
        at12 = int(np.argmin(np.abs(v - 12.0)))
        rows.append([_friction_label(mu), m.interior, m.speed, m.cost, step, float(c[at12]), float(st[at12])])
    # no paper-versus-gaitforge comparisons: the paper has no cone, so there is no paper value
    table = Table("hardt_friction", "Energy minimum versus the friction coefficient (liftoff allowed, no ankle)",
                  ["mu", "interior minimum", "speed at minimum (m/min)", "cost at minimum", "step at minimum (m)",
                   "cost at 12 m/min", "step at 12 m/min (m)"], rows,
                  note="mu = none: no friction cone, only f_n >= 0 (the paper's problem and the main results).")
    text = ("Hardt et al. do not impose a friction cone; the main results of this pipeline follow them "
            "(mu = none: only f_n >= 0). Here a cone |f_t| <= mu f_n is added at the stance feet and on the "
            "impact and liftoff impulses. " + "; ".join(
                f"mu = {r[0]}: {r[5]:.1f} N^2 m s/m and step {r[6]:.4f} m at 12 m/min" for r in rows) + ".")
    return StageOutput(tables=[table], text=text,
                       raw={"study": {_friction_label(k): {"speeds": v[0], "costs": v[1], "steps": v[2]}
                                      for k, v in study.items()}})


def stages() -> list[Stage]:
    """The pipeline's stages; those that read the sweep share one :class:`SharedSweep`."""
    shared = SharedSweep()
    return [
        Stage("hardt_sweep", "Energy and step length versus speed (Figures 3-4)", PAPER,
              _WithSweep(_run_sweep, shared)),
        Stage("hardt_findings", "Findings of section 6 versus the paper", PAPER, _WithSweep(_run_findings, shared)),
        Stage("hardt_gaits", "Gaits at 12 and 50 m/min (Figures 5-8, animations)", PAPER,
              _WithSweep(_run_gaits, shared)),
        Stage("hardt_sensitivity", "Which modelling choice gives the interior minimum (r_max)", PAPER,
              _run_sensitivity),
        Stage("hardt_friction", "Energy minimum versus the friction coefficient (a cone the paper omits)", PAPER,
              _run_friction),
    ]


GENERATED = re.compile(r"(<!-- generated from (?P<path>\S+\.md) by gaitforge\.reproduce\.hardt\.sync_doc_tables -->)"
                       r"(?P<body>.*?)(<!-- end generated -->)", re.S)
"""A block of a docs page copied from a table that ``gaitforge reproduce`` wrote."""


def sync_doc_tables(doc: Path, results: Path) -> list[str]:
    """Replace every generated block of ``doc`` by the table file it names under ``results``.

    Numbers in docs/walking.md's result tables are therefore the ones the pipeline computed:
    after ``gaitforge reproduce --out results`` run
    ``python -c "from pathlib import Path; from gaitforge.reproduce.hardt import sync_doc_tables;
    sync_doc_tables(Path('docs/walking.md'), Path('results'))"``. Returns the table paths used;
    a missing table raises :class:`~gaitforge.errors.InputError`.
    """
    from ..errors import InputError
    from ..io import write_text

    used = []

    def fill(m):
        src = Path(results) / m.group("path")
        if not src.is_file():
            raise InputError(f"{doc}: generated block needs {src}, which gaitforge reproduce did not write")
        used.append(m.group("path"))
        return m.group(1) + "\n" + src.read_text().strip() + "\n" + m.group(4)

    text = Path(doc).read_text()
    new = GENERATED.sub(fill, text)
    if new != text:
        write_text(doc, new)
    return used
