"""B-mode image formation: geometry, zero columns, body-fixed speckle, tissue contrast."""

import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.geometry.frames import make_T, pixel_to_base
from robust_core.imaging.ultrasound import (
    PRESETS,
    BModeSimulator,
    ImagingSettings,
    get_settings,
    label_image,
    label_record,
    pixel_points_B,
    simulate_record,
)
from robust_core.params import ImageParams, ToolParams
from robust_core.scene.phantom import LABELS, TissueSlab, default_phantom, gelatin_phantom
from robust_core.scene.sweeps import record_from_poses, sweep_flange_poses, sweep_record

T_F_U = ToolParams().T_F_U
IM = ImageParams()


@pytest.fixture(scope="module")
def neck():
    ph = default_phantom()
    rec = sweep_record(ph, 0.533, 0.09, 0.15, 12, T_F_U, press_m=0.002)
    imgs, labs = simulate_record(rec, "setting1", with_labels=True)
    return ph, rec, imgs, labs


def test_image_size_and_type(neck):
    _, rec, imgs, _ = neck
    assert imgs.shape == (rec.n_frames, 460, 256) and imgs.dtype == np.uint8


def test_pixel_grid_is_eq2():
    ph = default_phantom()
    P = sweep_flange_poses(ph, 0.533, 0.1, 0.1, 1, T_F_U)[0]
    c, r = np.meshgrid(np.arange(256), np.arange(460))
    ref = pixel_to_base(P, T_F_U, c, r, IM.pixel_width_m, IM.pixel_height_m, IM.width_m)
    np.testing.assert_allclose(pixel_points_B(P @ T_F_U, IM), ref, atol=1e-12)


def test_fast_labels_equal_full_evaluation(neck):
    ph, rec, _, labs = neck
    T_B_U = rec.frame_T_B_U
    sim = BModeSimulator(ph)
    for k in (0, 6, 11):
        # against the numpy definition of the anatomy (phantom.labels itself is compiled)
        full = ph.labels_numpy(pixel_points_B(T_B_U[k], IM, push_m=sim.tissue_push(T_B_U[k])))
        full[:, ~rec.column_contact(256)[k]] = 0
        np.testing.assert_array_equal(labs[k], full)


def test_zero_columns_exactly_where_face_is_off_skin(neck):
    _, rec, imgs, labs = neck
    contact = rec.column_contact(256)
    assert (~contact).any() and contact.any(), "the sweep should include partial contact"
    n_gap = 0
    for k in range(rec.n_frames):
        coupled = contact[k] & (labs[k][0] != LABELS["air"])  # no air between face and skin
        n_gap += int((contact[k] & ~coupled).sum())
        assert np.all(imgs[k][:, ~coupled] == 0)
        assert np.all(imgs[k][:, coupled].max(axis=0) > 0)  # every coupled column has echoes
    assert n_gap < 0.05 * contact.sum()  # the record's contact is nearly exact


def test_tissue_push_keeps_the_skin_at_the_face(neck):
    """The face sits 2 mm inside the rigid phantom's skin; pushed tissue puts the skin layer
    back at the top rows and the jugular at its depth below the skin."""
    ph, rec, _, labs = neck
    contact = rec.column_contact(256)
    k = 6
    top = labs[k][0, contact[k]]
    assert np.mean(top == LABELS["skin"]) > 0.95
    unpushed = label_image(ph, rec.frame_T_B_U[k], 0.0, IM, contact[k])
    assert np.mean(unpushed[0, contact[k]] == LABELS["skin"]) < np.mean(top == LABELS["skin"])
    # the lumen is about 2 mm / h = 13 rows deeper with the push than without
    rows = lambda L: np.nonzero((L == LABELS["jugular_lumen"]).any(axis=1))[0]
    assert 8 <= rows(labs[k]).min() - rows(unpushed).min() <= 18


def test_lumen_darker_than_tissue_wall_brighter(neck):
    _, _, imgs, labs = neck
    tissue = imgs[labs == LABELS["tissue"]].mean()
    lumen = imgs[labs == LABELS["jugular_lumen"]].mean()
    wall = imgs[labs == LABELS["jugular_wall"]].mean()
    assert lumen < 0.4 * tissue
    assert wall > tissue + 10


R_DOWN = np.diag([1.0, -1.0, -1.0])  # z_U down, x_U = +x_B


