"""Stored starts for the general walking path: solved gaits by speed, shipped for the examples.

The general path's search (:func:`~.general_gait.solve_general_gait`: a multistart over
inverse-kinematics guesses, the impulse-branch start, continuations in speed) is what a new
speed costs. As the five-link path's stored starts (:mod:`gaitforge.walking.library`), a table
of solved decision vectors by speed, one per problem *structure* (:func:`structure_digest`:
the model's content, the contact sequence, the mesh, the bounds, the objective, the slope, the
formulation; all but the speed and a fixed step length), lets a walk start IPOPT at the
optima of the nearest stored speeds below and above (primal, free to change branch) and a
sweep confirm its stored points (primal-dual from their own optimum). Where no stored start
converges, the search runs as without them.

The table shipped with the package (``walking/data/general_starts.npz``) is written by
:func:`main` (``python -m gaitforge.walking.general_starts``) from speed sweeps of the
example files (:data:`SHIPPED_STRUCTURES`): every point searched, then restarted from its
neighbours' optima in both directions until none improves, then checked on the finer mesh,
whose optimum is stored too (its multipliers dual-start a walk's mesh check). It records the
code fingerprint it was built with (:func:`~.library.code_fingerprint`, for information) and,
for each stored gait, its objective and constraint violation on the transcription that solved
it. A stored gait is a start only if today's transcription has the same layout and still
accepts it as the same solution (:func:`is_current`: its objective and constraint violation
unchanged): a table left behind by a change of the transcription is ignored, never a wrong
start.

The stored starts are a heuristic: the test suite checks on the sweep's speeds, each started
from its neighbours' stored optima only, that they never give a dearer optimum than the
search beyond the solver's tolerance (``tests/walking/test_general_starts.py``).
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

from ..cache import key_fields
from ..memo import Memo
from .formulation_general import GeneralProblem
from .general_gait import BuiltElsewhere, GeneralGait, GeneralNLP, nlp_for, search_memo
from .library import StartTable
from .mesh_worker import ForkedSolve
from .sweep import DEFAULT_SPEEDS

SHIPPED_STARTS = "general_starts.npz"
"""The shipped table (package data of :mod:`gaitforge.walking`, folder ``data``)."""
RADIUS = 10.0
"""m/min: the largest distance from a stored speed to the speed it starts (the seven-link's
stored speeds are 10 m/min apart above 20 m/min)."""
SAME_SPEED = 1e-2
"""m/min: a stored gait within this of the speed is that speed's own optimum."""
OBJECTIVE_RTOL = 1e-8
"""Relative change of a stored gait's objective on today's transcription that makes it stale."""
VIOLATION_SLACK = 1e-6
"""Constraint violation a stored gait may gain on today's transcription before it is stale."""
MESH_TOL = 0.01
"""Relative cost change of the mesh check a stored gait must pass (as the walk's default)."""


# ---------------------------------------------------------------------------- structure
def structure_parts(problem: GeneralProblem, nodes) -> dict:
    """What a stored start shares with the problem it starts: every field of the problem but
    the speed and a fixed step length (the model by its content), the mesh, the formulation."""
    parts = key_fields(problem, exclude=("speed", "step_length", "nodes"))
    parts["nodes"] = [int(n) for n in nodes]
    parts["formulation"] = "general"
    return parts


def structure_digest(problem: GeneralProblem, nodes) -> str:
    """SHA-256 of :func:`structure_parts` (canonical JSON, :func:`gaitforge.cache.canonical_json`)."""
    from ..cache import canonical_json

    return hashlib.sha256(canonical_json(structure_parts(problem, nodes)).encode()).hexdigest()


# ---------------------------------------------------------------------------- stored tables
@dataclasses.dataclass(frozen=True)
class StoredStarts:
    """A :class:`~.library.StartTable` of one structure with what a start must be checked
    against: ``objective (k,)`` and ``violation (k,)`` of each stored gait on the transcription
    that solved it, and that transcription's ``n_g`` constraints.

    (An adapter: :class:`~.library.StartTable` has no place for these; with optional
    ``objective``/``violation`` arrays there, this class would reduce to the table.)"""

    table: StartTable
    objective: np.ndarray
    violation: np.ndarray
    n_g: int

    def rows_near(self, speed: float, radius: float = RADIUS) -> list[int]:
        """Rows of the nearest stored speeds below (or at) and above ``speed``, nearest first."""
        speeds = self.table.speeds
        rows = []
        for side in (speeds <= speed, speeds > speed):
            idx = np.flatnonzero(side & (np.abs(speeds - speed) <= radius))
            if idx.size:
                rows.append(int(idx[np.argmin(np.abs(speeds[idx] - speed))]))
        return sorted(rows, key=lambda i: abs(speeds[i] - speed))


