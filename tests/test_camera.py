"""The simulated SR305-like depth camera: intrinsics, geometry of the hits (against an exact
ray/skin intersection), noise law, missing pixels, eq. (1) into B, and the default capture
covering every scan region."""

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.geometry.frames import inv_T, make_T
from robust_core.params import ToolParams
from robust_core.scene.camera import (
    DEFAULT_CAMERA_B_M,
    DepthCamera,
    capture_default_cloud,
    default_capture_joints,
    default_capture_pose,
)
from robust_core.scene.phantom import SCAN_REGIONS, GelatinPhantom, default_phantom
from robust_core.scene.planning import pca_normal, plan_path

CAM = DepthCamera()
TOOL = ToolParams()


def _down_pose(cam_xyz):
    """Flange pose putting the camera at cam_xyz looking straight down (z_C = -z_B)."""
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    return make_T(R, cam_xyz) @ inv_T(TOOL.T_F_C)


@pytest.fixture(scope="module")
def default_capture():
    return CAM.capture(default_phantom(), default_capture_pose(), seed=0)


def _tilted_pose():
    """Down-looking over the neck root, the flange turned 20 deg about x_B: oblique rays."""
    tilt = make_T(np.array([[1, 0, 0], [0, np.cos(0.35), -np.sin(0.35)], [0, np.sin(0.35), np.cos(0.35)]]))
    return _down_pose((0.45, 0.05, 0.5)) @ tilt


def _exact_depth(surface, T_B_C, rows, cols, z_range=(0.0, 0.2), step_m=2.5e-4, n_bisect=40):
    """Depth of the first crossing of each pixel's ray with the exact skin h: marched in 0.25 mm
    steps through the slab z_range (the skin's height range), then bisected (NaN: no crossing)."""
    d = np.column_stack([(cols - CAM.cx_px) / CAM.fx_px, (rows - CAM.cy_px) / CAM.fy_px, np.ones(len(rows))])
    d = d @ T_B_C[:3, :3].T
    o = T_B_C[:3, 3]

    def f(t):
        return o[2] + t * d[:, 2] - surface.height(o[0] + t * d[:, 0], o[1] + t * d[:, 1])

    t, t_end = (z_range[1] - o[2]) / d[:, 2], (z_range[0] - o[2]) / d[:, 2]
    a, b = np.full(len(t), np.nan), np.full(len(t), np.nan)
    active = np.ones(len(t), bool)
    while active.any():
        t_next = np.minimum(t + step_m, t_end)
        crossed = active & (f(t_next) <= 0)
        a[crossed], b[crossed] = t[crossed], t_next[crossed]
        active &= ~crossed & (t_next < t_end)
        t = t_next
    hit = np.isfinite(a)
    for _ in range(n_bisect):
        m = np.where(hit, 0.5 * (a + b), 0.0)
        under = hit & (f(m) <= 0)
        b, a = np.where(under, m, b), np.where(under, a, m)
    return np.where(hit, 0.5 * (a + b), np.nan)


def test_intrinsics_match_the_sr305_field_of_view():
    h, v = CAM.fov_deg
    assert 66.0 <= h <= 72.0 and 52.0 <= v <= 56.0  # datasheet 69 +- 3 x 54 +- 2 deg
    assert CAM.depth_noise_sigma_m(0.4) == pytest.approx(0.003 * 0.16)


def test_noise_free_hits_lie_on_the_surface_and_reproject_to_their_pixels():
    ph = default_phantom()
    for T_B_F in (default_capture_pose(), _tilted_pose()):
        cap = CAM.capture(ph, T_B_F, seed=1, noise=False)
        p = cap.points_B
        assert len(p) > 200_000
        # on the skin within the noise model: distance along the exact normal, in units of the
        # depth noise sigma_z = k z^2 (the ray caster's 1 mm grid is the only error left)
        dist = np.abs(p[:, 2] - ph.height(p[:, 0], p[:, 1])) * ph.normal(p[:, 0], p[:, 1])[:, 2]
        r = dist / CAM.depth_noise_sigma_m(cap.points_C[:, 2])
        assert np.quantile(r, 0.999) < 0.05 and r.max() < 0.25
        c = CAM.fx_px * cap.points_C[:, 0] / cap.points_C[:, 2] + CAM.cx_px
        r = CAM.fy_px * cap.points_C[:, 1] / cap.points_C[:, 2] + CAM.cy_px
        np.testing.assert_allclose(c, cap.pixels[:, 1], atol=1e-9)
        np.testing.assert_allclose(r, cap.pixels[:, 0], atol=1e-9)
        # eq. (1) and the optical centre: each point's ray starts at the viewpoint
        vp = cap.viewpoint_B
        np.testing.assert_allclose(vp, (T_B_F @ TOOL.T_F_C)[:3, 3])
        u = (p - vp) / np.linalg.norm(p - vp, axis=1, keepdims=True)
        dirs_C = cap.points_C / np.linalg.norm(cap.points_C, axis=1, keepdims=True)
        np.testing.assert_allclose(u, dirs_C @ (T_B_F @ TOOL.T_F_C)[:3, :3].T, atol=1e-9)


