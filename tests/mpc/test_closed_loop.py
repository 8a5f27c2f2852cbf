"""Closed loop: the scenario runner's bookkeeping, baselines, a quick stress subset, the FMU drive adaptor."""

import numpy as np
import pytest

from milltwin.mpc import (EKF, NMPC, Disturbances, FixedSpeed, MillSimulator, NMPCSettings, PowerPI, ReducedDrive,
                 analytic_mill_table, run_closed_loop)
from milltwin.mpc.sim import truth_plant
from milltwin.mpc.tables import AnalyticMill


# The SQP counts a solve over max_time_s (wall time) as a failure, and IPOPT stops at it (CPU time):
# a verdict that would depend on the machine's load. The tests give a budget load cannot reach, so
# they judge iterations and results only.
NO_TIME_LIMIT_S = 3600.0


def test_runner_mass_and_energy_bookkeeping(plant):
    sim = MillSimulator(plant, ore_holdup_kg=plant.charge.holdup_at_filling(0.40))
    M0 = sim.state["ore_holdup_kg"]
    ctl = FixedSpeed(plant, 0.72 * plant.critical_speed_rad_s)
    r = run_closed_loop(ctl, sim, None, Disturbances(feed_t_h=lambda t: 240.0), 1800.0, 30.0, seed=0)
    f, k = r.frame, r.kpis
    # ground ore = accepted feed - change of holdup (exact bookkeeping in the simulator, rounding only)
    M1 = float(f.ore_holdup_kg.iloc[-1])
    ground_t = (f.feed_accepted_t_h.sum() * 30.0 / 3.6 - (M1 - M0)) / 1000.0
    assert k["throughput_t_h"] * k["duration_h"] == pytest.approx(ground_t, rel=1e-9)
    energy_kWh = (f.power_W * 30.0).sum() / 3.6e6
    assert k["specific_energy_kWh_t"] == pytest.approx(energy_kWh / ground_t, rel=1e-9)
    # a SAG mill of this size: 8-12 kWh/t (drive input) is the usual range
    assert 6.0 < k["specific_energy_kWh_t"] < 14.0
    assert k["hard_limit_violations"] == 0 and k["nan_count"] == 0
    assert all(c.endswith(("_s", "_W", "_A", "_N_m", "_kg", "_t_h", "_m3_s", "_rad_s")) or c in (
        "charge_filling", "filling_fraction", "filling_estimate", "hardness", "hardness_estimate", "liner_state",
        "iterations", "solver_ok", "fallback", "hard_limit_violation") for c in f.columns)
    # the table's filling at the holdup (true and estimated): on this stacked table, the charge filling
    assert np.allclose(f.filling_fraction, f.charge_filling, rtol=1e-12)
    # the charge filling reported beside the holdup is the charge model's (ore stacked above the ball bed)
    assert np.allclose(f.charge_filling, 0.30 + f.ore_holdup_kg / (1900.0 * plant.volume_m3), rtol=1e-12)


def test_power_pi_holds_its_power(plant):
    sim = MillSimulator(plant, ore_holdup_kg=plant.charge.holdup_at_filling(0.40))
    P_set = 2.45e6
    from milltwin.mpc import PISettings

    ctl = PowerPI(plant, PISettings(power_setpoint_W=P_set, gain_rad_s_per_W=1e-7, integral_time_s=300.0))
    r = run_closed_loop(ctl, sim, None, Disturbances(power_noise_std_W=0.0), 3600.0, 30.0, seed=0)
    # after 40 minutes the power is within 1 % of its setpoint (no noise, constant ore)
    late = r.frame[r.frame.time_s > 2400]
    assert np.max(np.abs(late.power_W - P_set)) < 0.01 * P_set


@pytest.fixture(scope="module")
def stress_kit(plant):
    """Four perturbed truth tables (plant/model mismatch) with their drives, one NMPC and one EKF, reused."""
    rng = np.random.default_rng(99)
    pool = []
    for _ in range(4):
        truth = plant.with_table(analytic_mill_table(AnalyticMill(
            power_scale=rng.uniform(0.95, 1.05), useful_peak_shift_per_w=rng.uniform(0.04, 0.12),
            wear_scale=rng.uniform(0.8, 1.25), useful_peak_speed=rng.uniform(0.66, 0.70))))
        pool.append((truth, ReducedDrive(truth_plant(truth))))
    return pool, NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=10, solver="sqp")), EKF(plant)


