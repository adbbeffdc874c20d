"""One declaration per FMU variable.

A :class:`Variable` says everything an FMU variable is: name, FMI type, causality, variability,
unit, start, range, description and, for a parameter fed from the one parameter set, the
``SimParams`` key it comes from. Those parameters are declared where the number lives, as field
metadata in :mod:`robust_core.params` (``_fmu(...)``); this module adds the variables the
parameter set does not hold (the files, q0, the inputs and the outputs) and merges the two.

From the declarations :mod:`models.generate` writes each FMU's modelDescription.xml and the C
that the shared glue and the model read (value-reference enum, ModelData fields, accessor table,
start values) into ``models/build/variables/<FMU>/``.

:func:`parameter_values` is the SSP parameter mapping of :mod:`cosim.system`, and the tests read
:func:`declarations` too. Nothing here is FMI-2-specific: :mod:`models.generate` writes the FMI 2.0 and the FMI 3.0
description from the same :class:`Variable` list (vectors as scalars ``name[i]`` in both, so
one SSP connects either build; output dependencies as ``depends_on``, and as
``initial_depends_on`` where the value at exitInitializationMode reads more inputs).

Adding an FMU parameter: a field with ``metadata=_fmu(FMU, name, description, unit=..., min=...)``
in robust_core/params.py and its use (``D->name``) in that FMU's model.c (then
``python -m robust_core.params_doc`` rewrites the README's parameter table).

:data:`RECORDED` names the outputs a scan records (``cosim.run.RECORD_VARS``), and
:func:`declared_unit` gives an output's unit to what reads it (the STL signals of
``verify.signals``), so neither list retypes a declaration.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from robust_core.params import OBSERVATION_BRANCHES, SimParams

__all__ = [
    "Variable",
    "FmuDeclaration",
    "declarations",
    "parameter_values",
    "FMU_NAMES",
    "BASE_UNITS",
    "RECORDED",
    "recorded_outputs",
    "declared_unit",
]

FMU_NAMES = ("MotionGenerator", "PandaImpedance", "PhantomContact")

BASE_UNITS = {  # SI exponents of the units the FMUs use (FMI BaseUnit, SSP ssc:BaseUnit); one
    # spelling per unit, Modelica style ("N.m", never "Nm"), in the FMUs, the .ssd and the .ssv
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "s/m": {"s": 1, "m": -1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "kg": {"kg": 1},
}


@dataclass(frozen=True)
class Variable:
    """One FMU variable; ``size`` > 1 makes it the vector ``name[1]`` .. ``name[size]``
    (one value reference each, consecutive). ``unit`` and ``start`` may be one per element."""

    name: str
    type: str  # Real, Integer, Boolean, String
    causality: str  # parameter, input, output
    variability: str  # fixed, tunable, continuous, discrete
    description: str = ""
    size: int = 1
    unit: str | tuple[str, ...] | None = None
    start: Any = None  # None: zero (outputs), "" (String)
    min: float | None = None
    max: float | None = None
    min_open: bool = False  # min exclusive (FMI has no such attribute: checked in C only)
    key: str | None = None  # SimParams key ("contact.tissue_stiffness_N_per_m")
    choices: tuple[str, ...] | None = None  # str parameter: FMU Integer = index in choices
    depends_on: tuple[str, ...] | None = None  # outputs: the inputs they depend on (None = all)
    # the initial unknown's knowns in Initialization Mode: inputs, parameters (initial exact) and
    # "time" (startTime; FMI 2.0 declares no independent variable, so it is implied there);
    # None: those of depends_on (no parameter enters); depends_on None too: every known (FMI 2.0
    # 2.2.8 "InitialUnknowns", FMI 3.0 2.4.8)
    initial_depends_on: tuple[str, ...] | None = None

    def scalars(self) -> list[str]:
        return [self.name] if self.size == 1 else [f"{self.name}[{i}]" for i in range(1, self.size + 1)]

    def element(self, attr: Any, i: int) -> Any:
        return attr[i] if isinstance(attr, (tuple, list)) else attr


@dataclass(frozen=True)
class FmuDeclaration:
    name: str
    description: str
    variables: tuple[Variable, ...]

    def value_references(self) -> dict[str, int]:
        """Scalar name -> value reference: consecutive from 0 in declaration order."""
        names = [s for v in self.variables for s in v.scalars()]
        return {n: i for i, n in enumerate(names)}


def _q_ready() -> tuple[float, ...]:
    from robust_core.robot.panda import Q_READY  # the Panda's ready posture: start of q0

    return tuple(float(x) for x in Q_READY)


# FK(Q_READY) with the default tool (mount yaw included): the probe pose at the start posture,
# start of the pose inputs/outputs so that an FMU run on its defaults starts at rest.
P_READY = (0.3068905856748122, 0.0, 0.4252822047705315)
QUAT_READY = (0.0, 0.8660253629350738, 0.5000000707531689, 0.0)


_GEOMETRY = (
    "p",
    "quat",
    "surface_file",
    "motion_file",
    "n_samples",
    "face_width",
    "face_thickness",
    "e_reg",
    "amp",
    "period",
    "phase",
    "time",
)
"""PhantomContact's knowns of the face's geometry on the skin at startTime (initial unknowns)."""
_FK = ("q0",)
"""The knowns of a pose at rest at q0 (the tool's geometry is compiled in)."""
_ON_AXIS = SimParams().tool.p_F_U_m[:2] == (0.0, 0.0)
_FK_POSITION = tuple(f"q0[{i}]" for i in range(1, 7)) if _ON_AXIS else _FK
"""The knowns of the probe's position at rest: q0, but its last joint when the probe lies on that
joint's axis z_F (the tool's p_F_U_m, compiled in by models.codegen_panda from the defaults;
tests/test_fmu_initial_unknowns.py sees q0[7] leave the position where it is)."""
_F_MEAS = (
    "F_ext",
    "q0",
    "force_estimate",
    "force_resolution",
    "force_offset_removed",
    "tau_sensor_bias",
    "tau_sensor_resolution",
    "tool_mass_error",
    "tool_com_error",
)
"""The knowns of the reported wrench at rest (dq = ddq = 0, sensor noise 0 before the first step;
joint friction at rest is zero, so friction_scale does not enter)."""
_F_OBS = (
    "F_ext[1]",
    "F_ext[2]",
    "F_ext[3]",
    *_FK_POSITION,
    "force_estimate",
    "force_resolution",
    "tau_sensor_bias",
    "tau_sensor_resolution",
    "tool_mass_error",
)
"""The knowns of the observation branches' z_U force at rest: those of F_meas but the branch
parameters (every branch is reported whatever they are set to) and what acts on F_meas's torque
alone. The estimate of a wrench is the wrench (pinv(J_W^T) J_W^T = I), so F_ext's torque stays
out of the force; the tool model's error shows in the force as its weight error alone (its COM
error moves the torque); and with the probe on the last joint's axis J_W and z_U do not change
with that joint (as _FK_POSITION)."""


def _branch_order() -> str:
    """The elements of F_zU_obs in words, from robust_core.params.OBSERVATION_BRANCHES."""
    return "; ".join(
        f"[{i}] " + ", ".join(f"{k.split('.', 1)[1]}={str(v).lower()}" for k, v in b.items())
        for i, b in enumerate(OBSERVATION_BRANCHES, 1)
    )


# long: a declaration table, one Variable per FMU variable in value-reference order; read as a
# table, and split per FMU it would be as long and lose the side-by-side view of the three
def _local_variables() -> dict[str, tuple[list[Variable], list[Variable]]]:
    """Per FMU: (variables before, variables after) the SimParams parameters."""
    R, Int, B, S = "Real", "Integer", "Boolean", "String"
    q0 = _q_ready()
    return {
        "PhantomContact": (
            [
                Variable(
                    "surface_file",
                    S,
                    "parameter",
                    "fixed",
                    "surface file (robust_core/phantom.py format); empty = built-in flat skin z = 0",
                    start="",
                ),
                Variable(
                    "motion_file",
                    S,
                    "parameter",
                    "fixed",
                    "body-motion profile (robust_core/scene/"
                    "body_motion.py format: t_s,dz_m rows, linear between them); empty = the sine "
                    "motion_amplitude sin(2 pi t / motion_period + motion_phase)",
                    start="",
                ),
            ],
            [
                Variable("p", R, "input", "continuous", "probe frame origin (face centre) in B", 3, "m", 0.0),
                # probe straight down (z_U = -z_B) at the origin: a half turn about x_B
                Variable(
                    "quat",
                    R,
                    "input",
                    "continuous",
                    "orientation of U in B, quaternion (w, x, y, z)",
                    4,
                    None,
                    (0.0, 1.0, 0.0, 0.0),
                ),
                Variable("v", R, "input", "continuous", "velocity of the probe origin in B", 3, "m/s", 0.0),
                Variable("w", R, "input", "continuous", "angular velocity of the probe in B", 3, "rad/s", 0.0),
                # recomputed on read after an input changed: direct feedthrough (F_normal, F of all
                # four inputs, the geometry of the pose alone; the body's offset of time alone)
                Variable(
                    "F",
                    R,
                    "output",
                    "continuous",
                    "wrench on the probe in B about the probe origin (force, torque)",
                    6,
                    ("N",) * 3 + ("N.m",) * 3,
                ),
                # initially (F, F_normal: every known) the geometry of the face on the skin, which
                # moves with the body's offset o(startTime)
                Variable(
                    "penetration",
                    R,
                    "output",
                    "continuous",
                    "largest penetration over the face samples (negative: gap to the skin)",
                    unit="m",
                    depends_on=("p", "quat"),
                    initial_depends_on=_GEOMETRY,
                ),
                Variable(
                    "contact_fraction",
                    R,
                    "output",
                    "continuous",
                    "fraction of the face columns touching the skin",
                    unit="1",
                    depends_on=("p", "quat"),
                    initial_depends_on=_GEOMETRY,
                ),
                Variable(
                    "contact_first",
                    Int,
                    "output",
                    "discrete",
                    "first touching column (0-based along +x_U), -1 if none",
                    start=-1,
                    depends_on=("p", "quat"),
                    initial_depends_on=_GEOMETRY,
                ),
                Variable(
                    "contact_last",
                    Int,
                    "output",
                    "discrete",
                    "last touching column, -1 if none",
                    start=-1,
                    depends_on=("p", "quat"),
                    initial_depends_on=_GEOMETRY,
                ),
                Variable(
                    "surface_offset",
                    R,
                    "output",
                    "continuous",
                    "vertical displacement of the body",
                    unit="m",
                    depends_on=(),
                    initial_depends_on=("motion_file", "amp", "period", "phase", "time"),
                ),
                Variable(
                    "F_normal", R, "output", "continuous", "contact force pushing the probe back along -z_U", unit="N"
                ),
            ],
        ),
        "MotionGenerator": (
            [
                Variable(
                    "path_file",
                    S,
                    "parameter",
                    "fixed",
                    "CSV path (index,row,x_m,y_m,z_m,qw,qx,qy,qz) of robust plan; empty = hold the start pose",
                    start="",
                ),
            ],
            [
                Variable("q0", R, "parameter", "fixed", "initial joint angle of the internal model", 7, "rad", q0),
                Variable("p", R, "input", "continuous", "actual probe position in B", 3, "m", P_READY),
                Variable(
                    "quat",
                    R,
                    "input",
                    "continuous",
                    "actual probe orientation R_B_U, quaternion (w, x, y, z)",
                    4,
                    None,
                    QUAT_READY,
                ),
                # computed at doStep: no direct feedthrough
                Variable(
                    "p_ref",
                    R,
                    "output",
                    "continuous",
                    "reference probe position in B",
                    3,
                    "m",
                    P_READY,
                    depends_on=(),
                    initial_depends_on=_FK_POSITION,
                ),
                Variable(
                    "q_ref",
                    R,
                    "output",
                    "continuous",
                    "reference probe orientation, quaternion (w, x, y, z)",
                    4,
                    None,
                    QUAT_READY,
                    depends_on=(),
                    initial_depends_on=_FK,
                ),
                Variable("index", Int, "output", "discrete", "current path pose (0-based)", depends_on=()),
                Variable(
                    "done",
                    B,
                    "output",
                    "discrete",
                    "the last pose was reached",
                    depends_on=(),
                    initial_depends_on=("path_file",),
                ),
                Variable(
                    "e_xy",
                    R,
                    "output",
                    "continuous",
                    "actual probe's xy error in the frame of the current path pose",
                    unit="m",
                    depends_on=(),
                    initial_depends_on=("p", "path_file"),
                ),
                # the scan's stop rule through the standard (cosim.system sets it from the scenario's
                # StopRule delay): FMI 3.0 terminateSimulation from fmi3DoStep, FMI 2.0 fmi2Discard
                # with fmi2Terminated; after the vectors, so the value references before stay
                Variable(
                    "stop_delay",
                    R,
                    "parameter",
                    "fixed",
                    "end the simulation this long after done "
                    "became true, on the step it elapses (rounded to whole steps); negative: never",
                    unit="s",
                    start=-1.0,
                ),
            ],
        ),
        "PandaImpedance": (
            [],
            [
                Variable(
                    "q0", R, "parameter", "fixed", "initial joint angle and nullspace posture target", 7, "rad", q0
                ),
                Variable("p_ref", R, "input", "continuous", "reference probe position in B", 3, "m", P_READY),
                Variable(
                    "q_ref",
                    R,
                    "input",
                    "continuous",
                    "reference probe orientation R_B_U, quaternion (w, x, y, z)",
                    4,
                    None,
                    QUAT_READY,
                ),
                Variable(
                    "F_ext",
                    R,
                    "input",
                    "continuous",
                    "external wrench on the probe in B at the probe origin (force, torque)",
                    6,
                    ("N",) * 3 + ("N.m",) * 3,
                    0.0,
                ),
                # computed at doStep from the state (F_meas: from the F_ext held over the step), so
                # none feeds an input set after the step straight through
                Variable(
                    "q", R, "output", "continuous", "joint angle", 7, "rad", depends_on=(), initial_depends_on=_FK
                ),
                Variable("dq", R, "output", "continuous", "joint velocity", 7, "rad/s", depends_on=()),
                Variable(
                    "tau",
                    R,
                    "output",
                    "continuous",
                    "applied joint torque (tau_r + g, saturated)",
                    7,
                    "N.m",
                    depends_on=(),
                    initial_depends_on=("q0", "tool_mass_error", "tool_com_error"),
                ),
                Variable(
                    "p",
                    R,
                    "output",
                    "continuous",
                    "probe position in B",
                    3,
                    "m",
                    depends_on=(),
                    initial_depends_on=_FK_POSITION,
                ),
                Variable(
                    "quat",
                    R,
                    "output",
                    "continuous",
                    "probe orientation R_B_U, quaternion (w, x, y, z), "
                    "sign continuous (the hemisphere of the previous output)",
                    4,
                    depends_on=(),
                    initial_depends_on=_FK,
                ),
                Variable("v", R, "output", "continuous", "velocity of the probe origin in B", 3, "m/s", depends_on=()),
                Variable(
                    "w", R, "output", "continuous", "angular velocity of the probe in B", 3, "rad/s", depends_on=()
                ),
                Variable(
                    "F_meas",
                    R,
                    "output",
                    "continuous",
                    "reported wrench the probe exerts on the "
                    "environment, in U, quantised: the robot's estimate (force_estimate) (force, "
                    "torque)",
                    6,
                    ("N",) * 3 + ("N.m",) * 3,
                    depends_on=(),
                    initial_depends_on=_F_MEAS,
                ),
                Variable(
                    "T_B_F",
                    R,
                    "output",
                    "continuous",
                    "flange pose T_B_F, row-major",
                    16,
                    depends_on=(),
                    initial_depends_on=_FK,
                ),
                Variable(
                    "F_true",
                    R,
                    "output",
                    "continuous",
                    "true wrench the probe exerts on the environment, in U (ground truth beside F_meas; force, torque)",
                    6,
                    ("N",) * 3 + ("N.m",) * 3,
                    depends_on=(),
                    initial_depends_on=("F_ext", "q0"),
                ),
                # after the vectors above, so their value references stay; one co-simulation
                # reports every branch (robust_core.params.OBSERVATION_BRANCH_KEYS)
                Variable(
                    "F_zU_obs",
                    R,
                    "output",
                    "continuous",
                    "z_U force the robot would report (F_meas[3], same noise draw and rounding) with "
                    "each observation branch set instead of the parameters: " + _branch_order(),
                    4,
                    "N",
                    depends_on=(),
                    initial_depends_on=_F_OBS,
                ),
            ],
        ),
    }


DESCRIPTIONS = {
    "PhantomContact": "Viscoelastic probe-to-skin contact (Kelvin-Voigt / Hunt-Crossley, Coulomb friction, "
    "moving body, registration error of eq. 9)",
    "MotionGenerator": "Motion generator of Fig. 4: internal model, damped pseudoinverse IK of eq. (5), "
    "smooth bounded-speed reference along the path poses with the offset delta_z",
    "PandaImpedance": "Franka Panda with the ultrasound tool under the Cartesian impedance control of eq. (6) "
    "in the probe frame U, 1 kHz torque loop, gravity compensated by the robot",
}


def _fmi_type(default: Any, meta: dict) -> tuple[str, int]:
    if meta.get("choices"):
        return "Integer", 1
    if isinstance(default, tuple):
        return "Real", len(default)
    if isinstance(default, bool):
        return "Boolean", 1
    if isinstance(default, int):
        return "Integer", 1
    if isinstance(default, str):
        return "String", 1
    return "Real", 1


def _fmu_value(default: Any, meta: dict) -> Any:
    """The FMU's value of a SimParams field value (str choice -> its index)."""
    if meta.get("choices"):
        return meta["choices"].index(default)
    return default


def _params_variables(fmu: str) -> list[Variable]:
    out = []
    sim = SimParams()
    for group in dataclasses.fields(SimParams):
        for f in dataclasses.fields(getattr(sim, group.name)):
            meta = f.metadata.get("fmu")
            if not meta or meta["fmu"] != fmu:
                continue
            default = getattr(getattr(sim, group.name), f.name)
            typ, size = _fmi_type(default, meta)
            choices = meta.get("choices")
            out.append(
                Variable(
                    meta["name"],
                    typ,
                    "parameter",
                    meta.get("variability", "fixed"),
                    meta["description"],
                    size,
                    meta.get("unit"),
                    _fmu_value(default, meta),
                    0 if choices else meta.get("min"),
                    len(choices) - 1 if choices else meta.get("max"),
                    meta.get("min_open", False),
                    f"{group.name}.{f.name}",
                    tuple(choices) if choices else None,
                )
            )
    return out


def declarations() -> dict[str, FmuDeclaration]:
    """FMU name -> its declaration, variables in value-reference order."""
    local = _local_variables()
    return {
        n: FmuDeclaration(n, DESCRIPTIONS[n], tuple(local[n][0] + _params_variables(n) + local[n][1]))
        for n in FMU_NAMES
    }


RECORDED: dict[str, tuple[str, ...]] = {
    "PandaImpedance": ("p", "quat", "v", "w", "q", "F_meas", "F_true", "F_zU_obs"),
    "MotionGenerator": ("p_ref", "q_ref", "index", "done", "e_xy"),
    "PhantomContact": (
        "F",
        "penetration",
        "contact_fraction",
        "contact_first",
        "contact_last",
        "surface_offset",
        "F_normal",
    ),
}
"""The outputs a scan records at 20 Hz (cosim.run.RECORD_VARS), per FMU, in the order of the
results files: recording one more declared output is one name here. A list beside the
declarations rather than a flag on them because the files' order (Panda's pose before its joint
angles) is not the value-reference order, and value references must not move."""


def recorded_outputs() -> list[tuple[str, Variable]]:
    """(FMU, declared output) of every :data:`RECORDED` name, in its order. UserError naming the
    FMU and the name when a name is not an output that FMU declares."""
    from robust_core.errors import UserError

    decls = declarations()
    out = []
    for fmu, names in RECORDED.items():
        by_name = {v.name: v for v in decls[fmu].variables}
        for name in names:
            v = by_name.get(name)
            if v is None or v.causality != "output":
                what = "no such variable" if v is None else f"a {v.causality}, not an output"
                raise UserError(f"RECORDED[{fmu!r}]: {name!r} is {what} of {fmu} (models/variables.py)")
            out.append((fmu, v))
    return out


def declared_unit(fmu: str, scalar: str) -> str:
    """The declared unit of the scalar variable ``scalar`` of ``fmu`` (``"penetration"``, or one
    element of a vector, ``"F_meas[3]"`` (1-based, as in modelDescription.xml)). UserError when
    the FMU declares no such scalar or no unit for it."""
    from robust_core.errors import UserError

    name, _, index = scalar.partition("[")
    for v in declarations()[fmu].variables:
        if v.name == name and scalar in v.scalars():
            unit = v.element(v.unit, int(index.rstrip("]")) - 1 if index else 0)
            if unit is None:
                raise UserError(f"{fmu}.{scalar}: declared without a unit (models/variables.py)")
            return unit
    raise UserError(f"{fmu} declares no variable {scalar!r} (models/variables.py)")


def parameter_values(params: SimParams) -> dict[str, dict[str, Any]]:
    """FMU name -> {scalar FMU parameter name: value} of every parameter fed from ``params``
    (the SSP parameter mapping; q0 and the files come from the run, not the parameter set)."""
    out: dict[str, dict[str, Any]] = {}
    for group in dataclasses.fields(SimParams):
        sub = getattr(params, group.name)
        for f in dataclasses.fields(sub):
            meta = f.metadata.get("fmu")
            if not meta:
                continue
            value = _fmu_value(getattr(sub, f.name), meta)
            d = out.setdefault(meta["fmu"], {})
            if isinstance(value, tuple):
                d.update((f"{meta['name']}[{i}]", float(x)) for i, x in enumerate(value, 1))
            elif isinstance(value, (int, str)) and not isinstance(value, bool):
                d[meta["name"]] = value
            else:
                d[meta["name"]] = float(value)
    return out
