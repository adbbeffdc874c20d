"""The coupled system as a standard SSP 1.0 archive (.ssp), generated from the one parameter set.

An ``.ssp`` is a zip holding ``SystemStructure.ssd`` (the SSP 1.0 System Structure Description:
components, their connectors, connections and parameter bindings) and its resources. What we
write, so that any SSP tool can open the system:

- ``resources/<FMU>.fmu``: the three FMUs (components ``Motion``, ``Panda``, ``Contact``), FMI 2.0
  or FMI 3.0 (whichever was built; the variables, and so the .ssd, are the same);
- ``resources/<component>.ssv``: one SSP parameter set per component, generated from
  :class:`robust_core.params.SimParams` (the one parameter set) plus the run's start posture q0,
  every one named :data:`PARAMETER_SET_NAME`: Ecos applies the one set a run names to every
  component that has a set of that name, libcosim each component's first set (and each name
  on request), so one shared name runs in both;
- the files the String parameters ``path_file`` / ``surface_file`` name travel INSIDE the FMU
  that reads them, in its own ``resources/`` folder (``resources/MotionGenerator.fmu`` holds
  ``resources/path.csv``), and the .ssv names them relative to it (``path.csv``): an FMU opens a
  relative file name in the resources folder its importer hands it at instantiation, so any SSP
  tool (libcosim's importer, fmpy, ours) runs the archive unchanged from any working directory.
- ``Units`` in the .ssd and in every .ssv: each unit a connector or parameter names, with its SI
  exponents (:data:`models.variables.BASE_UNITS`, the FMUs' own UnitDefinitions).

Connections (Fig. 4 and the FMU contract of CONTEXT.md): Motion -> Panda (p_ref, q_ref),
Panda -> Contact (p, quat, v, w), Contact -> Panda (F -> F_ext), Panda -> Motion (p, quat).
The master settings (algorithm, loop order, initialisation order, step) ride in a root
``ssc:Annotation`` of type ``org.robust-sim.master``; start/stop time in ``DefaultExperiment``,
whose ``com.opensimulationplatform`` annotation gives libcosim's importer the same step.
The stop rule of a scan (the path done, then ``delay`` more seconds) is that annotation's
``StopRule`` child (``when="Motion.done" delay="0.5"``); for a tool that reads no annotation the
DefaultExperiment's stopTime is the scenario's expected end (:func:`cosim.run.expected_duration_s`),
so a generic run covers the same scan. The initialisation order is no private knowledge: it
follows from the FMUs' declared output dependencies (ModelStructure), which leave the graph of
connections without an algebraic loop (:func:`check_dependencies`, run by :func:`read_system`).
The archive is checked against the SSP 1.0 schema fmpy ships (``fmpy/ssp/schema``) when read.
"""

from __future__ import annotations

import functools
import hashlib
import io
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.variables import BASE_UNITS, parameter_values
from robust_core.errors import UserError
from robust_core.io.atomic import default_file_mode
from robust_core.params import SimParams

__all__ = [
    "COMPONENTS",
    "CONNECTIONS",
    "LOOP_ORDER",
    "INIT_ORDER",
    "SystemError_",
    "component_parameters",
    "write_ssp",
    "read_system",
    "ComponentSpec",
    "SystemSpec",
    "sha256",
    "vec",
    "check_dependencies",
]

COMPONENTS: dict[str, str] = {"Motion": "MotionGenerator", "Panda": "PandaImpedance", "Contact": "PhantomContact"}
"""Component (instance) name -> FMU model identifier."""
LOOP_ORDER = ("Motion", "Panda", "Contact")
"""Gauss-Seidel order: reference, robot, tissue (the causal order of one control cycle)."""
INIT_ORDER = ("Panda", "Motion", "Contact")
"""Initialisation order: the Panda's outputs depend only on its state (q0), so it leaves
initialisation first; Motion and Contact then get its pose as inputs before they leave theirs."""

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
MASTER_NS = "urn:robust-sim:master"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"


