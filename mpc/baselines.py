"""Baseline speed controllers with the NMPC's ``make_step(x) -> u`` signature: fixed speed and PI control
of the mill power. Both pass their setpoint through the same :class:`mpc.nmpc.HardLimitFilter`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from milltwin.millbase.errors import InputError

from .nmpc import HardLimitFilter, SolveStats, _state_of


class _Base:
    def __init__(self, plant, sample_time_s: float):
        if not (math.isfinite(sample_time_s) and sample_time_s > 0):
            raise InputError("sample_time_s", sample_time_s, "must be > 0 s")
        self.plant = plant
        self.sample_time_s = float(sample_time_s)
        self.filter = HardLimitFilter(plant, sample_time_s)
        self._state = {"speed_rad_s": float("nan"), "ore_holdup_kg": plant.holdup_scale_kg, "hardness": 1.0,
                       "liner_state": 0.0, "feed_kg_s": plant.ore.nominal_feed_t_h / 3.6, "power_W": float("nan")}
        self.reset()

    def reset(self):
        self.u_prev = None
        self.last_solve = SolveStats(success=True, status="baseline")

    def _filtered(self, u, st):
        if self.u_prev is None:
            self.u_prev = min(max(st["speed_rad_s"], self.filter.lo), self.filter.hi)
        u, moved, infeasible = self.filter.project(u, self.u_prev, st["ore_holdup_kg"], st["hardness"],
                                                   st["liner_state"])
        self.last_solve = SolveStats(success=True, status="baseline", filter_moved=moved, limits_infeasible=infeasible)
        self.u_prev = u
        return u


class FixedSpeed(_Base):
    """Constant speed setpoint (ramped there within the limits).

    Parameters
    ----------
    plant : MillPlant
    speed_rad_s : float  The setpoint [rad/s]; default 75 % of critical (seed 003: 13.69 rpm = 74.5 %).
    sample_time_s : float  [s]
    """

    def __init__(self, plant, speed_rad_s: float | None = None, sample_time_s: float = 30.0):
        lo, hi = plant.speed_bounds_rad_s()
        self.speed_rad_s = 0.75 * plant.critical_speed_rad_s if speed_rad_s is None else float(speed_rad_s)
        if not lo <= self.speed_rad_s <= hi:
            raise InputError("speed_rad_s", speed_rad_s, f"must be inside the speed band [{lo:.4g}, {hi:.4g}] rad/s")
        super().__init__(plant, sample_time_s)

    def make_step(self, x) -> float:
        st = _state_of(x, self._state, self.plant)
        self._state = st
        return self._filtered(self.speed_rad_s, st)


@dataclass(frozen=True)
class PISettings:
    """PI on electrical power: ``u = u_0 + K_p (e + (1/T_i) int e dt)``, ``e = P_set - P_meas``.

    ==================== ========= ================================================================
    Parameter            Unit      Description
    ==================== ========= ================================================================
    power_setpoint_W     W         power to hold
    gain_rad_s_per_W     rad/s/W   K_p
    integral_time_s      s         T_i
    ==================== ========= ================================================================
    """

    power_setpoint_W: float = 2.6e6
    gain_rad_s_per_W: float = 1.0e-7
    integral_time_s: float = 300.0


class PowerPI(_Base):
    """PI control of the measured electrical power by the speed setpoint, with anti-windup (the integral is
    frozen whenever the hard-limit filter moves the output)."""

    def __init__(self, plant, settings: PISettings | None = None, sample_time_s: float = 30.0,
                 initial_speed_rad_s: float | None = None):
        self.settings = settings or PISettings()
        s = self.settings
        if not (s.gain_rad_s_per_W > 0 and s.integral_time_s > 0 and s.power_setpoint_W > 0):
            raise InputError("PISettings", s, "gain, integral time and setpoint must be > 0")
        self.u0 = 0.75 * plant.critical_speed_rad_s if initial_speed_rad_s is None else float(initial_speed_rad_s)
        super().__init__(plant, sample_time_s)

    def reset(self):
        super().reset()
        self.integral_W_s = 0.0

    def make_step(self, x) -> float:
        st = _state_of(x, self._state, self.plant)
        self._state = st
        P = st.get("power_W", float("nan"))
        s = self.settings
        if not math.isfinite(P):
            raise InputError("x.power_W", P, "PowerPI needs the measured power")
        e = s.power_setpoint_W - P
        trial = self.integral_W_s + e * self.sample_time_s
        u_raw = self.u0 + s.gain_rad_s_per_W * (e + trial / s.integral_time_s)
        u = self._filtered(u_raw, st)
        if not self.last_solve.filter_moved:
            self.integral_W_s = trial
        return u
