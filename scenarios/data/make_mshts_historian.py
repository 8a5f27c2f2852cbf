"""Write the SYNTHETIC historian export of the MSHTS 5500 x 6500 mill (seed 003): one week at 1-minute
samples, with the bad data a real export has. Not plant data.

    python scenarios/data/make_mshts_historian.py      # writes the three files below (seed 20270301)

* ``mshts_5500x6500_historian_week_SYNTHETIC.csv``: the export the plant_tracking scenario reads
  (time in the plant's zone, +08:00; speed in rpm, motor power in kW, feed in t/h, mill weight in t,
  water in m^3/h, sound in dB);
* ``mshts_5500x6500_historian_week_SYNTHETIC_truth.csv``: the hidden truth every 10 minutes (ore holdup,
  hardness, the table's power bias, net and electrical power, liner state);
* ``mshts_5500x6500_historian_week_SYNTHETIC_injected.json``: every bad-data case put in, with its count.

The plant here is not the tracker's model:

* power: the DEM table's net power at the speed, the 42 % ball loading and the liner state, times the
  charge-mass factor of the holdup (millbase.charge, the table's own reading), plus a hidden bias that drifts
  from +120 kW to +200 kW over the week (the table's power against the plant's: ``BIAS_*``);
* the motor's electrical power from the dq drive (drive_models' seed-003 V/f drive with the 5th-order dq
  motor, at its steady state for each speed and mill power: the motor's own efficiency, which moves with
  load and speed, where the tracker assumes the reduced drive's efficiency at one point);
* the charge: ``dM/dt = F - G``, ``G = k P phi(M) / (e_b H)`` with the ore hardness H stepping 1.00 ->
  1.12 (30 h) -> 0.95 (100 h) -> 1.05 (140 h), integrated at 10 s; the operator's weight loop sets the
  feed (a PI on the measured weight towards 60 t of ore, the plant's holdup, seed 003 Sec. 3.2) with the
  feeder's own noise; speeds set by the operator at a few times in the week within 70-76 % of critical;
* sensors: noise (power 15 kW, weight 0.4 t, feed 3 t/h, speed 0.02 rpm, 1 sigma), samples at 30 s past
  each minute with +/-5 s jitter.

Bad data put in (the injected file gives the counts): rows with an unreadable time; a block of rows out of
order and rows duplicated; NaN samples and a NaN run on the feed; power and weight spikes; a power
transmitter frozen for 3 h; sentinel values out of range (weight -999 t, feed 9999 t/h); a 2 h outage
with no rows; 1 % of the rows lost at random; the weight tag empty for a whole calendar day (day 6).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
NAME = "mshts_5500x6500_historian_week_SYNTHETIC"
TABLE = HERE.parent / "tables" / "mshts_5500x6500.npz"
START = "2027-03-01T00:00:00+08:00"
DAYS = 7
DT_S = 10.0                      # integration step
BALL_LOADING = 0.42              # seed 003 Sec. 3.2
HOLDUP_KG = 60000.0              # seed 003 Sec. 3.2: 60 t of ore in the 6 m drum
E_SP_KWH_T = 10.4                # the scenarios' specific energy (assumed; mshts_5500x6500_closed_loop_fmu.toml)
HALF_SAT_KG = 10e3               # holdup kinetics (mpc.OreSettings default, stated in the scenario)
WEAR_K = 2.87e-7                 # the scenarios' wear scale factor
W0 = 0.15                        # liner state at the start
BIAS_START_W, BIAS_END_W = 120e3, 200e3
HARDNESS = [(0.0, 1.00), (30.0, 1.12), (100.0, 0.95), (140.0, 1.05)]      # (h, H)
SPEEDS = [(0.0, 0.747), (20.0, 0.72), (52.0, 0.76), (84.0, 0.747), (120.0, 0.70), (150.0, 0.735)]  # (h, fraction)
NOISE = {"power_W": 15e3, "weight_kg": 400.0, "feed_kg_s": 3.0 / 3.6, "speed_rpm": 0.02}
SEED = 20270301


def steps(points, t_h):
    out = np.empty_like(t_h)
    for i, th in enumerate(t_h):
        v = points[0][1]
        for t0, x in points:
            if th >= t0:
                v = x
        out[i] = v
    return out


def drive_map(wc):
    """Electrical power of the seed-003 V/f drive with the dq motor at steady state, on a (speed, mill net
    power) grid, as an interpolator."""
    from dataclasses import replace

    from scipy.interpolate import RegularGridInterpolator

    from drive_models.drive import equilibrium, seed003_vf_drive
    from drive_models.drivetrain import MillLoad

    speeds = np.linspace(0.66, 0.82, 9) * wc
    powers = np.linspace(1.6e6, 4.2e6, 8)
    base = seed003_vf_drive("dq")
    P = np.empty((len(speeds), len(powers)))
    idx = base.outputs.index("electrical_power_W")
    for i, w in enumerate(speeds):
        for j, pw in enumerate(powers):
            params = replace(base.params, load=MillLoad(lambda s, J, pw=pw: pw + 0.0 * s))
            sysd = replace(base, params=params)
            x = equilibrium(sysd, [w, BALL_LOADING])
            P[i, j] = float(sysd.output(0.0, x, np.array([w, BALL_LOADING]))[idx])
    return RegularGridInterpolator((speeds, powers), P)


def simulate(rng):
    from dem.surrogate import SurrogateTable
    from millbase.charge import ChargeModel
    from millbase.mill import MillDescription

    t = SurrogateTable.load(TABLE)
    mill = MillDescription.from_meta(t.meta)
    wc = mill.critical_speed_rad_s
    ch = ChargeModel.from_table(t.meta, BALL_LOADING, mill.volume_m3)
    el = drive_map(wc)
    n = int(DAYS * 86400 / DT_S)
    t_s = np.arange(n + 1) * DT_S
    t_h = t_s / 3600.0
    H = steps(HARDNESS, t_h)
    s = steps(SPEEDS, t_h)
    bias = BIAS_START_W + (BIAS_END_W - BIAS_START_W) * t_h / t_h[-1]
    e_b = E_SP_KWH_T * 3.6e6 / 1000.0
    M = np.empty(n + 1)
    w = np.empty(n + 1)
    F = np.empty(n + 1)
    Pn = np.empty(n + 1)
    M[0], w[0] = HOLDUP_KG, W0
    integ = 0.0
    fixed = mill.mill_empty_mass_kg + mill.liner_mass_new_kg + ch.ball_mass_kg
    feeder_noise = 0.0
    for i in range(n + 1):
        P_tab = float(t.evaluate("net_power_W", s[i], BALL_LOADING, w[i], extrapolation="clamp"))
        k = float(ch.power_factor(M[i]))
        Pn[i] = k * P_tab + bias[i]
        G = k * P_tab * M[i] / (M[i] + HALF_SAT_KG) / (e_b * H[i])
        # the operator's weight loop (PI on the ore part of the weight, 10 min integral) and the feeder's noise
        err = HOLDUP_KG - M[i]
        integ += err * DT_S
        feeder_noise = 0.995 * feeder_noise + rng.normal(0.0, 0.25)
        F[i] = max(0.0, G + 2e-3 * err + 2e-3 / 600.0 * integ + feeder_noise)
        if i == n:
            break
        M[i + 1] = max(M[i] + DT_S * (F[i] - G), 0.0)
        wear = WEAR_K * k * float(t.evaluate("wear_volume_rate_m3_s", s[i], BALL_LOADING, w[i], extrapolation="clamp"))
        w[i + 1] = w[i] + DT_S * wear / mill.wearable_volume_m3
    P_el = el(np.column_stack([s * wc, Pn]))
    weight = fixed - w * mill.liner_wearable_mass_kg + M
    return dict(t_s=t_s, H=H, s=s, bias=bias, M=M, w=w, F=F, Pn=Pn, P_el=P_el, weight=weight, wc=wc)


def export(sim, rng):
    import pandas as pd

    wc = sim["wc"]
    t0 = pd.Timestamp(START)
    n_min = DAYS * 1440
    # samples at 30 s past each minute, +/- 5 s jitter
    ts = np.arange(n_min) * 60.0 + 30.0 + np.round(rng.uniform(-5.0, 5.0, n_min))
    at = lambda x: np.interp(ts, sim["t_s"], x)
    rpm = at(sim["s"]) * wc * 60.0 / (2 * np.pi) + rng.normal(0, NOISE["speed_rpm"], n_min)
    power_kW = (at(sim["P_el"]) + rng.normal(0, NOISE["power_W"], n_min)) / 1e3
    feed = (at(sim["F"]) + rng.normal(0, NOISE["feed_kg_s"], n_min)) * 3.6
    weight_t = (at(sim["weight"]) + rng.normal(0, NOISE["weight_kg"], n_min)) / 1e3
    water = 0.35 * feed + rng.normal(0, 2.0, n_min)
    sound = 96.0 - 4.0 * (at(sim["M"]) / HOLDUP_KG - 1.0) + rng.normal(0, 0.5, n_min)
    df = pd.DataFrame({"time": [(t0 + pd.Timedelta(seconds=float(x))).isoformat() for x in ts],
                       "SI-101 mill speed [rpm]": np.round(rpm, 3), "JI-101 motor power [kW]": np.round(power_kW, 1),
                       "WI-100 feed [t/h]": np.round(feed, 2), "WI-102 mill weight [t]": np.round(weight_t, 2),
                       "FI-103 water [m3/h]": np.round(water, 1), "AI-104 sound [dB]": np.round(sound, 2)})
    cP, cW, cF = "JI-101 motor power [kW]", "WI-102 mill weight [t]", "WI-100 feed [t/h]"
    inj = {}
    minute = lambda d, h, m=0: int(d * 1440 + h * 60 + m)
    # stuck power transmitter: day 1 (the second day) 14:00-17:00 repeats its 14:00 value
    a, b = minute(1, 14), minute(1, 17)
    df.loc[a:b - 1, cP] = df.loc[a, cP]
    inj["stuck"] = {"power": b - a}
    # spikes: single samples, power +/- 25 %, weight +/- 15 t, away from the other cases
    taken = set(range(a - 30, b + 30))
    free = lambda: int(rng.integers(60, n_min - 60))
    sp_p, sp_w = [], []
    while len(sp_p) < 25:
        i = free()
        if all(abs(i - j) > 30 for j in sp_p + list(taken)[:0]) and i not in taken:
            sp_p.append(i)
    while len(sp_w) < 10:
        i = free()
        if i not in taken and all(abs(i - j) > 30 for j in sp_w + sp_p):
            sp_w.append(i)
    for i in sp_p:
        df.loc[i, cP] = round(df.loc[i, cP] * (1.25 if rng.random() < 0.5 else 0.75), 1)
    for i in sp_w:
        df.loc[i, cW] = round(df.loc[i, cW] + (15.0 if rng.random() < 0.5 else -15.0), 2)
    taken |= {j for i in sp_p + sp_w for j in range(i - 10, i + 11)}
    inj["spike"] = {"power": len(sp_p), "load": len(sp_w)}
    # NaN: 40 single power samples, a 30-minute NaN run on the feed (day 3 09:00)
    nan_p = []
    while len(nan_p) < 40:
        i = free()
        if i not in taken and i not in nan_p:
            nan_p.append(i)
    df.loc[nan_p, cP] = np.nan
    f0 = minute(3, 9)
    df.loc[f0:f0 + 29, cF] = np.nan
    taken |= set(nan_p) | set(range(f0 - 20, f0 + 50))
    inj["nan"] = {"power": len(nan_p), "feed": 30}
    # out of range: the weight's sentinel -999 for 20 minutes (day 4 02:00), the feed's 9999 for 10 (day 4 20:00)
    o1, o2 = minute(4, 2), minute(4, 20)
    df.loc[o1:o1 + 19, cW] = -999.0
    df.loc[o2:o2 + 9, cF] = 9999.0
    inj["out_of_range"] = {"load": 20, "feed": 10}
    # the weight tag empty for the whole of day 6 (local time)
    d0, d1 = minute(5, 0), minute(6, 0)
    df.loc[d0:d1 - 1, cW] = np.nan
    inj["missing_day"] = {"load": 1, "load_nan_samples": d1 - d0}
    # a 2 h outage on day 2 (no rows at all, 10:00-12:00), and 1 % of the other rows lost
    g0 = minute(2, 10)
    outage = set(range(g0, g0 + 120))
    lost = set(int(i) for i in rng.choice(n_min, size=n_min // 100, replace=False)) - outage - taken
    keep = np.array([i not in outage and i not in lost for i in range(n_min)])
    inj["gap"] = {"outage_rows": len(outage), "lost_rows": len(lost)}
    rows = df[keep].reset_index(drop=True)
    # duplicates of 12 rows; a block of 6 rows out of order; 3 unreadable times
    dup = rng.choice(len(rows) - 100, size=12, replace=False) + 50
    rows = pd.concat([rows, rows.iloc[dup]]).sort_index(kind="stable").reset_index(drop=True)
    inj["duplicate_timestamp"] = 12
    u0 = len(rows) // 2
    block = rows.iloc[u0:u0 + 6].copy()
    rows = pd.concat([rows.iloc[:u0], rows.iloc[u0 + 6:u0 + 9], block, rows.iloc[u0 + 9:]]).reset_index(drop=True)
    inj["unordered_timestamp"] = 6
    for i in rng.choice(np.arange(100, len(rows) - 100), size=3, replace=False):
        rows.loc[i, "time"] = "n/a"
    inj["bad_timestamp"] = 3
    return rows, inj


def main(out=HERE):
    sys.path.insert(0, str(ROOT))
    import pandas as pd

    rng = np.random.default_rng(SEED)
    sim = simulate(rng)
    rows, inj = export(sim, rng)
    out = Path(out)
    head = ("# SYNTHETIC historian export of the MSHTS 5500 x 6500 mill (seed 003): not plant data.\n"
            "# Made by scenarios/data/make_mshts_historian.py (seed %d): DEM table with a hidden power bias drifting "
            "%g -> %g kW, dq drive, hardness steps, bad data put in (see *_injected.json).\n"
            % (SEED, BIAS_START_W / 1e3, BIAS_END_W / 1e3))
    with open(out / f"{NAME}.csv", "w") as f:
        f.write(head)
        rows.to_csv(f, index=False)
    k = np.arange(0, len(sim["t_s"]), int(600 / DT_S))
    t0 = pd.Timestamp(START)
    truth = pd.DataFrame({"time": [(t0 + pd.Timedelta(seconds=float(x))).isoformat() for x in sim["t_s"][k]],
                          "ore_holdup_kg": sim["M"][k], "hardness": sim["H"][k],
                          "power_bias_net_W": sim["bias"][k], "net_power_W": sim["Pn"][k],
                          "electrical_power_W": sim["P_el"][k], "liner_state": sim["w"][k],
                          "speed_fraction_critical": sim["s"][k], "feed_t_h": sim["F"][k] * 3.6})
    with open(out / f"{NAME}_truth.csv", "w") as f:
        f.write("# SYNTHETIC: the hidden truth behind %s.csv, every 10 minutes\n" % NAME)
        truth.to_csv(f, index=False)
    (out / f"{NAME}_injected.json").write_text(json.dumps({"synthetic": True, "seed": SEED, "start": START,
                                                           "days": DAYS, "injected": inj}, indent=2) + "\n")
    print(f"wrote {NAME}.csv ({len(rows)} rows), its truth and injected cases")


if __name__ == "__main__":
    main()
