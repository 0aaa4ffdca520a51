"""The simplest walking model's limit equations (Garcia, Chatterjee, Ruina & Coleman 1998,
"The simplest walking model: stability, complexity, and scaling", eq. (3)–(5)).

In the limit of a vanishing foot-to-hip mass ratio m/M -> 0, with l = g = 1, the stance angle
theta (from the slope normal) and the angle phi between the legs obey

    theta'' = sin(theta - gamma),
    theta'' - phi'' + theta'^2 sin(phi) - cos(theta - gamma) sin(phi) = 0,

heel strike happens when ``phi - 2 theta = 0`` (the swing foot on the ground line ahead of the
stance foot; the scuffing near mid-stance is ignored) and the transition map is

    theta+ = -theta-,   phi+ = -2 theta-,   theta'+ = cos(2 theta-) theta'-,
    phi'+ = cos(2 theta-) (1 - cos(2 theta-)) theta'-.

After heel strike ``phi = 2 theta`` and ``phi' = (1 - cos 2 theta) theta'`` (the massless swing
leg's rate is fixed by the impact), so the Poincaré section is two-dimensional: ``x = (theta,
theta')`` just after heel strike, and the stride map has two Floquet multipliers.

This is a model of its own (not a multibody model): :class:`LimitWalker` offers the stride-map
interface of :class:`gaitforge.hybrid.section.StrideMap` (``step``, ``coordinates_after``,
``constraint_rows``, ``linearised``), so the shooting and the continuation run on it unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from gaitforge.hybrid.simulate import PhaseResult, StepResult


def limit_rhs(s, gamma: float) -> np.ndarray:
    """Garcia et al. (1998), eq. (3): ``(theta', theta'', phi', phi'')`` of ``s = (theta,
    theta', phi, phi')``."""
    th, dth, ph, dph = s
    a = math.sin(th - gamma)
    return np.array([dth, a, dph, a + dth * dth * math.sin(ph) - math.cos(th - gamma) * math.sin(ph)])


def limit_rhs_jacobian(s, gamma: float) -> np.ndarray:
    """d(limit_rhs)/ds (4, 4)."""
    th, dth, ph, _ = s
    c, sn = math.cos(th - gamma), math.sin(th - gamma)
    return np.array([[0, 1, 0, 0], [c, 0, 0, 0], [0, 0, 0, 1],
                     [c + sn * math.sin(ph), 2 * dth * math.sin(ph),
                      (dth * dth - c) * math.cos(ph), 0]], float)


def transition(s) -> np.ndarray:
    """Garcia et al. (1998), eq. (5): the heel-strike transition map."""
    th, dth = s[0], s[1]
    c2 = math.cos(2 * th)
    return np.array([-th, c2 * dth, -2 * th, c2 * (1 - c2) * dth])


def transition_jacobian(s) -> np.ndarray:
    th, dth = s[0], s[1]
    c2, s2 = math.cos(2 * th), math.sin(2 * th)
    return np.array([[-1, 0, 0, 0], [-2 * s2 * dth, c2, 0, 0], [-2, 0, 0, 0],
                     [(-2 * s2 + 4 * c2 * s2) * dth, c2 * (1 - c2), 0, 0]], float)


def lift(x) -> np.ndarray:
    """Section coordinates ``(theta, theta')`` -> full state just after heel strike."""
    th, dth = x
    return np.array([th, dth, 2 * th, (1 - math.cos(2 * th)) * dth])


def lift_jacobian(x) -> np.ndarray:
    th, dth = x
    return np.array([[1, 0], [0, 1], [2, 0], [2 * math.sin(2 * th) * dth, 1 - math.cos(2 * th)]])


def _ahead(s) -> float:
    """Swing foot's position along the slope relative to the stance foot (l = 1)."""
    return math.sin(s[0] - s[2]) - math.sin(s[0])


@dataclass(frozen=True)
class _TerminalEvent:
    """A ``solve_ivp`` event that stops the integration when ``g(t, z)`` crosses zero in
    ``direction`` (``+1`` rising, ``-1`` falling); SciPy reads the two attributes."""

    g: Callable[[float, np.ndarray], float]
    direction: float
    terminal: bool = True

    def __call__(self, t: float, z: np.ndarray) -> float:
        return self.g(t, z)


@dataclass(frozen=True)
class LimitWalker:
    """Stride map of the limit equations on slope ``gamma`` (rad, downhill positive)."""

    gamma: float
    rtol: float = 1e-12
    atol: float = 1e-12
    t_max: float = 20.0
    arm_distance: float = 1e-3

    dim = 2

    def _integrate(self, x, with_sensitivity: bool):
        g = self.gamma
        s0 = lift(x)
        if with_sensitivity:
            z0 = np.concatenate([s0, lift_jacobian(x).ravel()])

            def rhs(t, z):
                sens = limit_rhs_jacobian(z[:4], g) @ z[4:].reshape(4, 2)
                return np.concatenate([limit_rhs(z[:4], g), sens.ravel()])
        else:
            z0 = s0

            def rhs(t, z):
                return limit_rhs(z[:4], g)

        arm = _TerminalEvent(lambda t, z: _ahead(z) - self.arm_distance, +1)
        # phi - 2 theta rising: the foot moves into the ground (theta < 0)
        strike = _TerminalEvent(lambda t, z: z[2] - 2 * z[0], +1)
        # the hip reaches the ground: the stance leg lies flat
        fall = _TerminalEvent(lambda t, z: math.cos(z[0]) - 1e-3, -1)

        sol = solve_ivp(rhs, (0, self.t_max), z0, "DOP853", events=[arm, fall], rtol=self.rtol, atol=self.atol)
        ts, zs = [sol.t], [sol.y]
        if sol.status == 1 and sol.t_events[0].size:
            t0 = sol.t[-1]
            sol = solve_ivp(rhs, (t0, self.t_max), sol.y[:, -1], "DOP853", events=[strike, fall],
                            rtol=self.rtol, atol=self.atol)
            ts.append(sol.t[1:])
            zs.append(sol.y[:, 1:])
            status = "ok" if sol.t_events[0].size else ("fell" if sol.t_events[1].size else "timeout")
        else:
            status = "fell" if sol.status == 1 else "timeout"
        return np.concatenate(ts), np.concatenate(zs, axis=1).T, status

    def step(self, x) -> StepResult:
        t, z, status = self._integrate(np.asarray(x, float), False)
        ph = PhaseResult(("foot1",), t, z[:, [0, 2]], z[:, [1, 3]], np.zeros((len(t), 0)),
                         np.zeros((len(t), 0)), status, "touchdown" if status == "ok" else status)
        if status != "ok":
            why = {"fell": f"fell at t = {t[-1]:.4g} (the hip reached the ground)",
                   "timeout": f"no heel strike before t = {t[-1]:.4g}"}[status]
            return StepResult(status, why, (ph,))
        pre = z[-1, :4]
        post = transition(pre)
        step = np.array([2 * abs(math.sin(pre[0])), 0.0])
        return StepResult("ok", "", (ph,), ((pre[[0, 2]], pre[[1, 3]]),), ((post[[0, 2]], post[[1, 3]]),),
                          post[[0, 2]], post[[1, 3]], step, float(t[-1]))

    def coordinates_after(self, res: StepResult) -> np.ndarray:
        if res.q_next is None or res.v_next is None:
            raise ValueError(f"no section coordinates after a step that ended {res.status!r}")
        return np.array([res.q_next[0], res.v_next[0]])

    def __call__(self, x) -> np.ndarray:
        res = self.step(x)
        return self.coordinates_after(res) if res.ok else np.full(2, np.nan)

    def constraint_rows(self, x):
        return None

    def stance_angle(self, x) -> float:
        return float(x[0])

    def linearised(self, x):
        """``(P(x), DP(x), reason)``: variational equations, saltation at heel strike
        (guard ``phi - 2 theta``), the transition map's Jacobian."""
        x = np.asarray(x, float)
        t, z, status = self._integrate(x, True)
        if status != "ok":
            return np.full(2, np.nan), np.full((2, 2), np.nan), status
        s, Phi = z[-1, :4], z[-1, 4:].reshape(4, 2)
        F, grad = limit_rhs(s, self.gamma), np.array([-2.0, 0.0, 1.0, 0.0])
        Phi = Phi - np.outer(F, grad @ Phi) / (grad @ F)
        post = transition(s)
        J = (transition_jacobian(s) @ Phi)[[0, 1]]
        return post[[0, 1]], J, ""
