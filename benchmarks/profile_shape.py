"""Worn lifter shape: the node-movement scheme against an exact offset, and the wear's angular resolution.

The seed 004 mill (9.48 m inside the liner, 60 rail lifters 152 mm high with a 14 deg face, case
``scenarios/cases/sag_9480x4880_slice.toml``) is worn by prescribed normal wear-depth distributions, no
DEM in the loop, in two ways:

* the project's scheme, :func:`dem.profile_evolution.evolve_profile` (node normals, miter factors,
  area scaling, loop removal, remeshing), in one call and in several calls as a campaign makes them;
* an exact construction: every segment k removes the steel within its depth d_k of it (the union of the
  free space and the capsules {x : dist(x, segment k) <= d_k}); for a uniform depth this is the exact
  offset (Minkowski sum with a disk) of the free space. The worn boundary is found along 6000 rays of
  one lifter pitch (each ray's reach through the free space and the capsules it meets).

Both are measured with the same tag-free reading of the worn lifter (``shape_of_sector``): height above
the shell plate midway between lifters, and each face's angle as the chord between the face's points at
10 % and 90 % of the current height against the lifter's centre line; the project's tagged reading
(:func:`dem.profile_evolution.lifter_geometry`, chord from the face's base node to its top node) is
reported beside it for the scheme.

Wear distributions (shapes; the amount is set by the worn area per lifter):
  uniform        the same depth everywhere;
  leading_face   depth only on the leading face, uniform along it;
  top_corner     a Gaussian of 40 mm (arc length) centred on the leading face's top corner (the wear peak of
                 seed 004 Sec. 3.2 / Fig. 8 near 0.2 m along the liner, "top right corner of the lifter bar");
  dem_regions_*  region-level volume shares of a committed DEM result, spread uniformly per length in
                 each region (the resolution of the region rates the tables keep).

Resolution study: the top_corner distribution averaged into n equal angular bins per lifter pitch before it
is applied, exact construction, n = 2 ... 96.

Field reference (Sarcheshmeh SAG mill, the seed 004 mill): Yahyaei & Banisi (2010), Minerals Engineering
23, 1213-1219, abstract: after 4000 h the lifter face angle rose from 14 to 47.1 deg while the height fell
from 15.2 to 5.8 cm.

    python benchmarks/profile_shape.py                # writes benchmarks/profile_shape.md and .json
    python benchmarks/profile_shape.py --report-only  # the same report from the .json, campaigns read again
"""
from __future__ import annotations

import datetime
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from milltwin import dem  # noqa: E402
from milltwin.dem.case import MillCase  # noqa: E402
from milltwin.dem.liner import REGION_LEADING, REGION_NAMES, LinerProfile  # noqa: E402
from milltwin.dem.profile_evolution import evolve_profile, lifter_geometry  # noqa: E402

CASE = ROOT / "scenarios" / "cases" / "sag_9480x4880_slice.toml"
PREVIOUS = "80cea8a"     # the scheme before corner nodes went to the intersection of their offset segments
FIELD = {"source": "Yahyaei & Banisi (2010), Minerals Engineering 23, 1213-1219 (abstract; Sarcheshmeh SAG mill)",
         "height_new_m": 0.152, "face_new_deg": 14.0, "height_m": 0.058, "face_deg": 47.1, "hours": 4000.0}
N_RAYS = 6000


# ------------------------------------------------------------------------------- reading a worn lifter
def _local(nodes, centre_rad):
    """Nodes in the lifter's frame: x along its centre line (radial), y tangential (+ = direction of
    rotation, the leading side)."""
    c, s = math.cos(centre_rad), math.sin(centre_rad)
    return np.column_stack((nodes[:, 0] * c + nodes[:, 1] * s, -nodes[:, 0] * s + nodes[:, 1] * c))


