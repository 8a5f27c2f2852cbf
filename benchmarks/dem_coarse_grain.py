"""Coarse graining on a polydisperse SAG-type slice (seed 004): run time and errors against l = 1.

The case is a small SAG-type mill (1.0 m inside the liner, 12 trapezoidal lifters, 75 % of critical,
steel balls of 30 mm filling 15 % and ore of 20-40 mm filling 10 % of the mill volume, a 0.378 m periodic
slice: three lattice layers of the coarsest start packing), with seed 004's linear spring-dashpot law (kt/kn = 0.2857 as its Table 3, kn chosen for overlaps
under a few per cent of a radius at l = 1) and its restitution and friction, wear by the shear-impact
energy model (seed 004 eq. 7, p = 1.5 HV with 500 HV). For each coarse-grain ratio l the charge is made
by :func:`dem.coarse_grain.coarse_grain` (diameters x l, counts / l^3, kt_cg = kt_o, W = E_shear / (4 l p))
and run with the same recipe and an automatic time step; reported: run time, net power, total wear rate
and the peak lifter wear rate (the largest per-length rate of the lifter profile averaged over the 12
lifters), each against l = 1.

    python benchmarks/dem_coarse_grain.py [--ratios 1 1.5 2 3] [--quick] [--threads 1]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase, simulate  # noqa: E402
from milltwin.dem.coarse_grain import coarse_grain  # noqa: E402
from milltwin.dem.liner import REGION_SHELL  # noqa: E402


def sag_slice(quick=False) -> MillCase:
    pair = lambda a, b, e: {"materials": [a, b], "restitution": e, "sliding_friction": 0.5, "rolling_friction": 0.0}
    d = {
        "name": "sag_type_1m_slice",
        "mill": {"inside_diameter_m": 1.0, "slice_length_m": 0.378, "full_length_m": 0.378},
        "speed": {"fraction_critical": 0.75},
        "liner": {"material": "liner_steel", "shell_segments": 240,
                  "lifters": {"count": 12, "height_m": 0.04, "base_width_m": 0.06, "top_width_m": 0.04}},
        "charge": [
            {"name": "balls_30mm", "kind": "ball", "material": "steel_ball", "diameter_m": 0.030,
             "filling_fraction": 0.15},
            {"name": "ore_20_40mm", "kind": "rock", "material": "ore", "diameter_min_m": 0.020,
             "diameter_max_m": 0.040, "filling_fraction": 0.10},
        ],
        "initial": {"packing": "random"},
        "materials": {
            "steel_ball": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": 2e11, "poisson_ratio": 0.3},
            "ore": {"density_kg_m3": 4500.0, "youngs_modulus_Pa": 5e10, "poisson_ratio": 0.25},
            "liner_steel": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": 2e11, "poisson_ratio": 0.3},
        },
        "contact": {"law": "linear", "normal_stiffness_N_m": 1.0e6, "tangential_stiffness_ratio": 0.2857,
                    "pair": [pair("steel_ball", "steel_ball", 0.8), pair("steel_ball", "ore", 0.5),
                             pair("ore", "ore", 0.3), pair("steel_ball", "liner_steel", 0.8),
                             pair("ore", "liner_steel", 0.5)]},
        "wear": {"models": ["shear_impact"], "liner_hardness_HV": 500.0},
        "numerics": {"time_step_s": "auto", "safety_factor": 0.2, "settle_s": 0.4,
                     "spin_up_revolutions": 0.3 if quick else 1.0, "spin_up_ramp_revolutions": 0.0,
                     "measure_revolutions": 0.3 if quick else 1.0, "seed": 4},
    }
    return MillCase.from_dict(d)


def peak_lifter_rate(seg) -> float:
    """Largest wear rate per profile length [m^3/(s m)] along the lifter profile averaged over the lifters."""
    rate = np.asarray(seg["wear_shear_impact_m3_s"]) / np.asarray(seg["length_m"])
    lif = np.asarray(seg["lifter"])
    on = np.asarray(seg["region"]) != REGION_SHELL
    rows = [rate[on & (lif == k)] for k in np.unique(lif[on])]
    n = min(len(r) for r in rows)
    return float(np.mean([r[:n] for r in rows], axis=0).max())


def run(base, ratio, threads):
    case = coarse_grain(base, ratio, stiffness="kept")      # seed 004's recipe (the committed results)
    t = time.perf_counter()
    r = simulate(case, threads=threads)
    wall = time.perf_counter() - t
    return {"l": ratio, "particles": r.n_particles, "dt_s": r.dt_s, "steps": r.steps, "wall_s": wall,
            "power_W": r.net_power_W, "power_se_W": r.net_power_se_W,
            "wear_m3_s": r.wear_by_model["shear_impact"]["total_m3_s"],
            "peak_lifter_m3_s_m": peak_lifter_rate(r.segments), "max_overlap": r.max_overlap_fraction}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 1.5, 2.0, 3.0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "dem_coarse_grain.md")
    a = ap.parse_args(argv)
    base = sag_slice(a.quick)
    load0 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    rows = []
    for l in a.ratios:
        rows.append(run(base, l, a.threads))
        print(rows[-1], flush=True)
    ref = rows[0]
    load1 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    lines = ["# Coarse graining on a polydisperse SAG-type slice — `benchmarks/dem_coarse_grain.py`", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, {machine.description()}, {a.threads} thread(s), "
             f"load average {load0} before, {load1} after (wall times, which the load inflates). "
             f"Case `{base.name}` (see the script): settle {base.numerics.settle_s} s, spin-up "
             f"{base.numerics.spin_up_revolutions} and {base.numerics.measure_revolutions} measured revolutions, "
             "automatic time step. Errors against the first row.", "",
             "| l | particles | dt [s] | wall [s] | run time / l=1 | net power [W] | power error | "
             "wear rate [mm³/h] | wear error | peak lifter wear [mm³/(h m)] | peak error | max overlap / r |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = lambda k: f"{100 * (r[k] / ref[k] - 1):+.1f} %"
        lines.append(f"| {r['l']:g} | {r['particles']} | {r['dt_s']:.3g} | {r['wall_s']:.1f} | "
                     f"{r['wall_s'] / ref['wall_s']:.4f} | {r['power_W']:.1f} ± {r['power_se_W']:.1f} | {e('power_W')} | "
                     f"{r['wear_m3_s'] * 3.6e12:.4g} | {e('wear_m3_s')} | {r['peak_lifter_m3_s_m'] * 3.6e12:.4g} | "
                     f"{e('peak_lifter_m3_s_m')} | {r['max_overlap']:.3f} |")
    lines += ["", "Seed 004 reports 0.0196 x the particle-level run time at l = 3 (its Case 2, with a larger time "
              "step and recalibrated restitution and friction)."]
    if not a.quick:
        a.out.write_text("\n".join(lines) + "\n")
        a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
