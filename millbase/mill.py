"""The mill description: the facts of one mill that the twin, the controller and the tables share (SI).

A :class:`MillDescription` is made once per mill: by the DEM sweep from its case (``dem.sweep.mill_meta``
writes it into the table's meta), and by every reader from a table's meta (:meth:`MillDescription.from_meta`).
Its derived quantities (internal volume, wearable liner volume, worn mass fraction) are computed here only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import GRAVITY_M_S2


def critical_speed_rad_s(inside_diameter_m: float) -> float:
    """Critical speed sqrt(2 g / D) [rad/s] of a mill of inside diameter D [m] (balls of zero size)."""
    return math.sqrt(2.0 * GRAVITY_M_S2 / inside_diameter_m)


@dataclass(frozen=True)
class MillDescription:
    """One mill's facts.

    ========================== ======= =========================================================
    Field                      Unit    Description
    ========================== ======= =========================================================
    inside_diameter_m          m       inside diameter over the new liner
    full_length_m              m       effective grinding length
    critical_speed_rad_s       rad/s   sqrt(2 g / D)
    liner_mass_new_kg          kg      mass of the new liner
    liner_wearable_mass_kg     kg      liner mass worn away between w = 0 and w = 1
    liner_density_kg_m3        kg/m^3  liner steel density
    case_name                  -       the DEM case (or named mill) it describes
    charge_density_kg_m3       kg/m^3  bulk density of the ball and rock charge (None: not known)
    mill_empty_mass_kg         kg      shell, ends, trunnions and ring gear (0: not known)
    rated_speed_rad_s          rad/s   a vertical stirred mill's rated agitator speed (0: a
                                       tumbling mill; its critical speed is then NaN)
    ========================== ======= =========================================================

    The twin's speeds are fractions of :attr:`reference_speed_rad_s`: the critical speed of a tumbling
    mill, the rated agitator speed of a vertical one (:data:`millbase.table_schema.SPEED_REFERENCE`).
    """
    inside_diameter_m: float
    full_length_m: float
    critical_speed_rad_s: float
    liner_mass_new_kg: float
    liner_wearable_mass_kg: float
    liner_density_kg_m3: float
    case_name: str = ""
    charge_density_kg_m3: float | None = None
    mill_empty_mass_kg: float = 0.0
    rated_speed_rad_s: float = 0.0

    @property
    def speed_axis(self) -> str:
        """The table axis of this mill's speed (``speed_fraction_critical`` or ``speed_fraction_rated``)."""
        from .table_schema import SPEED, SPEED_RATED

        return SPEED_RATED if self.rated_speed_rad_s > 0 else SPEED

    @property
    def reference_speed_rad_s(self) -> float:
        """The speed the twin's speed fractions are of [rad/s]: rated (vertical) or critical (tumbling)."""
        return self.rated_speed_rad_s if self.rated_speed_rad_s > 0 else self.critical_speed_rad_s

    @property
    def speed_reference(self) -> str:
        """How an operator reads a speed fraction of this mill: "critical" or "rated" (as in "% of ...")."""
        from .table_schema import SPEED_REFERENCE

        return SPEED_REFERENCE[self.speed_axis][1]

    def rpm(self, speed_fraction):
        """Speed fraction(s) -> rev/min."""
        return np.asarray(speed_fraction) * self.reference_speed_rad_s * 60.0 / (2.0 * math.pi)

    @property
    def volume_m3(self) -> float:
        """Mill internal volume pi D^2 / 4 x full length [m^3]."""
        D = self.inside_diameter_m
        return math.pi * D * D / 4.0 * self.full_length_m

    @property
    def wearable_volume_m3(self) -> float:
        """Liner volume worn away between w = 0 and w = 1 [m^3]."""
        return self.liner_wearable_mass_kg / self.liner_density_kg_m3

    def worn_mass_fraction(self, w):
        """Liner mass lost / new liner mass at liner state w [-] (seed 003's 'by weight')."""
        return np.asarray(w) * self.liner_wearable_mass_kg / self.liner_mass_new_kg

    def state_at_worn_mass_fraction(self, f: float) -> float:
        """Liner state w at which the worn mass fraction reaches ``f``."""
        return f * self.liner_mass_new_kg / self.liner_wearable_mass_kg

    @classmethod
    def from_meta(cls, meta: dict) -> "MillDescription":
        """From a table's meta (checked by :func:`millbase.table_schema.check_table`)."""
        rho = meta.get("charge_density_kg_m3")
        return cls(float(meta["inside_diameter_m"]), float(meta["full_length_m"]),
                   float(meta.get("critical_speed_rad_s", math.nan)), float(meta["liner_mass_new_kg"]),
                   float(meta["liner_wearable_mass_kg"]), float(meta["liner_density_kg_m3"]),
                   str(meta.get("case_name", "")), None if rho is None else float(rho),
                   float(meta.get("mill_empty_mass_kg", 0.0)), float(meta.get("rated_speed_rad_s", 0.0)))

    def meta(self) -> dict:
        """The description as table meta (names of :data:`millbase.table_schema.META`)."""
        m = {"case_name": self.case_name, "inside_diameter_m": self.inside_diameter_m,
             "full_length_m": self.full_length_m,
             "mill_internal_volume_m3": self.volume_m3, "liner_density_kg_m3": self.liner_density_kg_m3,
             "liner_mass_new_kg": self.liner_mass_new_kg, "liner_wearable_mass_kg": self.liner_wearable_mass_kg}
        if self.rated_speed_rad_s > 0:
            m.update(rated_speed_rad_s=self.rated_speed_rad_s, mill_type="vertical")
        else:
            m["critical_speed_rad_s"] = self.critical_speed_rad_s
        if self.charge_density_kg_m3 is not None:
            m["charge_density_kg_m3"] = self.charge_density_kg_m3
        if self.mill_empty_mass_kg:
            m["mill_empty_mass_kg"] = self.mill_empty_mass_kg
        return m
