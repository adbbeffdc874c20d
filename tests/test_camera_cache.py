"""The camera keeps its scenes (issue 22, item 6): a capture without ``scene=`` is bit for bit the
capture with a freshly sampled scene, the scene is sampled once per surface and pose, and a
height field changed in place, another pose or a collected surface do not reuse a stale one."""

from __future__ import annotations

import gc

import numpy as np

from robust_core.params import ToolParams
from robust_core.scene import camera as camera_mod
from robust_core.scene.camera import DepthCamera, cached_scene, default_capture_pose
from robust_core.scene.phantom import HeightField, default_phantom


def _plane(z=0.1):
    return HeightField(0.2, -0.3, 0.005, 0.005, np.full((121, 121), z))


def test_a_cached_capture_is_the_fresh_one_and_samples_once(monkeypatch):
    cam, pose = DepthCamera(), default_capture_pose()
    T_B_C = pose @ ToolParams().T_F_C
    calls = []
    real = DepthCamera.sample_scene
    monkeypatch.setattr(DepthCamera, "sample_scene", lambda self, *a, **k: calls.append(1) or real(self, *a, **k))
    a = cam.capture(default_phantom(), pose, seed=3)
    b = cam.capture(default_phantom(), pose, seed=3)  # another instance, the same skin: the cached scene
    fresh = cam.capture(default_phantom(), pose, seed=3, scene=real(cam, default_phantom(), T_B_C))
    assert len(calls) <= 1
    assert np.array_equal(a.depth_m, fresh.depth_m, equal_nan=True) and np.array_equal(b.points_B, fresh.points_B)


def test_a_changed_grid_another_pose_or_a_collected_surface_is_sampled_again():
    cam = DepthCamera()
    T = default_capture_pose() @ ToolParams().T_F_C
    hf = _plane()
    s1 = cached_scene(cam, hf, T)
    assert cached_scene(cam, hf, T) is s1
    hf.z_m[:] = 0.12  # the same object, another surface
    s2 = cached_scene(cam, hf, T)
    assert s2 is not s1 and np.allclose(s2.grid.z_m, 0.12)
    T2 = T.copy()
    T2[0, 3] += 0.01
    assert cached_scene(cam, hf, T2) is not s2
    n = len(camera_mod._scenes)
    del hf, s1, s2
    gc.collect()
    assert len(camera_mod._scenes) < n  # its entries went with it
    d = cam.capture(_plane(0.1), default_capture_pose(), noise=False)
    assert np.max(np.abs(d.points_B[:, 2] - 0.1)) < 1e-9  # the new plane, not a stale 0.12
