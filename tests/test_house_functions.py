"""Functions stay small: no function or method of the package has more than 60 lines of code.

Counted from ``def`` to the function's last line, less its docstring (the numpydoc blocks the
house style asks for document every parameter, and would otherwise push the documented
functions over); nested functions count inside their parent too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import gaitforge

PACKAGE = Path(gaitforge.__file__).parent
LIMIT = 60


def code_lines(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from ``def`` to the end, less the docstring's."""
    n = fn.end_lineno - fn.lineno + 1
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        n -= first.end_lineno - first.lineno + 1
    return n


def long_functions(source: str, where: str = "<source>", limit: int = LIMIT) -> list[str]:
    return [f"{where}:{node.lineno} {node.name}: {code_lines(node)} lines"
            for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and code_lines(node) > limit]


def test_no_function_is_longer_than_the_limit():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += long_functions(path.read_text(encoding="utf-8"), str(path.relative_to(PACKAGE)))
    assert not found, "\n".join(found)


def test_the_count_leaves_out_only_the_docstring():
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    doc = '    """' + "\n" * 30 + '    """\n'
    assert not long_functions(f"def f():\n{doc}{body[: body.rfind(chr(10))]}\n")  # 60 lines with def
    assert long_functions(f"def f():\n{doc}{body}\n")                            # 61
