"""The four-case speed sweep as a study over speed x case: steps stored, resumed, identical.

The guarantee under test: a sweep resumed from any stored prefix of its steps (an interrupted
run) gives the uninterrupted result bit for bit, whichever number of worker processes ran
either part. The reference is always an independent, uninterrupted run.
"""

import io
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from gaitforge.cli import main
from gaitforge.study.speed_sweep import read_state, run_speed_study, state_arrays
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.sweep import SearchLog, step_count, sweep

SRC = str(Path(__file__).resolve().parents[2] / "src")
COARSE = (6, 2)
SPEEDS = (12.0, 20.0)
CASES = ((False, False), (True, False))


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _same_gait(a, b):
    if a is None or b is None:
        return a is b
    return (a.success == b.success and a.cost_per_m == b.cost_per_m and a.mesh_converged == b.mesh_converged
            and a.mesh_history == b.mesh_history and np.array_equal(a.w, b.w) and a.problem == b.problem)


class _CountBuilds:
    """Count the NLP transcriptions built while active (each costs seconds: none may be wasted)."""

    def __enter__(self):
        from gaitforge.walking import gait

        self.original, self.meshes = gait.WalkingNLP.__init__, []

        def counted(nlp, problem, nodes=None, *args, **kwargs):
            self.meshes.append((problem.ankle, tuple(nodes or problem.nodes)))
            self.original(nlp, problem, nodes, *args, **kwargs)

        gait.WalkingNLP.__init__ = counted
        return self

    def __exit__(self, *exc):
        from gaitforge.walking import gait

        gait.WalkingNLP.__init__ = self.original


@pytest.fixture(scope="module")
def recorded():
    """An uninterrupted small sweep with every step's outcome, in the order they were known,
    and the NLPs it built."""
    steps = []
    with _CountBuilds() as builds:
        res = sweep(GaitProblem(nodes=COARSE), SPEEDS, CASES, nodes=COARSE, mesh_tol=0.01, workers=1,
                    log=SearchLog(on_record=lambda step, state: steps.append((step, state))))
    return res, steps, builds.meshes


def test_every_step_is_recorded_once_and_each_nlp_built_once(recorded):
    res, steps, built = recorded
    assert len(steps) == len({s for s, _ in steps}) == step_count(len(SPEEDS), len(CASES), backward=True)
    assert res.solves == sum(state.solves for _, state in steps)
    # one ankle setting: the search mesh and the mesh check's 1.5x finer one, each built once
    assert sorted(built) == [(False, COARSE), (False, (9, 3))]
    with _CountBuilds() as again:
        sweep(GaitProblem(nodes=COARSE), SPEEDS, CASES, nodes=COARSE, mesh_tol=0.01, workers=1,
              log=SearchLog(dict(steps)))
    assert again.meshes == []      # a fully stored sweep builds nothing


@pytest.mark.parametrize("fraction", [0.3, 0.7])
def test_a_sweep_resumed_from_a_stored_prefix_is_the_uninterrupted_one(recorded, fraction):
    # what an interrupted run leaves: the first k steps; the resumed sweep computes the rest
    res, steps, _ = recorded
    k = int(len(steps) * fraction)
    computed = []
    again = sweep(GaitProblem(nodes=COARSE), SPEEDS, CASES, nodes=COARSE, mesh_tol=0.01, workers=1,
                  log=SearchLog(dict(steps[:k]), lambda step, state: computed.append(step)))
    assert computed == [s for s, _ in steps[k:]]
    for c in CASES:
        assert all(_same_gait(a, b) for a, b in zip(res.gaits[c], again.gaits[c]))
    assert again.solves == res.solves


def test_a_step_file_holds_the_state_exactly(recorded, tmp_path):
    from gaitforge.io import save_npz

    _, steps, _ = recorded
    # a downward or search state whose kept gait is also the branch followed, if the sweep has one
    aliased = [st for s, st in steps if len(st.gaits) == 2 and st.gaits[0] is st.gaits[1]]
    state = next(st for s, st in steps if s.kind == "verify" and st.gaits[1] is not None)
    for st in [state] + aliased[:1]:
        path = save_npz(tmp_path / "s.npz", **state_arrays(st))
        back = read_state(path, GaitProblem(nodes=COARSE))
        assert back.solves == st.solves and back.changed == st.changed
        for a, b in zip(st.gaits, back.gaits):
            assert _same_gait(a, b)
            if a is not None:
                assert all(np.array_equal(getattr(pa, f), getattr(pb, f))
                           for pa, pb in zip(a.phases, b.phases) for f in ("t", "q", "v", "u", "forces"))
                assert np.array_equal(a.lam_g, b.lam_g) and np.array_equal(a.lam_x, b.lam_x)
                assert (a.status, a.iterations, a.resim_error, a.nodes) == (b.status, b.iterations, b.resim_error,
                                                                            b.nodes)
        assert (back.gaits[0] is back.gaits[1]) == (st.gaits[0] is st.gaits[1])
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(path.read_bytes()[:200])
    assert read_state(truncated, GaitProblem(nodes=COARSE)) is None   # recomputed, never a crash


