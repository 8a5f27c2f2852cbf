"""Re-meshing a worn closed mesh through a level set, for wear that the node-moving scheme cannot follow.

:func:`dem.mesh.worn_mesh` moves each vertex along its normal by the worn depth. Where the depth exceeds
the part's thickness (the leading end of a Vertimill's screw flight, a plate worn through at an edge) the
surface folds over and that scheme stops. Here the worn solid is rebuilt instead:

1. On a grid of spacing h around the mesh, each node x gets its signed distance to the surface (the sign
   from the angle-weighted pseudonormal of the closest feature, face, edge or vertex: Baerentzen & Aanaes
   2005, "Signed distance computation using the angle weighted pseudonormal", IEEE TVCG 11, 243-253), in
   a band of a few cells around the surface; nodes beyond the band take the sign of their connected
   region.
2. The worn solid is the old one less every point within the local worn depth d(y) of a surface point y
   (seed 000 eqs. 9-13: the surface recedes along its normal by the worn volume over its area): an inside
   node survives when m(x) = min over y of (|x - y| - d(y)) > 0. The minimum is taken over the closest
   point of every triangle within its own depth (plus a few cells) of the node, with d interpolated
   linearly from the vertex depths there, so that wear from both sides of a thin part meets in the
   middle and a part worn through is gone. (A band per triangle: one as wide as the deepest wear for
   every triangle cost a 22 k-triangle screw flight about 3e9 closest-point evaluations per step.)
3. The zero level set of -m (inside) is triangulated by marching cubes (Lewiner et al. 2003, through
   scikit-image), decimated by quadric error (Garland & Heckbert 1997, through fast-simplification) and
   re-meshed isotropically (Botsch & Kobbelt 2004, through gpytoolbox) to the original mesh's resolution.
4. The enclosed volume is set to the old volume less the worn volume: first by scaling the depths
   (secant steps on the level set), then, for what the decimation moves, by a uniform offset along the
   vertex normals, to round-off.
5. Optionally (``min_thickness_m``), a worn part thinner than that is trimmed off: a knife edge left where
   the wear from both faces nearly meets. The DEM resolves a wall only where it is thicker than twice the
   deepest overlap it allows: a ball that overlaps a plate by more than half its thickness is nearer the
   far face and is pushed through it (the 1:10 Vertimill's campaign stopped so, 0.97 of a radius deep in
   the flight's knife-edged leading end). The trim follows a morphological opening of the worn solid by a
   ball of radius rho = min_thickness_m / 2 (Serra 1982, "Image analysis and mathematical morphology"),
   where the wear reached: what lies farther than sqrt(2) rho from every centre of such a ball inside the
   solid is gone, as a plate worn that thin breaks off in service (the sqrt(2) keeps the right-angled
   corners of a thick wall, which the opening itself would round); so does a piece that the wear cuts off
   from its part. Their volume is reported apart
   from the worn volume (``info["trimmed_volume_m3"]``), and the enclosed volume falls by both.

The result is a new triangulation: triangle ids do not carry over (the DEM restarts the mesh contacts
on a new mesh, :meth:`dem.simulation.Simulation.set_meshes`), and parts of a mesh are followed by
height, not by triangle.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from milltwin.millbase.errors import InputError, SimulationError

from ._mesh_kernels import F_FACE, closest_on_triangle
from .mesh import (WallMesh, check_mesh, edge_ids, edge_normal_sums, edges, signed_volume_m3, triangle_areas_m2,
                   vertex_normals)

GRID_POINTS_MAX = 40_000_000   # grid nodes at most (about 1 GB of work arrays)
REMESH_ITERATIONS = 10         # of the isotropic re-meshing (its authors' default)
FEATURE_DEG = 30.0             # dihedral angle [deg] above which an edge of the level-set surface is a crease
EDGE_RETRY_FACTORS = (1.0, 0.97, 1.03, 0.94)   # of the edge length, tried in turn while a re-meshing is invalid
SIGN_BAND_CELLS = 3.0          # grid cells around the surface within which distance and sign are computed
NEAREST_TRIANGLES = 8          # triangles that a vertex's worn depth averages over at least
DEPTH_SCALE_MAX = 4.0          # the largest scale of the vertex depths that the volume's secant steps try


@njit(cache=True, inline="always", error_model="numpy", nogil=True)
def _barycentric(qx, qy, qz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Weights (wa, wb, wc) of a point q of triangle abc."""
    v0x, v0y, v0z = bx - ax, by - ay, bz - az
    v1x, v1y, v1z = cx - ax, cy - ay, cz - az
    v2x, v2y, v2z = qx - ax, qy - ay, qz - az
    d00 = v0x * v0x + v0y * v0y + v0z * v0z
    d01 = v0x * v1x + v0y * v1y + v0z * v1z
    d11 = v1x * v1x + v1y * v1y + v1z * v1z
    d20 = v2x * v0x + v2y * v0y + v2z * v0z
    d21 = v2x * v1x + v2y * v1y + v2z * v1z
    inv = 1.0 / (d00 * d11 - d01 * d01)
    wb = (d11 * d20 - d01 * d21) * inv
    wc = (d00 * d21 - d01 * d20) * inv
    return 1.0 - wb - wc, wb, wc


