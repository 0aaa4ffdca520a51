"""Regenerate the measured block of docs/closed_loop.md and its figures (run from the repo root:
``PYTHONPATH=src python docs/make_closed_loop.py``). Every number in the block comes from here."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import numpy as np

from gaitforge import multibody as mb
from gaitforge.control import design as ds
from gaitforge.control import reference
from gaitforge.control.execution import ExecutionOptions, Push, execute, reference_start
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.measures import integral_u2_by_phase, measure, multipliers, planned_u2_by_phase
from gaitforge.control.robustness import margins
from gaitforge.io import save_figure, write_text
from gaitforge.models import compass_gait, five_link
from gaitforge.plotting.execution import (
    figure_margins,
    figure_stride_convergence,
    figure_tracking_errors,
    write_execution_gif,
)

ROOT = Path(__file__).resolve().parent
DATA = ROOT.parent / "tests" / "control" / "data"
SNAPSHOT = DATA / "closed_loop_snapshot.json"
"""What the last run generated: the block of docs/closed_loop.md and the measured costs of its
table, compared by tests/control/test_closed_loop_doc.py."""
LABEL = {"12_fine": "12 (mesh 45+18)", 12: "12", 50: "50", "_compass12": "compass gait 12"}
GAITS = (12, "12_fine", 50, "_compass12")


def model_for(key):
    return compass_gait() if key == "_compass12" else five_link()


def row(name, m, lam, wall):
    f = lambda x, p="{:.4g}": "-" if x is None else p.format(x)  # noqa: E731
    rel = None if m.cost_per_m_measured is None else 100 * (m.cost_per_m_measured / m.cost_per_m_planned - 1)
    return (
        f"| {name} | {m.steps_completed}{' (fell: ' + m.fall_reason + ')' if m.fell else ''} | "
        f"{f(m.cost_per_m_planned)} | {f(m.cost_per_m_measured)} ({f(rel, '{:+.1f}')} %) | "
        f"{f(m.integral_u2_planned)} / {f(m.integral_u2_measured)} | {f(m.speed_planned)} / {f(m.speed_measured)} | "
        f"{f(m.step_length_planned)} / {f(m.step_length_measured)} | {f(m.max_tracking_error)} | "
        f"{f(m.min_clearance, '{:.2g}')} | {'-' if lam is None else f(float(np.max(np.abs(lam))))} | {wall:.1f} |"
    )


def design_facts(model) -> list[str]:
    """The numbers behind the design choices: polynomial fit errors, gains, phase monotonicity."""
    out = []
    ref = reference.load(DATA / "gait50.json")
    errs = {
        deg: ds.fit_error(ds.design_controller(ref, model, representation="bezier", degree=deg), ref, model)
        for deg in (8, 12, 20)
    }
    out.append(
        "* 50 m/min, one Bézier polynomial per phase: largest error at the optimum's knots "
        + ", ".join(f"{e:.3g} rad (degree {k})" for k, e in errs.items())
        + f"; composite curve {ds.fit_error(ds.design_controller(ref, model), ref, model):.1e} rad"
    )
    for deg in (12, 20):
        loop = ClosedLoop(ds.design_controller(ref, model, representation="bezier", degree=deg), model)
        m = measure(execute(loop, *reference_start(ref), steps=20, record=False), loop.design.planned)
        out.append(
            f"* 50 m/min with the degree-{deg} polynomial: {m.steps_completed} steps"
            + (
                ""
                if m.cost_per_m_measured is None
                else f", cost {100 * (m.cost_per_m_measured / m.cost_per_m_planned - 1):+.1f} % against the optimum"
            )
        )
    variants = [
        (50, dict(linearisation="feedforward"), "the feed-forward law"),
        (50, dict(representation="quintic"), "quintic composite constraints"),
        (50, dict(representation="quintic", landing_descent=0.0), "quintic constraints, no landing extension"),
        (12, dict(representation="quintic"), "quintic composite constraints"),
        ("12_fine", dict(representation="quintic"), "quintic composite constraints"),
        ("_compass12", dict(representation="composite"), "cubic composite constraints"),
        (50, dict(double_omega=40.0), "double-support ω = 40 rad/s"),
        (12, dict(double_omega=40.0), "double-support ω = 40 rad/s"),
        (12, dict(double_omega=10.0), "double-support ω = 10 rad/s"),
        (50, dict(single_omega=15.0), "single-support ω = 15 rad/s"),
        (12, dict(blend_phase=0.0), "no transient correction (blend_phase = 0)"),
        (12, dict(blend_phase=0.3), "blend_phase = 0.3"),
    ]
    for speed, kw, label in variants:
        r, mk = reference.load(DATA / f"gait{speed}.json"), model_for(speed)
        speed = LABEL.get(speed, speed)
        loop = ClosedLoop(ds.design_controller(r, mk, **kw), mk)
        res = execute(loop, *reference_start(r), steps=20, record=False)
        m = measure(res, loop.design.planned)
        out.append(
            f"* {speed} m/min with {label}: {res.steps_completed} steps"
            + (f" (fell: {res.fall_reason})" if res.fell else "")
            + (
                ""
                if m.cost_per_m_measured is None
                else f", cost {100 * (m.cost_per_m_measured / m.cost_per_m_planned - 1):+.1f} %"
            )
        )
    out += knot_torque_facts(model)
    out += push_facts(model)
    out += entry_facts(model)
    out += seven_link_fact()
    out += landing_diagnosis(model)
    out += compass_landing_fact()
    out += lighter_plant_fact(model)
    out += margin_option_facts(model)
    out += remedy_facts(model)
    out += touchdown_facts(model)
    out += landing_facts(model)
    for speed in (50,):
        r = reference.load(DATA / f"gait{speed}.json")
        loop = ClosedLoop(ds.design_controller(r, model), model)
        costs = {}
        for label, opt in (
            ("RK45 rtol 1e-6 (default)", ExecutionOptions()),
            ("DOP853 rtol 1e-6", ExecutionOptions(method="DOP853")),
            ("DOP853 rtol 1e-9", ExecutionOptions(rtol=1e-9, atol=1e-10, method="DOP853")),
        ):
            t0 = time.perf_counter()
            res = execute(loop, *reference_start(r), steps=20, record=False, options=opt)
            costs[label] = (measure(res, loop.design.planned).cost_per_m_measured, time.perf_counter() - t0)
        ref_cost = costs["DOP853 rtol 1e-9"][0]
        out.append(
            f"* {speed} m/min integrator check, 20 steps, cost per metre (wall s): "
            + ", ".join(f"{k} {c:.5g} ({100 * (c / ref_cost - 1):+.2f} %, {w:.1f} s)" for k, (c, w) in costs.items())
        )
    for speed in (12, 50):
        r = reference.load(DATA / f"gait{speed}.json")
        slowest = min(r.single.v[:, 1].min(), r.double.v[:, 1].min())
        out.append(
            f"* {speed} m/min optimum: smallest forward hip velocity {slowest:.3g} m/s"
            f" (the phase variable is monotonic)"
        )
    return out


def landing_facts(model) -> list[str]:
    """The landing-speed shaping's cost on flat ground and whether it walks 3 mm steps and a 3 %
    lighter plant (each with 10 recovery steps)."""
    from gaitforge.control.robustness import ground_step_survived, mass_error_survived

    out = []
    for speed in (50, 12):
        r = reference.load(DATA / f"gait{speed}.json")
        for ls in (0.0, 0.1):
            loop = ClosedLoop(ds.design_controller(r, model, landing_speed=ls), model)
            q0, v0 = reference_start(r)
            res = execute(loop, q0, v0, steps=20, record=False)
            m = measure(res, loop.design.planned)
            ok = {
                "3 mm down": ground_step_survived(loop, q0, v0, -0.003),
                "3 mm up": ground_step_survived(loop, q0, v0, 0.003),
                "3 % lighter": mass_error_survived(loop, q0, v0, -0.03),
            }
            out.append(
                f"* {speed} m/min, landing_speed {ls:g} m/s: {res.steps_completed} of 20 steps"
                + (
                    f" (fell: {res.fall_reason})"
                    if res.fell
                    else f", cost {100 * (m.cost_per_m_measured / m.cost_per_m_planned - 1):+.1f} %"
                )
                + "; "
                + ", ".join(f"{k} {'survived' if v else 'fell'}" for k, v in ok.items())
            )
    return out


def entry_facts(model) -> list[str]:
    """The re-planned double support (``double_entry``) and the friction-guarded single support
    (``cone_guard``) against the default: cost on flat ground, and 2 mm steps and 5 % mass errors
    walked (10 recovery steps)."""
    from gaitforge.control.robustness import ground_step_survived, mass_error_survived

    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        variants = (
            ("double support time-indexed", {}),
            ("double support re-planned from the post-impact state", dict(double_entry=True)),
            ("stance foot guarded to a 0.95 cone (cone_guard)", dict(cone_guard=0.95)),
        )
        for how, kw in variants:
            loop = ClosedLoop(ds.design_controller(r, model, **kw), model)
            q0, v0 = reference_start(r)
            m = measure(execute(loop, q0, v0, steps=20, record=False), loop.design.planned)
            ok = {
                "2 mm down": ground_step_survived(loop, q0, v0, -0.002),
                "2 mm up": ground_step_survived(loop, q0, v0, 0.002),
                "5 % lighter": mass_error_survived(loop, q0, v0, -0.05),
                "5 % heavier": mass_error_survived(loop, q0, v0, 0.05),
            }
            c = m.cost_per_m_measured
            cost = "-" if c is None else f"{100 * (c / m.cost_per_m_planned - 1):+.1f} %"
            out.append(
                f"* {key} m/min, {how}: cost {cost}; "
                + ", ".join(f"{k} {'survived' if v else 'fell'}" for k, v in ok.items())
            )
    return out


def seven_link_fact() -> list[str]:
    """What execute says of the seven-link biped's optima (heel-toe sequence)."""
    from gaitforge.errors import InputError

    out = []
    for speed in (12, 30):
        path = DATA / f"gait_seven{speed}.json"
        if not path.exists():
            continue
        try:
            reference.load(path)
        except InputError as exc:
            out.append(f"* seven-link biped with feet, {speed} m/min (heel-toe sequence): not executed: {exc}")
            continue
        out.append(f"* seven-link biped with feet, {speed} m/min: its gait file is read (no law is claimed here)")
    return out


