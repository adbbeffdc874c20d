"""Path planning of Fig. 3 on analytic surfaces with known normals, plus bad inputs.

The surfaces (plane, cylinder, sphere, saddle) are sampled at 1 mm; their true inward normals
and distances come from the analytic geometry, not from the planner.
"""

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.scene.planning import (
    CSV_HEADER,
    grid_counts,
    pca_normal,
    plan_path,
    project_eq3_bruteforce,
    read_path_csv,
)

G = 0.030
VIEW = np.array([0.0, 0.0, 0.45])  # camera ~0.4 m above every surface below (z in 0..0.1)


# -- analytic surfaces: points (N, 3), distance(p), inward normal(p), limits ---------------------
def plane():
    a, b, c = 0.15, -0.10, 0.05  # z = c + a x + b y, tilted ~10 deg
    xs = np.arange(-0.12, 0.1205, 0.001)
    ys = np.arange(-0.10, 0.1005, 0.001)
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel(), (c + a * X + b * Y).ravel()])
    up = np.array([-a, -b, 1.0]) / np.linalg.norm([-a, -b, 1.0])
    dist = lambda p: np.abs((p - [0, 0, c]) @ up)
    normal = lambda p: np.tile(-up, (len(p), 1))
    f = lambda x, y: (x, y, c + a * x + b * y)
    lim = np.array([f(-0.075, -0.05), f(0.075, -0.05), f(0.075, 0.05), f(-0.075, 0.05)])
    return pts, dist, normal, lim


def cylinder():
    R = 0.08  # axis along y at z = 0 (an arm or neck lying along y)
    th = np.arange(-1.0, 1.0, 0.001 / R)
    ys = np.arange(-0.10, 0.1005, 0.001)
    TH, Y = np.meshgrid(th, ys)
    pts = np.column_stack([(R * np.sin(TH)).ravel(), Y.ravel(), (R * np.cos(TH)).ravel()])
    dist = lambda p: np.abs(np.hypot(p[:, 0], p[:, 2]) - R)
    normal = lambda p: -np.column_stack([p[:, 0], 0 * p[:, 0], p[:, 2]]) / np.hypot(p[:, 0], p[:, 2])[:, None]
    t = 0.6
    lim = np.array(
        [
            (-R * np.sin(t), -0.06, R * np.cos(t)),
            (R * np.sin(t), -0.06, R * np.cos(t)),
            (R * np.sin(t), 0.06, R * np.cos(t)),
            (-R * np.sin(t), 0.06, R * np.cos(t)),
        ]
    )
    return pts, dist, normal, lim


def sphere():
    R = 0.10  # centre at the origin; Fibonacci lattice at ~1 mm spacing on the upper cap
    n_full = int(4 * np.pi * R * R / 1e-6)
    k = np.arange(n_full) + 0.5
    zc = 1 - 2 * k / n_full
    keep = zc > np.cos(np.radians(65))
    phi = np.pi * (1 + 5**0.5) * k[keep]
    zc = zc[keep]
    r = np.sqrt(1 - zc * zc)
    pts = R * np.column_stack([r * np.cos(phi), r * np.sin(phi), zc])
    dist = lambda p: np.abs(np.linalg.norm(p, axis=1) - R)
    normal = lambda p: -p / np.linalg.norm(p, axis=1, keepdims=True)

    def on(x, y):
        return (x, y, np.sqrt(R * R - x * x - y * y))

    lim = np.array([on(-0.05, -0.035), on(0.05, -0.035), on(0.05, 0.035), on(-0.05, 0.035)])
    return pts, dist, normal, lim


