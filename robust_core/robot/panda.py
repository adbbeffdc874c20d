"""The Franka Panda with the ultrasound tool, as a Pinocchio model.

The arm comes from the Panda URDF of the pinocchio ecosystem (``example-robot-data``), reduced
to its 7 arm joints. The Franka hand of that URDF is replaced by the tool of
``params.ToolParams`` (probe + camera + holder as one rigid body on the flange F =
panda_link8), as on the real RobUSt set-up. Frames added: ``flange`` (F), ``probe`` (U) and
``camera`` (C).

This is the single source of the robot model: the CasADi code generation of the
PandaImpedance FMU, the analysis and the co-simulation's initial poses all load it here.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..geometry.frames import quat_error_vec, quat_from_R
from ..params import ToolParams

__all__ = ["PandaModel", "load_panda", "urdf_path", "IKError", "Q_READY"]

Q_READY = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
"""The Panda's 'ready' configuration (franka_ros), a neutral start for IK (rad)."""


class IKError(RuntimeError):
    """Inverse kinematics did not reach the target within tolerance."""


def urdf_path() -> Path:
    """Path of the Panda URDF shipped by example-robot-data."""
    import example_robot_data

    base = Path(example_robot_data.getModelPath("panda_description/urdf/panda.urdf"))
    return base / "panda_description" / "urdf" / "panda.urdf"


def _urdf_link_inertia(urdf: Path, link: str) -> pin.Inertia:
    """Spatial inertia of one URDF link about its own frame (from its <inertial> tag)."""
    root = ET.parse(urdf).getroot()
    node = root.find(f"./link[@name='{link}']/inertial")
    if node is None:
        raise ValueError(f"{urdf}: link {link!r} has no <inertial>")
    mass = float(node.find("mass").get("value"))
    origin = node.find("origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) if origin is not None else np.zeros(3)
    rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()]) if origin is not None else np.zeros(3)
    i = node.find("inertia").attrib
    I = np.array(
        [
            [float(i["ixx"]), float(i["ixy"]), float(i["ixz"])],
            [float(i["ixy"]), float(i["iyy"]), float(i["iyz"])],
            [float(i["ixz"]), float(i["iyz"]), float(i["izz"])],
        ]
    )
    R = pin.rpy.rpyToMatrix(rpy)
    return pin.Inertia(mass, xyz, R @ I @ R.T)


