"""How fast and how wrong is the level-set re-meshing of worn meshes (dem.remesh): grid spacing against error.

Two cases:

* a 40 x 40 x 12 mm box worn uniformly by 2 mm of depth per unit area: its exact worn shape is the inner
  box whose volume is the old less the worn volume (a square-edged inward offset); the error is the
  distance of the re-meshed top and side faces from the inner box's, and the triangles' quality;
* the 1:10 Vertimill's screw flight (scenarios/cases/vertimill_vtm1500_1to10.toml) worn by 10 % of its
  volume with the wear rates the DEM measured on the new screw (benchmarks/vertimill_campaign/meshes/
  mesh_wear_00.csv): the step the node-moving scheme folds at. No exact answer; the vertices' distance
  from the level-set surface (the shape the decimation and re-meshing must keep) is reported;
* the same flight re-meshed with no wear, against itself: how far the vertices lie from the original
  surface, how much of the surface is tilted from it (the share of the area whose normal is more than 5
  and 10 degrees off the closest original face's) and the surface area kept. A tilted surface is rough to
  the balls: the DEM's power on the 12.5 mm re-mesh was 10 % above the original's (BENCHMARKS.md);
* the campaign's re-meshed flight (step 1, when the campaign's folder holds it) worn by the next step: the
  cost of re-meshing a fine re-meshed surface, slivers among its triangles;
* the flight re-meshed with no wear four times over, each from the last output: the error that compounds
  when a re-meshed surface is re-meshed (the campaign re-meshes from the original instead).

    python benchmarks/remesh.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402


def quality(mesh):
    """2 sqrt(3) A / L_max^2 per triangle: 1 for an equilateral one, 0 for a degenerate one."""
    c = mesh.corners()
    a2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    l2 = np.max([np.sum((c[:, k] - c[:, (k + 1) % 3]) ** 2, axis=1) for k in range(3)], axis=0)
    return a2 / l2 / (np.sqrt(3.0) / 2.0)


def box_rows(spacings, edges):
    import trimesh
    from scipy.optimize import brentq

    from milltwin.dem.mesh import make_mesh
    from milltwin.dem.remesh import level_set_worn_mesh

    a, c, d = 0.04, 0.012, 0.002
    m = trimesh.creation.box(extents=(a, a, c)).subdivide().subdivide()
    mesh = make_mesh("box", np.asarray(m.vertices), np.asarray(m.faces), "steel", closed=True)
    w = d * mesh.areas_m2()
    v0 = mesh.enclosed_volume_m3()
    dd = brentq(lambda x: (a - 2 * x) ** 2 * (c - 2 * x) - (v0 - w.sum()), 0.0, c / 2)
    rows = []
    for h in spacings:
        for e in edges:
            info = {}
            t0 = time.perf_counter()
            new = level_set_worn_mesh(mesh, w, spacing_m=h, edge_m=e, info=info)
            dt = time.perf_counter() - t0
            v = new.vertices_m
            top = v[(np.abs(v[:, 0]) < 0.01) & (np.abs(v[:, 1]) < 0.01) & (v[:, 2] > 0)]
            side = v[(np.abs(v[:, 1]) < 0.01) & (np.abs(v[:, 2]) < 0.002) & (v[:, 0] > 0)]
            err = np.concatenate([np.abs(top[:, 2] - (c / 2 - dd)), np.abs(side[:, 0] - (a / 2 - dd))])
            q = quality(new)
            rows.append({"case": "box", "spacing_mm": 1e3 * h, "edge_mm": 1e3 * e, "wall_s": dt,
                         "grid_nodes": info["grid_nodes"], "triangles": new.n_triangles,
                         "face_error_max_mm": 1e3 * float(err.max()) if len(err) else float("nan"),
                         "volume_rel_error": (new.enclosed_volume_m3() - (v0 - w.sum())) / w.sum(),
                         "deviation_99_mm": 1e3 * info["deviation_m"][1], "offset_mm": 1e3 * info["volume_offset_m"],
                         "quality_min": float(q.min()), "quality_p01": float(np.quantile(q, 0.01)),
                         "quality_median": float(np.median(q))})
            print(rows[-1], flush=True)
    return rows


def flight_rows(edges):
    import pandas as pd

    from milltwin.dem import MillCase
    from milltwin.dem.mesh import MeshFoldedError, worn_mesh
    from milltwin.dem.remesh import level_set_worn_mesh

    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml")
    fl = next(m for m in case.meshes if m.name == "screw_flight")
    df = pd.read_csv(ROOT / "benchmarks" / "vertimill_campaign" / "meshes" / "mesh_wear_00.csv")
    rate = df[df["mesh"] == "screw_flight"]["wear_archard_m3_s"].to_numpy(float)
    w = rate * (0.10 * fl.enclosed_volume_m3() / rate.sum())
    try:
        worn_mesh(fl, w)
        folds = False
    except MeshFoldedError:
        folds = True
    rows = []
    for e in edges:
        info = {}
        t0 = time.perf_counter()
        new = level_set_worn_mesh(fl, w, edge_m=e, info=info)
        dt = time.perf_counter() - t0
        q = quality(new)
        rows.append({"case": "screw flight, 10 % step", "node_scheme_folds": folds, "spacing_mm": 1e3 * info["spacing_m"],
                     "edge_mm": 1e3 * info["edge_m"], "wall_s": dt, "grid_nodes": info["grid_nodes"],
                     "triangles": new.n_triangles, "triangles_before": fl.n_triangles,
                     "volume_rel_error": (new.enclosed_volume_m3() - (fl.enclosed_volume_m3() - w.sum())) / w.sum(),
                     "deviation_99_mm": 1e3 * info["deviation_m"][1], "deviation_max_mm": 1e3 * info["deviation_m"][2],
                     "offset_mm": 1e3 * info["volume_offset_m"], "quality_min": float(q.min()),
                     "quality_p01": float(np.quantile(q, 0.01)), "quality_median": float(np.median(q))})
        print(rows[-1], flush=True)
    return rows


def restep_rows():
    """The campaign's re-meshed flight (step 1) worn by its next step (its own measured wear rates, 10 % of
    the new flight's volume), as the campaign does it: the re-meshed surface's slivers, whose W_t / A_t
    depths the re-meshing spreads over the surface it resolves (dem.remesh.vertex_depths_m)."""
    import meshio
    import pandas as pd

    from milltwin.dem import MillCase
    from milltwin.dem.mesh_campaign import campaign_edge_m, min_wall_thickness_m
    from milltwin.dem.remesh import level_set_worn_mesh, vertex_depths_m

    folder = ROOT / "benchmarks" / "vertimill_campaign" / "meshes"
    if not (folder / "screw_flight_01.vtu").exists() or not (folder / "mesh_wear_01.csv").exists():
        print("no re-meshed flight of a campaign on record (benchmarks/vertimill_campaign/meshes/ step 1): "
              "skipped", flush=True)
        return []
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml")
    fl0 = next(m for m in case.meshes if m.name == "screw_flight")
    from dataclasses import replace

    vm = meshio.read(folder / "screw_flight_01.vtu")
    fl = replace(fl0, vertices_m=np.ascontiguousarray(vm.points, np.float64),
                 triangles=np.ascontiguousarray(vm.cells_dict["triangle"], np.int32))
    df = pd.read_csv(folder / "mesh_wear_01.csv")
    rate = df[df["mesh"] == "screw_flight"]["wear_archard_m3_s"].to_numpy(float)
    if len(rate) != fl.n_triangles:
        print("the step-1 wear rates are not of the step-1 flight: skipped", flush=True)
        return []
    w = rate * (0.10 * fl0.enclosed_volume_m3() / rate.sum())
    edge = campaign_edge_m(case, fl0)
    a = fl.areas_m2()
    info = {}
    t0 = time.perf_counter()
    new = level_set_worn_mesh(fl, w, edge_m=edge, info=info, min_thickness_m=min_wall_thickness_m(case))
    dt = time.perf_counter() - t0
    q = quality(new)
    row = {"case": "re-meshed screw flight, next 10 % step", "spacing_mm": 1e3 * info["spacing_m"],
           "edge_mm": 1e3 * info["edge_m"], "wall_s": dt, "grid_nodes": info["grid_nodes"],
           "triangles": new.n_triangles, "triangles_before": fl.n_triangles,
           "area_min_m2": float(a.min()), "depth_triangle_max_m": float((w / a).max()),
           "depth_vertex_unspread_max_m": float(vertex_depths_m(fl, w).max()),
           "depth_vertex_max_m": float(vertex_depths_m(fl, w, radius_m=edge).max()),
           "trimmed_m3": info["trimmed_volume_m3"], "depth_scale": info["depth_scale"],
           "volume_rel_error": (new.enclosed_volume_m3() - (fl.enclosed_volume_m3() - w.sum() - info["trimmed_volume_m3"]))
           / w.sum(), "deviation_99_mm": 1e3 * info["deviation_m"][1], "offset_mm": 1e3 * info["volume_offset_m"],
           "quality_min": float(q.min()), "quality_p01": float(np.quantile(q, 0.01)), "quality_median": float(np.median(q))}
    print(row, flush=True)
    return [row]


def against_original(new, original):
    """How ``new`` lies on ``original``'s surface: each vertex's distance from it [m], each triangle's
    angle [deg] to the closest original face's normal, and the triangles' areas [m^2]."""
    import gpytoolbox

    F = original.triangles.astype(np.int32)
    d2, _, _ = gpytoolbox.squared_distance(new.vertices_m, original.vertices_m, F=F, use_cpp=True)
    _, tid, _ = gpytoolbox.squared_distance(new.corners().mean(axis=1), original.vertices_m, F=F, use_cpp=True)
    cosang = np.einsum("ij,ij->i", new.normals(), original.normals()[np.asarray(tid, int)])
    return np.sqrt(d2), np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))), new.areas_m2()


def repeated_rows(times=4):
    """The flight re-meshed with no wear ``times`` times over, each time from the last one's output: what
    a campaign re-meshing its own re-meshed surface at every step would do to an unworn part (the campaign
    re-meshes from the original with all the wear so far instead, dem.mesh_campaign)."""
    from milltwin.dem import MillCase
    from milltwin.dem.mesh_campaign import campaign_edge_m
    from milltwin.dem.remesh import level_set_worn_mesh

    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml")
    fl = next(m for m in case.meshes if m.name == "screw_flight")
    edge = campaign_edge_m(case, fl)
    cur, rows = fl, []
    for k in range(1, times + 1):
        t0 = time.perf_counter()
        cur = level_set_worn_mesh(cur, np.zeros(cur.n_triangles), edge_m=edge)
        dt = time.perf_counter() - t0
        dev, ang, a = against_original(cur, fl)
        rows.append({"times": k, "edge_mm": 1e3 * edge, "wall_s": dt, "triangles": cur.n_triangles,
                     "deviation_99_mm": 1e3 * float(np.quantile(dev, 0.99)), "deviation_max_mm": 1e3 * float(dev.max()),
                     "tilted_5deg": float(a[ang > 5].sum() / a.sum()), "tilted_10deg": float(a[ang > 10].sum() / a.sum()),
                     "area_ratio": float(a.sum() / fl.areas_m2().sum())})
        print(rows[-1], flush=True)
    return rows


def unworn_rows(edges):
    from milltwin.dem import MillCase
    from milltwin.dem.remesh import level_set_worn_mesh

    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml")
    fl = next(m for m in case.meshes if m.name == "screw_flight")
    rows = []
    for e in edges:
        info = {}
        t0 = time.perf_counter()
        new = level_set_worn_mesh(fl, np.zeros(fl.n_triangles), edge_m=e, info=info)
        dt = time.perf_counter() - t0
        dev, ang, a = against_original(new, fl)
        q = quality(new)
        rows.append({"case": "screw flight, no wear", "spacing_mm": 1e3 * info["spacing_m"], "edge_mm": 1e3 * info["edge_m"],
                     "default_edge": e is None, "wall_s": dt, "grid_nodes": info["grid_nodes"], "triangles": new.n_triangles,
                     "triangles_before": fl.n_triangles, "deviation_median_mm": 1e3 * float(np.median(dev)),
                     "deviation_99_mm": 1e3 * float(np.quantile(dev, 0.99)), "deviation_max_mm": 1e3 * float(dev.max()),
                     "tilted_5deg": float(a[ang > 5].sum() / a.sum()), "tilted_10deg": float(a[ang > 10].sum() / a.sum()),
                     "area_ratio": float(a.sum() / fl.areas_m2().sum()), "offset_mm": 1e3 * info["volume_offset_m"],
                     "quality_min": float(q.min()), "quality_p01": float(np.quantile(q, 0.01)),
                     "quality_median": float(np.median(q))})
        print(rows[-1], flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="CI-sized run (numbers not for quoting)")
    a = ap.parse_args(argv)
    load0 = machine.load_average()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    unworn, repeated = [], []
    if a.quick:
        rows = box_rows([0.001], [0.004])
    else:
        rows = box_rows([0.001, 0.0005, 0.00025], [0.004, 0.002]) + flight_rows([None, 0.0125, 0.02])
        restep = restep_rows()
        rows += restep
        unworn = unworn_rows([None, 0.0125, 0.004])
        repeated = repeated_rows()
    tag = "remesh" + ("_quick" if a.quick else "")
    lines = [f"# Level-set re-meshing of worn meshes: spacing against error — `benchmarks/{tag}.py`", "",
             f"Measured {started} on {machine.description()}, one thread, load average {load0} before and "
             f"{machine.load_average()} after{' (QUICK sizes, not for quoting)' if a.quick else ''}.", "",
             "| case | spacing h [mm] | edge [mm] | wall [s] | grid nodes | triangles | face error max [mm] | "
             "volume error / worn | vertices from the level set, 99 % [mm] | volume offset [mm] | quality min / 1 % / median |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fe = f"{r['face_error_max_mm']:.3f}" if "face_error_max_mm" in r else "-"
        tri = f"{r['triangles_before']} -> {r['triangles']}" if "triangles_before" in r else str(r["triangles"])
        lines.append(f"| {r['case']} | {r['spacing_mm']:.2f} | {r['edge_mm']:.1f} | {r['wall_s']:.1f} | {r['grid_nodes']:.3g} | "
                     f"{tri} | {fe} | {r['volume_rel_error']:.1e} | {r['deviation_99_mm']:.2f} | {r['offset_mm']:.3f} | "
                     f"{r['quality_min']:.3f} / {r['quality_p01']:.3f} / {r['quality_median']:.2f} |")
    lines += ["", "Face error: the largest distance of a re-meshed vertex on the top or a side face (away from the "
              "edges) from the exact inner box's face. Quality: 2 sqrt(3) A / L_max^2 (1 equilateral, 0 degenerate). "
              "Volume offset: the uniform move along the normals that sets the volume exactly after re-meshing "
              "(what the decimation and re-meshing changed).", ""]
    for r in (r for r in rows if "depth_vertex_max_m" in r):
        lines += [f"The re-meshed flight's next step: its smallest triangle {r['area_min_m2']:.2g} m², whose W_t / A_t "
                  f"depth reaches {r['depth_triangle_max_m']:.3g} m (the largest vertex depth {r['depth_vertex_unspread_max_m']:.3g} m "
                  f"from its own triangles); spread over the same face's triangles within the re-meshing edge (and the "
                  f"NEAREST_TRIANGLES nearest), {1e3 * r['depth_vertex_max_m']:.2f} mm. Trimmed (thinner than the "
                  f"DEM resolves): {1e6 * r['trimmed_m3']:.1f} cm³; depth scale of the volume's secant steps "
                  f"{r['depth_scale']:.3f}.", ""]
    if unworn:
        lines += ["The screw flight re-meshed with no wear, against the original surface:", "",
                  "| edge [mm] | wall [s] | triangles | vertices from the original, median / 99 % / max [mm] | "
                  "area tilted > 5° / > 10° | area kept | quality min / 1 % / median |", "|---|---|---|---|---|---|---|"]
        for r in unworn:
            lines.append(f"| {r['edge_mm']:.1f}{' (default)' if r['default_edge'] else ''} | {r['wall_s']:.1f} | "
                         f"{r['triangles_before']} -> {r['triangles']} | {r['deviation_median_mm']:.2f} / "
                         f"{r['deviation_99_mm']:.2f} / {r['deviation_max_mm']:.2f} | {100 * r['tilted_5deg']:.1f} % / "
                         f"{100 * r['tilted_10deg']:.1f} % | {r['area_ratio']:.4f} | {r['quality_min']:.3f} / "
                         f"{r['quality_p01']:.3f} / {r['quality_median']:.2f} |")
        lines += ["", "Tilted: the share of the re-meshed surface whose normal is more than 5° (10°) off the normal of "
                  "the closest original face; the original's corners are square, so the chamfers across them count.", ""]
    if repeated:
        lines += ["The flight re-meshed with no wear again and again, each time from the last output (at the campaign's "
                  "edge), against the original surface:", "",
                  "| times | wall [s] | triangles | vertices from the original, 99 % / max [mm] | area tilted > 5° / > 10° "
                  "| area kept |", "|---|---|---|---|---|---|"]
        for r in repeated:
            lines.append(f"| {r['times']} | {r['wall_s']:.1f} | {r['triangles']} | {r['deviation_99_mm']:.2f} / "
                         f"{r['deviation_max_mm']:.2f} | {100 * r['tilted_5deg']:.1f} % / {100 * r['tilted_10deg']:.1f} % | "
                         f"{r['area_ratio']:.4f} |")
        lines += ["", "Each re-meshing rounds the creases that the last one kept (its chamfers' dihedral angles fall "
                  "below the feature threshold): a wear campaign re-meshes from the original mesh with all the wear "
                  "so far (dem.mesh_campaign.to_original_triangles).", ""]
    (ROOT / "benchmarks" / f"{tag}.md").write_text("\n".join(lines))
    (ROOT / "benchmarks" / f"{tag}.json").write_text(json.dumps({"started_utc": started, "rows": rows, "unworn": unworn, "repeated": repeated}, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
