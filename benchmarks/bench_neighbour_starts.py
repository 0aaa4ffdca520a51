"""Primal against primal-dual starts from the neighbouring stored optima, leave-one-out.

For every stored speed of every shipped structure of the general walking path
(:data:`gaitforge.walking.general_starts.SHIPPED_STRUCTURES`: the five-link of Hardt et al.,
"Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal
Control", in its four cases, and the seven-link with feet), that speed's own stored gait is left
out and the walk's candidate (:func:`~gaitforge.walking.general_starts.stored_candidate`) is
solved from the two nearest others, once with primal starts and once primal-dual from their
stored multipliers (the default). Printed per structure: IPOPT iterations and seconds of both
modes, and the cheaper objective of each; then the totals and the largest relative excess of
the primal-dual objective over the primal one (docs/own_biped.md, "Stored starts", quotes
these figures; one run, since iterations do not vary between runs).
"""

from __future__ import annotations

import time

from _harness import print_table


def _structures():
    from gaitforge.modelfile import resolve_multibody_model
    from gaitforge.walking.from_model import problem_from_description
    from gaitforge.walking.general_starts import SHIPPED_STRUCTURES, _examples

    for name, _, cases, _, _, _ in SHIPPED_STRUCTURES:
        desc = resolve_multibody_model(str(_examples() / name))
        for lift, torque in cases:
            yield name, lift, torque, problem_from_description(desc, {}, liftoff=lift, foot_torque=torque)


def _point(pr, starts, memo, dual: bool) -> tuple[float | None, int, float]:
    """(objective of the candidate or None, IPOPT iterations, seconds) of one leave-one-out point."""
    import gaitforge.walking.general_starts as gs

    spent = {"iterations": 0, "seconds": 0.0}
    solve = gs.GeneralNLP.solve

    def counted(self, *a, **kw):
        sol = solve(self, *a, **kw)
        spent["iterations"] += sol.iterations
        spent["seconds"] += sol.solve_time_s
        return sol

    gs.GeneralNLP.solve = counted
    try:
        cand, _ = gs.stored_candidate(pr, starts, memo, dual=dual)
    finally:
        gs.GeneralNLP.solve = solve
    return (None if cand is None else cand.objective), spent["iterations"], spent["seconds"]


def measure() -> list[dict]:
    from gaitforge.memo import Memo
    from gaitforge.walking.general_starts import shipped_starts, without_speed

    rows = []
    for name, lift, torque, pr in _structures():
        starts, memo = shipped_starts(pr, pr.phase_nodes), Memo(64)
        for v in starts.table.speeds:
            at = pr.with_(speed=float(v))
            left = without_speed(starts, float(v))
            primal, dual = _point(at, left, memo, False), _point(at, left, memo, True)
            rows.append({"model": name, "liftoff": lift, "ankle": torque, "speed": float(v),
                         "primal": primal, "dual": dual})
    return rows


def main() -> None:
    t0 = time.perf_counter()
    rows = measure()
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["model"], r["liftoff"], r["ankle"]), []).append(r)
    table = []
    for (model, lift, ankle), rs in groups.items():
        excess = [r["dual"][0] / r["primal"][0] - 1 for r in rs if r["dual"][0] and r["primal"][0]]
        table.append({"structure": f"{model} liftoff={lift} ankle={ankle}", "speeds": len(rs),
                      "primal it": sum(r["primal"][1] for r in rs), "dual it": sum(r["dual"][1] for r in rs),
                      "primal s": f"{sum(r['primal'][2] for r in rs):.2f}",
                      "dual s": f"{sum(r['dual'][2] for r in rs):.2f}",
                      "largest dual excess": f"{max(excess):+.1e}", "dual cheaper by >1e-4 at":
                      " ".join(f"{r['speed']:g}" for r in rs if r["dual"][0] and r["primal"][0]
                               and r["dual"][0] < r["primal"][0] * (1 - 1e-4))})
    print_table(table, ["structure", "speeds", "primal it", "dual it", "primal s", "dual s", "largest dual excess",
                        "dual cheaper by >1e-4 at"])
    excess = [r["dual"][0] / r["primal"][0] - 1 for r in rows if r["dual"][0] and r["primal"][0]]
    print(f"all {len(rows)} speeds: {sum(r['primal'][1] for r in rows)} primal against "
          f"{sum(r['dual'][1] for r in rows)} primal-dual iterations; largest relative excess of the primal-dual "
          f"objective {max(excess):.2e}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
