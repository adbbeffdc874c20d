"""The layer map of ARCHITECTURE.md, enforced (issue 26, item 3): imports point down only, no
import cycle, and the few imports the map forbids whatever the layers.

Every import of the repository's packages is read with ``ast`` as a reviewer reads it: module-
level and function-level alike, ``from . import x`` resolved to the module it names. The map is
ARCHITECTURE.md's ```layers blocks (one per level: the packages, then inside robust_core; top
line the highest layer; names on one line are one layer and independent of each other) and its
```forbidden-imports block. An offence is named as ``file:line: a imports b (layer x above y)``.

The checker is itself tested on a small tree written here, with offences known by construction,
so a checker that finds nothing cannot pass for a clean repository.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

ALLOWED: dict[tuple[str, str], str] = {}
"""Imports that break the map, each with the reason it stays for now. The test fails when one of
them is gone (then it leaves this list too)."""


@dataclass(frozen=True)
class Import:
    importer: str
    imported: str
    file: Path
    line: int

    def where(self, root: Path) -> str:
        return f"{self.file.relative_to(root)}:{self.line}: {self.importer} imports {self.imported}"


@dataclass(frozen=True)
class Forbidden:
    importer: str
    imported: str
    allowed: tuple[str, ...]
    why: str


# ---------------------------------------------------------------------------------------------
# the map


def _blocks(text: str, kind: str) -> list[list[str]]:
    """The lines (comments and blanks dropped) of every fenced block tagged ``kind``."""
    out = []
    for body in re.findall(rf"^```{re.escape(kind)}[ \t]*\n(.*?)^```", text, flags=re.S | re.M):
        out.append([ln.split("#", 1)[0].strip() for ln in body.splitlines() if ln.split("#", 1)[0].strip()])
    return out


def parse_layers(text: str) -> list[dict[str, int]]:
    """One map per ```layers block: name -> layer (the block's first line is the highest)."""
    maps = []
    for lines in _blocks(text, "layers"):
        names = [ln.split() for ln in lines]
        maps.append({n: len(names) - i for i, row in enumerate(names) for n in row})
    if not maps:
        raise AssertionError("ARCHITECTURE.md has no ```layers block")
    return maps


def parse_forbidden(text: str) -> list[Forbidden]:
    """``importer -> imported [except a b ...] : why`` lines of the ```forbidden-imports block."""
    out = []
    for lines in _blocks(text, "forbidden-imports"):
        for ln in lines:
            m = re.fullmatch(r"(\S+)\s*->\s*(\S+)(?:\s+except\s+([^:]+?))?\s*:\s*(.+)", ln)
            if not m:
                raise AssertionError(f"ARCHITECTURE.md forbidden-imports: cannot read {ln!r}")
            out.append(Forbidden(m[1], m[2], tuple((m[3] or "").split()), m[4]))
    return out


def covers(name: str, module: str) -> bool:
    """Whether the map's dotted ``name`` covers ``module`` (itself or anything under it)."""
    return module == name or module.startswith(name + ".")


def entry(layer_map: dict[str, int], module: str) -> str | None:
    """The most specific name of ``layer_map`` covering ``module``."""
    found = [n for n in layer_map if covers(n, module)]
    return max(found, key=len) if found else None


# ---------------------------------------------------------------------------------------------
# the imports


