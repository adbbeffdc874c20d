"""Reconstruction: intensity check, eq. (2), volume against known anatomy, NRRD header, PLY."""

import numpy as np
import pytest

from robust_core.geometry.frames import pixel_to_base
from robust_core.imaging.reconstruction import (
    R_RAS_B,
    ReconstructionError,
    frame_pixels_B,
    multimodal_cloud,
    read_volume_nrrd,
    reconstruct_volume,
    surface_cloud,
    us_point_cloud,
    write_multimodal,
    write_us_cloud,
    write_volume_nrrd,
    zero_columns,
)
from robust_core.imaging.ultrasound import label_record
from robust_core.io.pointcloud import read_ply
from robust_core.params import ImageParams, ToolParams
from robust_core.scene.phantom import LABELS, default_phantom
from robust_core.scene.sweeps import record_from_poses, sweep_record

T_F_U = ToolParams().T_F_U
IM = ImageParams()


@pytest.fixture(scope="module")
def coded():
    """Images whose grey value encodes the true label (20 label + 15): a synthetic acquisition
    whose anatomy is known, so the volume can be checked voxel by voxel against the phantom."""
    ph = default_phantom()
    rec = sweep_record(ph, 0.533, 0.11, 0.13, 60, T_F_U, press_m=0.002)
    labs = label_record(rec, ph, push_tissue=False)  # anatomy exactly where the phantom has it
    contact = rec.column_contact(256)
    imgs = (20 * labs + 15).astype(np.uint8)
    imgs[~np.broadcast_to(contact[:, None, :], imgs.shape)] = 0
    return ph, rec, imgs, contact


def test_intensity_check_finds_the_zero_columns(coded):
    _, rec, imgs, contact = coded
    np.testing.assert_array_equal(zero_columns(imgs), ~contact)
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=5e-4, fill=False)
    assert vol.n_pixels == contact.sum() * IM.n_rows
    assert vol.count.sum() == vol.n_pixels


def test_eq2_vectorised_equals_frames_pixel_to_base(coded):
    _, rec, _, contact = coded
    k = 30
    P = frame_pixels_B(rec.frame_T_B_U[k], IM, contact[k])
    c = np.nonzero(contact[k])[0]
    cc, rr = np.meshgrid(c, np.arange(IM.n_rows))
    ref = pixel_to_base(rec.frame_T_B_F[k], T_F_U, cc, rr, IM.pixel_width_m, IM.pixel_height_m, IM.width_m)
    np.testing.assert_allclose(P, ref, atol=1e-12)


def test_volume_matches_anatomy_voxel_by_voxel(coded):
    ph, rec, imgs, _ = coded
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=3e-4, fill=False)
    ijk = np.argwhere(vol.count > 0)
    truth = ph.labels(vol.centres_B(ijk))
    got = vol.data[tuple(ijk.T)]
    pure = (got.astype(int) - 15) % 20 == 0  # voxels not mixed by compounding across a border
    agree = got == 20 * truth + 15
    assert agree.mean() > 0.9
    assert agree[pure].mean() > 0.93
    lumen = truth == LABELS["jugular_lumen"]
    assert lumen.sum() > 1000
    assert (got[lumen] == 20 * LABELS["jugular_lumen"] + 15).mean() > 0.95


def test_hole_filling_fills_between_frames_only_near_data(coded):
    _, rec, imgs, _ = coded
    sparse = reconstruct_volume(imgs[::6], rec.frame_T_B_F[::6], T_F_U, spacing_m=3e-4, fill=False)
    filled = reconstruct_volume(imgs[::6], rec.frame_T_B_F[::6], T_F_U, spacing_m=3e-4, fill=True)
    assert filled.filled.sum() > 1.5 * (sparse.count > 0).sum()
    assert np.all(filled.filled[sparse.count > 0])
    assert not filled.filled.all()


