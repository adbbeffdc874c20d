"""The end of a scan through the standard (issue 23, deliverable 4): the MotionGenerator, given
the scenario's stop delay (``stop_delay``, set by cosim.system from the StopRule), asks the
master to end the simulation on the step the delay after ``done`` elapses: FMI 3.0
``terminateSimulation`` from fmi3DoStep, FMI 2.0 fmi2Discard from fmi2DoStep with
fmi2GetBooleanStatus(fmi2Terminated) true. Masters that honour it stop there: fmpy's
simulate_fmu, our master, libcosim (FMI 2.0, which its Python binding loads).

Independent truth: the stop delay itself (an FMU without a path is done at t = 0, so it must
stop at t = stop_delay), and the step at which ``done`` became true, read from every step's
record of the run (not from the FMU's own termination logic)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from fmpy import simulate_fmu

from cosim.master import Master, MasterOptions
from cosim.run import prepare_scenario
from cosim.system import read_system

H = 1e-3


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("delay", (0.0, 0.25, 0.3004))
def test_fmpy_stops_the_motion_generator_at_its_stop_delay(fmu_sets, version, delay):
    """No path: done from t = 0, so the simulation ends at round(delay / h) h, not at stop_time."""
    res = simulate_fmu(
        str(fmu_sets[version]["MotionGenerator"]), stop_time=2.0, output_interval=H, start_values={"stop_delay": delay}
    )
    # the request comes at the end of a step: the first step at the soonest (delay 0)
    assert res["time"][-1] == pytest.approx(max(1, round(delay / H)) * H, abs=1e-12)
    assert res["done"].all()


@pytest.mark.parametrize("version", (2, 3))
def test_a_negative_stop_delay_never_ends_the_run(fmu_sets, version):
    res = simulate_fmu(str(fmu_sets[version]["MotionGenerator"]), stop_time=0.5, output_interval=H)
    assert res["time"][-1] == pytest.approx(0.5, abs=1e-12)


@pytest.fixture(scope="module")
def neck(fmu_sets, tmp_path_factory):
    """FMI version -> (the static neck scan's Prepared, Jacobi), the stop delay from the scenario."""
    out = tmp_path_factory.mktemp("neck")
    return {v: prepare_scenario("static-neck", out / f"fmi{v}", algorithm="jacobi", fmus=fmu_sets[v]) for v in (2, 3)}


def _ours(ssp) -> tuple[float, float]:
    """(end time, time done first became true) of our master, recording every step."""
    spec = read_system(ssp)
    try:
        with Master(spec, MasterOptions(record=[("Motion", "done")])) as m:
            r = m.run(stop_time=200.0)  # far beyond the scan: only the FMU's request ends it
    finally:
        spec.cleanup()
    assert r.status == "stopped" and r.error is None
    return r.sim_time_s, float(r.t[np.argmax(r.data["Motion.done"])])


@pytest.mark.parametrize("version", (2, 3))
def test_our_master_stops_the_stop_delay_after_done(neck, version):
    prepared = neck[version]
    end, t_done = _ours(prepared.ssp)
    delay = prepared.scenario.stop_delay_s
    assert delay > 0 and t_done > 1.0  # a real scan: done after the path, not at the start
    assert end == pytest.approx(t_done + delay, abs=0.5 * H)


STATIC = ("static-neck", "static-chest", "static-clavicle", "static-sternum")
"""The scenarios that end when the path is done (until_done)."""


@pytest.mark.slow
@pytest.mark.parametrize("scenario", STATIC)
def test_libcosim_stops_within_one_step_of_our_master(fmu_sets, scenario, tmp_path):
    """libcosim (FMI 2.0; its binding loads no FMI 3.0 FMU) runs the SSP through its own
    importer with a stop time far past the scan; the MotionGenerator's fmi2Discard with
    fmi2Terminated ends it. libcosim reports the end as a failed step (simulate_until returns
    False, its state ERROR): it honours the request by stopping, though it calls it an error."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    prepared = prepare_scenario(scenario, tmp_path / "scan", algorithm="jacobi", fmus=fmu_sets[2])
    assert prepared.scenario.until_done
    ssp = prepared.ssp
    ours, _ = _ours(ssp)
    log_output_level(CosimLogLevel.FATAL)
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        ex = CosimExecution.from_ssp_file(str(ssp))
        finished = ex.simulate_until(int(200e9))
        theirs = ex.status().current_time * 1e-9
    finally:
        os.chdir(here)
    assert not finished  # it did not run to the 200 s it was asked for
    assert abs(theirs - ours) <= H + 1e-9, (theirs, ours)


def test_the_last_step_is_in_the_signal_record(neck):
    """record_signals keeps every step's signals, the one that ended the run included."""
    spec = read_system(neck[2].ssp)
    try:
        with Master(spec, MasterOptions(record=[("Motion", "done")], record_signals=True)) as m:
            r = m.run(stop_time=200.0)
    finally:
        spec.cleanup()
    assert r.status == "stopped" and r.signals.shape[0] == r.n_steps + 1
    assert np.abs(r.signals[-1]).max() > 0 and not np.array_equal(r.signals[-1], r.signals[-2])
