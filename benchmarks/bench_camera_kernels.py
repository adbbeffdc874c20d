"""Benchmark: the camera's C ray-caster kernels (robust_core/scene/camera_kernels.c) against the
numba kernels they were ported from, in one process, on the default capture (640 x 480, the
default phantom, noise on, a kept Scene so only the kernels and the frame's draws are timed).

Issue 26 kept one camera kernel, the faster: this script measured the choice (numba's JIT
compile is reported apart, it is paid once per process or cache). It needs the numba kernels,
which left the tree with that choice: run it at a commit that still has
robust_core/scene/camera_numba.py (the `structure` branch's base) or pass --c-only.

    python benchmarks/bench_camera_kernels.py [--repeat N] [--c-only]
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robust_core.scene import camera, camera_kernels  # noqa: E402
from robust_core.scene.camera import DepthCamera, default_capture_pose  # noqa: E402
from robust_core.scene.phantom import default_phantom  # noqa: E402


def _time(kernels, repeat: int, cam, surface, T_B_F, scene) -> tuple[float, float]:
    """(first call, best of ``repeat``) wall seconds of one capture through ``kernels``."""
    saved = camera._kernels
    camera._kernels = kernels
    try:
        t = time.perf_counter()
        cam.capture(surface, T_B_F, seed=1, scene=scene)
        first = time.perf_counter() - t
        best = float("inf")
        for _ in range(repeat):
            t = time.perf_counter()
            cam.capture(surface, T_B_F, seed=1, scene=scene)
            best = min(best, time.perf_counter() - t)
    finally:
        camera._kernels = saved
    return first, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--c-only", action="store_true")
    a = ap.parse_args(argv)
    cam, surface, T_B_F = DepthCamera(), default_phantom(), default_capture_pose()
    scene = cam.sample_scene(surface, T_B_F @ camera.ToolParams().T_F_C)
    rows = [("C (camera_kernels.c)", camera_kernels.kernels)]
    if not a.c_only:
        numba_kernels = importlib.import_module("robust_core.scene.camera_numba").kernels
        rows.append(("numba (camera_numba.py)", numba_kernels))
    print(f"one 640 x 480 capture with a kept Scene, best of {a.repeat}:")
    for name, k in rows:
        first, best = _time(k, a.repeat, cam, surface, T_B_F, scene)
        print(f"  {name:26s} {best * 1e3:7.1f} ms   (first call {first * 1e3:8.1f} ms: compile or load)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
