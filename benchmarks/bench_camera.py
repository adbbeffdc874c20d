"""Benchmark: one 640 x 480 capture of the default phantom from the default pose, today's ray
caster against the ray marcher it replaced (kept below, verbatim but for names and the grid
sampling, which it shares with today's: robust_core.scene.camera.slab_grid), in one process.

Prints, per capture (wall and CPU, best of --repeat):
  * the old capture (3 mm march + bisection on the 1 mm grid in numpy, secant step on the exact
    h everywhere; the grid sampled in every capture),
  * the new capture with a kept Scene (what repeated captures from one pose cost: Monte Carlo),
  * the new capture making its Scene (what a single capture costs: 1 mm sampling of the exact h),
  * the first new capture of the process (its Scene sampled, the C kernels loaded),
and the ratio old / new (target: new <= 30 ms, a real depth camera's frame time); then the
agreement of the two noise-free depth images in units of the noise sigma_z = k z^2.

    python benchmarks/bench_camera.py [--repeat N] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robust_core.geometry.frames import camera_to_base  # noqa: E402
from robust_core.params import ToolParams  # noqa: E402
from robust_core.scene.camera import DepthCamera, default_capture_pose, slab_grid  # noqa: E402
from robust_core.scene.phantom import HeightField, default_phantom  # noqa: E402


# -- the ray marcher before the depth buffer (robust_core/camera.py at 85e3f5f) ---------------
def old_capture(cam: DepthCamera, surface, T_B_F, T_F_C=None, seed=0, noise=True):
    """Returns (depth (H, W) with NaN, points_B, missing counts)."""
    T_F_C = ToolParams().T_F_C if T_F_C is None else np.asarray(T_F_C, float)
    T_B_C = np.asarray(T_B_F, float) @ T_F_C
    rng = np.random.default_rng(seed)
    H, W = cam.height_px, cam.width_px
    d_C = cam.rays_C().reshape(-1, 3)
    d_B = d_C @ T_B_C[:3, :3].T
    o = T_B_C[:3, 3]
    depth = np.full(H * W, np.nan)
    missing = {"no_hit": 0, "range": 0, "grazing": 0, "dropout": 0}
    hf, gx, gy, z_lo, z_hi = _old_sample_surface(cam, surface, o, d_B)
    down = d_B[:, 2] < -1e-9
    t_in = np.where(down, (z_hi - o[2]) / np.where(down, d_B[:, 2], -1.0), np.inf)
    t_out = np.where(down, (z_lo - o[2]) / np.where(down, d_B[:, 2], -1.0), -np.inf)
    t_in = np.maximum(t_in, 1e-4)
    hit_t = _old_march(hf, o, d_B, t_in, t_out)
    ok = np.isfinite(hit_t)
    missing["no_hit"] = int((~ok).sum())
    idx = np.flatnonzero(ok)
    t = DepthCamera._refine(surface, o, d_B[idx], hit_t[idx])
    p = o + t[:, None] * d_B[idx]
    n = np.column_stack([-gx.height(p[:, 0], p[:, 1]), -gy.height(p[:, 0], p[:, 1]), np.ones(len(p))])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    u = d_B[idx] / np.linalg.norm(d_B[idx], axis=1, keepdims=True)
    cos_inc = -np.sum(u * n, axis=1)
    in_range = (t >= cam.min_range_m) & (t <= cam.max_range_m)
    grazing = cos_inc < np.cos(np.radians(cam.max_incidence_deg))
    drop = rng.random(len(t)) < cam.dropout_fraction
    missing["range"] = int((~in_range).sum())
    missing["grazing"] = int((in_range & grazing).sum())
    missing["dropout"] = int((in_range & ~grazing & drop).sum())
    good = in_range & ~grazing & ~drop
    idx, t, cos_inc = idx[good], t[good], cos_inc[good]
    if noise:
        t = t + rng.standard_normal(len(t)) * cam.depth_noise_sigma_m(t)
    depth[idx] = t
    points_B = camera_to_base(T_B_F, T_F_C, d_C[idx] * t[:, None])
    skin = np.array([224.0, 172.0, 150.0])
    shade = 0.35 + 0.65 * np.clip(cos_inc, 0.0, 1.0)
    np.clip(skin[None, :] * shade[:, None], 0, 255).astype(np.uint8)  # the colours, as it made them
    np.column_stack([idx // W, idx % W])  # the pixels
    return depth.reshape(H, W), points_B, missing


def _old_sample_surface(cam, surface, o, d_B, spacing=0.001):
    ends = o + cam.max_range_m * d_B[[0, cam.width_px - 1, -cam.width_px, -1]]
    xs, ys, Z, z_lo, z_hi = slab_grid(surface, o, d_B, ends, cam.max_range_m, spacing)
    z_lo = min(z_lo, float(Z.min()) - 0.001)
    z_hi = max(z_hi, float(Z.max()) + 0.001)
    gy, gx = np.gradient(Z, spacing)

    def mk(a):
        return HeightField(xs[0], ys[0], spacing, spacing, a)

    return mk(Z), mk(gx), mk(gy), z_lo, z_hi


def _old_march(hf, o, d, t_in, t_out, step=0.003, n_bisect=10):
    n = len(d)
    hit = np.full(n, np.inf)
    lo = t_in.copy()
    active = np.flatnonzero(t_in < t_out)

    def f(ix, t):
        return o[2] + t * d[ix, 2] - hf.height(o[0] + t * d[ix, 0], o[1] + t * d[ix, 1])

    f_lo = f(active, lo[active])
    below = f_lo <= 0
    hit[active[below]] = lo[active[below]]
    active = active[~below]
    br_lo, br_hi, br_ix = [], [], []
    while active.size:
        t_next = np.minimum(lo[active] + step, t_out[active])
        crossed = f(active, t_next) <= 0
        br_ix.append(active[crossed])
        br_lo.append(lo[active[crossed]])
        br_hi.append(t_next[crossed])
        lo[active] = t_next
        active = active[~crossed & (t_next < t_out[active])]
    if br_ix:
        ix, a, b = np.concatenate(br_ix), np.concatenate(br_lo), np.concatenate(br_hi)
        for _ in range(n_bisect):
            m = 0.5 * (a + b)
            under = f(ix, m) <= 0
            b = np.where(under, m, b)
            a = np.where(under, a, m)
        hit[ix] = 0.5 * (a + b)
    return hit


# -- measurement -------------------------------------------------------------------------------
def _best(fn, repeat):
    wall, cpu, out = [], [], None
    for i in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn(i)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return out, 1e3 * min(wall), 1e3 * min(cpu), 1e3 * float(np.median(wall))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="captures per new variant (the old one: a fifth)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    cam, ph, T_B_F = DepthCamera(), default_phantom(), default_capture_pose()
    T_B_C = T_B_F @ ToolParams().T_F_C

    w0 = time.perf_counter()
    cam.capture(ph, T_B_F, seed=0)
    first_ms = 1e3 * (time.perf_counter() - w0)
    scene = cam.sample_scene(ph, T_B_C)
    _, new_w, new_c, new_med = _best(lambda i: cam.capture(ph, T_B_F, seed=i, scene=scene), args.repeat)
    _, full_w, full_c, _ = _best(lambda i: cam.capture(ph, T_B_F, seed=i), max(3, args.repeat // 3))
    _, scene_w, scene_c, _ = _best(lambda i: cam.sample_scene(ph, T_B_C), max(3, args.repeat // 3))
    _, old_w, old_c, old_med = _best(lambda i: old_capture(cam, ph, T_B_F, seed=i), max(2, args.repeat // 5))

    # agreement of the noise-free depth images, in sigma_z
    d_old, _, m_old = old_capture(cam, ph, T_B_F, seed=1, noise=False)
    new = cam.capture(ph, T_B_F, seed=1, noise=False, scene=scene)
    d_new, m_new = new.depth_m, new.missing
    both = np.isfinite(d_old) & np.isfinite(d_new)
    r = np.abs(d_new - d_old)[both] / cam.depth_noise_sigma_m(d_old[both])
    out = {
        "old_ms_wall": old_w,
        "old_ms_cpu": old_c,
        "old_ms_wall_median": old_med,
        "new_ms_wall": new_w,
        "new_ms_cpu": new_c,
        "new_ms_wall_median": new_med,
        "new_with_scene_sampling_ms_wall": full_w,
        "new_with_scene_sampling_ms_cpu": full_c,
        "scene_sampling_ms_wall": scene_w,
        "scene_sampling_ms_cpu": scene_c,
        "first_capture_of_process_ms_wall": first_ms,
        "ratio_old_over_new_wall": old_w / new_w,
        "ratio_old_over_new_with_sampling_wall": old_w / full_w,
        "ratio_old_over_new_cpu": old_c / new_c,
        "ratio_old_over_new_with_sampling_cpu": old_c / full_c,
        "pixels_valid_in_both": int(both.sum()),
        "only_old": int((np.isfinite(d_old) & ~np.isfinite(d_new)).sum()),
        "only_new": int((~np.isfinite(d_old) & np.isfinite(d_new)).sum()),
        "median_abs_diff_sigma": float(np.median(r)),
        "p99_abs_diff_sigma": float(np.percentile(r, 99)),
        "fraction_within_0.1_sigma": float(np.mean(r < 0.1)),
        "missing_old": m_old,
        "missing_new": m_new,
    }
    print("640 x 480 capture of the default phantom from the default pose (best of runs; ms)")
    print(f"  old ray marcher (numpy):          {old_w:8.1f} wall  {old_c:8.1f} CPU")
    print(
        f"  new depth buffer, kept Scene:      {new_w:8.1f} wall  {new_c:8.1f} CPU  (median wall {new_med:.1f})"
        f"   target <= 30 ms: {'met' if new_w <= 30 else 'NOT met'}"
    )
    print(f"  new, making its Scene:             {full_w:8.1f} wall  {full_c:8.1f} CPU  (Scene alone {scene_w:.1f})")
    print(f"  first capture of this process:     {first_ms:8.1f} wall  (its Scene sampled, the C kernels loaded)")
    print(
        f"  ratio old / new: {old_w / new_w:.0f}x wall ({old_c / new_c:.0f}x CPU) with a kept Scene, "
        f"{old_w / full_w:.0f}x wall ({old_c / full_c:.0f}x CPU) making it"
    )
    print(
        f"  noise-free depth, new vs old: {both.sum()} pixels in both, {out['only_old']} only old, "
        f"{out['only_new']} only new; |diff| / sigma_z median {out['median_abs_diff_sigma']:.4f}, "
        f"p99 {out['p99_abs_diff_sigma']:.3f}, within 0.1 sigma {100 * out['fraction_within_0.1_sigma']:.2f} %"
    )
    print(f"  missing old {m_old}\n  missing new {m_new}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
