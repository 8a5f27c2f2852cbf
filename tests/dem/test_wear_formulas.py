"""Wear laws against hand calculations and the seeds' own numbers: Archard, Finnie, coarse-grain SIEM,
acceleration factor and liner life, and the liner steels of seed 003."""
import math

import numpy as np
import pytest

from milltwin.millbase.errors import InputError
from milltwin.dem.wear import (FINNIE_PARAMETERS, LINER_STEELS, PA_PER_HV, SECONDS_PER_YEAR, acceleration_factor,
                      accelerated_wear_factor_m3_per_J, archard_depth_m, archard_volume_m3,
                      finnie_angle_function, finnie_peak_angle_rad, finnie_volume_m3, finnie_wear_rate_m3_s,
                      liner_life_s, liner_steel, operating_time_s, plastic_flow_pressure_Pa,
                      relative_wear_factor_m3_per_J, shear_impact_energy_volume_m3, wear_factor_m3_per_J)

# Each formula is evaluated by the code and by the written-out arithmetic of the same formula: they agree
# to round-off, so rel=1e-12 (far inside the required 1 %) is the right bound.
EXACT = 1e-12


def test_archard_volume_sliding_sphere():
    # a sphere pressed with 100 N and dragged 2 m with mu = 0.3: shear work mu F_n s = 60 J; K = 3e-6 m^3/J
    # (seed 002) gives 1.8e-4 m^3
    assert archard_volume_m3(0.3 * 100.0 * 2.0, 3e-6) == pytest.approx(1.8e-4, rel=EXACT)
    w = np.array([0.0, 1.0, 10.0])
    assert np.allclose(archard_volume_m3(w, 1e-6), w * 1e-6, rtol=EXACT, atol=0)


def test_archard_depth_seed001_eq1():
    # A dh = K dw: 5 J of shear work with K = 1e-6 m^3/J over a 2 mm x 0.1 m element -> 25 um
    assert archard_depth_m(5.0, 1e-6, 0.002 * 0.1) == pytest.approx(5e-6 / 2e-4, rel=EXACT)
    with pytest.raises(InputError):
        archard_volume_m3(1.0, -1e-6)


def test_plastic_flow_pressure():
    # 1.5 x 350 HV x 9.80665e6 Pa/HV
    assert plastic_flow_pressure_Pa(350.0) == pytest.approx(1.5 * 350.0 * 9.80665e6, rel=EXACT)
    assert PA_PER_HV == 9.80665e6
    with pytest.raises(InputError):
        plastic_flow_pressure_Pa(0.0)


@pytest.mark.parametrize("angle_deg,f_hand", [
    # steep branch tan(30) = 0.577 > K/6 = 1/3: f = (2/6) cos^2(30 deg) = 0.25
    (30.0, 0.25),
    # shallow branch tan(10) = 0.176 <= 1/3: f = sin(20 deg) - 3 sin^2(10 deg)
    (10.0, 0.3420201433256687 - 3.0 * 0.17364817766693033 ** 2),
])
def test_finnie_single_impact_hand_calculation(angle_deg, f_hand):
    # a 100 mm steel ball (7800 kg/m^3) at 5 m/s on a 350 HV liner, c = 0.5, phi = 2, K = 2
    m = 7800.0 * math.pi / 6.0 * 0.1 ** 3
    p = 1.5 * 350.0 * 9.80665e6
    w_hand = 0.5 * m * 5.0 ** 2 * f_hand / (p * 2.0 * 2.0)
    w = finnie_volume_m3(m, 5.0, math.radians(angle_deg), plastic_flow_pressure_Pa(350.0))
    assert w == pytest.approx(w_hand, rel=EXACT)
    assert w == pytest.approx(w_hand, rel=0.01)     # the required bound, stated for the record
    assert FINNIE_PARAMETERS["c"] == 0.5 and FINNIE_PARAMETERS["phi"] == 2.0


@pytest.mark.parametrize("K", [1.0, 2.0, 4.0, 8.0])
def test_finnie_angle_dependence(K):
    a = np.linspace(0.0, 0.5 * math.pi, 90001)      # 1e-3 deg grid
    f = finnie_angle_function(a, K)
    # the grid maximum sits at alpha* = atan(K/3) / 2 to within the grid step (1.75e-5 rad)
    assert a[np.argmax(f)] == pytest.approx(finnie_peak_angle_rad(K), abs=2e-5)
    # continuous where the branches meet (tan alpha = K/6) and zero at normal incidence
    ac = math.atan(K / 6.0)
    assert finnie_angle_function(ac - 1e-9, K) == pytest.approx(finnie_angle_function(ac + 1e-9, K), abs=1e-8)
    assert finnie_angle_function(0.5 * math.pi, K) == pytest.approx(0.0, abs=1e-15)
    assert finnie_angle_function(0.0, K) == 0.0
    assert math.degrees(finnie_peak_angle_rad(2.0)) == pytest.approx(16.845, abs=1e-3)


