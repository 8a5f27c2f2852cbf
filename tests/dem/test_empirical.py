"""Tests of millbase.empirical: closed-form reference models (critical speed, Hogg & Fuerstenau, Morrell).

Each numeric check states its tolerance and why. No published worked example of the Morrell model was
accessible while writing these, so the Morrell checks are (a) the correlations evaluated by hand,
(b) exact limits and scaling laws of the equations, and (c) frozen values that were cross-checked
against an independent public transcription of the model (agreement to 1e-15 relative).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from milltwin.millbase.empirical import (
    G,
    charge_bulk_density_kg_m3,
    critical_speed_rad_s,
    critical_speed_rpm,
    hogg_fuerstenau_power_W,
    morrell_angle_to_milltwin_deg,
    morrell_charge_shape,
    morrell_gross_power_W,
    morrell_net_power_W,
    morrell_no_load_power_W,
    segment_centroid_distance_m,
    segment_half_angle_rad,
)

LAB = dict(inside_diameter_m=0.305, length_m=0.150)   # seed 002 lab mill


# ----------------------------------------------------------------------------------------------------
# critical speed
# ----------------------------------------------------------------------------------------------------
def test_critical_speed_textbook_lab_mill():
    # Textbook N_c = 42.3 / sqrt(D): 76.59 rpm for D = 0.305 m. Tolerance 0.005 rpm: 42.3 is the rounded
    # value of 60 sqrt(2 g) / (2 pi) = 42.298 (g = 9.81), a 5e-5 relative difference.
    assert critical_speed_rpm(0.305) == pytest.approx(76.59, abs=0.005)
    assert critical_speed_rpm(0.305) == pytest.approx(42.3 / math.sqrt(0.305), rel=1e-4)


def test_critical_speed_constant_is_exact():
    # The exact constant, to round-off.
    assert critical_speed_rpm(1.0) == pytest.approx(60.0 * math.sqrt(2.0 * G) / (2.0 * math.pi), rel=1e-14)


def test_critical_speed_uses_d_minus_ball_diameter():
    # omega_c = sqrt(2 g / (D - d)); exact to round-off.
    assert critical_speed_rad_s(0.305, 0.010) == pytest.approx(math.sqrt(2 * 9.81 / 0.295), rel=1e-14)
    assert critical_speed_rad_s(0.305, 0.010) > critical_speed_rad_s(0.305)


def test_critical_speed_rpm_rad_s_consistent_and_vectorised():
    D = np.array([0.305, 1.0, 5.5])
    w = critical_speed_rad_s(D)
    assert w.shape == (3,)
    np.testing.assert_allclose(critical_speed_rpm(D), w * 60 / (2 * np.pi), rtol=1e-14)
    # matches milltwin's DEM definition sqrt(g / R)
    np.testing.assert_allclose(w, np.sqrt(9.81 / (D / 2)), rtol=1e-14)


# ----------------------------------------------------------------------------------------------------
# circular segment geometry
# ----------------------------------------------------------------------------------------------------
def test_segment_half_angle_inverts_area_relation():
    # J = (2 beta - sin 2 beta) / (2 pi) inverted by bisection to machine precision: round trip 1e-12.
    beta = np.linspace(0.05, np.pi - 0.05, 25)
    J = (2 * beta - np.sin(2 * beta)) / (2 * np.pi)
    np.testing.assert_allclose(segment_half_angle_rad(J), beta, rtol=0, atol=1e-12)
    assert segment_half_angle_rad(0.5) == 0.5 * np.pi
    assert segment_half_angle_rad(0.0) == 0.0
    assert segment_half_angle_rad(1.0) == np.pi


def test_segment_centroid_known_results():
    # Half disc: 4 R / (3 pi) (standard result); beta -> 0: R; beta = pi: 0. Round-off tolerance.
    assert segment_centroid_distance_m(2.0, np.pi / 2) == pytest.approx(8 / (3 * np.pi), rel=1e-14)
    assert segment_centroid_distance_m(2.0, 0.0) == pytest.approx(2.0, rel=1e-14)
    assert segment_centroid_distance_m(2.0, np.pi) == 0.0
    # series branch near 0 joins the closed form smoothly (relative 1e-9)
    b = 1.0001e-4
    closed = (2 / 3) * 2.0 * np.sin(b) ** 3 / (b - np.sin(b) * np.cos(b))
    assert segment_centroid_distance_m(2.0, 0.99e-4) == pytest.approx(closed, rel=1e-8)


def test_segment_centroid_by_numerical_integration():
    # Independent route: centroid of the segment {x^2 + y^2 <= R^2, y <= -R cos beta} by quadrature.
    # Tolerance 1e-6: trapezoid rule on 200001 points.
    R, beta = 1.3, 1.1
    h = R * np.cos(beta)
    y = np.linspace(-R, -h, 200001)
    width = 2 * np.sqrt(np.maximum(R**2 - y**2, 0))
    area = np.trapezoid(width, y)
    ybar = np.trapezoid(width * y, y) / area
    assert segment_centroid_distance_m(R, beta) == pytest.approx(-ybar, rel=1e-6)
    assert area == pytest.approx(R**2 * (beta - np.sin(beta) * np.cos(beta)), rel=1e-6)


# ----------------------------------------------------------------------------------------------------
# Hogg & Fuerstenau
# ----------------------------------------------------------------------------------------------------
def _hf(J, D=0.305, L=0.150, phi=0.56, rho=4680.0, alpha=35.0):
    return hogg_fuerstenau_power_W(D, L, J, phi * critical_speed_rad_s(D), rho, alpha)


def test_hf_zero_at_empty_and_full_mill():
    # No charge, or a full mill (centroid on the axis): zero torque arm, exactly.
    assert _hf(0.0) == 0.0
    assert abs(_hf(1.0)) < 1e-12 * _hf(0.5)
    # continuous approach to zero: for small J, sin^3 beta ~ beta^3 = 3 pi J / 2, so P is linear in J
    # (ratio 0.5 to 1e-3: the next term of the series is O(J^(2/3)) ~ 1e-4 here)
    assert _hf(1e-6) / _hf(2e-6) == pytest.approx(0.5, rel=1e-3)
    assert _hf(1e-6) / _hf(0.3) < 1e-5


def test_hf_symmetric_about_half_filling():
    # sin(beta) is symmetric about beta = pi/2 (J = 0.5): P(J) = P(1 - J) to round-off of the bisection.
    J = np.array([0.05, 0.2, 0.35, 0.45])
    np.testing.assert_allclose(_hf(J), _hf(1 - J), rtol=1e-12)
    Jgrid = np.linspace(0.01, 0.99, 99)
    assert Jgrid[np.argmax(_hf(Jgrid))] == pytest.approx(0.5, abs=1e-12)


def test_hf_scales_as_D_2_5_L_at_fixed_fraction_of_critical():
    # omega = phi sqrt(2 g / D)  ->  P proportional to D^2.5 L exactly; checked to 1e-12.
    base = _hf(0.35, D=0.305, L=0.150)
    for D, L in [(1.0, 1.0), (5.5, 6.5), (0.1, 0.03)]:
        ratio = _hf(0.35, D=D, L=L) / base
        assert ratio == pytest.approx((D / 0.305) ** 2.5 * (L / 0.150), rel=1e-12)


def test_hf_equals_torque_times_speed_from_geometry():
    # Independent assembly: M g r_cog sin(alpha) omega with M = rho L A (segment area). Round-off.
    D, L, J, rho, alpha = 5.5, 6.5, 0.42, 4620.0, 35.0
    w = 13.69 * 2 * np.pi / 60
    R = D / 2
    beta = segment_half_angle_rad(J)
    M = rho * L * J * np.pi * R**2
    expected = M * G * segment_centroid_distance_m(R, beta) * np.sin(np.radians(alpha)) * w
    assert hogg_fuerstenau_power_W(D, L, J, w, rho, alpha) == pytest.approx(expected, rel=1e-12)


def test_hf_linear_in_density_speed_and_sin_alpha():
    p = _hf(0.35)
    assert _hf(0.35, rho=2 * 4680.0) == pytest.approx(2 * p, rel=1e-14)
    assert _hf(0.35, phi=1.12) == pytest.approx(2 * p, rel=1e-14)
    assert _hf(0.35, alpha=90.0) / p == pytest.approx(1 / np.sin(np.radians(35.0)), rel=1e-14)
    assert _hf(0.35, alpha=0.0) == 0.0


# ----------------------------------------------------------------------------------------------------
# Morrell charge shape
# ----------------------------------------------------------------------------------------------------
def test_morrell_shape_hand_calculation():
    # J = 0.3, phi = 0.75: phi_c = 0.35 (3.364 - 0.3) = 1.0724, exp(-19.42 x 0.3224) = 0.00191,
    # theta_T = 2.5307 x 0.9796 x 0.99809 + pi/2 = 4.0451; theta_S = pi/2 - 2.4743 x 0.30103 = 0.8259.
    # Tolerance 1e-4 rad: the hand arithmetic carried 5 significant figures.
    toe, shoulder = morrell_charge_shape(0.3, 0.75)
    assert toe == pytest.approx(4.0451, abs=1e-4)
    assert shoulder == pytest.approx(0.8259, abs=1e-4)


def test_morrell_shape_centrifuging_limit():
    # At and above phi_c = 0.35 (3.364 - J) the correlations give theta_T = theta_S = pi/2 exactly.
    for J in (0.2, 0.4):
        phi = 0.35 * (3.364 - J)
        for p in (phi, phi + 0.1):
            toe, shoulder = morrell_charge_shape(J, p)
            assert toe == pytest.approx(np.pi / 2, abs=1e-15)
            assert shoulder == pytest.approx(np.pi / 2, abs=1e-15)


def test_morrell_shape_ordering_and_trends():
    # Below centrifuging: shoulder below the top on the rising side, toe past the top on the far side,
    # and the shoulder rises (theta_S increases towards pi/2) with speed.
    phi = np.linspace(0.5, 0.95, 10)
    toe, shoulder = morrell_charge_shape(0.35, phi)
    assert np.all(shoulder < np.pi / 2) and np.all(toe > np.pi / 2)
    assert np.all(np.diff(shoulder) > 0)
    assert np.all(np.diff(toe) < 0)


def test_angle_conversion_to_milltwin():
    # Exact reference points of the convention (round-off tolerance).
    conv = morrell_angle_to_milltwin_deg
    assert conv(1.5 * np.pi) == pytest.approx(0.0, abs=1e-12)      # bottom
    assert conv(0.0) == pytest.approx(90.0, abs=1e-12)             # rising-side horizontal
    assert conv(np.pi) == pytest.approx(-90.0, abs=1e-12)          # descending-side horizontal
    assert conv(0.5 * np.pi) == pytest.approx(180.0, abs=1e-12)    # top: +180, not -180
    assert conv(-0.2) == pytest.approx(90.0 - np.degrees(0.2), abs=1e-12)
    # same as the DEM kernel's atan2(x, -y) of the point (cos theta, sin theta)
    th = 2.3
    assert conv(th) == pytest.approx(np.degrees(math.atan2(math.cos(th), -math.sin(th))), abs=1e-12)
    # typical charge: shoulder positive (rising side), toe negative
    toe, shoulder = morrell_charge_shape(0.35, 0.56)
    assert conv(shoulder) > 90.0 and -90.0 < conv(toe) < 0.0


# ----------------------------------------------------------------------------------------------------
# Morrell net power
# ----------------------------------------------------------------------------------------------------
def test_morrell_power_frozen_values():
    # Frozen at implementation; cross-checked against an independent public transcription of the model
    # (different algebraic arrangement) to 1e-15 relative. Tolerance 1e-9 guards against edits.
    assert morrell_net_power_W(0.305, 0.150, 0.35, 0.56, 4680.0) == pytest.approx(30.7834199287, rel=1e-9)
    assert morrell_net_power_W(5.5, 6.5, 0.42, 0.759, 4620.0) == pytest.approx(2938644.68246, rel=1e-9)
    assert morrell_net_power_W(8.0, 4.0, 0.25, 0.80, 3000.0) == pytest.approx(2387805.09287, rel=1e-9)


def test_morrell_power_scales_as_D_2_5_L():
    # All lengths scale with D, N_m with D^-0.5, beta is scale-free: P proportional to D^2.5 L; 1e-12.
    base = morrell_net_power_W(0.305, 0.150, 0.35, 0.56, 4680.0)
    for D, L in [(1.0, 1.0), (5.5, 6.5), (10.0, 4.0)]:
        ratio = morrell_net_power_W(D, L, 0.35, 0.56, 4680.0) / base
        assert ratio == pytest.approx((D / 0.305) ** 2.5 * (L / 0.150), rel=1e-12)


def test_morrell_power_linear_in_density_without_slurry_pool():
    p = morrell_net_power_W(1.0, 1.0, 0.3, 0.75, 4000.0)
    assert morrell_net_power_W(1.0, 1.0, 0.3, 0.75, 8000.0) == pytest.approx(2 * p, rel=1e-14)
    # the pool term vanishes when theta_TO = theta_T (explicitly given) whatever rho_p
    toe, _ = morrell_charge_shape(0.3, 0.75)
    assert morrell_net_power_W(1.0, 1.0, 0.3, 0.75, 4000.0, 1500.0, toe) == pytest.approx(p, rel=1e-14)
    # a pool toe above the charge toe (theta_TO > theta_T, lower on the descending side) adds power
    assert morrell_net_power_W(1.0, 1.0, 0.3, 0.75, 4000.0, 1500.0, toe + 0.2) > p


def test_morrell_power_same_order_as_hogg_fuerstenau():
    # Both are charge-motion models; for ordinary ball-mill conditions they agree within ~30 %
    # (HF with the default 35 deg surface). A loose plausibility band, not an accuracy claim.
    for D, L, J, phi, rho in [(0.305, 0.15, 0.35, 0.56, 4680.0), (5.5, 6.5, 0.42, 0.76, 4620.0)]:
        m = morrell_net_power_W(D, L, J, phi, rho)
        h = hogg_fuerstenau_power_W(D, L, J, phi * critical_speed_rad_s(D), rho)
        assert 0.7 < m / h < 1.3


def test_morrell_no_load_and_gross():
    # 1.68 D^2.05 (phi (0.667 Ld + L))^0.82 kW, by hand for D = 5.5, L = 6.5, phi = 0.76, Ld = 0:
    # 5.5^2.05 = 32.9, (4.94)^0.82 = 3.706 -> 205 kW (tolerance 0.5 kW for the hand rounding).
    assert morrell_no_load_power_W(5.5, 6.5, 0.76) == pytest.approx(205.0e3, abs=0.5e3)
    assert morrell_gross_power_W(1.0e6, 2.0e5) == pytest.approx(2.0e5 + 1.26e6, rel=1e-14)


# ----------------------------------------------------------------------------------------------------
# charge bulk density
# ----------------------------------------------------------------------------------------------------
def test_charge_bulk_density():
    # steel balls only, porosity 0.4: 0.6 x 7800 = 4680 kg/m^3 (exact)
    assert charge_bulk_density_kg_m3(1.0, 7800.0, 2700.0, 0.4) == pytest.approx(4680.0, rel=1e-14)
    assert charge_bulk_density_kg_m3(0.0, 7800.0, 2700.0, 0.4) == pytest.approx(1620.0, rel=1e-14)
    # Morrell's J_t / J_B form with slurry-filled voids gives the same number
    Jt, Jb, E, U, S, rb, ro = 0.35, 0.20, 0.4, 1.0, 0.45, 7800.0, 2900.0
    morrell = (Jt * ro * (1 - E + E * U * S) + Jb * (rb - ro) * (1 - E) + Jt * E * U * (1 - S) * 1000.0) / Jt
    assert charge_bulk_density_kg_m3(Jb / Jt, rb, ro, E, U, S) == pytest.approx(morrell, rel=1e-14)


# ----------------------------------------------------------------------------------------------------
# input validation: ValueError naming the argument, its value and the allowed range
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda: critical_speed_rpm(-0.3), r"inside_diameter_m = -0\.3 m is outside the allowed range \(0, inf\)"),
        (lambda: critical_speed_rad_s(0.3, 0.3), r"ball_diameter_m = 0\.3 m .*\[0, inside_diameter_m"),
        (lambda: critical_speed_rad_s(0.3, -0.01), r"ball_diameter_m = -0\.01 m .*\[0, inf\)"),
        (lambda: hogg_fuerstenau_power_W(-1, 1, 0.3, 1, 4680), r"inside_diameter_m = -1\.0 m .*\(0, inf\)"),
        (lambda: hogg_fuerstenau_power_W(1, 0, 0.3, 1, 4680), r"length_m = 0\.0 m .*\(0, inf\)"),
        (lambda: hogg_fuerstenau_power_W(1, 1, 1.2, 1, 4680), r"filling_fraction = 1\.2 .*\[0, 1\]"),
        (lambda: hogg_fuerstenau_power_W(1, 1, -0.1, 1, 4680), r"filling_fraction = -0\.1 .*\[0, 1\]"),
        (lambda: hogg_fuerstenau_power_W(1, 1, 0.3, -1, 4680), r"speed_rad_s = -1\.0 rad/s .*\[0, inf\)"),
        (lambda: hogg_fuerstenau_power_W(1, 1, 0.3, 1, 4680, 95), r"dynamic_angle_of_repose_deg = 95\.0 deg .*\[0, 90\]"),
        (lambda: morrell_charge_shape(0.0, 0.7), r"filling_fraction = 0\.0 is outside the allowed range \(0, 1\)"),
        (lambda: morrell_charge_shape(1.0, 0.7), r"filling_fraction = 1\.0 .*\(0, 1\)"),
        (lambda: morrell_charge_shape(0.3, 0.0), r"fraction_critical = 0\.0 .*\(0, inf\)"),
        (lambda: morrell_net_power_W(-5.5, 6.5, 0.4, 0.75, 4620), r"inside_diameter_m = -5\.5 m"),
        (lambda: morrell_net_power_W(5.5, 6.5, 1.5, 0.75, 4620), r"filling_fraction = 1\.5 .*\(0, 1\)"),
        (lambda: morrell_net_power_W(5.5, 6.5, 0.4, 0.75, 0), r"charge_density_kg_m3 = 0\.0 kg/m\^3 .*\(0, inf\)"),
        (lambda: morrell_net_power_W(5.5, 6.5, np.array([0.3, 1.1]), 0.75, 4620), r"filling_fraction = \[0\.3 1\.1\]"),
        (lambda: charge_bulk_density_kg_m3(1.2, 7800, 2700), r"ball_fraction_of_charge = 1\.2 .*\[0, 1\]"),
        (lambda: charge_bulk_density_kg_m3(1.0, 7800, 2700, 1.0), r"porosity = 1\.0 .*\[0, 1\)"),
        (lambda: critical_speed_rpm(float("nan")), r"inside_diameter_m = nan m"),
    ],
)
def test_validation_messages(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()
