"""The mill's surrogate table as the twin uses it: load, check it belongs to the scenario's mill, and the
operating-point quantities derived from it (SI, full mill length).

Derived quantities (one place, used by the advisory, liner life and reports):

* liner state rate ``dw/dt = k x wear_volume_rate_m3_s / V_wearable`` [1/s] with k the calibrated wear
  scale factor (real wear / table wear; seed 001's time scale-up, seed 003's acceleration factor C) and
  ``V_wearable = liner_wearable_mass_kg / liner_density_kg_m3`` [m^3];
* worn mass fraction (seed 003's relining criterion, by weight) ``w x liner_wearable_mass_kg /
  liner_mass_new_kg`` [-];
* electrical power, throughput and cost by the one economic model of :mod:`millbase.economics` (the
  controller's plant uses the same): ``P_el = P_net / eta_drive``; ``m_dot = P_grinding phi / (E_sp x
  hardness)`` [kg/s] (Morrell 2004; E_sp in kWh/t per tonne of *that* power: the net power, or the useful
  power above breakage energy of seed 003 eqs. 5-6 when the table has it and ``grinding_power`` is "auto"
  or "useful_power_W"), ``phi`` the holdup kinetics when :class:`Economics` gives the charge (ball filling,
  ore bulk density, half-saturation holdup; the holdup at the filling by :class:`millbase.charge.ChargeModel`),
  else 1 (saturated holdup); cost per tonne ``(c_E P_el + c_w
  V_dot_wear) / m_dot`` with ``c_E`` the energy price per joule and ``c_w = reline_cost / (w_reline
  V_wearable)`` [currency/m^3].
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.constants import J_PER_KWH
from milltwin.millbase.charge import ChargeModel
from milltwin.millbase.economics import CostModel, electrical_power_W, throughput_kg_s
from milltwin.millbase.errors import InputError
from milltwin.millbase.mill import MillDescription

REQUIRED_OUTPUTS = (schema.NET_POWER, schema.WEAR_RATE)
_GEOMETRY_RTOL = 1e-2     # 1 %: readings of the liner thickness differ by a few cm in a 5 m mill


def load_table(path, case=None, field: str = "mill.table"):
    """Load a surrogate table and check it is the case's mill (diameter and length within 1 %).

    Parameters
    ----------
    path : path        The ``.npz`` table (dem.surrogate format, checksum verified).
    case : MillCase    The scenario's DEM case, or None to skip the mill check.
    field : str        Scenario field named in errors.
    """
    from milltwin.dem.surrogate import SurrogateTable

    path = Path(path)
    if not path.is_file():
        raise InputError(field, str(path), "file not found")
    try:
        t = SurrogateTable.load(path)
    except InputError as exc:
        raise InputError(field, str(path), exc.allowed) from None
    check_table(t, case, field, str(path))
    return t


def check_table(t, case, field="mill.table", label="table"):
    """Refuse a table without the outputs and mill facts the twin needs (:func:`schema.check_table`), or
    built for another mill."""
    schema.check_table(t, REQUIRED_OUTPUTS, field, label)
    if case is not None:
        for key, want in (("inside_diameter_m", case.inside_diameter_m), ("full_length_m", case.full_length_m)):
            got = float(t.meta[key])
            if abs(got - want) > _GEOMETRY_RTOL * want:
                raise InputError(field, label,
                                 f"was built for another mill ({t.meta.get('case_name', '?')}: {key} = {got:g} m), "
                                 f"not the case '{case.name}' ({key} = {want:g} m)")
    return t


MillFacts = MillDescription
"""The mill facts the twin uses: :class:`millbase.mill.MillDescription` (one description of the mill)."""


def mill_facts(t) -> MillDescription:
    """The mill description of a table's meta."""
    return MillDescription.from_meta(t.meta)


@dataclass(frozen=True)
class Economics:
    """Prices and ore for cost and throughput (see the module docstring). The charge fields (all three or
    none) switch on the holdup kinetics of the controller's plant; without them the holdup is saturated."""
    energy_price_per_kWh: float
    reline_cost: float
    reline_state: float            # w at which the liner is replaced [-]
    drive_efficiency: float
    specific_energy_kWh_t: float
    hardness_factor: float
    grinding_power: str
    ball_filling_fraction: float | None = None       # ball bed volume / mill volume [-]
    ore_bulk_density_kg_m3: float | None = None      # bulk density of the ore part of the charge [kg/m^3]
    ore_half_saturation_kg: float | None = None      # holdup at half the saturated grinding rate [kg]

    def cost_model(self, facts: MillDescription) -> CostModel:
        """The prices as SI rates: the liner worn between relinings is ``reline_state x V_wearable``."""
        return CostModel.from_prices(self.energy_price_per_kWh, self.reline_cost,
                                     self.reline_state * facts.wearable_volume_m3)


def check_speed_band(t, band) -> tuple[float, float]:
    """The speed band (fractions of the table's reference speed: critical, or a vertical mill's rated),
    refused unless it lies on the table's speed axis."""
    lo, hi = band
    name = schema.speed_axis(t.axes)
    ax = t.axes[name]
    if lo < ax[0] - 1e-12 or hi > ax[-1] + 1e-12:
        raise InputError(f"operation.speed_band_{name[len('speed_'):]}", [lo, hi],
                         f"must lie within the table's speed axis [{ax[0]:g}, {ax[-1]:g}]")
    return float(lo), float(hi)


def grinding_output(t, econ: Economics) -> str:
    """The table output that grinds: ``econ.grinding_power``, with "auto" the useful power when the table
    has it, else the net power."""
    mode = econ.grinding_power
    if mode == "auto":
        mode = schema.USEFUL_POWER if schema.USEFUL_POWER in t.outputs else schema.NET_POWER
    return mode


