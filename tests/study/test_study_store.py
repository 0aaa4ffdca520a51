"""Result folder and in-process execution: resume, manifest checks, failures, collect, lock."""

from __future__ import annotations

import functools
import json
import math

import pytest

from gaitforge.errors import InputError
from gaitforge.study import collect, lock_folder, parse_grid, read_manifest, run_sweep
from gaitforge.study.demo import damped_oscillator, damped_oscillator_exact

GRID = ["omega=1:3:3", "zeta=0:0.2:3"]


def flaky(point, marker):
    """Fails at x = 2 until ``marker`` exists: stands in for a solver that fails once."""
    if point["x"] == 2 and not marker.exists():
        raise RuntimeError("no convergence\n  after 3 restarts")
    return {"y": point["x"] ** 2}


def test_demo_function_matches_the_closed_form():
    # The toy the sweep tests rely on is itself checked against the analytic solution; the
    # 1e-8 tolerance is loose against rtol = 1e-10 over ~1.6 periods (error grows with t).
    for omega, zeta in [(1.0, 0.0), (3.0, 0.2), (2.0, 0.7)]:
        r = damped_oscillator({"omega": omega, "zeta": zeta})
        x, v = damped_oscillator_exact(omega, zeta, 10.0)
        assert r["x"] == pytest.approx(x, abs=1e-8) and r["v"] == pytest.approx(v, abs=1e-8)


def test_fresh_run_then_rerun_skips_everything(tmp_path):
    grid = parse_grid(GRID)
    seen = []
    summary = run_sweep(damped_oscillator, grid, tmp_path, workers=1,
                        progress=lambda r, d, t: seen.append((r.key, d, t)))
    assert (summary.total, summary.skipped, summary.computed, summary.failed) == (9, 0, 9, 0)
    assert summary.complete
    assert [d for _, d, _ in seen] == list(range(1, 10)) and {t for *_, t in seen} == {9}
    files = sorted(p.name for p in (tmp_path / "points").iterdir())
    assert files == sorted(f"{p.key}.json" for p in grid.points())
    before = {f: (tmp_path / "points" / f).read_bytes() for f in files}

    again = run_sweep(damped_oscillator, grid, tmp_path, workers=1,
                      progress=lambda *a: pytest.fail("re-evaluated"))
    assert (again.skipped, again.computed, again.failed) == (9, 0, 0)
    assert {f: (tmp_path / "points" / f).read_bytes() for f in files} == before

    records = collect(tmp_path)
    assert [r.index for r in records] == list(range(9))
    assert [r.key for r in records] == [p.key for p in grid.points()]
    assert all(r.status == "ok" for r in records)
    assert records[5].point == {"omega": 2.0, "zeta": 0.2}
    assert records[5].result == damped_oscillator({"omega": 2.0, "zeta": 0.2})
    manifest = read_manifest(tmp_path)
    assert manifest["function"] == "gaitforge.study.demo:damped_oscillator" and manifest["size"] == 9


def test_partial_folder_is_completed_without_recomputing(tmp_path):
    grid = parse_grid(GRID)
    run_sweep(damped_oscillator, grid, tmp_path, workers=1)
    removed = sorted((tmp_path / "points").iterdir())[::3]
    for p in removed:
        p.unlink()
    (tmp_path / "points" / ".tmp-abc123.json").write_text('{"half": ')  # a killed write
    assert [r.status for r in collect(tmp_path)].count("pending") == len(removed)
    computed = []
    summary = run_sweep(damped_oscillator, grid, tmp_path, workers=1,
                        progress=lambda r, d, t: computed.append(r.key))
    assert sorted(f"{k}.json" for k in computed) == sorted(p.name for p in removed)
    assert summary.skipped == 9 - len(removed) and summary.complete
    assert not list(tmp_path.rglob(".tmp-*"))


def test_failed_point_is_recorded_and_retried(tmp_path):
    grid = parse_grid(["x=1:3:3"])
    marker = tmp_path / "fixed"
    fn = functools.partial(flaky, marker=marker)
    first = run_sweep(fn, grid, tmp_path / "out", workers=1)
    assert (first.computed, first.failed) == (2, 1) and not first.complete
    assert first.failures == (("x=2", "RuntimeError: no convergence after 3 restarts"),)
    stored = json.loads((tmp_path / "out" / "points" / "x=2.json").read_text())
    assert stored["status"] == "failed" and stored["result"] is None
    assert stored["error"] == "RuntimeError: no convergence after 3 restarts"

    marker.touch()
    second = run_sweep(fn, grid, tmp_path / "out", workers=1)
    assert (second.skipped, second.computed, second.failed) == (2, 1, 0) and second.complete
    assert [r.result for r in collect(tmp_path / "out")] == [{"y": 1.0}, {"y": 4.0}, {"y": 9.0}]


