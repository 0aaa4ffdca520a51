"""Model files: every built-in round-trips, the shipped examples load and equal the built-ins."""

import dataclasses
import io
import json
import tomllib
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.modelfile import (
    Bounds,
    MultibodyDescription,
    builtin_models,
    dump_model,
    example_path,
    load_model,
    loads_model,
    resolve_multibody_model,
    walking_bound_overrides,
)
from gaitforge.models import compass_gait, five_link, seven_link

BUILTINS = sorted(builtin_models())


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_round_trip(name, tmp_path):
    original = load_model(name)
    path = tmp_path / f"{name}.toml"
    path.write_text(dump_model(original))
    again = load_model(str(path))
    assert again == original
    assert dump_model(again) == dump_model(original)  # the text is a fixed point too


@pytest.mark.parametrize("name, overrides", [
    ("two-link", {"k_o": 123.0, "mass_layout": "rod", "alpha": 0.3}),
    ("four-link", {"m2": 11.5, "b": 0.125, "spring_layout": "grounded"}),
    ("five_link", {"thigh_mass": 8.25, "torso_com": 0.3, "gravity": 0.0}),
    ("seven_link", {"foot_length": 0.25, "shank_radius": 0.04}),
    ("compass_gait", {"hip_mass": 1e-3, "leg_length": 0.8}),
])
def test_round_trip_with_changed_parameters(name, overrides, tmp_path):
    original = load_model(name, overrides)
    assert original != load_model(name)
    path = tmp_path / "m.toml"
    path.write_text(dump_model(original))
    assert load_model(str(path)) == original


def test_round_trip_bounds_walking_and_odd_joints(tmp_path):
    """Prismatic joint with a tilted axis, a joint angle, quoted names, bounds and hints."""
    b = mb.ModelBuilder("odd \"model\"", gravity=3.5)
    b.body("base", None, "floating", ("th", "px", "py"), mass=2.0, com=(0.1, 0.2), inertia=0.3)
    b.body("slider", "base", "prismatic", ("s",), mass=1.0, inertia=0.01, position=(0.5, -0.1),
           angle=0.25, axis=(0.6, 0.8), actuated=True)
    b.body("weld", "slider", "fixed", mass=0.5, inertia=1e-4, com=(1e-9, -2.0))
    b.contact("tip point", "weld", (0.0, -0.3))
    desc = MultibodyDescription(b.build(), Bounds({"s": 40.0}, {"s": (-0.2, 0.3), "th": (-1.0, 1.0)}),
                                {"speed": 20.0, "liftoff": False}, "a line with \\ and \t")
    path = tmp_path / "odd.toml"
    path.write_text(dump_model(desc))
    assert load_model(str(path)) == desc


def _random_states(model, n=5, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, size=(n, model.nq))


@pytest.mark.parametrize("name, builtin", [("compass_gait", compass_gait), ("seven_link", seven_link),
                                           ("five_link", five_link)])