def test_nrrd_header_in_mm_read_back(coded, tmp_path):
    import nrrd

    _, rec, imgs, _ = coded
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=5e-4)
    path = write_volume_nrrd(tmp_path / "volume.nrrd", vol)
    data, hdr = nrrd.read(str(path), index_order="F")
    np.testing.assert_array_equal(data, vol.data)
    assert hdr["space"] == "right-anterior-superior"
    dirs = np.asarray(hdr["space directions"], dtype=float)
    np.testing.assert_allclose(np.abs(dirs).sum(axis=1), 0.5)  # 0.5 mm voxels
    np.testing.assert_allclose(dirs, (R_RAS_B * 0.5).T)
    # a voxel's world position from the header equals its B position in mm, rotated to RAS
    ijk = np.array([10, 20, 30])
    world = np.asarray(hdr["space origin"], dtype=float) + dirs.T @ ijk
    np.testing.assert_allclose(world, R_RAS_B @ vol.centres_B(ijk) * 1e3, atol=1e-9)
    assert np.linalg.det(R_RAS_B) == pytest.approx(1.0)
    data2, _ = read_volume_nrrd(path)
    assert data2.shape == vol.data.shape


def test_point_cloud_and_multimodal_ply(coded, tmp_path):
    ph, rec, imgs, contact = coded
    pts, val = us_point_cloud(imgs, rec.frame_T_B_F, T_F_U, IM, stride=4)
    assert len(pts) == len(val) == sum(len(range(0, 460, 4)) * (contact[k][::4]).sum() for k in range(rec.n_frames))
    write_us_cloud(tmp_path / "us.ply", pts, val)
    back = read_ply(tmp_path / "us.ply")
    np.testing.assert_allclose(back.points, pts, atol=1e-6)  # float32 metres
    np.testing.assert_array_equal(back.colors[:, 0], val)
    sp, sc = surface_cloud(ph, (0.50, 0.56), (0.10, 0.14))
    write_multimodal(tmp_path / "mm.ply", sp, sc, pts, val)
    mm = read_ply(tmp_path / "mm.ply")
    assert len(mm) == len(sp) + len(pts)
    # the US points lie under the skin of the surface cloud: same frame B
    h = ph.height(pts[:, 0], pts[:, 1])
    assert np.mean(pts[:, 2] <= h + 1e-3) > 0.99
    p2, c2 = multimodal_cloud(sp, None, pts, val)
    assert c2.shape == p2.shape


def test_bad_inputs(coded):
    _, rec, imgs, _ = coded
    with pytest.raises(ReconstructionError, match="expected shape"):
        reconstruct_volume(imgs[:, :100], rec.frame_T_B_F, T_F_U)
    with pytest.raises(ReconstructionError, match="uint8"):
        reconstruct_volume(imgs.astype(float), rec.frame_T_B_F, T_F_U)
    bad = rec.frame_T_B_F.copy()
    bad[5, :3, :3] *= 2
    with pytest.raises(ReconstructionError, match="orthonormal"):
        reconstruct_volume(imgs, bad, T_F_U)
    with pytest.raises(ReconstructionError, match="GiB.*larger voxel spacing"):
        reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=1e-5)
    with pytest.raises(ReconstructionError, match="no contact"):
        reconstruct_volume(np.zeros_like(imgs), rec.frame_T_B_F, T_F_U)


@pytest.mark.slow
def test_cli_reconstruct_demo(tmp_path):
    import json

    import nrrd

    from robust_cli.main import main

    assert main(["reconstruct", "--run", str(tmp_path), "--demo", "--demo-frames", "24", "--spacing-mm", "0.5"]) == 0
    for f in ("record.npz", "volume.nrrd", "us_cloud.ply", "multimodal.ply", "segmentation.json"):
        assert (tmp_path / f).is_file(), f
    js = json.loads((tmp_path / "segmentation.json").read_text())
    assert js["n_frames"] == 24 and js["n_points"] > 0 and js["zero_columns_dropped"] > 0
    assert 0.5 < js["iou_jugular"] <= 1.0
    hdr = nrrd.read_header(str(tmp_path / "volume.nrrd"))
    assert hdr["space"] == "right-anterior-superior"
    assert list((tmp_path / "images").glob("*.png"))


