"""Ctrl-C (SIGINT) and SIGTERM, sent as real signals to real runs: exit 130, one line, no file.

A long simulation is interrupted in the middle of its integration; the short commands are
interrupted at several moments (while the command line is imported, while the model is built
or solved), and each run must end either interrupted and clean, or complete.
"""

import signal
import time
from pathlib import Path

import pytest
from harness import leftovers, run_gaitforge

SIGNALS = [signal.SIGINT, signal.SIGTERM]


def _assert_interrupted(o, command):
    assert o.code == 130, (o.code, o.stderr)
    assert o.stderr.strip().splitlines() == [f"gaitforge {command}: interrupted"], o.stderr
    assert o.after_signal < 5.0, f"took {o.after_signal:.1f} s to stop"


@pytest.mark.alone
@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_a_long_simulation_stops_promptly_and_writes_nothing(tmp_path, sig):
    # 600 s of the four-link gait with the knee cap takes minutes to integrate (about 0.45 s per
    # simulated second on the 2-core machine under load): 2 s in, the run is inside solve_ivp
    o = run_gaitforge(["simulate", "four-link", "--duration", "600", "--knee", "restoring",
                       "--out", tmp_path / "out" / "q.npz"], tmp_path, sig=sig, delay=2.0)
    _assert_interrupted(o, "simulate")
    assert leftovers(tmp_path / "out") == []  # neither q.npz nor a .tmp-* file
    assert o.stdout == ""


SHORT = [
    ["natural", "four-link"],
    ["optimal", "four-link", "--objective", "torque-rate"],
    ["models"],
    ["models", "--show", "seven_link"],
    ["calibrate", "--out", "cal/calibration.json"],
]


@pytest.mark.alone
@pytest.mark.parametrize("argv", SHORT, ids=[" ".join(a) for a in SHORT])
def test_short_commands_are_clean_whenever_the_signal_comes(tmp_path, argv):
    # the moments are fractions of this command's own run time, measured first, so that at
    # least the earliest lands inside the run on a fast or a loaded machine alike; never before
    # 0.1 s, while the interpreter itself starts (before any gaitforge code runs a signal ends it
    # the interpreter's way, killed by SIGINT)
    timing = tmp_path / "timing"
    timing.mkdir()
    t0 = time.monotonic()
    assert run_gaitforge(argv, timing).code == 0
    duration = time.monotonic() - t0
    interrupted = 0
    for k, fraction in enumerate((0.3, 0.5, 0.7)):
        sig = SIGNALS[k % 2]
        o = run_gaitforge(argv, tmp_path, sig=sig, delay=max(0.1, fraction * duration))
        assert "Traceback" not in o.stderr
        if o.code == 130:
            _assert_interrupted(o, argv[0])
            interrupted += 1
            assert not any(p.startswith("cal") for p in leftovers(tmp_path) if not p.startswith("timing"))
        else:  # the run finished before the signal
            assert o.code == 0, o.stderr
    assert interrupted >= 1


GAIT50 = Path(__file__).resolve().parents[1] / "control" / "data" / "gait50.json"
LONG_NEW = [
    # a 400-slope bifurcation diagram of the limit walker (seconds of shooting and continuation)
    ["passive", "garcia_limit", "--slopes", "0.002:0.018:400", "--figure", "out/bif.png", "--json"],
    # 400 closed-loop steps of the 50 m/min optimum, with an animation to write at the end
    ["execute", GAIT50, "--steps", "400", "--animation", "out/walk.gif", "--json"],
    # closed-loop multipliers: many steps to the fixed point, then a finite-difference Jacobian
    ["stability", GAIT50, "--controller", "--json"],
]


@pytest.mark.alone
@pytest.mark.parametrize("argv", LONG_NEW, ids=["passive", "execute", "stability"])
def test_the_limit_cycle_and_closed_loop_commands_stop_promptly_and_write_nothing(tmp_path, argv):
    o = run_gaitforge(argv, tmp_path, sig=signal.SIGINT, delay=2.5)
    _assert_interrupted(o, argv[0])
    assert leftovers(tmp_path) == []
    assert o.stdout == ""


def test_an_extension_whose_initialisation_was_interrupted_ends_as_an_interrupt(monkeypatch, capsys):
    """A Ctrl-C during a compiled module's initialisation reaches us as ``ImportError:
    initialization failed`` caused by the KeyboardInterrupt (seen with SciPy's HiGHS module):
    one line and exit 130, never a traceback. Any other error still propagates."""
    from gaitforge import cli

    def interrupted_import(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "_run", lambda parser, argv: interrupted_import(None))
    assert cli.main(["natural", "four-link"]) == 130
    assert capsys.readouterr().err == "gaitforge natural: interrupted\n"

    def broken(parser, argv):
        raise ImportError("a genuine import error")

    monkeypatch.setattr(cli, "_run", broken)
    with pytest.raises(ImportError, match="genuine"):
        cli.main(["natural", "four-link"])


def test_a_resent_interrupt_while_the_watcher_stops_still_prints_the_line(monkeypatch, capsys):
    """The watcher of re-delivered interrupts sends SIGINT again every 0.25 s until its context
    closes; one landing while it closes (seen on a loaded machine: exit 130 with nothing on
    stderr) must still end the run with the one line."""
    import contextlib
    import threading

    from gaitforge import cli
    from gaitforge.cli import _interrupts

    @contextlib.contextmanager
    def resent_on_exit(period=0.25):
        yield threading.Event()
        raise KeyboardInterrupt   # the second SIGINT, while the context closes

    def interrupted(parser, argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(_interrupts, "redelivered_interrupts", resent_on_exit)
    monkeypatch.setattr(cli, "_run", interrupted)
    assert cli.main(["walk"]) == 130
    assert capsys.readouterr().err == "gaitforge walk: interrupted\n"
