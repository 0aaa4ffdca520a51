"""``reproduce.workers.beside``: one piece of a stage here, one in a worker process; and the
closed-loop stage's animation rendered in a worker is the same GIF, byte for byte."""

import dataclasses
import multiprocessing as mp
import os
import time
from functools import partial
from pathlib import Path

import pytest

from gaitforge.reproduce import beyond
from gaitforge.reproduce.workers import beside

DATA = Path(__file__).parents[1] / "control" / "data"


def _no_workers_left():
    t0 = time.monotonic()
    while mp.active_children() and time.monotonic() - t0 < 5:
        time.sleep(0.05)
    return not mp.active_children()


def test_beside_runs_the_second_piece_in_another_process():
    here, there = beside(os.getpid, os.getpid)
    assert here == os.getpid() and there != here
    assert _no_workers_left()


def test_an_error_or_interrupt_on_either_side_ends_both():
    with pytest.raises(ValueError, match="invalid literal"):
        beside(os.getpid, partial(int, "x"))

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        beside(interrupted, partial(time.sleep, 60))
    assert _no_workers_left()


def test_the_animation_rendered_in_a_worker_is_the_same_gif():
    from gaitforge.control import reference
    from gaitforge.control.execution import execute

    loop, (q0, v0), model = beyond._loop_of_reference(reference.load(DATA / "gait12.json"))
    res = execute(loop, q0, v0, steps=1)
    res = dataclasses.replace(res, segments=res.segments[:1])    # a dozen frames: seconds
    here, there = beside(partial(beyond.gif_bytes, res, model), partial(beyond.gif_bytes, res))
    assert here[:6] == b"GIF89a" and here == there
