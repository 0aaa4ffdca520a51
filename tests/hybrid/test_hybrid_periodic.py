"""Periodic passive gaits and their Floquet multipliers against published values and
independent routes (finite differences, a hand-written compass gait)."""

import math

import compass_closed_form as cf
import numpy as np
import pytest

from gaitforge.hybrid.passive import REFERENCE_GAITS, resolve_walker
from gaitforge.hybrid.periodic import find_periodic_gait, restricted_multipliers, stride_jacobian
from gaitforge.hybrid.simplest import LimitWalker

GAMMA3 = math.radians(3.0)


def _bhounsule_state(x, gamma):
    """Section coordinates (a1, a2, a1', a2') -> [theta, theta', phi, phi'] (Garcia's angles:
    theta = stance angle from the slope normal, phi = angle between the legs)."""
    return np.array([x[0] + gamma, x[2], x[0] - x[1], x[2] - x[3]])


def test_near_simplest_walker_matches_bhounsule():
    """M = 1000, m = 1 at the feet, massless legs, l = g = 1, gamma = 0.009: Bhounsule's
    published check of the simplest walker (P. A. Bhounsule, "simplest walker" MATLAB tutorial
    code: fixed point just after heel strike). Tolerance 1e-8 as published to 15 digits; our
    integration tolerance is 1e-11 and the regularising leg inertia moves it by ~1e-10."""
    w = resolve_walker("simplest_walker")
    gait = find_periodic_gait(w.make_stride(0.009), REFERENCE_GAITS["simplest_walker"][1])
    ref = [0.200161072169750, -0.199906060087682, 0.400322144339512, -0.015805473227965]
    np.testing.assert_allclose(_bhounsule_state(gait.x, 0.009), ref, atol=1e-8)
    assert gait.stable


def test_garcia_limit_long_period_gait():
    """Garcia, Chatterjee, Ruina & Coleman (1998), "The simplest walking model", gamma =
    0.009: theta* = 0.2003109005, theta'* = -0.1998324729 (10 digits, tolerance 1e-9), step
    period 3.8825 (tolerance 5e-5, 5 digits given), multipliers -0.1901 +- 0.5576i (tolerance
    1e-4). Garcia's code comments give -0.1912 +- 0.5563i from finite differences; ours are
    from the variational equations, and central differences with h = 1e-6 agree with them
    to 1e-6 (below), so the published -0.1901 +- 0.5576i is the one matched."""
    gait = find_periodic_gait(LimitWalker(0.009), [0.2, -0.2])
    assert gait.x[0] == pytest.approx(0.2003109005, abs=1e-9)
    assert gait.x[1] == pytest.approx(-0.1998324729, abs=1e-9)
    assert gait.step_time == pytest.approx(3.8825, abs=5e-5)
    lam = gait.multipliers
    np.testing.assert_allclose(sorted(lam, key=lambda z: z.imag), [-0.1901 - 0.5576j, -0.1901 + 0.5576j], atol=1e-4)
    assert abs(lam[0]) == pytest.approx(0.589, abs=5e-4)
    J_fd = stride_jacobian(LimitWalker(0.009), gait.x, 1e-6)
    np.testing.assert_allclose(gait.jacobian, J_fd, atol=1e-7)
    lam_fd = np.linalg.eigvals(J_fd)
    np.testing.assert_allclose(sorted(lam_fd, key=lambda z: z.imag), sorted(lam, key=lambda z: z.imag), atol=1e-6)


def test_garcia_limit_short_period_gait_is_unstable():
    """Garcia et al. (1998): the short-period gait theta* = 0.1939373696, theta'* =
    -0.2038669273, multipliers about 4.004 and 0.460 (tolerance 1e-3: three digits given)."""
    gait = find_periodic_gait(LimitWalker(0.009), [0.1939, -0.2039])
    assert gait.x[0] == pytest.approx(0.1939373696, abs=1e-9)
    assert gait.x[1] == pytest.approx(-0.2038669273, abs=1e-9)
    np.testing.assert_allclose(sorted(gait.multipliers.real), [0.460, 4.004], atol=1e-3)
    assert not gait.stable


