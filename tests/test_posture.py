"""The shared posture rule (robust_core.robot.posture): start postures near the ready posture keep every
scan's whole reference chain inside the joint limits; analysis and co-simulation share it."""

from __future__ import annotations

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.params import SimParams
from robust_core.robot.panda import Q_READY, load_panda
from robust_core.robot.posture import POSTURE_MARGIN_RAD, posture_at, reference_chain, start_posture

SCANS = ("static-neck", "static-chest", "static-clavicle", "static-sternum", "moving-chest", "moving-neck")


def _scenario(name):
    from cosim.run import _planned_path
    from cosim.scenarios import get_scenario

    sc = get_scenario(name)
    p = SimParams().with_values(sc.values)
    return p, _planned_path(sc, p.planning.g_m, p.planning.min_normal_neighbours).T


@pytest.mark.parametrize("name", SCANS)
def test_ready_seeded_posture_keeps_the_whole_chain_inside_the_limits(name):
    p, path = _scenario(name)
    post = start_posture(p, path)
    # the default mounting (tool.mount_yaw_rad) makes the ready-seeded branch good: no search
    assert post.source == "ready"
    robot = load_panda(p.tool)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    refs = reference_chain(path, p.motion.delta_z_m, p.motion.approach_height_m)
    # the approach pose: first path pose raised along -z_U, reached by Pinocchio's FK
    T_app = path[0].copy()
    T_app[:3, 3] -= p.motion.approach_height_m * path[0][:3, 2]
    assert np.allclose(robot.fk(post.q0_rad, "probe"), T_app, atol=1e-5)
    # follow the chain as θm does (each IK from the last posture): margin everywhere
    q = post.q0_rad
    worst = float(np.min(np.minimum(q - lo, hi - q)))
    for T in refs[1:]:
        q = robot.ik(T, q, tol_m=1e-5, tol_rad=1e-4, max_iter=200)
        assert np.allclose(robot.fk(q, "probe")[:3, 3], T[:3, 3], atol=2e-5)
        worst = min(worst, float(np.min(np.minimum(q - lo, hi - q))))
    assert worst >= POSTURE_MARGIN_RAD
    assert worst == pytest.approx(post.margin_rad, abs=1e-6)
    # joints 1-3 and 5 within 1.6 rad of the ready posture (no flipped shoulder or wrist)
    assert np.all(np.abs(post.q0_rad - Q_READY)[[0, 1, 2, 4]] < 1.6)


def test_posture_rule_is_deterministic_and_cached_copies():
    p, path = _scenario("static-neck")
    a, b = start_posture(p, path), start_posture(p, path)
    assert np.array_equal(a.q0_rad, b.q0_rad)
    a.q0_rad[:] = 0.0
    assert not np.array_equal(start_posture(p, path).q0_rad, a.q0_rad)


def test_analysis_linearises_the_posture_the_cosimulation_starts_from():
    from analysis.poses import scan_pose
    from cosim.run import initial_posture

    p, path = _scenario("static-neck")
    sp = scan_pose("neck", p)
    q0 = initial_posture(p, path)
    assert np.allclose(sp.T_B_U, path[0])
    assert np.array_equal(sp.q0_rad, q0)
    robot = load_panda(p.tool)
    assert np.allclose(robot.fk(sp.q_rad, "probe"), path[0], atol=1e-5)
    # reached from q0 by a short joint motion (20 mm along z_U), not a different IK branch
    assert np.linalg.norm(sp.q_rad - q0) < 0.2
    assert np.array_equal(sp.q_rad, posture_at(p, path, 0, q0))


def test_unreachable_pose_is_a_clear_error():
    p = SimParams()
    T = np.eye(4)
    T[:3, 3] = (2.0, 0.0, 0.3)  # 2 m from the base
    with pytest.raises(UserError, match="unreachable"):
        start_posture(p, T[None], n_seeds=2)
