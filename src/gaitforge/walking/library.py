"""A library of solved gaits: exact results remembered, and stored starts for new speeds.

Two uses of the per-user cache (:class:`gaitforge.cache.Cache`), both explicit: a caller that
passes a :class:`GaitLibrary` to :func:`~.continuation.solve_gait` gets them, one that does not
gets today's search unchanged.

* **Remembered results** (cache kind ``"gait"``): a solve of the very same problem (every field
  of :class:`~.problem.GaitProblem`, the mesh policy, the solver) by the very same code (a
  fingerprint of gaitforge's source files is part of the key) returns the stored solution. IPOPT
  is deterministic, so the stored solution *is* what the search would return again.
* **Stored starts** (cache kind ``"start"``): for one problem *structure* (everything but the
  speed, on one mesh) a table of solved coarse-mesh decision vectors by speed. A new speed
  within :attr:`GaitLibrary.radius` of a stored one starts IPOPT there instead of running the
  multistart and the continuations in speed; a start that fails falls back on the full search.
  The table a user's runs fill is merged with the one shipped for the built-in five-link biped
  (``walking/data/five_link_starts.npz``, written by :func:`write_shipped_starts` from the
  speed sweep), which is used only when its layout fits the current transcription.

The stored starts are a heuristic (a neighbour's optimum may lie on another branch); the test
suite checks on the sweep's speeds that a library start is never dearer than the full search
beyond the solver tolerance (docs/walking.md, "Performance").
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..cache import Cache
from .gait import GaitSolution, PhaseData
from .problem import GaitProblem

GAIT_KIND = "gait"
"""Cache kind of remembered results."""
START_KIND = "start"
"""Cache kind of stored-start tables."""
SHIPPED_STARTS = "five_link_starts.npz"
"""The shipped table (package data of :mod:`gaitforge.walking`, folder ``data``)."""

_SCALARS = ("formulation", "success", "status", "iterations", "solve_time_s", "cost_per_m", "step_length",
            "impulse", "step_time", "max_violation", "contact_drift", "resim_error", "mesh_converged",
            "total_solve_time_s", "total_iterations")
_ARRAYS = ("w", "static", "lam_g", "lam_x")
_PHASE_FIELDS = ("t", "q", "v", "u", "forces")


def code_fingerprint() -> str:
    """SHA-256 of gaitforge's Python source files (their paths and bytes), so that a result
    remembered by one version of the code is never returned by another."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _problem_parts(problem: GaitProblem, *, with_speed: bool) -> dict:
    parts = {f.name: getattr(problem, f.name) for f in dataclasses.fields(problem)
             if f.name not in ("model", "speed", "nodes")}
    parts["model"] = "five_link" if problem.model is None else problem.model
    if with_speed:
        parts["speed"] = problem.speed
        parts["nodes"] = list(problem.nodes)
    return parts


def result_parts(problem: GaitProblem, mesh_tol, max_levels: int, solver: str, fingerprint: str) -> dict:
    """Everything that determines :func:`~.continuation.solve_gait`'s result."""
    return {"problem": _problem_parts(problem, with_speed=True), "mesh_tol": mesh_tol,
            "max_levels": max_levels, "solver": solver, "code": fingerprint}


def structure_parts(problem: GaitProblem, nodes) -> dict:
    """What a stored start must share with the problem it starts: all but the speed (and a
    fixed step length, which only bounds one variable)."""
    parts = _problem_parts(problem, with_speed=False)
    parts.pop("step_length")
    parts["nodes"] = list(nodes)
    return parts


# ---------------------------------------------------------------------------- solutions as bytes
def dump_solution(sol: GaitSolution) -> bytes:
    """A solution as bytes (NumPy ``.npz``, no pickle); :func:`load_solution` inverts it."""
    meta = {name: getattr(sol, name) for name in _SCALARS}
    meta["nodes"] = list(sol.nodes)
    meta["mesh_history"] = [list(m) for m in sol.mesh_history]
    arrays: dict[str, Any] = {name: np.asarray(getattr(sol, name)) for name in _ARRAYS
                              if getattr(sol, name) is not None}
    for i, ph in enumerate(sol.phases):
        arrays.update({f"phase{i}_{name}": np.asarray(getattr(ph, name)) for name in _PHASE_FIELDS})
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
    return buf.getvalue()


def load_solution(data: bytes, problem: GaitProblem) -> GaitSolution:
    """The solution :func:`dump_solution` wrote, for ``problem`` (the one its key was made of).

    Raises ``ValueError`` (or ``KeyError``) on a payload that is not such a solution.
    """
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        meta = json.loads(z["meta"].tobytes().decode())
        single, double = (PhaseData(**{name: np.array(z[f"phase{i}_{name}"]) for name in _PHASE_FIELDS})
                          for i in range(2))
        arrays: dict[str, Any] = {name: np.array(z[name]) if name in z.files else None for name in _ARRAYS}
    return GaitSolution(problem=problem, nodes=tuple(meta["nodes"]), phases=(single, double),
                        mesh_history=tuple(tuple(m) for m in meta["mesh_history"]),
                        **{name: meta[name] for name in _SCALARS}, w=arrays["w"], static=arrays["static"],
                        lam_g=arrays["lam_g"], lam_x=arrays["lam_x"])


