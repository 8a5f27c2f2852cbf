"""Re-meshing worn closed meshes through a level set (dem.remesh): exact worn volume, the analytic offset of a
box, a part worn through at one end, and the screw flight's fold that the node-moving scheme stops at."""
import math

import numpy as np
import pytest

from milltwin.dem.mesh import check_mesh, make_mesh, worn_mesh
from milltwin.dem.remesh import level_set_worn_mesh, pseudonormals
from milltwin.millbase.errors import InputError, SimulationError


def _box(a, b, c, subdivisions=2):
    import trimesh

    m = trimesh.creation.box(extents=(a, b, c))
    for _ in range(subdivisions):
        m = m.subdivide()
    return make_mesh("plate", np.asarray(m.vertices), np.asarray(m.faces), "steel", closed=True)


def test_pseudonormals_of_a_box_point_out_of_its_faces_edges_and_corners():
    m = _box(2.0, 2.0, 2.0, subdivisions=0)
    fn, edge_pn, vert_pn = pseudonormals(m.vertices_m, m.triangles.astype(np.int64))
    # every corner of the cube: its angle-weighted pseudonormal is along the diagonal (three faces, each
    # with pi / 2 of angle there) - exactly, whatever the triangulation of the faces
    d = vert_pn / np.linalg.norm(vert_pn, axis=1)[:, None]
    assert np.allclose(d, m.vertices_m / np.linalg.norm(m.vertices_m, axis=1)[:, None], atol=1e-12)
    # an edge of a cube's face diagonal joins two coplanar triangles: its pseudonormal is the face's normal
    c = m.corners().mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", fn, c) > 0)                     # outward
    assert np.all(np.einsum("tkj,tj->tk", edge_pn, fn) > 0)


def test_uniform_wear_of_a_box_gives_the_inner_box():
    a, c, d = 0.04, 0.012, 0.002
    m = _box(a, a, c)
    v0 = m.enclosed_volume_m3()
    w = d * m.areas_m2()                        # a uniform 2 mm by area: more than the inner box's loss
    info = {}
    new = level_set_worn_mesh(m, w, spacing_m=0.0005, edge_m=0.002, info=info)
    # the enclosed volume falls by exactly the worn volume (secant steps, then a uniform offset)
    assert new.enclosed_volume_m3() == pytest.approx(v0 - w.sum(), rel=1e-9)
    check_mesh(new.vertices_m, new.triangles, "re-meshed box", closed=True)
    # the exact answer: the inner box of the depth d' that removes that volume, (a - 2d')^2 (c - 2d') = V - W
    from scipy.optimize import brentq

    dd = brentq(lambda x: (a - 2 * x) ** 2 * (c - 2 * x) - (v0 - w.sum()), 0.0, c / 2)
    v = new.vertices_m
    top = v[(np.abs(v[:, 0]) < 0.01) & (np.abs(v[:, 1]) < 0.01) & (v[:, 2] > 0)]
    side = v[(np.abs(v[:, 1]) < 0.01) & (np.abs(v[:, 2]) < 0.002) & (v[:, 0] > 0)]
    assert len(top) and len(side)
    # faces within half a grid spacing of the inner box's (the level set resolves the surface to about h;
    # the rounded edges it leaves are paid for by the volume correction, measured 0.012 mm here)
    assert np.all(np.abs(top[:, 2] - (c / 2 - dd)) < 0.00025)
    assert np.all(np.abs(side[:, 0] - (a / 2 - dd)) < 0.00025)
    assert info["spacing_m"] == 0.0005 and info["deviation_m"][2] < 0.0005


