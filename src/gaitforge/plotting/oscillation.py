"""Figures of the Khan & Chen reproduction (Figures 2–5, ω_n(α), q(t)) and the gait animation.

Consumes the pure data of :mod:`gaitforge.oscillation.studies` and
:mod:`gaitforge.oscillation.simulate`; builds ``matplotlib.figure.Figure`` objects directly.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..oscillation.models import link_points  # noqa: E402

_UNITS = {"torque": "(N m)$^2$", "torque-rate": "(N m/s)$^2$"}


def cost_vs_frequency(torque: dict, rate: dict, title: str) -> Figure:
    """Figures 2 and 3: cost versus ω for several μ, torque (left) and torque rate (right)."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    for ax, data, name in zip(fig.subplots(1, 2), (torque, rate), ("torque", "torque-rate")):
        for mu, c, wmin in zip(data["mu"], data["cost"], data["omega_min"]):
            line = ax.semilogy(data["omega"], np.maximum(c, 1e-300), label=f"μ = {mu:g}")[0]
            i = int(np.argmin(np.abs(data["omega"] - wmin)))
            ax.plot([wmin], [c[i]], "o", color=line.get_color(), ms=5)
        # the torque rate vanishes at ω = 0: keep the log axis on the interesting range
        pos = data["cost"][:, data["omega"] > 0.5]
        ax.set_ylim(0.3 * pos.min(), 3 * pos.max())
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel(f"input {name.replace('-', ' ')} cost {_UNITS[name]}")
        ax.set_title(f"{title}: {name.replace('-', ' ')}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def cost_surfaces(two: dict, four: dict) -> Figure:
    """Figure 4: input torque over (ω, α) for two-link (top) and over (ω, β) for four-link (bottom)."""
    fig = Figure(figsize=(8, 8), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    for ax, d, ylab, key in ((ax1, two, "α (rad)", "alpha"), (ax2, four, "β", "beta")):
        C = np.log10(d["cost"])
        m = ax.pcolormesh(d["omega"], d[key], C, shading="auto", cmap="viridis")
        ax.contour(d["omega"], d[key], C, levels=12, colors="w", linewidths=0.4)
        star = d.get("nominal", (*d["argmin"], d["min"]))
        what = "at nominal α" if "nominal" in d else "min"
        ax.plot(star[0], star[1], "r*", ms=14, label=f"{what}: {star[2]:.2f} at ω={star[0]:.2f}, {key}={star[1]:.3f}")
        if "omega_min_per_alpha" in d:
            ax.plot(d["omega_min_per_alpha"], d[key], "r--", lw=1, label="min over ω per α")
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel(ylab)
        ax.legend(fontsize=8, loc="upper right")
        fig.colorbar(m, ax=ax, label="log$_{10}$ input torque cost (N m)$^2$")
    ax1.set_title("two-link: input torque vs frequency and amplitude")
    ax2.set_title("four-link: input torque vs frequency and amplitude ratio")
    return fig


def omega_vs_alpha(two: dict, four: dict) -> Figure:
    """ω_n versus the amplitude α (two- and four-link), with β_n of the four-link."""
    fig = Figure(figsize=(9, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(two["alpha"], two["omega_n"], "-o", ms=3, label="two-link")
    ax1.plot(four["alpha"], four["omega_n"], "-s", ms=3, label="four-link")
    ax1.set_xlabel("α (rad)")
    ax1.set_ylabel("ω$_n$ (rad/s)")
    ax1.set_title("natural frequency vs amplitude")
    ax1.grid(alpha=0.3)
    ax1.legend()
    ax2.plot(four["alpha"], four["beta_n"], "-s", ms=3, color="C1")
    ax2.set_xlabel("α (rad)")
    ax2.set_ylabel("β$_n$ (four-link)")
    ax2.set_title("mode shape vs amplitude")
    ax2.grid(alpha=0.3)
    return fig


def q_of_t(results: dict, t_max: float | None = None) -> Figure:
    """``q(t)`` of one or more simulations: ``{label: SimulationResult}``, one panel each."""
    fig = Figure(figsize=(10, 2.6 * len(results)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(results), 1, squeeze=False)[:, 0])
    names2 = ["q1 (leg 1)", "q2 (leg 2)"]
    names4 = ["q1 shank L", "q2 thigh L", "q3 thigh R", "q4 shank R"]
    for ax, (label, r) in zip(axes, results.items()):
        names = names2 if r.q.shape[0] == 2 else names4
        sel = slice(None) if t_max is None else r.t <= t_max
        for k in range(r.q.shape[0]):
            ax.plot(r.t[sel], r.q[k][sel], lw=1, label=names[k])
        ax.set_title(f"{label} — {r.status} at t = {r.t_end:.2f} s")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("q (rad)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    return fig


def _draw_biped(ax, p, q, dx=0.0, alpha=1.0):
    pts = link_points(p, q)
    colors = ("C0", "C3")
    for leg, c in zip(pts, colors):
        ax.plot(leg[:, 0] + dx, leg[:, 1], "-o", color=c, lw=2.5, ms=3, alpha=alpha)
    ax.plot([dx], [0.0], "ko", ms=6, alpha=alpha)


def time_lapse(p, t, q, frames: int = 10, period: float | None = None) -> Figure:
    """Figure 5: stick-figure snapshots over one period, side by side (Muybridge-style)."""
    t = np.asarray(t)
    T = period if period is not None else t[-1] - t[0]
    times = t[0] + np.linspace(0, T, frames, endpoint=False)
    idx = [int(np.argmin(np.abs(t - s))) for s in times]
    fig = Figure(figsize=(1.3 * frames, 3.0), layout="constrained")
    ax = fig.subplots()
    for k, i in enumerate(idx):
        _draw_biped(ax, p, q[:, i], dx=1.2 * p.l * k)
        ax.text(1.2 * p.l * k, 0.1 * p.l, f"{t[i] - t[idx[0]]:.3f}", ha="center", fontsize=7)
    ax.axhline(-p.l * (1 - p.eps), color="0.6", lw=0.8, ls="--")
    ax.set_ylim(-1.1 * p.l, 0.3 * p.l)
    ax.set_aspect("equal")
    ax.set_axis_off()
    fig.suptitle(f"{p.name} natural-oscillation gait over one period ({T:.3f} s; times in s); "
                 "dashed line: height where the foot spring engages", fontsize=9)
    return fig


def gait_animation_writer(p, t, q, fps: int = 25, seconds: float | None = None):
    """Return ``write(path)`` that renders the gait as a GIF (``matplotlib.animation.PillowWriter``)."""

    def write(path: Path) -> None:
        from matplotlib.animation import FuncAnimation, PillowWriter

        tt = np.asarray(t)
        span = (tt[-1] - tt[0]) if seconds is None else min(seconds, tt[-1] - tt[0])
        times = tt[0] + np.arange(0, span, 1.0 / fps)
        idx = [int(np.argmin(np.abs(tt - s))) for s in times]
        fig = Figure(figsize=(3.2, 3.2), layout="constrained")
        ax = fig.subplots()

        def draw(k):
            ax.clear()
            _draw_biped(ax, p, q[:, idx[k]])
            ax.axhline(-p.l * (1 - p.eps), color="0.6", lw=0.8, ls="--")
            ax.set_xlim(-1.1 * p.l, 1.1 * p.l)
            ax.set_ylim(-1.1 * p.l, 0.25 * p.l)
            ax.set_aspect("equal")
            ax.set_axis_off()
            ax.set_title(f"{p.name}  t = {tt[idx[k]]:.2f} s", fontsize=9)
            return []

        anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
        anim.save(str(path), writer=PillowWriter(fps=fps))

    return write
