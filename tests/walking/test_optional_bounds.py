"""The walking problem's optional touchdown and clearance bounds (``WalkingBounds``): off by
default they change neither the NLP nor any stored key; on, they hold at the optimum, checked on
the re-simulated swing foot (gaitforge.control.landing_check), not on the collocation variables."""

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from gaitforge.cache import canonical_json
from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.walking.gait import WalkingNLP
from gaitforge.walking.optional_bounds import OPTIONAL, bounds_off, has_optional
from gaitforge.walking.problem import GaitProblem, WalkingBounds

NEW_LABELS = ("swing knee speed at strike", "stance friction margin at strike", "rear foot's heel-strike impulse")
ON = dict(touchdown_speed_min=0.05, swing_knee_speed_max=10.0, swing_clearance_min=0.002,
          touchdown_friction_margin=0.1, rear_impulse_min=0.2)


def _rows(tr, label):
    return [i for i, lab in enumerate(tr.g_labels) if lab == label]


def test_off_by_default_the_nlp_has_no_new_rows_and_the_old_bounds_are_zero():
    off = WalkingNLP(GaitProblem(speed=12), nodes=(4, 2)).tr
    on = WalkingNLP(GaitProblem(speed=12, bounds=WalkingBounds(**ON)), nodes=(4, 2)).tr
    assert not any(lab in NEW_LABELS for lab in off.g_labels)
    assert on.n_g == off.n_g + 1 + 2 + 1 and on.n_w == off.n_w  # knee, two cone rows, impulse; no variables
    ground = _rows(off, "swing foot above ground")
    strike = _rows(off, "swing foot descends at strike")
    assert len(ground) == 3 and np.all(off.lbg[ground] == 0.0) and np.all(off.ubg[strike] == 0.0)
    # on: the clearance profile 4 tau (1 - tau) at the three interior knots, the descent bound
    assert on.lbg[_rows(on, "swing foot above ground")] == pytest.approx(0.002 * np.array([0.75, 1.0, 0.75]))
    assert on.ubg[_rows(on, "swing foot descends at strike")] == pytest.approx([-0.05])
    assert on.ubg[_rows(on, "swing knee speed at strike")] == pytest.approx([10.0])
    assert on.lbg[_rows(on, "rear foot's heel-strike impulse")] == pytest.approx([0.2])


def _boundary_rows(bounds, implicit):
    """The junction rows of the full formulation on symbolic knots (no NLP built)."""
    import casadi as ca

    from gaitforge.models import five_link
    from gaitforge.walking.collocate import Trajectory
    from gaitforge.walking.formulation_full import FullFormulation

    form = FullFormulation(five_link(), GaitProblem(speed=12, bounds=bounds), (2, 1), implicit=implicit)
    trajs = [Trajectory([ca.SX.sym(f"x{i}{k}", 14) for k in range(n + 1)],
                        [ca.SX.sym(f"u{i}{k}", 4) for k in range(n + 1)], 1.0,
                        [ca.SX.sym(f"z{i}{k}", 7 + 2 * (i + 1)) for k in range(n + 1)]) for i, n in enumerate((2, 1))]
    return {b.label: b.expr.numel() for b in form.boundary(trajs, ca.SX.sym("p", 2), ca.SX.sym("s", 2))}


@pytest.mark.parametrize("implicit", [True, False])
def test_the_bounds_add_their_rows_in_both_full_formulations(implicit):
    # explicit dynamics give the stance force from the state and torque (no force variable)
    off, on = _boundary_rows(WalkingBounds(), implicit), _boundary_rows(WalkingBounds(**ON), implicit)
    assert set(on) - set(off) == set(NEW_LABELS) and not set(off) & set(NEW_LABELS)
    assert on["stance friction margin at strike"] == 2 and on["swing knee speed at strike"] == 1
    assert all(on[k] == n for k, n in off.items())


def test_off_by_default_the_keys_do_not_change():
    # the cache and stored-start keys hash the dataclass fields: the optional ones are left out
    # while off, so every key stored before they existed stays valid
    text = canonical_json(WalkingBounds())
    assert not any(name in text for name in OPTIONAL)
    assert "touchdown_speed_min" in canonical_json(WalkingBounds(touchdown_speed_min=0.1))
    assert not has_optional(WalkingBounds()) and has_optional(WalkingBounds(swing_clearance_min=0.001))
    assert bounds_off(WalkingBounds(**ON, hip_torque=150.0)) == WalkingBounds(hip_torque=150.0)
    assert WalkingBounds(swing_knee_speed_max=float("inf")) == WalkingBounds()


