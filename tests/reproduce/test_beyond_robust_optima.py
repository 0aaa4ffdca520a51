"""The closed-loop stage's robust-optima table (reproduce/beyond.py): its rows are the computed
premium and margins, scaled to the table's units."""

from types import SimpleNamespace

import pytest

from gaitforge.reproduce import beyond


def test_robust_rows_give_the_premium_and_the_margins_in_mm_and_per_cent():
    r = dict(speed=50.0, bounds={"touchdown_speed_min": 0.2}, cost=1568.8, free_cost=1522.8,
             result=SimpleNamespace(steps_completed=20), measures=SimpleNamespace(cost_per_m_measured=1577.4),
             margins=dict(step_down=0.000625, step_up=0.005625, mass_lighter=0.03125))
    (row,) = beyond._robust_rows([r])
    assert row[:3] == [50.0, "touchdown_speed_min = 0.2", 1568.8]
    assert row[3] == pytest.approx(100 * (1568.8 / 1522.8 - 1))
    assert row[4:] == [20, 1577.4, pytest.approx(0.625), pytest.approx(5.625), pytest.approx(3.125)]
    quick = dict(r, margins=dict(step_down=None, step_up=None, mass_lighter=None), measures=None)
    assert beyond._robust_rows([quick])[0][5:] == [None, None, None, None]