class SystemError_(UserError):
    """The system description (.ssp) is malformed or does not fit the FMUs; names the item."""


def vec(name: str, n: int) -> list[str]:
    """FMU vector variable names ``name[1]`` .. ``name[n]`` (the project's naming style)."""
    return [f"{name}[{i}]" for i in range(1, n + 1)]


def _pairs(src: str, dst: str, names: list[tuple[str, str, int]]) -> list[tuple[str, str, str, str]]:
    return [(src, s, dst, d) for a, b, n in names for s, d in zip(vec(a, n), vec(b, n))]


CONNECTIONS: list[tuple[str, str, str, str]] = (
    _pairs("Motion", "Panda", [("p_ref", "p_ref", 3), ("q_ref", "q_ref", 4)])
    + _pairs("Panda", "Contact", [("p", "p", 3), ("quat", "quat", 4), ("v", "v", 3), ("w", "w", 3)])
    + _pairs("Contact", "Panda", [("F", "F_ext", 6)])
    + _pairs("Panda", "Motion", [("p", "p", 3), ("quat", "quat", 4)])
)
"""(start component, start connector, end component, end connector), scalar by scalar."""


def component_parameters(
    params: SimParams, q0: np.ndarray, path_file: str = "path.csv", surface_file: str = "surface.bin"
) -> dict[str, dict[str, Any]]:
    """FMU parameter values of each component from the one parameter set (SI units).

    The mapping of SimParams keys to FMU parameters is the variables' declaration
    (:func:`models.variables.parameter_values`); the run adds ``q0`` (7,) rad, the start posture
    shared by the Panda and the MotionGenerator's internal model θm, and the file parameters,
    names in the reading FMU's resources folder (see the module docstring).
    """
    q0 = np.asarray(q0, dtype=float).reshape(7)
    by_fmu = parameter_values(params)
    out = {comp: dict(by_fmu.get(model, {})) for comp, model in COMPONENTS.items()}
    out["Motion"]["path_file"] = path_file
    out["Contact"]["surface_file"] = surface_file
    for comp in ("Panda", "Motion"):
        out[comp].update(zip(vec("q0", 7), map(float, q0)))
    return out


def sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _model_variables(fmu: Path) -> dict[str, Any]:
    st = Path(fmu).stat()
    return _model_variables_of(str(Path(fmu).resolve()), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _model_variables_of(fmu: str, mtime_ns: int, size: int) -> dict[str, Any]:
    """The variables of the FMU file as it is now (a rebuilt FMU has another mtime or size):
    read once per process, not once per run of a sweep's worker."""
    from fmpy import read_model_description

    try:
        md = read_model_description(fmu, validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for unreadable archives
        raise SystemError_(f"FMU {fmu}: cannot read its modelDescription.xml ({exc})") from None
    return {v.name: v for v in md.modelVariables}


def quoteattr(data: str) -> str:
    """``data`` as a quoted XML attribute value: xml.sax.saxutils.quoteattr, the same characters
    escaped the same way (its module imports urllib.request and http.client, 40 ms of every
    scan's start-up, for these few lines)."""
    data = data.replace("&", "&amp;").replace(">", "&gt;").replace("<", "&lt;")
    data = data.replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;")
    if '"' not in data:
        return '"' + data + '"'
    return '"' + data.replace('"', "&quot;") + '"' if "'" in data else "'" + data + "'"


def _xml_value(kind: str, value: Any) -> str:
    if kind == "Real":
        return repr(float(value))
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


def _units(units: set[str], tag: str, indent: str) -> list[str]:
    """``<tag>`` (ssd:Units / ssv:Units) with one ssc:Unit per unit name, SI exponents from
    the FMUs' declarations; an unknown unit is named."""
    if not units:
        return []
    out = [f"{indent}<{tag}>"]
    for u in sorted(units):
        if u not in BASE_UNITS:
            raise SystemError_(f"unit {u!r} has no SI definition in models/variables.py BASE_UNITS")
        base = " ".join(f'{k}="{e}"' for k, e in BASE_UNITS[u].items())
        out.append(f"{indent}  <ssc:Unit name={quoteattr(u)}><ssc:BaseUnit {base}/></ssc:Unit>")
    out.append(f"{indent}</{tag}>")
    return out


def _unit(var: Any) -> str | None:
    return var.unit if var.type in ("Real", "Float64") and getattr(var, "unit", None) else None


def _type(var: Any) -> str:
    """The SSP type of an FMU variable (FMI 3.0's Float64/Int32 are SSP Real/Integer)."""
    return {"Float64": "Real", "Int32": "Integer"}.get(var.type, var.type)


def _variable(variables: dict[str, Any], component: str, name: str, what: str) -> Any:
    """The FMU variable ``name`` of ``component``; a clear error when its FMU has none."""
    var = variables.get(name)
    if var is None:
        raise SystemError_(
            f"component {component}: its FMU has no {what} {name!r} (the FMU variable contract of CONTEXT.md)"
        )
    return var


def _unit_attribute(var: Any, units: set[str]) -> str:
    """`` unit="..."`` of ``var`` (empty without a unit), the unit noted in ``units``."""
    u = _unit(var)
    if not u:
        return ""
    units.add(u)
    return f" unit={quoteattr(u)}"


def _ssv(name: str, values: dict[str, Any], variables: dict[str, Any], component: str) -> str:
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssv:ParameterSet xmlns:ssv="{SSV_NS}" xmlns:ssc="{SSC_NS}" version="1.0" name={quoteattr(name)}>',
        "  <ssv:Parameters>",
    ]
    units: set[str] = set()
    for pname, value in values.items():
        var = _variable(variables, component, pname, "parameter")
        unit = _unit_attribute(var, units)
        kind = _type(var)
        lines.append(
            f"    <ssv:Parameter name={quoteattr(pname)}><ssv:{kind} "
            f"value={quoteattr(_xml_value(kind, value))}{unit}/></ssv:Parameter>"
        )
    lines += ["  </ssv:Parameters>"] + _units(units, "ssv:Units", "  ") + ["</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def _ssd(
    name: str,
    variables: dict[str, dict[str, Any]],
    step_size: float,
    start_time: float,
    stop_time: float,
    algorithm: str,
    parameters: dict[str, dict[str, Any]],
    stop_rule: tuple[str, float] | None,
) -> str:
    used: dict[str, dict[str, str]] = {c: {} for c in COMPONENTS}
    for a, sa, b, sb in CONNECTIONS:
        used[a][sa] = "output"
        used[b][sb] = "input"
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS}" xmlns:ssc="{SSC_NS}" '
        f'xmlns:ssv="{SSV_NS}" xmlns:osp="{OSP_NS}" version="1.0" name={quoteattr(name)} '
        'generationTool="robust-sim cosim">',
        '  <ssd:System name="RobUSt" description="probe on a Panda under Cartesian impedance '
        'control against a viscoelastic phantom (Fig. 4)">',
        "    <ssd:Elements>",
    ]
    units: set[str] = set()
    for comp, model in COMPONENTS.items():
        kinds = dict(used[comp])
        for pname in parameters[comp]:
            kinds[pname] = "parameter"
        out += _ssd_component(comp, model, kinds, variables[comp], units)
    out.append("    </ssd:Elements>")
    out.append("    <ssd:Connections>")
    for a, sa, b, sb in CONNECTIONS:
        out.append(
            f'      <ssd:Connection startElement="{a}" startConnector={quoteattr(sa)} '
            f'endElement="{b}" endConnector={quoteattr(sb)}/>'
        )
    out.append("    </ssd:Connections>")
    out.append("  </ssd:System>")
    out += _units(units, "ssd:Units", "  ")
    out += _ssd_experiment(step_size, start_time, stop_time, algorithm, stop_rule)
    out.append("</ssd:SystemStructureDescription>")
    return "\n".join(out) + "\n"


