"""The separated Hermite–Simpson form's smaller Hessian, as docs/walking.md states it."""

import re
from pathlib import Path

from gaitforge.walking import collocate
from gaitforge.walking.gait import WalkingNLP
from gaitforge.walking.problem import GaitProblem

DOC = Path(__file__).resolve().parents[2] / "docs" / "walking.md"


def _hessian_size(separated: bool, monkeypatch) -> int:
    original = collocate.Transcription.__init__

    def init(self, *a, **kw):
        kw["separated"] = separated
        kw["mapped"] = False  # the symbolic assembly, whose Hessian CasADi generates as one SX Function
        original(self, *a, **kw)

    monkeypatch.setattr(collocate.Transcription, "__init__", init)
    nlp = WalkingNLP(GaitProblem(speed=12.0), (15, 6))
    monkeypatch.setattr(collocate.Transcription, "__init__", original)
    return nlp.tr.solver.get_function("nlp_hess_l").n_instructions()


def test_the_separated_form_has_the_hessian_size_the_docs_give(monkeypatch):
    """The docs' count (in thousands of SX instructions, CasADi's own count for its version) and
    the compressed form's larger one (the midpoint dynamics coupling both knots)."""
    stated = int(re.search(r"Hessian falls from \d+ thousand to (\d+)\s+thousand SX instructions",
                           DOC.read_text().replace("\n", " ")).group(1))
    separated, compressed = _hessian_size(True, monkeypatch), _hessian_size(False, monkeypatch)
    assert round(separated / 1000) == stated
    assert separated < 0.7 * compressed
