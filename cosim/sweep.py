"""Parameter sweeps over one scenario: a grid of parameter points run in parallel.

Local worker processes by default; the same work goes to a Dask distributed cluster when a
scheduler address is given. Each point runs in its own folder ``OUT/points/<id>/``; a point
whose ``metrics.json`` exists is finished and is skipped on a rerun; a point that fails is
recorded with its error (``error.txt``) and the sweep goes on. The table ``OUT/sweep.csv``
has one row per point: the point's parameters, then every metric of its ``metrics.json``
(imaging metrics too when the sweep asks for them), then ``status`` and ``error``.

No point is lost: each ends ``ok``, ``failed`` (with the reason: its own error, a worker that
died under it, Dask's ``KilledWorker``) or ``pending`` (not run: the sweep was interrupted or
the cluster had no workers). Ctrl-C cancels the queued points at once, stops the running ones
and rewrites the table. Workers get absolute paths. The grid is bounded (MAX_SWEEP_POINTS).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.io.atomic import atomic_write_text
from robust_core.io.run_folder import RunFolder
from robust_core.params import SimParams

__all__ = [
    "SweepAxis",
    "parse_axis",
    "grid_points",
    "run_sweep",
    "run_points",
    "read_table",
    "SweepResult",
    "MAX_SWEEP_POINTS",
    "SCHEDULER_TIMEOUT_S",
    "NO_WORKERS_TIMEOUT_S",
    "warm_caches",
    "FORK",
]

_TABLE_EVERY_POINT = 64
"""Up to this many points the table is rewritten after every point; beyond, every this many
points (rewriting a table of N rows N times is quadratic) and at the end."""

MAX_SWEEP_POINTS = 10_000
"""Most points one sweep may have (stated assumption: a scan point costs seconds to minutes of
CPU and ~1-200 MB of disk, so 10 000 points are already days of work on a small cluster; a larger
grid is almost always a typo in N, which once took 23.6 GB of memory before any point ran)."""
SCHEDULER_TIMEOUT_S = 20.0
"""How long to try to reach a Dask scheduler before giving up (s)."""
NO_WORKERS_TIMEOUT_S = 60.0
"""How long a Dask sweep waits for a worker, at the start or after every worker was lost (s)."""


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter: a dotted key of SimParams (SI units, as its name says) and its values."""

    key: str
    values: tuple[float, ...]


def parse_axis(spec: str) -> SweepAxis:
    """``KEY=START:STOP:N`` (N evenly spaced values, both ends included) or ``KEY=V1,V2,...``."""
    key, sep, rng = spec.partition("=")
    key = key.strip()
    if not sep or not key or not rng:
        raise UserError(f"--param {spec!r}: expected KEY=START:STOP:N or KEY=V1,V2,...")
    try:
        if ":" in rng:
            parts = rng.split(":")
            if len(parts) != 3:
                raise ValueError("START:STOP:N needs three fields")
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError("N must be >= 1")
            if n > MAX_SWEEP_POINTS:
                raise ValueError(f"N = {n} is above the limit of {MAX_SWEEP_POINTS} points per sweep")
            values = tuple(float(v) for v in np.linspace(start, stop, n))
        else:
            values = tuple(float(v) for v in rng.split(",") if v.strip())
    except ValueError as exc:
        raise UserError(f"--param {spec!r}: {exc}") from None
    if not values or not all(np.isfinite(values)):
        raise UserError(f"--param {spec!r}: values must be finite numbers")
    SimParams().with_values({key: values[0]})  # names an unknown key or a bad value now, not in a worker
    return SweepAxis(key, values)


def grid_points(axes: Iterable[SweepAxis]) -> list[dict[str, float]]:
    """The full grid, last axis fastest."""
    axes = list(axes)
    if not axes:
        raise UserError("a sweep needs at least one --param")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise UserError(f"a parameter is swept twice: {keys}")
    n = math.prod(len(a.values) for a in axes)
    if n > MAX_SWEEP_POINTS:
        raise UserError(
            f"the grid has {n} points, above the limit of {MAX_SWEEP_POINTS} points per sweep "
            f"({' x '.join(str(len(a.values)) for a in axes)})"
        )
    return [dict(zip(keys, combo)) for combo in itertools.product(*(a.values for a in axes))]


def _point_id(index: int, point: dict[str, float]) -> str:
    digest = hashlib.sha1(json.dumps(point, sort_keys=True).encode()).hexdigest()[:8]
    return f"p{index:04d}_{digest}"


FORK = multiprocessing.get_context("fork")
"""Workers are forked so they inherit the parent's warm caches (see warm_caches)."""


