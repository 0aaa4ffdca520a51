"""Calibration, Tables IV–V, w_n(alpha), and the reproduce stages (called directly)."""

import json

import numpy as np
import pytest

from gaitforge.oscillation import calibration
from gaitforge.oscillation.calibrated import calibrated_values, read_calibration
from gaitforge.oscillation.params import FourLinkParams, TwoLinkParams
from gaitforge.oscillation.studies import TABLE_V_RANGE, alpha_dependence, beta_study, shank_mass_study


def test_calibration_reruns_and_matches_the_cache():
    fit = calibration.fit()
    stored = read_calibration()
    # the shipped file was fitted to today's targets and settings ...
    assert calibration.stored_settings_match(stored)
    cached = stored["values"]
    for k in calibration.UNKNOWNS:
        # the cache must be the fit's own output (1e-6: least-squares termination tolerance)
        assert fit.values[k] == pytest.approx(cached[k], rel=1e-6)
    # every target is reproduced within 0.3 % (1 % is the tolerance the reproduction uses on Table III)
    assert max(abs(r) for r in fit.residuals.values()) < 3e-3
    # and lands within 5 % of the round values an earlier hand reconstruction from Table III gave
    assert fit.values["m"] == pytest.approx(5.0, rel=0.05)
    assert fit.values["m1"] == pytest.approx(1.36, rel=0.05)
    assert fit.values["eps"] * fit.values["l"] == pytest.approx(0.05, rel=0.05)
    assert fit.values["alpha_two"] == pytest.approx(0.70, rel=0.05)


def test_defaults_come_from_the_calibration():
    vals = calibrated_values()
    p = TwoLinkParams()
    assert (p.m, p.l, p.eps, p.alpha) == (vals["m"], vals["l"], vals["eps"], vals["alpha_two"])
    assert FourLinkParams().m1 == vals["m1"]


def test_table_iv_beta_nearly_constant():
    rows = beta_study(keep_inertia=True)
    betas = [r["beta_n"] for r in rows]
    # paper: 0.63 for every row; we predict a spread under 0.015 and values within 0.03 of 0.63
    assert max(betas) - min(betas) < 0.015
    assert all(abs(b - 0.63) < 0.03 for b in betas)
    np.testing.assert_allclose([r["m2"] * r["b"] ** 2 for r in rows], 20 * 0.25**2, rtol=1e-12)


def test_table_v_beta_varies_over_the_papers_range():
    betas = [r["beta_n"] for r in beta_study(keep_inertia=False)] + [r["beta_n"] for r in shank_mass_study()]
    # paper: 0.53-0.72; our reconstruction spans 0.56-0.70 (within 0.03 of each end)
    assert min(betas) == pytest.approx(TABLE_V_RANGE[0], abs=0.03)
    assert max(betas) == pytest.approx(TABLE_V_RANGE[1], abs=0.03)
    # heavier thighs (b fixed) raise beta; heavier shanks lower it
    v = [r["beta_n"] for r in beta_study(keep_inertia=False)]
    assert all(a < b for a, b in zip(v, v[1:]))


def test_omega_n_depends_on_alpha():
    d = alpha_dependence(TwoLinkParams(), [0.3, 1.0])
    # regression guard: the values first computed for the two-link model (8.1 at alpha 0.3, 10.0 at 1.0)
    assert d["omega_n"][0] == pytest.approx(8.1, abs=0.3)
    assert d["omega_n"][1] == pytest.approx(10.0, abs=0.3)


def test_reproduce_stages_contract():
    from gaitforge.reproduce.khan_chen import stages
    from gaitforge.reproduce.stage import Context, Stage, StageOutput

    st = stages()
    assert all(isinstance(s, Stage) and s.paper == "khan_chen" for s in st)
    assert len({s.key for s in st}) == len(st)
    calls = []
    by_key = {s.key: s for s in st}
    ctx = Context(quick=True, progress=lambda d, t, label: calls.append((d, t)))
    out = by_key["khan_chen_table3"].run(ctx)
    assert isinstance(out, StageOutput) and calls and calls[-1][0] == calls[-1][1]
    comp = {c.quantity: c for c in out.comparisons}
    assert comp["ω_n four-link k_o=250"].fitted and not comp["ω_o torque four-link k_o=250"].fitted
    four = comp["min torque cost four-link"]
    assert four.paper == 90.11 and 50 < four.ours < 65  # the reported discrepancy, computed
    assert "90.11" in out.text


def test_figure_stages_build_figures_and_gif(tmp_path):
    from gaitforge.reproduce.khan_chen import stages
    from gaitforge.reproduce.stage import Context

    by_key = {s.key: s for s in stages()}
    out = by_key["khan_chen_figure5"].run(Context(quick=True))
    assert "khan_chen_fig5" in out.figures
    gif = tmp_path / "gait.gif"
    out.animations["khan_chen_fig5_gait"](gif)
    from PIL import Image

    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames > 5


def test_every_stage_runs_quick():
    """The whole Khan & Chen pipeline in quick mode: outputs are well formed."""
    from matplotlib.figure import Figure

    from gaitforge.io import to_jsonable
    from gaitforge.reproduce.khan_chen import stages
    from gaitforge.reproduce.stage import Context

    for st in stages():
        out = st.run(Context(quick=True))
        assert out.text.strip(), st.key
        assert all(isinstance(f, Figure) for f in out.figures.values())
        for t in out.tables:
            assert all(len(r) == len(t.columns) for r in t.rows), t.name
        json.dumps(to_jsonable(out.raw))  # raw must be JSON-able
        for c in out.comparisons:
            if c.tolerance is not None and c.relative_difference is not None:
                assert abs(c.relative_difference) <= c.tolerance, (st.key, c)
