"""Coarse graining (seed 004): what the coarse case keeps and what it scales."""
import math

import pytest

from milltwin import dem
from milltwin.dem.coarse_grain import coarse_grain, max_coarse_grain_ratio
from milltwin.dem.simulation import choose_time_step, wear_rates_m3_s


def linear_case(builders, **changes):
    d = builders.case_dict(**{"contact.law": "linear", "contact.normal_stiffness_N_m": 1e5,
                              "wear": {"models": ["archard"], "archard_k_m3_per_J": 1e-6, "liner_hardness_HV": 500.0},
                              "mill.slice_length_m": 0.12, "mill.full_length_m": 0.12, **changes})
    return dem.MillCase.from_dict(d)


@pytest.mark.parametrize("l", [1.5, 2.0, 3.0])
def test_sizes_counts_mass_and_stiffness(builders, l):
    c0 = linear_case(builders)
    c = coarse_grain(c0, l)
    a, b = c0.charge[0], c.charge[0]
    assert b.diameter_min_m == pytest.approx(l * a.diameter_min_m, rel=1e-12)
    # one coarse particle stands for l^3 originals: the charge mass is kept up to the rounding of the count
    m0 = a.count * a.diameter_min_m ** 3
    m1 = b.count * b.diameter_min_m ** 3
    assert m1 == pytest.approx(m0, rel=0.5 / b.count + 1e-12)
    # linear law, default: kn_cg = l kn_o (exact scaling, Feng & Owen 2014), kt / kn kept so kt_cg = l kt_o;
    # seed 004's own recipe (Sec. 3.1, kt_cg = kt_o) on request; restitution and friction kept
    assert c.normal_stiffness_N_m == pytest.approx(l * c0.normal_stiffness_N_m, rel=1e-12)
    assert c.tangential_stiffness_ratio == c0.tangential_stiffness_ratio
    kept = coarse_grain(c0, l, stiffness="kept")
    assert (kept.normal_stiffness_N_m, kept.tangential_stiffness_ratio) == (c0.normal_stiffness_N_m, c0.tangential_stiffness_ratio)
    assert c.pairs == c0.pairs
    assert c.wear.coarse_grain_ratio == l and "shear_impact" in c.wear.models


@pytest.mark.parametrize("l", [1.5, 2.0, 3.0])
def test_automatic_time_step_grows_with_l_for_the_linear_law(builders, l):
    # omega = sqrt(kn / m*): l kn on l^3 the mass falls as 1 / l, the step grows as l; seed 004's kept kn
    # on l^3 the mass falls as l^-1.5, the step grows as l^1.5
    c0 = linear_case(builders)
    dt0 = choose_time_step(c0).dt_s
    assert choose_time_step(coarse_grain(c0, l)).dt_s == pytest.approx(l * dt0, rel=1e-9)
    assert choose_time_step(coarse_grain(c0, l, stiffness="kept")).dt_s == pytest.approx(l ** 1.5 * dt0, rel=1e-9)


def _impact_overlap_fraction(case, speed_m_s):
    """Largest undamped overlap of a head-on impact at ``speed_m_s`` between two of the case's largest
    particles, as a fraction of their radius: delta = v sqrt(m* / kn) (linear spring, m* = m / 2)."""
    c = max(case.charge, key=lambda c: c.diameter_max_m)
    d = c.diameter_max_m
    m = case.materials[c.material].density_kg_m3 * math.pi / 6.0 * d ** 3
    return speed_m_s * math.sqrt(0.5 * m / case.normal_stiffness_N_m) / (0.5 * d)


def test_overlap_fraction_kept_by_the_default_stiffness_rule(builders):
    # The seed 004 mill at l = 3 on its kn stopped at half a radius: 27 x the mass on the same spring.
    # With kn_cg = l kn the impact overlap stays the same fraction of the radius (to round-off); with the
    # kept kn it grows as sqrt(l).
    c0 = linear_case(builders)
    f0 = _impact_overlap_fraction(c0, 5.0)
    assert _impact_overlap_fraction(coarse_grain(c0, 3.0), 5.0) == pytest.approx(f0, rel=1e-12)
    assert _impact_overlap_fraction(coarse_grain(c0, 3.0, stiffness="kept"), 5.0) == pytest.approx(math.sqrt(3.0) * f0, rel=1e-12)


def test_shear_impact_wear_divided_by_l(builders):
    # seed 004 eq. 7: W_cg = E_shear,cg / (4 l p), at the same shear power the coarse run removes 1/l
    c0 = linear_case(builders)
    c3 = coarse_grain(c0, 3.0)
    w1 = wear_rates_m3_s(coarse_grain(c0, 1.0), 2.0, 0.0)["shear_impact"]
    w3 = wear_rates_m3_s(c3, 2.0, 0.0)["shear_impact"]
    p = 1.5 * 500.0 * 9.80665e6
    assert w1 == pytest.approx(2.0 / (4.0 * p), rel=1e-3)
    assert w3 == pytest.approx(w1 / 3.0, rel=1e-12)


def test_refusals(builders):
    c0 = linear_case(builders)
    with pytest.raises(dem.InputError):
        coarse_grain(c0, 0.5)
    with pytest.raises(dem.InputError):
        coarse_grain(c0, math.nan)
    with pytest.raises(dem.InputError):
        coarse_grain(c0, 2.0, stiffness="softer")
    lmax = max_coarse_grain_ratio(c0)
    assert lmax == pytest.approx(0.12 / (2.5 * 0.012))
    with pytest.raises(dem.InputError, match="slice"):
        coarse_grain(c0, 1.01 * lmax)
    lab = dem.MillCase.from_toml("scenarios/cases/lab_ball_mill_305.toml")
    with pytest.raises(dem.InputError, match="random packing"):
        coarse_grain(lab, 1.5)
