"""PhantomContact through the built FMU against closed forms and hand geometry.

Conventions under test (documented in models/fmu_src/PhantomContact/model.c): N columns at
x_U = -w/2 + k w/(N-1), two rows at y_U = -/+ t/2, each of the 2N samples carrying k/(2N);
the true skin is H = h + o(t) - e; F_normal = -F . z_U.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from scipy.spatial.transform import Rotation

from robust_core.params import ContactParams
from robust_core.scene.phantom import SURFACE_MAGIC, HeightField, write_surface_file

K_DEFAULT = ContactParams().tissue_stiffness_N_per_m
"""The contact FMU's default k (N/m): tests that leave k at its default compare with this."""

R_DOWN = Rotation.from_euler("x", 180, degrees=True)
"""The probe pointing straight down: z_U = -z_B, x_U = x_B."""
H0 = 0.05
"""Height of the flat test skin (m)."""


def _quat_wxyz(rot: Rotation) -> list[float]:
    x, y, z, w = rot.as_quat()
    return [w, x, y, z]


@pytest.fixture
def flat_file(tmp_path):
    hf = HeightField(-0.2, -0.2, 0.01, 0.01, np.full((41, 41), H0))
    return str(write_surface_file(tmp_path / "flat.hf", hf))


class Contact:
    def __init__(self, slave):
        self.s = slave
        self.f = slave.fmu
        self.vr = slave.vr

    def set(self, **values):
        for name, value in values.items():
            if name in ("p", "quat", "v", "w"):
                self.f.setReal([self.vr[f"{name}[{i + 1}]"] for i in range(len(value))], list(value))
            elif self.s.var[name].type == "Integer":
                self.f.setInteger([self.vr[name]], [int(value)])
            elif self.s.var[name].type == "String":
                self.f.setString([self.vr[name]], [value])
            else:
                self.f.setReal([self.vr[name]], [float(value)])

    def F(self) -> np.ndarray:
        return np.array(self.f.getReal([self.vr[f"F[{i}]"] for i in range(1, 7)]))

    def real(self, name) -> float:
        return self.f.getReal([self.vr[name]])[0]

    def integer(self, name) -> int:
        return self.f.getInteger([self.vr[name]])[0]


@pytest.fixture
def contact(fmus, open_slave):
    """contact(**parameters) -> Contact, parameters set right after instantiate (as fmpy does),
    then initialised."""

    def _make(**params):
        c = Contact(open_slave(fmus["PhantomContact"]))
        c.set(**params)
        c.f.setupExperiment(startTime=0.0)
        c.f.enterInitializationMode()
        c.f.exitInitializationMode()
        return c

    return _make


def _fails_with(c_or_slave, call, *args, expect):
    s = c_or_slave.s if isinstance(c_or_slave, Contact) else c_or_slave
    n = len(s.messages)
    with pytest.raises(FMICallException):
        call(*args)
    text = "\n".join(t for st, t in s.messages[n:] if st == 3)
    assert expect in text, text
    return text


# -- parameters ---------------------------------------------------------------------------------


def test_surface_file_starts_empty(fmus):
    """The built-in flat skin by default; the other parameters' starts are the parameter set's
    defaults (test_fmu_common)."""
    with zipfile.ZipFile(fmus["PhantomContact"]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    sv = next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == "surface_file")
    assert next(iter(sv)).get("start") == ""


def test_parameter_set_before_initialisation_is_honoured(contact):
    d = 0.004
    c = contact(k=1000.0, n_samples=5)  # built-in flat skin at z = 0
    c.set(p=[0.0, 0.0, -d], quat=_quat_wxyz(R_DOWN))
    assert c.real("k") == 1000.0
    assert c.F()[2] == pytest.approx(1000.0 * d, rel=1e-12)
    assert c.integer("contact_last") == 4


# -- normal force laws on a flat skin -------------------------------------------------------------


