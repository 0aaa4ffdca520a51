"""NLPs and re-simulations evaluated through compiled C code (``compiled=True``).

The compiled functions are CasADi's own C translation of the same graphs, so the independent
route is the CasADi virtual machine: a compiled solve must reach the VM's optimum in the same
iterations (costs to 1e-12, relative), and a compiled right-hand side must give the VM's
re-integrated end states (1e-12). Where no C compiler works the VM stays and says so.
"""

import casadi as ca
import numpy as np
import pytest

from gaitforge.multibody import codegen
from gaitforge.walking.collocate import Boundary, PhaseSpec, Transcription
from gaitforge.walking.verify import integrate_intervals, interval_integrator

needs_cc = pytest.mark.skipif(codegen._compiler() is None, reason="no C compiler")


def _double_integrator(compiled, n=6):
    ph = PhaseSpec("di", 2, 1, n, lambda x, u, p, s: ca.vertcat(x[1], u[0]), lambda p, s: s[0],
                   [-10, -10], [10, 10], [-100], [100], [1.0, 1.0], [1.0],
                   integrand=lambda x, u, p, s: ca.sumsqr(u) + 0.1 * x[0] ** 4)

    def bnd(tr, p, s):
        X = tr[0].x
        return [Boundary(ca.vertcat(X[0], X[-1] - ca.DM([1, 0])), np.zeros(4), np.zeros(4), "bc")]

    return Transcription([ph], 0, [], [], [], 1, bnd, mapped=True, compiled=compiled)


@needs_cc
def test_a_compiled_nlp_solves_as_the_vm_does(tmp_path, monkeypatch):
    monkeypatch.setenv("GAITFORGE_CODEGEN_DIR", str(tmp_path))
    vm, c = _double_integrator(False), _double_integrator(True)
    assert vm.compile_message == "not asked" and c.compile_message.startswith("compiled with")
    assert len(list(tmp_path.glob("*.so"))) == 3          # grad_f, jac_g, hess_lag
    a, b = vm.solve(np.zeros(vm.n_w), [1.3]), c.solve(np.zeros(c.n_w), [1.3])
    assert a.success and b.success and a.iterations == b.iterations
    assert b.objective == pytest.approx(a.objective, rel=1e-12)
    assert np.allclose(a.w, b.w, rtol=0, atol=1e-10)


def test_without_a_compiler_the_vm_stays_and_says_why(monkeypatch):
    monkeypatch.setattr(codegen, "_compiler", lambda: None)
    tr = _double_integrator(True)
    assert "no C compiler" in tr.compile_message
    assert tr.solve(np.zeros(tr.n_w), [1.3]).success


@needs_cc
def test_a_compiled_right_hand_side_reintegrates_as_the_vm_does(tmp_path):
    x, u, th = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("th", 1)
    F = ca.Function("pendulum", [x, u, th], [ca.vertcat(x[1], -th[0] * ca.sin(x[0]) + u[0])])
    C = codegen.compile_function(F, tmp_path, flags=("-O1",), with_jacobian=True)
    assert C.compiled, C.message
    t = np.linspace(0, 1, 6)
    xs = np.column_stack([np.sin(t), np.cos(t)])
    us = np.cos(3 * t)[:, None]
    vm = integrate_intervals(interval_integrator(F, 1), t, xs, us, [9.81])
    compiled = integrate_intervals(interval_integrator(C.function, 1), t, xs, us, [9.81])
    assert np.all(vm > 1e-3)                               # real deviations are measured
    assert np.allclose(compiled, vm, rtol=1e-12, atol=1e-12)


@needs_cc
@pytest.mark.slow
def test_the_compiled_five_link_warm_gait_is_the_vms(tmp_path, monkeypatch):
    """The library's warm-started gait (12 -> 12.2 m/min, Hardt et al.'s five-link) on a
    compiled SolverCache: the VM's iterations, cost and re-simulation error (about a minute of
    compiling the first time; the double integrator and pendulum above cover the mechanism)."""
    from gaitforge.walking.continuation import multistart
    from gaitforge.walking.gait import SolverCache, nlp_for
    from gaitforge.walking.problem import GaitProblem

    monkeypatch.setenv("GAITFORGE_CODEGEN_DIR", str(tmp_path))
    out = {}
    for compiled in (False, True):
        cache = SolverCache(compiled=compiled)
        base = multistart(GaitProblem(speed=12.0), cache=cache)
        nlp = nlp_for(GaitProblem(speed=12.2), cache=cache)
        assert nlp.compiled == compiled
        out[compiled] = nlp.solve(GaitProblem(speed=12.2), warm=base)
    a, b = out[False], out[True]
    assert a.success and b.success and a.iterations == b.iterations
    assert b.cost_per_m == pytest.approx(a.cost_per_m, rel=1e-12)
    assert b.resim_error == pytest.approx(a.resim_error, rel=1e-9)
