"""Monte Carlo validation of the paper's experiments (issue 11, items 2-4 and 6): the evaluator
of the validation spec (verify/specs/paper_validation.toml), which the verify engine runs
(:func:`run_sets`, :func:`judge_sets`) and whose rows it decides (verify.agreement) before
:func:`write_validation` writes them.

Each Monte Carlo sample i draws the uncertain parameters of ``robust_core.uncertainty.UNCERTAIN``
(sample-scoped ones once, run-scoped ones per run) and runs the paper's ten scans with them: the
four static scans of Fig. 8 and the six moving runs of Fig. 9 (4 chest, 2 neck). From each
sample's runs come the statistics of the paper's Section III (pooled as the paper pools them);
over the samples, each statistic's median and 5-95 % band is set beside the paper's value.
The positioning accuracy of Fig. 7 (``robust_core.accuracy``, 20 shafts) is drawn per sample too.

The scans go through the sweep engine (``cosim.sweep.run_points``), one point list per
experiment, so they run on local worker processes or a Dask cluster. What is reused across
samples: the camera capture of the default phantom and the planned paths (none of the sampled
parameters changes the camera, the phantom's shape or the planner: the registration error moves
the true skin against the registered one inside the contact FMU, the plan stays), the start
posture per scenario (computed from the path and the tool, neither sampled), the built FMUs and
the warm per-process caches of the forked workers. The camera's depth noise therefore enters only
through e: plans from three noise seeds of the capture differ by at most 1.3 deg in normal and
by 1.9 mm along it (clavicle and chest; measured 2026-12-15 on the four scan regions), the part
along the normal being what e (sd 1.5 mm) covers, and a 1.3 deg tilt changes the normal force
by < 0.03 %. Branches that change only what the robot reports (robust_core.params.OBSERVATION_BRANCH_KEYS:
where the friction residual sits against the torque sensors, whether the wrench was zeroed)
share their co-simulations: nothing the plant, the contact or the motion generator reads depends on
them, PandaImpedance reports the z force of every such combination from one run (F_zU_obs, bit
for bit what a run with the parameter set reports, tests/test_observation_branches.py), and a
configuration that differs from an earlier one only there reads that one's runs
(``Config.runs_of``, ``timing[].runs_of``). Not reused: the approach (cosim.branch can branch runs from a saved FMU state of a shared
approach, but the sampled friction, sensor and tool-model errors and the tissue act from the first
tick, so each sample's approach differs). Per point the big regenerable files
(``system.ssp``, ``surface.bin``, ``record.npz``) are deleted once its metrics are in; the 20 Hz
results stay (they give Figs. 8 and 9's bands).

Unknowns kept apart (issue 21): only the *aleatory* entries of the table are drawn. Each
evaluated combination of *branch* values (a modelling choice the sources do not settle) is a run
set of its own ("branch"), with every *epistemic* entry at its nominal value; its rows are that
branch's bands. The envelope is a p-box over the branches and over corners of the epistemic box,
each run with ``corner_samples`` aleatory samples in every evaluated branch; the envelope's band
is the lowest 5 % and the highest 95 % quantile over all of them. The corners are chosen by
``corner_design``: "screened" (the validation spec's) runs every epistemic input at either end
of its interval with ``screen_samples`` samples (common random numbers: the effect of an input
is a mean of paired differences), then, per branch and statistic, the vertex that raises it and
the one that lowers it (each input whose effect exceeds 2 standard errors at the end its sign
points to, the others at nominal: the vertex method, exact for effects monotone in each input;
interactions are not searched), at most ``corners`` of them (the ones serving the most targets;
the rest listed as dropped); "sobol" takes ``corners`` points of a scrambled Sobol sequence
rounded to the intervals' ends (a balanced two-level design). A corner's band comes through the
nominal set it is paired with (robust_core.cv_band: control variates), as its few samples alone
cannot bound a 5 % or 95 % quantile; the screening's sets stay out of the bands. A row is "inside" when the paper's value is
inside the band of every plausible evaluated branch, that branch's epistemic corners included
(``inside_branches`` says in which). Sharpness: ``width_rel`` = band width / paper value, and the
interval score of the 5-95 % band (alpha = 0.1) beside the baseline's, the naive baseline being
the envelope (every uncertain input over its whole range, branches pooled).

Statistics as the paper's (``DEFINITIONS``): in-contact 20 Hz samples of each run's
scanning window, pooled over the runs of a kind. A sample in which a run of a kind loses contact
(any 20 Hz sample of its scanning window out of contact) is a contact-loss outcome of that kind:
it is counted, with its probability and Clopper-Pearson interval, and left out of that kind's
statistics (the paper's runs kept contact throughout, Sec. III) instead of entering as a 0 N minimum.

Output, in ``out``: ``validation.json`` (rows, fitted, uncertain, budget, failures),
``bands.npz`` (Figs. 8-9: per-time 5/50/95 % of force and probe height), ``runs/<experiment>/``
(the sweep folders of the default branch at the epistemic nominal), ``nominal/<experiment>/``
(every parameter at its default) and ``configs/<name>/runs/<experiment>/`` (the other branches
and the epistemic corners).
"""

from __future__ import annotations

import copy
import dataclasses
import io
import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.fitted import FITTED, is_calibrated
from robust_core.io.atomic import atomic_write_bytes, atomic_write_text
from robust_core.io.run_folder import (
    RECORD_NPZ,
    SURFACE_BIN,
    SYSTEM_SSP,
    VALIDATION_BANDS_NPZ,
    VALIDATION_JSON,
    VALIDATION_SETTINGS_JSON,
    RunFolder,
)
from robust_core.paper_values import PAPER
from robust_core.params import SimParams
from robust_core.uncertainty import (
    UNCERTAIN,
    Uncertain,
    active_entries,
    band,
    branch_entries,
    check_table,
    draw_run,
    draw_sample,
    epistemic_entries,
    inside_band,
    interval_score,
    pool_runs,
    variance_shares,
)

from .experiments import MOVING_RUNS, STATIC_SCENARIOS
from .vv import CREDIBILITY, comparison_error

__all__ = [
    "EXPERIMENTS",
    "FIGURE_EXPERIMENTS",
    "STATISTICS",
    "Experiment",
    "Statistic",
    "closing_note",
    "known_keys",
    "paper_experiment_rows",
    "paper_rows",
    "statistics_of_sample",
    "run_sets",
    "check_sets",
    "judge_sets",
    "branch_slug",
    "vertex_target",
    "write_validation",
    "RunSets",
]


@dataclass(frozen=True)
class Experiment:
    name: str
    scenario: str
    run: int
    """Index of the run within a sample (seeds the run-scoped draws)."""
    nominal_phase_rad: float | None = None
    """Motion phase of the nominal (all-defaults) run of a moving experiment."""

    @property
    def kind(self) -> str:
        from .scenarios import resolve_scenario

        return "moving" if resolve_scenario(self.scenario).moving else "static"


def _experiments() -> tuple[Experiment, ...]:
    out = [Experiment(s, s, i) for i, s in enumerate(STATIC_SCENARIOS)]
    count: dict[str, int] = {}
    for j, (scenario, phase) in enumerate(MOVING_RUNS):
        count[scenario] = count.get(scenario, 0) + 1
        out.append(Experiment(f"{scenario}-{count[scenario]}", scenario, len(STATIC_SCENARIOS) + j, phase))
    return tuple(out)


EXPERIMENTS: tuple[Experiment, ...] = _experiments()
"""The paper's ten scans: 4 static surfaces (Fig. 8), 4 moving chest and 2 moving neck runs (Fig. 9)."""

FIGURE_EXPERIMENTS = (
    "static-neck",
    "static-chest",
    "static-clavicle",
    "static-sternum",
    "moving-chest-1",
    "moving-neck-1",
)
"""The runs Figs. 8 and 9 show: the four static surfaces and one moving chest and neck run."""


@dataclass(frozen=True)
class Statistic:
    key: str
    """Short stable id (JSON key)."""
    name: str
    paper_key: str
    paper_field: str
    """"value", "spread", "low" or "high" of the PaperValue."""
    unit: str
    hint: str
    """What would be needed if the paper's value stays outside the band (the finding)."""

    @property
    def paper(self) -> float:
        return float(getattr(PAPER[self.paper_key], self.paper_field))

    @property
    def kind(self) -> str:
        calibrated = self.paper_field == "value" and is_calibrated(self.paper_key)
        return "calibrated" if calibrated else "predicted"


