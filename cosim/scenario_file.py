"""A scenario's data and its file: the dataclasses of a scenario (surface, region, body motion,
anatomy, overrides, stop rule) and their TOML form, read with one error per mistake naming the
file's line, and written back (:func:`scenario_to_toml`). cosim.scenarios holds the built-ins,
resolves names and paths, and turns a scenario into what a run needs.

File format (every key checked; one error per mistake, naming the file's line)::

    name = "my-torso"               # letters, digits, '.', '_', '-'
    description = "half-cylinder torso"
    stop = "path-done"              # or "duration": run exactly duration_s (default: path-done for a
                                    # scan, duration for a press)
    duration_s = 120.0              # with stop = "path-done": the cap (default 120 s)
    stop_delay_s = 0.5              # kept running after the path is done (default 0.5 s)
    [surface]                       # exactly one of mesh, builtin, plane_z_m
    mesh = "torso.stl"              # STL, PLY or OBJ, path relative to this file
    units = "mm"                    # mm or m (required with mesh)
    origin_B_m = [0.45, -0.05, 0.0] # where the mesh's origin lands in the robot base frame B
    rpy_deg = [0.0, 0.0, 0.0]       # fixed-axis roll, pitch, yaw (x, then y, then z)
    grid_mm = 1.0                   # height-field spacing the mesh is sampled at (default 1 mm)
    # builtin = "neck"              # a region of the built-in phantom (neck, chest, clavicle, sternum)
    # plane_z_m = 0.10              # a level plane at this height;
    # extent_B_m = [[0.35, 0.65], [-0.20, 0.10]]   # its x and y ranges (default FLAT_EXTENT_M)
    [region]                        # one of (optional with builtin: the named region's corners):
    corners_B_m = [[0.42, -0.12], [0.42, -0.02], [0.48, -0.02], [0.48, -0.12]]  # z from the surface,
                                    # in the order `robust plan --limits` takes
    # press_B_m = [0.50, -0.05]     # one pose on the surface, pressed and held (no planning)
    [body_motion]                   # optional; omitted = the body is still. One of:
    profile_csv = "breath.csv"      # header t_s,dz_m; t = 0 at the run's start (relative to this file)
    periodic = true                 # repeats the profile over the run (default false)
    # model = "sine"                # amplitude_m, period_s, phase_rad (the paper's moving body)
    # model = "lujan"               # b_m, n, tau_s, phase_rad, z0_m: z(t) = z0 - b cos^{2n}(pi t/tau - phi)
    [probe]                         # shorthand for contact.face_width_m / face_thickness_m;
    face_width_mm = 38.0            # giving both forms is an error
    [overrides]                     # any SimParams key, as --set takes
    "impedance.Kz" = 300.0
    [anatomy]                       # optional: a label volume under the skin, for imaging
    labels_nrrd = "labels.nrrd"     # NRRD, relative to this file (robust_core.scene.label_volume)
    units = "mm"                    # of its space (default: its header's space units, else mm)
    origin_B_m = [0.45, -0.05, 0.0] # its placement (default: the mesh's; zeros for other surfaces)
    rpy_deg = [0.0, 0.0, 0.0]
    [anatomy.tissues]               # label value -> tissue (robust_core.scene.phantom.LABELS names);
    "1" = "fat"                     # 0, if not given, is soft tissue
    "2" = "muscle"

A table profile (a CSV, or a Lujan model sampled) travels to the contact FMU as a motion file
(robust_core.scene.body_motion); the sine is the FMU's built-in motion (contact.motion_*).
Relative paths are resolved against the file's folder when it is read; a Scenario holds them
absolute.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from robust_core.errors import UserError
from robust_core.params import SimParams
from robust_core.scene.body_motion import MotionTable, lujan_table, read_profile_csv
from robust_core.scene.phantom import SCAN_REGIONS

__all__ = [
    "Scenario",
    "SurfaceSpec",
    "AnatomySpec",
    "BodyMotion",
    "ScenarioError",
    "load_scenario",
    "scenario_from_text",
    "scenario_to_toml",
    "FLAT_TOP_Z_M",
    "FLAT_EXTENT_M",
]

FLAT_TOP_Z_M = 0.10
"""Height of the flat phantom's top face in B (m): within the Panda's comfortable reach and
the height range of the default phantom (flat-press.toml's plane_z_m)."""
FLAT_EXTENT_M = ((0.35, 0.65), (-0.20, 0.10))
"""x and y ranges of a plane's top face (m) unless its file gives extent_B_m."""
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


class ScenarioError(UserError):
    """A scenario file with mistakes; ``errors`` holds one line per mistake."""

    def __init__(self, errors: list[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


@dataclass(frozen=True)
class SurfaceSpec:
    """What the skin is: a built-in phantom region, a level plane or a user mesh."""

    kind: str
    """'builtin', 'plane' or 'mesh'."""
    builtin: str = ""
    plane_z_m: float = 0.0
    extent_B_m: tuple[tuple[float, float], tuple[float, float]] = FLAT_EXTENT_M
    mesh: str = ""
    """Absolute path of the mesh file."""
    units: str = "m"
    origin_B_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grid_m: float = 0.001


@dataclass(frozen=True)
class AnatomySpec:
    """A label volume under the skin (robust_core.scene.label_volume)."""

    labels_nrrd: str
    """Absolute path of the NRRD file."""
    tissues: tuple[tuple[int, str], ...]
    units: str | None
    origin_B_m: tuple[float, float, float]
    rpy_deg: tuple[float, float, float]


@dataclass(frozen=True)
class BodyMotion:
    """A body motion that is a table (a CSV or a sampled model); the sine is overrides."""

    table: MotionTable


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    surface_spec: SurfaceSpec
    overrides: tuple[tuple[str, Any], ...]
    duration_s: float
    """Run length (s); for ``until_done`` scenarios the cap."""
    until_done: bool
    stop_delay_s: float = 0.5
    """After the path is done keep running this long (s), so the last pose is logged in contact."""
    corners_xy_B_m: tuple[tuple[float, float], ...] | None = None
    """Four (x, y) limits in B (m), the planner's order; None: the built-in region's, or a press."""
    press_xy_B_m: tuple[float, float] | None = None
    """(x, y) in B (m) of a press: one pose, held."""
    motion: BodyMotion | None = None
    anatomy_spec: AnatomySpec | None = None
    """A label volume under the skin; None: the built-in phantom's anatomy or none."""
    source: str = ""
    """What cosim.scenarios.resolve_scenario takes to find this scenario again: a built-in's name, or
    the absolute path of its file."""
    file: str = field(default="", compare=False)
    """The TOML file it was read from."""

    @property
    def values(self) -> dict[str, Any]:
        return dict(self.overrides)

    @property
    def moving(self) -> bool:
        """The body moves: a motion table, or the built-in sine with an amplitude."""
        return self.motion is not None or dict(self.overrides).get("contact.motion_amplitude_m", 0.0) > 0

    @property
    def press(self) -> bool:
        """One pose pressed and held (no planned path)."""
        return self.press_xy_B_m is not None

    @property
    def surface(self) -> str:
        """The old string of this field (a built-in region's name, 'flat' for a plane, 'mesh'),
        kept for callers not yet moved to the data: use :attr:`anatomy`, :attr:`press`,
        :attr:`analysis_region` or cosim.scenarios.scenario_world instead of comparing it."""
        s = self.surface_spec
        return {"builtin": s.builtin, "plane": "flat", "mesh": "mesh"}[s.kind]

    @property
    def analysis_region(self) -> str:
        """The built-in region whose first pose the loop analysis is evaluated at: this
        scenario's for a built-in surface, otherwise 'neck' (the analysis's default pose)."""
        s = self.surface_spec
        return s.builtin if s.kind == "builtin" else "neck"

    @property
    def anatomy(self) -> bool:
        """The surface has an anatomy under it (imaging can run): the built-in phantom's, or a
        label volume's."""
        return self.surface_spec.kind == "builtin" or self.anatomy_spec is not None


# -- reading ---------------------------------------------------------------------------------------
_TOP = {
    "name",
    "description",
    "stop",
    "duration_s",
    "stop_delay_s",
    "surface",
    "region",
    "body_motion",
    "probe",
    "overrides",
    "anatomy",
}
_ANATOMY = {"labels_nrrd", "units", "origin_B_m", "rpy_deg", "tissues"}
_SURFACE = {
    "mesh": {"mesh", "units", "origin_B_m", "rpy_deg", "grid_mm"},
    "builtin": {"builtin"},
    "plane_z_m": {"plane_z_m", "extent_B_m"},
}
_MOTION = {
    "sine": {"model", "amplitude_m", "period_s", "phase_rad"},
    "lujan": {"model", "b_m", "n", "tau_s", "phase_rad", "z0_m"},
    "csv": {"profile_csv", "periodic"},
}
_PROBE = {"face_width_mm": "contact.face_width_m", "face_thickness_mm": "contact.face_thickness_m"}


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vec(v, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(_num(x) for x in v)


def load_scenario(path: str | os.PathLike, source: str | None = None) -> Scenario:
    """Read and check the scenario file at ``path`` (relative paths in it against its folder)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"scenario file {p}: cannot read it ({getattr(exc, 'strerror', None) or exc})"]) from None
    return scenario_from_text(
        text, str(p), base_dir=p.resolve().parent, source=source if source is not None else str(p.resolve())
    )


def scenario_from_text(
    text: str, name: str = "<scenario>", *, base_dir: str | os.PathLike = ".", source: str = ""
) -> Scenario:
    """Check a scenario file's text; ScenarioError with one line per mistake, each naming the line."""
    from robust_core.io.toml_lines import TomlLines

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{name}: not valid TOML: {exc}"]) from None
    loc = TomlLines(text)
    errors: list[str] = []
    base = Path(base_dir)

    def err(path: tuple[str, ...], message: str) -> None:
        line = loc.line(*path)
        where = f"{name}:{line}" if line else name
        key = ".".join(f'"{k}"' if "." in k else k for k in path)
        errors.append(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    def table(key: str, required: bool = False) -> dict:
        v = doc.get(key)
        if v is None:
            if required:
                err((), f"a [{key}] table is required")
            return {}
        if not isinstance(v, dict):
            err((key,), "must be a table")
            return {}
        return v

    sc_name, description = _read_header(doc, err)

    surface = _read_surface(table("surface", required=True), base, err)
    corners, press = _read_region(table("region"), surface, err)
    motion, motion_over = _read_motion(table("body_motion"), base, err)
    overrides = _read_overrides(table("overrides"), err)
    anatomy = _read_anatomy(table("anatomy"), surface, base, err)
    _merge_probe_and_motion(table("probe"), motion, motion_over, overrides, loc, err)

    stop, duration, delay = _read_stop(doc, press, err)
    if errors:
        raise ScenarioError(errors)
    return Scenario(
        sc_name,
        description,
        surface,
        tuple(overrides.items()),
        float(duration),
        stop == "path-done",
        float(delay),
        corners,
        press,
        motion,
        anatomy,
        source,
        name,
    )


def _read_header(doc: dict, err) -> tuple[str, str]:
    """The top-level keys known, the name and the description ("?" and "" when wrong)."""
    for k in doc:
        if k not in _TOP:
            err((k,), f"unknown key; known: {', '.join(sorted(_TOP))}")
    sc_name = doc.get("name")
    if not (isinstance(sc_name, str) and _NAME.match(sc_name)):
        err(("name",) if "name" in doc else (), "name is required: 1-64 letters, digits, '.', '_' or '-'")
        sc_name = "?"
    description = doc.get("description", "")
    if not isinstance(description, str):
        err(("description",), "must be a string")
        description = ""
    return sc_name, description


def _merge_probe_and_motion(probe: dict, motion, motion_over: dict, overrides: dict, loc, err) -> None:
    """[probe] (mm) and the [body_motion] overrides into ``overrides``, each given once."""
    for k, v in probe.items():
        if k not in _PROBE:
            err(("probe", k), f"unknown key; known: {', '.join(_PROBE)}")
        elif not (_num(v) and v > 0):
            err(("probe", k), f"must be a number > 0 (mm), got {v!r}")
        elif _PROBE[k] in overrides:
            err(
                ("probe", k),
                f'given twice: here and as overrides."{_PROBE[k]}" (line {loc.line("overrides", _PROBE[k])}); keep one',
            )
        else:
            overrides[_PROBE[k]] = float(v) * 1e-3
    for k, v in motion_over.items():
        if k in overrides:
            err(("overrides", k), "also set by [body_motion]; keep one")
        overrides[k] = v
    if motion is not None and overrides.get("contact.motion_amplitude_m", 0.0) != 0.0:
        err(
            ("overrides", "contact.motion_amplitude_m"),
            "a profile body motion replaces the built-in sine; its amplitude must stay 0",
        )


def _read_stop(doc: dict, press, err) -> tuple[str, float, float]:
    """The stop rule, the run length (s) and the stop delay (s), with a press's defaults."""
    stop = doc.get("stop", "duration" if press is not None else "path-done")
    if stop not in ("path-done", "duration"):
        err(("stop",), f"must be 'path-done' or 'duration', got {stop!r}")
        stop = "path-done"
    if "duration_s" in doc:
        duration = doc["duration_s"]
        if not (_num(duration) and duration > 0):
            err(("duration_s",), f"must be a number > 0 (s), got {duration!r}")
            duration = 1.0
    elif stop == "duration":
        err(("stop",) if "stop" in doc else (), 'stop = "duration" (a press\'s default) needs duration_s')
        duration = 1.0
    else:
        duration = 120.0
    delay = doc.get("stop_delay_s", 0.5)
    if not (_num(delay) and delay >= 0):
        err(("stop_delay_s",), f"must be a number >= 0 (s), got {delay!r}")
        delay = 0.5
    return stop, duration, delay


def _read_surface(s: dict, base: Path, err) -> SurfaceSpec:
    kinds = [k for k in _SURFACE if k in s]
    if len(kinds) != 1:
        err(
            ("surface",),
            "give exactly one of mesh, builtin, plane_z_m" + (f" (got {', '.join(kinds)})" if kinds else ""),
        )
        return SurfaceSpec("plane", plane_z_m=FLAT_TOP_Z_M)
    kind = kinds[0]
    for k in s:
        if k not in _SURFACE[kind]:
            err(("surface", k), f"unknown key for a {kind} surface; known: {', '.join(sorted(_SURFACE[kind]))}")
    if kind == "builtin":
        if s["builtin"] not in SCAN_REGIONS:
            err(("surface", "builtin"), f"unknown built-in region {s['builtin']!r}; known: {', '.join(SCAN_REGIONS)}")
            return SurfaceSpec("builtin", builtin="neck")
        return SurfaceSpec("builtin", builtin=s["builtin"])
    if kind == "plane_z_m":
        return _read_plane(s, err)
    return _read_mesh(s, base, err)


def _read_plane(s: dict, err) -> SurfaceSpec:
    """A plane surface's height (m) and extent (m)."""
    z = s["plane_z_m"]
    if not _num(z):
        err(("surface", "plane_z_m"), f"must be a number (m), got {z!r}")
        z = FLAT_TOP_Z_M
    ext = s.get("extent_B_m", [list(r) for r in FLAT_EXTENT_M])
    if not (isinstance(ext, list) and len(ext) == 2 and all(_vec(r, 2) and r[1] > r[0] for r in ext)):
        err(("surface", "extent_B_m"), f"must be [[x_min, x_max], [y_min, y_max]] (m) with min < max, got {ext!r}")
        ext = [list(r) for r in FLAT_EXTENT_M]
    return SurfaceSpec("plane", plane_z_m=float(z), extent_B_m=tuple(tuple(map(float, r)) for r in ext))


def _read_mesh(s: dict, base: Path, err) -> SurfaceSpec:
    """A mesh surface: its file (relative to ``base``), units, pose and sampling grid."""
    mesh = s["mesh"]
    path = ""
    if not (isinstance(mesh, str) and mesh):
        err(("surface", "mesh"), f"must be a file name, got {mesh!r}")
    else:
        p = (base / mesh).resolve()
        if not p.is_file():
            err(("surface", "mesh"), f"mesh file {p} does not exist")
        elif p.suffix.lower() not in (".stl", ".ply", ".obj"):
            err(("surface", "mesh"), f"mesh file {p}: must be .stl, .ply or .obj")
        path = str(p)
    units = s.get("units")
    if units not in ("mm", "m"):
        err(
            ("surface", "units") if "units" in s else ("surface",),
            f'units = "mm" or "m" is required with a mesh, got {units!r}',
        )
        units = "m"
    origin = s.get("origin_B_m", [0.0, 0.0, 0.0])
    if not _vec(origin, 3):
        err(("surface", "origin_B_m"), f"must be [x, y, z] (m), got {origin!r}")
        origin = [0.0, 0.0, 0.0]
    rpy = s.get("rpy_deg", [0.0, 0.0, 0.0])
    if not _vec(rpy, 3):
        err(("surface", "rpy_deg"), f"must be [roll, pitch, yaw] (deg), got {rpy!r}")
        rpy = [0.0, 0.0, 0.0]
    grid = s.get("grid_mm", 1.0)
    if not (_num(grid) and 0.1 <= grid <= 10):
        err(("surface", "grid_mm"), f"must be a number 0.1..10 (mm), got {grid!r}")
        grid = 1.0
    return SurfaceSpec(
        "mesh",
        mesh=path,
        units=units,
        origin_B_m=tuple(map(float, origin)),
        rpy_deg=tuple(map(float, rpy)),
        grid_m=float(grid) * 1e-3,
    )


def _read_region(r: dict, surface: SurfaceSpec, err):
    for k in r:
        if k not in ("corners_B_m", "press_B_m"):
            err(("region", k), "unknown key; known: corners_B_m, press_B_m")
    given = [k for k in ("corners_B_m", "press_B_m") if k in r]
    if len(given) > 1:
        err(("region", "press_B_m"), "give corners_B_m (a scan) or press_B_m (a press), not both")
        return None, None
    if not given:
        if surface.kind != "builtin":
            err(
                ("region",) if r else (),
                "a [region] with corners_B_m or press_B_m is required (only a builtin surface has its own)",
            )
        return None, None
    v = r[given[0]]
    if given[0] == "press_B_m":
        if not _vec(v, 2):
            err(("region", "press_B_m"), f"must be [x, y] (m), got {v!r}")
            return None, None
        return None, (float(v[0]), float(v[1]))
    if not (isinstance(v, list) and len(v) == 4 and all(_vec(c, 2) for c in v)):
        err(("region", "corners_B_m"), f"must be four [x, y] corners (m), got {v!r}")
        return None, None
    return tuple((float(a), float(b)) for a, b in v), None


def _read_anatomy(a: dict, surface: SurfaceSpec, base: Path, err) -> AnatomySpec | None:
    from robust_core.scene.phantom import LABELS

    if not a:
        return None
    for k in a:
        if k not in _ANATOMY:
            err(("anatomy", k), f"unknown key; known: {', '.join(sorted(_ANATOMY))}")
    if surface.kind == "builtin":
        err(("anatomy",), "a builtin surface has the built-in anatomy; a label volume needs a mesh or a plane")
    f = a.get("labels_nrrd")
    path = ""
    if not (isinstance(f, str) and f):
        err(("anatomy", "labels_nrrd") if "labels_nrrd" in a else ("anatomy",), 'labels_nrrd = "FILE.nrrd" is required')
    else:
        q = (base / f).resolve()
        if not q.is_file():
            err(("anatomy", "labels_nrrd"), f"label volume {q} does not exist")
        path = str(q)
    units = a.get("units")
    if units is not None and units not in ("mm", "m"):
        err(("anatomy", "units"), f'must be "mm" or "m", got {units!r}')
    mesh = surface.kind == "mesh"
    origin = a.get("origin_B_m", list(surface.origin_B_m) if mesh else [0.0, 0.0, 0.0])
    if not _vec(origin, 3):
        err(("anatomy", "origin_B_m"), f"must be [x, y, z] (m), got {origin!r}")
        origin = [0.0, 0.0, 0.0]
    rpy = a.get("rpy_deg", list(surface.rpy_deg) if mesh else [0.0, 0.0, 0.0])
    if not _vec(rpy, 3):
        err(("anatomy", "rpy_deg"), f"must be [roll, pitch, yaw] (deg), got {rpy!r}")
        rpy = [0.0, 0.0, 0.0]
    tissues = []
    t = a.get("tissues", {})
    if not (isinstance(t, dict) and t):
        err(
            ("anatomy", "tissues") if "tissues" in a else ("anatomy",),
            "an [anatomy.tissues] table (label value -> tissue) is required",
        )
    else:
        for k, name in t.items():
            if not (k.isdigit() and 0 <= int(k) <= 65535):
                err(("anatomy", "tissues", k), "label values are whole numbers 0..65535")
            elif name not in LABELS:
                err(("anatomy", "tissues", k), f"unknown tissue {name!r}; known: {', '.join(LABELS)}")
            else:
                tissues.append((int(k), name))
    return AnatomySpec(path, tuple(tissues), units, tuple(map(float, origin)), tuple(map(float, rpy)))


def _read_motion(m: dict, base: Path, err) -> tuple[BodyMotion | None, dict[str, Any]]:
    if not m:
        return None, {}
    kind = "csv" if "profile_csv" in m else m.get("model")
    if kind not in _MOTION or (kind == "csv" and "model" in m):
        err(("body_motion",), 'give profile_csv = "FILE", or model = "sine" or "lujan"')
        return None, {}
    for k in m:
        if k not in _MOTION[kind]:
            err(("body_motion", k), f"unknown key for this body motion; known: {', '.join(sorted(_MOTION[kind]))}")
    if kind == "csv":
        periodic = m.get("periodic", False)
        if not isinstance(periodic, bool):
            err(("body_motion", "periodic"), f"must be true or false, got {periodic!r}")
            return None, {}
        f = m["profile_csv"]
        if not (isinstance(f, str) and f):
            err(("body_motion", "profile_csv"), f"must be a file name, got {f!r}")
            return None, {}
        try:
            return BodyMotion(read_profile_csv((base / f).resolve(), periodic)), {}
        except UserError as exc:
            err(("body_motion", "profile_csv"), str(exc))
            return None, {}
    if kind == "sine":
        out = {}
        for k, key, cond in (
            ("amplitude_m", "contact.motion_amplitude_m", lambda v: v >= 0),
            ("period_s", "contact.motion_period_s", lambda v: v > 0),
            ("phase_rad", "contact.motion_phase_rad", lambda v: True),
        ):
            if k in m:
                if not (_num(m[k]) and cond(m[k])):
                    err(("body_motion", k), f"must be a number{' > 0' if k == 'period_s' else ''}, got {m[k]!r}")
                else:
                    out[key] = float(m[k])
            elif k != "phase_rad":
                err(("body_motion",), f'model = "sine" needs {k}')
        return None, out
    missing = [k for k in ("b_m", "n", "tau_s") if k not in m]
    if missing:
        err(("body_motion",), f'model = "lujan" needs {", ".join(missing)}')
        return None, {}
    try:
        return BodyMotion(lujan_table(m["b_m"], m["n"], m["tau_s"], m.get("phase_rad", 0.0), m.get("z0_m", 0.0))), {}
    except UserError as exc:
        err(("body_motion",), str(exc))
        return None, {}


def _read_overrides(o: dict, err) -> dict[str, Any]:
    out: dict[str, Any] = {}
    base = SimParams()
    try:  # all at once (a parameter set's check costs ~1 ms); one by one only to name the bad ones
        base.with_values(dict(o))
        bad = False
    except UserError:
        bad = True
    for k, v in o.items():
        if bad:
            try:
                base.with_values({k: v})
            except UserError as exc:
                err(("overrides", k), str(exc))
                continue
        out[k] = tuple(v) if isinstance(v, list) else v  # hashable: a Scenario keys the caches
    return out


# -- writing ---------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes are TOML's
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def scenario_to_toml(sc: Scenario, profile_csv: str | None = None) -> str:
    """``sc`` as a scenario file's text (every value explicit, a mesh by its absolute path; the
    probe shorthand folded into the overrides). A table body motion needs ``profile_csv``, the
    name of the CSV (relative to where the text is saved) that holds it."""
    v = _toml_value
    s = sc.surface_spec
    out = [
        f"name = {v(sc.name)}",
        f"description = {v(sc.description)}",
        f"stop = {v('path-done' if sc.until_done else 'duration')}",
        f"duration_s = {v(sc.duration_s)}",
        f"stop_delay_s = {v(sc.stop_delay_s)}",
        "[surface]",
    ]
    if s.kind == "builtin":
        out.append(f"builtin = {v(s.builtin)}")
    elif s.kind == "plane":
        out += [f"plane_z_m = {v(s.plane_z_m)}", f"extent_B_m = {v(s.extent_B_m)}"]
    else:
        out += [
            f"mesh = {v(s.mesh)}",
            f"units = {v(s.units)}",
            f"origin_B_m = {v(s.origin_B_m)}",
            f"rpy_deg = {v(s.rpy_deg)}",
            f"grid_mm = {v(s.grid_m * 1e3)}",
        ]
    if sc.corners_xy_B_m is not None:
        out += ["[region]", f"corners_B_m = {v(sc.corners_xy_B_m)}"]
    elif sc.press_xy_B_m is not None:
        out += ["[region]", f"press_B_m = {v(sc.press_xy_B_m)}"]
    if sc.motion is not None:
        if profile_csv is None:
            raise UserError(f"scenario {sc.name}: its body motion is a table; name the CSV to write it to")
        out += ["[body_motion]", f"profile_csv = {v(profile_csv)}", f"periodic = {v(sc.motion.table.periodic)}"]
    if sc.overrides:
        out.append("[overrides]")
        out += [f"{v(k)} = {v(x)}" for k, x in sc.overrides]
    a = sc.anatomy_spec
    if a is not None:
        out += (
            ["[anatomy]", f"labels_nrrd = {v(a.labels_nrrd)}"]
            + ([f"units = {v(a.units)}"] if a.units else [])
            + [f"origin_B_m = {v(a.origin_B_m)}", f"rpy_deg = {v(a.rpy_deg)}", "[anatomy.tissues]"]
            + [f"{v(str(k))} = {v(n)}" for k, n in a.tissues]
        )
    return "\n".join(out) + "\n"