def with_stored_gait(starts: StoredStarts, g: GeneralGait, nlp: GeneralNLP) -> StoredStarts:
    """``starts`` with gait ``g`` of transcription ``nlp`` in place of its rows within
    :data:`SAME_SPEED` of ``g``'s speed (its objective and violation recorded as
    :func:`_stored_gait_arrays` does)."""
    keep = np.abs(starts.table.speeds - g.problem.speed) > SAME_SPEED
    lam = None if g.lam_g is None or g.lam_x is None else (g.lam_g, g.lam_x, float(g.static[1]))
    table = starts.table.without(g.problem.speed, SAME_SPEED).with_gait(g.problem.speed, g.cost_per_m, g.w, lam)
    objective = dict(zip(starts.table.speeds[keep], starts.objective[keep]))
    violation = dict(zip(starts.table.speeds[keep], starts.violation[keep]))
    objective[g.problem.speed], violation[g.problem.speed] = g.objective, _violation(nlp, g.problem, g.w)
    return StoredStarts(table, np.array([objective[v] for v in table.speeds]),
                        np.array([violation[v] for v in table.speeds]), nlp.tr.n_g)


def without_speed(starts: StoredStarts, speed: float) -> StoredStarts:
    """``starts`` without its rows within :data:`SAME_SPEED` of ``speed`` (a walk there then
    starts from the neighbours only: the leave-one-out of the tests and benchmarks)."""
    keep = np.abs(starts.table.speeds - speed) > SAME_SPEED
    t = starts.table
    duals = [None if a is None else a[keep] for a in (t.lam_g, t.lam_x, t.scale)]
    return StoredStarts(StartTable(t.speeds[keep], t.costs[keep], t.w[keep], *duals), starts.objective[keep],
                        starts.violation[keep], starts.n_g)


def with_row_of(starts: StoredStarts, other: StoredStarts, j: int) -> StoredStarts:
    """``starts`` with row ``j`` of ``other`` (the same layout) in place of its rows within
    :data:`SAME_SPEED` of that row's speed."""
    v = float(other.table.speeds[j])
    keep = np.abs(starts.table.speeds - v) > SAME_SPEED
    table = starts.table.without(v, SAME_SPEED).with_gait(v, float(other.table.costs[j]), other.table.w[j],
                                                          other.table.duals(j))
    objective = dict(zip(starts.table.speeds[keep], starts.objective[keep]))
    violation = dict(zip(starts.table.speeds[keep], starts.violation[keep]))
    objective[v], violation[v] = float(other.objective[j]), float(other.violation[j])
    return StoredStarts(table, np.array([objective[x] for x in table.speeds]),
                        np.array([violation[x] for x in table.speeds]), starts.n_g)


def stored_arrays(starts: StoredStarts) -> dict[str, np.ndarray]:
    """The arrays of one structure in a table file (without its digest prefix)."""
    arrays = dict(starts.table.arrays())
    arrays.update(objective=starts.objective, violation=starts.violation,
                  layout=np.array([starts.table.w.shape[1], starts.n_g]))
    return arrays


def file_arrays(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Every array of a table file's bytes (``meta`` left out) and its aliases."""
    aliases = dict(table_meta(data).get("aliases", {}))
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: np.array(z[k]) for k in z.files if k != "meta"}, aliases


def _stored_gait_arrays(gaits: list[GeneralGait], nlp: GeneralNLP) -> dict[str, np.ndarray]:
    table = StartTable.empty(nlp.tr.n_w)
    objective, violation = {}, {}
    for g in gaits:
        lam = None if g.lam_g is None or g.lam_x is None else (g.lam_g, g.lam_x, float(g.static[1]))
        table = table.with_gait(g.problem.speed, g.cost_per_m, g.w, lam)
        objective[g.problem.speed], violation[g.problem.speed] = g.objective, _violation(nlp, g.problem, g.w)
    arrays = dict(table.arrays())
    arrays["objective"] = np.array([objective[v] for v in table.speeds])
    arrays["violation"] = np.array([violation[v] for v in table.speeds])
    arrays["layout"] = np.array([nlp.tr.n_w, nlp.tr.n_g])
    return arrays


def _violation(nlp: GeneralNLP, problem: GeneralProblem, w) -> float:
    lbw, ubw = nlp.bounds_for(problem)
    return float(nlp.tr.violation(w, np.array([problem.speed_si, 1.0]), lbw, ubw))


def load_starts(data: bytes, digest: str) -> StoredStarts | None:
    """The stored starts of the structure ``digest`` in a table file's bytes (its own, or those
    of the structure it is an alias of, :func:`deduplicated`), or None."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        if f"{digest}_speeds" not in z.files and "meta" in z.files:
            digest = json.loads(z["meta"].tobytes().decode()).get("aliases", {}).get(digest, digest)
        if f"{digest}_speeds" not in z.files:
            return None
        get = lambda name: z[f"{digest}_{name}"] if f"{digest}_{name}" in z.files else None  # noqa: E731
        table = StartTable.from_arrays(get)
        objective, violation, layout = (np.array(get(n), float) for n in ("objective", "violation", "layout"))
    if not (len(objective) == len(violation) == len(table.speeds)):
        raise ValueError("a general start table's checks disagree with its gaits")
    return StoredStarts(table, objective, violation, int(layout[1]))


def shipped_data() -> bytes | None:
    """The shipped table file's bytes, or None when the package has none."""
    try:
        return resources.files("gaitforge.walking").joinpath("data", SHIPPED_STARTS).read_bytes()
    except (FileNotFoundError, OSError):
        return None


