"""A walking controller built from an optimal gait: virtual constraints on the actuated joints,
Bézier polynomials of a monotonic phase variable, the optimum's torques as feed-forward, and the
double-support motion as a tracked reference.

Method: Westervelt, Grizzle, Chevallereau, Choi & Morris, *Feedback Control of Dynamic Bipedal
Robot Locomotion* (2007): virtual constraints ``y = q_a - h_d(theta(q))`` and their input–output
linearisation (ch. 5), Bézier parametrisation of ``h_d`` in the normalised phase
``s = (theta - theta_plus) / (theta_minus - theta_plus)`` (ch. 6). Here the constraints are not
designed by optimisation as in ch. 6 but *fitted* to the minimum-energy gait of Hardt et al.
(*Obtaining Minimum Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal
Control*), so that the closed loop reproduces that gait.

Phase variable (``phase_variable``):

* ``"hip_x"`` (default): the hip's horizontal distance to the stance foot. It increases
  monotonically through the whole step of a forward gait (the optimum's forward hip velocity is
  positive at every knot), it is the same quantity in single and double support, and unlike a
  leg angle it does not depend on how far the stance knee is bent (the optimal stance knee
  flexes by up to 0.1 rad).
* ``"stance_leg_angle"``: the angle of the line stance foot -> hip from the vertical (the
  choice of Westervelt et al. for RABBIT); offered for comparison.

Double support (three degrees of freedom, four actuators: over-actuated) is handled explicitly:
the base coordinates (torso angle and hip position relative to the rear foot) track the
optimum's double-support motion in time since heel strike, with the optimum's torques as
feed-forward and the smallest correction (least squares) that imposes the PD-stabilised base
accelerations (see :mod:`.law`). Double support is where the speed of a point-foot walker can be
regulated, so this is what makes the gait's stride map contract.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..errors import InputError
from . import bezier
from .reference import GaitReference

PHASE_VARIABLES = ("hip_x", "stance_leg_angle")
REPRESENTATIONS = ("quintic", "composite", "bezier")
LINEARISATIONS = ("exact", "feedforward")

DEFAULT_SINGLE_OMEGA = 40.0
"""Closed-loop bandwidth (rad/s) of the virtual-constraint errors in single support: kp = ω²,
kd = 2ω (critically damped), eight times faster than the torso's ≈ 0.2 s fall time constant
(docs/closed_loop.md lists what lower values did)."""
DEFAULT_DOUBLE_OMEGA = 20.0
"""Bandwidth (rad/s) of the base tracking in double support (≈ 0.1 s long at 12–50 m/min). A
stiffer tracking (40) reacts to the heel strike's velocity error with forces that unload the
rear foot of the 12 m/min optimum and slip the front one; 10 and 20 walk both gaits
(docs/closed_loop.md)."""


@dataclass(frozen=True)
class Gains:
    """PD gains of the output errors: ÿ = -kp y - kd ẏ (per output, SI units)."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]

    @staticmethod
    def critically_damped(omega: float, n: int) -> "Gains":
        return Gains((omega**2,) * n, (2.0 * omega,) * n)

    def scaled(self, factor: float) -> "Gains":
        return Gains(tuple(k * factor for k in self.kp), tuple(k * factor for k in self.kd))


@dataclass(frozen=True)
class ControllerDesign:
    """Everything the closed-loop law needs; JSON round trip by :mod:`.export`.

    Arrays: ``alpha_single`` (nu, M+1) Bézier coefficients of the actuated coordinates over
    ``s``; ``ff_single`` (nu, M+1) of the optimum's torques over ``s``; ``alpha_double`` (3, M+1)
    of the base coordinates (torso angle, hip x and y relative to the rear foot) over the
    normalised double-support time; ``ff_double`` (nu, M+1) of the torques over that time.
    """

    model_name: str
    actuated: tuple[str, ...]
    phase_variable: str
    theta_plus: float
    theta_minus: float
    alpha_single: np.ndarray
    ff_single: np.ndarray
    alpha_double: np.ndarray | None
    ff_double: np.ndarray | None
    double_support_time: float
    impulse: float
    gains_single: Gains
    gains_double: Gains
    torque_limit: tuple[float, ...]
    linearisation: str = "exact"
    representation: str = "composite"
    touchdown_min_phase: float = 0.85
    """Touchdown counts only once ``s`` passed this value: the optimal swing foot of slow gaits
    grazes the floor (at most 1.3 mm high at 12 m/min), and a graze earlier in the swing is a
    scuff, ignored as in Garcia et al. (1998) and measured (``StepRecord.min_clearance``)."""
    friction: float = 0.8
    blend_phase: float = 0.0
    """Width in s of the transient correction applied at every start of single support
    (:func:`.law.transient_correction`; 0: none, the plain virtual constraints)."""
    cone_guard: float = 0.0
    """Single support: keep the stance foot inside this friction coefficient by the least-squares
    projection of :func:`.law.cone_projection` (0: the exact law alone)."""
    load_guard: float = 0.0
    """Single support: keep the stance foot's normal force at least this many newtons by the
    least-squares projection of :func:`.law.load_projection` (0: off)."""
    double_min_load: float = 0.0
    """Double support: the normal load (N) each held foot keeps in the torque distribution
    (:func:`.law.load_distribution`, used when the null-space shift cannot; 0: the shift alone)."""
    double_entry: bool = False
    """Re-plan the double-support reference from the post-impact state to the optimum's
    liftoff state relative to the front foot (:func:`.law.double_support_function`)."""
    planned: dict = field(default_factory=dict)
    """The optimum's numbers: cost_per_m, integral_u2, step_length, step_time, speed (m/min)."""

    def __post_init__(self):
        if self.phase_variable not in PHASE_VARIABLES:
            raise InputError(f"phase variable must be one of {', '.join(PHASE_VARIABLES)}, got {self.phase_variable!r}")
        if self.linearisation not in LINEARISATIONS:
            raise InputError(f"linearisation must be one of {', '.join(LINEARISATIONS)}, got {self.linearisation!r}")
        if self.representation not in REPRESENTATIONS:
            raise InputError(f"representation must be one of {', '.join(REPRESENTATIONS)}, got {self.representation!r}")
        nu = len(self.actuated)
        rows = {"bezier": nu, "composite": 1 + 2 * nu, "quintic": 1 + 3 * nu}[self.representation]
        if self.alpha_single.shape[0] != rows or self.ff_single.shape[0] != rows:
            raise InputError(f"controller: {nu} actuated coordinates but coefficients for {self.alpha_single.shape[0]}")
        if not self.theta_minus > self.theta_plus:
            raise InputError("controller: the phase variable must increase over single support")
        for g in (self.gains_single, self.gains_double):
            if min(g.kp + g.kd, default=0.0) < 0 or not np.all(np.isfinite(g.kp + g.kd)):
                raise InputError("controller: gains must be finite and non-negative")
        if len(self.torque_limit) != nu or min(self.torque_limit) <= 0:
            raise InputError(f"controller: torque_limit needs {nu} positive values")
        if not (np.isfinite(self.double_min_load) and self.double_min_load >= 0):
            raise InputError(f"controller: double_min_load must be a non-negative force, got {self.double_min_load}")

    def with_gains(self, single: Gains | None = None, double: Gains | None = None) -> "ControllerDesign":
        return replace(self, gains_single=single or self.gains_single, gains_double=double or self.gains_double)


