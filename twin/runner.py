"""``run(scenario, out)``: build the scenario's models (:mod:`twin.compose`), run them, write
``summary.json``, ``report.html`` with its PNG plots and a CSV of every time series.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError

from . import report as rp
from .compose import compose

SEED003_RELINE_WORN_MASS = 0.15     # seed 003: replace at 10-20 % by weight; the middle when none is given


@dataclass
class TwinResult:
    summary: dict
    out: Path
    frames: dict


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


def _clean(obj):
    """JSON-safe copy: NaN/inf -> None, numpy -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _stage(progress: bool, text: str) -> None:
    """One line on stdout saying what the run does now (when ``progress``; stderr is kept for errors and
    the progress bar)."""
    if progress:
        print(text, flush=True)


def with_timestamps(frame, start):
    """``frame`` with a ``timestamp`` column (ISO 8601, the start's time zone) first, where it has a
    ``time_s`` or ``time_h`` column counted from the scenario's start."""
    import pandas as pd

    col = "time_s" if "time_s" in frame else "time_h" if "time_h" in frame else None
    if col is None or "timestamp" in frame:
        return frame
    seconds = frame[col].to_numpy(float) * (1.0 if col == "time_s" else 3600.0)
    stamps = pd.Timestamp(start) + pd.to_timedelta(seconds, unit="s")
    out = frame.copy()
    out.insert(0, "timestamp", [t.isoformat() for t in stamps])
    return out


def calendar_dates(results: dict, start) -> dict:
    """Dates of the results' times counted from the start: the first relining and its band (maintenance)."""
    from datetime import timedelta

    out = {}
    f = results.get("first_relining_h")
    if f is not None:
        out["first_relining_date"] = (start + timedelta(hours=f)).isoformat()
        band = results.get("first_relining_band_h") or [None, None]
        out["first_relining_band_dates"] = [None if b is None else (start + timedelta(hours=b)).isoformat()
                                            for b in band]
    return out


def _economics(sc, facts, w_reline):
    from .tables import Economics

    e, o = sc.economics, sc.ore
    return Economics(e.energy_price_per_kWh, e.reline_cost, w_reline, e.drive_efficiency, o.specific_energy_kWh_t,
                     o.hardness_factor, o.grinding_power)


def _liner_state_now(sc, store, mill):
    """The liner state now: the scenario's number (recorded in the store as the state observed now) or
    the store's current observed or tracked state."""
    if not sc.liner.state_from_store:
        if store is not None and sc.liner.state_given:
            store.stage_state(sc.liner.state, basis="stated")
        return sc.liner.state
    if store is None:
        raise InputError("liner.state", "from_store", "needs a history store: set [store] database")
    w = store.latest_liner_state(mill)
    if w is None:
        raise InputError("liner.state", "from_store", f"the store {store.path} has no run of mill {mill} yet")
    return w


def _reline_state(sc, facts, series=None, field="liner.relining"):
    r = sc.liner.relining
    if r is None:
        return facts.state_at_worn_mass_fraction(SEED003_RELINE_WORN_MASS), {
            "criterion": "worn_mass_fraction", "value": SEED003_RELINE_WORN_MASS, "note": "seed 003 default (10-20 %)"}
    if r.kind == "liner_state":
        return r.value, {"criterion": r.kind, "value": r.value}
    if r.kind == "worn_mass_fraction":
        w = facts.state_at_worn_mass_fraction(r.value)
        info = {"criterion": r.kind, "value": r.value}
        if not 0.10 <= r.value <= 0.20:
            info["note"] = "outside seed 003's recommended 10-20 % by weight"
        if w >= 1.0:
            raise InputError(f"{field}.worn_mass_fraction", r.value,
                             f"cannot be reached: the wearable liner is {facts.liner_wearable_mass_kg / facts.liner_mass_new_kg:.3g} of its mass")
        return w, info
    if series is None:
        raise InputError(f"{field}.lifter_height_m", r.value, "needs a case with lifters")
    w = float(series.state_at_height(r.value, f"{field}.lifter_height_m"))
    return w, {"criterion": r.kind, "value": r.value}


# ======================================================================================= entry point
MIN_LINER_LIFE_S = 60.0            # a wear scale factor that wears the liner out faster is refused (the lab
                                   # advisory runs the DEM's own accelerated wear, k = 1: about 3 minutes)
FEED_CAPACITY_FACTOR = 10.0        # a nominal feed above 10 x what the table's largest power can grind is refused