def shape_of_sector(nodes, centre_rad, pitch_rad, lo=0.1, hi=0.9):
    """Height [m] and leading / trailing face angles [deg] of the lifter centred at ``centre_rad``.

    nodes : (M, 2) closed polyline (free space inside) [m]. The height is the mean radius of the profile at
    the two mid-pitch angles minus the smallest radius within the pitch; a face angle is that of the chord
    between the face's points at ``lo`` and ``hi`` of the height (measured from the shell plate), against
    the lifter's centre line, as dem.liner's alpha.
    """
    p = _local(nodes, centre_rad)
    th = np.arctan2(p[:, 1], p[:, 0])
    r = np.hypot(p[:, 0], p[:, 1])
    keep = np.abs(th) <= 0.5 * pitch_rad
    order = np.argsort(th[keep])
    th, r, p = th[keep][order], r[keep][order], p[keep][order]
    r_plate = 0.5 * (r[0] + r[-1])
    k_top = int(np.argmin(r))
    h = r_plate - r[k_top]
    out = {"height_m": float(h)}
    for side, idx in (("leading", np.arange(k_top, len(r))), ("trailing", np.arange(k_top, -1, -1))):
        hh = r_plate - r[idx]                 # height above the plate along the face, top -> base
        pts = []
        for f in (hi, lo):
            j = int(np.argmax(hh <= f * h))   # first point (from the top) below the level
            if j == 0:
                pts = None
                break
            a, b = idx[j - 1], idx[j]
            w = (hh[j - 1] - f * h) / (hh[j - 1] - hh[j])
            pts.append(p[a] + w * (p[b] - p[a]))
        if pts is None or h <= 1e-6:
            out[f"{side}_face_deg"] = float("nan")
            continue
        up, base = pts[0], pts[1]
        v = up - base
        out[f"{side}_face_deg"] = float(math.degrees(math.atan2(abs(v[1]), -v[0])))
    return out


# ---------------------------------------------------------------------------- exact construction
def _ray_capsule(u, a, b, d):
    """Interval [t0, t1] of the ray t u (t >= 0) inside the capsule of segment a-b with radius d; vectorised
    over rays (R, 2) and capsules (K,): returns (R, K) arrays, NaN where the ray misses."""
    t0 = np.full((len(u), len(a)), np.inf)
    t1 = np.full((len(u), len(a)), -np.inf)
    for c in (a, b):                                           # the two end disks
        uc = u @ c.T
        disc = uc ** 2 - (c ** 2).sum(axis=1)[None, :] + d[None, :] ** 2
        ok = disc >= 0.0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        t0 = np.where(ok, np.minimum(t0, uc - sq), t0)
        t1 = np.where(ok, np.maximum(t1, uc + sq), t1)
    e = b - a
    length = np.hypot(e[:, 0], e[:, 1])
    tang = e / length[:, None]
    nrm = np.column_stack((-tang[:, 1], tang[:, 0]))
    # slab clipping of the rectangle |(x - a).nrm| <= d, 0 <= (x - a).tang <= length
    lo = np.zeros((len(u), len(a)))
    hi = np.full((len(u), len(a)), np.inf)
    alive = np.ones((len(u), len(a)), bool)
    for axis, lo_v, hi_v in ((nrm, -d, d), (tang, np.zeros_like(d), length)):
        du = u @ axis.T                                        # (R, K)
        off = -(a * axis).sum(axis=1)[None, :]                 # (x - a).axis at t = 0
        par = np.abs(du) < 1e-15
        inside = (off >= lo_v[None, :]) & (off <= hi_v[None, :])
        alive &= ~par | inside
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo_v[None, :] - off) / du
            tb = (hi_v[None, :] - off) / du
        tmin = np.where(par, -np.inf, np.minimum(ta, tb))
        tmax = np.where(par, np.inf, np.maximum(ta, tb))
        lo = np.maximum(lo, tmin)
        hi = np.minimum(hi, tmax)
    rect = alive & (lo <= hi)
    t0 = np.where(rect, np.minimum(t0, lo), t0)
    t1 = np.where(rect, np.maximum(t1, hi), t1)
    miss = t1 < t0
    return np.where(miss, np.nan, t0), np.where(miss, np.nan, t1)