def shipped_starts(problem: GeneralProblem, nodes, data: bytes | None = None) -> StoredStarts | None:
    """The shipped stored starts of the problem's structure on ``nodes`` (``data``: a table
    file's bytes instead of the shipped one), or None."""
    data = shipped_data() if data is None else data
    if data is None:
        return None
    try:
        return load_starts(data, structure_digest(problem, nodes))
    except (ValueError, KeyError, OSError):
        return None


def is_current(starts: StoredStarts, i: int, nlp: GeneralNLP, problem: GeneralProblem) -> bool:
    """Whether row ``i`` is, on today's transcription ``nlp``, the solution it was stored as:
    the same layout, the same objective (to :data:`OBJECTIVE_RTOL`) and no larger constraint
    violation (beyond :data:`VIOLATION_SLACK`) at its own speed. One evaluation of the
    objective and the constraints."""
    if starts.table.w.shape[1] != nlp.tr.n_w or starts.n_g != nlp.tr.n_g:
        return False
    pr = problem.with_(speed=float(starts.table.speeds[i]), step_length=None)
    w = starts.table.w[i]
    obj = float(nlp.tr.cost(w, np.array([pr.speed_si, 1.0])))
    stored = float(starts.objective[i])
    if not abs(obj - stored) <= OBJECTIVE_RTOL * max(abs(stored), 1e-12):
        return False
    return _violation(nlp, pr, w) <= float(starts.violation[i]) + VIOLATION_SLACK


# ---------------------------------------------------------------------------- using them
def stored_gait(problem: GeneralProblem, starts: StoredStarts | None, memo: Memo | None = None,
                nodes=None, dual: bool = True, verify: bool = True) -> GeneralGait | None:
    """The better solve from the nearest current stored starts below and above the speed, or
    None (none within :data:`RADIUS`, none current, every solve failed, or the gait dearer than
    the stored optima by more than :data:`SEARCH_GUARD`); verified unless ``verify`` is False
    (a walk verifies the refined gait).

    With ``dual`` (default) each start is primal-dual from its own stored multipliers (primal
    where none are stored), and a stored gait of this very speed that converges ends the
    search (a confirmation of that speed's optimum); without, every start is primal.
    Both neighbours are solved: near a minimum of the cost over speed either neighbour's start
    may fall onto a dearer branch (leave-one-out, the five-link with ankle torques: at
    9.86 m/min without liftoff the primal start from 13.71 gave 409.63, the one from 6 the
    stored optimum 407.17), and the stored optima interpolated to the speed overestimate the
    cost there. Primal-dual starts take about half the iterations of primal ones, and in the
    leave-one-out over the 68 stored speeds of the shipped structures the cheaper of the two
    neighbours' primal-dual solves was never dearer than the cheaper of their primal solves
    by more than 2.4e-5 (relative) and cheaper at two speeds (docs/walking.md, "Performance";
    ``tests/walking/test_general_starts.py`` checks it at two speeds)."""
    best, accepted = stored_candidate(problem, starts, memo, nodes, dual)
    if best is None or not accepted:
        return None
    return _verified(problem, best, memo, nodes) if verify else best


def stored_candidate(problem: GeneralProblem, starts: StoredStarts | None, memo: Memo | None = None,
                     nodes=None, dual: bool = True) -> tuple[GeneralGait | None, bool]:
    """The better converged solve from the nearest stored starts (unverified, ``dual`` as in
    :func:`stored_gait`), or None, and whether it passes :data:`SEARCH_GUARD`. A gait the guard
    turns down still competes with the search it sends the speed to (:func:`cheaper_of`)."""
    if starts is None:
        return None, False
    nlp = nlp_for(problem, nodes, search_memo(memo))
    rows = [i for i in starts.rows_near(problem.speed) if is_current(starts, i, nlp, problem)]
    best: GeneralGait | None = None
    for i in rows:
        sol = nlp.solve(problem, starts.table.w[i], verify=False, duals=starts.table.duals(i) if dual else None)
        if sol.success and (best is None or sol.objective < best.objective):
            best = sol
        if dual and sol.success and abs(float(starts.table.speeds[i]) - problem.speed) <= SAME_SPEED:
            break
    if best is None:
        return None, False
    return best, best.objective <= _expected(starts, rows, problem.speed) * (1 + SEARCH_GUARD)


def _verified(problem: GeneralProblem, gait: GeneralGait, memo: Memo | None, nodes=None) -> GeneralGait:
    return nlp_for(problem, nodes if nodes is not None else gait.nodes, search_memo(memo)).verify(gait)