def _ssd_component(
    comp: str, model: str, kinds: dict[str, str], variables: dict[str, Any], units: set[str]
) -> list[str]:
    """The ssd:Component lines of ``comp``: its connectors (``kinds``: name -> input, output or
    parameter, checked against the FMU's causality) and its parameter binding; adds the units used."""
    out = [
        f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" source="resources/{model}.fmu">',
        "        <ssd:Connectors>",
    ]
    for cname, kind in kinds.items():
        var = _variable(variables, comp, cname, "variable")
        if kind != "parameter" and var.causality != kind:
            raise SystemError_(
                f"component {comp}: {cname!r} must be an {kind}, the FMU declares causality {var.causality!r}"
            )
        unit = _unit_attribute(var, units)
        out.append(
            f'          <ssd:Connector name={quoteattr(cname)} kind="{kind}"><ssc:{_type(var)}{unit}/></ssd:Connector>'
        )
    return out + [
        "        </ssd:Connectors>",
        "        <ssd:ParameterBindings>",
        f'          <ssd:ParameterBinding type="application/x-ssp-parameter-set" source="resources/{comp}.ssv"/>',
        "        </ssd:ParameterBindings>",
        "      </ssd:Component>",
    ]


def _ssd_experiment(
    step_size: float, start_time: float, stop_time: float, algorithm: str, stop_rule: tuple[str, float] | None
) -> list[str]:
    """The DefaultExperiment (with the OSP step) and the master's own annotation."""
    # the step for the Open Simulation Platform's importer (libcosim reads it here, nowhere else;
    # its parser takes any attribute of osp:Algorithm for an algorithm: xmlns:osp is on the root)
    out = [
        f'  <ssd:DefaultExperiment startTime="{float(start_time)!r}" stopTime="{float(stop_time)!r}">',
        "    <ssd:Annotations>",
        f'      <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
        f'<osp:FixedStepAlgorithm baseStepSize="{float(step_size)!r}"/></osp:Algorithm></ssc:Annotation>',
        "    </ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "  <ssd:Annotations>",
        '    <ssc:Annotation type="org.robust-sim.master">',
    ]
    master = (
        f'      <rm:FixedStepMaster xmlns:rm="{MASTER_NS}" stepSize="{step_size!r}" '
        f'algorithm="{algorithm}" loopOrder="{" ".join(LOOP_ORDER)}" initOrder="{" ".join(INIT_ORDER)}"'
    )
    if stop_rule is None:
        out.append(master + "/>")
    else:
        out += [
            master + ">",
            f'        <rm:StopRule when={quoteattr(stop_rule[0])} delay="{float(stop_rule[1])!r}"/>',
            "      </rm:FixedStepMaster>",
        ]
    return out + ["    </ssc:Annotation>", "  </ssd:Annotations>"]


def _fmu_with_resources(fmu: Path, resources: dict[str, Path]) -> bytes:
    """The .fmu archive ``fmu`` with ``resources`` (name in resources/ -> file) added, deflated at
    level 1 (the contact surface's 1.7 MB in 15 ms instead of 24 ms, 2 % larger). The FMU's own
    members are copied as they are (appended to, not recompressed), and the whole archive is made
    once per process for the same FMU file and resource contents (every run of the default
    phantom packs the same surface file)."""
    st = Path(fmu).stat()
    fmu_key = (str(Path(fmu).resolve()), st.st_mtime_ns, st.st_size)
    return _packed_fmu(fmu_key, tuple((rname, Path(file).read_bytes()) for rname, file in sorted(resources.items())))


