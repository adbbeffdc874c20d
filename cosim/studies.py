"""Verification studies of the co-simulation (results as JSON files a report can read).

- :func:`flat_press_study`: the flat press against F = Kz k_t (δz - e)/(Kz + k_t).
- :func:`step_study`: communication step h = 0.25 ... 4 ms against h = 0.125 ms: error of the
  force trajectory, error of the mean force, the largest h within 1 % on the mean force, and the
  energy exchanged at the robot-tissue power bond as each side sees it, with its residual. The
  1 kHz controller and the plant's 0.125 ms internal step are the same for every h
  (:data:`STEP_STUDY_FIXED`), so the figures are the coupling error alone.
- :func:`calibrate`: the tissue stiffness k_t for which the four static scans' overall mean
  normal force is the paper's 6.11 N (closed-form start, then secant refinements on the runs).
  This is a FIT: robust_core.fitted registers k_t with that calibration set, and the pooled
  static mean is "calibrated" wherever it is shown, never agreement.
- :func:`predict_moving`: with nothing else changed, the moving scans' force statistics beside
  the paper's 6.63 ± 2.18 N, min 1.58 N, max 11.86 N (predictions: no moving data is fitted).

- :func:`paper_experiments`: Figs. 8 and 9 at the current defaults (the four static scans, the
  six moving runs; k_t as fitted, everything else predicted): what ``robust run`` puts beside
  the paper's numbers, each row marked "calibrated" or "predicted" (``rows``).

``robust study {flat,step,calibrate,predict,what-if,paper,all} --out DIR`` (robust_cli.cmd_study) writes
``DIR/flat_press.json``, ``DIR/step_study.json``, ``DIR/calibration.json`` (the run report reads
``static_overall_mean_force_N`` and ``moving``); :func:`load_study` reads them back.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.io.atomic import atomic_write_text
from robust_core.io.outdir import read_json
from robust_core.io.run_folder import CALIBRATION_JSON, PAPER_EXPERIMENTS_JSON, RunFolder
from robust_core.paper_values import PAPER
from robust_core.params import SimParams

from .experiments import MOVING_RUNS, STATIC_SCENARIOS
from .metrics import normal_forces, scan_force_samples
from .recorder import load_results
from .run import run_scenario
from .scenarios import get_scenario

__all__ = [
    "flat_press_study",
    "step_study",
    "bond_energy",
    "calibrate",
    "predict_moving",
    "paper_experiments",
    "load_study",
    "STATIC_SCENARIOS",
    "MOVING_RUNS",
]


def _write(out: Path, name: str, data: dict[str, Any]) -> Path:
    return atomic_write_text(out / name, json.dumps(data, indent=2, sort_keys=True, default=float))


def load_study(directory: str | Path, name: str) -> dict[str, Any]:
    """Read ``directory/<name>.json`` (name: flat_press, step_study, calibration)."""
    path = Path(directory) / f"{name}.json"
    return read_json(path, "run robust study", name=f"study {path}")


def _contact_forces(run_dir: Path) -> np.ndarray:
    """In-contact |F_zU| samples of a run's scanning window (cosim.metrics' definition)."""
    arrays, _ = load_results(run_dir)
    data = {k: v for k, v in arrays.items() if "." in k}
    n_poses = len(RunFolder(run_dir).path_csv.read_text().strip().splitlines()) - 1
    return scan_force_samples(data, n_poses)


# -- flat press -------------------------------------------------------------------------------
def flat_press_study(
    out: str | Path, registration_errors_m=(0.0, 0.005), duration_s: float | None = None, fmus=None
) -> dict[str, Any]:
    """Flat press at the static settings for each registration error e; steady force vs closed form."""
    out = Path(out)
    rows = []
    for e in registration_errors_m:
        m = run_scenario(
            "flat-press",
            out / f"flat-press-e{1e3 * e:g}mm",
            {"contact.registration_error_m": e},
            duration=duration_s,
            fmus=fmus,
        )
        rows.append(
            {
                k: m[k]
                for k in (
                    "steady_force_N",
                    "steady_force_std_N",
                    "expected_force_N",
                    "force_error_pct",
                    "Kz_N_per_m",
                    "tissue_stiffness_N_per_m",
                    "delta_z_m",
                    "registration_error_m",
                    "real_time_factor",
                )
            }
        )
    res = {"runs": rows, "max_abs_error_pct": max(abs(r["force_error_pct"]) for r in rows), "tolerance_pct": 2.0}
    _write(out, "flat_press.json", res)
    return res


# -- communication step ----------------------------------------------------------------------
def bond_energy(signals: np.ndarray, names: list[str], h: float, algorithm: str) -> dict[str, float]:
    """Energy (J) exchanged at the robot-tissue power bond, as each side sees it.

    ``signals`` (steps + 1, m) is the signal array after each step (row 0: after the initial
    exchange). Over step k the Panda holds the wrench F it was given (row k) while its probe
    moves from row k to row k + 1: W_robot = Σ F_k · Δp_k + τ_k · ½(ω_k + ω_k+1) h. The contact
    holds the twist it was given (Gauss-Seidel: the Panda's new output, row k + 1; Jacobi: row
    k) and returns F at row k + 1: W_tissue = Σ F_k+1 · [v; ω]_given h. Both are the work done
    by the tissue on the probe (negative while pressing in); an exact coupling makes them
    equal, so the residual W_robot - W_tissue is the energy the coupling created or lost.
    """
    ix = {n: i for i, n in enumerate(names)}
    cols = lambda base, n: [ix[f"{base}[{i}]"] for i in range(1, n + 1)]
    F = signals[:, cols("Contact.F", 6)]
    p = signals[:, cols("Panda.p", 3)]
    v = signals[:, cols("Panda.v", 3)]
    w = signals[:, cols("Panda.w", 3)]
    W_robot = np.sum(F[:-1, :3] * np.diff(p, axis=0)) + np.sum(F[:-1, 3:] * 0.5 * (w[:-1] + w[1:])) * h
    tw = np.hstack([v, w])
    given = tw[1:] if algorithm == "gauss-seidel" else tw[:-1]
    W_tissue = float(np.sum(F[1:] * given) * h)
    P_abs = float(np.sum(np.abs(np.sum(F[1:] * given, axis=1))) * h)
    return {
        "W_robot_J": float(W_robot),
        "W_tissue_J": W_tissue,
        "residual_J": float(W_robot - W_tissue),
        "abs_power_integral_J": P_abs,
        "residual_relative": float((W_robot - W_tissue) / P_abs) if P_abs > 0 else float("nan"),
    }


STEP_STUDY_FIXED = {"impedance.control_period_s": 1e-3, "impedance.plant_step_s": 0.125e-3}
"""What the step study holds fixed for every h: the 1 kHz controller (updated at multiples of
1 ms and held in between, whatever h) and the Panda plant's 0.125 ms internal step, so that only
the coupling (how often forces and poses are exchanged) changes."""


def step_study(
    out: str | Path,
    scenario: str = "moving-chest",
    duration_s: float = 4.0,
    steps_ms=(0.125, 0.25, 0.5, 1.0, 2.0, 4.0),
    algorithm: str = "gauss-seidel",
    fmus=None,
) -> dict[str, Any]:
    """Runs ``scenario`` for ``duration_s`` at each h; compares with the smallest h.

    The force trajectory (robot-reported |F_zU|) is compared on a common 4 ms grid (a multiple
    of every h): relative RMS error and largest absolute error. Only the coupling changes with
    h: :data:`STEP_STUDY_FIXED` keeps the controller at 1 kHz (the Panda FMU evaluates it at
    multiples of control_period and holds it, for h a multiple or a divisor of 1 ms) and the
    plant's internal step at 0.125 ms for every h. The contact FMU is algebraic in the pose
    and twist it is given, so it has no internal step of its own.
    """
    out = Path(out)
    grid = max(steps_ms) * 1e-3
    runs = {hm: _step_run(out, scenario, hm, duration_s, algorithm, grid, fmus) for hm in steps_ms}
    ref_h = min(steps_ms)
    table = [_step_row(hm, runs[hm], runs[ref_h]) for hm in steps_ms]
    within = [row["h_ms"] for row in table if row["h_ms"] != ref_h and abs(row["mean_force_error_pct"]) <= 1.0]
    ok = [hm for hm in steps_ms if hm == ref_h or hm in within]
    # the largest h such that it and every smaller h stay within 1 %
    largest = None
    for hm in sorted(steps_ms):
        if hm in ok:
            largest = hm
        else:
            break
    res = {
        "scenario": scenario,
        "duration_s": duration_s,
        "algorithm": algorithm,
        "reference_h_ms": ref_h,
        "comparison_grid_s": grid,
        "force_signal": "true |F_zU| from the contact wrench; mean force: robot-reported",
        "held_fixed": {
            **STEP_STUDY_FIXED,
            "note": "controller updated at multiples of control_period and "
            "held between (ZOH) for every h; plant integrated in substeps of plant_step for every h; "
            "only the communication step (the coupling) changes",
        },
        "table": table,
        "largest_h_within_1pct_ms": largest,
    }
    _write(out, "step_study.json", res)
    return res


def _step_run(out: Path, scenario: str, hm: float, duration_s: float, algorithm: str, grid: float, fmus) -> dict:
    """One run of the step study at h = ``hm`` ms, recorded every ``grid`` s: its forces,
    energy balance and speed."""
    h = hm * 1e-3
    values = dict(STEP_STUDY_FIXED)
    d = out / f"{scenario}-h{hm:g}ms"
    m = run_scenario(
        scenario,
        d,
        values,
        h=h,
        duration=duration_s,
        algorithm=algorithm,
        record_signals=True,
        record_interval_s=grid,
        fmus=fmus,
    )
    arrays, info = load_results(d)
    data = {k: v for k, v in arrays.items() if "." in k}
    meas, true = normal_forces(data)
    energy = bond_energy(arrays["signals"], [str(s) for s in arrays["signal_names"]], h, algorithm)
    touching = np.asarray(data["Contact.contact_fraction"]) > 0
    return {
        "t": arrays["t"],
        "F": meas,
        "F_true": true,
        "touching": touching,
        "mean_force_N": float(np.mean(meas[touching])) if touching.any() else float("nan"),
        "energy": energy,
        "wall_time_s": m["wall_time_s"],
        "real_time_factor": m["real_time_factor"],
        "control_period_s": values["impedance.control_period_s"],
        "plant_step_s": values["impedance.plant_step_s"],
    }


def _step_row(hm: float, r: dict, ref: dict) -> dict[str, Any]:
    """The step study's table row of the run ``r`` at ``hm`` ms, against the reference run."""
    n = min(len(r["t"]), len(ref["t"]))
    diff = r["F_true"][:n] - ref["F_true"][:n]
    rms_ref = float(np.sqrt(np.mean(ref["F_true"][:n] ** 2)))
    return {
        "h_ms": hm,
        "control_period_ms": 1e3 * r["control_period_s"],
        "plant_step_ms": 1e3 * r["plant_step_s"],
        "mean_force_N": r["mean_force_N"],
        "mean_force_error_pct": 100.0 * (r["mean_force_N"] - ref["mean_force_N"]) / ref["mean_force_N"],
        "force_rms_error_N": float(np.sqrt(np.mean(diff**2))),
        "force_rms_error_pct": 100.0 * float(np.sqrt(np.mean(diff**2))) / rms_ref,
        "force_max_error_N": float(np.max(np.abs(diff))),
        "W_robot_J": r["energy"]["W_robot_J"],
        "W_tissue_J": r["energy"]["W_tissue_J"],
        "energy_residual_J": r["energy"]["residual_J"],
        "energy_residual_relative": r["energy"]["residual_relative"],
        "real_time_factor": r["real_time_factor"],
    }