def test_the_wear_booked_to_a_tiny_triangle_is_spread_over_the_surface_the_mesh_resolves():
    # the box of the test above with a tiny triangle (1 um across) inside one of its top faces, ringed by
    # six slivers: as on a re-meshed surface, where the DEM books a contact's wear to the triangle it
    # touches whatever its area. That triangle gets 1 % of a uniform 2 mm of wear, 11 mm^3: as a depth on
    # its own area, 10^7 m
    a, c, d = 0.04, 0.012, 0.002
    m = _box(a, a, c)
    v, t = m.vertices_m, m.triangles.astype(np.int64)
    top = np.nonzero(v[t].mean(axis=1)[:, 2] > c / 2 - 1e-9)[0][0]
    m0_area = m.areas_m2()[top]
    ia, ib, ic = t[top]
    cen = v[[ia, ib, ic]].mean(axis=0)
    inner = cen + 1e-6 * (v[[ia, ib, ic]] - cen) / np.linalg.norm(v[[ia, ib, ic]] - cen, axis=1)[:, None]
    ip, iq, ir = len(v), len(v) + 1, len(v) + 2
    ring = [[ia, ib, iq], [ia, iq, ip], [ib, ic, ir], [ib, ir, iq], [ic, ia, ip], [ic, ip, ir], [ip, iq, ir]]
    t2 = np.vstack([np.delete(t, top, axis=0), ring])
    m = make_mesh("plate", np.vstack([v, inner]), t2, "steel", closed=True)
    w = d * m.areas_m2()
    w[-1] += 0.01 * w.sum()
    info = {}
    new = level_set_worn_mesh(m, w, spacing_m=0.0005, edge_m=0.002, info=info)
    assert new.enclosed_volume_m3() == pytest.approx(m.enclosed_volume_m3() - w.sum(), rel=1e-9)
    # the inner box, as above (its depth dd more than d: the uniform d x area is more than the inner box
    # loses at its edges), with a dent under the tiny triangle: the extra 1 % spread over the
    # NEAREST_TRIANGLES triangles about it, which cover at least the 10 mm face triangle it lies in, as a
    # depth that falls linearly from the tiny triangle's vertices (a cone holds a third of its height x
    # its base): so the dent is less than 3 x the extra volume over that triangle's area, 6 mm. Without
    # the spread the depth of 10^7 m wore away the whole box.
    from scipy.optimize import brentq

    dd = brentq(lambda x: (a - 2 * x) ** 2 * (c - 2 * x) - (m.enclosed_volume_m3() - w.sum()), 0.0, c / 2)
    vn = new.vertices_m
    top_v = vn[(np.abs(vn[:, 0]) < 0.015) & (np.abs(vn[:, 1]) < 0.015) & (vn[:, 2] > 0)]
    dent = c / 2 - dd - top_v[:, 2]
    assert 0.0 < dent.max() < 3.0 * 0.01 * w.sum() / m0_area
    # the dent is there, not elsewhere: the deepest point within one triangle (10 mm) of the tiny one,
    # and the top face beyond two triangles from it within half a grid cell of the inner box's
    deepest = top_v[np.argmax(dent), :2]
    assert np.linalg.norm(deepest - cen[:2]) < 0.010
    far = np.linalg.norm(top_v[:, :2] - cen[:2], axis=1) > 0.02
    assert far.sum() > 10 and np.all(np.abs(dent[far]) < 0.00025)


def test_a_plate_worn_through_at_one_end_loses_that_end():
    # 40 x 20 x 6 mm; the top and bottom faces beyond x = 12 mm lose 4 mm each, more than the 3 mm
    # half-thickness; the end face at x = 20 mm takes no wear
    m = _box(0.04, 0.02, 0.006)
    cen = m.corners().mean(axis=1)
    worn = (cen[:, 0] > 0.012) & (np.abs(cen[:, 2]) > 0.0029)
    w = np.where(worn, 0.004, 0.0) * m.areas_m2()
    with pytest.raises(SimulationError, match="folded"):
        worn_mesh(m, w)                           # the node-moving scheme cannot follow this
    new = level_set_worn_mesh(m, w, spacing_m=0.0004, edge_m=0.0015)
    check_mesh(new.vertices_m, new.triangles, "re-meshed plate", closed=True)
    assert new.enclosed_volume_m3() == pytest.approx(m.enclosed_volume_m3() - w.sum(), rel=1e-9)
    # only wear through the thickness can pull the unworn end face back from x = 20 mm: to where the
    # depth, blended linearly between the vertices 10 mm apart (about 2 mm at x = 10, 4 mm at 20), passes
    # the half-thickness, near x = 15 mm
    assert 0.012 < new.vertices_m[:, 0].max() < 0.018
    assert new.vertices_m[:, 0].min() < -0.0195              # the other end stays
    # the unworn end keeps its thickness: 6 mm to half a grid cell
    v = new.vertices_m
    far = v[v[:, 0] < -0.005]
    assert far[:, 2].max() == pytest.approx(0.003, abs=0.0002) and far[:, 2].min() == pytest.approx(-0.003, abs=0.0002)


