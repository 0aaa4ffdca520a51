"""Perturbations and robustness margins of the per-phase law on the seven-link heel-toe optimum
(tests/control/data/gait_seven12.json; gait_seven30_walk.json written by ``gaitforge walk
--model src/gaitforge/examples/seven_link.toml --speed 30 --save``): pushes on the torso, ground
steps, a mass-scaled plant, the margins' bisection and the command line's flags."""

import json
from pathlib import Path

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control.execution import Push
from gaitforge.walking.formulation_general import held_rows

DATA = Path(__file__).parent / "data"
SEVEN_TOML = "src/gaitforge/examples/seven_link.toml"
SEVEN_MASS = 20.0 + 2 * (7.0 + 4.0 + 1.0)
"""kg: the torso, thighs, shanks and feet of seven_link.toml."""


@pytest.fixture(scope="module")
def seven():
    from gaitforge.modelfile.load import load_model

    desc = load_model(SEVEN_TOML)
    return desc.model, tuple(float(desc.bounds.torque[n]) for n in desc.model.actuated_names)


def _gait(name):
    from gaitforge.control.sequence_gait import sequence_gait_from_dict

    return sequence_gait_from_dict(json.loads((DATA / name).read_text()))


@pytest.fixture(scope="module")
def walker(seven):
    from gaitforge.control.sequence_controller import SequenceController
    from gaitforge.control.sequence_trial import SequenceWalker
    from gaitforge.memo import Memo

    return SequenceWalker(SequenceController(_gait("gait_seven12.json"), seven[0], torque_limit=seven[1], memo=Memo()))


def _momentum_x(model, q, v, h=1e-6):
    """Horizontal momentum: total mass x the centre of mass's velocity (central difference)."""
    c = lambda s: float(np.asarray(mb.centre_of_mass(model, q + s * v), float).ravel()[0])  # noqa: E731
    return model.total_mass * (c(h) - c(-h)) / (2 * h)


def test_push_changes_the_momentum_by_the_impulse_and_the_ground_impulse(seven, walker):
    """The free jump adds exactly the impulse to the horizontal momentum; with the flat foot held,
    the impulse plus the ground's horizontal impulse on the heel, and the held points end at rest."""
    from gaitforge.control.execution import push_free_jump
    from gaitforge.control.sequence_execution import pushed_velocity
    from gaitforge.walking.formulation_general import held_impact

    model = seven[0]
    ph = walker.controller.gait.phases[0]
    k = len(ph.t) // 2
    q, v = ph.q[k], ph.v[k]
    p0 = _momentum_x(model, q, v)
    assert _momentum_x(model, q, push_free_jump(model, q, v, 3.0)) - p0 == pytest.approx(3.0, abs=1e-5)
    v_plus = pushed_velocity(model, q, v, 3.0, ph.contacts)
    imp = np.asarray(held_impact(model, q, push_free_jump(model, q, v, 3.0), list(ph.contacts))[1], float).ravel()
    rows = list(held_rows(model, ph.contacts))
    ground_x = sum(imp[j] for j, r in enumerate(rows) if r % 2 == 0)
    assert _momentum_x(model, q, v_plus) - p0 == pytest.approx(3.0 + ground_x, abs=1e-5)
    assert abs(ground_x) > 1e-2  # far above the tolerance: the check above tells the two apart
    J = np.asarray(mb.contact_jacobian(model, q, list(ph.contacts)), float)[rows]
    assert np.max(np.abs(J @ v_plus)) < 1e-9


def test_push_is_placed_in_the_planned_swing_and_heel_strike(seven, walker):
    from gaitforge.control.sequence_execution import push_phase

    gait = walker.controller.gait
    assert [p.name for p in gait.phases] == ["flat foot", "toe", "heel strike", "heel"]
    i, t = push_phase(seven[0], gait, Push(1.0, 0, 0.5))
    assert i == 0 and t == pytest.approx(0.5 * (gait.phases[0].duration + gait.phases[1].duration))
    i, t = push_phase(seven[0], gait, Push(1.0, 0, 0.99))
    assert i == 1 and 0 < t < gait.phases[1].duration
    i, t = push_phase(seven[0], gait, Push(1.0, 0, 0.5, "double"))
    assert i == 2 and t == pytest.approx(0.5 * gait.phases[2].duration)


