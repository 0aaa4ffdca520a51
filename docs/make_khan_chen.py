"""Regenerate the generated blocks of docs/khan_chen.md (run from the repo root:
``PYTHONPATH=src python docs/make_khan_chen.py``; ``--check`` only says whether they are current).

The blocks are tables built from stored results: the calibration table of §7 from
``src/gaitforge/oscillation/calibration.json`` (``gaitforge calibrate --write`` refits it). The
prose numbers of the page are checked against the computation by
``tests/oscillation/test_khan_chen_doc.py``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from gaitforge.io import write_text
from gaitforge.oscillation.calibrated import read_calibration
from gaitforge.oscillation.calibration import PAPER_TARGETS

DOC = Path(__file__).resolve().parent / "khan_chen.md"
_SYMBOLS = {"omega_n": "ω_n", "beta_n": "β_n"}


def _label(key: str) -> str:
    """``"omega_n two-link k_o=50"`` -> ``"ω_n two-link, k_o = 50"``."""
    words = key.split()
    words = [_SYMBOLS.get(w, w) for w in words]
    return " ".join(words[:-1]) + ", " + words[-1].replace("=", " = ")


def _decimals(paper: float) -> int:
    text = repr(float(paper))
    return len(text.split(".")[1]) if "." in text else 0


def calibration_table(record: dict) -> str:
    """§7's table: each target, the paper's value, the fitted model's (two more digits than the
    paper prints) and the relative residual."""
    rows = ["| target | paper | model at the fit | residual |", "|---|---|---|---|"]
    for key in PAPER_TARGETS:
        paper, model, resid = record["targets"][key], record["model"][key], record["residuals"][key]
        residual = f"{100 * resid:+.2f} %".replace("-", "−")
        rows.append(f"| {_label(key)} | {paper:g} | {model:.{_decimals(paper) + 2}f} | {residual} |")
    return "\n".join(rows)


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- generated: {re.escape(name)} [^>]*-->\n)(.*?)(\n<!-- end generated -->)", re.S)


def generated_block(text: str, name: str) -> str:
    """The body of the generated block ``name`` in ``text``."""
    m = _pattern(name).search(text)
    if m is None:
        raise ValueError(f"no generated block {name!r} in {DOC.name}")
    return m.group(2)


def blocks() -> dict[str, str]:
    """Every generated block's current content."""
    return {"calibration_table": calibration_table(read_calibration())}


def main(argv: list[str]) -> int:
    text = DOC.read_text(encoding="utf-8")
    new = text
    for name, body in blocks().items():
        generated_block(new, name)  # each block must exist
        new = _pattern(name).sub(lambda m, body=body: m.group(1) + body + m.group(3), new)
    if "--check" in argv:
        print("up to date" if new == text else f"{DOC.name} is stale: run python docs/make_khan_chen.py")
        return 0 if new == text else 1
    if new != text:
        write_text(DOC, new)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
