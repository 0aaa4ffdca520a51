"""``gaitforge walk`` and ``gaitforge sweep``: Ctrl-C, output locations and problem sizes.

The interrupt tests send a real SIGINT to a real solve in a subprocess: CasADi catches the
``KeyboardInterrupt`` inside IPOPT's callbacks and returns a failed status, so without
:func:`gaitforge.walking.collocate.interrupt_guard` the multistart would carry on and exit 0.
"""

import io
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from gaitforge.cli import main

SRC = str(Path(__file__).resolve().parents[2] / "src")

# A walk at 30 m/min without stored starts runs for about 15 s on this machine (NLP builds, the
# continuations, two mesh levels), so an exit within the bound below can only come from the interrupt. The bound
# allows for the NLP build in progress (CasADi's C++ code checks no signals; up to a few
# seconds on the loaded 2-core machine) plus one IPOPT iteration.
INTERRUPT_BOUND_S = 8.0


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _interrupt(argv, delay, tmp_path, group=False):
    """Start ``gaitforge argv`` in a subprocess, SIGINT it (or its process group) after ``delay`` s;
    return ``(exit code, seconds from signal to exit, stdout, stderr)``."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "gaitforge", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, cwd=tmp_path, start_new_session=group)
    time.sleep(delay)
    assert proc.poll() is None, "the command ended before the signal: make it longer"
    t0 = time.perf_counter()
    if group:
        os.killpg(proc.pid, signal.SIGINT)     # what Ctrl-C in a terminal does
    else:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, time.perf_counter() - t0, out.decode(), err.decode()


@pytest.mark.alone
def test_sigint_stops_walk_with_130_and_no_file(tmp_path):
    save = tmp_path / "gait.json"
    # --no-cache and a friction coefficient no stored start was solved with: the full search
    argv = ["walk", "--speed", "30", "--set", "friction=0.7", "--no-cache", "--json", "--save", str(save)]
    code, elapsed, out, err = _interrupt(argv, 4.0, tmp_path)
    assert code == 130, err
    assert elapsed < INTERRUPT_BOUND_S
    assert out == "" and "interrupted" in err
    assert not save.exists()
    assert not list(tmp_path.glob(".tmp-*"))


def _spawned_children(pid):
    """PIDs whose parent is ``pid`` (Linux /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


@pytest.mark.alone
@pytest.mark.parametrize("group", [False, True], ids=["parent-only", "process-group"])
def test_sigint_stops_a_two_worker_sweep_with_130_no_file_no_orphans(tmp_path, group):
    save = tmp_path / "sweep.json"
    # the full search (--search) of the whole default speed grid, so that the interrupt lands
    # inside it; from the stored starts, or on a few speeds, the sweep can end before the signal
    argv = ["sweep", "--workers", "2", "--search", "--quiet", "--save", str(save),
            "--figures", str(tmp_path / "figs")]
    code, elapsed, out, err = _interrupt(argv, 6.0, tmp_path, group=group)
    assert code == 130, err
    assert elapsed < INTERRUPT_BOUND_S
    assert "interrupted" in err and "Traceback" not in err.split("interrupted")[-1]
    assert not save.exists() and not list((tmp_path / "figs").glob("*.png"))
    time.sleep(0.5)
    # the worker process was terminated and joined: no orphan adopted by init with our command
    orphans = [p for p in _spawned_children(1)
               if "multiprocessing" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
               and str(tmp_path) in os.readlink(f"/proc/{p}/cwd")]
    assert orphans == []


@pytest.mark.alone
def test_ctrl_c_stops_a_general_walk_and_its_mesh_check_worker(tmp_path):
    """The general path (a model file with feet) forks the mesh check's builder on an idle
    core: Ctrl-C to the process group while both build ends the walk with 130, one line, no
    file and no process left behind."""
    save = tmp_path / "gait.json"
    model = str(Path(SRC) / "gaitforge" / "examples" / "seven_link.toml")
    argv = ["walk", "--model", model, "--speed", "14", "--no-cache", "--json", "--save", str(save)]
    code, elapsed, out, err = _interrupt(argv, 2.0, tmp_path, group=True)
    assert code == 130, err
    assert elapsed < INTERRUPT_BOUND_S
    # the last line ours; CasADi may log its own line first when the signal lands inside IPOPT
    assert out == "" and err.strip().splitlines()[-1] == "gaitforge walk: interrupted" and "Traceback" not in err, err
    assert not save.exists() and not list(tmp_path.glob(".tmp-*"))
    time.sleep(0.5)
    orphans = [p for p in _spawned_children(1)
               if "multiprocessing" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
               and str(tmp_path) in os.readlink(f"/proc/{p}/cwd")]
    assert orphans == []


@pytest.mark.alone
def test_interrupt_guard_reraises_what_casadi_swallows():
    # In-process check of the mechanism on a real IPOPT solve: a SIGINT during the solve
    # must surface as KeyboardInterrupt, not as the failed status CasADi returns.
    import threading

    from gaitforge.walking.continuation import starts_for
    from gaitforge.walking.gait import WalkingNLP
    from gaitforge.walking.problem import GaitProblem

    pr = GaitProblem(speed=30.0, nodes=(20, 8))
    nlp = WalkingNLP(pr)
    g, p, _ = starts_for(pr, pr.nodes, nlp=nlp)[0]
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        nlp.solve(pr, g, p, verify=False)
    timer.join()
    assert time.perf_counter() - t0 < 5.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # handler restored


@pytest.mark.alone
@pytest.mark.parametrize("argv", [
    ["walk", "--save", "/proc/x.json"],
    ["sweep", "--save", "/proc/x.json"],
    ["sweep", "--figures", "/proc/figs"],
    ["sweep", "--out", "/proc/out"],
])
def test_unwritable_output_is_one_line_exit_2_before_any_solve(argv):
    # the command's modules imported by a refusal that computes nothing (a too-fine mesh): the bound
    # is on this command's own work, not on its first imports (seconds on a loaded machine)
    assert run_cli([argv[0], "--nodes", "100000"])[0] == 2
    t0 = time.perf_counter()
    code, out, err = run_cli(argv)
    assert code == 2
    assert err.count("\n") == 1 and "cannot write /proc/" in err
    assert time.perf_counter() - t0 < 2.0      # no NLP was built


@pytest.mark.parametrize("argv, words", [
    (["walk", "--nodes", "100000"], "at most 80 intervals"),
    (["walk", "--speed", "400"], "Froude"),
    (["walk", "--set", "r_max=1.2"], "r_max"),
    (["walk", "--set", "friction=-1"], "friction"),
    (["walk", "--set", "torso_max=2"], "torso_max"),
    (["walk", "--set", "friction=0.5", "--no-friction-cone"], "contradicts"),
])
def test_bad_sizes_and_domains_are_one_line_exit_2(argv, words):
    code, out, err = run_cli(argv)
    assert code == 2 and err.count("\n") == 1 and words in err, err


def test_speed_sweep_in_a_result_folder_stores_every_point_and_resumes(tmp_path):
    # --out is no longer accepted and ignored: the speed sweep fills a study folder (manifest,
    # one atomic file per point and per search step); a rerun with every step stored computes
    # nothing; another sweep in the same folder is refused; the stored costs are the library
    # sweep's. (Resumption from a killed run: tests/study/test_speed_study.py.)
    import json

    from gaitforge.walking.problem import GaitProblem
    from gaitforge.walking.sweep import sweep

    out = tmp_path / "speeds"
    argv = ["sweep", "--speeds", "12:16:2", "--cases", "no-liftoff", "--nodes", "6", "--workers", "1",
            "--quiet", "--json", "--out", str(out)]
    code, text, err = run_cli(argv)
    assert code == 0, err
    first = json.loads(text)
    # 2 speeds, 1 case: 2 search, 1 downward (none at the top speed), 2 verify, 2 seed steps
    assert (first["computed"], first["skipped"], first["total"]) == (7, 0, 7)
    assert len(list((out / "points").glob("*.json"))) == 2 and (out / "sweep.json").exists()
    code, text, _ = run_cli(argv)
    again = json.loads(text)
    assert code == 0 and (again["computed"], again["skipped"]) == (0, 7) and again["rows"] == first["rows"]
    assert again["solves"] == first["solves"] and again["points"] == first["points"]
    ref = sweep(GaitProblem(nodes=(6, 2)), (12.0, 16.0), ((False, False),), workers=1)
    assert [r["cost_per_m"] for r in first["rows"]] == pytest.approx(list(ref.costs((False, False))), rel=1e-12)
    code, _, err = run_cli(argv[:2] + ["12:20:2"] + argv[3:])
    assert code == 2 and "different sweep" in err and err.count("\n") == 1
    code, _, err = run_cli(["sweep", "--speeds", "12,16", "--out", str(tmp_path / "x")])
    assert code == 2 and "START:STOP:COUNT" in err


@pytest.mark.alone
def test_sigint_stops_a_vary_sweep_of_walking_points_promptly(tmp_path):
    # The --vary engine (study.execute) used to wait for the points in progress (a walking
    # point runs for tens of seconds); now its workers are terminated: exit 130 at once, and
    # the folder holds only whole points (a rerun computes the rest).
    out = tmp_path / "v"
    argv = ["sweep", "--model", "five_link", "--vary", "speed=10:30:4", "--workers", "2", "--quiet",
            "--out", str(out)]
    code, elapsed, _, err = _interrupt(argv, 8.0, tmp_path, group=True)
    assert code == 130, err
    assert elapsed < INTERRUPT_BOUND_S
    assert not list(out.rglob(".tmp-*"))
    time.sleep(0.5)
    orphans = [p for p in _spawned_children(1)
               if "multiprocessing" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
               and str(tmp_path) in os.readlink(f"/proc/{p}/cwd")]
    assert orphans == []


def test_importing_the_walking_package_changes_no_environment():
    code = ("import os; os.environ.pop('OPENBLAS_NUM_THREADS', None); "
            "import gaitforge.walking.sweep, gaitforge.walking.collocate, gaitforge.cli.walking; "
            "print(os.environ.get('OPENBLAS_NUM_THREADS'))")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    env["PYTHONPATH"] = SRC
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "None"


def test_vary_sweep_refuses_no_friction_cone_instead_of_ignoring_it():
    code, _, err = run_cli(["sweep", "--vary", "speed=10:20:2", "--no-friction-cone"])
    assert code == 2 and err.count("\n") == 1 and "--no-friction-cone" in err
