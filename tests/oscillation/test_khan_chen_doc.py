"""Every number of docs/khan_chen.md §6–9 equals what the code computes (or declares).

Each printed number is compared with the computation within one unit of its last printed
digit (tests/doc_numbers.py says why); qualitative words ("diverges", "hundreds", "above") are
asserted on the computed values. The §7 calibration table is generated
(``docs/make_khan_chen.py``) and compared with the stored calibration record, which
tests/oscillation/test_calibrated.py checks against a fresh fit.
"""

from __future__ import annotations

import importlib.util
import inspect

import numpy as np
import pytest

from doc_numbers import DOCS, DocPage, check
from gaitforge.errors import InputError
from gaitforge.oscillation import calibration as cal
from gaitforge.oscillation.calibrated import read_calibration
from gaitforge.oscillation.models import linear_matrices
from gaitforge.oscillation.natural_oscillation import natural_oscillation
from gaitforge.oscillation.optimal_gait import GaitProblem, optimal_gait
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams
from gaitforge.oscillation.simulate import simulate, summarize
from gaitforge.oscillation.studies import (
    MIN_COST_PAPER,
    TABLE_IV_ALPHA2,
    TABLE_IV_PAPER,
    TABLE_V_RANGE,
    alpha_dependence,
    beta_study,
    cost_surface_four_link,
    cost_surface_two_link,
    shank_mass_study,
)
from gaitforge.reproduce import khan_chen as kc

DOC = DocPage("khan_chen.md")


class _Full:
    quick = False


@pytest.fixture(scope="module")
def simulations():
    """The simulation stage's four-link cases, full length, as the stage runs them."""
    out = {}
    for label, p, knee, duration in kc._simulation_cases(_Full()):
        if p.name == "four-link":
            out[label] = kc._simulate_case(p, knee, duration)
    return out


# --------------------------------------------------------------------------- §6
def test_section_6_knee_relay_in_the_describing_function():
    nk = natural_oscillation(FourLinkParams(), knee_sign=+1.0)
    b, w = DOC.numbers(r"the only fixed point is `β_n = ([\d.]+)` \(`ω_n = ([\d.]+)` rad/s\)")
    check(b, nk.beta_n, "β_n with the printed relay")
    check(w, nk.omega_n, "ω_n with the printed relay")
    near = DOC.number(r"leaves no natural oscillation near `β = ([\d.]+)` either way")
    assert float(near) == cal.PAPER_TARGETS["beta_n four-link k_o=250"]
    assert "with the restoring sign there is none" in DOC.text
    with pytest.raises(InputError):
        natural_oscillation(FourLinkParams(), knee_sign=-1.0)
    check(DOC.number(r"\(`F_n = (\d+)` N·m\)"), FourLinkParams().F_n, "F_n")