def test_a_knife_edge_thinner_than_the_engine_resolves_is_trimmed_off():
    # a wedge plate, 40 x 20 mm, 12 mm thick at x = -20 mm tapering to 0.4 mm at x = +20 mm (faces 8.2
    # degrees off its mid-plane); its thin half (x > 0) loses 0.2 mm on every face, so that its tip
    # becomes a knife edge (thickness 11.6 mm x (20 mm - x) / 40 mm)
    a, b, c = 0.04, 0.02, 0.012
    m = _box(a, b, c, subdivisions=3)
    v = m.vertices_m.copy()
    v[:, 2] *= (0.012 - 0.0116 * (v[:, 0] + a / 2) / a) / c
    m = make_mesh("wedge", v, m.triangles, "steel", closed=True)
    cen = m.corners().mean(axis=1)
    w = np.where(cen[:, 0] > 0.0, 0.0002, 0.0) * m.areas_m2()
    with pytest.raises(SimulationError, match="folded"):
        worn_mesh(m, w)                                   # the 0.4 mm tip is worn through
    plain = level_set_worn_mesh(m, w, spacing_m=0.0004, edge_m=0.0015)
    info = {}
    t_min = 0.004
    new = level_set_worn_mesh(m, w, spacing_m=0.0004, edge_m=0.0015, info=info, min_thickness_m=t_min)
    check_mesh(new.vertices_m, new.triangles, "trimmed wedge", closed=True)
    # without the trim the knife edge reaches x = 20 mm, less what the grid (h = 0.4 mm) cannot resolve
    assert 0.0180 < plain.vertices_m[:, 0].max() < 0.0200
    # with it the plate ends sqrt(2) rho beyond the last centre of a ball of radius rho = t_min / 2 inside
    # it (where the thickness is t_min, x = 6.2 mm): at x = 9.0 mm on the mid-plane, 8.2 mm on the faces,
    # a blunt end 3.4 mm thick
    assert new.vertices_m[:, 0].max() == pytest.approx(0.0062 + math.sqrt(2.0) * t_min / 2, abs=0.0008)
    # (and half a grid cell more, which keeps the corners to the grid's resolution)
    v = new.vertices_m
    tip = v[v[:, 0] > 0.0075]
    assert 0.0028 < tip[:, 2].max() - tip[:, 2].min() < 0.0040
    # the trimmed volume is the wedge beyond, 20 mm x 11.6 mm x (20 - 8.2 mm)^2 / (2 x 40 mm) = 4.0e-7 m^3,
    # less the cap's lens (0.8 x 3.4 x 20 mm x 2 / 3 = 0.36e-7 m^3), to the grid's resolution; the
    # enclosed volume falls by it and by the worn volume, to round-off
    assert 3.2e-7 < info["trimmed_volume_m3"] < 4.3e-7
    assert new.enclosed_volume_m3() == pytest.approx(m.enclosed_volume_m3() - w.sum() - info["trimmed_volume_m3"],
                                                     rel=1e-9)
    # (the trimmed cells lie in the worn thin half, within its 6.2 mm thickness at x = 0)
    assert len(info["trimmed_z_m"]) > 0 and np.all(np.abs(info["trimmed_z_m"]) < 0.0031)
    # the square corners stay: of the thick end, unworn, and of the worn half (within sqrt(2) rho of a
    # ball's centre), to the grid's resolution; the opening itself would have left the worn edge
    # (sqrt(2) - 1) rho = 0.83 mm from its corner line
    v = new.vertices_m
    assert np.linalg.norm(v - np.array([-a / 2, -b / 2, c / 2]), axis=1).min() < 0.0006
    k = (v[:, 0] > 0.001) & (v[:, 0] < 0.003)
    z_top = 0.006 - 0.00029 * (v[k, 0] + a / 2) / 0.002 - 0.0002       # the worn top face there
    assert np.hypot(v[k, 1] - (-b / 2 + 0.0002), v[k, 2] - z_top).min() < 0.0004
    with pytest.raises(InputError, match="min_thickness_m"):
        level_set_worn_mesh(m, w, min_thickness_m=0.0)


