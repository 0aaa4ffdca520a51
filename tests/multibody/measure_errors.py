"""Print the worst-case errors of the multibody checks (the numbers quoted in docs/multibody.md).

Run: ``.venv/bin/python tests/multibody/measure_errors.py``. Same checks, states and
seeds as the tests, reporting the maxima instead of asserting bounds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import test_mb_dynamics as td  # noqa: E402
import test_mb_reduced as tr  # noqa: E402
from conftest import CONTACT_SETS, MODEL_FACTORIES, random_state  # noqa: E402
from mb_lagrange import derive  # noqa: E402

from gaitforge import multibody as mb  # noqa: E402
from gaitforge.multibody import reduced as rd  # noqa: E402


def dynamics(name):
    m = MODEL_FACTORIES[name]()
    fM, fh = derive(m)
    rng = np.random.default_rng(7)
    eM = eh = 0.0
    for _ in range(100):
        q, v = random_state(m, rng, 3.0, 4.0)
        eM = max(eM, np.abs(np.asarray(fM(q), float) - mb.mass_matrix(m, q)).max())
        eh = max(eh, np.abs(np.asarray(fh(q, v), float).ravel() - mb.bias_forces(m, q, v)).max())
    print(f"{name}: |M - M_sympy| {eM:.1e}, |h - h_sympy| {eh:.1e}, "
          f"energy drift/max T {td._energy_drift(m):.1e}")
    for c in CONTACT_SETS[name]:
        rng = np.random.default_rng(13)
        ea = ef = ev = eL = 0.0
        gain = -np.inf
        for _ in range(30):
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
        dl = f"{eL:.1e}" if len(c) == 1 else "n/a"
        print(f"   {c}: |J qdd + Jdot v| {ea:.1e}, |f - f_KKT|/scale {ef:.1e}, |J v+| {ev:.1e}, "
              f"max(T+ - T-) {gain:.2g} J, |dL about the point| {dl}")


def reduced(name, c):
    m = MODEL_FACTORIES[name]()
    rng = np.random.default_rng(31)
    e1 = e2 = 0.0
    qs, vs = ca.SX.sym("q", m.nq), ca.SX.sym("v", m.nq)
    for _ in range(20):
        xi, xid, anc = tr._random_reduced(m, c, rng)
        tau = m.actuation @ rng.normal(0, 20, m.nu)
        a, _ = rd.reduced_forward_dynamics(m, c, xi, xid, tau, anc)
        b = rd.reduced_dynamics_eq12(m, c, xi, xid, tau, anc)[0]
        q, v = rd.full_state(m, c, xi, xid, anc)
        qdd, _ = mb.constrained_dynamics(m, q, v, tau, c)
        Jx = ca.jacobian(rd.reduced_state(m, c, qs, vs, anc)[0], qs)
        A, bb = (np.array(x) for x in ca.Function("g", [qs, vs], [Jx, ca.jtimes(ca.mtimes(Jx, vs), qs, vs)])(q, v))
        e1 = max(e1, np.abs(a - (A @ qdd + bb.ravel())).max())
        e2 = max(e2, np.abs(a - b).max())
    print(f"reduced {name} {c}: |xi_dd - mapped qdd| {e1:.1e}, |xi_dd - eq12| {e2:.1e}")


if __name__ == "__main__":
    for name in ["five_link", "five_link_variant", "compass_gait", "seven_link"]:
        dynamics(name)
    for name, c in tr.CASES:
        reduced(name, c)
