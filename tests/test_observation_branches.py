"""Observation branches (issue 21's benchmark): one co-simulation reports every combination of
the parameters that change only what the robot reports (robust_core.params.OBSERVATION_BRANCH_KEYS).

The independent truth is a separate run with the combination set as parameters: its own F_meas
and its own metrics. For a short static and a short moving scan, run once as set and once per
combination; the shared run's per-branch report (Panda.F_zU_obs, ``metrics_as_branch``) must equal
each separate run's report bit for bit, and the trajectory (pose, joint angles, true and contact
wrench) of all five runs must be identical, the premise of sharing one run. The runs carry sensor
biases and a tool-model error so that zeroing the wrench at the start changes the report, and the
robot moves so that the friction residual's side does: each check asserts the four branches'
reports differ, so a model that reported one branch four times would fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.metrics import BRANCH_FORCE_KEYS, branch_normal_forces, metrics_as_branch, observation_branch_slug
from cosim.recorder import load_results
from cosim.run import run_scenario
from robust_core.errors import UserError
from robust_core.params import OBSERVATION_BRANCH_KEYS, OBSERVATION_BRANCHES, SimParams

SCANS = {"static-neck": 5.0, "moving-chest": 8.0}
"""Scenario -> duration (s): the shortest runs whose scanning window holds in-contact samples
(static-neck's press-in ends near 4 s, moving-chest's near 5.5 s)."""
SENSING = {
    "robot.torque_sensor_bias_Nm": (0.3, -0.2, 0.1, 0.25, -0.05, 0.04, -0.02),
    "robot.tool_mass_error_kg": 0.05,
}
"""Sensor biases (N m) and a tool-model error (kg), within robust_core.uncertainty's ranges, so
that the start's estimate, which force_offset_removed subtracts, is not zero."""
TRAJECTORY = (
    "Panda.p",
    "Panda.quat",
    "Panda.q",
    "Panda.v",
    "Panda.F_true",
    "Contact.F",
    "Motion.p_ref",
    "Motion.index",
)

pytestmark = pytest.mark.slow  # ten scans: about 4 s


@pytest.fixture(scope="module", params=list(SCANS))
def runs(request, fmus, tmp_path_factory):
    """(shared run, {slug: separate run}) of one scan; a run is (metrics, recorded data)."""
    name = request.param
    tmp = tmp_path_factory.mktemp(name)

    def run(label, values):
        out = tmp / label
        metrics = run_scenario(name, out, {**SENSING, **values}, duration=SCANS[name], fmus=fmus)
        arrays, _ = load_results(out)
        return metrics, arrays

    shared = run("shared", {})
    separate = {observation_branch_slug(b): run(observation_branch_slug(b), b) for b in OBSERVATION_BRANCHES}
    return shared, separate


def test_the_branches_leave_the_trajectory_alone(runs):
    """Pose, twist, joint angles, true and contact wrench and the reference of runs that differ
    only in the observation branches: identical, bit for bit (why: model.c's file comment)."""
    (_, shared), separate = runs
    for slug, (_, data) in separate.items():
        for key in TRAJECTORY:
            assert np.array_equal(data[key], shared[key]), f"{slug}: {key} differs from the run as set"


def test_each_branch_reports_what_its_own_run_reports(runs):
    """The shared run's F_zU_obs of each branch is |F_meas[3]| of the run with that branch set,
    every sample bit for bit; and every run reports all four branches alike."""
    (_, shared), separate = runs
    reports = []
    for slug, (_, data) in separate.items():
        settings = next(b for b in OBSERVATION_BRANCHES if observation_branch_slug(b) == slug)
        own = np.abs(data["Panda.F_meas"][:, 2])
        assert np.array_equal(branch_normal_forces(shared, settings), own), slug
        assert np.array_equal(data["Panda.F_zU_obs"], shared["Panda.F_zU_obs"]), slug
        reports.append(own)
    assert all(not np.array_equal(a, b) for i, a in enumerate(reports) for b in reports[i + 1 :])


def test_metrics_as_branch_are_the_branch_runs_metrics(runs):
    """metrics_as_branch of the shared run equals each separate run's reported-force metrics (the
    keys the validation pools) bit for bit; the true force's metrics are the run's own."""
    (shared, _), separate = runs
    means = set()
    for slug, (metrics, _) in separate.items():
        settings = next(b for b in OBSERVATION_BRANCHES if observation_branch_slug(b) == slug)
        as_branch = metrics_as_branch(shared, settings)
        assert metrics["n_force_samples"] > 0
        for key in BRANCH_FORCE_KEYS:
            assert as_branch[key] == metrics[key], f"{slug}: {key} {as_branch[key]!r} != {metrics[key]!r}"
        assert as_branch["true_mean_force_N"] == metrics["true_mean_force_N"]
        assert as_branch["observation_branch"] == slug
        means.add(metrics["mean_force_N"])
    assert len(means) == 4


def test_the_run_as_set_is_its_own_branch(runs):
    """The run with the defaults reports as the default branch (params.py's values): its top-level
    force metrics are that branch's entry of observation_branches, and F_meas[3] its F_zU_obs."""
    (metrics, data), _ = runs
    robot = SimParams().robot
    default = {k: getattr(robot, k.split(".", 1)[1]) for k in OBSERVATION_BRANCH_KEYS}
    entry = metrics["observation_branches"][observation_branch_slug(default)]
    assert {k: metrics[k] for k in BRANCH_FORCE_KEYS} == entry
    assert np.array_equal(branch_normal_forces(data, default), np.abs(data["Panda.F_meas"][:, 2]))


@pytest.mark.parametrize(
    "settings, says",
    [
        ({"robot.friction_scale": 1.0, "robot.friction_link_side": True}, "robot.friction_scale: not an observation"),
        ({"robot.friction_link_side": True}, "robot.force_offset_removed: missing"),
        ({"robot.friction_link_side": 1, "robot.force_offset_removed": False}, "robot.friction_link_side: an obs"),
    ],
)
def test_a_setting_that_is_not_an_observation_branch_is_named(settings, says):
    """A parameter that acts on the trajectory, a missing branch key or a non-boolean value: one
    UserError naming the key (what metrics.json holds is never consulted)."""
    with pytest.raises(UserError, match=says):
        metrics_as_branch({"observation_branches": {}}, settings)
    with pytest.raises(UserError, match=says):
        branch_normal_forces({}, settings)


def test_the_slug_is_sorted_and_lowercase():
    """The key of observation_branches, whatever the order of the settings."""
    slug = observation_branch_slug({"robot.friction_link_side": True, "robot.force_offset_removed": False})
    assert slug == "force_offset_removed=false,friction_link_side=true"
