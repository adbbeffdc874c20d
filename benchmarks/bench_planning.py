"""Benchmark: path planning over a full 640 x 480 camera cloud (307,200 points).

g = 30 mm over a 150 mm x 100 mm patch of the default phantom's chest. Times, in one process:
  * plan_path (Fig. 3 complete: grid, eq. 3 by k-d tree, eq. 4 normals, orientations),
  * eq. (3) alone by brute force: for every grid point the cross-product distance to all
    307,200 points (project_eq3_bruteforce), on the grid plan_path ended with,
and prints both and their ratio (target for plan_path: <= 0.2 s on these machines).

    python benchmarks/bench_planning.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from robust_core.scene.camera import DepthCamera, default_capture_pose
from robust_core.scene.phantom import MIDLINE_X_M, default_phantom
from robust_core.scene.planning import grid_points, limits_plane_normal, plan_path, project_eq3_bruteforce


def full_cloud() -> tuple[np.ndarray, np.ndarray]:
    """Every pixel valid (no dropouts, no grazing cut-off): exactly 640 x 480 points."""
    cam = DepthCamera(dropout_fraction=0.0, max_incidence_deg=180.0)
    cap = cam.capture(default_phantom(), default_capture_pose(), seed=0)
    return cap.points_B, cap.viewpoint_B


def _once(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    pts, vp = full_cloud()
    ph = default_phantom()
    x0, y0 = MIDLINE_X_M, -0.13
    xy = [(x0 - 0.075, y0 - 0.05), (x0 + 0.075, y0 - 0.05), (x0 + 0.075, y0 + 0.05), (x0 - 0.075, y0 + 0.05)]
    limits = np.array([(x, y, float(ph.height(x, y))) for x, y in xy])
    g = 0.030
    print(f"cloud: {len(pts)} points (640 x 480 = {640 * 480}); patch 150 x 100 mm, g = {g * 1e3:.0f} mm")

    path = plan_path(pts, limits, g, viewpoint=vp)
    n = limits_plane_normal(limits)
    sigma = grid_points(limits, path.n_cols, path.n_rows)
    order = [
        (r, c)
        for r in range(path.n_rows)
        for c in (range(path.n_cols) if r % 2 == 0 else range(path.n_cols - 1, -1, -1))
    ]
    s = np.array([sigma[r, c] for r, c in order])
    # interleaved, so that load from other processes on the shared machine hits both alike
    wall = {"plan": [], "brute": []}
    cpu = {"plan": [], "brute": []}
    for _ in range(args.repeat):
        for name, fn in (
            ("plan", lambda: plan_path(pts, limits, g, viewpoint=vp)),
            ("brute", lambda: project_eq3_bruteforce(pts, s, n)),
        ):
            out, w, c = _once(fn)
            wall[name].append(w)
            cpu[name].append(c)
            if name == "brute":
                j = out
    same = np.allclose(
        np.linalg.norm(np.cross(pts[j] - s, n), axis=1),
        np.linalg.norm(np.cross(path.positions - s, n), axis=1),
        atol=1e-12,
    )
    print(f"path: {len(path)} poses ({path.n_rows} rows x {path.n_cols}); eq. 3 results identical: {same}")
    med = {k: statistics.median(v) for k, v in wall.items()}
    best = {k: min(v) for k, v in wall.items()}
    cmed = {k: statistics.median(v) for k, v in cpu.items()}
    for k, label in (("plan", "plan_path (whole Fig. 3, k-d tree)"), ("brute", "eq. (3) alone, brute force")):
        print(
            f"{label:<36}: wall median {med[k] * 1e3:7.1f} ms, best {best[k] * 1e3:7.1f} ms; "
            f"CPU median {cmed[k] * 1e3:7.1f} ms"
        )
    print(
        f"ratio brute-force eq. 3 / plan_path  : {best['brute'] / best['plan']:.1f} x (best wall), "
        f"{cmed['brute'] / cmed['plan']:.1f} x (median CPU)"
    )
    print(
        f"target plan_path <= 200 ms: {'met' if best['plan'] <= 0.2 else 'MISSED'} (best wall; median "
        f"{med['plan'] * 1e3:.0f} ms with {len(wall['plan'])} runs, load from other processes included)"
    )


if __name__ == "__main__":
    main()
