"""The Khan & Chen pipeline: every table and figure the extracted text lets us reproduce.

Stages (in order): calibration of the lost Table I values, Table III (with β and the minimum
costs), Tables IV–V, Figures 2–3, Figure 4, ω_n(α), the nonlinear simulation (with the knee
torque options) and Figure 5 (time-lapse PNG + GIF). ``ctx.quick`` coarsens every grid.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .stage import Comparison, Context, Stage, StageOutput, Table

PAPER = "khan_chen"

MUYBRIDGE_DEG = (54.16, 31.43)
"""Khan & Chen, section V: shank and thigh amplitudes (degrees) of Muybridge's jogger."""


def _span(values, fmt=".2f", sep="–") -> str:
    """``"lo–hi"`` of computed values, formatted (one number if they coincide at that precision)."""
    lo, hi = format(float(np.nanmin(values)), fmt), format(float(np.nanmax(values)), fmt)
    return lo if lo == hi else f"{lo}{sep}{hi}"


def _samples(ctx: Context) -> int:
    return 512 if ctx.quick else 2048


# --------------------------------------------------------------------------- calibration
def _calibration(ctx: Context) -> StageOutput:
    from ..oscillation import calibration as cal
    from ..oscillation.calibrated import calibrated_values

    ctx.progress(0, 2, "least-squares fit")
    c = cal.fit()
    ctx.progress(1, 2, "length profile")
    # the profile reruns the fit per length: full runs only (quick runs report the main fit)
    prof = [] if ctx.quick else cal.length_profile((0.8, 0.9, 1.0, 1.1, 1.2))
    ctx.progress(2, 2, "done")
    cached = calibrated_values()
    comps = [Comparison(k, v, c.model[k], fitted=True, tolerance=0.01, remark="calibration target")
             for k, v in cal.PAPER_TARGETS.items()]
    rows = [[k, c.values[k], "held" if k in cal.FIXED else "fitted", cached[k]] for k in cal.UNKNOWNS]
    tables = [
        Table("khan_chen_calibration", "Lost Table I values: least-squares fit to the paper's own numbers",
              ["quantity", "value", "how", "package default (cache)"], rows,
              note="eps is the relative compression (eps*l in m); alpha_two is the two-link amplitude in rad."),
        Table("khan_chen_calibration_targets", "Calibration targets: paper vs fitted model",
              ["target", "paper", "model", "relative residual"],
              [[k, v, c.model[k], c.residuals[k]] for k, v in cal.PAPER_TARGETS.items()]),
    ]
    if prof:
        tables.append(Table("khan_chen_length_profile", "Fit with l held at each value (the targets do not pin l down)",
                            ["l (m)", "m (kg)", "m1 (kg)", "eps", "alpha_two (rad)", "rms residual"],
                            [[r["l"], r["m"], r["m1"], r["eps"], r["alpha_two"], r["rms_residual"]] for r in prof]))
    text = _calibration_text(cal, c, prof)
    cache_matches = all(abs(cached[k] - c.values[k]) < 1e-6 * max(1, abs(c.values[k])) for k in cal.UNKNOWNS)
    return StageOutput(tables=tables, comparisons=comps, text=text,
                       raw={"values": c.values, "model": c.model, "residuals": c.residuals, "status": c.status,
                            "length_profile": prof, "cache_matches": cache_matches})


def _calibration_text(cal, c, prof) -> str:
    tg = cal.PAPER_TARGETS
    freqs = ", ".join(f"{v:g}" for k, v in tg.items() if k.startswith("omega_n"))
    held = cal.FIXED.get("l")
    if prof:
        flat = [r["l"] for r in prof if r["max_abs_residual"] < 3e-3]
        if len(flat) >= 2:
            why = (f"the targets leave *l* undetermined (the length profile keeps every residual under 0.3 % for "
                   f"l = {', '.join(f'{v:g}' for v in flat)} m), so a round value is held")
        else:
            why = "the length profile below shows how the residuals change with the held *l*"
    else:
        why = "the length profile (full runs only) shows how little the targets constrain *l*"
    return (
        "The extracted Table I lost the two-link leg mass *m*, the shank mass *m1*, the leg length *l* and "
        "the spring compression *εl*; the two-link amplitude *α* is never stated. They are fitted by "
        f"`scipy.optimize.least_squares` to {len(tg)} of the paper's numbers (the natural frequencies {freqs} rad/s "
        f"of Table III, β_n = {tg['beta_n four-link k_o=250']:g} and the two-link minimum torque cost "
        f"{tg['min torque cost two-link k_o=50']:g} (Nm)²), every residual relative. "
        f"The fit gives m = {c.values['m']:.3f} kg, m1 = {c.values['m1']:.3f} kg, εl = {100 * c.values['eps']:.2f} cm, "
        f"α = {c.values['alpha_two']:.3f} rad with l held at {held:g} m: {why}. "
        "These fitted numbers are **not predictions**; everything else below is computed with them held fixed."
    )


