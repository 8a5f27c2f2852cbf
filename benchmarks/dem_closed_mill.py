"""The lab mill closed by flat end walls (no periodic axis), milltwin against LIGGGHTS on the same start.

LIGGGHTS 3.8.0 runs ``benchmarks/peers/liggghts/run.sh`` with ``PERIODIC=0``: its STL drum (from
``gen_drum_stl.py``) and two frictionless, standing end planes (``wall/gran primitive zplane``), from the
packing ``gen_balls.py --periodic 0`` writes (first and last layer clear of the ends). milltwin runs the
same start positions in ``lab_ball_mill_305`` with ``[mill] end_walls = "flat"`` and a frictionless
end-wall material, twice: its drum as the 2D liner (polyline) and as a triangle mesh (the liner extruded,
``[liner] walls = "mesh"``). Same law (Hertz–Mindlin with history, E = 1e8 Pa, e = 0.5, mu = 0.3), time step
2.4e-5 s and recipe (settle 0.3 s, spin up 2 revolutions at full speed, measure 1). Reported: net power,
the Finnie wear's shares by liner region, and particle-steps per second.

    python benchmarks/dem_closed_mill.py [--skip-liggghts]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

PEERS = ROOT / "benchmarks" / "peers" / "liggghts"
DT = 2.4e-5
WORK = ROOT / "out" / "dem_closed_mill"
LIG_REGIONS = {"shell": "shell", "lifter_lead": "lifter_leading_face", "lifter_top": "lifter_top",
               "lifter_trail": "lifter_trailing_face"}


def run_liggghts() -> dict:
    env = dict(os.environ, PERIODIC="0", REV_SPIN="2", REV_MEAS="1", RUNROOT=str(WORK / "liggghts"),
               KEEPROOT=str(WORK / "liggghts_keep"), TAG="closed")
    t0 = time.perf_counter()
    out = subprocess.run(["bash", str(PEERS / "run.sh")], capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t0
    text = (WORK / "liggghts" / "closed" / "summary.txt").read_text()
    P = re.search(r"mean power \(W\): ([-\d.]+) \+- ([\d.]+)", text)
    ps = re.search(r"particle-steps per second: ([\d.e+]+)", text)
    share = dict(re.findall(r"(shell|lifter_lead|lifter_top|lifter_trail) ([\d.]+)%", text))
    n = re.search(r"particles: (\d+) \(start (\d+), lost (\d+)\)", text)
    return {"code": "LIGGGHTS 3.8.0 (serial; STL drum, frictionless zplane ends)", "power_W": float(P.group(1)),
            "power_se_W": float(P.group(2)), "particle_steps_per_s": float(ps.group(1)),
            "shares": {LIG_REGIONS[k]: float(v) / 100 for k, v in share.items()}, "wall_s": wall,
            "particles": int(n.group(1)), "lost": int(n.group(3)), "log_tail": out.stdout[-400:]}


def run_milltwin(walls: str, positions_csv: Path) -> dict:
    from milltwin.dem import MillCase, simulate
    from milltwin.dem.case import WearSettings
    from milltwin.dem.simulation import Simulation
    from milltwin.millbase.inputs import read_toml

    d = read_toml(ROOT / "scenarios" / "cases" / "lab_ball_mill_305.toml", "case")
    d["mill"]["end_walls"] = "flat"
    d["mill"]["end_wall_material"] = "end_wall"
    d["liner"]["walls"] = walls
    d["materials"]["end_wall"] = dict(d["materials"][d["liner"]["material"]])
    balls = d["charge"][0]["material"]
    d["contact"]["pair"].append({"materials": [balls, "end_wall"], "restitution": 0.5, "sliding_friction": 0.0,
                                 "rolling_friction": 0.0})
    d["initial"] = {"positions_csv": str(positions_csv)}
    case = MillCase.from_dict(d, base_dir=ROOT / "scenarios" / "cases")
    num = dataclasses.replace(case.numerics, time_step_s=DT, settle_s=0.3, spin_up_revolutions=2.0,
                              spin_up_ramp_revolutions=0.0, measure_revolutions=1.0)
    case = dataclasses.replace(case, numerics=num, wear=WearSettings(models=("finnie",), liner_hardness_HV=500.0))
    sim = Simulation(case)
    sim.run(20, 0.0)                                   # kernels loaded before the clock starts
    sim = Simulation(case)
    r = simulate(case, simulation=sim)
    if walls == "mesh":
        import numpy as np

        from milltwin.dem.liner import REGION_NAMES

        # the extruded liner's triangles come in pairs per polyline segment (dem.mesh.extruded_profile)
        tri = r.mesh_triangles
        sel = np.asarray(tri["mesh"]) == "liner"
        w = np.asarray(tri["wear_finnie_m3_s"])[sel]
        seg = np.repeat(case.profile.region, 2)
        by = {name: float(w[seg == k].sum()) for k, name in enumerate(REGION_NAMES)}
    else:
        by = r.wear_by_model["finnie"]["by_region_m3_s"]
    tot = sum(by.values())
    return {"code": f"milltwin (1 thread; drum as {'a triangle mesh' if walls == 'mesh' else 'the 2D liner'}, flat "
                    "frictionless ends)", "power_W": r.net_power_W, "power_se_W": r.net_power_se_W,
            "particle_steps_per_s": r.particle_steps_per_s, "shares": {k: v / tot for k, v in by.items()},
            "wall_s": r.wall_s, "particles": r.n_particles, "lost": 0,
            "z_range_m": [float(sim.pos[:, 2].min()), float(sim.pos[:, 2].max())]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-liggghts", action="store_true", help="reuse the last LIGGGHTS run in the JSON")
    a = ap.parse_args(argv)
    WORK.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load0 = machine.load_average()
    out_json = ROOT / "benchmarks" / "dem_closed_mill.json"
    if a.skip_liggghts and out_json.exists():
        lig = next(r for r in json.loads(out_json.read_text())["rows"] if r["code"].startswith("LIGGGHTS"))
    else:
        lig = run_liggghts()
    positions = WORK / "liggghts" / "closed" / "balls_init.csv"
    if not positions.exists():
        subprocess.run([sys.executable, str(PEERS / "gen_balls.py"), "--d", "0.010", "--n", "4408", "--h", "0.020",
                        "--periodic", "0", "-o", str(WORK / "balls.data"), "--csv", str(positions)], check=True)
    rows = [run_milltwin("polyline", positions), run_milltwin("mesh", positions), lig]
    regions = ("shell", "lifter_leading_face", "lifter_top", "lifter_trailing_face")
    lines = ["# The closed lab mill (flat end walls) against LIGGGHTS", "",
             f"Measured {started} on {machine.description()}, one code at a time, serial; load average before "
             f"{load0}, after {machine.load_average()}. `benchmarks/dem_closed_mill.py`: lab_ball_mill_305 (4408 "
             "balls) closed by frictionless flat ends, the same start positions, Hertz–Mindlin with history, "
             f"dt = {DT} s, settle 0.3 s, 2 revolutions of spin-up at full speed, 1 measured. Wear: Finnie's "
             "shares by region (LIGGGHTS' k_finnie = 1; milltwin's Finnie, 500 HV: shares do not depend on the "
             "constant).", "",
             "| code | net power [W] | against LIGGGHTS | " + " | ".join(regions) + " | particle-steps/s | wall [s] |",
             "|---|---|---|" + "---|" * len(regions) + "---|---|"]
    for r in rows:
        rel = r["power_W"] / lig["power_W"] - 1.0
        lines.append(f"| {r['code']} | {r['power_W']:.2f} ± {r['power_se_W']:.2f} | {100 * rel:+.1f} % | "
                     + " | ".join(f"{100 * r['shares'].get(k, 0.0):.1f} %" for k in regions)
                     + f" | {r['particle_steps_per_s']:.3g} | {r['wall_s']:.0f} |")
    md = "\n".join(lines) + "\n"
    (ROOT / "benchmarks" / "dem_closed_mill.md").write_text(md)
    out_json.write_text(json.dumps({"started_utc": started, "rows": rows}, indent=1, default=float))
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
