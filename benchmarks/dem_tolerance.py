"""Run time against error: the measured table behind ``milltwin dem run --tolerance``.

Reference: ``lab_ball_mill_305_phi20`` (551 x 20 mm balls, seeded random packing, Hertz-Mindlin, dt =
2.4e-5 s, skin 2 mm, Archard wear with seed 002's K = 3e-6 m^3/J) spun up 2 revolutions and measured over ``--ref-revs`` (2) revolutions. Then one
parameter at a time (``dem.tolerance.SETTINGS``), each run with the same recipe: wall time (one thread)
and the relative error against the reference in net power and Archard wear rate (both for the mill
length, so that a shorter slice compares), toe and shoulder angle
(angles: change / the reference's shoulder - toe extent). Writes ``dem/tolerance_table.json`` (read by
``dem.tolerance``) and ``benchmarks/dem_tolerance.md``.

    python benchmarks/dem_tolerance.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase, simulate  # noqa: E402
from milltwin.dem import tolerance as T  # noqa: E402
from milltwin.dem.simulation import choose_time_step  # noqa: E402

TIERS = [0.02, 0.05, 0.10]
VARIANTS = [("time_step_factor", 2.0), ("time_step_factor", 4.0), ("skin_factor", 0.1), ("skin_factor", 0.4),
            ("slice_length_factor", 0.5), ("measure_revolutions", 1.0), ("measure_revolutions", 0.5),
            ("measure_revolutions", 0.25), ("coarse_grain_ratio", 1.5), ("coarse_grain_ratio", 2.0),
            ("stiffness_factor", 0.1), ("stiffness_factor", 0.01)]


def metrics(r):
    # per mill length (the slice-length setting changes the slice, not the mill)
    scale = r.full_length_m / r.slice_length_m
    return {"power": r.net_power_full_length_W, "power_se": r.net_power_full_length_se_W,
            "wear": r.wear_volume_rate_m3_s * scale,
            "toe": r.toe_angle_deg, "shoulder": r.shoulder_angle_deg, "wall_s": r.wall_s, "steps": r.steps,
            "particles": r.n_particles, "dt_s": r.dt_s, "max_overlap": r.max_overlap_fraction}


def timed(case):
    """Run and measure; the CPU time of this (single-threaded) process is the cost: unlike the wall time
    it does not depend on what else runs on the machine."""
    c0 = time.process_time()
    r = simulate(case)
    return {**metrics(r), "cpu_s": time.process_time() - c0}


def errors(m, ref):
    span = ref["shoulder"] - ref["toe"]
    return {"power": abs(m["power"] / ref["power"] - 1.0), "wear": abs(m["wear"] / ref["wear"] - 1.0),
            "toe": abs(m["toe"] - ref["toe"]) / span, "shoulder": abs(m["shoulder"] - ref["shoulder"]) / span}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short runs (a test of the script, not data)")
    ap.add_argument("--ref-revs", type=float, default=2.0)
    ap.add_argument("--only", nargs="*", default=None, help="parameters to vary (default all)")
    a = ap.parse_args(argv)
    base = MillCase.from_toml(ROOT / "scenarios" / "cases" / "lab_ball_mill_305_phi20.toml")
    spin, meas = (0.2, 0.2) if a.quick else (2.0, a.ref_revs)
    base = base.with_numerics(spin_up_revolutions=spin, measure_revolutions=meas, spin_up_ramp_revolutions=0.0)
    # Archard wear with seed 002's K (as the lab case) so that the wear rate has an error too
    base = replace(base, spectra=replace(base.spectra, record=False),
                   wear=replace(base.wear, models=("archard",), archard_k_m3_per_J=3e-6))
    load0 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    ref = timed(base)
    ts = choose_time_step(base)
    ref.update(dt_over_limit=ts.dt_s / ts.stability_limit_s, stability_limit_s=ts.stability_limit_s)
    print("reference", ref, flush=True)
    rows = []
    for p, v in VARIANTS:
        if a.only and p not in a.only:
            continue
        if p == "measure_revolutions" and a.quick:
            v = v * 0.2
        m = timed(T.apply(base, {p: v}, False))            # dt x f of the reference's own step
        row = {"parameter": p, "value": v, "speedup": ref["cpu_s"] / m["cpu_s"], "errors": errors(m, ref), **m}
        rows.append(row)
        print(row, flush=True)
    load1 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    table = {"case": base.name, "reference": ref, "tiers": TIERS, "rows": rows,
             "measured_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "load": [load0, load1],
             "recipe": {"settle_s": base.numerics.settle_s, "spin_up_revolutions": spin, "measure_revolutions": meas}}
    lines = ["# Run time against error — `benchmarks/dem_tolerance.py`", "",
             f"Measured {table['measured_utc']} UTC, {machine.description()}, one thread, load average {load0} before, "
             f"{load1} after (speed-ups are ratios of this process's CPU times, which the load does not inflate). Reference "
             f"`{base.name}`: {ref['particles']} balls, dt {ref['dt_s']:.3g} s, spin-up {spin}, measured {meas} "
             f"revolutions: power {ref['power']:.2f} ± {ref['power_se']:.2f} W (the noise floor of every error "
             f"below: {100 * ref['power_se'] / ref['power']:.1f} % in power), toe {ref['toe']:.1f}°, shoulder "
             f"{ref['shoulder']:.1f}°, CPU {ref['cpu_s']:.1f} s. Angle errors are the change over the charge's "
             "angular extent (shoulder − toe).", "",
             "| parameter | value | CPU [s] | speed-up | power | wear | toe | shoulder | max overlap / r |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["errors"]
        lines.append(f"| {r['parameter']} | {r['value']:g} | {r['cpu_s']:.1f} | {r['speedup']:.2f} | "
                     f"{100 * e['power']:.1f} % | {100 * e['wear']:.1f} % | {100 * e['toe']:.1f} % | "
                     f"{100 * e['shoulder']:.1f} % | {r['max_overlap']:.3f} |")
    lines += ["", "What `milltwin dem run --tolerance T` picks (fastest combination whose summed errors stay within T "
              "in every quantity; `dem.tolerance`):", ""]
    for t in TIERS:
        lines.append(f"- {T.choose(t, base, table).describe()}")
    if not a.quick:
        T.TABLE_PATH.write_text(json.dumps(table, indent=1))
        (ROOT / "benchmarks" / "dem_tolerance.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
