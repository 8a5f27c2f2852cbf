"""One mill description (millbase.mill.MillDescription): the sweep writes it from the case, the twin and
the controller read the same from a table's meta, and the charge bulk density has one formula."""
from __future__ import annotations

from pathlib import Path

import pytest

from milltwin.millbase.empirical import charge_bulk_density_kg_m3
from milltwin.millbase.mill import MillDescription, critical_speed_rad_s

REPO = Path(__file__).resolve().parents[2]
CASES = REPO / "scenarios" / "cases"


def test_twin_and_plant_read_the_same_mill():
    from milltwin import mpc
    from milltwin.twin.tables import mill_facts

    t = mpc.tables.analytic_mill_table()
    plant = mpc.MillPlant(t, model="spline")
    assert plant.mill == mill_facts(t)
    assert plant.volume_m3 == plant.mill.volume_m3 and plant.critical_speed_rad_s == plant.mill.critical_speed_rad_s
    assert MillDescription.from_meta(plant.mill.meta()) == plant.mill


def test_sweep_meta_is_the_case_mill():
    """The table meta of a case (dem.sweep.mill_meta) describes the case's mill: exact values, since each
    is copied from the case or computed by the same expression."""
    from milltwin.dem import MillCase
    from milltwin.dem.sweep import mill_meta

    case = MillCase.from_toml(CASES / "mshts_5500x6500_slice.toml")
    mill = MillDescription.from_meta(mill_meta(case))
    assert mill.inside_diameter_m == case.inside_diameter_m and mill.full_length_m == case.full_length_m
    assert mill.critical_speed_rad_s == case.critical_speed_rad_s
    assert mill.charge_density_kg_m3 == case.charge_bulk_density_kg_m3()
    # sqrt(g / R) of the case and sqrt(2 g / D) here: the same to rounding
    assert critical_speed_rad_s(case.inside_diameter_m) == pytest.approx(case.critical_speed_rad_s, rel=1e-15)


def test_charge_bulk_density_is_morrells_for_a_ball_charge():
    """A charge of steel balls only: the case's bulk density is Morrell's (1 - E) rho_b at E = 0.4, to
    rounding (1e-14: a weighted mean of one class)."""
    from milltwin.dem import MillCase

    case = MillCase.from_toml(CASES / "lab_ball_mill_305.toml")
    rho_b = case.materials[case.charge[0].material].density_kg_m3
    assert all(c.material == case.charge[0].material for c in case.charge)
    assert case.charge_bulk_density_kg_m3() == pytest.approx(float(charge_bulk_density_kg_m3(1.0, rho_b, rho_b)),
                                                             rel=1e-14)
