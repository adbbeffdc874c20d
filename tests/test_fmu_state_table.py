"""Every cell of the FMI 2.0 and FMI 3.0 Co-Simulation state tables, for every FMU (issue 23,
deliverable 1): each function is called in each state the FMU can be in, on a fresh instance
brought there, and the returned status is compared with the standard's table below.

The tables are written here from the standards' text, not from the FMUs' code:

- FMI 2.0.4, section 4.2.4 "State Machine of Calling Sequence from Master to Slave", the table
  of allowed function calls (modelica/fmi-standard, branch v2.0.x, docs/4_2_co-simulation_api.adoc),
  its columns instantiated, Initialization Mode, stepComplete, stepFailed, terminated, error
  (stepInProgress and stepCanceled never occur: doStep never returns fmi2Pending) and its
  conditions 1, 2, 3, 6, 7, 8 (quoted at CONDITIONS_2);
- FMI 3.0, sections 2.3 "State Machine and Semantics" (super state FMU State Settable, states
  Instantiated, Initialization Mode, Initialized, Terminated; branch v3.0.x,
  docs/2_3_common_states.adoc) and 4.2.1 "State: Step Mode" (docs/4_2_co-simulation_api.adoc),
  each state's "Allowed Function Calls"; after fmi3Error the FMU is in Terminated (2.3.1: "If any
  function called in super state FMU State Settable returns fmi3Error, the FMU enters state
  Terminated"), the column "error" below.

A cell the table leaves empty must return fmi*Error and log "<function>: illegal call in state
<state>". A cell it allows must succeed (fmi*OK), except where the standard itself says
otherwise for these FMUs: a capability the modelDescription.xml declares absent (directional
derivatives, input/output derivatives, event mode, structural parameters, Model Exchange)
must not be called at all (fmi*Error, the function named in the log), and an FMI 2.0 status
the slave cannot give is fmi2Discard (4.2.3). Where Reference-FMUs' masks differ from the
text (fmi3Set* in Terminated is allowed there), the text wins.
"""

from __future__ import annotations

import ctypes
from ctypes import byref, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p

import pytest
from fmpy.fmi1 import FMICallException

ALL_FMUS = ("PhantomContact", "PandaImpedance", "MotionGenerator")
H = 1e-3

# ---- FMI 2.0: the table of 4.2.4, the columns this FMU can be in ---------------------------
STATES_2 = ("instantiated", "initialization", "stepComplete", "stepFailed", "terminated", "error")
TABLE_2 = """
fmi2SetDebugLogging          x x x x x x
fmi2SetupExperiment          x . . . . .
fmi2EnterInitializationMode  x . . . . .
fmi2ExitInitializationMode   . x . . . .
fmi2Terminate                . . x x . .
fmi2Reset                    x x x x x x
fmi2GetReal                  . 2 x 8 x 7
fmi2GetInteger               . 2 x 8 x 7
fmi2GetBoolean               . 2 x 8 x 7
fmi2GetString                . 2 x 8 x 7
fmi2SetReal                  1 3 6 . . .
fmi2SetInteger               1 3 6 . . .
fmi2SetBoolean               1 3 6 . . .
fmi2SetString                1 3 6 . . .
fmi2GetFMUstate              x x x 8 x 7
fmi2SetFMUstate              x x x x x x
fmi2FreeFMUstate             x x x x x x
fmi2SerializedFMUstateSize   x x x x x x
fmi2SerializeFMUstate        x x x x x x
fmi2DeSerializeFMUstate      x x x x x x
fmi2GetDirectionalDerivative . x x 8 x 7
fmi2SetRealInputDerivatives  x x x . . .
fmi2GetRealOutputDerivatives . . x 8 x 7
fmi2DoStep                   . . x . . .
fmi2CancelStep               . . . . . .
fmi2GetStatus                . . x x x .
fmi2GetRealStatus            . . x x x .
fmi2GetIntegerStatus         . . x x x .
fmi2GetBooleanStatus         . . x x x .
fmi2GetStringStatus          . . x x x .
"""
CONDITIONS_2 = {
    "1": "a variable with variability != constant that has initial = exact or approx (not an input)",
    "2": "a variable with causality = output or listed under <ModelStructure><InitialUnknowns>",
    "3": "a variable with variability != constant that has initial = exact, or causality = input",
    "6": "a variable with causality = input or (causality = parameter and variability = tunable)",
    "7": "always, but retrieved values are usable for debugging only",
    "8": "always, but if status is other than fmi2Terminated, retrieved values are usable for debugging only",
}

