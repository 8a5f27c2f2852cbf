"""DEM reference figures: net power (mean +- standard error), charge shape and speed of the shipped cases,
next to Morrell (1996) and Hogg–Fuerstenau (1972) for the same mill and the published / peer values.

    python benchmarks/dem_reference.py                 # full runs (lab mill ~4 min, MSHTS soft ~8 min)
    python benchmarks/dem_reference.py --quick         # shortened runs (CI-sized; figures not for quoting)
    python benchmarks/dem_reference.py --reuse runs    # take DIR/*/result.json whose case hash matches

Writes ``benchmarks/dem_reference.md`` (a markdown table with the date and machine) and prints it.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from milltwin.dem import MillCase, simulate  # noqa: E402
import _machine  # noqa: E402

CASES = {
    "lab_ball_mill_305": "LIGGGHTS 42.06 +- 0.69 W, LAMMPS 42.08 W (benchmarks/peers/README.md, same start positions)",
    "mshts_5500x6500_slice_soft": "seed 003: 3.2e5 W for its 0.4 m slice, 3.25 MW for the mill (Sec. 4.2.1)",
}


def machine() -> str:
    return (f"{_machine.description()}, Python {platform.python_version()}, load average "
            f"{_machine.load_average()} at the end")


def run_case(name, quick, reuse):
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / f"{name}.toml")
    if quick:
        case = case.with_numerics(settle_s=min(case.numerics.settle_s, 0.2), spin_up_revolutions=0.3,
                                  measure_revolutions=0.2)
    if reuse:
        for p in Path(reuse).glob("*/result.json"):
            d = json.loads(p.read_text())
            if d.get("case_hash") == case.hash():
                return d, str(p)
    r = simulate(case, progress=True)
    return r.summary_dict(), "this run"


def table(rows) -> str:
    head = ("| case | particles | dt [s] | net power, slice [W] | gravity check [W] | Morrell [W] | "
            "Hogg–Fuerstenau [W] | full length [W] | toe [deg] | shoulder [deg] | particle-steps/s | wall [s] | "
            "reference |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    out = []
    for name, d, src in rows:
        ref = d["reference_power_W"]
        out.append(
            f"| {name} | {d['n_particles']} | {d['dt_s']:.3g} | {d['net_power_W']:.4g} ± {d['net_power_se_W']:.2g} | "
            f"{d['gravity_torque_power_W']:.4g} | {ref.get('morrell_W', float('nan')):.4g} | "
            f"{ref['hogg_fuerstenau_W']:.4g} | {d['net_power_full_length_W']:.4g} | {d['toe_angle_deg']:.1f} | "
            f"{d['shoulder_angle_deg']:.1f} | {d['particle_steps_per_s']:.3g} | {d['wall_s']:.0f} | "
            f"{CASES[name]} |")
    return head + "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shortened runs for CI; numbers not for quoting")
    ap.add_argument("--reuse", help="directory of earlier `milltwin dem run` outputs to take results from")
    ap.add_argument("--cases", nargs="*", default=list(CASES), help="subset of cases")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "dem_reference.md"))
    args = ap.parse_args(argv)
    rows = []
    for name in args.cases:
        d, src = run_case(name, args.quick, args.reuse)
        rows.append((name, d, src))
    text = (f"# DEM reference figures\n\nMeasured {time.strftime('%Y-%m-%d')} on {machine()}, one core "
            f"(single-threaded kernels){' — QUICK sizes, not for quoting' if args.quick else ''}.\n"
            f"Powers for the simulated slice unless 'full length'; Morrell and Hogg–Fuerstenau (dynamic angle of "
            f"repose 35°) for the same slice and charge (bulk density from the simulated charge, porosity 0.4). "
            f"Angles from the downward vertical, rising side positive. Sources: "
            + ", ".join(f"{n}: {s}" for n, _, s in rows) + ".\n\n" + table(rows))
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
