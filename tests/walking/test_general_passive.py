"""Cross-check of the walking optimiser against the passive walker: on the slope where the
compass gait of Goswami, Thuilot & Espiau (1998) walks passively, at the passive gait's own
speed and step, the least integral of u^2 is (numerically) zero and the optimum *is* the passive
gait.

Independent routes: the passive gait is a fixed point of the hybrid stride map found by Newton's
method on simulated steps (:mod:`gaitforge.hybrid`); the optimum is a direct collocation of the
general walking problem (:mod:`gaitforge.walking.general_gait`) with hip motors. The model is
the passive walker's own (hip as floating base, point masses), with both hip joints actuated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitforge.contact_sequence import instantaneous_transfer
from gaitforge.hybrid.passive import gait_at, resolve_walker
from gaitforge.multibody.model import ModelBuilder
from gaitforge.walking.biped import JointLimits
from gaitforge.walking.formulation_general import GeneralProblem
from gaitforge.walking.general_gait import solve_general_gait

SLOPE = math.radians(3.0)  # Goswami et al.'s nominal slope


def _motored_compass(hip_mass=10.0, leg_mass=5.0, leg_length=1.0, leg_com=0.5):
    """:func:`gaitforge.hybrid.walkers.goswami_compass` with both hip joints actuated."""
    b = ModelBuilder("goswami_compass_motors", gravity=9.81)
    b.floating_base("hip", mass=hip_mass, inertia=hip_mass * leg_length**2)
    for i in (1, 2):
        b.body(f"leg{i}", "hip", "revolute", f"a{i}", mass=leg_mass, com=(0.0, -leg_com),
               inertia=1e-9 * leg_mass * leg_length**2, actuated=True)
        b.contact(f"foot{i}", f"leg{i}", (0.0, -leg_length))
    return b.build()


@pytest.fixture(scope="module")
def passive_and_optima():
    passive = gait_at(resolve_walker("goswami_compass"), SLOPE)
    model = _motored_compass()
    speed = passive.step_length / passive.step_time * 60.0  # m/min
    limits = JointLimits({"a1": (-1.2, 1.2), "a2": (-1.2, 1.2)}, {"a1": 50.0, "a2": 50.0})
    optima = {}
    for slope in (0.0, -SLOPE):  # the walking problem's slope is positive uphill
        pr = GeneralProblem(model, instantaneous_transfer("foot1", "foot2"), speed=speed,
                            step_length=passive.step_length, slope=slope, limits=limits, ground_clearance=False)
        optima[slope] = solve_general_gait(pr, mesh_tol=0.01)
    return passive, optima


def test_on_the_passive_slope_the_least_torque_is_zero(passive_and_optima):
    _, optima = passive_and_optima
    level, down = optima[0.0], optima[-SLOPE]
    assert level.success and down.success
    # level ground needs the motors; the passive slope does not (IPOPT's tolerance leaves ~1e-8)
    assert level.integral_u2 > 100.0
    assert down.integral_u2 < 1e-6 * level.integral_u2


def test_the_optimum_on_the_passive_slope_is_the_passive_gait(passive_and_optima):
    passive, optima = passive_and_optima
    ph = optima[-SLOPE].phases[0]
    q0, v0 = np.asarray(ph.q)[0], np.asarray(ph.v)[0]
    # the optimiser's angles are measured in the slope's frame, the passive walker's from the
    # vertical: the legs' absolute angles differ by the slope, their rates not at all
    phi = q0[0]
    legs = np.array([phi + q0[3], phi + q0[4]]) - SLOPE
    assert np.allclose(legs, passive.x[:2], atol=1e-4), (legs, passive.x[:2])
    assert np.allclose(v0[3:5], passive.x[2:], rtol=1e-4, atol=1e-5), (v0[3:5], passive.x[2:])


# ---------------------------------------------------------------------------- compass_gait.toml
COMPASS_FILE = "src/gaitforge/examples/compass_gait.toml"


@pytest.fixture(scope="module")
def compass_file_optima():
    """The shipped compass gait (leg 1 as the base, its own hip motor) walking at the speed and
    step of the passive gait of the walker derived from it
    (:func:`gaitforge.hybrid.walkers.compass_from_model`), on slopes from level to that gait's."""
    from gaitforge.modelfile import resolve_multibody_model
    from gaitforge.walking.from_model import problem_from_description

    passive = gait_at(resolve_walker(COMPASS_FILE), SLOPE)
    speed = passive.step_length / passive.step_time * 60.0
    desc = resolve_multibody_model(COMPASS_FILE)
    optima = {}
    for share in (0.0, 0.5, 0.9, 1.0):
        pr = problem_from_description(desc, {}, speed=speed, step_length=passive.step_length, slope=-share * SLOPE)
        optima[share] = solve_general_gait(pr, mesh_tol=0.01)
    return passive, optima


def test_the_compass_file_needs_ever_less_torque_towards_the_passive_slope(compass_file_optima):
    """Independent routes: the passive gait is a fixed point of the derived walker's simulated
    stride map; the optima are collocations of the file's own model (leg 1 as base, the hip
    sphere's inertia turning with it). Least integral of u^2 falls monotonically with the
    slope and at the passive slope is below 1e-5 of level ground's (measured 5e-7: the hip
    sphere's 0.01 kg m^2, which the walker carries on a decoupled rotor, and IPOPT's tolerance)."""
    _, optima = compass_file_optima
    assert all(g.success for g in optima.values())
    u2 = [optima[s].integral_u2 for s in (0.0, 0.5, 0.9, 1.0)]
    assert u2[0] > 100.0
    assert all(a > b for a, b in zip(u2, u2[1:])), u2
    assert u2[-1] < 1e-5 * u2[0]


def test_the_compass_file_optimum_on_the_passive_slope_is_the_derived_walkers_gait(compass_file_optima):
    """Leg angles from the vertical and rates just after heel strike agree with the passive
    fixed point (the file's stance leg is its base: absolute angle phi, swing leg phi + h):
    angles to 1e-3 rad, rates to 0.01 rad/s. The file's gait is not exactly the walker's: its hip
    sphere (0.01 kg m^2) turns with the stance leg and changes legs at the swap, an angular
    momentum of order 0.01 x the legs' rate difference (0.5 rad/s), 0.004 rad/s on the swing
    leg's 1.5 kg m^2 about the hip (measured: 0.008 rad/s on the swing leg, 5e-4 on the stance leg)."""
    passive, optima = compass_file_optima
    ph = optima[1.0].phases[0]
    q0, v0 = np.asarray(ph.q)[0], np.asarray(ph.v)[0]
    legs = np.array([q0[0], q0[0] + q0[3]]) - SLOPE
    rates = np.array([v0[0], v0[0] + v0[3]])
    assert np.allclose(legs, passive.x[:2], atol=1e-3), (legs, passive.x[:2])
    assert np.allclose(rates, passive.x[2:], atol=1e-2), (rates, passive.x[2:])
