"""The one parameter set of RobUSt-sim.

Every number that the FMUs, the analysis and the reports share lives here, once, with its unit
in its name (SI inside; millimetres appear only at the user's edge: the command line and the
reports). Defaults are the paper's (Šuligoj et al., IEEE Access 9, 2021; Section III, Figs. 8-9)
unless a docstring says where else they come from.

The FMUs receive these values as FMI parameters set by `cosim` right after instantiation. A
field that feeds an FMU parameter names it in its metadata (``_fmu``: FMU, variable name,
description, unit, range; pure data), from which ``models/variables.py`` generates that
variable, its start value (the default here) and its SSP binding.

Parameters are addressed by dotted keys, ``"<group>.<field>"`` (for example
``"impedance.Kc"`` or ``"contact.tissue_stiffness_N_per_m"``; ``"impedance.Kz"`` and the other
entries of eq. (7) address one element of Kc), which is what
``robust scan --set KEY=VALUE`` and the sweeps use.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .errors import UserError

__all__ = [
    "ImpedanceParams",
    "ToolParams",
    "MotionParams",
    "PlanningParams",
    "CameraParams",
    "ContactParams",
    "ImageParams",
    "RobotParams",
    "SafetyParams",
    "SimParams",
    "ParameterError",
    "KC_STATIC",
    "KC_MOVING",
    "DELTA_Z_MOVING_M",
    "GAZ_FRICTION_PHI1_NM",
    "GAZ_FRICTION_PHI2_S_PER_RAD",
    "GAZ_FRICTION_PHI3_RAD_PER_S",
    "gaz_friction_Nm",
    "gaz_friction_slope_Nm_s_per_rad",
    "OBSERVATION_BRANCH_KEYS",
    "OBSERVATION_BRANCHES",
]

KC_STATIC: tuple[float, ...] = (3000.0, 3000.0, 200.0, 150.0, 10.0, 150.0)
"""Kc of the static scans, Fig. 8: (N/m, N/m, N/m, Nm/rad, Nm/rad, Nm/rad), axes x y z i j k of U."""

KC_MOVING: tuple[float, ...] = (3000.0, 3000.0, 100.0, 150.0, 150.0, 150.0)
"""Kc of the moving-body scans, Fig. 9: same units and axes as KC_STATIC."""

PROBE_WIDTH_M: float = 0.038
"""Width of the linear probe's face along x_U, which is also the image width v of eq. (2)
(Section III: 256 px = 38 mm)."""

DELTA_Z_MOVING_M: float = 0.080
"""δz of the moving-body scans, Fig. 9 (m); the static scans' 40 mm is MotionParams.delta_z_m."""


def _fmu(fmu: str, name: str, description: str, **attrs: Any) -> dict[str, Any]:
    """Field metadata: the FMU parameter this field feeds, as pure data (``models/variables.py``
    builds the FMU variable, its modelDescription.xml entry and its SSP binding from it).

    ``attrs``: ``unit`` (str, or one per element of a tuple field), ``min``/``max`` (the range
    the FMU refuses values outside of; ``min_open`` makes ``min`` exclusive) and, for a str
    field, ``choices`` (its FMU Integer is the index of the value in them), ``variability``
    ("fixed" by default; "tunable": settable between steps, e.g. the tissue of a Monte Carlo
    branched from a saved FMU state, see cosim.branch).
    """
    return {"fmu": {"fmu": fmu, "name": name, "description": description, **attrs}}


def _domain(**attrs: Any) -> dict[str, Any]:
    """Field metadata of a parameter's domain where no FMU declares one (``min``/``max``,
    ``min_open``/``max_open``, ``choices``), read with an FMU field's own ``min``/``max`` by
    :func:`check_declared`; combine with ``_fmu`` as ``{**_fmu(...), **_domain(...)}``."""
    return {"domain": attrs}


def field_domain(f: Any) -> dict[str, Any]:
    """The declared domain of a dataclass field: its FMU metadata's min/max/min_open/choices,
    overridden by its ``_domain`` metadata."""
    fmu = f.metadata.get("fmu", {})
    return {**{k: fmu[k] for k in ("min", "max", "min_open", "choices") if k in fmu}, **f.metadata.get("domain", {})}


class ParameterError(UserError):
    """A parameter value is out of its domain; the message names the parameter."""


def check_declared(group: str, obj: Any) -> None:
    """Every field of the parameter group ``obj`` against its declaration, so no range is written
    twice: a str field against its ``choices``; a bool is a bool; an int field an integer; a
    tuple as long as its default; every number finite and inside the declared [min, max]
    (``min_open``/``max_open``: exclusive). ParameterError naming ``group.field`` and the value."""
    import dataclasses

    for f in dataclasses.fields(obj):
        name, v, dom = f"{group}.{f.name}", getattr(obj, f.name), field_domain(f)
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if "choices" in dom or isinstance(default, str):
            if "choices" in dom and v not in dom["choices"]:
                opts = list(map(repr, dom["choices"]))
                either = " or ".join(opts) if len(opts) == 2 else "one of " + ", ".join(opts)
                raise ParameterError(f"{name} must be {either}, got {v!r}")
            continue
        if isinstance(default, bool):
            if not isinstance(v, (bool, np.bool_)):
                raise ParameterError(f"{name} must be true or false, got {v!r}")
            continue
        if isinstance(default, tuple) and len(v) != len(default):
            raise ParameterError(f"{name} must have {len(default)} values, got {len(v)}")
        if isinstance(default, int) and (isinstance(v, bool) or not isinstance(v, (int, np.integer))):
            raise ParameterError(f"{name} must be an integer, got {v!r}")
        _check_finite(name, v)
        arr = np.asarray(v, dtype=float)
        lo, hi = dom.get("min"), dom.get("max")
        if lo is not None and np.any(arr <= lo if dom.get("min_open") else arr < lo):
            raise ParameterError(f"{name} must be {'>' if dom.get('min_open') else '>='} {lo!r}, got {v!r}")
        if hi is not None and np.any(arr >= hi if dom.get("max_open") else arr > hi):
            raise ParameterError(f"{name} must be {'<' if dom.get('max_open') else '<='} {hi!r}, got {v!r}")