STATISTICS: tuple[Statistic, ...] = (
    Statistic("static_mean", "static mean force (4 surfaces pooled)", "static_mean_force_N", "value", "N", ""),
    Statistic(
        "static_std",
        "static std of the force (4 surfaces pooled)",
        "static_mean_force_N",
        "spread",
        "N",
        "variance across and within the static scans that the sampled effects do not produce: the "
        "Panda's wrench estimate from its joint torque sensors (model error of the tool's mass and COM "
        "changes the reported force with the probe's orientation; datasheet force accuracy 0.8 N, "
        "paper Sec. II), or per-region differences of the phantom's material",
    ),
    Statistic(
        "static_surface_low",
        "lowest per-surface mean force",
        "static_surface_mean_force_range_N",
        "low",
        "N",
        "a larger spread of the per-surface means (see the static std)",
    ),
    Statistic(
        "static_surface_high",
        "highest per-surface mean force",
        "static_surface_mean_force_range_N",
        "high",
        "N",
        "a larger spread of the per-surface means (see the static std)",
    ),
    Statistic(
        "moving_mean",
        "moving mean force (6 runs pooled)",
        "moving_mean_force_N",
        "value",
        "N",
        "a lower series stiffness at δz = 80 mm (the mean is Kz k_t δz/(Kz + k_t) minus friction effects)",
    ),
    Statistic(
        "moving_std",
        "moving std of the force (6 runs pooled)",
        "moving_mean_force_N",
        "spread",
        "N",
        "more force variation than the sinusoidal 25 mm motion gives through Kz = 100 N/m in series with "
        "the tissue (even rigid tissue gives at most Kz A/√2 = 1.77 N quasi-statically): force noise of "
        "the torque-sensor estimate, a non-sinusoidal body motion (the second robot's point-to-point "
        "profile with higher harmonics), or a larger amplitude than the paper's 25 mm",
    ),
    Statistic(
        "moving_min",
        "moving min force (6 runs)",
        "moving_min_force_N",
        "value",
        "N",
        "a deeper force dip: the same missing variation as the moving std",
    ),
    Statistic(
        "moving_max",
        "moving max force (6 runs)",
        "moving_max_force_N",
        "value",
        "N",
        "a higher force peak: the same missing variation as the moving std",
    ),
    Statistic(
        "positioning_mean",
        "positioning error, mean (20 shafts, Fig. 7)",
        "positioning_error_mm",
        "value",
        "mm",
        "a larger error in the chain robot pose - probe calibration - image: e.g. the Panda's absolute "
        "(not repetitive) accuracy, or a calibration error above the simulated hand-eye/pivot's",
    ),
    Statistic(
        "positioning_std",
        "positioning error, std (20 shafts, Fig. 7)",
        "positioning_error_mm",
        "spread",
        "mm",
        "see the positioning error's mean",
    ),
)
"""The statistics of the validation table, in the paper's units (the positioning error in mm,
as the paper and ``robust_core.accuracy`` report it)."""

_POOLED = (
    "robot-reported |F_zU| at 20 Hz (the paper's log rate, Fig. 8), in-contact samples of each run's "
    "scanning window (from the first path pose on), pooled over the {runs}: one number per Monte Carlo "
    "sample; samples in which a run lost contact are a contact-loss outcome, not in the statistic"
)
DEFINITIONS = {
    "static_mean": "mean of the " + _POOLED.format(runs="4 static surfaces"),
    "static_std": "population std of the " + _POOLED.format(runs="4 static surfaces"),
    "static_surface_low": "lowest of the 4 per-run means (each over its run's in-contact scanning window)",
    "static_surface_high": "highest of the 4 per-run means (each over its run's in-contact scanning window)",
    "moving_mean": "mean of the " + _POOLED.format(runs="6 moving runs (4 chest, 2 neck)"),
    "moving_std": "population std of the " + _POOLED.format(runs="6 moving runs (4 chest, 2 neck)"),
    "moving_min": "minimum over the 6 moving runs of the " + _POOLED.format(runs="runs"),
    "moving_max": "maximum over the 6 moving runs of the " + _POOLED.format(runs="runs"),
    "positioning_mean": "mean Euclidean error over 20 shafts of one accuracy experiment (Fig. 7)",
    "positioning_std": "std of the Euclidean error over 20 shafts of one accuracy experiment (Fig. 7)",
}
"""Statistic.key -> its definition (validation.json's rows carry it as ``definition``)."""


def known_keys() -> set[str]:
    """Keys an uncertain entry may have: SimParams' dotted keys and ``accuracy.<field>`` of
    robust_core.accuracy.AccuracyParams."""
    from robust_core.accuracy import AccuracyParams

    return set(SimParams().flat()) | {f"accuracy.{f.name}" for f in dataclasses.fields(AccuracyParams)}


@dataclass(frozen=True)
class Config:
    """One run set: a combination of branch values and the epistemic values it holds fixed."""

    name: str
    """Folder name under ``configs/`` ("" = the default branch at the epistemic nominal: ``runs/``)."""
    settings: dict[str, Any]
    """Branch key -> value."""
    epistemic: dict[str, Any]
    """Epistemic key -> value (as the parameter set takes it)."""
    role: str
    """"branch" (epistemic at nominal) or "corner" (an epistemic corner of that branch)."""
    plausible: bool
    samples: int
    screen: tuple[str, str] | None = None
    """A screening set's (epistemic key, "low" | "high"); None for every other set."""
    runs_of: str | None = None
    """The configuration whose co-simulations this one reads (its name), when the two differ only
    in observation branches (robust_core.params.OBSERVATION_BRANCH_KEYS: what the robot reports,
    not what happens; PandaImpedance reports every such combination from one run, bit for bit);
    None: its own runs."""


def _fixed(entries: list[Uncertain], config: Config, kind: str) -> dict[str, Any]:
    vals = {**config.epistemic, **config.settings}
    return {u.key: vals[u.key] for u in entries if u.key in vals and u.applies(kind)}