# --------------------------------------------------------------------------- Table III
def _table_iii(ctx: Context) -> StageOutput:
    from ..oscillation.studies import MIN_COST_PAPER, table_iii

    ctx.progress(0, 1, "Table III")
    rows = table_iii(samples=_samples(ctx))
    ctx.progress(1, 1, "done")
    comps, trows = [], []
    for r in rows:
        tag = f"{r.model} k_o={r.k_o:g}"
        comps += [
            Comparison(f"ω_n {tag}", r.paper[0], r.omega_n, "rad/s", fitted=True, tolerance=0.01),
            Comparison(f"ω_o torque {tag}", r.paper[1], r.omega_o_torque, "rad/s", tolerance=0.01,
                       remark=f"0.1 rad/s grid value {r.grid_torque:.1f}"),
            Comparison(f"ω_o torque rate {tag}", r.paper[2], r.omega_o_rate, "rad/s", tolerance=0.01,
                       remark=f"0.1 rad/s grid value {r.grid_rate:.1f}"),
        ]
        trows.append([r.model, r.k_o, r.paper[0], r.omega_n, r.paper[1], r.omega_o_torque, r.grid_torque,
                      r.paper[2], r.omega_o_rate, r.grid_rate, r.beta_n, r.beta_o_torque])
    nominal4 = [r for r in rows if r.model == "four-link" and r.k_o == 250.0][0]
    nominal2 = [r for r in rows if r.model == "two-link" and r.k_o == 50.0][0]
    comps += [
        Comparison("β_n four-link", 0.61, _four_link(nominal4.beta_n), fitted=True, tolerance=0.05),
        Comparison("β_o four-link (torque)", 0.61, _four_link(nominal4.beta_o_torque), tolerance=0.05),
        Comparison("min torque cost two-link", MIN_COST_PAPER["two-link"], nominal2.cost_torque, "(Nm)²",
                   fitted=True),
        Comparison("min torque cost four-link", MIN_COST_PAPER["four-link"], nominal4.cost_torque, "(Nm)²",
                   remark="not reproduced: near the optimum the cost is fixed by k_o, ω_n and the mode shape; "
                          "see text"),
    ]
    text, extra = _table_iii_text(rows, nominal2, nominal4, _samples(ctx))
    table = Table("khan_chen_table3", "Table III: natural vs optimal frequency (rad/s), paper vs gaitforge",
                  ["model", "k_o", "ω_n paper", "ω_n ours", "ω_o torque paper", "ω_o torque ours", "grid",
                   "ω_o rate paper", "ω_o rate ours", "grid", "β_n", "β_o"], trows)
    return StageOutput(tables=[table], comparisons=comps, text=text,
                       raw={"rows": [dataclasses.asdict(r) for r in rows], **extra})


def _four_link(beta: float | None) -> float:
    """A four-link row's β (the two-link rows have none)."""
    if beta is None:
        raise ValueError("a four-link result without beta")
    return beta


def _table_iii_text(rows, nominal2, nominal4, samples):
    """Table III prose: every number computed, every claim checked on the rows first."""
    from scipy.optimize import brentq

    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.optimal_gait import optimal_gait
    from ..oscillation.params import FourLinkParams
    from ..oscillation.studies import MIN_COST_PAPER

    paper2, paper4 = MIN_COST_PAPER["two-link"], MIN_COST_PAPER["four-link"]
    nominal = FourLinkParams()
    below = all(r.omega_o_torque < r.omega_n for r in rows)
    mu = nominal.mu
    dev2 = max(abs(r.omega_o_torque**2 - (r.omega_n**2 - mu**2 / 2)) for r in rows if r.model == "two-link")
    grid_hits = sum(round(g, 1) == round(pp, 1) for r in rows for g, pp in ((r.grid_torque, r.paper[1]),
                                                                             (r.grid_rate, r.paper[2])))
    rel4 = nominal4.cost_torque / paper4 - 1
    rod = FourLinkParams(mass_layout="rod")
    rod_cost, rod_nat = optimal_gait(rod, samples=samples).cost, natural_oscillation(rod, samples=samples)
    rod_fits = abs(rod_nat.beta_n - 0.61) < 0.03 and abs(rod_nat.omega_n / 13.63 - 1) < 0.01
    point_fits = abs(rel4) < 0.05
    # which four-link amplitude would give the paper's cost? (one explanation among several)
    alpha_paper = brentq(lambda a: optimal_gait(FourLinkParams(alpha=a), samples=samples).cost - paper4,
                         nominal.alpha, 1.5, xtol=1e-4)
    text = (
        f"Table III: natural frequency (eq. 5) and optimal frequencies (eq. 6–13, μ = {mu:g}) for both objectives. "
        "ω_n were calibration targets (fitted); the optimal ω_o are predictions. The continuous optimum "
        "(SciPy `minimize_scalar` / `L-BFGS-B` from a 0.1 rad/s sweep) lies "
        + ("slightly *below* ω_n in every row, as Theorem 4.1 says for μ > 0" if below else
           "*not* below ω_n in every row, against Theorem 4.1 for μ > 0")
        + f" (two-link: ω_o² = ω_n² − μ²/2 holds to {dev2:.1e} rad²/s²); the paper's ω_o are the nearest points "
        f"of a 0.1 rad/s sweep, and our grid values equal {grid_hits} of its {2 * len(rows)}.\n\n"
        f"Minimum input-torque cost: two-link {nominal2.cost_torque:.2f} (Nm)² "
        f"(paper {paper2:g}, fitted — it fixes α), "
        f"four-link {nominal4.cost_torque:.2f} (Nm)² vs the paper's {paper4:g} ({100 * rel4:+.0f} %). At the optimum "
        f"û ≈ jωμJz, so the cost ≈ ½ω²μ²‖Jz‖² is set by ω_n, μ, α = {nominal.alpha:g} and the inertia, which "
        f"Table III already pins down. Uniform rods instead of point masses give {rod_cost:.0f} (Nm)² with "
        f"β_n = {rod_nat.beta_n:.2f} and ω_n = {rod_nat.omega_n:.2f} rad/s"
        + ("; neither layout reproduces both the frequencies and the paper's cost. " if not (rod_fits or point_fits)
           else ". ")
        + f"A factor of {paper4 / nominal4.cost_torque:.2f} would explain the gap: e.g. an amplitude "
        f"α = {alpha_paper:.3f} rad instead of Table IV's {nominal.alpha:g} gives {paper4:g}, as would a different ½ "
        "in the bookkeeping; the text cannot settle which, so we report the discrepancy rather than tune to it."
    )
    extra = {"alpha_for_paper_cost": alpha_paper, "rod_cost": rod_cost, "rod_beta_n": rod_nat.beta_n,
             "rod_omega_n": rod_nat.omega_n, "grid_matches": grid_hits, "two_link_identity_deviation": dev2}
    return text, extra


