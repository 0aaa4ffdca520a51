"""The computed numbers of docs/passive_walking.md's Results equal what the code computes.

Each printed number is compared within one unit of its last printed digit
(tests/doc_numbers.py), except the fixed points printed to 10–12 digits: those within 1e-10,
the Newton tolerance (``find_periodic_gait``'s ``tol``) and the size of the integration noise.
The published values beside them are checked by test_hybrid_periodic.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from doc_numbers import DocPage, check
from gaitforge.hybrid.continuation import continue_in_slope
from gaitforge.hybrid.passive import REFERENCE_GAITS, bifurcation_diagram, gait_at, resolve_walker
from gaitforge.hybrid.periodic import find_periodic_gait
from gaitforge.hybrid.simplest import LimitWalker

DOC = DocPage("passive_walking.md")
FIXED_POINT_TOL = 1e-10


def _close(printed: str, value: float, what: str) -> None:
    assert abs(float(printed) - value) <= FIXED_POINT_TOL, f"{what}: the doc prints {printed}, computed {value!r}"


def _pair(re_im: tuple[str, str], lam: np.ndarray, what: str) -> None:
    """A printed ``a ± bi`` against the complex pair of ``lam`` with the largest imaginary part."""
    z = lam[np.argmax(lam.imag)]
    check(re_im[0], z.real, f"{what} (real part)")
    check(re_im[1], z.imag, f"{what} (imaginary part)")


def _row(label: str) -> list[str]:
    """The cells of the table row starting with ``label``."""
    start = DOC.text.index(f"| {label} |")
    end = DOC.text.index(" | ", start + len(label) + 4)
    cells = DOC.text[start:].split(" | ")
    assert end > start
    return [c.strip(" |") for c in cells[1:6]]


def test_simplest_walker_rows():
    w = resolve_walker("simplest_walker")
    g = find_periodic_gait(w.make_stride(0.009), REFERENCE_GAITS["simplest_walker"][1])
    state = [g.x[0] + 0.009, g.x[2], g.x[0] - g.x[1], g.x[2] - g.x[3]]  # [θ, θ', φ, φ'] (Garcia's angles)
    computed = DOC.numbers(r"`\[θ, θ', φ, φ'\]` \| (−?[\d.]+), (−?[\d.]+), (−?[\d.]+), (−?[\d.]+) \|")
    for printed, value, name in zip(computed, state, ("θ", "θ'", "φ", "φ'")):
        _close(printed, value, f"near-simplest {name}")
    re_, im, tiny = DOC.numbers(r"\| its multipliers \| (−?[\d.]+) ± ([\d.]+)i, ([\d.e-]+) \|")
    _pair((re_, im), g.multipliers, "near-simplest multipliers")
    third = np.min(np.abs(g.multipliers))
    assert third < 1e-9 and float(tiny) < 1e-9  # round-off: both far below the others


def test_limit_walker_rows():
    long = find_periodic_gait(LimitWalker(0.009), [0.2, -0.2])
    th, thd = DOC.numbers(r"long-period gait θ\*, θ'\* \| (−?[\d.]+), (−?[\d.]+) \|")
    _close(th, long.x[0], "θ*")
    _close(thd, long.x[1], "θ'*")
    check(DOC.number(r"\| step period \| ([\d.]+) \|"), long.step_time, "step period")
    re_, im, mod = DOC.numbers(r"\| multipliers \| (−?[\d.]+) ± ([\d.]+)i, \\\|λ\\\| = ([\d.]+) \|")
    _pair((re_, im), long.multipliers, "limit walker multipliers")
    check(mod, long.max_abs_multiplier, "|λ|")
    short = find_periodic_gait(LimitWalker(0.009), [0.1939, -0.2039])
    th, thd = DOC.numbers(r"short-period gait θ\*, θ'\* \| (−?[\d.]+), (−?[\d.]+) \|")
    _close(th, short.x[0], "short θ*")
    _close(thd, short.x[1], "short θ'*")
    big, small = DOC.numbers(r"\| its multipliers \| ([\d.]+), ([\d.]+) \(unstable\)")
    check(big, np.max(short.multipliers.real), "short-period multiplier")
    check(small, np.min(short.multipliers.real), "short-period multiplier")


def test_limit_walker_period_doublings():
    d = bifurcation_diagram(resolve_walker("garcia_limit"), np.linspace(0.014, 0.0178, 12))
    (first,) = [b for b in d.period_one.bifurcations if b.kind == "period doubling"]
    (second,) = [b for b in d.period_two.bifurcations if b.kind == "period doubling"]
    check(DOC.number(r"\| first period doubling \| γ = ([\d.]+) \| \"stable"), first.slope, "first flip")
    check(DOC.number(r"\| second period doubling \(period 2 → 4\) \| γ = ([\d.]+) \|"), second.slope, "second flip")


@pytest.fixture(scope="module")
def compass():
    return resolve_walker("goswami_compass")


def test_compass_gait_at_3_degrees(compass):
    slope = DOC.number(r"At 3° \(γ = ([\d.]+) rad\)")
    check(slope, math.radians(3.0), "3° in rad")
    stride = compass.make_stride(math.radians(3.0))
    g = find_periodic_gait(stride, REFERENCE_GAITS["goswami_compass"][1])
    q, v = stride.chart.state(g.x)
    a1, a2 = DOC.numbers(r"\| leg angles `\(a1, a2\)` from the vertical \(rad\) \| (−?[\d.]+), (−?[\d.]+) \|")
    r1, r2 = DOC.numbers(r"\| leg rates `\(a1', a2'\)` \(rad/s\) \| (−?[\d.]+), (−?[\d.]+) \|")
    for printed, value, name in ((a1, g.x[0], "a1"), (a2, g.x[1], "a2"), (r1, g.x[2], "a1'"), (r2, g.x[3], "a2'")):
        check(printed, value, name)
    check(DOC.number(r"\| stance angle from the slope normal \| ([\d.]+) \|"), stride.stance_angle(g.x), "stance")
    vx, vy = DOC.numbers(r"\| hip velocity \(m/s\) \| (−?[\d.]+), (−?[\d.]+) \|")
    base = stride.chart.base
    check(vx, v[base[0]], "hip velocity x")
    check(vy, v[base[1]], "hip velocity y")
    T, L = DOC.numbers(r"\| step period, step length \| ([\d.]+) s, ([\d.]+) m \|")
    check(T, g.step_time, "step period")
    check(L, g.step_length, "step length")
    re_, im, real, mod = DOC.numbers(r"\| multipliers \| (−?[\d.]+) ± ([\d.]+)i, ([\d.]+) "
                                     r"\(\\\|λ\\\|max = ([\d.]+), stable\) \|")
    _pair((re_, im), g.multipliers, "compass multipliers")
    check(real, np.max(g.multipliers.real[np.abs(g.multipliers.imag) < 1e-12]), "real multiplier")
    check(mod, g.max_abs_multiplier, "max |λ|")
    assert g.stable
    assert q.shape == v.shape


def test_compass_first_period_doubling(compass):
    rad, deg = DOC.numbers(r"\| first period doubling \| γ = ([\d.]+) rad = ([\d.]+)° \|")
    br = continue_in_slope(compass.make_stride, np.radians(np.linspace(4.0, 4.6, 4)),
                           REFERENCE_GAITS["goswami_compass"][1])
    (flip,) = [b for b in br.bifurcations if b.kind == "period doubling"]
    check(rad, flip.slope, "flip slope (rad)")
    check(deg, math.degrees(flip.slope), "flip slope (deg)")


def _multipliers_cell(lam: np.ndarray) -> list[float]:
    """The printed order: a complex pair as (re, |im|), then the real ones, by decreasing modulus."""
    out: list[float] = []
    for z in sorted(lam, key=lambda z: (-abs(z), -z.imag)):
        if z.imag < -1e-12:
            continue
        out += [z.real, abs(z.imag)] if z.imag > 1e-12 else [z.real]
    return out


def test_compass_across_slopes(compass):
    for deg in ("1.0", "2.0", "3.0", "4.0", "4.3", "5.0"):
        stance, T, L, lam_text, mod = _row(deg)
        stride = compass.make_stride(math.radians(float(deg)))
        g = gait_at(compass, math.radians(float(deg)))
        check(stance, stride.stance_angle(g.x), f"{deg}°: stance angle")
        check(T, g.step_time, f"{deg}°: step period")
        check(L, g.step_length, f"{deg}°: step length")
        check(mod.split()[0], g.max_abs_multiplier, f"{deg}°: max |λ|")
        printed = [float(x) for x in lam_text.replace("±", ", ").replace("i", "").replace("−", "-").split(",")]
        np.testing.assert_allclose(printed, _multipliers_cell(g.multipliers), atol=1e-4, err_msg=f"{deg}°")
        assert ("unstable" in mod) == (not g.stable)


def _default(fn, name: str):
    """The default value of ``fn``'s keyword ``name``, as the code has it."""
    import inspect

    return inspect.signature(fn).parameters[name].default


