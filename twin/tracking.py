"""The plant tracker: the twin following a real mill from its measured signals (docs/plant_data.md).

One :class:`PlantTracker` serves the historian replay (``kind = "plant_tracking"``, :func:`replay`) and the
live service: it takes one interval of cleaned signals at a time (:mod:`twin.historian`) and

* applies the scenario's bad-data policy to each signal (hold the last good value for at most
  ``hold_max_s``, skip it, or stop);
* runs the EKF (:class:`mpc.EKF`) on the controller's own plant model (:class:`mpc.MillPlant` on the
  scenario's table, wear scaled by the liner's calibrated factor): states ore holdup [kg], ore hardness [-]
  and a random-walk power-model bias b (measured power = model + b, in the measured signal's unit), from
  the measured speed and feed as inputs and the measured power (or stator current) and mill weight. The
  EKF's prior is the scenario's ``operation.ore_holdup_kg`` and ``ore.hardness_factor``;
* advances the liner state w by the table's wear rate at the tracked point (``dw/dt = k_wear k_charge
  V_dot(s, J, w) / V_wearable``) and corrects it by the liner measurements the scenario gives (a scalar
  Kalman update; between measurements the 1-sigma of w grows as the wear scale factor's relative
  uncertainty times the wear since the last one, a fully correlated scale error);
* records the normalised innovation squared (NIS, ``nu^T S^-1 nu``; Bar-Shalom, Li and Kirubarajan,
  *Estimation with Applications to Tracking and Navigation*, 2001, sec. 5.4): a consistent filter's NIS
  averages its number of measurements, and the mean over a window of N samples lies inside the chi-square
  95 % band ``[chi2(0.025, N m) / N, chi2(0.975, N m) / N]``;
* every ``advisory_interval_s``, advises the speed (:func:`twin.advisory.advise`) at the tracked state:
  the table read at the tracked filling, its power and wear scaled by the charge-mass factor of the tracked
  holdup (:class:`millbase.charge.ChargeModel`), the tracked bias added to the power drawn (it costs
  energy and counts against the power limit; converted to mill net power by the model's own slope),
  the tracked hardness. The uncertainty band is the range of the advice over the state's 1-sigma points
  (``z +/- L e_i``, ``L L^T = P``), together with the candidates the table's errors cannot tell apart;
* beside each advice, a model estimate of what following it over the interval would have changed against
  what was run (electrical energy, ore ground, liner state), at the tracked state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError

from .historian import HANDLED

USED = ("speed", "feed", "power", "current", "load")      # the signals the tracker reads (water, sound: counted only)


@dataclass(frozen=True)
class TrackerSpec:
    """``[tracker]`` of a plant_tracking scenario (noise model of the EKF and the intervals)."""
    interval_s: float = 60.0
    advisory_interval_s: float = 900.0
    power_std: float = 20e3                 # measured power [W] (or current [A]) noise, 1 sigma
    weight_std_kg: float = 1000.0
    hardness_rate_std: float = 2e-4         # 1/sqrt(s)
    power_bias_rate_std: float = 30.0       # W/sqrt(s) (A/sqrt(s) on current)
    initial_power_bias_std: float = 100e3   # W (A)
    initial_hardness_std: float = 0.3
    initial_holdup_std_kg: float | None = None
    holdup_rate_std_kg: float | None = None
    running_speed_fraction: float = 0.3     # below this fraction of critical the mill counts as stopped
    nis_window_h: float = 1.0
    advise_for_feed: bool = True            # the advice must grind the feed measured over the last advisory interval


def tracker_spec(t) -> TrackerSpec:
    kw = {}
    pos = lambda v: v > 0
    for key, kind, hi, unit in (("interval_s", "float", 3600.0, "s"), ("advisory_interval_s", "float", 86400.0, "s"),
                                ("power_std", "float", 1e8, "W (A on a current tag)"),
                                ("weight_std_kg", "float", 1e7, "kg"), ("hardness_rate_std", "float", 1.0, "1/sqrt(s)"),
                                ("power_bias_rate_std", "float", 1e6, "W/sqrt(s) (A/sqrt(s) on current)"),
                                ("initial_power_bias_std", "float", 1e8, "W (A)"),
                                ("initial_hardness_std", "float", 10.0, ""),
                                ("initial_holdup_std_kg", "float", 1e8, "kg"), ("holdup_rate_std_kg", "float", 1e6, "kg/sqrt(s)"),
                                ("running_speed_fraction", "float", 1.0, "of critical"), ("nis_window_h", "float", 1e3, "h")):
        if t.has(key):
            kw[key] = t.get(key, kind, check=lambda v, hi=hi: pos(v) and v <= hi, allowed=f"must be in (0, {hi:g}] {unit}")
    kw["advise_for_feed"] = t.get("advise_for_feed", "bool", True)
    t.finish()
    s = TrackerSpec(**kw)
    if s.advisory_interval_s < s.interval_s:
        raise InputError("tracker.advisory_interval_s", s.advisory_interval_s,
                         f"must be >= tracker.interval_s ({s.interval_s:g} s)")
    return s


# ------------------------------------------------------------------------------------------- the plant
def build_plant(sc, case, t):
    """The tracker's :class:`mpc.MillPlant` (exact table spline, wear scaled by the liner's factor) with its
    drive limits from the scenario's motor, the mill's facts, and the holdup prior [kg] (the scenario's
    ``operation.ore_holdup_kg``, or on a stacked table its filling's holdup)."""
    from milltwin import mpc
    from milltwin.millbase import table_schema as schema

    from .closed_loop import charge_inputs, wear_scaled_table
    from .drive_transient import build_drive
    from .tables import check_speed_band, mill_facts

    facts = mill_facts(t)
    wc = facts.critical_speed_rad_s
    lo, hi = check_speed_band(t, sc.operation.speed_band_fraction_critical)
    M0, ore_kw, _, _ = charge_inputs(sc, t)       # the closed loop's reading of the charge (holdup prior, trip)
    w0 = sc.liner.state
    J0 = sc.operation.filling_fraction
    s0 = sc.operation.speed_fraction_critical or 0.5 * (lo + hi)
    table_power = lambda speed, J: float(t.evaluate(schema.NET_POWER, speed / wc, J0, w0, extrapolation="clamp"))
    system, _ = build_drive(sc, case, "reduced", power=table_power)
    limits = mpc.DriveLimits.from_drive(system, operating_point=(s0 * wc, J0), speed_min_fraction_critical=lo,
                                        speed_max_fraction_critical=hi,
                                        drive_time_constant_s=sc.drive.drive_time_constant_s)
    ore = mpc.OreSettings(specific_energy_kWh_t=sc.ore.specific_energy_kWh_t, **ore_kw)
    econ = mpc.EconomicSettings(energy_price_per_MWh=1000.0 * sc.economics.energy_price_per_kWh,
                                relining_cost=sc.economics.reline_cost)
    plant = mpc.MillPlant(wear_scaled_table(t, sc.liner.wear_scale_factor), limits, ore, econ, model="spline",
                          grinding_power=sc.ore.grinding_power)
    return plant, facts, M0


def liner_readings(sc, facts):
    """(operating hours, liner state w, its 1-sigma) of the scenario's liner measurements, or None."""
    if sc.liner.measurements_csv is None:
        return None
    from .calibration import read_measurements, state_of_reading

    m = read_measurements(sc.liner.measurements_csv)
    if m.quantity not in ("liner_mass_kg", "liner_volume_m3"):
        raise InputError("liner.measurements_csv", str(sc.liner.measurements_csv),
                         "a plant_tracking scenario reads liner_mass_kg or liner_volume_m3 (lifter heights need the "
                         "worn profiles of a maintenance plan)")
    w = state_of_reading(m.quantity, m.values, facts)
    # a reading's 1 sigma in w: the linear map's slope times the reading's own
    w_sd = abs(float(state_of_reading(m.quantity, sc.liner.measurement_std, facts) - state_of_reading(m.quantity, 0.0, facts)))
    return m.operating_h, w, w_sd


class PlantTracker:
    """The tracker of one mill (see the module docstring)."""

    def __init__(self, sc, case, t, policy, *, power_signal: str = "power"):
        from milltwin import mpc

        self.sc, self.t, self.policy = sc, t, policy
        self.spec = sc.tracker
        self.plant, self.facts, holdup0 = build_plant(sc, case, t)
        self.wc = self.facts.critical_speed_rad_s
        self.power_signal = power_signal
        sp = self.spec
        es = mpc.EKFSettings(power_std_W=sp.power_std, weight_std_kg=sp.weight_std_kg,
                             holdup_rate_std_kg=sp.holdup_rate_std_kg, hardness_rate_std=sp.hardness_rate_std,
                             initial_holdup_std_kg=sp.initial_holdup_std_kg, initial_hardness_std=sp.initial_hardness_std,
                             power_bias_rate_std_W=sp.power_bias_rate_std, initial_power_bias_std_W=sp.initial_power_bias_std,
                             power_output="power_W" if power_signal == "power" else "stator_current_A")
        self.ekf = mpc.EKF(self.plant, es, holdup0_kg=holdup0, hardness0=sc.ore.hardness_factor)
        self.charge = self.plant.charge
        from dataclasses import replace

        from .runner import _economics, _reline_state

        w_rel, _ = _reline_state(sc, self.facts)
        # the advice on the tracker's own model: its holdup kinetics, charge and drive efficiency
        o, lim = self.plant.ore, self.plant.limits
        self.econ = replace(_economics(sc, self.facts, w_rel), ball_filling_fraction=o.ball_filling_fraction,
                            ore_bulk_density_kg_m3=o.ore_bulk_density_kg_m3,
                            ore_half_saturation_kg=o.ore_half_saturation_kg,
                            drive_efficiency=lim.gear_efficiency * lim.motor_efficiency)
        self.w = float(sc.liner.state)
        self.w_ref, self.w_sd_ref = self.w, 0.0
        self.w_sd = 0.0
        self.operating_h = float(sc.liner.operating_h_at_start or 0.0)
        self.readings = liner_readings(sc, self.facts)
        self.next_reading = 0
        if self.readings is not None:       # readings before the start are history: the first one after it
            self.next_reading = int(np.searchsorted(self.readings[0], self.operating_h, side="right"))
        self.last_good = {}                 # signal -> (value, elapsed s)
        self.last_input = {"speed": None, "feed": None}
        self.elapsed_s = 0.0
        self.handling = {sig: {"held": 0, "skipped": 0} for sig in USED}
        self.stopped = None

    # ---------------------------------------------------------------------------------- one interval
    def _apply(self, sig, value, reason):
        """The value the tracker uses for ``sig`` this interval, or None; the action taken."""
        if reason == "" and value is not None and math.isfinite(value):
            self.last_good[sig] = (value, self.elapsed_s)
            return value, ""
        act = self.policy.action(reason or "nan")
        if act == "stop":
            return None, "stop"
        if act == "hold" and sig in self.last_good and self.elapsed_s - self.last_good[sig][1] <= self.policy.hold_max_s:
            self.handling[sig]["held"] += 1
            return self.last_good[sig][0], "hold"
        self.handling[sig]["skipped"] += 1
        return None, "skip"

    def step(self, values: dict, reasons: dict, dt_s: float) -> dict:
        """Advance over one interval of ``dt_s`` with the interval's signals (SI; ``reasons`` per signal, ""
        for good). Returns the interval's row; ``self.stopped`` is set when the policy stops the tracking."""
        self.elapsed_s += dt_s
        used, acts = {}, {}
        for sig in (s_ for s_ in values if s_ in USED):
            used[sig], acts[sig] = self._apply(sig, values[sig], reasons.get(sig, ""))
            if acts[sig] == "stop":
                self.stopped = {"signal": sig, "reason": reasons.get(sig) or "nan", "elapsed_s": self.elapsed_s}
                return None
        speed, feed = used.get("speed"), used.get("feed")
        inputs_ok = speed is not None and feed is not None
        if speed is not None:
            self.last_input["speed"] = speed
        if feed is not None:
            self.last_input["feed"] = feed
        sp_use = self.last_input["speed"] if speed is None else speed
        fd_use = self.last_input["feed"] if feed is None else feed
        if sp_use is None or fd_use is None:            # nothing known yet to predict with
            return {"update": "none", **{f"{s}_action": a for s, a in acts.items()}}
        pw = used.get(self.power_signal)
        wt = used.get("load")
        if not inputs_ok:                               # an input missing: predict with the last, no correction
            pw = wt = None
        e = self.ekf.update(sp_use, sp_use, pw, wt, self.w, fd_use, dt_s)
        sd = self.ekf.std
        # the liner: dw/dt at the tracked point (the plant's wear output is scaled by k and the charge factor)
        x = [sp_use, e["ore_holdup_kg"], e["hardness"]]
        y = self.plant.outputs(x, sp_use, [self.w, fd_use])
        dw = y["wear_volume_rate_m3_s"] / self.facts.wearable_volume_m3 * dt_s
        running = sp_use >= self.spec.running_speed_fraction * self.wc
        if running:
            self.w += dw
            self.operating_h += dt_s / 3600.0
        self.w_sd = math.hypot(self.w_sd_ref, self.sc.liner.wear_scale_factor_rel_sd * (self.w - self.w_ref))
        reading = None
        w_pred, w_pred_sd = self.w, self.w_sd
        if self.readings is not None and self.next_reading < len(self.readings[0]) \
                and self.operating_h >= self.readings[0][self.next_reading]:
            i = self.next_reading
            z, r_sd = float(self.readings[1][i]), float(self.readings[2])
            K = self.w_sd**2 / (self.w_sd**2 + r_sd**2)
            reading = z
            self.w = self.w + K * (z - self.w)
            self.w_sd = math.sqrt(max((1.0 - K) * self.w_sd**2, 0.0))
            self.w_ref, self.w_sd_ref = self.w, self.w_sd
            self.next_reading += 1
        n_meas = self.ekf.last_dof
        row = {"speed_fraction_critical": sp_use / self.wc, "speed_rpm": sp_use * 60.0 / (2.0 * math.pi),
               "feed_t_h": fd_use * 3.6,
               f"{self.power_signal}_measured": values.get(self.power_signal),
               f"{self.power_signal}_predicted": self.ekf.last_prediction[0],
               "weight_measured_kg": values.get("load"), "weight_predicted_kg": self.ekf.last_prediction[1],
               "ore_holdup_kg": e["ore_holdup_kg"], "ore_holdup_sd_kg": sd["ore_holdup_kg"],
               "hardness": e["hardness"], "hardness_sd": sd["hardness"],
               "power_bias": e.get("power_bias_W", float("nan")), "power_bias_sd": sd.get("power_bias_W", float("nan")),
               "filling_fraction": e["filling_fraction"], "liner_state": self.w, "liner_state_sd": self.w_sd,
               "liner_reading": reading, "liner_state_predicted": w_pred, "liner_state_predicted_sd": w_pred_sd,
               "operating_h": self.operating_h,
               "nis": self.ekf.last_nis, "nis_dof": n_meas,
               "update": "predict_only" if n_meas == 0 else "full" if n_meas == 2 else "partial"}
        for s_, a in acts.items():
            row[f"{s_}_flag"] = reasons.get(s_, "")
            row[f"{s_}_action"] = a
        return row

    # ---------------------------------------------------------------------------------- advice
    def _advice_inputs(self, zs, speed, feed):
        """What the advice reads at each state of ``zs`` (rows (holdup, hardness[, bias])): holdup and hardness
        within their bounds, the table's filling there, the charge-mass factor, and the bias as mill net power
        (the measured signal's bias over the model's slope d measured / d net power, taken once at the first
        state: on power it is the drive efficiency, on current nearly so across a few sigma)."""
        zs = np.atleast_2d(np.asarray(zs, float))
        lo_h, hi_h = self.ekf.settings.hardness_bounds
        M = np.maximum(zs[:, 0], 0.0)
        H = np.clip(zs[:, 1], lo_h, hi_h)
        ch, ax = self.charge, self.t.axes["filling_fraction"]
        J = np.full_like(M, self.sc.operation.filling_fraction) if ch.reading == "voids" \
            else np.asarray(ch.table_filling(M), float)
        J = np.clip(J, float(ax[0]), float(ax[-1]))
        k = np.asarray(ch.power_factor(M), float) * np.ones_like(M)
        b = np.zeros_like(M)
        if zs.shape[1] == 3 and self.ekf.bias_state:
            p = [self.w, feed]
            dM = max(1e-3 * M[0], 10.0)
            y0 = self.plant.outputs([speed, M[0], H[0]], speed, p)
            y1 = self.plant.outputs([speed, M[0] + dM, H[0]], speed, p)
            key = "power_W" if self.power_signal == "power" else "stator_current_A"
            dy = y1[key] - y0[key]
            if abs(dy) > 1e-12:
                b = zs[:, 2] * (y1["net_power_W"] - y0["net_power_W"]) / dy
        return M, H, J, k, b

    def advise(self, feed_t_h=None):
        """The advice at the tracked state (grinding at least ``feed_t_h`` when given), its band over the
        1-sigma points, and the state it used."""
        from .advisory import advise

        sc, op = self.sc, self.sc.operation
        speed = self.last_input["speed"] or 0.5 * sum(op.speed_band_fraction_critical) * self.wc
        feed = self.last_input["feed"] or 0.0
        z = np.array(self.ekf.z, float)
        P = 0.5 * (self.ekf.P + self.ekf.P.T)
        try:
            L = np.linalg.cholesky(P + 1e-12 * np.diag(np.maximum(np.diag(P), 1e-12)))
        except np.linalg.LinAlgError:
            L = np.diag(np.sqrt(np.maximum(np.diag(P), 0.0)))
        zs = np.array([z] + [z + sgn * L[:, i] for i in range(len(z)) for sgn in (1.0, -1.0)])
        M, H, J, k, b = self._advice_inputs(zs, speed, feed)
        half = self.econ.ore_half_saturation_kg
        a = advise(self.t, self.facts, self.econ, filling_fraction=float(J[0]), liner_state=self._table_w(self.w),
                   band=op.speed_band_fraction_critical, objective=op.objective, max_power_W=op.max_power_W,
                   candidates=op.candidates, wear_scale_factor=sc.liner.wear_scale_factor, hardness_factor=float(H[0]),
                   currency=sc.economics.currency, wear_scale_factor_rel_sd=sc.liner.wear_scale_factor_rel_sd or 0.0,
                   charge_factor=float(k[0]), power_bias_W=float(b[0]), holdup_kg=float(M[0]) if half is not None else None,
                   min_throughput_t_h=feed_t_h, on_infeasible="lowest_power")
        speeds = [a.speed_fraction_critical, *self._grid_optima((M[1:], H[1:], J[1:], k[1:], b[1:]), feed_t_h)]
        c = a.candidates
        same = c.loc[c["indistinguishable_from_best"], "speed_fraction_critical"]
        lo = min(min(speeds), float(same.min()) if len(same) else a.speed_fraction_critical)
        hi = max(max(speeds), float(same.max()) if len(same) else a.speed_fraction_critical)
        return a, (lo, hi), {"ore_holdup_kg": float(M[0]), "hardness": float(H[0]), "filling_fraction": float(J[0]),
                             "charge_factor": float(k[0]), "power_bias_net_W": float(b[0]), "liner_state": self.w,
                             "feed_t_h": float("nan") if feed_t_h is None else float(feed_t_h)}

    def _table_w(self, w):
        """The liner state where the table is read: its axis ends the liner's reach."""
        return min(w, float(self.t.axes["liner_state"][-1]))

    BAND_GRID = 81      # speeds over the band at which the 1-sigma points' optima are read (0.25 % of critical
                        # apart on a 0.65-0.85 band)

    def _grid_optima(self, inputs, min_t_h=None):
        """The best speed on a grid of :attr:`BAND_GRID` speeds over the band for each state's advice inputs
        (:meth:`_advice_inputs`; one vectorised evaluation of the operating point; the central advice is
        refined, these are not), falling back as the advice does."""
        from .tables import operating_point

        sc, op = self.sc, self.sc.operation
        M, H, J, k, b = inputs
        lo, hi = op.speed_band_fraction_critical
        s = np.linspace(lo, hi, self.BAND_GRID)
        col = lambda v: np.asarray(v, float)[:, None]          # noqa: E731
        p = operating_point(self.t, self.facts, self.econ, s[None, :], col(J), self._table_w(self.w),
                            wear_scale_factor=sc.liner.wear_scale_factor, hardness_factor=col(H), charge_factor=col(k),
                            power_bias_W=col(b), holdup_kg=col(M) if self.econ.ore_half_saturation_kg is not None else None,
                            extrapolation="clamp")
        power_ok = (p["net_power_W"] <= op.max_power_W) if op.max_power_W is not None else np.ones_like(p["net_power_W"], bool)
        feed_ok = (p["throughput_t_h"] >= min_t_h) if min_t_h is not None else np.ones_like(power_ok)
        obj = p["cost_per_t"] if op.objective == "min_cost_per_tonne" else -p["throughput_t_h"]
        obj = np.where(power_ok & feed_ok, obj, np.inf)
        best = np.argmin(obj, axis=1)
        ok = np.isfinite(obj[np.arange(len(M)), best])
        # as the advice: nothing grinds the feed under the limit -> the most throughput under it; nothing under
        # the limit -> the lowest power
        most = np.argmax(np.where(power_ok, p["throughput_t_h"], -np.inf), axis=1)
        any_power = power_ok.any(axis=1)
        low = np.argmin(p["net_power_W"], axis=1)
        return s[np.where(ok, best, np.where(any_power, most, low))].tolist()

    def what_if(self, state, advised_fraction, actual_fraction, dt_s):
        """Model estimate of following the advice instead of what was run over ``dt_s``: the change in
        electrical energy [kWh], ore ground [t] and liner state [-] (advised minus actual)."""
        from .tables import operating_point

        sc = self.sc
        kw = dict(wear_scale_factor=sc.liner.wear_scale_factor, hardness_factor=state["hardness"],
                  charge_factor=state["charge_factor"], power_bias_W=state["power_bias_net_W"],
                  holdup_kg=state["ore_holdup_kg"] if self.econ.ore_half_saturation_kg is not None else None,
                  extrapolation="clamp")
        p = operating_point(self.t, self.facts, self.econ, np.array([advised_fraction, actual_fraction]),
                            state["filling_fraction"], self._table_w(state["liner_state"]), **kw)
        d = lambda name: float(p[name][0] - p[name][1])
        return {"energy_kWh": d("electrical_power_W") * dt_s / 3.6e6, "ore_t": d("throughput_kg_s") * dt_s / 1000.0,
                "liner_state": d("liner_state_rate_1_s") * dt_s,
                "cost": (d("energy_cost_rate_per_s") + d("liner_cost_rate_per_s")) * dt_s}


# ------------------------------------------------------------------------------------------- replay
def nis_consistency(nis, dof, per_window: int):
    """Windows of ``per_window`` updates (the updates with measurements): (index of the window's first row,
    mean NIS / dof, whether the window's NIS lies in the chi-square 95 % band of its total dof, that dof)."""
    from scipy.stats import chi2

    nis, dof = np.asarray(nis, float), np.asarray(dof, float)
    rows = np.nonzero(np.isfinite(nis) & (dof > 0))[0]
    out = []
    for i in range(0, len(rows) - per_window + 1, per_window):
        w = rows[i:i + per_window]
        n, m = nis[w].sum(), dof[w].sum()
        out.append((int(w[0]), n / m, bool(chi2.ppf(0.025, m) <= n <= chi2.ppf(0.975, m)), m))
    return out


class TrackingSession:
    """A tracker fed interval by interval, with the advice at its cadence: the one loop of the replay and the
    live service. ``interval(end, values, reasons)`` returns ``(row, closed_advice)``: the interval's row
    (None once the policy stopped the tracking) and the advice whose interval just ended, completed with the
    speed actually run after it and the model estimate of following it (None between advisories)."""

    def __init__(self, sc, case, t):
        h = sc.historian
        self.sc = sc
        self.tracker = PlantTracker(sc, case, t, h.policy, power_signal="power" if "power" in h.tags else "current")
        self.dt = sc.tracker.interval_s
        self.adv_every = max(1, int(round(sc.tracker.advisory_interval_s / self.dt)))
        self.i = 0
        self.pending = None                # the last advice, waiting for the speeds actually run after it
        self.run_speeds = []
        self.run_feeds = []                # the feed measured since the last advice [t/h]
        self.latest_advice = None

    def interval(self, end, values, reasons):
        tr = self.tracker
        if tr.stopped is not None:
            return None, None
        row = tr.step(values, reasons, self.dt)
        if row is None:
            return None, None
        self.i += 1
        row = {"time": end, **row}
        if "speed_fraction_critical" in row and reasons.get("speed", "") == "":
            self.run_speeds.append(row["speed_fraction_critical"])
        if "feed_t_h" in row and reasons.get("feed", "") == "":
            self.run_feeds.append(row["feed_t_h"])
        closed = None
        if self.i % self.adv_every == 0 and "hardness" in row:
            closed = self.close_advice()
            feed = None
            if self.sc.tracker.advise_for_feed:    # the interval's measured feed; none good in it: the last known
                last = tr.last_input.get("feed")
                feed = float(np.mean(self.run_feeds)) if self.run_feeds else (None if last is None else 3.6 * last)
            a, band, state = tr.advise(feed)
            self.pending = {"time": end.isoformat(), "advised_speed_fraction_critical": a.speed_fraction_critical,
                            "advised_speed_rpm": a.speed_rpm, "band_low_fraction_critical": band[0],
                            "band_high_fraction_critical": band[1], "binding": a.binding, "reason": a.reason,
                            "net_power_at_advice_W": a.point["net_power_W"], "cost_per_t_at_advice": a.point["cost_per_t"],
                            **{f"tracked_{k}": v for k, v in state.items()}, "_state": state}
            self.latest_advice = {k: v for k, v in self.pending.items() if k != "_state"}
            self.run_speeds = []
            self.run_feeds = []
        return row, closed

    def close_advice(self):
        """The pending advice with what was run after it (None when there is none)."""
        p = self.pending
        if p is None:
            return None
        self.pending = None
        state = p.pop("_state")
        if self.run_speeds:
            act = float(np.mean(self.run_speeds))
            p["actual_speed_fraction_critical"] = act
            wi = self.tracker.what_if(state, p["advised_speed_fraction_critical"], act, self.sc.tracker.advisory_interval_s)
            p.update({f"if_followed_{k}": v for k, v in wi.items()})
        return p

    # ------------------------------------------------------------------------- saved state (the live service)
    def state_dict(self) -> dict:
        tr, e = self.tracker, self.tracker.ekf
        return {"i": self.i, "pending": self.pending, "run_speeds": list(self.run_speeds),
                "run_feeds": list(self.run_feeds),
                "latest_advice": self.latest_advice,
                "ekf": {"z": e.z.tolist(), "P": e.P.tolist()},
                "tracker": {k: getattr(tr, k) for k in ("w", "w_sd", "w_ref", "w_sd_ref", "operating_h", "next_reading",
                                                        "elapsed_s", "handling", "stopped")}
                | {"last_good": {k: list(v) for k, v in tr.last_good.items()}, "last_input": dict(tr.last_input)}}

    def load_state(self, d: dict) -> None:
        tr, e = self.tracker, self.tracker.ekf
        self.i, self.pending, self.run_speeds = int(d["i"]), d["pending"], list(d["run_speeds"])
        self.run_feeds = list(d.get("run_feeds", []))
        self.latest_advice = d.get("latest_advice")
        e.z, e.P = np.array(d["ekf"]["z"], float), np.array(d["ekf"]["P"], float)
        for k, v in d["tracker"].items():
            if k == "last_good":
                v = {s: tuple(x) for s, x in v.items()}
            setattr(tr, k, v)


def replay(sc, case, t, progress: bool = False):
    """Track the historian export of ``sc`` interval by interval: (tracking frame, advice frame, data
    quality summary, tracker)."""
    import pandas as pd

    from .historian import clean, read_export

    h = sc.historian
    ses = TrackingSession(sc, case, t)
    tr = ses.tracker
    data = clean(h, read_export(h), ses.dt, tr.wc)
    n = len(data.time)
    rows, advice = [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="interval", desc="tracking", mininterval=1.0)
    for i in range(n):
        vals = {s: float(data.values[s][i]) for s in h.tags}
        rs = {s: data.reasons[s][i] for s in h.tags}
        row, closed = ses.interval(data.time[i], vals, rs)
        if bar is not None:
            bar.update(1)
        if row is None:
            break
        rows.append(row)
        if closed is not None:
            advice.append(closed)
    last = ses.close_advice()
    if last is not None:
        advice.append(last)
    if bar is not None:
        bar.close()
    return pd.DataFrame(rows), pd.DataFrame(advice), data, tr


# ------------------------------------------------------------------------------------------- the scenario kind
def run_plant_tracking(sc, case, out, store, progress: bool = False):
    """The ``plant_tracking`` kind for :func:`twin.runner.run`: replay, summary, report sections and series."""
    import time as _time

    import pandas as pd

    from . import report as rp
    from .tables import load_table

    t = load_table(sc.mill.table_path, case)
    t0 = _time.perf_counter()
    frame, adv, data, tr = replay(sc, case, t, progress=progress)
    wall = _time.perf_counter() - t0
    if frame.empty or "hardness" not in frame:
        raise InputError("historian.file", str(sc.historian.path), "no interval could be tracked (no speed and feed "
                                                                   "known before the tracking stopped)")
    ps = tr.power_signal
    unit = "W" if ps == "power" else "A"
    per = max(1, int(round(sc.tracker.nis_window_h * 3600.0 / sc.tracker.interval_s)))
    win = nis_consistency(frame["nis"], frame["nis_dof"], per)
    ok = np.isfinite(frame["nis"].to_numpy(float)) & (frame["nis_dof"].to_numpy(float) > 0)
    nis_mean = float(frame.loc[ok, "nis"].sum() / frame.loc[ok, "nis_dof"].sum()) if ok.any() else float("nan")
    last = frame.dropna(subset=["hardness"]).iloc[-1]
    quality = data.summary()
    quality["handling"] = {s: v for s, v in tr.handling.items() if s in sc.historian.tags}
    quality["policy"] = {k: getattr(sc.historian.policy, k) for k in (*HANDLED.values(), "hold_max_s")}
    followed = {}
    for key, label in (("energy_kWh", "electrical_energy_kWh"), ("ore_t", "ore_ground_t"),
                       ("liner_state", "liner_state"), ("cost", "cost")):
        col = f"if_followed_{key}"
        followed[label] = float(adv[col].sum()) if col in adv else float("nan")
    span_h = float((frame["time"].iloc[-1] - frame["time"].iloc[0]).total_seconds() / 3600.0)
    results = {
        "span_h": span_h, "intervals_tracked": int(len(frame)), "stopped": tr.stopped,
        "estimate_end": {"ore_holdup_kg": float(last["ore_holdup_kg"]), "ore_holdup_sd_kg": float(last["ore_holdup_sd_kg"]),
                         "hardness": float(last["hardness"]), "hardness_sd": float(last["hardness_sd"]),
                         f"power_bias_{unit}": float(last["power_bias"]), f"power_bias_sd_{unit}": float(last["power_bias_sd"]),
                         "filling_fraction": float(last["filling_fraction"])},
        "liner_state_start": float(sc.liner.state), "liner_state_end": float(last["liner_state"]),
        "liner_state_sd_end": float(last["liner_state_sd"]), "operating_h_end": float(last["operating_h"]),
        "liner_readings_applied": int(frame["liner_reading"].notna().sum()),
        "nis": {"mean_per_measurement": nis_mean, "windows": len(win), "window_h": sc.tracker.nis_window_h,
                "windows_inside_95pct": int(sum(w[2] for w in win)),
                "share_inside_95pct": float(np.mean([w[2] for w in win])) if win else float("nan"),
                "reading": "a consistent filter averages 1 per measurement; the share of windows inside the chi-square "
                           "95 % band should be near 0.95 (lower: the model or its noise settings miss the data)"},
        "advisories": int(len(adv)),
        "advised_speed_mean_fraction_critical": float(adv["advised_speed_fraction_critical"].mean()) if len(adv) else None,
        "actual_speed_mean_fraction_critical": float(adv["actual_speed_fraction_critical"].mean())
        if "actual_speed_fraction_critical" in adv else None,
        "if_advice_followed_model_estimate": {**followed,
                                              "note": "model estimate (the tracked state, the table and the economics), "
                                                      "advised minus actual summed over the advisory intervals; not a "
                                                      "measurement"},
        "data_quality": quality, "tracker_wall_s": wall,
        "store_role": "observed",
    }
    # times as the plant reads them: in the export's own zone (the tracker works in UTC)
    zone = data.zone
    local = (lambda ts: [pd.Timestamp(x).tz_convert(zone).isoformat() for x in ts]) if zone is not None else \
        (lambda ts: [pd.Timestamp(x).isoformat() for x in ts])
    frame = frame.copy()
    frame["time"] = local(frame["time"])
    adv = adv.copy()
    if len(adv):
        adv["time"] = local(adv["time"])
    imgs = _plots(frame, adv, tr, out, unit, zone, win)
    qrows = [(f"{sig}: {kind}", v) for sig, c in quality["by_tag"].items() for kind, v in c.items() if v]
    qrows += [(f"rows: {k}", v) for k, v in quality["rows"].items()]
    qrows += [(f"{sig}: held / skipped intervals", f"{h['held']} / {h['skipped']}") for sig, h in quality["handling"].items()]
    e = results["estimate_end"]
    est_rows = [("ore holdup [t]", f"{e['ore_holdup_kg'] / 1e3:.2f} ± {e['ore_holdup_sd_kg'] / 1e3:.2f}"),
                ("ore hardness factor", f"{e['hardness']:.3f} ± {e['hardness_sd']:.3f}"),
                (f"power-model bias (measured − table) [{'kW' if unit == 'W' else 'A'}]",
                 f"{e[f'power_bias_{unit}'] / (1e3 if unit == 'W' else 1):.1f} ± {e[f'power_bias_sd_{unit}'] / (1e3 if unit == 'W' else 1):.1f}"),
                ("liner state w", f"{results['liner_state_end']:.4f} ± {results['liner_state_sd_end']:.4f}"),
                ("mean NIS per measurement (1 when consistent)", nis_mean),
                ("NIS windows inside the 95 % band", f"{results['nis']['windows_inside_95pct']} of {len(win)}")]
    fol_rows = [("electrical energy [kWh]", followed["electrical_energy_kWh"]), ("ore ground [t]", followed["ore_ground_t"]),
                ("liner state", followed["liner_state"]), (f"energy and liner cost [{sc.economics.currency}]", followed["cost"])]
    stop_par = ([f"The tracking stopped at {tr.stopped['elapsed_s'] / 3600:.2f} h: {tr.stopped['signal']} was "
                 f"{tr.stopped['reason']} and the scenario's policy for it is 'stop'."] if tr.stopped else [])
    sections = [
        rp.Section("Tracked state", stop_par + [
            f"{len(frame)} intervals of {sc.tracker.interval_s:g} s over {span_h:.1f} h from {sc.historian.path.name}. "
            "The EKF follows the ore holdup, the ore hardness and the table's power bias; bands are ±2 sigma."],
            [(imgs["power"], "Measured and predicted (one step ahead) power"), (imgs["state"], "Estimates with their ±2σ bands"),
             (imgs["nis"], f"Normalised innovations squared, means over {sc.tracker.nis_window_h:g} h windows, with the "
                          "chi-square 95 % band")],
            [("At the end of the export", est_rows)]),
        rp.Section("Advice along the way", [
            f"{len(adv)} advisories, every {sc.tracker.advisory_interval_s / 60:g} min, at the tracked state. The band is "
            "the range of the advice over the state's 1-sigma points and the candidates the table cannot tell apart.",
            "What following the advice would have changed is a model estimate, not a measurement."],
            [(imgs["advice"], "Advised speed with its band, and the speed run")],
            [("If the advice had been followed (model estimate, advised − actual)", fol_rows)]),
        rp.Section("Data quality", ["Every bad sample found in the export, by tag and kind, and how the tracker handled "
                                    "the intervals it left without a value (docs/plant_data.md)."],
                   [(imgs["quality"], "Bad data over time")], [("Counts", qrows)]),
    ]
    rates = {"tracker_interval_s": sc.tracker.interval_s, "advisory_interval_s": sc.tracker.advisory_interval_s,
             "tracker_wall_s_per_interval": wall / max(len(frame), 1)}
    files = list(imgs.values())
    return rp.KindOutput(results, sections, {"tracking": frame, "advice": adv}, files, rates)


def _plots(frame, adv, tr, out, unit, zone, nis_windows):
    import pandas as pd
    from matplotlib.dates import AutoDateLocator, ConciseDateFormatter

    from . import report as rp

    tz = zone if zone is not None else "UTC"
    to_local = lambda col: pd.to_datetime(col, utc=True).dt.tz_convert(tz)          # noqa: E731

    def dates(ax):
        """Time axes in the plant's zone."""
        loc = AutoDateLocator(tz=tz)
        ax.xaxis.set_major_locator(loc)
        ax.xaxis.set_major_formatter(ConciseDateFormatter(loc, tz=tz))
        ax.set_xlabel(f"time (UTC{pd.Timestamp.now(tz=tz).strftime('%z')[:3]}:{pd.Timestamp.now(tz=tz).strftime('%z')[3:]})"
                      if zone is not None else "time (UTC)")

    t = to_local(frame["time"])
    imgs = {}
    ps = tr.power_signal
    f = 1e-3 if unit == "W" else 1.0
    u = "kW" if unit == "W" else "A"
    fig, ax = rp.figure(2, 1, size=(9, 6), sharex=True)
    ax[0, 0].plot(t, frame[f"{ps}_measured"] * f, ".", ms=1.5, label="measured", color="0.5")
    ax[0, 0].plot(t, frame[f"{ps}_predicted"] * f, "-", lw=0.8, label="predicted (EKF, one step)", color="C0")
    ax[0, 0].set_ylabel(f"{'motor power' if unit == 'W' else 'stator current'} [{u}]")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].plot(t, frame["weight_measured_kg"] / 1e3, ".", ms=1.5, color="0.5", label="measured")
    ax[1, 0].plot(t, frame["weight_predicted_kg"] / 1e3, "-", lw=0.8, color="C1", label="predicted")
    ax[1, 0].set_ylabel("mill weight [t]")
    ax[1, 0].legend(fontsize=8)
    dates(ax[1, 0])
    imgs["power"] = rp.save(fig, out / "tracking_power.png")
    fig, ax = rp.figure(4, 1, size=(9, 9), sharex=True)
    for i, (col, sd, lab, k) in enumerate((("ore_holdup_kg", "ore_holdup_sd_kg", "ore holdup [t]", 1e-3),
                                           ("hardness", "hardness_sd", "ore hardness factor", 1.0),
                                           ("power_bias", "power_bias_sd", f"power bias [{u}]", f),
                                           ("liner_state", "liner_state_sd", "liner state w", 1.0))):
        y, s = frame[col].to_numpy(float) * k, frame[sd].to_numpy(float) * k
        ax[i, 0].plot(t, y, lw=0.9)
        ax[i, 0].fill_between(t, y - 2 * s, y + 2 * s, alpha=0.25, lw=0)
        ax[i, 0].set_ylabel(lab)
    dates(ax[3, 0])
    imgs["state"] = rp.save(fig, out / "tracking_state.png")
    fig, ax = rp.figure(1, 1, size=(9, 3.2))
    if nis_windows:
        from scipy.stats import chi2

        first, ratio, _, dof = (np.array(c) for c in zip(*nis_windows))
        tm = t.iloc[first]
        ax[0, 0].plot(tm, ratio, ".-", lw=0.7, ms=3, label="mean NIS per measurement over each window")
        ax[0, 0].plot(tm, chi2.ppf(0.975, dof) / dof, "r:", lw=0.8, label="95 % band")
        ax[0, 0].plot(tm, chi2.ppf(0.025, dof) / dof, "r:", lw=0.8)
        ax[0, 0].set_yscale("log")
        ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_ylabel("NIS / dof")
    dates(ax[0, 0])
    imgs["nis"] = rp.save(fig, out / "tracking_nis.png")
    fig, ax = rp.figure(1, 1, size=(9, 3.5))
    if len(adv):
        ta = to_local(adv["time"])
        ax[0, 0].step(ta, 100 * adv["advised_speed_fraction_critical"], where="post", label="advised", color="C2")
        ax[0, 0].fill_between(ta, 100 * adv["band_low_fraction_critical"], 100 * adv["band_high_fraction_critical"],
                              step="post", alpha=0.2, color="C2", lw=0, label="band")
    ax[0, 0].plot(t, 100 * frame["speed_fraction_critical"], lw=0.7, color="k", label="run by the operator")
    ax[0, 0].set_ylabel("speed [% of critical]")
    ax[0, 0].legend(fontsize=8)
    dates(ax[0, 0])
    imgs["advice"] = rp.save(fig, out / "tracking_advice.png")
    fig, ax = rp.figure(1, 1, size=(9, 3.2))
    sigs = [s for s in ("speed", "feed", "power", "current", "load") if f"{s}_flag" in frame]
    kinds = ["nan", "out_of_range", "stuck", "spike", "gap", "missing_day", "bad_quality"]
    for j, s in enumerate(sigs):
        fl = frame[f"{s}_flag"].fillna("").to_numpy(object)
        for c, kd in enumerate(kinds):
            m = fl == kd
            if m.any():
                ax[0, 0].plot(t[m], np.full(m.sum(), j), "|", ms=8, color=f"C{c}",
                              label=kd if j == 0 or not any(frame[f"{q}_flag"].eq(kd).any() for q in sigs[:j]) else None)
    ax[0, 0].set_yticks(range(len(sigs)), sigs)
    ax[0, 0].set_ylim(-0.5, len(sigs) + 0.3)                  # room above the rows for the legend
    ax[0, 0].legend(fontsize=7, ncol=7, loc="upper center", frameon=False)
    dates(ax[0, 0])
    imgs["quality"] = rp.save(fig, out / "tracking_quality.png")
    return imgs
