"""``gaitforge walk`` and ``gaitforge sweep``: minimum-energy walking gaits (Hardt et al.).

Thin layer over :mod:`gaitforge.walking`: parse, build a :class:`GaitProblem`, solve, print.
Bounds are overridden with ``--set NAME=VALUE`` (any :class:`WalkingBounds` field, e.g.
``--set r_max=0.998 --set hip_torque=150``); ``--no-friction-cone`` drops the friction cone
(the problem of Hardt et al.). Every output location is checked before the first solve, and
OpenBLAS is kept to one thread per process (set here, at the entry point, not at import).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from ..errors import InputError
from ..io import check_output_path, write_json
from ._common import add_output_flags, add_set_flag, emit, parse_overrides, parse_step_length, report_gait
from ._vary import add_vary_flags


def _single_threaded_blas() -> None:
    from ..walking.collocate import single_threaded_blas

    single_threaded_blas()


def _bounds(overrides, friction_cone=True):
    from ..walking.problem import WalkingBounds

    names = {f.name for f in dataclasses.fields(WalkingBounds)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise InputError(f"unknown bound {bad[0]!r} (known: {', '.join(sorted(names))})")
    if not friction_cone:
        if "friction" in overrides:
            raise InputError("--set friction=... contradicts --no-friction-cone")
        overrides = {**overrides, "friction": None}
    return WalkingBounds(**overrides)


def _model_and_bounds(args):
    """The biped (``None`` = built-in five-link) and its bounds: the model file's ``[bounds]``
    first, then ``--set`` on top. A file whose model is the built-in five-link's, to the last
    digit (:func:`builtin_or`), is the built-in biped: the same problem, so the same remembered
    results and shipped stored starts (``walking/data/five_link_starts.npz``)."""
    overrides = parse_overrides(args.overrides)
    cone = args.friction_cone
    if args.model is None:
        return None, _bounds(overrides, cone), {}
    from ..modelfile import require_walkable, resolve_multibody_model, walking_bound_overrides

    desc = resolve_multibody_model(args.model)
    require_walkable(desc, args.model)
    file_bounds = walking_bound_overrides(desc, args.model)
    if not cone:
        file_bounds.pop("friction", None)
    return builtin_or(desc.model), _bounds({**file_bounds, **overrides}, cone), dict(desc.walking)


def builtin_or(model):
    """``None`` (the built-in five-link biped, :func:`gaitforge.models.five_link`) for a model
    equal to it, else ``model``: both name one transcription (the built-in one builds from
    ``five_link()``), and only the built-in name finds the shipped stored starts."""
    from ..models import five_link

    return None if model == five_link() else model


def _nodes(n):
    if n is None:
        return None
    from ..walking.problem import MAX_INTERVALS

    if n < 2:
        raise InputError(f"--nodes must be at least 2, got {n}")
    if n > MAX_INTERVALS:
        raise InputError(f"--nodes {n}: at most {MAX_INTERVALS} intervals per phase (the NLP needs about "
                         f"10 MB and 0.2 s of building per interval; the cost converges from about 15)")
    return (n, max(2, round(n * 0.4)))


def _render_walk(d):
    if not d["success"]:
        return f"FAILED: {d['status']} after {d['iterations']} iterations ({d['solve_time_s']:.2f} s)"
    lines = [
        f"gait at {d['speed_m_per_min']:g} m/min ({d['case']}, {d['formulation']} coordinates)",
        f"  status            {d['status']} ({d['iterations']} iterations, {d['solve_time_s']:.3f} s on the final "
        "mesh; "
        f"{d['total_iterations']} iterations, {d['total_solve_time_s']:.3f} s over all starts and meshes)",
        f"  cost per metre    {d['cost_per_m']:.6g} N^2 m s  (mesh {d['nodes']}, "
        f"{'mesh-converged' if d['mesh_converged'] else 'NOT mesh-converged'})",
        f"  step length       {d['step_length']:.4f} m",
        f"  step time         {d['step_time']:.4f} s",
        f"  liftoff impulse   {d['impulse']:.4f} N s",
        f"  max violation     {d['max_violation']:.2e} (contact drift {d['contact_drift']:.2e} m)",
        f"  re-simulation     {d['resim_error']:.2e} (largest interval end-state error)",
    ]
    return "\n".join(lines)


def cmd_walk(args) -> int:
    from ..walking.continuation import solve_gait
    from ..walking.library import GaitLibrary
    from ..walking.optional_bounds import has_optional, solve_from_unbounded
    from ..walking.problem import GaitProblem
    from ._common import cache_from_args
    from .walking_general import cmd_walk_general, wants_general  # general biped path

    if wants_general(args):
        return cmd_walk_general(args)

    kw = {}
    if args.nodes is not None:
        kw["nodes"] = _nodes(args.nodes)
    if args.save:
        check_output_path(args.save)
    model, bounds, hints = _model_and_bounds(args)
    speed = args.speed if args.speed is not None else float(hints.get("speed", 12.0))
    problem = GaitProblem(speed=speed, step_length=parse_step_length(args.step_length), liftoff=args.liftoff,
                          ankle=args.ankle, formulation=args.formulation, bounds=bounds, model=model, **kw)
    _single_threaded_blas()
    # remembered results and stored starts (gaitforge.walking.library) in the user's cache
    library = GaitLibrary(cache_from_args(args))
    mesh_tol = None if args.no_mesh_refine else args.mesh_tol
    if has_optional(bounds):  # started from the optimum without them (walking.optional_bounds)
        sol = solve_from_unbounded(problem, mesh_tol=mesh_tol, library=library)[0]
    else:
        sol = solve_gait(problem, mesh_tol=mesh_tol, library=library, concurrent=True)
    code = report_gait(args, sol, _render_walk, "phases")
    if code:
        return code
    # --- closed-loop execution of the solved gait (gaitforge.control, cli/execute.py) ---
    if getattr(args, "execute", None) is not None:
        from .execute import run_after_walk

        return run_after_walk(sol, args)
    # --- end of closed-loop execution ---
    return 0


def _parse_speeds(text: str) -> tuple[float, ...]:
    try:
        if ":" in text:
            a, b, n = text.split(":")
            import numpy as np

            return tuple(float(v) for v in np.linspace(float(a), float(b), int(n)).round(3))
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--speeds expects START:STOP:COUNT or a comma list, got {text!r}") from None


def _render_sweep(d: dict) -> str:
    lines = [f"{'case':<18}{'speed':>7}{'cost/m':>12}{'step':>8}{'impulse':>9}{'viol':>10}{'resim':>10}  mesh"]
    for r in d["rows"]:
        if r.get("cost_per_m") is None:
            lines.append(f"{r['case']:<18}{r['speed_m_per_min']:>7g}  FAILED: {r['status']}")
            continue
        lines.append(f"{r['case']:<18}{r['speed_m_per_min']:>7g}{r['cost_per_m']:>12.1f}{r['step_length']:>8.3f}"
                     f"{r['impulse']:>9.2f}{r['max_violation']:>10.1e}{r['resim_error']:>10.1e}  "
                     f"{'conv' if r['mesh_converged'] else 'NOT conv'}")
    where = f" in {d['out']}" if d.get("out") else ""
    lines.append(f"{d['skipped']} of {d['total']} search steps stored already{where}, {d['computed']} computed; "
                 f"{d['total_time_s']:.1f} s, {d['solves']} solves")
    return "\n".join(lines)


def _cases(text: str):
    from ..walking.sweep import CASES, case_label

    cases = CASES if text == "all" else tuple(c for c in CASES if case_label(*c) in text.split(","))
    if not cases:
        raise InputError(f"--cases: none of {text!r} is a case (no-liftoff, no-liftoff+ankle, liftoff, liftoff+ankle)")
    return cases


def cmd_sweep(args) -> int:
    if args.save:
        check_output_path(args.save)
    if args.figures:
        check_output_path(args.figures, directory=True)
    if args.out:
        check_output_path(args.out, directory=True)
    if args.vary:
        from ._vary import run_vary

        _single_threaded_blas()
        return run_vary(args)
    if args.model is not None and _is_oscillation(args.model):
        raise InputError(f"--model {args.model}: an oscillation model sweeps with --vary NAME=START:STOP:COUNT")
    # --- general biped path (cli/walking_general.py) ---
    from .walking_general import cmd_sweep_general, sweep_wants_general

    if sweep_wants_general(args):
        _single_threaded_blas()
        return cmd_sweep_general(args, _parse_speeds(args.speeds))
    # --- end of general biped path ---
    return _speed_sweep(args)


def _speed_sweep(args) -> int:
    """The four-case speed sweep (:mod:`gaitforge.study.speed_sweep`), in the result folder
    ``--out`` if given (resumed from the steps stored there), else in memory."""
    from ..study.speed_sweep import run_speed_study
    from ..walking.problem import GaitProblem
    from ._vary import print_progress

    kw = {}
    if args.nodes is not None:
        kw["nodes"] = _nodes(args.nodes)
    model, bounds, _ = _model_and_bounds(args)
    base = GaitProblem(formulation=args.formulation, bounds=bounds, model=model, **kw)
    cases = _cases(args.cases)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    # the speed sweep splits into two case groups (no ankle / ankle): two processes at most
    workers = args.workers if args.workers is not None else min(2, os.cpu_count() or 1)
    speeds = _axis_speeds(args.speeds) if args.out else _parse_speeds(args.speeds)
    meta = {"bounds": dataclasses.asdict(base.bounds), "nodes": list(base.nodes), "formulation": base.formulation,
            "model": args.model}
    starts = None if args.search else _stored_starts(base, cases)
    _single_threaded_blas()
    summary = run_speed_study(base, speeds, cases, args.out, meta, workers=workers, backward=starts is None,
                              starts=starts, progress=None if args.quiet else print_progress)
    res = summary.result
    rows = [dict(r.result or {}) if r.status == "ok" else
            {"case": _case_label(cases[int(r.point["case"])]), "speed_m_per_min": r.point["speed"],
             "status": r.error, "cost_per_m": None} for r in summary.records]
    payload = {"out": os.fspath(args.out) if args.out else None, "total": summary.total,
               "skipped": summary.skipped, "computed": summary.computed, "failed": summary.failed,
               "complete": summary.failed == 0, "rows": rows, "points": [r.to_json() for r in summary.records],
               "total_time_s": res.total_time_s, "solves": res.solves}
    if args.save:
        write_json(args.save, payload)
    if args.figures:
        from ..io import save_figure
        from ..plotting.walking import figure_energy, figure_step_length

        save_figure(figure_energy(res), f"{args.figures}/fig3_energy.png")
        save_figure(figure_step_length(res), f"{args.figures}/fig4_step_length.png")
    emit(payload, args.json, _render_sweep)
    return _sweep_exit(rows)


def _stored_starts(base, cases):
    """The shipped stored starts of the sweep's problem (None for another model, bounds or mesh)."""
    from ..walking.library import sweep_starts
    from ..walking.mesh import finer
    from ..walking.sweep import DEFAULT_STRATEGY

    return sweep_starts(base, cases, base.nodes, finer(base.nodes, DEFAULT_STRATEGY.mesh_factor))


