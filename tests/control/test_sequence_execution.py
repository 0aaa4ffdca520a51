"""The per-phase law of a gait with any contact sequence (gaitforge.control.sequence_law) on the
seven-link 12 m/min heel-toe optimum saved in tests/control/data/gait_seven12.json (written by
``gaitforge walk --model src/gaitforge/examples/seven_link.toml --speed 12 --json --save``)."""

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control.law import BAUMGARTE
from gaitforge.errors import InputError
from gaitforge.memo import Memo
from gaitforge.walking.formulation_general import held_rows

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def seven():
    from gaitforge.modelfile.load import load_model

    desc = load_model("src/gaitforge/examples/seven_link.toml")
    return desc.model, tuple(float(desc.bounds.torque[n]) for n in desc.model.actuated_names)


@pytest.fixture(scope="module")
def gait7():
    from gaitforge.control.sequence_gait import sequence_gait_from_dict

    return sequence_gait_from_dict(json.loads((DATA / "gait_seven12.json").read_text()))


@pytest.fixture(scope="module")
def ctrl7(seven, gait7):
    from gaitforge.control.sequence_controller import SequenceController

    return SequenceController(gait7, seven[0], torque_limit=seven[1])


def _anchors(model, phase):
    pts = np.asarray(mb.contact_points(model, phase.q[0]), float)
    return np.concatenate([pts[model.contact_names.index(c)] for c in phase.contacts])


def test_phase_variables_follow_the_actuation(ctrl7, gait7):
    """Flat foot (6 degrees of freedom, 6 actuators) and toe + heel (5, over-actuated) are indexed
    by time; toe and heel pivots (7: under-actuated by one) by the hip's position."""
    assert [p.contacts for p in gait7.phases] == [("heel1", "toe1"), ("toe1",), ("toe1", "heel2"), ("heel2",)]
    assert [law.kind for law in ctrl7.laws] == ["time", "hip_x", "time", "hip_x"]
    assert [law.over_actuated for law in ctrl7.laws] == [False, False, True, False]


def test_law_gives_the_optimum_torques_at_its_knots(ctrl7, gait7, seven):
    """At every knot of every phase (zero output error) the law's torque is the optimum's: the
    reference's accelerations are the model's held dynamics under the optimum's torques, so the
    regularised least squares is solved by u_opt itself (independent of ε; the flat foot's three
    held rows and the over-actuated toe-heel phase included). A law built on the collocation's
    own accelerations differs from the dynamics by the last column of docs/feet_execution.md's
    phase table."""
    model = seven[0]
    for i, ph in enumerate(gait7.phases):
        loop = ctrl7.phase_loop(i, _anchors(model, ph))
        for k in range(len(ph.t)):
            out = loop.output(ph.t[k], ph.q[k], ph.v[k])
            assert np.max(np.abs(out["y"])) < 1e-12
            np.testing.assert_allclose(out["u"], ph.u[k], atol=1e-6 * np.max(np.abs(ph.u)))


def test_law_accelerations_satisfy_the_constrained_dynamics(ctrl7, gait7, seven):
    """The law's accelerations and point forces solve M q̈ + h = S u + Jᵀ f with the held points
    unaccelerated (second derivation: the mass matrix and Jacobian of gaitforge.multibody), and a
    flat foot's two points share the foot's tangential force in proportion to their loads."""
    model = seven[0]
    for i in (0, 1, 2):
        ph = gait7.phases[i]
        q, v = ph.q[5], ph.v[5] + 0.01  # off the orbit: nonzero errors and feedback
        out = ctrl7.phase_loop(i, _anchors(model, ph)).output(ph.t[5], q, v)
        M, h = np.asarray(mb.mass_matrix(model, q)), np.asarray(mb.bias_forces(model, q, v)).ravel()
        J = np.asarray(mb.contact_jacobian(model, q, list(ph.contacts)))
        lhs = M @ out["qdd"] + h - np.asarray(model.actuation) @ out["u"] - J.T @ out["f"]
        assert np.max(np.abs(lhs)) < 1e-8 * np.max(np.abs(h))
        rows = list(held_rows(model, ph.contacts))
        acc = J @ out["qdd"] + np.asarray(mb.contact_bias(model, q, v, list(ph.contacts))).ravel()
        # the held rows accelerate only by the Baumgarte term that holds them on their anchors
        pts = np.asarray(mb.contact_points(model, q), float)
        c = np.concatenate([pts[model.contact_names.index(p)] for p in ph.contacts])
        drift = -2 * BAUMGARTE * (J @ v) - BAUMGARTE**2 * (c - _anchors(model, ph))
        np.testing.assert_allclose(acc[rows], drift[rows], atol=1e-7)
    flat = gait7.phases[0]
    f = ctrl7.phase_loop(0, _anchors(model, flat)).output(flat.t[8], flat.q[8], flat.v[8])["f"]
    assert f[0] / f[1] == pytest.approx(f[2] / f[3], rel=1e-9)