@njit(cache=True, error_model="numpy", nogil=True)
def _band_fields(verts, tris, face_n, edge_pn, vert_pn, depth_v, scale, origin, h, shape, band, reach,
                 d2_best, sgn, dc_best, m_best, dm_best):
    """Per grid node, from the triangles near it:

    - within ``band`` of the surface: the squared distance to it (``d2_best``) and the sign of the closest
      feature's pseudonormal side (``sgn``: -1 inside, +1 outside); every triangle within ``band`` of a
      node is visited, so the closest one is among them, and the (unscaled) depth at the closest point
      (``dc_best``);
    - m = min over triangles of (distance to the triangle's closest point - ``scale`` x the depth there)
      (``m_best``) and that depth (``dm_best``), exact wherever m < ``reach``: a triangle whose deepest
      scaled wear is D_t is visited within D_t + ``reach`` of it (its own band, not the deepest wear's of
      the mesh: a lightly worn face costs little), which is everywhere its term can be below ``reach``.
      Elsewhere m_best is at least ``reach`` (or +inf).

    The nodes visited lie in each triangle's bounding sphere grown by its band. Arrays are flat over the
    grid (C order), filled with band^2, 0, 0, +inf and 0 before."""
    ny, nz = shape[1], shape[2]
    for t in range(tris.shape[0]):
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        da = scale * depth_v[a]
        db = scale * depth_v[b]
        dc = scale * depth_v[c]
        bt = max(max(da, db, dc) + reach, band)            # this triangle's band
        cx = (verts[a, 0] + verts[b, 0] + verts[c, 0]) / 3.0
        cy = (verts[a, 1] + verts[b, 1] + verts[c, 1]) / 3.0
        cz = (verts[a, 2] + verts[b, 2] + verts[c, 2]) / 3.0
        rad = 0.0
        for v in (a, b, c):
            rad = max(rad, math.sqrt((verts[v, 0] - cx) ** 2 + (verts[v, 1] - cy) ** 2 + (verts[v, 2] - cz) ** 2))
        reach_t = rad + bt
        i0 = max(0, int(math.floor((cx - reach_t - origin[0]) / h)))
        i1 = min(shape[0] - 1, int(math.ceil((cx + reach_t - origin[0]) / h)))
        j0 = max(0, int(math.floor((cy - reach_t - origin[1]) / h)))
        j1 = min(shape[1] - 1, int(math.ceil((cy + reach_t - origin[1]) / h)))
        for i in range(i0, i1 + 1):
            px = origin[0] + i * h
            for j in range(j0, j1 + 1):
                py = origin[1] + j * h
                rz2 = reach_t * reach_t - (px - cx) ** 2 - (py - cy) ** 2
                if rz2 < 0.0:
                    continue
                rz = math.sqrt(rz2)
                k0 = max(0, int(math.floor((cz - rz - origin[2]) / h)))
                k1 = min(shape[2] - 1, int(math.ceil((cz + rz - origin[2]) / h)))
                base = (i * ny + j) * nz
                for k in range(k0, k1 + 1):
                    pz = origin[2] + k * h
                    qx, qy, qz, feat = closest_on_triangle(px, py, pz, verts[a, 0], verts[a, 1], verts[a, 2],
                                                           verts[b, 0], verts[b, 1], verts[b, 2],
                                                           verts[c, 0], verts[c, 1], verts[c, 2])
                    rx = px - qx
                    ry = py - qy
                    rz_ = pz - qz
                    d2 = rx * rx + ry * ry + rz_ * rz_
                    if d2 >= bt * bt:
                        continue
                    q = base + k
                    wa, wb, wc = _barycentric(qx, qy, qz, verts[a, 0], verts[a, 1], verts[a, 2],
                                              verts[b, 0], verts[b, 1], verts[b, 2], verts[c, 0], verts[c, 1], verts[c, 2])
                    dq = wa * da + wb * db + wc * dc
                    mm = math.sqrt(d2) - dq
                    if mm < m_best[q]:
                        m_best[q] = mm
                        dm_best[q] = dq
                    if d2 < band * band and d2 < d2_best[q]:
                        d2_best[q] = d2
                        # (feature codes of closest_on_triangle: 0 face, 1..3 edges ab, bc, ca, 4..6 vertices)
                        if feat == F_FACE:
                            nxx, nyy, nzz = face_n[t, 0], face_n[t, 1], face_n[t, 2]
                        elif feat <= 3:
                            nxx, nyy, nzz = edge_pn[t, feat - 1, 0], edge_pn[t, feat - 1, 1], edge_pn[t, feat - 1, 2]
                        else:
                            vv = tris[t, feat - 4]
                            nxx, nyy, nzz = vert_pn[vv, 0], vert_pn[vv, 1], vert_pn[vv, 2]
                        sgn[q] = 1 if rx * nxx + ry * nyy + rz_ * nzz > 0.0 else -1
                        dc_best[q] = wa * depth_v[a] + wb * depth_v[b] + wc * depth_v[c]


