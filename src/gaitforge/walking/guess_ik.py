"""Kinematic initial guesses for any biped by numerical inverse kinematics of its own legs.

The guess generalises the five-link guess of :mod:`gaitforge.walking.guess` (which solves the
two-link inverse kinematics of Hardt et al., appendix 3, eq. 14-16, in closed form): the root
moves forward at the average speed at a constant height, held contact points stay at their
ground points, a swinging foot follows a smooth arc from ``-p1`` to ``+p1`` (relative to its
standing position), and at every knot the coordinates solve the damped least-squares problem

    min_q  sum_targets |c(q) - c*|^2 + |root(q) - root*|^2 + w^2 |q - q_nom|^2

(SciPy ``least_squares`` within the joint ranges, started from the previous knot). Velocities
are finite differences, torques zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import multibody as mb
from .biped import feet

REGULARISATION = 1e-3


@dataclass(frozen=True)
class StepTiming:
    """Phase boundaries of one step (s) and its step length (m)."""

    bounds: tuple      # (t_0 = 0, t_1, ..., t_n = T)
    step_length: float


def share_guesses(sequence) -> list[float]:
    """Phase shares for a guess: fixed shares as given, free ones split the remainder."""
    fixed = [ph.duration for ph in sequence.phases if not isinstance(ph.duration, tuple)]
    free = [ph for ph in sequence.phases if isinstance(ph.duration, tuple)]
    rest = (1.0 - sum(fixed)) / len(free) if free else 0.0
    return [rest if isinstance(ph.duration, tuple) else float(ph.duration) for ph in sequence.phases]


def _nominal(model, limits) -> np.ndarray:
    q = np.zeros(model.nq)
    for name, (lo, hi) in limits.ranges.items():
        k = model.coordinate_index(name)
        q[k] = np.clip(0.0, lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
    return q


class LegTargets:
    """Where every contact point should be at time ``t`` of the step (or ``None``: free)."""

    def __init__(self, model, sequence, timing: StepTiming, clearance: float):
        self.model, self.seq, self.timing, self.clearance = model, sequence, timing, clearance
        q0 = np.zeros(model.nq)
        self.offset = {c: float(p[0]) for c, p in zip(model.contact_names, np.asarray(mb.contact_points(model, q0)))}
        groups = feet(model)
        c0 = sequence.phases[0].contacts[0]
        self.leg_a = next(g for g in groups if c0 in g)
        self.leg_b = next(g for g in groups if g is not self.leg_a)
        self.base = -self.offset[c0]
        held_b = [any(c in ph.contacts for c in self.leg_b) for ph in sequence.phases]
        self.b_land = next((i for i in range(1, len(held_b)) if held_b[i] and not held_b[i - 1]), None)
        self.held_b = held_b

    def phase_of(self, t):
        b = self.timing.bounds
        return min(int(np.searchsorted(b, t, side="right")) - 1, len(b) - 2)

    def leg_b_x(self, t, i):
        D, b = self.timing.step_length, self.timing.bounds
        if self.held_b[i]:
            return (D if (self.b_land is not None and i >= self.b_land) else -D), 0.0
        t0 = b[0] if not self.held_b[0] else b[max(k for k in range(i + 1) if self.held_b[k]) + 1]
        t1 = b[self.b_land] if self.b_land is not None else b[-1]
        tau = np.clip((t - t0) / max(t1 - t0, 1e-9), 0, 1)
        return -D + 2 * D * (3 * tau**2 - 2 * tau**3), self.clearance * np.sin(np.pi * tau)

    def targets(self, t, i):
        """``{contact: (x, y)}`` for the contacts with a target at time ``t`` in phase ``i``."""
        held = self.seq.phases[i].contacts
        out = {}
        a_held = any(c in held for c in self.leg_a)
        for c in self.leg_a:
            if c in held or not a_held:
                out[c] = (self.base + self.offset[c], 0.0 if c in held else 0.3 * self.clearance)
        bx, by = self.leg_b_x(t, i)
        b_held = any(c in held for c in self.leg_b)
        for c in self.leg_b:
            if c in held or not b_held:
                out[c] = (self.base + self.offset[c] + bx, 0.0 if c in held else by)
        return out


def _ik_functions(model):
    q = ca.SX.sym("q", model.nq)
    pts = mb.contact_points(model, q)
    P = ca.Function("pts", [q], [ca.reshape(pts.T, -1, 1)])
    return P, ca.Function("points_jacobian", [q], [ca.jacobian(ca.reshape(pts.T, -1, 1), q)])


def solve_pose(model, P, Jf, targets, root, q_start, q_nom, lo, hi):
    """One knot of the damped least-squares inverse kinematics (module docstring)."""
    idx = [model.contact_names.index(c) for c in targets]
    goal = np.array([targets[c] for c in targets]).reshape(-1)
    rows = np.array([[2 * k, 2 * k + 1] for k in idx]).reshape(-1)
    rx, ry = model.q_index[0][1], model.q_index[0][2]

    def res(q):
        c = np.asarray(P(q)).ravel()[rows] - goal
        return np.concatenate([c, [q[rx] - root[0], q[ry] - root[1]], REGULARISATION * (q - q_nom)])

    def jac(q):
        Jc = np.asarray(Jf(q))[rows]
        Jr = np.zeros((2, model.nq))
        Jr[0, rx] = Jr[1, ry] = 1.0
        return np.vstack([Jc, Jr, REGULARISATION * np.eye(model.nq)])

    # imported on first use: a walk from stored starts builds no inverse-kinematics guess, and
    # scipy.optimize is slow to import (benchmarks/bench_general.py)
    from scipy.optimize import least_squares

    x0 = np.clip(q_start, lo + 1e-9, hi - 1e-9)
    return least_squares(res, x0, jac=jac, bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12).x


def ik_guess(form, step_length: float, clearance: float | None = None, speed_si: float | None = None,
             shares=None):
    """Knot guesses ``(p, xs, us)`` for :class:`~.formulation_general.GeneralFormulation`,
    timed for the average speed ``speed_si`` (m/s; default the formulation's problem's), the
    phases sharing the step time as ``shares`` (one per phase, summing to 1; default
    :func:`share_guesses`)."""
    pr, model, seq = form.problem, form.model, form.seq
    v = pr.speed_si if speed_si is None else float(speed_si)
    D = float(step_length)
    T = D / v
    shares = share_guesses(seq) if shares is None else [float(x) for x in shares]
    bounds = tuple(np.concatenate([[0.0], np.cumsum(shares) * T]))
    h = (0.02 + 0.08 * D) if clearance is None else clearance
    tg = LegTargets(model, seq, StepTiming(bounds, D), h)
    xl, xu = form._state_bounds()
    lo, hi = np.array(xl[: model.nq]), np.array(xu[: model.nq])
    q_nom = _nominal(model, pr.limits)
    H = 0.98 * form.height
    y0 = np.sqrt(max(H**2 - (0.65 * D) ** 2, (0.5 * H) ** 2))
    P, Jf = _ik_functions(model)
    q_prev = q_nom.copy()
    xs, us = [], []
    for i, n in enumerate(form.nodes):
        t = np.linspace(bounds[i], bounds[i + 1], n + 1)
        poses = []
        for tk in t:
            root = (tg.base - 0.5 * D + v * tk, y0)
            q_prev = solve_pose(model, P, Jf, tg.targets(min(tk, bounds[i + 1] - 1e-12), i), root, q_prev,
                                q_nom, lo, hi)
            poses.append(q_prev)
        qs = np.array(poses)
        vel = np.gradient(qs, t, axis=0)
        xs.append(np.hstack([qs, vel]))
        us.append(np.zeros((n + 1, form.nu[i])))
    p = _parameters(form, tg, D, shares)
    return p, xs, us


def _parameters(form, tg, D, shares):
    L = form.layout
    p = np.zeros(L.n)
    p[0], p[1] = D, 1.0 if form.problem.liftoff else 0.0
    for i, s in enumerate(L.shares):
        if isinstance(s, int):
            p[s] = shares[i]
    for i, ph in enumerate(form.seq.phases):
        for c in ph.contacts:
            bx = tg.leg_b_x(tg.timing.bounds[i], i)[0] if c in tg.leg_b else 0.0
            p[L.anchors[i][c]] = tg.base + tg.offset[c] + bx
    return p
