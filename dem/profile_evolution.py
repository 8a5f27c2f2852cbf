"""Liner profile evolution: move the polyline into the steel by the worn depth, keep it a valid liner.

The free space (the charge) is inside the closed CCW polyline and the steel outside it, so wear moves the
boundary outward, away from the drum axis, opposite to the inward (free-space) normal of
LinerProfile.segments(); the worn area is added to the enclosed area.

Worn depth of segment k (seed 001 eq. 1 A dh = K dw with A = segment length x slice length; seed 000
eq. 9 d_ij = W_ij / A_j):

    d_k = V_k / (L_k x slice_length)

Node scheme (documented choice). Seed 000 eq. 10 moves the nodes of a triangular cell along the contact
force; a 2D slice has no such direction per node. Here every segment is offset along its own outward normal
by its own depth, and a node goes where its two offset segments meet:

    x_i . u_{i-1} = d_{i-1},   x_i . u_i = d_i     (u: unit outward segment normals),

which at a corner offsets both segments exactly, each by its own depth (a leading face worn more than the
lifter top next to it moves back parallel to itself). Between nearly collinear segments (turn under 10 deg)
that system is ill-conditioned and a node carries one depth: the length-weighted mean of its segments,

    delta_i = (d_{i-1} L_{i-1} + d_i L_i) / (L_{i-1} + L_i) = (V_{i-1} + V_i) / (slice (L_{i-1} + L_i)),

along the node normal, lengthened by the miter factor 1 / cos(turn / 2) (capped at 2); turns of 10-30 deg
blend the two, and for a uniform depth both are the same exact miter offset. (Moving corner nodes too by the
mean depth along the bisector tilts a face next to an unworn top by several degrees against an exact
offset: benchmarks/profile_shape.md.) The enclosed area is a quadratic function of
the node coordinates, so the displacement field is then scaled by the root s of
A(p + s D) - A(p) = target area (exactly), which conserves the worn volume to round-off.

Steps. A call is split into sub-steps so that no node moves further than ``max_step_fraction`` of its
shorter adjacent segment in one sub-step: every sub-step is in the regime of seed 000 eq. 11
(displacement < minimum grid length), where the seed moves the worn node alone, so its neighbour-offset
rule (eqs. 12-13) is not needed. Normals are recomputed at every sub-step.

Remeshing after each sub-step keeps segment lengths in [min_segment_m, max_segment_m]: a long segment is
split into equal pieces (area unchanged; the pieces keep its region, lifter and depth), a short segment
loses the end node with the smaller turn, so a lifter corner stays where it is (the merged segment takes
the tags of the longer piece and their length-weighted depth; the small area change is taken up by the
next sub-step, whose target is measured on the actual area). Optional smoothing averages the segment
depths with their neighbours (weights 1/4, 1/2, 1/4) before the nodes move. Nodes never move beyond ``backing_radius_m`` (the
shell or backing plate): they are pulled back radially onto it, and the wear they could not take is
not removed (reported as the shortfall).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError, SimulationError
from milltwin.dem.liner import LinerProfile, polyline_problems


@dataclass(frozen=True)
class EvolutionStep:
    """Result of evolve_profile.

    Attributes
    ----------
    profile : LinerProfile        The worn profile.
    removed_area_m2 : float       Area actually added to the free space (steel removed) [m^2].
    requested_area_m2 : float     Sum of worn volumes / slice length [m^2].
    substeps : int                Sub-steps used.
    clipped_nodes : int           Node moves cut short at the backing radius (summed over sub-steps).
    """

    profile: LinerProfile
    removed_area_m2: float
    requested_area_m2: float
    substeps: int
    clipped_nodes: int

    @property
    def shortfall_area_m2(self) -> float:
        """Requested minus removed area [m^2]: wear the backing plate stopped (0 without clipping)."""
        return self.requested_area_m2 - self.removed_area_m2


# ------------------------------------------------------------------------------------ geometry
def _area(nodes):
    x, y = nodes[:, 0], nodes[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _lengths(nodes):
    e = np.roll(nodes, -1, axis=0) - nodes
    return np.hypot(e[:, 0], e[:, 1])


def _outward_node_normals(nodes):
    """Unit outward (into the steel) node normals: minus the mean of the adjacent inward segment normals."""
    e = np.roll(nodes, -1, axis=0) - nodes
    length = np.hypot(e[:, 0], e[:, 1])
    n_in = np.column_stack((-e[:, 1], e[:, 0])) / length[:, None]
    s = n_in + np.roll(n_in, 1, axis=0)           # node i: segments i-1 and i
    norm = np.hypot(s[:, 0], s[:, 1])
    # a node where the polyline folds back on itself: use the normal of the chord of its neighbours
    bad = norm < 1e-9
    if bad.any():
        chord = np.roll(nodes, -1, axis=0)[bad] - np.roll(nodes, 1, axis=0)[bad]
        s[bad] = np.column_stack((-chord[:, 1], chord[:, 0]))
        norm[bad] = np.hypot(s[bad, 0], s[bad, 1])
    return -s / norm[:, None]


def _miter_factors(nodes, cap=2.0):
    """1 / cos(half the turn) at each node, capped at ``cap``: moving a corner node this much further
    along its normal offsets both adjacent segments by the same depth (a true offset of a uniformly worn
    corner); the cap (turns up to 120 deg) keeps sharp spikes from shooting out."""
    e = np.roll(nodes, -1, axis=0) - nodes
    t = e / np.hypot(e[:, 0], e[:, 1])[:, None]
    cos_turn = np.clip((t * np.roll(t, 1, axis=0)).sum(axis=1), -1.0, 1.0)
    cos_half = np.sqrt(0.5 * (1.0 + cos_turn))
    return np.minimum(cap, 1.0 / np.maximum(cos_half, 1.0 / cap))


def _node_displacements(nodes, seg_depth, corner_lo_deg=10.0, corner_hi_deg=30.0):
    """Outward displacement of every node for per-segment depths ``seg_depth`` [m] (any common scale).

    At a corner (turn >= ``corner_hi_deg``) the node goes to the intersection of its two segments' lines,
    each moved outward by its own depth: x . u_{i-1} = d_{i-1}, x . u_i = d_i (u: outward unit segment
    normals). Both segments are then offset exactly by their own depths, whatever the difference between
    them, so a face worn more than the top next to it moves back parallel to itself. (The mean depth along
    the bisector would move the corner by half the face's depth and tilt both segments; measured in
    benchmarks/profile_shape.md.) For a uniform depth d this is the miter d / cos(turn / 2) along the
    bisector. Between nearly collinear segments (turn <= ``corner_lo_deg``) the intersection is
    ill-conditioned and a node can only carry one depth: the length-weighted mean depth of its two segments
    along the node normal (a step of depth between collinear segments is spread over one segment, the mesh's
    resolution). Turns in between blend the two linearly in sin(turn). Turns beyond 120 deg (spikes) keep
    the capped miter of the mean depth.
    """
    e = np.roll(nodes, -1, axis=0) - nodes
    length = np.hypot(e[:, 0], e[:, 1])
    u_out = np.column_stack((e[:, 1], -e[:, 0])) / length[:, None]    # outward (into the steel) normals
    u_prev = np.roll(u_out, 1, axis=0)                                  # segment i-1 of node i
    d_prev = np.roll(seg_depth, 1)
    vol = seg_depth * length
    mean = (vol + np.roll(vol, 1)) / (length + np.roll(length, 1))
    smooth = (mean * _miter_factors(nodes))[:, None] * _outward_node_normals(nodes)
    det = u_prev[:, 0] * u_out[:, 1] - u_prev[:, 1] * u_out[:, 0]       # sin(turn), signed
    cos_turn = (u_prev * u_out).sum(axis=1)
    safe = np.where(np.abs(det) > 1e-12, det, 1.0)
    # Cramer's rule for [u_prev; u_out] x = [d_prev, d]
    x = (d_prev * u_out[:, 1] - seg_depth * u_prev[:, 1]) / safe
    y = (u_prev[:, 0] * seg_depth - u_out[:, 0] * d_prev) / safe
    corner = np.column_stack((x, y))
    s_lo, s_hi = math.sin(math.radians(corner_lo_deg)), math.sin(math.radians(corner_hi_deg))
    w = np.clip((np.abs(det) - s_lo) / (s_hi - s_lo), 0.0, 1.0)
    w[cos_turn < -0.5] = 0.0                                            # turn > 120 deg: capped miter
    return w[:, None] * corner + (1.0 - w)[:, None] * smooth


def _area_scale(nodes, disp, target):
    """s with A(nodes + s disp) - A(nodes) = target; A is quadratic in s: a s + b s^2."""
    nxt, prv = np.roll(nodes, -1, axis=0), np.roll(nodes, 1, axis=0)
    grad = 0.5 * np.column_stack((nxt[:, 1] - prv[:, 1], prv[:, 0] - nxt[:, 0]))
    a = float((grad * disp).sum())
    b = _area(disp)
    if a <= 0.0:
        return None
    disc = a * a + 4.0 * b * target
    if disc < 0.0:
        return None
    return 2.0 * target / (a + math.sqrt(disc))          # the root next to target / a


def _clip(nodes, backing_radius_m):
    if backing_radius_m is None:
        return nodes, 0
    r = np.hypot(nodes[:, 0], nodes[:, 1])
    out = r > backing_radius_m
    if out.any():
        nodes = nodes.copy()
        nodes[out] *= (backing_radius_m / r[out])[:, None]
    return nodes, int(out.sum())


def _turn_abs(nodes):
    """Absolute turn angle at every node [rad] (0 on a straight line)."""
    e = np.roll(nodes, -1, axis=0) - nodes
    ep = np.roll(e, 1, axis=0)
    return np.abs(np.arctan2(ep[:, 0] * e[:, 1] - ep[:, 1] * e[:, 0], (ep * e).sum(axis=1)))


def _remesh(nodes, region, lifter, depth, min_len, max_len):
    """Split segments longer than max_len (area unchanged), merge those shorter than min_len by dropping
    their lesser-corner node (a small area change, taken up by the next sub-step)."""
    length = _lengths(nodes)
    if np.any(length > max_len):
        pieces = np.maximum(1, np.ceil(length / max_len).astype(int))
        nxt = np.roll(nodes, -1, axis=0)
        idx = np.repeat(np.arange(len(nodes)), pieces)
        frac = np.concatenate([np.arange(m) / m for m in pieces])
        nodes = nodes[idx] + frac[:, None] * (nxt[idx] - nodes[idx])
        region, lifter, depth = region[idx], lifter[idx], depth[idx]
    nodes, region, lifter, depth = nodes.copy(), region.copy(), lifter.copy(), depth.copy()
    while len(nodes) > 8:
        length = _lengths(nodes)
        k = int(np.argmin(length))
        if length[k] >= min_len:
            break
        m = len(nodes)
        km, k1 = (k - 1) % m, (k + 1) % m
        # drop the end of the short segment k (pa -> pb) that is the lesser corner: a lifter corner keeps its
        # place. (Placing a merged node where the area is unchanged moves a corner node off both lines and
        # raises a bump into the free space; the area this step changes is taken up by the next sub-step's
        # target, which is measured on the actual area.)
        turn = _turn_abs(nodes)
        drop, seg_a, seg_b = (k, km, k) if turn[k] <= turn[k1] else (k1, k, k1)
        la, lb = length[seg_a], length[seg_b]
        keep_tags = seg_a if la >= lb else seg_b
        depth[seg_a] = (depth[seg_a] * la + depth[seg_b] * lb) / (la + lb)
        region[seg_a], lifter[seg_a] = region[keep_tags], lifter[keep_tags]
        keep = np.ones(m, bool)
        keep[drop] = False                 # node ``drop`` goes: segments seg_a and seg_b become one (seg_a)
        nodes, region, lifter, depth = nodes[keep], region[keep], lifter[keep], depth[keep]
    return nodes, region, lifter, depth


# ------------------------------------------------------------------------------------ evolution
def _check_inputs(profile, worn_volume_m3, slice_length_m, backing_radius_m):
    v = np.asarray(worn_volume_m3, dtype=np.float64)
    if v.shape != (profile.n_segments,):
        raise InputError("worn_volume_m3", f"shape {v.shape}", f"one value per segment, shape ({profile.n_segments},)")
    if not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise InputError("worn_volume_m3", "negative or non-finite values", "finite volumes >= 0 [m^3]")
    if not (math.isfinite(slice_length_m) and slice_length_m > 0.0):
        raise InputError("slice_length_m", slice_length_m, "a finite length > 0 [m]")
    if backing_radius_m is not None and not (math.isfinite(backing_radius_m)
                                             and backing_radius_m >= profile.max_radius_m() * (1 - 1e-12)):
        raise InputError("backing_radius_m", backing_radius_m,
                         f"None or a radius >= the profile's largest radius {profile.max_radius_m():.6g} m")
    return v


def _crossings(nodes):
    """All pairs (i, j), i < j, of non-adjacent segments that intersect, with the crossing points."""
    m = len(nodes)
    a = nodes
    d = np.roll(nodes, -1, axis=0) - a
    i, j = np.triu_indices(m, 2)
    keep = ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    lo, hi = np.minimum(a, a + d), np.maximum(a, a + d)
    box = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    i, j = i[box], j[box]
    r, s = d[i], d[j]
    qp = a[j] - a[i]
    rxs = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    ok = np.abs(rxs) > 0.0
    den = np.where(ok, rxs, 1.0)
    t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / den
    u = (qp[:, 0] * r[:, 1] - qp[:, 1] * r[:, 0]) / den
    hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return i[hit], j[hit], a[i[hit]] + t[hit, None] * r[hit]


def _remove_loops(nodes, region, lifter, depth):
    """Cut the polyline at its crossings and keep, each time, the loop of larger signed area.

    Moving the boundary outward at a reflex vertex (a lifter's top corner) folds it into a small clockwise
    loop (a swallowtail) when one side wears and the other does not; the worn free space is the union of the
    old free space and the swept area, whose boundary is the polyline without the loop. A pinch between
    two distant parts (a lifter cut off at its base) keeps the larger part.
    """
    for _ in range(len(nodes)):
        ii, jj, xx = _crossings(nodes)
        if ii.size == 0:
            break
        m = len(nodes)
        span = np.minimum(jj - ii, m - (jj - ii))
        k = int(np.argmin(span))
        i, j, x = int(ii[k]), int(jj[k]), xx[k]
        inner = np.arange(i + 1, j + 1)                       # X, p_{i+1} .. p_j
        outer = np.concatenate((np.arange(j + 1, m), np.arange(0, i + 1)))   # X, p_{j+1} .. p_i
        if _area(np.vstack((x, nodes[inner]))) >= _area(np.vstack((x, nodes[outer]))):
            # segments: X -> p_{i+1} is part of segment i; p_j -> X part of segment j
            idx = inner
            nodes = np.vstack((x, nodes[idx]))
            region = np.concatenate(([region[i]], region[idx[:-1]], [region[j]]))
            lifter = np.concatenate(([lifter[i]], lifter[idx[:-1]], [lifter[j]]))
            depth = np.concatenate(([depth[i]], depth[idx[:-1]], [depth[j]]))
        else:
            # segments: X -> p_{j+1} is part of segment j; p_i -> X part of segment i
            idx = outer
            nodes = np.vstack((x, nodes[idx]))
            region = np.concatenate(([region[j]], region[idx]))
            lifter = np.concatenate(([lifter[j]], lifter[idx]))
            depth = np.concatenate(([depth[j]], depth[idx]))
    return nodes, region, lifter, depth


def _try_evolve(profile, depth, target, n_sub, backing_radius_m, min_len, max_len, smoothing_passes):
    nodes, region, lifter = profile.nodes_m.copy(), profile.region.copy(), profile.lifter.copy()
    depth = depth.copy()          # per-segment depth of the whole call [m], carried through remeshing
    a0 = _area(nodes)
    clipped = 0
    shortfall = 0.0               # area the backing radius refused [m^2]
    # n_sub sub-steps, then up to 8 corrections of what loop removal and merging changed (tiny fractions)
    for step in range(n_sub + 8):
        remaining = target - shortfall - (_area(nodes) - a0)
        if step >= n_sub and abs(remaining) <= 1e-10 * target:
            break
        sub_target = remaining / max(1, n_sub - step)
        seg_depth = depth
        for _ in range(smoothing_passes):
            seg_depth = 0.5 * seg_depth + 0.25 * (np.roll(seg_depth, 1) + np.roll(seg_depth, -1))
        disp = _node_displacements(nodes, seg_depth)
        s = _area_scale(nodes, disp, sub_target)
        if s is None:
            return None
        moved = nodes + s * disp
        nodes, c = _clip(moved, backing_radius_m)
        if c:
            clipped += c
            shortfall += _area(moved) - _area(nodes)
        nodes, region, lifter, depth = _remove_loops(nodes, region, lifter, depth)
        nodes, region, lifter, depth = _remesh(nodes, region, lifter, depth, min_len, max_len)
    if polyline_problems(nodes) is not None:
        return None
    return LinerProfile(np.ascontiguousarray(nodes), region.astype(np.int8), lifter.astype(np.int32)), clipped


def evolve_profile(profile: LinerProfile, worn_volume_m3, slice_length_m: float, *, backing_radius_m=None,
                   min_segment_m=None, max_segment_m=None, max_step_fraction: float = 0.25,
                   smoothing_passes: int = 0, max_substeps: int = 4096) -> EvolutionStep:
    """Wear a liner profile by per-segment worn volumes (see the module docstring for the scheme).

    Parameters
    ----------
    profile : LinerProfile          Current profile (closed CCW polyline, free space inside).
    worn_volume_m3 : (M,) array     Worn volume of each segment over the step [m^3], >= 0 (for a campaign:
                                    the accumulated, accelerated wear of the measuring window).
    slice_length_m : float          Axial length of the simulated slice [m].
    backing_radius_m : float|None   Outer limit (shell / backing plate) no node may pass [m].
    min_segment_m, max_segment_m : float|None
                                    Remeshing bounds [m]; default 0.3 and 1.5 x the median segment length of
                                    ``profile`` (pass the new profile's values through a campaign so the
                                    bounds do not drift).
    max_step_fraction : float       Largest node move per sub-step / shorter adjacent segment [-].
    smoothing_passes : int          Passes of (1/4, 1/2, 1/4) averaging of node depths [-].
    max_substeps : int              Give up (SimulationError) beyond this many sub-steps.

    Returns
    -------
    EvolutionStep with the worn profile, the area removed [m^2] and the area requested [m^2].
    """
    v = _check_inputs(profile, worn_volume_m3, slice_length_m, backing_radius_m)
    length = _lengths(profile.nodes_m)
    med = float(np.median(length))
    min_len = 0.3 * med if min_segment_m is None else float(min_segment_m)
    max_len = 1.5 * med if max_segment_m is None else float(max_segment_m)
    if not (0.0 < min_len < 0.5 * max_len):
        raise InputError("min_segment_m", min_segment_m, f"> 0 and < half of max_segment_m ({max_len:.6g} m)")
    target = float(v.sum()) / slice_length_m
    if target == 0.0:
        return EvolutionStep(profile, 0.0, 0.0, 0, 0)
    depth = v / (length * slice_length_m)          # seed 001 eq. 1 / seed 000 eq. 9
    node_depth = (v + np.roll(v, 1)) / (slice_length_m * (length + np.roll(length, 1)))
    local = np.minimum(length, np.roll(length, 1))
    n_sub = max(1, int(math.ceil(float(np.max(node_depth / local)) / max_step_fraction)))
    while n_sub <= max_substeps:
        got = _try_evolve(profile, depth, target, n_sub, backing_radius_m, min_len, max_len, smoothing_passes)
        if got is not None:
            new, clipped = got
            return EvolutionStep(new, new.area_m2() - profile.area_m2(), target, n_sub, clipped)
        n_sub *= 2
    raise SimulationError(f"liner profile evolution: the polyline would cross itself even with {max_substeps} "
                          "sub-steps; wear less per step or refine the liner mesh")


# ------------------------------------------------------------------------------- measurements
def wearable_area_m2(profile: LinerProfile, backing_radius_m: float) -> float:
    """Steel area between the profile and the backing circle, pi R_b^2 - A(profile) [m^2] (exact circle, so
    a profile worn to a polygon on the circle still shows the chords' small remainder)."""
    return math.pi * backing_radius_m ** 2 - profile.area_m2()


def worn_fraction(new_profile: LinerProfile, worn_profile: LinerProfile, backing_radius_m: float) -> float:
    """Fraction of the wearable liner volume lost: (A_worn - A_new) / (pi R_b^2 - A_new) [-].

    Parameters
    ----------
    new_profile : LinerProfile      Unworn profile.
    worn_profile : LinerProfile     Worn profile.
    backing_radius_m : float        Radius of the backing plate / limit of wear [m].
    """
    return (worn_profile.area_m2() - new_profile.area_m2()) / wearable_area_m2(new_profile, backing_radius_m)


@dataclass(frozen=True)
class LifterGeometry:
    """Lifter shape measured from a profile (one entry per lifter index 0..count-1).

    Attributes
    ----------
    height_m : (L,) array                   Radius of the lifter's base nodes (mean of the two) minus the
                                            smallest radius on the lifter [m]; 0 for a lifter worn away.
    leading_face_angle_deg : (L,) array     Angle between the leading face's chord and the lifter's centre
                                            line (radial through the mid-angle of the base nodes) [deg]; as
                                            alpha of dem.liner; NaN without a face. The chord joins the face's
                                            points at 10 % and 90 % of the current height above the base,
                                            read from the shape, not from the region tags: a worn, rounded
                                            top corner tagged "top" is part of the face a profile gauge sees
                                            (a chord between the first and last segments tagged leading face
                                            read a worn seed 004 lifter up to 95 deg, benchmarks/
                                            profile_shape.md). A straight face reads its exact angle.
    trailing_face_angle_deg : (L,) array    The same for the trailing face [deg].
    """

    height_m: np.ndarray
    leading_face_angle_deg: np.ndarray
    trailing_face_angle_deg: np.ndarray

    @property
    def mean_height_m(self) -> float:
        return float(np.mean(self.height_m))

    @property
    def mean_face_angle_deg(self) -> float:
        """Mean over both faces of all lifters that still have them [deg]."""
        a = np.concatenate((self.leading_face_angle_deg, self.trailing_face_angle_deg))
        return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def _point_segment_min_radius(a, b):
    e = b - a
    ll = (e ** 2).sum(axis=1)
    t = np.clip(-(a * e).sum(axis=1) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    p = a + t[:, None] * e
    return float(np.hypot(p[:, 0], p[:, 1]).min())


FACE_CHORD_LEVELS = (0.1, 0.9)


def _face_chord(pts, rad, top, side, r_base, h):
    """Chord (base -> top) of one face between its points at 10 % and 90 % of the height above the base,
    walking from the top point towards the leading (side = +1) or trailing (-1) base; None without one."""
    if h <= 0.0:
        return None
    idx = np.arange(top, len(pts)) if side > 0 else np.arange(top, -1, -1)
    above = r_base - rad[idx]                                 # height above the base along the face
    ends = []
    for level in (FACE_CHORD_LEVELS[1], FACE_CHORD_LEVELS[0]):
        j = int(np.argmax(above <= level * h))
        if j == 0 or above[j] > level * h:
            return None
        a, b = idx[j - 1], idx[j]
        w = (above[j - 1] - level * h) / (above[j - 1] - above[j])
        ends.append(pts[a] + w * (pts[b] - pts[a]))
    chord = ends[0] - ends[1]
    return chord if math.hypot(*chord) > 0.0 else None


def lifter_geometry(profile: LinerProfile, count: int | None = None) -> LifterGeometry:
    """Height and face angles of every lifter of a tagged profile (see LifterGeometry).

    Parameters
    ----------
    profile : LinerProfile   Tagged profile (lifter indices from dem.liner.lifter_profile or classify_regions).
    count : int | None       Number of lifters (default: largest lifter index + 1); a lifter with no
                             segments left is reported with height 0 and NaN angles.
    """
    nodes = profile.nodes_m
    m = len(nodes)
    nxt = np.roll(nodes, -1, axis=0)
    count = int(profile.lifter.max()) + 1 if count is None else int(count)
    height = np.zeros(count)
    lead = np.full(count, np.nan)
    trail = np.full(count, np.nan)
    for k in range(count):
        seg = np.flatnonzero(profile.lifter == k)
        if seg.size == 0:
            continue
        # the lifter's segments are one contiguous run of the closed polyline: find its first segment
        on = profile.lifter == k
        first = [s for s in seg if not on[(s - 1) % m]]
        start = first[0] if first else seg[0]
        run = [(start + j) % m for j in range(seg.size)]
        base0, base1 = nodes[run[0]], nxt[run[-1]]
        r_base = 0.5 * (math.hypot(*base0) + math.hypot(*base1))
        height[k] = max(0.0, r_base - _point_segment_min_radius(nodes[run], nxt[run]))
        mid = base0 / math.hypot(*base0) + base1 / math.hypot(*base1)
        er = mid / math.hypot(*mid)
        pts = np.vstack((nodes[run], base1))                  # trailing base -> top -> leading base
        rad = np.hypot(pts[:, 0], pts[:, 1])
        top = int(np.argmin(rad))
        for side, out in ((1, lead), (-1, trail)):
            chord = _face_chord(pts, rad, top, side, r_base, height[k])
            if chord is None:
                continue
            c = math.hypot(*chord)
            # angle between the chord (base -> top, pointing to the axis) and the inward centre line -er
            out[k] = math.degrees(math.acos(max(-1.0, min(1.0, float(-(chord @ er)) / c))))
    return LifterGeometry(height, lead, trail)


# ----------------------------------------------------------------------------------- output
def save_profile_csv(profile: LinerProfile, path) -> None:
    """Write the profile as CSV (x_m, y_m, region, lifter), readable as a case's liner.profile_csv."""
    profile.to_csv(path)


def plot_profiles_png(path, new_profile: LinerProfile, worn_profiles=(), labels=None, backing_radius_m=None,
                      title: str | None = None) -> None:
    """Draw the new profile and worn profiles overlaid, in mm, to a PNG (matplotlib Agg canvas).

    Parameters
    ----------
    path : str or Path                Output PNG.
    new_profile : LinerProfile        Unworn profile (black).
    worn_profiles : sequence          Worn LinerProfile objects, drawn in order with a colour map.
    labels : sequence of str | None   Legend labels of the worn profiles (e.g. "worn fraction 0.25").
    backing_radius_m : float | None   Backing radius drawn dashed [m].
    title : str | None                Figure title.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 7), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    def draw(p, **kw):
        xy = np.vstack((p.nodes_m, p.nodes_m[:1])) * 1e3
        ax.plot(xy[:, 0], xy[:, 1], **kw)

    draw(new_profile, color="k", lw=1.2, label="new")
    worn_profiles = list(worn_profiles)
    labels = list(labels) if labels is not None else [f"worn {i + 1}" for i in range(len(worn_profiles))]
    if len(labels) != len(worn_profiles):
        raise InputError("labels", len(labels), f"one label per worn profile ({len(worn_profiles)})")
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for i, (p, lab) in enumerate(zip(worn_profiles, labels)):
        draw(p, color=cmap(0.15 + 0.7 * i / max(1, len(worn_profiles) - 1)), lw=0.9, label=lab)
    if backing_radius_m is not None:
        t = np.linspace(0.0, 2.0 * math.pi, 721)
        ax.plot(1e3 * backing_radius_m * np.cos(t), 1e3 * backing_radius_m * np.sin(t), "k--", lw=0.6,
                label="backing")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    if title:
        ax.set_title(title)
    ax.legend(loc="center", fontsize=8)
    fig.savefig(path)
