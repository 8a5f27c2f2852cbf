"""Closed loop over hours: NMPC (or a baseline) + drive (Python reduced drive or the drive FMU) + mill.

Built on :mod:`mpc`: the controller's plant :class:`mpc.MillPlant` from the scenario's table,
drive limits from the scenario's motor and gear (:meth:`mpc.DriveLimits.from_drive`), ore and charge
(:class:`mpc.OreSettings`), economics (:class:`mpc.EconomicSettings`); the "true" mill
:class:`mpc.MillSimulator` with a drive; the runner :func:`mpc.run_closed_loop`
(``u = controller.make_step(x_hat); y = sim.step(u); x_hat = estimator.update(y)``).

Drives:

* ``model = "python"`` — :func:`scenario_reduced_drive`: :class:`mpc.ReducedDrive` built on the scenario's
  own motor and drive train (:func:`twin.drive_transient.build_drive`): drive_models' V/f drive with the
  reduced (steady-state) motor, loaded with the table's net power, integrated by CVODES over each substep.
* ``model = "fmu"`` — :class:`mpc.FmuDrive`: the seed-003 drive FMU through fmpy (reduced motor); only for
  the seed-003 mill, whose drive the FMU is. The FMU is the native one (compiled C), exported at the run's
  liner state, or the pythonfmu one where this machine has no C compiler (the summary says which).

Multi-rate: the controller acts every ``sample_time_s``; the drive and the charge advance in substeps of
``drive_time_step_s`` (default min(10 s, sample)); the liner state moves with the wear rate at the
substep (a slow parameter for the controller).
"""
from __future__ import annotations

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

from . import report as rp


def scenario_reduced_drive(scenario, case, plant, liner_state: float = 0.0):
    """:class:`mpc.ReducedDrive` with the scenario's own motor and drive train
    (:func:`twin.drive_transient.build_drive`), loaded with the table's exact spline through the plant's
    charge model."""
    from milltwin import mpc
    from milltwin.mpc.plant import sx_interpolant

    from .drive_transient import build_drive

    fP = plant.through_charge(sx_interpolant(plant.table, schema.NET_POWER))
    return mpc.ReducedDrive(plant, liner_state,
                            build_system=lambda power: build_drive(scenario, case, "reduced", power=power)[0],
                            power=fP, slip_guess_fraction=0.3)


def charge_inputs(sc, t):
    """The closed loop's (and the plant tracker's: no controller, no band) charge inputs in the plant's units: (initial holdup [kg], ore settings, economics
    fields, the table's charge model), with the fillings a scenario may give on a stacked table (``operation.filling_fraction``,
    ``ore.feed_trip_filling``, ``controller.filling_band``) read as holdups through the table's charge
    model (:class:`millbase.charge.ChargeModel`). On a table whose ore sits in the bed's voids a filling
    does not give the holdup: the scenario gives ``operation.ore_holdup_kg`` (and the trip and band in kg)."""
    from milltwin.millbase.charge import ChargeModel

    from .tables import mill_facts

    ore = dict(sc.ore.charge)
    econ = dict(sc.controller.economics) if sc.controller is not None else {}
    facts = mill_facts(t)
    ch = ChargeModel.from_table(t.meta, ore.get("ball_filling_fraction", 0.30), facts.volume_m3,
                                ore.get("ore_bulk_density_kg_m3", 1900.0))
    op = sc.operation
    if ch.reading == "voids":
        for name, given in (("ore.feed_trip_filling", "feed_trip_filling" in ore),
                            ("controller.filling_band", "filling_band" in econ)):
            if given:
                raise InputError(name, ore.get("feed_trip_filling", econ.get("filling_band")),
                                 "is a filling; this table's ore sits in the ball bed's voids, where the filling is "
                                 "the ball loading whatever the holdup: give it in kg (feed_trip_holdup_kg, "
                                 "holdup_band_kg)")
        if op.ore_holdup_kg is None:
            raise InputError("operation.ore_holdup_kg", None, "is required: this table's ore sits in the ball bed's "
                                                              "voids, so the filling does not give the holdup")
        if abs(op.filling_fraction - ch.ball_loading) > 1e-9:
            raise InputError("operation.filling_fraction", op.filling_fraction,
                             f"must equal ore.ball_filling_fraction ({ch.ball_loading:g}): with the ore in the bed's "
                             "voids the charge filling is the ball loading")
        M0 = op.ore_holdup_kg
    else:
        if op.ore_holdup_kg is not None and abs(ch.table_filling(op.ore_holdup_kg) - op.filling_fraction) > 1e-3:
            raise InputError("operation.ore_holdup_kg", op.ore_holdup_kg,
                             f"gives the charge filling {ch.table_filling(op.ore_holdup_kg):.4f}, not the "
                             f"operation.filling_fraction {op.filling_fraction:g} (ore above the ball bed at "
                             f"{ch.ore_bulk_density_kg_m3:g} kg/m^3): give one of them")
        M0 = ch.holdup_at_filling(op.filling_fraction) if op.ore_holdup_kg is None else op.ore_holdup_kg
        if "feed_trip_filling" in ore:
            ore["feed_trip_holdup_kg"] = ch.holdup_at_filling(ore.pop("feed_trip_filling"))
        if "filling_band" in econ:
            a, b = econ.pop("filling_band")
            econ["holdup_min_kg"], econ["holdup_max_kg"] = ch.holdup_at_filling(a), ch.holdup_at_filling(b)
    if "holdup_band_kg" in econ:
        econ["holdup_min_kg"], econ["holdup_max_kg"] = econ.pop("holdup_band_kg")
    return float(M0), ore, econ, ch


