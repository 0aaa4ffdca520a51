"""The package skeleton: CLI discovery, exit codes, atomic output."""

import json
import subprocess
import sys

import pytest

from gaitforge import io
from gaitforge.cli import main
from gaitforge.cli._common import parse_overrides
from gaitforge.errors import InputError


def test_cli_without_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().out


def test_unknown_command_exits_2():
    assert main(["no-such-command"]) == 2


@pytest.mark.parametrize("bad", ["k_o", "=3", "k_o=abc", "k_o=nan", "k_o=inf"])
def test_bad_override_is_input_error(bad):
    with pytest.raises(InputError):
        parse_overrides([bad])


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.json"
    with pytest.raises(RuntimeError):
        with io.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_write_json_roundtrip_numpy(tmp_path):
    import numpy as np

    p = io.write_json(tmp_path / "r.json", {"a": np.arange(3), "b": np.float64(2.5), "c": 1 + 2j})
    assert json.loads(p.read_text()) == {"a": [0, 1, 2], "b": 2.5, "c": {"real": 1.0, "imag": 2.0}}


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "gaitforge", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and "gaitforge" in out.stdout
