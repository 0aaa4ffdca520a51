"""A model file that is the built-in five-link biped walks as the built-in biped does: the same
problem, so the five-link path's shipped stored starts (gaitforge.walking.library)."""

import dataclasses
import json

import pytest

from gaitforge.cli import main
from gaitforge.cli.walking import builtin_or
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.models import five_link

FIVE = "src/gaitforge/examples/five_link.toml"


def test_the_five_link_file_is_the_builtin_model_and_another_is_not():
    assert builtin_or(resolve_multibody_model(FIVE).model) is None
    m = five_link()
    heavier = dataclasses.replace(m, bodies=(dataclasses.replace(m.bodies[0], mass=20.5), *m.bodies[1:]))
    assert builtin_or(heavier) is heavier


def _walk(capsys, *extra):
    assert main(["walk", *extra, "--speed", "12", "--no-mesh-refine", "--json", "--no-cache"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_five_link_file_walks_from_the_builtin_stored_starts(capsys):
    """Without --general the file's walk starts from the built-in table, as ``walk`` without a
    model does, and ends at the same optimum (the search's 505.81 on (10, 4), docs/own_biped.md,
    "Five-link through the general path", to 1e-4)."""
    by_file, builtin = _walk(capsys, "--model", FIVE), _walk(capsys)
    assert by_file["start"] == builtin["start"] == "stored start"
    assert by_file["cost_per_m"] == pytest.approx(builtin["cost_per_m"], rel=1e-9)
    assert by_file["cost_per_m"] == pytest.approx(505.81, rel=1e-4)