_RUN_KEYS = (
    "mean_force_N", "std_force_N", "min_force_N", "max_force_N", "contact_fraction", "max_tracking_error_mm",
    "sim_time_s", "real_time_factor",
)  # fmt: skip
"""The metrics.json keys a study keeps of each run (the static scans add path_completed)."""


# -- calibration -----------------------------------------------------------------------------
def _static_round(out: Path, k_t: float, tag: str, fmus=None) -> dict[str, Any]:
    per, pooled = {}, []
    for name in STATIC_SCENARIOS:
        d = out / tag / name
        m = run_scenario(name, d, {"contact.tissue_stiffness_N_per_m": k_t}, fmus=fmus)
        f = _contact_forces(d)
        pooled.append(f)
        per[name] = {k: m[k] for k in (*_RUN_KEYS, "path_completed")}
    allf = np.concatenate(pooled)
    return {
        "k_t_N_per_m": k_t,
        "surfaces": per,
        "overall_mean_force_N": float(allf.mean()),
        "overall_std_force_N": float(allf.std()),
        "n_samples": int(allf.size),
    }


def calibrate(
    out: str | Path, target_N: float | None = None, tol_N: float = 0.02, max_rounds: int = 4, fmus=None
) -> dict[str, Any]:
    """k_t so that the pooled mean |F_zU| of the four static scans is ``target_N`` (paper: 6.11 N).

    Start: the closed form F = Kz k (δz - e)/(Kz + k) with e = 0 solved for k. After each round
    of four runs, the next k comes from the closed form with an effective e fitted to the last
    round (first refinement), then from the secant through the last two rounds.
    """
    out = Path(out)
    target = PAPER["static_mean_force_N"].value if target_N is None else float(target_N)
    sc = get_scenario("static-neck")
    p = SimParams().with_values(sc.values)
    Kz, dz = p.impedance.Kc[2], p.motion.delta_z_m

    def k_for(F: float, e: float) -> float:
        den = Kz * (dz - e) - F
        if den <= 0:
            raise UserError(f"calibration: {F:.3g} N is beyond Kz (δz - e) = {Kz * (dz - e):.3g} N for any k_t")
        return F * Kz / den

    rounds = []
    k = k_for(target, 0.0)
    t0 = time.perf_counter()
    for i in range(max_rounds):
        r = _static_round(out, k, f"round{i}", fmus=fmus)
        rounds.append(r)
        m = r["overall_mean_force_N"]
        print(f"calibration round {i}: k_t = {k:.2f} N/m -> overall mean {m:.4f} N", file=sys.stderr)
        if abs(m - target) <= tol_N:
            break
        if len(rounds) == 1:
            e_eff = dz - m * (Kz + k) / (Kz * k)
            k = k_for(target, e_eff)
        else:
            (k1, m1), (k2, m2) = [(q["k_t_N_per_m"], q["overall_mean_force_N"]) for q in rounds[-2:]]
            k = k2 + (target - m2) * (k2 - k1) / (m2 - m1) if m2 != m1 else k2
    best = min(rounds, key=lambda q: abs(q["overall_mean_force_N"] - target))
    res = {
        "target_static_mean_force_N": target,
        "tissue_stiffness_N_per_m": best["k_t_N_per_m"],
        "static_overall_mean_force_N": best["overall_mean_force_N"],
        "static_overall_std_force_N": best["overall_std_force_N"],
        "static_surfaces": best["surfaces"],
        "rounds": rounds,
        "wall_time_s": time.perf_counter() - t0,
        "method": "closed form F = Kz k (δz - e)/(Kz + k) with e = 0, then e fitted to the first round, then secant",
        "paper": {
            "static_mean_force_N": target,
            "static_std_force_N": PAPER["static_mean_force_N"].spread,
            "static_surface_range_N": [
                PAPER["static_surface_mean_force_range_N"].low,
                PAPER["static_surface_mean_force_range_N"].high,
            ],
        },
    }
    _keep_predictions(out / CALIBRATION_JSON, res)
    _write(out, CALIBRATION_JSON, res)
    return res


