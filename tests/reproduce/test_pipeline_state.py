"""The reproduce pipelines keep no module-level state: what stages share is owned by them."""

import types

from gaitforge.reproduce import beyond, hardt
from gaitforge.reproduce.stage import Context


def _shared(stages, attr="shared"):
    return {s.key: getattr(s.run, attr) for s in stages if hasattr(s.run, attr)}


def test_each_stages_call_owns_one_shared_sweep_and_one_shared_set_of_optima():
    for module, keys in ((hardt, {"hardt_sweep", "hardt_findings", "hardt_gaits"}),
                         (beyond, {"beyond_closed_loop", "beyond_stability"})):
        first, second = _shared(module.stages()), _shared(module.stages())
        assert set(first) == keys
        assert len({id(v) for v in first.values()}) == 1           # one object for the list's stages
        assert next(iter(first.values())) is not next(iter(second.values()))   # never between callers
    for name in ("_sweep_cached", "_PROGRESS", "_sweep"):
        assert not hasattr(hardt, name)
    assert not any(hasattr(getattr(beyond, n), "cache_info") for n in dir(beyond))   # no lru_cache left


def test_the_shared_sweep_is_computed_once_per_mode_with_the_first_callers_progress(monkeypatch):
    import gaitforge.walking.sweep as sweep_module

    calls = []

    def fake_sweep(base, speeds, **kw):
        calls.append((len(speeds), kw["progress"]))
        return types.SimpleNamespace(speeds=speeds)

    monkeypatch.setattr(sweep_module, "sweep", fake_sweep)
    shared = hardt.SharedSweep()
    tick = []
    quick = Context(quick=True, progress=lambda *a: tick.append(a))
    a, b = shared.get(quick), shared.get(Context(quick=True))
    full = shared.get(Context(quick=False))
    assert a is b and full is not a
    assert [n for n, _ in calls] == [len(hardt._speeds(True)), len(hardt._speeds(False))]
    assert calls[0][1] is quick.progress
