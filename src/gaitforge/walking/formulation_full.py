"""Full-coordinate transcription of one walking step (Hardt et al., sec. 3–5).

State ``x = (q, v)`` with ``q = (phi, x, y, h1, k1, h2, k2)`` (14 states) in both phases;
leg 1 is the stance leg (foot at the origin), leg 2 swings from ``(-p1, 0)`` to ``(p1, 0)``.
The dynamics are eq. (1), ``M q'' + h = S u + J_c^T f_c``, with the contact forces eliminated
by the contact algorithm (appendix 1, eq. 9). The contact is imposed at acceleration level with
Baumgarte stabilisation, ``J q'' + J' v = -2 a J v - a^2 (c(q) - c_ref)``: position and velocity
level then hold as an attracting invariant, so nothing constrains them a second time (a second
imposition is redundant with periodicity and makes the constraint Jacobian rank deficient, or
alternates node to node, docs/walking.md). Only the heel-strike position of the swing foot is imposed.
The drift that remains (a discretisation error) is measured and reported as a violation.

The hip-reach box of section 3.5 needs no polar coordinates here: the distance hip -> foot of a
two-link leg depends on the knee angle alone (law of cosines, eq. 14), so ``r <= r_max`` is the
box ``k <= k(r_max)`` on the stance knee.

Controls per phase: ``(u_h1, u_k1, u_h2, u_k2)`` plus, with ankles, the stance ankle torque in
single support and both in double support (pure moments on the shanks). Parameters
``p = (p1, p2)``: step length and liftoff impulse. Static parameters ``s = (v, J_scale)``:
average speed (m/s) and the objective scale.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..memo import Memo, built
from .collocate import Boundary, PhaseSpec
from .events import heel_strike, liftoff_jump, relabel

NQ = 7
SHANKS = ("shank1", "shank2")
ACC_BOUND = 5000.0
"""Box on the joint accelerations (rad/s^2, m/s^2) of the implicit formulation."""
FORCE_BOUND = 50000.0
"""Box on the contact forces (N) of the implicit formulation."""
BAUMGARTE = 20.0
"""Baumgarte rate (1/s): fast against the 0.2 s balance time constant, slow against 1/h."""


def n_controls(ankle: bool, double: bool) -> int:
    return 4 + ((2 if double else 1) if ankle else 0)


def _contact_terms(model, contacts, n_ankle, q, v, u, with_inertia=True):
    """``M, h, tau, J, J'v, c`` of eq. (1) and (7)-(8) for symbolic ``q, v, u``: ``tau`` maps the
    hip/knee torques through S and the ankle moments onto the shanks' angles (``M``, ``h`` None
    without ``with_inertia``)."""
    M = mb.mass_matrix(model, q) if with_inertia else None
    h = mb.bias_forces(model, q, v) if with_inertia else None
    tau = ca.mtimes(ca.DM(model.actuation), u[:4])
    for i in range(n_ankle):
        tau = tau + mb.body_angle_jacobian(model, q, SHANKS[i]).T * u[4 + i]
    J = mb.contact_jacobian(model, q, list(contacts))
    Jdv = mb.contact_bias(model, q, v, list(contacts))
    pts = mb.contact_points(model, q)
    c = ca.vertcat(*[ca.vertcat(pts[model.contact_names.index(n), 0], pts[model.contact_names.index(n), 1])
                     for n in contacts])
    return M, h, tau, J, Jdv, c


def contact_dynamics(model, contacts: tuple[str, ...], n_ankle: int, alpha: float = BAUMGARTE,
                     memo: Memo | None = None):
    """``casadi.Function (q, v, u, cref) -> (qdd, f_c)``: eq. (1) + (9) with Baumgarte terms.

    ``u`` = 4 hip/knee torques then ``n_ankle`` ankle moments on shank 1 (and 2); ``cref`` the
    nominal contact positions (2 per contact). With ``memo`` (owned by the caller, e.g. a
    :class:`~.gait.SolverCache`) a Function already built for the same arguments is re-used.
    """
    contacts = tuple(contacts)
    return built(memo, ("contact_dynamics", model, contacts, n_ankle, alpha),
                 lambda: _contact_dynamics(model, contacts, n_ankle, alpha))


def _contact_dynamics(model, contacts, n_ankle, alpha):
    q = ca.SX.sym("q", NQ)
    v = ca.SX.sym("v", NQ)
    u = ca.SX.sym("u", 4 + n_ankle)
    cref = ca.SX.sym("cref", 2 * len(contacts))
    M, h, tau, J, Jdv, c = _contact_terms(model, contacts, n_ankle, q, v, u)
    rhs_c = -Jdv - 2 * alpha * ca.mtimes(J, v) - alpha**2 * (c - cref)
    # Schur complement of [[M, -J^T], [J, 0]]: contact forces from the operational-space inertia
    MiB = ca.solve(M, ca.horzcat(tau - h, J.T))
    a_free, MiJt = MiB[:, 0], MiB[:, 1:]
    f = ca.solve(ca.mtimes(J, MiJt), rhs_c - ca.mtimes(J, a_free))
    qdd = a_free + ca.mtimes(MiJt, f)
    return ca.Function("contact_dynamics", [q, v, u, cref], [qdd, f], ["q", "v", "u", "cref"], ["qdd", "f"])


def _cref(p, double: bool):
    return ca.vertcat(0, 0, p[0], 0) if double else ca.vertcat(0, 0)


def _dyn(model, ankle: bool, double: bool, memo: Memo | None = None):
    contacts = ("foot1", "foot2") if double else ("foot1",)
    F = contact_dynamics(model, contacts, n_controls(ankle, double) - 4, memo=memo)

    def f(x, u, p, s):
        qdd, _ = F(x[:NQ], x[NQ:], u, _cref(p, double))
        return ca.vertcat(x[NQ:], qdd)

    def forces(x, u, p, s):
        return F(x[:NQ], x[NQ:], u, _cref(p, double))[1]

    return f, forces


def contact_residual(model, contacts: tuple[str, ...], n_ankle: int, alpha: float = BAUMGARTE,
                     memo: Memo | None = None):
    """``casadi.Function (q, v, u, qdd, f, cref) -> r``: eq. (1) and the stabilised eq. (8) as
    residuals, for implicit collocation (accelerations and forces are decision variables).

    Rows: ``(M qdd + h - S u - J^T f) / 100`` and ``(J qdd + J'v + 2 a J v + a^2 (c - cref)) / 10``.
    ``memo`` as in :func:`contact_dynamics`.
    """
    contacts = tuple(contacts)
    return built(memo, ("contact_residual", model, contacts, n_ankle, alpha),
                 lambda: _contact_residual(model, contacts, n_ankle, alpha))


def _contact_residual(model, contacts, n_ankle, alpha):
    q, v = ca.SX.sym("q", NQ), ca.SX.sym("v", NQ)
    u = ca.SX.sym("u", 4 + n_ankle)
    qdd = ca.SX.sym("qdd", NQ)
    f = ca.SX.sym("f", 2 * len(contacts))
    cref = ca.SX.sym("cref", 2 * len(contacts))
    _, _, tau, J, Jdv, c = _contact_terms(model, contacts, n_ankle, q, v, u, with_inertia=False)
    # M qdd + h by the recursive Newton-Euler algorithm (Featherstone (2008), ch. 5): the same
    # value with fewer operations than the mass matrix times qdd, and so smaller derivatives
    r1 = (mb.rnea(model, q, v, qdd) - tau - ca.mtimes(J.T, f)) / 100.0
    r2 = (ca.mtimes(J, qdd) + Jdv + 2 * alpha * ca.mtimes(J, v) + alpha**2 * (c - cref)) / 10.0
    return ca.Function("contact_residual", [q, v, u, qdd, f, cref], [ca.vertcat(r1, r2)])


def _implicit(model, ankle: bool, double: bool, memo: Memo | None = None):
    contacts = ("foot1", "foot2") if double else ("foot1",)
    R = contact_residual(model, contacts, n_controls(ankle, double) - 4, memo=memo)

    def f(x, u, p, s, z):
        return ca.vertcat(x[NQ:], z[:NQ])

    def residual(x, u, z, p, s):
        return R(x[:NQ], x[NQ:], u, z[:NQ], z[NQ:], _cref(p, double))

    return f, residual


def clearance_profile(height: float, n_interior: int) -> np.ndarray:
    """Lower bounds of the swing foot's height at the ``n_interior`` interior knots of single
    support: ``height * 4 tau (1 - tau)`` at the knot's share ``tau = k / (n_interior + 1)`` of
    the phase (knots are uniform in time). The parabola is zero where the foot leaves and meets
    the ground, so it asks nothing of liftoff and heel strike, and it is ``height`` at mid-swing,
    where a foot that only has to stay above the ground passes closest to it. ``height = 0``
    gives exactly zeros, the bound of section 3.7 of Hardt et al.
    """
    if not height:
        return np.zeros(n_interior)
    tau = np.arange(1, n_interior + 1) / (n_interior + 1)
    return height * 4.0 * tau * (1.0 - tau)


def cone_rows(mu, n):
    """How many rows :func:`_friction` returns for ``n`` contacts."""
    return n if mu is None else 2 * n


def _friction(fc, mu, n):
    """Contact-force rows that must be ``>= 0``, for ``n`` contacts with forces ``fc = (f_t, f_n, ...)``.

    With a friction coefficient ``mu``: ``mu f_n - |f_t| >= 0`` as two smooth rows per contact
    (they imply ``f_n >= 0``). With ``mu = None`` (no friction cone, the problem of Hardt et al.,
    who "do not expressly consider friction"): only the unilateral ``f_n >= 0`` per contact, since
    a point foot on the ground can push but not pull.
    """
    rows = []
    for i in range(n):
        ft, fn = fc[2 * i], fc[2 * i + 1]
        rows += [fn] if mu is None else [mu * fn - ft, mu * fn + ft]
    return ca.vertcat(*rows)


class FullFormulation:
    """Phase specifications and junction constraints of the full-coordinate step.

    Parameters
    ----------
    model : gaitforge.multibody Model (the five-link biped)
    problem : GaitProblem
    nodes : (int, int)
        Intervals in single and double support.
    implicit : bool
        Accelerations and contact forces as decision variables (residual dynamics).
    memo : gaitforge.memo.Memo, optional
        Where the contact-dynamics Functions built for this formulation are kept for the next
        one (a search's :class:`~.gait.SolverCache` passes its own).
    """

    name = "full"

    def __init__(self, model, problem, nodes, implicit=True, memo: Memo | None = None):
        self.implicit = implicit
        self.memo = memo
        self.model = model
        self.problem = problem
        self.nodes = tuple(nodes)
        self.nx = (2 * NQ, 2 * NQ)
        self.nu = (n_controls(problem.ankle, False), n_controls(problem.ankle, True))
        self._explicit_dynamics: dict[bool, tuple] = {}

    def _explicit(self, double: bool) -> tuple:
        """``(f, forces)`` of a phase's explicit contact dynamics (eq. (1) + (9)), built on first
        use: the implicit transcription needs them only to re-simulate and to report forces, and
        a new speed's NLPs are built before either (docs/walking.md, "Performance")."""
        if double not in self._explicit_dynamics:
            self._explicit_dynamics[double] = _dyn(self.model, self.problem.ankle, double, self.memo)
        return self._explicit_dynamics[double]

    # ------------------------------------------------------------------ phases
    def _state_bounds(self, double: bool):
        b = self.problem.bounds
        k_reach = b.knee_for_r_max
        k_low = max(b.knee_min, -np.arccos(np.clip((b.r_min**2 - 0.5) / 0.5, -1, 1)))
        lo = [b.torso_min, -1.5, 0.3, b.hip_min, k_low, b.hip_min, b.knee_min]
        hi = [b.torso_max, 1.5, 1.1, b.hip_max, min(b.knee_max, k_reach), b.hip_max, b.knee_max]
        if double:
            lo[6], hi[6] = k_low, min(b.knee_max, k_reach)
        vmax = 15.0
        return lo + [-vmax] * NQ, hi + [vmax] * NQ

    def _control_bounds(self, double: bool):
        b = self.problem.bounds
        ub = [b.hip_torque, b.knee_torque, b.hip_torque, b.knee_torque]
        ub += [b.ankle] * (n_controls(self.problem.ankle, double) - 4)
        return [-x for x in ub], ub

    def phase_specs(self):
        frac = self.problem.bounds.single_support_fraction
        mu = self.problem.bounds.friction
        specs = []
        for i, double in enumerate((False, True)):
            xl, xu = self._state_bounds(double)
            ul, uu = self._control_bounds(double)
            nc = 2 if double else 1
            share = (1 - frac) if double else frac
            extra = {}
            if self.implicit:
                fi, res = _implicit(self.model, self.problem.ankle, double, self.memo)
                nzc = 2 * nc
                # loose boxes on accelerations and forces, for numerical safety only: a bound of
                # 200 rad/s^2 was active at 40 m/min (swing knee right after liftoff) and cost 13 %
                extra = dict(nz=NQ + nzc, z_lb=[-ACC_BOUND] * NQ + [-FORCE_BOUND] * nzc,
                             z_ub=[ACC_BOUND] * NQ + [FORCE_BOUND] * nzc, z_scale=[10.0] * NQ + [400.0] * nzc,
                             residual=res, dynamics=fi,
                             path=lambda x, u, p, s, z, nc=nc: _friction(z[NQ:] / 400.0, mu, nc))
            specs.append(PhaseSpec(
                name="double" if double else "single", nx=2 * NQ, nu=self.nu[i], n_intervals=self.nodes[i],
                dynamics=self._explicit(double)[0],
                duration=lambda p, s, share=share: share * p[0] / s[0],
                x_lb=xl, x_ub=xu, u_lb=ul, u_ub=uu,
                x_scale=[1, 0.3, 1, 1, 1, 1, 1] + [1.0] * NQ,
                u_scale=[50.0] * self.nu[i],
                integrand=lambda x, u, p, s: ca.sumsqr(u),
                path=lambda x, u, p, s, double=double, nc=nc: _friction(self._explicit(double)[1](x, u, p, s) / 400.0,
                                                                        mu, nc),
                path_lb=[0.0] * cone_rows(mu, nc), path_ub=[ca.inf] * cone_rows(mu, nc)) if not extra else PhaseSpec(
                name="double" if double else "single", nx=2 * NQ, nu=self.nu[i], n_intervals=self.nodes[i],
                duration=lambda p, s, share=share: share * p[0] / s[0],
                x_lb=xl, x_ub=xu, u_lb=ul, u_ub=uu,
                x_scale=[1, 0.3, 1, 1, 1, 1, 1] + [1.0] * NQ, u_scale=[50.0] * self.nu[i],
                integrand=lambda x, u, p, s: ca.sumsqr(u),
                path_lb=[0.0] * cone_rows(mu, nc), path_ub=[ca.inf] * cone_rows(mu, nc), **extra))
        return specs

    # ------------------------------------------------------------------ junctions
    def boundary(self, trajs, p, s):
        model, mu = self.model, self.problem.bounds.friction
        single, double = trajs
        out = []
        bounds = self.problem.bounds
        # swing foot above ground at interior knots of single support (section 3.7)
        heights = [mb.contact_points(model, x[:NQ])[1, 1] for x in single.x[1:-1]]
        if heights:
            out.append(Boundary(ca.vertcat(*heights), clearance_profile(bounds.swing_clearance_min, len(heights)),
                                np.full(len(heights), np.inf), "swing foot above ground"))
        # heel strike at step length p1 (section 3.6), approaching the ground
        xe = single.x[-1]
        foot2 = mb.contact_points(model, xe[:NQ])[1, :]
        out.append(Boundary(ca.vertcat(foot2[0] - p[0], foot2[1]), np.zeros(2), np.zeros(2), "heel strike at p1"))
        vel2 = mb.contact_velocities(model, xe[:NQ], xe[NQ:], ["foot2"])
        out.append(Boundary(vel2[1], [-np.inf], [-bounds.touchdown_speed_min if bounds.touchdown_speed_min else 0.0],
                            "swing foot descends at strike"))
        out += self._touchdown_bounds(single, p, s)
        v_plus, imp = heel_strike(model, xe[:NQ], xe[NQ:])
        imp = ca.reshape(imp, -1, 1) if imp.shape[1] != 1 else imp
        out.append(Boundary(_friction(imp / 10.0, mu, 2), np.zeros(cone_rows(mu, 2)), np.full(cone_rows(mu, 2), np.inf),
                            "impact impulse in cone"))
        if bounds.rear_impulse_min > 0:  # rows (f_t, f_n) of foot1 (the rear foot), then foot2
            out.append(Boundary(imp[1], [bounds.rear_impulse_min], [np.inf], "rear foot's heel-strike impulse"))
        xs = double.x[0]
        out.append(Boundary(ca.vertcat(xs[:NQ] - xe[:NQ], xs[NQ:] - v_plus), np.zeros(2 * NQ), np.zeros(2 * NQ),
                            "continuity through heel strike"))
        # periodicity with relabelled legs, through the liftoff impulse (section 3.6)
        # The Baumgarte-stabilised contact leaves an O(h^4) contact velocity at the end of double
        # support. Without p2 the liftoff conditions below (stance impulse in the cone, rear foot
        # leaving the ground) are then conditions on the *sign of that discretisation error*
        # (identically zero in exact contact, as in the reduced formulation); with multipliers
        # of order 1e3 they forced a different, 5-10 % dearer gait above 35 m/min. Projecting
        # the end velocity onto the double-support contact manifold (an inelastic projection
        # with both feet held, which changes nothing for an exact contact) makes them conditions
        # on the impulse p2 alone, the same as in the reduced formulation.
        xd = double.x[-1]
        vd, _ = mb.impact_map(model, xd[:NQ], xd[NQ:], ["foot1", "foot2"])
        qr, vr = relabel(xd[:NQ], vd, p[0])
        v0, imp0 = liftoff_jump(model, qr, vr, p[1])
        imp0 = ca.reshape(imp0, -1, 1)
        x0 = single.x[0]
        out.append(Boundary(ca.vertcat(x0[:NQ] - qr, x0[NQ:] - v0), np.zeros(2 * NQ), np.zeros(2 * NQ),
                            "periodicity through liftoff"))
        n_cone = cone_rows(mu, 1)
        out.append(Boundary(_friction(imp0 / 10.0, mu, 1), np.zeros(n_cone), np.full(n_cone, np.inf),
                            "liftoff stance impulse in cone"))
        vel_rear = mb.contact_velocities(model, qr, v0, ["foot2"])
        out.append(Boundary(vel_rear[1], [0.0], [np.inf], "rear foot leaves the ground"))
        return out

    def _touchdown_bounds(self, single, p, s):
        """The optional bounds at the last knot of single support (off by default: no rows)."""
        b, xe, out = self.problem.bounds, single.x[-1], []
        if b.swing_knee_speed_max is not None:
            k = b.swing_knee_speed_max
            out.append(Boundary(xe[NQ + 6], [-k], [k], "swing knee speed at strike"))
        if b.touchdown_friction_margin > 0:
            if self.implicit:
                fc = single.z[-1][NQ:] / 400.0
            else:
                fc = self._explicit(False)[1](xe, single.u[-1], p, s) / 400.0
            out.append(Boundary(_friction(fc, (1 - b.touchdown_friction_margin) * b.friction, 1), np.zeros(2),
                                np.full(2, np.inf), "stance friction margin at strike"))
        return out

    # ------------------------------------------------------------------ conversions
    def to_full(self, xs, us, p=None):
        """Per-phase ``(q, v, u6)`` arrays: u6 = (h1, k1, h2, k2, ankle1, ankle2)."""
        out = []
        for x, u in zip(xs, us):
            u6 = np.zeros((u.shape[0], 6))
            u6[:, : u.shape[1]] = u
            out.append((x[:, :NQ], x[:, NQ:], u6))
        return out

    def from_full(self, phases, p):
        """Decision-variable guesses ``(xs, us, zs)`` from full-coordinate knots; with implicit
        dynamics the accelerations and forces come from the explicit contact dynamics."""
        xs, us, zs = [], [], []
        for i, (q, v, u6) in enumerate(phases):
            x = np.hstack([q, v])
            u = np.asarray(u6)[:, : self.nu[i]]
            xs.append(x)
            us.append(u)
            if self.implicit:
                F = contact_dynamics(self.model, ("foot1", "foot2") if i else ("foot1",), self.nu[i] - 4,
                                     memo=self.memo)
                cref = [0, 0, p[0], 0] if i else [0, 0]
                z = []
                for xk, uk in zip(x, u):
                    qdd, f = F(xk[:NQ], xk[NQ:], uk, cref)
                    z.append(np.concatenate([np.asarray(qdd).ravel(), np.asarray(f).ravel()]))
                zs.append(np.clip(np.array(z), -40000, 40000))
        return xs, us, (zs if self.implicit else None)

    def rhs_functions(self):
        """CasADi Functions ``(x (14,), u (nu,), theta = [p; s] (4,)) -> x'`` of both phases'
        explicit contact dynamics (eq. (1) + (9)), for re-integration: built once per
        formulation, they serve every solution of its transcription."""
        out = []
        for i, f in enumerate(self._explicit(double)[0] for double in (False, True)):
            x, u, th = ca.SX.sym("x", 2 * NQ), ca.SX.sym("u", self.nu[i]), ca.SX.sym("theta", 4)
            out.append(ca.Function("f", [x, u, th], [f(x, u, th[:2], th[2:])]))
        return out

    def numeric_rhs(self, p, s):
        """NumPy right-hand sides ``f(x, u)`` of both phases (for re-integration)."""
        out = []
        for i, f in enumerate(self._explicit(double)[0] for double in (False, True)):
            xs_ = ca.SX.sym("x", 2 * NQ)
            us_ = ca.SX.sym("u", self.nu[i])
            F = ca.Function("f", [xs_, us_], [f(xs_, us_, ca.DM(p), ca.DM(s))])
            fn = lambda x, u, F=F: np.asarray(F(x, u)).reshape(-1)  # noqa: E731
            fn.casadi = F  # lets verify.reintegrate_intervals use a CasADi integrator
            out.append(fn)
        return out

    def contact_forces(self, xs, us, p, s, zs=None):
        """Contact forces at the knots of each phase, shape (N+1, 2 * n_contacts)."""
        if self.implicit and zs is not None:
            return [np.asarray(z)[:, NQ:] for z in zs]
        out = []
        for i, forces in enumerate(self._explicit(double)[1] for double in (False, True)):
            xsym, usym = ca.SX.sym("x", 2 * NQ), ca.SX.sym("u", self.nu[i])
            F = ca.Function("fc", [xsym, usym], [forces(xsym, usym, ca.DM(p), ca.DM(s))])
            out.append(np.array([np.asarray(F(x, u)).reshape(-1) for x, u in zip(xs[i], us[i])]))
        return out
