"""The sweep result folder: one JSON file per finished point, plus a manifest.

Layout of ``OUT/``::

    sweep.json              manifest: grid axes, evaluated function, caller's metadata
    points/<key>.json       one record per point, written atomically when the point finishes
    .lock                   held (flock) while a sweep runs, so two runs cannot share a folder

A killed sweep, rerun with the same command, must skip what is done, lose
nothing and duplicate nothing. Hence: every file goes through :mod:`gaitforge.io` (complete or
absent, never half-written); a point's file name is its grid key, so a point can exist at most
once; leftover ``.tmp-*`` files of a killed run are removed on reopening; and the manifest is
compared with the new request so that a different grid never mixes into an old folder.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

from ..errors import InputError
from ..io import clean_partial, to_jsonable, write_json
from .grid import Grid, Point

MANIFEST = "sweep.json"
POINTS = "points"
LOCK = ".lock"
FORMAT = "gaitforge-sweep/1"
#: What :func:`gaitforge.io.atomic_path` names a temporary manifest (prefix + random + suffix).
TMP_PREFIX = ".tmp-"
MANIFEST_TMP_SUFFIX = "*.json"

fcntl: Any
try:  # POSIX only; elsewhere the folder is simply not locked.
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


@dataclass(frozen=True)
class PointResult:
    """The record of one grid point.

    ``status`` is ``"ok"`` (``result`` holds the function's dict), ``"failed"`` (``error`` holds
    the exception's one-line message; the point is re-tried on the next run) or ``"pending"``
    (not evaluated yet; only :func:`~gaitforge.study.execute.collect` reports it).
    """

    index: int
    key: str
    point: dict[str, float]
    status: str
    result: dict[str, Any] | None = None
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "key": self.key, "point": self.point, "status": self.status,
                "result": self.result, "error": self.error}


def canonical_json(obj: Any) -> Any:
    """``obj`` as plain JSON values: NumPy/dataclasses converted, non-finite floats -> ``None``.

    Applied to every result, so that a result is stored identically whichever process made it.

    >>> import numpy as np
    >>> canonical_json({"w": np.float64(2.5), "beta": [float("nan"), 1]})
    {'w': 2.5, 'beta': [None, 1]}
    """
    def walk(x):
        if isinstance(x, float):
            return x if x == x and abs(x) != float("inf") else None
        if isinstance(x, dict):
            return {k: walk(v) for k, v in x.items()}
        if isinstance(x, list):
            return [walk(v) for v in x]
        return x

    out = walk(to_jsonable(obj))
    json.dumps(out, allow_nan=False)  # raises TypeError for anything JSON cannot hold
    return out


def function_name(fn) -> str:
    """Stable identity of an evaluation function for the manifest (``module:qualname``).

    A :func:`functools.partial` includes its bound arguments, which change what it computes;
    their ``repr`` must be the same in every run (plain values, frozen dataclasses), else a
    resumed sweep could not be recognised, so an object shown by its address is refused.

    >>> import functools, math
    >>> function_name(functools.partial(math.pow, 2.0))
    'math:pow(2.0)'
    """
    import functools

    if isinstance(fn, functools.partial):
        bound = [repr(a) for a in fn.args] + [f"{k}={v!r}" for k, v in sorted(fn.keywords.items())]
        unstable = [b for b in bound if " at 0x" in b]
        if unstable:
            raise TypeError(f"sweep function argument {unstable[0]} has no stable repr; "
                            "bind plain values or dataclasses, and describe the rest in meta")
        return f"{function_name(fn.func)}({', '.join(bound)})"
    return f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', type(fn).__qualname__)}"


@dataclass(frozen=True)
class SweepStore:
    """A result folder opened for one grid; create with :meth:`open`."""

    root: Path
    grid: Grid

    @classmethod
    def open(cls, root: str | os.PathLike, grid: Grid, function: str,
             meta: Mapping | None = None) -> "SweepStore":
        """Create ``root`` for ``grid`` or reopen it, checking it holds the same sweep.

        Raises :class:`InputError` if the folder holds a sweep of another grid, function or
        metadata, or a ``points/`` folder without a manifest. Call it under
        :func:`lock_folder` when about to write.
        """
        root = Path(root)
        manifest = _manifest(grid, function, meta)
        path = root / MANIFEST
        if path.exists():
            old = read_manifest(root)
            if old != manifest:
                raise InputError(f"{root}: holds a different sweep ({_describe(old)}), not "
                                 f"{_describe(manifest)}; use another folder or the same command")
        elif (root / POINTS).exists():
            raise InputError(f"{root}: has a {POINTS}/ folder but no {MANIFEST}; "
                             "not a gaitforge sweep folder")
        else:
            write_json(path, manifest)
        (root / POINTS).mkdir(parents=True, exist_ok=True)
        return cls(root, grid)

    def path(self, key: str) -> Path:
        return self.root / POINTS / f"{key}.json"

    def read(self, point: Point) -> PointResult | None:
        """The stored record of ``point``, or ``None`` if absent or unreadable."""
        try:
            data = json.loads(self.path(point.key).read_text(encoding="utf-8"))
            if data["key"] != point.key or data["status"] not in ("ok", "failed"):
                return None
            return PointResult(point.index, point.key, point.as_dict(), data["status"],
                               data.get("result"), data.get("error"))
        except (OSError, ValueError, KeyError, TypeError):
            # An unreadable file cannot be a finished result (writes are atomic); recompute it.
            return None

    def present_keys(self) -> set[str]:
        """Keys that have a file in ``points/`` (one directory listing, not one stat per point)."""
        folder = self.root / POINTS
        if not folder.is_dir():
            return set()
        return {p.name[: -len(".json")] for p in folder.iterdir() if p.name.endswith(".json")}

    def records(self) -> Iterator[PointResult]:
        """Every grid point in grid order, ``status="pending"`` where nothing is stored."""
        present = self.present_keys()
        for point in self.grid.points():
            rec = self.read(point) if point.key in present else None
            yield rec or PointResult(point.index, point.key, point.as_dict(), "pending")

    def write(self, record: PointResult) -> Path:
        """Store one point's record atomically (replacing a failed attempt, if any)."""
        return write_json(self.path(record.key), record.to_json())


@contextlib.contextmanager
def lock_folder(root: str | os.PathLike) -> Iterator[Path]:
    """Hold ``root``'s lock (creating the folder); remove what a killed run left half-written.

    The lock is an ``flock`` on ``root/.lock``, released by the kernel even on SIGKILL, so it
    never needs manual clean-up. It is taken before the manifest is read or written, so two
    sweeps started together cannot both claim a fresh folder, and temporary files are removed
    only once it is held: before that they may belong to a running sweep.
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: exists and is not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
        (root / LOCK).touch()
    except OSError as exc:
        raise InputError(f"{root}: cannot use as a sweep folder ({exc.strerror or exc})") from None
    if fcntl is None:  # pragma: no cover - Windows
        _clean(root)
        yield root
        return
    with open(root / LOCK, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"{root}: another sweep is running in this folder") from None
        try:
            _clean(root)
            yield root
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _clean(root: Path) -> None:
    # Only the sweep's own files: OUT may be shared with other output (figures, a report)
    # whose temporary files belong to other writers.
    if (root / POINTS).is_dir():
        clean_partial(root / POINTS)
    for tmp in root.glob(f"{TMP_PREFIX}{MANIFEST_TMP_SUFFIX}"):
        tmp.unlink(missing_ok=True)


def _manifest(grid: Grid, function: str, meta: Mapping | None) -> dict[str, Any]:
    # Round-trip through JSON so that the comparison with a stored manifest is exact
    # (tuples become lists, NumPy scalars plain numbers).
    body = {"format": FORMAT, "function": function, "axes": grid.to_json(), "size": len(grid),
            "meta": canonical_json(dict(meta or {}))}
    return json.loads(json.dumps(body, sort_keys=True))


def read_manifest(root: str | os.PathLike) -> dict[str, Any]:
    """Load ``root/sweep.json``; :class:`InputError` if it is missing or not a sweep manifest."""
    path = Path(root) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{root}: no {MANIFEST}; not a gaitforge sweep folder") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable sweep manifest ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"{path}: not a {FORMAT} manifest")
    return data


def _describe(manifest: Mapping[str, Any]) -> str:
    try:
        axes = Grid.from_json(manifest["axes"]).describe()
    except (InputError, KeyError):
        axes = "unreadable grid"
    extra = f", meta {json.dumps(manifest.get('meta'), sort_keys=True)}" if manifest.get("meta") else ""
    return f"{axes} of {manifest.get('function')}{extra}"
