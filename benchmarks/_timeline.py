"""Where a whole ``gaitforge walk`` process spends its time: one run, with time stamps.

``python benchmarks/_timeline.py walk --speed 30 --json [--force-worker]`` runs the CLI in this interpreter with
the transcription builds, the IPOPT solves and the mesh-check worker's hand-overs wrapped so
that each prints ``[pid] seconds-since-start event`` on stderr (the forked worker inherits the
wrappers, so its events appear under its own pid). Used by ``bench_startup.py`` (the
"timeline" table); nothing in the package is changed. ``--force-worker`` skips the idle-core
test (the worker's critical path shown on a busy machine, where its times are inflated).
"""

from __future__ import annotations

import os
import sys
import time

T0 = time.perf_counter()


def log(event: str) -> None:
    print(f"[{os.getpid()}] {time.perf_counter() - T0:.3f} {event}", file=sys.stderr, flush=True)


def _wrap(owner, name, before=None, after=None):
    original = getattr(owner, name)

    def wrapped(self, *args, **kwargs):
        if before:
            log(before(self))
        out = original(self, *args, **kwargs)
        if after:
            log(after(self, out))
        return out

    setattr(owner, name, wrapped)


def _mesh(tr) -> str:
    return "x".join(str(ph.n_intervals) for ph in tr.phases)


def install() -> None:
    from gaitforge.walking import collocate, library, mesh_worker

    _wrap(collocate.Transcription, "_build", lambda tr: f"build {_mesh(tr)} start",
          lambda tr, _: f"build {_mesh(tr)} symbolic end")
    _wrap(collocate.Transcription, "_nlpsol", after=lambda tr, _: f"build {_mesh(tr)} IPOPT instance end")
    _wrap(collocate.Transcription, "solve", after=lambda tr, r: f"solve {_mesh(tr)} end: {r.iterations} iterations, "
                                                               f"IPOPT {r.solve_time_s:.3f} s")
    _wrap(mesh_worker.MeshCheckWorker, "solve", lambda w: "coarse gait sent to the worker",
          lambda w, r: "worker's solve received")
    _wrap(library.GaitLibrary, "remember", after=lambda lib, _: "result remembered")
    _wrap(mesh_worker.MeshCheckWorker, "__init__", after=lambda w, _: "mesh-check worker forked")
    if hasattr(mesh_worker, "core_readings"):
        reading = mesh_worker.idle_core

        def logged() -> bool:
            free = reading()
            log(f"idle core: {free} (cores, runnable, load {mesh_worker.core_readings()})")
            return free

        mesh_worker.idle_core = logged


if __name__ == "__main__":
    log("interpreter up")
    install()
    if "--force-worker" in sys.argv:   # the worker's critical path on a busy machine too
        sys.argv.remove("--force-worker")
        from gaitforge.walking import mesh_worker

        mesh_worker.idle_core = lambda: True
    log("imports done")
    from gaitforge.cli import main

    code = main(sys.argv[1:])
    log("main returned")
    try:
        from gaitforge.cli import _end  # the console entry point's exit, where there is one
    except ImportError:
        sys.exit(code)
    _end(code)
