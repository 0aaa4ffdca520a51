"""``gaitforge walk`` on the general walking problem (any biped, contact sequence, slope).

Thin layer over :mod:`gaitforge.walking.from_model` and :mod:`gaitforge.walking.general_gait`:
the model file's ``[bounds]`` and ``[walking]``, then ``--set``, then the flags.
"""

from __future__ import annotations

import sys

from ..errors import InputError
from ..io import check_output_path, write_json
from ._common import cache_from_args, emit, parse_overrides, parse_step_length, report_gait


def wants_general(args) -> bool:
    """The general path: asked for by a flag, or the model is not the five-link layout."""
    if getattr(args, "slope", None) is not None or getattr(args, "sequence", None) or \
            getattr(args, "objective", None) or getattr(args, "general", False):
        return True
    if args.model is None:
        return False
    from ..errors import InputError
    from ..modelfile import require_walkable, resolve_multibody_model

    try:
        require_walkable(resolve_multibody_model(args.model), args.model)
    except InputError:
        return True
    return False


def render(d) -> str:
    if not d["success"]:
        tail = f" after {d['iterations']} iterations ({d['solve_time_s']:.2f} s)" if d["iterations"] else ""
        return f"FAILED: {d['status']}{tail}"
    lines = [
        f"gait of {d['model']} at {d['speed_m_per_min']:g} m/min ({d['sequence']}, slope {d['slope_rad']:g} rad, "
        f"objective {d['objective']})",
        f"  status            {d['status']} ({d['iterations']} iterations, {d['solve_time_s']:.3f} s)",
        f"  cost per metre    {d['cost_per_m']:.6g} N^2 m s  (mesh {d['nodes']}, "
        f"{'mesh-converged' if d['mesh_converged'] else 'NOT mesh-converged'})",
        f"  objective value   {d['objective_value']:.6g} ({d['objective']})",
        f"  integral u^2      {d['integral_u2']:.6g} N^2 m^2 s",
        f"  integral udot^2   {d['integral_udot2']:.6g} N^2 m^2 / s (within phases)",
        f"  cost of transport {d['cost_of_transport']:.4g}",
        f"  step length       {d['step_length']:.4f} m, step time {d['step_time']:.4f} s, "
        f"impulse {d['impulse']:.4f} N s",
        f"  max violation     {d['max_violation']:.2e} (contact drift {d['contact_drift']:.2e} m)",
        f"  re-simulation     {d['resim_error']:.2e} (largest interval end-state error)",
        "  phases            " + ", ".join(f"{p['name']} {p['duration_s']:.3f} s" for p in d["phases"]),
    ]
    return "\n".join(lines)


def phase_nodes_for(problem, n: int | None) -> tuple:
    """``--nodes N`` on the general path: N intervals in the longest phase, the other phases in
    proportion to their default counts (at least 2); for Hardt et al.'s two phases this is the
    five-link's (N, 0.4 N)."""
    if n is None:
        return problem.phase_nodes
    if n < 2:
        raise InputError(f"--nodes must be at least 2, got {n}")
    base = problem.phase_nodes
    return tuple(max(2, round(k * n / max(base))) for k in base)


def _refuse_formulation(args) -> None:
    """The general path has one transcription, in full coordinates with implicit contact
    dynamics (what ``--formulation full`` means): any other choice is refused."""
    f = getattr(args, "formulation", None)
    if f not in (None, "full"):
        raise InputError(f"--formulation {f} is one of the five-link's hand-written "
                         "transcriptions; the general walking path has only 'full' (full coordinates, implicit "
                         "contact dynamics)")


def general_problem(args, objective=None):
    """The :class:`GeneralProblem` of the command line: model file, [walking], --set, flags."""
    from ..modelfile import resolve_multibody_model
    from ..walking.from_model import problem_from_description, sequence_for

    desc = resolve_multibody_model(args.model or "five_link")
    step = parse_step_length(getattr(args, "step_length", None))
    problem = problem_from_description(
        desc, parse_overrides(args.overrides), speed=getattr(args, "speed", None), step_length=step,
        liftoff=args.liftoff, foot_torque=args.ankle or None, slope=getattr(args, "slope", None),
        objective=objective)
    if getattr(args, "sequence", None):
        problem = problem.with_(sequence=sequence_for(desc.model, args.sequence, None))
    return problem.with_(nodes=phase_nodes_for(problem, args.nodes))


def cmd_walk_general(args) -> int:
    from ..walking.library import code_fingerprint, recall_report

    _refuse_formulation(args)
    if args.save:
        check_output_path(args.save)
    problem = general_problem(args, args.objective)
    mesh_tol = None if args.no_mesh_refine else args.mesh_tol
    store = cache_from_args(args)
    fingerprint = code_fingerprint()
    parts = {"problem": problem, "mesh_tol": mesh_tol, "code": fingerprint}
    # a remembered report answers at once, unless the command needs the solution object itself
    doc = recall_report(store, parts) if getattr(args, "execute", None) is None else None
    if doc is not None:
        return _report_remembered(args, doc)
    sol, builds, start = _solve_timed(problem, mesh_tol, transcription_memo(store, fingerprint))
    # the saved gait's "phases" are the summary's phase entries with their knots: the layout
    # of the five-link path's saved gait, which `gaitforge stability` and `execute` read
    extra = {**builds, "start": start}
    code = report_gait(args, sol, render, "phases", extra=extra, remember=(store, parts))
    if code or getattr(args, "execute", None) is None:
        return code
    from .execute import run_after_walk

    return run_after_walk(sol, args, {**sol.summary(), **extra})


