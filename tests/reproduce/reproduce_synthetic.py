"""Synthetic reproduce stages: tiny figures, a tiny GIF writer, tables, comparisons.

They exercise every kind of output a real pipeline returns, in milliseconds, so the runner,
report and browser tests do not depend on the papers' pipelines. Run as a script
(``python reproduce_synthetic.py OUT [--slow-gif MARKER] [--cli]``) it is the child process the\ninterrupt tests kill.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from gaitforge.reproduce.stage import Comparison, Context, Stage, StageOutput, Table


def tiny_figure(freq: float) -> Figure:
    fig = Figure(figsize=(2.0, 1.5), dpi=60)
    ax = fig.add_subplot()
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.sin(2 * np.pi * freq * t))
    ax.set_title(f"f = {freq:g}")
    return fig


def gif_writer(n_frames: int = 4, delay: float = 0.0, marker: Path | None = None):
    """A writer that draws a moving square; with ``delay`` it writes the file slowly, in two
    halves, touching ``marker`` in between (the kill test kills the process there)."""

    def write(path: Path) -> None:
        frames = []
        for k in range(n_frames):
            im = Image.new("P", (32, 24), 0)
            im.putpalette([255, 255, 255, 200, 40, 40] + [0, 0, 0] * 254)
            for x in range(6):
                for y in range(6):
                    im.putpixel((2 + 6 * k + x, 9 + y), 1)
            frames.append(im)
        import io

        buf = io.BytesIO()
        frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=100, loop=0)
        data = buf.getvalue()
        with open(path, "wb") as fh:
            fh.write(data[: len(data) // 2])
            fh.flush()
            if marker is not None:
                marker.write_text(str(path))
            time.sleep(delay)
            fh.write(data[len(data) // 2 :])

    return write


def matplotlib_gif_writer(n_frames: int = 4):
    """The way the pipelines write animations: a FuncAnimation saved by PillowWriter."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    def write(path: Path) -> None:
        fig = Figure(figsize=(1.5, 1.2), dpi=50)
        ax = fig.add_subplot()
        ax.set_xlim(0, n_frames)
        ax.set_ylim(-1, 1)
        (line,) = ax.plot([], [], "o-")

        def frame(k):
            line.set_data([0, k], [0, (-1) ** k * 0.5])
            return (line,)

        FuncAnimation(fig, frame, frames=n_frames).save(path, writer=PillowWriter(fps=5))

    return write


def _oscillation(ctx: Context) -> StageOutput:
    freqs = [1.0, 2.0, 3.0] if ctx.quick else [1.0, 1.5, 2.0, 2.5, 3.0]
    rows = []
    for i, f in enumerate(freqs):
        omega = 2 * np.pi * f
        rows.append([f, omega, float(np.sqrt(omega)), f"point {i}"])
        ctx.progress(i + 1, len(freqs), f"f={f:g}")
    table = Table("syn_table", "Synthetic natural frequencies", ["f (Hz)", "omega (rad/s)", "sqrt", "label"],
                  rows, note="A *note* under the table.")
    comparisons = [
        Comparison("omega at 1 Hz", 6.28, float(2 * np.pi), "rad/s", tolerance=0.01,
                   remark="a prediction inside its tolerance"),
        Comparison("calibrated k", 100.0, 100.0, "N m/rad", fitted=True, remark="fitted"),
        Comparison("cost", 90.11, 58.3, "(N m)^2", tolerance=0.05, remark="outside tolerance"),
        Comparison("shape", None, "monotone", remark="the paper states only a shape"),
    ]
    text = (
        "## What was computed\n\nThe natural frequency of a **synthetic** oscillator, "
        "`omega = 2 pi f`, over a sweep.\n\n- choice one: k_o fixed\n- choice two <script>x</script>\n\n"
        "| a | b |\n|---|---|\n| 1 | 2 |\n"
    )
    return StageOutput(
        figures={"syn_fig": tiny_figure(freqs[-1])},
        tables=[table],
        comparisons=comparisons,
        raw={"parameters": {"freqs": np.array(freqs)}, "solver": {"tol": 1e-9},
             "omega": np.array([r[1] for r in rows])},
        text=text,
    )


def _animation(ctx: Context) -> StageOutput:
    return StageOutput(
        animations={"syn_walk": matplotlib_gif_writer()},
        figures={"syn_fig2": tiny_figure(0.5)},
        raw={"frames": 4},
        text="An animation of a square.",
    )


def _sweep(delay: float = 0.0, marker: Path | None = None):
    def run(ctx: Context) -> StageOutput:
        speeds = np.linspace(10.0, 50.0, 3 if ctx.quick else 5)
        rows = []
        for i, v in enumerate(speeds):
            rows.append([float(v), float(1.0 + 0.01 * (v - 30.0) ** 2)])
            ctx.progress(i + 1, len(speeds), f"v={v:g} m/min")
        return StageOutput(
            figures={"syn_sweep": tiny_figure(2.0)},
            animations={"syn_walk_slow": gif_writer(delay=delay, marker=marker)},
            tables=[Table("syn_sweep", "Synthetic energy sweep", ["v (m/min)", "J"], rows)],
            comparisons=[Comparison("min energy speed", 30.0, 30.0, "m/min", tolerance=0.02)],
            raw={"speeds": speeds, "J": [r[1] for r in rows]},
            text="Sweep over speeds; see [the paper](https://example.org/paper).",
        )

    return run


def _boom(ctx: Context) -> StageOutput:
    raise RuntimeError("synthetic failure")


def make_stages(*, fail: bool = False, delay: float = 0.0, marker: Path | None = None) -> list[Stage]:
    stages = [
        Stage("syn_osc", "Synthetic oscillation table", "khan_chen", _oscillation),
        Stage("syn_anim", "Synthetic animation", "khan_chen", _animation),
        Stage("syn_sweep", "Synthetic sweep", "hardt", _sweep(delay, marker)),
    ]
    if fail:
        stages.insert(1, Stage("syn_boom", "A stage that raises", "khan_chen", _boom))
    return stages


if __name__ == "__main__":
    from gaitforge.reproduce import runner
    from gaitforge.reproduce.progress import Progress

    out = Path(sys.argv[1])
    marker = Path(sys.argv[sys.argv.index("--slow-gif") + 1]) if "--slow-gif" in sys.argv else None
    stages = make_stages(delay=60.0 if marker else 0.0, marker=marker)
    if "--cli" in sys.argv:  # through `gaitforge reproduce`, with these stages as its pipelines
        from gaitforge.cli import main

        runner.load_pipelines = lambda papers=runner.PAPERS: runner.Pipelines(tuple(stages))
        sys.exit(main(["reproduce", "--out", str(out), "--quiet"]))
    summary = runner.run(stages, out, code="synthetic", progress=Progress(enabled=False))
    sys.exit(0 if summary.ok else 1)
