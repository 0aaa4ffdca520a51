"""The four-case speed sweep of Hardt et al. (section 6) as a study over speed x case.

``gaitforge sweep --speeds A:B:N --out DIR`` stores the speed sweep in the folder layout of the
``--vary`` sweeps (:mod:`.store`: ``sweep.json`` manifest, ``points/<key>.json`` per point,
the folder lock, atomic writes, the refusal of a folder that holds another sweep). Its grid is
speed x case (``case`` indexes the selected cases, named in the manifest).

A speed-sweep point is not independent of the others: each speed is started from its
neighbours, the liftoff cases from the no-liftoff gait at the same speed, and every case is
cross-seeded from the others (:class:`gaitforge.walking.sweep.SearchStrategy`). So besides the
final record of each point, the folder keeps the outcome of every step of the search
(:class:`gaitforge.walking.sweep.Step`: one pass at one point), each written atomically as
soon as it is known::

    OUT/steps/<kind>/<key>.npz      kind: search, downward, verify, seed

A rerun hands the stored steps back to the search, which uses them instead of recomputing and
continues at the first missing step; since each step is deterministic given the ones before
it, the result is the uninterrupted one, bit for bit. A point's record in ``points/`` is
written by its ``seed`` step, the last one that can change it.

A step file holds the gaits of its :class:`~gaitforge.walking.sweep.StepState` (every field of
:class:`~gaitforge.walking.gait.GaitSolution`, arrays exactly, scalars as JSON; the problem as
the speed, liftoff, ankle and step length it changes in the sweep's base problem) and no time
stamp. It is read with ``allow_pickle=False``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import InputError
from ..io import clean_partial, save_npz
from .grid import Axis, Grid, Point
from .store import PointResult, SweepStore, canonical_json, lock_folder

FUNCTION = "gaitforge.walking.sweep:sweep"
"""The evaluated function as the manifest names it."""

STEPS = "steps"
"""The folder of the step files, beside ``points/``."""

RESULT_KEYS = ("status", "cost_per_m", "step_length", "step_time", "impulse", "iterations", "max_violation",
               "contact_drift", "resim_error", "mesh_converged", "mesh_history", "nodes")
"""What a point's record keeps of the gait's summary: no run time, so that an interrupted and
resumed sweep stores the same bytes as an uninterrupted one."""

StepProgress = Callable[[int, int, str, str], None]
"""``progress(done, total, key, state)`` after each step is stored (:func:`.progress.print_progress`)."""


@dataclass(frozen=True)
class SpeedStudySummary:
    """What :func:`run_speed_study` did: ``skipped`` steps were stored by an earlier run,
    ``computed`` ones by this one; ``records`` are the points in grid order; ``result`` the sweep."""

    out: Path
    total: int
    skipped: int
    computed: int
    records: tuple[PointResult, ...]
    result: Any

    @property
    def failed(self) -> int:
        return sum(1 for r in self.records if r.status != "ok")


def speed_grid(speeds: Sequence[float], n_cases: int) -> Grid:
    """The grid speed x case of evenly spaced ``speeds`` (m/min) and ``n_cases`` cases.

    >>> speed_grid((6.0, 33.0, 60.0), 4).describe()
    'speed=6:60:3 x case=0:3:4 (12 points)'
    """
    speeds = tuple(float(v) for v in speeds)
    axis = Axis("speed", speeds[0], speeds[-1], len(speeds))
    if len(speeds) > 1 and any(abs(a - b) > 1e-9 * max(1.0, abs(b)) for a, b in zip(axis.values, speeds)):
        raise InputError("--out needs evenly spaced speeds: give --speeds START:STOP:COUNT")
    return Grid((axis, Axis("case", 0.0, float(n_cases - 1), n_cases)))


def _point(speeds: Sequence[float], n_cases: int, index: int, case_index: int) -> Point:
    """The point of speed ``index`` and case ``case_index`` (grid order: speed varies slowest)."""
    return Point(index * n_cases + case_index, (("speed", float(speeds[index])), ("case", float(case_index))))


def run_speed_study(base, speeds: Sequence[float], cases: Sequence[tuple[bool, bool]],
                    out: str | os.PathLike | None, meta: dict, *, workers: int = 1, mesh_tol: float | None = 0.01,
                    backward: bool = True, strategy=None, progress: StepProgress | None = None,
                    starts=None) -> SpeedStudySummary:
    """Run (or resume) :func:`~gaitforge.walking.sweep.sweep` of ``base`` over ``speeds`` and
    ``cases``, into the result folder ``out`` (``None``: in memory only, any speeds).

    ``meta`` (JSON-able: bounds, mesh, formulation, model) is part of the manifest with the
    cases, the search strategy, ``mesh_tol``, ``backward`` and the fingerprint of gaitforge's
    source (:func:`~gaitforge.walking.library.code_fingerprint`), so a folder of another sweep,
    or of this sweep computed by another version of the code (whose stored steps could be
    stale), is refused with one line (:class:`InputError`). ``progress(done, total, key, state)`` after each
    step; the steps an earlier run stored count as done and are not reported. ``starts``
    (:class:`~gaitforge.walking.sweep.StoredStarts`) are passed to the sweep; the manifest
    records their digest.
    """
    from ..walking.sweep import DEFAULT_STRATEGY, step_count

    strategy = strategy or DEFAULT_STRATEGY
    cases = tuple((bool(c[0]), bool(c[1])) for c in cases)
    total = step_count(len(speeds), len(cases), backward)
    run = functools.partial(_run, base, cases, workers=workers, mesh_tol=mesh_tol, backward=backward,
                            strategy=strategy, progress=progress, total=total, starts=starts)
    if out is None:
        speeds = tuple(float(v) for v in speeds)
        return run(speeds, None, {}, Path())
    from ..walking.library import code_fingerprint

    grid = speed_grid(speeds, len(cases))
    meta = {**meta, "cases": [list(c) for c in cases], "strategy": dataclasses.asdict(strategy),
            "mesh_tol": mesh_tol, "backward": backward, "code": code_fingerprint(),
            "starts": None if starts is None else starts.digest()}
    with lock_folder(out):
        refuse_other_code(Path(out), meta["code"])
        store = SweepStore.open(out, grid, FUNCTION, canonical_json(meta))
        if (Path(out) / STEPS).is_dir():
            clean_partial(Path(out) / STEPS)
        speeds = grid.axes[0].values
        return run(speeds, store, _load_steps(Path(out), speeds, cases, base), Path(out))


def refuse_other_code(root: Path, code: str) -> None:
    """:class:`InputError` if ``root`` holds a speed sweep whose steps another version of the
    code computed (its manifest's ``code`` is missing or differs from ``code``): the search is
    deterministic only for one version, so its stored steps cannot be resumed by this one."""
    from .store import MANIFEST, read_manifest

    if not (root / MANIFEST).exists():
        return
    manifest = read_manifest(root)
    if manifest.get("function") != FUNCTION:
        return  # another kind of sweep: SweepStore.open names the difference
    meta = manifest.get("meta")
    try:
        meta = json.loads(meta) if isinstance(meta, str) else meta
    except ValueError:
        return
    old = meta.get("code") if isinstance(meta, dict) else None
    if old != code:
        was = f"code {old[:12]}" if isinstance(old, str) else "a version that did not record its code"
        raise InputError(f"{root}: its steps were computed by another version of gaitforge ({was}, this one is "
                         f"{code[:12]}); resuming could reuse stale steps: use a new --out folder")


def _run(base, cases, speeds, store, stored, out, *, workers, mesh_tol, backward, strategy, progress, total,
         starts=None):
    from ..walking.sweep import SearchLog, sweep

    writer = _StepWriter(store, speeds, cases, len(stored), total, progress)
    res = sweep(base, speeds, cases, nodes=base.nodes, mesh_tol=mesh_tol, backward=backward, workers=workers,
                strategy=strategy, log=SearchLog(stored, writer), starts=starts)
    records = tuple(point_record(_point(speeds, len(cases), i, j), c, res.gaits[c][i])
                    for i in range(len(speeds)) for j, c in enumerate(cases))
    if store is not None:
        # also the points whose seed step an earlier run stored but not their record (killed between)
        for rec in records:
            if not store.path(rec.key).exists():
                store.write(rec)
    return SpeedStudySummary(out, total, len(stored), writer.computed, records, res)


class _StepWriter:
    """``on_record`` of the study's search log: each step's file and, after a point's last
    step, its record (with a store); counts the steps and reports them."""

    def __init__(self, store: SweepStore | None, speeds: Sequence[float], cases, done: int, total: int,
                 progress: StepProgress | None):
        self.store, self.speeds, self.cases = store, speeds, cases
        self.done, self.total, self.computed = done, total, 0
        self.progress = progress

    def __call__(self, step, state) -> None:
        point = _point(self.speeds, len(self.cases), step.index, self.cases.index(step.case))
        if self.store is not None:
            save_npz(step_path(self.store.root, step.kind, point.key), **state_arrays(state))
            if step.kind == "seed":
                self.store.write(point_record(point, step.case, state.gaits[0]))
        self.done += 1
        self.computed += 1
        if self.progress is not None:
            self.progress(self.done, self.total, point.key, _step_text(step, state.gaits[0]))


def _step_text(step, gait) -> str:
    from ..walking.sweep import case_label

    cost = f"{gait.cost_per_m:.1f}" if gait is not None and gait.success else "no gait"
    return f"{step.kind} {case_label(*step.case)} at {step.speed:g} m/min: {cost}"


def point_record(point: Point, case, gait) -> PointResult:
    """The final record of a speed-sweep point: ``ok`` with the gait's summary, or ``failed``."""
    from ..walking.sweep import case_label

    if gait is None or not gait.success:
        return PointResult(point.index, point.key, point.as_dict(), "failed",
                           error=gait.status if gait is not None else "not solved")
    summary = gait.summary()
    result = {"case": case_label(*case), "speed_m_per_min": point.as_dict()["speed"],
              **{k: summary[k] for k in RESULT_KEYS}}
    return PointResult(point.index, point.key, point.as_dict(), "ok", canonical_json(result))


def step_path(root: Path, kind: str, key: str) -> Path:
    return Path(root) / STEPS / kind / f"{key}.npz"


def _load_steps(root: Path, values: Sequence[float], cases, base) -> dict:
    """Every readable step file of the folder, by :class:`~gaitforge.walking.sweep.Step`."""
    from ..walking.sweep import STEP_KINDS, Step

    stored = {}
    for kind in STEP_KINDS:
        folder = Path(root) / STEPS / kind
        if not folder.is_dir():
            continue
        present = {p.name for p in folder.iterdir()}
        for i, speed in enumerate(values):
            for j, case in enumerate(cases):
                name = f"{_point(values, len(cases), i, j).key}.npz"
                state = read_state(folder / name, base) if name in present else None
                if state is not None:
                    stored[Step(kind, case, i, speed)] = state
    return stored


# --------------------------------------------------------------------------- step files
def state_arrays(state) -> dict[str, np.ndarray]:
    """A :class:`~gaitforge.walking.sweep.StepState` as ``.npz`` arrays (see :func:`read_state`).

    A gait held twice (the kept gait that is also the branch followed) is stored once and
    referenced twice, so that the search sees the same object again after reading.
    """
    distinct: list = []
    refs = []
    for g in state.gaits:
        if g is None:
            refs.append(-1)
            continue
        j = next((k for k, d in enumerate(distinct) if d is g), None)
        if j is None:
            distinct.append(g)
            j = len(distinct) - 1
        refs.append(j)
    arrays: dict[str, np.ndarray] = {}
    gaits = [_gait_fields(g, f"g{k}", arrays) for k, g in enumerate(distinct)]
    head = {"solves": state.solves, "changed": state.changed, "refs": refs, "gaits": gaits}
    arrays["head"] = np.array(json.dumps(head))
    return arrays


def _gait_fields(g, prefix: str, arrays: dict) -> dict:
    """The scalar fields of gait ``g`` as JSON; its arrays into ``arrays`` under ``prefix``."""
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(g):
        value = getattr(g, f.name)
        if f.name == "problem":
            fields[f.name] = {"speed": value.speed, "liftoff": value.liftoff, "ankle": value.ankle,
                              "step_length": value.step_length}
        elif f.name == "phases":
            fields[f.name] = len(value)
            for p, ph in enumerate(value):
                for pf in dataclasses.fields(ph):
                    arrays[f"{prefix}_phase{p}_{pf.name}"] = np.asarray(getattr(ph, pf.name))
        elif isinstance(value, np.ndarray):
            arrays[f"{prefix}_{f.name}"] = value
            fields[f.name] = "array"
        else:
            fields[f.name] = value.item() if isinstance(value, np.generic) else value
    return fields


def read_state(path: Path, base):
    """The :class:`~gaitforge.walking.sweep.StepState` stored in ``path`` (problems rebuilt
    from ``base``), or ``None`` if the file is unreadable: a step never written whole (writes
    are atomic) is simply computed again."""
    from ..walking.sweep import StepState

    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        head = json.loads(str(arrays.pop("head")))
        gaits = [_gait_from(fields, f"g{k}", arrays, base) for k, fields in enumerate(head["gaits"])]
        held = tuple(None if r < 0 else gaits[r] for r in head["refs"])
        return StepState(held, int(head["solves"]), bool(head["changed"]))
    except (OSError, EOFError, ValueError, KeyError, TypeError, IndexError, zipfile.BadZipFile):
        return None


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, list) else x


def _gait_from(fields: dict, prefix: str, arrays: dict, base):
    from ..walking.gait import GaitSolution, PhaseData

    kw: dict[str, Any] = {}
    for name, value in fields.items():
        if name == "problem":
            kw[name] = base.with_(**value)
        elif name == "phases":
            names = [f.name for f in dataclasses.fields(PhaseData)]
            kw[name] = tuple(PhaseData(**{n: arrays[f"{prefix}_phase{p}_{n}"] for n in names}) for p in range(value))
        elif value == "array":
            kw[name] = arrays[f"{prefix}_{name}"]
        else:
            kw[name] = _tuples(value)
    return GaitSolution(**kw)