# --------------------------------------------------------------------------- Tables IV-V
def _tables_iv_v(ctx: Context) -> StageOutput:
    from ..oscillation.studies import TABLE_IV_ALPHA2, TABLE_IV_PAPER, TABLE_V_RANGE, beta_study, shank_mass_study

    s = _samples(ctx)
    ctx.progress(0, 3, "Table IV")
    iv = beta_study(keep_inertia=True, samples=s)
    ctx.progress(1, 3, "Table V (thigh masses)")
    v = beta_study(keep_inertia=False, samples=s)
    ctx.progress(2, 3, "Table V (shank masses)")
    sh = shank_mass_study(samples=s)
    ctx.progress(3, 3, "done")
    t4 = Table("khan_chen_table4", "Table IV: β with m₂b² held constant (paper vs gaitforge)",
               ["m2 (kg)", "b (m)", "α1 (rad)", "α2 paper", "α2 ours", "β paper", "β ours", "ω_n ours"],
               [[r["m2"], r["b"], r["alpha1"], TABLE_IV_ALPHA2[r["m2"]], r["alpha2"], TABLE_IV_PAPER[r["m2"]],
                 r["beta_n"], r["omega_n"]] for r in iv])
    t5 = Table("khan_chen_table5", "Table V (reconstructed): β with the thigh masses varied, b held at 0.25 m",
               ["m2 (kg)", "b (m)", "m2 b² (kg m²)", "α2 ours", "β ours", "ω_n ours"],
               [[r["m2"], r["b"], r["thigh_inertia"], r["alpha2"], r["beta_n"], r["omega_n"]] for r in v],
               note=f"The paper's cells were lost; only the range β = {TABLE_V_RANGE[0]}–{TABLE_V_RANGE[1]} survives.")
    t5b = Table("khan_chen_table5_shank", "Table V, second reading: β with the shank mass m1 scaled",
                ["m1 (kg)", "factor", "α2 ours", "β ours", "ω_n ours"],
                [[r["m1"], r["factor"], r["alpha2"], r["beta_n"], r["omega_n"]] for r in sh])
    b5 = [r["beta_n"] for r in v] + [r["beta_n"] for r in sh]
    comps = [Comparison(f"Table IV β, m2={r['m2']:g}", TABLE_IV_PAPER[r["m2"]], r["beta_n"], tolerance=0.05)
             for r in iv]
    comps += [Comparison("Table V β min", TABLE_V_RANGE[0], min(b5)),
              Comparison("Table V β max", TABLE_V_RANGE[1], max(b5))]
    text = _tables_iv_v_text(iv, v, sh)
    return StageOutput(tables=[t4, t5, t5b], comparisons=comps, text=text,
                       raw={"table4": iv, "table5": v, "shank": sh})


