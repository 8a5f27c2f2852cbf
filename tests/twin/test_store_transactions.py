"""The history store survives crashes and concurrent writers, and keeps plans apart from the plant's history.

- A run killed (SIGKILL) mid-run, before or inside its commit, leaves the store as it was: its
  measurements do not block the corrected file afterwards.
- A measurement is corrected or withdrawn on purpose (``milltwin store``), keeping the old row.
- Plans (forecasts) never move the current liner state; recorded plant operation (tracked) does, once.
- Concurrent writers: a run that built on a state another run changed meanwhile is refused, so the
  last writer does not win; many read-modify-write writers in parallel lose no update.
"""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from milltwin.millbase.errors import InputError
from milltwin.twin.history import HistoryStore, StoreChanged

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "mshts_5500x6500_maintenance.toml"
MEASUREMENTS = REPO / "scenarios" / "data" / "mshts_5500x6500_liner_mass_SYNTHETIC.csv"
MILL = "mshts_5500x6500_slice"
ENV = {**os.environ, "PYTHONPATH": str(REPO), "NUMBA_NUM_THREADS": "1"}


def _cli(args, **kw):
    return subprocess.run([sys.executable, "-m", "milltwin.twin.cli", *map(str, args)], cwd=REPO, env=ENV,
                          capture_output=True, text=True, **kw)


def _sets(**kv):
    out = []
    for k, v in kv.items():
        out += ["--set", f"{k}={v}"]
    return out


def _wrong_file(tmp_path):
    """The shipped measurements with one value typed wrong (a digit dropped at 3000 h)."""
    text = MEASUREMENTS.read_text().replace("3000,71703.7", "3000,7170.37")
    p = tmp_path / "typo.csv"
    p.write_text(text)
    return p


def _counts(db):
    c = sqlite3.connect(db)
    try:
        return {t: c.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0]
                for t in ("measurements", "runs", "liner_states")}
    finally:
        c.close()


def _killed_run(tmp_path, patch: str, args):
    """Run the CLI in a child that SIGKILLs itself at the point ``patch`` names ("module:attribute")."""
    mod, attr = patch.split(":")
    owner, _, name = attr.rpartition(".")
    code = textwrap.dedent(f"""
        import os, signal, importlib
        m = importlib.import_module({mod!r})
        for part in {owner!r}.split(".") if {owner!r} else []:
            m = getattr(m, part)
        def die(*a, **k):
            os.kill(os.getpid(), signal.SIGKILL)
        setattr(m, {name!r}, die)
        from milltwin.twin.cli import main
        main({[str(a) for a in args]!r})
    """)
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=ENV, capture_output=True, text=True)


SHORT = {"horizon.duration_h": 2000.0, "horizon.liner_time_step_h": 168.0, "horizon.profile_steps": 3}


@pytest.mark.parametrize("kill_at", ["milltwin.twin.calibration:calibrate", "milltwin.twin.history:HistoryStore._insert_state"])
def test_a_run_killed_mid_run_leaves_the_store_and_the_result_as_they_were(tmp_path, kill_at):
    """Killed during its calibration (after reading and checking the measurements) or inside its
    commit (after the measurements' rows, before the state's): no row of the run is in the store, no
    result folder appears, and the corrected file then goes in. Before, the measurements were committed
    first and the corrected file was refused ("conflicts with the stored value")."""
    db = tmp_path / "h.sqlite"
    with HistoryStore(db):
        pass
    before = _counts(db)
    out = tmp_path / "plan"
    common = [SCENARIO, "--out", out, *_sets(**{"store.database": f'"{db}"', **SHORT})]
    r = _killed_run(tmp_path, kill_at, ["run", *common, "--set", f'liner.measurements_csv="{_wrong_file(tmp_path)}"'])
    assert r.returncode == -signal.SIGKILL, r.stderr
    assert _counts(db) == before
    assert not out.exists()
    r = _cli(["run", *common])                         # the right file: nothing in the way
    assert r.returncode == 0, r.stderr
    c = _counts(db)
    assert c["runs"] == 1 and c["measurements"] == len(pd.read_csv(MEASUREMENTS, comment="#"))
    assert (out / "summary.json").exists()


