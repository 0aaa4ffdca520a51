"""A small TOML writer for the tables of a model file (the standard library only reads TOML).

Writes the value types a model file uses: strings, booleans, integers, floats (in Python's
shortest round-trip form, so a float read back is the same float), arrays of these, and inline
tables. Tables and arrays of tables are assembled by :mod:`gaitforge.modelfile.dump`, which
adds unit comments; :func:`format_value` and :func:`format_key` keep every line valid TOML
(TOML v1.0.0, section "String": control characters and ``"``/``\\`` escaped).

>>> format_value([0.0, -0.5])
'[0.0, -0.5]'
>>> format_value({"length": 0.5, "radius": 0.07})
'{ length = 0.5, radius = 0.07 }'
>>> format_key("h1"), format_key("my joint")
('h1', '"my joint"')
"""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def format_string(text: str) -> str:
    """A TOML basic string: ``"`` and ``\\`` escaped, control characters as ``\\uXXXX``.

    >>> format_string('a "b"\\n')
    '"a \\\\"b\\\\"\\\\n"'
    """
    out = ['"']
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def format_key(key: str) -> str:
    """A bare key when TOML allows one, else a quoted key."""
    return key if _BARE_KEY.match(key) else format_string(key)


def format_float(x: float) -> str:
    """Shortest round-trip form, always recognisably a float (``5.0``, ``1e-05``, ``inf``)."""
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def format_value(value: Any) -> str:
    """One TOML value (no tables of tables: those are written as sections)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return format_float(value)
    if isinstance(value, str):
        return format_string(value)
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        return "{ " + ", ".join(f"{format_key(k)} = {format_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML: {value!r}")


def key_value(key: str, value: Any, comment: str | None = None, width: int = 0) -> str:
    """``key = value`` with an optional trailing ``# comment``."""
    line = f"{format_key(key)} = {format_value(value)}"
    if comment:
        line = f"{line.ljust(width)}  # {comment}"
    return line


def dumps(doc: Mapping[str, Any]) -> str:
    """A whole document: top-level values, then ``[table]`` sections (sub-tables inline) and
    ``[[array]]`` sections for lists of tables.

    >>> print(dumps({"model": {"name": "a"}, "body": [{"mass": 1.0}, {"mass": 2.0}]}), end="")
    [model]
    name = "a"
    <BLANKLINE>
    [[body]]
    mass = 1.0
    <BLANKLINE>
    [[body]]
    mass = 2.0
    """
    head, sections = [], []
    for key, value in doc.items():
        if isinstance(value, Mapping):
            sections.append(f"[{format_key(key)}]")
            sections += [key_value(k, v) for k, v in value.items()]
            sections.append("")
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, Mapping) for v in value):
            for item in value:
                sections.append(f"[[{format_key(key)}]]")
                sections += [key_value(k, v) for k, v in item.items()]
                sections.append("")
        else:
            head.append(key_value(key, value))
    lines = head + ([""] if head and sections else []) + sections
    return "\n".join(lines).rstrip("\n") + "\n"
