"""``gaitforge walk --model FILE --execute N`` runs the general path's gait in closed loop."""

import json

from gaitforge.cli import main


def test_compass_walk_executes_straight_after_the_solve(capsys):
    code = main(["walk", "--model", "src/gaitforge/examples/compass_gait.toml", "--speed", "12",
                 "--execute", "3", "--no-mesh-refine", "--json", "--no-cache"])
    out = capsys.readouterr().out
    decoder = json.JSONDecoder()
    walk, end = decoder.raw_decode(out)
    run, _ = decoder.raw_decode(out[end:].lstrip())
    assert code == 0 and walk["success"] and run["steps_completed"] == 3 and not run["fell"]
    assert abs(run["cost_per_m_measured"] / run["cost_per_m_planned"] - 1) < 0.05
