"""Stored starts of the general walking path (gaitforge.walking.general_starts).

The independent route is the search itself (:func:`~gaitforge.walking.general_gait.solve_general_gait`
and :func:`~gaitforge.walking.general_gait.speed_sweep` from the inverse-kinematics guesses): a
gait started from stored optima must be no dearer than the search beyond the solver's tolerance
(0.1 %, the bar of the five-link path's stored starts, tests/walking/test_library_sweep.py), at
every stored speed when that speed's own optimum is left out (leave-one-out).
"""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

from gaitforge.memo import Memo
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.general_gait import nlp_for, solve_general_gait, speed_sweep
from gaitforge.walking.general_starts import (
    SHIPPED_STRUCTURES,
    _examples,
    is_current,
    shipped_data,
    shipped_starts,
    solve_with_stored_starts,
    stored_gait,
    structure_digest,
    sweep_with_stored_starts,
    table_meta,
    without_speed,
)
from gaitforge.walking.library import StartTable

FIVE = str(_examples() / "five_link.toml")


def _problem(spec=FIVE, **kw):
    return problem_from_description(resolve_multibody_model(spec), {}, **kw)


def test_without_speed_drops_exactly_that_speeds_row():
    pr = _problem()
    starts = shipped_starts(pr, pr.phase_nodes)
    v = float(starts.table.speeds[3])
    left = without_speed(starts, v)
    assert len(left.table.speeds) == len(starts.table.speeds) - 1
    assert not np.any(np.isclose(left.table.speeds, v))
    j = 4   # the row after it, moved up by one
    assert left.table.speeds[3] == starts.table.speeds[j]
    assert np.array_equal(left.table.w[3], starts.table.w[j]) and left.objective[3] == starts.objective[j]
    assert np.array_equal(left.table.duals(3)[0], starts.table.duals(j)[0])


def test_the_digest_is_the_structure_without_the_speed():
    pr = _problem()
    d = structure_digest(pr, pr.phase_nodes)
    assert d == structure_digest(pr.with_(speed=40.0), pr.phase_nodes)
    assert d == structure_digest(pr.with_(step_length=0.2), pr.phase_nodes)
    assert d != structure_digest(pr, (15, 6))
    assert d != structure_digest(pr.with_(foot_torque=True), pr.phase_nodes)
    assert d != structure_digest(pr.with_(objective="cot"), pr.phase_nodes)
    heavier = dataclasses.replace(pr.model, bodies=(dataclasses.replace(pr.model.bodies[0], mass=21.0),
                                                    *pr.model.bodies[1:]))
    assert d != structure_digest(pr.with_(model=heavier), pr.phase_nodes)


def test_the_shipped_table_covers_the_examples_and_is_current():
    data = shipped_data()
    assert data is not None
    assert len(table_meta(data)["code"]) == 64
    for name, aliases, cases, _speeds, _, _ in SHIPPED_STRUCTURES:
        for spec in [str(_examples() / name), *aliases]:
            for liftoff, torque in cases:
                pr = _problem(spec, liftoff=liftoff, foot_torque=torque)
                starts = shipped_starts(pr, pr.phase_nodes)
                assert starts is not None, (spec, liftoff, torque)
                nlp = nlp_for(pr)
                assert all(is_current(starts, i, nlp, pr) for i in range(len(starts.table.speeds)))


def test_a_stale_table_is_never_a_start():
    pr = _problem(speed=12.0)
    starts = shipped_starts(pr, pr.phase_nodes)
    assert starts is not None
    nlp = nlp_for(pr)
    i = starts.rows_near(12.0)[0]
    assert is_current(starts, i, nlp, pr)
    # another transcription's optimum (here: one variable moved) is not today's solution
    w = starts.table.w.copy()
    w[i, 5] += 0.05
    moved = dataclasses.replace(starts, table=dataclasses.replace(starts.table, w=w))
    assert not is_current(moved, i, nlp, pr)
    # a table of another layout is not used at all
    short = dataclasses.replace(starts, table=StartTable(starts.table.speeds, starts.table.costs,
                                                         starts.table.w[:, :-3]))
    assert not is_current(short, i, nlp, pr)
    assert stored_gait(pr, short) is None
    # another model's table is not found
    assert shipped_starts(_problem(str(_examples() / "rabbit.toml")), (10, 4)) is None