@functools.lru_cache(maxsize=4)
def _packed_fmu(fmu_key: tuple, resources: tuple[tuple[str, bytes], ...]) -> bytes:
    buf = io.BytesIO(_fmu_without(fmu_key, frozenset(f"resources/{rname}" for rname, _ in resources)))
    with zipfile.ZipFile(buf, "a") as dst:
        for rname, data in resources:
            # a fixed date (zip's earliest): the archive depends on the contents only
            info = zipfile.ZipInfo(f"resources/{rname}", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type, info.external_attr = zipfile.ZIP_DEFLATED, 0o644 << 16
            dst.writestr(info, data, compresslevel=1)
    return buf.getvalue()


@functools.lru_cache(maxsize=8)
def _fmu_without(fmu_key: tuple, names: frozenset[str]) -> bytes:
    """The FMU's bytes without the members ``names`` (the FMU itself if it has none of them)."""
    fmu = fmu_key[0]
    with zipfile.ZipFile(fmu) as src:
        if not names & set(src.namelist()):
            return Path(fmu).read_bytes()
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                if item.filename not in names:
                    dst.writestr(item, src.read(item.filename))
    return buf.getvalue()


PARAMETER_SET_NAME = "default"
"""The name of every component's parameter set (ssv:ParameterSet name)."""

STOP_DELAY = "stop_delay"
"""The parameter of the stop rule's component (MotionGenerator) that makes the FMU itself end the
simulation after the rule's delay (FMI 3.0 terminateSimulation, FMI 2.0 fmi2Discard +
fmi2Terminated), set from the StopRule by :func:`write_ssp`."""


# long: ruff format puts each of its keyword arguments and each entry of the SSP's file list on a
# line of its own; the logic is the archive's members written in order
def write_ssp(
    path: str | os.PathLike,
    fmus: dict[str, Path],
    parameters: dict[str, dict[str, Any]],
    files: dict[str, dict[str, Path]],
    *,
    step_size: float = 1e-3,
    start_time: float = 0.0,
    stop_time: float = 10.0,
    algorithm: str = "gauss-seidel",
    name: str = "robust",
    stop_rule: tuple[str, float] | None = None,
) -> Path:
    """Write the system archive.

    fmus: model identifier -> .fmu path (FMI 2.0 or 3.0); parameters: component -> {FMU variable:
    value} (see :func:`component_parameters`); files: component -> {name in its FMU's resources/
    folder: file to pack} (the file parameters name them so); stop_rule: ("Component.Boolean",
    delay s) or None. Written through a temporary file and a rename.
    """
    for comp, res in files.items():
        if comp not in COMPONENTS:
            raise SystemError_(f"files for unknown component {comp!r} (have {', '.join(COMPONENTS)})")
        for rname, src in res.items():
            if not Path(src).is_file():
                raise SystemError_(f"component {comp}: resource {rname!r}: file {src} does not exist")
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise SystemError_(f"master algorithm must be 'gauss-seidel' or 'jacobi', got {algorithm!r}")
    if not (step_size > 0 and np.isfinite(step_size)):
        raise SystemError_(f"communication step must be > 0 s, got {step_size!r}")
    variables = {}
    for comp, model in COMPONENTS.items():
        fmu = fmus.get(model)
        if fmu is None or not Path(fmu).is_file():
            raise SystemError_(f"FMU {model}: file {fmu} does not exist (run `robust build`)")
        variables[comp] = _model_variables(Path(fmu))
    if stop_rule is not None:
        comp, _, var = stop_rule[0].partition(".")
        if comp not in variables or var not in variables[comp] or _type(variables[comp][var]) != "Boolean":
            raise SystemError_(f"stop rule {stop_rule[0]!r}: not a Boolean variable Component.name of the system")
        if STOP_DELAY in variables[comp]:  # the FMU ends the run itself, the standard way, for any master
            parameters = {**parameters, comp: {**parameters.get(comp, {}), STOP_DELAY: float(stop_rule[1])}}
    ssd = _ssd(name, variables, step_size, start_time, stop_time, algorithm, parameters, stop_rule)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            for comp, model in COMPONENTS.items():
                # FMUs are zips already: store, don't recompress.
                if files.get(comp):
                    zf.writestr(
                        f"resources/{model}.fmu",
                        _fmu_with_resources(Path(fmus[model]), files[comp]),
                        compress_type=zipfile.ZIP_STORED,
                    )
                else:
                    zf.write(fmus[model], f"resources/{model}.fmu", compress_type=zipfile.ZIP_STORED)
                zf.writestr(f"resources/{comp}.ssv", _ssv(PARAMETER_SET_NAME, parameters[comp], variables[comp], comp))
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass
class ComponentSpec:
    """One component as read back from the archive."""

    name: str
    source: str
    fmu_path: Path
    parameters: dict[str, tuple[str, Any]] = field(default_factory=dict)
    """FMU variable -> (type 'Real'|'Integer'|'Boolean'|'String', value)."""


@dataclass
class SystemSpec:
    """What the master needs from an .ssp: components, connections, master settings."""

    name: str
    components: dict[str, ComponentSpec]
    connections: list[tuple[str, str, str, str]]
    step_size: float
    start_time: float
    stop_time: float
    algorithm: str
    loop_order: tuple[str, ...]
    init_order: tuple[str, ...]
    root: Path
    """Folder the archive was extracted to (deleted by :meth:`cleanup`)."""
    stop_when: tuple[str, str] | None = None
    """The StopRule: (component, Boolean variable) whose rising edge ends the run, or None."""
    stop_delay_s: float = 0.0
    """Seconds the run goes on after ``stop_when`` became true."""

    def cleanup(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)


def _convert(kind: str, text: str) -> Any:
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def read_system(path: str | os.PathLike, extract_to: str | os.PathLike | None = None) -> SystemSpec:
    """Read and schema-check an .ssp with fmpy's SSP reader (fmpy.ssp.ssd.read_ssd), extract it.

    Raises SystemError_ naming the archive and the problem.
    """
    from fmpy.ssp.ssd import ns, read_ssd
    from lxml import etree

    path = Path(path)
    if not path.is_file():
        raise SystemError_(f"system description {path}: file does not exist")
    try:
        ssd = read_ssd(str(path), validate=True)
    except zipfile.BadZipFile:
        raise SystemError_(f"system description {path}: not a zip archive (.ssp)") from None
    except KeyError as exc:
        raise SystemError_(f"system description {path}: missing {exc}") from None
    except Exception as exc:  # fmpy raises bare Exception on schema violations
        raise SystemError_(f"system description {path}: {exc}") from None
    with zipfile.ZipFile(path) as zf:
        root_xml = etree.fromstring(zf.read("SystemStructure.ssd"))
    de = root_xml.find("ssd:DefaultExperiment", namespaces=ns)
    start = float(de.get("startTime", 0.0)) if de is not None else 0.0
    stop = float(de.get("stopTime", 10.0)) if de is not None else 10.0
    master = root_xml.find(f"ssd:Annotations/ssc:Annotation/{{{MASTER_NS}}}FixedStepMaster", namespaces=ns)
    if master is None:
        raise SystemError_(f"system description {path}: no org.robust-sim.master annotation (step size, algorithm)")
    dest = Path(tempfile.mkdtemp(prefix="robust-ssp-") if extract_to is None else extract_to)
    try:
        spec = _spec(path, ssd, master, dest, start, stop)
        check_dependencies(spec)
        return spec
    except BaseException:
        if extract_to is None:  # our temporary folder: nobody else will clean it up
            shutil.rmtree(dest, ignore_errors=True)
        raise


def _spec(path: Path, ssd, master, dest: Path, start: float, stop: float) -> SystemSpec:
    with zipfile.ZipFile(path) as zf:
        zf.extractall(dest)
    components: dict[str, ComponentSpec] = {}
    for c in ssd.system.elements:
        fmu_path = dest / c.source
        if not fmu_path.is_file():
            raise SystemError_(f"system description {path}: component {c.name} source {c.source} is not in the archive")
        spec = ComponentSpec(name=c.name, source=c.source, fmu_path=fmu_path)
        for binding in c.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    spec.parameters[p.name] = (p.type, _convert(p.type, p.value))
        components[c.name] = spec
    connections = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    for a, _sa, b, _sb in connections:
        for comp in (a, b):
            if comp not in components:
                raise SystemError_(f"system description {path}: connection names unknown component {comp!r}")
    orders = {}
    for attr in ("loopOrder", "initOrder"):
        order = tuple(master.get(attr, " ".join(components)).split())
        if sorted(order) != sorted(components):
            raise SystemError_(
                f"system description {path}: master {attr} {' '.join(order)!r} must name each "
                f"component once ({', '.join(components)})"
            )
        orders[attr] = order
    stop_when, delay = None, 0.0
    rule = master.find(f"{{{MASTER_NS}}}StopRule")
    if rule is not None:
        comp, _, var = rule.get("when", "").partition(".")
        if comp not in components or not var:
            raise SystemError_(
                f"system description {path}: StopRule when={rule.get('when')!r} must be "
                f"Component.variable of a component ({', '.join(components)})"
            )
        try:
            delay = float(rule.get("delay", "0"))
        except ValueError:
            delay = float("nan")
        if not (delay >= 0 and np.isfinite(delay)):
            raise SystemError_(f"system description {path}: StopRule delay={rule.get('delay')!r} must be >= 0 s")
        stop_when = (comp, var)
    return SystemSpec(
        stop_when=stop_when,
        stop_delay_s=delay,
        name=ssd.name,
        components=components,
        connections=connections,
        step_size=float(master.get("stepSize")),
        start_time=start,
        stop_time=stop,
        algorithm=master.get("algorithm", "gauss-seidel"),
        loop_order=orders["loopOrder"],
        init_order=orders["initOrder"],
        root=dest,
    )


def check_dependencies(spec: SystemSpec) -> list[tuple[str, str]]:
    """What a generic master derives from the FMUs alone (their ModelStructure dependencies and
    the connections): the scalar outputs and inputs in an order where each comes after what it
    depends on, returned as (component, variable). Raises SystemError_ naming the loop if the
    graph has an algebraic loop, or naming the component if ``spec.init_order`` lets a component
    leave initialisation before the source of an input one of its connected outputs depends on."""
    from fmpy import read_model_description

    deps: dict[tuple[str, str], set[tuple[str, str]]] = {}
    for comp, c in spec.components.items():
        md = read_model_description(str(c.fmu_path), validate=False)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        for o in md.outputs:  # no dependencies attribute: the output depends on every input
            names = [i.name for i in o.dependencies] if o.dependencies is not None else inputs
            deps[(comp, o.variable.name)] = {(comp, n) for n in names}
    source = {(b, sb): (a, sa) for a, sa, b, sb in spec.connections}
    for node, src in source.items():  # an input depends on the output feeding it
        deps.setdefault(node, set()).add(src)
    order: list[tuple[str, str]] = []
    state: dict[tuple[str, str], int] = {}

    def visit(node, trail):
        if state.get(node) == 2:
            return
        if state.get(node) == 1:
            loop = trail[trail.index(node) :] + [node]
            raise SystemError_("algebraic loop: " + " <- ".join(f"{c}.{n}" for c, n in loop))
        state[node] = 1
        for d in sorted(deps.get(node, ())):
            visit(d, trail + [node])
        state[node] = 2
        order.append(node)

    for node in sorted(deps):
        visit(node, [])
    rank = {c: i for i, c in enumerate(spec.init_order)}
    published = {a: set() for a in spec.components}
    for a, sa, _, _ in spec.connections:
        published[a].add(sa)
    for comp in spec.components:
        for out in published[comp]:
            for c_in, name in deps.get((comp, out), ()):
                src = source.get((c_in, name))
                if src is not None and rank[src[0]] >= rank[comp]:
                    raise SystemError_(
                        f"initialisation order {' '.join(spec.init_order)}: {comp}.{out} depends on "
                        f"{c_in}.{name}, fed by {src[0]}.{src[1]}, which leaves initialisation later"
                    )
    return order
