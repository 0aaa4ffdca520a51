"""Sweeps over average speed for the four cases of section 6 of Hardt et al. ([Hardt] in docs/references.md).

Energy objectives have several local optima at higher speeds (docs/walking.md), so every case is swept
outward from a speed near 15 m/min (up, then down) and again downward from the top, each
point started from its neighbour in that direction (and, for the liftoff cases, also from the
no-liftoff gait at the same speed and from the neighbour with an impulse kick), keeping the
cheapest verified solution. Neighbour starts are primal-dual (:func:`.continuation.starts_for`):
they follow a branch; the kicks, a long-step strong-impulse start at the top speed and a
continuation from 12 m/min are primal and explore. Then each case is restarted from the other
cases' gaits where those bound it (:func:`seeds`). A start repeated on the same NLP is not
re-solved (the sweep's :class:`.gait.SolverCache` keeps every solve). Every kept gait is re-solved
on a 1.5x finer mesh; the point is *mesh-converged* when the cost moved by less than ``mesh_tol``.

The work is a sequence of :class:`Step` s, one pass at one (case, speed): ``search`` (first
pass), ``downward`` (downward pass), ``verify`` (re-simulation and mesh check) and ``seed``
(cross-seeding, and the mesh check of a gait it changed). A :class:`SearchLog` is told each
step's outcome (:class:`StepState`) as it is known and hands back the stored ones, which the
search then uses instead of recomputing them: since every step is deterministic given the
outcomes before it, a sweep resumed from any stored prefix gives the uninterrupted result
(:mod:`gaitforge.study.speed_sweep` stores the steps in a result folder).

With ``workers=2`` the two ankle groups run in two processes that exchange their search
results for the cross-seeding; the result is the serial one, bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .collocate import single_threaded_blas
from .continuation import EASY_SPEED, as_guess, better, continuation, impulse_branch_start, multistart
from .gait import GaitSolution, SolverCache, nlp_for
from .mesh import finer
from .problem import GaitProblem

Case = tuple[bool, bool]
"""``(liftoff, ankle)``."""

CASES: tuple[Case, ...] = ((False, False), (False, True), (True, False), (True, True))
"""(liftoff, ankle) for the four cases, in the order the continuation needs them."""

STEP_KINDS = ("search", "downward", "verify", "seed")
"""The passes of a sweep, in the order they run for a case group."""


@dataclass(frozen=True)
class SearchStrategy:
    """How :func:`sweep` searches for the cheapest gait of every (case, speed).

    The energy objective has several local optima (branches) at higher speeds; these are the
    knobs of the search that finds the cheapest (docs/walking.md, "Sweeps"). The defaults give
    the documented results.

    Attributes
    ----------
    anchor_speed : float
        m/min. The first pass starts at the sweep speed nearest this (the default guess
        converges there in few iterations) and continues outward, up then down.
    kick_impulse : float
        N·s. Liftoff cases also start every point from the neighbour with its impulse raised to
        at least this (the start "with an initial liftoff impulse"), a primal start that can
        leave the neighbour's branch.
    impulse_branch : float
        N·s. A gait with a liftoff impulse above this is on the *impulse branch* (long steps,
        strong push), which the search follows even where it is not the cheapest.
    continuation_step : float
        m/min. Speed increment of the continuation from :data:`~.continuation.EASY_SPEED`
        (12 m/min) to the top speed, the start that finds the impulse branch there.
    cold_starts, cold_starts_liftoff : int
        Default-guess starts where no neighbour succeeded (without / with liftoff: the second
        has an initial impulse).
    mesh_factor : float
        The mesh check re-solves every kept gait on a mesh this many times finer.
    same_branch_impulse : float
        N·s. The mesh check dual-starts from the previous speed's fine-mesh solve only when the
        two impulses differ by less than this (the same branch).
    """

    anchor_speed: float = 15.0
    kick_impulse: float = 3.0
    impulse_branch: float = 0.5
    continuation_step: float = 4.0
    cold_starts: int = 1
    cold_starts_liftoff: int = 2
    mesh_factor: float = 1.5
    same_branch_impulse: float = 1.0

    def on_impulse_branch(self, sol: GaitSolution | None) -> bool:
        """Whether ``sol`` succeeded with an impulse above :attr:`impulse_branch`."""
        return sol is not None and sol.success and sol.impulse > self.impulse_branch


DEFAULT_STRATEGY = SearchStrategy()

ANCHOR_SPEED = DEFAULT_STRATEGY.anchor_speed
"""The sweep starts here (m/min): see :class:`SearchStrategy`."""

DEFAULT_SPEEDS = tuple(float(v) for v in np.linspace(6.0, 60.0, 15).round(2))

IMPULSE_BRANCH = DEFAULT_STRATEGY.impulse_branch
"""A gait with a liftoff impulse above this (N s) is on the impulse branch."""


def case_label(liftoff: bool, ankle: bool) -> str:
    return ("liftoff" if liftoff else "no-liftoff") + ("+ankle" if ankle else "")


@dataclass(frozen=True)
class SweepResult:
    """Best gait per (case, speed); ``None`` where every start failed."""

    speeds: tuple[float, ...]
    cases: tuple[Case, ...]
    gaits: dict
    total_time_s: float
    solves: int

    def table(self) -> list[dict]:
        rows = []
        for c in self.cases:
            for v, g in zip(self.speeds, self.gaits[c]):
                row: dict[str, Any] = {"case": case_label(*c), "speed_m_per_min": v}
                if g is None or not g.success:
                    row.update(status=g.status if g else "not solved", cost_per_m=None)
                else:
                    row.update(g.summary())
                rows.append(row)
        return rows

    def costs(self, case: Case) -> np.ndarray:
        return np.array([g.cost_per_m if g is not None and g.success else np.nan for g in self.gaits[case]])

    def step_lengths(self, case: Case) -> np.ndarray:
        return np.array([g.step_length if g is not None and g.success else np.nan for g in self.gaits[case]])


# --------------------------------------------------------------------------- steps and their log
@dataclass(frozen=True)
class Step:
    """One unit of a sweep's work: the pass ``kind`` (one of :data:`STEP_KINDS`) at one point.

    ``index`` is the position of ``speed`` (m/min) in the sweep's speeds.
    """

    kind: str
    case: Case
    index: int
    speed: float


@dataclass(frozen=True)
class StepState:
    """What a step leaves for the steps after it.

    ``gaits`` holds, for ``search`` and ``downward``, the kept gait and the impulse-branch gait
    followed from here (``None`` when off the branch; the same object as the kept gait when
    they coincide); for ``verify`` and ``seed``, the kept gait and the fine-mesh solve of its
    mesh check (``None`` when none ran). ``changed``: the cross-seeding replaced the gait.
    """

    gaits: tuple[GaitSolution | None, ...]
    solves: int
    changed: bool = False


class SearchLog:
    """The steps already done (``stored``, by :class:`Step`) and where new ones are reported.

    ``on_record(step, state)`` is called once per computed step, as soon as it is known (from a
    worker's step too, in the calling process).
    """

    def __init__(self, stored: Mapping[Step, StepState] | None = None,
                 on_record: Callable[[Step, StepState], None] | None = None):
        self.stored: dict[Step, StepState] = dict(stored or {})
        self.on_record = on_record

    def recall(self, step: Step) -> StepState | None:
        return self.stored.get(step)

    def record(self, step: Step, state: StepState) -> None:
        if self.on_record is not None:
            self.on_record(step, state)

    def restricted(self, cases: Sequence[Case]) -> dict[Step, StepState]:
        """The stored steps of ``cases`` (what a worker searching them needs)."""
        return {s: v for s, v in self.stored.items() if s.case in cases}


def step_count(n_speeds: int, n_cases: int, backward: bool) -> int:
    """How many :class:`Step` s a sweep has (the downward pass has none at the top speed)."""
    return n_cases * (3 * n_speeds + (n_speeds - 1 if backward else 0))


def progress_units(n_speeds: int, n_cases: int, backward: bool) -> int:
    """How many ticks a sweep reports: per case and speed the first pass, the downward pass
    (if any) and the verification with its mesh check."""
    return n_cases * n_speeds * (3 if backward else 2)


def _point_message(what: str, liftoff: bool, ankle: bool, speed: float, sol: GaitSolution | None) -> str:
    cost = f"{sol.cost_per_m:.1f}" if sol is not None and sol.success else "no gait"
    return f"{what} {case_label(liftoff, ankle)} at {speed:g} m/min: {cost}"


@dataclass(frozen=True)
class StoredStarts:
    """Solved gaits a sweep starts its points from instead of searching (the table shipped for
    the built-in five-link biped, :func:`.library.sweep_starts`).

    ``coarse[case]`` holds the sweep mesh's gaits, ``fine[case]`` the mesh check's, both
    :class:`~.library.StartTable` s with multipliers where known. A point whose speed is stored
    (within ``same_speed`` m/min: the command line rounds its speeds to 1e-3, the table to
    1e-2) starts primal-dual from its stored gait; another starts (primal) from the stored
    gaits at the nearest speeds below and above within ``radius`` m/min; a point with no start
    that converges is searched as without stored starts. A stored fine-mesh gait starts the
    mesh check only of a gait on its branch (the stored coarse cost within ``same_branch``,
    relative, of the gait's).
    """

    coarse: Mapping[Case, Any]
    fine: Mapping[Case, Any]
    radius: float = 4.0
    same_speed: float = 0.01
    same_branch: float = 1e-3

    def digest(self) -> str:
        """SHA-256 of every stored array (a result folder records which starts it used)."""
        import hashlib

        h = hashlib.sha256()
        for tables in (self.coarse, self.fine):
            for case in sorted(tables):
                h.update(repr(case).encode())
                for name, a in sorted(tables[case].arrays().items()):
                    h.update(name.encode())
                    h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class _Search:
    """Everything the passes share: the sweep's settings, the solver cache, the log, the ticks."""

    base: GaitProblem
    speeds: tuple[float, ...]
    nodes: tuple[int, int]
    mesh_tol: float | None
    backward: bool
    strategy: SearchStrategy
    cache: SolverCache
    log: SearchLog
    tick: Callable[[str], None]
    starts: StoredStarts | None = None

    def problem(self, case: Case, i: int) -> GaitProblem:
        return self.base.with_(speed=self.speeds[i], liftoff=case[0], ankle=case[1], step_length=None)

    def step(self, kind: str, case: Case, i: int, compute: Callable[[], StepState]) -> StepState:
        """The stored outcome of a step, or ``compute()`` it and record it."""
        step = Step(kind, case, i, self.speeds[i])
        state = self.log.recall(step)
        if state is None:
            state = compute()
            self.log.record(step, state)
        return state


def _ok(sol: GaitSolution | None) -> bool:
    return sol is not None and sol.success


# --------------------------------------------------------------------------- the passes
def _search_group(s: _Search, cases: Sequence[Case]) -> tuple[dict, int]:
    """Continuation search, verification and mesh check of a group of cases sharing the ankle
    setting (the unit of work of one process). Returns ``(gaits, solves)``."""
    gaits: dict = {}
    solves = 0
    for liftoff, ankle in cases:
        case = (liftoff, ankle)
        # gaits of the group's already-swept case at the same speed (no-liftoff -> liftoff)
        same_speed = [[gaits[c][i] for c in gaits if (c[0] <= liftoff and c[1] == ankle)]
                      for i in range(len(s.speeds))]
        best, n = _first_pass(s, case, same_speed)
        solves += n
        if s.backward:
            solves += _downward_pass(s, case, best)
        gaits[case] = best
    for case in cases:
        gaits[case], n = _verify_pass(s, case, gaits[case])
        solves += n
    return gaits, solves


def _first_pass(s: _Search, case: Case, same_speed: list) -> tuple[list, int]:
    """Outward from the speed nearest ``strategy.anchor_speed``, up to the top, then down to the
    bottom, each point from its neighbour (and the same-speed gaits). Returns ``(best, solves)``."""
    speeds = np.array(s.speeds)
    a = int(np.argmin(np.abs(speeds - s.strategy.anchor_speed)))
    order = list(range(a, len(speeds))) + list(range(a - 1, -1, -1))
    best: list = [None] * len(speeds)
    prev = chain = None     # chain: the impulse branch, followed even where it is not the best
    solves = 0
    for i in order:
        if i == a - 1:
            prev, chain = (best[a] if _ok(best[a]) else None), None
        state = s.step("search", case, i, functools.partial(_search_point, s, case, i, prev, chain, same_speed[i]))
        sol, chain = state.gaits
        solves += state.solves
        best[i] = sol
        prev = sol if _ok(sol) else prev
        s.tick(_point_message("searched", *case, s.speeds[i], sol))
    return best, solves


def _search_point(s: _Search, case: Case, i: int, prev, chain, same_speed: list) -> StepState:
    """The first pass at one point: neighbour starts, cold starts if none succeeded, and at the
    top speed of a liftoff case the starts that reach the impulse branch; with stored starts,
    those first (:class:`StoredStarts`), the search only where none converges."""
    pr = s.problem(case, i)
    if s.starts is not None:
        stored, n = _stored_start(s, case, pr)
        if _ok(stored):
            return StepState((stored, None), n)
    neigh = [n for n in [prev] + same_speed if _ok(n)]
    sol, chain, solves = _neighbour_starts(pr, neigh, chain, s.nodes, s.strategy, s.cache)
    if not _ok(sol):
        k = s.strategy.cold_starts_liftoff if pr.liftoff else s.strategy.cold_starts
        sol = better(sol, multistart(pr, s.nodes, max_starts=k, verify=False, cache=s.cache))
        solves += k
    if pr.liftoff and i == len(s.speeds) - 1:
        sol, n = _top_speed_starts(pr, sol, s.nodes, s.strategy, s.cache)
        solves += n
    return StepState((sol, chain), solves)


def _stored_start(s: _Search, case: Case, pr: GaitProblem):
    """The better solve from the stored starts of ``case`` at ``pr.speed`` (primal-dual) or
    the nearest speeds below and above (primal): ``(gait or None, solves)``."""
    assert s.starts is not None
    table = s.starts.coarse.get(case)
    nlp = nlp_for(pr, s.nodes, cache=s.cache)
    if table is None or table.w.shape[1] != nlp.tr.n_w:
        return None, 0
    j = table.index(pr.speed, s.starts.same_speed)
    if j is not None:
        duals = table.duals(j)
        if duals is not None and len(duals[0]) == nlp.tr.n_g:
            return nlp.solve(pr, w0=table.w[j], duals=duals, verify=False), 1
    best, n = None, 0
    for _, w in table.nearest(pr.speed, s.starts.radius):
        best = better(best, nlp.solve(pr, w0=w, verify=False))
        n += 1
    return best, n


def _stored_fine_start(s: _Search, case: Case, pr: GaitProblem, g: GaitSolution, nlp):
    """``(w, duals)`` of the stored fine-mesh gait that belongs to ``g`` (same speed, and the
    coarse cost stored there within ``same_branch`` of ``g``'s), or None."""
    if s.starts is None or case not in s.starts.fine or case not in s.starts.coarse:
        return None
    coarse, fine = s.starts.coarse[case], s.starts.fine[case]
    i, j = coarse.index(pr.speed, s.starts.same_speed), fine.index(pr.speed, s.starts.same_speed)
    if i is None or j is None or fine.w.shape[1] != nlp.tr.n_w:
        return None
    if abs(coarse.costs[i] - g.cost_per_m) > s.starts.same_branch * abs(g.cost_per_m):
        return None
    duals = fine.duals(j)
    if duals is None or len(duals[0]) != nlp.tr.n_g:
        return None
    return fine.w[j], duals


def _neighbour_starts(pr, neigh, chain, nodes, strategy, cache):
    """Primal-dual starts from the neighbours (they follow their branch: a primal restart here
    jumped to coarse-mesh-only long-step gaits, docs/walking.md, "Warm starts"), and for liftoff
    cases the impulse kick. Returns ``(best or None, new chain, solves)``."""
    if not neigh:
        return None, chain, 0
    sol = multistart(pr, nodes, neighbours=neigh, max_starts=len(neigh), verify=False, dual=True, cache=cache)
    if not pr.liftoff:
        return sol, chain, len(neigh)
    kick = _kick(pr, chain if chain is not None else neigh[0], nodes, strategy, cache)
    return better(sol, kick), (kick if strategy.on_impulse_branch(kick) else None), len(neigh) + 1


def _kick(pr, src, nodes, strategy, cache):
    """One primal solve from ``src`` with its liftoff impulse raised to ``strategy.kick_impulse``."""
    nlp = nlp_for(pr, nodes, cache=cache)
    if nlp.same_structure(src):
        w0 = src.w.copy()
        w0[1] = max(w0[1], strategy.kick_impulse / nlp.tr.p_scale[1])
        return nlp.solve(pr, w0=w0, verify=False)
    g, p = as_guess(src, nodes)
    return nlp.solve(pr, g, (p[0], max(p[1], strategy.kick_impulse)), verify=False)


def _top_speed_starts(pr, sol, nodes, strategy, cache):
    """At the top speed of a liftoff case, the two starts that reach the impulse branch.

    The impulse branch (long steps, strong push) is a separate local optimum that continuation
    from slow gaits never reaches: one long-step, strong-impulse start, and a continuation in
    speed from 12 m/min with the impulse free (the kicks reach the branch only from some
    neighbours). The downward pass then carries it as far as it is cheaper.
    Returns ``(best, solves)``.
    """
    sol = better(sol, impulse_branch_start(pr, nodes, cache))
    steps = max(1, int(np.ceil(abs(pr.speed - EASY_SPEED) / strategy.continuation_step)))
    sol = better(sol, continuation(pr, nodes, steps=steps, cache=cache))
    return sol, 1 + steps + 2


def _downward_pass(s: _Search, case: Case, best: list) -> int:
    """From the top speed down, each point restarted primal-dual from the point above (and, for
    liftoff cases, the impulse branch followed too); improves ``best`` in place. Returns solves."""
    prev = chain = None
    solves = 0
    for i in reversed(range(len(best))):
        if prev is not None:
            state = s.step("downward", case, i, functools.partial(_downward_point, s, case, i, best[i], prev, chain))
            best[i], chain = state.gaits
            solves += state.solves
        prev = best[i] if _ok(best[i]) else prev
        s.tick(_point_message("downward pass", *case, s.speeds[i], best[i]))
    return solves


def _downward_point(s: _Search, case: Case, i: int, kept, prev, chain) -> StepState:
    """The downward pass at one point: ``kept`` improved by the starts from ``prev`` (the point
    above) and ``chain`` (the impulse branch there, if another gait)."""
    pr = s.problem(case, i)
    neigh = [prev] + ([chain] if chain is not None and chain is not prev else [])
    sol = multistart(pr, s.nodes, neighbours=neigh, max_starts=len(neigh), verify=False, dual=True, cache=s.cache)
    kept = better(kept, sol)
    if pr.liftoff and chain is not None and chain is not prev:
        c = multistart(pr, s.nodes, neighbours=(chain,), max_starts=1, verify=False, dual=True, cache=s.cache)
        chain = c if s.strategy.on_impulse_branch(c) else None
    elif pr.liftoff:
        chain = sol if s.strategy.on_impulse_branch(sol) else None
    return StepState((kept, chain), len(neigh))


def _verify_pass(s: _Search, case: Case, best: list) -> tuple[list, int]:
    """Re-simulate and mesh-check the kept gaits of one case. Returns ``(gaits, solves)``."""
    best = list(best)
    solves = 0
    last = None     # the previous point's fine-mesh solve: the mesh check's dual start
    for i in range(len(best)):
        state = s.step("verify", case, i, functools.partial(_verify_point, s, case, i, best[i], last))
        best[i], fine = state.gaits
        solves += state.solves
        if fine is not None:
            last = fine if fine.success else None
        g = best[i]
        mesh = "" if g is None or g.mesh_converged is None else (
            f", mesh {'converged' if g.mesh_converged else 'NOT converged'}")
        s.tick(_point_message("verified (before cross-seeding)", *case, s.speeds[i], g) + mesh)
    return best, solves


def _verify_point(s: _Search, case: Case, i: int, g, last) -> StepState:
    if not _ok(g):
        return StepState((g, None), 0)
    g, fine, solves = _verified(s, case, i, g, last)
    return StepState((g, fine), solves)


def _verified(s: _Search, case: Case, i: int, g: GaitSolution, last):
    """``g`` re-simulated and mesh-checked: ``(gait, fine-mesh solve or None, solves)``."""
    pr = s.problem(case, i)
    g = nlp_for(pr, s.nodes, cache=s.cache).verify(g)
    if s.mesh_tol is None or not g.success:
        return g, None, 0
    fine = finer(s.nodes, s.strategy.mesh_factor)
    nlp = nlp_for(pr, fine, cache=s.cache)
    stored = _stored_fine_start(s, case, pr, g, nlp)
    if stored is not None:
        h = nlp.solve(pr, w0=stored[0], duals=stored[1], verify=False)
    else:
        guess, p = as_guess(g, fine)
        # the interpolated gait is a good primal start; the previous speed's fine-mesh
        # multipliers, when on the same branch, a good dual one (11 instead of 17 iterations)
        duals = last if last is not None and abs(last.impulse - g.impulse) < s.strategy.same_branch_impulse else None
        h = nlp.solve(pr, guess, p, verify=False, warm=duals)
    conv = bool(h.success and abs(h.cost_per_m - g.cost_per_m) < s.mesh_tol * abs(h.cost_per_m))
    hist = ((*s.nodes, g.cost_per_m),) + (((*fine, h.cost_per_m),) if h.success else ())
    return dataclasses.replace(g, mesh_converged=conv, mesh_history=hist), h, 1


def seeds(source_case, source: GaitSolution | None, case, mine: GaitSolution | None) -> bool:
    """Whether the ``source`` gait of ``source_case`` should restart ``case`` (kept: ``mine``).

    Cases are ``(liftoff, ankle)``. Yes when ``source_case``'s problem is a restriction of
    ``case``'s (its gait is feasible for ``case``) and ``source`` is cheaper than ``mine``: the
    relaxed problem can never be dearer at its optimum. Yes, too, when ``source`` is on the
    impulse branch and ``mine`` is not (another branch, worth one try). Never from a liftoff
    case into an impulse-free one.
    """
    if source_case == case or source is None or not source.success or (source_case[0] and not case[0]):
        return False
    if mine is None or not mine.success:
        return True
    other_branch = source.impulse > IMPULSE_BRANCH >= mine.impulse
    restriction = source_case[1] <= case[1]
    return other_branch or (restriction and source.cost_per_m < mine.cost_per_m)


def _seed_group(s: _Search, targets: Sequence[Case], snapshot: dict) -> tuple[dict, int]:
    """Restart each case of ``targets`` from the other cases' gaits of ``snapshot`` at the same
    speed where :func:`seeds` says so; verify and mesh-check what changed.

    Ankle gaits seed the cases without ankles only from the impulse branch (ankle torques
    dropped): this is how that branch reaches a case whose own continuation stayed off it.
    Only ``snapshot`` (the search results of every case) is read, so the result does not depend
    on which process seeds which group. Returns ``(gaits of targets, solves)``.
    """
    out, solves = {}, 0
    for c in targets:
        best = list(snapshot[c])
        last = None     # the previous changed point's fine-mesh solve
        for i in range(len(best)):
            state = s.step("seed", c, i, functools.partial(_seed_point, s, c, i, snapshot, last))
            best[i], fine = state.gaits
            solves += state.solves
            if state.changed and fine is not None:
                last = fine if fine.success else None
        out[c] = best
    return out, solves


def _seed_point(s: _Search, c: Case, i: int, snapshot: dict, last) -> StepState:
    """Cross-seeding at one point, then the verification and mesh check if the gait changed."""
    original = mine = snapshot[c][i]
    solves = 0
    for other in snapshot:
        g = snapshot[other][i]
        if not seeds(other, g, c, mine):
            continue
        pr = s.problem(c, i)
        nlp = nlp_for(pr, s.nodes, cache=s.cache)
        if nlp.same_structure(g):
            sol = nlp.solve(pr, w0=g.w, verify=False)
        else:
            guess, p = as_guess(g, s.nodes)
            sol = nlp.solve(pr, guess, p, verify=False)
        solves += 1
        mine = better(mine, sol)
    if mine is original:
        return StepState((mine, None), solves)
    mine, fine, n = _verified(s, c, i, mine, last)
    return StepState((mine, fine), solves + n, changed=True)


# --------------------------------------------------------------------------- running a sweep
@dataclass(frozen=True)
class _Job:
    """A case group's share of a sweep, as sent to a worker process (picklable)."""

    base: GaitProblem
    speeds: tuple[float, ...]
    group: tuple[Case, ...]
    nodes: tuple[int, int]
    backward: bool
    mesh_tol: float | None
    strategy: SearchStrategy
    stored: dict
    starts: StoredStarts | None = None

    def search(self, cache: SolverCache, log: SearchLog, tick: Callable[[str], None]) -> _Search:
        return _Search(self.base, self.speeds, self.nodes, self.mesh_tol, self.backward, self.strategy, cache, log,
                       tick, self.starts)


def _group_worker(job: _Job, up, down) -> None:
    """One process's share of a parallel sweep: search its case group, hand the result to the
    parent, receive every group's results, cross-seed its own cases, hand those back. Ticks
    and step outcomes go up the same queue, in order, as they happen; its feeder thread sends
    them, so the search never waits for the parent to read (a parent busy in IPOPT holds the
    interpreter lock its reader thread needs)."""
    _exit_with_parent()
    try:
        single_threaded_blas()   # before this process loads IPOPT
        log = SearchLog(job.stored, lambda step, state: up.put(("step", step, state)))
        s = job.search(SolverCache(memo=True), log, lambda message: up.put(("tick", message)))
        up.put(("ok", _search_group(s, job.group)))
        snapshot = down.recv()
        up.put(("ok", _seed_group(s, job.group, snapshot)))
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent stops too
        up.put(("interrupted", None))
    except BaseException as exc:  # the parent re-raises it; a dead pipe would only hang it
        import traceback

        up.put(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
    finally:
        up.put(("end", None))
        down.close()


def _exit_with_parent() -> None:
    """Exit when the parent dies (a SIGKILL cannot stop its workers): a queue's ``put`` never
    fails, so without this the worker would search on for nobody."""
    import os

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(3)

    threading.Thread(target=watch, name="gaitforge-parent-watch", daemon=True).start()


class _Worker:
    """A spawned process searching one case group, and the thread here that reads its queue.

    The reader hands ticks to ``tick`` and step outcomes to ``log.record`` at once (so that a
    result folder fills while the worker runs) and queues the group's results for
    :meth:`receive`, preserving the worker's order.
    """

    def __init__(self, ctx, job: _Job, name: str, log: SearchLog, tick: Callable[[str], None]):
        self.up = ctx.Queue()
        down_read, self.down = ctx.Pipe(duplex=False)
        self.proc = ctx.Process(target=_group_worker, args=(job, self.up, down_read), name=name, daemon=True)
        self.proc.start()
        down_read.close()
        self.results: queue.Queue = queue.Queue()
        self.reader = threading.Thread(target=self._read, args=(log, tick), daemon=True)
        self.reader.start()

    def _next(self):
        """The worker's next message; an error once it is gone without saying so."""
        while True:
            try:
                return self.up.get(timeout=0.5)
            except queue.Empty:
                if not self.proc.is_alive():
                    try:    # what its feeder flushed just before the exit
                        return self.up.get(timeout=0.5)
                    except queue.Empty:
                        return ("gone", f"sweep worker {self.proc.name} exited")
            except (EOFError, OSError):
                return ("gone", f"sweep worker {self.proc.name} exited")

    def _read(self, log: SearchLog, tick: Callable[[str], None]) -> None:
        while True:
            message = self._next()
            if message[0] == "end":
                return
            if message[0] == "tick":
                tick(message[1])
            elif message[0] == "step":
                log.record(message[1], message[2])
            else:
                self.results.put(message)
                if message[0] == "gone":
                    return

    def receive(self):
        tag, payload = self.results.get()
        if tag == "interrupted":
            raise KeyboardInterrupt
        if tag != "ok":
            raise RuntimeError(f"sweep worker {self.proc.name} failed: {payload}")
        return payload

    def stop(self) -> None:
        """Terminate the process if still running; wait for it and for the reader (which may be
        writing a step's file: it finishes that file first)."""
        if self.proc.is_alive():
            self.proc.terminate()
        self.proc.join(timeout=5.0)
        self.reader.join(timeout=5.0)
        self.down.close()
        self.up.close()


def _run_parallel(jobs: list[_Job], log: SearchLog, tick: Callable[[str], None], cache: SolverCache):
    """Run the last job here and every other one in its own process (spawned: CasADi and IPOPT
    are not fork-safe) through :func:`_group_worker`. The last group (ankle torques) is the
    heavier one and this process saves the start-up of a new one, which balances the two.
    Returns ``(search results, cross-seed results)`` in job order."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    workers: list[_Worker] = []
    try:
        for k, job in enumerate(jobs[:-1]):
            workers.append(_Worker(ctx, job, f"sweep-group-{k}", log, tick))
        s = jobs[-1].search(cache, log, tick)
        mine = _search_group(s, jobs[-1].group)
        searched = [w.receive() for w in workers] + [mine]
        snapshot = _merge(searched)
        for w in workers:
            w.down.send(snapshot)
        mine = _seed_group(s, jobs[-1].group, snapshot)
        seeded = [w.receive() for w in workers] + [mine]
        return searched, seeded
    finally:
        # after an interrupt or an error: no worker outlives the sweep
        for w in workers:
            w.stop()


def _merge(results: Sequence[tuple[dict, int]]) -> dict:
    merged: dict = {}
    for gaits, _ in results:
        merged.update(gaits)
    return merged


def _counter(progress: Callable[[int, int, str], None], total: int) -> Callable[[str], None]:
    """``tick(message)`` -> ``progress(done, total, message)``, safe to call from two threads."""
    lock = threading.Lock()
    done = [0]

    def tick(message: str) -> None:
        with lock:
            done[0] = min(done[0] + 1, total)
            progress(done[0], total, message)

    return tick


def _locked(log: SearchLog) -> SearchLog:
    """``log`` with its records serialised (a worker's reader thread records too)."""
    lock = threading.Lock()
    on_record = log.on_record

    def record(step: Step, state: StepState) -> None:
        with lock:
            if on_record is not None:
                on_record(step, state)

    return SearchLog(log.stored, record)


def sweep(base: GaitProblem, speeds: Sequence[float] = DEFAULT_SPEEDS, cases: Sequence[Case] = CASES,
          nodes: Sequence[int] | None = None, mesh_tol: float | None = 0.01,
          progress: Callable[[int, int, str], None] | None = None, backward: bool = True, workers: int = 1,
          strategy: SearchStrategy = DEFAULT_STRATEGY, log: SearchLog | None = None,
          starts: StoredStarts | None = None) -> SweepResult:
    """Sweep ``speeds`` (m/min) for ``cases`` = (liftoff, ankle) pairs with free step length.

    ``backward=False`` skips the downward pass (quicker, may keep a worse local optimum);
    ``strategy`` holds the search's knobs (:class:`SearchStrategy`).
    ``workers=2`` runs the no-ankle and ankle case groups in two processes; the result is the
    same as with one (each group is searched the same way; the cross-seeding reads only the
    search results of both, exchanged between the processes).
    ``log`` (:class:`SearchLog`) receives every step's outcome and supplies stored ones, which
    are used instead of recomputed: the result is the same as without them.
    ``progress(done, total, message)`` is called once per point and pass (:func:`progress_units`).
    ``starts`` (:class:`StoredStarts`) start each point from stored gaits instead of the search
    (which then runs only where none converges); a caller using them normally passes
    ``backward=False``, the stored gaits being the optima of a sweep that ran the downward pass.
    """
    t0 = time.perf_counter()
    nodes_ = tuple(nodes or base.nodes)
    speeds_ = tuple(float(v) for v in speeds)
    log = _locked(log or SearchLog())
    groups = [g for g in (tuple(c for c in cases if c[1] == ankle) for ankle in (False, True)) if g]
    jobs = [_Job(base, speeds_, g, (int(nodes_[0]), int(nodes_[1])), backward, mesh_tol, strategy,
                 log.restricted(g), starts) for g in groups]
    units = progress_units(len(speeds_), len(cases), backward)
    tick = _counter(progress, units) if progress else (lambda message: None)
    cache = SolverCache(memo=True)     # this sweep's transcriptions and solves, dropped with it
    if workers > 1 and len(groups) > 1:
        searched, seeded = _run_parallel(jobs, log, tick, cache)
    else:
        s = jobs[0].search(cache, log, tick)
        searched = [_search_group(s, job.group) for job in jobs]
        snapshot = _merge(searched)
        seeded = [_seed_group(s, job.group, snapshot) for job in jobs]
    gaits = _merge(searched + seeded)
    solves = sum(n for _, n in searched + seeded)
    ordered = {c: gaits[c] for c in cases}
    if progress is not None:
        kept = [g for c in cases for g in ordered[c]]
        ok = sum(1 for g in kept if _ok(g))
        conv = sum(1 for g in kept if _ok(g) and g.mesh_converged)
        progress(units, units, f"sweep done: {ok}/{len(kept)} gaits after cross-seeding, {conv} mesh-converged")
    return SweepResult(speeds_, tuple(cases), ordered, time.perf_counter() - t0, solves)
