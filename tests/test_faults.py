"""Fault injection (issue 15): bad inputs, broken output folders, killed workers, Ctrl-C, no
contact, forces above the Panda's reflex, interrupted runs. Every case is run for real through
the ``robust`` entry point (in-process ``main`` or a subprocess when a signal is sent) or the
library call the CLI makes, and checked for one clear error (no traceback), nothing written
before the check, consistent run folders, and points that are never lost."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.sweep import MAX_SWEEP_POINTS, SweepAxis, read_table, run_sweep
from robust_cli.main import main, plain_numbers
from robust_core.errors import UserError
from robust_core.params import PANDA_REFLEX_FORCE_N

ROOT = Path(__file__).resolve().parents[1]
SHORT_S = "0.5"
"""Run length (s) of the flat presses here: long enough to touch, short enough to be cheap."""


def _default_sigint() -> None:
    # A job started in the background of a non-interactive shell inherits SIGINT ignored, and a
    # Python started so never installs its KeyboardInterrupt handler: the Ctrl-C tests would then
    # test the shell, not the CLI. The child gets the default disposition, as from a terminal.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _robust(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "robust_cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=_default_sigint,
        **kw,
    )


def _read_until(p: subprocess.Popen, done, timeout_s: float = 300.0) -> str:
    """p's stderr until ``done(text so far)``; a process that hangs is killed after timeout_s, so
    the test fails with what it printed instead of hanging the suite."""
    timer = threading.Timer(timeout_s, p.kill)
    timer.start()
    seen = ""
    try:
        for line in p.stderr:
            seen += line
            if done(seen):
                return seen
    finally:
        timer.cancel()
    raise AssertionError(
        f"the process ended (or hung for {timeout_s:g} s and was killed) before the line "
        f"awaited; its stderr:\n{seen[-3000:]}"
    )


def _one_error(capsys, *words: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ": error: " in ln]
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _strict_json(path: Path):
    def refuse(name):
        raise AssertionError(f"{path}: {name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


# -- validate first ------------------------------------------------------------------------------


def test_sweep_grid_is_bounded_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "sweep"
    t0 = time.perf_counter()
    assert (
        main(
            [
                "sweep",
                "--scenario",
                "flat-press",
                "--param",
                "impedance.Kz=1:2:100000000",
                "--out",
                str(out),
                "--no-report",
            ]
        )
        == 1
    )
    _one_error(capsys, "100000000", str(MAX_SWEEP_POINTS))
    # two axes each under the limit, their product above it
    assert (
        main(
            [
                "sweep",
                "--scenario",
                "flat-press",
                "--param",
                "impedance.Kz=1:2:200",
                "--param",
                "motion.delta_z_m=0.01:0.05:200",
                "--out",
                str(out),
                "--no-report",
            ]
        )
        == 1
    )
    _one_error(capsys, "40000 points", str(MAX_SWEEP_POINTS))
    assert time.perf_counter() - t0 < 10 and not out.exists()


def test_phantom_spacing_is_bounded_before_any_file(tmp_path, capsys):
    out = tmp_path / "ph"
    t0 = time.perf_counter()
    assert main(["phantom", "--out", str(out), "--spacing", "0.001"]) == 1
    _one_error(capsys, "--spacing", "MAX_SURFACE_NODES")
    assert time.perf_counter() - t0 < 5 and not out.exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["scan", "--scenario", "flat-press", "--h", "0.3"], ("--h", "0.3 ms", "multiple")),
        (["scan", "--scenario", "flat-press", "--duration", "0"], ("--duration", "> 0")),
        (["scan", "--scenario", "flat-press", "--h", "2", "--duration", "0.001"], ("shorter than one",)),
        (["run", "--setting", "foo"], ("setting 'foo'", "setting1")),
        (
            ["run", "--scenario", "flat-press", "--set", "motion.delta_z_m=-0.05"],
            ("analysis", "delta_z", "--no-analysis"),
        ),
        (["reconstruct", "--demo", "--spacing-mm", "0.001"], ("--spacing-mm", "limit")),
        (["accuracy", "--repeats", "100000000"], ("--repeats", "limit")),
        (["calibrate", "--poses", "100000000", "--out", "OUT/cal.json"], ("--poses", "limit")),
    ],
)
def test_bad_arguments_are_caught_before_anything_is_written(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    flag = "--run" if argv[0] == "reconstruct" else "--out"
    argv = [a.replace("OUT", str(out)) for a in argv]
    if "--out" not in argv:
        argv += [flag, str(out)]
    t0 = time.perf_counter()
    assert main(argv) == 1
    _one_error(capsys, *words)
    assert time.perf_counter() - t0 < 10  # nothing was computed first
    assert not out.exists() or not any(out.iterdir())


# -- broken output folders: one line naming the path, before any work ---------------------------


def _read_only_dir(tmp_path: Path) -> Path:
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir()
        d.chmod(0o555)
        return d / "out"
    return Path("/sys/robust-test-out")  # root ignores modes; sysfs refuses everyone


COMMANDS = {
    "scan": ["scan", "--scenario", "flat-press", "--out", "{}"],
    "plan": ["plan", "--out", "{}/path.csv"],
    "phantom": ["phantom", "--out", "{}"],
    "run": ["run", "--out", "{}"],
    "sweep": ["sweep", "--scenario", "flat-press", "--param", "impedance.Kz=100,200", "--out", "{}"],
    "analyse": ["analyse", "--out", "{}"],
    "accuracy": ["accuracy", "--out", "{}"],
    "build": ["build", "--out", "{}"],
    "calibrate": ["calibrate", "--out", "{}/cal.json"],
    "reconstruct": ["reconstruct", "--demo", "--run", "{}"],
    "study": ["study", "flat", "--out", "{}"],
}


@pytest.mark.parametrize("fault", ["a file", "under a file", "read-only"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_broken_output_folder_is_one_error_before_any_work(tmp_path, capsys, command, fault):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    target = {"a file": afile, "under a file": afile / "sub", "read-only": _read_only_dir(tmp_path)}[fault]
    argv = [a.replace("{}", str(target)) for a in COMMANDS[command]]
    t0 = time.perf_counter()
    assert main(argv) == 1
    line = _one_error(capsys)
    assert str(afile if fault != "read-only" else target) in line, line  # names the path
    assert time.perf_counter() - t0 < 15, "the folder must be checked before the work"
    assert afile.read_text() == "not a folder"


def test_too_little_free_disk_is_named_before_a_run(tmp_path):
    import shutil

    from robust_core.io.outdir import check_out_dir

    free = shutil.disk_usage(tmp_path).free
    with pytest.raises(UserError, match=r"MB free, a run needs about"):
        check_out_dir(tmp_path / "run", min_free_bytes=free * 4)


@pytest.mark.slow
def test_unreachable_scheduler_is_one_error_naming_the_address(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    t0 = time.perf_counter()
    with pytest.raises(UserError, match=re.escape(address) + ".*cannot connect"):
        run_sweep(
            "flat-press",
            [SweepAxis("impedance.Kz", (100.0,))],
            tmp_path / "s",
            scheduler=address,
            progress=False,
            scheduler_timeout_s=2.0,
        )
    assert time.perf_counter() - t0 < 30


# -- sweeps never lose a point -------------------------------------------------------------------


@pytest.mark.slow
def test_dask_scheduler_without_workers_times_out_with_a_message(tmp_path, fmus):
    import distributed

    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=None, host="127.0.0.1") as cluster:
        with pytest.raises(UserError, match=r"has no workers .*2 points left pending"):
            run_sweep(
                "flat-press",
                [SweepAxis("impedance.Kz", (100.0, 200.0))],
                tmp_path / "s",
                scheduler=cluster.scheduler_address,
                progress=False,
                no_workers_timeout_s=2.0,
            )
    rows = read_table(tmp_path / "s" / "sweep.csv")
    assert [r["status"] for r in rows] == ["pending", "pending"]


@pytest.mark.slow
def test_dask_sweep_survives_a_killed_worker_with_a_relative_out(tmp_path, fmus, monkeypatch):
    """Acceptance of issue 15: 20 points on a local Dask cluster (worker processes), one worker
    SIGKILLed mid-run, allowed-failures 0 so that the tasks it held end as KilledWorker; the
    sweep folder is given relative to a working folder the workers do not share."""
    import dask
    import distributed

    killed = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            pids = client.run(os.getpid)

            def kill_one(pid_, result):
                if not killed:
                    victim = next(iter(pids.values()))
                    os.kill(victim, signal.SIGKILL)
                    killed.append(victim)

            monkeypatch.chdir(tmp_path)
            res = run_sweep(
                "flat-press",
                [SweepAxis("impedance.Kz", tuple(np.linspace(100, 290, 20)))],
                "rel",
                scheduler=cluster.scheduler_address,
                duration_s=float(SHORT_S),
                progress=False,
                on_point=kill_one,
            )
    assert killed
    rows = read_table(tmp_path / "rel" / "sweep.csv")
    assert len(rows) == 20 and res.n_run == 20
    statuses = [r["status"] for r in rows]
    assert set(statuses) <= {"ok", "failed"}, statuses  # none pending, on the first run
    assert statuses.count("ok") >= 10
    for r in rows:
        pdir = tmp_path / "rel" / "points" / r["point"]
        if r["status"] == "ok":
            assert (pdir / "metrics.json").is_file()
        else:
            assert "KilledWorker" in r["error"] or "worker" in r["error"], r["error"]
            assert (pdir / "error.txt").is_file()
    assert not (ROOT / "rel").exists()  # nothing under the workers' working folder


@pytest.mark.slow
def test_ctrl_c_on_a_local_sweep_stops_queued_points_and_rewrites_the_table(tmp_path, fmus):
    out = tmp_path / "sweep"
    p = _robust(
        "sweep",
        "--scenario",
        "flat-press",
        "--param",
        "impedance.Kz=100:450:40",
        "--workers",
        "1",
        "--duration",
        "1",
        "--no-report",
        "--out",
        str(out),
    )
    # 40 points of ~0.2 s: the queued ones take several seconds, far longer than the signal
    # takes to arrive even on a loaded machine (with 8 points the sweep sometimes ended first)
    seen = _read_until(p, lambda text: "\n[sweep] 1/40" in "\n" + text)
    p.send_signal(signal.SIGINT)
    _, rest = p.communicate(timeout=60)
    assert p.returncode == 130, seen + rest
    assert "Traceback" not in rest
    rows = read_table(out / "sweep.csv")
    statuses = [r["status"] for r in rows]
    assert statuses.count("ok") >= 1 and "failed" not in statuses and statuses.count("pending") >= 5, statuses
    done = sorted(out.glob("points/*/metrics.json"))
    assert len(done) == statuses.count("ok")
    time.sleep(3)
    assert sorted(out.glob("points/*/metrics.json")) == done, "queued points ran on after Ctrl-C"


# -- run folders stay consistent -----------------------------------------------------------------

DIVERGING = [
    "--set",
    "robot.joint_limits=false",
    "--set",
    "impedance.joint_armature_kg_m2=0,0,0,0,0,0,0",
    "--set",
    "impedance.torque_limit_Nm=1e9,1e9,1e9,1e9,1e9,1e9,1e9",
    "--set",
    "impedance.torque_rate_limit_Nm_per_s=1e15",
    "--set",
    "impedance.Kc=3000,3000,200,150,10,20000",
]
"""No joint stops, armature nor torque limits and a stiff rotation about z_U: the Panda FMU
diverges mid-run (as in tests/test_cosim_master.py)."""


@pytest.mark.slow
def test_failed_rerun_of_a_scan_leaves_no_earlier_result_looking_current(tmp_path, capsys, fmus):
    out = tmp_path / "scan"
    assert main(["scan", "--scenario", "flat-press", "--out", str(out), "--duration", SHORT_S, "--no-progress"]) == 0
    old = {n: (out / n).read_bytes() for n in ("metrics.json", "params.json", "results.npz")}
    capsys.readouterr()
    assert (
        main(["scan", "--scenario", "flat-press", "--out", str(out), "--duration", "2", "--no-progress", *DIVERGING])
        == 1
    )
    _one_error(capsys, "PandaImpedance")
    assert not (out / "metrics.json").exists()  # no metrics of the earlier scan beside this one's files
    assert "did not complete" in (out / "error.txt").read_text()
    assert json.loads((out / "params.json").read_text())["impedance"]["torque_rate_limit_Nm_per_s"] == 1e15
    assert json.loads((out / "results.json").read_text())["status"] == "failed"
    for n, data in old.items():  # the earlier scan, whole, where error.txt says
        assert (out / "previous" / n).read_bytes() == data
    assert not list(out.glob(".scan-*"))
    # a scan that completes clears the failure
    assert main(["scan", "--scenario", "flat-press", "--out", str(out), "--duration", SHORT_S, "--no-progress"]) == 0
    assert (out / "metrics.json").is_file() and not (out / "error.txt").exists()


@pytest.mark.slow
def test_ctrl_c_inside_a_run_stage_exits_130(tmp_path, fmus):
    out = tmp_path / "run"
    p = _robust(
        "run", "--scenario", "flat-press", "--no-paper-experiments", "--no-accuracy", "--no-ply", "--out", str(out)
    )
    seen = _read_until(p, lambda text: "margins at the static settings" in text)  # the analysis's own progress
    time.sleep(0.5)  # inside its margins table (CasADi, python-control: seconds of it)
    p.send_signal(signal.SIGINT)
    _, rest = p.communicate(timeout=120)
    assert p.returncode == 130, seen + rest
    assert "Traceback" not in rest and "interrupted" in rest
    rec = json.loads((out / "stages.json").read_text())
    assert rec["complete"] is False
    assert rec["records"]["scan"]["status"] == "ok" and rec["records"]["analysis"]["status"] == "failed"
    assert rec["records"]["report"]["status"] == "pending" and not (out / "report.html").exists()


@pytest.mark.slow
def test_ctrl_c_while_the_analysis_runs_beside_the_reconstruction(tmp_path, fmus):
    """The accuracy and the analysis run in a forked process beside the scan and the
    reconstruction: a Ctrl-C to the run reaches both processes, each records its running stage
    as interrupted, nothing is left running."""
    out = tmp_path / "run"
    p = _robust("run", "--scenario", "static-neck", "--no-paper-experiments", "--no-ply", "--out", str(out))
    # both under way: the reconstruction's images, the analysis (seconds long)
    seen = _read_until(p, lambda text: "] B-mode images of" in text and "analysis (beside the others)" in text)
    assert "plots written" not in seen, "the analysis ended before the reconstruction began"
    p.send_signal(signal.SIGINT)
    _, rest = p.communicate(timeout=120)
    assert p.returncode == 130, seen + rest
    assert "Traceback" not in rest and "interrupted" in rest
    rec = json.loads((out / "stages.json").read_text())["records"]
    assert rec["scan"]["status"] == "ok" and rec["path picture"]["status"] == "ok" and rec["accuracy"]["status"] == "ok"
    assert rec["reconstruction"] == {"status": "failed", "error": "interrupted", "key": rec["reconstruction"]["key"]}
    assert rec["analysis"]["status"] == "failed" and rec["analysis"]["error"] == "interrupted"
    assert rec["report"]["status"] == "pending" and not (out / "report.html").exists()
    assert not (out / "analysis" / "analysis.json").exists()
    left = []  # the run's forked processes carry its command line
    for cmd in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if str(out).encode() in cmd.read_bytes():
                left.append(cmd.parent.name)
        except OSError:
            pass
    assert not left, f"processes of the run still alive: {left}"


def test_a_stage_failing_beside_the_others_ends_the_run_with_its_error(tmp_path, capsys, fmus):
    """The paper experiments (run beside the scan) cannot write their folder: the run stops
    after the stage it is in, with that error once, the experiments failed, nothing after
    them done."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "paper").write_text("a file where the paper experiments' folder goes")
    assert (
        main(["run", "--scenario", "static-neck", "--no-accuracy", "--no-analysis", "--no-ply", "--out", str(out)]) == 1
    )
    _one_error(capsys, "paper")
    rec = json.loads((out / "stages.json").read_text())
    assert rec["complete"] is False
    r = rec["records"]
    assert r["paper experiments"]["status"] == "failed" and "paper" in r["paper experiments"]["error"]
    assert r["scan"]["status"] == "ok" and r["report"]["status"] == "pending"
    assert "failed" not in {r[n]["status"] for n in ("scan", "path picture", "reconstruction")}
    assert not (out / "report.html").exists()


