"""Scenario files: the built-ins are files with the paper's numbers, a user file in the issue's
form is read with its relative paths, and each mistake is one clear error naming its line,
before anything is written (exit code 1, never a traceback)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from cosim.scenarios import BUILTIN_DIR, SCENARIOS, ScenarioError, resolve_scenario, scenario_from_text
from robust_cli.main import main
from robust_core.errors import UserError
from robust_core.paper_values import PAPER
from robust_core.params import DELTA_Z_MOVING_M, KC_MOVING, KC_STATIC, SimParams

ISSUE_FORM = """\
name = "my-torso"
description = "half-cylinder torso"
stop = "path-done"
duration_s = 120.0
stop_delay_s = 0.5
[surface]
mesh = "torso.stl"
units = "mm"
origin_B_m = [0.50, -0.05, 0.0]
rpy_deg = [0.0, 0.0, 0.0]
[region]
corners_B_m = [[0.48, -0.10], [0.48, -0.02], [0.52, -0.02], [0.52, -0.10]]
[body_motion]
profile_csv = "breath.csv"
periodic = true
[probe]
face_width_mm = 38.0
[overrides]
"impedance.Kz" = 300.0
"""


def half_cylinder_stl(path, radius_mm=120.0, length_mm=300.0, n_theta=181, n_y=61):
    """An open half-cylinder shell (axis along y, top at z = radius) in mm, as an STL."""
    import trimesh

    th = np.linspace(0.0, np.pi, n_theta)
    ys = np.linspace(-length_mm / 2, length_mm / 2, n_y)
    T, Y = np.meshgrid(th, ys)
    V = np.column_stack([(radius_mm * np.cos(T)).ravel(), Y.ravel(), (radius_mm * np.sin(T)).ravel()])
    j, i = np.meshgrid(np.arange(n_y - 1), np.arange(n_theta - 1), indexing="ij")
    a = (j * n_theta + i).ravel()
    F = np.concatenate(
        [np.column_stack([a, a + n_theta + 1, a + 1]), np.column_stack([a, a + n_theta, a + n_theta + 1])]
    )
    trimesh.Trimesh(V, F, process=False).export(path)
    return path


@pytest.fixture
def torso_dir(tmp_path):
    half_cylinder_stl(tmp_path / "torso.stl")
    t = np.linspace(0, 3.0, 301)
    dz = 0.01 * np.sin(2 * np.pi * t / 3.0)
    dz[-1] = 0.0
    rows = "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), dz.tolist()))
    (tmp_path / "breath.csv").write_text("t_s,dz_m\n" + rows)
    (tmp_path / "s.toml").write_text(ISSUE_FORM)
    return tmp_path


def test_builtins_are_files_with_the_papers_settings():
    assert list(SCENARIOS) == [
        "static-neck",
        "static-chest",
        "static-clavicle",
        "static-sternum",
        "moving-chest",
        "moving-neck",
        "flat-press",
    ]
    assert sorted(p.stem for p in BUILTIN_DIR.glob("*.toml")) == sorted(SCENARIOS)
    for name in ("static-neck", "static-chest", "static-clavicle", "static-sternum"):
        p = SimParams().with_values(SCENARIOS[name].values)
        assert p.impedance.Kc == KC_STATIC and SCENARIOS[name].until_done
        assert SCENARIOS[name].surface_spec.builtin == name.split("-")[1]
    for name in ("moving-chest", "moving-neck"):
        sc = SCENARIOS[name]
        p = SimParams().with_values(sc.values)
        assert p.impedance.Kc == KC_MOVING and p.motion.delta_z_m == DELTA_Z_MOVING_M
        assert p.contact.motion_amplitude_m == PAPER["moving_amplitude_m"].value
        assert p.contact.motion_period_s == PAPER["moving_period_s"].value
        assert sc.duration_s == PAPER["moving_duration_s"].value and not sc.until_done and sc.moving
    fp = SCENARIOS["flat-press"]
    assert fp.surface_spec.kind == "plane" and fp.press and not fp.anatomy


def test_the_issues_form_is_read_with_paths_relative_to_the_file(torso_dir, monkeypatch, tmp_path_factory):
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    sc = resolve_scenario(torso_dir / "s.toml")
    assert sc.name == "my-torso" and sc.until_done and sc.duration_s == 120.0 and sc.stop_delay_s == 0.5
    assert sc.surface_spec.mesh == str((torso_dir / "torso.stl").resolve()) and sc.surface_spec.units == "mm"
    assert sc.motion.table.periodic and sc.motion.table.t_s[-1] == 3.0
    p = SimParams().with_values(sc.values)
    assert p.impedance.Kc[2] == 300.0 and p.contact.face_width_m == pytest.approx(0.038)
    assert sc.source == str((torso_dir / "s.toml").resolve())


def test_show_prints_a_builtin_that_scan_accepts_unchanged(capsys, tmp_path):
    assert main(["scenarios", "show", "flat-press"]) == 0
    text = capsys.readouterr().out
    (tmp_path / "fp.toml").write_text(text)
    a, b = resolve_scenario(tmp_path / "fp.toml"), SCENARIOS["flat-press"]
    assert (a.name, a.surface_spec, a.overrides, a.press_xy_B_m, a.duration_s) == (
        b.name,
        b.surface_spec,
        b.overrides,
        b.press_xy_B_m,
        b.duration_s,
    )
    assert main(["scenarios", "list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in out] == list(SCENARIOS)


def _errors(text, base="."):
    with pytest.raises(ScenarioError) as e:
        scenario_from_text(textwrap.dedent(text), "s.toml", base_dir=base)
    return e.value.errors


def test_each_mistake_is_one_error_naming_its_line(tmp_path):
    errs = _errors("""\
        name = "x"
        colour = "red"
        duration_s = 6.0
        [surface]
        plane_z_m = 0.1
        [region]
        press_B_m = [0.5, -0.05]
        [probe]
        face_width_mm = 38.0
        [overrides]
        "contact.face_width_m" = 0.04
        "contact.nope" = 1
        """)
    assert len(errs) == 3, errs
    assert errs[0].startswith("s.toml:2: colour: unknown key")
    assert any(e.startswith("s.toml:9: probe.face_width_mm: given twice") and "line 11" in e for e in errs)
    assert any(e.startswith('s.toml:12: overrides."contact.nope"') and "unknown parameter" in e for e in errs)
    errs = _errors(
        """\
        name = "x"
        [surface]
        mesh = "missing.stl"
        units = "mm"
        [region]
        corners_B_m = [[0.4, 0.0], [0.4, 0.1]]
        """,
        tmp_path,
    )
    assert errs[0].startswith("s.toml:3: surface.mesh: mesh file") and "does not exist" in errs[0]
    assert errs[1].startswith("s.toml:6: region.corners_B_m: must be four")
    (tmp_path / "b.csv").write_text("t_s,dz_m\n0,0\n1,0.01\n0.5,0\n")
    errs = _errors(
        """\
        name = "x"
        [surface]
        builtin = "neck"
        [body_motion]
        profile_csv = "b.csv"
        """,
        tmp_path,
    )
    assert (
        len(errs) == 1
        and errs[0].startswith("s.toml:5: body_motion.profile_csv:")
        and "not increasing at line 4" in errs[0]
    )


def _scan_fails(capsys, out, scenario, *match):
    rc = main(["scan", "--scenario", str(scenario), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 1, err
    assert err.startswith("robust scan: error:") and "Traceback" not in err, err
    for m in match:
        assert m in err, err
    assert not out.exists() or not any(out.iterdir())  # nothing written
    return err


def test_bad_user_inputs_each_one_clear_error_and_nothing_written(capsys, torso_dir, tmp_path):
    s = torso_dir / "s.toml"
    out = tmp_path / "out"
    (torso_dir / "torso.stl").rename(torso_dir / "gone.stl")
    _scan_fails(capsys, out, s, "s.toml:7: surface.mesh", "does not exist")
    (torso_dir / "gone.stl").rename(torso_dir / "torso.stl")
    s.write_text(ISSUE_FORM.replace('units = "mm"', 'units = "m"'))
    _scan_fails(capsys, out, s, "declared in m but spans 300 m", "mm")
    s.write_text(ISSUE_FORM.replace("[[0.48, -0.10], [0.48, -0.02]", "[[0.68, -0.10], [0.68, -0.02]"))
    _scan_fails(capsys, out, s, "runs off the mesh")
    (torso_dir / "breath.csv").write_text("t_s,dz_m\n0,0\n1,nan\n2,0\n")
    s.write_text(ISSUE_FORM)
    _scan_fails(capsys, out, s, "s.toml:14: body_motion.profile_csv", "line 3 holds NaN")
    s.write_text(ISSUE_FORM.replace("[probe]", 'stop = "often"\n[probe]'))
    _scan_fails(capsys, out, s, "unknown key")
    s.write_text(
        ISSUE_FORM.replace(
            '"impedance.Kz" = 300.0', '"impedance.Kz" = 300.0\n"contact.face_thickness_m" = 0.01'
        ).replace("face_width_mm = 38.0", "face_width_mm = 38.0\nface_thickness_mm = 10.0")
    )
    _scan_fails(capsys, out, s, "probe.face_thickness_mm: given twice")
    _scan_fails(capsys, out, torso_dir / "nope.toml", "scenario file", "no such file")


def test_a_region_out_of_reach_or_off_the_plane_is_named(tmp_path):
    from cosim.scenarios import scenario_world

    far = scenario_from_text(
        'name = "far"\nduration_s = 6.0\n[surface]\nplane_z_m = 0.1\nextent_B_m = [[0.0, 2.0], [-1.0, 1.0]]\n'
        "[region]\npress_B_m = [1.5, 0.0]\n"
    )
    with pytest.raises(UserError, match=r"\(1500\.0, 0\.0, 100\.0\) mm in B is out of the Panda's reach"):
        scenario_world(far)
    off = scenario_from_text(
        'name = "off"\nduration_s = 6.0\n[surface]\nplane_z_m = 0.1\n[region]\npress_B_m = [0.7, 0.0]\n'
    )
    with pytest.raises(UserError, match=r"\(700\.0, 0\.0\) mm is off the plane"):
        scenario_world(off)


def test_a_motion_variant_reads_back_as_its_base_with_the_profile(tmp_path):
    from cosim.scenarios import write_motion_variant
    from robust_core.scene.body_motion import piecewise_linear_table

    table = piecewise_linear_table([0.0, 1.0, 2.5, 4.0], [0.0, 0.012, -0.004, 0.0], max_abs_m=0.025, periodic=True)
    p = write_motion_variant("moving-chest", table, tmp_path / "cand.toml", name="cand-1")
    sc, base = resolve_scenario(p), SCENARIOS["moving-chest"]
    assert sc.name == "cand-1" and sc.motion.table.t_s == table.t_s and sc.motion.table.dz_m == table.dz_m
    assert sc.surface_spec == base.surface_spec and sc.duration_s == base.duration_s
    merged = SimParams().with_values(sc.values)
    assert merged.contact.motion_amplitude_m == 0.0 and merged.impedance.Kc == KC_MOVING
    assert merged.motion.delta_z_m == DELTA_Z_MOVING_M


@pytest.mark.slow
def test_the_my_torso_example_resolves_with_its_generated_mesh_and_anatomy(tmp_path):
    """examples/my_torso: the scenario, its breathing CSV and the files make_torso.py writes,
    copied to a temporary folder; the mesh's height field against the script's own skin formula."""
    import shutil
    import sys
    from pathlib import Path

    from cosim.scenarios import scenario_phantom, scenario_world
    from robust_core.scene.phantom import LABELS

    ex = Path(__file__).resolve().parents[1] / "examples" / "my_torso"
    sys.path.insert(0, str(ex))
    try:
        import make_torso
    finally:
        sys.path.remove(str(ex))
    for f in ("my_torso.toml", "breath.csv"):
        shutil.copy(ex / f, tmp_path / f)
    make_torso.write_torso(tmp_path / "torso.stl")
    make_torso.write_labels(tmp_path / "torso_labels.nrrd")
    sc = resolve_scenario(tmp_path / "my_torso.toml")
    assert dict(sc.anatomy_spec.tissues) == make_torso.LABEL_TABLE and sc.motion.table.periodic
    w = scenario_world(sc)
    x = np.linspace(0.43, 0.46, 7)
    y = np.full_like(x, -0.02)
    exact = 0.03 + 1e-3 * make_torso.skin_height_mm((x - 0.50) * 1e3, (y + 0.05) * 1e3)
    assert np.max(np.abs(w.contact.height(x, y) - exact)) < 1e-4 and w.deviation_m < 1e-4
    ph = scenario_phantom(sc)
    below = np.column_stack([x, y, exact - 0.004])  # 4 mm under the skin: fat (1.5-6 mm)
    assert set(ph.labels(below).tolist()) == {LABELS["fat"]}
