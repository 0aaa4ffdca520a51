"""Full-coordinate walking problem for any planar biped and any contact sequence.

The transcription generalises the five-link step of Hardt et al., "Obtaining Minimum Energy
Biped Walking Gaits with Symbolic Models and Numerical Optimal Control" (sections 3.4-3.7, 4,
5) from its two fixed phases to the phases of a :class:`~gaitforge.contact_sequence.ContactSequence`:

* phase ``i`` holds the contact points ``C_i`` at ground points ``(X_ic, 0)``; its dynamics are
  eq. (1), ``M q'' + h = S u + J^T f``, with the contact imposed at acceleration level with
  Baumgarte stabilisation (implicit collocation: ``q''`` and ``f`` are algebraic variables);
* at the end of phase ``i`` the points that touch down strike inelastically (appendix 1,
  eq. 11, all points of ``C_{i+1}`` held afterwards); points released leave with optional
  impulse ``p2`` along the leg (section 3.4), their normal velocity non-negative;
* a symmetric gait closes with the leg swap (:func:`gaitforge.walking.biped.swap_map`) and
  the shift by the step length ``p1`` (section 3.6); a full-stride gait closes on itself,
  shifted by the stride.

The ground may slope by ``slope`` rad (uphill positive): the problem is written in the slope's
frame, where gravity has components ``g (-sin a, -cos a)``.

Parameters ``p = (p1, p2, free phase shares..., ground points X_ic...)``; the first held point
of phase 0 is fixed at the origin. Objectives (eq. 4-5 and two alternatives):

* ``"energy"``: ``(int u^T u dt + w p2^2) / p1``, the paper's;
* ``"cot"``: mechanical cost of transport ``int sum_j max(0, u_j w_j) dt / (m g p1)`` with
  ``max(0, x)`` smoothed as ``(x + sqrt(x^2 + eps^2)) / 2`` (positive work only; negative work
  is not recovered). The smoothing error per joint is below ``eps / 2`` W.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import InitVar, dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .. import multibody as mb
from ..contact_sequence import ContactSequence
from ..errors import InputError
from ..memo import Memo, built
from ..multibody.model import Model
from .biped import JointLimits, check_swap, require_walkable, swap_map
from .collocate import Boundary, PhaseSpec
from .formulation_full import clearance_profile

OBJECTIVES = ("energy", "cot", "torque-rate")
BAUMGARTE = 20.0
"""Baumgarte rate (1/s), as in the five-link formulation."""
ACC_BOUND, FORCE_BOUND = 5000.0, 50000.0
F_SCALE = 400.0


@dataclass(frozen=True)
class GeneralProblem:
    """One gait of any biped: model, contact sequence, speed and bounds.

    Attributes
    ----------
    model : gaitforge.multibody Model (floating root, actuated joints, two feet)
    sequence : ContactSequence
    speed : float
        Average speed along the ground, m/min.
    step_length : float or None
        Fixed step length p1 (m) or ``None`` (optimised in [step_length_min, step_length_max]).
    liftoff : bool
        Allow the release impulse p2 where a phase says ``impulse=True``.
    foot_torque : bool
        A pure moment on the body of every held point foot (the ankle torque of Hardt et al.,
        section 3.1), bounded by ``ankle_torque``.
    slope : float
        Ground slope (rad), uphill positive.
    objective : {"energy", "cot", "torque-rate"}
        ``energy``: Hardt et al.'s eq. (4)-(5); ``cot``: the mechanical cost of transport;
        ``torque-rate``: ``int udot^T udot dt`` per metre (:func:`torque_rate_integral`).
    cot_epsilon : float
        Smoothing of ``max(0, x)`` in the cost of transport (W).
    nodes : tuple of int
        Intervals per phase.
    limits : JointLimits
        Per-coordinate ranges and torque bounds.
    r_min, r_max : float or None
        Bounds on the distance root origin -> held contact point (the reach box of
        section 3.5); ``None`` for none.
    """

    model: Model
    sequence: ContactSequence
    speed: float = 12.0
    step_length: float | None = None
    liftoff: bool = True
    foot_torque: bool = False
    slope: float = 0.0
    objective: str = "energy"
    cot_epsilon: float = 0.02
    nodes: tuple = ()
    limits: JointLimits = field(default_factory=JointLimits)
    ankle_torque: float = 100.0
    friction: float = 0.8
    impulse_max: float = 40.0
    impulse_weight: float = 1.0
    r_min: float | None = None
    r_max: float | None = None
    theta_max: float | None = None
    """Largest polar angle of the root about a held point, from vertical (section 3.5)."""
    step_time_min: float = 0.15
    step_time_max: float = 4.0
    step_length_min: float = 0.02
    step_length_max: float = 1.2
    velocity_max: float = 15.0
    ground_clearance: bool = True
    """Keep points that are not held above the ground at interior knots. The compass gait's
    straight swing leg must scuff the ground at mid-stance; passive-walking models ignore
    that (Garcia et al. 1998), and so does ``ground_clearance=False``."""
    touchdown_speed_min: float = field(default=0.0, metadata={"key_omit_default": True})
    """Optional (0: off): every touching-down point's downward speed just before its impact is at
    least this (m/s); ``WalkingBounds.touchdown_speed_min`` of the five-link problem."""
    swing_clearance_min: float = field(default=0.0, metadata={"key_omit_default": True})
    """Optional (0: off): every free point's height at a phase's interior knots is at least
    ``value * 4 tau (1 - tau)`` (m), ``tau`` the knot's share of the phase; with the paper's
    sequence, the five-link's ``WalkingBounds.swing_clearance_min``. Off, neither changes the NLP
    nor the stored-start keys (``gaitforge.cache`` leaves the field out at its default)."""
    mirror: tuple = ()
    """Declared leg-swap pairing ``((a, b), ...)`` of coordinates (:func:`.biped.declared_pairing`);
    empty: the swap inferred from body poses (:func:`.biped.swap_map`)."""
    model_checked: InitVar[bool] = False
    """The model, sequence, limits and mirror are those of a problem already checked (set by
    :meth:`with_` when it changes none of them: a search derives many problems per speed)."""

    def __post_init__(self, model_checked: bool = False):
        if not model_checked:
            require_walkable(self.model, self.limits)
            for c in {c for ph in self.sequence.phases for c in ph.contacts}:
                self.model.contact(c)
            if self.sequence.symmetric:
                check_swap(self.model, self.sequence, mirror=self.mirror)
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise InputError(f"speed must be a positive number of m/min, got {self.speed}")
        if self.objective not in OBJECTIVES:
            raise InputError(f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if not abs(self.slope) < 0.5:
            raise InputError(f"slope must be below 0.5 rad in magnitude, got {self.slope}")
        if self.nodes and (len(self.nodes) != len(self.sequence.phases) or min(self.nodes) < 1):
            raise InputError(f"nodes must give {len(self.sequence.phases)} positive interval counts, got {self.nodes}")
        for name, top in (("touchdown_speed_min", 2.0), ("swing_clearance_min", 0.2)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v < top):
                raise InputError(f"{name} must lie in [0, {top}), got {v}")
        fixed = [ph.duration for ph in self.sequence.phases if not isinstance(ph.duration, tuple)]
        if len(fixed) == len(self.sequence.phases) and abs(sum(fixed) - 1) > 1e-9:
            raise InputError(f"the fixed phase shares of {self.sequence.name!r} add up to {sum(fixed)}, not 1")
        if self.step_length is not None:
            T = self.step_length / self.speed_si
            if not (self.step_length_min <= self.step_length <= self.step_length_max):
                raise InputError(
                    f"step_length {self.step_length} m outside [{self.step_length_min}, {self.step_length_max}] m"
                )
            if not (self.step_time_min <= T <= self.step_time_max):
                raise InputError(
                    f"speed {self.speed} m/min with step {self.step_length} m needs step "
                    f"time {T:.3g} s, outside [{self.step_time_min}, {self.step_time_max}] s"
                )

    @property
    def speed_si(self) -> float:
        return self.speed / 60.0

    @property
    def phase_nodes(self) -> tuple[int, ...]:
        if self.nodes:
            return tuple(self.nodes)
        # a free share may grow to its upper bound: the mesh is sized for that
        return tuple(
            max(3, round(14 * ph.duration[1]))
            if isinstance(ph.duration, tuple)
            else max(4, round(12 * float(ph.duration)))
            for ph in self.sequence.phases
        )

    def with_(self, **changes) -> "GeneralProblem":
        """A copy with ``changes``, checked again (the model's checks only when it changes the
        model, sequence, limits or mirror)."""
        same_model = not {"model", "sequence", "limits", "mirror"} & set(changes)
        return dataclasses.replace(self, model_checked=same_model, **changes)


# ---------------------------------------------------------------------------------- dynamics
def _tilted(model, slope):
    """The model with gravity ``g cos(a)`` along -y: the normal part of gravity on the slope."""
    return dataclasses.replace(model, gravity=model.gravity * math.cos(slope))


def _slope_force(model, q, slope):
    """Generalised force of gravity's component along the slope, ``m g sin(a) d(com_x)/dq``."""
    com_x = mb.centre_of_mass(model, q)[0]
    return model.total_mass * model.gravity * math.sin(slope) * ca.jacobian(com_x, q).T


