"""Operator advisory: the recommended mill speed now, for the current filling, liner state and ore hardness.

Steady-state optimiser over the speed band (fractions of the mill's reference speed: critical for a
tumbling mill, the rated agitator speed for a vertical stirred mill): every candidate speed is
evaluated on the surrogates (:func:`twin.tables.operating_point`: net power, useful grinding power,
wear rate, throughput by the specific-energy method, cost per tonne of energy plus liner), candidates
drawing more than the power limit are infeasible, and the best feasible candidate (lowest cost per
tonne, or highest throughput) is refined by bounded scalar minimisation (Brent, scipy
``minimize_scalar``) between its neighbours. The reason is one sentence naming what decided it.

Uncertainty: the cost per tonne of every candidate carries a 1-sigma error propagated from the table's own
standard errors of net power, grinding power and wear rate at that point (the DEM's block statistics,
``SurrogateTable.error``) and the wear scale factor's relative error (calibration), to first order: with
``cost = (E + L)`` (energy and liner cost per tonne), ``d cost = L dW/W + E dP/P - cost dPg/Pg``; when the
net power grinds (Pg = P) its two terms cancel to ``-L dP/P``. Candidates whose cost differs from the best by
less than two standard errors of the difference cannot be told apart (the table's errors only: the scale
factor's moves every candidate together); the advice names that band.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

from .tables import check_speed_band, grinding_output, operating_point


@dataclass
class Advice:
    speed_fraction: float       # of the reference speed (``speed_axis``)
    speed_rpm: float
    point: dict                 # operating_point at the recommended speed (scalars)
    candidates: "object"        # pandas DataFrame, one row per candidate speed (speed under ``speed_axis``)
    reason: str
    binding: str                # "optimum" | "power_limit" | "band_low" | "band_high"
    objective: str
    speed_axis: str = schema.SPEED

    @property
    def speed_fraction_critical(self) -> float:
        """The recommended speed as a fraction of critical (a tumbling mill's table only)."""
        if self.speed_axis != schema.SPEED:
            raise AttributeError(f"a {self.speed_axis} advice has no fraction of critical speed")
        return self.speed_fraction


def _scalar(d):
    return {k: float(np.asarray(v).ravel()[0]) for k, v in d.items()}


def advise(t, facts, econ, *, filling_fraction: float, liner_state: float, band, objective: str = "min_cost_per_tonne",
           max_power_W: float | None = None, candidates: int = 9, wear_scale_factor: float = 1.0,
           hardness_factor: float | None = None, currency: str = "USD",
           wear_scale_factor_rel_sd: float = 0.0, charge_factor: float = 1.0, power_bias_W: float = 0.0,
           holdup_kg: float | None = None, min_throughput_t_h: float | None = None,
           on_infeasible: str = "raise") -> Advice:
    """Recommended speed and the candidate table (see the module docstring).

    ``min_throughput_t_h``: the advice must grind at least this (a tracked plant's feed): slower speeds are
    infeasible; when no speed under the power limit grinds it, the advice is the most throughput the limit
    allows (binding "feed"). ``on_infeasible``: with no speed under the power limit, "raise" (an input
    error: a scenario's limit the mill cannot meet) or "lowest_power" (a tracker's advice must not stop:
    the speed drawing least, binding "power_limit_exceeded")."""
    import pandas as pd
    from scipy.optimize import minimize_scalar

    lo, hi = check_speed_band(t, band)
    for name, v in (("operation.filling_fraction", filling_fraction), ("liner.state", liner_state)):
        axis = t.axes["filling_fraction" if "filling" in name else "liner_state"]
        if not axis[0] - 1e-12 <= v <= axis[-1] + 1e-12:
            raise InputError(name, v, f"must lie within the table's axis [{axis[0]:g}, {axis[-1]:g}]")
    s = np.linspace(lo, hi, candidates)
    kw = dict(wear_scale_factor=wear_scale_factor, hardness_factor=hardness_factor, charge_factor=charge_factor,
              power_bias_W=power_bias_W, holdup_kg=holdup_kg)
    pts = operating_point(t, facts, econ, s, filling_fraction, liner_state, **kw)
    power_ok = np.ones(s.shape, bool) if max_power_W is None else pts["net_power_W"] <= max_power_W
    forced = None
    if not power_ok.any():
        if on_infeasible == "raise":
            raise InputError("operation.max_power_W", max_power_W,
                             f"no speed in the band draws less (lowest {pts['net_power_W'].min():.4g} W at "
                             f"{s[np.argmin(pts['net_power_W'])]:.3f} of {facts.speed_reference})")
        forced = "power_limit_exceeded"
    feed_ok = (np.ones(s.shape, bool) if min_throughput_t_h is None
               else pts["throughput_t_h"] >= float(min_throughput_t_h))
    feasible = power_ok & feed_ok
    if forced is None and not feasible.any():
        forced = "feed"                    # under the power limit, nothing grinds the feed: the most it can

    def score(x):
        p = operating_point(t, facts, econ, x, filling_fraction, liner_state, **kw)
        if forced == "power_limit_exceeded":
            return float(p["net_power_W"])
        val = -float(p["throughput_t_h"]) if (objective != "min_cost_per_tonne" or forced == "feed") \
            else float(p["cost_per_t"])
        if max_power_W is not None and float(p["net_power_W"]) > max_power_W:
            val += 1e6 * (float(p["net_power_W"]) / max_power_W - 1.0) + 1e3
        if forced is None and min_throughput_t_h is not None and float(p["throughput_t_h"]) < min_throughput_t_h:
            val += 1e6 * (1.0 - float(p["throughput_t_h"]) / max(min_throughput_t_h, 1e-12)) + 1e3
        return val

    if forced == "power_limit_exceeded":
        obj = pts["net_power_W"].astype(float)
    elif forced == "feed":
        obj = np.where(power_ok, -pts["throughput_t_h"], np.inf)
    else:
        obj = pts["cost_per_t"] if objective == "min_cost_per_tonne" else -pts["throughput_t_h"]
        obj = np.where(feasible, obj, np.inf)
    i = int(np.argmin(obj))
    a, b = s[max(i - 1, 0)], s[min(i + 1, len(s) - 1)]
    best = s[i]
    if b > a:
        r = minimize_scalar(score, bounds=(a, b), method="bounded", options={"xatol": 1e-5 * (hi - lo)})
        if r.success and score(r.x) <= score(best):
            best = float(r.x)
    p = _scalar(operating_point(t, facts, econ, best, filling_fraction, liner_state, **kw))
    p["cost_per_t_se"] = float(_cost_se(t, econ, best, filling_fraction, liner_state, p, wear_scale_factor_rel_sd))
    rpm = float(facts.rpm(best))
    ax_name = schema.speed_axis(t.axes)
    # what decided it
    tol = 1e-3 * (hi - lo)
    power_bound = max_power_W is not None and p["net_power_W"] >= 0.995 * max_power_W
    feed_bound = min_throughput_t_h is not None and p["throughput_t_h"] <= 1.005 * min_throughput_t_h
    if forced is not None:
        binding = forced
    elif power_bound:
        binding = "power_limit"
    elif feed_bound:
        binding = "feed"
    elif best <= lo + tol:
        binding = "band_low"
    elif best >= hi - tol:
        binding = "band_high"
    else:
        binding = "optimum"
    rows = pd.DataFrame({
        ax_name: s, "speed_rpm": facts.rpm(s),
        "net_power_W": pts["net_power_W"], "useful_power_W": pts["useful_power_W"],
        "grinding_power_W": pts["grinding_power_W"], "wear_volume_rate_m3_s": pts["wear_volume_rate_m3_s"],
        "liner_state_rate_per_h": pts["liner_state_rate_1_s"] * 3600.0, "throughput_t_h": pts["throughput_t_h"],
        "energy_cost_per_t": np.where(pts["throughput_kg_s"] > 0, pts["energy_cost_rate_per_s"] / (pts["throughput_kg_s"] / 1000), np.inf),
        "liner_cost_per_t": np.where(pts["throughput_kg_s"] > 0, pts["liner_cost_rate_per_s"] / (pts["throughput_kg_s"] / 1000), np.inf),
        "cost_per_t": pts["cost_per_t"],
        "cost_per_t_se": _cost_se(t, econ, s, filling_fraction, liner_state, pts, wear_scale_factor_rel_sd),
        "feasible": feasible})
    # candidates against the best: only the table's errors, which differ from point to point (the wear scale
    # factor's error moves every candidate's liner cost together and cannot reorder them)
    se_t = _cost_se(t, econ, s, filling_fraction, liner_state, pts, 0.0)
    se_b = float(_cost_se(t, econ, best, filling_fraction, liner_state, p, 0.0))
    d = rows["cost_per_t"] - p["cost_per_t"]
    same = rows["feasible"] & (np.abs(d) <= 2.0 * np.hypot(se_t, se_b))
    rows["indistinguishable_from_best"] = same
    reason = _reason(binding, objective, best, p, rows, max_power_W, currency, min_throughput_t_h, ax_name)
    if objective == "min_cost_per_tonne" and np.isfinite(p["cost_per_t"]):
        reason += f" Cost per tonne {p['cost_per_t']:.3g} ± {p['cost_per_t_se']:.2g} {currency}/t (1 sigma, table and calibration)"
        band_s = rows.loc[same, ax_name]
        if len(band_s) >= 2:
            reason += (f"; candidates from {100 * band_s.min():.0f} to {100 * band_s.max():.0f} % of "
                       f"{schema.SPEED_REFERENCE[ax_name][1]} cannot be "
                       "told apart from it within two standard errors.")
        else:
            reason += "; no other candidate is within two standard errors of it."
    return Advice(float(best), rpm, p, rows, reason, binding, objective, ax_name)


def _cost_se(t, econ, s, J, w, pts, wear_rel_sd=0.0):
    """1-sigma error of the cost per tonne at speeds ``s`` (see the module docstring)."""
    from milltwin.millbase import table_schema as schema

    s = np.asarray(s, float)

    def rel(name):
        """The table's relative 1-sigma error of ``name`` at the candidates (0 where it states none)."""
        if name not in t.outputs or name not in t.errors:
            return np.zeros_like(s)
        e = np.asarray(t.error(name, s, J, w, extrapolation="clamp"), float)
        v = np.abs(np.asarray(t.evaluate(name, s, J, w, extrapolation="clamp"), float))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(v > 0, e / v, 0.0)

    m = np.asarray(pts["throughput_kg_s"], float)
    with np.errstate(divide="ignore", invalid="ignore"):
        E = np.where(m > 0, np.asarray(pts["energy_cost_rate_per_s"], float) / (m / 1000.0), np.inf)
        L = np.where(m > 0, np.asarray(pts["liner_cost_rate_per_s"], float) / (m / 1000.0), np.inf)
    rP = rel(schema.NET_POWER)
    rW = np.hypot(rel(schema.WEAR_RATE), wear_rel_sd)
    if grinding_output(t, econ) == schema.NET_POWER:
        se = np.hypot(L * rW, L * rP)
    else:
        rU = rel(schema.USEFUL_POWER)
        se = np.sqrt((L * rW) ** 2 + (E * rP) ** 2 + ((E + L) * rU) ** 2)
    return se


def _reason(binding, objective, s, p, rows, pmax, cur, feed=None, ax_name=schema.SPEED):
    pct = f"{100 * s:.1f} % of {schema.SPEED_REFERENCE[ax_name][1]}"
    cost = f"{p['cost_per_t']:.3g} {cur}/t"
    if binding == "power_limit_exceeded":
        return (f"Run at {pct}: every speed in the band draws more than the {pmax / 1e3:.4g} kW limit at the tracked "
                f"state; this one draws least ({p['net_power_W'] / 1e3:.4g} kW). Reduce the feed or the ball charge.")
    if binding == "feed" and feed is not None and p["throughput_t_h"] < feed * 0.995:
        return (f"Run at {pct}: no speed under the power limit grinds the feed of {feed:.4g} t/h at the tracked "
                f"hardness; this one grinds the most, {p['throughput_t_h']:.4g} t/h, at {cost}. The holdup will rise "
                "unless the feed falls.")
    if binding == "feed":
        return (f"Run at {pct}: the slowest speed that grinds the feed of {feed:.4g} t/h at the tracked hardness, "
                f"at {cost}; slower would be cheaper per tonne but would let the holdup rise.")
    if binding == "power_limit":
        return (f"Run at {pct}: the highest throughput the drive allows ({p['throughput_t_h']:.4g} t/h at "
                f"{p['net_power_W'] / 1e3:.4g} kW, the {pmax / 1e3:.4g} kW limit) at {cost}.")
    if objective == "max_throughput":
        edge = {"band_high": "the top of the allowed speed band", "band_low": "the bottom of the allowed band"}
        where = edge.get(binding, "the throughput peak" + (", beyond which the charge centrifuges and grinds less"
                                                           if ax_name == schema.SPEED else ""))
        return f"Run at {pct}: {where} gives the most ore ground, {p['throughput_t_h']:.4g} t/h at {cost}."
    feas = rows[rows["feasible"]]
    lo, hi = feas.iloc[0], feas.iloc[-1]
    if binding == "band_high":
        return (f"Run at {pct}, the top of the band: cost per tonne still falls with speed ({cost}, against "
                f"{lo['cost_per_t']:.3g} {cur}/t at the bottom), as throughput grows faster than energy and liner wear.")
    if binding == "band_low":
        return (f"Run at {pct}, the bottom of the band: faster running costs more per tonne ({hi['cost_per_t']:.3g} "
                f"against {cost}), as liner wear and energy grow faster than throughput.")
    return (f"Run at {pct}: the lowest cost per tonne ({cost}); slower speeds grind too little for the power drawn "
            f"({lo['cost_per_t']:.3g} {cur}/t at {100 * lo[ax_name]:.0f} %), faster ones wear the liner "
            f"more than they add throughput ({hi['cost_per_t']:.3g} {cur}/t at {100 * hi[ax_name]:.0f} %).")
