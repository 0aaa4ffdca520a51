"""``gaitforge passive`` and ``gaitforge stability`` end to end, and the replay of a saved
five-link gait against the collocation's own interval re-integration."""

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gaitforge.cli import main

KEYS = {"status", "slope", "step_time", "step_length", "post_impact_q", "post_impact_v",
        "eigenvalues", "max_abs_eigenvalue", "stable"}


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_passive_json(tmp_path):
    fig = tmp_path / "lam.png"
    code, out, err = run(["passive", "goswami_compass", "--slope", str(math.radians(3)), "--json",
                          "--figure", str(fig)])
    assert code == 0, err
    d = json.loads(out)
    assert KEYS <= set(d) and d["status"] == "ok" and d["stable"] is True
    assert len(d["eigenvalues"]) == 3 and all(len(z) == 2 for z in d["eigenvalues"])
    assert d["max_abs_eigenvalue"] == pytest.approx(max(math.hypot(*z) for z in d["eigenvalues"]))
    assert fig.stat().st_size > 1000


def test_passive_text_and_limit_model():
    code, out, _ = run(["passive", "garcia_limit", "--slope", "0.009"])
    assert code == 0 and "0.20031090" in out and "stable" in out


def test_passive_diagram(tmp_path):
    fig = tmp_path / "bif.png"
    code, out, err = run(["passive", "garcia_limit", "--slopes", "0.013:0.0165:6", "--json", "--figure", str(fig)])
    assert code == 0, err
    d = json.loads(out)
    assert len(d["branch"]) == 6 and d["bifurcations"][0]["kind"] == "period doubling"
    assert d["period_two"] and fig.stat().st_size > 1000


@pytest.mark.parametrize("argv, code, text", [
    (["passive", "nonesuch", "--slope", "0.01"], 2, "unknown passive walker"),
    (["passive", "goswami_compass", "--slope", "x"], 2, "not a number"),
    (["passive", "goswami_compass", "--slope", "2"], 2, "(-pi/2, pi/2)"),
    (["passive", "goswami_compass"], 2, "exactly one of"),
    (["passive", "garcia_limit", "--slopes", "0.02:0.01:3"], 2, "START < STOP"),
    (["passive", "garcia_limit", "--slope", "0.009", "--figure", "/proc/nope/f.png"], 2, "cannot write"),
    (["passive", "garcia_limit", "--slope", "-0.001"], 1, "no gait at slope"),
])
def test_passive_errors(argv, code, text):
    c, out, err = run(argv)
    assert c == code and text in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_stability_bad_input(tmp_path):
    bad = tmp_path / "g.json"
    bad.write_text('{"phases": [1, 2]}')
    c, _, err = run(["stability", str(bad)])
    assert c == 2 and "phase 1" in err
    c, _, err = run(["stability", str(tmp_path / "missing.json")])
    assert c == 2 and "cannot read" in err


@pytest.fixture(scope="module")
def five_link_gait(tmp_path_factory):
    """The five-link 12 m/min optimum (Hardt et al.), solved once through the CLI."""
    path = tmp_path_factory.mktemp("gait") / "g.json"
    code, out, err = run(["walk", "--speed", "12", "--save", str(path), "--json"])
    assert code == 0, err
    path.with_name("walk_output.json").write_text(out)  # the walk report, for the docs check
    return path


