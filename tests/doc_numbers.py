"""Read the numbers a docs page prints, for the tests that compare them with the computation.

A number is found by a regular expression over the page with its whitespace collapsed (prose
wraps lines anywhere), so a reworded sentence fails loudly: update the page and its test
together. A printed number agrees with a computed one when they differ by at most one unit
of its last printed digit: half a unit is the rounding of printing, the other half absorbs
last-digit differences between platforms (BLAS, libm) in the iterative computations.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def docs_script(name: str):
    """The docs generator ``docs/<name>.py`` loaded as a module (its functions and constants)."""
    spec = importlib.util.spec_from_file_location(name.replace("/", "."), DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class DocPage:
    """One Markdown page of ``docs/``, whitespace collapsed."""

    def __init__(self, name: str):
        self.name = name
        self.text = " ".join((DOCS / name).read_text(encoding="utf-8").split())

    def numbers(self, pattern: str) -> tuple[str, ...]:
        """The groups of the first match of ``pattern`` (each a printed number), as strings."""
        m = re.search(pattern, self.text)
        assert m, f"docs/{self.name} no longer says {pattern!r}: update the page and this test together"
        return tuple(g.replace("−", "-") for g in m.groups())

    def number(self, pattern: str) -> str:
        (only,) = self.numbers(pattern)
        return only


def unit_of_last_digit(printed: str) -> float:
    """``0.01`` for ``"0.46"``, ``1`` for ``"36"``, ``1e-14`` for ``"1.4e-14"``."""
    mantissa, _, exponent = printed.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (int(exponent or 0) - decimals)


def agrees(printed: str, value: float, units: float = 1.0) -> bool:
    """``printed`` equals ``value`` within ``units`` units of its last printed digit."""
    return abs(float(printed) - float(value)) <= units * unit_of_last_digit(printed) * (1 + 1e-9)


def check(printed: str, value: float, what: str, units: float = 1.0) -> None:
    """Assert :func:`agrees`, naming the quantity and both values when it fails."""
    assert agrees(printed, value, units), f"{what}: the doc prints {printed}, the code computes {value:.6g}"