@pytest.mark.slow
def test_run_resume_skips_up_to_date_stages_and_redoes_changed_ones(tmp_path, capsys, fmus):
    out = tmp_path / "run"
    base = [
        "run",
        "--scenario",
        "flat-press",
        "--no-paper-experiments",
        "--no-accuracy",
        "--no-analysis",
        "--no-ply",
        "--out",
        str(out),
        "--set",
        "motion.delta_z_m=-0.05",
    ]
    assert main(base) == 0
    assert "WARNING: no contact" in (out / "report.html").read_text()  # the report flags it too
    mtimes = {n: (out / n).stat().st_mtime_ns for n in ("metrics.json", "path.png", "report.html")}
    capsys.readouterr()
    assert main(base + ["--resume"]) == 0
    err = capsys.readouterr().err
    assert err.count("up to date, skipped") == 3
    assert {n: (out / n).stat().st_mtime_ns for n in mtimes} == mtimes
    # an output damaged: that stage and the report are redone, the scan is not
    (out / "path.png").write_bytes(b"broken")
    assert main(base + ["--resume"]) == 0
    err = capsys.readouterr().err
    assert "scan (up to date, skipped)" in err and "path picture (up to date" not in err
    assert (out / "path.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "metrics.json").stat().st_mtime_ns == mtimes["metrics.json"]
    # other parameters: everything again
    assert main(base + ["--resume", "--set", "contact.tissue_stiffness_N_per_m=700"]) == 0
    assert "skipped" not in capsys.readouterr().err
    assert (out / "metrics.json").stat().st_mtime_ns != mtimes["metrics.json"]
    assert _strict_json(out / "stages.json")["complete"] is True


# -- nothing silent: NaN, warnings, --strict -----------------------------------------------------


def test_no_contact_gives_valid_json_a_warning_and_strict_exit(tmp_path, capsys, fmus):
    out = tmp_path / "s"
    argv = [
        "scan",
        "--scenario",
        "flat-press",
        "--out",
        str(out),
        "--duration",
        SHORT_S,
        "--no-progress",
        "--set",
        "motion.delta_z_m=-0.05",
    ]
    assert main(argv) == 0
    m = _strict_json(out / "metrics.json")
    assert m["mean_force_N"] is None and m["n_force_samples"] == 0
    assert any(w.startswith("no contact") for w in m["warnings"])
    assert "robust scan: warning: no contact" in capsys.readouterr().err
    assert main(argv + ["--strict"]) == 3
    _strict_json(out / "results.json")


def test_zero_stiffness_and_an_incomplete_path_are_warned(tmp_path, capsys, fmus):
    assert (
        main(
            [
                "scan",
                "--scenario",
                "flat-press",
                "--out",
                str(tmp_path / "kz0"),
                "--duration",
                SHORT_S,
                "--no-progress",
                "--set",
                "impedance.Kz=0",
            ]
        )
        == 0
    )
    assert any(w.startswith("no contact") for w in _strict_json(tmp_path / "kz0" / "metrics.json")["warnings"])
    assert (
        main(
            [
                "scan",
                "--scenario",
                "static-neck",
                "--out",
                str(tmp_path / "neck"),
                "--duration",
                "1",
                "--no-progress",
                "--strict",
            ]
        )
        == 3
    )
    m = _strict_json(tmp_path / "neck" / "metrics.json")
    assert [w for w in m["warnings"] if w.startswith("path not completed")], m["warnings"]
    assert "warning: path not completed" in capsys.readouterr().err


def test_force_above_the_reflex_limit_is_flagged_and_the_limit_is_configurable(tmp_path, capsys, fmus):
    from cosim.metrics import expected_flat_force
    from robust_core.params import SimParams

    p = SimParams()
    f = expected_flat_force(3000.0, p.contact.tissue_stiffness_N_per_m, 0.15, 0.0)
    assert f > PANDA_REFLEX_FORCE_N  # the closed form says this press is above the reflex
    argv = [
        "scan",
        "--scenario",
        "flat-press",
        "--out",
        str(tmp_path / "hard"),
        "--duration",
        "10",
        "--no-progress",
        "--set",
        "impedance.Kz=3000",
        "--set",
        "motion.delta_z_m=0.15",
    ]
    assert main(argv) == 0
    m = _strict_json(tmp_path / "hard" / "metrics.json")
    assert m["max_force_N"] > PANDA_REFLEX_FORCE_N
    assert [w for w in m["warnings"] if w.startswith("force above the limit") and "20 N" in w], m["warnings"]
    assert "warning: force above the limit" in capsys.readouterr().err
    assert main(argv + ["--set", f"safety.max_force_N={1.5 * m['max_force_N']}", "--strict"]) == 0
    assert _strict_json(tmp_path / "hard" / "metrics.json")["warnings"] == []


# -- usability -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def neck_scan(tmp_path_factory, fmus):
    """A whole static neck scan through the CLI with its progress bar; (folder, stderr)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("neck") / "scan"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["scan", "--scenario", "static-neck", "--out", str(out)]) == 0
    return out, err.getvalue()


def test_progress_total_is_the_expected_run_length_not_the_cap(neck_scan):
    out, err = neck_scan
    m = _strict_json(out / "metrics.json")
    assert m["path_completed"] and m["warnings"] == []  # all well: no warning
    totals = {float(t) for t in re.findall(r"/(\d+\.\d+) s sim", err)}
    assert totals and 120.0 not in totals
    # the estimate is within a third of the length the run really had
    assert max(totals) == pytest.approx(m["sim_time_s"], rel=0.33)


def test_system_ssp_gets_normal_file_permissions(neck_scan):
    out, _ = neck_scan
    umask = os.umask(0)
    os.umask(umask)
    assert (out / "system.ssp").stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.slow
def test_reconstruction_shows_progress_and_no_ply_skips_the_clouds(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["reconstruct", "--run", str(out), "--demo", "--demo-frames", "6", "--no-ply"]) == 0
    err = capsys.readouterr().err
    for step in ("B-mode images of 6 frames", "segmentation", "volume", "point clouds"):
        assert f"] {step}" in err, err[-2000:]
    assert (out / "segmentation.json").is_file() and not list(out.glob("*.ply"))


def test_help_marks_required_options():
    p = _robust("plan", "--help")
    text, _ = p.communicate(timeout=60)
    assert re.search(r"--out PATH.csv\s+\(required\)", text)
    assert not re.search(r"--cloud FILE.ply\s+\(required\)", text)


def test_numpy_reprs_never_reach_a_message():
    msg = f"got {np.float64(-1.5)!r}, {(np.float32(2.0), np.int64(3))!r} and {np.True_!r}"
    assert "np." in msg  # numpy >= 2 writes its scalars as np.float64(...)
    assert plain_numbers(msg) == "got -1.5, (2.0, 3) and True"


def test_readme_lists_the_exit_codes_and_the_disk_a_run_needs():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Exit codes") :]
    for code in ("| 0 ", "| 1 ", "| 2 ", "| 3 ", "| 130 "):
        assert code in section
    assert "--no-ply" in text and "Python 3.11" in text
