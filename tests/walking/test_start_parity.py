"""The five-link biped's two stored-start tables hold one optimum at every point
(gaitforge.walking.start_parity).

The independent route is the other transcription: the built-in five-link NLP
(walking/formulation_full.py) and the general one of examples/five_link.toml have the same
optima (docs/own_biped.md, "Five-link through the general path": the searches agree at 60 of 60
points to 0.01 %), so a gait of one path, solved on the other, must land on the same cost, and
the two shipped tables must agree point by point. The bar is 0.01 % (the agreement of the two
searches); the requirement is 0.5 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitforge.memo import Memo
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.gait import SolverCache
from gaitforge.walking.general_gait import MEMO_SIZE, nlp_for, solve_general_gait
from gaitforge.walking.general_starts import _examples, shipped_starts
from gaitforge.walking.library import shipped_starts as builtin_shipped
from gaitforge.walking.library import structure_digest as builtin_digest
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.start_parity import cheapest_known, stored_builtin
from gaitforge.walking.sweep import CASES, DEFAULT_SPEEDS

FIVE = str(_examples() / "five_link.toml")
SAME = 1e-4


def _general(**kw):
    return problem_from_description(resolve_multibody_model(FIVE), {}, **kw)


@pytest.mark.parametrize("liftoff, ankle", CASES)
def test_both_shipped_tables_hold_the_same_optimum_at_every_point(liftoff, ankle):
    """Both tables on the sweep's speeds, on the base mesh and the mesh check's, the same cost
    at every point to 0.01 % (python -m gaitforge.walking.start_parity)."""
    from gaitforge.walking.mesh import finer

    b = GaitProblem(liftoff=liftoff, ankle=ankle)
    pr = _general(liftoff=liftoff, foot_torque=ankle)
    for bn, gn in ((b.nodes, pr.phase_nodes), (finer(b.nodes, 1.5), finer(pr.phase_nodes, 1.5))):
        builtin = builtin_shipped(builtin_digest(b, bn))
        general = shipped_starts(pr, gn)
        assert builtin is not None and general is not None
        np.testing.assert_allclose(builtin.speeds, DEFAULT_SPEEDS, rtol=0, atol=1e-9)
        np.testing.assert_allclose(general.table.speeds, DEFAULT_SPEEDS, rtol=0, atol=1e-9)
        np.testing.assert_allclose(general.table.costs, builtin.costs, rtol=SAME)


def test_the_other_paths_cheaper_optimum_replaces_the_search_on_both():
    """No-liftoff at 52.29 m/min: the general search keeps 1940.70 (docs/own_biped.md, the
    four-case table), the built-in path's stored optimum is cheaper (1852.04, docs/walking.md,
    "Sweeps"); one round leaves both transcriptions at the cheaper one."""
    memo, cache = Memo(MEMO_SIZE), SolverCache()
    problems = [_general(liftoff=False, speed=52.29)]
    general = [solve_general_gait(problems[0], None, memo=memo)]
    builtin = stored_builtin(problems, cache)
    assert general[0].cost_per_m == pytest.approx(1940.70, rel=1e-5)
    assert builtin[0] is not None and builtin[0].cost_per_m < general[0].cost_per_m * 0.99
    changed = cheapest_known(problems, general, builtin, memo, cache, log=lambda _m: None)
    assert changed == {0}
    assert general[0].cost_per_m == pytest.approx(builtin[0].cost_per_m, rel=SAME)
    assert builtin[0].cost_per_m == pytest.approx(1852.04, rel=1e-5)


def test_the_general_optimum_replaces_the_builtin_one():
    """The reverse crossing: the built-in transcription started from the general search's
    1940.70 at no-liftoff 52.29 m/min stays there; the general transcription holds 1852.04
    (reached from the built-in table's gait); one round interpolates the general knots onto the
    built-in mesh and lands there too."""
    from gaitforge.walking.start_parity import builtin_problem, on_builtin, on_general

    memo, cache = Memo(MEMO_SIZE), SolverCache()
    problems = [_general(liftoff=False, speed=52.29)]
    stored = stored_builtin(problems, cache)[0]
    general = [on_general(problems[0], stored, memo)]
    builtin = [on_builtin(builtin_problem(problems[0]), solve_general_gait(problems[0], None, memo=memo), cache)]
    assert builtin[0].cost_per_m == pytest.approx(1940.70, rel=1e-4)
    assert general[0].cost_per_m == pytest.approx(1852.04, rel=1e-5)
    assert cheapest_known(problems, general, builtin, memo, cache, log=lambda _m: None) == {0}
    assert builtin[0].cost_per_m == pytest.approx(general[0].cost_per_m, rel=SAME)


def test_a_round_with_nothing_cheaper_changes_nothing():
    """Liftoff at 21.43 m/min, where both paths' searches and tables agree (docs/own_biped.md,
    671.7): no gait is replaced."""
    memo, cache = Memo(MEMO_SIZE), SolverCache()
    problems = [_general(speed=21.43)]
    builtin = stored_builtin(problems, cache)
    general = [solve_general_gait(problems[0], None, memo=memo)]
    before = general[0].cost_per_m
    assert cheapest_known(problems, general, builtin, memo, cache, log=lambda _m: None) == set()
    assert general[0].cost_per_m == before



# ---------------------------------------------------------------------------- targeted, monotone
class _G:
    """A stand-in gait: a cost and a success flag."""

    def __init__(self, cost, success=True):
        self.cost_per_m, self.success = cost, success


def test_a_candidate_cheaper_on_the_base_mesh_only_never_replaces_a_stored_one():
    """cheaper_refined judges by both meshes: the base-mesh winner whose mesh check is dearer
    than the stored fine-mesh cost (as the seven-link's 50 m/min search optimum, 574.4 refined
    against 558.7) is passed over for the next one, and a candidate that does not beat the
    stored base-mesh cost is never solved on the finer mesh."""
    from gaitforge.walking.start_parity import cheaper_refined

    fine = {100.0: (_G(130.0), True), 105.0: (_G(115.0), True), 108.0: (_G(112.0), False)}
    checked = []

    def mesh(g):
        checked.append(g.cost_per_m)
        return fine[g.cost_per_m]

    current = (110.0, 120.0)
    sols = [_G(105.0), _G(100.0), _G(108.0), _G(90.0, success=False), _G(111.0)]
    found = cheaper_refined(current, sols, mesh)
    assert found is not None and found[0].cost_per_m == 105.0 and found[1].cost_per_m == 115.0
    assert checked == [100.0, 105.0]
    checked.clear()
    assert cheaper_refined((104.0, 120.0), sols, mesh) is None   # 100 refines dearer, nothing else beats 104
    assert checked == [100.0]
    assert cheaper_refined((100.0, 200.0), [_G(100.0), _G(99.995)], mesh) is None   # within TIE: the same optimum


def test_the_known_costs_of_a_point_differ_beyond_the_sweep_tolerance():
    from gaitforge.walking.start_parity import differs

    assert not differs([1000.0, 1000.5, 1000.9])
    assert differs([1000.0, 1001.5])
    assert differs([1000.0, None])


def test_the_tables_written_back_are_the_tables_read():
    """Tables.load and the writer round-trip both files array for array (aliases included)."""
    from importlib import resources

    from gaitforge.walking.general_starts import file_arrays, load_starts, shipped_data, table_meta
    from gaitforge.walking.library import SHIPPED_STARTS, read_tables, tables_bytes
    from gaitforge.walking.start_parity import Tables, case_keys
    from gaitforge.walking.sweep import CASES

    b0 = resources.files("gaitforge.walking").joinpath("data", SHIPPED_STARTS).read_bytes()
    g0 = shipped_data()
    t = Tables.load(b0, g0)
    b1, g1 = tables_bytes(t.builtin), t.general_bytes(table_meta(g0)["code"])
    before, after = read_tables(b0), read_tables(b1)
    assert before.keys() == after.keys()
    for d, table in before.items():
        for name, a in table.arrays().items():
            np.testing.assert_array_equal(a, after[d].arrays()[name])
    (a0, al0), (a1, al1) = file_arrays(g0), file_arrays(g1)
    assert al0 == al1 and a0.keys() == a1.keys()
    assert all(np.array_equal(a0[k], a1[k], equal_nan=True) for k in a0)
    for k in case_keys(CASES).values():
        for digest in k.g:
            np.testing.assert_array_equal(load_starts(g1, digest).table.w, t.general_starts(digest).table.w)


def test_a_general_row_replaced_is_current_on_todays_transcription():
    """with_stored_gait: the row at a speed re-solved there (primal-dual from itself) replaces
    it, and the stored-start check (is_current: same objective, no larger violation) accepts
    every row of the new table; the other rows are untouched."""
    from gaitforge.walking.general_gait import nlp_for
    from gaitforge.walking.general_starts import is_current, with_stored_gait

    pr = _general(liftoff=False)
    starts = shipped_starts(pr, pr.phase_nodes)
    assert starts is not None
    j = 3
    v = float(starts.table.speeds[j])
    nlp = nlp_for(pr.with_(speed=v), pr.phase_nodes, Memo(MEMO_SIZE))
    sol = nlp.solve(pr.with_(speed=v), starts.table.w[j], duals=starts.table.duals(j), verify=False)
    assert sol.success
    new = with_stored_gait(starts, sol, nlp)
    assert len(new.table.speeds) == len(starts.table.speeds)
    assert new.table.costs[j] == sol.cost_per_m and np.array_equal(new.table.w[j], sol.w)
    assert all(is_current(new, i, nlp, pr) for i in range(len(new.table.speeds)))
    others = np.arange(len(new.table.speeds)) != j
    np.testing.assert_array_equal(new.table.w[others], starts.table.w[others])


def test_the_targeted_round_replaces_only_a_dearer_entry_and_says_so():
    """improve_round on the shipped tables with the general no-liftoff 52.29 m/min entry put
    back to its search's 1940.70 (and that gait's mesh check): the point is re-solved from the
    built-in path's stored gait (1852.04, docs/walking.md "Sweeps") and its entry replaced on
    both meshes, the change printed with the old and new costs; the points that agree are not
    solved; a second round changes nothing."""
    from importlib import resources

    from gaitforge.walking.general_starts import mesh_check, shipped_data, with_stored_gait
    from gaitforge.walking.library import SHIPPED_STARTS, code_fingerprint
    from gaitforge.walking.start_parity import Tables, case_keys, entry, improve_round

    case, memo, cache = (False, False), Memo(MEMO_SIZE), SolverCache()
    keys = case_keys([case])
    k, code = keys[case], code_fingerprint()
    tables = Tables.load(resources.files("gaitforge.walking").joinpath("data", SHIPPED_STARTS).read_bytes(),
                         shipped_data())
    pr = k.general.with_(speed=52.29)
    searched = solve_general_gait(pr, None, memo=memo)
    fine = mesh_check(searched, memo)[0]
    for digest, g in zip(k.g, (searched, fine)):
        tables = tables.with_general(digest, with_stored_gait(tables.general_starts(digest), g,
                                                              nlp_for(pr, g.nodes, memo)), code)
    assert entry(tables.general_starts(k.g[0]).table, 52.29) == pytest.approx(1940.70, rel=1e-5)
    i = DEFAULT_SPEEDS.index(52.29)
    known = {case: [(stored_builtin([pr], cache)[0],) if j == i else () for j in range(len(DEFAULT_SPEEDS))]}
    lines: list[str] = []
    new, changes = improve_round(tables, keys, known, {case: memo}, cache, code, log=lines.append)
    assert [(ch.speed, ch.path) for ch in changes] == [(52.29, "general")]
    assert changes[0].old == pytest.approx((1940.70, fine.cost_per_m), rel=1e-5)
    assert changes[0].new[0] == pytest.approx(1852.04, rel=1e-5) and changes[0].new[1] < changes[0].old[1]
    assert lines == [changes[0].line()] and "1940.70 -> 1852.04" in lines[0]
    for n, d in enumerate(k.g):
        assert entry(new.general_starts(d).table, 52.29) == pytest.approx(changes[0].new[n], rel=1e-12)
        assert entry(new.builtin[k.b[n]], 52.29) == entry(tables.builtin[k.b[n]], 52.29)
    assert improve_round(new, keys, known, {case: memo}, cache, code, log=lines.append)[1] == []


def test_a_full_regeneration_never_leaves_a_stored_point_dearer():
    """kept_builtin / kept_general (make starts' last step): a regenerated table that lost a
    point (one that failed its mesh check), or holds a dearer gait after the mesh check, gets
    the stored one back on both meshes; a cheaper regenerated point stays."""
    import dataclasses
    from importlib import resources

    from gaitforge.walking.general_starts import shipped_data
    from gaitforge.walking.library import SHIPPED_STARTS, code_fingerprint
    from gaitforge.walking.start_parity import Tables, case_keys, entry, kept_builtin, kept_general

    old = Tables.load(resources.files("gaitforge.walking").joinpath("data", SHIPPED_STARTS).read_bytes(),
                      shipped_data())
    k = case_keys([(True, False)])[(True, False)]
    dc, df = k.b
    dearer = dataclasses.replace(old.builtin[df], costs=old.builtin[df].costs * np.where(
        np.isclose(old.builtin[df].speeds, 40.71), 1.05, 0.99))
    new = old.with_builtin(dc, old.builtin[dc].without(6.0)).with_builtin(df, dearer.without(6.0))
    lines: list[str] = []
    kept = kept_builtin(old, new, [k.b], log=lines.append)
    assert len(lines) == 2 and "40.71" in lines[1] and " 6 m/min" in lines[0]
    for v in (6.0, 40.71):
        for d in k.b:
            assert entry(kept.builtin[d], v) == entry(old.builtin[d], v)
    assert entry(kept.builtin[df], 44.57) == pytest.approx(entry(old.builtin[df], 44.57) * 0.99)
    # the general table: a row gone on both meshes comes back, current on today's transcription
    code = code_fingerprint()
    gen = [new.general_starts(d) for d in k.g]
    lost = new
    for d, st in zip(k.g, gen):
        lost = lost.with_general(d, dataclasses.replace(st, table=st.table.without(52.29, 1e-2),
                                                        objective=st.objective[~np.isclose(st.table.speeds, 52.29)],
                                                        violation=st.violation[~np.isclose(st.table.speeds, 52.29)]),
                                 code)
    assert entry(lost.general_starts(k.g[0]).table, 52.29) == np.inf
    back = kept_general(old, lost, [k.general], Memo(MEMO_SIZE), code, log=lines.append)
    for d in k.g:
        assert entry(back.general_starts(d).table, 52.29) == entry(old.general_starts(d).table, 52.29)
    assert len(back.general_starts(k.g[0]).table.speeds) == len(DEFAULT_SPEEDS)
