"""Regenerate the "Robust optima" block of docs/closed_loop.md (run from the repo root:
``PYTHONPATH=src python docs/make_robust_optima.py [--quick]``). Every number in the block comes
from here.

It solves the 12 and 50 m/min optima with the walking problem's optional bounds of
:data:`SETTINGS` (``gaitforge.walking.optional_bounds``, started from the shipped optimum without
them), writes them beside the shipped optima (tests/control/data/gait{12,50}_robust.json),
verifies them (re-simulation, mesh history, the swing foot re-simulated by
``gaitforge.control.landing_check``), walks both the shipped and the robust optima 20 steps with
the default controller and finds their robustness margins by bisection as
docs/make_closed_loop.py --robustness does. ``--quick``: only the three margins that are zero for
the shipped optima (50 m/min step down and lighter plant, 12 m/min step up); those alone are
probed for the shipped optima (their other margins are docs/make_closed_loop.py's robustness
lines) and for every variant of :data:`SETTINGS` but the last of its speed in a full run too.
"""

from __future__ import annotations

import dataclasses
import json
import re
import sys
import time
from pathlib import Path

from gaitforge.cache import Cache
from gaitforge.control import design as ds
from gaitforge.control import reference
from gaitforge.control.execution import ExecutionOptions, execute, reference_start
from gaitforge.control.landing_check import resimulated_swing
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.measures import measure
from gaitforge.control.robustness import bisect, ground_step_survived, margins, mass_error_survived
from gaitforge.io import write_json, write_text
from gaitforge.memo import Memo
from gaitforge.models import five_link
from gaitforge.walking.library import GaitLibrary
from gaitforge.walking.optional_bounds import ROBUST, solve_from_unbounded
from gaitforge.walking.problem import GaitProblem, WalkingBounds

ROOT = Path(__file__).resolve().parent
DATA = ROOT.parent / "tests" / "control" / "data"
SNAPSHOT = DATA / "robust_snapshot.json"
"""What the last run generated (the block, the settings and the measured numbers), compared by
tests/control/test_control_robust_optima.py."""
SETTINGS = {12: (ROBUST[12.0],), 50: ({"touchdown_speed_min": 0.1}, ROBUST[50.0])}
"""The optional bounds of each robust optimum, per speed; the last one of a speed (the report's,
``gaitforge.walking.optional_bounds.ROBUST``) is saved as
tests/control/data/gait{speed}_robust.json. At 12 m/min a 2 mm mid-swing clearance (the shipped
optimum's foot passes a twentieth of a millimetre above the floor), at 50 m/min a downward
swing-foot speed at heel strike (the shipped optimum lands tangentially)."""
QUICK = {12: ("step_up",), 50: ("step_down", "mass_lighter")}
STEP_PROBE = {12: 0.001, 50: -0.001}
"""The ground step (m) whose walk :func:`step_fact` describes: just past each robust optimum's zero."""
MARGIN_NAMES = ("push_forward", "push_backward", "push_double_forward", "push_double_backward", "step_down",
                "step_up", "mass_heavier", "mass_lighter")


def robust_path(speed: int) -> Path:
    return DATA / f"gait{speed}_robust.json"


def solve(speed: int, bounds: dict, save: bool) -> tuple[dict, reference.GaitReference]:
    """Solve the robust optimum of ``speed`` with ``bounds`` (saved with ``save``): its facts and gait."""
    problem = GaitProblem(speed=float(speed), bounds=WalkingBounds(**bounds))
    t0 = time.process_time()
    sol, free = solve_from_unbounded(problem, library=GaitLibrary(Cache.default(no_cache=True)))
    cpu = time.process_time() - t0
    if not sol.success:
        raise SystemExit(f"{speed} m/min robust optimum: no gait found (status {sol.status})")
    if save:
        write_json(robust_path(speed), {**sol.summary(), "optional_bounds": bounds,
                                        "phases": [dataclasses.asdict(p) for p in sol.phases]})
    facts = dict(bounds=bounds, cost=sol.cost_per_m, free_cost=free.cost_per_m,
                 premium=100 * (sol.cost_per_m / free.cost_per_m - 1), step=sol.step_length,
                 free_step=free.step_length, nodes=list(sol.nodes), history=[list(m) for m in sol.mesh_history],
                 converged=sol.mesh_converged, resim=sol.resim_error, cpu=cpu)
    return facts, reference.from_solution(sol)


