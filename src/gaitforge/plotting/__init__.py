"""Presentation: matplotlib figures and animations.

Nothing in :mod:`gaitforge.oscillation`, :mod:`gaitforge.multibody` or
:mod:`gaitforge.walking` imports this package; it only consumes their results.
Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot global state), so they
are safe to build in worker processes and on machines without a display.
"""
