"""The controller tests' charge conversions (importable by the tests, as tests/dem/dem_builders.py is).

The tests' states and bands were first written as charge fillings J; the plant's charge state is the ore
holdup M [kg]. On the default charge (ball loading 0.30, ore at 1900 kg/m^3 stacked above the ball bed,
:class:`millbase.charge.ChargeModel`) ``M = (J - 0.30) x 1900 kg/m^3 x V`` (V = 132.4 m^3 for the
seed-003 mill: 0.01 of filling is 2.515 t), so every filling has one holdup and the numbers are equivalent.
"""
from milltwin.millbase.charge import ChargeModel
from milltwin.millbase.mill import MillDescription
from milltwin.mpc import EconomicSettings, OreSettings

BAND_FILLING = (0.34, 0.46)          # charge filling [-] at the ends of the standard soft band
PENALTY_PER_H_PER_0_01 = 200.0       # currency/h per 0.01 of filling outside the band


def charge_of(table, ore: OreSettings | None = None) -> ChargeModel:
    """The plant's charge model on this table with these ore settings (default: the default charge)."""
    o = ore or OreSettings()
    return ChargeModel.from_table(table.meta, o.ball_filling_fraction, MillDescription.from_meta(table.meta).volume_m3,
                                  o.ore_bulk_density_kg_m3)


def kg_per_filling(table) -> float:
    """Holdup per unit of charge filling [kg]: rho_ore V (stacked reading)."""
    ch = charge_of(table)
    return ch.ore_bulk_density_kg_m3 * ch.mill_volume_m3


def band_economics(table, band=BAND_FILLING, penalty_per_h_per_0_01=PENALTY_PER_H_PER_0_01, **kw) -> EconomicSettings:
    """Economic settings whose soft holdup band is the holdup at the charge fillings ``band`` and whose
    penalty is ``penalty_per_h_per_0_01`` currency/h per 0.01 of filling outside it, as currency/h per tonne:
    divided by the 0.01 x rho_ore V / 1000 tonnes of 0.01 of filling (the linear, exact-penalty part is the
    same; the quadratic part, also per tonne^2, is 2.5 times the old one per (0.01 of filling)^2)."""
    ch = charge_of(table)
    t_per_0_01 = 0.01 * kg_per_filling(table) / 1000.0
    return EconomicSettings(holdup_min_kg=ch.holdup_at_filling(band[0]), holdup_max_kg=ch.holdup_at_filling(band[1]),
                            holdup_penalty_per_h=penalty_per_h_per_0_01 / t_per_0_01, **kw)
