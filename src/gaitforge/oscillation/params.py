"""Parameters of the two- and four-link biped models (Khan & Chen, Table I).

Field names follow the paper's symbols (``m``, ``m1``, ``m2``, ``l``, ``eps``, ``gamma``,
``mu``, ``F_n``, ``k_o``, ``g_o``, ``alpha``); ``b`` is the hip-to-thigh-mass distance of
Table IV. Values the extracted text lost (``m``, ``m1``, ``l``, ``eps`` and the two-link
``alpha``) default to the values :mod:`gaitforge.oscillation.calibrated` reads from
``calibration.json``, which :mod:`gaitforge.oscillation.calibration` (a least-squares fit to the
paper's own numbers) writes; pass them explicitly to override. Parameters never run the fit.

Geometry (where the paper is silent, see ``docs/khan_chen.md``): hip fixed; every ``q_i`` an
absolute link angle from the downward vertical, positive with the foot ahead of the hip;
gravity ``g = 2 g_o``. ``mass_layout="point"`` (default) puts the two-link leg mass at ``l/2``,
the four-link thigh mass at ``b`` below the hip and the shank mass at the foot; ``"rod"`` makes
every link a uniform rod. ``spring_layout="relative"`` (default) springs the relative joint
angles (``K_o = k_o DᵀD``); ``"grounded"`` springs every absolute angle (``K_o = k_o I``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import InputError
from .calibrated import calibrated_values

MASS_LAYOUTS = ("point", "rod")
SPRING_LAYOUTS = ("relative", "grounded")



def _calibrated(key: str) -> Any:
    """A dataclass field whose default is the calibrated value ``key`` of ``calibration.json``,
    read when a parameter set is built without it (never at import)."""
    return dataclasses.field(default_factory=lambda: calibrated_values()[key])


@dataclass(frozen=True)
class Domain:
    """The physical range of one parameter: ``low < v <= high`` (``low <= v`` if ``closed_low``)."""

    low: float
    high: float
    unit: str
    reason: str
    closed_low: bool = False

    def contains(self, v: float) -> bool:
        return (v >= self.low if self.closed_low else v > self.low) and v <= self.high


DOMAINS = {
    "m": Domain(0.0, 1000.0, "kg", "up to a tonne: a legged robot, not a vehicle"),
    "m1": Domain(0.0, 1000.0, "kg", "up to a tonne: a legged robot, not a vehicle"),
    "m2": Domain(0.0, 1000.0, "kg", "up to a tonne: a legged robot, not a vehicle"),
    "l": Domain(0.0, 10.0, "m", "a leg up to 10 m long"),
    "b": Domain(0.0, 5.0, "m", "a point on the thigh (at most l/2, checked with l)"),
    "eps": Domain(0.0, 0.5, "", "the contact spring compresses at most half the leg"),
    "gamma": Domain(0.0, 1e7, "N/m", "at most a steel point foot on concrete"),
    "mu": Domain(0.0, 100.0, "1/s", "damping time 1/mu of at least 10 ms", closed_low=True),
    "F_n": Domain(0.0, 1e5, "N m", "a knee-cap torque up to 10^5 N m"),
    "k_o": Domain(0.0, 1e5, "N m/rad", "a joint spring up to 10^5 N m/rad"),
    "g_o": Domain(0.0, 50.0, "N/(kg rad)", "g = 2 g_o up to ten times Earth's gravity"),
    "alpha": Domain(0.0, math.pi / 2, "rad", "a link swings less than 90 degrees from the vertical"),
}
"""Physical domain of every numeric parameter, with the reason for its bounds (docs/khan_chen.md §1)."""


def _check_number(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"parameter {name} must be a number, got {v!r}")
    if not math.isfinite(v):
        raise InputError(f"parameter {name} must be finite, got {v!r}")
    d = DOMAINS[name]
    if not d.contains(v):
        unit = f" {d.unit}" if d.unit else ""
        low = "[" if d.closed_low else "("
        raise InputError(f"parameter {name}={v!r} is outside {low}{d.low:g}, {d.high:.4g}]{unit}: {d.reason}")


def _validate(p: Any) -> None:
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        if f.name == "mass_layout":
            if v not in MASS_LAYOUTS:
                raise InputError(f"mass_layout must be one of {MASS_LAYOUTS}, got {v!r}")
        elif f.name == "spring_layout":
            if v not in SPRING_LAYOUTS:
                raise InputError(f"spring_layout must be one of {SPRING_LAYOUTS}, got {v!r}")
        else:
            _check_number(f.name, v)


@dataclass(frozen=True)
class TwoLinkParams:
    """Two-link (compass) biped, Khan & Chen, eq. (2); ``m``, ``l``, ``eps``, ``alpha`` left out
    take the calibrated values.

    >>> p = TwoLinkParams(m=5.0, l=1.0, eps=0.05, alpha=0.7)
    >>> p.k_o, p.gamma, p.g_o
    (50.0, 5000.0, 4.9)
    >>> TwoLinkParams(m=-1.0, l=1.0, eps=0.05, alpha=0.7)
    Traceback (most recent call last):
    ...
    gaitforge.errors.InputError: parameter m=-1.0 is outside (0, 1000] kg: up to a tonne: a legged robot, not a vehicle
    """

    m: float = _calibrated("m")
    l: float = _calibrated("l")  # noqa: E741 -- Khan & Chen's leg length; a public name (--set l=, model files)
    eps: float = _calibrated("eps")
    gamma: float = 5000.0
    mu: float = 0.5
    k_o: float = 50.0
    g_o: float = 4.9
    alpha: float = _calibrated("alpha_two")
    mass_layout: str = "point"
    spring_layout: str = "relative"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, f.name, float(v))
        _validate(self)

    name = "two-link"
    n = 2


@dataclass(frozen=True)
class FourLinkParams:
    """Four-link biped with knees, Khan & Chen, eq. (3); ``q = (shank L, thigh L, thigh R, shank R)``;
    ``m1``, ``l``, ``eps`` left out take the calibrated values.

    >>> p = FourLinkParams(m1=1.36, l=1.0, eps=0.05)
    >>> p.m2, p.b, p.alpha, p.F_n, p.k_o
    (20.0, 0.25, 0.789, 800.0, 250.0)
    """

    m1: float = _calibrated("m1")
    m2: float = 20.0
    l: float = _calibrated("l")  # noqa: E741 -- Khan & Chen's leg length; a public name (--set l=, model files)
    b: float = 0.25
    eps: float = _calibrated("eps")
    gamma: float = 5000.0
    mu: float = 0.5
    F_n: float = 800.0
    k_o: float = 250.0
    g_o: float = 4.9
    alpha: float = 0.789
    mass_layout: str = "point"
    spring_layout: str = "relative"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, f.name, float(v))
        _validate(self)
        if self.mass_layout == "point" and self.b > self.l / 2:
            raise InputError(f"parameter b={self.b!r} must not exceed the thigh length l/2={self.l / 2!r}")

    name = "four-link"
    n = 4


Params = TwoLinkParams | FourLinkParams

MODELS = {"two-link": TwoLinkParams, "four-link": FourLinkParams}


def make_params(model: str, overrides: Mapping[str, Any] | None = None) -> Params:
    """Build the nominal parameters of ``model`` (``"two-link"``/``"four-link"``) with overrides.

    >>> make_params("two-link", {"k_o": 100}).k_o
    100.0
    >>> make_params("three-link")
    Traceback (most recent call last):
    ...
    gaitforge.errors.InputError: unknown model 'three-link' (choose two-link or four-link)
    """
    cls = MODELS.get(model)
    if cls is None:
        raise InputError(f"unknown model {model!r} (choose two-link or four-link)")
    overrides = dict(overrides or {})
    names = {f.name for f in dataclasses.fields(cls)}
    for key in overrides:
        if key not in names:
            raise InputError(f"unknown parameter {key!r} for {model} (known: {', '.join(sorted(names))})")
    return cls(**overrides)


def as_dict(p: Params) -> dict[str, Any]:
    """All fields of ``p`` plus the model name."""
    return {"model": p.name, **dataclasses.asdict(p)}
