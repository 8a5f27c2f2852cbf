"""Liner life integration (twin.liner_life): convergence order as the step is halved, relining dates
against closed-form solutions, and the time step cut at the history's jumps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from milltwin.dem.surrogate import SurrogateTable
from milltwin.twin.liner_life import integrate
from milltwin.twin.operating_history import from_schedule
from milltwin.twin.scenario import HistorySegment
from milltwin.twin.tables import Economics, MillFacts

V_WEAR = 2.0                      # wearable liner volume [m^3]
FACTS = MillFacts(5.0, 6.0, math.sqrt(9.81 / 2.5), 3.0e4, V_WEAR * 7800.0, 7800.0, "test")
ECON = Economics(0.08, 1e5, 0.5, 0.95, 10.0, 1.0, "net_power_W")
C = 2.0e-8                        # wear rate scale [m^3/s]
A = 1.5                           # wear rate grows as (1 + A w): worn lifters expose more steel


def _table(rate):
    axes = {"speed_fraction_critical": np.linspace(0.5, 0.9, 5), "filling_fraction": np.linspace(0.2, 0.5, 4),
            "liner_state": np.linspace(0.0, 1.0, 5)}
    return SurrogateTable.from_function(axes, {"wear_volume_rate_m3_s": rate,
                                               "net_power_W": lambda s, J, w: 1e6 * s * J * (1 - 0.1 * w)})


# (1 + A w) s^2 is a cubic polynomial on the grid: the cubic spline reproduces it exactly, so the only
# error left is the time stepping's
TABLE = _table(lambda s, J, w: C * s ** 2 * (1.0 + A * w))
WEEK = [HistorySegment(96.0, 0.70, 0.35, 0.9), HistorySegment(48.0, 0.80, 0.35, 1.0)]


def _exact(t_end_s, k, w0=0.0):
    """Closed form of dw/dt = a k C s^2 (1 + A w) / V over the repeated week (piecewise constant)."""
    lam_t = 0.0
    t = 0.0
    while t < t_end_s - 1e-9:
        for seg in WEEK:
            h = min(seg.hours * 3600.0, t_end_s - t)
            if h <= 0:
                break
            lam_t += seg.availability * k * C * seg.speed_fraction_critical ** 2 / V_WEAR * h
            t += h
    return ((1.0 + A * w0) * math.exp(A * lam_t) - 1.0) / A


@pytest.mark.parametrize("scheme,order,dts_h", [("euler", 1, (48, 24, 12)), ("heun", 2, (48, 24, 12)),
                                                 ("rk4", 4, (48, 24, 12))])
def test_liner_life_converges_with_the_stated_order(scheme, order, dts_h):
    """Error against the closed form at 2016 h falls by 2^order per halving of the step (within 0.25 of
    the order: the steps are aligned with the history's jumps, so nothing else limits it)."""
    hist = from_schedule(WEEK)
    T = 2016.0 * 3600.0
    k = 12.0
    exact = _exact(T, k)
    errs = []
    for dt in dts_h:
        r = integrate(TABLE, FACTS, ECON, hist, w0=0.0, t_end_s=T, dt_s=dt * 3600.0, scale_factors=[k],
                      w_reline=None, scheme=scheme, record=False)
        assert r.order == order
        errs.append(abs(r.liner_state[0, -1] - exact))
    observed = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
    assert all(abs(p - order) < 0.25 for p in observed), (errs, observed)
    assert 0.2 < exact < 0.9                      # the test wears the liner substantially


def test_relining_date_matches_the_closed_form_and_restarts_the_liner():
    """Constant wear rate: w = a k C t / V, so the liner reaches w_r at t_r = w_r V / (a k C), exactly
    (Heun is exact for a linear solution), and is relined every t_r."""
    table = _table(lambda s, J, w: C + 0.0 * s)
    hist = from_schedule([HistorySegment(168.0, 0.7, 0.35, 0.8)])
    k, w_r = 1.3, 0.4
    t_r = w_r * V_WEAR / (0.8 * k * C)
    T = 2.5 * t_r
    r = integrate(table, FACTS, ECON, hist, w0=0.0, t_end_s=T, dt_s=24 * 3600.0, scale_factors=[k, 2 * k],
                  w_reline=w_r, scheme="heun")
    ev = [e["time_s"] for e in r.relinings[0]]
    assert len(ev) == 2
    assert ev[0] == pytest.approx(t_r, rel=1e-9) and ev[1] == pytest.approx(2 * t_r, rel=1e-9)
    assert len(r.relinings[1]) == 5                 # twice the wear rate: twice as many relinings
    assert r.liner_state[0, -1] == pytest.approx(0.5 * w_r, rel=1e-6)
    # operating hours are the availability times the calendar hours
    assert r.operating_h[-1] == pytest.approx(0.8 * T / 3600.0, rel=1e-12)


def test_power_recorded_along_the_liner_state_falls_as_it_wears():
    """The recorded net power follows the table at the evolving w (feedback of wear into power)."""
    hist = from_schedule([HistorySegment(168.0, 0.75, 0.35, 1.0)])
    r = integrate(TABLE, FACTS, ECON, hist, w0=0.0, t_end_s=1000 * 3600.0, dt_s=24 * 3600.0, scale_factors=[1.0],
                  w_reline=None)
    expect = 1e6 * 0.75 * 0.35 * (1 - 0.1 * r.liner_state[0])
    np.testing.assert_allclose(r.net_power_W, expect, rtol=1e-9)
    assert r.net_power_W[-1] < r.net_power_W[0]


def test_history_from_a_closed_loop_run_csv(tmp_path):
    """``source = "controller"``: the time series a closed-loop run wrote (time_s, mill_speed_rad_s,
    filling_fraction) is read linearly, speeds as fractions of critical, and repeated beyond its end."""
    from milltwin.twin.operating_history import from_csv

    wc = 2.0
    p = tmp_path / "timeseries.csv"
    p.write_text("time_s,mill_speed_rad_s,filling_fraction\n30,1.4,0.40\n60,1.6,0.42\n90,1.5,0.41\n")
    h = from_csv(p, wc, repeat=True, source="controller")
    assert h.length_s == 60.0 and not h.piecewise_constant
    s, J, a = h.at(np.array([0.0, 15.0, 45.0, 60.0 + 15.0]))
    np.testing.assert_allclose(s, [0.7, 0.75, 0.775, 0.75])
    np.testing.assert_allclose(J, [0.40, 0.41, 0.415, 0.41])
    np.testing.assert_allclose(a, 1.0)
