"""The advisory (twin.tables.operating_point) and the controller's plant (mpc.plant.MillPlant) compute
electrical power, throughput and cost per tonne with the one economic model (millbase.economics): at the
same operating point, with the same settings, they agree."""
from __future__ import annotations

import numpy as np
import pytest

from milltwin.millbase.economics import CostModel


@pytest.fixture(scope="module")
def setting():
    from milltwin import mpc
    from milltwin.mpc.tables import analytic_mill_table
    from milltwin.twin.tables import Economics, mill_facts

    t = analytic_mill_table()
    ore = mpc.OreSettings(specific_energy_kWh_t=6.0)
    econ = mpc.EconomicSettings(energy_price_per_MWh=80.0, relining_cost=6e5)
    # the spline model evaluates the table's own spline (no polynomial fit between the two)
    plant = mpc.MillPlant(t, mpc.DriveLimits(), ore, econ, model="spline", grinding_power="useful_power_W")
    lim = plant.limits
    advisory = Economics(energy_price_per_kWh=econ.energy_price_per_MWh / 1000.0, reline_cost=econ.relining_cost,
                         reline_state=1.0, drive_efficiency=lim.gear_efficiency * lim.motor_efficiency,
                         specific_energy_kWh_t=ore.specific_energy_kWh_t, hardness_factor=1.0,
                         grinding_power="useful_power_W", ball_filling_fraction=ore.ball_filling_fraction,
                         ore_bulk_density_kg_m3=ore.ore_bulk_density_kg_m3,
                         ore_half_saturation_kg=ore.ore_half_saturation_kg)
    return t, plant, advisory, mill_facts(t)


@pytest.mark.parametrize("s, J, w, H", [(0.72, 0.38, 0.1, 1.0), (0.80, 0.44, 0.5, 1.3), (0.65, 0.33, 0.0, 0.8)])
def test_advisory_and_plant_agree_at_the_same_point(setting, s, J, w, H):
    """Power, throughput, wear and cost per tonne agree to 1e-8 relative: the plant's SX spline is CasADi's
    interpolant through samples of the table's own spline, equal to it to about 1e-9 (tests/mpc), and the
    economic arithmetic is the same."""
    from milltwin.twin.tables import operating_point

    t, plant, advisory, facts = setting
    op = operating_point(t, facts, advisory, s, J, w, hardness_factor=H)
    # the plant's state is the ore holdup: the same charge as the advisory's filling J (stacked reading)
    y = plant.outputs([s * plant.critical_speed_rad_s, plant.charge.holdup_at_filling(J), H], None, [w, 0.0])
    assert float(op["electrical_power_W"]) == pytest.approx(y["power_W"], rel=1e-8)
    assert float(op["throughput_kg_s"]) == pytest.approx(y["throughput_kg_s"], rel=1e-8)
    assert float(op["wear_volume_rate_m3_s"]) == pytest.approx(y["wear_volume_rate_m3_s"], rel=1e-8)
    plant_cost = float(plant.cost_model().cost_per_t(y["power_W"], y["wear_volume_rate_m3_s"], y["throughput_kg_s"]))
    assert float(op["cost_per_t"]) == pytest.approx(plant_cost, rel=1e-8)
    # and the rates themselves: the plant's prices are the advisory's (per MWh vs per kWh: rounding only)
    a, p = advisory.cost_model(facts), plant.cost_model()
    assert a.energy_price_per_J == pytest.approx(p.energy_price_per_J, rel=1e-15)
    assert a.liner_cost_per_m3 == pytest.approx(p.liner_cost_per_m3, rel=1e-15)


def test_saturated_holdup_is_the_advisory_default(setting):
    """Without the charge fields the advisory's throughput is the grinding power over the specific energy
    (phi = 1), as before; the plant reaches it as the half-saturation holdup goes to zero (phi = M / (M +
    1e-9 kg): within 1e-12 at a holdup of tonnes)."""
    import dataclasses

    from milltwin import mpc
    from milltwin.twin.tables import operating_point

    t, plant, advisory, facts = setting
    saturated = dataclasses.replace(advisory, ball_filling_fraction=None, ore_bulk_density_kg_m3=None,
                                    ore_half_saturation_kg=None)
    op = operating_point(t, facts, saturated, 0.75, 0.40, 0.2)
    useful = float(t.evaluate("useful_power_W", 0.75, 0.40, 0.2))
    assert float(op["throughput_kg_s"]) == pytest.approx(useful / (6.0 * 3600.0), rel=1e-15)
    pl0 = mpc.MillPlant(t, plant.limits, dataclasses.replace(plant.ore, ore_half_saturation_kg=0.0), plant.economics,
                        model="spline", grinding_power="useful_power_W")
    y = pl0.outputs([0.75 * pl0.critical_speed_rad_s, pl0.charge.holdup_at_filling(0.40), 1.0], None, [0.2, 0.0])
    assert y["throughput_kg_s"] == pytest.approx(float(op["throughput_kg_s"]), rel=1e-8)


def test_cost_model_from_prices():
    """Unit conversions, exact to rounding: 80 /MWh = 0.08 /kWh = 0.08 / 3.6e6 per J; 6e5 per 12 m^3."""
    m = CostModel.from_prices(0.08, 6e5, 12.0, ore_value_per_t=3.0)
    assert m.energy_price_per_J == pytest.approx(0.08 / 3.6e6, rel=1e-15)
    assert m.liner_cost_per_m3 == pytest.approx(5e4, rel=1e-15)
    assert m.ore_value_per_kg == pytest.approx(3e-3, rel=1e-15)
    # 1 MW and 1e-6 m^3/s for 100 kg/s: (0.08 / 3.6 + 0.05) per s over 0.1 t/s
    assert float(m.cost_per_t(1e6, 1e-6, 100.0)) == pytest.approx((0.08 / 3.6 + 0.05) / 0.1, rel=1e-14)
    assert np.isinf(m.cost_per_t(1e6, 1e-6, 0.0))
    assert CostModel.from_prices(0.08, 6e5, 0.0).liner_cost_per_m3 == 0.0
