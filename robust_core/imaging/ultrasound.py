"""B-mode image formation in the probe's image plane from the phantom's anatomy (Section II.D).

Image geometry (params.ImageParams, eq. 2): column c at x_U = c w - v/2, row r at depth
z_U = r h, 256 columns x 460 rows over 38 x 70 mm; images are (n_rows, n_columns) uint8.

The model, per frame (a baseband / IQ model of a linear array, one A-line per column):

1. Labels: every pixel is mapped to B by eq. (2) and labelled by the phantom (LABELS), the body
   displaced by the record's vertical offset, the soft tissue under the face pushed along the
   beam by the face's penetration (:meth:`BModeSimulator.tissue_push`), the jugular collapsed by
   the frame's contact pressure (:func:`frame_phantoms`). :func:`label_image` evaluates the
   phantom coarse-to-fine (equal to ``phantom.labels`` on the full grid).
2. Scatterers fixed to the body at sub-pixel precision: one scatterer per body-fixed cubic cell
   (``scatterer_cell_m``) at its own hashed position inside the cell (stratified over the
   cell's quarters along each column of cells, _kernels.splat_scatterers), with a circular complex
   Gaussian amplitude (the sum of the cell's many sub-resolution scatterers), in the elevation
   slab around the image plane. The same tissue point gives the same scatterer in every frame,
   so speckle moves with the body, and decorrelates with probe shift as the PSF says.
3. Echo = scatterer x echogenicity(label) x elevation profile (:class:`Probe`), plus specular
   reflection at boundaries along the beam: the plane-wave (Fresnel) amplitude reflection
   coefficient of the impedances and sound speeds of consecutive rows at the boundary's angle
   of incidence (from the label map's gradient), times ``specular_gain`` x the fraction of the
   mirror echo the receive aperture catches, exp(-(2 theta / alpha)^2), alpha = the aperture's
   half-angle atan(1/(2 F#_rx)): walls along the beam drop out laterally.
4. Transmission loss: two-way intensity transmission prod(1 - R(theta)) over all boundaries
   above a pixel (total under air and beyond the critical angle: acoustic shadows under bone and
   edge shadows beside round vessels), and attenuation 10^(-2 sum(alpha(label) f dz)/20).
5. Electronic noise, time-gain compensation 10^(2 tgc f z / 20) with the user's TGC slope
   (less than the layers' real loss: a residual fall-off with depth remains).
6. PSF (:class:`Probe`): axial Gaussian envelope from the fractional bandwidth, lateral two-way
   Gaussian from the transmit focus and aperture and the dynamically focused receive aperture,
   varying with depth, applied per scatterer at its sub-pixel position (split linearly onto a
   grid oversampled 2x laterally and axially, then the Gaussians: the axial one no narrower
   than the display's anti-aliasing ``display_sigma_px``); envelope |.|.
7. Log compression around mid grey: grey = 128 + 255 (20 log10 env + gain - ref) / DR, so gain
   shifts brightness and DR sets contrast (the tissue echo, ref, stays mid grey at zero gain);
   columns where the face does not touch the skin are 0 (Fig. 5a).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from ..errors import UserError
from ..params import ImageParams
from ..scene.phantom import LABELS

__all__ = [
    "ImagingSettings", "Probe", "PRESETS", "TISSUE", "get_settings", "BModeSimulator", "label_image",
    "pixel_points_B", "simulate_record", "label_record", "SPEED_OF_SOUND_M_PER_S", "frame_phantoms",
    "rayleigh_envelope_correlation", "pulse_echo",
]

SPEED_OF_SOUND_M_PER_S = 1540.0
"""Nominal speed of sound the scanner assumes (m/s); sets the wavelength of the PSF."""


@dataclass(frozen=True)
class Tissue:
    echogenicity: float
    """Amplitude of diffuse scattering relative to soft tissue (1)."""
    impedance_MRayl: float
    """Acoustic impedance Z (MRayl) for specular reflection and transmission."""
    attenuation_dB_per_cm_MHz: float
    speed_m_per_s: float = 1540.0
    """Speed of sound (m/s): Snell's law at oblique boundaries (critical angle)."""


# Impedance, attenuation and speed of sound: typical literature values (Szabo, Diagnostic
# Ultrasound Imaging, 2nd ed. 2014, App. B; Duck, Physical Properties of Tissue, 1990; Culjat et
# al., UMB 36 (2010) for the phantom materials). Echogenicities (relative amplitudes, 1 = deep
# soft tissue) follow the appearance described in clinical ultrasound anatomy: skin bright;
# subcutaneous fat hypoechoic (0.55, ~ -5 dB); muscle hypoechoic with bright septa (0.7); the
# thyroid homogeneous and hyperechoic to muscle (1.4); vessel walls bright; blood ~ -35 dB at
# these frequencies (red-cell scattering), raised to -30 dB by reverberation and side-lobe clutter
# in the lumen (a stated assumption); gelatin with added scatterers a little darker than tissue.
TISSUE: dict[int, Tissue] = {
    LABELS["air"]: Tissue(0.0, 0.0004, 0.0, 343.0),
    LABELS["tissue"]: Tissue(1.0, 1.63, 0.54, 1540.0),
    LABELS["skin"]: Tissue(1.8, 1.99, 0.60, 1615.0),
    LABELS["fat"]: Tissue(0.55, 1.38, 0.60, 1450.0),
    LABELS["muscle"]: Tissue(0.7, 1.70, 1.09, 1580.0),
    LABELS["thyroid"]: Tissue(1.4, 1.65, 0.80, 1560.0),
    LABELS["jugular_wall"]: Tissue(1.8, 1.75, 0.80, 1600.0),
    LABELS["jugular_lumen"]: Tissue(0.032, 1.66, 0.18, 1584.0),
    LABELS["carotid_wall"]: Tissue(1.8, 1.75, 0.80, 1600.0),
    LABELS["carotid_lumen"]: Tissue(0.032, 1.66, 0.18, 1584.0),
    LABELS["bone"]: Tissue(2.0, 7.80, 20.0, 3500.0),
    LABELS["gelatin"]: Tissue(0.7, 1.55, 0.30, 1520.0),
    LABELS["shaft"]: Tissue(0.01, 1.48, 0.002, 1480.0),
}


