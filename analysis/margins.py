"""Gain, phase and delay margins of the sampled impedance loop.

The loop is broken at the Cartesian wrench command along z_U (``loop.loop_broken_at_force``): the
channel that carries the contact force, SISO, with the five other axes and the nullspace term
closed. The margins come from python-control (``stability_margins`` on the loop's frequency
response sampled densely up to the Nyquist frequency: the state-space of order ~28 with poles
near z = 1 makes the polynomial route ill-conditioned). The delay margin is the smallest
PM_i / ω_i over all gain crossovers (python-control reports only the crossover of the smallest
phase margin). Margins are meaningful when the loop broken there is open-loop stable; that
is reported beside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from .loop import LoopModel, discrete_closed_loop, loop_broken_at_force

__all__ = ["Margins", "loop_margins", "margins_of", "frequency_grid", "smallest_margins", "loop_frd", "crossings"]


@dataclass(frozen=True)
class Margins:
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    gain_crossover_rad_s: float
    phase_crossover_rad_s: float
    open_loop_unstable_poles: int
    closed_loop_stable: bool

    def as_dict(self) -> dict:
        return {
            "gain_margin_db": _num(self.gain_margin_db),
            "phase_margin_deg": _num(self.phase_margin_deg),
            "delay_margin_ms": _num(self.delay_margin_s * 1e3),
            "gain_crossover_rad_s": _num(self.gain_crossover_rad_s),
            "phase_crossover_rad_s": _num(self.phase_crossover_rad_s),
            "open_loop_unstable_poles": int(self.open_loop_unstable_poles),
            "closed_loop_stable": bool(self.closed_loop_stable),
        }


def _num(x: float):
    x = float(x)
    return x if np.isfinite(x) else None


def frequency_grid(dt: float, n: int = 3000, w_min: float = 1e-2) -> np.ndarray:
    return np.logspace(np.log10(w_min), np.log10(np.pi / dt) - 1e-6, n)


def loop_frd(L: control.StateSpace, w: np.ndarray) -> control.FrequencyResponseData:
    """``control.frd(L, w)`` of a discrete state-space L, its response computed as python-control
    0.10 computes it without Slycot (StateSpace.horner: per z = exp(j w dt), C (zI - A)^-1 B + D by
    numpy.linalg.solve) but with all frequencies in one batched solve: the same LAPACK call per
    matrix, so the same numbers, without the Python loop over 3000 frequencies. Falls back to
    ``control.frd`` where that loop would take its singular-matrix branch."""
    omega = np.sort(np.asarray(w, dtype=float))
    z = np.atleast_1d(np.exp(1j * omega * L.dt)).astype(complex, copy=False)
    A, B, C, D = (np.asarray(m) for m in (L.A, L.B, L.C, L.D))
    if L.isctime() or A.shape[0] < 2:
        return control.frd(L, w)
    try:
        xr = np.linalg.solve(z[:, None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B, (z.size, *B.shape)))
    except np.linalg.LinAlgError:
        return control.frd(L, w)
    resp = np.moveaxis(C @ xr + D, 0, -1)
    return control.FrequencyResponseData(np.ascontiguousarray(resp), omega, dt=L.dt)


def crossings(frd: control.FrequencyResponseData):
    """(GM, PM, w_180, wc): the gain and phase margins at every phase and gain crossover of a
    SISO FRD, as ``control.stability_margins(frd, returnall=True)`` finds them (python-control
    0.10, margins.py, its FRD branch: the interpolating cubic spline of the response, sign
    changes of angle(-L) and |L| - 1 over the grid, brentq between the grid points), without
    the stability-margin search that is not used here, and with the spline evaluated over the
    whole grid in one scipy call instead of point by point (the same fitpack evaluation)."""
    from scipy.interpolate import splev, splprep
    from scipy.optimize import brentq

    omega, fr = frd.omega, frd.frdata[0, 0, :]
    tck, _ = splprep(
        u=omega,
        x=[np.real(fr), np.imag(fr)],
        w=1.0 / (np.absolute(fr) + 0.001),
        s=0.0,
        k=3 if omega.size > 3 else omega.size - 1,
    )

    def resp(w):
        r = splev(w, tck, der=0)
        return r[0] + 1.0j * r[1]

    mod = lambda w: np.abs(resp(w)) - 1
    arg = lambda w: np.angle(-resp(w))
    widx = np.where(np.diff(np.sign(arg(omega))))[0]
    if widx.size:
        widx = widx[np.real(resp(omega[widx])) <= 0]
    w_180 = np.array([brentq(arg, omega[i], omega[i + 1]) for i in widx])
    widx = np.where(np.diff(np.sign(mod(omega))))[0]
    wc = np.array([brentq(mod, omega[i], omega[i + 1]) for i in widx])
    with np.errstate(all="ignore"):
        GM = 1.0 / np.abs(resp(w_180)) if w_180.size else np.zeros(0)
    PM = np.remainder(np.angle(resp(wc), deg=True), 360.0) - 180.0 if wc.size else np.zeros(0)
    return GM, PM, w_180, wc


def loop_margins(L: control.StateSpace, closed_loop_stable: bool, n: int = 3000) -> Margins:
    """Margins of the SISO discrete loop L (negative feedback)."""
    w = frequency_grid(L.dt, n)
    frd = loop_frd(L, w)
    # one search for the crossings: control.margin(frd) is stability_margins(frd) without
    # returnall, the same search with a selection after it (most of the analysis stage's time)
    GM, PM, w_180, wc = crossings(frd)
    gm, pm, wpc, wgc = smallest_margins((GM, PM, None, w_180, wc, None))
    pms, wgcs = PM, wc
    dm = np.inf
    for p, wc in zip(pms, wgcs):
        if np.isfinite(p) and wc > 0:
            lag = np.radians(p % 360.0)
            dm = min(dm, lag / wc)
    # python-control flags "no crossing" with inf / nan; keep those as inf (∞ margin)
    gm_db = 20 * np.log10(gm) if np.isfinite(gm) and gm > 0 else np.inf
    unstable = int(np.sum(np.abs(np.linalg.eigvals(np.asarray(L.A))) > 1.0 + 1e-9))
    return Margins(
        gain_margin_db=float(gm_db),
        phase_margin_deg=float(pm) if np.isfinite(pm) else np.inf,
        delay_margin_s=float(dm),
        gain_crossover_rad_s=float(wgc),
        phase_crossover_rad_s=float(wpc),
        open_loop_unstable_poles=unstable,
        closed_loop_stable=closed_loop_stable,
    )


def smallest_margins(all_margins) -> tuple[float, float, float, float]:
    """(gm, pm, wpc, wgc) as ``control.margin`` picks them from ``stability_margins(...,
    returnall=True)``'s arrays (python-control 0.10, margins.py): the gain margin of smallest
    |log GM| (inf when none is finite) and its phase crossover, the phase margin of smallest
    |PM| and its gain crossover (inf / nan when there is none)."""
    GM, PM, w_180, wc = (np.atleast_1d(all_margins[i]) for i in (0, 1, 3, 4))
    gm, wpc = np.inf, np.nan
    if GM.shape[0] and not np.isinf(GM).all():
        with np.errstate(all="ignore"):
            i = np.nonzero(np.abs(np.log(GM)) == np.min(np.abs(np.log(GM))))[0][0]
        gm, wpc = GM[i], w_180[i]
    pm, wgc = np.inf, np.nan
    if PM.shape[0]:
        i = np.nonzero(np.abs(PM) == np.amin(np.abs(PM)))[0][0]
        pm, wgc = PM[i], (wc[i] if wc.shape[0] else np.nan)
    return gm, pm, wpc, wgc


def margins_of(lm: LoopModel, axis: int = 2) -> Margins:
    """Margins of the loop of ``lm`` broken at the wrench command along ``axis`` (2 = z_U)."""
    cl = discrete_closed_loop(lm)
    stable = bool(np.all(np.abs(np.linalg.eigvals(np.asarray(cl.A))) < 1.0))
    return loop_margins(loop_broken_at_force(lm, axis), stable)
