"""Bézier and composite Bézier curves: exactness on polynomials, knots and slopes, NumPy = CasADi."""

import casadi as ca
import numpy as np
import pytest

from gaitforge.control import bezier
from gaitforge.errors import InputError


def test_bezier_fit_reproduces_a_polynomial_of_its_degree():
    s = np.linspace(0, 1, 40)
    vals = np.column_stack([1 - 2 * s + 3 * s**3, s**2])
    a = bezier.fit(s, vals, 3)
    assert np.allclose(bezier.evaluate_many(a, s), vals, atol=1e-12)


def test_fixed_slopes_are_the_derivative_at_the_ends():
    s = np.linspace(0, 1, 50)
    vals = np.sin(3 * s)[:, None]
    a = bezier.fit(s, vals, 8, slopes=([3.0], [3 * np.cos(3.0)]))
    d = bezier.slope_coefficients(a)
    assert bezier.evaluate(d, 0.0)[0] == pytest.approx(3.0)
    assert bezier.evaluate(d, 1.0)[0] == pytest.approx(3 * np.cos(3.0))
    assert bezier.evaluate(a, 1.0)[0] == pytest.approx(np.sin(3.0))


def test_composite_passes_knots_with_their_slopes_and_continues_linearly():
    k = np.array([0.0, 0.3, 0.7, 1.0])
    v = np.array([[0.0, 1.0, -1.0, 2.0]])
    m = np.array([[1.0, 0.0, 2.0, -1.0]])
    P = bezier.composite(k, v, m)
    for ki, vi, mi in zip(k, v[0], m[0]):
        assert bezier.curve("composite", P, ki)[0] == pytest.approx(vi)
        h = 1e-6
        fd = bezier.curve("composite", P, min(ki + h, 1.0))[0] - bezier.curve("composite", P, max(ki - h, 0.0))[0]
        assert fd / (min(ki + h, 1.0) - max(ki - h, 0.0)) == pytest.approx(mi, abs=1e-4)
    assert bezier.curve("composite", P, 1.5)[0] == pytest.approx(2.0 - 0.5)


def test_quintic_reproduces_a_quintic_and_its_derivatives_at_the_knots():
    # a single quintic polynomial is represented exactly by its values, slopes and second
    # derivatives at the knots (an independent check of the Bézier control points)
    p = np.polynomial.Polynomial([0.3, -1.0, 2.0, 0.5, -3.0, 1.5])
    k = np.array([0.0, 0.25, 0.6, 1.0])
    P = bezier.composite_quintic(k, [p(k)], [p.deriv()(k)], [p.deriv(2)(k)])
    for x in np.linspace(0, 1, 23):
        assert bezier.curve("quintic", P, x)[0] == pytest.approx(p(x), abs=1e-12)
    assert bezier.curve("quintic", P, 1.5)[0] == pytest.approx(p(1.0) + 0.5 * p.deriv()(1.0))


@pytest.mark.parametrize("kind", ["bezier", "composite", "quintic"])
def test_numpy_and_casadi_agree(kind):
    P = {
        "bezier": np.array([[0.1, 0.5, -0.2, 0.3]]),
        "composite": bezier.composite([0, 0.5, 1.0], [[0.1, 0.4, 0.0]], [[1.0, -1.0, 0.5]]),
        "quintic": bezier.composite_quintic([0, 0.5, 1.0], [[0.1, 0.4, 0.0]], [[1.0, -1.0, 0.5]], [[2, -3, 1]]),
    }[kind]
    s = ca.SX.sym("s")
    f = ca.Function("f", [s], [bezier.curve(kind, P, s)])
    for x in (-0.3, 0.0, 0.2, 0.5, 0.9, 1.0, 1.4):
        assert float(f(x)) == pytest.approx(float(bezier.curve(kind, P, x)[0]), abs=1e-12)


def test_bad_curves_are_input_errors():
    with pytest.raises(InputError):
        bezier.composite([0.0, 0.0], [[1, 2]], [[0, 0]])
    with pytest.raises(InputError):
        bezier.fit(np.linspace(0, 1, 3), np.zeros(3), 5)
    with pytest.raises(InputError):
        bezier.composite_quintic([0.0, 1.0], [[1, 2]], [[0, 0]], [[0, 0, 0]])
