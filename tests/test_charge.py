"""Where the ore holdup sits in the charge (millbase.charge) and how the controller's plant reads a table
through it: the stacked reading's inverse, the voids reading's mass scaling, against hand arithmetic on
seed 003's MSHTS charge."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from milltwin.millbase.charge import ChargeModel
from milltwin.millbase.errors import InputError

# seed 003 Sec. 3.2 / Table 1 on the case's 5.332 m x 6.0 m drum: 42 % ball loading, 4 t of ore per 0.4 m
V_MSHTS = math.pi * 5.332 ** 2 / 4 * 6.0
Q_MSHTS = 4000.0 / (0.42 * math.pi * 5.332 ** 2 / 4 * 0.4)      # ore per m^3 of ball bed: 1066 kg/m^3


def test_stacked_reading_is_the_charge_filling_and_its_inverse():
    # J = J_B + M / (rho V): 0.1 of the mill volume of ore at 1900 kg/m^3 adds exactly 0.1 of filling
    ch = ChargeModel(0.30, 10.0, 1900.0)
    assert ch.reading == "stacked"
    assert ch.table_filling(0.1 * 1900.0 * 10.0) == pytest.approx(0.40, rel=1e-15)
    J = np.linspace(0.30, 0.55, 11)
    np.testing.assert_allclose(ch.table_filling(ch.holdup_at_filling(J)), J, rtol=1e-14)
    assert ch.holdup_at_filling(0.25) == 0.0                     # below the ball bed: no ore
    assert ch.power_factor(5e3) == 1.0


def test_voids_reading_scales_by_the_charge_mass_at_the_ball_loading():
    """The MSHTS charge: balls 0.42 x 0.6 x 7700 kg/m^3 of mill, the table's ore q J_B V = 60 t. At the
    table's holdup the factor is 1; with no ore it is the balls' share of the table's charge mass,
    4620 / 5686 = 0.8125 (the charge bulk densities without and with the ore)."""
    meta = {"ore_in_bed_voids_kg_m3": Q_MSHTS, "charge_density_kg_m3": 0.6 * 7700.0 + Q_MSHTS, "bulk_porosity": 0.4}
    ch = ChargeModel.from_table(meta, 0.42, V_MSHTS)
    assert ch.reading == "voids"
    assert ch.ball_density_kg_m3 == pytest.approx(7700.0, rel=1e-12)
    assert ch.table_holdup_kg == pytest.approx(4000.0 / 0.4 * 6.0, rel=1e-12)       # 10 t per metre
    assert ch.power_factor(ch.table_holdup_kg) == pytest.approx(1.0, rel=1e-15)
    assert ch.power_factor(0.0) == pytest.approx(0.6 * 7700.0 / (0.6 * 7700.0 + Q_MSHTS), rel=1e-12)
    assert ch.table_filling(12.3e3) == 0.42 and ch.charge_filling(12.3e3) == 0.42
    # the ore fits the voids: 60 t of 3200 kg/m^3 solid in 0.4 x 0.42 V of voids
    assert ch.table_holdup_kg < ch.void_capacity_kg(3200.0)


def test_bad_charge_values_are_refused():
    with pytest.raises(InputError):
        ChargeModel(1.2, 10.0)
    with pytest.raises(InputError):
        ChargeModel(0.3, 10.0, ore_in_voids_kg_m3=-1.0)


def test_plant_on_a_voids_table_reads_the_ball_loading_and_scales_by_mass():
    """The controller's plant on a table whose ore sits in the voids: the power at holdup M is the table's
    power at the ball loading times k(M) (exact, the spline model), the mill weight carries the balls'
    own mass plus M, and a ball loading off the table's axis is refused."""
    from milltwin import mpc
    from milltwin.dem.surrogate import SurrogateTable
    from milltwin.mpc.tables import analytic_mill_table

    t0 = analytic_mill_table()
    meta = dict(t0.meta, ore_in_bed_voids_kg_m3=800.0, charge_density_kg_m3=0.6 * 7800.0 + 800.0)
    t = SurrogateTable(t0.axes, t0.values, t0.errors, t0.units, meta, t0.provenance, t0.method)
    ore = mpc.OreSettings(ball_filling_fraction=0.40)
    plant = mpc.MillPlant(t, mpc.DriveLimits(), ore, model="spline")
    ch = plant.charge
    wc = plant.critical_speed_rad_s
    for M in (0.0, 0.5 * ch.table_holdup_kg, ch.table_holdup_kg, 1.2 * ch.table_holdup_kg):
        y = plant.outputs([0.74 * wc, M, 1.0], None, [0.2, 0.0])
        P = float(t.evaluate("net_power_W", 0.74, 0.40, 0.2))
        k = (ch.ball_mass_kg + M) / (ch.ball_mass_kg + 800.0 * 0.40 * plant.volume_m3)
        assert y["net_power_W"] == pytest.approx(k * P, rel=1e-9)
        W = (plant.mill.mill_empty_mass_kg + plant.mill.liner_mass_new_kg - 0.2 * plant.mill.liner_wearable_mass_kg
             + 0.40 * plant.volume_m3 * 0.6 * 7800.0 + M)
        assert y["mill_weight_kg"] == pytest.approx(W, rel=1e-12)
    with pytest.raises(InputError, match="ball_filling_fraction"):
        mpc.MillPlant(t, mpc.DriveLimits(), dataclasses.replace(ore, ball_filling_fraction=0.10), model="spline")
