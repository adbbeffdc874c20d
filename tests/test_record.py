"""ScanRecord: round trip through record.npz, one clear error per bad input, geometric contact."""

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.geometry.frames import make_T
from robust_core.io.record import RecordError, ScanRecord, column_contact_mask, face_sample_x_U
from robust_core.params import ToolParams
from robust_core.scene.phantom import gelatin_phantom
from robust_core.scene.sweeps import record_from_poses

T_F_U = ToolParams().T_F_U


def _flat_probe(x, y, z):
    """Flange pose putting U at (x, y, z) looking straight down (z_U = -z_B)."""
    R = np.diag([1.0, -1.0, -1.0])
    return make_T(R, [x, y, z]) @ np.linalg.inv(T_F_U)


def _gel_record(n=5, z_offset=0.0):
    g = gelatin_phantom()
    T = np.stack([_flat_probe(0.50, -0.05 + 0.002 * k, g.top_z_m + z_offset) for k in range(n)])
    return record_from_poses(T, T_F_U, g)


def test_round_trip(tmp_path):
    rec = _gel_record()
    rec.frame_force_U_N = np.arange(15.0).reshape(5, 3)
    rec.save(tmp_path)
    back = ScanRecord.load(tmp_path)
    assert back.phantom == "gelatin" and back.n_face_samples == 16
    for k in (
        "frame_t_s",
        "frame_T_B_F",
        "T_F_U",
        "frame_contact_first",
        "frame_contact_last",
        "frame_body_offset_z_m",
        "frame_force_U_N",
    ):
        np.testing.assert_array_equal(getattr(back, k), getattr(rec, k))
    np.testing.assert_allclose(np.diff(back.frame_t_s), 0.05)


def test_flat_face_on_flat_gel_touches_everywhere():
    rec = _gel_record()
    assert np.all(rec.frame_contact_first == 0) and np.all(rec.frame_contact_last == 15)


def test_lifted_face_touches_nowhere_and_body_offset_brings_contact_back():
    g = gelatin_phantom()
    T = np.stack([_flat_probe(0.50, -0.05, g.top_z_m + 0.005)] * 3)
    rec = record_from_poses(T, T_F_U, g)
    assert np.all(rec.frame_contact_first == -1)
    rec2 = record_from_poses(T, T_F_U, g, body_offset_z_m=[0.0, 0.004, 0.006])
    assert list(rec2.frame_contact_first) == [-1, -1, 0]


def test_face_half_off_the_block_edge():
    g = gelatin_phantom()
    edge = g.x_range_m[1]
    # face centre exactly at the block's +x edge: x_U = +x_B, so samples with x_U > 0 are off
    rec = record_from_poses(_flat_probe(edge - 1e-6, -0.05, g.top_z_m)[None], T_F_U, g)
    xs = face_sample_x_U(16, 0.038)
    on = np.nonzero(xs <= 0)[0]
    assert rec.frame_contact_first[0] == on[0] and rec.frame_contact_last[0] == on[-1]
    mask = rec.column_contact(256)
    assert mask[0, :128].all() and not mask[0, 128:].any()


def test_column_mask_maps_samples_to_columns():
    m = column_contact_mask([2, -1], [3, -1], 16, 256)
    # brute force: the face column nearest to each image column's x_U (eq. 2)
    x_col = np.arange(256) * 0.038 / 256 - 0.019
    nearest = np.argmin(np.abs(x_col[:, None] - face_sample_x_U(16, 0.038)[None, :]), axis=1)
    np.testing.assert_array_equal(m[0], (nearest >= 2) & (nearest <= 3))
    assert not m[1].any()


def test_samples_match_the_contact_fmu_convention():
    np.testing.assert_allclose(face_sample_x_U(16, 0.038), -0.019 + np.arange(16) * 0.038 / 15)


def test_tilted_face_touches_with_one_edge_row():
    """A face tilted about x_U: only one long edge (y_U = +t/2 or -t/2) reaches the gel, yet
    every column counts as touching, as in the contact FMU."""
    from scipy.spatial.transform import Rotation

    g = gelatin_phantom()
    R = np.diag([1.0, -1.0, -1.0]) @ Rotation.from_rotvec([np.deg2rad(10), 0, 0]).as_matrix()
    T_B_U = make_T(R, [0.50, -0.05, g.top_z_m + 0.0003])
    # the lower edge is 5 mm * sin(10 deg) = 0.87 mm lower than the centre: touches
    rec = record_from_poses((T_B_U @ np.linalg.inv(T_F_U))[None], T_F_U, g)
    assert rec.frame_contact_first[0] == 0 and rec.frame_contact_last[0] == 15
    rec2 = record_from_poses((T_B_U @ np.linalg.inv(T_F_U))[None], T_F_U, g, face_thickness_m=1e-4)
    assert rec2.frame_contact_first[0] == -1


def test_missing_poses_file(tmp_path):
    with pytest.raises(RecordError, match="file not found"):
        ScanRecord.load(tmp_path)
    np.savez(tmp_path / "record.npz", frame_t_s=np.zeros(3))
    with pytest.raises(RecordError, match="missing field.*frame_T_B_F"):
        ScanRecord.load(tmp_path)


def test_garbage_file(tmp_path):
    (tmp_path / "record.npz").write_bytes(b"not a zip")
    with pytest.raises(RecordError, match="not a readable"):
        ScanRecord.load(tmp_path)


def _save_altered(tmp_path, alter) -> None:
    """Save a valid record, then rewrite its npz with ``alter`` applied to the arrays (bypassing
    ScanRecord's own checks, as a foreign or corrupted file would)."""
    _gel_record().save(tmp_path)
    with np.load(tmp_path / "record.npz") as z:
        d = dict(z)
    alter(d)
    np.savez(tmp_path / "record.npz", **d)


def test_wrong_shape_is_named(tmp_path):
    _save_altered(tmp_path, lambda d: d.update(frame_force_U_N=np.zeros((4, 3))))
    with pytest.raises(RecordError, match="frame_force_U_N must have shape"):
        ScanRecord.load(tmp_path)


def test_non_rigid_pose_names_the_frame(tmp_path):
    def stretch(d):
        d["frame_T_B_F"][3, :3, :3] *= 1.1

    _save_altered(tmp_path, stretch)
    with pytest.raises(RecordError, match="frame 3:.*orthonormal"):
        ScanRecord.load(tmp_path)


def test_no_poses():
    with pytest.raises(UserError, match="N >= 1"):
        record_from_poses(np.zeros((0, 4, 4)), T_F_U)


def test_bad_contact_indices():
    rec = _gel_record()
    rec.frame_contact_last = rec.frame_contact_last + 5
    with pytest.raises(RecordError, match="contact indices"):
        rec.validate()
