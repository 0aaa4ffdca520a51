"""CLI: JSON keys, readable output, one-line errors with exit code 2."""

import json

import pytest

from gaitforge.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_natural_json(capsys):
    d = _json(capsys, ["natural", "four-link", "--json"])
    assert {"omega_n", "beta_n"} <= d.keys()
    assert d["beta_n"] == pytest.approx(0.61, abs=0.03)


def test_optimal_json_keys_and_set(capsys):
    d = _json(capsys, ["optimal", "two-link", "--json", "--set", "k_o=100"])
    assert {"omega_n", "beta_n", "omega_o", "beta_o", "cost"} <= d.keys()
    assert d["params"]["k_o"] == 100.0
    # Table III, two-link k_o = 100: paper 13.40 (grid value); 1 % tolerance on the continuous value
    assert d["omega_o"] == pytest.approx(13.40, rel=0.01)
    d = _json(capsys, ["optimal", "four-link", "--json", "--objective", "torque-rate", "--mu", "0.5"])
    assert d["objective"] == "torque-rate" and d["beta_o"] == pytest.approx(0.61, abs=0.03)


def test_simulate_json(capsys, tmp_path):
    out = tmp_path / "q.npz"
    d = _json(capsys, ["simulate", "two-link", "--duration", "1", "--json", "--out", str(out)])
    assert {"omega_n", "omega_dominant", "status"} <= d.keys() and out.exists()


def test_readable_default(capsys):
    assert main(["natural", "two-link"]) == 0
    assert "omega_n" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["natural", "three-link"],
        ["natural", "two-link", "--set", "m=-1"],
        ["natural", "four-link", "--set", "m2=-20"],
        ["natural", "two-link", "--set", "l=0"],
        ["natural", "two-link", "--set", "alpha=nan"],
        ["natural", "two-link", "--set", "alpha=0"],
        ["natural", "two-link", "--set", "alpha=-0.3"],
        ["natural", "two-link", "--set", "zeta=1"],
        ["optimal", "two-link", "--objective", "energy"],
        ["optimal", "two-link", "--mu", "-1"],
        ["simulate", "two-link", "--duration", "0"],
        # no real eigenpair of the required shape (contact spring overwhelms gravity and springs)
        ["natural", "two-link", "--set", "gamma=1e5", "--set", "g_o=0.1", "--set", "k_o=0.001"],
        ["natural", "four-link", "--set", "gamma=1e6", "--set", "g_o=0.1", "--set", "k_o=0.001"],
        ["simulate", "four-link", "--set", "gamma=1e6", "--set", "g_o=0.1", "--set", "k_o=0.001"],
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
