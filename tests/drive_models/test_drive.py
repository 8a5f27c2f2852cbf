"""Assembled drives: energy balance, V/f start-up of the 4 MW drive, ramp following, current limit,
reduced vs dq, vector control, switching converter, CasADi and python-control wiring, mill inertia."""
import math

import numpy as np
import pytest

from milltwin.millbase.errors import InputError
from milltwin.drive_models.drive import equilibrium, foc_drive, seed003_vf_drive
from milltwin.drive_models.drivetrain import (SEED003_MILL, DriveTrain, MillGeometry, MillLoad, mill_inertia,
                                     seed003_drivetrain, seed003_load)
from milltwin.drive_models.motor import motor
from milltwin.drive_models.system import simulate, simulate_fixed_step

RPM = 2 * math.pi / 60
W_NOM = 13.69 * RPM           # seed 003 mill speed
W_LOW = 12.74 * RPM           # seed 003's recalculated speed for the first liner type
U_NOM = np.array([W_NOM, 0.42])


@pytest.fixture(scope="module")
def vf():
    return seed003_vf_drive()


@pytest.mark.parametrize("fidelity", ["dq", "reduced"])
def test_energy_balance_in_steady_state(vf, fidelity):
    sys_ = vf if fidelity == "dq" else seed003_vf_drive("reduced")
    # settle by integration from the equilibrium guess (so the balance is not an identity of the solver)
    x0 = equilibrium(sys_, U_NOM)
    res = simulate(sys_, (0, 5.0), x0, U_NOM, method="LSODA", rtol=1e-9)
    y = dict(zip(sys_.outputs, res.y[:, -1]))
    p_in = y["electrical_power_W"]
    p_out = y["mill_power_W"] + y["stator_copper_loss_W"] + y["rotor_copper_loss_W"] + y["friction_loss_W"] \
        + y["gear_loss_W"]
    # 0.5 % is the required bound; measured imbalance ~1e-14 (the terms are computed independently:
    # converter power from v.i, copper losses from currents, mill power from the load torque)
    assert p_in == pytest.approx(p_out, rel=5e-3)
    assert abs(p_in - p_out) / p_in < 1e-6
    assert 2.3e6 < y["mill_power_W"] < 2.6e6      # Morrell at the seed's mill: ~2.45 MW


def test_vf_startup_reaches_setpoint_within_current_limit(vf):
    res = simulate(vf, (0, 40.0), np.zeros(vf.nstates), U_NOM, method="LSODA", rtol=1e-6,
                   t_eval=np.linspace(0, 40, 4001))
    w = res["mill_speed_rad_s"]
    I = res["stator_current_A"]
    I_lim = vf.params.control.current_limit_A
    # reaches the setpoint: within 0.1 % after the 25 s ramp (slip compensation leaves +0.036 %)
    assert w[-1] == pytest.approx(W_NOM, rel=1e-3)
    assert np.all(np.abs(w[res.t > 30] / W_NOM - 1) < 1e-3)
    # the ramp is 2 Hz/s: 50.3 Hz takes 25 s; reached 99 % at 24.7 s
    assert 20.0 < res.t[np.argmax(w > 0.99 * W_NOM)] < 28.0
    assert I.max() < I_lim                  # measured 392 A against 670.5 A
    # no backward rotation and no speed oscillation on the way up
    assert w.min() > -1e-3 * W_NOM
    assert np.all(np.diff(w) > -1e-4 * W_NOM)


def test_vf_fast_ramp_is_held_by_current_limit():
    # 10 Hz/s would need ~1.9 x rated current for the mill inertia; the limiter stretches the ramp
    sys_ = seed003_vf_drive(ramp_rate_Hz_s=10.0)
    res = simulate(sys_, (0, 20.0), np.zeros(sys_.nstates), U_NOM, method="LSODA", rtol=1e-6,
                   t_eval=np.linspace(0, 20, 4001))
    I = res["stator_current_A"]
    c = sys_.params.control
    assert I.max() < c.current_limit_A                              # measured 645.6 A < 670.5 A
    assert I.max() > c.current_limit_threshold * c.current_limit_A  # the limiter did act (threshold 603 A)
    assert res["mill_speed_rad_s"][-1] == pytest.approx(W_NOM, rel=1e-3)


