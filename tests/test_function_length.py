"""Functions a reader can hold (issue 26 item 4): no function over MAX_LINES lines in the files
below unless a comment line starting with ``# long:`` (Python) or ``/* long:`` (C) directly above
its definition gives the reason. Python functions are measured by their AST (decorators and
docstring included), C functions from the line of their signature to their closing brace in
column 0 (the FMU sources' style). The test names each offender with its length.

The files are the whole tree's: every .py of the packages below and every .c/.h of the FMU
sources, the master's kernel and robust_core's camera kernel."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60
PY_PACKAGES = ("robust_core", "models", "cosim", "analysis", "verify", "reports", "stages", "robust_cli")


def _sources(folders, exts) -> list[Path]:
    """The committed sources under ``folders``: build outputs (``build/`` folders, never
    committed) are not the tree's."""
    found = (p for f in folders for e in exts for p in ROOT.glob(f"{f}/**/*.{e}"))
    return sorted(p for p in found if "build" not in p.relative_to(ROOT).parts[:-1])


PY_FILES = _sources(PY_PACKAGES, ("py",))
C_FILES = _sources(("models/fmu_src", "cosim", "robust_core"), ("c", "h"))
_C_DEF = re.compile(r"^[A-Za-z_][^;=]*\)\s*\{\s*$")


def long_python_functions(path: Path, root: Path = ROOT) -> list[str]:
    lines = path.read_text().splitlines()
    out = []
    for node in ast.walk(ast.parse("\n".join(lines))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            n = node.end_lineno - first + 1
            if n > MAX_LINES and not _reason_above(lines, first - 1, "#"):
                out.append(f"{path.relative_to(root)}:{node.lineno} {node.name}: {n} lines")
    return out


def long_c_functions(path: Path, root: Path = ROOT) -> list[str]:
    lines = path.read_text().splitlines()
    out, start = [], None
    for i, line in enumerate(lines):
        if start is None and _C_DEF.match(line):
            start = i
        elif start is not None and line.startswith("}"):
            n = i - start + 1
            if n > MAX_LINES and not _reason_above(lines, start, "/*"):
                out.append(f"{path.relative_to(root)}:{start + 1} {lines[start].strip()}: {n} lines")
            start = None
    return out


def _reason_above(lines: list[str], i: int, mark: str) -> bool:
    """A ``long:`` comment in the comment block directly above line index ``i``."""
    j = i - 1
    while j >= 0 and lines[j].lstrip().startswith((mark, "*", "#")):
        if lines[j].lstrip().startswith(f"{mark} long:"):
            return True
        j -= 1
    return False


def test_the_measure_sees_a_long_function_and_its_reason(tmp_path):
    """The measure itself, on made-up files: one line over the limit is found, with its length;
    the same function with a reason above it is not."""
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    p, c = tmp_path / "m.py", tmp_path / "m.c"
    p.write_text(f"def f():\n{body}\n")
    c.write_text("static int f(void) {\n" + "    x++;\n" * (MAX_LINES - 2) + "}\n")
    assert long_python_functions(p, tmp_path) == [f"m.py:1 f: {MAX_LINES + 1} lines"]
    assert long_c_functions(c, tmp_path) == []  # exactly MAX_LINES lines is allowed
    c.write_text("static int f(void) {\n" + "    x++;\n" * (MAX_LINES - 1) + "}\n")
    assert long_c_functions(c, tmp_path) == [f"m.c:1 static int f(void) {{: {MAX_LINES + 1} lines"]
    p.write_text(f"# long: a table\ndef f():\n{body}\n")
    c.write_text("/* long: a table */\nstatic int f(void) {\n" + "    x++;\n" * MAX_LINES + "}\n")
    assert long_python_functions(p, tmp_path) == long_c_functions(c, tmp_path) == []


@pytest.mark.parametrize("path", PY_FILES + C_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_function_over_60_lines_without_its_reason(path):
    assert path.is_file(), path
    found = long_python_functions(path) if path.suffix == ".py" else long_c_functions(path)
    assert not found, "; ".join(found)


def test_the_lists_hold_every_committed_source():
    """The measured files are the tree's, as git knows them (an independent listing): every
    committed .py of the packages and .c/.h of the C folders is measured."""
    import shutil
    import subprocess

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    committed = {ROOT / f for f in out.split()}
    py = {p for p in committed if p.suffix == ".py" and p.relative_to(ROOT).parts[0] in PY_PACKAGES}
    c_dirs = ("models/fmu_src/", "cosim/", "robust_core/")
    c = {p for p in committed if p.suffix in (".c", ".h") and str(p.relative_to(ROOT)).startswith(c_dirs)}
    assert py and c
    assert py <= set(PY_FILES), sorted(str(p) for p in py - set(PY_FILES))
    assert c <= set(C_FILES), sorted(str(p) for p in c - set(C_FILES))
