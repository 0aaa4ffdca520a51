"""The mesh check's transcription built on the second core while this process solves the coarse mesh.

:func:`~.continuation.solve_gait` needs two NLPs, the coarse mesh's and the 1.5x finer one of the
mesh check (:func:`~.continuation.refine_mesh`), and building one costs about as much as its
solves (docs/walking.md, "Performance"). CasADi holds the interpreter lock while it builds, so a
thread does not help; a forked process does. :class:`MeshCheckWorker` forks before this process
builds anything, builds the finer NLP there, waits for the coarse gait interpolated onto its
mesh, solves and verifies exactly as :func:`~.continuation.refine_mesh` would here, and sends the
solution back. IPOPT is deterministic, so the result is the in-process one, bit for bit (tested).

:class:`ForkedSolve` is the mechanism (build now, serve one message, end), shared with the
general walking path's mesh check (:func:`~.general_starts.solve_with_stored_starts`).

Only where ``fork`` is the safe default (Linux) and a core is idle now (:func:`idle_core`): a forked
worker shares its parent's share of a busy machine, so there it only adds a process (measured in
docs/walking.md, "Performance"). Elsewhere, or when the worker fails in any way, the caller
solves in-process as before.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import NoReturn, Self

from .gait import GaitSolution, SolverCache, nlp_for
from .problem import GaitProblem


def available() -> bool:
    """Whether this platform forks safely before any CasADi object is built (Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def free_core(cores: int, runnable: int | None, load: float | None = None) -> bool:
    """Whether a core is free for the worker, from the readings :func:`core_readings` takes.

    ``cores`` is the number of cores this process may run on; ``runnable`` the number of
    threads the kernel has running or ready to run at this instant, this process's own thread
    included (the 4th field of ``/proc/loadavg``); ``load`` the one-minute load average, used
    only when there is no instantaneous reading (``runnable`` None). A core is free when at
    least two exist and the others' threads (``runnable - 1``) leave one of them unused. The
    instantaneous count, not the one-minute average: a benchmark's (or a script's) own earlier
    walks keep the average above 1 for a minute after they ended, and the worker would then be
    refused on a machine that is idle (docs/walking.md, "Performance").

    >>> free_core(2, 1), free_core(2, 2), free_core(1, 1), free_core(4, 3)
    (True, False, False, True)
    >>> free_core(2, None, 0.4), free_core(2, None, 1.6), free_core(2, None, None)
    (True, False, False)
    """
    if cores < 2:
        return False
    if runnable is not None:
        return runnable - 1 <= cores - 2
    return load is not None and load <= cores - 1


def core_readings() -> tuple[int, int | None, float | None]:
    """``(cores, runnable, load)`` for :func:`free_core`: the cores this process may use
    (``os.sched_getaffinity``, else ``os.cpu_count``), the runnable threads now (``/proc/loadavg``,
    None where it cannot be read) and, only then, the one-minute load average (None if unknown)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return cores, int(f.read().split()[3].split("/")[0]), None
    except (OSError, IndexError, ValueError):
        pass
    try:
        return cores, None, os.getloadavg()[0]
    except (AttributeError, OSError):
        return cores, None, None


def idle_core() -> bool:
    """Whether a second core is free now (:func:`free_core` of :func:`core_readings`)."""
    return free_core(*core_readings())


def _serve(build, serve, conn) -> None:
    """The worker: ``build()``, wait for one message (None: not needed), send back
    ``serve(built, message)`` and end at once (:func:`_leave`)."""
    # the parent stops a worker it no longer needs with SIGTERM, which must end it silently:
    # the handler inherited from the command line raises KeyboardInterrupt, and one landing
    # while the worker cleans up after Ctrl-C printed a traceback
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        built = build()
        message = conn.recv()
        if message is None:
            _leave(conn)
        conn.send(("ok", serve(built, message)))
        _leave(conn)
    except KeyboardInterrupt:   # Ctrl-C reaches the whole process group: the parent reports it
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except Exception as exc:    # the parent then solves in-process (and meets the error itself)
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _leave(conn) -> NoReturn:
    """End the worker now, its work sent: returning would first free its NLP's symbolic graphs
    (tens of milliseconds, docs/walking.md "Performance") while the parent waits in
    :meth:`ForkedSolve.close`. Nothing is lost: the worker writes no file, and what it
    inherited in its stream buffers was flushed by :mod:`multiprocessing` before the fork."""
    conn.close()
    os._exit(0)


class ForkedSolve:
    """A forked process that runs ``build()`` now and, for the one message :meth:`ask` sends
    it, ``serve(built, message)``, whose result it sends back (pickled). ``build`` and ``serve``
    are not pickled (the process is forked), so they may be closures; the message and the
    result are.

    Use as a context manager (the process never outlives the ``with`` block).
    """

    def __init__(self, build, serve, name: str = "gaitforge-mesh-check"):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(build, serve, child), daemon=True, name=name)
        self._proc.start()
        child.close()

    def ask(self, message):
        """``serve(built, message)`` from the worker, or None if the worker failed (the caller
        then computes it in-process)."""
        try:
            self._conn.send(message)
            tag, payload = self._conn.recv()
        except (EOFError, OSError):
            return None
        return payload if tag == "ok" else None

    def close(self) -> None:
        """Tell a waiting worker it is not needed; stop it if it does not end at once."""
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=0.2)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5.0)
        self._conn.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _build_walking_nlp(problem: GaitProblem, nodes, solver: str, prebuild: str):
    # in a cache of its own, the NLP's formulation keeps the contact-dynamics Functions it
    # built, which the guess's packing needs again (:meth:`~.formulation_full.FullFormulation.from_full`)
    nlp = nlp_for(problem, nodes, solver, SolverCache(max_nlps=1), prebuild=prebuild)
    nlp.prepare_verification()   # while the coarse solve runs, not after it
    return nlp


def _solve_walking(problem: GaitProblem, nlp, message) -> GaitSolution:
    guess, p, duals = message
    if duals is not None and (len(duals[0]) != nlp.tr.n_g or len(duals[1]) != nlp.tr.n_w):
        duals = None
    return nlp.solve(problem, guess, p, verify=True, duals=duals)


class MeshCheckWorker(ForkedSolve):
    """A forked process that builds the :class:`~.gait.WalkingNLP` of ``(problem, nodes)`` now
    and solves on it once, from the guess :meth:`solve` sends. ``prebuild="warm"`` builds the
    IPOPT instance of primal-dual starts first, for a solve expected to get multipliers.

    Use as a context manager (the process never outlives the ``with`` block).
    """

    def __init__(self, problem: GaitProblem, nodes, solver: str = "ipopt", prebuild: str = "cold"):
        self.problem, self.nodes = problem, tuple(int(n) for n in nodes)
        super().__init__(lambda: _build_walking_nlp(problem, self.nodes, solver, prebuild),
                         lambda nlp, message: _solve_walking(problem, nlp, message))

    def solve(self, guess, p, duals=None) -> GaitSolution | None:
        """The verified solve from ``(guess, p)`` (and multipliers ``duals``, dropped if they do
        not fit) on the worker's mesh, or None if the worker failed (the caller then solves
        in-process)."""
        return self.ask((guess, p, duals))