DEFAULT_BLEND_PHASE = 0.9
"""Default width (in s) of the transient correction at the start of single support of a gait
with double support (:func:`default_blend_phase`). 0.9 rather than the 0.6 of earlier rounds:
after an early or late touchdown the next single support starts with output-rate errors of
several rad/s, and the wider blend asks for smaller accelerations to remove them
(docs/closed_loop.md, the remedy lines: with the double-support load distribution it walks the
50 m/min gait over a 2 mm step up and the 12 m/min one down a 1 mm step); on flat ground it
costs about 0.1 % at 50 m/min and 1 % on the coarse 12 m/min optimum (the same lines)."""
TRANSFER_BLEND_PHASE = 0.6
"""Default blend width without double support (the compass gait's instantaneous transfer): with
0.9 its step-down margin shrinks (docs/closed_loop.md, the compass step-down line)."""


def default_blend_phase(ref: GaitReference) -> float:
    """:data:`DEFAULT_BLEND_PHASE` for a gait with double support, :data:`TRANSFER_BLEND_PHASE`
    without."""
    return DEFAULT_BLEND_PHASE if ref.double is not None else TRANSFER_BLEND_PHASE


DEFAULT_DOUBLE_MIN_LOAD = 20.0
"""Default normal load (N, 5 % of the five-link's weight, the release load of the execution)
each foot keeps in the double-support torque distribution (:func:`.law.load_distribution`)."""


def root_indices(model) -> tuple[int, int, int]:
    """q indices of the floating base's (angle, x, y); the base frame origin is the hip."""
    if model.bodies[0].joint.type != "floating":
        raise InputError(f"model {model.name!r}: the controller needs a floating base (torso or stance leg)")
    return tuple(model.q_index[0])


def phase_value(kind: str, q, anchor, model) -> float:
    """The phase variable θ of configuration ``q`` (nq,) about the stance foot ``anchor`` (2,)."""
    _, ix, iy = root_indices(model)
    dx, dy = q[ix] - anchor[0], q[iy] - anchor[1]
    return float(dx) if kind == "hip_x" else float(np.arctan2(dx, dy))


def _samples(phase, n: int):
    t = np.linspace(phase.t[0], phase.t[-1], n)
    q = phase.cubic()(t)
    u = np.column_stack([np.interp(t, phase.t, phase.u[:, j]) for j in range(phase.u.shape[1])])
    return t, q, u


def _check_ankles(ref: GaitReference, nu: int) -> int:
    """Refuse a gait that uses torques beyond the model's ``nu`` actuators; returns ``nu``."""
    for ph in (ref.single, ref.double):
        if ph is not None and ph.u.shape[1] > nu and np.max(np.abs(ph.u[:, nu:])) > 1e-6:
            raise InputError("the gait uses ankle torques: the controller supports hip and knee actuators only")
    return nu


def default_landing_descent(ref: GaitReference) -> float:
    """0.05 m per unit s on the posture path of :func:`_landing_extension` for a gait with
    double support (the paper's sequence: a tangential landing), 0.1 on the first-order
    extension of :func:`_landing_knot` without (the compass gait's foot lands with a vertical
    speed of its own: on it the posture path, built for a tangential landing, walked shallower
    steps down than this extension in this round's probes; the generated compass step-down
    line of docs/closed_loop.md compares the default with no extension)."""
    return 0.05 if ref.double is not None else 0.1