@functools.cache
def _bench():
    """benchmarks/bench_imaging.py, whose speckle and PSF measurements these tests assert on."""
    spec = importlib.util.spec_from_file_location(
        "bench_imaging", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_imaging.py"
    )
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


def test_speckle_is_fixed_to_the_body():
    """Same body point seen from two frames: probe and body both raised by d -> same image."""
    g = gelatin_phantom()
    sim = BModeSimulator(g, ImagingSettings(noise_dB=-300.0))
    d = 0.0123
    a = sim.frame(make_T(R_DOWN, [0.48, -0.05, g.top_z_m]), 0.0).astype(int)
    b = sim.frame(make_T(R_DOWN, [0.48, -0.05, g.top_z_m + d]), d).astype(int)
    assert np.mean(np.abs(a - b) <= 1) > 0.999  # round-off of the shifted cell indices only


def _beam_lateral_correlation(probe, z_m: float, frequency_Hz: float, shift_m: float) -> float:
    """Complex correlation at a lateral shift of fully developed speckle through the probe's
    two-way beam at depth z: R(shift) / R(0), R = the inverse transform of the lateral power
    spectrum averaged over the echo's band, each frequency weighted by its power |S G|^2
    (Goodman 2007 sec. 4.4 with Parseval over the echo's time axis); the beam from
    Probe.lateral_psf_grid (tested against the Fresnel closed form below)."""
    from robust_core.imaging.ultrasound import iq_filter_gain, pulse_spectrum

    n, dx = 2048, 1.0e-5
    f, S = pulse_spectrum(frequency_Hz, probe.fractional_bandwidth, probe.transmit_cycles)
    fq = np.linspace(f[S >= 0.1 * S.max()][0], f[S >= 0.1 * S.max()][-1], 21)
    w = (np.interp(fq, f, S) * iq_filter_gain(fq, frequency_Hz, probe.fractional_bandwidth)) ** 2
    P = sum(wi * np.abs(np.fft.fft(probe.lateral_psf_grid(n, dx, z_m, 1540.0 / fi))) ** 2 for fi, wi in zip(fq, w))
    kx = np.fft.fftfreq(n, dx)
    return float(np.real(np.sum(P * np.exp(2j * np.pi * kx * shift_m)) / np.sum(P)))


@pytest.mark.parametrize("shift_m", [0.05e-3, 0.2e-3])
def test_decorrelation_with_lateral_shift_follows_the_psf(shift_m):
    """A pixel's envelope as the probe slides by shift along x_U over a body-fixed scatterer
    field decorrelates as the beam says: envelope correlation from the complex one (Goodman),
    of the probe's rect-aperture beam over the pulse's band, per row (23-46 mm), averaged.
    (Before issue 25 the same test against the Gaussian PSF's exp(-shift^2 / 4 s^2).)"""
    from robust_core.imaging.ultrasound import rayleigh_envelope_correlation

    ph = TissueSlab()
    sim = BModeSimulator(ph, ImagingSettings(noise_dB=-300.0), push_tissue=False)
    rows, cols = slice(150, 300), slice(20, 236)
    got = []
    for y in (-0.05, -0.03):
        a = sim.envelope(make_T(R_DOWN, [0.48, y, ph.top_m]))[rows, cols]
        b = sim.envelope(make_T(R_DOWN, [0.48 + shift_m, y, ph.top_m]))[rows, cols]
        got.append(np.corrcoef(a.ravel(), b.ravel())[0, 1])
    f = sim.settings.frequency_MHz * 1e6
    theory = np.mean(
        [
            rayleigh_envelope_correlation(
                _beam_lateral_correlation(sim.settings.probe, r * IM.pixel_height_m, f, shift_m)
            )
            for r in range(150, 300, 15)
        ]
    )
    assert abs(np.mean(got) - theory) < 0.03, (np.mean(got), theory)