def test_section_6_what_the_knee_options_do_to_the_gait(simulations):
    off = simulations["four-link, μ = 0, no T_k"][1]
    printed = simulations["four-link, μ = 0.5, T_k as printed"][1]
    shank = simulations["four-link, μ = 0.5, restoring on shank only"][1]
    cap, cap_res = simulations["four-link, μ = 0.5, restoring knee cap"][1], \
        simulations["four-link, μ = 0.5, restoring knee cap"][0]
    cap0 = simulations["four-link, μ = 0, restoring knee cap"][1]

    check(DOC.number(r"What they do to the gait \((\d+) s from the natural oscillation"), off["t_end"], "duration")
    fft, wn = DOC.numbers(r"sustained at `ω_n` \(FFT ([\d.]+) vs ([\d.]+) rad/s\)")
    assert off["status"] == "completed"
    check(fft, off["omega_dominant"], "FFT frequency without T_k")
    check(wn, off["omega_n"], "ω_n")
    check(DOC.number(r"the knee hyperextends by up to ([\d.]+) rad"), off["max_hyperextension"], "hyperextension")
    assert off["beta_n"] < 1  # "β_n < 1: the shank swings further than the thigh"

    assert printed["status"] == shank["status"] == "diverged"
    check(DOC.number(r"`printed` diverges \(a link passes 90°\) after ([\d.]+) s"), printed["t_end"], "printed")
    check(DOC.number(r"`restoring-shank` also diverges, after ([\d.]+) s"), shank["t_end"], "restoring-shank")

    below, first, most, over = DOC.numbers(r"`restoring` cuts the hyperextension to below ([\d.]+) rad for the "
                                           r"first (\d+) s \(`μ = 0.5`\) and to at most ([\d.]+) rad over (\d+) s")
    assert cap["max_hyperextension_first_2s"] < float(below) and float(first) == 2.0
    assert FourLinkParams().mu == 0.5
    check(most, cap["max_hyperextension"], "knee-cap hyperextension over the run")
    check(over, cap["t_end"], "knee-cap duration")
    pct, fft, wn = DOC.numbers(r"raises the frequency by about (\d+) % \(FFT ([\d.]+) vs ([\d.]+) rad/s\)")
    check(pct, 100 * cap["relative_frequency_error"], "frequency rise (%)")
    check(fft, cap["omega_dominant"], "knee-cap FFT frequency")
    check(wn, cap["omega_n"], "ω_n")
    a1, a2 = DOC.numbers(r"the amplitude grows \(([\d.]+) → ([\d.]+) rad even with `μ = 0.5`")
    check(a1, np.max(cap["amplitude_first_half"]), "knee-cap peak amplitude, first half")
    # after about 6 s the knee-cap motion is sensitive (the doc's scatter paragraph: runs at two
    # tolerances, or two builds of the same libraries, part): the late peak is held to the
    # scatter the doc states, not to its printed digits
    scatter = float(DOC.number(r"the peak amplitude and the largest hyperextension within (\d+) %"))
    late = np.max(cap["amplitude_second_half"])
    assert abs(late / float(a2) - 1) < scatter / 100, f"late peak {late:.4g} against the printed {a2}"
    assert cap0["status"] == "diverged"
    check(DOC.number(r"undamped, the model leaves its range after ([\d.]+) s"), cap0["t_end"], "undamped knee cap")
    assert "hundreds of relay switches" in DOC.text and 100 <= cap_res.n_switches < 1000


def test_section_6_knee_cases_are_integrated_at_the_stated_tolerance():
    tight, default = DOC.numbers(r"the stage integrates the knee cases at `rtol = ([\d.e-]+)`.*?"
                                 r"`simulate.simulate` integrates .*?\(DOP853, `rtol ([\d.e-]+)`\)")
    assert kc.KNEE_RTOL == float(tight)
    sig = inspect.signature(simulate).parameters
    assert sig["rtol"].default == float(default) and sig["q_limit"].default == np.pi / 2


@pytest.mark.slow
def test_section_6_knee_cap_statistics_scatter_little_with_the_tolerance(simulations):
    # a second 10 s knee-cap run at a tighter tolerance; the fast tests check KNEE_RTOL itself
    res, stats = simulations["four-link, μ = 0.5, restoring knee cap"]
    tighter = simulate(FourLinkParams(), duration=10.0, knee="restoring", rtol=1e-11, atol=1e-13)
    t_part = DOC.number(r"trajectories integrated at `rtol` 1e-10 and 1e-11 part \(by 0.01 rad\) after about (\d+) s")
    freq, rest = DOC.numbers(r"the frequency agrees within ([\d.]+) %, the peak amplitude and the largest "
                             r"hyperextension within (\d+) %")
    apart = np.max(np.abs(res.q - tighter.q), axis=0) > 0.01
    check(t_part, res.t[np.argmax(apart)], "time the trajectories part (s)")
    other = summarize(tighter, stats["omega_n"])
    assert abs(other["omega_dominant"] / stats["omega_dominant"] - 1) < float(freq) / 100
    assert abs(other["max_hyperextension"] / stats["max_hyperextension"] - 1) < float(rest) / 100
    peak, peak_tight = np.max(stats["amplitude_second_half"]), np.max(other["amplitude_second_half"])
    assert abs(peak_tight / peak - 1) < float(rest) / 100


