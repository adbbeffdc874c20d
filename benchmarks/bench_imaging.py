"""Speed and PSF of the imaging half, old and new side by side in one run (issues 14 and 16).

1. B-mode image formation, frames/s (issue 14: >= 50; issue 16: never below 20): the reference
   commit's simulator (``git archive BASE robust_core`` into a temporary folder, imported as its
   own package by this script run under it in a subprocess, ``--child``) vs this tree's, on the
   same neck sweep, CPU time (time.process_time: the shared machine's load counts less) and
   wall, the least of --rounds interleaved runs. The two trees' images are compared pixel by
   pixel (same seeds: equal up to float32 round-off, at most 1 grey level apart).
2. Pixels/s into the volume (issue 14: >= 50 M/s): each tree's reconstruct_volume on the same
   images (this tree's setting1 images, handed over in a file), and the two volumes compared bit
   for bit.
3. ``--pymust``: the PSF of the probe model (robust_core.imaging.ultrasound.Probe) against
   PyMUST's simulation of the same L11-5v probe (pymust.getparam('L11-5v'): simus + rf2iq +
   dasmtx; the transmit focused at the same depth by the same sub-aperture, F# 2, receive F#
   the same) at 7 depths from 10 to 35 mm, and plane-wave at 3: -6 dB lateral and axial widths
   of a point's envelope; then the speckle grain of this tree's images (intensity
   autocovariance -6 dB widths, homogeneous tissue) beside PyMUST's speckle grain on the same
   grid (from its complex PSF, :func:`speckle_grain_of_psf`) at 10, 20 and 35 mm, both
   transmits (issue 25: within 5 %), and the envelope SNR of each preset (Rayleigh 1.91;
   issue 16: +-0.08).

The images of a reference before 68ab61b differ from this tree's by design (the axial PSF is
the probe's, not a 1 px display smoothing; stratified scatterer positions; one hash per cell),
and so do dc02bb0's (issue 25: the elevation slab, the rect-aperture lateral kernel, the
demodulated axial pulse): the pixel comparison then says how much, not that they agree.

Run: PYTHONPATH=. python benchmarks/bench_imaging.py [--frames N] [--rounds R] [--base COMMIT] [--pymust]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASE = "dc02bb0"
"""main when the issue-25 imaging physics work started (the reference of the frames/s figures;
348ead1 was issue 14's)."""
SETTINGS = ("setting1", "setting2", "setting3")


def best_of(fn, n=3):
    """(best wall time, best CPU time of this process, result): on the shared machine the CPU
    time is the better estimate of an idle machine's wall time."""
    best = cpu = np.inf
    out = None
    for _ in range(n):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    return best, cpu, out


def _child(n_frames: int, images: Path, volume_out: Path, frames_out: Path) -> dict:
    """Time image formation and volume insertion with the robust_core on sys.path (this tree's
    or the reference's). ``images``: the setting1 images to insert (written here if absent);
    ``frames_out``: every setting's images, to compare the trees'."""
    from robust_core.imaging.reconstruction import reconstruct_volume
    from robust_core.imaging.ultrasound import simulate_record
    from robust_core.params import ToolParams
    from robust_core.scene.phantom import default_phantom
    from robust_core.scene.sweeps import sweep_record

    T_F_U = ToolParams().T_F_U
    ph = default_phantom()
    rec = sweep_record(ph, 0.533, 0.08, 0.16, n_frames, T_F_U, press_m=0.002)
    simulate_record(rec, "setting1", ph)  # compile the kernels (numba cache) outside the timing
    out = {"n_frames": rec.n_frames}
    for name in SETTINGS:
        wall, cpu, _ = best_of(lambda name=name: simulate_record(rec, name, ph), 2)
        out[name] = {"wall_s": wall, "cpu_s": cpu}
    np.savez_compressed(frames_out, **{name: simulate_record(rec, name, ph) for name in SETTINGS})
    if not images.exists():
        np.save(images, simulate_record(rec, "setting1", ph))
    imgs = np.load(images)
    out["n_px"] = int((~np.all(imgs == 0, axis=1)).sum()) * imgs.shape[1]
    reconstruct_volume(imgs[:2], rec.frame_T_B_F[:2], T_F_U, fill=False)  # compile
    wall, cpu, vol = best_of(lambda: reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=3e-4, fill=False), 3)
    out["volume"] = {"wall_s": wall, "cpu_s": cpu, "shape": list(vol.data.shape)}
    np.savez(volume_out, data=vol.data, count=vol.count)
    return out


