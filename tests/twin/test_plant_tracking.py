"""The twin on plant data: the historian's bad data is found, counted and handled as the scenario says, and
the tracker recovers the hidden state of the SYNTHETIC MSHTS week (scenarios/data/make_mshts_historian.py).

Small exports are written here with each bad-data case put in at a known place, so that every count is
exact; the shipped week is checked against its own record of what was put in (its *_injected.json) and its
hidden truth (*_truth.csv).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from milltwin.millbase.errors import InputError

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
SCENARIO = SCENARIOS / "mshts_5500x6500_plant_tracking.toml"
DATA = SCENARIOS / "data" / "mshts_5500x6500_historian_week_SYNTHETIC"


def _spec(path, policy=None, **tag_extra):
    from milltwin.twin.historian import BadDataPolicy, HistorianSpec, TagSpec

    tags = {"speed": TagSpec("speed", "speed", "rpm", range=(0.0, 20.0), **tag_extra.get("speed", {})),
            "power": TagSpec("power", "power", "kW", range=(0.0, 6000.0)),
            "feed": TagSpec("feed", "feed", "t_h", range=(0.0, 600.0)),
            "load": TagSpec("load", "load", "t", range=(200.0, 600.0))}
    steps = {"power": 100.0, "speed": 0.5, "feed": 60.0, "load": 5.0}      # below these a deviation is process noise
    return HistorianSpec(Path(path), "time", tags, policy or BadDataPolicy(spike_min_step=steps))


def _export(tmp_path, n=3 * 1440, zone="+08:00", seed=1):
    """n one-minute rows (30 s past each minute) of a steady mill with noise; returns the frame."""
    rng = np.random.default_rng(seed)
    t0 = pd.Timestamp("2027-03-01T00:00:00" + zone)
    times = [(t0 + pd.Timedelta(seconds=60 * i + 30)).isoformat() for i in range(n)]
    return pd.DataFrame({"time": times, "speed": 13.7 + rng.normal(0, 0.02, n), "power": 4000 + rng.normal(0, 15, n),
                         "feed": 300 + rng.normal(0, 3, n), "load": 385 + rng.normal(0, 0.4, n)})


def _clean(tmp_path, df, policy=None, interval_s=60.0):
    from milltwin.twin.historian import clean, read_export

    p = tmp_path / "export.csv"
    df.to_csv(p, index=False)
    spec = _spec(p, policy)
    return clean(spec, read_export(spec), interval_s, 1.9182)


def test_each_bad_data_case_is_found_and_counted_exactly(tmp_path):
    df = _export(tmp_path)
    df.loc[100:104, "power"] = np.nan                       # 5 NaN samples
    df["power"] = df["power"].astype(object)
    df.loc[200, "power"] = "#VALUE!"                        # a non-numeric cell counts as NaN
    df.loc[300:309, "load"] = -999.0                        # 10 sentinel values out of range
    df.loc[400:459, "feed"] = df.loc[400, "feed"]           # the same value for 60 min (threshold 30 min)
    for i in (600, 700, 800):                               # 3 spikes of 25 %
        df.loc[i, "power"] = 5000.0
    day2 = (df["time"] >= "2027-03-02T00:00:00+08:00") & (df["time"] < "2027-03-03T00:00:00+08:00")
    df.loc[day2, "speed"] = np.nan                          # the speed tag empty for a whole local day
    gap = df.index[(df.index >= 2000) & (df.index < 2030)]  # 30 minutes with no rows
    dups = df.iloc[[1000, 1001]]
    bad_time = df.iloc[[1100]].assign(time="not a time")
    df = pd.concat([df.drop(gap), dups, bad_time]).sort_index(kind="stable").reset_index(drop=True)
    block = df.iloc[1500:1504]                               # 4 rows moved below the next 3
    df = pd.concat([df.iloc[:1500], df.iloc[1504:1507], block, df.iloc[1507:]]).reset_index(drop=True)
    d = _clean(tmp_path, df)
    c = d.counts
    assert d.rows["bad_timestamp"] == 1 and d.rows["duplicate_timestamp"] == 2
    assert d.rows["unordered_timestamp"] == 4              # the 4 moved rows, each earlier than one above it
    assert c["power"]["nan"] == 6 and c["power"]["spike"] == 3
    assert c["load"]["out_of_range"] == 10
    assert c["feed"]["stuck"] == 30                         # flagged from 30 min after the run's first sample on
    assert c["speed"]["missing_day"] == 1
    assert c["power"]["gap"] == 30 and c["feed"]["gap"] == 30
    # nothing else is flagged: the noise is not a spike, the steady tags are not stuck
    assert c["speed"]["spike"] == 0 and c["feed"]["spike"] == 0 and c["load"]["spike"] == 0
    assert c["power"]["stuck"] == 0 and c["power"]["out_of_range"] == 0
    # the intervals carry the samples' reasons: the empty day's are NaN (counted once as a missing day)
    iv = pd.Series(d.reasons["speed"], index=(d.time - pd.Timedelta(seconds=30)).tz_convert("+08:00"))
    assert iv.loc["2027-03-02"].isin(["nan", "gap"]).all() and (iv.loc["2027-03-01"] == "").all()   # the gap is on day 2
    assert (pd.Series(d.reasons["power"]) == "gap").sum() == 30


def test_irregular_samples_are_averaged_onto_the_interval():
    """Two samples in a minute, none in the next: the first interval holds their mean, the second a gap."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows = [("2027-03-01T00:00:10Z", 10.0), ("2027-03-01T00:00:50Z", 12.0), ("2027-03-01T00:02:20Z", 14.0),
                ("2027-03-01T00:03:20Z", 14.0)]
        df = pd.DataFrame({"time": [r[0] for r in rows], "speed": [r[1] for r in rows], "power": 4000.0,
                           "feed": 300.0, "load": 385.0})
        d = _clean(tmp, df)
        sp = d.values["speed"] * 60 / (2 * np.pi)          # back to rpm
        assert sp[0] == pytest.approx(11.0, rel=1e-12) and np.isnan(sp[1]) and d.reasons["speed"][1] == "gap"
        assert d.time[0] == pd.Timestamp("2027-03-01T00:01:00Z")


