"""The general path's re-simulation (GeneralNLP.verify) against independent routes.

The verification re-integrates every collocation interval from its collocated start state
(Hardt et al., "Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical
Optimal Control", verified interval by interval as the five-link path does). It keeps one CVODES
integrator per phase with the ground anchors as parameters. Checked against (a) a right-hand
side with the anchors built in as constants, integrated by the same method (the route before
the integrators were kept: the same numbers to rounding), and (b) SciPy's DOP853, an
independent integrator (tolerances 1e-10 both: the interval errors agree to 1e-7 absolute,
far below the 1e-3 to 1e-1 errors being measured)."""

import dataclasses

import numpy as np
import pytest

from gaitforge.memo import Memo
from gaitforge.modelfile import resolve_multibody_model
from gaitforge.walking import verify
from gaitforge.walking.from_model import problem_from_description
from gaitforge.walking.general_gait import nlp_for, numeric_rhs
from gaitforge.walking.general_starts import _examples, solve_with_stored_starts


def _gait(name, speed):
    pr = problem_from_description(resolve_multibody_model(str(_examples() / name)), {}, speed=speed)
    memo = Memo(16)
    sol, _ = solve_with_stored_starts(pr, memo=memo, concurrent=False)
    assert sol.success
    return sol, nlp_for(pr, sol.nodes, memo)


@pytest.mark.parametrize("name, speed", [("five_link.toml", 12.0), ("seven_link.toml", 30.0)])
def test_the_kept_integrators_give_the_built_in_anchor_route_and_scipys_errors(name, speed):
    sol, nlp = _gait(name, speed)
    raw = dataclasses.replace(sol, resim_error=float("nan"))
    first, again = nlp.verify(raw).resim_error, nlp.verify(raw).resim_error
    assert first == again   # the kept integrators are reused, not changed
    p = sol.w[: nlp.tr.n_params] * nlp.tr.p_scale
    args = ([ph.t - ph.t[0] for ph in sol.phases], [np.hstack([ph.q, ph.v]) for ph in sol.phases],
            [ph.u for ph in sol.phases])
    fns = numeric_rhs(nlp.form, p, nlp.dynamics)
    baked = verify.resimulate(fns, *args, method="adams").max_error
    assert first == pytest.approx(baked, rel=1e-9, abs=1e-12)
    scipy = verify.resimulate(fns, *args, method="scipy").max_error
    assert first == pytest.approx(scipy, abs=1e-7)
    assert first > 1e-4   # a real error is being measured, not a trivially zero one
