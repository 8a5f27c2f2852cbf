"""The 1:10 Vertimill of seed 001 over agitator speed x media filling x screw wear: seed 001's Fig. 16 at
three speeds, and the DEM points of the mill's surrogate table.

Seed 001 (Sec. 4.2.2, Fig. 16): "power reduction is intensified at higher rotational velocities" as the screw
wears, and operators hold the power by adding media (a higher filling). The worn flights are those of the
wear campaign at 87 rpm (``benchmarks/vertimill_campaign.py``, its ``meshes/screw_flight_KK.vtu``): as the
seed, the screw is worn once and the worn geometry run at each speed. Each point starts from a bed settled
at its filling around the new screw at rest (``benchmarks/vertimill.py``'s settled bed at the case's 80 %),
turns SPIN_UP_REV revolutions on its flight and is measured over MEASURE_REV; the new flight (step 0) is run
the same way, so that each speed's fall is measured against its own protocol. Per point: the net power, the
flight's Archard wear rate in all and per liner part (base: the first turn; intermediate: the rest), and the
normal collisions above seed 001's 0.1 J/kg (Sec. 4.2.3).

One thread; each finished point is kept in ``benchmarks/vertimill_grid.partial/`` (JSON) and a rerun goes on
from there; the report is written from every point on record.

    python benchmarks/vertimill_grid.py [--steps 0 2 4] [--speeds 130 190] [--fillings 0.8] [--table]

``--table`` writes the mill's surrogate table (``scenarios/tables/vertimill_vtm1500_1to10.npz``,
:mod:`dem.vertical_table`) from the points on record.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase  # noqa: E402
from milltwin.dem.simulation import Simulation, measure, plan_run  # noqa: E402
from vertimill import parts_z  # noqa: E402
from vertimill_campaign import SEED_SPECIFIC_ENERGY_J_KG  # noqa: E402

CASE = ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml"
PART = ROOT / "benchmarks" / "vertimill_grid.partial"
TABLE = ROOT / "scenarios" / "tables" / "vertimill_vtm1500_1to10.npz"
SPIN_UP_REV, MEASURE_REV = 2.0, 1.0


def campaign_dir() -> Path:
    """The campaign's folder: the one still running (``.partial``, its finished steps) when there is one."""
    d = ROOT / "benchmarks" / "vertimill_campaign"
    return d.with_name(d.name + ".partial") if d.with_name(d.name + ".partial").exists() else d


def campaign_rows() -> list:
    import pandas as pd

    f = campaign_dir() / "campaign.csv"
    return pd.read_csv(f).to_dict(orient="records") if f.exists() else []


def worn_flight(case: MillCase, step: int):
    """The campaign's step-``step`` flight (float64 vertices of its VTU) as the case's flight mesh."""
    import meshio

    fl = next(m for m in case.meshes if m.name == "screw_flight")
    if step == 0:
        return fl
    m = meshio.read(campaign_dir() / "meshes" / f"screw_flight_{step:02d}.vtu")
    return replace(fl, vertices_m=np.ascontiguousarray(m.points, np.float64),
                   triangles=np.ascontiguousarray(m.cells_dict["triangle"], np.int32))


def settled_bed(case: MillCase, filling: float):
    """The bed settled at ``filling`` around the new screw at rest (the case's own filling: vertimill.py's)."""
    own = abs(filling - case.charge_fillings()[0]) < 1e-9
    f = (ROOT / "benchmarks" / "vertimill.partial" / "settled.pkl") if own else PART / f"settled_J{filling:g}.pkl"
    if f.exists():
        return pickle.loads(f.read_bytes())
    from tqdm import tqdm

    c = case.with_filling(filling)
    sim = Simulation(c)
    plan = plan_run(c, time_step=sim.timestep)
    with tqdm(total=plan.settle_steps, unit="step", desc=f"settling at J = {filling:g}", mininterval=2.0) as bar:
        sim.run(plan.settle_steps, 0.0, progress=bar)
    f.parent.mkdir(exist_ok=True)
    tmp = f.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(sim))
    os.replace(tmp, f)
    return sim


