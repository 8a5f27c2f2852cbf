"""Calibration of the wear scale factor (twin.calibration): it recovers a known k from synthetic
measurements generated with it, within the reported uncertainty."""
from __future__ import annotations

import math
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from milltwin.twin.calibration import Measurements, calibrate, predict_state, read_measurements
from milltwin.twin.operating_history import from_schedule
from milltwin.twin.scenario import HistorySegment
from milltwin.millbase.errors import InputError

_spec = importlib.util.spec_from_file_location("_twin_ll", Path(__file__).with_name("test_liner_life.py"))
_ll = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_ll)
TABLE, FACTS, ECON, WEEK = _ll.TABLE, _ll.FACTS, _ll.ECON, _ll.WEEK

K_TRUE = 6.0                  # wears the liner to w = 0.49 by 3000 h (inside the table's axis)
HOURS = np.arange(0.0, 3001.0, 375.0)
DT_S = 96 * 3600.0
STEADY = [HistorySegment(168.0, 0.75, 0.35, 0.9)]      # one steady segment: few steps, a quick fit


def _synthetic(k, sigma_kg, seed, week=None):
    hist = from_schedule(week or STEADY)
    w = predict_state(TABLE, FACTS, ECON, hist, k, HOURS, DT_S)[0]
    rng = np.random.default_rng(seed)
    mass = FACTS.liner_mass_new_kg - w * FACTS.liner_wearable_mass_kg + rng.normal(0.0, sigma_kg, HOURS.size)
    return hist, Measurements(HOURS, "liner_mass_kg", mass, "synthetic")


def test_noise_free_measurements_give_back_the_factor():
    """Without noise the fit is exact up to the Gauss-Newton tolerance (|d ln k| < 1e-5)."""
    hist, m = _synthetic(K_TRUE, 0.0, 0, WEEK)      # the weekly schedule with its jumps
    m = Measurements(m.operating_h, m.quantity, m.values + 0.0, m.source)
    cal = calibrate(TABLE, FACTS, ECON, hist, m, None, k0=1.0, dt_s=DT_S)
    assert cal.scale_factor == pytest.approx(K_TRUE, rel=1e-4)
    assert cal.rmse < 1e-6 * FACTS.liner_wearable_mass_kg


def test_recovered_within_the_reported_uncertainty():
    """8 noisy data sets (gauge noise 0.5 % of the wearable mass): the true k lies inside the reported
    95 % interval in at least 6 of them (binomial: fewer than 6 hits has probability 0.6 % if the interval
    is honest), and every fit is within 4 standard errors."""
    hits = 0
    for seed in range(8):
        hist, m = _synthetic(K_TRUE, 0.005 * FACTS.liner_wearable_mass_kg, seed)
        cal = calibrate(TABLE, FACTS, ECON, hist, m, None, k0=2.0, dt_s=DT_S)
        lo, hi = cal.ci95
        hits += lo <= K_TRUE <= hi
        assert abs(math.log(cal.scale_factor / K_TRUE)) < 4 * cal.sigma_rel
        assert 0 < cal.sigma_rel < 0.1
    assert hits >= 6


def test_measurement_csv_is_checked(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("operating_h,lifter_height_m\n0,0.07\n100,0.069\n")
    with pytest.raises(InputError, match="at least 3"):
        read_measurements(p)
    p.write_text("operating_h,liner_mass_kg,lifter_height_m\n0,1,0.07\n100,1,0.069\n200,1,0.068\n")
    with pytest.raises(InputError, match="exactly one"):
        read_measurements(p)
    p.write_text("operating_h,liner_mass_kg\n0,10\n200,9\n100,8\n")
    with pytest.raises(InputError, match="strictly increasing"):
        read_measurements(p)
