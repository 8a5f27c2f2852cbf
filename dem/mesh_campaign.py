"""Wear campaign of a mesh wall (a Vertimill's screw, a CAD liner): the DEM in the loop, as
:func:`dem.campaign.wear_campaign` is for the 2D liner.

Each step measures the wear rate of every triangle of the worn meshes with the current geometry, advances
operating time by the amount that removes the next equal share of their volume (``to_fraction`` of it over
``snapshots`` steps; the ratio of that time to the simulated time measured is seed 003's acceleration
factor C), moves their vertices by the worn depth (:func:`dem.mesh.worn_mesh`) or, where that would fold
the surface (worn through a part thinner than the step's depth), re-meshes the worn solid through a level set
(:func:`dem.remesh.level_set_worn_mesh`; the row's ``<mesh>_triangles`` changes and ``campaign.json`` lists
the step under ``remeshed_steps``; from then on that mesh is re-meshed at every step, always from the original
mesh with all the wear so far booked to its triangles, :func:`to_original_triangles`, and what has become
thinner than the DEM resolves, :func:`min_wall_thickness_m`, is trimmed off and reported as
``<mesh>_trimmed_m3``), and re-equilibrates the charge on the worn geometry. Parts of a mesh (a
screw's base and intermediate liners, by height) can be followed apart: each part's share of the worn volume and its remaining fraction of its new volume.

Every step writes its row of ``campaign.csv`` and the worn meshes as STL and XML VTK with the wear measured
on them per triangle (``meshes/``, with ``mesh_wear_KK.csv``, and ``spectra_KK.csv`` where the case records
collision spectra); the
campaign runs in ``DIR.partial`` with a resume point per step, and is renamed to ``DIR`` when done.
"""
from __future__ import annotations

import json
import math
import os
import pickle
import shutil
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError, SimulationError

from .campaign import load_resume_pickle
from .case import MillCase
from .mesh import MeshFoldedError, WallMesh, worn_mesh
from .remesh import level_set_worn_mesh, remesh_edge_m
from .simulation import Simulation, measure, simulate

RESUME_FILE = "resume.pkl"


def part_volumes_m3(mesh: WallMesh, parts: dict, samples: int = 400_000, seed: int = 0) -> dict:
    """Volume [m^3] of the closed ``mesh`` between the heights of each part (``{name: (z_lo, z_hi)}``), by
    sampling its bounding box: points inside (ray parity, :func:`dem._mesh_kernels.inside_closed`) per
    band, scaled to the exact total volume (relative error ~ 1 / sqrt(inside points per band))."""
    from . import _mesh_kernels as MK

    rng = np.random.default_rng(seed)
    lo, hi = mesh.vertices_m.min(axis=0), mesh.vertices_m.max(axis=0)
    p = lo + rng.random((samples, 3)) * (hi - lo)
    c = mesh.corners()
    n = mesh.normals()
    tri = np.ascontiguousarray(np.concatenate([c, n[:, None, :]], axis=1))
    inside = MK.inside_closed(p, tri, 0, len(tri))
    total = mesh.enclosed_volume_m3()
    n_in = max(int(inside.sum()), 1)
    return {k: total * int(np.sum(inside & (p[:, 2] >= z0) & (p[:, 2] < z1))) / n_in for k, (z0, z1) in parts.items()}


def min_wall_thickness_m(case: MillCase) -> float:
    """The thinnest wall [m] the DEM resolves for ``case``: twice the deepest overlap it allows
    (``numerics.overlap_limit`` of the smallest particle's radius). A ball overlapping a thinner wall by
    less than that limit can be nearer its far face and be pushed through; a worn part thinner than this is
    trimmed off at re-meshing (:func:`dem.remesh.level_set_worn_mesh`)."""
    return 2.0 * case.numerics.overlap_limit * _smallest_radius_m(case)