def cheaper_of(searched: GeneralGait, turned_down: GeneralGait | None, memo: Memo | None = None) -> GeneralGait:
    """The search's gait, or the stored start's gait the guard turned down where that one is
    cheaper (verified): the guard only decides whether the search runs, never that a dearer
    optimum is kept. (At the slow end of the grid the cost rises faster than the guard allows
    between neighbours: the five-link at 4 m/min from the 6 m/min start costs 1.35 times the
    stored optimum there, and is the cheaper of the two.)"""
    if turned_down is None or (searched.success and searched.objective <= turned_down.objective):
        return searched
    return _verified(turned_down.problem, turned_down, memo)


SEARCH_GUARD = 0.25
"""Relative excess over the stored optima (interpolated to the speed, or the one nearest)
beyond which a stored start's gait is taken for another branch and the search runs instead:
the leave-one-out check found a neighbour's start 3.9 m/min away landing at twice the cost
(the five-link with ankle torques at 6 m/min, ``tests/walking/test_general_starts.py``), while
between neighbours of the stored grid the optimum moves by less (about 20 % over 4 m/min at
the slowest speeds)."""


def _expected(starts: StoredStarts, rows: list[int], speed: float) -> float:
    """The stored objectives at ``rows`` interpolated linearly to ``speed`` (the nearest one's
    alone for one row)."""
    v, f = starts.table.speeds[rows], starts.objective[rows]
    if len(rows) < 2 or v[0] == v[1]:
        return float(f[0])
    order = np.argsort(v)
    return float(np.interp(speed, v[order], f[order]))


def fine_duals(problem: GeneralProblem, gait: GeneralGait, fine: StoredStarts | None, same_branch: float = 1.0):
    """``nlp -> (lam_g, lam_x, scale)`` or None: the multipliers stored on the finer mesh for the
    nearest current speed whose release impulse is within ``same_branch`` N s per 42 kg of
    ``gait``'s (its branch), for :func:`~.general_gait.refine`'s first level (the five-link
    path's mesh check does the same, :meth:`~.library.GaitLibrary.mesh_check_duals`)."""
    def duals(nlp: GeneralNLP):
        if fine is None:
            return None
        tol = same_branch * problem.model.total_mass / 42.0
        for i in fine.rows_near(problem.speed):
            impulse = float(fine.table.w[i][1] * nlp.tr.p_scale[1])
            d = fine.table.duals(i)
            if d is not None and abs(impulse - gait.impulse) < tol and is_current(fine, i, nlp, problem):
                return d
        return None

    return duals


def solve_with_stored_starts(problem: GeneralProblem, mesh_tol: float | None = 0.01, max_levels: int = 3,
                             memo: Memo | None = None, data: bytes | None = None,
                             concurrent: bool = True) -> tuple[GeneralGait, str]:
    """:func:`~.general_gait.solve_general_gait`, started from the shipped stored starts of
    the problem's structure when it has some near its speed (the search where none converges);
    ``data`` a table file's bytes instead of the shipped one; each stored start primal-dual
    from its own multipliers (:func:`stored_gait`). The first finer mesh starts from the
    stored multipliers of that mesh (:func:`fine_duals`). With ``concurrent`` (where
    :func:`.mesh_worker.available` and a core is idle now, :func:`.mesh_worker.idle_core`) the
    first finer mesh's transcription is built, and its gait solved and verified, in a forked
    process while this one builds and solves the problem's own mesh (:class:`FineMeshWorker`):
    the same result, sooner on two cores. Returns the gait and where it started: ``"stored
    start"`` or ``"search"``."""
    import contextlib

    from . import mesh_worker
    from .general_gait import refine, solve_general_gait
    from .mesh import finer

    memo = search_memo(memo)
    with contextlib.ExitStack() as stack:
        worker = None
        if concurrent and mesh_tol is not None and max_levels > 1 and mesh_worker.available() \
                and mesh_worker.idle_core():
            worker = stack.enter_context(FineMeshWorker(problem, finer(problem.phase_nodes, 1.5), data, memo.store))
        sol, accepted = None, False
        if problem.step_length is None:
            sol, accepted = stored_candidate(problem, shipped_starts(problem, problem.phase_nodes, data), memo)
        if not accepted:
            searched = solve_general_gait(problem, None, memo=memo)
            sol = cheaper_of(searched, sol, memo)
            if sol is searched:
                return (refine(problem, sol, mesh_tol, max_levels, memo, worker=worker)
                        if mesh_tol is not None and sol.success else sol), "search"
        assert sol is not None
        if mesh_tol is None:
            return _verified(problem, sol, memo), "stored start"
        fine = shipped_starts(problem, finer(sol.nodes, 1.5), data)
        return refine(problem, sol, mesh_tol, max_levels, memo, fine_duals(problem, sol, fine), worker), "stored start"


