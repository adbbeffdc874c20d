"""The fixed-step master on the three real FMUs: physics of the flat press against the closed
form, the initial exchange, both algorithms, decimated recording, and an FMU failing mid-run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.master import CosimError, Master, MasterOptions
from cosim.recorder import load_results
from cosim.run import prepare_scenario, run_scenario
from cosim.system import read_system
from robust_core.params import SimParams
from robust_core.robot.panda import load_panda


def _series_force(Kz, k, dz, e):
    # the impedance spring Kz and the tissue k in series, compressed by δz - e (eq. 9 + tissue)
    return Kz * k * (dz - e) / (Kz + k)


@pytest.mark.parametrize("algorithm, e", [("gauss-seidel", 0.0), ("jacobi", 0.0), ("gauss-seidel", 0.006)])
def test_flat_press_steady_force_matches_the_closed_form(fmus, tmp_path, algorithm, e):
    m = run_scenario(
        "flat-press", tmp_path, {"contact.registration_error_m": e}, duration=4.0, algorithm=algorithm, fmus=fmus
    )
    p = SimParams()
    expected = _series_force(200.0, p.contact.tissue_stiffness_N_per_m, 0.040, e)  # Kz, δz of Fig. 8
    assert m["steady_force_N"] == pytest.approx(expected, rel=0.02)
    assert m["status"] == "complete" and m["contact_fraction"] == 1.0
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    for key in (
        "mean_force_N",
        "std_force_N",
        "min_force_N",
        "max_force_N",
        "contact_fraction",
        "path_completed",
        "max_tracking_error_mm",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "steady_force_N",
        "Kz_N_per_m",
        "tissue_stiffness_N_per_m",
        "delta_z_m",
        "registration_error_m",
    ):
        assert key in on_disk
    assert on_disk["Kz_N_per_m"] == 200.0 and on_disk["delta_z_m"] == 0.040


def test_outputs_are_exchanged_before_the_first_step(fmus, tmp_path):
    prep = prepare_scenario("flat-press", tmp_path, h=1e-3, duration=0.5, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec) as m:
            sig = dict(zip(m.signal_names, m.sig))
            T = load_panda(prep.params.tool).fk(prep.q0, "probe")  # Pinocchio, independent of the FMUs
            p = np.array([sig[f"Panda.p[{i}]"] for i in (1, 2, 3)])
            assert np.linalg.norm(p - T[:3, 3]) < 1e-6
            # the reference starts where the probe is (MotionGenerator's θm = q0), not at zero
            p_ref = np.array([sig[f"Motion.p_ref[{i}]"] for i in (1, 2, 3)])
            assert np.linalg.norm(p_ref - T[:3, 3]) < 1e-6
            q_ref = np.array([sig[f"Motion.q_ref[{i}]"] for i in (1, 2, 3, 4)])
            assert np.linalg.norm(q_ref) == pytest.approx(1.0, abs=1e-9)
            # the probe starts approach_height above the surface, so no contact force yet
            assert all(sig[f"Contact.F[{i}]"] == 0.0 for i in range(1, 7))
            # each FMU's inputs are one contiguous block of the signal array: one setReal each
            assert all(len(p.sets) == 1 for p in m._plan)
    finally:
        spec.cleanup()


def test_decimated_recording_is_at_20_hz(fmus, tmp_path):
    run_scenario("flat-press", tmp_path, duration=1.0, fmus=fmus)
    arrays, info = load_results(tmp_path)
    assert np.allclose(np.diff(arrays["t"]), 0.05)
    assert arrays["t"][0] == 0.0 and arrays["t"][-1] == pytest.approx(1.0)
    assert arrays["Panda.p"].shape == (21, 3) and arrays["Motion.done"].dtype == bool
    assert info["status"] == "complete" and info["n_steps"] == 1000
    assert set(info["fmu_sha256"]) == {"MotionGenerator", "PandaImpedance", "PhantomContact"}
    assert {"fmpy", "numpy", "python", "platform"} <= set(info["versions"])


class _FmpyMaster:
    """An independent master for the C kernel's runs: fmpy's own FMU2Slave/FMU3Slave methods
    (lists of names and values, no signal array, no prebuilt calls), one FMI call after another in
    a plain Python loop, in the order the standard's fixed-step masters use (the initial exchange
    in the init order, then Gauss-Seidel or Jacobi steps at t = k h)."""

    def __init__(self, spec, unzip_root) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.spec, self.fmu, self.vr, self.v3, self.out = spec, {}, {}, {}, {}
        for name, comp in spec.components.items():
            md = read_model_description(str(comp.fmu_path))
            v3 = md.fmiVersion.startswith("3")
            cls = FMU3Slave if v3 else FMU2Slave
            f = cls(
                guid=md.guid,
                unzipDirectory=extract(str(comp.fmu_path), unzipdir=str(unzip_root / name)),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=name,
            )
            f.instantiate()
            if not v3:
                f.setupExperiment(startTime=0.0)
            self.fmu[name], self.v3[name] = f, v3
            self.vr[name] = {v.name: v.valueReference for v in md.modelVariables}
            for pname, (kind, value) in comp.parameters.items():
                setter = {
                    "Real": f.setFloat64 if v3 else f.setReal,
                    "Integer": f.setInt32 if v3 else f.setInteger,
                    "Enumeration": f.setInt32 if v3 else f.setInteger,
                    "Boolean": f.setBoolean,
                    "String": f.setString,
                }[kind]
                setter([self.vr[name][pname]], [value])
        self.sources = {name: [sa for a, sa, _, _ in spec.connections if a == name] for name in spec.components}

    def get(self, name, names, kind="Real"):
        f, v3 = self.fmu[name], self.v3[name]
        getter = {"Real": f.getFloat64 if v3 else f.getReal, "Integer": f.getInt32 if v3 else f.getInteger}[kind]
        return getter([self.vr[name][n] for n in names])

    def publish(self, name) -> None:
        self.out.update({(name, n): v for n, v in zip(self.sources[name], self.get(name, self.sources[name]))})

    def set_inputs(self, name, done=None) -> None:
        rows = [(a, sa, sb) for a, sa, b, sb in self.spec.connections if b == name and (done is None or a in done)]
        if rows:
            f = self.fmu[name]
            setter = f.setFloat64 if self.v3[name] else f.setReal
            setter([self.vr[name][sb] for _, _, sb in rows], [self.out[(a, sa)] for a, sa, _ in rows])

    def initialize(self) -> None:
        for name, f in self.fmu.items():
            f.enterInitializationMode(**({"startTime": 0.0} if self.v3[name] else {}))
        done = set()
        for name in self.spec.init_order:
            self.set_inputs(name, done)
            self.fmu[name].exitInitializationMode()
            self.publish(name)
            done.add(name)
        for name in self.spec.loop_order:
            self.publish(name)
        for name in self.spec.loop_order:
            self.set_inputs(name)

    def step(self, k: int, h: float, algorithm: str) -> None:
        order = self.spec.loop_order
        if algorithm == "jacobi":
            for name in order:
                self.set_inputs(name)
            for name in order:
                self.fmu[name].doStep(k * h, h)
            for name in order:
                self.publish(name)
            return
        for name in order:
            self.set_inputs(name)
            self.fmu[name].doStep(k * h, h)
            self.publish(name)

    def close(self) -> None:
        for f in self.fmu.values():
            f.terminate()
            f.freeInstance()


RECORD = {
    "Panda.p": ("Panda", ["p[1]", "p[2]", "p[3]"], "Real"),
    "Contact.F": ("Contact", [f"F[{i}]" for i in range(1, 7)], "Real"),
    "Motion.index": ("Motion", ["index"], "Integer"),
}
"""Recorded in the comparisons: 'Component.variable' -> (component, its scalars, FMI type)."""


def _fmpy_run(spec, unzip_root, n_steps: int, algorithm: str, decim: int):
    """(the :data:`RECORD` samples every ``decim`` steps from t = 0, the connected outputs after
    every step by 'Component.variable') of :class:`_FmpyMaster`."""
    ref = _FmpyMaster(spec, unzip_root)
    samples = {key: [] for key in RECORD}
    outputs = []
    try:
        ref.initialize()
        for k in range(n_steps + 1):
            if k:
                ref.step(k - 1, spec.step_size, algorithm)
            outputs.append({f"{c}.{n}": v for (c, n), v in ref.out.items()})
            if k % decim == 0:
                for key, (comp, names, kind) in RECORD.items():
                    samples[key].append(ref.get(comp, names, kind))
    finally:
        ref.close()
    return {key: np.array(v) for key, v in samples.items()}, outputs


@pytest.mark.parametrize("fmi_version, algorithm", [(2, "gauss-seidel"), (3, "gauss-seidel"), (2, "jacobi")])
def test_the_c_kernel_steps_as_fmpy_called_call_by_call(fmus, tmp_path, fmi_version, algorithm):
    # an independent master (fmpy's methods in a Python loop, written here): the same FMI calls in
    # the same order give the same numbers bit for bit; a decimation that does not divide the run
    # (a short last batch), the probe in contact (forces compared), the path index moving
    prep = prepare_scenario(
        "moving-chest",
        tmp_path,
        h=1e-3,
        duration=0.734,
        fmus=fmus if fmi_version == 2 else None,
        fmi_version=fmi_version,
    )
    spec = read_system(prep.ssp)
    try:
        record = [(k.split(".")[0], k.split(".")[1]) for k in RECORD]
        with Master(spec, MasterOptions(record=record, record_interval_s=0.05, algorithm=algorithm)) as m:
            ours = m.run()
        theirs, _ = _fmpy_run(spec, tmp_path / "ref", 734, algorithm, 50)
    finally:
        spec.cleanup()
    assert ours.n_steps == 734 and len(ours.t) == 15 and np.allclose(ours.t, np.arange(15) * 0.05, rtol=0, atol=1e-12)
    for key in RECORD:
        assert np.array_equal(ours.data[key].reshape(theirs[key].shape), theirs[key]), key
    assert np.any(ours.data["Contact.F"] != 0.0)  # the probe got into contact: the forces are compared


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_the_signal_log_equals_fmpys_outputs_after_every_step(fmus, tmp_path, fmi_version):
    """record_signals (the whole signal array after every step; the C kernel one step per call)
    against the connected outputs the fmpy loop read after each step: bit for bit, and moving."""
    prep = prepare_scenario(
        "flat-press", tmp_path, duration=0.3, fmus=fmus if fmi_version == 2 else None, fmi_version=fmi_version
    )
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions(record=[("Panda", "p")], record_signals=True)) as m:
            r = m.run()
        _, outputs = _fmpy_run(spec, tmp_path / "ref", 300, spec.algorithm, 300)
    finally:
        spec.cleanup()
    theirs = np.array([[out[name] for name in r.signal_names] for out in outputs])
    assert r.signals.shape == theirs.shape == (301, len(r.signal_names)) and np.array_equal(r.signals, theirs)
    assert np.any(theirs[-1] != theirs[0])


def test_every_call_states_its_c_form(fmus, tmp_path):
    """The C kernel takes each call's FMI signature from the call (no guessing from the number of
    arguments): get/set calls carry their value references, count and buffer, steps noSetPrior."""
    from cosim.kernel import KIND_STEP2, KIND_VALUES2

    prep = prepare_scenario("flat-press", tmp_path, duration=0.1, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions()) as m:
            for plan in m._plan:
                assert plan.step.kind == KIND_STEP2 and plan.step.no_set_prior == 1 and plan.step.vr is None
                for call in [s.call for s in plan.sets] + list(plan.gets):
                    assert call.kind == KIND_VALUES2 and call.n == len(call.vr) > 0 and call.buf is not None
    finally:
        spec.cleanup()


def test_the_profiler_times_the_calls_inside_the_kernel_and_steps_as_a_run(fmus, tmp_path):
    """profile_steps runs the same steps as run() (the FMUs end bit for bit where a plain run
    ends) and splits its wall time into doStep, get/set and the timer's own cost."""
    prep = prepare_scenario("flat-press", tmp_path, duration=0.5, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions(algorithm="gauss-seidel")) as m:
            p = m.profile_steps(300)
            profiled, k = m.sig.copy(), m.k
        with Master(spec, MasterOptions(algorithm="gauss-seidel")) as m:
            m.run(0.3)
            plain = m.sig.copy()
    finally:
        spec.cleanup()
    assert k == 300 and np.array_equal(profiled, plain)
    assert set(p) == {"steps", "do_step_s", "exchange_s", "timer_overhead_s", "wall_s"} and p["steps"] == 300
    assert 0 < p["exchange_s"] < p["do_step_s"]  # the Panda's dynamics cost more than copying values
    assert 0 < p["timer_overhead_s"] and p["do_step_s"] + p["exchange_s"] < p["wall_s"]


