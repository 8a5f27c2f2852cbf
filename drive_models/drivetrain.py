"""Drive train and mill load: inertias from the mill's geometry, gearbox, load torque from power.

* :func:`mill_inertia` — moment of inertia of the mill about its axis: the shell as a thick cylinder,
  the liners as an annulus whose inner radius grows as they wear (liner state ``w``, the fraction of
  wearable liner volume lost, as in docs/nomenclature.md), end walls / trunnions as a given mass at a given radius of
  gyration, and the charge as a circular segment turning rigidly with the shell (an upper bound; the
  cascading charge is not rigid). Polar moment of a circular segment of half-angle ``beta``:
  ``I = rho L [R^4 beta / 2 - (w h^3 / 2 + w^3 h / 6)]``, ``h = R cos beta``, ``w = R sin beta`` (sector
  minus the triangle with its apex on the axis; elementary integration).
* :class:`DriveTrain` — motor + gearbox (ratio, efficiency) + mill on stiff shafts: all inertias referred
  to the motor shaft, ``J_eq = J_motor + J_gear + J_mill / n^2``, and the mill torque reaching the motor
  as ``T_mill / (n eta)`` (a mill is always a load; the efficiency applies in the motoring direction).
  A gearless (ring) motor is ``gear_ratio = 1, gear_efficiency = 1``.
* :class:`MillLoad` — load torque from a power callable ``power(speed_rad_s, filling_fraction)`` [W]
  (the surrogate table's net power) as ``T = P(w_s) / w_s * tanh(w / w_0)``, ``w_s = sqrt(w^2 + w_0^2)``:
  finite at standstill, smooth for stiff integrators and IPOPT, odd near zero so that a resting mill
  is not driven backwards. :class:`MorrellPower` is the empirical fallback (Morrell 1996 via
  :func:`millbase.empirical.morrell_net_power_W`), tabulated for speed so that it can be evaluated in a
  scalar loop and as a CasADi interpolant.

Named set :data:`SEED003_MILL` / :func:`seed003_drivetrain`: the MSHTS 5500 x 6500 SAG mill of seed 003
(shell diameter 5.5 m, length 6.5 m (6.0 m effective for power), lining plates 160 mm, 13.69 rpm at the
rated motor speed 150 rpm, hence gear ratio 150 / 13.69; ball load 275-285 t at 42 % ball loading). Shell
thickness, liner mean thickness, end mass and gearbox efficiency and inertia are assumptions noted there.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from milltwin.millbase.errors import InputError
from ._math import is_symbolic, ns

STEEL_DENSITY_KG_M3 = 7850.0
MANGANESE_STEEL_DENSITY_KG_M3 = 7800.0   # 110G13L (Hadfield) liner steel


def _check(name, value, lo=0.0, hi=None, lo_open=True, hi_open=True, unit=""):
    v = float(value)
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo)
    if hi is not None:
        ok = ok and (v < hi if hi_open else v <= hi)
    if not ok:
        lo_s = "(" if lo_open else "["
        hi_s = "inf)" if hi is None else (f"{hi})" if hi_open else f"{hi}]")
        raise InputError(name, value, f"must be in {lo_s}{lo}, {hi_s}{' ' + unit if unit else ''}")
    return v


def segment_polar_moment_m4(radius_m: float, half_angle_rad: float) -> float:
    """Polar moment of area about the circle's centre of a circular segment, per unit length [m^4].

    Parameters
    ----------
    radius_m : float  Circle radius R [m].
    half_angle_rad : float  Half-angle beta of the segment seen from the centre [rad], in [0, pi].
    """
    R, b = radius_m, half_angle_rad
    h, w = R * math.cos(b), R * math.sin(b)
    return R**4 * b / 2.0 - (w * h**3 / 2.0 + w**3 * h / 6.0)


@dataclass(frozen=True)
class MillGeometry:
    """Masses and geometry of a mill for its inertia.

    ============================== ======= ===================================================
    Parameter                      Unit    Description
    ============================== ======= ===================================================
    shell_inside_diameter_m        m       shell diameter inside the shell plate (without lining)
    length_m                       m       shell length
    shell_thickness_m              m       shell plate thickness
    shell_density_kg_m3            kg/m^3  shell steel density
    liner_thickness_m              m       new liner mean thickness (equivalent uniform annulus)
    liner_density_kg_m3            kg/m^3  liner steel density
    liner_wearable_fraction        -       share of the liner volume that can wear before relining
    ends_mass_kg                   kg      end walls, trunnions and ring gear
    ends_radius_of_gyration_m      m       their radius of gyration
    charge_filling_fraction        -       charge bulk volume / mill volume J
    charge_bulk_density_kg_m3      kg/m^3  charge bulk density (voids included)
    effective_length_m             m       grinding length for the load power
    ============================== ======= ===================================================
    """

    shell_inside_diameter_m: float
    length_m: float
    shell_thickness_m: float
    liner_thickness_m: float
    ends_mass_kg: float
    ends_radius_of_gyration_m: float
    charge_filling_fraction: float
    charge_bulk_density_kg_m3: float
    effective_length_m: float
    shell_density_kg_m3: float = STEEL_DENSITY_KG_M3
    liner_density_kg_m3: float = MANGANESE_STEEL_DENSITY_KG_M3
    liner_wearable_fraction: float = 0.6
    name: str = "mill"
    source: str = ""

    def __post_init__(self):
        _check("shell_inside_diameter_m", self.shell_inside_diameter_m, unit="m")
        _check("length_m", self.length_m, unit="m")
        _check("shell_thickness_m", self.shell_thickness_m, unit="m")
        _check("liner_thickness_m", self.liner_thickness_m, lo_open=False, hi=0.5 * self.shell_inside_diameter_m, unit="m")
        _check("ends_mass_kg", self.ends_mass_kg, lo_open=False, unit="kg")
        _check("ends_radius_of_gyration_m", self.ends_radius_of_gyration_m, lo_open=False, unit="m")
        _check("charge_filling_fraction", self.charge_filling_fraction, lo_open=False, hi=1.0)
        _check("charge_bulk_density_kg_m3", self.charge_bulk_density_kg_m3, lo_open=False, unit="kg/m^3")
        _check("effective_length_m", self.effective_length_m, unit="m")
        _check("shell_density_kg_m3", self.shell_density_kg_m3, unit="kg/m^3")
        _check("liner_density_kg_m3", self.liner_density_kg_m3, unit="kg/m^3")
        _check("liner_wearable_fraction", self.liner_wearable_fraction, lo_open=False, hi=1.0, hi_open=False)

    def liner_inner_radius_m(self, liner_wear_state: float = 0.0) -> float:
        """Inside-liner radius for a liner state w (fraction of wearable liner volume lost) [m]."""
        w = _check("liner_wear_state", liner_wear_state, lo_open=False, hi=1.0, hi_open=False)
        R_s = 0.5 * self.shell_inside_diameter_m
        R_new = R_s - self.liner_thickness_m
        area_new = math.pi * (R_s**2 - R_new**2)
        area = area_new * (1.0 - w * self.liner_wearable_fraction)
        return math.sqrt(R_s**2 - area / math.pi)

    def inside_diameter_m(self, liner_wear_state: float = 0.0) -> float:
        """Inside-liner diameter [m] (grows as the liners wear)."""
        return 2.0 * self.liner_inner_radius_m(liner_wear_state)


@dataclass(frozen=True)
class MillInertia:
    """Breakdown of a mill's moment of inertia about its axis [kg m^2] and masses [kg]."""

    shell_kg_m2: float
    liner_kg_m2: float
    ends_kg_m2: float
    charge_kg_m2: float
    liner_mass_kg: float
    charge_mass_kg: float
    shell_mass_kg: float

    @property
    def total_kg_m2(self) -> float:
        return self.shell_kg_m2 + self.liner_kg_m2 + self.ends_kg_m2 + self.charge_kg_m2


