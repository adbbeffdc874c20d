"""Source FMUs: ``fmpy compile`` (fmpy.build.build_platform_binary, what the command runs) rebuilds
each archive's binary from its sources/ alone, from the description's source list (FMI 2.0
``<SourceFiles>``, FMI 3.0 sources/buildDescription.xml) and fmpy's FMI headers, and the
rebuilt FMU simulates as the shipped one. One FMU per version keeps it short: PhantomContact
as FMI 2.0, MotionGenerator (with the CasADi-generated kinematics) as FMI 3.0."""

from __future__ import annotations

import os
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

CASES = [
    pytest.param(2, "PhantomContact", id="fmi2-PhantomContact"),
    pytest.param(3, "MotionGenerator", id="fmi3-MotionGenerator"),
]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
@pytest.mark.parametrize("version,name", CASES)
def test_fmpy_compile_rebuilds_the_binary_from_the_sources(fmu_sets, version, name, tmp_path, monkeypatch):
    from fmpy import extract
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    shipped = fmu_sets[version][name]
    unzipdir = Path(extract(str(shipped), unzipdir=str(tmp_path / "src")))
    shutil.rmtree(unzipdir / "binaries")  # only the sources remain
    # fmpy calls `cmake`; the pip cmake fmpy depends on sits beside the interpreter
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    build_platform_binary(unzipdir=unzipdir, build_dir=None)
    rebuilt = tmp_path / f"{name}.fmu"
    create_zip_archive(str(rebuilt), str(unzipdir))
    plat = "linux64" if version == 2 else "x86_64-linux"
    with zipfile.ZipFile(rebuilt) as z:
        assert f"binaries/{plat}/{name}.so" in z.namelist()
    start = {}
    if name == "PhantomContact":  # pressed 2 mm into the flat skin, moving sideways: forces and friction
        start = {"p[3]": -0.002, "v[1]": 0.01, "quat[1]": 0.0, "quat[2]": 1.0}
    a = simulate_fmu(str(shipped), stop_time=0.05, start_values=start)
    b = simulate_fmu(str(rebuilt), stop_time=0.05, start_values=start)
    assert a.dtype.names == b.dtype.names
    for col in a.dtype.names:
        assert np.allclose(a[col].astype(float), b[col].astype(float), rtol=1e-12, atol=1e-15), col
    if name == "PhantomContact":
        assert abs(a["F_normal"][-1]) > 0.1


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
@pytest.mark.parametrize("version", (2, 3))
def test_every_source_is_strict_c99(fmu_sets, version):
    """Issue 23: each C file of every FMU compiles as ISO C99 with -pedantic and every warning an
    error, checked here by gcc itself, apart from the CMake build that uses the same flags."""
    import subprocess

    import fmpy

    from models.build import GEN_DIR, SRC_DIR, VARS_DIR

    for name in fmu_sets[version]:
        folder = SRC_DIR / name
        sources = sorted(folder.glob("*.c")) + [
            SRC_DIR / "common" / "cosimulation.c",
            SRC_DIR / "common" / f"fmi{version}Functions.c",
            VARS_DIR / name / "model_variables.c",
        ]
        includes = [folder, VARS_DIR / name, SRC_DIR / "common", GEN_DIR, Path(fmpy.__file__).parent / "c-code"]
        for src in sources:
            cmd = [
                "gcc",
                "-std=c99",
                "-pedantic",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-fsyntax-only",
                *(f"-I{d}" for d in includes),
                str(src),
            ]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            assert proc.returncode == 0, f"{src}:\n{proc.stderr}"