def _tables_iv_v_text(iv, v, sh) -> str:
    from ..oscillation.calibration import PAPER_TARGETS
    from ..oscillation.params import FourLinkParams
    from ..oscillation.studies import TABLE_IV_ALPHA2, TABLE_IV_PAPER, TABLE_V_RANGE

    nominal = FourLinkParams()
    b4 = [r["beta_n"] for r in iv]
    b5 = [r["beta_n"] for r in v] + [r["beta_n"] for r in sh]
    ours_nominal = next(r["beta_n"] for r in iv if r["m2"] == nominal.m2)
    paper_a2 = [TABLE_IV_ALPHA2[r["m2"]] for r in iv]
    ours_a2 = [r["alpha2"] for r in iv]
    same_drift = np.sign(paper_a2[-1] - paper_a2[0]) == np.sign(ours_a2[-1] - ours_a2[0])
    paper_betas = sorted(set(TABLE_IV_PAPER.values()))
    paper_beta = f"{paper_betas[0]:g} throughout" if len(paper_betas) == 1 else _span(paper_betas)
    row_ratio = TABLE_IV_ALPHA2[nominal.m2] / nominal.alpha
    fitted = PAPER_TARGETS["beta_n four-link k_o=250"]
    inertia = [r["thigh_inertia"] for r in v]
    bv, bs = [r["beta_n"] for r in v], [r["beta_n"] for r in sh]
    thigh_up = all(a < b for a, b in zip(bv, bv[1:]))
    shank_down = all(a > b for a, b in zip(bs, bs[1:]))
    return (
        f"Table IV: with m₂b² held, β_n stays within {min(b4):.3f}–{max(b4):.3f} (paper: {paper_beta}; its α₂ "
        f"column {paper_a2[0]:.3f}→{paper_a2[-1]:.3f} drifts "
        + ("the same way ours does" if same_drift else "the other way from ours")
        + f", {ours_a2[0]:.3f}→{ours_a2[-1]:.3f}). Our nominal β_n is {ours_nominal:.3f} while the paper's "
        f"Table IV nominal row reads {TABLE_IV_ALPHA2[nominal.m2]:g}/{nominal.alpha:g} = {row_ratio:.3f} — the "
        f"paper's own Table IV and its β_n = {fitted:g} differ by {abs(row_ratio - fitted):.2f}, and we fitted "
        f"β_n = {fitted:g}.\n\n"
        "Table V lost its cells. The text says the leg length was held and 'the masses were varied just as they "
        f"were varied previously', so the primary reconstruction varies m₂ over Table IV's "
        f"{_span([r['m2'] for r in v], 'g')} kg with b held at {nominal.b:g} m (the thigh's moment of inertia then "
        f"changes {max(inertia) / min(inertia):.1f}×); a second reading scales the shank mass m₁ by "
        f"{_span([r['factor'] for r in sh], 'g')}. Together they span β = {min(b5):.2f}–{max(b5):.2f} against the "
        f"paper's {TABLE_V_RANGE[0]:g}–{TABLE_V_RANGE[1]:g}"
        + (": β rises with the thigh's inertia and falls with the shank's, i.e. it follows the ratio of the links' "
           "inertias, as the paper concludes." if thigh_up and shank_down else
           ": β does not follow the ratio of the links' inertias monotonically in these rows.")
    )


# --------------------------------------------------------------------------- Figures 2-3
MUS = (0.5, 2.0, 5.0, 10.0, 20.0)


def _figures_2_3(ctx: Context) -> StageOutput:
    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.optimal_gait import optimal_gait
    from ..oscillation.params import FourLinkParams, Params, TwoLinkParams
    from ..oscillation.studies import cost_curves
    from ..plotting.oscillation import cost_vs_frequency

    s = _samples(ctx)
    omegas = np.linspace(0.0, 30.0, 151 if ctx.quick else 601)
    figs, raw, comps, rows, facts = {}, {}, [], [], {}
    models: tuple[tuple[str, Params, str], ...] = (("fig2", TwoLinkParams(), "two-link"),
                                                   ("fig3", FourLinkParams(), "four-link"))
    for k, (name, p, label) in enumerate(models):
        ctx.progress(k, 2, f"{label} cost curves")
        tq = cost_curves(p, "torque", MUS, omegas, samples=s)
        rt = cost_curves(p, "torque-rate", MUS, omegas, beta=tq["beta"], samples=s)
        figs[f"khan_chen_{name}"] = cost_vs_frequency(tq, rt, label)
        raw[label] = {"torque": tq, "torque_rate": rt}
        beta_grid = 12 if ctx.quick else 40
        wo = [optimal_gait(dataclasses.replace(p, mu=mu), "torque", samples=s, beta_grid=beta_grid).omega_o
              for mu in MUS]
        for mu, w in zip(MUS, wo):
            rows.append([label, mu, w])
        facts[label] = {"omega_o": wo, "omega_n": natural_oscillation(p, samples=s).omega_n,
                        "rate_at_zero": float(np.max(np.abs(rt["cost"][:, 0]))) if omegas[0] == 0 else None}
        listed = f"ω_o = {', '.join(f'{w:.2f}' for w in wo)} for μ = {', '.join(f'{m:g}' for m in MUS)}"
        comps.append(Comparison(f"{label}: ω_o decreasing in μ, → 0 (Theorem 4.1 ii)", "ω_o → 0 as μ → ∞", listed))
    ctx.progress(2, 2, "done")
    table = Table("khan_chen_omega_o_vs_mu", "Optimal (torque) frequency versus damping μ",
                  ["model", "μ (1/s)", "ω_o (rad/s)"], rows)
    text = _figures_2_3_text(facts)
    return StageOutput(figures=figs, tables=[table], comparisons=comps, text=text, raw=raw)