def check_inputs(sc):
    """Read and check every input file the scenario names, and the values that only make sense against
    them, before any model is built or output written: the DEM case, the surrogate table, the liner
    measurements and operating-history CSVs; the wear scale factor against the table's wear rates (the
    whole wearable liner must last at least ``MIN_LINER_LIFE_S``) and the closed loop's nominal feed
    against the mill's grinding capacity. Raises InputError naming the field; returns the case read."""
    from milltwin.dem import MillCase

    case = MillCase.from_toml(sc.mill.case_path)
    if sc.store_path is not None:
        check_store_file(sc.store_path)
    if sc.mill.table_path is None:
        return case                      # (a drive transient: no table, and none of its modules imported)
    from . import operating_history as oh
    from .tables import load_table, mill_facts

    t = load_table(sc.mill.table_path, case)
    facts = mill_facts(t)
    op = getattr(sc, "operation", None)
    if op is not None:
        from milltwin.millbase import table_schema as schema

        axis = schema.speed_axis(t.axes)
        if op.speed_axis != axis:
            # (a vertical mill's table has its speed as a fraction of the agitator's rated speed; only the
            # advisory takes such a band, twin.scenario)
            raise InputError(f"operation.speed_band_{op.speed_axis[len('speed_'):]}", list(op.speed_band),
                             f"the table {Path(sc.mill.table_path).name} has the speed axis {axis}: give "
                             f"operation.speed_band_{axis[len('speed_'):]}"
                             + ("" if axis == schema.SPEED else " (an operator advisory)"))
    if sc.liner is not None and sc.liner.measurements_csv is not None:
        from .calibration import check_against_table, read_measurements

        m = read_measurements(sc.liner.measurements_csv)
        if m.quantity != "lifter_height_m":
            check_against_table(m, facts)
    H = sc.operating_history
    if H is not None:
        hist = (oh.from_schedule(H.schedule, H.repeat) if H.source == "schedule" else
                oh.from_csv(H.csv, facts.critical_speed_rad_s, H.repeat, source=H.source))
        hist.check_covers(sc.horizon.duration_s)
        hist.check_within((t.axes["speed_fraction_critical"][0], t.axes["speed_fraction_critical"][-1]),
                          (t.axes["filling_fraction"][0], t.axes["filling_fraction"][-1]))
    if sc.liner is not None and "wear_volume_rate_m3_s" in t.outputs:
        k = sc.liner.wear_scale_factor
        rmax = float(np.max(t.values["wear_volume_rate_m3_s"]))
        if rmax > 0 and facts.wearable_volume_m3 / (k * rmax) < MIN_LINER_LIFE_S:
            raise InputError("liner.wear_scale_factor", k,
                             f"wears the whole liner ({facts.wearable_volume_m3:.4g} m^3) in "
                             f"{facts.wearable_volume_m3 / (k * rmax):.3g} s at the table's largest wear rate; must be "
                             f"<= {facts.wearable_volume_m3 / (rmax * MIN_LINER_LIFE_S):.3g} (a liner life of at least {MIN_LINER_LIFE_S:g} s)")
    if sc.kind == "closed_loop" and "nominal_feed_t_h" in sc.ore.charge:
        pmax = float(np.max(t.values["net_power_W"]))
        cap = pmax / 1e3 / (sc.ore.specific_energy_kWh_t * sc.ore.hardness_factor)
        feed = sc.ore.charge["nominal_feed_t_h"]
        if feed > FEED_CAPACITY_FACTOR * cap:
            raise InputError("ore.nominal_feed_t_h", feed,
                             f"must be <= {FEED_CAPACITY_FACTOR:g} x the mill's grinding capacity ({cap:.4g} t/h at the "
                             f"table's largest net power {pmax:.4g} W and {sc.ore.specific_energy_kWh_t:g} kWh/t)")
    return case


