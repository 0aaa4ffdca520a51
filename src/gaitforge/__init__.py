"""gaitforge: natural-oscillation and optimal gaits for biped robots.

Two papers are implemented:

* Khan & Chen, *Natural Oscillation and Optimal Gaits for Humanoid Biped Models* —
  :mod:`gaitforge.oscillation` (describing functions, natural oscillation, optimal
  sinusoidal gaits of two- and four-link bipeds).
* Hardt, Kreutz-Delgado, Helton & von Stryk, *Obtaining Minimum Energy Biped Walking Gaits
  with Symbolic Models and Numerical Optimal Control* — :mod:`gaitforge.multibody`
  (recursive planar multibody dynamics, contact, collision, reduced dynamics) and
  :mod:`gaitforge.walking` (two-phase periodic gaits by direct collocation).

Physics and numerics never import plotting or the command line; presentation lives in
:mod:`gaitforge.plotting` and :mod:`gaitforge.reproduce`, the thin CLI in :mod:`gaitforge.cli`.
"""

__version__ = "0.1.0"