def swing_facts(ref: reference.GaitReference, bounds: dict) -> dict:
    """The re-simulated swing foot of a gait (gaitforge.control.landing_check)."""
    c = resimulated_swing(ref, five_link())
    mid = (c.tau > 0.25) & (c.tau < 0.75)
    out = dict(touchdown_speed=c.touchdown_speed, knee_speed=c.knee_speed, mid_height=float(c.height[mid].min()))
    if "swing_clearance_min" in bounds:
        out["clearance_ratio"] = c.clearance_ratio(bounds["swing_clearance_min"])
    return out


def closed_loop(ref: reference.GaitReference, which: tuple[str, ...] | None) -> dict:
    """20 steps with the default controller and the margins (``which``: only these)."""
    model = five_link()
    loop = ClosedLoop(ds.design_controller(ref, model), model, memo=Memo())
    t0 = time.process_time()
    m = measure(execute(loop, *reference_start(ref), steps=20, record=False), loop.design.planned)
    q0, v0 = reference_start(ref)
    if which is None:
        found = margins(loop, q0, v0, recover=10, tol_push=0.25, tol_height=0.001, tol_mass=0.01).as_dict()
    else:
        probes = dict(
            step_down=lambda: bisect(lambda x: ground_step_survived(loop, q0, v0, -x, 2, 0.25, 10), 0.01, 0.001),
            step_up=lambda: bisect(lambda x: ground_step_survived(loop, q0, v0, x, 2, 0.25, 10), 0.01, 0.001),
            mass_lighter=lambda: bisect(lambda x: mass_error_survived(loop, q0, v0, -x, 10), 0.05, 0.01, grow=3),
        )
        found = {name: probes[name]() for name in which}
    return dict(steps=m.steps_completed, planned=m.cost_per_m_planned, measured=m.cost_per_m_measured,
                margins={k: found.get(k) for k in MARGIN_NAMES}, cpu=time.process_time() - t0)


def _margin(x, name: str) -> str:
    from gaitforge.control.robustness import CAPS

    if x is None:
        return "not probed"
    if x != x:
        return "- (fell on flat ground)"
    cap, scale, unit = ((CAPS["push"], 1, "") if name.startswith("push") else
                        (CAPS["height"], 1000, "") if name.startswith("step") else (CAPS["mass"], 100, ""))
    return ("≥ " if x >= cap else "") + f"{scale * x:.3g}{unit}"


def _bounds_text(bounds: dict) -> str:
    return ", ".join(f"`{k}` = {v:g}" for k, v in bounds.items())


def table(runs: dict) -> list[str]:
    lines = ["| gait | optional bounds | cost/m planned (premium) | closed loop cost/m (Δ) | push single support "
             "forward / backward (N·s) | push double support forward / backward (N·s) | step down / up (mm) | "
             "masses heavier / lighter (%) |", "|" + "---|" * 8]
    for key, r in runs.items():
        cl, mg = r["closed_loop"], r["closed_loop"]["margins"]
        premium = "" if "solve" not in r else f" ({r['solve']['premium']:+.2f} %)"
        fm = lambda a, b, mg=mg: f"{_margin(mg[a], a)} / {_margin(mg[b], b)}"  # noqa: E731
        lines.append(
            f"| {key.split()[0]} m/min | "
            f"{_bounds_text(r['solve']['bounds']) if 'solve' in r else 'none (shipped optimum)'} | "
            f"{cl['planned']:.5g}{premium} | {cl['measured']:.5g} "
            f"({100 * (cl['measured'] / cl['planned'] - 1):+.1f} %) | "
            f"{fm('push_forward', 'push_backward')} | {fm('push_double_forward', 'push_double_backward')} | "
            f"{fm('step_down', 'step_up')} | {fm('mass_heavier', 'mass_lighter')} |")
    return lines