def test_a_table_file_that_is_stale_falls_back_on_the_search():
    """A table whose stored objectives no longer match (as after a change of the objective's
    code): the walk searches, and finds the search's optimum."""
    data = shipped_data()
    assert data is not None
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    for k in arrays:
        if k.endswith("_objective"):
            arrays[k] = arrays[k] * 1.01
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    pr = _problem(speed=12.0)
    sol, start = solve_with_stored_starts(pr, mesh_tol=None, data=buf.getvalue())
    assert start == "search"
    assert sol.success and sol.objective == pytest.approx(solve_general_gait(pr, None).objective, rel=1e-9)


@pytest.mark.parametrize("speed, reference", [(12.0, 507.89), (50.0, 1522.83)])
def test_the_walk_from_stored_starts_is_the_searchs_optimum(speed, reference):
    """The five-link at 12 and 50 m/min (liftoff, no ankle, mesh-refined): the search's optima
    507.89 and 1522.83 (docs/own_biped.md, both paths) to 0.2 %, from stored starts."""
    memo = Memo(64)
    sol, start = solve_with_stored_starts(_problem(speed=speed), memo=memo)
    assert start == "stored start"
    assert sol.success and sol.mesh_converged
    assert sol.cost_per_m == pytest.approx(reference, rel=2e-3)


def test_the_sweep_from_stored_starts_confirms_the_stored_points():
    pr = _problem()
    starts = shipped_starts(pr, pr.phase_nodes)
    assert starts is not None
    speeds = [float(v) for v in starts.table.speeds[[1, 8]]]
    fast = sweep_with_stored_starts(pr, speeds)
    searched = speed_sweep(pr, speeds)
    for a, b, v in zip(fast, searched, speeds):
        assert a.success and a.iterations <= 10, (v, a.iterations)   # primal-dual from its own optimum
        assert a.objective <= b.objective * (1 + 1e-3), (v, a.objective, b.objective)


def _leave_one_out(spec, liftoff, torque, speeds=None):
    """``(speed, stored-start objective or None, stored objective, search objective or None)`` at
    every stored speed (or ``speeds``), each from its neighbours' stored optima only; the search
    runs where that start is dearer than the stored optimum by over 0.1 %, or where
    :func:`stored_gait` gives none (the walk then searches)."""
    pr = _problem(spec, liftoff=liftoff, foot_torque=torque)
    starts = shipped_starts(pr, pr.phase_nodes)
    assert starts is not None
    memo, rows = Memo(64), []
    for v, ref in zip(starts.table.speeds, starts.objective):
        if speeds is not None and not np.any(np.isclose(speeds, v)):
            continue
        at = pr.with_(speed=float(v))
        sol = stored_gait(at, without_speed(starts, float(v)), memo)
        if sol is None:   # the walk then searches (no start near, or the guard refused it)
            rows.append((float(v), None, float(ref), solve_general_gait(at, None, memo=memo).objective))
            continue
        searched = solve_general_gait(at, None, memo=memo).objective if sol.objective > ref * 1.001 else None
        rows.append((float(v), sol.objective, float(ref), searched))
    return rows


def test_a_neighbours_start_is_no_dearer_than_the_search_at_two_speeds():
    rows = _leave_one_out(FIVE, True, False, speeds=[13.71, 48.43])
    assert len(rows) == 2
    worse = [r for r in rows if r[1] is not None and r[3] is not None and r[1] > r[3] * (1 + 1e-3)]
    assert not worse, worse


@pytest.mark.slow
@pytest.mark.parametrize("name, liftoff, torque",
                         [(n, lift, t) for n, _, cases, _, _, _ in SHIPPED_STRUCTURES for lift, t in cases])
def test_a_neighbours_start_is_never_dearer_than_the_search(name, liftoff, torque):
    rows = _leave_one_out(str(_examples() / name), liftoff, torque)
    worse = [r for r in rows if r[1] is not None and r[3] is not None and r[1] > r[3] * (1 + 1e-3)]
    assert not worse, worse


