"""The studies of Khan & Chen section V as pure data (no plotting): Table III, Tables IV–V,
``ω_n(α)``, the cost curves of Figures 2–3 and the cost surfaces of Figure 4.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .describing_function import DEFAULT_SAMPLES
from .natural_oscillation import natural_oscillation
from .optimal_gait import GaitProblem, cost_curve, optimal_gait
from .params import FourLinkParams, Params, TwoLinkParams

TABLE_III_PAPER = {
    ("two-link", 50.0): (9.94, 9.90, 9.90),
    ("two-link", 100.0): (13.37, 13.40, 13.40),
    ("four-link", 250.0): (13.63, 13.60, 13.60),
    ("four-link", 500.0): (18.71, 18.70, 18.70),
}
"""Table III of the paper: ``(ω_n, ω_o torque, ω_o torque rate)`` in rad/s."""

TABLE_IV_PAPER = {10.0: 0.63, 15.0: 0.63, 20.0: 0.63, 25.0: 0.63, 30.0: 0.63}
"""Table IV: β for thigh masses 10–30 kg with ``m2 b²`` constant (α₂ column 0.502–0.496)."""
TABLE_IV_ALPHA2 = {10.0: 0.502, 15.0: 0.500, 20.0: 0.499, 25.0: 0.498, 30.0: 0.496}
TABLE_V_RANGE = (0.53, 0.72)
"""Table V's cells were lost; the text keeps only the range of β."""

MIN_COST_PAPER = {"two-link": 18.79, "four-link": 90.11}


@dataclass(frozen=True)
class TableIIIRow:
    model: str
    k_o: float
    omega_n: float
    beta_n: float | None
    omega_o_torque: float
    omega_o_rate: float
    grid_torque: float
    grid_rate: float
    beta_o_torque: float | None
    beta_o_rate: float | None
    cost_torque: float
    paper: tuple


def table_iii(samples: int = DEFAULT_SAMPLES) -> list[TableIIIRow]:
    """Natural vs optimal frequencies at μ = 0.5 for the four Table III cases."""
    rows = []
    for (model, k), paper in TABLE_III_PAPER.items():
        p = TwoLinkParams(k_o=k) if model == "two-link" else FourLinkParams(k_o=k)
        nat = natural_oscillation(p, samples=samples)
        t = optimal_gait(p, "torque", samples=samples)
        r = optimal_gait(p, "torque-rate", samples=samples)
        rows.append(
            TableIIIRow(model, k, nat.omega_n, nat.beta_n, t.omega_o, r.omega_o, t.omega_grid, r.omega_grid,
                        t.beta_o, r.beta_o, t.cost, paper)
        )
    return rows


def beta_study(m2_values=(10.0, 15.0, 20.0, 25.0, 30.0), keep_inertia: bool = True, base: FourLinkParams | None = None,
               samples: int = DEFAULT_SAMPLES) -> list[dict]:
    """β_n versus thigh mass: Table IV (``keep_inertia``: ``b = b₀√(m₂₀/m₂)``) or Table V (``b`` held)."""
    base = base or FourLinkParams()
    out = []
    for m2 in m2_values:
        b = base.b * np.sqrt(base.m2 / m2) if keep_inertia else base.b
        p = dataclasses.replace(base, m2=float(m2), b=float(b))
        nat = natural_oscillation(p, samples=samples)
        beta_n = nat.four_link_beta()
        out.append({"m2": float(m2), "b": float(b), "alpha1": p.alpha, "alpha2": p.alpha * beta_n,
                    "beta_n": beta_n, "omega_n": nat.omega_n, "thigh_inertia": float(m2 * b * b)})
    return out


