"""The Fig. 7 accuracy experiment: shaft localisation and its error sources."""

import numpy as np
import pytest

from robust_core.accuracy import AccuracyParams, find_shafts, run_accuracy, run_accuracy_repeats
from robust_core.errors import UserError
from robust_core.geometry.frames import make_T
from robust_core.imaging.ultrasound import SPEED_OF_SOUND_M_PER_S
from robust_core.params import ToolParams
from robust_core.scene.phantom import gelatin_phantom


@pytest.mark.slow
def test_zero_noise_localises_all_shafts_sub_pixel():
    r = run_accuracy(AccuracyParams.ideal())
    assert r.errors_m.size == 20
    assert r.errors_m.max() < 0.5e-3
    assert r.mean_error_m < 0.15e-3  # a pixel is 0.15 mm


def test_known_calibration_offset_shows_up_in_full():
    T_F_U = ToolParams().T_F_U
    est = T_F_U @ make_T(None, [0.001, 0.0, 0.0])  # calibration 1 mm off along x_U
    r = run_accuracy(AccuracyParams.ideal(), T_F_U_est=est)
    err = r.found_B_m - r.truth_B_m
    np.testing.assert_allclose(err[:, 0], 1e-3, atol=1.5e-4)  # x_U = +x_B in these poses
    assert np.all(np.abs(err[:, 2]) < 1.5e-4)


@pytest.mark.slow
def test_speed_of_sound_scales_depth():
    g = gelatin_phantom()
    p = AccuracyParams.ideal(speed_of_sound_m_per_s=1480.0)
    r = run_accuracy(p, phantom=g)
    depth = (g.top_z_m - p.press_m) - r.truth_B_m[:, 2]
    expected = depth * (SPEED_OF_SOUND_M_PER_S / 1480.0 - 1.0)  # shown too deep: z too low
    np.testing.assert_allclose(r.truth_B_m[:, 2] - r.found_B_m[:, 2], expected, atol=1.5e-4)


@pytest.mark.slow
def test_error_grows_with_noise():
    means = []
    for s in (0.0, 5e-4, 2e-3):
        p = AccuracyParams.ideal(pose_noise_m=s)
        means.append(run_accuracy_repeats(p, repeats=3)["mean_error_mm"])
    assert means[0] < means[1] < means[2]
    # Gaussian noise sigma per axis: E|e| = sigma sqrt(8/pi) for the translation part
    assert means[2] == pytest.approx(2.0 * np.sqrt(8 / np.pi), rel=0.3)


@pytest.mark.slow
def test_defaults_near_the_paper():
    r = run_accuracy_repeats(AccuracyParams(), repeats=5)
    assert r["n_points"] == 100
    assert 0.5 < r["mean_error_mm"] < 2.5  # the paper: 1.19 +- 0.76 mm


def test_find_shafts_empty_and_bad_params():
    assert find_shafts(np.zeros((460, 256), np.uint8)).shape == (0, 2)
    with pytest.raises(UserError, match="pose_noise_m"):
        run_accuracy(AccuracyParams(pose_noise_m=-1.0))


def test_cli_accuracy(tmp_path):
    import json

    from robust_cli.main import main

    assert main(["accuracy", "--out", str(tmp_path), "--repeats", "2"]) == 0
    js = json.loads((tmp_path / "accuracy.json").read_text())
    assert js["n_points"] == 40
    assert js["mean_error_mm"] > 0 and js["std_error_mm"] > 0
    assert main(["accuracy", "--out", str(tmp_path), "--pose-noise-mm", "-1"]) == 1
