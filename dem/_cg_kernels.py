"""Numba kernels of the coarse-graining (eq. 5 integrated over x and y): Gaussian and
Gaussian-CDF sums of many sources on a height grid.

They replace numpy band matrices (``np.where`` + ``np.bincount`` per column), most of
``dem.coarse_grain``'s 16 ms a snapshot of ~1,500 particles, spent on temporaries; here one
pass per source evaluates each exp or erfc once for all columns (3.3 ms for both sums). Sources are visited in order, so the sums are the same
for the same input (not bit for bit those of the numpy version: another order of addition).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Gaussians are evaluated within this many widths of each source (exp(-32) beyond).
CUT = 8.0
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_INV_SQRT2 = 1.0 / math.sqrt(2.0)


@njit(cache=True, error_model="numpy")
def gaussian_sums(z, zp, weights, width):
    """``out[m, c] = sum_i weights[i, c] exp(-(z_m - zp_i)^2 / 2 w^2) / (sqrt(2 pi) w)``,
    each source within ``CUT`` widths; ``z`` increasing. Shape (nz, k)."""
    nz = z.size
    k = weights.shape[1]
    out = np.zeros((nz, k))
    cut = CUT * width
    inv_w = 1.0 / width
    norm = _INV_SQRT_2PI * inv_w
    for i in range(zp.size):
        zi = zp[i]
        lo = np.searchsorted(z, zi - cut, side="left")
        hi = np.searchsorted(z, zi + cut, side="right")
        for m in range(lo, hi):
            u = (z[m] - zi) * inv_w
            g = norm * math.exp(-0.5 * u * u)
            for c in range(k):
                out[m, c] += g * weights[i, c]
    return out


@njit(cache=True, error_model="numpy")
def cdf_sums(z, zs, weights, width):
    """``out[m, c] = sum_i weights[i, c] N((z_m - zs_i) / w)`` with N the standard normal
    CDF: exact within ``CUT`` widths of each source, 0 below and the full weight above
    (N(-8) = 6e-16), the full weights accumulated by a running sum. Shape (nz, k)."""
    nz = z.size
    k = weights.shape[1]
    out = np.zeros((nz, k))
    above = np.zeros((nz + 1, k))
    cut = CUT * width
    scale = _INV_SQRT2 / width
    for i in range(zs.size):
        zi = zs[i]
        lo = np.searchsorted(z, zi - cut, side="left")
        hi = np.searchsorted(z, zi + cut, side="right")
        for c in range(k):
            above[hi, c] += weights[i, c]
        for m in range(lo, hi):
            v = 0.5 * math.erfc(-(z[m] - zi) * scale)
            for c in range(k):
                out[m, c] += v * weights[i, c]
    for c in range(k):
        run = 0.0
        for m in range(nz):
            run += above[m, c]
            out[m, c] += run
    return out
