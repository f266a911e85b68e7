"""No function of the code or the tests is over MAX_LINES lines without a reason said in it (issue 16).

A function's length runs from its ``def`` line to its last line (decorators not counted).
A longer one passes when a comment containing ``long:`` stands between its ``def`` line and
its first statement after the docstring, saying why it reads better whole, e.g.
``# long: an argparse table, read top to bottom``.
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("skillbank", "assets", "pipelines", "benchmarks", "tests")
MAX_LINES = 60
MARKER = "long:"


def _sources() -> list[Path]:
    return sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def _first_statement(node: ast.FunctionDef | ast.AsyncFunctionDef) -> ast.stmt:
    """The first statement of the body after the docstring (the docstring when it is all)."""
    body = node.body
    has_docstring = isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
    return body[1] if has_docstring and len(body) > 1 else body[0]


def too_long(source: str) -> list[str]:
    """``name (n lines, line k)`` of every function over MAX_LINES lines without a reason."""
    comments = {
        token.start[0]: token.string
        for token in tokenize.generate_tokens(io.StringIO(source).readline)
        if token.type == tokenize.COMMENT
    }
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        assert node.end_lineno is not None
        lines = node.end_lineno - node.lineno + 1
        if lines <= MAX_LINES:
            continue
        head = range(node.lineno, _first_statement(node).lineno + 1)
        if not any(MARKER in comments.get(line, "") for line in head):
            out.append(f"{node.name} ({lines} lines, line {node.lineno})")
    return out


@pytest.mark.parametrize("path", _sources(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_long_function_without_a_reason(path: Path) -> None:
    found = too_long(path.read_text())
    assert not found, (
        f"{path.relative_to(ROOT)}: over {MAX_LINES} lines: {', '.join(found)}; split it, "
        f"or say why it is better whole in a '# {MARKER} ...' comment at its top"
    )


def test_the_check_sees_a_reason_only_at_the_top() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_LINES))
    assert too_long(f"def f():\n{body}") == [f"f ({MAX_LINES + 1} lines, line 1)"]
    assert too_long(f"def f():\n    '''Doc.'''\n    # long: a table\n{body}") == []
    assert too_long(f"def f():  # long: a table\n{body}") == []
    assert too_long(f"def f():\n{body}    # long: too late\n") != []
    exactly = "".join(f"    x{i} = {i}\n" for i in range(MAX_LINES - 1))
    assert too_long(f"def f():\n{exactly}") == []  # MAX_LINES lines: not over