def test_invalid_points_and_results_are_failures_not_crashes(tmp_path):
    summary = run_sweep(damped_oscillator, parse_grid(["zeta=-0.1:0.1:3"]), tmp_path, workers=1)
    assert summary.failures == (("zeta=-0.1", "InputError: damped_oscillator: zeta must be >= 0, got -0.1"),)
    odd = run_sweep(_odd_results, parse_grid(["x=0:2:3"]), tmp_path / "odd", workers=1)
    results = {r.key: (r.status, r.result, r.error) for r in collect(tmp_path / "odd")}
    assert results["x=0"] == ("ok", {"v": None, "w": [1.0, None]}, None)
    assert results["x=1"][0] == "failed" and "must return a dict" in results["x=1"][2]
    assert results["x=2"][0] == "failed" and "TypeError" in results["x=2"][2]
    assert odd.failed == 2


def _odd_results(point):
    if point["x"] == 0:
        return {"v": math.nan, "w": (1.0, math.inf)}  # non-finite -> null, as gaitforge.io does
    if point["x"] == 1:
        return [1, 2]
    return {"v": object()}


@pytest.mark.parametrize(
    "change",
    [
        dict(grid=["omega=1:3:4", "zeta=0:0.2:3"]),
        dict(grid=["zeta=0:0.2:3", "omega=1:3:3"]),
        dict(fn=functools.partial(damped_oscillator, t_end=5.0)),
        dict(meta={"model": "other"}),
    ],
)
def test_a_different_sweep_in_the_same_folder_is_refused(tmp_path, change):
    run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, workers=1, meta={"model": "toy"})
    args = dict(fn=damped_oscillator, grid=GRID, meta={"model": "toy"}) | change
    with pytest.raises(InputError, match="holds a different sweep") as info:
        run_sweep(args["fn"], parse_grid(args["grid"]), tmp_path, workers=1, meta=args["meta"])
    assert "\n" not in str(info.value)
    assert len(list((tmp_path / "points").iterdir())) == 9


def test_folder_checks(tmp_path):
    (tmp_path / "points").mkdir()
    with pytest.raises(InputError, match="no sweep.json"):
        run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, workers=1)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        run_sweep(damped_oscillator, parse_grid(GRID), tmp_path / "file", workers=1)
    with pytest.raises(InputError, match="cannot use as a sweep folder"):
        run_sweep(damped_oscillator, parse_grid(GRID), tmp_path / "file" / "sub", workers=1)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "sweep.json").write_text("{")
    with pytest.raises(InputError, match="unreadable sweep manifest"):
        collect(tmp_path / "bad")
    with pytest.raises(InputError, match="not a gaitforge sweep folder"):
        collect(tmp_path / "nothing")


def test_arguments_are_checked(tmp_path):
    grid = parse_grid(GRID)
    for bad in (0, -2, 1.5, True):
        with pytest.raises(InputError, match="--workers must be an integer >= 1"):
            run_sweep(damped_oscillator, grid, tmp_path, workers=bad)
    with pytest.raises(InputError, match="exclude each other"):
        run_sweep(damped_oscillator, grid, tmp_path, workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(InputError, match="cannot be sent to worker processes"):
        run_sweep(lambda p: {}, parse_grid(["a=0:1:2"]), tmp_path / "lam", workers=2)


def test_second_sweep_on_a_locked_folder_is_refused(tmp_path):
    grid = parse_grid(GRID)
    with lock_folder(tmp_path):
        with pytest.raises(InputError, match="another sweep is running"):
            run_sweep(damped_oscillator, grid, tmp_path, workers=1)
    assert run_sweep(damped_oscillator, grid, tmp_path, workers=1).complete


def test_only_the_sweeps_own_temporary_files_are_removed(tmp_path):
    other = tmp_path / "figures" / ".tmp-fig123.png"  # someone else's write in progress
    other.parent.mkdir()
    other.write_bytes(b"png")
    (tmp_path / ".tmp-man456.json").write_text("{")  # a manifest write the kill interrupted
    run_sweep(damped_oscillator, parse_grid(GRID), tmp_path, workers=1)
    assert other.exists() and not (tmp_path / ".tmp-man456.json").exists()


def test_bound_arguments_without_a_stable_repr_are_refused(tmp_path):
    fn = functools.partial(flaky, marker=object())  # repr shows a memory address
    with pytest.raises(TypeError, match="no stable repr"):
        run_sweep(fn, parse_grid(["x=1:3:3"]), tmp_path, workers=1)
