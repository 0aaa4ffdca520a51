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


def test_a_warm_first_transcription_gives_the_warm_solve_of_a_cold_first_one():
    """``prebuild="warm"`` (the mesh check expected to get multipliers builds the primal-dual
    IPOPT instance first, differentiating the NLP itself) against the default order (the
    primal-dual instance built from the cold one's derivative functions): the same solves."""
    from gaitforge.walking.gait import WalkingNLP

    pr = GaitProblem(speed=14.0, liftoff=False, nodes=(6, 3))
    g, p, _ = continuation.starts_for(pr, (6, 3))[0]
    cold_first = WalkingNLP(pr, (6, 3))
    base = cold_first.solve(pr, g, p)
    warm_first = WalkingNLP(pr, (6, 3), prebuild="warm")
    assert warm_first.tr._solver is None and warm_first.tr._warm_solver is not None
    target = pr.with_(speed=14.5)
    a, b = cold_first.solve(target, warm=base), warm_first.solve(target, warm=base)
    assert a.success and a.iterations == b.iterations
    np.testing.assert_array_equal(a.w, b.w)
    assert warm_first.tr._solver is None   # a warm solve builds no cold instance
    c = warm_first.solve(pr, g, p)   # the cold instance, now built from the warm one's functions
    assert c.iterations == base.iterations
    np.testing.assert_array_equal(c.w, base.w)


def test_the_forked_dual_started_mesh_check_equals_the_in_process_one(monkeypatch, tmp_path):
    """With a library the mesh check starts from stored multipliers; the worker, told so, builds
    the warm-start instance first and ends as soon as it has sent its solve."""
    from gaitforge.cache import Cache
    from gaitforge.walking.library import GaitLibrary

    pr = GaitProblem(speed=31.0)
    serial = continuation.solve_gait(pr, library=GaitLibrary(Cache(tmp_path / "a")), concurrent=False)
    built = []
    init = mesh_worker.MeshCheckWorker.__init__

    def recorded(self, problem, nodes, solver="ipopt", prebuild="cold"):
        built.append(prebuild)
        init(self, problem, nodes, solver, prebuild)

    monkeypatch.setattr(mesh_worker, "idle_core", lambda: True)
    monkeypatch.setattr(mesh_worker.MeshCheckWorker, "__init__", recorded)
    forked = continuation.solve_gait(pr, library=GaitLibrary(Cache(tmp_path / "b")), concurrent=True)
    assert built == ["warm"] and serial.start == forked.start == "stored start"
    assert forked.mesh_history == serial.mesh_history and forked.mesh_converged
    np.testing.assert_array_equal(forked.w, serial.w)


def test_the_idle_core_reading_is_instantaneous_and_falls_back_on_the_load_average():
    cores, runnable, load = mesh_worker.core_readings()
    assert cores >= 1
    assert runnable is not None and runnable >= 1 and load is None   # /proc/loadavg on Linux: this thread runs
    # a minute of earlier walks (load 1.9) does not refuse a core free now; another runnable thread does
    assert mesh_worker.free_core(2, 1, 1.9) and not mesh_worker.free_core(2, 2, 0.0)
    assert not mesh_worker.free_core(2, None, 1.9) and mesh_worker.free_core(2, None, 0.9)


def test_the_worker_ends_on_sigterm_without_the_commands_interrupt_handler():
    """The command line turns SIGTERM into KeyboardInterrupt; a forked worker must not inherit
    that: the parent stops an unneeded worker with SIGTERM, and one landing while the worker
    cleaned up after Ctrl-C printed a traceback (seen on a seven-link walk interrupted at 3 s).
    The worker also ends promptly when stopped in the middle of its build."""
    import signal
    import time

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        with mesh_worker.ForkedSolve(lambda: signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
                                     lambda built, message: built) as worker:
            assert worker.ask("handler?") is True
        slow = mesh_worker.ForkedSolve(lambda: time.sleep(30), lambda built, message: None)
        time.sleep(0.3)
        t0 = time.perf_counter()
        slow.close()
        assert time.perf_counter() - t0 < 2.0 and not slow._proc.is_alive()
        assert slow._proc.exitcode == -signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
