"""Liner life: integrate the wear-rate surrogate over the operating history; the liner state w moves and
feeds back into power, grinding and wear (power falls as the liner wears, seed 001 Sec. 4); relining
when a threshold is reached (seed 003: 10-20 % of the liner mass); an uncertainty band.

State equation in calendar time t [s] (availability a(t): share of the time the mill runs):

    dw/dt = a(t) k  V_dot(s(t), J(t), w) / V_wearable                                  (1)

with V_dot the table's whole-liner wear rate [m^3/s] (seed 003 eq. 2 dV = K dE_t, summed over the
liner, at full length), k the wear scale factor (seed 001's time scale-up of simulated seconds to
operating hours; seed 003's acceleration factor C, here fitted by :mod:`twin.calibration`) and
V_wearable [m^3] the wearable liner volume. Operating hours accumulate as d(op_h)/dt = a(t) / 3600.

Time stepping (stated order): Heun's method (explicit trapezoid, order 2, default), forward Euler
(order 1) or classic Runge-Kutta (order 4). Steps never straddle a jump of a piecewise-constant
history (the step is cut at the breakpoint), so the order holds; the table's cubic B-spline is C2 in w.
Several lanes (nominal k and the band's k) are integrated together, vectorised.

Relining: when a lane's w reaches w_reline inside a step, the event time is found by linear
interpolation within the step (second-order in the step), w restarts at 0 and the new liner is advanced
over the rest of the step by one step of the scheme.

Uncertainty band: the scale factor is log-normal with relative 1-sigma
``sigma = sqrt(sigma_cal^2 + sigma_sur^2)`` — calibration (fit or prior) and the surrogate's own error
(mean relative 1-sigma of the wear rate over the operating range, treated as fully correlated in
time: a systematic error, the conservative choice). The band lanes use k exp(-/+ 1.96 sigma) (95 %).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

from .tables import Economics, MillFacts, operating_point

Z95 = 1.959963984540054
_ORDERS = {"euler": 1, "heun": 2, "rk4": 4}


@dataclass
class LinerLifeResult:
    """Time series of the nominal lane and the band, relining events, and the step data.

    Attributes
    ----------
    time_s : (n,)            Calendar time [s].
    operating_h : (n,)       Accumulated operating hours [h].
    liner_state : (lanes, n) w of each lane (0 nominal, 1 low-wear edge, 2 high-wear edge) [-].
    speed_fraction_critical, filling_fraction, availability : (n,) history at the times [-].
    net_power_W, throughput_t_h, cost_rate_per_h, wear_volume_rate_m3_s : (n,) nominal lane.
    relinings : list of dicts per lane: time_s, operating_h (events of that lane).
    scale_factors : (lanes,) k of each lane.
    sigma_rel : dict with calibration, surrogate and total relative 1-sigma.
    steps, wall_s, scheme, order, dt_s.
    """
    time_s: np.ndarray
    operating_h: np.ndarray
    liner_state: np.ndarray
    speed_fraction_critical: np.ndarray
    filling_fraction: np.ndarray
    availability: np.ndarray
    net_power_W: np.ndarray
    throughput_t_h: np.ndarray
    cost_rate_per_h: np.ndarray
    wear_volume_rate_m3_s: np.ndarray
    relinings: list
    scale_factors: np.ndarray
    sigma_rel: dict
    steps: int
    wall_s: float
    scheme: str
    dt_s: float
    order: int = 2
    extra: dict = field(default_factory=dict)

    def first_relining_h(self, lane: int = 0):
        ev = self.relinings[lane]
        return ev[0]["time_s"] / 3600.0 if ev else None


def surrogate_relative_error(t, history, t_end_s, w_max, n_times: int = 64, n_w: int = 5) -> float:
    """Mean relative 1-sigma error of the table's wear rate over the operating range [-] (see module)."""
    ts = np.linspace(0.0, t_end_s, n_times)
    s, J, _ = history.at(ts)
    ws = np.linspace(0.0, w_max, n_w)
    S, W = np.meshgrid(s, ws, indexing="ij")
    Jm = np.broadcast_to(np.asarray(J)[:, None], S.shape)
    v = t.evaluate(schema.WEAR_RATE, S, Jm, W, extrapolation="clamp")
    e = t.error(schema.WEAR_RATE, S, Jm, W, extrapolation="clamp")
    ok = v > 0
    return float(np.mean(e[ok] / v[ok])) if np.any(ok) else 0.0


