"""Time to a gait as a user pays it: whole ``gaitforge walk --json`` processes, and the levers.

Whole processes (medians of 3, each in a fresh interpreter) with a scratch cache folder:

* ``first``: an empty cache (the first run after an install; the shipped stored starts apply);
* ``remembered``: the same command again (the result recalled from the cache);
* ``new speed``: another speed after the first (a stored start from the cache or the package);
* ``--no-cache``: neither reads nor writes the cache (the shipped starts still apply).

Levers in one process: the NLP build (15, 6) of the Hermite–Simpson transcription assembled
from per-point Functions mapped over the mesh (``Transcription(mapped=True)``, the walking NLP's)
against the symbolic assembly, in separated form and in the compressed one (Hessian size and
one evaluation, build seconds, a solve from a stored start), and CasADi's serialisation of the
symbolically built solver (bytes, load seconds) — measured, not used, since loading took longer
than building.

Run: ``python benchmarks/run.py startup``. Targets (issue "Sub-second gait design"): walk at
12 m/min <= 1.0 s after the first run, <= 3 s on the first; any speed <= 1.5 s after the first.
The machine's load average is printed, since timings on a shared machine are inflated by it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _harness import print_table

SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "src")

RUNS = (("first (empty cache), 12 m/min", 12, ()), ("remembered, 12 m/min", 12, ()),
        ("new speed 30 m/min", 30, ()), ("new speed 50 m/min", 50, ()),
        ("new speed 40 m/min, no-liftoff+ankle", 40, ("--no-liftoff", "--ankle")),
        ("new speed 20 m/min, liftoff+ankle", 20, ("--ankle",)),
        ("--no-cache, 12 m/min", 12, ("--no-cache",)))
"""(label, speed, extra flags) of the whole-process runs, in the order one cache folder sees them."""


def _readings() -> tuple[int, float]:
    """The threads runnable now (``/proc/loadavg``'s 4th field: the mesh-check worker's
    idle-core test, ``walking.mesh_worker.free_core``) and the one-minute load average."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            fields = f.read().split()
        return int(fields[3].split("/")[0]), float(fields[0])
    except (OSError, IndexError, ValueError):
        return -1, os.getloadavg()[0]


def compiled_bytecode(srcs) -> dict:
    """The environment of runs that load compiled bytecode, as an installed package does: the
    trees' sources compiled once into a scratch ``PYTHONPYCACHEPREFIX`` (the source trees are
    left alone). Without it, under ``PYTHONDONTWRITEBYTECODE`` every run compiles the package
    again (about 0.1 CPU s of a walk, docs/walking.md "Performance")."""
    prefix = tempfile.mkdtemp(prefix="gaitforge-pycache-")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = prefix
    for src in srcs:
        subprocess.run([sys.executable, "-m", "compileall", "-q", os.path.abspath(src)], env=env,
                       capture_output=True, check=True)
    return env


