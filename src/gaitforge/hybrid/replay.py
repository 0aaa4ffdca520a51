"""Open-loop stability of a saved optimal gait: its torques replayed, its stride map linearised.

A gait saved by ``gaitforge walk --save`` (Hardt et al., section 3.4: single support on foot 1,
heel strike of foot 2, double support, liftoff of foot 1 with the impulse ``p2``, legs
relabelled) lists per phase the knot times, states, torques and forces. Here the torques are
replayed as functions of the time since the phase's start (linear between knots, as in the
collocation, held at the last knot's value past it), single support ends at the located heel
strike, double support after its optimised duration (or earlier if the rear foot's normal
force reaches zero), then the liftoff impulse and the leg swap. The Floquet multipliers of this
stride map (at the gait's own start state) say how the open-loop gait amplifies a perturbation
per step; a closed-loop controller plugs in as ``control`` (one callable per phase).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitforge.contact_sequence import FIVE_LINK_MIRROR, paper_sequence
from gaitforge.errors import InputError
from gaitforge.hybrid.periodic import HasMultipliers
from gaitforge.hybrid.section import SectionChart, StrideMap
from gaitforge.hybrid.simulate import Ground, SimulationOptions
from gaitforge.multibody.model import Model

KNOT_KEYS = ("t", "q", "v", "u", "forces")


@dataclass(frozen=True)
class SavedPhase:
    """Knots of one phase: ``t`` (k,) from the step's start, ``q``, ``v`` (k, nq), ``u`` (k, m)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray


@dataclass(frozen=True)
class SavedGait:
    """A gait from ``gaitforge walk --save``: its two phases and summary numbers."""

    phases: tuple[SavedPhase, SavedPhase]
    impulse: float
    step_length: float
    step_time: float
    speed: float


def _array(entry, key, where, ndim):
    try:
        a = np.asarray(entry[key], float)
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: missing or non-numeric {key!r}") from None
    if a.ndim != ndim or a.shape[0] < 2 or not np.all(np.isfinite(a)):
        raise InputError(f"{where}: {key!r} must be a finite {ndim}-d array with at least 2 knots")
    return a


PAPER_CONTACTS = (("foot1",), ("foot1", "foot2"))
"""Held contact points of the two phases the stride map replays (Hardt et al., section 3.4)."""


def require_paper_step(doc, source: str = "gait") -> None:
    """One InputError line unless the saved gait is the step :func:`gait_stride_map` replays.

    Both walking paths save ``phases`` (the general path adds per phase its ``name`` and
    ``contacts``, and the gait's ``sequence`` and ``slope_rad``); the stride map is built for
    Hardt et al.'s two-phase step on level ground: single support on foot 1, double support.
    """
    phases = doc["phases"]
    names = ", ".join(str(p.get("name", "?")) for p in phases if isinstance(p, dict))
    sequence = doc.get("sequence", "paper")
    if len(phases) != 2 or sequence != "paper":
        raise InputError(f"{source}: the open-loop stride map replays Hardt et al.'s two-phase step (single "
                         f"support, then double support); this gait's contact sequence {sequence!r} has "
                         f"{len(phases)} phase(s) ({names or 'unnamed'})")
    if not all(isinstance(p, dict) for p in phases):
        return  # (parse_saved_gait names the phase that is not a table)
    contacts = tuple(tuple(p.get("contacts", c)) for p, c in zip(phases, PAPER_CONTACTS))
    if contacts != PAPER_CONTACTS:
        raise InputError(f"{source}: the stride map holds foot1, then foot1 and foot2; this gait holds "
                         f"{' then '.join('+'.join(c) for c in contacts)}")
    slope = doc.get("slope_rad", 0.0)
    if slope not in (0, 0.0, None):
        raise InputError(f"{source}: the stride map walks on level ground; this gait was optimised on a slope "
                         f"of {slope} rad")