def campaign_smoothing_m(case: MillCase) -> float:
    """The radius [m] over which a campaign's re-meshing averages the triangles' measured wear: the
    smallest particle's diameter. One measured window's wear per triangle is the noise of the few contacts
    each triangle meets (:func:`dem.remesh.vertex_depths_m`); the wear that a plant's liner sums over its
    life varies over the media's paths, which are a ball wide or more. On the 1:10 Vertimill, worn with the
    re-meshing edge (6.3 mm) as the radius, the flight's power rose 13 % in two 10 % steps (seed 001:
    it falls); BENCHMARKS.md."""
    return 2.0 * _smallest_radius_m(case)


def to_original_triangles(current: WallMesh, original: WallMesh, volumes_m3: np.ndarray) -> np.ndarray:
    """Worn volumes [m^3] of ``current``'s triangles booked to ``original``'s (per original triangle): each
    to the original triangle closest to its centroid (the surface it wore back from); the same triangles
    when ``current`` is ``original`` with its nodes moved (the node-moving scheme keeps them)."""
    if current.n_triangles == original.n_triangles and np.array_equal(current.triangles, original.triangles):
        return np.asarray(volumes_m3, np.float64).copy()
    import gpytoolbox

    _, idx, _ = gpytoolbox.squared_distance(current.corners().mean(axis=1), original.vertices_m,
                                            F=original.triangles.astype(np.int32), use_cpp=True)
    return np.bincount(np.asarray(idx, np.int64), weights=volumes_m3, minlength=original.n_triangles)


def _smallest_radius_m(case: MillCase) -> float:
    return 0.5 * min(c.diameter_min_m for c in case.charge)


EDGE_MIN_RADII = 0.8     # re-meshed edges at least this many smallest-particle radii long


def campaign_edge_m(case: MillCase, original: WallMesh) -> float:
    """Edge length [m] of a worn mesh re-meshed in a campaign: the original mesh's resolution
    (:func:`dem.remesh.remesh_edge_m`), but at least EDGE_MIN_RADII of the smallest particle's radius. Finer
    triangles crowd a ball's contact slots: on a test screw, 1.7 mm edges under 5 mm balls (0.33 r) gave
    balls 13 features at once, beyond the engine's 10; the 1:10 Vertimill's 6.3 mm under 7.5 mm balls
    (0.83 r) ran clear, and kept the DEM's power within 0.5 % of the original mesh's (BENCHMARKS.md)."""
    return max(remesh_edge_m(original), EDGE_MIN_RADII * _smallest_radius_m(case))


def _replace_meshes(case: MillCase, new: dict) -> MillCase:
    from dataclasses import replace

    return replace(case, meshes=tuple(new.get(m.name, m) for m in case.meshes))


def _write_meshes(folder: Path, step: int, meshes, res) -> None:
    """Step ``step``'s worn meshes as STL and XML VTK, the VTK with the wear rates measured on that geometry
    per triangle (cell data ``wear_<model>_m3_s`` and the worn depth rate ``wear_<model>_m_s``), and the
    per-triangle table ``mesh_wear_KK.csv``."""
    import meshio
    import pandas as pd
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    tri = res.mesh_triangles
    col = np.asarray(tri["mesh"])
    for m in meshes:
        trimesh.Trimesh(m.vertices_m, m.triangles, process=False).export(folder / f"{m.name}_{step:02d}.stl")
        sel = col == m.name
        cd = {}
        for key in tri:
            if key.startswith("wear_") and key.endswith("_m3_s"):
                r = np.asarray(tri[key], float)[sel]
                cd[key] = [r]
                cd[key.replace("_m3_s", "_m_s")] = [r / m.areas_m2()]
        meshio.write(folder / f"{m.name}_{step:02d}.vtu",
                     meshio.Mesh(m.vertices_m, [("triangle", m.triangles.astype(np.int64))], cell_data=cd),
                     file_format="vtu")
    pd.DataFrame(tri).to_csv(folder / f"mesh_wear_{step:02d}.csv", index=False)
    if res.spectra_arrays is not None:
        # the collision spectra measured on that geometry (seed 001 Fig. 17: the screw's normal spectra
        # against its wear), as dem.spectra.spectra_frame writes them
        from .spectra import spectra_frame

        spectra_frame(*res.spectra_arrays).to_csv(folder / f"spectra_{step:02d}.csv", index=False)