def _walk(src: str, cache_dir: str, speed: float, *extra: str, env: dict | None = None,
          memory: str | None = None) -> tuple[float, float, dict]:
    """Wall seconds, CPU seconds (user + system, with the process's children) and the JSON;
    with ``memory`` (a file name) GNU time writes the process's peak resident set (KB) there."""
    import resource

    env = dict(env or os.environ, GAITFORGE_CACHE_DIR=cache_dir, PYTHONPATH=src)
    timer = [GNU_TIME, "-f", "%M", "-o", memory] if memory else []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([*timer, sys.executable, "-m", "gaitforge", "walk", "--speed", str(speed), "--json", *extra],
                         env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(out.stdout)


GNU_TIME = "/usr/bin/time"
"""GNU time, for the peak memory of a whole process (the column is left out where it is missing)."""

USER_MODEL = os.path.join(SRC, "gaitforge", "examples", "seven_link.toml")
USER_RUNS = (("first (empty cache), 12 m/min", 12), ("remembered, 12 m/min", 12), ("new speed 14 m/min", 14),
             ("new speed 30 m/min", 30))
"""(label, speed) of the user's-model runs (the seven-link biped with feet), in the order one cache folder sees them."""


def _user_model(repeats: int = 3) -> list[dict]:
    """Whole ``gaitforge walk --model seven_link.toml`` processes (the general path, a model file
    with feet and heel-toe phases): medians of ``repeats`` runs of each :data:`USER_RUNS` entry,
    each repeat in an empty cache folder, with the CPU seconds, the largest peak memory of the
    runs and the build seconds the first run reports (``build_time_s``; the issue's target:
    later runs <= 1.5 s, <= 500 MB per process)."""
    env = compiled_bytecode([SRC])
    measured = os.path.exists(GNU_TIME)
    runs: dict = {}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            for label, speed in USER_RUNS:
                mem = os.path.join(folder, "peak.txt") if measured else None
                t, cpu, doc = _walk(SRC, folder, speed, "--model", USER_MODEL, env=env, memory=mem)
                peak = float(Path(mem).read_text().split()[-1]) / 1024 if mem else float("nan")
                runs.setdefault(label, []).append((t, cpu, peak, doc))
    rows = []
    for label, rs in runs.items():
        doc = rs[-1][3]
        rows.append({"run": label, "median_s": f"{statistics.median(r[0] for r in rs):.2f}",
                     "runs": ", ".join(f"{r[0]:.2f}" for r in rs),
                     "cpu_s": f"{statistics.median(r[1] for r in rs):.2f}",
                     "peak_MB": f"{max(r[2] for r in rs):.0f}", "build_time_s": f"{doc['build_time_s']:.2f}",
                     "cost_per_m": f"{doc['cost_per_m']:.3f}", "mesh_converged": doc["mesh_converged"],
                     "start": doc.get("start", ""), "load": f"{os.getloadavg()[0]:.1f}"})
    return rows


def _whole_processes(repeats: int = 3) -> list[dict]:
    """Medians of ``repeats`` runs of each :data:`RUNS` entry, this tree and (with
    ``GAITFORGE_BENCH_BASELINE=/path/to/other/src``) the baseline interleaved run by run (each
    tree in its own cache folder, seeing the runs in the same order), with the CPU seconds of
    each run (less sensitive to the load than the wall time), the ratio of the medians to the
    baseline's, and before each run the threads runnable and the one-minute load average: a
    run that found no other runnable thread on 2 cores had the mesh-check worker (``worker``
    counts them; the walk reads again a few tenths of a second later, so this is the reading,
    not a record)."""
    trees = {"this tree": SRC}
    if os.environ.get("GAITFORGE_BENCH_BASELINE"):
        trees["baseline"] = os.environ["GAITFORGE_BENCH_BASELINE"]
    env = compiled_bytecode(trees.values())
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    times: dict = {}
    cpus: dict = {}
    loads: dict = {}
    last: dict = {}
    for _ in range(repeats):
        folders = {tree: tempfile.TemporaryDirectory() for tree in trees}
        try:
            for label, speed, extra in RUNS:
                for tree, src in trees.items():
                    reading = _readings()
                    t, cpu, doc = _walk(src, folders[tree].name, speed, *extra, env=env)
                    times.setdefault((tree, label), []).append(t)
                    cpus.setdefault((tree, label), []).append(cpu)
                    loads.setdefault((tree, label), []).append(reading)
                    last[(tree, label)] = doc
        finally:
            for folder in folders.values():
                folder.cleanup()
    rows = []
    for (tree, label), ts in times.items():
        doc = last[(tree, label)]
        seen = loads[(tree, label)]
        row = {"tree": tree, "run": label, "median_s": f"{statistics.median(ts):.2f}",
               "runs": ", ".join(f"{t:.2f}" for t in ts),
               "before: runnable, load": "; ".join(f"{r}, {x:.1f}" for r, x in seen),
               "worker": f"{sum(1 for r, _ in seen if 0 < r <= cores - 1 and cores >= 2)}/{len(seen)}",
               "cpu_s": f"{statistics.median(cpus[(tree, label)]):.2f}",
               "cpu_runs": ", ".join(f"{c:.2f}" for c in cpus[(tree, label)]),
               "cost_per_m": f"{doc['cost_per_m']:.3f}", "start": doc.get("start", "")}
        if tree != "baseline" and ("baseline", label) in times:
            row["ratio"] = f"{statistics.median(ts) / statistics.median(times[('baseline', label)]):.2f}"
            cpu_base = statistics.median(cpus[("baseline", label)])
            row["cpu_ratio"] = f"{statistics.median(cpus[(tree, label)]) / cpu_base:.2f}"
            base = last[("baseline", label)]["cost_per_m"]
            row["cost_vs_baseline"] = f"{(doc['cost_per_m'] - base) / base:+.1e}"
        rows.append(row)
    return rows


def _levers() -> list[dict]:
    import casadi as ca

    from gaitforge.walking import collocate
    from gaitforge.walking.gait import WalkingNLP
    from gaitforge.walking.problem import GaitProblem

    rows, original = [], collocate.Transcription.__init__
    variants = (("separated, mapped", {"separated": True, "mapped": True}),
                ("separated", {"separated": True, "mapped": False}),
                ("compressed", {"separated": False, "mapped": False}))
    costs = {}
    for name, kwargs in variants:
        def init(self, *a, _kw=kwargs, **kw):
            kw.update(_kw)
            original(self, *a, **kw)

        collocate.Transcription.__init__ = init
        try:
            t0, c0 = time.perf_counter(), time.process_time()
            nlp = WalkingNLP(GaitProblem(speed=30.0), (15, 6))
            build, build_cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            collocate.Transcription.__init__ = original
        hessian = nlp.tr.solver.get_function("nlp_hess_l")
        row = {"transcription (15, 6)": name, "build_s": f"{build:.2f}", "build_cpu_s": f"{build_cpu:.2f}",
               "hessian_instructions": "mapped" if nlp.tr.mapped else hessian.n_instructions(), "n_w": nlp.tr.n_w,
               "hessian_ms": f"{_evaluation_ms(hessian, nlp):.2f}"}
        start = _stored_fine_start(nlp)
        if start is not None:   # the shipped starts fit the separated form only
            c0 = time.process_time()
            sol = nlp.solve(GaitProblem(speed=30.0), w0=start, verify=False)
            costs[name] = sol.cost_per_m
            first = next(iter(costs.values()))
            row["solve from a stored start"] = (f"{time.process_time() - c0:.3f} CPU s, {sol.iterations} it, cost "
                                                f"{(sol.cost_per_m - first) / first:+.1e}")
        if name == "separated":
            t0 = time.perf_counter()
            blob = nlp.tr.solver.serialize()
            t1 = time.perf_counter()
            ca.Function.deserialize(blob)
            row["serialised"] = f"{len(blob) / 1e6:.0f} MB, save {t1 - t0:.2f} s, load {time.perf_counter() - t1:.2f} s"
            row["derivatives only"] = _derivatives_reloaded(nlp.tr)
        rows.append(row)
    return rows


def _evaluation_ms(hessian, nlp, repeat: int = 20) -> float:
    """Median CPU milliseconds of one evaluation of the Hessian of the Lagrangian (at a point
    inside the bounds, random multipliers: the same for every variant)."""
    import statistics

    import numpy as np

    rng = np.random.default_rng(0)
    lo, hi = np.maximum(nlp.tr.lbw, -2.0), np.minimum(nlp.tr.ubw, 2.0)
    w, lam = lo + (hi - lo) * rng.random(nlp.tr.n_w), rng.normal(size=nlp.tr.n_g)
    hessian(w, [0.5, 1.0], 1.0, lam)
    samples = []
    for _ in range(repeat):
        c0 = time.process_time()
        hessian(w, [0.5, 1.0], 1.0, lam)
        samples.append(time.process_time() - c0)
    return 1e3 * statistics.median(samples)


def _stored_fine_start(nlp):
    """The shipped (15, 6) start nearest 30 m/min (a fixed start for every variant), or None."""
    from pathlib import Path

    from gaitforge.cache import Cache
    from gaitforge.walking.library import GaitLibrary

    library = GaitLibrary(Cache(Path(tempfile.gettempdir()), enabled=False))
    starts = library.starts_for(nlp.problem, nlp.nodes, nlp.tr.n_w)
    return starts[0][1] if starts else None


def _derivatives_reloaded(tr) -> str:
    """Only the derivative Functions serialised, loaded, and an IPOPT instance built from them
    (the route a per-user cache of derivatives would take), against one more plain build."""
    import casadi as ca

    names = {"hess_lag": "nlp_hess_l", "jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f"}
    blobs = {k: tr.solver.get_function(f).serialize() for k, f in names.items()}
    t0 = time.perf_counter()
    loaded = {k: ca.Function.deserialize(b) for k, b in blobs.items()}
    t1 = time.perf_counter()
    ca.nlpsol("reloaded", "ipopt", tr._nlp_fn, {**tr._opts, **loaded})
    t2 = time.perf_counter()
    ca.nlpsol("again", "ipopt", tr._nlp, tr._opts)
    t3 = time.perf_counter()
    size = sum(len(b) for b in blobs.values()) / 1e6
    return f"{size:.0f} MB, load {t1 - t0:.2f} s + instance {t2 - t1:.2f} s, against a build {t3 - t2:.2f} s"


def _warm_started_gait(compiled: bool = False) -> dict:
    """A primal-dual warm-started solve (0.2 m/min from a solved neighbour, transcription built),
    with its verification: the library call a continuation makes. ``compiled``: on a
    ``SolverCache(compiled=True)`` (IPOPT's derivative functions and the re-simulation's
    right-hand sides in C), compiled afresh in a scratch folder, whose seconds are reported
    with the solves after which they pay."""
    from _harness import median_seconds

    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.gait import SolverCache, nlp_for
    from gaitforge.walking.problem import GaitProblem

    with tempfile.TemporaryDirectory() as folder:
        old = os.environ.get("GAITFORGE_CODEGEN_DIR")
        os.environ["GAITFORGE_CODEGEN_DIR"] = folder
        try:
            cache = SolverCache(compiled=compiled)
            t0 = time.perf_counter()
            nlp = nlp_for(GaitProblem(speed=12.2), cache=cache)
            nlp.prepare_verification()
            setup = time.perf_counter() - t0
            base = multistart(GaitProblem(speed=12.0), cache=cache)
            sol = nlp.solve(GaitProblem(speed=12.2), warm=base)
            t = median_seconds(lambda: nlp.solve(GaitProblem(speed=12.2), warm=base), repeat=7)
        finally:
            if old is None:
                os.environ.pop("GAITFORGE_CODEGEN_DIR")
            else:
                os.environ["GAITFORGE_CODEGEN_DIR"] = old
    return {"case": "warm-started gait (12 -> 12.2 m/min, verified)" + (", compiled" if compiled else ""),
            "median_s": f"{t:.3f}", "iterations": sol.iterations, "ratio to 30 ms target": f"{t / 0.030:.2f}",
            "NLP set-up s": f"{setup:.1f}", "cost_per_m": f"{sol.cost_per_m:.6f}",
            "compiled": nlp.tr.compile_message if compiled else "-", "load": f"{os.getloadavg()[0]:.1f}"}


def _timeline(speed: float = 30.0, *extra: str) -> list[str]:
    """The time-stamped events of one new-speed ``walk`` (``_timeline.py``, a scratch cache)."""
    here = os.path.dirname(os.path.abspath(__file__))
    with tempfile.TemporaryDirectory() as folder:
        env = dict(compiled_bytecode([SRC]), GAITFORGE_CACHE_DIR=folder, PYTHONPATH=SRC)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, os.path.join(here, "_timeline.py"), "walk", "--speed", str(speed),
                              "--json", *extra], env=env, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
    lines = [line for line in out.stderr.splitlines() if line.startswith("[")]
    return lines + [f"process ended after {wall:.3f} s (load {os.getloadavg()[0]:.1f})"]


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("-- whole `gaitforge walk --json` processes, medians of 3 (targets 1.0 s remembered, 3 s first) --")
    print("   (compiled bytecode, as installed; 'worker': runs that found a free core for the mesh check)")
    print_table(_whole_processes(), ["tree", "run", "median_s", "runs", "ratio", "cpu_s", "cpu_runs", "cpu_ratio",
                                     "before: runnable, load", "worker", "cost_per_m", "cost_vs_baseline", "start"])
    print("\n-- a user's model: whole `gaitforge walk --model examples/seven_link.toml --json` processes, "
          "medians of 3 --")
    print("   (targets: later runs <= 1.5 s; peak memory <= 500 MB per process; build_time_s as the run reports it)")
    print_table(_user_model(), ["run", "median_s", "runs", "cpu_s", "peak_MB", "build_time_s", "cost_per_m",
                                "mesh_converged", "start", "load"])
    print("\n-- in the library --")
    vm, compiled = _warm_started_gait(), _warm_started_gait(compiled=True)
    print_table([vm, compiled], ["case", "median_s", "iterations", "ratio to 30 ms target", "NLP set-up s",
                                 "cost_per_m", "compiled", "load"])
    saved = float(vm["median_s"]) - float(compiled["median_s"])
    extra = float(compiled["NLP set-up s"]) - float(vm["NLP set-up s"])
    print(f"   compiling pays after {extra / saved:.0f} warm solves" if saved > 0 else "   compiling does not pay")
    print("\n-- timeline of one new-speed walk, 30 m/min ([pid] seconds event; a worker only on an idle core) --")
    print("\n".join(_timeline()))
    print("\n-- the same with the worker whatever the load (its critical path; inflated by a busy machine) --")
    print("\n".join(_timeline(30.0, "--force-worker")))
    print("\n-- levers, one process --")
    print_table(_levers(), ["transcription (15, 6)", "build_s", "build_cpu_s", "hessian_instructions", "hessian_ms",
                            "n_w", "solve from a stored start", "serialised", "derivatives only"])


if __name__ == "__main__":
    main()
