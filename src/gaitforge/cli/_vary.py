"""``gaitforge sweep --vary NAME=START:STOP:COUNT``: a sweep of any parameter, either family.

Thin glue: parse the grid (:mod:`gaitforge.study.grid`), load the model (a built-in name or a
TOML file), bind the family's point function (:mod:`gaitforge.study.families`) and hand both to
:func:`gaitforge.study.execute.run_sweep`, which writes each point atomically as it finishes and
skips what an earlier (possibly killed) run already stored.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError


def add_vary_flags(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("parameter sweeps")
    g.add_argument("--vary", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                   help="sweep NAME over COUNT values from START to STOP; repeat for a grid")
    g.add_argument("--model", default=None, metavar="NAME|FILE.toml",
                   help="model to sweep: two-link, four-link, five_link (default) or a model file")
    g.add_argument("--objective", default="torque", help="oscillation models: torque or torque-rate")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: every core; a speed sweep uses at most 2)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the points on an existing Dask distributed cluster (tcp://host:port)")
    g.add_argument("--out", default=None, metavar="DIR",
                   help="result folder, one JSON file per point (default for --vary: sweeps/<grid>; "
                        "the speed sweep uses one only when given, see docs/sweeps.md)")


def _point_function(model_spec: str, args) -> tuple[Callable, Callable, dict]:
    """The family's point function with the model bound as TOML text, the function that only
    binds a point to the model (the up-front check), and the manifest meta."""
    from ..modelfile import MultibodyDescription, dump_model, load_model
    from ..study.families import oscillation_params, oscillation_point, walking_point, walking_problem

    model = load_model(model_spec)
    text = dump_model(model)
    if isinstance(model, MultibodyDescription):
        fixed: tuple[tuple[str, Any], ...] = (("liftoff", bool(args.liftoff)), ("ankle", bool(args.ankle)))
        if args.nodes is not None:
            fixed += (("nodes", (args.nodes, max(2, round(args.nodes * 0.4)))),)
        if args.formulation:
            fixed += (("formulation", args.formulation),)
        bound: dict[str, Any] = {"model_toml": text, "source": model_spec, "problem": fixed}
        meta = {"family": "multibody", "model": text, "problem": [list(p) for p in fixed]}
        return functools.partial(walking_point, **bound), functools.partial(walking_problem, **bound), meta
    bound = {"model_toml": text, "source": model_spec, "objective": args.objective}
    meta = {"family": "oscillation", "model": text, "objective": args.objective}
    return functools.partial(oscillation_point, **bound), functools.partial(oscillation_params, **bound), meta


def check_axes(grid, bind: Callable[[dict], Any]) -> None:
    """Refuse, before any point is computed, an axis whose name the model does not know or whose
    START or STOP it refuses: one line naming the ``--vary``."""
    for axis in grid.axes:
        for value in {axis.start, axis.stop}:
            try:
                bind({axis.name: value})
            except InputError as exc:
                raise InputError(f"--vary {axis.spec}: {exc}") from None


def print_progress(done: int, total: int, key: str, state: str) -> None:
    """The progress line of every sweep, on stderr: ``[done/total] key: state``."""
    print(f"[{done}/{total}] {key}: {state}", file=sys.stderr, flush=True)


def run_vary(args) -> int:
    """Run the ``--vary`` sweep described by ``args``; exit 0 when every point is stored."""
    from ..study.execute import collect, run_sweep
    from ..study.grid import parse_grid
    from ._common import emit

    if args.overrides:
        raise InputError("--set does not combine with --vary: put fixed values in the model file "
                         "(gaitforge models --show NAME > my.toml)")
    if not getattr(args, "friction_cone", True):
        raise InputError("--no-friction-cone does not combine with --vary: a --vary sweep takes its "
                         "bounds from the model file, whose friction coefficient is a finite number")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    grid = parse_grid(args.vary)
    model_spec = args.model or "five_link"
    fn, bind, meta = _point_function(model_spec, args)
    check_axes(grid, bind)
    out = Path(args.out) if args.out else Path("sweeps") / grid.describe().replace(" ", "_").replace("/", "_")

    def progress(record, done, total):
        if not args.quiet:
            print_progress(done, total, record.key, "ok" if record.status == "ok" else f"FAILED: {record.error}")

    summary = run_sweep(fn, grid, out, workers=args.workers, scheduler=args.scheduler, progress=progress, meta=meta)
    records = collect(out)
    payload = {
        "out": os.fspath(out), "family": meta["family"], "model": model_spec, "grid": grid.to_json(),
        "total": summary.total, "skipped": summary.skipped, "computed": summary.computed,
        "failed": summary.failed, "complete": summary.complete,
        "points": [r.to_json() for r in records],
    }

    def render(d):
        lines = [f"sweep of {model_spec} over {grid.describe()} -> {d['out']}",
                 f"  {d['total']} points: {d['skipped']} already done, {d['computed']} computed, {d['failed']} failed"]
        for r in records:
            if r.status == "ok":
                vals = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                                 for k, v in r.result.items() if k not in ("objective", "status", "nodes"))
                lines.append(f"  {r.key}: {vals}")
            else:
                lines.append(f"  {r.key}: {r.status.upper()} {r.error or ''}".rstrip())
        return "\n".join(lines)

    emit(payload, args.json, render)
    if not summary.complete:
        print(f"gaitforge sweep: {summary.failed} point(s) failed; rerun the same command to retry them",
              file=sys.stderr)
        return 1
    return 0
