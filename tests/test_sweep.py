"""Sweeps: grid parsing, parallel points checked against the closed-form steady force,
resuming, failed points kept as data, and the same work on a real Dask scheduler."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

from cosim.sweep import SweepAxis, grid_points, parse_axis, read_table, run_sweep
from reports import fmt
from reports.sweep_report import write_sweep_report
from robust_core.errors import UserError
from robust_core.params import SimParams

PRESS_S = None
"""flat-press's own run length, long enough to settle at the softest Kz swept here."""


def _closed_form(Kz: float, k_t: float, delta_z: float, e: float = 0.0) -> float:
    """Series springs: F = Kz k_t (δz - e)/(Kz + k_t) (eq. 9 with tissue compliance)."""
    return Kz * k_t * (delta_z - e) / (Kz + k_t)


def test_parse_axis_forms_and_errors():
    a = parse_axis("impedance.Kz=50:200:4")
    assert a.key == "impedance.Kz" and np.allclose(a.values, [50, 100, 150, 200])
    assert parse_axis("motion.delta_z_m=0.02,0.04").values == (0.02, 0.04)
    for bad, word in (
        ("impedance.Kz", "expected"),
        ("impedance.Kz=1:2", "three"),
        ("nope.x=1:2:3", "unknown"),
        ("impedance.Kz=-1:5:2", "impedance.Kc"),
        ("impedance.Kz=a,b", "could not convert"),
        ("impedance.Kz=1:2:0", "N must be"),
    ):
        with pytest.raises(UserError, match=word):
            parse_axis(bad)


def test_grid_is_the_full_product_last_axis_fastest():
    pts = grid_points([SweepAxis("impedance.Kz", (1.0, 2.0)), SweepAxis("motion.delta_z_m", (0.1, 0.2, 0.3))])
    assert len(pts) == 6
    assert pts[0] == {"impedance.Kz": 1.0, "motion.delta_z_m": 0.1}
    assert pts[1] == {"impedance.Kz": 1.0, "motion.delta_z_m": 0.2}
    with pytest.raises(UserError, match="twice"):
        grid_points([SweepAxis("impedance.Kz", (1.0,)), SweepAxis("impedance.Kz", (2.0,))])


@pytest.mark.slow
def test_local_sweep_matches_closed_form_resumes_and_keeps_failures(tmp_path, fmus):
    out = tmp_path / "sweep"
    axes = [
        SweepAxis("impedance.Kz", (100.0, 300.0)),
        SweepAxis("contact.tissue_stiffness_N_per_m", (600.0, -5.0)),
    ]  # -5 fails inside its worker
    res = run_sweep("flat-press", axes, out, workers=2, duration_s=PRESS_S, progress=False)
    assert (res.n_run, res.n_skipped, res.n_failed) == (4, 0, 2)
    rows = read_table(res.table_path)
    assert len(rows) == 4
    delta_z = SimParams().motion.delta_z_m
    for r in rows:
        if r["contact.tissue_stiffness_N_per_m"] < 0:
            assert r["status"] == "failed" and "tissue_stiffness" in r["error"]
            continue
        assert r["status"] == "ok"
        expected = _closed_form(r["impedance.Kz"], r["contact.tissue_stiffness_N_per_m"], delta_z)
        assert r["steady_force_N"] == pytest.approx(expected, rel=0.02)
        for key in ("mean_force_N", "min_force_N", "max_force_N", "contact_fraction", "real_time_factor"):
            assert key in r
    again = run_sweep("flat-press", axes, out, workers=2, duration_s=PRESS_S, progress=False)
    assert again.n_skipped == 2 and again.n_run == 2  # the failed points are retried, the finished are not
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["scenario"] == "flat-press" and len(meta["points"]) == 4
    _check_sweep_report(out, rows)


def _check_sweep_report(out, rows):
    """The sweep report: heat maps as embedded PNGs, every point and its status in the PDF's text."""
    import pypdf

    html_path, pdf_path = write_sweep_report(out)
    srcs = re.findall(r'<img [^>]*src="([^"]+)"', html_path.read_text())
    assert len(srcs) >= 3  # mean force, min force, contact loss (no IoU without --imaging)
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    # narrow cells may wrap a long word across lines: compare without white space
    text = re.sub(r"\s+", "", " ".join(p.extract_text() for p in pypdf.PdfReader(str(pdf_path)).pages))
    for r in rows:
        assert r["point"] in text
    assert "failed" in text and fmt.sig(rows[0]["steady_force_N"], 3) in text  # forces for people: 3 digits
    sha = json.loads((out / "points" / rows[0]["point"] / "results.json").read_text())["fmu_sha256"]
    assert sha["PandaImpedance"][:16] in text  # the FMUs the points ran with


