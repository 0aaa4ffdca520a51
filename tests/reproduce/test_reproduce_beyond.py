"""The ``beyond`` pipeline (passive walking, closed-loop execution, open-loop stability): its
registration, its section of the report (synthetic stages), and its passive stage run for real."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from reproduce_synthetic import matplotlib_gif_writer, tiny_figure

from gaitforge.cli import main
from gaitforge.reproduce import beyond, runner
from gaitforge.reproduce.progress import Progress
from gaitforge.reproduce.report import PAPER_INFO
from gaitforge.reproduce.runner import MANIFEST, PAPERS, load_pipelines, read_manifest, run
from gaitforge.reproduce.stage import Comparison, Context, Stage, StageOutput, Table

QUIET = Progress(enabled=False)
TITLE = "Beyond the papers: passive walking and closed-loop execution"


def _synthetic_beyond(ctx: Context) -> StageOutput:
    return StageOutput(figures={"syn_beyond_fig": tiny_figure(1.0)},
                       animations={"syn_beyond_walk": matplotlib_gif_writer()},
                       tables=[Table("syn_beyond", "Synthetic multipliers", ["k", "|λ|"], [[1, 0.5]])],
                       comparisons=[Comparison("synthetic flip", 0.0151, 0.01509, "rad", tolerance=0.01)],
                       text="A synthetic *beyond* stage.")


def _stages():
    return [Stage("syn_hardt", "Synthetic Hardt", "hardt", lambda ctx: StageOutput(text="h")),
            Stage("syn_beyond", "Synthetic beyond stage", "beyond", _synthetic_beyond),
            Stage("syn_kc", "Synthetic Khan & Chen", "khan_chen", lambda ctx: StageOutput(text="k"))]


def test_beyond_is_registered_after_the_papers():
    assert PAPERS[-1] == "beyond" and PAPERS.index("hardt") < PAPERS.index("beyond")
    assert list(PAPER_INFO)[-1] == "beyond" and PAPER_INFO["beyond"][0] == TITLE
    found = load_pipelines(("beyond",))
    assert found.errors == ()
    assert [s.key for s in found.stages] == ["beyond_passive", "beyond_closed_loop", "beyond_stability", "beyond_feet"]
    assert {s.paper for s in found.stages} == {"beyond"}


def test_report_has_a_beyond_section_after_the_papers_with_embedded_figures(tmp_path):
    summary = run(_stages(), tmp_path, progress=QUIET, code="test")
    assert summary.ok
    html = (tmp_path / "report.html").read_text()
    sections = [html.index(f'<section id="paper-{p}">') for p in ("khan_chen", "hardt", "beyond")]
    assert sections == sorted(sections)
    beyond_html = html[sections[2]:html.index('<section id="about">')]
    assert f"<h2>{TITLE}</h2>" in beyond_html
    assert beyond_html.count('src="data:image/png;base64,') >= 1
    assert 'src="data:image/gif;base64,' in beyond_html
    assert "Synthetic multipliers" in beyond_html and "A synthetic <em>beyond</em> stage." in beyond_html
    assert f'href="#paper-beyond">{TITLE}</a>' in html  # in the contents
    assert read_manifest(tmp_path / "beyond" / "syn_beyond") is not None


def test_cli_only_beyond_runs_that_pipeline_alone(monkeypatch, tmp_path):
    monkeypatch.setattr(runner, "load_pipelines", lambda papers=PAPERS: runner.Pipelines(tuple(_stages())))
    assert main(["reproduce", "--out", str(tmp_path), "--quiet", "--only", "beyond"]) == 0
    status = {s["key"]: s["status"] for s in json.loads((tmp_path / "summary.json").read_text())["stages"]}
    assert status == {"syn_hardt": "not run", "syn_beyond": "done", "syn_kc": "not run"}


def _walk(speed, fell=False, lam=None):
    m = SimpleNamespace(cost_per_m_measured=550.0, cost_per_m_planned=500.0, speed_measured=12.1,
                        speed_planned=12.0, step_length_measured=0.12, step_length_planned=0.12,
                        max_tracking_error=0.004, steps_completed=4)
    res = SimpleNamespace(fell=fell, steps=(None,) * 4, steps_completed=4, fall_reason="")
    return {"speed": speed, "measures": m, "result": res, "pushed": res, "multipliers": lam, "residual": 1e-6}


def test_closed_loop_prose_is_computed_and_its_claims_checked():
    text = beyond._closed_loop_text([_walk(12.0, lam=np.array([0.12, 0.05]))], {}, quick=False)
    assert "+10.0 %" in text and "|λ| = 0.12" in text and "locally exponentially stable" in text
    m = {"50 m/min": dict(push_forward=0.9375, push_backward=6.5625, push_double_forward=5.625,
                          push_double_backward=2.8125, step_down=0.0, step_up=0.0, mass_heavier=0.1125,
                          mass_lighter=0.0)}
    margins = beyond._closed_loop_text([_walk(50.0)], m, quick=False)
    assert "up to 0.938 N·s forward and 6.56 N·s backward" in margins
    with pytest.raises(AssertionError):  # a multiplier outside the unit circle may not be called stable
        beyond._closed_loop_text([_walk(12.0, lam=np.array([1.3]))], {}, quick=False)
    with pytest.raises(AssertionError):  # nor a gait that fell be called walked
        beyond._closed_loop_text([_walk(12.0, fell=True)], {}, quick=True)


@pytest.fixture(scope="module")
def passive_quick(tmp_path_factory):
    """The real passive stage in quick mode, through the runner (a few seconds)."""
    out = tmp_path_factory.mktemp("beyond")
    stage = next(s for s in beyond.stages() if s.key == "beyond_passive")
    summary = run([stage], out, quick=True, progress=QUIET, report=False)
    assert summary.ok, summary.results[0].traceback
    return out / "beyond" / "beyond_passive"


def test_passive_stage_matches_the_published_values(passive_quick):
    """Garcia et al. (1998) and Bhounsule's check: every published number within the tolerance it
    is quoted to (the tolerances are the digits given; see beyond._garcia_comparisons)."""
    manifest = json.loads((passive_quick / MANIFEST).read_text())
    comps = [Comparison(**c) for c in manifest["comparisons"]]
    checked = [c for c in comps if c.tolerance is not None]
    assert len(checked) >= 15
    outside = [c.quantity for c in checked if abs(c.relative_difference) > c.tolerance]
    assert outside == []
    flip = next(c for c in comps if "first period doubling γ" in c.quantity)
    assert 0.0150 < flip.ours < 0.0152  # Garcia et al.: stable for 0 < γ < 0.015, flip near 0.0151


def test_passive_stage_outputs_and_prose(passive_quick):
    manifest = json.loads((passive_quick / MANIFEST).read_text())
    assert set(manifest["figures"]) >= {"beyond_simplest_multipliers", "beyond_simplest_bifurcation",
                                       "beyond_compass_multipliers", "beyond_compass_bifurcation"}
    data = json.loads((passive_quick / "beyond_passive.json").read_text())["data"]
    text = manifest["text"]
    assert f"{data['simplest_flip']:.6f}" in text
    assert f"{math.degrees(data['compass_flip']):.4f}°" in text
    assert f"{data['compass_3deg']['step_time']:.6f} s" in text
    lam = [complex(*z) for z in data["compass_3deg"]["multipliers"]]
    assert max(abs(z) for z in lam) < 1.0  # the 3° compass gait is stable
    assert math.radians(4.0) < data["compass_flip"] < math.radians(4.8)


def test_margin_text_states_the_computed_margins_and_every_zero():
    m = {"50 m/min": {"push_forward": 0.9375, "push_backward": 6.5625, "push_double_forward": 5.625,
                      "push_double_backward": 2.8125, "step_down": 0.004, "step_up": 0.0, "mass_heavier": 0.1125,
                      "mass_lighter": 0.0}}
    text = beyond._margin_text(m)
    assert "0.938 N·s forward" in text and "a step down of 4 mm" in text and "11.2 % heavier" in text
    assert "(a lighter biped, step up)" in text  # the zeros, and only those
    assert beyond._margin_rows(m) == [["50 m/min", 0.9375, 6.5625, 5.625, 2.8125, 4.0, 0.0, 11.25, 0.0]]
    m["50 m/min"].update(step_up=0.001, mass_lighter=0.02)
    assert "smallest probe" not in beyond._margin_text(m)


def test_feet_answer_is_computed_and_an_end_of_grid_minimum_is_said():
    from gaitforge.reproduce import feet
    from gaitforge.walking.optimum_speed import LeastCostSpeed

    seven = LeastCostSpeed(46.7, 0.52, 50.0, 574.4, True)
    five = LeastCostSpeed(10.8, 0.11, 10.0, 505.1, True)
    text = feet._text(seven, five, ((30.0, 40.0, 50.0, 60.0), (8.0, 10.0, 12.0)))
    assert "moves up from the point-footed five-link's 10.8 m/min" in text and "to 46.7 m/min" in text
    assert "4.3 times it" in text and "may lie beyond" not in text
    edge = feet._text(LeastCostSpeed(60.0, 0.5, 60.0, 600.0, False), five, ((40.0, 60.0), (8.0, 10.0, 12.0)))
    assert "the seven-link's cheapest point is the end of its grid (60 m/min)" in edge


def test_the_report_and_the_commands_integrate_the_stride_map_alike(monkeypatch):
    """The report's closed-loop multipliers use the settings of `gaitforge execute` and
    `stability --controller` (measures.CLOSED_LOOP_MULTIPLIER_OPTIONS, three settling steps):
    at its former rtol 1e-8 the 12 m/min optimum's largest |λ| came out 0.08 or 0.16 by turns."""
    import numpy as np

    from gaitforge.control import measures, trial
    from gaitforge.reproduce import beyond

    seen = []

    def recorded(loop, q0, v0, settle=6, delta=1e-5, options=None):
        seen.append((settle, options))
        return np.array([0.5]), np.zeros(1), 0.0

    monkeypatch.setattr(measures, "multipliers", recorded)
    monkeypatch.setattr(trial, "multipliers", recorded)
    monkeypatch.setattr(beyond, "_loop", lambda sol, memo=None: (None, (None, None), None))
    monkeypatch.setattr(trial, "ClosedLoop", lambda *a, **kw: None)
    shared = beyond.SharedOptima()
    monkeypatch.setattr(shared, "optimum", lambda speed: None)
    shared.closed_loop_multipliers(12.0)
    trial.closed_loop_multipliers(trial.Loaded(None, None, None, None, None))
    assert seen == [(3, measures.CLOSED_LOOP_MULTIPLIER_OPTIONS)] * 2