def test_a_wrong_measurement_is_corrected_or_withdrawn_through_the_cli(tmp_path):
    """A stored typo blocks the right file with a message naming the command that fixes it; after
    `milltwin store correct` the right file imports (as duplicates); `withdraw` frees an hour for a new
    value. Withdrawn rows stay in the store with their reason."""
    db = tmp_path / "h.sqlite"
    st_args = _sets(**{"store.database": f'"{db}"', **SHORT})
    r = _cli(["run", SCENARIO, "--out", tmp_path / "a", *st_args, "--set", f'liner.measurements_csv="{_wrong_file(tmp_path)}"'])
    assert r.returncode == 0, r.stderr             # the typo is only an outlier to the fit
    r = _cli(["run", SCENARIO, "--out", tmp_path / "b", *st_args])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "milltwin store correct" in r.stderr, r.stderr
    assert not (tmp_path / "b").exists()
    r = _cli(["store", "correct", db, "--mill", MILL, "--quantity", "liner_mass_kg", "--at", 3000, "--value",
              71703.7, "--reason", "digit dropped in the survey sheet"])
    assert r.returncode == 0, r.stderr
    r = _cli(["run", SCENARIO, "--out", tmp_path / "b", *st_args])
    assert r.returncode == 0, r.stderr
    with HistoryStore(db) as st:
        active = dict((h, v) for _, h, v, _, _ in st.measurements(MILL))
        assert active[3000.0] == 71703.7
        assert len(st.measurements(MILL, include_withdrawn=True)) == len(active) + 1
    r = _cli(["store", "withdraw", db, "--mill", MILL, "--quantity", "liner_mass_kg", "--at", 7000])
    assert r.returncode == 0, r.stderr
    with HistoryStore(db) as st:
        assert 7000.0 not in [h for _, h, _, _, _ in st.measurements(MILL)]
        st.import_measurements(MILL, "liner_mass_kg", "kg", [7000.0], [66100.0])     # the hour is free again
    r = _cli(["store", "show", db])
    assert r.returncode == 0 and "withdrawn" in r.stdout and "digit dropped" in r.stdout


def test_the_same_plan_twice_does_not_move_the_current_state(tmp_path):
    """The 15-month plan from the stored state (an inspection: 0.053), run twice: both runs start at
    0.053 and end at the same forecast, and the mill's current state is still 0.053. Before, the first
    plan's end became the "current" state and the second started from it (0.053 -> 0.106)."""
    db = tmp_path / "h.sqlite"
    with HistoryStore(db) as st:
        st.record_liner_state(MILL, 0.053, basis="inspection")
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    ends = []
    for name in ("p1", "p2"):
        sc = Scenario.from_toml(SCENARIO, overrides={"store.database": str(db), "liner.state": "from_store"})
        r = run(sc, tmp_path / name).summary["results"]
        assert r["liner_state_start"] == pytest.approx(0.053)
        ends.append(r["liner_state_end"])
    assert ends[0] == ends[1] and ends[0] != 0.053
    with HistoryStore(db) as st:
        assert st.latest_liner_state(MILL) == 0.053
        assert [r[8] for r in st.runs(MILL)] == ["forecast", "forecast"]


def _plant_csv(path, hours):
    pd.DataFrame({"operating_h": [0.0, hours], "speed_fraction_critical": [0.747, 0.747],
                  "filling_fraction": [0.42, 0.42], "availability": [1.0, 1.0]}).to_csv(path, index=False)
    return path


def _tracked(db, csv, hours):
    """The shipped plan turned into tracking: its operating history is the recorded plant operation."""
    import tomllib

    from milltwin.twin.scenario import Scenario, apply_overrides

    data = tomllib.loads(SCENARIO.read_text())
    data["operating_history"] = {"source": "csv", "csv": str(csv), "repeat": False}
    data = apply_overrides(data, {"store.database": str(db), "liner.state": "from_store", "horizon.duration_h": hours,
                                  "horizon.liner_time_step_h": 24.0, "horizon.profile_steps": 3})
    return Scenario.from_dict(data, base_dir=SCENARIO.parent, path=SCENARIO)