def test_choices_table_is_the_code_defaults():

    from gaitforge.hybrid import continuation, periodic
    from gaitforge.hybrid.simulate import SimulationOptions
    from gaitforge.hybrid.walkers import simplest_walker

    opts = SimulationOptions()
    check(DOC.number(r"\| touchdown arming \| ([\d.e-]+) \(model length units\)"), opts.arm_distance, "arming")
    tol = DOC.number(r"\| integration tolerance \| rtol = atol = ([\d.e-]+) \(DOP853\) \|")
    assert float(tol) == opts.rtol == opts.atol and opts.method == "DOP853"
    assert float(DOC.number(r"\| Newton tolerance \| max \\\|P\(x\) − x\\\| < ([\d.e-]+) \|")) \
        == _default(periodic.find_periodic_gait, "tol")
    h = _default(periodic.stride_jacobian, "h")
    assert float(DOC.number(r"\| finite-difference step \| ([\d.e-]+) \(relative\)")) == h
    xtol = _default(continuation.locate_flip, "xtol")
    assert float(DOC.number(r"\| flip location \| Brent's method, ([\d.e-]+) rad \|")) == xtol
    amp = _default(continuation.period_two_branch, "amplitude")
    assert float(DOC.number(r"\| period-2 start \| ([\d.]+) along the flip eigenvector")) == amp
    factor = DOC.number(r"\| leg inertia of a point mass \| ([\d.e-]+) m l² \|")
    m = simplest_walker(foot_mass=2.0, leg_length=1.5)
    legs = [b for b in m.bodies if b.name.startswith("leg")]
    assert legs and all(math.isclose(b.inertia, float(factor) * b.mass * 1.5**2, rel_tol=1e-12) for b in legs)


