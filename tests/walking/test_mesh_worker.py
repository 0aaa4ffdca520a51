"""The mesh check solved in a forked worker gives the in-process result, bit for bit.

The worker builds the finer mesh's NLP itself and solves from the guess the parent sends (the
coarse gait interpolated onto its mesh): IPOPT is deterministic, so its solution must equal the
one :func:`~gaitforge.walking.continuation.refine_mesh` computes in-process (the independent
route), array for array.
"""

import numpy as np
import pytest

from gaitforge.walking import continuation, mesh_worker
from gaitforge.walking.problem import GaitProblem

pytestmark = pytest.mark.skipif(not mesh_worker.available(), reason="needs fork (Linux)")


def test_the_forked_mesh_check_equals_the_in_process_one(monkeypatch):
    pr = GaitProblem(speed=14.0, liftoff=False, nodes=(6, 3))
    serial = continuation.solve_gait(pr, concurrent=False)
    used = []
    solve = mesh_worker.MeshCheckWorker.solve

    def counted(self, guess, p, duals=None):
        used.append(self.nodes)
        return solve(self, guess, p, duals)

    monkeypatch.setattr(mesh_worker, "idle_core", lambda: True)
    monkeypatch.setattr(mesh_worker.MeshCheckWorker, "solve", counted)
    forked = continuation.solve_gait(pr, concurrent=True)
    assert used == [(9, 5)]
    assert serial.success and forked.success and forked.nodes == serial.nodes
    assert forked.mesh_history == serial.mesh_history and forked.mesh_converged == serial.mesh_converged
    assert forked.cost_per_m == serial.cost_per_m and forked.resim_error == serial.resim_error
    np.testing.assert_array_equal(forked.w, serial.w)


def test_a_worker_not_needed_is_stopped_and_a_failed_one_is_replaced(monkeypatch):
    pr = GaitProblem(speed=14.0, liftoff=False, nodes=(6, 3))
    with mesh_worker.MeshCheckWorker(pr, (9, 5)) as w:
        pass  # closed while still building: terminated, no result
    assert not w._proc.is_alive()
    monkeypatch.setattr(mesh_worker, "idle_core", lambda: True)
    monkeypatch.setattr(mesh_worker.MeshCheckWorker, "solve", lambda self, guess, p, duals=None: None)
    sol = continuation.solve_gait(pr, concurrent=True)   # the in-process solve takes over
    assert sol.success and len(sol.mesh_history) >= 2


def test_text_buffered_before_the_fork_is_printed_once(tmp_path):
    import subprocess
    import sys

    code = ("import sys; from gaitforge.walking import mesh_worker; from gaitforge.walking.problem import "
            "GaitProblem; sys.stdout.write('before'); "
            "w = mesh_worker.MeshCheckWorker(GaitProblem(nodes=(4, 2)), (6, 3)); import time; time.sleep(3); "
            "w.close(); print()")
    # built by then, the worker ends normally and flushes what it inherited (multiprocessing
    # flushes the streams before it forks, so nothing is)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.count("before") == 1
