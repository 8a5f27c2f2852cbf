"""Start positions: a loose, jittered, axially staggered lattice in the lower drum (seeded).

Classes are placed largest first, each on a lattice of its own spacing, taking the lowest free lattice
points that overlap neither the liner nor particles already placed. Points in neighbouring lattice
columns are offset by half a layer along the axis, and every point is jittered along z: a lattice whose
z-layers never touch would keep the charge as independent 2D monolayers (benchmarks/peers/README.md: about
15 % less power), so the start must couple neighbouring layers.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from milltwin.millbase.errors import InputError

from .case import MillCase
from .liner import LinerProfile

# A group of similar sizes shares one lattice sized for its largest member, so a member of diameter
# GROUP_RATIO x the largest fills its lattice cell at GROUP_RATIO^3 of the density the largest would:
# 0.85 keeps every member at >= 61 % of it (0.7 left 34 %, and the 375 mm balls of the seed 004 mill
# coarse grained at l = 3 on the 0.551 m lattice of its 525 mm rocks did not fit a 1.35-2.0 m slice).
GROUP_RATIO = 0.85


def _clearance_m(points, profile: LinerProfile):
    """Signed distance [m] of 2D points to the liner polyline, positive inside (free space)."""
    from matplotlib.path import Path

    a, b, _, length = profile.segments()
    e = b - a
    best = np.full(len(points), np.inf)
    for k0 in range(0, len(a), 256):
        sl = slice(k0, k0 + 256)
        ap = points[:, None, :] - a[None, sl, :]
        t = np.clip((ap * e[None, sl, :]).sum(-1) / length[None, sl] ** 2, 0.0, 1.0)
        d = ap - t[..., None] * e[None, sl, :]
        best = np.minimum(best, np.sqrt((d ** 2).sum(-1)).min(axis=1))
    inside = Path(profile.nodes_m).contains_points(points)
    return np.where(inside, best, -best)


def _wall_set(case: MillCase, reach_m: float):
    """The case's mesh walls at angle 0, packed as the kernel packs them (dem.mesh.build_mesh_set)."""
    from . import _mesh_kernels as MK
    from .mesh import build_mesh_set

    meshes = case.wall_meshes()
    ms = build_mesh_set(meshes, {m.material: 0 for m in meshes}, reach_m=reach_m)
    pose = np.zeros((ms.n_meshes, 5, 3))
    MK.update_poses(ms.motion, np.zeros(ms.n_meshes), 0.0, 0.0, pose)
    closed = [k for k, m in enumerate(meshes) if m.closed]
    return ms, pose, closed


def _clear_of_walls(pts, r, case: MillCase, walls):
    """Start points a sphere of radius ``r`` can take: between the end walls of a closed drum, touching no
    mesh, and outside every closed mesh (a screw's flight is a solid)."""
    from . import _mesh_kernels as MK

    ms, pose, closed = walls
    ok = np.ones(len(pts), bool)
    if not case.periodic:
        ok &= (pts[:, 2] > r) & (pts[:, 2] < case.pour_height_m - r)
    if ms.n_meshes:
        p = np.ascontiguousarray(pts[ok])
        bad = MK.touching(p, r, ms.tri, ms.topo, ms.grid, ms.cell_start, ms.cell_items, pose)
        for k in closed:
            bad |= MK.inside_closed(np.ascontiguousarray(p - pose[k, 3]), ms.tri, int(ms.offsets[k]),
                                    int(ms.offsets[k + 1]))
        idx = np.where(ok)[0]
        ok[idx[bad]] = False
    return ok


def random_packing(case: MillCase, rng: np.random.Generator):
    """Positions (N, 3) [m], diameters (N,) [m] and class index (N,) of a seeded loose packing."""
    L = case.pour_height_m
    R = case.radius_m
    diam_list, cls_list = [], []
    for k, c in enumerate(case.charge):
        diam_list.append(c.sample_diameters_m(rng, c.count))
        cls_list.append(np.full(c.count, k, np.int32))
    diam = np.concatenate(diam_list)
    cls = np.concatenate(cls_list)
    walls = _wall_set(case, 0.5 * float(diam.max()) * 1.05) if (not case.periodic or case.meshes) else None
    order = np.argsort(-diam, kind="stable")       # largest first
    pos = np.empty((len(diam), 3))
    placed_xyz = np.empty((0, 3))
    placed_r = np.empty(0)
    i0 = 0
    # place in groups of similar size: each group uses a lattice sized for its largest member
    while i0 < len(order):
        dgroup = diam[order[i0]]
        i1 = i0
        while i1 < len(order) and diam[order[i1]] > GROUP_RATIO * dgroup:
            i1 += 1
        idx = order[i0:i1]
        s = 1.05 * dgroup
        nz = max(1, int(math.floor(L / s)))
        sz = L / nz
        jit = max(0.0, 0.5 * (sz - dgroup) * 0.9)
        xs = np.arange(-R + 0.5 * s, R, s)
        gx, gy = np.meshgrid(xs, xs, indexing="ij")
        gx = gx.ravel()
        gy = gy.ravel()
        rows = (np.round((gx + R) / s).astype(int) + np.round((gy + R) / s).astype(int)) % 2
        ok = _clearance_m(np.column_stack((gx, gy)), case.profile) > 0.5 * dgroup * 1.02
        gx, gy, rows = gx[ok], gy[ok], rows[ok]
        # lowest points first; within a height, random order
        pts = []
        for layer in range(nz):
            z = (layer + 0.5 * rows + 0.5) * sz
            pts.append(np.column_stack((gx, gy, np.mod(z, L))))
        pts = np.concatenate(pts)
        up = 2 if case.mill_type == "vertical" else 1            # gravity along -z or -y: fill from below
        pts = pts[np.lexsort((rng.random(len(pts)), np.round(pts[:, up] / s)))]
        pts[:, 2] = np.mod(pts[:, 2] + rng.uniform(-jit, jit, len(pts)), L)
        if walls is not None:
            pts = pts[_clear_of_walls(pts, 0.5 * dgroup * 1.02, case, walls)]
        if len(placed_r):
            tree = cKDTree(placed_xyz)
            # periodic z: test the point and its images
            free = np.ones(len(pts), bool)
            reach = placed_r.max() + 0.5 * dgroup
            for shift in (-L, 0.0, L):
                q = pts + np.array([0.0, 0.0, shift])
                hits = tree.query_ball_point(q, reach * 1.02)
                for p, h in enumerate(hits):
                    if free[p] and h:
                        dd = np.linalg.norm(placed_xyz[h] - q[p], axis=1)
                        if np.any(dd < (placed_r[h] + 0.5 * dgroup) * 1.02):
                            free[p] = False
            pts = pts[free]
        if len(pts) < len(idx):
            raise InputError("charge", f"{len(diam)} particles",
                             "do not fit in the drum at the start (lower the filling or the particle count)")
        pos[idx] = pts[: len(idx)]
        placed_xyz = np.concatenate((placed_xyz, pts[: len(idx)]))
        placed_r = np.concatenate((placed_r, 0.5 * diam[idx]))
        i0 = i1
    return pos, diam, cls
