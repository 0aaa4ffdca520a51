"""The general path's mesh check solved in a forked worker gives the in-process result, bit for bit.

:class:`~gaitforge.walking.general_starts.FineMeshWorker` builds the first finer mesh's
transcription in a forked process while the parent solves the problem's own mesh, then solves
and verifies there from the gait the parent sends. IPOPT is deterministic, so the result must
equal the one :func:`~gaitforge.walking.general_gait.refine` computes in-process (the
independent route), array for array.
"""

import numpy as np
import pytest

from gaitforge.memo import Memo
from gaitforge.walking import general_starts, mesh_worker
from gaitforge.walking.general_gait import BuiltElsewhere, GeneralNLP, build_seconds

pytestmark = pytest.mark.skipif(not mesh_worker.available(), reason="needs fork (Linux)")


def _five_link_file(speed):
    from gaitforge.modelfile import resolve_multibody_model
    from gaitforge.walking.from_model import problem_from_description

    return problem_from_description(resolve_multibody_model("src/gaitforge/examples/five_link.toml"), {}, speed=speed)


def test_the_forked_general_mesh_check_equals_the_in_process_one(monkeypatch):
    pr = _five_link_file(30.0)
    serial, how = general_starts.solve_with_stored_starts(pr, concurrent=False)
    used = []
    solve = general_starts.FineMeshWorker.solve

    def counted(self, gait, memo=None, stored=False):
        used.append((self.nodes, stored))
        return solve(self, gait, memo, stored)

    monkeypatch.setattr(mesh_worker, "idle_core", lambda: True)
    monkeypatch.setattr(general_starts.FineMeshWorker, "solve", counted)
    memo = Memo(8)
    forked, how_forked = general_starts.solve_with_stored_starts(pr, memo=memo)
    assert used == [((15, 6), True)] and how == how_forked == "stored start"
    assert serial.success and forked.success and forked.nodes == serial.nodes == (15, 6)
    assert forked.mesh_history == serial.mesh_history and forked.mesh_converged == serial.mesh_converged
    assert forked.objective == serial.objective and forked.resim_error == serial.resim_error
    np.testing.assert_array_equal(forked.w, serial.w)
    # the fine mesh was built in the worker only, and its build seconds are reported
    assert [v.nodes for v in memo.values() if isinstance(v, GeneralNLP)] == [(10, 4)]
    workers = [v for v in memo.values() if isinstance(v, BuiltElsewhere)]
    assert len(workers) == 1 and workers[0].build_time_s > 0
    assert build_seconds(memo) > workers[0].build_time_s


def test_a_failed_general_worker_is_replaced_by_the_in_process_solve(monkeypatch):
    pr = _five_link_file(30.0)
    monkeypatch.setattr(mesh_worker, "idle_core", lambda: True)
    monkeypatch.setattr(general_starts.FineMeshWorker, "solve", lambda self, gait, memo=None, stored=False: None)
    sol, _ = general_starts.solve_with_stored_starts(pr)
    assert sol.success and sol.nodes == (15, 6) and np.isfinite(sol.resim_error)
    with general_starts.FineMeshWorker(pr, (15, 6)) as w:
        pass  # closed while still building: stopped, no result
    assert not w._proc.is_alive()