def _slope_bias(model, q, v, slope):
    """Bias forces in the slope frame: gravity g cos(a) along -y plus m g sin(a) along -x."""
    h = mb.bias_forces(_tilted(model, slope), q, v)
    return h + _slope_force(model, q, slope) if slope else h


def _inverse_dynamics(model, q, v, qdd, slope):
    """``M(q) qdd + h(q, v)`` in the slope frame by the recursive Newton-Euler algorithm
    (Featherstone (2008), ch. 5): the same value as the mass matrix times ``qdd`` plus
    :func:`_slope_bias`, with fewer operations and so smaller derivatives."""
    tau = mb.rnea(_tilted(model, slope), q, v, qdd)
    return tau + _slope_force(model, q, slope) if slope else tau


def _generalised_torque(model, contacts, foot_torque, q, u):
    tau = ca.mtimes(ca.DM(model.actuation), u[: model.nu])
    if foot_torque:
        for k, c in enumerate(contacts):
            tau = tau + mb.body_angle_jacobian(model, q, model.contact(c).body).T * u[model.nu + k]
    return tau


def contact_residual(model, contacts: tuple[str, ...], foot_torque: bool, slope: float, alpha: float = BAUMGARTE,
                     memo: Memo | None = None):
    """``casadi.Function (q, v, u, qdd, f, cref) -> r``: eq. (1) of Hardt et al. and the
    Baumgarte-stabilised contact constraint as residuals (rows scaled by 1/100 and 1/10).

    ``M qdd + h`` is the recursive Newton-Euler algorithm's (:func:`_inverse_dynamics`), as in
    the five-link formulation. Built once per ``memo`` (or afresh without one)."""
    key = ("contact_residual", model, tuple(contacts), bool(foot_torque), float(slope), float(alpha))
    return built(memo, key, lambda: _contact_residual(model, tuple(contacts), foot_torque, slope, alpha))