def _figures_2_3_text(facts) -> str:
    parts = []
    for label, f in facts.items():
        wo, wn = f["omega_o"], f["omega_n"]
        falls = all(b <= a for a, b in zip(wo, wo[1:]))
        zero = next((mu for mu, w in zip(MUS, wo) if w == 0.0), None)
        reach = f"reaches 0 at μ = {zero:g}" if zero is not None else f"stays positive up to μ = {MUS[-1]:g}"
        parts.append(f"{label}: ω_o {'falls' if falls else 'does not fall monotonically'} with μ and {reach} "
                     f"(√2·ω_n = {np.sqrt(2) * wn:.1f} 1/s)")
    two = facts["two-link"]
    dev = max(abs(w**2 - max(0.0, two["omega_n"] ** 2 - mu**2 / 2)) for mu, w in zip(MUS, two["omega_o"]))
    zero_rate = all(f["rate_at_zero"] is not None and f["rate_at_zero"] < 1e-12 for f in facts.values())
    return (
        f"Figures 2 (two-link) and 3 (four-link, β = β_n): cost versus frequency for μ = "
        f"{', '.join(f'{m:g}' for m in MUS)}; dots mark the minima. Theorem 4.1 (ii) says ω_o falls with μ and "
        f"reaches 0 once μ exceeds √2·ω_n. Computed: {'; '.join(parts)}; two-link ω_o² = max(0, ω_n² − μ²/2) holds "
        f"to {dev:.1e} rad²/s². "
        + ("The torque-rate cost is zero at ω = 0 for every μ (the trivial optimum the paper mentions); its "
           "interior minimum is marked." if zero_rate else
           "The torque-rate cost is not zero at ω = 0 for every μ; its interior minimum is marked.")
    )


# --------------------------------------------------------------------------- Figure 4
def _figure_4(ctx: Context) -> StageOutput:
    from ..oscillation.params import FourLinkParams, TwoLinkParams
    from ..oscillation.studies import cost_surface_four_link, cost_surface_two_link
    from ..plotting.oscillation import cost_surfaces

    s = _samples(ctx)
    n = 121 if ctx.quick else 241
    ctx.progress(0, 2, "two-link surface")
    two = cost_surface_two_link(TwoLinkParams(), np.linspace(5, 15, n),
                                np.linspace(0.2, 1.2, 21 if ctx.quick else 51), s)
    ctx.progress(1, 2, "four-link surface")
    four = cost_surface_four_link(FourLinkParams(), np.linspace(8, 20, n),
                                  np.linspace(0.2, 1.2, 51 if ctx.quick else 101), s)
    ctx.progress(2, 2, "done")
    comps = [Comparison("Fig. 4 four-link minimum: β", 0.61, four["argmin"][1], tolerance=0.05,
                        remark="grid minimum of the (ω, β) surface"),
             Comparison("Fig. 4 four-link minimum: ω", 13.60, four["argmin"][0], "rad/s", tolerance=0.01)]
    text = _figure_4_text(two, four)
    return StageOutput(figures={"khan_chen_fig4": cost_surfaces(two, four)}, comparisons=comps, text=text,
                       raw={"two_link": two, "four_link": four})


def _figure_4_text(two, four) -> str:
    C, alphas = two["cost"], two["alpha"]
    lowest = C.min(axis=1)  # the cheapest frequency's cost at each α
    grows = bool(np.all(np.diff(lowest) > 0))
    k = np.log(lowest[-1] / lowest[0]) / np.log(alphas[-1] / alphas[0])
    valley = two["omega_min_per_alpha"]
    nominal_w = two["nominal"][0]
    return (
        "Figure 4: input-torque cost (log scale) over (ω, α) for the two-link model and over (ω, β) for the "
        "four-link model, minima starred. The two-link cost at its best frequency "
        + (f"grows with α (about as α^{k:.1f} between the grid's ends), so the surface has no interior minimum "
           "in α. " if grows else f"does not grow monotonically with α (α^{k:.1f} between the grid's ends). ")
        + f"The valley in ω (dashed line) moves over {_span(valley)} rad/s for α = {_span(alphas, 'g')} rad, "
        f"{100 * (valley.max() - valley.min()) / nominal_w:.0f} % of its frequency {nominal_w:.2f} rad/s at the "
        f"model's α = {two['nominal'][1]:.3f}, against the paper's remark that the amplitude 'causes the least of "
        f"variations'. The four-link minimum lies at ω = {four['argmin'][0]:.2f} rad/s, β = {four['argmin'][1]:.3f}."
    )


