"""Closed-loop scenarios: pluggable drives, the plant simulator, disturbances and the runner.

Drives (one interface: ``reset(speed_rad_s, holdup_kg)`` and ``advance(speed_setpoint_rad_s,
holdup_kg, dt_s) -> dict(speed_rad_s=..., stator_current_A=..., electrical_power_W=...,
motor_torque_N_m=...)``; ``holdup_kg`` is the plant's ore holdup, which their load reads):

* :class:`ReducedDrive` (default) — the V/f drive of drive_models with its steady-state (reduced) motor,
  ``drive_models.drive.vf_drive(..., fidelity="reduced")``, seed-003 motor and drive train, loaded with
  the simulator's own table power (``MillLoad``), integrated by CVODES (CasADi) over each step.
* :class:`FmuDrive` — the drive FMU of :func:`drive_models.fmu.export_fmu` stepped through fmpy
  (FMI 2.0 co-simulation). Given a ``power`` function (the twin passes its surrogate table's net power),
  the FMU is loaded through its ``load_torque_N_m`` input with ``power / speed`` at each communication
  step, so the drive sees the same mill as the charge model; without one, the FMU's built-in Morrell load
  (the analytic tables use the same Morrell model at w = 0, so the two agree there).

:class:`MillSimulator` is the "true" mill: a (possibly perturbed) table evaluated through its exact
spline, the drive above, a hard feeder interlock with hysteresis, and the liner state integrated from
the wear rate (optionally accelerated). :func:`run_closed_loop` closes the loop
``u = controller.make_step(x_hat); y = sim.step(u); x_hat = estimator.update(y)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import pandas as pd

from milltwin.millbase.errors import InputError


# ------------------------------------------------------------------------------------------------ drives
class ReducedDrive:
    """A V/f drive with the reduced (steady-state) motor, loaded with a table's net power, integrated by
    CVODES.

    Parameters
    ----------
    plant : MillPlant  Gives the load power (its table) and the mill's critical speed.
    liner_state : float  Liner state for the load power (updated by :meth:`set_liner_state`).
    build_system : callable or None  ``build_system(power) -> IOSystem``: the drive (drive_models'
        ``vf_drive(..., fidelity="reduced")``) with the load ``power(speed_rad_s, holdup_kg) -> W`` (the
        drive's second input carries the holdup); None: the seed-003 4 MW drive.
    power : callable or None  ``power(speed_fraction_critical, holdup_kg, liner_state) -> W`` on
        CasADi SX; None: the plant's own net power (:meth:`MillPlant.net_power_expr`).
    slip_guess_fraction : float  Start of the equilibrium search, as a fraction of rated slip [-].
    """

    def __init__(self, plant, liner_state: float = 0.0, build_system=None, power=None,
                 slip_guess_fraction: float = 0.6):
        import casadi as ca

        self.plant = plant
        self.liner_state = float(liner_state)
        self.slip_guess_fraction = float(slip_guess_fraction)
        wc = plant.critical_speed_rad_s
        w_sym = ca.SX.sym("w")
        fP = plant.net_power_expr if power is None else power
        load_power = lambda speed, M: fP(speed / wc, M, w_sym)
        if build_system is None:
            from milltwin.drive_models.drive import seed003_vf_drive, vf_drive
            from milltwin.drive_models.drivetrain import MillLoad

            P = seed003_vf_drive("reduced").params
            self.system = vf_drive(P.motor, P.drivetrain, MillLoad(load_power), control=P.control,
                                   converter=P.converter, fidelity="reduced")
        else:
            self.system = build_system(load_power)
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        rhs = self.system.updfcn(0.0, x, u, self.system.params)
        y = self.system.outfcn(0.0, x, u, self.system.params)
        p = ca.vertcat(u, w_sym)
        self._rhs = ca.Function("drive_rhs", [x, p], [rhs])
        self._out = ca.Function("drive_out", [x, p], [y])
        self._ode = {"x": x, "p": p, "ode": rhs}
        self._integrators = {}
        self.outputs = self.system.outputs
        self.x = None

    def _integrator(self, dt):
        import casadi as ca

        key = round(float(dt), 9)
        if key not in self._integrators:
            self._integrators[key] = ca.integrator("drive_int", "cvodes", self._ode, 0.0, float(dt),
                                                   {"abstol": 1e-8, "reltol": 1e-8, "max_num_steps": 100000})
        return self._integrators[key]

    def set_liner_state(self, w: float):
        self.liner_state = float(w)

    def reset(self, speed_rad_s: float, holdup_kg: float):
        """Start at the drive's equilibrium at this speed and holdup (Newton on the right-hand side)."""
        from scipy.optimize import fsolve

        m, d = self.system.params.motor, self.system.params.drivetrain
        w_set = m.pole_pairs * d.gear_ratio * speed_rad_s
        p = [speed_rad_s, holdup_kg, self.liner_state]
        f = lambda z: np.asarray(self._rhs([z[0], w_set, z[1]], p)).ravel()[[0, 2]]
        z = fsolve(f, [speed_rad_s * d.gear_ratio, m.rated_slip * m.rated_omega_e * self.slip_guess_fraction],
                   xtol=1e-12)
        self.x = np.array([z[0], w_set, z[1]])
        return self._report(p)

    def _report(self, p):
        y = np.asarray(self._out(self.x, p)).ravel()
        o = dict(zip(self.outputs, y.tolist()))
        return {"speed_rad_s": o["mill_speed_rad_s"], "stator_current_A": o["stator_current_A"],
                "electrical_power_W": o["electrical_power_W"], "motor_torque_N_m": o["electromagnetic_torque_N_m"],
                "mill_power_W": o["mill_power_W"]}

    def advance(self, speed_setpoint_rad_s: float, holdup_kg: float, dt_s: float) -> dict:
        p = [speed_setpoint_rad_s, holdup_kg, self.liner_state]
        self.x = np.asarray(self._integrator(dt_s)(x0=self.x, p=p)["xf"]).ravel()
        return self._report(p)


class FmuDrive:
    """The drive FMU (FMI 2.0 co-simulation) stepped with fmpy.

    Parameters
    ----------
    fmu_path : path  An FMU from :func:`drive_models.fmu.export_fmu`.
    fidelity : int  1: dq motor, 0: reduced motor (the FMU's parameter).
    substep_s : float  The FMU's internal RK4 step [s].
    liner_state : float  The FMU's liner-state parameter (fixed at instantiation); a native FMU's liner state
        is a constant of its export, which must equal this.
    power : callable or None  ``power(speed_rad_s, holdup_kg, liner_state) -> W``: the mill model's
        net power (the surrogate table through the plant's charge model). Given, the FMU is loaded with the
        torque ``power / speed`` (its ``load_torque_N_m`` input), held over each communication step: at the
        initial speed on :meth:`reset`, at the speed setpoint on :meth:`advance`, so the drive sees the same
        mill as the charge model; None: the FMU's built-in Morrell load.
    filling : callable or None  ``filling(holdup_kg) -> charge filling [-]``, the FMU's ``filling_fraction``
        input (the plant's :meth:`MillPlant.table_filling`); None: the FMU's default filling (0.42), which
        only its built-in Morrell load reads.
    """

    def __init__(self, fmu_path, fidelity: int = 0, substep_s: float = 0.01, liner_state: float = 0.0,
                 power=None, filling=None):
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        self.path = str(fmu_path)
        self.md = fmpy.read_model_description(self.path)
        self.unzipdir = fmpy.extract(self.path)
        from milltwin.drive_models.native_fmu import GENERATION_TOOL

        self.native = self.md.generationTool == GENERATION_TOOL   # compiled C (else the pythonfmu slave)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._cls = FMU2Slave
        self.fidelity, self.substep_s, self.liner_state = int(fidelity), float(substep_s), float(liner_state)
        self.power = power
        self.filling = filling
        if power is None and filling is None:
            raise InputError("drive.filling", None, "is needed with the FMU's built-in Morrell load (give the "
                                                    "holdup's charge filling, or a power function)")
        if power is not None and not {"load_torque_N_m", "builtin_load"} <= set(self.vr):
            raise InputError("drive.fmu", self.path, "has no load_torque_N_m input (export it again with this "
                                                     "version of drive_models.fmu.export_fmu)")
        self.fmu = None
        self.t = 0.0

    def _load_torque(self, speed_rad_s, holdup_kg):
        w = max(float(speed_rad_s), 1e-3)
        return float(self.power(w, float(holdup_kg), self.liner_state)) / w

    def _filling(self, holdup_kg):
        return 0.42 if self.filling is None else float(self.filling(holdup_kg))

    def set_liner_state(self, w: float):
        self.liner_state = float(w)   # takes effect at the next reset (a fixed parameter or constant of the FMU)

    def reset(self, speed_rad_s: float, holdup_kg: float):
        if self.fmu is not None:
            self.fmu.terminate()
            self.fmu.freeInstance()
        fmu = self._cls(guid=self.md.guid, unzipDirectory=self.unzipdir,
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="drive")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        vr = self.vr
        fmu.setInteger([vr["fidelity"]], [self.fidelity])
        fmu.setReal([vr["substep_s"], vr["initial_mill_speed_rad_s"], vr["initial_filling_fraction"],
                     vr["mill_speed_setpoint_rad_s"], vr["filling_fraction"]],
                    [self.substep_s, speed_rad_s, self._filling(holdup_kg), speed_rad_s, self._filling(holdup_kg)])
        lw = self.variables.get("liner_wear_state")
        if lw is not None and lw.causality == "parameter":
            fmu.setReal([vr["liner_wear_state"]], [self.liner_state])
        elif lw is not None and abs(float(lw.start) - self.liner_state) > 1e-9:
            # a native FMU fixes the liner state (the mill's inertia) at export
            raise InputError("drive.fmu", self.path, f"was exported at liner state {float(lw.start):g}, this run starts "
                                                     f"at {self.liner_state:g}: export it at that state "
                                                     f"(milltwin drive export-fmu --liner-wear-state)")
        if self.power is not None:
            fmu.setBoolean([vr["builtin_load"]], [False])
            fmu.setReal([vr["load_torque_N_m"]], [self._load_torque(speed_rad_s, holdup_kg)])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self.fmu, self.t = fmu, 0.0
        return self._report()

    def _report(self):
        names = ["mill_speed_rad_s", "stator_current_A", "electrical_power_W", "electromagnetic_torque_N_m",
                 "mill_power_W"]
        v = self.fmu.getReal([self.vr[n] for n in names])
        return {"speed_rad_s": v[0], "stator_current_A": v[1], "electrical_power_W": v[2], "motor_torque_N_m": v[3],
                "mill_power_W": v[4]}

    def advance(self, speed_setpoint_rad_s: float, holdup_kg: float, dt_s: float) -> dict:
        vr = self.vr
        self.fmu.setReal([vr["mill_speed_setpoint_rad_s"], vr["filling_fraction"]],
                         [float(speed_setpoint_rad_s), self._filling(holdup_kg)])
        if self.power is not None:
            self.fmu.setReal([vr["load_torque_N_m"]], [self._load_torque(speed_setpoint_rad_s, holdup_kg)])
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=float(dt_s))
        self.t += float(dt_s)
        return self._report()

    def close(self):
        if self.fmu is not None:
            self.fmu.terminate()
            self.fmu.freeInstance()
            self.fmu = None


