"""Hand-eye (cv2.calibrateHandEye) and pivot calibration on simulated pose sets (Section II.A)."""

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.params import ToolParams
from robust_core.robot.calibration import (
    HAND_EYE_METHODS,
    CalibrationError,
    calibrate_hand_eye,
    compare_hand_eye_methods,
    pivot_calibration,
    rotation_angle_deg,
    simulate_hand_eye_data,
    simulate_pivot_data,
)

NO_NOISE = dict(robot_noise_deg=0.0, robot_noise_m=0.0, camera_noise_deg=0.0, camera_noise_m=0.0)


def test_simulated_pairs_satisfy_the_closed_chain():
    d = simulate_hand_eye_data(seed=4, **NO_NOISE)
    T = d.T_B_F @ d.T_F_C_true @ d.T_C_T  # eq. (1) for the target: the same T_B_T from every view
    np.testing.assert_allclose(T, np.broadcast_to(d.T_B_T_true, T.shape), atol=1e-12)
    # the camera really looks at the target from 0.3-0.5 m
    dist = np.linalg.norm(d.T_C_T[:, :3, 3], axis=1)
    assert np.all((dist > 0.28) & (dist < 0.52)) and np.all(d.T_C_T[:, 2, 3] > 0)


@pytest.mark.parametrize("method", list(HAND_EYE_METHODS))
def test_hand_eye_exact_without_noise(method):
    d = simulate_hand_eye_data(seed=1, **NO_NOISE)
    X = calibrate_hand_eye(d.T_B_F, d.T_C_T, method)
    np.testing.assert_allclose(X, ToolParams().T_F_C, atol=1e-7)


def test_hand_eye_with_noise_all_methods_close_to_truth():
    results = compare_hand_eye_methods(simulate_hand_eye_data(seed=0, n_poses=20))
    assert {r.method for r in results} == set(HAND_EYE_METHODS)
    for r in results:
        # camera noise 0.1 deg / 0.5 mm per view, 20 views: errors well under a degree and 2 mm
        assert r.rot_error_deg < 0.3, r
        assert r.trans_error_m < 2e-3, r
        # residual spread of the target pose: at least the camera's own noise, and not much more
        assert 0.05 < r.residual_rot_deg < 0.3
        assert 0.5e-3 < r.residual_trans_m < 2.5e-3


def test_hand_eye_error_shrinks_with_more_views():
    err = []
    for n in (6, 60):
        e = [
            compare_hand_eye_methods(simulate_hand_eye_data(seed=s, n_poses=n), ("tsai",))[0].trans_error_m
            for s in range(5)
        ]
        err.append(np.mean(e))
    assert err[1] < 0.6 * err[0]


def test_pivot_exact_without_noise():
    T, pB = simulate_pivot_data(seed=2, robot_noise_deg=0.0, robot_noise_m=0.0)
    r = pivot_calibration(T)
    np.testing.assert_allclose(r.p_F_U, ToolParams().p_F_U_m, atol=1e-10)
    np.testing.assert_allclose(r.p_B, pB, atol=1e-10)
    assert r.rms_m < 1e-10


def test_pivot_with_noise_residual_matches_the_noise_level():
    sigma = 1e-4
    n = 80
    T, pB = simulate_pivot_data(seed=3, n_poses=n, robot_noise_deg=0.0, robot_noise_m=sigma)
    r = pivot_calibration(T)
    # least squares with 3n equations and 6 unknowns: E|res|^2 = 3 sigma^2 (1 - 6 / (3n))
    expected = sigma * np.sqrt(3 * (1 - 2 / n))
    assert r.rms_m == pytest.approx(expected, rel=0.2)
    assert np.linalg.norm(r.p_F_U - ToolParams().p_F_U_m) < 3 * sigma


def test_bad_calibration_inputs():
    with pytest.raises(UserError, match="hand-eye method 'nope' unknown"):
        calibrate_hand_eye(np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), "nope")
    with pytest.raises(CalibrationError, match="at least 3 matching pose pairs"):
        calibrate_hand_eye(np.tile(np.eye(4), (2, 1, 1)), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(CalibrationError, match="at least 3 flange poses"):
        pivot_calibration(np.tile(np.eye(4), (2, 1, 1)))
    same = np.tile(np.eye(4), (5, 1, 1))
    with pytest.raises(CalibrationError, match="do not vary enough"):
        pivot_calibration(same)


def test_rotation_angle():
    c, s = np.cos(0.3), np.sin(0.3)
    assert rotation_angle_deg(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])) == pytest.approx(np.degrees(0.3))