# --------------------------------------------------------------------------- ω_n(α)
def _alpha(ctx: Context) -> StageOutput:
    from ..oscillation.params import FourLinkParams, TwoLinkParams
    from ..oscillation.studies import alpha_dependence
    from ..plotting.oscillation import omega_vs_alpha

    s = _samples(ctx)
    alphas = np.linspace(0.1, 1.2, 12 if ctx.quick else 45)
    ctx.progress(0, 2, "two-link")
    two = alpha_dependence(TwoLinkParams(), alphas, s)
    ctx.progress(1, 2, "four-link")
    four = alpha_dependence(FourLinkParams(), alphas, s)
    ctx.progress(2, 2, "done")
    rng2 = (float(two["omega_n"].min()), float(two["omega_n"].max()))
    rng4 = (float(np.nanmin(four["omega_n"])), float(np.nanmax(four["omega_n"])))
    comps = [Comparison("two-link ω_n over α = 0.1–1.2", "α 'plays no role'", f"{rng2[0]:.2f}–{rng2[1]:.2f} rad/s"),
             Comparison("four-link ω_n over α = 0.1–1.2", "α 'plays no role'", f"{rng4[0]:.2f}–{rng4[1]:.2f} rad/s")]
    text = _alpha_text(two, four)
    return StageOutput(figures={"khan_chen_omega_vs_alpha": omega_vs_alpha(two, four)}, comparisons=comps,
                       text=text, raw={"two_link": two, "four_link": four})


def _settled_from(alphas, omegas, within=0.02):
    """Smallest α from which ω_n stays within ``within`` (relative) of its value at the largest α."""
    ok = np.isfinite(omegas) & (np.abs(omegas / omegas[-1] - 1) < within)
    bad = np.nonzero(~ok)[0]
    return float(alphas[bad[-1] + 1]) if bad.size else float(alphas[0])


def _alpha_text(two, four) -> str:
    a = two["alpha"]
    slope = np.abs(np.gradient(two["omega_n"], a))
    at = float(a[int(np.argmax(slope))])
    settle2, settle4 = _settled_from(a, two["omega_n"]), _settled_from(four["alpha"], four["omega_n"])
    return (
        "The paper says the amplitude α 'plays no role' in the natural oscillation (the eigenvector can be "
        "scaled). With the saturated contact spring the describing function depends on α, so ω_n does too: "
        f"two-link ω_n ranges {_span(two['omega_n'])} rad/s and four-link {_span(four['omega_n'])} rad/s for "
        f"α = {_span(a, 'g')} rad. "
        + (f"The dependence is strongest at small α (two-link |dω_n/dα| peaks at {slope.max():.1f} 1/s at "
           f"α = {at:.2f}), where the foot stays on the spring through the stance half-cycle; "
           if at < np.median(a) else f"The dependence is not strongest at small α (two-link |dω_n/dα| peaks at "
           f"α = {at:.2f}); ")
        + f"ω_n stays within 2 % of its α = {a[-1]:g} value from α = {settle2:.2f} (two-link) and {settle4:.2f} "
        "(four-link) on, which is the range where the paper could neglect it."
    )


# --------------------------------------------------------------------------- simulation
def _simulation_cases(ctx: Context):
    from ..oscillation.params import FourLinkParams, TwoLinkParams

    long_knee = 1.5 if ctx.quick else 10.0
    return [
        ("two-link, μ = 0, no T_k", TwoLinkParams(mu=0.0), "off", 10.0),
        ("four-link, μ = 0, no T_k", FourLinkParams(mu=0.0), "off", 10.0),
        ("four-link, μ = 0.5, restoring knee cap", FourLinkParams(), "restoring", long_knee),
        ("four-link, μ = 0, restoring knee cap", FourLinkParams(mu=0.0), "restoring", long_knee),
        ("four-link, μ = 0.5, restoring on shank only", FourLinkParams(), "restoring-shank", 2.0),
        ("four-link, μ = 0.5, T_k as printed", FourLinkParams(), "printed", 2.0),
    ]


KNEE_RTOL = 1e-10
"""The knee-cap gaits switch hundreds of times; trajectories from rtol 1e-9 and 1e-11 part after
about 2 s while their statistics agree from 1e-10 on (docs/khan_chen.md §6): integrate them tighter."""


def _simulate_case(p, knee, T):
    from ..oscillation.models import knee_angles
    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.simulate import simulate, summarize

    nat = natural_oscillation(p)
    tol = {} if knee == "off" else {"rtol": KNEE_RTOL, "atol": KNEE_RTOL / 100}
    r = simulate(p, duration=T, knee=knee, **tol)
    s = summarize(r, nat.omega_n)  # no wall times here: the runner records durations, results stay deterministic
    if r.q.shape[0] == 4:
        early = r.t <= min(2.0, r.t_end)
        s["max_hyperextension_first_2s"] = float(np.max(knee_angles(r.q[:, early])))
    s["beta_n"] = nat.beta_n
    return r, s


def _knee_describing_function_notes():
    """``(sentence parts, whether any fixed point lies near β = 0.61)`` with T_k in eq. 4."""
    from ..errors import InputError
    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.params import FourLinkParams

    notes, near = [], False
    for sign, name in ((+1.0, "printed"), (-1.0, "restoring")):
        try:
            nk = natural_oscillation(FourLinkParams(), knee_sign=sign)
            notes.append(f"{name}: only β_n = {nk.beta_n:.2f} (ω_n = {nk.omega_n:.2f} rad/s)")
            near = near or abs(nk.beta_n - 0.61) < 0.05
        except InputError:
            notes.append(f"{name}: no natural oscillation at all")
    return notes, near