def mill_inertia(g: MillGeometry, liner_wear_state: float = 0.0, filling_fraction: float | None = None) -> MillInertia:
    """Moment of inertia of shell, liners, ends and charge for a liner state and filling.

    Parameters
    ----------
    g : MillGeometry  The mill.
    liner_wear_state : float  Fraction of the wearable liner volume lost w [-], in [0, 1].
    filling_fraction : float or None  Charge filling J [-]; default the geometry's.
    """
    J = g.charge_filling_fraction if filling_fraction is None else _check(
        "filling_fraction", filling_fraction, lo_open=False, hi=1.0)
    R_s = 0.5 * g.shell_inside_diameter_m
    R_o = R_s + g.shell_thickness_m
    L = g.length_m
    m_shell = g.shell_density_kg_m3 * math.pi * (R_o**2 - R_s**2) * L
    I_shell = 0.5 * m_shell * (R_o**2 + R_s**2)
    R_i = g.liner_inner_radius_m(liner_wear_state)
    m_liner = g.liner_density_kg_m3 * math.pi * (R_s**2 - R_i**2) * L
    I_liner = 0.5 * m_liner * (R_s**2 + R_i**2)
    I_ends = g.ends_mass_kg * g.ends_radius_of_gyration_m**2
    from milltwin.millbase.empirical import segment_half_angle_rad

    beta = float(segment_half_angle_rad(J)) if J > 0 else 0.0
    I_charge = g.charge_bulk_density_kg_m3 * L * segment_polar_moment_m4(R_i, beta)
    m_charge = g.charge_bulk_density_kg_m3 * L * J * math.pi * R_i**2
    return MillInertia(I_shell, I_liner, I_ends, I_charge, m_liner, m_charge, m_shell)