def default_representation(ref: GaitReference) -> str:
    """``"composite"`` for a gait with double support (the five-link optima: the cubic curves
    recover pushes the quintic ones do not, docs/closed_loop.md), ``"quintic"`` without (the
    compass gait: its one hip torque of a few tenths of N·m is set by the curves' second
    derivative, which only the quintic curves take from the dynamics)."""
    return "composite" if ref.double is not None else "quintic"


def _checked_choices(ref: GaitReference, phase_variable: str, representation: str) -> str:
    """Refuse an unknown phase variable or representation; ``auto`` resolved."""
    if phase_variable not in PHASE_VARIABLES:
        raise InputError(f"phase variable must be one of {', '.join(PHASE_VARIABLES)}, got {phase_variable!r}")
    if representation == "auto":
        representation = default_representation(ref)
    if representation not in REPRESENTATIONS:
        raise InputError(f"representation must be one of auto, {', '.join(REPRESENTATIONS)}, got {representation!r}")
    return representation


def design_controller(
    ref: GaitReference,
    model,
    *,
    phase_variable: str = "hip_x",
    representation: str = "auto",
    degree: int = 20,
    degree_double: int = 7,
    single_omega: float = DEFAULT_SINGLE_OMEGA,
    double_omega: float = DEFAULT_DOUBLE_OMEGA,
    torque_limit: float | tuple = 200.0,
    linearisation: str = "exact",
    samples: int = 400,
    touchdown_min_phase: float = 0.85,
    landing_descent: float | None = None,
    landing_speed: float = 0.0,
    landing_start: float = 0.8,
    blend_phase: float | None = None,
    double_entry: bool = False,
    cone_guard: float = 0.0,
    double_prefix: bool = False,
    landing_fade: float = 0.0,
    load_guard: float = 0.0,
    double_min_load: float = DEFAULT_DOUBLE_MIN_LOAD,
) -> ControllerDesign:
    """Fit the virtual constraints and feed-forward torques to the optimum ``ref`` on ``model``.

    Parameters
    ----------
    ref : GaitReference
    model : multibody Model (floating base; actuated coordinates from ``model.actuated_names``)
    phase_variable : {"hip_x", "stance_leg_angle"}
    representation : "auto" (default: :func:`default_representation`); "composite": a C¹
        composite cubic Bézier curve, one segment per collocation interval, through the
        optimum's knots with their velocities — it reproduces the Hermite–Simpson path exactly
        at the knots; "quintic": the C² composite quintic curve through the same knots that also
        takes the second derivatives from the model's dynamics under the optimum's torques
        (:func:`knot_accelerations`), so the exact law's torque at every knot is the optimum's;
        "bezier": one Bézier polynomial of ``degree`` (``degree_double`` in double support)
        fitted by least squares with the end values and slopes fixed (Westervelt et al., ch. 6).
    single_omega, double_omega : PD bandwidths (rad/s), critically damped
    torque_limit : bound |u_j| <= limit (N·m), one value or one per actuator (default: the
        walking problem's default hip and knee bound)
    linearisation : "exact" (default: input–output linearisation, Westervelt et al. ch. 5) or
        "feedforward" (the optimum's torques plus the PD correction through the decoupling
        matrix; with zero gains it is the open-loop optimum)
    touchdown_min_phase : touchdown is detected only for s above this value
    landing_descent : None (default): :func:`default_landing_descent`. Past the planned
        touchdown (s > 1) the swing foot's downward speed grows
        by this much (m per unit s, ramped in over :data:`LANDING_RAMP`) on the landing
        extension of :func:`_landing_extension` (composite curves; 0: the plain linear
        continuation of every joint, which at 50 m/min swings the foot forward and up). The
        optimum lands tangentially, so without it a lower floor is never reached. 0.05 with a
        ramp of 0.2: at 12 m/min both legs are almost straight at the touchdown and the foot
        comes down by lowering the hip (the stance knee bends), which a faster descent would
        ask at close to the acceleration of gravity (measured: 0.1 over 0.05 slipped the stance
        foot just past s = 1 on a 1 mm step down). Without double support (the compass gait) the
        first-order extension of :func:`_landing_knot` is used instead.
    landing_speed : extra downward swing-foot speed (m/s) at the planned touchdown (composite
        curves; 0: the optimum's own, almost tangential landing). Added by the swing-leg joints
        over ``landing_start <= s <= 1`` as the cubic bump of :func:`_landing_shaping`: the
        constraint is the optimum's before ``landing_start`` and the touchdown posture is the
        optimum's; only the landing velocity (so the heel-strike impulse and the cost) changes.
    landing_start : phase where the landing shaping begins (snapped down to a knot).
    blend_phase : width in s over which the error left at the start of single support is
        blended out (:func:`.law.transient_correction`; 0: the PD answers it at once; None:
        :func:`default_blend_phase`).
    double_prefix : continue the constraints before ``s = 0`` through the optimum's double
        support seen from the front foot (:func:`_double_support_prefix`; composite curves of a
        gait with double support). Off by default: it does not widen the margins
        (docs/closed_loop.md, generated lines).
    landing_fade : make the landing extension C² with the optimum at ``s = 1``: the joints'
        touchdown curvature continued, fading linearly to zero over this width in s, and the
        foot's descent and torso consistent with it (:func:`_path_curvature`; 0: the C¹
        extension). Off by default (same reason).
    load_guard : keep the stance foot's normal force at least this (N) in single support
        (:func:`.law.load_projection`; 0: off).
    double_min_load : in double support, when no null-space shift keeps both feet inside the
        friction cone with this normal load (N) each, the torque is the distribution of
        :func:`.law.load_distribution` (0: the shift alone). After a late heel strike the law
        would pull the rear foot of the 12 m/min optimum (its legs are almost straight, so the
        closed chain is near-singular); keeping it loaded walks a 2 % lighter plant.
    """
    representation = _checked_choices(ref, phase_variable, representation)
    nu = _check_ankles(ref, model.nu)
    landing_descent = default_landing_descent(ref) if landing_descent is None else landing_descent
    if representation != "bezier":
        th0, th1, alpha, ff, alpha_d, ff_d = _fit_composite(
            ref, model, phase_variable, landing_descent, landing_speed, landing_start, representation == "quintic",
            double_prefix, landing_fade,
        )
    else:
        th0, th1, alpha, ff, alpha_d, ff_d = _fit_bezier(ref, model, phase_variable, degree, degree_double, samples)
    limit = tuple(float(x) for x in np.broadcast_to(np.asarray(torque_limit, float), (nu,)))
    return ControllerDesign(
        model_name=model.name,
        actuated=tuple(model.actuated_names),
        phase_variable=phase_variable,
        theta_plus=th0,
        theta_minus=th1,
        alpha_single=alpha,
        ff_single=ff,
        alpha_double=alpha_d,
        ff_double=ff_d,
        double_support_time=ref.double_support_time,
        impulse=ref.impulse,
        gains_single=Gains.critically_damped(single_omega, nu),
        gains_double=Gains.critically_damped(double_omega, 3),
        torque_limit=limit,
        linearisation=linearisation,
        representation=representation,
        touchdown_min_phase=touchdown_min_phase,
        blend_phase=default_blend_phase(ref) if blend_phase is None else blend_phase,
        double_entry=double_entry, cone_guard=cone_guard, load_guard=load_guard, double_min_load=double_min_load,
        planned=planned_measures(ref),
    )