@pytest.mark.parametrize("band_m", [(0.017, 0.023), (0.030, 0.040)])
def test_decorrelation_with_elevation_shift_follows_the_beam(band_m):
    """Issue 25: moving the probe 0.5 mm (and 0.2 mm) along y_U, the envelope decorrelates as
    the elevation beam says, not as a cut slab: Goodman's envelope correlation of the complex
    rho = exp(-d^2 / 4 sigma_e^2) of the Gaussian elevation profile (sigma_e per row: the lens
    focus at 18 mm, the far field beyond), averaged over the rows, within 0.05. The former
    +-0.4 mm slab gave 0.06 / 0.14 at 0.5 mm where the beam gives 0.21 / 0.87."""
    from robust_core.imaging.ultrasound import rayleigh_envelope_correlation

    ph = TissueSlab()
    sim = BModeSimulator(ph, ImagingSettings(noise_dB=-300.0), push_tissue=False)
    rows = slice(int(band_m[0] / IM.pixel_height_m), int(band_m[1] / IM.pixel_height_m))
    cols = slice(20, 236)
    for d in (0.5e-3, 0.2e-3):
        got = []
        for x in (0.46, 0.48, 0.50):
            for y in (-0.05, -0.03):
                a = sim.envelope(make_T(R_DOWN, [x, y, ph.top_m]))[rows, cols]
                b = sim.envelope(make_T(R_DOWN, [x, y + d, ph.top_m]))[rows, cols]
                got.append(np.corrcoef(a.ravel(), b.ravel())[0, 1])
        sig = sim.sigma_elev_m[rows]
        theory = float(np.mean(rayleigh_envelope_correlation(np.exp(-(d**2) / (4 * sig**2)))))
        assert abs(np.mean(got) - theory) < 0.05, (d, np.mean(got), theory)


def test_speckle_moves_with_a_lateral_shift_where_the_field_is_thinned():
    """The probe slid by exactly one pixel along x_U sees the same scatterers one column over:
    the envelope shifted by a column is the same (float32 round-off), also in the deep rows
    where the elevation slab is thinned (keep probability < 1: the kept cells must be the
    body's, not the pose's)."""
    ph = TissueSlab()
    sim = BModeSimulator(ph, ImagingSettings(noise_dB=-300.0), push_tissue=False)
    assert sim._keep_row[300] < 0.5 < sim._keep_row[120] == 1.0
    a = sim.envelope(make_T(R_DOWN, [0.48, -0.05, ph.top_m]))
    b = sim.envelope(make_T(R_DOWN, [0.48 + IM.pixel_width_m, -0.05, ph.top_m]))
    for rows in (slice(100, 160), slice(250, 400)):
        A, B = a[rows, 21:236], b[rows, 20:235]
        assert np.max(np.abs(A - B)) < 1e-3 * np.max(A)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_envelope_snr_is_rayleigh_at_every_preset(name):
    """Fully developed speckle: envelope mean / std = sqrt(pi / (4 - pi)) = 1.91 (Rayleigh),
    per row normalised for the depth trend (residual loss, TGC): measured as
    benchmarks/bench_imaging.py --pymust prints it."""
    assert _bench().envelope_snr(name) == pytest.approx(np.sqrt(np.pi / (4 - np.pi)), abs=0.08)


@pytest.mark.slow
def test_presets_brightness_ordered_as_their_gains(neck):
    """Gain shifts brightness, DR only the contrast around mid grey: over the same frames the
    mean grey is ordered as the presets' gains; DR alone scales the tissue's median distance
    from mid grey by 60/40 (echo levels in dB map linearly onto grey) and widens the spread."""
    from dataclasses import replace

    _, rec, _, labs = neck
    contact = rec.column_contact(256)
    mean = {}
    for name in PRESETS:
        imgs = simulate_record(rec, name)
        mean[name] = np.mean([imgs[k][:, contact[k]].mean() for k in range(rec.n_frames) if contact[k].any()])
    order = sorted(PRESETS, key=lambda n: PRESETS[n].gain_dB)
    assert [mean[n] for n in order] == sorted(mean.values()), mean
    k = 6
    T = rec.frame_T_B_U[k]
    tissue = labs[k] == LABELS["tissue"]
    g60 = BModeSimulator(default_phantom(), "setting1").frame(T, 0.0, contact[k], k)[tissue]
    g40 = BModeSimulator(default_phantom(), replace(PRESETS["setting1"], dynamic_range_dB=40.0)).frame(
        T, 0.0, contact[k], k
    )[tissue]
    assert np.median(g40.astype(float)) - 128 == pytest.approx(1.5 * (np.median(g60) - 128), abs=3)
    assert g40.std() > 1.2 * g60.std()  # 1.5 without the clipping at grey 0


