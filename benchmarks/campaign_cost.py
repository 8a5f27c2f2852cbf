"""What a liner-life campaign costs: the seed 004 SAG mill, coarse grained at l = 3, from a new liner to
40 % of the new lifter height, in ten equal steps of worn area, each step restarted from the previous
step's turning charge on the worn liner (results: campaign_cost.md).

The case is ``benchmarks/profile_campaign.py``'s (seed 004 Case 2 contacts, fs = 0.10, shear-impact wear at
370 HV, 1.35 m slice, automatic time step; settle 1 s, spin-up one revolution, each step measured over one
revolution after ``--respin`` revolutions on the worn liner). The lifters of that campaign reach 58.6 mm of
their new 152 mm (38.6 %) at a worn-area fraction of 0.25 (``profile_campaign/campaign.csv``), so the
campaign runs to 0.25 in 10 steps. Timed: the wall time of each step (from the row of the step before to
its own), with the threads the machine gives numba (``NUMBA_NUM_THREADS``), and the whole campaign.

``--respin-study`` measures how long the charge needs to settle on a changed liner: from the new liner's
settled, turning charge (settle, spin-up and one measured revolution, as the campaign's step 0), the
profile is worn by the campaign's first step (2.5 % of the wearable area at the measured rates), and the
next three revolutions are measured in blocks of a quarter revolution: net power and wear rate against
the time since the profile changed, against the same three revolutions on the unchanged liner (results
``campaign_respin.json``).

    python benchmarks/campaign_cost.py [--quick] [--respin 0.5] [--steps 10]
    python benchmarks/campaign_cost.py --respin-study [--quick]
    python benchmarks/campaign_cost.py --report      # campaign_cost.md from the two JSON files
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

import milltwin.dem.campaign as campaign_module  # noqa: E402
from profile_campaign import campaign_case  # noqa: E402

TO_FRACTION = 0.25          # 38.6 % of the new lifter height in profile_campaign/campaign.csv


def respin_study(case, quick: bool) -> dict:
    """Power and wear rate in quarter-revolution blocks after the profile changed, and on the unchanged
    liner from the same state (the two runs start from the same pickled simulation)."""
    import copy

    from milltwin.dem.campaign import default_backing_radius_m
    from milltwin.dem.profile_evolution import evolve_profile, wearable_area_m2
    from milltwin.dem.simulation import Simulation, measure, simulate

    sim = Simulation(case)
    res = simulate(case, simulation=sim)
    period = 2 * math.pi / case.speed_rad_s
    backing = default_backing_radius_m(case)
    a_wear = wearable_area_m2(case.profile, backing)
    rate = np.asarray(res.segments["wear_volume_rate_m3_s"])
    dt_op = 0.025 * a_wear * case.slice_length_m / rate.sum()
    worn = evolve_profile(sim.profile, rate * dt_op, case.slice_length_m, backing_radius_m=backing).profile
    n_blocks, per = (2, 0.01) if quick else (12, 0.25)
    n_steps = max(1, int(round(per * period / sim.dt)))
    out = {}
    for label in ("changed", "unchanged"):
        s = copy.deepcopy(sim)
        if label == "changed":
            s.set_profile(worn)
        rows = []
        for b in range(n_blocks):
            r = measure(s, n_steps)
            rows.append({"revolutions_since_change": (b + 1) * per, "net_power_W": r.net_power_W,
                         "wear_volume_rate_m3_s": r.wear_volume_rate_m3_s})
        out[label] = rows
    out["block_revolutions"] = per
    return out


def _late(rows, key, start_rev=1.0):
    v = np.array([r[key] for r in rows if r["revolutions_since_change"] > start_rev])
    return v.mean(), v.std(ddof=1) / math.sqrt(len(v)), v.std(ddof=1)


def write_report() -> str:
    """campaign_cost.md from campaign_cost.json and campaign_respin.json."""
    c = json.loads((ROOT / "benchmarks" / "campaign_cost.json").read_text())
    r = json.loads((ROOT / "benchmarks" / "campaign_respin.json").read_text())
    h0 = c["lifter_height_m"][0]
    lines = [
        "# Liner-life campaign cost: the seed 004 SAG mill (l = 3) from new to 40 % of the lifter height",
        "",
        f"Measured {c['finished_utc']} on {c['machine']}, numba threads: {c['threads']} (the other core ran "
        f"NMPC experiments; load average {c['load_average_end']} at the end). `python benchmarks/campaign_cost.py` "
        f"(its docstring gives the case): {c['particles']} particles, {c['steps']} steps of "
        f"{100 * c['to_fraction'] / c['steps']:.1f} % of the wearable area, each restarted from the previous step's "
        f"turning charge, {c['respin_revolutions']:g} revolution on the worn liner, then one measured.",
        "",
        f"**Whole campaign: {c['wall_s']:.0f} s ({c['wall_s'] / 60:.1f} min) on one core**, new lifter "
        f"{1e3 * h0:.1f} mm to {1e3 * c['lifter_height_m'][-1]:.1f} mm ({100 * c['lifter_height_m'][-1] / h0:.1f} % of "
        f"new; 40 % is passed between steps 9 and 10). Target: at most 20 min wall on the 2-core machine.",
        "",
        "| step | worn area fraction | operating hours | lifter height [mm] | of new | leading face [deg] | net power [MW] | "
        "wear rate [cm³/s] | step wall [s] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for k in range(len(c["worn_fraction"])):
        lines.append(f"| {k} | {c['worn_fraction'][k]:.3f} | {c['operating_h'][k]:.0f} | {1e3 * c['lifter_height_m'][k]:.1f} | "
                     f"{100 * c['lifter_height_m'][k] / h0:.0f} % | {c['lifter_leading_face_angle_deg'][k]:.1f} | "
                     f"{c['net_power_W'][k] / 1e6:.3f} ± {c['net_power_se_W'][k] / 1e6:.3f} | "
                     f"{1e6 * c['wear_volume_rate_m3_s'][k]:.3f} | {c['step_wall_s'][k]:.0f} |")
    lines += ["", "Step 0 includes settling (1 s) and one revolution of spin-up on the new liner.", "",
              "## Is half a revolution of re-spin enough?", "",
              f"Measured {r['finished_utc']} on {r['machine']} (one thread, load average {r['load_average_end']} at the "
              f"end), wall {r['wall_s']:.0f} s: from the settled, turning charge on the new liner, the profile worn by "
              "the first step (2.5 % of the wearable area), then three revolutions in quarter-revolution blocks; "
              "'unchanged' runs the same three revolutions from the same state on the new liner.", "",
              "| revolutions since the change | net power, worn liner [MW] | net power, unchanged [MW] | "
              "wear rate, worn [cm³/s] | wear rate, unchanged [cm³/s] |", "|---:|---:|---:|---:|---:|"]
    for a, b in zip(r["changed"], r["unchanged"]):
        lines.append(f"| {a['revolutions_since_change']:.2f} | {a['net_power_W'] / 1e6:.3f} | {b['net_power_W'] / 1e6:.3f} | "
                     f"{1e6 * a['wear_volume_rate_m3_s']:.3f} | {1e6 * b['wear_volume_rate_m3_s']:.3f} |")
    pm, pse, psd = _late(r["changed"], "net_power_W")
    wm, wse, wsd = _late(r["changed"], "wear_volume_rate_m3_s")
    first = r["changed"][:2]
    lines += ["",
              f"Worn liner, revolutions 1-3 (8 blocks): power {pm / 1e6:.3f} ± {pse / 1e6:.3f} MW (block SD "
              f"{psd / 1e6:.3f}), wear {1e6 * wm:.3f} ± {1e6 * wse:.3f} cm³/s (block SD {1e6 * wsd:.3f}). "
              f"The first quarter revolution after the change: power {(first[0]['net_power_W'] - pm) / psd:+.1f} block SD, "
              f"wear {(first[0]['wear_volume_rate_m3_s'] - wm) / wsd:+.1f} block SD from that mean; the second quarter "
              f"{(first[1]['net_power_W'] - pm) / psd:+.1f} and {(first[1]['wear_volume_rate_m3_s'] - wm) / wsd:+.1f}. "
              + (("So the charge relaxes to the changed liner within the first quarter revolution (the second is within "
                "2 block SD on both), and the campaign's half revolution of re-spin before each measured revolution is "
                "enough, with a quarter to spare.") if all(abs(first[1][k] - m) < 2 * sd for k, m, sd in
                                                          (("net_power_W", pm, psd), ("wear_volume_rate_m3_s", wm, wsd)))
               else "The second quarter revolution is still more than 2 block SD from the relaxed mean: half a "
                    "revolution of re-spin is not shown to be enough."), ""]
    text = "\n".join(lines)
    (ROOT / "benchmarks" / "campaign_cost.md").write_text(text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="CI-sized: 2 steps of a tenth of a revolution")
    ap.add_argument("--respin", type=float, default=0.5, help="revolutions on each worn liner before measuring")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--respin-study", action="store_true", help="power and wear against time since the profile changed")
    ap.add_argument("--report", action="store_true", help="write campaign_cost.md from the JSON files")
    a = ap.parse_args(argv)
    if a.report:
        print(write_report())
        return 0
    case = campaign_case()
    if a.quick:
        case = case.with_numerics(settle_s=0.05, spin_up_revolutions=0.02, measure_revolutions=0.02)
        a.steps = 2
    if a.respin_study:
        t0 = time.perf_counter()
        rec = respin_study(case, a.quick)
        rec.update({"machine": machine.description(), "load_average_end": machine.load_average(),
                    "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                    "wall_s": time.perf_counter() - t0})
        name = "campaign_respin_quick.json" if a.quick else "campaign_respin.json"
        (ROOT / "benchmarks" / name).write_text(json.dumps(rec, indent=1))
        print(json.dumps(rec, indent=1))
        return 0
    tag = "campaign_cost_quick" if a.quick else "campaign_cost"
    out = ROOT / "benchmarks" / tag
    stamps = []
    append = campaign_module._append_row

    def timed_append(work, row):
        stamps.append(time.perf_counter())
        append(work, row)

    campaign_module._append_row = timed_append
    t0 = time.perf_counter()
    table = campaign_module.wear_campaign(case, TO_FRACTION * (0.1 if a.quick else 1.0), a.steps, out,
                                          progress=False, respin_revolutions=a.respin * (0.04 if a.quick else 1.0),
                                          resume=True, overwrite=a.quick)
    wall = time.perf_counter() - t0
    step_wall = [stamps[0] - t0] + [b - a_ for a_, b in zip(stamps, stamps[1:])]
    rec = {"machine": machine.description(), "load_average_end": machine.load_average(),
           "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "threads": os.environ.get("NUMBA_NUM_THREADS", "all"),
           "respin_revolutions": a.respin, "steps": a.steps, "to_fraction": TO_FRACTION, "wall_s": wall,
           "step_wall_s": step_wall, "particles": case.n_particles,
           "lifter_height_m": table["lifter_height_m"].tolist(),
           "lifter_leading_face_angle_deg": table["lifter_leading_face_angle_deg"].tolist(),
           "net_power_W": table["net_power_W"].tolist(), "net_power_se_W": table["net_power_se_W"].tolist(),
           "wear_volume_rate_m3_s": table["wear_volume_rate_m3_s"].tolist(),
           "worn_fraction": table["worn_fraction"].tolist(), "operating_h": table["operating_h"].tolist()}
    (ROOT / "benchmarks" / f"{tag}.json").write_text(json.dumps(rec, indent=1))
    print(json.dumps({k: rec[k] for k in ("wall_s", "step_wall_s", "lifter_height_m")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
