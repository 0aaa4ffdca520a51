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
    """Solved gaits of one structure: ``speeds (k,)`` m/min, ``costs (k,)``, the scaled decision
    vectors ``w (k, n_w)`` and, when known, IPOPT's multipliers ``lam_g (k, n_g)``, ``lam_x
    (k, n_w)`` and the objective scale ``scale (k,)`` they belong to (``static[1]`` of the solve),
    which make a primal-dual start possible (a row of NaN: not known for that gait)."""

    speeds: np.ndarray
    costs: np.ndarray
    w: np.ndarray
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    scale: np.ndarray | None = None

    @staticmethod
    def empty(n_w: int) -> StartTable:
        return StartTable(np.zeros(0), np.zeros(0), np.zeros((0, n_w)))

    def with_gait(self, speed: float, cost: float, w: np.ndarray, duals=None) -> StartTable:
        """This table with ``(speed, cost, w)`` added (replacing an entry at the same speed);
        ``duals`` = ``(lam_g, lam_x, scale)`` of that gait, or None."""
        keep = ~np.isclose(self.speeds, speed, rtol=0.0, atol=1e-9)
        speeds = np.append(self.speeds[keep], speed)
        order = np.argsort(speeds, kind="stable")
        table = StartTable(speeds[order], np.append(self.costs[keep], cost)[order],
                           np.vstack([self.w[keep], np.asarray(w, float)[None, :]])[order])
        n_g = self.lam_g.shape[1] if self.lam_g is not None else (len(duals[0]) if duals is not None else None)
        if n_g is None or (duals is not None and len(duals[0]) != n_g):
            return table  # no multipliers anywhere, or of another layout: none kept
        lam_g, lam_x, scale = self._duals_or_nan(n_g)
        new = duals if duals is not None else (np.full(n_g, np.nan), np.full(len(w), np.nan), np.nan)
        return dataclasses.replace(
            table, lam_g=np.vstack([lam_g[keep], np.asarray(new[0], float)[None, :]])[order],
            lam_x=np.vstack([lam_x[keep], np.asarray(new[1], float)[None, :]])[order],
            scale=np.append(scale[keep], float(new[2]))[order])

    def _duals_or_nan(self, n_g: int):
        if self.lam_g is not None and self.lam_x is not None and self.scale is not None:
            return self.lam_g, self.lam_x, self.scale
        k, n_w = self.w.shape
        return np.full((k, n_g), np.nan), np.full((k, n_w), np.nan), np.full(k, np.nan)

    def without(self, speed: float, tol: float = 1e-9) -> StartTable:
        """This table without its rows within ``tol`` m/min of ``speed``."""
        keep = np.abs(self.speeds - speed) > tol
        duals = [None if a is None else a[keep] for a in (self.lam_g, self.lam_x, self.scale)]
        return StartTable(self.speeds[keep], self.costs[keep], self.w[keep], *duals)

    def merged(self, other: StartTable) -> StartTable:
        table = self
        for j, (v, c, w) in enumerate(zip(other.speeds, other.costs, other.w)):
            if not np.any(np.isclose(table.speeds, v, rtol=0.0, atol=1e-9)):
                table = table.with_gait(float(v), float(c), w, other.duals(j))
        return table

    def index(self, speed: float, tol: float = 1e-9) -> int | None:
        """The row stored nearest ``speed`` if within ``tol`` m/min, or None."""
        if not len(self.speeds):
            return None
        i = int(np.argmin(np.abs(self.speeds - speed)))
        return i if abs(self.speeds[i] - speed) <= tol else None

    def duals(self, i: int):
        """``(lam_g, lam_x, scale)`` of row ``i``, or None when not stored."""
        if self.lam_g is None or self.lam_x is None or self.scale is None or not np.isfinite(self.scale[i]):
            return None
        return self.lam_g[i], self.lam_x[i], float(self.scale[i])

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

    def arrays(self) -> dict[str, Any]:
        """The table's arrays by name (those it has)."""
        return {name: getattr(self, name) for name in _TABLE_ARRAYS if getattr(self, name) is not None}

    def dump(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, **self.arrays())
        return buf.getvalue()

    @staticmethod
    def from_arrays(get) -> StartTable:
        """The table of ``get(name)`` (None for an absent array); ``ValueError`` if they disagree."""
        def arr(name):
            value = get(name)
            return None if value is None else np.array(value, float)

        speeds, costs, w = (np.array(get(name), float) for name in _TABLE_ARRAYS[:3])
        lam_g, lam_x, scale = (arr(name) for name in _TABLE_ARRAYS[3:])
        k = len(speeds)
        if w.ndim != 2 or not (k == len(costs) == w.shape[0]):
            raise ValueError("a start table's arrays disagree in length")
        if lam_g is None or lam_x is None or scale is None:
            return StartTable(speeds, costs, w)
        if not (len(lam_g) == len(scale) == k and lam_x.shape == w.shape):
            raise ValueError("a start table's multipliers disagree with its gaits")
        return StartTable(speeds, costs, w, lam_g, lam_x, scale)

    @staticmethod
    def load(data: bytes) -> StartTable:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return StartTable.from_arrays(lambda name: z[name] if name in z.files else None)