def point(case: MillCase, rpm: float, filling: float, step: int, camp: dict) -> dict:
    from tqdm import tqdm

    from milltwin.dem.spectra import spectra_frame

    c = case.with_filling(filling).with_speed(rpm=rpm)
    c = replace(c, spectra=replace(c.spectra, record=True))
    fl = worn_flight(c, step)
    c = replace(c, meshes=tuple(fl if m.name == "screw_flight" else m for m in c.meshes))
    sim = settled_bed(case, filling)
    sim.case = c
    sim.follow_recording()                   # (the bed was settled without spectra)
    sim.set_meshes(c.wall_meshes())
    sim.initial_forces(0.0)
    n_rev = 2 * math.pi / c.speed_rad_s / sim.dt
    t1 = time.perf_counter()
    n_spin, n_meas = int(round(SPIN_UP_REV * n_rev)), int(round(MEASURE_REV * n_rev))
    with tqdm(total=n_spin + n_meas, unit="step", desc=f"{rpm:g} rpm, J = {filling:g}, step {step}",
              mininterval=2.0) as bar:
        sim.run(n_spin, c.speed_rad_s, progress=bar)
        r = measure(sim, n_meas, bar)
    tri = r.mesh_triangles
    sel = np.asarray(tri["mesh"]) == "screw_flight"
    z = np.asarray(tri["z_m"], float)[sel]
    w = np.asarray(tri["wear_archard_m3_s"], float)[sel]
    sp = spectra_frame(*r.spectra_arrays)
    sp = sp[(sp["component"] == "normal") & (sp["quantity"] == "specific_energy_J_kg")]
    n_hi = float(sp.loc[sp["bin_low"] >= SEED_SPECIFIC_ENERGY_J_KG * (1 - 1e-9), "count"].sum())
    window = r.spectra_arrays[2]
    return {"rpm": rpm, "filling_fraction": filling, "step": step, "particles": r.n_particles,
            "worn_fraction": float(camp[step]["worn_fraction"]),
            "base_volume_fraction": float(camp[step]["base_volume_fraction"]),
            "intermediate_volume_fraction": float(camp[step]["intermediate_volume_fraction"]),
            "triangles": fl.n_triangles, "net_power_W": r.net_power_W, "net_power_se_W": r.net_power_se_W,
            "flight_wear_m3_s": float(w.sum()),
            **{f"{p}_wear_m3_s": float(w[(z >= lo) & (z < hi)].sum()) for p, (lo, hi) in parts_z().items()},
            "normal_above_0p1_J_kg_per_s": n_hi / window, "normal_above_0p1_J_kg_se_per_s": math.sqrt(n_hi) / window,
            "max_overlap": r.max_overlap_fraction, "wall_s": time.perf_counter() - t1}


