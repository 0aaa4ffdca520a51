"""``gaitforge reproduce``: every reproducible table and figure of both papers, and a report.

Each paper's pipeline is a module here that exposes ``stages() -> list[Stage]``
(:mod:`gaitforge.reproduce.khan_chen`, :mod:`gaitforge.reproduce.hardt`); the runner writes what
each stage returns, atomically, and builds ``report.html``.
"""
