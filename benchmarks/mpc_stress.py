"""NMPC stress test: seeded random closed-loop scenarios for the NMPC (results: mpc_stress.md).

Each scenario (seed = 100000 + i, reproducible): hardness steps and drifts (0.7-1.5), feed changes
(150-330 t/h), sensor noise and bias (power, load cell, speed, feed), plant/model mismatch (the simulator's
table is the analytic seed-003 table with perturbed power scale +-5 %, useful-power peak speed and its shift
with wear, and wear scale 0.8-1.25; the controller keeps the nominal table), extreme initial states (speed
0.50-0.95 of critical, i.e. outside the 0.60-0.90 band, ore holdup at charge fillings 0.31-0.52, i.e.
2.5-55.3 t, hardness 0.7-1.5, liner 0-0.9), 10 minutes at 30 s with the EKF in the loop. The controller's
plant has the standard soft holdup band (``mpc_8h.standard_plant``: 10.1-40.2 t, charge fillings
0.34-0.46). Counted: hard-limit violations of the setpoint (speed band, ramp, model torque/current/power at
the estimate), NaNs, solver failures and fallbacks.

    python benchmarks/mpc_stress.py            # 1,000 scenarios
    python benchmarks/mpc_stress.py --quick    # 20 scenarios
"""
from __future__ import annotations

import argparse
import os
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
import _machine as machine  # noqa: E402

from milltwin.mpc import (EKF, NMPC, Disturbances, MillSimulator, NMPCSettings, ReducedDrive, analytic_mill_table,  # noqa: E402
                 run_closed_loop)
from milltwin.mpc.sim import truth_plant  # noqa: E402
from milltwin.mpc.tables import AnalyticMill  # noqa: E402
from mpc_8h import BAND_FILLING, standard_plant  # noqa: E402


_DRIVES: dict = {}


def scenario(i, plant, ctl, pool, ekf):
    rng = np.random.default_rng(100000 + i)
    j = int(rng.integers(len(pool)))
    truth = pool[j]
    wc = plant.critical_speed_rad_s
    if j not in _DRIVES:             # one drive per truth table, reset by each simulator
        _DRIVES[j] = ReducedDrive(truth_plant(truth))
    sim = MillSimulator(truth, drive=_DRIVES[j], speed_rad_s=rng.uniform(0.5, 0.95) * wc,
                        ore_holdup_kg=plant.charge.holdup_at_filling(rng.uniform(0.31, 0.52)),
                        hardness=rng.uniform(0.7, 1.5), liner_state=rng.uniform(0, 0.9))
    ctl.reset()
    ekf.reset(holdup0_kg=plant.charge.holdup_at_filling(0.40), hardness0=1.0)
    dur = 600.0
    return run_closed_loop(ctl, sim, ekf, Disturbances.random(rng, dur), dur, 30.0, seed=i).kpis


