"""Numba kernels of the triangle-mesh walls (:mod:`dem.mesh`, installed as ``milltwin.dem._mesh_kernels``):
closest features, contact deduplication, forces, and the meshes' torque and wear.

Closest point of a triangle to a point: the Voronoi-region walk of Ericson, *Real-Time Collision Detection*
(2005), Sec. 5.1.5, which also says which feature holds the point (a face, one of three edges, one of three
vertices).

Deduplication, per particle (the behaviour of LIGGGHTS' mesh walls; Kloss et al., Prog. Comput. Fluid
Dyn. 12 (2012) 140-152): every triangle within reach reports its closest feature; faces are kept, but of
two faces of one mesh within 10 degrees of parallel only the deeper (as the 2D liner's joints); an edge or a
vertex reported by several triangles is stored once (by its global id); an edge is kept unless a kept face's
triangle owns it; a vertex is kept unless a kept face or edge belongs to a triangle that owns it.
A particle over the joint of two coplanar triangles then has one contact, not two (its force is continuous
across the joint), a particle on a convex edge has one, and a particle in a concave corner has one per face.

Flat features (LIGGGHTS' inactive edges and corners): an edge between two coplanar triangles, or a vertex
all of whose triangles are coplanar (the centre of a fan of triangles on a disc, a shaft's cap), is no
contact of its own where a coplanar face is touched: a sphere 1 mm off the centre of a 48-triangle cap
otherwise touched its face and three edges of the fan's far triangles (2.3 x the Hertz force), and one on
the centre reported 48 candidates. Such features are found once per mesh (``dem.mesh.build_mesh_set``,
``topo`` columns 7..12); a candidate of the same edge or vertex as a stored one is not stored again, and a
flat one gives up its row to a face or sharp feature when the rows are full.

Tangential history is kept per (particle, triangle) in ``MESH_SLOTS`` slots; a contact that moves onto a
triangle that shares a vertex with the one it left keeps its spring (rotated onto the new tangent plane by
``_contact``), as a contact sliding over a joint of the 2D liner does.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

MeshArrays = namedtuple("MeshArrays", (
    "tri",          # (T, 4, 3) corners and unit normal, body frame [m]
    "topo",         # (T, 13) int32 mesh, global edge ids (ab, bc, ca), global vertex ids (a, b, c), flat flags of those six
    "grid",         # (M, 8) origin, cell size, cells per axis, first cell
    "cell_start",   # (C + 1,) int64
    "cell_items",   # int32 triangles per cell
    "mat",          # (M,) int32 material index
    "motion",       # (M, 8) kind, axis, centre, own speed [rad/s]
    "pose",         # (M, 5, 3) rotation body -> lab (rows), centre, angular velocity [rad/s]
    "angles",       # (M,) turned angle [rad]
    "slot",         # (N, MESH_SLOTS) int32 triangle of each history slot, -1 free (per particle)
    "hist",         # (N, MESH_SLOTS, hist_cols) tangential spring (+ energies) (per particle)
    "wear_t",       # (threads, 2, T) shear work [J], Finnie integral per triangle
    "torque_t",     # (threads, M, 3) sum over steps of the torque each mesh's drive supplies [N m]
    "c_i",          # (threads, MESH_CAND, 3) int64 scratch: triangle, feature, mesh
    "c_f",          # (threads, MESH_CAND, 7) scratch: overlap, normal, contact point
    "wh",           # (threads, MESH_CAND, hist_cols) scratch: new histories
    "lost",         # (threads, 3) int64 mesh contacts not computed (beyond MESH_CAND candidates or MESH_SLOTS
                    # contacts), the particle with the most features at once, and how many
))
"""The mesh walls' arrays as the kernels take them (one argument instead of seventeen); built by
:class:`dem.simulation.Simulation` from a :class:`dem.mesh.MeshSet`."""

MESH_SLOTS = 10         # mesh contacts kept per particle (a ball in a corner of three faces needs 3, in the
                        # tip of an n-sided funnel n)
MESH_CAND = 48          # candidate features per particle before deduplication
FLAT_DEG = 1.0          # [deg] an edge whose two triangles meet within this of coplanar, or a vertex whose
                        # triangles all lie within half of it of their mean plane, is flat (see mesh_candidates)
FLAT_COS = math.cos(math.radians(FLAT_DEG))
# Two wall faces whose normals differ by less than 10 degrees count as one contact, the deeper (a joint of a
# polygonal shell, or of a re-meshed surface's facets): the 2D liner's rule (dem._kernels._liner_forces) and
# the mesh's (mesh_candidates)
COPLANAR_COS = 0.984807753012208
F_FACE = 0              # feature codes: 0 face, 1..3 edges ab, bc, ca, 4..6 vertices a, b, c
FRONT_TOL = 1e-12       # [m] a centre this far behind a triangle's plane is on its back side


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def closest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point (qx, qy, qz) of triangle abc to p and its feature code (F_FACE, 1 + edge, 4 + vertex)."""
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 4                                   # vertex a
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 5                                   # vertex b
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 1     # edge ab
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 6                                   # vertex c
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 3     # edge ca
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 2   # edge bc
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, F_FACE


