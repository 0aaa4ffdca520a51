"""The five-link biped of Hardt et al. on its built-in path and through the general path, side by side.

Hardt, Kreutz-Delgado, Helton & von Stryk, "Obtaining Minimum Energy Biped Walking Gaits with
Symbolic Models and Numerical Optimal Control" (Table 1 biped). Each job is a fresh process
(``python bench_general.py --job NAME`` prints its in-process seconds and costs as JSON), so
every figure is a whole run: imports, NLP builds, the search, verification. The pairs:

* ``walk 12`` / ``walk 50``: the whole solve at 12 and 50 m/min (liftoff, no ankle) with mesh
  refinement: :func:`gaitforge.walking.continuation.solve_gait` (its search, no stored starts)
  against :func:`gaitforge.walking.general_gait.solve_general_gait`;
* ``sweep``: the four cases of section 6 over its 15 speeds on the base mesh (10, 4), no mesh
  check: :func:`gaitforge.walking.sweep.sweep` against four
  :func:`gaitforge.walking.general_gait.speed_sweep` (one per case);
* ``cli walk 12``: ``gaitforge walk --speed 12 --no-cache --json`` (the built-in path with its
  shipped stored starts) against the same with ``--general``.

Built-in and general runs are interleaved (a burst of load elsewhere hits both alike); the
table gives the medians of ``REPEAT`` runs (whole process and in process), the ratio
general / built-in of the whole-process medians and the largest relative difference of the
costs (every sweep point, or the one gait). ``--json FILE`` also writes the table's numbers
(docs/five_link_bench.json, which docs/own_biped.md quotes and tests/walking/test_general_docs.py
checks).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")
REPEAT = int(os.environ.get("GAITFORGE_BENCH_REPEAT", "3"))
PAIRS = (("walk 12", "walk12"), ("walk 50", "walk50"), ("sweep", "sweep"), ("cli walk 12", "cli12"))


def _general_problem(**kw):
    from gaitforge.modelfile import resolve_multibody_model
    from gaitforge.walking.from_model import problem_from_description

    return problem_from_description(resolve_multibody_model("five_link"), {}, **kw)


def _walk(path: str, speed: float) -> list:
    if path == "builtin":
        from gaitforge.walking.continuation import solve_gait
        from gaitforge.walking.problem import GaitProblem

        return [solve_gait(GaitProblem(speed=speed)).cost_per_m]
    from gaitforge.walking.general_gait import solve_general_gait

    return [solve_general_gait(_general_problem(speed=speed)).cost_per_m]


def _sweep(path: str) -> list:
    from gaitforge.walking.sweep import CASES, DEFAULT_SPEEDS

    if path == "builtin":
        from gaitforge.walking.problem import GaitProblem
        from gaitforge.walking.sweep import sweep

        ref = sweep(GaitProblem(), DEFAULT_SPEEDS, mesh_tol=None)
        return [g.cost_per_m if g is not None and g.success else None for c in CASES for g in ref.gaits[c]]
    from gaitforge.walking.general_gait import speed_sweep

    out = []
    for lift, ankle in CASES:
        out += [g.cost_per_m if g.success else None
                for g in speed_sweep(_general_problem(liftoff=lift, foot_torque=ankle), DEFAULT_SPEEDS)]
    return out


def job(name: str) -> dict:
    """Run one job in this process: ``{"seconds": in-process seconds, "costs": [...]}``."""
    kind, path = name.rsplit("-", 1)
    t0 = time.perf_counter()
    costs = _sweep(path) if kind == "sweep" else _walk(path, float(kind[4:]))
    return {"seconds": time.perf_counter() - t0, "costs": costs}


def _run(kind: str, path: str) -> tuple[float, float, list]:
    """``(whole-process s, in-process s, costs)`` of one fresh process."""
    env = dict(os.environ, PYTHONPATH=SRC)
    if kind == "cli12":
        cmd = [sys.executable, "-m", "gaitforge", "walk", "--speed", "12", "--no-cache", "--json"]
        cmd += ["--general"] if path == "general" else []
    else:
        cmd = [sys.executable, __file__, "--job", f"{kind}-{path}"]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    whole = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[1:])} exited {done.returncode}: {done.stderr.strip()[-400:]}")
    out = json.loads(done.stdout)
    if kind == "cli12":
        return whole, float("nan"), [out["cost_per_m"]]
    return whole, out["seconds"], out["costs"]


def _largest_difference(a: list, b: list) -> float:
    rel = [abs(y / x - 1) for x, y in zip(a, b) if x and y]
    return max(rel) if rel else float("nan")


def measure(repeat: int = REPEAT) -> dict:
    """Interleaved runs of every pair; the medians, runs, ratio and cost difference per pair."""
    runs: dict = {(k, p): [] for _, k in PAIRS for p in ("builtin", "general")}
    costs: dict = {}
    for _ in range(repeat):
        for _, kind in PAIRS:
            for path in ("builtin", "general"):
                whole, inner, c = _run(kind, path)
                runs[(kind, path)].append((whole, inner))
                costs[(kind, path)] = c
    rows = []
    for label, kind in PAIRS:
        med = {p: statistics.median(w for w, _ in runs[(kind, p)]) for p in ("builtin", "general")}
        inner = {p: statistics.median(i for _, i in runs[(kind, p)]) for p in ("builtin", "general")}
        rows.append({"pair": label, "builtin_s": med["builtin"], "general_s": med["general"],
                     "builtin_in_process_s": inner["builtin"], "general_in_process_s": inner["general"],
                     "ratio": med["general"] / med["builtin"],
                     "builtin_runs_s": [w for w, _ in runs[(kind, "builtin")]],
                     "general_runs_s": [w for w, _ in runs[(kind, "general")]],
                     "builtin_costs": costs[(kind, "builtin")], "general_costs": costs[(kind, "general")],
                     "largest_cost_difference": _largest_difference(costs[(kind, "builtin")],
                                                                    costs[(kind, "general")])})
    return {"repeat": repeat, "cores": len(os.sched_getaffinity(0)), "load_average": os.getloadavg()[0],
            "rows": rows}


def main() -> None:
    from _harness import print_table

    out = measure()
    print(f"{out['repeat']} whole-process runs each, built-in and general interleaved, {out['cores']} cores "
          f"visible, load average {out['load_average']:.1f} (other jobs on the machine inflate every figure)")
    fmt = lambda xs: " ".join(f"{x:.1f}" for x in xs)  # noqa: E731
    print_table([{"pair": r["pair"], "built-in_s": f"{r['builtin_s']:.1f}", "general_s": f"{r['general_s']:.1f}",
                  "general/built-in": f"{r['ratio']:.2f}",
                  "in-process_s": f"{r['builtin_in_process_s']:.1f} / {r['general_in_process_s']:.1f}",
                  "built-in_runs": fmt(r["builtin_runs_s"]), "general_runs": fmt(r["general_runs_s"]),
                  "largest_cost_diff": f"{r['largest_cost_difference']:.1e}"} for r in out["rows"]],
                ["pair", "built-in_s", "general_s", "general/built-in", "in-process_s", "built-in_runs",
                 "general_runs", "largest_cost_diff"])
    if "--json" in sys.argv:
        from gaitforge.io import write_json

        write_json(sys.argv[sys.argv.index("--json") + 1], out)


if __name__ == "__main__":
    if "--job" in sys.argv:
        print(json.dumps(job(sys.argv[sys.argv.index("--job") + 1])))
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        main()
