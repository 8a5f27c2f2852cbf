"""History store: an embedded SQLite database of a mill's liner measurements, its observed liner states
and the twin's runs, so that liner history carries over from run to run.

Tables
------
``measurements(id, mill, quantity, operating_h, value, unit, source, imported_utc, run_id,
withdrawn_utc, withdrawn_reason, replaced_by)``: at most one *active* (not withdrawn) value per mill,
quantity and hour. Importing the same value again is a no-op (counted as a duplicate); a *different*
value is refused (InputError) rather than silently replaced. A wrong value is corrected or withdrawn
on purpose (:meth:`HistoryStore.correct_measurement`, :meth:`HistoryStore.withdraw_measurement`,
``milltwin store correct|withdraw``): the old row stays, marked withdrawn with its reason, so the store
keeps what was believed when.

``liner_states(id, mill, liner_state, operating_h, basis, run_id, based_on_version, history_sha256,
recorded_utc, note)``: the plant's history of liner states. Only what was observed or tracked goes here:
``basis`` "stated" (a number given as a run's ``liner.state``: the state now), "inspection"
(``milltwin store set-state``) or "tracked" (a maintenance run over *recorded* plant operation:
``operating_history.source = "csv"`` without ``repeat``). The latest row is the mill's current state
(``liner.state = "from_store"``).

``runs(id, mill, scenario, kind, role, started_utc, wall_s, liner_state_end, operating_h_end,
summary_json)``: one row per ``milltwin run`` that names the database. ``role`` "forecast" marks a run
whose end state is a prediction (a maintenance plan, a closed-loop simulation): it is kept for the
record and never becomes the current state, so running a plan twice changes nothing.

``mills(mill, version)``: a counter per mill, raised by every commit that changes its measurements or
states.

Transactions
------------
A run writes nothing until it has finished: :meth:`HistoryStore.pending_run` collects what the run reads
(the state and the version it came from) and what it will write (measurements, a state, the run row),
checking conflicts early; :meth:`PendingRun.commit` writes all of it in one ``BEGIN IMMEDIATE``
transaction, or nothing. A run that took its liner state from the store is refused at commit when the
mill's version has moved since it read it (:class:`StoreChanged`): two concurrent runs cannot both build
on the same state, and the second does not overwrite the first.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import sqlite3
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from milltwin.millbase.errors import InputError, SimulationError

SCHEMA_VERSION = 2
BUSY_TIMEOUT_S = 60.0          # how long a writer waits for another's commit (commits take milliseconds)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS measurements (
    id INTEGER PRIMARY KEY AUTOINCREMENT, mill TEXT NOT NULL, quantity TEXT NOT NULL,
    operating_h REAL NOT NULL, value REAL NOT NULL, unit TEXT NOT NULL, source TEXT,
    imported_utc TEXT NOT NULL, run_id INTEGER, withdrawn_utc TEXT, withdrawn_reason TEXT,
    replaced_by INTEGER);
CREATE UNIQUE INDEX IF NOT EXISTS measurements_active
    ON measurements (mill, quantity, operating_h) WHERE withdrawn_utc IS NULL;
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT, mill TEXT NOT NULL, scenario TEXT NOT NULL, kind TEXT NOT NULL,
    started_utc TEXT NOT NULL, wall_s REAL, liner_state_end REAL, operating_h_end REAL, summary_json TEXT,
    role TEXT);
CREATE TABLE IF NOT EXISTS liner_states (
    id INTEGER PRIMARY KEY AUTOINCREMENT, mill TEXT NOT NULL, liner_state REAL NOT NULL, operating_h REAL,
    basis TEXT NOT NULL, run_id INTEGER, based_on_version INTEGER, history_sha256 TEXT,
    recorded_utc TEXT NOT NULL, note TEXT);
CREATE TABLE IF NOT EXISTS mills (mill TEXT PRIMARY KEY, version INTEGER NOT NULL);
"""

STATE_BASES = ("stated", "inspection", "tracked")


class StoreChanged(SimulationError):
    """The store changed under a run that had read from it: nothing of the run was recorded."""


def _now():
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _finite(field_name, v):
    v = float(v)
    if not math.isfinite(v):
        raise InputError(field_name, v, "must be a finite number")
    return v


