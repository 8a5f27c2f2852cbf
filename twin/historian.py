"""Plant data from a historian export: tags mapped to the tracker's signals, bad data found, counted and
resampled onto the tracker's interval (docs/plant_data.md).

Input: a CSV (``#`` comment lines allowed) or Parquet file with a time column and one column per tag.
The scenario's ``[historian.tags.<signal>]`` tables map each signal the tracker reads (:data:`SIGNALS`) to
a column, its unit (:data:`UNITS`) and an optional ``scale`` and ``offset``: the value in the unit is
``raw * scale + offset`` (a bearing-pressure tag becomes a mass by its scale in t per bar and its tare as
offset), then it is converted to SI. ``range = [low, high]`` is the plausible band in the tag's unit.

Timestamps are ISO 8601 with a time zone (``2027-03-01T06:00:00+02:00``, ``...Z``); one without a zone
stops the run with exit status 2 (a plant's hours must not depend on the machine's zone).

What is found, per raw sample and signal (:data:`BAD_KINDS`), and counted in ``summary.json``:

* ``bad_timestamp`` — a time that does not parse: the row is dropped;
* ``unordered_timestamp`` — a row earlier than one above it: the rows are sorted (stable);
* ``duplicate_timestamp`` — a time seen before: the first row is kept;
* ``nan`` — an empty, non-numeric or NaN value (and, live, an OPC UA value of bad quality: ``bad_quality``);
* ``out_of_range`` — outside the tag's ``range``;
* ``stuck`` — the same value repeated for at least ``stuck_after_s`` (a frozen transmitter or a historian
  that repeats its last value): flagged from then on until the value changes (the first ``stuck_after_s``
  of a run cannot be told from a steady process while they arrive, and a live tracker must decide as they
  arrive: the replay decides as the service does);
* ``spike`` — a Hampel outlier (Pearson, *Outliers in process modeling and identification*, IEEE Trans.
  Control Syst. Technol. 10, 2002): farther than ``spike_threshold_mad`` scaled median absolute
  deviations (1.4826 MAD, the normal-consistent sigma) from the centred running median of
  ``spike_window`` samples, and farther than ``spike_min_step`` (in the tag's unit) from it;
* ``gap`` — a tracker interval with no sample of the tag at all;
* ``missing_day`` — a calendar day (in the export's own zone) with samples but no usable one of the tag
  (counted when the day ends; its intervals are handled by their own reasons).

Resampling: the good samples of each tag are averaged over each interval ``(t - interval, t]`` (the
irregular samples' plain mean; an interval is labelled by its end). An interval with no good sample carries
the reason of its bad samples (the most frequent; ties to the first of nan, bad_quality, out_of_range,
stuck, spike), ``gap`` when it had none. How the tracker handles each reason (hold the last good value,
skip the update, stop) is the scenario's ``[historian.bad_data]`` (:class:`BadDataPolicy`); the tracker
applies it (:mod:`twin.tracking`).

One cleaner, :class:`StreamCleaner`, serves the replay and the live service: samples go in one at a time
(per signal, in time order) and intervals come out once every signal's samples have passed their end and
the Hampel window's later half is in (``spike_window // 2`` samples of delay). The replay pushes the
export's rows through it, so that the same data played live gives the same intervals.

A required signal with no usable interval at all stops the run: exit status 2 and one line naming the tag
and why.
"""
from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError

# signal -> required (in SI after :func:`to_si`: rad/s, W, A, kg/s, kg, m^3/s, dB); one of power / current
SIGNALS = {"speed": True, "power": False, "current": False, "feed": True, "load": False, "water": False,
           "sound": False}
