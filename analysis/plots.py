"""The figures of ``robust analyse`` (matplotlib, Agg): Bode, pole maps, force maps, feasible region.

Each function draws from plain inputs and writes one PNG atomically; mm and N at this edge.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from robust_core.io.atomic import atomic_write_bytes

from .design import DesignSpec, feasible_map
from .margins import frequency_grid

__all__ = [
    "save_fig",
    "plot_bode",
    "plot_poles",
    "plot_force_maps",
    "plot_moving",
    "plot_feasible",
    "plot_margins_vs_tissue",
    "frequency_response",
]


def save_fig(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def frequency_response(sys, w: np.ndarray) -> np.ndarray:
    """Complex response of a SISO state-space system at ω (rad/s); z = e^{jωT} when discrete."""
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    pts = np.exp(1j * w * sys.dt) if sys.dt else 1j * w
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(p * np.eye(n) - A, B) + D).item() for p in pts])


def plot_bode(loops: dict, path: Path) -> Path:
    """loops: label -> discrete SISO loop transfer."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for label, L in loops.items():
        w = frequency_grid(L.dt, 800)
        H = frequency_response(L, w)
        a1.semilogx(w, 20 * np.log10(np.abs(H)), label=label)
        a2.semilogx(w, np.degrees(np.unwrap(np.angle(H))), label=label)
    a1.axhline(0, color="k", lw=0.6)
    a2.axhline(-180, color="k", lw=0.6)
    a1.set_ylabel("|L| (dB)")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("ω (rad/s)")
    a1.set_title("Loop broken at the z_U force command (1 kHz, ZOH, one-cycle delay)")
    a1.legend(fontsize=7)
    a1.grid(True, which="both", lw=0.3)
    a2.grid(True, which="both", lw=0.3)
    return save_fig(fig, path)


