"""The SSP system archive: standard (checked against the SSP 1.0 schema independently of the
reader), generated from the one parameter set, read back by fmpy's SSP reader unchanged."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from lxml import etree

from cosim.run import prepare_scenario
from cosim.system import CONNECTIONS, SystemError_, component_parameters, read_system, write_ssp
from robust_core.params import KC_MOVING

SCHEMA_DIR = Path(os.path.dirname(fmpy.__file__)) / "ssp" / "schema"


@pytest.fixture(scope="module")
def prepared(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp")
    values = {
        "impedance.Kc": KC_MOVING,
        "contact.tissue_stiffness_N_per_m": 700.0,
        "contact.n_face_samples": 12,
        "motion.delta_z_m": 0.05,
    }
    return prepare_scenario("flat-press", out, values, h=2e-3, duration=1.5, fmus=fmus)


def test_ssd_and_ssv_validate_against_the_ssp_schema(prepared):
    ssd_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureDescription.xsd"))
    ssv_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureParameterValues.xsd"))
    with zipfile.ZipFile(prepared.ssp) as zf:
        names = set(zf.namelist())
        ssd = etree.fromstring(zf.read("SystemStructure.ssd"))
        assert ssd_schema.validate(ssd), ssd_schema.error_log
        for comp in ("Motion", "Panda", "Contact"):
            ssv = etree.fromstring(zf.read(f"resources/{comp}.ssv"))
            assert ssv_schema.validate(ssv), ssv_schema.error_log
    for fmu in ("MotionGenerator", "PandaImpedance", "PhantomContact"):
        assert f"resources/{fmu}.fmu" in names
    # the files travel inside the FMUs that read them
    assert _fmu_members(prepared.ssp, "MotionGenerator") >= {"resources/path.csv"}
    assert _fmu_members(prepared.ssp, "PhantomContact") >= {"resources/surface.bin"}


def _fmu_members(ssp, model: str) -> set[str]:
    import io

    with zipfile.ZipFile(ssp) as zf, zipfile.ZipFile(io.BytesIO(zf.read(f"resources/{model}.fmu"))) as fmu:
        return set(fmu.namelist())


def _units_of(root, ns) -> dict[str, dict[str, str]]:
    return {u.get("name"): dict(u.find("ssc:BaseUnit", ns).attrib) for u in root.iterfind(".//ssc:Unit", ns)}


def test_every_unit_is_defined_and_connected_units_agree(prepared):
    """SSP 1.0 5.3.4: a unit named by a connector or parameter is defined in the file's Units,
    with the FMUs' SI exponents; connected connectors carry the same unit name ("N.m" for the
    torques on both sides, never "Nm")."""
    from models.variables import BASE_UNITS

    ns = {
        "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
        "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
        "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    }
    with zipfile.ZipFile(prepared.ssp) as zf:
        ssd = etree.fromstring(zf.read("SystemStructure.ssd"))
        ssvs = [etree.fromstring(zf.read(f"resources/{c}.ssv")) for c in ("Motion", "Panda", "Contact")]
    defined = _units_of(ssd, ns)
    units = {}
    for comp in ssd.iterfind(".//ssd:Component", ns):
        for conn in comp.iterfind("ssd:Connectors/ssd:Connector", ns):
            real = conn.find("ssc:Real", ns)
            if real is not None and real.get("unit"):
                units[(comp.get("name"), conn.get("name"))] = real.get("unit")
    assert units and set(units.values()) <= set(defined)
    for u in set(units.values()):
        assert {k: int(v) for k, v in defined[u].items()} == BASE_UNITS[u]
    connected = 0
    for c in ssd.iterfind(".//ssd:Connection", ns):
        a, b = (c.get("startElement"), c.get("startConnector")), (c.get("endElement"), c.get("endConnector"))
        assert units.get(a) == units.get(b), (a, b, units.get(a), units.get(b))
        connected += a in units
    assert connected > 20 and units[("Contact", "F[4]")] == units[("Panda", "F_ext[4]")] == "N.m"
    for ssv in ssvs:
        named = {r.get("unit") for r in ssv.iterfind(".//ssv:Real", ns) if r.get("unit")}
        assert named <= set(_units_of(ssv, ns))
    text = b"".join(etree.tostring(x) for x in [ssd] + ssvs)
    assert b'"Nm' not in text


def test_the_stop_rule_is_in_the_ssp(fmus, tmp_path):
    """A static scan ends 0.5 s after the path is done: the StopRule annotation says so, and the
    DefaultExperiment's stopTime (for tools that read no annotation) is the expected end, not
    the 120 s cap."""
    from cosim.scenarios import get_scenario

    prep = prepare_scenario("static-neck", tmp_path, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        assert spec.stop_when == ("Motion", "done") and spec.stop_delay_s == 0.5
        assert 5.0 < spec.stop_time < get_scenario("static-neck").duration_s
    finally:
        spec.cleanup()
    flat = read_system(prepare_scenario("flat-press", tmp_path / "flat", fmus=fmus).ssp)
    try:
        assert flat.stop_when is None and flat.stop_time == get_scenario("flat-press").duration_s
    finally:
        flat.cleanup()


def _fmu_without_dependencies(src, out):
    """A copy of FMU ``src`` whose ModelStructure declares no output dependencies (every output
    then depends on every input)."""
    import re

    with zipfile.ZipFile(src) as a, zipfile.ZipFile(out, "w") as b:
        for item in a.namelist():
            data = a.read(item)
            if item == "modelDescription.xml":
                data = re.sub(rb' dependencies="[^"]*"( dependenciesKind="[^"]*")?', b"", data)
            b.writestr(item, data)
    return out


def test_declared_dependencies_leave_no_algebraic_loop(prepared, tmp_path):
    """A generic master orders the system from the FMUs' ModelStructure: with the declared
    dependencies the connections have no algebraic loop and the SSP's initOrder respects them;
    without them (every output on every input) Panda -> Contact -> Panda is a loop."""
    from cosim.system import check_dependencies

    spec = read_system(prepared.ssp)  # read_system runs the check
    try:
        order = check_dependencies(spec)
        pos = {n: i for i, n in enumerate(order)}
        assert pos[("Panda", "p[1]")] < pos[("Contact", "p[1]")] < pos[("Contact", "F[3]")] < pos[("Panda", "F_ext[3]")]
        panda = spec.components["Panda"]
        panda.fmu_path = _fmu_without_dependencies(panda.fmu_path, tmp_path / "Panda.fmu")
        with pytest.raises(SystemError_, match="algebraic loop"):
            check_dependencies(spec)
    finally:
        spec.cleanup()


def test_a_wrong_init_order_is_named(prepared, tmp_path):
    bad = _patched_ssd(
        prepared.ssp, tmp_path / "init.ssp", b'initOrder="Panda Motion Contact"', b'initOrder="Contact Panda Motion"'
    )
    with pytest.raises(SystemError_, match=r"initialisation order Contact Panda Motion: Contact\.F"):
        read_system(bad)


def test_read_back_gives_the_parameter_set_and_the_connections(prepared):
    spec = read_system(prepared.ssp)
    try:
        assert spec.step_size == 2e-3 and spec.stop_time == 1.5 and spec.algorithm == "gauss-seidel"
        assert set(spec.components) == {"Motion", "Panda", "Contact"}
        panda = spec.components["Panda"].parameters
        assert [panda[f"Kc[{i}]"][1] for i in range(1, 7)] == list(KC_MOVING)
        assert [panda[f"q0[{i}]"][1] for i in range(1, 8)] == pytest.approx(list(prepared.q0), abs=0)
        contact = spec.components["Contact"].parameters
        assert contact["k"] == ("Real", 700.0)
        assert contact["n_samples"] == ("Integer", 12)
        motion = spec.components["Motion"].parameters
        assert motion["delta_z"] == ("Real", 0.05)
        # a name in the MotionGenerator's resources folder, the planned path
        assert motion["path_file"] == ("String", "path.csv")
        assert contact["surface_file"] == ("String", "surface.bin")
        with zipfile.ZipFile(spec.components["Motion"].fmu_path) as fmu:
            assert fmu.read("resources/path.csv") == (prepared.ssp.parent / "path.csv").read_bytes()
        assert sorted(spec.connections) == sorted(CONNECTIONS)
        # Motion -> Panda (7), Panda -> Contact (13), Contact -> Panda (6), Panda -> Motion (7)
        assert len(spec.connections) == 7 + 13 + 6 + 7
    finally:
        spec.cleanup()


def test_q0_places_the_probe_above_the_first_pose(prepared):
    from robust_core.robot.panda import load_panda

    T = load_panda(prepared.params.tool).fk(prepared.q0, "probe")
    first = prepared.path.T[0]
    expected = first[:3, 3] - prepared.params.motion.approach_height_m * first[:3, 2]
    assert np.linalg.norm(T[:3, 3] - expected) < 1e-5
    assert np.allclose(T[:3, :3], first[:3, :3], atol=1e-5)


def _patched_ssd(ssp, out, old: bytes, new: bytes):
    """A copy of the archive ``ssp`` whose SystemStructure.ssd has ``old`` replaced by ``new``."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == "SystemStructure.ssd":
                assert old in data
                data = data.replace(old, new, 1)
            dst.writestr(item, data)
    return out


