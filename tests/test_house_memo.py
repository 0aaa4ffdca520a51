"""No hidden global caches: memoisation is a :class:`gaitforge.memo.Memo` owned by its caller.

Parses every module of the package (functions' bodies too) for the ways a module can keep a
store of its own: a ``functools`` memo decorator, a ``global`` statement, or a module-level
container built to be filled later (``OrderedDict()``, ``LRUCache(...)``, ``{}``/``dict()``
assigned to a name that a function then writes into).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import gaitforge

PACKAGE = Path(gaitforge.__file__).parent
MEMO_DECORATORS = {"lru_cache", "cache", "cached"}
"""(``cached_property`` is allowed: derived data of one instance, living as long as it.)"""
STORES = {"OrderedDict", "LRUCache", "TTLCache", "WeakValueDictionary", "WeakKeyDictionary"}


def _decorator_name(node: ast.expr) -> str:
    node = node.func if isinstance(node, ast.Call) else node
    return node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", "")


def _module_stores(tree: ast.Module) -> set[str]:
    names = set()
    for stmt in tree.body:
        if isinstance(stmt, (ast.Assign, ast.AnnAssign)) and stmt.value is not None:
            targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
            v = stmt.value
            empty = isinstance(v, ast.Dict) and not v.keys or (
                isinstance(v, ast.Call) and _decorator_name(v) in STORES | {"dict"} and not v.args)
            if empty or (isinstance(v, ast.Call) and _decorator_name(v) in STORES):
                names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def _written_in_functions(tree: ast.Module, names: set[str]) -> set[str]:
    written = set()
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Store) \
                    and isinstance(node.value, ast.Name) and node.value.id in names:
                written.add(node.value.id)
    return written


def findings(source: str, where: str = "<source>") -> list[str]:
    """Every hidden store in ``source``, one line each."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found += [f"{where}:{node.lineno}: @{_decorator_name(d)} on {node.name}"
                      for d in node.decorator_list if _decorator_name(d) in MEMO_DECORATORS]
        if isinstance(node, ast.Global):
            found.append(f"{where}:{node.lineno}: global {', '.join(node.names)}")
    stores = _module_stores(tree)
    filled = _written_in_functions(tree, stores) | {n for n in stores if "CACHE" in n.upper()}
    # a registration table is filled once at import by decorators: a table of the code, not a memo
    found += [f"{where}: module-level store {n}" for n in sorted(filled) if not n.endswith("_REGISTRY")]
    return found


def test_the_package_keeps_no_store_of_its_own():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += findings(path.read_text(encoding="utf-8"), str(path.relative_to(PACKAGE)))
    assert not found, "\n".join(found)


@pytest.mark.parametrize("source", [
    "from functools import lru_cache\n@lru_cache(maxsize=4)\ndef f(x):\n    return x\n",
    "import functools\n@functools.cache\ndef f(x):\n    return x\n",
    "_SEEN = {}\ndef f(k):\n    _SEEN[k] = 1\n",
    "from collections import OrderedDict\n_NLP_CACHE = OrderedDict()\n",
    "N = 0\ndef f():\n    global N\n    N += 1\n",
])
def test_each_kind_of_hidden_store_is_found(source):
    assert findings(source)


def test_a_registration_table_and_constants_pass():
    assert not findings("_REGISTRY = {}\ndef register(name):\n    def deco(f):\n        _REGISTRY[name] = f\n"
                        "        return f\n    return deco\nLIMITS = {'a': 1}\n")