def test_example_multibody_equals_builtin(name, builtin):
    ex = load_model(f"examples/{name}.toml").model
    ref = builtin()
    assert (ex.name, ex.body_names, ex.parent_index, ex.joint_names, ex.actuated_names, ex.contact_names) == \
           (ref.name, ref.body_names, ref.parent_index, ref.joint_names, ref.actuated_names, ref.contact_names)
    # The files write decimal values (0.15 for 0.2 - 0.05) and the shape formula instead of the
    # builtins' arithmetic, so equality holds to rounding: 1e-12 relative.
    for q in _random_states(ex):
        np.testing.assert_allclose(mb.mass_matrix(ex, q), mb.mass_matrix(ref, q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(mb.gravity_forces(ex, q), mb.gravity_forces(ref, q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(mb.contact_points(ex, q), mb.contact_points(ref, q), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_example_oscillation_equals_builtin(name):
    assert load_model(f"examples/{name}.toml") == load_model(name.replace("_", "-"))


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_example_oscillation_solves_through_cli(name):
    code, out, err = run(["natural", f"examples/{name}.toml", "--json"])
    assert code == 0 and err == ""
    from_file = json.loads(out)
    code, out, _ = run(["natural", name.replace("_", "-"), "--json"])
    builtin = json.loads(out)
    assert from_file["omega_n"] == builtin["omega_n"] and np.isfinite(from_file["omega_n"])


def test_edited_file_changes_the_result(tmp_path):
    text = example_path("two_link.toml").read_text().replace("k_o = 50.0", "k_o = 200.0")
    path = tmp_path / "stiff.toml"
    path.write_text(text)
    _, out, _ = run(["natural", str(path), "--json"])
    _, ref, _ = run(["natural", "two-link", "--json", "--set", "k_o=200"])
    assert json.loads(out)["omega_n"] == json.loads(ref)["omega_n"]
    _, soft, _ = run(["natural", "two-link", "--json"])
    assert json.loads(out)["omega_n"] > json.loads(soft)["omega_n"]


def test_file_with_set_override(tmp_path):
    code, out, _ = run(["natural", "examples/four_link.toml", "--json", "--set", "m2=10"])
    _, ref, _ = run(["natural", "four-link", "--json", "--set", "m2=10"])
    assert code == 0 and json.loads(out)["omega_n"] == json.loads(ref)["omega_n"]


def test_models_list_and_show(tmp_path):
    code, out, err = run(["models"])
    assert code == 0 and err == ""
    for name in BUILTINS:
        assert name in out
    assert "examples/seven_link.toml" in out
    code, out, _ = run(["models", "--json"])
    d = json.loads(out)
    assert {r["name"] for r in d["models"]} == set(BUILTINS)
    five = next(r for r in d["models"] if r["name"] == "five_link")
    assert five["parameters"]["total_mass_kg"] == 42.0 and five["parameters"]["nq"] == 7
    for name in BUILTINS:
        code, text, _ = run(["models", "--show", name])
        assert code == 0
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        assert load_model(str(path)) == load_model(name)
        code, out, _ = run(["models", "--show", name, "--json"])
        assert json.loads(out)["toml"] == text


def test_show_edit_load_back(tmp_path):
    """The documented workflow: print a built-in, edit a mass, load it where a name goes."""
    _, text, _ = run(["models", "--show", "five_link"])
    doc = tomllib.loads(text)
    assert [b["mass"] for b in doc["body"]] == [20.0, 7.0, 4.0, 7.0, 4.0]
    path = tmp_path / "heavy.toml"
    path.write_text(text.replace("mass = 20.0", "mass = 30.0", 1))
    heavy = resolve_multibody_model(str(path)).model
    assert heavy.total_mass == 52.0
    # --show writes explicit inertias, so the edit changes the mass alone
    ref = five_link()
    torso = dataclasses.replace(ref.bodies[0], mass=30.0)
    assert heavy == dataclasses.replace(ref, bodies=(torso,) + ref.bodies[1:])
    # the shipped example gives shapes instead, so there an edited mass moves the inertia too
    path.write_text(example_path("five_link.toml").read_text().replace("mass = 20.0", "mass = 30.0", 1))
    heavy = resolve_multibody_model(str(path)).model
    assert heavy.bodies[0].inertia == pytest.approx(five_link(torso_mass=30.0).bodies[0].inertia, rel=1e-15)


def test_multibody_file_overrides():
    d = load_model("examples/five_link.toml", {"torso.mass": 25.0, "thigh1.radius": 0.1, "friction": 0.5})
    ref = five_link(torso_mass=25.0)
    assert d.model.bodies[0] == ref.bodies[0]
    assert d.model.bodies[1].inertia == pytest.approx(mb.ellipsoid_inertia(7.0, 0.5, 0.1), rel=1e-15)
    assert d.walking["friction"] == 0.5
    with pytest.raises(InputError, match="five_link.toml: override torso.mas: unknown body field 'mas'"):
        load_model("examples/five_link.toml", {"torso.mas": 1.0})


def test_walking_bound_overrides_of_five_link_example():
    d = resolve_multibody_model("examples/five_link.toml")
    out = walking_bound_overrides(d, "five_link.toml")
    assert out == {"hip_torque": 200.0, "knee_torque": 200.0, "torso_min": -0.8, "torso_max": 0.8,
                   "hip_min": -1.6, "hip_max": 1.6, "knee_min": -2.5, "knee_max": 0.0,
                   "friction": 0.8}
    from gaitforge.walking.problem import WalkingBounds
    WalkingBounds(**out)  # every key is a field the walking problem accepts
    with pytest.raises(InputError, match="bounds.range.a1: the walking problem has no range"):
        walking_bound_overrides(resolve_multibody_model("examples/seven_link.toml"))


def test_family_mismatch_is_one_line():
    code, _, err = run(["natural", "examples/seven_link.toml"])
    assert code == 2 and err.count("\n") == 1 and "is a multibody model" in err
    with pytest.raises(InputError, match="is an oscillation model"):
        resolve_multibody_model("examples/two_link.toml")
    with pytest.raises(InputError, match="unknown model 'walker'"):
        resolve_multibody_model("walker")


def test_loads_model_names_its_source():
    with pytest.raises(InputError, match=r"^paste: malformed TOML: .*line 1, column"):
        loads_model("[model\n", "paste")


def test_require_walkable():
    from gaitforge.modelfile import require_walkable

    require_walkable(resolve_multibody_model("examples/five_link.toml"))
    require_walkable(resolve_multibody_model("five_link", {"torso_mass": 25.0, "thigh_radius": 0.1}))
    with pytest.raises(InputError, match=r"^s\.toml: the walking problem needs the five-link kinematics: bodies"):
        require_walkable(resolve_multibody_model("seven_link"), "s.toml")
    with pytest.raises(InputError, match=r"body 'shank1' must hang from 'thigh1' by an actuated revolute joint"):
        require_walkable(resolve_multibody_model("five_link", {"thigh_length": 0.6}))
