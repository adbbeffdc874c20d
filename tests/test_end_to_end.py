"""The README's main job, ``robust run``, once on the default phantom: every stage's files, the
HTML report's images, and the PDF's text carrying the table's key numbers."""

from __future__ import annotations

import base64
import json
import re
import struct
from html.parser import HTMLParser

import pytest

from robust_cli.main import main
from robust_core.io.pointcloud import read_ply
from robust_core.paper_values import PAPER
from robust_core.scene.planning import read_path_csv

# every test here is slow: 36 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, fmus):
    out = tmp_path_factory.mktemp("e2e") / "run"
    assert main(["run", "--out", str(out)]) == 0
    return out


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.srcs.append(dict(attrs).get("src", ""))


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE, "not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _fmt(v: float) -> str:
    return f"{float(v):.3g}"


def test_every_stage_left_its_files(run_dir):
    for name in (
        "metrics.json",
        "params.json",
        "record.npz",
        "path.csv",
        "path.png",
        "surface_cloud.ply",
        "system.ssp",
        "volume.nrrd",
        "us_cloud.ply",
        "multimodal.ply",
        "segmentation.json",
        "accuracy/accuracy.json",
        "analysis/analysis.json",
        "paper/paper_experiments.json",
        "report.html",
        "report.pdf",
    ):
        assert (run_dir / name).is_file(), name
    assert (run_dir / "path.png").read_bytes()[:8] == PNG_SIGNATURE
    assert len(read_path_csv(run_dir / "path.csv")) >= 6
    cloud = read_ply(run_dir / "surface_cloud.ply")
    assert cloud.viewpoint is not None and len(cloud) > 280_000  # most of 640 x 480 pixels hit


CURVED_SKIN_TOL = 0.08
"""How far (relative) a static scan's mean force may lie from the flat series-spring force
Kz k_t δz/(Kz + k_t): the curved skin tilts the probe against the surface, part of the face
loses contact and friction takes a share (measured today: -4 % to +0.5 % over the four surfaces)."""


def _series_force(run_dir) -> float:
    from cosim.metrics import expected_flat_force

    p = json.loads((run_dir / "params.json").read_text())
    return expected_flat_force(
        p["impedance"]["Kc"][2], p["contact"]["tissue_stiffness_N_per_m"], p["motion"]["delta_z_m"], 0.0
    )


def test_default_scan_keeps_contact_at_the_series_spring_force(run_dir):
    m = json.loads((run_dir / "metrics.json").read_text())
    assert m["scenario"] == "static-neck" and m["path_completed"]
    assert m["mean_force_N"] == pytest.approx(_series_force(run_dir), rel=CURVED_SKIN_TOL)
    assert m["contact_fraction"] > 0.95


def test_papers_experiments_keep_contact_on_every_surface(run_dir):
    """Figs. 8-9 at the defaults: every static surface near the series-spring force (physics; the
    paper's numbers are the validation's business, not a test's: k_t was fitted to its static
    mean), and the moving body never loses contact."""
    pe = json.loads((run_dir / "paper" / "paper_experiments.json").read_text())
    assert len(pe["static_surfaces"]) == 4
    for name, s in pe["static_surfaces"].items():
        assert s["mean_force_N"] == pytest.approx(_series_force(run_dir), rel=CURVED_SKIN_TOL), name
        assert s["path_completed"], name
    assert pe["moving"]["min_force_N"] > 0 and pe["moving"]["contact_fraction"] > 0.99
    assert len(pe["moving"]["runs"]) == 6  # 4 chest + 2 neck, as in the paper


def test_html_report_is_self_contained_with_no_missing_image(run_dir):
    html = (run_dir / "report.html").read_text()
    parser = _Images()
    parser.feed(html)
    assert len(parser.srcs) >= 8  # force, path, images, volume slices, analysis plots
    for src in parser.srcs:
        assert src.startswith("data:image/png;base64,"), src[:60]
        w, h = _png_size(base64.b64decode(src.split(",", 1)[1], validate=True))
        assert w > 50 and h > 50
    assert "did not run" not in html and "No scan record" not in html
    assert not re.search(r"""(src|href)=["'](?!data:)[^"'#]+\.(png|jpg|svg)""", html)


def test_pdf_text_carries_the_tables_key_numbers(run_dir):
    import pypdf

    text = " ".join(p.extract_text() for p in pypdf.PdfReader(str(run_dir / "report.pdf")).pages)
    text = re.sub(r"\s+", " ", text)
    m = json.loads((run_dir / "metrics.json").read_text())
    a = json.loads((run_dir / "analysis" / "analysis.json").read_text())
    seg = json.loads((run_dir / "segmentation.json").read_text())
    acc = json.loads((run_dir / "accuracy" / "accuracy.json").read_text())
    pe = json.loads((run_dir / "paper" / "paper_experiments.json").read_text())
    assert "Paper vs this simulation" in text
    assert _fmt(pe["static_overall_mean_force_N"]) in text and _fmt(pe["moving"]["mean_force_N"]) in text
    for number in (
        _fmt(m["mean_force_N"]),
        _fmt(a["damping_ratio_eq8"][2]),
        _fmt(a["phase_margin_deg"]),
        _fmt(seg["iou_jugular"]),
        _fmt(acc["mean_error_mm"]),
        f"{PAPER['best_jugular_iou'].value}",
        f"{PAPER['positioning_error_mm'].value}",
    ):
        assert number in text, number
    sha = json.loads((run_dir / "results.json").read_text())["fmu_sha256"]["PandaImpedance"]
    assert sha[:16] in text.replace(" ", "")
