"""Numba kernels of the DEM: neighbour lists, contact forces (section 2, eqs. 1-2), Velocity-Verlet.

Every function takes plain arrays and numbers and returns an int status (never raises).
Particles are stored flowing first (indices ``0 .. n_flow-1``), then the fixed base.

Neighbour list: a half list in CSR form by the flowing particle ``i``: row ``i`` holds the
``j > i`` (flowing) or fixed ``j`` within ``r_i + r_j + skin`` (minimum image in x and y),
built from a cell grid and rebuilt when a particle would move more than ``skin / 2`` from
where it was at the last build, displacements measured against the flow's mean shear profile
(``_set_frame``: exact, and a few times fewer builds in a chute). The tangential spring
``delta_t`` of each pair (``hist``) is carried over to the new list by looking the pair up in
the old one.

Forces on the pair (i, j), normal n = (r_i - r_j) / |r_i - r_j|, overlap delta (section 2)::

    f_n = k_n delta n - gamma_n v_n
    v_t = v_ij - (v_ij . n) n - (a_i' w_i + a_j' w_j) x n,    a' = r - delta / 2
    f_t = -k_t delta_t - gamma_t v_t,   |f_t| <= mu |f_n| (delta_t truncated to match)
    d delta_t / dt = v_t - (delta_t . v_ij) n / r                          (eq. 1)

``delta_t`` is advanced by explicit Euler on eq. (1) and, before use, its residual normal
component (O(dt^2)) is rotated away at constant length. Translation: Velocity-Verlet (half
kick, drift, force, half kick); rotation the same half-kick scheme (second order; the paper
used forward Euler).

Status codes: see ``OK`` ... below; ``info`` (float64 array) carries the details.
"""

from __future__ import annotations

import math
import os

# How long an idle OpenMP thread spins before it sleeps. libgomp's default (300000) stalled
# badly on a loaded 2-core machine (10x slower on 2 threads: a spinning thread holds the core
# its partner needs); 1000 made every parallel region pay a wake-up, which cost the threaded
# step more than the second core gave (0.9-1.05x on 2 idle cores). 30000 spins across the
# short gaps inside a step and sleeps between calls: 1.2-1.4x (benchmarks/dem_throughput.py).
# Must be set before libgomp loads (the first parallel call); a value set by the user wins.
os.environ.setdefault("GOMP_SPINCOUNT", "30000")

import numpy as np  # noqa: E402
from numba import njit, prange  # noqa: E402

OK = 0
TABLE_FULL = 1        # info[0] = rows needed in the neighbour table
OVERLAP = 2           # info[0] = overlap / smaller diameter, info[1] = i, info[2] = j, info[3] = overlap
NONFINITE = 3         # info[1] = particle
LOST = 4              # info[1] = particle, info[2] = its z
TOO_FAST = 5          # info[0] = one-step displacement, info[1] = particle

MODEL_NORMAL, MODEL_TDISS, MODEL_FRICTION = 0, 1, 2

# params (float64 array) layout
# P_RENUM: renumber the flowing particles by height at every P_RENUM-th list build (0: never)
(P_DT, P_KN, P_GN, P_KT, P_GT, P_MU, P_L, P_W, P_GX, P_GY, P_GZ, P_SKIN, P_WALL, P_WALLZ, P_MAXOV, P_LOSTZ,
 P_RENUM) = range(17)
N_PARAMS = 17
# istate (int64 array) layout
# I_DRIFTED: the next step's drift is already done; I_SINCE: drifts since the last list build
I_STEP, I_REBUILD, I_NBUILDS, I_NPAIRS, I_DRIFTED, I_SINCE = range(6)
N_ISTATE = 6
# frame (float64 array): the reference velocity u(z) = (a_x + b_x z, a_y + b_y z) the rebuild test
# measures displacements against (see rebuild), its bound on the base particles' |u| (F_UB), and
# |b| (2 r_max + skin) (F_SPAN); F_TAU, F_LIM: the next drift's time since the build and the
# squared displacement allowed then, set by run_steps before each closing pass
F_AX, F_AY, F_BX, F_BY, F_UB, F_SPAN, F_TAU, F_LIM = range(8)
N_FRAME = 8


# ----------------------------------------------------------------------------- neighbour list
@njit(cache=True, error_model="numpy", inline="always")
def _min_image(d, L, hL):
    """The periodic image of a separation d closest to 0 (|d| <= L / 2 + rounding)."""
    if d > hL:
        return d - L
    if d < -hL:
        return d + L
    return d


@njit(cache=True, error_model="numpy", inline="always")
def _min_image_select(d, L, hL):
    """_min_image without branches (selects): where the wrap is a coin toss, as for every
    candidate of a list build across a narrow box, a branch mispredicts half the time."""
    return d - L * (d > hL) + L * (d < -hL)


