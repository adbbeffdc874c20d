"""Run one scenario end to end: parameters -> path -> initial posture -> .ssp -> master -> files.

``run_scenario(name, out_dir, ...)`` writes into ``out_dir``:
``system.ssp`` (the SSP archive of the run, with the FMUs and the parameter sets),
``path.csv`` (the planned path), ``surface.bin`` (the contact FMU's skin), ``motion.csv`` (its
body-motion profile, when the scenario's is a table), ``params.json`` (the SimParams of the
run), ``results.npz`` + ``results.json`` (recorder), ``record.npz`` (imaging's ScanRecord; a
scan over an anatomy only: the built-in phantom's or a scenario's label volume) and ``metrics.json``. ``name`` is a built-in scenario's name, a scenario file's
path or a :class:`cosim.scenarios.Scenario` (cosim.scenarios.resolve_scenario); nothing here
depends on which: the scenario's data (its surface, region, motion) says what is run.

Every argument is checked before anything is written. The run writes into a temporary folder
inside ``out_dir`` and moves its files in only at the end, ``metrics.json`` last: an earlier
scan's files are replaced as a set, never mixed with this one's. If the run fails (an FMU
failure raises :class:`cosim.master.CosimError`, an interruption KeyboardInterrupt) the
earlier scan's files are moved into ``out_dir/previous/``, the partial results of this run take
their place and ``out_dir/error.txt`` says what failed, so nothing of an earlier run looks
current. ``metrics.json`` carries ``warnings`` and, one per sentence, ``warning_kinds``
(cosim.metrics.classified_warnings).
"""

from __future__ import annotations

import functools
import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from models.variables import RECORDED
from robust_core.errors import UserError
from robust_core.io.atomic import atomic_write_text
from robust_core.io.outdir import check_out_dir, dumps_json
from robust_core.io.run_folder import (
    METRICS_JSON,
    MOTION_CSV,
    PARAMS_JSON,
    PATH_CSV,
    RECORD_NPZ,
    RESULTS_JSON,
    RESULTS_NPZ,
    SURFACE_BIN,
    SYSTEM_SSP,
    RunFolder,
)
from robust_core.params import SimParams

from .master import CosimError, Master, MasterOptions, RunResult
from .metrics import classified_warnings, flat_press_metrics, scan_metrics
from .recorder import save_results, write_scan_record
from .scenarios import Scenario, resolve_scenario, scenario_cloud, scenario_world
from .system import COMPONENTS, component_parameters, read_system, sha256, write_ssp

__all__ = [
    "run_scenario",
    "prepare_scenario",
    "check_run_args",
    "RECORD_VARS",
    "initial_posture",
    "Prepared",
    "SCAN_FILES",
    "PREVIOUS_DIR",
    "ERROR_TXT",
]

SCAN_FILES = (
    PARAMS_JSON,
    PATH_CSV,
    SURFACE_BIN,
    MOTION_CSV,
    SYSTEM_SSP,
    RESULTS_NPZ,
    RESULTS_JSON,
    RECORD_NPZ,
    METRICS_JSON,
)
"""The files of a run folder the scan writes (RunFolder names), metrics.json last."""
PREVIOUS_DIR = "previous"
"""Where a failed scan moves the earlier scan's files (``out_dir/previous/``)."""
ERROR_TXT = "error.txt"
"""What made the scan in this folder fail (absent after a scan that completed)."""

DEFAULT_STEP_S = 1e-3
"""Default communication step h of the master (s): one 1 kHz controller period."""

RECORD_VARS: list[tuple[str, str]] = [
    (next(c for c, f in COMPONENTS.items() if f == fmu), name) for fmu, names in RECORDED.items() for name in names
]
"""What a scan records at 20 Hz (the paper's logging rate): (component, output) of
models.variables.RECORDED, the one list of recorded outputs beside their declarations (that each
is a declared output is models.variables.recorded_outputs's check, run by the tests: calling it
here would load the Panda's model on every import of this module)."""