def _check_finite(name: str, value: Any) -> None:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {value!r}")


@dataclass(frozen=True)
class ImpedanceParams:
    """Cartesian impedance controller of eq. (6) in the probe frame U."""

    Kc: tuple[float, ...] = field(
        default=KC_STATIC,
        metadata=_fmu(
            "PandaImpedance",
            "Kc",
            "stiffness diag(Kx, Ky, Kz, Ki, Kj, Kk) of eq. (7) in U",
            unit=("N/m", "N/m", "N/m", "N.m/rad", "N.m/rad", "N.m/rad"),
            min=0.0,
        ),
    )
    """Stiffness diag(Kx, Ky, Kz, Ki, Kj, Kk) of eq. (7): N/m for x y z, Nm/rad for i j k."""
    damping: str = field(
        default="eq8",
        metadata=_fmu(
            "PandaImpedance",
            "damping_mode",
            "0: Kd = 2 Kc^(1/2) (eq. 8); 1: damping critical for the Cartesian inertia Lambda(q)",
            choices=("eq8", "critical"),
        ),
    )
    """'eq8': Kd = 2 Kc^(1/2) element-wise (eq. 8, critical only for unit inertia);
    'critical': Kd critical for the actual Cartesian inertia Λ(q) (D = 2 Λ^(1/2)-type design)."""
    damping_ratio: float = field(
        default=1.0,
        metadata=_fmu(
            "PandaImpedance", "damping_ratio", "damping ratio zeta for damping_mode 1", unit="1", min=0.0, min_open=True
        ),
    )
    """Target damping ratio ζ when damping == 'critical' (1 = critical)."""
    nullspace_stiffness_Nm_per_rad: float = field(
        default=10.0,
        metadata=_fmu(
            "PandaImpedance",
            "nullspace_stiffness",
            "stiffness of the nullspace posture term towards q0",
            unit="N.m/rad",
            min=0.0,
        ),
    )
    """Stiffness of the joint-space posture term projected into the Jacobian's nullspace."""
    torque_limit_Nm: tuple[float, ...] = field(
        default=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
        metadata=_fmu("PandaImpedance", "tau_max", "joint torque limit", unit="N.m", min=0.0, min_open=True),
    )
    """Joint torque limits of the Panda (Franka datasheet)."""
    torque_rate_limit_Nm_per_s: float = field(
        default=1000.0,
        metadata=_fmu(
            "PandaImpedance",
            "tau_rate_max",
            "torque-rate limit of the commanded torque",
            unit="N.m/s",
            min=0.0,
            min_open=True,
        ),
    )
    """Joint torque-rate limit of the Panda (Franka datasheet: 1000 Nm/s)."""
    control_period_s: float = field(
        default=0.001,
        metadata=_fmu(
            "PandaImpedance",
            "control_period",
            "period of the torque loop: the controller is evaluated at multiples of it "
            "and held in between (zero-order hold), whatever the communication step",
            unit="s",
            min=0.0,
            min_open=True,
        ),
    )
    """Period of the torque loop (1 kHz, as on the real robot)."""
    plant_step_s: float = field(
        default=0.001,
        metadata=_fmu(
            "PandaImpedance",
            "plant_step",
            "largest internal step of the plant (semi-implicit Euler), 0 < plant_step <= control_period",
            unit="s",
            min=0.0,
            min_open=True,
        ),
    )
    """Largest internal step (s) of the Panda plant's semi-implicit Euler integration; each stretch
    between controller updates is cut into equal substeps of at most this. 0 < it <= control_period_s."""
    force_resolution_N: float = field(
        default=0.05,
        metadata=_fmu(
            "PandaImpedance", "force_resolution", "quantum of the reported wrench F_meas (0 = none)", unit="N", min=0.0
        ),
    )
    """Resolution of the wrench the robot reports (paper: < 0.05 N)."""
    joint_armature_kg_m2: tuple[float, ...] = field(
        default=(0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1),
        metadata=_fmu(
            "PandaImpedance", "joint_armature", "reflected rotor inertia of the joint", unit="kg.m2", min=0.0
        ),
    )
    """Reflected rotor inertia of each joint, added to the diagonal of M(q) in the plant and in
    the controller's model (the URDF has none; 0.1 as in MuJoCo Menagerie's Panda). Without it
    the bare link-7 inertia about z_U (Λ ≈ 5e-3 kg m²) makes Kd of eq. (8) unstable at 1 kHz."""

    def validate(self) -> None:
        """Ranges, lengths and choices from the declarations (check_declared); then what relates fields."""
        check_declared("impedance", self)
        if self.plant_step_s > self.control_period_s * (1 + 1e-9):
            raise ParameterError(
                f"impedance.plant_step_s = {self.plant_step_s!r} s must be <= "
                f"impedance.control_period_s = {self.control_period_s!r} s"
            )

    @property
    def Kd_eq8(self) -> np.ndarray:
        """Damping of eq. (8): Kd = 2 Kc^(1/2), element-wise (N s/m, Nm s/rad)."""
        return 2.0 * np.sqrt(np.asarray(self.Kc, dtype=float))