def _case_label(case) -> str:
    from ..walking.sweep import case_label

    return case_label(*case)


def _sweep_exit(rows: list[dict]) -> int:
    """0, or 1 with the failed points named: a sweep with a hole in it is not a success."""
    failed = [r for r in rows if r.get("cost_per_m") is None]
    if not failed:
        return 0
    where = ", ".join(f"{r['case']} at {r['speed_m_per_min']:g} m/min ({r['status']})" for r in failed[:5])
    more = f" and {len(failed) - 5} more" if len(failed) > 5 else ""
    print(f"gaitforge sweep: error: {len(failed)} of {len(rows)} gaits failed: {where}{more}", file=sys.stderr)
    return 1


def _axis_speeds(text: str) -> tuple[float, ...]:
    """The speeds of ``--speeds START:STOP:COUNT`` exactly as the result folder's axis has them."""
    from ..study.grid import Axis

    try:
        a, b, n = text.split(":")
        axis = Axis("speed", float(a), float(b), int(n))
    except ValueError:
        raise InputError(f"--out needs --speeds START:STOP:COUNT (evenly spaced), got {text!r}") from None
    if axis.count < 1:
        raise InputError(f"--speeds: COUNT must be at least 1, got {axis.count}")
    return axis.values


def _is_oscillation(spec: str) -> bool:
    from ..modelfile import load_model
    from ..oscillation.params import FourLinkParams, TwoLinkParams

    return isinstance(load_model(spec), (TwoLinkParams, FourLinkParams))


