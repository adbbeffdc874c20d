"""PLY point-cloud I/O: round trips (binary, ASCII), viewpoint comment, colours, bad files."""

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from robust_core.errors import UserError
from robust_core.io.pointcloud import PointCloudError, read_ply, write_ply


def _cloud(n=500, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, (n, 3)) + [0.5, 0.0, 0.2]


@pytest.mark.parametrize("binary", [True, False])
def test_round_trip_points_colours_viewpoint(tmp_path, binary):
    pts = _cloud()
    cols = (np.arange(pts.size).reshape(-1, 3) % 256).astype(np.uint8)
    vp = np.array([0.5, -0.01, 0.54])
    f = write_ply(tmp_path / "c.ply", pts, cols, viewpoint=vp, binary=binary)
    head = f.read_bytes()[:200]
    assert (b"binary_little_endian" in head) == binary
    assert (b"format ascii" in head) == (not binary)
    assert b"comment viewpoint 0.5 -0.01 0.54" in head
    pc = read_ply(f)
    # float32 storage: ~60 nm at 1 m
    np.testing.assert_allclose(pc.points, pts, atol=1e-6)
    np.testing.assert_array_equal(pc.colors, cols)
    np.testing.assert_allclose(pc.viewpoint, vp)
    assert pc.n_dropped == 0


def test_file_written_by_plyfile_directly_is_read(tmp_path):
    # An independent writer (plain plyfile, doubles, no viewpoint, extra property).
    arr = np.array(
        [(1.0, 2.0, 3.0, 7), (4.0, 5.0, 6.0, 8)], dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("intensity", "i4")]
    )
    PlyData([PlyElement.describe(arr, "vertex")], text=True).write(str(tmp_path / "p.ply"))
    pc = read_ply(tmp_path / "p.ply")
    np.testing.assert_array_equal(pc.points, [[1, 2, 3], [4, 5, 6]])
    assert pc.colors is None and pc.viewpoint is None


def test_nan_points_dropped_and_counted(tmp_path):
    pts = _cloud(100)
    pts[[3, 50, 99], 1] = np.nan
    pts[7, 2] = np.inf
    pc = read_ply(write_ply(tmp_path / "n.ply", pts))
    assert len(pc) == 96 and pc.n_dropped == 4
    with pytest.raises(PointCloudError, match=r"n\.ply.*only 96 points after dropping 4"):
        read_ply(tmp_path / "n.ply", min_points=200)


def test_all_nan_cloud_is_an_error(tmp_path):
    f = write_ply(tmp_path / "allnan.ply", np.full((5, 3), np.nan))
    with pytest.raises(PointCloudError, match="allnan.ply.*no points"):
        read_ply(f)


def test_empty_file(tmp_path):
    (tmp_path / "empty.ply").write_bytes(b"")
    with pytest.raises(UserError, match="empty.ply.*empty"):
        read_ply(tmp_path / "empty.ply")


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="nope.ply"):
        read_ply(tmp_path / "nope.ply")


def test_malformed_and_truncated(tmp_path):
    (tmp_path / "junk.ply").write_text("hello world\n")
    with pytest.raises(UserError, match="junk.ply.*not a valid PLY"):
        read_ply(tmp_path / "junk.ply")
    good = write_ply(tmp_path / "t.ply", _cloud(1000)).read_bytes()
    (tmp_path / "trunc.ply").write_bytes(good[: len(good) // 2])
    with pytest.raises(UserError, match="trunc.ply"):
        read_ply(tmp_path / "trunc.ply")


def test_missing_xyz(tmp_path):
    arr = np.array([(1.0, 2.0)], dtype=[("x", "f4"), ("y", "f4")])
    PlyData([PlyElement.describe(arr, "vertex")]).write(str(tmp_path / "noz.ply"))
    with pytest.raises(UserError, match="noz.ply.*lacks z"):
        read_ply(tmp_path / "noz.ply")
    arr = np.array([(1.0, 2.0, 3.0)], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    PlyData([PlyElement.describe(arr, "face")]).write(str(tmp_path / "novertex.ply"))
    with pytest.raises(UserError, match="novertex.ply.*no 'vertex'"):
        read_ply(tmp_path / "novertex.ply")


def test_malformed_viewpoint_comment(tmp_path):
    arr = np.array([(1.0, 2.0, 3.0)], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    PlyData([PlyElement.describe(arr, "vertex")], comments=["viewpoint 1 2"]).write(str(tmp_path / "vp.ply"))
    with pytest.raises(UserError, match="vp.ply.*viewpoint"):
        read_ply(tmp_path / "vp.ply")


def test_write_is_atomic_on_bad_input(tmp_path):
    f = write_ply(tmp_path / "keep.ply", _cloud(10))
    before = f.read_bytes()
    with pytest.raises(UserError):
        write_ply(f, np.zeros((4, 2)))
    assert f.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.ply"]
