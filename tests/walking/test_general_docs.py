"""docs/own_biped.md states the sweep numbers its generating script computed."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_own_biped_table_is_the_sweeps():
    spec = importlib.util.spec_from_file_location("own_biped_sweep", ROOT / "docs" / "scripts" / "own_biped_sweep.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = json.loads((ROOT / "docs" / "own_biped_sweep.json").read_text())
    doc = (ROOT / "docs" / "own_biped.md").read_text()
    assert mod.table(out) in doc
    assert mod.answer(out) in " ".join(doc.split())  # the paragraph, as wrapped in the page
    for d in out.values():
        assert all(r["success"] for r in d["rows"])
    # the caveat's claim: the seven-link's speed of least cost per metre lies between 40 and 60 m/min
    assert 40.0 < out["seven-link (feet, heel-toe)"]["minimum"]["speed_m_per_min"] < 60.0


def _script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_seven_link_resim_table_is_the_study():
    """docs/own_biped.md's re-simulation table is the script's, and its prose holds: on every
    refinement the error falls, the worst state is an ankle rate; at 12 and 30 m/min the phase
    durations move by < 0.03 s, at 40 m/min the refined gait is another (step time > 20 %
    longer) of a cost within 0.2 %."""
    mod = _script("seven_link_resim")
    out = json.loads((ROOT / "docs" / "seven_link_resim.json").read_text())
    assert mod.table(out) in (ROOT / "docs" / "own_biped.md").read_text()
    for s in out:
        rows = s["meshes"]
        assert len(rows) == 3
        errors = [r["resim_error"] for r in rows]
        assert all(b < a for a, b in zip(errors, errors[1:]))
        assert all(r["worst_coordinate"] in ("da1", "da2") for r in rows)
        assert max(r["contact_drift"] for r in rows) < 5e-3
        d0 = rows[0]["durations"]
        if s["speed"] in (12.0, 30.0):
            assert all(abs(a - b) < 0.03 for r in rows for a, b in zip(d0, r["durations"]))
        else:
            assert s["speed"] == 40.0 and rows[1]["step_time"] > 1.2 * rows[0]["step_time"]
            assert all(abs(r["cost_per_m"] / rows[0]["cost_per_m"] - 1) < 2e-3 for r in rows)


def test_five_link_paths_table_is_the_comparison():
    """The generated five-link comparison in docs/own_biped.md is the script's, and the claims
    of its prose hold on the stored numbers: 12 and 50 m/min within 0.2 % (the issue's bound;
    507.9 at 12), all 60 sweep points within 0.01 % (the issue asks 0.5 %), so no cross-start;
    from (10, 4) on the meshes agree to 1e-5; on (6, 2) both reach the five-link path's
    optimum from the other's, the general path's default start a dearer one."""
    mod = _script("five_link_paths")
    out = json.loads((ROOT / "docs" / "five_link_paths.json").read_text())
    assert mod.tables(out) in (ROOT / "docs" / "own_biped.md").read_text()
    rel = lambda a, b: b / a - 1  # noqa: E731
    for r in out["refined"]:
        assert abs(rel(r["five_link"]["cost_per_m"], r["general"]["cost_per_m"])) < 2e-3
    assert round(out["refined"][0]["five_link"]["cost_per_m"], 1) == 507.9
    assert mod.agreeing(out["sweep"]) == (60, 60) and out["sweep"]["cross"] == []
    coarse = out["coarse"]
    for r in coarse["meshes"][1:]:
        assert abs(rel(r["five_link"]["cost_per_m"], r["general"]["cost_per_m"])) < 1e-5
    first = coarse["meshes"][0]
    assert first["general"]["cost_per_m"] > first["five_link"]["cost_per_m"]
    for k in ("five_link_from_general", "general_from_five_link"):
        assert abs(rel(first["five_link"]["cost_per_m"], coarse["cross"][k]["cost_per_m"])) < 1e-5

def test_five_link_bench_table_is_the_measurement():
    """The side-by-side table of docs/own_biped.md is benchmarks/bench_general.py's rendering of
    docs/five_link_bench.json (its closing line, which pairs are at most as slow as the built-in
    path, included), and the optima it compares agree: the four-case sweeps point by point
    within 0.5 % and the whole solves at 12 and 50 m/min within 0.2 % (the bounds the comparison
    asks); every pair was run more than once."""
    spec = importlib.util.spec_from_file_location("bench_general", ROOT / "benchmarks" / "bench_general.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = json.loads((ROOT / "docs" / "five_link_bench.json").read_text())
    assert mod.doc_table(out) in (ROOT / "docs" / "own_biped.md").read_text()
    rows = {r["pair"]: r for r in out["rows"]}
    assert set(rows) == {label for label, _ in mod.PAIRS} and out["repeat"] >= 2
    assert len(rows["sweep, search"]["builtin_costs"]) == 60
    assert rows["sweep, search"]["largest_cost_difference"] < 5e-3
    # from stored starts the paths keep other branches at three points (docs/own_biped.md,
    # "Speed, side by side"): (case index in walking.sweep.CASES, speed index) and the sign
    from gaitforge.walking.sweep import CASES

    stored = rows["sweep"]
    off = {(k // 15, k % 15, b > a) for k, (a, b) in enumerate(zip(stored["builtin_costs"], stored["general_costs"]))
           if abs(b / a - 1) > 5e-3}
    assert CASES[0] == (False, False) and CASES[1] == (False, True)
    assert off == {(0, 11, True), (1, 12, True), (1, 13, True)}, off
    for pair in ("walk 12", "walk 50", "walk 12, search"):
        assert rows[pair]["largest_cost_difference"] < 2e-3
    for r in rows.values():
        assert r["ratio"] == r["general_s"] / r["builtin_s"]