def exact_worn_sector(profile, depth_m, centre_rad, pitch_rad, n_rays=N_RAYS):
    """Worn boundary of one pitch (rays from the axis): the free space plus every capsule of radius d_k
    around segment k; returns the boundary points (n_rays, 2) [m] in the global frame."""
    a, b, _, _ = profile.segments()
    mid = 0.5 * (a + b)
    dth = np.angle(np.exp(1j * (np.arctan2(mid[:, 1], mid[:, 0]) - centre_rad)))
    near = (np.abs(dth) <= 1.5 * pitch_rad) & (depth_m > 0.0)
    th = centre_rad + np.linspace(-0.5 * pitch_rad, 0.5 * pitch_rad, n_rays)
    u = np.column_stack((np.cos(th), np.sin(th)))
    # reach of the unworn free space along each ray: the nearest crossing of the polyline
    e = b - a
    den = u[:, None, 0] * e[None, :, 1] - u[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
        s = (a[None, :, 0] * u[:, None, 1] - a[None, :, 1] * u[:, None, 0]) / den
    hit = (np.abs(den) > 0) & (s >= 0) & (s <= 1) & (t > 0)
    reach = np.where(hit, t, np.inf).min(axis=1)
    if not near.any():
        return u * reach[:, None]
    t0, t1 = _ray_capsule(u, a[near], b[near], depth_m[near])
    for _ in range(64):                       # extend through overlapping capsule intervals
        ext = np.where((t0 <= reach[:, None] * (1 + 1e-12)) & (t1 > reach[:, None]), t1, -np.inf).max(axis=1)
        grow = ext > reach
        if not grow.any():
            break
        reach = np.where(grow, ext, reach)
    return u * reach[:, None]


def sector_area_m2(points):
    """Area swept from the axis to the boundary points ordered by angle (a fan of triangles) [m^2]."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


# ------------------------------------------------------------------------------ wear distributions
def _arc_positions(profile, lifter):
    """Arc length [m] of each segment's midpoint from the trailing base of ``lifter`` along the profile
    (negative before it), and the arc length of that lifter's leading top corner."""
    a, b, _, length = profile.segments()
    m = len(a)
    on = np.flatnonzero(profile.lifter == lifter)
    start = [k for k in on if profile.lifter[(k - 1) % m] != lifter][0]
    idx = (start + np.arange(m)) % m
    cum = np.concatenate(([0.0], np.cumsum(length[idx])[:-1]))
    s = np.empty(m)
    s[idx] = cum + 0.5 * length[idx]
    s = np.where(s > 0.5 * cum[-1] + 0.5 * length[idx][-1], s - (cum[-1] + length[idx][-1]), s)
    lead = [k for k in idx if profile.region[k] == REGION_LEADING and profile.lifter[k] == lifter]
    corner = s[lead[0]] - 0.5 * length[lead[0]]
    return s, corner


def distribution(name, profile, shares=None, count=60):
    """Depth shape per segment [-] (scaled later) of the named distribution (module docstring)."""
    _, _, _, length = profile.segments()
    reg = profile.region
    if name == "uniform":
        return np.ones(profile.n_segments)
    if name == "leading_face":
        return (reg == REGION_LEADING).astype(float)
    if name == "top_corner":
        out = np.zeros(profile.n_segments)
        for k in range(count):
            s, corner = _arc_positions(profile, k)
            near = np.abs(s - corner) < 0.25
            out[near] += np.exp(-0.5 * ((s[near] - corner) / 0.040) ** 2)
        return out
    if name.startswith("dem_regions"):
        out = np.zeros(profile.n_segments)
        for r, share in shares.items():
            sel = reg == REGION_NAMES.index(r)
            out[sel] = share / length[sel].sum()          # uniform depth per region with the region's volume
        return out
    raise ValueError(name)


# ----------------------------------------------------------------------------------- the two ways
_PREVIOUS = {}


def previous_module():
    """dem/profile_evolution.py of commit PREVIOUS (mean depth along the bisector at every node;
    area-preserving merges; face chords between tagged segments), loaded from git for the before / after
    columns."""
    if "mod" in _PREVIOUS:
        return _PREVIOUS["mod"]
    import importlib.util
    import subprocess
    import tempfile

    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{PREVIOUS}:dem/profile_evolution.py"],
                         capture_output=True, text=True, check=True).stdout
    # the errors moved to millbase since that commit (the same classes)
    src = src.replace("from dem.errors import", "from millbase.errors import")
    path = Path(tempfile.mkdtemp()) / "profile_evolution_previous.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("profile_evolution_previous", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                 # dataclasses look their module up while it executes
    spec.loader.exec_module(mod)
    _PREVIOUS["mod"] = mod
    return mod


def previous_evolve():
    """evolve_profile of commit PREVIOUS."""
    return previous_module().evolve_profile


def scheme(profile, shape, area_per_lifter_m2, count, calls=1, reshape=None, evolve=evolve_profile):
    """Wear by evolve_profile to the given worn area per lifter, in ``calls`` equal calls; the depth shape is
    re-evaluated on the current profile at each call when ``reshape`` is given (as a campaign does)."""
    prof = profile
    for _ in range(calls):
        sh = reshape(prof) if reshape is not None else shape
        _, _, _, length = prof.segments()
        vol = sh * length
        vol = vol * (area_per_lifter_m2 * count / calls) / vol.sum()
        prof = evolve(prof, vol, 1.0, min_segment_m=0.3 * 0.0387, max_segment_m=1.5 * 0.0387).profile
    return prof