@dataclass(frozen=True)
class DriveTrain:
    """Motor-to-mill mechanics on stiff shafts.

    ============================= ======== =======================================================
    Parameter                     Unit     Description
    ============================= ======== =======================================================
    gear_ratio                    -        motor speed / mill speed n (1 for a gearless ring motor)
    gear_efficiency               -        gearbox + ring gear efficiency eta, in (0, 1]
    gear_inertia_kg_m2            kg m^2   gearbox, pinion and couplings, referred to the motor shaft
    mill_inertia_kg_m2            kg m^2   mill (shell, liners, ends, charge) about its axis
    mill_friction_N_m_s           N m s    viscous friction of the mill bearings (mill side)
    ============================= ======== =======================================================
    """

    gear_ratio: float
    gear_efficiency: float
    gear_inertia_kg_m2: float
    mill_inertia_kg_m2: float
    mill_friction_N_m_s: float = 0.0
    name: str = "drivetrain"
    source: str = ""

    def __post_init__(self):
        _check("gear_ratio", self.gear_ratio)
        _check("gear_efficiency", self.gear_efficiency, hi=1.0, hi_open=False)
        _check("gear_inertia_kg_m2", self.gear_inertia_kg_m2, lo_open=False, unit="kg m^2")
        _check("mill_inertia_kg_m2", self.mill_inertia_kg_m2, unit="kg m^2")
        _check("mill_friction_N_m_s", self.mill_friction_N_m_s, lo_open=False, unit="N m s")

    def inertia_at_motor_kg_m2(self, motor_inertia_kg_m2: float) -> float:
        """J_motor + J_gear + J_mill / n^2 [kg m^2]."""
        return motor_inertia_kg_m2 + self.gear_inertia_kg_m2 + self.mill_inertia_kg_m2 / self.gear_ratio**2


def mechanical_rhs(T_e, w_m, T_mill, motor_inertia_kg_m2, motor_friction_N_m_s, d: DriveTrain):
    """d w_m / dt = (T_e - B w_m - (T_mill + B_mill w_mill) / (n eta)) / J_eq [rad/s^2].

    Parameters
    ----------
    T_e : scalar  Motor electromagnetic torque [N m].
    w_m : scalar  Motor speed [rad/s].
    T_mill : scalar  Load torque of the charge at the mill [N m].
    """
    n, eta = d.gear_ratio, d.gear_efficiency
    w_mill = w_m / n
    T_at_motor = (T_mill + d.mill_friction_N_m_s * w_mill) / (n * eta)
    return (T_e - motor_friction_N_m_s * w_m - T_at_motor) / d.inertia_at_motor_kg_m2(motor_inertia_kg_m2)


