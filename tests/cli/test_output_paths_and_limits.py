"""Output locations, a full disk, sizes and parameter domains: one line, exit 2, no partial file."""

import contextlib
import subprocess
import time

import pytest
from harness import leftovers

from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.io import atomic_path, save_npz
from gaitforge.oscillation.params import DOMAINS, make_params


def _one_line_error(capsys, argv, code=2):
    assert main(argv) == code
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert err and "\n" not in err and "Traceback" not in err, cap.err
    return err


UNWRITABLE = ["/proc/x.npz", "/proc/nope/x.npz", "/dev/null/x.npz"]


@pytest.mark.alone
@pytest.mark.parametrize("target", UNWRITABLE)
def test_unwritable_simulation_output_fails_before_the_simulation(capsys, target):
    argv = ["simulate", "four-link", "--duration", "600", "--knee", "restoring", "--out", target]
    # refused once untimed (simulate keeps nothing between runs), so that the bound is on the
    # command's own work, not on its first imports (seconds on a loaded machine)
    _one_line_error(capsys, argv)
    t0 = time.perf_counter()
    # 600 s with the knee cap would integrate for about 20 s: the refusal must come first
    err = _one_line_error(capsys, argv)
    assert time.perf_counter() - t0 < 3.0
    assert err.startswith(f"gaitforge simulate: error: cannot write {target}")


def test_output_that_is_a_folder_is_refused(capsys, tmp_path):
    err = _one_line_error(capsys, ["simulate", "two-link", "--out", str(tmp_path)])
    assert "it is a directory" in err


@pytest.mark.alone
@pytest.mark.parametrize("argv", [["calibrate", "--out", "/proc/c.json"], ["reproduce", "--quick", "--out", "/proc/r"]])
def test_other_output_flags_fail_before_any_work(capsys, argv):
    t0 = time.perf_counter()
    _one_line_error(capsys, argv)
    assert time.perf_counter() - t0 < 3.0


@contextlib.contextmanager
def _small_tmpfs(folder, size="64k"):
    folder.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], check=True,
                       capture_output=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"cannot mount a small tmpfs to fill (needs root with CAP_SYS_ADMIN): {exc}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


def test_a_full_disk_while_writing_is_one_line_and_no_partial_file(capsys, tmp_path):
    with _small_tmpfs(tmp_path / "disk") as disk:
        # 5 s at 500 Hz: 2 501 samples x 9 rows of float64 = 180 kB, more than the 64 kB disk
        err = _one_line_error(capsys, ["simulate", "two-link", "--duration", "5", "--out", str(disk / "q.npz")])
        assert err == f"gaitforge simulate: error: cannot write {disk / 'q.npz'}: No space left on device"
        assert leftovers(disk) == []


def test_an_interrupted_write_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(tmp_path / "a.npz") as tmp:
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert leftovers(tmp_path) == []
    save_npz(tmp_path / "b.npz", x=[1.0])
    assert leftovers(tmp_path) == ["b.npz"]


@pytest.mark.parametrize("duration", ["1e12", "601", "inf", "nan", "0", "-1"])
def test_simulation_length_is_bounded(capsys, duration):
    err = _one_line_error(capsys, ["simulate", "four-link", "--duration", duration])
    assert "--duration must be a number of seconds in (0, 600]" in err


# each parameter just outside its physical domain, on both sides
OUTSIDE = [(name, value) for name, d in DOMAINS.items()
           for value in ((-1e-3 if d.closed_low else d.low), d.high * 1.01 + 1e-9)]


@pytest.mark.parametrize("name,value", OUTSIDE, ids=[f"{n}={v:g}" for n, v in OUTSIDE])
def test_every_parameter_is_checked_against_its_domain(capsys, name, value):
    model = "two-link" if name == "m" else "four-link"
    err = _one_line_error(capsys, ["natural", model, "--set", f"{name}={value!r}"])
    assert f"parameter {name}=" in err and DOMAINS[name].reason in err


def test_the_amplitude_of_100_rad_is_refused(capsys):
    err = _one_line_error(capsys, ["natural", "four-link", "--set", "alpha=100"])
    assert "alpha=100.0 is outside (0, 1.571] rad" in err


@pytest.mark.parametrize("name", sorted(DOMAINS))
def test_domain_bounds_are_accepted(name):
    """The bounds are inclusive where documented: the largest value builds (where the model allows)."""
    d = DOMAINS[name]
    model = "two-link" if name == "m" else "four-link"
    if name in ("b", "l", "eps"):  # coupled to other parameters (b <= l/2), checked below
        return
    assert getattr(make_params(model, {name: d.high}), name) == d.high
    if d.closed_low:
        assert getattr(make_params(model, {name: d.low}), name) == d.low


def test_thigh_mass_position_is_on_the_thigh():
    with pytest.raises(InputError, match="must not exceed the thigh length"):
        make_params("four-link", {"b": 0.6, "l": 1.0})


def test_the_documented_domains_are_the_checked_ones():
    from pathlib import Path

    doc = (Path(__file__).parents[2] / "docs" / "khan_chen.md").read_text()
    for name, d in DOMAINS.items():
        row = f"| `{name}` | {'[' if d.closed_low else '('}{d.low:g}, {d.high:.4g}] | {d.unit} | {d.reason} |"
        assert row in doc, row


LONG = "x" * 300  # longer than any file system's NAME_MAX (255)


@pytest.mark.parametrize("argv", [
    ["walk", "--model", LONG + ".toml"],
    ["sweep", "--save", LONG + ".json"],
    ["passive", LONG + ".toml", "--slope", "0.01"],
    ["natural", LONG + ".toml"],
    ["models", "--show", LONG + ".toml"],
    ["stability", LONG + ".json"],
    ["execute", LONG + ".json"],
    ["simulate", "four-link", "--out", LONG + ".npz"],
    ["reproduce", "--out", LONG],
], ids=lambda a: a[0])
def test_a_file_name_too_long_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
