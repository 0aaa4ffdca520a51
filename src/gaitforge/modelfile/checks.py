"""Field checks for model files: every failure is one line naming the file, the field and the rule.

A :class:`Source` carries the file name (or ``built-in NAME``) into each message, e.g.
``my_biped.toml: body 'thigh1': mass must be positive, got -7``.

>>> src = Source("my_biped.toml")
>>> src.number(-7, "body 'thigh1'", "mass", positive=True)
Traceback (most recent call last):
...
gaitforge.errors.InputError: my_biped.toml: body 'thigh1': mass must be positive, got -7
>>> src.keys({"mas": 1}, ("mass", "com"), "body 'thigh1'")
Traceback (most recent call last):
...
gaitforge.errors.InputError: my_biped.toml: body 'thigh1': unknown key 'mas' (did you mean 'mass'?)
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, NoReturn

from ..errors import InputError


def show(value: Any, limit: int = 60) -> str:
    """A short printable form of a value from a file (strings quoted, long values cut)."""
    text = repr(value) if isinstance(value, str) else _toml_repr(value)
    text = text.replace("\n", "\\n")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _toml_repr(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_repr(v) if not isinstance(v, str) else repr(v) for v in value) + "]"
    return str(value)


@dataclass(frozen=True)
class Source:
    """Where the description came from: prefixes every message."""

    name: str

    def fail(self, where: str, rule: str) -> NoReturn:
        raise InputError(f"{self.name}: {where}: {rule}" if where else f"{self.name}: {rule}")

    def keys(self, table: Mapping[str, Any], known: Iterable[str], where: str) -> None:
        """Refuse a key that the schema does not know, naming the nearest known one."""
        known = tuple(known)
        for key in table:
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
                hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(known)}"
                self.fail(where, f"unknown key {show(key)} ({hint})")

    def table(self, value: Any, where: str) -> Mapping[str, Any]:
        if not isinstance(value, dict):
            self.fail(where, f"must be a table, got {show(value)}")
        return value

    def require(self, table: Mapping[str, Any], key: str, where: str) -> Any:
        if key not in table:
            self.fail(where, f"{key} is required")
        return table[key]

    def string(self, value: Any, where: str, field: str, choices: Iterable[str] | None = None) -> str:
        if not isinstance(value, str):
            self.fail(where, f"{field} must be a string, got {show(value)}")
        if choices is not None:
            choices = tuple(choices)
            if value not in choices:
                self.fail(where, f"{field} must be one of {', '.join(choices)}, got {show(value)}")
        elif not value.strip():
            self.fail(where, f"{field} must not be empty")
        return value

    def boolean(self, value: Any, where: str, field: str) -> bool:
        if not isinstance(value, bool):
            self.fail(where, f"{field} must be true or false, got {show(value)}")
        return value

    def number(self, value: Any, where: str, field: str, *, positive: bool = False,
               nonnegative: bool = False, unit: str = "") -> float:
        """A finite float (TOML integers accepted), optionally > 0 or >= 0."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"{field} must be a number{unit and ' (' + unit + ')'}, got {show(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer too large for a float
            self.fail(where, f"{field} must be finite, got {show(value)}")
        if not math.isfinite(x):
            self.fail(where, f"{field} must be finite, got {show(value)}")
        if positive and not x > 0:
            self.fail(where, f"{field} must be positive, got {show(value)}")
        if nonnegative and not x >= 0:
            self.fail(where, f"{field} must not be negative, got {show(value)}")
        return x

    def pair(self, value: Any, where: str, field: str) -> tuple[float, float]:
        """Two finite numbers ``[x, y]``."""
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(where, f"{field} must be a pair of numbers [x, y], got {show(value)}")
        return (self.number(value[0], where, f"{field}[0]"), self.number(value[1], where, f"{field}[1]"))
