"""The ``gaitforge`` command line: a thin layer over the library.

Each sub-command lives in a module of this package that defines ``register(subparsers)``; the
module adds its parser and sets ``func`` to a callable ``(args) -> int``. :func:`main` finds the
modules by itself, so adding a command never means editing this file.

Exit codes: 0 success, 1 a computation that ran and failed (solver status is printed),
2 bad input (one line naming the problem, never a traceback), 130 interrupted (Ctrl-C or
SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import pkgutil
import signal
import sys

from .. import __version__
from ..errors import GaitforgeError


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``gaitforge CMD: error: ...``), exit 2.

    Sub-parsers inherit the class, so every command's bad flags get the same single line.
    """

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")

    def add_subparsers(self, **kwargs):
        kwargs.setdefault("action", _CommandParsers)
        return super().add_subparsers(**kwargs)


class _CommandParsers(argparse._SubParsersAction):
    """Sub-command parsers that all take the global flags (``--no-cache``), at any depth.

    Every parser a command module creates with ``add_parser`` gets them here, so no command
    can forget one and no command module has to add them itself.
    """

    def add_parser(self, name, **kwargs):
        from ._common import add_cache_flag

        parser = super().add_parser(name, **kwargs)
        add_cache_flag(parser)
        return parser


def build_parser() -> argparse.ArgumentParser:
    # imported here, not at the top: everything main() imports is inside its interrupt handling
    from ._common import CACHE_HELP, add_cache_flag

    parser = _OneLineParser(
        prog="gaitforge",
        description="Natural-oscillation and optimal gaits for biped robots.",
        epilog=CACHE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"gaitforge {__version__}")
    add_cache_flag(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def _terminate(signum, frame):
    """SIGTERM (a kill, a batch system's time limit) unwinds exactly like Ctrl-C."""
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_as_interrupt():
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (main() called from a worker): leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed one usage line
        return int(exc.code or 0)
    if not getattr(args, "func", None):  # no command: the list of commands, and the usage error
        parser.print_help()
        print("gaitforge: error: choose a COMMAND (see 'gaitforge --help')", file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        return 0
    except GaitforgeError as exc:
        print(f"gaitforge {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code (also used by ``python -m gaitforge``).

    Ctrl-C and SIGTERM, at any moment (while the sub-commands are imported, or in the middle of
    a computation), end the run with one line and exit code 130; results are only ever written
    by :mod:`gaitforge.io`'s atomic writers, so no half-written file remains.
    """
    from ._interrupts import redelivered_interrupts, seen_within

    try:
        with _sigterm_as_interrupt(), redelivered_interrupts() as signalled:
            try:
                return _run(build_parser(), argv)
            except KeyboardInterrupt:
                pass
            except Exception as exc:
                # an extension may swallow the KeyboardInterrupt and raise its own error instead,
                # with no trace of the interrupt left in the chain: the signal itself was seen
                if not (_caused_by_interrupt(exc) or seen_within(signalled)):
                    raise
    except KeyboardInterrupt:
        # the watcher's re-sent SIGINT can land while its context closes, after the first one
        # was handled: the run is interrupted all the same, and says so below
        pass
    print(_interrupted_line(argv), file=sys.stderr)
    return 130


def _interrupted_line(argv: list[str] | None) -> str:
    """``gaitforge COMMAND: interrupted``, the one line an interrupted run prints."""
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    return " ".join(["gaitforge", *words[:1]]) + ": interrupted"


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised because of a Ctrl-C or SIGTERM.

    A compiled extension whose initialisation is interrupted (SciPy's HiGHS module, say)
    reports ``ImportError: initialization failed`` with the KeyboardInterrupt as its cause: the
    run was interrupted all the same, and must end as one.
    """
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return False


def _quiet_swallowed_interrupt(unraisable) -> None:
    """``sys.unraisablehook`` for the program: an interrupt Python had to swallow is left, quietly,
    to the watcher that sends it again.

    A Ctrl-C (or SIGTERM) that lands inside a callback the interpreter cannot propagate from
    (a weakref callback of the import machinery, a ``__del__``) would be printed as "Exception
    ignored" and the run would go on. The watcher of :func:`._interrupts.redelivered_interrupts`
    saw the signal and sends SIGINT again every 0.25 s until the run has ended, so the hook only
    keeps the message off the terminal. (Sending the signal from the hook itself raised the
    KeyboardInterrupt inside the hook, which Python then reported as an exception of the hook.)
    """
    if issubclass(unraisable.exc_type, KeyboardInterrupt):
        return
    sys.__unraisablehook__(unraisable)


def entry_point() -> None:
    """The ``gaitforge`` program: :func:`main`, then exit with its code.

    The process ends through ``os._exit`` once its output is flushed and the exit handlers have
    run (:func:`_end`): the interpreter's own teardown would then only free what the run built
    (CasADi's symbolic graphs, its plugins), a tenth of a second after the last output
    (docs/walking.md, "Performance"). Every result file was already written, atomically
    (:mod:`gaitforge.io`), before :func:`main` returned. After an interrupt this is also what
    keeps the status 130: CPython remembers a KeyboardInterrupt that arrived while an extension
    module ran Python code during its import (``PyRun_String``) and, although :func:`main`
    handled it, would otherwise end the process by re-sending itself SIGINT (status -2).
    """
    code = None
    sys.unraisablehook = _quiet_swallowed_interrupt
    try:
        code = main()
    except KeyboardInterrupt:  # arrived after main() had returned: its code stands
        pass
    if code is None:   # (or escaped main() before its line: the line, then 130)
        with contextlib.suppress(KeyboardInterrupt, OSError, ValueError):
            print(_interrupted_line(None), file=sys.stderr)
        code = 130
    # the run is over (its result written or its error printed): a signal arriving now, while
    # the interpreter shuts down, has nothing left to stop and must not turn the exit status
    # into "killed by SIGINT"
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _end(code)


def _end(code: int) -> None:
    """Exit with ``code`` without the interpreter's teardown, where that loses nothing: the
    streams flushed, no other non-daemon thread alive, the ``atexit`` handlers run (the
    multiprocessing children joined, ``weakref.finalize`` clean-ups done). Otherwise (a stream
    that cannot be flushed, such as a pipe closed by ``head``; a thread still working) the
    ordinary ``sys.exit``, whose teardown reports or waits for it as before. An interrupted run
    (130) ends through ``os._exit`` at once, its clean-ups done while the interrupt unwound."""
    import atexit
    import threading

    ordinary = False
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):   # a broken pipe, a closed or missing stream
        ordinary = True
    ordinary = ordinary or any(t.is_alive() and not t.daemon for t in threading.enumerate()
                               if t is not threading.main_thread())
    if code == 130:
        os._exit(130)
    if ordinary:
        sys.exit(code)
    atexit._run_exitfuncs()
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry_point()
