"""Triangle-mesh walls: liners, lifters and end walls from CAD (STL, OBJ) or built in, moving rigidly.

A :class:`WallMesh` is a set of triangles in its body frame [m] with one material and one rigid motion:

- ``fixed``: it does not move;
- ``drum``: it turns with the drum about the mill axis (z through the origin), at the case's speed and
  through its spin-up ramp (end walls and bolted-on liners);
- ``rotating``: it turns about its own ``axis`` through ``centre`` at ``rpm`` (an agitator or screw).

Contact is one-sided: a triangle pushes only on particles in front of it, on the side its normal points to
(outward normals of the STL or OBJ as given, with the triangle's vertices counter-clockwise seen from that
side). Faces, edges and vertices are distinct contact features; a particle that touches several triangles
of one flat or convex patch gets one contact (see :mod:`dem._mesh_kernels`), as LIGGGHTS' mesh walls do
(``fix wall/gran`` with ``mesh/surface``: a contact with an edge or a corner is dropped when the particle
also touches a face that owns it).

Meshes are read with trimesh (STL binary and ASCII, OBJ) and checked on input (:func:`check_mesh`:
degenerate triangles, a consistent winding, a closed surface where one is declared), each problem stopping
the run with one line naming the file (:class:`millbase.errors.InputError`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError, SimulationError

MOTIONS = ("fixed", "drum", "rotating")
UNITS_M = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}
# a triangle whose area is below this fraction of the squared length of its longest edge is degenerate
# (a sliver: its normal is not defined to better than ~1e-6 rad)
DEGENERATE_AREA_RATIO = 1e-12
# the triangle grid of a mesh: cells of at least MESH_CELL_REACHES particle reaches (and at most
# MESH_GRID_DIVISIONS along the mesh's longest side). One reach lists fewer triangles per cell than two: the
# lab drum as a mesh took 1.07-1.27 x the polyline's time in three alternating runs, against 1.26-1.29 x
# with two (2026-12-20, 2-core VM); the listing is exact either way (a triangle is in every cell its box,
# grown by the reach, touches)
MESH_GRID_DIVISIONS = 128.0
MESH_CELL_REACHES = 1.0


@dataclass(frozen=True)
class WallMesh:
    """Triangles of one rigid wall in its body frame.

    Attributes
    ----------
    name : str
    vertices_m : (V, 3) float64    Vertex coordinates in the body frame [m].
    triangles : (T, 3) int32       Vertex indices, counter-clockwise seen from the contact side.
    material : str                 A material of the case.
    motion : str                   One of MOTIONS.
    axis : (3,) float              Unit rotation axis (``rotating``; ``drum`` uses +z).
    centre_m : (3,) float          A point on the axis [m].
    rpm : float                    Speed of a ``rotating`` mesh [rev/min], counter-clockwise about ``axis``.
    """

    name: str
    vertices_m: np.ndarray
    triangles: np.ndarray
    material: str
    motion: str = "fixed"
    axis: tuple = (0.0, 0.0, 1.0)
    centre_m: tuple = (0.0, 0.0, 0.0)
    rpm: float = 0.0
    source: str = ""

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def speed_rad_s(self) -> float:
        return self.rpm * 2.0 * math.pi / 60.0

    @property
    def rotation_centre_m(self) -> np.ndarray:
        """The point its motion turns about: the mill axis's origin for ``drum``, else ``centre_m``. Its body
        frame is the mesh as given less this point."""
        return np.zeros(3) if self.motion == "drum" else np.asarray(self.centre_m, np.float64)

    @property
    def rotation_axis(self) -> tuple:
        return (0.0, 0.0, 1.0) if self.motion == "drum" else self.axis

    @property
    def closed(self) -> bool:
        return is_watertight(self.triangles)

    def enclosed_volume_m3(self) -> float:
        """Volume a closed mesh encloses [m^3] (divergence theorem; positive for outward normals)."""
        return signed_volume_m3(self.vertices_m, self.triangles)

    def corners(self) -> np.ndarray:
        """(T, 3, 3): the vertices of every triangle [m]."""
        return self.vertices_m[self.triangles]

    def normals(self) -> np.ndarray:
        """(T, 3) unit normals (right hand of the vertex order)."""
        c = self.corners()
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        return n / np.linalg.norm(n, axis=1)[:, None]

    def areas_m2(self) -> np.ndarray:
        return triangle_areas_m2(self.vertices_m, self.triangles)

    def with_vertices(self, vertices_m: np.ndarray) -> "WallMesh":
        """The same mesh with moved vertices (a worn liner)."""
        return WallMesh(self.name, np.ascontiguousarray(vertices_m, np.float64), self.triangles, self.material,
                        self.motion, self.axis, self.centre_m, self.rpm, self.source)

    def hash_dict(self) -> dict:
        import hashlib

        return {"name": self.name, "material": self.material, "motion": self.motion,
                "axis": list(self.axis), "centre": list(self.centre_m), "rpm": self.rpm,
                "geometry": hashlib.sha256(np.round(self.vertices_m, 12).tobytes()
                                           + self.triangles.astype(np.int32).tobytes()).hexdigest()}


def triangle_areas_m2(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T,) the triangles' areas [m^2]."""
    c = vertices[triangles]
    return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)