def test_probe_psf_widths():
    """The probe model's pulse equals PyMUST's (pymust.getpulse, pulse-echo, of the L11-5v: the
    envelope's -6 dB width and the spectrum's peak); the lateral PSF is narrowest near the
    transmit focus and wider at 7 than at 13 MHz; the elevation narrowest at the lens focus."""
    from scipy.signal import hilbert

    from robust_core.imaging.ultrasound import Probe, pulse_echo

    pymust = pytest.importorskip("pymust")
    p = pymust.getparam("L11-5v")
    p.fs = 4 * p.fc
    pulse, t = pymust.getpulse(p, 2)
    env = np.abs(hilbert(pulse))
    above = t[env >= 0.5 * env.max()]
    spec = np.abs(np.fft.rfft(pulse, 1 << 15))
    f_peak = np.fft.rfftfreq(1 << 15, t[1] - t[0])[np.argmax(spec)]
    f_pe, width = pulse_echo(p.fc, p.bandwidth / 100, 1.0)
    assert width == pytest.approx(above[-1] - above[0], rel=0.03)
    assert f_pe == pytest.approx(f_peak, rel=0.02)
    pr = Probe()
    z = np.array([0.005, pr.transmit_focus_m, 0.05])
    lat = pr.sigma_lateral_m(z, 10e6)
    assert lat[1] < lat[0] and lat[1] < lat[2]
    assert np.all(pr.sigma_lateral_m(z, 7e6) > pr.sigma_lateral_m(z, 13e6))
    el = pr.sigma_elevation_m(np.array([0.005, pr.elevation_focus_m, 0.05]), 10e6)
    assert el[1] < el[0] and el[1] < el[2]


def test_jugular_collapses_with_contact_force_carotid_stays_round():
    """The jugular's lumen in the labels shrinks as the recorded force grows; the carotid's
    does not; with compression off, the force changes nothing."""
    ph = default_phantom()
    P = sweep_flange_poses(ph, 0.533, 0.12, 0.12, 1, T_F_U, press_m=0.002)
    areas, carotid = [], []
    for F in (0.0, 1.0, 3.0, 6.0):
        rec = record_from_poses(np.repeat(P, 1, axis=0), T_F_U, ph, force_U_N=np.array([[0.0, 0.0, F]]))
        lab = label_record(rec, ph)[0]
        areas.append(int((lab == LABELS["jugular_lumen"]).sum()))
        carotid.append(int((lab == LABELS["carotid_lumen"]).sum()))
        if F == 6.0:
            rigid = label_record(rec, ph, compress_jugular=False)[0]
    assert areas[0] > 1000 and all(a > b for a, b in zip(areas, areas[1:])), areas
    assert len(set(carotid)) == 1
    assert int((rigid == LABELS["jugular_lumen"]).sum()) == areas[0]


def _pose_over_jugular(ph, tilt_deg: float, y_m: float, press_m: float = 0.003) -> np.ndarray:
    """T_B_U with z_U tilted by ``tilt_deg`` about y_B from straight down, its beam through the
    jugular's centre at y_m, the face pressed ``press_m`` into the skin along z_U."""
    t = np.radians(tilt_deg)
    R = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]]) @ np.diag([1.0, -1.0, -1.0])
    xc, zc = ph.tubes[0].centre(np.array(y_m), ph.height)
    c, ez = np.array([float(xc), y_m, float(zc)]), R[:, 2]
    lo, hi = 0.0, 0.05  # distance back along the beam to the skin
    for _ in range(60):
        m = (lo + hi) / 2
        q = c - m * ez
        lo, hi = (lo, m) if q[2] > ph.height(q[:1], q[1:2])[0] else (m, hi)
    return make_T(R, c - (lo - press_m) * ez)