def plot_poles(modes: dict, dt: float, path: Path) -> Path:
    """modes: label -> AxisModes (continuous) and label+' sampled' -> AxisModes (discrete)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for label, m in modes.items():
        s = m.all_eigenvalues
        if m.discrete:
            z = np.exp(s * dt)
            a2.plot(z.real, z.imag, "x" if "eq8" in label else "o", mfc="none", label=label)
        else:
            a1.plot(s.real, s.imag, "x" if "eq8" in label else "o", mfc="none", label=label)
    a1.set_xscale("symlog", linthresh=10)
    a1.set_xlabel("Re s (rad/s)")
    a1.set_ylabel("Im s (rad/s)")
    a1.set_title("Closed-loop poles, continuous controller")
    t = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(t), np.sin(t), "k", lw=0.6)
    a2.set_aspect("equal")
    a2.set_title("Sampled loop (1 kHz, one-cycle delay), z-plane")
    for a in (a1, a2):
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    return save_fig(fig, path)


def plot_force_maps(force: dict, paper_band: tuple[float, float], path: Path) -> Path:
    c = force["curves"]
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    dz = np.asarray(c["delta_z_m"]) * 1e3
    ax[0].plot(dz, c["F_eq9_vs_delta_z"], label="eq. (9), rigid")
    ax[0].plot(dz, c["F_kv_vs_delta_z"], label="series Kelvin-Voigt")
    ax[0].plot(dz, c["F_hc_vs_delta_z"], label="series Hunt-Crossley")
    ax[0].set_xlabel("δz (mm)")
    ee = np.asarray(c["e_m"]) * 1e3
    ax[1].plot(ee, c["F_eq9_vs_e"], label="eq. (9)")
    ax[1].plot(ee, c["F_kv_vs_e"], label="series KV")
    ax[1].set_xlabel("registration error e (mm)")
    ax[2].semilogx(c["k_t_N_per_m"], c["F_kv_vs_k_t"], label="series KV")
    ax[2].axvline(force["k_t_N_per_m"], color="gray", ls=":", label="calibrated k_t")
    ax[2].set_xlabel("tissue stiffness k_t (N/m)")
    for a in ax:
        a.axhspan(*paper_band, color="tab:green", alpha=0.15, label=f"paper {paper_band[0]:.2f}-{paper_band[1]:.2f} N")
        a.set_ylabel("steady force F_zU (N)")
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"Static settings: Kz = {force['Kz_N_per_m']:.0f} N/m, δz = {force['delta_z_m'] * 1e3:.0f} mm")
    return save_fig(fig, path)


def plot_moving(moving: dict, paper: dict, period_s: float, path: Path) -> Path:
    t = np.linspace(0, 22.0, 2000)
    fig, ax = plt.subplots(figsize=(8, 4))
    for region, m in moving.items():
        F = m["mean_force_N"] + m["amplitude_N"] * np.sin(2 * np.pi * t / period_s + np.radians(m["phase_deg"]))
        ax.plot(t, F, label=f"{region}: {m['mean_force_N']:.2f} ± {m['amplitude_N']:.2f} N (std {m['std_N']:.2f})")
    mv = paper["moving_mean_force_N"]
    ax.axhline(mv["value"], color="k", ls="--", lw=0.8, label=f"paper mean {mv['value']} ± {mv['spread']} N")
    ax.axhspan(mv["value"] - mv["spread"], mv["value"] + mv["spread"], color="k", alpha=0.08)
    ax.axhline(
        paper["moving_min_force_N"]["value"],
        color="tab:red",
        ls=":",
        label=f"paper min {paper['moving_min_force_N']['value']} N",
    )
    ax.axhline(
        paper["moving_max_force_N"]["value"],
        color="tab:purple",
        ls=":",
        label=f"paper max {paper['moving_max_force_N']['value']} N",
    )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("F_zU (N)")
    ax.set_title("Moving body, 25 mm / 3 s, Kz = 100 N/m, δz = 80 mm (linear prediction)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    return save_fig(fig, path)


def plot_feasible(spec: DesignSpec, optimum: dict, paper: dict, path: Path) -> Path:
    Kz = np.geomspace(spec.Kz_bounds_N_per_m[0], min(spec.Kz_bounds_N_per_m[1], 1000.0), 90)
    dz = np.linspace(spec.delta_z_bounds_m[0], spec.delta_z_bounds_m[1], 90)
    ok = feasible_map(spec, Kz, dz)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.contourf(Kz, dz * 1e3, ok.astype(float), levels=[-0.5, 0.5, 1.5], colors=["#f3f3f3", "#9fd89f"])
    ax.set_xscale("log")
    ax.plot(
        optimum["Kz_N_per_m"],
        optimum["delta_z_m"] * 1e3,
        "r*",
        ms=14,
        label=f"optimum Kz={optimum['Kz_N_per_m']:.0f} N/m, δz={optimum['delta_z_m'] * 1e3:.0f} mm, "
        f"d_z={optimum['d_z_N_s_per_m']:.0f} N s/m",
    )
    for name, p in paper.items():
        ax.plot(
            p["Kz_N_per_m"],
            p["delta_z_m"] * 1e3,
            "ks" if "static" in name else "k^",
            label=f"paper {name}: {'feasible' if p['feasible'] else 'outside'}",
        )
    lo, hi = spec.force_band_N
    ax.set_title(
        f"Feasible (green): F in {lo:g}-{hi:g} N for k_t {spec.tissue_stiffness_range_N_per_m[0]:g}-"
        f"{spec.tissue_stiffness_range_N_per_m[1]:g} N/m, e ±{spec.registration_error_m * 1e3:g} mm,\n"
        f"motion {spec.motion_amplitude_m * 1e3:g} mm/{spec.motion_period_s:g} s, PM ≥ "
        f"{spec.phase_margin_min_deg:g}°, ζ ≥ {spec.zeta_min:g} (best d_z per cell)",
        fontsize=8,
    )
    ax.set_xlabel("Kz (N/m)")
    ax.set_ylabel("δz (mm)")
    ax.legend(fontsize=7, loc="lower right")
    return save_fig(fig, path)


def plot_margins_vs_tissue(rows: list[dict], path: Path) -> Path:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    keys = sorted({(r["setting"], r["damping"]) for r in rows})
    for setting, damping in keys:
        rr = [r for r in rows if r["setting"] == setting and r["damping"] == damping and r["tissue_N_per_m"]]
        k = [r["tissue_N_per_m"] for r in rr]
        style = "-" if damping == "critical" else "--"
        lab = f"{setting}, {damping}" + ("" if all(r["closed_loop_stable"] for r in rr) else " (sampled loop unstable)")
        a1.semilogx(k, [r["phase_margin_deg"] for r in rr], style, marker="o", label=lab)
        a2.semilogx(k, [r["delay_margin_ms"] for r in rr], style, marker="o", label=lab)
    a1.axhline(45, color="k", lw=0.6)
    a1.set_ylabel("phase margin (deg)")
    a2.set_ylabel("delay margin (ms)")
    for a in (a1, a2):
        a.set_xlabel("tissue stiffness k_t (N/m)")
        a.grid(True, which="both", lw=0.3)
        a.legend(fontsize=7)
    return save_fig(fig, path)
