"""Every shipped scenario runs and writes its files; the composer's models match the fidelity table of docs/scenario_format.md;
each kind imports only the packages of its models.

Scenarios whose surrogate table is not shipped yet run on an ANALYTIC stand-in table of the same mill
(tests/twin/conftest.py) so that the wiring is still exercised; the test says so in its output.
Horizons are shortened through overrides (the same ``--set`` mechanism as the CLI).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"

# docs/scenario_format.md "Kinds and the models they build", transcribed independently of
# twin.compose.FIDELITY
DOCUMENTED_FIDELITY = {
    "operator_advisory": (["surrogates", "steady-state optimiser"], ["drive dynamics", "DEM"]),
    "closed_loop": (["NMPC", "reduced drive", "charge dynamics", "surrogates"], ["dq motor", "DEM"]),
    "drive_transient": (["VFD", "dq motor", "drive train"], ["liner wear", "DEM"]),
    "maintenance_planning": (["surrogates", "liner life", "calibration"], ["drive", "NMPC inner loop"]),
    "plant_tracking": (["historian cleaning", "EKF", "surrogates", "steady-state optimiser", "liner state"],
                       ["NMPC", "dq motor", "DEM"]),
}
HANG_GUARD_S = 3600     # only against a hang: a loaded machine takes minutes at most, never an hour
BASELINE_NAMES = {"fixed_speed": "fixed-speed baseline", "power_pi": "power PI baseline"}

SHORT = {
    "maintenance_planning": {"horizon.duration_h": 2500.0, "horizon.liner_time_step_h": 168.0,
                             "horizon.profile_steps": 3},
    # the NMPC's per-step budget (max_time_s, default 1 s of solver time) is one load could reach:
    # raised out of reach, so that the verdicts below count failures and iterations, not seconds
    "closed_loop": {"horizon.duration_h": 0.1, "disturbances.hardness_steps": [[0.05, 1.15]],
                    "controller.max_time_s": 3600.0},
    "drive_transient": {},
    "operator_advisory": {},
    "plant_tracking": {},
}          # as tests/twin/conftest.py (the fixtures run the scenarios with these)
SERIES = {"plant_tracking": ["tracking.csv", "advice.csv"],
          "maintenance_planning": ["liner_life.csv", "relinings.csv", "calibration.csv", "lifter_height.csv"],
          "closed_loop": ["timeseries.csv"], "drive_transient": ["timeseries.csv"],
          "operator_advisory": ["candidates.csv"]}

ESSENTIAL = {"tracking.csv": ["speed_fraction_critical", "ore_holdup_kg", "hardness", "power_bias", "liner_state"],
             "advice.csv": ["advised_speed_fraction_critical", "band_low_fraction_critical", "band_high_fraction_critical"],
             "liner_life.csv": ["time_h", "liner_state", "net_power_W", "throughput_t_h"],
             "timeseries.csv": ["time_s"], "candidates.csv": ["speed_fraction_critical", "cost_per_t"],
             "calibration.csv": ["operating_h", "residual"], "lifter_height.csv": ["liner_state", "lifter_height_m"]}

SHIPPED = sorted(p.name for p in SCENARIOS.glob("*.toml"))


def _kind(path):
    import tomllib

    return tomllib.loads(path.read_text())["kind"]


def test_one_scenario_of_each_kind_per_mill_is_shipped():
    """Seed 003 plant, lab mill, seed 000 and seed 004 SAG mills; one of each kind."""
    import tomllib

    kinds, cases = set(), set()
    for name in SHIPPED:
        raw = tomllib.loads((SCENARIOS / name).read_text())
        kinds.add(raw["kind"])
        cases.add(raw["mill"]["case"])
    assert kinds == set(DOCUMENTED_FIDELITY)
    assert {"cases/mshts_5500x6500_slice.toml", "cases/lab_ball_mill_305.toml", "cases/sag_10370x5190_slice.toml",
            "cases/sag_9480x4880_slice.toml"} <= cases


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_runs_and_writes_its_files(name, shipped_runs):
    summary, out, stand_in = shipped_runs(name)
    kind = summary["kind"]
    assert (out / "summary.json").is_file() and (out / "report.html").is_file()
    assert json.loads((out / "summary.json").read_text())["name"] == summary["name"]
    for f in summary["files"]:
        assert (out / f).is_file(), f
    html = (out / "report.html").read_text()
    import base64

    for f in summary["files"]:
        if f.endswith(".png"):
            # embedded, so that the report stays whole when it is sent alone: the file's own bytes
            src = "data:image/png;base64," + base64.b64encode((out / f).read_bytes()).decode("ascii")
            assert f"src='{src}'" in html, f"{f} is not embedded in the report"
    for series in SERIES[kind]:
        if series == "calibration.csv" and "calibration" not in summary["results"]:
            continue
        df = pd.read_csv(out / series)
        assert len(df) >= 1 or series == "relinings.csv", series      # no relining within a short horizon
        cols = ESSENTIAL.get(series, [])
        if series == "candidates.csv":        # (the speed under the table's speed axis: a vertical mill's is of rated)
            cols = [next(k[len("recommended_"):] for k in summary["results"] if k.startswith("recommended_speed_fraction_")),
                    *cols[1:]]
        cols = cols + ({"closed_loop": ["speed_rad_s", "power_W"],
                                             "drive_transient": ["mill_speed_rad_s", "stator_current_A"]}.get(kind, [])
                                            if series == "timeseries.csv" else [])
        for col in cols:
            assert np.isfinite(df[col].to_numpy(float)).all(), f"{series}: {col}"
    # the composer's models are the documented fidelity table (baselines named in the NMPC's place)
    built, skipped = DOCUMENTED_FIDELITY[kind]
    built = list(built)
    if kind == "closed_loop":
        ctl = summary["results"]["controller"]
        if ctl != "nmpc":
            built[0] = BASELINE_NAMES[ctl]
    assert summary["models"]["built"] == built
    assert summary["models"]["skipped"] == skipped
    if kind == "closed_loop" and summary["results"]["controller"] == "nmpc":
        # the NMPC solves every step on the shipped tables (the lab table's speed axis starts on the band's
        # lower end: a clamped model there made IPOPT hit max_iter at every step, mpc.plant._cheb_basis)
        k = summary["results"]["kpis"]
        assert k["primary_solver_failures"] == 0 and k["fallbacks"] == 0, k


def test_maintenance_plan_physics(shipped_runs):
    """Power follows the table as the liner wears until relining; the band brackets the nominal date."""
    from milltwin.twin.tables import load_table

    summary, out, _ = shipped_runs("mshts_5500x6500_maintenance.toml")
    df = pd.read_csv(out / "liner_life.csv")
    r = summary["results"]
    first = r["first_relining_h"] if r["first_relining_h"] is not None else df["time_h"].iloc[-1]
    before = df[(df["time_h"] < first) & (df["availability"] > 0)]
    # The power moves with w as the mill's table says at the operating point (to the table's rounding, 1e-9).
    # Its sign is the table's physics: seed 001's bar lifters lose power as they wear (less lift); the DEM
    # table of seed 003's wave liner gains ~5 % by w = 0.27 (the shell pockets widen the drum).
    t = load_table(summary["table"])
    for i in (0, -1):
        row = before.iloc[i]
        P = float(t.evaluate("net_power_W", row["speed_fraction_critical"], row["filling_fraction"], row["liner_state"]))
        assert row["net_power_W"] == pytest.approx(P, rel=1e-9)
    assert (before["liner_state"].diff().dropna() >= -1e-15).all()       # w never decreases between relinings
    assert (df["liner_state_low_wear"] <= df["liner_state_high_wear"] + 1e-12)[df["time_h"] < first].all()
    lo, hi = r["first_relining_band_h"]
    if r["first_relining_h"] is not None:
        assert lo <= r["first_relining_h"] and (hi is None or r["first_relining_h"] <= hi)


_PROBE = r"""
import sys, json
from milltwin.twin.scenario import Scenario
from milltwin.twin.runner import run
sc = Scenario.from_toml(sys.argv[1], overrides=json.loads(sys.argv[2]))
run(sc, sys.argv[3])
mods = sorted(m[len('milltwin.'):] for m in sys.modules
              if m.startswith('milltwin.') and m.split('.')[1] in ('mpc', 'drive_models', 'twin', 'dem'))
