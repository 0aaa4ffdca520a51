"""Regenerate docs/feet_execution.md (run from the repo root: ``PYTHONPATH=src python
docs/make_feet_execution.py``; about ten minutes on two loaded cores). Every number on the page
comes from this script; the prose around them is fixed here."""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from gaitforge import multibody as mb
from gaitforge.control import reference
from gaitforge.control.design import design_controller
from gaitforge.control.execution import ExecutionOptions, Push, execute, reference_start
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.measures import measure
from gaitforge.control.robustness import walker_margins
from gaitforge.control.sequence_controller import SequenceController, SequenceLawOptions
from gaitforge.control.sequence_execution import execute_sequence_gait
from gaitforge.control.sequence_gait import sequence_gait_from_dict, sequence_gait_from_reference
from gaitforge.control.sequence_law import knot_accelerations
from gaitforge.control.sequence_measures import section_of, sequence_multipliers
from gaitforge.control.sequence_trial import SequenceWalker
from gaitforge.io import write_text
from gaitforge.memo import Memo
from gaitforge.modelfile.load import load_model
from gaitforge.models import five_link
from gaitforge.walking.biped import mobility

ROOT = Path(__file__).resolve().parent
DATA = ROOT.parent / "tests" / "control" / "data"
MODEL = ROOT.parent / "src" / "gaitforge" / "examples" / "seven_link.toml"


def g(x, p="{:.4g}") -> str:
    return "-" if x is None else p.format(x)


def seven(name: str = "gait_seven12.json"):
    desc = load_model(str(MODEL))
    limit = tuple(float(desc.bounds.torque[n]) for n in desc.model.actuated_names)
    gait = sequence_gait_from_dict(json.loads((DATA / name).read_text()))
    return desc.model, limit, gait


def anchors_of(model, ph):
    pts = np.asarray(mb.contact_points(model, ph.q[0]), float)
    return np.concatenate([pts[model.contact_names.index(c)] for c in ph.contacts])


