"""The mesh check's transcription built on the second core while this process solves the coarse mesh.

:func:`~.continuation.solve_gait` needs two NLPs, the coarse mesh's and the 1.5x finer one of the
mesh check (:func:`~.continuation.refine_mesh`), and building one costs about as much as its
solves (docs/walking.md, "Performance"). CasADi holds the interpreter lock while it builds, so a
thread does not help; a forked process does. :class:`MeshCheckWorker` forks before this process
builds anything, builds the finer NLP there, waits for the coarse gait interpolated onto its
mesh, solves and verifies exactly as :func:`~.continuation.refine_mesh` would here, and sends the
solution back. IPOPT is deterministic, so the result is the in-process one, bit for bit (tested).

Only where ``fork`` is the safe default (Linux) and a core is idle (:func:`idle_core`): a forked
worker shares its parent's share of a busy machine, so there it only adds a process (measured in
docs/walking.md, "Performance"). Elsewhere, or when the worker fails in any way, the caller
solves in-process as before.
"""

from __future__ import annotations

import os
import sys
from typing import NoReturn

from .gait import GaitSolution, WalkingNLP
from .problem import GaitProblem


def available() -> bool:
    """Whether this platform forks safely before any CasADi object is built (Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def idle_core(cores: int | None = None, load: float | None = None) -> bool:
    """Whether a second core is free: at least two cores and a one-minute load average
    (``os.getloadavg``) at most ``cores - 1``.

    >>> idle_core(2, 0.4), idle_core(2, 1.6), idle_core(1, 0.0)
    (True, False, False)
    """
    cores = (os.cpu_count() or 1) if cores is None else cores
    if load is None:
        try:
            load = os.getloadavg()[0]
        except OSError:
            return False
    return cores >= 2 and load <= cores - 1


def _serve(problem: GaitProblem, nodes: tuple[int, ...], solver: str, conn, prebuild: str = "cold") -> None:
    """The worker: build, wait for ``(guess, p)`` (or None: not needed), solve, send it back,
    and end at once (:func:`_leave`)."""
    try:
        nlp = WalkingNLP(problem, nodes, solver, prebuild=prebuild)
        message = conn.recv()
        if message is None:
            _leave(conn)
        guess, p, duals = message
        if duals is not None and (len(duals[0]) != nlp.tr.n_g or len(duals[1]) != nlp.tr.n_w):
            duals = None
        conn.send(("ok", nlp.solve(problem, guess, p, verify=True, duals=duals)))
        _leave(conn)
    except KeyboardInterrupt:   # Ctrl-C reaches the whole process group: the parent reports it
        pass
    except Exception as exc:    # the parent then solves in-process (and meets the error itself)
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _leave(conn) -> NoReturn:
    """End the worker now, its work sent: returning would first free its NLP's symbolic graphs
    (tens of milliseconds, docs/walking.md "Performance") while the parent waits in
    :meth:`MeshCheckWorker.close`. Nothing is lost: the worker writes no file, and what it
    inherited in its stream buffers was flushed by :mod:`multiprocessing` before the fork."""
    conn.close()
    os._exit(0)


class MeshCheckWorker:
    """A forked process that builds the :class:`~.gait.WalkingNLP` of ``(problem, nodes)`` now
    and solves on it once, from the guess :meth:`solve` sends. ``prebuild="warm"`` builds the
    IPOPT instance of primal-dual starts first, for a solve expected to get multipliers.

    Use as a context manager (the process never outlives the ``with`` block).
    """

    def __init__(self, problem: GaitProblem, nodes, solver: str = "ipopt", prebuild: str = "cold"):
        import multiprocessing as mp

        self.problem, self.nodes = problem, tuple(int(n) for n in nodes)
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(problem, self.nodes, solver, child, prebuild), daemon=True,
                                 name="gaitforge-mesh-check")
        self._proc.start()
        child.close()

    def solve(self, guess, p, duals=None) -> GaitSolution | None:
        """The verified solve from ``(guess, p)`` (and multipliers ``duals``, dropped if they do
        not fit) on the worker's mesh, or None if the worker failed (the caller then solves
        in-process)."""
        try:
            self._conn.send((guess, p, duals))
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

    def __enter__(self) -> MeshCheckWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