def shank_mass_study(factors=(0.5, 0.75, 1.0, 1.5, 2.0), base: FourLinkParams | None = None,
                     samples: int = DEFAULT_SAMPLES) -> list[dict]:
    """β_n versus the shank mass ``m1`` (Table V's second reading: the lower link's inertia)."""
    base = base or FourLinkParams()
    out = []
    for f in factors:
        p = dataclasses.replace(base, m1=base.m1 * f)
        nat = natural_oscillation(p, samples=samples)
        beta_n = nat.four_link_beta()
        out.append({"m1": p.m1, "factor": float(f), "alpha2": p.alpha * beta_n, "beta_n": beta_n,
                    "omega_n": nat.omega_n})
    return out


def alpha_dependence(p: Params, alphas, samples: int = DEFAULT_SAMPLES) -> dict:
    """``ω_n`` (and ``β_n``) versus the amplitude α (the paper says α "plays no role")."""
    w, b = [], []
    for a in alphas:
        nat = natural_oscillation(dataclasses.replace(p, alpha=float(a)), samples=samples)
        w.append(nat.omega_n)
        b.append(np.nan if nat.beta_n is None else nat.beta_n)
    return {"alpha": np.asarray(alphas, float), "omega_n": np.array(w), "beta_n": np.array(b)}


def cost_curves(p: Params, objective: str, mus, omegas, beta: float | None = None,
                samples: int = DEFAULT_SAMPLES) -> dict:
    """Figures 2–3: cost versus ω for several μ at the mode shape ``β`` (default ``β_n``)."""
    if beta is None and isinstance(p, FourLinkParams):
        beta = natural_oscillation(p, samples=samples).beta_n
    curves, minima = [], []
    for mu in mus:
        prob = GaitProblem.of(dataclasses.replace(p, mu=float(mu)))
        c = cost_curve(prob, objective, omegas, beta, samples)
        curves.append(c)
        interior = [i for i in range(1, len(c) - 1) if c[i] <= c[i - 1] and c[i] <= c[i + 1]]
        if objective == "torque":
            i = int(np.argmin(c))
        else:  # the rate vanishes at ω = 0 for every μ: mark the interior minimum, if any
            i = min(interior, key=lambda k: c[k]) if interior else 0
        minima.append(float(omegas[i]))
    return {"omega": np.asarray(omegas, float), "mu": np.asarray(mus, float), "cost": np.array(curves),
            "omega_min": np.array(minima), "beta": beta}


def cost_surface_two_link(p: TwoLinkParams, omegas, alphas, samples: int = DEFAULT_SAMPLES) -> dict:
    """Figure 4 top: input-torque cost over ``(ω, α)``; the minimum over ω per α is marked."""
    C = np.array([cost_curve(GaitProblem.of(dataclasses.replace(p, alpha=float(a))), "torque", omegas, None, samples)
                  for a in alphas])
    i, j = np.unravel_index(np.argmin(C), C.shape)
    # the cost grows like α², so its global minimum sits at the smallest α of the grid; the
    # figure also marks the frequency minimum at the model's own α
    prob = GaitProblem.of(p)
    c_nom = cost_curve(prob, "torque", omegas, None, samples)
    k = int(np.argmin(c_nom))
    return {"omega": np.asarray(omegas, float), "alpha": np.asarray(alphas, float), "cost": C,
            "omega_min_per_alpha": np.asarray(omegas)[np.argmin(C, axis=1)],
            "argmin": (float(omegas[j]), float(alphas[i])), "min": float(C[i, j]),
            "nominal": (float(omegas[k]), float(p.alpha), float(c_nom[k]))}


def cost_surface_four_link(p: FourLinkParams, omegas, betas, samples: int = DEFAULT_SAMPLES) -> dict:
    """Figure 4 bottom: input-torque cost over ``(ω, β)`` with its minimum."""
    prob = GaitProblem.of(p)
    C = np.array([cost_curve(prob, "torque", omegas, float(b), samples) for b in betas])
    i, j = np.unravel_index(np.argmin(C), C.shape)
    return {"omega": np.asarray(omegas, float), "beta": np.asarray(betas, float), "cost": C,
            "argmin": (float(omegas[j]), float(betas[i])), "min": float(C[i, j])}
