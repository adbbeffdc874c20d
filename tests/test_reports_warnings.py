"""Warnings travel up: metrics.json's ``warning_kinds`` beside its ``warnings`` sentences.

The kinds are checked on real flat presses whose force the closed form F = Kz k_t (δz − e)/(Kz + k_t)
(cosim.metrics.expected_flat_force) puts on a known side of each limit, and on an unfinished
static scan."""

from __future__ import annotations

import json
import math

from cosim.metrics import WARNING_KINDS, classified_warnings, expected_flat_force
from robust_cli.main import main
from robust_core.params import PANDA_REFLEX_FORCE_N, SimParams


def _metrics(path):
    return json.loads((path / "metrics.json").read_text(), parse_constant=lambda c: math.nan)


def test_each_warning_has_one_kind_of_the_documented_set(tmp_path, fmus):
    k_t = SimParams().contact.tissue_stiffness_N_per_m
    # a press the closed form puts between a 6 N limit and the 20 N reflex: force-limit, not reflex
    soft = expected_flat_force(200.0, k_t, 0.06, 0.0)
    assert 6.0 < soft < PANDA_REFLEX_FORCE_N
    assert (
        main(
            [
                "scan",
                "--scenario",
                "flat-press",
                "--out",
                str(tmp_path / "soft"),
                "--duration",
                "6",
                "--no-progress",
                "--set",
                "impedance.Kz=200",
                "--set",
                "motion.delta_z_m=0.06",
                "--set",
                "safety.max_force_N=6",
            ]
        )
        == 0
    )
    m = _metrics(tmp_path / "soft")
    assert m["warning_kinds"] == ["force-limit"], m["warnings"]
    assert len(m["warnings"]) == len(m["warning_kinds"])
    assert "below the Panda's 20 N collision reflex" in m["warnings"][0]
    # above the reflex (closed form > 20 N): the kind says the real robot would have stopped
    hard = expected_flat_force(3000.0, k_t, 0.15, 0.0)
    assert hard > PANDA_REFLEX_FORCE_N
    assert (
        main(
            [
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
        )
        == 0
    )
    m = _metrics(tmp_path / "hard")
    assert m["warning_kinds"] == ["reflex"], m["warnings"]
    # pressing away from the skin (δz < 0): no contact at all
    assert (
        main(
            [
                "scan",
                "--scenario",
                "flat-press",
                "--out",
                str(tmp_path / "air"),
                "--duration",
                "2",
                "--no-progress",
                "--set",
                "motion.delta_z_m=-0.05",
            ]
        )
        == 0
    )
    assert _metrics(tmp_path / "air")["warning_kinds"] == ["contact-loss"]
    # a scan that ends at its path's end, cut at 1 s: not completed
    assert (
        main(["scan", "--scenario", "static-neck", "--out", str(tmp_path / "neck"), "--duration", "1", "--no-progress"])
        == 0
    )
    m = _metrics(tmp_path / "neck")
    assert "path-incomplete" in m["warning_kinds"] and set(m["warning_kinds"]) <= set(WARNING_KINDS)
    assert len(m["warnings"]) == len(m["warning_kinds"])


def test_a_fixed_duration_run_that_stops_before_its_path_is_not_warned():
    m = {
        "n_force_samples": 100,
        "path_completed": False,
        "path_poses": 24,
        "path_poses_reached": 16,
        "max_force_N": 9.0,
        "true_max_force_N": 9.5,
    }
    assert classified_warnings(m, 20.0, path_must_complete=False) == []
    assert [k for k, _ in classified_warnings(m, 20.0, path_must_complete=True)] == ["path-incomplete"]
    assert [k for k, _ in classified_warnings({**m, "true_max_force_N": 20.5}, 20.0, path_must_complete=False)] == [
        "reflex"
    ]
