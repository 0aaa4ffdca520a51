"""The numbers of docs/multibody.md equal what the code computes or declares.

Prose numbers are compared within one unit of their last printed digit (tests/doc_numbers.py);
the SX instruction counts within 5 % (CasADi's graph simplification changes between its
versions). The verification and performance tables are generated
(``tests/multibody/measure_errors.py --write``, ``benchmarks/bench_multibody.py --write-doc``);
the slow check reruns the first and compares it with the page.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from doc_numbers import DocPage, check
from gaitforge import multibody as mb
from gaitforge.models import FiveLinkParameters, five_link, seven_link
from gaitforge.multibody import _backend, codegen
from gaitforge.multibody.reduced import reduced_coordinates

DOC = DocPage("multibody.md")


def test_five_link_description_is_the_model():
    p, m = FiveLinkParameters(), five_link()
    check(DOC.number(r"gravity `model.gravity` \(([\d.]+) m/s²\)"), m.gravity, "gravity")
    com = DOC.number(r"the torso centre is ([\d.]+) m above the hip")
    check(com, m.bodies[0].com[1], "torso centre")
    check(com, p.torso_length / 2, "half the torso")
    for body, link in (("Torso", "torso"), ("thigh", "thigh"), ("shank", "shank")):
        mass, length, radius = DOC.numbers(rf"{body} (\d+) kg/([\d.]+) m/([\d.]+) m")
        check(mass, getattr(p, f"{link}_mass"), f"{link} mass")
        check(length, getattr(p, f"{link}_length"), f"{link} length")
        check(radius, getattr(p, f"{link}_radius"), f"{link} radius")
        a, b = getattr(p, f"{link}_length") / 2, getattr(p, f"{link}_radius")
        inertia = next(bd.inertia for bd in m.bodies if bd.name.startswith(link))
        assert math.isclose(inertia, getattr(p, f"{link}_mass") * (a * a + b * b) / 5)  # I = m (a² + b²)/5
    check(DOC.number(r"total (\d+) kg"), m.total_mass, "total mass")


def test_seven_link_flat_foot_constraints_are_rank_deficient():
    n, rank = DOC.numbers(r"A flat foot held by heel \*and\* toe gives (\d+) constraints of rank (\d+)")
    m = seven_link()
    q = np.random.default_rng(3).uniform(-0.5, 0.5, m.nq)
    J = mb.contact_jacobian(m, q, ("heel1", "toe1"))
    assert J.shape[0] == int(n) and np.linalg.matrix_rank(J) == int(rank)


def test_reduced_coordinates_of_the_five_link():
    single, dof, state = DOC.numbers(r"Single support of the five-link: `ξ = \(([^)]*)\)` \((\d+) DOF, a "
                                     r"(\d+)-dimensional state")
    double, dof2 = DOC.numbers(r"double support: `\(([^)]*)\)` \((\d+) DOF\)")
    names = {"phi": "φ", "theta": "θ"}
    for text, contacts, n in ((single, ("foot1",), dof), (double, ("foot1", "foot2"), dof2)):
        rc = reduced_coordinates(five_link(), contacts)
        assert [s.strip() for s in text.split(",")] == [names.get(c, c) for c in rc.names]
        assert len(rc.names) == int(n)
    assert int(state) == 2 * int(dof)
    rows = DOC.numbers(r"The small Λ⁻¹ systems \((\d) or (\d) rows\)")
    assert [mb.contact_jacobian(five_link(), np.zeros(7), c).shape[0] for c in (("foot1",), ("foot1", "foot2"))] \
        == [int(r) for r in rows]


def _instructions(solve_spd=None):
    if solve_spd is not None:
        _backend._CasadiBackend.solve_spd = staticmethod(solve_spd)
    f = _backend.casadi_function(five_link(), "constrained_dynamics", ("foot1",))
    return f.n_instructions(), codegen.jacobian_function(f).n_instructions()


def test_ltdl_factorisation_halves_the_expressions(monkeypatch):
    ltdl, general, ltdl_jac, general_jac = DOC.numbers(
        r"single support: (\d+) SX instructions instead of (\d+) with `casadi.solve`, its Jacobian (\d+) "
        r"instead of (\d+), with CasADi")
    own = _instructions()
    monkeypatch.setattr(_backend._CasadiBackend, "solve_spd", _backend._CasadiBackend.solve_spd)
    plain = _instructions(lambda A, B, parents=None: ca.solve(A, B))
    monkeypatch.undo()
    for printed, value in zip((ltdl, ltdl_jac, general, general_jac), own + plain):
        assert abs(int(printed) / value - 1) < 0.05, (printed, value)
    assert own[0] < 0.6 * plain[0] and own[1] < 0.6 * plain[1]  # "about half"


@pytest.mark.slow
def test_verification_table_is_what_measure_errors_computes():
    # Round-off maxima depend on BLAS and libm: the page's numbers must be within a factor 10 of
    # this run's, the rest of the table identical. The fast tests assert the bounds themselves.
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import measure_errors

    text = (Path(measure_errors.DOC)).read_text(encoding="utf-8")
    page = measure_errors.BLOCK.search(text).group(2)
    fresh = measure_errors.table(measure_errors.measure())
    number = r"−?\d+(?:\.\d+)?e-\d+|−?\d+\.\d+(?= J)"
    assert re.sub(number, "N", page) == re.sub(number, "N", fresh)
    for a, b in zip(re.findall(number, page), re.findall(number, fresh)):
        x, y = (float(s.replace("−", "-")) for s in (a, b))
        assert abs(y) / 10 <= abs(x) <= 10 * abs(y), (a, b)
