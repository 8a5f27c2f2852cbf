"""Liner wear figures on the lab mill (seed 002) and the seed 000 SAG slice.

    python benchmarks/dem_wear.py lab       # four charges at 20 mm lifters, 20/25/30 mm lifters (~15 min)
    python benchmarks/dem_wear.py sweep     # ball-liner friction 0.05/0.10/0.30 and restitution 0.3/0.5/0.8
    python benchmarks/dem_wear.py sag       # seed 000 SAG slice, wear against angular position (~40 min)
    ... --quick                             # CI-sized runs (numbers not for quoting)

Each writes benchmarks/dem_wear_<part>.md (and .json with the raw numbers). Wear models: Archard with
seed 002's K = 3e-6 m^3/J and Finnie (c = 0.5, phi = 2, K = 2) with an assumed liner hardness of 500 HV
(seed 002 gives none; ratios between cases do not depend on it).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase, simulate  # noqa: E402
from milltwin.dem.case import WearSettings  # noqa: E402

WEAR = WearSettings(models=("archard", "finnie"), archard_k_m3_per_J=3e-6, liner_hardness_HV=500.0)
CASES = ROOT / "scenarios" / "cases"


def load(name, quick, **numerics):
    c = MillCase.from_toml(CASES / f"{name}.toml")
    c = replace(c, wear=WEAR)
    if quick:
        numerics.update(settle_s=0.1, spin_up_revolutions=0.3, measure_revolutions=0.3)
    return c.with_numerics(**numerics) if numerics else c


def with_liner_pair(case, **kw):
    pairs = dict(case.pairs)
    for key, p in case.pairs.items():
        if case.liner_material in key:
            pairs[key] = replace(p, **kw)
    return replace(case, pairs=pairs)


def row(label, r):
    reg = r.wear_by_model["archard"]["by_region_m3_s"]
    tot = r.wear_by_model["archard"]["total_m3_s"]
    fin = r.wear_by_model["finnie"]["total_m3_s"]
    return {"case": label, "particles": r.n_particles, "net_power_W": r.net_power_W, "net_power_se_W": r.net_power_se_W,
            "archard_m3_s": tot, "finnie_m3_s": fin, **{f"archard_{k}": v for k, v in reg.items()},
            "leading_over_trailing": reg["lifter_leading_face"] / reg["lifter_trailing_face"]
            if reg["lifter_trailing_face"] > 0 else float("nan"),
            "toe_deg": r.toe_angle_deg, "shoulder_deg": r.shoulder_angle_deg, "wall_s": r.wall_s}


def table(rows):
    h = ("| case | particles | net power [W] | Archard wear [mm³/h] | Finnie wear [mm³/h] | shell | leading face | "
         "top | trailing face | leading / trailing | toe [deg] | shoulder [deg] | wall [s] |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    f = 3.6e12  # m^3/s -> mm^3/h
    lines = []
    for d in rows:
        tot = d["archard_m3_s"]
        share = lambda k: f"{100 * d['archard_' + k] / tot:.1f} %"
        lines.append(f"| {d['case']} | {d['particles']} | {d['net_power_W']:.2f} ± {d['net_power_se_W']:.2f} | "
                     f"{tot * f:.4g} | {d['finnie_m3_s'] * f:.3g} | {share('shell')} | {share('lifter_leading_face')} | "
                     f"{share('lifter_top')} | {share('lifter_trailing_face')} | {d['leading_over_trailing']:.2f} | "
                     f"{d['toe_deg']:.1f} | {d['shoulder_deg']:.1f} | {d['wall_s']:.0f} |")
    return h + "\n".join(lines) + "\n"


def part_lab(quick):
    runs = [("Φ10, 20 mm lifters", "lab_ball_mill_305"), ("Φ20, 20 mm", "lab_ball_mill_305_phi20"),
            ("EQM, 20 mm", "lab_ball_mill_305_eqm"), ("OEM, 20 mm", "lab_ball_mill_305_oem"),
            ("Φ10, 25 mm lifters", "lab_ball_mill_305_h25"), ("Φ10, 30 mm lifters", "lab_ball_mill_305_h30")]
    return [row(label, simulate(load(name, quick), progress=True)) for label, name in runs]


def part_sweep(quick):
    base = load("lab_ball_mill_305", quick)
    rows = []
    for mu in (0.05, 0.10, 0.30):
        rows.append(row(f"ball–liner friction {mu}", simulate(with_liner_pair(base, sliding_friction=mu), progress=True)))
    for e in (0.3, 0.8):
        rows.append(row(f"ball–liner restitution {e}", simulate(with_liner_pair(base, restitution=e), progress=True)))
    return rows


def part_sag(quick):
    c = load("sag_10370x5190_slice", quick, **({} if quick else {"spin_up_revolutions": 1.0, "settle_s": 0.5}))
    # softened to E = 3e8 Pa for all materials (the case's 2e11 / 5e10 Pa need a 5.6e-6 s step and two
    # hours per revolution here; at 1e8 Pa overlaps passed half a radius), one revolution of spin-up
    # instead of the seed's four, two threads
    mats = {k: replace(v, youngs_modulus_Pa=min(v.youngs_modulus_Pa, 3e8)) for k, v in c.materials.items()}
    c = replace(c, materials=mats)
    r = simulate(c, progress=True, threads=2)
    out = {"by_angle": {k: np.asarray(v).tolist() for k, v in r.wear_by_angle.items()}, "row": row("seed 000 SAG slice", r)}
    return out


def angular_table(by_angle, width_deg=10.0):
    """Wear rate against the angular position of the contact (10 degree bins) and its peaks."""
    ang = np.asarray(by_angle["angle_deg"])
    lines = ["\n| angle from the bottom [deg] | Archard [% of total] | Finnie [% of total] |", "|---|---|---|"]
    edges = np.arange(-180.0, 180.0 + width_deg, width_deg)
    peaks = {}
    for model in ("archard", "finnie"):
        w = np.asarray(by_angle[f"wear_{model}_m3_s"])
        h = np.array([w[(ang >= lo) & (ang < hi)].sum() for lo, hi in zip(edges[:-1], edges[1:])]) / w.sum()
        peaks[model] = h
        sm = (np.roll(h, 1) + h + np.roll(h, -1)) / 3
        loc = [k for k in range(len(sm)) if sm[k] >= sm[k - 1] and sm[k] > sm[(k + 1) % len(sm)] and sm[k] > 0.2 * sm.max()]
        peaks[model + "_peaks"] = sorted(((edges[k] + width_deg / 2, sm[k] / sm.max()) for k in loc), key=lambda p: -p[1])
    for k in range(len(edges) - 1):
        if peaks["archard"][k] > 0.001 or peaks["finnie"][k] > 0.001:
            lines.append(f"| {edges[k]:.0f} to {edges[k + 1]:.0f} | {100 * peaks['archard'][k]:.1f} | "
                         f"{100 * peaks['finnie'][k]:.1f} |")
    for model in ("archard", "finnie"):
        lines.append(f"\n{model} peaks (3-bin smoothed, above 20 % of the highest): " + ", ".join(
            f"{a:.0f} deg ({r:.2f})" for a, r in peaks[model + "_peaks"]))
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=["lab", "sweep", "sag"])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.time()
    head = (f"Measured {time.strftime('%Y-%m-%d')} on {machine.description()} (one core per run; load average "
            f"{machine.load_average()} at the end)"
            f"{', QUICK sizes, not for quoting' if a.quick else ''}. Archard K = 3e-6 m³/J (seed 002), Finnie with "
            f"500 HV (assumed); wear rates for the simulated slice; region shares of the Archard wear.\n\n")
    if a.part == "sag":
        head += ("SAG slice softened to E = 3e8 Pa (all materials), settle 0.5 s, one revolution of spin-up, one "
                 "measured, two threads.\n\n")
    if a.part in ("lab", "sweep"):
        rows = part_lab(a.quick) if a.part == "lab" else part_sweep(a.quick)
        text = f"# Liner wear, lab mill: {a.part}\n\n" + head + table(rows)
        (ROOT / "benchmarks" / f"dem_wear_{a.part}.json").write_text(json.dumps(rows, indent=1, default=float))
    else:
        out = part_sag(a.quick)
        (ROOT / "benchmarks" / "dem_wear_sag.json").write_text(json.dumps(out, indent=1, default=float))
        text = "# Liner wear, seed 000 SAG slice\n\n" + head + table([out["row"]]) + angular_table(out["by_angle"])
    text += f"\nTotal wall time {time.time() - t0:.0f} s.\n"
    (ROOT / "benchmarks" / f"dem_wear_{a.part}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
