"""EKF: converges to the true ore holdup and hardness on a seeded noisy closed-loop run."""
import numpy as np
import pytest

from milltwin.mpc import EKF, EKFSettings, Disturbances, FixedSpeed, MillSimulator, run_closed_loop


@pytest.mark.parametrize("use_weight", [True, False])
def test_ekf_converges_on_seeded_noisy_run(plant, use_weight):
    # truth: hardness 1.2 (the EKF starts at 1.0), holdup at charge filling 0.40 (25.2 t; the EKF starts at
    # filling 0.36, 15.1 t); power noise 20 kW, load-cell noise 1 t, feed noise 2 t/h; the drive is
    # drive_models' reduced V/f drive
    ch = plant.charge
    kg = plant.ore.ore_bulk_density_kg_m3 * plant.volume_m3        # holdup per unit of filling (2.515 t per 0.01)
    sim = MillSimulator(plant, ore_holdup_kg=ch.holdup_at_filling(0.40), hardness=1.2)
    ekf = EKF(plant, EKFSettings(weight_std_kg=1000.0 if use_weight else None),
              holdup0_kg=ch.holdup_at_filling(0.36), hardness0=1.0)
    ctl = FixedSpeed(plant, 0.75 * plant.critical_speed_rad_s)
    dist = Disturbances(hardness=lambda t: 1.2, feed_t_h=lambda t: 250.0)
    r = run_closed_loop(ctl, sim, ekf, dist, 3600.0, 30.0, seed=7).frame
    last = r[r.time_s > 2400.0]                  # the last 20 minutes
    eM = np.abs(last.ore_holdup_estimate_kg - last.ore_holdup_kg)
    eH = np.abs(last.hardness_estimate - last.hardness)
    # bounds (measured with seed 7, with / without the load cell: 0.16 / 0.54 t of holdup, i.e. 0.0006 /
    # 0.0021 of filling, and 0.004 / 0.012 of hardness): power alone observes the holdup through the flat
    # top of the power curve (2 MW per unit filling here, so 20 kW noise is 0.01 of filling, 2.5 t, per
    # sample before filtering) and the hardness through the holdup's drift against a noisy feed: holdup
    # within 0.005 of filling (1.26 t) and hardness within 0.04 (3 %); with the load cell the holdup is
    # measured almost directly: 0.002 of filling (0.50 t) and 0.02
    assert eM.max() < (0.002 if use_weight else 0.005) * kg
    assert eH.max() < (0.02 if use_weight else 0.04)
    # and it did have to move: the initial errors were 0.04 of filling (10.1 t) and 0.2
    assert abs(r.ore_holdup_estimate_kg.iloc[0] - r.ore_holdup_kg.iloc[0]) > 0.01 * kg or abs(
        r.hardness_estimate.iloc[0] - 1.2) > 0.1


def test_power_bias_state_removes_a_power_model_error_from_the_holdup(plant):
    """A power meter reading 80 kW high (2.6 % of the mill's power): the EKF without a bias state reads it as
    holdup, one with a power-bias state (the weight measured, which does not see the bias) attributes it to
    the bias. Over the last 20 minutes of an hour at constant feed and hardness, the holdup error with the
    bias state is below a third of the one without, and the bias estimate is within 25 % of 80 kW (measured,
    seed 3: 1.74 t without, 0.08 t with; the bias 77.7 kW). The bounds state the claim (the bias is absorbed,
    not read as holdup) with margins of about 7 on the holdup ratio and 9 on the bias error, so another seed
    or solver build does not decide them."""
    ch = plant.charge
    M0 = ch.holdup_at_filling(0.40)
    errs, bias = [], None
    for rate in (0.0, 50.0):
        sim = MillSimulator(plant, ore_holdup_kg=M0, hardness=1.0)
        ekf = EKF(plant, EKFSettings(weight_std_kg=1000.0, power_bias_rate_std_W=rate), holdup0_kg=M0, hardness0=1.0)
        ctl = FixedSpeed(plant, 0.75 * plant.critical_speed_rad_s)
        dist = Disturbances(hardness=lambda t: 1.0, feed_t_h=lambda t: 250.0, power_bias_W=80e3)
        r = run_closed_loop(ctl, sim, ekf, dist, 3600.0, 30.0, seed=3).frame
        last = r[r.time_s > 2400.0]
        errs.append(float(np.median(np.abs(last.ore_holdup_estimate_kg - last.ore_holdup_kg))))
        if rate > 0:
            bias = ekf.estimate["power_bias_W"]
    assert errs[1] < errs[0] / 3.0, errs
    assert bias == pytest.approx(80e3, rel=0.25)
