"""Helpers shared by the sub-commands: ``--set NAME=VALUE`` overrides, output, the cache flag."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Callable

from ..cache import ENV_VAR, Cache
from ..errors import InputError
from ..io import to_jsonable

CACHE_HELP = f"""\
cache:
  Solved gaits (results and starts for nearby speeds) are kept in a per-user cache: in the folder
  ${ENV_VAR} if it is set, else in the platform's cache folder (on
  Linux $XDG_CACHE_HOME/gaitforge, by default ~/.cache/gaitforge). Every command
  accepts --no-cache: it then neither reads nor writes the cache.
  'gaitforge cache info' shows what the cache holds, 'gaitforge cache clear'
  empties it.
"""


def add_output_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--json`` (one machine-readable object on stdout)."""
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def add_cache_flag(parser: argparse.ArgumentParser, default: object = argparse.SUPPRESS) -> None:
    """Add ``--no-cache`` (stored as ``args.no_cache``).

    The top-level parser adds it with ``default=False``, every sub-command parser with the
    default suppressed, so that the flag is accepted before or after the command name and a
    sub-command that does not see it leaves the top level's value in place.
    """
    parser.add_argument("--no-cache", dest="no_cache", action="store_true", default=default,
                        help=f"neither read nor write the per-user cache (${ENV_VAR}; see 'gaitforge cache info')")


def cache_from_args(args: argparse.Namespace) -> Cache:
    """The cache a command uses: the user's (:meth:`Cache.default`), disabled by ``--no-cache``."""
    return Cache.default(no_cache=bool(getattr(args, "no_cache", False)))


def parse_step_length(text):
    """``--step-length``: ``None`` (free) for absent or ``auto``, else metres (one line, exit 2)."""
    if text in (None, "auto"):
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--step-length must be 'auto' or metres, got {text!r}") from None


def add_set_flag(parser: argparse.ArgumentParser) -> None:
    """Add the repeatable ``--set NAME=VALUE`` parameter override."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a model parameter by its paper symbol, e.g. --set k_o=100 (repeatable)",
    )


def parse_overrides(items: list[str]) -> dict[str, float]:
    """Parse ``["k_o=100", "m=5"]`` into ``{"k_o": 100.0, "m": 5.0}``.

    >>> parse_overrides(["k_o=100", "mu = 0.5"])
    {'k_o': 100.0, 'mu': 0.5}
    """
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"--set {name}: {value.strip()!r} is not a number") from None
        if not math.isfinite(number):
            raise InputError(f"--set {name}: value must be a finite number, got {value.strip()!r}")
        out[name] = number
    return out


def emit(payload: dict[str, Any], as_json: bool, render: Callable[[dict[str, Any]], str]) -> None:
    """Print ``payload`` as one JSON object, or as the text ``render(payload)`` returns."""
    if as_json:
        json.dump(to_jsonable(payload), sys.stdout, indent=2, sort_keys=True)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(render(payload).rstrip("\n") + "\n")


def report_gait(args, sol, render: Callable[[dict[str, Any]], str], phases_key: str,
                extra: dict | None = None, remember=None) -> int:
    """Save (``--save``, only a successful gait), print and judge one solved gait.

    The one tail of both ``gaitforge walk`` paths: returns 0, or 1 with the solver's status
    on stderr when no gait was found (a failed solve is never reported as a result).
    ``extra`` adds summary keys; ``remember = (cache, parts)`` stores a successful report
    (summary and phases) for :func:`gaitforge.walking.library.recall_report`.
    """
    import dataclasses

    from ..io import write_json

    payload = {**sol.summary(), **(extra or {})}
    phases = [dataclasses.asdict(p) for p in sol.phases] if sol.success else []
    if args.save and sol.success:
        write_json(args.save, {**payload, phases_key: phases})
    if remember is not None and sol.success:
        from ..walking.library import remember_report

        remember_report(remember[0], remember[1], {"summary": payload, "phases": phases})
    # with --execute and --json the execution prints one document holding both (run_after_walk)
    if not (sol.success and args.json and getattr(args, "execute", None) is not None):
        emit(payload, args.json, render)
    if not sol.success:
        print(f"gaitforge walk: error: no gait found (status: {sol.status})", file=sys.stderr)
        return 1
    return 0
