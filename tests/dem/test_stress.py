"""Liner stress (dem.stress): the plane-strain FEM against analytic solutions, the DEM's liner loads against
the drum torque, and one liner section's stress history."""
import math

import numpy as np
import pytest

from milltwin.dem import _kernels as K
from milltwin.dem.stress import PlaneStrainSection, mesh_outline


def _arc(r, t0, t1, n):
    return [(r * math.cos(t), r * math.sin(t)) for t in np.linspace(t0, t1, n + 1)]


def test_thick_cylinder_under_internal_pressure_follows_lame():
    # a quarter of a cylinder a = 0.1, b = 0.2 m under p = 1 MPa, rollers on the symmetry planes: sigma_rr and
    # sigma_tt of Lame (A (1 -+ b^2 / r^2), A = p a^2 / (b^2 - a^2)) at every element centroid, within 1 %
    # of the largest (measured 0.1 % with quadratic triangles of 5 mm)
    a, b, p = 0.1, 0.2, 1e6
    curves = [("x_axis", [(b, 0.0), (a, 0.0)]), ("inner", _arc(a, 0.0, math.pi / 2, 40)),
              ("y_axis", [(0.0, a), (0.0, b)]), ("outer", _arc(b, math.pi / 2, 0.0, 40))]
    pts, tri, edges = mesh_outline(curves, 0.005)
    sec = PlaneStrainSection(pts, tri, edges, 2e11, 0.3, {"x_axis": "y", "y_axis": "x"}, {"p": ("inner", "normal")})
    s = sec.stress([p])
    c = sec.centroids
    r, th = np.hypot(c[:, 0], c[:, 1]), np.arctan2(c[:, 1], c[:, 0])
    cs, sn = np.cos(th), np.sin(th)
    srr = s[0] * cs ** 2 + s[1] * sn ** 2 + 2 * s[2] * sn * cs
    stt = s[0] * sn ** 2 + s[1] * cs ** 2 - 2 * s[2] * sn * cs
    A = p * a * a / (b * b - a * a)
    assert np.max(np.abs(stt - A * (1 + b * b / r ** 2))) < 0.01 * A * (1 + b * b / a ** 2)
    assert np.max(np.abs(srr - A * (1 - b * b / r ** 2))) < 0.01 * p
    # plane strain: sigma_zz = nu (sigma_rr + sigma_tt) = 2 nu A
    assert np.allclose(s[3], 0.3 * 2 * A, rtol=0.01)


def test_cantilever_bending_stress_follows_beam_theory_at_mid_span():
    # a 1 m x 0.1 m bar clamped at x = 0, a shear load P (per unit thickness) on its free end: away from both
    # ends (Saint-Venant), sigma_xx = M y / I with M = P (L - x), I = h^3 / 12, within 1 % of the largest
    L, h, P = 1.0, 0.1, 1e4
    curves = [("bottom", [(0.0, -h / 2), (L, -h / 2)]), ("end", [(L, -h / 2), (L, h / 2)]),
              ("top", [(L, h / 2), (0.0, h / 2)]), ("clamp", [(0.0, h / 2), (0.0, -h / 2)])]
    pts, tri, edges = mesh_outline(curves, 0.01)
    sec = PlaneStrainSection(pts, tri, edges, 2e11, 0.3, {"clamp": "fixed"}, {"shear": ("end", (0.0, -1.0))})
    s = sec.stress([P / h])
    c = sec.centroids
    mid = np.abs(c[:, 0] - 0.5 * L) < 0.1
    exact = P * (L - c[mid, 0]) * c[mid, 1] / (h ** 3 / 12)        # a downward end load: tension on top
    assert np.max(np.abs(s[0][mid] - exact)) < 0.01 * np.max(np.abs(exact))


