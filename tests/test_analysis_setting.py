"""The analysis at the run's own setting (what --set changes), against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.poses import scan_pose
from analysis.report_data import setting_summary
from robust_core.params import SimParams
from robust_core.robot.panda import load_panda


def test_own_setting_follows_set_and_matches_series_springs():
    p = SimParams().with_values(
        {
            "impedance.Kz": 100.0,
            "motion.delta_z_m": 0.06,
            "contact.tissue_stiffness_N_per_m": 900.0,
            "robot.friction_scale": 0.0,
        }
    )
    r = setting_summary(p)
    assert r["Kc"][2] == 100.0 and r["delta_z_m"] == 0.06
    closed = 100.0 * 900.0 * 0.06 / (100.0 + 900.0)  # Kz k_t δz / (Kz + k_t), e = 0
    assert r["steady_force_compliant_N"] == pytest.approx(closed, rel=1e-12)
    # the 7-joint robot's own contact equilibrium (Newton on the CasADi loop) agrees with the springs
    assert r["steady_force_full_robot_N"] == pytest.approx(closed, rel=0.02)
    # eq. (8) on a decoupled axis: ζ = 2√K / (2√(K Λ)) = 1/√Λ, whatever K is
    lam = np.diag(
        load_panda(p.tool, p.impedance.joint_armature_kg_m2).cartesian_inertia_probe(scan_pose("neck", p).q_rad)
    )
    np.testing.assert_allclose(r["damping_ratio_decoupled"], 1.0 / np.sqrt(lam), rtol=1e-6)
    m = r["margins_contact"]
    assert m["closed_loop_stable"] and m["phase_margin_deg"] > 45.0