def test_method_sections_quote_the_code_defaults():

    from gaitforge.hybrid import continuation, passive, periodic
    from gaitforge.hybrid.simulate import SimulationOptions

    opts = SimulationOptions()
    tol, arm = DOC.numbers(r"with `solve_ivp` \(DOP853, rtol = atol = ([\d.e-]+)\) .*? armed only while it is "
                           r"`arm_distance` = ([\d.e-]+) ahead")
    assert float(tol) == opts.rtol == opts.atol and float(arm) == opts.arm_distance
    h = _default(periodic.stride_jacobian, "h")
    assert float(DOC.number(r"Central finite differences of whole steps \(h = ([\d.e-]+)\)")) == h
    newton = _default(periodic.find_periodic_gait, "tol")
    assert float(DOC.number(r"converged when `max \|P\(x\) − x\| < ([\d.e-]+)`")) == newton
    xtol = _default(continuation.locate_flip, "xtol")
    assert float(DOC.number(r"Brent's method on `min Re λ \+ 1` to ([\d.e-]+) rad")) == xtol
    amp = _default(continuation.period_two_guess, "amplitude")
    assert float(DOC.number(r"the period-1 gait displaced by ([\d.]+) along the flip eigenvector")) == amp
    steps = _default(passive._settle, "steps")
    assert DOC.number(r"each first walked for (\w+) steps") == {8: "eight"}.get(steps)