@functools.lru_cache(maxsize=16)
def _planned_path(scenario: Scenario, g_m: float, min_neighbours: int, camera_seed: int = 0):
    """The path over the scenario's region planned on its camera cloud drawn with
    ``camera_seed`` (camera.noise_seed), computed once per process and arguments."""
    from robust_core.scene.planning import plan_path

    points, viewpoint = scenario_cloud(scenario, seed=camera_seed)
    return plan_path(
        points,
        scenario_world(scenario).limits_B_m,
        g_m,
        viewpoint=viewpoint,
        min_neighbours=min_neighbours,
        source=f"the camera cloud of scenario {scenario.name}",
    )


def _held_path(T: np.ndarray):
    """A press's path: its one pose."""
    from robust_core.geometry.frames import quat_from_R
    from robust_core.scene.planning import ScanPath

    T = np.asarray(T, dtype=float)[None]
    return ScanPath(
        positions=T[:, :3, 3].copy(), T=T, quat=np.array([quat_from_R(T[0, :3, :3])]), row=np.zeros(1, dtype=int)
    )


def initial_posture(params: SimParams, path_T: np.ndarray, n_seeds: int = 40) -> np.ndarray:
    """q0 (rad) of the Panda and of the MotionGenerator's internal model θm: the shared posture
    rule of ``robust_core.robot.posture.start_posture`` (IK of the approach pose from the ready
    posture; a seeded search only if the reference chain would come near a joint limit)."""
    from robust_core.robot.posture import start_posture

    return start_posture(params, path_T, n_seeds).q0_rad


def _check_tool_is_compiled_in(params: SimParams) -> None:
    """The tool (mass, COM, inertia, frame U) is compiled into the Panda FMUs from the
    ToolParams defaults, not passed as FMU parameters: a run with other tool values would plan
    its start posture and write its scan record for a tool the simulated robot does not carry."""
    import dataclasses

    from robust_core.params import ToolParams

    default = ToolParams()
    for f in dataclasses.fields(ToolParams):
        if getattr(params.tool, f.name) != getattr(default, f.name):
            raise UserError(
                f"tool.{f.name} = {getattr(params.tool, f.name)!r}: the tool is compiled into the "
                f"Panda FMUs (default {getattr(default, f.name)!r}); change ToolParams in "
                "robust_core/params.py and run `robust build` instead"
            )


def check_run_args(
    name: str | Scenario,
    values: dict[str, Any] | None = None,
    *,
    h: float = DEFAULT_STEP_S,
    duration: float | None = None,
    algorithm: str = "gauss-seidel",
) -> tuple[Scenario, SimParams]:
    """Every argument of a scan checked, nothing written: the scenario, the parameters, the step
    (a multiple or a divisor of the torque loop's period), the run length and the algorithm.
    Returns the scenario and its parameters; UserError naming the bad one."""
    scenario = resolve_scenario(name)
    merged = scenario.values
    merged.update(values or {})
    params = SimParams().with_values(merged)
    _check_tool_is_compiled_in(params)
    scenario_world(scenario)  # the surface and region checked (on the surface, a height field, in reach)
    if scenario.motion is not None and params.contact.motion_amplitude_m != 0.0:
        raise UserError(
            f"scenario {scenario.name}: its body motion is a profile ({scenario.motion.table.source}), "
            "which replaces the built-in sine: contact.motion_amplitude_m must stay 0"
        )
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise UserError(f"algorithm must be 'gauss-seidel' or 'jacobi', got {algorithm!r}")
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
        raise UserError(f"communication step h must be > 0 s, got {h}")
    period = params.impedance.control_period_s
    ratio = h / period if h >= period else period / h
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise UserError(
            f"communication step h = {h * 1e3:g} ms must be a whole multiple of the torque loop's "
            f"period ({period * 1e3:g} ms) or divide it evenly"
        )
    stop = float(duration if duration is not None else scenario.duration_s)
    if not (math.isfinite(stop) and stop > 0):
        raise UserError(f"duration must be > 0 s, got {stop:g}")
    if stop < h:
        raise UserError(f"duration {stop:g} s is shorter than one communication step ({h:g} s)")
    return scenario, params


