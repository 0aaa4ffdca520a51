"""The general path's transcriptions saved in and loaded from the per-user cache.

:class:`~gaitforge.walking.general_gait.TranscriptionStore` keeps a built (mapped) transcription
in the cache; a later process loads it instead of building it. The independent route is the
build itself: a loaded transcription must have the built one's layout, bounds and labels, and
its functions (NLP, cost, Jacobian, Hessian of the Lagrangian) must give the same numbers bit
for bit at any point, so that every solve is the same; a payload that does not fit is rebuilt
with one warning line.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitforge.cache import Cache
from gaitforge.memo import Memo
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.general_gait import (
    TRANSCRIPTION_KIND,
    GeneralNLP,
    TranscriptionStore,
    transcription_parts,
)
from gaitforge.walking.general_starts import _examples, solve_with_stored_starts

FIVE = str(_examples() / "five_link.toml")


def _problem(spec=FIVE, **kw):
    return problem_from_description(resolve_multibody_model(spec), {}, **kw)


def _store(tmp_path, code="test"):
    return TranscriptionStore(Cache(tmp_path / "cache"), code)


def _same_functions(a: GeneralNLP, b: GeneralNLP) -> None:
    ta, tb = a.tr, b.tr
    assert (ta.n_w, ta.n_g) == (tb.n_w, tb.n_g)
    for name in ("lbw", "ubw", "lbg", "ubg"):
        assert np.array_equal(getattr(ta, name), getattr(tb, name)), name
    assert ta.g_labels == tb.g_labels and ta._slices == tb._slices
    rng = np.random.default_rng(3)
    w, s, lam = rng.uniform(-1, 1, ta.n_w), np.array([0.25, 40.0]), rng.normal(size=ta.n_g)
    assert ta.cost(w, s) == tb.cost(w, s)
    assert np.array_equal(np.asarray(ta._g_fn(w, s)), np.asarray(tb._g_fn(w, s)))
    f_a, f_b = ta._nlp_fn(w, s), tb._nlp_fn(w, s)
    assert all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(f_a, f_b))
    ja, jb = ta._derivatives["jac_g"](w, s)[1], tb._derivatives["jac_g"](w, s)[1]
    ha, hb = ta._derivatives["hess_lag"](w, s, 1.0, lam), tb._derivatives["hess_lag"](w, s, 1.0, lam)
    for x, y in ((ja, jb), (ha, hb)):
        assert x.sparsity() == y.sparsity()
        assert np.array_equal(np.asarray(x.nonzeros()), np.asarray(y.nonzeros()))


@pytest.mark.parametrize("spec, nodes", [(FIVE, None), (str(_examples() / "seven_link.toml"), (6, 4, 3, 4))])
def test_a_loaded_transcription_is_the_built_one(tmp_path, spec, nodes):
    pr = _problem(spec, speed=14.0)
    store = _store(tmp_path)
    built = GeneralNLP(pr, nodes, store=store)          # a miss: built, then saved
    assert store.cache.info().kinds[TRANSCRIPTION_KIND].entries == 1
    loaded = GeneralNLP(pr, nodes, store=store)         # a hit
    _same_functions(built, loaded)
    _same_functions(GeneralNLP(pr, nodes), loaded)     # and the build without any store


def test_the_walk_is_the_same_with_and_without_the_store(tmp_path):
    pr = _problem(speed=14.0)
    plain, _ = solve_with_stored_starts(pr, memo=Memo(16), concurrent=False)
    store = _store(tmp_path)
    for _ in range(2):   # the first fills the store, the second loads from it
        stored, _ = solve_with_stored_starts(pr, memo=Memo(16, store=store), concurrent=False)
        assert np.array_equal(stored.w, plain.w) and stored.objective == plain.objective
        assert stored.resim_error == plain.resim_error and stored.mesh_history == plain.mesh_history
    assert store.cache.info().kinds[TRANSCRIPTION_KIND].entries == 2   # both meshes of the walk


def test_the_key_is_the_structure(tmp_path):
    pr = _problem(speed=14.0)
    key = lambda p, nodes=(10, 4), separated=True, code="c": transcription_parts(p, nodes, separated, code)  # noqa: E731
    assert key(pr) == key(pr.with_(speed=40.0)) == key(pr.with_(liftoff=False))
    assert key(pr) != key(pr, nodes=(15, 6))
    assert key(pr) != key(pr, separated=False)
    assert key(pr) != key(pr, code="d")
    assert key(pr) != key(pr.with_(slope=0.02))
    assert key(pr) != key(pr.with_(objective="torque-rate"))


def test_a_payload_that_does_not_fit_is_rebuilt_with_one_warning(tmp_path, caplog):
    pr, nodes = _problem(speed=14.0), (6, 3)
    store = _store(tmp_path)
    other = GeneralNLP(_problem(str(_examples() / "compass_gait.toml"), speed=14.0), (6,))
    key = store.cache.key(TRANSCRIPTION_KIND, transcription_parts(pr, nodes, True, store.code))
    store.cache.put(TRANSCRIPTION_KIND, key, other.tr.dump_built())   # a sound file of another structure
    with caplog.at_level(logging.WARNING, logger="gaitforge.cache"):
        nlp = GeneralNLP(pr, nodes, store=store)
    assert [r.getMessage() for r in caplog.records if "does not load" in r.getMessage()] != []
    assert len(caplog.records) == 1
    _same_functions(GeneralNLP(pr, nodes), nlp)
    path = store.cache.path(TRANSCRIPTION_KIND, key)
    path.write_bytes(path.read_bytes()[:1000])                          # truncated
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="gaitforge.cache"):   # (a Cache warns once per file: a new one)
        again = GeneralNLP(pr, nodes, store=_store(tmp_path))
    assert len(caplog.records) == 1 and "it will be rebuilt" in caplog.records[0].getMessage()
    _same_functions(nlp, again)


def _walk(speed, cache_dir, *extra):
    env = dict(os.environ, GAITFORGE_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-m", "gaitforge", "walk", "--model", FIVE, "--general", "--speed",
                          str(speed), "--json", *extra], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_the_command_line_walk_loads_the_saved_transcriptions(tmp_path):
    cache_dir = tmp_path / "c"
    _walk(13.0, cache_dir)                       # builds and saves the walk's transcriptions
    entries = sorted(Path(cache_dir, TRANSCRIPTION_KIND).glob("*.bin"))
    assert len(entries) == 2
    stamps = [p.stat().st_mtime_ns for p in entries]
    loaded = _walk(14.0, cache_dir)              # another speed: loads them
    assert [p.stat().st_mtime_ns for p in entries] == stamps
    fresh = _walk(14.0, cache_dir, "--no-cache")
    assert (loaded["transcriptions_built"], loaded["transcriptions_loaded"]) == (0, 2)
    assert (fresh["transcriptions_built"], fresh["transcriptions_loaded"]) == (2, 0)
    how = ("build_time_s", "solve_time_s", "total_solve_time_s", "transcriptions_built", "transcriptions_loaded")
    assert {k: v for k, v in loaded.items() if k not in how} == {k: v for k, v in fresh.items() if k not in how}
