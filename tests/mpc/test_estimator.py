"""EKF: converges to the true filling and hardness on a seeded noisy closed-loop run."""
import numpy as np
import pytest

from mpc import EKF, EKFSettings, Disturbances, FixedSpeed, MillSimulator, run_closed_loop


@pytest.mark.parametrize("use_weight", [True, False])
def test_ekf_converges_on_seeded_noisy_run(plant, use_weight):
    # truth: hardness 1.2 (the EKF starts at 1.0), filling 0.40 (EKF starts at 0.36); power noise 20 kW,
    # load-cell noise 1 t, feed noise 2 t/h; the drive is drive_models' reduced V/f drive
    sim = MillSimulator(plant, filling_fraction=0.40, hardness=1.2)
    ekf = EKF(plant, EKFSettings(weight_std_kg=1000.0 if use_weight else None), filling0=0.36, hardness0=1.0)
    ctl = FixedSpeed(plant, 0.75 * plant.critical_speed_rad_s)
    dist = Disturbances(hardness=lambda t: 1.2, feed_t_h=lambda t: 250.0)
    r = run_closed_loop(ctl, sim, ekf, dist, 3600.0, 30.0, seed=7).frame
    last = r[r.time_s > 2400.0]                  # the last 20 minutes
    eJ = np.abs(last.filling_estimate - last.filling_fraction)
    eH = np.abs(last.hardness_estimate - last.hardness)
    # bounds (measured with seed 7: 0.0009 / 0.003 filling, 0.003 / 0.014 hardness): power alone observes
    # the filling through the flat top of the power curve (2 MW per unit filling here, so 20 kW noise is
    # 0.01 of filling per sample before filtering) and the hardness through the filling's drift against
    # a noisy feed: filling within 0.005 and hardness within 0.04 (3 %); with the load cell the filling is
    # measured almost directly: 0.002 and 0.02
    assert eJ.max() < (0.002 if use_weight else 0.005)
    assert eH.max() < (0.02 if use_weight else 0.04)
    # and it did have to move: the initial errors were 0.04 and 0.2
    assert abs(r.filling_estimate.iloc[0] - r.filling_fraction.iloc[0]) > 0.01 or abs(
        r.hardness_estimate.iloc[0] - 1.2) > 0.1
