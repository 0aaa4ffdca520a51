"""A toy evaluation function for exercising sweeps: the free damped linear oscillator.

Not a gait model. It stands in for one in the sweep engine's tests, in
``benchmarks/bench_study.py`` and in ``docs/sweeps.md``: deterministic, CPU-bound in proportion
to ``t_end`` (a SciPy ODE solve), with a closed-form solution to check it against, and it
raises :class:`~gaitforge.errors.InputError` for a non-physical point so that failure handling
can be shown on real input.
"""

from __future__ import annotations

import math
import time

from scipy.integrate import solve_ivp

from ..errors import InputError

PARAMETERS = ("omega", "zeta")


def damped_oscillator(point: dict[str, float], t_end: float = 10.0, rtol: float = 1e-10,
                      delay: float = 0.0) -> dict[str, float]:
    """Solve x'' + 2 ζ ω x' + ω² x = 0, x(0) = 1, x'(0) = 0 numerically up to ``t_end``.

    Parameters
    ----------
    point : dict
        ``omega`` (rad/s, > 0, default 1) and ``zeta`` (damping ratio, >= 0, default 0.1).
    t_end, rtol : float
        Horizon and relative tolerance of the solve (``t_end`` sets the cost).
    delay : float
        Seconds to sleep first, to make a sweep slow enough to interrupt in a test.

    Returns
    -------
    dict
        ``x`` and ``v`` at ``t_end`` and ``energy`` = (v² + ω² x²)/2 there.

    Examples
    --------
    >>> r = damped_oscillator({"omega": 2.0, "zeta": 0.0}, t_end=math.pi)  # one full period
    >>> round(r["x"], 6), round(r["energy"], 6)
    (1.0, 2.0)
    """
    unknown = sorted(set(point) - set(PARAMETERS))
    if unknown:
        known = ", ".join(PARAMETERS)
        raise InputError(f"damped_oscillator: unknown parameter {unknown[0]!r} (known: {known})")
    omega, zeta = float(point.get("omega", 1.0)), float(point.get("zeta", 0.1))
    if not omega > 0:
        raise InputError(f"damped_oscillator: omega must be > 0, got {omega}")
    if not zeta >= 0:
        raise InputError(f"damped_oscillator: zeta must be >= 0, got {zeta}")
    if delay > 0:
        time.sleep(delay)
    sol = solve_ivp(lambda t, y: (y[1], -2 * zeta * omega * y[1] - omega**2 * y[0]), (0.0, t_end),
                    (1.0, 0.0), method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    x, v = (float(c) for c in sol.y[:, -1])
    return {"x": x, "v": v, "energy": 0.5 * (v * v + omega * omega * x * x), "nfev": int(sol.nfev)}


def damped_oscillator_exact(omega: float, zeta: float, t: float) -> tuple[float, float]:
    """Closed-form (x, v) of the same initial-value problem for 0 <= ζ < 1 (underdamped).

    >>> x, v = damped_oscillator_exact(1.0, 0.0, math.pi)  # half a period
    >>> round(x, 12), round(v, 12) + 0.0
    (-1.0, 0.0)
    """
    wd = omega * math.sqrt(1 - zeta * zeta)
    decay = math.exp(-zeta * omega * t)
    x = decay * (math.cos(wd * t) + zeta * omega / wd * math.sin(wd * t))
    v = -decay * omega * omega / wd * math.sin(wd * t)
    return x, v
