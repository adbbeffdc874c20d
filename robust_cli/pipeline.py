"""The end-to-end job behind ``robust run``: phantom -> camera cloud -> plan -> FMUs -> scan ->
images -> reconstruction -> segmentation -> the paper's force experiments (Figs. 8-9) ->
accuracy -> analysis -> report.

Each stage is a function of the stage layer (``stages``; the scan is cosim.run.run_scenario)
that the stable commands (``robust scan``, ``robust reconstruct``, ``robust accuracy``,
``robust analyse``) call too, so a run folder is the same whether a person ran the commands one
by one or ``robust run`` did. Progress of every stage goes to stderr.

Every argument and the folder (writable, enough free disk) are checked before the first stage.
``stages.json`` is rewritten after every stage: the wall time of each stage that completed (s,
as before, one key per stage) and, under ``records``, per stage its ``status`` (ok, failed,
pending), a ``key`` (SHA-256 of the stage's parameters and of the files it reads) and its
``outputs`` (file -> SHA-256); ``complete`` is true only once the report is written. A stage
that will be redone is marked pending first, and an earlier run's report is removed, so a run
that fails half way never leaves an earlier run's results looking current. ``resume=True``
skips every stage whose record is ok, whose key is the same and whose outputs are all there
unchanged.

Concurrency: when the reconstruction is to be redone, the stages that read nothing of the scan
and write only into their own sub-folder (paper experiments, accuracy, analysis:
``_Stage.folder``) run in one forked process (robust_cli.beside) while this one scans and
reconstructs (itself with a forked worker per further image job); their records arrive as each
completes, and a failure there ends the run after the stage under way here. Their wall times
then overlap the others', so the stages' wall times add up to more than the run's. Without a
reconstruction to redo they run in turn as before.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.system import sha256
from robust_core.io.atomic import atomic_write_text
from robust_core.io.run_folder import RunFolder

from .options import SIGINT_SEEN

__all__ = ["run_pipeline", "PipelineResult", "check_pipeline_args"]


@dataclass
class PipelineResult:
    out_dir: Path
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    report_html: Path | None = None
    report_pdf: Path | None = None
    warnings: list[str] = field(default_factory=list)
    """The scan's safety warnings (metrics.json ``warnings``)."""
    warning_kinds: list[str] = field(default_factory=list)
    """One kind per warning (metrics.json ``warning_kinds``; cosim.metrics.WARNING_KINDS)."""
    skipped: list[str] = field(default_factory=list)
    """Stages not redone (``resume``: up to date)."""


@dataclass
class _Stage:
    name: str
    run: Callable[[], Any]
    params: dict[str, Any]
    needs: tuple[str, ...] = ()
    """Stages whose outputs this one reads (their digests are part of its key)."""
    folder: str | None = None
    """The run folder's sub-folder this stage writes in, if it needs nothing and writes nowhere
    else: it may then run beside the scan and the reconstruction (module doc)."""


def check_pipeline_args(
    out_dir: str | os.PathLike, scenario: str, setting: str, values: dict[str, Any] | None, with_analysis: bool = True
):
    """Every argument of ``robust run`` and its folder, nothing computed: returns (scenario, params, out)."""
    from cosim.run import check_run_args
    from robust_core.imaging.ultrasound import get_settings
    from robust_core.io.outdir import MIN_FREE_BYTES, check_out_dir

    sc, params = check_run_args(scenario, values)
    if setting != "all":
        get_settings(setting)
    if with_analysis:
        from analysis.loop import check_contact
        from robust_core.errors import UserError
        from robust_core.params import SimParams

        a = SimParams().with_values(values or {})  # what the analysis stage gets
        try:
            check_contact(
                a.contact.tissue_stiffness_N_per_m,
                a.contact.tissue_damping_N_s_per_m,
                a.motion.delta_z_m,
                a.contact.registration_error_m,
            )
        except UserError as exc:
            raise UserError(f"the analysis stage: {exc} (or --no-analysis)") from None
    out = check_out_dir(out_dir, min_free_bytes=MIN_FREE_BYTES)
    return sc, params, out