@dataclass(frozen=True)
class ToolParams:
    """The probe + camera + holder, one rigid tool body on the Panda flange F (panda_link8).

    Frame U (probe): origin at the centre of the probe face, z_U along the probe axis pointing
    out of the face into the body (imaging depth), x_U across the face width (image columns,
    eq. 2), y_U across the face thickness (the scan direction). R_F^U = R_F^C (Section II.A)
    = R_z(mount_yaw_rad): the holder turns probe and camera together about z_F.
    """

    mass_kg: float = field(default=0.55, metadata=_domain(min=0.0, min_open=True))
    """Probe, camera and 3D-printed holder (estimate: L14-5 linear probe ~0.2 kg, SR305 ~0.07 kg,
    holder and cable strain relief ~0.28 kg)."""
    com_F_m: tuple[float, float, float] = (0.0, 0.01, 0.07)
    """Centre of mass of the tool in F (m)."""
    inertia_com_kg_m2: tuple[float, float, float] = field(
        default=(1.2e-3, 1.2e-3, 4.0e-4), metadata=_domain(min=0.0, min_open=True)
    )
    """Principal moments about the COM, axes parallel to F (kg m^2)."""
    p_F_U_m: tuple[float, float, float] = (0.0, 0.0, 0.165)
    """Position of the probe face centre in F (m)."""
    p_F_C_m: tuple[float, float, float] = (0.0, 0.075, 0.045)
    """Position of the camera's optical centre in F (m)."""
    mount_yaw_rad: float = -1.8325957145940461
    """Angle (rad; -105 deg) of the holder about z_F: R_F^U = R_F^C = R_z(mount_yaw_rad). The paper
    fixes only R_F^U = R_F^C; the angle is a design choice. A yaw about z_F only shifts joint 7
    (q7 -> q7 - yaw) once the IK keeps its branch, so it is chosen for joint 7: with the planner's
    poses on the default phantom (x_U ~ -x_B, y_U ~ +y_B, z_U down) and the posture rule of
    ``robust_core.robot.posture`` (IK from the ready posture), joint 7 spans -1.80..-0.22 rad over the
    reference chains of the six paper scans and sits at +1.72 rad for the flat press, about
    centred in its +-2.90 rad range (margin >= 1.1 rad); yaws from -135 to -75 deg all keep every
    joint >= 0.18 rad inside its limits, -150 and 0 deg (identity) do not (the chest and the
    neck reach a joint limit). The limiting joint is then the elbow (joint 4) on the chest, near
    the base (0.19 rad), which no yaw changes."""

    def validate(self) -> None:
        check_declared("tool", self)  # every range from the fields' declarations

    @property
    def R_F_U(self) -> np.ndarray:
        """R_F^U = R_F^C = R_z(mount_yaw_rad) (3x3)."""
        c, s = math.cos(self.mount_yaw_rad), math.sin(self.mount_yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def T_F_U(self) -> np.ndarray:
        """Pose of the probe frame U in the flange frame F (4x4)."""
        T = np.eye(4)
        T[:3, :3] = self.R_F_U
        T[:3, 3] = self.p_F_U_m
        return T

    @property
    def T_F_C(self) -> np.ndarray:
        """Pose of the camera frame C in the flange frame F (4x4)."""
        T = np.eye(4)
        T[:3, :3] = self.R_F_U
        T[:3, 3] = self.p_F_C_m
        return T


@dataclass(frozen=True)
class MotionParams:
    """Motion generator of Fig. 4: internal model θm, damped pseudoinverse IK of eq. (5)."""

    delta_z_m: float = field(
        default=0.040,
        metadata=_fmu(
            "MotionGenerator", "delta_z", "offset of the reference along z_U into the body (eq. 9)", unit="m"
        ),
    )
    """Offset δz of the reference along z_U into the body (Fig. 8: 40 mm; Fig. 9: 80 mm)."""
    switch_radius_m: float = field(
        default=0.003,
        metadata=_fmu(
            "MotionGenerator",
            "switch_radius",
            "switch to the next pose when the probe's xy error in U is below this",
            unit="m",
            min=0.0,
            min_open=True,
        ),
    )
    """Switch to the next path pose once sqrt(x_U^2 + y_U^2) < this (Fig. 8: 3 mm)."""
    ik_damping: float = field(
        default=1e-3,
        metadata=_fmu("MotionGenerator", "psi", "damping psi of the pseudoinverse, eq. (5)", min=0.0, min_open=True),
    )
    """ψ of eq. (5), damping of the pseudoinverse (m^2-equivalent, dimensionless on the
    mixed twist)."""
    max_speed_m_per_s: float = field(
        default=0.02,
        metadata=_fmu(
            "MotionGenerator", "v_max", "bound on the reference's linear speed", unit="m/s", min=0.0, min_open=True
        ),
    )
    """Bound on the reference's linear speed between path poses."""
    max_angular_speed_rad_per_s: float = field(
        default=0.25,
        metadata=_fmu(
            "MotionGenerator", "w_max", "bound on the reference's angular speed", unit="rad/s", min=0.0, min_open=True
        ),
    )
    """Bound on the reference's angular speed between path poses."""
    approach_height_m: float = field(
        default=0.02,
        metadata=_fmu(
            "MotionGenerator", "approach_height", "first go to pose 0 lifted by this along -z_U", unit="m", min=0.0
        ),
    )
    """Start the scan this far above the first path point along -z_U (free space)."""

    def validate(self) -> None:
        check_declared("motion", self)  # every range from the fields' declarations


@dataclass(frozen=True)
class PlanningParams:
    """Surface path planning of Fig. 3, eqs. (3)-(4)."""

    g_m: float = field(default=0.030, metadata=_domain(min=0.0, min_open=True))
    """Largest allowed distance between neighbouring grid points; also the radius of the
    neighbourhood for the normal of eq. (4) (Fig. 8: 30 mm)."""
    min_normal_neighbours: int = field(default=10, metadata=_domain(min=3))
    """Fewest cloud points within g for a normal to be estimated at a path point."""

    def validate(self) -> None:
        check_declared("planning", self)  # every range from the fields' declarations


@dataclass(frozen=True)
class CameraParams:
    """The depth camera's capture the path is planned on (robust_core.scene.camera: the simulated
    SR305 over the default phantom). No FMU reads it: it decides the cloud, so the path, the start
    posture and, through them, the run."""

    noise_seed: int = field(default=0, metadata=_domain(min=0, max=2**31 - 1))
    """Seed of the capture's random draws (dimensionless): its depth noise sigma_z = k z^2 and its
    1 % random dropouts (robust_core.scene.camera.DepthCamera.capture). Equal seeds give the same
    cloud bit for bit; a Monte Carlo or sweep that varies it draws a new camera frame per run.
    Default 0: the capture every run used before this parameter existed (stated assumption: one
    frame stands for the camera unless a study asks for its noise)."""

    def validate(self) -> None:
        check_declared("camera", self)  # every range from the fields' declarations


@dataclass(frozen=True)
class ContactParams:
    """Viscoelastic probe-to-tissue contact (PhantomContact FMU)."""

    model: str = field(
        default="kelvin-voigt",
        metadata=_fmu(
            "PhantomContact",
            "model",
            "contact law: 0 Kelvin-Voigt, 1 Hunt-Crossley",
            choices=("kelvin-voigt", "hunt-crossley"),
        ),
    )
    """'kelvin-voigt' (F = k d + c ḋ) or 'hunt-crossley' (F = k d^n (1 + α ḋ)); never pulling."""
    tissue_stiffness_N_per_m: float = field(
        default=712.0,
        metadata=_fmu(
            "PhantomContact",
            "k",
            "stiffness under the whole face (Hunt-Crossley: N/m^n)",
            unit="N/m",
            min=0.0,
            min_open=True,
            variability="tunable",
        ),
    )
    """Stiffness k_t of the tissue under the whole probe face (N/m; for Hunt-Crossley, the
    coefficient in N/m^n); F = Kz k_t (δz - e)/(Kz + k_t) at steady state. FITTED, not predicted
    (robust_core.fitted.FITTED: its calibration set, method and uncertainty): by
    ``robust study calibrate`` so that the pooled mean |F_zU| of the four static scans
    (Fig. 8 settings, forces in contact during the scan, 20 Hz) is the paper's 6.11 N, and on
    nothing else; that statistic is "calibrated" in every report, all others predicted. Last run
    (2026-12-15, with the robot's measurement chain of RobotParams at its defaults: one-cycle
    delay, Gaz friction, torque-sensor wrench estimate): closed-form start 646.6 N/m (e = 0) gave
    5.977 N; one refinement with the effective e of that round gave 712.2 N/m -> 6.115 N (698
    before the chain, 701 before the mounting change)."""
    tissue_damping_N_s_per_m: float = field(
        default=15.0,
        metadata=_fmu(
            "PhantomContact",
            "c",
            "Kelvin-Voigt damping under the whole face",
            unit="N.s/m",
            min=0.0,
            variability="tunable",
        ),
    )
    """Kelvin-Voigt damping c of the tissue under the whole face (N s/m)."""
    hunt_crossley_exponent: float = field(
        default=1.5, metadata=_fmu("PhantomContact", "hc_n", "Hunt-Crossley exponent n", min=0.0, min_open=True)
    )
    """Exponent n of Hunt-Crossley (1.5 = Hertzian)."""
    hunt_crossley_alpha_s_per_m: float = field(
        default=0.2, metadata=_fmu("PhantomContact", "hc_alpha", "Hunt-Crossley damping alpha", unit="s/m", min=0.0)
    )
    """Hunt-Crossley damping α (s/m)."""
    friction_coefficient: float = field(
        default=0.1,
        metadata=_fmu("PhantomContact", "mu", "Coulomb friction coefficient", min=0.0, variability="tunable"),
    )
    """Coulomb coefficient between probe and gel-covered skin."""
    friction_velocity_m_per_s: float = field(
        default=1e-3,
        metadata=_fmu(
            "PhantomContact",
            "v_s",
            "friction regularisation velocity (tanh(|v_t|/v_s))",
            unit="m/s",
            min=0.0,
            min_open=True,
        ),
    )
    """Regularisation velocity of Coulomb friction (tanh(v/v_s))."""
    n_face_samples: int = field(
        default=16,
        metadata=_fmu(
            "PhantomContact",
            "n_samples",
            "contact columns across the face width (two rows each, at y_U = -/+ face_thickness/2)",
            min=2,
            max=4096,
        ),
    )
    """Contact points sampled across the probe face width."""
    face_width_m: float = field(
        default=PROBE_WIDTH_M,
        metadata=_fmu("PhantomContact", "face_width", "probe face width along x_U", unit="m", min=0.0, min_open=True),
    )
    """Width of the probe face along x_U (= the image width, PROBE_WIDTH_M)."""
    face_thickness_m: float = field(
        default=0.010,
        metadata=_fmu(
            "PhantomContact",
            "face_thickness",
            "probe face thickness along y_U (0: a line face, which the FMU handles)",
            unit="m",
            min=0.0,
        ),
    )
    """Thickness of the probe face along y_U."""
    registration_error_m: float = field(
        default=0.0,
        metadata=_fmu(
            "PhantomContact",
            "e_reg",
            "registration error e of eq. (9): the true skin lies e below the registered one (along -z_B)",
            unit="m",
        ),
    )
    """e of eq. (9): the true skin lies this far below (+, vertically along -z_B) the one
    registered from the point cloud (on a level skin this is the inward normal)."""
    motion_amplitude_m: float = field(
        default=0.0, metadata=_fmu("PhantomContact", "amp", "vertical motion amplitude of the body", unit="m", min=0.0)
    )
    """Vertical amplitude of the body's motion (moving scans: 25 mm); 0 = static."""
    motion_period_s: float = field(
        default=3.0,
        metadata=_fmu("PhantomContact", "period", "period of the body's motion", unit="s", min=0.0, min_open=True),
    )
    """Period of the body's vertical motion (moving scans: 3 s)."""
    motion_phase_rad: float = field(
        default=0.0,
        metadata=_fmu("PhantomContact", "phase", "phase: offset = amp sin(2 pi t/period + phase)", unit="rad"),
    )
    """Phase of the body's vertical motion: z(t) = A sin(2π t/T + φ)."""

    def validate(self) -> None:
        check_declared("contact", self)  # every range from the fields' declarations


@dataclass(frozen=True)
class ImageParams:
    """B-mode image geometry of Section III: 256 x 460 px over 38 x 70 mm."""

    n_columns: int = field(default=256, metadata=_domain(min=1))
    """Image columns across the width v (Section III: 256 px)."""
    n_rows: int = field(default=460, metadata=_domain(min=1))
    """Image rows along the depth (Section III: 460 px)."""
    width_m: float = field(default=PROBE_WIDTH_M, metadata=_domain(min=0.0, min_open=True))
    """Image width v along x_U (eq. 2): the probe face's width."""
    depth_m: float = field(default=0.070, metadata=_domain(min=0.0, min_open=True))
    """Image depth along z_U."""
    frame_rate_Hz: float = field(default=20.0, metadata=_domain(min=0.0, min_open=True))
    """Frames (and force samples) per second recorded (paper: 20 Hz)."""

    @property
    def pixel_width_m(self) -> float:
        """w of eq. (2)."""
        return self.width_m / self.n_columns

    @property
    def pixel_height_m(self) -> float:
        """h of eq. (2)."""
        return self.depth_m / self.n_rows

    def validate(self) -> None:
        check_declared("image", self)  # every range from the fields' declarations


GAZ_FRICTION_PHI1_NM: tuple[float, ...] = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)
"""φ1 of each joint's friction τ_f(q̇) = φ1/(1+exp(-φ2 (q̇+φ3))) - φ1/(1+exp(-φ2 φ3)) (Nm): C. Gaz,
M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic identification of the Franka Emika
Panda robot with retrieval of feasible parameters using penalty-based optimization", IEEE RA-L 4(4),
2019, the identified friction table as published with the paper's code
(github.com/marcocognetti/FrankaEmikaPandaDynModel, matlab/dyn_model_panda/get_FrictionTorque.m).
Compiled into the Panda FMUs by models/codegen_panda.py (robot.friction_scale scales it at run time)."""
GAZ_FRICTION_PHI2_S_PER_RAD: tuple[float, ...] = (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336)
"""φ2 of the same friction model (s/rad), same source."""
GAZ_FRICTION_PHI3_RAD_PER_S: tuple[float, ...] = (
    0.039533,
    0.025882,
    -0.04607,
    0.036194,
    0.026226,
    -0.021047,
    0.0035526,
)
"""φ3 of the same friction model (rad/s), same source."""