# ---- FMI 3.0: the allowed calls of each state (2.3, 4.2.1) ----------------------------------
STATES_3 = ("Instantiated", "InitializationMode", "StepMode", "Terminated", "error")
TABLE_3 = """
fmi3SetDebugLogging          x x x x x
fmi3Reset                    x x x x x
fmi3GetFMUState              x x x x x
fmi3SetFMUState              x x x x x
fmi3FreeFMUState             x x x x x
fmi3SerializedFMUStateSize   x x x x x
fmi3SerializeFMUState        x x x x x
fmi3DeserializeFMUState      x x x x x
fmi3EnterInitializationMode  x . . . .
fmi3ExitInitializationMode   . x . . .
fmi3Terminate                . . x . .
fmi3GetFloat64               x x x x x
fmi3GetInt32                 x x x x x
fmi3GetBoolean               x x x x x
fmi3GetString                x x x x x
fmi3SetFloat64               a e s . .
fmi3SetInt32                 a e s . .
fmi3SetBoolean               a e s . .
fmi3SetString                a e s . .
fmi3DoStep                   . . x . .
"""
CONDITIONS_3 = {
    "a": "Instantiated: variability != constant and initial = exact or approx (inputs and parameters)",
    "e": "Initialization Mode: variability != constant and initial = exact (inputs and parameters)",
    "s": "Step Mode: causality = input, or causality = parameter and variability = tunable",
}
NEVER_3 = (
    "fmi3EnterEventMode",
    "fmi3EnterStepMode",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3GetOutputDerivatives",
    "fmi3GetNumberOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3GetNumberOfVariableDependencies",
)
"""Capabilities the FMUs declare absent (hasEventMode, structural parameters, derivatives, per-
element dependencies, Model Exchange): "must not be called", so fmi3Error in every state."""


def _table(text: str, states: tuple[str, ...]) -> dict[str, dict[str, str]]:
    rows = {}
    for line in text.strip().splitlines():
        fn, *cells = line.split()
        assert len(cells) == len(states), line
        rows[fn] = dict(zip(states, cells))
    return rows


# ---- bringing a fresh instance into a state --------------------------------------------------


def _into(s, version: int, state: str) -> None:
    """Drive the fresh instance ``s`` into ``state`` through legal calls."""
    f = s.fmu
    if state in ("instantiated", "Instantiated"):
        return
    if state in ("stepFailed",):  # the MotionGenerator without a path: done at once, ends at once
        f.setReal([s.vr["stop_delay"]], [0.0])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    if state in ("initialization", "InitializationMode"):
        return
    f.exitInitializationMode()
    if state in ("stepComplete", "StepMode"):
        return
    if state == "stepFailed":
        with pytest.raises(FMICallException) as exc:
            f.doStep(0.0, H)
        assert exc.value.status == 2  # fmi2Discard: the slave asks to end the simulation
        return
    if state == "error":
        with pytest.raises(FMICallException):
            f.doStep(0.0, 0.0)  # communicationStepSize must be > 0
        return
    f.doStep(0.0, H)
    f.terminate()


def _reachable(name: str, state: str) -> bool:
    """stepFailed: only an FMU that asks to end the simulation (the MotionGenerator) gets there."""
    return state != "stepFailed" or name == "MotionGenerator"


# ---- the variables a cell's call acts on -----------------------------------------------------


def _pick(s, type_: str, kind: str):
    """A variable of FMI type ``type_`` (FMI 2.0 names): kind 'output', 'input', 'fixed' or
    'tunable' (parameters), or None when the FMU has none."""
    for v in s.md.modelVariables:
        if v.type != type_ or v.causality == "independent":
            continue
        if kind in ("output", "input") and v.causality == kind:
            return v
        if kind in ("fixed", "tunable") and v.causality == "parameter" and v.variability == kind:
            return v
    return None


_C = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}
_C3 = {"Real": c_double, "Integer": ctypes.c_int32, "Boolean": c_bool, "String": c_char_p}
_TYPE_OF = {
    "Real": "Real",
    "Integer": "Integer",
    "Boolean": "Boolean",
    "String": "String",
    "Float64": "Real",
    "Int32": "Integer",
}


def _value(v, ctype):
    if ctype is c_char_p:
        return c_char_p((v.start or "").encode())
    start = v.start if v.start is not None else 0
    if isinstance(start, str):
        start = {"true": 1, "false": 0}.get(start, start)
    return ctype(type(ctype().value)(float(start)) if ctype is not c_bool else bool(start))


# ---- one call ----------------------------------------------------------------------------------


def _raw(s, fn):
    dll = s.fmu.dll if s.version == 2 else s.fmu.slave.dll
    f = dll[fn]
    f.restype, f.argtypes = c_int, None
    return f


