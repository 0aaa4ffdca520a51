"""The paper's reduced-dynamics transcription of one step (Hardt et al., 3.3, 3.5).

The states are the independent coordinates of the Reduced Dynamics Algorithm (appendix 2–3):
single support ``xi = (phi, r, theta, h2, k2)`` (10 states with rates), double support
``xi = (phi, r, theta)`` (6 states), the hip in polar coordinates ``(r, theta)`` about the
stance foot, the stance leg(s) from the inverse kinematics eq. (14)–(16)
(:mod:`gaitforge.multibody.reduced`). The leg-length constraint of section 3.5 is then the box
``r_min <= r <= r_max``, and ``|theta - pi/2| <= theta_max`` a box too; the front leg's reach in
double support stays a nonlinear constraint. The contact holds exactly (no drift).

``hip_coordinates="cartesian"`` keeps the hip as ``(x, y)`` relative to the stance foot and
imposes ``r_min^2 <= x^2 + y^2 <= r_max^2`` as a nonlinear inequality: the variant the paper
could not solve, kept to measure whether the polar box is still critical.

Phase junctions go through full coordinates (``full_state`` / ``reduced_state``) and the
shared event maps of :mod:`.events`.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..multibody import reduced as red
from .collocate import Boundary, PhaseSpec
from .events import heel_strike, liftoff_jump, relabel
from .formulation_full import SHANKS, _friction, cone_rows, n_controls

NQ = 7
SS = ("foot1",)
DS = ("foot1", "foot2")


def _anchors(p, double):
    return ca.vertcat(0, 0, p[0], 0) if double else ca.vertcat(0, 0)


def _tau(model, q, u, n_ankle):
    tau = ca.mtimes(ca.DM(model.actuation), u[:4])
    for i in range(n_ankle):
        tau = tau + mb.body_angle_jacobian(model, q, SHANKS[i]).T * u[4 + i]
    return tau


class ReducedFormulation:
    """Phase specifications and junctions of the reduced (polar-hip) step."""

    name = "reduced"

    def __init__(self, model, problem, nodes, hip_coordinates: str = "polar"):
        self.model = model
        self.problem = problem
        self.nodes = tuple(nodes)
        self.hip = hip_coordinates
        self.n = (5, 3)
        self.nu = (n_controls(problem.ankle, False), n_controls(problem.ankle, True))
        self._dyn_fns: dict[bool, ca.Function] = {}  # per phase, built on first use (owned by this formulation)

    # -------------------------------------------------------------- coordinate handling
    def _polar(self, xi, xid):
        """Engine coordinates (phi, r, theta, ...) from the decision coordinates."""
        if self.hip == "polar":
            return xi, xid
        x, y, xd, yd = xi[1], xi[2], xid[1], xid[2]
        r = ca.sqrt(x * x + y * y)
        th = ca.atan2(y, x)
        rd = (x * xd + y * yd) / r
        thd = (x * yd - y * xd) / (r * r)
        return ca.vertcat(xi[0], r, th, xi[3:]), ca.vertcat(xid[0], rd, thd, xid[3:])

    def _full(self, x, p, double):
        n = self.n[1 if double else 0]
        xi, xid = self._polar(x[:n], x[n:])
        return red.full_state(self.model, DS if double else SS, xi, xid, _anchors(p, double))

    def _from_q(self, q, v, p, double):
        xi, xid = red.reduced_state(self.model, DS if double else SS, q, v, _anchors(p, double))
        if self.hip == "polar":
            return ca.vertcat(xi, xid)
        r, th, rd, thd = xi[1], xi[2], xid[1], xid[2]
        x, y = r * ca.cos(th), r * ca.sin(th)
        xd = rd * ca.cos(th) - r * ca.sin(th) * thd
        yd = rd * ca.sin(th) + r * ca.cos(th) * thd
        return ca.vertcat(xi[0], x, y, xi[3:], xid[0], xd, yd, xid[3:])

    def _dyn_fn(self, double):
        """The phase's ``casadi.Function (x, u, p) -> (xdot, forces)``, built once per formulation."""
        if double not in self._dyn_fns:
            self._dyn_fns[double] = self._build_dyn_fn(double)
        return self._dyn_fns[double]

    def _build_dyn_fn(self, double):
        n = self.n[1 if double else 0]
        nu = self.nu[1 if double else 0]
        x = ca.SX.sym("x", 2 * n)
        u = ca.SX.sym("u", nu)
        p = ca.SX.sym("p", 2)
        xi, xid = self._polar(x[:n], x[n:])
        anc = _anchors(p, double)
        q, _ = red.full_state(self.model, DS if double else SS, xi, xid, anc)
        tau = _tau(self.model, q, u, nu - 4)
        xdd, f = red.reduced_forward_dynamics(self.model, DS if double else SS, xi, xid, tau, anc)
        if self.hip == "cartesian":
            # accelerations of the Cartesian hip from the polar ones
            r, th, rd, thd, rdd, thdd = xi[1], xi[2], xid[1], xid[2], xdd[1], xdd[2]
            c, s = ca.cos(th), ca.sin(th)
            xa = (rdd - r * thd**2) * c - (r * thdd + 2 * rd * thd) * s
            ya = (rdd - r * thd**2) * s + (r * thdd + 2 * rd * thd) * c
            xdd = ca.vertcat(xdd[0], xa, ya, xdd[3:])
        return ca.Function("reduced", [x, u, p], [ca.vertcat(x[n:], xdd), f])

    # -------------------------------------------------------------- phases
    def phase_specs(self):
        b = self.problem.bounds
        mu = b.friction
        frac = b.single_support_fraction
        specs = []
        for i, double in enumerate((False, True)):
            n, nu = self.n[i], self.nu[i]
            F = self._dyn_fn(double)
            if self.hip == "polar":
                lo = [b.torso_min, b.r_min, math.pi / 2 - b.theta_max]
                hi = [b.torso_max, b.r_max, math.pi / 2 + b.theta_max]
            else:
                lo = [b.torso_min, -b.r_max, b.r_min * 0.5]
                hi = [b.torso_max, b.r_max, b.r_max]
            if not double:
                lo += [b.hip_min, b.knee_min]
                hi += [b.hip_max, b.knee_max]
            lo += [-15.0] * n
            hi += [15.0] * n
            ub = [b.hip_torque, b.knee_torque, b.hip_torque, b.knee_torque] + [b.ankle] * (nu - 4)
            nc = 2 if double else 1

            def path(x, u, p, s, F=F, nc=nc, double=double, n=n):
                rows = [_friction(F(x, u, p)[1] / 400.0, mu, nc)]
                if self.hip == "cartesian":
                    rows.append(x[1] ** 2 + x[2] ** 2)
                if double:
                    xi, _ = self._polar(x[:n], x[n:])
                    hx, hy = xi[1] * ca.cos(xi[2]), xi[1] * ca.sin(xi[2])
                    rows.append((hx - p[0]) ** 2 + hy**2)
                return ca.vertcat(*rows)

            plb = [0.0] * cone_rows(mu, nc) + ([b.r_min**2] if self.hip == "cartesian" else []) + (
                [b.r_min**2] if double else [])
            pub = [ca.inf] * cone_rows(mu, nc) + ([b.r_max**2] if self.hip == "cartesian" else []) + (
                [b.r_max**2] if double else [])
            share = (1 - frac) if double else frac
            specs.append(PhaseSpec(
                name="double" if double else "single", nx=2 * n, nu=nu, n_intervals=self.nodes[i],
                dynamics=lambda x, u, p, s, F=F: F(x, u, p)[0],
                duration=lambda p, s, share=share: share * p[0] / s[0],
                x_lb=lo, x_ub=hi, u_lb=[-v for v in ub], u_ub=ub,
                x_scale=[1.0] * (2 * n), u_scale=[50.0] * nu,
                integrand=lambda x, u, p, s: ca.sumsqr(u), path=path, path_lb=plb, path_ub=pub))
        return specs

    # -------------------------------------------------------------- junctions
    def boundary(self, trajs, p, s):
        model, mu = self.model, self.problem.bounds.friction
        single, double = trajs
        out = []
        heights = []
        for x in single.x[1:-1]:
            q, _ = self._full(x, p, False)
            heights.append(mb.contact_points(model, q)[1, 1])
        if heights:
            out.append(Boundary(ca.vertcat(*heights), np.zeros(len(heights)), np.full(len(heights), np.inf),
                                "swing foot above ground"))
        q, v = self._full(single.x[-1], p, False)
        foot2 = mb.contact_points(model, q)[1, :]
        out.append(Boundary(ca.vertcat(foot2[0] - p[0], foot2[1]), np.zeros(2), np.zeros(2), "heel strike at p1"))
        vel2 = mb.contact_velocities(model, q, v, ["foot2"])
        out.append(Boundary(vel2[1], [-np.inf], [0.0], "swing foot descends at strike"))
        v_plus, imp = heel_strike(model, q, v)
        out.append(Boundary(_friction(imp / 10.0, mu, 2), np.zeros(cone_rows(mu, 2)), np.full(cone_rows(mu, 2), np.inf),
                            "impact impulse in cone"))
        x2 = self._from_q(q, v_plus, p, True)
        out.append(Boundary(double.x[0] - x2, np.zeros(6), np.zeros(6), "continuity through heel strike"))
        qd, vd = self._full(double.x[-1], p, True)
        qr, vr = relabel(qd, vd, p[0])
        v0, imp0 = liftoff_jump(model, qr, vr, p[1])
        n_cone = cone_rows(mu, 1)
        out.append(Boundary(_friction(imp0 / 10.0, mu, 1), np.zeros(n_cone), np.full(n_cone, np.inf),
                            "liftoff stance impulse in cone"))
        vel_rear = mb.contact_velocities(model, qr, v0, ["foot2"])
        out.append(Boundary(vel_rear[1], [0.0], [np.inf], "rear foot leaves the ground"))
        x1 = self._from_q(qr, v0, p, False)
        out.append(Boundary(single.x[0] - x1, np.zeros(10), np.zeros(10), "periodicity through liftoff"))
        # the swing leg's joint angles match the stance-leg IK of the previous phase
        return out

    # -------------------------------------------------------------- conversions
    def to_full(self, xs, us, p=None):
        if p is not None:
            self._p1 = float(p[0])
        out = []
        for i, (x, u) in enumerate(zip(xs, us)):
            double = i == 1
            n = self.n[i]
            qs, vs = [], []
            for xk in x:
                xi, xid = self._polar(ca.DM(xk[:n]), ca.DM(xk[n:]))
                q, v = red.full_state(self.model, DS if double else SS, np.array(xi).ravel(), np.array(xid).ravel(),
                                      [0, 0, self._p1, 0] if double else [0, 0])
                qs.append(q)
                vs.append(v)
            u6 = np.zeros((len(x), 6))
            u6[:, : u.shape[1]] = u
            out.append((np.array(qs), np.array(vs), u6))
        return out

    def from_full(self, phases, p):
        self._p1 = float(np.asarray(p, float).ravel()[0])
        xs, us = [], []
        for i, (q, v, u6) in enumerate(phases):
            double = i == 1
            rows = []
            for qk, vk in zip(q, v):
                x = self._from_q(ca.DM(qk), ca.DM(vk), ca.DM(p), double)
                rows.append(np.array(ca.evalf(x)).ravel())
            xs.append(np.array(rows))
            us.append(np.asarray(u6)[:, : self.nu[i]])
        return xs, us, None

    def numeric_rhs(self, p, s):
        self._p1 = float(p[0])
        out = []
        for double in (False, True):
            F = self._dyn_fn(double)
            fn = lambda x, u, F=F: np.asarray(F(x, u, p)[0]).reshape(-1)  # noqa: E731
            xs_, us_ = ca.SX.sym("x", F.size1_in(0)), ca.SX.sym("u", F.size1_in(1))
            fn.casadi = ca.Function("f", [xs_, us_], [F(xs_, us_, ca.DM(np.asarray(p, float)))[0]])
            out.append(fn)
        return out

    def contact_forces(self, xs, us, p, s, zs=None):
        self._p1 = float(p[0])
        out = []
        for i, double in enumerate((False, True)):
            F = self._dyn_fn(double)
            out.append(np.array([np.asarray(F(x, u, p)[1]).ravel() for x, u in zip(xs[i], us[i])]))
        return out