def test_a_corrupt_archive_is_one_clear_error(prepared, tmp_path):
    bad = _patched_ssd(prepared.ssp, tmp_path / "bad.ssp", b'version="1.0"', b'version="x"')
    with pytest.raises(SystemError_, match="bad.ssp"):
        read_system(bad)
    not_zip = tmp_path / "nozip.ssp"
    not_zip.write_text("hello")
    with pytest.raises(SystemError_, match="not a zip"):
        read_system(not_zip)
    with pytest.raises(SystemError_, match="does not exist"):
        read_system(tmp_path / "missing.ssp")


def test_a_parameter_the_fmu_lacks_is_named(prepared, fmus, tmp_path):
    params = component_parameters(prepared.params, prepared.q0)
    params["Contact"]["stiffness_typo"] = 1.0
    with pytest.raises(SystemError_, match="stiffness_typo"):
        write_ssp(tmp_path / "x.ssp", fmus, params, {})
    assert not (tmp_path / "x.ssp").exists()


def test_a_bad_loop_order_is_named_and_leaves_no_extracted_copy(prepared, tmp_path, monkeypatch):
    import tempfile

    bad = _patched_ssd(
        prepared.ssp, tmp_path / "order.ssp", b'loopOrder="Motion Panda Contact"', b'loopOrder="Motion Panda Robot"'
    )
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where read_system extracts
    with pytest.raises(SystemError_, match=r"order\.ssp: master loopOrder 'Motion Panda Robot' must name each"):
        read_system(bad)
    assert list(scratch.iterdir()) == []


def test_the_ssp_stop_time_covers_the_scan_it_describes(fmus, tmp_path):
    """The DefaultExperiment's stopTime (the expected end, for tools without our StopRule) is
    not before the run's real end (path done + 0.5 s) and not far past it: a whole static scan,
    the shortest of the four."""
    from cosim.run import run_scenario

    m = run_scenario("static-clavicle", tmp_path, fmus=fmus)
    spec = read_system(tmp_path / "system.ssp")
    try:
        assert m["status"] == "stopped" and m["path_completed"]
        assert m["sim_time_s"] <= spec.stop_time <= 1.6 * m["sim_time_s"]
    finally:
        spec.cleanup()


@pytest.mark.parametrize("text", ["N.m", "", 'a"b', "a'b", "a\"b'c", "<&>\n\r\t x", "a&quot;b", "ü"])
def test_quoteattr_escapes_as_the_standard_library_does(text):
    from xml.sax.saxutils import quoteattr as reference

    from cosim.system import quoteattr

    assert quoteattr(text) == reference(text)
    # and an XML parser reads the value back
    assert etree.fromstring(f"<a v={quoteattr(text)}/>".encode()).get("v") == text