def test_finnie_rate_integrated_over_an_undamped_approach():
    # eq. 7 integrated over the approach of a linear spring (v_n = v0 cos wt, F = m w v0 sin wt) gives
    # c m v_n^2 f / (p phi K): eq. 5 with the normal speed (see the docstring); trapezoid on 20001 points
    # is exact to ~1e-9, so rel=1e-6
    m, v0, w_n, alpha, p = 2.0, 4.0, 3000.0, math.radians(25.0), 5e9
    t = np.linspace(0.0, 0.5 * math.pi / w_n, 20001)
    rate = finnie_wear_rate_m3_s(v0 * np.cos(w_n * t), m * w_n * v0 * np.sin(w_n * t), alpha, p)
    W = float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)))
    assert W == pytest.approx(finnie_volume_m3(m, v0, alpha, p), rel=1e-6)
    assert finnie_wear_rate_m3_s(-1.0, 10.0, alpha, p) == 0.0        # rebound phase does not wear


def test_coarse_grain_shear_impact_energy_scales_with_l():
    p = plastic_flow_pressure_Pa(400.0)
    E = 12.5
    w1 = shear_impact_energy_volume_m3(E, 1.0, p)
    assert w1 == pytest.approx(E / (4.0 * p), rel=EXACT)          # l = 1: particle-level SIEM E / (4 p)
    for l in (1.5, 2.0, 3.0, 5.0):
        # eq. 7: W_cg = E / (4 l p) exactly
        assert shear_impact_energy_volume_m3(E, l, p) == pytest.approx(w1 / l, rel=EXACT)
    with pytest.raises(InputError):
        shear_impact_energy_volume_m3(E, 0.5, p)


def test_finnie_with_finnie_constants_is_the_siem_of_the_kinetic_energy():
    # c = 0.5, phi = K = 2: c m v^2 f / (p phi K) = (m v^2 / 2) f / (4 p)
    m, v, a, p = 3.0, 6.0, math.radians(20.0), 4e9
    e_shear = 0.5 * m * v * v * finnie_angle_function(a, 2.0)
    assert finnie_volume_m3(m, v, a, p) == pytest.approx(shear_impact_energy_volume_m3(e_shear, 1.0, p), rel=EXACT)


def test_acceleration_factor_seed003():
    # 60 s of simulation standing for one year: C = 525600 (the paper rounds it to 5.3e5: 1 %)
    C = acceleration_factor(60.0, SECONDS_PER_YEAR)
    assert C == pytest.approx(525600.0, rel=EXACT)
    assert C == pytest.approx(5.3e5, rel=0.01)
    assert operating_time_s(60.0, C) == pytest.approx(SECONDS_PER_YEAR, rel=EXACT)
    assert accelerated_wear_factor_m3_per_J(2e-11, C) == pytest.approx(2e-11 * 525600.0, rel=EXACT)


@pytest.mark.parametrize("V,dV,hours,tol", [
    (0.085, 0.053, 14049.0, 0.5 / 14049.0),    # lining 1: the paper rounds to whole hours
    (0.087, 0.073, 10440.0, 0.5 / 10440.0),    # lining 2
    (0.092, 0.082, 9811.0, 2e-3),               # lining 3: the paper rounds V/dV to 1.12 years first (0.17 %)
])
def test_liner_life_seed003_table4(V, dV, hours, tol):
    t = liner_life_s(V, dV, SECONDS_PER_YEAR) / 3600.0      # 60 s stand for one (365-day) year
    assert t == pytest.approx(hours, rel=tol)


def test_liner_steel_table_seed003():
    names = ["25L", "BCH35", "45", "SCH21", "65G", "45z", "M400", "U8", "N450", "N500", "M500", "110G13L",
             "65Gz", "U8z"]
    assert list(LINER_STEELS) == names                       # Table 3, in its order
    i25 = LINER_STEELS["25L"].wear_resistance_min_per_g
    for s in LINER_STEELS.values():
        # I_i = 1 / V_i: V_i is printed to 0.01 g/min, 0.005 / 0.13 = 3.8 % at worst, so rel=0.04
        assert s.wear_resistance_min_per_g == pytest.approx(1.0 / s.wear_rate_g_per_min, rel=0.04)
        # epsilon = I_i / I_25L printed to one decimal (0.05) from rounded I: abs=0.06
        assert s.relative_wear_resistance == pytest.approx(s.wear_resistance_min_per_g / i25, abs=0.06)
    # Table 5: E_t = V H with V = 0.087 m^3 and 1 HB taken as 10 MPa (seed 003 eq. 3), to the printed digits
    for name in ("45L", "110G13L", "H450"):
        s = liner_steel(name)
        assert s.table5_energy_J == pytest.approx(0.087 * s.table5_hardness_HB * 1e7, rel=1e-9)


def test_wear_factor_lookup():
    assert wear_factor_m3_per_J("H450") == 7e-6 and wear_factor_m3_per_J("N450") == 7e-6
    assert wear_factor_m3_per_J("45L") == 1e-6 and wear_factor_m3_per_J("110G13L") == 2.5e-6
    with pytest.raises(InputError) as e:
        wear_factor_m3_per_J("Hardox 500")
    assert e.value.field == "liner steel"
    assert all(n in str(e.value) for n in LINER_STEELS)      # lists every allowed name
    with pytest.raises(InputError, match="relative_wear_factor"):
        wear_factor_m3_per_J("U8z")                          # in Table 3, no K in Table 5
    # K scaled by wear resistance: U8z (epsilon 4.0) wears 4 times less than 25L per joule
    assert relative_wear_factor_m3_per_J("U8z", 1e-6) == pytest.approx(0.25e-6, rel=EXACT)