@pytest.mark.parametrize("tilt_deg, y_m", [(0.0, 0.02), (40.0, 0.12)])
def test_jugular_collapses_across_the_probe_axis_at_any_tilt(tilt_deg, y_m):
    """Issue 25: pressed along its own axis z_U at 0 and 40 degrees from vertical (poses where
    the skin's normal is that tilt: 8 and 41 degrees there), the collapsed jugular's long axis
    (the lumen's pixels' second moments, in mm) lies across the probe axis, i.e. along the
    image's x, within 10 degrees; the former vertical-only squeeze put it ~40 degrees off at a
    40 degree tilt. Its rest lumen (no force) is the phantom's, 1.43:1, wider than tall in B."""
    ph = default_phantom()
    T_B_U = _pose_over_jugular(ph, tilt_deg, y_m)
    T_B_F = T_B_U @ np.linalg.inv(T_F_U)
    angles, px = [], []
    for F in (0.0, 3.0):
        rec = record_from_poses(T_B_F[None], T_F_U, ph, force_U_N=np.array([[0.0, 0.0, F]]))
        assert rec.column_contact(IM.n_columns)[0].all()
        r, c = np.nonzero(label_record(rec, ph)[0] == LABELS["jugular_lumen"])
        w, v = np.linalg.eigh(np.cov(np.stack([c * IM.pixel_width_m, r * IM.pixel_height_m])))
        angles.append(np.degrees(np.arctan2(v[1, 1], v[0, 1])) % 180.0)
        px.append((r.size, w[1] / w[0]))
    assert px[1][0] < 0.2 * px[0][0] and px[1][1] > 10**2, px  # collapsed and flat
    off = min(angles[1], 180.0 - angles[1])
    assert off < 10.0, angles


