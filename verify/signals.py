"""The named signals a requirement's STL formula may use, read from one co-simulation's files.

A co-simulation folder (``robust scan``, a sweep point) holds ``results.npz`` (the 20 Hz samples
of ``cosim.run.RECORD_VARS``), ``path.csv`` and ``metrics.json``. :func:`load_trace` turns them
into a :class:`Trace`: one array per signal of :data:`SIGNALS` on the common 20 Hz time base, SI
units, and the scanning window of ``metrics.json``'s definitions (``cosim.metrics``), which the
formulas call ``[scan]``. The forces are those of ``cosim.metrics.normal_forces``, so a requirement
on ``F_zU`` reads the same force the metrics' ``*_force_N`` statistics are made of. A signal's
unit is the one its source output declares (models/variables.py), never retyped here.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.metrics import normal_forces, scan_window_start, tangent_tracking_error
from robust_core.errors import UserError

__all__ = ["Signal", "SIGNALS", "Trace", "load_trace", "trace_from_arrays", "signal_table"]


@dataclass(frozen=True)
class Signal:
    """A named signal; its unit is the declared unit of the FMU output it is read from
    (``source``), so it is written once, in models/variables.py; only a signal no output carries
    (a truth value) states its own."""

    name: str
    description: str
    extract: Callable[[_Arrays], np.ndarray]
    """The run's arrays -> (n,) values in ``unit``."""
    source: str | None = None
    """The recorded output scalar whose unit the values carry, ``Component.variable`` or
    ``Component.variable[i]`` (1-based): the output itself, an element of it, its magnitude, or
    it rotated or projected (which keep the unit)."""
    own_unit: str | None = None
    """The unit of a signal without ``source``."""

    @property
    def unit(self) -> str:
        return _declared_unit(self.source) if self.source else str(self.own_unit)


@functools.cache
def _declared_unit(source: str) -> str:
    from cosim.system import COMPONENTS
    from models.variables import declared_unit

    component, _, scalar = source.partition(".")
    return declared_unit(COMPONENTS[component], scalar)


class _Arrays:
    """A run's recorded arrays and path poses, with the normal forces computed once for both
    force signals."""

    def __init__(self, data: dict[str, np.ndarray], path_T: np.ndarray) -> None:
        self.data, self.path_T = data, path_T
        self._forces = None

    def __getitem__(self, key: str) -> np.ndarray:
        return np.asarray(self.data[key], dtype=float)

    @property
    def forces(self) -> tuple[np.ndarray, np.ndarray]:
        if self._forces is None:
            self._forces = normal_forces(self.data)
        return self._forces


SIGNALS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal(
            "F_zU",
            "normal force |F_zU| the robot reports (the force of metrics.json's force "
            "statistics; cosim.metrics.normal_forces)",
            lambda a: a.forces[0],
            source="Panda.F_meas[3]",
        ),
        Signal(
            "F_true",
            "true normal contact force |F_zU| (the contact FMU's wrench rotated into U)",
            lambda a: a.forces[1],
            source="Contact.F[3]",
        ),
        Signal(
            "contact",
            "+1 while any part of the probe face touches the skin "
            "(Contact.contact_fraction > 0), -1 otherwise; `always[scan] contact` has rho -1 if contact is lost",
            lambda a: np.where(a["Contact.contact_fraction"] > 0, 1.0, -1.0),
            own_unit="bool",
        ),
        Signal(
            "face_contact",
            "share of the probe face's columns touching the skin (0..1)",
            lambda a: a["Contact.contact_fraction"],
            source="Contact.contact_fraction",
        ),
        Signal(
            "penetration",
            "largest penetration of the face into the skin (negative: the gap to it); "
            "`always[scan] (penetration > 0)` is the quantitative form of `contact`",
            lambda a: a["Contact.penetration"],
            source="Contact.penetration",
        ),
        Signal(
            "tracking_error",
            "tangent-plane distance of the probe to the planned path (metrics.json's tracking error, at every sample)",
            lambda a: tangent_tracking_error(a["Panda.p"], a.path_T),
            source="Panda.p[1]",
        ),
        Signal(
            "body_offset",
            "vertical displacement of the body's skin (the moving body's motion)",
            lambda a: a["Contact.surface_offset"],
            source="Contact.surface_offset",
        ),
    )
}
"""Every signal a formula may name, with its unit (rho of a comparison is in that unit)."""


@dataclass(frozen=True)
class Trace:
    """Signals of one run on a uniform time base: t (n,) s, values name -> (n,)."""

    t: np.ndarray
    values: dict[str, np.ndarray]
    scan_first: int
    """Index of the first sample of the scanning window (== n if the run has none)."""

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1.0


def trace_from_arrays(
    t: np.ndarray, data: dict[str, np.ndarray], path_T: np.ndarray, names: Iterable[str] | None = None
) -> Trace:
    """A Trace from recorded arrays (keys ``Component.variable``) and the path poses, holding the
    signals ``names`` (default: all)."""
    arrays = _Arrays(data, path_T)
    values = {n: np.asarray(SIGNALS[n].extract(arrays), dtype=float) for n in (SIGNALS if names is None else names)}
    touching = np.asarray(data["Contact.contact_fraction"], dtype=float) > 0
    index = np.asarray(data.get("Motion.index", np.zeros(len(t), dtype=int)))
    return Trace(np.asarray(t, dtype=float), values, scan_window_start(index, touching, len(path_T)))


def load_trace(run_dir: str | Path, names: Iterable[str] | None = None) -> Trace:
    """The signals ``names`` (default: all) of the co-simulation in ``run_dir`` (results.npz + path.csv)."""
    from cosim.recorder import load_results
    from robust_core.io.run_folder import RunFolder
    from robust_core.scene.planning import read_path_csv

    folder = RunFolder(run_dir)
    arrays, _ = load_results(run_dir)
    if not folder.path_csv.is_file():
        raise UserError(f"{run_dir}: {folder.path_csv.name} not found (not a co-simulation folder)")
    path = read_path_csv(folder.path_csv)
    t = arrays.pop("t")
    return trace_from_arrays(t, arrays, path.T, names)


def signal_table() -> str:
    """The text ``robust verify --list-signals`` prints."""
    width = max(map(len, SIGNALS))
    lines = [f"{'signal':<{width}}  unit  description"]
    lines += [f"{s.name:<{width}}  {s.unit:<4}  {s.description}" for s in SIGNALS.values()]
    lines.append(
        "windows: [scan] = the scanning window of metrics.json's definitions "
        "(from the first sample with Motion.index >= 1, or the first touch on a one-pose path, "
        "to the end); [a:b] = a..b s after the start of the run"
    )
    return "\n".join(lines)
