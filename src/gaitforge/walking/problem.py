"""The minimum-energy walking problem of Hardt et al. (sections 3.5–3.7, 4, 6).

Hardt, Kreutz-Delgado, Helton & von Stryk, *Obtaining Minimum Energy Biped Walking Gaits with
Symbolic Models and Numerical Optimal Control* ([Hardt] in docs/references.md).

:class:`WalkingBounds` holds every bound the paper leaves open (it states only that ankle torque
bounds are half of the hip/knee ones); :class:`GaitProblem` is one gait to solve: an average
speed, a free or fixed step length, the liftoff impulse and ankle torques on or off, the mesh,
the formulation. Both validate on construction and raise :class:`~gaitforge.errors.InputError`
with one line naming the offending field. The reasons for each default are in ``docs/walking.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..errors import InputError

FORMULATIONS = ("full", "reduced", "full-explicit", "reduced-cartesian")
"""``full`` (default): full coordinates, implicit contact dynamics; ``reduced``: the paper's
polar-hip reduced dynamics; ``full-explicit``: full coordinates with the contact algorithm
inlined (for the benchmark); ``reduced-cartesian``: reduced dynamics with a Cartesian hip and
the leg-length bound as a nonlinear inequality (to test whether the polar box is critical)."""

LEG_LENGTH = 1.0
"""Thigh + shank length of the Table 1 model (0.50 m + 0.50 m)."""

GRAVITY = 9.81
"""m/s^2, for the walking speed limit."""

MAX_INTERVALS = 80
"""Largest number of collocation intervals in one phase of a :class:`GaitProblem`.

Building the NLP of the five-link step costs about 10 MB of memory and 0.2 s per single-support
interval (with 40 % as many in double support; docs/walking.md, "Problem sizes"), and the mesh
check solves on up to 1.5**2 times as many: 80 intervals means about 1 GB and 15 s per build,
and 180 intervals (about 2 GB) for the finest check; beyond that a laptop runs out of memory or
patience while the cost has long converged (it moves by < 1 % from 15 intervals on)."""


def _doc(unit: str, reason: str) -> dict:
    """Field metadata of :class:`WalkingBounds`: unit and the reason for the default."""
    return {"unit": unit, "reason": reason}


def _optional(unit: str, reason: str) -> dict:
    """Metadata of an optional bound, off at its default: left out of the cache and stored-start
    keys while off (``gaitforge.cache``), so the problems stored without it keep their keys."""
    return {**_doc(unit, reason), "key_omit_default": True}


VELOCITY_BOX = 15.0
"""The transcription's box on every velocity (rad/s, m/s): ``swing_knee_speed_max`` tightens it."""