class FineMeshWorker(ForkedSolve):
    """The first finer mesh of :func:`solve_with_stored_starts` in a forked process
    (:class:`~.mesh_worker.ForkedSolve`): it builds that mesh's :class:`GeneralNLP` now and,
    given the gait of the problem's own mesh, solves on it from that gait resampled (dual
    from the stored multipliers of :func:`fine_duals` when the gait came from a stored start)
    and verifies the result, as :func:`~.general_gait.refine` does in-process; ``store`` (the
    parent memo's :class:`~.general_gait.TranscriptionStore`, or None) is where it loads and
    saves that mesh's transcription. Use as a context manager."""

    def __init__(self, problem: GeneralProblem, nodes, data: bytes | None = None, store=None):
        self.problem, self.nodes = problem, tuple(int(n) for n in nodes)
        super().__init__(lambda: _fine_build(problem, self.nodes, data, store),
                         lambda built, message: _fine_solve(problem, built, *message))

    def solve(self, gait: GeneralGait, memo: Memo | None = None, stored: bool = False) -> GeneralGait | None:
        """The verified gait on the worker's mesh from ``gait`` (dual from the stored fine
        multipliers of :func:`fine_duals` when ``stored``: ``gait`` came from a stored start),
        or None if the worker failed (the caller then solves in-process). The worker's build
        seconds are recorded in ``memo`` (:class:`~.general_gait.BuiltElsewhere`)."""
        reply = self.ask((gait, stored))
        if reply is None:
            return None
        sol, seconds, loaded = reply
        if memo is not None:
            memo.get(("built in a worker", self.nodes), lambda: BuiltElsewhere(seconds, loaded))
        return sol


def _fine_build(problem: GeneralProblem, nodes: tuple[int, ...], data: bytes | None, store):
    nlp = nlp_for(problem, nodes, search_memo(None, store))
    nlp.prepare_verification()   # while the parent solves its own mesh, not after it
    return nlp, shipped_starts(problem, nodes, data)


def _fine_solve(problem: GeneralProblem, built, gait: GeneralGait, stored: bool):
    nlp, fine = built
    duals = fine_duals(problem, gait, fine)(nlp) if stored else None
    sol = nlp.solve(problem, nlp.remesh(gait), verify=False, duals=duals)
    return (nlp.verify(sol) if sol.success else sol), nlp.tr.build_time_s, nlp.loaded


def sweep_with_stored_starts(problem: GeneralProblem, speeds, mesh_tol: float | None = None, progress=None,
                             memo: Memo | None = None, data: bytes | None = None) -> list[GeneralGait]:
    """:func:`~.general_gait.speed_sweep` from stored starts: every point primal-dual from its
    own stored optimum, or from the nearest stored ones (:func:`stored_gait`); the points
    where none converges by the sweep's own search; then, with ``mesh_tol``, every point refined."""
    from .general_gait import refine, speed_sweep

    memo = search_memo(memo)
    starts = shipped_starts(problem, problem.phase_nodes, data)
    out: list = [None] * len(speeds)
    turned_down: dict[int, GeneralGait] = {}
    done = 0
    for k, v in enumerate(speeds):
        pr = problem.with_(speed=float(v))
        cand, accepted = (stored_candidate(pr, starts, memo) if problem.step_length is None
                          else (None, False))
        if accepted and cand is not None:
            out[k] = _verified(pr, cand, memo)
            done += 1
            if progress is not None:
                progress(done, len(speeds), out[k])
        elif cand is not None:
            turned_down[k] = cand
    rest = [k for k, g in enumerate(out) if g is None]
    if rest:
        told = None if progress is None else (lambda j, _n, g: progress(done + j, len(speeds), g))
        for k, g in zip(rest, speed_sweep(problem, [float(speeds[k]) for k in rest], progress=told, memo=memo)):
            out[k] = cheaper_of(g, turned_down.get(k), memo)
    if mesh_tol is not None:
        out = [refine(g.problem, g, mesh_tol, 3, memo) if g.success else g for g in out]
    return out


# ---------------------------------------------------------------------------- the shipped table
def mesh_check(g: GeneralGait, memo: Memo, mesh_tol: float = MESH_TOL) -> tuple[GeneralGait, bool]:
    """The solve of ``g`` on the 1.5x finer mesh (from ``g`` resampled) and whether its
    objective moved by less than ``mesh_tol`` (relative)."""
    from .mesh import finer

    nlp = nlp_for(g.problem, finer(g.nodes, 1.5), memo)
    h = nlp.solve(g.problem, nlp.remesh(g), verify=False)
    return h, bool(h.success and abs(h.objective - g.objective) < mesh_tol * abs(h.objective))