def planned_measures(ref: GaitReference) -> dict:
    """What the optimum promises, for the execution's measures to be compared with."""
    return dict(cost_per_m=ref.cost_per_m, integral_u2=ref.integral_u2, step_length=ref.step_length,
                step_time=ref.step_time, speed=ref.speed, impulse=ref.impulse, case=ref.case)


def _phase_and_rate(kind, q, v, model):
    """θ and dθ/dt at knots (foot at the origin), shape (m,)."""
    _, ix, iy = root_indices(model)
    dx, dy, vx, vy = q[:, ix], q[:, iy], v[:, ix], v[:, iy]
    if kind == "hip_x":
        return dx, vx
    return np.arctan2(dx, dy), (vx * dy - dx * vy) / (dx * dx + dy * dy)


LANDING_KNOTS = (0.025, 0.05, 0.1, 0.2, 0.3)
"""Phases past the planned touchdown (s - 1) where the landing extension places a knot; after
the last the curves continue linearly."""
LANDING_RAMP = 0.2
"""Width in s over which the swing foot's extra descent speed ramps in (after it, the foot goes
down ``landing_descent`` per unit s faster than at the planned touchdown)."""
LANDING_SUBSTEPS = 20
"""Classical Runge–Kutta steps per knot interval of the landing extension's path."""


def landing_rate(rate_end, delta, descent, ramp=None):
    """The swing foot's vertical velocity per unit s at ``s = 1 + delta`` on the landing
    extension: the optimum's touchdown value ``rate_end`` (C¹ with the optimum) less
    ``descent`` (m per unit s) ramped in linearly over :data:`LANDING_RAMP`."""
    return rate_end - descent * min(delta / (LANDING_RAMP if ramp is None else ramp), 1.0)


def _phase_gradient(kind, q, model):
    """dθ/dq (nq,) of the phase variable about foot 1 at the origin (central differences)."""
    g, h = np.zeros(len(q)), 1e-7
    for i in range(len(q)):
        e = np.zeros(len(q))
        e[i] = h
        g[i] = (phase_value(kind, q + e, np.zeros(2), model) - phase_value(kind, q - e, np.zeros(2), model)) / (2 * h)
    return g


TORSO_WEIGHT = 10.0
"""Weight of the torso angle's rate against the joints' in the landing extension's least
squares: the torso is the heaviest body, tilting it to lower the foot costs torque."""


def _path_curvature(model, kind, q, idx, m, kappa, theta_rate, h=1e-5):
    """The second derivatives at the planned touchdown ``q`` of the path whose joints move with
    slopes ``m`` and curvatures ``kappa`` (nu,) about the held foot 1: ``(target, foot)``, the
    joints' and the torso's (nu + 1,) and the swing foot's vertical rate's slope, by a central
    difference of :func:`_joint_path_velocity` (the numbers that make the landing extension
    C² with the optimum's curves)."""
    from .. import multibody as mb

    ia = root_indices(model)[0]
    out = []
    for sgn in (1.0, -1.0):
        r0 = _joint_path_velocity(model, kind, q, idx, m, theta_rate)
        qh = q + sgn * h * r0
        rh = _joint_path_velocity(model, kind, qh, idx, m + sgn * h * kappa, theta_rate)
        foot = float((np.asarray(mb.contact_jacobian(model, qh, ["foot2"]), float) @ rh)[1])
        out.append((np.r_[rh[idx], rh[ia]], foot))
    (a, fa), (b, fb) = out
    return (a - b) / (2 * h), (fa - fb) / (2 * h)