def check_store_file(path, field: str = "store.database") -> None:
    """A history store that exists must be an SQLite file whose tables have the columns this version writes
    (read only: nothing is created or changed here)."""
    import sqlite3

    from . import history

    p = Path(path)
    if p.is_dir():
        raise InputError(field, str(p), "is a folder, not a database file")
    if p.parent.exists() and not p.parent.is_dir():
        raise InputError(field, str(p), f"cannot be made: {p.parent} is a file")
    if not p.exists():
        return
    try:
        with open(p, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise InputError(field, str(p), f"cannot be read ({exc.strerror})") from None
    if head and head != b"SQLite format 3\x00":
        raise InputError(field, str(p), "is not an SQLite database")
    want = sqlite3.connect(":memory:")
    try:
        want.executescript(history._SCHEMA)
        db = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
        try:
            for (table,) in want.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall():
                have = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
                need = {r[1] for r in want.execute(f"PRAGMA table_info({table})")}
                if have and not need <= have:
                    raise InputError(field, str(p), f"has a table {table} without the columns {sorted(need - have)}: "
                                     "not a milltwin history store")
        finally:
            db.close()
    except sqlite3.DatabaseError as exc:
        raise InputError(field, str(p), f"is not a usable SQLite database ({exc})") from None
    finally:
        want.close()


def run(scenario, out, *, progress: bool = False, overwrite: bool = False) -> TwinResult:
    """Run ``scenario`` and write its outputs under ``out``.

    The outputs are written into a work folder beside ``out`` and renamed into place when complete
    (:mod:`dem.outdir`); an existing result in ``out`` is refused unless ``overwrite``, which replaces it
    whole. With a ``[store] database`` the run's measurements, liner state and run row are written in
    one transaction at the end (:meth:`twin.history.PendingRun.commit`): a run that fails or is killed
    leaves the store as it was.
    """
    from milltwin.dem.outdir import check_out, staged_dir

    t0 = _time.perf_counter()
    case = check_inputs(scenario)
    out = check_out(out, overwrite=overwrite)
    comp = compose(scenario)
    store = pending = None
    if scenario.store_path is not None:
        from .history import HistoryStore

        store = HistoryStore(scenario.store_path)
        pending = store.pending_run(case.name)
    try:
        with staged_dir(out, overwrite=overwrite) as work:
            runner = {"operator_advisory": _advisory, "closed_loop": _closed_loop, "drive_transient": _drive_transient,
                      "maintenance_planning": _maintenance, "plant_tracking": _plant_tracking}[scenario.kind]
            _stage(progress, f"{scenario.kind.replace('_', ' ')} {scenario.name}: building "
                             + ", ".join(comp.as_dict()["built"]))
            if scenario.kind in ("closed_loop", "plant_tracking"):
                kind = runner(scenario, case, work, pending, progress=progress)
            else:
                kind = runner(scenario, case, work, pending)
            _stage(progress, "writing the report and time series")
            results, sections, frames, files, rates, extra = (kind.results, kind.sections, kind.frames,
                                                              list(kind.files), kind.rates, kind.extra)
            wall = _time.perf_counter() - t0
            summary = {"name": scenario.name, "kind": scenario.kind, "description": scenario.description,
                       "source": scenario.source, "scenario": str(scenario.path) if scenario.path else None,
                       "case": case.name, "table": str(scenario.mill.table_path) if scenario.mill.table_path else None,
                       "models": comp.as_dict(), "rates": rates, "results": results, "wall_s": wall, **extra}
            if scenario.start is not None:
                summary["start"] = scenario.start.isoformat()
                frames = {name: with_timestamps(fr, scenario.start) for name, fr in frames.items()}
                results.update(calendar_dates(results, scenario.start))
            for name, fr in frames.items():
                files += rp.write_series(work, name, fr, scenario.outputs_parquet)
            files = sorted(set(files) | {"summary.json", "report.html"})
            summary["files"] = files
            role = results.pop("store_role", "forecast")
            if pending is None:
                summary = _write_summary(work, scenario, summary, sections, files)
            else:
                w_end = results.get("liner_state_end")
                op_end = results.get("operating_h_end")
                with pending.commit(scenario.name, scenario.kind, wall, w_end, op_end, role) as run_id:
                    summary["store"] = {"database": str(store.path), "run_id": run_id, "role": role,
                                        **extra.get("store", {})}
                    if pending.state is not None:
                        summary["store"]["liner_state_recorded"] = {"liner_state": pending.state.liner_state,
                                                                    "basis": pending.state.basis}
                    summary = _write_summary(work, scenario, summary, sections, files)
                    pending.set_summary(summary)
    finally:
        if store is not None:
            store.close()
    return TwinResult(summary, out, frames)


def _write_summary(work, scenario, summary, sections, files):
    summary = _clean(summary)
    (work / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    econ = getattr(scenario, "economics", None)
    rp.write_html(work, f"{scenario.name} — {scenario.kind.replace('_', ' ')}", summary, sections, files,
                  currency=getattr(econ, "currency", None) or "USD", template=scenario.report_template)
    return summary


# ======================================================================================= advisory
def _advisory(sc, case, out, store):
    from .advisory import advise
    from .tables import charge_rows, load_table, mill_facts

    t = load_table(sc.mill.table_path, case)
    facts = mill_facts(t)
    w = _liner_state_now(sc, store, case.name)
    w_rel, rel_info = _reline_state(sc, facts)
    econ = _economics(sc, facts, w_rel)
    op = sc.operation
    axis, ref = op.speed_axis, facts.speed_reference      # (the table's: check_inputs)
    a = advise(t, facts, econ, filling_fraction=op.filling_fraction, liner_state=w, band=op.speed_band,
               objective=op.objective, max_power_W=op.max_power_W, candidates=op.candidates,
               wear_scale_factor=sc.liner.wear_scale_factor, currency=sc.economics.currency,
               wear_scale_factor_rel_sd=sc.liner.wear_scale_factor_rel_sd or 0.0)
    cur = sc.economics.currency
    fig, ax = rp.figure(3, 1, size=(8, 8), sharex=True)
    c = a.candidates
    x = 100 * c[axis]
    ax[0, 0].plot(x, c["net_power_W"] / 1e3, "o-", label="net power")
    if np.isfinite(c["useful_power_W"]).any():
        ax[0, 0].plot(x, c["useful_power_W"] / 1e3, "s--", label="useful grinding power")
    if op.max_power_W:
        ax[0, 0].axhline(op.max_power_W / 1e3, color="r", lw=0.8, ls=":", label="power limit")
    ax[0, 0].set_ylabel("power [kW]")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].plot(x, c["throughput_t_h"], "o-", color="C2")
    ax[1, 0].set_ylabel("throughput [t/h]")
    ax2 = ax[1, 0].twinx()
    ax2.plot(x, c["wear_volume_rate_m3_s"] * 3.6e9, "^-", color="C3")
    ax2.set_ylabel("wear rate [cm³/h]", color="C3")
    ax[2, 0].plot(x, c["cost_per_t"], "o-", label="total")
    ax[2, 0].plot(x, c["energy_cost_per_t"], "--", label="energy")
    ax[2, 0].plot(x, c["liner_cost_per_t"], ":", label="liner")
    ax[2, 0].set_ylabel(f"cost [{cur}/t]")
    ax[2, 0].set_xlabel(f"speed [% of {ref}]")
    ax[2, 0].legend(fontsize=8)
    for axx in ax[:, 0]:
        axx.axvline(100 * a.speed_fraction, color="k", lw=0.8)
    img = rp.save(fig, out / "candidates.png")
    rec = a.point
    charge = charge_rows(t, facts, op.filling_fraction, econ.ball_filling_fraction, econ.ore_bulk_density_kg_m3)
    results = {f"recommended_{axis}": a.speed_fraction, "recommended_speed_rpm": a.speed_rpm,
               "recommended_speed_rad_s": a.speed_fraction * facts.reference_speed_rad_s,
               "reason": a.reason, "binding": a.binding, "objective": a.objective,
               "at_recommended": rec, "liner_state": w, "filling_fraction": op.filling_fraction,
               "charge": dict(charge),
               "hardness_factor": sc.ore.hardness_factor, "wear_scale_factor": sc.liner.wear_scale_factor,
               "relining": rel_info, "liner_state_end": w, "store_role": "observed"}
    sec = rp.Section("Recommended speed", [a.reason], [(img, "Candidate speeds: power, throughput and wear, cost per tonne")],
                     [("At the recommended speed", [(f"speed [% of {ref}]", 100 * a.speed_fraction),
                                                     ("speed [rpm]", a.speed_rpm), ("net power [kW]", rec["net_power_W"] / 1e3),
                                                     ("throughput [t/h]", rec["throughput_t_h"]),
                                                     (f"cost [{cur}/t]", rec["cost_per_t"]),
                                                     ("liner state w", w), *charge,
                                                     ("ore hardness factor", sc.ore.hardness_factor)]),
                      ("Candidate speeds", c)])
    rates = {"surrogates": "steady state (no time stepping)"}
    return rp.KindOutput(results, [sec], {"candidates": c}, [img], rates)


# ======================================================================================= plant tracking
def _plant_tracking(sc, case, out, store, progress=False):
    from .tracking import run_plant_tracking

    return run_plant_tracking(sc, case, out, store, progress=progress)


# ======================================================================================= drive transient
def _drive_transient(sc, case, out, store):
    from .drive_transient import run_drive_transient

    frame, kpis, parts = run_drive_transient(sc, case)
    fig, ax = rp.figure(3, 1, size=(8, 8), sharex=True)
    ax[0, 0].plot(frame["time_s"], frame["mill_speed_rpm"], label="mill speed")
    ax[0, 0].step(frame["time_s"], frame["mill_speed_setpoint_rad_s"] * 60 / (2 * math.pi), where="post", ls="--",
                  label="setpoint")
    ax[0, 0].set_ylabel("mill speed [rpm]")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].plot(frame["time_s"], frame["stator_current_A"], color="C1")
    ax[1, 0].set_ylabel("stator current [A rms]")
    ax[2, 0].plot(frame["time_s"], frame["electromagnetic_torque_N_m"] / 1e3, color="C2", label="motor torque")
    ax[2, 0].set_ylabel("torque [kN m]")
    ax[2, 0].set_xlabel("time [s]")
    img = rp.save(fig, out / "transient.png")
    results = {"kpis": kpis, "drive": parts}
    sec = rp.Section("Drive transient", [f"{parts['system']}: motor {parts['motor']} "
                                         f"({parts['motor_rated_power_W'] / 1e6:.3g} MW), gear ratio {parts['gear_ratio']:.4g}, "
                                         f"mill inertia {parts['mill_inertia_kg_m2']:.4g} kg m², load {parts['load']}."],
                     [(img, "Mill speed, stator current and motor torque")], [("KPIs", list(kpis.items()))])
    rates = {"setpoint_schedule": "changes at the given instants (input held between)",
             "drive_max_step_s": sc.horizon.drive_time_step_s, "record_every_s": sc.horizon.record_every_s}
    return rp.KindOutput(results, [sec], {"timeseries": frame}, [img], rates)


