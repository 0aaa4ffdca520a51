"""The robust optima of docs/closed_loop.md ("Robust optima"): the page shows the block
docs/make_robust_optima.py last wrote, and the walking problem's optional bounds hold at the
optimum when the swing foot is re-simulated (control.landing_check integrates every
single-support interval again from its knot: a motion of the model, not the collocation
polynomial), so the check does not read the bounded collocation variables themselves."""

import json
from pathlib import Path

import pytest

from doc_numbers import docs_script
from gaitforge.cache import Cache
from gaitforge.control import reference
from gaitforge.control.landing_check import resimulated_swing
from gaitforge.walking.library import GaitLibrary
from gaitforge.walking.optional_bounds import solve_from_unbounded
from gaitforge.walking.problem import GaitProblem, WalkingBounds

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"


def _generator():
    return docs_script("make_robust_optima")


def test_the_page_shows_the_last_generated_robust_block():
    gen = _generator()
    block = gen.generated_block((ROOT / "docs" / "closed_loop.md").read_text())
    snap = json.loads(gen.SNAPSHOT.read_text())
    assert block and block == snap["block"]
    assert snap["settings"] == {str(k): list(v) for k, v in gen.SETTINGS.items()}


def _solve(speed, **bounds):
    problem = GaitProblem(speed=speed, bounds=WalkingBounds(**bounds))
    return solve_from_unbounded(problem, mesh_tol=None, library=GaitLibrary(Cache.default(no_cache=True)))


@pytest.mark.slow  # two NLP builds and solves (3 s idle, 30 s loaded); the shipped files' test is fast
def test_a_touchdown_speed_bound_is_active_on_the_re_simulated_foot(model):
    # 50 m/min on the coarse mesh (10 + 4 intervals), from the stored start: the unbounded
    # optimum lands tangentially (re-simulated speed ~0), the bounded one at the bound
    sol, free = _solve(50.0, touchdown_speed_min=0.1)
    assert sol.success and free.success
    bounded = resimulated_swing(reference.from_solution(sol), model)
    unbounded = resimulated_swing(reference.from_solution(free), model)
    assert abs(unbounded.touchdown_speed) < 0.02
    # tolerance: the re-integration of the last interval differs from its collocation by the
    # discretisation error, 14 % of the speed on this coarse mesh (1.5 % on the 15 + 6 mesh of
    # the shipped robust optimum, the test below)
    assert 0.1 * 0.8 <= bounded.touchdown_speed <= 0.1 * 1.1
    assert free.cost_per_m < sol.cost_per_m < 1.03 * free.cost_per_m


@pytest.mark.slow  # as above
def test_a_clearance_bound_lifts_the_re_simulated_foot(model):
    sol, free = _solve(12.0, swing_clearance_min=0.002)
    assert sol.success and free.success
    bounded = resimulated_swing(reference.from_solution(sol), model)
    unbounded = resimulated_swing(reference.from_solution(free), model)
    # between the knots the foot may dip under the profile (the bound is imposed at the knots):
    # at least half of it on this coarse mesh (0.78 on the 15 + 6 mesh, the test below);
    # without the bound the foot passes within a few per cent of 2 mm of the floor at mid-swing
    assert bounded.clearance_ratio(0.002) > 0.5 > 0.1 > unbounded.clearance_ratio(0.002)
    assert free.cost_per_m < sol.cost_per_m < 1.05 * free.cost_per_m


@pytest.mark.parametrize("speed, name", [(12, "swing_clearance_min"), (50, "touchdown_speed_min")])
def test_the_shipped_robust_optima_hold_their_bounds(speed, name, model):
    d = json.loads((DATA / f"gait{speed}_robust.json").read_text())
    value = d["optional_bounds"][name]
    check = resimulated_swing(reference.from_dict(d), model)
    if name == "touchdown_speed_min":
        assert 0.95 * value <= check.touchdown_speed <= 1.1 * value
    else:
        assert check.clearance_ratio(value) > 0.7


@pytest.mark.parametrize("speed", [50])
def test_the_snapshot_costs_of_the_robust_optima_are_what_the_code_computes(speed, model):
    # rel 2e-3 as in test_closed_loop_doc.py (Simpson's rule on the adaptive solver's samples);
    # one speed (20 steps take seconds): a changed controller moves both
    from gaitforge.control import design as ds
    from gaitforge.control.execution import execute, reference_start
    from gaitforge.control.loop import ClosedLoop
    from gaitforge.control.measures import measure

    gen = _generator()
    snap = json.loads(gen.SNAPSHOT.read_text())
    label = f"{speed} robust {len(gen.SETTINGS[speed]) - 1}"
    ref = reference.load(DATA / f"gait{speed}_robust.json")
    assert snap["runs"][label]["solve"]["cost"] == pytest.approx(ref.cost_per_m, rel=1e-12)
    loop = ClosedLoop(ds.design_controller(ref, model), model)
    m = measure(execute(loop, *reference_start(ref), steps=20, record=False), loop.design.planned)
    assert m.steps_completed == snap["runs"][label]["closed_loop"]["steps"] == 20
    assert m.cost_per_m_measured == pytest.approx(snap["runs"][label]["closed_loop"]["measured"], rel=2e-3)
