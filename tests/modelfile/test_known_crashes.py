"""Crashes the property hunt found outside the model-file code, kept as strict expected failures.

``natural_oscillation`` (not owned here) lets a numerical exception escape for parameters that
pass validation: a thigh mass at the hip (``b`` -> 0) or a vanishing thigh mass make the inertia
matrix singular (scipy ``LinAlgError``), a huge ``l`` overflows. The tool should answer exit 1
(no natural oscillation) or 2 (refused parameter) in one line. ``strict=True``: once fixed, these
XPASS and fail, so the marker gets removed rather than forgotten.
"""

import io
from contextlib import redirect_stderr, redirect_stdout

import pytest

from gaitforge.cli import main


@pytest.mark.xfail(strict=True, reason="natural_oscillation raises LinAlgError/OverflowError (reported to the lead)")
@pytest.mark.parametrize("model, setting", [("four-link", "b=1e-12"), ("four-link", "m2=1e-300"),
                                            ("two-link", "l=1e-300"), ("two-link", "l=1e300")])
def test_natural_extreme_but_valid_parameters(model, setting):
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        code = main(["natural", model, "--set", setting])
    assert code in (1, 2) and len(err.getvalue().splitlines()) == 1