def _common(p):
    p.add_argument("--nodes", type=int, default=None,
                   help="intervals in single support (double: 40%%), 2 to 80 (the NLP needs about 10 MB per interval)")
    p.add_argument("--formulation", choices=("full", "reduced", "full-explicit", "reduced-cartesian"), default="full",
                   help="transcription (default full: full coordinates, implicit contact dynamics)")
    add_set_flag(p)
    add_output_flags(p)
    p.add_argument("--save", metavar="FILE", help="write the result as JSON (atomically)")
    p.add_argument("--friction-cone", action=argparse.BooleanOptionalAction, default=True,
                   help="Coulomb friction cone |f_t| <= mu f_n at the feet, mu = bounds.friction "
                        "(default on with mu = 0.8, a rubber sole; --no-friction-cone keeps only "
                        "f_n >= 0, the problem of Hardt et al.)")


def register(subparsers) -> None:
    p = subparsers.add_parser("walk", help="one minimum-energy periodic gait of the five-link biped")
    p.add_argument("--speed", type=float, default=None,
                   help="average speed in m/min (default: the model file's walking.speed, else 12)")
    p.add_argument("--model", default=None, metavar="NAME|FILE.toml",
                   help="five_link (default) or a multibody model file with the five-link layout")
    p.add_argument("--step-length", default="auto", help="'auto' (optimised) or metres")
    p.add_argument("--liftoff", action=argparse.BooleanOptionalAction, default=True,
                   help="allow the liftoff impulse (default on)")
    p.add_argument("--ankle", action=argparse.BooleanOptionalAction, default=False,
                   help="allow ankle torques (default off)")
    p.add_argument("--mesh-tol", type=float, default=0.01, help="relative cost change for mesh convergence")
    p.add_argument("--no-mesh-refine", action="store_true", help="solve on the given mesh only")
    # --- closed-loop execution (gaitforge.control) ---
    p.add_argument("--execute", type=int, default=None, metavar="N",
                   help="then walk the gait N steps in closed loop (as gaitforge execute)")
    # --- end of closed-loop execution ---
    # general biped path (gaitforge.walking.formulation_general)
    p.add_argument("--slope", type=float, default=None, help="ground slope in rad, uphill positive")
    p.add_argument("--sequence", choices=("paper", "instantaneous", "heel-toe"), default=None,
                   help="contact sequence (default: the model's, see docs/own_biped.md)")
    p.add_argument("--objective", choices=("energy", "cot", "torque-rate"), default=None,
                   help="energy (Hardt et al., eq. 4-5, default), cot (mechanical cost of transport) or "
                        "torque-rate (integral of the squared torque rate per metre)")
    p.add_argument("--general", action="store_true", help="use the general formulation for the five-link too")
    _common(p)
    p.set_defaults(func=cmd_walk)

    s = subparsers.add_parser("sweep", help="energy and step length versus speed, four cases (Figures 3-4)")
    s.add_argument("--speeds", default="6:60:15", help="START:STOP:COUNT or comma list, m/min")
    s.add_argument("--cases", default="all", help="'all' or a comma list of case labels")
    s.add_argument("--figures", metavar="DIR", help="also write Figures 3 and 4 into DIR")
    s.add_argument("--liftoff", action=argparse.BooleanOptionalAction, default=True,
                   help="with --vary on a walking model: allow the liftoff impulse (default on)")
    s.add_argument("--ankle", action=argparse.BooleanOptionalAction, default=False,
                   help="with --vary on a walking model: allow ankle torques (default off)")
    s.add_argument("--quiet", action="store_true", help="no per-point progress on stderr")
    s.add_argument("--search", action="store_true",
                   help="search every point from the default guesses (continuations, kicks, downward pass), "
                        "ignoring the stored starts. By default a point of the built-in biped starts from the "
                        "optimum shipped for it (gaitforge/walking/data/five_link_starts.npz, made by this search "
                        "and `make starts`) or its neighbours', primal-dual, and is searched only if none "
                        "converges; the verification and mesh check run either way")
    _common(s)
    add_vary_flags(s)
    s.set_defaults(func=cmd_sweep)
