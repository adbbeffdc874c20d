"""Compiled inner loop of the segmentation (numba): every valid pixel of a frame to its nearest
K-means centroid. The arithmetic is that of the numpy expression it replaces in
segmentation.segment_paper, operation for operation, so the classes are the same bit for bit:
the position p = (row term + column term) * position_scale in float64, cast to float32; the
grey g = float32(pixel) * colour_scale (float32), used for the three colour features; the
squared distance summed in float32 over the six features in their order; the first smallest
distance wins (numpy's argmin).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assign_frame"]


@njit(cache=True)
def assign_frame(row_t, col_t, cols, img, centres, named, colour_scale, position_scale, out):
    """row_t (3, n_rows), col_t (3, n_valid) float64 (reconstruction._affine_terms, origin 0,
    spacing 1), cols (n_valid,) column indices, img (n_rows, n_columns) uint8 (the EPF output),
    centres (3, 6) float32, named (3,) class of each centroid, colour_scale float32,
    position_scale float64; writes out[r, cols[j]] (int8)."""
    n_rows = row_t.shape[1]
    for r in range(n_rows):
        for j in range(cols.shape[0]):
            p0 = np.float32((row_t[0, r] + col_t[0, j]) * position_scale)
            p1 = np.float32((row_t[1, r] + col_t[1, j]) * position_scale)
            p2 = np.float32((row_t[2, r] + col_t[2, j]) * position_scale)
            g = np.float32(img[r, cols[j]]) * colour_scale
            best = 0
            best_d = np.float32(0.0)
            for c in range(3):
                a0 = p0 - centres[c, 0]
                a1 = p1 - centres[c, 1]
                a2 = p2 - centres[c, 2]
                a3 = g - centres[c, 3]
                a4 = g - centres[c, 4]
                a5 = g - centres[c, 5]
                d = a0 * a0
                d = d + a1 * a1
                d = d + a2 * a2
                d = d + a3 * a3
                d = d + a4 * a4
                d = d + a5 * a5
                if c == 0 or d < best_d:
                    best = c
                    best_d = d
            out[r, cols[j]] = named[best]
