"""Liner wear laws as small pure functions in SI units, and the liner steels of seed 003.

Three wear laws turn what a contact does to the liner into a worn volume [m^3]:

* Archard on shear work (seeds 001 eq. 1, 002, 003 eqs. 1-2): dV = K dW_t, K in m^3/J.
* Finnie impact wear (seed 000 eqs. 5-8): W = c m v^2 f(alpha) / (p phi K) for one impact, with the
  rate form w = 2 c (v.r) |F| f(alpha) / (p phi K) integrated over the approach phase of a contact.
* The shear-impact-energy model with coarse-grain scaling (seed 004 section 2.2):
  W_cg = E_shear,cg / (4 l p).

Plastic flow pressure p of steel is 1.5 times its Vickers hardness (seeds 000 and 004), with
1 HV = 1 kgf/mm^2 = 9.80665e6 Pa.

Acceleration (seed 003 section 3.3.1, seed 001 section 3.6): a short simulation stands for a long
operating period when the wear factor is multiplied by an acceleration factor C,
K_sim = C K_real, so that t_operating = C t_simulated (seed 003: 60 s of simulation for one year,
C = 5.3e5, the number of minutes in a year). Liner life from a simulated loss: t_ot = V / dV times the
operating period the simulation stands for (seed 003 section 4.2.2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from milltwin.millbase.errors import InputError

#: Pascals per Vickers hardness number: 1 HV = 1 kgf/mm^2 = 9.80665 N / 1e-6 m^2.
PA_PER_HV = 9.80665e6
#: Pascals per Brinell hardness number (the same kgf/mm^2 unit).
PA_PER_HB = 9.80665e6
#: Seconds in a (365-day) year, the operating period of seed 003.
SECONDS_PER_YEAR = 365.0 * 24.0 * 3600.0

#: Finnie constants. c and phi from seed 000 section 2.2 ("According to Finnie experiment, c is 0.5,
#: phi is 2"); seed 000 gives no value for K (normal / tangential force ratio): K = 2 is Finnie's own
#: (Finnie 1960, Wear 3, 87-103), not printed in the seed.
FINNIE_PARAMETERS = {"c": 0.5, "phi": 2.0, "K": 2.0, "source": "seed 000 sec. 2.2 (c, phi); Finnie 1960 (K)"}

#: Ratio of plastic flow pressure to Vickers hardness for steel (seed 000 sec. 2.2, seed 004 sec. 2.2).
STEEL_FLOW_PRESSURE_PER_HV = 1.5


def _positive(field, value, strict=True):
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (strict and v == 0.0):
        raise InputError(field, value, "a finite number > 0" if strict else "a finite number >= 0")
    return v


# --------------------------------------------------------------------------------------- Archard
def archard_volume_m3(shear_work_J, k_m3_per_J):
    """Worn volume of the Archard law on shear work (seed 001 eq. 1 A dh = K dw; seed 003 eq. 2
    dV = K dE_t; seed 002 dV = C dW_t).

    Parameters
    ----------
    shear_work_J : float or array   Frictional (shear) work done on the liner surface [J], >= 0.
    k_m3_per_J : float              Wear factor K [m^3/J] (e.g. 1e-6 in seed 001, 3e-6 in seed 002).

    Returns
    -------
    Worn volume [m^3], the same shape as shear_work_J.
    """
    return shear_work_J * _positive("k_m3_per_J", k_m3_per_J, strict=False)


def archard_depth_m(shear_work_J, k_m3_per_J, area_m2):
    """Worn depth dh = K dw / A of seed 001 eq. 1 over a boundary element of area A.

    Parameters
    ----------
    shear_work_J : float or array   Shear work on the element [J].
    k_m3_per_J : float              Wear factor K [m^3/J].
    area_m2 : float or array        Surface area of the element [m^2] (2D slice: segment length x slice length).
    """
    return archard_volume_m3(shear_work_J, k_m3_per_J) / area_m2


# ---------------------------------------------------------------------------------------- Finnie
def plastic_flow_pressure_Pa(vickers_hardness_HV, ratio=STEEL_FLOW_PRESSURE_PER_HV):
    """Plastic flow pressure p = ratio x HV, converted to Pa with 1 HV = 9.80665e6 Pa (seed 000 sec. 2.2:
    p is 1 to 5 times the Vickers hardness, about 1.5 for steel and 4.2 for aluminium; seed 004 sec. 2.2).

    Parameters
    ----------
    vickers_hardness_HV : float     Vickers hardness [HV = kgf/mm^2].
    ratio : float                   p / HV [-], 1.5 for steel.

    Returns
    -------
    p [Pa].
    """
    return _positive("ratio", ratio) * _positive("vickers_hardness_HV", vickers_hardness_HV) * PA_PER_HV


def finnie_angle_function(impact_angle_rad, force_ratio_K=FINNIE_PARAMETERS["K"]):
    """Finnie's angle function f(alpha) (seed 000 eq. 6).

    f = sin(2 alpha) - (6/K) sin^2(alpha)   for tan(alpha) <= K/6,
    f = (K/6) cos^2(alpha)                  for tan(alpha) >  K/6.
    The two branches meet continuously at tan(alpha) = K/6; f is largest at alpha* = atan(K/3) / 2
    (see finnie_peak_angle_rad) and is zero at normal incidence (alpha = pi/2).

    Parameters
    ----------
    impact_angle_rad : float or array   Angle of incidence alpha between the particle velocity and the
                                        liner surface [rad], 0 (grazing) to pi/2 (normal).
    force_ratio_K : float               K, ratio of normal to tangential force during the cut [-].

    Returns
    -------
    f(alpha) [-].
    """
    import numpy as np

    K = _positive("force_ratio_K", force_ratio_K)
    a = np.asarray(impact_angle_rad, dtype=float)
    shallow = np.tan(np.minimum(a, 0.5 * math.pi)) <= K / 6.0
    f = np.where(shallow, np.sin(2.0 * a) - (6.0 / K) * np.sin(a) ** 2, (K / 6.0) * np.cos(a) ** 2)
    return float(f) if f.ndim == 0 else f


def finnie_peak_angle_rad(force_ratio_K=FINNIE_PARAMETERS["K"]):
    """Angle of incidence of maximum Finnie wear [rad]: d/d(alpha) [sin 2a - (6/K) sin^2 a] = 0 gives
    tan(2 alpha*) = K/3, alpha* = atan(K/3) / 2, which lies on the shallow branch of seed 000 eq. 6 for
    every K > 0 (16.85 deg for K = 2).

    Parameters
    ----------
    force_ratio_K : float   K [-].
    """
    return 0.5 * math.atan(_positive("force_ratio_K", force_ratio_K) / 3.0)


def finnie_volume_m3(mass_kg, impact_speed_m_s, impact_angle_rad, plastic_flow_pressure_Pa,
                     c=FINNIE_PARAMETERS["c"], phi=FINNIE_PARAMETERS["phi"], force_ratio_K=FINNIE_PARAMETERS["K"]):
    """Volume worn by one impact, Finnie's law (seed 000 eqs. 5-6): W = c m v^2 f(alpha) / (p phi K).

    With c = 0.5, phi = K = 2 this is W = (m v^2 / 2) f(alpha) / (4 p): the kinetic energy times f over
    4 p, the same 4 p as the shear-impact-energy model (shear_impact_energy_volume_m3 with l = 1).

    Parameters
    ----------
    mass_kg : float or array             Particle mass m [kg].
    impact_speed_m_s : float or array    Particle speed v relative to the liner at impact [m/s].
    impact_angle_rad : float or array    Angle of incidence alpha from the surface [rad].
    plastic_flow_pressure_Pa : float     Plastic flow pressure p of the liner [Pa] (plastic_flow_pressure_Pa()).
    c : float                            Fraction of particles cutting in the idealised way [-] (0.5).
    phi : float                          Ratio of contact depth to depth of cut, Finnie's psi [-] (2).
    force_ratio_K : float                Ratio of normal to tangential force K [-] (2, Finnie).

    Returns
    -------
    Worn volume W [m^3].
    """
    p = _positive("plastic_flow_pressure_Pa", plastic_flow_pressure_Pa)
    c = _positive("c", c)
    phi = _positive("phi", phi)
    f = finnie_angle_function(impact_angle_rad, force_ratio_K)
    return c * mass_kg * impact_speed_m_s ** 2 * f / (p * phi * force_ratio_K)


def finnie_wear_rate_m3_s(approach_speed_m_s, contact_force_N, impact_angle_rad, plastic_flow_pressure_Pa,
                          c=FINNIE_PARAMETERS["c"], phi=FINNIE_PARAMETERS["phi"],
                          force_ratio_K=FINNIE_PARAMETERS["K"]):
    """Finnie wear rate during a contact (seed 000 eq. 7): w = 2 c (v.r) |F| f(alpha) / (p phi K) while
    v.r >= 0 (approach phase), 0 otherwise. Its integral over the contact is the impact's volume
    (seed 000 eq. 8, W = integral_0^tp w dt), accumulated by the caller.

    Note: integrating eq. 7 over the approach of an undamped contact gives c m (v.r)^2 f / (p phi K), i.e.
    eq. 5 with the normal approach speed v.r = v sin(alpha) in place of v (a factor sin^2 alpha); seed 000
    does not discuss the difference.

    Parameters
    ----------
    approach_speed_m_s : float or array  v.r, particle velocity along the unit vector from its centre to
                                         the contact point [m/s]; positive while approaching.
    contact_force_N : float or array     Magnitude of the contact force |F| [N].
    impact_angle_rad : float or array    Angle of incidence alpha from the surface [rad].
    plastic_flow_pressure_Pa : float     p [Pa].
    c, phi, force_ratio_K : float        As in finnie_volume_m3 [-].

    Returns
    -------
    Wear rate w [m^3/s].
    """
    import numpy as np

    p = _positive("plastic_flow_pressure_Pa", plastic_flow_pressure_Pa)
    f = finnie_angle_function(impact_angle_rad, force_ratio_K)
    vr = np.asarray(approach_speed_m_s, dtype=float)
    w = np.where(vr >= 0.0, 2.0 * c * vr * np.asarray(contact_force_N, float) * f / (p * phi * force_ratio_K), 0.0)
    return float(w) if w.ndim == 0 else w


# ---------------------------------------------------------------- shear impact energy (coarse grain)
def shear_impact_energy_volume_m3(shear_energy_J, coarse_grain_ratio, plastic_flow_pressure_Pa):
    """Volume removed by the coarse-grain shear-impact-energy model (seed 004 section 2.2):
    W_cg = E_shear,cg / (4 l p).

    With l = 1 (original particles) it reduces to the particle-level SIEM W = E_shear / (4 p); for a
    coarse-grain run the volume falls as 1/l at a given shear impact energy (seed 004 uses l = 3).

    Parameters
    ----------
    shear_energy_J : float or array    Shear impact energy on the surface from the (coarse-grain)
                                       particles, E_shear,cg [J].
    coarse_grain_ratio : float         l, coarse-grain particle diameter / original diameter [-], >= 1.
    plastic_flow_pressure_Pa : float   p [Pa], 1.5 HV for the liners of seed 004.

    Returns
    -------
    W_cg [m^3].
    """
    l = float(coarse_grain_ratio)
    if not math.isfinite(l) or l < 1.0:
        raise InputError("coarse_grain_ratio", coarse_grain_ratio, "a finite number >= 1")
    return shear_energy_J / (4.0 * l * _positive("plastic_flow_pressure_Pa", plastic_flow_pressure_Pa))


# ------------------------------------------------------------------------- acceleration / scale-up
def acceleration_factor(simulated_time_s, operating_time_s):
    """Acceleration factor C = t_operating / t_simulated [-] (seed 003 sec. 3.3.1: 60 s of simulation for
    one year of operation, C = 5.3e5; seed 001 sec. 3.6 fits the same ratio as hours per simulated second).

    Parameters
    ----------
    simulated_time_s : float   Simulated (measured) time [s].
    operating_time_s : float   Operating time it stands for [s].
    """
    return _positive("operating_time_s", operating_time_s) / _positive("simulated_time_s", simulated_time_s)


def operating_time_s(simulated_time_s, acceleration_factor_C):
    """Operating time a simulation stands for, t_operating = C t_simulated [s] (seed 003 sec. 3.3.1).

    Parameters
    ----------
    simulated_time_s : float or array   Simulated time [s].
    acceleration_factor_C : float       C [-].
    """
    return _positive("acceleration_factor_C", acceleration_factor_C) * simulated_time_s


def accelerated_wear_factor_m3_per_J(k_m3_per_J, acceleration_factor_C):
    """Wear factor to use in the simulation, K_sim = C K_real [m^3/J] (seed 003 eq. 2 with K = C / H), so
    that the volume worn in t_simulated equals the real volume worn in C t_simulated.

    Parameters
    ----------
    k_m3_per_J : float             Real wear factor [m^3/J].
    acceleration_factor_C : float  C [-].
    """
    return _positive("acceleration_factor_C", acceleration_factor_C) * _positive("k_m3_per_J", k_m3_per_J)


def liner_life_s(liner_volume_m3, worn_volume_m3, represented_time_s):
    """Liner life from a simulated loss, t_ot = V / dV x the operating time the simulation stands for [s]
    (seed 003 sec. 4.2.2: liner type 3, V = 0.092 m^3, dV = 0.082 m^3 over one year, lasts 1.12 years =
    9811 h).

    Parameters
    ----------
    liner_volume_m3 : float      Wearable liner volume V [m^3].
    worn_volume_m3 : float       Volume lost dV over the simulated period [m^3], > 0.
    represented_time_s : float   Operating time the simulated period stands for [s] (C t_simulated).
    """
    return (_positive("liner_volume_m3", liner_volume_m3) / _positive("worn_volume_m3", worn_volume_m3)
            * _positive("represented_time_s", represented_time_s))


# ------------------------------------------------------------------------------- liner steels
@dataclass(frozen=True)
class LinerSteel:
    """One liner material of seed 003 (Bolobov et al. laboratory wear tests and the Rocky DEM runs).

    Attributes
    ----------
    name : str                               Steel grade as printed in seed 003 Table 3 (Russian GOST grades).
    brinell_hardness_HB : float              Hardness [HB = kgf/mm^2], Table 3.
    wear_rate_g_per_min : float              V_i, laboratory mass loss rate [g/min], Table 3.
    wear_resistance_min_per_g : float        I_i = 1 / V_i [min/g], Table 3.
    relative_wear_resistance : float         epsilon, I_i relative to steel 25L [-], Table 3.
    table5_name : str | None                 Name of the same steel in Table 5 (matched by V_i).
    table5_hardness_HB : float | None        Hardness printed in Table 5 [HB].
    simulation_wear_factor_m3_per_J : float | None
        K of Table 5 [m^3/J]: the accelerated (C = 5.3e5) Rocky DEM wear parameter for a 60 s run standing
        for one year; the paper prints it without a unit, m^3/J follows from its eq. 2 dV = K dE_t.
    table5_energy_J : float | None           E_t of Table 5, shear work to wear the liner in one year [J].
    simulated_wear_rate_g_per_min : float | None   V_m of Table 5 [g/min].
    """

    name: str
    brinell_hardness_HB: float
    wear_rate_g_per_min: float
    wear_resistance_min_per_g: float
    relative_wear_resistance: float
    table5_name: str | None = None
    table5_hardness_HB: float | None = None
    simulation_wear_factor_m3_per_J: float | None = None
    table5_energy_J: float | None = None
    simulated_wear_rate_g_per_min: float | None = None
    source: str = "seed 003 (Materials 2024, MSHTS 5500 x 6500) Table 3"


def _steel(name, v, i, eps, hb, **t5):
    src = "seed 003 Table 3" + (" and Table 5" if t5 else "")
    return name, LinerSteel(name, hb, v, i, eps, source=src, **t5)


#: The 14 steels and cast irons of seed 003 Table 3 in its order (increasing wear resistance), with
#: the three rows of Table 5 attached where V_i matches (Table 5 spells N450 as H450 and 45 as 45L).
LINER_STEELS = dict([
    _steel("25L", 0.53, 1.90, 1.0, 186.8),
    _steel("BCH35", 0.48, 2.08, 1.1, 159.1),
    _steel("45", 0.46, 2.19, 1.2, 216.1, table5_name="45L", table5_hardness_HB=200.0,
           simulation_wear_factor_m3_per_J=1e-6, table5_energy_J=174.00e6, simulated_wear_rate_g_per_min=0.84),
    _steel("SCH21", 0.40, 2.49, 1.3, 218.6),
    _steel("65G", 0.36, 2.76, 1.5, 232.4),
    _steel("45z", 0.31, 3.26, 1.7, 441.3),
    _steel("M400", 0.31, 3.27, 1.7, 397.0),
    _steel("U8", 0.30, 3.28, 1.7, 233.8),
    _steel("N450", 0.27, 3.76, 2.0, 455.4, table5_name="H450", table5_hardness_HB=450.0,
           simulation_wear_factor_m3_per_J=7e-6, table5_energy_J=391.50e6, simulated_wear_rate_g_per_min=0.44),
    _steel("N500", 0.25, 3.94, 2.1, 486.9),
    _steel("M500", 0.23, 4.39, 2.3, 506.0),
    _steel("110G13L", 0.16, 6.43, 3.4, 232.5, table5_name="110G13L", table5_hardness_HB=235.0,
           simulation_wear_factor_m3_per_J=2.5e-6, table5_energy_J=204.45e6, simulated_wear_rate_g_per_min=0.75),
    _steel("65Gz", 0.15, 6.83, 3.6, 591.5),
    _steel("U8z", 0.13, 7.58, 4.0, 659.0),
])
_TABLE5_ALIASES = {s.table5_name: s.name for s in LINER_STEELS.values() if s.table5_name}


def liner_steel(name) -> LinerSteel:
    """The LINER_STEELS entry for a Table 3 name or a Table 5 spelling (45L, H450); InputError otherwise."""
    key = _TABLE5_ALIASES.get(name, name)
    if key not in LINER_STEELS:
        raise InputError("liner steel", name, "one of " + ", ".join(LINER_STEELS)
                         + " (seed 003 Table 3), or the Table 5 spellings " + ", ".join(_TABLE5_ALIASES))
    return LINER_STEELS[key]


def wear_factor_m3_per_J(name):
    """Wear factor K [m^3/J] of a liner steel as seed 003 Table 5 gives it: the accelerated simulation value
    (C = 5.3e5, 60 s standing for one year) for 45/45L (1e-6), N450/H450 (7e-6) and 110G13L (2.5e-6).

    Table 5 gives K for these three steels only; for the other Table 3 steels this raises InputError
    pointing to relative_wear_factor_m3_per_J (scaling a calibrated K by the relative wear resistance).

    Parameters
    ----------
    name : str   Steel grade (Table 3 name or Table 5 spelling).
    """
    steel = liner_steel(name)
    if steel.simulation_wear_factor_m3_per_J is None:
        with_k = [f"{s.name} ({s.table5_name})" for s in LINER_STEELS.values() if s.simulation_wear_factor_m3_per_J]
        raise InputError("liner steel", name, "seed 003 Table 5 gives a wear factor only for " + ", ".join(with_k)
                         + "; for the other steels use relative_wear_factor_m3_per_J with a calibrated K")
    return steel.simulation_wear_factor_m3_per_J


def relative_wear_factor_m3_per_J(name, reference_k_m3_per_J, reference_name="25L"):
    """Wear factor of a steel scaled from a calibrated reference by the laboratory wear resistance of seed
    003 Table 3: K = K_ref x epsilon_ref / epsilon (wear volume per unit work inversely proportional to the
    relative wear resistance epsilon = I_i / I_25L).

    Parameters
    ----------
    name : str                    Steel grade.
    reference_k_m3_per_J : float  Calibrated wear factor of the reference steel [m^3/J].
    reference_name : str          Reference grade (25L, the reference of Table 3).
    """
    k = _positive("reference_k_m3_per_J", reference_k_m3_per_J)
    return k * liner_steel(reference_name).relative_wear_resistance / liner_steel(name).relative_wear_resistance
