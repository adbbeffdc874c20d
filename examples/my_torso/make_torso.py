"""Write this example's surface mesh and breathing profile (regenerable; not committed as data).

``python examples/my_torso/make_torso.py`` writes beside this script:

- ``torso.stl``: the upper half of an elliptic cylinder (a supine torso, its long axis along the
  mesh's y), semi-axes 170 mm across (x) and 110 mm up (z), 400 mm long, with a pectoral bump
  (a Gaussian 8 mm high, 40 mm wide) on the patient's right of the midline; in millimetres, as
  scanners and CAD tools write them. The scenario file places it with ``units = "mm"``.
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
    bump = BUMP_H_MM * np.exp(-((X - BUMP_X_MM) ** 2 + (Y - BUMP_Y_MM) ** 2) / BUMP_W_MM ** 2)
    Z = Z + bump * np.sin(T)     # the bump follows the skin, zero at the sides
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    j, i = np.meshgrid(np.arange(n_y - 1), np.arange(n_theta - 1), indexing="ij")
    a = (j * n_theta + i).ravel()
    b, c, d = a + 1, a + n_theta, a + n_theta + 1
    F = np.concatenate([np.column_stack([a, d, b]), np.column_stack([a, c, d])])
    return V, F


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
    head = (f"# Lujan et al. (Med. Phys. 1999): dz = -b cos^{2 * BREATH_N}(pi t / tau - pi/2), b = {BREATH_B_M} m, "
            f"tau = {BREATH_TAU_S} s; examples/my_torso/make_torso.py --breath\n")
    path.write_text(head + "t_s,dz_m\n" + "".join(f"{a:.3f},{b:.9f}\n" for a, b in zip(t, dz)))
    return path


if __name__ == "__main__":
    import sys

    here = Path(__file__).parent
    print(write_torso(here / "torso.stl"))
    if "--breath" in sys.argv[1:]:
        print(write_breath(here / "breath.csv"))
