"""Smoke tests of the foundation's commands through the real ``robust`` entry point."""

import json
import subprocess
import sys

import numpy as np
import pytest

from robust_cli.main import main
from robust_core.io.pointcloud import read_ply
from robust_core.scene.camera import DEFAULT_CAMERA_B_M
from robust_core.scene.phantom import SCAN_REGIONS, default_phantom, gelatin_phantom, read_surface_file
from robust_core.scene.planning import CSV_HEADER, plan_path, read_path_csv


@pytest.fixture(scope="module")
def phantom_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("phantom")
    assert main(["phantom", "--out", str(out)]) == 0
    return out


def _limits_arg(L_m):
    return ";".join(",".join(f"{v * 1e3:.6f}" for v in p) for p in L_m)


def test_help_lists_the_commands():
    res = subprocess.run([sys.executable, "-m", "robust_cli", "--help"], capture_output=True, text=True)
    for name in ("phantom", "plan", "calibrate", "run"):
        assert name in res.stdout


def test_phantom_writes_cloud_and_surface_files(phantom_dir):
    pc = read_ply(phantom_dir / "surface_cloud.ply")
    assert len(pc) > 280_000 and pc.colors is not None
    np.testing.assert_allclose(pc.viewpoint, DEFAULT_CAMERA_B_M, atol=1e-6)
    ph = default_phantom()
    # the cloud is the skin (and bed) in B, metres: within a few noise sigmas of h(x, y)
    err = pc.points[:, 2] - ph.height(pc.points[:, 0], pc.points[:, 1])
    assert np.percentile(np.abs(err), 99) < 3e-3
    for name, body in (("surface.hfield", ph), ("gelatin.hfield", gelatin_phantom())):
        hf = read_surface_file(phantom_dir / name)
        ny, nx = hf.z_m.shape
        X, Y = np.meshgrid(hf.x0_m + hf.dx_m * np.arange(nx), hf.y0_m + hf.dy_m * np.arange(ny))
        d = np.abs(hf.z_m - body.height(X, Y))
        # exact at the nodes, except where the last bit of x decides whether a node on the
        # body's vertical flank (r = 1) is in or out
        assert np.mean(d < 1e-9) > 0.998 and d.max() < 2e-3
        assert hf.dx_m == pytest.approx(0.001)


def test_plan_over_the_phantom_cloud_in_mm(phantom_dir, tmp_path):
    L = np.array(SCAN_REGIONS["chest"].limits_B_m)
    out = tmp_path / "chest.csv"
    assert (
        main(
            [
                "plan",
                "--cloud",
                str(phantom_dir / "surface_cloud.ply"),
                "--limits",
                _limits_arg(L),
                "--g",
                "30",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert out.read_text().splitlines()[0] == CSV_HEADER
    got = read_path_csv(out)
    pc = read_ply(phantom_dir / "surface_cloud.ply")
    ref = plan_path(pc.points, L, 0.030, viewpoint=pc.viewpoint)
    np.testing.assert_allclose(got.positions, ref.positions, atol=1e-8)
    np.testing.assert_allclose(got.quat, ref.quat, atol=1e-8)
    assert np.all(got.T[:, 2, 2] < 0)  # into the body: the PLY's viewpoint is above
    # --viewpoint overrides the PLY's: from below, z_U turns upwards
    out2 = tmp_path / "below.csv"
    assert (
        main(
            [
                "plan",
                "--cloud",
                str(phantom_dir / "surface_cloud.ply"),
                "--region",
                "chest",
                "--g",
                "30",
                "--viewpoint",
                "500,0,-1000",
                "--out",
                str(out2),
            ]
        )
        == 0
    )
    assert np.all(read_path_csv(out2).T[:, 2, 2] > 0)


def test_plan_defaults_to_the_neck_of_the_default_phantom(tmp_path, capsys):
    out = tmp_path / "neck.csv"
    assert main(["plan", "--out", str(out)]) == 0
    assert "default phantom" in capsys.readouterr().out
    path = read_path_csv(out)
    L = np.array(SCAN_REGIONS["neck"].limits_B_m)
    lo, hi = L.min(axis=0) - 0.002, L.max(axis=0) + 0.002
    assert np.all((path.positions[:, :2] >= lo[:2]) & (path.positions[:, :2] <= hi[:2]))
    assert path.row.max() >= 1


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--limits", "1,2,3;4,5,6;7,8,9"], "--limits: expected 4 points"),
        (["--limits", "1,2,3;4,5,6;7,8,9;1,2,x"], "--limits: point 4"),
        (["--region", "elbow"], "--region: unknown region 'elbow'"),
        (["--g", "0"], "--g: must be > 0"),
        (["--g", "-5"], "--g: must be > 0"),
        (["--viewpoint", "1,2"], "--viewpoint"),
        (["--cloud", "/nonexistent/c.ply"], "/nonexistent/c.ply"),
    ],
)
def test_plan_bad_input_is_one_line(tmp_path, capsys, argv, match):
    rc = main(["plan", "--out", str(tmp_path / "x.csv"), *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("robust plan: error:") and match in err and "\n" not in err
    assert not (tmp_path / "x.csv").exists()


def test_plan_limit_far_from_cloud_and_malformed_cloud(phantom_dir, tmp_path, capsys):
    L = np.array(SCAN_REGIONS["neck"].limits_B_m)
    L[1, 2] += 0.1  # 100 mm above the skin
    rc = main(
        [
            "plan",
            "--cloud",
            str(phantom_dir / "surface_cloud.ply"),
            "--limits",
            _limits_arg(L),
            "--out",
            str(tmp_path / "x.csv"),
        ]
    )
    assert rc == 1 and "limit 2" in capsys.readouterr().err
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nend_header\n")
    rc = main(["plan", "--cloud", str(bad), "--region", "neck", "--out", str(tmp_path / "x.csv")])
    assert rc == 1 and "bad.ply" in capsys.readouterr().err


def test_calibrate_prints_and_writes_json(tmp_path, capsys):
    f = tmp_path / "cal.json"
    assert main(["calibrate", "--out", str(f)]) == 0
    out = capsys.readouterr().out
    assert "tsai" in out and "pivot" in out
    res = json.loads(f.read_text())
    assert len(res["hand_eye"]) == 5
    assert all(r["trans_error_mm"] < 2.0 and r["rot_error_deg"] < 0.3 for r in res["hand_eye"])
    assert res["pivot"]["error_mm"] < 0.3
    assert main(["calibrate", "--poses", "2"]) == 1
