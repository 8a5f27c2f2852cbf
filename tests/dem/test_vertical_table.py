"""The vertical stirred mill's table (dem.vertical_table) and the operator advisory on it: the speed axis a
fraction of the agitator's rated speed, the screw flight as the wearable liner, every grid node from its
DEM point; the advice in rpm of the agitator."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from milltwin.dem import MillCase
from milltwin.dem.vertical_table import vertical_mill_meta, vertical_mill_table
from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "scenarios" / "cases" / "vertimill_vtm1500_1to10.toml"
RPMS, FILLS, STATES = (87.0, 130.0, 190.0), (0.7, 0.8, 0.9), (0.0, 0.2, 0.4)


def _power(rpm, J, w):
    # a stirred mill's power, about linear in the agitator speed and in the media filling (the DEM's grid:
    # +12-14 % per 10 points of filling), falling with the screw's wear
    return 900.0 * (rpm / 87.0) ** 1.1 * (J / 0.8) * (1.0 - 0.2 * w)


def _wear(rpm, J, w):
    return 3e-4 * (rpm / 87.0) ** 2 * (J / 0.8) * (1.0 - 0.5 * w)


def _points(drop=None):
    pts = []
    for r in RPMS:
        for J in FILLS:
            for w in STATES:
                if drop == (r, J, w):
                    continue
                pts.append({"rpm": r, "filling_fraction": J, "worn_fraction": w, "net_power_W": _power(r, J, w),
                            "net_power_se_W": 0.01 * _power(r, J, w), "flight_wear_m3_s": _wear(r, J, w), "step": 0})
    return pts


@pytest.fixture(scope="module")
def case():
    return MillCase.from_toml(CASE)


def test_the_table_puts_each_dem_point_on_its_node_with_the_chamber_and_the_screw_as_its_mill(case):
    t = vertical_mill_table(case, _points())
    assert tuple(t.axes) == schema.VERTICAL_AXES
    rated_rpm = case.rated_speed_rad_s * 60 / (2 * math.pi)
    assert rated_rpm == pytest.approx(190.0)
    assert np.allclose(t.axes[schema.SPEED_RATED], np.array(RPMS) / 190.0)
    # at every node the table gives the point's value (pchip interpolates exactly at its nodes)
    for r in RPMS:
        for J in FILLS:
            for w in STATES:
                assert float(t.evaluate(schema.NET_POWER, r / 190.0, J, w)) == pytest.approx(_power(r, J, w), rel=1e-12)
                assert float(t.evaluate(schema.WEAR_RATE, r / 190.0, J, w)) == pytest.approx(_wear(r, J, w), rel=1e-12)
    # the wearable liner is the whole flight: its volume (the 12 mm plate of two turns) x 7850 kg/m^3
    fl = next(m for m in case.meshes if m.name == "screw_flight")
    assert t.meta["liner_wearable_mass_kg"] == pytest.approx(7850.0 * fl.enclosed_volume_m3(), rel=1e-12)
    assert t.meta["rated_speed_rad_s"] == pytest.approx(190.0 * 2 * math.pi / 60)
    assert "critical_speed_rad_s" not in t.meta and t.meta["mill_type"] == "vertical"
    # the chamber: D 0.40 m x 0.40 m
    from milltwin.twin.tables import mill_facts

    f = mill_facts(t)
    assert f.volume_m3 == pytest.approx(math.pi * 0.2 ** 2 * 0.4)
    assert f.speed_axis == schema.SPEED_RATED and f.speed_reference == "rated"
    assert float(f.rpm(87.0 / 190.0)) == pytest.approx(87.0)


def test_a_missing_point_a_tumbling_case_and_a_case_without_a_rated_speed_are_refused(case):
    with pytest.raises(InputError, match="missing"):
        vertical_mill_table(case, _points(drop=(130.0, 0.8, 0.2)))
    with pytest.raises(InputError, match="given once"):
        vertical_mill_table(case, _points() + _points()[:1])
    from dataclasses import replace

    with pytest.raises(InputError, match="rated_rpm"):
        vertical_mill_meta(replace(case, rated_speed_rad_s=None))
    lab = MillCase.from_toml(ROOT / "scenarios" / "cases" / "lab_ball_mill_305.toml")
    with pytest.raises(InputError, match="vertical"):
        vertical_mill_meta(lab)


def test_the_advisory_on_a_vertical_mill_speaks_of_its_rated_speed_and_rpm(case):
    from milltwin.twin.advisory import advise
    from milltwin.twin.tables import Economics, mill_facts, operating_point

    t = vertical_mill_table(case, _points())
    f = mill_facts(t)
    # seed 001 Sec. 4: the plant's 5.9 kWh/t; the liner cost dear enough that the cost per tonne has an
    # interior optimum (wear grows as speed^2, throughput as speed^1.1)
    econ = Economics(0.08, 2e3, 0.4, 0.95, 5.9, 1.0, "net_power_W")
    a = advise(t, f, econ, filling_fraction=0.8, liner_state=0.1, band=(87 / 190, 1.0), candidates=21)
    s = np.linspace(87 / 190, 1.0, 4001)
    c = operating_point(t, f, econ, s, 0.8, 0.1)["cost_per_t"]
    assert a.speed_fraction == pytest.approx(s[np.argmin(c)], abs=2 * (s[1] - s[0]))
    assert a.speed_rpm == pytest.approx(a.speed_fraction * 190.0, rel=1e-12)
    assert a.speed_axis == schema.SPEED_RATED and schema.SPEED_RATED in a.candidates.columns
    assert "% of rated" in a.reason and "critical" not in a.reason
    with pytest.raises(AttributeError, match="critical"):
        a.speed_fraction_critical


def _scenario(tmp_path, case, band_key="speed_band_fraction_rated", band=(0.46, 1.0), kind="operator_advisory"):
    t = vertical_mill_table(case, _points())
    tmp_path.mkdir(exist_ok=True)
    t.save(tmp_path / "vertimill.npz")
    text = f'''kind = "{kind}"
name = "vertimill_test"
[mill]
case = "{CASE.as_posix()}"
table = "vertimill.npz"
[liner]
state = 0.1
wear_scale_factor = 1e-6
[liner.relining]
liner_state = 0.4
[ore]
specific_energy_kWh_t = 5.9
grinding_power = "net_power_W"
[operation]
filling_fraction = 0.8
{band_key} = {list(band)}
[economics]
energy_price_per_kWh = 0.08
reline_cost = 2000.0
'''
    p = tmp_path / "vertimill_advisory.toml"
    p.write_text(text)
    return p


def test_a_vertical_mill_advisory_scenario_runs_and_bad_bands_are_refused(tmp_path, case):
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    import json

    run(Scenario.from_toml(_scenario(tmp_path, case)), tmp_path / "out")
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    r = summ["results"] if "results" in summ else summ
    assert 0.46 <= r["recommended_speed_fraction_rated"] <= 1.0
    assert r["recommended_speed_rpm"] == pytest.approx(190.0 * r["recommended_speed_fraction_rated"], rel=1e-9)
    assert "% of rated" in r["reason"]
    # and from the command line, which says it in the same words
    from milltwin.twin.cli import main

    assert main(["run", str(_scenario(tmp_path / "cli", case)), "--out", str(tmp_path / "out_cli"), "--quiet"]) == 0
    # a rated band on another kind, both bands, and a critical band on the vertical table: one line each
    with pytest.raises(InputError, match="operator advisory only"):
        Scenario.from_toml(_scenario(tmp_path / "a", case, kind="maintenance_planning"))
    with pytest.raises(InputError, match="speed_fraction_rated"):
        run(Scenario.from_toml(_scenario(tmp_path / "b", case, band_key="speed_band_fraction_critical",
                                         band=(0.5, 0.9))), tmp_path / "out_b")
    with pytest.raises(InputError, match="0 < low < high <= 1"):
        Scenario.from_toml(_scenario(tmp_path / "c", case, band=(0.5, 1.2)))
