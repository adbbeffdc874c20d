"""ρ of every requirement at a batch of parameter points: by co-simulation through the sweep
engine (``cosim.sweep.run_points``), or by a plain function (the analytic checks of the methods).

A co-simulated point runs in its folder ``FOLDER/points/<id>/``; in the worker, right after the
co-simulation, :func:`evaluate_point` reads its trace, monitors the STL requirements, evaluates
the analysis requirements at the point's parameters and writes ``rho_<digest>.json``, which
marks the point finished for that set of requirements (a rerun skips it; a spec with other
requirements reruns it). Unless traces are kept, the bulky files of the point (the
.ssp, the surface, the results, the scan record) are removed then: a point is replayable from its
``params.json``. A failed point (co-simulation or evaluation error) is recorded with its
``error.txt`` and comes back with ``rho = None``; the methods count it as a violation.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robust_core.io.atomic import atomic_write_text

__all__ = [
    "Sample",
    "CosimEvaluator",
    "FunctionEvaluator",
    "evaluate_point",
    "write_params_file",
    "read_params_file",
    "analysis_region",
    "BULKY_FILES",
    "encode_rho",
    "decode_rho",
]

BULKY_FILES = ("system_ssp", "surface_bin", "results_npz", "record")
"""RunFolder files of a point removed after its evaluation unless traces are kept (~2.8 MB a point)."""


@dataclass
class Sample:
    values: dict[str, float]
    rho: dict[str, float] | None
    """Requirement name -> ρ; None when the point failed."""
    dir: Path | None = None
    error: str = ""
    warnings: tuple[str, ...] = ()
    """The kinds of the run's metrics.json warnings (``warning_kinds``), one per warning."""
    flags: dict[str, list[str]] = field(default_factory=dict)
    """Requirement name -> the monitor's flags on this run (``verify.stl.FLAGS``; analysis
    requirements: 'no-crossover' for a margin without crossover, ρ = +inf)."""


def analysis_region(scenario: str) -> str:
    """The built-in region whose first pose the analysis requirements are evaluated at (the
    scenario's own for a built-in surface; the neck, the analysis's default pose, otherwise)."""
    from cosim.scenarios import resolve_scenario

    return resolve_scenario(scenario).analysis_region


def rho_file(requirements: tuple[tuple[str, str, str], ...]) -> str:
    """The name of a point's ρ file for this set of (name, kind, text) requirements."""
    import hashlib

    return f"rho_{hashlib.sha1(json.dumps(requirements).encode()).hexdigest()[:10]}.json"


def evaluate_point(
    point_dir: str,
    metrics: dict[str, Any],
    *,
    requirements: tuple[tuple[str, str, str], ...],
    region: str,
    keep_traces: bool,
) -> None:
    """ρ of each (name, kind, text) requirement on the co-simulation in ``point_dir``: its rho file."""
    from robust_core.io.run_folder import RunFolder
    from robust_core.params import SimParams

    from .analysis_req import analysis_rho, analysis_values, parse_analysis
    from .signals import load_trace
    from .stl import monitor, parse_stl

    out = Path(point_dir)
    rho: dict[str, float] = {}
    flags: dict[str, list[str]] = {}
    values = None
    stl = {name: parse_stl(text) for name, kind, text in requirements if kind == "stl"}
    if stl:
        trace = load_trace(out, sorted({sig for r in stl.values() for sig in r.signals}))
    for name, kind, text in requirements:
        if kind == "stl":
            rho[name], flags[name] = monitor(stl[name], trace)
        else:
            if values is None:
                params = SimParams.from_dict(json.loads(RunFolder(out).params.read_text()))
                values = analysis_values(params, region)
            rho[name] = analysis_rho(parse_analysis(text), values)
            flags[name] = ["no-crossover"] if rho[name] == math.inf else []
    warnings = list(metrics.get("warnings") or [])
    kinds = list(metrics.get("warning_kinds") or ["unclassified"] * len(warnings))
    doc = {
        "requirements": requirements,
        "rho": {k: encode_rho(v) for k, v in rho.items()},
        "analysis": values,
        "flags": flags,
        "warning_kinds": kinds,
        "warnings": warnings,
    }
    atomic_write_text(out / rho_file(requirements), json.dumps(doc, indent=2))
    if not keep_traces:
        for f in BULKY_FILES:
            getattr(RunFolder(out), f).unlink(missing_ok=True)


