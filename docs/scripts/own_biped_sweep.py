"""Generate the numbers and figure of docs/own_biped.md: seven-link (feet, heel-toe) and
five-link speed sweeps on the general walking path, as ``gaitforge sweep --model FILE`` runs
them (from the shipped stored starts, :func:`gaitforge.walking.general_starts.sweep_with_stored_starts`;
the search where none fits), every point mesh-refined (x1.5 until the cost per metre changes
by less than MESH_TOL; the seven-link's base-mesh gaits below 40 m/min re-simulate poorly,
docs/own_biped.md and docs/scripts/seven_link_resim.py).

Run from the repository root:  PYTHONPATH=src python docs/scripts/own_biped_sweep.py
Writes docs/img/own_biped_speed_sweep.png and docs/own_biped_sweep.json.
"""

import sys
import time

import numpy as np

from gaitforge.io import check_output_path, save_figure, write_json
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.plotting.general import figure_speed_sweep
from gaitforge.walking.collocate import single_threaded_blas
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.general_starts import sweep_with_stored_starts
from gaitforge.walking.optimum_speed import HUMAN_OPTIMUM, least_cost_speed

MESH_TOL = 0.01
SPEEDS = {
    "seven-link (feet, heel-toe)": (4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0),
    "five-link (point feet)": (4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0),
}


def _minimum(gaits):
    """Speed of least cost per metre (:func:`gaitforge.walking.optimum_speed.least_cost_speed`)."""
    ok = [g for g in gaits if g.success]
    m = least_cost_speed([g.problem.speed for g in ok], [g.cost_per_m for g in ok], [g.step_length for g in ok])
    return {
        "speed_m_per_min": m.speed,
        "step_length_m": m.step_length,
        "grid_speed": m.grid_speed,
        "grid_cost_per_m": m.grid_cost_per_m,
    }


def table(out) -> str:
    """The Markdown table of docs/own_biped.md from the sweep's JSON."""
    lines = [
        "| model | speed of least cost per metre (m/min) | step length there (m) | least cost on the grid "
        "(N^2 m s / m) at (m/min) | largest re-simulation error on the sweep |",
        "|---|---|---|---|---|",
    ]
    for label, d in out.items():
        mn = d["minimum"]
        worst = max(r["resim_error"] for r in d["rows"])
        lines.append(
            f"| {label} | {mn['speed_m_per_min']:.1f} | {mn['step_length_m']:.3f} | "
            f"{mn['grid_cost_per_m']:.1f} at {mn['grid_speed']:g} | {worst:.2g} |"
        )
    lines.append("| five-link, Hardt et al. (their Figure 3) | 11.2 | | | |")
    lines.append(f"| human, E_m = 32/v + 0.005 v (Hardt et al., eq. 3) | {HUMAN:.1f} | | | |")
    return "\n".join(lines)


HUMAN = HUMAN_OPTIMUM


def answer(out) -> str:
    """The answer paragraph of docs/own_biped.md, its ratios computed from the sweep's JSON."""
    seven, five = out["seven-link (feet, heel-toe)"], out["five-link (point feet)"]
    v7, v5 = seven["minimum"]["speed_m_per_min"], five["minimum"]["speed_m_per_min"]
    s7, s5 = seven["minimum"]["step_length_m"], five["minimum"]["step_length_m"]
    rows = [r for r in seven["rows"] if r["success"]]
    best = min(r["cost_per_m"] for r in rows)
    flat = [r["speed_m_per_min"] for r in rows if r["cost_per_m"] <= 1.05 * best]
    share = np.log(v7 / v5) / np.log(HUMAN / v5)
    return (
        f"The answer to Hardt et al.'s question, on this model: with heel-toe feet the speed of least energy "
        f"per metre moves from the point-footed biped's {v5:.1f} m/min (the paper's 11.2) to {v7:.1f} m/min, "
        f"{v7 / v5:.1f} times it, with steps {s7 / s5:.1f} times longer ({s7:.2f} m against {s5:.2f} m): "
        f"{share * 100:.0f} % of the way, on a log scale, to the human optimum of eq. (3), {HUMAN:.0f} m/min. "
        f"The seven-link's cost per metre is within 5 % of its least on the grid at "
        f"{', '.join(f'{v:g}' for v in flat)} m/min. {_unconverged(out)}"
    )


def _unconverged(out) -> str:
    late = []
    for label, d in out.items():
        speeds = [f"{r['speed_m_per_min']:g}" for r in d["rows"] if not r["mesh_converged"]]
        if speeds:
            late.append(f"{label} at {', '.join(speeds)} m/min")
    if not late:
        return "Every point is mesh-converged."
    return ("Every point is refined (x1.5, at most twice) until its cost changes by less than 1 %; still "
            f"changing after the second refinement: {'; '.join(late)}.")


def main():
    check_output_path("docs/img/own_biped_speed_sweep.png")
    check_output_path("docs/own_biped_sweep.json")
    single_threaded_blas()
    out, series = {}, {}
    for label, spec in (
        ("seven-link (feet, heel-toe)", "src/gaitforge/examples/seven_link.toml"),
        ("five-link (point feet)", "src/gaitforge/examples/five_link.toml"),
    ):
        t = time.time()
        pr = problem_from_description(resolve_multibody_model(spec), {})
        gaits = sweep_with_stored_starts(
            pr,
            SPEEDS[label],
            mesh_tol=MESH_TOL,
            progress=lambda k, n, g, label=label: print(
                f"{label}: {k}/{n} {g.problem.speed} {g.success} {g.cost_per_m:.1f}", file=sys.stderr, flush=True
            ),
        )
        series[label] = gaits
        out[label] = {"rows": [g.summary() for g in gaits], "minimum": _minimum(gaits), "wall_time_s": time.time() - t}
    save_figure(figure_speed_sweep(series, "general walking path, mesh-refined"), "docs/img/own_biped_speed_sweep.png")
    write_json("docs/own_biped_sweep.json", out)
    print(table(out))
    print()
    print(answer(out))


if __name__ == "__main__":
    main()