def run_pipeline(
    out_dir: str | Path,
    scenario: str = "static-neck",
    *,
    setting: str = "setting1",
    values: dict[str, Any] | None = None,
    with_paper_experiments: bool = True,
    with_accuracy: bool = True,
    with_analysis: bool = True,
    resume: bool = False,
    ply: bool = True,
    say: Callable[[str], None] | None = None,
) -> PipelineResult:
    """Run every stage into ``out_dir``; returns the report paths and the time of each stage.

    values: dotted-key parameter overrides (``--set``) for the scan and the analysis; resume:
    skip the stages that are up to date (module docstring); ply: write the PLY clouds."""
    from robust_core.params import SimParams

    values = dict(values or {})
    sc, _, out = check_pipeline_args(out_dir, scenario, setting, values, with_analysis)
    params = SimParams().with_values(values)  # the analysis's: --set without the scenario's overrides
    t0 = time.perf_counter()

    def note(msg: str) -> None:
        line = f"[robust run {time.perf_counter() - t0:6.1f} s] {msg}"
        (say or _to_stderr)(line)

    result = PipelineResult(out)
    rf = RunFolder(out)
    wanted = (with_paper_experiments, with_accuracy, with_analysis)
    stages = _stages(out, rf, scenario, sc, values, params, setting, ply, wanted, note)
    state = _load_state(rf.stages)
    records: dict[str, dict[str, Any]] = state.get("records", {})
    keys = {s.name: _key(s, records) for s in stages}
    redo = _redo(stages, out, records, keys, resume)
    result.skipped = [s.name for s in stages if s.name not in redo]
    for s in stages:  # an earlier run's outputs of those redone are not this run's
        if s.name in redo:
            records[s.name] = {"status": "pending"}
    if "report" in redo:
        for p in (rf.report_html, rf.report_pdf):
            p.unlink(missing_ok=True)
    walls = {
        k: v
        for k, v in state.items()  # the wall times of the stages kept from before
        if k in result.skipped and isinstance(v, (int, float)) and not isinstance(v, bool)
    }
    book = _Book(rf.stages, records, walls, keys, result)
    book.save(False)
    _run_stages(stages, redo, out, book, note)
    book.save(True)
    result.report_html, result.report_pdf = rf.report_html, rf.report_pdf
    if rf.metrics.is_file():
        m = json.loads(rf.metrics.read_text())
        result.warnings = list(m.get("warnings") or [])
        result.warning_kinds = list(m.get("warning_kinds") or [])
    note(f"done in {time.perf_counter() - t0:.1f} s: {result.report_html}")
    return result


def _stages(out, rf, scenario, sc, values, params, setting, ply, wanted, note) -> list[_Stage]:
    """The stages of a run, in order; ``wanted``: (paper experiments, accuracy, analysis)."""
    from cosim.run import run_scenario
    from cosim.scenarios import scenario_digest
    from models.build import build_fmus
    from reports.run_report import write_run_report
    from stages.accuracy import accuracy
    from stages.analyse import analyse
    from stages.paper import paper_experiments
    from stages.path_picture import path_picture
    from stages.reconstruct import reconstruct_run

    with_paper_experiments, with_accuracy, with_analysis = wanted
    fmu_sha = {m: sha256(p) for m, p in sorted(build_fmus().items())}
    # the scenario's content too: a scenario file (and its mesh) can change under its path
    scan_params = {"scenario": scenario, "scenario_sha256": scenario_digest(sc), "values": values, "fmus": fmu_sha}
    stages = [
        _Stage("scan", lambda: run_scenario(scenario, out, values, progress=True), scan_params),
        _Stage("path picture", lambda: path_picture(out, ply=ply), {"ply": ply}, ("scan",)),
    ]
    if sc.anatomy:  # images need an anatomy under the surface (built-in or a label volume)
        stages.append(
            _Stage(
                "reconstruction",
                lambda: reconstruct_run(out, setting, ply=ply, progress=True, workers=os.cpu_count() or 1),
                {"setting": setting, "ply": ply},
                ("scan",),
            )
        )
    rel = lambda p: p.relative_to(out).as_posix()
    if with_paper_experiments:
        stages.append(
            _Stage("paper experiments", lambda: paper_experiments(out), {"fmus": fmu_sha}, folder=rel(rf.paper_dir))
        )
    if with_accuracy:
        stages.append(_Stage("accuracy", lambda: accuracy(rf.accuracy_dir), {}, folder=rel(rf.accuracy_dir)))
    if with_analysis:
        stages.append(
            _Stage(
                "analysis",
                lambda: analyse(rf.analysis_dir, params, say=note),
                {"params": params.to_dict()},
                folder=rel(rf.analysis_dir),
            )
        )
    names = [s.name for s in stages]
    stages.append(_Stage("report", lambda: write_run_report(out), {"stages": names}, tuple(names)))
    return stages


def _redo(stages: list[_Stage], out: Path, records: dict, keys: dict[str, str], resume: bool) -> set[str]:
    """The names of the stages to run: all, or with ``resume`` those not up to date."""
    redo = {s.name for s in stages if not (resume and _up_to_date(out, records.get(s.name), keys[s.name]))}
    # a stage is redone when one it needs is: its key changes only once that one's outputs do
    for s in stages:
        if any(n in redo for n in s.needs):
            redo.add(s.name)
    return redo


@dataclass
class _Book:
    """stages.json as the stages complete: ``records`` and ``walls`` (module doc), written from
    this thread and from the one that hears the stages run beside."""

    path: Path
    records: dict[str, dict[str, Any]]
    walls: dict[str, float]
    keys: dict[str, str]
    result: PipelineResult
    lock: threading.Lock = field(default_factory=threading.Lock)

    def save(self, complete: bool) -> None:
        with self.lock:
            doc = {**self.walls, "complete": complete, "records": self.records}
            atomic_write_text(self.path, json.dumps(doc, indent=2))

    def ok(self, name: str, wall_s: float, outputs: dict[str, str]) -> None:
        with self.lock:
            self.walls[name] = self.result.stage_wall_s[name] = wall_s
            self.records[name] = {"status": "ok", "key": self.keys[name], "wall_s": wall_s, "outputs": outputs}
        self.save(False)

    def failed(self, name: str, error: str) -> None:
        with self.lock:
            self.records[name] = {"status": "failed", "error": error, "key": self.keys[name]}
        self.save(False)