def exact(profile, shape, area_per_lifter_m2, centre_rad, pitch_rad):
    """Exact construction scaled (bisection on the depth factor) to the same worn area per lifter."""
    a0 = sector_area_m2(exact_worn_sector(profile, np.zeros(profile.n_segments), centre_rad, pitch_rad))
    sh = shape / shape.max()
    lo, hi = 0.0, 1.0
    while sector_area_m2(exact_worn_sector(profile, hi * sh, centre_rad, pitch_rad)) - a0 < area_per_lifter_m2:
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if sector_area_m2(exact_worn_sector(profile, mid * sh, centre_rad, pitch_rad)) - a0 < area_per_lifter_m2:
            lo = mid
        else:
            hi = mid
    return exact_worn_sector(profile, 0.5 * (lo + hi) * sh, centre_rad, pitch_rad), 0.5 * (lo + hi)


def rebinned(profile, shape, bins, count):
    """The shape averaged (length-weighted) into ``bins`` equal angular bins per lifter pitch."""
    a, b, _, length = profile.segments()
    mid = 0.5 * (a + b)
    pitch = 2 * math.pi / count
    th = np.mod(np.arctan2(mid[:, 1], mid[:, 0]) + 0.5 * pitch, pitch)    # 0 .. pitch, lifter centred
    k = np.minimum(bins - 1, (th / pitch * bins).astype(int))
    num = np.bincount(k, shape * length, bins)
    den = np.bincount(k, length, bins)
    return (num / den)[k]


# ------------------------------------------------------------------------------------- DEM campaign
CAMPAIGNS = {"l = 3": ROOT / "benchmarks" / "profile_campaign",
             "l = 3, previous node scheme": ROOT / "benchmarks" / "profile_campaign_previous_scheme",
             "l = 2": ROOT / "benchmarks" / "profile_campaign_l2",
             "l = 1": ROOT / "benchmarks" / "profile_campaign_l1"}


def campaign_rows(centre, pitch, count, folder):
    """Tag-free readings of the saved profiles of benchmarks/profile_campaign.py (if it was run), beside
    the campaign table's own (tagged) columns; the leading-face angle interpolated at the field's end height."""
    import pandas as pd

    csv = folder / "campaign.csv"
    if not csv.exists():
        return None
    table = pd.read_csv(csv)
    rows = []
    for k, row in table.iterrows():
        path = folder / "profiles" / f"profile_{int(row['step']):02d}.csv"
        data = pd.read_csv(path)                       # x_m, y_m, region, lifter (save_profile_csv)
        nodes = data[["x_m", "y_m"]].to_numpy()
        geo = lifter_geometry(LinerProfile(np.ascontiguousarray(nodes), data["region"].to_numpy(np.int8),
                                           data["lifter"].to_numpy(np.int32)), count)
        old = previous_module().lifter_geometry(LinerProfile(np.ascontiguousarray(nodes), data["region"].to_numpy(np.int8),
                                                             data["lifter"].to_numpy(np.int32)), count)
        # every lifter read tag-free, then averaged
        readings = [shape_of_sector(nodes, centre + j * pitch, pitch) for j in range(count)]
        rows.append({"step": int(row["step"]), "worn_fraction": float(row["worn_fraction"]),
                     "operating_h": float(row["operating_h"]),
                     "height_m": float(np.nanmean([r["height_m"] for r in readings])),
                     "leading_deg": float(np.nanmean([r["leading_face_deg"] for r in readings])),
                     "trailing_deg": float(np.nanmean([r["trailing_face_deg"] for r in readings])),
                     "geometry_height_m": float(np.mean(geo.height_m)),
                     "geometry_leading_deg": float(np.nanmean(geo.leading_face_angle_deg)),
                     "previous_reading_leading_deg": float(np.nanmean(old.leading_face_angle_deg)),
                     "previous_reading_mean_deg": old.mean_face_angle_deg,
                     "as_run_leading_deg": float(row.get("lifter_leading_face_angle_deg", float("nan"))),
                     "as_run_mean_deg": float(row["lifter_face_angle_deg"])})
    def at_field_height(hk, ak):
        h = np.array([r[hk] for r in rows])
        a = np.array([r[ak] for r in rows])
        below = np.flatnonzero(h <= FIELD["height_m"])
        if not below.size or below[0] == 0:
            return float("nan")
        j = below[0]
        w = (h[j - 1] - FIELD["height_m"]) / (h[j - 1] - h[j])
        return float(a[j - 1] + w * (a[j] - a[j - 1]))

    return {"rows": rows, "leading_deg_at_field_height": at_field_height("height_m", "leading_deg"),
            "geometry_leading_deg_at_field_height": at_field_height("geometry_height_m", "geometry_leading_deg"),
            "previous_reading_leading_deg_at_field_height": at_field_height("geometry_height_m", "previous_reading_leading_deg"),
            "previous_reading_mean_deg_at_field_height": at_field_height("geometry_height_m", "previous_reading_mean_deg")}


