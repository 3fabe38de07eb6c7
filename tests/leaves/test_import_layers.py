"""The package's shape: the layers contract holds, and no module imports itself back in a circle."""

import ast
import io
import subprocess
import sys
import tokenize
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[2]


def import_circles(package="helpers"):
    """Strongly connected groups (of two or more modules) of the import graph, imports inside
    functions included (grimp records every import statement)."""
    graph = grimp.build_graph(package, include_external_packages=False)
    edges = {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while not group or group[-1] != v:
                group.append(stack.pop())
                on_stack.discard(group[-1])
            if len(group) > 1:
                groups.append(sorted(group))

    for module in sorted(edges):
        if module not in index:
            visit(module)
    return groups


def test_helpers_has_no_import_circles():
    assert import_circles() == []


def test_the_circle_finder_sees_a_circle_through_a_function_level_import(tmp_path, monkeypatch):
    pkg = tmp_path / "circular"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from circular import b\n")
    (pkg / "b.py").write_text("def f():\n    from circular import a\n    return a\n")
    (pkg / "c.py").write_text("from circular import a\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert import_circles("circular") == [["circular.a", "circular.b"]]


@pytest.mark.slow  # a subprocess (make check runs lint-imports itself)
def test_the_layers_contract_is_kept():
    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run([str(lint)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-2000:]


def code_lines(source):
    """The lines of ``source`` that hold code: blank lines, comments and docstrings are not counted,
    so a module is measured by what it holds, not by how it is documented or how the formatter wraps it."""
    tree = ast.parse(source)
    docs = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            first = body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                docs.update(range(first.lineno, first.end_lineno + 1))
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER}
    lines = set()
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type not in skip:
            lines.update(range(token.start[0], token.end[0] + 1))
    return len(lines - docs)


def test_code_lines_count_code_only():
    source = '"""Module."""\n\n# a comment\ndef f(x):\n    """Doc\n    string."""\n    return (\n        x\n    )\n'
    assert code_lines(source) == 4  # def, return, x, )


def test_no_module_holds_over_400_lines_of_code():
    long = {
        p.relative_to(ROOT).as_posix(): n
        for p in (ROOT / "helpers").rglob("*.py")
        if (n := code_lines(p.read_text())) > 400
    }
    assert not long, f"split these modules by what they hold: {long}"
