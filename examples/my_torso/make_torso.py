"""Write this example's surface mesh, anatomy and breathing profile (regenerable; the mesh and
the anatomy are not committed).

``python examples/my_torso/make_torso.py [--breath]`` writes beside this script:

- ``torso.stl``: the upper half of an elliptic cylinder (a supine torso, its long axis along the
  mesh's y), semi-axes 170 mm across (x) and 110 mm up (z), 400 mm long, with a pectoral bump
  (a Gaussian 8 mm high, 40 mm wide) on the patient's right of the midline; in millimetres, as
  scanners and CAD tools write them. The scenario file places it with ``units = "mm"``.
- ``torso_labels.nrrd``: its anatomy, a label volume on 1 mm voxels in the mesh's frame (mm):
  1 skin (0-1.5 mm below the skin), 2 subcutaneous fat (to 6 mm), 3 muscle (the pectoralis
  major, to 16 mm, on the bump's side of the midline), 4 bone (ribs: 8 mm bands every 25 mm along
  y, 16-24 mm deep beside the sternum), soft tissue elsewhere. Assumption: round figures of an
  adult's anterior chest (skin 1.5-2 mm and fat a few mm as phantom.py's neck layers; the
  pectoralis 1 cm thick), for showing the imaging, not for anatomy.
- with ``--breath``, ``breath.csv`` (committed: the example's input, as a respiratory belt would
  give it): a breathing profile (t_s,dz_m), one 4 s cycle sampled every 20 ms, of the Lujan et
  al. (Med. Phys. 1999) shape z(t) = -b cos^4(pi t / tau - pi / 2) with b = -10 mm: the body
  starts where the camera saw it and the chest rises 10 mm at inhale. Assumption: 10 mm and 4 s,
  round figures for a quiet breath (not measured here; the paper's moving phantom moves 25 mm
  in amplitude every 3 s): replace breath.csv by the user's own belt or tracker data.

The sizes are an adult's (chest width 340 mm, depth 220 mm: assumption, round figures of an adult
torso), so the scenario's region lies on its anterior surface within the Panda's reach.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

A_MM, B_MM, LENGTH_MM = 170.0, 110.0, 400.0
"""Semi-axes across and up, and length, of the elliptic cylinder (mm)."""
BUMP_X_MM, BUMP_Y_MM, BUMP_H_MM, BUMP_W_MM = -60.0, 40.0, 8.0, 40.0
"""Pectoral bump: centre (x, y), height and width (Gaussian 1/e half-width) (mm)."""
BREATH_B_M, BREATH_N, BREATH_TAU_S = -0.010, 2, 4.0
"""Lujan et al. parameters of the breathing profile (b m, n, tau s)."""


def torso_mesh(n_theta: int = 241, n_y: int = 201):
    """(vertices (N, 3) mm, faces (M, 3)): the torso's upper half-shell, an open sheet."""
    th = np.linspace(0.0, np.pi, n_theta)
    ys = np.linspace(-LENGTH_MM / 2, LENGTH_MM / 2, n_y)
    T, Y = np.meshgrid(th, ys)
    X = A_MM * np.cos(T)
    Z = B_MM * np.sin(T)
    bump = BUMP_H_MM * np.exp(-((X - BUMP_X_MM) ** 2 + (Y - BUMP_Y_MM) ** 2) / BUMP_W_MM**2)
    Z = Z + bump * np.sin(T)  # the bump follows the skin, zero at the sides
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    j, i = np.meshgrid(np.arange(n_y - 1), np.arange(n_theta - 1), indexing="ij")
    a = (j * n_theta + i).ravel()
    b, c, d = a + 1, a + n_theta, a + n_theta + 1
    F = np.concatenate([np.column_stack([a, d, b]), np.column_stack([a, c, d])])
    return V, F


LABEL_TABLE = {1: "skin", 2: "fat", 3: "muscle", 4: "bone"}
"""Label value -> tissue (robust_core.scene.phantom.LABELS), as my_torso.toml's [anatomy.tissues]."""


def skin_height_mm(x, y):
    """The mesh's skin height (mm) over (x, y) (mm), inside the ellipse's span."""
    t = np.clip(1.0 - (x / A_MM) ** 2, 0.0, 1.0)
    s = np.sqrt(t)
    bump = BUMP_H_MM * np.exp(-((x - BUMP_X_MM) ** 2 + (y - BUMP_Y_MM) ** 2) / BUMP_W_MM**2)
    return B_MM * s + bump * s


def torso_labels(voxel_mm: float = 1.0):
    """(labels (nx, ny, nz) uint8, origin (3,) mm) on the voxel grid over the torso."""
    xs = np.arange(-A_MM + 10, A_MM - 10 + voxel_mm / 2, voxel_mm)
    ys = np.arange(-LENGTH_MM / 2, LENGTH_MM / 2 + voxel_mm / 2, voxel_mm)
    zs = np.arange(0.0, B_MM + BUMP_H_MM + 2.0, voxel_mm)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    H = skin_height_mm(X, Y)[:, :, None]
    depth = H - zs[None, None, :]
    lab = np.zeros(depth.shape, dtype=np.uint8)
    lab[(depth >= 0) & (depth < 1.5)] = 1
    lab[(depth >= 1.5) & (depth < 6.0)] = 2
    pect = (X < -15.0)[:, :, None]
    lab[pect & (depth >= 6.0) & (depth < 16.0)] = 3
    ribs = ((np.mod(Y + 12.5, 25.0) < 8.0) & (np.abs(X) > 15.0) & (np.abs(X) < 120.0))[:, :, None]
    lab[ribs & (depth >= 16.0) & (depth < 24.0)] = 4
    lab[depth < 0] = 0
    return lab, np.array([xs[0], ys[0], zs[0]])


def write_labels(path: Path) -> Path:
    import nrrd

    lab, origin = torso_labels()
    nrrd.write(
        str(path),
        lab,
        {
            "space dimension": 3,
            "space directions": np.eye(3),
            "space origin": origin,
            "space units": ["mm", "mm", "mm"],
            "encoding": "gzip",
        },
    )
    return path


def breath_rows(dt_s: float = 0.02):
    t = np.linspace(0.0, BREATH_TAU_S, int(round(BREATH_TAU_S / dt_s)) + 1)
    dz = -BREATH_B_M * np.cos(np.pi * t / BREATH_TAU_S - np.pi / 2) ** (2 * BREATH_N)
    dz[-1] = dz[0]
    return t, dz


def write_torso(path: Path) -> Path:
    import trimesh

    V, F = torso_mesh()
    trimesh.Trimesh(V, F, process=False).export(path)
    return path


def write_breath(path: Path) -> Path:
    t, dz = breath_rows()
    head = (
        f"# Lujan et al. (Med. Phys. 1999): dz = -b cos^{2 * BREATH_N}(pi t / tau - pi/2), b = {BREATH_B_M} m, "
        f"tau = {BREATH_TAU_S} s; examples/my_torso/make_torso.py --breath\n"
    )
    path.write_text(head + "t_s,dz_m\n" + "".join(f"{a:.3f},{b:.9f}\n" for a, b in zip(t, dz)))
    return path


if __name__ == "__main__":
    import sys

    here = Path(__file__).parent
    print(write_torso(here / "torso.stl"))
    print(write_labels(here / "torso_labels.nrrd"))
    if "--breath" in sys.argv[1:]:
        print(write_breath(here / "breath.csv"))