def lighter_plant_fact(model) -> list[str]:
    """A 2 % lighter plant under the nominal controller: the first step whose rear foot leaves
    early (at the heel strike or unloaded in double support) and how the walk ends (10 steps)."""
    from gaitforge.control.loop import scaled_masses

    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        loop = ClosedLoop(ds.design_controller(r, model), model, scaled_masses(model, 0.98))
        res = execute(loop, *reference_start(r), steps=10)
        early = next((s for s in res.steps if s.early_liftoff), None)
        first = res.segments[0]
        outs = [loop.single(q, v, np.zeros(2)) for q, v in zip(first.q, first.v)]
        on_plan = [o for o in outs if o.s <= 1.0]
        worst = max(np.max(np.abs(o.y)) for o in on_plan)
        late = (
            f"step 1 touches down at s = {outs[-1].s:.3g}, its swing foot {1000 * on_plan[-1].points[1][1]:.2g} mm "
            f"high at s = {on_plan[-1].s:.4g} (largest output error before it {worst:.2g} rad)"
        )
        what = "no rear foot left early" if early is None else (
            f"step {early.index + 1}'s rear foot leaves early (its heel-strike impulse {early.rear_impulse:.3g} N·s, "
            "a pull; the optimum's is positive)"
        )
        end = f"fell after {res.steps_completed} steps: {res.fall_reason}" if res.fell else "10 steps walked"
        out.append(f"* {key} m/min, plant 2 % lighter: {late}; {what}; {end}")
    return out