def improve_by_neighbours(gaits: list, memo: Memo, rounds: int = 4, fresh=(), seeds=None, log=print) -> list:
    """Restart every point of a sweep (``gaits`` by speed, replaced in place) from its
    neighbours' optima in both directions (primal: free to change branch) and, in the first
    round, from the inverse-kinematics guesses ``fresh`` (``(step length factor, phase
    shares)`` pairs, the factor applied to :func:`~.general_gait.default_step_length`), keeping
    a cheaper gait that passes the mesh check, until no point changes (at most ``rounds``
    times); ``seeds`` ``{speed: [w, ...]}`` are more first-round starts (another case's optima).
    Returns ``(speed, old, new objective)`` of each change."""
    from .general_gait import default_step_length

    changes = []
    for r in range(rounds):
        changed = False
        for i, g in enumerate(gaits):
            nlp = nlp_for(g.problem, g.nodes, memo)
            tries = [gaits[j].w for j in (i - 1, i + 1) if 0 <= j < len(gaits) and gaits[j].success]
            if r == 0:
                tries += [nlp.guess(g.problem, f * default_step_length(g.problem), shares=sh) for f, sh in fresh]
                tries += list((seeds or {}).get(g.problem.speed, ()))
            cands = [nlp.solve(g.problem, w, verify=False) for w in tries]
            for sol in sorted((c for c in cands if c.success), key=lambda c: c.objective):
                if gaits[i].success and sol.objective >= gaits[i].objective * (1 - 1e-6):
                    break
                if mesh_check(sol, memo)[1]:
                    log(f"  {g.problem.speed:g} m/min: {gaits[i].objective:.2f} -> {sol.objective:.2f}")
                    changes.append((g.problem.speed, gaits[i].objective, sol.objective))
                    gaits[i], changed = nlp.verify(sol), True
                    break
        if not changed:
            break
    return changes


def _examples() -> Path:
    return Path(__file__).resolve().parents[1] / "examples"


SEVEN_LINK_SHARES = (0.28, 0.05, 0.25, 0.42)
"""Heel-toe phase shares (flat foot, toe, heel strike, heel) of an extra start of the seven-link's
stored sweep: the shares of the cheapest 50 m/min gait an earlier search found, rounded (its
flat-foot phase is short); from the default shares every start at 50 m/min falls onto dearer
branches (docs/own_biped.md, "With feet")."""

SHIPPED_STRUCTURES: tuple = (
    ("five_link.toml", ("five_link",), ((True, False), (True, True), (False, False), (False, True)),
     DEFAULT_SPEEDS, (), True),
    ("seven_link.toml", (), ((True, False),),
     (15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0), ((1.5, SEVEN_LINK_SHARES),), False),
)
"""``(example file, other model names of the same model, (liftoff, foot torque) cases, speeds,
extra fresh starts of :func:`improve_by_neighbours`, whether the five-link path's stored optima
take part, :func:`~.start_parity.both_tables`)`` of the shipped table: the five-link's four
cases on the speeds of Hardt et al.'s section 6 sweep (:data:`gaitforge.walking.sweep.DEFAULT_SPEEDS`,
the five-link path's table's), also under the built-in model's digest; the seven-link's default
problem on the speeds of docs/scripts/own_biped_sweep.py from 15 m/min (below, its base mesh is
not mesh-converged to 1 %, so no gait there would be stored)."""


def structure_gaits(problem: GeneralProblem, speeds, memo: Memo, fresh=(), seeds=None,
                    log=print) -> list[GeneralGait]:
    """The base-mesh gaits of one structure: the sweep (:func:`~.general_gait.speed_sweep`)
    improved by :func:`improve_by_neighbours`, whose first round also starts every point from
    the search's own optimum there (:func:`~.general_gait.solve_general_gait` on the base mesh,
    the walk's search where no stored start converges), so that no stored optimum is dearer
    than the search's. The successful gaits, by speed."""
    from .general_gait import solve_general_gait, speed_sweep

    gaits = speed_sweep(problem, speeds, memo=memo)
    ok = [g for g in gaits if g.success]
    seeds = {v: list(ws) for v, ws in (seeds or {}).items()}
    for g in ok:
        searched = solve_general_gait(g.problem, None, memo=memo)
        if searched.success:
            seeds.setdefault(g.problem.speed, []).append(searched.w)
    improve_by_neighbours(ok, memo, fresh=fresh, seeds=seeds, log=log)
    return ok


def with_fine_gaits(gaits: list[GeneralGait], memo: Memo, log=print) -> list[GeneralGait]:
    """The stored gaits of base-mesh ``gaits``: each with its mesh check's fine-mesh optimum,
    those that pass it (the others are left out)."""
    out = []
    for g in gaits:
        h, converged = mesh_check(g, memo)
        if not converged:
            log(f"  {g.problem.speed:g} m/min: not mesh-converged ({g.objective:.2f} -> {h.objective:.2f}), not stored")
            continue
        out += [g, h]
    return out