class HistoryStore:
    """Open (create) the store at ``path``; use as a context manager or call close()."""

    def __init__(self, path):
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError("store.database", str(self.path), "is a folder, not a database file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            # autocommit mode: every transaction below is explicit (BEGIN IMMEDIATE ... COMMIT)
            self.db = sqlite3.connect(str(self.path), timeout=BUSY_TIMEOUT_S, isolation_level=None)
            self._migrate()
        except sqlite3.DatabaseError as exc:
            raise InputError("store.database", str(self.path), f"is not a usable SQLite database ({exc})") from None

    # ------------------------------------------------------------------------- schema
    def _migrate(self):
        with self._write():
            have = self.db.execute("PRAGMA user_version").fetchone()[0]
            cols = {r[1] for r in self.db.execute("PRAGMA table_info(measurements)")}
            if cols and "withdrawn_utc" not in cols:         # the first schema: UNIQUE on every row
                self.db.execute("ALTER TABLE measurements RENAME TO measurements_v1")
            run_cols = {r[1] for r in self.db.execute("PRAGMA table_info(runs)")}
            for stmt in _SCHEMA.split(";"):
                if stmt.strip():
                    self.db.execute(stmt)
            if cols and "withdrawn_utc" not in cols:
                self.db.execute("INSERT INTO measurements (mill, quantity, operating_h, value, unit, source, imported_utc)"
                                " SELECT mill, quantity, operating_h, value, unit, source, imported_utc FROM measurements_v1")
                self.db.execute("DROP TABLE measurements_v1")
            if run_cols and "role" not in run_cols:
                self.db.execute("ALTER TABLE runs ADD COLUMN role TEXT")
                # the first schema kept every run's end state as the current one; only an advisory's
                # state was the state now (given by the user), the others were forecasts
                self.db.execute("UPDATE runs SET role = CASE kind WHEN 'operator_advisory' THEN 'observed' "
                                "ELSE 'forecast' END")
                self.db.execute("INSERT INTO liner_states (mill, liner_state, operating_h, basis, run_id, recorded_utc, note)"
                                " SELECT mill, liner_state_end, NULL, 'stated', id, started_utc, 'from a run before schema 2'"
                                " FROM runs WHERE role = 'observed' AND liner_state_end IS NOT NULL ORDER BY id")
            if have < SCHEMA_VERSION:
                self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    @contextmanager
    def _write(self):
        """One write transaction, taken at its start (BEGIN IMMEDIATE): all or nothing."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    def close(self):
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------------- versions
    def version(self, mill: str) -> int:
        row = self.db.execute("SELECT version FROM mills WHERE mill=?", (mill,)).fetchone()
        return 0 if row is None else int(row[0])

    def _bump(self, mill: str) -> int:
        self.db.execute("INSERT INTO mills (mill, version) VALUES (?, 1) "
                        "ON CONFLICT(mill) DO UPDATE SET version = version + 1", (mill,))
        return self.version(mill)

    # ------------------------------------------------------------------------- measurements
    def check_measurements(self, mill: str, quantity: str, unit: str, operating_h, values) -> dict:
        """What an import would do, without writing: ``{"inserted": n, "duplicates": m}``; InputError
        for a value that conflicts with an active stored one."""
        new = dup = 0
        for h, v in zip(operating_h, values):
            h, v = float(h), float(v)
            row = self.db.execute("SELECT value FROM measurements WHERE mill=? AND quantity=? AND operating_h=? "
                                  "AND withdrawn_utc IS NULL", (mill, quantity, h)).fetchone()
            if row is None:
                new += 1
            elif math.isclose(row[0], v, rel_tol=1e-12, abs_tol=1e-15):
                dup += 1
            else:
                raise InputError(f"measurement {quantity} at {h:g} h", v,
                                 f"conflicts with the stored value {row[0]:g} {unit} for mill {mill} "
                                 f"(to change it: milltwin store correct {self.path} --mill {mill} "
                                 f"--quantity {quantity} --at {h:g} --value {v:g})")
        return {"inserted": new, "duplicates": dup}

    def _insert_measurements(self, mill, quantity, unit, operating_h, values, source, run_id=None) -> dict:
        counts = self.check_measurements(mill, quantity, unit, operating_h, values)
        if counts["inserted"]:
            for h, v in zip(operating_h, values):
                self.db.execute("INSERT OR IGNORE INTO measurements (mill, quantity, operating_h, value, unit, source, "
                                "imported_utc, run_id) VALUES (?,?,?,?,?,?,?,?)",
                                (mill, quantity, float(h), float(v), unit, source, _now(), run_id))
            self._bump(mill)
        return counts

    def import_measurements(self, mill: str, quantity: str, unit: str, operating_h, values, source: str = "") -> dict:
        """Insert measurements in one transaction; returns ``{"inserted": n, "duplicates": m}``."""
        with self._write():
            return self._insert_measurements(mill, quantity, unit, list(operating_h), list(values), source)

    def _active(self, mill, quantity, operating_h):
        row = self.db.execute("SELECT id, value, unit FROM measurements WHERE mill=? AND quantity=? AND operating_h=? "
                              "AND withdrawn_utc IS NULL", (mill, quantity, float(operating_h))).fetchone()
        if row is None:
            raise InputError("--at", float(operating_h), f"mill {mill} has no active {quantity} measurement at this hour")
        return row

    def correct_measurement(self, mill: str, quantity: str, operating_h: float, value: float, reason: str = "") -> int:
        """Replace the active value at (mill, quantity, hour) by ``value``; the old row is kept,
        withdrawn, with ``reason``. Returns the new row's id."""
        value = _finite("--value", value)
        with self._write():
            old_id, _, unit = self._active(mill, quantity, operating_h)
            now = _now()
            self.db.execute("UPDATE measurements SET withdrawn_utc=?, withdrawn_reason=? WHERE id=?",
                            (now, reason or "corrected", old_id))
            cur = self.db.execute("INSERT INTO measurements (mill, quantity, operating_h, value, unit, source, imported_utc)"
                                  " VALUES (?,?,?,?,?,?,?)", (mill, quantity, float(operating_h), value, unit,
                                                              f"correction of row {old_id}", now))
            self.db.execute("UPDATE measurements SET replaced_by=? WHERE id=?", (cur.lastrowid, old_id))
            self._bump(mill)
        return int(cur.lastrowid)

    def withdraw_measurement(self, mill: str, quantity: str, operating_h: float, reason: str = "") -> int:
        """Withdraw the active value at (mill, quantity, hour): kept, marked withdrawn with ``reason``;
        the same hour may then be imported again. Returns the withdrawn row's id."""
        with self._write():
            old_id, _, _ = self._active(mill, quantity, operating_h)
            self.db.execute("UPDATE measurements SET withdrawn_utc=?, withdrawn_reason=? WHERE id=?",
                            (_now(), reason or "withdrawn", old_id))
            self._bump(mill)
        return int(old_id)

    def measurements(self, mill: str, quantity: str | None = None, include_withdrawn: bool = False):
        """Active measurements (quantity, operating_h, value, unit, source), by quantity and hour."""
        q = "SELECT quantity, operating_h, value, unit, source FROM measurements WHERE mill=?"
        args = [mill]
        if not include_withdrawn:
            q += " AND withdrawn_utc IS NULL"
        if quantity is not None:
            q += " AND quantity=?"
            args.append(quantity)
        return self.db.execute(q + " ORDER BY quantity, operating_h, id", args).fetchall()

    # ------------------------------------------------------------------------- liner states
    def current_state(self, mill: str) -> dict | None:
        """The mill's latest observed or tracked liner state, with the version it stands at."""
        row = self.db.execute("SELECT id, liner_state, operating_h, basis, run_id, history_sha256 FROM liner_states "
                              "WHERE mill=? ORDER BY id DESC LIMIT 1", (mill,)).fetchone()
        if row is None:
            return None
        return {"id": row[0], "liner_state": float(row[1]), "operating_h": row[2], "basis": row[3], "run_id": row[4],
                "history_sha256": row[5], "version": self.version(mill)}

    def latest_liner_state(self, mill: str):
        s = self.current_state(mill)
        return None if s is None else s["liner_state"]

    def _insert_state(self, mill, w, operating_h, basis, run_id=None, based_on_version=None, history_sha256=None,
                      note=""):
        if basis not in STATE_BASES:
            raise InputError("basis", basis, f"must be one of {', '.join(STATE_BASES)}")
        w = _finite("liner_state", w)
        if not 0.0 <= w < 1.0:
            raise InputError("liner_state", w, "must be in [0, 1) (fraction of the wearable liner volume lost)")
        self.db.execute("INSERT INTO liner_states (mill, liner_state, operating_h, basis, run_id, based_on_version, "
                        "history_sha256, recorded_utc, note) VALUES (?,?,?,?,?,?,?,?,?)",
                        (mill, w, None if operating_h is None else float(operating_h), basis, run_id, based_on_version,
                         history_sha256, _now(), note))
        self._bump(mill)

    def record_liner_state(self, mill: str, liner_state: float, operating_h=None, basis: str = "inspection",
                           note: str = "") -> int:
        """Record an observed liner state (an inspection); it becomes the current state. Returns the version."""
        with self._write():
            self._insert_state(mill, liner_state, operating_h, basis, note=note)
            return self.version(mill)

    def liner_states(self, mill: str):
        return self.db.execute("SELECT id, liner_state, operating_h, basis, run_id, recorded_utc, note FROM liner_states "
                               "WHERE mill=? ORDER BY id", (mill,)).fetchall()

    # ------------------------------------------------------------------------- runs
    def pending_run(self, mill: str) -> "PendingRun":
        """A run's dealings with the store, written at the end in one transaction (:class:`PendingRun`)."""
        return PendingRun(self, mill)

    def record_run(self, mill: str, scenario: str, kind: str, wall_s: float, liner_state_end, operating_h_end,
                   summary: dict, *, role: str = "forecast") -> int:
        """Record a run by itself (no state, no measurements): the run table only."""
        s = self.pending_run(mill)
        with s.commit(scenario, kind, wall_s, liner_state_end, operating_h_end, role) as run_id:
            s.set_summary(summary)
        return run_id

    def runs(self, mill: str | None = None):
        q = "SELECT id, mill, scenario, kind, started_utc, wall_s, liner_state_end, operating_h_end, role FROM runs"
        rows = self.db.execute(q + (" WHERE mill=?" if mill else "") + " ORDER BY id", (mill,) if mill else ()).fetchall()
        return rows


@dataclass
class _PendingState:
    liner_state: float
    operating_h: float | None
    basis: str
    history_sha256: str | None = None
    note: str = ""


@dataclass
class PendingRun:
    """What one run reads from and will write to the store; nothing is written before :meth:`commit`."""
    store: HistoryStore
    mill: str
    read_version: int | None = None            # the version the run's liner state came from
    read_state: dict | None = None
    measurements: list = field(default_factory=list)
    state: _PendingState | None = None
    _summary: dict | None = None

    @property
    def path(self):
        return self.store.path

    def latest_liner_state(self, mill: str | None = None):
        """The current state, remembered with its version: the commit requires the version unchanged."""
        db = self.store.db
        db.execute("BEGIN")                  # one read transaction: the state and its version together
        try:
            self.read_state = self.store.current_state(mill or self.mill)
            self.read_version = self.store.version(mill or self.mill)
        finally:
            db.execute("COMMIT")
        return None if self.read_state is None else self.read_state["liner_state"]

    def stage_measurements(self, quantity: str, unit: str, operating_h, values, source: str = "") -> dict:
        """Check now (conflicts refused before any work) and write at commit."""
        counts = self.store.check_measurements(self.mill, quantity, unit, operating_h, values)
        self.measurements.append((quantity, unit, [float(h) for h in operating_h], [float(v) for v in values], source))
        return counts

    def stage_state(self, liner_state: float, operating_h=None, basis: str = "stated", history_sha256=None,
                    note: str = "") -> None:
        if basis == "tracked" and history_sha256 is not None and self.read_state is not None \
                and self.read_state.get("history_sha256") == history_sha256:
            raise InputError("operating_history.csv", history_sha256[:12],
                             f"is the recorded operation that gave mill {self.mill}'s current liner state "
                             f"(run {self.read_state['run_id']}): applying it again would count it twice")
        self.state = _PendingState(float(liner_state), operating_h, basis, history_sha256, note)

    def set_summary(self, summary: dict) -> None:
        self._summary = summary

    @contextmanager
    def commit(self, scenario: str, kind: str, wall_s: float, liner_state_end, operating_h_end, role: str):
        """Open the run's one write transaction and yield the run's id; the caller writes its summary
        (:meth:`set_summary`) inside. All of it is committed when the block ends, nothing if it raises
        or the process dies."""
        st = self.store
        with st._write():
            if self.read_version is not None:
                now = st.version(self.mill)
                if now != self.read_version:
                    raise StoreChanged(
                        f"the history store {st.path} changed during this run (mill {self.mill}: version "
                        f"{self.read_version} when its liner state was read, {now} now): nothing of this run "
                        "was recorded; run it again to build on the new state")
            cur = st.db.execute("INSERT INTO runs (mill, scenario, kind, started_utc, wall_s, liner_state_end, "
                                "operating_h_end, role) VALUES (?,?,?,?,?,?,?,?)",
                                (self.mill, scenario, kind, _now(), wall_s, liner_state_end, operating_h_end, role))
            run_id = int(cur.lastrowid)
            self.counts = {}
            for quantity, unit, hours, values, source in self.measurements:
                self.counts[quantity] = st._insert_measurements(self.mill, quantity, unit, hours, values, source, run_id)
            if self.state is not None:
                s = self.state
                st._insert_state(self.mill, s.liner_state, s.operating_h, s.basis, run_id, self.read_version,
                                 s.history_sha256, s.note)
            yield run_id
            st.db.execute("UPDATE runs SET summary_json=? WHERE id=?",
                          (json.dumps(self._summary or {}, default=float), run_id))
