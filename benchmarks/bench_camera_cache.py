"""Benchmark: DepthCamera().capture(surface, pose, seed=k) without ``scene=``, before and after the
camera kept its scenes (issue 22, item 6), for the default phantom and a user mesh, in one process.

"old" is what a capture without ``scene=`` did before: it sampled the scene on every call
(``scene=cam.sample_scene(surface, T_B_C)``, the same function). "new" is today's call without
``scene=``: the first call samples and keeps it (camera.cached_scene), the later ones reuse it.
Each capture draws its own seed, as a sweep's points do. Prints the median and best wall of
``--repeat`` captures after the first, and the first call's wall; and, as the floor the cache
can reach, the median of captures given a kept scene (``scene=``, what a caller that kept its
own got before). Target: new median <= 30 ms. The captures of each surface are interleaved
(old, kept, new in turn), so a change in the machine's load hits all three alike.

The mesh is examples/my_torso's torso (make_torso.py, written into a temporary folder) placed
as in examples/my_torso/my_torso.toml, seen from above its scan region
(cosim.scenarios.scenario_cloud's pose).

    python benchmarks/bench_camera_cache.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robust_core.params import ToolParams  # noqa: E402
from robust_core.scene.camera import DepthCamera, default_capture_pose  # noqa: E402
from robust_core.scene.phantom import default_phantom  # noqa: E402


def _walls(fn, n: int) -> list[float]:
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        fn(k)
        out.append(time.perf_counter() - t0)
    return out


def _mesh_case(tmp: Path):
    sys.path.insert(0, str(ROOT / "examples" / "my_torso"))
    from make_torso import write_torso

    import cosim.scenarios as cs

    write_torso(tmp / "torso.stl")
    text = (ROOT / "examples" / "my_torso" / "my_torso.toml").read_text()
    # the surface and region only: the camera needs neither the breathing nor the anatomy
    text = text.split("[body_motion]")[0] + "[probe]" + text.split("[probe]")[1].split("[anatomy]")[0]
    (tmp / "s.toml").write_text(text)
    sc = cs.resolve_scenario(tmp / "s.toml")
    w = cs.scenario_world(sc)
    return w.surface, w.capture_T_B_F


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=15, help="captures after the first (default 15)")
    args = ap.parse_args()
    cam = DepthCamera()
    T_F_C = ToolParams().T_F_C
    with tempfile.TemporaryDirectory() as tmp:
        cases = {
            "default phantom": (default_phantom(), default_capture_pose()),
            "user mesh (my_torso)": _mesh_case(Path(tmp)),
        }
        cam.capture(
            *cases["default phantom"],
            seed=0,
            scene=cam.sample_scene(cases["default phantom"][0], default_capture_pose() @ T_F_C),
        )  # C kernels
        print(
            f"{'surface':<22} {'old median':>11} {'old best':>9} {'new first':>10} {'new median':>11} "
            f"{'new best':>9} {'kept median':>12} {'old/new':>8}"
        )
        for name, (surface, pose) in cases.items():
            T_B_C = np.asarray(pose) @ T_F_C
            t0 = time.perf_counter()
            cam.capture(surface, pose, seed=1000)
            first = time.perf_counter() - t0
            kept_scene = cam.sample_scene(surface, T_B_C)
            old, kept, new = [], [], []
            for k in range(args.repeat):
                old += _walls(
                    lambda i, s=surface, p=pose, T=T_B_C, k=k: cam.capture(s, p, seed=k, scene=cam.sample_scene(s, T)),
                    1,
                )
                kept += _walls(lambda i, s=surface, p=pose, sc=kept_scene, k=k: cam.capture(s, p, seed=k, scene=sc), 1)
                new += _walls(lambda i, s=surface, p=pose, k=k: cam.capture(s, p, seed=k), 1)
            om, nm, km = statistics.median(old), statistics.median(new), statistics.median(kept)
            print(
                f"{name:<22} {om * 1e3:9.1f}ms {min(old) * 1e3:7.1f}ms {first * 1e3:8.1f}ms {nm * 1e3:9.1f}ms "
                f"{min(new) * 1e3:7.1f}ms {km * 1e3:10.1f}ms {om / nm:8.2f}"
            )
    print("target: new median <= 30 ms")


if __name__ == "__main__":
    main()
