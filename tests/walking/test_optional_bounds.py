"""The walking problem's optional touchdown and clearance bounds (``WalkingBounds``): off by
default they change neither the NLP nor any stored key; on, they hold at the optimum, checked on
the re-simulated swing foot (gaitforge.control.landing_check), not on the collocation variables."""

import io
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from gaitforge.cache import canonical_json
from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.walking.gait import WalkingNLP
from gaitforge.walking.optional_bounds import OPTIONAL, bounds_off, has_optional
from gaitforge.walking.problem import GaitProblem, WalkingBounds

NEW_LABELS = ("swing knee speed at strike", "stance friction margin at strike")
ON = dict(touchdown_speed_min=0.05, swing_knee_speed_max=10.0, swing_clearance_min=0.002,
          touchdown_friction_margin=0.1)


def _rows(tr, label):
    return [i for i, lab in enumerate(tr.g_labels) if lab == label]


def test_off_by_default_the_nlp_has_no_new_rows_and_the_old_bounds_are_zero():
    off = WalkingNLP(GaitProblem(speed=12), nodes=(4, 2)).tr
    on = WalkingNLP(GaitProblem(speed=12, bounds=WalkingBounds(**ON)), nodes=(4, 2)).tr
    assert not any(lab in NEW_LABELS for lab in off.g_labels)
    assert on.n_g == off.n_g + 1 + 2 and on.n_w == off.n_w  # knee row, two cone rows; no variables
    ground = _rows(off, "swing foot above ground")
    strike = _rows(off, "swing foot descends at strike")
    assert len(ground) == 3 and np.all(off.lbg[ground] == 0.0) and np.all(off.ubg[strike] == 0.0)
    # on: the clearance profile 4 tau (1 - tau) at the three interior knots, the descent bound
    assert on.lbg[_rows(on, "swing foot above ground")] == pytest.approx(0.002 * np.array([0.75, 1.0, 0.75]))
    assert on.ubg[_rows(on, "swing foot descends at strike")] == pytest.approx([-0.05])
    assert on.ubg[_rows(on, "swing knee speed at strike")] == pytest.approx([10.0])


def test_the_explicit_formulation_bounds_its_stance_force_at_strike_too():
    # the explicit contact dynamics give the force from the state and torque (no force variable)
    off = WalkingNLP(GaitProblem(speed=12, formulation="full-explicit"), nodes=(1, 1)).tr
    on = WalkingNLP(GaitProblem(speed=12, formulation="full-explicit", bounds=WalkingBounds(**ON)), nodes=(1, 1)).tr
    assert on.n_g == off.n_g + 3 and len(_rows(on, "stance friction margin at strike")) == 2


def test_off_by_default_the_keys_do_not_change():
    # the cache and stored-start keys hash the dataclass fields: the optional ones are left out
    # while off, so every key stored before they existed stays valid
    text = canonical_json(WalkingBounds())
    assert not any(name in text for name in OPTIONAL)
    assert "touchdown_speed_min" in canonical_json(WalkingBounds(touchdown_speed_min=0.1))
    assert not has_optional(WalkingBounds()) and has_optional(WalkingBounds(swing_clearance_min=0.001))
    assert bounds_off(WalkingBounds(**ON, hip_torque=150.0)) == WalkingBounds(hip_torque=150.0)
    assert WalkingBounds(swing_knee_speed_max=float("inf")) == WalkingBounds()


@pytest.mark.parametrize("name, value, words", [
    ("touchdown_speed_min", -0.1, "touchdown_speed_min must lie in [0, 2.0)"),
    ("swing_clearance_min", 0.5, "swing_clearance_min must lie in [0, 0.2)"),
    ("swing_knee_speed_max", 20.0, "swing_knee_speed_max must lie in (0, 15.0]"),
    ("touchdown_friction_margin", 1.0, "touchdown_friction_margin must lie in [0, 1)"),
])
def test_bad_values_are_one_line_and_exit_2(name, value, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        WalkingBounds(**{name: value})
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["walk", "--no-cache", "--set", f"{name}={value}"])
    assert code == 2 and words in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1


def test_a_friction_margin_needs_a_cone():
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["walk", "--no-cache", "--no-friction-cone", "--set", "touchdown_friction_margin=0.1"])
    assert code == 2 and "needs a friction cone" in err.getvalue()
