"""A speed-sweep result folder records the code that computed its steps, and another version
of the code refuses to resume it (its stored steps could be stale)."""

import json

import pytest

from gaitforge.errors import InputError
from gaitforge.study import speed_sweep
from gaitforge.study.store import MANIFEST
from gaitforge.walking import library
from gaitforge.walking.problem import GaitProblem

BASE = GaitProblem(nodes=(4, 2))
CASES = ((False, False),)


def _meta(manifest):
    meta = manifest["meta"]
    return dict(json.loads(meta) if isinstance(meta, str) else meta)


def test_the_manifest_records_the_code_and_a_changed_code_is_refused(tmp_path, monkeypatch):
    out = tmp_path / "sweep"
    first = speed_sweep.run_speed_study(BASE, (12.0,), CASES, out, {}, mesh_tol=None, backward=False)
    assert first.computed > 0
    meta = _meta(json.loads((out / MANIFEST).read_text()))
    assert meta["code"] == library.code_fingerprint()
    # the same code resumes the folder: every step is stored already
    again = speed_sweep.run_speed_study(BASE, (12.0,), CASES, out, {}, mesh_tol=None, backward=False)
    assert again.computed == 0 and again.skipped == first.computed
    monkeypatch.setattr(library, "code_fingerprint", lambda: "f" * 64)
    with pytest.raises(InputError, match="another version of gaitforge .*use a new --out folder"):
        speed_sweep.run_speed_study(BASE, (12.0,), CASES, out, {}, mesh_tol=None, backward=False)


def test_a_folder_without_a_recorded_code_is_refused(tmp_path):
    out = tmp_path / "old"
    speed_sweep.run_speed_study(BASE, (12.0,), CASES, out, {}, mesh_tol=None, backward=False)
    manifest = json.loads((out / MANIFEST).read_text())
    meta = _meta(manifest)
    meta.pop("code")
    manifest["meta"] = meta if isinstance(manifest["meta"], dict) else json.dumps(meta, sort_keys=True)
    (out / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="did not record its code"):
        speed_sweep.run_speed_study(BASE, (12.0,), CASES, out, {}, mesh_tol=None, backward=False)
