"""The reports as a reader gets them: rendered in headless Chromium (the Debian package
``chromium``, which .ci/run installs), every image decoded and visible, no console error; the
PDF's text read back with pypdf and its pages rasterised with pdftoppm (poppler-utils); every
figure with labelled axes and no two figures the same picture; a folder missing a stage's output
still renders and names what is missing.

Folders are made for real: a small ``robust verify`` (a counterexample, every sample over a
lowered force limit), a scan with its images (``robust reconstruct --demo`` over the neck, short),
a two-point sweep.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from robust_cli.main import main

SPEC = """
scenario = "static-neck"
samples = 6
seed = 2
probability_threshold = 0.05

[set]
"safety.max_force_N" = 6.0

[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 300.0
high = 1500.0

[parameters."contact.registration_error_m"]
distribution = "triangular"
mode = 0.0
low = -0.005
high = 0.005

[requirements.force_cap]
stl = "always (F_zU < 7.0)"

[requirements.tracking]
stl = "always[scan] (tracking_error <= 0.001)"

[requirements.phase_margin]
analysis = "phase_margin_deg >= 45"

[falsification]
budget = 12
requirements = ["force_cap"]

[sensitivity]
sobol_n = 4
"""


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.fixture(scope="module")
def verify_dir(tmp_path_factory, fmus):
    root = tmp_path_factory.mktemp("verify")
    spec = root / "spec.toml"
    spec.write_text(SPEC)
    out = root / "out"
    assert main(["verify", str(spec), "--out", str(out), "--quiet"]) == 1  # the spec is meant to fail
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, fmus):
    out = tmp_path_factory.mktemp("run") / "scan"
    assert main(["scan", "--scenario", "static-neck", "--out", str(out), "--no-progress"]) == 0
    # the images of a short sweep over the neck (the scan's own 540 frames take half a minute)
    assert main(["reconstruct", "--run", str(out), "--demo", "--demo-frames", "60", "--no-ply", "--no-progress"]) == 0
    from reports.run_report import write_run_report

    write_run_report(out)
    return out


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, fmus):
    out = tmp_path_factory.mktemp("sweep") / "sw"
    # a 0.5 N limit every press exceeds: each point warns
    assert (
        main(
            [
                "sweep",
                "--scenario",
                "flat-press",
                "--param",
                "impedance.Kz=100:200:2",
                "--duration",
                "2",
                "--set",
                "safety.max_force_N=0.5",
                "--out",
                str(out),
                "--workers",
                "1",
            ]
        )
        == 0
    )
    return out


# -- reading a report's HTML ---------------------------------------------------------------------


class _Figures(HTMLParser):
    """(caption, axes, png bytes) of each <figure>, and the text before the second <h2>."""

    def __init__(self):
        super().__init__()
        self.figures, self._cur, self._in_cap = [], None, False
        self.h2 = 0
        self.first_screen = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "figure":
            self._cur = {"axes": json.loads(a.get("data-axes") or "[]"), "png": b"", "caption": ""}
        elif tag == "img" and self._cur is not None:
            import base64

            self._cur["png"] = base64.b64decode(a["src"].split(",", 1)[1])
        elif tag == "figcaption":
            self._in_cap = True
        elif tag == "h2":
            self.h2 += 1

    def handle_endtag(self, tag):
        if tag == "figure":
            self.figures.append(self._cur)
            self._cur = None
        elif tag == "figcaption":
            self._in_cap = False

    def handle_data(self, data):
        if self._in_cap and self._cur is not None:
            self._cur["caption"] += data
        if self.h2 <= 1:
            self.first_screen.append(data)


def _parse(html_path: Path) -> _Figures:
    p = _Figures()
    p.feed(html_path.read_text())
    return p


def _labelled(axes: dict) -> bool:
    """Both axes labelled, or drawn by a module of ours that labels every axes it draws."""
    if axes.get("drawn_by"):
        src = Path(__file__).resolve().parents[1].joinpath(*axes["drawn_by"].split(".")).with_suffix(".py").read_text()
        return "set_xlabel" in src and "set_ylabel" in src
    return bool(axes.get("x")) and bool(axes.get("y"))


def _check_figures(html_path: Path) -> _Figures:
    p = _parse(html_path)
    assert p.figures, f"{html_path.name}: no figure"
    seen = {}
    for f in p.figures:
        digest = hashlib.sha256(f["png"]).hexdigest()
        if digest in seen:
            assert "same picture" in f["caption"], (f["caption"], seen[digest])
        seen[digest] = f["caption"]
        assert f["axes"], f"figure without axes or scale: {f['caption']!r}"
        assert all(_labelled(a) for a in f["axes"]), (f["caption"], f["axes"])
    return p


# -- the browser and the PDF ---------------------------------------------------------------------

_PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push('error: ' + (e.message ||
  (e.target && e.target.tagName ? 'resource ' + e.target.tagName + ' failed to load' : 'unknown'))), true);
window.addEventListener('unhandledrejection', e => window.__errors.push('rejection: ' + e.reason));
const __ce = console.error;
console.error = function (...a) { window.__errors.push('console.error: ' + a.join(' ')); __ce.apply(console, a); };
window.addEventListener('load', () => {
  const images = [];
  for (const img of Array.from(document.images)) {
    // drawing into a canvas decodes every pixel now; a broken image has no size or throws
    let decoded = img.complete && img.naturalWidth > 0, msg = '', inked = false;
    try {
      const c = document.createElement('canvas');
      c.width = img.naturalWidth; c.height = img.naturalHeight;
      const ctx = c.getContext('2d');
      ctx.drawImage(img, 0, 0);
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      for (let i = 0; i < d.length; i += 4) { if (d[i + 3] > 0 && (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200)) { inked = true; break; } }
    } catch (e) { decoded = false; msg = String(e); }
    const r = img.getBoundingClientRect(), st = getComputedStyle(img);
    images.push({decoded, inked, msg, w: img.naturalWidth, h: img.naturalHeight, rw: r.width, rh: r.height,
                 visible: st.visibility === 'visible' && st.display !== 'none' && parseFloat(st.opacity) > 0,
                 alt: img.alt.slice(0, 60)});
  }
  const pre = document.createElement('pre');
  pre.id = '__probe';
  const overflow = document.documentElement.scrollWidth - document.documentElement.clientWidth;
  pre.textContent = 'PRO' + 'BE' + JSON.stringify({images, errors: window.__errors, overflow}) + 'EBO' + 'RP';
  document.body.appendChild(pre);
});
</script>"""


def _browser_check(html_path: Path, tmp_path: Path) -> dict:
    exe = _chromium()
    if exe is None:
        pytest.skip("no Chromium on PATH: install the Debian package `chromium` (.ci/run does, as root)")
    page = tmp_path / f"probe_{html_path.name}"
    page.write_text(html_path.read_text().replace("<head>", "<head>" + _PROBE, 1))
    proc = subprocess.run(
        [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=20000",
            "--window-size=1280,1000",
            "--enable-logging=stderr",
            "--v=0",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    m = re.search(r"PROBE(.*?)EBORP", proc.stdout, re.S)
    assert m, f"the page's probe did not report (chromium exit {proc.returncode}):\n{proc.stderr[-2000:]}"
    import html as html_mod

    got = json.loads(html_mod.unescape(m.group(1)))
    # uncaught exceptions reach the log even if they happen before the probe's hooks
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line and "Uncaught" in line]
    got["console"] = console
    return got


def _assert_page_ok(html_path: Path, tmp_path: Path, n_figures: int) -> None:
    got = _browser_check(html_path, tmp_path)
    assert got["errors"] == [] and got["console"] == [], (got["errors"], got["console"])
    assert len(got["images"]) == n_figures
    assert got["overflow"] <= 1, f"the page is {got['overflow']} px wider than a 1280 px window"
    for img in got["images"]:
        assert img["decoded"] and img["inked"] and img["w"] > 0 and img["h"] > 0, img
        assert img["visible"] and img["rw"] > 50 and img["rh"] > 20, img


def _assert_pdf_ok(pdf_path: Path, headings: list[str], tmp_path: Path) -> None:
    from pypdf import PdfReader

    reader = PdfReader(str(pdf_path))
    text = "\n".join(p.extract_text() for p in reader.pages)
    flat = " ".join(text.split())  # a long heading wraps onto two lines of the page
    for h in headings:
        assert " ".join(h.split()) in flat, f"{pdf_path.name}: heading {h!r} not in the PDF's text"
    assert "None" not in re.findall(r"\bNone\b", text), "a bare None in the PDF"
    exe = shutil.which("pdftoppm")
    if exe is None:
        pytest.skip("no pdftoppm on PATH: install the Debian package `poppler-utils` (.ci/run does, as root)")
    prefix = tmp_path / pdf_path.stem
    subprocess.run([exe, "-r", "30", "-png", str(pdf_path), str(prefix)], check=True, capture_output=True, timeout=180)
    pages = sorted(tmp_path.glob(f"{pdf_path.stem}-*.png"))
    assert len(pages) == len(reader.pages)
    import cv2

    for p in pages:
        img = cv2.imread(str(p))
        assert img is not None and img.size and (img < 250).any(), f"{p.name}: blank or unreadable page"


def _headings(html_path: Path) -> list[str]:
    import html as html_mod

    return [html_mod.unescape(h) for h in re.findall(r"<h2>(.*?)</h2>", html_path.read_text())]


# -- the verdict report --------------------------------------------------------------------------


@pytest.mark.slow
def test_verdict_report_renders_in_chromium_and_its_pdf_reads_back(verify_dir, tmp_path):
    html = verify_dir / "verdict.html"
    p = _check_figures(html)
    _assert_page_ok(html, tmp_path, len(p.figures))
    heads = _headings(html)
    assert heads[0] == "Verdict" and "Requirement force_cap" in heads and "Requirement tracking" in heads
    _assert_pdf_ok(verify_dir / "verdict.pdf", heads, tmp_path)


@pytest.mark.slow
def test_verdict_first_screen_has_the_table_and_the_warnings(verify_dir):
    p = _parse(verify_dir / "verdict.html")
    first = " ".join(p.first_screen)
    # every sample ran over the lowered 6 N limit (below the 20 N reflex): counted on the first screen
    m = re.search(r"WARNING force-limit: (\d+) of (\d+) (runs|Monte Carlo samples)", first)
    assert m, first[-1500:]
    # at least every Monte Carlo sample whose peak force, read from its metrics.json, is over the 6 N limit
    peaks = [
        max(x for x in (json.loads(p.read_text()).get(k) for k in ("max_force_N", "true_max_force_N")) if x is not None)
        for p in (verify_dir / "montecarlo" / "points").glob("*/metrics.json")
    ]
    over = sum(pk > 6.0 for pk in peaks)
    assert len(peaks) == 6 and over >= 1 and over <= int(m[1]) <= int(m[2])
    assert "VIOLATED" in first and "P(violation)" in first
    assert not re.search(r"\d\.\d{5,}", first), "a number at machine precision on the first screen"


@pytest.mark.slow
def test_verdict_report_counts_the_engines_warnings_when_it_writes_them(verify_dir, tmp_path):
    """verdict.json ``warnings`` (kind -> samples), the lead's engine's field, wins over counting."""
    from reports.verdict_report import verdict_document

    folder = tmp_path / "v"
    shutil.copytree(verify_dir, folder, ignore=shutil.ignore_patterns("points"))
    v = json.loads((folder / "verdict.json").read_text())
    v["warnings"], v["n_runs_seen"] = {"reflex": 6}, 26
    (folder / "verdict.json").write_text(json.dumps(v))
    texts = [getattr(b, "text", "") for b in verdict_document(folder).sections[0].blocks]
    assert any(t.startswith("WARNING reflex: 6 of 26 runs") for t in texts), texts


@pytest.mark.slow
def test_verdict_signal_figure_holds_the_three_runs_and_rho_t_is_the_stl_semantics(verify_dir):
    """ρ(t) of ``always (F_zU < 7)`` is 7 - F_zU(t) (RTAMT's quantitative semantics of a
    comparison, Nickovic et al. 2020), computed here from results.npz with cosim.metrics;
    its minimum is the verdict's ρ of each run."""
    from cosim.metrics import normal_forces
    from cosim.recorder import load_results
    from reports.verdict_traces import local_path, requirement_trace

    v = json.loads((verify_dir / "verdict.json").read_text())
    r = v["requirements"]["force_cap"]
    assert r["counterexample"], "the falsification should find the stiff corner"
    runs = {
        "nominal": (v["nominal_trace"], r["rho_nominal"]),
        "worst": (r["worst_trace"], r["worst_rho"]),
        "counterexample": (r["falsification"]["trace"], r["falsification"]["min_rho"]),
    }
    for label, (trace, rho) in runs.items():
        folder = local_path(verify_dir, trace)
        rt = requirement_trace(r["formula"], folder)
        arrays, _ = load_results(folder)
        f_meas, _ = normal_forces(arrays)
        np.testing.assert_allclose(rt.rho_t, 7.0 - f_meas, rtol=0, atol=1e-12, err_msg=label)
        assert rt.rho == pytest.approx(rho, abs=1e-12), label
    cap = [f for f in _parse(verify_dir / "verdict.html").figures if f["caption"].startswith("force_cap: signals")]
    assert len(cap) == 1 and "counterexample" in cap[0]["caption"] and "worst Monte Carlo" in cap[0]["caption"]
    assert len(cap[0]["axes"]) == 6  # three runs, signal above and ρ(t) beneath
    html = (verify_dir / "verdict.html").read_text()
    assert f"robust scan --params {r['counterexample']} --out" in html


@pytest.mark.slow
def test_tracking_window_rho_is_the_minimum_inside_the_scan_window(verify_dir):
    from reports.verdict_traces import local_path, requirement_trace

    v = json.loads((verify_dir / "verdict.json").read_text())
    r = v["requirements"]["tracking"]
    rt = requirement_trace(r["formula"], local_path(verify_dir, v["nominal_trace"]))
    metrics = json.loads((local_path(verify_dir, v["nominal_trace"]) / "metrics.json").read_text())
    # the [scan] window starts at metrics.json's scan_start_s (cosim.metrics' definition)
    assert rt.t_s[rt.window[0]] == pytest.approx(metrics["scan_start_s"], abs=1e-9)
    assert rt.rho == pytest.approx(r["rho_nominal"], abs=1e-15)
    # ρ(t) of tracking_error <= 1 mm is 1 mm - error(t): the largest error inside the window
    assert rt.rho == pytest.approx(0.001 - metrics["max_tracking_error_mm"] * 1e-3, abs=1e-9)


@pytest.mark.slow
def test_a_verify_folder_missing_a_stage_names_it_and_renders_the_rest(verify_dir, tmp_path):
    from reports.verdict_report import write_verdict_report

    folder = tmp_path / "broken"
    shutil.copytree(verify_dir, folder)
    shutil.rmtree(folder / "worst" / "force_cap")
    (folder / "montecarlo" / "rho.csv").unlink()
    html, pdf = write_verdict_report(folder)
    text = html.read_text()
    assert "MISSING: the trace of the worst Monte Carlo sample (worst/force_cap/ not found" in text
    assert "MISSING: the Monte Carlo samples&#x27; ρ (montecarlo/rho.csv not found" in text
    p = _check_figures(html)
    assert any(f["caption"].startswith("force_cap: signals") for f in p.figures)  # nominal + counterexample
    assert any(f["caption"].startswith("tracking: Sobol") for f in p.figures)
    _assert_page_ok(html, tmp_path, len(p.figures))


@pytest.mark.slow
def test_an_old_verdict_json_without_the_new_fields_renders(verify_dir, tmp_path):
    from reports.verdict_report import verdict_document

    folder = tmp_path / "old"
    folder.mkdir()
    v = json.loads((verify_dir / "verdict.json").read_text())
    for k in ("exit_code", "warnings", "confidence", "nominal_trace"):
        v.pop(k, None)
    for r in v["requirements"].values():
        for k in (
            "verdict",
            "quantifier",
            "p_lower",
            "p_upper",
            "counterexamples",
            "sobol_unresolved",
            "worst_trace",
            "falsification",
        ):
            r.pop(k, None)
    (folder / "verdict.json").write_text(json.dumps(v))
    doc = verdict_document(folder)
    assert doc.sections[0].title == "Verdict"
    texts = " ".join(getattr(b, "text", "") for s in doc.sections for b in s.blocks)
    assert "MISSING: the trace of the nominal run (nominal/ not found" in texts
    assert "Warnings of the runs: no data" in texts
    assert "None" not in re.findall(r"\bNone\b", texts)


# -- the run report ------------------------------------------------------------------------------


@pytest.mark.slow
def test_run_report_renders_in_chromium_and_its_pdf_reads_back(run_dir, tmp_path):
    html = run_dir / "report.html"
    p = _check_figures(html)
    _assert_page_ok(html, tmp_path, len(p.figures))
    heads = _headings(html)
    assert heads[0] == "Warnings"
    _assert_pdf_ok(run_dir / "report.pdf", heads, tmp_path)


@pytest.mark.slow
def test_run_report_frames_are_labelled_panels_and_the_segmentation_states_its_iou(run_dir):
    from reports.frame_figures import frame_iou, split_panels
    from robust_core.params import ImageParams

    figs = _parse(run_dir / "report.html").figures
    frames = [f for f in figs if re.match(r"frame \d+", f["caption"])]
    segs = [f for f in figs if f["caption"].startswith("segmentation of frame")]
    assert frames and segs
    for f in frames:  # four image panels, each with depth and lateral axes in mm
        imgs = [a for a in f["axes"] if a["image"]]
        assert len(imgs) == 4 and all(a["x"] == "lateral x_U (mm)" and a["y"] == "depth (mm)" for a in imgs)
    for f in segs:
        k = int(re.match(r"segmentation of frame (\d+)", f["caption"]).group(1))
        panels = split_panels((run_dir / "images" / f"frame_{k:04d}.png").read_bytes(), ImageParams())
        iou = frame_iou(panels)
        # the caption's IoU is the frame's: the paper's IoU recomputed here from the two masks
        detected = np.all(panels[2] == (220, 40, 40), axis=-1)
        truth = np.all(panels[3] == (220, 40, 40), axis=-1)
        if truth.any():
            rr, cc = np.nonzero(truth)
            box = (slice(rr.min(), rr.max() + 1), slice(cc.min(), cc.max() + 1))
            by_hand = (detected[box] & truth[box]).sum() / (detected[box] | truth[box]).sum()
            assert iou == pytest.approx(by_hand, abs=1e-12)
            assert f"IoU {by_hand:.2f}" in f["caption"]
        else:
            assert "no IoU" in f["caption"]


def test_a_partially_coupled_frame_is_marked(tmp_path):
    """A frame with half the face on the skin: the figure says so and hatches the free columns."""
    from reports.frame_figures import Coupling, frame_panels_figure
    from robust_core.params import ImageParams

    image = ImageParams()
    rng = np.random.default_rng(0)
    panels = [
        np.repeat(rng.integers(0, 255, (image.n_rows, image.n_columns, 1), dtype=np.uint8), 3, axis=2) for _ in range(4)
    ]
    cols = np.zeros(image.n_columns, dtype=bool)
    cols[: image.n_columns // 2] = True
    fig = frame_panels_figure(7, 0.35, panels, image, Coupling(cols))
    assert f"PARTIALLY COUPLED: {0.5e3 * image.width_m:.0f} of {1e3 * image.width_m:.0f} mm" in fig.caption
    assert "hatched" in fig.caption


@pytest.mark.slow
def test_a_run_folder_missing_the_imaging_stage_says_so_and_renders(run_dir, tmp_path):
    from reports.run_report import write_run_report

    folder = tmp_path / "noimg"
    shutil.copytree(run_dir, folder, ignore=shutil.ignore_patterns("images", "volume*.nrrd", "segmentation.json"))
    html, _ = write_run_report(folder)
    text = html.read_text()
    assert "MISSING: no example frames" in text and "MISSING: reconstruction and segmentation did not run" in text
    p = _check_figures(html)
    _assert_page_ok(html, tmp_path, len(p.figures))


# -- the sweep report ----------------------------------------------------------------------------


@pytest.mark.slow
def test_sweep_report_renders_in_chromium_and_its_pdf_reads_back(sweep_dir, tmp_path):
    html = sweep_dir / "report.html"
    assert "WARNING force-limit: 2 of 2 points" in " ".join(_parse(html).first_screen)
    p = _check_figures(html)
    _assert_page_ok(html, tmp_path, len(p.figures))
    _assert_pdf_ok(sweep_dir / "report.pdf", _headings(html), tmp_path)


def test_a_fixed_duration_run_that_ends_before_its_path_gets_a_note_not_a_warning(tmp_path, fmus):
    """The moving chest runs its 22 s (the paper's), whatever pose it has reached by then."""
    from reports.run_report import run_document

    out = tmp_path / "chest"
    assert main(["scan", "--scenario", "moving-chest", "--out", str(out), "--no-progress", "--strict"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert not m["path_completed"] and m["warnings"] == [] and m["warning_kinds"] == []
    doc = run_document(out)
    first = [b.text for b in doc.sections[0].blocks]
    note = f"{m['path_poses_reached']} of {m['path_poses']} path poses reached"
    assert any(note in t and t.startswith("Note:") for t in first), first
    assert not any(t.startswith("WARNING") for t in first)
    texts = " ".join(getattr(b, "text", "") for s in doc.sections for b in s.blocks)
    assert "MISSING: no example frames" in texts  # the imaging stage did not run: said, not dropped


@pytest.mark.slow
def test_new_verdict_fields_are_shown_for_people(verify_dir, tmp_path):
    """The engine's verdict, quantifier, one-sided bounds and samples_needed; an infinite ρ."""
    from reports.verdict_report import verdict_table

    v = json.loads((verify_dir / "verdict.json").read_text())
    r = v["requirements"]["phase_margin"]
    r.update(
        verdict="inconclusive",
        quantifier="probabilistic",
        p_lower=0.0,
        p_upper=0.3934,
        confidence=0.95,
        samples_needed=59,
        rho_nominal="inf",
    )
    row = next(row for row in verdict_table(v).rows if row[0] == "phase_margin")
    assert row[1] == "inconclusive (about 59 samples would decide)"
    assert row[3] == "∞"
    assert "95 % one-sided: ≥ 0, ≤ 0.39" in row[4]


@pytest.mark.slow
def test_verdict_lines_for_the_terminal_are_rounded_and_carry_the_warnings(verify_dir):
    from reports.verdict_report import verdict_lines

    v = json.loads((verify_dir / "verdict.json").read_text())
    lines = verdict_lines(v, verify_dir)
    r = v["requirements"]["force_cap"]
    k, n = r["n_violations"], r["n_samples"]
    from scipy.stats import beta  # the exact Clopper-Pearson bounds, independently of verify.distributions

    lo, hi = beta.ppf(0.025, k, n - k + 1), beta.ppf(0.975, k + 1, n - k)
    assert 0 < k < n
    m = re.match(
        r"FAIL force_cap: violated; rho nominal (-?[0-9.]+) N, P\(violation\) ([0-9.]+) "
        r"\[([0-9.]+), ([0-9.]+)\]",
        lines[0],
    )
    assert m, lines[0]
    assert len(m[1].lstrip("-0.").replace(".", "")) == 3  # a force: 3 significant digits
    assert all(len(x.lstrip("0.").replace(".", "")) <= 2 for x in m.groups()[1:])  # probabilities: 2
    assert (float(m[2]), float(m[3]), float(m[4])) == pytest.approx((k / n, lo, hi), abs=0.005)
    m = next(re.match(r"warning force-limit: (\d+) of (\d+) ", line) for line in lines if "force-limit" in line)
    assert m and 1 <= int(m[1]) <= int(m[2]), lines
    assert not any(re.search(r"\d\.\d{5,}|None", line) for line in lines), lines


REFLEX_SPEC = """
scenario = "flat-press"
samples = 4
seed = 0
duration_s = 6.0

[set]
"impedance.Kz" = 3000.0
"motion.delta_z_m" = 0.15

[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 600.0
high = 900.0

[requirements.force_cap]
stl = "always (F_true < 20.0)"
"""


@pytest.mark.slow
def test_a_verify_run_whose_samples_trip_the_reflex_says_so_on_its_first_screen(tmp_path, fmus):
    """Every sample of this press is above the Panda's 20 N reflex: the closed form
    F = Kz k_t (δz − e)/(Kz + k_t) at the softest tissue of the range says so before it runs."""
    from cosim.metrics import expected_flat_force
    from robust_core.params import PANDA_REFLEX_FORCE_N

    assert expected_flat_force(3000.0, 600.0, 0.15, 0.0) > PANDA_REFLEX_FORCE_N
    spec = tmp_path / "reflex.toml"
    spec.write_text(REFLEX_SPEC)
    out = tmp_path / "out"
    assert main(["verify", str(spec), "--out", str(out), "--quiet"]) == 1
    first = " ".join(_parse(out / "verdict.html").first_screen)
    m = re.search(r"WARNING reflex: (\d+) of (\d+) (runs|Monte Carlo samples)", first)
    assert m and m[1] == m[2] and int(m[1]) >= 4, first[-1200:]  # every run
    v = json.loads((out / "verdict.json").read_text())
    assert v["warnings"].get("reflex", 0) >= 4, v["warnings"]  # the engine's count of the runs (verify.engine)


@pytest.mark.slow
def test_traces_are_found_in_their_stage_folders_when_verdict_json_does_not_say(verify_dir, tmp_path):
    from reports.verdict_report import verdict_document

    folder = tmp_path / "unrecorded"
    shutil.copytree(verify_dir, folder)
    v = json.loads((folder / "verdict.json").read_text())
    v.pop("nominal_trace")
    for r in v["requirements"].values():
        r.pop("worst_trace", None)
    (folder / "verdict.json").write_text(json.dumps(v))
    doc = verdict_document(folder)
    texts = " ".join(getattr(b, "text", "") for s in doc.sections for b in s.blocks)
    assert "MISSING" not in texts
    caps = [b.caption for s in doc.sections for b in s.blocks if hasattr(b, "caption")]
    assert any(c.startswith("tracking: signals") and "nominal run; worst Monte Carlo sample" in c for c in caps)


def test_frame_layout_is_cut_apart_and_the_iou_is_the_papers_on_known_masks():
    """A composite in the documented layout (four panels, 4 px white separators) with a true lumen
    of 40 x 40 px and a detection shifted 10 px sideways: inside the truth's box they share
    30 x 40 px of 40 x 40, IoU 0.75."""
    import cv2

    from reports.frame_figures import Coupling, frame_iou, segmentation_figure, split_panels
    from robust_core.imaging.segmentation import CLASS_RGB
    from robust_core.params import ImageParams

    image = ImageParams()
    h, w = image.n_rows, image.n_columns
    panels = [np.zeros((h, w, 3), np.uint8) for _ in range(4)]
    panels[0][:] = 90
    panels[2][:] = CLASS_RGB[2]
    panels[2][100:140, 110:150] = CLASS_RGB[0]
    panels[3][100:140, 100:140] = CLASS_RGB[0]
    sep = np.full((h, 4, 3), 255, np.uint8)
    composite = np.hstack([panels[0], sep, panels[1], sep, panels[2], sep, panels[3]])
    ok, png = cv2.imencode(".png", composite[..., ::-1])
    cut = split_panels(png.tobytes(), image)
    assert cut is not None and all(np.array_equal(a, b) for a, b in zip(cut, panels))
    assert frame_iou(cut) == pytest.approx(0.75, abs=1e-12)
    assert "IoU 0.75" in segmentation_figure(3, 0.15, cut, image, Coupling(None)).caption
    assert split_panels(png.tobytes(), ImageParams(n_columns=w + 1)) is None  # another layout: not cut


@pytest.fixture(scope="module")
def validation_dir(tmp_path_factory, fmus):
    from reports.validation_report import write_validation_report
    from verify.validation import validate

    out = tmp_path_factory.mktemp("validate")
    validate(out, samples=3, duration_s=6.0, fmus=fmus, corners=4, corner_design="sobol")
    write_validation_report(out)
    return out


@pytest.mark.slow
def test_validation_report_renders_in_chromium_and_its_pdf_reads_back(validation_dir, tmp_path):
    html = validation_dir / "validation.html"
    p = _check_figures(html)
    _assert_page_ok(html, tmp_path, len(p.figures))
    _assert_pdf_ok(validation_dir / "validation.pdf", _headings(html), tmp_path)
