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
   slab around the image plane: max(slab_half_m, 1.75 sigma_e(z)) of the depth's elevation
   profile, thinned by depth where the beam is wide (ImagingSettings.elevation_kept_thickness_m).
   The same tissue point gives the same scatterer in every frame, so speckle moves with the
   body, and decorrelates with probe shift as the beam says, in plane and out of it.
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
6. PSF (:class:`Probe`): axially the demodulated pulse (pulse-echo spectrum x IQ filter,
   band-limited at the rows' Nyquist frequency, :func:`_axial_kernel`), laterally the two-way
   beam of the rect transmit aperture (Fresnel, focused) and the dynamically focused receive
   aperture with the elements' directivity over the pulse's band (:func:`_lateral_kernels`),
   varying with depth, each as its speckle-equivalent real kernel, applied per scatterer at its
   sub-pixel position (split linearly onto a grid oversampled 2x laterally and axially, the
   split divided out of the kernels); elevation the Gaussian lens profile; envelope |.|.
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
    "ImagingSettings",
    "Probe",
    "PRESETS",
    "TISSUE",
    "get_settings",
    "BModeSimulator",
    "label_image",
    "pixel_points_B",
    "simulate_record",
    "label_record",
    "SPEED_OF_SOUND_M_PER_S",
    "frame_phantoms",
    "rayleigh_envelope_correlation",
    "pulse_echo",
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


def pulse_spectrum(frequency_Hz: float, fractional_bandwidth: float, cycles: float) -> tuple[np.ndarray, np.ndarray]:
    """(f in Hz, |S(f)|) of the pulse-echo waveform of :func:`pulse_echo` on 0..4 f (8192
    samples): the excitation's spectrum times the two-way transducer response."""
    wc = 2 * np.pi * frequency_Hz
    T = cycles / frequency_Hz
    f = np.linspace(0.0, 4.0 * frequency_Hz, 8192)
    w = 2 * np.pi * f
    sinc = lambda x: np.sinc(x / np.pi)
    excitation = np.abs(sinc(T * (w - wc) / 2) - sinc(T * (w + wc) / 2))
    wB = fractional_bandwidth * wc
    pw = np.log(126) / np.log(2 * wc / wB)
    probe = np.exp(-np.power(np.abs(w - wc) / (wB / 2 / np.power(np.log(2), 1 / pw)), pw))
    return f, excitation * probe


def iq_filter_gain(f_Hz, frequency_Hz: float, fractional_bandwidth: float) -> np.ndarray:
    """Amplitude gain of the IQ demodulation's low-pass at RF frequency f: the echo mixed down
    by the transmit frequency f0 and low-passed, zero phase, by a 5th-order Butterworth at
    B f0 / 2 applied forward and back, |G| = 1 / (1 + ((f - f0) / (B f0 / 2))^10) (PyMUST's
    rf2iq with the probe's bandwidth, scipy.signal.butter(5, B f0 / fs) + filtfilt; a
    scanner's demodulator is such a band-limit)."""
    d = (np.asarray(f_Hz, dtype=float) - frequency_Hz) / (0.5 * fractional_bandwidth * frequency_Hz)
    return 1.0 / (1.0 + d**10)


@lru_cache(maxsize=64)
def pulse_echo(frequency_Hz: float, fractional_bandwidth: float, cycles: float) -> tuple[float, float]:
    """(peak frequency f_pe in Hz, -6 dB envelope full width in s) of the pulse-echo waveform:
    a ``cycles``-cycle windowed sine at ``frequency_Hz`` times the transducer's two-way response,
    a generalized normal window of -6 dB fractional bandwidth B (the pulse model of MUST/PyMUST,
    Garcia, Comput. Methods Programs Biomed. 2022, getpulse). The short excitation pulls the
    echo's centre below the set frequency (f_pe = 0.87 f for 1 cycle and B = 0.77)."""
    f, S = pulse_spectrum(frequency_Hz, fractional_bandwidth, cycles)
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
    kerf_m: float = 3.0e-5
    """Gap between elements (m): element width 0.27 mm (PyMUST's getparam('L11-5v'))."""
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
    rx_aperture_fraction: float = 0.936
    """FITTED (1): the receive aperture's effective fraction of z / F#_rx in the speckle's
    lateral PSF (:meth:`lateral_psf_grid`), fitted to PyMUST's speckle grain of the L11-5v on
    the image grid (benchmarks/bench_imaging.py --pymust, plane-wave and focused, 10-35 mm;
    tests/test_ultrasound.py): with the rect apertures, the elements' directivity, the pulse's
    band and the IQ filter alone (1.0) the plane-wave grain is 6-9 % and the focused 2-4 %
    finer than PyMUST's (PyMUST's echoes carry less of the band's upper edge at the aperture's
    edge, not traced to one cause); 0.936 balances the two transmits' worst depths (10 mm: the
    plane wave ~4 % finer, the focused ~4 % coarser; 0.93: -3.4 / +4.7 %, 0.95: -5.8 / +2.6 %)."""

    @property
    def aperture_m(self) -> float:
        return self.n_elements * self.pitch_m

    def validate(self) -> "Probe":
        if not (self.transmit_focus_m > 0):
            raise UserError(
                f"probe setting transmit_focus_m must be > 0 (inf: unfocused), got {self.transmit_focus_m!r}"
            )
        for name in (
            "pitch_m",
            "fractional_bandwidth",
            "element_height_m",
            "elevation_focus_m",
            "f_number_tx",
            "f_number_rx",
            "transmit_cycles",
            "rx_aperture_fraction",
        ):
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
    _K6 = 1.206 / (2.0 * np.sqrt(2.0 * np.log(2.0)))  # -6 dB full width -> sigma of amplitude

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
        return np.sqrt(diff**2 + geo**2)

    def sigma_lateral_m(self, z_m, frequency_Hz: float) -> np.ndarray:
        """Two-way lateral sigma at depth z (m): fixed transmit focus x dynamic receive, of a
        Gaussian fitted to the beam's -6 dB width (a width estimate; since issue 25 the images'
        lateral kernel is the beam itself, :meth:`lateral_psf_grid`)."""
        z = np.asarray(z_m, dtype=float)
        lam = self.wavelength_m(frequency_Hz)
        D_rx = np.minimum(np.maximum(z, 1e-4) / self.f_number_rx, self.aperture_m)
        s_rx = self._K6 * lam * np.maximum(z, 1e-4) / D_rx  # always in focus
        if not np.isfinite(self.transmit_focus_m):
            return s_rx
        D_tx = min(self.transmit_focus_m / self.f_number_tx, self.aperture_m)
        s_tx = self._one_way(z, lam, D_tx, self.transmit_focus_m)
        return 1.0 / np.sqrt(1.0 / s_tx**2 + 1.0 / s_rx**2)

    def lateral_psf(self, x_m, z_m: float, frequency_Hz: float, wavelength_m: float | None = None) -> np.ndarray:
        """Two-way lateral amplitude (complex, 1 on the axis at the focus) at lateral offset
        ``x_m`` (array, m) from the beam of a line at depth ``z_m`` (m): the transmit field of
        the rect aperture D_tx = z_f / F#_tx focused at z_f (Fresnel: int over the aperture of
        exp(i pi xi^2 (1/z - 1/z_f) / lambda - i 2 pi x xi / (lambda z)) d xi / D_tx, closed
        form in Fresnel integrals, Goodman, Introduction to Fourier Optics, 3rd ed., eq. 4-11
        and 4-17), or 1 for a plane-wave transmit (the unfocused full aperture's near field on
        its axis), times the dynamically focused receive aperture D_rx = z / F#_rx's in-focus
        field sinc(D_rx x / (lambda z)) (rect apertures, no apodization: as PyMUST's dasmtx
        with its f-number; D_rx times the fitted ``rx_aperture_fraction``), each with the path
        phase exp(i pi x^2 / (lambda z)).
        lambda: ``wavelength_m``, by default the echo's peak wavelength (:meth:`wavelength_m`)."""
        from scipy.special import fresnel

        x = np.asarray(x_m, dtype=float)
        z = max(float(z_m), 1e-4)
        lam = self.wavelength_m(frequency_Hz) if wavelength_m is None else float(wavelength_m)
        D_rx = min(z / self.f_number_rx, self.aperture_m) * self.rx_aperture_fraction
        path = np.exp(1j * np.pi * x**2 / (lam * z))
        rx = np.sinc(D_rx * x / (lam * z)) * path
        if not np.isfinite(self.transmit_focus_m):
            return rx
        zf = self.transmit_focus_m
        D = min(zf / self.f_number_tx, self.aperture_m)
        a = np.pi * (1.0 / z - 1.0 / zf) / lam  # quadratic phase across the aperture
        b = 2.0 * np.pi * x / (lam * z)
        if abs(a) * (D / 2) ** 2 < 1e-3:  # in focus: the Fraunhofer sinc
            tx = np.sinc(D * x / (lam * z)) * path
        else:
            # int_{-D/2}^{D/2} exp(i (a xi^2 - b xi)) d xi = exp(-i b^2 / 4a) sqrt(pi / 2|a|)
            #   [F(t1) - F(t0)], F = C + i sgn(a) S, t = sqrt(2|a|/pi) (xi - b / 2a)
            k = np.sqrt(2.0 * abs(a) / np.pi)
            x0 = b / (2.0 * a)
            C1, S1 = fresnel(k * (D / 2 - x0))[::-1]
            C0, S0 = fresnel(k * (-D / 2 - x0))[::-1]
            F = (C1 - C0) + 1j * np.sign(a) * (S1 - S0)
            tx = np.exp(-1j * b**2 / (4.0 * a)) * np.sqrt(np.pi / (2.0 * abs(a))) * F / D * path
        return tx * rx

    def element_directivity(self, sin_theta, wavelength_m: float) -> np.ndarray:
        """One element's directivity at angle theta from its normal: cos(theta) sinc(w sin(theta)
        / lambda), w = the element width (pitch - kerf), a soft baffle (PyMUST's default,
        pfield's obliquity factor and its directivity at one frequency)."""
        st = np.asarray(sin_theta, dtype=float)
        return np.sqrt(np.maximum(1.0 - st**2, 0.0)) * np.sinc((self.pitch_m - self.kerf_m) * st / wavelength_m)

    def lateral_psf_grid(
        self, n: int, dx_m: float, z_m: float, wavelength_m: float, directivity: bool = True
    ) -> np.ndarray:
        """:meth:`lateral_psf` (at ``wavelength_m``) on the grid x = (i - n/2) dx, i < n, with
        the elements' directivity toward the line's focal point (theta = atan(xi / z) for the
        element at xi; ``directivity`` False: none, then equal to :meth:`lateral_psf`'s closed
        form up to the aperture's sampling). Each aperture's field is the DFT of its
        (apodized, for the transmit defocused) aperture function sampled at
        d xi = lambda z / (n dx) (Fresnel; Goodman 2005 eq. 4-17)."""
        z = max(float(z_m), 1e-4)
        lam = float(wavelength_m)
        dxi = lam * z / (n * dx_m)
        xi = (np.arange(n) - n // 2) * dxi
        x = (np.arange(n) - n // 2) * dx_m
        path = np.exp(1j * np.pi * x**2 / (lam * z))
        dirv = self.element_directivity(xi / np.hypot(xi, z), lam) if directivity else np.ones(n)

        def field(D, a):
            # the aperture samples, the half-samples at its edges weighted 1/2 (trapezoid)
            w = np.clip((D / 2 - np.abs(xi)) / dxi + 0.5, 0.0, 1.0)
            g = w * dirv * np.exp(1j * a * xi**2)
            # sum_m g_m exp(-i 2 pi x_n xi_m / (lambda z)), centred indices
            F = np.fft.fftshift(np.fft.fft(np.fft.ifftshift(g)))
            return F * dxi / D * path

        D_rx = min(z / self.f_number_rx, self.aperture_m) * self.rx_aperture_fraction
        rx = field(D_rx, 0.0)
        if not np.isfinite(self.transmit_focus_m):
            return rx
        zf = self.transmit_focus_m
        D = min(zf / self.f_number_tx, self.aperture_m)
        return field(D, np.pi * (1.0 / z - 1.0 / zf) / lam) * rx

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
    slab_half_m: float = 7.5e-4
    """Least half-thickness of the elevation slab whose scatterers are summed (m); the slab at
    depth z is max(this, elevation_extent_sigmas x sigma_e(z)) (issue 25: the former fixed
    +-0.4 mm cut the profile beyond the focus, so the speckle decorrelated with an elevation
    shift as the cut, not the beam). 0.75 mm is >= 2.3 sigma_e at the lens focus (sigma_e
    0.18-0.33 mm at 13-7 MHz), where a shift of 0.5 mm is 2 sigma and a closer cut takes more
    off the envelope correlation (measured, 17-23 mm, Goodman 0.207: 0.179 at 0.75 mm, 0.165
    at 0.65 mm)."""
    elevation_extent_sigmas: float = 1.75
    """Half-thickness of the elevation slab in sigma_e of the depth's elevation profile (1):
    +-1.75 sigma holds 98.7 % of the profile's energy (erf 1.75); the out-of-plane
    decorrelation then follows the beam (tested: within 0.05 of Goodman's at 17-23 and 30-40
    mm). The cost/accuracy trade, measured at 30-40 mm and a 0.5 mm shift (Goodman 0.873):
    1.75 gives 0.834, 2.0 0.857 for ~25 % more splat time (below issue 14's 50 frames/s here),
    3.0 0.872 for ~1.7x."""
    elevation_kept_thickness_m: float = 7.0e-4
    """Effective elevation thickness (m) of the scatterers kept per pixel: where the beam's
    int w^2 dy (sqrt(pi) sigma_e erf(n): the wide far field) exceeds it, each cell is kept with
    probability this / that, its amplitude raised by 1/sqrt(p) (the same mean energy), so the
    scatterers summed stay ~2 n / sqrt(pi) x this / cell per column of cells instead of growing
    with the beam. Chosen by measurement (the cost/SNR trade, benchmarks/bench_imaging.py): the
    envelope SNR of the presets 1.838-1.901 (Rayleigh 1.913; issue 16's band +-0.08) at ~1.7x
    the former splat time; 0.6 mm: 1.827 at 13 MHz (outside the band), 0.8 mm: 1.847 for
    ~15 % more time."""
    display_sigma_px: float = 0.1
    """Sigma (rows) of the display's Gaussian anti-aliasing of the axial echo, on top of the
    band limit at the rows' Nyquist frequency (:func:`_axial_kernel`). Issue 25: the former
    floor max(sigma_z, 0.6 px) on a Gaussian envelope made the axial grain 19-23 % coarser than
    PyMUST's on the same grid; the demodulated pulse's own spectrum with this 0.1 px and the
    band limit puts it within 2 % (benchmarks/bench_imaging.py --pymust; tests), and the band
    limit keeps a scatterer's energy at the rows independent of its sub-row position."""
    probe: Probe = field(default_factory=Probe)
    seed: int = 0
    """Seed of the scatterer hash (a different phantom realisation) and the noise."""

    def validate(self) -> "ImagingSettings":
        for name in (
            "frequency_MHz",
            "dynamic_range_dB",
            "scatterer_cell_m",
            "slab_half_m",
            "display_sigma_px",
            "elevation_extent_sigmas",
            "elevation_kept_thickness_m",
        ):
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


def pixel_points_B(
    T_B_U: np.ndarray,
    image: ImageParams = ImageParams(),
    rows: np.ndarray | None = None,
    cols: np.ndarray | None = None,
    push_m: np.ndarray | None = None,
) -> np.ndarray:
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
    return T_B_U[:3, 3] + z_U[:, None, None] * R[:, 2] + x_U[None, :, None] * R[:, 0]


def _points_rc(
    T_B_U: np.ndarray, image: ImageParams, r: np.ndarray, c: np.ndarray, push_m: np.ndarray | None
) -> np.ndarray:
    """(M, 3) B positions of the pixels (r[i], c[i]) (as pixel_points_B, for a subset); compiled
    (_kernels.pixel_points_rc, bit for bit :func:`_points_rc_numpy`'s)."""
    from ._kernels import pixel_points_rc

    T = np.asarray(T_B_U, dtype=float)
    out = np.empty((r.size, 3))
    has_push = push_m is not None
    push = np.ascontiguousarray(push_m, dtype=float) if has_push else np.zeros(1)
    pixel_points_rc(
        np.ascontiguousarray(T[:3, 3]),
        np.ascontiguousarray(T[:3, :3]),
        float(image.pixel_width_m),
        float(image.pixel_height_m),
        float(image.width_m),
        np.ascontiguousarray(r, dtype=np.int64),
        np.ascontiguousarray(c, dtype=np.int64),
        push,
        has_push,
        out,
    )
    return out


def _points_rc_numpy(
    T_B_U: np.ndarray, image: ImageParams, r: np.ndarray, c: np.ndarray, push_m: np.ndarray | None
) -> np.ndarray:
    """:func:`_points_rc` in numpy (the reference its test compares with)."""
    x_U = c * image.pixel_width_m - image.width_m / 2
    z_U = r * image.pixel_height_m
    if push_m is not None:
        z_U = z_U - np.asarray(push_m, dtype=float)[c]
    R = T_B_U[:3, :3]
    return T_B_U[:3, 3] + z_U[:, None] * R[:, 2] + x_U[:, None] * R[:, 0]


def label_image(
    phantom,
    T_B_U: np.ndarray,
    body_offset_z_m: float = 0.0,
    image: ImageParams = ImageParams(),
    columns: np.ndarray | None = None,
    cell: int = 4,
    push_m: np.ndarray | None = None,
) -> np.ndarray:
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


@lru_cache(maxsize=16)
def _axial_kernel(probe: Probe, frequency_Hz: float, pixel_h_m: float, display_sigma_px: float) -> np.ndarray:
    """The real, even axial kernel on the half-row grid (odd length, peak 1) whose speckle is
    that of the demodulated echo: the pulse-echo spectrum (:func:`pulse_spectrum`) times the
    IQ filter (:func:`iq_filter_gain`), in depth frequency k = 2 (f - f_c) / c about its power
    centroid f_c, made even (the two sides' powers averaged: a real kernel has an even
    spectrum; the speckle depends on |R| only, Goodman 2007 sec. 4.4) and zero-phase, times the
    display's anti-aliasing, a Gaussian of ``display_sigma_px`` rows, cut at the rows' Nyquist
    frequency 1 / (2 pixel_h) by a raised cosine over its last fifth (a scan converter's
    decimation filter: so a scatterer's energy at the rows hardly depends on where between two
    rows it lies); the half-row split's linear interpolation divided out (as the lateral)."""
    c = SPEED_OF_SOUND_M_PER_S
    f, S = pulse_spectrum(frequency_Hz, probe.fractional_bandwidth, probe.transmit_cycles)
    P = (S * iq_filter_gain(f, frequency_Hz, probe.fractional_bandwidth)) ** 2
    fc = float(np.sum(f * P) / np.sum(P))
    step = pixel_h_m / 2.0
    n = 4096
    dz = step / 4.0
    k = np.fft.fftfreq(n, dz)
    Pk = 0.5 * (np.interp(fc + k * c / 2, f, P, right=0.0) + np.interp(fc - k * c / 2, f, P, left=0.0, right=0.0))
    nyq = 0.5 / pixel_h_m
    u = np.clip((np.abs(k) / nyq - 0.8) / 0.2, 0.0, 1.0)
    aa = 0.5 * (1.0 + np.cos(np.pi * u)) * np.exp(-2.0 * (np.pi * display_sigma_px * pixel_h_m * k) ** 2)
    A = np.sqrt(Pk) * aa / np.maximum(np.sinc(k * step) ** 2, 1e-3)
    kern = np.fft.fftshift(np.real(np.fft.ifft(A)))[n // 2 % 4 :: 4]  # the half-rows' samples
    mid = int(np.argmax(kern))
    kern = kern / kern[mid]
    # the ringing of the band edges beyond 1.5 % of the peak kept, the rest tapered off: the
    # filter's cost goes with its length (the grain changes by < 1 %, measured)
    big = np.nonzero(np.abs(kern) >= 1.5e-2)[0]
    h = int(max(mid - big[0], big[-1] - mid))
    t = np.abs(np.arange(-h, h + 1)) / (h + 1.0)
    taper = np.where(t < 0.5, 1.0, 0.5 * (1.0 + np.cos(np.pi * (t - 0.5) * 2.0)))
    return kern[mid - h : mid + h + 1] * taper


@lru_cache(maxsize=16)
def _lateral_kernels(
    probe: Probe, n_rows: int, pixel_h_m: float, step_m: float, frequency_Hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per image row (depth r pixel_h, at least 0.5 mm) the real, even lateral kernel on the
    grid of pitch ``step_m`` (the half-pixel splat grid) whose speckle equals that of the probe's
    two-way beam :meth:`Probe.lateral_psf`, and each row's half-width in taps:
    (n_rows, 2 half + 1), (n_rows,) int64.

    Speckle-equivalent: fully developed speckle through a PSF h has the autocorrelation
    |R|^2 of R = h * h~, i.e. it depends on |H(f)| alone (Goodman, Speckle Phenomena in Optics,
    2007, sec. 4.4), so the zero-phase kernel IFFT(|H|) gives the beam's speckle with a real
    kernel (the splat's filter is real). Broadband: |H|^2 is the mean of the beam's lateral
    power spectra at 9 frequencies over the pulse's band (|S| >= 0.1 max), each weighted by its
    echo power |S G|^2 (:func:`pulse_spectrum`, :func:`iq_filter_gain`; Parseval over the
    echo's time axis). The bilinear splat onto the grid makes the effective PSF the kernel's
    linear interpolant, whose spectrum is the samples' times sinc^2(f step): that is divided
    out below the grid's Nyquist frequency (the beam's band, (1/F#_tx + 1/F#_rx) / (2 lambda)
    ~ 2.4 cycles/mm at 7.6 MHz, is well below the grid's 6.8). Each row keeps its kernel over
    +-5 taps per tap of its half width at half maximum (~3 side lobes of the receive sinc), the
    outer third tapered by a raised cosine."""
    n_fine = 1024  # samples at step / 2: +-19 mm at 74 um
    dx = step_m / 2.0
    f = np.fft.fftfreq(n_fine, dx)
    lift = np.sinc(f * step_m) ** 2  # the linear interpolant's spectrum
    band = np.abs(f) < 0.5 / step_m
    # the pulse's band: |S|^2-weighted wavelengths (lateral speckle of a broadband pulse: the
    # lateral power spectra of its frequencies, each weighted by its echo power)
    fs, S = pulse_spectrum(frequency_Hz, probe.fractional_bandwidth, probe.transmit_cycles)
    keep = S >= 0.1 * S.max()
    fq = np.linspace(fs[keep][0], fs[keep][-1], 9)
    wq = (np.interp(fq, fs, S) * iq_filter_gain(fq, frequency_Hz, probe.fractional_bandwidth)) ** 2
    wq /= wq.sum()
    rows = []
    for r in range(n_rows):
        z = max(r * pixel_h_m, 0.5e-3)
        P = sum(
            w_ * np.abs(np.fft.fft(np.fft.ifftshift(probe.lateral_psf_grid(n_fine, dx, z, 1540.0 / f_)))) ** 2
            for f_, w_ in zip(fq, wq)
        )
        H = np.sqrt(P)
        A = np.where(band, H / np.maximum(lift, 1e-3), 0.0)
        rows.append(np.fft.fftshift(np.real(np.fft.ifft(A)))[n_fine // 2 % 2 :: 2])  # the grid's samples
    return _truncated_rows(np.array(rows))


def _truncated_rows(K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """_lateral_kernels' rows K (n_rows, odd) normalised to 1 at the centre, each kept over +-5
    taps per tap of its half width at half maximum (at least 2), the outer third tapered by a
    raised cosine: (n_rows, 2 half + 1) read-only, half-widths (n_rows,) int64 read-only."""
    n_rows = K.shape[0]
    c = K.shape[1] // 2  # the centre (x = 0) column
    K /= K[:, c : c + 1]
    # per row: +-5 half widths at half maximum
    w6 = np.argmax(np.abs(K[:, c:]) < 0.5, axis=1)  # first tap below half the peak
    row_half = np.maximum(np.ceil(5.0 * w6).astype(np.int64), 2)
    half = int(row_half.max())
    t = np.arange(-half, half + 1)
    out = np.zeros((n_rows, 2 * half + 1))
    for r in range(n_rows):
        hk = row_half[r]
        u = np.abs(t) / (hk + 1.0)
        taper = np.where(u < 2.0 / 3.0, 1.0, 0.5 * (1.0 + np.cos(np.pi * (u - 2.0 / 3.0) * 3.0)))
        seg = K[r, c - half : c + half + 1] if c >= half else np.pad(K[r], (half - c, half - c))[: 2 * half + 1]
        out[r] = np.where(np.abs(t) <= hk, seg * taper, 0.0)
    out.setflags(write=False)
    row_half.setflags(write=False)
    return out, row_half


def _unit_energy_lateral(k: np.ndarray) -> np.ndarray:
    """The lateral kernels k (n_rows, 2 half + 1) scaled in place to unit mean energy at the
    pixel centres (even half-px) of a source at a uniform random half-px position, bilinearly
    split onto the half-px grid."""
    half = (k.shape[1] - 1) // 2
    f = np.arange(32) / 16.0  # [0, 2) half-px: both parities
    j0 = np.floor(f).astype(int)
    fc = f - j0
    c = np.arange(-(half + 2), half + 3)
    d0 = 2 * c[None, :] - j0[:, None]  # kernel offsets (32, n_c)

    def kval(d):
        inside = np.abs(d) <= half
        return np.where(inside[None], k[:, np.clip(d + half, 0, 2 * half)], 0.0)

    resp = (1 - fc)[None, :, None] * kval(d0) + fc[None, :, None] * kval(d0 - 1)
    k /= np.sqrt(np.mean(np.sum(resp**2, axis=2), axis=1))[:, None]
    return k


def _unit_energy_axial(ka: np.ndarray) -> np.ndarray:
    """The axial kernel ka (2 ha + 1,) normalised to unit mean energy at the rows (even
    half-rows) of a source at a uniform random half-row position, split linearly onto the
    half-row grid (a 2-row split at 1 px varied a scatterer's energy 2x with its sub-row
    position; at half-rows +-5 %). float32."""
    ha = (ka.size - 1) // 2
    fa = np.arange(32) / 16.0  # [0, 2) half-rows
    ja = np.floor(fa).astype(int)
    ca = np.arange(-(ha + 2), ha + 3)
    da = 2 * ca[None, :] - ja[:, None]

    def kaval(d):
        return np.where(np.abs(d) <= ha, ka[np.clip(d + ha, 0, 2 * ha)], 0.0)

    resp_a = (1 - (fa - ja))[:, None] * kaval(da) + (fa - ja)[:, None] * kaval(da - 1)
    return (ka / np.sqrt(np.mean(np.sum(resp_a**2, axis=1)))).astype(np.float32)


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
    return bank[0, n - shift : 2 * n - shift].reshape(shape), bank[1, n - shift : 2 * n - shift].reshape(shape)


_NOISE_BANKS: dict = {}


class BModeSimulator:
    """Forms B-mode frames of one phantom with one set of scanner settings.

    What does not change between frames (PSF tables by depth, elevation profile, TGC curve,
    axial kernel) is computed once here; per frame: labels, loss map, the scatterer splat
    (compiled, robust_core.imaging._kernels), specular echoes, the axial filter, compression.
    """

    def __init__(
        self,
        phantom,
        settings: ImagingSettings | str = "setting1",
        image: ImageParams = ImageParams(),
        push_tissue: bool | None = None,
    ) -> None:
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
        self.sigma_elev_m = pr.sigma_elevation_m(z_psf, f_Hz)
        # lateral PSF per row on the 2x oversampled (half-pixel) grid the scatterers are splatted
        # onto bilinearly: the rect apertures' two-way beam (Probe.lateral_psf) as its
        # speckle-equivalent real kernel (_lateral_kernels)
        k, self._row_half = _lateral_kernels(pr, im.n_rows, im.pixel_height_m, im.pixel_width_m / 2, f_Hz)
        self._k_lat = _unit_energy_lateral(k.copy())
        self._pad = (k.shape[1] - 1) // 2 + 2
        # axial: the PSF's Gaussian, sigma max(sigma_z, the display's anti-aliasing), on the
        # axially 2x oversampled (half-row) grid the scatterers are split onto linearly (as the
        # lateral)
        ka = _axial_kernel(pr, f_Hz, im.pixel_height_m, s.display_sigma_px)
        ha = (ka.size - 1) // 2
        self._k_ax = _unit_energy_axial(ka)
        self._ax_pad = ha + 2
        # a specular echo is one source at its boundary's row: scaled so that its peak there is
        # its amplitude (re. the rms diffuse echo, ImagingSettings.specular_gain)
        self._k_ax_peak_inv = float(1.0 / self._k_ax[ha])
        self._init_scatterers(s, im, pr, f_Hz)

    def _init_scatterers(self, s: ImagingSettings, im: ImageParams, pr: Probe, f_Hz: float) -> None:
        """The per-row tables of the scatterer splat (elevation slab and thinning, density
        norm, attenuation, TGC, noise) and the scatterers' amplitude bank."""
        # elevation: weight exp(-y^2 / 2 s^2) over |y| <= slab(z) = max(slab_half_m, n s(z)),
        # thinned by p(z) = min(1, t_kept / t(z)), t = int w^2 dy the beam's effective thickness
        # (_kernels.splat_scatterers); E|sum|^2 = density * t (the thinning keeps the mean)
        from scipy.special import erf

        sig_e = self.sigma_elev_m
        self._slab_row = np.maximum(s.slab_half_m, s.elevation_extent_sigmas * sig_e)
        t_eff = sig_e * np.sqrt(np.pi) * erf(self._slab_row / sig_e)
        self._keep_row = np.minimum(1.0, s.elevation_kept_thickness_m / t_eff)
        # cubic cells (the kernel takes the along-axis pitch apart: a cell finer in the plane
        # than across it was measured to gain < 0.01 of SNR at 3:1, so the cube stays)
        self._cell_uv_m = self._cell_a_m = s.scatterer_cell_m
        cell = s.scatterer_cell_m
        dens = 1.0 / cell**3 * (im.pixel_width_m * im.pixel_height_m)  # scatterers / (px area * m)
        self._elev_norm = np.sqrt(dens * t_eff)
        dz_cm = im.pixel_height_m * 100.0
        self._att_per_alpha = np.float32(2.0 * s.frequency_MHz * dz_cm / 20.0 * np.log(10.0))
        self.tgc = (10.0 ** (2.0 * s.tgc_dB_per_cm_MHz * s.frequency_MHz * self.depth_m * 100.0 / 20.0)).astype(
            np.float32
        )[:, None]
        self.noise_amp = np.float32(10.0 ** (s.noise_dB / 20.0) / np.sqrt(2.0))
        self._noise_scale = np.ascontiguousarray((self.noise_amp * self.tgc)[:, 0])  # per row, TGC'd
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
        down = max(-float(ez[2]), 0.2)  # beam's downward component (clamped)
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

    def labels(
        self, T_B_U: np.ndarray, body_offset_z_m: float = 0.0, columns=None, push_m: np.ndarray | None = None
    ) -> np.ndarray:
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
        sin_t = c2 / np.maximum(c1, 1.0) * np.sqrt(np.maximum(1.0 - cos_i**2, 0.0))
        tir = sin_t >= 1.0
        cos_t = np.sqrt(np.maximum(1.0 - sin_t**2, 0.0))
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
        catch = np.exp(-((2.0 * theta / self._aperture_half_angle) ** 2))
        amp = s.specular_gain * np.abs(r) * catch * loss[rows, bc] * self.tgc[rows, 0]
        return loss, rows.astype(np.int64), bc.astype(np.int64), amp.astype(np.float64)

    def envelope(
        self,
        T_B_U: np.ndarray,
        body_offset_z_m: float = 0.0,
        frame_index: int = 0,
        labels: np.ndarray | None = None,
        columns=None,
        *,
        push_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """(n_rows, n_columns) float32 echo envelope |IQ| (before compression), 1 = the rms
        echo of unit-echogenicity tissue without loss. ``push_m``: :meth:`tissue_push` of this
        pose if the caller has it already (None: computed here)."""
        from ._kernels import lateral_filter

        im, s = self.image, self.settings
        push = self.tissue_push(T_B_U, body_offset_z_m) if push_m is None else push_m
        lab = self.labels(T_B_U, body_offset_z_m, columns, push_m=push) if labels is None else labels
        lab = np.ascontiguousarray(lab, dtype=np.uint8)  # cv2.LUT's input (labels are < 256)
        loss, sr, sc, samp = self._loss_and_specular(lab)
        gain = cv2.LUT(lab, _ECHO_LUT) * loss * self.tgc
        o = np.asarray(T_B_U[:3, 3], dtype=float) - np.array([0.0, 0.0, body_offset_z_m])
        ex, ey, ez = (np.ascontiguousarray(T_B_U[:3, i], dtype=float) for i in range(3))
        push_px = np.zeros(im.n_columns) if push is None else push / im.pixel_height_m
        g = self._splat(o, ex, ey, ez, push_px, gain)
        pad = self._pad
        if sr.size:
            np.add.at(g[..., 0], (2 * sr + self._ax_pad, 2 * sc + pad), samp * self._k_ax_peak_inv)
        field = np.empty((im.n_rows, im.n_columns, 2), dtype=np.float32)
        nre, nim = _frame_noise((im.n_rows, im.n_columns), frame_index, s.seed)
        lateral_filter(
            g.reshape(g.shape[0], -1),
            self._k_lat,
            self._row_half,
            pad,
            self._k_ax,
            self._ax_pad,
            self._noise_scale,
            nre,
            nim,
            field,
        )
        return np.sqrt(field[..., 0] ** 2 + field[..., 1] ** 2)

    def _splat(self, o, ex, ey, ez, push_px, gain) -> np.ndarray:
        """The slab's diffuse scatterers (image origin o, axes ex, ey, ez in B, m) splatted onto
        the oversampled complex grid (2 n_rows + 2 ax_pad, 2 n_columns + 2 pad, 2) float32."""
        from scipy.ndimage import maximum_filter1d

        from ._kernels import splat_scatterers

        im, s = self.image, self.settings
        axis = int(np.argmax(np.abs(ey)))
        au, av = (axis + 1) % 3, (axis + 2) % 3
        # the (u, v) cell box of the slab: the image rectangle's corners (pushed down to the
        # largest push), +- the slab along ey
        corners = []
        for xu in (-im.width_m / 2 - 4 * im.pixel_width_m, im.width_m / 2 + 4 * im.pixel_width_m):
            for zu in (-float(np.max(push_px)) * im.pixel_height_m - 1e-3, im.depth_m + 1e-3):
                for yu in (-float(self._slab_row.max()), float(self._slab_row.max())):
                    corners.append(o + xu * ex + yu * ey + zu * ez)
        corners = np.array(corners)
        # a column of cells along B's axis spans +-slab in elevation and so +-slab |ez_a / ey_a|
        # in depth: each crossing row takes the widest slab of the rows its cells reach
        reach_rows = int(np.ceil(float(self._slab_row.max()) * abs(ez[axis] / ey[axis]) / im.pixel_height_m))
        slab_env = (
            self._slab_row if reach_rows == 0 else maximum_filter1d(self._slab_row, 2 * reach_rows + 1, mode="nearest")
        )
        cell, cell_a = self._cell_uv_m, self._cell_a_m
        lo = np.floor(corners[:, [au, av]].min(axis=0) / cell).astype(np.int64)
        hi = np.floor(corners[:, [au, av]].max(axis=0) / cell).astype(np.int64)
        g = np.zeros((2 * im.n_rows + 2 * self._ax_pad, 2 * im.n_columns + 2 * self._pad, 2), dtype=np.float32)
        splat_scatterers(
            o,
            ex,
            ey,
            ez,
            push_px,
            cell,
            cell_a,
            float(self._slab_row.max()),
            self._slab_row,
            slab_env,
            self._keep_row,
            np.uint64(s.seed * 0x27D4EB2F165667C5 % 2**64),
            axis,
            lo,
            hi,
            im.n_rows,
            im.n_columns,
            im.pixel_width_m,
            im.pixel_height_m,
            im.width_m,
            gain,
            self.sigma_elev_m,
            self._elev_norm,
            self._pad,
            self._two_k,
            _ELEV_TABLE,
            self._amp,
            self._ax_pad,
            g,
        )
        return g

    def compress(self, env: np.ndarray) -> np.ndarray:
        """Log compression (module doc, 7): uint8 grey."""
        s = self.settings
        a = np.float32(255.0 / s.dynamic_range_dB)
        grey = (
            np.float32(128.0)
            + (np.float32(20.0 / np.log(10.0)) * np.log(np.maximum(env, 1e-15)) + np.float32(s.gain_dB - s.ref_dB)) * a
        )
        return np.clip(grey, 0, 255).astype(np.uint8)

    def frame(
        self,
        T_B_U: np.ndarray,
        body_offset_z_m: float = 0.0,
        contact_columns=None,
        frame_index: int = 0,
        labels: np.ndarray | None = None,
        *,
        push_m: np.ndarray | None = None,
    ) -> np.ndarray:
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


def frame_phantoms(
    record, phantom, image: ImageParams = ImageParams(), compress_jugular: bool = True, compliance=None
) -> tuple[list, np.ndarray]:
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
            alpha[k] = jugular_area_fraction(
                phantom,
                T[k],
                float(record.frame_force_U_N[k, 2]),
                span,
                float(record.frame_body_offset_z_m[k]),
                cp.face_thickness_m,
                comp,
            )
        # squeezed along the probe's push, its z_U (the stress is the probe's, in its frame)
        out.append(phantom.with_jugular_area(alpha[k], T[k][:3, 2]) if alpha[k] < 1.0 else phantom)
    return out, alpha


def simulate_record(
    record,
    settings: ImagingSettings | str = "setting1",
    phantom=None,
    image: ImageParams = ImageParams(),
    with_labels: bool = False,
    progress=None,
    push_tissue: bool | None = None,
    compress_jugular: bool = True,
):
    """B-mode images (N, n_rows, n_columns) uint8 of every frame of a ScanRecord; with
    ``with_labels`` also the ground-truth label images (N, n_rows, n_columns) uint8 (air outside
    the contact columns). ``compress_jugular``: the jugular collapses under the recorded contact
    force (:func:`frame_phantoms`), the labels with it."""
    from ..scene.sweeps import phantom_by_name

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
        push = sim.tissue_push(T_B_U[k], off)  # once per frame: the labels and the echo share it
        lab = sim.labels(T_B_U[k], off, contact[k], push_m=push)
        imgs[k] = sim.frame(T_B_U[k], off, contact[k], frame_index=k, labels=lab, push_m=push)
        if with_labels:
            labs[k] = lab
        if progress is not None:
            progress(k)
    sim.phantom = phantom
    return (imgs, labs) if with_labels else imgs


def label_record(
    record,
    phantom=None,
    image: ImageParams = ImageParams(),
    push_tissue: bool | None = None,
    compress_jugular: bool = True,
) -> np.ndarray:
    """Ground-truth label images (N, n_rows, n_columns) uint8 of a record (contact columns only),
    with the same tissue push and jugular compression as :func:`simulate_record`."""
    from ..scene.sweeps import phantom_by_name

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
