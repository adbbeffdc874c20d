"""A user's anatomy: a label volume (NRRD, read by pynrrd) with a label -> tissue table, in place
of the built-in neck anatomy, for imaging and segmentation (issue 22, item 5).

The volume's voxel (i, j, k) (pynrrd's index order: i along the first of the header's ``space
directions``) lies in its own space at p_V = space_origin + i d_0 + j d_1 + k d_2 (the header's
units, ``units``: mm or m), and in B at p_B = origin_B_m + R(rpy_deg) s p_V, s the units' scale:
the placement a scenario gives its mesh, so a volume segmented with the mesh shares its frame.

:class:`LabelVolumePhantom` answers the imaging's questions as the built-in phantoms do:
``height(x, y)`` is the scenario's skin; ``labels(p_B, body_offset_z_m)`` is air above the skin
(the body displaced by the offset, as the contact FMU moves it), else the tissue (phantom.LABELS)
of the nearest voxel, and 'tissue' (soft tissue) under the skin outside the volume.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from .phantom import LABELS

__all__ = ["LabelVolume", "LabelVolumePhantom", "load_label_volume", "MAX_LABEL_VOXELS"]

MAX_LABEL_VOXELS = 200_000_000
"""Most voxels of a label volume (200 MB as uint8; a 0.5 mm torso volume of 400 x 300 x 200 mm is
192 M). Assumption: nothing finer is needed for B-mode labels (the images' pixels are 0.1-0.3 mm
but the tissues' boundaries are smooth over a millimetre)."""


@dataclass(frozen=True, eq=False)
class LabelVolume:
    """Tissue codes (phantom.LABELS) on a voxel grid placed in B."""

    codes: np.ndarray
    """(n0, n1, n2) uint8 LABELS codes of the voxels."""
    T_V_B: np.ndarray
    """(3, 4) voxel index (i, j, k) = T_V_B @ (p_B, 1): the placement's inverse."""

    def codes_at(self, p_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(codes, inside) of the nearest voxel to each point (N, 3) in B; inside False outside."""
        ijk = np.rint(p_B @ self.T_V_B[:, :3].T + self.T_V_B[:, 3]).astype(np.int64)
        n = np.array(self.codes.shape)
        inside = np.all((ijk >= 0) & (ijk < n), axis=1)
        out = np.zeros(len(p_B), dtype=np.uint8)
        i = ijk[inside]
        out[inside] = self.codes[i[:, 0], i[:, 1], i[:, 2]]
        return out, inside


def load_label_volume(
    path: str | os.PathLike,
    tissues: dict[int, str],
    *,
    units: str | None = None,
    origin_B_m=(0.0, 0.0, 0.0),
    rpy_deg=(0.0, 0.0, 0.0),
) -> LabelVolume:
    """The NRRD label volume at ``path`` with ``tissues`` (label value -> a phantom.LABELS name),
    placed in B; ``units`` of its space (default: the header's ``space units``, else mm).
    UserError naming the file for a missing or unreadable file, a volume that is not 3-D
    integer labels, a label the table lacks, a tissue name LABELS lacks."""
    p = Path(path)
    data, header = _read_nrrd(p)
    codes = _tissue_codes(p, data, tissues)
    return LabelVolume(np.ascontiguousarray(codes), _voxel_map(p, header, units, origin_B_m, rpy_deg))


def _read_nrrd(p: Path):
    """(data, header) of the NRRD at p, checked to be 3-D integer labels of at most
    MAX_LABEL_VOXELS voxels (the header first, before the data are read)."""
    import nrrd

    if not p.is_file():
        raise UserError(f"label volume {p}: no such file")
    try:
        header = nrrd.read_header(str(p))
    except Exception as exc:  # pynrrd raises NRRDError and others for bad headers
        raise UserError(f"label volume {p}: not a readable NRRD ({exc})") from None
    sizes = [int(s) for s in header.get("sizes", [])]
    if len(sizes) != 3:
        raise UserError(f"label volume {p}: must be 3-D, has {len(sizes)} axes")
    if int(np.prod(sizes)) > MAX_LABEL_VOXELS:
        raise UserError(f"label volume {p}: {int(np.prod(sizes))} voxels, above {MAX_LABEL_VOXELS} (MAX_LABEL_VOXELS)")
    try:
        data, header = nrrd.read(str(p))
    except Exception as exc:
        raise UserError(f"label volume {p}: cannot read its data ({exc})") from None
    if data.dtype.kind not in "iu":
        raise UserError(f"label volume {p}: labels must be integers, the data are {data.dtype}")
    return data, header


def _tissue_codes(p: Path, data: np.ndarray, tissues: dict[int, str]) -> np.ndarray:
    """The volume's labels as phantom.LABELS codes through the ``tissues`` table (0, if not
    given, soft tissue); UserError for an unknown tissue name or a label the table lacks."""
    bad = sorted(set(tissues.values()) - set(LABELS))
    if bad:
        raise UserError(f"label volume {p}: unknown tissue(s) {', '.join(map(repr, bad))}; known: {', '.join(LABELS)}")
    present = np.unique(data)
    if present.size and present.min() < 0:
        raise UserError(f"label volume {p}: negative label {int(present.min())}")
    missing = [int(v) for v in present if int(v) not in tissues and int(v) != 0]
    if missing:
        raise UserError(
            f"label volume {p}: label(s) {', '.join(map(str, missing[:10]))} have no tissue in the "
            "table (0, if not given, is soft tissue)"
        )
    lut = np.full(int(present.max()) + 1 if present.size else 1, LABELS["tissue"], dtype=np.uint8)
    for v, name in tissues.items():
        if 0 <= v < len(lut):
            lut[v] = LABELS[name]
    return lut[data.astype(np.int64)]


def _voxel_map(p: Path, header, units, origin_B_m, rpy_deg) -> np.ndarray:
    """(3, 4) [A | b] with ijk = A p_B + b: from B to the voxel indices, by the header's space
    directions and origin in ``units`` (default the header's, else mm) and the volume's
    placement (origin_B_m, rpy_deg) in B."""
    from .mesh_surface import rpy_matrix

    D = np.asarray(header.get("space directions", np.eye(3)), dtype=float)
    o = np.asarray(header.get("space origin", np.zeros(3)), dtype=float)
    if D.shape != (3, 3) or not np.all(np.isfinite(D)) or abs(np.linalg.det(D)) < 1e-12 or o.shape != (3,):
        raise UserError(f"label volume {p}: needs 3 x 3 'space directions' spanning a volume and a 3-D 'space origin'")
    if units is None:
        su = header.get("space units")
        units = str(su[0]) if su is not None and len(su) else "mm"
    if units not in ("mm", "m"):
        raise UserError(f"label volume {p}: units must be 'mm' or 'm', got {units!r}")
    s = 1e-3 if units == "mm" else 1.0
    R = rpy_matrix(rpy_deg)
    # p_B = O + R s (o + D^T ijk)  =>  ijk = D^-T (R^T (p_B - O) / s - o)
    A = np.linalg.inv(D.T) @ R.T / s
    b = -np.linalg.inv(D.T) @ (R.T @ np.asarray(origin_B_m, dtype=float) / s + o)
    return np.column_stack([A, b])


class LabelVolumePhantom:
    """A scenario's skin with a label volume under it: what the imaging needs of a phantom."""

    def __init__(self, surface, volume: LabelVolume) -> None:
        self.surface, self.volume = surface, volume

    def height(self, x, y):
        return self.surface.height(x, y)

    def labels(self, p_B: np.ndarray, body_offset_z_m: float = 0.0) -> np.ndarray:
        """LABELS code of points p_B (..., 3): air above the displaced skin, else the volume's
        tissue, soft tissue outside the volume."""
        p = np.asarray(p_B, dtype=float)
        if p.shape[-1:] != (3,):
            raise UserError(f"phantom labels: points must have shape (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3).copy()
        flat[:, 2] -= body_offset_z_m
        codes, inside = self.volume.codes_at(flat)
        out = np.where(inside, codes, LABELS["tissue"]).astype(np.uint8)
        out[flat[:, 2] > np.asarray(self.surface.height(flat[:, 0], flat[:, 1]))] = LABELS["air"]
        return out.reshape(p.shape[:-1])