@lru_cache(maxsize=64)
def pulse_echo(frequency_Hz: float, fractional_bandwidth: float, cycles: float) -> tuple[float, float]:
    """(peak frequency f_pe in Hz, -6 dB envelope full width in s) of the pulse-echo waveform:
    a ``cycles``-cycle windowed sine at ``frequency_Hz`` times the transducer's two-way response,
    a generalized normal window of -6 dB fractional bandwidth B (the pulse model of MUST/PyMUST,
    Garcia, Comput. Methods Programs Biomed. 2022, getpulse). The short excitation pulls the
    echo's centre below the set frequency (f_pe = 0.87 f for 1 cycle and B = 0.77)."""
    wc = 2 * np.pi * frequency_Hz
    T = cycles / frequency_Hz
    f = np.linspace(0.0, 4.0 * frequency_Hz, 8192)
    w = 2 * np.pi * f
    sinc = lambda x: np.sinc(x / np.pi)
    excitation = np.abs(sinc(T * (w - wc) / 2) - sinc(T * (w + wc) / 2))
    wB = fractional_bandwidth * wc
    pw = np.log(126) / np.log(2 * wc / wB)
    probe = np.exp(-np.power(np.abs(w - wc) / (wB / 2 / np.power(np.log(2), 1 / pw)), pw))
    S = excitation * probe
    f_pe = float(f[np.argmax(S)])
    # analytic signal of the pulse: one-sided spectrum -> complex envelope
    n = 1 << 16
    dt = 1.0 / (32.0 * frequency_Hz)
    spec = np.interp(np.fft.fftfreq(n, dt), f, S, right=0.0)
    env = np.abs(np.fft.fftshift(np.fft.ifft(spec)))
    env /= env.max()
    above = np.nonzero(env >= 0.5)[0]
    i0, i1 = above[0], above[-1]
    # the half-maximum crossings, linearly interpolated between samples
    left = i0 - (env[i0] - 0.5) / (env[i0] - env[i0 - 1])
    right = i1 + (env[i1] - 0.5) / (env[i1] - env[i1 + 1])
    width = (right - left) * dt
    return f_pe, float(width)