def integrate(t, facts: MillFacts, econ: Economics, history, *, w0: float, t_end_s: float, dt_s: float,
              scale_factors, w_reline: float, scheme: str = "heun", record: bool = True,
              hardness_factor: float | None = None) -> LinerLifeResult:
    """Integrate eq. (1) for each lane's scale factor from w0 over [0, t_end] (see the module docstring).

    Parameters
    ----------
    t : SurrogateTable      Wear-rate (and power) surrogate of the mill.
    facts : MillFacts       Wearable volume etc.
    econ : Economics        Prices and ore (for the recorded power, throughput, cost).
    history : OperatingHistory
    w0 : float              Liner state now [-].
    t_end_s, dt_s : float   Horizon and largest step [s].
    scale_factors : (lanes,) wear scale factor k of each lane [-].
    w_reline : float|None   Relining threshold in liner state [-]; None: no relining.
    scheme : "heun" | "euler" | "rk4".
    """
    if scheme not in _ORDERS:
        raise InputError("horizon.liner_scheme", scheme, f"must be one of {sorted(_ORDERS)}")
    if not dt_s > 0 or not t_end_s > 0:
        raise InputError("horizon.liner_time_step_h", dt_s / 3600.0, "must be > 0 h")
    k = np.asarray(scale_factors, float).ravel()
    w_axis = t.axes["liner_state"]
    if w_reline is None:                   # no relining (calibration of one liner from new)
        w_reline = math.inf
    elif not w_reline <= w_axis[-1] + 1e-12:
        raise InputError("liner.relining", w_reline,
                         f"the threshold lies beyond the table's liner_state axis (max {w_axis[-1]:g}); extend the table")
    if not w_axis[0] - 1e-12 <= w0 < w_reline:
        raise InputError("liner.state", w0, f"must lie in [{w_axis[0]:g}, relining threshold {w_reline:.4g})")
    t0_wall = _time.perf_counter()

    pc = history.piecewise_constant

    def rate(w, s, J, a):
        if a == 0.0:                       # the mill stands: no wear (and no table call)
            return np.zeros_like(w)
        wc = np.clip(w, w_axis[0], w_axis[-1])
        v = t.evaluate(schema.WEAR_RATE, np.full_like(wc, s), np.full_like(wc, J), wc)
        return a * k * v / facts.wearable_volume_m3

    def step(w, h, q0, qm, q1):
        """One step of length h; q0, qm, q1: history (s, J, a) at the step's start, middle and end."""
        if scheme == "euler":
            return w + h * rate(w, *q0)
        if scheme == "heun":
            f0 = rate(w, *q0)
            f1 = rate(w + h * f0, *q1)
            return w + 0.5 * h * (f0 + f1)
        k1 = rate(w, *q0)
        k2 = rate(w + 0.5 * h * k1, *qm)
        k3 = rate(w + 0.5 * h * k2, *qm)
        k4 = rate(w + h * k3, *q1)
        return w + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    # step boundaries: uniform steps, cut at the history's jumps
    n = max(1, int(math.ceil(t_end_s / dt_s - 1e-9)))
    grid = np.linspace(0.0, t_end_s, n + 1)
    bps = history.breakpoints(t_end_s)
    if bps.size:
        grid = np.unique(np.concatenate([grid, bps]))
        grid = grid[np.concatenate([[True], np.diff(grid) > 1e-6 * dt_s])]
    w = np.full(k.size, float(w0))
    ws = [w.copy()]
    op = [0.0]
    events = [[] for _ in range(k.size)]
    # the history at every stage time, in one vectorised call; a piecewise-constant history is constant
    # over a step (steps are cut at its jumps), so all its stages take the step's middle value and the end
    # stage does not pick up the next segment
    ta_all, tb_all = grid[:-1], grid[1:]
    mid = 0.5 * (ta_all + tb_all)
    q_mid = [np.broadcast_to(np.asarray(v, float), mid.shape) for v in history.at(mid)]
    if pc:
        q_a = q_b = q_mid
    else:
        q_a = [np.broadcast_to(np.asarray(v, float), mid.shape) for v in history.at(ta_all)]
        q_b = [np.broadcast_to(np.asarray(v, float), mid.shape) for v in history.at(tb_all)]
    for i in range(len(grid) - 1):
        ta, tb = grid[i], grid[i + 1]
        h = tb - ta
        q0 = (q_a[0][i], q_a[1][i], q_a[2][i])
        qm = (q_mid[0][i], q_mid[1][i], q_mid[2][i])
        q1 = (q_b[0][i], q_b[1][i], q_b[2][i])
        wn = step(w, h, q0, qm, q1)
        # operating hours over the step (trapezoid of the availability: exact for piecewise-linear,
        # exact for piecewise-constant since steps never straddle a jump)
        op_b = op[-1] + 0.5 * (q0[2] + q1[2]) * h / 3600.0
        over = wn >= w_reline
        for lane in np.flatnonzero(over):
            frac = (w_reline - w[lane]) / max(wn[lane] - w[lane], 1e-300)
            t_ev = ta + frac * h
            events[lane].append({"time_s": float(t_ev), "operating_h": float(op[-1] + frac * (op_b - op[-1]))})
            # the new liner runs for the rest of the step: one step of that length from w = 0 (the history
            # is evaluated as for the whole step: exact for a piecewise-constant one)
            rest = (1.0 - frac) * h
            wn[lane] = float(step(np.zeros_like(w), rest, q0, qm, q1)[lane]) if rest > 0 else 0.0
        w = wn
        ws.append(w.copy())
        op.append(op_b)
    times = grid
    W = np.array(ws).T
    s, J, a = history.at(times)
    s, J, a = (np.broadcast_to(np.asarray(x, float), times.shape).copy() for x in (s, J, a))
    if record:
        pt = operating_point(t, facts, econ, s, J, np.clip(W[0], w_axis[0], w_axis[-1]), wear_scale_factor=k[0],
                             hardness_factor=hardness_factor)
        P, thr = pt["net_power_W"] * (a > 0), pt["throughput_t_h"] * a
        cost_h = (pt["energy_cost_rate_per_s"] + pt["liner_cost_rate_per_s"]) * a * 3600.0
        wear = pt["wear_volume_rate_m3_s"] * a
    else:
        P = thr = cost_h = wear = np.full(times.shape, np.nan)
    wall = _time.perf_counter() - t0_wall
    return LinerLifeResult(times, np.array(op), W, s, J, a, P, thr, cost_h, wear, events, k, {}, len(grid) - 1,
                           wall, scheme, dt_s, _ORDERS[scheme])


def band_scale_factors(k: float, sigma_cal_rel: float, sigma_sur_rel: float):
    """(k, k_low, k_high) of the 95 % band and the sigmas (log-normal, see the module docstring)."""
    sig = math.sqrt(sigma_cal_rel ** 2 + sigma_sur_rel ** 2)
    return (np.array([k, k * math.exp(-Z95 * sig), k * math.exp(Z95 * sig)]),
            {"calibration": sigma_cal_rel, "surrogate": sigma_sur_rel, "total": sig, "band": "95 % (1.96 sigma, log-normal)"})
