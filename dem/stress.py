"""Liner stress by DEM–FEM coupling (seed 000 Sec. 2.3 and 4.4): the DEM's contact loads on one liner
section through a revolution, a plane-strain finite-element model of that section, its stress history,
characteristic points, rainflow cycles and fatigue damage.

- **Loads** (:func:`record_section_loads`): the engine accumulates, per liner segment, the normal impulse
  (pushing into the liner) and the tangential impulse (along the segment) of every contact
  (``Simulation(record_loads=True)``); read every ``every_deg`` of drum rotation, they give each segment's
  mean force over that interval, a time series through the revolution in the rotating (drum) frame.
- **FEM** (:class:`PlaneStrainSection`): ``[stress] pitches`` lifter pitches of the liner (default 3: the
  pitch read and one neighbour either side, each loaded by its own DEM segments), the worn or new surface
  from the case's polyline, down to the backing radius (the shell plate's back face, bonded: fixed), the
  outer radial cuts free. Stresses are read on the middle pitch only: its cut faces then carry the
  neighbouring steel's restraint instead of a free edge (with one pitch the free cut put a stress peak at
  the section's edge, benchmarks/seed000_stress.md). Meshed with gmsh (its Python API: a well-kept mesher that meshes any polygon), solved with
  scikit-fem (quadratic triangles, linear elasticity, plane strain, the liner material's E and nu). The
  loads act as tractions on the DEM segments' surfaces (force / (segment length x slice length)).
  Being linear, the model is solved once per unit load of each segment (superposition): a revolution's
  hundreds of instants then cost a matrix product.
- **Outputs**: von Mises and principal stresses per element at each instant, the maximum-stress history,
  its largest peaks (instants, angles and places: seed 000's characteristic points A and B), rainflow
  cycles of the critical element's von Mises stress (ASTM E1049-85, the ``rainflow`` package) and the
  Palmgren–Miner damage per revolution from a Basquin S–N curve S = S_f (2 N)^b, and XML VTK fields.

Plane strain: sigma_zz = nu (sigma_xx + sigma_yy); von Mises from all three normal stresses and the shear.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from milltwin.millbase.errors import InputError


# ------------------------------------------------------------------------------------------- meshing
def mesh_outline(curves: list, h_m: float, size=None):
    """Triangulate a closed outline with gmsh. ``curves``: [(tag, [(x, y), ...]), ...] in order around
    the domain, each a polyline whose last point is the next one's first; ``size(x, y) -> h`` a mesh size
    field (default h_m everywhere). Returns (points (N, 2), triangles (M, 3), {tag: [(node a, node b), ...]
    boundary edges of that tag's curves})."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("section")
        geo = gmsh.model.geo
        pt_ids = []
        # the outline's corner points, each once
        flat = []
        for _, pts in curves:
            flat += list(pts[:-1])
        for x, y in flat:
            pt_ids.append(geo.addPoint(float(x), float(y), 0.0, h_m))
        lines, tags = [], []
        k = 0
        n = len(flat)
        for tag, pts in curves:
            for _ in range(len(pts) - 1):
                lines.append(geo.addLine(pt_ids[k % n], pt_ids[(k + 1) % n]))
                tags.append(tag)
                k += 1
        loop = geo.addCurveLoop(lines)
        geo.addPlaneSurface([loop])
        geo.synchronize()
        if size is not None:
            gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
            gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
            gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: float(size(x, y)))
        gmsh.model.mesh.generate(2)
        node_tags, coords, _ = gmsh.model.mesh.getNodes()
        index = {int(t): i for i, t in enumerate(node_tags)}
        points = coords.reshape(-1, 3)[:, :2]
        etypes, _, enodes = gmsh.model.mesh.getElements(2)
        tri = np.array([index[int(t)] for t in enodes[list(etypes).index(2)]]).reshape(-1, 3)
        edges = {}
        for line, tag in zip(lines, tags):
            et, _, en = gmsh.model.mesh.getElements(1, line)
            e = np.array([index[int(t)] for t in en[list(et).index(1)]]).reshape(-1, 2)
            edges.setdefault(tag, []).extend(map(tuple, e))
    finally:
        gmsh.finalize()
    return points, tri, edges


# ----------------------------------------------------------------------------------------------- FEM
@dataclass
class PlaneStrainSection:
    """A linear-elastic plane-strain model of a 2D domain, with unit-load solutions for superposition.

    ``supports``: {tag: "fixed" | "x" | "y"} (both displacement components zero, or only u_x / u_y);
    ``loads``: {load name: (tag, "normal" | "tangential" | (tx, ty))} unit tractions [Pa] on the edges of
    a tag: "normal" pushes into the body (against its outward normal), "tangential" acts along
    e = (n_y, -n_x), a vector is a fixed direction, a callable ``f(x, n) -> (tx, ty)`` a traction field of
    the position x and outward normal n (arrays (2, ...)). :meth:`stress` gives, for load factors per load name,
    the stress per element [Pa]: (sigma_xx, sigma_yy, sigma_xy, sigma_zz)."""
    points: np.ndarray
    triangles: np.ndarray
    edges: dict
    youngs_modulus_Pa: float
    poisson_ratio: float
    supports: dict
    loads: dict
    unit_stress: np.ndarray = field(init=False, repr=False)      # (loads, 4, elements)

    def __post_init__(self):
        from scipy.sparse.linalg import splu
        from skfem import (Basis, BilinearForm, ElementTriP0, ElementTriP2, ElementVector, FacetBasis, LinearForm,
                           MeshTri, asm)
        from skfem.helpers import dot
        from skfem.models.elasticity import lame_parameters, linear_elasticity

        E, nu = self.youngs_modulus_Pa, self.poisson_ratio
        if not (E > 0 and -1.0 < nu < 0.5):
            raise InputError("stress material", (E, nu), "needs E > 0 and -1 < nu < 0.5")
        m = MeshTri(np.ascontiguousarray(self.points.T, float), np.ascontiguousarray(self.triangles.T, np.int64))
        self.mesh = m
        e = ElementVector(ElementTriP2())
        ib = Basis(m, e)
        self.basis = ib
        self.lam, self.mu = lame_parameters(E, nu)
        K = asm(linear_elasticity(self.lam, self.mu), ib)
        facet_of = {tuple(sorted(map(int, f))): k for k, f in enumerate(m.facets.T)}
        self.facets = {tag: np.array([facet_of[tuple(sorted(map(int, ab)))] for ab in edges], np.int64)
                       for tag, edges in self.edges.items()}
        fixed = []
        for tag, kind in self.supports.items():
            if tag not in self.facets:
                raise InputError("stress supports", tag, f"must name a boundary of the section {sorted(self.facets)}")
            dofs = ib.get_dofs(self.facets[tag])
            fixed.append(dofs.all() if kind == "fixed" else dofs.all(["u^1"] if kind == "x" else ["u^2"]))
        D = np.unique(np.concatenate(fixed))
        free = np.setdiff1d(np.arange(ib.N), D)
        lu = splu(K[free][:, free].tocsc())
        names = list(self.loads)
        F = np.zeros((ib.N, len(names)))
        for j, name in enumerate(names):
            tag, kind = self.loads[name]
            fb = FacetBasis(m, e, facets=self.facets[tag])
            if kind == "normal":
                form = LinearForm(lambda v, w: -dot(w.n, v))
            elif kind == "tangential":
                form = LinearForm(lambda v, w: v[0] * w.n[1] - v[1] * w.n[0])
            elif callable(kind):
                # a traction field: kind(x, n) -> (tx, ty) at the quadrature points x with outward normal n
                form = LinearForm(lambda v, w, fn=kind: sum(c * v[i] for i, c in enumerate(fn(w.x, w.n))))
            else:
                tx, ty = kind
                form = LinearForm(lambda v, w, tx=tx, ty=ty: tx * v[0] + ty * v[1])
            F[:, j] = asm(form, fb)
        U = np.zeros((ib.N, len(names)))
        if names:
            U[free] = lu.solve(np.ascontiguousarray(F[free]))   # every unit load in one solve
        self.load_names = names
        # element-mean strains as one sparse operator on the displacement dofs: (1 / A_e) int_e eps(u) dx,
        # assembled against the piecewise-constant basis on the same quadrature (the mean over the element)
        p0 = Basis(m, ElementTriP0(), quadrature=(ib.X, ib.W))
        area = np.asarray(asm(BilinearForm(lambda u, v, w: u * v), p0, p0).diagonal()).ravel()
        ops = [asm(BilinearForm(f), ib, p0) for f in (lambda u, v, w: u.grad[0][0] * v,
                                                       lambda u, v, w: u.grad[1][1] * v,
                                                       lambda u, v, w: 0.5 * (u.grad[0][1] + u.grad[1][0]) * v)]
        exx, eyy, exy = (np.asarray(op @ U).T / area[None, :] for op in ops)     # (loads, elements)
        tr = exx + eyy
        self.unit_stress = np.stack([self.lam * tr + 2 * self.mu * exx, self.lam * tr + 2 * self.mu * eyy,
                                     2 * self.mu * exy, self.lam * tr], axis=1)   # plane strain: szz = nu (sxx + syy)

    def stress(self, factors) -> np.ndarray:
        """(..., 4, elements) stresses for load factors (..., loads) [Pa per unit load]."""
        return np.tensordot(np.asarray(factors, float), self.unit_stress, axes=(-1, 0))

    @property
    def centroids(self) -> np.ndarray:
        return self.points[self.triangles].mean(axis=1)

    @property
    def areas(self) -> np.ndarray:
        c = self.points[self.triangles]
        u, v = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
        return 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def disc_average_matrix(section: PlaneStrainSection, radius_m: float):
    """Sparse (elements x elements) area-weighted average over the elements whose centroids lie within
    ``radius_m`` of each element's centroid. The lifter's root is a sharp re-entrant corner in the model (the
    casting's fillet is not drawn), where the elastic stress is singular and its largest element value grows
    without bound as the mesh is refined; the stress averaged over a fixed small disc converges (the critical-
    distance idea of Taylor, "The Theory of Critical Distances", 2007)."""
    from scipy.sparse import csr_matrix
    from scipy.spatial import cKDTree

    c = section.centroids
    a = section.areas
    pairs = cKDTree(c).query_ball_point(c, radius_m)
    rows = np.repeat(np.arange(len(c)), [len(p) for p in pairs])
    cols = np.concatenate([np.asarray(p, np.int64) for p in pairs])
    w = a[cols]
    M = csr_matrix((w, (rows, cols)), shape=(len(c), len(c)))
    norm = np.asarray(M.sum(axis=1)).ravel()
    return csr_matrix((w / norm[rows], (rows, cols)), shape=(len(c), len(c)))


def von_mises(s: np.ndarray) -> np.ndarray:
    """von Mises stress from (..., 4, elements) = (sxx, syy, sxy, szz)."""
    sxx, syy, sxy, szz = s[..., 0, :], s[..., 1, :], s[..., 2, :], s[..., 3, :]
    return np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy ** 2)


