"""Fuzzing every command's flags (hypothesis): exit codes 0/1/2/130, never a traceback.

Each command gets random combinations of its flags with good and bad values (numbers out of
range, not numbers, infinite or NaN, unwritable output paths, huge sizes, unknown names). The
commands that would start a long computation (walk, sweep, simulate beyond a short run,
calibrate, reproduce) always get one element that is known to fail fast (a missing model file,
an unknown parameter, a malformed range, an unwritable location), so no case runs a real solve;
the others run for real when the draw happens to be valid. Runs in-process through
``gaitforge.cli.main``, in a scratch folder; a few more cases use real signals in subprocesses.
"""

import contextlib
import io
import os
import signal
import tempfile
import time

from harness import run_gaitforge
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitforge.cli import main

NUMBERS = st.sampled_from(["0", "-1", "1e12", "-1e300", "nan", "inf", "abc", "", "0.5", "2", "10", "1e-9", "600",
                           "601", "3:2:1", "1,2,,3"])
PATHS = st.sampled_from(["/proc/x.json", "/proc/nope/x.npz", "/dev/null/x", ".", "out/ok.json", "out/q.npz", "",
                         "a/" * 40 + "x.json", "/", "x" * 300])
NAMES = st.sampled_from(["k_o", "m", "m1", "m2", "alpha", "mu", "eps", "gamma", "F_n", "b", "l", "g_o", "zeta", "",
                         "thigh_mass", "torso_com", "r_max", "hip_torque", "mass_layout"])
MODELS = st.sampled_from(["two-link", "four-link", "three-link", "five_link", "compass_gait", "seven_link",
                          "examples/two_link.toml", "/nonexistent.toml", "", "/proc/self/status"])


@st.composite
def sets(draw):
    return ["--set", f"{draw(NAMES)}={draw(NUMBERS)}"]


def _flags(draw, spec):
    """Draw a subset of ``spec`` (flag -> strategy of its value, or None for a switch), in random order."""
    out = []
    for flag in draw(st.permutations(sorted(spec)))[: draw(st.integers(0, len(spec)))]:
        out += [flag] if spec[flag] is None else [flag, draw(spec[flag])]
    out += sum((draw(sets()) for _ in range(draw(st.integers(0, 2)))), [])
    return out


OSC = {"--json": None}
FLAGS = {
    "natural": dict(OSC),
    "optimal": dict(OSC, **{"--objective": st.sampled_from(["torque", "torque-rate", "energy", ""]), "--mu": NUMBERS}),
    "simulate": dict(OSC, **{"--duration": NUMBERS, "--out": PATHS,
                             "--knee": st.sampled_from(["off", "restoring", "restoring-shank", "printed", "x"])}),
    "models": {"--json": None, "--show": MODELS},
    "calibrate": {"--json": None, "--out": PATHS, "--write": None},
    "reproduce": {"--out": PATHS, "--quick": None, "--quiet": None, "--force": None,
                  "--only": st.sampled_from(["khan_chen", "hardt", "other"])},
    "walk": {"--speed": NUMBERS, "--model": MODELS, "--step-length": NUMBERS, "--liftoff": None, "--no-ankle": None,
             "--mesh-tol": NUMBERS, "--no-mesh-refine": None, "--nodes": NUMBERS, "--json": None, "--save": PATHS,
             "--formulation": st.sampled_from(["full", "reduced", "bogus"])},
    "sweep": {"--speeds": NUMBERS, "--cases": st.sampled_from(["all", "x", ""]), "--figures": PATHS, "--quiet": None,
              "--nodes": NUMBERS, "--json": None, "--save": PATHS, "--workers": NUMBERS, "--out": PATHS,
              "--vary": st.sampled_from(["k_o=200:300:3", "zzz=1:2:3", "m2=1:2", "k_o=1:2:1e9"]),
              "--objective": st.sampled_from(["torque", "energy"]), "--model": MODELS},
}
# one element each that fails within milliseconds, before any long computation
POISON = {
    "walk": st.sampled_from([["--model", "/nonexistent.toml"], ["--set", "zzz=1"], ["--speed", "-5"],
                             ["--formulation", "bogus"]]),
    "sweep": st.sampled_from([["--model", "/nonexistent.toml"], ["--speeds", "1e9:2e9:1e9"], ["--workers", "abc"]]),
    "simulate": st.sampled_from([["--duration", "1e12"], ["--set", "alpha=100"], ["--out", "/proc/x.npz"],
                                 ["--knee", "x"]]),
    "calibrate": st.sampled_from([["--out", "/proc/c.json"], ["--bogus"]]),
    "reproduce": st.sampled_from([["--out", "/proc/r"], ["--only", "other"]]),
}
POSITIONAL = {"natural": MODELS, "optimal": MODELS, "simulate": MODELS}
EXAMPLES = 40
counts: dict = {}