# ======================================================================================= closed loop
def _closed_loop(sc, case, out, store, progress=False):
    from .closed_loop import run_closed_loop_scenario

    return run_closed_loop_scenario(sc, case, out, store, progress=progress)


# ======================================================================================= maintenance
def _maintenance(sc, case, out, store):
    import pandas as pd

    from milltwin.dem.profile_evolution import save_profile_csv

    from . import operating_history as oh
    from .calibration import calibrate, read_measurements
    from .liner_life import band_scale_factors, integrate, surrogate_relative_error
    from .profiles import profile_series
    from .tables import charge_rows, load_table, mill_facts

    t = load_table(sc.mill.table_path, case)
    facts = mill_facts(t)
    H = sc.operating_history
    if H.source == "schedule":
        hist = oh.from_schedule(H.schedule, H.repeat)
    else:
        hist = oh.from_csv(H.csv, facts.critical_speed_rad_s, H.repeat, source=H.source)
    T = sc.horizon.duration_s
    hist.check_covers(T)
    hist.check_within((t.axes["speed_fraction_critical"][0], t.axes["speed_fraction_critical"][-1]),
                      (t.axes["filling_fraction"][0], t.axes["filling_fraction"][-1]))
    ts = np.linspace(0.0, min(T, hist.length_s), 257)
    s_mean = float(np.mean(hist.at(ts)[0]))
    J_mean = float(np.mean(hist.at(ts)[1]))
    w_axis = t.axes["liner_state"]
    series = profile_series(case, t, s_mean, J_mean, float(w_axis[-1]),
                                                        steps=sc.horizon.profile_steps) if case.lifters is not None else None
    w_rel, rel_info = _reline_state(sc, facts, series)
    if w_rel > w_axis[-1] + 1e-12:
        raise InputError("liner.relining", rel_info["value"],
                         f"corresponds to liner state {w_rel:.4g}, beyond the table's liner_state axis (max {w_axis[-1]:g})")
    econ = _economics(sc, facts, w_rel)
    dt = sc.horizon.liner_time_step_h * 3600.0
    extra = {}
    # calibration
    cal = None
    k, sig_cal = sc.liner.wear_scale_factor, sc.liner.wear_scale_factor_rel_sd
    meas = None
    if sc.liner.measurements_csv is not None:
        meas = read_measurements(sc.liner.measurements_csv)
        if store is not None:           # checked now, written with the run at its end
            extra["store"] = {"measurements": store.stage_measurements(meas.quantity, meas.unit, meas.operating_h,
                                                                       meas.values, str(meas.source))}
        cal = calibrate(t, facts, econ, hist, meas, series, k0=k, dt_s=dt, scheme=sc.horizon.liner_scheme)
        k, sig_cal = cal.scale_factor, cal.sigma_rel
    w0 = _liner_state_now(sc, store, case.name)
    sig_sur = surrogate_relative_error(t, hist, T, w_rel)
    lanes, sig = band_scale_factors(k, sig_cal, sig_sur)
    life = integrate(t, facts, econ, hist, w0=w0, t_end_s=T, dt_s=dt, scale_factors=lanes, w_reline=w_rel,
                     scheme=sc.horizon.liner_scheme)
    life.sigma_rel = sig
    tracked = H.source == "csv" and not H.repeat
    if store is not None and tracked:
        # recorded plant operation from the current state: its end is the plant's state now
        import hashlib

        store.stage_state(float(life.liner_state[0, -1]), float(life.operating_h[-1]), basis="tracked",
                          history_sha256=hashlib.sha256(Path(H.csv).read_bytes()).hexdigest(),
                          note=f"tracked over {Path(H.csv).name}")
    # step-size check: the same run at half the step (stated order -> error estimate of the plan)
    half = integrate(t, facts, econ, hist, w0=w0, t_end_s=T, dt_s=0.5 * dt, scale_factors=lanes[:1], w_reline=w_rel,
                     scheme=sc.horizon.liner_scheme, record=False)
    p = life.order
    err_w = float(np.max(np.abs(np.interp(life.time_s, half.time_s, half.liner_state[0]) - life.liner_state[0]))) \
        * 2 ** p / (2 ** p - 1)
    # tables
    rows = pd.DataFrame({"time_h": life.time_s / 3600.0, "time_d": life.time_s / 86400.0, "operating_h": life.operating_h,
                         "liner_state": life.liner_state[0], "liner_state_low_wear": life.liner_state[1],
                         "liner_state_high_wear": life.liner_state[2],
                         "worn_mass_fraction": facts.worn_mass_fraction(life.liner_state[0]),
                         "speed_fraction_critical": life.speed_fraction_critical,
                         "filling_fraction": life.filling_fraction, "availability": life.availability,
                         "net_power_W": life.net_power_W, "throughput_t_h": life.throughput_t_h,
                         "wear_volume_rate_m3_s": life.wear_volume_rate_m3_s, "cost_rate_per_h": life.cost_rate_per_h})
    if series is not None:
        rows["lifter_height_m"] = series.height_at(np.clip(life.liner_state[0], 0, series.w[-1]))
    # cumulative cost: energy integrated (trapezoid) + one reline cost per nominal event
    e_rate = (life.net_power_W / sc.economics.drive_efficiency / 3.6e6 * sc.economics.energy_price_per_kWh
              * life.availability)            # currency per s
    energy_cum = np.concatenate([[0.0], np.cumsum(0.5 * (e_rate[1:] + e_rate[:-1]) * np.diff(life.time_s))])
    reline_cum = np.array([sc.economics.reline_cost * sum(ev["time_s"] <= tt for ev in life.relinings[0])
                           for tt in life.time_s])
    rows["energy_cost_cumulative"] = energy_cum
    rows["relining_cost_cumulative"] = reline_cum
    tonnes = np.concatenate([[0.0], np.cumsum(0.5 * (life.throughput_t_h[1:] + life.throughput_t_h[:-1])
                                              * np.diff(life.time_s) / 3600.0)])
    rows["ore_ground_t"] = tonnes
    ev_rows = [{"lane": lane, "time_h": e["time_s"] / 3600.0, "time_d": e["time_s"] / 86400.0,
                "operating_h": e["operating_h"]} for lane, evs in zip(("nominal", "low_wear", "high_wear"), life.relinings)
               for e in evs]
    relinings = pd.DataFrame(ev_rows, columns=["lane", "time_h", "time_d", "operating_h"])
    frames = {"liner_life": rows, "relinings": relinings}
    first = [life.first_relining_h(i) for i in range(3)]
    results = {
        "wear_scale_factor": k, "wear_scale_factor_sigma_rel": sig_cal, "sigma_rel": sig,
        "band_scale_factors": lanes.tolist(), "relining": {**rel_info, "liner_state": w_rel,
                                                           "worn_mass_fraction": float(facts.worn_mass_fraction(w_rel))},
        "first_relining_h": first[0], "first_relining_d": None if first[0] is None else first[0] / 24.0,
        "first_relining_band_h": [first[2], first[1]],
        "relinings_in_horizon": len(life.relinings[0]),
        "liner_state_start": w0, "liner_state_end": float(life.liner_state[0, -1]),
        "operating_h_end": float(life.operating_h[-1]),
        "store_role": "tracked" if tracked else "forecast",
        "net_power_start_W": float(life.net_power_W[0]), "net_power_end_W": float(life.net_power_W[-1]),
        "ore_ground_t": float(tonnes[-1]), "energy_cost": float(energy_cum[-1]), "relining_cost": float(reline_cum[-1]),
        "cost_per_t": float((energy_cum[-1] + reline_cum[-1]) / tonnes[-1]) if tonnes[-1] > 0 else None,
        "liner_integration": {"scheme": life.scheme, "order": life.order, "dt_h": dt / 3600.0, "steps": life.steps,
                              "wall_s": life.wall_s, "estimated_error_liner_state": err_w,
                              "error_estimate": "Richardson: |w(dt) - w(dt/2)| 2^p / (2^p - 1), max over the horizon"},
        "operating_history": {"source": hist.source, "length_h": hist.length_s / 3600.0, "repeat": hist.repeat,
                              "mean_speed_fraction_critical": s_mean, "mean_filling_fraction": J_mean},
        "charge": dict(charge_rows(t, facts, J_mean, econ.ball_filling_fraction, econ.ore_bulk_density_kg_m3)),
    }
    if cal is not None:
        results["calibration"] = cal.as_dict()
        frames["calibration"] = pd.DataFrame({"operating_h": cal.operating_h, f"measured_{cal.quantity}": cal.measured,
                                              f"fitted_{cal.quantity}": cal.fitted, "residual": cal.residuals})
    if series is not None:
        (out / "profiles").mkdir(exist_ok=True)
        for i, pr in enumerate(series.profiles):
            save_profile_csv(pr, out / "profiles" / f"profile_{i:02d}.csv")
        frames["lifter_height"] = pd.DataFrame({"liner_state": series.w, "lifter_height_m": series.lifter_height_m,
                                                "profile_csv": [f"profiles/profile_{i:02d}.csv" for i in range(len(series.w))]})
        results["profiles"] = {"scheme": series.scheme, "backing_radius_m": series.backing_radius_m,
                               "states": series.w.tolist()}
    from milltwin.dem.sweep import CAMPAIGN_STRESS

    stress = t.provenance.get(CAMPAIGN_STRESS) or []
    if stress:
        results["liner_stress"] = {"by_liner_state": stress,
                                   "source": "the table's wear campaign: the DEM's loads on one lifter pitch through a "
                                             "revolution at each state, plane-strain FEM (dem.stress)"}
        frames["liner_stress"] = pd.DataFrame(stress)
    sections, images = _maintenance_report(sc, out, life, rows, relinings, cal, meas, series, facts, w_rel, results)
    files = images + ([f"profiles/profile_{i:02d}.csv" for i in range(len(series.w))] if series is not None else [])
    rates = {"liner_life_step_h": dt / 3600.0, "operating_history": (
        "piecewise constant; steps cut at its changes" if hist.piecewise_constant else "linear between records"),
        "report_snapshots": "every liner step", "profiles": f"{len(series.w) if series else 0} liner states"}
    return rp.KindOutput(results, sections, frames, files, rates, extra)