@pytest.mark.parametrize("d", [1e-4, 0.003, 0.02])
def test_kelvin_voigt_static_is_k_d(contact, flat_file, d):
    k = ContactParams().tissue_stiffness_N_per_m
    c = contact(surface_file=flat_file)
    c.set(p=[0.01, -0.02, H0 - d], quat=_quat_wxyz(R_DOWN))
    F = c.F()
    assert F[2] == pytest.approx(k * d, rel=1e-12)
    assert np.allclose(F[[0, 1]], 0.0, atol=1e-12)
    assert np.allclose(F[3:], 0.0, atol=1e-12)  # symmetric pressure: no moment about the centre
    assert c.real("F_normal") == pytest.approx(k * d, rel=1e-12)
    assert c.real("penetration") == pytest.approx(d, rel=1e-9)
    assert c.real("contact_fraction") == 1.0
    assert (c.integer("contact_first"), c.integer("contact_last")) == (0, 15)


def test_kelvin_voigt_damping_term(contact, flat_file):
    k, cd, d, vz = 800.0, 40.0, 0.002, -0.03  # moving down into the skin: ḋ = +0.03 m/s
    c = contact(surface_file=flat_file, k=k, c=cd, mu=0.0)
    c.set(p=[0.0, 0.0, H0 - d], quat=_quat_wxyz(R_DOWN), v=[0.0, 0.0, vz])
    assert c.F()[2] == pytest.approx(k * d + cd * (-vz), rel=1e-12)
    c.set(v=[0.0, 0.0, 0.01])  # withdrawing slowly: less force, still pushing
    assert c.F()[2] == pytest.approx(k * d - cd * 0.01, rel=1e-12)


def test_hunt_crossley_law(contact, flat_file):
    k, n, alpha, d, vz = 2.0e4, 1.5, 0.4, 0.003, -0.05
    c = contact(surface_file=flat_file, model=1, k=k, hc_n=n, hc_alpha=alpha, mu=0.0)
    c.set(p=[0.0, 0.0, H0 - d], quat=_quat_wxyz(R_DOWN))
    assert c.F()[2] == pytest.approx(k * d**n, rel=1e-12)
    c.set(v=[0.0, 0.0, vz])
    assert c.F()[2] == pytest.approx(k * d**n * (1 + alpha * (-vz)), rel=1e-12)


def test_never_pulls(contact, flat_file):
    c = contact(surface_file=flat_file, k=635.0, c=15.0)
    # pulled out fast: k d + c ḋ = 635*0.001 - 15*1 < 0 -> no force, not a negative one
    c.set(p=[0.0, 0.0, H0 - 0.001], quat=_quat_wxyz(R_DOWN), v=[0.0, 0.0, 1.0])
    assert np.all(c.F() == 0.0)
    assert c.real("F_normal") == 0.0
    # Hunt-Crossley likewise (1 + α ḋ < 0)
    c2 = contact(surface_file=flat_file, model=1, hc_alpha=2.0)
    c2.set(p=[0.0, 0.0, H0 - 0.001], quat=_quat_wxyz(R_DOWN), v=[0.0, 0.0, 1.0])
    assert np.all(c2.F() == 0.0)
    # above the skin: nothing, and the penetration is the (negative) gap
    c.set(p=[0.0, 0.0, H0 + 0.004], v=[0.0, 0.0, -0.5])
    assert np.all(c.F() == 0.0)
    assert c.real("penetration") == pytest.approx(-0.004, rel=1e-9)
    assert (c.integer("contact_first"), c.integer("contact_last")) == (-1, -1)
    assert c.real("contact_fraction") == 0.0


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, -1.0), (0.6, 0.8)])
def test_friction_opposes_sliding_with_magnitude_mu_F(contact, flat_file, direction):
    k, mu, d, speed = 635.0, 0.3, 0.005, 0.1  # |v_t| = 100 v_s: tanh = 1 - 3e-87
    c = contact(surface_file=flat_file, k=k, c=0.0, mu=mu)
    v = [speed * direction[0], speed * direction[1], 0.0]
    c.set(p=[0.0, 0.0, H0 - d], quat=_quat_wxyz(R_DOWN), v=v)
    F = c.F()
    assert F[2] == pytest.approx(k * d, rel=1e-12)
    ft = F[:2]
    assert np.linalg.norm(ft) == pytest.approx(mu * k * d, rel=1e-12)
    assert np.dot(ft, direction) == pytest.approx(-np.linalg.norm(ft), rel=1e-12)