# signal -> unit -> factor to SI (speed: "fraction_critical" is multiplied by the mill's critical speed)
UNITS = {
    "speed": {"rad_s": 1.0, "rpm": 2.0 * np.pi / 60.0, "fraction_critical": None, "percent_critical": None},
    "power": {"W": 1.0, "kW": 1e3, "MW": 1e6},
    "current": {"A": 1.0, "kA": 1e3},
    "feed": {"kg_s": 1.0, "t_h": 1.0 / 3.6, "kg_h": 1.0 / 3600.0},
    "load": {"kg": 1.0, "t": 1e3},
    "water": {"m3_s": 1.0, "m3_h": 1.0 / 3600.0, "L_s": 1e-3},
    "sound": {"dB": 1.0},
}
BAD_KINDS = ("bad_timestamp", "unordered_timestamp", "duplicate_timestamp", "nan", "bad_quality", "out_of_range",
             "stuck", "spike", "gap", "missing_day")
ACTIONS = ("hold", "skip", "stop")
# reasons an interval's value is missing, and the policy key that handles each
HANDLED = {"nan": "on_nan", "bad_quality": "on_bad_quality", "out_of_range": "on_out_of_range", "stuck": "on_stuck",
           "spike": "on_spike", "gap": "on_gap"}
_SAMPLE_KINDS = ("nan", "bad_quality", "out_of_range", "stuck", "spike")
_ZONE = re.compile(r"(?:Z|[+-]\d{2}(?::?\d{2})?)$")


@dataclass(frozen=True)
class TagSpec:
    """One historian column read as one of the tracker's signals."""
    signal: str
    column: str
    unit: str
    scale: float = 1.0
    offset: float = 0.0
    range: tuple | None = None          # plausible [low, high] in the tag's unit (after scale and offset)
    stuck_after_s: float | None = None  # None: the policy's
    spike: bool = True                  # whether the Hampel test runs on this tag


@dataclass(frozen=True)
class BadDataPolicy:
    """What the tracker does with an interval whose value is missing, by reason (see the module docstring).

    ``hold``: the last good value, for at most ``hold_max_s`` (then as ``skip``); ``skip``: the measurement
    is left out of the update (an input, speed or feed, left out skips the correction: the filter predicts
    with the last value); ``stop``: the tracking ends at that interval, the results so far are written.
    """
    on_nan: str = "skip"
    on_bad_quality: str = "skip"
    on_out_of_range: str = "skip"
    on_stuck: str = "skip"
    on_spike: str = "skip"
    on_gap: str = "hold"
    hold_max_s: float = 600.0
    stuck_after_s: float = 1800.0
    spike_window: int = 31
    spike_threshold_mad: float = 6.0
    spike_min_step: dict = field(default_factory=dict)     # signal -> smallest spike [tag unit]; default 0

    def action(self, reason: str) -> str:
        return getattr(self, HANDLED[reason])


@dataclass(frozen=True)
class HistorianSpec:
    path: Path
    time_column: str
    tags: dict                            # signal -> TagSpec
    policy: BadDataPolicy = field(default_factory=BadDataPolicy)