def _scenario_arg(sc) -> str:
    """What the workers resolve the scenario from: a built-in's name, or its file's absolute path
    (a worker's current folder, or a Dask worker's, need not be the caller's)."""
    if not sc.source:
        raise UserError(f"scenario {sc.name}: not read from a file; a sweep's workers need its name or file")
    return sc.source


def warm_caches(
    scenario: str, fixed: dict[str, Any], first: dict[str, Any] | None = None, fmus: dict[str, Path] | None = None
) -> None:
    """Prepare the scenario once here, before the workers fork: the camera capture, the planned
    path and the start posture are cached per process, so forked workers inherit them instead
    of each recomputing the same seconds of work. ``first``: the first point's values, prepared
    with ``fixed`` so that none of this work is wasted when the points vary what it depends on
    (camera.noise_seed: each point its own capture); if that point cannot be prepared (its own
    error, reported when it runs) the fixed values alone are. ``fmus``: the built FMUs (default:
    built here)."""
    import tempfile

    from cosim.run import prepare_scenario

    with tempfile.TemporaryDirectory() as tmp:
        if first:
            try:
                prepare_scenario(scenario, tmp, {**fixed, **first}, fmus=fmus)
                return
            except Exception:  # the point fails as data in its worker, with its message
                pass
        prepare_scenario(scenario, tmp, fixed, fmus=fmus)


