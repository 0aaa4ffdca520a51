"""Property test: generated model files and command lines never crash the tool.

Each generated case writes a model file (valid, mutated, mistyped or garbage bytes) and runs a
command line through ``gaitforge.cli.main`` in this process. Whatever the input, no exception
may escape, the exit code is 0 (success), 1 (a computation that ran and failed) or 2 (bad
input), and on 2 the message is one line (argparse's usage lines aside, see ``_error_lines``).
Only cheap commands run (``natural``, ``models``); solves are covered elsewhere.
"""

import copy
import io
import os
import tempfile
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tomli_w import dumps

from gaitforge.cli import main
from gaitforge.modelfile import builtin_models, dump_model, example_path, load_model

EXAMPLES = ("two_link", "four_link", "compass_gait", "five_link", "seven_link")
BASES = [tomllib.loads(example_path(f"{n}.toml").read_text()) for n in EXAMPLES] + [
    tomllib.loads(dump_model(load_model(n))) for n in builtin_models()]
EXPENSIVE = {"walk", "sweep", "optimal", "simulate", "reproduce"}
MIN_CASES = 500


def _paths(node, prefix=()):
    """Every path (keys and indices) to a value in a parsed document."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-3, max_value=1e3),  # plausible values: mostly valid models that compute
    st.floats(min_value=-1e3, max_value=-1e-3),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["world", "leg1", "torso", "thigh1", "shank2", "revolute", "prismatic", "fixed", "floating",
                     "two-link", "four-link", "multibody", "oscillation", "h", "phi", "rod", "grounded"]),
    st.lists(st.floats(min_value=-2, max_value=2), max_size=3),
    st.lists(st.text(max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=5), st.floats(min_value=-1, max_value=1), max_size=2),
)


@st.composite
def mutated_document(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(min_value=0, max_value=3))):
        paths = _paths(doc)
        kind = draw(st.sampled_from(["set", "set", "set", "delete", "add", "drop_body", "dup_body", "reparent"]))
        if kind in ("set", "delete") and paths:
            path = draw(st.sampled_from(paths))
            parent = _get(doc, path[:-1])
            if kind == "set":
                parent[path[-1]] = draw(values)
            else:
                del parent[path[-1]]
        elif kind == "add":
            tables = [p for p in [()] + paths if isinstance(_get(doc, p), dict)]
            table = _get(doc, draw(st.sampled_from(tables)))
            table[draw(st.text(min_size=1, max_size=8))] = draw(values)
        elif isinstance(doc.get("body"), list) and doc["body"]:
            i = draw(st.integers(min_value=0, max_value=len(doc["body"]) - 1))
            if kind == "drop_body":
                doc["body"].pop(i)
            elif kind == "dup_body":
                doc["body"].append(copy.deepcopy(doc["body"][i]))
            elif isinstance(doc["body"][i], dict):
                names = [b.get("name") for b in doc["body"] if isinstance(b, dict)] + ["world", "nobody"]
                doc["body"][i]["parent"] = draw(st.sampled_from([n for n in names if isinstance(n, str)]))
    return dumps(doc).encode()


@st.composite
def garbage_file(draw):
    kind = draw(st.sampled_from(["bytes", "truncated", "inserted"]))
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    text = dumps(draw(st.sampled_from(BASES)))
    at = draw(st.integers(min_value=0, max_value=len(text)))
    if kind == "truncated":
        return text[:at].encode()
    return (text[:at] + draw(st.text(max_size=5)) + text[at:]).encode("utf-8", "surrogatepass")


set_items = st.one_of(
    st.sampled_from(["k_o=100", "m=-1", "m2=10", "alpha=nan", "eps=2", "k_o=abc", "=", "k_o", "gravity=0",
                     "torso.mass=5", "leg1.mass=-3", "thigh1.radius=0.1", "speed=20", "mass_layout=1", "b=0.6"]),
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from(["k_o", "m", "m1", "l", "mu", "gamma", "torso.mass", "zz"]),
              st.floats(allow_nan=True, allow_infinity=True)),
)
extra_flags = st.lists(st.one_of(
    st.sampled_from(["--json", "--bogus", "--show", "-q", "--set", "extra"]),
    st.builds(lambda v: ["--set", v], set_items),
), max_size=3)


@st.composite
def command_line(draw, path):
    kind = draw(st.sampled_from(["natural-file", "show-file", "natural-builtin", "show-builtin", "models",
                                 "unknown"]))
    builtin = draw(st.sampled_from(sorted(builtin_models()) + ["three-link", "", "examples/two_link.toml"]))
    argv = {"natural-file": ["natural", path], "show-file": ["models", "--show", path],
            "natural-builtin": ["natural", builtin], "show-builtin": ["models", "--show", builtin],
            "models": ["models"],
            "unknown": [draw(st.one_of(st.sampled_from(["frobnicate", "natura", "--json", "-x", "models"]),
                                       st.text(max_size=6).filter(lambda s: s not in EXPENSIVE)))]}[kind]
    for flag in draw(extra_flags):
        argv += flag if isinstance(flag, list) else [flag]
    return argv


def _error_lines(err: str) -> list[str]:
    """The error lines of stderr, leaving out an argparse usage block (``usage: ...`` and its
    indented continuation lines), which the lead's parser prints before its one error line."""
    lines = err.splitlines()
    if lines and lines[0].startswith("usage:"):
        lines = lines[1:]
        while lines and lines[0].startswith(" "):
            lines = lines[1:]
    return lines


