"""Regression cases the property hunt of ``test_modelfile_properties.py`` found outside the
model-file code: ``natural_oscillation`` let scipy's ``LinAlgError`` (a singular inertia matrix
from a thigh mass at the hip, a vanishing or enormous mass) or an ``OverflowError`` (a huge leg
length) escape for parameters that pass validation. The oscillation code now refuses them; the
tool must answer exit 1 or 2 with one line.
"""

import io
from contextlib import redirect_stderr, redirect_stdout

import pytest

from gaitforge.cli import main


@pytest.mark.parametrize("model, setting", [("four-link", "b=1e-12"), ("four-link", "m2=1e-300"),
                                            ("two-link", "l=1e-300"), ("two-link", "l=1e300"),
                                            ("four-link", "m1=2.4015947254412944e+16")])
def test_natural_extreme_but_valid_parameters(model, setting):
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        code = main(["natural", model, "--set", setting])
    assert code in (1, 2) and len(err.getvalue().splitlines()) == 1, err.getvalue()
