"""Numba kernels of the DEM engine.

Everything here takes only arrays and scalars (structure of arrays, explicit dtypes, preallocated
outputs) and is compiled with ``cache=True``. Inputs are checked and converted by the Python layer in
:mod:`dem.simulation` before any kernel runs. Installed as ``milltwin.dem._kernels``.

Frame and conventions
---------------------
Lab frame: drum axis z, gravity ``gravity`` (a vector [m/s^2]: along -y for a tumbling mill, along -z for
a vertical mill), drum angle ``theta`` counter-clockwise about +z. The liner is
a closed counter-clockwise polyline in the drum frame (``seg_a``, ``seg_b``: segment end points,
``seg_n``: unit normal pointing into the free space). Particles live in the lab frame in
x, y in [-R, R] and z in [0, L) (periodic).

Contact laws (``law``): 0 = Hertz–Mindlin no-slip with the coefficients of LIGGGHTS
(Y* = 1/((1-v1^2)/E1 + (1-v2^2)/E2), G* = 1/(2(2-v1)(1+v1)/E1 + 2(2-v2)(1+v2)/E2),
kn = 4/3 Y* sqrt(R* d), Sn = 2 Y* sqrt(R* d), kt = St = 8 G* sqrt(R* d),
gamma_n = 2 sqrt(5/6) c_damp sqrt(Sn m*), gamma_t = 2 sqrt(5/6) c_damp sqrt(St m*));
1 = linear spring–dashpot (kn, kt constant, gamma = 2 c_damp sqrt(k m*)). ``c_damp`` is the positive
damping factor per material pair, set in :mod:`dem.contact` from the restitution.
Tangential: incremental spring with history, projected on the tangent plane each step, Coulomb limit
|Ft| <= mu |Fn| (no tangential damping while sliding). Rolling resistance: constant directional torque
mu_r R* |Fn| opposing the relative rolling velocity, limited so that it cannot reverse it in one step.
"""
from __future__ import annotations

import math
import os
from collections import namedtuple

import numba
import numpy as np
from numba import njit, prange

from milltwin.millbase.table_schema import PAIR_TYPES, SPECTRUM_COMPONENTS as SPEC_COMPONENTS  # noqa: F401

from ._mesh_kernels import COPLANAR_COS, MESH_SLOTS, _owns_vertex, mesh_candidates, update_poses  # noqa: F401

# Threading layer: OpenMP first. A step of a few thousand particles takes well under a millisecond and
# opens two parallel regions, so the cost of opening one decides how far two threads get: on the 2-core
# VM 2.5 us with OpenMP against 27 us with TBB (numba's default order) and 140 us with workqueue, for the
# same 1.9 x on a compute-bound loop; two threads on lab_ball_mill_305 went from 1.11 x to 1.49 x one
# thread. The sweep's workers are spawned, not forked (GNU OpenMP is not fork safe). A layer the user
# chose (NUMBA_THREADING_LAYER) is kept. Every kernel releases the GIL (nogil), so that the threads of one
# dask worker run sweep points at once (OpenMP and TBB accept parallel regions from several threads).
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

# ------------------------------------------------------------------------------------------------
# The kernels' arguments, grouped: numba passes a named tuple of arrays as one argument, and a field
# is found by its name, so two arrays of the same dtype cannot be swapped by position. Built per call
# by dem.simulation.Simulation (arrays that grow are replaced there).
# ------------------------------------------------------------------------------------------------
Bodies = namedtuple("Bodies", "pos vel omg force torque radius mass inertia inv_mass inv_inertia mat cls kind zimage "
                              "pos_ref")
"""Per particle: position [m] (n, 3), velocity [m/s], angular velocity [rad/s], force [N], torque [N m],
radius [m], mass [kg], moment of inertia [kg m^2], 1 / mass, 1 / inertia, material row, size class, pair
type (0 ball, 1 rock), periodic images crossed in z, position at the last neighbour-list build [m]."""
ContactLaw = namedtuple("ContactLaw", "law ystar gstar kn_lin kt_lin gcoef mu mu_r liner_mat one_mat")
"""The contact law and its pair tables (``dem.contact``): law code, effective Young's and shear moduli
[Pa], linear stiffnesses [N/m], damping coefficients, sliding and rolling friction, the liner's material row,
and the material of every particle when they share one, else -1 (the pair loop then reads that pair's
constants once instead of six table entries per contact)."""
LinerArrays = namedtuple("LinerArrays", "seg_a seg_b seg_n seg_len vertex_convex bin_start bin_items bin_rmin "
                                        "r_inner_min finnie_k")
"""The liner polyline in the drum frame: segment ends [m], inward normals, lengths [m], convex vertices,
the angular bins of segments with their smallest radius [m], the smallest radius of the liner [m], and
Finnie's force ratio K of the impact-wear driver."""
Pairs = namedtuple("Pairs", "nb_start nb_j nb_hist")
"""The half neighbour list in use: row starts, partners, tangential-spring histories."""
ListBuild = namedtuple("ListBuild", "nb_start_b nb_j_b nb_hist_b cell_of cell_count cell_first cell_items")
"""Where a neighbour list is built (a second list, swapped in by copy) and its cell grid."""
WallContacts = namedtuple("WallContacts", "wall_seg wall_hist wall_hist_new")
"""Particle-liner contact slots: segment of each slot, its tangential history, and the new histories."""
Tallies = namedtuple("Tallies", "seg_t aw_t spec_t cspec_t spec_par coord free_steps")
"""Accumulators, per thread where the first axis is the thread: liner-segment work and impulses, the same
by angle, collision spectra by pair type and by size class with their bin parameters, contacts per
particle, steps since each particle's last contact."""
Scratch = namedtuple("Scratch", "fbuf cbuf dbuf scr scr_i scr_g scr_c scr_gin scr_gout bounds remote_idx")
"""Per-thread work space of the force pass (see :func:`compute_forces`) and its block plan."""

# ``state`` (float64[8]) of :func:`run_steps`, by field
S_ANGLE, S_REBUILDS, S_PAIRS, S_STATUS, S_STEPS, S_TORQUE_SUM, S_MAX_OVERLAP, S_SAMPLES = range(8)
# its status codes
STATUS_OK, STATUS_LIST_FULL, STATUS_OVERLAP, STATUS_NONFINITE = range(4)


LAW_HERTZ = 0
LAW_LINEAR = 1

# Slots of particle–liner contact history kept per particle.
WALL_SLOTS = 4

# Columns of the per-contact history: tangential spring (3), then the energy the contact has dissipated
# so far in its normal and tangential components [J] (recorded into the spectra when it ends). The two
# energy columns exist only when a run records spectra (``HIST_COLS_SPRING`` columns otherwise: 48 bytes
# per list pair less in the two list buffers); the kernels test ``hist.shape[1]``.
HIST_COLS = 5
HIST_COLS_SPRING = 3
H_EN = 3
H_ET = 4

# Collision spectra: pair types (millbase.table_schema.PAIR_TYPES: ball-ball, ball-rock, rock-rock, ball-liner,
# rock-liner, ball-mesh, rock-mesh), components (normal, shear, total), quantities (count and energy sum over
# log bins of the collision energy [J], count and energy sum over log bins of the specific energy [J/kg]);
# bins 0 and -1 take under- and overflow.
P_BALL_LINER = PAIR_TYPES.index("ball_liner")      # + kind: 0 ball, 1 rock
P_BALL_MESH = PAIR_TYPES.index("ball_mesh")

# Indices into the per-step diagnostics vector ``diag``.
D_TORQUE_Z = 0        # drum torque needed to turn the drum, sum over liner contacts of (q x F_i)_z [N m]
D_MAX_OVERLAP = 1     # largest overlap / smaller radius this step [-]
D_N_PP = 2            # particle–particle contacts
D_N_PW = 3            # particle–liner contacts
D_ELASTIC_E = 4       # elastic energy stored in normal springs [J] (only when asked)
D_DISP2 = 5           # largest squared displacement since the list build after a merged drift [m^2]
N_DIAG = 6



# atan(t) on [0, 1] as t P(t^2), P of degree 6: the minimax fit (Lawson's iteration on 40,000 nodes) of
# seven odd coefficients; largest error 2.5e-7 rad (tests/dem/test_kernels_math.py checks it against
# math.atan2 on a dense grid). The liner scan takes an angle per particle only to find its angular bin,
# whose margin is far wider than this (Simulation adds ATAN2_FAST_MAX_ERROR to it anyway), and libm's
# atan2 cost 22 ns a call there, 8 % of a lab-mill step
ATAN_COEFFS = (0.9999961115578357, -0.3331736807131625, 0.19807815673030602, -0.13233342407567472,
               0.07962367670052692, -0.03360422334079878, 0.006811793921975701)