# ------------------------------------------------------------------------------------------------ disturbances
def _piecewise(times_s, values, ramp: bool = False) -> Callable:
    t = np.asarray(times_s, float)
    v = np.asarray(values, float)
    if ramp:
        return lambda tt: float(np.interp(tt, t, v))
    return lambda tt: float(v[max(int(np.searchsorted(t, tt, side="right")) - 1, 0)])


@dataclass
class Disturbances:
    """What the scenario does to the mill, and what the sensors add.

    ======================= ====== ===============================================================
    Field                   Unit   Description
    ======================= ====== ===============================================================
    hardness                -      callable t [s] -> true hardness (breakage-energy factor)
    feed_t_h                t/h    callable t [s] -> ore feed offered to the mill
    power_noise_std_W       W      power sensor noise (1 sigma); power_bias_W its bias
    weight_noise_std_kg     kg     load-cell noise; weight_bias_kg its bias
    speed_noise_std_rad_s   rad/s  speed sensor noise
    feed_noise_std_t_h      t/h    belt-scale noise on the feed the controller is told
    wear_acceleration       -      multiplies the liner wear rate (months of wear in a short run)
    ======================= ====== ===============================================================
    """

    hardness: Callable = lambda t: 1.0
    feed_t_h: Callable = lambda t: 250.0
    power_noise_std_W: float = 20e3
    power_bias_W: float = 0.0
    weight_noise_std_kg: float = 1000.0
    weight_bias_kg: float = 0.0
    speed_noise_std_rad_s: float = 1e-4
    feed_noise_std_t_h: float = 2.0
    wear_acceleration: float = 1.0

    @classmethod
    def standard_8h(cls) -> "Disturbances":
        """The standard 8-hour shift: hardness steps and a drift, feed steps.

        hardness 1.00; 1.15 from 1 h; drifting to 0.85 between 3 h and 5 h; 1.25 from 6.5 h.
        feed 250 t/h; 270 t/h from 2 h; 230 t/h from 5.5 h.
        """
        h = 3600.0
        hard_t = [0, 1 * h - 1, 1 * h, 3 * h, 5 * h, 6.5 * h - 1, 6.5 * h, 8 * h]
        hard_v = [1.0, 1.0, 1.15, 1.15, 0.85, 0.85, 1.25, 1.25]
        return cls(hardness=_piecewise(hard_t, hard_v, ramp=True),
                   feed_t_h=_piecewise([0, 2 * h, 5.5 * h], [250.0, 270.0, 230.0]))

    @classmethod
    def random(cls, rng: np.random.Generator, duration_s: float) -> "Disturbances":
        """Random hardness steps and drifts, feed changes, sensor noise and bias (stress scenarios)."""
        n = int(rng.integers(1, 5))
        t_h = np.sort(rng.uniform(0.0, duration_s, n))
        H = [float(rng.uniform(0.7, 1.5))]
        times, vals = [0.0], [H[0]]
        for t in t_h:
            if rng.random() < 0.5:      # step
                times += [t - 1e-3, t]
                vals += [vals[-1], float(rng.uniform(0.7, 1.5))]
            else:                       # drift to a new value by the next event
                times.append(t)
                vals.append(float(rng.uniform(0.7, 1.5)))
        times.append(duration_s + 1.0)
        vals.append(vals[-1])
        nf = int(rng.integers(0, 4))
        ft = np.concatenate([[0.0], np.sort(rng.uniform(0.0, duration_s, nf))])
        fv = rng.uniform(150.0, 330.0, ft.size)
        return cls(hardness=_piecewise(times, vals, ramp=True), feed_t_h=_piecewise(ft, fv),
                   power_noise_std_W=float(rng.uniform(0, 60e3)), power_bias_W=float(rng.uniform(-50e3, 50e3)),
                   weight_noise_std_kg=float(rng.uniform(0, 3000)), weight_bias_kg=float(rng.uniform(-3000, 3000)),
                   speed_noise_std_rad_s=float(rng.uniform(0, 5e-4)), feed_noise_std_t_h=float(rng.uniform(0, 10)))


