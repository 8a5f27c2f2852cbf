"""Liner polylines: lifter geometry, region tags, CSV round trip, and refusal of invalid polylines."""
import math

import numpy as np
import pytest

from milltwin.dem.case import MillCase
from milltwin.millbase.errors import InputError
from milltwin.dem.liner import (REGION_LEADING, REGION_SHELL, REGION_TOP, REGION_TRAILING, classify_regions,
                       lifter_profile, lifter_top_width_m)


def test_lifter_profile_geometry():
    R, h, b = 0.1525, 0.020, 0.010
    p = lifter_profile(R, 6, h, b, b, 30.0, 360)
    assert p.min_radius_m() == pytest.approx(R - h, abs=1e-12)       # flat top on the centre line at R - h
    assert p.max_radius_m() == pytest.approx(R, abs=1e-12)
    # enclosed area = circle minus six lifters: a b x (h - s) rectangle from the base chord to the top plus
    # the circular segment between chord and arc (~2/3 b s), s the base chord's sagitta; the shell arcs are
    # 1-degree chords, whose segments (R^2/2 (dphi - sin dphi) each) are missing from the polygon too
    sag = R - math.sqrt(R * R - b * b / 4)
    half = math.asin(b / (2 * R))
    cap = R * R * (half - math.sin(half) * math.cos(half))
    arc_phi = 2 * math.pi - 6 * 2 * half
    chord_loss = 0.5 * R * R * (math.radians(1.0) - math.sin(math.radians(1.0))) * arc_phi / math.radians(1.0)
    expected = math.pi * R * R - 6 * (b * (h - sag) + cap) - chord_loss
    assert p.area_m2() == pytest.approx(expected, rel=1e-5)     # the shell chords between lifters are not exactly 1 deg
    counts = {reg: int(np.sum(p.region == reg)) for reg in (REGION_SHELL, REGION_LEADING, REGION_TOP, REGION_TRAILING)}
    assert all(v > 0 for v in counts.values())
    assert set(np.unique(p.lifter[p.region != REGION_SHELL])) == set(range(6))
    # the leading face of a CCW drum faces the direction of rotation: its normal has a +theta component
    a, bb, n, _ = p.segments()
    mid = 0.5 * (a + bb)
    et = np.column_stack((-mid[:, 1], mid[:, 0])) / np.hypot(mid[:, 0], mid[:, 1])[:, None]
    assert np.all((n * et).sum(1)[p.region == REGION_LEADING] > 0.99)
    assert np.all((n * et).sum(1)[p.region == REGION_TRAILING] < -0.99)


def test_face_angle_top_width():
    # 14 deg faces (seed 004) on a 0.25 m base, 0.152 m high in a 4.74 m radius drum
    t = lifter_top_width_m(4.74, 0.25, 0.152, 14.0)
    p = lifter_profile(4.74, 60, 0.152, 0.25, t, 0.0, 720)
    # the built face really leans at 14 deg from the lifter centre line (lifter 0 is centred on +x)
    a, bb, _, _ = p.segments()
    lead = (p.region == REGION_LEADING) & (p.lifter == 0)
    e = (bb - a)[lead].sum(axis=0)
    assert math.degrees(math.atan2(abs(e[1]), abs(e[0]))) == pytest.approx(14.0, abs=1e-9)


def test_geometric_classification_matches_generated_tags():
    p = lifter_profile(0.1525, 6, 0.02, 0.012, 0.008, 10.0, 360)
    region, lifter = classify_regions(p.nodes_m)
    assert np.array_equal(region, p.region)
    assert len(np.unique(lifter[lifter >= 0])) == 6


def _case_dict(csv):
    from dem_builders import case_dict

    d = case_dict()
    d["liner"] = {"material": "steel", "profile_csv": str(csv)}
    return d


def test_profile_csv_round_trip(tmp_path):
    p = lifter_profile(0.1, 6, 0.015, 0.012, 0.012, 0.0, 120)
    csv = tmp_path / "p.csv"
    p.to_csv(csv)
    case = MillCase.from_dict(_case_dict(csv))
    assert np.allclose(case.profile.nodes_m, p.nodes_m) and np.array_equal(case.profile.region, p.region)


@pytest.mark.parametrize("mangle,why", [
    (lambda xy: xy[::-1], "counter-clockwise"),
    (lambda xy: np.vstack((xy[:40], xy[60:61], xy[41:60], xy[40:41], xy[61:])), "crosses itself"),
    (lambda xy: xy * 1.5, "beyond the inside radius"),
])
def test_invalid_profile_csv_refused(tmp_path, mangle, why):
    p = lifter_profile(0.1, 6, 0.015, 0.012, 0.012, 0.0, 120)
    csv = tmp_path / "p.csv"
    xy = mangle(p.nodes_m.copy())
    np.savetxt(csv, xy, delimiter=",", header="x_m,y_m", comments="")
    with pytest.raises(InputError, match=why) as e:
        MillCase.from_dict(_case_dict(csv))
    assert e.value.field == "liner.profile_csv"