class Prepared:
    """Everything a run needs, before the master starts."""

    def __init__(
        self, scenario: Scenario, params: SimParams, path, q0: np.ndarray, ssp: Path, fmus: dict[str, Path]
    ) -> None:
        self.scenario, self.params, self.path, self.q0, self.ssp, self.fmus = scenario, params, path, q0, ssp, fmus


EXPECTED_DURATION_FACTOR = 1.3
"""Assumption: the MotionGenerator's reference moves at its speed bounds (v_max, w_max) along
the poses, and the switch to the next pose waits for the actual probe, so a scan takes longer
than its reference; the expected end is this factor on the reference's travel time plus
:data:`EXPECTED_DURATION_MARGIN_S`. Checked against a whole static scan in tests/test_cosim_system.py (the expected end neither
before the real end nor 60 % past it); over the four static scans the expected end is 1.26-1.36
times the real one (benchmarks/check_libcosim_scenarios.py prints both)."""
EXPECTED_DURATION_MARGIN_S = 2.0
"""The constant term of the expected end (s): part of the same stated assumption as
:data:`EXPECTED_DURATION_FACTOR`, checked with it."""


def expected_duration_s(params: SimParams, path_T: np.ndarray, q0: np.ndarray) -> float:
    """Expected time (s) until the MotionGenerator reports the path ``path_T`` (n, 4, 4) done
    from the start posture ``q0``: the reference's travel at v_max / w_max (the slower of the
    two per leg) from FK(q0) to the first pose lifted by approach_height, down onto it with
    delta_z, then pose to pose, times :data:`EXPECTED_DURATION_FACTOR` plus
    :data:`EXPECTED_DURATION_MARGIN_S`. The SSP's stopTime for tools that read no StopRule."""
    from robust_core.geometry.frames import quat_from_R
    from robust_core.robot.panda import load_panda

    m = params.motion
    start = load_panda(params.tool).fk(np.asarray(q0, dtype=float), "probe")
    lifted = path_T[0].copy()
    lifted[:3, 3] -= m.approach_height_m * path_T[0][:3, 2]
    targets = [lifted] + [T.copy() for T in path_T]
    for T in targets[1:]:
        T[:3, 3] += m.delta_z_m * T[:3, 2]
    total, prev = 0.0, start
    for T in targets:
        qa, qb = quat_from_R(prev[:3, :3]), quat_from_R(T[:3, :3])
        angle = 2.0 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))
        total += max(
            np.linalg.norm(T[:3, 3] - prev[:3, 3]) / m.max_speed_m_per_s, angle / m.max_angular_speed_rad_per_s
        )
        prev = T
    return float(EXPECTED_DURATION_FACTOR * total + EXPECTED_DURATION_MARGIN_S)


def prepare_scenario(
    name: str | Scenario,
    out_dir: str | Path,
    values: dict[str, Any] | None = None,
    *,
    h: float = DEFAULT_STEP_S,
    duration: float | None = None,
    algorithm: str = "gauss-seidel",
    fmus: dict[str, Path] | None = None,
    fmi_version: int = 2,
) -> Prepared:
    """Parameters, path, q0 and the .ssp of a scenario in ``out_dir`` (created); ``fmus`` (model
    -> .fmu) default to the FMI ``fmi_version`` (2 or 3) builds, built if missing or stale."""
    scenario, params = check_run_args(name, values, h=h, duration=duration, algorithm=algorithm)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = RunFolder(out)
    path, contact_files = _write_inputs(scenario, params, run)
    q0 = initial_posture(params, path.T)
    if fmus is None:
        from models.build import build_fmus

        fmus = build_fmus(fmi_version=fmi_version)
    missing = [m for m in COMPONENTS.values() if m not in fmus]
    if missing:
        raise UserError(f"FMU(s) {', '.join(missing)} not built (run `robust build`)")
    stop = float(duration if duration is not None else scenario.duration_s)  # checked in check_run_args
    stop_rule = None
    if scenario.until_done:  # the cap stays the master's; a generic tool runs to the expected end
        stop_rule = ("Motion.done", scenario.stop_delay_s)
        stop = min(stop, expected_duration_s(params, path.T, q0) + scenario.stop_delay_s)
    fmu_params = component_parameters(params, q0)
    if scenario.motion is not None:  # the FMU reads it from its resources, as the surface
        fmu_params["Contact"]["motion_file"] = MOTION_CSV
    ssp = write_ssp(
        run.system_ssp,
        fmus,
        fmu_params,
        {"Motion": {"path.csv": run.path_csv}, "Contact": contact_files},
        step_size=h,
        stop_time=stop,
        algorithm=algorithm,
        name=f"robust-{scenario.name}",
        stop_rule=stop_rule,
    )
    atomic_write_text(run.params, params.to_json())
    return Prepared(scenario, params, path, q0, ssp, fmus)


