"""Generate, from the variable declarations of :mod:`models.variables`, what each FMU is built
from (``python -m models.generate OUT_DIR``, run by :mod:`models.build`), into ``OUT_DIR/<FMU>/``:

- ``modelDescription.xml``: FMI 2.0, with UnitDefinitions (BaseUnit exponents), ModelVariables
  and ModelStructure (outputs and initial unknowns with their declared dependencies);
- ``modelDescription3.xml``: the same FMU as FMI 3.0 Co-Simulation (:func:`model_description_fmi3`:
  the same scalar names and value references, so one SSP connects either build);
- ``model_variables.h``: MODEL_IDENTIFIER, INSTANTIATION_TOKEN, the value-reference enum and
  MODEL_VARIABLE_FIELDS (the ModelData members config.h puts first);
- ``model_variables.c``: ``model_variables[]``, the table the shared accessors of
  ``common/cosimulation.c`` read (value reference, type, offset into ModelData, causality,
  variability, range) and ``model_start_values``;
- ``<FMU>_vr.h``: the value references as ``<FMU>_VR_<name>`` macros for outside C clients.
"""

from __future__ import annotations

import sys
import uuid
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from models.variables import BASE_UNITS, FmuDeclaration, Variable, declarations

__all__ = [
    "model_description_fmi2",
    "model_description_fmi3",
    "with_source_files",
    "build_description_fmi3",
    "c_sources",
    "c_value_references",
    "generate",
]

C_TYPES = {"Real": "double", "Integer": "int", "Boolean": "bool", "String": "char *"}


# ---- FMI 2.0 modelDescription.xml ----------------------------------------------------------


def _num(x: Any) -> str:
    return repr(float(x))


def _start_text(v: Variable, start: Any) -> str:
    """A start value as the description writes it (None: zero, false or "")."""
    if v.type == "Real":
        return _num(start if start is not None else 0.0)
    if v.type == "Integer":
        return str(int(start or 0))
    if v.type == "Boolean":
        return "true" if start else "false"
    return start or ""


def _range_and_unit(v: Variable, i: int) -> str:
    """The min, max and unit attributes of element ``i`` (the same in FMI 2.0 and 3.0)."""
    attrs = ""
    if v.type in ("Real", "Integer"):
        fmt = _num if v.type == "Real" else (lambda x: str(int(x)))
        if v.min is not None:
            attrs += f' min="{fmt(v.min)}"'
        if v.max is not None:
            attrs += f' max="{fmt(v.max)}"'
    unit = v.element(v.unit, i)
    if unit and v.type == "Real":
        attrs += f' unit="{unit}"'
    return attrs


def _type_element(v: Variable, i: int, with_start: bool) -> str:
    attrs = ""
    start = v.element(v.start, i)
    if with_start and (start is not None or v.type == "String"):
        attrs += f" start={quoteattr(_start_text(v, start))}"
    attrs += _range_and_unit(v, i)
    return f"<{v.type}{attrs}/>"


