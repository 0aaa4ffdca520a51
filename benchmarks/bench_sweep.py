"""Whole-process time of ``gaitforge sweep`` (four cases, 15 speeds), serial and with 2 workers.

What a user pays: each timing is a fresh ``python -m gaitforge sweep --json`` (imports, NLP
builds, the search, verification and mesh check of all 60 gaits), median of ``REPEAT`` runs,
serial and ``--workers 2`` interleaved so that a burst of load elsewhere hits both alike. Then
the cost of the result folder: a fresh ``--out`` run, and the rerun of a complete folder
(nothing computed: the stored steps are read back).

The sweep of this tree starts from the shipped stored starts (its default; ``--search`` is the
full search). Each run's one-minute load average is printed beside its time.

With ``GAITFORGE_BENCH_BASELINE=/path/to/other/src`` the same runs of another source tree are
interleaved with this one's, and the ratios and the largest relative difference of the 60
costs are printed (a before/after comparison; results must not get dearer).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _harness import print_table

SRC = str(Path(__file__).resolve().parents[1] / "src")
REPEAT = 3
TARGETS = {1: 18.0, 2: 10.0}
"""Whole-process targets in seconds (serial, 2 workers) of the sweep with mesh checks."""


def _sweep(src: str, workers: int, *extra: str) -> tuple[float, dict]:
    env = dict(os.environ, PYTHONPATH=src)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "gaitforge", "sweep", "--workers", str(workers), "--quiet", "--json",
                           *extra], env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"gaitforge sweep exited {done.returncode}: {done.stderr.strip()[-500:]}")
    return seconds, json.loads(done.stdout)


def _costs(payload: dict) -> dict:
    return {(r["case"], r["speed_m_per_min"]): r.get("cost_per_m") for r in payload["rows"]}


def _largest_difference(new: dict, old: dict) -> tuple[float, int]:
    """Largest |new - old| / old over the points, and how many points are dearer by > 0.1 %."""
    rel = [(new[k] - old[k]) / abs(old[k]) for k in old if old[k] is not None and new.get(k) is not None]
    return max(abs(r) for r in rel), sum(1 for r in rel if r > 1e-3)


def _timed_trees(trees: dict[str, str]) -> tuple[dict, dict]:
    times: dict = {(t, w): [] for t in trees for w in (1, 2)}
    payloads: dict = {}
    loads.clear()
    for _ in range(REPEAT):
        for workers in (1, 2):
            for tree, src in trees.items():
                seconds, payloads[(tree, workers)] = _sweep(src, workers)
                times[(tree, workers)].append(seconds)
                loads.setdefault((tree, workers), []).append(os.getloadavg()[0])
    return times, payloads


loads: dict = {}
"""One-minute load average at the end of each timed run, by (tree, workers), in run order."""


def _folder_costs() -> list[dict]:
    """A fresh ``--out`` run with 2 workers, then reruns of the complete folder."""
    folder = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        fresh, payload = _sweep(SRC, 2, "--out", str(folder / "s"))
        reruns = [_sweep(SRC, 2, "--out", str(folder / "s"))[0] for _ in range(REPEAT)]
    finally:
        shutil.rmtree(folder)
    return [{"run": "--out, fresh (2 workers)", "median_s": f"{fresh:.1f}", "runs_s": f"{fresh:.1f}",
             "steps": f"{payload['computed']} computed"},
            {"run": "--out, complete folder rerun", "median_s": f"{statistics.median(reruns):.1f}",
             "runs_s": " ".join(f"{t:.1f}" for t in reruns), "steps": f"{payload['total']} read back"}]


def main() -> None:
    trees = {"this tree": SRC}
    if os.environ.get("GAITFORGE_BENCH_BASELINE"):
        trees["baseline"] = os.environ["GAITFORGE_BENCH_BASELINE"]
    times, payloads = _timed_trees(trees)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{REPEAT} whole-process runs each, {len(os.sched_getaffinity(0))} cores visible, "
          f"load average {os.getloadavg()[0]:.1f} (other jobs on the machine inflate every figure)")
    rows = []
    for (tree, workers), t in times.items():
        rows_ = payloads[(tree, workers)]["rows"]
        conv = sum(1 for r in rows_ if r.get("mesh_converged"))
        rows.append({"tree": tree, "workers": workers, "median_s": f"{med[(tree, workers)]:.1f}",
                     "target_s": f"{TARGETS[workers]:.0f}", "runs_s": " ".join(f"{x:.1f}" for x in t),
                     "load": " ".join(f"{x:.1f}" for x in loads.get((tree, workers), [])),
                     "solved": sum(1 for r in rows_ if r.get("cost_per_m") is not None), "mesh_converged": conv})
    print_table(rows, ["tree", "workers", "median_s", "target_s", "runs_s", "load", "solved", "mesh_converged"])
    for tree in trees:
        same = _costs(payloads[(tree, 1)]) == _costs(payloads[(tree, 2)])
        print(f"{tree}: serial / 2 workers = {med[(tree, 1)] / med[(tree, 2)]:.2f}; "
              f"costs {'identical' if same else 'DIFFER'} between serial and 2 workers")
    if "baseline" in trees:
        for workers in (1, 2):
            ratio = med[("this tree", workers)] / med[("baseline", workers)]
            print(f"workers={workers}: this tree / baseline = {ratio:.2f}")
        worst, dearer = _largest_difference(_costs(payloads[("this tree", 1)]), _costs(payloads[("baseline", 1)]))
        print(f"{len(_costs(payloads[('baseline', 1)]))} costs against the baseline: largest relative difference "
              f"{worst:.2e}, {dearer} point(s) dearer by > 0.1 %")
    print_table(_folder_costs(), ["run", "median_s", "runs_s", "steps"])


if __name__ == "__main__":
    main()
