"""docs/closed_loop.md is not stale: its generated block is the one docs/make_closed_loop.py last
wrote (with the snapshot beside it), and the snapshot's closed-loop costs are what the code
computes now (20 steps of each shipped optimum, the main table of the page)."""

import json
from pathlib import Path

import pytest

from doc_numbers import docs_script

ROOT = Path(__file__).resolve().parents[2]
SNAPSHOT = Path(__file__).parent / "data" / "closed_loop_snapshot.json"


def _generator():
    return docs_script("make_closed_loop")


def test_the_page_shows_the_last_generated_block():
    gen = _generator()
    block = gen.generated_block((ROOT / "docs" / "closed_loop.md").read_text())
    assert block and block == json.loads(SNAPSHOT.read_text())["block"]


@pytest.mark.parametrize("key, bound", [("12", 0.10), ("12_fine", 0.01), ("50", 0.05), ("_compass12", 0.01)])
def test_the_snapshot_costs_are_what_the_code_computes(key, bound, model):
    # the cost is Simpson's rule on the adaptive solver's samples: it moves by ~0.1 % with the
    # step sequence (round-off across machines), hence rel 2e-3; a change of the controller
    # or the kernel that moves it more makes the page stale (rerun docs/make_closed_loop.py).
    # bound: the measured excess over the optimum's cost this page documents (the coarse
    # 12 m/min optimum's collocation error; the 45+18 mesh and the compass gait walk within 1 %).
    from gaitforge.control import design as ds
    from gaitforge.control import reference
    from gaitforge.control.execution import execute, reference_start
    from gaitforge.control.loop import ClosedLoop
    from gaitforge.control.measures import measure
    from gaitforge.models import compass_gait

    if key == "_compass12":  # the compass gait of the general walking problem ("phase_data")
        model = compass_gait()
    ref = reference.load(SNAPSHOT.parent / f"gait{key}.json")
    loop = ClosedLoop(ds.design_controller(ref, model), model)
    m = measure(execute(loop, *reference_start(ref), steps=20, record=False), loop.design.planned)
    snap = json.loads(SNAPSHOT.read_text())["runs"][key]
    assert m.steps_completed == snap["steps_completed"] == 20
    assert m.cost_per_m_measured == pytest.approx(snap["cost_per_m_measured"], rel=2e-3)
    assert -0.005 < m.cost_per_m_measured / m.cost_per_m_planned - 1 < bound