def gaz_friction_Nm(dq_rad_per_s, scale: float = 1.0) -> np.ndarray:
    """Joint friction torques (Nm, opposing nothing by sign convention: the torque the joint LOSES,
    so the plant reads (M+A) q̈ + C q̇ + g + τ_f = τ + Jᵀ F_ext) of Gaz et al. 2019 at q̇ (7,) rad/s.
    τ_f(0) = 0: the model is smooth (no stiction)."""
    dq = np.asarray(dq_rad_per_s, dtype=float)
    p1, p2, p3 = (
        np.asarray(a) for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S)
    )
    return scale * (p1 / (1.0 + np.exp(-p2 * (dq + p3))) - p1 / (1.0 + np.exp(-p2 * p3)))


def gaz_friction_slope_Nm_s_per_rad(scale: float = 1.0) -> np.ndarray:
    """dτ_f/dq̇ at q̇ = 0 (7,): the viscous damping the friction adds to a loop linearised at rest."""
    p1, p2, p3 = (
        np.asarray(a) for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S)
    )
    s = 1.0 / (1.0 + np.exp(-p2 * p3))
    return scale * p1 * p2 * s * (1.0 - s)


@dataclass(frozen=True)
class RobotParams:
    """The real robot's chain around the controller (PandaImpedance): communication delay, joint
    friction and limits, the joint torque sensors and the robot's own tool model, from which it
    estimates the wrench it reports. Each effect is switchable; the distributions for a Monte Carlo,
    with their sources, live once in robust_core.uncertainty.UNCERTAIN ("MC:" below points there)."""

    torque_delay_ticks: int = field(
        default=1,
        metadata=_fmu(
            "PandaImpedance",
            "torque_delay",
            "controller ticks between the state a torque is computed from and the tick it "
            "acts from (0 or 1; the FCI loop: 1)",
            min=0,
            max=1,
        ),
    )
    """0 or 1: the torque computed from the state at tick k acts from tick k+1 (1, as the real 1 kHz
    FCI loop: libfranka receives the state of tick k and its command is applied at the next
    cycle; analysis/loop.py's sampled loop models the same one-cycle delay) or at once (0)."""
    friction_scale: float = field(
        default=1.0,
        metadata=_fmu(
            "PandaImpedance",
            "friction_scale",
            "scale of the residual of the robot's friction compensation, in units of the joint "
            "friction identified by Gaz et al. (IEEE RA-L 2019) (0 = fully compensated)",
            unit="1",
            min=0.0,
        ),
    )
    """Scale (dimensionless) of the residual r = friction_scale * τ_Gaz(dq) that the robot's own
    friction compensation leaves (GAZ_FRICTION_* give τ_Gaz). The real Panda compensates joint
    friction itself: libfranka's franka::Torques are "desired joint-level torques without gravity and
    friction", and its maintainers state there is no way to send torques without the gravity and
    friction compensation the robot adds (libfranka issue #9). What acts on the link beyond the
    command is the residual (reported too weak at low speed: franka_ros issue #249); Gaz et al.'s
    identified friction, small against other arms', is read as that residual (FrankaEmikaPandaDynModel
    issue #6). Derivation: models/fmu_src/PandaImpedance/model.c. Nominal 1; epistemic interval
    [0, 1.5] with its sources: robust_core.uncertainty.UNCERTAIN. The paper's controller (τ_c)
    compensates only the rigid-body model."""
    friction_link_side: bool = field(
        default=True,
        metadata=_fmu(
            "PandaImpedance",
            "friction_link_side",
            "1: the friction residual acts between torque sensor and link (the sensors carry it, "
            "the wrench estimate inherits it); 0: between motor and sensor",
        ),
    )
    """Where the friction residual sits relative to the link-side torque sensors (a branch of the
    uncertainty model, never drawn at random). True: between sensor and link (bearing side): τ_J
    carries the torque the residual then takes away, the robot's estimate pinv(Jᵀ)(τ_model - τ_J)
    carries -r and the REPORTED force stays near the commanded spring force while the true force
    varies. False: between motor and sensor (the torque loop's shortfall): τ_J is what the link gets,
    the report is friction-free and shows the true force's variation. The sources do not settle it
    (FrankaEmikaPandaDynModel issue #6 is unanswered): both branches are plausible and evaluated
    separately (robust_core.uncertainty.UNCERTAIN)."""
    joint_limits: bool = field(
        default=True,
        metadata=_fmu("PandaImpedance", "joint_limits", "inelastic stops at the URDF joint position limits"),
    )
    """Joint position limits of the URDF (= Franka's datasheet, e.g. joint 4 in [-3.0718, -0.0698]
    rad) as inelastic stops in the plant: a joint reaching a limit is held there and its velocity
    into the limit is removed."""
    force_estimate: str = field(
        default="torque-sensors",
        metadata=_fmu(
            "PandaImpedance",
            "force_estimate",
            "0: F_meas = F_true rounded; 1: F_meas estimated from the joint torque sensors "
            "and the robot model through pinv(J^T)",
            choices=("ideal", "torque-sensors"),
        ),
    )
    """How the reported wrench (F_meas) is formed: 'torque-sensors' = the Panda's estimate,
    pinv(Jᵀ) (τ_model - τ_J,measured) with the sensor and tool-model errors below (then rounded to
    impedance.force_resolution_N); 'ideal' = the true contact wrench, rounded (no estimation)."""
    torque_sensor_noise_Nm: float = field(
        default=0.05,
        metadata=_fmu(
            "PandaImpedance",
            "tau_sensor_noise",
            "standard deviation of the white noise of each joint torque sensor (1 kHz)",
            unit="N.m",
            min=0.0,
        ),
    )
    """Standard deviation of the white noise on each joint's link-side torque sensor, drawn at
    every 1 kHz tick (Nm). Derived, no joint-level figure being at hand: the Panda datasheet's force
    repeatability 0.15 N (as quoted in third-party summaries of the datasheet; the paper quotes its
    < 0.05 N resolution and 0.8 N accuracy) divided by the map from a per-joint torque std to the
    reported F_zU std at the static neck pose, 3.1 N/Nm (||row z of R^T pinv(Jᵀ)||, Pinocchio;
    3.0-3.5 N/Nm on neck, clavicle, sternum, 9.4 N/Nm on the chest): 0.15/3.1 ≈ 0.05 Nm.
    MC: robust_core.uncertainty.UNCERTAIN."""
    torque_sensor_bias_Nm: tuple[float, ...] = field(
        default=(0.0,) * 7,
        metadata=_fmu("PandaImpedance", "tau_sensor_bias", "constant offset of the joint torque sensor", unit="N.m"),
    )
    """Constant offset of each joint torque sensor over a run (Nm). Default 0 (the median). MC:
    robust_core.uncertainty.UNCERTAIN (from the datasheet's 0.8 N relative force accuracy over the
    3.1 N/Nm map of torque_sensor_noise_Nm); one draw per run (per robot and warm-up state)."""
    torque_sensor_resolution_Nm: float = field(
        default=0.0,
        metadata=_fmu(
            "PandaImpedance",
            "tau_sensor_resolution",
            "quantum of the joint torque readings (0 = none)",
            unit="N.m",
            min=0.0,
        ),
    )
    """Quantum of each joint torque reading (Nm); 0 = none. Assumption (datasheet torque resolution
    order < 0.02 Nm, unverified). MC: robust_core.uncertainty.UNCERTAIN."""
    tool_mass_error_kg: float = field(
        default=0.0,
        metadata=_fmu("PandaImpedance", "tool_mass_error", "robot's tool model mass minus the real tool's", unit="kg"),
    )
    """The robot's tool model (the load configured in Desk: mass) minus the real tool's mass (kg).
    It enters the robot's gravity compensation (so the true force) and its wrench estimate. MC:
    robust_core.uncertainty.UNCERTAIN (assumption: a 0.55 kg tool weighed to ~10 %)."""
    tool_com_error_m: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0),
        metadata=_fmu(
            "PandaImpedance", "tool_com_error", "robot's tool model COM minus the real tool's, in F", unit="m"
        ),
    )
    """The robot's tool model's COM minus the real tool's COM, in F (m). MC:
    robust_core.uncertainty.UNCERTAIN (assumption: the COM of a hand-assembled holder known to ~1 cm)."""
    force_offset_removed: bool = field(
        default=False,
        metadata=_fmu(
            "PandaImpedance",
            "force_offset_removed",
            "1: the wrench estimate at the start (at rest, free space) is subtracted from every later one",
        ),
    )
    """True: the reported wrench is zeroed at the start posture in free space (as a user does
    before a contact task), so a sensor offset or a tool-model error shows only through the change
    of its map with the posture. Default False: the paper does not say it zeroed the estimate. A
    branch of robust_core.uncertainty.UNCERTAIN (both values plausible, evaluated separately, never
    drawn at random)."""
    noise_seed: int = field(
        default=0,
        metadata=_fmu(
            "PandaImpedance",
            "noise_seed",
            "seed of the torque sensor noise (equal seeds: bit-identical runs)",
            min=0,
            max=2**31 - 1,
        ),
    )
    """Seed of the torque-sensor noise (splitmix64 + Box-Muller in the FMU): equal seeds give
    bit-identical runs."""

    def validate(self) -> None:
        check_declared("robot", self)  # every range from the fields' declarations; then what relates fields
        if self.tool_mass_error_kg <= -ToolParams().mass_kg:
            raise ParameterError(
                f"robot.tool_mass_error_kg = {self.tool_mass_error_kg!r} would make the "
                "robot's tool model massless or negative"
            )