@pytest.mark.parametrize("T_B_F", [default_capture_pose(), _tilted_pose()], ids=["down", "tilted"])
def test_noise_free_depth_is_the_exact_first_intersection(T_B_F):
    """The depth of every 37th pixel against the ray's first crossing of the analytic skin."""
    ph = default_phantom()
    cap = CAM.capture(ph, T_B_F, seed=1, noise=False)
    k = np.arange(0, CAM.width_px * CAM.height_px, 37)
    rows, cols = k // CAM.width_px, k % CAM.width_px
    ref = _exact_depth(ph, T_B_F @ TOOL.T_F_C, rows, cols)
    got = cap.depth_m[rows, cols]
    assert not np.any(np.isfinite(got) & np.isnan(ref))  # no surface that is not there
    both = np.isfinite(got) & np.isfinite(ref)
    assert both.sum() > 0.95 * len(k)
    r = np.abs(got - ref)[both] / CAM.depth_noise_sigma_m(ref[both])
    # all but the rays that graze the skin's cliffs (its ends at y_range, the torso's flanks),
    # which a 1 mm sampled surface cannot hold, agree to a tenth of the noise
    assert np.median(r) < 0.005 and np.mean(r < 0.1) > 0.995


def test_a_kept_scene_gives_the_same_capture_and_must_match_the_pose():
    ph = default_phantom()
    T_B_F = default_capture_pose()
    scene = CAM.sample_scene(ph, T_B_F @ TOOL.T_F_C)
    a, b = CAM.capture(ph, T_B_F, seed=3, scene=scene), CAM.capture(ph, T_B_F, seed=3)
    np.testing.assert_array_equal(a.points_B, b.points_B)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    with pytest.raises(UserError, match="another camera pose"):
        CAM.capture(ph, _tilted_pose(), seed=3, scene=scene)


@pytest.mark.parametrize("D", [0.4, 0.8])
def test_depth_noise_follows_k_z_squared_on_a_flat_target(D):
    gel = GelatinPhantom()
    cx, cy = gel.centre_xy_m
    cap = CAM.capture(gel, _down_pose((cx, cy, gel.top_z_m + D)), seed=2)
    # pixels whose ray meets the top face 5 mm inside its edges (camera looking straight down:
    # x_C = y_B, y_C = x_B)
    rr, cc = cap.pixels[:, 0], cap.pixels[:, 1]
    yB = cy + (cc - CAM.cx_px) / CAM.fx_px * D
    xB = cx + (rr - CAM.cy_px) / CAM.fy_px * D
    top = (np.abs(xB - cx) < gel.size_m[0] / 2 - 0.005) & (np.abs(yB - cy) < gel.size_m[1] / 2 - 0.005)
    z = cap.points_C[top, 2]
    assert len(z) > 2000
    sigma = 0.003 * D * D
    assert np.std(z) == pytest.approx(sigma, rel=0.06)
    assert abs(np.mean(z) - D) < 4 * sigma / np.sqrt(len(z))


@pytest.mark.slow
def test_out_of_range_pixels_are_missing():
    gel = GelatinPhantom()
    cx, cy = gel.centre_xy_m
    far = CAM.capture(gel, _down_pose((cx, cy, gel.top_z_m + 1.7)), seed=0)
    assert len(far.points_B) == 0 and far.missing["range"] > 300_000
    near = CAM.capture(gel, _down_pose((cx, cy, gel.top_z_m + 0.15)), seed=0)
    # the top face (0.15 m) is too close; only the floor around it (0.23 m) is seen
    assert far.missing["range"] > 0 and near.missing["range"] > 100_000
    assert near.points_C[:, 2].min() >= 0.2