# ------------------------------------------------------------------------------------------------ simulator
_TRUTH: dict = {}


def truth_plant(plant):
    """The simulator's version of a plant: the table's exact spline (``model="spline"``), two RK4 substeps,
    and no smooth feed cut (the simulator switches the feed itself). Cached per table and settings."""
    key = (id(plant.table), plant.limits, plant.ore, plant.economics, plant.grinding_power)
    if key not in _TRUTH:
        # the interlock's trip far away and sharp (the simulator switches the feed itself at the plant's trip)
        ore = replace(plant.ore, feed_trip_holdup_kg=100.0 * plant.feed_trip_holdup_kg,
                      feed_trip_width_kg=1e-3 * plant.feed_trip_holdup_kg)
        _TRUTH[key] = (plant.table, plant.__class__(plant.table, plant.limits, ore, plant.economics, 2, "spline",
                                                          plant.grinding_power))
        if len(_TRUTH) > 64:
            _TRUTH.pop(next(iter(_TRUTH)))
    return _TRUTH[key][1]


class MillSimulator:
    """The "true" mill for closed-loop runs.

    Parameters
    ----------
    plant : MillPlant  Truth model (its table may be perturbed against the controller's); evaluated with
        the table's own spline (``model="spline"``) and no smooth feed cut (the interlock here is a switch).
    drive : ReducedDrive, FmuDrive or None  Default :class:`ReducedDrive` on this plant's table.
    speed_rad_s, ore_holdup_kg, hardness, liner_state : initial state (holdup default: the plant's holdup
        scale, 0.1 of the mill volume of ore); ``filling_fraction`` gives the holdup as a charge filling
        instead (a stacked table only).
    substep_s : float  The drive and the charge are advanced in steps of at most this [s].
    interlock_hysteresis : float  The feed restarts when the holdup falls this fraction of the trip holdup
        below it.
    """

    def __init__(self, plant, drive=None, *, speed_rad_s=None, ore_holdup_kg=None, hardness=1.0,
                 liner_state=0.0, substep_s: float = 10.0, interlock_hysteresis: float = 0.025,
                 filling_fraction=None):
        import casadi as ca

        self.plant = truth_plant(plant)
        self.trip = plant.feed_trip_holdup_kg
        self.hyst = float(interlock_hysteresis) * self.trip
        if ore_holdup_kg is None and filling_fraction is not None:      # the start as a charge filling
            from .nmpc import holdup_of_filling

            ore_holdup_kg = holdup_of_filling(plant, filling_fraction, "filling_fraction")
        ore_holdup_kg = plant.holdup_scale_kg if ore_holdup_kg is None else ore_holdup_kg
        self.drive = ReducedDrive(self.plant, liner_state) if drive is None else drive
        self.substep_s = float(substep_s)
        M, H, sp, p, h = ca.SX.sym("M"), ca.SX.sym("H"), ca.SX.sym("speed"), ca.SX.sym("p", 2), ca.SX.sym("h")
        xn = self.plant.f_step(ca.vertcat(sp, M, H), sp, p, h)
        self._charge = ca.Function("charge_step", [M, H, sp, p, h], [xn[1]])
        wc = self.plant.critical_speed_rad_s
        self.state = {"speed_rad_s": 0.75 * wc if speed_rad_s is None else float(speed_rad_s),
                      "ore_holdup_kg": float(ore_holdup_kg), "hardness": float(hardness),
                      "liner_state": float(liner_state)}
        self.feed_on = self.state["ore_holdup_kg"] < self.trip
        if hasattr(self.drive, "set_liner_state"):
            self.drive.set_liner_state(liner_state)
        self.drive_out = self.drive.reset(self.state["speed_rad_s"], self.state["ore_holdup_kg"])
        self.t = 0.0

    def outputs(self) -> dict:
        s = self.state
        y = self.plant.outputs([s["speed_rad_s"], s["ore_holdup_kg"], s["hardness"]], None,
                               [s["liner_state"], 0.0])
        y.update(self.drive_out)
        return y

    def step(self, speed_setpoint_rad_s, feed_t_h, hardness, dt_s, wear_acceleration=1.0) -> dict:
        """Advance one sample with the setpoint held; returns sample means of the flows and the end state."""
        s = self.state
        s["hardness"] = float(hardness)
        n = max(1, int(math.ceil(dt_s / self.substep_s - 1e-9)))
        h = dt_s / n
        acc = {"throughput_kg": 0.0, "feed_accepted_kg": 0.0, "energy_J": 0.0, "wear_m3": 0.0, "max_current_A": 0.0,
               "max_power_W": 0.0, "max_torque_N_m": 0.0}
        F = float(feed_t_h) / 3.6
        for _ in range(n):
            M0 = s["ore_holdup_kg"]
            if self.feed_on and M0 >= self.trip:
                self.feed_on = False
            elif not self.feed_on and M0 < self.trip - self.hyst:
                self.feed_on = True
            F_in = F if self.feed_on else 0.0
            w0 = s["liner_state"]
            d = self.drive.advance(speed_setpoint_rad_s, M0, h)
            speed = d["speed_rad_s"]
            M1 = max(0.0, float(self._charge(M0, s["hardness"], 0.5 * (speed + s["speed_rad_s"]), [w0, F_in], h)))
            y = self.plant.outputs([speed, 0.5 * (M0 + M1), s["hardness"]], None, [w0, F_in])
            acc["throughput_kg"] += F_in * h - (M1 - M0)
            acc["feed_accepted_kg"] += F_in * h
            acc["energy_J"] += d["electrical_power_W"] * h
            dw = y["wear_volume_rate_m3_s"] * h * wear_acceleration
            acc["wear_m3"] += dw
            s["liner_state"] = min(1.0, w0 + dw / self.plant.liner_wearable_volume_m3)
            if hasattr(self.drive, "set_liner_state"):
                self.drive.set_liner_state(s["liner_state"])
            s["speed_rad_s"], s["ore_holdup_kg"] = speed, M1
            acc["max_current_A"] = max(acc["max_current_A"], d["stator_current_A"])
            acc["max_power_W"] = max(acc["max_power_W"], d["electrical_power_W"])
            acc["max_torque_N_m"] = max(acc["max_torque_N_m"], d["motor_torque_N_m"])
            self.drive_out = d
        self.t += dt_s
        return acc