@njit(cache=True, error_model="numpy")
def _cell_grid(pos, n_total, L, W, cs):
    nx = min(max(1, int(L // cs)), 256)
    ny = min(max(1, int(W // cs)), 256)
    zmin = pos[0, 2]
    zmax = pos[0, 2]
    for i in range(n_total):
        z = pos[i, 2]
        if z < zmin:
            zmin = z
        if z > zmax:
            zmax = z
    nz = min(int((zmax - zmin) // cs) + 1, 4096)
    return nx, ny, nz, L / nx, W / ny, zmin


@njit(cache=True, error_model="numpy")
def _cell_sort(pos, n_total, nx, ny, nz, cx, cy, cs, zmin):
    """Counting sort of particles into cells; stable, so deterministic."""
    ncell = nx * ny * nz
    cell_of = np.empty(n_total, np.int64)
    counts = np.zeros(ncell + 1, np.int64)
    for i in range(n_total):
        ix = min(int(pos[i, 0] / cx), nx - 1)
        iy = min(int(pos[i, 1] / cy), ny - 1)
        iz = min(int((pos[i, 2] - zmin) / cs), nz - 1)
        c = (iz * ny + iy) * nx + ix
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    order = np.empty(n_total, np.int64)
    for i in range(n_total):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return cell_of, counts, order


@njit(cache=True, error_model="numpy", inline="always")
def _scan(i, xi, yi, zi, ri, q0, q1, shx, shy, minx, miny, cpos, order, n_flow, L, W, hL, hW, skin,
          out, spill, base, cap, n):
    """The candidates q0 .. q1 - 1 (cell order) of row i: the j > i (flowing) or fixed j within
    r_i + r_j + skin. Image shifts shx, shy (or the minimum image where minx, miny). Returns n.

    ``spill`` (a row buffer of ``cap`` entries from out[base]): every candidate is written and
    only a neighbour advances n, so the loop has no branch on the test, which the processor
    guesses wrong often (the scan runs 25-35% faster so, docs/dem.md); past the end the writes
    land in the last entry, and a row that long is refilled exactly (n >= cap says so). Else (straight into the table) only the
    neighbours are written: the next row's entries follow at once."""
    last = base + cap - 1
    for q in range(q0, q1):
        j = order[q]
        dx = xi - (cpos[q, 0] + shx)
        if minx:
            dx = _min_image_select(dx, L, hL)
        dy = yi - (cpos[q, 1] + shy)
        if miny:
            dy = _min_image_select(dy, W, hW)
        dz = zi - cpos[q, 2]
        rc = ri + cpos[q, 3] + skin
        near = (dx * dx + dy * dy + dz * dz < rc * rc) & ((j > i) | (j >= n_flow))
        if spill:
            out[min(base + n, last)] = j
            n += near
        elif near:
            out[base + n] = j
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def _neigh_row(i, wx, radius, cell_i, cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz, cx, cy, cz,
               out, spill, base, cap):
    """Write the row of particle i from out[base] (``spill``: into a row buffer, see _scan) and
    return its length.

    Cells are about half the reach of the smallest particle (r_min + r_max + skin), and each
    particle scans only the cells its own reach r_i + r_max + skin can touch: with cells of the largest pair's reach a small
    particle among large ones scanned ~20 candidates per neighbour and the list build cost as
    much as ~18 steps (issue 3). A run of cells along x is one contiguous range of ``cpos``
    (particles in cell order: x, y, z, r), scanned in one go with its periodic image shift.
    """
    ix = cell_i % nx
    iy = (cell_i // nx) % ny
    iz = cell_i // (nx * ny)
    xi = wx[i, 0]
    yi = wx[i, 1]
    zi = wx[i, 2]
    ri = radius[i]
    reach = ri + rmax + skin
    hL = 0.5 * L
    hW = 0.5 * W
    sx = int(math.ceil(reach / cx))
    sy = int(math.ceil(reach / cy))
    sz = int(math.ceil(reach / cz))
    allx = 2 * sx + 1 >= nx      # the stencil spans the axis: every cell once, minimum image
    ally = 2 * sy + 1 >= ny
    y0 = 0 if ally else iy - sy
    ny_s = ny if ally else 2 * sy + 1
    x0 = 0 if allx else ix - sx
    x1 = nx - 1 if allx else ix + sx      # inclusive, may lie outside 0 .. nx - 1 by one period
    n = 0
    for jz in range(max(iz - sz, 0), min(iz + sz, nz - 1) + 1):
        for b in range(ny_s):
            jy = y0 + b
            shy = 0.0
            if jy < 0:
                jy += ny
                shy = -W
            elif jy >= ny:
                jy -= ny
                shy = W
            row = (jz * ny + jy) * nx
            if x0 < 0:           # cells x0 + nx .. nx - 1 are images at x - L, then 0 .. x1
                n = _scan(i, xi, yi, zi, ri, cstart[row + x0 + nx], cstart[row + nx], -L, shy, False, ally,
                          cpos, order, n_flow, L, W, hL, hW, skin, out, spill, base, cap, n)
                n = _scan(i, xi, yi, zi, ri, cstart[row], cstart[row + x1 + 1], 0.0, shy, False, ally,
                          cpos, order, n_flow, L, W, hL, hW, skin, out, spill, base, cap, n)
            elif x1 >= nx:       # x0 .. nx - 1, then 0 .. x1 - nx as images at x + L
                n = _scan(i, xi, yi, zi, ri, cstart[row + x0], cstart[row + nx], 0.0, shy, False, ally,
                          cpos, order, n_flow, L, W, hL, hW, skin, out, spill, base, cap, n)
                n = _scan(i, xi, yi, zi, ri, cstart[row], cstart[row + x1 - nx + 1], L, shy, False, ally,
                          cpos, order, n_flow, L, W, hL, hW, skin, out, spill, base, cap, n)
            else:
                n = _scan(i, xi, yi, zi, ri, cstart[row + x0], cstart[row + x1 + 1], 0.0, shy, allx, ally,
                          cpos, order, n_flow, L, W, hL, hW, skin, out, spill, base, cap, n)
    return n


@njit(cache=True, error_model="numpy", parallel=True)
def _fill_rows(wx, radius, cell_of, cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz, cx, cy, cz,
               nl_start, nl_j):
    for i in prange(n_flow):
        _neigh_row(i, wx, radius, cell_of[i], cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz,
                   cx, cy, cz, nl_j, False, nl_start[i], 1 << 62)


ROW_BUF = 48


@njit(cache=True, error_model="numpy", parallel=True)
def _rows_to_buf(wx, radius, cell_of, cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz, cx, cy, cz,
                 counts, buf):
    """One pass: each row into buf[i] (up to ROW_BUF entries) and its full length into counts."""
    for i in prange(n_flow):
        counts[i] = _neigh_row(i, wx, radius, cell_of[i], cpos, order, cstart, n_flow, L, W, skin, rmax,
                               nx, ny, nz, cx, cy, cz, buf[i], True, 0, buf.shape[1])


@njit(cache=True, error_model="numpy", parallel=True)
def _buf_to_rows(n_flow, buf, nl_start, nl_j):
    for i in prange(n_flow):
        b = nl_start[i]
        for q in range(nl_start[i + 1] - b):
            nl_j[b + q] = buf[i, q]


@njit(cache=True, error_model="numpy", parallel=True)
def _carry_history(n_flow, old_start, old_j, old_hist, nl_start, nl_j, hist):
    for i in prange(n_flow):
        a0 = old_start[i]
        a1 = old_start[i + 1]
        for k in range(nl_start[i], nl_start[i + 1]):
            j = nl_j[k]
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
            for q in range(a0, a1):
                if old_j[q] == j:
                    hist[k, 0] = old_hist[q, 0]
                    hist[k, 1] = old_hist[q, 1]
                    hist[k, 2] = old_hist[q, 2]
                    break


@njit(cache=True, error_model="numpy")
def _build_reverse(n_flow, nl_start, nl_j, rev_start, rev_pair):
    """For each flowing j, the pairs where it is the second particle (ascending pair index).
    Only the normal model's threaded closing pass reads it (_gather_finish); the rotating models
    sum by Newton's third law and keep a one-entry ``rev_pair`` (Engine._alloc): nothing to
    build then."""
    m = nl_start[n_flow]
    if rev_pair.shape[0] < m:
        return
    for p in range(n_flow + 1):
        rev_start[p] = 0
    for k in range(m):
        j = nl_j[k]
        if j < n_flow:
            rev_start[j + 1] += 1
    for p in range(n_flow):
        rev_start[p + 1] += rev_start[p]
    fill = rev_start[:n_flow].copy()
    for i in range(n_flow):
        for k in range(nl_start[i], nl_start[i + 1]):
            j = nl_j[k]
            if j < n_flow:
                rev_pair[fill[j]] = k
                fill[j] += 1


@njit(cache=True, error_model="numpy")
def _take(a, order, n):
    """Entries 0 .. n - 1 of the 1-d ``a`` put in ``order`` (entry r gets old entry order[r]).
    Plain loops here and in _take_rows: ``a[:n] = a[:n][order]`` (fancy indexing) took ~5 s
    longer to compile."""
    old = a[:n].copy()
    for r in range(n):
        a[r] = old[order[r]]


@njit(cache=True, error_model="numpy")
def _take_rows(a, order, n):
    """Rows 0 .. n - 1 of the (N, 3) ``a`` put in ``order``, as _take."""
    old = a[:n].copy()
    for r in range(n):
        q = order[r]
        a[r, 0] = old[q, 0]
        a[r, 1] = old[q, 1]
        a[r, 2] = old[q, 2]


@njit(cache=True, error_model="numpy")
def renumber(n_flow, carry, pos, vel, omega, radius, inv_mass, inv_inertia, acc, alpha, x_ref, disp2,
             wall_hist, wall_f, wall_t, F, T, ovr, ovk, ids, nl_start, nl_j, hist, scratch_start, scratch_j,
             scratch_hist):
    """Number the flowing particles from the bottom up again (stable sort by height).

    The flow mixes them vertically, and rows far apart in height then share contacts: each
    thread's chunk of rows stops being a layer and the threaded step loses most of its gain
    (docs/dem.md, "Long runs lose the bottom-up numbering"). Every per-particle array is
    permuted and ``ids`` (row -> particle number of dem.build) with them; the fixed particles
    keep their rows. With ``carry`` (friction) the neighbour list is rewritten in the new
    numbering so that the next build carries the springs: a pair whose order flips moves to
    the other particle's row with minus its spring (delta_t is the first particle's
    displacement relative to the second's). Already in order (e.g. a retry after TABLE_FULL):
    nothing changes. Returns whether anything moved.
    """
    order = np.argsort(pos[:n_flow, 2], kind="mergesort")
    moved = False
    for r in range(n_flow):
        if order[r] != r:
            moved = True
            break
    if not moved:
        return False
    for a in (pos, vel, omega, acc, alpha, x_ref, wall_hist, wall_f, wall_t, F, T):
        _take_rows(a, order, n_flow)
    for a in (radius, inv_mass, inv_inertia, disp2, ovr):
        _take(a, order, n_flow)
    _take(ovk, order, n_flow)
    _take(ids, order, n_flow)
    if not carry:
        return True
    inv = np.empty(n_flow, np.int64)
    for r in range(n_flow):
        inv[order[r]] = r
    m = nl_start[n_flow]
    for r in range(n_flow + 1):
        scratch_start[r] = 0
    for a in range(n_flow):
        for k in range(nl_start[a], nl_start[a + 1]):
            b = nl_j[k]
            row = inv[a] if b >= n_flow else min(inv[a], inv[b])
            scratch_start[row + 1] += 1
    for r in range(n_flow):
        scratch_start[r + 1] += scratch_start[r]
    fill = scratch_start[:n_flow].copy()
    for a in range(n_flow):
        for k in range(nl_start[a], nl_start[a + 1]):
            b = nl_j[k]
            pa = inv[a]
            sign = 1.0
            if b >= n_flow:
                row, partner = pa, b
            else:
                pb = inv[b]
                if pa < pb:
                    row, partner = pa, pb
                else:
                    row, partner, sign = pb, pa, -1.0
            q = fill[row]
            fill[row] += 1
            scratch_j[q] = partner
            for c in range(3):
                scratch_hist[q, c] = sign * hist[k, c]
    for r in range(n_flow + 1):
        nl_start[r] = scratch_start[r]
    for k in range(m):
        nl_j[k] = scratch_j[k]
        for c in range(3):
            hist[k, c] = scratch_hist[k, c]
    return True


@njit(cache=True, error_model="numpy")
def rebuild(pos, vel, radius, n_flow, n_total, params, nl_start, nl_j, hist, rev_start, rev_pair,
            scratch_start, scratch_j, scratch_hist, x_ref, frame, carry, info):
    """Rebuild the neighbour list from the current positions (wrapping them into the box), and
    the reference frame of the next rebuild test (_set_frame).

    Returns OK, or TABLE_FULL (nothing modified; ``info[0]`` = entries needed).
    """
    L = params[P_L]
    W = params[P_W]
    skin = params[P_SKIN]
    rmax = radius[0]
    rmin = radius[0]
    for i in range(n_total):
        rmax = max(rmax, radius[i])
        rmin = min(rmin, radius[i])
    cs = 0.5 * (rmin + rmax + skin)   # half the reach of the smallest particle: see _neigh_row
    # wrap into the box first on a copy of x, y (nothing is modified before the count succeeds)
    wx = np.empty((n_total, 3))
    for i in range(n_total):
        x = pos[i, 0] - L * math.floor(pos[i, 0] / L)
        y = pos[i, 1] - W * math.floor(pos[i, 1] / W)
        if x >= L:
            x -= L
        if y >= W:
            y -= W
        wx[i, 0] = x
        wx[i, 1] = y
        wx[i, 2] = pos[i, 2]
    nx, ny, nz, cx, cy, zmin = _cell_grid(wx, n_total, L, W, cs)
    # an axis that even the smallest reach spans is not split: its cells would all be scanned
    # anyway, and unsplit, a run of cells along x (or the whole z range) is one scan
    smallest = 2.0 * rmin + skin
    if 2 * int(math.ceil(smallest / cx)) + 1 >= nx:
        nx = 1
        cx = L
    if 2 * int(math.ceil(smallest / cy)) + 1 >= ny:
        ny = 1
        cy = W
    cell_of, cstart, order = _cell_sort(wx, n_total, nx, ny, nz, cx, cy, cs, zmin)
    cpos = np.empty((n_total, 4))
    for q in range(n_total):
        j = order[q]
        cpos[q, 0] = wx[j, 0]
        cpos[q, 1] = wx[j, 1]
        cpos[q, 2] = wx[j, 2]
        cpos[q, 3] = radius[j]
    counts = np.empty(n_flow, np.int64)
    buf = np.empty((n_flow, ROW_BUF), np.int64)
    _rows_to_buf(wx, radius, cell_of, cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz, cx, cy, cs,
                 counts, buf)
    total = 0
    longest = 0
    for i in range(n_flow):
        total += counts[i]
        longest = max(longest, counts[i])
    if total > nl_j.shape[0]:
        info[0] = total
        return TABLE_FULL
    m_old = nl_start[n_flow]
    if carry:
        for i in range(n_flow + 1):
            scratch_start[i] = nl_start[i]
        for k in range(m_old):
            scratch_j[k] = nl_j[k]
            scratch_hist[k, 0] = hist[k, 0]
            scratch_hist[k, 1] = hist[k, 1]
            scratch_hist[k, 2] = hist[k, 2]
    nl_start[0] = 0
    for i in range(n_flow):
        nl_start[i + 1] = nl_start[i] + counts[i]
    if longest <= ROW_BUF:
        _buf_to_rows(n_flow, buf, nl_start, nl_j)
    else:  # a long row (dense or very polydisperse): second pass straight into the table
        _fill_rows(wx, radius, cell_of, cpos, order, cstart, n_flow, L, W, skin, rmax, nx, ny, nz, cx, cy, cs,
                   nl_start, nl_j)
    if carry:
        _carry_history(n_flow, scratch_start, scratch_j, scratch_hist, nl_start, nl_j, hist)
    elif hist.shape[0] >= total:
        for k in range(total):
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
    _build_reverse(n_flow, nl_start, nl_j, rev_start, rev_pair)
    for i in range(n_total):
        pos[i, 0] = wx[i, 0]
        pos[i, 1] = wx[i, 1]
    for i in range(n_flow):
        x_ref[i, 0] = pos[i, 0]
        x_ref[i, 1] = pos[i, 1]
        x_ref[i, 2] = pos[i, 2]
    _set_frame(pos, vel, n_flow, n_total, skin, rmax, frame)
    return OK


@njit(cache=True, error_model="numpy")
def _set_frame(pos, vel, n_flow, n_total, skin, rmax, frame):
    """The frame the next rebuild test measures displacements in: the least-squares fit
    u(z) = a + b z of the flowing particles' horizontal velocities (a shear flow's mean profile).

    The test (_set_limit) is exact for any a, b: with e_i = d_i - u(z_i) tau (d_i the displacement
    since the build, z_i the height then, tau the time since), a pair not listed
    (|r_ij| >= R_ij + skin at the build) can touch only if |e_i - e_j| + |b| |dz_ij| tau >= skin,
    and touching needs |dz_ij| < R_ij + skin, so no pair is missed while
    2 max(|e_i|, |u(z_base)| tau) + |b| (2 r_max + skin) tau < skin (the base has d = 0).
    In a chute the plain test (|d_i| < skin / 2) rebuilt every 10 steps late in a deep run, on
    the surface grains' speed; this frame leaves the fluctuations about the mean profile: ~2.6x
    fewer builds (measured, issue 3).
    """
    for c in range(N_FRAME):
        frame[c] = 0.0
    if n_flow == 0:
        return
    zm = 0.0
    ux = 0.0
    uy = 0.0
    for i in range(n_flow):
        zm += pos[i, 2]
        ux += vel[i, 0]
        uy += vel[i, 1]
    zm /= n_flow
    ux /= n_flow
    uy /= n_flow
    szz = 0.0
    szx = 0.0
    szy = 0.0
    for i in range(n_flow):
        dz = pos[i, 2] - zm
        szz += dz * dz
        szx += dz * (vel[i, 0] - ux)
        szy += dz * (vel[i, 1] - uy)
    bx = 0.0
    by = 0.0
    if szz > 1e-12 * n_flow:
        bx = szx / szz
        by = szy / szz
    ax = ux - bx * zm
    ay = uy - by * zm
    if not (abs(ax) + abs(ay) + abs(bx) + abs(by) < 1e300):   # non-finite state: the plain test
        return
    ub = 0.0
    for j in range(n_flow, n_total):
        z = pos[j, 2]
        ub = max(ub, math.sqrt((ax + bx * z) ** 2 + (ay + by * z) ** 2))
    frame[F_AX] = ax
    frame[F_AY] = ay
    frame[F_BX] = bx
    frame[F_BY] = by
    frame[F_UB] = ub
    frame[F_SPAN] = math.sqrt(bx * bx + by * by) * (2.0 * rmax + skin)


@njit(cache=True, error_model="numpy")
def _set_limit(frame, params, since):
    """F_TAU and F_LIM for the closing pass: the next drift is the (since + 1)-th after the build.
    F_LIM = -1 (a rebuild now) once the frame's own terms use up the skin (see _set_frame)."""
    tau = (since + 1) * params[P_DT]
    frame[F_TAU] = tau
    h = 0.5 * (params[P_SKIN] - frame[F_SPAN] * tau)
    if h <= 0.0 or frame[F_UB] * tau > h:
        frame[F_LIM] = -1.0
    else:
        frame[F_LIM] = h * h


# ----------------------------------------------------------------------------- forces
@njit(cache=True, error_model="numpy", inline="always")
def _geom(xi, yi, zi, ri, j, pos, radius, L, W, hL, hW):
    """Minimum-image geometry of pair (i, j), i given by its centre and radius: (touching, n, r, overlap)."""
    dx = _min_image(xi - pos[j, 0], L, hL)
    dy = _min_image(yi - pos[j, 1], W, hW)
    dz = zi - pos[j, 2]
    R = ri + radius[j]
    r2 = dx * dx + dy * dy + dz * dz
    if r2 >= R * R:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    r = math.sqrt(r2)
    inv = 1.0 / r
    return True, dx * inv, dy * inv, dz * inv, r, R - r


@njit(cache=True, error_model="numpy", inline="always")
def _tangential(fric, dt, kt, gt, mu, fn, nx_, ny_, nz_, r, aip, ajp, ddx, ddy, ddz, vn,
                wxi, wyi, wzi, wxj, wyj, wzj, hx, hy, hz):
    """Tangential force (eq. 1 spring + dashpot, Coulomb cap) and the new spring.

    Returns (ftx, fty, ftz, cx, cy, cz, hx, hy, hz) with c = n x f_t (torque on i is -a_i' c).
    """
    sx = aip * wxi + ajp * wxj
    sy = aip * wyi + ajp * wyj
    sz = aip * wzi + ajp * wzj
    vtx = ddx - vn * nx_ - (sy * nz_ - sz * ny_)
    vty = ddy - vn * ny_ - (sz * nx_ - sx * nz_)
    vtz = ddz - vn * nz_ - (sx * ny_ - sy * nx_)
    fmax = mu * abs(fn)
    if fric:
        # rotate the spring into the current tangent plane at constant length
        hn = hx * nx_ + hy * ny_ + hz * nz_
        if hn != 0.0:
            h2 = hx * hx + hy * hy + hz * hz
            hx -= hn * nx_
            hy -= hn * ny_
            hz -= hn * nz_
            p2 = hx * hx + hy * hy + hz * hz
            if p2 > 0.0:
                sc = math.sqrt(h2 / p2)
                hx *= sc
                hy *= sc
                hz *= sc
        ftx = -kt * hx - gt * vtx
        fty = -kt * hy - gt * vty
        ftz = -kt * hz - gt * vtz
        ft2 = ftx * ftx + fty * fty + ftz * ftz
        if ft2 > fmax * fmax:
            sc = fmax / math.sqrt(ft2)
            ftx *= sc
            fty *= sc
            ftz *= sc
            if kt > 0.0:
                hx = -(ftx + gt * vtx) / kt
                hy = -(fty + gt * vty) / kt
                hz = -(ftz + gt * vtz) / kt
        # eq. (1): d delta/dt = v_t - (delta . v_ij) r_ij / r^2
        dv = (hx * ddx + hy * ddy + hz * ddz) / r
        hx += dt * (vtx - dv * nx_)
        hy += dt * (vty - dv * ny_)
        hz += dt * (vtz - dv * nz_)
    else:
        ftx = -gt * vtx
        fty = -gt * vty
        ftz = -gt * vtz
        ft2 = ftx * ftx + fty * fty + ftz * ftz
        if ft2 > fmax * fmax:
            sc = fmax / math.sqrt(ft2)
            ftx *= sc
            fty *= sc
            ftz *= sc
    cx_ = ny_ * ftz - nz_ * fty
    cy_ = nz_ * ftx - nx_ * ftz
    cz_ = nx_ * fty - ny_ * ftx
    return ftx, fty, ftz, cx_, cy_, cz_, hx, hy, hz


@njit(cache=True, error_model="numpy", inline="always")
def _normal_pair(xi, yi, zi, ri, vxi, vyi, vzi, j, pos, vel, radius, L, W, hL, hW, kn, gn):
    t, nx_, ny_, nz_, r, delta = _geom(xi, yi, zi, ri, j, pos, radius, L, W, hL, hW)
    if not t:
        return False, 0.0, 0.0, 0.0, 0.0
    vn = (vxi - vel[j, 0]) * nx_ + (vyi - vel[j, 1]) * ny_ + (vzi - vel[j, 2]) * nz_
    fn = kn * delta - gn * vn
    return True, fn * nx_, fn * ny_, fn * nz_, delta / (2.0 * min(ri, radius[j]))


@njit(cache=True, error_model="numpy", inline="always")
def _normal_wall(i, pos, vel, radius, kn, gn, wz):
    h = pos[i, 2] - wz
    ri = radius[i]
    if h >= ri:
        return False, 0.0, 0.0
    delta = ri - h
    return True, kn * delta - gn * vel[i, 2], delta / (2.0 * ri)


@njit(cache=True, error_model="numpy", parallel=True)
def _forces_normal_serial(store, pos, vel, radius, n_flow, params, nl_start, nl_j, pf, F, wall_f, ovr, ovk):
    L = params[P_L]
    W = params[P_W]
    hL = 0.5 * L
    hW = 0.5 * W
    kn = params[P_KN]
    gn = params[P_GN]
    wall = params[P_WALL] != 0.0
    wz = params[P_WALLZ]
    un = np.uint64(n_flow)
    for i in prange(n_flow):
        F[i, 0] = 0.0
        F[i, 1] = 0.0
        F[i, 2] = 0.0
    for i in range(n_flow):
        worst = 0.0
        wk = -1
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        ri = radius[i]
        vxi = vel[i, 0]
        vyi = vel[i, 1]
        vzi = vel[i, 2]
        # all pairs where i is j came in earlier rows: F[i] holds their sum, own terms follow
        ax = F[i, 0]
        ay = F[i, 1]
        az = F[i, 2]
        for k in range(np.uint64(nl_start[i]), np.uint64(nl_start[i + 1])):
            j = np.uint64(nl_j[k])   # unsigned: no negative-index wrap (see _forces_rot_chunks)
            t, gx, gy, gz, rat = _normal_pair(xi, yi, zi, ri, vxi, vyi, vzi, j, pos, vel, radius, L, W, hL, hW, kn, gn)
            if store:
                pf[k, 0] = gx
                pf[k, 1] = gy
                pf[k, 2] = gz
            if not t:
                continue
            if rat > worst:
                worst = rat
                wk = np.int64(k)
            ax += gx
            ay += gy
            az += gz
            if j < un:
                F[j, 0] -= gx
                F[j, 1] -= gy
                F[j, 2] -= gz
        fz = 0.0
        if wall:
            t, fz, rat = _normal_wall(i, pos, vel, radius, kn, gn, wz)
            if t and rat > worst:
                worst = rat
                wk = -2
        wall_f[i, 2] = fz
        F[i, 0] = ax
        F[i, 1] = ay
        F[i, 2] = az + fz
        ovr[i] = worst
        ovk[i] = wk


@njit(cache=True, error_model="numpy", parallel=True)
def _forces_normal_rows(pos, vel, radius, n_flow, params, nl_start, nl_j, pf, touch, wall_f, ovr, ovk):
    L = params[P_L]
    W = params[P_W]
    hL = 0.5 * L
    hW = 0.5 * W
    kn = params[P_KN]
    gn = params[P_GN]
    wall = params[P_WALL] != 0.0
    wz = params[P_WALLZ]
    for i in prange(n_flow):
        worst = 0.0
        wk = -1
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        ri = radius[i]
        vxi = vel[i, 0]
        vyi = vel[i, 1]
        vzi = vel[i, 2]
        for k in range(np.uint64(nl_start[i]), np.uint64(nl_start[i + 1])):
            j = np.uint64(nl_j[k])   # unsigned: no negative-index wrap (see _forces_rot_chunks)
            t, gx, gy, gz, rat = _normal_pair(xi, yi, zi, ri, vxi, vyi, vzi, j, pos, vel, radius, L, W, hL, hW, kn, gn)
            pf[k, 0] = gx
            pf[k, 1] = gy
            pf[k, 2] = gz
            touch[k] = t
            if t and rat > worst:
                worst = rat
                wk = np.int64(k)
        fz = 0.0
        if wall:
            t, fz, rat = _normal_wall(i, pos, vel, radius, kn, gn, wz)
            if t and rat > worst:
                worst = rat
                wk = -2
        wall_f[i, 2] = fz
        ovr[i] = worst
        ovk[i] = wk


@njit(cache=True, error_model="numpy", inline="always")
def _rot_pair(fric, xi, yi, zi, ri, vxi, vyi, vzi, wxi, wyi, wzi, j, k, pos, vel, omega, radius, hist,
              L, W, hL, hW, dt, kn, gn, kt, gt, mu):
    """Force on i from j and the torques on both; updates hist[k] (friction)."""
    t, nx_, ny_, nz_, r, delta = _geom(xi, yi, zi, ri, j, pos, radius, L, W, hL, hW)
    if not t:
        if fric:
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    rj = radius[j]
    ddx = vxi - vel[j, 0]
    ddy = vyi - vel[j, 1]
    ddz = vzi - vel[j, 2]
    vn = ddx * nx_ + ddy * ny_ + ddz * nz_
    fn = kn * delta - gn * vn
    aip = ri - 0.5 * delta
    ajp = rj - 0.5 * delta
    if fric:
        hx = hist[k, 0]
        hy = hist[k, 1]
        hz = hist[k, 2]
    else:
        hx = 0.0
        hy = 0.0
        hz = 0.0
    ftx, fty, ftz, cx_, cy_, cz_, hx, hy, hz = _tangential(
        fric, dt, kt, gt, mu, fn, nx_, ny_, nz_, r, aip, ajp, ddx, ddy, ddz, vn,
        wxi, wyi, wzi, omega[j, 0], omega[j, 1], omega[j, 2], hx, hy, hz)
    if fric:
        hist[k, 0] = hx
        hist[k, 1] = hy
        hist[k, 2] = hz
    return (True, fn * nx_ + ftx, fn * ny_ + fty, fn * nz_ + ftz, -aip * cx_, -aip * cy_, -aip * cz_,
            -ajp * cx_, -ajp * cy_, -ajp * cz_, delta / (2.0 * min(ri, rj)))


@njit(cache=True, error_model="numpy", inline="always")
def _rot_wall(fric, i, pos, vel, omega, radius, wall_hist, wz, dt, kn, gn, kt, gt, mu):
    """Force and torque on i from the flat wall (normal +z, infinite mass, at rest)."""
    h = pos[i, 2] - wz
    ri = radius[i]
    if h >= ri:
        wall_hist[i, 0] = 0.0
        wall_hist[i, 1] = 0.0
        wall_hist[i, 2] = 0.0
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    delta = ri - h
    ddx = vel[i, 0]
    ddy = vel[i, 1]
    ddz = vel[i, 2]
    fn = kn * delta - gn * ddz
    aip = ri - 0.5 * delta
    ftx, fty, ftz, cx_, cy_, cz_, hx, hy, hz = _tangential(
        fric, dt, kt, gt, mu, fn, 0.0, 0.0, 1.0, h, aip, 0.0, ddx, ddy, ddz, ddz,
        omega[i, 0], omega[i, 1], omega[i, 2], 0.0, 0.0, 0.0, wall_hist[i, 0], wall_hist[i, 1], wall_hist[i, 2])
    if fric:
        wall_hist[i, 0] = hx
        wall_hist[i, 1] = hy
        wall_hist[i, 2] = hz
    return True, ftx, fty, fn + ftz, -aip * cx_, -aip * cy_, -aip * cz_, delta / (2.0 * ri)


@njit(cache=True, error_model="numpy", inline="always")
def _add_reaction(F, T, j, gx, gy, gz, tjx, tjy, tjz):
    """Newton's third law: row j gets -g and its torque of the pair (into F, T)."""
    F[j, 0] -= gx
    F[j, 1] -= gy
    F[j, 2] -= gz
    T[j, 0] += tjx
    T[j, 1] += tjy
    T[j, 2] += tjz


@njit(cache=True, error_model="numpy", parallel=True)
def _forces_rot_chunks(store, fric, chunks, pos, vel, omega, radius, n_flow, params, nl_start, nl_j, hist,
                       wall_hist, pf, Fg, Tg, Fb, Tb, wall_f, wall_t, ovr, ovk):
    """Newton-3 force pass, one chunk of rows [a, b) per thread (no races): the terms of its own
    rows go straight into F, T (no other chunk writes there: partners are j > i), the terms of
    later rows j >= b into the chunk's buffers Fb[c], Tb[c], and the highest such row into
    chunks[nchunk + 1 + c] (-1: none). With rows numbered from the bottom up (dem.build) those
    are the few rows just above the chunk. _reduce_finish adds the buffers, in chunk order, to
    the rows that have them and zeroes them. Same bytes for the same number of chunks. One
    thread is one chunk [0, n_flow): every partner is then an own row, nothing is buffered."""
    L = params[P_L]
    W = params[P_W]
    hL = 0.5 * L
    hW = 0.5 * W
    dt = params[P_DT]
    kn = params[P_KN]
    gn = params[P_GN]
    kt = params[P_KT]
    gt = params[P_GT]
    mu = params[P_MU]
    wall = params[P_WALL] != 0.0
    wz = params[P_WALLZ]
    nchunk = Fb.shape[0]
    one = np.uint64(1)
    un = np.uint64(n_flow)
    for ch in prange(nchunk):
        F = Fb[ch]
        T = Tb[ch]
        # unsigned indices: numba then skips the negative-index wrap on every array access
        # (measured 35% of a loop like this one, issue 3)
        a = np.uint64(chunks[ch])
        b = np.uint64(chunks[ch + 1])
        for i in range(a, b):
            for c in range(3):
                Fg[i, c] = 0.0
                Tg[i, c] = 0.0
        hi = -1
        for i in range(a, b):
            worst = 0.0
            wk = -1
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            ri = radius[i]
            vxi = vel[i, 0]
            vyi = vel[i, 1]
            vzi = vel[i, 2]
            wxi = omega[i, 0]
            wyi = omega[i, 1]
            wzi = omega[i, 2]
            # pairs where i is j in earlier rows of this chunk are in Fg[i], Tg[i]; own terms follow
            ax = Fg[i, 0]
            ay = Fg[i, 1]
            az = Fg[i, 2]
            bx = Tg[i, 0]
            by = Tg[i, 1]
            bz = Tg[i, 2]
            for k in range(np.uint64(nl_start[i]), np.uint64(nl_start[i + one])):
                j = np.uint64(nl_j[k])
                t, gx, gy, gz, tix, tiy, tiz, tjx, tjy, tjz, rat = _rot_pair(
                    fric, xi, yi, zi, ri, vxi, vyi, vzi, wxi, wyi, wzi, j, k, pos, vel, omega, radius, hist,
                    L, W, hL, hW, dt, kn, gn, kt, gt, mu)
                if store:
                    pf[k, 0] = gx
                    pf[k, 1] = gy
                    pf[k, 2] = gz
                if not t:
                    continue
                if rat > worst:
                    worst = rat
                    wk = np.int64(k)
                ax += gx
                ay += gy
                az += gz
                bx += tix
                by += tiy
                bz += tiz
                if j < b:
                    _add_reaction(Fg, Tg, j, gx, gy, gz, tjx, tjy, tjz)
                elif j < un:
                    _add_reaction(F, T, j, gx, gy, gz, tjx, tjy, tjz)
                    if np.int64(j) > hi:
                        hi = np.int64(j)
            if wall:
                t, gx, gy, gz, tix, tiy, tiz, rat = _rot_wall(fric, i, pos, vel, omega, radius, wall_hist, wz,
                                                              dt, kn, gn, kt, gt, mu)
                if t and rat > worst:
                    worst = rat
                    wk = -2
            else:
                gx = gy = gz = tix = tiy = tiz = 0.0
            if store:   # read only by contact_list (as pf): the step's sums take them from registers
                wall_f[i, 0] = gx
                wall_f[i, 1] = gy
                wall_f[i, 2] = gz
                wall_t[i, 0] = tix
                wall_t[i, 1] = tiy
                wall_t[i, 2] = tiz
            Fg[i, 0] = ax + gx
            Fg[i, 1] = ay + gy
            Fg[i, 2] = az + gz
            Tg[i, 0] = bx + tix
            Tg[i, 1] = by + tiy
            Tg[i, 2] = bz + tiz
            ovr[i] = worst
            ovk[i] = wk
        chunks[nchunk + 1 + ch] = hi


# ----------------------------------------------------------------------------- integration
@njit(cache=True, error_model="numpy", inline="always")
def _kick_drift_from(rot, i, pos, vel, omega, ax, ay, az, bx, by, bz, dt, h):
    """The opening half kick and the drift of particle i with its accelerations (a, and b for
    the spin) given: read from acc, alpha (_kick_drift_one), or straight from the fused closing
    pass, which stores those only when they will be read (_finish_one)."""
    v = vel[i, 0] + h * ax
    vel[i, 0] = v
    pos[i, 0] = pos[i, 0] + dt * v
    v = vel[i, 1] + h * ay
    vel[i, 1] = v
    pos[i, 1] = pos[i, 1] + dt * v
    v = vel[i, 2] + h * az
    vel[i, 2] = v
    pos[i, 2] = pos[i, 2] + dt * v
    if rot:
        omega[i, 0] = omega[i, 0] + h * bx
        omega[i, 1] = omega[i, 1] + h * by
        omega[i, 2] = omega[i, 2] + h * bz


@njit(cache=True, error_model="numpy", inline="always")
def _kick_drift_one(rot, i, pos, vel, omega, acc, alpha, dt, h):
    """The opening half kick and the drift of particle i."""
    bx = by = bz = 0.0
    if rot:
        bx = alpha[i, 0]
        by = alpha[i, 1]
        bz = alpha[i, 2]
    _kick_drift_from(rot, i, pos, vel, omega, acc[i, 0], acc[i, 1], acc[i, 2], bx, by, bz, dt, h)


@njit(cache=True, error_model="numpy", parallel=True)
def _kick_drift(rot, pos, vel, omega, acc, alpha, n_flow, dt):
    h = 0.5 * dt
    for i in prange(n_flow):
        _kick_drift_one(rot, i, pos, vel, omega, acc, alpha, dt, h)


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations(rot, i, fx, fy, fz, tx, ty, tz, gx, gy, gz, inv_mass, inv_inertia):
    """Particle i's linear and angular accelerations from its total force and torque (the
    angular ones 0 for the normal model)."""
    im = inv_mass[i]
    b0 = b1 = b2 = 0.0
    if rot:
        ii = inv_inertia[i]
        b0 = tx * ii
        b1 = ty * ii
        b2 = tz * ii
    return fx * im + gx, fy * im + gy, fz * im + gz, b0, b1, b2


@njit(cache=True, error_model="numpy", inline="always")
def _finish_one(rot, i, fx, fy, fz, tx, ty, tz, dt, h, gx, gy, gz, inv_mass, inv_inertia, pos, vel, omega,
                acc, alpha, x_ref, frame, disp2, kick, keep=True):
    """Particle i's accelerations (returned; stored in acc, alpha if ``keep``), closing half
    kick and disp2."""
    ax, ay, az, b0, b1, b2 = _accelerations(rot, i, fx, fy, fz, tx, ty, tz, gx, gy, gz, inv_mass, inv_inertia)
    if keep:
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
    vx = vel[i, 0] + kick * ax
    vy = vel[i, 1] + kick * ay
    vz = vel[i, 2] + kick * az
    vel[i, 0] = vx
    vel[i, 1] = vy
    vel[i, 2] = vz
    if rot:
        if keep:
            alpha[i, 0] = b0
            alpha[i, 1] = b1
            alpha[i, 2] = b2
        omega[i, 0] = omega[i, 0] + kick * b0
        omega[i, 1] = omega[i, 1] + kick * b1
        omega[i, 2] = omega[i, 2] + kick * b2
    tau = frame[F_TAU]
    zr = x_ref[i, 2]
    ex = pos[i, 0] + dt * (vx + h * ax) - x_ref[i, 0] - tau * (frame[F_AX] + frame[F_BX] * zr)
    ey = pos[i, 1] + dt * (vy + h * ay) - x_ref[i, 1] - tau * (frame[F_AY] + frame[F_BY] * zr)
    ez = pos[i, 2] + dt * (vz + h * az) - x_ref[i, 2]
    disp2[i] = ex * ex + ey * ey + ez * ez
    return ax, ay, az, b0, b1, b2


@njit(cache=True, error_model="numpy", parallel=True)
def _acc_from_forces(n_flow, params, F, T, inv_mass, inv_inertia, acc, alpha):
    """acc, alpha of a rotating model from the totals F, T (_accelerations, as _finish_one: the
    same bytes), after a fused closing pass that did not store them (run_steps: before a list
    build, which reads acc, and on an alarm)."""
    gx = params[P_GX]
    gy = params[P_GY]
    gz = params[P_GZ]
    for i in prange(n_flow):
        (acc[i, 0], acc[i, 1], acc[i, 2], alpha[i, 0], alpha[i, 1],
         alpha[i, 2]) = _accelerations(True, i, F[i, 0], F[i, 1], F[i, 2], T[i, 0], T[i, 1], T[i, 2], gx, gy, gz,
                                       inv_mass, inv_inertia)


@njit(cache=True, error_model="numpy", inline="always")
def _tally_limits(params, frame):
    """(max overlap, lost level, allowed squared displacement) for _verdict."""
    return params[P_MAXOV], params[P_LOSTZ], frame[F_LIM]


@njit(cache=True, error_model="numpy", inline="always")
def _verdict(dsum, dmax, omax, zmin, maxov, lostz, lim):
    """(alarm, moved), each 0 or 1, from a threaded closing pass's reductions over the
    particles (dsum, dmax: the sum and the largest of disp2; omax: the largest overlap ratio;
    zmin: the lowest z): alarm if _checks would flag one (non-finite: a NaN or inf spoils the
    sum; an overlap beyond the limit; below the lost level), else moved if the next drift takes
    one beyond half the skin (a rebuild is due). Reduced inside the pass so the serial _checks
    runs only on an alarm, to find the culprit; four reductions cost less there than counting
    per particle (issue 3). Each pass accumulates them in its loop body itself: numba
    recognises a prange reduction only as ``x += ...`` or ``x = max(x, ...)`` there."""
    if not (dsum < 1e300) or omax > maxov or zmin < lostz:
        return 1, 0
    return 0, 1 if dmax > lim else 0


@njit(cache=True, error_model="numpy", parallel=True)
def _finish(rot, n_flow, params, F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2,
            ovr, kick):
    """Accelerations from the total forces, the closing half kick, and the next drift's displacement.

    disp2[i] = |x_i(next step) - x_ref_i - u(z_ref_i) tau|^2 (the displacement after the next
    drift, computed exactly as _kick_drift will, less the frame's: _set_frame) decides the next
    rebuild. Returns (alarm, moved) as _verdict, from the same four reductions as the threaded
    closing passes (run _checks only on an alarm): counting alarms here per particle had been
    measured slower than a serial _checks scan after every step (issue 3).
    """
    dt = params[P_DT]
    h = 0.5 * dt
    gx = params[P_GX]
    gy = params[P_GY]
    gz = params[P_GZ]
    maxov, lostz, lim = _tally_limits(params, frame)
    dsum = 0.0
    dmax = 0.0
    omax = 0.0
    zmin = np.inf
    for i in prange(n_flow):
        _finish_one(rot, i, F[i, 0], F[i, 1], F[i, 2], T[i, 0], T[i, 1], T[i, 2], dt, h, gx, gy, gz,
                    inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2, kick)
        d = disp2[i]
        dsum += d
        dmax = max(dmax, d)
        omax = max(omax, ovr[i])
        zmin = min(zmin, pos[i, 2])
    return _verdict(dsum, dmax, omax, zmin, maxov, lostz, lim)


@njit(cache=True, error_model="numpy", parallel=True)
def _gather_finish(n_flow, params, nl_start, pf, touch, rev_start, rev_pair, wall_f, F, inv_mass, inv_inertia, pos,
                   vel, omega, acc, alpha, x_ref, frame, disp2, ovr, kick):
    """The normal model's threaded closing pass: each particle gathers its pair forces (pairs
    where it is j, by the reverse index, then its own row, then the wall: the serial pass's
    order, so the same bytes) and _finish_one. Returns (alarm, moved) as _verdict."""
    dt = params[P_DT]
    h = 0.5 * dt
    gx = params[P_GX]
    gy = params[P_GY]
    gz = params[P_GZ]
    maxov, lostz, lim = _tally_limits(params, frame)
    dsum = 0.0
    dmax = 0.0
    omax = 0.0
    zmin = np.inf
    for i in prange(n_flow):
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for q in range(rev_start[i], rev_start[i + 1]):
            k = rev_pair[q]
            if touch[k]:
                fx -= pf[k, 0]
                fy -= pf[k, 1]
                fz -= pf[k, 2]
        for k in range(nl_start[i], nl_start[i + 1]):
            if touch[k]:
                fx += pf[k, 0]
                fy += pf[k, 1]
                fz += pf[k, 2]
        fz += wall_f[i, 2]
        F[i, 0] = fx
        F[i, 1] = fy
        F[i, 2] = fz
        _finish_one(False, i, fx, fy, fz, 0.0, 0.0, 0.0, dt, h, gx, gy, gz,
                    inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2, kick)
        d = disp2[i]
        dsum += d
        dmax = max(dmax, d)
        omax = max(omax, ovr[i])
        zmin = min(zmin, pos[i, 2])
    return _verdict(dsum, dmax, omax, zmin, maxov, lostz, lim)


@njit(cache=True, error_model="numpy", parallel=True)
def _reduce_finish(n_flow, params, chunk_start, Fb, Tb, F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha,
                   x_ref, frame, disp2, ovr, kick, drift):
    """The threaded rotating step's closing pass: add the earlier chunks' buffers (in chunk
    order) to F, T and zero what was read, then _finish_one; with ``drift``, also the next
    step's opening half kick and drift (as _kick_drift), so the step needs two parallel
    regions instead of three.

    Returns (alarm, moved) as _verdict. With ``drift`` it does not store acc, alpha (48 bytes a
    particle that nothing reads before the next pass overwrites them, but a list build's
    one-drift check, renumber and the checkpoint: run_steps recomputes them from F, T with
    _acc_from_forces before those; the same bytes).

    This pass streams ~300 bytes a particle, and two threads do not stream twice as fast
    (issue 3), so it does what it must and no more: rows outside [chunk_start[1], the highest
    row any chunk buffered] skip the buffer loop and keep F, T as the force pass wrote them,
    and four reductions (_verdict) replaced the per-particle counts that cost ~30% of the
    pass. Same bytes as before (the same sums, the same decisions).
    """
    dt = params[P_DT]
    h = 0.5 * dt
    gx = params[P_GX]
    gy = params[P_GY]
    gz = params[P_GZ]
    maxov, lostz, lim = _tally_limits(params, frame)
    nchunk = Fb.shape[0]
    lo = chunk_start[1] if nchunk > 1 else n_flow
    hi = -1
    for cb in range(nchunk - 1):
        hi = max(hi, chunk_start[nchunk + 1 + cb])
    dsum = 0.0
    dmax = 0.0
    omax = 0.0
    zmin = np.inf
    # by row, not by chunk: the same sums; a loop over a chunk's rows (bounds from an array)
    # paid the negative-index wrap and ran 1.4x slower, and with unsigned indices it was no
    # faster in the run than this (measured, issue 3)
    for i in prange(n_flow):
        fx = F[i, 0]
        fy = F[i, 1]
        fz = F[i, 2]
        tx = T[i, 0]
        ty = T[i, 1]
        tz = T[i, 2]
        if i >= lo and i <= hi:
            for cb in range(nchunk - 1):   # the earlier chunks' terms for this row, in chunk order
                if i < chunk_start[cb + 1]:
                    break
                if i > chunk_start[nchunk + 1 + cb]:
                    continue
                fx += Fb[cb, i, 0]
                fy += Fb[cb, i, 1]
                fz += Fb[cb, i, 2]
                tx += Tb[cb, i, 0]
                ty += Tb[cb, i, 1]
                tz += Tb[cb, i, 2]
                for c in range(3):
                    Fb[cb, i, c] = 0.0
                    Tb[cb, i, c] = 0.0
            F[i, 0] = fx
            F[i, 1] = fy
            F[i, 2] = fz
            T[i, 0] = tx
            T[i, 1] = ty
            T[i, 2] = tz
        ax, ay, az, b0, b1, b2 = _finish_one(True, i, fx, fy, fz, tx, ty, tz, dt, h, gx, gy, gz, inv_mass,
                                             inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2,
                                             kick, not drift)
        if drift:
            _kick_drift_from(True, i, pos, vel, omega, ax, ay, az, b0, b1, b2, dt, h)
        d = disp2[i]
        dsum += d
        dmax = max(dmax, d)
        omax = max(omax, ovr[i])
        zmin = min(zmin, pos[i, 2])
    return _verdict(dsum, dmax, omax, zmin, maxov, lostz, lim)


# measured cost weights of the rotating force pass (issue 3): a row ~10 ns, a listed pair that
# does not touch ~6.5 ns, a touching pair ~44 ns (the tangential spring); in units of ~3.3 ns
COST_ROW, COST_PAIR, COST_TOUCH = 3, 2, 11


@njit(cache=True, error_model="numpy")
def _set_chunks(n_flow, nl_start, nl_j, x_ref, pos, radius, params, chunk_start):
    """Split the rows into nchunk = (len(chunk_start) - 1) // 2 contiguous chunks of about equal
    cost (COST_*): touching pairs cost most, and the dense bottom of a chute has more of them,
    so counting listed pairs alone left the lower chunk ~30% heavier. Touching is judged at the
    positions of the last list build (x_ref; the base does not move), so the split depends only
    on the saved state and a resumed run splits as the uninterrupted one.
    chunk_start[nchunk + 1:] (each chunk's highest row above it) reset to -1."""
    nchunk = (chunk_start.shape[0] - 1) // 2   # then nchunk entries for _forces_rot_chunks
    chunk_start[0] = 0
    chunk_start[nchunk] = n_flow
    for c in range(nchunk):
        chunk_start[nchunk + 1 + c] = -1
    if nchunk == 1:
        return
    L = params[P_L]
    W = params[P_W]
    hL = 0.5 * L
    hW = 0.5 * W
    cost = np.empty(n_flow + 1, np.int64)   # cost[i]: rows before i
    cost[0] = 0
    for i in range(n_flow):
        w = COST_ROW
        for k in range(nl_start[i], nl_start[i + 1]):
            j = nl_j[k]
            pj = x_ref if j < n_flow else pos   # the base is not in x_ref (it does not move)
            dx = _min_image(x_ref[i, 0] - pj[j, 0], L, hL)
            dy = _min_image(x_ref[i, 1] - pj[j, 1], W, hW)
            dz = x_ref[i, 2] - pj[j, 2]
            R = radius[i] + radius[j]
            w += COST_PAIR
            if dx * dx + dy * dy + dz * dz < R * R:
                w += COST_TOUCH
        cost[i + 1] = cost[i] + w
    m = cost[n_flow]
    i = 0
    for c in range(1, nchunk):
        target = (m * c) // nchunk
        while i < n_flow and cost[i] < target:
            i += 1
        chunk_start[c] = i


@njit(cache=True, error_model="numpy")
def _forces(model, serial, store, pos, vel, omega, radius, n_flow, params, nl_start, nl_j, hist, wall_hist,
            pf, touch, F, T, wall_f, wall_t, ovr, ovk, chunk_start, Fb, Tb):
    """Contact forces. Rotating models: the chunked Newton-3 pass (one chunk per thread; one
    thread gives the totals F, T directly). Normal model: serial, the totals by Newton's third
    law; threaded, per-pair forces for _gather_finish. Each particle's sum has the same terms in
    the same order either way (pairs where it is j, ascending; its own row; the wall), so the
    normal model's bytes do not depend on the thread count."""
    if model == MODEL_NORMAL:
        if serial:
            _forces_normal_serial(store, pos, vel, radius, n_flow, params, nl_start, nl_j, pf, F, wall_f, ovr, ovk)
        else:
            _forces_normal_rows(pos, vel, radius, n_flow, params, nl_start, nl_j, pf, touch, wall_f, ovr, ovk)
    else:
        fric = model == MODEL_FRICTION
        _forces_rot_chunks(store, fric, chunk_start, pos, vel, omega, radius, n_flow, params, nl_start, nl_j,
                           hist, wall_hist, pf, F, T, Fb, Tb, wall_f, wall_t, ovr, ovk)


@njit(cache=True, error_model="numpy")
def _close(rot, serial, n_flow, params, nl_start, pf, touch, rev_start, rev_pair, wall_f, wall_t,
           F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2, ovr, kick, chunk_start,
           Fb, Tb, drift):
    """The step's closing half kick; ``drift`` (threaded rotating models only) fuses the next
    step's opening half kick and drift into the same pass. Returns (alarm, moved) as
    _verdict (run _checks only on an alarm)."""
    if serial:
        return _finish(rot, n_flow, params, F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame,
                       disp2, ovr, kick)
    if rot:
        return _reduce_finish(n_flow, params, chunk_start, Fb, Tb, F, T, inv_mass, inv_inertia, pos, vel, omega,
                              acc, alpha, x_ref, frame, disp2, ovr, kick, drift)
    return _gather_finish(n_flow, params, nl_start, pf, touch, rev_start, rev_pair, wall_f, F, inv_mass, inv_inertia,
                          pos, vel, omega, acc, alpha, x_ref, frame, disp2, ovr, kick)


@njit(cache=True, error_model="numpy")
def _checks(n_flow, params, frame, pos, radius, nl_start, nl_j, ovr, ovk, disp2, istate, info):
    """Serial checks after a step: overlap, non-finite, lost particles, next rebuild."""
    maxov = params[P_MAXOV]
    lostz = params[P_LOSTZ]
    lim = frame[F_LIM]
    worst = 0.0
    wi = -1
    need = False
    for i in range(n_flow):
        d = disp2[i]
        if not (d < 1e300):
            info[1] = i
            return NONFINITE
        if d > lim:
            need = True
        if ovr[i] > worst:
            worst = ovr[i]
            wi = i
        if pos[i, 2] < lostz:
            info[1] = i
            info[2] = pos[i, 2]
            return LOST
    if worst > maxov:
        k = ovk[wi]
        info[0] = worst
        info[1] = wi
        if k >= 0:
            j = nl_j[k]
            info[2] = j
            info[3] = worst * 2.0 * min(radius[wi], radius[j])
        else:
            info[2] = -1
            info[3] = worst * 2.0 * radius[wi]
        return OVERLAP
    if need:
        istate[I_REBUILD] = 1
    return OK


@njit(cache=True, error_model="numpy")
def prime(model, serial, pos, vel, omega, radius, inv_mass, inv_inertia, n_flow, params,
          nl_start, nl_j, hist, wall_hist, rev_start, rev_pair, pf, touch, F, T,
          wall_f, wall_t, ovr, ovk, acc, alpha, x_ref, frame, disp2, istate, info, chunk_start, Fb, Tb):
    """Forces and accelerations of the current state (no kick), before the first step."""
    _set_chunks(n_flow, nl_start, nl_j, x_ref, pos, radius, params, chunk_start)
    _set_limit(frame, params, istate[I_SINCE])
    # a run-time bool, as run_steps passes (a literal True or an omitted argument would compile
    # _forces and _close, with what they call, a second time: ~25 s of ~85 with an empty cache)
    store = n_flow >= 0
    _forces(model, serial, store, pos, vel, omega, radius, n_flow, params, nl_start, nl_j, hist, wall_hist,
            pf, touch, F, T, wall_f, wall_t, ovr, ovk, chunk_start, Fb, Tb)
    _close(model != MODEL_NORMAL, serial, n_flow, params, nl_start, pf, touch, rev_start, rev_pair,
           wall_f, wall_t, F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref, frame, disp2, ovr, 0.0,
           chunk_start, Fb, Tb, not store)
    return _checks(n_flow, params, frame, pos, radius, nl_start, nl_j, ovr, ovk, disp2, istate, info)


@njit(cache=True, error_model="numpy")
def run_steps(n_steps, model, serial, pos, vel, omega, radius, inv_mass, inv_inertia, n_flow, n_total, params,
              nl_start, nl_j, hist, wall_hist, rev_start, rev_pair, scratch_start, scratch_j, scratch_hist,
              pf, touch, F, T, wall_f, wall_t, ovr, ovk, acc, alpha, x_ref, frame, disp2, istate, info,
              chunk_start, Fb, Tb, ids):
    """Advance ``n_steps`` Velocity-Verlet steps. Returns (status, steps done).

    ``serial`` (one thread) sums forces by Newton's third law in one pass. Threaded, rotating
    models use one Newton-3 pass per chunk of rows into per-chunk buffers (one chunk per
    thread; same bytes for the same thread count); the normal model stores pair forces and
    gathers them (the same bytes as serial).
    Threaded rotating models fuse each step's closing half kick with the next step's opening
    half kick and drift (two parallel regions per step, not three), so their list is rebuilt
    after the drift rather than before it: valid either way (the list is built where the
    forces are evaluated), and the same arithmetic whether or not a call boundary falls
    between the two, so checkpoints still resume to the same bytes.
    On TABLE_FULL the state is at a step boundary and untouched: grow the table, call again
    (fused path: drifted, with the rebuild pending; the next call does not drift again).
    Every ``params[P_RENUM]``-th build first renumbers the flowing particles by height
    (:func:`renumber`; counted by I_NBUILDS, so a resumed run renumbers at the same steps).
    """
    dt = params[P_DT]
    rot = model != MODEL_NORMAL
    fused = rot and not serial
    half = 0.5 * params[P_SKIN]
    every = int(params[P_RENUM])
    _set_chunks(n_flow, nl_start, nl_j, x_ref, pos, radius, params, chunk_start)
    if fused and istate[I_DRIFTED] == 0:
        _kick_drift(rot, pos, vel, omega, acc, alpha, n_flow, dt)
        istate[I_DRIFTED] = 1
        istate[I_SINCE] += 1
    for s in range(n_steps):
        if istate[I_REBUILD] != 0:
            if every > 0 and (istate[I_NBUILDS] + 1) % every == 0:
                renumber(n_flow, model == MODEL_FRICTION, pos, vel, omega, radius, inv_mass, inv_inertia, acc,
                         alpha, x_ref, disp2, wall_hist, wall_f, wall_t, F, T, ovr, ovk, ids, nl_start, nl_j,
                         hist, scratch_start, scratch_j, scratch_hist)
            st = rebuild(pos, vel, radius, n_flow, n_total, params, nl_start, nl_j, hist, rev_start, rev_pair,
                         scratch_start, scratch_j, scratch_hist, x_ref, frame, model == MODEL_FRICTION, info)
            if st != OK:
                return st, s
            istate[I_REBUILD] = 0
            istate[I_SINCE] = 0
            istate[I_NBUILDS] += 1
            istate[I_NPAIRS] = nl_start[n_flow]
            _set_chunks(n_flow, nl_start, nl_j, x_ref, pos, radius, params, chunk_start)
            # one drift alone must stay inside the skin
            worst = 0.0
            wi = 0
            for i in range(n_flow):
                d2 = 0.0
                for c in range(3):
                    e = dt * (vel[i, c] + 0.5 * dt * acc[i, c])
                    d2 += e * e
                if d2 > worst:
                    worst = d2
                    wi = i
            if worst > half * half:
                info[0] = math.sqrt(worst)
                info[1] = wi
                return TOO_FAST, s
        if not fused:
            _kick_drift(rot, pos, vel, omega, acc, alpha, n_flow, dt)
            istate[I_SINCE] += 1
        last = s == n_steps - 1
        _set_limit(frame, params, istate[I_SINCE])
        drift_next = fused and not last   # not inline in the call: too many arguments for numba then
        _forces(model, serial, last, pos, vel, omega, radius, n_flow, params, nl_start, nl_j,
                hist, wall_hist, pf, touch, F, T, wall_f, wall_t, ovr, ovk,
                chunk_start, Fb, Tb)
        alarms, moved = _close(rot, serial, n_flow, params, nl_start, pf, touch, rev_start, rev_pair,
                               wall_f, wall_t, F, T, inv_mass, inv_inertia, pos, vel, omega, acc, alpha, x_ref,
                               frame, disp2, ovr, 0.5 * dt, chunk_start, Fb, Tb, drift_next)
        if fused:
            istate[I_DRIFTED] = 0 if last else 1
            if not last:
                istate[I_SINCE] += 1
        istate[I_STEP] += 1
        if drift_next and (alarms != 0 or moved > 0):   # the fused pass did not store acc, alpha
            _acc_from_forces(n_flow, params, F, T, inv_mass, inv_inertia, acc, alpha)
        if alarms == 0:   # judged in the closing pass: no serial scan between the parallel regions
            if moved > 0:
                istate[I_REBUILD] = 1
        else:
            st = _checks(n_flow, params, frame, pos, radius, nl_start, nl_j, ovr, ovk, disp2, istate, info)
            if st != OK:
                return st, s + 1
    return OK, n_steps


@njit(cache=True, error_model="numpy")
def contact_list(pos, radius, n_flow, params, nl_start, nl_j, pf, wall_f):
    """Touching pairs of the current state: (i, j, force on i from j, r_i - r_j); wall j = -1."""
    L = params[P_L]
    W = params[P_W]
    hL = 0.5 * L
    hW = 0.5 * W
    wall = params[P_WALL] != 0.0
    wz = params[P_WALLZ]
    m = nl_start[n_flow]
    cnt = 0
    for i in range(n_flow):
        for k in range(nl_start[i], nl_start[i + 1]):
            j = nl_j[k]
            dx = _min_image(pos[i, 0] - pos[j, 0], L, hL)
            dy = _min_image(pos[i, 1] - pos[j, 1], W, hW)
            dz = pos[i, 2] - pos[j, 2]
            R = radius[i] + radius[j]
            if dx * dx + dy * dy + dz * dz < R * R:
                cnt += 1
        if wall and pos[i, 2] - wz < radius[i]:
            cnt += 1
    ci = np.empty(cnt, np.int64)
    cj = np.empty(cnt, np.int64)
    cf = np.empty((cnt, 3))
    cb = np.empty((cnt, 3))
    q = 0
    for i in range(n_flow):
        for k in range(nl_start[i], nl_start[i + 1]):
            j = nl_j[k]
            dx = _min_image(pos[i, 0] - pos[j, 0], L, hL)
            dy = _min_image(pos[i, 1] - pos[j, 1], W, hW)
            dz = pos[i, 2] - pos[j, 2]
            R = radius[i] + radius[j]
            if dx * dx + dy * dy + dz * dz < R * R:
                ci[q] = i
                cj[q] = j
                cf[q, 0] = pf[k, 0]
                cf[q, 1] = pf[k, 1]
                cf[q, 2] = pf[k, 2]
                cb[q, 0] = dx
                cb[q, 1] = dy
                cb[q, 2] = dz
                q += 1
        if wall and pos[i, 2] - wz < radius[i]:
            ci[q] = i
            cj[q] = -1
            cf[q, 0] = wall_f[i, 0]
            cf[q, 1] = wall_f[i, 1]
            cf[q, 2] = wall_f[i, 2]
            cb[q, 0] = 0.0
            cb[q, 1] = 0.0
            cb[q, 2] = pos[i, 2] - wz
            q += 1
    return ci, cj, cf, cb


@njit(cache=True, error_model="numpy")
def relax_overlaps(pos, radius, n_flow, n_total, L, W, wall, wz, tol, max_iter):
    """Push overlapping particles apart (no dynamics) until every overlap < tol * smaller diameter.

    Used after the paper's random start (positions drawn without an overlap check). Returns
    the number of sweeps used, or -1 if ``max_iter`` was not enough.
    """
    rmax = 0.0
    for i in range(n_total):
        rmax = max(rmax, radius[i])
    cs = 2.0 * rmax
    hL = 0.5 * L
    hW = 0.5 * W
    shift = np.zeros((n_total, 3))
    for it in range(max_iter):
        for i in range(n_total):
            pos[i, 0] -= L * math.floor(pos[i, 0] / L)
            pos[i, 1] -= W * math.floor(pos[i, 1] / W)
            if pos[i, 0] >= L:
                pos[i, 0] -= L
            if pos[i, 1] >= W:
                pos[i, 1] -= W
        nx, ny, nz, cx, cy, zmin = _cell_grid(pos, n_total, L, W, cs)
        cell_of, cstart, order = _cell_sort(pos, n_total, nx, ny, nz, cx, cy, cs, zmin)
        shift[:, :] = 0.0
        worst = 0.0
        for i in range(n_flow):
            c = cell_of[i]
            ix = c % nx
            iy = (c // nx) % ny
            iz = c // (nx * ny)
            nxs = 3 if nx >= 3 else nx
            nys = 3 if ny >= 3 else ny
            for dzc in range(-1, 2):
                jz = iz + dzc
                if jz < 0 or jz >= nz:
                    continue
                for b in range(nys):
                    jy = (iy - 1 + b) % ny if ny >= 3 else b
                    for a in range(nxs):
                        jx = (ix - 1 + a) % nx if nx >= 3 else a
                        cc = (jz * ny + jy) * nx + jx
                        for q in range(cstart[cc], cstart[cc + 1]):
                            j = order[q]
                            if j == i or (j < i and j < n_flow):
                                continue
                            dx = _min_image(pos[i, 0] - pos[j, 0], L, hL)
                            dy = _min_image(pos[i, 1] - pos[j, 1], W, hW)
                            dz = pos[i, 2] - pos[j, 2]
                            R = radius[i] + radius[j]
                            r2 = dx * dx + dy * dy + dz * dz
                            if r2 >= R * R:
                                continue
                            r = math.sqrt(r2)
                            if r < 1e-9:
                                dx, dy, dz, r = 0.0, 0.0, 1e-9, 1e-9
                            ov = R - r
                            worst = max(worst, ov / (2.0 * min(radius[i], radius[j])))
                            s = 0.6 * ov / r
                            if j < n_flow:
                                shift[i, 0] += 0.5 * s * dx
                                shift[i, 1] += 0.5 * s * dy
                                shift[i, 2] += 0.5 * s * dz
                                shift[j, 0] -= 0.5 * s * dx
                                shift[j, 1] -= 0.5 * s * dy
                                shift[j, 2] -= 0.5 * s * dz
                            else:
                                shift[i, 0] += s * dx
                                shift[i, 1] += s * dy
                                shift[i, 2] += s * dz
            if wall and pos[i, 2] - wz < radius[i]:
                ov = radius[i] - (pos[i, 2] - wz)
                worst = max(worst, ov / (2.0 * radius[i]))
                shift[i, 2] += 0.6 * ov
        if worst < tol:
            return it
        for i in range(n_flow):
            for c3 in range(3):
                pos[i, c3] += shift[i, c3]
    return -1
