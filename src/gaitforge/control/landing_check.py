"""The swing foot of an optimum's single support, re-simulated: the independent check of the
walking problem's optional touchdown and clearance bounds (``WalkingBounds.touchdown_speed_min``,
``swing_clearance_min``, ``swing_knee_speed_max``).

The collocation imposes those bounds on its knot variables. Here each single-support interval is
integrated again from its knot state under the knots' torques (linear in time between knots),
with the stance foot held: the dynamics of eq. (1) with the contact forces of eq. (9) of Hardt,
Kreutz-Delgado, Helton & von Stryk, *Obtaining Minimum Energy Biped Walking Gaits with Symbolic
Models and Numerical Optimal Control*. The swing foot's height is read along every interval and
its vertical speed and the swing knee's velocity at the end of the last one, so what is checked
is a motion of the model, not the collocation polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import multibody as mb
from .reference import GaitReference


@dataclass(frozen=True)
class SwingCheck:
    """The re-simulated swing foot of one single support.

    Attributes
    ----------
    tau : ndarray
        Share of single support of each sample (0 at liftoff, 1 at heel strike).
    height : ndarray
        The swing foot's height at the samples (m).
    touchdown_speed : float
        Its downward vertical speed at the end of single support (m/s; positive: descending).
    knee_speed : float
        The swing knee's velocity there (rad/s).
    """

    tau: np.ndarray
    height: np.ndarray
    touchdown_speed: float
    knee_speed: float

    def clearance_ratio(self, height: float, skip: float = 0.05) -> float:
        """Smallest ``height(tau) / (height * 4 tau (1 - tau))`` for ``skip <= tau <= 1 - skip``
        (the profile of ``swing_clearance_min``; 1 means the bound holds everywhere there)."""
        inside = (self.tau >= skip) & (self.tau <= 1 - skip)
        tau = self.tau[inside]
        return float(np.min(self.height[inside] / (height * 4 * tau * (1 - tau))))


def resimulated_swing(ref: GaitReference, model, samples: int = 8, rtol: float = 1e-9) -> SwingCheck:
    """Re-integrate every interval of ``ref``'s single support from its knot (SciPy's DOP853).

    ``samples`` heights are read inside each interval (the knots included).
    """
    from scipy.integrate import solve_ivp

    from ..walking.formulation_full import contact_dynamics

    F = contact_dynamics(model, ("foot1",), 0)
    ph = ref.single
    nq = ph.q.shape[1]
    t0, t1 = float(ph.t[0]), float(ph.t[-1])
    taus: list[float] = []
    heights: list[float] = []
    end = np.concatenate([ph.q[-1], ph.v[-1]])
    for k in range(len(ph.t) - 1):
        ta, tb, ua, ub = ph.t[k], ph.t[k + 1], ph.u[k, :4], ph.u[k + 1, :4]

        def rhs(t, x, ta=ta, tb=tb, ua=ua, ub=ub):
            u = ua + (ub - ua) * (t - ta) / (tb - ta)
            qdd = np.asarray(F(x[:nq], x[nq:], u, [0.0, 0.0])[0]).ravel()
            return np.concatenate([x[nq:], qdd])

        ts = np.linspace(ta, tb, samples)
        sol = solve_ivp(rhs, (ta, tb), np.concatenate([ph.q[k], ph.v[k]]), method="DOP853", t_eval=ts,
                        rtol=rtol, atol=rtol)
        for t, x in zip(sol.t, sol.y.T):
            taus.append((t - t0) / (t1 - t0))
            heights.append(float(mb.contact_points(model, x[:nq])[1, 1]))
        end = sol.y[:, -1]
    vy = float(np.asarray(mb.contact_velocities(model, end[:nq], end[nq:], ["foot2"])).ravel()[1])
    return SwingCheck(np.array(taus), np.array(heights), -vy, float(end[nq + 6]))
