"""A user's anatomy as a label volume (issue 22, item 5): the labels the imaging reads are the
volume's tissues at the voxels written here (independent truth: the layers this test writes),
placed by the scenario; one error each for a label without tissue and an unknown tissue; and a
scan over a plane with the volume under it runs through `robust reconstruct` with those tissues
in its label volume and no jugular."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.run import run_scenario
from cosim.scenarios import resolve_scenario, scenario_phantom
from robust_core.errors import UserError
from robust_core.scene.label_volume import load_label_volume
from robust_core.scene.phantom import LABELS

TOP_Z_M = 0.10
LAYERS_MM = ((5.0, 1, "fat"), (15.0, 2, "muscle"), (25.0, 3, "bone"))
"""(depth of the layer's bottom below the skin, label value, tissue)."""


def write_layers(path, voxel_mm=1.0):
    """Layers under a level skin at TOP_Z_M over x 0.40..0.60, y -0.10..0.00 (B, mm voxels)."""
    import nrrd

    nx, ny, nz = 200, 100, 40  # 1 mm voxels; z from TOP_Z_M - 40 mm up to the skin
    z_mm = (TOP_Z_M * 1e3 - 40.0) + np.arange(nz) * voxel_mm
    depth = TOP_Z_M * 1e3 - z_mm
    col = np.zeros(nz, dtype=np.uint8)
    lo = 0.0
    for bottom, value, _ in LAYERS_MM:
        col[(depth >= lo) & (depth < bottom)] = value
        lo = bottom
    data = np.broadcast_to(col, (nx, ny, nz)).copy()
    header = {
        "space dimension": 3,
        "space directions": np.eye(3) * voxel_mm,
        "space origin": np.array([400.0, -100.0, z_mm[0]]),
        "space units": ["mm", "mm", "mm"],
    }
    nrrd.write(str(path), data, header)
    return path


def test_labels_are_the_volumes_tissues_where_written(tmp_path):
    vol = load_label_volume(write_layers(tmp_path / "l.nrrd"), {1: "fat", 2: "muscle", 3: "bone"})
    p = np.array(
        [
            [0.5, -0.05, TOP_Z_M - 0.002],
            [0.5, -0.05, TOP_Z_M - 0.010],
            [0.45, -0.02, TOP_Z_M - 0.020],
            [0.5, -0.05, TOP_Z_M - 0.035],
            [0.7, -0.05, TOP_Z_M - 0.010],
        ]
    )
    codes, inside = vol.codes_at(p)
    assert inside.tolist() == [True, True, True, True, False]
    assert codes[:4].tolist() == [LABELS["fat"], LABELS["muscle"], LABELS["bone"], LABELS["tissue"]]
    # placed: moved 10 mm up in B, the same point is 10 mm shallower in the volume
    up = load_label_volume(tmp_path / "l.nrrd", {1: "fat", 2: "muscle", 3: "bone"}, origin_B_m=(0.0, 0.0, 0.010))
    assert up.codes_at(p[1:2] + [0.0, 0.0, 0.010])[0].tolist() == [LABELS["muscle"]]
    with pytest.raises(UserError, match=r"label\(s\) 3 have no tissue"):
        load_label_volume(tmp_path / "l.nrrd", {1: "fat", 2: "muscle"})
    with pytest.raises(UserError, match="unknown tissue"):
        load_label_volume(tmp_path / "l.nrrd", {1: "fat", 2: "muscle", 3: "cartilage"})


SCENARIO = """name = "layered-plane"
[surface]
plane_z_m = 0.10
[region]
corners_B_m = [[0.48, -0.07], [0.48, -0.03], [0.52, -0.03], [0.52, -0.07]]
[overrides]
"motion.delta_z_m" = 0.040
"planning.g_m" = 0.030
[anatomy]
labels_nrrd = "l.nrrd"
[anatomy.tissues]
"1" = "fat"
"2" = "muscle"
"3" = "bone"
"""


@pytest.mark.slow
def test_a_scan_over_a_label_volume_is_imaged_with_its_tissues(fmus, tmp_path):
    import nrrd

    from stages.reconstruct import reconstruct_run

    write_layers(tmp_path / "l.nrrd")
    (tmp_path / "s.toml").write_text(SCENARIO)
    sc = resolve_scenario(tmp_path / "s.toml")
    assert sc.anatomy and scenario_phantom(sc).labels(np.array([0.5, -0.05, TOP_Z_M + 0.001])) == LABELS["air"]
    m = run_scenario(sc, tmp_path / "run", fmus=fmus)
    assert m["path_completed"] and m["contact_fraction"] == 1.0
    summary = reconstruct_run(tmp_path / "run", "setting1", ply=False)
    assert summary["iou_jugular"] is None  # no jugular in this anatomy
    labs, _ = nrrd.read(str(tmp_path / "run" / "volume_labels.nrrd"))
    present = set(np.unique(labs).tolist())
    assert {LABELS["fat"], LABELS["muscle"], LABELS["bone"]} <= present, present
    assert not present & {LABELS["jugular_lumen"], LABELS["carotid_lumen"], LABELS["skin"]}
    assert json.loads((tmp_path / "run" / "segmentation.json").read_text())["surface_cloud_source"] in (
        "camera",
        "none",
    )
