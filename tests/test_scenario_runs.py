"""User scenarios co-simulated (real FMUs): the acceptance of issue 22.

- A plane written as an STL mesh and pressed gives the built-in flat press's steady force within
  0.1 %, and both the closed form F = Kz k_t (dz - e) / (Kz + k_t) (metrics.expected_flat_force,
  eq. 9 with tissue compliance) to 0.1 %.
- A half-cylinder of radius 120 mm (analytic height sqrt(r^2 - x^2) checks the mesh's height
  field) scans to the end of its path, in contact throughout, with a mean force within 15 % of
  the flat press's steady force (a curved skin under the same δz and Kz).
- A CSV sampling the built-in sine (10 ms, periodic) gives the moving chest's mean, std, min and
  max force within 2 % of the built-in run with the same camera seed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_scenario_files import half_cylinder_stl

from cosim.run import run_scenario
from cosim.scenarios import SCENARIOS, resolve_scenario, scenario_world
from robust_core.scene.body_motion import sine_table

STATIC = """[overrides]
"impedance.Kc" = [3000.0, 3000.0, 200.0, 150.0, 10.0, 150.0]
"motion.delta_z_m" = 0.040
"planning.g_m" = 0.030
"motion.switch_radius_m" = 0.003
"""


def plane_stl(path, z_m=0.10, extent=((0.35, 0.65), (-0.20, 0.10))):
    import trimesh

    (x0, x1), (y0, y1) = extent
    V = np.array([[x0, y0, z_m], [x1, y0, z_m], [x1, y1, z_m], [x0, y1, z_m]]) * 1e3  # mm
    trimesh.Trimesh(V, [[0, 1, 2], [0, 2, 3]], process=False).export(path)
    return path


@pytest.fixture(scope="module")
def flat(fmus, tmp_path_factory):
    return run_scenario("flat-press", tmp_path_factory.mktemp("flat"), fmus=fmus)


def test_a_plane_as_an_stl_presses_as_the_built_in_plane(fmus, flat, tmp_path):
    plane_stl(tmp_path / "plane.stl")
    (tmp_path / "p.toml").write_text(
        'name = "stl-plane"\nstop = "duration"\nduration_s = 6.0\n[surface]\n'
        'mesh = "plane.stl"\nunits = "mm"\n[region]\npress_B_m = [0.50, -0.05]\n'
        + STATIC
        + '"contact.motion_amplitude_m" = 0.0\n'
    )
    sc = resolve_scenario(tmp_path / "p.toml")
    assert scenario_world(sc).deviation_m < 1e-9  # a plane is exact on any grid
    m = run_scenario(tmp_path / "p.toml", tmp_path / "out", fmus=fmus)
    assert m["press"] and m["scenario"] == "stl-plane"
    assert abs(m["steady_force_N"] - flat["steady_force_N"]) <= 1e-3 * flat["steady_force_N"]
    assert abs(m["steady_force_N"] - m["expected_force_N"]) <= 1e-3 * m["expected_force_N"]
    assert abs(flat["force_error_pct"]) < 0.1


def test_a_half_cylinder_scans_to_the_end_in_contact(fmus, flat, tmp_path):
    half_cylinder_stl(tmp_path / "cyl.stl", radius_mm=120.0)
    corners = "[[0.48, -0.12], [0.48, -0.02], [0.52, -0.02], [0.52, -0.12]]"
    (tmp_path / "c.toml").write_text(
        f'name = "half-cylinder"\n[surface]\nmesh = "cyl.stl"\nunits = "mm"\n'
        f"origin_B_m = [0.50, -0.05, 0.0]\n[region]\ncorners_B_m = {corners}\n" + STATIC
    )
    sc = resolve_scenario(tmp_path / "c.toml")
    w = scenario_world(sc)
    # the height field against the analytic cylinder (the mesh's 1 deg facets: sagitta r (1 - cos 0.5 deg))
    x = np.linspace(0.47, 0.53, 61)
    exact = np.sqrt(0.12**2 - (x - 0.50) ** 2)
    assert (
        np.max(np.abs(w.contact.height(x, np.full_like(x, -0.07)) - exact))
        < 0.12 * (1 - np.cos(np.radians(0.5))) + 1e-6
    )
    assert w.deviation_m < 1e-4
    assert np.allclose(w.limits_B_m[:, 2], np.sqrt(0.12**2 - 0.02**2), atol=2e-5)
    m = run_scenario(sc, tmp_path / "out", fmus=fmus)
    assert m["path_completed"] and m["contact_fraction"] == 1.0, m
    assert abs(m["mean_force_N"] - flat["steady_force_N"]) <= 0.15 * flat["steady_force_N"], (
        m["mean_force_N"],
        flat["steady_force_N"],
    )
    # no anatomy under a user's mesh: no imaging record
    assert not (tmp_path / "out" / "record.npz").exists() and m["warnings"] == []


def test_a_csv_of_the_sine_reproduces_the_moving_chest(fmus, tmp_path):
    built_in = run_scenario("moving-chest", tmp_path / "sine", fmus=fmus)
    p = SCENARIOS["moving-chest"].values
    table = sine_table(p["contact.motion_amplitude_m"], p["contact.motion_period_s"], dt_s=0.01)
    rows = "".join(f"{a!r},{b!r}\n" for a, b in zip(table.t_s, table.dz_m))
    (tmp_path / "breath.csv").write_text("t_s,dz_m\n" + rows)
    text = SCENARIOS["moving-chest"].file and open(SCENARIOS["moving-chest"].file).read()
    head, over = text.split("[body_motion]")[0], text.split("[overrides]")[1]
    text = (
        head.replace('name = "moving-chest"', 'name = "csv-chest"')
        + '[body_motion]\nprofile_csv = "breath.csv"\nperiodic = true\n[overrides]'
        + over
    )
    (tmp_path / "c.toml").write_text(text)
    m = run_scenario(tmp_path / "c.toml", tmp_path / "csv", fmus=fmus)
    assert (tmp_path / "csv" / "motion.csv").exists() and not (tmp_path / "sine" / "motion.csv").exists()
    for k in ("mean_force_N", "std_force_N", "min_force_N", "max_force_N"):
        assert m[k] == pytest.approx(built_in[k], rel=0.02), (k, m[k], built_in[k])
    params = json.loads((tmp_path / "csv" / "params.json").read_text())
    assert params["contact"]["motion_amplitude_m"] == 0.0


def test_a_sweep_resumes_a_scenario_file_only_while_its_content_is_the_same(fmus, tmp_path):
    from cosim.sweep import run_points
    from robust_core.errors import UserError

    text = (
        'name = "press"\nstop = "duration"\nduration_s = 1.0\n[surface]\nplane_z_m = 0.10\n[region]\n'
        "press_B_m = [0.50, -0.05]\n"
    )
    f = tmp_path / "s.toml"
    f.write_text(text)
    points = [{"contact.tissue_stiffness_N_per_m": 600.0}]
    first = run_points(str(f), points, tmp_path / "sw", workers=1, progress=False)
    assert first.n_run == 1 and first.n_failed == 0
    again = run_points(str(f), points, tmp_path / "sw", workers=1, progress=False)  # a resume: nothing to run
    assert again.n_skipped == 1
    f.write_text(text.replace("plane_z_m = 0.10", "plane_z_m = 0.11"))
    with pytest.raises(UserError, match="holds a sweep with scenario_sha256"):
        run_points(str(f), points, tmp_path / "sw", workers=1, progress=False)