def _guid(body: str) -> str:
    """The instantiation token: a hash of the rest of the description, so any change of the
    interface changes it and an FMU never loads with a stale description."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, body)) + "}"


def _units(decl: FmuDeclaration) -> list[str]:
    return sorted(
        {
            u
            for v in decl.variables
            for u in ((v.unit,) if isinstance(v.unit, str) else (v.unit or ()))
            if u and v.type == "Real"
        }
    )


def _dependencies(
    decl: FmuDeclaration, v: Variable, ref: dict[str, int], initial: bool = False, time_ref: int | None = None
) -> str:
    """The dependencies/dependenciesKind attributes of output ``v`` (``ref``: scalar name -> the
    number the version's description refers to it by); "" when it depends on every known.

    As an output (communication points) its knowns are the inputs (``depends_on``). As an initial
    unknown (``initial``) they are the inputs, the parameters (initial = "exact") and the
    independent variable (``initial_depends_on``, else ``depends_on``: then no parameter enters;
    "time" is ``time_ref``, FMI 3.0's declared time, and implied in FMI 2.0, which declares none:
    FMI 2.0 2.2.8); numbers in ascending order, as FMI 2.0 asks."""
    deps = v.initial_depends_on if initial and v.initial_depends_on is not None else v.depends_on
    if deps is None:
        return ""
    known = {
        x.name: x.scalars()
        for x in decl.variables
        if x.causality == "input" or (initial and x.causality == "parameter")
    }
    known.update({s: [s] for scalars in list(known.values()) for s in scalars})  # "q0[2]": one element
    refs = sorted(
        {ref[s] for name in deps if name != "time" for s in known[name]}
        | ({time_ref} if initial and "time" in deps and time_ref is not None else set())
    )
    text = " ".join(str(r) for r in refs)
    kinds = " ".join("dependent" for _ in refs)
    return f' dependencies="{text}"' + (f' dependenciesKind="{kinds}"' if refs else "")


def _token(decl: FmuDeclaration) -> str:
    """The GUID / instantiation token, the same in both descriptions (one model_variables.h for
    both builds): a hash of both interfaces, so any change of either changes it."""
    return _guid(_fmi2_body(decl) + _fmi3_body(decl) + decl.name + decl.description)


def model_description_fmi2(decl: FmuDeclaration) -> tuple[str, str]:
    """(modelDescription.xml text, its GUID)."""
    guid = _token(decl)
    head = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{decl.name}" guid="{guid}"',
        f"  description={quoteattr(decl.description)}",
        '  generationTool="RobUSt-sim models/generate.py" variableNamingConvention="structured" '
        'numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{decl.name}" canHandleVariableCommunicationStepSize="false"',
        '    canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" '
        'canNotUseMemoryManagementFunctions="true"',
        '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>',
    ]
    return "\n".join(head) + "\n" + _fmi2_body(decl), guid


def with_source_files(xml: str, files: list[str]) -> str:
    """An FMI 2.0 description with ``<SourceFiles>`` (names relative to sources/) in its
    CoSimulation element, so that ``fmpy compile`` rebuilds the binary; the GUID is unchanged
    (it hashes the interface, and the sources are not part of it)."""
    i = xml.index("<CoSimulation ")
    j = xml.index("/>", i)
    block = "".join(f"\n      <File name={quoteattr(f)}/>" for f in files)
    return xml[:j] + f">\n    <SourceFiles>{block}\n    </SourceFiles>\n  </CoSimulation>" + xml[j + 2 :]


def build_description_fmi3(model: str, files: list[str]) -> str:
    """``sources/buildDescription.xml`` of the FMI 3.0 source FMU (FMI 3.0, 2.5.1)."""
    block = "".join(f"\n      <SourceFile name={quoteattr(f)}/>" for f in files)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{model}">\n    <SourceFileSet language="C99">{block}\n'
        "    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n"
    )


def _head_lines(units) -> list[str]:
    """The elements before <ModelVariables> (and its opening tag), the same in FMI 2.0 and 3.0."""
    lines = ["  <UnitDefinitions>"]
    for u in units:
        base = " ".join(f'{k}="{e}"' for k, e in BASE_UNITS[u].items())
        lines.append(f'    <Unit name="{u}"><BaseUnit {base}/></Unit>' if base else f'    <Unit name="{u}"/>')
    return lines + [
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors"/>',
        '    <Category name="logAll" description="information messages"/>',
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>',
        "  <ModelVariables>",
    ]


def _fmi2_body(decl: FmuDeclaration) -> str:
    vrs = decl.value_references()
    index = {n: i for i, n in enumerate(vrs, 1)}
    lines = _head_lines(_units(decl))
    outputs: list[tuple[str, Variable]] = []
    for v in decl.variables:
        for i, s in enumerate(v.scalars()):
            desc = v.description if v.size == 1 else f"{v.description}, element {i + 1}"
            initial = ' initial="calculated"' if v.causality == "output" else ""
            lines.append(
                f'    <!-- {index[s]} --><ScalarVariable name={quoteattr(s)} valueReference="{vrs[s]}" '
                f'causality="{v.causality}" variability="{v.variability}"{initial} '
                f"description={quoteattr(desc)}>"
            )
            lines.append(f"      {_type_element(v, i, v.causality != 'output')}")
            lines.append("    </ScalarVariable>")
            if v.causality == "output":
                outputs.append((s, v))
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{index[s]}"{_dependencies(decl, v, index)}/>' for s, v in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{index[s]}"{_dependencies(decl, v, index, True)}/>' for s, v in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


# ---- FMI 3.0 modelDescription.xml ----------------------------------------------------------

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def _fmi3_variable(v: Variable, i: int, s: str, vr: int) -> str:
    t = FMI3_TYPES[v.type]
    desc = v.description if v.size == 1 else f"{v.description}, element {i + 1}"
    attrs = f'name={quoteattr(s)} valueReference="{vr}" causality="{v.causality}" variability="{v.variability}"'
    if v.causality == "output":
        attrs += ' initial="calculated"'
    attrs += f" description={quoteattr(desc)}"
    start = v.element(v.start, i)
    child = ""
    if v.causality != "output":  # FMI 3.0: a String's start is a child element
        if v.type == "String":
            child = f"<Start value={quoteattr(_start_text(v, start))}/>"
        else:
            attrs += f" start={quoteattr(_start_text(v, start))}"
    attrs += _range_and_unit(v, i)
    return f"    <{t} {attrs}>{child}</{t}>" if child else f"    <{t} {attrs}/>"


def _fmi3_body(decl: FmuDeclaration) -> str:
    vrs = decl.value_references()
    lines = _head_lines(sorted(set(_units(decl)) | {"s"}))
    outputs = []
    # the independent variable, after the declared ones (VR_TIME of common/fmi3Functions.c)
    lines.append(
        f'    <Float64 name="time" valueReference="{len(vrs)}" causality="independent" '
        'variability="continuous" description="simulation time" unit="s"/>'
    )
    for v in decl.variables:
        for i, s in enumerate(v.scalars()):
            lines.append(_fmi3_variable(v, i, s, vrs[s]))
            if v.causality == "output":
                outputs.append((s, v))
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    lines += [f'    <Output valueReference="{vrs[s]}"{_dependencies(decl, v, vrs)}/>' for s, v in outputs]
    lines += [
        f'    <InitialUnknown valueReference="{vrs[s]}"{_dependencies(decl, v, vrs, True, len(vrs))}/>'
        for s, v in outputs
    ]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def model_description_fmi3(decl: FmuDeclaration) -> tuple[str, str]:
    """(FMI 3.0 Co-Simulation modelDescription.xml text, its instantiation token): the same
    variables, value references, units and dependencies as :func:`model_description_fmi2`."""
    token = _token(decl)
    head = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName="{decl.name}" instantiationToken="{token}"',
        f"  description={quoteattr(decl.description)}",
        '  generationTool="RobUSt-sim models/generate.py" variableNamingConvention="structured">',
        f'  <CoSimulation modelIdentifier="{decl.name}" canHandleVariableCommunicationStepSize="false"',
        '    canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true"',
        '    providesDirectionalDerivatives="false" providesAdjointDerivatives="false" hasEventMode="false"',
        '    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>',
    ]
    return "\n".join(head) + "\n" + _fmi3_body(decl), token


# ---- C: the value-reference enum, ModelData fields, the accessor table, start values -------


def _c_num(x: Any, typ: str) -> str:
    if typ == "Real":
        return repr(float(x))
    if typ == "Boolean":
        return "true" if x else "false"
    return str(int(x))


# long: the two generated C files side by side, so the header's enum and the .c's table cannot
# drift; ruff format puts each line of the header's template on a line of its own
def c_sources(decl: FmuDeclaration, guid: str) -> tuple[str, str]:
    """(model_variables.h, model_variables.c) text."""
    vrs = decl.value_references()
    n = decl.name
    h = [
        f"/* Generated by models/generate.py from the declarations of {n}: do not edit. */",
        f"#ifndef {n.upper()}_VARIABLES_H",
        f"#define {n.upper()}_VARIABLES_H",
        "",
        f'#define MODEL_IDENTIFIER "{n}"',
        f'#define INSTANTIATION_TOKEN "{guid}"',
        "",
        "typedef enum {",
    ]
    for v in decl.variables:
        h.append(f"    vr_{v.name} = {vrs[v.scalars()[0]]}," + (f" /* {v.name}[1..{v.size}] */" if v.size > 1 else ""))
    h += [
        f"    N_VARIABLES = {len(vrs)}",
        "} ValueReference;",
        "",
        "/* The declared variables: the first members of ModelData (config.h). */",
        "#define MODEL_VARIABLE_FIELDS \\",
    ]
    for v in decl.variables:
        ctype = C_TYPES[v.type]
        dim = f"[{v.size}]" if v.size > 1 else ""
        h.append(f"    {ctype}{'' if ctype.endswith('*') else ' '}{v.name}{dim}; \\")
    h += ["", "#endif", ""]
    c = [
        f"/* Generated by models/generate.py from the declarations of {n}: do not edit. */",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        '#include "model.h"',
        "",
        "const VariableInfo model_variables[N_VARIABLES] = {",
    ]
    types = {"Real": "T_REAL", "Integer": "T_INTEGER", "Boolean": "T_BOOLEAN", "String": "T_STRING"}
    for v in decl.variables:
        csize = f"sizeof(((ModelData *)0)->{v.name}[0])" if v.size > 1 else "0"
        for i, s in enumerate(v.scalars()):
            off = f"offsetof(ModelData, {v.name})" + (f" + {i} * {csize}" if i else "")
            lo = _c_num(v.min, "Real") if v.min is not None else "-INFINITY"
            hi = _c_num(v.max, "Real") if v.max is not None else "INFINITY"
            c.append(
                f'    {{{vrs[s]}, "{s}", {types[v.type]}, C_{v.causality.upper()}, '
                f"{'true' if v.variability == 'fixed' else 'false'}, {off}, {lo}, {hi}, "
                f"{'true' if v.min_open else 'false'}}},"
            )
    c += ["};", "", "void model_start_values(ModelData *d) {"]
    for v in decl.variables:
        if v.type == "String" or v.start is None:
            continue  # NULL reads as "", outputs start at zero
        for i in range(v.size):
            x = v.element(v.start, i)
            if v.type == "Real" and float(x) == 0.0 and not str(x).startswith("-"):
                continue  # ModelData is zeroed before
            target = f"d->{v.name}[{i}]" if v.size > 1 else f"d->{v.name}"
            c.append(f"    {target} = {_c_num(x, v.type)};")
    c += ["}", ""]
    return "\n".join(h), "\n".join(c)


def c_value_references(decl: FmuDeclaration) -> str:
    """``<FMU>_vr.h``: the value references as ``<FMU>_VR_<name>`` macros, for C clients outside
    the FMU (benchmarks) that load several FMUs in one translation unit."""
    vrs = decl.value_references()
    n = decl.name
    out = [
        f"/* Generated by models/generate.py: value references of {n} (vectors: first element). */",
        f"#ifndef {n.upper()}_VR_H",
        f"#define {n.upper()}_VR_H",
    ]
    out += [f"#define {n}_VR_{v.name} {vrs[v.scalars()[0]]}" for v in decl.variables]
    out += ["#endif", ""]
    return "\n".join(out)


def generate(out_dir: str | Path) -> dict[str, Path]:
    """Write each FMU's modelDescription.xml, model_variables.h and model_variables.c into
    ``out_dir/<FMU>/``; returns FMU -> its folder."""
    result = {}
    for name, decl in declarations().items():
        d = Path(out_dir) / name
        d.mkdir(parents=True, exist_ok=True)
        xml, guid = model_description_fmi2(decl)
        h, c = c_sources(decl, guid)
        files = (
            ("modelDescription.xml", xml),
            ("modelDescription3.xml", model_description_fmi3(decl)[0]),
            ("model_variables.h", h),
            ("model_variables.c", c),
            (f"{name}_vr.h", c_value_references(decl)),
        )
        for fname, text in files:
            p = d / fname
            if not p.is_file() or p.read_text() != text:  # unchanged files keep their mtime
                p.write_text(text)
        result[name] = d
    return result


if __name__ == "__main__":
    generate(sys.argv[1])
