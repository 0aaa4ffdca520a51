"""The closed-loop stages' margins in worker processes: the walkers the workers build (from the
optimum's reference, picklable) give the margins the in-process walker gives, bit for bit.
Shortened settings (one probe per margin, one recovery step); the stages' own settings are the
same bisections, longer."""

import math
from functools import partial
from pathlib import Path

import pytest

from gaitforge.control import reference
from gaitforge.control.robustness import MARGIN_PROBES, parallel_margins, walker_margins
from gaitforge.reproduce import beyond

pytestmark = pytest.mark.slow    # a minute on two loaded cores; the machinery: tests/control/test_parallel_margins.py

DATA = Path(__file__).parents[1] / "control" / "data"
SHORT = dict(step=0, recover=1, probes=1)


def test_five_link_margins_in_workers_equal_the_stage_loops_own():
    ref = reference.load(DATA / "gait12.json")
    loop, (q0, v0), _ = beyond._loop_of_reference(ref)
    here = beyond.margin_walker(ref)
    assert (here.q0 == q0).all() and (here.v0 == v0).all() and here.loop.memo is not None
    got = parallel_margins({"12": partial(beyond.margin_walker, ref)}, workers=2, **SHORT)["12"]
    serial = walker_margins(here, **SHORT)
    for key in MARGIN_PROBES:
        a, b = getattr(got, key), getattr(serial, key)
        assert a == b or (math.isnan(a) and math.isnan(b)), key
