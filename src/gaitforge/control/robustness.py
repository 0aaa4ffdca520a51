"""Robustness margins of a closed-loop gait, each found by bisection on a pass/fail test.

* push: the largest horizontal impulse on the torso's centre of mass (N·s, forward; and
  backward) at a given step and phase of single support after which the biped still completes
  ``recover`` steps; the same in the middle of that step's double support (both feet held);
* ground step: the largest step down and step up of the ground (m), its edge a fraction
  ``edge`` of the planned step length ahead of the stance foot of a given step (its front
  point, for a foot with heel and toe), walked over with ``recover`` steps after it;
* mass error: the largest uniform scaling error of every link's mass and inertia (heavier and
  lighter) that the controller, still using the nominal model, walks ``recover`` steps with.

The tests run on a :class:`Walker`: the five-link controller (:class:`ClosedLoopWalker`) or the
per-phase law of a gait with any contact sequence (:class:`.sequence_trial.SequenceWalker`).

:func:`walker_margins` finds them in this process; :func:`parallel_margins` finds the same
margins of several gaits in worker processes, each margin's bisection a job of its own.

Bisection assumes the pass/fail boundary is a single threshold (the pass set an interval
containing zero); the reported margin is the largest value *tested* that passed, so it is a
lower bound within ``tol`` of the threshold (or, with a probe budget, within the last bracket).
"""

from __future__ import annotations

import inspect
import os
import queue
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping, Protocol

import numpy as np

from .. import multibody as mb
from ..hybrid.simulate import Ground
from ..memo import Memo
from .execution import ExecutionOptions, ExecutionResult, Push, execute
from .loop import ClosedLoop, scaled_masses

CAPS = dict(push=40.0, height=0.08, mass=0.2)
"""The largest value :func:`margins` tests (its first probe doubled ``grow - 1`` times): a margin
equal to its cap means at least that much."""