def test_unknown_scenario_is_named_before_any_work(tmp_path):
    with pytest.raises(UserError, match="unknown scenario 'nope'"):
        run_sweep("nope", [SweepAxis("impedance.Kz", (1.0,))], tmp_path)


def test_a_rerun_with_other_settings_is_refused_not_resumed(tmp_path):
    # the points' folders are keyed by the swept values only: another scenario, fixed value or
    # run length into the same folder would take the old points' metrics as its own
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text(
        json.dumps(
            {
                "scenario": "flat-press",
                "fixed": {"contact.registration_error_m": 0.0},
                "imaging": False,
                "duration_s": None,
            }
        )
    )
    axes = [SweepAxis("impedance.Kz", (100.0,))]
    with pytest.raises(UserError, match=r"fixed = .*registration_error_m.*choose another output folder"):
        run_sweep("flat-press", axes, out, fixed={"contact.registration_error_m": 0.004}, progress=False)
    with pytest.raises(UserError, match=r"duration_s = None, this one has 2\.0"):
        run_sweep("flat-press", axes, out, fixed={"contact.registration_error_m": 0.0}, duration_s=2.0, progress=False)
    assert not (out / "points").exists()  # refused before any work


@pytest.mark.slow
def test_the_same_sweep_on_a_dask_scheduler(tmp_path, fmus):
    import distributed

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        res = run_sweep(
            "flat-press",
            [SweepAxis("impedance.Kz", (150.0, 250.0))],
            tmp_path / "dask",
            scheduler=cluster.scheduler_address,
            duration_s=PRESS_S,
            progress=False,
        )
    assert (res.n_run, res.n_failed) == (2, 0)
    p = SimParams()
    for r in read_table(res.table_path):
        expected = _closed_form(r["impedance.Kz"], p.contact.tissue_stiffness_N_per_m, p.motion.delta_z_m)
        assert r["steady_force_N"] == pytest.approx(expected, rel=0.02)


def test_heat_map_of_a_three_axis_sweep_shows_the_worst_case_not_the_last_point():
    """With a third swept parameter several points share a cell: minimum force and contact loss
    show the worst of them, the mean force their mean (before, the last point overwrote the cell)."""
    from reports.sweep_report import heatmap_grid

    rows = [
        {"a": a, "b": 1.0, "c": c, "min_force_N": m, "mean_force_N": f, "contact_loss": loss, "status": "ok"}
        for a, c, m, f, loss in (
            (1.0, 0.0, 3.0, 6.0, 0.0),
            (1.0, 1.0, 0.5, 8.0, 0.2),
            (1.0, 2.0, 2.0, 7.0, 0.1),
            (2.0, 0.0, 4.0, 5.0, 0.0),
        )
    ]
    rows.append({"a": 2.0, "b": 1.0, "c": 1.0, "min_force_N": -1.0, "status": "failed"})  # not counted
    xs, ys, grid, how = heatmap_grid(rows, "a", "b", "min_force_N")
    assert xs == [1.0, 2.0] and ys == [1.0] and how == "min"
    np.testing.assert_array_equal(grid, [[0.5, 4.0]])
    assert heatmap_grid(rows, "a", "b", "mean_force_N")[2].tolist() == [[7.0, 5.0]]
    assert heatmap_grid(rows, "a", "b", "contact_loss")[2].tolist() == [[0.2, 0.0]]
    assert heatmap_grid(rows[3:4], "a", "b", "min_force_N")[3] == ""  # one point per cell: nothing combined


def test_warm_caches_prepares_the_first_point_and_falls_back_to_the_fixed_values(fmus):
    """Before the workers fork, the parent prepares the first point (its own camera frame, path
    and start posture, then inherited by the worker that runs it); a first point that cannot be
    prepared is left to fail in its worker, the fixed values are prepared instead."""
    from cosim.run import _planned_path
    from cosim.scenarios import get_scenario
    from cosim.sweep import warm_caches

    p = SimParams().with_values(get_scenario("moving-chest").values)
    args = (get_scenario("moving-chest"), p.planning.g_m, p.planning.min_normal_neighbours)

    def cached(seed: int) -> bool:
        hits = _planned_path.cache_info().hits
        _planned_path(*args, seed)
        return _planned_path.cache_info().hits == hits + 1

    _planned_path.cache_clear()
    warm_caches("moving-chest", {}, {"camera.noise_seed": 4})
    assert cached(4)
    _planned_path.cache_clear()
    warm_caches("moving-chest", {}, {"camera.noise_seed": -1})  # no error here: the point's own, later
    assert cached(0)