@dataclass
class PandaModel:
    """Pinocchio model and data of the 7-joint Panda with the tool, plus its frame ids."""

    model: pin.Model
    data: pin.Data
    tool: ToolParams
    flange_id: int
    probe_id: int
    camera_id: int
    armature_kg_m2: np.ndarray
    """Reflected rotor inertia per joint added to M(q)'s diagonal (ImpedanceParams.joint_armature_kg_m2);
    kept out of the Pinocchio model so the code generator sees the bare links."""

    @property
    def nq(self) -> int:
        return self.model.nq

    def fk(self, q: np.ndarray, frame: str = "probe") -> np.ndarray:
        """Pose T_B_X (4x4) of frame X in {'flange', 'probe', 'camera'} at joint angles q (rad)."""
        fid = {"flange": self.flange_id, "probe": self.probe_id, "camera": self.camera_id}[frame]
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        pin.updateFramePlacement(self.model, self.data, fid)
        return self.data.oMf[fid].homogeneous.copy()

    def jacobian_probe_local(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6x7) of the probe frame U, twist [v; ω] expressed in U."""
        return pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float), self.probe_id, pin.LOCAL)

    def jacobian_probe_world(self, q: np.ndarray) -> np.ndarray:
        """Jacobian (6x7) of the probe frame's origin velocity and angular velocity, both in B."""
        return pin.computeFrameJacobian(
            self.model, self.data, np.asarray(q, dtype=float), self.probe_id, pin.LOCAL_WORLD_ALIGNED
        )

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) (7x7, kg m^2), rotor inertia included, as the FMU's plant has it."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T + np.diag(self.armature_kg_m2)

    def cartesian_inertia_probe(self, q: np.ndarray) -> np.ndarray:
        """Λ(q) = (J M^-1 J^T)^-1 at the probe frame, in U (6x6; kg, kg m^2)."""
        J = self.jacobian_probe_local(q)
        Minv = np.linalg.inv(self.mass_matrix(q))
        return np.linalg.inv(J @ Minv @ J.T)

    def ik(
        self,
        T_B_U: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        damping: float = 1e-4,
        tol_m: float = 1e-6,
        tol_rad: float = 1e-6,
        max_iter: int = 500,
    ) -> np.ndarray:
        """Joint angles placing the probe frame U at T_B_U, by damped least squares (eq. 5).

        Steps q += J^T (J J^T + ψ I)^-1 e with the pose error e in U; stays inside the joint
        limits. Raises IKError (naming the residual) if the target is not reached.
        """
        q = np.array(Q_READY if q0 is None else q0, dtype=float)
        p_t = T_B_U[:3, 3]
        quat_t = quat_from_R(T_B_U[:3, :3])
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        for _ in range(max_iter):
            T = self.fk(q, "probe")
            R = T[:3, :3]
            e_p = R.T @ (p_t - T[:3, 3])
            e_o = 2.0 * quat_error_vec(quat_t, quat_from_R(R))
            if np.linalg.norm(e_p) < tol_m and np.linalg.norm(e_o) < tol_rad:
                return q
            e = np.concatenate([e_p, e_o])
            J = self.jacobian_probe_local(q)
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), e)
            q = np.clip(q + dq, lo, hi)
        raise IKError(
            f"IK did not converge: position error {np.linalg.norm(e_p) * 1e3:.3f} mm, "
            f"orientation error {np.degrees(np.linalg.norm(e_o)):.3f} deg after {max_iter} iterations"
        )


@functools.lru_cache(maxsize=8)
def _build(tool: ToolParams) -> tuple[pin.Model, int, int, int]:
    urdf = urdf_path()
    full = pin.buildModelFromUrdf(str(urdf))
    fingers = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    j7 = model.getJointId("panda_joint7")
    # The URDF's hand (and its fingers, now locked) were lumped into joint 7; take them out so
    # the tool below stands in for them, as on the robot with the probe holder instead of a hand.
    hand = model.frames[model.getFrameId("panda_hand")].placement
    removed = hand.act(_urdf_link_inertia(urdf, "panda_hand"))
    for finger in ("panda_leftfinger", "panda_rightfinger"):
        fr = model.frames[model.getFrameId(finger)].placement
        removed = removed + fr.act(_urdf_link_inertia(urdf, finger))
    model.inertias[j7] = model.inertias[j7] - removed
    flange = model.frames[model.getFrameId("panda_link8")].placement  # F in joint-7 frame
    I_tool = pin.Inertia(tool.mass_kg, np.asarray(tool.com_F_m), np.diag(tool.inertia_com_kg_m2))
    model.inertias[j7] = model.inertias[j7] + flange.act(I_tool)
    ids = []
    for name, T_F_X in (("flange", np.eye(4)), ("probe", tool.T_F_U), ("camera", tool.T_F_C)):
        placement = flange * pin.SE3(T_F_X[:3, :3], T_F_X[:3, 3])
        ids.append(model.addFrame(pin.Frame(name, j7, placement, pin.FrameType.OP_FRAME)))
    return model, ids[0], ids[1], ids[2]


def load_panda(tool: ToolParams | None = None, armature_kg_m2=None) -> PandaModel:
    """The 7-joint Panda with the tool of ``tool`` (defaults: ToolParams()) and the joint rotor
    inertia ``armature_kg_m2`` (7 values; default none, the bare URDF links)."""
    tool = tool or ToolParams()
    model, f, p, c = _build(tool)
    model = model.copy()
    arm = np.zeros(model.nv) if armature_kg_m2 is None else np.asarray(armature_kg_m2, dtype=float).reshape(model.nv)
    return PandaModel(
        model=model, data=model.createData(), tool=tool, flange_id=f, probe_id=p, camera_id=c, armature_kg_m2=arm
    )
