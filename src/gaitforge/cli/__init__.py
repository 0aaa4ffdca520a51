"""The ``gaitforge`` command line: a thin layer over the library.

Each sub-command lives in a module of this package that defines ``register(subparsers)``; the
module adds its parser and sets ``func`` to a callable ``(args) -> int``. :func:`main` finds the
modules by itself, so adding a command never means editing this file.

Exit codes: 0 success, 1 a computation that ran and failed (solver status is printed),
2 bad input (one line naming the problem, never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from .. import __version__
from ..errors import GaitforgeError


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``gaitforge CMD: error: ...``), exit 2.

    Sub-parsers inherit the class, so every command's bad flags get the same single line.
    """

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="gaitforge",
        description="Natural-oscillation and optimal gaits for biped robots.",
    )
    parser.add_argument("--version", action="version", version=f"gaitforge {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code (also used by ``python -m gaitforge``)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed one usage line
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        return 0
    except GaitforgeError as exc:
        print(f"gaitforge {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"gaitforge {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
