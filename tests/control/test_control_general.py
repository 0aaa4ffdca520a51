"""Gaits of the general walking problem (``"phase_data"``): the compass gait with its hip motor,
single support and instantaneous transfer, executed in closed loop."""

import json
from pathlib import Path

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import design as ds
from gaitforge.control import reference
from gaitforge.control.execution import execute, reference_start
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.measures import measure
from gaitforge.errors import InputError

DATA = Path(__file__).parent / "data"
GAIT = DATA / "gait_compass12.json"
"""Written by ``gaitforge walk --model src/gaitforge/examples/compass_gait.toml --save`` (12 m/min,
instantaneous transfer, mesh 18 intervals after refinement, cost 0.20147 N² m s)."""


@pytest.fixture(scope="module")
def compass():
    from gaitforge.models import compass_gait

    return compass_gait()


def test_the_general_format_is_read(compass):
    ref = reference.load(GAIT)
    d = json.loads(GAIT.read_text())
    assert ref.double is None and ref.single.q.shape == (len(d["phase_data"][0]["t"]), compass.nq)
    assert (ref.integral_u2 + ref.impulse**2) / ref.step_length == pytest.approx(ref.cost_per_m, rel=1e-6)


def test_an_unsupported_contact_sequence_is_one_line():
    d = json.loads(GAIT.read_text())
    d["phase_data"][0]["contacts"] = ["heel1", "toe1"]
    with pytest.raises(InputError, match="contact sequence"):
        reference.from_dict(d)


def test_the_leg_swap_is_the_mirror_image(compass):
    # (phi, h) -> (phi + h, -h): each foot lands where the other was, the swing leg becomes the
    # stance leg (checked on the contact points, an independent route from the swap's formula)
    loop = ClosedLoop(ds.design_controller(reference.load(GAIT), compass), compass)
    q = np.array([0.2, 0.1, 0.95, -0.4])
    qn, vn = loop.swap(q, np.array([0.1, 0.2, -0.1, 0.3]))
    p, pn = np.asarray(mb.contact_points(compass, q)), np.asarray(mb.contact_points(compass, qn))
    assert np.allclose(pn[0], p[1]) and np.allclose(pn[1], p[0])
    assert qn[0] == pytest.approx(q[0] + q[3]) and qn[3] == pytest.approx(-q[3])


def test_the_compass_gait_walks_at_its_planned_cost(compass):
    # the quintic constraints (the default without double support) hold the optimum's torque
    # at every knot; what remains is the late touchdown of a tangential landing (measured +0.2 %)
    ref = reference.load(GAIT)
    d = ds.design_controller(ref, compass)
    assert d.representation == "quintic"
    loop = ClosedLoop(d, compass)
    res = execute(loop, *reference_start(ref), steps=8, record=False)
    assert not res.fell
    m = measure(res, d.planned)
    assert m.cost_per_m_measured == pytest.approx(m.cost_per_m_planned, rel=0.01)
    assert m.step_length_measured == pytest.approx(m.step_length_planned, rel=0.01)


def test_a_double_support_push_on_a_gait_without_one_is_refused(compass):
    from gaitforge.control.execution import Push

    ref = reference.load(GAIT)
    loop = ClosedLoop(ds.design_controller(ref, compass), compass)
    with pytest.raises(InputError, match="no double support"):
        execute(loop, *reference_start(ref), steps=3, push=Push(1.0, 1, 0.5, "double"))