def test_a_forward_push_is_recovered_and_a_backward_one_is_not(walker):
    """3.5 N·s forward at mid swing of step 1 is walked off over two more steps; 2 N·s backward
    slides the flat foot at once (docs/feet_execution.md, "Robustness margins")."""
    from gaitforge.control.robustness import survives_push

    back = walker.walk(3, push=Push(-2.0, 0))
    assert back.fell and "step 1" in back.fall_reason and back.steps_completed == 0
    assert not survives_push(walker, -2.0, step=0, recover=2)
    assert survives_push(walker, 3.5, step=0, recover=2)


def test_mass_error_is_in_the_plant_only(seven, walker):
    """The scaled plant weighs 1.1 x the model's sum of masses; the law's torque is the nominal
    one, the kernel's accelerations are the plant's."""
    from gaitforge.control.loop import scaled_masses
    from gaitforge.control.sequence_controller import SequenceController

    model, limit = seven
    assert model.total_mass == pytest.approx(SEVEN_MASS)
    heavy = scaled_masses(model, 1.1)
    assert heavy.total_mass == pytest.approx(1.1 * SEVEN_MASS)
    c = walker.controller
    other = SequenceController(c.gait, model, c.options, limit, c.memo, plant=heavy)
    ph = c.gait.phases[0]
    pts = np.asarray(mb.contact_points(model, ph.q[0]), float)
    anchors = np.concatenate([pts[model.contact_names.index(p)] for p in ph.contacts])
    a, b = c.phase_loop(0, anchors), other.phase_loop(0, anchors)
    q, v = ph.q[3], ph.v[3]
    u = a.control(ph.t[3], q, v)
    assert np.allclose(b.control(ph.t[3], q, v), u)
    qa, qb = a(q, v, u)[0], b(q, v, u)[0]
    assert np.max(np.abs(qa - qb)) > 1e-3
    assert np.allclose(qb, np.asarray(other.laws[0].plant(q, v, u, anchors)[0], float).ravel())


def test_mass_errors_heavier_falls_lighter_walks(walker):
    heavy = walker.walk(2, mass_scale=1.05)
    assert heavy.fell and heavy.steps_completed == 0
    assert not walker.walk(2, mass_scale=0.95).fell


def test_ground_step_down_is_walked_and_the_foot_lands_on_it(walker):
    """A 5 mm step down a quarter step ahead of the stance toe of step 2: the foot that lands
    beyond it touches down 5 mm lower (the contact events use the ground's height), and the
    biped walks on."""
    from gaitforge.control.robustness import ground_with_step

    ground = ground_with_step(walker, -0.005, 1)
    assert ground is not None and ground.height(ground.steps[0][0] + 1e-9) == -0.005
    res = walker.walk(3, ground=ground)
    assert not res.fell, res.fall_reason
    assert res.steps[1].anchor[1] == pytest.approx(0.0, abs=1e-6)
    assert res.steps[2].anchor[1] == pytest.approx(-0.005, abs=1e-4)


def test_walk_solved_30_needs_the_two_feet_regularisation(seven):
    """The 30 m/min optimum of ``gaitforge walk`` falls in the heel pivot of step 1 with ε = 0.03
    in its heel strike, and walks with the default (docs/feet_execution.md)."""
    from gaitforge.control.sequence_controller import SequenceLawOptions
    from gaitforge.control.sequence_execution import execute_sequence_gait

    gait = _gait("gait_seven30_walk.json")
    old = execute_sequence_gait(gait, seven[0], 1, torque_limit=seven[1], record=False,
                                law=SequenceLawOptions(regularisation_over=None))
    assert old.fell and "heel phase of step 1" in old.fall_reason
    new = execute_sequence_gait(gait, seven[0], 1, torque_limit=seven[1], record=False)
    assert not new.fell, new.fall_reason


