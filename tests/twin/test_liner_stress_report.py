"""The maintenance report of a mill whose table carries its campaign's liner stresses (a wear campaign with
a ``[stress]`` table, dem.sweep.CAMPAIGN_STRESS) shows peak stress against liner state; a table without them
shows no such section."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[2]
PLAN = REPO / "scenarios" / "mshts_5500x6500_maintenance.toml"
SHORT = {"horizon.duration_h": 500.0, "horizon.liner_time_step_h": 168.0, "horizon.profile_steps": 3}


def test_the_maintenance_report_plots_peak_stress_against_liner_state(tmp_path):
    from milltwin.dem.surrogate import SurrogateTable
    from milltwin.dem.sweep import CAMPAIGN_STRESS
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    t = SurrogateTable.load(REPO / "scenarios" / "tables" / "mshts_5500x6500.npz")
    rows = [{"liner_state": 0.0, "peak_von_mises_Pa": 4.1e6}, {"liner_state": 0.15, "peak_von_mises_Pa": 5.3e6},
            {"liner_state": 0.2997, "peak_von_mises_Pa": 7.0e6, "fatigue_damage_per_revolution": 1e-12}]
    t2 = SurrogateTable(t.axes, t.values, t.errors, t.units, t.meta, {**t.provenance, CAMPAIGN_STRESS: rows}, t.method)
    path = t2.save(tmp_path / "with_stress.npz")
    res = run(Scenario.from_toml(PLAN, overrides={**SHORT, "mill.table": str(path)}), tmp_path / "a")
    r = res.summary["results"]["liner_stress"]
    assert r["by_liner_state"] == rows
    assert (tmp_path / "a" / "liner_stress.png").is_file() and "liner_stress.png" in res.summary["files"]
    df = pd.read_csv(tmp_path / "a" / "liner_stress.csv")
    assert list(df["peak_von_mises_Pa"]) == [4.1e6, 5.3e6, 7.0e6]
    html = (tmp_path / "a" / "report.html").read_text()
    assert "Liner stress as the liner wears" in html and "5.3 MPa" in html
    plain = run(Scenario.from_toml(PLAN, overrides=SHORT), tmp_path / "b")
    assert "liner_stress" not in plain.summary["results"]
    assert "Liner stress as the liner wears" not in (tmp_path / "b" / "report.html").read_text()
