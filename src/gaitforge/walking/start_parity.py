"""One optimum, two tables: the five-link biped's stored starts on both transcriptions.

The built-in five-link biped of Hardt, Kreutz-Delgado, Helton & von Stryk (*Obtaining Minimum
Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal Control*, Table 1) is
solved by two transcriptions of the same optimal control problem: the hand-written one
(:mod:`.formulation_full`, stored starts in :mod:`.library`) and the general one of its model
file (:mod:`.formulation_general`, stored starts in :mod:`.general_starts`). Both have the same
optima (docs/own_biped.md, "Five-link through the general path"), but each search keeps, at a
few speeds, a local optimum the other path beats. :func:`cheapest_known` makes both tables hold
at every point the cheapest optimum either path knows: each path's stored optimum and its
stored-start sweep's gait, each path's search from the default guesses, and its neighbours'
optima, every one solved on both transcriptions (the other path's knots interpolated onto this
mesh), kept where cheaper and mesh-converged, until a round changes nothing.

:func:`reconcile` (``python -m gaitforge.walking.start_parity``) does the same on the shipped
tables without regenerating them: only the points where the two tables, both paths' sweeps
from them and both paths' searches disagree are re-solved, from those gaits and their
neighbours', and an entry is replaced only by a gait cheaper on the base mesh *and* after the
mesh check, which it must pass (:func:`cheaper_refined`): a stored start never becomes dearer.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..memo import Memo
from .formulation_general import GeneralProblem
from .gait import GaitSolution, SolverCache
from .general_gait import MEMO_SIZE, GeneralGait, nlp_for
from .problem import GaitProblem

TIE = 1e-4
"""Relative saving below which a gait from another start is the same optimum (kept as it was)."""

Case = tuple[bool, bool]
Gait = Any
"""A gait of either path (:class:`~.gait.GaitSolution` or :class:`~.general_gait.GeneralGait`)."""


def _knots(sol: Gait) -> list:
    return [(ph.t, ph.q, ph.v, ph.u) for ph in sol.phases]


def _ok(g: Gait | None) -> bool:
    return g is not None and bool(g.success)


def builtin_problem(pr: GeneralProblem) -> GaitProblem:
    """The built-in five-link problem of a general five-link problem (same speed and case)."""
    return GaitProblem(speed=pr.speed, liftoff=pr.liftoff, ankle=pr.foot_torque)


def on_builtin(pr: GaitProblem, src: Gait, cache: SolverCache) -> GaitSolution:
    """The built-in transcription of ``pr`` solved (primal) from ``src``: its decision vector
    when ``src`` is of this transcription, else its knots interpolated onto this mesh (the
    general path's torques padded with zero ankle columns)."""
    from .gait import nlp_for as builtin_nlp
    from .guess import interpolate_gait

    nlp = builtin_nlp(pr, pr.nodes, cache=cache)
    if isinstance(src, GaitSolution) and nlp.same_structure(src):
        return nlp.solve(pr, w0=src.w, verify=False)
    phases = [(ph.q, ph.v, np.hstack([ph.u, np.zeros((len(ph.t), 6 - ph.u.shape[1]))])) for ph in src.phases]
    guess = interpolate_gait(phases, [ph.t for ph in src.phases], pr.nodes)
    return nlp.solve(pr, guess, (src.step_length, src.impulse), verify=False)


def on_general(pr: GeneralProblem, src: Gait, memo: Memo) -> GeneralGait:
    """The general transcription of ``pr`` on its base mesh solved (primal) from ``src``: its
    decision vector when ``src`` is of this transcription, else its knots
    (:meth:`~.general_gait.GeneralNLP.from_knots`)."""
    nlp = nlp_for(pr, pr.phase_nodes, memo)
    if isinstance(src, GeneralGait) and src.nodes == tuple(pr.phase_nodes) and len(src.w) == nlp.tr.n_w:
        w0 = src.w
    else:
        w0 = nlp.from_knots(_knots(src), src.step_length, src.impulse)
    return nlp.solve(pr, w0, verify=False)


@dataclasses.dataclass(frozen=True)
class Side:
    """One transcription's part in :func:`improve_point`: how to solve from any gait, how to
    mesh-check and verify a solve of it."""

    solve: Callable[[Gait], Gait]
    converged: Callable[[Gait], bool]
    verify: Callable[[Gait], Gait]


def improve_point(current: Gait, pool: Sequence[Gait], side: Side, comparable: Sequence[bool]) -> Gait | None:
    """The cheapest mesh-converged solve from ``pool`` if cheaper than ``current`` by more than
    :data:`TIE` (relative), else None. A pool gait of the same speed (``comparable``) is solved
    only when its own cost is below the current one (else it cannot win); a neighbour always."""
    bar = current.cost_per_m * (1 - TIE) if _ok(current) else np.inf
    sols = [side.solve(g) for g, same in zip(pool, comparable) if _ok(g) and (not same or g.cost_per_m < bar)]
    for sol in sorted((s for s in sols if _ok(s)), key=lambda s: s.cost_per_m):
        if sol.cost_per_m >= bar:
            return None
        if side.converged(sol):
            return side.verify(sol)
    return None


def _general_converged(memo: Memo, g: GeneralGait) -> bool:
    from .general_starts import mesh_check

    return mesh_check(g, memo)[1]


def _builtin_converged(fine_nodes, cache: SolverCache, g: GaitSolution) -> bool:
    from .library import mesh_check

    return mesh_check(g, fine_nodes, cache)[1]


def cheapest_known(problems: Sequence[GeneralProblem], general: list, builtin: list, memo: Memo,
                   cache: SolverCache, pools: Sequence[Sequence[Gait]] = (), neighbours: Sequence[bool] = (),
                   log=print) -> set[int]:
    """One round over a case's points (``general[i]``, ``builtin[i]``: each path's gait at
    ``problems[i]``, replaced in place): each side solved from the other side's gait, from
    ``pools[i]`` (gaits at that speed: stored-start sweeps, searches) and, where
    ``neighbours[i]``, from its own neighbours' gaits; returns the points where a gait changed."""
    from .gait import nlp_for as builtin_nlp
    from .mesh import finer

    changed: set[int] = set()
    for i, pr in enumerate(problems):
        bp = builtin_problem(pr)
        gnlp = nlp_for(pr, pr.phase_nodes, memo)
        sides = {
            "general": Side(functools.partial(on_general, pr, memo=memo),
                            functools.partial(_general_converged, memo), gnlp.verify),
            "built-in": Side(functools.partial(on_builtin, bp, cache=cache),
                             functools.partial(_builtin_converged, finer(bp.nodes, 1.5), cache),
                             builtin_nlp(bp, bp.nodes, cache=cache).verify),
        }
        for name, gaits, other in (("general", general, builtin), ("built-in", builtin, general)):
            near = [gaits[j] for j in (i - 1, i + 1) if 0 <= j < len(gaits)] if (neighbours and neighbours[i]) else []
            pool = [other[i], *(pools[i] if pools else ()), *near]
            same = [True] * (len(pool) - len(near)) + [False] * len(near)
            new = improve_point(gaits[i], pool, sides[name], same)
            if new is not None:
                old = gaits[i].cost_per_m if _ok(gaits[i]) else float("nan")
                log(f"  {name} {pr.speed:g} m/min: {old:.2f} -> {new.cost_per_m:.2f}")
                gaits[i] = new
                changed.add(i)
    return changed


# ---------------------------------------------------------------------------- the rounds
def stored_builtin(problems: Sequence[GeneralProblem], cache: SolverCache) -> list:
    """The built-in path's shipped stored optimum at each of ``problems`` (confirmed: solved
    primal-dual from itself on today's transcription), or None where it has none."""
    from .gait import nlp_for as builtin_nlp
    from .library import shipped_starts, structure_digest

    out: list = []
    for pr in problems:
        bp = builtin_problem(pr)
        table = shipped_starts(structure_digest(bp, bp.nodes))
        nlp = builtin_nlp(bp, bp.nodes, cache=cache)
        j = None if table is None or table.w.shape[1] != nlp.tr.n_w else table.index(bp.speed, 1e-6)
        if table is None or j is None:
            out.append(None)
            continue
        duals = table.duals(j)
        sol = nlp.solve(bp, w0=table.w[j], duals=duals if duals is not None and len(duals[0]) == nlp.tr.n_g
                        else None, verify=False)
        out.append(nlp.verify(sol) if sol.success else None)
    return out


def builtin_table(gaits: Sequence[Any]):
    """A :class:`~.library.StartTable` of the successful gaits (with their multipliers)."""
    from .library import StartTable, solution_duals

    ok = [g for g in gaits if _ok(g) and g.w is not None]
    table = StartTable.empty(len(ok[0].w)) if ok else StartTable.empty(0)
    for g in ok:
        table = table.with_gait(g.problem.speed, g.cost_per_m, g.w, solution_duals(g))
    return table


def general_table_bytes(problem: GeneralProblem, gaits: Sequence[Any], memo: Memo) -> bytes:
    """A general table file holding ``gaits`` (successful ones, one structure: ``problem``'s)."""
    from .general_starts import _stored_gait_arrays, structure_digest, table_bytes

    nlp = nlp_for(problem, problem.phase_nodes, memo)
    ok = [g for g in gaits if _ok(g)]
    arrays = _stored_gait_arrays(ok, nlp)
    digest = structure_digest(problem, problem.phase_nodes)
    return table_bytes({f"{digest}_{k}": a for k, a in arrays.items()}, "")


def stored_sweeps(problems: dict, general: dict, builtin: dict, memos: dict, cache: SolverCache) -> dict:
    """Both paths' four-case sweeps from these stored gaits, as ``gaitforge sweep`` runs them:
    ``{case: [[general gait, built-in gait] at each speed]}``."""
    from .general_starts import sweep_with_stored_starts
    from .sweep import StoredStarts, sweep

    cases = list(problems)
    speeds = [pr.speed for pr in problems[cases[0]]]
    starts = StoredStarts({c: builtin_table(builtin[c]) for c in cases}, {})
    ref = sweep(GaitProblem(), speeds, cases, mesh_tol=None, starts=starts)
    out = {}
    for c in cases:
        base = problems[c][0]
        gen = sweep_with_stored_starts(base, speeds, memo=memos[c],
                                       data=general_table_bytes(base, general[c], memos[c]))
        out[c] = [[g, b] for g, b in zip(gen, ref.gaits[c])]
    return out


def searches(problems: Sequence[GeneralProblem], cache: SolverCache) -> list:
    """The built-in path's search from the default guesses at each point (no stored starts,
    :func:`~.continuation.search_gait`), on the base mesh: ``[[gait] at each speed]`` (the
    general path's search is a candidate of its own table already,
    :func:`~.general_starts.structure_gaits`)."""
    from .continuation import search_gait

    return [[search_gait(builtin_problem(pr), cache=cache)] for pr in problems]


def both_tables(problems: dict, general: dict, memos: dict, rounds: int = 4, log=print) -> dict:
    """Make ``general[case][i]`` (replaced in place) and the returned built-in gaits
    ``{case: [...]}`` at every point the cheapest optimum either path knows: the built-in
    path's shipped stored optima, its search (first round), each path's stored-start sweep, and
    the neighbours' optima (first round, then next to a changed point), every one solved on
    both transcriptions (:func:`cheapest_known`); until a round's sweeps find nothing cheaper."""
    cache = SolverCache()
    builtin = {c: stored_builtin(prs, cache) for c, prs in problems.items()}
    searched = {c: searches(prs, cache) for c, prs in problems.items()}
    near = {c: [True] * len(prs) for c, prs in problems.items()}
    for r in range(rounds):
        sweeps = stored_sweeps(problems, general, builtin, memos, cache)
        total = 0
        for c, prs in problems.items():
            log(f"five-link both paths, liftoff={c[0]} foot_torque={c[1]}, round {r + 1}")
            pools = [[*sweeps[c][i], *(searched[c][i] if r == 0 else ())] for i in range(len(prs))]
            changed = cheapest_known(prs, general[c], builtin[c], memos[c], cache, pools, near[c], log=log)
            near[c] = [bool({i - 1, i + 1} & changed) for i in range(len(prs))]
            total += len(changed)
        if not total:
            break
    return builtin


# ---------------------------------------------------------------------------- targeted, monotone
SWEEP_TOL = 1e-3
"""Relative spread of a point's known costs (both tables, both stored-start sweeps, both
searches) above which :func:`reconcile` re-solves it: the stored starts' bar against the search
(``tests/walking/test_sweep_starts.py``)."""


@dataclasses.dataclass(frozen=True)
class Tables:
    """Both table files as they are written: the five-link path's tables by digest
    (:func:`~.library.read_tables`) and the general file's arrays and aliases
    (:func:`~.general_starts.file_arrays`)."""

    builtin: dict
    general: dict
    aliases: dict

    @staticmethod
    def load(builtin: bytes, general: bytes) -> Tables:
        from .general_starts import file_arrays
        from .library import read_tables

        return Tables(read_tables(builtin), *file_arrays(general))

    def general_starts(self, digest: str):
        """The general file's :class:`~.general_starts.StoredStarts` of ``digest`` (or its alias)."""
        from .general_starts import StoredStarts
        from .library import StartTable

        d = self.aliases.get(digest, digest)
        get = lambda name: self.general.get(f"{d}_{name}")  # noqa: E731
        layout = np.asarray(self.general[f"{d}_layout"])
        return StoredStarts(StartTable.from_arrays(get), np.array(get("objective"), float),
                            np.array(get("violation"), float), int(layout[1]))

    def with_general(self, digest: str, starts, code: str) -> Tables:
        """These tables with the general structure ``digest`` (or the one it is an alias of) holding ``starts``."""
        from .general_starts import stored_arrays

        d = self.aliases.get(digest, digest)
        arrays = {k: a for k, a in self.general.items() if k.split("_", 1)[0] != d}
        arrays.update({f"{d}_{k}": a for k, a in stored_arrays(starts).items()})
        arrays[f"{d}_code"] = np.frombuffer(code.encode(), np.uint8)
        return dataclasses.replace(self, general=arrays)

    def with_builtin(self, digest: str, table) -> Tables:
        return dataclasses.replace(self, builtin={**self.builtin, digest: table})

    def general_bytes(self, code: str) -> bytes:
        from .general_starts import table_bytes

        return table_bytes(self.general, code, self.aliases)


@dataclasses.dataclass(frozen=True)
class CaseKeys:
    """One case of the five-link on both paths: its problems and the digests of its tables on
    the base mesh and the mesh check's (``(coarse, fine)``)."""

    builtin: GaitProblem
    general: GeneralProblem
    b: tuple[str, str]
    g: tuple[str, str]


def case_keys(cases: Sequence[Case]) -> dict:
    """``{case: CaseKeys}`` of the five-link's cases (examples/five_link.toml on the general path)."""
    from ..modelfile import resolve_multibody_model
    from .from_model import problem_from_description
    from .general_starts import _examples
    from .general_starts import structure_digest as general_digest
    from .library import structure_digest
    from .mesh import finer

    model = resolve_multibody_model(str(_examples() / "five_link.toml"))
    out = {}
    for lift, ankle in cases:
        b = GaitProblem(liftoff=lift, ankle=ankle)
        g = problem_from_description(model, {}, liftoff=lift, foot_torque=ankle)
        bn, gn = (b.nodes, finer(b.nodes, 1.5)), (g.phase_nodes, finer(g.phase_nodes, 1.5))
        out[(lift, ankle)] = CaseKeys(b, g, (structure_digest(b, bn[0]), structure_digest(b, bn[1])),
                                      (general_digest(g, gn[0]), general_digest(g, gn[1])))
    return out


def entry(table, speed: float, tol: float = 1e-2) -> float:
    """The cost a :class:`~.library.StartTable` stores at ``speed`` (within ``tol``), or inf."""
    j = table.index(speed, tol)
    return float(table.costs[j]) if j is not None else np.inf


def cheaper_refined(current: tuple[float, float], sols: Sequence[Gait], mesh) -> tuple[Gait, Gait] | None:
    """The cheapest of ``sols`` that beats ``current`` = ``(base-mesh cost, mesh-checked cost)``
    on both meshes by more than :data:`TIE`: ``(gait, its mesh check's gait)``, where
    ``mesh(gait)`` = ``(finer-mesh gait, converged)``; None if none does. A gait that is cheaper
    on the base mesh only (its mesh check dearer, or not converged) never replaces a stored one."""
    for sol in sorted((s for s in sols if _ok(s)), key=lambda s: s.cost_per_m):
        if sol.cost_per_m >= current[0] * (1 - TIE):
            return None
        h, converged = mesh(sol)
        if converged and h.cost_per_m < current[1] * (1 - TIE):
            return sol, h
    return None


def differs(costs: Sequence[float | None], tol: float = SWEEP_TOL) -> bool:
    """Whether the known costs of a point spread by more than ``tol`` (relative), or one is unknown."""
    c = np.array([np.inf if x is None else x for x in costs], float)
    return bool(not np.all(np.isfinite(c)) or c.max() > c.min() * (1 + tol))


def _cost(g: Gait | None) -> float | None:
    return g.cost_per_m if g is not None and g.success else None


def stored_start_sweeps(tables: Tables, keys: dict, memos: dict, code: str) -> dict:
    """Both paths' sweeps of :data:`~.sweep.DEFAULT_SPEEDS` from ``tables`` on the base mesh, as
    ``make bench``'s ``sweep`` runs them: ``{case: [(built-in gait, general gait)]}``."""
    from .general_starts import sweep_with_stored_starts
    from .sweep import DEFAULT_SPEEDS, StoredStarts, sweep

    starts = StoredStarts({c: tables.builtin[k.b[0]] for c, k in keys.items()},
                          {c: tables.builtin[k.b[1]] for c, k in keys.items()})
    ref = sweep(GaitProblem(), DEFAULT_SPEEDS, list(keys), mesh_tol=None, starts=starts)
    data = tables.general_bytes(code)
    return {c: list(zip(ref.gaits[c], sweep_with_stored_starts(k.general, DEFAULT_SPEEDS, memo=memos[c], data=data)))
            for c, k in keys.items()}


def search_sweeps(keys: dict, memos: dict) -> dict:
    """Both paths' searches of :data:`~.sweep.DEFAULT_SPEEDS` (no stored starts), on the base
    mesh: ``{case: [(built-in gait, general gait)]}``."""
    from .general_gait import speed_sweep
    from .sweep import DEFAULT_SPEEDS, sweep

    ref = sweep(GaitProblem(), DEFAULT_SPEEDS, list(keys), mesh_tol=None)
    return {c: list(zip(ref.gaits[c], speed_sweep(k.general, DEFAULT_SPEEDS, memo=memos[c]))) for c, k in keys.items()}


def regridded(tables: Tables, keys: dict, memos: dict, code: str, log=print) -> Tables:
    """``tables`` with every general five-link row stored near, but not at, a speed of
    :data:`~.sweep.DEFAULT_SPEEDS` (within :data:`~.general_starts.SAME_SPEED`) re-solved at
    that speed, primal-dual from itself (the same optimum, the built-in table's speed); a row
    whose solve fails or moves by more than :data:`SWEEP_TOL` is kept as it was."""
    from .general_starts import SAME_SPEED, with_stored_gait
    from .sweep import DEFAULT_SPEEDS

    for c, k in keys.items():
        for digest in k.g:
            starts = before = tables.general_starts(digest)
            nodes = tuple(int(n) for n in _nodes_of(k, digest))
            nlp = nlp_for(k.general, nodes, memos[c])
            for v in DEFAULT_SPEEDS:
                j = starts.table.index(v, SAME_SPEED)
                if j is None or abs(starts.table.speeds[j] - v) <= 1e-9:
                    continue
                pr = k.general.with_(speed=v)
                sol = nlp.solve(pr, starts.table.w[j], duals=starts.table.duals(j), verify=False)
                old = float(starts.table.costs[j])
                if not sol.success or abs(sol.cost_per_m - old) > SWEEP_TOL * old:
                    log(f"  general {nodes} {v:g} m/min: not moved onto the grid ({sol.status}, "
                        f"{old:.2f} -> {sol.cost_per_m:.2f})")
                    continue
                starts = with_stored_gait(starts, sol, nlp)
            if starts is not before:
                tables = tables.with_general(digest, starts, code)
    return tables


def _nodes_of(k: CaseKeys, digest: str):
    from .mesh import finer

    return k.general.phase_nodes if digest == k.g[0] else finer(k.general.phase_nodes, 1.5)


@dataclasses.dataclass(frozen=True)
class Change:
    """One replaced stored point: its case, speed, path and old and new costs (base mesh, and
    the mesh check's)."""

    case: Case
    speed: float
    path: str
    old: tuple[float, float]
    new: tuple[float, float]

    def line(self) -> str:
        from .sweep import case_label

        return (f"  {case_label(*self.case)} {self.speed:g} m/min, {self.path}: {self.old[0]:.2f} -> "
                f"{self.new[0]:.2f} (mesh check {self.old[1]:.2f} -> {self.new[1]:.2f})")


def _pool(known: Sequence[Sequence[Gait]], i: int, current: float) -> list:
    """The starts of point ``i`` from ``known[j]`` (the gaits every source holds at speed ``j``):
    its own speed's that are cheaper than ``current`` (others cannot win), and all its
    neighbours'."""
    own = [g for g in known[i] if _ok(g) and g.cost_per_m < current * (1 - TIE)]
    return own + [g for j in (i - 1, i + 1) if 0 <= j < len(known) for g in known[j] if _ok(g)]


def _improve_builtin(tables: Tables, k: CaseKeys, v: float, pool, cache) -> tuple[Tables, Change | None]:
    from .library import mesh_check, solution_duals
    from .mesh import finer

    coarse, fine = (tables.builtin[d] for d in k.b)
    current = (entry(coarse, v), entry(fine, v))
    bp = k.builtin.with_(speed=v)
    found = cheaper_refined(current, [on_builtin(bp, g, cache) for g in pool],
                            lambda s: mesh_check(s, finer(bp.nodes, 1.5), cache))
    if found is None:
        return tables, None
    for digest, table, g in zip(k.b, (coarse, fine), found):
        table = table.without(v, 1e-2).with_gait(v, g.cost_per_m, g.w, solution_duals(g))
        tables = tables.with_builtin(digest, table)
    return tables, Change((k.builtin.liftoff, k.builtin.ankle), v, "built-in", current,
                          (found[0].cost_per_m, found[1].cost_per_m))


def _improve_general(tables: Tables, k: CaseKeys, v: float, pool, memo: Memo, code: str):
    from .general_starts import mesh_check, with_stored_gait

    starts = [tables.general_starts(d) for d in k.g]
    current = (entry(starts[0].table, v), entry(starts[1].table, v))
    pr = k.general.with_(speed=v)
    found = cheaper_refined(current, [on_general(pr, g, memo) for g in pool], lambda s: mesh_check(s, memo))
    if found is None:
        return tables, None
    for digest, st, g in zip(k.g, starts, found):
        tables = tables.with_general(digest, with_stored_gait(st, g, nlp_for(pr, g.nodes, memo)), code)
    return tables, Change((k.builtin.liftoff, k.builtin.ankle), v, "general", current,
                          (found[0].cost_per_m, found[1].cost_per_m))


def improve_round(tables: Tables, keys: dict, known: dict, memos: dict, cache: SolverCache, code: str,
                  log=print) -> tuple[Tables, list[Change]]:
    """One round of :func:`reconcile`: every point whose known costs (both tables' and
    ``known[case][i]``'s gaits: sweeps, searches) differ by more than :data:`SWEEP_TOL`,
    re-solved on both paths from the known gaits at its speed and its neighbours'; its entry
    replaced (both meshes) only by a gait cheaper on both (:func:`cheaper_refined`)."""
    from .sweep import DEFAULT_SPEEDS

    changes: list[Change] = []
    for c, k in keys.items():
        for i, v in enumerate(DEFAULT_SPEEDS):
            b, g = entry(tables.builtin[k.b[0]], v), entry(tables.general_starts(k.g[0]).table, v)
            if not differs([b, g, *(_cost(x) for x in known[c][i])]):
                continue
            tables, ch_b = _improve_builtin(tables, k, v, _pool(known[c], i, b), cache)
            tables, ch_g = _improve_general(tables, k, v, _pool(known[c], i, g), memos[c], code)
            for ch in (ch_b, ch_g):
                if ch is not None:
                    log(ch.line())
                    changes.append(ch)
    return tables, changes


def reconcile(tables: Tables, keys: dict, code: str, rounds: int = 3, search: bool = True, save=None,
              log=print) -> tuple[Tables, list[Change]]:
    """The targeted, monotone regeneration of both five-link tables: the general rows moved onto
    the built-in grid (:func:`regridded`), then rounds of :func:`improve_round` over the points
    where the two tables and both paths' stored-start sweeps (and, in the first round, both
    paths' searches) disagree, until a round changes nothing. No entry is ever replaced by a
    dearer one, on either mesh. ``save(tables)`` is called after each step (a stopped run
    resumes from there: the points that agree are not solved again)."""
    from .sweep import DEFAULT_SPEEDS

    memos = {c: Memo(MEMO_SIZE) for c in keys}
    cache = SolverCache()
    tables = regridded(tables, keys, memos, code, log=log)
    if save is not None:
        save(tables)
    searched = search_sweeps(keys, memos) if search else {c: [()] * len(DEFAULT_SPEEDS) for c in keys}
    changes: list[Change] = []
    for r in range(rounds):
        log(f"round {r + 1}: both stored-start sweeps")
        sweeps = stored_start_sweeps(tables, keys, memos, code)
        known = {c: [(*sweeps[c][i], *(searched[c][i] if r == 0 else ())) for i in range(len(sweeps[c]))]
                 for c in keys}
        tables, new = improve_round(tables, keys, known, memos, cache, code, log=log)
        changes += new
        if save is not None and new:
            save(tables)
        if not new:
            break
    return tables, changes


def disagreements(tables: Tables, keys: dict, memos: dict, code: str, tol: float = SWEEP_TOL) -> list:
    """``(case, speed, built-in, general)`` stored-start sweep costs where the two paths' sweeps
    from ``tables`` differ by more than ``tol`` (relative)."""
    from .sweep import DEFAULT_SPEEDS

    out = []
    for c, pairs in stored_start_sweeps(tables, keys, memos, code).items():
        out += [(c, v, _cost(b), _cost(g)) for v, (b, g) in zip(DEFAULT_SPEEDS, pairs)
                if differs([_cost(b), _cost(g)], tol)]
    return out


def improve_structure(tables: Tables, problem: GeneralProblem, memo: Memo, code: str, search: bool = True,
                      log=print) -> tuple[Tables, list[Change]]:
    """A general structure's stored points (``problem``'s, on its base mesh and the mesh
    check's) each re-solved from its neighbours' stored optima and, with ``search``, from the
    search's (:func:`~.general_gait.solve_general_gait` on the base mesh); an entry replaced
    only by a gait cheaper on both meshes (:func:`cheaper_refined`: judged by its mesh-checked
    cost, not by the base mesh's alone)."""
    from .general_gait import solve_general_gait
    from .general_starts import mesh_check, structure_digest, with_stored_gait
    from .mesh import finer

    digests = [structure_digest(problem, m) for m in (problem.phase_nodes, finer(problem.phase_nodes, 1.5))]
    changes: list[Change] = []
    for v in [float(x) for x in tables.general_starts(digests[0]).table.speeds]:
        starts = [tables.general_starts(d) for d in digests]
        pr, rows = problem.with_(speed=v), starts[0].table
        nlp = nlp_for(pr, pr.phase_nodes, memo)
        j = int(np.argmin(np.abs(rows.speeds - v)))
        sols = [nlp.solve(pr, rows.w[n], verify=False) for n in (j - 1, j + 1) if 0 <= n < len(rows.speeds)]
        if search:
            sols.append(solve_general_gait(pr, None, memo=memo))
        current = (entry(starts[0].table, v), entry(starts[1].table, v))
        found = cheaper_refined(current, sols, lambda s: mesh_check(s, memo))
        if found is None:
            continue
        for digest, st, g in zip(digests, starts, found):
            tables = tables.with_general(digest, with_stored_gait(st, g, nlp_for(pr, g.nodes, memo)), code)
        changes.append(Change((problem.liftoff, problem.foot_torque), v, f"general {problem.model.name}", current,
                              (found[0].cost_per_m, found[1].cost_per_m)))
        log(changes[-1].line())
    return tables, changes


def _label(cost: float | None) -> str:
    return "failed" if cost is None else f"{cost:.2f}"


def write_tables(tables: Tables, builtin_path, general_path, code: str) -> None:
    """Rewrite (atomically) the table files whose arrays ``tables`` changes."""
    from ..io import write_bytes
    from .library import tables_bytes

    old = Tables.load(Path(builtin_path).read_bytes(), Path(general_path).read_bytes())
    if not _same_arrays(_flat(old.builtin), _flat(tables.builtin)):
        write_bytes(builtin_path, tables_bytes(tables.builtin))
    if not _same_arrays(old.general, tables.general) or old.aliases != tables.aliases:
        write_bytes(general_path, tables.general_bytes(code))


def monotone_rewrite(old: Tables, builtin_path, general_path, problems: Sequence[GeneralProblem], code: str,
                     log=print) -> None:
    """After a full regeneration wrote both files: every point where ``old`` (the tables before
    it) held a gait cheaper after the mesh check put back (:func:`kept_builtin`,
    :func:`kept_general` over ``problems``), so that no stored start became dearer."""
    from .sweep import CASES

    new = Tables.load(Path(builtin_path).read_bytes(), Path(general_path).read_bytes())
    new = kept_builtin(old, new, [k.b for k in case_keys(CASES).values()], log)
    new = kept_general(old, new, problems, Memo(MEMO_SIZE), code, log)
    write_tables(new, builtin_path, general_path, code)


def _flat(tables: dict) -> dict:
    return {f"{d}_{name}": a for d, t in tables.items() for name, a in t.arrays().items()}


def _same_arrays(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def _seven_link() -> GeneralProblem:
    from ..modelfile import resolve_multibody_model
    from .from_model import problem_from_description
    from .general_starts import _examples

    return problem_from_description(resolve_multibody_model(str(_examples() / "seven_link.toml")), {})


def main(argv=None) -> int:
    """``python -m gaitforge.walking.start_parity [--rounds N] [--no-search] [--seven-link]
    [--dry-run] [FOLDER]``: the targeted, monotone regeneration of the stored starts in FOLDER
    (default: the shipped ones): both five-link tables by :func:`reconcile`, then the points
    where the two paths' stored-start sweeps still differ printed; with ``--seven-link``
    instead the general table's examples/seven_link.toml structure by
    :func:`improve_structure`. Every replaced entry is printed with its old and new costs; the
    tables are rewritten after each step unless ``--dry-run``."""
    import argparse
    import sys

    from .collocate import single_threaded_blas
    from .general_starts import SHIPPED_STARTS as GENERAL
    from .library import SHIPPED_STARTS as BUILTIN
    from .library import code_fingerprint
    from .sweep import CASES, case_label

    ap = argparse.ArgumentParser(prog="python -m gaitforge.walking.start_parity")
    ap.add_argument("folder", nargs="?", type=Path, default=Path(__file__).with_name("data"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-search", action="store_true")
    ap.add_argument("--seven-link", action="store_true")
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args(argv)
    missing = [p for p in (args.folder / BUILTIN, args.folder / GENERAL) if not p.is_file()]
    if missing or args.rounds < 1:
        print(f"error: {'no table file ' + str(missing[0]) if missing else '--rounds must be at least 1'}",
              file=sys.stderr)
        return 2
    single_threaded_blas()
    code = code_fingerprint()
    tables = Tables.load((args.folder / BUILTIN).read_bytes(), (args.folder / GENERAL).read_bytes())
    save = None if args.dry_run else (lambda t: write_tables(t, args.folder / BUILTIN, args.folder / GENERAL, code))
    log = lambda m: print(m, flush=True)  # noqa: E731
    keys = case_keys(CASES)
    try:
        if args.seven_link:
            tables, changes = improve_structure(tables, _seven_link(), Memo(MEMO_SIZE), code, not args.no_search, log)
            if save is not None and changes:
                save(tables)
            left = []
        else:
            tables, changes = reconcile(tables, keys, code, args.rounds, not args.no_search, save, log)
            left = disagreements(tables, keys, {c: Memo(MEMO_SIZE) for c in keys}, code)
    except KeyboardInterrupt:
        print("interrupted: the tables hold the last completed step", file=sys.stderr)
        return 130
    print(f"{len(changes)} stored points replaced by cheaper ones:")
    for ch in changes:
        print(ch.line())
    if not args.seven_link:
        print(f"{len(left)} points where the stored-start sweeps still differ by over {100 * SWEEP_TOL:g} %:")
    for c, v, b, g in left:
        print(f"  {case_label(*c)} {v:g} m/min: built-in {_label(b)}, general {_label(g)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


# ---------------------------------------------------------------------------- a full regeneration, kept monotone
def kept_builtin(old: Tables, new: Tables, pairs: Sequence[tuple[str, str]], log=print) -> Tables:
    """``new`` with, for each ``(coarse, fine)`` digest pair of the five-link path's tables,
    every point where ``old`` holds a gait cheaper after the mesh check (by more than
    :data:`TIE`; or ``new`` holds none there) put back from ``old``, both meshes; tables of
    another layout than the new ones' are not used (they cannot start today's transcription)."""
    for dc, df in pairs:
        if not all(d in t.builtin for d in (dc, df) for t in (old, new)):
            continue
        (oc, of), (nc, nf) = ((t.builtin[dc], t.builtin[df]) for t in (old, new))
        if oc.w.shape[1] != nc.w.shape[1] or of.w.shape[1] != nf.w.shape[1]:
            continue
        for j, v in enumerate(float(x) for x in oc.speeds):
            jf = of.index(v, 1e-2)
            if jf is None or not of.costs[jf] < entry(nf, v) * (1 - TIE):
                continue
            log(f"  built-in {v:g} m/min: kept the stored {oc.costs[j]:.2f} (mesh check {of.costs[jf]:.2f}) "
                f"over the regenerated {entry(nc, v):.2f} ({entry(nf, v):.2f})")
            nc = nc.without(v, 1e-2).with_gait(v, float(oc.costs[j]), oc.w[j], oc.duals(j))
            nf = nf.without(v, 1e-2).with_gait(v, float(of.costs[jf]), of.w[jf], of.duals(jf))
        new = new.with_builtin(dc, nc).with_builtin(df, nf)
    return new


def kept_general(old: Tables, new: Tables, problems: Sequence[GeneralProblem], memo: Memo, code: str,
                 log=print) -> Tables:
    """As :func:`kept_builtin` for the general table's structures of ``problems`` (each on its
    base mesh and the mesh check's): an old row is put back only if today's transcription
    still takes it for the same solution (:func:`~.general_starts.is_current`)."""
    from .general_starts import is_current, structure_digest, with_row_of
    from .mesh import finer

    for pr in problems:
        meshes = (tuple(pr.phase_nodes), finer(pr.phase_nodes, 1.5))
        digests = [structure_digest(pr, m) for m in meshes]
        try:
            (oc, of), (nc, nf) = ((t.general_starts(digests[0]), t.general_starts(digests[1])) for t in (old, new))
        except KeyError:
            continue
        nlps = [nlp_for(pr, m, memo) for m in meshes]
        before = nc
        for j, v in enumerate(float(x) for x in oc.table.speeds):
            jf = of.table.index(v, 1e-2)
            if jf is None or not of.table.costs[jf] < entry(nf.table, v) * (1 - TIE):
                continue
            if not (is_current(oc, j, nlps[0], pr) and is_current(of, jf, nlps[1], pr)):
                continue
            log(f"  general {pr.model.name} {v:g} m/min: kept the stored {oc.table.costs[j]:.2f} (mesh check "
                f"{of.table.costs[jf]:.2f}) over the regenerated {entry(nc.table, v):.2f} ({entry(nf.table, v):.2f})")
            nc, nf = with_row_of(nc, oc, j), with_row_of(nf, of, jf)
        if nc is not before:
            new = new.with_general(digests[0], nc, code).with_general(digests[1], nf, code)
    return new


def monotone_builtin(old: dict, path, log=print) -> None:
    """As :func:`monotone_rewrite` for the five-link path's table file alone (``old``: its
    tables by digest before the regeneration)."""
    from ..io import write_bytes
    from .library import read_tables, tables_bytes
    from .sweep import CASES

    new = Tables(read_tables(Path(path).read_bytes()), {}, {})
    kept = kept_builtin(Tables(old, {}, {}), new, [k.b for k in case_keys(CASES).values()], log)
    if not _same_arrays(_flat(kept.builtin), _flat(new.builtin)):
        write_bytes(path, tables_bytes(kept.builtin))