def transcription_memo(cache, code: str):
    """The Memo of a general-path command: its transcriptions kept in the user's ``cache``
    (through a :class:`~gaitforge.walking.general_gait.TranscriptionStore`) unless that is
    disabled (``--no-cache``)."""
    from ..memo import Memo
    from ..walking.general_gait import MEMO_SIZE, TranscriptionStore

    return Memo(MEMO_SIZE, store=TranscriptionStore(cache, code) if cache.enabled else None)


def _solve_timed(problem, mesh_tol, memo):
    """The general path's solve (from the shipped stored starts where they fit,
    :mod:`gaitforge.walking.general_starts`), the report's entries on its transcriptions
    (``build_time_s``, the seconds spent building or loading them; how many were built and how
    many loaded from the cache), and where it started (``"stored start"`` or ``"search"``)."""
    from ..walking.collocate import single_threaded_blas
    from ..walking.general_gait import build_seconds, transcription_counts
    from ..walking.general_starts import solve_with_stored_starts

    single_threaded_blas()    # as the five-link path's walk, before CasADi loads IPOPT
    sol, start = solve_with_stored_starts(problem, mesh_tol=mesh_tol, memo=memo)
    counts = transcription_counts(memo)
    return sol, {"build_time_s": build_seconds(memo), "transcriptions_built": counts["built"],
                 "transcriptions_loaded": counts["loaded"]}, start


def _report_remembered(args, doc: dict) -> int:
    """Print (and save) a remembered general-path report, marked as remembered."""
    summary = {**doc["summary"], "start": "remembered"}
    if args.save:
        write_json(args.save, {**summary, "phases": doc["phases"]})
    emit(summary, args.json, render)
    return 0


def sweep_wants_general(args) -> bool:
    """``gaitforge sweep --model FILE`` takes the general path for a walking model file that is
    not the five-link layout (the five-link's four-case sweep stays on its own path)."""
    if args.model is None or getattr(args, "vary", None):
        return False
    from ..modelfile import require_walkable, resolve_multibody_model

    try:  # (an oscillation model was refused before)
        require_walkable(resolve_multibody_model(args.model), args.model)
    except InputError:
        return True
    return False


def _render_sweep(d) -> str:
    lines = [f"{'speed':>7}{'cost/m':>12}{'step':>8}{'impulse':>9}{'viol':>10}{'resim':>10}"]
    for r in d["rows"]:
        if not r["success"]:
            lines.append(f"{r['speed_m_per_min']:>7g}  FAILED: {r['status']}")
            continue
        lines.append(f"{r['speed_m_per_min']:>7g}{r['cost_per_m']:>12.1f}{r['step_length']:>8.3f}"
                     f"{r['impulse']:>9.2f}{r['max_violation']:>10.1e}{r['resim_error']:>10.1e}")
    lines.append(f"model {d['model']}, objective {d['objective']}, total {d['total_time_s']:.1f} s")
    return "\n".join(lines)


def cmd_sweep_general(args, speeds) -> int:
    """A speed sweep of a model file on the general path: from the shipped stored starts where
    they fit (:func:`~gaitforge.walking.general_starts.sweep_with_stored_starts`), with
    ``--search`` by the full search (:func:`~gaitforge.walking.general_gait.speed_sweep`)."""
    import time

    from ..walking.collocate import single_threaded_blas
    from ..walking.general_gait import speed_sweep
    from ..walking.general_starts import sweep_with_stored_starts
    from ..walking.library import code_fingerprint

    _refuse_formulation(args)
    if args.save:
        check_output_path(args.save)
    if args.figures:
        check_output_path(args.figures, directory=True)
    # sweep's --objective defaults to the oscillation models' "torque"
    objective = None if args.objective == "torque" else args.objective
    problem = general_problem(args, objective)

    def progress(k, n, g):
        if not args.quiet:
            cost = f"{g.cost_per_m:.1f}" if g.success else f"FAILED ({g.status})"
            print(f"[{k}/{n}] {g.problem.speed:g} m/min: {cost}", file=sys.stderr, flush=True)

    single_threaded_blas()
    t = time.perf_counter()
    memo = transcription_memo(cache_from_args(args), code_fingerprint())
    if getattr(args, "search", False):
        gaits = speed_sweep(problem, speeds, progress=progress, memo=memo)
    else:
        gaits = sweep_with_stored_starts(problem, speeds, progress=progress, memo=memo)
    payload = {"model": problem.model.name, "objective": problem.objective, "rows": [g.summary() for g in gaits],
               "total_time_s": time.perf_counter() - t}
    if args.save:
        write_json(args.save, payload)
    if args.figures:
        from ..io import save_figure
        from ..plotting.general import figure_speed_sweep

        save_figure(figure_speed_sweep({problem.model.name: gaits}, f"{problem.model.name}, general walking path"),
                    f"{args.figures}/speed_sweep.png")
    emit(payload, args.json, _render_sweep)
    failed = [r for r in payload["rows"] if not r["success"]]
    if failed:
        where = ", ".join(f"{r['speed_m_per_min']:g} m/min ({r['status']})" for r in failed[:5])
        print(f"gaitforge sweep: error: {len(failed)} of {len(gaits)} gaits failed: {where}", file=sys.stderr)
        return 1
    return 0
