"""An optimal gait with any contact sequence, as closed-loop execution reads it: its phases' knots
with their held contact points, the contact sequence (:mod:`gaitforge.contact_sequence`) that
says what touches down and what is released between phases and how the legs are relabelled at
the end of a step, and the planned numbers execution is measured against.

Read from the JSON ``gaitforge walk --save`` writes for the general walking problem (knots with
their ``"contacts"`` under ``"phases"`` or ``"phase_data"``; Hardt et al., *Obtaining Minimum
Energy Biped Walking Gaits with Symbolic Models and Numerical Optimal Control*, the general
formulation of :mod:`gaitforge.walking.formulation_general`), or built from a five-link
:class:`~.reference.GaitReference` (the paper's single support → heel strike → double support →
liftoff) for comparison with the five-link controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..contact_sequence import ContactSequence, heel_toe, instantaneous_transfer, paper_sequence
from ..errors import InputError
from .reference import GaitReference


@dataclass(frozen=True)
class PlannedPhase:
    """Knots of one planned phase: ``t`` (N + 1,) since the phase's start, ``q``, ``v`` (N + 1, nq),
    ``u`` (N + 1, nu) and the held ``contacts``."""

    name: str
    contacts: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def integral_u2(self) -> float:
        """∫ uᵀu dt over the phase (linear torques between knots, as the collocation)."""
        u0, u1, dt = self.u[:-1], self.u[1:], np.diff(self.t)[:, None]
        return float(np.sum(dt * (u0 * u0 + u0 * u1 + u1 * u1) / 3.0))


@dataclass(frozen=True)
class SequenceGait:
    """A planned gait: its contact sequence, phases and planned step (SI units; ``speed`` in
    m/min, the walking problem's unit; ``impulse`` the liftoff impulse p2 in N·s)."""

    sequence: ContactSequence
    phases: tuple[PlannedPhase, ...]
    step_length: float
    step_time: float
    impulse: float
    cost_per_m: float
    speed: float

    @property
    def integral_u2(self) -> float:
        return sum(p.integral_u2 for p in self.phases)

    @property
    def planned(self) -> dict:
        """The numbers :func:`.measures.measure` compares an execution with."""
        return {
            "cost_per_m": self.cost_per_m,
            "integral_u2": self.integral_u2,
            "speed": self.speed,
            "step_length": self.step_length,
            "step_time": self.step_time,
        }


SEQUENCES: dict[str, Callable[[], ContactSequence]] = {
    "heel-toe": heel_toe,
    "paper": paper_sequence,
    "instantaneous transfer": instantaneous_transfer,
}
"""The walking problem's named sequences (``"sequence"`` in a saved gait) and how to build them."""


def sequence_named(name: str, contacts: list[tuple[str, ...]]) -> ContactSequence:
    """The contact sequence ``name`` of a saved gait, its phases' contacts checked against the
    file's (one line :class:`InputError` if they differ)."""
    if name not in SEQUENCES:
        raise InputError(f"gait file: unknown contact sequence {name!r} (known: {', '.join(SEQUENCES)})")
    seq = SEQUENCES[name]()
    if [p.contacts for p in seq.phases] != contacts:
        raise InputError(
            f"gait file: sequence {name!r} holds {' -> '.join('+'.join(p.contacts) for p in seq.phases)}, "
            f"the knots {' -> '.join('+'.join(c) for c in contacts)}"
        )
    return seq


def _planned_phase(d, i: int) -> PlannedPhase:
    try:
        t, q, v, u = (np.asarray(d[k], float) for k in ("t", "q", "v", "u"))
        contacts = tuple(str(c) for c in d["contacts"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"gait file: phase {i + 1} lacks numeric t, q, v, u or its contacts ({exc})") from None
    n = len(t)
    if n < 3 or any(len(a) != n for a in (q, v, u)) or not all(np.all(np.isfinite(a)) for a in (t, q, v, u)):
        raise InputError(f"gait file: phase {i + 1} needs at least 3 finite knots of equal count")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"gait file: phase {i + 1} has non-increasing knot times")
    return PlannedPhase(str(d.get("name", f"phase {i + 1}")), contacts, t - t[0], q, v, u)


def sequence_gait_from_dict(d: dict) -> SequenceGait:
    """The gait of a ``gaitforge walk --save`` JSON of the general walking problem."""
    if not isinstance(d, dict) or d.get("success") is False:
        raise InputError("gait file: not a solved gait (success is false or no summary)")
    raw = d.get("phase_data", d.get("phases"))
    if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) and "contacts" in p for p in raw):
        raise InputError("gait file: no phases with knots and their contacts")
    phases = tuple(_planned_phase(p, i) for i, p in enumerate(raw))
    seq = sequence_named(str(d.get("sequence", "")), [p.contacts for p in phases])
    try:
        nums = {k: float(d[k]) for k in ("step_length", "step_time", "impulse", "cost_per_m", "speed_m_per_min")}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"gait file: missing or non-numeric summary field ({exc})") from None
    if not all(math.isfinite(x) for x in nums.values()) or nums["step_length"] <= 0:
        raise InputError("gait file: the step length must be a positive finite number")
    return SequenceGait(
        seq, phases, nums["step_length"], nums["step_time"], nums["impulse"], nums["cost_per_m"],
        nums["speed_m_per_min"],
    )


def sequence_gait_from_reference(ref: GaitReference, model) -> SequenceGait:
    """A five-link (or compass) :class:`~.reference.GaitReference` as a :class:`SequenceGait`:
    the paper's sequence with the model's mirror pairs when it has double support, else the
    instantaneous transfer; the torques are the first ``model.nu`` columns (the walking problem
    stores ankle torques after the joint torques, zero without an ankle)."""
    names = set(model.joint_names)
    pairs = tuple((a, b) for a, b in (("h1", "h2"), ("k1", "k2"), ("a1", "a2")) if a in names and b in names)
    double = ref.double is not None
    seq = paper_sequence(coordinates=pairs) if double else instantaneous_transfer(coordinates=pairs)
    knots = [ref.single] + ([ref.double] if ref.double is not None else [])
    phases = tuple(
        PlannedPhase(p.name, p.contacts, k.t - k.t[0], k.q, k.v, k.u[:, : model.nu]) for p, k in zip(seq.phases, knots)
    )
    return SequenceGait(seq, phases, ref.step_length, ref.step_time, ref.impulse, ref.cost_per_m, ref.speed)