@st.composite
def command_lines(draw, command):
    argv = [command]
    if command in POSITIONAL:
        argv.append(draw(POSITIONAL[command]))
    argv += _flags(draw, FLAGS[command])
    if command in POISON:
        argv += draw(POISON[command])
    if command == "simulate" and "--duration" not in argv:
        argv += ["--duration", "0.2"]  # the default 10 s is a real computation
    return argv


def _check(argv, key=None):
    out, err = io.StringIO(), io.StringIO()
    with tempfile.TemporaryDirectory() as scratch, contextlib.chdir(scratch):
        os.symlink(os.path.join(os.path.dirname(__file__), "..", "..", "src", "gaitforge", "examples"), "examples")
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
        took = time.perf_counter() - t0
    key = key or argv[0]
    counts[(key, code)] = counts.get((key, code), 0) + 1
    assert code in (0, 1, 2, 130), (argv, code, err.getvalue())
    assert "Traceback" not in err.getvalue(), (argv, err.getvalue())
    if code == 2:
        assert err.getvalue().strip(), argv
    assert took < 20, (argv, took)


def _fuzz(command):
    @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(argv=command_lines(command))
    def run(argv):
        _check(argv)

    run()


def test_fuzz_natural():
    _fuzz("natural")


def test_fuzz_optimal():
    _fuzz("optimal")


def test_fuzz_simulate():
    _fuzz("simulate")


def test_fuzz_models():
    _fuzz("models")


def test_fuzz_calibrate():
    _fuzz("calibrate")


def test_fuzz_reproduce():
    _fuzz("reproduce")


def test_fuzz_walk():
    _fuzz("walk")


def test_fuzz_sweep():
    _fuzz("sweep")


@settings(max_examples=40, deadline=None)
@given(argv=st.lists(st.sampled_from(["natural", "walk", "--json", "--set", "-h", "--version", "--out", "x", "--",
                                      "four-link", "=", "--duration", "--model"]), max_size=5))
def test_fuzz_arbitrary_words(argv):
    if "walk" in argv:
        argv = argv + ["--model", "/nonexistent.toml"]  # never a real walk
    _check(argv, key="(any words)")


LONG = [["simulate", "four-link", "--duration", "600", "--knee", "restoring", "--out", "out/q.npz"],
        ["simulate", "two-link", "--duration", "600", "--out", "out/q.npz"],
        ["calibrate", "--out", "out/calibration.json"]]


def _assert_complete(path: str) -> None:
    """A result file that loads whole (JSON or NumPy archive)."""
    import json

    import numpy as np

    if path.endswith(".json"):
        with open(path, encoding="utf-8") as fh:
            json.load(fh)
    else:
        with np.load(path) as data:
            [data[k] for k in data.files]


@settings(max_examples=6, deadline=None)
@given(argv=st.sampled_from(LONG), sig=st.sampled_from([signal.SIGINT, signal.SIGTERM]),
       delay=st.floats(0.3, 2.5))
def test_fuzz_signals(argv, sig, delay):
    with tempfile.TemporaryDirectory() as scratch:
        o = run_gaitforge(argv, scratch, sig=sig, delay=delay)
        assert o.code in (0, 130) and "Traceback" not in o.stderr, (argv, o)
        out = os.path.join(scratch, "out")
        files = sorted(os.listdir(out)) if os.path.isdir(out) else []
        if o.code == 0:
            assert files == [os.path.basename(argv[-1])], files
        else:
            # interrupted: nothing, or (a signal landing after the atomic write, as the command
            # ends) the complete result; never a partial or temporary file
            assert files in ([], [os.path.basename(argv[-1])]), files
            for name in files:
                _assert_complete(os.path.join(out, name))
    counts[("signal " + argv[0], o.code)] = counts.get(("signal " + argv[0], o.code), 0) + 1


def test_zz_report_counts(capsys):
    """Not a check: prints how many cases each command ran, by exit code (pytest -s shows it)."""
    with capsys.disabled():
        for key in sorted(counts):
            print(f"fuzz cases {key[0]:<18} exit {key[1]}: {counts[key]}")