class CosimEvaluator:
    """ρ by co-simulation of ``spec.scenario`` with ``spec.fixed``, local workers or Dask.

    ``fmus``: the built system (name -> .fmu path, ``models.build.build_fmus()`` at the top: the
    CLI or ``verify.api``); every batch and every point runs these, none checks the build.
    Local workers are one process pool kept for the evaluator's life (``close()``, or use it as a
    context manager), forked after the scenario's path and posture and the analysis's models are
    warm, so an optimiser's small batches do not pay a pool start each."""

    def __init__(
        self,
        spec,
        *,
        fmus: dict[str, Path],
        workers: int | None = None,
        scheduler: str | None = None,
        progress: bool = True,
    ):
        self.spec, self.scheduler, self.progress = spec, scheduler, progress
        self.fmus = dict(fmus)
        self.workers = workers or spec.workers
        self.region = analysis_region(spec.scenario)
        self.n_run = 0
        self._pool = None

    def _ensure_pool(self):
        if self._pool is None and self.scheduler is None:
            from concurrent.futures import ProcessPoolExecutor

            from cosim.sweep import FORK, warm_caches

            warm_caches(self.spec.scenario, self.spec.fixed, fmus=self.fmus)
            if any(r.kind == "analysis" for r in self.spec.requirements.values()):
                from cosim.scenarios import get_scenario
                from robust_core.params import SimParams

                from .analysis_req import analysis_values

                analysis_values(
                    SimParams().with_values({**get_scenario(self.spec.scenario).values, **self.spec.fixed}), self.region
                )
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=FORK)
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __call__(
        self, points: list[dict[str, Any]], folder: Path, keep_traces: bool = False, scenario: str | None = None
    ) -> list[Sample]:
        """One Sample per point; ``scenario``: another scenario file than the spec's (a body-motion
        candidate of verify.motion)."""
        from cosim.sweep import run_points

        spec = self.spec
        reqs = tuple((r.name, r.kind, r.text) for r in spec.requirements.values())
        post = functools.partial(evaluate_point, requirements=reqs, region=self.region, keep_traces=keep_traces)
        res = run_points(
            scenario or spec.scenario,
            points,
            folder,
            workers=self.workers,
            scheduler=self.scheduler,
            fixed=spec.fixed,
            duration_s=spec.duration_s,
            progress=self.progress,
            post_point=post,
            done_file=rho_file(reqs),
            manifest={"verify_spec": spec.path},
            pool=self._ensure_pool(),
            fmus=self.fmus,
        )
        self.n_run += res.n_run
        out = []
        for p, row in zip(points, res.rows):
            d = Path(folder) / "points" / row["point"]
            if row["status"] == "ok":
                doc = json.loads((d / rho_file(reqs)).read_text())
                out.append(
                    Sample(
                        p,
                        {k: decode_rho(v) for k, v in doc["rho"].items()},
                        d,
                        warnings=tuple(doc.get("warning_kinds", ())),
                        flags=doc.get("flags", {}),
                    )
                )
            else:
                out.append(Sample(p, None, d, str(row.get("error", "")) or "not run"))
        return out


class FunctionEvaluator:
    """ρ from ``fn(point) -> {requirement: ρ}``: the same methods on a function known in closed form."""

    def __init__(self, fn: Callable[[dict[str, float]], dict[str, float]]):
        self.fn = fn
        self.n_run = 0

    def __call__(
        self, points: list[dict[str, Any]], folder: Path | None = None, keep_traces: bool = False
    ) -> list[Sample]:
        out = []
        for p in points:
            self.n_run += 1
            try:
                out.append(Sample(dict(p), {k: float(v) for k, v in self.fn(dict(p)).items()}))
            except Exception as exc:  # a failing point is data, as in the co-simulation
                out.append(Sample(dict(p), None, None, f"{type(exc).__name__}: {exc}"))
        return out


def encode_rho(x: float | None) -> float | str | None:
    """ρ for JSON: a finite float as is, ±inf as the strings "inf" / "-inf", NaN as "nan"; None
    (not computed) stays null."""
    if x is None:
        return None
    x = float(x)
    if math.isfinite(x):
        return x
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def decode_rho(x: float | str | None) -> float | None:
    """The inverse of :func:`encode_rho`."""
    return None if x is None else float(x)


def violated(sample: Sample, name: str) -> bool:
    """A failed point counts as a violation (it did not show the requirement holds)."""
    return sample.rho is None or not (sample.rho[name] >= 0)


def rho_or_nan(sample: Sample, name: str) -> float:
    return math.nan if sample.rho is None else sample.rho[name]


def write_params_file(
    path: Path,
    scenario: str,
    duration_s: float | None,
    point_dir: Path,
    extra: dict[str, Any] | None = None,
    point: dict[str, Any] | None = None,
) -> Path:
    """A replayable parameter file of the co-simulated point in ``point_dir``: the scenario, its
    run length and every parameter of the run as it was (params.json); ``robust scan --params
    FILE`` reruns it bit for bit."""
    from cosim.run import DEFAULT_STEP_S
    from robust_core.io.run_folder import RunFolder

    params_json = RunFolder(point_dir).params if point_dir is not None else None
    if params_json is not None and params_json.is_file():
        params = json.loads(params_json.read_text())
        values = {f"{g}.{k}": v for g, d in params.items() for k, v in d.items()}
    else:  # the run failed before it wrote its parameters: its scenario's changes replay it
        values = dict(point or {})
    doc = {
        "scenario": scenario,
        "duration_s": duration_s,
        "step_size_s": DEFAULT_STEP_S,
        "values": values,
        **(extra or {}),
    }
    return atomic_write_text(path, json.dumps(doc, indent=2))


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The scenario, duration_s, step_size_s and values of a parameter file; UserError naming it."""
    from robust_core.errors import UserError

    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise UserError(f"--params {p}: file not found") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"--params {p}: not a readable JSON parameter file ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("values"), dict) or not isinstance(doc.get("scenario"), str):
        raise UserError(f"--params {p}: expected a JSON object with 'scenario' and 'values' (as robust verify writes)")
    return doc