def test_the_screw_flight_that_folds_is_re_meshed_with_its_volume():
    from milltwin.dem.mesh import screw

    flight, _ = screw("s", "steel", outer_diameter_m=0.33, shaft_diameter_m=0.08, pitch_m=0.165, turns=1.0,
                      flight_thickness_m=0.012, bottom_m=0.02, per_turn=24, radial=2)
    # wear concentrated on the leading end (seed 001 Fig. 20: the screw's bottom and edge; the campaign's
    # 10 % step took 13.7 mm off the 12 mm plate there): the first sixth of the turn, 8 mm off each face
    c = flight.corners().mean(axis=1)
    phi = np.mod(-np.arctan2(c[:, 1], c[:, 0]), 2 * math.pi)          # the flight winds to negative angles
    lead = phi < math.pi / 3
    w = np.where(lead, 0.008, 0.0005) * flight.areas_m2()
    with pytest.raises(SimulationError, match="folded"):
        worn_mesh(flight, w)
    info = {}
    new = level_set_worn_mesh(flight, w, spacing_m=0.002, edge_m=0.012, info=info)
    check_mesh(new.vertices_m, new.triangles, "re-meshed flight", closed=True)
    assert new.enclosed_volume_m3() == pytest.approx(flight.enclosed_volume_m3() - w.sum(), rel=1e-9)
    # the leading end is gone where 16 mm came off the 12 mm plate (at least its first half: the depth
    # blends linearly between vertices 15 degrees apart at the zone's edge); elsewhere the plate keeps its
    # faces, each 0.5 mm down
    cn = new.vertices_m
    phin = np.mod(-np.arctan2(cn[:, 1], cn[:, 0]), 2 * math.pi)
    r = np.hypot(cn[:, 0], cn[:, 1])
    assert phin[r > 0.06].min() > math.pi / 6
    mid = (phin > math.pi) & (phin < 1.5 * math.pi) & (r > 0.08) & (r < 0.12)
    zb = 0.02 + 0.165 * phin[mid] / (2 * math.pi)                       # the new flight's bottom face there
    # within half the 2 mm grid spacing of the worn faces (the level set resolves the surface to about h)
    assert np.all((cn[mid, 2] > zb + 0.0005 - 0.001) & (cn[mid, 2] < zb + 0.012 - 0.0005 + 0.001))
    assert info["triangles"] > 0 and info["level_set_triangles"] > info["triangles"]
    # a re-meshed surface has slivers (edges of micrometres); its default edge (and so the grid spacing of
    # its next re-meshing) comes from the 5th percentile of its edges, not the shortest (from which a
    # second re-meshing asked for 10^19 grid nodes)
    from milltwin.dem.remesh import remesh_edge_m

    e = new.vertices_m[np.concatenate([new.triangles[:, [0, 1]], new.triangles[:, [1, 2]], new.triangles[:, [2, 0]]])]
    shortest = np.linalg.norm(e[:, 0] - e[:, 1], axis=1).min()
    assert remesh_edge_m(new) / 6.0 > max(shortest, 1e-4)