def write_table(structures: dict[str, tuple[list[GeneralGait], GeneralNLP]], path, code: str,
                kept: dict[str, np.ndarray] | None = None, kept_aliases: dict[str, str] | None = None) -> int:
    """Write ``{digest: (gaits, their transcription)}`` (and the arrays ``kept`` of an earlier
    table) to ``path`` (compressed ``.npz``, no pickle) with ``meta`` (the code fingerprint of
    each structure, the digests); returns the number of gaits written now."""
    from ..io import write_bytes

    arrays: dict[str, Any] = dict(kept or {})
    for digest, (gaits, nlp) in structures.items():
        arrays.update({f"{digest}_{k}": a for k, a in _stored_gait_arrays(gaits, nlp).items()})
        arrays[f"{digest}_code"] = np.frombuffer(code.encode(), np.uint8)
    write_bytes(path, table_bytes(arrays, code, kept_aliases))
    return sum(len(g) for g, _ in structures.values())


def table_bytes(arrays: dict[str, np.ndarray], code: str, aliases: dict[str, str] | None = None) -> bytes:
    """A table file (compressed ``.npz``) of ``{digest_name: array}``, structures with equal
    arrays stored once (:func:`deduplicated`), with ``meta``: the code fingerprint, the digests
    and the aliases."""
    unique, found = deduplicated(arrays)
    meta = {"code": code, "digests": sorted({k.split("_", 1)[0] for k in unique}),
            "aliases": {**(aliases or {}), **found}}
    out: dict[str, Any] = {"meta": np.frombuffer(json.dumps(meta).encode(), np.uint8), **unique}
    buf = io.BytesIO()
    np.savez_compressed(buf, **out)
    return buf.getvalue()