def principal(s: np.ndarray) -> np.ndarray:
    """In-plane principal stresses (..., 2, elements), the larger first."""
    sxx, syy, sxy = s[..., 0, :], s[..., 1, :], s[..., 2, :]
    c = 0.5 * (sxx + syy)
    r = np.sqrt((0.5 * (sxx - syy)) ** 2 + sxy ** 2)
    return np.stack([c + r, c - r], axis=-2)


# --------------------------------------------------------------------------------- the liner section
def stress_settings(case):
    """The case's ``[stress]`` table, or its defaults (steel, no S-N curve)."""
    from .case import StressSettings

    return case.stress if case.stress is not None else StressSettings()


def _wrap(x: float) -> float:
    return (x + math.pi) % (2 * math.pi) - math.pi


def surface_in_window(prof, lo: float, hi: float):
    """The liner surface between the polar angles ``lo`` and ``hi`` (a window under a full turn): its points,
    from the crossing of the lower cut to that of the upper one, counter-clockwise, and the DEM segment of
    each piece. No FE model is built (:func:`pitch_segments` gives a pitch's segments alone)."""
    a = prof.nodes_m
    m = len(a)
    rel = (np.arctan2(a[:, 1], a[:, 0]) - lo) % (2 * math.pi)
    inside = np.where((rel > 0.0) & (rel < hi - lo))[0]
    if len(inside) == 0:
        raise InputError("liner", prof.n_segments, "has no node within the lifter pitch")

    def crossing(p, q, target):
        """The point of segment p-q at polar angle ``target`` (bisection on the wrapped angle)."""
        t0, t1 = 0.0, 1.0
        for _ in range(80):
            tm = 0.5 * (t0 + t1)
            x = p + tm * (q - p)
            if _wrap(math.atan2(x[1], x[0]) - target) < 0.0:
                t0 = tm
            else:
                t1 = tm
        return p + 0.5 * (t0 + t1) * (q - p)

    # walk the polyline counter-clockwise from the segment that enters the window at its lower cut
    first = int(inside[np.argmin(rel[inside])])
    k = (first - 1) % m
    pts = [crossing(a[k], a[first], lo)]
    segs = [k]
    j = first
    while 0.0 < rel[j] < hi - lo:
        pts.append(a[j].copy())
        segs.append(j)
        j = (j + 1) % m
    pts.append(crossing(a[(j - 1) % m], a[j], hi))
    return pts, segs[:len(pts) - 1]