def facts(runs: dict) -> list[str]:
    out = []
    for key, r in runs.items():
        sw = r["swing"]
        head = f"* {key.split()[0]} m/min"
        if "solve" in r:
            s = r["solve"]
            out.append(
                f"{head} optimum ({_bounds_text(s['bounds'])}): cost {s['cost']:.5g} against "
                f"{s['free_cost']:.5g} without the bound ({s['premium']:+.2f} % per metre), step "
                f"{s['step']:.4g} m against {s['free_step']:.4g} m; "
                f"mesh history " + ", ".join(f"{a}+{b}: {c:.5g}" for a, b, c in s["history"])
                + f" ({'converged' if s['converged'] else 'not converged'} to 1 %), re-simulation error "
                f"{s['resim']:.2g}; solved in {s['cpu']:.1f} CPU s from the optimum without the bound")
        text = (f"{head} {'robust' if 'solve' in r else 'shipped'} optimum"
                f"{' (' + _bounds_text(r['solve']['bounds']) + ')' if 'solve' in r else ''} re-simulated "
                f"(each single-support interval integrated from its knot, control.landing_check): downward "
                f"swing-foot speed at heel strike {sw['touchdown_speed']:.3g} m/s, swing knee {sw['knee_speed']:.3g} "
                f"rad/s there, lowest swing foot between a quarter and three quarters of the swing "
                f"{1000 * sw['mid_height']:.3g} mm")
        if "clearance_ratio" in sw:
            text += (f"; height over the bound's profile at least {sw['clearance_ratio']:.2f} of it (1: the bound "
                     "holds between the knots too; it is imposed at the knots)")
        out.append(text + f"; closed loop {r['closed_loop']['steps']} of 20 steps, margins in "
                   f"{r['closed_loop']['cpu']:.0f} CPU s")
    return out


def step_fact(label: str, ref: reference.GaitReference, height: float, recontact: bool = False) -> str:
    """How the gait walks a ground step of ``height`` (m) 0.25 step ahead of step 3's stance foot
    (``recontact``: with :class:`ExecutionOptions`'s return of a released foot)."""
    from gaitforge.hybrid.simulate import Ground

    model = five_link()
    loop = ClosedLoop(ds.design_controller(ref, model), model)
    q0, v0 = reference_start(ref)
    flat = execute(loop, q0, v0, steps=2, record=False)
    x_edge = float(flat.final_anchor[0] + 0.25 * ref.step_length)
    res = execute(loop, q0, v0, steps=13, ground=Ground(steps=((x_edge, height),)), record=False,
                  options=ExecutionOptions(recontact=recontact))
    over = res.steps[2] if len(res.steps) > 2 else None
    text = (f"* {label}, {'step up' if height > 0 else 'step down'} {1000 * abs(height):.3g} mm"
            f"{', released foot brought back (recontact)' if recontact else ''}: ")
    if res.fell:
        last = res.steps[-1]
        into = res.fall_time - (last.t_start + last.duration) if res.steps else res.fall_time
        text += f"fell in step {res.steps_completed + 1}, {into:.3g} s into it ({res.fall_reason})"
    else:
        text += "walked"
    if over is not None:
        planned_ds = loop.design.double_support_time
        text += (f"; the step over the edge {over.step_length:.4g} m long (planned {ref.step_length:.4g} m), the "
                 f"two-foot heel-strike impact's normal impulse on the rear foot {over.rear_impulse:.3g} N·s (flat "
                 f"ground: {res.steps[1].rear_impulse:.3g}); " + (
                     "the rear foot left at the impact" if over.early_liftoff and over.double_time == 0
                     else f"both feet held after {over.impacts} impacts (a foot the floor would have pulled released "
                          f"and brought back down), double support {over.double_time:.3g} s in all (planned "
                          f"{planned_ds:.3g} s)"))
    return text