def saddle():
    c = 0.3  # z = (x^2 - y^2) / c + 0.05
    xs = np.arange(-0.12, 0.1205, 0.001)
    ys = np.arange(-0.11, 0.1105, 0.001)
    X, Y = np.meshgrid(xs, ys)
    f = lambda x, y: (x * x - y * y) / c + 0.05
    pts = np.column_stack([X.ravel(), Y.ravel(), f(X, Y).ravel()])

    def up(p):
        n = np.column_stack([-2 * p[:, 0] / c, 2 * p[:, 1] / c, np.ones(len(p))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    dist = lambda p: np.abs(p[:, 2] - f(p[:, 0], p[:, 1])) * up(p)[:, 2]  # first order
    normal = lambda p: -up(p)
    lim = np.array([(x, y, f(x, y)) for x, y in ((-0.07, -0.05), (0.07, -0.05), (0.07, 0.05), (-0.07, 0.05))])
    return pts, dist, normal, lim


SURFACES = {"plane": plane, "cylinder": cylinder, "sphere": sphere, "saddle": saddle}


def _check_path(path, lim, dist, normal, tol_m, tol_deg):
    P = path.positions
    assert np.all(dist(P) <= tol_m), f"max distance {dist(P).max() * 1e3:.3f} mm"
    Z = path.T[:, :3, 2]
    ang = np.degrees(np.arccos(np.clip(np.sum(Z * normal(P), axis=1), -1, 1)))
    assert ang.max() <= tol_deg, f"max normal error {ang.max():.2f} deg"
    R = path.T[:, :3, :3]
    np.testing.assert_allclose(np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cross(R[:, :, 0], R[:, :, 1]), R[:, :, 2], atol=1e-9)
    # rows: consecutive in scan order within a row, alternating direction along ι1 -> ι2
    e1 = (lim[1] - lim[0]) / np.linalg.norm(lim[1] - lim[0])
    rows = path.row
    assert np.all(np.diff(rows) >= 0) and rows[0] == 0
    assert len(np.unique(rows)) == path.n_rows >= 2
    signs = []
    for r in np.unique(rows):
        pr = P[rows == r]
        assert len(pr) == path.n_cols
        steps = np.diff(pr, axis=0) @ e1
        assert np.all(steps > 0) or np.all(steps < 0)
        signs.append(np.sign(steps[0]))
        assert np.all(np.linalg.norm(np.diff(pr, axis=0), axis=1) <= G + 1e-12)
    assert signs[0] > 0 and all(signs[i] == -signs[i + 1] for i in range(len(signs) - 1))
    # neighbours across rows (same grid column) also within g
    grid = np.empty((path.n_rows, path.n_cols, 3))
    for r in range(path.n_rows):
        pr = P[rows == r]
        grid[r] = pr if r % 2 == 0 else pr[::-1]
    assert np.linalg.norm(np.diff(grid, axis=0), axis=2).max() <= G + 1e-12
    # the probe never turns: y keeps its sign along the scan direction, on every row
    y_along = R[:, :, 1] @ e1
    assert np.all(y_along > 0.5), y_along.min()
    return ang, dist(P)


@pytest.mark.parametrize("name", list(SURFACES))
def test_analytic_surface_exact_cloud(name):
    pts, dist, normal, lim = SURFACES[name]()
    path = plan_path(pts, lim, G, viewpoint=VIEW)
    _check_path(path, lim, dist, normal, tol_m=0.5e-3, tol_deg=2.0)


def _depth_noise(cam, points: np.ndarray, view_dir: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Points (N, 3) relative to the optical centre moved along their viewing rays by
    N(0, sigma_z(depth)), depth = point . view_dir (the optical axis): the camera's noise model
    on an analytic cloud (DepthCamera.capture applies the same sigma_z to its ray-cast hits)."""
    axis = view_dir / np.linalg.norm(view_dir)
    z = points @ axis
    z_noisy = z + rng.standard_normal(z.shape) * cam.depth_noise_sigma_m(np.abs(z))
    return points * (z_noisy / z)[:, None]


@pytest.mark.parametrize("name", list(SURFACES))
def test_analytic_surface_with_camera_noise(name):
    from robust_core.scene.camera import DepthCamera

    pts, dist, normal, lim = SURFACES[name]()
    cam = DepthCamera()
    # camera above, looking down (C: z_C = -z_B): noise along each viewing ray, sigma(z) of the SR305 model
    rng = np.random.default_rng(7)
    noisy = _depth_noise(cam, pts - VIEW, np.array([0.0, 0.0, -1.0]), rng) + VIEW
    # the noise is really there: sigma_z = 0.37-0.6 mm at 0.35-0.45 m, along the rays
    assert np.sqrt(np.mean(dist(noisy) ** 2)) > 0.2e-3
    path = plan_path(noisy, lim, G, viewpoint=VIEW)
    _check_path(path, lim, dist, normal, tol_m=1.5e-3, tol_deg=4.0)


def test_minimal_grid_on_plane():
    pts, dist, normal, lim = plane()
    path = plan_path(pts, lim, G, viewpoint=VIEW)
    # edges 150 mm x 100 mm (in-plane lengths): ceil(L/g) + 1 points
    along = np.linalg.norm(lim[1] - lim[0])
    across = np.linalg.norm(lim[3] - lim[0])
    assert (path.n_cols, path.n_rows) == (int(np.ceil(along / G)) + 1, int(np.ceil(across / G)) + 1)
    assert len(path) == path.n_cols * path.n_rows
    # one fewer point per row would need a spacing above g
    assert along / (path.n_cols - 2) > G and across / (path.n_rows - 2) > G


def test_grid_counts_exact_multiple():
    lim = np.array([[0, 0, 0], [0.09, 0, 0], [0.09, 0.06, 0], [0, 0.06, 0]], float)
    assert grid_counts(lim, 0.03) == (4, 3)
    assert grid_counts(lim, 0.0299) == (5, 4)


def test_curved_surface_refines_grid_so_path_spacing_stays_within_g():
    # half cylinder of radius 50 mm seen from above, limits at +-70 deg: the chord grid alone
    # would give arc neighbours far beyond g near the flanks
    R = 0.05
    th = np.arange(-1.4, 1.4, 0.001 / R)
    ys = np.arange(-0.06, 0.0605, 0.001)
    TH, Y = np.meshgrid(th, ys)
    pts = np.column_stack([(R * np.sin(TH)).ravel(), Y.ravel(), (R * np.cos(TH)).ravel()])
    t = np.radians(70)
    lim = np.array(
        [
            (-R * np.sin(t), -0.02, R * np.cos(t)),
            (R * np.sin(t), -0.02, R * np.cos(t)),
            (R * np.sin(t), 0.02, R * np.cos(t)),
            (-R * np.sin(t), 0.02, R * np.cos(t)),
        ]
    )
    path = plan_path(pts, lim, G, viewpoint=VIEW)
    chord_cols, _ = grid_counts(lim, G)
    assert path.n_cols > chord_cols
    for r in range(path.n_rows):
        pr = path.positions[path.row == r]
        assert np.linalg.norm(np.diff(pr, axis=0), axis=1).max() <= G + 1e-12


def test_eq3_cells_match_bruteforce():
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.1, -0.1, 0], [0.1, 0.1, 0.02], (20000, 3))
    lim = np.array([[-0.06, -0.05, 0.01], [0.06, -0.05, 0.012], [0.06, 0.05, 0.01], [-0.06, 0.05, 0.008]])
    path = plan_path(pts, lim, 0.03, viewpoint=[0, 0, 0.5], min_neighbours=3)
    from robust_core.scene.planning import grid_points, limits_plane_normal

    n = limits_plane_normal(lim)
    sigma = grid_points(lim, path.n_cols, path.n_rows)
    order = [
        (r, c)
        for r in range(path.n_rows)
        for c in (range(path.n_cols) if r % 2 == 0 else range(path.n_cols - 1, -1, -1))
    ]
    s = np.array([sigma[r, c] for r, c in order])
    j = project_eq3_bruteforce(pts, s, n)
    dist_tree = np.linalg.norm(np.cross(path.positions - s, n), axis=1)
    dist_brute = np.linalg.norm(np.cross(pts[j] - s, n), axis=1)
    np.testing.assert_allclose(dist_tree, dist_brute, atol=1e-12)


def test_eq4_neighbourhoods_match_bruteforce():
    """The normals' neighbour counts (cloud points strictly within g of each path point) equal a
    brute-force count over the whole cloud, and each normal is the PCA normal of exactly those;
    for the path points inside the limits (the planner looks for neighbours among the points
    within g of the limits' rectangle in the plane, so at an edge point a neighbour up to 2 g
    out is missed, as it was with the k-d tree)."""
    rng = np.random.default_rng(4)
    pts = rng.uniform([-0.1, -0.1, 0], [0.1, 0.1, 0.02], (20000, 3))
    lim = np.array([[-0.06, -0.05, 0.01], [0.06, -0.05, 0.012], [0.06, 0.05, 0.01], [-0.06, 0.05, 0.008]])
    g = 0.03
    path = plan_path(pts, lim, g, viewpoint=[0, 0, 0.5], min_neighbours=3)
    inside = np.all(
        (path.positions[:, :2] >= lim[:, :2].min(axis=0)) & (path.positions[:, :2] <= lim[:, :2].max(axis=0)), axis=1
    )
    assert inside.sum() >= len(path) // 3
    d = np.linalg.norm(pts[None, :, :] - path.positions[inside, None, :], axis=2)
    np.testing.assert_array_equal(path.n_neighbours[inside], (d < g).sum(axis=1))
    for i, k in enumerate(np.flatnonzero(inside)):
        z = pca_normal(pts[d[i] < g])
        assert abs(abs(np.dot(z, path.T[k, :3, 2])) - 1.0) < 1e-12


def test_viewpoint_decides_inward_direction():
    pts, dist, normal, lim = plane()
    up = plan_path(pts, lim, G, viewpoint=VIEW)
    down = plan_path(pts, lim, G, viewpoint=-VIEW)
    assert np.all(up.T[:, 2, 2] < 0) and np.all(down.T[:, 2, 2] > 0)
    # default viewpoint = cloud frame origin, which lies below this plane (z = 0.05 at the origin)
    default = plan_path(pts, lim, G)
    assert np.all(default.T[:, 2, 2] > 0)


def test_csv_round_trip(tmp_path):
    pts, dist, normal, lim = sphere()
    path = plan_path(pts, lim, G, viewpoint=VIEW)
    f = path.to_csv(tmp_path / "path.csv")
    lines = f.read_text().splitlines()
    assert lines[0] == CSV_HEADER and len(lines) == len(path) + 1
    back = read_path_csv(f)
    np.testing.assert_allclose(back.positions, path.positions, atol=1e-9)
    np.testing.assert_allclose(back.T, path.T, atol=1e-7)
    np.testing.assert_array_equal(back.row, path.row)


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty"),
        ("a,b,c\n", "header"),
        (CSV_HEADER + "\n", "no poses"),
        (CSV_HEADER + "\n0,0,1,2,3,1,0,0\n", "line 2: expected 9 fields"),
        (CSV_HEADER + "\n0,0,1,2,x,1,0,0,0\n", "line 2: not a number"),
        (CSV_HEADER + "\n0,0,1,2,3,2,0,0,0\n", "line 2: quaternion norm"),
        (CSV_HEADER + "\n0,0,1,2,nan,1,0,0,0\n", "line 2: NaN"),
        (CSV_HEADER + "\n0,0,1,2,3,1,0,0,0\n5,0,1,2,3,1,0,0,0\n", "line 3: index 5"),
    ],
)
def test_bad_csv(tmp_path, content, match):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(UserError, match="bad.csv.*" + match):
        read_path_csv(f)


# -- bad inputs ----------------------------------------------------------------------------------
def test_bad_inputs():
    pts, _, _, lim = plane()
    with pytest.raises(UserError, match="cloud.*empty"):
        plan_path(np.zeros((0, 3)), lim, G)
    with pytest.raises(UserError, match="exactly 4 limit points, got 3"):
        plan_path(pts, lim[:3], G)
    with pytest.raises(UserError, match="exactly 4 limit points, got 5"):
        plan_path(pts, np.vstack([lim, lim[:1]]), G)
    for g in (0.0, -0.01, float("nan")):
        with pytest.raises(UserError, match="g: must be > 0"):
            plan_path(pts, lim, g)
    far = lim.copy()
    far[2, 2] += 0.07  # 70 mm above the plane: farther than 2 g = 60 mm
    with pytest.raises(UserError, match="limit 3 .* farther than 2\\*g = 60.0 mm"):
        plan_path(pts, far, G)
    with pytest.raises(UserError, match="collinear"):
        plan_path(pts, np.array([lim[0], lim[1], lim[1], lim[0]]), G)
    with pytest.raises(UserError, match="viewpoint"):
        plan_path(pts, lim, G, viewpoint=[0, 1])


def test_nan_points_are_dropped_but_too_few_is_an_error():
    pts, dist, normal, lim = plane()
    noisy = pts.copy()
    noisy[::7] = np.nan
    path = plan_path(noisy, lim, G, viewpoint=VIEW)
    assert np.all(np.isfinite(path.positions))
    with pytest.raises(UserError, match="only 5 finite points"):
        plan_path(np.vstack([pts[:5], np.full((50, 3), np.nan)]), lim, G)


def test_too_few_neighbours_for_a_normal():
    _, _, _, lim = plane()
    X, Y = np.meshgrid(np.arange(-0.12, 0.121, 0.012), np.arange(-0.10, 0.101, 0.012))
    sparse = np.column_stack([X.ravel(), Y.ravel(), 0.05 + 0.15 * X.ravel() - 0.10 * Y.ravel()])
    # a 12 mm lattice: about pi 30^2 / 12^2 = 20 points within g
    with pytest.raises(UserError, match="path point 0 .* cloud points within g = 30.0 mm; .* at least 50"):
        plan_path(sparse, lim, G, viewpoint=VIEW, min_neighbours=50)


def test_hole_under_a_grid_point():
    pts, _, _, lim = plane()
    # cut a 70 mm hole in the middle of the patch
    keep = np.hypot(pts[:, 0], pts[:, 1]) > 0.035
    with pytest.raises(UserError, match="no cloud point within g|has only"):
        plan_path(pts[keep], lim, 0.010, viewpoint=VIEW)