def test_stability_of_the_five_link_optimum(five_link_gait):
    """The open-loop multipliers of the optimal gait lie far outside the unit circle (the
    torso balances like an inverted pendulum; no feedback)."""
    code, out, err = run(["stability", str(five_link_gait), "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert len(d["eigenvalues"]) == 9 and d["stable"] is False
    assert d["max_abs_eigenvalue"] > 100
    # the orders of magnitude quoted in docs/passive_walking.md (-5.4e6, 2.5e3, 6.2)
    mods = sorted((math.hypot(*z) for z in d["eigenvalues"]), reverse=True)
    assert 1e6 < mods[0] < 1e7 and 1e3 < mods[1] < 1e4 and 3 < mods[2] < 12 and mods[3] < 1
    assert d["interval_defect"] < 1e-2


def test_stability_numbers_of_the_docs(five_link_gait):
    """docs/passive_walking.md, "Stability of a saved optimal gait": its numbers are this gait's,
    each within one unit of its last printed digit (tests/doc_numbers.py)."""
    from doc_numbers import DocPage, check
    from gaitforge import multibody as mb
    from gaitforge.hybrid.replay import load_saved_gait
    from gaitforge.models import five_link

    doc = DocPage("passive_walking.md")
    code, out, err = run(["stability", str(five_link_gait), "--json"])
    assert code == 0, err
    d = json.loads(out)
    walk = json.loads(five_link_gait.with_name("walk_output.json").read_text())
    defect, resim, clearance, fall = doc.numbers(
        r"ends up to ([\d.e-]+) from the next knot; `walk` reports `resim_error` = ([\d.e-]+) .*? clears the "
        r"ground by at most ([\d.]+) mm, scuffs and falls \(`fell at t = ([\d.]+) \(shank2 below the ground\)`")
    check(defect, d["interval_defect"], "interval re-integration error")
    check(resim, walk["resim_error"], "resim_error")
    gait, m = load_saved_gait(five_link_gait), five_link()
    swing = m.contact_names.index("foot2")
    heights = [mb.contact_points(m, q)[swing][1] for q in gait.phases[0].q]
    check(clearance, 1e3 * max(heights), "swing-foot clearance (mm)")
    assert d["open_loop_step"].startswith(f"fell at t = {fall} (shank2 below the ground)")
    coords, multipliers = doc.numbers(r"after liftoff: (\d+) coordinates, one section constraint, (\w+) multipliers")
    assert len(d["section_coordinates"]) == int(coords) and multipliers == "nine" and len(d["eigenvalues"]) == 9
    lam = sorted((complex(*z) for z in d["eigenvalues"]), key=lambda z: (-abs(z), -z.imag))
    printed = doc.numbers(r"\| (−?[\d.e]+), (−?[\d.e]+), (−?[\d.]+), (−?[\d.]+) ± ([\d.]+)i, ([\d.]+), ([\d.]+), "
                          r"(−?[\d.e-]+) and one at round-off level \(below ([\d.e-]+)\) \|")
    values = [lam[0].real, lam[1].real, lam[2].real, lam[3].real, abs(lam[3].imag), lam[5].real, lam[6].real,
              lam[7].real]
    for text, value in zip(printed[:8], values):
        check(text, value, "open-loop multiplier")
    assert abs(lam[8]) < float(printed[8])


def test_replay_agrees_with_collocation_reintegration(five_link_gait):
    """One single-support interval of the saved gait, re-simulated by the hybrid kernel under
    its torques (linear in time) and by the collocation's own dynamics (Hardt et al.'s contact
    dynamics without the Baumgarte term) through gaitforge.walking.verify: the same end state,
    hence the same deviation from the next knot."""
    from gaitforge.hybrid import simulate_phase
    from gaitforge.hybrid.replay import ReplayedTorques, load_saved_gait
    from gaitforge.models import five_link
    from gaitforge.walking.formulation_full import contact_dynamics
    from gaitforge.walking.verify import reintegrate_intervals

    gait, m = load_saved_gait(five_link_gait), five_link()
    ss = gait.phases[0]
    F = contact_dynamics(m, ("foot1",), 0, 0.0)

    def f(x, u):
        return np.concatenate([x[7:], np.asarray(F(x[:7], x[7:], u[:4], np.zeros(2))[0]).ravel()])

    k = 3
    t0, t1 = ss.t[k], ss.t[k + 1]
    x = np.column_stack([ss.q, ss.v])
    theirs = reintegrate_intervals(f, ss.t[k:k + 2], x[k:k + 2], ss.u[k:k + 2])[0]
    control = ReplayedTorques(np.array([0.0, t1 - t0]), ss.u[k:k + 2, :4])
    ph = simulate_phase(m, ss.q[k], ss.v[k], ("foot1",), control, duration=t1 - t0)
    mine = np.concatenate([ph.q[-1], ph.v[-1]])
    ref = solve_ivp(lambda t, y: f(y, control(t - t0)), (t0, t1), x[k], "DOP853", rtol=1e-11, atol=1e-11).y[:, -1]
    np.testing.assert_allclose(mine, ref, atol=1e-8)
    assert np.max(np.abs(mine - x[k + 1])) == pytest.approx(theirs, abs=1e-8)


def test_interval_sensitivity_of_the_replay_matches_finite_differences(five_link_gait):
    """The monodromy of a saved gait chains interval sensitivities; one interval's, with the
    replayed (time-dependent) torques, equals central differences of re-simulations."""
    from gaitforge.hybrid import simulate_phase
    from gaitforge.hybrid.replay import _interval, gait_stride_map, load_saved_gait
    from gaitforge.models import five_link

    gait, m = load_saved_gait(five_link_gait), five_link()
    stride, _ = gait_stride_map(m, gait)
    ss, control = gait.phases[0], stride.control[0]
    t = ss.t - ss.t[0]
    k = 4
    y0 = np.concatenate([ss.q[k], ss.v[k]])
    P0 = np.random.default_rng(0).normal(size=(14, stride.chart.dim))  # the compiled width
    _, Phi = _interval(stride.sensitivities.phases[0].rhs, m, control, t[k], t[k + 1], y0,
                       P0, stride.options)

    def end(y):
        def shifted(tt, q, v):
            return control(tt + t[k], q, v)
        ph = simulate_phase(m, y[:7], y[7:], ("foot1",), shifted, duration=t[k + 1] - t[k])
        return np.concatenate([ph.q[-1], ph.v[-1]])
    fd = np.column_stack([(end(y0 + e) - end(y0 - e)) / 2e-6 for e in 1e-6 * np.eye(14)]) @ P0
    np.testing.assert_allclose(Phi, fd, atol=2e-5 * max(1.0, np.max(np.abs(fd))))


def test_passive_model_file_by_heuristic_guess():
    """A model file has no stored gait: heuristic guesses, walked a few steps, then Newton —
    the same gait as the built-in (continued from its stored gait)."""
    from importlib import resources
    path = str(resources.files("gaitforge") / "examples" / "goswami_compass.toml")
    code, out, err = run(["passive", path, "--slope", "0.03", "--json"])
    assert code == 0, err
    code, ref, err = run(["passive", "goswami_compass", "--slope", "0.03", "--json"])
    a, b = json.loads(out), json.loads(ref)
    np.testing.assert_allclose(a["section_x"], b["section_x"], atol=1e-8)
    assert a["step_time"] == pytest.approx(b["step_time"], abs=1e-8)
