"""Dead code behind ``__all__``: the name vulture cannot see (issue 26 item 5).

vulture (.ci/run) counts a name listed in a module's ``__all__`` as used, so a function nobody
calls stays hidden once it is exported. This reads the source as a reviewer would: every name a
package module exports must occur, as a whole word, in some other Python file of the tree (the
packages, tests, benchmarks, examples) or a third time in its own module (beside its definition
and its ``__all__`` entry). A word match can only miss dead code (a common name such as ``run``
occurs everywhere), never call live code dead.
"""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robust_core", "models", "cosim", "analysis", "verify", "reports", "stages", "robust_cli")
USERS = PACKAGES + ("tests", "benchmarks", "examples")


def _python_files(dirs) -> list[Path]:
    return [p for d in dirs for p in sorted((ROOT / d).rglob("*.py")) if "build" not in p.relative_to(ROOT).parts]


def _exports(tree: ast.Module) -> list[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return list(ast.literal_eval(node.value))
    return []


def _dead_exports(texts: dict[Path, str], package_files: list[Path]) -> list[str]:
    """``file: name`` of each export of ``package_files`` no text of ``texts`` uses."""
    words = {p: Counter(re.findall(r"\w+", t)) for p, t in texts.items()}
    dead = []
    for path in package_files:
        for name in _exports(ast.parse(texts[path])):
            if words[path][name] <= 2 and not any(name in w for p, w in words.items() if p != path):
                dead.append(f"{path.name}: {name}")
    return dead


def test_every_exported_name_is_used_somewhere():
    texts = {p: p.read_text(encoding="utf-8") for p in _python_files(USERS)}
    dead = _dead_exports(texts, _python_files(PACKAGES))
    assert not dead, "exported but used nowhere (delete it, or use it):\n" + "\n".join(dead)


def test_the_check_names_an_export_nobody_uses():
    """The scan on a made-up tree: a module exporting three names, one called in the module, one
    imported by a test, one used nowhere; only the last is named."""
    mod = (
        '__all__ = ["helper_in_module", "helper_in_test", "helper_nowhere"]\n\n'
        "def helper_in_module():\n    pass\n\n\ndef helper_in_test():\n    pass\n\n\n"
        "def helper_nowhere():\n    helper_in_module()\n"
    )
    texts = {Path("pkg/mod.py"): mod, Path("tests/test_mod.py"): "from pkg.mod import helper_in_test\n"}
    assert _dead_exports(texts, [Path("pkg/mod.py")]) == ["mod.py: helper_nowhere"]
