"""``gaitforge execute``: walk an optimal gait in closed loop for N steps (hybrid simulation),
measure it against the optimum, test its robustness, export it for a robot."""

from __future__ import annotations

import sys

import numpy as np

from ..errors import InputError
from ..io import check_output_path, write_json
from ._common import add_output_flags, emit


def _render(d):
    lines = [
        f"closed-loop execution: {d['steps_completed']} of {d['steps_requested']} steps"
        + (f", FELL: {d['fall_reason']} (t = {d['fall_time']:.3f} s)" if d["fell"] else "")
    ]

    def f(x, fmt="{:.4g}"):
        return "-" if x is None else fmt.format(x)

    lines += [
        f"  cost per metre     measured {f(d['cost_per_m_measured'])}  planned {f(d['cost_per_m_planned'])} N^2 m s",
        f"  integral u^2/step  measured {f(d['integral_u2_measured'])}  planned {f(d['integral_u2_planned'])}",
        f"  speed              measured {f(d['speed_measured'])}  planned {f(d['speed_planned'])} m/min",
        f"  step length        measured {f(d['step_length_measured'])}  planned {f(d['step_length_planned'])} m",
        f"  max tracking error {f(d['max_tracking_error'])} rad;  "
        f"torque saturated in {f(d['saturated_fraction'], '{:.1%}')} of samples",
        f"  stride-map |lambda| max {f(d['max_abs_multiplier'])}",
    ]
    if "robustness" in d:
        r = d["robustness"]
        lines.append(
            f"  robustness: push +{f(r['push_forward'])} / -{f(r['push_backward'])} N s ("
            + (
                "no double support"
                if r["push_double_forward"] is None
                else f"double support +{f(r['push_double_forward'])} / -{f(r['push_double_backward'])}"
            )
            + f"), step down "
            f"{f(r['step_down'])} m, up {f(r['step_up'])} m, mass +{f(r['mass_heavier'], '{:.0%}')} / "
            f"-{f(r['mass_lighter'], '{:.0%}')}"
        )
    return "\n".join(lines)


def payload(res, meas, lam, steps) -> dict:
    d = {**meas.as_dict(), "steps_requested": steps}
    d["max_abs_multiplier"] = None if lam is None else float(np.max(np.abs(lam)))
    d["multipliers"] = None if lam is None else [[float(z.real), float(z.imag)] for z in lam]
    return d


def cmd_execute(args) -> int:
    from ..control import export
    from ..control.trial import load_any, model_named, parse_at, parse_push, run

    outputs = [
        (args.animation, ".gif"),
        (args.export_table, ".csv"),
        (args.export_controller, ".json"),
        (args.save, ".json"),
    ]
    for path, _ in outputs:
        if path:
            check_output_path(path)
    if args.steps < 1:
        raise InputError(f"--steps must be at least 1, got {args.steps}")
    push = parse_push(args.push) if args.push else None
    ground = parse_at(args.ground_step, "--ground-step") if args.ground_step else None
    from ..control.sequence_trial import sequence_gait_file

    if sequence_gait_file(args.gait) is not None:
        return _execute_other_sequence(args, push, ground)
    loaded = load_any(args.gait, model_named(args.model) if args.model else None, args.constraints)
    if args.export_table:
        if loaded.reference is None:
            raise InputError("--export-table needs a gait (a controller file holds no time table)")
        export.write_time_table(args.export_table, loaded.reference, loaded.model, args.rate)
    if args.export_controller:
        write_json(args.export_controller, export.controller_to_dict(loaded.design, loaded.q0, loaded.v0))
    res, meas, lam = run(loaded, args.steps, push, ground, args.mass_error, not args.no_multipliers)
    d = payload(res, meas, lam, args.steps)
    if args.robustness:
        from ..control.loop import ClosedLoop
        from ..control.robustness import margins

        found = margins(ClosedLoop(loaded.design, loaded.model), loaded.q0, loaded.v0)
        d["robustness"] = _json_margins(found.as_dict())
    if args.animation:
        from ..plotting.execution import write_execution_gif

        write_execution_gif(res, loaded.model, args.animation)
    return _report(args, d, res, lam)