def phase_table(model, gait, ctrl) -> list[str]:
    """Per phase: contacts, freedom, law, and the two knot checks."""
    rows = [
        "| phase | held points | free DoF / actuators | phase variable | planned s | law | max \\|u − u_opt\\| "
        "at knots "
        "(N·m) | max \\|q̈_a collocation − q̈_a dynamics\\| at knots (rad/s²) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, (ph, law) in enumerate(zip(gait.phases, ctrl.laws)):
        loop = ctrl.phase_loop(i, anchors_of(model, ph))
        du = max(np.max(np.abs(loop.output(ph.t[k], ph.q[k], ph.v[k])["u"] - ph.u[k])) for k in range(len(ph.t)))
        acc = knot_accelerations(model, ph.contacts, ph.q, ph.v, ph.u, anchors_of(model, ph))
        ia = [model.coordinate_index(c) for c in model.actuated_names]
        coll = CubicHermiteSpline(ph.t, ph.q, ph.v, axis=0).derivative(2)(ph.t)
        gap = np.max(np.abs(coll[:, ia] - acc[:, ia]))
        kind = "hip x" if law.kind == "hip_x" else "time"
        lin = "exact" if ctrl.cancels(i) else "feed-forward"
        rows.append(
            f"| {ph.name} | {' + '.join(ph.contacts)} | {mobility(model, ph.contacts)} / {model.nu} | {kind} | "
            f"{ph.duration:.4g} | {lin}{' (over-actuated)' if law.over_actuated else ''} | {du:.2g} | {gap:.3g} |"
        )
    return rows


def walk_rows(model, limit, gait, steps: int) -> tuple[list[str], object]:
    t0 = time.perf_counter()
    res = execute_sequence_gait(gait, model, steps, torque_limit=limit)
    wall = time.perf_counter() - t0
    m = measure(res, gait.planned)
    st = res.steps
    rel = None if m.cost_per_m_measured is None else 100 * (m.cost_per_m_measured / m.cost_per_m_planned - 1)
    rows = [
        "| measure | closed loop | planned |",
        "|---|---|---|",
        f"| steps completed | {m.steps_completed} of {steps}{' (fell: ' + m.fall_reason + ')' if m.fell else ''} | - |",
        f"| cost per metre (N² m s), steady half | {g(m.cost_per_m_measured)} ({g(rel, '{:+.2f}')} %) | "
        f"{g(m.cost_per_m_planned)} |",
        f"| ∫uᵀu per step (N² m² s) | {g(m.integral_u2_measured)} | {g(m.integral_u2_planned)} |",
        f"| speed (m/min) | {g(m.speed_measured, '{:.5g}')} | {g(m.speed_planned)} |",
        f"| step length (m) | {g(m.step_length_measured, '{:.5g}')} | {g(m.step_length_planned, '{:.5g}')} |",
        f"| step time (s) | {g(float(np.mean([s.duration for s in st])), '{:.5g}')} | "
        f"{g(gait.step_time, '{:.5g}')} |",
        f"| max tracking error \\|y\\| (rad) | {g(m.max_tracking_error, '{:.2g}')} | 0 |",
        f"| torque saturated (share of samples) | {g(m.saturated_fraction, '{:.1%}')} | - |",
        f"| early releases (steps) | {sum(s.early_liftoff for s in st)} | 0 |",
        f"| lowest touchdown-point clearance before its touchdown (m) | {g(m.min_clearance, '{:.2g}')} | - |",
        f"| smallest normal impulse on a held point at an impact (N s) | "
        f"{g(min(s.rear_impulse for s in st), '{:.3g}')} | - |",
        f"| wall time (s, two cores shared with other jobs) | {wall:.0f} | - |",
    ]
    return rows, res


def multiplier_lines(ctrl) -> list[str]:
    out = []
    for label, kw in (
        ("RK45, rtol 1e-9, δ = 1e-4", dict(options=ExecutionOptions(rtol=1e-9, atol=1e-10))),
        ("RK45, rtol 1e-7, δ = 1e-5", dict(delta=1e-5, options=ExecutionOptions(rtol=1e-7, atol=1e-8))),
    ):
        t0 = time.perf_counter()
        got = sequence_multipliers(ctrl, **kw)
        wall = time.perf_counter() - t0
        if got is None:
            out.append(f"- {label}: a run fell ({wall:.0f} s)")
            continue
        lam, _, resid = got
        out.append(
            f"- {label}: max |λ| = {np.max(np.abs(lam)):.3g}, the next two {np.abs(lam[1]):.2g} and "
            f"{np.abs(lam[2]):.2g}; fixed-point residual |P(x*) − x*| = {resid:.2g} ({wall:.0f} s)"
        )
    return out


def sweep_rows(model, limit, gait) -> list[str]:
    rows = ["| law variant | steps of 3 | ∫uᵀu per step | fall |", "|---|---|---|---|"]
    variants = [("default (exact, ε = 0.03)", SequenceLawOptions())]
    variants += [(f"ε = {e}", SequenceLawOptions(regularisation=e)) for e in (0.01, 0.02, 0.1)]
    variants += [
        ("feed-forward in every phase", SequenceLawOptions(linearisation="feedforward")),
        ("exact, no pivot friction guard", SequenceLawOptions(cone_guard=0.0)),
    ]
    for name, opts in variants:
        res = execute_sequence_gait(gait, model, 3, torque_limit=limit, law=opts, record=False)
        u2 = g(float(np.mean([s.integral_u2 for s in res.steps])) if res.steps else None)
        rows.append(f"| {name} | {res.steps_completed} | {u2} | {res.fall_reason or '-'} |")
    return rows


def perturbation_rows(model, limit, gait) -> list[str]:
    ctrl = SequenceController(gait, model, torque_limit=limit)
    section = section_of(ctrl)
    x_opt = section.coordinates(gait.phases[0].q[0], gait.phases[0].v[0])
    rows = ["| start: every joint rate off by (rad/s) | steps of 3 | distance to the optimum's start, step 1 → 2 → 3 "
            "→ end | fall |", "|---|---|---|---|"]
    for dv in (0.03, 0.1):
        x0 = x_opt + np.r_[np.zeros(6), dv * np.ones(6)]
        res = execute_sequence_gait(gait, model, 3, *section.state(x0), controller=ctrl, record=False)
        xs = [section.coordinates(s.start_q, s.start_v) for s in res.steps]
        if not res.fell:
            xs.append(section.coordinates(res.final_q, res.final_v))
        dist = " → ".join(f"{np.linalg.norm(x - x_opt):.2g}" for x in xs)
        rows.append(f"| {dv} | {res.steps_completed} | {dist} | {res.fall_reason or '-'} |")
    return rows


MARGIN_SETTINGS = dict(step=1, recover=5, probes=3)
"""The margins' bisection here: pushes and the ground edge in step 2, recovered = 5 further
steps, at most three runs per margin after the shared unperturbed one (a 13-step probe of the
five-link's settings takes half a minute of one core here, and there are 8 margins a gait)."""


def margins_of(name: str) -> tuple:
    """``(Margins, wall time)`` of the saved gait ``name`` (a worker process's job)."""
    model, limit, gait = seven(name)
    t0 = time.perf_counter()
    walker = SequenceWalker(SequenceController(gait, model, torque_limit=limit, memo=Memo()))
    return walker_margins(walker, **MARGIN_SETTINGS), time.perf_counter() - t0


def margin_rows(found: dict) -> list[str]:
    """The robustness margins (:func:`gaitforge.control.robustness.walker_margins`) of each gait:
    ``found`` maps a label to :func:`margins_of`'s result."""
    rows = ["| gait | push forward / backward, mid single support (N·s) | push forward / backward, mid heel strike "
            "(N·s) | ground step down / up (mm) | mass heavier / lighter | wall time (s) |",
            "|---|---|---|---|---|---|"]
    for label, (m, wall) in found.items():
        rows.append(
            f"| {label} | {m.push_forward:.3g} / {m.push_backward:.3g} | {m.push_double_forward:.3g} / "
            f"{m.push_double_backward:.3g} | {1e3 * m.step_down:.3g} / {1e3 * m.step_up:.3g} | "
            f"{m.mass_heavier:.1%} / {m.mass_lighter:.1%} | {wall:.0f} |"
        )
    return rows


def zero_probe_lines(found: dict) -> list[str]:
    """How each push margin of ``found`` (:func:`margin_rows`'s argument) that is 0 falls at its
    smallest probe (the bisection's first probe halved ``probes - 1`` times), 4 steps from the
    optimum's start, pushed in step 2 as the margins push."""
    names = (("push_forward", 1, "single"), ("push_backward", -1, "single"), ("push_double_forward", 1, "double"),
             ("push_double_backward", -1, "double"))
    where = {"single": "mid single support", "double": "mid heel strike"}
    out = []
    for label, (m, _) in found.items():
        zeros = [(n, sign, sup) for n, sign, sup in names if getattr(m, n) == 0]
        if not zeros:
            continue
        model, limit, gait = seven(MARGIN_GAITS[label])
        walker = SequenceWalker(SequenceController(gait, model, torque_limit=limit, memo=Memo()))
        smallest = 5.0 / 2 ** (m.settings["probes"] - 1)
        for _name, sign, sup in zeros:
            res = walker.walk(4, push=Push(sign * smallest, MARGIN_SETTINGS["step"], 0.5, sup))
            out.append(f"* {label}, push {'forward' if sign > 0 else 'backward'} {smallest:g} N·s at {where[sup]}: "
                       + (f"fell, {res.fall_reason}" if res.fell else "walked 4 steps"))
    return out


def contact_load_lines() -> list[str]:
    """Where each saved seven-link optimum leaves its contacts on their edge (from its knots): the
    heel pivot's end (the heel's normal force and friction ratio at the last knot) and the flat
    foot's end (the toe's normal force)."""
    out = []
    for label, name in MARGIN_GAITS.items():
        model, _, gait = seven(name)
        d = json.loads((DATA / name).read_text())
        weight = 9.81 * sum(b.mass for b in model.bodies)
        heel = next(p for p in d["phases"] if p["contacts"] == ["heel2"])
        flat = next(p for p in d["phases"] if p["contacts"] == ["heel1", "toe1"])
        fh = np.asarray(heel["forces"], float)
        fn = fh[:, 1]
        out.append(
            f"* {label}: heel pivot — heel2's normal force {fn[-1]:.3g} N at its last knot ({fn[-1] / weight:.1%} of "
            f"the weight; least {fn.min():.3g} N, knot {int(fn.argmin())} of {len(fn) - 1}), |f_t|/f_n there "
            f"{abs(fh[-1, 0]) / fn[-1]:.2g} (the walking problem's cone: 0.8); flat foot — the toe's normal force at "
            f"its last knot {np.asarray(flat['forces'], float)[-1, 2]:.2g} N")
    return out


def limits_section(found: dict) -> list[str]:
    """The page's "What does not work yet" section: why the zero margins fall."""
    return [
        "## What does not work yet", "",
        "The zero push margins above, probed at the smallest push the bisection tried:", "",
        *zero_probe_lines(found), "",
        "Each falls at the end of a heel pivot (or, after a backward push at heel strike, of the next flat "
        "foot), where the optimum leaves the held point on the edge of its contact:", "",
        *contact_load_lines(), "",
        "This is the gait's limit, not the law's: the heel pivot is under-actuated by one, so the heel's load "
        "at its end is set by the pivot's dynamics, and the optimum ends it with the heel nearly unloaded and "
        "on its friction cone's edge; a push that changes the pivot's speed unloads or slides it before the "
        "toe comes down. The remedy belongs to the walking problem (a least normal force or a friction margin "
        "at the end of the pivot, as the five-link's optional bounds in `gaitforge.walking.optional_bounds`); "
        "it is not tried for the seven-link here.", "",
    ]


def heel_strike_rows(model, limit, gait) -> list[str]:
    """The walk-solved 30 m/min optimum's heel strike under ε = 0.03 and the default ε of the
    two-feet phase: its duration, the rear toe's normal force at its start and end, the walk."""
    rows = ["| ε in the heel strike (two feet) | heel strike planned / closed loop (s) | rear toe normal force at its "
            r"start → end (N) | largest \|u\| change in it (N·m) | steps of 2 | fall |", "|---|---|---|---|---|---|"]
    memo = Memo()
    for label, opts in (("0.03 (as the other phases)", SequenceLawOptions(regularisation_over=None)),
                        (f"{SequenceLawOptions().regularisation_over:g} (default)", SequenceLawOptions())):
        ctrl = SequenceController(gait, model, opts, torque_limit=limit, memo=memo)
        res = execute_sequence_gait(gait, model, 2, controller=ctrl)
        i = [p.name for p in gait.phases].index("heel strike")
        seg = next(sg for sg in res.segments if sg.phase == "heel strike")
        pts = np.asarray(mb.contact_points(model, seg.q[0]), float)
        anc = np.concatenate([pts[model.contact_names.index(c)] for c in gait.phases[i].contacts])
        loop = ctrl.phase_loop(i, anc, ctrl.correction_at(i, seg.q[0], seg.v[0], anc))
        toe = [loop.output(seg.t[k] - seg.t[0], seg.q[k], seg.v[k])["f"][1] for k in (0, -1)]
        du = float(np.max(np.abs(seg.u - seg.u[0])))
        rows.append(f"| {label} | {gait.phases[i].duration:.3g} / {seg.t[-1] - seg.t[0]:.3g} | {toe[0]:.0f} → "
                    f"{toe[1]:.0f} | {du:.0f} | {res.steps_completed} | {res.fall_reason or '-'} |")
    return rows


def five_link_rows() -> list[str]:
    model = five_link()
    rows = ["| five-link optimum | generic law: steps of 20, cost per metre | five-link controller: steps, cost per "
            "metre | planned |", "|---|---|---|---|"]
    for name in ("gait12", "gait50"):
        ref = reference.load(DATA / f"{name}.json")
        gait = sequence_gait_from_reference(ref, model)
        a = measure(execute_sequence_gait(gait, model, 20, record=False), gait.planned)
        loop = ClosedLoop(design_controller(ref, model), model)
        b = measure(execute(loop, *reference_start(ref), steps=20, record=False), loop.design.planned)
        fa = f" (fell: {a.fall_reason})" if a.fell else ""
        rows.append(
            f"| {g(ref.speed)} m/min | {a.steps_completed}{fa}, {g(a.cost_per_m_measured)} | {b.steps_completed}, "
            f"{g(b.cost_per_m_measured)} | {g(ref.cost_per_m)} |"
        )
    return rows


INTRO = """# Closed-loop execution of a gait with any contact sequence (feet)

*Generated by `docs/make_feet_execution.py`: every number below is computed there.*

`gaitforge.control.sequence_execution.execute_sequence_gait` walks an optimal gait of the general
walking problem, whatever its contact sequence, in closed loop on the hybrid kernel
(`gaitforge.hybrid.simulate.simulate_phase`), and returns the five-link controller's
`ExecutionResult`, so `gaitforge.control.measures.measure` and the command line read it
unchanged. Shown here on the seven-link biped with heel–toe feet
(`src/gaitforge/examples/seven_link.toml`) at 12 m/min
(`gaitforge walk --model src/gaitforge/examples/seven_link.toml --speed 12 --json --save`, the
file `tests/control/data/gait_seven12.json`): flat foot (heel1 + toe1) → toe pivot (toe1) →
heel strike (toe1 + heel2) → heel pivot (heel2) → toe2 comes down, legs relabelled.

## The law (one per phase)

Outputs y = q_a − h_d(s) on the six actuated joints (Westervelt, Grizzle, Chevallereau, Choi &
Morris, *Feedback Control of Dynamic Bipedal Robot Locomotion*, 2007, ch. 5–6), h_d the
optimum's actuated trajectory in the phase, and a transient correction that starts the outputs
at zero after each impact and fades over half the phase (Morris & Grizzle, 2009). The torque
comes from the constrained dynamics of the phase's held points (Hardt et al., *Obtaining Minimum
Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal Control*, eq. 7–10, on the
independent rows: a flat foot is held in three rows, x and y of the heel and y of the toe):
M q̈ + h = S u + Jᵀλ, J q̈ + J̇v = 0 give ÿ = D u + b, and

    u = u_opt(s) + (DᵀD + ε² I)⁻¹ Dᵀ (−kp y − kd ẏ − b − D u_opt(s)),

the least-squares torque for ÿ = −kp y − kd ẏ + ḧ_d regularised towards the optimum's torque
(exact when D is invertible: the flat foot, fully actuated, and the pivots, under-actuated by
one; in the over-actuated heel-strike phase, D of rank 5 for six outputs, the torque nearest
the optimum's among the best ones), saturated at the torque bounds (ankles 100 N·m, the others
200 N·m). Choices, each a parameter of `SequenceLawOptions`:

* **Phase variable.** Under-actuated phases (more free degrees of freedom than actuators: a toe
  or heel pivot) use the hip's horizontal position relative to the phase's first held point,
  normalised over the optimum's range (monotonic on these gaits; the zero dynamics is the
  pivot's rotation, as in hybrid zero dynamics). Phases with at most as many degrees of freedom
  as actuators use the phase's normalised time: a geometric variable would be a function of the
  actuated joints themselves, the outputs would vanish along the whole path and the progress
  along it would be left unregulated. If the hip does not advance monotonically over a pivot
  phase's knots, that phase falls back to time.
* **Reference accelerations.** h_d is a composite quintic through the knots with the optimum's
  rates and with the accelerations the model's held dynamics give the optimum's torques (not the
  collocation's own accelerations, the least accurate part of a Hermite–Simpson solution; the
  last column below shows how far they are). At zero error the law then gives the optimum's
  torque at every knot (the column before it; tested in `tests/control/test_sequence_execution.py`).
* **Gains.** Critically damped, ω = 20 rad/s in the time-indexed phases and 40 rad/s in the
  pivots (the five-link controller's double- and single-support values).
* **ε = 0.03** (N·m per rad/s²): the smallest singular values of D (moving the whole body about
  its feet) are of that order, and the sweep below shows what smaller and larger values did
  (the ε of the one-foot phases; the over-actuated heel strike uses 0.2, see "The 30 m/min
  optimum" below).
* **Friction.** A pivot keeps its point inside |f_t| ≤ 0.95 f_n by the five-link controller's
  cone projection (the optimum itself reaches its problem's 0.8 at the end of the heel pivot);
  the over-actuated phase moves its torque along the null space of the held dynamics (internal
  force between the feet) when a point would leave |f_t| ≤ 0.76 f_n. The floor's coefficient is
  1.0 (`ExecutionOptions`).
* **Events.** A phase that brings points down ends when the first touches the ground (armed at
  0.85 of its planned lead, as the five-link controller); the inelastic impact map with the next
  phase's points held follows. A phase that only releases points ends at its planned duration or
  when the released point unloads (an early release). A point the next phase holds that unloads
  in the last 2 % of a time-ended phase ends it as planned: the optimum unloads the toe exactly
  at the end of the flat foot (the torques jump there and the toe phase loads it again).

"""


MARGIN_GAITS = {"12 m/min": "gait_seven12.json", "30 m/min (walk-solved)": "gait_seven30_walk.json"}


def main() -> None:
    """Write the page section by section (a long run leaves what it has measured so far); the
    margins, the longest part, are found meanwhile in one worker process per gait."""
    with ProcessPoolExecutor(max_workers=len(MARGIN_GAITS)) as pool:
        jobs = {label: pool.submit(margins_of, name) for label, name in MARGIN_GAITS.items()}
        write_page(jobs)


def write_page(jobs: dict) -> None:
    model, limit, gait = seven()
    ctrl = SequenceController(gait, model, torque_limit=limit)
    page = ROOT / "feet_execution.md"
    walk, _ = walk_rows(model, limit, gait, 20)
    lines = [INTRO, "## The phases of the seven-link 12 m/min optimum", "", *phase_table(model, gait, ctrl), ""]
    lines += ["## Twenty steps", "", *walk, ""]
    write_text(page, "\n".join(lines))
    lines += ["## Law variants (three steps from the optimum's start)", "", *sweep_rows(model, limit, gait), ""]
    lines += ["## Perturbed starts", "", *perturbation_rows(model, limit, gait), ""]
    write_text(page, "\n".join(lines))
    lines += [
        "## The same law on the five-link optimum (cross-check)", "",
        "The five-link paper sequence (single support → heel strike → double support → liftoff) run by the "
        "generic law, against the five-link controller of docs/closed_loop.md (twenty steps each):", "",
        *five_link_rows(), "",
        "The five-link controller's extra machinery (a rear foot that leaves at the heel strike, base "
        "tracking and re-planning in double support, landing extensions; docs/closed_loop.md) is what the "
        "generic law lacks there.", "",
    ]
    write_text(page, "\n".join(lines))
    lines += [
        "## Closed-loop stride map", "",
        "Section: the start of the flat foot (heel1 and toe1 at rest on the ground; twelve coordinates, "
        "the six joints and their rates; `gaitforge.control.sequence_measures`), fixed point reached by "
        "three steps, Jacobian by central differences (Westervelt et al., 2007, ch. 4):", "",
        *multiplier_lines(ctrl), "",
        "The time-indexed flat foot returns the state to the plan, so the map is nearly constant and its "
        "multipliers near zero; loose tolerances with a small δ measure the integrator's noise instead.", "",
    ]
    write_text(page, "\n".join(lines))
    lines += robustness_section(model, limit, jobs)
    write_text(page, "\n".join(lines))


def robustness_section(model, limit, jobs: dict) -> list[str]:
    """The walk-solved 30 m/min optimum's heel strike, both optima's twenty steps and margins."""
    _, _, gait30 = seven("gait_seven30_walk.json")
    walk30, _ = walk_rows(model, limit, gait30, 20)
    s = MARGIN_SETTINGS
    return [
        "## The 30 m/min optimum and the regularisation of the two-feet phase", "",
        "The 30 m/min optimum that `gaitforge walk --model src/gaitforge/examples/seven_link.toml --speed 30` "
        "solves (`tests/control/data/gait_seven30_walk.json`, written by that command with `--save`) fell in "
        "the heel pivot of its first step when the heel strike used the ε of the other phases: the least "
        "squares bought the accelerations of D's near-null directions (the whole body moving about both "
        "feet) with torques that unloaded the rear toe within milliseconds of the impact, so the heel "
        "strike ended at once (an early release) and the heel pivot began far from its plan, saturated "
        "its torques and slid. A larger ε in the over-actuated phase only "
        "(`SequenceLawOptions.regularisation_over`) keeps its torque near the optimum's:", "",
        *heel_strike_rows(model, limit, gait30), "",
        "Twenty steps of the 30 m/min optimum with the default law:", "", *walk30, "",
        "## Robustness margins", "",
        f"The five-link's margins (docs/closed_loop.md, `gaitforge.control.robustness`) on the per-phase law "
        f"(`gaitforge.control.sequence_trial.SequenceWalker`): a horizontal push on the torso's centre of "
        f"mass in step {s['step'] + 1} (a velocity jump with the phase's held points kept at rest, eq. 11 on "
        f"their independent rows), at mid single support (half the planned flat foot + toe pivot, the "
        f"other leg's swing) and mid heel strike (both feet held); a ground step whose edge is a quarter "
        f"of the planned step length ahead of the stance foot's toe at the start of step {s['step'] + 1}; "
        f"every link's mass and inertia scaled in the plant, not in the controller. Recovered = "
        f"{s['recover']} further steps; a coarse bisection of at most {s['probes']} runs per margin (first "
        "probes 5 N·s, 10 mm, 5 %, then halving or doubling; each margin is the largest value tested that "
        "passed, a lower bound, and a 0 means not even the smallest value tried):", "",
        *margin_rows({label: job.result() for label, job in jobs.items()}), "",
        *limits_section({label: job.result() for label, job in jobs.items()}),
    ]


if __name__ == "__main__":
    main()