def report(rows: list, camp_rows: list) -> dict:
    """Write vertimill_grid.md / .json from ``rows`` (and the campaign's 87 rpm rows); returns each speed's
    fall of power at the case's filling, at the last step every speed has."""
    rows = list(rows)
    J0 = 0.8
    for r in camp_rows:                          # the campaign's own 87 rpm run, at the case's filling
        rows.append({"rpm": 87.0, "filling_fraction": J0, "step": int(r["step"]), "worn_fraction": r["worn_fraction"],
                     "base_volume_fraction": r["base_volume_fraction"], "net_power_W": r["net_power_W"],
                     "net_power_se_W": r["net_power_se_W"], "campaign": True})
    at = [r for r in rows if abs(r["filling_fraction"] - J0) < 1e-9]
    speeds = sorted({r["rpm"] for r in at})
    common = set.intersection(*({r["step"] for r in at if r["rpm"] == v} for v in speeds))
    fall = {}
    lines = ["# Seed 001: the 1:10 Vertimill over agitator speed x media filling x screw wear", "",
             f"Report of {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {machine.description()} (one thread; "
             f"load average {machine.load_average()}). `benchmarks/vertimill_grid.py`: worn flights of the 87 rpm "
             f"campaign (`benchmarks/vertimill_campaign.md`); each point from a bed settled at its filling, "
             f"{SPIN_UP_REV:g} revolutions of spin-up, {MEASURE_REV:g} measured; the 87 rpm rows at 80 % are the "
             "campaign's own (half a revolution of respin after each step, one measured).", "",
             "| speed [rpm] | filling | campaign step | flight worn | base left | net power [W] | against the new screw | "
             "base / intermediate wear rate |", "|---|---|---|---|---|---|---|---|"]
    for J in sorted({r["filling_fraction"] for r in rows}):
        for rpm in sorted({r["rpm"] for r in rows if r["filling_fraction"] == J}):
            rs = sorted((r for r in rows if r["rpm"] == rpm and r["filling_fraction"] == J), key=lambda r: r["step"])
            p0 = next((r for r in rs if r["step"] == 0 and not r.get("campaign")), None) or \
                next((r for r in rs if r["step"] == 0), None)
            for r in rs:
                # against the new screw measured the same way (the campaign's rows against its own step 0)
                q0 = next((x for x in rs if x["step"] == 0 and bool(x.get("campaign")) == bool(r.get("campaign"))), None)
                rel = f"{100 * (r['net_power_W'] / q0['net_power_W'] - 1):+.1f} %" if q0 else "-"
                bi = "-"
                if "base_wear_m3_s" in r and r["intermediate_wear_m3_s"] > 0:
                    bi = f"{r['base_wear_m3_s'] / r['intermediate_wear_m3_s']:.2f}"
                lines.append(f"| {rpm:g} | {100 * J:.0f} % | {r['step']}{' (campaign)' if r.get('campaign') else ''} | "
                             f"{100 * r['worn_fraction']:.1f} % | "
                             f"{100 * r['base_volume_fraction']:.1f} % | {r['net_power_W']:.1f} ± {r['net_power_se_W']:.1f} "
                             f"| {rel} | {bi} |")
            if abs(J - J0) < 1e-9 and p0 and common and max(common) > 0:
                # (measured as the step-0 row p0: the grid's own where it has one, else the campaign's)
                last = next(r for r in rs if r["step"] == max(common) and bool(r.get("campaign")) == bool(p0.get("campaign")))
                fall[f"{rpm:g}"] = {"step": last["step"], "worn_fraction": last["worn_fraction"],
                                    "relative": last["net_power_W"] / p0["net_power_W"] - 1.0,
                                    "relative_se": math.hypot(last["net_power_se_W"], p0["net_power_se_W"]) / p0["net_power_W"]}
    lines += ["", "Base / intermediate wear: the Archard wear rate of each part, the base (first turn) over the rest "
              "(not per volume: the two parts' volumes differ).", ""]
    (ROOT / "benchmarks" / "vertimill_grid.md").write_text("\n".join(lines))
    (ROOT / "benchmarks" / "vertimill_grid.json").write_text(json.dumps(
        {"rows": rows, "fall": fall, "measured_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}, indent=1))
    print("\n".join(lines))
    return fall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[0, 2, 4])
    ap.add_argument("--speeds", type=float, nargs="+", default=[130.0, 190.0])
    ap.add_argument("--fillings", type=float, nargs="+", default=[0.8])
    ap.add_argument("--report-only", action="store_true", help="write the report from the points on record")
    ap.add_argument("--table", action="store_true",
                    help=f"write the mill's surrogate table ({TABLE.relative_to(ROOT)}) from the points on record")
    a = ap.parse_args(argv)
    case = MillCase.from_toml(CASE)
    camp_rows = campaign_rows()
    camp = {0: {"worn_fraction": 0.0, "base_volume_fraction": 1.0, "intermediate_volume_fraction": 1.0},
            **{int(r["step"]): r for r in camp_rows}}
    PART.mkdir(exist_ok=True)
    if not a.report_only:
        for J in a.fillings:
            for rpm in a.speeds:
                for k in a.steps:
                    f = PART / f"rpm_{rpm:g}_J{J:g}_step_{k:02d}.json"
                    if f.exists():
                        continue
                    row = point(case, rpm, J, k, camp)
                    tmp = f.with_suffix(".tmp")
                    tmp.write_text(json.dumps(row, indent=1))
                    os.replace(tmp, f)
    rows = [json.loads(f.read_text()) for f in sorted(PART.glob("rpm_*.json"))]
    report(rows, camp_rows)
    if a.table:
        write_table(case, rows)
    return 0


def write_table(case: MillCase, rows: list) -> None:
    """The mill's table (dem.vertical_table) from the grid's own points: speed x filling x the steps that
    every speed and filling has (the campaign's 87 rpm rows, another protocol, are not among them)."""
    from milltwin.dem.vertical_table import vertical_mill_table

    speeds = sorted({r["rpm"] for r in rows})
    fills = sorted({r["filling_fraction"] for r in rows})
    # per filling, the steps every speed has; the table: the steps that two fillings at least have so, on
    # the fillings that have them all (a grid still running gives a smaller table, never a hole)
    full = {J: set.intersection(*({r["step"] for r in rows if r["rpm"] == v and r["filling_fraction"] == J}
                                  for v in speeds)) for J in fills}
    steps = sorted(k for k in set().union(*full.values()) if sum(k in f for f in full.values()) >= 2)
    keep = [J for J in fills if set(steps) <= full[J]]
    pts = [r for r in rows if r["step"] in steps and r["filling_fraction"] in keep]
    t = vertical_mill_table(case, pts, provenance={
        "made_by": "benchmarks/vertimill_grid.py --table", "campaign_steps": steps,
        "campaign": "benchmarks/vertimill_campaign.md (the 87 rpm campaign whose worn flights each point runs)",
        "protocol": f"a bed settled at its filling around the new screw, {SPIN_UP_REV:g} revolutions of spin-up on "
                    f"the point's flight, {MEASURE_REV:g} measured"})
    TABLE.parent.mkdir(exist_ok=True)
    t.save(TABLE)
    print(f"wrote {TABLE.relative_to(ROOT)}: {len(pts)} points, speeds {speeds} rpm, fillings {keep}, steps {steps}")


if __name__ == "__main__":
    sys.exit(main())
