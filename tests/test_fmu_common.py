"""The shared FMI glue, exercised through every built FMU: validation, simulate_fmu with the
defaults, exported symbols, the call-sequence state machine, argument and step checks."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from models.variables import parameter_values
from robust_core.params import SimParams

ALL_FMUS = ("PhantomContact", "PandaImpedance", "MotionGenerator")


def _initialised(open_slave, path):
    s = open_slave(path)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    return s


def _fails(s, call, *args, expect: str | None = None):
    """The call gives fmi2Error (FMICallException) and logs an error naming ``expect``."""
    n = len(s.messages)
    with pytest.raises(FMICallException) as exc:
        call(*args)
    assert exc.value.status == 3, exc.value
    new = [text for status, text in s.messages[n:] if status == 3]
    assert new, f"{getattr(call, '__name__', call)}: no error logged"
    if expect is not None:
        assert any(expect in t for t in new), f"{expect!r} not in {new}"
    return new


BOTH = [pytest.param(v, n, id=f"fmi{v}-{n}") for v in (2, 3) for n in ALL_FMUS]
"""(FMI version, FMU): every abuse case runs on both builds of each model.c."""

FMI3_NAMES = {
    "GetReal": "GetFloat64",
    "SetReal": "SetFloat64",
    "GetInteger": "GetInt32",
    "SetInteger": "SetInt32",
    "GetFMUstate": "GetFMUState",
    "SetFMUstate": "SetFMUState",
}


def fn(version: int, name: str) -> str:
    """The C function name of FMI 2.0 call ``name`` (without prefix) in ``version``."""
    return f"fmi2{name}" if version == 2 else f"fmi3{FMI3_NAMES.get(name, name)}"


@pytest.mark.parametrize("version,name", BOTH)
def test_validate_fmu_finds_no_problem(fmu_sets, version, name):
    assert validate_fmu(str(fmu_sets[version][name])) == []


@pytest.mark.parametrize("version,name", BOTH)
def test_archive_layout(fmu_sets, version, name):
    from fmpy import read_model_description

    path = fmu_sets[version][name]
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert f"binaries/{'linux64' if version == 2 else 'x86_64-linux'}/{name}.so" in names
    # a source FMU: every listed source is in sources/, and the glue of the other version is not
    md = read_model_description(str(path))
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert {"model.c", "cosimulation.c", f"fmi{version}Functions.c", "model_variables.c"} <= set(listed)
    assert {f"sources/{f}" for f in listed} <= names
    assert f"sources/fmi{5 - version}Functions.c" not in names


@pytest.mark.parametrize("version,name", BOTH)
def test_simulate_fmu_with_defaults(fmu_sets, version, name):
    from fmpy import read_model_description

    path = str(fmu_sets[version][name])
    exp = read_model_description(path).defaultExperiment
    res = simulate_fmu(path)
    for col in res.dtype.names:
        assert np.all(np.isfinite(res[col].astype(float))), col
    # ran to the default stop time at the default step (the FMUs refuse other steps)
    assert res["time"][-1] == pytest.approx(float(exp.stopTime), abs=1e-9)
    assert np.allclose(np.diff(res["time"]), float(exp.stepSize))


def _fmi3_functions() -> set[str]:
    """Every function the FMI 3.0 standard header declares (fmpy ships the headers)."""
    import re
    from pathlib import Path

    import fmpy

    text = (Path(fmpy.__file__).parent / "c-code" / "fmi3Functions.h").read_text()
    return set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", text))


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm not installed")
@pytest.mark.parametrize("version,name", BOTH)
def test_only_fmi_symbols_exported(fmu_sets, version, name, tmp_path):
    plat = "linux64" if version == 2 else "x86_64-linux"
    with zipfile.ZipFile(fmu_sets[version][name]) as z:
        so = z.extract(f"binaries/{plat}/{name}.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", so], capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert f"fmi{version}DoStep" in symbols
    assert [s for s in symbols if not s.startswith(f"fmi{version}")] == []
    if version == 3:  # the standard requires every function, supported or not
        declared = _fmi3_functions()
        assert len(declared) > 70 and declared - set(symbols) == set()


@pytest.mark.parametrize("version,name", BOTH)
def test_call_sequence_violations(fmu_sets, version, name, open_slave):
    s = open_slave(fmu_sets[version][name])
    f = s.fmu
    out_vr = next(v.valueReference for v in s.md.modelVariables if v.causality == "output" and v.type == "Real")
    _fails(s, f.doStep, 0.0, 1e-3, expect=f"{fn(version, 'DoStep')}: illegal call in state Instantiated")
    _fails(s, f.exitInitializationMode, expect="illegal call in state Instantiated")
    if version == 2:  # FMI 3.0 gets the start values in Instantiated (2.3.2)
        _fails(s, f.getReal, [out_vr], expect=f"{fn(version, 'GetReal')}: illegal call in state Instantiated")
    _fails(s, f.terminate, expect=f"{fn(version, 'Terminate')}: illegal call")
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    _fails(s, f.enterInitializationMode, expect="illegal call in state InitializationMode")
    if version == 2:
        _fails(s, f.setupExperiment, None, 0.0, None, expect="fmi2SetupExperiment: illegal call")
    _fails(s, f.doStep, 0.0, 1e-3, expect="illegal call in state InitializationMode")
    f.exitInitializationMode()
    _fails(
        s, f.exitInitializationMode, expect=f"illegal call in state {'StepComplete' if version == 2 else 'StepMode'}"
    )
    f.doStep(0.0, 1e-3)
    f.terminate()
    _fails(s, f.doStep, 1e-3, 1e-3, expect="illegal call in state Terminated")
    _fails(s, f.setReal, [out_vr], [0.0], expect=f"{fn(version, 'SetReal')}: illegal call in state Terminated")
    f.getReal([out_vr])  # reading results after terminate is legal
    f.reset()
    f.setupExperiment(startTime=0.0)  # legal again after reset
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)


STEP_ERRORS = [
    ((0.0, 0.0), "communicationStepSize h = 0 must be finite and > 0"),
    ((0.0, -1e-3), "communicationStepSize h = -0.001"),
    ((0.0, float("nan")), "communicationStepSize"),
    ((0.5, 1e-3), "currentCommunicationPoint = 0.5 does not match the model time 0"),
    ((0.0, 2e-3), "differs from the fixed step"),  # after one step of 1 ms
    ((0.0, 1e-3), "does not match the model time"),  # after one step: t = 1 ms
]


@pytest.mark.parametrize("version,name", BOTH)
@pytest.mark.parametrize("case", range(len(STEP_ERRORS)))
def test_a_step_error_leaves_only_reset_free_or_a_restored_state(fmu_sets, version, name, case, open_slave):
    """FMI 2.0 2.1.3 / FMI 3.0 2.3.1: after a doStep returned an error the instance takes no
    step, input or parameter; getters (diagnostics), reset, free and restoring a state taken
    before do."""
    (t, h), expect = STEP_ERRORS[case]
    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    out_vr = next(v.valueReference for v in s.md.modelVariables if v.causality == "output" and v.type == "Real")
    if case >= 4:
        f.doStep(0.0, 1e-3)
    saved = f.getFMUstate()
    _fails(s, f.doStep, t, h, expect=expect)
    _fails(s, f.doStep, 1e-3 if case >= 4 else 0.0, 1e-3, expect="illegal call in state Error")
    inp = next((v for v in s.md.modelVariables if v.causality == "input"), None)
    if inp is not None:
        _fails(s, f.setReal, [inp.valueReference], [0.0], expect="illegal call in state Error")
    _fails(s, f.terminate, expect="illegal call in state Error")
    f.getReal([out_vr])  # diagnostics stay legal
    f.setFMUstate(saved)  # back before the error: steps go on from there
    f.doStep(1e-3 if case >= 4 else 0.0, 1e-3)
    f.freeFMUstate(saved)
    _fails(s, f.doStep, 0.0, 0.0, expect="communicationStepSize")
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)


@pytest.mark.parametrize("version,name", BOTH)
def test_communication_steps_at_the_fixed_step(fmu_sets, version, name, open_slave):
    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    last = None
    for n in range(50):
        last = f.doStep(n * 1e-3, 1e-3)
    if version == 2:
        from fmpy.fmi2 import fmi2LastSuccessfulTime

        assert f.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.05, abs=1e-15)
    else:  # lastSuccessfulTime, and the independent variable time (value reference after the declared)
        assert last[3] == pytest.approx(0.05, abs=1e-15) and last[:3] == (False, False, False)
        time_var = next(v for v in s.md.modelVariables if v.causality == "independent")
        assert time_var.name == "time" and f.getReal([time_var.valueReference])[0] == last[3]


@pytest.mark.parametrize("version,name", BOTH)
def test_time_comes_from_the_step_counter(fmu_sets, version, name, open_slave):
    s = open_slave(fmu_sets[version][name])
    f = s.fmu
    f.setupExperiment(startTime=0.25)
    f.enterInitializationMode()
    f.exitInitializationMode()
    t = 0.25
    h = 1e-3
    for _ in range(1000):  # a master accumulating t += h drifts by rounding; within tolerance
        last = f.doStep(t, h)
        t += h
    assert t != 0.25 + 1000 * h  # the accumulated sum did drift (else this test proves nothing)
    # the FMU's time is exactly startTime + n h, not the accumulated sum
    if version == 2:
        from fmpy.fmi2 import fmi2LastSuccessfulTime

        assert f.getRealStatus(fmi2LastSuccessfulTime) == 0.25 + 1000 * h
    else:
        assert last[3] == 0.25 + 1000 * h


@pytest.mark.parametrize("version,name", BOTH)
def test_unsupported_and_bad_arguments(fmu_sets, version, name, open_slave):
    from ctypes import c_size_t

    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    if version == 2:
        _fails(s, f.cancelStep, expect="fmi2CancelStep: illegal call in state StepComplete")
        _fails(
            s,
            f.fmi2GetDirectionalDerivative,
            f.component,
            None,
            0,
            None,
            0,
            None,
            None,
            expect="fmi2GetDirectionalDerivative: not supported",
        )
        # NULL arrays with nvr > 0, through the raw C entry points
        _fails(s, f.fmi2GetReal, f.component, None, 1, None, expect="NULL")
        _fails(s, f.fmi2SetReal, f.component, None, 2, None, expect="NULL")
        _fails(s, f.fmi2GetFMUstate, f.component, None, expect="NULL")
    else:
        _fails(s, f.fmi3EnterEventMode, f.component, expect="fmi3EnterEventMode: not supported")
        _fails(s, f.fmi3GetNumberOfContinuousStates, f.component, ctypes.byref(c_size_t()), expect="not supported")
        _fails(s, f.fmi3GetFloat64, f.component, None, 1, None, 1, expect="NULL")
        _fails(s, f.fmi3SetFloat64, f.component, None, 2, None, 2, expect="NULL")
        vr = (ctypes.c_uint * 1)(next(iter(s.vr.values())))
        _fails(
            s,
            f.fmi3GetFloat64,
            f.component,
            vr,
            1,
            (ctypes.c_double * 2)(),
            2,
            expect="nValues = 2 differs from nValueReferences = 1",
        )
        _fails(s, f.fmi3DoStep, f.component, 0.0, 1e-3, False, None, None, None, None, expect="is NULL")
    # a state that is not one of ours
    junk = ctypes.create_string_buffer(b"x" * 200)
    if version == 2:
        _fails(
            s,
            f.fmi2DeSerializeFMUstate,
            f.component,
            junk,
            200,
            ctypes.byref(ctypes.c_void_p()),
            expect="not a state of this FMU",
        )
    else:
        _fails(
            s,
            f.fmi3DeserializeFMUState,
            f.component,
            ctypes.cast(junk, ctypes.POINTER(ctypes.c_ubyte)),
            200,
            ctypes.byref(ctypes.c_void_p()),
            expect="not a state of this FMU",
        )
    # an unknown value reference
    unknown = max(s.vr.values()) + 1000
    _fails(s, f.getReal, [unknown], expect=str(unknown))
    _fails(s, f.setInteger, [unknown], [1], expect=str(unknown))
    _fails(s, f.setDebugLogging, True, ["noSuchCategory"], expect="noSuchCategory")
    f.setDebugLogging(True, ["logAll"])


@pytest.mark.parametrize("version,name", BOTH)
def test_outputs_and_wrong_types_are_refused_by_the_shared_accessors(fmu_sets, version, name, open_slave):
    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    out = next(v for v in s.md.modelVariables if v.causality == "output" and v.type == "Real")
    _fails(s, f.setReal, [out.valueReference], [0.0], expect=f"({out.name}) is an output and cannot be set")
    real = next(v for v in s.md.modelVariables if v.type == "Real" and v.causality != "independent")
    _fails(s, f.getInteger, [real.valueReference], expect=f"({real.name}) is of type Real, not Integer")
    inp = next(v for v in s.md.modelVariables if v.causality == "input")
    _fails(s, f.setReal, [inp.valueReference], [math.inf], expect=f"input {inp.name} = inf is invalid: must be finite")


@pytest.mark.parametrize("version,name", BOTH)
def test_outputs_do_not_feed_through_inputs_they_are_declared_independent_of(fmu_sets, version, name, open_slave):
    """ModelStructure/Outputs: an input set after a step leaves every output whose declared
    dependencies omit it bit for bit unchanged (an output without the attribute depends on all)."""
    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    f.doStep(0.0, 1e-3)
    md = s.md
    getter = {"Real": f.getReal, "Integer": f.getInteger, "Boolean": f.getBoolean}

    def outputs():
        return {o.variable.name: getter[o.variable.type]([o.variable.valueReference])[0] for o in md.outputs}

    checked = 0
    for inp in (v for v in md.modelVariables if v.causality == "input"):
        before = outputs()
        old = f.getReal([inp.valueReference])[0]
        f.setReal([inp.valueReference], [old + 0.01])
        after = outputs()
        for o in md.outputs:
            if o.dependencies is not None and inp not in o.dependencies:
                assert after[o.variable.name] == before[o.variable.name], (o.variable.name, inp.name)
                checked += 1
        f.setReal([inp.valueReference], [old])
    assert checked > 0


@pytest.mark.parametrize("name", ALL_FMUS)
def test_initial_unknowns_do_not_depend_on_inputs_they_are_declared_independent_of(fmus, name, open_slave):
    """ModelStructure/InitialUnknowns: an input changed in initialisation mode leaves every
    initial output whose declared dependencies omit it unchanged at exitInitializationMode, and
    a declared one does change (Panda.F_meas on F_ext; Motion.e_xy on p needs a path, and
    PhantomContact's outputs depend on all its inputs)."""
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(fmus[name]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    svs = root.findall("ModelVariables/ScalarVariable")
    deps = {}
    for u in root.findall("ModelStructure/InitialUnknowns/Unknown"):
        d = u.get("dependencies")
        deps[svs[int(u.get("index")) - 1].get("name")] = (
            None if d is None else {svs[int(i) - 1].get("name") for i in d.split()}
        )

    def initial(changed=None):
        s = open_slave(fmus[name])
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        if changed is not None:
            s.fmu.setReal([s.vr[changed]], [s.fmu.getReal([s.vr[changed]])[0] + 0.01])
        s.fmu.exitInitializationMode()
        out = {n: s.fmu.getReal([s.vr[n]])[0] for n in deps if s.var[n].type == "Real"}
        s.free()
        return out

    base = initial()
    checked = moved = 0
    for inp in (v.name for v in open_slave(fmus[name]).md.modelVariables if v.causality == "input"):
        after = initial(inp)
        for n, d in deps.items():
            if n not in base:
                continue
            if d is not None and inp not in d:
                assert after[n] == base[n], (n, inp)
                checked += 1
            elif after[n] != base[n]:
                moved += 1
    assert checked > 0
    if name == "PandaImpedance":
        assert moved > 0


@pytest.mark.parametrize("version,name", BOTH)
def test_fixed_parameters_cannot_change_after_initialisation(fmu_sets, version, name, open_slave):
    s = _initialised(open_slave, fmu_sets[version][name])
    f = s.fmu
    fixed = [v for v in s.md.modelVariables if v.causality == "parameter" and v.variability == "fixed"]
    assert fixed
    setter = {
        "Real": (f.setReal, float),
        "Integer": (f.setInteger, int),
        "Boolean": (f.setBoolean, bool),
        "String": (f.setString, str),
    }
    for v in fixed:
        setter_fn, conv = setter[v.type]
        _fails(
            s, setter_fn, [v.valueReference], [conv(v.start if v.start is not None else 0)], expect="fixed parameter"
        )


@pytest.mark.parametrize("name", ALL_FMUS)
def test_wrong_guid_and_type_are_refused(fmus, name, open_slave, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmus[name]))
    d = extract(str(fmus[name]), unzipdir=str(tmp_path / "x"))
    bad = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=d,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bad",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate()
    # Model Exchange is refused (raw call: fmpy's FMU2Model needs the ME entry points)
    from fmpy.fmi2 import defaultCallbacks, fmi2ModelExchange

    comp = bad.fmi2Instantiate(b"me", fmi2ModelExchange, md.guid.encode(), b"", ctypes.byref(defaultCallbacks), 0, 0)
    assert comp is None
    bad.freeLibrary()


@pytest.mark.parametrize("name", ALL_FMUS)
def test_wrong_token_and_interface_are_refused_fmi3(fmus3, name, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

    md = read_model_description(str(fmus3[name]))
    d = extract(str(fmus3[name]), unzipdir=str(tmp_path / "x"))
    log = []
    bad = FMU3Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=d,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bad",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg))
    assert any(b"instantiation token" in m for m in log)
    cb = fmi3LogMessageCallback(lambda env, status, cat, msg: log.append(msg))
    me = bad.fmi3InstantiateModelExchange(b"me", md.guid.encode(), b"", False, False, None, cb)
    assert me is None and any(b"Co-Simulation only" in m for m in log)
    bad.freeLibrary()


@pytest.mark.parametrize("version,name", BOTH)
def test_model_start_values_equal_the_model_description(fmu_sets, version, name, open_slave):
    """The generated model_start_values (C) and modelDescription.xml: read back in
    initialisation mode, every variable with a start equals it."""
    s = open_slave(fmu_sets[version][name])
    f = s.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    checked = 0
    for v in s.md.modelVariables:
        if v.start is None:
            continue
        vr = [v.valueReference]
        if v.type == "Real":
            got, want = f.getReal(vr)[0], float(v.start)
        elif v.type == "Integer":
            got, want = f.getInteger(vr)[0], int(v.start)
        elif v.type == "Boolean":
            got, want = bool(f.getBoolean(vr)[0]), str(v.start).lower() in ("true", "1")
        else:
            got, want = f.getString(vr)[0], v.start
            got = got.decode() if isinstance(got, bytes) else got  # fmpy: bytes (FMI 2), str (FMI 3)
        assert got == want, f"{name}.{v.name}: model.c starts at {got!r}, modelDescription.xml at {want!r}"
        checked += 1
    assert checked > 10


@pytest.mark.parametrize("name", ALL_FMUS)
def test_parameters_start_at_the_parameter_set_defaults(fmus, name, open_slave):
    """Every FMU parameter fed from SimParams (the mapping is the declaration, read here, not a
    copy) starts, as the built FMU reports it, at the SimParams default; and every parameter
    the FMU declares is either fed from SimParams or set by the run (q0, the files, the stop
    delay of the scenario's StopRule)."""
    fed = parameter_values(SimParams())[name]
    s = open_slave(fmus[name])
    f = s.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    params = {v.name: v for v in s.md.modelVariables if v.causality == "parameter"}
    assert set(params) - set(fed) <= (
        {f"q0[{i}]" for i in range(1, 8)} | {"path_file", "surface_file", "motion_file", "stop_delay"}
    )
    for pname, want in fed.items():
        v = params[pname]
        if v.type == "Boolean":  # parameter_values gives 0.0 / 1.0, the description "true" / "false"
            got = f.getBoolean([v.valueReference])[0]
            assert bool(got) == bool(want) and (str(v.start).lower() == "true") == bool(want), (pname, got, v.start)
            continue
        got = f.getInteger([v.valueReference])[0] if v.type == "Integer" else f.getReal([v.valueReference])[0]
        assert got == want and float(v.start) == want, (pname, got, v.start, want)


@pytest.mark.parametrize("version,name", BOTH)
def test_reset_restores_start_values(fmu_sets, version, name, open_slave):
    s = open_slave(fmu_sets[version][name])
    f = s.fmu
    real_params = [v for v in s.md.modelVariables if v.causality == "parameter" and v.type == "Real"]
    v = real_params[0]
    start = float(v.start)
    f.setReal([v.valueReference], [start * 2 + 1.0])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    assert f.getReal([v.valueReference])[0] == start * 2 + 1.0
    f.reset()
    f.enterInitializationMode()
    assert f.getReal([v.valueReference])[0] == start


_CHILD = {
    2: """
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \\
    fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi1 import calloc, free
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(lambda e, n, s, c, m: log.append(m))
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName='x')
f.instantiate(callbacks=cb)
""",
    3: """
from fmpy.fmi3 import FMU3Slave
f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName='x')
f.instantiate(logMessage=lambda e, s, c, m: log.append(m))
""",
}


@pytest.mark.parametrize("version,name", BOTH)
def test_errors_go_to_the_logger_only(fmu_sets, version, name, tmp_path):
    """Nothing on the process's stdout: run a failing call in a child and read its stdout."""
    code = f"""
import sys
from fmpy import read_model_description, extract
p = {str(fmu_sets[version][name])!r}
md = read_model_description(p)
d = extract(p, unzipdir={str(tmp_path / "u")!r})
log = []
{_CHILD[version]}
try:
    f.doStep(0.0, 1e-3)
except Exception:
    pass
f.freeInstance()
sys.stderr.write(str(len(log)))
"""
    import sys

    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    assert r.stderr.strip().endswith("1")


# -- the build ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_build_skips_up_to_date_and_rebuilds_stale(tmp_path):
    import os

    from models.build import build_fmus

    path = build_fmus(tmp_path, names=["PhantomContact"])["PhantomContact"]
    assert path == tmp_path / "PhantomContact.fmu"
    first = path.stat().st_mtime_ns
    assert build_fmus(tmp_path, names=["PhantomContact"])["PhantomContact"].stat().st_mtime_ns == first
    os.utime(path, (1_000_000, 1_000_000))  # now older than every source: stale
    rebuilt = build_fmus(tmp_path, names=["PhantomContact"])["PhantomContact"]
    assert rebuilt.stat().st_mtime > 1_000_000
    assert validate_fmu(str(rebuilt)) == []
    forced_before = rebuilt.stat().st_mtime_ns
    assert (
        build_fmus(tmp_path, names=["PhantomContact"], force=True)["PhantomContact"].stat().st_mtime_ns >= forced_before
    )


def test_a_source_edited_during_the_build_leaves_the_fmu_stale(tmp_path, monkeypatch):
    import os

    import models.build as build

    edited = tmp_path / "edited.h"  # stands in for a source an engineer saves mid-build
    edited.write_text("")
    os.utime(edited, (1_000_000, 1_000_000))
    real_sources, real_run = build._sources, build._run
    monkeypatch.setattr(build, "_sources", lambda name: real_sources(name) + [edited])

    def run(cmd):
        result = real_run(cmd)
        if "--build" in cmd:
            edited.touch()  # saved while the compiler ran: this build did not see it
        return result

    monkeypatch.setattr(build, "_run", run)
    out = tmp_path / "fmus"
    path = build.build_fmus(out, names=["PhantomContact"], force=True)["PhantomContact"]
    assert validate_fmu(str(path)) == []
    assert build._stale(path, build._sources("PhantomContact"))


def test_build_of_an_unknown_fmu_is_one_clear_error(tmp_path):
    from models.build import BuildError, build_fmus

    with pytest.raises(BuildError, match="NoSuchFMU"):
        build_fmus(tmp_path, names=["NoSuchFMU"])


@pytest.mark.slow
def test_cli_build_prints_one_path_per_line(tmp_path, capsys):
    from models.build import available_fmus
    from robust_cli.main import main

    assert main(["build", "--out", str(tmp_path)]) == 0  # both FMI versions by default
    lines = capsys.readouterr().out.splitlines()
    assert lines == (
        [str(tmp_path / f"{n}.fmu") for n in available_fmus()]
        + [str(tmp_path / "fmi3" / f"{n}.fmu") for n in available_fmus()]
    )
    for line in lines:
        assert zipfile.is_zipfile(line)