def _step_margin(loop, q0, v0, sign: int, options) -> float:
    """The step-down (``sign`` -1) or step-up (+1) margin, bisected as :func:`closed_loop` does."""
    return bisect(lambda x: ground_step_survived(loop, q0, v0, sign * x, 2, 0.25, 10, options), 0.01, 0.001)


def recontact_facts() -> list[str]:
    """The 12 m/min ground-step margins of the shipped and the robust optimum with and without the
    return of a released foot (``ExecutionOptions.recontact``), bisected as :func:`closed_loop`
    does."""
    model = five_link()
    parts = []
    for name, sign, what in (("gait12.json", -1, "shipped optimum, step down"),
                             ("gait12.json", 1, "shipped optimum, step up"),
                             ("gait12_robust.json", -1, "robust optimum, step down"),
                             ("gait12_robust.json", 1, "robust optimum, step up")):
        ref = reference.load(DATA / name)
        loop = ClosedLoop(ds.design_controller(ref, model), model, memo=Memo())
        q0, v0 = reference_start(ref)
        found = [_step_margin(loop, q0, v0, sign, ExecutionOptions(recontact=rc)) for rc in (False, True)]
        parts.append(f"{what} {1000 * found[0]:.3g} mm by default, {1000 * found[1]:.3g} mm with it")
    return ["* 12 m/min margins with the released foot brought back down (`recontact`, bisection as above): "
            + "; ".join(parts)]


def main(quick: bool) -> None:
    runs: dict = {}
    probes: dict = {}
    for speed, variants in SETTINGS.items():
        shipped = reference.load(DATA / f"gait{speed}.json")
        # the shipped optima's other margins are the robustness lines of docs/make_closed_loop.py
        runs[f"{speed}"] = dict(swing=swing_facts(shipped, variants[-1]),
                                closed_loop=closed_loop(shipped, QUICK[speed]))
        print(speed, runs[f"{speed}"], flush=True)
        for i, bounds in enumerate(variants):
            solved, ref = solve(speed, bounds, save=i == len(variants) - 1)
            label = f"{speed} robust {i}"
            last = i == len(variants) - 1  # the others: only the quick margins, even in a full run
            runs[label] = dict(solve=solved, swing=swing_facts(ref, bounds),
                               closed_loop=closed_loop(ref, QUICK[speed] if quick or not last else None))
            print(label, runs[label], flush=True)
            if i == len(variants) - 1:
                label = f"{speed} m/min robust optimum ({_bounds_text(bounds)})"
                probes[speed] = step_fact(label, ref, STEP_PROBE[speed])
                probes[f"{speed} recontact"] = step_fact(label, ref, STEP_PROBE[speed], recontact=True)
    block = "\n".join(table(runs) + [""] + facts(runs) + list(probes.values()) + recontact_facts())
    doc = ROOT / "closed_loop.md"
    write_text(doc, splice(doc.read_text(), block))
    write_text(SNAPSHOT, json.dumps(dict(block=block, settings={str(k): list(v) for k, v in SETTINGS.items()},
                                         quick=quick, runs=runs), indent=1, ensure_ascii=False) + "\n")
    print(block)


BLOCK = re.compile(r"(<!-- robust:start -->)(.*?)(<!-- robust:end -->)", flags=re.S)


def generated_block(text: str) -> str:
    """The robust-optima block of docs/closed_loop.md's ``text`` (between its markers)."""
    m = BLOCK.search(text)
    return "" if m is None else m.group(2).strip("\n")


def splice(text: str, block: str) -> str:
    """``text`` with ``block`` between the robust-optima markers."""
    if BLOCK.search(text) is None:
        raise SystemExit("docs/closed_loop.md has no <!-- robust:start/end --> markers")
    return BLOCK.sub(lambda m: m.group(1) + "\n" + block + "\n" + m.group(3), text)


if __name__ == "__main__":
    main("--quick" in sys.argv)