def mesh_wear_campaign(case: MillCase, wear_meshes, to_fraction: float, snapshots: int, out_dir,
                       parts: dict | None = None, respin_revolutions: float = 0.5, progress: bool = False,
                       resume: bool = False, overwrite: bool = False, simulation: Simulation | None = None):
    """Wear the closed meshes named in ``wear_meshes`` until ``to_fraction`` of their volume is gone, in
    ``snapshots`` equal steps. ``parts``: ``{name: (mesh name, z_lo, z_hi)}`` followed apart. Writes
    ``campaign.csv`` (step, worn fraction, operating hours, acceleration factor, net power and its SE,
    per worn mesh its wear rate, per part its remaining volume fraction and wear rate), ``meshes/``
    (STL and VTK of every worn mesh at every step) and ``campaign.json``; returns the table.
    ``simulation``: start from this simulation's state (for example a charge settled once for several
    campaigns; give the case with ``settle_s = 0`` then) instead of a new one."""
    import pandas as pd

    from .outdir import check_out, staged_dir

    from .campaign import _append_row, _truncate_rows, check_campaign_args

    check_campaign_args(case, to_fraction, snapshots)
    names = {m.name: m for m in case.meshes}
    wear_meshes = list(wear_meshes)
    for w in wear_meshes:
        if w not in names:
            raise InputError("--mesh", w, f"must name one of the case's meshes {sorted(names)}")
        if names[w].enclosed_volume_m3() <= 0:
            raise InputError("--mesh", w, "must be a closed mesh with outward normals (its volume is worn)")
    parts = parts or {}
    for p, (mname, z0, z1) in parts.items():
        if mname not in wear_meshes or not z1 > z0:
            raise InputError(f"part {p}", (mname, z0, z1), "a worn mesh's name and heights z_lo < z_hi [m]")
    out = check_out(out_dir, overwrite=overwrite)
    work = out.with_name(out.name + ".partial")
    plan = {"case_hash": case.hash(), "meshes": wear_meshes, "to_fraction": to_fraction, "snapshots": snapshots,
            "parts": {k: list(v) for k, v in parts.items()}, "respin_revolutions": respin_revolutions}
    point = None
    if work.exists():
        if resume and (work / RESUME_FILE).exists():
            point = load_resume_pickle((work / RESUME_FILE).read_bytes())
            if point["plan"] != plan:
                raise InputError("--resume", str(work), "was started with other settings; give the same case and "
                                 "options, or --overwrite to start again")
        elif resume or overwrite or not any(work.iterdir()):
            shutil.rmtree(work)
        else:
            raise InputError("--out", str(out), f"has a stopped campaign in {work}: give --resume to continue it "
                             "or --overwrite to start again")
    work.mkdir(parents=True, exist_ok=True)
    v_new = {w: names[w].enclosed_volume_m3() for w in wear_meshes}
    part_new = {}
    for w in wear_meshes:
        sel = {p: (z0, z1) for p, (mname, z0, z1) in parts.items() if mname == w}
        part_new.update(part_volumes_m3(names[w], sel) if sel else {})
    period = 2.0 * math.pi / case.speed_rad_s
    with staged_dir(out, overwrite=overwrite, work_dir=work):
        if point is None:
            k0, hours, accel = 0, 0.0, math.nan
            worn_parts = {p: 0.0 for p in parts}
            remeshed = {}                  # mesh name -> the steps whose geometry was re-meshed
            cum = {}                       # mesh name -> worn volume so far per original triangle [m^3]
            trim_so_far = {}               # mesh name -> volume trimmed from its worn solid so far [m^3]
            current = dict(names)
            sim = simulation if simulation is not None else Simulation(case)
            sim.case = case
            res = simulate(case, progress=progress, simulation=sim)
            _write_meshes(work / "meshes", 0, [current[w] for w in wear_meshes], res)
        else:
            k0, hours, accel, worn_parts, current, sim, res = (point[k] for k in (
                "step", "hours", "accel", "worn_parts", "current", "sim", "res"))
            remeshed = point.get("remeshed", {})
            if "cumulative_worn" not in point:
                raise InputError("--resume", str(work), "was stopped before the campaigns booked their wear to the "
                                 "original mesh; give --overwrite to start it again")
            cum, trim_so_far = point["cumulative_worn"], point["trim_so_far"]
            _truncate_rows(work, k0)
        model = case.wear.models[0]
        trimmed_total = point.get("trimmed", {}) if point is not None else {}
        for k in range(k0, snapshots + 1):
            tri = res.mesh_triangles
            rate_all = np.asarray(tri[f"wear_{model}_m3_s"], float)
            mesh_col = np.asarray(tri["mesh"])
            zc = np.asarray(tri["z_m"], float)
            in_part = {p: (mesh_col == mname) & (zc >= z0) & (zc < z1) for p, (mname, z0, z1) in parts.items()}
            worn_total = sum(v_new[w] - current[w].enclosed_volume_m3() for w in wear_meshes)
            frac = worn_total / sum(v_new.values())
            row = {"step": k, "worn_fraction": frac, "operating_h": hours, "acceleration_factor": accel,
                   "net_power_W": res.net_power_W, "net_power_se_W": res.net_power_se_W}
            if res.spectra is not None:
                # particle-mesh collisions (all mesh walls together): rate [1/s] and power [W], normal part
                for pt in ("ball_mesh", "rock_mesh"):
                    sp = res.spectra.get(pt, {}).get("normal")
                    if sp and sp["collisions_per_s"] > 0:
                        row[f"{pt}_normal_collisions_per_s"] = sp["collisions_per_s"]
                        row[f"{pt}_normal_power_W"] = sp["power_W"]
            for w in wear_meshes:
                row[f"{w}_volume_fraction"] = current[w].enclosed_volume_m3() / v_new[w]
                row[f"{w}_triangles"] = current[w].n_triangles          # changes where the mesh was re-meshed
                # volume trimmed off as thinner than the DEM resolves, on the way to this step (it is in the
                # worn fraction, not in the wear rates)
                row[f"{w}_trimmed_m3"] = trimmed_total.get(w, 0.0)
                row[f"{w}_wear_m3_s"] = float(rate_all[mesh_col == w].sum())
            for p, sel in in_part.items():
                row[f"{p}_volume_fraction"] = 1.0 - worn_parts[p] / part_new[p]
                row[f"{p}_wear_m3_s"] = float(rate_all[sel].sum())
            done = k == snapshots
            if not done:
                share = (to_fraction * (k + 1) / snapshots - frac) * sum(v_new.values())
                total_rate = sum(row[f"{w}_wear_m3_s"] for w in wear_meshes)
                if total_rate <= 0:
                    raise SimulationError(f"mesh wear campaign step {k + 1}: the DEM measured no wear on "
                                          f"{wear_meshes}: the campaign cannot advance")
                dt_op = share / total_rate
                accel = dt_op / (res.measured_steps * sim.dt)
                row["acceleration_factor"] = accel
            _append_row(work, row)
            if done:
                break
            new = {}
            trimmed = {}
            for w in wear_meshes:
                sel = mesh_col == w
                worn_now = rate_all[sel] * dt_op
                # every step's wear, booked to the original mesh's triangles: a re-meshing starts from the
                # original with all the wear so far, never from a re-meshed surface (each re-meshing of its
                # own output rounds the creases that the last one kept: the 1:10 Vertimill's flight
                # re-meshed four times with no wear had 12.7 % of its area tilted more than 10 degrees and
                # its rim 2-6 mm off, against 2.5 % and 1 mm once; BENCHMARKS.md)
                cum[w] = cum.get(w, np.zeros(names[w].n_triangles)) + to_original_triangles(current[w], names[w],
                                                                                            worn_now)
                if w not in remeshed:
                    try:
                        new[w] = worn_mesh(current[w], worn_now)
                    except MeshFoldedError:
                        pass
                if w not in new:
                    # worn through somewhere (the node-moving scheme folds there), now or at an earlier step:
                    # re-mesh the worn solid through a level set (dem.remesh), trimming off what has become
                    # thinner than the DEM resolves; the triangles are new from this step on
                    info = {}
                    try:
                        new[w] = level_set_worn_mesh(names[w], cum[w], edge_m=campaign_edge_m(case, names[w]),
                                                     info=info, min_thickness_m=min_wall_thickness_m(case),
                                                     smoothing_m=campaign_smoothing_m(case))
                    except SimulationError as exc2:
                        raise SimulationError(f"mesh wear campaign step {k + 1} of {snapshots}: {exc2}; steps "
                                              f"0-{k} are kept in {work}") from None
                    remeshed[w] = remeshed.get(w, []) + [k + 1]
                    # the trim is of the whole worn solid: what this step adds to the trim so far
                    added = max(info["trimmed_volume_m3"] - trim_so_far.get(w, 0.0), 0.0)
                    trim_so_far[w] = max(info["trimmed_volume_m3"], trim_so_far.get(w, 0.0))
                    trimmed[w] = (added, info["trimmed_z_m"])
            for p, sel in in_part.items():
                worn_parts[p] += float(rate_all[sel].sum() * dt_op)
                mname, z0, z1 = parts[p]
                if mname in trimmed and len(trimmed[mname][1]):
                    # what the trim took, shared out by the heights of its grid cells
                    vol, z = trimmed[mname]
                    worn_parts[p] += vol * float(np.mean((z >= z0) & (z < z1)))
            trimmed_total = {w: trimmed.get(w, (0.0,))[0] for w in wear_meshes}
            current.update(new)
            hours += dt_op / 3600.0
            sim_case = _replace_meshes(sim.case, new)
            sim.case = sim_case
            sim.set_meshes(sim_case.wall_meshes())
            sim.initial_forces(case.speed_rad_s)
            sim.run(int(round(respin_revolutions * period / sim.dt)), case.speed_rad_s)
            res = measure(sim, max(1, int(round(case.numerics.measure_revolutions * period / sim.dt))))
            _write_meshes(work / "meshes", k + 1, [current[w] for w in wear_meshes], res)
            tmp = work / (RESUME_FILE + ".tmp")
            tmp.write_bytes(pickle.dumps({"plan": plan, "step": k + 1, "hours": hours, "accel": accel,
                                          "worn_parts": worn_parts, "current": current, "sim": sim, "res": res,
                                          "remeshed": remeshed, "trimmed": trimmed_total, "cumulative_worn": cum,
                                          "trim_so_far": trim_so_far}))
            os.replace(tmp, work / RESUME_FILE)
        table = pd.read_csv(work / "campaign.csv")
        (work / "campaign.json").write_text(json.dumps(
            {"case": case.name, "case_hash": case.hash(), "wear_model": case.wear.models[0], "meshes": wear_meshes,
             "new_volume_m3": v_new, "remeshed_steps": remeshed,
             "parts": {p: {"mesh": v[0], "z_m": [v[1], v[2]], "new_volume_m3": part_new[p]} for p, v in parts.items()},
             "rows": table.to_dict(orient="records")}, indent=2, default=float))
        (work / RESUME_FILE).unlink(missing_ok=True)
    return table
