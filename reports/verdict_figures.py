"""The verdict report's figures, per requirement: the signals over time with their bounds and
ρ(t) beneath (nominal run, worst Monte Carlo sample, counterexample), the distribution of ρ over
the Monte Carlo samples, and the Sobol indices with their confidence intervals. Lengths in mm."""

from __future__ import annotations

import numpy as np

from . import fmt
from .document import Figure, figure_from_matplotlib
from .verdict_traces import RequirementTrace, bounds, violation_spans

__all__ = ["trace_figure", "rho_histogram", "sobol_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trace_figure(name: str, formula: str, unit: str, runs: list[tuple[str, RequirementTrace]]) -> Figure:
    """One column per run (label, trace): the formula's signals with their bounds (dashed red) on
    top, ρ(t) beneath; the violation windows shaded red in both, the formula's window between
    dotted lines."""
    from verify.signals import SIGNALS

    plt = _plt()
    lines = bounds(formula)
    fig, axes = plt.subplots(2, len(runs), figsize=(3.9 * len(runs) + 0.6, 4.8), sharex="col", squeeze=False)
    for j, (label, rt) in enumerate(runs):
        top, bottom = axes[0, j], axes[1, j]
        units = set()
        for s, values in rt.signals.items():
            su = SIGNALS[s].unit
            units.add(fmt.display_unit(su))
            scale = fmt.display_scale(su)
            top.plot(rt.t_s, scale * values, lw=0.9, label=s)
            if su == "bool":  # verify.signals: +1 while the face touches, -1 otherwise
                top.set_yticks([-1, 1], ["no contact (-1)", "contact (+1)"], fontsize=7)
            for op, c in lines.get(s, []):
                top.axhline(scale * c, color="tab:red", ls="--", lw=0.9, label=f"{s} {op} {fmt.sig(scale * c)}")
        rscale = fmt.display_scale(unit)
        bottom.plot(rt.t_s, rscale * rt.rho_t, color="k", lw=0.9, label="ρ(t)")
        bottom.axhline(0.0, color="tab:red", lw=0.8)
        spans = violation_spans(rt)
        for ax in (top, bottom):
            for a, b in spans:
                ax.axvspan(a, b, color="tab:red", alpha=0.18, lw=0)
            if rt.outer_always and rt.window != (0, len(rt.t_s) - 1):
                for i in rt.window:
                    ax.axvline(rt.t_s[i], color="0.4", ls=":", lw=0.9)
            ax.grid(alpha=0.3)
        verdict = "violated" if rt.rho < 0 else "holds"
        top.set_title(f"{label}\nρ = {fmt.quantity(rt.rho, unit)} ({verdict})", fontsize=9)
        top.set_ylabel(f"signal ({', '.join(sorted(units))})")
        bottom.set_ylabel(f"ρ(t) ({fmt.display_unit(unit)})")
        top.set_xlabel("time (s)", fontsize=8)
        bottom.set_xlabel("time (s)")
        top.legend(loc="best", fontsize=7)
    if any(violation_spans(rt) for _, rt in runs):
        axes[1, 0].axvspan(0, 0, color="tab:red", alpha=0.18, label="violated")
    axes[1, 0].legend(loc="best", fontsize=7)
    fig.suptitle(f"{name}: {formula}", fontsize=10)
    fig.tight_layout()
    shown = "; ".join(label.split("\n")[0] for label, _ in runs)
    return figure_from_matplotlib(
        fig,
        f"{name}: signals and bounds (top), ρ(t) (bottom) of {shown}; red "
        "shading: samples where ρ(t) < 0 inside the formula's window (dotted)",
    )


def rho_histogram(
    name: str, rhos: list[float], unit: str, rho_nominal: float | None, n_inf: int, n_failed: int
) -> Figure:
    """Histogram of the finite ρ of the Monte Carlo samples, the threshold ρ = 0 and the nominal ρ."""
    plt = _plt()
    scale = fmt.display_scale(unit)
    du = fmt.display_unit(unit)
    fig, ax = plt.subplots(figsize=(5.2, 2.9))
    vals = np.asarray(rhos, dtype=float) * scale
    if vals.size:
        ax.hist(vals, bins=min(30, max(5, vals.size // 4)), color="tab:blue", alpha=0.85, label="samples")
    ax.axvline(0.0, color="tab:red", lw=1.2, label="threshold ρ = 0 (left: violated)")
    nominal = fmt.as_number(rho_nominal)
    if nominal is not None and np.isfinite(nominal):
        ax.axvline(scale * nominal, color="k", ls="--", lw=1.0, label=f"nominal ρ = {fmt.quantity(nominal, unit)}")
    ax.set_xlabel(f"ρ ({du})")
    ax.set_ylabel("number of samples")
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(f"{name}: ρ over {vals.size + n_inf + n_failed} Monte Carlo samples", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    extra = []
    if n_inf:
        extra.append(f"{n_inf} with ρ = ∞ not drawn")
    if n_failed:
        extra.append(f"{n_failed} failed runs (counted as violations) not drawn")
    return figure_from_matplotlib(
        fig,
        f"{name}: distribution of ρ over the Monte Carlo samples" + (f" ({'; '.join(extra)})" if extra else ""),
        0.7,
    )


def sobol_figure(name: str, r: dict) -> Figure | None:
    """First-order and total Sobol indices of ρ per parameter with their 95 % confidence
    half-widths (SALib's ``S1_conf``/``ST_conf``) as error bars."""
    first, total = r.get("sobol_first") or {}, r.get("sobol_total") or {}
    if not total:
        return None
    plt = _plt()
    keys = list(total)
    fc, tc = r.get("sobol_first_conf") or {}, r.get("sobol_total_conf") or {}
    y = np.arange(len(keys))
    fig, ax = plt.subplots(figsize=(6.0, 0.9 + 0.55 * len(keys)))

    def num(d, k):
        v = fmt.as_number(d.get(k))
        return np.nan if v is None else v

    ax.barh(
        y - 0.18,
        [num(first, k) for k in keys],
        0.34,
        xerr=[num(fc, k) for k in keys],
        color="tab:blue",
        capsize=3,
        label="first order S1",
    )
    ax.barh(
        y + 0.18,
        [num(total, k) for k in keys],
        0.34,
        xerr=[num(tc, k) for k in keys],
        color="tab:orange",
        capsize=3,
        label="total ST",
    )
    ax.set_yticks(y, keys, fontsize=8)
    ax.set_ylabel("uncertain parameter")
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("Sobol index of ρ (share of its variance; bars: 95 % confidence)")
    ax.set_title(f"{name}: sensitivity of ρ", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return figure_from_matplotlib(fig, f"{name}: Sobol indices of ρ with their 95 % intervals", 0.75)