def test_memoised_and_unmemoised_laws_agree(seven, gait7):
    from gaitforge.control.sequence_law import phase_law_function

    model, ph = seven[0], gait7.phases[1]
    memo = Memo()
    a = phase_law_function(model, ph.contacts, "hip_x", len(ph.t), memo)
    assert phase_law_function(model, ph.contacts, "hip_x", len(ph.t), memo) is a and memo.hits == 1
    b = phase_law_function(model, ph.contacts, "hip_x", len(ph.t))
    args = [0.0, ph.q[3], ph.v[3], _anchors(model, ph), np.zeros((19, len(ph.t))), np.zeros((13, len(ph.t))),
            [-0.1, 0.1], [400.0] * 6, [40.0] * 6, [200.0] * 6, 0.03, 1.0, 0.9, np.zeros((6, 2)), [0.0, 1.0]]
    for x, y in zip(a(*args), b(*args)):
        np.testing.assert_array_equal(np.asarray(ca.DM(x)), np.asarray(ca.DM(y)))


def test_bad_gait_files_are_one_line_errors():
    from gaitforge.control.sequence_gait import sequence_gait_from_dict

    d = json.loads((DATA / "gait_seven12.json").read_text())
    with pytest.raises(InputError, match="sequence 'heel-toe' holds"):
        sequence_gait_from_dict({**d, "phases": d["phases"][:2]})
    with pytest.raises(InputError, match="unknown contact sequence"):
        sequence_gait_from_dict({**d, "sequence": "hopping"})
    with pytest.raises(InputError, match="not a solved gait"):
        sequence_gait_from_dict({**d, "success": False})


@pytest.fixture(scope="module")
def walk7(ctrl7, gait7, seven):
    from gaitforge.control.sequence_execution import execute_sequence_gait

    return execute_sequence_gait(gait7, seven[0], steps=2, controller=ctrl7)


def test_seven_link_walks_its_optimum(walk7, gait7):
    """Two closed-loop steps reproduce the planned step (re-simulation of the optimum on the
    hybrid kernel: step length and time to 0.1 %, ∫uᵀu to 2 %, outputs within 1 mrad), with the
    five-link controller's result type, so that measure() reads it unchanged."""
    from gaitforge.control.execution import ExecutionResult
    from gaitforge.control.measures import measure

    assert isinstance(walk7, ExecutionResult) and not walk7.fell and walk7.steps_completed == 2
    for st in walk7.steps:
        assert st.step_length == pytest.approx(gait7.step_length, rel=1e-3)
        assert st.duration == pytest.approx(gait7.step_time, rel=1e-3)
        assert st.integral_u2 == pytest.approx(gait7.integral_u2, rel=0.02)
        assert st.max_tracking_error < 1e-3 and not st.early_liftoff
        assert st.single_time + st.double_time == pytest.approx(st.duration)
    meas = measure(walk7, gait7.planned)
    assert meas.speed_measured == pytest.approx(12.0, rel=1e-3)
    assert meas.cost_per_m_measured == pytest.approx(gait7.cost_per_m, rel=0.02)
    assert [s.phase for s in walk7.segments[:4]] == [p.name for p in gait7.phases]


