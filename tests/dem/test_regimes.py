"""Charge regimes of a small lifter mill (0.2 m drum, six 15 mm lifters, 12 mm balls, 30 % filling,
about 375 balls), each run: settle 0.2 s, one revolution spin-up, one measured."""
import pytest

from milltwin.millbase import empirical
from milltwin.dem.case import MillCase
from milltwin.dem.simulation import simulate


@pytest.fixture(scope="module")
def runs():
    from dem_builders import case_dict

    out = {f: simulate(MillCase.from_dict(case_dict(**{"speed.fraction_critical": f}))) for f in (0.40, 0.75)}
    # centrifuging: twelve lifters (pockets of 30 deg: with mu = 0.3 < g / (omega^2 R) balls would slide
    # and roll along a bare shell on the descending side) and four revolutions for the inner layers to be
    # drawn out to the shell
    out[1.30] = simulate(MillCase.from_dict(case_dict(**{
        "speed.fraction_critical": 1.30, "liner.lifters.count": 12, "numerics.spin_up_revolutions": 4.0})))
    return out


def test_cascading_at_40_percent_of_critical(runs):
    r = runs[0.40]
    # cascading = under 5 % of the particles in free flight at any sampled time (free flight:
    # no contact for longer than the time to fall one diameter, see DemResult)
    assert r.free_flight_fraction_max < 0.05
    assert r.net_power_W > 0


def test_more_free_flight_when_faster(runs):
    # at 75 % the lifters throw a cataracting stream: clearly more particles in flight than at 40 %
    assert runs[0.75].free_flight_fraction_mean > 2 * runs[0.40].free_flight_fraction_mean + 0.02


@pytest.mark.parametrize("fraction", [0.40, 0.75])
def test_charge_shape_near_morrell(runs, fraction):
    r = runs[fraction]
    toe, shoulder = (float(empirical.morrell_angle_to_milltwin_deg(a))
                     for a in empirical.morrell_charge_shape(r.filling_fraction, fraction)[:2])
    # Morrell's (1996) correlation is fitted to industrial mills with low lifters; this drum has tall
    # lifters (h/R = 0.15) and a bed only ~5 balls deep, so agree within 15 degrees, not better
    assert r.toe_angle_deg == pytest.approx(toe, abs=15.0)
    assert r.shoulder_angle_deg == pytest.approx(shoulder, abs=15.0)


def test_shoulder_rises_with_speed(runs):
    assert runs[0.75].shoulder_angle_deg > runs[0.40].shoulder_angle_deg + 5.0


def test_centrifuging_at_130_percent_with_lifters(runs):
    r = runs[1.30]
    # centrifuging = over 90 % of the charge turns with the shell (its polar angle advances over the measured
    # revolution within 10 % of the drum's)
    assert r.turned_with_shell_fraction > 0.90
    # anti-test: below critical speed almost nothing keeps up with the shell
    assert runs[0.40].turned_with_shell_fraction < 0.10 and runs[0.75].turned_with_shell_fraction < 0.10
    # power falls beyond the centrifuging speed (a ring turning with the shell is balanced about the axis;
    # what remains is friction of the few balls still sliding)
    assert abs(r.net_power_W) < 0.5 * runs[0.75].net_power_W


@pytest.mark.parametrize("fraction", [0.40, 0.75])
def test_drum_torque_power_equals_gravity_torque_power(runs, fraction):
    # angular momentum balance of the charge: averaged over the window, the torque the liner exerts
    # equals the gravity torque M g x_cm; 3 % covers the change of the charge's angular momentum over
    # one measured revolution (the standard error of the power is ~1 %)
    r = runs[fraction]
    assert r.net_power_W == pytest.approx(r.gravity_torque_power_W, rel=0.03)
