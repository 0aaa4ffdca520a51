"""Optional C code generation: same numbers as the VM, graceful fallback without a compiler."""

from __future__ import annotations

import numpy as np

from gaitforge.models import five_link
from gaitforge.multibody import casadi_function, codegen


def test_generated_c_matches_the_virtual_machine(tmp_path):
    m = five_link()
    c = codegen.compiled(m, "mass_matrix", directory=tmp_path)
    q = np.array([0.1, 0.2, 0.9, 0.3, -0.4, -0.2, -0.1])
    ref = np.array(casadi_function(m, "mass_matrix")(q))
    if c.compiled:  # the machine has a C compiler: the library must give the same matrix
        assert np.abs(np.array(c(q)) - ref).max() < 1e-13
        again = codegen.compiled(m, "mass_matrix", directory=tmp_path)
        assert again.library == c.library  # cached by content hash
    else:
        assert np.array_equal(np.array(c(q)), ref)


def test_failed_compilation_falls_back_to_the_vm(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    m = five_link()
    c = codegen.compiled(m, "contact_points", directory=tmp_path)
    assert not c.compiled and "failed" in c.message
    q = np.zeros(7)
    assert np.allclose(np.array(c(q)), [[0, -1], [0, -1]])


def test_jacobian_function_matches_complex_step():
    m = five_link()
    f = casadi_function(m, "bias_forces")
    fj = codegen.jacobian_function(f)
    from gaitforge import multibody as mb

    q = np.array([0.1, 0.2, 0.9, 0.3, -0.4, -0.2, -0.1])
    v = np.array([0.5, -0.2, 0.1, 1.0, -0.7, 0.3, 0.2])
    J = np.array(fj(q, v))
    h = 1e-30
    cs = np.column_stack([mb.bias_forces(m, q + 1j * h * e, v).imag / h for e in np.eye(7)]
                         + [mb.bias_forces(m, q, v + 1j * h * e).imag / h for e in np.eye(7)])
    assert np.abs(J - cs).max() < 1e-10