MARGIN_OPTIONS = (
    ("default", {}),
    ("double_prefix", dict(double_prefix=True)),
    ("landing_fade 2", dict(landing_fade=2.0)),
    ("landing_descent 0.02", dict(landing_descent=0.02)),
    ("landing_speed 0.05 m/s + landing_fade 2", dict(landing_speed=0.05, landing_fade=2.0)),
    ("load_guard 50 N + cone_guard 0.9", dict(load_guard=50.0, cone_guard=0.9)),
    ("all of double_prefix, landing_fade 2, load_guard 50 N, cone_guard 0.9",
     dict(double_prefix=True, landing_fade=2.0, load_guard=50.0, cone_guard=0.9)),
)
"""The options measured against the step down and the lighter plant (:func:`margin_option_facts`)."""


def margin_option_facts(model) -> list[str]:
    """Each option of :data:`MARGIN_OPTIONS`: cost on flat ground (20 steps) and whether a 1 mm
    and a 3 mm step down and a 2 % lighter plant are walked (10 recovery steps)."""
    from gaitforge.control.robustness import ground_step_survived, mass_error_survived

    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        q0, v0 = reference_start(r)
        parts = []
        for how, kw in MARGIN_OPTIONS:
            loop = ClosedLoop(ds.design_controller(r, model, **kw), model)
            res = execute(loop, q0, v0, steps=20, record=False)
            m = measure(res, loop.design.planned)
            c = m.cost_per_m_measured
            cost = f"fell in step {res.steps_completed + 1}" if res.fell or c is None else (
                f"cost {100 * (c / m.cost_per_m_planned - 1):+.2f} %")
            ok = {
                "1 mm down": ground_step_survived(loop, q0, v0, -0.001),
                "3 mm down": ground_step_survived(loop, q0, v0, -0.003),
                "2 % lighter": mass_error_survived(loop, q0, v0, -0.02),
            }
            parts.append(f"{how}: {cost}; " + ", ".join(f"{k} {'survived' if v else 'fell'}" for k, v in ok.items()))
        out.append(f"* {key} m/min, options against a step down and a lighter plant — " + "; ".join(parts))
    return out


REMEDIES = (
    ("the previous defaults (blend 0.6, null-space shift only)", dict(blend_phase=0.6, double_min_load=0.0)),
    ("the load distribution alone (blend 0.6)", dict(blend_phase=0.6)),
    ("blend 0.9 alone (null-space shift only)", dict(double_min_load=0.0)),
    ("default (blend 0.9 + load distribution 20 N)", {}),
    ("default + double_entry", dict(double_entry=True)),
    ("default + double_prefix", dict(double_prefix=True)),
    ("default + landing_fade 0.05", dict(landing_fade=0.05)),
)
"""This round's controller-side remedies against early and late touchdowns (:func:`remedy_facts`)."""
REMEDY_PROBES = (("1 mm down", "ground", -0.001), ("2 mm up", "ground", 0.002), ("2 % lighter", "mass", -0.02),
                 ("forward push 0.3 N·s in double support", "double", 0.3))