def pseudonormals(vertices: np.ndarray, triangles: np.ndarray):
    """Unit face normals (T, 3), edge pseudonormals (T, 3, 3: the sum of the two faces' normals, edge k
    from corner k to corner k + 1) and angle-weighted vertex pseudonormals (V, 3) of a closed mesh."""
    c = vertices[triangles]
    fn = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    inv = edge_ids(triangles)                              # edge k of triangle t at row k T + t
    edge_pn = np.ascontiguousarray(edge_normal_sums(fn, inv)[inv].reshape(3, -1, 3).transpose(1, 0, 2))
    vert_pn = np.zeros_like(vertices)
    for k in range(3):
        u = c[:, (k + 1) % 3] - c[:, k]
        w = c[:, (k + 2) % 3] - c[:, k]
        cosang = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        np.add.at(vert_pn, triangles[:, k], ang[:, None] * fn)
    return fn, edge_pn, vert_pn


def vertex_depths_m(mesh: WallMesh, worn_volume_m3: np.ndarray, radius_m: float = 0.0) -> np.ndarray:
    """Worn depth [m] at each vertex: the worn volume over the area of its own triangles and, with
    ``radius_m``, of the triangles of the same face about it (normal within FEATURE_DEG of the vertex's)
    whose centroid lies within ``radius_m`` of it or is among its NEAREST_TRIANGLES nearest. So a
    triangle's linear depth field removes about its W_t, and creases between faces stay sharp (a vertex
    on a crease, its normal between the faces', keeps its own triangles).

    Why spread: the DEM books the wear of a contact to the triangle it touches, whatever its area, and
    seed 000's depth W_t / A_t (eqs. 9-13) is noise on triangles that few contacts meet in one measured
    window. On the 1:10 Vertimill's re-meshed flight (21 k triangles of about 17 mm^2, 15 mm balls, one
    revolution), W_t / A_t differed from its 7.5 mm neighbourhood's mean by 140 % (area-weighted rms) and
    half the area had no wear at all: worn so, step by step, the flight grew a random relief of about a
    millimetre on its 6 mm triangles (and a 1e-10 m^2 sliver got 26 m of depth, its vertex 1.5 m). Real
    wear sums millions of revolutions, whose pattern varies over the media's paths, a ball's size or
    more (:func:`dem.mesh_campaign.campaign_smoothing_m`)."""
    from scipy.sparse import coo_matrix

    a = mesh.areas_m2()
    nv, nt = len(mesh.vertices_m), mesh.n_triangles
    tri = np.asarray(mesh.triangles, np.int64)
    rows, cols = [tri.T.ravel()], [np.tile(np.arange(nt), 3)]
    if radius_m > 0:
        from scipy.spatial import cKDTree

        tree = cKDTree(mesh.corners().mean(axis=1))
        near = tree.query_ball_point(mesh.vertices_m, r=radius_m)
        vi = np.repeat(np.arange(nv), [len(x) for x in near])
        ti = np.fromiter((t for x in near for t in x), np.int64, count=len(vi))
        k = min(NEAREST_TRIANGLES, nt)
        vi = np.concatenate([vi, np.repeat(np.arange(nv), k)])
        ti = np.concatenate([ti, tree.query(mesh.vertices_m, k=k)[1].reshape(nv, k).ravel()])
        c = mesh.vertices_m[tri]
        fn = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        fn /= np.linalg.norm(fn, axis=1)[:, None]
        same_face = (np.einsum("ij,ij->i", vertex_normals(mesh.vertices_m, mesh.triangles)[vi], fn[ti])
                     > math.cos(math.radians(FEATURE_DEG)))
        rows.append(vi[same_face])
        cols.append(ti[same_face])
    r, cc = np.concatenate(rows), np.concatenate(cols)
    adj = coo_matrix((np.ones(len(r)), (r, cc)), shape=(nv, nt)).tocsr()
    adj.data[:] = 1.0                                    # (a pair found twice counts once)
    a_sum = adj @ a
    w_sum = adj @ np.asarray(worn_volume_m3, np.float64)
    return np.where(a_sum > 0, w_sum / np.where(a_sum > 0, a_sum, 1.0), 0.0)


