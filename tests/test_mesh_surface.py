"""A mesh as the skin's height field (robust_core.scene.mesh_surface) against closed forms: the
vertical-ray heights of a tilted plane and of a sphere cap, its deviation bound, and one error
each for an empty mesh, a mesh in mm declared as m, a hole and an overhang in the region."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from robust_core.errors import UserError
from robust_core.scene.mesh_surface import MAX_DEVIATION_M, load_mesh, mesh_height_field, rpy_matrix


def _grid_mesh(f, x0, x1, y0, y1, n=41):
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    X, Y = np.meshgrid(xs, ys)
    V = np.column_stack([X.ravel(), Y.ravel(), f(X, Y).ravel()])
    j, i = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (j * n + i).ravel()
    F = np.concatenate([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    return trimesh.Trimesh(V, F, process=False)


def test_a_tilted_plane_is_exact_and_placed_by_origin_and_rpy(tmp_path):
    plane = lambda x, y: 0.1 * x - 0.05 * y
    _grid_mesh(plane, -100, 100, -100, 100, n=5).export(tmp_path / "p.stl")  # mm
    m = load_mesh(tmp_path / "p.stl", "mm", origin_B_m=(0.5, 0.0, 0.1), rpy_deg=(0.0, 0.0, 90.0))
    hf = mesh_height_field(m, (0.46, -0.04), (0.54, 0.04), 0.01, 0.001)
    x, y = np.random.default_rng(0).uniform([0.46, -0.04], [0.54, 0.04], (200, 2)).T
    # yaw 90 deg: mesh (u, v) -> B (0.5 - v, u): u = y, v = 0.5 - x
    assert np.allclose(hf.height(x, y), 0.1 + 0.1 * y - 0.05 * (0.5 - x), atol=1e-7)  # STL is float32
    assert hf.deviation_m < 1e-7
    assert np.allclose(rpy_matrix((0, 0, 90)) @ [1, 0, 0], [0, 1, 0])


def test_a_sphere_cap_within_its_facets_sagitta():
    r = 0.2
    cap = lambda x, y: np.sqrt(np.maximum(r * r - x * x - y * y, 0.0))
    m = _grid_mesh(cap, -0.08, 0.08, -0.08, 0.08, n=81)  # 2 mm facets
    m.fix_normals()
    hf = mesh_height_field(m, (-0.03, -0.03), (0.03, 0.03), 0.01, 0.001)
    x, y = np.meshgrid(np.linspace(-0.03, 0.03, 31), np.linspace(-0.03, 0.03, 31))
    # the mesh's chords lie under the sphere by at most (2 mm)^2 / (8 r) per facet direction
    sag = 2 * 0.002**2 / (8 * r)
    assert np.max(np.abs(hf.height(x, y) - cap(x, y))) < sag + 1e-7
    assert 0 < hf.deviation_m <= MAX_DEVIATION_M


def test_bad_meshes_are_one_error_each(tmp_path):
    (tmp_path / "empty.stl").write_text("solid empty\nendsolid empty\n")
    with pytest.raises(UserError, match="empty"):
        load_mesh(tmp_path / "empty.stl", "m")
    box = trimesh.creation.box((300.0, 200.0, 100.0))  # mm
    box.export(tmp_path / "box.stl")
    with pytest.raises(UserError, match=r"declared in m but spans 300 m; is it in mm"):
        load_mesh(tmp_path / "box.stl", "m")
    with pytest.raises(UserError, match="no such file"):
        load_mesh(tmp_path / "nope.stl", "mm")
    b = load_mesh(tmp_path / "box.stl", "mm")
    assert mesh_height_field(b, (-0.05, -0.05), (0.05, 0.05), 0.02, 0.001).height(0.0, 0.0) == pytest.approx(0.05)
    ring = trimesh.creation.annulus(r_min=0.02, r_max=0.1, height=0.05)
    with pytest.raises(UserError, match=r"a hole \(no skin\) at"):
        mesh_height_field(ring, (-0.03, -0.03), (0.03, 0.03), 0.01, 0.001)
    ledge = trimesh.creation.box((0.1, 0.2, 0.02))
    ledge.apply_translation((0.05, 0.0, 0.2))
    two = trimesh.util.concatenate([b, ledge])
    with pytest.raises(UserError, match="overhang"):
        mesh_height_field(two, (-0.05, -0.05), (0.05, 0.05), 0.01, 0.001)
    with pytest.raises(UserError, match="runs off the mesh"):
        mesh_height_field(b, (0.1, -0.05), (0.2, 0.05), 0.01, 0.001)


def test_a_coarse_grid_beyond_the_deviation_bound_is_refused():
    r = 0.03  # a tight ridge: bilinear at 5 mm misses it by more than 0.1 mm
    ridge = lambda x, y: np.sqrt(np.maximum(r * r - x * x, 0.0))
    m = _grid_mesh(ridge, -0.025, 0.025, -0.05, 0.05, n=201)
    with pytest.raises(UserError, match=r"deviates from the mesh by .* more than 0.1 mm"):
        mesh_height_field(m, (-0.015, -0.02), (0.015, 0.02), 0.005, 0.005)


@pytest.mark.parametrize("ext", ["stl", "ply", "obj"])
def test_stl_ply_and_obj_give_the_same_skin(tmp_path, ext):
    cap = lambda x, y: 100.0 + 0.2 * x - 0.1 * y + 0.002 * x * y  # mm
    _grid_mesh(cap, -50, 50, -50, 50, n=21).export(tmp_path / f"m.{ext}")
    hf = mesh_height_field(load_mesh(tmp_path / f"m.{ext}", "mm"), (-0.03, -0.03), (0.03, 0.03), 0.01, 0.001)
    x, y = np.meshgrid(np.linspace(-0.03, 0.03, 13), np.linspace(-0.03, 0.03, 13))
    # at the mesh's own vertices (5 mm apart) the height is the formula's
    assert np.allclose(hf.height(x, y), 1e-3 * cap(x * 1e3, y * 1e3), atol=2e-6)


def test_a_mesh_in_m_declared_as_mm_is_named(tmp_path):
    box = trimesh.creation.box((0.3, 0.2, 0.1))
    box.export(tmp_path / "m.stl")
    with pytest.raises(UserError, match=r"spans 0.3 mm in mm; is it in m"):
        load_mesh(tmp_path / "m.stl", "mm")