def remedy_facts(model) -> list[str]:
    """Each remedy of :data:`REMEDIES` at both speeds: cost on flat ground (20 steps) and whether
    the probes of :data:`REMEDY_PROBES` are walked (10 recovery steps)."""
    from gaitforge.control.robustness import ground_step_survived, mass_error_survived, push_survived

    def probe(loop, q0, v0, kind, x):
        if kind == "ground":
            return ground_step_survived(loop, q0, v0, x)
        if kind == "mass":
            return mass_error_survived(loop, q0, v0, x)
        return push_survived(loop, q0, v0, x, support="double")

    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        q0, v0 = reference_start(r)
        parts = []
        for how, kw in REMEDIES:
            loop = ClosedLoop(ds.design_controller(r, model, **kw), model)
            res = execute(loop, q0, v0, steps=20, record=False)
            c = measure(res, loop.design.planned).cost_per_m_measured
            cost = f"fell in step {res.steps_completed + 1}" if res.fell or c is None else (
                f"cost {100 * (c / loop.design.planned['cost_per_m'] - 1):+.2f} %")
            ok = [f"{name} {'walked' if probe(loop, q0, v0, kind, x) else 'fell'}" for name, kind, x in REMEDY_PROBES]
            parts.append(f"{how}: {cost}; " + ", ".join(ok))
        out.append(f"* {key} m/min, remedies against early and late touchdowns — " + "; ".join(parts))
    return out + [slip_fact(model), trip_fact(model)]


def slip_fact(model) -> str:
    """Why the 50 m/min step down still falls with the C² extension (tracking within 1e-4 rad):
    the stance foot's |f_t| / f_n at the planned touchdown and where the walk slips."""
    from gaitforge.hybrid.simulate import Ground

    r = reference.load(DATA / "gait50.json")
    q0, v0 = reference_start(r)
    loop = ClosedLoop(ds.design_controller(r, model, landing_fade=0.05), model)
    flat = execute(loop, q0, v0, steps=2, record=False)
    edge = float(flat.final_anchor[0]) + 0.25 * loop.design.planned["step_length"]
    res = execute(loop, q0, v0, steps=4, ground=Ground(steps=((edge, -0.001),)))
    seg = [g for g in res.segments if g.phase == "single" and g.step == 2][-1]
    anchor = np.asarray(mb.contact_points(model, seg.q[0]), float)[0]
    outs = [loop.single(q, v, anchor) for q, v in zip(seg.q, seg.v)]
    before = [o for o in outs if o.s <= 1.0][-1]
    after = [o for o in outs if o.s > 1.0]
    err = max(np.max(np.abs(o.y)) for o in after)
    ratio = lambda o: abs(o.f[0]) / o.f[1]  # noqa: E731
    return (
        f"* 50 m/min, 1 mm step down, landing_fade 0.05 (C² extension): at s = {before.s:.4g} the stance foot's "
        f"|f_t|/f_n is {ratio(before):.2g} under |u| ≤ {np.max(np.abs(before.u_raw)):.3g} N·m; at s = "
        f"{after[0].s:.4g} the law asks |u| ≤ {np.max(np.abs(after[0].u_raw)):.3g} N·m, by s = {after[-1].s:.4g} "
        f"{np.max(np.abs(after[-1].u_raw)):.3g} N·m and |f_t|/f_n = {ratio(after[-1]):.2g}, where the walk ends "
        f"({res.fall_reason}; largest output error past s = 1 {err:.2g} rad, floor friction 1.0)"
    )


def trip_fact(model) -> str:
    """The 12 m/min swing foot's height at the ground edge (0.25 step ahead of the stance foot)
    and at mid-stride on flat ground: a step up higher than that is a trip."""
    r = reference.load(DATA / "gait12.json")
    loop = ClosedLoop(ds.design_controller(r, model), model)
    res = execute(loop, *reference_start(r), steps=3)
    seg = [g for g in res.segments if g.phase == "single" and g.step == 2][-1]
    pts = np.array([np.asarray(mb.contact_points(model, q), float) for q in seg.q])
    ahead = (pts[:, 1, 0] - pts[:, 0, 0]) / loop.design.planned["step_length"]
    h = 1000 * (pts[:, 1, 1] - pts[:, 0, 1])
    at = {a: h[np.argmin(np.abs(ahead - a))] for a in (0.25, 0.5, 0.75)}
    return (
        "* 12 m/min swing foot on flat ground (step 3): "
        + ", ".join(f"{v:.2g} mm high {a:g} step ahead of the stance foot" for a, v in at.items())
        + f"; lowest past the stance foot {h[ahead > 0].min():.2g} mm"
    )


