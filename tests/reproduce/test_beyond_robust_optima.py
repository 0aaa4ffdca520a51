"""The closed-loop stage's robust-optima table (reproduce/beyond.py): its rows are the computed
premium and closed-loop cost."""

from types import SimpleNamespace

import pytest

from gaitforge.reproduce import beyond


def test_robust_rows_give_the_premium_and_the_closed_loop_cost():
    r = dict(speed=50.0, bounds={"touchdown_speed_min": 0.2}, cost=1568.8, free_cost=1522.8,
             result=SimpleNamespace(steps_completed=20), measures=SimpleNamespace(cost_per_m_measured=1577.4))
    (row,) = beyond._robust_rows([r])
    assert row[:3] == [50.0, "touchdown_speed_min = 0.2", 1568.8]
    assert row[3] == pytest.approx(100 * (1568.8 / 1522.8 - 1))
    assert row[4:] == [20, 1577.4]
    fell = dict(r, result=SimpleNamespace(steps_completed=2), measures=None)
    assert beyond._robust_rows([fell])[0][4:] == [2, None]