def _offset_to_volume(v: np.ndarray, t: np.ndarray, target_m3: float) -> np.ndarray:
    """Vertices moved by one uniform distance along their normals so that the enclosed volume is
    ``target_m3`` (secant steps; the volume is smooth in the distance); returns them and the distance [m]."""
    n = vertex_normals(v, t)
    vol = lambda s: signed_volume_m3(v - s * n, t) - target_m3          # noqa: E731
    area = float(triangle_areas_m2(v, t).sum())
    s0, f0 = 0.0, vol(0.0)
    s1 = f0 / area
    f1 = vol(s1)
    for _ in range(20):
        if abs(f1) <= 1e-13 * abs(target_m3) or f1 == f0:
            break
        s0, s1 = s1, s1 - f1 * (s1 - s0) / (f1 - f0)
        f0, f1 = f1, vol(s1)
    return v - s1 * n, s1


def _short_edge_m(mesh: WallMesh) -> float:
    """The mesh's resolution: the 5th percentile of its edge lengths [m] (not the shortest: a re-meshed
    surface has a few slivers, and a spacing from one of them asked for 10^19 grid nodes)."""
    v, t = mesh.vertices_m, mesh.triangles
    e = edges(t)
    return float(np.quantile(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1), 0.05))


def remesh_edge_m(mesh: WallMesh) -> float:
    """The default edge length of a re-meshed ``mesh``: its resolution (``_short_edge_m``). Twice that left
    the 12 mm rim of the 1:10 Vertimill's flight unresolved (triangles spanning it): re-meshed with no wear,
    20 % of its surface was tilted more than 10 degrees from the original and the DEM's power rose by 10 %
    (benchmarks/remesh.md, BENCHMARKS.md)."""
    return _short_edge_m(mesh)