# --------------------------------------------------------------------------- §7
def _generator():
    spec = importlib.util.spec_from_file_location("make_khan_chen", DOCS / "make_khan_chen.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_section_7_calibration_table_is_generated_from_the_stored_fit():
    gen = _generator()
    text = (DOCS / "khan_chen.md").read_text(encoding="utf-8")
    assert gen.generated_block(text, "calibration_table") == gen.calibration_table(read_calibration()), \
        "regenerate with: PYTHONPATH=src python docs/make_khan_chen.py"


def test_section_7_fitted_values_are_the_stored_ones():
    v = read_calibration()["values"]
    m, m1, eps, epsl, alpha, held = DOC.numbers(
        r"`m = ([\d.]+) kg`, `m1 = ([\d.]+) kg`, `ε = ([\d.]+)` \(`εl = ([\d.]+) cm`\), two-link "
        r"`α = ([\d.]+) rad`, with \*\*`l = (\d+) m` held\*\*")
    for printed, value, what in ((m, v["m"], "m"), (m1, v["m1"], "m1"), (eps, v["eps"], "eps"),
                                 (epsl, 100 * v["eps"] * v["l"], "eps l (cm)"), (alpha, v["alpha_two"], "alpha"),
                                 (held, cal.FIXED["l"], "held l")):
        check(printed, value, what)
    check(DOC.number(r"the four-link `α = ([\d.]+)` rad comes from Table IV"), FourLinkParams().alpha, "α")
    assert DOC.number(r"against (\w+) of the paper's own numbers") == "six" and len(cal.PAPER_TARGETS) == 6


def test_section_7_length_profile_and_free_fit():
    stored = read_calibration()["residuals"]
    r09, l09, r10, l10, r11, l11 = DOC.numbers(
        r"an rms residual of ([\d.]+) % at `l = ([\d.]+)`, ([\d.]+) % at `l = ([\d.]+)`, ([\d.]+) % at `l = ([\d.]+)`")
    assert float(l10) == cal.FIXED["l"]  # the held fit: its residuals are stored
    check(r10, 100 * np.sqrt(np.mean(np.square(list(stored.values())))), "rms residual at the held l")
    for row, printed in zip(cal.length_profile((float(l09), float(l11))), (r09, r11)):
        check(printed, 100 * row["rms_residual"], f"rms residual at l = {row['l']}")
    free = cal.fit({})
    fl, fm = DOC.numbers(r"a free fit drifts to `l = ([\d.]+)` with `m = ([\d.]+) kg`")
    check(fl, free.values["l"], "free-fit l")
    check(fm, free.values["m"], "free-fit m")


# --------------------------------------------------------------------------- §8
def test_section_8_the_four_link_minimum_cost():
    p = FourLinkParams()
    g = optimal_gait(p)
    head = DOC.numbers(r"## 8\. The four-link minimum cost: ([\d.]+) versus ([\d.]+) \(Nm\)²")
    cost, w, b, grid_cost, grid_w, grid_b, paper, pct = DOC.numbers(
        r"We get \*\*([\d.]+) \(Nm\)²\*\* at `ω_o = ([\d.]+)`, `β_o = ([\d.]+)` \(([\d.]+) at the grid point "
        r"([\d.]+)/([\d.]+)\) against the paper's \*\*([\d.]+)\*\*, (\d+) % lower")
    for printed, value, what in ((head[0], g.cost, "cost (heading)"), (cost, g.cost, "cost"), (w, g.omega_o, "ω_o"),
                                 (b, g.beta_o, "β_o"), (grid_cost, g.cost_grid, "grid cost"),
                                 (grid_w, g.omega_grid, "grid ω"), (grid_b, g.beta_grid, "grid β"),
                                 (pct, 100 * (1 - g.cost / MIN_COST_PAPER["four-link"]), "% lower")):
        check(printed, value, what)
    assert float(head[1]) == float(paper) == MIN_COST_PAPER["four-link"]
    two = DOC.number(r"The two-link ([\d.]+) is matched, but it was fitted")
    check(two, optimal_gait(TwoLinkParams()).cost, "two-link minimum cost")

    prob = GaitProblem.of(p)
    z, N = prob.shape_and_n(g.beta_o)
    J, _, _ = linear_matrices(p)
    stiff = 0.5 * np.linalg.norm((prob.S - N - g.omega_o**2 * J) @ z) ** 2
    damp = 0.5 * (g.omega_o * p.mu * np.linalg.norm(J @ z)) ** 2
    s, d = DOC.numbers(r"`½‖\(K_o \+ G_o − N − ω²J\)z‖²` is (\d+\.\d+) and the damping part `½ω²μ²‖Jz‖²` is (\d+\.\d+)")
    check(s, stiff, "stiffness part")
    check(d, damp, "damping part")
    mu, alpha = DOC.numbers(r"That depends on `ω_n`, `μ = ([\d.]+)`, `α = ([\d.]+)`")
    assert float(mu) == p.mu and float(alpha) == p.alpha


def test_section_8_what_would_give_the_paper_cost():
    from scipy.optimize import brentq

    paper = MIN_COST_PAPER["four-link"]
    g = optimal_gait(FourLinkParams())
    alpha_paper = brentq(lambda a: optimal_gait(FourLinkParams(alpha=a)).cost - paper, FourLinkParams().alpha, 1.5,
                         xtol=1e-4)
    a, factor = DOC.numbers(r"an amplitude of `α = ([\d.]+)` rad instead of [\d.]+ .*? or a factor ([\d.]+) in")
    check(a, alpha_paper, "α giving the paper's cost")
    check(factor, paper / g.cost, "cost ratio")
    rod = FourLinkParams(mass_layout="rod")
    rc, rb, rw = DOC.numbers(r"layout gives (\d+) but misses `β_n` \(([\d.]+)\) and `ω_n` \(([\d.]+)\)")
    nat = natural_oscillation(rod)
    check(rc, optimal_gait(rod).cost, "rod cost")
    check(rb, nat.beta_n, "rod β_n")
    check(rw, nat.omega_n, "rod ω_n")


# --------------------------------------------------------------------------- §9
def _listed(pattern: str, count: int) -> list[str]:
    text = DOC.number(pattern)
    values = [v.strip() for v in text.split(",")]
    assert len(values) == count, (pattern, values)
    return values


def test_section_9_table_iv():
    p = FourLinkParams()
    iv = beta_study(keep_inertia=True)
    check(DOC.number(r"\(`m2 b²` held at ([\d.]+) kg m²\)"), p.m2 * p.b**2, "m2 b²")
    for printed, row in zip(_listed(r"our `β_n` = ([\d., ]+) for `m2` = 10…30 kg", 5), iv):
        check(printed, row["beta_n"], f"Table IV β_n at m2 = {row['m2']}")
    assert [r["m2"] for r in iv] == [10.0, 15.0, 20.0, 25.0, 30.0]
    paper, pa0, pa1, oa0, oa1 = DOC.numbers(r"the paper prints ([\d.]+) throughout, with an `α2` column "
                                            r"\(([\d.]+) → ([\d.]+)\) that drifts like ours \(([\d.]+) → ([\d.]+)\)")
    assert set(TABLE_IV_PAPER.values()) == {float(paper)}
    assert (float(pa0), float(pa1)) == (TABLE_IV_ALPHA2[10.0], TABLE_IV_ALPHA2[30.0])
    check(oa0, iv[0]["alpha2"], "our α2 at m2 = 10")
    check(oa1, iv[-1]["alpha2"], "our α2 at m2 = 30")
    num, den, ratio, diff, fitted = DOC.numbers(r"nominal row \(([\d.]+)/([\d.]+) = ([\d.]+)\) differs by "
                                                r"([\d.]+) from its `β_n = ([\d.]+)`")
    assert float(num) == TABLE_IV_ALPHA2[p.m2] and float(den) == p.alpha
    check(ratio, TABLE_IV_ALPHA2[p.m2] / p.alpha, "paper's nominal ratio")
    check(diff, TABLE_IV_ALPHA2[p.m2] / p.alpha - cal.PAPER_TARGETS["beta_n four-link k_o=250"], "difference")
    assert float(fitted) == cal.PAPER_TARGETS["beta_n four-link k_o=250"]


def test_section_9_table_v():
    p = FourLinkParams()
    v, sh = beta_study(keep_inertia=False), shank_mass_study()
    lo, hi = DOC.numbers(r"only the range ([\d.]+)–([\d.]+) survives")
    assert (float(lo), float(hi)) == TABLE_V_RANGE
    b, times = DOC.numbers(r"with `b` held at ([\d.]+) m \(the thigh inertia changes (\d+)×\)")
    assert float(b) == p.b
    check(times, v[-1]["thigh_inertia"] / v[0]["thigh_inertia"], "thigh inertia ratio")
    for printed, row in zip(_listed(r"\(the thigh inertia changes \d+×\): `β_n` = ([\d., ]+)\. A second", 5), v):
        check(printed, row["beta_n"], f"Table V β_n at m2 = {row['m2']}")
    f0, f1, s0, s1 = DOC.numbers(r"scales the shank mass `m1` by ([\d.]+)–(\d+): `β_n` = ([\d.]+) … ([\d.]+)\.")
    assert (float(f0), float(f1)) == (sh[0]["factor"], sh[-1]["factor"])
    check(s0, sh[0]["beta_n"], "β_n at the lightest shank")
    check(s1, sh[-1]["beta_n"], "β_n at the heaviest shank")
    t0, t1 = DOC.numbers(r"Together: ([\d.]+)–([\d.]+) against the paper's")
    both = [r["beta_n"] for r in v + sh]
    check(t0, min(both), "lowest β_n")
    check(t1, max(both), "highest β_n")
    assert all(a < b for a, b in zip([r["beta_n"] for r in v], [r["beta_n"] for r in v][1:]))  # follows the
    assert all(a > b for a, b in zip([r["beta_n"] for r in sh], [r["beta_n"] for r in sh][1:]))  # inertia ratio


def test_section_9_amplitude_dependence():
    groups = DOC.numbers(r"two-link ([\d., ]+) rad/s at `α` = ([\d., ]+); four-link ([\d., ]+) at `α` = ([\d., ]+) "
                         r"\(`β_n` ([\d.]+) → ([\d.]+)\)")
    split = [[x.strip() for x in g.split(",")] for g in groups[:4]]
    for (omegas, alphas), p in (((split[0], split[1]), TwoLinkParams()), ((split[2], split[3]), FourLinkParams())):
        dep = alpha_dependence(p, [float(a) for a in alphas])
        for printed, value, a in zip(omegas, dep["omega_n"], alphas):
            check(printed, value, f"{p.name} ω_n at α = {a}")
    four = alpha_dependence(FourLinkParams(), [float(split[3][0]), FourLinkParams().alpha])
    check(groups[4], four["beta_n"][0], "four-link β_n at the smallest α")
    check(groups[5], four["beta_n"][1], "four-link β_n at the model's α")

    end, settle = DOC.numbers(r"stays within 2 % of its value at `α = ([\d.]+)` \(about ([\d.]+) rad for both models\)")
    alphas = np.linspace(0.1, float(end), 45)  # the ω_n(α) stage's grid
    for p in (TwoLinkParams(), FourLinkParams()):
        check(settle, kc._settled_from(alphas, alpha_dependence(p, alphas)["omega_n"]), f"{p.name} settling α")


def test_section_9_figures_4_and_5():
    lo, hi = DOC.numbers(r"moves over roughly half its nominal frequency between `α = ([\d.]+)` and ([\d.]+)")
    two = cost_surface_two_link(TwoLinkParams(), np.linspace(5, 15, 241), np.linspace(float(lo), float(hi), 51))
    valley = two["omega_min_per_alpha"]
    assert 0.4 < (valley.max() - valley.min()) / two["nominal"][0] < 0.6  # "roughly half"
    four = cost_surface_four_link(FourLinkParams(), np.linspace(8, 20, 241), np.linspace(0.2, 1.2, 101))
    w, b = DOC.numbers(r"The four-link surface over `\(ω, β\)` has its minimum at `ω = ([\d.]+)`, `β = ([\d.]+)`")
    check(w, four["argmin"][0], "Figure 4 minimum ω")
    check(b, four["argmin"][1], "Figure 4 minimum β")

    p = FourLinkParams(mu=0.0)
    nat = natural_oscillation(p)
    period = 2 * np.pi / nat.omega_n
    r = simulate(p, duration=3 * period, knee="off", sample_rate=400.0)  # the Figure 5 stage's run
    amp = np.max(np.abs(r.q[:, r.t >= period]), axis=1)
    ratio, beta_n, jogger = DOC.numbers(r"thigh/shank is ([\d.]+) — above the describing-function `β_n = ([\d.]+)` "
                                        r"\(the describing function keeps only the first harmonic\) and above the "
                                        r"paper's Muybridge jogger \(([\d.]+)\)")
    check(ratio, amp[1] / amp[0], "simulated amplitude ratio")
    check(beta_n, nat.beta_n, "β_n")
    check(jogger, kc.MUYBRIDGE_DEG[1] / kc.MUYBRIDGE_DEG[0], "Muybridge β")
    assert amp[1] / amp[0] > nat.beta_n and amp[1] / amp[0] > kc.MUYBRIDGE_DEG[1] / kc.MUYBRIDGE_DEG[0]
