"""Body motion as data: a vertical displacement profile dz(t) of the whole body (m, + = up, t = 0
at the run's start) and the motion file the PhantomContact FMU loads (parameter ``motion_file``).

Profiles:

- a table (t_s, dz_m), linear between rows (the FMU's skin velocity is the segment's slope);
  before the first row the first dz holds; after the last the last dz holds or, ``periodic``,
  the table repeats with period t_last - t_first (its last dz must equal its first);
- the respiratory model of Lujan et al., Med. Phys. 26 (1999) 715, eq. (1):
  z(t) = z0 - b cos^{2n}(pi t / tau - phi), sampled as a periodic table (:func:`lujan_table`);
- a piecewise-linear profile from control points (:func:`piecewise_linear_table`), the form a
  falsification searches over.

The sine of the paper's moving-body experiment, o(t) = A sin(2 pi t / T + phase), is not a
table: it stays the FMU's built-in motion (contact.motion_amplitude_m, _period_s, _phase_rad).

Motion file (text, what :func:`write_motion_file` writes and models/fmu_src/PhantomContact reads):
the line ``ROBUST-MOTION 1 periodic=0`` (or ``=1``), the header ``t_s,dz_m``, then one row
``t,dz`` per sample in Python's shortest round-trip form (a double read back bit for bit).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..io.atomic import atomic_write_text

__all__ = [
    "MotionTable",
    "read_profile_csv",
    "lujan_table",
    "piecewise_linear_table",
    "sine_table",
    "write_motion_file",
    "write_profile_csv",
    "MOTION_MAGIC",
    "MAX_MOTION_ROWS",
    "LUJAN_SAMPLE_S",
]

MOTION_MAGIC = "ROBUST-MOTION 1"
MAX_MOTION_ROWS = 1_000_000
"""Most rows of a motion profile (the FMU refuses more; 16 MB of doubles)."""
LUJAN_SAMPLE_S = 1e-3
"""Sampling step of a parametric profile (s): the master's 1 ms step, so the FMU's linear
interpolation error is below b (2 n pi / tau)^2 dt^2 / 8, 4e-8 m for b = 25 mm, n = 3, tau = 3 s."""
PERIODIC_CLOSE_M = 1e-6
"""A periodic table's last dz must equal its first within this (m): the cycle closes. Assumption:
1 µm, a thousandth of the camera's depth noise, so a closed cycle written with rounding passes
and a cycle that jumps (the skin teleporting at each repeat) does not."""


@dataclass(frozen=True)
class MotionTable:
    """dz(t) as rows (t_s strictly increasing, dz_m), and whether it repeats."""

    t_s: tuple[float, ...]
    dz_m: tuple[float, ...]
    periodic: bool
    source: str = ""
    """Where it came from (a CSV path, a model), for messages and records."""

    def __call__(self, t) -> np.ndarray:
        """dz (m) at times t (s), as the FMU computes it."""
        t = np.asarray(t, dtype=float)
        ts, dz = np.asarray(self.t_s), np.asarray(self.dz_m)
        if self.periodic:
            t = ts[0] + np.mod(t - ts[0], ts[-1] - ts[0])
        return np.interp(t, ts, dz)


def _check(t: np.ndarray, dz: np.ndarray, periodic: bool, what: str, lines: list[int] | None = None) -> None:
    """UserError naming ``what`` and the row (``lines``: each row's line in its file) of the first
    problem: too few or too many rows, NaN, time not increasing, a periodic cycle not closed."""
    at = (lambda k: f"line {lines[k]}") if lines else (lambda k: f"row {k + 1}")
    if len(t) < 2:
        raise UserError(f"{what}: needs at least 2 rows, has {len(t)}")
    if len(t) > MAX_MOTION_ROWS:
        raise UserError(f"{what}: {len(t)} rows, more than {MAX_MOTION_ROWS} (MAX_MOTION_ROWS)")
    bad = np.flatnonzero(~(np.isfinite(t) & np.isfinite(dz)))
    if bad.size:
        raise UserError(f"{what}: {at(bad[0])} holds NaN or infinity")
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        k = step[0]
        raise UserError(f"{what}: time is not increasing at {at(k + 1)} (t = {t[k + 1]:g} s after {t[k]:g} s)")
    if periodic and abs(dz[-1] - dz[0]) > PERIODIC_CLOSE_M:
        raise UserError(
            f"{what}: periodic, but its last dz ({dz[-1]:g} m) is not its first ({dz[0]:g} m); "
            "end the cycle with a row at t_first + period holding the first dz"
        )


def read_profile_csv(path: str | os.PathLike, periodic: bool) -> MotionTable:
    """A profile CSV with the header ``t_s,dz_m``; UserError naming the file and the row."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"body motion profile {p}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    rows = [(no, ln) for no, ln in enumerate(lines, start=1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows or [c.strip() for c in rows[0][1].split(",")] != ["t_s", "dz_m"]:
        raise UserError(f"body motion profile {p}: the first line must be the header 't_s,dz_m'")
    t, dz, where = [], [], []
    for no, ln in rows[1:]:
        cells = ln.split(",")
        try:
            if len(cells) != 2:
                raise ValueError
            t.append(float(cells[0]))
            dz.append(float(cells[1]))
            where.append(no)
        except ValueError:
            raise UserError(
                f"body motion profile {p}:{no}: expected two numbers 't_s,dz_m', got {ln.strip()!r}"
            ) from None
    t_a, dz_a = np.array(t), np.array(dz)
    _check(t_a, dz_a, periodic, f"body motion profile {p}", where)
    return MotionTable(tuple(t_a.tolist()), tuple(dz_a.tolist()), periodic, str(p))


def lujan_table(b_m: float, n: int, tau_s: float, phase_rad: float = 0.0, z0_m: float = 0.0) -> MotionTable:
    """Lujan et al. (1999) eq. (1), z(t) = z0 - b cos^{2n}(pi t / tau - phi), sampled every
    :data:`LUJAN_SAMPLE_S` over one period tau (periodic)."""
    for name, v in (("b_m", b_m), ("tau_s", tau_s), ("phase_rad", phase_rad), ("z0_m", z0_m)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise UserError(f"body motion lujan: {name} must be a finite number, got {v!r}")
    if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 20):
        raise UserError(f"body motion lujan: n must be a whole number 1..20 (Lujan et al. use 1-3), got {n!r}")
    if not tau_s > 0:
        raise UserError(f"body motion lujan: tau_s must be > 0 s, got {tau_s:g}")
    k = max(2, int(math.ceil(tau_s / LUJAN_SAMPLE_S)))
    t = np.linspace(0.0, tau_s, k + 1)
    dz = z0_m - b_m * np.cos(np.pi * t / tau_s - phase_rad) ** (2 * n)
    dz[-1] = dz[0]  # cos^{2n} has period tau: close the cycle exactly
    return MotionTable(
        tuple(t.tolist()),
        tuple(dz.tolist()),
        True,
        f"lujan(b_m={b_m:g}, n={n}, tau_s={tau_s:g}, phase_rad={phase_rad:g}, z0_m={z0_m:g})",
    )


def sine_table(amplitude_m: float, period_s: float, phase_rad: float = 0.0, dt_s: float = 0.01) -> MotionTable:
    """The built-in sine A sin(2 pi t / T + phase) sampled every ``dt_s`` over one period (periodic)."""
    k = max(2, int(round(period_s / dt_s)))
    t = np.linspace(0.0, period_s, k + 1)
    dz = amplitude_m * np.sin(2 * np.pi * t / period_s + phase_rad)
    dz[-1] = dz[0]
    return MotionTable(tuple(t.tolist()), tuple(dz.tolist()), True, f"sine(A={amplitude_m:g}, T={period_s:g})")


def piecewise_linear_table(
    t_s, dz_m, *, max_abs_m: float | None = None, max_rate_m_per_s: float | None = None, periodic: bool = False
) -> MotionTable:
    """A profile through control points (t_s increasing, dz_m), linear between them: the body
    motion a falsification searches over. ``max_abs_m``, ``max_rate_m_per_s``: the signal's
    bounds (|dz| and |d dz/dt|), checked; UserError naming the first point outside them."""
    t, dz = np.asarray(t_s, dtype=float).ravel(), np.asarray(dz_m, dtype=float).ravel()
    if t.shape != dz.shape:
        raise UserError(f"piecewise-linear motion: {t.size} times but {dz.size} displacements")
    _check(t, dz, periodic, "piecewise-linear motion")
    if max_abs_m is not None and np.any(np.abs(dz) > max_abs_m * (1 + 1e-12)):
        k = int(np.argmax(np.abs(dz)))
        raise UserError(f"piecewise-linear motion: |dz| = {abs(dz[k]):g} m at t = {t[k]:g} s exceeds {max_abs_m:g} m")
    if max_rate_m_per_s is not None:
        rate = np.abs(np.diff(dz) / np.diff(t))
        if np.any(rate > max_rate_m_per_s * (1 + 1e-12)):
            k = int(np.argmax(rate))
            raise UserError(
                f"piecewise-linear motion: rate {rate[k]:g} m/s between t = {t[k]:g} and {t[k + 1]:g} s "
                f"exceeds {max_rate_m_per_s:g} m/s"
            )
    return MotionTable(tuple(t.tolist()), tuple(dz.tolist()), periodic, "piecewise-linear")


def write_motion_file(path: str | os.PathLike, table: MotionTable) -> Path:
    """Write ``table`` as the motion file the PhantomContact FMU loads (module docstring);
    atomically, so a reader never sees half a file."""
    t, dz = np.asarray(table.t_s, float), np.asarray(table.dz_m, float)
    _check(t, dz, table.periodic, f"motion file {path}")
    body = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), dz.tolist()))
    text = f"{MOTION_MAGIC} periodic={int(bool(table.periodic))}\nt_s,dz_m\n{body}\n"
    p = Path(path)
    atomic_write_text(p, text)
    return p


def write_profile_csv(path: str | os.PathLike, table: MotionTable) -> Path:
    """Write ``table`` as a scenario's ``profile_csv`` (header ``t_s,dz_m``, :func:`read_profile_csv`
    reads it back bit for bit); atomically."""
    t, dz = np.asarray(table.t_s, float), np.asarray(table.dz_m, float)
    _check(t, dz, table.periodic, f"profile {path}")
    p = Path(path)
    atomic_write_text(p, "t_s,dz_m\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), dz.tolist())))
    return p