def _joint_path_velocity(model, kind, q, idx, joint_rates, theta_rate):
    """dq/ds (nq,) with foot 1 at rest, the phase variable advancing at ``theta_rate`` and the
    actuated coordinates at ``joint_rates`` (nu,): seven equations in seven rates for the
    five-link (the base follows from the joints about the held foot). The posture path along
    which the virtual constraints continue the optimum's joint curvature past the touchdown."""
    from .. import multibody as mb

    n = model.nq
    S = np.zeros((len(idx), n))
    S[np.arange(len(idx)), idx] = 1.0
    A = np.vstack([np.asarray(mb.contact_jacobian(model, q, ["foot1"]), float), _phase_gradient(kind, q, model), S])
    return np.linalg.lstsq(A, np.r_[0.0, 0.0, theta_rate, joint_rates], rcond=None)[0]


def _landing_velocity(model, kind, q, idx, m_lin, theta_rate, foot_rate):
    """dq/ds (nq,) on the landing extension at ``q``: foot 1 at rest, the phase advancing at
    ``theta_rate`` and the swing foot's height changing at ``foot_rate``, with the actuated
    rates and the torso's (weight :data:`TORSO_WEIGHT`) closest (least squares) to ``m_lin``
    (nu + 1: the optimum's end slopes, the torso's last) — the equality-constrained
    least-squares problem solved by its KKT system."""
    from .. import multibody as mb

    n = model.nq
    J1 = np.asarray(mb.contact_jacobian(model, q, ["foot1"]), float)
    J2 = np.asarray(mb.contact_jacobian(model, q, ["foot2"]), float)
    C = np.vstack([J1, _phase_gradient(kind, q, model), J2[1]])
    r = np.r_[0.0, 0.0, theta_rate, foot_rate]
    ia = root_indices(model)[0]
    W = np.zeros((n, n))
    W[idx, idx] = 1.0
    W[ia, ia] = TORSO_WEIGHT
    W += 1e-9 * np.eye(n)  # the hip's rates are set by the constraints; keep the system regular
    target = np.zeros(n)
    target[idx], target[ia] = m_lin[:-1], m_lin[-1]
    K = np.block([[W, C.T], [C, np.zeros((4, 4))]])
    return np.linalg.solve(K, np.r_[W @ target, r])[:n]


def end_curvature(knots, values, slopes) -> np.ndarray:
    """Second derivative (n,) at the last knot of the composite cubic curve through ``values``
    and ``slopes`` (n, m+1) at ``knots`` (m+1,): ``6 (v0 - v1) / h² + (2 m0 + 4 m1) / h`` of its
    last segment."""
    h = knots[-1] - knots[-2]
    v0, v1, m0, m1 = values[:, -2], values[:, -1], slopes[:, -2], slopes[:, -1]
    return 6 * (v0 - v1) / h**2 + (2 * m0 + 4 * m1) / h


def curvature_fade(delta, width):
    """``∫₀^δ (1 - t/w)₊ dt``: the slope change of a second derivative that starts at one and
    fades linearly to zero over ``width`` past the planned touchdown (0: none; a large width
    keeps the optimum's touchdown curvature)."""
    if not width > 0:
        return 0.0
    d = min(delta, width)
    return d - d * d / (2 * width)


def _landing_extension(model, kind, ph, idx, values, slopes, sdot_end, descent, fade=0.0, knots=None):
    """Knots past the planned touchdown (``1 + LANDING_KNOTS``) that keep the swing foot going
    down (HZD practice: the virtual constraints extended past the planned impact so that a
    lower floor is still reached, Westervelt et al. 2007, ch. 6). The path is integrated in s
    from the optimum's touchdown state (classical Runge–Kutta): foot 1 held, the phase variable
    advancing as on the optimum, the swing foot's height falling at :func:`landing_rate`, and
    the actuated joints moving as close as possible (least squares) to the optimum's end
    slopes — the cheapest change of the posture that lowers the foot (at 12 m/min, where both
    legs are almost straight, mostly a bend of the stance knee; at 50 m/min a retraction of the
    swing leg). The plain linear continuation swings the 50 m/min foot forward and *up* (more
    than a centimetre by s = 1.1, tested), so a floor a millimetre lower was never reached. On the orbit the touchdown
    is at s = 1 and nothing changes. Returns ``(values, slopes, knots)`` past s = 1 ((nu, k),
    (nu, k), (k,)). ``fade`` > 0 (with the curve's ``knots``, ``values``, ``slopes`` up to
    s = 1): the target slopes and the foot's rate also carry the optimum's touchdown curvature
    (:func:`_path_curvature`), faded by :func:`curvature_fade`, so the extension is C²."""
    from .. import multibody as mb

    q = np.array(ph.q[-1], float)
    theta_rate = phase_value(kind, q, np.zeros(2), model) - phase_value(kind, ph.q[0], np.zeros(2), model)
    J2 = np.asarray(mb.contact_jacobian(model, q, ["foot2"]), float)
    vy_end = float((J2 @ ph.v[-1])[1] / sdot_end)
    if fade > 0:  # the curves' own end slopes (with a landing shaping, not the optimum's): C¹ at s = 1
        vy_end = float((J2 @ _joint_path_velocity(model, kind, q, idx, slopes[:, -1], theta_rate))[1])
    m_lin = np.r_[slopes[:, -1], ph.v[-1, root_indices(model)[0]] / sdot_end]

    kappa, foot_acc = np.zeros_like(m_lin), 0.0
    if fade > 0 and knots is not None:
        kappa, foot_acc = _path_curvature(
            model, kind, q, idx, slopes[:, -1], end_curvature(knots, values, slopes), theta_rate
        )

    def rate(delta, qk):
        target = m_lin + kappa * curvature_fade(delta, fade)
        foot = landing_rate(vy_end, delta, descent) + foot_acc * curvature_fade(delta, fade)
        return _landing_velocity(model, kind, qk, idx, target, theta_rate, foot)

    vals, slps, delta = [], [], 0.0
    for stop in LANDING_KNOTS:
        h = (stop - delta) / LANDING_SUBSTEPS
        for _ in range(LANDING_SUBSTEPS):
            k1 = rate(delta, q)
            k2 = rate(delta + h / 2, q + h / 2 * k1)
            k3 = rate(delta + h / 2, q + h / 2 * k2)
            k4 = rate(delta + h, q + h * k3)
            q, delta = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), delta + h
        vals.append(q[idx])
        slps.append(rate(delta, q)[idx])
    return np.array(vals).T, np.array(slps).T, 1.0 + np.array(LANDING_KNOTS)


