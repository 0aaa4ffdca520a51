"""Walking benchmarks: one gait at 12 m/min, the four-case sweep, formulations compared.

Run through ``make bench`` (``benchmarks/run.py walking``). Set ``GAITFORGE_BENCH_QUICK=1`` to
skip the full sweep (it takes minutes on 2 cores).
"""

from __future__ import annotations

import os
import statistics
import time

from _harness import print_table


def _one_gait():
    from gaitforge.walking.continuation import as_guess, solve_gait
    from gaitforge.walking.gait import nlp_for
    from gaitforge.walking.problem import GaitProblem

    pr = GaitProblem(speed=12.0, liftoff=True)
    t0 = time.perf_counter()
    ref = solve_gait(pr, mesh_tol=0.01, max_levels=4)
    t_conv = time.perf_counter() - t0
    rows = [{"what": "12 m/min from default guess to mesh convergence (incl. NLP builds)",
             "value": f"{t_conv:.2f} s", "detail": f"mesh {ref.mesh_history}, converged={ref.mesh_converged}"}]
    target = ref.cost_per_m
    for nodes in ((6, 3), (8, 3), (10, 4), (15, 6)):
        nlp = nlp_for(pr, nodes)
        g, p = as_guess(ref, nodes)
        # warm start from a neighbouring speed's gait: the situation inside a sweep
        warm_pr = pr.with_(speed=13.0)
        warm = nlp.solve(warm_pr, g, p, verify=False)
        gw, pw = as_guess(warm, nodes)
        times, iters, costs = [], [], []
        for _ in range(5):
            s = nlp.solve(pr, gw, pw, verify=False)
            times.append(s.solve_time_s)
            iters.append(s.iterations)
            costs.append(s.cost_per_m)
        # primal-dual: the 13 m/min solve's multipliers too (how a sweep steps along a branch)
        duals = [nlp.solve(pr, warm=warm, verify=False) for _ in range(5)]
        s_cold = nlp.solve(pr, *_default(pr, nodes), verify=False)
        err = abs(costs[0] - target) / target
        dual_ms = statistics.median(d.solve_time_s for d in duals) * 1e3
        rows.append({"what": f"12 m/min, mesh {nodes}, NLP {nlp.tr.n_w} vars / {nlp.tr.n_g} cons",
                     "value": f"{statistics.median(times) * 1e3:.0f} ms median "
                              f"(warm, {statistics.median(iters):.0f} it)",
                     "detail": f"primal-dual {dual_ms:.0f} ms/{duals[0].iterations} it; "
                               f"cold {s_cold.solve_time_s * 1e3:.0f} ms/{s_cold.iterations} it "
                               f"{s_cold.status}; cost {costs[0]:.2f}, {err:.2%} from mesh-converged"})
    return rows


def _default(pr, nodes):
    from gaitforge.walking.continuation import default_step_length
    from gaitforge.walking.guess import walking_guess

    p1 = default_step_length(pr)
    return walking_guess(pr.speed_si, p1, nodes, pr.bounds.r_max), (p1, 0.0)


def _formulations():
    from gaitforge.walking.gait import WalkingNLP
    from gaitforge.walking.problem import GaitProblem

    rows = []
    speeds = (6.0, 12.0, 24.0, 40.0, 60.0)
    labels = {"full": "full, implicit (accelerations+forces as variables) [default]",
              "full-explicit": "full, explicit (contact algorithm eq. 9 inlined)",
              "reduced": "reduced (paper): polar hip, box r <= r_max",
              "reduced-cartesian": "reduced, Cartesian hip, r <= r_max nonlinear"}
    for form, label in labels.items():
        pr = GaitProblem(liftoff=False, formulation=form)
        t0 = time.perf_counter()
        nlp = WalkingNLP(pr)
        build = time.perf_counter() - t0
        ok, its, tms, costs = 0, [], [], []
        for v in speeds:
            p = pr.with_(speed=v)
            s = nlp.solve(p, *_default(p, pr.nodes), verify=False)
            ok += s.success
            its.append(s.iterations)
            tms.append(s.solve_time_s)
            costs.append(f"{s.cost_per_m:.1f}" if s.success else s.status[:18])
        rows.append({"formulation": label, "NLP": f"{nlp.tr.n_w}x{nlp.tr.n_g}", "build_s": f"{build:.1f}",
                     "success": f"{ok}/{len(speeds)}", "median_iter": statistics.median(its),
                     "median_time_s": f"{statistics.median(tms):.2f}", "costs": " ".join(costs)})
    return rows


def _sweep(workers=1):
    from gaitforge.walking.problem import GaitProblem
    from gaitforge.walking.sweep import sweep

    t0 = time.perf_counter()
    res = sweep(GaitProblem(), workers=workers)
    return time.perf_counter() - t0, res


def main():
    from gaitforge.walking.collocate import single_threaded_blas

    single_threaded_blas()
    print("-- one gait at 12 m/min (liftoff allowed, no ankle) --")
    print_table(_one_gait(), ["what", "value", "detail"])
    print("\n-- formulations from the default guess (no liftoff, mesh (10, 4), speeds 6-60 m/min) --")
    print_table(_formulations(), ["formulation", "NLP", "build_s", "success", "median_iter", "median_time_s", "costs"])
    if os.environ.get("GAITFORGE_BENCH_QUICK"):
        return
    print("\n-- four-case sweep, 15 speeds, mesh (10, 4) + verification + mesh check (target 30 s) --")
    # this machine's speed drifts by +-15 % between minutes (shared host): the median of three
    # runs with two workers is the number to compare with the target
    for workers, repeats in ((1, 1), (2, 3)):
        times = []
        for _ in range(repeats):
            t, res = _sweep(workers)
            times.append(t)
        ok = sum(1 for r in res.table() if r.get("cost_per_m") is not None)
        conv = sum(1 for r in res.table() if r.get("mesh_converged"))
        spread = f" (runs {', '.join(f'{x:.1f}' for x in times)})" if repeats > 1 else ""
        print(f"workers={workers}: median {statistics.median(times):.1f} s{spread}, {res.solves} NLP solves, "
              f"{ok}/{len(res.table())} solved, {conv} mesh-converged, "
              f"ratio to the 30 s target {statistics.median(times) / 30.0:.2f}")


if __name__ == "__main__":
    main()