def pinned_at_bounds(setpoint_fraction, lo, hi, tol=1e-6) -> dict:
    """Share of the samples whose speed setpoint sits on the lower / upper end of the speed band."""
    x = np.asarray(setpoint_fraction, float)
    n = max(1, x.size)
    return {"lower": float(np.sum(np.abs(x - lo) <= tol) / n), "upper": float(np.sum(np.abs(x - hi) <= tol) / n)}


def _steps(points, default):
    """Piecewise-constant function of time [s] from [(t_s, value), ...]."""
    if not points:
        return lambda t: float(default)
    ts = np.array([p[0] for p in points])
    vs = np.array([p[1] for p in points])
    first = float(default) if ts[0] > 0 else float(vs[0])

    def f(t):
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return first if i < 0 else float(vs[i])

    return f


def wear_scaled_table(t, k: float):
    """The table with every wear-rate output (:data:`millbase.table_schema.WEAR_OUTPUTS`) and its error times the scenario's wear
    scale factor k (real wear / table wear), so the controller's liner cost and the simulated liner state
    use the calibrated rate, as the liner-life model does."""
    if k == 1.0:
        return t
    from milltwin.dem.surrogate import SurrogateTable

    names = [n for n in t.outputs if n in schema.WEAR_OUTPUTS]
    values = {n: (v * k if n in names else v) for n, v in t.values.items()}
    errors = {n: (e * k if n in names else e) for n, e in t.errors.items()}
    prov = dict(t.provenance, wear_scale_factor=k)
    return SurrogateTable(t.axes, values, errors, t.units, t.meta, prov, t.method)