@pytest.mark.parametrize("seed", range(20))
def test_quick_stress(plant, stress_kit, seed):
    """--quick stress subset: 20 seeded random scenarios (the full 1,000 are benchmarks/mpc_stress.py):
    hardness steps/drifts, feed changes, sensor noise and bias, a perturbed plant table, extreme initial
    states (speed outside the band, holdup up to that at charge filling 0.52, 55.3 t, above the interlock's
    trip at filling 0.50)."""
    pool, ctl, ekf = stress_kit
    rng = np.random.default_rng(1000 + seed)
    truth, drive = pool[seed % len(pool)]
    wc = plant.critical_speed_rad_s
    sim = MillSimulator(truth, drive=drive, speed_rad_s=rng.uniform(0.5, 0.95) * wc,
                        ore_holdup_kg=plant.charge.holdup_at_filling(rng.uniform(0.31, 0.52)),
                        hardness=rng.uniform(0.7, 1.5), liner_state=rng.uniform(0, 0.9))
    ctl.reset()
    ekf.reset(plant.charge.holdup_at_filling(0.40), 1.0)
    dur = 360.0                    # 12 steps of 30 s each
    r = run_closed_loop(ctl, sim, ekf, Disturbances.random(rng, dur), dur, 30.0, seed=seed)
    assert r.kpis["hard_limit_violations"] == 0
    assert r.kpis["nan_count"] == 0
    assert r.kpis["solver_failures"] == 0            # SQP failures, if any, were rescued by IPOPT
    lo, hi = ctl.filter.lo, ctl.filter.hi
    assert np.all((r.frame.speed_setpoint_rad_s >= lo - 1e-12) & (r.frame.speed_setpoint_rad_s <= hi + 1e-12))


@pytest.mark.slow
def test_fmu_drive_adaptor_matches_python_reduced_drive(plant, tmp_path):
    pytest.importorskip("pythonfmu")
    pytest.importorskip("fmpy")
    from milltwin.drive_models.fmu import export_fmu
    from milltwin.mpc import FmuDrive

    fmu = export_fmu(tmp_path / "drive.fmu")
    wc = plant.critical_speed_rad_s
    M40 = plant.charge.holdup_at_filling(0.40)          # the holdup at charge filling 0.40
    # the FMU's built-in Morrell load reads the charge filling of the holdup
    a = FmuDrive(fmu, fidelity=0, substep_s=0.01, filling=plant.charge.charge_filling)
    b = ReducedDrive(MillSimulator(plant).plant)
    ya, yb = a.reset(0.72 * wc, M40), b.reset(0.72 * wc, M40)
    for sp in (0.74, 0.74, 0.70):
        ya, yb = a.advance(sp * wc, M40, 5.0), b.advance(sp * wc, M40, 5.0)
        # same V/f drive and reduced motor; loads: the FMU's Morrell power and the table's Morrell-shaped
        # spline at w = 0 (identical model, spline interpolation error < 0.1 %): speed within 1e-4,
        # current and power within 1 %
        assert ya["speed_rad_s"] == pytest.approx(yb["speed_rad_s"], rel=1e-4)
        assert ya["stator_current_A"] == pytest.approx(yb["stator_current_A"], rel=1e-2)
        assert ya["electrical_power_W"] == pytest.approx(yb["electrical_power_W"], rel=1e-2)
    assert ya["speed_rad_s"] == pytest.approx(0.70 * wc, rel=2e-3)     # it followed the setpoint
    a.close()
    # the FMU loaded through its load_torque_N_m input by the importer's mill model (here 0.8 x the table,
    # read through the charge model at the holdup, so that the built-in Morrell load cannot pass): the same
    # drive as the Python one on that load. The torque is held over each 5 s step at its speed setpoint,
    # which the drive reaches in ~1 s: 1 %
    truth = MillSimulator(plant).plant
    fP = truth.through_charge(truth._fP)                 # (s, M, w) -> net power [W]
    a = FmuDrive(fmu, fidelity=0, substep_s=0.01,
                 power=lambda speed, M, w: 0.8 * float(fP(speed / wc, M, w)))
    b = ReducedDrive(truth, power=lambda s, M, w: 0.8 * fP(s, M, w))
    ya, yb = a.reset(0.72 * wc, M40), b.reset(0.72 * wc, M40)
    for sp in (0.74, 0.74, 0.70):
        ya, yb = a.advance(sp * wc, M40, 5.0), b.advance(sp * wc, M40, 5.0)
        assert ya["speed_rad_s"] == pytest.approx(yb["speed_rad_s"], rel=1e-4)
        assert ya["electrical_power_W"] == pytest.approx(yb["electrical_power_W"], rel=1e-2)
        assert ya["mill_power_W"] == pytest.approx(0.8 * float(fP(ya["speed_rad_s"] / wc, M40, 0.0)), rel=1e-2)
    a.close()