OBSERVATION_BRANCH_KEYS: tuple[str, ...] = ("robot.force_offset_removed", "robot.friction_link_side")
"""The parameters (dotted keys, sorted) that change only what the robot REPORTS, never what it does:
both act on PandaImpedance's wrench estimate alone (F_meas), which no other FMU reads and no
dynamics use (models/fmu_src/PandaImpedance/model.c, the file comment's "Observation branches"),
so every combination of them shares one trajectory and one co-simulation reports them all
(PandaImpedance.F_zU_obs, in the order of OBSERVATION_BRANCHES)."""

OBSERVATION_BRANCHES: tuple[dict[str, bool], ...] = tuple(
    {OBSERVATION_BRANCH_KEYS[0]: a, OBSERVATION_BRANCH_KEYS[1]: b} for a in (False, True) for b in (False, True)
)
"""Every combination of OBSERVATION_BRANCH_KEYS (key -> value), in the order of the elements of
PandaImpedance.F_zU_obs: element 1 + 2 force_offset_removed + friction_link_side (1-based)."""


PANDA_REFLEX_FORCE_N: float = 20.0
"""Contact force (N, along x, y and z of the end effector) above which the Panda stops with a
collision reflex, as franka_ros configures it by default: ``collision_config`` of
franka_control (docs of frankarobotics/franka_ros, franka_control_node) sets every upper force
threshold, nominal and during acceleration, to {20, 20, 20, 25, 25, 25} (N, N, N, Nm, Nm, Nm).
libfranka's own examples (``setDefaultBehavior`` in examples/examples_common.cpp) are stricter:
20 N while accelerating but 10 N at constant velocity, which the paper's moving-scan peak of
11.86 N (Sec. III) would have tripped, so the paper's setup cannot have used them; the paper
does not say which thresholds it set. Stated assumption; ``safety.max_force_N`` overrides it."""