def _write_inputs(scenario: Scenario, params, run: RunFolder):
    """The path (planned, or held for a press) and the contact FMU's files into ``run``: returns
    the path and the contact files (resource name -> file)."""
    from robust_core.scene.body_motion import write_motion_file
    from robust_core.scene.phantom import write_surface_file

    world = scenario_world(scenario)
    if scenario.press:
        path = _held_path(world.press_T)
    else:
        path = _planned_path(
            scenario, params.planning.g_m, params.planning.min_normal_neighbours, params.camera.noise_seed
        )
    path.to_csv(run.path_csv)
    write_surface_file(run.surface_bin, world.contact)
    contact_files = {"surface.bin": run.surface_bin}
    if scenario.motion is not None:
        write_motion_file(run.motion_csv, scenario.motion.table)
        contact_files[MOTION_CSV] = run.motion_csv
    return path, contact_files


def run_scenario(
    name: str | Scenario,
    out_dir: str | Path,
    values: dict[str, Any] | None = None,
    *,
    h: float = DEFAULT_STEP_S,
    duration: float | None = None,
    algorithm: str = "gauss-seidel",
    progress: bool = False,
    record_signals: bool = False,
    record_interval_s: float | None = None,
    fmus: dict[str, Path] | None = None,
    fmi_version: int = 2,
) -> dict[str, Any]:
    """Run scenario ``name`` into ``out_dir``; returns the metrics (also in metrics.json).

    values: dotted-key overrides (``--set``) applied after the scenario's; h: communication step
    (s); duration: run length (s; static scans: the cap, they end when the path is done);
    fmi_version: the FMUs' (2 or 3) when ``fmus`` is None.
    Arguments and the folder are checked before anything is written; the files are written
    into a temporary folder and replace the earlier scan's only at the end (module docstring).
    """
    check_run_args(name, values, h=h, duration=duration, algorithm=algorithm)
    out = check_out_dir(out_dir, "output folder")
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".scan-"))
    try:
        try:
            metrics = _run_into(
                tmp,
                name,
                values,
                h=h,
                duration=duration,
                algorithm=algorithm,
                progress=progress,
                record_signals=record_signals,
                record_interval_s=record_interval_s,
                fmus=fmus,
                fmi_version=fmi_version,
            )
        except BaseException as exc:
            _commit_failed(tmp, out, exc)
            raise
        _commit(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return metrics


def _commit(tmp: Path, out: Path) -> None:
    """Move the scan's files from ``tmp`` into ``out``, metrics.json last; remove the earlier
    scan's files this one did not write (a press has no record.npz) and error.txt."""
    for name in SCAN_FILES:
        if not (tmp / name).exists():
            (out / name).unlink(missing_ok=True)
    (out / ERROR_TXT).unlink(missing_ok=True)
    for name in SCAN_FILES:
        if (tmp / name).exists():
            os.replace(tmp / name, out / name)


def _commit_failed(tmp: Path, out: Path, exc: BaseException) -> None:
    """A failed scan: the earlier scan's files go to ``out/previous/``, the partial ones of this
    run take their place, error.txt names the failure."""
    try:
        earlier = [n for n in SCAN_FILES if (out / n).exists()]
        if earlier:
            prev = out / PREVIOUS_DIR
            shutil.rmtree(prev, ignore_errors=True)
            prev.mkdir()
            for n in earlier:
                os.replace(out / n, prev / n)
        for n in SCAN_FILES:
            if (tmp / n).exists():
                os.replace(tmp / n, out / n)
        what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}"
        note = f"the scan in this folder did not complete: {what}\n"
        if earlier:
            note += f"the files of the scan before it are in {PREVIOUS_DIR}/\n"
        atomic_write_text(out / ERROR_TXT, note)
    except OSError:
        pass  # the failure being reported matters more than this note (a full disk, say)