# ------------------------------------------------------------------------------------------- report
def machine():
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, load average {load}"


def report_only():
    """Rewrite profile_shape.md from profile_shape.json, with the campaigns' profiles read again."""
    out = json.loads((ROOT / "benchmarks" / "profile_shape.json").read_text())
    case = MillCase.from_toml(CASE)
    count = case.lifters.count
    pitch = 2 * math.pi / count
    centre = math.radians(case.lifters.first_angle_deg)
    out["campaign"] = {k: campaign_rows(centre, pitch, count, v) for k, v in CAMPAIGNS.items()}
    (ROOT / "benchmarks" / "profile_shape.json").write_text(json.dumps(out, indent=1))
    write_md(out)


def main():
    if "--report-only" in sys.argv:
        return report_only()
    t_start = time.time()
    case = MillCase.from_toml(CASE)
    prof = case.profile
    count = case.lifters.count
    pitch = 2 * math.pi / count
    centre = 0.0 + math.radians(case.lifters.first_angle_deg)
    assert dem.__file__.startswith(str(ROOT)), dem.__file__
    shares = {}
    for label, path in (("dem_regions_seed000_sag", ROOT / "benchmarks" / "dem_wear_sag.json"),
                        ("dem_regions_sagtype_l3", ROOT / "benchmarks" / "validation" / "results" / "sag_type_l3_fs0.10.json")):
        d = json.loads(path.read_text())
        if "row" in d:
            shares[label] = {r: d["row"][f"archard_{r}"] for r in REGION_NAMES}
        else:
            shares[label] = dict(d["wear_rate_by_region_m3_s"])
    names = ["uniform", "leading_face", "top_corner"] + list(shares)
    new_shape = shape_of_sector(prof.nodes_m, centre, pitch)
    # worn areas per lifter: up to about the area of a lifter (152 mm x ~0.21 m mean width ~ 0.032 m^2)
    areas = [0.006, 0.008, 0.012]
    evolve_prev = previous_evolve()
    rows = []
    for name in names:
        sh = distribution(name, prof, shares.get(name), count)
        for area in areas:
            worn_s = scheme(prof, sh, area, count, calls=1)
            g = shape_of_sector(worn_s.nodes_m, centre, pitch)
            tag = lifter_geometry(worn_s, count)
            g_prev = shape_of_sector(scheme(prof, sh, area, count, evolve=evolve_prev).nodes_m, centre, pitch)
            worn_s8 = scheme(prof, sh, area, count, calls=4,
                             reshape=lambda p, n=name: distribution(n, p, shares.get(n), count))
            g8 = shape_of_sector(worn_s8.nodes_m, centre, pitch)
            pts, factor = exact(prof, sh, area, centre, pitch)
            ge = shape_of_sector(pts, centre, pitch)
            rows.append({"distribution": name, "worn_area_per_lifter_m2": area,
                         "scheme_height_m": g["height_m"], "scheme_leading_deg": g["leading_face_deg"],
                         "scheme_trailing_deg": g["trailing_face_deg"],
                         "scheme_tagged_leading_deg": float(tag.leading_face_angle_deg[0]),
                         "scheme_tagged_height_m": float(tag.height_m[0]),
                         "previous_height_m": g_prev["height_m"], "previous_leading_deg": g_prev["leading_face_deg"],
                         "scheme8_height_m": g8["height_m"], "scheme8_leading_deg": g8["leading_face_deg"],
                         "exact_height_m": ge["height_m"], "exact_leading_deg": ge["leading_face_deg"],
                         "exact_trailing_deg": ge["trailing_face_deg"], "exact_peak_depth_m": factor})
            print(rows[-1], flush=True)
    # resolution of the measured wear: top_corner rebinned
    sh = distribution("top_corner", prof, None, count)
    area = 0.012
    res = []
    for bins in (2, 4, 8, 19, 48):
        pts, _ = exact(prof, rebinned(prof, sh, bins, count), area, centre, pitch)
        ge = shape_of_sector(pts, centre, pitch)
        worn_s = scheme(prof, rebinned(prof, sh, bins, count), area, count)
        g = shape_of_sector(worn_s.nodes_m, centre, pitch)
        res.append({"bins_per_lifter": bins, "exact_height_m": ge["height_m"], "exact_leading_deg": ge["leading_face_deg"],
                    "scheme_height_m": g["height_m"], "scheme_leading_deg": g["leading_face_deg"]})
        print(res[-1], flush=True)
    pts, _ = exact(prof, sh, area, centre, pitch)
    ge = shape_of_sector(pts, centre, pitch)
    res.append({"bins_per_lifter": "per segment", "exact_height_m": ge["height_m"], "exact_leading_deg": ge["leading_face_deg"],
                "scheme_height_m": float("nan"), "scheme_leading_deg": float("nan")})
    out_campaign = {k: campaign_rows(centre, pitch, count, v) for k, v in CAMPAIGNS.items()}
    r_in = case.radius_m
    gap = {"shell_m": 2 * math.pi * r_in / count - case.lifters.base_width_m,
           "top_m": 2 * math.pi * (r_in - case.lifters.height_m) / count - (case.lifters.top_width_m or 0.0)}
    out = {"lifter_gap_m": gap, "campaign": out_campaign, "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"), "machine": machine(),
           "new": new_shape, "field": FIELD, "rows": rows, "resolution": res, "wall_s": time.time() - t_start}
    (ROOT / "benchmarks" / "profile_shape.json").write_text(json.dumps(out, indent=1))
    write_md(out)


