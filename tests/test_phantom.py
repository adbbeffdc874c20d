"""Phantoms: surface file format and round trip, skin geometry, ground-truth labels, scan
regions and the gelatin phantom of Fig. 7 — checked against the geometry, not the code's output."""

import struct

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.scene.phantom import (
    BED_Z_M,
    LABELS,
    MIDLINE_X_M,
    SCAN_REGIONS,
    SURFACE_MAGIC,
    HeightField,
    SurfaceFileError,
    default_phantom,
    gelatin_phantom,
    read_surface_file,
    write_surface_file,
)

PH = default_phantom()


def test_surface_file_layout_is_as_documented(tmp_path):
    z = np.arange(12, dtype=float).reshape(3, 4) * 1e-3  # ny = 3, nx = 4
    f = write_surface_file(tmp_path / "s.hfield", HeightField(0.1, -0.2, 0.002, 0.003, z))
    data = f.read_bytes()
    assert len(SURFACE_MAGIC) == 21 and data.startswith(b"ROBUST-HEIGHTFIELD 1\n")
    nx, ny, x0, y0, dx, dy = struct.unpack_from("<ii4d", data, 21)
    assert (nx, ny, x0, y0, dx, dy) == (4, 3, 0.1, -0.2, 0.002, 0.003)
    heights = struct.unpack_from("<12d", data, 21 + 8 + 32)
    assert heights[1] == pytest.approx(1e-3)  # x fastest: z[j=0, i=1]
    assert heights[4] == pytest.approx(4e-3)  # z[j=1, i=0]
    assert len(data) == 21 + 8 + 32 + 12 * 8


def test_surface_file_round_trip_and_bilinear_is_exact_on_a_plane(tmp_path):
    hf = PH.surface_grid(0.002)
    back = read_surface_file(write_surface_file(tmp_path / "p.hfield", hf))
    np.testing.assert_array_equal(back.z_m, hf.z_m)
    assert (back.x0_m, back.y0_m, back.dx_m, back.dy_m) == (hf.x0_m, hf.y0_m, hf.dx_m, hf.dy_m)
    xs, ys = np.arange(0, 0.1, 0.01), np.arange(0, 0.05, 0.01)
    X, Y = np.meshgrid(xs, ys)
    plane = HeightField(0.0, 0.0, 0.01, 0.01, 0.1 + 0.3 * X - 0.2 * Y)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 0.09, 100), rng.uniform(0, 0.04, 100)
    np.testing.assert_allclose(plane.height(x, y), 0.1 + 0.3 * x - 0.2 * y, atol=1e-14)


