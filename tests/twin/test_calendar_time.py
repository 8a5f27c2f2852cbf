"""Calendar time: a scenario's ``start`` dates its time series and its relining; a plant CSV is read on its
own ISO 8601 timestamps; a date-time without a time zone is refused (exit 2, one line)."""
from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from milltwin.millbase.errors import InputError
from milltwin.twin.operating_history import from_csv
from milltwin.twin.scenario import parse_timestamp

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_timestamps_need_a_time_zone():
    d = parse_timestamp("2027-01-01T06:00+03:00", "start")
    assert d.utcoffset() == timedelta(hours=3)
    assert parse_timestamp("2027-01-01T03:00Z", "start") == d            # the same instant
    with pytest.raises(InputError, match="time zone"):
        parse_timestamp("2027-01-01T06:00", "start")
    with pytest.raises(InputError, match="ISO 8601"):
        parse_timestamp("1st of January", "start")


def test_plant_csv_is_read_on_its_own_timestamps(tmp_path):
    # across a daylight-saving change: +01:00 then +02:00; the hours between rows are 1, 1 (not 1, 2)
    p = tmp_path / "plant.csv"
    pd.DataFrame({"timestamp": ["2027-03-28T00:00+01:00", "2027-03-28T01:00+01:00", "2027-03-28T03:00+02:00"],
                  "speed_fraction_critical": [0.74, 0.75, 0.76], "filling_fraction": [0.42, 0.42, 0.42]}).to_csv(p, index=False)
    h = from_csv(p, 1.9)
    np.testing.assert_allclose(h.times_s, [0.0, 3600.0, 7200.0])
    pd.DataFrame({"timestamp": ["2027-03-28T00:00", "2027-03-28T01:00"], "speed_fraction_critical": [0.7, 0.7],
                  "filling_fraction": [0.42, 0.42]}).to_csv(p, index=False)
    with pytest.raises(InputError, match="time zone"):
        from_csv(p, 1.9)


def test_a_started_plan_is_dated(tmp_path):
    """The maintenance plan with a start: every time series carries ISO timestamps from it, and the relining
    date is the start plus the first relining's hours."""
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    sc = Scenario.from_toml(SCENARIOS / "mshts_5500x6500_maintenance.toml",
                            overrides={"start": "2027-01-01T06:00+03:00", "horizon.duration_h": 2000.0})
    res = run(sc, tmp_path / "plan")
    s = json.loads((tmp_path / "plan" / "summary.json").read_text())
    assert s["start"] == "2027-01-01T06:00:00+03:00"
    life = pd.read_csv(tmp_path / "plan" / "liner_life.csv")
    t0 = datetime(2027, 1, 1, 6, tzinfo=timezone(timedelta(hours=3)))
    for stamp, h in zip(life["timestamp"].iloc[[0, -1]], life["time_h"].iloc[[0, -1]]):
        assert datetime.fromisoformat(stamp) == t0 + timedelta(hours=float(h))
    f = res.summary["results"]["first_relining_h"]
    if f is not None:
        assert datetime.fromisoformat(res.summary["results"]["first_relining_date"]) == t0 + timedelta(hours=f)
