"""``gaitforge sweep --vary`` and ``walk --model`` end to end, for both families.

The engine's own tests (kill/resume, Dask, workers) use a toy function; these run the real
point functions through the command line and check them against a direct library call.
"""

import io
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from gaitforge.cli import main
from gaitforge.oscillation.natural_oscillation import natural_oscillation
from gaitforge.oscillation.optimal_gait import optimal_gait
from gaitforge.oscillation.params import make_params


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def points_of(folder):
    return {json.loads(p.read_text())["key"]: json.loads(p.read_text()) for p in Path(folder, "points").glob("*.json")}


def test_oscillation_vary_matches_direct_calls_and_resumes(tmp_path):
    out = tmp_path / "s"
    argv = ["sweep", "--model", "four-link", "--vary", "m2=10:30:3", "--workers", "1", "--out", str(out), "--json",
            "--quiet"]
    code, text, _ = run_cli(argv)
    assert code == 0
    payload = json.loads(text)
    assert payload["computed"] == 3 and payload["complete"]
    for rec in payload["points"]:
        p = make_params("four-link", {"m2": rec["point"]["m2"]})
        # independent route: the library called directly, not through the TOML text round trip
        assert rec["result"]["omega_n"] == pytest.approx(natural_oscillation(p).omega_n, rel=1e-12)
        assert rec["result"]["cost"] == pytest.approx(optimal_gait(p).cost, rel=1e-9)
    code, text, _ = run_cli(argv)
    again = json.loads(text)
    assert code == 0 and again["skipped"] == 3 and again["computed"] == 0
    assert again["points"] == payload["points"]


def test_vary_rejects_a_different_grid_in_the_same_folder(tmp_path):
    out = str(tmp_path / "s")
    first = ["sweep", "--model", "two-link", "--vary", "k_o=50:60:2", "--workers", "1", "--out", out, "--quiet"]
    assert run_cli(first)[0] == 0
    code, _, err = run_cli(["sweep", "--model", "two-link", "--vary", "k_o=50:70:2", "--workers", "1", "--out", out])
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_vary_point_without_natural_oscillation_is_a_failed_point_exit_1(tmp_path):
    # a stiff ground spring (gamma = 5e5 N/m) makes sigma < 0: no natural oscillation there
    # (checked by `gaitforge natural two-link --set gamma=500000`); the other point is stored
    code, text, err = run_cli(["sweep", "--model", "two-link", "--vary", "gamma=5000:500000:2",
                               "--workers", "1", "--out", str(tmp_path / "s"), "--json", "--quiet"])
    payload = json.loads(text)
    statuses = {r["key"]: r["status"] for r in payload["points"]}
    assert code == 1 and statuses == {"gamma=5000": "ok", "gamma=500000": "failed"}
    failed = next(r for r in payload["points"] if r["status"] == "failed")
    assert "sigma" in failed["error"] and "1 point(s) failed" in err


def test_killed_cli_sweep_reruns_to_the_uninterrupted_result(tmp_path):
    argv = ["-m", "gaitforge", "sweep", "--model", "two-link", "--vary", "k_o=40:120:24", "--workers", "1", "--quiet"]
    ref = tmp_path / "ref"
    subprocess.run([sys.executable, *argv, "--out", str(ref)], check=True, capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, *argv, "--out", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and len(list(killed.glob("points/*.json"))) < 3:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    survivors = len(list((killed / "points").glob("*.json")))
    assert 3 <= survivors < 24, "the kill must land mid-sweep for this test to mean anything"
    subprocess.run([sys.executable, *argv, "--out", str(killed)], check=True, capture_output=True)
    a, b = points_of(ref), points_of(killed)
    assert len(list((killed / "points").glob("*.json"))) == 24 and a == b
    assert not list(killed.rglob(".tmp-*"))


def test_dask_scheduler_gives_the_local_result(tmp_path):
    distributed = pytest.importorskip("distributed")
    argv = ["sweep", "--model", "two-link", "--vary", "k_o=50:100:4", "--quiet", "--json"]
    code, local, _ = run_cli([*argv, "--workers", "1", "--out", str(tmp_path / "local")])
    assert code == 0
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        code, remote, _ = run_cli([*argv, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")])
    assert code == 0
    strip = lambda t: [(r["key"], r["result"]) for r in json.loads(t)["points"]]  # noqa: E731
    assert strip(local) == strip(remote)


def test_walking_vary_point_equals_a_direct_solve(tmp_path):
    from gaitforge.walking.continuation import solve_gait
    from gaitforge.walking.problem import GaitProblem

    code, text, _ = run_cli(["sweep", "--vary", "speed=12:12:1", "--no-liftoff", "--nodes", "6", "--workers", "1",
                             "--out", str(tmp_path / "w"), "--json", "--quiet"])
    assert code == 0
    rec = json.loads(text)["points"][0]
    direct = solve_gait(GaitProblem(speed=12.0, liftoff=False, nodes=(6, 2)))
    assert rec["result"]["cost_per_m"] == pytest.approx(direct.cost_per_m, rel=1e-6)


def test_walk_model_file_equals_builtin(tmp_path):
    """A model file a hair off Table 1 (torso 1e-9 kg heavier) is not taken for the built-in
    biped (``cli.walking.builtin_or``), so it walks through the model path: the same gait."""
    from gaitforge.modelfile import dump_model, resolve_multibody_model

    near = tmp_path / "near_five_link.toml"
    near.write_text(dump_model(resolve_multibody_model("five_link", {"torso_mass": 20.0 + 1e-9})))
    common = ["walk", "--no-liftoff", "--nodes", "6", "--no-mesh-refine", "--json"]
    c1, builtin, _ = run_cli(common)
    c2, from_file, _ = run_cli([*common, "--model", str(near)])
    assert c1 == c2 == 0
    assert json.loads(from_file)["cost_per_m"] == pytest.approx(json.loads(builtin)["cost_per_m"], rel=1e-6)


def test_walk_with_a_heavier_torso_costs_more(tmp_path):
    from gaitforge.modelfile import dump_model, resolve_multibody_model

    common = ["walk", "--no-liftoff", "--nodes", "6", "--no-mesh-refine", "--json"]
    heavy = tmp_path / "heavy_torso.toml"
    heavy.write_text(dump_model(resolve_multibody_model("five_link", {"torso_mass": 30.0})))
    _, light_text, _ = run_cli(common)
    code, heavy_text, _ = run_cli([*common, "--model", str(heavy)])
    assert code == 0 and json.loads(heavy_text)["cost_per_m"] > json.loads(light_text)["cost_per_m"]


@pytest.mark.parametrize("argv", [
    ["sweep", "--model", "two-link"],
    ["sweep", "--vary", "k_o=1:2:0", "--model", "two-link"],
    ["sweep", "--vary", "k_o=50:60:2", "--model", "two-link", "--workers", "0"],
    ["sweep", "--vary", "k_o=50:60:2", "--model", "two-link", "--set", "m=3"],
    ["sweep", "--vary", "k_o=50:60:2", "--model", "no_such_model"],
    ["walk", "--model", "compass_gait", "--sequence", "heel-toe"],  # it walks, but has no heels
    ["walk", "--model", "four-link"],
])
def test_bad_sweep_and_model_input_is_one_line_exit_2(argv):
    code, _, err = run_cli(argv)
    assert code == 2 and len(err.strip().splitlines()) == 1