def test_cli_reconstruct_errors(tmp_path, capsys):
    from robust_cli.main import main

    assert main(["reconstruct", "--run", str(tmp_path)]) == 1
    assert "no record.npz there" in capsys.readouterr().err  # the CLI's early folder check
    assert main(["reconstruct", "--run", str(tmp_path), "--demo", "--demo-frames", "4", "--setting", "nope"]) == 1
    assert "setting 'nope'" in capsys.readouterr().err


def test_reconstruct_run_on_the_gelatin_block(tmp_path):
    """A record of the gelatin phantom has no jugular: IoU is None, the rest is written."""
    import json

    from robust_core.geometry.frames import make_T
    from robust_core.scene.phantom import gelatin_phantom
    from stages.reconstruct import reconstruct_run

    g = gelatin_phantom()
    R = np.diag([1.0, -1.0, -1.0])
    P = np.stack([make_T(R, [0.50, -0.06 + 0.001 * k, g.top_z_m - 5e-4]) @ np.linalg.inv(T_F_U) for k in range(8)])
    record_from_poses(P, T_F_U, g).save(tmp_path)
    s = reconstruct_run(tmp_path, spacing_m=5e-4)
    assert s["iou_jugular"] is None and s["phantom"] == "gelatin" and s["zero_columns_dropped"] == 0
    assert json.loads((tmp_path / "segmentation.json").read_text())["n_frames"] == 8
    assert (tmp_path / "volume.nrrd").is_file() and s["surface_cloud_source"] == "height field"


def test_nrrd_world_is_the_patients_ras(coded, tmp_path):
    """Independent of R_RAS_B: the body lies supine with its head towards +y_B and its anterior
    side up (+z_B), so in the header's world space the neck is superior to the chest, a point
    raised above the skin is anterior, and +x_B is the patient's left (R decreases)."""
    import nrrd

    from robust_core.scene.phantom import MIDLINE_X_M, SCAN_REGIONS

    _, rec, imgs, _ = coded
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=5e-4, fill=False)
    _, hdr = nrrd.read(str(write_volume_nrrd(tmp_path / "v.nrrd", vol)), index_order="F")
    dirs = np.asarray(hdr["space directions"], dtype=float)
    origin = np.asarray(hdr["space origin"], dtype=float)
    world = lambda p_B: origin + dirs.T @ ((np.asarray(p_B) - vol.origin_B_m) / vol.spacing_m)
    neck = np.mean(SCAN_REGIONS["neck"].limits_B_m, axis=0)
    chest = np.mean(SCAN_REGIONS["chest"].limits_B_m, axis=0)
    R, A, S = 0, 1, 2
    assert world(neck)[S] - world(chest)[S] == pytest.approx((neck[1] - chest[1]) * 1e3)
    assert world(neck + [0, 0, 0.01])[A] - world(neck)[A] == pytest.approx(10.0)
    left = np.array([MIDLINE_X_M + 0.03, neck[1], neck[2]])
    mid = np.array([MIDLINE_X_M, neck[1], neck[2]])
    assert world(left)[R] - world(mid)[R] == pytest.approx(-30.0)
    # mm in the header: 1 voxel step is the spacing in mm
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), vol.spacing_m * 1e3)


