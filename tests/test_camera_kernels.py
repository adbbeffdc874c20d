"""The camera's C ray caster (robust_core/scene/camera_kernels.c) gives the same frames, bit for
bit, as the numba kernels it replaced (robust_core/scene/camera_numba.py, the code as it was):
depth image, points in C and B, pixels, colours and missing-pixel counts, straight down over
the default phantom, tilted 20 deg, over the gelatin block (flat top, out-of-range floor), with
and without noise."""

import numpy as np
import pytest

from robust_core.geometry.frames import inv_T, make_T
from robust_core.params import ToolParams
from robust_core.scene import camera, camera_kernels, camera_numba
from robust_core.scene.phantom import GelatinPhantom, default_phantom

TOOL = ToolParams()
_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_TILT = make_T(np.array([[1, 0, 0], [0, np.cos(0.35), -np.sin(0.35)], [0, np.sin(0.35), np.cos(0.35)]]))


def _capture(kernels, surface, T_B_F, seed, noise, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(camera, "_kernels", kernels)
        return camera.DepthCamera().capture(surface, T_B_F, seed=seed, noise=noise)


CASES = {
    "down": (default_phantom, lambda: camera.default_capture_pose()),
    "tilted": (default_phantom, lambda: make_T(_DOWN, (0.45, 0.05, 0.5)) @ inv_T(TOOL.T_F_C) @ _TILT),
    "gelatin": (GelatinPhantom, lambda: make_T(_DOWN, (*GelatinPhantom().centre_xy_m, GelatinPhantom().top_z_m + 0.3))
                @ inv_T(TOOL.T_F_C)),
}


@pytest.mark.parametrize("noise", [True, False], ids=["noise", "noise-free"])
@pytest.mark.parametrize("case", list(CASES))
def test_c_kernels_give_the_numba_kernels_frame_bit_for_bit(case, noise, monkeypatch):
    if camera_kernels.kernels() is None:
        pytest.skip("no C compiler: the camera runs its numba kernels")
    make_surface, pose = CASES[case]
    surface, T_B_F = make_surface(), pose()
    new = _capture(camera_kernels.kernels, surface, T_B_F, 5, noise, monkeypatch)
    old = _capture(camera_numba.kernels, surface, T_B_F, 5, noise, monkeypatch)
    assert len(new.points_B) > 100_000  # a real frame is compared, not an empty one
    assert new.missing == old.missing
    for name in ("depth_m", "points_C", "points_B", "pixels", "colors"):
        a, b = getattr(new, name), getattr(old, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
