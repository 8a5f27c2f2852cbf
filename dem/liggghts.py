"""LIGGGHTS as an engine beyond one machine: export a case as a complete LIGGGHTS deck, read its results back.

``export_case(case, out_dir)`` writes, for LIGGGHTS 3.x (``liggghts -in in.milltwin``, serial or under
``mpirun -np N``):

- ``particles.data``: the start positions and diameters (the case's packing or CSV), one atom type per
  charge material;
- one ASCII STL per wall: the liner polyline extruded along the slice (``dem.mesh.extruded_profile``), the
  built-in flat ends and every ``[[mesh]]``, each a ``fix mesh/surface/stress`` with Finnie wear and its
  torque about the drum axis, turned by ``fix move/mesh rotate`` when it turns with the drum or on its own;
- ``in.milltwin``: units SI, the box periodic along the axis for a periodic slice, Hertz–Mindlin with
  tangential history (and LIGGGHTS' ``rolling_friction cdt``, a constant directional torque as the
  engine's, when any pair has rolling friction), the case's Young's moduli, Poisson ratios, restitution and
  friction per pair of types, its time step, gravity (along -y, or -z for a vertical mill), and the run
  schedule of ``dem.simulate``: settle at rest, spin up (a linear ramp in 20 stages as the engine's, then
  full speed), measure. It dumps the drive's torque every step (block means in ``post/torque.dat``), the
  meshes' wear at the start and end of the window (``post/wear_<mesh>_*.vtk``) and the final particles.
- ``milltwin_export.json``: what the deck holds (types, meshes, steps), for the import.

``import_results(run_dir)`` reads ``post/`` back into the fields of ``result.json``: net power and its
standard error over the window, the wear per triangle of each mesh and, for the liner, per region.
Only the Hertz–Mindlin law is exported: LIGGGHTS' linear model takes its stiffness from material
properties and an assumed velocity, not a given kn (the engine's linear law).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from milltwin.millbase.constants import GRAVITY_M_S2
from milltwin.millbase.errors import InputError

from .case import MillCase

BLOCK_STEPS = 500          # steps per block mean of the torque (the standard error's blocks)
EXPORT_FILE = "milltwin_export.json"


def _write_stl(path: Path, mesh) -> None:
    c = mesh.corners()
    n = mesh.normals()
    lines = [f"solid {mesh.name}"]
    for k in range(mesh.n_triangles):
        lines.append(f"  facet normal {n[k, 0]:.9e} {n[k, 1]:.9e} {n[k, 2]:.9e}")
        lines.append("    outer loop")
        for j in range(3):
            lines.append(f"      vertex {c[k, j, 0]:.9e} {c[k, j, 1]:.9e} {c[k, j, 2]:.9e}")
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {mesh.name}")
    path.write_text("\n".join(lines) + "\n")


def _matrix(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def export_case(case: MillCase, out_dir, positions_m=None, diameters_m=None, classes=None) -> Path:
    """Write the LIGGGHTS deck of ``case`` into ``out_dir`` (see the module text); returns the input file."""
    from .mesh import extruded_profile
    from .simulation import Simulation, plan_run

    if case.contact_law != "hertz_mindlin":
        raise InputError("contact.law", case.contact_law, 'LIGGGHTS export supports "hertz_mindlin" only')
    out = Path(out_dir)
    (out / "post").mkdir(parents=True, exist_ok=True)
    if positions_m is None:
        pos, diam, cls = Simulation._start_positions(case)
    else:
        pos, diam, cls = (np.asarray(positions_m, float), np.asarray(diameters_m, float), np.asarray(classes, int))
    plan = plan_run(case)
    dt = plan.dt_s
    # types: charge materials first, then the walls' materials
    charge_mats = sorted({c.material for c in case.charge})
    # the liner as a mesh over the box's length (LIGGGHTS wraps a periodic slice itself), then the other walls
    walls = [extruded_profile("liner", case.profile, 0.0, case.slice_length_m, case.liner_material,
                              motion="fixed" if case.mill_type == "vertical" else "drum")]
    walls += [m for m in case.wall_meshes() if m.name != "liner"]
    wall_mats = [m for m in dict.fromkeys(w.material for w in walls) if m not in charge_mats]
    types = charge_mats + wall_mats
    tix = {m: k + 1 for k, m in enumerate(types)}
    ntypes = len(types)
    mats = case.materials
    L = case.slice_length_m
    R = float(np.hypot(case.profile.nodes_m[:, 0], case.profile.nodes_m[:, 1]).max())
    box = 1.1 * R + float(diam.max())
    zlo, zhi = (0.0, L) if case.periodic else (-2.0 * float(diam.max()), case.pour_height_m + 2.0 * float(diam.max()))
    # data file
    rho = np.array([mats[case.charge[c].material].density_kg_m3 for c in cls])
    typ = np.array([tix[case.charge[c].material] for c in cls])
    z = np.mod(pos[:, 2], L) if case.periodic else pos[:, 2]
    rows = [f"LIGGGHTS data file of milltwin case {case.name}", "", f"{len(pos)} atoms", f"{ntypes} atom types", "",
            f"{-box:.9g} {box:.9g} xlo xhi", f"{-box:.9g} {box:.9g} ylo yhi", f"{zlo:.9g} {zhi:.9g} zlo zhi", "",
            "Atoms", ""]
    rows += [f"{k + 1} {typ[k]} {diam[k]:.9g} {rho[k]:.9g} {pos[k, 0]:.10e} {pos[k, 1]:.10e} {z[k]:.10e}"
             for k in range(len(pos))]
    (out / "particles.data").write_text("\n".join(rows) + "\n")
    for w in walls:
        _write_stl(out / f"{w.name}.stl", w)
    # pair tables (a pair no particle meets gets the liner's values: LIGGGHTS wants every entry)
    def pair(a, b, attr, default):
        p = case.pairs.get(tuple(sorted((a, b))))
        return getattr(p, attr) if p is not None else default
    rest = [pair(a, b, "restitution", 0.5) for a in types for b in types]
    fric = [pair(a, b, "sliding_friction", 0.0) for a in types for b in types]
    roll = [pair(a, b, "rolling_friction", 0.0) for a in types for b in types]
    rolling = any(r > 0 for r in roll)
    w_drum = case.speed_rad_s
    period = 2.0 * math.pi / w_drum
    g = (0.0, 0.0, -1.0) if case.mill_type == "vertical" else (0.0, -1.0, 0.0)
    model = "gran model hertz tangential history" + (" rolling_friction cdt" if rolling else "")
    deck = [f"# LIGGGHTS deck of milltwin case {case.name} (written by dem.liggghts.export_case)",
            "# SI units; drum axis z; the schedule of dem.simulate: settle, spin-up ramp, full speed, measure.",
            "atom_style granular", "atom_modify map array",
            f"boundary f f {'p' if case.periodic else 'f'}", "newton off", "communicate single vel yes", "units si",
            "read_data particles.data",
            f"neighbor {case.numerics.neighbour_skin_m or 0.2 * float(diam.min()):.9g} bin", "neigh_modify delay 0",
            f"fix m1 all property/global youngsModulus peratomtype {_matrix(mats[m].youngs_modulus_Pa for m in types)}",
            f"fix m2 all property/global poissonsRatio peratomtype {_matrix(mats[m].poisson_ratio for m in types)}",
            f"fix m3 all property/global coefficientRestitution peratomtypepair {ntypes} {_matrix(rest)}",
            f"fix m4 all property/global coefficientFriction peratomtypepair {ntypes} {_matrix(fric)}",
            f"fix m5 all property/global k_finnie peratomtypepair {ntypes} {_matrix([1.0] * ntypes * ntypes)}"]
    if rolling:
        deck.append(f"fix m6 all property/global coefficientRollingFriction peratomtypepair {ntypes} {_matrix(roll)}")
    deck += [f"pair_style {model}", "pair_coeff * *", f"timestep {dt:.9g}",
             f"fix gravi all gravity {GRAVITY_M_S2} vector {g[0]} {g[1]} {g[2]}"]
    names = []
    for w in walls:
        deck.append(f"fix {w.name} all mesh/surface/stress file {w.name}.stl type {tix[w.material]} wear finnie "
                    f"reference_point 0.0 0.0 0.0")
        names.append(w.name)
    deck += [f"fix walls all wall/gran {model.replace('gran ', '')} mesh n_meshes {len(names)} meshes {' '.join(names)}",
             "fix integr all nve/sphere"]
    drum = [w.name for w in walls if w.motion == "drum"]
    torque = " + ".join(f"f_{n}[6]" for n in drum) or "0.0"
    deck += [f"variable Tz equal {torque}", "variable time equal step*dt", "compute kin all ke",
             "thermo_style custom step atoms ke v_Tz", "thermo 5000", "thermo_modify lost warn norm no",
             f"run {plan.settle_steps}"]
    n_ramp = min(plan.spin_up_steps, int(round(case.numerics.spin_up_ramp_revolutions * period / dt)))
    stages = np.round(np.linspace(0, n_ramp, 21)).astype(int) if n_ramp > 0 else np.zeros(1, int)

    def rotate(omega, tag):
        cmds = []
        for w in walls:
            if w.motion == "drum" and omega > 0:
                cmds.append(f"fix rot_{w.name}_{tag} all move/mesh mesh {w.name} rotate origin 0.0 0.0 0.0 "
                            f"axis 0.0 0.0 1.0 period {2.0 * math.pi / omega:.12g}")
        return cmds

    def unrotate(tag, omega):
        return [f"unfix rot_{w.name}_{tag}" for w in walls if w.motion == "drum" and omega > 0]

    for w in walls:
        if w.motion == "rotating" and w.speed_rad_s != 0:
            deck.append(f"fix own_{w.name} all move/mesh mesh {w.name} rotate origin {w.centre_m[0]} {w.centre_m[1]} "
                        f"{w.centre_m[2]} axis {w.axis[0]} {w.axis[1]} {w.axis[2]} "
                        f"period {2.0 * math.pi / w.speed_rad_s:.12g}")
    for k in range(len(stages) - 1):
        om = w_drum * (k + 0.5) / (len(stages) - 1)
        n = int(stages[k + 1] - stages[k])
        if n > 0:
            deck += rotate(om, f"r{k}") + [f"run {n}"] + unrotate(f"r{k}", om)
    deck += rotate(w_drum, "full") + [f"run {plan.spin_up_steps - n_ramp}",
                                      f"fix avg all ave/time 1 {BLOCK_STEPS} {BLOCK_STEPS} v_time v_Tz file post/torque.dat"]
    for n in names:
        deck.append(f"dump wear_{n} all mesh/vtk {plan.measure_steps} post/wear_{n}_*.vtk id wear area {n}")
        deck.append(f"dump_modify wear_{n} first yes")
    deck += [f"run {plan.measure_steps}", "write_dump all custom post/final.dump id type x y z vx vy vz radius"]
    path = out / "in.milltwin"
    path.write_text("\n".join(deck) + "\n")
    (out / EXPORT_FILE).write_text(json.dumps({
        "case": case.name, "case_hash": case.hash(), "types": types, "meshes": names, "drum_meshes": drum,
        "speed_rad_s": w_drum, "dt_s": dt, "settle_steps": plan.settle_steps, "spin_up_steps": plan.spin_up_steps,
        "measure_steps": plan.measure_steps, "particles": int(len(pos)), "block_steps": BLOCK_STEPS,
        "liner_regions": case.profile.region.astype(int).tolist()},
        indent=1))
    return path


def _read_vtk_wear(path: Path) -> np.ndarray:
    """Per-triangle cumulative wear from a LIGGGHTS ``dump mesh/vtk`` file (legacy ASCII, its cell FIELD
    arrays ``meshid`` and ``wear``), in the order of the mesh's STL facets (``meshid``)."""
    tok = path.read_text().split()

    def field(name, conv):
        q = tok.index(name)
        n = int(tok[q + 2])                     # name, components, tuples, type, values
        return [conv(t) for t in tok[q + 4:q + 4 + n]]

    ids = np.asarray(field("meshid", int))
    wear = np.asarray(field("wear", float))
    out = np.zeros(ids.max() + 1)
    out[ids] = wear
    return out


