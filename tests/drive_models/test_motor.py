"""Induction motor: dq model against the equivalent circuit, published MSL data, nameplate fit, bad input."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from milltwin.millbase.errors import InputError
from milltwin.drive_models.motor import (MSL_AIM_SQUIRREL_CAGE, SEED003_NAMEPLATE, InductionMotorParams, Nameplate,
                                breakdown_torque_N_m, electrical_rhs, electromagnetic_torque, equivalent_circuit,
                                fit_nameplate, motor, motor_system, rated_operating_point, steady_state_dq)
from milltwin.drive_models.system import simulate

SQRT3 = math.sqrt(3.0)


def _dq_locked_rotor_steady_torque(m, speed_rad_s, t_end):
    """Integrate the electrical dq equations (synchronous frame, speed held) to steady state."""
    V = m.rated_phase_voltage_peak_V
    w_e = m.rated_omega_e
    w_r = m.pole_pairs * speed_rad_s

    def f(t, psi):
        d, _ = electrical_rhs(psi, V, 0.0, w_e, w_r, m)
        return d

    sol = solve_ivp(f, (0, t_end), np.zeros(4), method="LSODA", rtol=1e-10, atol=1e-10)
    psi = sol.y[:, -1]
    _, (i_ds, i_qs, _, _) = electrical_rhs(psi, V, 0.0, w_e, w_r, m)
    return electromagnetic_torque(psi[0], psi[1], i_ds, i_qs, m.pole_pairs), math.hypot(i_ds, i_qs) / math.sqrt(2)


@pytest.mark.parametrize("name", ["msl_aim_squirrel_cage", "seed003_main_drive"])
def test_dq_torque_speed_curve_equals_equivalent_circuit(name):
    m = motor(name)
    w_sync = m.synchronous_speed_rad_s
    # slips from motoring at rated through breakdown to locked rotor, and one generating point
    slips = [-0.01, 0.005, m.rated_slip, 0.05, 0.1, 0.3, 0.6, 1.0]
    t_end = 30.0 * max(m.rotor_time_constant_s, m.stator_transient_time_constant_s)
    for s in slips:
        w = (1.0 - s) * w_sync
        T_dq, I_dq = _dq_locked_rotor_steady_torque(m, w, t_end)
        op = equivalent_circuit(m, m.rated_voltage_V / SQRT3, m.rated_frequency_Hz, w)
        # 0.5 % is the required bound; the transient has decayed by e^-30, so the agreement is ~1e-8
        assert T_dq == pytest.approx(op.torque_N_m, rel=5e-3), s
        assert I_dq == pytest.approx(op.stator_current_A, rel=5e-3), s
        # the real-arithmetic steady state used by the reduced drive is the same circuit (to rounding)
        T_ss, i_pk, _, _ = steady_state_dq(m.rated_phase_voltage_peak_V, m.rated_omega_e,
                                           s * m.rated_omega_e, m)
        assert T_ss == pytest.approx(op.torque_N_m, rel=1e-9)


def test_msl_default_machine_reproduces_its_published_nominal_point():
    # MSL example AIMC_DOL: nominal load 161.4 N m at 1440.45 rpm for the AIM_SquirrelCageData defaults,
    # whose nominal current is 100 A at 100 V / 50 Hz. The torque is printed with 4 digits (0.05 %).
    m = MSL_AIM_SQUIRREL_CAGE
    op = equivalent_circuit(m, 100.0, 50.0, 1440.45 * 2 * math.pi / 60)
    assert op.torque_N_m == pytest.approx(161.4, rel=5e-4)
    assert op.stator_current_A == pytest.approx(100.0, rel=1e-3)     # nominal current (rounded value)


def test_seed003_fit_reproduces_nameplate_in_equivalent_circuit():
    m = motor("seed003_main_drive")
    r = rated_operating_point(m)
    # the fit is exact by construction (residual < 1e-6); the required bound is 2 %
    assert r["output_power_W"] == pytest.approx(4.0e6, rel=0.02)
    assert r["stator_current_A"] == pytest.approx(447.0, rel=0.02)
    assert r["speed_rpm"] == pytest.approx(150.0, rel=0.02)
    assert r["efficiency"] == pytest.approx(0.965, rel=1e-6)
    assert breakdown_torque_N_m(m, 6000 / SQRT3, 50.5) / m.rated_torque_N_m == pytest.approx(2.0, rel=1e-6)


def test_seed003_fit_reproduces_nameplate_in_dq_simulation():
    """The 5th-order motor on the grid at rated V/f, loaded with rated torque, settles at the nameplate."""
    m = motor("seed003_main_drive")
    sys_ = motor_system(m)
    T_load = m.rated_torque_N_m        # shaft torque; friction is inside the motor model
    u = np.array([m.rated_phase_voltage_peak_V, 0.0, m.rated_omega_e, T_load])
    x0 = np.zeros(5)
    x0[4] = m.rated_speed_rad_s
    res = simulate(sys_, (0.0, 20.0), x0, u, method="LSODA", rtol=1e-8, t_eval=np.linspace(0, 20, 201))
    w = res["motor_speed_rad_s"][-1]
    P_shaft = T_load * w
    I = res["stator_current_A"][-1]
    # 2 % is the required bound; measured agreement ~1e-6 (fit exact, transient decayed)
    assert w * 60 / (2 * math.pi) == pytest.approx(150.0, rel=0.02)
    assert I == pytest.approx(447.0, rel=0.02)
    assert P_shaft == pytest.approx(4.0e6, rel=0.02)


def test_fit_recovers_msl_parameters_from_its_own_nameplate():
    """Round trip: nameplate computed from the MSL circuit (with its breakdown torque and locked-rotor
    current), fitted back. The fit must reproduce the nameplate; the parameters come back closely too."""
    q = MSL_AIM_SQUIRREL_CAGE
    w_n = 1440.45 * 2 * math.pi / 60
    op = equivalent_circuit(q, 100.0, 50.0, w_n)
    Tb = breakdown_torque_N_m(q, 100.0, 50.0)
    lr = equivalent_circuit(q, 100.0, 50.0, 0.0)
    n = Nameplate(rated_power_W=op.torque_N_m * w_n, rated_voltage_V=100 * SQRT3, rated_current_A=op.stator_current_A,
                  rated_speed_rpm=1440.45, rated_frequency_Hz=50.0, pole_pairs=2,
                  efficiency=op.torque_N_m * w_n / op.input_power_W, power_factor=op.power_factor,
                  breakdown_torque_ratio=Tb / op.torque_N_m,
                  locked_rotor_current_ratio=lr.stator_current_A / op.stator_current_A,
                  friction_windage_fraction=0.0, rotor_inertia_kg_m2=0.29)
    m = fit_nameplate(n)
    r = rated_operating_point(m)
    assert r["output_power_W"] == pytest.approx(n.rated_power_W, rel=0.02)
    assert r["stator_current_A"] == pytest.approx(n.rated_current_A, rel=0.02)
    assert r["speed_rpm"] == pytest.approx(1440.45, rel=0.02)
    assert breakdown_torque_N_m(m, 100.0, 50.0) == pytest.approx(Tb, rel=1e-6)
    assert equivalent_circuit(m, 100.0, 50.0, 0.0).stator_current_A == pytest.approx(lr.stator_current_A, rel=1e-6)
    # Resistances, magnetizing and total leakage inductance come back within 2 % (measured: Rs exact, Rr
    # +1.7 %, Lm +0.8 %, total leakage < 0.1 %). The stator/rotor leakage split is not identifiable from
    # breakdown torque and locked-rotor current (a near one-parameter family of roots; measured split
    # 0.38 instead of 0.5), so it is not asserted.
    assert m.stator_resistance_ohm == pytest.approx(q.stator_resistance_ohm, rel=0.02)
    assert m.rotor_resistance_ohm == pytest.approx(q.rotor_resistance_ohm, rel=0.02)
    assert m.magnetizing_H == pytest.approx(q.magnetizing_H, rel=0.02)
    assert m.stator_leakage_H + m.rotor_leakage_H == pytest.approx(q.stator_leakage_H + q.rotor_leakage_H, rel=0.02)


def _params(**kw):
    base = dict(stator_resistance_ohm=0.03, rotor_resistance_ohm=0.04, stator_leakage_H=3e-4, rotor_leakage_H=3e-4,
                magnetizing_H=9e-3, pole_pairs=2, rotor_inertia_kg_m2=0.29, friction_N_m_s=0.0,
                rated_voltage_V=173.2, rated_frequency_Hz=50.0, rated_current_A=100.0, rated_power_W=24e3,
                rated_speed_rad_s=150.8)
    base.update(kw)
    return InductionMotorParams(**base)


@pytest.mark.parametrize("field, value", [
    ("stator_resistance_ohm", -0.1), ("rotor_resistance_ohm", 0.0), ("magnetizing_H", -1.0),
    ("rated_speed_rad_s", 160.0),          # above synchronous 157.08 rad/s: slip < 0
    ("pole_pairs", 0),
])
def test_bad_motor_parameters_are_refused_naming_the_field(field, value):
    with pytest.raises(InputError) as e:
        _params(**{field: value})
    assert e.value.field == field
    assert field in str(e.value)


@pytest.mark.parametrize("field, value, words", [
    ("rated_speed_rpm", 152.0, "slip"),        # above 151.5 rpm synchronous: slip < 0
    ("rated_speed_rpm", 0.0, "> 0"),
    ("efficiency", 1.2, "(0, 1)"),
    ("power_factor", 0.6, "inconsistent nameplate"),   # sqrt3 V I eta pf = 2.69 MW, not 4 MW
    ("rated_current_A", 300.0, "inconsistent nameplate"),  # implies pf 1.33
    ("breakdown_torque_ratio", 0.8, "> 1"),
])
def test_bad_nameplate_is_refused_naming_the_field(field, value, words):
    kw = {f: getattr(SEED003_NAMEPLATE, f) for f in SEED003_NAMEPLATE.__dataclass_fields__}
    kw[field] = value
    with pytest.raises(InputError) as e:
        Nameplate(**kw)
    assert e.value.field == field
    assert words in str(e.value)


def test_unreachable_breakdown_torque_is_refused():
    kw = {f: getattr(SEED003_NAMEPLATE, f) for f in SEED003_NAMEPLATE.__dataclass_fields__}
    kw["breakdown_torque_ratio"] = 40.0      # needs a leakage the rated power factor cannot allow
    with pytest.raises(InputError) as e:
        fit_nameplate(Nameplate(**kw))
    assert e.value.field == "breakdown_torque_ratio"
    assert "inconsistent nameplate" in str(e.value)


def test_unknown_motor_name():
    with pytest.raises(InputError) as e:
        motor("nope")
    assert e.value.field == "motor"
