"""What makes a run reproducible: package versions, platform, FMU checksums, parameters."""

from __future__ import annotations

import hashlib
import platform
import sys
from importlib import metadata
from pathlib import Path

from .document import Table

__all__ = ["package_versions", "fmu_checksums", "provenance_table"]

_PACKAGES = (
    "robust-sim",
    "fmpy",
    "casadi",
    "control",
    "pin",
    "example-robot-data",
    "numpy",
    "scipy",
    "opencv-python-headless",
    "matplotlib",
    "plyfile",
    "pynrrd",
    "reportlab",
    "dask",
    "distributed",
    "rtamt",
    "nevergrad",
    "SALib",
)


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def fmu_checksums(paths: dict[str, Path]) -> dict[str, str]:
    """sha256 of each FMU archive."""
    return {name: hashlib.sha256(Path(p).read_bytes()).hexdigest() for name, p in paths.items()}


def provenance_table(checksums: dict[str, str] | None) -> Table:
    rows = [[k, v] for k, v in package_versions().items()]
    for name, digest in (checksums or {}).items():
        rows.append([f"{name}.fmu sha256", digest])
    return Table(["item", "version / checksum"], rows, "packages, platform and FMU checksums of this report")
