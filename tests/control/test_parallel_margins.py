"""``robustness.parallel_margins``: the margins of :func:`walker_margins` found in worker
processes. A walker with known thresholds (a stub: the bisections are the object under test,
not the biped) checks that both routes give the same margins, that a gait falling unperturbed
has none, and that an error or an interrupt leaves no worker running."""

import math
import multiprocessing as mp
import time
from dataclasses import dataclass
from functools import partial
from types import SimpleNamespace

import pytest

from gaitforge.control import robustness
from gaitforge.control.robustness import MARGIN_PROBES, parallel_margins, walker_margins

FLAT = robustness.Ground()
SETTINGS = dict(step=1, recover=2, tol_push=0.25, tol_mass=0.02, tol_height=0.002)


@dataclass(frozen=True)
class ThresholdWalker:
    """Falls when a push leaves [-back, fwd] (N·s; double support: half of it), the ground step
    leaves [-down, up] (m) or the mass scale leaves [1 - lighter, 1 + heavier]."""

    fwd: float = 3.3
    back: float = 7.1
    down: float = 0.013
    up: float = 0.004
    heavier: float = 0.11
    lighter: float = 0.13
    fall_unperturbed: bool = False
    step_length: float = 0.5
    has_double_support: bool = True

    def walk(self, steps, push=None, ground=FLAT, mass_scale=1.0):
        fell = self.fall_unperturbed
        if push is not None:
            scale = 0.5 if push.support == "double" else 1.0
            fell |= not -self.back * scale <= push.impulse <= self.fwd * scale
        for _, h in ground.steps:
            fell |= not -self.down <= h <= self.up
        fell |= not 1 - self.lighter <= mass_scale <= 1 + self.heavier
        return SimpleNamespace(fell=fell)

    def front_at(self, step):
        return 0.1 * step


def make_walker(**kw):
    return ThresholdWalker(**kw)


def failing_walker():
    raise ValueError("no such gait")


def test_parallel_margins_equal_the_serial_ones_and_report_each_job():
    walkers = {"a": partial(make_walker), "b": partial(make_walker, fwd=1.1, has_double_support=False),
               "falls": partial(make_walker, fall_unperturbed=True)}
    seen = []
    got = parallel_margins(walkers, workers=2, progress=lambda k, n, label: seen.append((k, n)), **SETTINGS)
    for label, make in walkers.items():
        serial = walker_margins(make(), **SETTINGS)
        assert got[label].settings == serial.settings
        for key in MARGIN_PROBES:
            a, b = getattr(got[label], key), getattr(serial, key)
            assert a == b or (math.isnan(a) and math.isnan(b)), (label, key)
    # the bisections found the stub's thresholds (an independent check of the values)
    assert got["a"].push_forward == pytest.approx(3.3, abs=0.25) and got["a"].push_forward <= 3.3
    assert got["a"].push_double_backward == pytest.approx(3.55, abs=0.25)
    assert got["a"].mass_lighter == pytest.approx(0.13, abs=0.02) and got["a"].step_up <= 0.004
    assert math.isnan(got["b"].push_double_forward) and not math.isnan(got["b"].push_forward)
    assert all(math.isnan(getattr(got["falls"], k)) for k in MARGIN_PROBES)
    # one line per job: 3 unperturbed runs and the 8 margins of the two gaits that walk
    assert len(seen) == 3 + 2 * len(MARGIN_PROBES) and seen[-1] == (19, 19)


def _no_workers_left():
    t0 = time.monotonic()
    while mp.active_children() and time.monotonic() - t0 < 5:
        time.sleep(0.05)
    return not mp.active_children()


def test_a_failing_walker_is_an_error_naming_the_job_and_stops_the_workers():
    with pytest.raises(RuntimeError, match="unperturbed.*ValueError: no such gait"):
        parallel_margins({"x": failing_walker}, workers=2, **SETTINGS)
    assert _no_workers_left()


def test_an_interrupt_terminates_the_workers():
    def interrupt(done, total, label):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        parallel_margins({"a": partial(make_walker)}, workers=2, progress=interrupt, **SETTINGS)
    assert _no_workers_left()


def test_an_unknown_setting_is_refused_before_any_work():
    with pytest.raises(TypeError, match="recovery"):
        parallel_margins({"a": partial(make_walker)}, recovery=3)
