"""One implementation, two kinds of numbers: NumPy floats and CasADi symbols.

Every algorithm of the engine is written once, on lists of scalars, against a tiny backend
(``sin``, ``cos``, packing scalars into arrays, a symmetric positive definite solve). The public functions dispatch:

* NumPy (or plain Python / ``casadi.DM``) input runs the implementation on Python floats and
  returns ``numpy.ndarray`` s. Complex input is kept complex, so a complex-step derivative of the
  NumPy route is available (used by the benchmark).
* CasADi ``SX`` input runs the same implementation on the symbols, giving ``SX`` expressions;
  ``MX`` input is passed to a ``casadi.Function`` built from ``SX`` symbols by the implementation,
  giving an ``MX`` call node. Nothing is memoised here: a caller that evaluates one function
  many times builds it once with :func:`casadi_function` and keeps it (or keeps it in the
  :class:`gaitforge.memo.Memo` of its computation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from gaitforge.errors import InputError


class _NumpyBackend:
    symbolic = False

    @staticmethod
    def sin(x):
        return math.sin(x) if type(x) is float else np.sin(x)

    @staticmethod
    def cos(x):
        return math.cos(x) if type(x) is float else np.cos(x)

    @staticmethod
    def sqrt(x):
        return math.sqrt(x) if type(x) is float else np.sqrt(x)

    @staticmethod
    def atan2(y, x):
        return math.atan2(y, x) if type(y) is float and type(x) is float else np.arctan2(y, x)

    @staticmethod
    def vector(items):
        return np.array(items)

    @staticmethod
    def matrix(rows, ncols=None):
        if len(rows) == 0:
            return np.zeros((0, ncols or 0))
        return np.array(rows)

    @staticmethod
    def solve(A, B):
        return np.linalg.solve(A, B)

    @staticmethod
    def solve_spd(A, B, parents=None):
        return np.linalg.solve(A, B)

    @staticmethod
    def mtimes(A, B):
        return A @ B

    @staticmethod
    def transpose(A):
        return A.T

    @staticmethod
    def hstack(blocks):
        return np.column_stack(blocks)

    @staticmethod
    def tolist(x):
        return list(np.asarray(x).ravel())

    @staticmethod
    def dot(a, b):
        return a @ b


class _CasadiBackend:
    symbolic = True
    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    sqrt = staticmethod(ca.sqrt)
    atan2 = staticmethod(ca.atan2)

    @staticmethod
    def vector(items):
        return ca.vertcat(*items) if items else ca.SX(0, 1)

    @staticmethod
    def matrix(rows, ncols=None):
        if len(rows) == 0:
            return ca.SX(0, ncols or 0)
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def solve(A, B):
        return ca.solve(A, B)

    @staticmethod
    def solve_spd(A, B, parents=None):
        return ltdl_solve(A, B, parents)

    @staticmethod
    def mtimes(A, B):
        return ca.mtimes(A, B)

    @staticmethod
    def transpose(A):
        return A.T

    @staticmethod
    def hstack(blocks):
        return ca.horzcat(*blocks)

    @staticmethod
    def tolist(x):
        return [x[i] for i in range(x.numel())]

    @staticmethod
    def dot(a, b):
        return ca.dot(a, b)


def ltdl_solve(A, B, parents=None):
    """Solve A X = B for symmetric positive definite A by the sparse factorisation A = L^T D L.

    ``parents[i] < i`` is the parent of coordinate i in a tree such that A[i, j] = 0 unless
    one is an ancestor of the other (the mass matrix of a kinematic tree; Featherstone's
    LTDL, *Rigid Body Dynamics Algorithms*, sec. 6.5). ``None`` means a chain (dense A). On
    symbols this gives far smaller expressions than a general symbolic QR.
    """
    n = A.shape[0]
    lam = list(range(-1, n - 1)) if parents is None else list(parents)
    H = [[A[i, j] for j in range(n)] for i in range(n)]
    for k in range(n - 1, -1, -1):
        i = lam[k]
        while i >= 0:
            a = H[k][i] / H[k][k]
            j = i
            while j >= 0:
                H[i][j] = H[i][j] - a * H[k][j]
                j = lam[j]
            H[k][i] = a
            i = lam[i]
    cols = []
    for c in range(B.shape[1]):
        x = [B[i, c] for i in range(n)]
        for i in range(n - 1, -1, -1):  # solve L^T y = b
            j = lam[i]
            while j >= 0:
                x[j] = x[j] - H[i][j] * x[i]
                j = lam[j]
        for i in range(n):  # solve D z = y
            x[i] = x[i] / H[i][i]
        for i in range(n):  # solve L x = z
            j = lam[i]
            while j >= 0:
                x[i] = x[i] - H[i][j] * x[j]
                j = lam[j]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


NUMPY = _NumpyBackend()
CASADI = _CasadiBackend()


@dataclass(frozen=True)
class Signature:
    """Sizes of a registered implementation's array inputs (as functions of model and statics)."""

    inputs: tuple[str, ...]
    sizes: Callable
    outputs: tuple[str, ...]