def _run_into(
    out: Path,
    name: str | Scenario,
    values: dict[str, Any] | None,
    *,
    h: float,
    duration: float | None,
    algorithm: str,
    progress: bool,
    record_signals: bool,
    record_interval_s: float | None,
    fmus: dict[str, Path] | None,
    fmi_version: int,
) -> dict[str, Any]:
    t_wall = time.perf_counter()
    prep = prepare_scenario(
        name, out, values, h=h, duration=duration, algorithm=algorithm, fmus=fmus, fmi_version=fmi_version
    )
    sc, params = prep.scenario, prep.params
    frame_dt = 1.0 / params.image.frame_rate_Hz
    spec = read_system(prep.ssp)
    opts = MasterOptions(
        record=list(RECORD_VARS),
        progress=progress,
        record_interval_s=record_interval_s or frame_dt,
        record_signals=record_signals,
        stop_when=spec.stop_when,
        stop_delay_s=spec.stop_delay_s,
    )
    meta: dict[str, Any] = {
        "scenario": sc.name,
        "scenario_source": sc.source,
        "params": params.to_dict(),
        "fmu_sha256": {m: sha256(p) for m, p in prep.fmus.items() if m in COMPONENTS.values()},
        "q0_rad": prep.q0.tolist(),
        "ssp": RunFolder(out).system_ssp.name,
    }
    try:
        master = Master(spec, opts)
        try:
            result = master.run(spec.stop_time)
        except CosimError as exc:
            if exc.result is not None:
                meta["total_wall_time_s"] = time.perf_counter() - t_wall
                save_results(out, exc.result, meta)
            raise
        finally:
            master.close()
    finally:
        spec.cleanup()
    meta["total_wall_time_s"] = time.perf_counter() - t_wall
    save_results(out, result, meta)
    metrics = _metrics(prep, result, frame_dt)
    atomic_write_text(RunFolder(out).metrics, dumps_json(metrics, indent=2, sort_keys=True))
    return metrics


def _metrics(prep: Prepared, result: RunResult, frame_dt: float) -> dict[str, Any]:
    sc, params = prep.scenario, prep.params
    t, data = result.t, result.data
    m = scan_metrics(t, data, prep.path.T, result.wall_time_s, result.sim_time_s)
    m.update(
        {
            "scenario": sc.name,
            "scenario_source": sc.source,
            "status": result.status,
            "step_size_s": result.step_size,
            "algorithm": result.algorithm,
            "press": sc.press,
            "body_moving": sc.moving,
            "path_until_done": sc.until_done,
            "surface_deviation_m": scenario_world(sc).deviation_m,
        }
    )
    if sc.press:
        m.update(
            flat_press_metrics(
                t,
                data,
                Kz=params.impedance.Kc[2],
                k_t=params.contact.tissue_stiffness_N_per_m,
                delta_z=params.motion.delta_z_m,
                e=params.contact.registration_error_m,
            )
        )
    elif sc.anatomy:  # imaging's record: only a surface with an anatomy under it has images
        step = max(1, int(round(frame_dt / (t[1] - t[0])))) if len(t) > 1 else 1
        write_scan_record(
            Path(prep.ssp).parent,
            {k: v[::step] for k, v in data.items()},
            t[::step],
            params.tool.T_F_U,
            params.contact.n_face_samples,
            registration_error_m=params.contact.registration_error_m,
        )
    found = classified_warnings(m, params.safety.max_force_N, path_must_complete=sc.until_done)
    m["warnings"] = [text for _, text in found]
    m["warning_kinds"] = [kind for kind, _ in found]  # one per sentence (cosim.metrics.WARNING_KINDS)
    return m