def report(a, n_done, n, agg, worst, t0, plant):
    wall = time.perf_counter() - t0
    lo_t, hi_t = (m / 1e3 for m in plant.economics.band_kg())
    top_t = plant.charge.holdup_at_filling(0.52) / 1e3
    n_req = n
    n = n_done
    rate = agg["solver_failures"] / agg["steps"]
    lines = [
        "# NMPC stress test", "",
        f"`python benchmarks/mpc_stress.py{' --quick' if a.quick else ''}"
        f"{' --real-time-iteration' if a.real_time_iteration else ''}` — {n} seeded scenarios (seeds "
        f"100000..{100000 + n - 1}), 10 min each at 30 s (20 steps), EKF in the loop, solver `{a.solver}`"
        f"{' (real-time iteration: one SQP iteration per step)' if a.real_time_iteration else ''}, "
        f"horizon 20. Machine: {machine.description()} (load average "
        f"{os.getloadavg()[0]:.1f} when written); wall {wall:.0f} s.",
        "Tables: ANALYTIC seed-003 tables (`mpc.tables.analytic_mill_table`), the plant's drawn from 40 perturbed "
        "ones; not DEM tables.", "",
        "| measure | value |", "|---|---|",
        f"| scenarios | {n} of {n_req} requested{'' if n == n_req else ' (partial: the file is rewritten every 50)'} |",
        f"| controller steps | {agg['steps']} |",
        f"| hard-limit violations (setpoint: band, ramp, model torque/current/power) | {agg['hard_limit_violations']} |",
        f"| NaN values in the time series | {agg['nan_count']} |",
        f"| SQP failures (steps; each then solved once more by IPOPT) | {agg['primary_solver_failures']} "
        f"({100 * agg['primary_solver_failures'] / agg['steps']:.2f} % of steps) |",
        f"| rescued by IPOPT | {agg['rescued_by_ipopt']} |",
        f"| solver failures (steps without a solution) | {agg['solver_failures']} ({100 * rate:.2f} % of steps) |",
        f"| scenarios with at least one failure | {agg['scenarios_with_failure']} |",
        f"| fallbacks used (shifted plan or hold) | {agg['fallbacks']} |",
        f"| true-plant constraint time (holdup outside band or plant current/power above limit) | "
        f"{agg['constraint_violation_time_s'] / 3600:.1f} h of {agg['steps'] * 30 / 3600:.1f} h |",
        f"| feed refused at the interlock | {agg['feed_lost_t']:.0f} t |", "",
        f"The constraint time is mostly the extreme initial holdups (up to {top_t:.1f} t, charge filling 0.52, "
        f"against a {lo_t:.1f}-{hi_t:.1f} t band, charge filling {BAND_FILLING[0]:.2f}-{BAND_FILLING[1]:.2f}) "
        "being brought back into the band, which takes minutes at any admissible speed.", "",
    ]
    if worst:
        lines += ["Scenarios with failures (seed index, failed steps, fallbacks): "
                  + ", ".join(f"{i}: {f}/{b}" for i, f, b in worst[:30]), ""]
    Path(a.out).write_text("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 scenarios")
    ap.add_argument("-n", type=int, default=1000)
    ap.add_argument("--solver", default="sqp")
    ap.add_argument("--real-time-iteration", action="store_true",
                    help="one SQP iteration per step (NMPCSettings.real_time_iteration)")
    ap.add_argument("--out", default=None, help="default mpc_stress.md (mpc_stress_rti.md with --real-time-iteration)")
    a = ap.parse_args(argv)
    if a.out is None:
        a.out = str(HERE / ("mpc_stress_rti.md" if a.real_time_iteration else "mpc_stress.md"))
    n = 20 if a.quick else a.n
    t0 = time.perf_counter()
    table = analytic_mill_table()
    plant = standard_plant(table)
    ctl = NMPC(plant, NMPCSettings(horizon=20, solver=a.solver, real_time_iteration=a.real_time_iteration))
    # 40 perturbed truth tables (drawn per scenario), seeded
    prng = np.random.default_rng(7)
    pool = [plant.with_table(analytic_mill_table(AnalyticMill(
        power_scale=prng.uniform(0.95, 1.05), useful_peak_shift_per_w=prng.uniform(0.04, 0.12),
        wear_scale=prng.uniform(0.8, 1.25), useful_peak_speed=prng.uniform(0.66, 0.70)))) for _ in range(40)]
    agg = {"hard_limit_violations": 0, "nan_count": 0, "solver_failures": 0, "fallbacks": 0, "steps": 0,
           "primary_solver_failures": 0, "rescued_by_ipopt": 0,
           "constraint_violation_time_s": 0.0, "scenarios_with_failure": 0, "feed_lost_t": 0.0}
    worst = []
    ekf = EKF(plant)
    for i in range(n):
        k = scenario(i, plant, ctl, pool, ekf)
        for key in ("hard_limit_violations", "nan_count", "solver_failures", "fallbacks", "constraint_violation_time_s",
                    "feed_lost_t", "primary_solver_failures", "rescued_by_ipopt"):
            agg[key] += k[key]
        agg["steps"] += 20
        agg["scenarios_with_failure"] += k["solver_failures"] > 0
        if k["solver_failures"]:
            worst.append((i, k["solver_failures"], k["fallbacks"]))
        if (i + 1) % 50 == 0:
            print(f"{i + 1}/{n} {agg} {time.perf_counter() - t0:.0f} s", flush=True)
            report(a, i + 1, n, agg, worst, t0, plant)
    report(a, n, n, agg, worst, t0, plant)
    print(json.dumps(agg))
    return 0 if agg["hard_limit_violations"] == 0 and agg["nan_count"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