def test_friction_is_regularised_at_low_speed(contact, flat_file):
    k, mu, d, vs = 635.0, 0.3, 0.005, 1e-3
    c = contact(surface_file=flat_file, k=k, c=0.0, mu=mu, v_s=vs)
    c.set(p=[0.0, 0.0, H0 - d], quat=_quat_wxyz(R_DOWN), v=[0.5 * vs, 0.0, 0.0])
    assert c.F()[0] == pytest.approx(-mu * k * d * math.tanh(0.5), rel=1e-12)


def test_registration_error_shifts_the_true_skin_down(contact, flat_file):
    k, d, e = K_DEFAULT, 0.006, 0.002
    c = contact(surface_file=flat_file, e_reg=e)
    c.set(p=[0.0, 0.0, H0 - d], quat=_quat_wxyz(R_DOWN))
    assert c.F()[2] == pytest.approx(k * (d - e), rel=1e-12)  # eq. (9): the offset loses e


# -- moving skin ---------------------------------------------------------------------------------


def test_moving_surface_follows_its_sinusoid(contact, flat_file):
    amp, period, phase, k, cd, h = 0.025, 3.0, 0.3, 635.0, 15.0, 1e-3
    z_probe = H0 - 0.03  # deep enough to stay in contact through the whole motion
    c = contact(surface_file=flat_file, amp=amp, period=period, phase=phase, k=k, c=cd, mu=0.0)
    c.set(p=[0.0, 0.0, z_probe], quat=_quat_wxyz(R_DOWN))
    t_all, off_all, F_all = [], [], []
    for n in range(3200):
        c.f.doStep(n * h, h)
        t = (n + 1) * h
        t_all.append(t)
        off_all.append(c.real("surface_offset"))
        F_all.append(c.F()[2])
    t = np.array(t_all)
    w = 2 * np.pi / period
    off = amp * np.sin(w * t + phase)
    assert np.allclose(off_all, off, rtol=0, atol=1e-15)
    # the skin moving up presses harder: F = k (H0 + o - z) + c do/dt
    expect = k * (H0 + off - z_probe) + cd * amp * w * np.cos(w * t + phase)
    assert np.allclose(F_all, expect, rtol=1e-12, atol=1e-12)


# -- geometry ------------------------------------------------------------------------------------


def test_tilted_probe_touches_with_part_of_its_face(contact):
    """Rolled by θ about y_U over the flat skin z = 0: sample k at x_k sits at
    z = p_z + x_k sin θ, so it touches while x_k < δ / sin θ (hand geometry)."""
    N, w, t_face, k = 16, 0.038, 0.010, K_DEFAULT
    delta, theta = 0.002, 0.2
    rot = R_DOWN * Rotation.from_euler("y", theta)
    c = contact(n_samples=N, face_width=w, face_thickness=t_face, mu=0.0, c=0.0)
    c.set(p=[0.0, 0.0, -delta], quat=_quat_wxyz(rot))
    xk = -w / 2 + w * np.arange(N) / (N - 1)
    touching = np.nonzero(xk < delta / math.sin(theta))[0]
    # by hand: 0.002/sin(0.2) = 10.07 mm -> x_k < 10.07 mm -> k <= 11
    assert touching[0] == 0 and touching[-1] == 11
    assert c.integer("contact_first") == 0
    assert c.integer("contact_last") == 11
    assert c.real("contact_fraction") == pytest.approx(12 / 16)
    d = delta - xk * math.sin(theta)
    assert c.real("penetration") == pytest.approx(d.max(), rel=1e-12)
    # force: vertical, sum of (k / 2N) d_k over touching samples of both rows; moment by hand
    fz = k / (2 * N) * d[touching]
    F = c.F()
    assert F[2] == pytest.approx(2 * fz.sum(), rel=1e-12)
    assert np.allclose(F[:2], 0, atol=1e-12)
    # lever arm of column k in B: R s_k = (x_k cos θ, ∓ t/2, x_k sin θ); moment about y_B = -x fz
    assert F[4] == pytest.approx(-2 * np.sum(xk[touching] * math.cos(theta) * fz), rel=1e-12)
    assert F[3] == pytest.approx(0.0, abs=1e-12)  # the two rows cancel about x_B
    # F_normal: the force along -z_U, z_U = (−sin θ ... ) from the rotation itself
    z_U = rot.as_matrix()[:, 2]
    assert c.real("F_normal") == pytest.approx(-np.dot(F[:3], z_U), rel=1e-12)