# ------------------------------------------------------------------------------------------------ runner
@dataclass
class ClosedLoopResult:
    """Time series (``frame``: a pandas DataFrame, units in the column names) and KPIs (``kpis``)."""

    frame: pd.DataFrame
    kpis: dict = field(default_factory=dict)


def _hard_limit_violation(flt, u, u_prev, M, H, w, tol=1e-9) -> bool:
    if not math.isfinite(u):
        return True
    a, b = flt.window(u_prev)
    if u < a - tol * max(1.0, abs(a)) or u > b + tol * max(1.0, abs(b)):
        return True
    return bool(np.any(flt.ratios(u, M, H, w) > 1.0 + tol))


def run_closed_loop(controller, plant_sim: MillSimulator, estimator, disturbances: Disturbances,
                    duration_s: float, sample_time_s: float, seed: int = 0, progress=None) -> ClosedLoopResult:
    """Run a controller against the simulator.

    Parameters
    ----------
    controller : NMPC, FixedSpeed or PowerPI  Anything with ``make_step(x) -> u`` and ``last_solve``.
    plant_sim : MillSimulator  The true mill.
    estimator : EKF or None  None: the controller sees the true holdup and hardness.
    disturbances : Disturbances
    duration_s, sample_time_s : float  [s]
    seed : int  Seed of the sensor noise.
    progress : object with ``update(n)`` (e.g. tqdm) or None  Told of every sample.

    KPIs: ``throughput_t_h`` (mean ground ore), ``specific_energy_kWh_t`` (drive input energy per tonne
    ground), ``liner_wear_m3_per_t`` and ``liner_wear_g_per_t``, ``feed_lost_t`` (offered but refused at the
    interlock), ``constraint_violation_time_s`` (true holdup outside the soft band, or true current,
    torque or power above the hard limits), ``hard_limit_violations`` (steps whose setpoint broke the speed
    band, the ramp or the model limits at the estimate: must be 0), ``solver_failures`` (steps without a
    solution, so the fallback was used), ``primary_solver_failures`` (the configured solver failed, rescue
    included), ``rescued_by_ipopt``, ``fallbacks``,
    ``nan_count``, ``mean_solve_time_ms``, and the ``economic_cost`` [currency] and cost per tonne.
    """
    if not (duration_s > 0 and sample_time_s > 0):
        raise InputError("duration_s/sample_time_s", (duration_s, sample_time_s), "must be > 0 s")
    rng = np.random.default_rng(seed)
    dist = disturbances
    dt = float(sample_time_s)
    n = int(round(duration_s / dt))
    if n < 1:
        raise InputError("duration_s", duration_s, f"must be at least one sample ({dt:g} s)")
    pl = controller.plant
    lim = pl.limits
    flt = controller.filter
    econ = pl.economics
    c_E, c_w, v = pl.cost_rates()
    rows = []
    u_prev = None
    tot = {"throughput_kg": 0.0, "energy_J": 0.0, "wear_m3": 0.0, "feed_offered_kg": 0.0, "feed_accepted_kg": 0.0}
    viol_time = 0.0
    hard_viol = failures = fallbacks = nan_count = primary = rescued = 0
    solve_times = []
    y = plant_sim.outputs()
    for k in range(n):
        t = k * dt
        s = plant_sim.state
        F_true = float(dist.feed_t_h(t))
        meas_P = y["electrical_power_W"] + dist.power_bias_W + dist.power_noise_std_W * rng.standard_normal()
        meas_speed = y["speed_rad_s"] + dist.speed_noise_std_rad_s * rng.standard_normal()
        true_w = plant_sim.plant.outputs([s["speed_rad_s"], s["ore_holdup_kg"], s["hardness"]], None,
                                         [s["liner_state"], 0.0])["mill_weight_kg"]
        meas_W = true_w + dist.weight_bias_kg + dist.weight_noise_std_kg * rng.standard_normal()
        F_meas = max(0.0, F_true + dist.feed_noise_std_t_h * rng.standard_normal())
        feed_for_model = F_meas / 3.6 if plant_sim.feed_on else 0.0
        if estimator is not None:
            if k > 0:
                estimator.update(u_prev, meas_speed, meas_P, meas_W, s["liner_state"], last_feed, dt)
            M_hat, H_hat = estimator.estimate["ore_holdup_kg"], estimator.estimate["hardness"]
        else:
            M_hat, H_hat = s["ore_holdup_kg"], s["hardness"]
        x = {"speed_rad_s": meas_speed, "ore_holdup_kg": M_hat, "hardness": H_hat,
             "liner_state": s["liner_state"], "feed_kg_s": feed_for_model, "power_W": meas_P}
        prev_for_check = controller.u_prev
        u = controller.make_step(x)
        st = controller.last_solve
        if prev_for_check is None:
            prev_for_check = min(max(meas_speed, flt.lo), flt.hi)
        bad = _hard_limit_violation(flt, u, prev_for_check, M_hat, H_hat, s["liner_state"])
        hard_viol += bad
        failures += (not st.success)
        primary += bool(getattr(st, "primary_failed", False))
        rescued += bool(getattr(st, "rescued", False))
        fallbacks += bool(st.fallback)
        solve_times.append(st.time_s)
        last_feed = feed_for_model
        acc = plant_sim.step(u, F_true, float(dist.hardness(t + dt)), dt, dist.wear_acceleration)
        y = plant_sim.outputs()
        s = plant_sim.state
        tot["throughput_kg"] += acc["throughput_kg"]
        tot["energy_J"] += acc["energy_J"]
        tot["wear_m3"] += acc["wear_m3"]
        tot["feed_offered_kg"] += F_true / 3.6 * dt
        tot["feed_accepted_kg"] += acc["feed_accepted_kg"]
        band_lo, band_hi = econ.band_kg()
        out_band = not (band_lo <= s["ore_holdup_kg"] <= band_hi)
        over = (acc["max_current_A"] > lim.max_stator_current_A or acc["max_power_W"] > lim.max_electrical_power_W
                or acc["max_torque_N_m"] > lim.max_motor_torque_N_m)
        viol_time += dt * (out_band or over)
        vals = {"speed_setpoint_rad_s": u, "speed_rad_s": s["speed_rad_s"], "ore_holdup_kg": s["ore_holdup_kg"],
                "ore_holdup_estimate_kg": M_hat,
                "charge_filling": plant_sim.plant.charge.charge_filling(s["ore_holdup_kg"]),
                "filling_fraction": plant_sim.plant.table_filling(s["ore_holdup_kg"]),
                "filling_estimate": plant_sim.plant.table_filling(M_hat),
                "hardness": s["hardness"], "hardness_estimate": H_hat, "power_W": acc["energy_J"] / dt,
                "power_measured_W": meas_P, "stator_current_A": y["stator_current_A"],
                "motor_torque_N_m": y["motor_torque_N_m"], "mill_weight_kg": y["mill_weight_kg"],
                "throughput_t_h": acc["throughput_kg"] / dt * 3.6, "feed_t_h": F_true,
                "feed_accepted_t_h": acc["feed_accepted_kg"] / dt * 3.6, "liner_state": s["liner_state"],
                "wear_volume_rate_m3_s": acc["wear_m3"] / dt}
        nan_count += int(sum(not math.isfinite(float(q)) for q in vals.values()))
        rows.append({"time_s": t + dt, **vals, "solve_time_s": st.time_s, "iterations": st.iterations,
                     "solver_ok": st.success, "fallback": st.fallback, "hard_limit_violation": bad})
        u_prev = u
        if progress is not None:
            progress.update(1)
    frame = pd.DataFrame(rows)
    tonnes = tot["throughput_kg"] / 1000.0
    hours = n * dt / 3600.0
    cost = c_E * tot["energy_J"] + c_w * tot["wear_m3"]
    kpis = {
        "duration_h": hours,
        "throughput_t_h": tonnes / hours if hours > 0 else float("nan"),
        "specific_energy_kWh_t": tot["energy_J"] / 3.6e6 / tonnes if tonnes > 0 else float("inf"),
        "liner_wear_m3_per_t": tot["wear_m3"] / tonnes if tonnes > 0 else float("inf"),
        "liner_wear_g_per_t": tot["wear_m3"] * pl.mill.liner_density_kg_m3 * 1000.0 / tonnes
        if tonnes > 0 else float("inf"),
        "feed_lost_t": (tot["feed_offered_kg"] - tot["feed_accepted_kg"]) / 1000.0,
        "constraint_violation_time_s": viol_time,
        "hard_limit_violations": int(hard_viol),
        "solver_failures": int(failures),
        "primary_solver_failures": int(primary),
        "rescued_by_ipopt": int(rescued),
        "fallbacks": int(fallbacks),
        "nan_count": int(nan_count),
        "mean_solve_time_ms": 1e3 * float(np.mean(solve_times)) if solve_times else 0.0,
        "energy_cost": c_E * tot["energy_J"],
        "liner_wear_cost": c_w * tot["wear_m3"],
        "lost_feed_value": v * (tot["feed_offered_kg"] - tot["feed_accepted_kg"]),
        "economic_cost": cost + v * (tot["feed_offered_kg"] - tot["feed_accepted_kg"]),
        "cost_per_t": (cost + v * (tot["feed_offered_kg"] - tot["feed_accepted_kg"])) / tonnes if tonnes > 0 else float("inf"),
    }
    return ClosedLoopResult(frame, kpis)