def _reference_insertion(images, T_B_U, lo, shape, spacing_m):
    """Nearest-neighbour insertion by numpy scatter-add (np.add.at), the pre-issue-14 code path:
    independent of the compiled loop that replaced it."""
    nx, ny, nz = shape
    total = np.zeros(nx * ny * nz, np.float32)
    count = np.zeros(nx * ny * nz, np.float32)
    rows = np.arange(IM.n_rows) * IM.pixel_height_m
    colx = np.arange(IM.n_columns) * IM.pixel_width_m - IM.width_m / 2
    for k in range(len(images)):
        c = images[k].any(axis=0)
        if not c.any():
            continue
        R, p = T_B_U[k, :3, :3], T_B_U[k, :3, 3]
        row_t = ((p - lo)[:, None] + R[:, 2:3] * rows[None, :]) / spacing_m
        col_t = (R[:, 0:1] * colx[None, :]) / spacing_m
        col_t = col_t[:, c]
        lin = (
            (
                np.rint(row_t[0][:, None] + col_t[0][None, :]) * float(ny * nz)
                + np.rint(row_t[1][:, None] + col_t[1][None, :]) * float(nz)
                + np.rint(row_t[2][:, None] + col_t[2][None, :])
            )
            .ravel()
            .astype(np.intp)
        )
        np.add.at(total, lin, images[k][:, c].ravel().astype(np.float32))
        np.add.at(count, lin, 1.0)
    return total.reshape(shape), count.reshape(shape)


@pytest.mark.slow
def test_compiled_insertion_equals_numpy_scatter_add(coded):
    """Issue 14: the faster insertion gives the same volume bit for bit."""
    _, rec, imgs, _ = coded
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=3e-4, fill=False)
    total, count = _reference_insertion(imgs, rec.frame_T_B_U, vol.origin_B_m, vol.data.shape, 3e-4)
    np.testing.assert_array_equal(vol.count, count)
    ref = np.zeros_like(total)
    np.divide(total, count, out=ref, where=count > 0)
    np.testing.assert_array_equal(vol.data, np.clip(np.rint(ref), 0, 255).astype(np.uint8))


@pytest.mark.slow
def test_mask_and_label_volumes_read_by_simpleitk_with_the_volume_geometry(coded, tmp_path):
    """volume_mask.nrrd / volume_labels.nrrd: SimpleITK (ITK's NRRD reader, independent of
    pynrrd) reads them with the volume's size, spacing, origin and direction; the mask is 1
    exactly where the volume has data, and the label volume holds the phantom's labels there."""
    import SimpleITK as sitk

    from robust_core.imaging.reconstruction import label_volume, write_mask_nrrd

    ph, rec, imgs, _ = coded
    labs = label_record(rec, ph, push_tissue=False)
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, T_F_U, spacing_m=5e-4)
    v = sitk.ReadImage(str(write_volume_nrrd(tmp_path / "volume.nrrd", vol)))
    m = sitk.ReadImage(str(write_mask_nrrd(tmp_path / "volume_mask.nrrd", vol, vol.filled)))
    lv = label_volume(labs, vol, rec.frame_T_B_F, T_F_U, imgs)
    L = sitk.ReadImage(str(write_mask_nrrd(tmp_path / "volume_labels.nrrd", vol, lv)))
    for img in (m, L):
        assert img.GetSize() == v.GetSize() == vol.data.shape
        np.testing.assert_allclose(img.GetSpacing(), v.GetSpacing())
        np.testing.assert_allclose(img.GetOrigin(), v.GetOrigin())
        np.testing.assert_allclose(img.GetDirection(), v.GetDirection())
    # ITK works in LPS: its origin is the RAS origin with x and y negated
    ras = R_RAS_B @ vol.origin_B_m * 1e3
    np.testing.assert_allclose(v.GetOrigin(), [-ras[0], -ras[1], ras[2]], atol=1e-6)
    mask = sitk.GetArrayFromImage(m).transpose(2, 1, 0)  # ITK arrays are (k, j, i)
    np.testing.assert_array_equal(mask.astype(bool), vol.filled)
    lab = sitk.GetArrayFromImage(L).transpose(2, 1, 0)
    # anechoic lumen voxels are covered (mask 1) though dark, and labelled as lumen
    lumen = lab == LABELS["jugular_lumen"]
    assert lumen.sum() > 500 and np.all(mask[lumen] == 1)
    ijk = np.argwhere(lumen)[::50]
    assert np.mean(ph.labels(vol.centres_B(ijk)) == LABELS["jugular_lumen"]) > 0.9
