"""The speed of least cost per metre of a sweep: exact on a log-parabola, an end flagged."""

import numpy as np
import pytest

from gaitforge.errors import InputError
from gaitforge.walking.optimum_speed import HUMAN_OPTIMUM, least_cost_speed


def test_the_vertex_of_a_log_parabola_is_recovered_off_grid():
    v = np.array([4.0, 8.0, 12.0, 16.0, 24.0])
    cost = np.exp(0.01 * (v - 13.3) ** 2 + 6.0)
    r = least_cost_speed(v, cost, 0.01 * v)
    assert r.interior and r.grid_speed == 12.0
    assert r.speed == pytest.approx(13.3, abs=1e-9) and r.step_length == pytest.approx(0.133, abs=1e-9)


def test_the_human_optimum_is_the_minimum_of_eq_3():
    # an independent route: the minimum of 32/v + 0.005 v by brute force on a fine grid
    vv = np.linspace(10, 200, 190001)
    assert HUMAN_OPTIMUM == pytest.approx(vv[np.argmin(32 / vv + 0.005 * vv)], abs=1e-3)


def test_a_minimum_at_the_end_of_the_grid_is_flagged():
    r = least_cost_speed([10.0, 20.0, 30.0], [3.0, 2.0, 1.0], [0.1, 0.2, 0.3])
    assert not r.interior and r.speed == 30.0


@pytest.mark.parametrize("args", [([1.0, 1.0], [1.0, 2.0], [0, 0]), ([1.0, 2.0], [1.0, -2.0], [0, 0]),
                                  ([1.0, 2.0], [1.0], [0, 0])])
def test_bad_sweeps_are_input_errors(args):
    with pytest.raises(InputError):
        least_cost_speed(*args)
