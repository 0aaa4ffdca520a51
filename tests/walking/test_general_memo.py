"""The general walking path's builds, owned by a :class:`gaitforge.memo.Memo`, and the pieces it
shares with the five-link path (separated Hermite-Simpson, the RNEA contact residual).

The five-link biped of Hardt et al., "Obtaining Minimum Energy Biped Walking Gaits with Symbolic
Models and Numerical Optimal Control" (Table 1), through the general path."""

import numpy as np
import pytest

from gaitforge.memo import Memo
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking import general_gait as gg
from gaitforge.walking.collocate import hermite_simpson_defect
from gaitforge.walking.formulation_general import contact_dynamics, contact_residual
from gaitforge.walking.from_model import problem_from_description

NODES = (6, 3)


def five_link(**kw):
    return problem_from_description(resolve_multibody_model("five_link"), {}, **kw)


def test_builders_store_in_the_memo_they_are_given_and_nowhere_else():
    m = five_link().model
    memo = Memo(8)
    a = contact_residual(m, ("foot1",), False, 0.0, memo=memo)
    assert contact_residual(m, ("foot1",), False, 0.0, memo=memo) is a and memo.hits == 1
    assert contact_residual(m, ("foot1",), False, 0.0) is not a  # no memo: built afresh
    pr = five_link(nodes=NODES)
    nlp = gg.nlp_for(pr, memo=memo)
    assert gg.nlp_for(pr.with_(speed=30.0), memo=memo) is nlp  # speed is per solve
    assert gg.nlp_for(pr) is not nlp
    assert gg.build_seconds(memo) == pytest.approx(nlp.tr.build_time_s)
    assert len(memo) <= memo.maxsize == 8


def test_memoised_and_unmemoised_solves_agree():
    """A transcription taken from a memo after solving at another speed gives, from the same
    start, the solve of a fresh unmemoised one (its guesses are timed for the solve's speed,
    not for the speed it was built at); a search repeated on a memo that holds all it needs
    builds nothing and gives the same gait as on a fresh memo."""
    pr = five_link(nodes=NODES, liftoff=False)
    p30, p12 = pr.with_(speed=30.0), pr.with_(speed=12.0)
    memo = Memo(16)
    shared = gg.nlp_for(p30, memo=memo)
    shared.solve(p30, shared.guess(p30, 0.25))
    assert gg.nlp_for(p12, memo=memo) is shared
    a = shared.solve(p12, shared.guess(p12, 0.12))
    fresh = gg.GeneralNLP(p12)
    b = fresh.solve(p12, fresh.guess(p12, 0.12))
    assert a.success and b.success
    assert a.cost_per_m == pytest.approx(b.cost_per_m, rel=1e-9) and np.allclose(a.w, b.w, atol=1e-8)
    first = gg.solve_general_gait(p12, mesh_tol=None, memo=Memo(16))
    builds = memo.builds
    again = gg.solve_general_gait(p12, mesh_tol=None, memo=memo)
    assert memo.builds == builds  # everything it needed was in the memo
    assert again.cost_per_m == pytest.approx(first.cost_per_m, rel=1e-9)


def test_rnea_residual_is_the_mass_matrix_residual():
    """The contact residual's ``M qdd + h`` by the recursive Newton-Euler algorithm equals the
    mass matrix times ``qdd`` plus the bias forces (the explicit dynamics' route), on level
    ground and on a slope, at random states: the explicit solution zeroes the residual."""
    m = five_link().model
    rng = np.random.default_rng(3)
    for slope in (0.0, -0.05):
        for contacts in (("foot1",), ("foot1", "foot2")):
            R = contact_residual(m, contacts, True, slope)
            F = contact_dynamics(m, contacts, True, slope)
            for _ in range(5):
                q, v = rng.normal(0, 0.4, m.nq), rng.normal(0, 1.0, m.nq)
                u = rng.normal(0, 20.0, m.nu + len(contacts))
                cref = rng.normal(0, 0.1, 2 * len(contacts))
                qdd, f = F(q, v, u, cref)
                r = np.asarray(R(q, v, u, qdd, f, cref)).ravel()
                assert np.max(np.abs(r)) < 1e-8 * max(1.0, float(np.max(np.abs(np.asarray(qdd)))))


