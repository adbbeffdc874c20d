"""PhantomContact's body motion from a motion file (parameter motion_file): the profile's linear
interpolation and slope, its repetition, a restored FMU state, and one logged error per bad file.

Independent truth: the table itself (linear interpolation by hand, numpy.interp), the Lujan et
al. (1999) closed form, and k d + c dd/dt on a level skin."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from scipy.spatial.transform import Rotation

from robust_core.errors import UserError
from robust_core.scene.body_motion import (
    MotionTable,
    lujan_table,
    piecewise_linear_table,
    read_profile_csv,
    write_motion_file,
)
from robust_core.scene.phantom import HeightField, write_surface_file

H0 = 0.05
R_DOWN = Rotation.from_euler("x", 180, degrees=True)


def _quat():
    x, y, z, w = R_DOWN.as_quat()
    return [w, x, y, z]


@pytest.fixture
def surface(tmp_path):
    return str(write_surface_file(tmp_path / "flat.hf", HeightField(-0.2, -0.2, 0.01, 0.01, np.full((41, 41), H0))))


def _open(fmus, open_slave, motion_file, surface, **reals):
    s = open_slave(fmus["PhantomContact"])
    f, vr = s.fmu, s.vr
    f.setString([vr["surface_file"]], [surface])
    f.setString([vr["motion_file"]], [str(motion_file)])
    for k, v in reals.items():
        f.setReal([vr[k]], [v])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    return s


def _run(s, n, h=1e-3, z_probe=H0 - 0.03):
    f, vr = s.fmu, s.vr
    f.exitInitializationMode()
    f.setReal([vr[f"p[{i}]"] for i in (1, 2, 3)], [0.0, 0.0, z_probe])
    f.setReal([vr[f"quat[{i}]"] for i in (1, 2, 3, 4)], _quat())
    off, Fz = [], []
    for k in range(n):
        f.doStep(k * h, h)
        off.append(f.getReal([vr["surface_offset"]])[0])
        Fz.append(f.getReal([vr["F[3]"]])[0])
    return (np.arange(1, n + 1) * h), np.array(off), np.array(Fz)


def test_a_table_is_interpolated_linearly_and_its_slope_is_the_skin_velocity(fmus, open_slave, surface, tmp_path):
    # a triangle 0 -> 10 mm in 0.4 s, back to 0 at 1 s; not periodic: 0 after
    table = MotionTable((0.0, 0.4, 1.0), (0.0, 0.010, 0.0), False)
    path = write_motion_file(tmp_path / "tri.csv", table)
    k, c = 635.0, 15.0
    s = _open(fmus, open_slave, path, surface, k=k, c=c, mu=0.0, amp=0.02)  # amp ignored: the file wins
    t, off, Fz = _run(s, 1500)
    by_hand = np.where(t <= 0.4, 0.010 * t / 0.4, np.where(t <= 1.0, 0.010 * (1.0 - t) / 0.6, 0.0))
    assert np.allclose(off, by_hand, rtol=0, atol=1e-15)
    rate = np.where(t < 0.4, 0.010 / 0.4, np.where(t < 1.0, -0.010 / 0.6, 0.0))
    inner = np.abs(t - 0.4) > 1e-9
    inner &= np.abs(t - 1.0) > 1e-9
    expect = k * (H0 + by_hand - (H0 - 0.03)) + c * rate
    assert np.allclose(Fz[inner], expect[inner], rtol=1e-12, atol=1e-12)


def test_a_periodic_lujan_profile_repeats_and_matches_its_closed_form(fmus, open_slave, surface, tmp_path):
    b, n, tau, phi = -0.012, 2, 1.5, 0.4
    path = write_motion_file(tmp_path / "lujan.csv", lujan_table(b, n, tau, phi))
    s = _open(fmus, open_slave, path, surface, mu=0.0)
    t, off, _ = _run(s, 4000)  # 2.7 cycles
    closed = -b * np.cos(np.pi * t / tau - phi) ** (2 * n)
    # linear between 1 ms samples: the error bound of body_motion.LUJAN_SAMPLE_S
    assert np.max(np.abs(off - closed)) < 1e-7
    assert np.max(np.abs(off - closed)) > 0  # it is the table, not the formula


def test_a_restored_state_keeps_the_profile(fmus, open_slave, surface, tmp_path):
    path = write_motion_file(tmp_path / "sine.csv", MotionTable((0.0, 0.5, 1.0), (0.0, 0.01, 0.0), True))
    s = _open(fmus, open_slave, path, surface, mu=0.0)
    f, vr = s.fmu, s.vr
    f.exitInitializationMode()
    f.setReal([vr[f"p[{i}]"] for i in (1, 2, 3)], [0.0, 0.0, H0 - 0.03])
    f.setReal([vr[f"quat[{i}]"] for i in (1, 2, 3, 4)], _quat())
    for k in range(300):
        f.doStep(k * 1e-3, 1e-3)
    state = f.serializeFMUstate(f.getFMUstate())
    ref = []
    for k in range(300, 900):
        f.doStep(k * 1e-3, 1e-3)
        ref.append(f.getReal([vr["surface_offset"]])[0])
    f.setFMUstate(f.deSerializeFMUstate(state))
    again = []
    for k in range(300, 900):
        f.doStep(k * 1e-3, 1e-3)
        again.append(f.getReal([vr["surface_offset"]])[0])
    assert again == ref and max(ref) > 0.009


@pytest.mark.parametrize(
    "text, expect",
    [
        ("t_s,dz_m\n0,0\n1,0\n", "bad header"),
        ("ROBUST-MOTION 1 periodic=0\nt_s,dz_m\n0,0\n", "rows (need 2"),
        ("ROBUST-MOTION 1 periodic=0\nt_s,dz_m\n0,0\n1,0\n0.5,0\n", "time not increasing"),
        ("ROBUST-MOTION 1 periodic=0\nt_s,dz_m\n0,0\n1,nan\n", "NaN or infinity"),
        ("ROBUST-MOTION 1 periodic=0\nt_s,dz_m\n0,0\n1;0\n", "expected 't,dz'"),
    ],
)
def test_a_bad_motion_file_is_an_error_with_its_name(fmus, open_slave, surface, tmp_path, text, expect):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    s = _open(fmus, open_slave, path, surface)
    n = len(s.messages)
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    msg = "\n".join(t for st, t in s.messages[n:] if st == 3)
    assert expect in msg and str(path) in msg, msg


def test_profile_csv_errors_name_the_file_and_row(tmp_path):
    p = tmp_path / "b.csv"
    p.write_text("t_s,dz_m\n0,0\n1,0.01\n1,0\n")
    with pytest.raises(UserError, match=r"b\.csv: time is not increasing at line 4"):
        read_profile_csv(p, False)
    p.write_text("t_s,dz_m\n0,0\n1,nan\n")
    with pytest.raises(UserError, match="line 3 holds NaN"):
        read_profile_csv(p, False)
    p.write_text("time,dz\n0,0\n")
    with pytest.raises(UserError, match="header 't_s,dz_m'"):
        read_profile_csv(p, False)
    p.write_text("t_s,dz_m\n0,0\n1,0.01\n")
    with pytest.raises(UserError, match="periodic, but its last dz"):
        read_profile_csv(p, True)


def test_piecewise_linear_profile_keeps_its_bounds():
    t = piecewise_linear_table([0, 1, 2], [0, 0.01, -0.01], max_abs_m=0.01, max_rate_m_per_s=0.02)
    assert t(np.array([0.5, 1.5])).tolist() == pytest.approx([0.005, 0.0])
    with pytest.raises(UserError, match="rate 0.02 m/s"):
        piecewise_linear_table([0, 1, 2], [0, 0.01, -0.01], max_rate_m_per_s=0.015)
    with pytest.raises(UserError, match=r"\|dz\| = 0.01 m"):
        piecewise_linear_table([0, 1], [0, 0.01], max_abs_m=0.005)
