"""Measure the worst-case errors of the multibody checks and write them into docs/multibody.md.

Run from the repository root: ``PYTHONPATH=src python tests/multibody/measure_errors.py``
prints the table; ``--write`` replaces the generated block of docs/multibody.md with it. Same
checks, states and seeds as the tests, reporting the maxima instead of asserting bounds.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import test_mb_dynamics as td  # noqa: E402
import test_mb_reduced as tr  # noqa: E402
from mb_lagrange import derive  # noqa: E402

from conftest import CONTACT_SETS, MODEL_FACTORIES, random_state  # noqa: E402
from gaitforge import multibody as mb  # noqa: E402
from gaitforge.io import write_text  # noqa: E402
from gaitforge.memo import Memo  # noqa: E402
from gaitforge.multibody import reduced as rd  # noqa: E402

DOC = Path(__file__).resolve().parents[2] / "docs" / "multibody.md"
BLOCK = re.compile(r"(<!-- generated: verification [^>]*-->\n)(.*?)(\n<!-- end generated -->)", re.S)
MODELS = ("five_link", "five_link_variant", "compass_gait", "seven_link")
DYNAMICS_STATES, CONTACT_STATES, REDUCED_STATES = 100, 30, 20
FREE_FLIGHT_S = 2.0


def dynamics(name):
    m = MODEL_FACTORIES[name]()
    fM, fh = derive(m)
    rng = np.random.default_rng(7)
    eM = eh = 0.0
    for _ in range(DYNAMICS_STATES):
        q, v = random_state(m, rng, 3.0, 4.0)
        eM = max(eM, np.abs(np.asarray(fM(q), float) - mb.mass_matrix(m, q)).max())
        eh = max(eh, np.abs(np.asarray(fh(q, v), float).ravel() - mb.bias_forces(m, q, v)).max())
    out = {"M": eM, "h": eh, "drift": td._energy_drift(m, t_end=FREE_FLIGHT_S), "acc": 0.0, "f": 0.0, "v+": 0.0,
           "gain": -np.inf, "L": 0.0, "impact_cases": 0}
    for c in CONTACT_SETS[name]:
        rng = np.random.default_rng(13)
        ea = ef = ev = eL = 0.0
        gain = -np.inf
        for _ in range(CONTACT_STATES):
            q, v = random_state(m, rng)
            tau = rng.normal(0, 30, m.nq)
            qdd, f = mb.constrained_dynamics(m, q, v, tau, c)
            J, Jd = mb.contact_jacobian(m, q, c), mb.contact_bias(m, q, v, c)
            ea = max(ea, np.abs(J @ qdd + Jd).max())
            M, h = mb.mass_matrix(m, q), mb.bias_forces(m, q, v)
            k = J.shape[0]
            sol = np.linalg.solve(np.block([[M, -J.T], [J, np.zeros((k, k))]]), np.concatenate([tau - h, -Jd]))
            ef = max(ef, np.abs(sol[m.nq:] - f).max() / (1 + np.abs(sol).max()))
            vp, _ = mb.impact_map(m, q, v, c)
            ev = max(ev, np.abs(mb.contact_velocities(m, q, vp, c)).max())
            gain = max(gain, (mb.kinetic_energy(m, q, vp) - mb.kinetic_energy(m, q, v))[0])
            if len(c) == 1:
                p = mb.contact_points(m, q)[m.contact_names.index(c[0])]
                eL = max(eL, abs((mb.angular_momentum(m, q, vp, p) - mb.angular_momentum(m, q, v, p))[0]))
        for key, val in (("acc", ea), ("f", ef), ("v+", ev), ("gain", gain), ("L", eL)):
            out[key] = max(out[key], val)
        out["impact_cases"] += 1
    return out


def reduced(name, c):
    m = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(31)
    e1 = e2 = 0.0
    qs, vs = ca.SX.sym("q", m.nq), ca.SX.sym("v", m.nq)
    memo = Memo()
    for _ in range(REDUCED_STATES):
        xi, xid, anc = tr._random_reduced(m, c, rng)
        tau = m.actuation @ rng.normal(0, 20, m.nu)
        a, _ = rd.reduced_forward_dynamics(m, c, xi, xid, tau, anc)
        b = rd.reduced_dynamics_eq12(m, c, xi, xid, tau, anc, memo=memo)[0]
        q, v = rd.full_state(m, c, xi, xid, anc)
        qdd, _ = mb.constrained_dynamics(m, q, v, tau, c)
        Jx = ca.jacobian(rd.reduced_state(m, c, qs, vs, anc)[0], qs)
        A, bb = (np.array(x) for x in ca.Function("g", [qs, vs], [Jx, ca.jtimes(ca.mtimes(Jx, vs), qs, vs)])(q, v))
        e1 = max(e1, np.abs(a - (A @ qdd + bb.ravel())).max())
        e2 = max(e2, np.abs(a - b).max())
    return e1, e2


def measure() -> dict:
    """Worst cases over the models and contact sets of the tests."""
    per = [dynamics(name) for name in MODELS]
    worst = {k: max(d[k] for d in per) for k in per[0] if k != "impact_cases"}
    worst["impact_cases"] = sum(d["impact_cases"] for d in per)
    red = [reduced(name, c) for name, c in tr.CASES]
    worst["reduced_mapped"], worst["reduced_eq12"] = max(r[0] for r in red), max(r[1] for r in red)
    return worst


def table(w: dict) -> str:
    """The verification table of docs/multibody.md: claim, independent route, measured worst case."""
    models = ", ".join(MODELS)
    rows = [
        ("claim", "route", "measured worst case (largest absolute difference)"),
        ("---", "---", "---"),
        (f"M, h at {DYNAMICS_STATES} random states per model ({models})",
         "sympy Lagrange equations from the description, own forward kinematics (`mb_lagrange.py`)",
         f"ΔM {w['M']:.1e}, Δh {w['h']:.1e}"),
        (f"passive energy, {FREE_FLIGHT_S:g} s free flight, DOP853 rtol = atol = 1e-12",
         "`T + V` from body sums (not M)", f"drift / max T {w['drift']:.1e}"),
        (f"contact: `J_c q̈ + J̇_c v` ({CONTACT_STATES} states per contact set)", "—", f"{w['acc']:.1e}"),
        ("contact: f_c, q̈", "KKT system `[M −Jᵀ; J 0]` solved directly", f"relative {w['f']:.1e}"),
        ("impact: listed points' velocities after", "—", f"{w['v+']:.1e}"),
        ("impact: kinetic energy never grows", "T₊ − T₋ from body sums",
         f"largest T₊ − T₋ over {CONTACT_STATES} states × {w['impact_cases']} cases: "
         f"{w['gain']:.2g} J".replace("-", "−")),
        ("impact at one point: angular momentum about it", "body sums", f"ΔL {w['L']:.1e}"),
        (f"reduced ξ̈ = full constrained q̈ mapped to ξ ({REDUCED_STATES} states, {len(tr.CASES)} cases)",
         "AD of ξ(q)", f"{w['reduced_mapped']:.1e}"),
        ("reduced ξ̈ = explicit Hardt et al., eq. (12) (`Xᵀ M X`, X by AD)", "—", f"{w['reduced_eq12']:.1e}"),
    ]
    return "\n".join("| " + " | ".join(r) + " |" for r in rows)


def main(argv: list[str]) -> int:
    text = table(measure())
    if "--write" not in argv:
        print(text)
        return 0
    doc = DOC.read_text(encoding="utf-8")
    if not BLOCK.search(doc):
        print(f"no generated verification block in {DOC}", file=sys.stderr)
        return 1
    write_text(DOC, BLOCK.sub(lambda m: m.group(1) + text + m.group(3), doc))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
