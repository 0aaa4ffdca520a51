"""The program's end (``cli.entry_point``, ``os._exit`` after flushing): the whole output and
the same exit codes as an ordinary interpreter exit."""

import subprocess
import sys

from harness import _env


def _buffered_env() -> dict:
    """The environment of a run whose output stays in its buffers until flushed."""
    return {k: v for k, v in _env().items() if k != "PYTHONUNBUFFERED"}


def _run(*argv):
    return subprocess.run([sys.executable, "-m", "gaitforge", *argv], env=_buffered_env(), capture_output=True,
                          text=True, timeout=120)


def test_buffered_output_is_all_delivered_and_the_codes_are_kept():
    shown = _run("models", "--show", "five-link")
    assert shown.returncode == 0 and shown.stderr == ""
    # the independent route: the same text from main() in this process
    import contextlib
    import io

    from gaitforge.cli import main

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["models", "--show", "five-link"]) == 0
    assert shown.stdout == buffer.getvalue() and len(shown.stdout) > 500
    bad = _run("walk", "--speed", "-3")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert _run("no-such-command").returncode == 2


def _closed_early(ending: str) -> int:
    """The exit status of a program whose standard output is a pipe with no reader left when it
    ends with ``ending`` (output still buffered: the last flush fails)."""
    program = ("import os, sys; from gaitforge.cli import _end; r, w = os.pipe(); os.dup2(w, 1); os.close(r); "
               f"print('text'); {ending}")
    return subprocess.run([sys.executable, "-c", program], env=_buffered_env(), capture_output=True,
                          timeout=120).returncode


def test_a_pipe_closed_early_ends_as_an_ordinary_exit_does():
    # the flush fails: _end leaves it to sys.exit, whose status says so (not 0), as before
    assert _closed_early("_end(0)") == _closed_early("sys.exit(0)") != 0
    assert _closed_early("_end(2)") == _closed_early("sys.exit(2)")
