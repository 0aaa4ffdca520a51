"""The mapped assembly of the NLP (``Transcription(mapped=True)``) against the symbolic one.

The two assemble the same rows in two ways: per-point Functions mapped over the mesh, their
Jacobian and Hessian blocks differentiated on one point's symbols and added into the NLP's
matrices, against the whole NLP's SX graph differentiated by CasADi. The derivatives are
checked against each other at a point with random multipliers (a second derivation of the
same values), and the mapped NLP against the analytic optimum of the double integrator.
"""

import casadi as ca
import numpy as np
import pytest

from gaitforge.walking import collocate
from gaitforge.walking.collocate import Boundary, PhaseSpec, Transcription
from gaitforge.walking.gait import WalkingNLP
from gaitforge.walking.problem import GaitProblem


def _double_integrator(n, separated, mapped):
    ph = PhaseSpec("di", 2, 1, n, lambda x, u, p, s: ca.vertcat(x[1], u[0]), lambda p, s: s[0],
                   [-10, -10], [10, 10], [-100], [100], [1.0, 1.0], [1.0],
                   integrand=lambda x, u, p, s: ca.sumsqr(u))

    def bnd(tr, p, s):
        X = tr[0].x
        return [Boundary(ca.vertcat(X[0], X[-1] - ca.DM([1, 0])), np.zeros(4), np.zeros(4), "bc")]

    return Transcription([ph], 0, [], [], [], 1, bnd, separated=separated, mapped=mapped)


@pytest.mark.parametrize("separated", [True, False])
def test_the_mapped_double_integrator_has_the_analytic_optimum(separated):
    """min int u^2, x'' = u, rest to rest from 0 to 1 in T: J = 12 / T^3, which Hermite–Simpson
    represents exactly on any mesh (the state is a cubic)."""
    T = 1.3
    tr = _double_integrator(5, separated, mapped=True)
    r = tr.solve(np.zeros(tr.n_w), [T])
    assert r.success
    assert r.objective == pytest.approx(12 / T**3, rel=1e-9)


def _walking(mapped, monkeypatch, problem, nodes):
    original = collocate.Transcription.__init__

    def init(self, *a, **kw):
        kw["mapped"] = mapped
        original(self, *a, **kw)

    monkeypatch.setattr(collocate.Transcription, "__init__", init)
    nlp = WalkingNLP(problem, nodes)
    monkeypatch.setattr(collocate.Transcription, "__init__", original)
    return nlp


@pytest.mark.parametrize("problem", [GaitProblem(speed=30.0, ankle=True), GaitProblem(speed=40.0, liftoff=False)],
                         ids=["liftoff+ankle", "no-liftoff"])
def test_the_mapped_walking_nlp_has_the_symbolic_rows_and_derivatives(problem, monkeypatch):
    """Rows, bounds and labels identical; the constraint values, the Jacobian and the Hessian of
    the Lagrangian equal to rounding (relative 1e-12 of each matrix's largest entry) at a point
    inside the bounds with random multipliers: the summed blocks (a knot shared by two intervals
    and its own rows, the parameters shared by all) are where an assembly error would show."""
    mapped, symbolic = (_walking(m, monkeypatch, problem, (6, 3)) for m in (True, False))
    _assert_same_nlp(mapped.tr, symbolic.tr, [problem.speed_si, 700.0], seed=1)


def _assert_same_nlp(a, b, s, seed):
    """Transcriptions ``a`` (mapped) and ``b`` (symbolic) have the same rows, bounds and labels,
    and the same constraint values, cost, Jacobian and Hessian of the Lagrangian (relative 1e-12
    of each matrix's largest entry) at a random point inside the bounds with random multipliers."""
    assert a.mapped and not b.mapped
    assert (a.n_w, a.n_g, a.g_labels) == (b.n_w, b.n_g, b.g_labels)
    np.testing.assert_array_equal(a.lbg, b.lbg)
    np.testing.assert_array_equal(a.ubg, b.ubg)
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(b.lbw, -2.0), np.minimum(b.ubw, 2.0)
    w = lo + (hi - lo) * rng.random(b.n_w)
    lam = rng.normal(size=b.n_g)
    np.testing.assert_allclose(np.asarray(a._g_fn(w, s)), np.asarray(b._g_fn(w, s)), rtol=0, atol=1e-12)
    assert a.cost(w, s) == pytest.approx(b.cost(w, s), rel=1e-12)
    for name, args in (("nlp_jac_g", (w, s)), ("nlp_hess_l", (w, s, 0.7, lam))):
        ja, jb = (ca.densify(t.solver.get_function(name).call(list(args))[-1]).full() for t in (a, b))
        assert np.abs(jb).max() > 0
        np.testing.assert_allclose(ja, jb, rtol=0, atol=1e-12 * np.abs(jb).max(), err_msg=name)


def _general(name, **kw):
    from gaitforge.modelfile import resolve_multibody_model
    from gaitforge.walking.from_model import problem_from_description

    desc = resolve_multibody_model(f"src/gaitforge/examples/{name}.toml")
    return problem_from_description(desc, {}, speed=kw.pop("speed"), **kw)


@pytest.mark.parametrize(("name", "kw", "nodes"), [
    ("seven_link", {"speed": 20.0}, (3, 2, 2, 2)),
    ("compass_gait", {"speed": 25.0, "slope": -0.02, "objective": "torque-rate"}, (4,)),
], ids=["seven-link heel-toe", "compass torque-rate downhill"])
def test_the_mapped_general_nlp_has_the_symbolic_rows_and_derivatives(name, kw, nodes):
    """The general path's NLP (mapped by default) against its symbolic assembly: the same
    check as the five-link's above, on a biped with feet and four phases, and on the torque-rate
    objective (taken from the knots in the boundary) on a slope."""
    from gaitforge.walking.general_gait import GeneralNLP

    problem = _general(name, **kw)
    a, b = (GeneralNLP(problem, nodes, mapped=m).tr for m in (True, False))
    _assert_same_nlp(a, b, [problem.speed_si, 300.0], seed=2)
