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
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..memo import Memo
from .formulation_general import GeneralProblem
from .gait import GaitSolution, SolverCache
from .general_gait import GeneralGait, nlp_for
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
