"""FMU state (canGetAndSetFMUstate, canSerializeFMUstate) and file parameters, on both FMI
versions of the three FMUs:

- a state serialised, deserialised into a fresh instance that never loaded the files and set
  there continues bit for bit as the original (ModelData, strings, the surface grid, the path);
- a relative file name opens in the FMU's resources folder, whatever the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from models.variables import P_READY, QUAT_READY
from robust_core.scene.phantom import HeightField, write_surface_file

BOTH = [
    pytest.param(v, n, id=f"fmi{v}-{n}")
    for v in (2, 3)
    for n in ("PhantomContact", "PandaImpedance", "MotionGenerator")
]
CSV_HEADER = "index,row,x_m,y_m,z_m,qw,qx,qy,qz"
H = 1e-3


def _resources(s) -> Path:
    d = Path(s.fmu.unzipDirectory) / "resources"
    d.mkdir(exist_ok=True)
    return d


def _files(s, name) -> dict[str, str]:
    """Write the FMU's file into its resources folder; its parameter -> the relative name."""
    res = _resources(s)
    if name == "PhantomContact":  # a sloped skin: the grid enters every force
        x = np.linspace(-0.1, 0.1, 41)
        z = np.tile(0.02 * x, (41, 1))
        write_surface_file(res / "skin.bin", HeightField(-0.1, -0.1, 0.005, 0.005, z))
        return {"surface_file": "skin.bin"}
    if name == "MotionGenerator":
        poses = [(P_READY, QUAT_READY), ((P_READY[0] + 0.01, P_READY[1], P_READY[2]), QUAT_READY)]
        lines = [CSV_HEADER] + [f"{i},0," + ",".join(f"{v:.12g}" for v in (*p, *q)) for i, (p, q) in enumerate(poses)]
        (res / "poses.csv").write_text("\n".join(lines) + "\n")
        return {"path_file": "poses.csv"}
    return {}


INPUTS = {
    "PhantomContact": {"p[3]": -0.002, "v[1]": 0.01, "w[2]": 0.1},
    "PandaImpedance": {"F_ext[3]": 5.0, "F_ext[4]": 0.2},
    "MotionGenerator": {},
}


def _init(s, files=None):
    s.fmu.setupExperiment(startTime=0.0)
    for k, v in (files or {}).items():
        s.fmu.setString([s.vr[k]], [v])
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    for k, v in INPUTS[s.md.coSimulation.modelIdentifier].items():
        s.fmu.setReal([s.vr[k]], [v])


def _outputs(s) -> np.ndarray:
    vrs = [v.valueReference for v in s.md.modelVariables if v.causality == "output" and v.type == "Real"]
    return np.array(s.fmu.getReal(vrs))


def _outputs_over(s, steps: range) -> np.ndarray:
    """The Real outputs after each communication step n of ``steps`` (from t = n H to (n + 1) H)."""
    rows = []
    for n in steps:
        s.fmu.doStep(n * H, H)
        rows.append(_outputs(s))
    return np.array(rows)


@pytest.mark.parametrize("version,name", BOTH)
def test_a_serialised_state_continues_bit_for_bit_in_a_fresh_instance(fmu_sets, version, name, open_slave):
    path = fmu_sets[version][name]
    a = open_slave(path, instance_name="a")
    _init(a, _files(a, name))
    for n in range(20):
        a.fmu.doStep(n * H, H)
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    a.fmu.freeFMUstate(state)
    want = _outputs_over(a, range(20, 50))
    b = open_slave(path, instance_name="b")
    _init(b)  # no files: the grid and the path come with the state
    restored = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(restored)
    got = _outputs_over(b, range(20, 50))
    assert np.array_equal(got, want)
    if name == "PhantomContact":  # algebraic: the force on the sloped grid (flat z = 0 would differ)
        assert np.abs(want).max() > 0.5
    else:  # the outputs move: the state carries the dynamics
        assert np.ptp(want, axis=0).max() > 0
    b.fmu.freeFMUstate(restored)