def decoupling_fact(model, r) -> str:
    """The smallest singular value and the condition number of the decoupling matrix
    ``D = J_y B`` (single support, Westervelt et al. ch. 5) at the optimum's knots with s >= 0.9,
    by finite differences of the outputs (in q) and of the plant's accelerations (in u)."""
    from gaitforge.control.law import plant_function

    loop = ClosedLoop(ds.design_controller(r, model), model)
    pf, a = plant_function(model, ("foot1",)), np.zeros(2)
    smallest, cond = [], []
    for q, v in zip(r.single.q, r.single.v):
        o = loop.single(q, v, a)
        if o.s < 0.9:
            continue
        base = np.asarray(pf(q, v, np.zeros(model.nu), a)[0]).ravel()
        B = np.column_stack([np.asarray(pf(q, v, e, a)[0]).ravel() - base for e in np.eye(model.nu)])
        Jy = np.column_stack([(loop.single(q + 1e-7 * e, v, a).y - o.y) / 1e-7 for e in np.eye(model.nq)])
        sv = np.linalg.svd(Jy @ B, compute_uv=False)
        smallest.append(sv[-1])
        cond.append(sv[0] / sv[-1])
    return (
        f"* 50 m/min, decoupling matrix at the optimum's knots with s >= 0.9: smallest singular value "
        f"{min(smallest):.2g}–{max(smallest):.2g}, condition number {min(cond):.3g}–{max(cond):.3g}"
    )


def touchdown_facts(model) -> list[str]:
    """Why a late touchdown is hard for the optimum: at its planned touchdown, the swing knee's
    velocity and acceleration and the hip's forward acceleration (the model's dynamics under the
    optimum's torque, Hardt et al. eq. 9–10); the exact law's torque just before and after
    ``s = 1`` on the 1 mm (50 m/min) step down with the default and the C² extension; and, after
    the single-foot impact that skips double support, the new stance foot's normal force with
    zero torque and the largest one any torque within the bounds gives (a linear program)."""
    from gaitforge.control.law import plant_function
    from gaitforge.hybrid.simulate import Ground

    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        ph = r.single
        acc = ds.knot_accelerations(model, ph.q[-1:], ph.v[-1:], ph.u[-1:])[0]
        k2, ix = model.coordinate_index("k2"), ds.root_indices(model)[1]
        out.append(
            f"* {key} m/min at the planned touchdown: swing knee velocity {ph.v[-1, k2]:.3g} rad/s, acceleration "
            f"{acc[k2]:.3g} rad/s², hip forward velocity {ph.v[-1, ix]:.3g} m/s, acceleration {acc[ix]:.3g} m/s²"
        )
    r = reference.load(DATA / "gait50.json")
    q0, v0 = reference_start(r)
    out.append(decoupling_fact(model, r))
    parts = []
    for how, kw in (("default extension", {}), ("landing_fade 2", dict(landing_fade=2.0))):
        loop = ClosedLoop(ds.design_controller(r, model, **kw), model)
        flat = execute(loop, q0, v0, steps=2, record=False)
        edge = float(flat.final_anchor[0]) + 0.25 * loop.design.planned["step_length"]
        res = execute(loop, q0, v0, steps=4, ground=Ground(steps=((edge, -0.001),)))
        seg = [g for g in res.segments if g.phase == "single" and g.step == 2][-1]
        anchor = np.asarray(mb.contact_points(model, seg.q[0]), float)[0]
        outs = [loop.single(q, v, anchor) for q, v in zip(seg.q, seg.v)]
        before = max(np.max(np.abs(o.u_raw)) for o in outs if 0.99 <= o.s <= 1.0)
        late = [o for o in outs if 1.0 < o.s <= 1.02]
        after = max((np.max(np.abs(o.u_raw)) for o in late), default=float("nan"))
        err = max((np.max(np.abs(o.y)) for o in late), default=float("nan"))
        rise = max((1000 * o.points[1][1] for o in late), default=float("nan"))
        parts.append(
            f"{how}: largest unsaturated |u| {before:.3g} N·m over s in [0.99, 1], {after:.3g} N·m over (1, 1.02] "
            f"(largest output error there {err:.2g} rad, swing foot up to {rise:.2g} mm above the upper floor)"
        )
    out.append("* 50 m/min, 1 mm step down, the exact law's torque past the planned touchdown (step 3; bound 200 N·m): "
               + "; ".join(parts))
    loop = ClosedLoop(ds.design_controller(r, model), model)
    flat = execute(loop, q0, v0, steps=2, record=False)
    edge = float(flat.final_anchor[0]) + 0.25 * loop.design.planned["step_length"]
    res = execute(loop, q0, v0, steps=4, ground=Ground(steps=((edge, -0.001),)))
    seg = [g for g in res.segments if g.phase == "single" and g.step == 3]
    if seg:
        q, v = seg[0].q[0], seg[0].v[0]
        anchor = np.asarray(mb.contact_points(model, q), float)[0]
        pf = plant_function(model, ("foot1",))
        f0 = np.asarray(pf(q, v, np.zeros(4), anchor)[1]).ravel()
        fn = np.array([float(np.asarray(pf(q, v, e, anchor)[1]).ravel()[1]) - f0[1] for e in np.eye(4)])
        lim = np.asarray(loop.design.torque_limit, float)
        out.append(
            f"* 50 m/min, 1 mm step down, after the single-foot impact (rear foot left): the new stance foot's normal "
            f"force {f0[1]:.3g} N with zero torque, {f0[1] + float(np.abs(fn) @ lim):.3g} N at most within the torque "
            "bounds (it is affine in the torque: the load guard holds it, see the option lines)"
        )
    return out