def _call(s, fn: str, var, donor) -> int:
    """Call ``fn`` on ``s`` with well-formed arguments (on ``var`` for get/set); its status."""
    c = c_void_p(s.fmu.component)
    f = _raw(s, fn)
    v3 = s.version == 3
    base = fn[4:]
    if base in ("SetDebugLogging",):
        return f(c, c_int(1) if not v3 else c_bool(True), c_size_t(0), None)
    if base == "SetupExperiment":
        return f(c, c_int(0), c_double(0.0), c_double(0.0), c_int(0), c_double(0.0))
    if base == "EnterInitializationMode" and v3:
        return f(c, c_bool(False), c_double(0.0), c_double(0.0), c_bool(False), c_double(0.0))
    if base in ("EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset", "CancelStep"):
        return f(c)
    if base.startswith(("Get", "Set")) and var is not None and base[3:] in _TYPE_OF:
        ctype = (_C3 if v3 else _C)[var.type]
        vr = (c_uint * 1)(var.valueReference)
        buf = (ctype * 1)(_value(var, ctype).value) if base.startswith("Set") else (ctype * 1)()
        return f(c, vr, c_size_t(1), buf, c_size_t(1)) if v3 else f(c, vr, c_size_t(1), buf)
    state = donor()  # a fresh FMU state of another instance of the same FMU, at StepComplete
    if base in ("GetFMUstate", "GetFMUState"):
        out = c_void_p()
        return f(c, byref(out))
    if base in ("SetFMUstate", "SetFMUState"):
        return f(c, state)
    if base in ("FreeFMUstate", "FreeFMUState"):
        return f(c, byref(state))
    if base in ("SerializedFMUstateSize", "SerializedFMUStateSize"):
        return f(c, state, byref(c_size_t()))
    size = c_size_t()
    assert (
        _raw(s, f"fmi{s.version}SerializedFMUstateSize" if not v3 else "fmi3SerializedFMUStateSize")(
            c, state, byref(size)
        )
        == 0
    )
    data = ctypes.create_string_buffer(size.value)
    if base in ("SerializeFMUstate", "SerializeFMUState"):
        return f(c, state, data, size)
    if base in ("DeSerializeFMUstate", "DeserializeFMUState"):
        assert _raw(s, "fmi2SerializeFMUstate" if not v3 else "fmi3SerializeFMUState")(c, state, data, size) == 0
        return f(c, data, size, byref(c_void_p()))
    if base == "DoStep":
        t = c_double(H if s.fmu_time else 0.0)
        if v3:
            return f(
                c, t, c_double(H), c_bool(True), byref(c_bool()), byref(c_bool()), byref(c_bool()), byref(c_double())
            )
        return f(c, t, c_double(H), c_int(1))
    if base == "GetDirectionalDerivative":
        return f(c, None, c_size_t(0), None, c_size_t(0), None, None)
    if base in ("SetRealInputDerivatives", "GetRealOutputDerivatives"):
        return f(c, None, c_size_t(0), None, None)
    kinds = {
        "GetStatus": (0, c_int),
        "GetRealStatus": (2, c_double),
        "GetIntegerStatus": (0, c_int),
        "GetBooleanStatus": (3, c_int),
        "GetStringStatus": (1, c_char_p),
    }
    if base in kinds:  # fmi2DoStepStatus 0, fmi2PendingStatus 1, fmi2LastSuccessfulTime 2, fmi2Terminated 3
        kind, ctype = kinds[base]
        return f(c, c_int(kind), byref(ctype()))
    # the FMI 3.0 functions of absent capabilities: arguments that would be well formed
    if base in ("GetNumberOfContinuousStates", "GetNumberOfEventIndicators"):
        return f(c, byref(c_size_t()))
    if base == "GetNumberOfVariableDependencies":
        return f(c, c_uint(0), byref(c_size_t()))
    if base in ("GetDirectionalDerivative", "GetAdjointDerivative"):
        return f(c, None, c_size_t(0), None, c_size_t(0), None, c_size_t(0), None, c_size_t(0))
    if base == "GetOutputDerivatives":
        return f(c, None, c_size_t(0), None, None, c_size_t(0))
    if base == "GetContinuousStates":
        return f(c, None, c_size_t(0))
    return f(c)


# ---- expectations from the table ----------------------------------------------------------------

OK, DISCARD, ERROR = 0, 2, 3
UNSUPPORTED_2 = ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives")
"""providesDirectionalDerivative = false, canInterpolateInputs = false, maxOutputDerivativeOrder = 0."""
UNAVAILABLE_2 = ("fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetStringStatus")
"""fmi2DoStepStatus and fmi2PendingStatus exist only after fmi2Pending; FMI 2.0 defines no
integer status: "If a status is required which cannot be retrieved by the slave it returns
fmi2Discard" (4.2.3)."""


def _expected(version: int, fn: str, cell: str, var) -> int:
    if cell in (".", "never"):
        return ERROR
    if fn in UNSUPPORTED_2:
        return ERROR
    if fn in UNAVAILABLE_2:
        return DISCARD
    if cell == "1":  # instantiated: condition 1 leaves inputs out (no initial attribute), but it
        return OK  # binds the master: fmpy sets inputs there, Reference-FMUs and ours take them
    if cell in ("6", "s"):  # inputs and tunable parameters
        return OK if var.causality == "input" or var.variability == "tunable" else ERROR
    return OK