def parse_historian(t, resolve, field_name: str = "historian") -> HistorianSpec:
    """``[historian]`` of a scenario (a :class:`millbase.toml_reader.TomlTable`), checked."""
    path = resolve(t.get("file", "str", allowed="path of a historian export (.csv or .parquet)"))
    if not path.is_file():
        raise InputError(f"{field_name}.file", str(path), "file not found")
    if path.suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise InputError(f"{field_name}.file", str(path), "must be a .csv or .parquet file")
    tc = t.get("time_column", "str", "timestamp")
    tags_t = t.sub("tags")
    tags = {}
    for sig in tags_t.data:
        if sig not in SIGNALS:
            raise InputError(tags_t.name(sig), "(table)", f"unknown signal; allowed: {list(SIGNALS)}")
        g = tags_t.sub(sig)
        col = g.get("column", "str", allowed="the column's name in the export")
        units = UNITS[sig]
        unit = g.get("unit", "str", check=lambda u: u in units, allowed=f"must be one of {list(units)}")
        scale = g.get("scale", "float", 1.0, check=lambda v: v != 0, allowed="must be non-zero")
        offset = g.get("offset", "float", 0.0)
        rng = g.get("range", "list", None)
        if rng is not None:
            ok = len(rng) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rng)
            if not ok or not rng[0] < rng[1]:
                raise InputError(g.name("range"), rng, "must be [low, high] with low < high, in the tag's unit")
            rng = (float(rng[0]), float(rng[1]))
        stuck = g.get("stuck_after_s", "float", None, check=lambda v: v > 0, allowed="must be > 0 s")
        spike = g.get("spike_test", "bool", True)
        g.finish()
        tags[sig] = TagSpec(sig, col, unit, scale, offset, rng, stuck, spike)
    tags_t.used.update(tags_t.data)
    for sig, required in SIGNALS.items():
        if required and sig not in tags:
            raise InputError(f"{field_name}.tags.{sig}", None, "is required (a column, its unit)")
    if ("power" in tags) == ("current" in tags):
        raise InputError(f"{field_name}.tags", sorted(tags), "give exactly one of power (motor power) / current "
                                                             "(stator current)")
    b = t.sub("bad_data", {})
    kw = {}
    for key in HANDLED.values():
        if b.has(key):
            kw[key] = b.get(key, "str", check=lambda v: v in ACTIONS, allowed=f"must be one of {list(ACTIONS)}")
    kw["hold_max_s"] = b.get("hold_max_s", "float", 600.0, check=lambda v: v >= 0, allowed="must be >= 0 s")
    kw["stuck_after_s"] = b.get("stuck_after_s", "float", 1800.0, check=lambda v: v > 0, allowed="must be > 0 s")
    kw["spike_window"] = b.get("spike_window", "int", 31, check=lambda v: 5 <= v <= 1001 and v % 2 == 1,
                               allowed="an odd number of samples in [5, 1001]")
    kw["spike_threshold_mad"] = b.get("spike_threshold_mad", "float", 6.0, check=lambda v: v >= 2,
                                      allowed="must be >= 2 scaled MADs")
    ms = b.get("spike_min_step", "table", {})
    for sig, v in ms.items():
        if sig not in tags or not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0:
            raise InputError(b.name(f"spike_min_step.{sig}"), v, f"must be >= 0 (tag unit), for a tag of {sorted(tags)}")
    kw["spike_min_step"] = {k: float(v) for k, v in ms.items()}
    b.finish()
    t.finish()
    return HistorianSpec(path, tc, tags, BadDataPolicy(**kw))


@dataclass
class CleanData:
    """The export on the tracker's intervals.

    ``time`` (pandas DatetimeIndex, UTC, each interval's end), ``values[signal]`` (SI, NaN where no good
    sample), ``reasons[signal]`` (object array: "" good, else a reason of :data:`BAD_KINDS`),
    ``counts[signal][kind]`` raw samples flagged (intervals for ``gap``, days for ``missing_day``),
    ``rows`` (read, kept), ``zone`` (the export's UTC offset, for display), ``interval_s``."""
    time: object
    values: dict
    reasons: dict
    counts: dict
    rows: dict
    zone: object
    interval_s: float

    def summary(self) -> dict:
        tot = {k: 0 for k in BAD_KINDS}
        for c in self.counts.values():
            for k, v in c.items():
                tot[k] = tot.get(k, 0) + int(v)
        return {"rows": self.rows, "intervals": int(len(self.time)), "interval_s": self.interval_s,
                "by_tag": self.counts, "total": tot}


def read_export(spec: HistorianSpec):
    """The raw export as a DataFrame of strings/numbers (nothing checked but the columns)."""
    import pandas as pd

    p = spec.path
    if p.suffix.lower() == ".csv":
        from milltwin.millbase.inputs import read_csv

        df = read_csv(p, "historian.file", comment="#")
    else:
        try:
            df = pd.read_parquet(p)
        except Exception as exc:   # noqa: BLE001 - any reader failure is the file's
            raise InputError("historian.file", str(p), f"cannot be read as Parquet ({str(exc).splitlines()[0]})") from None
    if spec.time_column not in df.columns:
        raise InputError("historian.time_column", spec.time_column, f"is not a column of the export ({list(df.columns)[:8]})")
    for sig, tag in spec.tags.items():
        if tag.column not in df.columns:
            raise InputError(f"historian.tags.{sig}.column", tag.column, f"is not a column of the export "
                                                                         f"({list(df.columns)[:8]})")
    return df