@pytest.mark.parametrize("version,name", [p for p in BOTH if p.values[1] != "PandaImpedance"])
def test_relative_file_names_open_in_the_resources_folder(fmu_sets, version, name, open_slave, tmp_path, monkeypatch):
    """The SSP's "path.csv" / "surface.bin": the FMU opens them in the resources folder its
    importer passes (FMI 2.0 a file URI, FMI 3.0 a path), not in the working directory."""
    s = open_slave(fmu_sets[version][name])
    files = _files(s, name)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    _init(s, files)
    s.fmu.doStep(0.0, H)
    if name == "PhantomContact":  # face 2 mm under z = 0 on the slope 0.02 x: F_normal = k d at the centre
        assert s.fmu.getReal([s.vr["F_normal"]])[0] > 0.5
    # a name missing from the resources folder is one clear error naming both
    t = open_slave(fmu_sets[version][name], instance_name="t")
    key = next(iter(files))
    t.fmu.setupExperiment(startTime=0.0)
    t.fmu.setString([t.vr[key]], ["missing.bin"])
    t.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        t.fmu.exitInitializationMode()
    assert "missing.bin" in t.errors() and str(_resources(t)) in t.errors()
    assert os.getcwd() == str(elsewhere)


@pytest.mark.parametrize("version", (2, 3))
def test_a_corrupt_state_is_refused_not_used(fmu_sets, version, open_slave):
    """A serialised state cut short (its header patched to the new size, so it deserialises)
    or with bytes appended is refused when set, with a logged error; the instance goes on."""
    import struct

    s = open_slave(fmu_sets[version]["MotionGenerator"])
    _init(s, _files(s, "MotionGenerator"))
    s.fmu.doStep(0.0, H)
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    size_at = 8 + 40  # StateHeader: magic[8], token[40], uint64 size
    for bad in (blob[:-8], blob + b"\0" * 8):
        bad = bad[:size_at] + struct.pack("<Q", len(bad)) + bad[size_at + 8 :]
        restored = s.fmu.deSerializeFMUstate(bad)
        with pytest.raises(FMICallException):
            s.fmu.setFMUstate(restored)
        assert "state is corrupt" in s.errors()
        s.fmu.freeFMUstate(restored)
    s.fmu.setFMUstate(state)  # the good one still works
    s.fmu.doStep(H, H)
    s.fmu.freeFMUstate(state)


@pytest.mark.parametrize("version,name", BOTH)
def test_a_state_restored_right_after_instantiation_continues_bit_for_bit(fmu_sets, version, name, open_slave):
    """As ``fmusim --initial-fmu-state-file`` does (FMI 3.0: fmi3SetFMUState in Instantiated,
    super state FMU State Settable, 2.3.1) and FMI 2.0 allows (fmi2SetFMUstate in instantiated,
    4.2.4): a fresh instance that was never initialised takes a serialised state and steps on
    from it, no setupExperiment, no initialisation, the trajectory of the original run."""
    path = fmu_sets[version][name]
    a = open_slave(path, instance_name="a")
    _init(a, _files(a, name))
    for n in range(20):
        a.fmu.doStep(n * H, H)
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    a.fmu.freeFMUstate(state)
    want = _outputs_over(a, range(20, 50))
    b = open_slave(path, instance_name="b")  # Instantiated, and nothing else
    restored = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(restored)
    b.fmu.freeFMUstate(restored)
    assert np.array_equal(_outputs_over(b, range(20, 50)), want)
    assert np.ptp(want, axis=0).max() > 0 or np.abs(want).max() > 0.5  # not a run of zeros


def test_fmusim_restores_a_serialised_state_into_a_fresh_instance(fmu_sets, tmp_path, open_slave):
    """Reference-FMUs' fmusim restores the state right after instantiation and skips
    initialisation; it then steps the PandaImpedance on as fmpy does here."""
    import shutil
    import subprocess

    exe = shutil.which("fmusim")
    if exe is None:
        pytest.skip(
            "fmusim (modelica/Reference-FMUs) is not installed: it is on no package registry; "
            "build it from Reference-FMUs and put it on PATH to run this test"
        )
    path = fmu_sets[3]["PandaImpedance"]
    a = open_slave(path, instance_name="a")
    _init(a)
    for n in range(20):
        a.fmu.doStep(n * H, H)
    state = a.fmu.getFMUstate()
    (tmp_path / "state.bin").write_bytes(a.fmu.serializeFMUstate(state))
    want = _outputs_over(a, range(20, 50))
    out = tmp_path / "out.csv"
    subprocess.run(
        [
            exe,
            "--interface-type",
            "cs",
            "--initial-fmu-state-file",
            str(tmp_path / "state.bin"),
            "--start-time",
            repr(20 * H),
            "--stop-time",
            repr(50 * H),
            "--output-interval",
            repr(H),
            "--output-file",
            str(out),
            str(path),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    got = np.genfromtxt(out, delimiter=",", names=True)  # columns time, q[1] (read as "q1"), ...
    col = [v.name for v in a.md.modelVariables if v.causality == "output" and v.type == "Real"].index("q[1]")
    assert np.array_equal(got["q1"][-30:], want[:, col])