def test_feedback_pulls_a_perturbed_start_back(ctrl7, gait7, seven):
    """From a start 0.03 rad/s off the optimum in every joint rate (on the section: the flat foot
    at rest), the distance to the optimum's start shrinks step by step and the third step starts
    within 0.4 of it (0.35 with the default ε = 0.2 of the two-feet phase, 0.09 with 0.03 there;
    0.1 rad/s falls: docs/feet_execution.md, "Perturbed starts")."""
    from gaitforge.control.sequence_execution import execute_sequence_gait
    from gaitforge.control.sequence_measures import section_of

    section = section_of(ctrl7)
    ph = gait7.phases[0]
    x_opt = section.coordinates(ph.q[0], ph.v[0])
    x0 = x_opt + np.r_[np.zeros(6), 0.03 * np.ones(6)]
    res = execute_sequence_gait(gait7, seven[0], 2, *section.state(x0), controller=ctrl7, record=False)
    assert not res.fell, res.fall_reason
    starts = [section.coordinates(s.start_q, s.start_v) for s in res.steps]
    starts.append(section.coordinates(res.final_q, res.final_v))
    dist = [np.linalg.norm(x - x_opt) for x in starts]
    assert dist[0] > dist[1] > dist[2] and dist[2] < 0.4 * dist[0]


def test_section_chart_places_the_flat_foot(ctrl7, gait7):
    from gaitforge.control.sequence_measures import section_of

    section = section_of(ctrl7)
    ph = gait7.phases[0]
    x = section.coordinates(ph.q[0], ph.v[0]) + 0.01
    q, v = section.state(x)
    np.testing.assert_allclose(section.coordinates(q, v), x, atol=1e-12)
    model = ctrl7.model
    pts = np.asarray(mb.contact_points(model, q), float)
    np.testing.assert_allclose(pts[[0, 1]].ravel()[[0, 1, 3]], section.anchors[[0, 1, 3]], atol=1e-12)
    vel = np.asarray(mb.contact_jacobian(model, q, ["heel1", "toe1"])) @ v
    assert np.max(np.abs(vel)) < 1e-12


def test_trial_dispatches_only_other_sequences_and_reports_like_the_cli(seven):
    """The five-link and compass files stay with the five-link controller; the heel-toe file is
    run by the sequence law, and the command line's payload reads its result unchanged."""
    from gaitforge.cli.execute import payload
    from gaitforge.control.sequence_trial import execute_sequence_file, run_sequence, sequence_gait_file, torque_limits

    assert sequence_gait_file(DATA / "gait12.json") is None and execute_sequence_file(DATA / "gait12.json") is None
    assert sequence_gait_file(DATA / "gait_compass12.json") is None
    gait = sequence_gait_file(DATA / "gait_seven12.json")
    assert gait is not None and gait.sequence.name == "heel-toe"
    model = seven[0]
    assert torque_limits(model, "src/gaitforge/examples/seven_link.toml") == seven[1]
    res, meas, lam = run_sequence(gait, model, steps=1, with_multipliers=False, torque_limit=seven[1])
    d = payload(res, meas, lam, 1)
    assert d["steps_completed"] == 1 and d["max_abs_multiplier"] is None and not d["fell"]
    assert d["step_length_measured"] == pytest.approx(gait.step_length, rel=1e-3)


def test_generated_page_reports_this_gait(gait7, walk7):
    """docs/feet_execution.md (written by docs/make_feet_execution.py) states the saved gait's
    planned numbers and a measured cost within 2 % of the two steps run here."""
    import re

    page = (Path(__file__).parents[2] / "docs" / "feet_execution.md").read_text()
    row = re.search(r"\| cost per metre \(N² m s\), steady half \| ([0-9.]+) \(([-+0-9.]+) %\) \| ([0-9.]+) \|", page)
    assert row is not None and "| steps completed | 20 of 20 |" in page
    assert float(row.group(3)) == pytest.approx(gait7.cost_per_m, rel=1e-3)
    here = sum(s.integral_u2 for s in walk7.steps) / sum(s.step_length for s in walk7.steps)
    assert float(row.group(1)) == pytest.approx(here, rel=0.02)
