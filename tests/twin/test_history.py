"""SQLite history store (twin.history): measurements are not duplicated on re-import, conflicting values
are refused, and runs carry a mill's liner state to the next run."""
from __future__ import annotations

import pytest

from milltwin.millbase.errors import InputError
from milltwin.twin.history import HistoryStore


def test_importing_the_same_measurements_twice_does_not_duplicate(tmp_path):
    db = tmp_path / "h.sqlite"
    hours, values = [0.0, 1000.0, 2000.0], [0.076, 0.065, 0.052]
    with HistoryStore(db) as st:
        assert st.import_measurements("mill_a", "lifter_height_m", "m", hours, values, "f.csv") == \
            {"inserted": 3, "duplicates": 0}
    with HistoryStore(db) as st:          # a new session on the same file
        assert st.import_measurements("mill_a", "lifter_height_m", "m", hours, values, "f.csv") == \
            {"inserted": 0, "duplicates": 3}
        # one new reading among old ones: only it is added
        assert st.import_measurements("mill_a", "lifter_height_m", "m", hours + [3000.0], values + [0.04]) == \
            {"inserted": 1, "duplicates": 3}
        assert len(st.measurements("mill_a")) == 4
        # the same hours for another mill are other measurements
        assert st.import_measurements("mill_b", "lifter_height_m", "m", hours, values)["inserted"] == 3


def test_a_conflicting_value_is_refused(tmp_path):
    with HistoryStore(tmp_path / "h.sqlite") as st:
        st.import_measurements("m", "liner_mass_kg", "kg", [0.0, 500.0], [1000.0, 990.0])
        with pytest.raises(InputError, match="conflicts"):
            st.import_measurements("m", "liner_mass_kg", "kg", [500.0], [980.0])
        assert len(st.measurements("m")) == 2


def test_only_observed_states_carry_over_and_forecasts_are_kept_apart(tmp_path):
    """Runs are all recorded, but a forecast's end state never becomes the current state; an
    inspection does, and so does a later one."""
    with HistoryStore(tmp_path / "h.sqlite") as st:
        assert st.latest_liner_state("m") is None
        st.record_run("m", "plan", "maintenance_planning", 1.0, 0.12, 3000.0, {"a": 1})
        assert st.latest_liner_state("m") is None
        st.record_liner_state("m", 0.05, 2000.0)
        st.record_run("m", "plan", "maintenance_planning", 1.0, 0.2, 5000.0, {})
        assert st.latest_liner_state("m") == pytest.approx(0.05)
        st.record_liner_state("m", 0.07, 2500.0)
        assert st.latest_liner_state("m") == pytest.approx(0.07)
        assert len(st.runs("m")) == 2 and {r[8] for r in st.runs("m")} == {"forecast"}
        with pytest.raises(InputError, match="liner_state"):
            st.record_liner_state("m", 1.5)


def test_a_store_of_the_first_schema_is_migrated(tmp_path):
    """A store written before withdrawals and liner states: its measurements are kept, its advisory
    runs' states (given by the user) become stated states, its plans stay forecasts."""
    import sqlite3

    p = tmp_path / "old.sqlite"
    db = sqlite3.connect(p)
    db.executescript("""
        CREATE TABLE measurements (mill TEXT NOT NULL, quantity TEXT NOT NULL, operating_h REAL NOT NULL,
            value REAL NOT NULL, unit TEXT NOT NULL, source TEXT, imported_utc TEXT NOT NULL,
            UNIQUE (mill, quantity, operating_h));
        CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, mill TEXT NOT NULL, scenario TEXT NOT NULL,
            kind TEXT NOT NULL, started_utc TEXT NOT NULL, wall_s REAL, liner_state_end REAL,
            operating_h_end REAL, summary_json TEXT);
        INSERT INTO measurements VALUES ('m', 'liner_mass_kg', 0.0, 1000.0, 'kg', 'f.csv', 'x');
        INSERT INTO runs (mill, scenario, kind, started_utc, liner_state_end) VALUES
            ('m', 'a', 'operator_advisory', 'x', 0.053), ('m', 'p', 'maintenance_planning', 'x', 0.106);
    """)
    db.commit()
    db.close()
    with HistoryStore(p) as st:
        assert st.measurements("m") == [("liner_mass_kg", 0.0, 1000.0, "kg", "f.csv")]
        assert st.latest_liner_state("m") == pytest.approx(0.053)
        assert [r[8] for r in st.runs("m")] == ["observed", "forecast"]
        st.correct_measurement("m", "liner_mass_kg", 0.0, 1001.0, "recalibrated scale")
        assert st.measurements("m")[0][2] == 1001.0


def test_not_a_database(tmp_path):
    p = tmp_path / "x.sqlite"
    p.write_text("this is not sqlite" * 100)
    with pytest.raises(InputError, match="store.database"):
        HistoryStore(p)


def test_runs_through_the_cli_are_recorded_and_feed_the_next_run(tmp_path, table_file):
    """Two advisory runs on one store: both recorded; a third takes its liner state from the store."""
    from pathlib import Path

    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    sc_path = Path(__file__).resolve().parents[2] / "scenarios" / "lab_ball_mill_305_advisory.toml"
    table = table_file(sc_path.parent / "cases" / "lab_ball_mill_305.toml")
    db = tmp_path / "history.sqlite"
    base = {"mill.table": str(table), "store.database": str(db)}
    for w in (0.05, 0.12):
        run(Scenario.from_toml(sc_path, overrides={**base, "liner.state": w}), tmp_path / f"r{w}")
    s = run(Scenario.from_toml(sc_path, overrides={**base, "liner.state": "from_store"}), tmp_path / "r3").summary
    assert s["results"]["liner_state"] == pytest.approx(0.12)
    with HistoryStore(db) as st:
        assert [r[6] for r in st.runs("lab_ball_mill_305")] == pytest.approx([0.05, 0.12, 0.12])
