"""Reproducible FMUs (issue 23, deliverable 5): two builds from nothing but the sources (the
CMake folder and the generated Panda C removed first) give byte-identical ``.fmu`` archives,
FMI 2.0 and 3.0, so a user can pin an FMU by its SHA-256: fixed member timestamps, order and
attributes in the zip, and a compiler output that depends on the sources alone."""

from __future__ import annotations

import hashlib
import zipfile

import pytest

from models.build import ZIP_DATE_TIME, build_fmus

# every test here is slow: 18 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("version", (2, 3))
def test_two_clean_builds_give_identical_archives(tmp_path, version):
    first = build_fmus(tmp_path / "a", clean=True, fmi_version=version)
    second = build_fmus(tmp_path / "b", clean=True, fmi_version=version)
    assert sorted(first) == sorted(second) == ["MotionGenerator", "PandaImpedance", "PhantomContact"]
    for name in first:
        assert first[name] != second[name]  # two files, compared byte for byte
        assert _sha(first[name]) == _sha(second[name]), name
        with zipfile.ZipFile(first[name]) as z:
            infos = z.infolist()
        assert {i.date_time for i in infos} == {ZIP_DATE_TIME}
        assert infos[0].filename == "modelDescription.xml"
        names = [i.filename for i in infos if i.filename.startswith("sources/") and i.filename.endswith((".c", ".h"))]
        assert names == sorted(names) and len(names) > 3  # a fixed order, not the file system's