def bisect(passes, hi: float, tol: float, lo: float = 0.0, grow: int = 4, probes: int | None = None,
           check_lo: bool = True) -> float:
    """Largest x in [lo, ...] with ``passes(x)`` by bisection; ``hi`` is doubled up to ``grow``
    times while it still passes. Returns NaN if ``passes(lo)`` fails (not asked when
    ``check_lo`` is False: the caller knows it passes). ``probes``: at most this many calls of
    ``passes`` after ``lo``'s (a coarse bisection; None: until the bracket is within ``tol``)."""
    if check_lo and not passes(lo):
        return float("nan")
    budget = [np.inf if probes is None else probes]

    def probe(x):
        budget[0] -= 1
        return passes(x)

    for _ in range(grow):
        if budget[0] <= 0 or not probe(hi):
            break
        lo, hi = hi, 2 * hi
    else:
        return lo
    while hi - lo > tol and budget[0] > 0:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if probe(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class Margins:
    push_forward: float
    push_backward: float
    push_double_forward: float
    push_double_backward: float
    step_down: float
    step_up: float
    mass_heavier: float
    mass_lighter: float
    settings: dict

    def as_dict(self) -> dict:
        return asdict(self)


class Walker(Protocol):
    """What the margins need of a closed-loop gait: walk N steps from its start, perturbed."""

    @property
    def step_length(self) -> float: ...

    @property
    def has_double_support(self) -> bool: ...

    def walk(self, steps: int, push: Push | None = None, ground: Ground = Ground(),
             mass_scale: float = 1.0) -> ExecutionResult: ...

    def front_at(self, step: int) -> float | None:
        """x of the stance foot's front point at the start of step ``step`` (0-based) on flat
        ground, None if the biped falls before."""
        ...


@dataclass(frozen=True)
class ClosedLoopWalker:
    """The five-link controller ``loop`` from ``(q0, v0)``; a mass error rebuilds the loop on
    the scaled plant (sharing ``loop.memo``, so the laws are built once)."""

    loop: ClosedLoop
    q0: np.ndarray
    v0: np.ndarray
    options: ExecutionOptions = ExecutionOptions()

    @property
    def step_length(self) -> float:
        return float(self.loop.design.planned.get("step_length", 0.1))

    @property
    def has_double_support(self) -> bool:
        return bool(self.loop.has_double_support)

    def walk(self, steps, push=None, ground=Ground(), mass_scale=1.0) -> ExecutionResult:
        loop = self.loop
        if mass_scale != 1.0:
            loop = ClosedLoop(loop.design, loop.model, scaled_masses(loop.model, mass_scale), loop.friction_margin,
                              memo=loop.memo)
        return execute(loop, self.q0, self.v0, steps=steps, ground=ground, push=push, options=self.options,
                       record=False)

    def front_at(self, step: int) -> float | None:
        if step == 0:
            return float(np.asarray(mb.contact_points(self.loop.plant, self.q0), float)[0][0])
        flat = self.walk(step)
        return None if flat.fell or flat.final_anchor is None else float(flat.final_anchor[0])


def survives_push(walker: Walker, impulse, step=2, phase=0.5, recover=10, support="single") -> bool:
    """Whether ``walker`` completes ``recover`` steps after a push of ``impulse`` (N·s) in
    ``step`` (:class:`.execution.Push`)."""
    return not walker.walk(step + 1 + recover, push=Push(impulse, step, phase, support)).fell


def survives_ground_step(walker: Walker, height, step=2, edge=0.25, recover=10) -> bool:
    """Walk ``step`` steps, then the ground changes by ``height`` at ``edge`` x the planned step
    length ahead of that step's stance foot (found by a first flat run)."""
    ground = ground_with_step(walker, height, step, edge)
    return ground is not None and not walker.walk(step + 1 + recover, ground=ground).fell


def ground_with_step(walker: Walker, height: float, step: int, edge: float = 0.25) -> Ground | None:
    """The ground that changes by ``height`` (m) at ``edge`` x the planned step length ahead of
    the stance foot's front point at the start of step ``step`` (0-based; where a flat run of
    ``step`` steps leaves it), or None if that flat run falls."""
    x0 = walker.front_at(step)
    return None if x0 is None else Ground(steps=((x0 + edge * walker.step_length, height),))


def survives_mass_error(walker: Walker, fraction, recover=10) -> bool:
    """Whether ``walker`` walks ``recover`` steps on a plant with every mass scaled by 1 + fraction."""
    return not walker.walk(recover, mass_scale=1.0 + fraction).fell


def push_survived(
    loop, q0, v0, impulse, step=2, phase=0.5, recover=10, options=ExecutionOptions(), support="single"
) -> bool:
    return survives_push(ClosedLoopWalker(loop, q0, v0, options), impulse, step, phase, recover, support)


def ground_step_survived(loop, q0, v0, height, step=2, edge=0.25, recover=10, options=ExecutionOptions()) -> bool:
    return survives_ground_step(ClosedLoopWalker(loop, q0, v0, options), height, step, edge, recover)


def mass_error_survived(loop, q0, v0, fraction, recover=10, options=ExecutionOptions()) -> bool:
    return survives_mass_error(ClosedLoopWalker(loop, q0, v0, options), fraction, recover)


MARGIN_PROBES = {
    "push_forward": ("push", 1.0, "single"),
    "push_backward": ("push", -1.0, "single"),
    "push_double_forward": ("push", 1.0, "double"),
    "push_double_backward": ("push", -1.0, "double"),
    "step_down": ("ground", -1.0, ""),
    "step_up": ("ground", 1.0, ""),
    "mass_heavier": ("mass", 1.0, ""),
    "mass_lighter": ("mass", -1.0, ""),
}
"""Each margin of :class:`Margins`: the perturbation it bisects, its sign, and where a push lands."""


def falls_unperturbed(walker: Walker, step=2, recover=10) -> bool:
    """Whether ``walker`` falls within the run every margin's probes extend (all margins share it)."""
    return walker.walk(step + 1 + max(recover, 1)).fell


def walker_margin(
    walker: Walker, key: str, *, step=2, phase=0.5, edge=0.25, recover=10, tol_push=0.5, tol_height=0.002,
    tol_mass=0.01, probes: int | None = None,
) -> float:
    """The margin ``key`` (a field of :class:`Margins`, :data:`MARGIN_PROBES`) of ``walker``,
    whose unperturbed run (:func:`falls_unperturbed`) the caller knows to pass: the bisection of
    :func:`walker_margins`, one margin alone (so that margins can be found in parallel)."""
    kind, sign, support = MARGIN_PROBES[key]
    if support == "double" and not walker.has_double_support:
        return float("nan")
    if kind == "push":
        return bisect(lambda x: survives_push(walker, sign * x, step, phase, recover, support), 5.0, tol_push,
                      probes=probes, check_lo=False)
    if kind == "ground":
        return bisect(lambda x: survives_ground_step(walker, sign * x, step, edge, recover), 0.01, tol_height,
                      probes=probes, check_lo=False)
    found = bisect(lambda x: survives_mass_error(walker, sign * x, recover), 0.05, tol_mass, grow=3,
                   probes=probes, check_lo=False)
    return min(found, 0.9) if sign < 0 else found  # a plant 90 % lighter is no biped


def _settings(step=2, phase=0.5, edge=0.25, recover=10, probes=None, **_tolerances) -> dict:
    """The settings a :class:`Margins` records."""
    settings = dict(step=step, phase=phase, edge=edge, recover=recover, caps=CAPS)
    if probes is not None:
        settings["probes"] = probes
    return settings


def walker_margins(
    walker: Walker, *, step=2, phase=0.5, edge=0.25, recover=10, tol_push=0.5, tol_height=0.002, tol_mass=0.01,
    probes: int | None = None,
) -> Margins:
    """All margins of ``walker`` (bisection tolerances: push N·s, height m, mass fraction;
    ``probes``: at most this many runs per margin after the unperturbed one, which all margins
    share). A walker that falls unperturbed has no margins (NaN). :func:`parallel_margins`
    finds the same in worker processes."""
    settings = _settings(step=step, phase=phase, edge=edge, recover=recover, probes=probes)
    if falls_unperturbed(walker, step, recover):
        return Margins(**dict.fromkeys(MARGIN_PROBES, float("nan")), settings=settings)
    found = {key: walker_margin(walker, key, step=step, phase=phase, edge=edge, recover=recover, tol_push=tol_push,
                                tol_height=tol_height, tol_mass=tol_mass, probes=probes) for key in MARGIN_PROBES}
    return Margins(**found, settings=settings)


def margins(
    loop: ClosedLoop,
    q0,
    v0,
    *,
    step=2,
    phase=0.5,
    edge=0.25,
    recover=10,
    tol_push=0.5,
    tol_height=0.002,
    tol_mass=0.01,
    options=ExecutionOptions(),
) -> Margins:
    """All margins of the five-link controller (:func:`walker_margins`). The mass-error probes
    rebuild the loop on each scaled plant: they share one store of built functions
    (``loop.memo``, or a new one), so the controller's laws are built once."""
    if loop.memo is None:
        loop = ClosedLoop(loop.design, loop.model, loop.plant, loop.friction_margin, memo=Memo())
    return walker_margins(ClosedLoopWalker(loop, q0, v0, options), step=step, phase=phase, edge=edge,
                          recover=recover, tol_push=tol_push, tol_height=tol_height, tol_mass=tol_mass)


UNPERTURBED = "unperturbed"
"""The job of :func:`parallel_margins` that walks a gait unperturbed (:func:`falls_unperturbed`)."""


def parallel_margins(
    walkers: Mapping[str, Callable[[], Walker]], *, workers: int = 2,
    progress: Callable[[int, int, str], None] | None = None, **settings,
) -> dict[str, Margins]:
    """:func:`walker_margins` of several gaits in ``workers`` worker processes: label -> Margins.

    ``walkers`` maps a label to a picklable function of no arguments that builds that gait's
    walker (a module-level function, or a :func:`functools.partial` of one). A gait's
    unperturbed run is one job; when it passes, each of its margins (:func:`walker_margin`) is
    another. The processes take the jobs from one queue, building each walker they need once,
    so both stay busy until the last margin; ``progress(done, total, label)`` follows each job.
    The bisections are those of :func:`walker_margins`, independent of each other: the margins
    are the ones it finds in this process. ``settings``: its keywords.

    Ctrl-C (or an error) here terminates the workers at once. A worker ignores SIGINT (the
    terminal sends it to the whole process group: this process decides), is started with one
    BLAS thread (no oversubscribed cores) and exits when this process dies.
    """
    import multiprocessing as mp

    unknown = sorted(set(settings) - set(inspect.signature(walker_margin).parameters) - {"walker", "key"})
    if unknown:
        raise TypeError(f"parallel_margins got unknown setting(s): {', '.join(unknown)}")
    ctx = mp.get_context("spawn")    # CasADi is not fork-safe
    todo, done = ctx.Queue(), ctx.Queue()
    n = max(1, min(int(workers), len(walkers) * len(MARGIN_PROBES)))
    procs = [ctx.Process(target=_margin_worker, args=(dict(walkers), settings, todo, done, os.getpid()),
                         name=f"margins-{k}", daemon=True) for k in range(n)]
    for label in walkers:
        todo.put((label, UNPERTURBED))
    try:
        with one_blas_thread():
            for p in procs:
                p.start()
        return _collect_margins(list(walkers), settings, todo, done, procs, progress)
    finally:
        for p in procs:    # after an interrupt or an error no worker runs on
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5.0)
        todo.close()
        done.close()


