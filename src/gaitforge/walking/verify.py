"""Independent checks of a collocated solution: re-integration interval by interval.

The collocation defects only say that Simpson's rule is satisfied; they do not say that the
cubic is close to the true solution. Here every collocation interval is re-integrated by an
adaptive integrator (tight tolerances) from its collocated start state under the optimised
(linear) control, and the end state is compared with the next knot. A whole single-support
phase cannot be checked this way in one piece: it is open-loop unstable (the torso balances
like an inverted pendulum), so small errors grow by e^(t/0.2 s).

Two integrators, both independent of the collocation (adaptive step and order, error-controlled):

* ``"adams"`` (the default when the right-hand side carries a CasADi Function): SUNDIALS CVODES
  through ``casadi.integrator``, variable-order Adams–Moulton with functional iteration (a
  non-stiff method, like DOP853), one integrator mapped over every interval of a phase. It
  needs no SciPy import, which a walk would otherwise pay for (docs/walking.md, "Performance").
* ``"scipy"``: SciPy's ``solve_ivp`` (DOP853), all intervals stacked into one ODE, or one by one
  for a plain Python right-hand side; kept as the test oracle of the first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

METHODS = ("adams", "scipy")
"""Re-integration routes (module notes)."""


def _solve_ivp():
    """SciPy's ``solve_ivp``, imported on first use: ``scipy.integrate`` takes longer to import
    than a remembered gait takes to load (docs/walking.md, "Cache")."""
    from scipy.integrate import solve_ivp

    return solve_ivp


@dataclass(frozen=True)
class ResimReport:
    """Largest end-of-interval deviation, absolute (state units), per phase and overall."""

    max_error: float
    per_phase: tuple[float, ...]
    worst_phase: int
    worst_interval: int


def interval_integrator(F, n_theta: int = 0, rtol: float = 1e-10, atol: float = 1e-10):
    """A CasADi integrator of one collocation interval mapped onto ``tau`` in [0, 1].

    ``F`` is a CasADi Function ``(x (nx,), u (nu,)[, theta (n_theta,)]) -> x' (nx,)``. The
    returned integrator has state ``x`` and parameters ``P = [u0; u1; h; theta]``
    (``2 nu + 1 + n_theta``): it integrates ``dx/dtau = h F(x, (1 - tau) u0 + tau u1, theta)``
    from ``tau = 0`` to 1 (the control linear in time, as the collocation has it) with CVODES'
    Adams–Moulton method (module notes).
    """
    import casadi as ca

    nx, nu = F.size1_in(0), F.size1_in(1)
    # a compiled (external) F cannot be inlined into SX: it is called from an MX graph
    sym: Any = ca.SX.sym if F.is_a("SXFunction") else ca.MX.sym
    x, tau = sym("x", nx), sym("tau")
    P = sym("P", 2 * nu + 1 + n_theta)
    u = (1 - tau) * P[:nu] + tau * P[nu:2 * nu]
    args = [x, u] + ([P[2 * nu + 1:]] if n_theta else [])
    ode = P[2 * nu] * F(*args)
    opts: dict[str, Any] = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
            "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}
    return ca.integrator("interval", "cvodes", {"x": x, "t": tau, "p": P, "ode": ode}, 0.0, 1.0, opts)


def integrate_intervals(integrator, times: np.ndarray, x: np.ndarray, u: np.ndarray,
                        theta: np.ndarray | Sequence[float] = ()) -> np.ndarray:
    """Max-norm end-state deviation per interval with an :func:`interval_integrator`
    (``times (N+1,)``, ``x (N+1, nx)``, ``u (N+1, nu)``, ``theta`` its extra parameters);
    ``inf`` for every interval when the integration fails."""
    n = len(times) - 1
    extra = np.repeat(np.asarray(theta, float).reshape(-1, 1), n, axis=1)
    P = np.vstack([u[:-1].T, u[1:].T, np.diff(times)[None, :], extra])
    from .collocate import interrupt_guard

    # CasADi turns a Ctrl-C inside CVODES into a RuntimeError: the guard tells it from a failure
    with interrupt_guard() as interrupted:
        try:
            end = np.asarray(integrator.map(n)(x0=x[:-1].T, p=P)["xf"]).T
        except RuntimeError:  # CVODES gave up (too many steps, error test failures)
            if interrupted():
                raise KeyboardInterrupt from None
            return np.full(n, np.inf)
    err = np.max(np.abs(end - x[1:]), axis=1)
    return np.where(np.isfinite(err), err, np.inf)


def reintegrate_intervals(f: Callable[[np.ndarray, np.ndarray], np.ndarray], times: np.ndarray,
                          x: np.ndarray, u: np.ndarray, rtol: float = 1e-10,
                          atol: float = 1e-10, method: str | None = None) -> np.ndarray:
    """Re-integrate each interval ``[t_k, t_{k+1}]`` from ``x[k]`` with ``u`` linear in time.

    Returns the max-norm deviation of the integrated end state from ``x[k + 1]`` per interval.
    ``times`` is ``(N+1,)``, ``x`` ``(N+1, nx)``, ``u`` ``(N+1, nu)``. ``method`` is one of
    :data:`METHODS`; by default ``"adams"`` when ``f`` carries a ``casadi`` attribute (a CasADi
    Function of the same ``(x, u)``), else ``"scipy"``, which integrates all intervals at once
    when that attribute is there (:func:`_reintegrate_batched`) and one by one otherwise.

    >>> import numpy as np
    >>> t = np.linspace(0, 1, 5)
    >>> x = np.column_stack([3*t**2 - 2*t**3, 6*t - 6*t**2])   # exact double-integrator optimum
    >>> u = (6 - 12*t)[:, None]
    >>> err = reintegrate_intervals(lambda x, u: np.array([x[1], u[0]]), t, x, u)
    >>> bool(err.max() < 1e-9)
    True
    """
    times = np.asarray(times, float)
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    batched = getattr(f, "casadi", None)  # the same (x, u) -> x' as a CasADi Function, if attached
    if method is None:
        method = "adams" if batched is not None else "scipy"
    if method not in METHODS:
        raise ValueError(f"unknown re-integration method {method!r} (known: {', '.join(METHODS)})")
    if method == "adams":
        if batched is None:
            raise ValueError("the 'adams' re-integration needs a CasADi right-hand side (f.casadi)")
        return integrate_intervals(interval_integrator(batched, 0, rtol, atol), times, x, u)
    if batched is not None and len(times) > 2:
        return _reintegrate_batched(batched, times, x, u, rtol, atol)
    return _reintegrate_loop(f, times, x, u, rtol, atol)


def _reintegrate_loop(f, times, x, u, rtol, atol):
    """One ``solve_ivp`` (DOP853) per interval, for a plain Python right-hand side."""
    out = np.empty(len(times) - 1)
    for k in range(len(times) - 1):
        t0, t1 = times[k], times[k + 1]
        u0, u1 = u[k], u[k + 1]
        span = t1 - t0

        def rhs(t, y, t0=t0, u0=u0, u1=u1, span=span):
            a = (t - t0) / span if span > 0 else 0.0
            return np.asarray(f(y, (1 - a) * u0 + a * u1), float).reshape(-1)

        sol = _solve_ivp()(rhs, (t0, t1), x[k], method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            out[k] = np.inf
            continue
        out[k] = float(np.max(np.abs(sol.y[:, -1] - x[k + 1])))
    return out


def _reintegrate_batched(F, times, x, u, rtol, atol):
    """All intervals at once: each interval's time mapped onto [0, 1], the N systems stacked
    into one ODE, its right-hand side one vectorised CasADi call (``F.map``) instead of N
    Python-level integrations. The step-size control then holds every interval to the same
    tolerances at once (steps as small as the hardest interval needs), so it is at least as
    accurate as the one-by-one loop."""
    n = len(times) - 1
    nx = x.shape[1]
    spans = np.diff(times)
    Fm = F.map(n)
    U0, U1 = u[:-1].T, u[1:].T

    def rhs(tau, y):
        X = y.reshape(n, nx).T
        d = np.asarray(Fm(X, (1 - tau) * U0 + tau * U1)) * spans
        return d.T.reshape(-1)

    sol = _solve_ivp()(rhs, (0.0, 1.0), x[:-1].reshape(-1), method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        return np.full(n, np.inf)
    end = sol.y[:, -1].reshape(n, nx)
    return np.max(np.abs(end - x[1:]), axis=1)


def report(errors: Sequence[np.ndarray]) -> ResimReport:
    """The :class:`ResimReport` of per-phase interval errors (one array per phase)."""
    per, worst = [], (0, 0, -1.0)
    for i, err in enumerate(errors):
        per.append(float(err.max()) if err.size else 0.0)
        k = int(np.argmax(err)) if err.size else 0
        if err.size and err[k] > worst[2]:
            worst = (i, k, float(err[k]))
    return ResimReport(max(per) if per else 0.0, tuple(per), worst[0], worst[1])


def resimulate(fs: Sequence[Callable], times: Sequence[np.ndarray], xs: Sequence[np.ndarray],
               us: Sequence[np.ndarray], rtol: float = 1e-10, atol: float = 1e-10,
               method: str | None = None) -> ResimReport:
    """Interval-by-interval re-integration of every phase (see module docstring); ``method``
    as in :func:`reintegrate_intervals`."""
    return report([reintegrate_intervals(f, t, x, u, rtol, atol, method) for f, t, x, u in zip(fs, times, xs, us)])