ATAN2_FAST_MAX_ERROR = 2.5e-7


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _atan2_fast(y, x):
    """atan2(y, x) [rad] in [-pi, pi], within ATAN2_FAST_MAX_ERROR; 0 at the origin. Octant reduction
    to t = min(|x|, |y|) / max(|x|, |y|) in [0, 1], then ``ATAN_COEFFS``."""
    ax = abs(x)
    ay = abs(y)
    mx = max(ax, ay)
    mn = min(ax, ay)
    t = mn / mx if mx > 0.0 else 0.0
    s = t * t
    c0, c1, c2, c3, c4, c5, c6 = ATAN_COEFFS
    a = t * (c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * (c5 + s * c6))))))
    if ay > ax:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    if y < 0.0:
        a = -a
    return a


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _min_image(dz, length, half):
    """Axial separation [m] folded into [-L/2, L/2] (periodic slice; positions are kept in [0, L))."""
    if dz > half:
        return dz - length
    if dz < -half:
        return dz + length
    return dz


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _drift(i, dt, pos, vel, zimage, pos_ref, length, half):
    """Move particle i by dt at its velocity, wrap z into the periodic slice [0, L) (counting images in
    ``zimage``), and return its squared displacement [m^2] since the last neighbour build."""
    pos[i, 0] += dt * vel[i, 0]
    pos[i, 1] += dt * vel[i, 1]
    z = pos[i, 2] + dt * vel[i, 2]
    if z < 0.0 or z >= length:
        k = math.floor(z / length)
        z = z - length * k
        if z >= length:
            z = 0.0
        zimage[i] += int(k)
    pos[i, 2] = z
    dx = pos[i, 0] - pos_ref[i, 0]
    dy = pos[i, 1] - pos_ref[i, 1]
    dz = _min_image(z - pos_ref[i, 2], length, half)
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, error_model="numpy", nogil=True)
def wrap_z(pos, length, zimage):
    """Wrap z into [0, L); ``zimage`` counts the periodic images crossed (for axial mixing)."""
    for i in range(pos.shape[0]):
        z = pos[i, 2]
        if z < 0.0 or z >= length:
            k = math.floor(z / length)
            z = z - length * k
            if z >= length:
                z = 0.0
            pos[i, 2] = z
            zimage[i] += int(k)


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _cell(i, pos, box_half, cell_size, ncx, ncy, ncz):
    """The cell (x, y, z) of particle i; the last cell along each axis takes everything beyond it."""
    cx = min(max(int((pos[i, 0] + box_half) / cell_size), 0), ncx - 1)
    cy = min(max(int((pos[i, 1] + box_half) / cell_size), 0), ncy - 1)
    cz = min(max(int(pos[i, 2] / cell_size), 0), ncz - 1)
    return cx, cy, cz


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _scan_items(i, xi, yi, zi, ri, q0, q1, pos, radius, length, half, skin, cell_items, out_j, k, cap):
    """Count the j > i of ``cell_items[q0:q1]`` closer than r_i + r_j + skin, writing them into
    ``out_j[k:]`` while below ``cap``. Without a branch on either test (whether j > i and whether it is
    close are each a coin toss here; as branches they cost 10 % of the build): every item is written at the
    next free place, which the next item overwrites unless this one counted. (The test k < cap is taken
    alike for nearly every item.)"""
    ii = np.uint64(i)
    for q in range(q0, q1):
        j = np.uint64(cell_items[q])
        dx = xi - pos[j, 0]
        dy = yi - pos[j, 1]
        dz = _min_image(zi - pos[j, 2], length, half)
        cut = ri + radius[j] + skin
        if k < cap:
            out_j[k] = j
        k += 1 if (dx * dx + dy * dy + dz * dz < cut * cut) & (j > ii) else 0
    return k


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _scan_row(i, pos, radius, length, half, skin, cell_of, cell_count, cell_first, cell_items,
              zlo, zhi, out_j, k0, cap):
    """Pairs (i, j > i) closer than r_i + r_j + skin from the 27 (or fewer) cells around i; writes the
    j into ``out_j[k0:]`` while below ``cap`` and returns how many were found. Cells are numbered with
    z fastest, so the items of the cells along z next to i are one contiguous run (plus one cell across
    the periodic boundary)."""
    ncx = cell_count.shape[0]
    ncy = cell_count.shape[1]
    ncz = cell_count.shape[2]
    xi = pos[i, 0]
    yi = pos[i, 1]
    zi = pos[i, 2]
    ri = radius[i]
    cx = cell_of[i, 0]
    cy = cell_of[i, 1]
    cz = cell_of[i, 2]
    c_lo = cz + zlo
    c_hi = cz + zhi
    m_lo = max(c_lo, 0)
    m_hi = min(c_hi, ncz - 1)
    wrap = -1
    if c_lo < 0 and ncz - 1 > m_hi:
        wrap = ncz - 1
    elif c_hi >= ncz and m_lo > 0:
        wrap = 0
    k = k0
    for a in range(max(cx - 1, 0), min(cx + 2, ncx)):
        for b in range(max(cy - 1, 0), min(cy + 2, ncy)):
            q0 = cell_first[a, b, m_lo]
            q1 = cell_first[a, b, m_hi] + cell_count[a, b, m_hi]
            k = _scan_items(i, xi, yi, zi, ri, q0, q1, pos, radius, length, half, skin, cell_items, out_j, k, cap)
            if wrap >= 0:
                q0 = cell_first[a, b, wrap]
                q1 = q0 + cell_count[a, b, wrap]
                k = _scan_items(i, xi, yi, zi, ri, q0, q1, pos, radius, length, half, skin, cell_items, out_j,
                                k, cap)
    return k - k0


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _sort_and_carry(i, row0, row1, new_j, new_hist, old_start, old_j, old_hist, nh):
    """Sort row i (``new_j[row0:row1]``) by j and carry the contact history over from the old list."""
    # sort the row by j (deterministic order, independent of the cell layout) ...
    for p in range(row0 + 1, row1):
        jj = new_j[p]
        q = p - 1
        while q >= row0 and new_j[q] > jj:
            new_j[q + 1] = new_j[q]
            q -= 1
        new_j[q + 1] = jj
    # ... and carry the contact history over from the old row (also sorted): a merge
    m = old_start[i]
    m_end = old_start[i + 1]
    for p in range(row0, row1):
        jj = new_j[p]
        while m < m_end and old_j[m] < jj:
            m += 1
        if m < m_end and old_j[m] == jj:
            for hc in range(nh):
                new_hist[p, hc] = old_hist[m, hc]
        else:
            for hc in range(nh):
                new_hist[p, hc] = 0.0


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def build_neighbours(pos, radius, length, box_half, skin, cell_size,
                     old_start, old_j, old_hist, new_start, new_j, new_hist,
                     cell_of, cell_count, cell_first, cell_items, blocks=0):
    """Half Verlet list (j > i) of pairs closer than r_i + r_j + skin, built from a cell list.

    The particles are sorted into cells serially (a counting sort, O(N)). The rows are then searched
    once, in ``blocks`` blocks of rows (one per thread; 1: in order, straight into place), each block
    into its share of ``new_j``, and the blocks moved together. When a block overflows its share (or
    with ``blocks`` = 0) the rows are searched in two parallel passes instead (count the pairs of each
    row, prefix sum, fill the rows; ``new_start`` doubles as the per-row count). The list is the same in
    every case and for any number of threads. Each row is sorted by j, and the tangential history of
    pairs present in the old list is carried over by a merge with the old (sorted) row. Returns the
    number of pairs, or -(pairs needed) when ``new_j`` is too small (nothing usable is written then).
    """
    n = pos.shape[0]
    ncx = cell_count.shape[0]
    ncy = cell_count.shape[1]
    ncz = cell_count.shape[2]
    nh = new_hist.shape[1]
    # counting sort of particles into cells
    for a in range(ncx):
        for b in range(ncy):
            for c in range(ncz):
                cell_count[a, b, c] = 0
    for i in range(n):
        cx, cy, cz = _cell(i, pos, box_half, cell_size, ncx, ncy, ncz)
        cell_of[i, 0] = cx
        cell_of[i, 1] = cy
        cell_of[i, 2] = cz
        cell_count[cx, cy, cz] += 1
    total = 0
    for a in range(ncx):
        for b in range(ncy):
            for c in range(ncz):
                cell_first[a, b, c] = total
                total += cell_count[a, b, c]
                cell_count[a, b, c] = 0
    for i in range(n):
        cx = cell_of[i, 0]
        cy = cell_of[i, 1]
        cz = cell_of[i, 2]
        cell_items[cell_first[cx, cy, cz] + cell_count[cx, cy, cz]] = i
        cell_count[cx, cy, cz] += 1

    # z offsets without double counting when there are fewer than three cells along z
    zlo = -1 if ncz >= 3 else 0
    zhi = 1 if ncz >= 2 else 0
    half = 0.5 * length
    cap = new_j.shape[0]
    if blocks >= 1:
        # one pass over blocks of rows (one block per thread), each into its share of the buffer, then the
        # blocks moved together (a block that overflows its share sends the build to the two passes
        # below; one block that overflows the buffer has counted the pairs needed)
        nb = blocks
        share = cap // nb
        found = np.zeros(nb, np.int64)
        for t in prange(nb):
            k = t * share
            limit = k + share
            for i in range(t * n // nb, (t + 1) * n // nb):
                new_start[i] = k
                cnt = _scan_row(i, pos, radius, length, half, skin, cell_of, cell_count, cell_first, cell_items,
                                zlo, zhi, new_j, k, limit)
                if k + cnt <= limit:
                    _sort_and_carry(i, k, k + cnt, new_j, new_hist, old_start, old_j, old_hist, nh)
                k += cnt
            found[t] = k - t * share
        fits = True
        for t in range(nb):
            if found[t] > share:
                fits = False
        if fits:
            k = found[0]
            for t in range(1, nb):
                # block t from t * share down to k (never above it: each block holds at most a share); in
                # rounds of at most ``shift`` entries, so that no round overwrites what it still reads
                src = t * share
                shift = src - k
                if shift > 0:
                    q0 = 0
                    while q0 < found[t]:
                        q1 = min(found[t], q0 + shift)
                        for q in prange(q0, q1):
                            new_j[k + q] = new_j[src + q]
                            for c in range(nh):
                                new_hist[k + q, c] = new_hist[src + q, c]
                        q0 = q1
                    for i in prange(t * n // nb, (t + 1) * n // nb):
                        new_start[i] -= shift
                k += found[t]
            new_start[n] = k
            return k
        if nb == 1:
            new_start[n] = found[0]
            return -found[0]
    # pass 1: pairs per row
    for i in prange(n):
        new_start[i + 1] = _scan_row(i, pos, radius, length, half, skin, cell_of, cell_count, cell_first,
                                     cell_items, zlo, zhi, new_j, 0, 0)
    new_start[0] = 0
    for i in range(n):
        new_start[i + 1] += new_start[i]
    k = new_start[n]
    if k > cap:
        return -k
    # pass 2: fill, sort and carry the history over, row by row
    for i in prange(n):
        row0 = new_start[i]
        row1 = new_start[i + 1]
        _scan_row(i, pos, radius, length, half, skin, cell_of, cell_count, cell_first, cell_items,
                  zlo, zhi, new_j, row0, row1)
        _sort_and_carry(i, row0, row1, new_j, new_hist, old_start, old_j, old_hist, nh)
    return k


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _normal_tangential(law, delta, rstar, mstar, ystar, gstar, kn_lin, kt_lin, cn, ct):
    """Return (normal force per overlap kn, gamma_n, tangential stiffness kt, gamma_t). ``cn``, ``ct``:
    the dashpot coefficients of ``damping_coefficients`` (gamma = c sqrt(m* sqrt(R* d)) for Hertz,
    c sqrt(m*) for the linear law), so that both dashpots take one square root per contact."""
    if law == LAW_HERTZ:
        sq = math.sqrt(rstar * delta)
        kn = 4.0 / 3.0 * ystar * sq
        kt = 8.0 * gstar * sq
        q = math.sqrt(sq * mstar)
    else:
        kn = kn_lin
        kt = kt_lin
        q = math.sqrt(mstar)
    return kn, cn * q, kt, ct * q


def damping_coefficients(law, ystar, gstar, cdamp, kn_lin, kt_lin):
    """(2, n_mat, n_mat) coefficients c of the normal and tangential dashpots: Hertz, gamma = c sqrt(m*
    sqrt(R* d)) from gamma_n = 2 sqrt(5/6) c_damp sqrt(Sn m*) with Sn = 2 Y* sqrt(R* d), and gamma_t
    likewise with St = 8 G* sqrt(R* d); linear, gamma = c sqrt(m*) from gamma = 2 c_damp sqrt(k m*)."""
    if law == LAW_HERTZ:
        f = 2.0 * 0.9128709291752769                                   # 2 sqrt(5/6)
        cn = f * cdamp * np.sqrt(2.0 * ystar)
        ct = f * cdamp * np.sqrt(8.0 * gstar)
    else:
        cn = 2.0 * cdamp * math.sqrt(kn_lin)
        ct = 2.0 * cdamp * math.sqrt(kt_lin)
    return np.ascontiguousarray(np.stack([cn, ct]), np.float64)


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _contact(law, delta, nx, ny, nz, vrx, vry, vrz, wrx, wry, wrz, rstar, mstar,
             ystar, gstar, kn_lin, kt_lin, cn, ct, mu, mu_r, ieff, dt, h0, h1, h2):
    """Forces of one contact. n points from the partner to particle i; vr is the velocity of i
    relative to the partner at the contact point, wr the relative angular velocity, h the stored
    tangential spring.

    Returns (fn, force on i (3), rolling torque on i (3), elastic energy, shear power |Ft . vt|, normal
    damping power, Ft . vt, new tangential spring (3)). Scalars only: an array argument of an inlined
    function costs a reference count increment and decrement (atomic) per call, and an output array
    that may alias the force buffers keeps its values out of registers.
    """
    kn, gn, kt, gt = _normal_tangential(law, delta, rstar, mstar, ystar, gstar, kn_lin, kt_lin, cn, ct)
    vn = vrx * nx + vry * ny + vrz * nz
    fn = kn * delta - gn * vn                      # not clipped at zero (as LIGGGHTS)
    vtx = vrx - vn * nx
    vty = vry - vn * ny
    vtz = vrz - vn * nz
    # rotate the stored history onto the current tangent plane, keeping its length
    hn = h0 * nx + h1 * ny + h2 * nz
    if hn != 0.0:
        old = h0 * h0 + h1 * h1 + h2 * h2
        h0 -= hn * nx
        h1 -= hn * ny
        h2 -= hn * nz
        new = h0 * h0 + h1 * h1 + h2 * h2
        if new > 0.0:
            s = math.sqrt(old / new)
            h0 *= s
            h1 *= s
            h2 *= s
    h0 += vtx * dt
    h1 += vty * dt
    h2 += vtz * dt
    ftx = -kt * h0 - gt * vtx
    fty = -kt * h1 - gt * vty
    ftz = -kt * h2 - gt * vtz
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    fcoul = mu * abs(fn)
    if ft2 > fcoul * fcoul:
        if ft2 > 0.0:
            s = fcoul / math.sqrt(ft2)
            ftx *= s
            fty *= s
            ftz *= s
        # the spring alone carries the Coulomb force while sliding
        if kt > 0.0:
            ikt = -1.0 / kt
            h0 = ftx * ikt
            h1 = fty * ikt
            h2 = ftz * ikt
    # rolling resistance (constant directional torque), about the tangent plane only
    trx = 0.0
    try_ = 0.0
    trz = 0.0
    if mu_r > 0.0:
        wn = wrx * nx + wry * ny + wrz * nz
        rx = wrx - wn * nx
        ry = wry - wn * ny
        rz = wrz - wn * nz
        wmag = math.sqrt(rx * rx + ry * ry + rz * rz)
        if wmag > 0.0:
            tmag = mu_r * rstar * abs(fn)
            tcap = ieff * wmag / dt                # never reverse the rolling in one step
            if tmag > tcap:
                tmag = tcap
            trx = -tmag * rx / wmag
            try_ = -tmag * ry / wmag
            trz = -tmag * rz / wmag
    ftv = ftx * vtx + fty * vty + ftz * vtz
    p_shear = abs(ftv)                             # frictional (shear) power [W]
    p_damp = gn * vn * vn                          # power dissipated by the normal dashpot [W]
    if law == LAW_HERTZ:
        e_el = 0.4 * kn * delta * delta            # U = 8/15 Y* sqrt(R*) d^(5/2) = 2/5 kn d^2
    else:
        e_el = 0.5 * kn * delta * delta
    return (fn, fn * nx + ftx, fn * ny + fty, fn * nz + ftz, trx, try_, trz, e_el, p_shear, p_damp, ftv,
            h0, h1, h2)


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _record_collision(spec, class_spec, spec_par, ptype, e_n, e_t, mass_ref, cls_ref):
    """Add one finished contact to the spectra (``spec_par``: log10 of the lowest energy [J], bins per
    decade, log10 of the lowest specific energy [J/kg], record flag). ``class_spec[c, q, b]`` holds count
    (q = 0) and energy [J] (q = 1) of contacts by the specific total energy on the reference particle
    (``mass_ref``, class ``cls_ref``: the rock of a ball–rock pair, the lighter of a like pair)."""
    if spec_par[3] == 0.0:
        return
    nb = spec.shape[3]
    for comp in range(3):
        e = e_n if comp == 0 else (e_t if comp == 1 else e_n + e_t)
        if e <= 0.0:
            continue
        for q in range(2):
            val = e if q == 0 else e / mass_ref
            lo = spec_par[0] if q == 0 else spec_par[2]
            b = int(math.floor((math.log10(val) - lo) * spec_par[1])) + 1
            if b < 0:
                b = 0
            elif b > nb - 1:
                b = nb - 1
            spec[ptype, comp, 2 * q, b] += 1.0
            spec[ptype, comp, 2 * q + 1, b] += val
            if comp == 2 and q == 1:
                class_spec[cls_ref, 0, b] += 1.0
                class_spec[cls_ref, 1, b] += e


PAIR_RUN = 256  # list entries measured before their contacts are computed (see _pair_forces)
# row length of the gathered contact scratch: 8 doubles past the run, so that the rows do not start 4 kB
# apart (the same L1 set: 27 rows at 2 kB strides overflow its 12 ways, and gathering then took 90 ns a
# contact, against 25 ns)
G_ROW = PAIR_RUN + 8
G_IN = 27      # rows of the gathered contact inputs (see _pair_forces)
G_OUT = 16     # rows of the contact results


@njit(cache=True, error_model="numpy", nogil=True)
def _pair_batch(m, g_in, g_out, law, kn_lin, kt_lin, dt, uniform, y0, g0, cn0, ct0, mu0, mur0):
    """Particle–particle contacts ``0:m`` from the gathered columns of ``g_in`` (flat, row r of contact c
    at r * G_ROW + c: a constant row length lets the compiler see that the rows do not overlap, which
    it cannot for a 2D array with run-time strides; rows: separation i - j
    (3), radii, masses, v_i - v_j (3), w_i (3), w_j (3), tangential spring (3), Y*, G*, dashpot
    coefficients (2), mu, mu_r, moments of inertia) into ``g_out`` (rows: force on i (3), torque on i
    (3), torque on j (3), new spring (3), normal dashpot power, Ft . vt, elastic energy, overlap /
    smaller radius). No memory is shared between contacts, so the loop is vectorised; the branches of
    ``_contact`` become selects."""
    for c in range(m):
        dx = g_in[0 * G_ROW + c]
        dy = g_in[1 * G_ROW + c]
        dz = g_in[2 * G_ROW + c]
        ri = g_in[3 * G_ROW + c]
        rj = g_in[4 * G_ROW + c]
        rsum = ri + rj
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        delta = rsum - d
        inv = 1.0 / d
        nx = dx * inv
        ny = dy * inv
        nz = dz * inv
        # lever arms to the contact point
        ai = ri - 0.5 * delta
        aj = rj - 0.5 * delta
        wix = g_in[10 * G_ROW + c]
        wiy = g_in[11 * G_ROW + c]
        wiz = g_in[12 * G_ROW + c]
        wjx = g_in[13 * G_ROW + c]
        wjy = g_in[14 * G_ROW + c]
        wjz = g_in[15 * G_ROW + c]
        # v_rel = v_i + w_i x (-ai n) - v_j - w_j x (aj n)
        cwx = -(ai * (wiy * nz - wiz * ny) + aj * (wjy * nz - wjz * ny))
        cwy = -(ai * (wiz * nx - wix * nz) + aj * (wjz * nx - wjx * nz))
        cwz = -(ai * (wix * ny - wiy * nx) + aj * (wjx * ny - wjy * nx))
        vrx = g_in[7 * G_ROW + c] + cwx
        vry = g_in[8 * G_ROW + c] + cwy
        vrz = g_in[9 * G_ROW + c] + cwz
        mi_ = g_in[5 * G_ROW + c]
        mj_ = g_in[6 * G_ROW + c]
        rstar = ri * rj / rsum
        mstar = mi_ * mj_ / (mi_ + mj_)
        # (``uniform``: every contact of one material pair, whose constants come as scalars; the rows
        # 19-24 are then not gathered)
        mur = mur0 if uniform else g_in[24 * G_ROW + c]
        ys = y0 if uniform else g_in[19 * G_ROW + c]
        gs = g0 if uniform else g_in[20 * G_ROW + c]
        cn = cn0 if uniform else g_in[21 * G_ROW + c]
        ct = ct0 if uniform else g_in[22 * G_ROW + c]
        mus = mu0 if uniform else g_in[23 * G_ROW + c]
        ii_ = g_in[25 * G_ROW + c]
        ij_ = g_in[26 * G_ROW + c]
        ieff = ii_ * ij_ / (ii_ + ij_) if mur > 0.0 else 0.0
        fn, fx, fy, fz, trx, try_, trz, e_c, p_sh, p_dm, ftv, h0, h1, h2 = _contact(
            law, delta, nx, ny, nz, vrx, vry, vrz, wix - wjx, wiy - wjy, wiz - wjz,
            rstar, mstar, ys, gs, kn_lin, kt_lin, cn, ct, mus, mur, ieff, dt, g_in[16 * G_ROW + c], g_in[17 * G_ROW + c], g_in[18 * G_ROW + c])
        # torque of the tangential force: (-ai n) x F on i, (aj n) x (-F) on j
        tx = ny * fz - nz * fy
        ty = nz * fx - nx * fz
        tz = nx * fy - ny * fx
        g_out[0 * G_ROW + c] = fx
        g_out[1 * G_ROW + c] = fy
        g_out[2 * G_ROW + c] = fz
        g_out[3 * G_ROW + c] = -ai * tx + trx
        g_out[4 * G_ROW + c] = -ai * ty + try_
        g_out[5 * G_ROW + c] = -ai * tz + trz
        g_out[6 * G_ROW + c] = -aj * tx - trx
        g_out[7 * G_ROW + c] = -aj * ty - try_
        g_out[8 * G_ROW + c] = -aj * tz - trz
        g_out[9 * G_ROW + c] = h0
        g_out[10 * G_ROW + c] = h1
        g_out[11 * G_ROW + c] = h2
        g_out[12 * G_ROW + c] = p_dm
        g_out[13 * G_ROW + c] = ftv
        g_out[14 * G_ROW + c] = e_c
        rmin = ri if ri < rj else rj
        g_out[15 * G_ROW + c] = delta / rmin


@njit(cache=True, error_model="numpy", nogil=True)
def _pair_forces(lo, hi, pos, vel, omg, radius, mass, inertia, mat, kind, cls, length, nb_start, nb_j, nb_hist,
                 law, ystar, gstar, kn_lin, kt_lin, gcoef, mu, mu_r, one_mat, dt, want_energy, spec, class_spec,
                 spec_par, F, C, cand, g_in, g_out):
    """Particle–particle forces of the rows ``lo:hi`` of the half list, added to the block's buffers
    ``F`` (force, torque) and ``C`` (contacts); returns (contacts, largest overlap / smaller radius,
    elastic energy). A function of its own, not inlined, so that the compiler allocates the registers of
    this loop alone (inside the parallel body of compute_forces it spilled most of its values).

    Two phases over runs of list entries: the first measures each pair's distance and writes the ones
    in contact into ``cand`` (scratch, (2, m): entry and row) without a branch, and clears the history
    of pairs apart (rarely anything to clear); the second gathers what the contacts need into the
    rows of ``g_in`` (scratch, G_IN x G_ROW), computes them all in one loop that the compiler turns
    into SIMD instructions (``_pair_batch``, into ``g_out``), and adds the results to the particles. The
    contact arithmetic is the same, operation by operation, as one contact at a time, and the sums are
    made in the same order, so the result is the same bit for bit."""
    half = 0.5 * length
    nh = nb_hist.shape[1]
    uniform = one_mat >= 0
    om = np.uint64(max(one_mat, 0))
    y0 = ystar[om, om]
    g0 = gstar[om, om]
    cn0 = gcoef[0, om, om]
    ct0 = gcoef[1, om, om]
    mu0 = mu[om, om]
    mur0 = mu_r[om, om]
    max_ov = 0.0
    n_pp = 0
    e_el = 0.0
    cap = cand.shape[1]
    i_ = lo
    k_ = nb_start[lo]
    while i_ < hi:
        # ---- phase 1: the next run of list entries, the touching ones into cand ----
        m = 0
        while i_ < hi and m < cap:
            i = np.uint64(i_)
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            ri = radius[i]
            row_end = nb_start[i + np.uint64(1)]
            while k_ < row_end and m < cap:
                k = np.uint64(k_)
                j = np.uint64(nb_j[k])
                dx = xi - pos[j, 0]
                dy = yi - pos[j, 1]
                dz = _min_image(zi - pos[j, 2], length, half)
                rsum = ri + radius[j]
                apart = dx * dx + dy * dy + dz * dz >= rsum * rsum
                cand[0, m] = k_
                cand[1, m] = i_
                m += 0 if apart else 1
                # (non-short-circuit tests: the branch below is taken only when a contact has just ended)
                held = (nb_hist[k, 0] != 0.0) | (nb_hist[k, 1] != 0.0) | (nb_hist[k, 2] != 0.0)
                if nh > H_ET:
                    held = held | (nb_hist[k, H_EN] != 0.0) | (nb_hist[k, H_ET] != 0.0)
                if apart & held:
                    if nh > H_ET and (nb_hist[k, H_EN] > 0.0 or nb_hist[k, H_ET] > 0.0):
                        kk = kind[i] + kind[j]
                        ref = i if mass[i] < mass[j] else j
                        if kk == 1:
                            ref = i if kind[i] == 1 else j            # the rock of a ball-rock pair
                        _record_collision(spec, class_spec, spec_par, kk, nb_hist[k, H_EN], nb_hist[k, H_ET],
                                          mass[ref], cls[ref])
                    # (column by column: a loop over the columns compiles to a call of memset per pair)
                    nb_hist[k, 0] = 0.0
                    nb_hist[k, 1] = 0.0
                    nb_hist[k, 2] = 0.0
                    if nh > H_ET:
                        nb_hist[k, H_EN] = 0.0
                        nb_hist[k, H_ET] = 0.0
                k_ += 1
            if k_ >= row_end:
                i_ += 1
        # ---- phase 2: gather the run's contacts, compute them together, add them up ----
        # (the separation is measured again here: storing it in phase 1 for every list entry, touching or
        # not, cost more than measuring it again for the touching ones, 81 against 77 ns per particle)
        for c in range(m):
            k = np.uint64(cand[0, c])
            i = np.uint64(cand[1, c])
            j = np.uint64(nb_j[k])
            mi = np.uint64(mat[i])
            mj = np.uint64(mat[j])
            g_in[0 * G_ROW + c] = pos[i, 0] - pos[j, 0]
            g_in[1 * G_ROW + c] = pos[i, 1] - pos[j, 1]
            g_in[2 * G_ROW + c] = _min_image(pos[i, 2] - pos[j, 2], length, half)
            g_in[3 * G_ROW + c] = radius[i]
            g_in[4 * G_ROW + c] = radius[j]
            g_in[5 * G_ROW + c] = mass[i]
            g_in[6 * G_ROW + c] = mass[j]
            g_in[7 * G_ROW + c] = vel[i, 0] - vel[j, 0]
            g_in[8 * G_ROW + c] = vel[i, 1] - vel[j, 1]
            g_in[9 * G_ROW + c] = vel[i, 2] - vel[j, 2]
            g_in[10 * G_ROW + c] = omg[i, 0]
            g_in[11 * G_ROW + c] = omg[i, 1]
            g_in[12 * G_ROW + c] = omg[i, 2]
            g_in[13 * G_ROW + c] = omg[j, 0]
            g_in[14 * G_ROW + c] = omg[j, 1]
            g_in[15 * G_ROW + c] = omg[j, 2]
            g_in[16 * G_ROW + c] = nb_hist[k, 0]
            g_in[17 * G_ROW + c] = nb_hist[k, 1]
            g_in[18 * G_ROW + c] = nb_hist[k, 2]
            if not uniform:
                g_in[19 * G_ROW + c] = ystar[mi, mj]
                g_in[20 * G_ROW + c] = gstar[mi, mj]
                g_in[21 * G_ROW + c] = gcoef[0, mi, mj]
                g_in[22 * G_ROW + c] = gcoef[1, mi, mj]
                g_in[23 * G_ROW + c] = mu[mi, mj]
                g_in[24 * G_ROW + c] = mu_r[mi, mj]
            g_in[25 * G_ROW + c] = inertia[i]
            g_in[26 * G_ROW + c] = inertia[j]
        _pair_batch(m, g_in, g_out, law, kn_lin, kt_lin, dt, uniform, y0, g0, cn0, ct0, mu0, mur0)
        for c in range(m):
            k = np.uint64(cand[0, c])
            i = np.uint64(cand[1, c])
            j = np.uint64(nb_j[k])
            nb_hist[k, 0] = g_out[9 * G_ROW + c]
            nb_hist[k, 1] = g_out[10 * G_ROW + c]
            nb_hist[k, 2] = g_out[11 * G_ROW + c]
            if nh > H_ET:
                # energy taken from the relative motion: normal = dashpot work (the spring returns its
                # energy by the end of the contact); tangential = signed work of Ft, which includes
                # whatever the spring still holds when the contact ends (dropped with the history)
                nb_hist[k, H_EN] += g_out[12 * G_ROW + c] * dt
                nb_hist[k, H_ET] -= g_out[13 * G_ROW + c] * dt
            F[i, 0] += g_out[0 * G_ROW + c]
            F[i, 1] += g_out[1 * G_ROW + c]
            F[i, 2] += g_out[2 * G_ROW + c]
            F[j, 0] -= g_out[0 * G_ROW + c]
            F[j, 1] -= g_out[1 * G_ROW + c]
            F[j, 2] -= g_out[2 * G_ROW + c]
            F[i, 3] += g_out[3 * G_ROW + c]
            F[i, 4] += g_out[4 * G_ROW + c]
            F[i, 5] += g_out[5 * G_ROW + c]
            F[j, 3] += g_out[6 * G_ROW + c]
            F[j, 4] += g_out[7 * G_ROW + c]
            F[j, 5] += g_out[8 * G_ROW + c]
            C[i] += 1
            C[j] += 1
            if g_out[15 * G_ROW + c] > max_ov:
                max_ov = g_out[15 * G_ROW + c]
            if want_energy:
                e_el += g_out[14 * G_ROW + c]
        n_pp += m
    return n_pp, max_ov, e_el


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _finnie(vrx, vry, vrz, vn, fx, fy, fz, finnie_k):
    """Finnie's integrand (v . r) |F| f(alpha) of an approaching wall contact (seed 000 eq. 7: only the
    approach phase wears), alpha the impact angle from the surface plane, f(alpha) = 2 sin a cos a - 6/K sin^2 a
    up to tan(alpha) = K/6 and K/6 cos^2 a beyond."""
    vmag = math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
    sa = -vn / vmag
    ca2 = 1.0 - sa * sa
    fmag = math.sqrt(fx * fx + fy * fy + fz * fz)
    if sa < finnie_k / 6.0 * math.sqrt(ca2):
        f_alpha = 2.0 * sa * math.sqrt(ca2) - 6.0 / finnie_k * sa * sa
    else:
        f_alpha = finnie_k / 6.0 * ca2
    return -vn * fmag * f_alpha


@njit(cache=True, error_model="numpy", nogil=True)
def _liner_forces(lo, hi, pos, vel, omg, radius, mass, inertia, mat, kind, cls, nh,
                  law, ystar, gstar, kn_lin, kt_lin, gcoef, mu, mu_r, liner_mat,
                  seg_a, seg_b, seg_n, seg_len, vertex_convex, bin_start, bin_items, bin_rmin, r_inner_min,
                  theta, omega_drum, wall_seg, wall_hist, finnie_k, dt, want_energy, spec, class_spec, spec_par,
                  seg_w, angle_wear, c_seg, c_del, c_geo, wh, F, C, max_ov, e_el):
    """Particle–liner forces of particles ``lo:hi``, added to the block's buffers ``F`` and ``C`` and its
    wear accumulators ``seg_w`` (per segment) and ``angle_wear``; scratch ``c_seg``, ``c_del``, ``c_geo``
    (the candidate contacts) and ``wh`` (their new histories). Returns (drum torque, liner contacts,
    largest overlap / radius and elastic energy, both carried on from ``max_ov`` and ``e_el``)."""
    torque_drum = 0.0
    n_pw = 0
    ct = math.cos(theta)
    st = math.sin(theta)
    nbins = bin_start.shape[0] - 1
    two_pi = 2.0 * math.pi
    bin_scale = nbins / two_pi
    nslots = wall_seg.shape[1]
    nseg = seg_a.shape[0]
    for i_ in range(lo, hi):
        i = np.uint64(i_)                  # unsigned: no wrap-around test per access
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        # inside every part of the liner: compared squared, the square root only for the others (3-5 %
        # of a lab-mill step)
        rr2 = xi * xi + yi * yi
        rin = r_inner_min - ri
        if rin > 0.0 and rr2 < rin * rin:
            if wall_seg[i, 0] != -1:           # (slots fill from the first: all free when it is)
                for s in range(nslots):
                    if wall_seg[i, s] >= 0 and nh > H_ET:
                        _record_collision(spec, class_spec, spec_par, P_BALL_LINER + kind[i], wall_hist[i, s, H_EN],
                                          wall_hist[i, s, H_ET], mass[i], cls[i])
                    wall_seg[i, s] = -1
            continue
        rr = math.sqrt(rr2)
        # position in the drum frame (rotate by -theta)
        px = ct * xi + st * yi
        py = -st * xi + ct * yi
        phi = _atan2_fast(py, px)
        if phi < 0.0:
            phi += two_pi
        b = int(phi * bin_scale)
        if b >= nbins:
            b = nbins - 1
        bu = np.uint64(b)                  # (unsigned indices below: no wrap-around tests in the scan)
        # 1. candidate contacts with the segments of this angular bin
        nc = 0
        if rr < bin_rmin[bu] - ri:
            # no segment of the bin comes within r of the centre (``bin_rmin``: a lower bound of the
            # distance from the axis to the bin's segments): nothing to test, as for nc = 0
            n_scan = 0
        else:
            n_scan = bin_start[bu + np.uint64(1)] - bin_start[bu]
        for q in range(bin_start[bu], bin_start[bu] + n_scan):
            sidx = bin_items[np.uint64(q)]
            su = np.uint64(sidx)
            ax = seg_a[su, 0]
            ay = seg_a[su, 1]
            snx = seg_n[su, 0]
            sny = seg_n[su, 1]
            dist = (px - ax) * snx + (py - ay) * sny         # signed, positive on the free side
            # neither the face nor its end corner (on the face's line, so at least |dist| away) can
            # be within r; the 1e-9 m keeps this test conservative against round-off
            if dist >= ri + 1e-9 or dist <= -ri - 1e-9:
                continue
            ex = seg_b[su, 0] - ax
            ey = seg_b[su, 1] - ay
            L = seg_len[su]
            t = ((px - ax) * ex + (py - ay) * ey) / (L * L)
            if t > 0.0 and t < 1.0:
                # a face acts only on centres on its free side: behind it the overlap would be >= r,
                # beyond any admissible numerics.overlap_limit (< 1), and the plane there is most
                # likely the back of a sliver thinner than the overlap (a worn liner), whose front
                # face holds the particle; counting it pushed particles through (delta ~2 r)
                if dist >= ri or dist <= 0.0:
                    continue
                delta = ri - dist
                cnx = snx
                cny = sny
                qx = ax + t * ex
                qy = ay + t * ey
            else:
                # a particle-convex corner (lifter edge) is owned by the segment that ends there,
                # and counts only when the particle lies beyond both of its segments
                if t <= 0.0:
                    continue
                nxt = sidx + 1
                if nxt == nseg:
                    nxt = 0
                if not vertex_convex[nxt]:
                    continue
                bx = seg_b[su, 0]
                by = seg_b[su, 1]
                ex2 = seg_b[nxt, 0] - bx
                ey2 = seg_b[nxt, 1] - by
                if (px - bx) * ex2 + (py - by) * ey2 > 0.0:
                    continue
                ddx = px - bx
                ddy = py - by
                dist = math.sqrt(ddx * ddx + ddy * ddy)
                if dist >= ri or dist == 0.0:
                    continue
                delta = ri - dist
                cnx = ddx / dist
                cny = ddy / dist
                qx = bx
                qy = by
            # 2. two faces of a nearly flat joint (polygonal shell) are one contact: keep the deeper,
            #    so the force magnitude stays continuous across the joint and is not doubled
            slot = nc                      # a new candidate, unless it joins one of the same joint
            for c in range(nc):
                if c_geo[c, 0] * cnx + c_geo[c, 1] * cny > COPLANAR_COS:
                    slot = c if delta > c_del[c] else -1
                    break
            if slot < 0 or slot >= nslots:
                continue
            c_seg[slot] = sidx
            c_del[slot] = delta
            c_geo[slot, 0] = cnx
            c_geo[slot, 1] = cny
            c_geo[slot, 2] = qx
            c_geo[slot, 3] = qy
            if slot == nc:
                nc += 1
        # 3. forces, with the tangential history of the same segment, else of a neighbouring
        #    segment (the contact slid over a joint), else a new contact
        for c in range(nc):
            sidx = c_seg[c]
            delta = c_del[c]
            slot = -1
            for s in range(nslots):
                if wall_seg[i, s] == sidx:
                    slot = s
                    break
            if slot < 0:
                for s in range(nslots):
                    sg = wall_seg[i, s]
                    if sg >= 0 and (sg == sidx - 1 or sg == sidx + 1 or
                                    (sidx == 0 and sg == nseg - 1) or (sg == 0 and sidx == nseg - 1)):
                        slot = s
                        break
            if slot >= 0:
                for hc in range(nh):
                    wh[c, hc] = wall_hist[i, slot, hc]
                wall_seg[i, slot] = -2          # claimed
            else:
                for hc in range(nh):
                    wh[c, hc] = 0.0
            # back to the lab frame
            cnx = c_geo[c, 0]
            cny = c_geo[c, 1]
            nx = ct * cnx - st * cny
            ny = st * cnx + ct * cny
            qlx = ct * c_geo[c, 2] - st * c_geo[c, 3]
            qly = st * c_geo[c, 2] + ct * c_geo[c, 3]
            # velocity of the particle relative to the wall (omega_drum z x q) at the contact point
            a = ri - delta
            cwx = a * omg[i, 2] * ny
            cwy = -a * omg[i, 2] * nx
            cwz = -a * (omg[i, 0] * ny - omg[i, 1] * nx)
            vrx = vel[i, 0] + cwx + omega_drum * qly
            vry = vel[i, 1] + cwy - omega_drum * qlx
            vrz = vel[i, 2] + cwz
            mi = np.uint64(mat[i])
            vn_w = vrx * nx + vry * ny                   # negative while approaching the liner
            fn_w, fx, fy, fz, trx, try_, trz, e_c, p_sh, p_dm, ftv, h0, h1, h2 = _contact(
                law, delta, nx, ny, 0.0, vrx, vry, vrz, omg[i, 0], omg[i, 1], omg[i, 2] - omega_drum,
                ri, mass[i], ystar[mi, liner_mat], gstar[mi, liner_mat], kn_lin, kt_lin,
                gcoef[0, mi, liner_mat], gcoef[1, mi, liner_mat], mu[mi, liner_mat], mu_r[mi, liner_mat], inertia[i],
                dt, wh[c, 0], wh[c, 1], wh[c, 2])
            wh[c, 0] = h0
            wh[c, 1] = h1
            wh[c, 2] = h2
            if nh > H_ET:
                wh[c, H_EN] += p_dm * dt
                wh[c, H_ET] -= ftv * dt
            F[i, 0] += fx
            F[i, 1] += fy
            F[i, 2] += fz
            # (-a n) x F
            F[i, 3] += -a * (ny * fz) + trx
            F[i, 4] += a * (nx * fz) + try_
            F[i, 5] += -a * (nx * fy - ny * fx) + trz
            # torque the drive must supply: (q x F_i)_z
            torque_drum += qlx * fy - qly * fx
            seg_w[0, sidx] += p_sh * dt
            if seg_w.shape[0] > 2:
                # liner loads (dem.stress): the contact's force on the segment in the drum frame, its part
                # pushing into the liner (against the free-side normal) and its part along the segment
                # (e = (n_y, -n_x), the polyline's direction); impulses, read per block by the caller
                fdx = -(ct * fx + st * fy)
                fdy = -(-st * fx + ct * fy)
                seg_w[2, sidx] += -(fdx * seg_n[sidx, 0] + fdy * seg_n[sidx, 1]) * dt
                seg_w[3, sidx] += (fdx * seg_n[sidx, 1] - fdy * seg_n[sidx, 0]) * dt
            nwb = angle_wear.shape[1]
            wb = int((_atan2_fast(qlx, -qly) + math.pi) / (2.0 * math.pi) * nwb)
            if wb >= nwb:
                wb = nwb - 1
            angle_wear[0, wb] += p_sh * dt
            if vn_w < 0.0 and fn_w > 0.0:
                fin = _finnie(vrx, vry, vrz, vn_w, fx, fy, fz, finnie_k) * dt
                seg_w[1, sidx] += fin
                angle_wear[1, wb] += fin
            C[i] += 1
            n_pw += 1
            if delta > max_ov * ri:
                max_ov = delta / ri
            if want_energy:
                e_el += e_c
        # contacts of the last step that found no successor have ended
        for s in range(nslots):
            if wall_seg[i, s] >= 0 and nh > H_ET:
                _record_collision(spec, class_spec, spec_par, P_BALL_LINER + kind[i], wall_hist[i, s, H_EN],
                                  wall_hist[i, s, H_ET], mass[i], cls[i])
        for s in range(nslots):
            if s < nc:
                wall_seg[i, s] = c_seg[s]
                for hc in range(nh):
                    wall_hist[i, s, hc] = wh[s, hc]
            else:
                wall_seg[i, s] = -1
    return torque_drum, n_pw, max_ov, e_el


@njit(cache=True, error_model="numpy", nogil=True)
def _mesh_forces(lo, hi, th, mk, pos, vel, omg, radius, mass, inertia, mat, kind, cls, nh,
                 law, ystar, gstar, kn_lin, kt_lin, gcoef, mu, mu_r, finnie_k, dt, want_energy, spec, class_spec,
                 spec_par, F, C, max_ov, e_el):
    """Particle–mesh forces of particles ``lo:hi`` (:mod:`dem._mesh_kernels` finds the contacts) in thread
    ``th``'s block, added to its ``F`` and ``C``; per triangle, shear work and the Finnie integral into
    ``mk.wear_t[th, 0 | 1]``; per mesh, the torque its drive supplies, (q - centre) x F_i summed over its
    contacts, into ``mk.torque_t[th]`` (power = torque . omega). Histories in ``mk.slot`` / ``mk.hist``
    (triangle per slot, -1 free). Returns (z torque of the meshes turning with the drum, mesh contacts,
    largest overlap / radius, elastic energy)."""
    n_pm = 0
    td = 0.0
    if mk.grid.shape[0] == 0:
        return td, n_pm, max_ov, e_el
    m_tri = mk.tri
    m_topo = mk.topo
    m_pose = mk.pose
    m_mat = mk.mat
    m_slot = mk.slot
    m_hist = mk.hist
    m_wear = mk.wear_t[th]
    m_torque = mk.torque_t[th]
    c_i = mk.c_i[th]
    c_f = mk.c_f[th]
    wh = mk.wh[th]
    nslots = m_slot.shape[1]
    for i_ in range(lo, hi):
        i = np.uint64(i_)
        ri = radius[i]
        nc, over = mesh_candidates(pos[i, 0], pos[i, 1], pos[i, 2], ri, m_tri, m_topo, mk.grid, mk.cell_start,
                                   mk.cell_items, m_pose, c_i, c_f)
        if nc > nslots:
            over += nc - nslots
            nc = nslots
        if over > 0:
            mk.lost[th, 0] += over          # counted, never silent: the caller stops the run
            if nc + over > mk.lost[th, 2]:
                mk.lost[th, 1] = i_
                mk.lost[th, 2] = nc + over
        if nc == 0 and m_slot[i, 0] == -1:
            continue
        # tangential history: the same triangle, else one sharing a vertex with it (slid over a joint)
        for c in range(nc):
            t = c_i[c, 0]
            slot = -1
            for s in range(nslots):
                if m_slot[i, s] == t:
                    slot = s
                    break
            if slot < 0:
                for s in range(nslots):
                    u = m_slot[i, s]
                    if u >= 0 and (_owns_vertex(m_topo, t, m_topo[u, 4]) or _owns_vertex(m_topo, t, m_topo[u, 5])
                                   or _owns_vertex(m_topo, t, m_topo[u, 6])):
                        slot = s                # vertex ids are global: a shared one means the same mesh
                        break
            if slot >= 0:
                for hc in range(nh):
                    wh[c, hc] = m_hist[i, slot, hc]
                m_slot[i, slot] = -2            # claimed
            else:
                for hc in range(nh):
                    wh[c, hc] = 0.0
            m = c_i[c, 2]
            delta = c_f[c, 0]
            nx = c_f[c, 1]
            ny = c_f[c, 2]
            nz = c_f[c, 3]
            qx = c_f[c, 4]
            qy = c_f[c, 5]
            qz = c_f[c, 6]
            # wall velocity at the contact point: w x (q - centre)
            rx = qx - m_pose[m, 3, 0]
            ry = qy - m_pose[m, 3, 1]
            rz = qz - m_pose[m, 3, 2]
            wx = m_pose[m, 4, 0]
            wy = m_pose[m, 4, 1]
            wz = m_pose[m, 4, 2]
            uwx = wy * rz - wz * ry
            uwy = wz * rx - wx * rz
            uwz = wx * ry - wy * rx
            # the particle's surface point at -a n: v - a (omega x n)
            a = ri - delta
            vrx = vel[i, 0] - a * (omg[i, 1] * nz - omg[i, 2] * ny) - uwx
            vry = vel[i, 1] - a * (omg[i, 2] * nx - omg[i, 0] * nz) - uwy
            vrz = vel[i, 2] - a * (omg[i, 0] * ny - omg[i, 1] * nx) - uwz
            mi = np.uint64(mat[i])
            mw = m_mat[m]
            vn_w = vrx * nx + vry * ny + vrz * nz
            fn_w, fx, fy, fz, trx, try_, trz, e_c, p_sh, p_dm, ftv, h0, h1, h2 = _contact(
                law, delta, nx, ny, nz, vrx, vry, vrz, omg[i, 0] - wx, omg[i, 1] - wy, omg[i, 2] - wz,
                ri, mass[i], ystar[mi, mw], gstar[mi, mw], kn_lin, kt_lin, gcoef[0, mi, mw], gcoef[1, mi, mw],
                mu[mi, mw], mu_r[mi, mw], inertia[i], dt, wh[c, 0], wh[c, 1], wh[c, 2])
            wh[c, 0] = h0
            wh[c, 1] = h1
            wh[c, 2] = h2
            if nh > H_ET:
                wh[c, H_EN] += p_dm * dt
                wh[c, H_ET] -= ftv * dt
            F[i, 0] += fx
            F[i, 1] += fy
            F[i, 2] += fz
            # (-a n) x F
            F[i, 3] += -a * (ny * fz - nz * fy) + trx
            F[i, 4] += -a * (nz * fx - nx * fz) + try_
            F[i, 5] += -a * (nx * fy - ny * fx) + trz
            # the torque the mesh's drive supplies: (q - centre) x F_i
            m_torque[m, 0] += ry * fz - rz * fy
            m_torque[m, 1] += rz * fx - rx * fz
            m_torque[m, 2] += rx * fy - ry * fx
            if mk.motion[m, 0] == 1.0:
                td += rx * fy - ry * fx
            t = c_i[c, 0]
            m_wear[0, t] += p_sh * dt
            if vn_w < 0.0 and fn_w > 0.0:
                m_wear[1, t] += _finnie(vrx, vry, vrz, vn_w, fx, fy, fz, finnie_k) * dt
            C[i] += 1
            n_pm += 1
            if delta > max_ov * ri:
                max_ov = delta / ri
            if want_energy:
                e_el += e_c
        for s in range(nslots):
            if m_slot[i, s] >= 0 and nh > H_ET:
                _record_collision(spec, class_spec, spec_par, P_BALL_MESH + kind[i], m_hist[i, s, H_EN],
                                  m_hist[i, s, H_ET], mass[i], cls[i])
        for s in range(nslots):
            if s < nc:
                m_slot[i, s] = c_i[s, 0]
                for hc in range(nh):
                    m_hist[i, s, hc] = wh[s, hc]
            else:
                m_slot[i, s] = -1
    return td, n_pm, max_ov, e_el


# particles whose forces are finished, and who are kicked and drifted, together (see compute_forces):
# small enough that a tile's data stay in the L2 cache (1e5 particles, one thread: 142 ns per particle-step
# at 256 against 149 at 1024), large enough that the calls per tile stay few: each call's array arguments
# take reference-count atomics, which threads contend for (lab_ball_mill_305 on two threads: 13.2 s at
# 256 against 11.6 s at 1024)
TILE = 256
TILE_THREADS = 1024


@njit(cache=True, error_model="numpy", nogil=True)
def plan_blocks(nb_start, nb_j, wall_seg, bounds, remote_idx):
    """Split the particles into ``bounds.shape[0] - 1`` blocks of consecutive particles with equal
    estimated work (list pairs, plus 4 for a particle that touched the liner last step: a half list gives
    low indices more pairs), one per thread of compute_forces, and list in ``remote_idx`` the particles
    that a pair of another block touches (returns how many). Those are finished after all blocks; every
    other particle is finished by its own block as soon as its forces are complete. Valid until the list
    or the particle order changes."""
    n = nb_start.shape[0] - 1
    nt = bounds.shape[0] - 1
    bounds[0] = 0
    if nt == 1:
        bounds[1] = n
        return 0
    # cumulative work: 1 per particle, 1 per list pair, 4 more for a particle on the liner
    cum = np.empty(n + 1)
    cum[0] = 0.0
    for i in range(n):
        cum[i + 1] = cum[i] + 1.0 + (nb_start[i + 1] - nb_start[i]) + (4.0 if wall_seg[i, 0] >= 0 else 0.0)
    target = cum[n] / nt
    kb = 1
    for i in range(n):
        acc = cum[i + 1]
        while kb < nt and acc >= kb * target:
            bounds[kb] = i + 1
            kb += 1
    while kb <= nt:
        bounds[kb] = n
        kb += 1
    flag = np.zeros(n, np.uint8)
    for t in range(nt):
        hi = bounds[t + 1]
        for i in range(bounds[t], hi):
            k = nb_start[i + 1] - 1
            while k >= nb_start[i] and nb_j[k] >= hi:      # rows are sorted by j
                flag[nb_j[k]] = 1
                k -= 1
    m = 0
    for i in range(n):
        if flag[i]:
            remote_idx[m] = i
            m += 1
    return m


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _finish(i, fx, fy, fz, tx, ty, tz, cc, mass, gravity, force, torque, coord, free_steps, inv_mass,
            inv_inertia, kick_half_dt, drift_dt, pos, vel, omg, zimage, pos_ref, length, half):
    """Store particle i's total force and torque (contacts fx .. tz, plus m ``gravity``) and contact count cc;
    kick (and drift) it as compute_forces describes. Returns its squared displacement since the list
    build after a drift, else 0."""
    fx += mass[i] * gravity[0]
    fy += mass[i] * gravity[1]
    fz += mass[i] * gravity[2]
    force[i, 0] = fx
    force[i, 1] = fy
    force[i, 2] = fz
    torque[i, 0] = tx
    torque[i, 1] = ty
    torque[i, 2] = tz
    coord[i] = cc
    free_steps[i] = 0 if cc > 0 else free_steps[i] + 1
    d2 = 0.0
    if kick_half_dt != 0.0:
        a = kick_half_dt * inv_mass[i]
        b = kick_half_dt * inv_inertia[i]
        if drift_dt != 0.0:
            a *= 2.0                   # this step's closing and the next step's opening half kick
            b *= 2.0
        vel[i, 0] += a * fx
        vel[i, 1] += a * fy
        vel[i, 2] += a * fz
        omg[i, 0] += b * tx
        omg[i, 1] += b * ty
        omg[i, 2] += b * tz
        if drift_dt != 0.0:
            d2 = _drift(i, drift_dt, pos, vel, zimage, pos_ref, length, half)
    return d2


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def compute_forces(bodies, contact, liner, pairs, walls, tallies, scratch, mk, length, gravity, theta,
                   omega_drum, dt, want_energy, diag, kick_half_dt, drift_dt, disp_buf, n_remote, shell_turns):
    """Contact and body forces on every particle for the current positions and velocities; with
    ``kick_half_dt`` != 0 also the closing half kick of velocity Verlet (v += F / m x kick_half_dt), and
    with ``drift_dt`` != 0 the opening half kick and the drift of the next step as well (one pass over
    the particles per step; ``diag[D_DISP2]`` then holds the largest squared displacement since the last
    list build).

    One pass: the half list has j > i, so once the rows up to i are done no pair adds to particle i
    any more. Each block of particles is walked in tiles of TILE: the pairs of the tile's rows, the
    liner contacts of its particles, and then those particles are finished (force stored, kicked,
    drifted) while their data are still in cache; later rows read only particles j > i, which have not
    moved yet. Work is split into the ``bounds`` blocks of ``plan_blocks``, one per thread; each block
    writes only its own buffers (``fbuf[t]`` force and torque, ``cbuf[t]`` contact counts, ``dbuf[t]``
    diagnostics, scratch rows ``scr[t]``, ``scr_i[t]``, ``scr_g[t]``, ``scr_c[t]``, ``scr_gin[t]``, ``scr_gout[t]``, ``wall_hist_new[t]``, and the
    accumulators below). A particle that a pair of another block touches (``remote_idx[:n_remote]``) is
    left to the end, when every block is done, and then finished from the sum of the blocks' buffers
    (``disp_buf``: scratch); so the result does not depend on thread timing. Every buffer entry is cleared when read.
    (Scratch arrays come from the caller: numba would hoist an allocation out of the parallel loop and
    the threads would share it.) Pair tables ``ystar, gstar, mu, mu_r`` are (n_mat, n_mat), ``gcoef`` (2, n_mat, n_mat)
    (``damping_coefficients``); the
    liner uses row ``liner_mat``. ``bin_rmin[b]`` bounds from below the distance from the axis to the
    segments of angular bin ``b``. ``coord`` receives the number of contacts of each particle;
    ``free_steps`` counts, per particle, the steps since its last contact (0 while in contact).

    Per-thread accumulators, summed by the caller when read: ``seg_t[t, 0]`` shear work [J] per liner
    segment (Archard's wear driver); with four rows (``Simulation(record_loads=True)``) also ``seg_t[t, 2]``
    and ``seg_t[t, 3]``, the normal (into the liner) and tangential impulse [N s] on each segment; ``seg_t[t, 1]`` the integral of (v . r) |F| f(alpha) dt over
    approaching contacts per segment (seed 000 eq. 7 without its constant 2 c / (p phi K); ``finnie_k``
    is Finnie's force ratio K); ``aw_t[t, 0 | 1]`` the same two by the lab-frame angle of the contact point
    (bins over [-pi, pi) from the downward vertical, counter-clockwise); ``spec_t[t]`` and ``cspec_t[t]``
    the spectra of finished contacts by pair type (``kind``: 0 ball, 1 rock) and by size class.
    """
    pos, vel, omg, force, torque, radius, mass, inertia, inv_mass, inv_inertia, mat, cls, kind, zimage, pos_ref = bodies
    law, ystar, gstar, kn_lin, kt_lin, gcoef, mu, mu_r, liner_mat, one_mat = contact
    seg_a, seg_b, seg_n, seg_len, vertex_convex, bin_start, bin_items, bin_rmin, r_inner_min, finnie_k = liner
    nb_start, nb_j, nb_hist = pairs
    wall_seg, wall_hist, wall_hist_new = walls
    seg_t, aw_t, spec_t, cspec_t, spec_par, coord, free_steps = tallies
    fbuf, cbuf, dbuf, scr, scr_i, scr_g, scr_c, scr_gin, scr_gout, bounds, remote_idx = scratch
    half = 0.5 * length
    nt = fbuf.shape[0]
    nh = nb_hist.shape[1]
    nslots = wall_seg.shape[1]
    tile = TILE if nt == 1 else TILE_THREADS
    for th in prange(nt):
        lo = bounds[th]
        hi = bounds[th + 1]
        F = fbuf[th]                       # zero on entry: every entry is cleared when read
        C = cbuf[th]
        spec = spec_t[th]
        class_spec = cspec_t[th]
        angle_wear = aw_t[th]
        n_pp = 0
        n_pw = 0
        max_ov = 0.0
        e_el = 0.0
        torque_drum = 0.0
        d2max = 0.0
        r = 0                              # next entry of remote_idx
        while r < n_remote and remote_idx[r] < lo:
            r += 1
        for a in range(lo, hi, tile):
            b = min(a + tile, hi)
            # ---------------- particle–particle ----------------
            npp, mo, ee = _pair_forces(a, b, pos, vel, omg, radius, mass, inertia, mat, kind, cls, length,
                                       nb_start, nb_j, nb_hist, law, ystar, gstar, kn_lin, kt_lin, gcoef, mu,
                                       mu_r, one_mat, dt, want_energy, spec, class_spec, spec_par, F, C, scr_c[th], scr_gin[th], scr_gout[th])
            n_pp += npp
            if mo > max_ov:
                max_ov = mo
            e_el += ee
            # ---------------- particle–liner ----------------
            td, npw, max_ov, e_el = _liner_forces(
                a, b, pos, vel, omg, radius, mass, inertia, mat, kind, cls, nh, law, ystar, gstar, kn_lin, kt_lin,
                gcoef, mu, mu_r, liner_mat, seg_a, seg_b, seg_n, seg_len, vertex_convex, bin_start, bin_items,
                bin_rmin, r_inner_min, theta, omega_drum, wall_seg, wall_hist, finnie_k, dt, want_energy, spec,
                class_spec, spec_par, seg_t[th], angle_wear, scr_i[th], scr[th, 16:16 + nslots], scr_g[th],
                wall_hist_new[th], F, C, max_ov, e_el)
            torque_drum += td * shell_turns
            n_pw += npw
            # ---------------- particle–mesh walls ----------------
            # ``mk`` None (a case without mesh walls): numba prunes this branch when it compiles, and a first
            # run does not compile _mesh_forces (16 s). The thread index as int64: the parallel body types it
            # uint64 and the serial fallback int64, and _mesh_forces was compiled once for each (15 s)
            if mk is not None:
                td, npw, max_ov, e_el = _mesh_forces(a, b, np.int64(th), mk, pos, vel, omg, radius, mass, inertia,
                                                     mat, kind, cls, nh, law, ystar, gstar, kn_lin, kt_lin, gcoef,
                                                     mu, mu_r, finnie_k, dt, want_energy, spec, class_spec,
                                                     spec_par, F, C, max_ov, e_el)
                torque_drum += td
                n_pw += npw
            # ---------------- finish the tile's own particles ----------------
            for i in range(a, b):
                if r < n_remote and remote_idx[r] == i:
                    r += 1                 # touched by another block: finished at the end
                    continue
                d2 = _finish(i, F[i, 0], F[i, 1], F[i, 2], F[i, 3], F[i, 4], F[i, 5], C[i], mass, gravity, force,
                             torque, coord, free_steps, inv_mass, inv_inertia, kick_half_dt, drift_dt, pos, vel,
                             omg, zimage, pos_ref, length, half)
                F[i, 0] = 0.0
                F[i, 1] = 0.0
                F[i, 2] = 0.0
                F[i, 3] = 0.0
                F[i, 4] = 0.0
                F[i, 5] = 0.0
                C[i] = 0
                if d2 > d2max:
                    d2max = d2
        dbuf[th, D_TORQUE_Z] = torque_drum
        dbuf[th, D_MAX_OVERLAP] = max_ov
        dbuf[th, D_N_PP] = n_pp
        dbuf[th, D_N_PW] = n_pw
        dbuf[th, D_ELASTIC_E] = e_el
        dbuf[th, D_DISP2] = d2max
    diag[:] = 0.0
    for t in range(nt):
        diag[D_TORQUE_Z] += dbuf[t, D_TORQUE_Z]
        diag[D_MAX_OVERLAP] = max(diag[D_MAX_OVERLAP], dbuf[t, D_MAX_OVERLAP])
        diag[D_N_PP] += dbuf[t, D_N_PP]
        diag[D_N_PW] += dbuf[t, D_N_PW]
        diag[D_ELASTIC_E] += dbuf[t, D_ELASTIC_E]
        diag[D_DISP2] = max(diag[D_DISP2], dbuf[t, D_DISP2])
    if n_remote > 0:
        # particles touched by more than one block, from the sum of the blocks' buffers
        for q in prange(n_remote):
            i = remote_idx[q]
            fx = 0.0
            fy = 0.0
            fz = 0.0
            tx = 0.0
            ty = 0.0
            tz = 0.0
            cc = 0
            for t in range(nt):
                fx += fbuf[t, i, 0]
                fy += fbuf[t, i, 1]
                fz += fbuf[t, i, 2]
                tx += fbuf[t, i, 3]
                ty += fbuf[t, i, 4]
                tz += fbuf[t, i, 5]
                cc += cbuf[t, i]
                for c in range(6):
                    fbuf[t, i, c] = 0.0
                cbuf[t, i] = 0
            disp_buf[q] = _finish(i, fx, fy, fz, tx, ty, tz, cc, mass, gravity, force, torque, coord, free_steps,
                                  inv_mass, inv_inertia, kick_half_dt, drift_dt, pos, vel, omg, zimage, pos_ref,
                                  length, half)
        for q in range(n_remote):
            if disp_buf[q] > diag[D_DISP2]:
                diag[D_DISP2] = disp_buf[q]


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _kick(i, vel, omg, force, torque, inv_mass, inv_inertia, half_dt):
    """Half kick of particle i: velocity and spin by half_dt x force / mass and torque / inertia."""
    a = half_dt * inv_mass[i]
    vel[i, 0] += a * force[i, 0]
    vel[i, 1] += a * force[i, 1]
    vel[i, 2] += a * force[i, 2]
    b = half_dt * inv_inertia[i]
    omg[i, 0] += b * torque[i, 0]
    omg[i, 1] += b * torque[i, 1]
    omg[i, 2] += b * torque[i, 2]


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def kick(vel, omg, force, torque, inv_mass, inv_inertia, half_dt):
    for i in prange(vel.shape[0]):
        _kick(i, vel, omg, force, torque, inv_mass, inv_inertia, half_dt)


@njit(cache=True, error_model="numpy", nogil=True)
def drift(pos, vel, dt, length, zimage):
    for i in range(pos.shape[0]):
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        pos[i, 2] += dt * vel[i, 2]
    wrap_z(pos, length, zimage)


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def kick_drift(pos, vel, omg, force, torque, inv_mass, inv_inertia, half_dt, dt, length, zimage, pos_ref,
               disp2):
    """First half kick, drift and periodic wrap in one parallel pass over the particles; returns the
    largest squared displacement since the last list build (``disp2``: per-particle scratch). The loop
    is split finely by the scheduler (no fixed blocks), so a thread that the OS holds back delays it least."""
    n = pos.shape[0]
    half = 0.5 * length
    for i in prange(n):
        _kick(i, vel, omg, force, torque, inv_mass, inv_inertia, half_dt)
        disp2[i] = _drift(i, dt, pos, vel, zimage, pos_ref, length, half)
    m = 0.0
    for i in range(n):
        if disp2[i] > m:
            m = disp2[i]
    return m


@njit(cache=True, error_model="numpy", nogil=True)
def bin_segments(seg_a, seg_b, nbins, margin_rad):
    """Angular bins over [0, 2 pi) of the drum frame; each lists the segments whose angular span,
    widened by ``margin_rad``, overlaps it. Returns (bin_start, bin_items)."""
    nseg = seg_a.shape[0]
    two_pi = 2.0 * math.pi
    width = two_pi / nbins
    counts = np.zeros(nbins, dtype=np.int64)
    lo = np.empty(nseg, dtype=np.int64)
    hi = np.empty(nseg, dtype=np.int64)
    for s in range(nseg):
        a0 = math.atan2(seg_a[s, 1], seg_a[s, 0])
        a1 = math.atan2(seg_b[s, 1], seg_b[s, 0])
        # shortest arc from a0 to a1
        d = a1 - a0
        d = d - two_pi * math.floor((d + math.pi) / two_pi)
        start = a0 if d >= 0.0 else a0 + d
        span = abs(d)
        b0 = int(math.floor((start - margin_rad) / width))
        b1 = int(math.floor((start + span + margin_rad) / width))
        lo[s] = b0
        hi[s] = b1
        for b in range(b0, b1 + 1):
            counts[b % nbins] += 1
    bin_start = np.zeros(nbins + 1, dtype=np.int64)
    for b in range(nbins):
        bin_start[b + 1] = bin_start[b] + counts[b]
    fill = bin_start[:-1].copy()
    items = np.empty(bin_start[nbins], dtype=np.int64)
    for s in range(nseg):
        for b in range(lo[s], hi[s] + 1):
            bb = b % nbins
            items[fill[bb]] = s
            fill[bb] += 1
    # sort each bin's list so that the segment order (and the history slot order) is deterministic
    for b in range(nbins):
        items[bin_start[b]:bin_start[b + 1]] = np.sort(items[bin_start[b]:bin_start[b + 1]])
    return bin_start, items


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def kinetic_energy(vel, omg, mass, inertia):
    e = 0.0
    for i in prange(vel.shape[0]):
        e += 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2) + \
            0.5 * inertia[i] * (omg[i, 0] ** 2 + omg[i, 1] ** 2 + omg[i, 2] ** 2)
    return e


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def sample_charge(pos, vel, mass, free_steps, free_min_steps, r_annulus_in, r_annulus_out, angle_hist,
                  omega_drum, omega_tol, phi_prev, phi_turned):
    """Accumulate the angular histogram of particles in the outer annulus (angle CCW from the
    downward vertical, bins over [-pi, pi)); return (sum m x, sum m y, sum m z, n free flight, n co-rotating).
    A particle is in free flight when it has had no contact for at least ``free_min_steps`` steps.
    ``phi_turned`` accumulates each particle's polar angle turned since the first sample (unwrapped from
    ``phi_prev``; samples must be less than half a turn apart). In parallel (a sample every 50 steps
    done by one thread cost two threads 2 % of their time); the histogram is filled afterwards.
    """
    nb = angle_hist.shape[0]
    n = pos.shape[0]
    bins = np.empty(n, np.int64)
    mx = 0.0
    my = 0.0
    mz = 0.0
    nfree = 0
    ncorot = 0
    for i in prange(n):
        x = pos[i, 0]
        y = pos[i, 1]
        mx += mass[i] * x
        my += mass[i] * y
        mz += mass[i] * pos[i, 2]
        if free_steps[i] >= free_min_steps:
            nfree += 1
        r2 = x * x + y * y
        if r2 > 0.0:
            w = (x * vel[i, 1] - y * vel[i, 0]) / r2
            if omega_drum != 0.0 and abs(w - omega_drum) < omega_tol * abs(omega_drum):
                ncorot += 1
        phi = math.atan2(y, x)
        dphi = phi - phi_prev[i]
        if dphi > math.pi:
            dphi -= 2.0 * math.pi
        elif dphi < -math.pi:
            dphi += 2.0 * math.pi
        phi_turned[i] += dphi
        phi_prev[i] = phi
        r = math.sqrt(r2)
        b = -1
        if r >= r_annulus_in and r <= r_annulus_out:
            ang = math.atan2(x, -y)          # 0 at the bottom, positive counter-clockwise
            b = int((ang + math.pi) / (2.0 * math.pi) * nb)
            if b >= nb:
                b = nb - 1
            if b < 0:
                b = 0
        bins[i] = b
    for i in range(n):
        if bins[i] >= 0:
            angle_hist[bins[i]] += 1.0
    return mx, my, mz, nfree, ncorot


N_SAMPLE_COLS = 10


@njit(cache=True, error_model="numpy", nogil=True)
def spatial_order(pos, box_half, cell_size, ncx, ncy, ncz, key_count):
    """A permutation (new slot -> old index) that puts the particles in the order of their cells (the
    cells of build_neighbours): the longer of the axial and x cell rows slowest, then the other, then y
    (a stable counting sort: ties keep their old order, so the order is a function of the positions
    alone). Particles that touch are then close in memory, and so are
    the data a contact reads and writes for both of its particles; along a long slice the blocks of
    consecutive particles that the threads own become slabs across the axis. ``key_count``: scratch of
    ncx * ncy * ncz + 1 integers."""
    n = pos.shape[0]
    key = np.empty(n, np.int64)
    key_count[:] = 0
    for i in range(n):
        cx, cy, cz = _cell(i, pos, box_half, cell_size, ncx, ncy, ncz)
        if ncz >= ncx:
            k = (cz * ncx + cx) * ncy + cy
        else:
            k = (cx * ncz + cz) * ncy + cy
        key[i] = k
        key_count[k + 1] += 1
    for k in range(key_count.shape[0] - 1):
        key_count[k + 1] += key_count[k]
    perm = np.empty(n, np.int64)
    for i in range(n):
        perm[key_count[key[i]]] = i
        key_count[key[i]] += 1
    return perm


@njit(cache=True, error_model="numpy", nogil=True)
def remap_list(inv, old_start, old_j, old_hist, new_start, new_j, new_hist):
    """The half list (j > i, rows sorted by j) of the same pairs, with their history, after particle
    ``i`` became particle ``inv[i]``. A pair whose two particles swap order (the row is the lower
    index) keeps its history with the tangential spring reversed: the spring is that of the row's
    particle relative to the other one. Nothing is lost, so the next step sees the same contacts."""
    n = inv.shape[0]
    nh = old_hist.shape[1]
    npairs = old_start[n]
    for i in range(n + 1):
        new_start[i] = 0
    for i in range(n):
        a = inv[i]
        for k in range(old_start[i], old_start[i + 1]):
            b = inv[old_j[k]]
            new_start[min(a, b) + 1] += 1
    for i in range(n):
        new_start[i + 1] += new_start[i]
    fill = new_start[:n].copy()
    for i in range(n):
        a = inv[i]
        for k in range(old_start[i], old_start[i + 1]):
            b = inv[old_j[k]]
            sign = 1.0
            if b < a:
                row = b
                other = a
                sign = -1.0
            else:
                row = a
                other = b
            p = fill[row]
            fill[row] += 1
            new_j[p] = other
            for c in range(nh):
                new_hist[p, c] = old_hist[k, c]
            for c in range(min(nh, 3)):
                new_hist[p, c] *= sign
    # sort each row by j, carrying the history
    tmp = np.empty(nh)
    for r in range(n):
        for p in range(new_start[r] + 1, new_start[r + 1]):
            jj = new_j[p]
            q = p - 1
            while q >= new_start[r] and new_j[q] > jj:
                q -= 1
            q += 1
            if q < p:
                for c in range(nh):
                    tmp[c] = new_hist[p, c]
                for m in range(p, q, -1):
                    new_j[m] = new_j[m - 1]
                    for c in range(nh):
                        new_hist[m, c] = new_hist[m - 1, c]
                new_j[q] = jj
                for c in range(nh):
                    new_hist[q, c] = tmp[c]
    return npairs


@njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def take_list(npairs, nb_start, nb_j, nb_hist, nb_start_b, nb_j_b, nb_hist_b, pos, pos_ref):
    """Make the freshly built list (``*_b``) the current one and remember the positions it was built at."""
    for i in prange(nb_start.shape[0]):
        nb_start[i] = nb_start_b[i]
    nh = nb_hist.shape[1]
    for k in prange(npairs):
        nb_j[k] = nb_j_b[k]
        for c in range(nh):
            nb_hist[k, c] = nb_hist_b[k, c]
    for i in prange(pos.shape[0]):
        pos_ref[i, 0] = pos[i, 0]
        pos_ref[i, 1] = pos[i, 1]
        pos_ref[i, 2] = pos[i, 2]


@njit(cache=True, error_model="numpy", nogil=True)
def run_steps(nsteps, step0, dt, length, gravity, box_half, skin, cell_size, bodies, contact, liner, pairs,
              build, walls, tallies, scratch, mk, omega_drum, free_min_steps, sample_every, sample_out,
              angle_hist, r_ann_in, r_ann_out, omega_tol, phi_prev, phi_turned, overlap_limit, state,
              shell_turns):
    """Advance up to ``nsteps`` velocity-Verlet steps (kick-drift-kick). ``mk``: the mesh walls
    (:data:`dem._mesh_kernels.MeshArrays`), posed each step, or None when there are none (the mesh code is
    then not compiled).
    ``shell_turns``: 1.0 when the liner polyline turns with the drum (a tumbling mill), 0.0 when it stands
    (the chamber of a vertical mill, whose ``drum`` meshes, the screw, turn at ``omega_drum``); the drive's
    torque then comes from the turning meshes alone.

    ``state`` (float64[8], fields ``S_*``): ``S_ANGLE`` drum angle [rad], ``S_REBUILDS`` list rebuilds,
    ``S_PAIRS`` pairs in list, ``S_STATUS`` (``STATUS_OK``; ``STATUS_LIST_FULL``: grow the list and call
    again; ``STATUS_OVERLAP``: overlap above ``overlap_limit``; ``STATUS_NONFINITE``: a non-finite force),
    ``S_STEPS`` steps done in this call, ``S_TORQUE_SUM`` running sum of drum torque over all steps [N m],
    ``S_MAX_OVERLAP`` largest overlap / radius seen, ``S_SAMPLES`` samples written so far.
    The arrays come in the named groups above (``bodies``: :data:`Bodies`, ``contact``: :data:`ContactLaw`,
    ``liner``: :data:`LinerArrays`, ``pairs``/``build``: :data:`Pairs`/:data:`ListBuild`, ``walls``,
    ``tallies``, ``scratch``).
    ``sample_out`` rows, one per ``sample_every`` steps counted from ``step0``:
    0 time-mean drum torque over the interval [N m], 1 sum m x [kg m], 2 sum m y [kg m],
    3 particles in free flight, 4 particles turning with the shell, 5 pair contacts,
    6 liner contacts, 7 elastic energy [J], 8 kinetic energy [J], 9 potential energy m g y [J].
    The forces in ``force``/``torque`` on entry must belong to the current positions.
    """
    pos, vel, omg, force, torque, radius, mass, inertia, inv_mass, inv_inertia, mat, cls, kind, zimage, pos_ref = bodies
    law, ystar, gstar, kn_lin, kt_lin, gcoef, mu, mu_r, liner_mat, one_mat = contact
    seg_a, seg_b, seg_n, seg_len, vertex_convex, bin_start, bin_items, bin_rmin, r_inner_min, finnie_k = liner
    nb_start, nb_j, nb_hist = pairs
    nb_start_b, nb_j_b, nb_hist_b, cell_of, cell_count, cell_first, cell_items = build
    wall_seg, wall_hist, wall_hist_new = walls
    seg_t, aw_t, spec_t, cspec_t, spec_par, coord, free_steps = tallies
    fbuf, cbuf, dbuf, scr, scr_i, scr_g, scr_c, scr_gin, scr_gout, bounds, remote_idx = scratch
    diag = np.zeros(N_DIAG)
    theta = state[S_ANGLE]
    skin_half_sq = (0.5 * skin) ** 2
    half_dt = 0.5 * dt
    tsum = 0.0
    nsample = int(state[S_SAMPLES])
    interval_sum = 0.0
    interval_n = 0
    disp_buf = np.empty(pos.shape[0])
    n_remote = plan_blocks(nb_start, nb_j, wall_seg, bounds, remote_idx)   # (the list may be new)
    pending = False          # this step's opening kick and drift were done with the last step's forces
    disp2 = 0.0
    for s in range(nsteps):
        if not pending:
            disp2 = kick_drift(pos, vel, omg, force, torque, inv_mass, inv_inertia, half_dt, dt, length, zimage,
                               pos_ref, disp_buf)
        pending = False
        theta += omega_drum * dt
        if disp2 > skin_half_sq:
            npairs = build_neighbours(pos, radius, length, box_half, skin, cell_size,
                                      nb_start, nb_j, nb_hist, nb_start_b, nb_j_b, nb_hist_b,
                                      cell_of, cell_count, cell_first, cell_items, fbuf.shape[0])
            if npairs < 0:
                # undo this step's drift and kick so that the caller can grow the list and go on
                drift(pos, vel, -dt, length, zimage)
                kick(vel, omg, force, torque, inv_mass, inv_inertia, -half_dt)
                state[S_ANGLE] = theta - omega_drum * dt
                state[S_PAIRS] = -npairs
                state[S_STATUS] = STATUS_LIST_FULL
                state[S_STEPS] = s
                state[S_TORQUE_SUM] += tsum
                state[S_SAMPLES] = nsample
                return
            take_list(npairs, nb_start, nb_j, nb_hist, nb_start_b, nb_j_b, nb_hist_b, pos, pos_ref)
            n_remote = plan_blocks(nb_start, nb_j, wall_seg, bounds, remote_idx)
            state[S_REBUILDS] += 1
            state[S_PAIRS] = npairs
        if mk is not None:
            update_poses(mk.motion, mk.angles, omega_drum, dt, mk.pose)
        is_sample = sample_every > 0 and (step0 + s + 1) % sample_every == 0
        # merge the next step's opening kick and drift into this step's force pass, except on sampling
        # steps (the samples need the velocities at the full step) and at the end of the call
        merge = (not is_sample) and s + 1 < nsteps
        drift_dt = dt if merge else 0.0
        compute_forces(bodies, contact, liner, pairs, walls, tallies, scratch, mk, length, gravity,
                       theta * shell_turns, omega_drum * shell_turns, dt, is_sample, diag, half_dt, drift_dt,
                       disp_buf, n_remote, shell_turns)
        if merge:
            disp2 = diag[D_DISP2]
            pending = True
        tq = diag[D_TORQUE_Z]
        tsum += tq
        interval_sum += tq
        interval_n += 1
        if diag[D_MAX_OVERLAP] > state[S_MAX_OVERLAP]:
            state[S_MAX_OVERLAP] = diag[D_MAX_OVERLAP]
        if diag[D_MAX_OVERLAP] > overlap_limit or not math.isfinite(tq):
            if merge:
                # take back the next step's drift and opening kick: the state is that of step s + 1
                drift(pos, vel, -dt, length, zimage)
                kick(vel, omg, force, torque, inv_mass, inv_inertia, -half_dt)
            state[S_ANGLE] = theta
            state[S_STATUS] = STATUS_OVERLAP if math.isfinite(tq) else 3
            state[S_STEPS] = s + 1
            state[S_TORQUE_SUM] += tsum
            state[S_SAMPLES] = nsample
            return
        if is_sample and nsample < sample_out.shape[0]:
            mx, my, mz, nfree, ncorot = sample_charge(pos, vel, mass, free_steps, free_min_steps, r_ann_in,
                                                  r_ann_out, angle_hist, omega_drum, omega_tol, phi_prev,
                                                  phi_turned)
            sample_out[nsample, 0] = interval_sum / interval_n
            sample_out[nsample, 1] = mx
            sample_out[nsample, 2] = my
            sample_out[nsample, 3] = nfree
            sample_out[nsample, 4] = ncorot
            sample_out[nsample, 5] = diag[D_N_PP]
            sample_out[nsample, 6] = diag[D_N_PW]
            sample_out[nsample, 7] = diag[D_ELASTIC_E]
            sample_out[nsample, 8] = kinetic_energy(vel, omg, mass, inertia)
            sample_out[nsample, 9] = -(gravity[0] * mx + gravity[1] * my + gravity[2] * mz)
            nsample += 1
            interval_sum = 0.0
            interval_n = 0
    state[S_ANGLE] = theta
    state[S_STATUS] = STATUS_OK
    state[S_STEPS] = nsteps
    state[S_TORQUE_SUM] += tsum
    state[S_SAMPLES] = nsample