def compass_landing_fact() -> list[str]:
    """The compass gait's step-down margin (bisection, 10 recovery steps) with its default
    landing extension, without one, and with the five-link's wider transient blend."""
    from gaitforge.control.robustness import bisect, ground_step_survived

    r, model = reference.load(DATA / "gait_compass12.json"), compass_gait()
    q0, v0 = reference_start(r)
    parts = []
    variants = (
        ("default extension (blend 0.6)", {}),
        ("no extension", dict(landing_descent=0.0)),
        ("blend 0.9 (the five-link's default)", dict(blend_phase=0.9)),
    )
    for label, kw in variants:
        loop = ClosedLoop(ds.design_controller(r, model, **kw), model)
        h = bisect(lambda x, lp=loop: ground_step_survived(lp, q0, v0, -x), 0.01, 0.001)
        parts.append(f"{label} {1000 * h:.3g} mm")
    return ["* compass gait 12 m/min, largest step down walked (bisection to 1 mm): " + ", ".join(parts)]


def landing_diagnosis(model) -> list[str]:
    """Why a step down still ends the walk: with and without the landing extension, whether the
    step onto the lower floor lands, the heel strike's rear-foot impulse there, whether support
    passed at once (no double support), the phase where the next single support starts and
    how the walk ended (6 steps, the edge 0.25 step ahead of step 3's stance foot)."""
    from gaitforge.control.design import phase_value
    from gaitforge.hybrid.simulate import Ground

    out = []
    for key, h in ((50, 0.001), (12, 0.003)):
        r = reference.load(DATA / f"gait{key}.json")
        q0, v0 = reference_start(r)
        for descent in (0.05, 0.0):
            loop = ClosedLoop(ds.design_controller(r, model, landing_descent=descent), model)
            d = loop.design
            flat = execute(loop, q0, v0, steps=2, record=False)
            edge = float(flat.final_anchor[0]) + 0.25 * d.planned["step_length"]
            res = execute(loop, q0, v0, steps=6, ground=Ground(steps=((edge, -h),)))
            how = "landing extension" if descent else "every joint continued linearly"
            line = f"* {key} m/min, {1000 * h:g} mm step down, {how}: "
            if res.steps_completed < 3:
                out.append(line + f"the step onto the lower floor fell ({res.fall_reason})")
                continue
            st = res.steps[2]
            nxt = next((g for g in res.segments if g.step == 3 and g.phase == "single"), None)
            s0 = "-"
            if nxt is not None:
                anchor = np.asarray(mb.contact_points(model, nxt.q[0]), float)[0]
                th = phase_value(d.phase_variable, nxt.q[0], anchor, model)
                s0 = f"{(th - d.theta_plus) / (d.theta_minus - d.theta_plus):.3g}"
            out.append(
                line + f"lands (rear-foot heel-strike impulse {st.rear_impulse:.3g} N·s, "
                + ("support passed at once, no double support" if st.early_liftoff else "double support walked")
                + f"); the next single support starts at s = {s0}; "
                + (f"{res.steps_completed} steps, fell: {res.fall_reason}" if res.fell else "6 steps walked")
            )
    return out


def push_facts(model) -> list[str]:
    """Pushes at mid single support of step 3 recovered (5 more steps) by the cubic and the quintic
    composite constraints: why the default keeps the cubic curves with double support."""
    out = []
    for key in (50, 12):
        r = reference.load(DATA / f"gait{key}.json")
        for rep in ("composite", "quintic"):
            loop = ClosedLoop(ds.design_controller(r, model, representation=rep), model)
            ok = [
                f"{imp:+g} N·s {'recovered' if not execute(loop, *reference_start(r), steps=8, push=Push(imp, 2), record=False).fell else 'fell'}"  # noqa: E501
                for imp in (-2.0, -1.0, -0.5, 0.5, 1.0)
            ]
            out.append(f"* {key} m/min, {rep} constraints, pushes at mid single support of step 3: " + ", ".join(ok))
    return out