def test_grazing_and_dropouts(default_capture):
    ph = default_phantom()
    cap = default_capture
    assert cap.missing["grazing"] > 1000
    n = ph.normal(cap.points_B[:, 0], cap.points_B[:, 1])
    u = cap.points_B - cap.viewpoint_B
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    inc = np.degrees(np.arccos(np.clip(-np.sum(u * n, axis=1), -1, 1)))
    assert inc.max() <= 75.0 + 1.0
    candidates = len(cap.points_B) + cap.missing["dropout"]
    assert cap.missing["dropout"] / candidates == pytest.approx(0.01, abs=0.0015)
    assert np.isnan(cap.depth_m).sum() == sum(cap.missing.values())


def test_default_cloud_contract_and_seed():
    p0, vp = capture_default_cloud(seed=0)
    p1, _ = capture_default_cloud(seed=1)
    # a fresh capture with the same seed is the same cloud (the default one is cached)
    fresh = CAM.capture(default_phantom(), default_capture_pose(), seed=0)
    np.testing.assert_array_equal(p0, fresh.points_B)
    p0[:] = 0.0  # callers own their copy
    assert np.any(capture_default_cloud(seed=0)[0] != 0.0)
    assert p0.shape[1] == 3 and len(p0) > 280_000 and not np.array_equal(p0[:1000], p1[:1000])
    np.testing.assert_allclose(vp, DEFAULT_CAMERA_B_M)
    ph = default_phantom()
    # 0.35-0.45 m above the chest and the neck
    for x, y in ((0.50, -0.12), (0.52, 0.12)):
        assert 0.35 <= vp[2] - ph.height(x, y) <= 0.45


def test_default_capture_pose_is_reachable_by_the_panda():
    from robust_core.robot.panda import load_panda

    q = default_capture_joints()
    robot = load_panda(TOOL)
    np.testing.assert_allclose(robot.fk(q, "flange"), default_capture_pose(), atol=1e-5)
    assert np.all(q >= robot.model.lowerPositionLimit) and np.all(q <= robot.model.upperPositionLimit)


@pytest.mark.parametrize("name", list(SCAN_REGIONS))
def test_default_cloud_covers_each_region_and_plans_on_it(default_capture, name):
    ph = default_phantom()
    cap = default_capture
    lim = np.array(SCAN_REGIONS[name].limits_B_m)
    g = 0.030
    # coverage: every whole 3 mm cell of the region's footprint holds cloud points (pixels are
    # ~0.85 mm apart at 0.4 m); the planner below also needs >= 10 points within g everywhere
    lo, hi = lim[:, :2].min(axis=0), lim[:, :2].max(axis=0)
    n_xy = np.floor((hi - lo) / 0.003).astype(int)
    p = cap.points_B
    cells = np.floor((p[:, :2] - lo) / 0.003).astype(int)
    cells = cells[np.all((cells >= 0) & (cells < n_xy), axis=1)]
    assert len(np.unique(cells, axis=0)) == np.prod(n_xy)
    path = plan_path(p, lim, g, viewpoint=cap.viewpoint_B)
    P = path.positions
    # noisy camera cloud: points within 1.5 mm of the skin (vertical distance bounds the normal one)
    assert np.abs(P[:, 2] - ph.height(P[:, 0], P[:, 1])).max() <= 1.5e-3
    # z against eq. (4) applied to the exact skin sampled at 1 mm (second method, no camera)
    ang = []
    for pt, z in zip(P, path.T[:, :3, 2]):
        X, Y = np.meshgrid(np.arange(pt[0] - g, pt[0] + g, 0.001), np.arange(pt[1] - g, pt[1] + g, 0.001))
        S = np.column_stack([X.ravel(), Y.ravel(), ph.height(X, Y).ravel()])
        n = pca_normal(S[np.linalg.norm(S - pt, axis=1) < g])
        ang.append(np.degrees(np.arccos(min(1.0, abs(float(n @ z))))))
        assert z[2] < 0  # into the body, away from the camera above
    if name == "clavicle":
        # its corner at the root of the neck lies on the body's flank (skin tilted ~50 deg):
        # the top-down camera loses the steepest part of that neighbourhood to grazing rays
        assert np.mean(ang) < 2.0 and max(ang) < 8.0
    else:
        assert max(ang) < 4.0
