"""Run an evaluation function over a grid: in-process, in local processes, or on a Dask cluster.

The model-independent engine behind ``gaitforge sweep``. Whatever runs the points,
the calling process alone writes the result folder (see :mod:`gaitforge.study.store`), one point
at a time as each finishes, so the workers need no shared file system and a stored record does
not depend on where it was computed. A point whose function raises is stored as ``failed`` with
the error's message and evaluated again on the next run; it is never silently dropped.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from ..errors import InputError
from ..worker_lifetime import terminate_workers, watch_parent
from .grid import Grid, Point
from .store import PointResult, SweepStore, canonical_json, function_name, lock_folder, read_manifest

#: Points submitted ahead per worker: keeps every worker busy without queueing a whole
#: million-point grid at once (in memory, or on a Dask scheduler).
_AHEAD = 4
_MAX_ERROR = 500

Outcome = tuple[str, "dict[str, Any] | None", "str | None"]
Progress = Callable[[PointResult, int, int], None]


@dataclass(frozen=True)
class SweepSummary:
    """What one :func:`run_sweep` call did.

    ``skipped`` points were already stored as ``ok`` by an earlier run; ``computed`` points
    succeeded in this run; ``failed`` points raised (their messages are in ``failures`` as
    ``(key, message)`` pairs) and will be re-tried by the next run.
    """

    out_dir: Path
    total: int
    skipped: int
    computed: int
    failed: int
    failures: tuple[tuple[str, str], ...] = ()

    @property
    def complete(self) -> bool:
        """True when every grid point is stored with status ``ok``."""
        return self.failed == 0 and self.skipped + self.computed == self.total


def evaluate_point(fn: Callable[[dict], Mapping], point: dict[str, float]) -> Outcome:
    """Call ``fn(point)`` and return ``(status, result, error)``; never raises ``Exception``.

    Runs inside the workers, so it must stay a top-level function (picklable by reference).

    >>> evaluate_point(lambda p: {"y": 2 * p["x"]}, {"x": 1.5})
    ('ok', {'y': 3.0}, None)
    >>> evaluate_point(lambda p: {"y": 1 // p["x"]}, {"x": 0})
    ('failed', None, 'ZeroDivisionError: integer division or modulo by zero')
    """
    try:
        result = fn(dict(point))
        if not isinstance(result, Mapping):
            raise TypeError(f"the evaluation function must return a dict, got {type(result).__name__}")
        return "ok", canonical_json(dict(result)), None
    except Exception as exc:  # noqa: BLE001 - any failure of one point is that point's result
        return "failed", None, _one_line(exc)


def _one_line(exc: BaseException) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= _MAX_ERROR else text[: _MAX_ERROR - 3] + "..."


def resolve_workers(workers: int | None) -> int:
    """Number of local worker processes: ``None`` means the cores this process may use.

    >>> resolve_workers(3)
    3
    """
    if workers is None:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not Linux
            return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {workers!r}")
    return workers


def run_sweep(
    fn: Callable[[dict], Mapping],
    grid: Grid,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    meta: Mapping | None = None,
    connect_timeout: float = 10.0,
) -> SweepSummary:
    """Evaluate ``fn`` at every point of ``grid`` not yet stored in ``out_dir``.

    Parameters
    ----------
    fn : callable
        ``fn(point) -> dict`` with ``point = {name: value}``; must be deterministic for results
        to be identical across back-ends, and picklable (a top-level function or a
        :func:`functools.partial` of one) for ``workers > 1`` and ``scheduler``.
    grid : Grid
        From :func:`~gaitforge.study.grid.parse_grid`.
    out_dir : path
        Result folder; created, or reopened to resume (it must hold the same grid, function
        and ``meta``, else :class:`InputError`).
    workers : int, optional
        Local processes; ``None`` uses every core available, ``1`` runs in this process.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:8786``); the points run
        on its workers, which need gaitforge installed. Excludes ``workers``.
    progress : callable, optional
        ``progress(record, done, total)`` after each point is stored.
    meta : mapping, optional
        JSON-able description of everything else that fixes the results (model, fixed
        parameters), stored in and checked against the manifest.
    connect_timeout : float
        Seconds to wait for the Dask scheduler.

    Returns
    -------
    SweepSummary
    """
    if scheduler is not None and workers is not None:
        raise InputError("--workers and --scheduler exclude each other: the cluster decides its workers")
    n_workers = resolve_workers(workers) if scheduler is None else 0
    total = len(grid)
    with lock_folder(out_dir):
        store = SweepStore.open(out_dir, grid, function_name(fn), meta)
        present = store.present_keys()
        pending: list[Point] = []
        for point in grid.points():
            rec = store.read(point) if point.key in present else None
            if rec is None or rec.status != "ok":
                pending.append(point)
        skipped = total - len(pending)
        outcomes: Iterator[tuple[Point, Outcome]]
        if not pending:
            outcomes = iter(())
        elif scheduler is not None:
            outcomes = _on_dask(fn, pending, scheduler, connect_timeout)
        elif n_workers == 1 or len(pending) <= 1:
            outcomes = ((p, evaluate_point(fn, p.as_dict())) for p in pending)
        else:
            outcomes = _on_processes(fn, pending, min(n_workers, len(pending)))
        done, computed = skipped, 0
        failures: list[tuple[str, str]] = []
        for point, (status, result, error) in outcomes:
            record = PointResult(point.index, point.key, point.as_dict(), status, result, error)
            store.write(record)
            done += 1
            if status == "ok":
                computed += 1
            else:
                failures.append((point.key, error or ""))
            if progress is not None:
                progress(record, done, total)
    return SweepSummary(Path(out_dir), total, skipped, computed, len(failures), tuple(failures))


def collect(out_dir: str | os.PathLike) -> tuple[PointResult, ...]:
    """Every point of the sweep in ``out_dir`` in grid order, ``status="pending"`` if not run.

    Reads only; safe while the sweep is still running.
    """
    manifest = read_manifest(out_dir)
    return tuple(SweepStore(Path(out_dir), Grid.from_json(manifest["axes"])).records())


def _on_processes(fn, pending: Sequence[Point], n_workers: int) -> Iterator[tuple[Point, Outcome]]:
    try:
        pickle.dumps(fn)
    except Exception as exc:  # noqa: BLE001 - whatever pickling raises, the cause is the same
        raise InputError(f"the evaluation function cannot be sent to worker processes ({_one_line(exc)}); "
                         "use a top-level function") from None
    # "spawn": fork would copy the parent's threads and locks (CasADi, Dask, logging) mid-state,
    # and is what macOS and Windows cannot do anyway; one start method everywhere.
    executor = cf.ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=watch_parent, initargs=(os.getpid(),))
    queue = iter(pending)
    inflight: dict[cf.Future, Point] = {}

    def submit_next() -> None:
        point = next(queue, None)
        if point is not None:
            inflight[executor.submit(evaluate_point, fn, point.as_dict())] = point

    try:
        for _ in range(_AHEAD * n_workers):
            submit_next()
        while inflight:
            finished, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
            for future in finished:
                point = inflight.pop(future)
                yield point, _outcome(future)
                submit_next()
    except BaseException:
        # Ctrl-C (or the consumer stopping): the points in progress may run for minutes, so
        # the workers are terminated rather than waited for; their points stay unstored and a
        # rerun computes them. concurrent.futures has no public way to stop a running task.
        terminate_workers(executor)
        raise
    executor.shutdown(wait=True, cancel_futures=True)


def _on_dask(fn, pending: Sequence[Point], address: str, timeout: float) -> Iterator[tuple[Point, Outcome]]:
    try:
        import distributed
    except ImportError:  # pragma: no cover - a declared dependency
        raise InputError("--scheduler needs the 'distributed' package: "
                         "pip install 'dask[distributed]'") from None
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a bad address
        raise InputError(f"--scheduler {address}: cannot connect ({_one_line(exc)})") from None
    try:
        n_ahead = _AHEAD * max(1, sum(client.nthreads().values()))
        queue = iter(pending)
        inflight: dict[Any, Point] = {}
        stream = distributed.as_completed(loop=client.loop)

        def submit_next() -> None:
            point = next(queue, None)
            if point is not None:
                future = client.submit(evaluate_point, fn, point.as_dict(), pure=False)
                inflight[future] = point
                stream.add(future)

        for _ in range(n_ahead):
            submit_next()
        for future in stream:
            point = inflight.pop(future)
            yield point, _outcome(future)
            future.release()
            submit_next()
    finally:
        client.close()


def _outcome(future) -> Outcome:
    """The worker's outcome; a worker lost or unable to run ``fn`` fails the point (re-tried next run)."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - BrokenProcessPool, KilledWorker, unpicklable result
        return "failed", None, f"worker error: {_one_line(exc)}"
