"""Liner profile evolution: volume conservation, validity under random wear (property-based), backing
radius, lifter height and face angle, worn fraction, CSV and PNG output."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from milltwin.millbase.errors import InputError
from milltwin.dem.liner import REGION_LEADING, REGION_SHELL, REGION_TOP, REGION_TRAILING, lifter_profile, lifter_top_width_m, polyline_problems
from milltwin.dem.profile_evolution import (evolve_profile, lifter_geometry, plot_profiles_png, save_profile_csv,
                                   wearable_area_m2, worn_fraction)

R, SLICE = 0.1525, 0.15          # lab mill radius [m] (seed 002) and a slice length [m]
BACKING = 0.1700                 # backing radius [m], 17.5 mm behind the shell
# The node displacements are scaled to the exact root of the (quadratic) area change, so the removed area
# matches the request to round-off; the required 0.5 % is the bound asserted, the measured error is ~1e-12.
VOLUME_TOL = 5e-3


def lab_profile():
    return lifter_profile(0.1525, 6, 0.02, 0.01, 0.01, 30.0, 360)


def seg_lengths(p):
    return p.segments()[3]


def test_uniform_wear_conserves_volume_and_moves_outward():
    p = lab_profile()
    v = 0.5e-3 * seg_lengths(p) * SLICE              # 0.5 mm everywhere
    step = evolve_profile(p, v, SLICE, backing_radius_m=BACKING)
    assert step.removed_area_m2 * SLICE == pytest.approx(v.sum(), rel=VOLUME_TOL)
    assert abs(step.removed_area_m2 * SLICE / v.sum() - 1.0) < 1e-9       # measured: ~1e-13
    assert polyline_problems(step.profile.nodes_m) is None
    # steel removed: the shell moved away from the axis by the depth; the field is rescaled to the exact
    # area, which carries the lifters' chord/corner terms onto the shell: measured 0.7 um, bound 2 um (0.4 %)
    r = np.hypot(*step.profile.nodes_m[step.profile.region == REGION_SHELL].T)
    assert np.median(r) == pytest.approx(R + 0.5e-3, abs=2e-6)
    assert step.profile.min_radius_m() > p.min_radius_m()


@pytest.mark.parametrize("field", ["random", "leading_faces", "one_segment"])
def test_non_uniform_wear_conserves_volume(field):
    p = lab_profile()
    L = seg_lengths(p)
    rng = np.random.default_rng(7)
    depth = {"random": rng.uniform(0.0, 1.5e-3, p.n_segments),
             "leading_faces": np.where(p.region == REGION_LEADING, 1.0e-3, 0.05e-3),
             "one_segment": np.where(np.arange(p.n_segments) == 40, 3e-3, 0.0)}[field]
    v = depth * L * SLICE
    total = 0.0
    q = p
    for _ in range(3):                                # accumulated over repeated steps as well
        vq = np.interp(np.arange(q.n_segments), np.arange(p.n_segments), v) if q.n_segments != p.n_segments else v
        s = evolve_profile(q, vq, SLICE, backing_radius_m=BACKING)
        total += vq.sum()
        q = s.profile
        assert polyline_problems(q.nodes_m) is None
    assert (q.area_m2() - p.area_m2()) * SLICE == pytest.approx(total, rel=VOLUME_TOL)


def test_backing_radius_is_never_passed():
    p = lab_profile()
    v = 30e-3 * seg_lengths(p) * SLICE * (p.region == REGION_SHELL)     # 30 mm: more than the 17.5 mm left
    s = evolve_profile(p, v, SLICE, backing_radius_m=BACKING)
    assert s.profile.max_radius_m() <= BACKING * (1 + 1e-12)            # round-off of the radial pull-back
    assert s.clipped_nodes > 0 and s.shortfall_area_m2 > 0
    # what was removed is the area actually added; the wear the backing stopped is the shortfall
    assert s.removed_area_m2 == pytest.approx(s.profile.area_m2() - p.area_m2(), rel=1e-12)
    assert s.removed_area_m2 + s.shortfall_area_m2 == pytest.approx(v.sum() / SLICE, rel=1e-12)
    assert polyline_problems(s.profile.nodes_m) is None


@st.composite
def wear_fields(draw):
    """Parameters of a non-negative wear field: smooth part, white noise, and a few spikes."""
    return dict(seed=draw(st.integers(0, 2 ** 31 - 1)),
                smooth_mm=draw(st.floats(0.0, 1.0)), noise_mm=draw(st.floats(0.0, 1.5)),
                spikes=draw(st.integers(0, 5)), spike_mm=draw(st.floats(0.0, 4.0)),
                waves=draw(st.integers(1, 12)))


def make_field(p, f, rng):
    m = p.n_segments
    theta = np.arctan2(*p.nodes_m[:, ::-1].T)
    depth = f["smooth_mm"] * (1 + np.sin(f["waves"] * theta + rng.uniform(0, 6.3)))
    depth = depth + f["noise_mm"] * rng.uniform(0.0, 1.0, m)
    depth[rng.integers(0, m, f["spikes"])] += f["spike_mm"]
    return 1e-3 * depth * seg_lengths(p) * SLICE


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(wear_fields())
def test_random_wear_never_breaks_the_polyline(f):
    p0 = lab_profile()
    rng = np.random.default_rng(f["seed"])
    p, total = p0, 0.0
    for _ in range(4):
        v = make_field(p, f, rng)
        s = evolve_profile(p, v, SLICE, backing_radius_m=BACKING, min_segment_m=0.3 * 2.626e-3,
                           max_segment_m=1.5 * 2.626e-3)
        total += s.removed_area_m2
        p = s.profile
        assert polyline_problems(p.nodes_m) is None               # simple, CCW, no repeated nodes
        assert p.area_m2() > 0
        assert p.max_radius_m() <= BACKING * (1 + 1e-12)
        assert len(p.region) == len(p.lifter) == p.n_segments
    assert p.area_m2() - p0.area_m2() == pytest.approx(total, rel=1e-9)   # removed areas add up


def test_lifter_height_falls_as_its_top_wears():
    p = lab_profile()
    g0 = lifter_geometry(p)
    assert np.allclose(g0.height_m, 0.02, atol=1e-12)              # the generated height h
    heights = [g0.height_m[0]]
    q = p
    for _ in range(6):
        v = np.where((q.region == REGION_TOP) & (q.lifter == 0), 1e-3, 0.0) * seg_lengths(q) * SLICE
        q = evolve_profile(q, v, SLICE, min_segment_m=0.3 * 2.626e-3, max_segment_m=1.5 * 2.626e-3).profile
        g = lifter_geometry(q)
        heights.append(g.height_m[0])
        assert np.allclose(g.height_m[1:], 0.02, atol=1e-12)        # untouched lifters keep their height
    assert np.all(np.diff(heights) < 0), heights
    assert heights[-1] < 0.02 - 3e-3


def test_face_angle_measured_from_a_generated_lifter():
    h, b, alpha = 0.02, 0.012, 10.0
    t = lifter_top_width_m(R, b, h, alpha)
    g = lifter_geometry(lifter_profile(R, 6, h, b, t, 0.0, 360))
    # the faces lifter_profile builds run from the base corners (at R - s along the centre line, s the
    # sagitta of the base chord) to the top at R - h: radial extent h - s, so their angle is
    # atan((b - t) / 2 / (h - s)), which lifter_top_width_m makes the requested 10 deg
    s = R - math.sqrt(R * R - b * b / 4)
    built = math.degrees(math.atan(0.5 * (b - t) / (h - s)))
    assert built == pytest.approx(alpha, abs=1e-9)
    # the same trigonometry on the built nodes: equal to round-off
    assert np.allclose(g.leading_face_angle_deg, built, atol=1e-9)
    assert np.allclose(g.trailing_face_angle_deg, built, atol=1e-9)
    assert g.mean_face_angle_deg == pytest.approx(built, abs=1e-9) and g.mean_height_m == pytest.approx(h, abs=1e-12)


def test_worn_fraction():
    p = lab_profile()
    assert worn_fraction(p, p, BACKING) == 0.0
    v = 2e-3 * seg_lengths(p) * SLICE
    q = evolve_profile(p, v, SLICE, backing_radius_m=BACKING).profile
    assert worn_fraction(p, q, BACKING) == pytest.approx(v.sum() / SLICE / wearable_area_m2(p, BACKING), rel=1e-9)
    assert 0.0 < worn_fraction(p, q, BACKING) < 1.0


def test_csv_and_png(tmp_path):
    import pandas as pd

    p = lab_profile()
    q = evolve_profile(p, 1e-3 * seg_lengths(p) * SLICE, SLICE).profile
    save_profile_csv(q, tmp_path / "worn.csv")
    d = pd.read_csv(tmp_path / "worn.csv")
    assert np.allclose(d[["x_m", "y_m"]].to_numpy(), q.nodes_m) and np.array_equal(d["region"], q.region)
    plot_profiles_png(tmp_path / "p.png", p, [q], labels=["1 mm"], backing_radius_m=BACKING, title="lab mill")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_inputs_refused():
    p = lab_profile()
    v = np.zeros(p.n_segments)
    with pytest.raises(InputError, match="one value per segment"):
        evolve_profile(p, v[:-1], SLICE)
    bad = v.copy()
    bad[3] = -1e-9
    with pytest.raises(InputError):
        evolve_profile(p, bad, SLICE)
    with pytest.raises(InputError):
        evolve_profile(p, v, 0.0)
    with pytest.raises(InputError):
        evolve_profile(p, v, SLICE, backing_radius_m=0.1)          # inside the shell
    assert evolve_profile(p, v, SLICE).profile is p                # no wear, no change


def rail_profile():
    """A 1 m drum with 8 rail lifters 100 mm high, 14 deg faces (the seed 004 shape at a smaller scale)."""
    radius, h, b, alpha = 1.0, 0.10, 0.20, 14.0
    return lifter_profile(radius, 8, h, b, lifter_top_width_m(radius, b, h, alpha), 0.0, 360), h, alpha


def _face_chord(profile, lifter, region):
    face = np.flatnonzero((profile.lifter == lifter) & (profile.region == region))
    nxt = np.roll(profile.nodes_m, -1, axis=0)
    return nxt[face[-1]] - profile.nodes_m[face[0]]


def _angle_between_deg(u, v):
    return math.degrees(math.acos(min(1.0, abs(float(u @ v)) / (np.hypot(*u) * np.hypot(*v)))))


def test_a_worn_face_moves_back_parallel_to_itself():
    # The leading face worn by a uniform 30 mm, its neighbours (top, shell) not worn: the exact offset moves
    # the face back parallel to itself and leaves the top at its radius. The scheme puts each corner node
    # where its two offset segments meet, which is that exact offset; 0.05 deg covers the small area changes
    # of remeshing. (Moving the corner nodes by the mean depth of their two segments, as before, tilted the
    # face: 20.8 instead of 14.0 deg in the seed 004 geometry, benchmarks/profile_shape.md.) The height
    # tolerance, 0.5 mm: the base corner slides along the line of the shell chord next to it, slightly
    # outside the circle the tagged height reading takes its base radius from.
    p, h, alpha = rail_profile()
    sel = (p.region == REGION_LEADING) & (p.lifter == 0)
    q = evolve_profile(p, np.where(sel, 0.03, 0.0) * seg_lengths(p) * SLICE, SLICE).profile
    assert _angle_between_deg(_face_chord(p, 0, REGION_LEADING), _face_chord(q, 0, REGION_LEADING)) < 0.05
    assert _angle_between_deg(_face_chord(p, 0, REGION_TRAILING), _face_chord(q, 0, REGION_TRAILING)) < 1e-9
    g = lifter_geometry(q, 8)
    assert g.height_m[0] == pytest.approx(h, abs=5e-4)
    assert np.allclose(g.height_m[1:], h, atol=1e-9)                 # the other lifters are untouched


def test_a_worn_top_moves_down_parallel_to_itself():
    # The top (width t, straight) worn by the area of a 30 mm depth with unworn faces: the exact offset moves
    # it down by d' where the faces widen it, d' t + d'^2 tan(alpha) = 0.03 t, and leaves both faces at
    # alpha. Tolerances: 0.05 deg and 0.1 mm, the remeshing's small area changes.
    p, h, alpha = rail_profile()
    sel = (p.region == REGION_TOP) & (p.lifter == 0)
    q = evolve_profile(p, np.where(sel, 0.03, 0.0) * seg_lengths(p) * SLICE, SLICE).profile
    t = float(seg_lengths(p)[sel].sum())
    ta = math.tan(math.radians(alpha))
    d = (-t + math.sqrt(t * t + 4.0 * ta * 0.03 * t)) / (2.0 * ta)
    g = lifter_geometry(q, 8)
    assert g.leading_face_angle_deg[0] == pytest.approx(alpha, abs=0.05)
    assert g.trailing_face_angle_deg[0] == pytest.approx(alpha, abs=0.05)
    assert g.height_m[0] == pytest.approx(lifter_geometry(p, 8).height_m[0] - d, abs=1e-4)


def test_face_angle_read_from_the_shape_not_the_tags():
    # The same generated lifter with the two top segments next to its leading corner re-tagged as leading
    # face (as the segments of a worn, rounded corner keep the tag they were built with, the other way
    # round): the shape is unchanged, so the reading is too, the built 14 deg to round-off. A chord between
    # the first and last segments tagged leading face would run onto the top (31 deg here).
    p, h, alpha = rail_profile()
    region = p.region.copy()
    top = np.flatnonzero((p.region == REGION_TOP) & (p.lifter == 0))
    region[top[-2:]] = REGION_LEADING
    from milltwin.dem.liner import LinerProfile

    g = lifter_geometry(LinerProfile(p.nodes_m, region, p.lifter), 8)
    assert g.leading_face_angle_deg[0] == pytest.approx(alpha, abs=1e-9)
    assert g.height_m[0] == pytest.approx(h, abs=1e-9)
