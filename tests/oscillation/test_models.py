"""Linearised J, K_o, G_o against an independent symbolic Euler–Lagrange derivation (SymPy)."""

import numpy as np
import pytest
import sympy as sp

from gaitforge.oscillation.models import contact_torque, knee_torque, linear_matrices
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams


def _linearise(T, V, qs, qds):
    """Hessians of the exact kinetic/potential energies at rest: the small-angle J and K+G."""
    J = sp.hessian(T, qds).subs({**{q: 0 for q in qs}, **{v: 0 for v in qds}})
    KG = sp.hessian(V, qs).subs({q: 0 for q in qs})
    return np.array(J, dtype=float), np.array(KG, dtype=float)


def test_two_link_matrices_match_symbolic_lagrangian():
    p = TwoLinkParams(m=4.3, l=0.9, eps=0.05, alpha=0.7, k_o=70.0)
    q1, q2, v1, v2 = sp.symbols("q1 q2 v1 v2")
    g, c = 2 * p.g_o, p.l / 2
    # point mass at l/2 on each leg, absolute angles from the downward vertical
    T = sum(sp.Rational(1, 2) * p.m * ((c * sp.cos(q) * v) ** 2 + (c * sp.sin(q) * v) ** 2)
            for q, v in ((q1, v1), (q2, v2)))
    V = sum(-p.m * g * c * sp.cos(q) for q in (q1, q2)) + sp.Rational(1, 2) * p.k_o * (q1 - q2) ** 2
    J_ref, KG_ref = _linearise(T, V, [q1, q2], [v1, v2])
    J, K, G = linear_matrices(p)
    np.testing.assert_allclose(J, J_ref, rtol=1e-12)
    np.testing.assert_allclose(K + G, KG_ref, rtol=1e-12)


@pytest.mark.parametrize("layout", ["point", "rod"])
def test_four_link_matrices_match_symbolic_lagrangian(layout):
    p = FourLinkParams(m1=1.5, m2=18.0, l=1.1, b=0.3, eps=0.05, k_o=300.0, mass_layout=layout)
    qs = sp.symbols("q1:5")
    vs = sp.symbols("v1:5")
    g, h = 2 * p.g_o, p.l / 2
    T = 0
    V = 0
    for shank, thigh in ((0, 1), (3, 2)):
        qt, qsh, vt, vsh = qs[thigh], qs[shank], vs[thigh], vs[shank]
        knee = sp.Matrix([h * sp.sin(qt), -h * sp.cos(qt)])
        if layout == "point":
            bodies = [(p.m2, sp.Matrix([p.b * sp.sin(qt), -p.b * sp.cos(qt)]), 0, vt),
                      (p.m1, knee + sp.Matrix([h * sp.sin(qsh), -h * sp.cos(qsh)]), 0, vsh)]
        else:
            bodies = [(p.m2, sp.Matrix([h / 2 * sp.sin(qt), -h / 2 * sp.cos(qt)]), p.m2 * h**2 / 12, vt),
                      (p.m1, knee + sp.Matrix([h / 2 * sp.sin(qsh), -h / 2 * sp.cos(qsh)]), p.m1 * h**2 / 12, vsh)]
        for mass, pos, inertia, omega in bodies:
            vel = pos.jacobian(qs) * sp.Matrix(vs)
            T += sp.Rational(1, 2) * mass * (vel.T * vel)[0] + sp.Rational(1, 2) * inertia * omega**2
            V += mass * g * pos[1]
    V += sp.Rational(1, 2) * p.k_o * sum((qs[i] - qs[i + 1]) ** 2 for i in range(3))
    J_ref, KG_ref = _linearise(T, V, list(qs), list(vs))
    J, K, G = linear_matrices(p)
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(K + G, KG_ref, rtol=1e-12, atol=1e-12)


def test_contact_torque_is_zero_in_swing_and_above_the_spring():
    p = TwoLinkParams()
    q = np.array([0.05, 0.05])
    assert contact_torque(p, q, np.array([1.0, -1.0]))[0] == 0.0  # swing: c = 0
    assert contact_torque(p, q, np.array([1.0, -1.0]))[1] > 0.0  # stance, spring compressed
    assert contact_torque(p, np.array([0.6, 0.6]), np.array([-1.0, -1.0])).tolist() == [0.0, 0.0]  # foot above eps l


def test_knee_torque_signs():
    p = FourLinkParams()
    hyper = np.array([0.3, 0.1, -0.1, -0.3])  # left shank ahead of thigh, right shank behind
    assert knee_torque(p, hyper, sign=+1.0).tolist() == [800.0, 0.0, 0.0, 0.0]
    assert knee_torque(p, hyper, sign=-1.0).tolist() == [-800.0, 0.0, 0.0, 0.0]
