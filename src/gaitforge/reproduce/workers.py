"""Two independent pieces of a stage at once: one here, one in a worker process (two cores).

A stage with two such pieces (``beyond_closed_loop``: the two optima's walks, then their
animations; ``beyond_feet``: the five-link sweep beside the seven-link one and its closed loop)
hands one to :func:`beside`: the machine's two cores are both busy, never three processes.
The worker is spawned (CasADi and Matplotlib are not fork-safe), ignores SIGINT (the terminal
sends it to the whole process group and this process decides: Ctrl-C here terminates the
worker at once), starts with one BLAS thread and exits when this process dies. It writes no result file: it returns its
value, and the stage's output is written by the runner as any other.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from typing import Callable, TypeVar

T = TypeVar("T")
U = TypeVar("U")


def beside(here: Callable[[], T], there: Callable[[], U]) -> tuple[T, U]:
    """``(here(), there())``, ``there`` (picklable: a module-level function or a
    :func:`functools.partial` of one) run in a spawned worker process meanwhile. An error or
    Ctrl-C in either ends both."""
    import multiprocessing as mp

    from ..control.robustness import one_blas_thread
    from ..worker_lifetime import terminate_workers

    executor = cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_worker_start,
                                      initargs=(os.getpid(),))
    try:
        with one_blas_thread():    # the worker is started here, its environment with it
            future = executor.submit(there)
        mine = here()
        while True:    # a timed wait, so that Ctrl-C is seen at once
            try:
                theirs = future.result(timeout=0.5)
                break
            except cf.TimeoutError:
                continue
    except BaseException:
        terminate_workers(executor)
        raise
    executor.shutdown(wait=True)
    return mine, theirs


def _worker_start(parent: int) -> None:
    import signal

    from ..worker_lifetime import watch_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent)