def test_recorded_operation_advances_the_state_once(tmp_path):
    """A maintenance run over recorded plant operation (csv, no repeat) is tracking: its end state
    becomes the current state; the same recording applied again is refused (it would count twice)."""
    from milltwin.twin.runner import run

    db = tmp_path / "h.sqlite"
    with HistoryStore(db) as st:
        st.record_liner_state(MILL, 0.01, basis="inspection")
    csv = _plant_csv(tmp_path / "plant_week1.csv", 1000.0)
    r = run(_tracked(db, csv, 1000.0), tmp_path / "t1").summary
    w1 = r["results"]["liner_state_end"]
    assert w1 > 0.01 and r["store"]["role"] == "tracked"
    with HistoryStore(db) as st:
        assert st.latest_liner_state(MILL) == pytest.approx(w1)
    with pytest.raises(InputError, match="count it twice"):
        run(_tracked(db, csv, 1000.0), tmp_path / "t2")
    with HistoryStore(db) as st:
        assert st.latest_liner_state(MILL) == pytest.approx(w1)
    assert not (tmp_path / "t2").exists()


def test_a_run_built_on_a_state_changed_meanwhile_is_refused(tmp_path):
    """Two writers read the same state; the first commits a tracked state; the second's commit is
    refused (StoreChanged) and writes nothing, not even its measurements: it does not overwrite the
    first (last writer wins) nor records a state derived from a stale one."""
    db = tmp_path / "h.sqlite"
    with HistoryStore(db) as st:
        st.record_liner_state("m", 0.10)
    a, b = HistoryStore(db), HistoryStore(db)
    try:
        sa, sb = a.pending_run("m"), b.pending_run("m")
        assert sa.latest_liner_state() == sb.latest_liner_state() == 0.10
        sa.stage_state(0.12, 1000.0, basis="tracked")
        sb.stage_state(0.13, 1000.0, basis="tracked")
        sb.stage_measurements("liner_mass_kg", "kg", [1000.0], [990.0])
        with sa.commit("a", "maintenance_planning", 1.0, 0.12, 1000.0, "tracked"):
            pass
        with pytest.raises(StoreChanged, match="changed during this run"):
            with sb.commit("b", "maintenance_planning", 1.0, 0.13, 1000.0, "tracked"):
                pass
    finally:
        a.close()
        b.close()
    with HistoryStore(db) as st:
        assert st.latest_liner_state("m") == 0.12
        assert st.measurements("m") == [] and [r[2] for r in st.runs("m")] == ["a"]


WRITER = """
import sys
from milltwin.twin.history import HistoryStore, StoreChanged
db, n = sys.argv[1], int(sys.argv[2])
done = refused = 0
with HistoryStore(db) as st:
    while done < n:
        s = st.pending_run("m")
        w = s.latest_liner_state()
        s.stage_state(round(w + 0.001, 9), None, basis="tracked")
        try:
            with s.commit("w", "maintenance_planning", 0.0, None, None, "tracked"):
                pass
            done += 1
        except StoreChanged:
            refused += 1
print(done, refused)
"""


def test_parallel_read_modify_write_writers_lose_no_update(tmp_path):
    """Two processes each add 0.001 to the stored state 40 times, reading and writing as fast as they
    can. With the version check every committed step built on the one before: the state ends at
    exactly 40 + 40 steps, the versions form one chain, and no writer failed on a locked database."""
    db = tmp_path / "h.sqlite"
    with HistoryStore(db) as st:
        st.record_liner_state("m", 0.0)
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, str(db), "40"], cwd=REPO, env=ENV,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate() for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
    with HistoryStore(db) as st:
        assert st.latest_liner_state("m") == pytest.approx(0.080, abs=1e-12)
        rows = st.db.execute("SELECT based_on_version FROM liner_states WHERE basis='tracked' ORDER BY id").fetchall()
    assert [r[0] for r in rows] == list(range(1, 81))      # each step read the version the previous one left