# ---------------------------------------------------------------------------- stored starts
@dataclasses.dataclass(frozen=True)
class StartTable:
    """Solved coarse-mesh gaits of one structure: ``speeds (k,)`` m/min, ``costs (k,)`` and the
    scaled decision vectors ``w (k, n_w)``."""

    speeds: np.ndarray
    costs: np.ndarray
    w: np.ndarray

    @staticmethod
    def empty(n_w: int) -> StartTable:
        return StartTable(np.zeros(0), np.zeros(0), np.zeros((0, n_w)))

    def with_gait(self, speed: float, cost: float, w: np.ndarray) -> StartTable:
        """This table with ``(speed, cost, w)`` added (replacing an entry at the same speed)."""
        keep = ~np.isclose(self.speeds, speed, rtol=0.0, atol=1e-9)
        order = np.argsort(np.append(self.speeds[keep], speed), kind="stable")
        return StartTable(np.append(self.speeds[keep], speed)[order], np.append(self.costs[keep], cost)[order],
                          np.vstack([self.w[keep], np.asarray(w, float)[None, :]])[order])

    def merged(self, other: StartTable) -> StartTable:
        table = self
        for v, c, w in zip(other.speeds, other.costs, other.w):
            if not np.any(np.isclose(table.speeds, v, rtol=0.0, atol=1e-9)):
                table = table.with_gait(float(v), float(c), w)
        return table

    def nearest(self, speed: float, radius: float) -> list[tuple[float, np.ndarray]]:
        """``(speed, w)`` of the nearest stored gait below (or at) ``speed`` and of the nearest
        above it, those within ``radius`` (m/min): zero, one or two starts, nearest first."""
        out = []
        for side in (self.speeds <= speed, self.speeds > speed):
            idx = np.flatnonzero(side & (np.abs(self.speeds - speed) <= radius))
            if idx.size:
                i = int(idx[np.argmin(np.abs(self.speeds[idx] - speed))])
                out.append((float(self.speeds[i]), self.w[i]))
        return sorted(out, key=lambda sw: abs(sw[0] - speed))

    def dump(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, speeds=self.speeds, costs=self.costs, w=self.w)
        return buf.getvalue()

    @staticmethod
    def load(data: bytes) -> StartTable:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            table = StartTable(np.array(z["speeds"], float), np.array(z["costs"], float), np.array(z["w"], float))
        if table.w.ndim != 2 or not (len(table.speeds) == len(table.costs) == table.w.shape[0]):
            raise ValueError("a start table's arrays disagree in length")
        return table


def structure_digest(problem: GaitProblem, nodes) -> str:
    """SHA-256 of :func:`structure_parts` (no versions: a stored start stays a good start
    across upgrades; the layout check in :meth:`GaitLibrary.starts_for` catches a changed NLP)."""
    from ..cache import canonical_json

    return hashlib.sha256(canonical_json(structure_parts(problem, nodes)).encode()).hexdigest()


def shipped_starts(digest: str) -> StartTable | None:
    """The shipped table of the structure with this digest, or None."""
    try:
        data = resources.files("gaitforge.walking").joinpath("data", SHIPPED_STARTS).read_bytes()
    except (FileNotFoundError, OSError):
        return None
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        if f"{digest}_speeds" not in z.files:
            return None
        return StartTable(*(np.array(z[f"{digest}_{name}"], float) for name in ("speeds", "costs", "w")))