def bench_speed(n_frames: int, base: str, rounds: int) -> None:
    sys.path.insert(0, str(ROOT))
    from benchmarks.bench_fmu_speed import reference_tree

    tmp = Path(tempfile.mkdtemp(prefix="bench-imaging-"))
    try:
        trees = {"new": ROOT, "old": reference_tree(base, tmp / "old", "robust_core")}
        res: dict = {}
        for _ in range(rounds):  # interleaved rounds, the least disturbed figure of each
            for k, tree in trees.items():  # new first: it writes the images both trees insert
                env = dict(os.environ, PYTHONPATH=str(tree))
                r = subprocess.run(
                    [
                        sys.executable,
                        str(Path(__file__).resolve()),
                        "--child",
                        "--frames",
                        str(n_frames),
                        "--images",
                        str(tmp / "images.npy"),
                        "--volume",
                        str(tmp / f"volume-{k}.npz"),
                        "--frames-out",
                        str(tmp / f"frames-{k}.npz"),
                    ],
                    cwd=tree,
                    env=env,
                    check=True,
                    capture_output=True,
                    text=True,
                )
                got = json.loads(r.stdout.strip().splitlines()[-1])
                prev = res.setdefault(k, got)
                for key in SETTINGS + ("volume",):
                    for t in ("wall_s", "cpu_s"):
                        prev[key][t] = min(prev[key][t], got[key][t])
        n = res["new"]["n_frames"]
        print(
            f"image formation (460 x 256 frames, {n}-frame neck sweep, best of 2 x {rounds} interleaved rounds); "
            f"reference = {base}"
        )
        print(
            f"{'':10s} {'old fps (CPU)':>14s} {'new fps (CPU)':>14s} {'old/new CPU':>12s} "
            f"{'old fps (wall)':>15s} {'new fps (wall)':>15s}"
        )
        for name in SETTINGS:
            o, w = res["old"][name], res["new"][name]
            print(
                f"{name:10s} {n / o['cpu_s']:14.1f} {n / w['cpu_s']:14.1f} {o['cpu_s'] / w['cpu_s']:12.2f} "
                f"{n / o['wall_s']:15.1f} {n / w['wall_s']:15.1f}"
            )
        print("  (issue 14 target >= 50 frames/s, issue 16 floor 20)")
        fo, fn = (np.load(tmp / f"frames-{k}.npz") for k in ("old", "new"))
        for name in SETTINGS:
            d = np.abs(fo[name].astype(int) - fn[name].astype(int))
            print(
                f"  images {name}, old vs new: {np.mean(d == 0):.5%} of pixels equal, {np.mean(d > 1):.5%} differ "
                f"by more than 1 grey level, max |difference| {d.max()}"
            )
        vo, vn = (np.load(tmp / f"volume-{k}.npz") for k in ("old", "new"))
        same = np.array_equal(vo["data"], vn["data"]) and np.array_equal(vo["count"], vn["count"])
        n_px = res["new"]["n_px"]
        o, w = res["old"]["volume"], res["new"]["volume"]
        print(
            f"volume insertion ({n_px / 1e6:.1f} M pixels, {tuple(w['shape'])} voxels at 0.3 mm, best of 3 x "
            f"{rounds}; the same images in both trees)"
        )
        print(
            f"  old {n_px / o['cpu_s'] / 1e6:6.1f} M px/s (CPU; wall {n_px / o['wall_s'] / 1e6:6.1f})   "
            f"new {n_px / w['cpu_s'] / 1e6:6.1f} M px/s (CPU; wall {n_px / w['wall_s'] / 1e6:6.1f})   "
            f"old/new CPU {o['cpu_s'] / w['cpu_s']:5.2f}   same volume bit for bit: {same}   (target >= 50)"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _fwhm(x: np.ndarray, y: np.ndarray) -> float:
    """-6 dB full width of an amplitude profile y(x) (linear interpolation at the half maximum)."""
    y = np.asarray(y, dtype=float) / np.max(y)
    i = int(np.argmax(y))
    lo = i
    while lo > 0 and y[lo] >= 0.5:
        lo -= 1
    hi = i
    while hi < len(y) - 1 and y[hi] >= 0.5:
        hi += 1
    xl = np.interp(0.5, [y[lo], y[lo + 1]], [x[lo], x[lo + 1]])
    xr = np.interp(0.5, [y[hi], y[hi - 1]], [x[hi], x[hi - 1]])
    return float(xr - xl)


def pymust_psf(
    depths_m,
    focus_m: float,
    f_number_rx: float,
    n_lateral: int = 25,
    half_m: float = 1.2e-3,
    f_number_tx: float = 2.0,
    window_m: float = 1.5e-3,
):
    """PyMUST's -6 dB lateral and axial widths (m) of a point's envelope at each depth: the
    L11-5v with a plane-wave transmit (``focus_m`` = inf) or focused at (0, focus_m) by the
    central elements within D_tx = focus_m / f_number_tx (as the probe model's transmit aperture;
    PyMUST's txdelay alone fires all 128 elements, F# 0.5 at 20 mm), receive F-number
    ``f_number_rx``; the point moved across the beam (the two-way lateral profile of the line
    x = 0, as a line-by-line scan sees it) and on the axis (axial profile), the envelope's peak
    searched over depth +- ``window_m``.

    Focused: dasmtx's transmit times come from the virtual-source model
    (``param.useVirtualSource``); its default, min over elements of (delay c + distance), is
    early beyond the focus (by ~1.5 mm of depth at 35 mm for the full aperture), which put the
    echo outside a +-1 mm window and made the beam look narrower than the receive beam alone."""
    import pymust

    p, tx = _pymust_setup(focus_m, f_number_rx, f_number_tx)
    out = []
    for z in depths_m:
        xs = np.linspace(-half_m, half_m, n_lateral)
        zz = np.linspace(z - window_m, z + window_m, int(round(2 * window_m / 25e-6)) + 1)
        amp = []
        M, shape = None, None
        for x in xs:
            RF, _ = pymust.simus(np.array([x]), np.array([z]), np.array([1.0]), tx, p)
            IQ = pymust.rf2iq(RF, p)
            if IQ.shape != shape:
                p.pop("TXdelay", None)  # simus stored it; NaN != NaN fails dasmtx's check
                M, shape = pymust.dasmtx(IQ, np.zeros_like(zz), zz, tx, p), IQ.shape
            env = np.abs(M @ IQ.flatten(order="F"))
            amp.append(env.max())
            if abs(x) < 1e-9:
                ax = env
        out.append((_fwhm(xs, np.array(amp)), _fwhm(zz, ax)))
    return out


def _pymust_setup(focus_m: float, f_number_rx: float, f_number_tx: float):
    """(param, transmit delays) of PyMUST's L11-5v as :func:`pymust_psf` sets it up."""
    import pymust

    p = pymust.getparam("L11-5v")
    p.fs = 4 * p.fc
    p.fnumber = f_number_rx
    if np.isfinite(focus_m):
        xe = (np.arange(p.Nelements) - (p.Nelements - 1) / 2) * p.pitch
        on = np.abs(xe) <= min(focus_m / f_number_tx, p.Nelements * p.pitch) / 2
        tx = np.asarray(pymust.txdelay(0.0, focus_m, p), dtype=float).reshape(1, -1)
        tx = np.where(on, tx - tx[0, on].min(), np.nan)  # NaN: the element does not fire
        p.TXapodization = on.astype(float)
        p.useVirtualSource = True
    else:
        tx = pymust.txdelay(p, 0.0)
    return p, tx


def pymust_psf2d(
    z_m: float,
    focus_m: float,
    f_number_rx: float,
    f_number_tx: float = 2.0,
    dx_m: float = 1.48e-4 / 5,
    dz_m: float = 1.52e-4 / 6,
    half_x_m: float = 1.5e-3,
    half_z_m: float = 0.6e-3,
) -> np.ndarray:
    """PyMUST's complex (IQ) point-spread function of the image line x = 0 around depth z:
    h[i, j] = the beamformed IQ at (0, z + (j - nz) dz) of a unit point at (x_i, z), x_i = i dx
    - half_x (simus + rf2iq + dasmtx, the set-up of :func:`pymust_psf`). Line-by-line
    (focused) and plane-wave images are laterally shift-invariant, so this is the image's PSF."""
    import pymust

    p, tx = _pymust_setup(focus_m, f_number_rx, f_number_tx)
    xs = np.arange(-round(half_x_m / dx_m), round(half_x_m / dx_m) + 1) * dx_m
    zz = z_m + np.arange(-round(half_z_m / dz_m), round(half_z_m / dz_m) + 1) * dz_m
    h = np.zeros((xs.size, zz.size), dtype=complex)
    M, shape = None, None
    for i, x in enumerate(xs):
        RF, _ = pymust.simus(np.array([x]), np.array([z_m]), np.array([1.0]), tx, p)
        IQ = pymust.rf2iq(RF, p)
        if IQ.shape != shape:
            p.pop("TXdelay", None)
            M, shape = pymust.dasmtx(IQ, np.zeros_like(zz), zz, tx, p), IQ.shape
        h[i] = M @ IQ.flatten(order="F")
    return h


def speckle_grain_of_psf(
    h: np.ndarray,
    step_x: int = 5,
    step_z: int = 6,
    n_lags: int = 8,
    pixel_w_m: float = 1.48e-4,
    pixel_h_m: float = 1.52e-4,
) -> tuple[float, float]:
    """-6 dB full widths (m), lateral and axial, of the intensity autocovariance of fully
    developed speckle through the complex PSF ``h`` (x by z, sampled at pixel / ``step_x`` and
    pixel / ``step_z``), read at whole-pixel lags and interpolated as :func:`image_grain` reads
    an image's: for circular Gaussian speckle (many random scatterers) the intensity
    autocovariance is |R(lag)|^2 / |R(0)|^2, R the PSF's autocorrelation (Goodman, Speckle
    Phenomena in Optics, 2007, sec. 4.4: the Siegert relation)."""

    def r2(axis, step):
        out = []
        n = h.shape[axis]
        for L in range(n_lags):
            a = np.take(h, range(0, n - L * step), axis=axis)
            b = np.take(h, range(L * step, n), axis=axis)
            out.append(abs(np.sum(a * np.conj(b))) ** 2)
        out = np.array(out)
        return out / out[0]

    lags = np.arange(n_lags)
    lat, ax = r2(0, step_x), r2(1, step_z)
    return (
        _fwhm(np.r_[-lags[:0:-1], lags] * pixel_w_m, np.r_[lat[:0:-1], lat]),
        _fwhm(np.r_[-lags[:0:-1], lags] * pixel_h_m, np.r_[ax[:0:-1], ax]),
    )


def image_grain(depths_m, frequency_MHz: float = 7.6, n_frames: int = 6, half_band_m: float = 2.5e-3, **settings):
    """-6 dB full widths (m), lateral and axial, of the speckle's intensity autocovariance in this
    tree's simulated envelope of homogeneous tissue, in a band of rows around each depth (the
    default probe, noise off; ``settings``: other ImagingSettings fields, e.g. ``probe``), read
    at whole-pixel lags and linearly interpolated (as :func:`speckle_grain_of_psf` reads
    PyMUST's): the number to set beside PyMUST's speckle grain on the same grid."""
    from robust_core.geometry.frames import make_T
    from robust_core.imaging.ultrasound import BModeSimulator, ImagingSettings
    from robust_core.scene.phantom import TissueSlab

    ph = TissueSlab()
    sim = BModeSimulator(
        ph, ImagingSettings(frequency_MHz=frequency_MHz, noise_dB=-300.0, **settings), push_tissue=False
    )
    im = sim.image
    R = np.diag([1.0, -1.0, -1.0])
    frames = [sim.envelope(make_T(R, [0.48, y, ph.top_m])) ** 2 for y in np.linspace(-0.06, -0.02, n_frames)]
    out = []
    lags = np.arange(8)
    for z in depths_m:
        r0, r1 = int((z - half_band_m) / im.pixel_height_m), int((z + half_band_m) / im.pixel_height_m)
        lat = np.zeros(len(lags))
        ax = np.zeros(len(lags))
        for intensity in frames:
            a = intensity[r0 - 8 : r1 + 8, 20:236]
            a = a / a.mean(axis=1, keepdims=True) - 1.0  # per row: the depth trend out
            v = np.mean(a[8:-8] ** 2)
            lat += [np.mean(a[8:-8, : a.shape[1] - L] * a[8:-8, L:]) / v for L in lags]
            ax += [np.mean(a[8:-8] * a[8 + L : a.shape[0] - 8 + L]) / v for L in lags]
        out.append(
            (
                _fwhm(np.r_[-lags[:0:-1], lags] * im.pixel_width_m, np.r_[lat[:0:-1], lat]),
                _fwhm(np.r_[-lags[:0:-1], lags] * im.pixel_height_m, np.r_[ax[:0:-1], ax]),
            )
        )
    return out


def envelope_snr(preset: str, ys=(-0.05, -0.03)) -> float:
    """Envelope mean / std of this tree's images of homogeneous tissue (rows 60-400, columns
    20-236, each row normalised to unit rms: the depth trend out), as tests/test_ultrasound.py's
    Rayleigh test measures it."""
    from dataclasses import replace

    from robust_core.geometry.frames import make_T
    from robust_core.imaging.ultrasound import PRESETS, BModeSimulator
    from robust_core.scene.phantom import TissueSlab

    ph = TissueSlab()
    sim = BModeSimulator(ph, replace(PRESETS[preset], noise_dB=-300.0), push_tissue=False)
    out = []
    for y in ys:
        A = sim.envelope(make_T(np.diag([1.0, -1.0, -1.0]), [0.48, y, ph.top_m]))[60:400, 20:236]
        A = A / np.sqrt(np.mean(A**2, axis=1, keepdims=True))
        out.append(A.mean() / A.std())
    return float(np.mean(out))


def bench_pymust() -> None:
    from dataclasses import replace

    from robust_core.imaging.ultrasound import Probe

    f = 7.6e6  # the L11-5v's centre frequency (getparam)
    k = 2 * np.sqrt(2 * np.log(2))
    for label, pr in (
        ("plane-wave transmit", replace(Probe(), transmit_focus_m=np.inf)),
        ("transmit focused at 20 mm, F# 2", Probe()),
    ):
        depths = (
            (0.010, 0.014, 0.017, 0.020, 0.023, 0.027, 0.035)
            if np.isfinite(pr.transmit_focus_m)
            else (0.010, 0.020, 0.035)
        )
        t = time.perf_counter()
        pm = pymust_psf(depths, pr.transmit_focus_m, pr.f_number_rx, f_number_tx=pr.f_number_tx)
        print(
            f"PSF -6 dB widths, L11-5v at 7.6 MHz, {label}, receive F# {pr.f_number_rx} "
            f"(PyMUST simus + rf2iq + dasmtx, {time.perf_counter() - t:.1f} s; beside it the probe's "
            "Gaussian estimates Probe.sigma_lateral_m / sigma_axial_m, which the images no longer use: "
            "their kernels are the beams' own, compared by grain below)"
        )
        for z, (lat, ax) in zip(depths, pm):
            ml = k * float(pr.sigma_lateral_m(z, f))
            ma = k * pr.sigma_axial_m(f)
            print(
                f"  depth {z * 1e3:4.0f} mm: lateral Gaussian estimate {ml * 1e3:.3f} mm  PyMUST {lat * 1e3:.3f} mm  "
                f"({ml / lat - 1:+.0%});  axial {ma * 1e3:.3f} mm  PyMUST {ax * 1e3:.3f} mm  ({ma / ax - 1:+.0%})"
            )
        grain_depths = (0.010, 0.020, 0.035)
        print(
            "  speckle grain (intensity autocovariance -6 dB width, homogeneous tissue, 7.6 MHz, read at "
            "whole-pixel lags of 0.148 x 0.152 mm): this tree's images (seed 0) vs PyMUST's speckle "
            "(|R|^2 of its complex PSF, Siegert):"
        )
        for z, (gl, ga) in zip(grain_depths, image_grain(grain_depths, probe=pr)):
            lat, ax = speckle_grain_of_psf(
                pymust_psf2d(z, pr.transmit_focus_m, pr.f_number_rx, f_number_tx=pr.f_number_tx)
            )
            print(
                f"  depth {z * 1e3:4.0f} mm: lateral {gl * 1e3:.3f} mm vs {lat * 1e3:.3f} mm ({gl / lat - 1:+.1%});  "
                f"axial {ga * 1e3:.3f} mm vs {ax * 1e3:.3f} mm ({ga / ax - 1:+.1%})   (issue 25: within 5 %)"
            )
    print(
        "envelope SNR (mean/std, homogeneous tissue, per row normalised; Rayleigh 1.913, issue 16: +-0.08): "
        + ", ".join(f"{name} {envelope_snr(name):.3f}" for name in SETTINGS)
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--rounds", type=int, default=2, help="interleaved old/new rounds (least time wins)")
    ap.add_argument("--base", default=BASE, help=f"reference commit (default {BASE})")
    ap.add_argument("--pymust", action="store_true", help="also compare the PSF with PyMUST's")
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--images", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--volume", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--frames-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_child(args.frames, args.images, args.volume, args.frames_out)))
        return
    if not args.no_speed:
        bench_speed(args.frames, args.base, args.rounds)
    if args.pymust:
        bench_pymust()


if __name__ == "__main__":
    main()
