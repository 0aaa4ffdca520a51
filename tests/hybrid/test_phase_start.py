"""The kernel's check of a phase's first state: a held foot that already pulls on the ground or
is already outside its friction cone ends the phase at t = 0 (event functions see only sign
changes, so without the check such a phase ran on with the foot glued to the floor)."""

from pathlib import Path

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import reference
from gaitforge.hybrid.simulate import SimulationOptions, simulate_phase
from gaitforge.models import five_link

GAIT = Path(__file__).parents[1] / "control" / "data" / "gait50.json"


@pytest.mark.parametrize(
    "knee_torque, status",
    [(-150.0, "lifted off"), (-60.0, "lifted off"), (-20.0, "slipped"), (0.0, "ok"), (150.0, "ok")],
)
def test_a_phase_that_starts_pulling_ends_at_once(knee_torque, status):
    model = five_link()
    ref = reference.load(GAIT)
    q = ref.single.q[5]
    v = np.asarray(mb.impact_map(model, q, ref.single.v[5], ["foot1"])[0], float).ravel()
    u = np.array([0.0, knee_torque, 0.0, 0.0])
    # the independent route: the Contact Algorithm's force at the first state
    _, f = mb.constrained_dynamics(model, q, v, u, ["foot1"])
    fx, fy = np.asarray(f, float).ravel()
    res = simulate_phase(
        model, q, v, ("foot1",), lambda t, q_, v_: u, duration=0.01, options=SimulationOptions(mu=1.0)
    )
    assert res.status == status
    if fy < 0:
        assert res.status == "lifted off" and len(res.t) == 1 and res.t[0] == 0.0
    elif abs(fx) > fy:
        assert res.status == "slipped" and len(res.t) == 1
    else:
        assert res.t[-1] > 0.0
    assert res.status != "ok" or fy >= 0  # never a run that began with a pulling foot