# ------------------------------------------------------------------------------------------------
# load
# ------------------------------------------------------------------------------------------------
class TabulatedPower:
    """Power ``P(speed_rad_s, filling_fraction)`` [W] by bilinear interpolation of a table.

    Evaluates on Python floats (pure-Python bilinear interpolation, a few microseconds) and on CasADi
    symbols (``casadi.interpolant(..., "linear")`` on the same table, so both agree to rounding).
    Outside the table the end values are held in filling and linearly extrapolated in speed.

    Parameters
    ----------
    speed_grid_rad_s : array (ns,)  Strictly increasing mill speeds [rad/s].
    filling_grid : array (nf,)  Strictly increasing fillings [-] (one value: power independent of filling).
    power_W : array (ns, nf)  Power at the grid points [W].
    """

    def __init__(self, speed_grid_rad_s, filling_grid, power_W, source: str = ""):
        self.speeds = [float(v) for v in np.asarray(speed_grid_rad_s, dtype=float)]
        self.fillings = [float(v) for v in np.atleast_1d(np.asarray(filling_grid, dtype=float))]
        P = np.asarray(power_W, dtype=float).reshape(len(self.speeds), len(self.fillings))
        if np.any(np.diff(self.speeds) <= 0) or np.any(np.diff(self.fillings) <= 0):
            raise InputError("speed_grid_rad_s", speed_grid_rad_s, "grids must be strictly increasing")
        self.table = P
        self._rows = P.tolist()
        self.source = source
        self._ca = None

    def __call__(self, speed_rad_s, filling_fraction):
        if is_symbolic(speed_rad_s, filling_fraction):
            return self._casadi(speed_rad_s, filling_fraction)
        s, f = float(speed_rad_s), float(filling_fraction)
        S, F, T = self.speeds, self.fillings, self._rows
        i = min(max(bisect.bisect_right(S, s) - 1, 0), len(S) - 2)
        a = (s - S[i]) / (S[i + 1] - S[i])
        if len(F) == 1:
            return T[i][0] * (1 - a) + T[i + 1][0] * a
        f = min(max(f, F[0]), F[-1])
        j = min(max(bisect.bisect_right(F, f) - 1, 0), len(F) - 2)
        b = (f - F[j]) / (F[j + 1] - F[j])
        return ((T[i][j] * (1 - b) + T[i][j + 1] * b) * (1 - a)
                + (T[i + 1][j] * (1 - b) + T[i + 1][j + 1] * b) * a)

    def _casadi(self, speed, filling):
        import casadi as ca

        if self._ca is None:
            if len(self.fillings) == 1:
                self._ca = ca.interpolant("P", "linear", [self.speeds], self.table[:, 0].tolist())
            else:
                self._ca = ca.interpolant("P", "linear", [self.speeds, self.fillings],
                                          self.table.ravel(order="F").tolist())
        if len(self.fillings) == 1:
            return self._ca(speed)
        F = self.fillings
        return self._ca(ca.vertcat(speed, ca.fmin(ca.fmax(filling, F[0]), F[-1])))


class MorrellPower(TabulatedPower):
    """Morrell's (1996) net power of the cylindrical section as a function of mill speed and filling.

    The empirical fallback load: :func:`millbase.empirical.morrell_net_power_W` tabulated on a speed grid
    (``n_speed`` points from 1 % to 110 % of critical) and a filling grid (``fillings``), then interpolated
    (:class:`TabulatedPower`). Below 1 % of critical the power is extrapolated linearly to zero speed, and
    where Morrell's charge shape is undefined (low speed at high filling) the torque of the lowest valid
    speed is held.

    Parameters
    ----------
    inside_diameter_m : float  Inside-liner diameter D [m].
    length_m : float  Effective grinding length L [m].
    charge_density_kg_m3 : float  Charge bulk density [kg/m^3].
    fillings : array  Filling grid [-], in (0, 1); default 0.05..0.50 in steps of 0.01.
    n_speed : int  Speed grid points; default 221 (interpolation error below 0.1 % of the power).
    """

    def __init__(self, inside_diameter_m, length_m, charge_density_kg_m3, fillings=None, n_speed: int = 221):
        from milltwin.millbase.empirical import critical_speed_rad_s, morrell_net_power_W

        D = _check("inside_diameter_m", inside_diameter_m, unit="m")
        L = _check("length_m", length_m, unit="m")
        rho = _check("charge_density_kg_m3", charge_density_kg_m3, unit="kg/m^3")
        fillings = np.round(np.arange(0.05, 0.5001, 0.01), 10) if fillings is None else np.asarray(fillings, float)
        w_c = float(critical_speed_rad_s(D))
        phi = np.linspace(0.01, 1.10, n_speed)
        with np.errstate(invalid="ignore"):
            P = np.asarray(morrell_net_power_W(D, L, fillings[None, :], phi[:, None], rho), dtype=float)
        # Morrell's charge-shape relations leave the segment area undefined (NaN) at low speed and high
        # filling; there the torque of the first valid speed is held (power proportional to speed), the
        # static charge-lift torque being nearly independent of speed.
        for j in range(fillings.size):
            ok = np.flatnonzero(np.isfinite(P[:, j]))
            if ok.size == 0:
                raise InputError("fillings", float(fillings[j]), "Morrell's model is undefined at this filling")
            lo, hi = ok[0], ok[-1]
            P[:lo, j] = P[lo, j] * phi[:lo] / phi[lo]
            P[hi + 1:, j] = P[hi, j] * phi[hi + 1:] / phi[hi]
        speeds = np.concatenate([[0.0], phi * w_c])
        P = np.vstack([np.zeros((1, fillings.size)), P])
        self.critical_speed_rad_s = w_c
        self.inside_diameter_m, self.length_m, self.charge_density_kg_m3 = D, L, rho
        super().__init__(speeds, fillings, P, source="Morrell (1996) via millbase.empirical.morrell_net_power_W")