print(json.dumps(mods))
"""


@pytest.mark.parametrize("name,absent", [
    ("lab_ball_mill_305_advisory.toml", ["mpc", "drive_models", "twin.liner_life", "twin.drive_transient"]),
    ("sag_9480x4880_speed_ramp.toml", ["mpc", "dem.surrogate", "twin.liner_life", "twin.tables", "twin.calibration"]),
    ("mshts_5500x6500_maintenance.toml", ["mpc", "drive_models", "twin.drive_transient", "twin.closed_loop"]),
    ("mshts_5500x6500_plant_tracking.toml", ["twin.liner_life", "twin.calibration", "dem._kernels", "dem.simulation"]),
])
def test_kind_builds_only_its_models(name, absent, tmp_path, table_file):
    """A fresh interpreter runs the scenario; the packages of the skipped models were never imported
    (the maintenance plan never builds the dq motor nor the NMPC; the drive transient never the liner)."""
    import tomllib

    raw = tomllib.loads((SCENARIOS / name).read_text())
    ov = dict(SHORT[raw["kind"]])
    if raw["kind"] == "maintenance_planning":
        ov.update({"horizon.duration_h": 500.0, "horizon.profile_steps": 3, "horizon.liner_time_step_h": 168.0})
        short = tmp_path / "heights.csv"          # three readings over 400 h: a quick calibration
        short.write_text("operating_h,lifter_height_m\n0,0.076\n200,0.0745\n400,0.0728\n")
        ov["liner.measurements_csv"] = str(short)
    table = raw.get("mill", {}).get("table")
    if table is not None and not (SCENARIOS / table).is_file():
        ov["mill.table"] = str(table_file(SCENARIOS / raw["mill"]["case"], SCENARIOS / table.replace(".npz", ".sweep.toml")))
    p = subprocess.run([sys.executable, "-c", _PROBE, str(SCENARIOS / name), json.dumps(ov), str(tmp_path / "out")],
                       capture_output=True, text=True, cwd=REPO, timeout=HANG_GUARD_S)
    assert p.returncode == 0, p.stderr[-2000:]
    mods = json.loads(p.stdout.strip().splitlines()[-1])
    for a in absent:
        assert not any(m == a or m.startswith(a + ".") for m in mods), f"{name} imported {a}"
