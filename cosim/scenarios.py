"""Scenarios: the paper's seven experiments as scenario files shipped in ``cosim/scenario_files/``
(``robust scenarios list``, ``robust scenarios show NAME``), :func:`resolve_scenario` (a built-in
name or a file path: the one function every layer reads a scenario with), and
:func:`scenario_world`, which turns a scenario's surface and region into what a run needs (the
camera's surface, the contact FMU's height field, the planner's limits or the press pose), with
every check of the region (on the surface, a height field there, within the Panda's reach).
The file format is cosim.scenario_file's.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.params import SimParams
from robust_core.scene.body_motion import MotionTable
from robust_core.scene.phantom import SCAN_REGIONS, HeightField

from .scenario_file import (
    FLAT_EXTENT_M,
    FLAT_TOP_Z_M,
    AnatomySpec,
    BodyMotion,
    Scenario,
    ScenarioError,
    SurfaceSpec,
    load_scenario,
    scenario_from_text,
    scenario_to_toml,
)

__all__ = [
    "Scenario",
    "SurfaceSpec",
    "BodyMotion",
    "World",
    "SCENARIOS",
    "BUILTIN_DIR",
    "ScenarioError",
    "resolve_scenario",
    "get_scenario",
    "load_scenario",
    "scenario_from_text",
    "scenario_world",
    "scenario_cloud",
    "FLAT_TOP_Z_M",
    "FLAT_EXTENT_M",
    "flat_surface",
    "flat_pose",
    "press_pose",
    "CAMERA_HEIGHT_M",
    "scenario_to_toml",
    "write_motion_variant",
    "scenario_digest",
    "AnatomySpec",
    "scenario_phantom",
]

BUILTIN_DIR = Path(__file__).with_name("scenario_files")
"""The built-in scenario files (package data)."""
PLANE_SPACING_M = 0.005
"""Grid spacing of a plane's height field (m): a plane is exact at any spacing."""
GRID_MARGIN_M = 0.05
"""The contact and camera height field of a mesh extends this far beyond the checked area (m).
Assumption: more than the probe reaches beyond it (the scans' tracking errors stay under 6 mm,
a tilted face a few mm more), and enough skin around the region for the camera's cloud to give
the planner's normals their g-neighbourhoods at the region's border."""
CAMERA_HEIGHT_M = 0.40
"""A user surface is captured from this far above the region's highest point (m), looking down:
the default capture's working distance (0.39-0.42 m, robust_core.scene.camera)."""


# -- the built-ins and resolving -------------------------------------------------------------------
def _load_builtins() -> dict[str, Scenario]:
    out = {}
    for p in sorted(BUILTIN_DIR.glob("*.toml"), key=lambda q: _BUILTIN_ORDER.get(q.stem, 99)):
        sc = load_scenario(p, source=p.stem)
        if sc.name != p.stem:
            raise ScenarioError([f"{p}: name {sc.name!r} is not the file's name"])
        out[sc.name] = sc
    return out


_BUILTIN_ORDER = {
    n: i
    for i, n in enumerate(
        (
            "static-neck",
            "static-chest",
            "static-clavicle",
            "static-sternum",
            "moving-chest",
            "moving-neck",
            "flat-press",
        )
    )
}
SCENARIOS: dict[str, Scenario] = _load_builtins()
"""The built-in scenarios by name (cosim/scenario_files/NAME.toml)."""


@functools.lru_cache(maxsize=64)
def _load_cached(path: str, mtime_ns: int, size: int) -> Scenario:
    return load_scenario(path)


def resolve_scenario(name_or_path: str | os.PathLike | Scenario) -> Scenario:
    """A built-in scenario by name, or the scenario file at a path (relative to the current
    folder); a Scenario is returned as it is. UserError naming the input when it is neither."""
    if isinstance(name_or_path, Scenario):
        return name_or_path
    s = os.fspath(name_or_path)
    if s in SCENARIOS:
        return SCENARIOS[s]
    p = Path(s)
    if p.is_file():
        st = p.stat()
        return _load_cached(str(p.resolve()), st.st_mtime_ns, st.st_size)
    if p.suffix.lower() == ".toml" or os.sep in s:
        raise UserError(f"scenario file {s}: no such file")
    raise UserError(f"unknown scenario {s!r}: neither a built-in ({', '.join(SCENARIOS)}) nor a scenario file")


