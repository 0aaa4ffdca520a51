"""Least-squares calibration of the values the Khan & Chen text lost (Table I).

Unknown: two-link leg mass ``m``, shank mass ``m1``, leg length ``l``, spring compression
``eps`` (``eps l`` in Table I) and the two-link amplitude ``alpha`` (never stated). Fitted to
the paper's own numbers: the four natural frequencies of Table III, ``β_n = 0.61`` and the
two-link minimum input-torque cost 18.79 (Nm)² at μ = 0.5. Six residuals (relative), five
unknowns, solved by ``scipy.optimize.least_squares``. Everything else the package reports
(the optimal frequencies, ``β_o``, the four-link cost, Tables IV–V, the figures) is a
prediction made with these values held fixed.

The fitted values are stored in ``calibration.json`` next to this module (``gaitforge calibrate
--write`` or :func:`write_cache` regenerates it); :mod:`gaitforge.oscillation.calibrated` reads
it for the parameter defaults, and a test reruns the fit and checks the stored file against it.
This module sits downstream of the parameters: it builds parameter objects with every lost
value given explicitly, and nothing upstream imports it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import optimize

from ..errors import SolverError
from .calibrated import CALIBRATION_FILE, KEYS

CACHE = CALIBRATION_FILE

PAPER_TARGETS = {
    "omega_n two-link k_o=50": 9.94,
    "omega_n two-link k_o=100": 13.37,
    "omega_n four-link k_o=250": 13.63,
    "omega_n four-link k_o=500": 18.71,
    "beta_n four-link k_o=250": 0.61,
    "min torque cost two-link k_o=50": 18.79,
}
"""The paper's numbers the fit uses (Table III first row, section V text)."""

UNKNOWNS = KEYS
START = (1.0, 5.0, 1.5, 0.05, 0.7)
BOUNDS = ((0.3, 0.1, 0.05, 0.005, 0.05), (3.0, 50.0, 20.0, 0.3, 1.5))
SAMPLES = 1024
"""Describing-function samples used in the fit (the fit's answer moves < 1e-4 relative from 2048)."""


@dataclass(frozen=True)
class Calibration:
    values: dict
    """``{"l", "m", "m1", "eps", "alpha_two"}``."""
    model: dict
    """The model values at the fitted parameters, keyed like :data:`PAPER_TARGETS`."""
    residuals: dict
    """Relative residuals ``model/paper - 1``."""
    status: str
    nfev: int


def model_values(x, samples: int = SAMPLES) -> dict:
    """The six targets computed from the unknowns ``x`` (order :data:`UNKNOWNS`)."""
    from .natural_oscillation import natural_oscillation
    from .optimal_gait import GaitProblem, cost_curve, stationary_frequency
    from .params import FourLinkParams, TwoLinkParams

    length, m, m1, eps, alpha = (float(v) for v in x)
    out = {}
    for k in (50.0, 100.0):
        p = TwoLinkParams(m=m, l=length, eps=eps, alpha=alpha, k_o=k)
        out[f"omega_n two-link k_o={k:g}"] = natural_oscillation(p, samples=samples).omega_n
        if k == 50.0:
            prob = GaitProblem.of(p)
            w = stationary_frequency(prob, None, samples)
            out["min torque cost two-link k_o=50"] = float(cost_curve(prob, "torque", [w], None, samples)[0])
    for k in (250.0, 500.0):
        nat = natural_oscillation(FourLinkParams(m1=m1, l=length, eps=eps, k_o=k), samples=samples)
        out[f"omega_n four-link k_o={k:g}"] = nat.omega_n
        if k == 250.0:
            out["beta_n four-link k_o=250"] = nat.four_link_beta()
    return out


def _residuals(x, samples):
    vals = model_values(x, samples)
    return np.array([vals[k] / v - 1.0 for k, v in PAPER_TARGETS.items()])


FIXED = {"l": 1.0}
"""Held fixed by default: the targets do not determine ``l`` (see :func:`length_profile`)."""


def fit(fixed: dict | None = None, samples: int = SAMPLES) -> Calibration:
    """Run the least-squares fit (rerunnable; `gaitforge calibrate` runs it).

    ``fixed`` maps unknowns to held values (default :data:`FIXED`, ``l = 1 m``); pass ``{}``
    to fit all five.
    """
    fixed = dict(FIXED if fixed is None else fixed)
    free = [i for i, k in enumerate(UNKNOWNS) if k not in fixed]

    def full(xf):
        x = np.array([fixed.get(k, 0.0) for k in UNKNOWNS])
        x[free] = xf
        return x

    x0 = np.array(START)[free]
    lo, hi = np.array(BOUNDS[0])[free], np.array(BOUNDS[1])[free]
    res = optimize.least_squares(
        lambda xf: _residuals(full(xf), samples), x0, bounds=(lo, hi), x_scale=x0, xtol=1e-12, ftol=1e-12, gtol=1e-12
    )
    if not res.success:
        raise SolverError("calibration least-squares fit failed", status=str(res.message))
    x = full(res.x)
    values = {k: float(v) for k, v in zip(UNKNOWNS, x)}
    model = model_values(x, samples)
    resid = {k: model[k] / v - 1.0 for k, v in PAPER_TARGETS.items()}
    return Calibration(values, model, resid, str(res.message), int(res.nfev))


def length_profile(lengths=(0.8, 0.9, 1.0, 1.1, 1.2), samples: int = SAMPLES) -> list[dict]:
    """Refit the other unknowns at each held ``l``: the sum of squares is flat near 0.9–1.0 m."""
    rows = []
    for L in lengths:
        c = fit({"l": float(L)}, samples)
        res = list(c.residuals.values())
        rows.append({"l": float(L), **{k: v for k, v in c.values.items() if k != "l"},
                     "rms_residual": float(np.sqrt(np.mean(np.square(res)))),
                     "max_abs_residual": float(np.max(np.abs(res)))})
    return rows


def write_cache(cal: Calibration | None = None, path: Path = CACHE) -> Path:
    """Store a fit (rerun if not given) as the package's calibrated defaults."""
    from ..io import write_json

    cal = cal or fit()
    return write_json(path, {"targets": PAPER_TARGETS, "fixed": FIXED, "values": cal.values, "model": cal.model,
                             "residuals": cal.residuals, "status": cal.status, "samples": SAMPLES})


def stored_settings_match(stored: dict) -> bool:
    """Whether a stored calibration record was fitted to the current targets and settings."""
    return (stored.get("targets") == PAPER_TARGETS and stored.get("samples") == SAMPLES
            and stored.get("fixed") == FIXED)


if __name__ == "__main__":  # python -m gaitforge.oscillation.calibration  (refresh the stored file)
    c = fit()
    print(json.dumps({"values": c.values, "residuals": c.residuals, "nfev": c.nfev}, indent=2))
    print(write_cache(c))