def parse_times(col, field_name: str = "historian.time_column"):
    """(UTC DatetimeIndex with NaT where a time does not parse, the first zone seen). A parsed time without a
    zone is an error (see the module docstring)."""
    import pandas as pd

    if pd.api.types.is_datetime64_any_dtype(col):
        if getattr(col.dt, "tz", None) is None:
            raise InputError(field_name, str(col.iloc[0]), "needs a time zone (the export's times have none)")
        zone = col.dt.tz
        return pd.DatetimeIndex(col.dt.tz_convert("UTC")), zone
    s = col.astype(str).str.strip()
    t = pd.to_datetime(s, utc=True, errors="coerce", format="ISO8601")
    ok = ~t.isna().to_numpy()
    if not ok.any():
        raise InputError(field_name, s.iloc[0] if len(s) else None, "no row has an ISO 8601 time (e.g. 2027-03-01T06:00Z)")
    has_zone = s.str.contains(_ZONE).to_numpy()
    bad = ok & ~has_zone
    if bad.any():
        raise InputError(field_name, s[bad].iloc[0], "needs a time zone (e.g. +02:00 or Z): a plant's hours must not "
                                                     "depend on the machine's zone")
    first = s[ok].iloc[0]
    zone = pd.Timestamp(first).tzinfo
    return pd.DatetimeIndex(t), zone


def to_si(tag: TagSpec, v, critical_speed_rad_s: float | None):
    """Tag-unit values to SI (speed: rad/s)."""
    f = UNITS[tag.signal][tag.unit]
    if f is None:
        if critical_speed_rad_s is None:
            raise InputError(f"historian.tags.{tag.signal}.unit", tag.unit, "needs the mill's critical speed")
        f = critical_speed_rad_s * (0.01 if tag.unit == "percent_critical" else 1.0)
    return v * f


