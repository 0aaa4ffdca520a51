"""Speed-up of a sweep on two local worker processes over one (issue 6: ``--workers 2`` vs 1).

The evaluation function is CPU-bound: the toy damped oscillator of :mod:`gaitforge.study.demo`
solved with SciPy's DOP853 over a long horizon (about 0.15 s per point), 16 points. Each timing
is a whole fresh sweep into an empty folder, so the workers=2 time includes starting the two
spawned processes, as a user pays it. The ideal ratio on an idle two-core machine is 2; a
machine shared with other jobs gives less.
"""

from __future__ import annotations

import functools
import os
import resource
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from _harness import print_table

from gaitforge.study import collect, parse_grid, run_sweep
from gaitforge.study.demo import damped_oscillator

SPECS = ["omega=1:4:4", "zeta=0:0.03:4"]
FN = functools.partial(damped_oscillator, t_end=600.0)
CHEAP = functools.partial(damped_oscillator, t_end=0.1)
REPEAT = 3


def _cpu_seconds() -> float:
    """CPU time of this process plus its finished children (pool workers are joined on exit)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _autogroup() -> bool:
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return False


def _one_sweep(workers: int, fn=FN, specs=SPECS) -> tuple[float, float, list]:
    folder = Path(tempfile.mkdtemp(prefix="bench-study-"))
    try:
        t0, c0 = time.perf_counter(), _cpu_seconds()
        summary = run_sweep(fn, parse_grid(specs), folder, workers=workers)
        seconds, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
        assert summary.complete
        return seconds, cpu, [r.result for r in collect(folder)]
    finally:
        shutil.rmtree(folder)


def main() -> None:
    times: dict[int, list[float]] = {1: [], 2: []}
    cpus: dict[int, list[float]] = {1: [], 2: []}
    results: dict[int, list] = {}
    for _ in range(REPEAT):  # interleaved, so a burst of load elsewhere hits both alike
        for workers in (1, 2):
            seconds, cpu, results[workers] = _one_sweep(workers)
            times[workers].append(seconds)
            cpus[workers].append(cpu)
    assert results[1] == results[2], "workers=2 changed the results"
    med = {w: statistics.median(t) for w, t in times.items()}
    n = len(results[1])
    print(f"{n} points, {REPEAT} repeats, {len(os.sched_getaffinity(0))} cores visible, "
          f"load average {os.getloadavg()[0]:.1f}")
    # cpu_s / median_s = cores the sweep actually obtained; below 2 for workers=2 means the
    # machine (shared, or virtual CPUs on one physical core) did not give two cores' worth.
    print_table(
        [{"workers": w, "median_s": f"{med[w]:.3f}", "per_point_ms": f"{1e3 * med[w] / n:.1f}",
          "cpu_s": f"{statistics.median(cpus[w]):.2f}",
          "cores_obtained": f"{statistics.median(c / t for c, t in zip(cpus[w], times[w])):.2f}",
          "runs_s": " ".join(f"{t:.2f}" for t in times[w])} for w in (1, 2)],
        ["workers", "median_s", "per_point_ms", "cpu_s", "cores_obtained", "runs_s"],
    )
    print(f"speed-up workers=2 over workers=1: {med[1] / med[2]:.2f}x (results identical)")
    if _autogroup() and os.getloadavg()[0] > 1.5:
        # The kernel shares CPU per session, not per process: while other sessions keep the
        # machine busy, this whole sweep gets one session's share however many workers it has.
        print("note: sched_autogroup is on and the machine is loaded; cores_obtained shows the "
              "session's CPU share, which extra workers cannot raise")
    # The fixed price of a process pool: two spawned workers importing NumPy/SciPy/gaitforge.
    startup = statistics.median(_one_sweep(2, CHEAP, ["omega=1:2:2"])[0] for _ in range(REPEAT))
    print(f"fixed cost of starting 2 workers (2 trivial points): {startup:.2f} s")


if __name__ == "__main__":
    main()
