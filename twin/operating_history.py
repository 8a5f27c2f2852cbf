"""Operating history: mill speed, filling and availability against calendar time, for liner life.

Three sources (scenario ``[operating_history] source``):

* ``schedule`` — segments of given length, each at constant speed, filling and availability
  (piecewise constant; its breakpoints are step boundaries of the liner integration, so a step never
  straddles a jump and the integrator keeps its order);
* ``csv`` — measured plant data: ``timestamp`` (ISO 8601 with a time zone; the series is read on its own
  timestamps) or ``time_h`` (or ``operating_h``), ``speed_fraction_critical`` (or
  ``speed_rpm``), ``filling_fraction``, optional ``availability``; linear between rows;
* ``controller`` — the time series a closed-loop run wrote (``timeseries.csv``: ``time_s``,
  ``speed_fraction_critical``, ``charge_filling``), i.e. the speed the controller chose; linear.

With ``repeat = true`` the history is repeated to cover the horizon (a typical week or campaign stands
for the months ahead); otherwise the horizon must not exceed it.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError


@dataclass(frozen=True)
class OperatingHistory:
    """Piecewise description of operation over calendar time [s].

    times_s : (n,) increasing knots [s] starting at 0; the last is the history's length.
    speed_fraction_critical, filling_fraction, availability : (n,) values at the knots [-].
    piecewise_constant : True: value of knot i holds on [t_i, t_{i+1}); False: linear between knots.
    repeat : repeat the history beyond its length.
    """
    times_s: np.ndarray
    speed_fraction_critical: np.ndarray
    filling_fraction: np.ndarray
    availability: np.ndarray
    piecewise_constant: bool
    repeat: bool
    source: str = ""

    @property
    def length_s(self) -> float:
        return float(self.times_s[-1])

    def _local(self, t_s):
        t = np.asarray(t_s, float)
        if self.repeat and self.length_s > 0:
            t = np.mod(t, self.length_s)
            # the end of a period belongs to the next period's start, except exactly at 0
        return t

    def at(self, t_s):
        """(speed fraction, filling, availability) at calendar time(s) ``t_s`` [s]."""
        t = self._local(t_s)
        if self.piecewise_constant:
            i = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, len(self.times_s) - 2)
            return self.speed_fraction_critical[i], self.filling_fraction[i], self.availability[i]
        return (np.interp(t, self.times_s, self.speed_fraction_critical),
                np.interp(t, self.times_s, self.filling_fraction),
                np.interp(t, self.times_s, self.availability))

    def breakpoints(self, t_end_s: float) -> np.ndarray:
        """Times in (0, t_end) where a piecewise-constant history jumps [s] (empty when linear)."""
        if not self.piecewise_constant:
            return np.empty(0)
        inner = self.times_s[1:-1] if len(self.times_s) > 2 else np.empty(0)
        L = self.length_s
        periods = int(math.ceil(t_end_s / L)) if self.repeat else 1
        pts = [p * L + inner for p in range(periods)] + [np.arange(1, periods + 1) * L]
        b = np.unique(np.concatenate(pts))
        return b[(b > 0) & (b < t_end_s)]

    def check_covers(self, t_end_s: float, field: str = "horizon.duration_h"):
        if not self.repeat and t_end_s > self.length_s * (1 + 1e-9):
            raise InputError(field, t_end_s / 3600.0,
                             f"exceeds the operating history ({self.length_s / 3600.0:g} h); shorten it or set repeat = true")

    def check_within(self, band_speed, band_filling, field="operating_history"):
        """The table's axes: every speed and filling of the history must lie inside them."""
        for name, v, (lo, hi) in (("speed_fraction_critical", self.speed_fraction_critical, band_speed),
                                  ("filling_fraction", self.filling_fraction, band_filling)):
            bad = (v < lo - 1e-12) | (v > hi + 1e-12)
            if np.any(bad):
                raise InputError(f"{field}.{name}", float(v[bad][0]),
                                 f"lies outside the surrogate table's axis [{lo:g}, {hi:g}]")