def _collect_margins(labels, settings, todo, done, procs, progress) -> dict[str, Margins]:
    """Receive the jobs' results; queue a gait's margins once its unperturbed run passed, and
    the workers' stop signals once every job is queued."""
    found: dict[tuple[str, str], Any] = {}
    total, queued = len(labels) * (1 + len(MARGIN_PROBES)), len(labels)
    fell = set()
    while len(found) < queued:
        label, key, value = _next_result(done, procs)
        found[label, key] = value
        if key == UNPERTURBED:
            if value:
                fell.add(label)
                total -= len(MARGIN_PROBES)
            else:
                for k in MARGIN_PROBES:
                    todo.put((label, k))
                queued += len(MARGIN_PROBES)
            if all((lb, UNPERTURBED) in found for lb in labels):
                for _ in procs:
                    todo.put(None)
        if progress is not None:
            progress(len(found), total, f"{label}: {key.replace('_', ' ')}")
    s = _settings(**settings)
    nan = float("nan")
    return {lb: Margins(**{k: nan if lb in fell else found[lb, k] for k in MARGIN_PROBES}, settings=s)
            for lb in labels}


def _next_result(done, procs) -> tuple[str, str, object]:
    """The next ``(label, key, value)`` a worker sent; an error when one failed or died."""
    while True:
        try:
            label, key, value, error = done.get(timeout=0.5)
        except queue.Empty:
            dead = [p for p in procs if p.exitcode not in (None, 0)]
            if dead or not any(p.is_alive() for p in procs):
                code = dead[0].exitcode if dead else 0
                raise RuntimeError(f"a margin worker exited (code {code}) before its margins were found") from None
            continue
        if error is not None:
            raise RuntimeError(f"margin '{key}' of {label} failed in a worker process: {error}")
        return label, key, value


def _margin_worker(walkers, settings, todo, done, parent: int) -> None:
    """One worker process of :func:`parallel_margins`: jobs from ``todo`` until a None."""
    import signal

    from ..worker_lifetime import watch_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent)
    built: dict[str, Walker] = {}
    while (job := todo.get()) is not None:
        label, key = job
        try:
            if label not in built:
                built[label] = walkers[label]()
            walker = built[label]
            if key == UNPERTURBED:
                value: object = falls_unperturbed(walker, settings.get("step", 2), settings.get("recover", 10))
            else:
                value = walker_margin(walker, key, **settings)
            done.put((label, key, value, None))
        except Exception as exc:  # noqa: BLE001 - the parent raises it with the job's name
            done.put((label, key, None, f"{type(exc).__name__}: {exc}"))


@contextmanager
def one_blas_thread():
    """Within this context, the processes started inherit one BLAS/OpenMP thread (unless the
    user chose a number): two workers on two cores, not two times the BLAS pool. A context, not
    a setting of this process: its own BLAS is loaded already."""
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    unset = [n for n in names if n not in os.environ]
    os.environ.update(dict.fromkeys(unset, "1"))
    try:
        yield
    finally:
        for n in unset:
            os.environ.pop(n, None)
