"""Parallel back-ends give the same files as the in-process run; a SIGKILLed sweep resumes.

Every comparison is of the stored bytes: a point's record holds no timing or host, so equal
inputs must give byte-identical files whichever process computed them.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from gaitforge.errors import InputError
from gaitforge.study import collect, parse_grid, run_sweep
from gaitforge.study.demo import damped_oscillator

SCRIPT = Path(__file__).with_name("_sweep_script.py")
sys.path.insert(0, str(SCRIPT.parent))
from _sweep_script import SPECS  # noqa: E402

# zeta = -0.1 is refused by the model: failed records must also be identical across back-ends.
GRID = ["omega=1:3:4", "zeta=-0.1:0.3:5"]


def _files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "points").iterdir())}


def _finished(out: Path) -> list[str]:
    folder = out / "points"
    return [p.name for p in folder.glob("*.json") if not p.name.startswith(".tmp-")] if folder.is_dir() else []


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, dict[str, bytes]]:
    """The in-process results of both grids, computed once."""
    out = {}
    for name, specs in (("grid", GRID), ("script", SPECS)):
        folder = tmp_path_factory.mktemp(name)
        run_sweep(damped_oscillator, parse_grid(specs), folder, workers=1)
        out[name] = _files(folder)
    return out


def test_two_local_workers_match_one(tmp_path, reference):
    summary = run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, workers=2)
    assert (summary.computed, summary.failed) == (16, 4)
    assert _files(tmp_path) == reference["grid"]
    assert [r.index for r in collect(tmp_path)] == list(range(20))


def test_dask_cluster_matches_local(tmp_path, reference):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        summary = run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, scheduler=address)
    assert (summary.computed, summary.failed) == (16, 4)
    assert _files(tmp_path) == reference["grid"]


def test_unreachable_scheduler_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect") as info:
        run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, scheduler="tcp://127.0.0.1:9",
                  connect_timeout=1.0)
    assert "\n" not in str(info.value)


def test_sigkilled_sweep_resumes_losing_and_duplicating_nothing(tmp_path, reference):
    out = tmp_path / "sweep"
    command = [sys.executable, str(SCRIPT), str(out), "2", "0.05"]  # 40 points, 2 workers
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    done = []
    while len(done) < 8:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "the sweep did not start"
        time.sleep(0.02)
        done = _finished(out)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers, "no worker processes to orphan"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close(), proc.stderr.close()
    # Orphaned pool workers notice their parent is gone and exit on their own.
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, f"orphaned workers still running: {alive}"
    survived = set(_finished(out))
    assert 8 <= len(survived) < 40

    rerun = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    # Exactly the missing points were computed: nothing recomputed, nothing lost.
    assert summary == {"total": 40, "skipped": len(survived), "computed": 40 - len(survived), "failed": 0}
    assert _files(out) == reference["script"]
    assert not list(out.rglob(".tmp-*"))
    assert sorted(p.name for p in out.iterdir()) == [".lock", "points", "sweep.json"]