def build(sc, case, t, out):
    """Plant, controller, estimator, simulator and disturbances of a closed-loop scenario."""
    from milltwin import mpc

    from .tables import check_speed_band, mill_facts

    facts = mill_facts(t)
    wc = facts.critical_speed_rad_s
    lo, hi = check_speed_band(t, sc.operation.speed_band_fraction_critical)
    w0 = sc.liner.state
    M0, ore_kw, econ_kw, ch0 = charge_inputs(sc, t)
    J0 = sc.operation.filling_fraction          # the table's filling coordinate at the start (drive efficiency)
    H0 = sc.ore.hardness_factor
    s0 = sc.operation.speed_fraction_critical
    Ts = sc.horizon.sample_time_s
    d = sc.drive
    # numeric load for the limits and the drive's efficiency: the table's net power at the liner state and the
    # holdup now, through the charge model (the efficiency the controller uses is the motor's at this load)
    k0 = float(ch0.power_factor(M0))
    table_power = lambda speed, J: k0 * float(t.evaluate(schema.NET_POWER, speed / wc, J, w0, extrapolation="clamp"))
    if d.model == "fmu":
        from milltwin.drive_models.drive import seed003_vf_drive, vf_drive
        from milltwin.drive_models.drivetrain import SEED003_MILL, MillLoad

        D_fmu = SEED003_MILL.inside_diameter_m(0.0)
        if abs(facts.inside_diameter_m - D_fmu) > 0.02 * D_fmu:
            raise InputError("drive.model", "fmu", f"the drive FMU is the seed-003 drive (D = {D_fmu:g} m); "
                                                   f"this mill has D = {facts.inside_diameter_m:g} m: use model = \"python\"")
        P3 = seed003_vf_drive("reduced").params
        system = vf_drive(P3.motor, P3.drivetrain, MillLoad(table_power), control=P3.control, converter=P3.converter,
                          fidelity="reduced")
    else:
        from .drive_transient import build_drive

        system, _ = build_drive(sc, case, "reduced", power=table_power)
    lim_kw = {"speed_min_fraction_critical": lo, "speed_max_fraction_critical": hi,
              "drive_time_constant_s": d.drive_time_constant_s}
    if d.process_ramp_rad_s2 is not None:
        lim_kw["ramp_rate_rad_s2"] = d.process_ramp_rad_s2
    # the motor's efficiency at this mill's operating point (mill power / electrical power / gear)
    limits = mpc.DriveLimits.from_drive(system, operating_point=(s0 * wc, J0), **lim_kw)
    ore = mpc.OreSettings(specific_energy_kWh_t=sc.ore.specific_energy_kWh_t, **ore_kw)
    econ = mpc.EconomicSettings(energy_price_per_MWh=1000.0 * sc.economics.energy_price_per_kWh,
                                relining_cost=sc.economics.reline_cost, **econ_kw)
    plant = mpc.MillPlant(t, limits, ore, econ, grinding_power=sc.ore.grinding_power)
    c = sc.controller
    if c.type == "nmpc":
        ctrl = mpc.NMPC(plant, mpc.NMPCSettings(horizon=c.prediction_horizon_steps, sample_time_s=Ts, solver=c.solver,
                                                max_time_s=c.max_time_s, real_time_iteration=c.real_time_iteration))
    elif c.type == "fixed_speed":
        ctrl = mpc.FixedSpeed(plant, speed_rad_s=s0 * wc, sample_time_s=Ts)
    else:
        pis = {"power_setpoint_W": c.power_setpoint_W}
        if c.pi_gain_rad_s_per_W is not None:
            pis["gain_rad_s_per_W"] = c.pi_gain_rad_s_per_W
        if c.pi_integral_time_s is not None:
            pis["integral_time_s"] = c.pi_integral_time_s
        ctrl = mpc.PowerPI(plant, mpc.PISettings(**pis), Ts, initial_speed_rad_s=s0 * wc)
    dist_kw = {k: v for k, v in sc.disturbances.items()
               if k in ("power_noise_std_W", "weight_noise_std_kg", "speed_noise_std_rad_s", "feed_noise_std_t_h")}
    est = None
    if c.estimator == "ekf":
        ekw = {}
        if "power_noise_std_W" in dist_kw and dist_kw["power_noise_std_W"] > 0:
            ekw["power_std_W"] = dist_kw["power_noise_std_W"]
        if "weight_noise_std_kg" in dist_kw:
            ekw["weight_std_kg"] = dist_kw["weight_noise_std_kg"] if dist_kw["weight_noise_std_kg"] > 0 else None
        if c.power_bias_rate_std_W > 0:
            ekw["power_bias_rate_std_W"] = c.power_bias_rate_std_W
        est = mpc.EKF(plant, mpc.EKFSettings(**ekw), holdup0_kg=M0, hardness0=H0)
    if d.model == "fmu":
        path = d.fmu_path
        if path is None:
            from milltwin.drive_models.fmu import export_fmu

            try:   # the native FMU (compiled C) at the run's liner state
                path = export_fmu(out / "drive.fmu", liner_wear_state=w0)
            except InputError as exc:
                if exc.field != "C compiler":
                    raise
                print(f"the native drive FMU could not be built ({exc.allowed}): the drive FMU is the pythonfmu one "
                      f"(Python slave)")
                path = export_fmu(out / "drive.fmu", native=False)
        # the FMU is loaded with this mill's table (its load_torque_N_m input), not its built-in Morrell load
        fP = plant.through_charge(lambda s, J, w: float(t.evaluate(schema.NET_POWER, s, J, w, extrapolation="clamp")))
        drive = mpc.FmuDrive(path, fidelity=0, substep_s=d.fmu_substep_s, liner_state=w0,
                             power=lambda speed, M, w: fP(speed / wc, M, w), filling=plant.charge.charge_filling)
    else:
        drive = scenario_reduced_drive(sc, case, plant, w0)
    sub = sc.horizon.drive_time_step_s or min(10.0, Ts)
    sim = mpc.MillSimulator(plant, drive, speed_rad_s=s0 * wc, ore_holdup_kg=M0, hardness=H0, liner_state=w0,
                            substep_s=sub)
    dist = mpc.Disturbances(hardness=_steps(sc.disturbances.get("hardness_steps", []), H0),
                            feed_t_h=_steps(sc.disturbances.get("feed_steps", []), ore.nominal_feed_t_h), **dist_kw)
    return plant, ctrl, est, sim, dist, drive, sub