def edges(triangles: np.ndarray) -> np.ndarray:
    """(3 T, 2) the triangles' directed edges ab, bc, ca: all of triangle edges ab first, then bc, then ca."""
    return np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])


def is_watertight(triangles: np.ndarray) -> bool:
    """True when every edge is shared by exactly two triangles (a closed surface)."""
    _, counts = np.unique(np.sort(edges(triangles), axis=1), axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def signed_volume_m3(vertices: np.ndarray, triangles: np.ndarray) -> float:
    c = vertices[triangles]
    return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)


def check_mesh(vertices: np.ndarray, triangles: np.ndarray, where: str, closed: bool) -> None:
    """Raise InputError naming ``where`` and the problem: no triangles, non-finite coordinates, degenerate
    triangles, an inconsistent winding (neighbours that disagree on the contact side), or, for a mesh
    declared ``closed``, a surface with open edges."""
    if triangles.ndim != 2 or triangles.shape[0] == 0 or triangles.shape[1] != 3:
        raise InputError(where, f"{triangles.shape[0] if triangles.ndim == 2 else 0} triangles",
                         "a mesh needs at least one triangle")
    if not np.all(np.isfinite(vertices)):
        raise InputError(where, "non-finite vertex coordinates", "every coordinate must be a finite number")
    c = vertices[triangles]
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    longest2 = np.max([np.sum((c[:, k] - c[:, (k + 1) % 3]) ** 2, axis=1) for k in range(3)], axis=0)
    bad = np.where(~(area2 > DEGENERATE_AREA_RATIO * longest2))[0]
    if len(bad):
        raise InputError(where, f"{len(bad)} degenerate triangle(s), the first #{int(bad[0])}",
                         "every triangle must have three distinct, non-collinear corners")
    # each directed edge once; an undirected edge in two triangles must be walked both ways
    e = edges(triangles)
    key = np.sort(e, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    if np.any(counts > 2):
        raise InputError(where, f"{int(np.sum(counts > 2))} edge(s) shared by more than two triangles",
                         "the surface must be a 2-manifold (each edge in one or two triangles)")
    forward = e[:, 0] < e[:, 1]
    shared = counts[inverse] == 2
    # a shared edge walked the same way by both triangles: the neighbours disagree on the normal side
    both_ways = np.zeros(len(counts), np.int64)
    np.add.at(both_ways, inverse[shared], np.where(forward[shared], 1, -1))
    flipped = int(np.sum((counts == 2) & (both_ways != 0)))
    if flipped:
        raise InputError(where, f"{flipped} edge(s) with inconsistent winding",
                         "neighbouring triangles must list their shared edge in opposite directions "
                         "(consistent normals)")
    if closed and np.any(counts == 1):
        raise InputError(where, f"{int(np.sum(counts == 1))} open edge(s)",
                         "a mesh declared closed must be watertight (or declare closed = false)")


def load_mesh(path, *, name: str, material: str, units: str = "m", motion: str = "fixed",
              axis=(0.0, 0.0, 1.0), centre_m=(0.0, 0.0, 0.0), rpm: float = 0.0, closed: bool = False,
              offset_m=(0.0, 0.0, 0.0), field_name: str = "mesh.file") -> WallMesh:
    """Read an STL (binary or ASCII) or OBJ file with trimesh, scale it from ``units`` to metres, shift it
    by ``offset_m`` and check it (:func:`check_mesh`)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise InputError(field_name, str(path), "no such file")
    if units not in UNITS_M:
        raise InputError(f"{field_name}.units", units, f"one of {', '.join(UNITS_M)}")
    if motion not in MOTIONS:
        raise InputError(f"{field_name}.motion", motion, f"one of {', '.join(MOTIONS)}")
    try:
        # process=False: keep the file's vertices and triangles as they are (no merging or reordering
        # that would hide a defect the checks must report); duplicate vertices of STL are merged below
        m = trimesh.load_mesh(path, process=False, force="mesh")
    except Exception as exc:                    # trimesh raises many types for unreadable files
        raise InputError(field_name, str(path), f"not a readable STL or OBJ mesh ({type(exc).__name__})") from None
    v = np.asarray(m.vertices, np.float64)
    t = np.asarray(m.faces, np.int64)
    if v.size == 0 or t.size == 0:
        raise InputError(field_name, str(path), "the file holds no triangles")
    # STL stores each triangle's corners separately: weld coincident corners so that neighbours share
    # vertices and edges (within 1e-9 of the mesh's size)
    scale = float(np.ptp(v, axis=0).max()) or 1.0
    q = np.round(v / (scale * 1e-9)).astype(np.int64)
    _, first, inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
    v = v[first]
    t = inv.ravel()[t]
    v = v * UNITS_M[units] + np.asarray(offset_m, np.float64)
    return make_mesh(name, v, t, material, motion=motion, axis=axis, centre_m=centre_m, rpm=rpm,
                     source=str(path), closed=closed, where=f"{field_name} {path.name}")


def make_mesh(name, vertices_m, triangles, material, *, motion="fixed", axis=(0.0, 0.0, 1.0),
              centre_m=(0.0, 0.0, 0.0), rpm=0.0, source="", closed=False, where: str | None = None) -> WallMesh:
    """A checked WallMesh from arrays (``where``: how an error names it; default "mesh NAME")."""
    v = np.ascontiguousarray(vertices_m, np.float64)
    t = np.ascontiguousarray(triangles, np.int32)
    if motion not in MOTIONS:
        raise InputError(f"mesh {name}.motion", motion, f"one of {', '.join(MOTIONS)}")
    a = np.asarray(axis, np.float64)
    if not (a.shape == (3,) and np.all(np.isfinite(a)) and np.linalg.norm(a) > 0):
        raise InputError(f"mesh {name}.axis", list(axis), "three finite numbers, not all zero")
    if not math.isfinite(rpm):
        raise InputError(f"mesh {name}.rpm", rpm, "a finite number")
    check_mesh(v, t, where or f"mesh {name}", closed)
    return WallMesh(name, v, t, material, motion, tuple(float(x) for x in a / np.linalg.norm(a)),
                    tuple(float(x) for x in centre_m), float(rpm), source)


def flat_end(name: str, radius_m: float, z_m: float, facing: int, material: str, *, motion: str = "drum",
             sectors: int = 64, rings: int = 4) -> WallMesh:
    """A flat circular end wall at axial position ``z_m`` covering radius ``radius_m`` (a little beyond the
    shell, so no particle passes at the corner), its contact side facing +z (``facing`` = +1, the feed
    end at the low z) or -z (-1): a fan of ``sectors`` around the centre and ``rings`` rings."""
    if facing not in (1, -1):
        raise InputError(f"mesh {name}.facing", facing, "+1 (contact side towards +z) or -1")
    if not radius_m > 0:
        raise InputError(f"mesh {name}.radius_m", radius_m, "must be > 0")
    pts = [(0.0, 0.0, z_m)]
    for k in range(1, rings + 1):
        rk = radius_m * k / rings
        for j in range(sectors):
            a = 2.0 * math.pi * j / sectors
            pts.append((rk * math.cos(a), rk * math.sin(a), z_m))
    tris = []
    ring = lambda k, j: 1 + (k - 1) * sectors + (j % sectors)     # noqa: E731
    for j in range(sectors):
        tris.append((0, ring(1, j), ring(1, j + 1)))
    for k in range(1, rings):
        for j in range(sectors):
            a, b = ring(k, j), ring(k, j + 1)
            c, d = ring(k + 1, j), ring(k + 1, j + 1)
            tris += [(a, c, d), (a, d, b)]
    t = np.array(tris, np.int32)
    if facing < 0:
        t = t[:, ::-1]
    return make_mesh(name, np.array(pts), t, material, motion=motion)


@dataclass
class MeshSet:
    """The kernel's view of a case's meshes: every triangle of every mesh in one set of arrays, with its
    topology (global edge and vertex ids, so that features shared by triangles of one mesh are one
    feature), and a uniform grid per mesh in its body frame (the body frame does not move, so the grid
    is built once; a worn mesh builds a new set).

    Arrays (T triangles over all meshes, M meshes):
      tri   (T, 4, 3) float64  corners a, b, c and the unit normal, body frame (the mesh as given, less its
                               rotation centre) [m]
      topo  (T, 13) int32      mesh index, global edge ids (ab, bc, ca), global vertex ids (a, b, c), and
                               whether each of those edges and vertices is flat (``flat_features``)
      grid  (M, 8) float64     origin x, y, z, cell size, cells x, y, z, first cell's offset
      cell_start (C + 1) int64, cell_items int32: triangles binned by cell (AABB grown by the reach)
      mat   (M,) int32         material index
      motion (M, 8) float64    kind (0 fixed, 1 drum, 2 rotating), axis (3), centre (3), speed [rad/s]
    """
    meshes: list
    tri: np.ndarray
    topo: np.ndarray
    grid: np.ndarray
    cell_start: np.ndarray
    cell_items: np.ndarray
    mat: np.ndarray
    motion: np.ndarray
    reach_m: float
    offsets: np.ndarray = field(default=None)      # (M + 1,) first triangle of each mesh

    @property
    def n_meshes(self) -> int:
        return len(self.meshes)

    @property
    def n_triangles(self) -> int:
        return int(self.tri.shape[0])


def empty_mesh_set() -> MeshSet:
    """No meshes: arrays of the right types and zero length, so the kernel's loops do nothing."""
    return MeshSet([], np.zeros((0, 4, 3)), np.zeros((0, 13), np.int32), np.zeros((0, 8)),
                   np.zeros(1, np.int64), np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros((0, 8)),
                   0.0, np.zeros(1, np.int64))


def edge_ids(triangles: np.ndarray) -> np.ndarray:
    """(3 T,) the id of each directed edge of ``edges(triangles)``: the same for both directions of an edge."""
    _, inv = np.unique(np.sort(edges(triangles), axis=1), axis=0, return_inverse=True)
    return inv.ravel()


def edge_normal_sums(normals: np.ndarray, edge_index: np.ndarray) -> np.ndarray:
    """(E, 3) the sum of the unit normals of each edge's triangles (``edge_index`` from ``edge_ids``): an
    edge's pseudonormal, and from its length the angle between its two faces."""
    acc = np.zeros((int(edge_index.max()) + 1, 3))
    np.add.at(acc, edge_index, np.tile(normals, (3, 1)))
    return acc


def flat_features(normals: np.ndarray, triangles: np.ndarray, edge_index: np.ndarray, n_vertices: int):
    """Which edges and vertices of a mesh are flat (``dem._mesh_kernels``: no contact of their own beside a
    coplanar face): an edge shared by two triangles within FLAT_DEG of coplanar; a vertex, not on an open
    edge, whose triangles all lie within FLAT_DEG / 2 of their mean normal. ``edge_index``: the (3 T,)
    edge id of each directed edge (``edges`` order). Returns two bool arrays, (E,) and (V,)."""
    from ._mesh_kernels import FLAT_DEG

    nsum = edge_normal_sums(normals, edge_index)
    count = np.bincount(edge_index, minlength=len(nsum))
    # two unit normals: |n1 + n2|^2 = 2 + 2 cos(angle between them)
    flat_e = (count == 2) & (0.5 * np.einsum("ij,ij->i", nsum, nsum) - 1.0 > math.cos(math.radians(FLAT_DEG)))
    nv = np.zeros((n_vertices, 3))
    for k in range(3):
        np.add.at(nv, triangles[:, k], normals)
    norm = np.linalg.norm(nv, axis=1)
    mean = nv / np.where(norm > 0, norm, 1.0)[:, None]
    least = np.full(n_vertices, np.inf)
    for k in range(3):
        np.minimum.at(least, triangles[:, k], np.einsum("ij,ij->i", normals, mean[triangles[:, k]]))
    flat_v = least > math.cos(math.radians(0.5 * FLAT_DEG))
    e = edges(triangles)
    open_e = count[edge_index] == 1
    flat_v[e[open_e, 0]] = False
    flat_v[e[open_e, 1]] = False
    return flat_e, flat_v


def build_mesh_set(meshes, material_index: dict, reach_m: float, max_cells: int = 2_000_000) -> MeshSet:
    """Pack ``meshes`` for the kernel. ``reach_m``: the largest particle radius (plus margin); a triangle
    is listed in every cell its bounding box grown by ``reach_m`` touches, so that a particle need only
    look in the cell of its centre."""
    if not meshes:
        return empty_mesh_set()
    tri, topo, grids, starts, items, mats, motions = [], [], [], [], [], [], []
    offsets = [0]
    vbase = 0
    ebase = 0
    cell_base = 0
    for m_idx, m in enumerate(meshes):
        c = m.corners() - m.rotation_centre_m              # its body frame
        n = m.normals()
        tri.append(np.concatenate([c, n[:, None, :]], axis=1))
        t = m.triangles.astype(np.int64)
        einv = edge_ids(t)
        nt = t.shape[0]
        eid = np.column_stack([einv[:nt], einv[nt:2 * nt], einv[2 * nt:]]) + ebase
        flat_e, flat_v = flat_features(n, t, einv, m.vertices_m.shape[0])
        topo.append(np.column_stack([np.full(nt, m_idx), eid, t + vbase, flat_e[eid - ebase], flat_v[t]]).astype(np.int32))
        vbase += m.vertices_m.shape[0]
        ebase += int(einv.max()) + 1
        lo = c.min(axis=(0, 1)) - reach_m
        hi = c.max(axis=(0, 1)) + reach_m
        size = max(float((hi - lo).max()) / MESH_GRID_DIVISIONS, MESH_CELL_REACHES * reach_m, 1e-6)
        ncell = np.maximum(1, np.ceil((hi - lo) / size).astype(np.int64))
        while int(np.prod(ncell)) > max_cells:
            size *= 1.5
            ncell = np.maximum(1, np.ceil((hi - lo) / size).astype(np.int64))
        tlo = np.floor((c.min(axis=1) - reach_m - lo) / size).astype(np.int64)
        thi = np.floor((c.max(axis=1) + reach_m - lo) / size).astype(np.int64)
        tlo = np.clip(tlo, 0, ncell - 1)
        thi = np.clip(thi, 0, ncell - 1)
        buckets = [[] for _ in range(int(np.prod(ncell)))]
        for k in range(nt):
            for ix in range(tlo[k, 0], thi[k, 0] + 1):
                for iy in range(tlo[k, 1], thi[k, 1] + 1):
                    for iz in range(tlo[k, 2], thi[k, 2] + 1):
                        buckets[(ix * ncell[1] + iy) * ncell[2] + iz].append(offsets[-1] + k)
        counts = np.array([len(b) for b in buckets], np.int64)
        starts.append(counts)
        items.extend(buckets)
        grids.append([lo[0], lo[1], lo[2], size, ncell[0], ncell[1], ncell[2], cell_base])
        cell_base += int(np.prod(ncell))
        mats.append(material_index[m.material])
        motions.append([MOTIONS.index(m.motion), *m.rotation_axis, *m.rotation_centre_m, m.speed_rad_s])
        offsets.append(offsets[-1] + nt)
    counts = np.concatenate(starts)
    cell_start = np.zeros(len(counts) + 1, np.int64)
    cell_start[1:] = np.cumsum(counts)
    cell_items = np.array([k for b in items for k in b], np.int32)
    return MeshSet(list(meshes), np.ascontiguousarray(np.concatenate(tri)), np.ascontiguousarray(np.concatenate(topo)),
                   np.array(grids, np.float64), cell_start, cell_items, np.array(mats, np.int32),
                   np.array(motions, np.float64), float(reach_m), np.array(offsets, np.int64))


def screw(name: str, material: str, *, outer_diameter_m: float, shaft_diameter_m: float, pitch_m: float,
          turns: float, flight_thickness_m: float, bottom_m: float, shaft_top_m: float | None = None,
          per_turn: int = 48, radial: int = 4, motion: str = "drum") -> list:
    """The agitator of a vertical stirred mill (a Vertimill's screw): a helical flight of rectangular
    section (radially from the shaft to ``outer_diameter_m``, ``flight_thickness_m`` thick along the axis,
    rising ``pitch_m`` per turn over ``turns`` from ``bottom_m``) and its shaft, both about the z axis.

    The flight winds so that, turning counter-clockwise (positive rpm), its surface at a fixed azimuth
    rises: it lifts the media through the centre, as the screw of a Vertimill does. Returns two meshes,
    ``<name>_flight`` (a closed solid: top, bottom, outer edge, inner edge and end faces, outward normals)
    and ``<name>_shaft`` (a closed cylinder, 0.1 % inside the flight's inner edge)."""
    for field_, v in (("outer_diameter_m", outer_diameter_m), ("shaft_diameter_m", shaft_diameter_m),
                      ("pitch_m", pitch_m), ("turns", turns), ("flight_thickness_m", flight_thickness_m)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"mesh {name}.screw.{field_}", v, "must be > 0")
    if shaft_diameter_m >= outer_diameter_m:
        raise InputError(f"mesh {name}.screw.shaft_diameter_m", shaft_diameter_m,
                         f"must be below outer_diameter_m ({outer_diameter_m:g} m)")
    if flight_thickness_m >= pitch_m:
        raise InputError(f"mesh {name}.screw.flight_thickness_m", flight_thickness_m,
                         f"must be below the pitch ({pitch_m:g} m): the flights would overlap")
    r_in, r_out = 0.5 * shaft_diameter_m, 0.5 * outer_diameter_m
    ns = max(8, int(math.ceil(per_turn * turns)))
    s = np.linspace(0.0, 2.0 * math.pi * turns, ns + 1)
    r = np.linspace(r_in, r_out, radial + 1)
    th = -s                                             # lifting at positive rpm (see above)
    h = bottom_m + pitch_m * s / (2.0 * math.pi)
    S, Rr = np.meshgrid(np.arange(ns + 1), np.arange(radial + 1))            # (radial + 1, ns + 1)
    top = np.stack([r[Rr] * np.cos(th[S]), r[Rr] * np.sin(th[S]), h[S] + flight_thickness_m], axis=-1)
    bot = top.copy()
    bot[..., 2] -= flight_thickness_m
    nv = (radial + 1) * (ns + 1)
    v = np.concatenate([top.reshape(-1, 3), bot.reshape(-1, 3)])
    T = lambda i, j: i * (ns + 1) + j                      # noqa: E731
    B = lambda i, j: nv + i * (ns + 1) + j                 # noqa: E731
    tris = []

    def quad(a, b, c, d):                                   # a b c d counter-clockwise seen from outside
        tris.append((a, b, c))
        tris.append((a, c, d))

    for i in range(radial):
        for j in range(ns):
            quad(T(i, j), T(i + 1, j), T(i + 1, j + 1), T(i, j + 1))        # top
            quad(B(i, j), B(i, j + 1), B(i + 1, j + 1), B(i + 1, j))        # bottom
    for j in range(ns):
        quad(T(radial, j), B(radial, j), B(radial, j + 1), T(radial, j + 1))   # outer edge
        quad(T(0, j), T(0, j + 1), B(0, j + 1), B(0, j))                       # inner edge
    for i in range(radial):
        quad(T(i, 0), B(i, 0), B(i + 1, 0), T(i + 1, 0))                       # start face
        quad(T(i, ns), T(i + 1, ns), B(i + 1, ns), B(i, ns))                   # end face
    t = np.array(tris, np.int64)
    if signed_volume_m3(v, t) < 0.0:                         # outward normals: positive enclosed volume
        t = t[:, ::-1]
    flight = make_mesh(f"{name}_flight", v, t, material, motion=motion, closed=True)
    # the shaft: a cylinder from the flight's bottom to its top (or ``shaft_top_m``), with a bottom cap
    rs = 0.999 * r_in
    z0 = bottom_m
    z1 = shaft_top_m if shaft_top_m is not None else bottom_m + pitch_m * turns + flight_thickness_m
    na = max(24, per_turn)
    nz = max(2, int(math.ceil((z1 - z0) / max(2.0 * math.pi * rs / na, 0.25 * r_out))))
    a = np.linspace(0.0, 2.0 * math.pi, na, endpoint=False)
    zs = np.linspace(z0, z1, nz + 1)
    ring = np.stack([np.tile(rs * np.cos(a), nz + 1), np.tile(rs * np.sin(a), nz + 1), np.repeat(zs, na)], axis=-1)
    vs = np.concatenate([ring, [[0.0, 0.0, z0], [0.0, 0.0, z1]]])
    C = lambda k, j: k * na + (j % na)                      # noqa: E731
    ts = []
    for k in range(nz):
        for j in range(na):
            ts += [(C(k, j), C(k, j + 1), C(k + 1, j + 1)), (C(k, j), C(k + 1, j + 1), C(k + 1, j))]
    bottom, top_c = len(vs) - 2, len(vs) - 1
    ts += [(bottom, C(0, j + 1), C(0, j)) for j in range(na)]
    ts += [(top_c, C(nz, j), C(nz, j + 1)) for j in range(na)]
    ts = np.array(ts, np.int64)
    # a closed solid (so that no particle starts inside it), with outward normals
    if signed_volume_m3(vs, ts) < 0.0:
        ts = ts[:, ::-1]
    shaft = make_mesh(f"{name}_shaft", vs, ts, material, motion=motion, closed=True)
    return [flight, shaft]


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: the area-weighted mean of the adjacent triangles' normals."""
    c = vertices[triangles]
    fn = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])        # 2 x area x unit normal
    vn = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(vn, triangles[:, k], fn)
    norm = np.linalg.norm(vn, axis=1)
    return vn / np.where(norm > 0, norm, 1.0)[:, None]


