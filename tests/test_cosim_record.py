"""The scan record cosim writes for imaging: the anatomy under a mis-registered skin moves with
the true skin (eq. 9's e), and the moving body's offset follows its sinusoid."""

from __future__ import annotations

import numpy as np

from cosim.run import run_scenario
from robust_core.io.record import ScanRecord
from robust_core.paper_values import PAPER
from robust_core.params import SimParams


def test_record_offset_carries_the_registration_error(tmp_path, fmus):
    e = 0.004  # the true skin 4 mm below the registered one
    run_scenario("static-neck", tmp_path, {"contact.registration_error_m": e}, duration=1.0, fmus=fmus)
    rec = ScanRecord.load(tmp_path)
    np.testing.assert_allclose(rec.frame_body_offset_z_m, -e, atol=1e-12)


def test_record_offset_follows_the_moving_body(tmp_path, fmus):
    run_scenario("moving-neck", tmp_path, None, duration=2.0, fmus=fmus)
    rec = ScanRecord.load(tmp_path)
    c = SimParams().contact
    amp, period = PAPER["moving_amplitude_m"].value, PAPER["moving_period_s"].value  # Fig. 9's moving body
    expected = amp * np.sin(2 * np.pi * rec.frame_t_s / period + c.motion_phase_rad)
    np.testing.assert_allclose(rec.frame_body_offset_z_m, expected, atol=1e-9)


def test_record_force_has_one_sign_with_or_without_the_robots_report(tmp_path):
    # a probe pointing straight down (z_U = -z_B) pressed into a level skin: the skin pushes it up
    # with 5 N, so the probe exerts +5 N along z_U, as the robot's F_meas (eq. 9's F_zU) reports
    from cosim.recorder import write_scan_record

    n = 3
    data = {
        "Panda.p": np.tile([0.5, 0.0, 0.1], (n, 1)),
        "Panda.quat": np.tile([0.0, 1.0, 0.0, 0.0], (n, 1)),  # half turn about x_B
        "Contact.F": np.tile([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], (n, 1)),
        "Contact.contact_first": np.zeros(n, int),
        "Contact.contact_last": np.full(n, 15),
        "Contact.surface_offset": np.zeros(n),
    }
    t = 0.05 * np.arange(n)
    forces = []
    for with_meas in (True, False):
        d = dict(data)
        if with_meas:
            d["Panda.F_meas"] = np.tile([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], (n, 1))
        out = tmp_path / str(with_meas)
        out.mkdir()
        write_scan_record(out, d, t, np.eye(4), 16)
        forces.append(ScanRecord.load(out).frame_force_U_N)
    np.testing.assert_allclose(forces[0], [[0.0, 0.0, 5.0]] * n, atol=1e-12)
    np.testing.assert_allclose(forces[1], forces[0], atol=1e-12)


def test_record_and_metrics_carry_the_reported_and_the_true_force(tmp_path, fmus):
    """The robot's estimate (joint torque sensors, friction the model lacks) and the contact's
    true force side by side: both in the record and in metrics.json, near but not equal."""
    m = run_scenario("static-neck", tmp_path, None, duration=6.0, fmus=fmus)
    rec = ScanRecord.load(tmp_path)
    assert rec.frame_true_force_U_N.shape == rec.frame_force_U_N.shape
    touching = rec.frame_contact_first >= 0
    rep, true = rec.frame_force_U_N[touching, 2], rec.frame_true_force_U_N[touching, 2]
    assert touching.sum() > 20 and np.all(true > 0)
    assert 0.0 < np.abs(rep - true).mean() < 1.0
    for k in ("mean", "std", "min", "max"):
        assert np.isfinite(m[f"{k}_force_N"]) and np.isfinite(m[f"true_{k}_force_N"])
    assert m["mean_force_N"] != m["true_mean_force_N"]
    ideal = run_scenario("static-neck", tmp_path / "ideal", {"robot.force_estimate": "ideal"}, duration=6.0, fmus=fmus)
    assert abs(ideal["mean_force_N"] - ideal["true_mean_force_N"]) < 0.05  # only the 0.05 N rounding