def run_closed_loop_scenario(sc, case, out, store, progress=False):
    import time as _time

    from milltwin import mpc

    from .tables import load_table, mill_facts

    t = load_table(sc.mill.table_path, case)
    facts = mill_facts(t)
    t = wear_scaled_table(t, sc.liner.wear_scale_factor)
    t0 = _time.perf_counter()
    plant, ctrl, est, sim, dist, drive, sub = build(sc, case, t, out)
    t_build = _time.perf_counter() - t0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=int(round(sc.horizon.duration_s / sc.horizon.sample_time_s)), unit="sample",
                   desc="closed loop", mininterval=1.0)
    try:
        res = mpc.run_closed_loop(ctrl, sim, est, dist, sc.horizon.duration_s, sc.horizon.sample_time_s,
                                  seed=sc.disturbances.get("seed", 0), progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if hasattr(drive, "close"):
        drive.close()
    fr = res.frame.copy()
    fr.insert(1, "time_h", fr["time_s"] / 3600.0)
    wc = facts.critical_speed_rad_s
    fr["speed_fraction_critical"] = fr["speed_rad_s"] / wc
    fr["speed_setpoint_fraction_critical"] = fr["speed_setpoint_rad_s"] / wc
    k = dict(res.kpis)
    k["build_wall_s"] = t_build
    k["loop_wall_s"] = _time.perf_counter() - t0 - t_build
    # plots
    fig, ax = rp.figure(4, 1, size=(8, 10), sharex=True)
    h = fr["time_h"]
    ax[0, 0].plot(h, 100 * fr["speed_fraction_critical"], label="speed")
    ax[0, 0].step(h, 100 * fr["speed_setpoint_fraction_critical"], where="pre", ls="--", label="setpoint")
    ax[0, 0].set_ylabel("speed [% critical]")
    lo_b, hi_b = sc.operation.speed_band_fraction_critical
    ax[0, 0].axhline(100 * lo_b, color="0.6", lw=0.7, ls=":")
    ax[0, 0].axhline(100 * hi_b, color="0.6", lw=0.7, ls=":")
    y0, y1 = ax[0, 0].get_ylim()                      # at least 2 % of critical: a flat line stays flat
    if y1 - y0 < 2.0:
        mid = 0.5 * (y0 + y1)
        ax[0, 0].set_ylim(mid - 1.0, mid + 1.0)
    ax[0, 0].legend(fontsize=8)
    _, fp, up = rp.display_unit("power_W", float(fr["power_W"].abs().max()))
    ax[1, 0].plot(h, fr["power_W"] * fp, label="electrical power")
    ax[1, 0].set_ylabel(f"power [{up}]")
    _, fm, um = rp.display_unit("ore_holdup_kg", float(fr["ore_holdup_kg"].abs().max()))
    ax[2, 0].plot(h, fr["ore_holdup_kg"] * fm, label="ore holdup (true)")
    ax[2, 0].plot(h, fr["ore_holdup_estimate_kg"] * fm, ls="--", label="ore holdup (estimate)")
    ax[2, 0].set_ylabel(f"ore holdup [{um}]")
    ch = plant.charge
    ax[2, 0].set_title(f"ball loading {ch.ball_loading:.2f} (ball bed / mill volume); charge filling "
                       f"{fr['charge_filling'].min():.3f}-{fr['charge_filling'].max():.3f} (balls + ore, bulk) with "
                       + ("the ore in the bed's voids" if ch.reading == "voids" else "the ore above the ball bed"),
                       fontsize=8)
    ax[2, 0].legend(fontsize=8)
    ax[3, 0].plot(h, fr["hardness"], label="hardness (true)")
    ax[3, 0].plot(h, fr["hardness_estimate"], ls="--", label="hardness (estimate)")
    ax2 = ax[3, 0].twinx()
    ax2.plot(h, fr["throughput_t_h"], color="C2", lw=0.8)
    ax2.set_ylabel("throughput [t/h]", color="C2")
    ax[3, 0].set_ylabel("hardness [-]")
    ax[3, 0].set_xlabel("time [h]")
    ax[3, 0].legend(fontsize=8)
    img = rp.save(fig, out / "closed_loop.png")
    results = {"kpis": k, "controller": sc.controller.type, "estimator": sc.controller.estimator,
               "drive": (f"drive FMU (fmpy, {'native' if drive.native else 'Python slave'})"
                         if sc.drive.model == "fmu" else "Python reduced drive"),
               "liner_state_start": sc.liner.state, "liner_state_end": float(fr["liner_state"].iloc[-1]),
               "charge": {"ball_loading": plant.charge.ball_loading,
                          "ball_loading_meaning": "bulk volume of the ball bed / mill volume",
                          "charge_filling_start": float(fr["charge_filling"].iloc[0]),
                          "charge_filling_end": float(fr["charge_filling"].iloc[-1]),
                          "charge_filling_meaning": "bulk volume of balls and ore / mill volume",
                          "ore_reading": ("in the ball bed's voids" if plant.charge.reading == "voids"
                                          else "above the ball bed"),
                          "ore_holdup_start_kg": float(fr["ore_holdup_kg"].iloc[0]),
                          "ore_holdup_end_kg": float(fr["ore_holdup_kg"].iloc[-1])},
               "limits": {"speed_band_fraction_critical": list(sc.operation.speed_band_fraction_critical),
                          "max_stator_current_A": plant.limits.max_stator_current_A,
                          "max_electrical_power_W": plant.limits.max_electrical_power_W,
                          "ramp_rate_rad_s2": plant.limits.ramp_rate_rad_s2}}
    binding = pinned_at_bounds(fr["speed_setpoint_fraction_critical"].to_numpy(), lo_b, hi_b)
    results["speed_at_band_bounds_fraction"] = binding
    pinned = [f"The controller held the speed at its {side} bound ({100 * b:.4g} % of critical) for "
              f"{100 * f:.0f} % of the samples: the speed band binds there." for side, b, f in
              (("lower", lo_b, binding["lower"]), ("upper", hi_b, binding["upper"])) if f >= 0.05]
    sec = rp.Section("Closed loop", [f"{sc.controller.type} with {results['drive']}, estimator {sc.controller.estimator}, "
                                     f"{sc.horizon.duration_s / 3600:.3g} h at {sc.horizon.sample_time_s:g} s samples."]
                     + pinned,
                     [(img, "Speed, power, ore holdup and hardness (true and estimated), throughput")],
                     [("KPIs", [(a, b) for a, b in k.items()])])
    rates = {"controller_sample_s": sc.horizon.sample_time_s, "drive_and_charge_substep_s": sub,
             "liner_state": "integrated at the drive substep (slow parameter of the controller)"}
    return rp.KindOutput(results, [sec], {"timeseries": fr}, [img], rates)