def parse_saved_gait(doc, source: str = "gait") -> SavedGait:
    """Validate a saved-gait document (a dict as written by ``walk --save``, either path)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("phases"), list) or not doc["phases"]:
        raise InputError(f"{source}: not a saved gait (expected 'phases', as written "
                         "by 'gaitforge walk --save')")
    if doc.get("success") is False:
        raise InputError(f"{source}: the saved gait did not solve (success is false)")
    require_paper_step(doc, source)
    phases = []
    for i, p in enumerate(doc["phases"]):
        where = f"{source}: phase {i + 1}"
        if not isinstance(p, dict):
            raise InputError(f"{where} is not a table")
        t = _array(p, "t", where, 1)
        q, v, u = (_array(p, k, where, 2) for k in ("q", "v", "u"))
        if not (len(q) == len(v) == len(u) == len(t)) or np.any(np.diff(t) <= 0):
            raise InputError(f"{where}: t, q, v, u must have one row per knot and t must increase")
        phases.append(SavedPhase(t, q, v, u))
    nums = {}
    for k in ("impulse", "step_length", "step_time", "speed_m_per_min"):
        val = doc.get(k, 0.0)
        if not isinstance(val, (int, float)) or not math.isfinite(val):
            raise InputError(f"{source}: {k!r} must be a finite number, got {val!r}")
        nums[k] = float(val)
    return SavedGait((phases[0], phases[1]), nums["impulse"], nums["step_length"], nums["step_time"],
                     nums["speed_m_per_min"])


def load_saved_gait(path: str | Path) -> SavedGait:
    """Read a saved gait (JSON); every problem is one InputError line."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise InputError(f"cannot read gait file {str(path)!r}: {exc.strerror}") from None
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not JSON ({exc})") from None
    return parse_saved_gait(doc, str(path))


@dataclass(frozen=True)
class ReplayedTorques:
    """``u(t)`` of one phase: linear between the knots, held past the ends; ``t`` from the
    phase's start. Only the model's ``nu`` actuated columns are replayed."""

    t: np.ndarray
    u: np.ndarray

    def __call__(self, t, q=None, v=None) -> np.ndarray:
        return np.array([np.interp(t, self.t, col) for col in self.u.T])


def replayed_control(gait: SavedGait, nu: int) -> tuple[ReplayedTorques, ...]:
    """Per phase, the saved torques as functions of the time since the phase's start.

    Raises InputError if columns beyond ``nu`` (ankle torques) are non-zero: the model's
    actuators cannot replay them.
    """
    out = []
    for i, p in enumerate(gait.phases):
        if p.u.shape[1] < nu:
            raise InputError(f"phase {i + 1} has {p.u.shape[1]} torque columns, the model needs {nu}")
        if p.u.shape[1] > nu and np.max(np.abs(p.u[:, nu:])) > 1e-9:
            raise InputError(f"phase {i + 1} uses ankle torques, which the model's actuators cannot replay")
        out.append(ReplayedTorques(p.t - p.t[0], p.u[:, :nu]))
    return tuple(out)


def gait_stride_map(model: Model, gait: SavedGait, control=None, ground: Ground = Ground(),
                    options: SimulationOptions = SimulationOptions()) -> tuple[StrideMap, np.ndarray]:
    """The stride map of a saved gait and the gait's own section coordinates.

    ``control`` defaults to the replayed torques (:func:`replayed_control`); pass a tuple of
    callables ``(t, q, v) -> u`` (one per phase) to close the loop.
    """
    ss, ds = gait.phases
    share = (ss.t[-1] - ss.t[0]) / (ds.t[-1] - ss.t[0])
    seq = paper_sequence(single_support=share, coordinates=FIVE_LINK_MIRROR)
    chart = SectionChart(model, "foot1")
    control = replayed_control(gait, model.nu) if control is None else control
    stride = StrideMap(chart, seq, ground, control, durations=(None, float(ds.t[-1] - ds.t[0])),
                       impulses=(0.0, gait.impulse), options=options)
    if ss.q.shape[1] != model.nq:
        raise InputError(f"the gait has {ss.q.shape[1]} coordinates, model {model.name!r} has {model.nq}")
    return stride, chart.coordinates(ss.q[0], ss.v[0])