def test_a_point_load_on_a_half_plane_follows_flamant():
    # a half-disc of radius 1 m under P = 1e5 N/m on a 10 mm patch at the origin, its arc loaded with Flamant's
    # exact radial traction sigma_rr = -2 P cos(t) / (pi r) (t from the load's direction), a short piece of the
    # arc's bottom fixed (it carries only the discretisation's residual): sigma_rr between 0.15 and 0.35 m
    # from the load and within 60° of its line, within 1 % (measured 0.12 % with 20 mm quadratic triangles)
    Rd, w, P = 1.0, 0.01, 1e5
    arc = _arc(Rd, -math.pi, 0.0, 180)
    curves = [("surf_r", [(Rd, 0.0), (w / 2, 0.0)]), ("patch", [(w / 2, 0.0), (-w / 2, 0.0)]),
              ("surf_l", [(-w / 2, 0.0), (-Rd, 0.0)]), ("arc_l", arc[:91]), ("bottom", arc[90:92]), ("arc_r", arc[91:])]

    def flamant(x, n):
        r = np.hypot(x[0], x[1])
        srr = -2 * P * (-x[1] / r) / (math.pi * r)
        return srr * x[0] / r, srr * x[1] / r

    loads = {"patch": ("patch", "normal"), "arc_l": ("arc_l", flamant), "arc_r": ("arc_r", flamant),
             "bottom": ("bottom", flamant)}
    pts, tri, edges = mesh_outline(curves, 0.02)
    sec = PlaneStrainSection(pts, tri, edges, 2e11, 0.3, {"bottom": "fixed"}, loads)
    s = sec.stress([P / w, 1.0, 1.0, 1.0])
    c = sec.centroids
    r, th = np.hypot(c[:, 0], c[:, 1]), np.arctan2(c[:, 1], c[:, 0])
    srr = s[0] * np.cos(th) ** 2 + s[1] * np.sin(th) ** 2 + 2 * s[2] * np.sin(th) * np.cos(th)
    tp = th + math.pi / 2
    exact = -2 * P * np.cos(tp) / (math.pi * r)
    sel = (r > 0.15) & (r < 0.35) & (np.abs(tp) < math.radians(60))
    assert sel.sum() > 500
    assert np.max(np.abs(srr[sel] - exact[sel]) / np.abs(exact[sel])) < 0.01


def test_the_liner_loads_carry_the_drums_torque(builders):
    # the normal and tangential mean forces recorded per liner segment, applied at the segments' mid-points,
    # give the torque the drive supplies over the same window (the contact points lie on the segments; a
    # corner contact is filed under its segment's end, so 3 % is allowed)
    from milltwin.dem import MillCase
    from milltwin.dem.simulation import Simulation
    from milltwin.dem.stress import record_section_loads

    case = MillCase.from_dict(builders.case_dict())
    sim = Simulation(case, record_loads=True)
    sim.run(int(0.2 / sim.dt), 0.0)
    sim.run(int(0.5 * 2 * math.pi / case.speed_rad_s / sim.dt), case.speed_rad_s)
    a, b, nrm, _ = sim.profile.segments()
    allseg = np.arange(sim.profile.n_segments)
    sim.state[K.S_TORQUE_SUM] = 0.0
    loads = record_section_loads(sim, allseg, revolutions=0.25, every_deg=5.0)
    steps = len(loads["angle_rad"]) * int(round(math.radians(5.0) / (case.speed_rad_s * sim.dt)))
    torque = sim.state[K.S_TORQUE_SUM] / steps
    e = np.column_stack([nrm[:, 1], -nrm[:, 0]])
    mid = 0.5 * (a + b)
    N, T = loads["normal_N"].mean(axis=0), loads["tangential_N"].mean(axis=0)
    F = -N[:, None] * nrm + T[:, None] * e                          # force on the liner, drum frame
    # the drive's torque balances the charge's torque on the liner: minus (r x F_on_liner)_z
    est = -np.sum(mid[:, 0] * F[:, 1] - mid[:, 1] * F[:, 0])
    assert est == pytest.approx(torque, rel=0.03)