def test_shadow_under_bone():
    ph = default_phantom()
    # over a rib beside the sternum: the probe straight down, chest
    x, y = 0.56, -0.046
    R = np.diag([1.0, -1.0, -1.0])
    T = make_T(R, [x, y, float(ph.height(x, y)) - 0.001])
    lab = label_image(ph, T)
    assert (lab == LABELS["bone"]).any()
    img = BModeSimulator(ph, "setting1").frame(T, labels=lab)
    cols = np.nonzero((lab == LABELS["bone"]).any(axis=0))[0]
    c = cols[len(cols) // 2]
    bottom = np.nonzero(lab[:, c] == LABELS["bone"])[0].max()
    below = img[bottom + 10 :, c - 2 : c + 3].mean()
    beside = img[bottom + 10 :, :20].mean() if not (lab[:, :20] == LABELS["bone"]).any() else None
    assert below < 20
    if beside is not None:
        assert beside > below + 40


@pytest.mark.slow
def test_frequency_changes_speckle_size():
    """Lateral grain scales with the wavelength: the 2-px lateral autocorrelation of the grey
    speckle of homogeneous tissue is larger at 6 than at 13 MHz."""
    g = TissueSlab()
    T = make_T(R_DOWN, [0.48, -0.05, g.top_m])

    def grain(f):
        img = (
            BModeSimulator(g, ImagingSettings(frequency_MHz=f, noise_dB=-300), push_tissue=False).frame(T).astype(float)
        )
        x = img[40:300, 20:236]
        x = x - x.mean(axis=1, keepdims=True)  # depth trend out
        return np.mean(x[:, :-2] * x[:, 2:]) / np.mean(x * x)  # lateral autocorrelation at 2 px

    assert grain(6.0) > grain(13.0) + 0.1


def test_bad_setting_name():
    with pytest.raises(UserError, match="setting4"):
        get_settings("setting4")
    with pytest.raises(UserError, match="frequency_MHz"):
        get_settings(ImagingSettings(frequency_MHz=0.0))
    assert set(PRESETS) == {"setting1", "setting2", "setting3"}


@pytest.mark.slow
@pytest.mark.parametrize("focused", [False, True], ids=["plane-wave", "focused-20mm"])
def test_psf_within_25_percent_of_pymust_for_the_l11_5v(focused):
    """Issue 16: the probe model's PSF (so its speckle grain, see the decorrelation test) against
    PyMUST's simulation of the same probe (pymust.getparam('L11-5v'); a plane-wave transmit, or
    the default transmit focus 20 mm at F# 2; receive F# 1.75) at 10, 20 and 35 mm (before, at
    and beyond the focus), -6 dB widths of a point's envelope, lateral and axial. Small: 9
    lateral positions per depth (~3 s per transmit)."""
    from dataclasses import replace

    from robust_core.imaging.ultrasound import Probe

    pytest.importorskip("pymust")
    bench = _bench()
    pr = Probe() if focused else replace(Probe(), transmit_focus_m=np.inf)
    assert not focused or pr.transmit_focus_m == 0.020
    depths = (0.010, 0.020, 0.035)
    got = bench.pymust_psf(
        depths, pr.transmit_focus_m, pr.f_number_rx, n_lateral=9, half_m=0.6e-3, f_number_tx=pr.f_number_tx
    )
    k = 2 * np.sqrt(2 * np.log(2))
    for z, (lat, ax) in zip(depths, got):
        assert k * float(pr.sigma_lateral_m(z, 7.6e6)) == pytest.approx(lat, rel=0.25), z
        assert k * pr.sigma_axial_m(7.6e6) == pytest.approx(ax, rel=0.25), z
    if focused:  # the focus narrows PyMUST's beam and the model's alike
        assert got[1][0] < 0.85 * min(got[0][0], got[2][0])
        assert pr.sigma_lateral_m(0.020, 7.6e6) < 0.85 * min(pr.sigma_lateral_m(np.array([0.010, 0.035]), 7.6e6))
        # and the simulated images' speckle grain (intensity autocovariance -6 dB widths of
        # homogeneous tissue at 7.6 MHz), lateral and axial, follows PyMUST's PSF too (issue 16;
        # the axial was 2x PyMUST's with the former 1 px display smoothing)
        grains = bench.image_grain(depths)
        for z, (lat, ax), (g_lat, g_ax) in zip(depths, got, grains):
            assert g_lat == pytest.approx(lat, rel=0.25), z
            assert g_ax == pytest.approx(ax, rel=0.25), z
        # and it is the PSF's, not the pixel grid's: the axial grain is sub-2-row (< 0.30 mm)
        assert max(g for _, g in grains) < 2 * IM.pixel_height_m


@pytest.mark.slow
@pytest.mark.parametrize("focused", [False, True], ids=["plane-wave", "focused-20mm"])
def test_speckle_grain_within_5_percent_of_pymust(focused):
    """Issue 25: the speckle grain of the simulated images (intensity autocovariance -6 dB
    widths, homogeneous tissue, 7.6 MHz, seed 0, read at whole-pixel lags on the 0.148 x 0.152
    mm grid) within 5 % of PyMUST's on the same grid, lateral and axial, at 10, 20 and 35 mm:
    PyMUST's speckle from its complex PSF of the L11-5v (simus + rf2iq + dasmtx, the point
    moved across the line; fully developed speckle's intensity autocovariance is |R|^2 of the
    PSF's autocorrelation R, the Siegert relation, so no scatterer draw enters PyMUST's side).
    Before: a Gaussian beam fitted to the -6 dB widths, 9-24 % coarser (and the former 25 %
    test above compared widths, not grains). The lateral half is partly FITTED: Probe.
    rx_aperture_fraction was chosen on these very depths (its docstring); the axial half is a
    prediction. The held-out test below checks the lateral grain at depths the fit did not see."""
    from dataclasses import replace

    from robust_core.imaging.ultrasound import Probe

    pytest.importorskip("pymust")
    bench = _bench()
    pr = Probe() if focused else replace(Probe(), transmit_focus_m=np.inf)
    depths = (0.010, 0.020, 0.035)
    ours = bench.image_grain(depths, probe=pr)
    for z, (g_lat, g_ax) in zip(depths, ours):
        h = bench.pymust_psf2d(z, pr.transmit_focus_m, pr.f_number_rx, f_number_tx=pr.f_number_tx)
        lat, ax = bench.speckle_grain_of_psf(h)
        assert g_lat == pytest.approx(lat, rel=0.05), (z, g_lat, lat)
        assert g_ax == pytest.approx(ax, rel=0.05), (z, g_ax, ax)


@pytest.mark.slow
@pytest.mark.parametrize("focused", [False, True], ids=["plane-wave", "focused-20mm"])
def test_speckle_grain_within_5_percent_of_pymust_at_depths_the_fit_did_not_see(focused):
    """The fitted rx_aperture_fraction (10, 20, 35 mm) held out at 15 and 28 mm against PyMUST's
    grain, lateral and axial, within the same 5 %. Measured when written: plane wave -4.2 / -1.4 %
    lateral (unfitted 1.0: -9.3 / -6.4 %), focused +0.6 / +1.1 % (unfitted -4.4 / -3.8 %)."""
    from dataclasses import replace

    from robust_core.imaging.ultrasound import Probe

    pytest.importorskip("pymust")
    bench = _bench()
    pr = Probe() if focused else replace(Probe(), transmit_focus_m=np.inf)
    depths = (0.015, 0.028)
    for z, (g_lat, g_ax) in zip(depths, bench.image_grain(depths, probe=pr)):
        lat, ax = bench.speckle_grain_of_psf(
            bench.pymust_psf2d(z, pr.transmit_focus_m, pr.f_number_rx, f_number_tx=pr.f_number_tx)
        )
        assert g_lat == pytest.approx(lat, rel=0.05), (z, g_lat, lat)
        assert g_ax == pytest.approx(ax, rel=0.05), (z, g_ax, ax)


def test_lateral_beam_is_the_fresnel_closed_form():
    """Probe.lateral_psf_grid (the DFT of the sampled apertures, what the kernels use) without
    the elements' directivity equals Probe.lateral_psf, the Fresnel-integral closed form, which
    equals a direct quadrature of the Fresnel diffraction integral over the transmit aperture
    times the receive sinc (Goodman, Fourier Optics, eq. 4-17); with the directivity the beam
    widens (the aperture's edges weigh less)."""
    from robust_core.imaging.ultrasound import Probe

    pr = Probe()
    lam = pr.wavelength_m(7.6e6)
    n, dx = 1024, 3.7e-5
    x = (np.arange(n) - n // 2) * dx
    zf, D = pr.transmit_focus_m, pr.transmit_focus_m / pr.f_number_tx
    xi = np.linspace(-D / 2, D / 2, 4001)
    for z in (0.010, 0.020, 0.035):
        closed = pr.lateral_psf(x, z, 7.6e6)
        assert np.max(np.abs(pr.lateral_psf_grid(n, dx, z, lam, directivity=False) - closed)) < 2e-3
        xs = x[n // 2 - 40 : n // 2 + 41 : 8]
        tx = (
            np.array(
                [
                    np.trapezoid(
                        np.exp(1j * np.pi * xi**2 * (1 / z - 1 / zf) / lam - 2j * np.pi * v * xi / (lam * z)), xi
                    )
                    for v in xs
                ]
            )
            / D
        )
        D_rx = z / pr.f_number_rx * pr.rx_aperture_fraction
        quad = tx * np.sinc(D_rx * xs / (lam * z)) * np.exp(2j * np.pi * xs**2 / (lam * z))
        np.testing.assert_allclose(pr.lateral_psf(xs, z, 7.6e6), quad, atol=1e-6)
        wide = np.abs(pr.lateral_psf_grid(n, dx, z, lam))
        assert bench_fwhm(x, wide) > bench_fwhm(x, np.abs(closed))


def bench_fwhm(x, y):
    return _bench()._fwhm(x, y)


def test_specular_wall_echo_drops_out_laterally():
    """A mirror echo returns only where the beam meets the wall near normal incidence: the
    jugular's wall is brighter above and below the lumen than at its lateral sides, where the
    beam grazes it (same tissue, same depth range)."""
    ph = default_phantom()
    rec = sweep_record(ph, 0.533, 0.12, 0.12, 1, T_F_U, press_m=0.002)
    lab = label_record(rec, ph)[0]
    env = BModeSimulator(ph, ImagingSettings(noise_dB=-300.0)).envelope(rec.frame_T_B_U[0], labels=lab)
    rr, cc = np.nonzero(lab == LABELS["jugular_lumen"])
    wr, wc = np.nonzero(lab == LABELS["jugular_wall"])
    ang = np.arctan2((wr - rr.mean()) * IM.pixel_height_m, (wc - cc.mean()) * IM.pixel_width_m)
    top_bottom = np.abs(np.sin(ang)) > 0.9
    sides = np.abs(np.cos(ang)) > 0.9
    assert top_bottom.sum() > 50 and sides.sum() > 50
    assert env[wr[top_bottom], wc[top_bottom]].mean() > 1.4 * env[wr[sides], wc[sides]].mean()


def test_compiled_pixel_points_equal_numpy_bit_for_bit():
    from scipy.spatial.transform import Rotation

    from robust_core.imaging.ultrasound import _points_rc, _points_rc_numpy

    rng = np.random.default_rng(0)
    for k in range(6):
        T = make_T(Rotation.random(random_state=k).as_matrix(), rng.uniform(-1, 1, 3))
        r, c = rng.integers(0, IM.n_rows, 3000), rng.integers(0, IM.n_columns, 3000)
        push = rng.uniform(0, 3e-3, IM.n_columns) if k % 2 else None
        a, b = _points_rc(T, IM, r, c, push), _points_rc_numpy(T, IM, r, c, push)
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