def test_a_parquet_export_reads_as_its_csv(tmp_path):
    """The same rows as Parquet, times as a zone-aware datetime column, give the same intervals; a Parquet
    time column without a zone is refused."""
    from milltwin.twin.historian import clean, read_export

    df = _export(tmp_path, n=400)
    df.loc[50:55, "power"] = np.nan
    a = _clean(tmp_path, df)
    pq = df.assign(time=pd.to_datetime(df["time"]).dt.tz_convert("+08:00"))
    p = tmp_path / "export.parquet"
    pq.to_parquet(p, index=False)
    spec = _spec(p)
    b = clean(spec, read_export(spec), 60.0, 1.9182)
    assert (a.time == b.time).all() and a.counts == b.counts
    for s in a.values:
        assert np.array_equal(a.values[s], b.values[s], equal_nan=True)
    pq.assign(time=pq["time"].dt.tz_localize(None)).to_parquet(p, index=False)
    with pytest.raises(InputError, match="time zone"):
        clean(spec, read_export(spec), 60.0, 1.9182)


def test_times_need_a_zone_and_a_column_with_no_usable_rows_is_refused(tmp_path):
    df = _export(tmp_path, n=50)
    naive = df.assign(time=[t[:-6] for t in df["time"]])
    with pytest.raises(InputError, match="time zone"):
        _clean(tmp_path, naive)
    dead = df.assign(power=np.nan)
    with pytest.raises(InputError, match=r"historian\.tags\.power.*no usable rows: 50 samples, 50 nan"):
        _clean(tmp_path, dead)