def _maintenance_report(sc, out, life, rows, relinings, cal, meas, series, facts, w_rel, results):
    from milltwin.dem.profile_evolution import plot_profiles_png

    cur = sc.economics.currency
    imgs = []
    secs = []
    days = rows["time_d"].to_numpy()
    # wear against time with band
    fig, ax = rp.figure(1, 1, size=(8, 4.5))
    a = ax[0, 0]
    # the band's edges relined at their own dates, so they are drawn as lines; the band of the first
    # relining date is shaded
    first_lo, first_hi = life.first_relining_h(2), life.first_relining_h(1)
    if first_lo is not None:
        a.axvspan(first_lo / 24.0, (first_hi if first_hi is not None else days[-1] * 24.0) / 24.0, color="r",
                  alpha=0.12, label="95 % band of the relining date")
    a.plot(days, rows["liner_state_low_wear"], color="C0", lw=0.8, ls="--",
           label=f"95 % band edges (sigma {results['sigma_rel']['total']:.2g})")
    a.plot(days, rows["liner_state_high_wear"], color="C0", lw=0.8, ls="--")
    a.plot(days, rows["liner_state"], color="C0", lw=1.6, label="liner state w (nominal)")
    a.axhline(w_rel, color="r", ls=":", lw=0.9, label=f"relining threshold w = {w_rel:.3g}")
    for e in life.relinings[0]:
        a.axvline(e["time_s"] / 86400.0, color="r", lw=0.9)
    if meas is not None and cal is not None:
        from .calibration import state_of_reading

        ok = np.ones(len(meas.values), bool)
        if cal.quantity == "lifter_height_m" and series is not None:      # heights the profiles reach
            ok = (meas.values <= series.lifter_height_m[0] + 1e-9) & (meas.values >= series.lifter_height_m[-1] - 1e-9)
        wm, hm = state_of_reading(cal.quantity, meas.values[ok], facts, series), meas.operating_h[ok]
        # measurements are against operating hours: place them at the calendar day of that operating hour
        dm = np.interp(hm, rows["operating_h"], days)
        a.plot(dm, wm, "kx", label="measured (previous liner, as w)")
    a.set_xlabel("time [days]")
    a.set_ylabel("liner state w [-]")
    a.legend(fontsize=8)
    imgs.append(rp.save(fig, out / "wear_vs_time.png"))
    # power and throughput
    # while running: the stops are left out, so that the weekly stops do not draw a comb over the trend; the
    # legend gives the share of the time the mill runs
    fig, ax = rp.figure(2, 1, size=(8, 6), sharex=True)
    running = rows["availability"].to_numpy() > 0
    share = float(np.trapezoid(rows["availability"], rows["time_h"]) / max(rows["time_h"].iloc[-1], 1e-9)) \
        if hasattr(np, "trapezoid") else float(np.mean(rows["availability"]))
    for k, (col, color, label) in enumerate((("net_power_W", "C0", "net power"), ("throughput_t_h", "C2", "throughput"))):
        y = rows[col].to_numpy(float)
        _, f, unit = rp.display_unit(col, float(np.nanmax(np.abs(y))) if len(y) else 0.0)
        ax[k, 0].plot(days, np.where(running, y, np.nan) * f, color=color,
                      label=f"{label} while running (the mill runs {100 * share:.0f} % of the time)")
        ax[k, 0].set_ylabel(f"{label} [{unit}]")
        ax[k, 0].legend(fontsize=8)
    ax[1, 0].set_xlabel("time [days]")
    for e in life.relinings[0]:
        for axx in ax[:, 0]:
            axx.axvline(e["time_s"] / 86400.0, color="r", lw=0.8)
    imgs.append(rp.save(fig, out / "power_throughput.png"))
    # cost
    fig, ax = rp.figure(1, 1, size=(8, 4))
    ax[0, 0].plot(days, rows["energy_cost_cumulative"] / 1e3, label="energy")
    ax[0, 0].plot(days, rows["relining_cost_cumulative"] / 1e3, label="relining")
    ax[0, 0].plot(days, (rows["energy_cost_cumulative"] + rows["relining_cost_cumulative"]) / 1e3, "k", label="total")
    ax[0, 0].set_ylabel(f"cumulative cost [k{cur}]")
    ax[0, 0].set_xlabel("time [days]")
    ax[0, 0].legend(fontsize=8)
    imgs.append(rp.save(fig, out / "cost.png"))
    # profiles
    if series is not None:
        idx = list(range(1, len(series.w)))
        plot_profiles_png(out / "profiles.png", series.new_profile, [series.profiles[i] for i in idx],
                          labels=[f"w = {series.w[i]:.2f}, lifter {1e3 * series.lifter_height_m[i]:.0f} mm" for i in idx],
                          backing_radius_m=series.backing_radius_m, title="Liner profile evolution")
        imgs.append("profiles.png")
        imgs.append(_profile_zoom(out / "profile_zoom.png", series))
    # calibration
    if cal is not None:
        fig, ax = rp.figure(2, 1, size=(8, 6), sharex=True)
        ax[0, 0].plot(cal.operating_h, cal.measured, "ko", label="measured")
        ax[0, 0].plot(cal.curve_h, cal.curve, "C0", label=f"fit, k = {cal.scale_factor:.4g} ± {100 * cal.sigma_rel:.2g} %")
        ax[0, 0].set_ylabel(f"{cal.quantity} [{cal.unit}]")
        ax[0, 0].legend(fontsize=8)
        ax[1, 0].axhline(0, color="k", lw=0.6)
        ax[1, 0].plot(cal.operating_h, cal.residuals, "o", color="C3")
        ax[1, 0].set_ylabel(f"residual [{cal.unit}]")
        ax[1, 0].set_xlabel("operating hours [h]")
        imgs.append(rp.save(fig, out / "calibration.png"))
    f = results["first_relining_h"]
    band = results["first_relining_band_h"]
    if f is None:
        date = f"The liner does not reach the relining threshold within the {sc.horizon.duration_s / 86400:.0f}-day horizon."
    else:
        lo = "beyond the horizon" if band[1] is None else f"{band[1] / 24:.0f}"
        date = (f"Predicted relining after {f / 24:.0f} days ({f:.0f} h calendar); 95 % band "
                f"{band[0] / 24:.0f} to {lo} days.")
        if sc.start is not None:
            from datetime import timedelta

            day = lambda h: (sc.start + timedelta(hours=h)).strftime("%Y-%m-%d")
            date += (f" Relining on {day(f)} (band {day(band[0])} to "
                     f"{'beyond the horizon' if band[1] is None else day(band[1])}).")
    s1 = rp.Section("Relining plan", [date, f"Threshold: {results['relining']['criterion']} = {results['relining']['value']:.4g} "
                                            f"(liner state {w_rel:.4g}, {100 * results['relining']['worn_mass_fraction']:.3g} % of the liner mass)."],
                    [(imgs[0], "Liner state against time with its 95 % band and the relining threshold")],
                    [("Relining events", relinings) if len(relinings) else ("Relining events", [("none in the horizon", "")])])
    s2 = rp.Section("Power and throughput as the liner wears",
                    [f"Net power {results['net_power_start_W'] / 1e3:.4g} kW at the start, {results['net_power_end_W'] / 1e3:.4g} kW at the end."],
                    [(imgs[1], "Net power and throughput")],
                    [("Charge (mean over the operating history)", list(results["charge"].items()))])
    s3 = rp.Section("Cost", [f"Energy {results['energy_cost']:.4g} {cur}, relining {results['relining_cost']:.4g} {cur}, "
                             f"{results['ore_ground_t']:.4g} t ground: {results['cost_per_t'] or float('nan'):.3g} {cur}/t."],
                    [(imgs[2], "Cumulative cost")])
    secs += [s1, s2, s3]
    if series is not None:
        secs.append(rp.Section("Liner profile evolution", [f"New profile worn by the table's wear ({series.scheme})."],
                               [("profiles.png", "Profiles at liner states 0 to the table's end"),
                                ("profile_zoom.png", "One lifter pitch, unrolled (arc length at the shell against depth)")],
                               [("Lifter height against liner state", [(f"w = {w:.3f}", f"{1e3 * h:.1f} mm") for w, h in
                                                                      zip(series.w, series.lifter_height_m)])]))
    if cal is not None:
        secs.append(rp.Section("Calibration of the wear scale factor",
                               [f"k = {cal.scale_factor:.4g}, 1-sigma {100 * cal.sigma_rel:.2g} %, 95 % interval "
                                f"[{cal.ci95[0]:.4g}, {cal.ci95[1]:.4g}] from {cal.n} measurements of {cal.quantity}; "
                                f"rms residual {cal.rmse:.3g} {cal.unit}."],
                               [("calibration.png", "Fit and residuals")]))
    if "liner_stress" in results:
        st = results["liner_stress"]["by_liner_state"]
        ws = np.array([r["liner_state"] for r in st])
        vm = np.array([r["peak_von_mises_Pa"] for r in st])
        fig, ax = rp.figure(1, 1, size=(8, 4))
        ax[0, 0].plot(ws, vm / 1e6, "o-", label="peak von Mises stress of a liner section through a revolution")
        ax[0, 0].axvline(w_rel, color="r", ls=":", lw=0.9, label=f"relining threshold w = {w_rel:.3g}")
        ax[0, 0].axvspan(results["liner_state_start"], results["liner_state_end"], color="C0", alpha=0.1,
                         label="this plan's liner states")
        ax[0, 0].set_xlabel("liner state w [-]")
        ax[0, 0].set_ylabel("peak von Mises [MPa]")
        ax[0, 0].legend(fontsize=8)
        imgs.append(rp.save(fig, out / "liner_stress.png"))
        at = float(np.interp(w_rel, ws, vm)) if ws[0] <= w_rel <= ws[-1] else None
        tab = [(f"w = {r['liner_state']:.3f}", f"{r['peak_von_mises_Pa'] / 1e6:.3g} MPa"
                + (f", damage {r['fatigue_damage_per_revolution']:.3g} per revolution"
                   if "fatigue_damage_per_revolution" in r else "")) for r in st]
        secs.append(rp.Section("Liner stress as the liner wears",
                               [f"Peak von Mises stress of one lifter pitch through a revolution at each of the table's "
                                f"campaign states: {vm[0] / 1e6:.3g} MPa new, {vm[-1] / 1e6:.3g} MPa at w = {ws[-1]:.3g}"
                                + (f"; {at / 1e6:.3g} MPa at the relining threshold." if at is not None else ".")],
                               [("liner_stress.png", "Peak stress against liner state")],
                               [("Peak stress by liner state", tab)]))
    li = results["liner_integration"]
    secs.append(rp.Section("Numerics", [f"Liner life: {li['scheme']} (order {li['order']}), step {li['dt_h']:.4g} h, "
                                        f"{li['steps']} steps in {li['wall_s']:.3g} s; estimated error in w {li['estimated_error_liner_state']:.2g}."]))
    return secs, imgs


