"""Analysis ≡ co-simulation (issue 11, item 5): the linear analysis and the FMUs model ONE plant.

Tolerances (stated once, here):
- smallest stable armature, FMU bisection vs eigenvalues of the sampled loop: 5 % (the FMU's
  1 ms semi-implicit Euler plant step; with friction, whose explicit damping the Euler step
  distorts most, 3 % at a 62.5 µs plant step);
- z step overshoot vs exp(-π ζ_z/√(1-ζ_z²)) of the analysis's sampled ζ_z: 1 percentage point
  (the other axes couple in a little);
- steady contact force vs the series springs Kz k_t δz/(Kz + k_t): 0.5 %; reported vs true: 0.1 N;
- moving-body force amplitude, co-simulated vs |G(e^{jωT})| A: 3 % without friction, 6 % with
  it (the analysis linearises the Gaz friction at rest; it saturates above ~0.1 rad/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.damping import axis_modes, min_rotor_inertia_for_sampled_stability
from analysis.loop import build_loop, surface_force_gain
from analysis.poses import scan_pose
from analysis.report_data import setting_summary
from cosim.metrics import normal_forces
from cosim.panda_alone import fmu_is_stable, fmu_min_stable_armature, fmu_step_response
from cosim.recorder import load_results
from cosim.run import run_scenario
from cosim.scenarios import flat_pose
from robust_core.params import KC_MOVING, KC_STATIC, SimParams
from robust_core.robot.panda import Q_READY
from robust_core.robot.posture import posture_at, start_posture
from verify.equivalence import overshoot_from_zeta

NAME = "PandaImpedance"


@pytest.mark.parametrize(
    "delay, friction, plant_step, rtol", [(1, 0.0, 1e-3, 0.05), (0, 0.0, 1e-3, 0.05), (1, 1.0, 6.25e-5, 0.03)]
)
def test_smallest_stable_armature_fmu_equals_analysis(fmus, delay, friction, plant_step, rtol):
    p = SimParams().with_values(
        {"robot.torque_delay_ticks": delay, "robot.friction_scale": friction, "impedance.plant_step_s": plant_step}
    )
    fmu = fmu_min_stable_armature(fmus[NAME], p, Q_READY, hi=0.05, tol=1e-4)
    ana = min_rotor_inertia_for_sampled_stability(Q_READY, KC_STATIC, params=p, hi_kg_m2=0.05, tol=1e-4)
    assert 0.005 < ana < 0.03
    assert fmu == pytest.approx(ana, rel=rtol)


def test_the_delay_is_what_needs_the_armature(fmus):
    """Without the one-cycle delay both sides need less than half the rotor inertia."""
    arm = {}
    for delay in (0, 1):
        p = SimParams().with_values({"robot.torque_delay_ticks": delay, "robot.friction_scale": 0.0})
        arm[delay] = min_rotor_inertia_for_sampled_stability(Q_READY, KC_STATIC, params=p, hi_kg_m2=0.05, tol=1e-4)
    assert arm[0] < 0.5 * arm[1]


@pytest.mark.parametrize("friction", [0.0, 1.0])
def test_z_step_overshoot_follows_the_analysis_zeta(fmus, friction):
    p = SimParams().with_values({"robot.friction_scale": friction})
    _, z = fmu_step_response(fmus[NAME], p, Q_READY)
    zeta = axis_modes(build_loop(Q_READY, Kc=KC_STATIC, contact=False, params=p), discrete=True).zeta[2]
    assert abs((z.max() - 1.0) - overshoot_from_zeta(zeta)) < 0.01


def _flat_run(tmp_path, values, duration):
    run_scenario("flat-press", tmp_path, values, duration=duration)
    arrays, _ = load_results(tmp_path)
    data = {k: v for k, v in arrays.items() if "." in k}
    meas, true = normal_forces(data)
    return arrays["t"], meas, true


def _flat_loop(values, Kc, delta_z):
    p = SimParams().with_values(values)
    T = flat_pose()[None]
    q0 = start_posture(p, T).q0_rad
    q = posture_at(p, T, 0, q0)
    return build_loop(q, Kc=Kc, contact=True, delta_z_m=delta_z, e_reg_m=0.0, params=p, q_posture=q0)


def test_steady_force_is_the_series_springs_reported_and_true(tmp_path):
    """The flat press with the full chain (delay, friction, sensor noise): the true steady force is
    Kz k_t δz/(Kz + k_t) and the analysis's Newton equilibrium; the robot's report agrees."""
    p = SimParams()
    t, meas, true = _flat_run(tmp_path, {}, 7.0)
    last = t >= t[-1] - 1.0
    Kz, k_t, dz = p.impedance.Kc[2], p.contact.tissue_stiffness_N_per_m, p.motion.delta_z_m
    springs = Kz * k_t * dz / (Kz + k_t)
    assert np.mean(true[last]) == pytest.approx(springs, rel=0.005)
    assert _flat_loop({}, KC_STATIC, dz).F_eq_N == pytest.approx(np.mean(true[last]), rel=0.005)
    assert abs(np.mean(meas[last]) - np.mean(true[last])) < 0.1


@pytest.mark.parametrize("friction, rtol", [(0.0, 0.03), (1.0, 0.06)])
def test_moving_force_amplitude_cosim_equals_linear_analysis(tmp_path, friction, rtol):
    """The flat phantom moving 25 mm at the paper's 3 s period, the moving settings: the force's
    first harmonic over two periods after the press-in against |G| A of the sampled loop."""
    values = {
        "impedance.Kc": KC_MOVING,
        "motion.delta_z_m": 0.08,
        "contact.motion_amplitude_m": 0.025,
        "contact.motion_period_s": 3.0,
        "robot.friction_scale": friction,
    }
    t, meas, true = _flat_run(tmp_path, values, 12.0)
    w = 2 * math.pi / 3.0
    sel = t >= 6.0
    X = np.column_stack([np.cos(w * t[sel]), np.sin(w * t[sel]), np.ones(sel.sum())])
    c = np.linalg.lstsq(X, true[sel], rcond=None)[0]
    lm = _flat_loop(values, KC_MOVING, 0.08)
    predicted = abs(surface_force_gain(lm, w)) * 0.025
    assert math.hypot(c[0], c[1]) == pytest.approx(predicted, rel=rtol)
    assert c[2] == pytest.approx(lm.F_eq_N, rel=0.01)


@pytest.mark.parametrize("delay", [0, 1])
def test_this_setting_stability_is_the_fmus(fmus, delay):
    """robust analyse's this_setting.margins_contact.closed_loop_stable at a rotor inertia between
    the two delay settings' limits: stable without the delay, unstable with it, as the FMU."""
    p = SimParams().with_values({"robot.torque_delay_ticks": delay, "impedance.joint_armature_kg_m2": "0.018," * 7})
    stable = setting_summary(p)["margins_contact"]["closed_loop_stable"]
    assert stable == (delay == 0)
    assert fmu_is_stable(fmus[NAME], p, scan_pose("neck", p).q_rad) == stable
