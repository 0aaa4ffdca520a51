"""Passive walking: the Goswami compass gait's fixed point and Floquet multipliers at 3 degrees
(Newton shooting with the variational Jacobian, from the stored reference guess, including
building the CasADi functions), and 100-slope bifurcation diagrams (period-1 continuation,
the flip located by Brent's method, the period-2 branch after it).

Run: ``python benchmarks/run.py passive``. Targets: fixed point + multipliers < 0.5 s, a
100-slope diagram < 30 s. The machine's load average is printed with the results, since
timings on a shared machine are inflated by it. ``python benchmarks/bench_passive.py
--write-doc`` writes one run's numbers into the generated block of docs/passive_walking.md.
"""

from __future__ import annotations

import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np
from _harness import median_seconds, print_table

from gaitforge.hybrid.passive import REFERENCE_GAITS, bifurcation_diagram, resolve_walker
from gaitforge.hybrid.periodic import find_periodic_gait
from gaitforge.io import write_text


def _compass_fixed_point():
    w = resolve_walker("goswami_compass")
    return find_periodic_gait(w.make_stride(math.radians(3.0)), REFERENCE_GAITS["goswami_compass"][1])


def _diagram(name, slopes):
    t0, c0 = time.perf_counter(), time.process_time()
    d = bifurcation_diagram(resolve_walker(name), slopes)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    flips = [b.slope for b in d.period_one.bifurcations if b.kind == "period doubling"]
    n2 = len(d.period_two.points) if d.period_two is not None else 0
    return {"case": f"{name}: diagram, {len(slopes)} slopes", "seconds": f"{dt:.2f}", "cpu s": f"{cpu:.2f}",
            "result": f"{len(d.period_one.points)} period-1 + {n2} period-2 gaits, first flip at "
                      f"{flips[0]:.6f} rad" if flips else "no flip", "period2": n2}


def measure() -> list[dict]:
    gait = _compass_fixed_point()
    c0 = time.process_time()
    t = median_seconds(_compass_fixed_point, repeat=5)
    cpu = (time.process_time() - c0) / 6
    rows = [{"case": "goswami_compass 3 deg: fixed point + multipliers", "seconds": f"{t:.3f}", "cpu s": f"{cpu:.3f}",
             "result": f"max |lambda| = {gait.max_abs_multiplier:.6f}, {gait.nfev} stride evaluations"}]
    rows.append(_diagram("goswami_compass", np.radians(np.linspace(0.5, 5.5, 100))))
    rows.append(_diagram("garcia_limit", np.linspace(0.002, 0.019, 100)))
    return rows


def main() -> None:
    load = os.getloadavg()[0]
    print_table(measure(), ["case", "seconds", "cpu s", "result"])
    print(f"(1-minute load average at the start: {load:.1f} on {os.cpu_count()} cores)")


def doc_block(rows: list[dict], load: float) -> str:
    """The measured table of docs/passive_walking.md's Speed section."""
    fixed, compass, limit = rows
    return "\n".join([
        f"One run, {os.cpu_count()} cores at load average {load:.1f} (wall times move with the load; "
        "the process's CPU seconds less so):", "",
        "| case | target | wall | CPU |", "|---|---|---|---|",
        "| compass gait at 3°: fixed point + multipliers (from the stored guess, incl. building the CasADi "
        f"functions) | < 0.5 s | {fixed['seconds']} s | {fixed['cpu s']} s |",
        "| compass gait, 100-slope diagram 0.5°–5.5° (with the flip located and "
        f"{compass['period2']} period-2 gaits) | < 30 s | {compass['seconds']} s | {compass['cpu s']} s |",
        f"| limit walker, 100-slope diagram 0.002–0.019 ({limit['period2']} period-2 gaits) | | "
        f"{limit['seconds']} s | {limit['cpu s']} s |",
    ])


def write_doc(path: Path) -> None:
    block = re.compile(r"(<!-- generated: speed [^>]*-->\n)(.*?)(\n<!-- end generated -->)", re.S)
    text = path.read_text(encoding="utf-8")
    if not block.search(text):
        raise SystemExit(f"no generated speed block in {path}")
    load = os.getloadavg()[0]
    body = doc_block(measure(), load)
    text = path.read_text(encoding="utf-8")  # again: the page may have been edited during the run
    write_text(path, block.sub(lambda m: m.group(1) + body + m.group(3), text))


if __name__ == "__main__":
    if "--write-doc" in sys.argv:
        write_doc(Path(__file__).resolve().parents[1] / "docs" / "passive_walking.md")
    else:
        main()