@dataclass(frozen=True)
class SafetyParams:
    """Limits a run is checked against afterwards (``warnings`` of metrics.json); no FMU reads them."""

    max_force_N: float = field(default=PANDA_REFLEX_FORCE_N, metadata=_domain(min=0.0, min_open=True))
    """Largest acceptable normal contact force |F_zU| (N); default the Panda's reflex threshold
    (PANDA_REFLEX_FORCE_N). A force above it on the real robot would stop the scan."""

    def validate(self) -> None:
        check_declared("safety", self)  # every range from the fields' declarations


@dataclass(frozen=True)
class SimParams:
    """All parameters of one run, grouped; the defaults are the paper's static-scan settings."""

    impedance: ImpedanceParams = field(default_factory=ImpedanceParams)
    tool: ToolParams = field(default_factory=ToolParams)
    motion: MotionParams = field(default_factory=MotionParams)
    planning: PlanningParams = field(default_factory=PlanningParams)
    camera: CameraParams = field(default_factory=CameraParams)
    contact: ContactParams = field(default_factory=ContactParams)
    image: ImageParams = field(default_factory=ImageParams)
    robot: RobotParams = field(default_factory=RobotParams)
    safety: SafetyParams = field(default_factory=SafetyParams)

    def validate(self) -> "SimParams":
        for f in fields(self):
            getattr(self, f.name).validate()
        return self

    def with_values(self, values: dict[str, Any]) -> "SimParams":
        """A copy with dotted keys replaced, e.g. ``{"impedance.Kc": [...], "motion.delta_z_m": 0.08}``.

        Raises ParameterError naming the key for an unknown key or a value of the wrong shape.
        """
        groups: dict[str, dict[str, Any]] = {}
        values = _expand_kc_aliases(self, values)
        for key, value in values.items():
            group, _, name = key.partition(".")
            if not name or group not in {f.name for f in fields(self)}:
                raise ParameterError(
                    f"unknown parameter {key!r} (expected <group>.<field>, groups: "
                    f"{', '.join(f.name for f in fields(self))})"
                )
            sub = getattr(self, group)
            known = {f.name: f for f in fields(sub)}
            if name not in known:
                raise ParameterError(f"unknown parameter {key!r}; {group} has: {', '.join(known)}")
            groups.setdefault(group, {})[name] = _coerce(key, getattr(sub, name), value)
        out = self
        for group, changes in groups.items():
            out = replace(out, **{group: replace(getattr(out, group), **changes)})
        return out.validate()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {f.name: dataclasses.asdict(getattr(self, f.name)) for f in fields(self)}

    def flat(self) -> dict[str, Any]:
        """Dotted key -> value, for tables and reports."""
        return {f"{g}.{k}": v for g, d in self.to_dict().items() for k, v in d.items()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, dict[str, Any]]) -> "SimParams":
        flat = {f"{g}.{k}": v for g, d in data.items() for k, v in d.items()}
        return cls().with_values(flat)