def operating_point(t, facts: MillFacts, econ: Economics, speed_fraction, filling_fraction, liner_state,
                    wear_scale_factor: float = 1.0, hardness_factor=None, extrapolation: str = "raise",
                    charge_factor=1.0, power_bias_W=0.0, holdup_kg=None) -> dict:
    """Everything the advisory and liner life need at (s, J, w), vectorised (numpy broadcasting); s is a
    fraction of the table's reference speed (its speed axis, :func:`millbase.table_schema.speed_axis`).

    A tracked plant (:mod:`twin.tracking`) adds what its estimator knows: ``charge_factor`` k multiplies the
    table's power and wear (the charge-mass factor of an ore holdup in the bed's voids,
    :meth:`millbase.charge.ChargeModel.power_factor`), ``power_bias_W`` is added to the net power drawn (the
    tracked table-against-plant bias: it costs energy and counts against the power limit, but grinds
    nothing, as in the tracker's own model) and ``holdup_kg`` is the holdup of the breakage kinetics.

    Returns a dict of arrays: the speed under the table's speed-axis name, ``net_power_W``, ``electrical_power_W``, ``grinding_power_W``,
    ``useful_power_W`` (NaN where the table has none), ``wear_volume_rate_m3_s`` (scaled by k),
    ``liner_state_rate_1_s``, ``throughput_kg_s``, ``throughput_t_h``, ``energy_cost_rate_per_s``,
    ``liner_cost_rate_per_s``, ``cost_per_t``, ``specific_energy_kWh_t``.
    """
    s, J, w = np.broadcast_arrays(*(np.asarray(v, float) for v in (speed_fraction, filling_fraction, liner_state)))
    ev = lambda name: t.evaluate(name, s, J, w, extrapolation=extrapolation)
    k = np.asarray(charge_factor, float)
    P_table = k * ev(schema.NET_POWER)
    P = P_table + np.asarray(power_bias_W, float)
    wear = wear_scale_factor * k * ev(schema.WEAR_RATE)
    useful = k * ev(schema.USEFUL_POWER) if schema.USEFUL_POWER in t.outputs else np.full_like(P, np.nan)
    mode = grinding_output(t, econ)
    if mode == schema.USEFUL_POWER:
        if schema.USEFUL_POWER not in t.outputs:
            raise InputError("ore.grinding_power", "useful_power_W", f"the table has no useful_power_W ({list(t.outputs)})")
        Pg = useful
    else:
        Pg = P_table
    h = econ.hardness_factor if hardness_factor is None else hardness_factor
    holdup, half = None, 0.0
    if econ.ore_half_saturation_kg is not None:
        ch = ChargeModel.from_table(t.meta, econ.ball_filling_fraction, facts.volume_m3, econ.ore_bulk_density_kg_m3)
        holdup = ch.holdup_at_filling(J) if holdup_kg is None else np.asarray(holdup_kg, float)
        half = econ.ore_half_saturation_kg
    m_dot = throughput_kg_s(np.maximum(Pg, 0.0), econ.specific_energy_kWh_t, np.asarray(h), holdup, half)
    p_el = electrical_power_W(P, econ.drive_efficiency)
    cm = econ.cost_model(facts)
    energy_rate = cm.energy_cost_rate(p_el)
    dwdt = wear / facts.wearable_volume_m3
    liner_rate = cm.liner_cost_rate(wear)
    cost = cm.cost_per_t(p_el, wear, m_dot)
    with np.errstate(divide="ignore", invalid="ignore"):
        spec = np.where(m_dot > 0, p_el / J_PER_KWH / (m_dot / 1000.0), np.inf)
    return {schema.speed_axis(t.axes): s, "filling_fraction": J, "liner_state": w,
            "net_power_W": P, "electrical_power_W": p_el, "grinding_power_W": Pg, "useful_power_W": useful,
            "wear_volume_rate_m3_s": wear, "liner_state_rate_1_s": dwdt, "throughput_kg_s": m_dot,
            "throughput_t_h": m_dot * 3.6, "energy_cost_rate_per_s": energy_rate,
            "liner_cost_rate_per_s": liner_rate, "cost_per_t": cost, "specific_energy_kWh_t": spec}


def charge_rows(t, facts: MillFacts, filling_fraction: float, ball_loading: float | None = None,
                ore_bulk_density_kg_m3: float | None = None) -> list[tuple[str, float]]:
    """The charge at the table's filling ``filling_fraction`` as an operator reads it: the ball loading and
    the charge filling, each with its meaning, and the ore holdup where the table's reading gives it
    (:class:`millbase.charge.ChargeModel`). On a stacked table the ball loading is known only when the
    scenario gives it (``ball_loading``)."""
    J = float(filling_fraction)
    ch = ChargeModel.from_table(t.meta, J if ball_loading is None else float(ball_loading), facts.volume_m3,
                                1900.0 if ore_bulk_density_kg_m3 is None else float(ore_bulk_density_kg_m3))
    if ch.reading == "voids":                 # the table's axis is the ball loading: J itself
        return [("ball loading: bulk volume of the ball bed / mill volume", J),
                ("charge filling: bulk volume of balls and ore / mill volume (the ore sits in the bed's voids)", J),
                ("ore holdup in the voids [t] (the table's DEM charge)", ch.holdup_at_filling(J) / 1000.0)]
    rows = [("charge filling J: bulk volume of balls and ore / mill volume (the ore above the ball bed)", J)]
    if ball_loading is not None:
        rows.append(("ball loading: bulk volume of the ball bed / mill volume", float(ball_loading)))
        if ore_bulk_density_kg_m3 is not None:
            rows.append(("ore holdup [t]", ch.holdup_at_filling(J) / 1000.0))
    return rows