def from_schedule(segments, repeat: bool = True) -> OperatingHistory:
    """Piecewise-constant history from ``HistorySegment``s (hours, speed, filling, availability)."""
    hours = np.array([s.hours for s in segments], float)
    t = np.concatenate([[0.0], np.cumsum(hours) * 3600.0])
    last = segments[-1]
    sp = np.array([s.speed_fraction_critical for s in segments] + [last.speed_fraction_critical])
    J = np.array([s.filling_fraction for s in segments] + [last.filling_fraction])
    a = np.array([s.availability for s in segments] + [last.availability])
    return OperatingHistory(t, sp, J, a, True, repeat, "schedule")


_ZONE = re.compile(r"(?:Z|[+-]\d\d(?::?\d\d)?)$")


def _seconds_from_timestamps(col, field: str) -> np.ndarray:
    """Seconds since the first row of ISO 8601 date-times that each carry a time zone (offsets may differ:
    a historian export across a daylight-saving change)."""
    import pandas as pd

    txt = col.astype(str).str.strip()
    bad = ~txt.str.contains(_ZONE)
    if bad.any():
        raise InputError(field, str(txt[bad].iloc[0]), "must be ISO 8601 date-times with a time zone "
                                                        "(e.g. 2027-01-01T06:00+03:00)")
    try:
        ts = pd.to_datetime(txt, utc=True, format="ISO8601")
    except (ValueError, TypeError) as e:
        raise InputError(field, str(txt.iloc[0]), f"is not an ISO 8601 date-time ({e})") from None
    return (ts - ts.iloc[0]).dt.total_seconds().to_numpy(float)


def from_csv(path, critical_speed_rad_s: float, repeat: bool = True, field: str = "operating_history.csv",
             source: str = "csv") -> OperatingHistory:
    """Linear history from a plant CSV or a closed-loop run's time series (see the module docstring)."""
    from milltwin.millbase.inputs import read_csv

    df = read_csv(path, field, numeric=("time_h", "operating_h", "time_s", "speed_fraction_critical", "speed_rpm",
                                        "mill_speed_rad_s", "filling_fraction", "charge_filling", "availability"))
    if "timestamp" in df:
        t = _seconds_from_timestamps(df["timestamp"], f"{field}.timestamp")
    elif "time_h" in df:
        t = df["time_h"].to_numpy(float) * 3600.0
    elif "operating_h" in df:
        t = df["operating_h"].to_numpy(float) * 3600.0
    elif "time_s" in df:
        t = df["time_s"].to_numpy(float)
    else:
        raise InputError(field, list(df.columns), "needs a time column: timestamp, time_h, operating_h or time_s")
    if "speed_fraction_critical" in df:
        s = df["speed_fraction_critical"].to_numpy(float)
    elif "speed_rpm" in df:
        s = df["speed_rpm"].to_numpy(float) * 2 * math.pi / 60 / critical_speed_rad_s
    elif "mill_speed_rad_s" in df:
        s = df["mill_speed_rad_s"].to_numpy(float) / critical_speed_rad_s
    else:
        raise InputError(field, list(df.columns), "needs speed_fraction_critical, speed_rpm or mill_speed_rad_s")
    if "filling_fraction" in df:
        J = df["filling_fraction"].to_numpy(float)
    elif "charge_filling" in df:          # a closed-loop run's time series: the table's filling at each sample
        J = df["charge_filling"].to_numpy(float)
    else:
        raise InputError(field, list(df.columns), "needs a filling_fraction column")
    a = df["availability"].to_numpy(float) if "availability" in df else np.ones_like(t)
    if len(t) < 2:
        raise InputError(field, len(t), "needs at least two rows")
    for name, v in (("time", t), ("speed", s), ("filling_fraction", J), ("availability", a)):
        if not np.all(np.isfinite(v)):
            raise InputError(field, name, "has empty or non-numeric entries")
    t = t - t[0]
    if np.any(np.diff(t) <= 0):
        raise InputError(field, "time", "must be strictly increasing")
    if t[-1] > 2e5 * 3600.0:
        raise InputError(field, f"{t[-1] / 3600.0:g} h", "must span at most 200000 h")
    if np.any((a < 0) | (a > 1)):
        raise InputError(f"{field}.availability", float(a[(a < 0) | (a > 1)][0]), "must be in [0, 1]")
    return OperatingHistory(t, s, J, a, False, repeat, source)