def _run_stages(stages: list[_Stage], redo: set[str], out: Path, book: _Book, note: Callable[[str], None]) -> None:
    """Run the stages ``redo`` names, in order (those with a folder beside the others while the
    reconstruction is redone: module doc), each recorded in ``book`` as it ends."""
    number = {s.name: i for i, s in enumerate(stages, 1)}

    def heard(kind: str, name: str, info: dict) -> None:  # a report of a stage run beside
        if kind == "start":
            note(f"stage {number[name]}/{len(stages)}: {name} (beside the others)")
        elif kind == "ok":
            book.ok(name, info["wall_s"], info["outputs"])
        else:
            book.failed(name, info["error"])

    beside = None
    aside: set[str] = set()  # the folders of the stages run beside, while they run
    apart: set[str] = set()  # their names
    try:
        group = [t for t in stages if t.folder and t.name in redo] if "reconstruction" in redo else []
        if group:
            from .beside import Beside

            beside = Beside(group, lambda f: _snapshot(out, only=f), lambda f, b: _outputs(out, b, only=f), heard)
            aside, apart = {t.folder for t in group}, {t.name for t in group}
        for i, s in enumerate(stages, 1):
            if s.name not in redo:
                note(f"stage {i}/{len(stages)}: {s.name} (up to date, skipped)")
                continue
            if s.name in apart:
                continue
            if s.name == "report" and beside is not None:
                beside.wait()
                aside = set()
            note(f"stage {i}/{len(stages)}: {s.name}")
            book.keys[s.name] = _key(s, book.records)  # the outputs it needs may be new now
            _run_stage(s, out, book, beside, aside)
        if beside is not None:
            beside.wait()
    except BaseException as exc:
        if beside is not None:
            beside.stop(interrupt=isinstance(exc, KeyboardInterrupt))
            book.save(False)
        raise


def _run_stage(s: _Stage, out: Path, book: _Book, beside, aside: set[str]) -> None:
    """One stage here, recorded ok or failed; a failure beside ends the run once it is done."""
    before = _snapshot(out, skip=aside)
    ts = time.perf_counter()
    try:
        s.run()
        if SIGINT_SEEN:  # a library swallowed the KeyboardInterrupt of a Ctrl-C
            raise KeyboardInterrupt
    except BaseException as exc:
        if beside is not None:
            beside.stop(interrupt=isinstance(exc, KeyboardInterrupt))
        book.failed(s.name, "interrupted" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}")
        raise
    book.ok(s.name, time.perf_counter() - ts, _outputs(out, before, skip=aside))
    if beside is not None and beside.error is not None:
        beside.wait()  # a stage beside failed: its error ends the run now, as in turn


def _to_stderr(line: str) -> None:
    # one write per line: the thread reporting the stages beside prints too, and print() writes
    # the text and its newline apart
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _load_state(path: Path) -> dict[str, Any]:
    try:
        state = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return state if isinstance(state, dict) else {}


def _key(stage: _Stage, records: dict[str, dict[str, Any]]) -> str:
    """SHA-256 of the stage's name, parameters and the outputs of the stages it needs."""
    inputs = {n: (records.get(n) or {}).get("outputs") for n in stage.needs}
    blob = json.dumps({"stage": stage.name, "params": stage.params, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _up_to_date(out: Path, record: dict[str, Any] | None, key: str) -> bool:
    if not record or record.get("status") != "ok" or record.get("key") != key:
        return False
    outputs = record.get("outputs") or {}
    try:
        return bool(outputs) and all(sha256(out / rel) == digest for rel, digest in outputs.items())
    except OSError:
        return False


def _snapshot(out: Path, only: str | None = None, skip=()) -> dict[str, tuple[int, int]]:
    """Relative path -> (mtime, size) of the run folder's files: ``only`` those under that
    sub-folder; none under the sub-folders ``skip``."""
    snap = {}
    skip = {out / d for d in skip}
    for root, dirs, files in os.walk(out / only if only else out):
        dirs[:] = [d for d in dirs if not d.startswith(".") and Path(root, d) not in skip]
        for f in files:
            p = Path(root, f)
            if f.startswith(".") or p == out / "stages.json":
                continue
            st = p.stat()
            snap[str(p.relative_to(out))] = (st.st_mtime_ns, st.st_size)
    return snap


def _outputs(out: Path, before: dict[str, tuple[int, int]], only: str | None = None, skip=()) -> dict[str, str]:
    """The files a stage wrote (new or changed since ``before``; ``only``, ``skip``: as
    :func:`_snapshot`) -> SHA-256."""
    after = _snapshot(out, only, skip)
    return {rel: sha256(out / rel) for rel, sig in sorted(after.items()) if before.get(rel) != sig}