def _execute_other_sequence(args, push, ground) -> int:
    """A gait whose contact sequence has no five-link laws (the seven-link's heel-toe gait):
    executed phase by phase with the per-phase law of :mod:`gaitforge.control.sequence_execution`,
    perturbed and its margins found as the five-link's."""
    from ..control.sequence_trial import execute_sequence_file, sequence_margins

    wanted = {"--animation": args.animation, "--export-table": args.export_table,
              "--export-controller": args.export_controller}
    asked = [flag for flag, value in wanted.items() if value]
    if asked:
        raise InputError(f"{args.gait}: this gait's contact sequence is executed without exports "
                         f"(not implemented for it: {', '.join(asked)})")
    res, meas, lam = execute_sequence_file(args.gait, args.model, args.steps, not args.no_multipliers, push, ground,
                                           args.mass_error)
    d = payload(res, meas, lam, args.steps)
    if args.robustness:
        d["robustness"] = _json_margins(sequence_margins(args.gait, args.model).as_dict())
    return _report(args, d, res, lam)


def _json_margins(found: dict) -> dict:
    """NaN (no double support to push in) is not JSON: None, printed as "-"."""
    return {k: None if isinstance(v, float) and v != v else v for k, v in found.items()}


def _report(args, d: dict, res, lam) -> int:
    """Save and print an execution's result; exit 1 on a fall or an unstable stride map."""
    if args.save:
        write_json(args.save, d)
    emit(d, args.json, _render)
    if res.fell:
        print(
            f"gaitforge execute: error: the gait fell after {res.steps_completed} steps: {res.fall_reason}",
            file=sys.stderr,
        )
        return 1
    if lam is not None and np.max(np.abs(lam)) >= 1:
        print(
            f"gaitforge execute: error: not stabilised by the default gains (max |lambda| = "
            f"{np.max(np.abs(lam)):.3f} >= 1)",
            file=sys.stderr,
        )
        return 1
    return 0


def add_execute_flags(p, with_gait=True) -> None:
    if with_gait:
        p.add_argument(
            "gait",
            metavar="GAIT.json|TABLE.csv|CONTROLLER.json",
            help="a gait saved by 'gaitforge walk --save', a time table or a controller file",
        )
    p.add_argument("--steps", type=int, default=20, help="steps to walk (default 20)")
    p.add_argument(
        "--push",
        metavar="N_S@STEP[:PHASE]",
        help="horizontal push on the torso (N s, + forward) in STEP; PHASE: fraction of single support "
        "(default 0.5) or dFRACTION of double support (e.g. -1@3:d0.5)",
    )
    p.add_argument("--ground-step", metavar="M@STEP", help="ground height change (m, + up) ahead of STEP's stance foot")
    p.add_argument(
        "--mass-error",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="simulate every link's mass and inertia scaled by 1 + FRACTION (controller unchanged)",
    )
    p.add_argument("--robustness", action="store_true", help="also find the margins by bisection (slow)")
    p.add_argument("--no-multipliers", action="store_true", help="skip the stride-map multipliers")
    p.add_argument("--animation", metavar="FILE.gif", help="write a multi-step animation")
    p.add_argument("--export-table", metavar="FILE.csv", help="write the gait as a time table")
    p.add_argument("--rate", type=float, default=500.0, help="time-table rate in Hz (default 500)")
    p.add_argument("--export-controller", metavar="FILE.json", help="write the controller as JSON")
    p.add_argument("--save", metavar="FILE.json", help="write the result as JSON")
    p.add_argument(
        "--model",
        default=None,
        help="model name or model file (default: the gait's model, five_link, or the controller file's)",
    )
    p.add_argument(
        "--constraints",
        choices=("auto", "composite", "quintic", "bezier"),
        default="auto",
        help="virtual-constraint curves built from the gait (default auto: composite cubic with double "
        "support, quintic without; docs/closed_loop.md)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser("execute", help="walk an optimal gait in closed loop (virtual constraints)")
    add_execute_flags(p)
    add_output_flags(p)
    p.set_defaults(func=cmd_execute)


def run_after_walk(sol, args, summary: dict | None = None) -> int:
    """``gaitforge walk ... --execute N``: the solved gait straight into closed-loop execution.

    With ``--json`` one document is printed: the gait's ``summary`` with the execution under
    ``"execution"``."""
    if args.execute < 1:
        raise InputError(f"--execute must be at least 1 step, got {args.execute}")
    from ..control.trial import execute_solution

    res, meas, lam = execute_solution(sol, args.execute)
    d = payload(res, meas, lam, args.execute)
    if args.json:
        emit({**(summary if summary is not None else sol.summary()), "execution": d}, True, _render)
    else:
        emit(d, False, _render)
    worst = None if lam is None else float(np.max(np.abs(lam)))
    if res.fell or (worst is not None and worst >= 1):
        print(
            f"gaitforge walk: error: closed-loop execution failed after {res.steps_completed} steps"
            + (f": {res.fall_reason}" if res.fell else f" (max |lambda| = {worst:.3f})"),
            file=sys.stderr,
        )
        return 1
    return 0