def test_speed_follows_setpoint_ramp(vf):
    # setpoint ramp 12.74 -> 14.86 rpm (seed 003's speeds for liner types 1 and 3) over 20 s
    x0 = equilibrium(vf, [W_LOW, 0.42])
    w1 = 14.86 * RPM

    def sp(t):
        return W_LOW + (w1 - W_LOW) * min(max(t - 1.0, 0.0) / 20.0, 1.0)

    res = simulate(vf, (0, 30.0), x0, lambda t: np.array([sp(t), 0.42]), method="LSODA", rtol=1e-7,
                   t_eval=np.linspace(0, 30, 3001))
    err = np.abs(res["mill_speed_rad_s"] - np.array([sp(t) for t in res.t])) / W_NOM
    # stated error: within 0.5 % of the nominal speed during the ramp (measured max 0.15 %: slip lag of
    # the 1 s slip-compensation filter plus the 0.1 s ramp smoothing) and 0.1 % after it (measured 0.07 %)
    assert err.max() < 5e-3
    assert err[res.t > 25].max() < 1e-3


def test_reduced_drive_tracks_dq_drive_on_speed_step(vf):
    red = seed003_vf_drive("reduced")
    u = lambda t: np.array([W_LOW if t < 0.5 else W_NOM, 0.42])
    te = np.linspace(0, 6, 601)
    a = simulate(vf, (0, 6), equilibrium(vf, [W_LOW, 0.42]), u, t_eval=te, rtol=1e-8)
    b = simulate(red, (0, 6), equilibrium(red, [W_LOW, 0.42]), u, t_eval=te, rtol=1e-8)
    # the reduced model neglects the stator and rotor flux transients (tau_r = 1.4 s against a 2 s speed
    # change): speed error below 0.5 % of nominal (measured 0.11 %), identical steady state
    assert np.max(np.abs(a["mill_speed_rad_s"] - b["mill_speed_rad_s"])) / W_NOM < 5e-3
    assert a["mill_speed_rad_s"][-1] == pytest.approx(b["mill_speed_rad_s"][-1], rel=1e-6)


def test_vector_control_speed_step():
    m = motor("seed003_main_drive")
    f = foc_drive(m, seed003_drivetrain(), seed003_load())
    x0 = equilibrium(f, [W_LOW, 0.42])
    assert np.abs(f.dynamics(0, x0, np.array([W_LOW, 0.42]))).max() < 1e-6
    u = lambda t: np.array([W_LOW if t < 0.5 else W_NOM, 0.42])
    res = simulate(f, (0, 8), x0, u, t_eval=np.linspace(0, 8, 801), rtol=1e-7)
    w = res["mill_speed_rad_s"]
    # speed loop at 5 rad/s bandwidth with PI zero at 1.25 rad/s: overshoot below 1 % (measured 0.48 %),
    # settles to the setpoint exactly (integral action), current inside the limit
    assert w.max() < 1.01 * W_NOM
    assert w[-1] == pytest.approx(W_NOM, rel=1e-3)
    assert res["stator_current_A"].max() < f.params.control.current_limit_A


def test_switching_converter_averages_to_the_averaged_model(vf):
    sw = seed003_vf_drive(converter="switching")
    x0 = equilibrium(sw, U_NOM)
    # 1 kHz carrier, 10 us RK4 steps (100 per carrier period), 40 ms = two periods of 50 Hz
    res = simulate_fixed_step(sw, 0.04, 1e-5, x0, U_NOM, scheme="rk4")
    assert res.info["stable"]
    T = res["electromagnetic_torque_N_m"]
    T_avg = vf.output(0, equilibrium(vf, U_NOM), U_NOM)[2]
    # PWM ripple averages out: mean torque within 2 % (measured 0.87 %; the rest is the
    # first-order error of sampling the switching instants at 10 us steps); ripple is present
    assert T.mean() == pytest.approx(T_avg, rel=0.02)
    assert T.std() > 1e-3 * T_avg


def test_casadi_reduced_drive_matches_numpy():
    ca = pytest.importorskip("casadi")
    red = seed003_vf_drive("reduced")
    f, h = red.to_casadi()
    x = equilibrium(red, U_NOM) * np.array([0.97, 0.99, 1.1])
    u = np.array([W_NOM * 1.02, 0.40])
    # both use the same linear table interpolation: agreement to rounding
    np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), red.dynamics(0, x, u), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.asarray(h(x, u)).ravel(), red.output(0, x, u), rtol=1e-9, atol=1e-6)
    # and the Jacobian exists (the NMPC needs it)
    xs, us = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    J = ca.Function("J", [xs, us], [ca.jacobian(f(xs, us), xs)])
    assert np.all(np.isfinite(np.asarray(J(x, u))))


def test_casadi_dq_drive_matches_numpy(vf):
    f, _ = vf.to_casadi()
    x = equilibrium(vf, U_NOM) * 1.01
    np.testing.assert_allclose(np.asarray(f(x, U_NOM)).ravel(), vf.dynamics(0, x, U_NOM), rtol=1e-9, atol=1e-6)


