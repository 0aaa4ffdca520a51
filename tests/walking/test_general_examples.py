"""Example bipeds on the general walking path: URDF five-link, RABBIT-like, compass, seven-link."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.general_gait import nlp_for
from gaitforge.walking.guess_ik import ik_guess

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "src" / "gaitforge" / "examples"


def _walk(*args):
    out = subprocess.run([sys.executable, "-m", "gaitforge", "walk", *args, "--json"], capture_output=True,
                         text=True, env={"PYTHONPATH": str(ROOT / "src"), "OPENBLAS_NUM_THREADS": "1"})
    return out.returncode, (json.loads(out.stdout) if out.stdout.strip().startswith("{") else None), out.stderr


def _solve(spec, **kw):
    pr = problem_from_description(resolve_multibody_model(str(spec)), {}, nodes=(10, 4), **kw)
    nlp = nlp_for(pr)
    return nlp.solve(pr, nlp.guess(pr, 0.125))


def test_urdf_five_link_walks_the_same_gait():
    """The URDF import and the hand-written TOML of Table 1 give the same 12 m/min optimum."""
    a = _solve(EXAMPLES / "five_link_urdf.toml", speed=12.0)
    b = _solve(EXAMPLES / "five_link.toml", speed=12.0)
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, rel=1e-7)
    assert a.step_length == pytest.approx(b.step_length, rel=1e-6)


def test_rabbit_single_support_fixed_step(tmp_path):
    """Kelly (2017)'s RABBIT-like problem: step 0.4 m in 0.6 s, no ankle torque, |u| <= 100 N m.
    The optimum keeps clear of the knee ranges the file adds (Kelly states none): every knot's
    knee angle is strictly inside [-2.5, 0] rad, so those bounds are inactive."""
    save = tmp_path / "rabbit.json"
    code, d, err = _walk("--model", str(EXAMPLES / "rabbit.toml"), "--save", str(save))
    assert code == 0, err
    model = resolve_multibody_model(str(EXAMPLES / "rabbit.toml"))
    lo, hi = model.bounds.range["k1"]
    assert (lo, hi) == model.bounds.range["k2"] == (-2.5, 0.0)
    knees = np.vstack([np.array(p["q"])[:, [model.model.coordinate_index(c) for c in ("k1", "k2")]]
                       for p in json.loads(save.read_text())["phases"]])
    assert knees.min() > lo + 0.05 and knees.max() < hi - 0.05
    assert d["step_length"] == pytest.approx(0.4) and d["step_time"] == pytest.approx(0.6)
    assert d["mesh_converged"] and d["resim_error"] < 1e-3 and d["max_violation"] < 1e-5
    assert [p["name"] for p in d["phases"]] == ["single support"]
    assert d["integral_u2"] == pytest.approx(d["cost_per_m"] * 0.4, rel=1e-9)
    assert 0 < d["cost_of_transport"] < 1


def test_compass_cli_slope_and_unwalkable_model(tmp_path):
    code, d, err = _walk("--model", str(EXAMPLES / "compass_gait.toml"), "--speed", "30", "--slope", "-0.01")
    assert code == 0, err
    assert d["sequence"] == "instantaneous transfer" and d["slope_rad"] == -0.01 and d["integral_u2"] < 5
    one_leg = tmp_path / "one_leg.toml"
    one_leg.write_text('[model]\nfamily = "multibody"\nname = "hopper"\nactuated = ["h"]\n'
                       '[[body]]\nname = "b"\njoint = "floating"\ncoordinates = ["phi", "x", "y"]\nmass = 5.0\n'
                       'inertia = 0.1\n[[body]]\nname = "leg"\nparent = "b"\njoint = "revolute"\n'
                       'coordinates = ["h"]\nmass = 1.0\ninertia = 0.01\n'
                       '[[contact]]\nname = "foot"\nbody = "leg"\nposition = [0.0, -0.6]\n')
    code, d, err = _walk("--model", str(one_leg))
    assert code == 2 and "two legs" in err and len(err.strip().splitlines()) == 1


def test_seven_link_ik_guess_holds_the_flat_foot():
    """The numerical IK guess puts heel and toe of the stance foot on the ground in the flat-foot
    phase and to within 10 micrometres (the damped least squares trades 1e-3 of regularisation)."""
    from gaitforge import multibody as mb

    pr = problem_from_description(resolve_multibody_model(str(EXAMPLES / "seven_link.toml")), {}, speed=12.0)
    nlp = nlp_for(pr)
    p, xs, us = ik_guess(nlp.form, 0.3)
    m = pr.model
    for x in xs[0]:
        pts = np.asarray(mb.contact_points(m, x[: m.nq]))
        for c in ("heel1", "toe1"):
            k = m.contact_names.index(c)
            assert abs(pts[k, 1]) < 1e-5 and abs(pts[k, 0] - p[nlp.form.layout.anchors[0][c]]) < 1e-5


@pytest.mark.slow
def test_seven_link_walks_heel_toe_from_the_cli():
    """The issue's command: heel-toe phases, mesh-converged, re-simulated, durations in the JSON."""
    code, d, err = _walk("--model", str(EXAMPLES / "seven_link.toml"), "--speed", "12")
    assert code == 0, err
    assert [p["name"] for p in d["phases"]] == ["flat foot", "toe", "heel strike", "heel"]
    assert d["mesh_converged"] and np.isfinite(d["resim_error"])
    assert sum(p["duration_s"] for p in d["phases"]) == pytest.approx(d["step_time"], rel=1e-9)
