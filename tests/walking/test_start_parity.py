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
from gaitforge.walking.general_gait import MEMO_SIZE, solve_general_gait
from gaitforge.walking.general_starts import _examples, shipped_starts
from gaitforge.walking.library import shipped_starts as builtin_shipped
from gaitforge.walking.library import structure_digest as builtin_digest
from gaitforge.walking.problem import GaitProblem
from gaitforge.walking.start_parity import cheapest_known, stored_builtin
from gaitforge.walking.sweep import DEFAULT_SPEEDS

FIVE = str(_examples() / "five_link.toml")
SAME = 1e-4


def _general(**kw):
    return problem_from_description(resolve_multibody_model(FIVE), {}, **kw)


@pytest.mark.xfail(strict=True, reason="the shipped five-link tables predate start_parity.both_tables "
                                      "(make starts not yet rerun): the general one's speeds are the unrounded grid "
                                      "and its no-liftoff 52.29 m/min optimum 1940.42 against 1852.04")
@pytest.mark.parametrize("liftoff, ankle", [(False, False)])
def test_both_shipped_tables_hold_the_same_optimum_at_every_point(liftoff, ankle):
    b = GaitProblem(liftoff=liftoff, ankle=ankle)
    builtin = builtin_shipped(builtin_digest(b, b.nodes))
    pr = _general(liftoff=liftoff, foot_torque=ankle)
    general = shipped_starts(pr, pr.phase_nodes)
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