def import_results(run_dir) -> dict:
    """Net power [W] (from the drum meshes' torque about the axis: P = -Tz omega, block means over the
    window), its standard error, and the Finnie wear of each mesh over the window (LIGGGHTS' k_finnie = 1
    units), per triangle and, for the liner, per region of the case's profile."""
    from milltwin.millbase.table_schema import LINER_REGIONS

    run = Path(run_dir)
    try:
        meta = json.loads((run / EXPORT_FILE).read_text())
        data = np.loadtxt(run / "post" / "torque.dat", comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError("run_dir", str(run), f"holds no finished LIGGGHTS run of an exported case ({exc})") from None
    t0 = (meta["settle_steps"] + meta["spin_up_steps"]) * meta["dt_s"]
    blocks = data[data[:, 1] > t0 + 0.5 * meta["block_steps"] * meta["dt_s"], 2]
    P = -blocks * meta["speed_rad_s"]
    out = {"case_name": meta["case"], "case_hash": meta["case_hash"], "engine": "liggghts",
           "n_particles": meta["particles"], "dt_s": meta["dt_s"],
           "net_power_W": float(P.mean()), "net_power_se_W": float(_block_se(P)), "mesh_wear": {}}
    for n in meta["meshes"]:
        files = sorted((run / "post").glob(f"wear_{n}_*.vtk"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
        if len(files) >= 2:
            out["mesh_wear"][n] = (_read_vtk_wear(files[-1]) - _read_vtk_wear(files[0])).tolist()
    if meta.get("liner_regions") is not None and "liner" in out["mesh_wear"]:
        w = np.asarray(out["mesh_wear"]["liner"])
        seg = np.repeat(np.asarray(meta["liner_regions"]), 2)
        out["wear_by_region"] = {name: float(w[seg == k].sum()) for k, name in enumerate(LINER_REGIONS)}
    return out


def _block_se(x: np.ndarray) -> float:
    """Standard error of the mean of block means, with blocks merged until they are uncorrelated (the
    engine's rule, dem.measure.block_mean_se)."""
    from .measure import block_mean_se

    return block_mean_se(np.asarray(x, float))[1] if len(x) > 1 else math.nan
