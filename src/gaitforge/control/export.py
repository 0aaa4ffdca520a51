"""Export for a robot, and back: the gait as a time table (CSV) and the controller as JSON.

Time table (``write_time_table``): the optimum sampled at a chosen rate, one row per sample, the
first lines ``# name = value`` metadata (step length, step time, impulse, cost per metre,
speed, model), then a header naming every column with its unit::

    time_s, phase, <q_i>_<unit>, d<q_i>_<unit>/s, u_<actuator>_Nm, f_<contact>_x_N, f_<contact>_y_N

``phase`` is ``single`` or ``double``; positions are the Hermite–Simpson cubic of the
collocation, torques and forces linear between knots (as in the collocation); a force of a point
not held in the phase is 0. :func:`read_time_table` reads it back into a
:class:`~.reference.GaitReference` (the samples become the knots), which ``gaitforge execute``
accepts like a saved gait.

Controller (``controller_to_dict``): every field of :class:`~.design.ControllerDesign` (curve
coefficients, phase variable and its range, gains, torque limits, the double-support time and
the liftoff impulse, the planned numbers) plus the start state, under
``"format": "gaitforge-controller"``; :func:`controller_from_dict` inverts it exactly.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .design import ControllerDesign, Gains
from .reference import GaitReference, ReferencePhase

FORMAT = "gaitforge-controller"
META = ("step_length", "step_time", "impulse", "cost_per_m", "speed_m_per_min", "model")


def _unit(name: str, model) -> str:
    _, ix, iy = model.q_index[0] if model.bodies[0].joint.type == "floating" else (None, None, None)
    return "m" if model.joint_names.index(name) in (ix, iy) else "rad"


def columns(model) -> list[str]:
    """Header of the time table for ``model``."""
    cols = ["time_s", "phase"]
    cols += [f"{n}_{_unit(n, model)}" for n in model.joint_names]
    cols += [f"d{n}_{_unit(n, model)}/s" for n in model.joint_names]
    cols += [f"u_{n}_Nm" for n in model.actuated_names]
    for c in model.contact_names:
        cols += [f"f_{c}_x_N", f"f_{c}_y_N"]
    return cols


def sample(ref: GaitReference, model, rate: float):
    """Rows ``(t, phase, q, v, u, f)`` of the gait at ``rate`` Hz (the step's end included)."""
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"--rate must be a positive number of Hz, got {rate}")
    rows = []
    nc = len(model.contact_names)
    for name, ph in (("single", ref.single), ("double", ref.double)):
        if ph is None:
            continue
        t = np.arange(ph.t[0], ph.t[-1], 1.0 / rate)
        t = np.append(t[t < ph.t[-1] - 0.5 / rate], ph.t[-1])  # no near-duplicate last sample
        if len(t) < 3:
            raise InputError(f"--rate {rate:g} Hz gives fewer than 3 samples of the {name}-support phase")
        sp = ph.cubic()
        q, v = sp(t), sp.derivative()(t)
        u = np.column_stack([np.interp(t, ph.t, ph.u[:, j]) for j in range(model.nu)])
        f = np.zeros((len(t), 2 * nc))
        for j in range(ph.forces.shape[1]):
            f[:, j] = np.interp(t, ph.t, ph.forces[:, j])
        rows.append((name, t, q, v, u, f))
    return rows