LANDING_SPAN = 0.2
"""Width in s of the landing extension past the planned touchdown (s = 1 ... 1.2)."""


def _landing_knot(model, q_end, idx, values, slopes, descent):
    """Append a knot at s = 1 + LANDING_SPAN where every joint keeps the optimum's end slope
    and the swing leg's joints add a downward swing-foot velocity of ``descent`` (m per unit
    s), ramped in over the span (C¹ at s = 1, the extension's value consistent with the ramp).

    The optimum's swing foot reaches the ground tangentially (it lands with almost no vertical
    speed), so a slightly late or high foot would skim past the ground on the plain linear
    continuation; the descent lowers it. An earlier form held the posture at the extra knot
    (every slope to zero within 0.2 in s): after a 2 mm step down the abrupt stop drove the
    joints to their torque bound and slipped the stance foot. On the orbit (touchdown at s = 1)
    nothing changes. Kept for gaits without double support (the compass gait, whose foot lands
    with a vertical speed of its own; :func:`default_landing_descent`).
    """
    from .. import multibody as mb

    J2 = np.asarray(mb.contact_jacobian(model, q_end, ["foot2"]), float)[:, idx]
    J1 = np.asarray(mb.contact_jacobian(model, q_end, ["foot1"]), float)[:, idx]
    swing = np.all(np.abs(J1) < 1e-12, axis=0)  # joints that move the swing foot only
    extra = np.zeros(len(idx))
    extra[swing] = np.linalg.pinv(J2[:, swing]) @ np.array([0.0, -descent])
    m_end = slopes[:, -1] + extra
    v_end = values[:, -1] + LANDING_SPAN * (slopes[:, -1] + 0.5 * extra)
    return np.column_stack([values, v_end]), np.column_stack([slopes, m_end]), 1.0 + LANDING_SPAN


def _swing_lift(model, q, idx) -> np.ndarray:
    """Actuated-coordinate direction (nu,) that raises the swing foot by one metre at ``q``
    (first order), moving only the joints that do not move the stance foot (pseudo-inverse of
    the swing foot's Jacobian in those joints; zero horizontal motion)."""
    from .. import multibody as mb

    J2 = np.asarray(mb.contact_jacobian(model, q, ["foot2"]), float)[:, idx]
    J1 = np.asarray(mb.contact_jacobian(model, q, ["foot1"]), float)[:, idx]
    swing = np.all(np.abs(J1) < 1e-12, axis=0)
    g = np.zeros(len(idx))
    g[swing] = np.linalg.pinv(J2[:, swing]) @ np.array([0.0, 1.0])
    return g


def _landing_shaping(model, q_end, idx, s, values, slopes, curv, speed, start, s_rate_end):
    """Add the bump ``g A w² (1 - w)``, ``w = (s - s_c) / (1 - s_c)``, to the knots' values,
    slopes and second derivatives (``g`` from :func:`_swing_lift` at the touchdown posture,
    ``s_c`` the last knot at or before ``start``). It is zero with zero slope at ``s_c`` (C¹
    with the optimum before), zero at ``s = 1`` (the optimum's touchdown posture) and has slope
    ``-A / (1 - s_c)`` there: ``A = speed (1 - s_c) / ṡ`` gives the swing foot ``speed`` (m/s)
    more downward velocity at the touchdown. A cubic in s, so the composite curves represent it
    exactly; the foot first rises by up to ``4 A / 27`` (more clearance), then lands faster."""
    k = int(np.searchsorted(s, start, side="right")) - 1
    sc = float(s[max(k, 0)])
    if speed <= 0 or sc >= 1.0:
        return values, slopes, curv
    A = speed * (1.0 - sc) / s_rate_end
    w = np.clip((s - sc) / (1.0 - sc), 0.0, None)
    on = (w > 0).astype(float)
    bump, dbump = A * w**2 * (1 - w), A * (2 * w - 3 * w**2) / (1.0 - sc)
    ddbump = on * A * (2 - 6 * w) / (1.0 - sc) ** 2
    g = _swing_lift(model, q_end, idx)
    return values + np.outer(g, bump), slopes + np.outer(g, dbump), curv + np.outer(g, ddbump)


