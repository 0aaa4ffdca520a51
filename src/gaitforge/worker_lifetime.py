"""Worker processes that end with their parent, and process pools stopped at once.

Shared by the parallel sweep (:mod:`gaitforge.study.execute`), the report's two-core stages
(:mod:`gaitforge.reproduce.workers`) and the parallel robustness margins
(:mod:`gaitforge.control.robustness`): a SIGKILLed parent cannot shut its workers down, and a
Ctrl-C must not wait minutes for the points in progress.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading
import time


def watch_parent(parent_pid: int) -> None:
    """Worker initialiser: exit when the parent process dies.

    A SIGKILLed parent cannot shut its pool down, and ``ProcessPoolExecutor`` workers would then
    wait for work forever; polling the parent id lets them go within half a second.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(3)

    threading.Thread(target=watch, name="gaitforge-parent-watch", daemon=True).start()


def terminate_workers(executor: cf.ProcessPoolExecutor) -> None:
    """Terminate and join a process pool's workers, then release the pool."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.join(timeout=5.0)