def _simulation(ctx: Context) -> StageOutput:
    from ..plotting.oscillation import q_of_t

    cases = _simulation_cases(ctx)
    results, rows, comps, raw = {}, [], [], {}
    for k, (label, p, knee, T) in enumerate(cases):
        ctx.progress(k, len(cases), label)
        r, s = _simulate_case(p, knee, T)
        results[label], raw[label] = r, s
        rows.append([label, knee, r.status, r.t_end, s.get("omega_dominant"), s["omega_n"],
                     s.get("relative_frequency_error"), float(np.max(s["amplitude_first_half"])),
                     float(np.max(s["amplitude_second_half"])), s.get("max_hyperextension"), r.n_switches])
        if knee == "off":
            comps.append(Comparison(f"{p.name} undamped: FFT dominant frequency vs ω_n", s["omega_n"],
                                    s["omega_dominant"], "rad/s", tolerance=0.05,
                                    remark="paper: natural oscillation sustained"))
    ctx.progress(len(cases), len(cases), "done")
    fig = q_of_t({k: results[k] for k in list(results)[:2]})
    fig_k = q_of_t({k: results[k] for k in list(results)[2:]}, t_max=4.0)
    pr = raw["four-link, μ = 0.5, T_k as printed"]
    comps.append(Comparison("T_k as printed", "knee cap (prevents hyperextension)",
                            f"{pr['status']} at t = {pr['t_end']:.3f} s"))
    notes, near = _knee_describing_function_notes()
    comps.append(Comparison("β_n with T_k in the describing function", 0.61, "; ".join(notes),
                            remark="the paper's β_n = 0.61 implies T_k was left out of eq. 4"))
    table = Table("khan_chen_simulation", "Nonlinear simulation from the natural oscillation",
                  ["case", "knee", "status", "t_end (s)", "ω dominant", "ω_n", "rel. error", "max |q| first half",
                   "max |q| second half", "max hyperextension", "switches"], rows)
    text = _simulation_text(raw, results, notes, near)
    return StageOutput(figures={"khan_chen_q_of_t": fig, "khan_chen_q_of_t_knee": fig_k}, tables=[table],
                       comparisons=comps, text=text, raw=raw)


def _diverges(d, what_else: str) -> str:
    return (f"diverges (a link passes 90°) at t = {d['t_end']:.3f} s" if d["status"] == "diverged"
            else f"stays bounded for the simulated {d['t_end']:.1f} s{what_else}")


def _simulation_text(raw, results, notes, near) -> str:
    from ..oscillation.params import FourLinkParams

    pr, rs = raw["four-link, μ = 0.5, T_k as printed"], raw["four-link, μ = 0.5, restoring on shank only"]
    rc, r0 = raw["four-link, μ = 0.5, restoring knee cap"], raw["four-link, μ = 0, restoring knee cap"]
    off = raw["four-link, μ = 0, no T_k"]
    alpha = FourLinkParams().alpha
    a1, a2 = float(np.max(off["amplitude_first_half"])), float(np.max(off["amplitude_second_half"]))
    kept = off["status"] == "completed" and a2 >= 0.9 * a1
    c1, c2 = float(np.max(rc["amplitude_first_half"])), float(np.max(rc["amplitude_second_half"]))
    switches = results["four-link, μ = 0.5, restoring knee cap"].n_switches
    err = rc["relative_frequency_error"]
    return (
        "Nonlinear simulation of eq. 2/3 (exact contact torque with its stance switch, linearised mechanics; "
        "SciPy DOP853 with every switch located by a terminal event, and Filippov sliding where both sides "
        "push into a switching surface), started on the natural oscillation q = z_n sin ω_n t.\n\n"
        "Without T_k (the describing-function model) the undamped oscillation "
        + (f"is sustained for {off['t_end']:g} s" if kept
           else f"is not sustained ({off['status']} at {off['t_end']:g} s)")
        + f" at the predicted frequency (four-link FFT {off['omega_dominant']:.3f} "
        f"vs ω_n {off['omega_n']:.3f} rad/s, "
        f"{100 * off['relative_frequency_error']:+.2f} %); the peak amplitude is {a1:.2f} rad in the first half and "
        f"{a2:.2f} rad in the second, {'above' if a2 > alpha else 'below'} the α = {alpha:g} of the describing "
        f"function. In that gait the knee hyperextends by up to {off['max_hyperextension']:.2f} rad"
        + (" (β_n < 1: the shank swings further than the thigh)" if off["beta_n"] < 1 else "")
        + ", which is what a knee cap should prevent.\n\n"
        f"T_k as printed (+F_n on the shank once q1 ≥ q2) pushes the knee further into hyperextension: the model "
        f"{_diverges(pr, '')}. With the restoring sign on the shank entry only (eq. 3's layout) it "
        f"{_diverges(rs, '')}"
        + (": a torque on one absolute angle is not a joint torque and does work. " if rs["status"] == "diverged"
           else ". ")
        + f"As a joint torque (−F_n on the shank, +F_n on the thigh; the default 'restoring') the knee cap limits the "
        f"hyperextension to {rc['max_hyperextension_first_2s']:.3f} rad in the first "
        f"{min(2.0, rc['t_end']):g} s and {rc['max_hyperextension']:.3f} rad over {rc['t_end']:g} s with μ = 0.5, "
        f"while the peak amplitude {'grows' if c2 > c1 else 'falls'} from {c1:.2f} rad (first half) to {c2:.2f} rad "
        f"(second half){' despite the damping' if c2 > c1 else ''}; the gait "
        f"runs {100 * abs(err):.1f} % {'faster' if err > 0 else 'slower'} than ω_n, and the undamped model "
        + (f"diverges at t = {r0['t_end']:.2f} s" if r0["status"] == "diverged" else
           f"stays bounded over the simulated {r0['t_end']:.1f} s (peak |q| {np.max(r0['amplitude_first_half']):.2f} "
           f"→ {np.max(r0['amplitude_second_half']):.2f} rad)")
        + f". The knee-cap gait switches {switches} times, so it is integrated at rtol {KNEE_RTOL:g} and only its "
        "statistics (frequency, amplitude, hyperextension) are reported. With the relay's describing function "
        f"added to N ({'; '.join(notes)}) "
        + ("a fixed point near β = 0.61 remains." if near else
           "nothing near β = 0.61 survives: the describing-function model omits T_k, "
           "as the paper's β_n = 0.61 implies.")
    )


