"""Figures of a closed-loop execution (:class:`gaitforge.control.execution.ExecutionResult`):
a multi-step animation with the hip path and the ground, the tracking errors over steps, and
the stride map's convergence after a push. matplotlib ``Figure`` objects (no pyplot); nothing
here computes physics except forward kinematics through :mod:`gaitforge.multibody`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .walking import _stick


def _ground_line(ax, ground, x0, x1):
    xs = np.linspace(x0, x1, 400)
    ax.plot(xs, [ground.height(x) for x in xs], color="0.35", lw=1.2)


def figure_tracking_errors(result) -> Figure:
    """Largest virtual-constraint error (single support) and base error (double support)."""
    fig = Figure(figsize=(7, 3.6))
    ax = fig.add_subplot(111)
    for seg in result.segments:
        ax.semilogy(seg.t, np.maximum(seg.error, 1e-9), color="tab:blue" if seg.phase == "single" else "tab:orange",
                    lw=0.9)
    ax.plot([], [], color="tab:blue", label="single support: max |q_a - h_d(s)| (rad)")
    ax.plot([], [], color="tab:orange", label="double support: max |b - r(σ)| (rad, m)")
    for s in result.steps:
        ax.axvline(s.t_start, color="0.85", lw=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error")
    ax.legend(fontsize=8)
    ax.set_title(f"tracking errors over {result.steps_completed} steps", fontsize=9)
    fig.tight_layout()
    return fig


def figure_stride_convergence(result, reference_state=None, push_step: int | None = None) -> Figure:
    """Distance of each step's start state (relative to its stance foot) from ``reference_state``
    (default: the last step's), log scale: the stride map converging after a push."""
    rows = []
    for s in result.steps:
        q = s.start_q.copy()
        q[1] -= s.anchor[0]
        q[2] -= s.anchor[1]
        rows.append(np.r_[q, s.start_v])
    starts = np.array(rows)
    ref = starts[-1] if reference_state is None else np.asarray(reference_state)
    dist = np.linalg.norm(starts - ref, axis=1)
    fig = Figure(figsize=(6, 3.6))
    ax = fig.add_subplot(111)
    ax.semilogy(np.arange(1, len(dist) + 1), np.maximum(dist, 1e-12), "o-", ms=3)
    if push_step is not None:
        ax.axvline(push_step, color="tab:red", lw=0.8, label=f"push in step {push_step}")
        ax.legend(fontsize=8)
    ax.set_xlabel("step")
    ax.set_ylabel("|x_k - x*| (start of single support)")
    ax.set_title("stride map after a push", fontsize=9)
    fig.tight_layout()
    return fig


def write_execution_gif(result, model, path, fps: int = 20, frames_per_step: int = 12) -> None:
    """Animated GIF of the executed steps (stick figure, hip path, ground), written atomically."""
    from PIL import Image

    from ..io import atomic_path

    qs, ts = [], []
    for seg in result.segments:
        idx = np.linspace(0, len(seg.t) - 1, max(2, frames_per_step // (1 if seg.phase == "single" else 3))).astype(int)
        qs += [seg.q[i] for i in idx]
        ts += [seg.t[i] for i in idx]
    if not qs:
        return
    hip = np.array([[q[1], q[2]] for q in qs])
    x0, x1 = hip[:, 0].min() - 0.8, hip[:, 0].max() + 0.8
    frames = []
    for k, q in enumerate(qs):
        fig = Figure(figsize=(7.2, 3.0), dpi=70)
        ax = fig.add_subplot(111)
        _ground_line(ax, result.ground, x0, x1)
        ax.plot(hip[:k + 1, 0], hip[:k + 1, 1], color="0.5", lw=0.8, ls=":")
        _stick(ax, model, q, lw=1.8, colors=("k", "tab:blue", "tab:red"))
        ax.set_xlim(x0, x1)
        ax.set_ylim(-0.1, 1.9)
        ax.set_aspect("equal")
        ax.set_title(f"closed loop, t = {ts[k]:.2f} s, {result.steps_completed} steps"
                     + (f" (fell: {result.fall_reason})" if result.fell else ""), fontsize=7)
        fig.tight_layout()
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        frames.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[:, :, :3].copy()))
    with atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)


_MARGIN_PANELS = (
    ("push in single support (N·s)", (("push_forward", "forward", 1.0), ("push_backward", "backward", 1.0))),
    (
        "push in double support (N·s)",
        (("push_double_forward", "forward", 1.0), ("push_double_backward", "backward", 1.0)),
    ),
    ("ground step (mm)", (("step_down", "down", 1000.0), ("step_up", "up", 1000.0))),
    ("mass error (%)", (("mass_heavier", "heavier", 100.0), ("mass_lighter", "lighter", 100.0))),
)


def figure_margins(margins: dict, recover: int = 10, how: str = "bisection") -> Figure:
    """The robustness margins of several gaits side by side: ``margins`` maps a gait's label to
    the dict of :meth:`gaitforge.control.robustness.Margins.as_dict`. A NaN (no double support
    to push in) is drawn as a missing bar and a 0 (not even the smallest probe survived) as a
    bar of zero height, labelled; ``recover`` and ``how`` name the test in the title."""
    fig = Figure(figsize=(10, 3.4))
    labels = list(margins)
    width = 0.8 / max(1, len(labels))
    for p, (title, keys) in enumerate(_MARGIN_PANELS):
        ax = fig.add_subplot(1, len(_MARGIN_PANELS), p + 1)
        for g, label in enumerate(labels):
            vals = [margins[label][k] * scale for k, _, scale in keys]
            xs = np.arange(len(keys)) + (g - (len(labels) - 1) / 2) * width
            bars = ax.bar(xs, np.nan_to_num(vals), width, label=label, color=f"C{g}")
            for b, v in zip(bars, vals):
                ax.annotate("-" if v != v else f"{v:.2g}", (b.get_x() + b.get_width() / 2, b.get_height()),
                            ha="center", va="bottom", fontsize=6)
        ax.set_xticks(np.arange(len(keys)), [name for _, name, _ in keys], fontsize=8)
        ax.set_title(title, fontsize=9)
    fig.axes[0].legend(fontsize=7)
    fig.suptitle(f"largest perturbation walked over with {recover} further steps ({how})", fontsize=9)
    fig.tight_layout()
    return fig