KC_AXES = ("Kx", "Ky", "Kz", "Ki", "Kj", "Kk")
"""Names of the diagonal entries of Kc (eq. 7), usable as keys ``impedance.Kz`` etc."""


def _expand_kc_aliases(params: "SimParams", values: dict[str, Any]) -> dict[str, Any]:
    """Fold ``impedance.Kx`` ... ``impedance.Kk`` (one entry of Kc each) into ``impedance.Kc``."""
    aliases = {f"impedance.{a}": i for i, a in enumerate(KC_AXES)}
    if not any(k in aliases for k in values):
        return dict(values)
    out = {k: v for k, v in values.items() if k not in aliases}
    kc = list(_coerce("impedance.Kc", params.impedance.Kc, out.get("impedance.Kc", params.impedance.Kc)))
    for key, index in aliases.items():
        if key in values:
            kc[index] = _coerce(key, 0.0, values[key])
    out["impedance.Kc"] = tuple(kc)
    return out


def _coerce(key: str, current: Any, value: Any) -> Any:
    """Convert a --set value (string or number) to the type of the field it replaces."""
    if isinstance(current, tuple):
        if isinstance(value, str):
            parts = [p for p in value.replace(";", ",").split(",") if p.strip()]
        else:
            parts = list(np.atleast_1d(value))
        if len(parts) != len(current):
            raise ParameterError(f"{key} needs {len(current)} values, got {len(parts)}")
        try:
            return tuple(float(p) for p in parts)
        except ValueError as exc:
            raise ParameterError(f"{key}: {exc}") from None
    if isinstance(current, bool):
        if isinstance(value, str):
            word = value.strip().lower()
            if word not in ("1", "true", "yes", "on", "0", "false", "no", "off"):
                raise ParameterError(f"{key} must be true or false, got {value!r}")
            return word in ("1", "true", "yes", "on")
        if isinstance(value, (bool, np.bool_)) or value in (0, 1):
            return bool(value)
        raise ParameterError(f"{key} must be true or false, got {value!r}")
    if isinstance(current, int):
        try:
            as_float = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{key} must be an integer, got {value!r}") from None
        if not math.isfinite(as_float) or as_float != int(as_float):
            raise ParameterError(f"{key} must be an integer, got {value!r}")
        return int(as_float)
    if isinstance(current, float):
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{key} must be a number, got {value!r}") from None
    return str(value)