def test_a_liner_sections_stress_through_a_revolution(builders, tmp_path):
    from milltwin.dem import MillCase
    from milltwin.dem.simulation import Simulation
    from milltwin.dem.stress import liner_section, record_section_loads, stress_history, write_section_vtu

    case = MillCase.from_dict(builders.case_dict())
    sec, segs = liner_section(case, lifter=0)
    # the section spans three lifter pitches of the surface (the default: the one read and its neighbours):
    # its segments' lengths add up to the polyline's length over 180° of the drum (6 lifters), the middle
    # pitch holds a third of the section's area, and every load has a finite unit solution
    a, b, _, length = case.profile.segments()
    assert np.isfinite(sec.unit_stress).all() and len(segs) >= 15
    assert sec.segment_length_in.sum() == pytest.approx(3 * length.sum() / 6, rel=0.02)
    assert sec.areas[sec.core].sum() == pytest.approx(sec.areas.sum() / 3, rel=0.03)
    one, _ = liner_section(case, lifter=0, pitches=1)
    assert one.segment_length_in.sum() == pytest.approx(length.sum() / 6, rel=0.02) and one.core.all()
    sim = Simulation(case, record_loads=True)
    sim.run(int(0.2 / sim.dt), 0.0)
    sim.run(int(0.5 * 2 * math.pi / case.speed_rad_s / sim.dt), case.speed_rad_s)
    loads = record_section_loads(sim, segs, revolutions=1.0, every_deg=4.0)
    h = stress_history(sec, loads, case.slice_length_m, sec.centre_angle_rad, fatigue_strength_Pa=900e6,
                       basquin_exponent=-0.09)
    assert h["max_von_mises_Pa"].shape == (90,)
    # the liner is loaded while it carries the charge (from the toe to the shoulder) and free in the air:
    # its largest stress comes in the lower half of the mill, and the top quarter is almost unloaded
    pos = h["position_deg"]
    top = (pos > 135) & (pos < 225)
    assert h["max_von_mises_Pa"][top].max() < 0.1 * h["max_von_mises_Pa"].max()
    assert len(h["peaks"]) == 2 and h["damage_per_revolution"] > 0.0
    assert all(sec.core[p["element"]] for p in h["peaks"])          # read on the middle pitch
    write_section_vtu(tmp_path / "s.vtu", sec, h["stress"][h["peaks"][0]["instant"]])
    import meshio

    assert "von_mises_Pa" in meshio.read(tmp_path / "s.vtu").cell_data


SMALL_MILL = """
name = "small"
[mill]
inside_diameter_m = 0.2
slice_length_m = 0.06
full_length_m = 0.06
[speed]
fraction_critical = 0.6
[liner]
material = "steel"
shell_segments = 120
[liner.lifters]
count = 6
height_m = 0.015
base_width_m = 0.012
top_width_m = 0.012
[[charge]]
name = "b"
kind = "ball"
material = "steel"
diameter_m = 0.012
filling_fraction = 0.3
[materials.steel]
density_kg_m3 = 7800.0
youngs_modulus_Pa = 1e8
poisson_ratio = 0.28
[[contact.pair]]
materials = ["steel", "steel"]
restitution = 0.5
sliding_friction = 0.3
[numerics]
settle_s = 0.2
spin_up_revolutions = 0.5
measure_revolutions = 0.5
[stress]
fatigue_strength_Pa = 9.0e8
basquin_exponent = -0.09
"""


def test_milltwin_dem_stress_writes_its_history_and_peaks(tmp_path, capsys):
    import json

    from milltwin.twin.cli import main

    case = tmp_path / "mill.toml"
    case.write_text(SMALL_MILL)
    rc = main(["dem", "stress", str(case), "--out", str(tmp_path / "s"), "--revolutions", "0.5", "--every-deg", "6",
               "--quiet"])
    assert rc == 0
    s = json.loads((tmp_path / "s" / "stress.json").read_text())
    assert len(s["peaks"]) == 2 and s["damage_per_revolution"] > 0
    assert (tmp_path / "s" / "peak_1.vtu").exists() and (tmp_path / "s" / "stress_history.png").exists()
    assert main(["dem", "stress", str(case), "--out", str(tmp_path / "t"), "--lifter", "9"]) == 2
    assert "--lifter" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_MILL.replace("basquin_exponent = -0.09", "basquin_exponent = 0.09"))
    assert main(["dem", "stress", str(bad), "--out", str(tmp_path / "u")]) == 2
    assert "stress.basquin_exponent" in capsys.readouterr().err


def test_a_wear_campaign_with_a_stress_model_reports_peak_stress_per_step(tmp_path):
    from milltwin.dem import MillCase
    from milltwin.dem.campaign import wear_campaign

    case = tmp_path / "mill.toml"
    case.write_text(SMALL_MILL + "\n[wear]\narchard_k_m3_per_J = 3e-6\n")
    table = wear_campaign(MillCase.from_toml(case), 0.2, 1, tmp_path / "camp")
    # seed 000's bidirectional coupling: each step's worn profile re-meshed and its stress recomputed
    assert list(table["step"]) == [0, 1]
    assert np.all(table["peak_von_mises_Pa"] > 0) and np.all(table["fatigue_damage_per_revolution"] > 0)
    # a sweep on this campaign carries its stresses into the table's provenance, by liner state
    from milltwin.dem.sweep import read_campaign_stress

    rows = read_campaign_stress(tmp_path / "camp")
    assert [r["liner_state"] for r in rows] == [round(float(w), 4) for w in table["worn_fraction"]]
    assert [r["peak_von_mises_Pa"] for r in rows] == list(table["peak_von_mises_Pa"])