@dataclass(frozen=True)
class WalkingBounds:
    """Bounds of the walking problem (SI units, angles in rad).

    Attributes
    ----------
    hip_torque, knee_torque : float
        Symmetric torque bounds |u| <= value at hips and knees (N·m). The paper gives none;
        200 N·m is about 1.2 x body weight x leg length / 2, never active at slow speeds.
    ankle_torque : float or None
        Ankle torque bound; ``None`` means half the hip bound, as the paper states (3.5).
    knee_max : float
        Upper knee bound; 0 means "the knee may not bend backwards" (k <= 0).
    knee_min : float
        Lower knee bound (deepest flexion).
    hip_min, hip_max : float
        Range of the thigh angle relative to the torso.
    torso_min, torso_max : float
        Range of the torso angle from vertical.
    r_max, r_min : float
        Polar box on the distance stance foot -> hip (section 3.5). ``r_max`` below the leg
        length forces a bent stance knee; it is the modelling choice the energy curve's shape
        depends on (see ``findings.sensitivity``).
    theta_max : float
        Polar angle of the hip about the stance foot, |theta| <= theta_max (from vertical).
    friction : float or None
        Coulomb friction coefficient: |f_t| <= friction * f_n at every stance foot. ``None``
        (or ``math.inf``, stored as ``None``) means no friction cone, only f_n >= 0: the problem
        Hardt et al. solve ("when not expressly considering friction"). The default 0.8 is a
        realistic rubber sole on a floor; ``reproduce`` solves the paper's problem without a
        cone and studies the effect of the cone separately.
    impulse_max : float
        Bound on the liftoff impulse magnitude p2 (N·s).
    step_time_min, step_time_max : float
        Bounds on the step time T (s).
    step_length_min, step_length_max : float
        Bounds on the step length p1 (m).
    single_support_fraction : float
        Share of the step spent in single support (the paper fixes 85 %).
    touchdown_speed_min : float
        Optional (0: off): the swing foot's downward vertical speed just before heel strike is at
        least this (m/s); the paper's condition (section 3.7) is only that it is not rising.
    swing_knee_speed_max : float or None
        Optional (None: off): |swing knee velocity| <= value at heel strike (rad/s).
    swing_clearance_min : float
        Optional (0: off): the swing foot's height at the interior knots of single support is at
        least ``value * 4 tau (1 - tau)`` (m), ``tau`` the knot's share of single support: zero
        where the foot leaves and meets the ground, the full value at mid-swing.
    rear_impulse_min : float
        Optional (0: off): the rear (stance) foot's normal impulse at heel strike is at least this
        (N·s; the impact of eq. 11 of Hardt et al. with both feet held). The 12 m/min optimum's is
        about 1e-4 N·s: a touchdown a little early turns it into a pull and the rear foot leaves.
    touchdown_friction_margin : float
        Optional (0: off): at the last knot of single support the stance foot's
        ``|f_t| <= (1 - margin) * friction * f_n``; needs a friction cone.
    """

    hip_torque: float = field(default=200.0, metadata=_doc(
        "N·m", "about the torque to hold the 42 kg body at a 0.5 m lever; the gaits table of "
        "gaitforge reproduce counts the knots at this bound"))
    knee_torque: float = field(default=200.0, metadata=_doc("N·m", "as the hip"))
    ankle_torque: float | None = field(default=None, metadata=_doc(
        "N·m", "None: half the hip bound, the paper's \"only half of those at the hip and knees\""))
    knee_max: float = field(default=0.0, metadata=_doc("rad", "\"the knee may not bend backwards\" (k <= 0)"))
    knee_min: float = field(default=-2.5, metadata=_doc("rad", "deep flexion, meant never to be active"))
    hip_min: float = field(default=-1.6, metadata=_doc("rad", "thigh relative to torso, meant never to be active"))
    hip_max: float = field(default=1.6, metadata=_doc("rad", "as hip_min"))
    torso_min: float = field(default=-0.8, metadata=_doc("rad", "torso from vertical, meant never to be active"))
    torso_max: float = field(default=0.8, metadata=_doc("rad", "as torso_min"))
    r_max: float = field(default=0.999, metadata=_doc(
        "m", "1 mm short of the straight 1 m leg: the modelling choice behind the interior energy "
        "minimum (docs/walking.md, r_max)"))
    r_min: float = field(default=0.55, metadata=_doc("m", "a deep squat; meant never to be active"))
    theta_max: float = field(default=0.9, metadata=_doc(
        "rad", "polar angle of the hip about the stance foot (reduced formulation's box)"))
    friction: float | None = field(default=0.8, metadata=_doc(
        "", "dry rubber on a floor (gaitforge walk's default); None = no cone, the paper's problem, "
        "used by gaitforge reproduce"))
    impulse_max: float = field(default=40.0, metadata=_doc("N·s", "about 1 m/s of the whole body"))
    step_time_min: float = field(default=0.15, metadata=_doc("s", "excludes degenerate instants"))
    step_time_max: float = field(default=4.0, metadata=_doc("s", "excludes standing still"))
    step_length_min: float = field(default=0.02, metadata=_doc("m", "excludes a zero step"))
    step_length_max: float = field(default=1.2, metadata=_doc("m", "beyond any optimum found"))
    single_support_fraction: float = field(default=0.85, metadata=_doc("", "the paper fixes 85 %"))
    touchdown_speed_min: float = field(default=0.0, metadata=_optional(
        "m/s", "0: off (the foot may land tangentially, as the unbounded optimum does); a touchdown a "
        "controller can be late for (docs/closed_loop.md, robust optima)"))
    swing_knee_speed_max: float | None = field(default=None, metadata=_optional(
        "rad/s", "None: off (only the 15 rad/s velocity box); the swing knee's speed at heel strike"))
    swing_clearance_min: float = field(default=0.0, metadata=_optional(
        "m", "0: off (the swing foot only stays above the ground); its peak height at mid-swing of "
        "the profile 4 tau (1 - tau)"))
    rear_impulse_min: float = field(default=0.0, metadata=_optional(
        "N·s", "0: off; the rear (stance) foot's normal impulse at heel strike, so that it still "
        "pushes after an early touchdown"))
    touchdown_friction_margin: float = field(default=0.0, metadata=_optional(
        "", "0: off; the stance foot's |f_t| <= (1 - margin) mu f_n at the end of single support"))

    def __post_init__(self):
        for name in ("friction", "swing_knee_speed_max"):
            if getattr(self, name) is not None and getattr(self, name) == math.inf:
                object.__setattr__(self, name, None)
        for name in ("hip_torque", "knee_torque", "impulse_max", "step_time_min",
                     "step_length_min", "r_min") + (("friction",) if self.friction is not None else ()):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"bounds.{name} must be a positive finite number, got {v}")
        if self.ankle_torque is not None and not (math.isfinite(self.ankle_torque) and self.ankle_torque > 0):
            raise InputError(f"bounds.ankle_torque must be positive, got {self.ankle_torque}")
        for lo, hi in (("knee_min", "knee_max"), ("hip_min", "hip_max"), ("torso_min", "torso_max"),
                       ("r_min", "r_max"), ("step_time_min", "step_time_max"),
                       ("step_length_min", "step_length_max")):
            if not getattr(self, lo) < getattr(self, hi):
                raise InputError(f"bounds.{lo} ({getattr(self, lo)}) must be below bounds.{hi} "
                                 f"({getattr(self, hi)})")
        self._check_domains()
        self._check_optional()

    def _check_optional(self):
        """The optional bounds' ranges (each named in its error line)."""
        for name, top in (("touchdown_speed_min", 2.0), ("swing_clearance_min", 0.2), ("rear_impulse_min", 40.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v < top):
                raise InputError(f"bounds.{name} must lie in [0, {top}), got {v}")
        k = self.swing_knee_speed_max
        if k is not None and not (isinstance(k, (int, float)) and 0.0 < k <= VELOCITY_BOX):
            raise InputError(f"bounds.swing_knee_speed_max must lie in (0, {VELOCITY_BOX}] rad/s (the "
                             f"velocity box), got {k}")
        m = self.touchdown_friction_margin
        if not (isinstance(m, (int, float)) and 0.0 <= m < 1.0):
            raise InputError(f"bounds.touchdown_friction_margin must lie in [0, 1), got {m}")
        if m > 0 and self.friction is None:
            raise InputError("bounds.touchdown_friction_margin needs a friction cone (bounds.friction is None)")

    def _check_domains(self):
        """Physical ranges, beyond signs and order (each named in its error line)."""
        if self.r_max > LEG_LENGTH:
            raise InputError(f"bounds.r_max ({self.r_max}) must lie in (0, {LEG_LENGTH}] m (the leg length)")
        if self.step_length_max > 2 * LEG_LENGTH:
            raise InputError(f"bounds.step_length_max ({self.step_length_max}) exceeds two leg lengths "
                             f"({2 * LEG_LENGTH} m): no step that long exists")
        if not 0.0 < self.theta_max < math.pi / 2:
            raise InputError(f"bounds.theta_max must lie in (0, pi/2), got {self.theta_max}")
        if not 0.0 < self.single_support_fraction < 1.0:
            raise InputError("bounds.single_support_fraction must lie in (0, 1), got "
                             f"{self.single_support_fraction}")
        if self.knee_max > 0.0:
            raise InputError(f"bounds.knee_max must be <= 0 (knees do not bend backwards), got {self.knee_max}")
        if self.knee_min < -math.pi:
            raise InputError(f"bounds.knee_min must be >= -pi (a knee cannot fold further), got {self.knee_min}")
        for name in ("hip_min", "hip_max"):
            if abs(getattr(self, name)) > math.pi:
                raise InputError(f"bounds.{name} must lie in [-pi, pi], got {getattr(self, name)}")
        for name in ("torso_min", "torso_max"):
            if abs(getattr(self, name)) >= math.pi / 2:
                raise InputError(f"bounds.{name} must lie in (-pi/2, pi/2) (torso above the hip), "
                                 f"got {getattr(self, name)}")

    @classmethod
    def markdown_table(cls) -> str:
        """The bounds table of docs/walking.md, generated from the fields and their defaults.

        >>> WalkingBounds.markdown_table().splitlines()[0]
        '| bound | default | unit | reason |'
        """
        lines = ["| bound | default | unit | reason |", "|---|---|---|---|"]
        for f in fields(cls):
            lines.append(f"| `{f.name}` | {f.default} | {f.metadata['unit']} | {f.metadata['reason']} |")
        return "\n".join(lines)

    @property
    def ankle(self) -> float:
        """The ankle torque bound actually used (half the hip bound unless set)."""
        return 0.5 * self.hip_torque if self.ankle_torque is None else self.ankle_torque

    @property
    def knee_for_r_max(self) -> float:
        """The knee angle at which |hip - foot| = r_max (two 0.5 m links; law of cosines, eq. 14)."""
        d = (self.r_max**2 - 0.5) / 0.5
        return -math.acos(min(1.0, max(-1.0, d)))


@dataclass(frozen=True)
class GaitProblem:
    """One gait: average speed (m/min), step length (``None`` = free), cases and mesh.

    Attributes
    ----------
    speed : float
        Average forward speed p4 in m/min (the paper's unit).
    step_length : float or None
        Fixed step length p1 (m), or ``None`` to optimise it.
    liftoff : bool
        Allow the instantaneous liftoff impulse p2 along the rear leg (section 3.4).
    ankle : bool
        Allow ankle torques (bounded at half the hip bound).
    nodes : tuple of int
        Intervals in single and double support (the paper's 13 grid points are (7, 4)
        intervals; our default is finer because Hermite–Simpson costs settle there).
    formulation : str
        One of :data:`FORMULATIONS`: full coordinates with contact constraints (default), or
        the paper's reduced polar dynamics, or two benchmark variants.
    impulse_weight : float
        Weight of p2**2 in the cost (eq. 5 uses 1 in SI units).
    bounds : WalkingBounds
    model : Model or None
        The biped (``None``: the five-link biped of Table 1).
    """

    speed: float = 12.0
    step_length: float | None = None
    liftoff: bool = True
    ankle: bool = False
    nodes: tuple[int, int] = (10, 4)
    formulation: str = "full"
    impulse_weight: float = 1.0
    bounds: WalkingBounds = field(default_factory=WalkingBounds)
    model: object = None
    """A :class:`~gaitforge.multibody.model.Model` with the five-link layout (torso base, legs
    ``h1,k1,h2,k2``, feet ``foot1``/``foot2``; e.g. from a model file with other masses), or
    ``None`` for :func:`gaitforge.models.five_link`."""

    def __post_init__(self):
        b = self.bounds
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise InputError(f"speed must be a positive number of m/min, got {self.speed}")
        if self.formulation not in FORMULATIONS:
            raise InputError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {self.formulation!r}")
        if len(self.nodes) != 2 or min(self.nodes) < 1:
            raise InputError(f"nodes must be two positive interval counts, got {self.nodes}")
        if max(self.nodes) > MAX_INTERVALS:
            raise InputError(f"nodes {tuple(self.nodes)}: at most {MAX_INTERVALS} intervals per phase "
                             "(about 10 MB and 0.2 s of NLP building per interval; the cost converges "
                             "from about 15)")
        top = math.sqrt(GRAVITY * b.r_max) * 60.0
        if self.speed >= top:
            raise InputError(f"speed {self.speed} m/min: walking needs v^2 < g r_max (Froude number below 1), "
                             f"i.e. below {top:.0f} m/min with r_max = {b.r_max} m")
        if not (math.isfinite(self.impulse_weight) and self.impulse_weight >= 0):
            raise InputError(f"impulse_weight must be >= 0, got {self.impulse_weight}")
        v = self.speed / 60.0
        if self.step_length is not None:
            p1 = self.step_length
            if not (b.step_length_min <= p1 <= b.step_length_max):
                raise InputError(f"step_length {p1} m outside [{b.step_length_min}, {b.step_length_max}] m")
            T = p1 / v
            if not (b.step_time_min <= T <= b.step_time_max):
                raise InputError(f"speed {self.speed} m/min with step {p1} m needs step time {T:.3g} s, "
                                 f"outside [{b.step_time_min}, {b.step_time_max}] s")
        else:
            lo = b.step_length_min / b.step_time_max * 60.0
            hi = b.step_length_max / b.step_time_min * 60.0
            if not lo <= self.speed <= hi:
                raise InputError(f"speed {self.speed} m/min is infeasible with the step bounds "
                                 f"(reachable {lo:.3g}-{hi:.3g} m/min)")

    @property
    def speed_si(self) -> float:
        """Average speed in m/s."""
        return self.speed / 60.0

    def with_(self, **changes) -> "GaitProblem":
        """A copy with fields changed (and validated)."""
        return replace(self, **changes)

    @property
    def case(self) -> str:
        """The section-6 case label, e.g. ``"liftoff+ankle"``."""
        return ("liftoff" if self.liftoff else "no-liftoff") + ("+ankle" if self.ankle else "")