def knot_torque_facts(model) -> list[str]:
    """The exact law's torque at the optimum's own knots against the optimum's torque, for the
    cubic and the quintic composite constraints, and the ∫u² of those knot torques."""
    out = []
    for key in (12, 50, "_compass12"):
        r, model = reference.load(DATA / f"gait{key}.json"), model_for(key)
        ph, parts = r.single, []
        for rep in ("composite", "quintic"):
            # without the landing extension: its first segment starts at the knot s = 1, and a
            # cubic segment's curvature there is the extension's, not the optimum's
            loop = ClosedLoop(ds.design_controller(r, model, representation=rep, landing_descent=0.0), model)
            U = np.array([loop.single(q, v, np.zeros(2)).u for q, v in zip(ph.q, ph.v)])
            dt = np.diff(ph.t)[:, None]
            w = float(np.sum(dt * (U[:-1] ** 2 + U[:-1] * U[1:] + U[1:] ** 2) / 3))
            err = np.max(np.abs(U - ph.u[:, : model.nu]))
            parts.append(f"{rep}: largest |u_law − u_opt| {err:.3g} N·m, ∫u² of the knot torques {w:.4g}")
        out.append(
            f"* {LABEL.get(key, key)} m/min, the exact law at the optimum's single-support knots (planned ∫u² "
            f"{planned_u2_by_phase(r)['single'].sum():.4g} N²m²s): " + "; ".join(parts)
        )
    return out