def test_neighbour_loads_shift_the_recorded_pitch_by_one_pitch_of_rotation():
    """A pitch one ahead in the direction of rotation carries at drum angle theta what the recorded pitch
    carried at theta + pitch (steady state); the recorded revolution read as periodic and interpolated
    linearly: a load linear in cos/sin of the angle is reproduced to the interpolation's error."""
    from milltwin.dem.stress import neighbour_loads

    th = np.radians(np.arange(0.0, 360.0, 2.0)) + 0.3
    f = lambda t: 10.0 + np.cos(t) + 0.5 * np.sin(2 * t)                       # noqa: E731
    rec = np.array([30, 31, 0, 1, 2])                     # a pitch of 4 segments (n_segments 32), wrapping
    loads = {"angle_rad": th, "interval_s": 0.1, "normal_N": np.column_stack([f(th) + k for k in range(5)]),
             "tangential_N": np.zeros((len(th), 5))}
    pitch = 2 * math.pi / 8
    out = neighbour_loads(loads, rec, [26, 27, 30, 2, 5, 6], 4, 32, pitch)
    N = out["normal_N"]
    assert np.array_equal(N[:, 2], loads["normal_N"][:, 0]) and np.array_equal(N[:, 3], loads["normal_N"][:, 4])
    # 5 = 1 + 4: one pitch ahead of recorded segment 1 (column 3); 6 = 2 + 4 (column 4); 26, 27 = 30, 31 - 4
    for col, k, p in ((4, 3, 1), (5, 4, 1), (0, 0, -1), (1, 1, -1)):
        assert np.max(np.abs(N[:, col] - (f(th + p * pitch) + k))) < 2e-3      # 2° linear interpolation of cos
    back = neighbour_loads(loads, rec, [5], 4, 32, pitch, direction=-1.0)["normal_N"][:, 0]
    assert np.max(np.abs(back - (f(th - pitch) + 3))) < 2e-3                     # turning the other way


def test_a_plate_held_at_its_bolts_is_softer_than_one_seated_on_the_shell(builders):
    """The same section and loads: a seated plate (its whole back face fixed) under a uniform pressure p is
    in compression, von Mises (1 - 2 nu) / (1 - nu) p = 0.57 p away from the lifter root's corner, which
    raises the element peak (measured 1.7 p): below 3 p. Held only at two bolt patches, the rest of its back
    face free, the plate bends between them, and bending stresses grow as p (span / thickness)^2 with a span
    of several plate thicknesses: above 10 x the seated peak (measured 73 x). The patches are where the
    case puts them."""
    from dataclasses import replace

    from milltwin.dem import MillCase
    from milltwin.dem.case import StressSettings
    from milltwin.dem.stress import liner_section, von_mises

    case = MillCase.from_dict(builders.case_dict())
    seated = replace(case, stress=StressSettings(pitches=1))
    bolted = replace(case, stress=StressSettings(pitches=1, support="bolts", bolt_offsets_deg=(-12.0, 12.0),
                                                 bolt_width_m=0.004))
    a, segs = liner_section(seated, lifter=0)
    b, segs_b = liner_section(bolted, lifter=0)
    assert list(segs) == list(segs_b) and "bolt" in b.facets and "bolt" not in a.facets
    # the bolt patches' facets lie on the backing arc, at +-12 deg from the lifter's centre
    pts = b.points[np.unique(b.edges["bolt"])]
    ang = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]) - a.centre_angle_rad)
    ang = (ang + 180) % 360 - 180
    assert set(np.round(np.abs(ang)).astype(int)) <= {11, 12, 13} and (ang > 0).any() and (ang < 0).any()
    f = np.zeros(len(a.load_names))
    f[[a.load_names.index(f"N{s}") for s in segs]] = 1e5          # a uniform pressure of 0.1 MPa on the pitch
    fb = np.zeros(len(b.load_names))
    fb[[b.load_names.index(f"N{s}") for s in segs]] = 1e5
    va, vb = von_mises(a.stress(f)).max(), von_mises(b.stress(fb)).max()
    assert 0 < va < 3 * 1e5 and vb > 10 * va