def write_md(out):
    f = lambda x, k=1: "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{k}f}"  # noqa: E731
    lines = ["# Worn lifter shape: node-movement scheme against an exact offset (seed 004 mill)", "",
             f"Measured {out['date_utc']} UTC on {out['machine']}; no DEM (geometry only), "
             f"wall {out['wall_s']:.0f} s. Script: `benchmarks/profile_shape.py` (its docstring defines the "
             "distributions, the exact construction and the tag-free reading of a lifter).", "",
             f"New lifter (tag-free reading): height {1e3 * out['new']['height_m']:.1f} mm, leading face "
             f"{f(out['new']['leading_face_deg'])} deg. Field: {out['field']['source']}: "
             f"{out['field']['face_new_deg']} -> {out['field']['face_deg']} deg while "
             f"{1e3 * out['field']['height_new_m']:.0f} -> {1e3 * out['field']['height_m']:.0f} mm "
             f"in {out['field']['hours']:.0f} h.", "",
             "## (a) Scheme against the exact construction, same worn area per lifter", "",
             f"'previous' is the scheme of commit {PREVIOUS} (every node moved by the mean depth of its two "
             "segments along the bisector; area-preserving merges), 'scheme' the current one "
             "(dem/profile_evolution.py). 4 calls: the distribution re-evaluated on the worn profile at each of "
             "4 equal calls, as a campaign does.", "",
             "| distribution | worn area / lifter [cm²] | exact: height [mm] | exact: leading face [deg] | "
             "previous: height [mm] | previous: leading [deg] | previous - exact [deg] | "
             "scheme: height [mm] | scheme: leading [deg] | scheme, lifter_geometry reading [deg] | scheme - exact [deg] | "
             "scheme 4 calls: height [mm] | scheme 4 calls: leading [deg] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in out["rows"]:
        lines.append(f"| {r['distribution']} | {1e4 * r['worn_area_per_lifter_m2']:.0f} | {1e3 * r['exact_height_m']:.1f} | "
                     f"{f(r['exact_leading_deg'])} | {1e3 * r['previous_height_m']:.1f} | {f(r['previous_leading_deg'])} | "
                     f"{f(r['previous_leading_deg'] - r['exact_leading_deg'])} | "
                     f"{1e3 * r['scheme_height_m']:.1f} | {f(r['scheme_leading_deg'])} | "
                     f"{f(r['scheme_tagged_leading_deg'])} | {f(r['scheme_leading_deg'] - r['exact_leading_deg'])} | "
                     f"{1e3 * r['scheme8_height_m']:.1f} | {f(r['scheme8_leading_deg'])} |")
    straight = [r for r in out["rows"] if r["distribution"] in ("uniform", "leading_face")]
    dem_rows = [r for r in out["rows"] if r["distribution"].startswith("dem_regions")]
    corner = [r for r in out["rows"] if r["distribution"] == "top_corner"]
    err = lambda rows, k: max(abs(r[k] - r["exact_leading_deg"]) for r in rows)  # noqa: E731
    lines += ["", "Findings (computed from the table):", "",
              f"* Faces worn straight (uniform, leading_face): the previous scheme's leading face was up to "
              f"{err(straight, 'previous_leading_deg'):.1f} deg off the exact offset, the current one "
              f"{err(straight, 'scheme_leading_deg'):.2f} deg. The previous scheme moved the face's end nodes by "
              "the mean of the face's depth and its unworn neighbour's, so the face bowed and its chord tilted; "
              "the current one puts a corner node where the two offset segments meet.",
              f"* Region-level DEM wear (uniform depth per region, shares of committed DEM results): the exact "
              f"offset keeps the faces straight and the lifter grows, to "
              f"{1e3 * max(r['exact_height_m'] for r in dem_rows):.1f} mm (the shell plate loses more depth than "
              "the top); the previous scheme's height was up to "
              f"{1e3 * max(abs(r['previous_height_m'] - r['exact_height_m']) for r in dem_rows):.1f} mm and the "
              f"current one's {1e3 * max(abs(r['scheme_height_m'] - r['exact_height_m']) for r in dem_rows):.1f} mm "
              "off it. A face turns only through the wear's variation inside a region: region rates cannot give "
              "the field's steepening, the per-segment rates of the DEM must.",
              f"* Wear concentrated on the leading top corner (top_corner): the face chord reaches "
              f"{min(r['exact_leading_deg'] for r in corner):.0f}-{max(r['exact_leading_deg'] for r in corner):.0f} deg "
              f"after {1e4 * min(r['worn_area_per_lifter_m2'] for r in corner):.0f} cm² per lifter while the height "
              "is nearly unchanged; scheme and exact construction differ by up to "
              f"{err(corner, 'scheme_leading_deg'):.1f} deg there: a rounded corner read by a chord is sensitive to "
              "how a depth varying faster than the mesh is spread (the exact construction's round caps against "
              "the scheme's one-segment spreading), not a systematic bias of either."]
    lines += ["", "## (b) Angular resolution of the wear (top_corner, 120 cm² per lifter)", "",
              "| bins per lifter pitch | exact: height [mm] | exact: leading [deg] | scheme: height [mm] | scheme: leading [deg] |",
              "|---|---|---|---|---|"]
    for r in out["resolution"]:
        lines.append(f"| {r['bins_per_lifter']} | {1e3 * r['exact_height_m']:.1f} | {f(r['exact_leading_deg'])} | "
                     f"{f(1e3 * r['scheme_height_m'])} | {f(r['scheme_leading_deg'])} |")
    ex = [r["exact_leading_deg"] for r in out["resolution"]]
    lines += ["", f"The exact construction's leading face ranges over {min(ex):.1f}-{max(ex):.1f} deg for the same "
              "worn area as the bins change (2 bins per pitch, about the region level, also raises the height): "
              "the worn face angle depends on resolving the wear within a face, the 4 segments a face has in this "
              "case's mesh are its limit."]
    lines += ["", "## (c) DEM campaigns of the seed 004 mill (benchmarks/profile_campaign.py)", "",
              "Seed 004 Case 2 contacts (e = 0.05 / 0.083 / 0.133, fs = 0.10), shear-impact wear with 370 HV, "
              "coarse-grain stiffness rule kn x l, automatic time step; l = 3 on a 1.35 m slice, l = 2 (the same "
              "contacts, only the particle size changed) on a 0.9 m slice, l = 1 (the case's own particles) on its 0.45 m "
              "slice; 'l = 3, previous node scheme' the l = 3 "
              f"run with the profile moved by the scheme of commit {PREVIOUS} (the DEM is chaotic: the two l = 3 "
              "runs differ by the scheme and by run-to-run noise). 'height' and 'leading face' are the "
              "tag-free readings above (height above the plate at mid-pitch); 'lifter_geometry' the project's "
              "reading now (height above the lifter's own base corners, the same 10-90 % chord); 'previous reading' "
              f"lifter_geometry of commit {PREVIOUS} on the same profiles (chord between the first and last "
              "segments tagged leading face; the campaign table's face-angle column was the mean of both faces).", ""]
    for label, c in (out.get("campaign") or {}).items():
        lines += [f"### {label}", ""]
        if c is None:
            lines += ["Not run (no campaign.csv).", ""]
            continue
        lines += ["| step | worn fraction | operating [h] | height [mm] | leading face [deg] | trailing face [deg] | "
                  "lifter_geometry: height [mm] | lifter_geometry: leading [deg] | previous reading: leading [deg] | "
                  "previous reading: mean of both faces [deg] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in c["rows"]:
            lines.append(f"| {r['step']} | {r['worn_fraction']:.3f} | {r['operating_h']:.0f} | {1e3 * r['height_m']:.1f} | "
                         f"{f(r['leading_deg'])} | {f(r['trailing_deg'])} | {1e3 * r['geometry_height_m']:.1f} | "
                         f"{f(r['geometry_leading_deg'])} | {f(r['previous_reading_leading_deg'])} | "
                         f"{f(r['previous_reading_mean_deg'])} |")
        fld = out["field"]
        lines += ["", f"Leading face at the field's end height {1e3 * fld['height_m']:.0f} mm: "
                  f"{f(c['leading_deg_at_field_height'])} deg with the height above the mid-pitch plate, "
                  f"{f(c['geometry_leading_deg_at_field_height'])} deg with lifter_geometry's height above the "
                  f"lifter's base corners; field {fld['face_deg']} deg "
                  "(nan: the campaign did not wear the lifters down to that height).", ""]
    gap = out["lifter_gap_m"]
    lines += ["Particle sizes against the room between lifters: the plate between two lifters is "
              f"{1e3 * gap['shell_m']:.0f} mm wide at the shell and {1e3 * gap['top_m']:.0f} mm between the lifter "
              "tops (new liner). The case's original charge, 45-175 mm ore and 125 mm balls, fits into it; at "
              "l = 2 it is 90-350 mm and 250 mm balls, at l = 3 135-525 mm and 375 mm balls, so the coarse balls "
              "and the larger rocks bridge the gap and ride on the lifter tops and corners. (Seed 004 Sec. 3.2 "
              "found its own l = 3 wear between the bars, 0.25-0.5 m along a liner, wrong, and puts it down to "
              "the coarse particles' sliding distance.)"]
    camp = out.get("campaign") or {}
    if camp:
        lines += ["", f"At the field's end height {1e3 * out['field']['height_m']:.0f} mm (lifter_geometry's "
                  f"height; field {out['field']['face_deg']} deg):", ""]
        for k, v in camp.items():
            if v is not None:
                lines.append(f"* {k}: leading face {f(v['geometry_leading_deg_at_field_height'])} deg; previous "
                             f"reading: leading {f(v['previous_reading_leading_deg_at_field_height'])} deg, mean of "
                             f"both faces {f(v['previous_reading_mean_deg_at_field_height'])} deg")
    lines += ["", "## Published field measurements of lifter-profile evolution", "",
              "* Yahyaei, M., Banisi, S. (2010). Spreadsheet-based modeling of liner wear impact on charge motion "
              "in tumbling mills. Minerals Engineering 23, 1213-1219. Sarcheshmeh SAG mill (the seed 004 mill: "
              "60 rail lifters, 152 mm, 14 deg): from its measured wear profiles, the face angle rose from 14 to "
              "47.1 deg and the height fell from 15.2 to 5.8 cm in 4000 h (abstract). The reference used above.",
              "* Banisi, S., Hadizadeh, M. (2007). 3-D liner wear profile measurement and analysis in industrial "
              "SAG mills. Minerals Engineering 20, 132-139. The Sarcheshmeh profiles themselves (seed 004 ref. "
              "[52]); its numbers were not available here.",
              "* Rezaeizadeh, M., Fooladi, M., Powell, M.S., Mansouri, S.H., Weerasekara, N.S. (2010). A new "
              "predictive model of lifter bar wear in mills. Minerals Engineering 23, 1174-1181. Compares its model "
              "with measured lifter wear of the Sarcheshmeh SAG mill; the measured values were not available here.",
              "* Toor, P., Franke, J., Powell, M., Bird, M., Waters, T. (2013). Designing liners for performance "
              "not life. Minerals Engineering 43-44, 22-28; and Toor, P., Franke, J., Powell, M., Perkins, T., "
              "Bird, M., Robertson, J. (2011). Quantifying the influence of liner shape and mill filling for "
              "performance optimization. SAG 2011, Vancouver. Scanned liner profiles of the Cadia 32 ft SAG mill "
              "over its liner life; lifter heights and face angles against hours not available here.",
              "* Powell, M.S., Hilden, M.M., Weerasekara, N., Yahyaei, M., Toor, P., Franke, J., Bird, M. (2012). "
              "A more holistic view of mill liner management. Mill Operators' Conference 2012, AusIMM. Liner wear "
              "measurements in operating mills (no figures used here).",
              "",
              "Only the first gives a face angle at a measured height; a second field figure for the 5 deg goal "
              "is still to be read from the Banisi & Hadizadeh or Toor et al. profiles."]
    (ROOT / "benchmarks" / "profile_shape.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