@dataclass(frozen=True)
class Probe:
    """A linear array and its focusing. Defaults: the Verasonics L11-5v as PyMUST's
    ``getparam('L11-5v')`` describes it (128 elements, 0.3 mm pitch: a 38.4 mm aperture, the
    paper's 38 mm image width; 77 % pulse-echo bandwidth; 5 mm elevation height focused at
    18 mm); the transmit focus and the F-numbers are scanner settings (typical values)."""

    n_elements: int = 128
    pitch_m: float = 3.0e-4
    fractional_bandwidth: float = 0.77
    """-6 dB fractional bandwidth B of the transducer's two-way response (:func:`pulse_echo`)."""
    transmit_cycles: float = 1.0
    """Cycles of the transmit excitation (a windowed sine; 1 = a short B-mode pulse, PyMUST's
    default TXnow)."""
    element_height_m: float = 5.0e-3
    """Elevation aperture H (m)."""
    elevation_focus_m: float = 0.018
    """Depth of the acoustic lens' elevation focus (m)."""
    transmit_focus_m: float = 0.020
    """Transmit focal depth z_f (m), a user setting; near the jugular/carotid depth. ``inf``: an
    unfocused (plane-wave) transmit, the lateral PSF is then the receive beam's alone."""
    f_number_tx: float = 2.0
    """Transmit F-number: transmit aperture D_tx = z_f / F#_tx (capped at the array)."""
    f_number_rx: float = 1.75
    """Receive F-number of dynamic receive focusing: D_rx = z / F#_rx (capped at the array)."""

    @property
    def aperture_m(self) -> float:
        return self.n_elements * self.pitch_m

    def validate(self) -> "Probe":
        if not (self.transmit_focus_m > 0):
            raise UserError(f"probe setting transmit_focus_m must be > 0 (inf: unfocused), got {self.transmit_focus_m!r}")
        for name in ("pitch_m", "fractional_bandwidth", "element_height_m", "elevation_focus_m",
                     "f_number_tx", "f_number_rx", "transmit_cycles"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise UserError(f"probe setting {name} must be > 0, got {v!r}")
        if self.n_elements < 1:
            raise UserError(f"probe setting n_elements must be >= 1, got {self.n_elements!r}")
        return self

    # PSF widths (standard deviations of Gaussian amplitude profiles, m), eq. numbers refer to
    # Szabo 2014 ch. 6-7: a focused rectangular aperture's one-way -6 dB beam width is
    # 1.206 lambda z / D at its focus; out of focus the geometric cone D |z - z_f| / z_f adds in
    # quadrature (its rms width /sqrt(12)); two-way = product of the transmit and receive beams.
    _K6 = 1.206 / (2.0 * np.sqrt(2.0 * np.log(2.0)))   # -6 dB full width -> sigma of amplitude

    def sigma_axial_m(self, frequency_Hz: float) -> float:
        """Axial sigma (m) of the pulse-echo envelope (:func:`pulse_echo`; FWHM / 2.355)."""
        _, width_s = pulse_echo(float(frequency_Hz), self.fractional_bandwidth, self.transmit_cycles)
        return SPEED_OF_SOUND_M_PER_S * width_s / 2.0 / (2.0 * np.sqrt(2.0 * np.log(2.0)))

    def wavelength_m(self, frequency_Hz: float) -> float:
        """Wavelength at the echo's peak frequency (the beams' diffraction widths use it)."""
        f_pe, _ = pulse_echo(float(frequency_Hz), self.fractional_bandwidth, self.transmit_cycles)
        return SPEED_OF_SOUND_M_PER_S / f_pe

    def _one_way(self, z, lam, D, z_f):
        diff = self._K6 * lam * np.maximum(z, 1e-4) / D
        if not np.isfinite(z_f):
            return np.full_like(np.asarray(z, dtype=float), np.inf)
        geo = D * np.abs(z - z_f) / z_f / np.sqrt(12.0)
        return np.sqrt(diff ** 2 + geo ** 2)

    def sigma_lateral_m(self, z_m, frequency_Hz: float) -> np.ndarray:
        """Two-way lateral sigma at depth z (m): fixed transmit focus x dynamic receive."""
        z = np.asarray(z_m, dtype=float)
        lam = self.wavelength_m(frequency_Hz)
        D_rx = np.minimum(np.maximum(z, 1e-4) / self.f_number_rx, self.aperture_m)
        s_rx = self._K6 * lam * np.maximum(z, 1e-4) / D_rx      # always in focus
        if not np.isfinite(self.transmit_focus_m):
            return s_rx
        D_tx = min(self.transmit_focus_m / self.f_number_tx, self.aperture_m)
        s_tx = self._one_way(z, lam, D_tx, self.transmit_focus_m)
        return 1.0 / np.sqrt(1.0 / s_tx ** 2 + 1.0 / s_rx ** 2)

    def sigma_elevation_m(self, z_m, frequency_Hz: float) -> np.ndarray:
        """Two-way elevation sigma at depth z (m): the lens focus, transmit = receive."""
        z = np.asarray(z_m, dtype=float)
        lam = self.wavelength_m(frequency_Hz)
        return self._one_way(z, lam, self.element_height_m, self.elevation_focus_m) / np.sqrt(2.0)


@dataclass(frozen=True)
class ImagingSettings:
    """Scanner settings of one acquisition (Fig. 10 varies frequency, DR and gain)."""

    frequency_MHz: float = 10.0
    """Centre frequency f of the transmit pulse (the L14-5 linear probe of the paper: 5-14 MHz)."""
    dynamic_range_dB: float = 60.0
    """DR: echo levels ref - DR/2 .. ref + DR/2 (after gain) span grey 0..255: the contrast."""
    gain_dB: float = 0.0
    """Ku, the overall gain added before log compression: the brightness."""
    ref_dB: float = 0.0
    """Echo level (dB re. the rms echo of unit-echogenicity tissue without loss) shown mid grey at
    zero gain."""
    tgc_dB_per_cm_MHz: float = 0.5
    """The TGC slope the user sets (two-way compensation 2 tgc f z), a little less than the
    layers' mean loss (skin, fat, muscle 0.6-1.1 dB/cm/MHz, deep tissue 0.54): a residual
    fall-off with depth remains, as on a scanner with its TGC sliders in the middle."""
    noise_dB: float = -85.0
    """Electronic noise level at the receiver (dB re. unit tissue scattering)."""
    specular_gain: float = 8.0
    """Specular echo amplitude per unit reflection coefficient, re. the rms diffuse echo of unit
    tissue (assumed; a mirror-like boundary returns a coherent echo that a diffuse cell of the
    same size does not): the walls (r ~ 0.03) add ~0.25, a fat/muscle boundary (r ~ 0.1) ~0.8,
    at normal incidence; at grazing incidence it drops out (tested)."""
    scatterer_cell_m: float = 2.2e-4
    """Pitch of the body-fixed scatterer cells (m): one scatterer (a complex Gaussian amplitude)
    per cell, ~1.7 per pixel in the image plane's slab. Chosen by measurement: envelope SNR
    1.86-1.90 at the presets (Rayleigh: 1.91) with the 0.6 px axial sigma and the stratified
    positions (1.81 at 13 MHz unstratified); 0.20 mm costs ~1.3x the splat's time."""
    slab_half_m: float = 4.0e-4
    """Half-thickness of the elevation slab whose scatterers are summed (m; the cost bound:
    beyond it the elevation profile is cut). It holds 94 % of the profile's energy at the lens
    focus (sigma_e 0.2-0.3 mm); +-3 sigma_e everywhere would be +-4 mm on average over the 70 mm
    depth (the unfocused far field), ~10x the scatterers and the splat's time (measured here),
    for an effect only on out-of-plane decorrelation (the echogenicity is the image plane's)."""
    display_sigma_px: float = 0.6
    """Least axial sigma (px) of the image: the pulse's axial envelope (sigma 40-74 um at 13-7
    MHz, 0.26-0.49 rows of 152 um) is sampled by the rows as the Gaussian max(sigma_z, this)
    (the display's anti-aliasing: below ~0.5 px a scatterer between rows is seen by none).
    0.6 px chosen by measurement (benchmarks/bench_imaging.py --pymust; tests): the images'
    axial speckle grain (intensity autocovariance -6 dB width, homogeneous tissue, 7.6 MHz)
    is 0.20 mm at 10, 20 and 35 mm, +4 to +11 % of PyMUST's L11-5v PSF (0.18-0.20 mm), with
    envelope SNR 1.86-1.90 at the presets; 0.5 px: -2 to -11 %, SNR 1.84 at 13 MHz; the former
    1 px (a two-row linear split): 0.36 mm, twice PyMUST's."""
    probe: Probe = field(default_factory=Probe)
    seed: int = 0
    """Seed of the scatterer hash (a different phantom realisation) and the noise."""

    def validate(self) -> "ImagingSettings":
        for name in ("frequency_MHz", "dynamic_range_dB", "scatterer_cell_m", "slab_half_m",
                     "display_sigma_px"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise UserError(f"imaging setting {name} must be > 0, got {v!r}")
        for name in ("gain_dB", "ref_dB", "tgc_dB_per_cm_MHz", "noise_dB", "specular_gain"):
            if not np.isfinite(getattr(self, name)):
                raise UserError(f"imaging setting {name} must be finite")
        self.probe.validate()
        return self


PRESETS: dict[str, ImagingSettings] = {
    # 1: mid-band reference (10 MHz, 60 dB DR, 0 dB gain): tissue mid grey, moderate contrast (1a)
    "setting1": ImagingSettings(frequency_MHz=10.0, dynamic_range_dB=60.0, gain_dB=0.0),
    # 2: low frequency, narrow DR, +6 dB gain: coarser speckle, harder contrast, brighter (2a)
    "setting2": ImagingSettings(frequency_MHz=7.0, dynamic_range_dB=45.0, gain_dB=6.0),
    # 3: high frequency, wide DR, -6 dB gain: finer speckle, softer contrast, darker, and more
    # residual loss with depth at 13 MHz (3a)
    "setting3": ImagingSettings(frequency_MHz=13.0, dynamic_range_dB=75.0, gain_dB=-6.0),
}
"""The three scanner settings of Fig. 10 (the paper does not list its values; these span the
L14-5 probe's band and typical DR/gain ranges; the descriptions are what the model produces,
tested: brightness ordered as the gains, speckle grain ordered as the wavelengths)."""


def get_settings(name_or_settings) -> ImagingSettings:
    """A preset by name, or an ImagingSettings passed through (validated)."""
    if isinstance(name_or_settings, ImagingSettings):
        return name_or_settings.validate()
    try:
        return PRESETS[str(name_or_settings)]
    except KeyError:
        raise UserError(f"imaging setting {name_or_settings!r}: expected one of {', '.join(PRESETS)}") from None


def rayleigh_envelope_correlation(rho_complex) -> np.ndarray:
    """Correlation coefficient of the envelopes |a|, |b| of two circular complex Gaussians with
    complex correlation rho (Goodman, Speckle Phenomena in Optics, 2007, eq. 3-93 / Middleton):
    [E(k) - (1 - k^2) K(k) / 2 - pi/4] / (1 - pi/4), k = |rho| (E, K complete elliptic integrals
    of parameter k^2); ~ |rho|^2 to within 0.02."""
    from scipy.special import ellipe, ellipk
    k2 = np.clip(np.abs(np.asarray(rho_complex, dtype=float)) ** 2, 0.0, 1.0 - 1e-15)
    return (ellipe(k2) - (1 - k2) * ellipk(k2) / 2 - np.pi / 4) / (1 - np.pi / 4)


def pixel_points_B(T_B_U: np.ndarray, image: ImageParams = ImageParams(),
                   rows: np.ndarray | None = None, cols: np.ndarray | None = None,
                   push_m: np.ndarray | None = None) -> np.ndarray:
    """(n_rows, n_cols, 3) positions in B of the pixels (eq. 2 with T_B_U = T_B_F T_F_U).

    ``push_m`` (n_columns,): tissue displacement along z_U per image column (see
    :meth:`BModeSimulator.tissue_push`); the points returned are then where the tissue now
    seen at each pixel was before the probe pushed it, p - push z_U.
    """
    if rows is None:
        rows = np.arange(image.n_rows)
    if cols is None:
        cols = np.arange(image.n_columns)
    x_U = np.asarray(cols, dtype=float) * image.pixel_width_m - image.width_m / 2
    z_U = np.asarray(rows, dtype=float) * image.pixel_height_m
    if push_m is not None:
        z_U = z_U[:, None] - np.asarray(push_m, dtype=float)[np.asarray(cols, dtype=np.int64)][None, :]
        R = T_B_U[:3, :3]
        return T_B_U[:3, 3] + z_U[:, :, None] * R[:, 2] + x_U[None, :, None] * R[:, 0]
    R = T_B_U[:3, :3]
    return (T_B_U[:3, 3] + z_U[:, None, None] * R[:, 2] + x_U[None, :, None] * R[:, 0])


def _points_rc(T_B_U: np.ndarray, image: ImageParams, r: np.ndarray, c: np.ndarray,
               push_m: np.ndarray | None) -> np.ndarray:
    """(M, 3) B positions of the pixels (r[i], c[i]) (as pixel_points_B, for a subset); compiled
    (_kernels.pixel_points_rc, bit for bit :func:`_points_rc_numpy`'s)."""
    from ._kernels import pixel_points_rc
    T = np.asarray(T_B_U, dtype=float)
    out = np.empty((r.size, 3))
    has_push = push_m is not None
    push = np.ascontiguousarray(push_m, dtype=float) if has_push else np.zeros(1)
    pixel_points_rc(np.ascontiguousarray(T[:3, 3]), np.ascontiguousarray(T[:3, :3]), float(image.pixel_width_m),
                    float(image.pixel_height_m), float(image.width_m), np.ascontiguousarray(r, dtype=np.int64),
                    np.ascontiguousarray(c, dtype=np.int64), push, has_push, out)
    return out


def _points_rc_numpy(T_B_U: np.ndarray, image: ImageParams, r: np.ndarray, c: np.ndarray,
                     push_m: np.ndarray | None) -> np.ndarray:
    """:func:`_points_rc` in numpy (the reference its test compares with)."""
    x_U = c * image.pixel_width_m - image.width_m / 2
    z_U = r * image.pixel_height_m
    if push_m is not None:
        z_U = z_U - np.asarray(push_m, dtype=float)[c]
    R = T_B_U[:3, :3]
    return T_B_U[:3, 3] + z_U[:, None] * R[:, 2] + x_U[:, None] * R[:, 0]


def label_image(phantom, T_B_U: np.ndarray, body_offset_z_m: float = 0.0,
                image: ImageParams = ImageParams(), columns: np.ndarray | None = None,
                cell: int = 4, push_m: np.ndarray | None = None) -> np.ndarray:
    """(n_rows, n_columns) uint8 phantom labels of the image pixels, equal to
    ``phantom.labels(pixel_points_B(T_B_U, push_m=push_m), offset)`` but computed coarse-to-fine.

    The phantom is evaluated on every ``cell``-th row and column; a pixel takes its coarse cell's
    label when the cell's four corners agree and no neighbouring cell has a label change,
    otherwise it is evaluated exactly. With 4 x 4 cells (0.6 x 0.6 mm) every structure of the
    phantoms (>= 1 mm: vessel walls, skin and fat layers, shafts, bones) reaches a coarse sample,
    and the one-cell dilation catches boundaries bulging into a cell between its corners.
    ``columns`` (bool, n_columns) restricts the work to those columns (others are labelled air).
    """
    nr, nc = image.n_rows, image.n_columns
    rows_c = np.unique(np.r_[np.arange(0, nr, cell), nr - 1])
    cols_c = np.unique(np.r_[np.arange(0, nc, cell), nc - 1])
    out = np.zeros((nr, nc), dtype=np.uint8)
    if columns is not None:
        columns = np.asarray(columns, dtype=bool)
        if not columns.any():
            return out
        # coarse columns only over the wanted span (plus a cell each side)
        span = np.nonzero(columns)[0]
        keep = (cols_c >= span[0] - cell) & (cols_c <= span[-1] + cell)
        keep[np.searchsorted(cols_c, span[0], side="right") - 1] = True
        cols_c = cols_c[keep]
    Lc = phantom.labels(pixel_points_B(T_B_U, image, rows_c, cols_c, push_m), body_offset_z_m)
    mixed = (Lc[:-1, :-1] != Lc[1:, :-1]) | (Lc[:-1, :-1] != Lc[:-1, 1:]) | (Lc[:-1, :-1] != Lc[1:, 1:])
    mixed = cv2.dilate(mixed.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    ci = np.minimum(np.arange(nr) // cell, len(rows_c) - 2)
    col_cell = np.clip(np.searchsorted(cols_c, np.arange(nc), side="right") - 1, 0, len(cols_c) - 2)
    out[:] = Lc[ci][:, col_cell]
    exact = mixed[ci][:, col_cell]
    if columns is not None:
        exact &= columns[None, :]
    r, c = _nonzero2(exact)
    if r.size:
        out[r, c] = phantom.labels(_points_rc(T_B_U, image, r, c, push_m), body_offset_z_m)
    if columns is not None:
        out[:, ~columns] = 0
    return out


def _nonzero2(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.nonzero of a 2D mask, the same (row, column) arrays in the same order, via the flat
    indices (np.nonzero's 2D path took 0.28 ms for a 460 x 256 frame, this 0.02 ms)."""
    rows, cols = np.divmod(np.flatnonzero(mask), mask.shape[1])
    return rows, cols


_LUT_SIZE = 256


def _lut(attr: str) -> np.ndarray:
    lut = np.zeros(_LUT_SIZE, dtype=np.float32)
    for lab, t in TISSUE.items():
        lut[lab] = getattr(t, attr)
    return lut


_ECHO_LUT = _lut("echogenicity")
_Z_LUT = _lut("impedance_MRayl")
_ALPHA_LUT = _lut("attenuation_dB_per_cm_MHz")
_C_LUT = _lut("speed_m_per_s")


_ELEV_TABLE = np.exp(-0.5 * (np.arange(8 * 64 + 2) / 64.0) ** 2)
"""exp(-u^2 / 2) at u = i / 64 (the elevation profile, linearly interpolated)."""


def _gauss_taps(sigma_px: float, half: int, frac: float) -> np.ndarray:
    x = np.arange(-half, half + 1, dtype=float) - frac
    return np.exp(-0.5 * (x / sigma_px) ** 2)


def _frame_noise(shape, frame_index: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic white complex noise (unit variance per component) of one frame: a cyclic
    shift of one seeded bank by a frame-dependent offset (a different noise draw per frame),
    np.roll(bank, shift) taken as a view into the bank stored twice over (no copy)."""
    key = (shape, seed)
    bank = _NOISE_BANKS.get(key)
    n = int(np.prod(shape))
    if bank is None:
        bank = np.random.default_rng(seed + 1).standard_normal((2, n), dtype=np.float32)
        bank = np.concatenate([bank, bank], axis=1)
        _NOISE_BANKS[key] = bank
    shift = (frame_index * 104729) % n
    return bank[0, n - shift:2 * n - shift].reshape(shape), bank[1, n - shift:2 * n - shift].reshape(shape)


_NOISE_BANKS: dict = {}


class BModeSimulator:
    """Forms B-mode frames of one phantom with one set of scanner settings.

    What does not change between frames (PSF tables by depth, elevation profile, TGC curve,
    axial kernel) is computed once here; per frame: labels, loss map, the scatterer splat
    (compiled, robust_core.imaging._kernels), specular echoes, the axial filter, compression.
    """

    def __init__(self, phantom, settings: ImagingSettings | str = "setting1",
                 image: ImageParams = ImageParams(), push_tissue: bool | None = None) -> None:
        from ..scene.phantom import GelatinPhantom
        self.phantom = phantom
        self.push_tissue = (not isinstance(phantom, GelatinPhantom)) if push_tissue is None else bool(push_tissue)
        """Displace the soft tissue under the face by the penetration (default: yes for the
        anthropomorphic phantom; no for the firm gelatin block with its rigid shafts)."""
        self.settings = get_settings(settings)
        self.image = image
        s, im, pr = self.settings, image, self.settings.probe
        f_Hz = s.frequency_MHz * 1e6
        self.depth_m = (np.arange(im.n_rows) * im.pixel_height_m).astype(np.float64)
        z_psf = np.maximum(self.depth_m, 0.5e-3)
        self.sigma_lat_m = pr.sigma_lateral_m(z_psf, f_Hz)
        self.sigma_ax_m = pr.sigma_axial_m(f_Hz)
        self.sigma_elev_m = pr.sigma_elevation_m(z_psf, f_Hz)
        # lateral PSF per row on the 2x oversampled (half-pixel) grid the scatterers are splatted
        # onto bilinearly: the splat's mean variance (1/6 half-px^2) is taken off the kernel's
        sig_half = 2.0 * np.maximum(self.sigma_lat_m / im.pixel_width_m, 0.35)
        sig_k = np.sqrt(np.maximum(sig_half ** 2 - 1.0 / 6.0, 0.1))
        half = int(np.ceil(3.0 * sig_k.max()))
        t = np.arange(-half, half + 1, dtype=float)
        k = np.exp(-0.5 * (t[None, :] / sig_k[:, None]) ** 2)
        # unit mean energy at the pixel centres of a source at a uniform random half-px position
        f = np.arange(32) / 16.0                                  # [0, 2) half-px: both parities
        j0 = np.floor(f).astype(int)
        fc = f - j0
        c = np.arange(-(half + 2), half + 3)
        d0 = 2 * c[None, :] - j0[:, None]                         # kernel offsets (32, n_c)
        def kval(d):
            inside = np.abs(d) <= half
            return np.where(inside[None], k[:, np.clip(d + half, 0, 2 * half)], 0.0)
        resp = (1 - fc)[None, :, None] * kval(d0) + fc[None, :, None] * kval(d0 - 1)
        k /= np.sqrt(np.mean(np.sum(resp ** 2, axis=2), axis=1))[:, None]
        self._k_lat = k
        self._row_half = np.minimum(np.ceil(3.0 * sig_k).astype(np.int64), half)
        self._pad = half + 2
        # axial: the PSF's Gaussian, sigma max(sigma_z, the display's anti-aliasing), on the
        # axially 2x oversampled (half-row) grid the scatterers are split onto linearly (as the
        # lateral): the split's mean variance (1/6 half-row^2) is taken off the kernel's, and
        # the kernel normalised to unit mean energy at the rows (even half-rows) of a source at
        # a uniform random half-row position (a 2-row split at 1 px varied a scatterer's
        # energy 2x with its sub-row position; at half-rows +-5 %)
        self._ax_sigma_px = float(max(self.sigma_ax_m / im.pixel_height_m, s.display_sigma_px))
        sa = np.sqrt(max((2.0 * self._ax_sigma_px) ** 2 - 1.0 / 6.0, 0.1))
        ha = int(np.ceil(3.0 * sa))
        ka = np.exp(-0.5 * (np.arange(-ha, ha + 1) / sa) ** 2)
        fa = np.arange(32) / 16.0                                 # [0, 2) half-rows
        ja = np.floor(fa).astype(int)
        ca = np.arange(-(ha + 2), ha + 3)
        da = 2 * ca[None, :] - ja[:, None]

        def kaval(d):
            return np.where(np.abs(d) <= ha, ka[np.clip(d + ha, 0, 2 * ha)], 0.0)
        resp_a = (1 - (fa - ja))[:, None] * kaval(da) + (fa - ja)[:, None] * kaval(da - 1)
        self._k_ax = (ka / np.sqrt(np.mean(np.sum(resp_a ** 2, axis=1)))).astype(np.float32)
        self._ax_pad = ha + 2
        # a specular echo is one source at its boundary's row: scaled so that its peak there is
        # its amplitude (re. the rms diffuse echo, ImagingSettings.specular_gain)
        self._k_ax_peak_inv = float(1.0 / self._k_ax[ha])
        # elevation: weight exp(-y^2 / 2 s^2) over |y| <= slab; E|sum|^2 = density * int w^2 dy
        from scipy.special import erf
        sl = s.slab_half_m
        cell = s.scatterer_cell_m
        dens = 1.0 / cell ** 3 * (im.pixel_width_m * im.pixel_height_m)   # scatterers / (px area * m)
        w2 = self.sigma_elev_m * np.sqrt(np.pi) * erf(sl / self.sigma_elev_m)
        self._elev_norm = np.sqrt(dens * w2)
        dz_cm = im.pixel_height_m * 100.0
        self._att_per_alpha = np.float32(2.0 * s.frequency_MHz * dz_cm / 20.0 * np.log(10.0))
        self.tgc = (10.0 ** (2.0 * s.tgc_dB_per_cm_MHz * s.frequency_MHz * self.depth_m * 100.0 / 20.0)
                    ).astype(np.float32)[:, None]
        self.noise_amp = np.float32(10.0 ** (s.noise_dB / 20.0) / np.sqrt(2.0))
        self._noise_scale = np.ascontiguousarray((self.noise_amp * self.tgc)[:, 0])   # per row, TGC'd
        self._two_k = 2.0 * 2.0 * np.pi / pr.wavelength_m(f_Hz)
        # the scatterers' complex amplitudes: circular Gaussian, per seed, scaled to a mean |a|^2
        # of exactly 1; (4096, 2) float32, re and im of an entry side by side. 4096 entries (32 KB,
        # in the L1/L2 cache: the splat ~8 % faster than 65536's 512 KB, measured) drawn by a
        # cell's hash: two cells share an amplitude with probability 1/4096, independently of
        # where they are, so no spatial correlation arises
        a = np.random.default_rng([s.seed, 0x5CA7]).standard_normal((4096, 2))
        self._amp = np.ascontiguousarray(a / np.sqrt(np.mean(np.sum(a * a, axis=1))), dtype=np.float32)
        # receive aperture half-angle: the mirror echo from a boundary tilted by theta returns at
        # 2 theta off the beam axis and is caught while 2 theta is within it
        self._aperture_half_angle = np.arctan(1.0 / (2.0 * pr.f_number_rx))

    # -- pieces ------------------------------------------------------------------------------
    def tissue_push(self, T_B_U: np.ndarray, body_offset_z_m: float = 0.0) -> np.ndarray | None:
        """(n_columns,) displacement (m) of the tissue along z_U under each image column, or None.

        The phantom's geometry is rigid, while the contact model lets the face sink into the
        skin by the penetration d (F = k d). Real tissue is pushed ahead of the face; to first
        order (no lateral shear, no compression with depth) everything under a column moves
        along the beam by that column's penetration, so the skin stays at the face and the
        anatomy keeps its depth below the skin. d: where the beam, traced back from the face,
        crosses the skin.
        """
        if not self.push_tissue:
            return None
        im = self.image
        x_U = np.arange(im.n_columns) * im.pixel_width_m - im.width_m / 2
        p0 = T_B_U[:3, 3] + x_U[:, None] * T_B_U[:3, 0]
        ez = T_B_U[:3, 2]
        down = max(-float(ez[2]), 0.2)           # beam's downward component (clamped)
        # t: distance back along the beam from the face to the skin, h(p0 - t ez) = z(p0 - t ez),
        # by a few fixed-point steps of the vertical gap (the skin's slope is small per step)
        t = np.zeros(im.n_columns)
        # the compiled height where the phantom has one (bit for bit its height)
        height = getattr(self.phantom, "height_1d", self.phantom.height)
        for _ in range(6):
            q = p0 - t[:, None] * ez
            t = t + (height(q[:, 0], q[:, 1]) + body_offset_z_m - q[:, 2]) / down
        # a micrometre less than t, so the face pixel lands inside the skin despite round-off
        return np.where(t > 1e-6, t - 1e-6, 0.0)

    def labels(self, T_B_U: np.ndarray, body_offset_z_m: float = 0.0, columns=None,
               push_m: np.ndarray | None = None) -> np.ndarray:
        if push_m is None:
            push_m = self.tissue_push(T_B_U, body_offset_z_m)
        return label_image(self.phantom, T_B_U, body_offset_z_m, self.image, columns, push_m=push_m)

    def _loss_and_specular(self, lab: np.ndarray):
        """Per-pixel amplitude loss (attenuation x transmission above the pixel) and the
        specular sources (rows, cols, amplitudes) at the boundaries (module doc, 3-4)."""
        im, s = self.image, self.settings
        Z = cv2.LUT(lab, _Z_LUT)
        # in-plane boundary normal from the smoothed impedance map: incidence angle theta
        Zs = cv2.GaussianBlur(Z, (0, 0), 1.0)
        gx = cv2.Sobel(Zs, cv2.CV_32F, 1, 0, ksize=3) / np.float32(im.pixel_width_m)
        gz = cv2.Sobel(Zs, cv2.CV_32F, 0, 1, ksize=3) / np.float32(im.pixel_height_m)
        br, bc = _nonzero2(Z[1:] != Z[:-1])
        rows = br + 1
        Z1, Z2 = Z[br, bc].astype(float), Z[rows, bc].astype(float)
        c1, c2 = _C_LUT[lab[br, bc]].astype(float), _C_LUT[lab[rows, bc]].astype(float)
        gxx, gzz = gx[br, bc] + gx[rows, bc], gz[br, bc] + gz[rows, bc]
        cos_i = np.abs(gzz) / np.maximum(np.hypot(gxx, gzz), 1e-30)
        cos_i = np.where(np.hypot(gxx, gzz) > 0, cos_i, 1.0)
        sin_t = c2 / np.maximum(c1, 1.0) * np.sqrt(np.maximum(1.0 - cos_i ** 2, 0.0))
        tir = sin_t >= 1.0
        cos_t = np.sqrt(np.maximum(1.0 - sin_t ** 2, 0.0))
        den = Z2 * cos_i + Z1 * cos_t
        r = np.where(den > 0, (Z2 * cos_i - Z1 * cos_t) / np.where(den > 0, den, 1.0), 1.0)
        r = np.where(tir, 1.0, r)
        R = np.minimum(r * r, 1.0)
        # loss = attenuation above x the transmissions of the boundaries above (not the pixel's
        # own): running sums and products down the columns (compiled: np.cumsum/np.cumprod
        # along axis 0 stride through the array, 8x slower; the same float32 sequence)
        from ._kernels import accumulate_down
        trans = np.ones((im.n_rows + 1, im.n_columns), dtype=np.float32)
        trans[rows + 1, bc] = (1.0 - R).astype(np.float32)
        att = cv2.LUT(lab, _ALPHA_LUT)
        accumulate_down(att, trans)
        loss = np.exp(-self._att_per_alpha * att)
        loss *= trans[:-1]
        theta = np.arccos(np.clip(cos_i, 0.0, 1.0))
        catch = np.exp(-(2.0 * theta / self._aperture_half_angle) ** 2)
        amp = s.specular_gain * np.abs(r) * catch * loss[rows, bc] * self.tgc[rows, 0]
        return loss, rows.astype(np.int64), bc.astype(np.int64), amp.astype(np.float64)

    def envelope(self, T_B_U: np.ndarray, body_offset_z_m: float = 0.0, frame_index: int = 0,
                 labels: np.ndarray | None = None, columns=None, *,
                 push_m: np.ndarray | None = None) -> np.ndarray:
        """(n_rows, n_columns) float32 echo envelope |IQ| (before compression), 1 = the rms
        echo of unit-echogenicity tissue without loss. ``push_m``: :meth:`tissue_push` of this
        pose if the caller has it already (None: computed here)."""
        from ._kernels import lateral_filter, splat_scatterers
        im, s = self.image, self.settings
        push = self.tissue_push(T_B_U, body_offset_z_m) if push_m is None else push_m
        lab = self.labels(T_B_U, body_offset_z_m, columns, push_m=push) if labels is None else labels
        lab = np.ascontiguousarray(lab, dtype=np.uint8)      # cv2.LUT's input (labels are < 256)
        loss, sr, sc, samp = self._loss_and_specular(lab)
        gain = cv2.LUT(lab, _ECHO_LUT) * loss * self.tgc
        o = np.asarray(T_B_U[:3, 3], dtype=float) - np.array([0.0, 0.0, body_offset_z_m])
        ex, ey, ez = (np.ascontiguousarray(T_B_U[:3, i], dtype=float) for i in range(3))
        push_px = np.zeros(im.n_columns) if push is None else push / im.pixel_height_m
        axis = int(np.argmax(np.abs(ey)))
        au, av = (axis + 1) % 3, (axis + 2) % 3
        # the (u, v) cell box of the slab: the image rectangle's corners (pushed down to the
        # largest push), +- the slab along ey
        corners = []
        for xu in (-im.width_m / 2 - 4 * im.pixel_width_m, im.width_m / 2 + 4 * im.pixel_width_m):
            for zu in (-float(np.max(push_px)) * im.pixel_height_m - 1e-3, im.depth_m + 1e-3):
                for yu in (-s.slab_half_m, s.slab_half_m):
                    corners.append(o + xu * ex + yu * ey + zu * ez)
        corners = np.array(corners)
        cell = s.scatterer_cell_m
        lo = np.floor(corners[:, [au, av]].min(axis=0) / cell).astype(np.int64)
        hi = np.floor(corners[:, [au, av]].max(axis=0) / cell).astype(np.int64)
        pad = self._pad
        g = np.zeros((2 * im.n_rows + 2 * self._ax_pad, 2 * im.n_columns + 2 * pad, 2), dtype=np.float32)
        splat_scatterers(o, ex, ey, ez, push_px, cell, s.slab_half_m, np.uint64(s.seed * 0x27D4EB2F165667C5 % 2**64),
                         axis, lo, hi, im.n_rows, im.n_columns, im.pixel_width_m, im.pixel_height_m,
                         im.width_m, gain, self.sigma_elev_m, self._elev_norm, pad, self._two_k,
                         _ELEV_TABLE, self._amp, self._ax_pad, g)
        if sr.size:
            np.add.at(g[..., 0], (2 * sr + self._ax_pad, 2 * sc + pad), samp * self._k_ax_peak_inv)
        field = np.empty((im.n_rows, im.n_columns, 2), dtype=np.float32)
        nre, nim = _frame_noise((im.n_rows, im.n_columns), frame_index, s.seed)
        lateral_filter(g.reshape(g.shape[0], -1), self._k_lat, self._row_half, pad, self._k_ax, self._ax_pad,
                       self._noise_scale, nre, nim, field)
        return np.sqrt(field[..., 0] ** 2 + field[..., 1] ** 2)

    def compress(self, env: np.ndarray) -> np.ndarray:
        """Log compression (module doc, 7): uint8 grey."""
        s = self.settings
        a = np.float32(255.0 / s.dynamic_range_dB)
        grey = np.float32(128.0) + (np.float32(20.0 / np.log(10.0)) * np.log(np.maximum(env, 1e-15))
                                    + np.float32(s.gain_dB - s.ref_dB)) * a
        return np.clip(grey, 0, 255).astype(np.uint8)

    def frame(self, T_B_U: np.ndarray, body_offset_z_m: float = 0.0, contact_columns=None,
              frame_index: int = 0, labels: np.ndarray | None = None, *,
              push_m: np.ndarray | None = None) -> np.ndarray:
        """One (n_rows, n_columns) uint8 B-mode image. ``contact_columns`` (bool, n_columns):
        columns over skin-touching face samples (None = all); the others are 0. ``push_m``: as
        in :meth:`envelope`."""
        im = self.image
        if contact_columns is None:
            contact_columns = np.ones(im.n_columns, dtype=bool)
        contact_columns = np.asarray(contact_columns, dtype=bool)
        if not contact_columns.any():
            return np.zeros((im.n_rows, im.n_columns), dtype=np.uint8)
        if push_m is None:
            push_m = self.tissue_push(T_B_U, body_offset_z_m)
        lab = self.labels(T_B_U, body_offset_z_m, contact_columns, push_m=push_m) if labels is None else labels
        # a column whose face pixel is in air is acoustically uncoupled, however small the gap:
        # it stays zero like the columns the record reports off the skin
        contact_columns = contact_columns & (lab[0] != LABELS["air"])
        if not contact_columns.any():
            return np.zeros((im.n_rows, im.n_columns), dtype=np.uint8)
        out = self.compress(self.envelope(T_B_U, body_offset_z_m, frame_index, lab, push_m=push_m))
        out[:, ~contact_columns] = 0
        return out


def frame_phantoms(record, phantom, image: ImageParams = ImageParams(), compress_jugular: bool = True,
                   compliance=None) -> tuple[list, np.ndarray]:
    """Per frame of a ScanRecord the phantom as the probe deforms it, and the jugular's area
    fraction alpha: the contact pressure F_z / (contact width x face thickness) collapses the
    jugular (robust_core.scene.phantom.jugular_area_fraction), squeezed along the probe's axis
    z_U (the lumen flattens across the push at any tilt); the same phantom when
    ``compress_jugular`` is False or the phantom has no compressible jugular."""
    from ..params import ContactParams
    from ..scene.phantom import JugularCompliance, jugular_area_fraction
    n = record.n_frames
    alpha = np.ones(n)
    if not compress_jugular or not hasattr(phantom, "with_jugular_area"):
        return [phantom] * n, alpha
    cp = ContactParams()
    comp = JugularCompliance() if compliance is None else compliance
    contact = record.column_contact(image.n_columns)
    x_U = np.arange(image.n_columns) * image.pixel_width_m - image.width_m / 2
    T = record.frame_T_B_U
    out = []
    for k in range(n):
        cols = np.nonzero(contact[k])[0]
        if cols.size:
            span = (x_U[cols[0]] - image.pixel_width_m / 2, x_U[cols[-1]] + image.pixel_width_m / 2)
            alpha[k] = jugular_area_fraction(phantom, T[k], float(record.frame_force_U_N[k, 2]), span,
                                             float(record.frame_body_offset_z_m[k]), cp.face_thickness_m, comp)
        # squeezed along the probe's push, its z_U (the stress is the probe's, in its frame)
        out.append(phantom.with_jugular_area(alpha[k], T[k][:3, 2]) if alpha[k] < 1.0 else phantom)
    return out, alpha


def simulate_record(record, settings: ImagingSettings | str = "setting1", phantom=None,
                    image: ImageParams = ImageParams(), with_labels: bool = False, progress=None,
                    push_tissue: bool | None = None, compress_jugular: bool = True):
    """B-mode images (N, n_rows, n_columns) uint8 of every frame of a ScanRecord; with
    ``with_labels`` also the ground-truth label images (N, n_rows, n_columns) uint8 (air outside
    the contact columns). ``compress_jugular``: the jugular collapses under the recorded contact
    force (:func:`frame_phantoms`), the labels with it."""
    from ..io.record import phantom_by_name
    if phantom is None:
        phantom = phantom_by_name(record.phantom)
    sim = BModeSimulator(phantom, settings, image, push_tissue)
    phantoms, _ = frame_phantoms(record, phantom, image, compress_jugular)
    n = record.n_frames
    T_B_U = record.frame_T_B_U
    contact = record.column_contact(image.n_columns)
    imgs = np.zeros((n, image.n_rows, image.n_columns), dtype=np.uint8)
    labs = np.zeros_like(imgs) if with_labels else None
    for k in range(n):
        off = float(record.frame_body_offset_z_m[k])
        if not contact[k].any():
            continue
        sim.phantom = phantoms[k]
        push = sim.tissue_push(T_B_U[k], off)      # once per frame: the labels and the echo share it
        lab = sim.labels(T_B_U[k], off, contact[k], push_m=push)
        imgs[k] = sim.frame(T_B_U[k], off, contact[k], frame_index=k, labels=lab, push_m=push)
        if with_labels:
            labs[k] = lab
        if progress is not None:
            progress(k)
    sim.phantom = phantom
    return (imgs, labs) if with_labels else imgs


def label_record(record, phantom=None, image: ImageParams = ImageParams(),
                 push_tissue: bool | None = None, compress_jugular: bool = True) -> np.ndarray:
    """Ground-truth label images (N, n_rows, n_columns) uint8 of a record (contact columns only),
    with the same tissue push and jugular compression as :func:`simulate_record`."""
    from ..io.record import phantom_by_name
    if phantom is None:
        phantom = phantom_by_name(record.phantom)
    sim = BModeSimulator(phantom, "setting1", image, push_tissue)
    phantoms, _ = frame_phantoms(record, phantom, image, compress_jugular)
    contact = record.column_contact(image.n_columns)
    T_B_U = record.frame_T_B_U
    out = []
    for k in range(record.n_frames):
        sim.phantom = phantoms[k]
        out.append(sim.labels(T_B_U[k], float(record.frame_body_offset_z_m[k]), contact[k]))
    return np.stack(out)