def _median(v):
    n = len(v)
    v = sorted(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


class _Signal:
    """One signal's state in :class:`StreamCleaner` (plain data: saved and restored by the service)."""

    def __init__(self, h):
        # the Hampel window (t_ns, x, pre-reason, x for Hampel), its first half padded: the centre is decided
        # when the window is full
        self.window = deque([(None, float("nan"), "pad", float("nan"))] * h, maxlen=2 * h + 1)
        self.run_value = None
        self.run_start = None
        self.last_t = None
        self.decided_k = -1                   # highest interval index a decided sample of this signal fell in
        self.acc = {}                         # interval index -> [sum, n_good, {kind: n}, n]
        self.day = None                       # (local day, any sample, any good sample)


class StreamCleaner:
    """Bad-data flags and interval means, one sample at a time (see the module docstring).

    ``push(signal, t_ns, raw, good_quality=True)`` a raw sample (tag value before scale and offset);
    ``intervals()`` yields the finished intervals as ``(end, {signal: SI value or NaN}, {signal: reason})``;
    ``finish()`` decides the last samples (end of an export). ``counts`` as :class:`CleanData`'s.
    """

    def __init__(self, spec: HistorianSpec, interval_s: float, critical_speed_rad_s: float | None = None,
                 zone=None):
        self.spec = spec
        self.pol = spec.policy
        self.dt_ns = int(round(interval_s * 1e9))
        self.interval_s = float(interval_s)
        self.wc = critical_speed_rad_s
        self.zone = zone
        self.h = self.pol.spike_window // 2
        self.t0 = None                        # the first interval's end [ns]
        self.next_k = 0                       # the next interval to emit
        self.sig = {s: _Signal(self.h) for s in spec.tags}
        self.counts = {s: {k: 0 for k in BAD_KINDS if k not in ("bad_timestamp", "unordered_timestamp",
                                                                 "duplicate_timestamp")} for s in spec.tags}
        self.rows = {"unordered_timestamp": 0, "duplicate_timestamp": 0}
        self.stale = set()                    # signals left out of the readiness check (a tag that disappeared)
        self.offset_ns = None
        self.finished = False                 # finish() called: every interval may go out

    # --------------------------------------------------------------------------- samples in
    def push(self, signal: str, t_ns: int, raw, good_quality: bool = True) -> None:
        tag = self.spec.tags[signal]
        st = self.sig[signal]
        t_ns = int(t_ns)
        if st.last_t is not None and t_ns <= st.last_t:
            self.rows["duplicate_timestamp" if t_ns == st.last_t else "unordered_timestamp"] += 1
            return
        st.last_t = t_ns
        self.stale.discard(signal)
        if self.t0 is None:
            self.t0 = -(-t_ns // self.dt_ns) * self.dt_ns
        try:
            x = float(raw) * tag.scale + tag.offset
        except (TypeError, ValueError):
            x = float("nan")
        if not good_quality:
            reason = "bad_quality"
        elif not math.isfinite(x):
            reason = "nan"
        elif tag.range is not None and not (tag.range[0] <= x <= tag.range[1]):
            reason = "out_of_range"
        else:
            reason = ""
        if reason:                                        # a bad sample breaks a run of repeated values
            st.run_value = st.run_start = None
        else:
            if st.run_value is not None and x == st.run_value:
                if (t_ns - st.run_start) / 1e9 >= (tag.stuck_after_s or self.pol.stuck_after_s):
                    reason = "stuck"
            else:
                st.run_value, st.run_start = x, t_ns
        self._slide(signal, st, (t_ns, x, reason, x if reason == "" else float("nan")))

    def _slide(self, signal, st, entry):
        st.window.append(entry)                          # the deque drops its oldest once full
        if len(st.window) == st.window.maxlen:
            self._decide(signal, st)

    def _decide(self, signal, st):
        """Decide the window's centre sample (its spike test) and file it under its interval."""
        t_ns, x, reason, _ = st.window[self.h]
        if reason == "pad":
            return
        tag = self.spec.tags[signal]
        if reason == "" and tag.spike:
            vals = [w[3] for w in st.window if w[3] == w[3]]
            if len(vals) >= 3:
                med = _median(vals)
                mad = _median([abs(v - med) for v in vals])
                thr = max(self.pol.spike_threshold_mad * 1.4826 * mad, self.pol.spike_min_step.get(signal, 0.0))
                if thr > 0 and abs(x - med) > thr:
                    reason = "spike"
        k = max(0, -(-(t_ns - self.t0) // self.dt_ns))
        a = st.acc.setdefault(k, [0.0, 0, {}, 0])
        a[3] += 1
        if reason == "":
            a[0] += x
            a[1] += 1
        else:
            a[2][reason] = a[2].get(reason, 0) + 1
            self.counts[signal][reason] += 1
        st.decided_k = max(st.decided_k, k)
        self._day(signal, st, t_ns, reason == "")

    def _day(self, signal, st, t_ns, good):
        if self.offset_ns is None:            # the zone's UTC offset at the first sample
            import pandas as pd

            off = pd.Timestamp(t_ns, unit="ns", tz="UTC").tz_convert(self.zone).utcoffset() if self.zone else None
            self.offset_ns = int(off.total_seconds() * 1e9) if off is not None else 0
        d = (t_ns + self.offset_ns) // 86_400_000_000_000
        if st.day is None or st.day[0] != d:
            if st.day is not None and st.day[1] and not st.day[2]:
                self.counts[signal]["missing_day"] += 1
            st.day = (d, True, good)
        else:
            st.day = (d, True, st.day[2] or good)

    def finish(self) -> None:
        """End of the data: the last samples are decided (the window's later half padded)."""
        for signal, st in self.sig.items():
            for _ in range(self.h):
                self._slide(signal, st, (None, float("nan"), "pad", float("nan")))
            if st.day is not None and st.day[1] and not st.day[2]:
                self.counts[signal]["missing_day"] += 1
                st.day = (st.day[0], True, True)
        self.finished = True

    # --------------------------------------------------------------------------- intervals out
    def intervals(self):
        """The finished intervals: those below every (not stale) signal's last decided interval, or all after
        :meth:`finish`."""
        import pandas as pd

        if self.t0 is None:
            return
        if self.finished:
            last = max(st.decided_k for st in self.sig.values())
        else:
            active = [st for s, st in self.sig.items() if s not in self.stale]
            last = (min(st.decided_k for st in active) - 1) if active else -1
        while self.next_k <= last:
            k = self.next_k
            values, reasons = {}, {}
            for s, st in self.sig.items():
                a = st.acc.pop(k, None)
                tag = self.spec.tags[s]
                if a is None or a[3] == 0:
                    values[s], reasons[s] = float("nan"), "gap"
                    self.counts[s]["gap"] += 1
                elif a[1] > 0:
                    values[s], reasons[s] = float(to_si(tag, a[0] / a[1], self.wc)), ""
                else:
                    best = max(_SAMPLE_KINDS, key=lambda kd: (a[2].get(kd, 0), -_SAMPLE_KINDS.index(kd)))
                    values[s], reasons[s] = float("nan"), best
            self.next_k += 1
            yield pd.Timestamp(self.t0 + k * self.dt_ns, unit="ns", tz="UTC"), values, reasons


def clean(spec: HistorianSpec, df, interval_s: float, critical_speed_rad_s: float | None = None) -> CleanData:
    """Flag, count and resample the export (see the module docstring): the rows are repaired (unreadable
    times dropped, sorted, duplicates dropped) and pushed through :class:`StreamCleaner`."""
    import pandas as pd

    times, zone = parse_times(df[spec.time_column])
    n_read = len(df)
    ok = ~times.isna()
    row_counts = {"read": n_read, "bad_timestamp": int(np.sum(~ok))}
    df = df.loc[ok].reset_index(drop=True)
    ns = times[ok].as_unit("ns").asi8
    run_max = np.maximum.accumulate(ns)
    row_counts["unordered_timestamp"] = int(np.sum(ns[1:] < run_max[:-1])) if len(ns) > 1 else 0
    order = np.argsort(ns, kind="stable")
    df = df.iloc[order].reset_index(drop=True)
    ns = ns[order]
    dup = np.zeros(len(ns), bool)
    dup[1:] = ns[1:] == ns[:-1]
    row_counts["duplicate_timestamp"] = int(dup.sum())
    df = df.loc[~dup].reset_index(drop=True)
    ns = ns[~dup]
    row_counts["kept"] = int(len(ns))
    if len(ns) < 2:
        raise InputError("historian.file", str(spec.path), f"needs at least 2 rows with distinct times ({len(ns)} usable)")
    sc = StreamCleaner(spec, interval_s, critical_speed_rad_s, zone)
    cols = {s: pd.to_numeric(df[tag.column], errors="coerce").to_numpy(float) for s, tag in spec.tags.items()}
    ends, values, reasons = [], {s: [] for s in spec.tags}, {s: [] for s in spec.tags}

    def drain():
        for end, v, r in sc.intervals():
            ends.append(end)
            for s in spec.tags:
                values[s].append(v[s])
                reasons[s].append(r[s])

    for i, t in enumerate(ns.tolist()):
        for s in spec.tags:
            sc.push(s, t, cols[s][i])
        if i % 256 == 0:
            drain()
    sc.finish()
    drain()
    end = pd.DatetimeIndex(ends)
    values = {s: np.asarray(v, float) for s, v in values.items()}
    ireasons = {s: np.asarray(r, dtype=object) for s, r in reasons.items()}
    counts = sc.counts
    for sig, required in SIGNALS.items():
        if sig in spec.tags and (required or sig in ("power", "current")) and not np.isfinite(values[sig]).any():
            c = counts[sig]
            why = ", ".join(f"{v} {k}" for k, v in c.items() if v) or "no samples"
            raise InputError(f"historian.tags.{sig}", spec.tags[sig].column,
                             f"no usable rows: {row_counts['kept']} samples, {why}")
    return CleanData(end, values, ireasons, counts, row_counts, zone, float(interval_s))
