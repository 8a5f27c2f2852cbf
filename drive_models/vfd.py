"""Variable-frequency drive: V/f (scalar) control, rotor-flux-oriented vector control, converters.

Control laws (pure functions on scalars; numpy floats or CasADi symbols through :mod:`._math`):

* :class:`VfControl` / :func:`vf_voltage` / :func:`vf_control_derivatives` — constant volts per hertz
  with low-speed boost (IR compensation), slip compensation from an estimated air-gap torque, a
  frequency ramp, field weakening above rated frequency (constant voltage) and a current limit that
  pulls the frequency ramp back when the stator current exceeds its threshold (Bose, *Modern Power
  Electronics and AC Drives*, 2002, sec. 8.3 "Open-loop volts/Hz control", fig. 8.7, and sec. 8.4
  "current-limited" acceleration). The voltage is aligned with the d axis of the synchronous frame.
* :class:`FocControl` / :func:`foc_control` — indirect rotor-flux-oriented control (Bose sec. 8.5 and
  Krause sec. 13.x): slip frequency ``w_sl = R_r L_m i_qs / (L_r psi_r)`` from a current-model rotor
  flux estimate, PI current loops with decoupling feed-forward tuned by internal model control
  (Harnefors & Nee, IEEE Trans. Ind. Appl. 34(1), 1998: ``K_p = a_c sigma L_s``,
  ``K_i = a_c (R_s + R_r L_m^2 / L_r^2)``), a PI speed loop on an inertia model
  (``K_p = a_s J / K_t``, zero at ``a_s / 4``), back-calculation anti-windup on every integrator, and a
  current limit on the torque current ``|i_q| <= sqrt(I_max^2 - i_d^2)``.

Converters (:class:`Converter`):

* averaged (default): the reference voltage, clamped to the linear range of space-vector modulation
  ``|v| <= V_dc / sqrt(3)`` (Holmes & Lipo, *Pulse Width Modulation for Power Converters*, 2003, ch. 3);
* switching: a two-level three-phase bridge with naturally sampled sine-triangle PWM and min-max
  zero-sequence injection (equivalent to SVPWM, Holmes & Lipo sec. 6.x): each leg at ``+-V_dc / 2``,
  phase voltages ``v_xn = v_x0 - (v_a0 + v_b0 + v_c0) / 3`` transformed into the motor's dq frame with the
  frame angle. Meant for short transients (steps of ~1/100 of a carrier period).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from milltwin.millbase.errors import InputError
from .motor import SQRT2, SQRT3, InductionMotorParams

TWO_PI_3 = 2.0 * math.pi / 3.0


def _pos(name, v, unit="", allow_zero=False):
    v = float(v)
    if not math.isfinite(v) or (v < 0 if allow_zero else v <= 0):
        raise InputError(name, v, f"must be {'>= 0' if allow_zero else '> 0'}{' ' + unit if unit else ''}")
    return v


# ------------------------------------------------------------------------------------------------
# V/f
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VfControl:
    """Settings of the V/f controller.

    ============================= ========= =========================================================
    Parameter                     Unit      Description
    ============================= ========= =========================================================
    rated_voltage_peak_V          V         peak phase voltage at rated frequency (|v_dq|)
    rated_omega_e                 rad/s     rated electrical angular frequency
    boost_voltage_peak_V          V         peak phase voltage at zero frequency (IR compensation)
    ramp_rate_Hz_s                Hz/s      frequency ramp rate (up and down)
    ramp_smoothing_s              s         time constant of the ramp's smooth start/stop (tanh)
    slip_compensation_gain        -         share of the estimated slip added to the frequency, [0, 1]
    slip_filter_time_s            s         first-order filter on the slip compensation
    rated_slip_omega              rad/s     rated slip frequency s_n w_n of the motor
    rated_torque_N_m              N m       rated torque of the motor (slip estimate scale)
    stator_resistance_ohm         ohm       R_s used by the torque estimate
    pole_pairs                    -         pole pairs
    current_limit_A               A         rms stator current that must not be exceeded
    current_limit_threshold       -         the limiter acts above threshold x current_limit_A
    current_limit_gain            rad/s^2/A pull-back of the frequency ramp per ampere above threshold
    max_frequency_Hz              Hz        highest stator frequency
    ============================= ========= =========================================================
    """

    rated_voltage_peak_V: float
    rated_omega_e: float
    boost_voltage_peak_V: float
    ramp_rate_Hz_s: float
    ramp_smoothing_s: float
    slip_compensation_gain: float
    slip_filter_time_s: float
    rated_slip_omega: float
    rated_torque_N_m: float
    stator_resistance_ohm: float
    pole_pairs: int
    current_limit_A: float
    current_limit_threshold: float
    current_limit_gain: float
    max_frequency_Hz: float

    def __post_init__(self):
        for f_name, unit in (("rated_voltage_peak_V", "V"), ("rated_omega_e", "rad/s"), ("ramp_rate_Hz_s", "Hz/s"),
                             ("ramp_smoothing_s", "s"), ("slip_filter_time_s", "s"), ("rated_slip_omega", "rad/s"),
                             ("rated_torque_N_m", "N m"), ("current_limit_A", "A"), ("current_limit_gain", "rad/s^2/A"),
                             ("max_frequency_Hz", "Hz")):
            _pos(f_name, getattr(self, f_name), unit)
        _pos("boost_voltage_peak_V", self.boost_voltage_peak_V, "V", allow_zero=True)
        if self.boost_voltage_peak_V >= self.rated_voltage_peak_V:
            raise InputError("boost_voltage_peak_V", self.boost_voltage_peak_V, "must be below the rated voltage")
        if not 0.0 <= self.slip_compensation_gain <= 1.0:
            raise InputError("slip_compensation_gain", self.slip_compensation_gain, "must be in [0, 1]")
        if not 0.5 <= self.current_limit_threshold < 1.0:
            raise InputError("current_limit_threshold", self.current_limit_threshold, "must be in [0.5, 1)")

    @property
    def ramp_rate_rad_s2(self) -> float:
        return 2.0 * math.pi * self.ramp_rate_Hz_s


def vf_control_for(m: InductionMotorParams, *, ramp_rate_Hz_s: float = 2.0, current_limit_ratio: float = 1.5,
                   boost_factor: float = 0.25, slip_compensation_gain: float = 1.0, **overrides) -> VfControl:
    """V/f settings for a motor: boost ``= boost_factor x R_s I_n sqrt(2)``, current limit ``ratio x I_n``.

    The default boost (0.25) makes the zero-frequency current about the rated magnetizing current of a
    large low-slip machine (seed 003: R_s i_m = 22 V); a full IR boost (1.0) over-fluxes it about four
    times at standstill and the start-up oscillates. The slip-compensation filter (1 s) is slower than the
    rotor time constant for the same reason (Bose sec. 8.3 warns of low-speed instability).

    The limiter gain is chosen so that, at the full ramp rate, the current settles no more than 3 % of the
    limit above the threshold (0.9 x limit): ``gain = ramp_rate / (0.03 I_lim)``.
    """
    I_lim = current_limit_ratio * m.rated_current_A
    rate = 2.0 * math.pi * ramp_rate_Hz_s
    kw = dict(
        rated_voltage_peak_V=m.rated_phase_voltage_peak_V, rated_omega_e=m.rated_omega_e,
        boost_voltage_peak_V=boost_factor * m.stator_resistance_ohm * m.rated_current_A * SQRT2,
        ramp_rate_Hz_s=ramp_rate_Hz_s, ramp_smoothing_s=0.1, slip_compensation_gain=slip_compensation_gain,
        slip_filter_time_s=1.0, rated_slip_omega=m.rated_slip * m.rated_omega_e, rated_torque_N_m=m.rated_torque_N_m,
        stator_resistance_ohm=m.stator_resistance_ohm, pole_pairs=m.pole_pairs, current_limit_A=I_lim,
        current_limit_threshold=0.9, current_limit_gain=rate / (0.03 * I_lim), max_frequency_Hz=1.2 * m.rated_frequency_Hz,
    )
    kw.update(overrides)
    return VfControl(**kw)


def vf_voltage(w_cmd, w_sc, c: VfControl, M):
    """Stator frequency and voltage amplitude: ``w_e = w_cmd + w_sc``,
    ``V = min(V_n, V_0 + (V_n - V_0) |w_e| / w_n)`` [rad/s, V peak]."""
    w_e = w_cmd + w_sc
    V = M.fmin(c.rated_voltage_peak_V,
               c.boost_voltage_peak_V + (c.rated_voltage_peak_V - c.boost_voltage_peak_V) * M.fabs(w_e) / c.rated_omega_e)
    return w_e, V


def vf_control_derivatives(w_set, w_cmd, w_sc, w_e, i_peak, p_in, c: VfControl, M):
    """Derivatives of the ramp state ``w_cmd`` and the slip-compensation state ``w_sc`` [rad/s^2].

    ::

        d w_cmd/dt = r tanh((w_set - w_cmd) / (r tau)) - k_I max(0, I - a I_lim) clip(w_cmd / w_lo, 0, 1)
        T_est      = p (P_in - 3/2 R_s |i|^2) / sqrt(w_e^2 + w_lo^2)          (air-gap power / sync speed)
        d w_sc/dt  = (k_sc s_n w_n T_est / T_n - w_sc) / tau_sc

    Parameters
    ----------
    w_set : scalar  Electrical frequency setpoint [rad/s].
    w_cmd, w_sc : scalar  Ramp output and slip compensation [rad/s].
    w_e : scalar  Stator frequency [rad/s].
    i_peak : scalar  Stator current amplitude |i_dq| [A peak].
    p_in : scalar  Converter output power estimate 3/2 v_ref . i [W].
    """
    r = c.ramp_rate_rad_s2
    w_lo = 0.01 * c.rated_omega_e
    I_rms = i_peak / SQRT2
    excess = M.fmax(0.0, I_rms - c.current_limit_threshold * c.current_limit_A)
    gate = M.fmax(0.0, M.fmin(1.0, w_cmd / w_lo))
    d_cmd = r * M.tanh((w_set - w_cmd) / (r * c.ramp_smoothing_s)) - c.current_limit_gain * excess * gate
    w_e_safe = M.sqrt(w_e * w_e + w_lo * w_lo)
    T_est = c.pole_pairs * (p_in - 1.5 * c.stator_resistance_ohm * i_peak * i_peak) / w_e_safe
    w_sl = c.slip_compensation_gain * c.rated_slip_omega * T_est / c.rated_torque_N_m
    w_sl = M.fmax(-3.0 * c.rated_slip_omega, M.fmin(3.0 * c.rated_slip_omega, w_sl))
    d_sc = (w_sl - w_sc) / c.slip_filter_time_s
    return d_cmd, d_sc


# ------------------------------------------------------------------------------------------------
# rotor-flux-oriented control
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FocControl:
    """Settings of indirect rotor-flux-oriented control (controller model = the motor's parameters).

    ============================= ======== ============================================================
    Parameter                     Unit     Description
    ============================= ======== ============================================================
    current_bandwidth_rad_s       rad/s    current-loop bandwidth a_c
    speed_bandwidth_rad_s         rad/s    speed-loop bandwidth a_s
    rotor_flux_Wb                 Wb       rotor flux reference |psi_r| (peak, amplitude invariant)
    current_limit_A               A        rms stator current limit
    speed_ramp_rate_rad_s2        rad/s^2  ramp rate of the motor speed reference
    ramp_smoothing_s              s        time constant of the ramp's smooth start/stop
    voltage_limit_V               V        largest |v_dq| (converter linear range)
    inertia_kg_m2                 kg m^2   inertia at the motor shaft used for tuning
    ============================= ======== ============================================================
    """

    current_bandwidth_rad_s: float
    speed_bandwidth_rad_s: float
    rotor_flux_Wb: float
    current_limit_A: float
    speed_ramp_rate_rad_s2: float
    ramp_smoothing_s: float
    voltage_limit_V: float
    inertia_kg_m2: float
    motor: InductionMotorParams

    def __post_init__(self):
        for f_name in ("current_bandwidth_rad_s", "speed_bandwidth_rad_s", "rotor_flux_Wb", "current_limit_A",
                       "speed_ramp_rate_rad_s2", "ramp_smoothing_s", "voltage_limit_V", "inertia_kg_m2"):
            _pos(f_name, getattr(self, f_name))
        if self.flux_current_A * 1.0 >= self.current_limit_A * SQRT2:
            raise InputError("rotor_flux_Wb", self.rotor_flux_Wb, "needs more magnetizing current than the current limit")

    @property
    def flux_current_A(self) -> float:
        """i_d reference psi_r / L_m [A peak]."""
        return self.rotor_flux_Wb / self.motor.magnetizing_H

    @property
    def torque_constant_N_m_per_A(self) -> float:
        """K_t = 3/2 p L_m^2 / L_r i_d [N m / A peak]."""
        m = self.motor
        return 1.5 * m.pole_pairs * m.magnetizing_H**2 / m.Lr * self.flux_current_A


def foc_control_for(m: InductionMotorParams, inertia_kg_m2: float, voltage_limit_V: float, *,
                    current_bandwidth_rad_s: float = 2 * math.pi * 50.0, speed_bandwidth_rad_s: float = 5.0,
                    current_limit_ratio: float = 1.5, speed_ramp_rate_rad_s2: float | None = None,
                    **overrides) -> FocControl:
    """FOC settings: rated rotor flux ``L_m/L_s V_n / w_n``, ramp = the V/f default 2 Hz/s at the shaft."""
    psi_s = m.rated_phase_voltage_peak_V / m.rated_omega_e
    rate = speed_ramp_rate_rad_s2 if speed_ramp_rate_rad_s2 is not None else 2 * math.pi * 2.0 / m.pole_pairs
    kw = dict(current_bandwidth_rad_s=current_bandwidth_rad_s, speed_bandwidth_rad_s=speed_bandwidth_rad_s,
              rotor_flux_Wb=psi_s * m.magnetizing_H / m.Ls, current_limit_A=current_limit_ratio * m.rated_current_A,
              speed_ramp_rate_rad_s2=rate, ramp_smoothing_s=0.1, voltage_limit_V=voltage_limit_V,
              inertia_kg_m2=inertia_kg_m2, motor=m)
    kw.update(overrides)
    return FocControl(**kw)


def foc_control(w_set, w_ref, x_w, x_d, x_q, psi_hat, i_d, i_q, w_m, c: FocControl, M):
    """Indirect RFOC: voltage references, frame speed and controller-state derivatives.

    Parameters
    ----------
    w_set : scalar  Motor speed setpoint [rad/s].
    w_ref : scalar  Ramped speed reference (state) [rad/s].
    x_w : scalar  Speed-PI integrator (state) [A].
    x_d, x_q : scalar  Current-PI integrators (states) [V].
    psi_hat : scalar  Rotor flux estimate (state) [Wb].
    i_d, i_q : scalar  Measured stator currents in the controller's frame [A peak].
    w_m : scalar  Measured motor speed [rad/s].

    Returns
    -------
    tuple  (v_d, v_q [V], w_e [rad/s], [d w_ref, d x_w, d x_d, d x_q, d psi_hat]).
    """
    m = c.motor
    Rs, Rr, Lm, Lr, Ls, sig = m.stator_resistance_ohm, m.rotor_resistance_ohm, m.magnetizing_H, m.Lr, m.Ls, m.sigma
    a_c, a_s = c.current_bandwidth_rad_s, c.speed_bandwidth_rad_s
    r = c.speed_ramp_rate_rad_s2
    d_ref = r * M.tanh((w_set - w_ref) / (r * c.ramp_smoothing_s))
    # speed loop
    kp_w = a_s * c.inertia_kg_m2 / c.torque_constant_N_m_per_A
    ki_w = kp_w * a_s / 4.0
    e_w = w_ref - w_m
    i_d_ref = c.flux_current_A
    iq_max = math.sqrt((c.current_limit_A * SQRT2) ** 2 - i_d_ref**2)
    iq_u = kp_w * e_w + x_w
    iq_ref = M.fmax(-iq_max, M.fmin(iq_max, iq_u))
    d_xw = ki_w * e_w + a_s * (iq_ref - iq_u)
    # flux model and slip
    tau_r = Lr / Rr
    d_psi = (Lm * i_d - psi_hat) / tau_r
    psi_safe = M.fmax(psi_hat, 0.05 * c.rotor_flux_Wb)
    w_sl = Lm * i_q / (tau_r * psi_safe)
    w_e = m.pole_pairs * w_m + w_sl
    # current loops (IMC gains) with decoupling
    kp_i = a_c * sig * Ls
    ki_i = a_c * (Rs + Rr * Lm * Lm / (Lr * Lr))
    e_d, e_q = i_d_ref - i_d, iq_ref - i_q
    vd_u = kp_i * e_d + x_d - w_e * sig * Ls * i_q
    vq_u = kp_i * e_q + x_q + w_e * sig * Ls * i_d + w_e * (Lm / Lr) * psi_hat
    mag = M.sqrt(vd_u * vd_u + vq_u * vq_u + 1e-12)
    scale = M.fmin(1.0, c.voltage_limit_V / mag)
    v_d, v_q = vd_u * scale, vq_u * scale
    d_xd = ki_i * e_d + a_c * (v_d - vd_u)
    d_xq = ki_i * e_q + a_c * (v_q - vq_u)
    return v_d, v_q, w_e, [d_ref, d_xw, d_xd, d_xq, d_psi]


# ------------------------------------------------------------------------------------------------
# converters
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Converter:
    """Two-level voltage-source inverter.

    ========================== ===== ==============================================================
    Parameter                  Unit  Description
    ========================== ===== ==============================================================
    dc_link_V                  V     DC-link voltage V_dc
    switching_frequency_Hz     Hz    PWM carrier frequency (switching model)
    kind                       -     "averaged" (default) or "switching"
    ========================== ===== ==============================================================
    """

    dc_link_V: float
    switching_frequency_Hz: float = 1000.0
    kind: str = "averaged"

    def __post_init__(self):
        _pos("dc_link_V", self.dc_link_V, "V")
        _pos("switching_frequency_Hz", self.switching_frequency_Hz, "Hz")
        if self.kind not in ("averaged", "switching"):
            raise InputError("kind", self.kind, "must be 'averaged' or 'switching'")

    @property
    def max_voltage_V(self) -> float:
        """Largest |v_dq| in the linear range of SVPWM, V_dc / sqrt(3) [V]."""
        return self.dc_link_V / SQRT3


def converter_for(m: InductionMotorParams, margin: float = 1.05, **kw) -> Converter:
    """A converter whose linear range covers the rated voltage with ``margin``: V_dc = margin sqrt(2) V_LL."""
    return Converter(dc_link_V=margin * SQRT2 * m.rated_voltage_V, **kw)


def averaged_voltage(v_d, v_q, conv: Converter, M):
    """Reference voltage clamped to |v| <= V_dc / sqrt(3) [V]."""
    mag = M.sqrt(v_d * v_d + v_q * v_q + 1e-12)
    scale = M.fmin(1.0, conv.max_voltage_V / mag)
    return v_d * scale, v_q * scale


def switching_voltage(t, theta, v_d, v_q, conv: Converter, M):
    """Instantaneous dq voltage of a sine-triangle PWM bridge with min-max injection [V].

    Parameters
    ----------
    t : scalar  Time [s] (carrier phase).
    theta : scalar  Angle of the dq frame [rad].
    v_d, v_q : scalar  Reference voltage in the frame [V].
    """
    c, s = M.cos(theta), M.sin(theta)
    ca_, cb, cc = c, M.cos(theta - TWO_PI_3), M.cos(theta + TWO_PI_3)
    sa, sb, sc = s, M.sin(theta - TWO_PI_3), M.sin(theta + TWO_PI_3)
    va, vb, vc = v_d * ca_ - v_q * sa, v_d * cb - v_q * sb, v_d * cc - v_q * sc
    v0 = -0.5 * (M.fmax(va, M.fmax(vb, vc)) + M.fmin(va, M.fmin(vb, vc)))
    half = 0.5 * conv.dc_link_V
    ph = t * conv.switching_frequency_Hz + 0.25
    carrier = 4.0 * M.fabs(ph - M.floor(ph) - 0.5) - 1.0           # triangle in [-1, 1]
    la = half * M.sign((va + v0) / half - carrier)
    lb = half * M.sign((vb + v0) / half - carrier)
    lc = half * M.sign((vc + v0) / half - carrier)
    mean = (la + lb + lc) / 3.0
    an, bn, cn = la - mean, lb - mean, lc - mean
    vd_out = (2.0 / 3.0) * (an * ca_ + bn * cb + cn * cc)
    vq_out = -(2.0 / 3.0) * (an * sa + bn * sb + cn * sc)
    return vd_out, vq_out