def test_bisection_probe_budget():
    from gaitforge.control.robustness import bisect

    calls = []

    def passes(x):
        calls.append(x)
        return x < 1.3

    assert bisect(passes, 5.0, 0.01) == pytest.approx(1.3, abs=0.01)
    calls.clear()
    got = bisect(passes, 5.0, 0.01, probes=3, check_lo=False)
    assert len(calls) == 3 and got in calls and got < 1.3 and got > 0.5
    assert np.isnan(bisect(lambda x: False, 5.0, 0.1))


def _cli(capsys, *argv):
    from gaitforge.cli import main

    rc = main(["execute", str(DATA / "gait_seven12.json"), "--model", SEVEN_TOML, "--no-multipliers", "--json",
               *argv])
    out = capsys.readouterr()
    return rc, out


def test_cli_perturbations_on_a_heel_toe_file(capsys):
    rc, out = _cli(capsys, "--steps", "1", "--push=-2@1")
    d = json.loads(out.out)
    assert rc == 1 and d["fell"] and "flat foot phase of step 1" in d["fall_reason"]
    rc, out = _cli(capsys, "--steps", "1", "--mass-error", "0.05")
    assert rc == 1 and json.loads(out.out)["fell"]
    rc, out = _cli(capsys, "--steps", "1", "--animation", "x.gif")
    assert rc == 2 and "--animation" in out.err and len(out.err.strip().splitlines()) == 1


def test_cli_robustness_on_a_heel_toe_file_has_the_five_link_keys(capsys, monkeypatch):
    """``--robustness`` on a heel-toe file reports the five-link's keys; here with no probe
    beyond the shared unperturbed run (each margin then 0, the largest value known to pass)."""
    from dataclasses import fields

    import gaitforge.control.robustness as robustness

    real = robustness.walker_margins
    monkeypatch.setattr(robustness, "walker_margins", lambda w, **kw: real(w, step=0, recover=1, probes=0))
    rc, out = _cli(capsys, "--steps", "1", "--robustness")
    assert rc == 0, out.err
    r = json.loads(out.out)["robustness"]
    assert set(r) == {f.name for f in fields(robustness.Margins)}
    assert r["push_forward"] == 0.0 and r["mass_lighter"] == 0.0 and r["settings"]["probes"] == 0


def test_report_margin_table_and_text_read_the_margins():
    from gaitforge.control.robustness import Margins
    from gaitforge.reproduce import feet

    m = Margins(2.5, 0.0, 1.25, float("nan"), 0.005, 0.01, 0.025, 0.05, dict(step=1, recover=3, probes=3)).as_dict()
    table = feet._margin_table("seven-link 12 m/min", m)
    assert table.rows == [["seven-link 12 m/min", 2.5, 0.0, 1.25, m["push_double_backward"], 0.005, 0.01, 0.025,
                           0.05]]
    text = feet._margin_text(m)
    assert "at most 3 runs" in text and "step 2" in text and "3 further" in text


def test_the_feet_page_says_where_the_optima_leave_their_heel_on_the_edge():
    """docs/feet_execution.md's "What does not work yet" lines (docs/make_feet_execution.py's
    contact_load_lines, from the saved optima's knots) are on the page, and say what the
    section concludes from them: each heel pivot ends with the heel nearly unloaded and on the
    walking problem's friction cone (0.8)."""
    from doc_numbers import docs_script

    mf = docs_script("make_feet_execution")
    page = (Path(__file__).parents[2] / "docs" / "feet_execution.md").read_text()
    for line in mf.contact_load_lines():
        assert line in page
    for name in mf.MARGIN_GAITS.values():
        heel = next(p for p in json.loads((DATA / name).read_text())["phases"] if p["contacts"] == ["heel2"])
        f = np.asarray(heel["forces"], float)[-1]
        assert f[1] < 0.1 * 9.81 * SEVEN_MASS and abs(f[0]) / f[1] > 0.79
