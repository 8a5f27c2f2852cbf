"""The standard 8-hour disturbance scenario for NMPC, PI control of power and fixed speed
(results: mpc_8h.md), and run time against closed-loop cost for horizon, sample time and solver tolerance
(results: mpc_tradeoff.md, ``--tradeoff``).

Scenario (:meth:`mpc.Disturbances.standard_8h`): hardness 1.00; 1.15 from 1 h; drifting to 0.85 between 3 h
and 5 h; 1.25 from 6.5 h; feed 250 t/h, 270 t/h from 2 h, 230 t/h from 5.5 h; sensor noise (power 20 kW,
load cell 1 t, speed 1e-4 rad/s, feed 2 t/h). Plant/model mismatch: the simulator's table has 3 % more
power, its useful-power peak 0.01 of critical higher and 10 % more wear than the controller's. Drive:
drive_models' reduced V/f drive (:class:`mpc.ReducedDrive`). All controllers see the EKF's ore holdup and
hardness (the PI uses the measured power). Start: 75 % of critical, the holdup at charge filling 0.40
(25.2 t), new liner. Soft band of the holdup (:func:`standard_plant`): the holdup at charge fillings
0.34-0.46 (10.1-40.2 t), 200 currency/h per 0.01 of filling (79.5 per tonne) outside it.

    python benchmarks/mpc_8h.py [--quick] [--tradeoff]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
import _machine as machine  # noqa: E402

from milltwin.millbase.charge import ChargeModel  # noqa: E402
from milltwin.millbase.mill import MillDescription  # noqa: E402
from milltwin.mpc import (EKF, NMPC, Disturbances, EconomicSettings, FixedSpeed, MillSimulator, NMPCSettings,  # noqa: E402
                 OreSettings, PISettings, PowerPI, analytic_mill_table, run_closed_loop, seed003_plant)
from milltwin.mpc.tables import AnalyticMill  # noqa: E402

TRUTH = AnalyticMill(power_scale=1.03, useful_peak_speed=0.69, wear_scale=1.10)
BAND_FILLING = (0.34, 0.46)          # charge fillings at the ends of the standard soft band of the holdup
PENALTY_PER_H_PER_0_01 = 200.0       # currency/h per 0.01 of filling outside it


def standard_plant(table):
    """The analytic seed-003 plant with the standard soft band of the ore holdup: the holdup at charge
    fillings 0.34-0.46 of the default charge (ore at 1900 kg/m^3 stacked above the 0.30 ball bed,
    :class:`millbase.charge.ChargeModel`), penalised by 200 currency/h per 0.01 of filling outside it, i.e.
    per 0.01 x 1900 kg/m^3 x V of ore (as currency/h per tonne)."""
    o = OreSettings()
    ch = ChargeModel.from_table(table.meta, o.ball_filling_fraction, MillDescription.from_meta(table.meta).volume_m3,
                                o.ore_bulk_density_kg_m3)
    t_per_0_01 = 0.01 * ch.ore_bulk_density_kg_m3 * ch.mill_volume_m3 / 1000.0
    econ = EconomicSettings(holdup_min_kg=ch.holdup_at_filling(BAND_FILLING[0]),
                            holdup_max_kg=ch.holdup_at_filling(BAND_FILLING[1]),
                            holdup_penalty_per_h=PENALTY_PER_H_PER_0_01 / t_per_0_01)
    return seed003_plant(table, ore=o, economics=econ)


def run(controller, plant, truth_plant, duration_s, dt, seed=1):
    M0 = plant.charge.holdup_at_filling(0.40)
    sim = MillSimulator(truth_plant, speed_rad_s=0.75 * plant.critical_speed_rad_s, ore_holdup_kg=M0)
    ekf = EKF(plant, holdup0_kg=M0, hardness0=1.0)
    t0 = time.perf_counter()
    r = run_closed_loop(controller, sim, ekf, Disturbances.standard_8h(), duration_s, dt, seed=seed)
    return r, time.perf_counter() - t0


def kpi_row(name, k, wall):
    return (f"| {name} | {k['throughput_t_h']:.1f} | {k['specific_energy_kWh_t']:.3f} | "
            f"{k['liner_wear_g_per_t']:.2f} | {k['constraint_violation_time_s'] / 60:.1f} | {k['feed_lost_t']:.1f} | "
            f"{k['cost_per_t']:.4f} | {k['hard_limit_violations']} | {k['solver_failures']} | {k['fallbacks']} | "
            f"{k['mean_solve_time_ms']:.1f} | {wall:.0f} |")


HEADER = ("| controller | throughput t/h | kWh/t | liner wear g/t | constraint time min | feed refused t | "
          "cost per t [currency] | hard-limit violations | solver failures | fallbacks | mean solve ms | run s |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 hours instead of 8")
    ap.add_argument("--tradeoff", action="store_true", help="run time against closed-loop cost")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    plant = standard_plant(analytic_mill_table())
    truth = plant.with_table(analytic_mill_table(TRUTH))
    wc = plant.critical_speed_rad_s
    dur = 2 * 3600.0 if a.quick else 8 * 3600.0
    lines = []
    if not a.tradeoff:
        out = Path(a.out or HERE / "mpc_8h.md")
        rows = []
        nmpc = NMPC(plant, NMPCSettings(horizon=20, sample_time_s=30.0, solver="sqp"))
        r_n, w_n = run(nmpc, plant, truth, dur, 30.0)
        rows.append(kpi_row("economic NMPC (SQP + qpOASES, N = 20, 30 s)", r_n.kpis, w_n))
        # the fastest setting (benchmarks/mpc_solve_time.md): one SQP iteration per step, compiled
        rti = NMPC(plant, NMPCSettings(horizon=20, sample_time_s=30.0, solver="sqp", codegen=True,
                                       real_time_iteration=True))
        r_r, w_r = run(rti, plant, truth, dur, 30.0)
        rows.append(kpi_row("economic NMPC, real-time iteration (SQP + qpOASES + gcc, N = 20, 30 s)", r_r.kpis, w_r))
        P_set = float(np.median(r_n.frame.power_W))
        pi = PowerPI(plant, PISettings(power_setpoint_W=P_set, gain_rad_s_per_W=1e-7, integral_time_s=300.0))
        r_p, w_p = run(pi, plant, truth, dur, 30.0)
        rows.append(kpi_row(f"PI on power (setpoint {P_set / 1e6:.3f} MW = NMPC median)", r_p.kpis, w_p))
        for frac in (0.70, 0.75):
            f = FixedSpeed(plant, frac * wc)
            r_f, w_f = run(f, plant, truth, dur, 30.0)
            rows.append(kpi_row(f"fixed speed {100 * frac:.0f} % of critical", r_f.kpis, w_f))
        nm = r_n.frame
        lo_t, hi_t = (m / 1e3 for m in plant.economics.band_kg())
        lines += ["# Standard 8-hour disturbance scenario", "",
                  f"`python benchmarks/mpc_8h.py{' --quick' if a.quick else ''}` — {dur / 3600:.0f} h, "
                  f"{machine.description()}; load average {load0[0]:.2f} at start, "
                  f"{os.getloadavg()[0]:.2f} at end. ANALYTIC seed-003 tables (not DEM); the plant's is "
                  f"perturbed ({TRUTH.power_scale:.2f} x power, useful peak at {TRUTH.useful_peak_speed}, "
                  f"{TRUTH.wear_scale:.2f} x wear). Prices: 80 /MWh, 600,000 per relining of the wearable "
                  f"liner volume, ore 3 /t. Constraint time: true ore holdup outside {lo_t:.1f}-{hi_t:.1f} t "
                  f"(charge filling {BAND_FILLING[0]:.2f}-{BAND_FILLING[1]:.2f}) or plant current/torque/power "
                  "above limit.", "", *HEADER, *rows, "",
                  f"NMPC speed over the shift: {nm.speed_setpoint_rad_s.min() / wc:.3f}-"
                  f"{nm.speed_setpoint_rad_s.max() / wc:.3f} of critical; EKF holdup error max "
                  f"{np.max(np.abs(nm.ore_holdup_estimate_kg - nm.ore_holdup_kg)) / 1e3:.2f} t, hardness error max "
                  f"{np.max(np.abs(nm.hardness_estimate - nm.hardness)):.3f} (largest just after the steps).", ""]
        hourly = nm.iloc[119::120]
        lines += ["NMPC, hourly samples:", "", "| time h | speed / critical | ore holdup t | holdup est. t | "
                  "charge filling | hardness | hardness est. | power MW | throughput t/h |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for _, q in hourly.iterrows():
            lines.append(f"| {q.time_s / 3600:.1f} | {q.speed_setpoint_rad_s / wc:.3f} | {q.ore_holdup_kg / 1e3:.2f} | "
                         f"{q.ore_holdup_estimate_kg / 1e3:.2f} | {q.charge_filling:.3f} | {q.hardness:.3f} | "
                         f"{q.hardness_estimate:.3f} | {q.power_W / 1e6:.3f} | {q.throughput_t_h:.1f} |")
        lines.append("")
    else:
        out = Path(a.out or HERE / "mpc_tradeoff.md")
        dur = 2 * 3600.0 if a.quick else 4 * 3600.0
        configs = [("horizon", N, dict(horizon=N)) for N in (5, 10, 20, 40)]
        configs += [("sample time s", dt, dict(sample_time_s=dt)) for dt in (15.0, 60.0)]
        configs += [("tolerance", tol, dict(tol=tol)) for tol in (1e-3, 1e-8)]
        rows = []
        for what, val, kw in configs:
            s = dict(horizon=20, sample_time_s=30.0, solver="sqp", tol=1e-6)
            s.update(kw)
            c = NMPC(plant, NMPCSettings(**s))
            r, wall = run(c, plant, truth, dur, s["sample_time_s"])
            k = r.kpis
            t = r.frame.solve_time_s.values[1:] * 1e3
            rows.append(f"| {what} = {val} | {s['horizon'] * s['sample_time_s'] / 60:.1f} | {np.median(t):.1f} | "
                        f"{np.percentile(t, 95):.1f} | {t.sum() / 1e3:.1f} | {k['cost_per_t']:.5f} | "
                        f"{k['specific_energy_kWh_t']:.3f} | {k['constraint_violation_time_s'] / 60:.1f} | "
                        f"{k['solver_failures']} |")
            print(rows[-1], flush=True)
        lines += ["# Run time against closed-loop cost", "",
                  f"`python benchmarks/mpc_8h.py --tradeoff{' --quick' if a.quick else ''}` — the first "
                  f"{dur / 3600:.0f} h of the standard scenario, SQP + qpOASES, default N = 20, 30 s, tol 1e-6, "
                  f"one setting changed per row. {machine.description()}; load average "
                  f"{load0[0]:.2f} at start, {os.getloadavg()[0]:.2f} at end. ANALYTIC tables.", "",
                  "| setting | horizon length min | median solve ms | p95 solve ms | total solve s | cost per t | "
                  "kWh/t | constraint time min | solver failures |", "|---|---|---|---|---|---|---|---|---|",
                  *rows, ""]
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