def test_the_python_kernel_is_refused_and_no_compiler_is_one_clear_error(fmus, tmp_path, monkeypatch):
    from cosim import kernel
    from robust_core import native
    from robust_core.errors import UserError

    prep = prepare_scenario("flat-press", tmp_path, duration=0.1, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with pytest.raises(UserError, match="kernel 'python' no longer exists"):
            Master(spec, MasterOptions(kernel="python"))
        with pytest.raises(UserError, match="must be 'auto' or 'c', got 'fortran'"):
            Master(spec, MasterOptions(kernel="fortran"))
        # a machine without cc or gcc, and no kernel built yet: the error names the compiler
        monkeypatch.setenv("PATH", str(tmp_path / "empty"))
        monkeypatch.setattr(native, "BUILD_DIR", tmp_path / "kernel")
        native.load_library.cache_clear()
        kernel._library.cache_clear()
        try:
            with pytest.raises(UserError, match=r"needs a C compiler \(cc or gcc on PATH\).*step_kernel\.c"):
                Master(spec, MasterOptions())
        finally:
            monkeypatch.undo()
            native.load_library.cache_clear()
            kernel._library.cache_clear()
        assert not (tmp_path / "kernel").exists() or not any((tmp_path / "kernel").iterdir())
    finally:
        spec.cleanup()


def test_an_fmu_failing_mid_run_stops_the_run_and_keeps_the_record(fmus, tmp_path):
    # Without armature, torque limits or rate limit, a stiff rotation about z_U makes the 1 kHz
    # impedance loop unstable on the bare link-7 inertia: the Panda's state diverges (without the
    # joint stops, which would otherwise hold the runaway joint at its limit).
    values = {
        "robot.joint_limits": False,
        "impedance.joint_armature_kg_m2": "0,0,0,0,0,0,0",
        "impedance.torque_limit_Nm": "1e9,1e9,1e9,1e9,1e9,1e9,1e9",
        "impedance.torque_rate_limit_Nm_per_s": 1e15,
        "impedance.Kc": "3000,3000,200,150,10,20000",
    }
    prep = prepare_scenario("flat-press", tmp_path, values, duration=2.0, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions(record=[("Panda", "q"), ("Contact", "F")])) as m:
            with pytest.raises(CosimError, match=r"PandaImpedance \(Panda\).*t = .* s: .*diverged") as info:
                m.run()
    finally:
        spec.cleanup()
    res = info.value.result
    assert res.status == "failed" and 0 < res.n_steps < 2000
    assert len(res.t) == res.n_steps + 1  # every step up to the failure was kept
    assert np.all(np.isfinite(res.data["Panda.q"][:-1]))
    # through run_scenario the partial results reach the disk before the error is raised
    with pytest.raises(CosimError, match="PandaImpedance"):
        run_scenario("flat-press", tmp_path / "run", values, duration=2.0, fmus=fmus)
    arrays, info_json = load_results(tmp_path / "run")
    assert info_json["status"] == "failed" and "diverged" in info_json["error"]
    assert len(arrays["t"]) >= 1


def test_master_rejects_bad_settings(fmus, tmp_path):
    prep = prepare_scenario("flat-press", tmp_path, duration=0.5, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        from robust_core.errors import UserError

        with pytest.raises(UserError, match="algorithm"):
            Master(spec, MasterOptions(algorithm="newton"))
        with pytest.raises(UserError, match=r"communication step h must be > 0 s, got 0\.0"):
            Master(spec, MasterOptions(step_size=0.0))  # not the .ssp's step in disguise
        with pytest.raises(UserError, match="no variable 'nope'"):
            Master(spec, MasterOptions(record=[("Panda", "nope")]))
        # the Panda's torque loop needs whole multiples of its 1 ms period
        with pytest.raises(CosimError, match="whole multiple"):
            with Master(spec, MasterOptions(step_size=1.5e-3)) as m:
                m.run(0.1)
    finally:
        spec.cleanup()


def test_quaternion_outputs_keep_their_hemisphere(fmus, tmp_path):
    """Panda.quat and Motion.q_ref follow their previous value (q . q_prev > 0 at every step):
    the probe points straight down, where w crosses 0, so the w >= 0 form would flip sign
    (checked on the same samples) and an interpolating master would pass a near-zero quaternion."""
    prep = prepare_scenario("flat-press", tmp_path, h=1e-3, duration=3.0, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions(record=[("Panda", "quat"), ("Motion", "q_ref")])) as m:
            r = m.run()
    finally:
        spec.cleanup()
    for key in ("Panda.quat", "Motion.q_ref"):
        q = r.data[key]
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
        assert np.einsum("ij,ij->i", q[1:], q[:-1]).min() > 0.99, key
    q = r.data["Panda.quat"]
    canonical = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    assert (np.einsum("ij,ij->i", canonical[1:], canonical[:-1]) < 0).sum() > 0  # what w >= 0 would do


def test_a_freed_master_leaves_no_dangling_logger_behind(fmus, tmp_path):
    # fmpy.logging's proxy keeps one process-wide logger pointer; a Master that registered its
    # own logger there and was then freed left the next FMU message anywhere in the process to
    # call freed memory (a segfault). Run in a child process so a crash is a failure, not the end
    # of the test session.
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import gc
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from cosim.master import Master
        from cosim.run import prepare_scenario
        from cosim.system import read_system

        fmus = { ({k: str(v) for k, v in fmus.items()})!r}
        prep = prepare_scenario("flat-press", {str(tmp_path)!r}, {{}}, duration=0.01, fmus=fmus)
        spec = read_system(prep.ssp)
        with Master(spec) as m:
            m.run()
        spec.cleanup()
        del m
        gc.collect()
        fmu = fmus["PhantomContact"]
        md = read_model_description(fmu)
        d = extract(fmu, unzipdir={str(tmp_path / "x")!r})
        for _ in range(3):  # a wrong GUID makes the FMU log through fmpy's default callbacks
            bad = FMU2Slave(guid="{{0}}", unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName="bad")
            try:
                bad.instantiate()
            except Exception:
                pass
            bad.freeLibrary()
        print("alive")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "alive" in proc.stdout, proc.stderr[-2000:]