# --------------------------------------------------------------------------- Figure 5
def _figure_5(ctx: Context) -> StageOutput:
    from ..oscillation.natural_oscillation import natural_oscillation
    from ..oscillation.params import FourLinkParams
    from ..oscillation.simulate import simulate
    from ..plotting.oscillation import gait_animation_writer, time_lapse

    p = FourLinkParams(mu=0.0)
    ctx.progress(0, 1, "four-link gait")
    nat = natural_oscillation(p)
    beta_n = nat.four_link_beta()
    T = 2 * np.pi / nat.omega_n
    r = simulate(p, duration=3 * T, knee="off", sample_rate=200.0 if ctx.quick else 400.0)
    ctx.progress(1, 1, "done")
    sel = r.t >= T  # one period after the first, when the transient from the sinusoid has settled
    fig = time_lapse(p, r.t[sel], r.q[:, sel], frames=8 if ctx.quick else 12, period=T)
    amp = np.max(np.abs(r.q[:, sel]), axis=1)
    ratio = float(amp[1] / amp[0])
    shank_deg, thigh_deg = MUYBRIDGE_DEG
    jogger = thigh_deg / shank_deg
    comps = [Comparison("Muybridge jogger β (thigh/shank amplitude)", round(jogger, 3), ratio,
                        remark=f"paper: measured from photographs ({shank_deg}°, {thigh_deg}°); ours: amplitude ratio "
                               f"of the simulated nonlinear gait (the describing-function β_n is {beta_n:.2f})")]
    writer = gait_animation_writer(p, r.t, r.q, fps=12 if ctx.quick else 25, seconds=(1.0 if ctx.quick else 2.0) * T)
    side = "above" if ratio > beta_n else "below" if ratio < beta_n else "at"
    text = (
        "Figure 5: time-lapse of the four-link natural-oscillation gait over one period (simulated, undamped, "
        f"no knee torque) and a GIF animation. Simulated amplitudes: shank {np.degrees(amp[0]):.1f}°, thigh "
        f"{np.degrees(amp[1]):.1f}° (β = {ratio:.2f}); the paper's Muybridge jogger measures {shank_deg}° and "
        f"{thigh_deg}° (β = {jogger:.2f}). The nonlinear gait's amplitude ratio sits {side} the describing-function "
        f"β_n = {beta_n:.2f}"
        + (": the sinusoidal approximation is only first-harmonic." if side != "at" else ".")
        + " Hip fixed, as in the model."
    )
    return StageOutput(figures={"khan_chen_fig5": fig}, animations={"khan_chen_fig5_gait": writer}, comparisons=comps,
                       text=text, raw={"amplitudes_rad": amp, "period_s": T})


def stages() -> list[Stage]:
    """The Khan & Chen stages in run order."""
    return [
        Stage("khan_chen_calibration", "Calibration of the lost Table I values", PAPER, _calibration),
        Stage("khan_chen_table3", "Table III: natural vs optimal frequencies, β, minimum costs", PAPER, _table_iii),
        Stage("khan_chen_tables45", "Tables IV and V: β versus mass distribution", PAPER, _tables_iv_v),
        Stage("khan_chen_figures23", "Figures 2 and 3: cost versus frequency for several μ", PAPER, _figures_2_3),
        Stage("khan_chen_figure4", "Figure 4: cost surfaces over (ω, α) and (ω, β)", PAPER, _figure_4),
        Stage("khan_chen_alpha", "Natural frequency versus amplitude α", PAPER, _alpha),
        Stage("khan_chen_simulation", "Nonlinear simulation and the knee torque T_k", PAPER, _simulation),
        Stage("khan_chen_figure5", "Figure 5: time-lapse and animation of the four-link gait", PAPER, _figure_5),
    ]