def test_bad_input_is_refused():
    m = _box(0.04, 0.04, 0.012)
    with pytest.raises(InputError, match="worn volume"):
        level_set_worn_mesh(m, -np.ones(m.n_triangles))
    with pytest.raises(SimulationError, match="whole part"):
        level_set_worn_mesh(m, np.full(m.n_triangles, m.enclosed_volume_m3()))
    with pytest.raises(InputError, match="spacing_m"):
        level_set_worn_mesh(m, np.zeros(m.n_triangles), spacing_m=-1.0)
    # a spacing whose grid would not fit: refused before anything is allocated (counted in floats: 4e18
    # nodes overflowed the integer count)
    with pytest.raises(InputError, match="grid nodes"):
        level_set_worn_mesh(m, np.zeros(m.n_triangles), spacing_m=1e-8)


def test_vertex_depths_average_the_noisy_wear_of_one_face_and_keep_its_creases():
    from milltwin.dem.remesh import vertex_depths_m

    # a 40 x 40 x 12 mm box of 1.25 mm triangles; its top face worn 1 mm on average, each triangle's share
    # drawn as from a few DEM contacts (exponential: relative spread 100 %); the sides unworn
    a, c = 0.04, 0.012
    m = _box(a, a, c, subdivisions=5)
    cen = m.corners().mean(axis=1)
    top = cen[:, 2] > c / 2 - 1e-9
    rng = np.random.default_rng(1)
    w = np.where(top, 0.001 * rng.exponential(1.0, m.n_triangles), 0.0) * m.areas_m2()
    v = m.vertices_m
    inner = (np.abs(v[:, 0]) < 0.015) & (np.abs(v[:, 1]) < 0.015) & (v[:, 2] > c / 2 - 1e-9)
    own = vertex_depths_m(m, w)
    spread = vertex_depths_m(m, w, radius_m=0.006)
    # a vertex's own six triangles leave about 100 % / sqrt(6) of spread; 6 mm gathers about 70 triangles
    # of the face, 100 % / sqrt(70) = 12 % (the samples overlap: less than that bound's factor 2 is asked)
    rel = lambda d: float(np.std(d[inner]) / np.mean(d[inner]))          # noqa: E731
    assert rel(own) > 0.3 and rel(spread) < 0.25
    assert np.mean(spread[inner]) == pytest.approx(0.001, rel=0.1)
    # the creases stay: a side face's vertices away from the top edge keep no wear; a vertex on the edge
    # (its normal between the two faces') has at most the worn face's depth, its unworn triangles diluting
    side = (v[:, 0] > a / 2 - 1e-9) & (v[:, 2] < c / 2 - 0.002)
    assert np.all(spread[side] == 0.0)
    edge = (v[:, 0] > a / 2 - 1e-9) & (v[:, 2] > c / 2 - 1e-9)
    assert edge.sum() > 10 and np.all(spread[edge] <= 1.05 * spread[inner].max())


def test_a_re_meshed_surface_books_its_wear_to_the_original_triangles_it_wore_back_from():
    from milltwin.dem.mesh_campaign import to_original_triangles

    m = _box(0.04, 0.04, 0.012)
    w = 0.0005 * m.areas_m2()
    new = level_set_worn_mesh(m, w, spacing_m=0.0005, edge_m=0.002)
    # wear on the re-meshed top face only: all of it lands on the original top face's triangles, none lost
    c = new.corners().mean(axis=1)
    top = (new.normals()[:, 2] > 0.9) & (np.abs(c[:, 0]) < 0.019) & (np.abs(c[:, 1]) < 0.019)
    v = np.where(top, 1e-9, 0.0)
    back = to_original_triangles(new, m, v)
    top0 = m.corners().mean(axis=1)[:, 2] > 0.006 - 1e-9
    assert top.sum() > 100 and back.sum() == pytest.approx(v.sum(), rel=1e-12)
    assert back[~top0].sum() == 0.0
    # the node-moving scheme keeps the triangles: the same volumes
    moved = worn_mesh(m, w)
    assert np.array_equal(to_original_triangles(moved, m, w), w)