def test_generated_files_and_command_lines_never_crash():
    counts = {"cases": 0, 0: 0, 1: 0, 2: 0}
    folder = tempfile.TemporaryDirectory()

    # Derandomised by default so that CI runs one fixed, reproducible set of 600 cases;
    # GAITFORGE_PROPERTY_RANDOM=1 and GAITFORGE_PROPERTY_EXAMPLES=N hunt further (such a hunt
    # found the natural_oscillation crashes now kept in test_known_crashes.py).
    @settings(max_examples=int(os.environ.get("GAITFORGE_PROPERTY_EXAMPLES", 600)), deadline=None, database=None,
              derandomize=not os.environ.get("GAITFORGE_PROPERTY_RANDOM"),
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data):
        content = data.draw(st.one_of(mutated_document(), mutated_document(), garbage_file()), label="file")
        path = Path(folder.name) / "my_biped.toml"
        path.write_bytes(content)
        argv = data.draw(command_line(str(path)), label="argv")
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(argv)  # an escaping exception fails the test with its traceback
        stderr = err.getvalue()
        assert code in (0, 1, 2), (argv, code, stderr)
        assert "Traceback" not in stderr
        if code == 2:
            lines = _error_lines(stderr)
            if not lines:  # no sub-command at all: main prints the help instead of an error
                assert not any(a in ("natural", "models") for a in argv) and "usage:" in out.getvalue(), argv
            else:
                assert len(lines) == 1 and lines[0].startswith("gaitforge") and ": error: " in lines[0], \
                    (argv, stderr)
        if code == 1:
            assert len(stderr.splitlines()) == 1, (argv, stderr)
        counts["cases"] += 1
        counts[code] += 1

    try:
        run()
    finally:
        folder.cleanup()
    print(f"generated cases: {counts}")
    assert counts["cases"] >= MIN_CASES
    assert counts[0] > 50 and counts[2] > 50  # both valid and invalid input were exercised


@settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_document())
def test_every_loadable_file_round_trips(text):
    """Whatever a generated file describes, if it loads, its dump loads back to an equal model."""
    from gaitforge.errors import InputError
    from gaitforge.modelfile import loads_model

    try:
        model = loads_model(text.decode(), "gen.toml")
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("gen.toml: ")
        return
    assert loads_model(dump_model(model), "again.toml") == model
