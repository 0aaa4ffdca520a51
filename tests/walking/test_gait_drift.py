"""The verification's contact-drift check, all knots in one CasADi call against knot by knot."""

import numpy as np

from gaitforge.walking.continuation import multistart
from gaitforge.walking.gait import contact_drift
from gaitforge.walking.problem import GaitProblem


def test_the_mapped_drift_check_equals_the_knot_by_knot_one():
    pr = GaitProblem(speed=20.0, nodes=(6, 3))
    from gaitforge.walking.gait import WalkingNLP

    nlp = WalkingNLP(pr, (6, 3))
    sol = multistart(pr, (6, 3), max_starts=1, verify=False)
    assert sol.success
    # a perturbed gait too, so that both feet drift and the maximum is not at zero
    rng = np.random.default_rng(0)
    for phases in (sol.phases, tuple(type(ph)(ph.t, ph.q + 0.01 * rng.standard_normal(ph.q.shape), ph.v, ph.u,
                                             ph.forces) for ph in sol.phases)):
        slow = contact_drift(nlp.model, phases, sol.step_length)
        fast = contact_drift(nlp.model, phases, sol.step_length, nlp._contact_points())
        assert fast == np.float64(slow) or abs(fast - slow) <= 1e-14 * max(1.0, slow)
    assert sol.contact_drift == contact_drift(nlp.model, sol.phases, sol.step_length, nlp._contact_points())