def _variables_of(s, fn: str):
    """The variables a get/set cell is checked on (each side of its condition), or [None]."""
    base = fn[4:]
    if not base.startswith(("Get", "Set")) or "FMU" in base or "Status" in base or "Derivative" in base:
        return [None]
    type_ = _TYPE_OF.get(base[3:])
    if type_ is None:
        return [None]
    kinds = ("output", "fixed") if base.startswith("Get") else ("input", "fixed", "tunable")
    return [v for v in (_pick(s, type_, k) for k in kinds) if v is not None]


def _state_name(version: int, state: str) -> str:
    return {
        "instantiated": "Instantiated",
        "initialization": "InitializationMode",
        "stepComplete": "StepComplete",
        "stepFailed": "StepFailed",
        "terminated": "Terminated",
        "error": "Error",
    }.get(state, state)


def _check_table(fmu_sets, version, name, open_slave, table, states):
    path = fmu_sets[version][name]
    donor_slave = open_slave(path)
    _into(donor_slave, version, "stepComplete" if version == 2 else "StepMode")
    get_state = _raw(donor_slave, "fmi2GetFMUstate" if version == 2 else "fmi3GetFMUState")

    def donor():
        st = c_void_p()
        assert get_state(c_void_p(donor_slave.fmu.component), byref(st)) == 0
        return st

    wrong, covered, no_variable = [], set(), set()
    for fn, cells in table.items():
        probe = open_slave(path)
        variables = _variables_of(probe, fn)
        probe.free()
        if not variables:  # e.g. no String variable: the typed get/set has nothing to act on
            no_variable.add(fn)
        for state in states:
            if not _reachable(name, state):
                continue
            for var in variables:
                s = open_slave(path)
                _into(s, version, state)
                s.fmu_time = state in ("terminated", "Terminated")  # one step was taken
                n = len(s.messages)
                got = _call(s, fn, var, donor)
                want = _expected(version, fn, cells[state], var)
                logged = [text for st, text in s.messages[n:] if st >= ERROR]
                what = f"{fn} in {state} ({cells[state]}{'' if var is None else ', ' + var.name})"
                if got != want:
                    wrong.append(f"{what}: status {got}, the table says {want} ({logged})")
                elif cells[state] == "." and not any(
                    f"{fn}: illegal call in state {_state_name(version, state)}" in t for t in logged
                ):
                    wrong.append(f"{what}: refused without naming the function and the state: {logged}")
                elif got == ERROR and not any(fn in t for t in logged):
                    wrong.append(f"{what}: error without a message naming {fn}: {logged}")
                covered.add((fn, state))
                s.free()
    assert not wrong, "\n".join(wrong)
    assert all(fn[4:7] in ("Get", "Set") for fn in no_variable), no_variable
    assert covered == {(fn, st) for fn in table if fn not in no_variable for st in states if _reachable(name, st)}
    return len(covered)


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL_FMUS)
def test_fmi2_state_table(fmu_sets, name, open_slave):
    _check_table(fmu_sets, 2, name, open_slave, _table(TABLE_2, STATES_2), STATES_2)


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL_FMUS)
def test_fmi3_state_table(fmu_sets, name, open_slave):
    table = _table(TABLE_3, STATES_3)
    table.update({fn: dict.fromkeys(STATES_3, "never") for fn in NEVER_3})
    _check_table(fmu_sets, 3, name, open_slave, table, STATES_3)


@pytest.mark.parametrize("version", (2, 3))
def test_capabilities_the_tables_rely_on_are_declared_absent(fmu_sets, version):
    """The cells answered "not supported" rest on these flags of the modelDescription.xml."""
    from fmpy import read_model_description

    for name in ALL_FMUS:
        cs = read_model_description(str(fmu_sets[version][name])).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
        assert not cs.providesDirectionalDerivative and not cs.canInterpolateInputs
        assert not cs.maxOutputDerivativeOrder
        if version == 3:
            assert not cs.hasEventMode and not cs.providesAdjointDerivatives


def test_fmi3_gets_start_values_in_instantiated(fmu_sets, open_slave):
    """FMI 3.0 2.3.2: in Instantiated, fmi3Get* returns the start values of modelDescription.xml."""
    s = open_slave(fmu_sets[3]["PandaImpedance"])
    inp = next(v for v in s.md.modelVariables if v.causality == "input" and v.type == "Real")
    par = next(v for v in s.md.modelVariables if v.causality == "parameter" and v.type == "Real")
    assert s.fmu.getReal([par.valueReference, inp.valueReference]) == [float(par.start), float(inp.start)]
