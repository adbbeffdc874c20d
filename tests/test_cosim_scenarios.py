"""Scenarios, `robust scan`, the metrics' geometry and the power-bond energy bookkeeping."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.metrics import scan_window_start, tangent_tracking_error
from cosim.scenarios import SCENARIOS, get_scenario
from cosim.studies import bond_energy
from robust_cli.main import main
from robust_core.errors import UserError
from robust_core.io.record import ScanRecord
from robust_core.params import KC_MOVING, KC_STATIC, SimParams


def test_scenarios_carry_the_papers_settings():
    assert set(SCENARIOS) == {
        "static-neck",
        "static-chest",
        "static-clavicle",
        "static-sternum",
        "moving-chest",
        "moving-neck",
        "flat-press",
    }
    s = SimParams().with_values(get_scenario("static-clavicle").values)
    assert s.impedance.Kc == KC_STATIC and s.motion.delta_z_m == 0.040 and s.planning.g_m == 0.030
    assert s.motion.switch_radius_m == 0.003 and s.contact.motion_amplitude_m == 0.0
    m = SimParams().with_values(get_scenario("moving-neck").values)
    assert m.impedance.Kc == KC_MOVING and m.motion.delta_z_m == 0.080
    assert m.contact.motion_amplitude_m == 0.025 and m.contact.motion_period_s == 3.0
    assert get_scenario("moving-chest").duration_s == 22.0 and not get_scenario("moving-chest").until_done
    assert get_scenario("static-neck").until_done
    with pytest.raises(UserError, match="unknown scenario 'static-knee'"):
        get_scenario("static-knee")


def test_a_tool_override_is_refused_by_name(tmp_path):
    # the Panda FMUs carry the tool compiled in; a run must not plan for another one
    from cosim.run import prepare_scenario

    with pytest.raises(UserError, match=r"tool\.mass_kg = 1\.5: .*compiled into the Panda FMUs"):
        prepare_scenario("flat-press", tmp_path, {"tool.mass_kg": 1.5})
    assert not (tmp_path / "system.ssp").exists()


def test_scan_list(capsys):
    assert main(["scan", "--list"]) == 0
    out = capsys.readouterr().out
    for name in SCENARIOS:
        assert name in out


def test_scan_bad_input_is_one_line(capsys, tmp_path):
    assert main(["scan", "--scenario", "flat-press", "--out", str(tmp_path), "--set", "contact.nope=1"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("robust scan: error:") and "contact.nope" in err and "\n" not in err
    assert main(["scan", "--scenario", "flat-press", "--out", str(tmp_path), "--step-ms", "-1"]) == 1
    assert "must be > 0 ms" in capsys.readouterr().err


def test_short_static_scan_writes_metrics_and_the_scan_record(fmus, tmp_path, capsys):
    # a short static-neck run: the approach, the press-in and the first poses (3.5 s)
    assert (
        main(["scan", "--scenario", "static-neck", "--out", str(tmp_path), "--duration", "3.5", "--no-progress"]) == 0
    )
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["scenario"] == "static-neck" and m["sim_time_s"] == pytest.approx(3.5)
    assert m["path_completed"] is False and m["path_poses"] > 1
    rec = ScanRecord.load(tmp_path)
    assert rec.phantom == "default" and rec.n_face_samples == SimParams().contact.n_face_samples
    assert np.allclose(np.diff(rec.frame_t_s), 0.05)
    # the flange pose carries the probe pose the robot reported: T_B_U = T_B_F T_F_U
    arrays = np.load(tmp_path / "results.npz")
    assert np.allclose((rec.frame_T_B_F @ rec.T_F_U)[:, :3, 3], arrays["Panda.p"], atol=1e-12)
    # the probe starts above the skin and is pressed into it by the end
    assert rec.frame_contact_first[0] == -1 and rec.frame_contact_first[-1] >= 0
    assert rec.frame_force_U_N[-1, 2] > 1.0  # pushing into the body along z_U
    for f in ("system.ssp", "path.csv", "params.json", "results.json"):
        assert (tmp_path / f).is_file()


def test_tangent_tracking_error_ignores_the_normal_offset():
    T = np.tile(np.eye(4), (2, 1, 1))
    T[:, :3, :3] = np.diag([1.0, -1.0, -1.0])  # z_U = -z_B, into a flat skin
    T[1, :3, 3] = [0.1, 0.0, 0.0]
    p = np.array(
        [
            [0.05, 0.0, -0.04],  # on the segment, pressed 40 mm in: 0
            [0.05, 0.002, 0.01],  # 2 mm aside, lifted: 2 mm
            [0.13, 0.0, 0.0],
        ]
    )  # 30 mm past the end: 30 mm
    assert tangent_tracking_error(p, T) == pytest.approx([0.0, 0.002, 0.03], abs=1e-12)


def test_scan_window_starts_after_the_first_pose():
    idx = np.array([0, 0, 0, 1, 1, 2])
    touch = np.array([False, True, True, True, True, True])
    assert scan_window_start(idx, touch, n_poses=3) == 3
    assert scan_window_start(np.zeros(6, dtype=int), touch, n_poses=1) == 1


def _signals(F, p, v, w):
    names = (
        [f"Panda.p[{i}]" for i in (1, 2, 3)]
        + [f"Panda.v[{i}]" for i in (1, 2, 3)]
        + [f"Panda.w[{i}]" for i in (1, 2, 3)]
        + [f"Contact.F[{i}]" for i in range(1, 7)]
    )
    return np.hstack([p, v, w, F]), names


def test_bond_energy_of_a_constant_push_is_force_times_distance():
    n, h = 101, 1e-3
    v = np.tile([0.0, 0.0, -0.02], (n, 1))
    p = np.cumsum(np.vstack([[0.0, 0.0, 0.1], v[1:] * h]), axis=0)
    F = np.tile([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], (n, 1))
    sig, names = _signals(F, p, v, np.zeros((n, 3)))
    e = bond_energy(sig, names, h, "gauss-seidel")
    work = 5.0 * -0.02 * (n - 1) * h  # the tissue pushes up while the probe moves down
    assert e["W_robot_J"] == pytest.approx(work, rel=1e-12)
    assert e["W_tissue_J"] == pytest.approx(work, rel=1e-12)
    assert abs(e["residual_J"]) < 1e-12 * abs(work)


def test_bond_energy_residual_of_a_delayed_spring_is_first_order():
    # probe oscillating into a spring k: the robot side sees F one step late (ZOH), the tissue
    # side sees it on time; their difference shrinks linearly with h
    k, A, om = 600.0, 0.01, 2 * np.pi
    res = []
    for h in (1e-3, 5e-4):
        t = np.arange(0, 1.0 + h / 2, h)
        z = -A * np.sin(om * t)
        vz = -A * om * np.cos(om * t)
        p = np.column_stack([np.zeros_like(t), np.zeros_like(t), z])
        v = np.column_stack([np.zeros_like(t), np.zeros_like(t), vz])
        F = np.zeros((len(t), 6))
        F[:, 2] = -k * z
        sig, names = _signals(F, p, v, np.zeros_like(p))
        res.append(bond_energy(sig, names, h, "gauss-seidel")["residual_J"])
    assert abs(res[0]) > 0
    assert res[0] / res[1] == pytest.approx(2.0, rel=0.05)


def test_start_posture_keeps_the_moving_chest_reference_inside_the_joint_limits():
    # the moving chest's references lie 80 mm inside the body near the bed and close to the base:
    # the elbow is the limiting joint there; cosim's q0 is the shared posture rule's
    from cosim.run import _planned_path, initial_posture
    from robust_core.robot.panda import load_panda
    from robust_core.robot.posture import POSTURE_MARGIN_RAD, reference_chain, start_posture

    p = SimParams().with_values(get_scenario("moving-chest").values)
    path = _planned_path(get_scenario("moving-chest"), p.planning.g_m, p.planning.min_normal_neighbours)
    q0 = initial_posture(p, path.T)
    assert np.array_equal(q0, start_posture(p, path.T).q0_rad)
    robot = load_panda(p.tool)
    refs = reference_chain(path.T, p.motion.delta_z_m, p.motion.approach_height_m)
    assert np.allclose(robot.fk(q0, "probe"), refs[0], atol=1e-5)
    # follow the chain step by step (each IK seeded from the last, as θm does): every reference
    # reached by Pinocchio's FK, every joint POSTURE_MARGIN_RAD inside its limits
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = q0
    for T in refs[1:]:
        q = robot.ik(T, q, tol_m=1e-5, tol_rad=1e-4, max_iter=200)
        assert np.allclose(robot.fk(q, "probe")[:3, 3], T[:3, 3], atol=2e-5)
        assert np.all(q - lo >= POSTURE_MARGIN_RAD) and np.all(hi - q >= POSTURE_MARGIN_RAD)
    # every δz reference is in the chain
    deep = [T[:3, 3] + 0.08 * T[:3, 2] for T in path.T]
    chain = np.array([T[:3, 3] for T in refs])
    assert all(np.min(np.linalg.norm(chain - d, axis=1)) < 1e-9 for d in deep)


def test_step_study_residual_shrinks_with_h(fmus, tmp_path):
    from cosim.studies import step_study

    res = step_study(tmp_path, scenario="flat-press", duration_s=2.0, steps_ms=(0.5, 1.0, 2.0), fmus=fmus)
    rows = {r["h_ms"]: r for r in res["table"]}
    assert set(rows) == {0.5, 1.0, 2.0} and res["reference_h_ms"] == 0.5
    assert rows[0.5]["force_rms_error_N"] == 0.0
    # the press is quasi-static: every h agrees on the mean force within 1 %
    assert res["largest_h_within_1pct_ms"] == 2.0
    # the coupling's energy error is first order in h
    r1, r2 = abs(rows[1.0]["energy_residual_J"]), abs(rows[2.0]["energy_residual_J"])
    assert 0 < abs(rows[0.5]["energy_residual_J"]) < r1 < r2
    assert (tmp_path / "step_study.json").is_file()


def test_camera_noise_seed_draws_the_capture_the_path_is_planned_on(fmus, tmp_path):
    """camera.noise_seed feeds the capture: the default (0) plans on capture 0, another seed on
    its own frame (a path a few tenths of a millimetre away, the camera's noise), and params.json
    records the seed."""
    from cosim.run import prepare_scenario
    from robust_core.scene.camera import capture_default_cloud, default_scan_region_limits
    from robust_core.scene.planning import plan_path

    p = SimParams().with_values(get_scenario("moving-chest").values)
    paths = {}
    for seed in (0, 5):
        prep = prepare_scenario("moving-chest", tmp_path / str(seed), {"camera.noise_seed": seed}, fmus=fmus)
        pts, vp = capture_default_cloud(seed=seed)
        own = plan_path(
            pts,
            default_scan_region_limits("chest"),
            p.planning.g_m,
            viewpoint=vp,
            min_neighbours=p.planning.min_normal_neighbours,
        )
        assert np.array_equal(prep.path.T, own.T)
        assert json.loads((tmp_path / str(seed) / "params.json").read_text())["camera"]["noise_seed"] == seed
        paths[seed] = prep.path.positions
    assert paths[0].shape == paths[5].shape
    shift = np.abs(paths[5] - paths[0]).max()
    assert 1e-6 < shift < 2e-3