def time_table_text(ref: GaitReference, model, rate: float) -> str:
    buf = io.StringIO()
    meta = dict(
        step_length=ref.step_length,
        step_time=ref.step_time,
        impulse=ref.impulse,
        cost_per_m=ref.cost_per_m,
        speed_m_per_min=ref.speed,
        model=model.name,
    )
    for k in META:
        buf.write(f"# {k} = {meta[k]!r}\n" if k != "model" else f"# {k} = {meta[k]}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns(model))
    for name, t, q, v, u, f in sample(ref, model, rate):
        for i in range(len(t)):
            w.writerow([repr(float(t[i])), name, *map(repr, map(float, np.r_[q[i], v[i], u[i], f[i]]))])
    return buf.getvalue()


def write_time_table(path, ref: GaitReference, model, rate: float):
    from ..io import write_text

    return write_text(path, time_table_text(ref, model, rate))


def read_time_table(path, model) -> GaitReference:
    """A time table written by :func:`write_time_table`, back as a reference (samples = knots)."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise InputError(f"cannot read time table {path}: {exc.strerror or exc}") from None
    meta = {}
    while lines and lines[0].startswith("#"):
        key, _, val = lines.pop(0)[1:].partition("=")
        meta[key.strip()] = val.strip()
    rows = list(csv.reader(lines))
    if not rows or rows[0] != columns(model):
        raise InputError(f"time table {path}: the header does not match model {model.name!r}")
    try:
        nums = {k: float(meta[k]) for k in META if k != "model"}
        data = [(r[1], np.array([float(r[0])] + [float(x) for x in r[2:]])) for r in rows[1:]]
    except (KeyError, ValueError, IndexError) as exc:
        raise InputError(f"time table {path}: malformed ({exc})") from None
    n, nu, nf = model.nq, model.nu, 2 * len(model.contact_names)
    phases = {}
    for name in ("single", "double"):
        a = np.array([d for p, d in data if p == name])
        if len(a):
            held = 2 if name == "single" else 4
            phases[name] = ReferencePhase(
                a[:, 0],
                a[:, 1 : 1 + n],
                a[:, 1 + n : 1 + 2 * n],
                a[:, 1 + 2 * n : 1 + 2 * n + nu],
                a[:, 1 + 2 * n + nu : 1 + 2 * n + nu + nf][:, :held],
            )
    if "single" not in phases:
        raise InputError(f"time table {path}: no single-support rows")
    return GaitReference(
        phases["single"],
        phases.get("double"),
        nums["step_length"],
        nums["step_time"],
        nums["impulse"],
        nums["cost_per_m"],
        nums["speed_m_per_min"],
    )


def controller_to_dict(design: ControllerDesign, start_q=None, start_v=None) -> dict:
    from dataclasses import fields

    out = {"format": FORMAT, "version": 1}
    for f in fields(design):
        val = getattr(design, f.name)
        if isinstance(val, np.ndarray):
            val = val.tolist()
        elif isinstance(val, Gains):
            val = {"kp": list(val.kp), "kd": list(val.kd)}
        elif isinstance(val, tuple):
            val = list(val)
        out[f.name] = val
    if start_q is not None:
        out["start"] = {"q": np.asarray(start_q, float).tolist(), "v": np.asarray(start_v, float).tolist()}
    return out


def controller_from_dict(d: dict) -> tuple[ControllerDesign, np.ndarray | None, np.ndarray | None]:
    """Inverse of :func:`controller_to_dict`: ``(design, start_q, start_v)``."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError('not a gaitforge controller file (no "format": "gaitforge-controller")')
    try:
        arr = lambda k: None if d[k] is None else np.asarray(d[k], float)  # noqa: E731
        need = lambda k: np.asarray(d[k], float)  # noqa: E731
        design = ControllerDesign(
            model_name=str(d["model_name"]),
            actuated=tuple(d["actuated"]),
            phase_variable=d["phase_variable"],
            theta_plus=float(d["theta_plus"]),
            theta_minus=float(d["theta_minus"]),
            alpha_single=need("alpha_single"),
            ff_single=need("ff_single"),
            alpha_double=arr("alpha_double"),
            ff_double=arr("ff_double"),
            double_support_time=float(d["double_support_time"]),
            impulse=float(d["impulse"]),
            gains_single=Gains(tuple(d["gains_single"]["kp"]), tuple(d["gains_single"]["kd"])),
            gains_double=Gains(tuple(d["gains_double"]["kp"]), tuple(d["gains_double"]["kd"])),
            torque_limit=tuple(float(x) for x in d["torque_limit"]),
            linearisation=d["linearisation"],
            representation=d["representation"],
            touchdown_min_phase=float(d["touchdown_min_phase"]),
            blend_phase=float(d.get("blend_phase", 0.0)),
            double_entry=bool(d.get("double_entry", False)),
            cone_guard=float(d.get("cone_guard", 0.0)),
            load_guard=float(d.get("load_guard", 0.0)),
            double_min_load=float(d.get("double_min_load", 0.0)),
            friction=float(d["friction"]),
            planned=dict(d["planned"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"controller file: missing or malformed field ({exc})") from None
    start = d.get("start")
    if start is None:
        return design, None, None
    return design, np.asarray(start["q"], float), np.asarray(start["v"], float)


def read_controller(path):
    try:
        return controller_from_dict(json.loads(Path(path).read_text()))
    except OSError as exc:
        raise InputError(f"cannot read controller file {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"controller file {path} is not JSON: {exc.msg} at line {exc.lineno}") from None