def _trim_thin(phi, inside0, worn_depth, h, origin, rho, surface, verts, faces):
    """The trim of the solid {phi < 0} by a ball of radius ``rho`` [m] where the wear reached, and the
    pieces that wear and the opening cut off from their part (step 5 of the module docstring): returns the
    surface of the trimmed level set, the trimmed volume [m^3] (between the two surfaces) and the heights
    [m] of the grid nodes it took. ``inside0``: the nodes inside the unworn solid (each of its connected
    bodies keeps its largest worn piece). ``verts``, ``faces``: the untrimmed surface, returned unchanged
    when nothing is trimmed."""
    from scipy import ndimage

    inside = phi < 0.0
    core = phi <= -rho                                   # centres of the balls of radius rho inside the solid
    if not core.any():
        raise SimulationError(f"nothing of the part is thicker than {2.0 * rho:g} m after this wear")
    # cut where farther than sqrt(2) rho from every such centre: the opening itself (farther than rho) would
    # also round every convex corner of the part to rho, and a right-angled corner of a wall thicker than
    # 2 rho lies within sqrt(2) rho of a centre (on the grid, within half a cell more); a thin part ends at
    # a blunt cap about 0.85 x 2 rho thick
    phi_cut = ndimage.distance_transform_edt(~core, sampling=h) - math.sqrt(2.0) * rho - 0.5 * h
    # only where the wear reached: a worn depth at the surface point that bounds the node's level set
    # (the wear campaign trims the part it wore, not the thin shape it may have been given)
    worn = worn_depth.reshape(phi.shape) > 0.0
    cut = inside & (phi_cut > 0.0) & ndimage.binary_dilation(worn, iterations=2)
    # (the cut region and two cells around it take the larger of the two level sets: the surface passes
    # from the worn one to the cut's without a step)
    near = ndimage.binary_dilation(cut, iterations=2) if cut.any() else cut
    phi_t = np.where(near, np.maximum(phi, phi_cut), phi)
    # pieces cut off: of the worn solid's connected pieces within one body of the unworn solid, only the
    # largest stays (a liner plate worn through across falls apart; the DEM would hold the loose piece in
    # place, turning with the part)
    full = np.ones((3, 3, 3), bool)                      # (nodes touching at a corner are one piece)
    lab, n = ndimage.label(phi_t < 0.0, structure=full)
    if n > 1:
        lab0, _ = ndimage.label(inside0, structure=full)
        idx = np.arange(1, n + 1)
        size = ndimage.sum_labels(np.ones_like(lab), lab, idx)
        body = ndimage.maximum(lab0, lab, idx).astype(np.int64)      # the unworn body of each piece
        keep = np.zeros(n + 1, bool)
        for b in np.unique(body):
            k = idx[body == b]
            keep[k[np.argmax(size[body == b])]] = True
        loose = ~keep[lab] & (lab > 0)
        phi_t = np.where(loose, 0.5 * h, phi_t)
        cut = cut | loose
    if not cut.any():
        return verts, faces, 0.0, np.empty(0)
    vt, ft = surface(phi_t)
    trimmed = float(signed_volume_m3(verts, faces) - signed_volume_m3(vt, ft))
    gone = inside & ~(phi_t < 0.0)
    z = origin[2] + h * np.nonzero(gone)[2]
    return vt, ft, max(trimmed, 0.0), z.astype(np.float64)