@pytest.mark.parametrize("liftoff, torque, speed", [(True, True, 6.0), (False, True, 21.43)])
def test_primal_dual_neighbour_starts_are_no_dearer_than_primal_ones(liftoff, torque, speed):
    """The walk's stored starts primal-dual from their own multipliers (the default) against
    primal ones, each stored speed's own gait left out: the cheaper of the neighbours' solves
    is no dearer (beyond 1e-4: 2.4e-5 at 21.43 m/min without liftoff is the largest excess of
    the leave-one-out over all 68 stored speeds) and reached in fewer iterations in all. At
    6 m/min with liftoff and ankle torques the primal starts both fall on a branch twice as
    dear (970.4 against the stored optimum 494.4)."""
    import gaitforge.walking.general_starts as gs

    pr = _problem(liftoff=liftoff, foot_torque=torque).with_(speed=speed)
    starts = without_speed(shipped_starts(pr, pr.phase_nodes), speed)
    counted = {}
    solve = gs.GeneralNLP.solve

    def counting(self, *a, **kw):
        sol = solve(self, *a, **kw)
        counted[mode] = counted.get(mode, 0) + sol.iterations
        return sol

    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(gs.GeneralNLP, "solve", counting)
        for mode in (True, False):
            out[mode], _ = gs.stored_candidate(pr, starts, Memo(64), dual=mode)
    assert out[True] is not None and out[False] is not None
    assert out[True].objective <= out[False].objective * (1 + 1e-4)
    assert counted[True] < counted[False]


def test_the_seven_link_walk_at_50_is_the_cheapest_branch_known():
    """The seven-link (heel-toe) at 50 m/min, mesh-refined, from its stored starts: no dearer
    than 558.7, the cheapest optimum any search of this code found there (the sweep of
    docs/own_biped_sweep.json at commit c8f5148, its 50 m/min row), within 0.2 %; the search
    from the default guesses keeps dearer branches there (docs/own_biped.md, "With feet")."""
    pr = _problem(str(_examples() / "seven_link.toml"), speed=50.0)
    sol, start = solve_with_stored_starts(pr)
    assert start == "stored start" and sol.success and sol.mesh_converged
    assert sol.cost_per_m <= 558.7 * 1.002


def test_the_mesh_check_from_stored_multipliers_is_shorter():
    """The walk's first finer mesh dual-started from the stored multipliers (fine_duals) reaches
    the optimum of the plain primal start (to 1e-6) in fewer iterations."""
    from gaitforge.walking.general_gait import refine
    from gaitforge.walking.general_starts import fine_duals
    from gaitforge.walking.mesh import finer

    pr, memo = _problem(speed=12.0), Memo(64)
    coarse = stored_gait(pr, shipped_starts(pr, pr.phase_nodes), memo)
    assert coarse is not None
    fine = shipped_starts(pr, finer(coarse.nodes, 1.5))
    dual = refine(pr, coarse, 0.01, 2, memo, fine_duals(pr, coarse, fine))
    plain = refine(pr, coarse, 0.01, 2, memo)
    assert dual.nodes == plain.nodes == (15, 6)
    assert dual.objective == pytest.approx(plain.objective, rel=1e-6)
    assert dual.iterations < plain.iterations


class _Gait:
    def __init__(self, objective, success=True):
        self.objective, self.success, self.problem = objective, success, None


def test_the_guard_never_keeps_a_dearer_search_than_the_stored_start_it_turned_down(monkeypatch):
    # the guard only decides whether the search runs: where the stored start's gait it turned
    # down is the cheaper (the five-link at 4 m/min: 815.5 from the 6 m/min start, the search
    # 1389.7), that gait is kept, verified
    import gaitforge.walking.general_starts as gs

    monkeypatch.setattr(gs, "_verified", lambda problem, gait, memo, nodes=None: ("verified", gait))
    stored, dear, cheap = _Gait(815.5), _Gait(1389.7), _Gait(800.0)
    assert gs.cheaper_of(dear, stored) == ("verified", stored)
    assert gs.cheaper_of(cheap, stored) is cheap
    assert gs.cheaper_of(dear, None) is dear
    failed = _Gait(float("nan"), success=False)
    assert gs.cheaper_of(failed, stored) == ("verified", stored)
