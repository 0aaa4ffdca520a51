"""``gaitforge walk --model FILE --execute N`` runs the general path's gait in closed loop."""

import json

from gaitforge.cli import main


def test_compass_walk_executes_straight_after_the_solve(capsys):
    code = main(["walk", "--model", "src/gaitforge/examples/compass_gait.toml", "--speed", "12",
                 "--execute", "3", "--no-mesh-refine", "--json", "--no-cache"])
    # one JSON document: the gait's summary with the execution under "execution"
    walk = json.loads(capsys.readouterr().out)
    run = walk["execution"]
    assert code == 0 and walk["success"] and run["steps_completed"] == 3 and not run["fell"]
    assert abs(run["cost_per_m_measured"] / run["cost_per_m_planned"] - 1) < 0.05


def test_the_seven_link_walk_executes_its_heel_toe_gait(capsys, monkeypatch):
    # gaitforge walk --model seven_link.toml --execute: the per-phase law, one JSON document; the
    # stride map's multipliers (a minute and more; tests/control/test_sequence_execution.py
    # checks them) are left out here
    from gaitforge.control import sequence_trial

    monkeypatch.setattr(sequence_trial, "sequence_multipliers", lambda *a, **k: None)
    code = main(["walk", "--model", "src/gaitforge/examples/seven_link.toml", "--speed", "12",
                 "--execute", "3", "--json", "--no-cache"])
    walk = json.loads(capsys.readouterr().out)
    run = walk["execution"]
    assert code == 0 and walk["sequence"] == "heel-toe" and run["steps_completed"] == 3 and not run["fell"]
    assert abs(run["cost_per_m_measured"] / run["cost_per_m_planned"] - 1) < 0.05


def test_a_model_files_gait_is_remembered(tmp_path, monkeypatch, capsys):
    """The general path reports its transcription build time; the same command again answers
    from the cache with the same numbers (and the same saved gait), marked remembered."""
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path / "cache"))
    argv = ["walk", "--model", "src/gaitforge/examples/compass_gait.toml", "--speed", "12",
            "--no-mesh-refine", "--json"]
    docs = []
    for i in range(2):
        assert main([*argv, "--save", str(tmp_path / f"g{i}.json")]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    # (0 when an earlier test in this process built the transcription already)
    assert docs[0]["start"] == "search" and docs[0]["build_time_s"] >= 0
    assert docs[1]["start"] == "remembered"
    assert {k: v for k, v in docs[0].items() if k != "start"} == {k: v for k, v in docs[1].items() if k != "start"}
    saved = [json.loads((tmp_path / f"g{i}.json").read_text()) for i in range(2)]
    assert saved[0]["phases"] == saved[1]["phases"]
    assert main([*argv, "--no-cache"]) == 0 and json.loads(capsys.readouterr().out)["start"] == "search"