def knot_accelerations(model, q, v, u, contacts=("foot1",)) -> np.ndarray:
    """Accelerations (m, nq) of the model at the knots ``q, v`` (m, nq) under the knots' torques
    ``u`` (m, >= nu) with ``contacts`` held (Hardt et al., eq. 9–10: ``M q̈ + h = S u + Jᵀ f``,
    ``J q̈ + J̇ v = 0``) — the dynamics the Hermite–Simpson collocation enforces at its knots."""
    from .. import multibody as mb

    out = []
    S = np.asarray(model.actuation, float)
    for qk, vk, uk in zip(q, v, u):
        M = np.asarray(mb.mass_matrix(model, qk), float)
        h = np.asarray(mb.bias_forces(model, qk, vk), float).ravel()
        J = np.asarray(mb.contact_jacobian(model, qk, list(contacts)), float)
        jdv = np.asarray(mb.contact_bias(model, qk, vk, list(contacts)), float).ravel()
        k = J.shape[0]
        K = np.block([[M, -J.T], [J, np.zeros((k, k))]])
        rhs = np.r_[S @ uk[: S.shape[1]] - h, -jdv]
        out.append(np.linalg.solve(K, rhs)[: model.nq])
    return np.array(out)


def _phase_acceleration(kind, q, v, a, model):
    """d²θ/dt² at knots (m,) from the accelerations ``a`` (foot at the origin)."""
    _, ix, iy = root_indices(model)
    dx, dy, vx, vy, ax, ay = q[:, ix], q[:, iy], v[:, ix], v[:, iy], a[:, ix], a[:, iy]
    if kind == "hip_x":
        return ax
    r2 = dx * dx + dy * dy
    rate = (vx * dy - dx * vy) / r2
    return (ax * dy - dx * ay) / r2 - 2 * rate * (dx * vx + dy * vy) / r2


def _fit_composite(
    ref, model, kind, landing_descent=0.1, landing_speed=0.0, landing_start=0.8, quintic=True, double_prefix=False,
    landing_fade=0.0,
):
    """Composite curves through the single-support knots: cubic (values and slopes, C¹) or
    quintic (also the second derivatives the model's dynamics give at the knots under the
    optimum's torques, C²). With the quintic curve the exact law's torque at every knot of the
    optimum is the optimum's own torque (:func:`knot_accelerations`); with the cubic curve the
    second derivative is the cubic's, which the dynamics do not follow."""
    idx = [model.coordinate_index(a) for a in model.actuated_names]
    nu, ph = model.nu, ref.single
    theta, rate = _phase_and_rate(kind, ph.q, ph.v, model)
    if np.any(np.diff(theta) <= 0) or np.any(rate <= 0):
        raise InputError(f"phase variable {kind} is not monotonic over the gait's single support")
    th0, th1 = float(theta[0]), float(theta[-1])
    span = th1 - th0
    s, sdot = (theta - th0) / span, rate / span
    values, slopes = ph.q[:, idx].T, (ph.v[:, idx] / sdot[:, None]).T
    curv = np.zeros_like(values)
    if quintic:
        acc = knot_accelerations(model, ph.q, ph.v, ph.u)
        sddot = _phase_acceleration(kind, ph.q, ph.v, acc, model) / span
        curv = ((acc[:, idx] - slopes.T * sddot[:, None]) / (sdot**2)[:, None]).T
    values, slopes, curv = _landing_shaping(
        model, ph.q[-1], idx, s, values, slopes, curv, landing_speed, landing_start, float(sdot[-1])
    )
    knots = s
    if double_prefix and ref.double is not None:
        pre = _double_support_prefix(ref, model, kind, th0, span, idx, quintic)
        joined = zip(pre, (knots, values, slopes, curv))
        knots, values, slopes, curv = (np.concatenate([a, b], axis=-1) for a, b in joined)
    if landing_descent > 0 and ref.double is None:
        values, slopes, s_ext = _landing_knot(model, ph.q[-1], idx, values, slopes, landing_descent)
        knots, curv = np.append(knots, s_ext), np.column_stack([curv, curv[:, -1]])
    elif landing_descent > 0:
        ext_v, ext_m, s_ext = _landing_extension(
            model, kind, ph, idx, values, slopes, float(sdot[-1]), landing_descent, landing_fade, knots
        )
        values, slopes = np.column_stack([values, ext_v]), np.column_stack([slopes, ext_m])
        knots = np.append(knots, s_ext)
        curv = np.column_stack([curv, np.zeros((nu, len(s_ext)))])
    u = ph.u[:, :nu]
    du = np.gradient(u, s, axis=0)
    if quintic:
        alpha = bezier.composite_quintic(knots, values, slopes, curv)
        ff = bezier.composite_quintic(s, u.T, du.T, np.gradient(du, s, axis=0).T)
    else:
        alpha, ff = bezier.composite(knots, values, slopes), bezier.composite(s, u.T, du.T)
    alpha_d = ff_d = None
    if ref.double is not None:
        alpha_d, ff_d = _fit_double(ref, model, quintic)
    return th0, th1, alpha, ff, alpha_d, ff_d


