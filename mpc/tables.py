"""Surrogate tables for the controller: physically shaped analytic tables of the seed-003 mill built with
:func:`dem.surrogate.mill_table_from_function` (the controller takes any mill table).

The DEM-built tables are shipped in ``scenarios/tables/*.npz`` and are what the twin's scenarios run on.
The controller's tests and benchmarks, and any stand-in where no DEM table is at hand, run on
:func:`analytic_mill_table`, an ANALYTIC model of the MSHTS 5500 x 6500 SAG mill of
seed 003 (not DEM results). Its shape, output by output (``s`` speed fraction of critical, ``J`` filling,
``w`` liner state):

* ``net_power_W`` — Morrell's (1996) C-model net power (:func:`millbase.empirical.morrell_net_power_W`) at the
  inside-liner diameter ``D(w)`` (liners thin as they wear, :class:`drive_models.drivetrain.MillGeometry`),
  times ``(1 - lift_loss w)``: worn lifters lift the charge less (seed 003 sec. 1, seed 001: power drops
  as the liner wears). Same Morrell model as the drive FMU's built-in load, so the two agree at w = 0.
* ``useful_power_W`` — the share of the net power delivered in collisions above the nominal breakage
  energy E_m (seed 003 eqs. 5-6 and fig. 7: the "useful" zone of the energy spectrum):
  ``eta_u(s, w) = eta_max exp(-((s - s_peak(w)) / s_width)^2)``, ``s_peak(w) = s_peak0 + peak_shift_per_w w``:
  the drop height h of eq. 5 grows with speed until the charge is thrown past the toe onto the liner, and
  worn (lower) lifters need a higher speed for the same lift. This shape is an assumption standing in for
  the DEM spectra.
* ``wear_volume_rate_m3_s`` — whole-liner wear rate rising with speed (Archard: rate proportional to
  shear power, seed 003 eq. 2, with a ``(s / s_ref)^2`` impact share rising with speed) and with wear,
  calibrated so that a new liner lasts ``liner_life_h`` at the reference point (seed 003 sec. 4.2: 9811-14049 h).
* ``torque_N_m`` = net power / mill speed.

``perturbed`` versions (power scale, useful-power peak shift, wear scale) give the plant/model mismatch of
the stress tests.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass

import numpy as np

from milltwin.dem.surrogate import STANDARD_AXES, SurrogateTable, mill_table_from_function  # noqa: F401  (re-exported)
from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError
from milltwin.millbase.mill import MillDescription


@dataclass(frozen=True)
class AnalyticMill:
    """Parameters of the analytic seed-003 mill table (see the module docstring for each term).

    ============================ ======== ==========================================================
    Parameter                    Unit     Description
    ============================ ======== ==========================================================
    lift_loss                    -        share of net power lost at a worn-out liner (w = 1)
    useful_share_max             -        eta_max, largest share of net power above breakage energy
    useful_peak_speed            -        s_peak0, speed fraction of critical of that largest share (new liner)
    useful_peak_shift_per_w      -        d s_peak / d w
    useful_width                 -        s_width of the Gaussian share
    wear_speed_exponent          -        wear rate ~ P_net (s / s_ref)^n
    wear_liner_factor            -        wear rate x (1 + factor w) as lifters flatten
    liner_life_h                 h        life of a new liner at s_ref, J_ref (seed 003: 9811-14049 h)
    reference_speed              -        s_ref of the calibration
    reference_filling            -        J_ref of the calibration
    power_scale                  -        multiplies the net power (plant/model mismatch)
    wear_scale                   -        multiplies the wear rate (plant/model mismatch)
    ============================ ======== ==========================================================
    """

    lift_loss: float = 0.15
    useful_share_max: float = 0.55
    useful_peak_speed: float = 0.68
    useful_peak_shift_per_w: float = 0.08
    useful_width: float = 0.25
    wear_speed_exponent: float = 2.0
    wear_liner_factor: float = 0.3
    liner_life_h: float = 12000.0
    reference_speed: float = 0.75
    reference_filling: float = 0.40
    power_scale: float = 1.0
    wear_scale: float = 1.0


def seed003_mill_facts() -> dict:
    """Mill description (:class:`millbase.mill.MillDescription`, as table meta) of the seed-003 MSHTS
    5500 x 6500 mill (``drive_models.drivetrain.SEED003_MILL``)."""
    from milltwin.millbase.empirical import critical_speed_rad_s
    from milltwin.drive_models.drivetrain import SEED003_MILL, mill_inertia

    g = SEED003_MILL
    D = g.inside_diameter_m(0.0)
    I0 = mill_inertia(g, 0.0, 0.0)
    mill = MillDescription(D, g.effective_length_m, float(critical_speed_rad_s(D)), I0.liner_mass_kg,
                           g.liner_wearable_fraction * I0.liner_mass_kg, g.liner_density_kg_m3, "mshts_5500x6500",
                           charge_density_kg_m3=g.charge_bulk_density_kg_m3,
                           # shell plate + end walls, trunnions, ring gear (no liner, no charge) [kg]
                           mill_empty_mass_kg=I0.shell_mass_kg + g.ends_mass_kg)
    return {**mill.meta(), "shell_length_m": g.length_m, "liner_wearable_fraction": g.liner_wearable_fraction}


def analytic_mill_table(params: AnalyticMill | None = None, *, speed_grid=None, filling_grid=None,
                        liner_grid=None):
    """The analytic seed-003 mill as a surrogate table (``SurrogateTable.from_function``).

    Parameters
    ----------
    params : AnalyticMill or None  Shape parameters (default :class:`AnalyticMill`).
    speed_grid, filling_grid, liner_grid : arrays or None  Axes; defaults 0.50..1.00 step 0.025,
        0.20..0.54 step 0.02 (Morrell's charge shape is undefined at 50 % of critical above J = 0.55), 0..1 step 0.25.
    """
    from milltwin.millbase.empirical import critical_speed_rad_s, morrell_net_power_W

    p = params or AnalyticMill()
    facts = seed003_mill_facts()
    from milltwin.drive_models.drivetrain import SEED003_MILL

    R_s = 0.5 * SEED003_MILL.shell_inside_diameter_m
    R_new = R_s - SEED003_MILL.liner_thickness_m
    wf = SEED003_MILL.liner_wearable_fraction
    D0, L, rho = facts["inside_diameter_m"], facts["full_length_m"], facts["charge_density_kg_m3"]
    wc0 = facts["critical_speed_rad_s"]

    def diameter(w):
        area = math.pi * (R_s**2 - R_new**2) * (1.0 - w * wf)
        return 2.0 * np.sqrt(R_s**2 - area / math.pi)

    def net_power(s, J, w):
        D = diameter(w)
        phi = s * wc0 / np.asarray(critical_speed_rad_s(D))    # fraction of the worn mill's own critical speed
        with np.errstate(invalid="ignore"):
            P = np.asarray(morrell_net_power_W(D, L, J, phi, rho), dtype=float)
        if not np.all(np.isfinite(P)):
            raise InputError("filling_grid", "low speed at high filling", "Morrell's charge shape is undefined there")
        return p.power_scale * P * (1.0 - p.lift_loss * w)

    def useful_share(s, w):
        peak = p.useful_peak_speed + p.useful_peak_shift_per_w * w
        return p.useful_share_max * np.exp(-((s - peak) / p.useful_width) ** 2)

    wear_volume_m3 = facts["liner_wearable_mass_kg"] / facts["liner_density_kg_m3"]
    P_ref = float(net_power(np.array(p.reference_speed), np.array(p.reference_filling), np.array(0.0)))
    k_wear = wear_volume_m3 / (p.liner_life_h * 3600.0) / P_ref        # [m^3/J] at the reference point

    def wear(s, J, w):
        return (p.wear_scale * k_wear * net_power(s, J, w) / p.power_scale * (s / p.reference_speed) ** p.wear_speed_exponent
                * (1.0 + p.wear_liner_factor * w))

    axes = {
        schema.SPEED: np.round(np.arange(0.50, 1.0001, 0.025), 10) if speed_grid is None else speed_grid,
        schema.FILLING: np.round(np.arange(0.20, 0.5401, 0.02), 10) if filling_grid is None else filling_grid,
        schema.LINER_STATE: np.linspace(0.0, 1.0, 5) if liner_grid is None else liner_grid,
    }
    functions = {
        schema.NET_POWER: net_power,
        schema.USEFUL_POWER: lambda s, J, w: net_power(s, J, w) * useful_share(s, w),
        schema.WEAR_RATE: wear,
        schema.TORQUE: lambda s, J, w: net_power(s, J, w) / (s * wc0),
    }
    blob = json.dumps(asdict(p), sort_keys=True).encode()
    meta = dict(facts, case_name="analytic_seed003_mshts_5500x6500",
                case_hash=hashlib.sha256(blob).hexdigest()[:16],
                source="ANALYTIC table (not DEM): Morrell (1996) net power of the seed-003 mill, assumed "
                       "useful-power share and speed-rising wear calibrated to a liner life; mpc.tables",
                analytic_params=asdict(p))
    return mill_table_from_function(axes, functions, meta)