def test_limit_is_the_finite_mass_walkers_limit():
    """The multibody walker approaches the limit equations' gait linearly in m/M: 1.5e-4
    away for m/M = 1e-3, ten times closer for 1e-4 (Garcia et al. take the limit of a
    regular expansion in the mass ratio)."""
    limit = find_periodic_gait(LimitWalker(0.009), [0.2, -0.2])
    gaps = []
    for M in (1e3, 1e4):
        from gaitforge.hybrid.passive import multibody_walker
        from gaitforge.hybrid.walkers import simplest_walker
        w = multibody_walker(simplest_walker(hip_mass=M))
        g = find_periodic_gait(w.make_stride(0.009), REFERENCE_GAITS["simplest_walker"][1])
        gaps.append(np.max(np.abs(_bhounsule_state(g.x, 0.009)[:2] - limit.x)))
    assert gaps[0] < 2e-4 and 0.08 < gaps[1] / gaps[0] < 0.12
    from doc_numbers import DocPage, check

    gap, ratio, closer = DocPage("passive_walking.md").numbers(
        r"its `\(θ\*, θ'\*\)` lies ([\d.e-]+) from the limit's for m/M = ([\d.e-]+) and (\w+) times closer for")
    check(gap, gaps[0], "distance to the limit's gait at m/M = 1e-3")
    assert float(ratio) == 1e-3 and closer == "ten"


def test_variational_jacobian_matches_finite_differences():
    w = resolve_walker("goswami_compass")
    stride = w.make_stride(GAMMA3)
    x = np.array(REFERENCE_GAITS["goswami_compass"][1])
    _, J, why = stride.linearised(x)
    assert why == ""
    np.testing.assert_allclose(J, stride_jacobian(stride, x, 1e-6), atol=5e-7)


def test_restriction_drops_exactly_the_section_constraint():
    """The full Jacobian's eigenvalues are the section multipliers plus one zero: the new
    swing foot is on the ground after every step."""
    w = resolve_walker("goswami_compass")
    gait = find_periodic_gait(w.make_stride(GAMMA3), REFERENCE_GAITS["goswami_compass"][1])
    full = np.linalg.eigvals(gait.jacobian)
    zero = full[np.argmin(np.abs(full))]
    assert abs(zero) < 1e-7
    rest = np.delete(full, np.argmin(np.abs(full)))
    np.testing.assert_allclose(sorted(rest, key=lambda z: (z.real, z.imag)),
                               sorted(gait.multipliers, key=lambda z: (z.real, z.imag)), atol=1e-9)


def test_goswami_compass_gait_at_3_degrees_against_closed_form():
    """The compass gait of Goswami et al. (1998) at 3 degrees: fixed point, step time and
    multipliers from the multibody kernel equal those of the hand-written model (its own
    fixed point by Newton on its stride map, multipliers by central differences)."""
    w = resolve_walker("goswami_compass")
    gait = find_periodic_gait(w.make_stride(GAMMA3), REFERENCE_GAITS["goswami_compass"][1])
    from scipy.optimize import fsolve
    x_cf = fsolve(lambda x: cf.stride(x, GAMMA3)[0] - x, gait.x + 1e-4, xtol=1e-13)
    np.testing.assert_allclose(gait.x, x_cf, atol=1e-8)
    assert gait.step_time == pytest.approx(cf.stride(x_cf, GAMMA3)[1], abs=1e-8)
    J = np.column_stack([(cf.stride(x_cf + e, GAMMA3)[0] - cf.stride(x_cf - e, GAMMA3)[0]) / 2e-6
                         for e in 1e-6 * np.eye(4)])
    lam_cf, _ = restricted_multipliers(J, w.make_stride(GAMMA3).constraint_rows(x_cf))
    np.testing.assert_allclose(np.abs(gait.multipliers), np.abs(lam_cf), atol=1e-6)
    assert gait.stable and 0.5 < gait.max_abs_multiplier < 0.65


@pytest.mark.parametrize("name", ["simplest_walker", "garcia_limit", "goswami_compass"])
def test_reference_gaits_are_fixed_points(name):
    """The continuation starts stored in gaitforge.hybrid.passive are this code's fixed points
    (to their 9-10 printed digits)."""
    w = resolve_walker(name)
    s, x = w.reference
    gait = find_periodic_gait(w.make_stride(s), x)
    np.testing.assert_allclose(gait.x, x, atol=2e-8)


def test_example_files_walk_like_the_builtins():
    from importlib import resources
    for name in ("simplest_walker", "goswami_compass"):
        path = str(resources.files("gaitforge") / "examples" / f"{name}.toml")
        a = find_periodic_gait(resolve_walker(path).make_stride(0.02), REFERENCE_GAITS[name][1])
        b = find_periodic_gait(resolve_walker(name).make_stride(0.02), REFERENCE_GAITS[name][1])
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)

