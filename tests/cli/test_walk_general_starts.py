"""``gaitforge walk`` and ``gaitforge sweep`` on the general path start from the shipped stored
starts (gaitforge.walking.general_starts) where they fit, and say so."""

import json

import pytest

from gaitforge.cli import main

FIVE = "src/gaitforge/examples/five_link.toml"


def test_the_general_walk_starts_from_the_stored_starts(capsys):
    argv = ["walk", "--model", FIVE, "--general", "--speed", "12", "--no-mesh-refine", "--json", "--no-cache"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    # the search's optimum on (10, 4) (docs/own_biped.md, both paths: 505.81)
    assert d["start"] == "stored start" and d["success"]
    assert d["cost_per_m"] == pytest.approx(505.81, rel=1e-4)


def test_the_general_sweep_confirms_a_stored_point(capsys):
    argv = ["sweep", "--model", "src/gaitforge/examples/seven_link.toml", "--speeds", "50", "--quiet", "--json"]
    assert main(argv) == 0
    row = json.loads(capsys.readouterr().out)["rows"][0]
    assert row["success"] and row["iterations"] <= 10   # primal-dual from its own stored optimum