def _contact_residual(model, contacts, foot_torque, slope, alpha):
    n = model.nq
    nu = model.nu + (len(contacts) if foot_torque else 0)
    rows = list(held_rows(model, contacts))
    q, v, u, qdd = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("u", nu), ca.SX.sym("qdd", n)
    f, cref_all = ca.SX.sym("f", len(rows)), ca.SX.sym("cref", 2 * len(contacts))
    tau = _generalised_torque(model, contacts, foot_torque, q, u)
    J, Jdv, c = _held_terms(model, contacts, rows, q, v)
    cref = cref_all[rows]
    r1 = (_inverse_dynamics(model, q, v, qdd, slope) - tau - ca.mtimes(J.T, f)) / 100.0
    r2 = (ca.mtimes(J, qdd) + Jdv + 2 * alpha * ca.mtimes(J, v) + alpha**2 * (c - cref)) / 10.0
    return ca.Function("contact_residual", [q, v, u, qdd, f, cref_all], [ca.vertcat(r1, r2)])


def contact_dynamics(model, contacts: tuple[str, ...], foot_torque: bool, slope: float, alpha: float = BAUMGARTE,
                     memo: Memo | None = None):
    """``casadi.Function (q, v, u, cref) -> (qdd, f)``: the residual of :func:`contact_residual`
    solved explicitly (for guesses and re-simulation). Built once per ``memo``."""
    key = ("contact_dynamics", model, tuple(contacts), bool(foot_torque), float(slope), float(alpha))
    return built(memo, key, lambda: _contact_dynamics(model, tuple(contacts), foot_torque, slope, alpha))