def _point(
    entries: list[Uncertain], exp: Experiment, seed: int, index: int, fixed: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The parameter point of experiment ``exp`` in sample ``index``: the aleatory draws of the
    sample and the run, and the branch and epistemic values ``fixed`` of its configuration."""
    q = {**draw_sample(entries, seed, index), **draw_run(entries, seed, index, exp.run)}
    out = {u.key: u.value(q[u.key]) for u in entries if u.applies(exp.kind) and u.key in q}
    return {**(fixed or {}), **out}


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None else float("nan")


def _kind_ok(runs: list[dict[str, Any]]) -> tuple[bool, str]:
    """(statistics defined, reason if not) for one kind's runs of a sample."""
    empty = [r for r in runs if not r.get("n_force_samples")]
    if empty:
        return False, (
            f"{len(empty)} of {len(runs)} runs have no in-contact sample in their scanning window "
            "(e.g. a run cut shorter than its approach by --duration)"
        )
    return True, ""


def lost_contact(run: dict[str, Any]) -> bool:
    """A run whose scanning window holds a 20 Hz sample out of contact (module docstring)."""
    cf = run.get("contact_fraction")
    return cf is not None and cf < 1.0


def statistics_of_sample(runs: dict[str, dict[str, Any]], accuracy: dict[str, float] | None = None) -> dict[str, float]:
    """The STATISTICS of one sample from its runs' metrics (experiment name -> metrics.json
    values; the force statistics are the robot-reported force's) and its accuracy result. A
    kind whose runs have no in-contact sample, or lost contact, gets NaN (:func:`no_data_reasons`
    says why)."""
    nan = float("nan")
    out: dict[str, float] = {s.key: nan for s in STATISTICS}
    for kind, keys in (
        ("static", ("static_mean", "static_std", "static_surface_low", "static_surface_high")),
        ("moving", ("moving_mean", "moving_std", "moving_min", "moving_max")),
    ):
        rs = [runs[e.name] for e in EXPERIMENTS if e.kind == kind and e.name in runs]
        if not rs or not _kind_ok(rs)[0] or any(lost_contact(r) for r in rs):
            continue
        p = pool_runs(rs)
        means = [_num(r["mean_force_N"]) for r in rs]
        vals = (
            (p["mean_force_N"], p["std_force_N"], min(means), max(means))
            if kind == "static"
            else (p["mean_force_N"], p["std_force_N"], p["min_force_N"], p["max_force_N"])
        )
        out.update({k: float(v) for k, v in zip(keys, vals)})
    acc = accuracy or {}
    out["positioning_mean"] = float(acc.get("mean_error_mm", nan))
    out["positioning_std"] = float(acc.get("std_error_mm", nan))
    return out


def no_data_reasons(runs: dict[str, dict[str, Any]]) -> dict[str, str]:
    """Kind ("static", "moving") -> why its statistics are undefined in this sample ("" if defined)."""
    out = {}
    for kind in ("static", "moving"):
        rs = [runs[e.name] for e in EXPERIMENTS if e.kind == kind and e.name in runs]
        ok, why = _kind_ok(rs)
        if ok and any(lost_contact(r) for r in rs):
            why = "contact lost in a run (a contact-loss outcome)"
        out[kind] = why
    return out


def paper_rows(values: dict[str, float]) -> list[dict[str, Any]]:
    """One row per STATISTICS entry present in ``values`` (Statistic.key -> this simulation's
    value): the paper's value, this value, and whether the row is "calibrated" (a parameter was
    fitted to it: not agreement) or "predicted". What paper_experiments.json and the run report
    carry beside a single (nominal) run of the paper's experiments."""
    rows = []
    for stat in STATISTICS:
        v = values.get(stat.key)
        if v is None or not math.isfinite(v):
            continue
        rows.append(
            {
                "statistic": stat.name,
                "key": stat.key,
                "unit": stat.unit,
                "paper": stat.paper,
                "value": float(v),
                "kind": stat.kind,
                "paper_ref": f"{stat.paper_key}.{stat.paper_field}",
            }
        )
    return rows


def paper_experiment_rows(pe: dict[str, Any]) -> list[dict[str, Any]]:
    """:func:`paper_rows` of a paper_experiments.json (cosim.studies.paper_experiments: the ten
    scans at the defaults, pooled as the paper pools them)."""
    means = [s["mean_force_N"] for s in (pe.get("static_surfaces") or {}).values()]
    mv = pe.get("moving") or {}
    values = {
        "static_mean": pe.get("static_overall_mean_force_N"),
        "static_std": pe.get("static_overall_std_force_N"),
        "static_surface_low": min(means) if means else None,
        "static_surface_high": max(means) if means else None,
        "moving_mean": mv.get("mean_force_N"),
        "moving_std": mv.get("std_force_N"),
        "moving_min": mv.get("min_force_N"),
        "moving_max": mv.get("max_force_N"),
    }
    return paper_rows({k: v for k, v in values.items() if v is not None})


def _accuracy(entries: list[Uncertain], seed: int, index: int, fixed: dict[str, Any] | None = None) -> dict[str, float]:
    from robust_core.accuracy import AccuracyParams, run_accuracy

    q = draw_sample(entries, seed, index)
    values = {u.key: u.value(q[u.key]) for u in entries if u.applies("accuracy") and u.key in q}
    values.update({k: v for k, v in (fixed or {}).items() if k.startswith("accuracy.")})
    r = run_accuracy(
        AccuracyParams(seed=int(seed) * 100_003 + index, **{k.split(".", 1)[1]: v for k, v in values.items()})
    )
    return {"mean_error_mm": r.mean_error_m * 1e3, "std_error_mm": r.std_error_m * 1e3}


_BIG_FILES = (SYSTEM_SSP, SURFACE_BIN, RECORD_NPZ)


def _prune(point_dir: Path) -> None:
    """Delete a finished point's regenerable bulk (module docstring)."""
    if RunFolder(point_dir).metrics.is_file():
        for name in _BIG_FILES:
            (point_dir / name).unlink(missing_ok=True)


def _trace(run_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t, robot-reported |F_zU|, probe height z_B) at 20 Hz of a finished run, or None."""
    from .metrics import normal_forces
    from .recorder import load_results

    try:
        arrays, _ = load_results(run_dir)
    except UserError:  # a failed or pruned run has no trace; the band is over the others
        return None
    data = {k: v for k, v in arrays.items() if "." in k}
    meas, _ = normal_forces(data)
    return np.asarray(arrays["t"]), meas, np.asarray(data["Panda.p"])[:, 2]


def _bands(traces: list[tuple[np.ndarray, np.ndarray, np.ndarray]], dt: float) -> dict[str, np.ndarray]:
    """Per-time 5/50/95 % of force and probe height over the samples that cover each time."""
    t_end = max(float(t[-1]) for t, _, _ in traces)
    grid = np.arange(0.0, t_end + 0.5 * dt, dt)
    F = np.full((len(traces), len(grid)), np.nan)
    Z = np.full_like(F, np.nan)
    for i, (t, f, z) in enumerate(traces):
        inside = grid <= t[-1] + 1e-9
        F[i, inside] = np.interp(grid[inside], t, f)
        Z[i, inside] = np.interp(grid[inside], t, z)
    enough = np.sum(np.isfinite(F), axis=0) >= max(1, len(traces) // 2)
    out = {"t_s": grid[enough]}
    for name, A in (("force_N", F), ("probe_z_m", Z)):
        q = np.nanquantile(A[:, enough], [0.05, 0.5, 0.95], axis=0)
        out.update({f"{name}_p05": q[0], f"{name}_p50": q[1], f"{name}_p95": q[2]})
    return out


def _note(stat: Statistic, b: dict[str, Any], inside: bool, why_empty: str = "") -> str:
    if b["n"] == 0:
        return "no data: " + (why_empty or "no finished sample")
    if stat.kind == "calibrated":
        f = next(f for f in FITTED if stat.paper_key in f.calibration_set)
        return (
            f"calibrated: {f.key} = {f.value:g} {f.unit} was fitted to this value ({f.method.split(';')[0]}); "
            "the band is the calibration's spread, not agreement"
        )
    if inside:
        return "predicted; the paper's value is inside the 5-95 % band"
    side = "above" if stat.paper > b["p95"] else "below"
    gap = stat.paper - b["median"]
    if stat.paper_field == "spread" and gap > 0:
        need = (
            f"an added independent variation of σ ≈ {math.sqrt(stat.paper**2 - b['median'] ** 2):.2g} "
            f"{stat.unit} (√(paper² - median²))"
        )
    else:
        need = f"a shift of {gap:+.2g} {stat.unit}"
    return (
        f"predicted; the paper's value is {side} the band (median {b['median']:.3g} {stat.unit}): missing "
        f"{need}. Would need: {stat.hint}"
    )


def _settings_check(out: Path, settings: dict[str, Any], write: bool = True) -> None:
    path = out / VALIDATION_SETTINGS_JSON
    if path.is_file():
        try:
            prev = json.loads(path.read_text())
        except ValueError as exc:
            raise UserError(f"{path}: not valid JSON ({exc})") from None
        for key in ("seed", "duration_s"):
            if prev.get(key) != settings.get(key):
                raise UserError(
                    f"{out} holds a validation with {key} = {prev.get(key)!r}, this one has "
                    f"{settings.get(key)!r}; choose another --out"
                )
        if prev.get("fmu_sha256") != settings.get("fmu_sha256"):
            raise UserError(
                f"{out} holds runs made with other FMUs (rebuilt since; sha256 "
                f"{prev.get('fmu_sha256')} now {settings.get('fmu_sha256')}): reusing them would mix "
                "two plants; choose another --out"
            )
    if write:
        atomic_write_text(path, json.dumps(settings, indent=2, default=float))


CORNER_DESIGNS = ("screened", "sobol")
"""How the epistemic corners are chosen (module docstring): "screened" (one input at a time, then
the vertices its effects point to) or "sobol" (a balanced two-level design)."""


def configurations(
    entries: list[Uncertain],
    samples: int,
    *,
    seed: int = 0,
    branches: dict[str, Any] | None = None,
    corners: int = 4,
    corner_samples: int | None = None,
    corner_design: str = "sobol",
    screen_samples: int = 4,
) -> list[Config]:
    """The run sets of a validation (module docstring): every combination of the plausible values
    of each branch entry (or the value ``branches`` fixes for it), each at the epistemic nominal,
    then ``corners`` Sobol corners of each ("sobol"), or each epistemic input at either end of its
    interval with ``screen_samples`` samples ("screened": the vertices follow from their results,
    :func:`vertex_configs`). The default combination (params.py's values, or what ``branches``
    fixes) is first; params.py's own combination keeps the folder ``runs/``."""
    fixed = dict(branches or {})
    bent = branch_entries(entries)
    unknown = set(fixed) - {u.key for u in bent}
    if unknown:
        raise UserError(f"--branch {sorted(unknown)[0]}: not a branch input of this build")
    if corner_design not in CORNER_DESIGNS:
        raise UserError(f"--corner-design {corner_design!r}: not one of {', '.join(CORNER_DESIGNS)}")
    choices = [[fixed[u.key]] if u.key in fixed else [b.value for b in u.branches if b.plausible] for u in bent]
    plaus = {u.key: {b.value: b.plausible for b in u.branches} for u in bent}
    default = tuple(fixed.get(u.key, u.default_branch) for u in bent)
    combos = list(itertools.product(*choices)) if bent else [()]
    combos.sort(key=lambda c: c != default)
    epi = [u for u in epistemic_entries(entries) if u.high > u.low]
    nominal = {u.key: u.expand(u.nominal) for u in epistemic_entries(entries) if u.nominal is not None}
    if corner_design == "sobol":
        points = [(f"corner-{j}", c, None) for j, c in enumerate(_corner_design(epi, corners, seed))]
        n_extra = corner_sample_count(samples, corner_samples)
    else:
        points = [(f"screen-{e.key}={end}", {e.key: e.expand(getattr(e, end))}, (e.key, end)) for e in epi
                  for end in ("low", "high")] if corners > 0 else []  # fmt: skip
        n_extra = min(int(screen_samples), samples)
    out: list[Config] = []
    for combo in combos:
        settings = dict(zip([u.key for u in bent], combo))
        ok = all(plaus[k][v] for k, v in settings.items())
        slug = branch_slug(settings)
        home = combo == tuple(u.default_branch for u in bent)  # params.py's own branch keeps runs/
        out.append(_sharing(entries, out, Config("" if home else slug, settings, nominal, "branch", ok, samples)))
        for tail, corner, screen in points:
            name, role = f"{slug or 'default'},{tail}", "corner" if screen is None else "screen"
            cfg = Config(name, settings, {**nominal, **corner}, role, ok, n_extra, screen=screen)
            out.append(_sharing(entries, out, cfg))
    return out


def corner_sample_count(samples: int, corner_samples: int | None) -> int:
    """Samples per corner: ``corner_samples`` (default samples // 10, at least 2), never more than
    the nominal set's (a corner pairs its samples with the nominal's: robust_core.cv_band)."""
    return min(samples, max(2, samples // 10) if corner_samples is None else int(corner_samples))


def _run_key(entries: list[Uncertain], c: Config) -> str:
    """What a configuration's co-simulations depend on: the values its scans set (not the accuracy
    experiment's inputs) but its observation branches."""
    from robust_core.params import OBSERVATION_BRANCH_KEYS

    return repr(
        [sorted((k, v) for k, v in _fixed(entries, c, kind).items() if k not in OBSERVATION_BRANCH_KEYS)
         for kind in ("static", "moving")]
    )  # fmt: skip


def _sharing(entries: list[Uncertain], earlier: list[Config], c: Config) -> Config:
    """``c`` reading the runs of the first earlier configuration whose scans set the same values
    but observation branches, with at least c's samples (Config.runs_of), or ``c`` as it is."""
    key = _run_key(entries, c)
    src = next(
        (e for e in earlier if e.runs_of is None and e.samples >= c.samples and _run_key(entries, e) == key), None
    )
    return c if src is None else dataclasses.replace(c, runs_of=src.name)


def screening(results: list[dict[str, Any]], entries: list[Uncertain]) -> dict[str, Any]:
    """The one-at-a-time effects of the screened design: per evaluated branch (its slug) and
    epistemic input, per statistic, the mean over samples of S(input at high) - S(input at low)
    (common random numbers: sample i draws the same aleatory values in both), its standard error
    and whether it matters (|effect| > 2 SE, or a nonzero effect that one sample cannot qualify)."""
    sets = {(branch_slug(r["config"].settings), *r["config"].screen): r for r in results if r["config"].screen}
    out: dict[str, Any] = {"effects": {}}
    for b in (r for r in results if r["config"].role == "branch"):
        slug = branch_slug(b["config"].settings)
        table = out["effects"].setdefault(slug, {})
        for e in (u for u in epistemic_entries(entries) if u.high > u.low):
            lo, hi = sets.get((slug, e.key, "low")), sets.get((slug, e.key, "high"))
            if lo is None or hi is None:
                continue
            table[e.key] = {st.key: _effect(lo["per_sample"], hi["per_sample"], st.key) for st in STATISTICS}
    return out


def _effect(lo: list, hi: list, key: str) -> dict[str, Any]:
    d = np.array([h[key] - l_[key] for l_, h in zip(lo, hi) if l_ is not None and h is not None], dtype=float)
    d = d[np.isfinite(d)]
    n = int(d.size)
    if n == 0:
        return {"effect": None, "se": None, "n": 0, "matters": False}
    mean = float(d.mean())
    se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    matters = mean != 0.0 and (not math.isfinite(se) or abs(mean) > 2.0 * se)
    return {"effect": mean, "se": se, "n": n, "matters": bool(matters)}


def vertex_configs(
    entries: list[Uncertain],
    configs: list[Config],
    screen: dict[str, Any],
    cap: int,
    n_corner: int,
    results: list[dict[str, Any]] | None = None,
) -> tuple[list[Config], list[dict[str, Any]], list[str]]:
    """The vertex corners of the screened design: for each branch and statistic the corner that
    raises it (every input that matters at the end its effect points to, the others at nominal)
    and the one that lowers it (the vertex method under monotone effects), deduplicated; run for
    every branch. A vertex whose scans an earlier set already ran (one of accuracy inputs only)
    costs nothing and is always kept; of the others at most ``cap``: first those that can change
    a verdict (``results``: the branches' nominal rows; the paper's value at or beyond the
    nominal band's end the vertex pushes, within that end's sampling interval or past it), then
    those serving the most (branch, statistic, direction) targets. Returns the configurations,
    the vertices with the targets each serves, and the targets left without their vertex."""
    serves, corner_of = _vertex_targets(entries, screen)
    nominal_sets = [c for c in configs if c.role == "branch"]
    first = nominal_sets[0]
    free = {k for k in serves if _sharing(entries, configs, _vertex(first, corner_of[k], n_corner)).runs_of is not None}
    relevant = _relevant_targets(results or [])
    ranked = sorted(
        (k for k in serves if k not in free), key=lambda k: (-sum(t in relevant for t in serves[k]), -len(serves[k]))
    )
    kept = [k for k in serves if k in free] + ranked[: max(cap, 0)]
    out: list[Config] = []
    for b in nominal_sets:
        for j, key in enumerate(kept):
            out.append(_sharing(entries, [*configs, *out], _vertex(b, corner_of[key], n_corner, j)))
    vertices = [{"epistemic": corner_of[k], "serves": serves[k], "co_simulated": k not in free} for k in kept]
    return out, vertices, [t for k in ranked[max(cap, 0) :] for t in serves[k]]


def _vertex(b: Config, corner: dict[str, Any], n: int, j: int = 0) -> Config:
    name = f"{branch_slug(b.settings) or 'default'},vertex-{j}"
    return Config(name, b.settings, {**b.epistemic, **corner}, "corner", b.plausible, n)


def _vertex_targets(entries: list[Uncertain], screen: dict[str, Any]) -> tuple[dict[str, list[str]], dict[str, Any]]:
    """Each distinct vertex (its key) -> the "branch:statistic:max|min" targets it serves, and key -> vertex."""
    by_key = {u.key: u for u in epistemic_entries(entries)}
    serves: dict[str, list[str]] = {}
    corner_of: dict[str, dict[str, Any]] = {}
    for slug, table in screen["effects"].items():
        for st in STATISTICS:
            for sign, direction in ((1.0, "max"), (-1.0, "min")):
                ends = {k: ("high" if sign * eff[st.key]["effect"] > 0 else "low")
                        for k, eff in table.items() if eff[st.key]["matters"]}  # fmt: skip
                if not ends:
                    continue
                c = {k: by_key[k].expand(getattr(by_key[k], end)) for k, end in sorted(ends.items())}
                key = repr(sorted(c.items()))
                corner_of[key] = c
                serves.setdefault(key, []).append(vertex_target(slug, st.key, direction))
    return serves, corner_of


def _relevant_targets(results: list[dict[str, Any]]) -> set[str]:
    """The targets whose vertex can change a verdict: the paper's value at or beyond the end of
    the branch's nominal band that the vertex pushes (above the lower bound of the 95 % quantile
    for a "max", below the upper bound of the 5 % one for a "min")."""
    out = set()
    for r in results:
        if r["config"].role != "branch":
            continue
        slug = branch_slug(r["config"].settings)
        for row in r["rows"]:
            if not row["n_samples"]:
                continue
            if row["paper"] >= row["p95_ci90"][0]:
                out.add(vertex_target(slug, row["key"], "max"))
            if row["paper"] <= row["p05_ci90"][1]:
                out.add(vertex_target(slug, row["key"], "min"))
    return out


def vertex_target(slug: str, key: str, direction: str) -> str:
    """``"BRANCH:STATISTIC:max|min"``: what a vertex is run for (``screening.vertices[].serves``,
    ``screening.dropped``)."""
    return f"{slug or 'default'}:{key}:{direction}"


def branch_slug(settings: dict[str, Any]) -> str:
    """``"friction_link_side=true,force_offset_removed=false"``: a branch combination's name (its
    folder under configs/, its targets' prefix; "" for no branch input)."""
    return ",".join(f"{k.split('.')[-1]}={str(v).lower()}" for k, v in settings.items())


def _corner_design(epi: list[Uncertain], corners: int, seed: int) -> list[dict[str, Any]]:
    """``corners`` corners of the epistemic box: a scrambled Sobol sequence (scipy.stats.qmc,
    seeded) rounded to each interval's nearer end (a balanced two-level design)."""
    if corners <= 0 or not epi:
        return []
    from scipy.stats import qmc

    u = qmc.Sobol(len(epi), scramble=True, seed=int(seed)).random(int(corners))
    return [{e.key: e.expand(e.high if x >= 0.5 else e.low) for e, x in zip(epi, row)} for row in u]


@dataclass
class RunSets:
    """What :func:`run_sets` co-simulated: one result per configuration (the default branch first:
    its rows, failures, complete samples, scans, contact loss), the nominal runs, the uncertainty
    table's active and inactive entries, the configurations and the call's record (arguments,
    checksums, times)."""

    results: list[dict[str, Any]]
    nominal: dict[str, dict[str, Any]]
    entries: list[Uncertain]
    inactive: list[Uncertain]
    configs: list[Config]
    run: dict[str, Any]

    @property
    def decisive(self) -> list[dict[str, Any]]:
        """The run sets the bands and p-boxes are made of: all but the screening's few-sample sets."""
        return [r for r in self.results if r["config"].role != "screen"]


def check_sets(
    out: str | Path,
    samples: int,
    *,
    fmus: dict[str, Path],
    seed: int = 0,
    workers: int = 2,
    duration_s: float | None = None,
    table: tuple[Uncertain, ...] = UNCERTAIN,
    branches: dict[str, Any] | None = None,
    corners: int = 4,
    corner_samples: int | None = None,
    corner_design: str = "sobol",
    screen_samples: int = 4,
) -> None:
    """:func:`run_sets`' checks alone, writing nothing: its arguments, the branches and the runs
    already in ``out`` (another seed, length or build is refused), one UserError each."""
    out = _check_validate_args(out, samples, workers, corners, corner_samples, duration_s, table)
    entries, _ = active_entries(known_keys(), table)
    if screen_samples < 1:
        raise UserError(f"--screen-samples must be >= 1, got {screen_samples}")
    configurations(
        entries, samples, seed=seed, branches=branches, corners=corners, corner_samples=corner_samples,
        corner_design=corner_design, screen_samples=screen_samples,
    )  # fmt: skip
    shas = _fmu_checksums(fmus)
    _settings_check(out, {"seed": int(seed), "duration_s": duration_s, "fmu_sha256": shas}, write=False)


def run_sets(
    out: str | Path,
    samples: int = 200,
    *,
    fmus: dict[str, Path],
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    duration_s: float | None = None,
    table: tuple[Uncertain, ...] = UNCERTAIN,
    progress: Callable[[int, int], None] | None = None,
    accuracy: bool = True,
    branches: dict[str, Any] | None = None,
    corners: int = 4,
    corner_samples: int | None = None,
    corner_design: str = "sobol",
    screen_samples: int = 4,
) -> RunSets:
    """The experiment sets of a validation run into ``out``: the evaluator of a validation spec
    (verify.engine runs it and decides; ``robust validate`` is that spec). ``fmus``: the built
    system; ``samples`` per branch (each runs all ten scans); ``branches`` fixes branch entries
    (the others run every plausible value); ``corner_design``, ``corners``, ``corner_samples``
    (default samples // 10, at least 2), ``screen_samples``: the epistemic design (module
    docstring); ``duration_s`` caps every run (None: the scenarios' own); ``progress(done, total)``
    after every run. Finished runs in ``out`` are reused (same seed: the same draws); a failed run
    makes its sample incomplete (``failures``, out of the bands) and is tried again next call."""
    out = _check_validate_args(out, samples, workers, corners, corner_samples, duration_s, table)
    entries, inactive = active_entries(known_keys(), table)
    design = {"corners": corners, "corner_samples": corner_samples, "corner_design": corner_design}
    configs = configurations(entries, samples, seed=seed, branches=branches, screen_samples=screen_samples, **design)
    shas = _fmu_checksums(fmus)
    _settings_check(out, {"seed": int(seed), "duration_s": duration_s, "fmu_sha256": shas})
    tick = _Ticker(progress, 2 * len(EXPERIMENTS))
    tick.expect(configs, accuracy)
    t0 = time.perf_counter()
    nominal, n_nominal = _run_nominal(out, scheduler, duration_s, tick, fmus)
    half, n_half = _run_half_step(out, duration_s, tick, fmus)
    # the caches _run_config shares: accuracy results, each set's scans (for those that read them),
    # each branch's nominal per-sample statistics (the control variates of its corners)
    args = (seed, workers, scheduler, duration_s, tick, accuracy, {}, fmus, {}, {})
    pairs = [_run_config(out, entries, cfg, *args) for cfg in configs]  # (result, timing row) each
    screen = None
    if corner_design == "screened":  # the vertices the screening's effects point to, run second
        n_corner = corner_sample_count(samples, corner_samples)
        screen = screening([r for r, _ in pairs], entries)
        extra, screen["vertices"], screen["dropped"] = vertex_configs(
            entries, configs, screen, corners, n_corner, [r for r, _ in pairs]
        )
        configs = [*configs, *extra]
        tick.expect(extra, accuracy)
        pairs += [_run_config(out, entries, cfg, *args) for cfg in extra]
    results, timing = [r for r, _ in pairs], [t for _, t in pairs]
    n_run_total = n_nominal + n_half + sum(r["scans"]["n_run"] for r in results)
    run = {
        "samples": samples, "seed": seed, "corners": corners, "duration_s": duration_s, "scheduler": scheduler,
        "workers": workers, "fmu_sha256": shas, "timing": timing, "wall_scans": time.perf_counter() - t0,
        "t0": t0, "n_run_total": n_run_total, "step_delta": _step_delta(nominal, half),
    }  # fmt: skip
    run.update(corner_design=corner_design, screen_samples=screen_samples, screening=screen)
    return RunSets(results, nominal, entries, inactive, configs, run)


class _Ticker:
    """The progress of a validation: ``progress(done, total)`` after each run (or run read as a
    branch, or accuracy experiment); the total grows as run sets are planned."""

    def __init__(self, progress: Callable[[int, int], None] | None, total: int) -> None:
        self.progress, self.total, self.done = progress, total, 0

    def expect(self, configs: list[Config], accuracy: bool) -> None:
        self.total += sum(len(EXPERIMENTS) * c.samples + (c.samples if accuracy else 0) for c in configs)

    def __call__(self, _pid: str, _res: dict[str, Any]) -> None:
        self.done += 1
        if self.progress:
            self.progress(self.done, self.total)


def write_validation(out: str | Path, sets: RunSets, rows: list[dict[str, Any]], branch_res, envelope) -> dict:
    """validation.json from the run sets and the rows the verify engine decided; returns its content."""
    doc = _validation_doc(
        rows, sets.decisive, branch_res, envelope, sets.entries, sets.inactive, sets.configs, sets.nominal, sets.run
    )
    doc = _finite_or_null(doc)
    atomic_write_text(Path(out) / VALIDATION_JSON, json.dumps(doc, indent=2, allow_nan=False))
    return doc


def _check_validate_args(out, samples, workers, corners, corner_samples, duration_s, table) -> Path:
    """validate's arguments checked before any work; returns the output folder."""
    if samples < 1:
        raise UserError(f"--samples must be >= 1, got {samples}")
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    if corners < 0 or (corner_samples is not None and corner_samples < 1):
        raise UserError(f"--corners must be >= 0 and --corner-samples >= 1, got {corners}, {corner_samples}")
    if duration_s is not None and not (duration_s > 0):
        raise UserError(f"duration must be > 0 s, got {duration_s!r}")
    check_table(table)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    return out


# long: the run or the reading of one configuration's scans and the assembly of its result and timing row,
# in the order validation.json shows them
def _run_config(
    out, entries, cfg, seed, workers, scheduler, duration_s, tick, accuracy, acc_cache, fmus, scans_of, nominal_of
):
    """One configuration's scans (and accuracy runs), or the scans of the configuration it shares
    them with read as its branch: returns its result (rows, failures, complete samples, scans,
    contact loss) and its timing row."""
    tc = time.perf_counter()
    folder = out / "runs" if not cfg.name else out / "configs" / cfg.name / "runs"
    if cfg.runs_of is None:
        scans = _run_scans(folder, entries, cfg, seed, workers, scheduler, duration_s, tick, fmus)
    else:
        scans = _scans_as_branch(scans_of[cfg.runs_of], cfg, tick)
    scans_of[cfg.name] = scans
    acc = (
        [_accuracy_cached(entries, cfg, seed, i, tick, acc_cache) for i in range(cfg.samples)]
        if accuracy
        else [None] * cfg.samples
    )
    per_sample, failures, reasons, loss = _per_sample(scans["rows"], acc, cfg.samples)
    good = [i for i, x in enumerate(per_sample) if x is not None]
    feats = _features(entries, good, seed) if cfg.role == "branch" else None
    if cfg.role == "branch":
        nominal_of[branch_slug(cfg.settings)] = per_sample
    control = nominal_of.get(branch_slug(cfg.settings)) if cfg.role == "corner" else None
    rows = _rows(per_sample, good, feats, reasons, control)
    result = {
        "config": cfg, "rows": rows, "failures": failures, "good": good, "scans": scans, "contact_loss": loss,
        "per_sample": per_sample,
    }  # fmt: skip
    wall = time.perf_counter() - tc
    new = scans["n_run"] / len(EXPERIMENTS)  # samples co-simulated now (the rest reused)
    timing = {
        "config": cfg.name or "default",
        "runs_of": None if cfg.runs_of is None else (cfg.runs_of or "default"),
        "role": cfg.role,
        "samples": cfg.samples,
        "runs_this_call": scans["n_run"],
        "wall_time_s": wall,
        "s_per_new_sample": wall / new if new else None,
    }
    return result, timing


def judge_sets(sets: RunSets, out: str | Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list]:
    """The nominal bands written, the envelope, every row scored against it and the branches'
    p-boxes: returns (the default branch's rows, a copy the verify engine then decides, the
    envelope, the branch results)."""
    results = sets.decisive
    default = results[0]
    _write_bands(default["scans"]["runs_dir"], Path(out) / "nominal", default["scans"], default["good"], Path(out))
    envelope = _envelope(results)
    for r in results:
        _score(r["rows"], envelope)
    _score(envelope, envelope)
    branch_res = [r for r in results if r["config"].role == "branch"]
    for r in branch_res:
        _pbox_rows(r, [x for x in results if x["config"].settings == r["config"].settings])
    rows = copy.deepcopy(default["rows"])  # the branch keeps its own "inside"; the top level gets the verdict
    for r in rows:
        r["vv20"] = comparison_error(r, sets.run["step_delta"].get(r["key"]))
    return rows, envelope, branch_res


# long: validation.json's keys in one literal, in the order the file shows them, so a reader
# finds each key of the file here; split up, the file's layout would be scattered over helpers
def _validation_doc(rows, results, branch_res, envelope, entries, inactive, configs, nominal, run) -> dict[str, Any]:
    """validation.json's content; ``run``: the call's arguments, checksums and times."""
    default = results[0]
    return {
        "rows": rows,
        "closing_note": closing_note(rows),
        "fitted": [f.as_dict() for f in FITTED],
        "uncertain": [u.describe() for u in entries],
        "inactive_uncertain": [
            {"key": u.key, "effect": u.effect, "why": "not a parameter of this build"} for u in inactive
        ],
        "branches": [
            {
                "settings": r["config"].settings,
                "plausible": r["config"].plausible,
                "default": r is default,
                "rows": r["rows"],
                "contact_loss": r["contact_loss"],
                "complete_samples": len(r["good"]),
                "failures": r["failures"],
            }
            for r in branch_res
        ],
        "corners": [
            {
                "settings": r["config"].settings,
                "epistemic": r["config"].epistemic,
                "samples": r["config"].samples,
                "complete_samples": len(r["good"]),
                "rows": [
                    {
                        k: x[k]
                        for k in ("key", "median", "p05", "p95", "p05_ci90", "p95_ci90", "n_samples", "band_method")
                    }
                    for x in r["rows"]
                ],
                "contact_loss": r["contact_loss"],
            }
            for r in results
            if r["config"].role == "corner"
        ],
        "envelope": envelope,
        "credibility": list(CREDIBILITY),
        "vv20_method": "ASME V&V 20: E = S - D (S the default branch's median, D the paper's value), u_val = "
        "√(u_num² + u_input² + u_D²), u_num = √(u_mc² + u_step²) (Monte Carlo, and the communication step: "
        "the nominal at h and h/2, Richardson of order 1), verdict at k = 2 (cosim/vv.py)",
        "envelope_method": _envelope_method(run, configs),
        "corner_design": run["corner_design"],
        "screening": run["screening"],
        "baseline": "the envelope: every uncertain input over its whole range, branches pooled (a model that "
        "does not know which branch or epistemic value holds)",
        "contact_loss": default["contact_loss"],
        "budget_method": "first-order variance shares by linear regression on the Monte Carlo samples "
        "(standardised regression coefficients squared, grouped per effect; aleatory inputs "
        "only: epistemic and branch inputs are held fixed per run set; run-scoped "
        "parameters one column per run, the motion phase as cos and sin, seeds left out); "
        "variance_r2 is the share a linear model explains",
        "samples": run["samples"],
        "complete_samples": len(default["good"]),
        "failures": default["failures"],
        "seed": run["seed"],
        "experiments": [dataclasses.asdict(e) for e in EXPERIMENTS],
        "nominal": _nominal_stats(nominal),
        "reused_across_samples": [
            "camera capture of the default phantom",
            "planned paths",
            "start postures",
            "built FMUs",
            "warm per-process caches of forked workers",
        ],
        "duration_s": run["duration_s"],
        "scheduler": run["scheduler"],
        "workers": run["workers"],
        "fmu_sha256": run["fmu_sha256"],
        "timing": run["timing"],
        "wall_time_scans_s": run["wall_scans"],
        "wall_time_s": time.perf_counter() - run["t0"],
        "runs_this_call": run["n_run_total"],
        "runs_per_s": (
            run["n_run_total"] / run["wall_scans"] if run["wall_scans"] > 0 and run["n_run_total"] else None
        ),
    }


def _accuracy_cached(
    entries: list[Uncertain],
    cfg: Config,
    seed: int,
    index: int,
    tick: Callable[[str, dict[str, Any]], None],
    cache: dict[tuple, Any],
) -> dict[str, float] | None:
    """The accuracy experiment depends on the accuracy inputs only: run once per their values."""
    fixed = {k: v for k, v in cfg.epistemic.items() if k.startswith("accuracy.")}
    key = (tuple(sorted(fixed.items())), index)
    if key not in cache:
        cache[key] = _accuracy_or_none(entries, seed, index, fixed)
    tick("", {})
    return cache[key]


def _envelope(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The p-box rows: per statistic the lowest p05 and the highest p95 over every run set."""
    rows = []
    for i, stat in enumerate(STATISTICS):
        got = [r["rows"][i] for r in results if r["rows"][i]["n_samples"]]
        lo = min((g["p05"] for g in got), default=float("nan"))
        hi = max((g["p95"] for g in got), default=float("nan"))
        inside = bool(got) and lo <= stat.paper <= hi
        rows.append(
            {
                "statistic": stat.name,
                "key": stat.key,
                "unit": stat.unit,
                "paper": stat.paper,
                "p05": lo,
                "p95": hi,
                "inside": inside,
                "kind": stat.kind,
                "n_sets": len(got),
                "definition": DEFINITIONS[stat.key],
            }
        )
    return rows


def _score(rows: list[dict[str, Any]], envelope: list[dict[str, Any]]) -> None:
    """width_rel, interval_score and the baseline's (the envelope's) on every row."""
    for r, e in zip(rows, envelope):
        r["width_rel"] = (r["p95"] - r["p05"]) / abs(r["paper"]) if r["paper"] else float("nan")
        r["interval_score"] = interval_score(r["paper"], r["p05"], r["p95"])
        r["baseline_interval_score"] = interval_score(e["paper"], e["p05"], e["p95"])
        r["skill"] = (
            None
            if not (math.isfinite(r["interval_score"]) and math.isfinite(r["baseline_interval_score"]))
            else bool(r["interval_score"] < r["baseline_interval_score"])
        )


def _pbox_rows(branch: dict[str, Any], sets: list[dict[str, Any]]) -> None:
    """A branch's rows gain its own p-box over its epistemic corners (``pbox_p05``, ``pbox_p95``)
    and ``inside_pbox``."""
    for i, r in enumerate(branch["rows"]):
        got = [s["rows"][i] for s in sets if s["rows"][i]["n_samples"]]
        r["pbox_p05"] = min((g["p05"] for g in got), default=float("nan"))
        r["pbox_p95"] = max((g["p95"] for g in got), default=float("nan"))
        r["inside_pbox"] = bool(got) and r["pbox_p05"] <= r["paper"] <= r["pbox_p95"]


def _nominal_values(exp: Experiment) -> dict[str, Any]:
    """An experiment's run with every parameter at its default: its moving runs' own phase."""
    return {} if exp.nominal_phase_rad is None else {"contact.motion_phase_rad": exp.nominal_phase_rad}


def _run_nominal(
    out: Path,
    scheduler: str | None,
    duration_s: float | None,
    tick: Callable[[str, dict[str, Any]], None],
    fmus: dict[str, Path],
) -> tuple[dict[str, dict[str, Any]], int]:
    """Every experiment once with every parameter at its default (nominal/)."""
    from .sweep import run_points

    nominal, n = {}, 0
    for exp in EXPERIMENTS:
        r = run_points(
            exp.scenario,
            [_nominal_values(exp)],
            out / "nominal" / exp.name,
            workers=1,
            scheduler=scheduler,
            duration_s=duration_s,
            progress=False,
            on_point=tick,
            fmus=fmus,
        )
        nominal[exp.name] = r.rows[0]
        n += r.n_run
    return nominal, n


HALF_STEP_DIR = "nominal_half_step"
"""The nominal experiments again at half the communication step (calculation verification)."""


def _run_half_step(
    out: Path, duration_s: float | None, tick: Callable[[str, dict[str, Any]], None], fmus: dict[str, Path]
) -> tuple[dict[str, dict[str, Any]], int]:
    """Every experiment at the defaults with the step h/2 (HALF_STEP_DIR/), for u_num's step
    error (cosim.vv.step_uncertainty); a finished run is read back, not rerun."""
    from .run import DEFAULT_STEP_S, run_scenario

    rows, n = {}, 0
    for exp in EXPERIMENTS:
        folder = RunFolder(out / HALF_STEP_DIR / exp.name)
        if folder.metrics.is_file():
            rows[exp.name] = {**json.loads(folder.metrics.read_text()), "status": "ok"}
        else:
            try:
                m = run_scenario(
                    exp.scenario,
                    folder.root,
                    _nominal_values(exp),
                    h=DEFAULT_STEP_S / 2,
                    duration=duration_s,
                    fmus=fmus,
                )
                rows[exp.name] = {**m, "status": "ok"}
            except UserError as exc:  # reported as no step error, the validation goes on
                rows[exp.name] = {"status": "failed", "error": str(exc)}
            _prune(folder.root)
            n += 1
            tick("", {})  # as the sweep engine does: a run read back is no progress
    return rows, n


def _step_delta(nominal: dict[str, dict[str, Any]], half: dict[str, dict[str, Any]]) -> dict[str, float]:
    """S_h - S_h/2 of every statistic the nominal runs give at both steps."""
    if any(r.get("status") != "ok" for r in [*nominal.values(), *half.values()]):
        return {}
    a, b = statistics_of_sample(nominal, None), statistics_of_sample(half, None)
    return {k: a[k] - b[k] for k in a if math.isfinite(a[k]) and math.isfinite(b[k])}


def _fmu_checksums(fmus: dict[str, Path]) -> dict[str, str]:
    """Short sha256 of each component FMU: which plant the runs belong to."""
    from .system import COMPONENTS, sha256

    return {m: sha256(p)[:16] for m, p in sorted(fmus.items()) if m in COMPONENTS.values()}


CHUNK_SAMPLES = 20
"""Samples run together: every experiment for samples 0-19, then for 20-39, ... so that a call
stopped at any point leaves complete samples behind (a rerun reuses them)."""


def _run_scans(
    runs_dir: Path,
    entries: list[Uncertain],
    cfg: Config,
    seed: int,
    workers: int,
    scheduler: str | None,
    duration_s: float | None,
    tick: Callable[[str, dict[str, Any]], None],
    fmus: dict[str, Path],
) -> dict[str, Any]:
    """Every experiment's sample points of one configuration through the sweep engine, in chunks
    of CHUNK_SAMPLES samples; the sweep rows per experiment and how many runs this call
    co-simulated. Each call passes the points from sample 0 on, so a point's id (its index and
    values) never depends on the chunking and finished points are skipped."""
    from .sweep import run_points

    rows: dict[str, list[dict[str, Any]]] = {}
    n_run = 0
    samples = cfg.samples
    points = {
        e.name: [_point(entries, e, seed, i, _fixed(entries, cfg, e.kind)) for i in range(samples)] for e in EXPERIMENTS
    }
    for end in range(min(CHUNK_SAMPLES, samples), samples + CHUNK_SAMPLES, CHUNK_SAMPLES):
        for exp in EXPERIMENTS:
            folder = runs_dir / exp.name

            def done(pid: str, r: dict[str, Any], f: Path = folder) -> None:
                _prune(f / "points" / pid)
                tick(pid, r)

            res = run_points(
                exp.scenario,
                points[exp.name][: min(end, samples)],
                folder,
                workers=workers,
                scheduler=scheduler,
                duration_s=duration_s,
                progress=False,
                on_point=done,
                manifest={"experiment": exp.name, "seed": seed, "config": cfg.name or "default"},
                fmus=fmus,
            )
            rows[exp.name] = res.rows
            n_run += res.n_run
    for exp in EXPERIMENTS:  # points finished by an earlier call that stopped before pruning
        for row in rows[exp.name]:
            _prune(runs_dir / exp.name / "points" / row["point"])
    return {"rows": rows, "n_run": n_run, "runs_dir": runs_dir}


def _scans_as_branch(src: dict[str, Any], cfg: Config, tick: Callable[[str, dict[str, Any]], None]) -> dict[str, Any]:
    """The scans ``src`` of another configuration read as ``cfg``'s observation branch: each finished
    run's reported-force statistics replaced by those its metrics.json holds for cfg's settings
    (cosim.metrics.metrics_as_branch; the other branch keys as the source ran them)."""
    from robust_core.params import OBSERVATION_BRANCH_KEYS

    from .metrics import BRANCH_FORCE_KEYS, metrics_as_branch

    rows: dict[str, list[dict[str, Any]]] = {}
    for exp, rs in src["rows"].items():
        rows[exp] = []
        for r in rs[: cfg.samples]:  # sample i's points do not depend on how many samples a set has
            if r.get("status") == "ok":
                d = src["runs_dir"] / exp / "points" / r["point"]
                settings = {k: cfg.settings[k] for k in OBSERVATION_BRANCH_KEYS if k in cfg.settings}
                if len(settings) < len(OBSERVATION_BRANCH_KEYS):  # the others as the source ran them
                    ran = json.loads(RunFolder(d).params.read_text())  # {group: {name: value}}
                    settings = {
                        k: bool(settings.get(k, ran[k.split(".")[0]][k.split(".")[1]])) for k in OBSERVATION_BRANCH_KEYS
                    }
                b = metrics_as_branch(json.loads(RunFolder(d).metrics.read_text()), settings)
                r = {**r, **{k: b[k] for k in BRANCH_FORCE_KEYS}, "observation_branch": b["observation_branch"]}
            rows[exp].append(r)
            tick(r.get("point", ""), r)
    return {"rows": rows, "n_run": 0, "runs_dir": src["runs_dir"], "shared": True}


def _accuracy_or_none(
    entries: list[Uncertain], seed: int, index: int, fixed: dict[str, Any] | None = None
) -> dict[str, float] | None:
    try:
        return _accuracy(entries, seed, index, fixed)
    except UserError:  # no shaft found: the sample has no accuracy statistic
        return None


def _clopper_pearson(k: int, n: int, conf: float = 0.95) -> list[float]:
    """The two-sided exact interval (robust_core.binomial); NaN for no sample."""
    from robust_core.binomial import clopper_pearson

    return [float("nan"), float("nan")] if n == 0 else list(clopper_pearson(k, n, conf))


def _per_sample(
    rows: dict[str, list[dict[str, Any]]], acc: list[dict[str, float] | None], samples: int
) -> tuple[list[dict[str, float] | None], list[dict[str, Any]], dict[str, str], dict[str, Any]]:
    """Each sample's statistics (None if one of its runs failed), the failures, why a kind has
    no data (the first sample's reason) and the contact-loss outcome per kind."""
    per_sample: list[dict[str, float] | None] = []
    failures = []
    reasons: dict[str, str] = {}
    lost = {"static": [0, 0, 0], "moving": [0, 0, 0]}  # samples with a loss, samples, runs lost
    for i in range(samples):
        runs = {e: rows[e][i] for e in rows}
        bad = {e: r.get("error", "") for e, r in runs.items() if r.get("status") != "ok"}
        if bad:
            failures.append({"sample": i, "runs": bad})
            per_sample.append(None)
            continue
        for kind, why in no_data_reasons(runs).items():
            if why and kind not in reasons:
                reasons[kind] = why
        for kind in lost:
            rs = [runs[e.name] for e in EXPERIMENTS if e.kind == kind]
            n_lost = sum(lost_contact(r) for r in rs)
            lost[kind][0] += n_lost > 0
            lost[kind][1] += 1
            lost[kind][2] += n_lost
        per_sample.append(statistics_of_sample(runs, acc[i]))
    loss = {
        kind: {
            "samples_with_loss": k,
            "samples": n,
            "runs_lost": r,
            "p_sample": k / n if n else None,
            "p_sample_ci95": _clopper_pearson(k, n),
            "paper": "0 lost: the paper's runs kept contact throughout (Sec. III)",
        }
        for kind, (k, n, r) in lost.items()
    }
    return per_sample, failures, reasons, loss


def _rows(
    per_sample: list[dict[str, float] | None],
    good: list[int],
    features: dict[str, dict[str, np.ndarray]] | None,
    reasons: dict[str, str] | None = None,
    control: list[dict[str, float] | None] | None = None,
) -> list[dict[str, Any]]:
    """Rows of one run set: each statistic's band beside the paper's value, with its budget; a
    corner's band through the nominal set ``control`` it is paired with (robust_core.cv_band)."""
    from robust_core.cv_band import paired_band

    rows = []
    reasons = reasons or {}
    for j, stat in enumerate(STATISTICS):
        y = [per_sample[i][stat.key] for i in good]
        if control is None:
            b = {**band(y), "r2": None, "method": "order statistics of the set's own samples"}
        else:
            pairs = [
                (control[i][stat.key], per_sample[i][stat.key]) for i in good if i < len(control) and control[i]
            ]  # a corner with more samples than its nominal set pairs only the samples both have
            # every statistic is of magnitudes (|F_zU|, its spread, a distance): none below 0
            b = paired_band([c[stat.key] for c in control if c is not None], pairs, seed=j, low=0.0)
        inside = inside_band(b, stat.paper)
        if features is not None and b["n"]:
            shares = variance_shares(y, _features_for(stat, features))
        else:
            shares = {"shares": {}, "r2": None}
        kind = _stat_kind(stat)
        rows.append(
            {
                "statistic": stat.name,
                "key": stat.key,
                "unit": stat.unit,
                "paper": stat.paper,
                "paper_ref": f"{stat.paper_key}.{stat.paper_field} ({PAPER[stat.paper_key].where})",
                "definition": DEFINITIONS[stat.key],
                "median": b["median"],
                "p05": b["p05"],
                "p95": b["p95"],
                "inside": inside,
                "kind": stat.kind,
                "note": _note(stat, b, inside, reasons.get(kind, "")),
                "n_samples": b["n"],
                "p05_ci90": b["p05_ci"],
                "p95_ci90": b["p95_ci"],
                "band_method": b["method"],
                "band_r2": b["r2"],
                "variance_shares": shares["shares"],
                "variance_r2": shares["r2"],
            }
        )
    return rows


def _stat_kind(stat: Statistic) -> str:
    return (
        "accuracy"
        if stat.paper_key == "positioning_error_mm"
        else "moving"
        if stat.paper_key.startswith("moving")
        else "static"
    )


def _write_bands(runs_dir: Path, nominal_dir: Path, scans: dict[str, Any], good: list[int], out: Path) -> None:
    """bands.npz: Figs. 8-9's per-time bands over the complete samples (default branch) and the nominal run."""
    bands = {}
    for name in FIGURE_EXPERIMENTS:
        runs = [runs_dir / name / "points" / scans["rows"][name][i]["point"] for i in good]
        traces = [tr for d in runs if (tr := _trace(d))]
        if traces:
            bands.update({f"{name}/{k}": v for k, v in _bands(traces, 0.05).items()})
        pts = sorted((nominal_dir / name / "points").glob("*"))
        nt = _trace(pts[0]) if pts else None
        if nt:
            bands[f"{name}/nominal_t_s"], bands[f"{name}/nominal_force_N"], bands[f"{name}/nominal_probe_z_m"] = nt
    buf = io.BytesIO()
    np.savez_compressed(buf, **bands)
    atomic_write_bytes(out / VALIDATION_BANDS_NPZ, buf.getvalue())


def _envelope_method(run: dict[str, Any], configs: list[Config]) -> str:
    """How the p-box was made, in words (validation.json's ``envelope_method``)."""
    n = next((c.samples for c in configs if c.role == "corner"), 0)
    head = "p-box: lowest 5 % and highest 95 % quantile over every evaluated branch at the epistemic nominal and "
    if run["corner_design"] == "sobol":
        return (
            head + f"over {run['corners']} corners of the epistemic box per branch (scrambled Sobol points rounded "
            f"to the intervals' ends, seeded by --seed), {n} aleatory samples per corner"
        )
    k = len((run.get("screening") or {}).get("vertices") or [])
    return (
        head + f"over {k} vertices of the epistemic box per branch (at most {run['corners']}), {n} aleatory samples "
        f"each: every epistemic input screened one at a time at both ends of its interval ({run['screen_samples']} "
        "samples, common random numbers), then per branch and statistic the vertex that raises it and the one that "
        "lowers it (inputs whose effect exceeds 2 standard errors at the end it points to, the rest at nominal: the "
        "vertex method under monotone effects; interactions and non-monotone effects are not searched)"
    )


def closing_note(rows: list[dict[str, Any]]) -> str:
    """The finding in words: which predicted statistics stay outside their band, by how much,
    what the sampled effects explain of them and which effect would be needed."""
    out = [r for r in rows if r["kind"] == "predicted" and not r["inside"] and r["n_samples"]]
    empty = [r["statistic"] for r in rows if not r["n_samples"]]
    tail = f" No data: {', '.join(empty)}." if empty else ""
    if not out:
        return "Every predicted statistic with data contains the paper's value in its band." + tail
    parts = []
    for r in out:
        shares = {k: v for k, v in (r.get("variance_shares") or {}).items() if v is not None}
        top = ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(shares.items(), key=lambda kv: -kv[1])[:2])

        per = r.get("inside_branches", [])
        ins = [branch_slug(b["settings"]) or "default" for b in per if b["inside_pbox"]]
        outs = [branch_slug(b["settings"]) or "default" for b in per if b["plausible"] and not b["inside_pbox"]]
        why = (
            ("" if ins else " " + r["note"].split("): ", 1)[-1])
            if r["note"].startswith("predicted; the paper's value is") and not r["inside_nominal"]
            else ""
        )
        parts.append(
            f"{r['statistic']}: paper {r['paper']:.3g} {r['unit']}, default branch's band {r['p05']:.3g}-"
            f"{r['p95']:.3g}, p-box {r.get('pbox_p05', float('nan')):.3g}-{r.get('pbox_p95', float('nan')):.3g}; "
            f"outside the p-box of {'; '.join(outs) or 'no branch'}; inside in {'; '.join(ins) or 'no branch'} "
            f"(largest variance shares in the default branch: {top or 'n/a'}).{why}"
        )
    return (
        f"{len(out)} predicted statistic(s) are outside the p-box (5-95 % band and epistemic corners) of at "
        "least one plausible branch with the sourced inputs: the sources do not settle which branch holds, so "
        "these rows are not reproduced; widening an input beyond its source is not done here. "
        + " | ".join(parts)
        + tail
    )


def _finite_or_null(v: Any) -> Any:
    """JSON-ready copy: numpy scalars as Python numbers, NaN and infinities as null (strict JSON)."""
    if isinstance(v, dict):
        return {k: _finite_or_null(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_null(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _features(entries: list[Uncertain], good: list[int], seed: int) -> dict[str, dict[str, np.ndarray]]:
    """Per effect and experiment kind ("static", "moving", "accuracy"): the drawn values of the
    good samples as regression columns (variance_shares)."""
    out: dict[str, dict[str, np.ndarray]] = {"static": {}, "moving": {}, "accuracy": {}}
    for kind in out:
        exps = [e for e in EXPERIMENTS if e.kind == kind] if kind != "accuracy" else []
        cols: dict[str, list[np.ndarray]] = {}
        for u in entries:
            if not u.applies(kind):
                continue
            if u.nature != "aleatory" or u.dist == "randint":  # fixed per run set, or a seed
                continue
            draws = (
                [[draw_sample(entries, seed, i)[u.key] for i in good]]
                if u.scope == "sample"
                else [[draw_run(entries, seed, i, e.run)[u.key] for i in good] for e in exps]
            )
            for q in draws:
                x = np.array([_vector(u.value(v), u) for v in q]).reshape(len(good), -1)
                if u.key.endswith("_phase_rad"):
                    x = np.column_stack([np.cos(x), np.sin(x)])
                cols.setdefault(u.effect, []).append(x)
        out[kind] = {k: np.hstack(v) for k, v in cols.items()}
    return out


def _vector(v: Any, u: Uncertain) -> list[float]:
    """Regression columns of one drawn value: each independent element (a repeated scalar once;
    a switch as 0/1)."""
    if isinstance(v, tuple):
        return [float(x) for x in v] if u.size > 1 else [float(v[0])]
    return [float(v)]


def _features_for(stat: Statistic, features: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return features[_stat_kind(stat)]


def _nominal_stats(nominal: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The statistics with every parameter at its default (the paper experiments of ``robust run``)."""
    if any(r.get("status") != "ok" for r in nominal.values()):
        return {"failed": {k: r.get("error", "") for k, r in nominal.items() if r.get("status") != "ok"}}
    s = statistics_of_sample(nominal, None)
    return {k: v for k, v in s.items() if math.isfinite(v)}
