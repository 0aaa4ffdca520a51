"""Closed-loop execution on the shared hybrid kernel: the optimum walks, measured against itself."""

import numpy as np
import pytest

from gaitforge import multibody as mb
from gaitforge.control import design as ds
from gaitforge.control.execution import Push, execute, reference_start
from gaitforge.control.loop import ClosedLoop
from gaitforge.control.measures import measure


def test_fifty_m_per_min_walks_at_the_planned_cost(walk50, loop50):
    assert not walk50.fell and walk50.steps_completed == 8
    m = measure(walk50, loop50.design.planned)
    # the composite constraints reproduce the optimum at its knots; what remains is the
    # collocation's own error (re-simulation 1.7e-2) and the PD correcting it: about 2 %
    assert m.cost_per_m_measured == pytest.approx(m.cost_per_m_planned, rel=0.05)
    assert m.speed_measured == pytest.approx(m.speed_planned, rel=0.03)
    assert m.step_length_measured == pytest.approx(m.step_length_planned, rel=0.03)
    assert m.saturated_fraction == 0.0


def test_without_feedback_it_falls(ref50, model):
    d = ds.design_controller(
        ref50, model, single_omega=0.0, double_omega=0.0, linearisation="feedforward"
    )  # the optimum's torques alone
    res = execute(ClosedLoop(d, model), *reference_start(ref50), steps=8)
    assert res.fell and res.steps_completed < 8


def test_work_energy_balance_in_single_support(walk50, model):
    # E(t1) - E(t0) = ∫ uᵀ q̇_a dt: the held foot does no work (an independent check of the
    # kernel's constrained dynamics and of the torques it was given)
    from scipy.integrate import simpson

    seg = next(s for s in walk50.segments if s.phase == "single" and s.step == 2)
    E = [float(mb.kinetic_energy(model, q, v)[0] + mb.potential_energy(model, q)[0]) for q, v in zip(seg.q, seg.v)]
    idx = [model.coordinate_index(n) for n in model.actuated_names]
    power = np.sum(seg.u * seg.v[:, idx], axis=1)
    work = simpson(power, x=seg.t)
    assert E[-1] - E[0] == pytest.approx(work, rel=5e-3, abs=0.05)
    drift = max(np.linalg.norm(mb.contact_points(model, q)[0] - mb.contact_points(model, seg.q[0])[0]) for q in seg.q)
    assert drift < 1e-5


def test_heel_strike_dissipates_energy(walk50, model):
    ss = [s for s in walk50.segments if s.phase == "single"][1]
    q, v = ss.q[-1], ss.v[-1]
    vp = mb.impact_map(model, q, v, ["foot1", "foot2"])[0]
    assert mb.kinetic_energy(model, q, vp)[0] < mb.kinetic_energy(model, q, v)[0]


def test_a_small_push_is_recovered_and_a_large_one_is_not(loop50, ref50):
    # a backward push of 1 N s at mid single support is recovered, 30 N s is far beyond the
    # margins (the generated push and robustness lines of docs/closed_loop.md)
    q0, v0 = reference_start(ref50)
    assert not execute(loop50, q0, v0, steps=5, push=Push(-1.0, 1), record=False).fell
    assert execute(loop50, q0, v0, steps=5, push=Push(-30.0, 1), record=False).fell


def test_a_push_in_double_support_splits_it_and_keeps_both_feet_at_rest(loop50, ref50, model):
    q0, v0 = reference_start(ref50)
    res = execute(loop50, q0, v0, steps=4, push=Push(-0.5, 1, 0.5, "double"))
    assert not res.fell
    ds_segments = [s for s in res.segments if s.phase == "double" and s.step == 1]
    assert len(ds_segments) == 2
    first, second = ds_segments
    assert second.t[0] - first.t[0] == pytest.approx(0.5 * loop50.design.double_support_time, rel=1e-9)
    J = np.asarray(mb.contact_jacobian(model, second.q[0], ["foot1", "foot2"]), float)
    assert np.allclose(J @ second.v[0], 0.0, atol=1e-9)  # the impulse with both feet held
    assert second.v[0][1] < first.v[-1][1] - 1e-3  # the backward push slowed the hip


def test_push_phase_and_support_are_checked():
    from gaitforge.errors import InputError

    with pytest.raises(InputError):
        Push(1.0, 1, 1.0)
    with pytest.raises(InputError):
        Push(1.0, 1, 0.5, "flight")


def test_u2_breakdown_adds_up(walk50, ref50):
    from gaitforge.control.measures import integral_u2_by_phase, planned_u2_by_phase

    by = integral_u2_by_phase(walk50)
    steady = walk50.steps[len(walk50.steps) // 2 :]
    total = sum(s.integral_u2 for s in steady) / len(steady)
    assert sum(float(np.sum(w)) for w in by.values()) == pytest.approx(total, rel=1e-9)
    planned = planned_u2_by_phase(ref50)
    assert sum(float(np.sum(w)) for w in planned.values()) == pytest.approx(ref50.integral_u2, rel=1e-12)


def test_memoised_and_unmemoised_executions_agree(ref50, model):
    # the laws and the plant's dynamics built once in a caller's Memo and shared by two loops
    # (one on a 3 % heavier plant, as a mass-error bisection does) walk exactly as loops that
    # build everything afresh
    from gaitforge.control.loop import scaled_masses
    from gaitforge.memo import Memo

    d = ds.design_controller(ref50, model)
    q0, v0 = reference_start(ref50)
    memo = Memo()
    heavy = scaled_masses(model, 1.03)
    shared = [ClosedLoop(d, model, memo=memo), ClosedLoop(d, model, heavy, memo=memo)]
    fresh = [ClosedLoop(d, model), ClosedLoop(d, model, heavy)]
    assert shared[1]._ss is shared[0]._ss and fresh[1]._ss is not fresh[0]._ss
    assert memo.hits >= 2 and len(memo) == memo.builds
    for a, b in zip(shared, fresh):
        ra, rb = execute(a, q0, v0, steps=3, record=False), execute(b, q0, v0, steps=3, record=False)
        assert ra.steps_completed == rb.steps_completed == 3
        for sa, sb in zip(ra.steps, rb.steps):
            assert sa.integral_u2 == pytest.approx(sb.integral_u2, rel=1e-12)
            assert sa.step_length == pytest.approx(sb.step_length, rel=1e-12)


@pytest.mark.parametrize("gait, height", [("50", 0.001), ("12", 0.003)])
def test_the_landing_extension_reaches_a_lower_floor(gait, height, model):
    # the optimum lands tangentially: with every joint continued linearly past s = 1 the swing
    # foot never reaches a floor lower by a millimetre (the step falls), with the landing
    # extension it lands there (the step over the edge is completed, its front foot on the
    # lower floor)
    from pathlib import Path

    from gaitforge.control import reference
    from gaitforge.hybrid.simulate import Ground

    ref = reference.load(Path(__file__).parent / "data" / f"gait{gait}.json")
    q0, v0 = reference_start(ref)
    for descent, lands in ((0.05, True), (0.0, False)):
        loop = ClosedLoop(ds.design_controller(ref, model, landing_descent=descent), model)
        flat = execute(loop, q0, v0, steps=2, record=False)
        edge = float(flat.final_anchor[0]) + 0.25 * loop.design.planned["step_length"]
        res = execute(loop, q0, v0, steps=3, ground=Ground(steps=((edge, -height),)), record=False)
        assert (res.steps_completed >= 3) == lands, res.fall_reason
        if lands:
            assert res.final_anchor is None or res.final_anchor[1] == pytest.approx(-height, abs=1e-6)