def packages(root: Path) -> list[str]:
    """The repository's top-level Python packages (folders with an __init__.py)."""
    return sorted(p.parent.name for p in root.glob("*/__init__.py"))


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every .py of the packages."""
    out = {}
    for pkg in packages(root):
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def _resolve(name: str, mods: dict[str, Path]) -> str:
    """The most specific module of ``mods`` that ``name`` (a module or a name in one) is."""
    parts = name.split(".")
    while parts and ".".join(parts) not in mods:
        parts.pop()
    return ".".join(parts) if parts else name


def imports(root: Path) -> list[Import]:
    """Every import between the repository's modules (module and function level)."""
    mods = modules(root)
    tops = set(packages(root))
    out = []
    for mod, f in mods.items():
        package = mod.split(".") if f.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package[: len(package) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            for t in targets:
                if t.split(".")[0] in tops:
                    target = _resolve(t, mods)
                    if target != mod:
                        out.append(Import(mod, target, f, node.lineno))
    return sorted(set(out), key=lambda i: (str(i.file), i.line, i.imported))


# ---------------------------------------------------------------------------------------------
# the checks


def layer_offences(found: list[Import], maps: list[dict[str, int]], root: Path) -> list[str]:
    """Every import that does not point down, in any map where both sides have a place."""
    out = []
    for imp in found:
        for layer_map in maps:
            a, b = entry(layer_map, imp.importer), entry(layer_map, imp.imported)
            if a is None or b is None or a == b:
                continue
            la, lb = layer_map[a], layer_map[b]
            if la == lb:
                out.append(f"{imp.where(root)} ({a} and {b} are both layer {la}: independent)")
            elif la < lb:
                out.append(f"{imp.where(root)} (layer {lb} {b} above layer {la} {a})")
    return out


def unmapped(mods: dict[str, Path], maps: list[dict[str, int]]) -> list[str]:
    """Modules without a place: none in the first map, or, inside a name that a later map
    splits (robust_core), none in that map."""
    out = []
    for mod in mods:
        if entry(maps[0], mod) is None:
            out.append(f"{mod}: in no layer of the packages' map")
            continue
        for inner in maps[1:]:
            split = {n.split(".")[0] for n in inner}
            if mod.split(".")[0] in split and mod not in split and entry(inner, mod) is None:
                out.append(f"{mod}: in no layer of the {'/'.join(sorted(split))} map")
    return out


def forbidden_offences(found: list[Import], rules: list[Forbidden], root: Path) -> list[str]:
    out = []
    for imp in found:
        for r in rules:
            if (
                covers(r.importer, imp.importer)
                and covers(r.imported, imp.imported)
                and not any(covers(a, imp.importer) for a in r.allowed)
            ):
                out.append(f"{imp.where(root)} (forbidden: {r.why})")
    return out


def cycles(found: list[Import], root: Path) -> list[str]:
    """Every import cycle between modules (strongly connected components, Tarjan), each named
    with one import per step."""
    graph: dict[str, dict[str, Import]] = {}
    for imp in found:
        graph.setdefault(imp.importer, {}).setdefault(imp.imported, imp)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for comp in comps:
        members = set(comp)
        steps = [imp.where(root) for v in comp for w, imp in graph[v].items() if w in members]
        out.append(f"cycle {' <-> '.join(comp)}: " + "; ".join(steps))
    return out


# ---------------------------------------------------------------------------------------------
# the repository


@pytest.fixture(scope="module")
def repo():
    text = (ROOT / "ARCHITECTURE.md").read_text()
    return imports(ROOT), parse_layers(text), parse_forbidden(text)


def _not_allowed(offences: list[str], found: list[Import]) -> list[str]:
    allowed = {i.where(ROOT) for i in found if (i.importer, i.imported) in ALLOWED}
    return [o for o in offences if not any(o.startswith(a + " (") for a in allowed)]


def test_every_module_has_a_layer(repo):
    _, maps, _ = repo
    assert unmapped(modules(ROOT), maps) == []


def test_imports_point_down_only(repo):
    found, maps, _ = repo
    assert _not_allowed(layer_offences(found, maps, ROOT), found) == []


def test_no_forbidden_import(repo):
    found, _, rules = repo
    assert rules, "ARCHITECTURE.md has no forbidden-imports rules"
    assert _not_allowed(forbidden_offences(found, rules, ROOT), found) == []


def test_no_import_cycle(repo):
    found, _, _ = repo
    assert cycles(found, ROOT) == []


def test_every_allowed_break_still_exists(repo):
    found, maps, rules = repo
    offending = {
        (i.importer, i.imported)
        for i in found
        if layer_offences([i], maps, ROOT) or forbidden_offences([i], rules, ROOT)
    }
    assert sorted(set(ALLOWED) - offending) == []


def test_the_map_holds_the_packages_in_the_order_the_architecture_states(repo):
    # independent of the parser: the order written in ARCHITECTURE.md's prose and the README
    _, maps, _ = repo
    top = maps[0]
    for low, high in [
        ("robust_core", "models"),
        ("models", "analysis"),
        ("models", "cosim"),
        ("cosim", "verify"),
        ("analysis", "verify"),
        ("verify", "reports"),
        ("reports", "stages"),
        ("stages", "robust_cli"),
    ]:
        assert top[low] < top[high], (low, high)
    assert top["analysis"] == top["cosim"]
    assert set(top) == set(packages(ROOT))


# ---------------------------------------------------------------------------------------------
# the checker on a tree whose offences are known


MAP = """
```layers
top
mid other
low
```

```forbidden-imports
top -> low.build except top.api : only the api builds
```
"""


def _tree(tmp_path: Path) -> Path:
    files = {
        "low/__init__.py": "",
        "low/build.py": "",
        "low/base.py": "def f():\n    from mid import thing  # line 2: up\n",
        "mid/__init__.py": "",
        "mid/thing.py": "from low import build\nfrom . import helper\n",
        "mid/helper.py": "import mid.thing\n",
        "other/__init__.py": "from mid.thing import x\n",
        "top/__init__.py": "",
        "top/api.py": "from low.build import y\n",
        "top/run.py": "import os\n\n\ndef g():\n    from low.build import z\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return tmp_path


def test_the_checker_names_each_offence_of_a_known_tree(tmp_path):
    root = _tree(tmp_path)
    found = imports(root)
    assert [i.imported for i in found if i.importer == "top.run"] == ["low.build"]  # os is not ours
    assert layer_offences(found, parse_layers(MAP), root) == [
        "low/base.py:2: low.base imports mid.thing (layer 2 mid above layer 1 low)",
        "other/__init__.py:1: other imports mid.thing (other and mid are both layer 2: independent)",
    ]
    assert forbidden_offences(found, parse_forbidden(MAP), root) == [
        "top/run.py:5: top.run imports low.build (forbidden: only the api builds)"
    ]
    assert cycles(found, root) == [
        "cycle mid.helper <-> mid.thing: mid/helper.py:1: mid.helper imports mid.thing; "
        "mid/thing.py:2: mid.thing imports mid.helper"
    ]
    assert unmapped(modules(root), parse_layers(MAP)) == []
    assert unmapped(modules(root), parse_layers(MAP.replace("mid other", "mid"))) == [
        "other: in no layer of the packages' map"
    ]


# ---------------------------------------------------------------------------------------------
# C: the FMUs' models and their glue (models/fmu_src), one way


FMU_SRC = ROOT / "models" / "fmu_src"
GLUE_FILES = ("cosimulation.c", "fmi2Functions.c", "fmi3Functions.c")
MODEL_SERVICES = ("model_time", "model_resolve_file", "model_request_termination", "logError", "logStatus", "logInfo")
"""What the glue offers a model (declared in common/model.h for it): time, files in the resources
folder, the termination request, the caller's logger."""
_C_DEF = re.compile(r"^[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\([^;\n]*$", re.M)
_C_CALL = re.compile(r"\b([A-Za-z_]\w*)\s*\(")


def _c_code(path: Path) -> str:
    """The C source without comments and string literals (which may mention anything)."""

    def keep_lines(m: re.Match) -> str:  # a comment becomes its newlines: line numbers stay right
        return "\n" * m[0].count("\n") or " "

    text = re.sub(r"/\*.*?\*/", keep_lines, path.read_text(), flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r'"(?:\\.|[^"\\])*"', '""', text)


def model_offences(src: Path = FMU_SRC) -> list[str]:
    """Each place a model.c reads the glue's state (a ModelInstance member but ``data``) or calls a
    glue function that is not one of MODEL_SERVICES."""
    glue = {
        m[1] for f in GLUE_FILES for m in _C_DEF.finditer(_c_code(src / "common" / f)) if not m[0].startswith("static")
    }  # what a model could call
    out = []
    for model in sorted(src.glob("*/model.c")):
        code = _c_code(model)
        for no, line in enumerate(code.splitlines(), 1):
            where = f"{model.relative_to(src.parent)}:{no}"
            out += [
                f"{where}: reads the glue's ModelInstance.{m}"
                for m in re.findall(r"\binst->(\w+)", line)
                if m != "data"
            ]
            out += [
                f"{where}: calls the glue's {c}" for c in _C_CALL.findall(line) if c in glue and c not in MODEL_SERVICES
            ]
    return out


def include_cycles(src: Path = FMU_SRC) -> list[str]:
    """Cycles of quoted #includes of each FMU (its folder, then common/, as its build searches)."""
    out = []
    for fmu in sorted(p for p in src.iterdir() if p.is_dir() and p.name != "common"):

        def resolve(name: str, fmu: Path = fmu) -> Path | None:
            return next((d / name for d in (fmu, src / "common") if (d / name).is_file()), None)

        graph = {
            f: [r for r in map(resolve, re.findall(r'^\s*#\s*include\s+"([^"]+)"', f.read_text(), re.M)) if r]
            for d in (fmu, src / "common")
            for f in d.glob("*.[ch]")
        }
        for start in graph:
            stack = [(start, [start])]
            while stack:
                node, path = stack.pop()
                for nxt in graph.get(node, []):
                    if nxt == start:
                        out.append(f"{fmu.name}: " + " -> ".join(p.name for p in [*path, nxt]))
                    elif nxt not in path:
                        stack.append((nxt, [*path, nxt]))
    return sorted(set(out))


def test_the_models_read_no_glue_state_and_call_only_its_services():
    assert model_offences() == []


def test_the_model_services_are_what_model_h_declares():
    header = _c_code(FMU_SRC / "common" / "model.h")
    for name in MODEL_SERVICES:
        assert re.search(rf"\b{name}\s*\(", header), name
    # the hooks pass the glue's state in: the model needs no ModelInstance member but data
    assert re.search(r"model_before_get\([^)]*bool initializing\)", header)
    assert re.search(r"model_do_step\([^)]*long long n_done\)", header)


def test_no_include_cycle_in_the_fmus_c():
    assert include_cycles() == []


def test_the_c_checks_name_what_they_are_shown(tmp_path):
    common, fmu = tmp_path / "src" / "common", tmp_path / "src" / "Toy"
    common.mkdir(parents=True)
    fmu.mkdir()
    (common / "cosimulation.c").write_text(
        '#include "model.h"\nvoid logError(ModelInstance *inst, const char *fmt, ...) {\n}\n'
        "bool lookup(ModelInstance *inst) {\n}\nfmi2Status glue_get(ModelInstance *inst) {\n}\n"
        "static void start(void) {\n}\n"
    )
    (common / "fmi2Functions.c").write_text("")
    (common / "fmi3Functions.c").write_text("")
    (common / "model.h").write_text('#include "config.h"\n')
    (fmu / "config.h").write_text('#include "model.h"  /* a cycle */\n')
    (fmu / "model.c").write_text(
        '#include "model.h"\n'
        'void f(ModelInstance *inst) {\n    logError(inst, "inst->state glue_get(");  /* glue_get( */\n'
        "    if (inst->state == 1) glue_get(inst);\n    lookup(inst);\n    inst->data.x = 1;\n    start();\n}\n"
        "static void start(void) {\n}\n"
    )  # its own start, not the glue's static one
    assert model_offences(tmp_path / "src") == [
        "src/Toy/model.c:4: reads the glue's ModelInstance.state",
        "src/Toy/model.c:4: calls the glue's glue_get",
        "src/Toy/model.c:5: calls the glue's lookup",
    ]
    assert include_cycles(tmp_path / "src") == [
        "Toy: config.h -> model.h -> config.h",
        "Toy: model.h -> config.h -> model.h",
    ]


def test_the_fmu_build_rebuilds_when_a_module_its_generated_code_reads_changes(repo):
    # the build's input lists (an FMU is stale when one is newer) against the import graph: every
    # robust_core module that the generators import is an input (errors only carries UserError,
    # io.atomic only writes the generated files: neither changes what is generated)
    from models import build

    found, _, _ = repo
    inputs = {p.resolve() for p in (*build.VARIABLE_INPUTS, *build.CODEGEN_INPUTS)}
    assert sorted(str(p) for p in inputs if not p.is_file()) == []
    generators = ("models.variables", "models.generate", "models.codegen_panda", "models.panda_symbolic")
    mods = modules(ROOT)
    read = {
        i.imported
        for i in found
        if i.importer in generators
        and i.imported.startswith("robust_core.")
        and i.imported not in ("robust_core.errors", "robust_core.io.atomic")
    }
    assert read, "the generators import nothing of robust_core?"
    assert sorted(m for m in read if mods[m].resolve() not in inputs) == []