class MeshFoldedError(SimulationError):
    """A worn mesh whose surface folded over (worn through a part thinner than the depth): the
    node-moving scheme cannot go on; :func:`dem.remesh.level_set_worn_mesh` can."""


def worn_mesh(mesh: WallMesh, worn_volume_m3: np.ndarray, max_step_fraction: float = 0.25) -> WallMesh:
    """The mesh after each triangle lost ``worn_volume_m3[t]``: every vertex moves into the solid, against
    its vertex normal n_v (seed 000 eqs. 10-11: a grid node moves by the worn volume over its cell's area).
    The vertex's cell is a third of each adjacent triangle t, which it sweeps at the angle between n_v and
    the triangle's normal n_t, so the depth d_v = sum W_t / sum (n_v . n_t) A_t over its triangles removes
    the worn volume to first order, also at edges and corners. A closed mesh then gets the exact worn
    volume: the depths are scaled (secant iterations) until its enclosed volume has fallen by sum W to
    round-off.

    A depth above ``max_step_fraction`` of a vertex's shortest edge is taken in equal sub-steps with the
    normals renewed between them, so that the surface follows its own curvature; a triangle whose normal
    turns by more than 90° (the surface folded: worn through a part thinner than the depth) stops with a
    MeshFoldedError naming the mesh and the triangle."""
    w = np.asarray(worn_volume_m3, np.float64)
    if w.shape != (mesh.n_triangles,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"mesh {mesh.name} worn volume", w.shape,
                         f"one finite, non-negative volume [m^3] per triangle ({mesh.n_triangles})")
    t = mesh.triangles
    v0 = mesh.vertices_m
    target = float(w.sum())
    e = edges(t)
    elen = np.linalg.norm(v0[e[:, 0]] - v0[e[:, 1]], axis=1)
    shortest = np.full(len(v0), np.inf)
    np.minimum.at(shortest, e[:, 0], elen)
    np.minimum.at(shortest, e[:, 1], elen)
    wsum = np.zeros(len(v0))
    for k in range(3):
        np.add.at(wsum, t[:, k], w)

    def move(scale: float) -> np.ndarray:
        v = v0.copy()
        first = True
        steps = 1
        k = 0
        while k < steps:
            c = v[t]
            fn2 = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])          # 2 A n_t
            area = 0.5 * np.linalg.norm(fn2, axis=1)
            nt = fn2 / np.where(area > 0, 2.0 * area, 1.0)[:, None]
            nv = vertex_normals(v, t)
            den = np.zeros(len(v))
            for j in range(3):
                # (n_v . n_t) A_t, at least a fifth of A_t (a vertex on a knife edge)
                np.add.at(den, t[:, j], np.maximum(np.einsum("ij,ij->i", nv[t[:, j]], nt), 0.2) * area)
            depth = scale * np.where(den > 0, wsum / np.where(den > 0, den, 1.0), 0.0)
            if first:
                steps = max(1, int(np.ceil(np.max(depth / (max_step_fraction * shortest)))))
                first = False
            v = v - (depth / steps)[:, None] * nv
            k += 1
        return v

    closed = is_watertight(t)
    v = move(1.0)
    if closed and target > 0:
        vol0 = signed_volume_m3(v0, t)
        # the enclosed volume lost is a smooth function of the depth scale: a few secant steps give the
        # worn volume to round-off
        s0, l0 = 0.0, 0.0
        s1, l1 = 1.0, vol0 - signed_volume_m3(v, t)
        for _ in range(8):
            if abs(l1 - target) <= 1e-12 * max(abs(vol0), 1e-300) or l1 == l0:
                break
            s2 = s1 + (target - l1) * (s1 - s0) / (l1 - l0)
            s0, l0 = s1, l1
            s1 = s2
            v = move(s1)
            l1 = vol0 - signed_volume_m3(v, t)
    c = v[t]
    n1 = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    bad = np.where(np.einsum("ij,ij->i", n1, mesh.normals()) <= 0.0)[0]
    if len(bad):
        raise MeshFoldedError(f"mesh {mesh.name}: triangle {int(bad[0])} (and {len(bad) - 1} more) folded over "
                              "while wearing: the worn depth exceeds the part's thickness there; re-mesh the worn "
                              "solid (dem.remesh.level_set_worn_mesh; a mesh wear campaign does)")
    return mesh.with_vertices(v)


def extruded_profile(name: str, profile, z0_m: float, z1_m: float, material: str, motion: str = "drum") -> WallMesh:
    """The liner polyline (:class:`dem.liner.LinerProfile`, drum frame) extruded along the axis from ``z0_m``
    to ``z1_m`` as a triangle mesh whose contact side is the polyline's free side: the same wall as the 2D
    liner, for comparing the two contact paths and for exporting the liner to STL."""
    a = profile.nodes_m
    m = len(a)
    v = np.concatenate([np.column_stack([a, np.full(m, z0_m)]), np.column_stack([a, np.full(m, z1_m)])])
    t = []
    for k in range(m):
        k1 = (k + 1) % m
        # (a_k, z0), (a_k, z1), (a_k+1, z1) and (a_k, z0), (a_k+1, z1), (a_k+1, z0): normal to the left of the
        # counter-clockwise polyline, into the free space (dem.liner.LinerProfile.segments)
        t += [(k, m + k, m + k1), (k, m + k1, k1)]
    return make_mesh(name, v, np.array(t), material, motion=motion)

