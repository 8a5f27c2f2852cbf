"""Squirrel-cage induction motor: 5th-order dq model, steady-state equivalent circuit, nameplate fit.

Models
------
* :func:`electrical_rhs` — the 4th-order electrical part of the dq model with stator and rotor flux
  linkages as states, in a reference frame turning at an arbitrary electrical speed ``omega_frame``
  (Krause, Wasynczuk & Sudhoff, *Analysis of Electric Machinery and Drive Systems*, 2nd ed., sec. 4.5,
  eqs. 4.5-20..4.5-27 in flux-linkage form, and eq. 4.6-2 for torque). Amplitude-invariant Park
  transform: a balanced set of phase voltages of peak ``V`` gives ``|v_dq| = V``; torque is
  ``T_e = 3/2 p (psi_ds i_qs - psi_qs i_ds)``. With the fifth state, the rotor's mechanical speed, it is
  the 5th-order model (:func:`motor_system`).
* :func:`equivalent_circuit` — the per-phase T-equivalent circuit (IEEE Std 112-2017, sec. 3 and
  fig. 1 without the core-loss branch; Krause sec. 4.9) at any slip, in rms phasors.
* :func:`steady_state_dq` — the same steady state in real arithmetic (works with CasADi symbols), used
  by the reduced drive.
* :func:`fit_nameplate` — parameters from a nameplate (rated power, voltage, current, speed,
  frequency, pole pairs, efficiency and power factor, optionally breakdown torque and locked-rotor
  current), in the spirit of the "manufacturer data" methods reviewed by Pedra, Sainz & Córcoles
  (IEEE Trans. Power Systems 2004) and IEEE Std 112 leakage splits.

Named parameter sets (:data:`MOTORS`, :func:`motor`)
----------------------------------------------------
* ``"seed003_main_drive"`` — the SAG-mill main drive of seed 003 (4000 kW, 6 kV, 447 A, 150 rpm), fitted
  from its nameplate by :func:`fit_nameplate`; the frequency, pole pairs, efficiency, breakdown torque and
  inertia are assumptions stated in :data:`SEED003_NAMEPLATE`.
* ``"msl_aim_squirrel_cage"`` — the default data of the Modelica Standard Library's squirrel-cage
  induction machine (``Modelica.Electrical.Machines.Utilities.ParameterRecords.AIM_SquirrelCageData``,
  MSL 3.2): 100 V per phase, 50 Hz, p = 2, Rs = 0.03 ohm, Rr = 0.04 ohm, Lssigma = Lrsigma =
  3 (1 - sqrt(1 - 0.0667)) / (2 pi 50) H, Lm = 3 sqrt(1 - 0.0667) / (2 pi 50) H, Jr = 0.29 kg m^2. The
  MSL examples (AIMC_DOL) load it with 161.4 N m at 1440.45 rpm (its nominal point).

Core loss is not modelled (no iron-loss branch); a nameplate's iron loss is lumped into the stator
resistance by :func:`fit_nameplate`. Friction and windage are a viscous torque ``B omega_m``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError
from ._math import ns, unpack

SQRT2 = math.sqrt(2.0)
SQRT3 = math.sqrt(3.0)

ELECTRICAL_STATES = ("psi_ds_Wb", "psi_qs_Wb", "psi_dr_Wb", "psi_qr_Wb")
"""States of the electrical part, flux linkages in the dq frame (amplitude invariant) [Wb]."""


def _positive(field_name, value, unit="", allow_zero=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(field_name, value, f"must be a number{' [' + unit + ']' if unit else ''}") from None
    if not math.isfinite(v) or (v < 0 if allow_zero else v <= 0):
        raise InputError(field_name, value, f"must be {'>= 0' if allow_zero else '> 0'}{' ' + unit if unit else ''}")
    return v


@dataclass(frozen=True)
class InductionMotorParams:
    """Parameters of a three-phase squirrel-cage induction motor (rotor quantities referred to the stator).

    ========================== ========= ===================================================
    Parameter                  Unit      Description
    ========================== ========= ===================================================
    stator_resistance_ohm      ohm       per-phase stator resistance R_s (> 0)
    rotor_resistance_ohm       ohm       per-phase rotor resistance R_r' (> 0)
    stator_leakage_H           H         stator leakage inductance L_ls (> 0)
    rotor_leakage_H            H         rotor leakage inductance L_lr' (> 0)
    magnetizing_H              H         magnetizing inductance L_m (> 0)
    pole_pairs                 -         pole pairs p (integer >= 1)
    rotor_inertia_kg_m2        kg m^2    rotor moment of inertia (> 0)
    friction_N_m_s             N m s     viscous friction and windage B (>= 0), torque B omega_m
    rated_voltage_V            V         rated line-to-line rms voltage
    rated_frequency_Hz         Hz        rated stator frequency
    rated_current_A            A         rated rms line current
    rated_power_W              W         rated mechanical output power
    rated_speed_rad_s          rad/s     rated mechanical speed
    ========================== ========= ===================================================
    """

    stator_resistance_ohm: float
    rotor_resistance_ohm: float
    stator_leakage_H: float
    rotor_leakage_H: float
    magnetizing_H: float
    pole_pairs: int
    rotor_inertia_kg_m2: float
    friction_N_m_s: float
    rated_voltage_V: float
    rated_frequency_Hz: float
    rated_current_A: float
    rated_power_W: float
    rated_speed_rad_s: float
    name: str = "motor"
    source: str = ""

    def __post_init__(self):
        for f_name, unit in (("stator_resistance_ohm", "ohm"), ("rotor_resistance_ohm", "ohm"),
                             ("stator_leakage_H", "H"), ("rotor_leakage_H", "H"), ("magnetizing_H", "H"),
                             ("rotor_inertia_kg_m2", "kg m^2"), ("rated_voltage_V", "V"),
                             ("rated_frequency_Hz", "Hz"), ("rated_current_A", "A"), ("rated_power_W", "W"),
                             ("rated_speed_rad_s", "rad/s")):
            _positive(f_name, getattr(self, f_name), unit)
        _positive("friction_N_m_s", self.friction_N_m_s, "N m s", allow_zero=True)
        if not (isinstance(self.pole_pairs, (int, np.integer)) and self.pole_pairs >= 1):
            raise InputError("pole_pairs", self.pole_pairs, "must be an integer >= 1")
        s = self.rated_slip
        if not 0.0 < s < 1.0:
            raise InputError("rated_speed_rad_s", self.rated_speed_rad_s,
                             f"gives rated slip {s:.4g}; the slip must be in (0, 1), i.e. the rated speed below "
                             f"the synchronous speed {self.synchronous_speed_rad_s:.6g} rad/s")

    # derived quantities -------------------------------------------------------------------------
    @property
    def Ls(self) -> float:
        """Stator self inductance L_ls + L_m [H]."""
        return self.stator_leakage_H + self.magnetizing_H

    @property
    def Lr(self) -> float:
        """Rotor self inductance L_lr + L_m [H]."""
        return self.rotor_leakage_H + self.magnetizing_H

    @property
    def sigma(self) -> float:
        """Leakage coefficient 1 - L_m^2 / (L_s L_r) [-]."""
        return 1.0 - self.magnetizing_H**2 / (self.Ls * self.Lr)

    @property
    def rotor_time_constant_s(self) -> float:
        """L_r / R_r [s]."""
        return self.Lr / self.rotor_resistance_ohm

    @property
    def rated_omega_e(self) -> float:
        """Rated electrical angular frequency 2 pi f [rad/s]."""
        return 2.0 * math.pi * self.rated_frequency_Hz

    @property
    def synchronous_speed_rad_s(self) -> float:
        """Mechanical synchronous speed at rated frequency [rad/s]."""
        return self.rated_omega_e / self.pole_pairs

    @property
    def rated_slip(self) -> float:
        """Rated slip 1 - omega_rated / omega_sync [-]."""
        return 1.0 - self.rated_speed_rad_s / self.synchronous_speed_rad_s

    @property
    def rated_torque_N_m(self) -> float:
        """Rated shaft torque P / omega [N m]."""
        return self.rated_power_W / self.rated_speed_rad_s

    @property
    def rated_phase_voltage_peak_V(self) -> float:
        """Peak phase voltage at rated voltage, sqrt(2/3) V_LL [V] (= |v_dq|, amplitude invariant)."""
        return SQRT2 * self.rated_voltage_V / SQRT3

    @property
    def stator_transient_time_constant_s(self) -> float:
        """sigma L_s / (R_s + R_r L_m^2 / L_r^2) [s], the fastest electrical time constant."""
        r_sigma = self.stator_resistance_ohm + self.rotor_resistance_ohm * self.magnetizing_H**2 / self.Lr**2
        return self.sigma * self.Ls / r_sigma


# ------------------------------------------------------------------------------------------------
# dq model
# ------------------------------------------------------------------------------------------------
def currents(psi_ds, psi_qs, psi_dr, psi_qr, m: InductionMotorParams):
    """Stator and rotor dq currents from the flux linkages (Krause eq. 4.5-29 inverted) [A].

    Returns ``(i_ds, i_qs, i_dr, i_qr)``.
    """
    Ls, Lr, Lm = m.Ls, m.Lr, m.magnetizing_H
    D = Ls * Lr - Lm * Lm
    return ((Lr * psi_ds - Lm * psi_dr) / D, (Lr * psi_qs - Lm * psi_qr) / D,
            (Ls * psi_dr - Lm * psi_ds) / D, (Ls * psi_qr - Lm * psi_qs) / D)


def electrical_rhs(psi, v_ds, v_qs, omega_frame, omega_r, m: InductionMotorParams):
    """Flux-linkage derivatives of the dq model in a frame at ``omega_frame`` (Krause eqs. 4.5-20..27).

    ::

        d psi_ds/dt = v_ds - R_s i_ds + omega_k psi_qs
        d psi_qs/dt = v_qs - R_s i_qs - omega_k psi_ds
        d psi_dr/dt =      - R_r i_dr + (omega_k - omega_r) psi_qr
        d psi_qr/dt =      - R_r i_qr - (omega_k - omega_r) psi_dr

    Parameters
    ----------
    psi : sequence of 4  (psi_ds, psi_qs, psi_dr, psi_qr) [Wb].
    v_ds, v_qs : scalar  Stator voltage in the frame [V] (peak-phase scale, amplitude invariant).
    omega_frame : scalar  Electrical speed of the reference frame [rad/s].
    omega_r : scalar  Electrical rotor speed p omega_m [rad/s].
    m : InductionMotorParams  Motor.

    Returns
    -------
    list of 4  d psi / dt [V] and the currents ``(i_ds, i_qs, i_dr, i_qr)`` [A] as a second element.
    """
    psi_ds, psi_qs, psi_dr, psi_qr = psi
    i_ds, i_qs, i_dr, i_qr = currents(psi_ds, psi_qs, psi_dr, psi_qr, m)
    Rs, Rr = m.stator_resistance_ohm, m.rotor_resistance_ohm
    w_sl = omega_frame - omega_r
    d = [v_ds - Rs * i_ds + omega_frame * psi_qs,
         v_qs - Rs * i_qs - omega_frame * psi_ds,
         -Rr * i_dr + w_sl * psi_qr,
         -Rr * i_qr - w_sl * psi_dr]
    return d, (i_ds, i_qs, i_dr, i_qr)


def electromagnetic_torque(psi_ds, psi_qs, i_ds, i_qs, pole_pairs):
    """T_e = 3/2 p (psi_ds i_qs - psi_qs i_ds) [N m] (Krause eq. 4.6-2, amplitude invariant)."""
    return 1.5 * pole_pairs * (psi_ds * i_qs - psi_qs * i_ds)


MOTOR_STATES = ELECTRICAL_STATES + ("motor_speed_rad_s",)
MOTOR_INPUTS = ("v_ds_V", "v_qs_V", "frame_speed_rad_s", "load_torque_N_m")
MOTOR_OUTPUTS = ("electromagnetic_torque_N_m", "stator_current_A", "electrical_power_W", "motor_speed_rad_s")


def motor_rhs(t, x, u, m: InductionMotorParams):
    """5th-order motor on a stiff shaft: ``J dw/dt = T_e - B w - T_load`` plus :func:`electrical_rhs`.

    States: :data:`MOTOR_STATES`; inputs: :data:`MOTOR_INPUTS` (load torque at the motor shaft [N m]).
    """
    M = ns(x, u)
    psi_ds, psi_qs, psi_dr, psi_qr, w_m = unpack(x, 5)
    v_ds, v_qs, w_k, T_load = unpack(u, 4)
    d, (i_ds, i_qs, _, _) = electrical_rhs((psi_ds, psi_qs, psi_dr, psi_qr), v_ds, v_qs, w_k, m.pole_pairs * w_m, m)
    T_e = electromagnetic_torque(psi_ds, psi_qs, i_ds, i_qs, m.pole_pairs)
    d.append((T_e - m.friction_N_m_s * w_m - T_load) / m.rotor_inertia_kg_m2)
    return M.pack(d)


def motor_output(t, x, u, m: InductionMotorParams):
    """Outputs :data:`MOTOR_OUTPUTS`: torque [N m], rms stator current [A], electrical input power [W], speed."""
    M = ns(x, u)
    psi_ds, psi_qs, psi_dr, psi_qr, w_m = unpack(x, 5)
    v_ds, v_qs, _, _ = unpack(u, 4)
    i_ds, i_qs, _, _ = currents(psi_ds, psi_qs, psi_dr, psi_qr, m)
    T_e = electromagnetic_torque(psi_ds, psi_qs, i_ds, i_qs, m.pole_pairs)
    I_rms = M.sqrt(i_ds * i_ds + i_qs * i_qs) / SQRT2
    P_e = 1.5 * (v_ds * i_ds + v_qs * i_qs)
    return M.pack([T_e, I_rms, P_e, w_m])


def motor_system(m: InductionMotorParams):
    """The 5th-order motor as an :class:`~drive_models.system.IOSystem` (motor shaft load as input)."""
    from .system import IOSystem

    return IOSystem(f"motor_{m.name}", MOTOR_STATES, MOTOR_INPUTS, MOTOR_OUTPUTS, motor_rhs, motor_output, m,
                    "5th-order dq induction motor (Krause sec. 4.5) on a stiff shaft")


def steady_state_fluxes(v_ds, v_qs, omega_e, omega_r, m: InductionMotorParams) -> np.ndarray:
    """Equilibrium of :func:`electrical_rhs` in the synchronous frame (a 4x4 linear solve) [Wb]; CasADi
    symbols give a symbolic solve."""
    Ls, Lr, Lm = m.Ls, m.Lr, m.magnetizing_H
    D = Ls * Lr - Lm * Lm
    Rs, Rr = m.stator_resistance_ohm, m.rotor_resistance_ohm
    w_sl = omega_e - omega_r
    # d psi/dt = A psi + b = 0
    rows = [
        [-Rs * Lr / D, omega_e, Rs * Lm / D, 0.0],
        [-omega_e, -Rs * Lr / D, 0.0, Rs * Lm / D],
        [Rr * Lm / D, 0.0, -Rr * Ls / D, w_sl],
        [0.0, Rr * Lm / D, -w_sl, -Rr * Ls / D],
    ]
    if ns(v_ds, v_qs, omega_e, omega_r).symbolic:
        import casadi as ca

        x = ca.solve(ca.blockcat(rows), -ca.vertcat(v_ds, v_qs, 0.0, 0.0))
        return [x[i] for i in range(4)]
    return np.linalg.solve(np.array(rows), -np.array([v_ds, v_qs, 0.0, 0.0]))


# ------------------------------------------------------------------------------------------------
# steady state
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatingPoint:
    """A steady operating point of the equivalent circuit (rms phasor quantities, SI units).

    Attributes: ``slip`` [-], ``torque_N_m`` [N m] (electromagnetic), ``stator_current_A`` [A rms],
    ``rotor_current_A`` [A rms, referred], ``power_factor`` [-], ``input_power_W`` [W],
    ``airgap_power_W`` [W], ``stator_copper_loss_W``, ``rotor_copper_loss_W`` [W],
    ``mechanical_power_W`` [W] (internal, T_e omega_m), ``speed_rad_s`` [rad/s].
    """

    slip: float
    torque_N_m: float
    stator_current_A: float
    rotor_current_A: float
    power_factor: float
    input_power_W: float
    airgap_power_W: float
    stator_copper_loss_W: float
    rotor_copper_loss_W: float
    mechanical_power_W: float
    speed_rad_s: float


def equivalent_circuit(m: InductionMotorParams, phase_voltage_rms_V: float, frequency_Hz: float,
                       speed_rad_s: float) -> OperatingPoint:
    """Steady state from the per-phase T-equivalent circuit (IEEE Std 112, Krause sec. 4.9), phasors.

    ``Z = R_s + j X_ls + (j X_m || (R_r / s + j X_lr))``, ``I_s = V / Z``,
    ``I_r = I_s j X_m / (R_r / s + j (X_m + X_lr))``, ``T_e = 3 p |I_r|^2 R_r / (s omega_e)``.

    Parameters
    ----------
    m : InductionMotorParams  Motor.
    phase_voltage_rms_V : float  Phase voltage, rms [V].
    frequency_Hz : float  Stator frequency [Hz], > 0.
    speed_rad_s : float  Mechanical rotor speed [rad/s].
    """
    w_e = 2.0 * math.pi * frequency_Hz
    w_r = m.pole_pairs * speed_rad_s
    s = (w_e - w_r) / w_e
    Xls, Xlr, Xm = w_e * m.stator_leakage_H, w_e * m.rotor_leakage_H, w_e * m.magnetizing_H
    Rs, Rr = m.stator_resistance_ohm, m.rotor_resistance_ohm
    if s == 0.0:
        Z = Rs + 1j * (Xls + Xm)
        I_s = phase_voltage_rms_V / Z
        I_r = 0.0
        P_ag = 0.0
    else:
        Zr = Rr / s + 1j * Xlr
        Zm = 1j * Xm
        Z = Rs + 1j * Xls + Zm * Zr / (Zm + Zr)
        I_s = phase_voltage_rms_V / Z
        I_r = I_s * Zm / (Zm + Zr)
        P_ag = 3.0 * abs(I_r) ** 2 * Rr / s
    S = 3.0 * phase_voltage_rms_V * np.conj(I_s)
    T = P_ag * m.pole_pairs / w_e
    return OperatingPoint(
        slip=s, torque_N_m=T, stator_current_A=abs(I_s), rotor_current_A=abs(I_r),
        power_factor=S.real / abs(S), input_power_W=S.real, airgap_power_W=P_ag,
        stator_copper_loss_W=3.0 * abs(I_s) ** 2 * Rs, rotor_copper_loss_W=3.0 * abs(I_r) ** 2 * Rr,
        mechanical_power_W=T * speed_rad_s, speed_rad_s=speed_rad_s,
    )


def steady_state_dq(v_peak, omega_e, omega_slip, m: InductionMotorParams):
    """Steady state of the dq model in real arithmetic (numpy floats or CasADi symbols).

    With ``d/dt = 0`` in the synchronous frame the rotor equation gives
    ``i_r = -j w_sl L_m i_s / (R_r + j w_sl L_r)``, hence the stator impedance
    ``Z = R_s + w_e w_sl L_m^2 R_r / den + j w_e (L_s - w_sl^2 L_m^2 L_r / den)``,
    ``den = R_r^2 + w_sl^2 L_r^2``, and ``T_e = 3/2 p |i_s|^2 w_sl L_m^2 R_r / den`` — the T-circuit of
    :func:`equivalent_circuit` written with the slip frequency, finite at zero slip.

    Parameters
    ----------
    v_peak : scalar  Stator voltage amplitude |v_dq| (peak phase) [V].
    omega_e : scalar  Stator electrical angular frequency [rad/s].
    omega_slip : scalar  Slip angular frequency omega_e - p omega_m [rad/s].

    Returns
    -------
    tuple  (torque [N m], stator current amplitude |i_s| [A peak], input power [W], Z_re [ohm]).
    """
    M = ns(v_peak, omega_e, omega_slip)
    Lm, Lr, Ls, Rs, Rr = m.magnetizing_H, m.Lr, m.Ls, m.stator_resistance_ohm, m.rotor_resistance_ohm
    den = Rr * Rr + omega_slip * omega_slip * Lr * Lr
    z_re = Rs + omega_e * omega_slip * Lm * Lm * Rr / den
    z_im = omega_e * (Ls - omega_slip * omega_slip * Lm * Lm * Lr / den)
    i2 = v_peak * v_peak / (z_re * z_re + z_im * z_im)
    T = 1.5 * m.pole_pairs * i2 * omega_slip * Lm * Lm * Rr / den
    return T, M.sqrt(i2), 1.5 * i2 * z_re, z_re


def breakdown_torque_N_m(m: InductionMotorParams, phase_voltage_rms_V: float, frequency_Hz: float) -> float:
    """Maximum (breakdown) torque from the Thevenin form of the circuit (Krause sec. 4.9) [N m].

    ``T_max = 3 p V_th^2 / (2 w_e (R_th + sqrt(R_th^2 + (X_th + X_lr)^2)))`` with
    ``Z_th = j X_m (R_s + j X_ls) / (R_s + j (X_ls + X_m))`` and ``V_th = V j X_m / (R_s + j (X_ls + X_m))``.
    """
    w_e = 2.0 * math.pi * frequency_Hz
    Rs = m.stator_resistance_ohm
    Xls, Xlr, Xm = w_e * m.stator_leakage_H, w_e * m.rotor_leakage_H, w_e * m.magnetizing_H
    Zth = 1j * Xm * (Rs + 1j * Xls) / (Rs + 1j * (Xls + Xm))
    Vth = abs(phase_voltage_rms_V * 1j * Xm / (Rs + 1j * (Xls + Xm)))
    return 3.0 * m.pole_pairs * Vth**2 / (2.0 * w_e * (Zth.real + math.hypot(Zth.real, Zth.imag + Xlr)))


def rated_operating_point(m: InductionMotorParams, voltage_V: float | None = None,
                          frequency_Hz: float | None = None) -> dict:
    """Speed, current, input power and efficiency where the shaft delivers rated power.

    Solves ``T_e(w) w - B w^2 = P_rated`` on the stable branch (between breakdown slip and zero slip)
    with the equivalent circuit at rated (or given) voltage and frequency.

    Returns
    -------
    dict  speed_rad_s, speed_rpm, stator_current_A, input_power_W, output_power_W, efficiency,
    power_factor, slip.
    """
    from scipy.optimize import brentq

    V = m.rated_voltage_V if voltage_V is None else voltage_V
    f = m.rated_frequency_Hz if frequency_Hz is None else frequency_Hz
    Vph = V / SQRT3
    w_sync = 2.0 * math.pi * f / m.pole_pairs

    def p_out(w):
        op = equivalent_circuit(m, Vph, f, w)
        return op.torque_N_m * w - m.friction_N_m_s * w * w

    # bracket on the stable branch: from breakdown slip up to sync
    ws = np.linspace(0.5 * w_sync, w_sync * (1 - 1e-9), 2001)
    P = np.array([p_out(w) for w in ws])
    k_max = int(np.argmax(P))
    if P[k_max] < m.rated_power_W:
        raise InputError("rated_power_W", m.rated_power_W, f"is above the motor's maximum output {P[k_max]:.4g} W")
    w = brentq(lambda w: p_out(w) - m.rated_power_W, ws[k_max], ws[-1], xtol=1e-12)
    op = equivalent_circuit(m, Vph, f, w)
    return {"speed_rad_s": w, "speed_rpm": w * 60.0 / (2.0 * math.pi), "stator_current_A": op.stator_current_A,
            "input_power_W": op.input_power_W, "output_power_W": p_out(w),
            "efficiency": p_out(w) / op.input_power_W, "power_factor": op.power_factor, "slip": op.slip}


# ------------------------------------------------------------------------------------------------
# nameplate
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Nameplate:
    """A motor nameplate and the assumptions needed to fit the equivalent circuit.

    ============================ ====== =============================================================
    Parameter                    Unit   Description
    ============================ ====== =============================================================
    rated_power_W                W      rated mechanical output power
    rated_voltage_V              V      rated line-to-line rms voltage
    rated_current_A              A      rated rms line current
    rated_speed_rpm              1/min  rated speed (slip 1 - n p / (60 f) must lie in (0, 1))
    rated_frequency_Hz           Hz     rated frequency
    pole_pairs                   -      pole pairs
    efficiency                   -      rated efficiency, in (0, 1)
    power_factor                 -      rated power factor, in (0, 1]; None: from P / (sqrt3 V I eta)
    breakdown_torque_ratio       -      T_max / T_rated, > 1; default 2.0 (IEC 60034-1 asks >= 1.6)
    locked_rotor_current_ratio   -      I_locked / I_rated (optional; frees the leakage split)
    friction_windage_fraction    -      friction and windage loss / rated power; default 0.005
    stator_leakage_share         -      X_ls / (X_ls + X_lr); default 0.5 (IEEE 112 design A/D)
    rotor_inertia_kg_m2          kg m^2 rotor inertia
    ============================ ====== =============================================================
    """

    rated_power_W: float
    rated_voltage_V: float
    rated_current_A: float
    rated_speed_rpm: float
    rated_frequency_Hz: float
    pole_pairs: int
    efficiency: float
    power_factor: float | None = None
    breakdown_torque_ratio: float | None = 2.0
    locked_rotor_current_ratio: float | None = None
    friction_windage_fraction: float = 0.005
    stator_leakage_share: float = 0.5
    rotor_inertia_kg_m2: float = 1.0
    name: str = "motor"
    source: str = ""

    def __post_init__(self):
        for f_name, unit in (("rated_power_W", "W"), ("rated_voltage_V", "V"), ("rated_current_A", "A"),
                             ("rated_speed_rpm", "1/min"), ("rated_frequency_Hz", "Hz"),
                             ("rotor_inertia_kg_m2", "kg m^2")):
            _positive(f_name, getattr(self, f_name), unit)
        if not (isinstance(self.pole_pairs, (int, np.integer)) and self.pole_pairs >= 1):
            raise InputError("pole_pairs", self.pole_pairs, "must be an integer >= 1")
        if not 0.0 < self.efficiency < 1.0:
            raise InputError("efficiency", self.efficiency, "must be in (0, 1)")
        s = self.rated_slip
        if not 0.0 < s < 1.0:
            raise InputError("rated_speed_rpm", self.rated_speed_rpm,
                             f"gives rated slip {s:.4g}; the slip must be in (0, 1), i.e. the rated speed below "
                             f"the synchronous speed {60 * self.rated_frequency_Hz / self.pole_pairs:.6g} rpm")
        pf = self.implied_power_factor
        if self.power_factor is None:
            if not 0.0 < pf <= 1.0:
                raise InputError("rated_current_A", self.rated_current_A,
                                 f"with P, V and efficiency implies power factor {pf:.4g}, outside (0, 1]: "
                                 "inconsistent nameplate")
        else:
            if not 0.0 < self.power_factor <= 1.0:
                raise InputError("power_factor", self.power_factor, "must be in (0, 1]")
            if abs(self.power_factor / pf - 1.0) > 0.03:
                raise InputError("power_factor", self.power_factor,
                                 f"inconsistent nameplate: sqrt(3) V I eta pf = "
                                 f"{SQRT3 * self.rated_voltage_V * self.rated_current_A * self.efficiency * self.power_factor:.5g} W"
                                 f" but rated_power_W = {self.rated_power_W:.5g} W (must agree within 3 %)")
        if self.breakdown_torque_ratio is not None and not self.breakdown_torque_ratio > 1.0:
            raise InputError("breakdown_torque_ratio", self.breakdown_torque_ratio, "must be > 1")
        if self.locked_rotor_current_ratio is not None and not self.locked_rotor_current_ratio > 1.0:
            raise InputError("locked_rotor_current_ratio", self.locked_rotor_current_ratio, "must be > 1")
        if not 0.0 <= self.friction_windage_fraction < 0.2:
            raise InputError("friction_windage_fraction", self.friction_windage_fraction, "must be in [0, 0.2)")
        if not 0.0 < self.stator_leakage_share < 1.0:
            raise InputError("stator_leakage_share", self.stator_leakage_share, "must be in (0, 1)")

    @property
    def rated_slip(self) -> float:
        return 1.0 - self.rated_speed_rpm * self.pole_pairs / (60.0 * self.rated_frequency_Hz)

    @property
    def implied_power_factor(self) -> float:
        """P / (sqrt(3) V I eta) [-]."""
        return self.rated_power_W / (SQRT3 * self.rated_voltage_V * self.rated_current_A * self.efficiency)


def read_nameplate(t) -> dict:
    """The fields of a nameplate table (a :class:`millbase.toml_reader.TomlTable`: errors name its path, e.g.
    ``drive.nameplate.<field>``), typed and checked by :class:`Nameplate`; an unknown or missing field is
    an InputError naming it. Shared by scenarios' ``[drive.nameplate]`` and ``milltwin drive export-fmu
    --nameplate``."""
    from dataclasses import MISSING
    from dataclasses import fields as dc_fields

    kinds = {f.name: ("int" if f.name == "pole_pairs" else "str" if f.name in ("name", "source") else "float")
             for f in dc_fields(Nameplate)}
    out = {}
    for k in t.data:
        if k not in kinds:
            raise InputError(t.name(k), t.data[k], f"unknown key; allowed: {', '.join(kinds)}")
        out[k] = t.get(k, kinds[k])
    try:
        Nameplate(**out)
    except TypeError:
        missing = [f.name for f in dc_fields(Nameplate) if f.default is MISSING and f.default_factory is MISSING
                   and f.name not in out]
        raise InputError(t.name(missing[0] if missing else "?"), None, "is required") from None
    except InputError as exc:
        raise InputError(t.name(exc.field), exc.value, exc.allowed) from None
    return out


def fit_nameplate(n: Nameplate) -> InductionMotorParams:
    """Fit the T-circuit to a nameplate so that the rated point is reproduced.

    Method (core loss lumped into R_s, friction and windage a viscous torque):

    1. ``B = k_fw P / w_n^2``; air-gap power ``P_ag = (P + k_fw P) / (1 - s_n)``; input power
       ``P_in = P / eta``; ``R_s = (P_in - P_ag) / (3 I^2)`` (all non-rotor losses in the stator).
    2. Solve for ``R_r, X_l = X_ls + X_lr, X_m`` (``X_ls = share X_l``) so that the circuit's input
       impedance at the rated slip equals ``V_ph / I`` at angle ``acos(pf)`` (2 equations) and the
       breakdown torque equals the given ratio x rated torque (1 equation). With a locked-rotor current
       the leakage share is a fourth unknown matched to ``I_lr / I_n``.

    Because the circuit then draws the nameplate current at the nameplate power factor, its input power
    is ``P_in``, its air-gap power ``P_ag`` and its shaft power ``P`` at the rated speed.

    Raises
    ------
    InputError  naming the field that cannot be met (e.g. a breakdown torque the nameplate cannot reach).
    """
    from scipy.optimize import least_squares

    s = n.rated_slip
    p = n.pole_pairs
    w_e = 2.0 * math.pi * n.rated_frequency_Hz
    w_n = n.rated_speed_rpm * 2.0 * math.pi / 60.0
    pf = n.implied_power_factor if n.power_factor is None else n.power_factor
    P_fw = n.friction_windage_fraction * n.rated_power_W
    P_ag = (n.rated_power_W + P_fw) / (1.0 - s)
    I = n.rated_current_A
    Vph = n.rated_voltage_V / SQRT3
    # the circuit's input power at the nameplate current and pf (not P_in when pf was given and differs)
    P_in_circuit = 3.0 * Vph * I * pf
    Rs = (P_in_circuit - P_ag) / (3.0 * I * I)
    if not Rs > 0.0:
        raise InputError("efficiency", n.efficiency,
                         f"leaves no stator loss: P_in = {P_in_circuit:.5g} W <= air-gap power {P_ag:.5g} W "
                         "(inconsistent nameplate)")
    Z_target = (Vph / I) * complex(pf, math.sin(math.acos(pf)))
    T_n = n.rated_power_W / w_n

    def circuit(x):
        Rr, Xl, Xm, share = x
        Xls, Xlr = share * Xl, (1.0 - share) * Xl
        Zr = Rr / s + 1j * Xlr
        Zm = 1j * Xm
        Z = Rs + 1j * Xls + Zm * Zr / (Zm + Zr)
        return Z, Xls, Xlr

    def breakdown(Rr, Xls, Xlr, Xm):
        Zth = 1j * Xm * (Rs + 1j * Xls) / (Rs + 1j * (Xls + Xm))
        Vth = abs(Vph * 1j * Xm / (Rs + 1j * (Xls + Xm)))
        return 3.0 * p * Vth**2 / (2.0 * w_e * (Zth.real + math.hypot(Zth.real, Zth.imag + Xlr)))

    def locked_current(Rr, Xls, Xlr, Xm):
        Zr = Rr + 1j * Xlr
        Zm = 1j * Xm
        return Vph / abs(Rs + 1j * Xls + Zm * Zr / (Zm + Zr))

    free_share = n.locked_rotor_current_ratio is not None

    def residual(z):
        x = np.exp(z[:3])
        share = (1.0 / (1.0 + math.exp(-z[3]))) if free_share else n.stator_leakage_share
        Z, Xls, Xlr = circuit((*x, share))
        r = [(Z.real - Z_target.real) / abs(Z_target), (Z.imag - Z_target.imag) / abs(Z_target)]
        if n.breakdown_torque_ratio is not None:
            r.append(breakdown(x[0], Xls, Xlr, x[2]) / T_n / n.breakdown_torque_ratio - 1.0)
        if free_share:
            r.append(locked_current(x[0], Xls, Xlr, x[2]) / I / n.locked_rotor_current_ratio - 1.0)
        return np.array(r)

    Zabs = abs(Z_target)
    guesses = [(s * Zabs * pf, 0.15 * Zabs, 2.0 * Zabs), (s * Zabs, 0.05 * Zabs, 5.0 * Zabs),
               (0.5 * s * Zabs, 0.3 * Zabs, 1.5 * Zabs)]
    # With a locked-rotor current the equations can have two roots (a second one with almost all the
    # leakage on one side); among the roots the one nearest the default share is kept.
    shares = [n.stator_leakage_share] + ([0.3, 0.4, 0.6, 0.7] if free_share else [])
    best, roots = None, []
    for g in guesses:
        for sh in shares:
            z0 = np.concatenate([np.log(g), [math.log(sh / (1 - sh))]])
            sol = least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
            if best is None or sol.cost < best.cost:
                best = sol
            if np.max(np.abs(sol.fun)) < 1e-9:
                roots.append(sol)
    if free_share and roots:
        best = min(roots, key=lambda r: abs(1.0 / (1.0 + math.exp(-r.x[3])) - n.stator_leakage_share))
    if np.max(np.abs(best.fun)) > 1e-6:
        field_name = "breakdown_torque_ratio" if n.breakdown_torque_ratio is not None else "power_factor"
        if free_share:
            field_name = "locked_rotor_current_ratio"
        value = getattr(n, field_name)
        raise InputError(field_name, value,
                         f"cannot be met together with the rest of the nameplate (best residual "
                         f"{np.max(np.abs(best.fun)):.2g}): inconsistent nameplate")
    Rr, Xl, Xm = np.exp(best.x[:3])
    share = (1.0 / (1.0 + math.exp(-best.x[3]))) if free_share else n.stator_leakage_share
    src = n.source or "fitted from nameplate by drive_models.motor.fit_nameplate"
    return InductionMotorParams(
        stator_resistance_ohm=Rs, rotor_resistance_ohm=float(Rr), stator_leakage_H=float(share * Xl / w_e),
        rotor_leakage_H=float((1 - share) * Xl / w_e), magnetizing_H=float(Xm / w_e), pole_pairs=int(p),
        rotor_inertia_kg_m2=n.rotor_inertia_kg_m2, friction_N_m_s=P_fw / w_n**2,
        rated_voltage_V=n.rated_voltage_V, rated_frequency_Hz=n.rated_frequency_Hz, rated_current_A=I,
        rated_power_W=n.rated_power_W, rated_speed_rad_s=w_n, name=n.name, source=src,
    )


# ------------------------------------------------------------------------------------------------
# named parameter sets
# ------------------------------------------------------------------------------------------------
SEED003_NAMEPLATE = Nameplate(
    rated_power_W=4.0e6, rated_voltage_V=6000.0, rated_current_A=447.0, rated_speed_rpm=150.0,
    # assumptions (not in seed 003): 40 poles and 50.5 Hz give 151.5 rpm synchronous, 0.99 % rated slip;
    # efficiency 96.5 % (typical of a 4 MW machine) -> implied power factor 0.8925.
    rated_frequency_Hz=50.5, pole_pairs=20, efficiency=0.965, power_factor=None,
    breakdown_torque_ratio=2.0, friction_windage_fraction=0.005,
    # inertia constant H = J w^2 / (2 P) = 0.5 s assumed (large low-speed machine): J = 2 H P / w^2
    rotor_inertia_kg_m2=2.0 * 0.5 * 4.0e6 / (150.0 * 2.0 * math.pi / 60.0) ** 2,
    name="seed003_main_drive",
    source="seed 003 (SAG mill MSHTS 5500x6500 main drive: 4000 kW, 6 kV, 447 A, 150 rpm, SimPowerSystems "
           "asynchronous machine behind a PWM frequency converter); frequency, poles, efficiency, breakdown "
           "torque, friction and inertia assumed",
)

_MSL_K = 0.0667
MSL_AIM_SQUIRREL_CAGE = InductionMotorParams(
    stator_resistance_ohm=0.03, rotor_resistance_ohm=0.04,
    stator_leakage_H=3.0 * (1.0 - math.sqrt(1.0 - _MSL_K)) / (2.0 * math.pi * 50.0),
    rotor_leakage_H=3.0 * (1.0 - math.sqrt(1.0 - _MSL_K)) / (2.0 * math.pi * 50.0),
    magnetizing_H=3.0 * math.sqrt(1.0 - _MSL_K) / (2.0 * math.pi * 50.0),
    pole_pairs=2, rotor_inertia_kg_m2=0.29, friction_N_m_s=0.0,
    rated_voltage_V=100.0 * SQRT3, rated_frequency_Hz=50.0, rated_current_A=100.0,
    rated_power_W=161.4 * 1440.45 * 2.0 * math.pi / 60.0, rated_speed_rad_s=1440.45 * 2.0 * math.pi / 60.0,
    name="msl_aim_squirrel_cage",
    source="Modelica Standard Library 3.2, Modelica.Electrical.Machines.Utilities.ParameterRecords."
           "AIM_SquirrelCageData defaults (100 V/phase, 50 Hz, p = 2); nominal load 161.4 N m at 1440.45 rpm "
           "from the MSL example AIMC_DOL",
)

_CACHE: dict = {}


def motor(name: str) -> InductionMotorParams:
    """A named parameter set: ``"seed003_main_drive"`` (fitted, cached) or ``"msl_aim_squirrel_cage"``."""
    if name == "msl_aim_squirrel_cage":
        return MSL_AIM_SQUIRREL_CAGE
    if name == "seed003_main_drive":
        if name not in _CACHE:
            _CACHE[name] = fit_nameplate(SEED003_NAMEPLATE)
        return _CACHE[name]
    raise InputError("motor", name, f"must be one of {sorted(MOTORS)}")


MOTORS = {"seed003_main_drive": SEED003_NAMEPLATE.source, "msl_aim_squirrel_cage": MSL_AIM_SQUIRREL_CAGE.source}
"""Named motor parameter sets and their sources."""