def _contact_dynamics(model, contacts, foot_torque, slope, alpha):
    n = model.nq
    nu = model.nu + (len(contacts) if foot_torque else 0)
    rows = list(held_rows(model, contacts))
    q, v, u = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("u", nu)
    cref_all = ca.SX.sym("cref", 2 * len(contacts))
    cref = cref_all[rows]
    M = mb.mass_matrix(model, q)
    h = _slope_bias(model, q, v, slope)
    tau = _generalised_torque(model, contacts, foot_torque, q, u)
    J, Jdv, c = _held_terms(model, contacts, rows, q, v)
    rhs_c = -Jdv - 2 * alpha * ca.mtimes(J, v) - alpha**2 * (c - cref)
    MiB = ca.solve(M, ca.horzcat(tau - h, J.T))
    a_free, MiJt = MiB[:, 0], MiB[:, 1:]
    fc = ca.solve(ca.mtimes(J, MiJt), rhs_c - ca.mtimes(J, a_free))
    return ca.Function("contact_dynamics", [q, v, u, cref_all], [a_free + ca.mtimes(MiJt, fc), fc])


def held_rows(model, contacts) -> tuple[int, ...]:
    """Rows (2 per point: x, y) of the held points that are independent constraints: the
    first point on a body is held in x and y, further points on the same body (a flat foot's
    toe after its heel) only in y; holding both in x too would repeat a constraint (a rigid
    foot has three degrees of freedom, not four) and make the contact Jacobian rank deficient."""
    rows, seen = [], set()
    for k, c in enumerate(contacts):
        body = model.contact(c).body
        rows += [2 * k, 2 * k + 1] if body not in seen else [2 * k + 1]
        seen.add(body)
    return tuple(rows)


def _held_terms(model, contacts, rows, q, v):
    J = mb.contact_jacobian(model, q, list(contacts))[rows, :]
    Jdv = mb.contact_bias(model, q, v, list(contacts))[rows]
    c = ca.reshape(mb.contact_points(model, q)[[model.contact_names.index(x) for x in contacts], :].T, -1, 1)
    return J, Jdv, c[rows]


def held_impact(model, q, v, contacts):
    """Inelastic impact with the independent rows of ``contacts`` held (appendix 1, eq. 11 of
    Hardt et al.): ``v+ = v + M^-1 J^T f``, ``f = -(J M^-1 J^T)^-1 J v``; returns ``(v+, f)``,
    ``f`` the ground's impulses on :func:`held_rows`.

    With every row held (point feet) this is :func:`gaitforge.multibody.impact_map`, whose
    expression (and Hessian) is a third the size of the dense solve below; a flat foot, held
    in fewer rows, takes the dense solve."""
    rows = list(held_rows(model, contacts))
    if len(rows) == 2 * len(contacts):
        return mb.impact_map(model, q, v, list(contacts))
    J = mb.contact_jacobian(model, q, list(contacts))[rows, :]
    M = mb.mass_matrix(model, q)
    MiJt = ca.solve(M, J.T)
    lam = ca.solve(ca.mtimes(J, MiJt), ca.mtimes(J, v))
    return v - ca.mtimes(MiJt, lam), -lam


