"""The system archive in tools other than ours: the Open Simulation Platform's libcosim runs
``system.ssp`` through its own SSP importer, unchanged and from an unrelated working directory,
and gives the forces of our master under Jacobi ordering (libcosim's fixed-step algorithm steps
every FMU from the same outputs, as Jacobi does); the FMI 3.0 builds of the same model.c give
the forces of the FMI 2.0 ones. Acceptance of issue 13: within 1e-9 N on the flat press. Ecos
(another SSP/FMU engine, ecospy) runs the same archive with its one named parameter set."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from cosim.master import Master, MasterOptions
from cosim.run import prepare_scenario
from cosim.system import read_system

H = 1e-3
T_END = 2.5  # s: the probe is on the skin from ~1.3 s (contact force > 1 N checked below)
TOL_N = 1e-9


@pytest.fixture(scope="module")
def presses(fmus, fmus3, tmp_path_factory):
    """FMI version -> the flat press's system.ssp, Jacobi, 1 ms, built from that version's FMUs."""
    out = tmp_path_factory.mktemp("press")
    return {
        v: prepare_scenario("flat-press", out / f"fmi{v}", h=H, duration=T_END, algorithm="jacobi", fmus=f).ssp
        for v, f in ((2, fmus), (3, fmus3))
    }


def _ours(ssp) -> np.ndarray:
    spec = read_system(ssp)
    try:
        with Master(spec, MasterOptions(record=[("Contact", "F")])) as m:
            return m.run().data["Contact.F"]
    finally:
        spec.cleanup()


def _libcosim(ssp, cwd) -> np.ndarray:
    """Contact.F[1..6] at every step, t = 0 .. T_END, from libcosim's own SSP importer (the
    step, start and stop from the archive; the file parameters resolved by the FMUs)."""
    from fmpy import read_model_description
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    here = os.getcwd()
    os.chdir(cwd)
    try:
        ex = CosimExecution.from_ssp_file(str(ssp))
        n = int(round(T_END / H))
        obs = CosimObserver.create_time_series(buffer_size=n + 10)
        ex.add_observer(obs)
        idx = ex.slave_index_from_instance_name("Contact")
        spec = read_system(ssp)
        try:
            md = read_model_description(str(spec.components["Contact"].fmu_path))
        finally:
            spec.cleanup()
        vrs = [next(v.valueReference for v in md.modelVariables if v.name == f"F[{i}]") for i in range(1, 7)]
        for vr in vrs:
            obs.start_time_series(idx, vr, CosimVariableType.REAL)
        assert ex.simulate_until(int(round(T_END * 1e9)))
        cols = []
        for vr in vrs:
            times, steps, values = obs.time_series_real_samples(idx, vr, 0, n + 2)
            cols.append(values)
        assert steps[0] == 0 and times[1] == int(H * 1e9)
        return np.array(cols).T
    finally:
        os.chdir(here)


def test_libcosim_runs_the_ssp_unchanged_and_agrees_with_our_jacobi_master(presses, tmp_path):
    """libcosim extracts the archive and each FMU where it likes; the surface file travels in
    PhantomContact's resources and is found there, whatever the working directory."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    ours = _ours(presses[2])
    theirs = _libcosim(presses[2], elsewhere)
    k = min(len(ours), len(theirs))
    assert k >= int(round(T_END / H))
    assert np.abs(ours[:k, 2]).max() > 1.0  # the probe is pressed in: forces are compared, not zeros
    assert np.abs(theirs[:k] - ours[:k]).max() <= TOL_N


def test_fmi3_builds_give_the_forces_of_the_fmi2_builds(presses):
    two, three = _ours(presses[2]), _ours(presses[3])
    assert two.shape == three.shape and np.abs(two[:, 2]).max() > 1.0
    assert np.abs(three - two).max() <= TOL_N


def _ecos():
    """ecospy (Ecos' Python binding), its libtbb.so.12 from the pip tbb wheel loaded first: the
    wheel puts it in the environment's lib/, which the dynamic loader does not search."""
    import ctypes
    import sys

    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if tbb.is_file():
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    try:
        from ecospy import EcosSimulation
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecospy does not load here: {exc}")
    return EcosSimulation


def test_ecos_runs_the_ssp_with_its_one_named_parameter_set(presses, tmp_path, monkeypatch):
    """Ecos applies the parameter set a run names to every component holding a set of that name:
    every .ssv is named PARAMETER_SET_NAME, so one name applies all three (q0 and the surface
    file among them; with none applied the press never touches). Ecos reads the contact force
    after it has set the new pose into PhantomContact (outputs recomputed on read: direct
    feedthrough), so its F at t_k is ours at t_(k+1); the pose, read from the Panda, is ours at t_k."""
    from cosim.system import PARAMETER_SET_NAME

    EcosSimulation = _ecos()
    monkeypatch.chdir(tmp_path)
    spec = read_system(presses[2])
    try:
        with Master(spec, MasterOptions(record=[("Contact", "F"), ("Panda", "p")])) as m:
            ours = m.run()
    finally:
        spec.cleanup()
    n = int(round(T_END / H))
    rows = []
    for parameter_set in (PARAMETER_SET_NAME, None):
        sim = EcosSimulation(step_size=H, ssp_path=str(presses[2]))
        assert sim.init(parameter_set=parameter_set)
        f, z = [sim.get_real("Contact::F[3]")], [sim.get_real("Panda::p[3]")]
        for _ in range(n):
            sim.step()
            f.append(sim.get_real("Contact::F[3]"))
            z.append(sim.get_real("Panda::p[3]"))
        rows.append((np.array(f), np.array(z)))
    (f, z), (f_none, _) = rows
    assert np.abs(ours.data["Contact.F"][:, 2]).max() > 1.0 and np.abs(f_none).max() == 0.0
    assert np.abs(z - ours.data["Panda.p"][:, 2]).max() <= 1e-12
    assert np.abs(f[:-1] - ours.data["Contact.F"][1:, 2]).max() <= TOL_N