def _run_point(
    scenario: str,
    point: dict[str, float],
    fixed: dict[str, Any],
    point_dir: str,
    imaging: Callable[[Path], dict[str, Any]] | None,
    duration_s: float | None,
    post_point: Callable[[str, dict[str, Any]], None] | None = None,
    fmus: dict[str, Path] | None = None,
) -> dict[str, Any]:
    """Run one point in its folder with the FMUs ``fmus`` (name -> path, built by the caller:
    a worker never builds); never raises (errors come back as data)."""
    from cosim.run import run_scenario  # imported in the worker

    t0 = time.perf_counter()
    out = Path(point_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        metrics = dict(run_scenario(scenario, out, {**fixed, **point}, duration=duration_s, progress=False, fmus=fmus))
        if imaging is not None:
            seg = imaging(out)
            metrics["iou_jugular"] = seg.get("iou_jugular")
        if post_point is not None:
            post_point(str(out), metrics)
        (out / "error.txt").unlink(missing_ok=True)
        return {"status": "ok", "metrics": metrics, "wall_s": time.perf_counter() - t0}
    except KeyboardInterrupt:  # not the point's failure: it stays pending, a rerun runs it
        (out / "error.txt").unlink(missing_ok=True)
        return {"status": "pending", "error": "interrupted", "wall_s": time.perf_counter() - t0}
    except BaseException as exc:  # a failed point is data, the sweep goes on
        message = f"{type(exc).__name__}: {exc}"
        atomic_write_text(out / "error.txt", message + "\n\n" + traceback.format_exc())
        return {"status": "failed", "error": message, "wall_s": time.perf_counter() - t0}


@dataclass
class SweepResult:
    table_path: Path
    rows: list[dict[str, Any]]
    wall_time_s: float
    n_run: int
    n_skipped: int
    n_failed: int


def _row(point: dict[str, float], point_id: str, out: Path, done_file: str | None = None) -> dict[str, Any]:
    pdir = out / "points" / point_id
    row: dict[str, Any] = {"point": point_id, **point}
    metrics_path = RunFolder(pdir).metrics
    err_path = pdir / "error.txt"
    if metrics_path.exists() and (done_file is None or (pdir / done_file).exists()):
        metrics = json.loads(metrics_path.read_text())
        row.update({k: v for k, v in metrics.items() if not isinstance(v, (dict, list))})
        row["warnings"] = "; ".join(metrics.get("warnings", []))
        row["status"], row["error"] = "ok", ""
    elif err_path.exists():
        row["status"], row["error"] = "failed", (err_path.read_text().splitlines() or ["failed"])[0]
    else:
        row["status"], row["error"] = "pending", ""
    return row


def _write_table(out: Path, rows: list[dict[str, Any]]) -> Path:
    cols: list[str] = []
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    tail = [c for c in ("warnings", "status", "error") if c in cols]
    cols = [c for c in cols if c not in tail] + tail
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    w.writerows(rows)
    return atomic_write_text(out / "sweep.csv", buf.getvalue())


def read_table(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a sweep.csv with numbers as floats."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in r.items():
                try:
                    row[k] = float(v)
                except (TypeError, ValueError):
                    row[k] = v
            rows.append(row)
    return rows


def _check_same_settings(out: Path, settings: dict[str, Any]) -> None:
    """A point's id hashes only its swept values, so a rerun into ``out`` reuses every finished
    point: that is a resume only if the scenario, the fixed overrides, the run length and the
    imaging flag are those of the sweep already there (its sweep.json)."""
    path = out / "sweep.json"
    if not path.is_file():
        return
    try:
        prev = json.loads(path.read_text())
    except ValueError as exc:
        raise UserError(
            f"{path}: not valid JSON ({exc}); cannot tell whether its points belong to this sweep"
        ) from None
    now = json.loads(json.dumps(settings, default=float))
    for key, value in now.items():
        if prev.get(key) != value:
            raise UserError(
                f"{out} holds a sweep with {key} = {prev.get(key)!r}, this one has {value!r}: its "
                "finished points would be reused as this sweep's; choose another output folder"
            )


def run_sweep(
    scenario: str,
    axes: Iterable[SweepAxis],
    out_dir: str | os.PathLike,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    fixed: dict[str, Any] | None = None,
    imaging: bool = False,
    duration_s: float | None = None,
    progress: bool = True,
    on_point: Callable[[str, dict[str, Any]], None] | None = None,
    imaging_stage: Callable[[Path], dict[str, Any]] | None = None,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
    no_workers_timeout_s: float = NO_WORKERS_TIMEOUT_S,
) -> SweepResult:
    """Run the grid of ``axes`` on ``scenario``; returns the table and counts.

    ``fixed`` holds overrides applied at every point; ``duration_s`` overrides the scenario's run
    length (s). ``workers`` local processes run the points
    unless ``scheduler`` (``tcp://HOST:PORT``) names a Dask distributed scheduler, which then gets
    the same tasks. Finished points (a ``metrics.json`` in their folder) are not run again.
    ``imaging``: after each scan, run ``imaging_stage(point_dir)`` (the run folder's imaging stage,
    ``stages.reconstruct.reconstruct_run``, which lives above this layer and so is passed in) and
    add its ``iou_jugular`` to the point's metrics. ``scheduler_timeout_s``: how long to try to
    reach the scheduler; ``no_workers_timeout_s``: how long to wait when it has no worker (then
    the unrun points stay pending and UserError says so).
    """
    axes = list(axes)  # run_points checks scenario, workers and imaging before any work
    return run_points(
        scenario,
        grid_points(axes),
        out_dir,
        workers=workers,
        scheduler=scheduler,
        fixed=fixed,
        imaging=imaging,
        duration_s=duration_s,
        progress=progress,
        on_point=on_point,
        imaging_stage=imaging_stage,
        scheduler_timeout_s=scheduler_timeout_s,
        no_workers_timeout_s=no_workers_timeout_s,
        manifest={"axes": [{"key": a.key, "values": list(a.values)} for a in axes]},
    )


def run_points(
    scenario: str,
    points: list[dict[str, Any]],
    out_dir: str | os.PathLike,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    fixed: dict[str, Any] | None = None,
    imaging: bool = False,
    duration_s: float | None = None,
    progress: bool = True,
    on_point: Callable[[str, dict[str, Any]], None] | None = None,
    imaging_stage: Callable[[Path], dict[str, Any]] | None = None,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
    no_workers_timeout_s: float = NO_WORKERS_TIMEOUT_S,
    post_point: Callable[[str, dict[str, Any]], None] | None = None,
    done_file: str | None = None,
    manifest: dict[str, Any] | None = None,
    pool: ProcessPoolExecutor | None = None,
    fmus: dict[str, str | os.PathLike] | None = None,
) -> SweepResult:
    """Run an explicit list of parameter points (dotted key -> value each) on ``scenario``: the
    engine of :func:`run_sweep`, for point sets that are not a grid (Monte Carlo samples, an
    optimiser's candidates). Same folders, table, resume, failure recording and Dask support.

    ``post_point(point_dir, metrics)``, if given, runs in the worker after a point's
    co-simulation (a module-level function or a partial of one, so it pickles to a Dask worker);
    it writes ``done_file`` into the point's folder, which then marks the point finished
    (default: the point's metrics.json). An exception in it fails the point like a failed
    co-simulation. ``manifest`` adds keys to ``sweep.json``. ``pool``: a local process pool the
    caller keeps across calls (an optimiser's batches), forked after :func:`warm_caches`;
    default, one per call. ``fmus``: the built FMUs (name -> path, ``models.build.build_fmus()``)
    every point runs; a caller that runs many batches (verify) builds once and passes them, so no
    batch and no point checks the build; default: built here, once per call, never in a worker.
    """
    scenario, same, post, fixed, points = _check_points(scenario, points, workers, fixed, imaging, imaging_stage)
    settings = {"scenario": scenario, **same, "fixed": fixed, "imaging": imaging, "duration_s": duration_s}
    out, ids, todo = _start_sweep(out_dir, settings, manifest, points, done_file)
    if fmus is None:
        from models.build import build_fmus  # build once here, never racing in the workers

        fmus = build_fmus()
    fmus = {name: Path(path) for name, path in fmus.items()}
    task = (scenario, fixed, post, duration_s, post_point, fmus)
    timeouts = (scheduler_timeout_s, no_workers_timeout_s)
    return _run_todo(out, ids, points, todo, done_file, task, workers, scheduler, timeouts, pool, progress, on_point)


def _check_points(scenario, points, workers, fixed, imaging, imaging_stage):
    """run_points' arguments checked before any work: returns (scenario argument, the settings
    that name a scenario file's content, the imaging stage or None, fixed values, points)."""
    from cosim.scenarios import SCENARIOS, resolve_scenario, scenario_digest  # a bad scenario named before any work

    sc = resolve_scenario(scenario)
    scenario = _scenario_arg(sc)
    # a file's content can change under its path: a rerun resumes only the same scenario
    same = {} if sc.source in SCENARIOS else {"scenario_sha256": scenario_digest(sc)}
    if workers < 1:
        raise UserError(f"workers must be >= 1, got {workers}")
    if imaging and imaging_stage is None:
        raise UserError("imaging=True needs imaging_stage (the imaging stage, stages.reconstruct.reconstruct_run)")
    post = imaging_stage if imaging else None
    fixed = dict(fixed or {})
    if fixed:
        SimParams().with_values(fixed)
    points = [dict(p) for p in points]
    if not points:
        raise UserError("no parameter points to run")
    if len(points) > MAX_SWEEP_POINTS:
        raise UserError(f"{len(points)} points, above the limit of {MAX_SWEEP_POINTS} points per sweep")
    return scenario, same, post, fixed, points


def _start_sweep(out_dir, settings: dict[str, Any], manifest, points: list[dict[str, Any]], done_file):
    """The sweep folder checked (the same settings as an earlier run's) and sweep.json written:
    returns (folder, point ids, the (id, point) pairs not yet finished)."""
    from robust_core.io.outdir import check_out_dir

    out = check_out_dir(out_dir)  # absolute: the workers have other working folders
    _check_same_settings(out, settings)
    (out / "points").mkdir(parents=True, exist_ok=True)
    ids = [_point_id(i, p) for i, p in enumerate(points)]
    same = {k: v for k, v in settings.items() if k == "scenario_sha256"}
    doc = {
        "scenario": settings["scenario"],
        **same,
        **(manifest or {}),
        "fixed": settings["fixed"],
        "imaging": settings["imaging"],
        "duration_s": settings["duration_s"],
        "points": dict(zip(ids, points)),
    }
    atomic_write_text(out / "sweep.json", json.dumps(doc, indent=2, default=float))
    todo = [
        (pid, p)
        for pid, p in zip(ids, points)
        if not (out / "points" / pid / done_file if done_file else RunFolder(out / "points" / pid).metrics).exists()
    ]
    return out, ids, todo


def _run_todo(out, ids, points, todo, done_file, task, workers, scheduler, timeouts, pool, progress, on_point):
    """The unfinished points run (on Dask with ``scheduler``, else in local processes), the
    table written as they finish and at the end: returns the SweepResult."""
    t0 = time.perf_counter()
    n_failed = 0
    done = 0

    def rows_now() -> list[dict[str, Any]]:
        """Every point's table row as its folder is now."""
        return [_row(p, i, out, done_file) for i, p in zip(ids, points)]

    def finished(pid: str, result: dict[str, Any]) -> None:
        nonlocal n_failed, done
        done += 1
        if result["status"] == "failed":
            n_failed += 1
        if progress:
            tag = {"ok": "ok", "pending": "interrupted"}.get(result["status"], f"FAILED ({result.get('error')})")
            print(f"[sweep] {done}/{len(todo)} {pid} {tag} in {result['wall_s']:.1f} s", file=sys.stderr)
        if len(todo) <= _TABLE_EVERY_POINT or done % _TABLE_EVERY_POINT == 0:
            _write_table(out, rows_now())
        if on_point:
            on_point(pid, result)

    def lost(pid: str, reason: str) -> None:
        """A point whose worker died under it: failed, with the reason, in its folder."""
        atomic_write_text(out / "points" / pid / "error.txt", reason + "\n")
        finished(pid, {"status": "failed", "error": reason, "wall_s": 0.0})

    try:
        if todo and scheduler:
            _run_on_dask(scheduler, todo, out, finished, lost, task, *timeouts)
        elif todo:
            if pool is None:
                warm_caches(task[0], task[1], todo[0][1], fmus=task[5])
            _run_local(workers, todo, out, finished, lost, task, pool)
    except BaseException:
        _write_table(out, rows_now())  # every point as it is now
        raise
    rows = rows_now()
    table = _write_table(out, rows)
    return SweepResult(table, rows, time.perf_counter() - t0, len(todo), len(points) - len(todo), n_failed)


def _run_local(
    workers: int, todo: list, out: Path, finished, lost, task: tuple, kept: ProcessPoolExecutor | None = None
) -> None:
    from concurrent.futures.process import BrokenProcessPool

    scenario, fixed, post, duration_s, post_point, fmus = task
    pool = kept or ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=FORK)
    try:
        pending = {
            pool.submit(
                _run_point, scenario, p, fixed, str(out / "points" / pid), post, duration_s, post_point, fmus
            ): pid
            for pid, p in todo
        }
        while pending:
            ready, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in ready:
                pid = pending.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool as exc:
                    lost(pid, f"the worker process died (BrokenProcessPool: {exc}); rerun the sweep to retry")
                    continue
                finished(pid, result)
    except BaseException:
        # Ctrl-C (or any error here): queued points never start, running ones are stopped now,
        # not after the pool has worked through its queue
        procs = list((getattr(pool, "_processes", None) or {}).values())  # no public API to stop them
        pool.shutdown(wait=False, cancel_futures=True)  # (which forgets the processes)
        for proc in procs:
            proc.terminate()
        raise
    if kept is None:
        pool.shutdown(wait=True)


def _run_on_dask(
    address: str,
    todo: list,
    out: Path,
    finished,
    lost,
    task: tuple,
    connect_timeout_s: float,
    no_workers_timeout_s: float,
) -> None:
    from distributed import Client

    scenario, fixed, post, duration_s, post_point, fmus = task
    try:
        client = Client(address, timeout=f"{connect_timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise UserError(f"Dask scheduler {address}: cannot connect within {connect_timeout_s:g} s ({exc})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=no_workers_timeout_s)
        except TimeoutError:
            raise UserError(
                f"Dask scheduler {address} has no workers (waited {no_workers_timeout_s:g} s); "
                f"{len(todo)} points left pending: start workers and rerun"
            ) from None
        futures = {
            client.submit(
                _run_point,
                scenario,
                p,
                fixed,
                str(out / "points" / pid),
                post,
                duration_s,
                post_point,
                fmus,
                key=f"robust-{pid}",
                pure=False,
            ): pid
            for pid, p in todo
        }
        _gather(client, address, futures, finished, lost, no_workers_timeout_s)


def _gather(client, address: str, futures: dict, finished, lost, no_workers_timeout_s: float) -> None:
    """Each Dask future's point to ``finished`` (or ``lost``) as it completes; UserError once
    the scheduler has had no worker for ``no_workers_timeout_s``; the pending ones cancelled on
    any exception."""
    import distributed
    from distributed import KilledWorker

    pending = set(futures)
    no_workers_since = None
    try:
        while pending:
            try:
                ready, pending = distributed.wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                # Dask re-runs the tasks of a lost worker elsewhere; with none left it waits forever
                if client.scheduler_info().get("workers"):
                    no_workers_since = None
                elif no_workers_since is None:
                    no_workers_since = time.perf_counter()
                elif time.perf_counter() - no_workers_since > no_workers_timeout_s:
                    raise UserError(
                        f"Dask scheduler {address} lost every worker (none for "
                        f"{no_workers_timeout_s:g} s); {len(pending)} points left pending: "
                        "start workers and rerun"
                    ) from None
                continue
            for fut in ready:
                pid = futures[fut]
                try:
                    result = fut.result()
                except KilledWorker as exc:
                    lost(pid, f"KilledWorker: every worker that ran it died ({exc}); rerun the sweep to retry")
                    continue
                except Exception as exc:  # a task error outside _run_point (unpickling, ...)
                    lost(pid, f"{type(exc).__name__}: {exc}")
                    continue
                finished(pid, result)
    except BaseException:
        client.cancel(list(pending))
        raise