def test_python_control_wiring():
    red = seed003_vf_drive("reduced")
    nl = red.to_control()
    assert nl.nstates == 3 and nl.ninputs == 2
    x = equilibrium(red, U_NOM)
    np.testing.assert_allclose(nl._rhs(0.0, x, U_NOM), red.dynamics(0, x, U_NOM))


def test_mill_inertia_from_geometry_and_liner_wear():
    new = mill_inertia(SEED003_MILL, 0.0)
    worn = mill_inertia(SEED003_MILL, 1.0)
    # charge mass of the seed's mill at 42 % filling: 275-285 t of balls in the paper; this is bulk
    # ball bed 4680 kg/m^3 in the inside-liner volume
    assert 260e3 < new.charge_mass_kg < 300e3
    # liner mass falls by the wearable share (60 %) as the liners wear
    assert worn.liner_mass_kg == pytest.approx(0.4 * new.liner_mass_kg, rel=1e-12)
    assert worn.liner_kg_m2 < new.liner_kg_m2
    # thin-shell limit: a 1 mm shell has I = m R^2 within 0.1 %
    g = MillGeometry(shell_inside_diameter_m=2.0, length_m=1.0, shell_thickness_m=1e-3, liner_thickness_m=0.0,
                     ends_mass_kg=0.0, ends_radius_of_gyration_m=0.0, charge_filling_fraction=0.0,
                     charge_bulk_density_kg_m3=0.0, effective_length_m=1.0)
    I = mill_inertia(g)
    assert I.shell_kg_m2 == pytest.approx(I.shell_mass_kg * 1.0005**2, rel=1e-3)
    # half-full charge (J = 0.5, a half disc): I = rho L pi R^4 / 4
    g2 = MillGeometry(shell_inside_diameter_m=2.0, length_m=1.0, shell_thickness_m=1e-3, liner_thickness_m=0.0,
                      ends_mass_kg=0.0, ends_radius_of_gyration_m=0.0, charge_filling_fraction=0.5,
                      charge_bulk_density_kg_m3=1000.0, effective_length_m=1.0)
    assert mill_inertia(g2).charge_kg_m2 == pytest.approx(1000.0 * math.pi / 4, rel=1e-9)
    # worn liners: lower inertia referred to the motor
    assert seed003_drivetrain(1.0).mill_inertia_kg_m2 < seed003_drivetrain(0.0).mill_inertia_kg_m2


def test_load_from_power_callable_and_morrell_fallback():
    load = seed003_load()
    from milltwin.millbase.empirical import critical_speed_rad_s, morrell_net_power_W

    D = SEED003_MILL.inside_diameter_m()
    phi = W_NOM / float(critical_speed_rad_s(D))
    ref = float(morrell_net_power_W(D, 6.0, 0.423, phi, 4680.0))
    # tabulated Morrell within 0.1 % of the direct evaluation between grid points (measured 0.01 %)
    assert load.power(W_NOM, 0.423) == pytest.approx(ref, rel=1e-3)
    assert load.torque_N_m(0.0, 0.42) == 0.0
    # any power callable: constant 1 MW gives T = P / w away from standstill
    const = MillLoad(lambda w, J: 1.0e6)
    assert const.torque_N_m(1.0, 0.3) == pytest.approx(1.0e6, rel=1e-4)


@pytest.mark.parametrize("kw, field", [
    (dict(gear_ratio=-1.0), "gear_ratio"), (dict(gear_efficiency=1.1), "gear_efficiency"),
    (dict(mill_inertia_kg_m2=0.0), "mill_inertia_kg_m2"),
])
def test_bad_drivetrain_refused(kw, field):
    base = dict(gear_ratio=10.0, gear_efficiency=0.98, gear_inertia_kg_m2=0.0, mill_inertia_kg_m2=1e6)
    base.update(kw)
    with pytest.raises(InputError) as e:
        DriveTrain(**base)
    assert e.value.field == field


def test_bad_drive_options_refused():
    with pytest.raises(InputError) as e:
        seed003_vf_drive("nope")
    assert e.value.field == "fidelity"
    with pytest.raises(InputError) as e:
        seed003_vf_drive("reduced", converter="switching")
    assert e.value.field == "converter.kind"
    with pytest.raises(InputError) as e:
        seed003_vf_drive(slip_compensation_gain=2.0)
    assert e.value.field == "slip_compensation_gain"
    with pytest.raises(InputError) as e:
        SEED003_MILL.liner_inner_radius_m(1.5)
    assert e.value.field == "liner_wear_state"