def pitch_segments(case, lifter: int = 0, pitches: int = 1, profile=None) -> np.ndarray:
    """The DEM segments of the section :func:`liner_section` would build (``pitches`` lifter pitches centred
    on lifter ``lifter``), without meshing or solving it."""
    prof = profile if profile is not None else case.profile
    n = case.lifters.count
    centre = math.radians(case.lifters.first_angle_deg) + 2 * math.pi * lifter / n
    return np.array(surface_in_window(prof, centre - pitches * math.pi / n, centre + pitches * math.pi / n)[1])


def liner_section(case, lifter: int = 0, backing_radius_m: float | None = None, h_m: float | None = None,
                  profile=None, pitches: int | None = None):
    """The plane-strain model of the case's liner around lifter ``lifter`` (``profile``: a worn one; default
    the case's): the surface between the angles ``pitches / 2`` pitches either side of the lifter's centre,
    the backing arc (fixed, or at its bolts with ``[stress] support = "bolts"``), the outer radial cuts
    (free), the liner steel's E and nu of ``[stress]`` (the DEM's may be softened). Triangles of ``h_m``, else ``[stress] mesh_size_m``, else the shortest liner segment,
    a quarter of the plate and a quarter of the averaging radius, whichever is smallest (the averaged peak
    then within 1 %, benchmarks/stress_convergence.md). Loads: "N<k>" and "T<k>", unit normal and
    tangential tractions on the part of DEM segment k inside the section. ``pitches`` (default ``[stress]
    pitches``, 3): the section spans that many pitches centred on the lifter; ``section.core`` marks the
    elements of the middle pitch, where stresses are read. Returns (section, segment indices)."""
    from .campaign import default_backing_radius_m

    prof = profile if profile is not None else case.profile
    if case.lifters is None or case.lifters.count == 0:
        raise InputError("liner.lifters", None, "the stress model takes one lifter pitch: the case needs lifters")
    n = case.lifters.count
    st = stress_settings(case)
    npit = int(st.pitches if pitches is None else pitches)
    if npit not in (1, 3, 5) or npit > n:
        raise InputError("stress.pitches", npit, f"must be 1, 3 or 5 and at most the lifter count ({n})")
    Rb = backing_radius_m if backing_radius_m is not None else default_backing_radius_m(case)
    centre = math.radians(case.lifters.first_angle_deg) + 2 * math.pi * lifter / n
    lo, hi = centre - npit * math.pi / n, centre + npit * math.pi / n
    pts, segs = surface_in_window(prof, lo, hi)
    a = prof.nodes_m
    seg_len = np.linalg.norm(np.diff(np.array(pts), axis=0), axis=1)
    h = h_m if h_m is not None else st.mesh_size_m
    if h is None:
        h = float(min(seg_len[seg_len > 1e-9].min(), 0.25 * (Rb - prof.max_radius_m()),
                      0.25 * default_average_radius_m(case, st)))
    if not Rb > float(np.hypot(a[:, 0], a[:, 1]).max()):
        raise InputError("liner.backing_radius_m", Rb, "must lie beyond the liner surface")
    # outline: the surface from the lower cut to the upper one, the upper cut, the backing arc back, the
    # lower cut (gmsh meshes a loop of either orientation)
    narc = max(8, int(math.ceil(Rb * (hi - lo) / h)))     # gmsh refines the arc's lines to the size field
    curves = []
    for k in range(len(pts) - 1):
        curves.append((f"S{segs[k]}", [tuple(pts[k]), tuple(pts[k + 1])]))
    arc = lambda t0, t1: np.linspace(t0, t1, max(2, int(math.ceil(Rb * abs(t0 - t1) / h)) + 1))   # noqa: E731
    pieces = [("back", np.linspace(hi, lo, narc + 1))]
    if st.support == "bolts":
        # the back arc cut at each bolt's patch (every pitch of the section), the patches fixed, the rest free
        half = 0.5 * st.bolt_width_m / Rb
        cuts = []
        for p_ in range(-(npit // 2), npit // 2 + 1):
            for off in st.bolt_offsets_deg:
                c = centre + 2 * math.pi * p_ / n + math.radians(off)
                if lo < c - half and c + half < hi:
                    cuts.append((c - half, c + half))
        if not cuts:
            raise InputError("stress.bolt_offsets_deg", list(st.bolt_offsets_deg), "puts no bolt inside the section")
        cuts.sort(reverse=True)                              # the arc runs from hi down to lo
        pieces, t_prev = [], hi
        for a_, b_ in cuts:
            if b_ > t_prev:
                raise InputError("stress.bolt_width_m", st.bolt_width_m, "makes neighbouring bolts overlap")
            pieces += [("back", arc(t_prev, b_)), ("bolt", arc(b_, a_))]
            t_prev = a_
        pieces.append(("back", arc(t_prev, lo)))
    arc0 = (Rb * math.cos(hi), Rb * math.sin(hi))
    arc1 = (Rb * math.cos(lo), Rb * math.sin(lo))
    curves.append(("side_hi", [tuple(pts[-1]), arc0]))
    for tag, ts in pieces:
        curves.append((tag, [(Rb * math.cos(t), Rb * math.sin(t)) for t in ts]))
    curves.append(("side_lo", [arc1, tuple(pts[0])]))
    half, margin = math.pi / n, 3.0 * h

    def graded(x, y):
        """The neighbours only restrain and load the middle pitch: triangles of h within it and an averaging
        radius (3 h) beyond its cuts, growing to 4 h beyond."""
        r = math.hypot(x, y)
        d = abs(_wrap(math.atan2(y, x) - centre)) - half
        return h if d * r <= margin else min(4.0 * h, h + 0.5 * (d * r - margin))
    points, tri, edges = mesh_outline(curves, h, graded if npit > 1 else None)
    surf = {f"S{s}": edges[f"S{s}"] for s in segs}
    loads = {}
    for s in segs:
        loads[f"N{s}"] = (f"S{s}", "normal")
        loads[f"T{s}"] = (f"S{s}", "tangential")
    bounds = {**surf, "side_lo": edges["side_lo"], "side_hi": edges["side_hi"]}
    for tag in ("back", "bolt"):
        if tag in edges:
            bounds[tag] = edges[tag]
    supports = {"bolt": "fixed"} if st.support == "bolts" else {"back": "fixed"}
    sec = PlaneStrainSection(points, tri, bounds, st.youngs_modulus_Pa, st.poisson_ratio, supports, loads)
    sec.segment_ids = np.array(segs)
    sec.segment_length_in = seg_len
    sec.centre_angle_rad = centre
    sec.pitches = npit
    rel_c = np.arctan2(sec.centroids[:, 1], sec.centroids[:, 0]) - centre
    rel_c = (rel_c + math.pi) % (2 * math.pi) - math.pi
    sec.core = np.abs(rel_c) <= math.pi / n + 1e-12            # the middle pitch's elements
    sec.h_m = h
    return sec, np.array(segs)


# ------------------------------------------------------------------------- loads from the DEM, history
def record_section_loads(sim, segments, revolutions: float = 1.0, every_deg: float = 2.0, progress=None) -> dict:
    """Run ``revolutions`` of the turning drum from the simulation's state (built with
    ``record_loads=True``) and return, every ``every_deg`` of rotation, the mean normal and tangential force
    [N] on each of ``segments`` over that interval, and its shear power [W] (Archard's wear driver):
    {"angle_rad" (instants,), "normal_N" (instants, segs), "tangential_N", "shear_power_W", "interval_s"}. The drum angle is the one at the middle of each interval."""
    case = sim.case
    w = case.speed_rad_s
    steps = max(1, int(round(math.radians(every_deg) / (w * sim.dt))))
    n = max(1, int(round(revolutions * 360.0 / every_deg)))
    seg = np.asarray(segments)
    sim.reset_accumulators()
    prev = sim.liner_impulses[:, seg].copy()
    prev_w = sim.seg_shear_work[seg].copy()
    ang, N, T, W = [], [], [], []
    for _ in range(n):
        th0 = sim.drum_angle_rad
        sim.run(steps, w, progress=progress)
        cur = sim.liner_impulses[:, seg]
        cur_w = sim.seg_shear_work[seg]
        d = (cur - prev) / (steps * sim.dt)
        W.append((cur_w - prev_w) / (steps * sim.dt))
        prev, prev_w = cur.copy(), cur_w.copy()
        ang.append(0.5 * (th0 + sim.drum_angle_rad))
        N.append(d[0])
        T.append(d[1])
    return {"angle_rad": np.array(ang), "normal_N": np.array(N), "tangential_N": np.array(T),
            "shear_power_W": np.array(W), "interval_s": steps * sim.dt}


def neighbour_loads(loads: dict, recorded, window, segments_per_pitch: int, n_segments: int, pitch_rad: float,
                    direction: float = 1.0) -> dict:
    """Loads on the segments ``window`` of a many-pitch section from those recorded on one pitch's segments
    ``recorded``, by the liner's rotational periodicity in steady state: the segment one pitch ahead in the
    direction of rotation (``direction`` the sign of the drum speed) carries at drum angle theta what its
    counterpart carried at theta + pitch. The recorded revolution is read as periodic and interpolated
    linearly in the drum angle (the pitch need not be a whole number of recording steps)."""
    rec = {int(r): k for k, r in enumerate(np.asarray(recorded))}
    th = np.asarray(loads["angle_rad"], float)
    th0 = th[0]
    per = 2 * math.pi
    x = (th - th0) % per
    order = np.argsort(x)
    xs = x[order]

    def at(series, shift):
        y = series[order]
        q = (th - th0 + shift) % per
        return np.interp(q, np.concatenate([xs, [xs[0] + per]]), np.concatenate([y, [y[0]]]))

    out = {"angle_rad": th, "interval_s": loads["interval_s"]}
    keys = [k for k in ("normal_N", "tangential_N", "shear_power_W") if k in loads]
    cols = {k: [] for k in keys}
    for s_ in np.asarray(window):
        for p in (0, 1, -1, 2, -2):
            r = (int(s_) - p * segments_per_pitch) % n_segments
            if r in rec:
                break
        else:
            raise InputError("stress.pitches", int(s_), "a segment of the section has no counterpart on the recorded pitch")
        k = rec[r]
        for key in keys:
            cols[key].append(loads[key][:, k] if p == 0 else at(loads[key][:, k], direction * p * pitch_rad))
    for key in keys:
        out[key] = np.column_stack(cols[key])
    return out


def basquin_cycles_to_failure(stress_amplitude_Pa, fatigue_strength_Pa: float, exponent: float):
    """Cycles to failure of a stress amplitude S on Basquin's S-N curve S = S_f (2 N)^b (b < 0)."""
    S = np.asarray(stress_amplitude_Pa, float)
    return 0.5 * (S / fatigue_strength_Pa) ** (1.0 / exponent)


def stress_history(section: PlaneStrainSection, loads: dict, slice_length_m: float, lifter_angle_rad: float,
                   fatigue_strength_Pa: float | None = None, basquin_exponent: float | None = None,
                   peaks: int = 2, average_radius_m: float | None = None) -> dict:
    """The section's stresses through the recorded revolution: per instant the largest von Mises stress
    and where; the characteristic points (the ``peaks`` largest peaks of that history, at least 15° apart:
    the instant, the liner's angle in the mill from the bottom in the direction of rotation, the element);
    the rainflow cycles of the von Mises stress of the element with the largest stress of the revolution
    and, with an S-N curve, the Palmgren-Miner damage per revolution. ``average_radius_m``: von Mises stresses
    averaged over that disc around each element (:func:`disc_average_matrix`), so that the lifter root's
    sharp corner gives a mesh-independent peak (benchmarks/stress_convergence.md)."""
    import rainflow

    L = np.asarray(section.segment_length_in) * slice_length_m
    fN = loads["normal_N"] / L[None, :]                  # traction [Pa] per unit load of each segment
    fT = loads["tangential_N"] / L[None, :]
    names = section.load_names
    factors = np.zeros((len(fN), len(names)))
    for k, s in enumerate(section.segment_ids):
        factors[:, names.index(f"N{s}")] = fN[:, k]
        factors[:, names.index(f"T{s}")] = fT[:, k]
    st = section.stress(factors)                          # (instants, 4, elements)
    vm = von_mises(st)
    if average_radius_m is not None:
        vm = (disc_average_matrix(section, average_radius_m) @ vm.T).T
    core = getattr(section, "core", None)
    if core is not None:                                  # read on the middle pitch only
        vm = np.where(core[None, :], vm, 0.0)
    vmax = vm.max(axis=1)
    where = vm.argmax(axis=1)
    # the liner's position in the mill: the lifter centre's lab angle from the bottom, growing with rotation
    pos = np.degrees((loads["angle_rad"] + lifter_angle_rad + math.pi / 2) % (2 * math.pi))
    order = np.argsort(-vmax)
    chosen = []
    for i in order:
        if all(min(abs(pos[i] - pos[j]), 360 - abs(pos[i] - pos[j])) >= 15.0 for j in chosen):
            chosen.append(int(i))
        if len(chosen) == peaks:
            break
    crit = int(np.unravel_index(np.argmax(vm), vm.shape)[1])
    series = vm[:, crit]
    cycles = [(float(rng), float(mean), float(count)) for rng, mean, count, _, _ in rainflow.extract_cycles(series)]
    out = {"position_deg": pos, "max_von_mises_Pa": vmax, "max_element": where, "critical_element": crit,
           "critical_von_mises_Pa": series, "peaks": [{"instant": i, "position_deg": float(pos[i]),
                                                        "von_mises_Pa": float(vmax[i]), "element": int(where[i]),
                                                        "centroid_m": section.centroids[where[i]].tolist()}
                                                       for i in chosen],
           "cycles": cycles, "stress": st}
    if fatigue_strength_Pa is not None and basquin_exponent is not None:
        dmg = sum(c / basquin_cycles_to_failure(0.5 * r, fatigue_strength_Pa, basquin_exponent)
                  for r, _, c in cycles if r > 0)
        out["damage_per_revolution"] = float(dmg)
    return out


def write_section_vtu(path, section: PlaneStrainSection, stress: np.ndarray) -> None:
    """The section's mesh with its von Mises, principal and component stresses per element (XML VTK)."""
    import meshio

    pts = np.column_stack([section.points, np.zeros(len(section.points))])
    pr = principal(stress)
    cd = {"von_mises_Pa": [von_mises(stress)], "principal_1_Pa": [pr[0]], "principal_2_Pa": [pr[1]],
          "sigma_xx_Pa": [stress[0]], "sigma_yy_Pa": [stress[1]], "sigma_xy_Pa": [stress[2]], "sigma_zz_Pa": [stress[3]]}
    meshio.write(path, meshio.Mesh(pts, [("triangle", section.triangles.astype(np.int64))], cell_data=cd),
                 file_format="vtu")


def default_average_radius_m(case, settings=None) -> float:
    """The disc over which peak stresses are averaged: the case's ``[stress] average_radius_m``, else a tenth
    of the lifter height (a critical distance that scales with the section; benchmarks/stress_convergence.md:
    converged within 1 % at triangles a quarter of it)."""
    if settings is not None and settings.average_radius_m is not None:
        return settings.average_radius_m
    return 0.1 * case.lifters.height_m


def section_history(case, sim, profile=None, lifter: int = 0, revolutions: float = 1.0, every_deg: float = 2.0,
                    progress=None):
    """Lifter ``lifter``'s section on ``profile`` (default the simulation's), its loads recorded over
    ``revolutions`` of the simulation (built with ``record_loads=True``) and its stress history
    (:func:`stress_history` with the case's S-N curve and averaging radius). Returns (section, segments,
    loads, history, FEM seconds)."""
    import time

    st = stress_settings(case)
    t0 = time.perf_counter()
    sec, segs = liner_section(case, lifter=lifter, profile=profile if profile is not None else sim.profile)
    t_fem = time.perf_counter() - t0
    loads = record_section_loads(sim, segs, revolutions=revolutions, every_deg=every_deg, progress=progress)
    t0 = time.perf_counter()
    h = stress_history(sec, loads, case.slice_length_m, sec.centre_angle_rad, st.fatigue_strength_Pa,
                       st.basquin_exponent, average_radius_m=default_average_radius_m(case, st))
    return sec, segs, loads, h, t_fem + time.perf_counter() - t0


def run_stress(case, out_dir, revolutions: float = 1.0, every_deg: float = 2.0, lifter: int = 0,
               progress: bool = False) -> dict:
    """One run of ``milltwin dem stress``: the DEM (settle, spin up as the case says), then ``revolutions``
    with the liner's loads recorded, lifter ``lifter``'s pitch solved at every instant. Writes into
    ``out_dir``: ``stress.json`` (peaks, damage, costs), ``stress_history.csv`` (per instant: position,
    largest von Mises stress, its element, the section's normal load and shear power), ``stress_history.png``,
    and ``peak_K.vtu`` (the fields at each characteristic point). Returns the summary."""
    import json
    import time
    from pathlib import Path

    import pandas as pd

    from .simulation import Simulation, plan_run, settle_and_spin_up

    st = stress_settings(case)
    sim = Simulation(case, record_loads=True)
    plan = plan_run(case, time_step=sim.timestep)
    bar = None
    if progress:
        from tqdm import tqdm

        steps_rev = 2 * math.pi / case.speed_rad_s / sim.dt
        bar = tqdm(total=int(plan.settle_steps + plan.spin_up_steps + revolutions * steps_rev), unit="step",
                   desc=f"{case.name} (stress)", mininterval=1.0)
    t1 = time.perf_counter()
    try:
        settle_and_spin_up(sim, plan, bar)
        sec, segs, loads, h, t_fem = section_history(case, sim, lifter=lifter, revolutions=revolutions,
                                                     every_deg=every_deg, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    t_dem = time.perf_counter() - t1 - t_fem
    rho = default_average_radius_m(case, st)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for k, p in enumerate(h["peaks"]):
        write_section_vtu(out / f"peak_{k + 1}.vtu", sec, h["stress"][p["instant"]])
    normal = loads["normal_N"].sum(axis=1)
    shear = loads["shear_power_W"].sum(axis=1)
    pd.DataFrame({"position_deg": h["position_deg"], "max_von_mises_Pa": h["max_von_mises_Pa"],
                  "element": h["max_element"], "normal_load_N": normal, "shear_power_W": shear}
                 ).to_csv(out / "stress_history.csv", index=False)
    corr = float(np.corrcoef(h["max_von_mises_Pa"], shear)[0, 1]) if np.std(shear) > 0 else math.nan
    summary = {"case": case.name, "lifter": lifter, "elements": int(len(sec.triangles)), "mesh_size_m": sec.h_m,
               "segments": [int(s) for s in segs], "peaks": [{k: v for k, v in p.items()} for p in h["peaks"]],
               "damage_per_revolution": h.get("damage_per_revolution"), "corr_stress_wear": corr,
               "dem_s": t_dem, "fem_s": t_fem, "youngs_modulus_Pa": st.youngs_modulus_Pa, "average_radius_m": rho,
               "poisson_ratio": st.poisson_ratio, "position": "degrees from the bottom, in the direction of rotation"}
    (out / "stress.json").write_text(json.dumps(summary, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    o = np.argsort(h["position_deg"])
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(h["position_deg"][o], h["max_von_mises_Pa"][o] / 1e6)
    for p in h["peaks"]:
        ax.axvline(p["position_deg"], color="0.7", lw=0.8)
    ax.set_xlabel("liner position from the bottom, in the direction of rotation [deg]")
    ax.set_ylabel("largest von Mises stress [MPa]")
    ax.set_xlim(0, 360)
    ax.set_title(f"{case.name}: liner section {lifter} through a revolution")
    fig.tight_layout()
    fig.savefig(out / "stress_history.png", dpi=110)
    plt.close(fig)
    return summary
