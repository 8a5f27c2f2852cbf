"""Extended Kalman filter for the ore holdup and ore hardness from measured power, speed and mill weight.

Discrete EKF (Simon, *Optimal State Estimation*, 2006, sec. 13.2) on ``z = (ore_holdup_kg, hardness)``
with the plant's sample map (:attr:`MillPlant.f_step`, the measured speed and the applied setpoint as
inputs) and the measurement ``y = (electrical power [W], mill weight [kg])`` (weight optional) from
:attr:`MillPlant.f_out`; Jacobians by CasADi's algorithmic differentiation. Hardness is a random walk
(process noise ``hardness_rate_std``); the holdup gets process noise for model error. Power alone
observes the holdup through the power curve and the hardness through the holdup's drift against the
measured feed; the weight observes the ore holdup directly (the liner's mass loss ``w m_wearable`` is
subtracted with the liner state given).
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError


@dataclass(frozen=True)
class EKFSettings:
    """Noise model of :class:`EKF`.

    ========================= ======== ============================================================
    Parameter                 Unit     Description
    ========================= ======== ============================================================
    power_std_W               W        power measurement noise (1 sigma)
    weight_std_kg             kg       weight measurement noise (1 sigma); None: weight not used
    holdup_rate_std_kg        kg/√s    process noise of the holdup (model error); None: 2e-4 of the
                                       plant's holdup scale (0.1 of the mill volume of ore) per √s
    hardness_rate_std         1/√s     random-walk intensity of the hardness
    initial_holdup_std_kg     kg       prior 1 sigma of the holdup; None: half the holdup scale
    initial_hardness_std      -        prior 1 sigma of the hardness
    power_bias_rate_std_W     W/√s     random-walk intensity of a power-model bias state b (measured power =
                                       model + b); 0: no bias state. Used only with the weight measured
                                       (power alone cannot tell b from the holdup)
    initial_power_bias_std_W  W        prior 1 sigma of b
    hardness_bounds           -        the estimate is kept inside (physical range of the factor)
    power_output              -        the measured power-like output of :data:`MillPlant.OUTPUTS`: "power_W"
                                       (electrical power; the default) or "stator_current_A" (a plant that
                                       logs the motor current); power_std_W and the bias are then in A
    ========================= ======== ============================================================
    """

    power_std_W: float = 20e3
    weight_std_kg: float | None = 1000.0
    holdup_rate_std_kg: float | None = None
    hardness_rate_std: float = 2e-4
    initial_holdup_std_kg: float | None = None
    initial_hardness_std: float = 0.3
    hardness_bounds: tuple = (0.3, 3.0)
    power_bias_rate_std_W: float = 0.0
    initial_power_bias_std_W: float = 50e3
    power_output: str = "power_W"

    def __post_init__(self):
        if self.power_output not in ("power_W", "stator_current_A"):
            raise InputError("power_output", self.power_output, "must be 'power_W' or 'stator_current_A'")
        for name in ("power_std_W", "holdup_rate_std_kg", "hardness_rate_std", "initial_holdup_std_kg",
                     "initial_hardness_std"):
            v = getattr(self, name)
            if v is None and name.endswith("_kg"):
                continue
            if not (math.isfinite(v) and v > 0):
                raise InputError(name, v, "must be > 0")
        for name in ("power_bias_rate_std_W", "initial_power_bias_std_W"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(name, v, "must be >= 0 W")
        if self.weight_std_kg is not None and not self.weight_std_kg > 0:
            raise InputError("weight_std_kg", self.weight_std_kg, "must be > 0 kg or None")


class EKF:
    """EKF for (ore holdup, hardness).

    Parameters
    ----------
    plant : MillPlant  The estimator's model.
    settings : EKFSettings
    holdup0_kg, hardness0 : float  Prior mean (holdup default: the plant's holdup scale).
    filling0 : float or None  The prior holdup given as a charge filling instead (a stacked table only).

    Use: ``update(setpoint_rad_s, measured_speed_rad_s, power_W, weight_kg, liner_state, feed_kg_s, dt_s)``
    after each sample; ``estimate`` is ``dict(ore_holdup_kg=..., hardness=...)``; ``P`` the covariance.
    """

    def __init__(self, plant, settings: EKFSettings | None = None, holdup0_kg: float | None = None,
                 hardness0: float = 1.0, filling0: float | None = None):
        import casadi as ca

        self.plant = plant
        self.settings = settings or EKFSettings()
        z, sp, u, p, dt = ca.SX.sym("z", 2), ca.SX.sym("speed"), ca.SX.sym("u"), ca.SX.sym("p", 2), ca.SX.sym("dt")
        x = ca.vertcat(sp, z)
        xn = plant.f_step(x, u, p, dt)
        y = plant.f_out(ca.vertcat(u, z), u, p)     # at the end of the sample the speed is the setpoint
        idx = plant.OUTPUTS
        h = ca.vertcat(y[idx.index(self.settings.power_output)], y[idx.index("mill_weight_kg")])
        self._f = ca.Function("ekf_f", [z, sp, u, p, dt], [xn[1:3], ca.jacobian(xn[1:3], z)])
        self._h = ca.Function("ekf_h", [z, u, p], [h, ca.jacobian(h, z)])
        Ms = plant.holdup_scale_kg
        self.holdup_rate_std_kg = self.settings.holdup_rate_std_kg or 2e-4 * Ms
        self.initial_holdup_std_kg = self.settings.initial_holdup_std_kg or 0.5 * Ms
        if filling0 is not None and holdup0_kg is None:          # the prior as a charge filling (stacked table)
            from .nmpc import holdup_of_filling

            holdup0_kg = holdup_of_filling(plant, filling0, "filling0")
        self.reset(holdup0_kg, hardness0)

    @property
    def bias_state(self) -> bool:
        """Whether the filter carries a power-model bias (its third state)."""
        s = self.settings
        return s.power_bias_rate_std_W > 0 and s.weight_std_kg is not None

    def reset(self, holdup0_kg: float | None = None, hardness0: float = 1.0):
        """Back to the prior (mean and covariance); the CasADi functions are kept."""
        s = self.settings
        M0 = self.plant.holdup_scale_kg if holdup0_kg is None else float(holdup0_kg)
        z = [M0, hardness0]
        d = [self.initial_holdup_std_kg**2, s.initial_hardness_std**2]
        if self.bias_state:
            z.append(0.0)
            d.append(s.initial_power_bias_std_W**2)
        self.z = np.array(z, float)
        self.P = np.diag(d)
        self.innovations = collections.deque(maxlen=1024)     # the latest innovations (a live tracker runs for months)
        self.last_nis = float("nan")            # normalised innovation squared of the last update, and its dof
        self.last_dof = 0
        self.last_prediction = (float("nan"), float("nan"))

    @property
    def estimate(self) -> dict:
        """The holdup [kg] and hardness, the table's filling at that holdup (``filling_fraction``), and the
        power-model bias [W] when the filter carries it (``power_bias_W``)."""
        e = {"ore_holdup_kg": float(self.z[0]), "hardness": float(self.z[1]),
             "filling_fraction": float(self.plant.charge.table_filling(float(self.z[0])))}
        if self.bias_state:
            e["power_bias_W"] = float(self.z[2])
        return e

    @property
    def std(self) -> dict:
        """1-sigma of the estimate (square roots of the covariance's diagonal), keyed as :attr:`estimate`."""
        sd = np.sqrt(np.maximum(np.diag(self.P), 0.0))
        e = {"ore_holdup_kg": float(sd[0]), "hardness": float(sd[1])}
        if self.bias_state:
            e["power_bias_W"] = float(sd[2])
        return e

    def update(self, setpoint_rad_s, measured_speed_rad_s, power_W, weight_kg, liner_state, feed_kg_s, dt_s):
        """Predict over one sample with the applied setpoint, then correct with the new measurements; a
        measurement given as None or NaN is left out of the correction (neither: the prediction stands)."""
        s = self.settings
        p = [liner_state, feed_kg_s]
        nb = 1 if self.bias_state else 0
        zp, A = self._f(self.z[:2], measured_speed_rad_s, setpoint_rad_s, p, dt_s)
        zp, A = np.asarray(zp).ravel(), np.asarray(A)
        q = [self.holdup_rate_std_kg**2, s.hardness_rate_std**2]
        if nb:                                   # the bias is a random walk: it carries over unchanged
            zp = np.append(zp, self.z[2])
            A = np.block([[A, np.zeros((2, 1))], [np.zeros((1, 2)), np.ones((1, 1))]])
            q.append(s.power_bias_rate_std_W**2)
        Q = np.diag(q) * dt_s
        Pp = A @ self.P @ A.T + Q
        yh, C = self._h(zp[:2], setpoint_rad_s, p)
        yh, C = np.asarray(yh).ravel(), np.asarray(C)
        if nb:                                   # measured power = model + b; the weight does not see b
            yh = yh + np.array([zp[2], 0.0])
            C = np.hstack([C, np.array([[1.0], [0.0]])])
        self.last_prediction = (float(yh[0]), float(yh[1]))     # one-step-ahead (power, weight), bias included
        use = [power_W is not None and math.isfinite(power_W),
               s.weight_std_kg is not None and weight_kg is not None and math.isfinite(weight_kg)]
        rows = [i for i in (0, 1) if use[i]]
        if rows:
            yh, C = yh[rows], C[rows]
            y = np.array([power_W if use[0] else 0.0, weight_kg if use[1] else 0.0], float)[rows]
            R = np.diag([s.power_std_W**2, (s.weight_std_kg or 1.0)**2])[np.ix_(rows, rows)]
            S_inv = np.linalg.inv(C @ Pp @ C.T + R)
            K = Pp @ C.T @ S_inv
            innov = y - yh
            z = zp + K @ innov
            I_KC = np.eye(len(z)) - K @ C
            P = I_KC @ Pp @ I_KC.T + K @ R @ K.T          # Joseph form (stays symmetric positive definite)
            self.last_nis, self.last_dof = float(innov @ S_inv @ innov), len(rows)
            self.innovations.append(innov)
        else:                                    # nothing measured this sample: the prediction stands
            z, P = zp, 0.5 * (Pp + Pp.T)
            self.last_nis, self.last_dof = float("nan"), 0
        lo, hi = s.hardness_bounds
        z[0] = max(z[0], 0.0)
        z[1] = min(max(z[1], lo), hi)
        self.z, self.P = z, P
        return self.estimate
