"""A body-motion profile travels inside the SSP: libcosim's own SSP importer runs a press on a
breathing plane (a Lujan profile, motion.csv in PhantomContact's resources) from an unrelated
working directory and gives our Jacobi master's forces to 1e-9 N (as tests/test_cosim_standard_tools.py
for the surface file)."""

from __future__ import annotations

import numpy as np
from test_cosim_standard_tools import T_END, TOL_N, H, _libcosim, _ours

from cosim.run import prepare_scenario
from cosim.scenarios import resolve_scenario

SCENARIO = """name = "breathing-plane"
stop = "duration"
duration_s = 2.5
[surface]
plane_z_m = 0.10
[region]
press_B_m = [0.50, -0.05]
[body_motion]
model = "lujan"
b_m = -0.010
n = 1
tau_s = 1.0
[overrides]
"motion.delta_z_m" = 0.040
"""


def test_libcosim_runs_a_breathing_press_from_the_archive_alone(fmus, tmp_path):
    (tmp_path / "s.toml").write_text(SCENARIO)
    prep = prepare_scenario(
        resolve_scenario(tmp_path / "s.toml"), tmp_path / "run", h=H, duration=T_END, algorithm="jacobi", fmus=fmus
    )
    (tmp_path / "run" / "motion.csv").unlink()  # only the archive's copy is left
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    ours, theirs = _ours(prep.ssp), _libcosim(prep.ssp, elsewhere)
    k = min(len(ours), len(theirs))
    assert k >= int(round(T_END / H))
    pressed = np.abs(ours[:k, 2]) > 1.0
    assert pressed.sum() > 500 and np.std(ours[:k, 2][pressed]) > 0.1  # in contact, and the body moves
    assert np.abs(theirs[:k] - ours[:k]).max() <= TOL_N