_TABLE_ARRAYS = ("speeds", "costs", "w", "lam_g", "lam_x", "scale")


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
    return read_tables(data).get(digest)


def read_tables(data: bytes) -> dict[str, StartTable]:
    """Every table of a table file's bytes (as :func:`tables_bytes` writes them), by digest."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        digests = sorted({k.rsplit("_", 1)[0] for k in z.files if k.endswith("_speeds")})
        return {d: StartTable.from_arrays(lambda name, d=d: z[f"{d}_{name}"] if f"{d}_{name}" in z.files else None)
                for d in digests}


def tables_bytes(tables: dict[str, StartTable]) -> bytes:
    """A table file (compressed ``.npz``, no pickle) of ``{digest: table}``."""
    arrays: dict[str, Any] = {f"{d}_{name}": a for d, t in tables.items() for name, a in t.arrays().items()}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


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

    def mesh_check_duals(self, problem: GaitProblem, nodes, impulse: float, p_scale: float,
                         same_branch: float = 1.0):
        """Multipliers ``(lam_g, lam_x, scale)`` of the stored gait on the finer mesh ``nodes``
        nearest the problem's speed (within :attr:`radius`) whose liftoff impulse is within
        ``same_branch`` N·s of ``impulse`` (its branch), or None. ``p_scale`` is the impulse's
        variable scale (``w[1] * p_scale`` N·s). They dual-start the mesh check, whose primal
        start stays the coarse gait interpolated (:func:`~.continuation.refine_mesh`)."""
        table = self.table(problem, nodes)
        if table is None:
            return None
        for speed, w in table.nearest(problem.speed, self.radius):
            j = table.index(speed)
            duals = table.duals(j) if j is not None else None
            if duals is not None and abs(w[1] * p_scale - impulse) < same_branch:
                return duals
        return None

    def has_duals(self, problem: GaitProblem, nodes) -> bool:
        """Whether a stored gait on ``nodes`` within :attr:`radius` of the speed has multipliers
        (so that :meth:`mesh_check_duals` may find some, whatever the branch)."""
        table = self.table(problem, nodes)
        if table is None:
            return False
        near = np.flatnonzero(np.abs(table.speeds - problem.speed) <= self.radius)
        return any(table.duals(int(j)) is not None for j in near)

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
        table = table.with_gait(sol.problem.speed, sol.cost_per_m, sol.w, solution_duals(sol))
        self.store.put(START_KIND, key, table.dump())


def solution_duals(sol: GaitSolution):
    """``(lam_g, lam_x, scale)`` of a solution, or None without multipliers."""
    if sol.lam_g is None or sol.lam_x is None or sol.static is None:
        return None
    return np.asarray(sol.lam_g, float), np.asarray(sol.lam_x, float), float(sol.static[1])


def write_shipped_starts(solutions, path) -> int:
    """Write the shipped table from solutions (the speed sweep's coarse-mesh gaits and their
    mesh checks' fine-mesh ones), with their multipliers; returns the number of gaits written.
    One table per structure and mesh, keyed by :func:`structure_digest`."""
    tables: dict[str, StartTable] = {}
    for sol in solutions:
        if not sol.success or sol.w is None:
            continue
        digest = structure_digest(sol.problem, sol.nodes)
        table = tables.get(digest, StartTable.empty(len(sol.w)))
        tables[digest] = table.with_gait(sol.problem.speed, sol.cost_per_m, sol.w, solution_duals(sol))
    from ..io import write_bytes

    write_bytes(path, tables_bytes(tables))
    return sum(len(t.speeds) for t in tables.values())


def sweep_starts(base: GaitProblem, cases, nodes, fine_nodes):
    """The shipped tables of ``cases`` (``(liftoff, ankle)`` pairs) of ``base`` on ``nodes`` and
    on the mesh check's ``fine_nodes``, as :class:`~.sweep.StoredStarts`; None when the shipped
    table holds none of these structures (another model, bounds or mesh)."""
    from .sweep import StoredStarts

    coarse: dict[tuple[bool, bool], StartTable] = {}
    fine: dict[tuple[bool, bool], StartTable] = {}
    for liftoff, ankle in cases:
        pr = base.with_(liftoff=liftoff, ankle=ankle, step_length=None)
        for tables, mesh in ((coarse, nodes), (fine, fine_nodes)):
            table = shipped_starts(structure_digest(pr, tuple(mesh)))
            if table is not None:
                tables[(liftoff, ankle)] = table
    return StoredStarts(coarse, fine) if coarse else None


def improve_by_neighbours(gaits: list, nodes, fine_nodes, cache, mesh_tol: float = 0.01,
                          rounds: int = 4, relaxed=None) -> list[tuple[float, float, float]]:
    """Restart every point of one case's sweep (``gaits`` by speed, replaced in place) from the
    optima of the neighbouring speeds (primal starts, free to change branch), keeping a cheaper
    one if it passes the mesh check (:func:`mesh_check`: a primal restart can land on a gait of
    the coarse mesh only), until no point changes (at most ``rounds`` times). ``relaxed`` (the
    liftoff case's gaits at the same speeds, for a no-liftoff case) adds the start from the
    liftoff gait at the same speed with its impulse set to zero (primal): the impulse branch's
    long steps lead to optima the no-liftoff continuations miss (no-liftoff+ankle at 60 m/min:
    2239.7 from its neighbours, 2051.3 from there, docs/walking.md "Sweeps"). Returns
    ``(speed, old, new cost)`` of each improvement."""
    from .continuation import better
    from .gait import nlp_for

    changes = []
    for _ in range(rounds):
        changed = False
        for i, g in enumerate(gaits):
            if g is None:
                continue
            nlp = nlp_for(g.problem, nodes, cache=cache)
            sources = [gaits[j] if 0 <= j < len(gaits) else None for j in (i - 1, i + 1)]
            sources.append(relaxed[i] if relaxed is not None else None)
            for src in sources:
                if src is None or not src.success or not nlp.same_structure(src):
                    continue
                sol = nlp.solve(g.problem, w0=src.w, verify=False)
                if better(gaits[i], sol) is not sol or sol is gaits[i] or not mesh_check(sol, fine_nodes, cache,
                                                                                        mesh_tol)[1]:
                    continue
                changes.append((g.problem.speed, gaits[i].cost_per_m, sol.cost_per_m))
                gaits[i], changed = nlp.verify(sol), True
        if not changed:
            break
    return changes


def mesh_check(g: GaitSolution, fine_nodes, cache, mesh_tol: float = 0.01):
    """The fine-mesh solve of coarse gait ``g`` (from its interpolation, as
    :func:`~.continuation.refine_mesh`) and whether the cost moved by less than ``mesh_tol``."""
    from .continuation import as_guess
    from .gait import nlp_for

    guess, p = as_guess(g, fine_nodes)
    h = nlp_for(g.problem, fine_nodes, cache=cache).solve(g.problem, guess, p, verify=True)
    return h, bool(h.success and abs(h.cost_per_m - g.cost_per_m) < mesh_tol * abs(h.cost_per_m))


def main(argv=None) -> int:
    """``python -m gaitforge.walking.library [PATH]``: rewrite the shipped table (the ``make
    starts`` target) from the four-case speed sweep of the built-in five-link biped, searched
    from the default guesses (no stored starts), each point then restarted from its neighbours'
    optima until none improves (:func:`improve_by_neighbours`), and the mesh check's fine-mesh
    solve of every gait, all with their multipliers; where the table before held a gait
    cheaper after the mesh check, it is kept (:func:`~.start_parity.monotone_builtin`)."""
    import sys

    from .collocate import single_threaded_blas
    from .gait import SolverCache
    from .mesh import finer
    from .sweep import DEFAULT_STRATEGY, case_label, sweep

    args = sys.argv[1:] if argv is None else list(argv)
    target = Path(args[0]) if args else Path(__file__).with_name("data") / SHIPPED_STARTS
    single_threaded_blas()
    base = GaitProblem()
    result = sweep(base, workers=2)
    cache, fine_nodes = SolverCache(), finer(base.nodes, DEFAULT_STRATEGY.mesh_factor)
    out, improved = [], {}
    # the liftoff cases first: their gaits, impulse removed, start the no-liftoff ones
    for case in sorted(result.cases, key=lambda c: not c[0]):
        gaits = list(result.gaits[case])
        improved[case] = gaits
        relaxed = improved.get((True, case[1])) if not case[0] else None
        for speed, old, new in improve_by_neighbours(gaits, base.nodes, fine_nodes, cache, relaxed=relaxed):
            print(f"{case_label(*case)} at {speed:g} m/min: {old:.2f} -> {new:.2f} "
                  "restarted from a neighbour or the liftoff gait")
        for g in gaits:
            if g is None or not g.success:
                continue
            h, converged = mesh_check(g, fine_nodes, cache)
            if not converged:
                print(f"{case_label(*case)} at {g.problem.speed:g} m/min: NOT mesh-converged, not stored")
                continue
            out += [g, h]
    before = read_tables(target.read_bytes()) if target.is_file() else None
    n = write_shipped_starts(out, target)
    print(f"{n} stored gaits (coarse and fine mesh) of {len(result.cases)} cases written to {target}")
    if before is not None:
        from .start_parity import monotone_builtin

        monotone_builtin(before, target)   # the points the regeneration made dearer put back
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