get_scenario = resolve_scenario
"""The name it had when only built-in names existed."""


def scenario_digest(sc: Scenario) -> str:
    """SHA-256 of everything a run of ``sc`` reads: the scenario's values (its motion table's
    rows included) and its mesh file's bytes. Equal digests, equal runs: what a resumed sweep or
    ``robust run --resume`` compares, since a file's path says nothing of its content."""
    import hashlib
    import json

    h = hashlib.sha256()
    t = sc.motion.table if sc.motion is not None else None
    h.update(
        json.dumps(
            [
                sc.name,
                sc.description,
                repr(sc.surface_spec),
                sc.overrides,
                sc.duration_s,
                sc.until_done,
                sc.stop_delay_s,
                sc.corners_xy_B_m,
                sc.press_xy_B_m,
                None if t is None else [t.t_s, t.dz_m, t.periodic],
            ],
            default=repr,
        ).encode()
    )
    h.update(repr(sc.anatomy_spec).encode())
    files = ([sc.surface_spec.mesh] if sc.surface_spec.kind == "mesh" else []) + (
        [sc.anatomy_spec.labels_nrrd] if sc.anatomy_spec is not None else []
    )
    for name in files:
        with open(name, "rb") as f:
            for chunk in iter(lambda f=f: f.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


# -- the world a scenario describes ----------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class World:
    """What a run of a scenario needs from its surface and region."""

    surface: Any
    """What the camera renders: anything with ``height(x, y)`` in B (m)."""
    contact: HeightField
    """The contact FMU's skin (its surface file)."""
    limits_B_m: np.ndarray | None
    """(4, 3) the planner's limits; None for a press."""
    press_T: np.ndarray | None
    """(4, 4) the press's one pose; None for a scan."""
    capture_T_B_F: np.ndarray | None
    """Flange pose the camera captures the surface from; None: the default capture."""
    deviation_m: float
    """Largest difference between the contact's height field and the surface it stands for (m)."""


def flat_surface(
    spacing_m: float = PLANE_SPACING_M, z_m: float = FLAT_TOP_Z_M, extent_B_m=FLAT_EXTENT_M
) -> HeightField:
    """A level plane at ``z_m`` over ``extent_B_m`` as a height field (m)."""
    (x0, x1), (y0, y1) = extent_B_m
    nx = int(round((x1 - x0) / spacing_m)) + 1
    ny = int(round((y1 - y0) / spacing_m)) + 1
    return HeightField(x0, y0, spacing_m, spacing_m, np.full((ny, nx), float(z_m)))


def press_pose(surface, x: float, y: float, eps: float = 1e-4) -> np.ndarray:
    """The pose of U on ``surface`` at (x, y): z_U into the body along the inward normal, x_U
    along x_B made orthogonal to it, y_U = z_U x x_U (on a level skin: x_U = x_B, y_U = -y_B)."""
    h = lambda a, b: float(np.asarray(surface.height(np.array([a]), np.array([b])))[0])
    z = h(x, y)
    hx = (h(x + eps, y) - h(x - eps, y)) / (2 * eps)
    hy = (h(x, y + eps) - h(x, y - eps)) / (2 * eps)
    # a level skin's differences are rounding (~1e-13): exactly level, as the pose of a plane is
    hx, hy = (0.0 if abs(hx) < 1e-9 else hx), (0.0 if abs(hy) < 1e-9 else hy)
    n = np.array([-hx, -hy, 1.0]) / math.sqrt(hx * hx + hy * hy + 1.0)
    zU = -n
    xU = np.array([1.0, 0.0, 0.0]) - zU[0] * zU
    xU /= np.linalg.norm(xU)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([xU, np.cross(zU, xU), zU])
    T[:3, 3] = (x, y, z)
    return T


def flat_pose() -> np.ndarray:
    """The flat press's one pose (flat-press.toml): U on the plane at its press_B_m."""
    sc = SCENARIOS["flat-press"]
    return press_pose(flat_surface(), *sc.press_xy_B_m)


@functools.lru_cache(maxsize=2)
def _default_contact() -> HeightField:
    from robust_core.scene.phantom import default_phantom

    return default_phantom().surface_grid(0.001)


def _half_face_m(sc: Scenario) -> float:
    c = SimParams().with_values(sc.values).contact
    return 0.5 * max(c.face_width_m, c.face_thickness_m)


def _builtin_world(sc: Scenario):
    from robust_core.scene.phantom import BED_Z_M, default_phantom

    ph = default_phantom()
    if sc.corners_xy_B_m is None and sc.press_xy_B_m is None:
        return ph, _default_contact(), np.array(SCAN_REGIONS[sc.surface_spec.builtin].limits_B_m), 0.0
    pts = sc.corners_xy_B_m or (sc.press_xy_B_m,)
    for x, y in pts:
        if (
            not (ph.x_range_m[0] <= x <= ph.x_range_m[1] and ph.y_range_m[0] <= y <= ph.y_range_m[1])
            or float(ph.height(x, y)) <= BED_Z_M + 1e-4
        ):
            raise UserError(
                f"scenario {sc.name}: region point ({x * 1e3:.1f}, {y * 1e3:.1f}) mm is off the built-in phantom's body"
            )
    return ph, _default_contact(), None, 0.0


def _plane_world(sc: Scenario):
    s = sc.surface_spec
    hf = flat_surface(PLANE_SPACING_M, s.plane_z_m, s.extent_B_m)
    (x0, x1), (y0, y1) = s.extent_B_m
    for x, y in sc.corners_xy_B_m or (sc.press_xy_B_m,):
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise UserError(
                f"scenario {sc.name}: region point ({x * 1e3:.1f}, {y * 1e3:.1f}) mm is off the plane "
                f"(x {x0 * 1e3:g}..{x1 * 1e3:g} mm, y {y0 * 1e3:g}..{y1 * 1e3:g} mm)"
            )
    return hf, hf, None, 0.0


def _mesh_world(sc: Scenario):
    from robust_core.scene.mesh_surface import load_mesh, mesh_height_field

    s = sc.surface_spec
    mesh = load_mesh(s.mesh, s.units, s.origin_B_m, s.rpy_deg)
    xy = np.array(sc.corners_xy_B_m or (sc.press_xy_B_m,))
    half = _half_face_m(sc)
    mh = mesh_height_field(
        mesh,
        xy.min(axis=0) - half,
        xy.max(axis=0) + half,
        GRID_MARGIN_M,
        s.grid_m,
        name=f"scenario {sc.name}: surface mesh {s.mesh}",
    )
    return mh, mh.grid, None, mh.deviation_m


_WORLDS = {"builtin": _builtin_world, "plane": _plane_world, "mesh": _mesh_world}


def _check_reach(sc: Scenario, points_B: np.ndarray) -> None:
    """Each region point reachable by the probe pointing straight down (IK of eq. 5)."""
    from robust_core.robot.panda import IKError, load_panda

    robot = load_panda()
    for p in points_B:
        T = press_pose(HeightField(p[0] - 1, p[1] - 1, 2.0, 2.0, np.full((2, 2), p[2])), p[0], p[1])
        try:
            robot.ik(T)
        except IKError:
            raise UserError(
                f"scenario {sc.name}: region point ({p[0] * 1e3:.1f}, {p[1] * 1e3:.1f}, "
                f"{p[2] * 1e3:.1f}) mm in B is out of the Panda's reach (no joint angles put the "
                "probe there pointing down)"
            ) from None


def _capture_pose(limits_B: np.ndarray) -> np.ndarray:
    """Flange pose of a capture of a user surface: the camera CAMERA_HEIGHT_M above the region's
    centre and highest point, looking down as the default capture does."""
    from robust_core.geometry.frames import inv_T, make_T
    from robust_core.params import ToolParams

    R_B_C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    c = limits_B.mean(axis=0)
    T_B_C = make_T(R_B_C, (c[0], c[1], float(limits_B[:, 2].max()) + CAMERA_HEIGHT_M))
    return T_B_C @ inv_T(ToolParams().T_F_C)


@functools.lru_cache(maxsize=16)
def scenario_world(sc: Scenario) -> World:
    """The surface, the contact height field, the limits or press pose and the capture pose of
    ``sc``; UserError (naming the scenario) for a region off the surface, a surface that is no
    height field there, or a region out of the Panda's reach."""
    surface, contact, limits, dev = _WORLDS[sc.surface_spec.kind](sc)
    if sc.press:
        T = press_pose(surface, *sc.press_xy_B_m)
        _check_reach(sc, T[None, :3, 3])
        return World(surface, contact, None, T, None, dev)
    if limits is None:
        xy = np.array(sc.corners_xy_B_m)
        limits = np.column_stack([xy, np.asarray(surface.height(xy[:, 0], xy[:, 1]), dtype=float)])
    _check_reach(sc, limits)
    # the built-in phantom: its one default capture covers all its regions
    capture = None if sc.surface_spec.kind == "builtin" else _capture_pose(limits)
    return World(surface, contact, limits, None, capture, dev)


@functools.lru_cache(maxsize=4)
def scenario_phantom(sc: Scenario):
    """The phantom imaging uses for ``sc``: the built-in one for a built-in surface, a
    :class:`robust_core.scene.label_volume.LabelVolumePhantom` for a label volume under the
    scenario's skin; None when the scenario has no anatomy."""
    if sc.surface_spec.kind == "builtin":
        from robust_core.scene.phantom import default_phantom

        return default_phantom()
    if sc.anatomy_spec is None:
        return None
    from robust_core.scene.label_volume import LabelVolumePhantom, load_label_volume

    a = sc.anatomy_spec
    vol = load_label_volume(a.labels_nrrd, dict(a.tissues), units=a.units, origin_B_m=a.origin_B_m, rpy_deg=a.rpy_deg)
    return LabelVolumePhantom(scenario_world(sc).surface, vol)


def scenario_cloud(sc: Scenario, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The camera cloud (B, m) of ``sc``'s surface and its viewpoint: the default capture for a
    built-in region, otherwise a capture from above the region (:data:`CAMERA_HEIGHT_M`)."""
    from robust_core.scene.camera import DepthCamera, capture_default_cloud

    w = scenario_world(sc)
    if w.capture_T_B_F is None:
        return capture_default_cloud(seed=seed)
    cap = DepthCamera().capture(w.surface, w.capture_T_B_F, seed=seed)
    return cap.points_B, cap.viewpoint_B


def write_motion_variant(
    base: str | os.PathLike | Scenario, table: MotionTable, path: str | os.PathLike, name: str | None = None
) -> Path:
    """A scenario file at ``path`` (and its profile, ``path`` with the suffix ``.csv``): ``base``
    with ``table`` as its body motion, the built-in sine switched off. What a falsification over
    the body motion writes for each candidate and its counterexample: ``robust scan --scenario
    PATH`` replays it. Returns ``path``."""
    from robust_core.io.atomic import atomic_write_text
    from robust_core.scene.body_motion import write_profile_csv

    sc = resolve_scenario(base)
    p = Path(path)
    csv = write_profile_csv(p.with_suffix(".csv"), table)
    over = tuple(
        (k, x)
        for k, x in sc.overrides
        if k not in ("contact.motion_amplitude_m", "contact.motion_period_s", "contact.motion_phase_rad")
    )
    from dataclasses import replace

    variant = replace(sc, name=name or sc.name, overrides=over, motion=BodyMotion(table))
    text = scenario_to_toml(variant, profile_csv=csv.name)
    scenario_from_text(text, str(p), base_dir=p.resolve().parent)  # it reads back, or this is a bug here
    atomic_write_text(p, text)
    return p