def test_sloped_skin_pushes_along_its_normal(contact, tmp_path):
    """A plane z = a x + b y + z0 is exact under bilinear interpolation; a face parallel to it,
    pressed d along the inward normal, feels k d along the outward normal and no moment."""
    a, b, z0, k, d = 0.2, -0.1, 0.05, K_DEFAULT, 0.003
    xs = -0.2 + 0.01 * np.arange(41)
    X, Y = np.meshgrid(xs, xs)
    path = write_surface_file(tmp_path / "slope.hf", HeightField(-0.2, -0.2, 0.01, 0.01, a * X + b * Y + z0))
    n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    z_U = -n
    x_U = np.array([1.0, 0.0, a])
    x_U -= x_U.dot(z_U) * z_U
    x_U /= np.linalg.norm(x_U)
    y_U = np.cross(z_U, x_U)
    rot = Rotation.from_matrix(np.column_stack([x_U, y_U, z_U]))
    on_skin = np.array([0.03, 0.02, a * 0.03 + b * 0.02 + z0])
    c = contact(surface_file=str(path), c=0.0, mu=0.0)
    c.set(p=on_skin - d * n, quat=_quat_wxyz(rot))
    F = c.F()
    assert np.allclose(F[:3], k * d * n, rtol=0, atol=1e-12)
    assert np.allclose(F[3:], 0.0, atol=1e-12)
    assert c.real("penetration") == pytest.approx(d, rel=1e-9)
    assert c.real("F_normal") == pytest.approx(k * d, rel=1e-12)


def test_heights_and_normals_match_the_python_reader_of_the_same_file(contact, tmp_path):
    """Bilinear heights of a random grid, read through the penetration of a level face shrunk
    to one point (two samples 1 nm apart, zero thickness): penetration = (H - z) n_z with
    n_z = 1/sqrt(1 + h_x^2 + h_y^2). H from robust_core.scene.phantom.HeightField.height (a second
    implementation), its gradient by central differences of that (exact within a cell)."""
    rng = np.random.default_rng(3)
    hf = HeightField(0.1, -0.1, 0.02, 0.025, 0.05 + 0.002 * rng.standard_normal((9, 11)))
    path = write_surface_file(tmp_path / "rand.hf", hf)
    c = contact(surface_file=str(path), n_samples=2, face_width=1e-9, face_thickness=0.0)
    eps = 1e-6
    for x, y in rng.uniform([0.1, -0.1], [0.3, 0.1], size=(20, 2)):
        z = 0.0
        c.set(p=[x, y, z], quat=_quat_wxyz(R_DOWN))
        h = float(hf.height(x, y))
        hx = float(hf.height(x + eps, y) - hf.height(x - eps, y)) / (2 * eps)
        hy = float(hf.height(x, y + eps) - hf.height(x, y - eps)) / (2 * eps)
        assert c.real("penetration") == pytest.approx((h - z) / math.sqrt(1 + hx * hx + hy * hy), rel=1e-8)