@dataclasses.dataclass(frozen=True)
class GaitLibrary:
    """Remembered results and stored starts in ``store`` (see the module notes).

    Parameters
    ----------
    store : gaitforge.cache.Cache
        Where results and start tables live (``Cache(enabled=False)`` remembers nothing).
    radius : float
        Largest speed difference (m/min) between a stored start and the problem it starts.
    shipped : bool
        Also use the table shipped for the built-in five-link biped.
    """

    store: Cache
    radius: float = 4.0
    shipped: bool = True

    def recall(self, problem: GaitProblem, mesh_tol, max_levels: int, solver: str) -> GaitSolution | None:
        """The remembered result of this exact solve, or None."""
        key = self.store.key(GAIT_KIND, result_parts(problem, mesh_tol, max_levels, solver, code_fingerprint()))
        data = self.store.get(GAIT_KIND, key)
        if data is None:
            return None
        try:
            return dataclasses.replace(load_solution(data, problem), start="remembered")
        except (ValueError, KeyError, TypeError) as exc:
            self.store.discard(self.store.path(GAIT_KIND, key), f"not a stored gait ({exc})")
            return None

    def remember(self, sol: GaitSolution, mesh_tol, max_levels: int, solver: str) -> None:
        """Store a successful result of :func:`~.continuation.solve_gait` (failures are not kept)."""
        if not sol.success:
            return
        parts = result_parts(sol.problem, mesh_tol, max_levels, solver, code_fingerprint())
        self.store.put(GAIT_KIND, self.store.key(GAIT_KIND, parts), dump_solution(sol))

    def table(self, problem: GaitProblem, nodes) -> StartTable | None:
        """The stored starts of the problem's structure (the user's merged over the shipped)."""
        digest = structure_digest(problem, nodes)
        key = self.store.key(START_KIND, {"structure": digest})
        data = self.store.get(START_KIND, key)
        table = None
        if data is not None:
            try:
                table = StartTable.load(data)
            except (ValueError, KeyError) as exc:
                self.store.discard(self.store.path(START_KIND, key), f"not a start table ({exc})")
        shipped = shipped_starts(digest) if self.shipped else None
        if shipped is not None:
            table = shipped if table is None else table.merged(shipped)
        return table

    def starts_for(self, problem: GaitProblem, nodes, n_w: int) -> list[tuple[float, np.ndarray]]:
        """``(speed, w)`` of the nearest stored starts below and above the problem's speed
        (within :attr:`radius`) that fit a transcription with ``n_w`` variables."""
        table = self.table(problem, nodes)
        if table is None or table.w.shape[1] != n_w:
            return []
        return table.nearest(problem.speed, self.radius)

    def add_start(self, sol: GaitSolution) -> None:
        """Add a successful solution's decision vector to its structure's table (read, add,
        replace atomically: two runs adding at once may keep only one of the two)."""
        if not sol.success or sol.w is None:
            return
        key = self.store.key(START_KIND, {"structure": structure_digest(sol.problem, sol.nodes)})
        data = self.store.get(START_KIND, key)
        try:
            table = StartTable.load(data) if data is not None else StartTable.empty(len(sol.w))
        except (ValueError, KeyError):
            table = StartTable.empty(len(sol.w))
        if table.w.shape[1] != len(sol.w):
            table = StartTable.empty(len(sol.w))
        table = table.with_gait(sol.problem.speed, sol.cost_per_m, sol.w)
        self.store.put(START_KIND, key, table.dump())


def write_shipped_starts(solutions, path) -> int:
    """Write the shipped table from coarse-mesh solutions (the speed sweep's); returns the
    number of gaits written. One table per structure, keyed by :func:`structure_digest`."""
    tables: dict[str, StartTable] = {}
    for sol in solutions:
        if not sol.success or sol.w is None:
            continue
        digest = structure_digest(sol.problem, sol.nodes)
        table = tables.get(digest, StartTable.empty(len(sol.w)))
        tables[digest] = table.with_gait(sol.problem.speed, sol.cost_per_m, sol.w)
    arrays = {f"{d}_{name}": getattr(t, name) for d, t in tables.items() for name in ("speeds", "costs", "w")}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    from ..io import write_bytes

    write_bytes(path, buf.getvalue())
    return sum(len(t.speeds) for t in tables.values())


def main(argv=None) -> int:
    """``python -m gaitforge.walking.library [PATH]``: rewrite the shipped table from the
    four-case speed sweep of the built-in five-link biped (the ``make starts`` target)."""
    import sys

    from .collocate import single_threaded_blas
    from .sweep import sweep

    args = sys.argv[1:] if argv is None else list(argv)
    target = Path(args[0]) if args else Path(__file__).with_name("data") / SHIPPED_STARTS
    single_threaded_blas()
    result = sweep(GaitProblem(), workers=2)
    gaits = [g for c in result.cases for g in result.gaits[c] if g is not None]
    n = write_shipped_starts(gaits, target)
    print(f"{n} stored starts of {len(result.cases)} cases written to {target}")
    return 0



# ---------------------------------------------------------------------------- remembered reports
REPORT_KIND = "report"
"""Cache kind of remembered command reports (the general-biped path's summary and saved gait)."""


def recall_report(store: Cache, parts: dict) -> dict | None:
    """A remembered report (a JSON document) for ``parts`` (which must hold everything that
    determines it, :func:`code_fingerprint` included), or None."""
    key = store.key(REPORT_KIND, parts)
    data = store.get(REPORT_KIND, key)
    if data is None:
        return None
    try:
        doc = json.loads(data.decode())
        if not isinstance(doc, dict):
            raise ValueError("not a JSON object")
        return doc
    except (ValueError, UnicodeDecodeError) as exc:
        store.discard(store.path(REPORT_KIND, key), f"not a stored report ({exc})")
        return None


def remember_report(store: Cache, parts: dict, doc: dict) -> None:
    """Store a report (JSON-able) under ``parts``."""
    from ..io import to_jsonable

    store.put(REPORT_KIND, store.key(REPORT_KIND, parts), json.dumps(to_jsonable(doc)).encode())


if __name__ == "__main__":
    raise SystemExit(main())
