"""Every validation rule of a model file gives ONE line naming the file, the field and the rule."""

import copy
import io
import tomllib
from contextlib import redirect_stderr, redirect_stdout

import pytest
from tomli_w import dumps

from gaitforge.cli import main
from gaitforge.errors import InputError
from gaitforge.modelfile import example_path, load_model

COMPASS = tomllib.loads(example_path("compass_gait.toml").read_text())
SEVEN = tomllib.loads(example_path("seven_link.toml").read_text())
TWO = tomllib.loads(example_path("two_link.toml").read_text())
FOUR = tomllib.loads(example_path("four_link.toml").read_text())


def body(doc, name):
    return next(b for b in doc["body"] if b["name"] == name)


def error_of(tmp_path, doc_or_text, name="my_biped.toml"):
    path = tmp_path / name
    if isinstance(doc_or_text, bytes):
        path.write_bytes(doc_or_text)
    else:
        path.write_text(doc_or_text if isinstance(doc_or_text, str) else dumps(doc_or_text))
    with pytest.raises(InputError) as info:
        load_model(str(path))
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    return msg[len(str(path)) + 2:]


def mutate(base, fn):
    doc = copy.deepcopy(base)
    fn(doc)
    return doc


# (base document, mutation, expected message after "FILE: ")
CASES = {
    "negative mass": (COMPASS, lambda d: body(d, "leg2").update(mass=-7),
                      "body 'leg2': mass must be positive, got -7"),
    "zero mass": (SEVEN, lambda d: body(d, "thigh1").update(mass=0.0),
                  "body 'thigh1': mass must be positive, got 0.0"),
    "nan mass": (COMPASS, lambda d: body(d, "leg1").update(mass=float("nan")),
                 "body 'leg1': mass must be finite, got nan"),
    "infinite com": (COMPASS, lambda d: body(d, "leg1").update(com=[0.0, float("-inf")]),
                     "body 'leg1': com[1] must be finite, got -inf"),
    "string mass": (COMPASS, lambda d: body(d, "hip").update(mass="ten"),
                    "body 'hip': mass must be a number (kg), got 'ten'"),
    "boolean mass": (COMPASS, lambda d: body(d, "hip").update(mass=True),
                     "body 'hip': mass must be a number (kg), got true"),
    "negative inertia": (COMPASS, lambda d: body(d, "hip").pop("shape") and body(d, "hip").update(inertia=-1.0),
                         "body 'hip': inertia must be positive, got -1.0"),
    "negative radius": (SEVEN, lambda d: body(d, "foot2")["shape"].update(radius=-0.03),
                        "body 'foot2': shape.radius must be positive, got -0.03"),
    "shape typo": (SEVEN, lambda d: body(d, "foot2")["shape"].update(lenght=0.2),
                   "body 'foot2': shape: unknown key 'lenght' (did you mean 'length'?)"),
    "inertia and shape": (COMPASS, lambda d: body(d, "leg2").update(inertia=0.2),
                          "body 'leg2': give exactly one of inertia (kg m^2) or shape = { length, radius } (m)"),
    "neither inertia nor shape": (COMPASS, lambda d: body(d, "leg2").pop("shape"),
                                  "body 'leg2': give exactly one of inertia (kg m^2) "
                                  "or shape = { length, radius } (m)"),
    "body key typo": (COMPASS, lambda d: body(d, "leg2").update(mas=5.0),
                      "body 'leg2': unknown key 'mas' (did you mean 'mass'?)"),
    "model key typo": (COMPASS, lambda d: d["model"].update(gravty=9.81),
                       "[model]: unknown key 'gravty' (did you mean 'gravity'?)"),
    "table typo": (COMPASS, lambda d: d.update(contacts=d.pop("contact")),
                   "unknown key 'contacts' (did you mean 'contact'?)"),
    "missing name": (COMPASS, lambda d: body(d, "hip").pop("name"),
                     "body #2: name is required"),
    "missing parent": (SEVEN, lambda d: body(d, "foot1").update(parent="shin1"),
                       "body 'foot1': parent 'shin1' is not a body of the model (bodies: torso, thigh1, shank1, "
                       "thigh2, shank2, foot1, foot2; or 'world')"),
    "removed parent": (SEVEN, lambda d: d["body"].remove(body(d, "thigh2")),
                       "body 'shank2': parent 'thigh2' is not a body of the model (bodies: torso, thigh1, shank1, "
                       "shank2, foot1, foot2; or 'world')"),
    "cycle": (SEVEN, lambda d: body(d, "thigh1").update(parent="shank1"),
              "body 'thigh1': parents form a cycle thigh1 -> shank1 -> thigh1 (the bodies must form a tree "
              "hanging from 'world')"),
    "two roots": (COMPASS, lambda d: body(d, "leg2").update(parent="world", joint="floating",
                                                           coordinates=["a", "b", "c"]),
                  "[[body]]: the bodies must form one connected tree: exactly one body has parent 'world', "
                  "found 2 (leg1, leg2)"),
    "floating below the root": (COMPASS,
                                lambda d: body(d, "leg2").update(joint="floating", coordinates=["a", "b", "c"]),
                                "body 'leg2': a floating joint must attach to 'world', not to 'leg1'"),
    "world is reserved": (COMPASS, lambda d: body(d, "hip").update(name="world"),
                          "body 'world': name 'world' is reserved for the fixed world frame"),
    "duplicate body": (COMPASS, lambda d: body(d, "leg2").update(name="leg1"),
                       "body 'leg1': name is used twice"),
    "unknown joint": (COMPASS, lambda d: body(d, "leg2").update(joint="ball"),
                      "body 'leg2': joint must be one of floating, revolute, prismatic, fixed, got 'ball'"),
    "coordinate count": (COMPASS, lambda d: body(d, "leg2").update(coordinates=["h", "g"]),
                         "body 'leg2': a revolute joint needs 1 coordinate name(s), got 2"),
    "duplicate coordinate": (SEVEN, lambda d: body(d, "shank2").update(coordinates=["k1"]),
                             "body 'shank2': coordinate name 'k1' is used twice"),
    "position not a pair": (COMPASS, lambda d: body(d, "leg2").update(position=[0.0]),
                            "body 'leg2': position must be a pair of numbers [x, y], got [0.0]"),
    "zero prismatic axis": (COMPASS, lambda d: body(d, "leg2").update(joint="prismatic", axis=[0.0, 0.0]),
                            "body 'leg2': axis of a prismatic joint must be non-zero"),
    "contact on a missing body": (COMPASS, lambda d: d["contact"][1].update(body="leg3"),
                                  "contact 'foot2': body 'leg3' is not a body of the model (bodies: leg1, hip, leg2)"),
    "duplicate contact": (COMPASS, lambda d: d["contact"][1].update(name="foot1"),
                          "contact 'foot1': name is used twice"),
    "contact key typo": (COMPASS, lambda d: d["contact"][0].update(positon=[0, 0]),
                         "contact 'foot1': unknown key 'positon' (did you mean 'position'?)"),
    "contact position nan": (COMPASS, lambda d: d["contact"][0].update(position=[float("nan"), 0.0]),
                             "contact 'foot1': position[0] must be finite, got nan"),
    "actuated unknown": (COMPASS, lambda d: d["model"].update(actuated=["h", "knee"]),
                         "[model]: actuated coordinate 'knee' is not a coordinate of the model "
                         "(coordinates: phi, x, y, h)"),
    "actuated part of a floating joint": (COMPASS, lambda d: d["model"].update(actuated=["phi"]),
                                          "body 'leg1': actuate all coordinates of its floating joint "
                                          "or none, got phi"),
    "torque bound on a passive joint": (COMPASS, lambda d: d["bounds"]["torque"].update(phi=10.0),
                                        "bounds.torque.phi: 'phi' is not an actuated coordinate (actuated: h)"),
    "negative torque bound": (COMPASS, lambda d: d["bounds"]["torque"].update(h=-5.0),
                              "bounds.torque.h: torque bound must be positive, got -5.0"),
    "range lower above upper": (SEVEN, lambda d: d["bounds"]["range"].update(k1=[0.0, -2.5]),
                                "bounds.range.k1: lower bound must be below upper bound, got [0.0, -2.5]"),
    "range equal bounds": (SEVEN, lambda d: d["bounds"]["range"].update(k1=[0.5, 0.5]),
                           "bounds.range.k1: lower bound must be below upper bound, got [0.5, 0.5]"),
    "range of an unknown coordinate": (SEVEN, lambda d: d["bounds"]["range"].update(k3=[0.0, 1.0]),
                                       "bounds.range.k3: 'k3' is not a coordinate of the model (coordinates: phi, x, "
                                       "y, h1, k1, h2, k2, a1, a2)"),
    "bounds typo": (SEVEN, lambda d: d["bounds"].update(torques={}),
                    "[bounds]: unknown key 'torques' (did you mean 'torque'?)"),
    "walking typo": (COMPASS, lambda d: d["walking"].update(sped=3.0),
                     "[walking]: unknown key 'sped' (did you mean 'speed'?)"),
    "walking negative speed": (COMPASS, lambda d: d["walking"].update(speed=-3),
                               "[walking]: speed must be positive, got -3"),
    "walking flag not boolean": (COMPASS, lambda d: d["walking"].update(liftoff="yes"),
                                 "[walking]: liftoff must be true or false, got 'yes'"),
    "walking pair order": (COMPASS, lambda d: d["walking"].update(r_min=0.9, r_max=0.5),
                           "[walking]: r_min must be below r_max, got 0.9 >= 0.5"),
    "negative gravity": (COMPASS, lambda d: d["model"].update(gravity=-9.81),
                         "[model]: gravity must not be negative, got -9.81"),
    "no bodies": (COMPASS, lambda d: d.update(body=[]), "[[body]]: the model needs at least one [[body]]"),
    "body not a table": (COMPASS, lambda d: d.update(body=3),
                         "[[body]]: body must be an array of tables [[body]], got 3"),
    "no model table": (COMPASS, lambda d: d.pop("model"),
                       'missing the [model] table (with family = "oscillation" or "multibody")'),
    "unknown family": (COMPASS, lambda d: d["model"].update(family="hexapod"),
                       "[model]: family must be one of oscillation, multibody, got 'hexapod'"),
    "missing family": (COMPASS, lambda d: d["model"].pop("family"), "[model]: family is required"),
    # oscillation family
    "osc negative mass": (TWO, lambda d: d["parameters"].update(m=-1.0),
                          "parameters: parameter m=-1.0 is outside (0, 1000] kg: "
                          "up to a tonne: a legged robot, not a vehicle"),
    "osc eps not below 1": (TWO, lambda d: d["parameters"].update(eps=1.5),
                            "parameters: parameter eps=1.5 is outside (0, 0.5]: "
                            "the contact spring compresses at most half the leg"),
    "osc thigh mass beyond the thigh": (FOUR, lambda d: d["parameters"].update(b=0.75),
                                        "parameters: parameter b=0.75 must not exceed the thigh length l/2=0.5"),
    "osc nan": (FOUR, lambda d: d["parameters"].update(k_o=float("nan")),
                "parameters: k_o must be finite, got nan"),
    "osc wrong type": (FOUR, lambda d: d["parameters"].update(alpha=[0.7]),
                       "parameters: alpha must be a number (rad), got [0.7]"),
    "osc parameter typo": (TWO, lambda d: d["parameters"].update(k_0=50.0),
                           "parameters: unknown key 'k_0' (did you mean 'k_o'?)"),
    "osc four-link symbol in a two-link file": (TWO, lambda d: d["parameters"].update(m2=20.0),
                                                "parameters: unknown key 'm2' (did you mean 'm'?)"),
    "osc layout": (TWO, lambda d: d["parameters"].update(mass_layout="cloud"),
                   "parameters: mass_layout must be one of point, rod, got 'cloud'"),
    "osc unknown kind": (TWO, lambda d: d["model"].update(kind="three-link"),
                         "[model]: kind must be one of two-link, four-link, got 'three-link'"),
    "osc multibody table": (TWO, lambda d: d.update(body=[{"name": "x"}]),
                            "unknown key 'body' (known: model, parameters)"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_rule_gives_one_line(case, tmp_path):
    base, fn, expected = CASES[case]
    assert error_of(tmp_path, mutate(base, fn)) == expected


def test_children_before_parents_are_reordered(tmp_path):
    """File order is free: a body may come before its parent (q follows the tree order)."""
    doc = copy.deepcopy(SEVEN)
    doc["body"] = doc["body"][::-1]
    path = tmp_path / "reversed.toml"
    path.write_text(dumps(doc))
    m = load_model(str(path)).model
    assert m.body_names[0] == "torso" and sorted(m.body_names) == sorted(load_model("seven_link").model.body_names)


@pytest.mark.parametrize("text, expected", [
    ("[model]\nfamily = \"multibody\"\nname = \n", r"malformed TOML: Invalid value \(at line 3, column 8\)"),
    ("[model\n", r"malformed TOML: .*\(at line 1, column 7\)"),
    ("x = 1\nx = 2\n", r"malformed TOML: .*\(at line 2, column 6\)"),
])
def test_malformed_toml_names_line_and_column(text, expected, tmp_path):
    import re

    assert re.fullmatch(expected, error_of(tmp_path, text))


def test_garbage_bytes(tmp_path):
    assert error_of(tmp_path, b"\x89PNG\r\n\x1a\n\x00\xff") == "not UTF-8 text (byte 0x89 at offset 0)"
    assert error_of(tmp_path, b"").startswith("missing the [model] table")
    assert error_of(tmp_path, "[" * 100000).startswith("malformed TOML")


def test_files_that_are_not_there(tmp_path):
    with pytest.raises(InputError, match=r"^missing\.toml: no such file$"):
        load_model("missing.toml")
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(InputError, match=r"dir\.toml: is a directory, not a model file$"):
        load_model(str(tmp_path / "dir.toml"))


def test_cli_reports_file_errors_on_one_line_with_exit_2(tmp_path):
    path = tmp_path / "my_biped.toml"
    path.write_text(dumps(mutate(COMPASS, lambda d: body(d, "leg2").update(mass=-7))))
    for argv in (["models", "--show", str(path)], ["natural", str(path)]):
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(argv)
        assert code == 2 and out.getvalue() == ""
        assert err.getvalue() == f"gaitforge {argv[0]}: error: {path}: body 'leg2': mass must be positive, got -7\n"