def test_border_is_clamped(contact, tmp_path):
    """Outside the grid the skin keeps its border height and is level there."""
    xs = 0.01 * np.arange(5)
    X, Y = np.meshgrid(xs, xs)
    path = write_surface_file(tmp_path / "ramp.hf", HeightField(0.0, 0.0, 0.01, 0.01, 0.05 + 0.5 * X))
    c = contact(surface_file=str(path), c=0.0, mu=0.0)
    c.set(p=[1.0, 0.02, 0.07 - 0.002], quat=_quat_wxyz(R_DOWN))  # far beyond x = 0.04 (h = 0.07)
    F = c.F()
    assert F[2] == pytest.approx(K_DEFAULT * 0.002, rel=1e-12)
    assert np.allclose(F[:2], 0.0, atol=1e-12)


# -- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name,value,expect",
    [
        ("k", -1.0, "parameter k = -1 is invalid"),
        ("k", float("nan"), "parameter k = nan is invalid"),
        ("c", -0.5, "parameter c = -0.5"),
        ("v_s", 0.0, "parameter v_s = 0"),
        ("period", float("inf"), "parameter period = inf"),
        ("face_width", -0.01, "parameter face_width"),
        ("n_samples", 1, "parameter n_samples = 1 is invalid"),
        ("model", 2, "parameter model = 2 is invalid"),
    ],
)
def test_bad_parameter_is_refused_when_set(fmus, open_slave, name, value, expect):
    c = Contact(open_slave(fmus["PhantomContact"]))
    setter = c.f.setInteger if c.s.var[name].type == "Integer" else c.f.setReal
    _fails_with(c, setter, [c.vr[name]], [value], expect=expect)
    # the previous value stays, and the instance still initialises
    c.f.setupExperiment(startTime=0.0)
    c.f.enterInitializationMode()
    c.f.exitInitializationMode()


def test_non_finite_input_is_refused(contact):
    c = contact()
    _fails_with(c, c.f.setReal, [c.vr["p[3]"]], [float("nan")], expect="input p[3] = nan is invalid: must be finite")
    c.set(quat=[0.0, 0.0, 0.0, 0.0])
    _fails_with(c, c.f.getReal, [c.vr["F[3]"]], expect="input quat")


def _init_fails(fmus, open_slave, surface_file, expect):
    c = Contact(open_slave(fmus["PhantomContact"]))
    c.set(surface_file=str(surface_file))
    c.f.setupExperiment(startTime=0.0)
    c.f.enterInitializationMode()
    text = _fails_with(c, c.f.exitInitializationMode, expect=expect)
    assert str(surface_file) in text


def test_unreadable_surface_file(fmus, open_slave, tmp_path):
    _init_fails(fmus, open_slave, tmp_path / "missing.hf", expect="cannot open for reading")


def test_malformed_surface_files(fmus, open_slave, tmp_path, flat_file):
    good = open(flat_file, "rb").read()
    bad_magic = tmp_path / "magic.hf"
    bad_magic.write_bytes(b"NOT-A-HEIGHTFIELD 1\n\n" + good[21:])
    _init_fails(fmus, open_slave, bad_magic, expect="bad header")
    truncated = tmp_path / "short.hf"
    truncated.write_bytes(good[:-8])
    _init_fails(fmus, open_slave, truncated, expect="file size does not match")
    tiny = tmp_path / "tiny.hf"
    tiny.write_bytes(good[:30])
    _init_fails(fmus, open_slave, tiny, expect="bad header")
    import struct

    grid = tmp_path / "grid.hf"
    grid.write_bytes(SURFACE_MAGIC + struct.pack("<ii4d", 1, 5, 0.0, 0.0, 0.01, 0.01) + bytes(40))
    _init_fails(fmus, open_slave, grid, expect="bad grid nx=1")
    huge = tmp_path / "huge.hf"
    huge.write_bytes(SURFACE_MAGIC + struct.pack("<ii4d", 2**30, 2**30, 0.0, 0.0, 0.01, 0.01))
    _init_fails(fmus, open_slave, huge, expect="larger than")
    nan = tmp_path / "nan.hf"
    arr = bytearray(good)
    arr[-8:] = struct.pack("<d", float("nan"))
    nan.write_bytes(bytes(arr))
    _init_fails(fmus, open_slave, nan, expect="NaN or infinite")
