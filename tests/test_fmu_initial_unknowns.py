"""Initialization Mode (issue 23, deliverable 2): the initial unknowns are computed from the
inputs and parameters set so far, and their declared ``dependencies`` (ModelStructure
InitialUnknowns, FMI 2.0 2.2.8 / FMI 3.0 2.4.8) are complete, parameters included.

For every FMU and both FMI versions, every known (each input, each parameter, and FMI 3.0's
independent variable time, i.e. the start time) is perturbed alone from a base state in which
it acts, and the initial unknowns are read in Initialization Mode (and again after
exitInitializationMode: the same values, bit for bit):

- an unknown whose dependencies do not list the known does not move (exactly);
- for every output vector listing the known, at least one of its elements moves (the
  declarations are per vector: q[i] lists all of q0, though it reads q0[i] only).

The base states say where each known acts: PhantomContact's face is tilted, 2 mm into a skin
curved in x and y, sliding (friction needs slip) and pressing in (damping needs a penetration
rate), on a body moving at the start time (the offset's period and phase act only then);
Hunt-Crossley's exponent and damping act only with model = Hunt-Crossley; the MotionGenerator
has a path (e_xy and done read it); the Panda's wrench estimate has a tool-model error and
sensor biases to see, and the offset removal off (on, it zeroes the initial estimate whatever
the inputs). At rest (dq = ddq = 0, the first noise draw not yet taken) the sensor noise, its
seed, the armature and the joint friction (Gaz et al.'s model is zero at zero velocity) do not
enter, and the impedance parameters and the reference act only from the first step: all of
them are unlisted, and the test checks that they leave every initial unknown where it was.
FMI 2.0 declares no independent variable (every unknown depends on it implicitly): time is
checked in FMI 3.0 only.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.variables import P_READY, QUAT_READY
from robust_core.scene.phantom import HeightField, write_surface_file

# every test here is slow: 2 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

ALL_FMUS = ("PhantomContact", "PandaImpedance", "MotionGenerator")
BOTH = [pytest.param(v, n, id=f"fmi{v}-{n}") for v in (2, 3) for n in ALL_FMUS]
START_S = 0.2  # s: the base start time (not 0: the body's offset depends on it only then)
TIME_STEP_S = 0.1  # s: the start time's perturbation
CONTACT_Z_M = 0.004  # m: the face centre's height in B, tuned so that part of the tilted face touches
CSV_HEADER = "index,row,x_m,y_m,z_m,qw,qx,qy,qz"


def _skin(path, shift=0.0):
    """Sloped in x and y and concave in x: the deepest point of a tilted face lies inside it,
    between samples, so the sampling decides the largest penetration."""
    x = np.linspace(-0.1, 0.1, 401)
    X, Y = np.meshgrid(x, x)
    write_surface_file(path, HeightField(-0.1, -0.1, 0.0005, 0.0005, 0.02 * X + 0.03 * Y - 20 * X**2 + shift))
    return str(path)


def _tilted(angle_x: float, angle_y: float) -> list[float]:
    """The probe straight down (a half turn about x_B), tilted about x_U and y_U (rad)."""
    from scipy.spatial.transform import Rotation

    q = (Rotation.from_quat([1.0, 0.0, 0.0, 0.0]) * Rotation.from_euler("xy", [angle_x, angle_y])).as_quat()
    return [float(q[3]), float(q[0]), float(q[1]), float(q[2])]  # (w, x, y, z)


def _path(path, dx=0.0):
    """Two poses, the first tilted (its xy frame then sees a change of the actual height too)."""
    poses = [
        ((P_READY[0] + 0.004 + dx, P_READY[1] + 0.002, P_READY[2]), _tilted(0.2, 0.1)),
        ((P_READY[0] + 0.02, P_READY[1], P_READY[2]), QUAT_READY),
    ]
    lines = [CSV_HEADER] + [f"{i},0," + ",".join(f"{v:.12g}" for v in (*p, *q)) for i, (p, q) in enumerate(poses)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _motion(tmp_path) -> str:
    """A body-motion profile that lifts the skin 2 mm by START_S (the built-in sine's amplitude is off)."""
    from robust_core.scene.body_motion import MotionTable, write_motion_file

    return str(write_motion_file(tmp_path / "motion.csv", MotionTable((0.0, 1.0), (0.0, 0.01), False)))


def _base(name, tmp_path) -> tuple[dict, dict]:
    """(base values of the knowns that differ from their starts, perturbed values of those a
    generic step would not move: strings, quantised or thresholded ones)."""
    if name == "PhantomContact":  # part of the face touches: the contact columns can move
        base = {
            "surface_file": _skin(tmp_path / "skin.bin"),
            "p[1]": 0.01,
            "p[2]": -0.005,
            "p[3]": CONTACT_Z_M,
            "v[1]": 0.01,
            "v[2]": 0.005,
            "v[3]": -0.003,
            "w[1]": 0.05,
            "w[2]": 0.03,
            "w[3]": 0.02,
            "amp": 0.004,
            "phase": 0.3,
            "period": 2.0,
            "e_reg": 0.0005,
            **{f"quat[{i + 1}]": x for i, x in enumerate(_tilted(0.2, 0.1))},
        }
        steps = {
            "surface_file": _skin(tmp_path / "skin2.bin", shift=0.001),
            "motion_file": _motion(tmp_path),
            "p[1]": 0.013,
            "p[2]": 0.0,
            "p[3]": CONTACT_Z_M - 0.0005,
            "face_width": 0.05,
            "face_thickness": 0.03,
            "e_reg": 0.0015,
            "amp": 0.005,
            "phase": 0.5,
            "period": 3.0,
        }
        return base, steps
    if name == "MotionGenerator":
        base = {"path_file": _path(tmp_path / "path.csv"), "p[1]": P_READY[0] + 0.001}
        return base, {"path_file": ""}  # no path: done at once
    base = {
        "F_ext[1]": 1.0,
        "F_ext[2]": 2.0,
        "F_ext[3]": 5.0,
        "F_ext[4]": 0.1,
        "F_ext[5]": 0.2,
        "F_ext[6]": 0.05,
        "tool_mass_error": 0.5,
        "tool_com_error[1]": 0.01,
        "tool_com_error[2]": 0.005,
        "tool_com_error[3]": 0.02,
        "force_offset_removed": False,
        "q0[6]": 1.2,  # the flange tilted: a tool-model error along z_F has a lever arm
        # out of the plane of joints 2, 4, 6: in it, the z_U force would not see joint 1's,
        # 3's, 5's, 7's sensor bias nor F_ext along y_B (F_zU_obs)
        "q0[1]": 0.3,
        "q0[3]": 0.4,
        "q0[5]": 0.3,
        **{f"tau_sensor_bias[{i}]": b for i, b in enumerate((0.2, -0.1, 0.15, 0.05, -0.05, 0.1, 0.02), 1)},
    }
    steps = {f"F_ext[{i}]": base[f"F_ext[{i}]"] + (1.0 if i <= 3 else 0.5) for i in range(1, 7)}
    steps.update({f"tool_com_error[{i}]": base[f"tool_com_error[{i}]"] + 0.1 for i in (1, 2, 3)})
    steps.update(
        {
            "force_resolution": 0.3,
            "tau_sensor_resolution": 0.07,
            "plant_step": 0.0005,
            "control_period": 0.002,
            **{f"tau_sensor_bias[{i}]": base[f"tau_sensor_bias[{i}]"] + 0.5 for i in range(1, 8)},
        }
    )
    return base, steps


def _step(v, value):
    """A generic perturbation inside the declared range."""
    if v.type == "Boolean":
        return not value
    if v.type == "Integer":
        hi = float(v.max) if v.max is not None else np.inf
        return value + 1 if value + 1 <= hi else value - 1
    d = 0.2 * abs(value) if value != 0 else 0.01
    if v.name.startswith(("q0[", "quat[")):
        d = 0.05
    new = value + d
    if v.max is not None and new > float(v.max):
        new = value - d
    return new


def _start(v):
    if v.type == "Boolean":
        return str(v.start).lower() == "true"
    if v.type == "Integer":
        return int(v.start)
    if v.type == "String":
        return v.start or ""
    return float(v.start)


def _initial(open_slave, path, values: dict, start_time: float):
    """The initial unknowns (name -> value) in Initialization Mode and after leaving it."""
    s = open_slave(path)
    f = s.fmu
    f.setupExperiment(startTime=start_time)
    setters = {"Real": f.setReal, "Integer": f.setInteger, "Boolean": f.setBoolean, "String": f.setString}
    getters = {"Real": f.getReal, "Integer": f.getInteger, "Boolean": f.getBoolean}
    params = {k: x for k, x in values.items() if s.var[k].causality == "parameter"}
    inputs = {k: x for k, x in values.items() if s.var[k].causality == "input"}
    for k, x in params.items():
        setters[s.var[k].type]([s.vr[k]], [x])
    f.enterInitializationMode()
    for k, x in inputs.items():
        setters[s.var[k].type]([s.vr[k]], [x])
    unknowns = [u.variable for u in s.md.initialUnknowns]

    def read():
        return {u.name: getters[u.type]([u.valueReference])[0] for u in unknowns}

    during = read()
    try:
        f.exitInitializationMode()
    except Exception:
        pytest.fail(f"exitInitializationMode with {values}: {s.errors()}")
    after = read()
    s.free()
    assert during == after, {k: (during[k], after[k]) for k in during if during[k] != after[k]}
    return during


GROUPS = {
    "contact_fraction": "contact",
    "contact_first": "contact",
    "contact_last": "contact",
    "penetration": "contact",
}
"""Outputs checked together for "moves": the face's contact geometry. The column indices and the
fraction (steps of 1/N) move only when a sample crosses the skin, which a perturbation of one
known need not do; the largest penetration moves with each of them (the "does not move" check
stays per output)."""


def _vector(name: str) -> str:
    base = name.split("[")[0]
    return GROUPS.get(base, base)


@pytest.mark.parametrize("version,name", BOTH)
def test_initial_unknowns_move_with_their_listed_knowns_only(fmu_sets, version, name, open_slave, tmp_path):
    path = fmu_sets[version][name]
    md = open_slave(path).md
    base, steps = _base(name, tmp_path)
    knowns = [v for v in md.modelVariables if v.causality in ("input", "parameter")]
    values = {v.name: base.get(v.name, _start(v)) for v in knowns}
    deps = {
        u.variable.name: None if u.dependencies is None else {d.name for d in u.dependencies}
        for u in md.initialUnknowns
    }
    reference = _initial(open_slave, path, values, START_S)
    cases = [
        (v.name, {**values, v.name: steps[v.name] if v.name in steps else _step(v, values[v.name])}, START_S)
        for v in knowns
    ]
    time = next((v.name for v in md.modelVariables if v.causality == "independent"), None)
    if time is not None:  # FMI 3.0: the start time is the independent variable's known value
        cases.append((time, values, START_S + TIME_STEP_S))
    if name == "PhantomContact":  # Hunt-Crossley's own parameters act in its model only
        hc = {**values, "model": 1}
        hc_ref = _initial(open_slave, path, hc, START_S)
    wrong, moved_pairs = [], 0
    for known, changed, t0 in cases:
        ref = reference
        if name == "PhantomContact" and known in ("hc_n", "hc_alpha"):
            changed, ref = {**changed, "model": 1}, hc_ref
        got = _initial(open_slave, path, changed, t0)
        moved = {u for u in got if got[u] != ref[u]}
        for u, d in deps.items():
            listed = d is None or known in d
            if not listed and u in moved:
                wrong.append(f"{u} is declared independent of {known}, but moved {ref[u]!r} -> {got[u]!r}")
        listing = {_vector(u) for u, d in deps.items() if d is None or known in d}
        for vec in sorted(listing):
            if not any(_vector(u) == vec for u in moved):
                wrong.append(f"{vec} lists {known}, which did not move it from the base state")
            else:
                moved_pairs += 1
    assert not wrong, "\n".join(wrong)
    assert moved_pairs > 0