@njit(cache=True, error_model="numpy", nogil=True)
def closest_on_triangle_arr(p, tri):
    """Array form of :func:`closest_on_triangle` for tests: p (3,), tri (3, 3) -> (q (3,), feature)."""
    qx, qy, qz, f = closest_on_triangle(p[0], p[1], p[2], tri[0, 0], tri[0, 1], tri[0, 2],
                                        tri[1, 0], tri[1, 1], tri[1, 2], tri[2, 0], tri[2, 1], tri[2, 2])
    return np.array([qx, qy, qz]), f


@njit(cache=True, error_model="numpy", nogil=True)
def update_poses(motion, angles, omega_drum, dt, pose):
    """Advance each mesh's angle by its speed over ``dt`` and write its pose: ``pose[m, 0:3]`` the rotation
    body -> lab (rows), ``pose[m, 3]`` the centre, ``pose[m, 4]`` the angular velocity vector [rad/s].
    ``drum`` meshes turn at ``omega_drum``; ``angles`` holds each mesh's turned angle [rad]."""
    for m in range(motion.shape[0]):
        kind = int(motion[m, 0])
        w = 0.0 if kind == 0 else (omega_drum if kind == 1 else motion[m, 7])
        angles[m] += w * dt
        x = motion[m, 1]
        y = motion[m, 2]
        z = motion[m, 3]
        c = math.cos(angles[m])
        s = math.sin(angles[m])
        C = 1.0 - c
        pose[m, 0, 0] = c + x * x * C
        pose[m, 0, 1] = x * y * C - z * s
        pose[m, 0, 2] = x * z * C + y * s
        pose[m, 1, 0] = y * x * C + z * s
        pose[m, 1, 1] = c + y * y * C
        pose[m, 1, 2] = y * z * C - x * s
        pose[m, 2, 0] = z * x * C - y * s
        pose[m, 2, 1] = z * y * C + x * s
        pose[m, 2, 2] = c + z * z * C
        pose[m, 3, 0] = motion[m, 4]
        pose[m, 3, 1] = motion[m, 5]
        pose[m, 3, 2] = motion[m, 6]
        pose[m, 4, 0] = w * x
        pose[m, 4, 1] = w * y
        pose[m, 4, 2] = w * z


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _owns_vertex(topo, t, vid):
    return topo[t, 4] == vid or topo[t, 5] == vid or topo[t, 6] == vid


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _owns_edge(topo, t, eid):
    return topo[t, 1] == eid or topo[t, 2] == eid or topo[t, 3] == eid


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def mesh_candidates(px, py, pz, ri, tri, topo, grid, cell_start, cell_items, pose, c_i, c_f):
    """The deduplicated mesh contacts of a sphere at lab position p with radius ri: writes for each
    contact k ``c_i[k] = (triangle, feature, mesh)`` and ``c_f[k] = (overlap, normal (3, lab, from the wall
    to the sphere), contact point (3, lab))``; returns how many (at most ``c_i.shape[0]``) and how many
    touching features did not fit in ``c_i`` (0 unless the sphere touches more than its rows)."""
    nmesh = grid.shape[0]
    ncand = 0
    over = 0
    over_flat = 0
    cap = c_i.shape[0]
    for m in range(nmesh):
        # the centre in the mesh's body frame: R^T (p - c)
        dx = px - pose[m, 3, 0]
        dy = py - pose[m, 3, 1]
        dz = pz - pose[m, 3, 2]
        bx = pose[m, 0, 0] * dx + pose[m, 1, 0] * dy + pose[m, 2, 0] * dz
        by = pose[m, 0, 1] * dx + pose[m, 1, 1] * dy + pose[m, 2, 1] * dz
        bz = pose[m, 0, 2] * dx + pose[m, 1, 2] * dy + pose[m, 2, 2] * dz
        size = grid[m, 3]
        ix = int(math.floor((bx - grid[m, 0]) / size))
        iy = int(math.floor((by - grid[m, 1]) / size))
        iz = int(math.floor((bz - grid[m, 2]) / size))
        nx_ = int(grid[m, 4])
        ny_ = int(grid[m, 5])
        nz_ = int(grid[m, 6])
        if ix < 0 or iy < 0 or iz < 0 or ix >= nx_ or iy >= ny_ or iz >= nz_:
            continue
        cell = int(grid[m, 7]) + (ix * ny_ + iy) * nz_ + iz
        for q in range(cell_start[cell], cell_start[cell + 1]):
            t = cell_items[q]
            # one-sided: the centre must be in front of the triangle's plane
            sd = ((bx - tri[t, 0, 0]) * tri[t, 3, 0] + (by - tri[t, 0, 1]) * tri[t, 3, 1]
                  + (bz - tri[t, 0, 2]) * tri[t, 3, 2])
            if sd >= ri or sd <= FRONT_TOL:
                continue
            qx, qy, qz, f = closest_on_triangle(bx, by, bz, tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2],
                                                tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2],
                                                tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2])
            ex = bx - qx
            ey = by - qy
            ez = bz - qz
            d2 = ex * ex + ey * ey + ez * ez
            if d2 >= ri * ri:
                continue
            flat = f != F_FACE and topo[t, 6 + f] != 0
            if f != F_FACE:
                # the same edge or vertex (by its global id) from another triangle: the same contact
                fid = topo[t, f]
                dup = False
                for q in range(ncand):
                    fq = c_i[q, 1]
                    if fq != F_FACE and (fq <= 3) == (f <= 3) and topo[c_i[q, 0], fq] == fid:   # (ids are global)
                        dup = True
                        break
                if dup:
                    continue
            row = ncand
            if ncand >= cap:
                if flat:
                    over_flat += 1
                    continue
                # a face or a sharp feature takes the row of a stored flat one
                row = -1
                for q in range(ncand):
                    if c_i[q, 1] != F_FACE and topo[c_i[q, 0], 6 + c_i[q, 1]] != 0:
                        row = q
                        break
                if row < 0:
                    over += 1
                    continue
                over_flat += 1
            d = math.sqrt(d2)
            if f == F_FACE:
                enx = tri[t, 3, 0]
                eny = tri[t, 3, 1]
                enz = tri[t, 3, 2]
            else:
                enx = ex / d
                eny = ey / d
                enz = ez / d
            c_i[row, 0] = t
            c_i[row, 1] = f
            c_i[row, 2] = m
            c_f[row, 0] = ri - d
            # normal and contact point back to the lab frame: R n, c + R q
            c_f[row, 1] = pose[m, 0, 0] * enx + pose[m, 0, 1] * eny + pose[m, 0, 2] * enz
            c_f[row, 2] = pose[m, 1, 0] * enx + pose[m, 1, 1] * eny + pose[m, 1, 2] * enz
            c_f[row, 3] = pose[m, 2, 0] * enx + pose[m, 2, 1] * eny + pose[m, 2, 2] * enz
            c_f[row, 4] = pose[m, 3, 0] + pose[m, 0, 0] * qx + pose[m, 0, 1] * qy + pose[m, 0, 2] * qz
            c_f[row, 5] = pose[m, 3, 1] + pose[m, 1, 0] * qx + pose[m, 1, 1] * qy + pose[m, 1, 2] * qz
            c_f[row, 6] = pose[m, 3, 2] + pose[m, 2, 0] * qx + pose[m, 2, 1] * qy + pose[m, 2, 2] * qz
            if row == ncand:
                ncand += 1
    # deduplicate in place: faces first, then edges, then vertices (see the module's docstring)
    keep = 0
    n_faces = 0
    for pass_ in range(3):
        if pass_ == 1:
            n_faces = keep
        for k in range(ncand):
            f = c_i[k, 1]
            level = 0 if f == F_FACE else (1 if f <= 3 else 2)
            if level != pass_:
                continue
            t = c_i[k, 0]
            ok = True
            if level == 0:
                # two faces of one mesh at a nearly flat joint (a concave kink of a few degrees, where the
                # sphere's centre projects inside both): one contact, the deeper, so that the force stays
                # continuous across the joint and is not doubled
                for j in range(keep):
                    if c_i[j, 2] == c_i[k, 2] and (c_f[j, 1] * c_f[k, 1] + c_f[j, 2] * c_f[k, 2]
                                                   + c_f[j, 3] * c_f[k, 3]) > COPLANAR_COS:
                        ok = False
                        if c_f[k, 0] > c_f[j, 0]:
                            for col in range(3):
                                c_i[j, col] = c_i[k, col]
                            for col in range(7):
                                c_f[j, col] = c_f[k, col]
                        break
                if not ok:
                    continue
            if level > 0 and topo[t, 6 + f] != 0:
                # a flat feature where a face coplanar with its triangle is touched: that face's contact
                for j in range(n_faces):
                    tj = c_i[j, 0]
                    if tri[tj, 3, 0] * tri[t, 3, 0] + tri[tj, 3, 1] * tri[t, 3, 1] + tri[tj, 3, 2] * tri[t, 3, 2] > FLAT_COS:
                        ok = False
                        break
                if not ok:
                    continue
            if level == 1:
                eid = topo[t, f]
                for j in range(keep):
                    tj = c_i[j, 0]
                    fj = c_i[j, 1]
                    if fj == F_FACE and _owns_edge(topo, tj, eid):        # (no edge twice: see above)
                        ok = False
                        break
            elif level == 2:
                vid = topo[t, f]            # columns 4..6 hold the vertex ids
                for j in range(keep):
                    tj = c_i[j, 0]
                    fj = c_i[j, 1]
                    if fj == F_FACE:
                        owned = _owns_vertex(topo, tj, vid)
                    elif fj <= 3:
                        # edge ab (1), bc (2), ca (3): vertex columns 3 + fj and 4 + fj % 3
                        owned = topo[tj, 3 + fj] == vid or topo[tj, 4 + fj % 3] == vid
                    else:
                        owned = False              # (no vertex twice: see above)
                    if owned:
                        ok = False
                        break
            if ok:
                if k != keep:
                    # swap k into place ``keep`` (k > keep: candidate ``keep`` is of a later pass or dropped)
                    for col in range(3):
                        tmp = c_i[keep, col]
                        c_i[keep, col] = c_i[k, col]
                        c_i[k, col] = tmp
                    for col in range(7):
                        tmpf = c_f[keep, col]
                        c_f[keep, col] = c_f[k, col]
                        c_f[k, col] = tmpf
                keep += 1
    if n_faces == 0:
        over += over_flat          # (with a face touched, the flat features beyond the rows are its own)
    return keep, over