def test_guess_midpoints_are_the_cubic_midpoints():
    """The separated form's guess puts every midpoint state on the Hermite cubic through its
    knots (the collocation's own formula, :func:`hermite_simpson_defect`), with the
    accelerations and forces of the explicit dynamics there."""
    pr = five_link(nodes=NODES)
    nlp = gg.GeneralNLP(pr)
    w = nlp.guess(pr, 0.12)
    p, xs, us, zs, zms = nlp.tr.unpack(w, with_algebraic=True)
    xms = nlp.tr.midpoint_states(w)
    nq = pr.model.nq
    f = lambda x, u, z: np.concatenate([x[nq:], z[:nq]])  # noqa: E731
    for i in range(len(NODES)):
        h = nlp.form.layout.share(i, p) * p[0] / pr.speed_si / NODES[i]
        for k in range(NODES[i]):
            _, xc, _ = hermite_simpson_defect(f, xs[i][k], xs[i][k + 1], us[i][k], us[i][k + 1], h,
                                              zs[i][k], zs[i][k + 1], zms[i][k])
            assert np.allclose(xms[i][k], xc, atol=1e-9)


def test_the_separated_optimum_is_a_solution_of_the_compressed_form():
    """Both forms of Hermite-Simpson collocation have the same solutions: the separated form's
    optimum (12 m/min, no liftoff), its midpoints eliminated, satisfies every constraint of
    the compressed transcription and has the same cost there."""
    pr = five_link(nodes=NODES, liftoff=False)
    sep = gg.GeneralNLP(pr, separated=True)
    a = sep.solve(pr, sep.guess(pr, 0.12))
    comp = gg.GeneralNLP(pr, separated=False)
    w = comp.remesh(a)
    assert a.success
    assert comp.tr.violation(w, a.static) < 1e-6
    assert comp.tr.cost(w, a.static) == pytest.approx(a.objective, rel=1e-7)


def test_general_nlp_has_the_five_link_size(monkeypatch):
    """The five-link through the general path is the five-link path's NLP: same state,
    control and algebraic variables (the general one has three more parameters, the ground
    points, and the reach as path rows) and a Hessian of the Lagrangian of the same size,
    within 5 % of its non-zeros and 1 % of its operations (both NLPs assembled symbolically,
    whose Hessian is one SX graph, not from mapped per-point Functions)."""
    from gaitforge.walking import collocate
    from gaitforge.walking.gait import nlp_for as five_link_nlp
    from gaitforge.walking.problem import GaitProblem

    gen = gg.GeneralNLP(five_link(), mapped=False).tr
    original = collocate.Transcription.__init__
    monkeypatch.setattr(collocate.Transcription, "__init__",
                        lambda self, *a, **kw: original(self, *a, **{**kw, "mapped": False}))
    ref = five_link_nlp(GaitProblem()).tr
    assert gen.n_w == ref.n_w + 3
    hg, hr = (t.solver.get_function("nlp_hess_l") for t in (gen, ref))
    assert hg.sparsity_out(0).nnz() == pytest.approx(hr.sparsity_out(0).nnz(), rel=0.05)
    assert hg.n_instructions() == pytest.approx(hr.n_instructions(), rel=0.01)


def test_walk_command_reports_what_its_memo_built():
    """`gaitforge walk --general` reports the build time of the transcriptions its own memo
    built (positive: the search built one transcription)."""
    from gaitforge.cli.walking_general import _solve_timed
    from gaitforge.memo import Memo

    sol, builds, _ = _solve_timed(five_link(nodes=NODES, liftoff=False, speed=12.0), None, Memo(gg.MEMO_SIZE))
    build_s = builds["build_time_s"]
    assert builds["transcriptions_built"] >= 1 and builds["transcriptions_loaded"] == 0
    assert sol.success and build_s > 0