@dataclass(frozen=True)
class Monodromy(HasMultipliers):
    """The linearised stride map of a saved gait about its own knots.

    ``jacobian`` (dim, dim) in section coordinates, ``multipliers`` on the section (sorted by
    modulus), ``interval_defect`` the largest deviation (state units) of an interval
    re-integrated from its knot from the next knot (the collocation's own error, as
    :func:`gaitforge.walking.verify.reintegrate_intervals` measures it).
    """

    jacobian: np.ndarray
    multipliers: np.ndarray
    interval_defect: float


def _interval(sens_rhs, model, control, t0, t1, y0, Phi0, options):
    from scipy.integrate import solve_ivp
    n, d = model.nq, Phi0.shape[1]

    def rhs(t, z):
        u = control(t, z[:n], z[n:2 * n])
        return sens_rhs(np.concatenate([z, model.actuation @ u]))

    sol = solve_ivp(rhs, (t0, t1), np.concatenate([y0, Phi0.reshape(-1, order="F")]), method="DOP853",
                    rtol=options.rtol, atol=options.atol)
    z = sol.y[:, -1]
    return z[:2 * n], z[2 * n:].reshape(2 * n, d, order="F")


def knot_monodromy(stride: StrideMap, gait: SavedGait) -> Monodromy:
    """Open-loop Floquet multipliers of a saved gait, linearised about its knots.

    A whole open-loop step from the gait's start does not follow the gait: the collocation's
    error (about 1e-3 per interval) grows by orders of magnitude over single support, the
    torso balancing like an inverted pendulum. The monodromy matrix is therefore chained from
    the variational equations of each collocation interval, integrated from its knot under the
    replayed torques (multiple shooting), with the saltation of the heel-strike guard at the
    end of single support, the impact map's and the liftoff impulse's Jacobians, and the leg
    swap — the linearisation of the stride map about the optimised trajectory itself.
    """
    from gaitforge.contact_sequence import swap_permutation
    from gaitforge.hybrid.periodic import restricted_multipliers
    from gaitforge.hybrid.simulate import _controller, _torques
    from gaitforge.hybrid.variational import _jump, lift_jacobian

    chart, model, seq = stride.chart, stride.chart.model, stride.sequence
    comp, n = stride.sensitivities, model.nq
    x0 = chart.coordinates(gait.phases[0].q[0], gait.phases[0].v[0])
    Phi, defect = lift_jacobian(chart, x0), 0.0
    for i, (_ph, saved) in enumerate(zip(seq.phases, gait.phases)):
        tr, sens, control = seq.transition(i), comp.phases[i], _controller(stride.control, i)
        t = saved.t - saved.t[0]
        for k in range(len(t) - 1):
            yk = np.concatenate([saved.q[k], saved.v[k]])
            y, Phi = _interval(sens.rhs, model, control, t[k], t[k + 1], yk, Phi, stride.options)
            defect = max(defect, float(np.max(np.abs(y - np.concatenate([saved.q[k + 1], saved.v[k + 1]])))))
        y = np.concatenate([saved.q[-1], saved.v[-1]])
        u = _torques(control, model.nu, t[-1], y[:n], y[n:])
        tau = model.actuation @ u
        if tr.touchdown:
            F = np.concatenate([y[n:], comp.plain[i](y[:n], y[n:], u)[0]])
            grad = np.asarray(sens.grads[("touchdown", tr.touchdown[0])](np.concatenate([y, tau]))).ravel()
            Phi = Phi - np.outer(F, grad @ Phi) / (grad @ F)
            y, D = _jump(comp.impacts[i], y[:n], y[n:])
            Phi = D @ Phi
        if tr.release and stride.impulses is not None and stride.impulses[i]:
            y, D = _jump(comp.liftoffs[i], y[:n], y[n:], stride.impulses[i])
            Phi = D @ Phi
    perm = list(swap_permutation(model.joint_names, seq))
    rows = perm + [n + p for p in perm]
    sel = list(chart.free) + [n + j for j in chart.free]
    J = Phi[rows][sel]
    lam, _ = restricted_multipliers(J, stride.constraint_rows(x0))
    return Monodromy(J, lam, defect)