def level_set_worn_mesh(mesh: WallMesh, worn_volume_m3, spacing_m: float | None = None,
                        edge_m: float | None = None, info: dict | None = None,
                        min_thickness_m: float | None = None, smoothing_m: float | None = None) -> WallMesh:
    """The closed ``mesh`` after each triangle lost ``worn_volume_m3[t]`` [m^3], re-meshed through a level
    set (module docstring). ``spacing_m``: the grid's spacing h (default: a sixth of ``edge_m``, coarser
    only where the grid would exceed GRID_POINTS_MAX nodes; the edge of the new triangles, not of the
    given mesh's: a wear campaign re-meshes its own re-meshed surface at every step); ``edge_m``: the edge
    length of the new triangles (default: that percentile, :func:`remesh_edge_m`; on the 1:10 Vertimill's
    flight re-meshed with no wear, its 6.3 mm gave 24 k triangles from 1.9 k, 99 % of the vertices within
    0.21 mm of the original surface and 0.9 % of the area tilted more than 10 degrees from it). ``info``: filled with the grid, the depth scale, the triangle counts,
    the vertices' deviation from the level-set surface (median, 99 %, largest) and the final volume
    offset [m]. ``min_thickness_m``: trim off worn parts thinner than this (module docstring, step 5;
    ``info`` then has ``trimmed_volume_m3`` and ``trimmed_z_m``, the heights of the trimmed grid cells,
    each ``spacing_m`` cubed). ``smoothing_m``: the radius over which the vertex depths average the
    triangles' wear (:func:`vertex_depths_m`; default ``edge_m``). The enclosed volume falls by exactly the worn volume plus the trimmed one
    (to round-off); the shape is accurate to about h. Raises SimulationError when nothing of the solid is
    left."""
    from scipy import ndimage
    from skimage.measure import marching_cubes
    import fast_simplification
    import gpytoolbox

    from . import _mesh_kernels as MK

    w = np.asarray(worn_volume_m3, np.float64)
    if w.shape != (mesh.n_triangles,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"mesh {mesh.name} worn volume", w.shape,
                         f"one finite, non-negative volume [m^3] per triangle ({mesh.n_triangles})")
    v0 = np.ascontiguousarray(mesh.vertices_m, np.float64)
    t0 = np.ascontiguousarray(mesh.triangles, np.int64)
    vol0 = signed_volume_m3(v0, t0)
    if not mesh.closed or vol0 <= 0:
        raise InputError(f"mesh {mesh.name}", "open or inward-facing", "a closed mesh with outward normals")
    target_vol = vol0 - float(w.sum())
    if target_vol <= 0:
        raise SimulationError(f"mesh {mesh.name}: the worn volume {w.sum():.4g} m^3 is the whole part "
                              f"({vol0:.4g} m^3)")
    lo, hi = v0.min(axis=0), v0.max(axis=0)
    edge_m = float(edge_m) if edge_m is not None else remesh_edge_m(mesh)
    smoothing = edge_m if smoothing_m is None else float(smoothing_m)
    if not (math.isfinite(smoothing) and smoothing >= 0):
        raise InputError("remesh smoothing_m", smoothing_m, "must be >= 0 [m] (0: each vertex its own triangles)")
    depth = vertex_depths_m(mesh, w, radius_m=smoothing)
    h = float(spacing_m) if spacing_m is not None else edge_m / 6.0
    if not (math.isfinite(h) and h > 0):
        raise InputError("remesh spacing_m", spacing_m, "must be > 0 [m]")
    if min_thickness_m is not None and not (math.isfinite(min_thickness_m) and min_thickness_m > 0):
        raise InputError("remesh min_thickness_m", min_thickness_m, "must be > 0 [m] (or None: no trim)")
    rho = 0.5 * float(min_thickness_m or 0.0)
    # the distance and its sign are taken within SIGN_BAND_CELLS of the surface (beyond, the sign of the
    # connected region); the worn level set m exactly where it is below ``reach``: there the marching cubes
    # find its zero, and the trim tells the core (m >= rho) from the rest
    while True:
        band = SIGN_BAND_CELLS * h
        pad = band + 2.0 * h
        nodes = float(np.prod(np.ceil((hi - lo + 2.0 * pad) / h) + 1.0))     # (in floats: no overflow)
        if nodes <= GRID_POINTS_MAX or spacing_m is not None:
            break
        h *= 1.25
    if nodes > GRID_POINTS_MAX:
        raise InputError("remesh spacing_m", spacing_m, f"gives {nodes:.3g} grid nodes; at most "
                         f"{GRID_POINTS_MAX}: give a coarser spacing")
    reach = rho + 3.0 * h
    shape = np.ceil((hi - lo + 2.0 * pad) / h).astype(np.int64) + 1
    origin = lo - pad
    fn, edge_pn, vert_pn = pseudonormals(v0, t0)
    npts = int(np.prod(shape))

    # the distance, its sign and the depth at the closest point do not depend on the depth scale: filled by
    # the first pass, the later passes leave them as they are (they meet the same minima again)
    d2 = np.full(npts, band * band)
    sgn = np.zeros(npts, np.int8)
    dc = np.zeros(npts)

    def worn(scale):
        """m (clamped at ``reach``) and the depth where it is taken, at depth scale ``scale``."""
        m = np.full(npts, np.inf)
        dm = np.zeros(npts)
        _band_fields(v0, t0, fn, edge_pn, vert_pn, depth, scale, origin, h, shape, band, reach, d2, sgn, dc, m,
                     dm)
        return np.minimum(m, reach), dm

    m, dm = worn(1.0)
    inband = sgn != 0
    # nodes beyond the band: the sign of their connected region (outside where it reaches the grid's
    # boundary; else one node's ray parity against the closed mesh)
    far = ~inband.reshape(tuple(shape))
    lab, nlab = ndimage.label(far)
    outside_far = np.zeros(nlab + 1, bool)
    border = np.unique(np.concatenate([lab[0].ravel(), lab[-1].ravel(), lab[:, 0].ravel(), lab[:, -1].ravel(),
                                       lab[:, :, 0].ravel(), lab[:, :, -1].ravel()]))
    outside_far[border] = True
    tri = np.ascontiguousarray(np.concatenate([v0[t0], fn[:, None, :]], axis=1))
    for r in range(1, nlab + 1):
        if outside_far[r]:
            continue
        q = np.argmax(lab.ravel() == r)
        idx = np.array(np.unravel_index(q, tuple(shape)))
        outside_far[r] = not MK.inside_closed((origin + h * idx)[None, :], tri, 0, len(tri))[0]
    inside0 = np.where(inband, sgn < 0, ~outside_far[lab.ravel()])        # inside the unworn solid

    # the level set: inside the unworn solid -m (negative where the node survives; -reach deep inside);
    # outside it, within the band, the distance plus the depth at the closest point (for a face worn d,
    # both are the signed distance to the worn face: the marching cubes place it between a node inside
    # and one outside even where d is less than a cell); beyond the band, 2 x band
    outside = np.where(inband, np.sqrt(d2), 2.0 * band)

    def level_set(m, scale):
        return np.where(inside0, -m, outside + scale * dc).reshape(tuple(shape))

    def surface(phi):
        if phi.min() >= 0.0:
            raise SimulationError(f"mesh {mesh.name}: nothing of the part is left after this wear")
        verts, faces, _, _ = marching_cubes(phi, level=0.0, spacing=(h, h, h), allow_degenerate=False)
        verts = verts + origin
        faces = faces.astype(np.int64)
        if signed_volume_m3(verts, faces) < 0:
            faces = faces[:, ::-1]
        return verts, faces

    # secant steps on the depth scale: the level set's own volume to a fraction of a grid cell per triangle
    s0, s1 = 0.0, 1.0
    f0 = vol0 - target_vol
    phi = level_set(m, s1)
    verts, faces = surface(phi)
    f1 = signed_volume_m3(verts, faces) - target_vol
    for _ in range(4):
        if abs(f1) <= 1e-3 * max(float(w.sum()), 1e-300) or f1 == f0:
            break
        s0, f0, s1 = s1, f1, min(max(s1 - f1 * (s1 - s0) / (f1 - f0), 0.0), DEPTH_SCALE_MAX)
        m, dm = worn(s1)
        phi = level_set(m, s1)
        verts, faces = surface(phi)
        f1 = signed_volume_m3(verts, faces) - target_vol
    trimmed_m3 = 0.0
    trimmed_z = np.empty(0)
    if min_thickness_m is not None:
        verts, faces, trimmed_m3, trimmed_z = _trim_thin(phi, inside0.reshape(phi.shape), dm, h, origin,
                                                          rho, surface, verts, faces)
        target_vol -= trimmed_m3
        if target_vol <= 0:
            raise SimulationError(f"mesh {mesh.name}: nothing of the part is thicker than {min_thickness_m:g} m "
                                  "after this wear")
    # back to the original's resolution: quadric decimation of the marching-cubes surface, then isotropic
    # re-meshing (Botsch & Kobbelt 2004, through gpytoolbox) to edges of ``edge_m``, projected on it, its
    # creases (dihedral angle above FEATURE_DEG) kept as feature lines
    mc_verts, mc_faces = verts, faces
    area1 = float(triangle_areas_m2(verts, faces).sum())

    def remesh(v, f, edge):
        return gpytoolbox.remesh_botsch(np.asarray(v, np.float64), np.asarray(f, np.int32), REMESH_ITERATIONS,
                                        edge, True, detect_feature_edges=True,
                                        feature_dihedral_threshold=FEATURE_DEG)

    def attempt(edge):
        n_edge = int(area1 / (0.25 * math.sqrt(3.0) * edge ** 2))          # equilateral triangles of edge
        n_keep = max(4 * n_edge, 2000)
        result = None
        if len(mc_faces) > n_keep:
            dv, df = fast_simplification.simplify(mc_verts.astype(np.float64), mc_faces.astype(np.int32),
                                                  target_reduction=1.0 - n_keep / len(mc_faces))
            try:
                result = remesh(dv, df, edge)
            except ValueError:
                # the decimation left the surface non-manifold, which the re-meshing refuses: it starts from
                # the marching-cubes surface itself then (slower)
                result = None
        v, f = result if result is not None else remesh(mc_verts, mc_faces, edge)
        v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
        v, offset = _offset_to_volume(v, f, target_vol)
        check_mesh(v, f, f"mesh {mesh.name} (re-meshed)", closed=True)
        return v, f, offset

    # the isotropic re-meshing can leave a degenerate sliver (three corners in a line); it is retried at an
    # edge a few per cent off, which moves every vertex
    for factor in EDGE_RETRY_FACTORS:
        try:
            verts, faces, offset = attempt(edge_m * factor)
            break
        except InputError as exc:
            last = exc
    else:
        raise SimulationError(f"mesh {mesh.name}: re-meshing the worn part gave an invalid mesh ({last}) at edges "
                              f"{edge_m:.3g} m x {EDGE_RETRY_FACTORS}; give a finer spacing_m") from None
    if info is not None:
        from scipy.spatial import cKDTree

        info.update(spacing_m=h, grid_nodes=npts, depth_scale=s1, level_set_triangles=int(len(mc_faces)),
                    trimmed_volume_m3=trimmed_m3, trimmed_z_m=trimmed_z,
                    triangles=int(len(faces)), edge_m=edge_m * factor, volume_offset_m=offset,
                    # how far the re-meshed vertices lie from the level-set surface (its nearest vertex,
                    # within about h / 2 of the surface itself)
                    deviation_m=np.quantile(cKDTree(mc_verts).query(verts)[0], [0.5, 0.99, 1.0]).tolist())
    return WallMesh(mesh.name, np.ascontiguousarray(verts), faces.astype(np.int32), mesh.material, mesh.motion,
                    mesh.axis, mesh.centre_m, mesh.rpm, mesh.source)