def _double_support_prefix(ref, model, kind, th0, span, idx, quintic):
    """Knots before ``s = 0`` (k,), values, slopes and second derivatives (nu, k) from the
    optimum's double support seen from the front foot: the double-support knots (all but the
    liftoff knot, which is the single support's ``s = 0``) with the legs swapped, the phase
    variable measured from the front foot. A single support that starts before ``s = 0`` (the
    rear foot left at the heel strike, so double support was skipped) then follows the planned
    double-support posture as a function of the phase — the front foot as the stance foot, the
    rear leg on its planned path as the swing leg (at ground level: a graze, not a touchdown,
    since touchdown is armed only near the planned step length) — instead of the single
    support's linear continuation. On the orbit single support starts at ``s = 0``: nothing
    changes there (the flat-ground cost is compared in tests/control)."""
    from .. import multibody as mb
    from ..contact_sequence import paper_sequence, swap_permutation

    d = ref.double
    perm = list(swap_permutation(model.joint_names, paper_sequence()))
    front = np.asarray(mb.contact_points(model, d.q[0]), float)[1]
    q, v = d.q[:, perm].copy(), d.v[:, perm]
    _, ix, iy = root_indices(model)
    q[:, ix] -= front[0]
    q[:, iy] -= front[1]
    theta, rate = _phase_and_rate(kind, q, v, model)
    s, sdot = (theta - th0) / span, rate / span
    keep = np.flatnonzero(s < -1e-6)
    if len(keep) < 1 or np.any(np.diff(s[keep]) <= 0) or np.any(rate[keep] <= 0):
        raise InputError(f"phase variable {kind} is not monotonic over the gait's double support")
    values, slopes = q[keep][:, idx].T, (v[keep][:, idx] / sdot[keep, None]).T
    curv = np.zeros_like(values)
    if quintic:
        acc = knot_accelerations(model, d.q, d.v, d.u, ("foot1", "foot2"))[:, perm][keep]
        sddot = _phase_acceleration(kind, q[keep], v[keep], acc, model) / span
        curv = ((acc[:, idx] - slopes.T * sddot[:, None]) / (sdot[keep] ** 2)[:, None]).T
    return s[keep], values, slopes, curv


def _fit_double(ref, model, quintic):
    """Composite curves of the base coordinates and torques over the normalised double-support
    time (second derivatives: the dynamics' accelerations at the knots, both feet held)."""
    nu, d, T = model.nu, ref.double, ref.double_support_time
    sig = (d.t - d.t[0]) / T
    base = list(root_indices(model))
    ud = d.u[:, :nu]
    dud = np.gradient(ud, sig, axis=0)
    if not quintic:
        return bezier.composite(sig, d.q[:, base].T, (d.v[:, base] * T).T), bezier.composite(sig, ud.T, dud.T)
    acc = knot_accelerations(model, d.q, d.v, d.u, ("foot1", "foot2"))
    return (
        bezier.composite_quintic(sig, d.q[:, base].T, (d.v[:, base] * T).T, (acc[:, base] * T * T).T),
        bezier.composite_quintic(sig, ud.T, dud.T, np.gradient(dud, sig, axis=0).T),
    )


def _fit_bezier(ref, model, kind, degree, degree_double, samples):
    nu = model.nu
    idx = [model.coordinate_index(a) for a in model.actuated_names]
    t, q, u = _samples(ref.single, samples)
    qd = ref.single.cubic().derivative()(t)
    theta, rate = _phase_and_rate(kind, q, qd, model)
    if np.any(np.diff(theta) <= 0) or np.any(rate <= 0):
        raise InputError(f"phase variable {kind} is not monotonic over the gait's single support")
    th0, th1 = float(theta[0]), float(theta[-1])
    s = (theta - th0) / (th1 - th0)
    slopes = (qd[0, idx] / rate[0] * (th1 - th0), qd[-1, idx] / rate[-1] * (th1 - th0))
    alpha = bezier.fit(s, q[:, idx], degree, slopes=slopes)
    ff = bezier.fit(s, u[:, :nu], degree, fix_ends=False)
    alpha_d = ff_d = None
    if ref.double is not None:
        T = ref.double_support_time
        td, qdd_, ud = _samples(ref.double, max(50, samples // 4))
        vd = ref.double.cubic().derivative()(td)
        sd = (td - td[0]) / T
        base = list(root_indices(model))
        alpha_d = bezier.fit(sd, qdd_[:, base], degree_double, slopes=(vd[0, base] * T, vd[-1, base] * T))
        ff_d = bezier.fit(sd, ud[:, :nu], degree_double, fix_ends=False)
    return th0, th1, alpha, ff, alpha_d, ff_d


def fit_error(design: ControllerDesign, ref: GaitReference, model) -> float:
    """Largest |q_a - h_d(s)| (rad) of the fitted constraints at the reference's own knots."""
    idx = [model.coordinate_index(a) for a in design.actuated]
    worst = 0.0
    for qi in ref.single.q:
        th = phase_value(design.phase_variable, qi, np.zeros(2), model)
        s = (th - design.theta_plus) / (design.theta_minus - design.theta_plus)
        worst = max(worst, float(np.max(np.abs(qi[idx] - bezier.curve(design.representation, design.alpha_single, s)))))
    return worst


def as_dict(design: ControllerDesign) -> dict:
    return asdict(design)