def test_bad_surface_files(tmp_path):
    hf = HeightField(0.0, 0.0, 0.001, 0.001, np.zeros((3, 3)))
    good = write_surface_file(tmp_path / "g.hfield", hf).read_bytes()
    cases = {
        "magic.hfield": b"NOT-A-HEIGHTFIELD 1\n" + good[21:],
        "trunc.hfield": good[:-8],
        "short.hfield": good[:30],
        "grid.hfield": SURFACE_MAGIC + struct.pack("<ii4d", 1, 3, 0, 0, 0.001, 0.001) + good[61:],
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(SurfaceFileError, match=name):
            read_surface_file(tmp_path / name)
    nan = bytearray(good)
    nan[-8:] = struct.pack("<d", float("nan"))
    (tmp_path / "nan.hfield").write_bytes(bytes(nan))
    with pytest.raises(UserError, match="nan.hfield.*NaN"):
        read_surface_file(tmp_path / "nan.hfield")
    with pytest.raises(UserError, match="missing.hfield"):
        read_surface_file(tmp_path / "missing.hfield")
    with pytest.raises(UserError, match="finite"):
        write_surface_file(tmp_path / "w.hfield", HeightField(0, 0, 1, 1, np.full((2, 2), np.nan)))
    assert not (tmp_path / "w.hfield").exists()


def test_skin_geometry_is_a_body_not_a_plane():
    # the bed outside the body, the chest wider and higher than the neck, symmetric about the midline
    assert PH.height(0.1, 0.0) == BED_Z_M and PH.height(MIDLINE_X_M, 0.5) == BED_Z_M
    assert PH.height(MIDLINE_X_M, -0.12) > PH.height(MIDLINE_X_M, 0.15) > BED_Z_M + 0.05
    chest_width = np.ptp(np.flatnonzero(PH.height(np.arange(0.2, 0.8, 0.001), -0.12) > BED_Z_M))
    neck_width = np.ptp(np.flatnonzero(PH.height(np.arange(0.2, 0.8, 0.001), 0.15) > BED_Z_M))
    assert chest_width > 1.8 * neck_width
    u = np.linspace(0.0, 0.06, 7)
    np.testing.assert_allclose(PH.height(MIDLINE_X_M + u, 0.1), PH.height(MIDLINE_X_M - u, 0.1), atol=1e-12)
    # not a plane: across the neck region the skin bends by several millimetres
    L = np.array(SCAN_REGIONS["neck"].limits_B_m)
    x = np.linspace(L[0, 0], L[2, 0], 20)
    z = PH.height(x, 0.12)
    chord = np.interp(x, [x[0], x[-1]], [z[0], z[-1]])
    assert np.abs(z - chord).max() > 0.003


def test_normals_are_unit_upward_and_match_the_height_gradient():
    rng = np.random.default_rng(1)
    x = rng.uniform(0.42, 0.58, 200)
    y = rng.uniform(-0.2, 0.18, 200)
    n = PH.normal(x, y)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(n[:, 2] > 0)
    e = 1e-4  # a coarser difference than normal()'s: agreement to first order in e
    hx = (PH.height(x + e, y) - PH.height(x - e, y)) / (2 * e)
    hy = (PH.height(x, y + e) - PH.height(x, y - e)) / (2 * e)
    np.testing.assert_allclose(n[:, 0] / n[:, 2], -hx, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(n[:, 1] / n[:, 2], -hy, rtol=2e-3, atol=2e-3)


def test_labels_from_the_geometry():
    x, y = MIDLINE_X_M - 0.06, -0.15  # over the left upper chest, between ribs and sternum
    h = float(PH.height(x, y))
    pts = np.array([[x, y, h + 0.001], [x, y, h - 0.001], [x, y, BED_Z_M - 0.01]])
    lab = PH.labels(pts)
    assert lab[0] == LABELS["air"] and lab[1] == LABELS["skin"]
    # vessels: centre of the lumen, and just inside the wall, laterally
    for tube, lumen, wall in (
        (PH.tubes[0], "jugular_lumen", "jugular_wall"),
        (PH.tubes[1], "carotid_lumen", "carotid_wall"),
    ):
        yv = 0.12
        xc, zc = tube.centre(np.array(yv), PH.height)
        xw = xc + tube.a_m + tube.wall_m / 2
        lab = PH.labels(np.array([[xc, yv, zc], [xw, yv, zc], [xc + tube.a_m + tube.wall_m + 0.002, yv, zc]]))
        assert lab[0] == LABELS[lumen] and lab[1] == LABELS[wall]
        assert lab[2] not in (LABELS[lumen], LABELS[wall])
        # under the skin by its stated depth, and fully inside the body
        assert float(PH.height(xc, yv)) - zc == pytest.approx(tube.depth_m)
    # the jugular lies lateral to and shallower than the carotid
    jug, car = PH.tubes
    assert jug.x_at_y0_m > car.x_at_y0_m and jug.depth_m < car.depth_m
    # the body moves rigidly: a point and its label travel together
    p = np.array(
        [[PH.tubes[0].centre(np.array(0.1), PH.height)[0], 0.1, PH.tubes[0].centre(np.array(0.1), PH.height)[1]]]
    )
    assert PH.labels(p + [0, 0, 0.025], body_offset_z_m=0.025)[0] == LABELS["jugular_lumen"]
    assert PH.labels(p + [0, 0, 0.025])[0] != LABELS["jugular_lumen"]


def test_scan_regions_lie_on_the_skin_and_form_a_proper_quadrilateral():
    assert set(SCAN_REGIONS) == {"neck", "chest", "clavicle", "sternum"}
    for r in SCAN_REGIONS.values():
        L = np.array(r.limits_B_m)
        assert L.shape == (4, 3)
        np.testing.assert_allclose(L[:, 2], PH.height(L[:, 0], L[:, 1]), atol=1e-12)
        assert np.all(L[:, 2] > BED_Z_M + 0.04)  # on the body, not the bed
        # convex, consistently oriented: the z components of consecutive edge crosses share a sign
        e = np.roll(L[:, :2], -1, axis=0) - L[:, :2]
        cz = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        assert np.all(cz > 0) or np.all(cz < 0)
    # the neck region lies over the jugular
    L = np.array(SCAN_REGIONS["neck"].limits_B_m)
    xj = PH.tubes[0].x_at_y0_m + PH.tubes[0].x_slope * 0.12
    assert L[:, 0].min() < xj < L[:, 0].max()


def test_gelatin_phantom_of_fig7():
    gel = gelatin_phantom()
    assert gel.shafts_xz_m.shape == (20, 2) and gel.diameter_m == 0.005
    sx, sz = gel.shafts_xz_m.T
    assert np.all((sx > gel.x_range_m[0] + 0.005) & (sx < gel.x_range_m[1] - 0.005))
    assert np.all((sz < gel.top_z_m - 0.005) & (sz > gel.top_z_m - gel.size_m[2]))
    d = np.hypot(sx[:, None] - sx[None], sz[:, None] - sz[None]) + np.eye(20)
    assert d.min() > gel.diameter_m  # shafts do not touch
    y = float(np.mean(gel.y_range_m))
    centres = gel.shaft_points_B(y)
    assert np.all(gel.labels(centres) == LABELS["shaft"])
    off = centres + [gel.diameter_m / 2 + 0.0005, 0, 0]
    assert np.all(gel.labels(off) == LABELS["gelatin"])
    assert gel.height(*gel.centre_xy_m) == gel.top_z_m


def test_boussinesq_and_tube_law_against_closed_forms():
    """Newmark's corner factor at m = n = 1 is 0.1752 (the tabulated value, e.g. Das,
    Principles of Foundation Engineering, Table 5.3 [I_3 = 0.1752]); a load much wider than the
    depth carries the full pressure down; the collapsed lumen keeps its wall length and has the
    asked area; the tube law gives alpha = (1 + (sigma - p_v)/K_p)^(-2/3)."""
    from robust_core.scene.phantom import (
        JugularCompliance,
        _ellipse_perimeter,
        boussinesq_rect_stress,
        collapsed_ellipse,
        jugular_area_fraction,
    )

    assert boussinesq_rect_stress(1.0, 0.0, 0.01, 0.0, 0.01, 0.0, 0.0, 0.01) == pytest.approx(0.1752, abs=2e-4)
    assert boussinesq_rect_stress(1000.0, -1, 1, -1, 1, 0.0, 0.0, 0.01) == pytest.approx(1000.0, rel=1e-4)
    a, b = collapsed_ellipse(0.006, 0.0042, 0.3)
    assert np.pi * a * b == pytest.approx(0.3 * np.pi * 0.006 * 0.0042, rel=1e-9)
    assert _ellipse_perimeter(a, b) == pytest.approx(_ellipse_perimeter(0.006, 0.0042), rel=1e-9)
    # the tube law at a pose straight above the jugular, force chosen for a known stress
    ph = PH
    jug = ph.tubes[0]
    y = 0.12
    xc, zc = jug.centre(np.array(y), ph.height)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [float(xc), y, float(zc) + jug.depth_m]
    c = JugularCompliance()
    span = (-0.019, 0.019)
    F = 3.0
    sigma = boussinesq_rect_stress(F / (0.038 * 0.010), -0.019, 0.019, -0.005, 0.005, 0.0, 0.0, jug.depth_m)
    want = max((1 + (sigma - c.venous_pressure_Pa) / c.bending_stiffness_Pa) ** (-2 / 3), c.min_area_fraction)
    assert jugular_area_fraction(ph, T, F, span) == pytest.approx(want, rel=1e-6)
    assert jugular_area_fraction(ph, T, 0.5, span) == 1.0  # below the venous pressure: round


@pytest.mark.parametrize("y_band", [(-0.26, 0.23), (0.06, 0.20), (-0.24, -0.01), (-0.02, 0.07)])
def test_compiled_labels_are_the_numpy_definitions_bit_for_bit(y_band):
    """The compiled labels (and the heights inside them) against the numpy evaluation they replace
    (labels_numpy, phantom.height), on random points of the whole body, neck-only, chest-only and
    the blend between them (the kernel skips the terms whose weight is exactly 0 per batch)."""
    from robust_core.scene._phantom_kernels import height_exact

    rng = np.random.default_rng(7)
    n = 200_000
    x = rng.uniform(0.27, 0.73, n)
    y = rng.uniform(*y_band, n)
    h = PH.height(x, y)
    he = height_exact(x, y, MIDLINE_X_M, BED_Z_M, PH.y_range_m)
    assert np.array_equal(h.view(np.int64), he.view(np.int64))
    assert np.array_equal(h.view(np.int64), PH.height_1d(x, y).view(np.int64))
    p = np.stack([x, y, h - rng.uniform(-0.005, 0.05, n)], axis=-1)
    for ph, off in (
        (PH, 0.0),
        (PH.with_jugular_area(0.3), 0.0),
        (PH, 0.012),
        (PH.with_jugular_area(0.2, [0.64, 0.0, -0.77]), 0.0),
    ):
        q = p + [0.0, 0.0, off]
        fast, ref = ph.labels(q, off), ph.labels_numpy(q, off)
        np.testing.assert_array_equal(fast, ref)
        assert len(np.unique(ref)) >= 5  # the points reach several tissues
    # shapes pass through, as numpy's broadcasting did
    assert PH.labels(p[:12].reshape(3, 4, 3)).shape == (3, 4)
    with pytest.raises(UserError, match="shape"):
        PH.labels(np.zeros((4, 2)))


def test_squeezed_ellipse_keeps_area_and_wall_and_lies_across_the_push():
    """The lumen squeezed along a direction d: its area is the asked fraction (pi a b), its
    perimeter the rest one (Ramanujan's, the wall kept), a round lumen lies exactly across d at
    any fraction (symmetry), a push along the vertical is collapsed_ellipse, and the far side
    along d stays where it was (the support of the ellipse along d, computed from its points)."""
    from robust_core.scene.phantom import _ellipse_perimeter, collapsed_ellipse, squeezed_ellipse

    a0, b0 = 0.006, 0.0042
    for tilt in (0.0, 25.0, 40.0, -60.0):
        t = np.radians(tilt)
        d = np.array([np.sin(t), -np.cos(t)])
        for f in (0.8, 0.3, 0.05):
            a, b, ang, shift = squeezed_ellipse(a0, b0, 0.0, f, d)
            assert a * b == pytest.approx(f * a0 * b0, rel=1e-9)
            assert _ellipse_perimeter(a, b) == pytest.approx(_ellipse_perimeter(a0, b0), rel=1e-9)
            # far side along d: max over the ellipse's points of p . d, before and after
            phi = np.linspace(0, 2 * np.pi, 20001)
            rest = np.stack([a0 * np.cos(phi), b0 * np.sin(phi)])
            c, s_ = np.cos(ang), np.sin(ang)
            new = np.array([[c, -s_], [s_, c]]) @ np.stack([a * np.cos(phi), b * np.sin(phi)]) + shift[:, None]
            assert (new.T @ d).max() == pytest.approx((rest.T @ d).max(), abs=1e-8)
            r = squeezed_ellipse(0.005, 0.005, 0.0, f, d)
            assert np.degrees(abs(((r[2] - t) + np.pi / 2) % np.pi - np.pi / 2)) < 1e-6  # a' across d
    a, b, ang, shift = squeezed_ellipse(a0, b0, 0.0, 0.3, (0.0, -1.0))
    assert (a, b) == pytest.approx(collapsed_ellipse(a0, b0, 0.3), rel=1e-9)
    assert ang == pytest.approx(0.0, abs=1e-12)
    assert shift == pytest.approx([0.0, -(b0 - b)], abs=1e-12)
    with pytest.raises(UserError, match="push direction"):
        PH.with_jugular_area(0.5, [np.nan, 0.0, -1.0])