def _keep_predictions(prev: Path, res: dict[str, Any]) -> None:
    """Into ``res``, the predictions of an earlier calibration.json at ``prev`` that used this k_t."""
    if prev.is_file():  # keep a prediction made earlier only if it used this k_t
        old = json.loads(prev.read_text())
        # params.py holds k_t rounded to 1 N/m; a prediction made with that value still belongs
        for key in ("moving", "moving_what_if"):
            runs = old.get(key, {})
            k_old = runs.get("k_t_N_per_m") if key == "moving" else next(iter(runs.values()), {}).get("k_t_N_per_m")
            if k_old is not None and abs(k_old - res["tissue_stiffness_N_per_m"]) <= 0.5:
                res[key] = runs


def _moving_runs(
    out: Path, fmus=None, values: dict[str, Any] | None = None, label: str | None = None
) -> dict[str, Any]:
    """The six moving runs of MOVING_RUNS with the current defaults (+ ``values``), pooled."""
    pooled, runs = [], []
    k_t = SimParams().contact.tissue_stiffness_N_per_m
    for name, phase in MOVING_RUNS:
        d = out / ("moving" if values is None else f"moving-{label}") / f"{name}-phase{phase:.2f}"
        m = run_scenario(name, d, {"contact.motion_phase_rad": phase, **(values or {})}, fmus=fmus)
        f = _contact_forces(d)
        pooled.append(f)
        runs.append(
            {
                "scenario": name,
                "phase_rad": phase,
                **{k: m[k] for k in _RUN_KEYS},
            }
        )
    allf = np.concatenate(pooled)
    moving = {
        "k_t_N_per_m": k_t,
        "mean_force_N": float(allf.mean()),
        "std_force_N": float(allf.std()),
        "min_force_N": float(allf.min()),
        "max_force_N": float(allf.max()),
        "runs": runs,
        "paper": {
            "mean_force_N": PAPER["moving_mean_force_N"].value,
            "std_force_N": PAPER["moving_mean_force_N"].spread,
            "min_force_N": PAPER["moving_min_force_N"].value,
            "max_force_N": PAPER["moving_max_force_N"].value,
        },
    }
    per = {}
    for r in runs:
        per.setdefault(r["scenario"], []).append(r["mean_force_N"])
    moving["per_surface_mean_force_N"] = {k: float(np.mean(v)) for k, v in per.items()}
    moving["contact_fraction"] = float(np.mean([r["contact_fraction"] for r in runs]))
    return moving


