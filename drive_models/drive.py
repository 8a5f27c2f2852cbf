"""Assembled drives: supply -> converter -> motor -> drive train -> mill load, as IOSystems.

Builders (all with inputs ``mill_speed_setpoint_rad_s`` [rad/s] and ``filling_fraction`` [-], and the
outputs of :data:`DRIVE_OUTPUTS`):

* :func:`vf_drive` with ``fidelity="dq"`` — V/f controller + converter (averaged or switching) + the
  5th-order dq motor in the synchronous frame of the controller + stiff drive train + mill load;
  7 states (8 with the switching converter, whose frame angle it needs).
* :func:`vf_drive` with ``fidelity="reduced"`` — the same controller and mechanics with the motor's
  electrical part replaced by its steady state (:func:`drive_models.motor.steady_state_dq`): 3 states,
  CasADi-compatible, for the controller's plant and hour-long scenarios.
* :func:`foc_drive` — rotor-flux-oriented vector control + converter + dq motor (10 or 11 states).

:func:`equilibrium` finds the steady state of any of them at a constant input (reduced model first,
then the fluxes from the dq equilibrium, then Newton on the whole right-hand side).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from milltwin.millbase.errors import InputError, SimulationError
from ._math import ns, unpack
from .drivetrain import DriveTrain, MillLoad, mechanical_rhs
from .motor import (SQRT2, SQRT3, InductionMotorParams, currents, electrical_rhs, electromagnetic_torque,
                    steady_state_dq, steady_state_fluxes)
from .system import IOSystem
from .vfd import (Converter, FocControl, VfControl, averaged_voltage, converter_for, foc_control, foc_control_for,
                  switching_voltage, vf_control_derivatives, vf_control_for, vf_voltage)

DRIVE_INPUTS = ("mill_speed_setpoint_rad_s", "filling_fraction")
DRIVE_OUTPUTS = (
    "mill_speed_rad_s", "motor_speed_rad_s", "electromagnetic_torque_N_m", "stator_current_A",
    "electrical_power_W", "mill_power_W", "stator_frequency_Hz", "stator_voltage_V", "mill_torque_N_m",
    "stator_copper_loss_W", "rotor_copper_loss_W", "friction_loss_W", "gear_loss_W",
)
"""Outputs of every drive: speeds [rad/s], torque [N m], rms stator current [A], converter output power
[W], charge power at the mill [W], stator frequency [Hz], rms line voltage [V], charge torque [N m] and the
loss terms of the power balance [W]."""
DRIVE_OUTPUT_DESCRIPTIONS = {
    "mill_speed_rad_s": "mill (drum) speed", "motor_speed_rad_s": "motor shaft speed",
    "electromagnetic_torque_N_m": "motor air-gap torque", "stator_current_A": "stator current, rms per phase",
    "electrical_power_W": "electrical power at the drive input", "mill_power_W": "power delivered to the charge",
    "stator_frequency_Hz": "stator (converter output) frequency", "stator_voltage_V": "stator voltage, rms line-to-line",
    "mill_torque_N_m": "charge torque at the mill", "stator_copper_loss_W": "stator copper loss",
    "rotor_copper_loss_W": "rotor copper loss", "friction_loss_W": "motor friction and windage loss",
    "gear_loss_W": "gearbox and ring-gear loss",
}
"""What each of :data:`DRIVE_OUTPUTS` is, in words (the FMUs' variable descriptions)."""

VF_DQ_STATES = ("psi_ds_Wb", "psi_qs_Wb", "psi_dr_Wb", "psi_qr_Wb", "motor_speed_rad_s",
                "frequency_command_rad_s", "slip_compensation_rad_s")
VF_REDUCED_STATES = ("motor_speed_rad_s", "frequency_command_rad_s", "slip_compensation_rad_s")
FOC_STATES = ("psi_ds_Wb", "psi_qs_Wb", "psi_dr_Wb", "psi_qr_Wb", "motor_speed_rad_s", "speed_reference_rad_s",
              "speed_integrator_A", "d_integrator_V", "q_integrator_V", "rotor_flux_estimate_Wb")


@dataclass(frozen=True)
class DriveParams:
    """Everything a drive's right-hand side needs.

    Parameters
    ----------
    motor : InductionMotorParams  The motor.
    drivetrain : DriveTrain  Gearbox and mill inertia.
    load : MillLoad  Charge torque from power.
    control : VfControl or FocControl  Controller settings.
    converter : Converter  Inverter (averaged or switching).
    """

    motor: InductionMotorParams
    drivetrain: DriveTrain
    load: MillLoad
    control: object
    converter: Converter

    def state_scale(self, states):
        """Typical magnitude of each state, for absolute tolerances."""
        m = self.motor
        psi = m.rated_phase_voltage_peak_V / m.rated_omega_e
        scale = {"motor_speed_rad_s": m.rated_speed_rad_s, "frequency_command_rad_s": m.rated_omega_e,
                 "slip_compensation_rad_s": m.rated_omega_e, "frame_angle_rad": 2 * math.pi,
                 "speed_reference_rad_s": m.rated_speed_rad_s, "speed_integrator_A": m.rated_current_A,
                 "d_integrator_V": m.rated_phase_voltage_peak_V, "q_integrator_V": m.rated_phase_voltage_peak_V,
                 "rotor_flux_estimate_Wb": psi}
        return np.array([scale.get(s, psi) for s in states])


def _mech(P: DriveParams, T_e, w_m, filling, M):
    d = P.drivetrain
    w_mill = w_m / d.gear_ratio
    T_mill = P.load.torque_N_m(w_mill, filling)
    return mechanical_rhs(T_e, w_m, T_mill, P.motor.rotor_inertia_kg_m2, P.motor.friction_N_m_s, d), w_mill, T_mill


def _outputs(P, M, w_m, w_mill, T_e, T_mill, i_peak, v_d, v_q, i_ds, i_qs, i_r2, w_e):
    m, d = P.motor, P.drivetrain
    p_e = 1.5 * (v_d * i_ds + v_q * i_qs)
    T_mill_tot = T_mill + d.mill_friction_N_m_s * w_mill
    gear_loss = T_mill_tot * w_mill * (1.0 / d.gear_efficiency - 1.0) + d.mill_friction_N_m_s * w_mill * w_mill
    return M.pack([
        w_mill, w_m, T_e, i_peak / SQRT2, p_e, T_mill * w_mill, w_e / (2.0 * math.pi),
        M.sqrt(v_d * v_d + v_q * v_q) * SQRT3 / SQRT2, T_mill,
        1.5 * m.stator_resistance_ohm * i_peak * i_peak, 1.5 * m.rotor_resistance_ohm * i_r2,
        m.friction_N_m_s * w_m * w_m, gear_loss,
    ])


# ------------------------------------------------------------------------------------------------
# V/f, dq motor
# ------------------------------------------------------------------------------------------------
def _vf_dq_core(t, x, u, P: DriveParams, switching: bool):
    M = ns(x, u)
    xs = unpack(x)
    psi, w_m, w_cmd, w_sc = xs[0:4], xs[4], xs[5], xs[6]
    w_set_mill, filling = unpack(u, 2)
    m, c, d = P.motor, P.control, P.drivetrain
    w_set = m.pole_pairs * d.gear_ratio * w_set_mill
    w_e, V = vf_voltage(w_cmd, w_sc, c, M)
    if switching:
        v_d, v_q = switching_voltage(t, xs[7], V, 0.0, P.converter, M)
    else:
        v_d, v_q = averaged_voltage(V, 0.0, P.converter, M)
    dpsi, (i_ds, i_qs, i_dr, i_qr) = electrical_rhs(psi, v_d, v_q, w_e, m.pole_pairs * w_m, m)
    T_e = electromagnetic_torque(psi[0], psi[1], i_ds, i_qs, m.pole_pairs)
    dw, w_mill, T_mill = _mech(P, T_e, w_m, filling, M)
    i_peak = M.sqrt(i_ds * i_ds + i_qs * i_qs)
    p_ref = 1.5 * V * i_ds                       # controller's power estimate from its own reference
    d_cmd, d_sc = vf_control_derivatives(w_set, w_cmd, w_sc, w_e, i_peak, p_ref, c, M)
    deriv = dpsi + [dw, d_cmd, d_sc] + ([w_e] if switching else [])
    return M, deriv, (w_m, w_mill, T_e, T_mill, i_peak, v_d, v_q, i_ds, i_qs, i_dr * i_dr + i_qr * i_qr, w_e)


def _rhs_and_output(core, switching):
    """The IOSystem right-hand side and output function of a drive core (one shared computation)."""
    def rhs(t, x, u, P):
        M, deriv, _ = core(t, x, u, P, switching)
        return M.pack(deriv)

    def out(t, x, u, P):
        M, _, o = core(t, x, u, P, switching)
        return _outputs(P, M, *o)

    return rhs, out


_vf_dq_rhs, _vf_dq_out = _rhs_and_output(_vf_dq_core, False)
_vf_sw_rhs, _vf_sw_out = _rhs_and_output(_vf_dq_core, True)


# ------------------------------------------------------------------------------------------------
# V/f, reduced (steady-state) motor
# ------------------------------------------------------------------------------------------------
def _vf_red_core(t, x, u, P: DriveParams):
    M = ns(x, u)
    w_m, w_cmd, w_sc = unpack(x, 3)
    w_set_mill, filling = unpack(u, 2)
    m, c, d = P.motor, P.control, P.drivetrain
    w_set = m.pole_pairs * d.gear_ratio * w_set_mill
    w_e, V = vf_voltage(w_cmd, w_sc, c, M)
    V, _ = averaged_voltage(V, 0.0, P.converter, M)
    T_e, i_peak, p_in, z_re = steady_state_dq(V, w_e, w_e - m.pole_pairs * w_m, m)
    dw, w_mill, T_mill = _mech(P, T_e, w_m, filling, M)
    d_cmd, d_sc = vf_control_derivatives(w_set, w_cmd, w_sc, w_e, i_peak, p_in, c, M)
    # rotor copper loss = air-gap power - internal mechanical power
    p_ag = T_e * w_e / m.pole_pairs
    i_r2 = (p_ag - T_e * w_m) / (1.5 * m.rotor_resistance_ohm)
    # equivalent dq currents in the voltage frame (v along d): i_d = P / (1.5 V)
    i_ds = p_in / (1.5 * M.fmax(V, 1e-9))
    return M, [dw, d_cmd, d_sc], (w_m, w_mill, T_e, T_mill, i_peak, V, 0.0, i_ds, 0.0, i_r2, w_e)


def _vf_red_rhs(t, x, u, P):
    M, deriv, _ = _vf_red_core(t, x, u, P)
    return M.pack(deriv)


def _vf_red_out(t, x, u, P):
    M, _, o = _vf_red_core(t, x, u, P)
    return _outputs(P, M, *o)


# ------------------------------------------------------------------------------------------------
# vector control
# ------------------------------------------------------------------------------------------------
def _foc_core(t, x, u, P: DriveParams, switching: bool):
    M = ns(x, u)
    xs = unpack(x)
    psi, w_m = xs[0:4], xs[4]
    w_ref, x_w, x_d, x_q, psi_hat = xs[5:10]
    w_set_mill, filling = unpack(u, 2)
    m, c, d = P.motor, P.control, P.drivetrain
    i_ds, i_qs, _, _ = currents(*psi, m)
    v_dr, v_qr, w_e, dctl = foc_control(d.gear_ratio * w_set_mill, w_ref, x_w, x_d, x_q, psi_hat, i_ds, i_qs, w_m, c, M)
    if switching:
        v_d, v_q = switching_voltage(t, xs[10], v_dr, v_qr, P.converter, M)
    else:
        v_d, v_q = averaged_voltage(v_dr, v_qr, P.converter, M)
    dpsi, (i_ds, i_qs, i_dr, i_qr) = electrical_rhs(psi, v_d, v_q, w_e, m.pole_pairs * w_m, m)
    T_e = electromagnetic_torque(psi[0], psi[1], i_ds, i_qs, m.pole_pairs)
    dw, w_mill, T_mill = _mech(P, T_e, w_m, filling, M)
    i_peak = M.sqrt(i_ds * i_ds + i_qs * i_qs)
    deriv = dpsi + [dw] + dctl + ([w_e] if switching else [])
    return M, deriv, (w_m, w_mill, T_e, T_mill, i_peak, v_d, v_q, i_ds, i_qs, i_dr * i_dr + i_qr * i_qr, w_e)


_foc_rhs, _foc_out = _rhs_and_output(_foc_core, False)
_foc_sw_rhs, _foc_sw_out = _rhs_and_output(_foc_core, True)


# ------------------------------------------------------------------------------------------------
# builders
# ------------------------------------------------------------------------------------------------
def vf_drive(motor: InductionMotorParams, drivetrain: DriveTrain, load: MillLoad, *, control: VfControl | None = None,
             converter: Converter | None = None, fidelity: str = "dq") -> IOSystem:
    """A V/f drive as an IOSystem.

    Parameters
    ----------
    motor, drivetrain, load : the components.
    control : VfControl or None  Default :func:`drive_models.vfd.vf_control_for` (motor).
    converter : Converter or None  Default averaged, V_dc = 1.05 sqrt(2) V_LL.
    fidelity : str  "dq" (5th-order motor) or "reduced" (steady-state motor; converter must be averaged).
    """
    control = vf_control_for(motor) if control is None else control
    converter = converter_for(motor) if converter is None else converter
    if not isinstance(control, VfControl):
        raise InputError("control", type(control).__name__, "must be a VfControl")
    P = DriveParams(motor, drivetrain, load, control, converter)
    if fidelity == "dq":
        if converter.kind == "switching":
            return IOSystem("vf_dq_switching", VF_DQ_STATES + ("frame_angle_rad",), DRIVE_INPUTS, DRIVE_OUTPUTS,
                            _vf_sw_rhs, _vf_sw_out, P, "V/f + switching PWM bridge + dq motor + drive train")
        return IOSystem("vf_dq", VF_DQ_STATES, DRIVE_INPUTS, DRIVE_OUTPUTS, _vf_dq_rhs, _vf_dq_out, P,
                        "V/f + averaged converter + dq motor + drive train")
    if fidelity == "reduced":
        if converter.kind != "averaged":
            raise InputError("converter.kind", converter.kind, "the reduced drive needs the averaged converter")
        return IOSystem("vf_reduced", VF_REDUCED_STATES, DRIVE_INPUTS, DRIVE_OUTPUTS, _vf_red_rhs, _vf_red_out, P,
                        "V/f + steady-state motor + drive train")
    raise InputError("fidelity", fidelity, "must be 'dq' or 'reduced'")


def foc_drive(motor: InductionMotorParams, drivetrain: DriveTrain, load: MillLoad, *, control: FocControl | None = None,
              converter: Converter | None = None) -> IOSystem:
    """A rotor-flux-oriented vector-controlled drive as an IOSystem (dq motor)."""
    converter = converter_for(motor) if converter is None else converter
    if control is None:
        control = foc_control_for(motor, drivetrain.inertia_at_motor_kg_m2(motor.rotor_inertia_kg_m2),
                                  converter.max_voltage_V)
    P = DriveParams(motor, drivetrain, load, control, converter)
    if converter.kind == "switching":
        return IOSystem("foc_dq_switching", FOC_STATES + ("frame_angle_rad",), DRIVE_INPUTS, DRIVE_OUTPUTS,
                        _foc_sw_rhs, _foc_sw_out, P, "RFOC + switching PWM bridge + dq motor + drive train")
    return IOSystem("foc_dq", FOC_STATES, DRIVE_INPUTS, DRIVE_OUTPUTS, _foc_rhs, _foc_out, P,
                    "RFOC + averaged converter + dq motor + drive train")


def vf_reduced_guess(P: DriveParams, u, M):
    """Start of the V/f equilibrium search: ``[motor speed, slip compensation]`` from the load torque at the
    set speed and the rated slip (numbers or CasADi symbols, namespace ``M``)."""
    m, d = P.motor, P.drivetrain
    w_mill, filling = u[0], u[1]
    T_guess = P.load.torque_N_m(w_mill, filling) / (d.gear_ratio * d.gear_efficiency)
    return [w_mill * d.gear_ratio, m.rated_slip * m.rated_omega_e * T_guess / m.rated_torque_N_m]


def vf_flux_guess(P: DriveParams, u, z_red, M):
    """The dq V/f equilibrium's start ``[psi (4), motor speed, slip compensation]`` from the reduced
    equilibrium ``z_red = [motor speed, slip compensation]``: the fluxes of the steady electrical circuit."""
    m, d = P.motor, P.drivetrain
    w_set = m.pole_pairs * d.gear_ratio * u[0]
    w_e, V = vf_voltage(w_set, z_red[1], P.control, M)
    psi = steady_state_fluxes(V, 0.0, w_e, m.pole_pairs * z_red[0], m)
    return [psi[0], psi[1], psi[2], psi[3], z_red[0], z_red[1]]


def foc_guess(P: DriveParams, u, M):
    """Start of the field-oriented equilibrium search: the ideal rotor-flux-oriented steady state, all states
    but the speed reference (which equals the motor speed)."""
    m, d, c = P.motor, P.drivetrain, P.control
    w_m = u[0] * d.gear_ratio
    T_load = P.load.torque_N_m(u[0], u[1]) / (d.gear_ratio * d.gear_efficiency) + m.friction_N_m_s * w_m
    i_d = c.flux_current_A
    i_q = T_load / c.torque_constant_N_m_per_A
    psi_r = m.magnetizing_H * i_d
    sL = m.sigma * m.Ls
    return [sL * i_d + m.magnetizing_H / m.Lr * psi_r, sL * i_q, psi_r, 0.0, w_m, i_q,
            m.stator_resistance_ohm * i_d, m.stator_resistance_ohm * i_q, psi_r]


def equilibrium_stages(system: IOSystem):
    """The equilibrium search of a drive as a chain of root-finding stages, shared by :func:`equilibrium`
    (scipy's ``fsolve``) and the native FMU (Newton in C on the same residuals).

    Returns ``(stages, embed)``: each stage is ``(names, guess, residual)``: the names of its unknowns, and ``guess(u, z_prev, M) -> z0`` (the
    previous stage's root, None for the first) and ``residual(z, u, M) -> r`` of the same length;
    ``embed(z, u, M) -> x`` makes the last root a full state. ``u = (mill_speed_setpoint_rad_s,
    filling_fraction)``; a switching drive's equilibrium is the averaged one with frame angle 0.
    """
    P: DriveParams = system.params
    m, d = P.motor, P.drivetrain
    avg = replace(P.converter, kind="averaged")
    switching = P.converter.kind == "switching"
    tail = [0.0] if switching else []
    w_set = lambda u: m.pole_pairs * d.gear_ratio * u[0]
    if isinstance(P.control, VfControl):
        red = vf_drive(m, d, P.load, control=P.control, converter=avg, fidelity="reduced")

        def red_res(z, u, M):
            dx = unpack(red.updfcn(0.0, M.pack([z[0], w_set(u), z[1]]), M.pack([u[0], u[1]]), red.params))
            return [dx[0], dx[2]]

        stages = [(("motor_speed_rad_s", "slip_compensation_rad_s"), lambda u, _z, M: vf_reduced_guess(P, u, M),
                   red_res)]
        if tuple(system.states) == VF_REDUCED_STATES:
            return stages, lambda z, u, M: [z[0], w_set(u), z[1]]
        full = vf_drive(m, d, P.load, control=P.control, converter=avg)

        def full_res(z, u, M):
            x = M.pack([z[0], z[1], z[2], z[3], z[4], w_set(u), z[5]])
            dx = unpack(full.updfcn(0.0, x, M.pack([u[0], u[1]]), full.params))
            return [dx[i] for i in (0, 1, 2, 3, 4, 6)]

        stages.append((VF_DQ_STATES[:5] + VF_DQ_STATES[6:], lambda u, z, M: vf_flux_guess(P, u, z, M), full_res))
        return stages, lambda z, u, M: [z[0], z[1], z[2], z[3], z[4], w_set(u), z[5]] + tail
    # the speed reference sits at the set speed; Newton on the other states
    foc = foc_drive(m, d, P.load, control=P.control, converter=avg)
    idx = (0, 1, 2, 3, 4, 6, 7, 8, 9)
    w_ref = lambda u: u[0] * d.gear_ratio
    insert = lambda z, u: list(z[:5]) + [w_ref(u)] + list(z[5:])

    def foc_res(z, u, M):
        dx = unpack(foc.updfcn(0.0, M.pack(insert(z, u)), M.pack([u[0], u[1]]), foc.params))
        return [dx[i] for i in idx]

    return [(tuple(FOC_STATES[i] for i in idx), lambda u, _z, M: foc_guess(P, u, M), foc_res)], lambda z, u, M: insert(z, u) + tail


def equilibrium(system: IOSystem, u) -> np.ndarray:
    """Steady state of a drive at constant input ``u = (mill_speed_setpoint_rad_s, filling_fraction)``
    (the stages of :func:`equilibrium_stages`, each solved by scipy's ``fsolve``).

    For switching drives the averaged equilibrium is returned with frame angle 0.
    """
    from scipy.optimize import fsolve

    M = ns(0.0)
    u = [float(v) for v in np.asarray(u, dtype=float)]
    stages, embed = equilibrium_stages(system)
    z = None
    for k, (_names, guess, residual) in enumerate(stages):
        z0 = [float(v) for v in guess(u, z, M)]
        f = lambda zz: np.asarray(residual(list(zz), u, M), dtype=float)
        z, info, ier, _ = fsolve(f, z0, xtol=1e-13, full_output=True)
        if k == 0 and isinstance(system.params.control, VfControl):
            # xtol 1e-13 is often below what the residual's rounding allows (small motors): accept the point
            # when the residual fell by 1e-9 of its start, refuse it otherwise
            r0, r = float(np.max(np.abs(f(z0)))), float(np.max(np.abs(info["fvec"])))
            if ier != 1 and not r <= 1e-9 * max(r0, 1e-300):
                raise SimulationError(f"drive equilibrium at {u[0]:g} rad/s not found: residual {r:.3g} "
                                      f"(start {r0:.3g})")
        z = z.tolist()
    return np.array(embed(z, u, M), dtype=float)


def seed003_vf_drive(fidelity: str = "dq", converter: str = "averaged", liner_wear_state: float = 0.0,
                     **control_overrides) -> IOSystem:
    """The seed-003 main drive (fitted 4 MW motor, geared mill, Morrell load) under V/f control."""
    from .drivetrain import seed003_drivetrain, seed003_load
    from .motor import motor

    m = motor("seed003_main_drive")
    conv = converter_for(m, kind=converter)
    return vf_drive(m, seed003_drivetrain(liner_wear_state), seed003_load(liner_wear_state),
                    control=vf_control_for(m, **control_overrides), converter=conv, fidelity=fidelity)