def test_the_cli_exits_2_with_one_line_for_an_export_with_no_usable_power(tmp_path):
    df = pd.read_csv(f"{DATA}.csv", comment="#", nrows=300)
    df["JI-101 motor power [kW]"] = -5.0                    # every sample below the tag's range
    p = tmp_path / "dead.csv"
    df.to_csv(p, index=False)
    r = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "run", str(SCENARIO), "--out", str(tmp_path / "o"),
                        "--set", f"historian.file={p}"], capture_output=True, text=True, cwd=REPO,
                       env={**__import__("os").environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "historian.tags.power" in r.stderr and "out_of_range" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def tracker_parts():
    from milltwin.twin.runner import check_inputs
    from milltwin.twin.scenario import Scenario
    from milltwin.twin.tables import load_table

    sc = Scenario.from_toml(SCENARIO)
    case = check_inputs(sc)
    return sc, case, load_table(sc.mill.table_path, case)


def test_the_policy_holds_skips_or_stops(tracker_parts):
    from dataclasses import replace

    from milltwin.twin.tracking import PlantTracker

    sc, case, t = tracker_parts
    pol = replace(sc.historian.policy, on_gap="hold", on_nan="skip", on_spike="stop", hold_max_s=120.0)
    tr = PlantTracker(sc, case, t, pol)
    wc = tr.wc
    good = {"speed": 0.747 * wc, "feed": 305 / 3.6, "power": 4.0e6, "load": 385e3}
    ok = {k: "" for k in good}
    assert tr.step(good, ok, 60.0)["update"] == "full"
    # the power missing for one interval (a gap): held, the update is full
    r = tr.step({**good, "power": float("nan")}, {**ok, "power": "gap"}, 60.0)
    assert r["power_action"] == "hold" and r["update"] == "full"
    # NaN: skipped, the weight alone corrects
    r = tr.step({**good, "power": float("nan")}, {**ok, "power": "nan"}, 60.0)
    assert r["power_action"] == "skip" and r["update"] == "partial" and r["nis_dof"] == 1
    # a gap beyond hold_max_s (180 s after the last good power, the limit 120 s) is skipped
    r = tr.step({**good, "power": float("nan")}, {**ok, "power": "gap"}, 60.0)
    assert r["power_action"] == "skip"
    # an input missing (feed NaN, skipped): the filter predicts only
    r = tr.step({**good, "feed": float("nan")}, {**ok, "feed": "nan"}, 60.0)
    assert r["update"] == "predict_only" and r["nis_dof"] == 0
    # a spike with on_spike = "stop" stops the tracking at that interval
    assert tr.step({**good, "power": 9e6}, {**ok, "power": "spike"}, 60.0) is None
    assert tr.stopped["signal"] == "power" and tr.stopped["reason"] == "spike"
    assert tr.handling["power"] == {"held": 1, "skipped": 2}


def test_a_liner_reading_pulls_the_tracked_state_towards_it(tracker_parts, tmp_path):
    """Scalar Kalman update: the reading's weight is sd_w^2 / (sd_w^2 + sd_r^2) (w's sd from the scale
    factor's uncertainty times the wear since the start)."""
    from dataclasses import replace

    from milltwin.twin.tracking import PlantTracker

    sc, case, t = tracker_parts
    from milltwin.twin.tables import mill_facts

    facts = mill_facts(t)
    # readings at 0, 1 and 2 operating hours after the start (the start at 1000 h); the last one says w = 0.16
    w_read = 0.16
    m_read = facts.liner_mass_new_kg - w_read * facts.liner_wearable_mass_kg
    csv = tmp_path / "mass.csv"
    csv.write_text("operating_h,liner_mass_kg\n0,%.1f\n500,%.1f\n1002,%.1f\n" % (
        facts.liner_mass_new_kg, facts.liner_mass_new_kg - 0.08 * facts.liner_wearable_mass_kg, m_read))
    liner = replace(sc.liner, measurements_csv=csv, operating_h_at_start=1000.0, measurement_std=1.0,
                    wear_scale_factor_rel_sd=1.0)
    sc2 = replace(sc, liner=liner)
    tr = PlantTracker(sc2, case, t, sc.historian.policy)
    wc = tr.wc
    good = {"speed": 0.747 * wc, "feed": 305 / 3.6, "power": 4.0e6, "load": 385e3}
    ok = {k: "" for k in good}
    rows = [tr.step(good, ok, 60.0) for _ in range(121)]
    hit = [r for r in rows if r["liner_reading"] is not None]
    assert len(hit) == 1 and hit[0]["liner_reading"] == pytest.approx(w_read, abs=1e-6)   # the CSV rounds to 0.1 kg
    i = rows.index(hit[0])
    before, sd_at = hit[0]["liner_state_predicted"], hit[0]["liner_state_predicted_sd"]
    assert before > rows[i - 1]["liner_state"]                          # the interval's own wear, added first
    assert sd_at == pytest.approx(1.0 * (before - sc.liner.state), rel=1e-9)   # rel sd 1 x the wear since the start
    sd_r = 1.0 / facts.liner_wearable_mass_kg
    K = sd_at**2 / (sd_at**2 + sd_r**2)
    z = hit[0]["liner_reading"]
    assert hit[0]["liner_state"] == pytest.approx(before + K * (z - before), abs=1e-12)
    assert hit[0]["liner_state_sd"] == pytest.approx(np.sqrt(1 - K) * sd_at, rel=1e-9)
    assert abs(hit[0]["liner_state"] - w_read) < 0.2 * abs(before - w_read)     # K ~ 0.9: the reading wins


@pytest.fixture(scope="module")
def week(tmp_path_factory):
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    out = tmp_path_factory.mktemp("week")
    res = run(Scenario.from_toml(SCENARIO), out)
    return res.summary, out


def test_the_shipped_week_is_labelled_synthetic():
    head = Path(f"{DATA}.csv").read_text().splitlines()[0]
    assert "SYNTHETIC" in head and "SYNTHETIC" in DATA.name
    assert json.loads(Path(f"{DATA}_injected.json").read_text())["synthetic"] is True


def test_the_week_counts_what_was_put_in(week):
    """Every case the generator put in is found; the detectors flag no more than a handful of noise samples."""
    summary, _ = week
    q = summary["results"]["data_quality"]
    inj = json.loads(Path(f"{DATA}_injected.json").read_text())["injected"]
    assert q["rows"]["bad_timestamp"] == inj["bad_timestamp"]
    assert q["rows"]["duplicate_timestamp"] == inj["duplicate_timestamp"]
    assert q["rows"]["unordered_timestamp"] == inj["unordered_timestamp"]
    c = q["by_tag"]
    # the frozen transmitter's 180 samples: flagged from 30 min (stuck_after_s) after its first on
    assert inj["stuck"]["power"] - 31 <= c["power"]["stuck"] <= inj["stuck"]["power"] - 29
    assert c["power"]["spike"] == inj["spike"]["power"]
    # weight spikes: all found but where a spike fell inside the 20 min of sentinels or the empty day
    assert inj["spike"]["load"] - 3 <= c["load"]["spike"] <= inj["spike"]["load"]
    assert c["power"]["nan"] == inj["nan"]["power"] and c["feed"]["nan"] == inj["nan"]["feed"]
    assert c["load"]["out_of_range"] == inj["out_of_range"]["load"] and c["feed"]["out_of_range"] == inj["out_of_range"]["feed"]
    assert c["load"]["missing_day"] == inj["missing_day"]["load"]
    # every lost row, the outage and the rows of unreadable time are gap intervals of every tag (each leaves
    # its minute empty)
    assert c["speed"]["gap"] == inj["gap"]["outage_rows"] + inj["gap"]["lost_rows"] + inj["bad_timestamp"]
    for sig in ("speed", "feed"):
        assert c[sig]["spike"] == 0 and c[sig]["stuck"] == 0


def _truth_at(times):
    tru = pd.read_csv(f"{DATA}_truth.csv", comment="#")
    ns = lambda x: pd.to_datetime(pd.Series(x), utc=True).dt.as_unit("ns").astype("int64").to_numpy()
    tt, tk = ns(tru["time"]), ns(times)
    return {c: np.interp(tk, tt, tru[c].to_numpy(float)) for c in tru.columns if c != "time"}


def test_the_tracker_recovers_the_hidden_bias_and_hardness_within_its_bands(week, tracker_parts):
    """After 12 h of settling, at least 90 % of the intervals hold the truth within 2 sigma of the estimate
    and none beyond 4 sigma (a consistent estimate holds 95 % within 2 sigma; the steps of the hardness are
    left out for 2 h, the filter's own lag). The bias the tracker can see is the table's hidden bias plus its
    own drive model's error (the dq motor's efficiency against the reduced drive's at one point): the truth
    is ``P_el,true - P_table,true / (eta_g eta_m)``."""
    from milltwin.twin.tracking import build_plant

    _, out = week
    sc, case, t = tracker_parts
    fr = pd.read_csv(out / "tracking.csv")
    tru = _truth_at(fr["time"])
    lim = build_plant(sc, case, t)[0].limits
    eta = lim.gear_efficiency * lim.motor_efficiency
    b_true = tru["electrical_power_W"] - (tru["net_power_W"] - tru["power_bias_net_W"]) / eta
    settled = np.arange(len(fr)) >= 720
    zb = np.abs(fr["power_bias"] - b_true) / fr["power_bias_sd"]
    zb = zb[settled]
    assert np.mean(zb <= 2.0) >= 0.9 and zb.max() <= 4.0, (np.mean(zb <= 2.0), zb.max())
    hrs = (pd.to_datetime(fr["time"], utc=True) - pd.Timestamp("2027-03-01T00:00:00+08:00")).dt.total_seconds() / 3600
    near_step = np.zeros(len(fr), bool)
    for h_step in (30.0, 100.0, 140.0):          # make_mshts_historian.HARDNESS
        # from 10 min before (the 10-minute truth is interpolated across the step) to 2 h after
        near_step |= (hrs >= h_step - 1.0 / 6.0) & (hrs < h_step + 2.0)
    zh = (np.abs(fr["hardness"] - tru["hardness"]) / fr["hardness_sd"])[settled & ~near_step]
    assert np.mean(zh <= 2.0) >= 0.9 and zh.max() <= 4.0, (np.mean(zh <= 2.0), zh.max())
    # and the estimate is useful: the bias known to a few kW of the 130-220 kW truth
    assert np.median(fr["power_bias_sd"][settled]) < 10e3


def test_the_week_report_gives_advice_beside_the_speed_run(week):
    summary, out = week
    r = summary["results"]
    adv = pd.read_csv(out / "advice.csv")
    assert r["advisories"] == len(adv) == 7 * 24 * 4
    lo, hi = adv["band_low_fraction_critical"], adv["band_high_fraction_critical"]
    s = adv["advised_speed_fraction_critical"]
    assert ((lo <= s + 1e-12) & (s <= hi + 1e-12)).all() and (lo >= 0.65 - 1e-12).all() and (hi <= 0.85 + 1e-12).all()
    act = adv["actual_speed_fraction_critical"]
    # no speed run is known after the last advice nor in the quarter hours inside the 2 h outage (8)
    assert act.isna().sum() <= 1 + 8 and act.dropna().between(0.69, 0.77).all()
    assert "model estimate" in r["if_advice_followed_model_estimate"]["note"]
    assert r["nis"]["windows"] >= 160 and 0.5 <= r["nis"]["mean_per_measurement"] <= 2.0
    html = (out / "report.html").read_text()
    assert "model estimate" in html and "Data quality" in html


def test_ekf_leaves_out_a_missing_measurement():
    """A missing power or weight is left out of the correction; with neither, the prediction stands: the
    random walks' variances (hardness, bias) grow by their process noise (the holdup's may shrink: its mass
    balance is stable, the Jacobian below 1)."""
    from milltwin import mpc

    plant = mpc.seed003_plant()
    ekf = mpc.EKF(plant, mpc.EKFSettings(power_bias_rate_std_W=10.0))
    wc = plant.critical_speed_rad_s
    p0 = ekf.P.copy()
    ekf.update(0.75 * wc, 0.75 * wc, None, None, 0.0, 70.0, 60.0)
    q = np.array([ekf.settings.hardness_rate_std, ekf.settings.power_bias_rate_std_W]) ** 2 * 60.0
    assert ekf.last_dof == 0 and np.allclose(np.diag(ekf.P)[1:], np.diag(p0)[1:] + q, rtol=1e-12)
    y = plant.outputs([0.75 * wc, ekf.z[0], ekf.z[1]], 0.75 * wc, [0.0, 70.0])
    ekf.update(0.75 * wc, 0.75 * wc, None, y["mill_weight_kg"], 0.0, 70.0, 60.0)
    assert ekf.last_dof == 1 and np.isfinite(ekf.last_nis)
    ekf.update(0.75 * wc, 0.75 * wc, y["power_W"], y["mill_weight_kg"], 0.0, 70.0, 60.0)
    assert ekf.last_dof == 2


def test_advice_for_a_feed_is_the_slowest_speed_that_grinds_it(tracker_parts):
    """On the MSHTS table the cheapest tonne is the slowest speed; with the feed to grind the advice is the
    slowest speed whose throughput reaches it (throughput there within 0.5 % of the feed); a feed no speed
    under the power limit grinds gives the most the limit allows; a limit no speed meets gives the speed
    drawing least (a tracker's advice never stops) instead of an input error."""
    from milltwin.twin.advisory import advise
    from milltwin.twin.tracking import PlantTracker

    sc, case, t = tracker_parts
    tr = PlantTracker(sc, case, t, sc.historian.policy)
    kw = dict(filling_fraction=0.42, liner_state=0.15, band=(0.65, 0.85), candidates=11,
              wear_scale_factor=sc.liner.wear_scale_factor, hardness_factor=1.05, holdup_kg=60e3)
    free = advise(t, tr.facts, tr.econ, **kw)
    assert free.binding == "band_low" and free.speed_fraction_critical == pytest.approx(0.65)
    fed = advise(t, tr.facts, tr.econ, min_throughput_t_h=290.0, **kw)
    assert fed.binding == "feed" and 0.7 < fed.speed_fraction_critical < 0.8
    assert fed.point["throughput_t_h"] == pytest.approx(290.0, rel=0.005)
    slower = advise(t, tr.facts, tr.econ, min_throughput_t_h=290.0, **{**kw, "band": (0.65, fed.speed_fraction_critical - 0.01)})
    assert slower.point["throughput_t_h"] < 290.0 and slower.binding == "feed"     # the most a narrower band grinds
    lim = advise(t, tr.facts, tr.econ, min_throughput_t_h=1000.0, max_power_W=3.9e6, **kw)
    assert lim.binding == "feed" and lim.point["net_power_W"] <= 3.9e6 * 1.0001 and lim.point["net_power_W"] > 3.8e6
    with pytest.raises(InputError, match="operation.max_power_W"):
        advise(t, tr.facts, tr.econ, max_power_W=1e6, **kw)
    low = advise(t, tr.facts, tr.econ, max_power_W=1e6, on_infeasible="lowest_power", **kw)
    assert low.binding == "power_limit_exceeded" and low.speed_fraction_critical == pytest.approx(0.65, abs=1e-4)
