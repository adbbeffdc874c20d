"""MotionGenerator through the built FMU (fmpy): alone (perfect tracking), in a loop with the
PandaImpedance FMU (a minimal Python master), and its refusals of bad input."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from robust_core.geometry.frames import R_from_quat, quat_from_R, quat_mul
from robust_core.params import MotionParams
from robust_core.robot.panda import Q_READY, load_panda
from robust_core.scene.planning import CSV_HEADER

H = 0.001
NAME = "MotionGenerator"


def _vrs(s, base, n):
    return [s.vr[f"{base}[{i}]"] for i in range(1, n + 1)]


def _write_path(path, poses):
    lines = [CSV_HEADER] + [f"{i},0," + ",".join(f"{v:.12g}" for v in (*p, *q)) for i, (p, q) in enumerate(poses)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _start(s, params=None, path_file=None):
    s.fmu.setupExperiment(startTime=0.0)
    if path_file is not None:
        s.fmu.setString([s.vr["path_file"]], [str(path_file)])
    for name, value in (params or {}).items():
        s.fmu.setReal([s.vr[name]], [float(value)])
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()


def _ref(s):
    return np.array(s.fmu.getReal(_vrs(s, "p_ref", 3))), np.array(s.fmu.getReal(_vrs(s, "q_ref", 4)))


def _angle(qa, qb):
    return 2.0 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))


@pytest.fixture(scope="module")
def start_pose():
    T = load_panda().fk(Q_READY)
    return T[:3, 3], T[:3, :3]


def _three_poses(start_pose):
    """Pose 0 right below the start (by approach_height, so the approach is instant), then
    15 mm steps along y_B, the last one also turned 10 degrees about its z_U."""
    p0, R0 = start_pose
    h = MotionParams().approach_height_m
    q0 = quat_from_R(R0)
    turn = np.radians(10.0) / 2
    q2 = quat_mul(q0, [np.cos(turn), 0.0, 0.0, np.sin(turn)])
    base = p0 + h * R0[:, 2]
    return [(base, q0), (base + [0, 0.015, 0], q0), (base + [0, 0.030, 0], q2)]


def test_validate_and_simulate_with_defaults(fmus, start_pose):
    assert validate_fmu(str(fmus[NAME])) == []
    res = simulate_fmu(str(fmus[NAME]), stop_time=0.2)
    p = np.column_stack([res[f"p_ref[{i}]"] for i in (1, 2, 3)])
    assert np.allclose(p, start_pose[0], atol=1e-12)  # no path: hold FK(q0)
    assert res["done"][-1]


def test_start_values_of_the_run_posture(fmus, open_slave):
    """q0 starts at Q_READY and the actual-pose inputs at the probe pose there; the parameters
    of the one parameter set are checked for every FMU in test_fmu_common."""
    s = open_slave(fmus[NAME])
    start = {v.name: v.start for v in s.md.modelVariables}
    assert [float(start[f"q0[{i}]"]) for i in range(1, 8)] == list(Q_READY)
    # the actual-pose inputs start at the probe pose at Q_READY (Pinocchio, default tool)
    T = load_panda().fk(Q_READY)
    assert np.allclose([float(start[f"p[{i}]"]) for i in (1, 2, 3)], T[:3, 3], atol=1e-12)
    quat = np.array([float(start[f"quat[{i}]"]) for i in (1, 2, 3, 4)])
    assert np.allclose(R_from_quat(quat), T[:3, :3], atol=1e-12)


def test_reference_alone_moves_at_bounded_speed_and_reaches_each_target(fmus, open_slave, tmp_path, start_pose):
    """The actual pose input follows the reference perfectly: each segment takes
    max(distance / v_max, angle / w_max), the speeds never exceed the bounds, the IK of eq. (5)
    lands FK(θm) on pose i + δz z_U, and the poses switch in order to done."""
    m = MotionParams()
    poses = _three_poses(start_pose)
    path = _write_path(tmp_path / "path.csv", poses)
    s = open_slave(fmus[NAME])
    _start(s, path_file=path)
    targets = [p + m.delta_z_m * R_from_quat(q)[:, 2] for p, q in poses]
    p_prev, q_prev = _ref(s)
    index_at, v_max_seen, w_max_seen = {0: 0.0}, 0.0, 0.0
    worst_arrival = 0.0
    for k in range(8000):
        s.fmu.setReal(_vrs(s, "p", 3) + _vrs(s, "quat", 4), list(p_prev) + list(q_prev))
        idx_before = s.fmu.getInteger([s.vr["index"]])[0]
        s.fmu.doStep(k * H, H)
        p, q = _ref(s)
        v_max_seen = max(v_max_seen, np.linalg.norm(p - p_prev) / H)
        w_max_seen = max(w_max_seen, _angle(q, q_prev) / H)
        idx = s.fmu.getInteger([s.vr["index"]])[0]
        if idx != idx_before:  # switched: the reference was on target i (with δz)
            worst_arrival = max(worst_arrival, float(np.linalg.norm(p - targets[idx_before])))
            index_at[idx] = (k + 1) * H
        p_prev, q_prev = p, q
        if s.fmu.getBoolean([s.vr["done"]])[0]:
            break
    else:
        pytest.fail("path not done after 8 s")
    assert sorted(index_at) == [0, 1, 2]
    assert v_max_seen <= m.max_speed_m_per_s * (1 + 1e-6)
    assert w_max_seen <= m.max_angular_speed_rad_per_s * (1 + 1e-6) + 1e-9
    assert worst_arrival < 1e-6
    assert np.linalg.norm(p_prev - targets[2]) < 1e-6
    assert _angle(q_prev, poses[2][1]) < 1e-6
    # segment durations from the bounds: the descent from the approach pose to pose 0 + δz,
    # 15 mm, then 15 mm with 10 degrees
    t1 = (m.approach_height_m + m.delta_z_m) / m.max_speed_m_per_s
    t2 = t1 + 0.015 / m.max_speed_m_per_s
    t3 = t2 + max(0.015 / m.max_speed_m_per_s, np.radians(10.0) / m.max_angular_speed_rad_per_s)
    assert abs(index_at[1] - t1) <= 2.5 * H
    assert abs(index_at[2] - t2) <= 4.5 * H
    assert abs((k + 1) * H - t3) <= 6.5 * H


def test_no_switch_while_the_probe_is_off_in_xy(fmus, open_slave, tmp_path, start_pose):
    """The switch waits for the ACTUAL probe: held 5 mm off in x_U (> 3 mm) it never switches;
    moved to 2 mm off it does, and e_xy reports the offset."""
    poses = _three_poses(start_pose)
    path = _write_path(tmp_path / "path.csv", poses)
    s = open_slave(fmus[NAME])
    _start(s, path_file=path)
    p_pose, q_pose = poses[0]
    x_U = R_from_quat(q_pose)[:, 0]
    t = 0.0
    s.fmu.setReal(_vrs(s, "p", 3) + _vrs(s, "quat", 4), list(p_pose + 0.005 * x_U) + list(q_pose))
    for _ in range(4000):
        s.fmu.doStep(t, H)
        t += H
    assert s.fmu.getInteger([s.vr["index"]])[0] == 0
    assert abs(s.fmu.getReal([s.vr["e_xy"]])[0] - 0.005) < 1e-9
    s.fmu.setReal(_vrs(s, "p", 3), list(p_pose + 0.002 * x_U))
    s.fmu.doStep(t, H)
    assert s.fmu.getInteger([s.vr["index"]])[0] == 1


def test_closed_loop_with_the_panda_reaches_and_switches_poses(fmus, open_slave, tmp_path, start_pose):
    """MotionGenerator -> PandaImpedance -> MotionGenerator at 1 ms (a minimal master): the robot
    goes through all three poses to done; at each switch the probe's xy error in the pose's
    frame (computed here from the Panda's output) is below the switch radius; at the end the
    probe sits on the last target (free space: no contact force, so it reaches p + δz z_U)."""
    m = MotionParams()
    poses = _three_poses(start_pose)
    path = _write_path(tmp_path / "path.csv", poses)
    mg = open_slave(fmus[NAME], instance_name="mg")
    pa = open_slave(fmus["PandaImpedance"], instance_name="panda")
    _start(mg, path_file=path)
    _start(pa)
    switch_errors = []
    idx = 0
    t = 0.0
    for _k in range(20000):
        p_ref, q_ref = _ref(mg)
        pa.fmu.setReal(_vrs(pa, "p_ref", 3) + _vrs(pa, "q_ref", 4), list(p_ref) + list(q_ref))
        pa.fmu.doStep(t, H)
        p = np.array(pa.fmu.getReal(_vrs(pa, "p", 3)))
        quat = np.array(pa.fmu.getReal(_vrs(pa, "quat", 4)))
        mg.fmu.setReal(_vrs(mg, "p", 3) + _vrs(mg, "quat", 4), list(p) + list(quat))
        mg.fmu.doStep(t, H)
        t += H
        new_idx = mg.fmu.getInteger([mg.vr["index"]])[0]
        done = mg.fmu.getBoolean([mg.vr["done"]])[0]
        if new_idx != idx or done:
            pp, pq = poses[idx]
            d = R_from_quat(pq).T @ (p - pp)
            switch_errors.append(float(np.hypot(d[0], d[1])))
            idx = new_idx
        if done:
            break
    else:
        pytest.fail("closed loop did not finish the path in 20 s")
    assert idx == 2 and len(switch_errors) == 3
    assert max(switch_errors) < m.switch_radius_m
    for _ in range(3000):  # let the robot settle on the held reference
        pa.fmu.doStep(t, H)
        t += H
    p = np.array(pa.fmu.getReal(_vrs(pa, "p", 3)))
    target = poses[2][0] + m.delta_z_m * R_from_quat(poses[2][1])[:, 2]
    assert np.linalg.norm(p - target) < 2e-4
    assert _angle(np.array(pa.fmu.getReal(_vrs(pa, "quat", 4))), poses[2][1]) < np.radians(0.1)


# ---- bad input ---------------------------------------------------------------------------


def _exit_init_fails(s, needle):
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert needle in s.errors(), s.errors()


def _enter(s, path_file):
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setString([s.vr["path_file"]], [str(path_file)])
    s.fmu.enterInitializationMode()


def test_missing_path_file(fmus, open_slave, tmp_path):
    s = open_slave(fmus[NAME])
    missing = tmp_path / "nope.csv"
    _enter(s, missing)
    _exit_init_fails(s, "path_file")
    assert str(missing) in s.errors()


GOOD_ROW = "0.5,0.1,0.2,1,0,0,0"


@pytest.mark.parametrize(
    "rows, needle",
    [
        ([f"0,0,{GOOD_ROW}", f"1,0,{GOOD_ROW}", "2,0,0.5,0.1,0.2,1,0,0"], "line 4 (path row 2): expected 9"),
        ([f"0,0,{GOOD_ROW}", "1,0,0.5,abc,0.2,1,0,0,0"], "line 3 (path row 1): field 4 is not a number"),
        ([f"0,0,{GOOD_ROW}", "1,0,0.5,nan,0.2,1,0,0,0"], "line 3 (path row 1): field 4 is NaN"),
        ([f"0,0,{GOOD_ROW}", "1,0,0.5,0.1,0.2,2,0,0,0"], "line 3 (path row 1): quaternion norm"),
        ([f"0,0,{GOOD_ROW}", f"5,0,{GOOD_ROW}"], "line 3 (path row 1): index 5, expected 1"),
        ([f"0,0,{GOOD_ROW},7"], "line 2 (path row 0): expected 9 comma-separated fields, got more"),
        ([], "no poses after the header"),
    ],
)
def test_malformed_csv_row_is_named(fmus, open_slave, tmp_path, rows, needle):
    f = tmp_path / "bad.csv"
    f.write_text("\n".join([CSV_HEADER] + rows) + "\n")
    s = open_slave(fmus[NAME])
    _enter(s, f)
    _exit_init_fails(s, needle)


def test_bad_header_and_empty_file(fmus, open_slave, tmp_path):
    f = tmp_path / "hdr.csv"
    f.write_text("i,r,x,y,z,qw,qx,qy,qz\n0,0,0.5,0.1,0.2,1,0,0,0\n")
    s = open_slave(fmus[NAME])
    _enter(s, f)
    _exit_init_fails(s, "line 1: header must be")
    e = tmp_path / "empty.csv"
    e.write_text("")
    s2 = open_slave(fmus[NAME], instance_name="b")
    _enter(s2, e)
    _exit_init_fails(s2, "file is empty")


@pytest.mark.parametrize(
    "name, value",
    [
        ("switch_radius", -0.003),
        ("psi", 0.0),
        ("v_max", float("nan")),
        ("w_max", -1.0),
        ("approach_height", -0.01),
        ("delta_z", float("inf")),
    ],
)
def test_bad_parameters_are_refused_by_name(fmus, open_slave, name, value):
    s = open_slave(fmus[NAME])
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr[name]], [value])
    assert name in s.errors()


@pytest.mark.parametrize("h", [0.0, -0.001])
def test_non_positive_step(fmus, open_slave, h):
    s = open_slave(fmus[NAME])
    _start(s)
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, h)
    assert "communicationStepSize" in s.errors()


def test_mismatched_step(fmus, open_slave):
    s = open_slave(fmus[NAME])
    _start(s)
    s.fmu.doStep(0.0, H)
    with pytest.raises(FMICallException):
        s.fmu.doStep(H, 2 * H)
    assert "communicationStepSize" in s.errors()


def test_approach_pose_comes_first(fmus, open_slave, tmp_path, start_pose):
    """Pose 0 50 mm below and 20 mm beside the start: the reference first goes to pose 0 lifted
    by approach_height along -z_U (passing through it, not cutting the corner), then down."""
    m = MotionParams()
    p0, R0 = start_pose
    pose0 = p0 + 0.05 * R0[:, 2] + 0.02 * R0[:, 0]
    approach = pose0 - m.approach_height_m * R0[:, 2]
    path = _write_path(tmp_path / "path.csv", [(pose0, quat_from_R(R0))])
    s = open_slave(fmus[NAME])
    _start(s, path_file=path)
    closest, t = np.inf, 0.0
    for _ in range(6000):
        p, q = _ref(s)
        s.fmu.setReal(_vrs(s, "p", 3) + _vrs(s, "quat", 4), list(p) + list(q))
        s.fmu.doStep(t, H)
        t += H
        closest = min(closest, float(np.linalg.norm(_ref(s)[0] - approach)))
        if s.fmu.getBoolean([s.vr["done"]])[0]:
            break
    assert closest < 1e-6
    assert s.fmu.getBoolean([s.vr["done"]])[0]
    assert np.linalg.norm(_ref(s)[0] - (pose0 + m.delta_z_m * R0[:, 2])) < 1e-6


def test_unreachable_pose_is_one_clear_error(fmus, open_slave, tmp_path, start_pose):
    """A pose 1.5 m away: the internal model stretches out, cannot follow, and doStep fails
    with a message naming the pose and its line instead of steering on silently."""
    p0, R0 = start_pose
    poses = _three_poses(start_pose)[:1] + [(p0 + np.array([1.5, 0.0, 0.0]), quat_from_R(R0))]
    path = _write_path(tmp_path / "far.csv", poses)
    s = open_slave(fmus[NAME])
    _start(s, path_file=path, params={"v_max": 0.5})
    t = 0.0
    with pytest.raises(FMICallException):
        for _ in range(20000):
            p, q = _ref(s)
            s.fmu.setReal(_vrs(s, "p", 3) + _vrs(s, "quat", 4), list(p) + list(q))
            s.fmu.doStep(t, H)
            t += H
    msg = s.errors()
    assert "path pose 1" in msg and "line 3" in msg and "out of reach" in msg