def cone_rows(model, contacts, f, mu):
    """Friction cone rows for forces (or impulses) ``f`` on :func:`held_rows`: two per fully
    held point, ``f_n >= 0`` for a point held in y only."""
    rows = held_rows(model, contacts)
    out, k = [], 0
    for j in range(len(contacts)):
        if 2 * j in rows:
            out += [mu * f[k + 1] - f[k], mu * f[k + 1] + f[k]]
            k += 2
        else:
            out.append(f[k])
            k += 1
    return ca.vertcat(*out)


def positive_part(x, eps):
    """Smooth ``max(0, x)``: ``(x + sqrt(x^2 + eps^2)) / 2``, within ``eps / 2`` of it."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


# ---------------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class ParameterLayout:
    """Where each parameter sits in ``p``: ``p1``, ``p2``, free phase shares, ground points."""

    shares: tuple  # per phase: index into p (free share) or the fixed share (float)
    anchors: tuple  # per phase: {contact: index into p}
    n: int

    @staticmethod
    def of(sequence: ContactSequence) -> "ParameterLayout":
        k = 2
        shares: list[int | float] = []
        for ph in sequence.phases:
            if isinstance(ph.duration, tuple):
                shares.append(k)
                k += 1
            else:
                shares.append(float(ph.duration))
        anchors = []
        for ph in sequence.phases:
            anchors.append({c: k + j for j, c in enumerate(ph.contacts)})
            k += len(ph.contacts)
        return ParameterLayout(tuple(shares), tuple(anchors), k)

    def share(self, i, p):
        s = self.shares[i]
        return p[s] if isinstance(s, int) else s


class GeneralFormulation:
    """Phase specifications and junction constraints of :class:`GeneralProblem`; its contact
    residuals are built once per ``memo`` (:func:`contact_residual`), afresh without one."""

    name = "general"

    def __init__(self, problem: GeneralProblem, memo: Memo | None = None):
        self.problem = problem
        self.memo = memo
        self.model = m = problem.model
        self.seq = problem.sequence
        self.layout = ParameterLayout.of(self.seq)
        self.nodes = problem.phase_nodes
        self.nq = m.nq
        self.root_x = m.q_index[0][1]
        self.nu = tuple(m.nu + (len(ph.contacts) if problem.foot_torque else 0) for ph in self.seq.phases)
        self.swap = swap_map(m, self.seq, problem.mirror) if self.seq.symmetric else None
        self.height = _standing_height(m)

    # ------------------------------------------------------------------ parameters
    def param_bounds(self):
        pr, L = self.problem, self.layout
        lo, hi, sc = np.full(L.n, -3.0), np.full(L.n, 3.0), np.full(L.n, 0.2)
        lo[0], hi[0] = pr.step_length_min, pr.step_length_max
        lo[1], hi[1], sc[1] = 0.0, pr.impulse_max, 5.0
        for i, ph in enumerate(self.seq.phases):
            s = L.shares[i]
            if isinstance(s, int):
                lo[s], hi[s] = ph.duration
        first = self.seq.phases[0].contacts[0]
        k = L.anchors[0][first]
        lo[k] = hi[k] = 0.0
        return lo, hi, sc

    def cref(self, i, p):
        return ca.vertcat(*[ca.vertcat(p[self.layout.anchors[i][c]], 0) for c in self.seq.phases[i].contacts])

    # ------------------------------------------------------------------ phases
    def _state_bounds(self):
        m, pr = self.model, self.problem
        lo, hi = [], []
        for b in m.bodies:
            for j, c in enumerate(b.joint.coordinates):
                if c in pr.limits.ranges:
                    a, z = pr.limits.ranges[c]
                elif b.joint.type == "floating":
                    a, z = ((-1.5, 1.5), (-3.0, 3.0), (0.2 * self.height, 2.0 * self.height))[j]
                else:
                    a, z = -math.pi, math.pi
                lo.append(a)
                hi.append(z)
        vmax = pr.velocity_max
        return lo + [-vmax] * self.nq, hi + [vmax] * self.nq

    def _control_bounds(self, i):
        m, pr = self.model, self.problem
        ub = [pr.limits.torque_of(c) for c in m.actuated_names]
        ub += [pr.ankle_torque] * (self.nu[i] - m.nu)
        return [-x for x in ub], ub

    def _x_scale(self):
        sc = [1.0] * (2 * self.nq)
        sc[self.root_x] = 0.3
        return sc

    def integrand(self, i):
        pr, m = self.problem, self.model
        if pr.objective == "energy":
            return lambda x, u, p, s: ca.sumsqr(u)
        if pr.objective == "torque-rate":
            return None  # a cost on knot differences, not a running cost (torque_rate_integral)
        contacts = self.seq.phases[i].contacts

        def power(x, u, p, s):
            q, v = x[: self.nq], x[self.nq :]
            total = 0
            for j, c in enumerate(m.actuated_names):
                total = total + positive_part(u[j] * v[m.coordinate_index(c)], pr.cot_epsilon)
            if pr.foot_torque:
                for k, c in enumerate(contacts):
                    w = ca.mtimes(mb.body_angle_jacobian(m, q, m.contact(c).body), v)
                    total = total + positive_part(u[m.nu + k] * w, pr.cot_epsilon)
            return total

        return power

    def _path(self, i):
        pr, m = self.problem, self.model
        contacts = self.seq.phases[i].contacts
        nc = len(contacts)
        reach = pr.r_max is not None or pr.r_min is not None
        polar = pr.theta_max is not None
        idx = [m.contact_names.index(c) for c in contacts]

        def path(x, u, p, s, z):
            rows = [cone_rows(m, contacts, z[self.nq :] / F_SCALE, pr.friction)]
            if reach:
                q = x[: self.nq]
                pts = mb.contact_points(m, q)
                base = q[m.q_index[0][1]], q[m.q_index[0][2]]
                rows += [(pts[k, 0] - base[0]) ** 2 + (pts[k, 1] - base[1]) ** 2 for k in idx]
            if polar:
                q = x[: self.nq]
                pts = mb.contact_points(m, q)
                dx = [q[m.q_index[0][1]] - pts[k, 0] for k in idx]
                dy = [q[m.q_index[0][2]] - pts[k, 1] for k in idx]
                t = math.tan(pr.theta_max)
                rows += [t * b - a for a, b in zip(dx, dy)] + [t * b + a for a, b in zip(dx, dy)]
            return ca.vertcat(*rows)

        ncone = cone_rows(m, contacts, ca.SX.sym("f", len(held_rows(m, contacts))), 1.0).numel()
        lo, hi = [0.0] * ncone, [ca.inf] * ncone
        if reach:
            lo += [(pr.r_min or 0.0) ** 2] * nc
            hi += [pr.r_max**2 if pr.r_max is not None else ca.inf] * nc
        if polar:
            lo += [0.0] * (2 * nc)
            hi += [ca.inf] * (2 * nc)
        return path, lo, hi

    def phase_specs(self):
        pr = self.problem
        xl, xu = self._state_bounds()
        specs = []
        # each phase's residual Function built on the transcription's first call, once: a
        # transcription loaded from the cache never calls it (docs/walking.md, "Performance")
        residuals: dict[int, Any] = {}

        def residual(i):
            if i not in residuals:
                residuals[i] = contact_residual(self.model, tuple(self.seq.phases[i].contacts), pr.foot_torque,
                                                pr.slope, memo=self.memo)
            return residuals[i]

        for i, ph in enumerate(self.seq.phases):
            contacts = tuple(ph.contacts)
            nzc = len(held_rows(self.model, contacts))
            ul, uu = self._control_bounds(i)
            path, plo, phi = self._path(i)
            specs.append(
                PhaseSpec(
                    name=ph.name,
                    nx=2 * self.nq,
                    nu=self.nu[i],
                    n_intervals=self.nodes[i],
                    dynamics=lambda x, u, p, s, z: ca.vertcat(x[self.nq :], z[: self.nq]),
                    duration=lambda p, s, i=i: self.layout.share(i, p) * p[0] / s[0],
                    x_lb=xl,
                    x_ub=xu,
                    u_lb=ul,
                    u_ub=uu,
                    x_scale=self._x_scale(),
                    u_scale=[50.0] * self.nu[i],
                    integrand=self.integrand(i),
                    path=path,
                    path_lb=plo,
                    path_ub=phi,
                    nz=self.nq + nzc,
                    z_lb=[-ACC_BOUND] * self.nq + [-FORCE_BOUND] * nzc,
                    z_ub=[ACC_BOUND] * self.nq + [FORCE_BOUND] * nzc,
                    z_scale=[10.0] * self.nq + [F_SCALE] * nzc,
                    residual=lambda x, u, z, p, s, i=i: residual(i)(
                        x[: self.nq], x[self.nq :], u, z[: self.nq], z[self.nq :], self.cref(i, p)
                    ),
                )
            )
        return specs

    # ------------------------------------------------------------------ junctions
    def next_anchor(self, i, c, p):
        """Ground x of contact ``c`` (current labelling) in the phase after phase ``i``."""
        if i + 1 < len(self.seq.phases):
            return p[self.layout.anchors[i + 1][c]]
        return p[self.layout.anchors[0][self.seq.swap(c) if self.seq.symmetric else c]] + p[0]

    def boundary(self, trajs, p, s):
        out = []
        n = len(self.seq.phases)
        if any(isinstance(x, int) for x in self.layout.shares):
            total = sum(self.layout.share(i, p) for i in range(n))
            out.append(Boundary(total - 1, [0.0], [0.0], "phase shares add up to one"))
        for i in range(n):
            if self.problem.ground_clearance:
                out += self._clearance(i, trajs[i])
            out += self._junction(i, trajs[i].x[-1], trajs[(i + 1) % n].x[0], p)
            if self.problem.objective == "torque-rate":
                out.append(self._torque_continuity(i, trajs[i], trajs[(i + 1) % n]))
        return out

    def _torque_continuity(self, i, now, nxt):
        """Joint torques continue across the end of phase ``i`` (a smooth-torque gait has no
        torque jumps at contact events). At the cycle's close the leg swap maps them as
        generalised forces: the swap ``q' = s(q)`` is an involution, so ``(ds/dq)^-T`` at ``q``
        is ``(ds/dq)^T`` at ``s(q)``. Foot torques (present only while a foot is held) are free."""
        m = self.model
        ue, us = now.u[-1][: m.nu], nxt.u[0][: m.nu]
        if i + 1 == len(self.seq.phases) and self.swap is not None:
            qe = now.x[-1][: self.nq]
            qn, _ = self.swap(qe, ca.DM.zeros(self.nq))
            v = ca.SX.sym("v", self.nq)
            A = ca.jacobian(self.swap(qn, v)[1], v)
            act = [m.coordinate_index(c) for c in m.actuated_names]
            Q = ca.SX.zeros(self.nq)
            for j, k in enumerate(act):
                Q[k] = ue[j]
            ue = ca.mtimes(A.T, Q)[act]
        return Boundary(us - ue, np.zeros(m.nu), np.zeros(m.nu), f"end of {self.seq.phases[i].name}: torques continue")

    def _clearance(self, i, traj):
        held = set(self.seq.phases[i].contacts)
        free = [k for k, c in enumerate(self.model.contact_names) if c not in held]
        if not free or len(traj.x) < 3:
            return []
        # traced once as a Function and called per knot: tracing the kinematics in Python at
        # every knot took most of a feet model's boundary build (docs/walking.md, "Performance")
        points = mb.casadi_function(self.model, "contact_points")
        rows = [points(x[: self.nq])[k, 1] for x in traj.x[1:-1] for k in free]
        lower = np.repeat(clearance_profile(self.problem.swing_clearance_min, len(traj.x) - 2), len(free))
        return [
            Boundary(
                ca.vertcat(*rows),
                lower,
                np.full(len(rows), np.inf),
                f"{self.seq.phases[i].name}: free points above ground",
            )
        ]

    def _touchdown(self, i, label, qe, ve, now, after, p):
        """A touchdown's rows (the new points on the ground at their anchors, descending, the
        impact inside the friction cone) and the post-impact velocity."""
        m, out = self.model, []
        for c in (x for x in after if x not in now):
            pt = mb.contact_points(m, qe)[m.contact_names.index(c), :]
            out.append(Boundary(ca.vertcat(pt[0] - self.next_anchor(i, c, p), pt[1]), np.zeros(2), np.zeros(2),
                                f"{label}: {c} touches down"))
            v_min = self.problem.touchdown_speed_min
            out.append(Boundary(mb.contact_velocities(m, qe, ve, [c])[1], [-np.inf], [-v_min if v_min else 0.0],
                                f"{label}: {c} descends"))
        vp, imp = held_impact(m, qe, ve, after)
        cone = cone_rows(m, after, imp / 10.0, self.problem.friction)
        out.append(Boundary(cone, np.zeros(cone.numel()), np.full(cone.numel(), np.inf), f"{label}: impact in cone"))
        return out, vp

    def _junction(self, i, xe, xs, p):
        m, seq, nq = self.model, self.seq, self.nq
        tr = seq.transition(i)
        held_next = seq.next_contacts(i)
        now = seq.phases[i].contacts
        after = held_next  # in the current labelling (the swap relabels after the jump)
        qe, ve = xe[:nq], xe[nq:]
        out = []
        label = f"end of {seq.phases[i].name}"
        for c in now:
            if c in after:
                out.append(
                    Boundary(
                        self.next_anchor(i, c, p) - p[self.layout.anchors[i][c]],
                        [0.0],
                        [0.0],
                        f"{label}: {c} stays put",
                    )
                )
        if tr.touchdown:
            rows, vp = self._touchdown(i, label, qe, ve, now, after, p)
            out += rows
        else:
            vp, _ = held_impact(m, qe, ve, now)
            if tr.impulse and tr.release:
                for r in tr.release:
                    vp = mb.liftoff_velocity_jump(m, qe, vp, r, p[1])
                vp, imp = held_impact(m, qe, vp, after)
                cone = cone_rows(m, after, imp / 10.0, self.problem.friction)
                out.append(
                    Boundary(
                        cone, np.zeros(cone.numel()), np.full(cone.numel(), np.inf), f"{label}: release impulse in cone"
                    )
                )
        for r in tr.release:
            out.append(Boundary(mb.contact_velocities(m, qe, vp, [r])[1], [0.0], [np.inf], f"{label}: {r} leaves"))
        qn, vn = qe, vp
        if i + 1 == len(seq.phases):
            if self.swap is not None:
                qn, vn = self.swap(qe, vp)
            qn = ca.vertcat(qn[: self.root_x], qn[self.root_x] - p[0], qn[self.root_x + 1 :])
        out.append(
            Boundary(ca.vertcat(xs[:nq] - qn, xs[nq:] - vn), np.zeros(2 * nq), np.zeros(2 * nq), f"{label}: continuity")
        )
        return out


def torque_rate_integral(us, durations):
    """``int udot^T udot dt`` over the phases, from finite differences of the knot controls.

    The controls of the transcription are linear between knots (the Hermite-Simpson midpoint
    control is the knots' mean), so ``sum_k |u_{k+1} - u_k|^2 / h`` is the exact integral of
    the squared rate of that control. Differences are taken within phases; the torque-rate
    problem makes the joint torques continuous across phase ends (``_torque_continuity``), so
    no jump escapes the count.

    Parameters
    ----------
    us : sequence over phases of sequences of N_i + 1 control vectors (CasADi or NumPy)
    durations : sequence of phase durations (s)
    """
    total = 0
    for u, T in zip(us, durations):
        n = len(u) - 1
        h = T / n
        for k in range(n):
            d = u[k + 1] - u[k]
            total = total + (ca.sumsqr(d) if isinstance(d, (ca.SX, ca.MX, ca.DM)) else float(d @ d)) / h
    return total


def _standing_height(model) -> float:
    """Height of the root origin above the lowest contact point in the zero pose (m)."""
    pts = np.asarray(mb.contact_points(model, np.zeros(model.nq)))
    root = np.asarray(mb.body_poses(model, np.zeros(model.nq)))[0]
    return float(root[2] - pts[:, 1].min())