def test_study_folder_matches_the_library_sweep_and_reruns_to_nothing(recorded, tmp_path):
    res, steps, _ = recorded
    base = GaitProblem(nodes=COARSE)
    lines = []
    first = run_speed_study(base, SPEEDS, CASES, tmp_path / "s", {}, workers=1,
                            progress=lambda d, t, key, state: lines.append((d, t, key)))
    assert (first.computed, first.skipped, first.failed) == (len(steps), 0, 0)
    assert [d for d, _, _ in lines] == list(range(1, len(steps) + 1)) and lines[0][1] == len(steps)
    for r in first.records:
        case = CASES[int(r.point["case"])]
        i = SPEEDS.index(r.point["speed"])
        assert r.result["cost_per_m"] == res.gaits[case][i].cost_per_m
    stored = sorted(p.name for p in (tmp_path / "s" / "points").iterdir())
    assert stored == sorted(f"{r.key}.json" for r in first.records)
    lines.clear()
    again = run_speed_study(base, SPEEDS, CASES, tmp_path / "s", {}, workers=1,
                            progress=lambda d, t, key, state: lines.append(d))
    assert (again.computed, again.skipped, lines) == (0, len(steps), [])
    assert again.records == first.records and again.result.solves == first.result.solves
    with pytest.raises(Exception, match="different sweep"):
        run_speed_study(base.with_(impulse_weight=2.0), SPEEDS, CASES, tmp_path / "s",
                        {"impulse_weight": 2.0}, workers=1)


def _points(folder):
    return {p.name: p.read_bytes() for p in sorted((Path(folder) / "points").iterdir())}


def _whole_steps(folder) -> list:
    """The step files written whole: a write in progress is a ``.tmp-*.npz`` beside them (its
    suffix kept), which a kill leaves behind and the next run removes."""
    return [p for p in Path(folder).glob("steps/*/*.npz") if not p.name.startswith(".tmp-")]


def test_killed_two_worker_cli_sweep_reruns_to_the_uninterrupted_bytes(tmp_path):
    # Both case groups (no ankle in a spawned worker, ankle in the parent); the reference runs
    # serially, the killed run with two workers: the stored points must be the same bytes.
    argv = [sys.executable, "-m", "gaitforge", "sweep", "--speeds", "12:20:2", "--cases",
            "no-liftoff,no-liftoff+ankle", "--nodes", "6", "--quiet"]
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run([*argv, "--workers", "1", "--out", str(tmp_path / "ref")], check=True, env=env,
                   capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*argv, "--workers", "2", "--out", str(killed)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    total = step_count(2, 2, backward=True)
    deadline = time.time() + 300
    while time.time() < deadline and len(_whole_steps(killed)) < 5:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    survived = len(_whole_steps(killed))
    assert 5 <= survived < total, "the kill must land mid-sweep for this test to mean anything"
    done = subprocess.run([*argv, "--workers", "2", "--out", str(killed), "--json"], check=True, env=env,
                          capture_output=True, text=True)
    payload = json.loads(done.stdout)
    assert (payload["skipped"], payload["computed"]) == (survived, total - survived)
    assert _points(killed) == _points(tmp_path / "ref")
    assert not list(killed.rglob(".tmp-*"))


@pytest.mark.alone
def test_sigint_stops_a_two_worker_study_with_130_and_only_whole_files(tmp_path):
    out = tmp_path / "s"
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "gaitforge", "sweep", "--speeds", "10:40:4", "--workers", "2",
                             "--quiet", "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and len(list(out.glob("steps/*/*.npz"))) < 2:
        time.sleep(0.05)
    t0 = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)      # what Ctrl-C in a terminal does
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert time.perf_counter() - t0 < 8.0
    assert not list(out.rglob(".tmp-*"))
    for path in out.glob("steps/*/*.npz"):
        assert read_state(path, GaitProblem()) is not None


@pytest.mark.alone
def test_unknown_vary_name_is_refused_before_any_solve(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    code, out, err = run_cli(["sweep", "--vary", "zzz=1:2:3"])
    assert code == 2 and err.count("\n") == 1 and "--vary zzz=1:2:3" in err and "zzz" in err, err
    assert time.perf_counter() - t0 < 10.0 and not (tmp_path / "sweeps").exists()
    code, _, err = run_cli(["sweep", "--model", "two-link", "--vary", "k_o=50:60:2", "--vary", "zzz=1:2:3"])
    assert code == 2 and err.count("\n") == 1 and "zzz" in err