def test_off_by_default_the_general_problem_keys_do_not_change():
    from gaitforge.models import five_link
    from gaitforge.walking.biped import default_sequence
    from gaitforge.walking.formulation_general import GeneralProblem
    from gaitforge.walking.general_starts import structure_parts

    m = five_link()
    pr = GeneralProblem(m, default_sequence(m), speed=12.0, nodes=(10, 4))
    off = canonical_json(structure_parts(pr, (10, 4)))
    on = canonical_json(structure_parts(pr.with_(swing_clearance_min=0.001), (10, 4)))
    assert "swing_clearance_min" not in off and "touchdown_speed_min" not in off and "swing_clearance_min" in on
    with pytest.raises(InputError, match=r"touchdown_speed_min must lie in \[0, 2.0\)"):
        pr.with_(touchdown_speed_min=-1.0)


@pytest.mark.parametrize("name, value, words", [
    ("touchdown_speed_min", -0.1, "touchdown_speed_min must lie in [0, 2.0)"),
    ("swing_clearance_min", 0.5, "swing_clearance_min must lie in [0, 0.2)"),
    ("swing_knee_speed_max", 20.0, "swing_knee_speed_max must lie in (0, 15.0]"),
    ("touchdown_friction_margin", 1.0, "touchdown_friction_margin must lie in [0, 1)"),
    ("rear_impulse_min", 50.0, "rear_impulse_min must lie in [0, 40.0)"),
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


@pytest.mark.slow  # two searches from the default guesses (5 s idle, 40 s on a loaded machine)
def test_the_general_transcription_has_the_same_optimum_under_the_same_bounds():
    """At 12 m/min on the (10, 4) mesh with a 2 mm clearance profile, the general transcription
    (formulation_general.py) finds the optimum of the hand-written five-link one to 1e-4
    relative, as it does without them (tests/walking/test_general_formulation.py)."""
    from gaitforge.models import five_link
    from gaitforge.walking.biped import JointLimits, default_sequence
    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.formulation_general import GeneralProblem
    from gaitforge.walking.general_gait import nlp_for

    bounds = dict(swing_clearance_min=0.002)
    ref = multistart(GaitProblem(speed=12.0, bounds=WalkingBounds(**bounds)), (10, 4), stop_on_first=True)
    m = five_link()
    limits = JointLimits({"phi": (-0.8, 0.8), "h1": (-1.6, 1.6), "h2": (-1.6, 1.6), "k1": (-2.5, 0.0),
                          "k2": (-2.5, 0.0)})
    pr = GeneralProblem(m, default_sequence(m), speed=12.0, limits=limits, r_max=0.999, r_min=0.55,
                        nodes=(10, 4), **bounds)
    nlp = nlp_for(pr)
    sol = nlp.solve(pr, nlp.guess(pr, 0.125))
    assert ref.success and sol.success
    assert sol.objective == pytest.approx(ref.cost_per_m, rel=1e-4)
    assert sol.step_length == pytest.approx(ref.step_length, rel=1e-3)
    free = multistart(GaitProblem(speed=12.0), (10, 4), stop_on_first=True)
    assert ref.cost_per_m > free.cost_per_m * (1 + 1e-3)  # the bounds are active


def test_a_model_files_walking_table_sets_them(tmp_path):
    from gaitforge.modelfile import resolve_multibody_model, walking_bound_overrides

    src = Path(__file__).resolve().parents[2] / "src" / "gaitforge" / "examples" / "five_link.toml"
    text = src.read_text().replace("[walking]\n", "[walking]\ntouchdown_speed_min = 0.1\nswing_clearance_min = 0.002\n"
                                   "swing_knee_speed_max = 12.0\nrear_impulse_min = 0.05\n"
                                   "touchdown_friction_margin = 0.1\n", 1)
    path = tmp_path / "five.toml"
    path.write_text(text)
    b = WalkingBounds(**walking_bound_overrides(resolve_multibody_model(str(path)), str(path)))
    assert (b.touchdown_speed_min, b.swing_clearance_min, b.swing_knee_speed_max, b.rear_impulse_min,
            b.touchdown_friction_margin) == (0.1, 0.002, 12.0, 0.05, 0.1)