def breakdown(speed, res, ref, model) -> list[str]:
    """Where the closed loop's ∫uᵀu goes: per phase and actuator, steady steps against the optimum."""
    got, plan = integral_u2_by_phase(res), planned_u2_by_phase(ref)
    names = model.actuated_names
    out = []
    for ph in ("single", "double"):
        if ph in got and ph in plan:
            out.append(
                f"* {speed} m/min ∫u² per step in {ph} support, planned → measured (N²m²s): "
                + ", ".join(f"{n} {p:.4g} → {g:.4g}" for n, p, g in zip(names, plan[ph], got[ph]))
                + f"; total {plan[ph].sum():.4g} → {got[ph].sum():.4g} ({got[ph].sum() - plan[ph].sum():+.4g})"
            )
    steady = res.steps[len(res.steps) // 2 :]
    L = sum(s.step_length for s in steady) / len(steady)
    out.append(
        f"* {speed} m/min step length planned {ref.step_length:.4g} m, measured {L:.4g} m "
        f"(the cost per metre divides by it: {100 * (ref.step_length / L - 1):+.2f} % from the length alone)"
    )
    return out


def gait_facts(key, model, ref) -> list[str]:
    """The optimum's mesh and collocation error (from its file) and its landing."""
    import json

    d = json.loads((DATA / f"gait{key}.json").read_text())
    swing = ref.single
    vy = mb.contact_velocities(model, swing.q[-1], swing.v[-1], ["foot2"])[1]
    head = (
        f"* {LABEL[key]} m/min optimum ({d.get('sequence', 'paper')}): mesh "
        f"{'+'.join(str(n) for n in d['nodes'])} intervals, re-simulation error {d['resim_error']:.2g}, planned "
        f"cost {d['cost_per_m']:.5g}; vertical swing-foot speed at heel strike {vy:.3g} m/s"
    )
    if ref.double is None:
        return [head]
    hmax = max(mb.contact_points(model, q)[1, 1] for q in swing.cubic()(np.linspace(0, swing.t[-1], 300)))
    return [
        head + f", swing foot at most {1000 * hmax:.3g} mm high, heel-strike impulses (rear, front) "
        + ", ".join(f"{x:.3g}" for x in mb.impact_map(model, swing.q[-1], swing.v[-1], ["foot1", "foot2"])[1][1::2])
        + " N·s"
    ]


def stability_facts(key, loop, ref):
    """Lines on the closed-loop multipliers and the multipliers (None if the settling run fell)."""
    out = []
    res = multipliers(loop, *reference_start(ref), settle=3)
    if res is None:
        return [f"* {LABEL[key]} m/min: the multipliers' settling run fell"], None
    out.append(
        f"* {LABEL[key]} m/min: multipliers |λ| = " + ", ".join(f"{abs(z):.3g}" for z in res[0])
        + f" (rtol 1e-9, fixed-point residual {res[2]:.1e})"
    )
    if key == 50:
        fine = multipliers(
            loop, *reference_start(ref), settle=3, options=ExecutionOptions(rtol=1e-10, atol=1e-11, method="DOP853")
        )
        if fine is not None:
            out.append(
                f"* {LABEL[key]} m/min: the same at rtol 1e-10: |λ| = "
                + ", ".join(f"{abs(z):.3g}" for z in fine[0][:4])
                + " … (finite differences of a map with located events: the small multipliers move with the"
                " tolerance, the largest stays well inside the unit circle)"
            )
    return out, res[0]


def robustness_line(key, loop, ref):
    """The margins' line and the margins (dict) for the figure."""
    from gaitforge.control.robustness import CAPS

    mg = margins(loop, *reference_start(ref), recover=10, tol_push=0.25, tol_height=0.001, tol_mass=0.01)

    def f(x, cap, scale=1.0, unit=""):
        if x != x:
            return "- (no double support)"
        return ("≥ " if x >= cap else "") + f"{scale * x:.3g}{unit}"

    p, h, m = CAPS["push"], CAPS["height"], CAPS["mass"]
    return mg.as_dict(), (
        f"* {LABEL[key]} m/min robustness (bisection, recovered = 10 further steps, pushes in step 3, ground "
        f"edge 0.25 step ahead of step 3's stance foot; 0: even the smallest probe above zero fell; ≥: the "
        f"largest value probed passed): push at mid single support forward {f(mg.push_forward, p, unit=' N·s')}, "
        f"backward {f(mg.push_backward, p, unit=' N·s')}; at mid double support forward "
        f"{f(mg.push_double_forward, p, unit=' N·s')}, backward {f(mg.push_double_backward, p, unit=' N·s')}; "
        f"step down {f(mg.step_down, h, 1000, ' mm')}, step up {f(mg.step_up, h, 1000, ' mm')}; masses "
        f"+{f(mg.mass_heavier, m, 100, ' %')} / -{f(mg.mass_lighter, m, 100, ' %')}"
    )


def figures(key, loop, ref, res, model) -> None:
    save_figure(figure_tracking_errors(res), ROOT / "img" / f"closed_loop_tracking_{key}.png", dpi=90)
    if key == 50:
        write_execution_gif(res, model, ROOT / "img" / f"closed_loop_walk_{key}.gif")
        pushed = execute(loop, *reference_start(ref), steps=15, push=Push(-1.0, 2))
        fig = figure_stride_convergence(pushed, push_step=3)
        save_figure(fig, ROOT / "img" / f"closed_loop_push_{key}.png", dpi=90)


def main(robust: bool) -> None:
    import json

    lines = [
        "| gait | steps of 20 | cost/m planned | measured (Δ) | ∫uᵀu per step planned / measured | "
        "speed m/min planned / measured | step m planned / measured | max tracking error (rad) | "
        "min swing clearance (m) | max abs(λ) | wall s |",
        "|" + "---|" * 11,
    ]
    extra, runs, margin_sets = [], {}, {}
    for key in GAITS:
        ref, model = reference.load(DATA / f"gait{key}.json"), model_for(key)
        loop = ClosedLoop(ds.design_controller(ref, model), model)
        t0 = time.perf_counter()
        res = execute(loop, *reference_start(ref), steps=20)
        wall = time.perf_counter() - t0
        m = measure(res, loop.design.planned)
        runs[str(key)] = dict(steps_completed=m.steps_completed, cost_per_m_measured=m.cost_per_m_measured)
        lam = None
        extra += gait_facts(key, model, ref)
        if not res.fell:
            st, lam = stability_facts(key, loop, ref)
            extra += st + breakdown(LABEL[key], res, ref, model)
            if key in (12, 50):
                figures(key, loop, ref, res, model)
            if robust and key != "12_fine":
                found, text = robustness_line(key, loop, ref)
                margin_sets[f"{LABEL[key]} m/min"] = found
                extra.append(text)
        else:
            extra.append(f"* {LABEL[key]} m/min: fell in step {res.steps_completed + 1}: {res.fall_reason}")
        lines.append(row(f"{LABEL[key]} m/min", m, lam, wall))
    if margin_sets:
        save_figure(figure_margins(margin_sets), ROOT / "img" / "closed_loop_margins.png", dpi=90)
    extra += design_facts(five_link())
    block = "\n".join(lines + [""] + extra)
    doc = ROOT / "closed_loop.md"
    write_text(doc, splice(doc.read_text(), block))
    write_text(SNAPSHOT, json.dumps(dict(block=block, runs=runs), indent=1, ensure_ascii=False) + "\n")
    print(block)


BLOCK = re.compile(r"(<!-- generated:start -->)(.*?)(<!-- generated:end -->)", flags=re.S)


def generated_block(text: str) -> str:
    """The generated block of docs/closed_loop.md's ``text`` (between the markers, without the
    newlines that separate it from them)."""
    m = BLOCK.search(text)
    return "" if m is None else m.group(2).strip("\n")


def splice(text: str, block: str) -> str:
    """``text`` with ``block`` between the markers (an empty block too: the markers may be on
    consecutive lines)."""
    if BLOCK.search(text) is None:
        raise SystemExit("docs/closed_loop.md has no <!-- generated:start/end --> markers")
    return BLOCK.sub(lambda m: m.group(1) + "\n" + block + "\n" + m.group(3), text)


if __name__ == "__main__":
    main("--robustness" in sys.argv)
