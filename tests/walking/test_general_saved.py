"""The general path's saved gait in the readers of the five-link path's (``gaitforge stability``),
its failure statuses, and the impulse branch of its speed sweep."""

import json
import sys
from pathlib import Path

import pytest

from gaitforge.cli import main
from gaitforge.walking import general_gait as gg

sys.path.insert(0, str(Path(__file__).parent))
from test_general_formulation import five_link_problem  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "src" / "gaitforge" / "examples"
COMPASS = str(EXAMPLES / "compass_gait.toml")
SEVEN = str(EXAMPLES / "seven_link.toml")


def _stability(path, model, capsys):
    rc = main(["stability", str(path), "--model", model, "--json"])
    out = capsys.readouterr()
    return rc, (json.loads(out.out) if rc == 0 else None), out.err.strip()


def test_five_link_saved_by_the_general_path_has_the_five_link_multipliers(tmp_path, capsys):
    """The same 12 m/min optimum saved by both walking paths (they agree to 1e-4 on (10, 4))
    gives the same open-loop Floquet multipliers; the general file keeps its extra keys."""
    general, five = tmp_path / "general.json", tmp_path / "five.json"
    assert main(["walk", "--general", "--speed", "12", "--no-mesh-refine", "--save", str(general)]) == 0
    assert main(["walk", "--speed", "12", "--no-mesh-refine", "--save", str(five)]) == 0
    capsys.readouterr()
    a, b = json.loads(general.read_text()), json.loads(five.read_text())
    assert set(b) <= set(a) and {"sequence", "integral_u2"} <= set(a)
    assert [p["name"] for p in a["phases"]] == ["single support", "double support"]
    assert all({"t", "q", "v", "u", "forces", "duration_s", "contacts"} <= set(p) for p in a["phases"])
    (rc_a, sa, err), (rc_b, sb, _) = _stability(general, "five_link", capsys), _stability(five, "five_link", capsys)
    assert rc_a == 0 and rc_b == 0, err
    # 1e-3: the two optima differ by ~1e-4 in cost; the largest multiplier (4e5) is the
    # inverted-pendulum growth over single support and amplifies that difference
    assert sa["max_abs_eigenvalue"] == pytest.approx(sb["max_abs_eigenvalue"], rel=1e-3)
    assert len(sa["eigenvalues"]) == len(sb["eigenvalues"])


def test_compass_and_seven_link_saved_gaits_get_the_reason_in_stability(tmp_path, capsys):
    """Gaits of other contact sequences load (same keys), and `stability` says in one line why
    its two-phase stride map cannot replay them (exit 2), naming their sequence and phases."""
    compass, seven = tmp_path / "compass.json", tmp_path / "seven.json"
    assert main(["walk", "--model", COMPASS, "--speed", "30", "--no-mesh-refine", "--save", str(compass)]) == 0
    assert main(["walk", "--model", SEVEN, "--speed", "12", "--nodes", "6", "--no-mesh-refine",
                 "--save", str(seven)]) == 0
    capsys.readouterr()
    rc, _, err = _stability(compass, COMPASS, capsys)
    assert rc == 2 and len(err.splitlines()) == 1
    assert "'instantaneous transfer' has 1 phase(s) (single support)" in err
    rc, _, err = _stability(seven, SEVEN, capsys)
    assert rc == 2 and len(err.splitlines()) == 1
    assert "'heel-toe' has 4 phase(s) (flat foot, toe, heel strike, heel)" in err


def test_a_five_link_gait_on_a_slope_is_refused_by_stability(tmp_path, capsys):
    path = tmp_path / "slope.json"
    assert main(["walk", "--slope", "-0.02", "--speed", "12", "--no-mesh-refine", "--nodes", "6",
                 "--no-liftoff", "--save", str(path)]) == 0
    capsys.readouterr()
    rc, _, err = _stability(path, "five_link", capsys)
    assert rc == 2 and "level ground" in err and "-0.02 rad" in err


def test_empty_step_bounds_are_a_clear_status(capsys):
    """0.1 m steps cannot make 60 m/min within the smallest step time: the status names the
    bounds (exit 1), not CasADi's "Error in Function::call"."""
    rc = main(["walk", "--model", COMPASS, "--speed", "60", "--set", "step_length_max=0.1"])
    out = capsys.readouterr()
    assert rc == 1
    assert "infeasible step bounds" in out.err and "Function::call" not in out.err + out.out
    assert "at least 0.15 m (speed 60 m/min x step_time_min 0.15 s)" in out.err
    assert "at most 0.1 m (step_length_max)" in out.err
    assert len(out.err.strip().splitlines()) == 1


def test_casadi_call_errors_become_a_solver_status():
    raw = "error: Error in Function::call for 'collocation' [IpoptInterface] at .../function.cpp:1655:"
    status = gg._clear_status(raw)
    assert "Function::call" not in status and status.startswith("solver error: IPOPT stopped")
    assert gg._clear_status("Infeasible_Problem_Detected") == "Infeasible_Problem_Detected"


def test_speed_sweep_finds_the_impulse_branch_at_50():
    """The general sweep starts the impulse branch at every speed with a free impulse: at
    50 m/min it keeps the strong-push, long-step optimum, cheaper than the best of the two
    default starts (the no-impulse branch, about 1794 N^2 m s / m on (10, 4))."""
    pr = five_link_problem(50.0)
    default = gg.multistart_general(pr, starts=gg.starts_for(pr)[:2])
    (sol,) = gg.speed_sweep(pr, [50.0])
    assert sol.success and sol.impulse > 10.0
    assert sol.cost_per_m < 0.95 * default.cost_per_m


def test_five_link_sweep_points_agree_between_the_paths():
    """Two points of the four-case comparison of docs/own_biped.md (docs/scripts/five_link_paths.py
    computes all 60): the five-link path's sweep and the general path's, base mesh (10, 4),
    within the 0.5 % the comparison asks (in the whole sweep they differ by 2e-6 and 3e-5)."""
    from gaitforge.walking.problem import GaitProblem
    from gaitforge.walking.sweep import sweep

    speeds = (13.71, 21.43)
    ref = sweep(GaitProblem(), speeds, cases=((False, True),), mesh_tol=None, backward=False)
    gen = gg.speed_sweep(five_link_problem(liftoff=False, foot_torque=True), speeds)
    for a, b in zip(ref.gaits[(False, True)], gen):
        assert a.success and b.success
        assert b.cost_per_m == pytest.approx(a.cost_per_m, rel=5e-3)


def test_require_paper_step_on_documents():
    """The check behind `stability` (and for any reader of the two-phase step) on bare documents."""
    from gaitforge.errors import InputError
    from gaitforge.hybrid.replay import require_paper_step

    two = [{"name": "single support", "contacts": ["foot1"]},
           {"name": "double support", "contacts": ["foot1", "foot2"]}]
    require_paper_step({"phases": two})  # the five-link path's file has neither sequence nor contacts
    require_paper_step({"phases": [{}, {}]})
    require_paper_step({"phases": two, "sequence": "paper", "slope_rad": 0.0})
    swapped = [{"contacts": ["foot2"]}, {"contacts": ["foot2", "foot1"]}]
    with pytest.raises(InputError, match="holds foot2 then foot2\\+foot1"):
        require_paper_step({"phases": swapped, "sequence": "paper"})
    with pytest.raises(InputError, match="'heel-toe' has 4 phase"):
        require_paper_step({"phases": [{"name": "a"}] * 4, "sequence": "heel-toe"})
    with pytest.raises(InputError, match="slope of 0.05 rad"):
        require_paper_step({"phases": two, "slope_rad": 0.05})