def deduplicated(arrays: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """``arrays`` with every structure whose arrays equal an earlier one's left out, and
    ``{left-out digest: the digest it equals}`` (the five-link's file and built-in model differ
    only in how their torque limits are written: one transcription, one table)."""
    by_digest: dict[str, dict[str, np.ndarray]] = {}
    for k, a in arrays.items():
        d, name = k.split("_", 1)
        by_digest.setdefault(d, {})[name] = a
    kept: dict[str, dict[str, np.ndarray]] = {}
    aliases: dict[str, str] = {}
    for d, named in sorted(by_digest.items()):
        same = next((e for e, other in kept.items() if other.keys() == named.keys()
                     and all(np.array_equal(other[n], named[n]) for n in named)), None)
        if same is None:
            kept[d] = named
        else:
            aliases[d] = same
    return {f"{d}_{n}": a for d, named in kept.items() for n, a in named.items()}, aliases


def table_meta(data: bytes) -> dict:
    """The ``meta`` record of a table file (``code``: the fingerprint it was built with)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return json.loads(z["meta"].tobytes().decode())


def structure_tables(name: str, aliases, cases, speeds, fresh=(), builtin: bool = False, builtin_target=None,
                     log=print) -> dict[str, tuple[list[GeneralGait], GeneralNLP]]:
    """``{digest: (stored gaits, transcription)}`` of one entry of :data:`SHIPPED_STRUCTURES`;
    with ``builtin``, first made to hold at every point the cheapest optimum of both five-link
    paths (:func:`~.start_parity.both_tables`), the built-in path's table then written to
    ``builtin_target`` (:func:`~.library.write_shipped_starts`)."""
    from ..modelfile import resolve_multibody_model
    from .from_model import problem_from_description
    from .general_gait import MEMO_SIZE

    memos: dict[tuple[bool, bool], Memo] = {}
    done: dict[tuple[bool, bool], list[GeneralGait]] = {}
    for liftoff, torque in cases:
        memo = memos[(liftoff, torque)] = Memo(MEMO_SIZE)
        base = problem_from_description(resolve_multibody_model(str(_examples() / name)), {},
                                        liftoff=liftoff, foot_torque=torque)
        log(f"{name} liftoff={liftoff} foot_torque={torque}")
        seeds = _cross_seeds(done.get((True, torque)), liftoff)
        done[(liftoff, torque)] = structure_gaits(base, speeds, memo, fresh, seeds, log=log)
    if builtin:
        done = _with_builtin(done, speeds, memos, builtin_target, log)
    out: dict[str, tuple[list[GeneralGait], GeneralNLP]] = {}
    for (liftoff, torque), coarse in done.items():
        gaits = with_fine_gaits(coarse, memos[(liftoff, torque)], log=log)
        for desc in [str(_examples() / name), *aliases]:
            pr = problem_from_description(resolve_multibody_model(desc), {}, liftoff=liftoff, foot_torque=torque)
            for mesh in sorted({g.nodes for g in gaits}):
                out[structure_digest(pr, mesh)] = ([g for g in gaits if g.nodes == mesh],
                                                   nlp_for(pr, mesh, memos[(liftoff, torque)]))
    return out


def _with_builtin(done: dict, speeds, memos: dict, builtin_target, log) -> dict:
    """The five-link's base-mesh gaits (``{case: gaits}``) after :func:`~.start_parity.both_tables`,
    the built-in path's table (the same optima, both meshes) written to ``builtin_target``."""
    from .gait import SolverCache
    from .library import mesh_check as builtin_mesh_check
    from .library import write_shipped_starts
    from .mesh import finer
    from .start_parity import both_tables

    problems, general = {}, {}
    for case, gaits in done.items():
        base = gaits[0].problem
        by_speed = {g.problem.speed: g for g in gaits}
        problems[case] = [base.with_(speed=float(v)) for v in speeds]
        general[case] = [by_speed.get(float(v)) for v in speeds]
    builtin = both_tables(problems, general, memos, log=log)
    cache, solutions = SolverCache(), []
    for gaits in builtin.values():
        for g in gaits:
            if g is None or not g.success:
                continue
            h, converged = builtin_mesh_check(g, finer(g.nodes, 1.5), cache)
            if converged:
                solutions += [g, h]
    if builtin_target is not None:
        n = write_shipped_starts(solutions, builtin_target)
        log(f"{n} stored gaits of the five-link path written to {builtin_target}")
    return {c: [g for g in gs if g is not None and g.success] for c, gs in general.items()}


def _cross_seeds(liftoff_gaits, liftoff: bool) -> dict:
    """Starts for a no-liftoff case from the liftoff case's base-mesh optima (same transcription,
    the release impulse set to zero), as the five-link path's sweep seeds across cases."""
    if liftoff or not liftoff_gaits:
        return {}
    seeds: dict = {}
    for g in liftoff_gaits:
        if g.nodes == g.problem.phase_nodes:
            w = np.array(g.w, float)
            w[1] = 0.0
            seeds.setdefault(g.problem.speed, []).append(w)
    return seeds


def main(argv=None) -> int:
    """``python -m gaitforge.walking.general_starts [--only FILE.toml] [PATH]``: rewrite the
    shipped table from :data:`SHIPPED_STRUCTURES` (with ``--only``, that entry's structures
    only, the others kept from the table at PATH) and, with the five-link's entry, the
    five-link path's table (:data:`.library.SHIPPED_STARTS`) in the same folder: both hold the
    cheapest optimum either path knows (:func:`~.start_parity.both_tables`; the five-link
    path's own table, ``python -m gaitforge.walking.library``, is one of its candidates).
    Where the tables before held a gait cheaper after the mesh check, it is put back
    (:func:`~.start_parity.monotone_rewrite`)."""
    import sys

    from .collocate import single_threaded_blas
    from .library import SHIPPED_STARTS as BUILTIN_STARTS
    from .library import code_fingerprint
    from .start_parity import Tables, monotone_rewrite

    args = sys.argv[1:] if argv is None else list(argv)
    only = None
    if "--only" in args:
        k = args.index("--only")
        only, args = args[k + 1], args[:k] + args[k + 2:]
    target = Path(args[0]) if args else Path(__file__).with_name("data") / SHIPPED_STARTS
    single_threaded_blas()
    builtin_path = target.with_name(BUILTIN_STARTS)
    old = Tables.load(builtin_path.read_bytes(), target.read_bytes()) if target.is_file() and builtin_path.is_file() \
        else None
    structures: dict[str, tuple[list[GeneralGait], GeneralNLP]] = {}
    for name, aliases, cases, speeds, fresh, builtin in SHIPPED_STRUCTURES:
        if only is None or only == name:
            structures.update(structure_tables(name, aliases, cases, speeds, fresh, builtin,
                                               target.with_name(BUILTIN_STARTS),
                                               log=lambda m: print(m, flush=True)))
    kept, aliases = _kept_arrays(target, set(structures)) if only is not None else ({}, {})
    n = write_table(structures, target, code_fingerprint(), kept, aliases)
    print(f"{n} stored gaits of {len(structures)} structures written to {target}")
    if old is not None and builtin_path.is_file():
        # never a dearer stored start than before: the points the regeneration lost or made dearer put back
        problems = [_problem_of(name, lift, torque) for name, _, cases, _, _, _ in SHIPPED_STRUCTURES
                    if only is None or only == name for lift, torque in cases]
        monotone_rewrite(old, builtin_path, target, problems, code_fingerprint(), log=lambda m: print(m, flush=True))
    return 0


def _problem_of(name: str, liftoff: bool, torque: bool) -> GeneralProblem:
    from ..modelfile import resolve_multibody_model
    from .from_model import problem_from_description

    return problem_from_description(resolve_multibody_model(str(_examples() / name)), {}, liftoff=liftoff,
                                    foot_torque=torque)


def _kept_arrays(path: Path, replaced: set[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The arrays and aliases of ``path``'s structures other than ``replaced`` (none if it does
    not exist)."""
    if not path.exists():
        return {}, {}
    data = path.read_bytes()
    aliases = {a: d for a, d in table_meta(data).get("aliases", {}).items() if a not in replaced and d not in replaced}
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: np.array(z[k]) for k in z.files if k != "meta" and k.split("_", 1)[0] not in replaced}, aliases


if __name__ == "__main__":
    raise SystemExit(main())
