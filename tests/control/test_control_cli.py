"""gaitforge execute: bad input is one line and exit 2; a controller file runs like the gait."""

import json
from pathlib import Path

import numpy as np
import pytest

from gaitforge.cli import main

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["execute", "/nonexistent/g.json"], "cannot read"),
        (["execute", str(DATA / "gait50.json"), "--push", "abc"], "--push"),
        (["execute", str(DATA / "gait50.json"), "--steps", "0"], "--steps"),
        (["execute", str(DATA / "gait50.json"), "--push=-1@3:d1.5"], "--push"),
        (["execute", str(DATA / "gait50.json"), "--push=-1@3:dx"], "--push"),
        (["execute", str(DATA / "gait50.json"), "--animation", "/proc/nope/a.gif"], "cannot write"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]


def test_push_syntax():
    from gaitforge.control.trial import parse_push

    assert parse_push("-1@3") == (-1.0, 3, 0.5, "single")
    assert parse_push("0.5@2:0.3") == (0.5, 2, 0.3, "single")
    assert parse_push("-1@4:d0.25") == (-1.0, 4, 0.25, "double")


def test_a_falling_gait_exits_1_and_says_why(tmp_path, capsys):
    # a 30 N s backward push in step 1 is far beyond the margin (docs/closed_loop.md)
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "execute",
                str(DATA / "gait12.json"),
                "--steps",
                "4",
                "--no-multipliers",
                "--json",
                "--push=-30@1",
                "--save",
                str(out),
            ]
        )
        == 1
    )
    d = json.loads(out.read_text())
    assert d["fell"] and d["steps_completed"] < 4 and d["fall_reason"]
    assert "fell after" in capsys.readouterr().err


def test_exported_controller_executes_like_the_gait(tmp_path):
    ctl = tmp_path / "c.json"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert (
        main(
            [
                "execute",
                str(DATA / "gait50.json"),
                "--steps",
                "2",
                "--no-multipliers",
                "--export-controller",
                str(ctl),
                "--save",
                str(a),
            ]
        )
        == 0
    )
    assert main(["execute", str(ctl), "--steps", "2", "--no-multipliers", "--save", str(b)]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["cost_per_m_measured"] == pytest.approx(db["cost_per_m_measured"], rel=1e-9)


def test_stability_reports_open_and_closed_loop_multipliers(capsys):
    # the optimum alone is unstable (the torso falls within a step); under the default
    # controller every stride-map multiplier is inside the unit circle at a fixed point
    # (also the closed-loop stability check of the control package: measures.multipliers)
    assert main(["stability", str(DATA / "gait50.json"), "--controller", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["max_abs_eigenvalue"] > 1.0 and not d["stable"]
    c = d["closed_loop"]
    assert c["stable"] and c["max_abs_eigenvalue"] < 1.0 and c["residual"] < 1e-3
    assert len(c["eigenvalues"]) == 10
    assert max(abs(complex(*z)) for z in c["eigenvalues"]) == pytest.approx(c["max_abs_eigenvalue"])


def test_the_compass_gait_and_the_seven_link_heel_toe_gait_execute(capsys, tmp_path):
    # the compass gait (general walking problem, instantaneous transfer) walks on the five-link
    # controller's laws; the seven-link biped's heel-toe gait (gaitforge walk --model
    # src/gaitforge/examples/seven_link.toml --speed 12 --save) on the per-phase law of
    # control.sequence_execution, reported the same way; its exports are refused in one line
    # (its perturbations: tests/control/test_sequence_robustness.py)
    out = tmp_path / "c.json"
    argv = ["execute", str(DATA / "gait_compass12.json"), "--steps", "3", "--no-multipliers", "--save", str(out)]
    assert main(argv) == 0
    d = json.loads(out.read_text())
    assert d["steps_completed"] == 3 and not d["fell"]
    argv = ["execute", str(DATA / "gait_seven12.json"), "--steps", "3", "--no-multipliers", "--save", str(out)]
    assert main(argv) == 0
    d = json.loads(out.read_text())
    assert d["steps_completed"] == 3 and not d["fell"]
    assert abs(d["step_length_measured"] / d["step_length_planned"] - 1) < 0.01
    capsys.readouterr()
    table = str(tmp_path / "t.csv")
    assert main(["execute", str(DATA / "gait_seven12.json"), "--steps", "3", "--export-table", table]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--export-table" in err[0] and "not implemented" in err[0]


def test_a_gait_the_gains_do_not_stabilise_exits_1_with_its_multipliers(monkeypatch, capsys, tmp_path):
    # no shipped optimum is unstable under the default gains (the compass gait's largest
    # multiplier, 0.95, is its zero dynamics' and barely moves with the gains), so the stride
    # map is replaced by one with |λ| = 1.2: the walk completes, the command says why it
    # failed, exit 1, and the saved result holds the multipliers
    from gaitforge.control import trial

    monkeypatch.setattr(trial, "closed_loop_multipliers", lambda *a, **k: (np.array([1.2, 0.1]), None, 0.0))
    out = tmp_path / "r.json"
    assert main(["execute", str(DATA / "gait50.json"), "--steps", "2", "--json", "--save", str(out)]) == 1
    err = capsys.readouterr().err
    assert "not stabilised by the default gains (max |lambda| = 1.200 >= 1)" in err
    d = json.loads(out.read_text())
    assert not d["fell"] and d["max_abs_multiplier"] == 1.2 and d["multipliers"][0] == [1.2, 0.0]


def test_the_seven_link_30_m_min_walk_solved_gait_executes(capsys):
    # the gait `gaitforge walk --model src/gaitforge/examples/seven_link.toml --speed 30
    # --execute 2 --json` solves and walks (that command takes minutes; its execution half is
    # this one, on the gait the same command saved): one JSON document, two steps, no fall
    argv = ["execute", str(DATA / "gait_seven30_walk.json"), "--steps", "2", "--no-multipliers", "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["steps_completed"] == 2 and not d["fell"] and d["fall_reason"] == ""
    assert abs(d["cost_per_m_measured"] / d["cost_per_m_planned"] - 1) < 0.02
