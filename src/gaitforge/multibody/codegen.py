"""Optional C code generation for the hot functions (CasADi ``CodeGenerator`` + the system C compiler).

Hardt et al. (section 3.2) evaluate their recursive *symbolic* models as generated
code; here CasADi writes C for any of the engine's ``casadi.Function`` s, a C compiler (``cc``,
or ``$CC``) builds a shared library, and ``casadi.external`` loads it. Compilation is optional:
when no compiler is found or it fails, :func:`compile_function` returns the original (virtual
machine) function and says why, so callers never depend on a compiler being present.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from gaitforge.multibody._backend import casadi_function


@dataclass(frozen=True)
class CompiledFunction:
    """A function ready to call: compiled C if ``compiled``, else CasADi's virtual machine."""

    function: ca.Function
    compiled: bool
    library: str | None
    message: str

    def __call__(self, *args):
        return self.function(*args)


def _compiler() -> str | None:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


def default_directory() -> Path:
    """Cache directory for generated code: ``$GAITFORGE_CODEGEN_DIR`` or a per-user temp folder."""
    env = os.environ.get("GAITFORGE_CODEGEN_DIR")
    return Path(env) if env else Path(tempfile.gettempdir()) / f"gaitforge-codegen-{os.getuid()}"


QUICK_FLAGS: tuple[str, ...] = ("-O1",)
"""Compiler flags for large generated functions (an NLP's Hessian, a contact right-hand side):
-O2 takes several times longer to compile them for little gain (docs/walking.md, "Performance")."""


def compile_function(f: ca.Function, directory: str | os.PathLike | None = None,
                     flags: tuple[str, ...] = ("-O2",), with_jacobian: bool = False) -> CompiledFunction:
    """Generate C for ``f``, compile it to a shared library and load it (cached by content).

    The library's file name carries a hash of the function's serialised graph and the flags, so
    a changed model never reuses a stale library. With ``with_jacobian`` the library also holds
    ``f``'s Jacobian (``f.jacobian()``, which ``casadi.external`` finds by its name), for callers
    that ask for first derivatives (a CVODES integrator does, at its construction). Returns the
    VM function when compilation is not possible (``compiled=False`` and the reason in
    ``message``).
    """
    cc = _compiler()
    if cc is None:
        return CompiledFunction(f, False, None, "no C compiler found (set $CC); using the CasADi VM")
    directory = Path(directory) if directory is not None else default_directory()
    key = hashlib.sha1((f.serialize() + " ".join(flags) + (" jac" if with_jacobian else "")).encode()).hexdigest()[:16]
    name = f"{f.name()}_{key}"
    lib = directory / f"{name}.so"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not lib.exists():
            with tempfile.TemporaryDirectory(dir=directory) as tmp:
                cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
                cg.add(f)
                if with_jacobian:
                    cg.add(f.jacobian())
                src = Path(cg.generate(tmp + os.sep))
                tmp_lib = Path(tmp) / lib.name
                res = subprocess.run([cc, *flags, "-shared", "-fPIC", str(src), "-o", str(tmp_lib), "-lm"],
                                     capture_output=True, text=True, timeout=600)
                if res.returncode != 0:
                    first = (res.stderr.strip().splitlines() or ["unknown error"])[0]
                    return CompiledFunction(f, False, None, f"C compilation failed: {first}; using the CasADi VM")
                os.replace(tmp_lib, lib)  # atomic: a half-written library is never loaded
        ext = ca.external(f.name(), str(lib))
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        return CompiledFunction(f, False, None, f"code generation failed: {exc}; using the CasADi VM")
    return CompiledFunction(ext, True, str(lib), f"compiled with {cc} {' '.join(flags)}")


def jacobian_function(f: ca.Function) -> ca.Function:
    """A function of the same inputs returning d(all outputs stacked)/d(all inputs stacked)."""
    ins = [ca.SX.sym(f.name_in(i), f.size_in(i)) for i in range(f.n_in())]
    called = f(*ins)
    outs = called if isinstance(called, tuple) else (called,)
    J = ca.jacobian(ca.vertcat(*[ca.vec(o) for o in outs]), ca.vertcat(*[ca.vec(i) for i in ins]))
    return ca.Function(f"{f.name()}_jac", ins, [J], [f.name_in(i) for i in range(f.n_in())], ["jac"])


def compiled(model, name: str, *static, jacobian: bool = False, directory=None) -> CompiledFunction:
    """Compiled C version of the engine function ``name`` (see :func:`~gaitforge.multibody.casadi_function`).

    ``compiled(five_link(), "constrained_dynamics", ("foot1",))`` gives the single-support
    Contact Algorithm; ``jacobian=True`` its Jacobian with respect to all inputs.
    """
    f = casadi_function(model, name, *static)
    return compile_function(jacobian_function(f) if jacobian else f, directory)