def predict_moving(
    out: str | Path, fmus=None, values: dict[str, Any] | None = None, label: str | None = None
) -> dict[str, Any]:
    """The six moving runs with the current defaults (after calibration nothing else changed);
    pooled in-contact |F_zU| statistics beside the paper's. Merged into calibration.json as
    ``moving``; with ``values`` (a what-if, e.g. {"impedance.damping": "critical"}) it goes to
    ``moving_what_if[label]`` instead and is not the prediction."""
    out = Path(out)
    moving = _moving_runs(out, fmus, values, label)
    path = out / CALIBRATION_JSON
    res = json.loads(path.read_text()) if path.is_file() else {}
    if values is None:
        res["moving"] = moving
    else:
        moving["values"] = values
        res.setdefault("moving_what_if", {})[label or "what-if"] = moving
    _write(out, CALIBRATION_JSON, res)
    return moving


def paper_experiments(out: str | Path, fmus=None) -> dict[str, Any]:
    """Figs. 8 and 9 with the current defaults: the four static scans and the six moving runs,
    pooled as the paper pools them; ``out/paper_experiments.json`` (the run report puts it beside
    the paper's numbers). ``rows``: each statistic beside the paper's, "calibrated" (k_t was fitted
    to it: not agreement) or "predicted"; ``fitted``: robust_core.fitted's registry."""
    from robust_core.fitted import FITTED

    from .validation import paper_experiment_rows

    out = Path(out)
    k_t = SimParams().contact.tissue_stiffness_N_per_m
    static = _static_round(out, k_t, "static", fmus=fmus)
    res = {
        "tissue_stiffness_N_per_m": k_t,
        "static_overall_mean_force_N": static["overall_mean_force_N"],
        "static_overall_std_force_N": static["overall_std_force_N"],
        "static_surfaces": static["surfaces"],
        "moving": _moving_runs(out, fmus),
    }
    res["rows"] = paper_experiment_rows(res)
    res["fitted"] = [f.as_dict() for f in FITTED]
    _write(out, PAPER_EXPERIMENTS_JSON, res)
    return res
