"""Khan & Chen timings: the whole Table III and the Figure 4 grids (target: well under a second)."""

from __future__ import annotations

import numpy as np
from _harness import median_seconds, print_table

from gaitforge.oscillation.describing_function import describing_matrix
from gaitforge.oscillation.natural_oscillation import natural_oscillation
from gaitforge.oscillation.optimal_gait import optimal_gait
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams
from gaitforge.oscillation.simulate import simulate
from gaitforge.oscillation.studies import cost_surface_four_link, cost_surface_two_link, table_iii


def _figure4():
    cost_surface_two_link(TwoLinkParams(), np.linspace(5, 15, 241), np.linspace(0.2, 1.2, 51))
    cost_surface_four_link(FourLinkParams(), np.linspace(8, 20, 241), np.linspace(0.2, 1.2, 101))


def main() -> None:
    p4 = FourLinkParams()
    z = p4.alpha * np.array([1, 0.61, -0.61, -1.0], dtype=complex)
    cases = [
        ("describing function (four-link, 2048 samples)", lambda: describing_matrix(p4, z), 50),
        ("natural oscillation (four-link, beta_n fixed point)", lambda: natural_oscillation(p4), 7),
        ("optimal gait (four-link, torque)", lambda: optimal_gait(p4, "torque"), 7),
        ("Table III (4 natural + 8 optimal)", table_iii, 7),
        ("Figure 4 grids (241x51 + 241x101)", _figure4, 7),
        ("Table III + Figure 4 grids", lambda: (table_iii(), _figure4()), 5),
        ("simulate four-link 10 s, no T_k", lambda: simulate(FourLinkParams(mu=0.0), 10.0), 3),
    ]
    rows = []
    for name, fn, repeat in cases:
        t = median_seconds(fn, repeat=repeat)
        rows.append({"case": name, "median": f"{t * 1e3:.2f} ms", "repeats": repeat})
    print_table(rows, ["case", "median", "repeats"])


if __name__ == "__main__":
    main()
