"""A sweep as a user would launch it, for the kill-and-rerun test (run as a script).

Usage: python _sweep_script.py OUT_DIR WORKERS DELAY; prints the summary as one JSON line.
"""

from __future__ import annotations

import functools
import json
import sys

from gaitforge.study import parse_grid, run_sweep
from gaitforge.study.demo import damped_oscillator

SPECS = ["omega=1:4:8", "zeta=0:0.4:5"]


def main(argv: list[str]) -> int:
    out, workers, delay = argv[0], int(argv[1]), float(argv[2])
    fn = functools.partial(damped_oscillator, delay=delay) if delay > 0 else damped_oscillator
    s = run_sweep(fn, parse_grid(SPECS), out, workers=workers)
    print(json.dumps({"total": s.total, "skipped": s.skipped, "computed": s.computed, "failed": s.failed}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