@dataclass(frozen=True)
class MillLoad:
    """Charge torque at the mill from a power callable.

    Parameters
    ----------
    power : callable  ``power(speed_rad_s, filling_fraction) -> W`` (net power of the charge) [W].
    standstill_speed_rad_s : float  w_0 of the regularisation near standstill [rad/s]; default 0.01 rad/s.
    """

    power: Callable
    standstill_speed_rad_s: float = 0.01

    def torque_N_m(self, speed_rad_s, filling_fraction):
        """T = P(w_s, J) / w_s tanh(w / w_0), w_s = sqrt(w^2 + w_0^2) [N m]."""
        M = ns(speed_rad_s, filling_fraction)
        w0 = self.standstill_speed_rad_s
        w_s = M.sqrt(speed_rad_s * speed_rad_s + w0 * w0)
        return self.power(w_s, filling_fraction) / w_s * M.tanh(speed_rad_s / w0)


# ------------------------------------------------------------------------------------------------
# the seed-003 mill
# ------------------------------------------------------------------------------------------------
SEED003_MILL = MillGeometry(
    shell_inside_diameter_m=5.5, length_m=6.5, effective_length_m=6.0,
    # the liner as the DEM case reads seed 003 (scenarios/cases/mshts_5500x6500_slice.toml): the 84 mm base plate
    # (h 160 - l 76 mm) as the annulus, so that the inside diameter is the case's 5.332 m; the 76 mm waves are the
    # lifters, outside this annulus (their 11 t of steel, 2.9 % of the empty-and-charged mill's inertia, are left
    # out of it). Assumptions (not in seed 003): 60 mm shell plate; 60 % of the liner can wear;
    # ends + trunnions + ring gear 120 t at 2.2 m.
    shell_thickness_m=0.06, liner_thickness_m=0.084, liner_wearable_fraction=0.6,
    ends_mass_kg=120e3, ends_radius_of_gyration_m=2.2,
    # 42 % ball loading; ball bed 7800 kg/m^3 steel, porosity 0.4 -> 4680 kg/m^3 (ore in the voids ignored)
    charge_filling_fraction=0.42, charge_bulk_density_kg_m3=4680.0,
    name="seed003_MSHTS_5500x6500",
    source="seed 003 (MSHTS 5500 x 6500 SAG mill: D = 5.5 m, L = 6.5 m (6 m for power), 160 mm 110G13L "
           "lining, 42 % ball loading, 275-285 t balls); shell, liner mean thickness, ends assumed",
)

SEED003_GEAR_RATIO = 150.0 / 13.69
"""Motor rated 150 rpm / mill 13.69 rpm (seed 003's operating speed) [-]."""
SEED003_START_SPEED_RAD_S = 12.74 * 2.0 * math.pi / 60.0
"""12.74 rpm [rad/s]: seed 003's recalculated speed for wave lining 1 (Sec. 4.2.2), where the seed-003 drive's
FMUs and speed-step examples start."""


def seed003_drivetrain(liner_wear_state: float = 0.0, filling_fraction: float | None = None) -> DriveTrain:
    """The seed-003 mill behind a 150/13.69 gear (efficiency 0.98 and gear inertia 2 % of the motor's assumed)."""
    I = mill_inertia(SEED003_MILL, liner_wear_state, filling_fraction)
    return DriveTrain(gear_ratio=SEED003_GEAR_RATIO, gear_efficiency=0.98, gear_inertia_kg_m2=320.0,
                      mill_inertia_kg_m2=I.total_kg_m2, mill_friction_N_m_s=0.0, name="seed003_geared",
                      source=SEED003_MILL.source + "; gear ratio 150 / 13.69; efficiency, gear inertia assumed")


def seed003_load(liner_wear_state: float = 0.0) -> MillLoad:
    """Morrell load of the seed-003 mill at the inside-liner diameter of the given liner state."""
    g = SEED003_MILL
    return MillLoad(MorrellPower(g.inside_diameter_m(liner_wear_state), g.effective_length_m,
                                 g.charge_bulk_density_kg_m3))