def _profile_zoom(path, series):
    """One lifter pitch of every profile, unrolled: arc length at the backing radius against the depth
    below it [mm], so that the lifter's loss of height and shape is visible."""
    prof0 = series.new_profile
    on = prof0.lifter == 0
    xy = prof0.nodes_m[on]
    mid = math.atan2(xy[:, 1].mean(), xy[:, 0].mean())
    n_l = int(prof0.lifter.max()) + 1
    half = math.pi / n_l
    Rb = series.backing_radius_m
    fig, ax = rp.figure(1, 1, size=(8, 4))
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for i, (w, p) in enumerate(zip(series.w, series.profiles)):
        nodes = np.vstack((p.nodes_m, p.nodes_m[:1]))
        ang = np.angle(np.exp(1j * (np.arctan2(nodes[:, 1], nodes[:, 0]) - mid)))
        keep = np.abs(ang) <= 1.2 * half
        r = np.hypot(nodes[:, 0], nodes[:, 1])
        x = np.where(keep, ang * Rb * 1e3, np.nan)
        col = "k" if i == 0 else cmap(0.15 + 0.7 * i / max(1, len(series.w) - 1))
        ax[0, 0].plot(x, (Rb - r) * 1e3, color=col, lw=1.2 if i == 0 else 0.9, label=f"w = {w:.2f}")
    ax[0, 0].axhline(0.0, color="k", ls="--", lw=0.6)
    ax[0, 0].invert_yaxis()
    ax[0, 0].set_xlabel("arc length at the backing radius [mm]")
    ax[0, 0].set_ylabel("depth below the backing [mm]")
    ax[0, 0].legend(fontsize=7, ncol=2)
    return rp.save(fig, path)