@njit(cache=True, error_model="numpy", nogil=True)
def inside_closed(points, tri, first, last):
    """For each point, True when a ray along +x from it crosses triangles ``first:last`` (a closed mesh) an
    odd number of times (Moller & Trumbore 1997, "Fast, minimum storage ray-triangle intersection"): the
    point is inside that solid. The ray is tilted by an irrational slope so that it does not graze edges."""
    out = np.zeros(points.shape[0], np.bool_)
    dx, dy, dz = 1.0, 1.3e-4 * math.sqrt(2.0), 1.1e-4 * math.sqrt(3.0)
    for k in range(points.shape[0]):
        ox, oy, oz = points[k, 0], points[k, 1], points[k, 2]
        hits = 0
        for t in range(first, last):
            e1x = tri[t, 1, 0] - tri[t, 0, 0]
            e1y = tri[t, 1, 1] - tri[t, 0, 1]
            e1z = tri[t, 1, 2] - tri[t, 0, 2]
            e2x = tri[t, 2, 0] - tri[t, 0, 0]
            e2y = tri[t, 2, 1] - tri[t, 0, 1]
            e2z = tri[t, 2, 2] - tri[t, 0, 2]
            px = dy * e2z - dz * e2y
            py = dz * e2x - dx * e2z
            pz = dx * e2y - dy * e2x
            det = e1x * px + e1y * py + e1z * pz
            if abs(det) < 1e-300:
                continue
            inv = 1.0 / det
            tx = ox - tri[t, 0, 0]
            ty = oy - tri[t, 0, 1]
            tz = oz - tri[t, 0, 2]
            u = (tx * px + ty * py + tz * pz) * inv
            if u < 0.0 or u > 1.0:
                continue
            qx = ty * e1z - tz * e1y
            qy = tz * e1x - tx * e1z
            qz = tx * e1y - ty * e1x
            v = (dx * qx + dy * qy + dz * qz) * inv
            if v < 0.0 or u + v > 1.0:
                continue
            if (e2x * qx + e2y * qy + e2z * qz) * inv > 0.0:
                hits += 1
        out[k] = hits % 2 == 1
    return out


@njit(cache=True, error_model="numpy", nogil=True)
def touching(points, r, tri, topo, grid, cell_start, cell_items, pose):
    """For each point, True when a sphere of radius ``r`` there touches a mesh (as the kernel sees it)."""
    out = np.zeros(points.shape[0], np.bool_)
    ci = np.zeros((MESH_CAND, 3), np.int64)
    cf = np.zeros((MESH_CAND, 7))
    for k in range(points.shape[0]):
        n, _over = mesh_candidates(points[k, 0], points[k, 1], points[k, 2], r, tri, topo, grid, cell_start,
                                   cell_items, pose, ci, cf)
        out[k] = n > 0
    return out