_REGISTRY: dict[str, tuple[Callable, Signature]] = {}


def register(name: str, inputs: tuple[str, ...], sizes: Callable, outputs: tuple[str, ...]):
    """Decorator registering ``impl(B, model, *static, *inputs)`` under ``name``.

    ``sizes(model, *static)`` returns the length of each input vector.
    """

    def deco(fn):
        _REGISTRY[name] = (fn, Signature(inputs, sizes, outputs))
        return fn

    return deco


def _is_symbolic(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX))


def _numeric_vector(x, n: int, what: str, fname: str) -> list:
    if isinstance(x, ca.DM):
        x = np.array(x)
    arr = np.asarray(x)
    if arr.dtype == object:
        raise InputError(f"{fname}: {what} must be numeric or a CasADi SX/MX vector")
    arr = arr.astype(complex if np.iscomplexobj(arr) else float).ravel()
    if arr.size != n:
        raise InputError(f"{fname}: {what} must have {n} entries, got {arr.size}")
    return arr.tolist()


def _symbolic_vector(x, n: int, kind, what: str, fname: str):
    if _is_symbolic(x):
        if x.numel() != n:
            raise InputError(f"{fname}: {what} must have {n} entries, got {x.numel()}")
        if not isinstance(x, kind):
            raise InputError(f"{fname}: cannot mix SX and MX inputs")
        return ca.reshape(x, n, 1)
    return kind(np.asarray(_numeric_vector(x, n, what, fname), dtype=float))


def evaluate(model, name: str, static: tuple, *args):
    """Run implementation ``name`` on NumPy numbers, on SX symbols, or (MX) through its CasADi Function."""
    impl, sig = _REGISTRY[name]
    sizes = sig.sizes(model, *static)
    if any(_is_symbolic(a) for a in args):
        kind = ca.MX if any(isinstance(a, ca.MX) for a in args) else ca.SX
        cargs = [_symbolic_vector(a, n, kind, w, name) for a, n, w in zip(args, sizes, sig.inputs)]
        if kind is ca.MX:
            return casadi_function(model, name, *static)(*cargs)
        outs = _traced(impl, model, static, cargs)
        return outs[0] if len(outs) == 1 else tuple(outs)
    nargs = [_numeric_vector(a, n, w, name) for a, n, w in zip(args, sizes, sig.inputs)]
    return impl(NUMPY, model, *static, *nargs)


def _traced(impl, model, static: tuple, syms: list) -> list:
    """The implementation's outputs on SX column vectors ``syms``, each as an SX."""
    out = impl(CASADI, model, *static, *[CASADI.tolist(s) for s in syms])
    outs = list(out) if isinstance(out, tuple) else [out]
    return [o if isinstance(o, ca.SX) else ca.SX(o) for o in outs]


def casadi_function(model, name: str, *static) -> ca.Function:
    """The ``casadi.Function`` (SX graph) of implementation ``name`` for ``model``.

    Built afresh on every call (milliseconds for the five-link): a caller evaluating it often
    keeps the result. Inputs are the column vectors named in the implementation's signature;
    outputs as the NumPy route, with vectors as columns.

    >>> from gaitforge.models import five_link
    >>> f = casadi_function(five_link(), "mass_matrix")
    >>> f.name_in(), f.size_out(0)
    (['q'], (7, 7))
    """
    if name not in _REGISTRY:
        raise InputError(f"unknown multibody function {name!r} (known: {', '.join(sorted(_REGISTRY))})")
    impl, sig = _REGISTRY[name]
    sizes = sig.sizes(model, *static)
    syms = [ca.SX.sym(w, n) for w, n in zip(sig.inputs, sizes)]
    return ca.Function(name, syms, _traced(impl, model, static, syms), list(sig.inputs), list(sig.outputs))


def as_contacts(model, contacts) -> tuple[str, ...]:
    """Normalise a contact selection (a name or a sequence of names) and check every name."""
    if isinstance(contacts, str):
        contacts = (contacts,)
    contacts = tuple(contacts)
    for c in contacts:
        model.contact(c)
    if len(set(contacts)) != len(contacts):
        raise InputError(f"contact points listed twice in {contacts!r}")
    return contacts


def generalized_forces(model, tau, fname: str):
    """Accept generalised forces (nq) or actuator torques (nu, mapped through S)."""
    n = tau.numel() if _is_symbolic(tau) else np.asarray(tau).size
    if n == model.nq:
        return tau
    if n == model.nu:
        S = model.actuation
        if _is_symbolic(tau):
            return ca.mtimes(type(tau)(S), ca.reshape(tau, n, 1))
        return S @ np.asarray(tau, dtype=complex if np.iscomplexobj(tau) else float).ravel()
    raise InputError(f"{fname}: tau must have nq={model.nq} (generalised forces) or nu={model.nu} "
                     f"(actuator torques) entries, got {n}")
