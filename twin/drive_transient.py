"""Drive transient: VFD + 5th-order dq induction motor + drive train + mill load over seconds (start-up,
speed ramps), from :mod:`drive_models`. The liner is not modelled (its state is held at new, w = 0, only
for the mill's inertia and inside diameter); no surrogate table is read.

Assembly for a scenario's mill:

* motor — a named parameter set (``drive.motor``) or a nameplate table (``drive.nameplate``, fitted by
  :func:`drive_models.motor.fit_nameplate`);
* drive train — gear ratio given, or the motor's rated speed over the case's mill speed (the mill runs
  at its case speed at rated motor speed); mill inertia by :func:`drive_models.drivetrain.mill_inertia`
  from the case geometry and ``drive.mill_inertia`` (shell and liner thickness, ends);
* load — Morrell's (1996) net power of the case's mill (:class:`drive_models.drivetrain.MorrellPower`),
  charge bulk density from the case's charge (:meth:`dem.case.MillCase.charge_bulk_density_kg_m3`);
* control — V/f (:func:`drive_models.vfd.vf_control_for`) or rotor-flux-oriented vector control.

Multi-rate: the setpoint schedule changes at its own instants; between two changes the drive is
integrated with the input held (scipy LSODA with ``max_step = drive_time_step_s``), recorded every
``record_every_s``.
"""
from __future__ import annotations

import math
import time as _time

import numpy as np

from milltwin.millbase.errors import InputError


def charge_bulk_density_kg_m3(case) -> tuple[float, float]:
    """(bulk density of the case's charge [kg/m^3], its filling fraction [-]) from
    :meth:`dem.case.MillCase.charge_bulk_density_kg_m3` and :meth:`~dem.case.MillCase.charge_fillings`."""
    return case.charge_bulk_density_kg_m3(), sum(case.charge_fillings())


def build_drive(scenario, case, fidelity: str = "dq", power=None):
    """The scenario's drive as a drive_models IOSystem, with its parts (dict) for the summary.

    ``power(speed_rad_s, filling_fraction) -> W``: the load; default Morrell's net power of the case.
    """
    from milltwin.drive_models.drive import foc_drive, vf_drive
    from milltwin.drive_models.drivetrain import DriveTrain, MillGeometry, MillLoad, MorrellPower, mill_inertia
    from milltwin.drive_models.motor import Nameplate, fit_nameplate, motor
    from milltwin.drive_models.vfd import converter_for, vf_control_for

    d = scenario.drive
    if d.motor is not None:
        m = motor(d.motor)
    else:
        try:
            np_ = Nameplate(**d.nameplate)
        except TypeError as exc:
            raise InputError("drive.nameplate", sorted(d.nameplate), f"has unknown or missing fields ({exc})") from None
        m = fit_nameplate(np_)
    rho, J_case = charge_bulk_density_kg_m3(case)
    if scenario.transient is not None and scenario.transient.filling_fraction is not None:
        J = scenario.transient.filling_fraction
    elif scenario.operation is not None:
        J = scenario.operation.filling_fraction
    else:
        J = J_case
    mi = dict(d.mill_inertia)
    liner_t = mi.pop("liner_thickness_m", 0.1 * case.radius_m)
    allowed = {"shell_thickness_m", "ends_mass_kg", "ends_radius_of_gyration_m", "liner_wearable_fraction",
               "shell_density_kg_m3", "liner_density_kg_m3", "length_m"}
    extra = sorted(set(mi) - allowed)
    if extra:
        raise InputError(f"drive.mill_inertia.{extra[0]}", mi[extra[0]], f"unknown key; allowed: {sorted(allowed | {'liner_thickness_m'})}")
    for key in ("shell_thickness_m", "ends_mass_kg", "ends_radius_of_gyration_m"):
        if key not in mi:
            raise InputError(f"drive.mill_inertia.{key}", None, "is required (mill inertia from its geometry)")
    g = MillGeometry(shell_inside_diameter_m=case.inside_diameter_m + 2.0 * liner_t,
                     length_m=mi.pop("length_m", case.full_length_m), liner_thickness_m=liner_t,
                     charge_filling_fraction=J, charge_bulk_density_kg_m3=rho,
                     effective_length_m=case.full_length_m, name=case.name, **mi)
    inertia = mill_inertia(g, 0.0, J)
    ratio = d.gear_ratio if d.gear_ratio is not None else m.rated_speed_rad_s / case.speed_rad_s
    train = DriveTrain(gear_ratio=ratio, gear_efficiency=d.gear_efficiency, gear_inertia_kg_m2=d.gear_inertia_kg_m2,
                       mill_inertia_kg_m2=inertia.total_kg_m2, name=f"{case.name}_drivetrain")
    load = MillLoad(MorrellPower(case.inside_diameter_m, case.full_length_m, rho) if power is None else power)
    conv = converter_for(m, kind=scenario.transient.converter if scenario.transient else "averaged")
    if d.control == "vf":
        sys_ = vf_drive(m, train, load, control=vf_control_for(m, ramp_rate_Hz_s=d.ramp_rate_Hz_s), converter=conv,
                        fidelity=fidelity)
    else:
        if fidelity != "dq":
            raise InputError("drive.control", "foc", "vector control runs with the dq motor only")
        sys_ = foc_drive(m, train, load, converter=conv)
    parts = {"motor": m.name, "motor_rated_power_W": m.rated_power_W, "gear_ratio": ratio,
             "mill_inertia_kg_m2": inertia.total_kg_m2, "charge_mass_kg": inertia.charge_mass_kg,
             "charge_bulk_density_kg_m3": rho, "filling_fraction": J,
             "load": "Morrell (1996) net power" if power is None else "surrogate table net power",
             "system": sys_.name, "states": list(sys_.states)}
    return sys_, parts


def run_drive_transient(scenario, case):
    """Integrate the drive over the scenario's setpoint schedule; returns (DataFrame, summary dict)."""
    import pandas as pd

    from milltwin.drive_models.drive import equilibrium
    from milltwin.drive_models.system import simulate

    sys_, parts = build_drive(scenario, case, "dq")
    wc = case.critical_speed_rad_s
    T = scenario.horizon.duration_s
    sp = scenario.transient.setpoints
    J = parts["filling_fraction"]
    w_sets = [p.rad_s(wc) for p in sp]
    for i, w in enumerate(w_sets):
        if w > 1.2 * wc:
            raise InputError(f"transient.setpoints[{i}]", w, f"mill speed above 1.2 x critical ({1.2 * wc:.4g} rad/s)")
    if scenario.transient.start == "equilibrium":
        if w_sets[0] <= 0:
            raise InputError("transient.start", "equilibrium", "needs a first setpoint > 0 (or start = \"standstill\")")
        x = equilibrium(sys_, [w_sets[0], J])
    else:
        x = np.zeros(sys_.nstates)
    edges = [p.time_s for p in sp[1:]] + [T]
    starts = [0.0] + [p.time_s for p in sp[1:]]
    rec = scenario.horizon.record_every_s
    dt = scenario.horizon.drive_time_step_s
    frames = []
    wall = 0.0
    t0 = _time.perf_counter()
    for (a, b), w in zip(zip(starts, edges), w_sets):
        if b <= a:
            continue
        n = max(2, int(round((b - a) / rec)) + 1)
        res = simulate(sys_, (a, b), x, np.array([w, J]), t_eval=np.linspace(a, b, n), max_step=dt)
        x = res.final_state()
        df = pd.DataFrame({"time_s": res.t, "mill_speed_setpoint_rad_s": w,
                           **{name: res[name] for name in sys_.outputs}})
        frames.append(df if not frames else df.iloc[1:])
        wall += res.wall_s
    frame = pd.concat(frames, ignore_index=True)
    frame["mill_speed_rpm"] = frame["mill_speed_rad_s"] * 60 / (2 * math.pi)
    frame["speed_fraction_critical"] = frame["mill_speed_rad_s"] / wc
    i_rated = sys_.params.motor.rated_current_A
    final = frame.iloc[-1]
    kpis = {"final_mill_speed_rad_s": float(final["mill_speed_rad_s"]),
            "final_speed_error_rad_s": float(final["mill_speed_rad_s"] - w_sets[-1]),
            "peak_stator_current_A": float(frame["stator_current_A"].max()),
            "peak_current_per_rated": float(frame["stator_current_A"].max() / i_rated),
            "peak_electromagnetic_torque_N_m": float(frame["electromagnetic_torque_N_m"].max()),
            "peak_electrical_power_W": float(frame["electrical_power_W"].max()),
            "final_mill_power_W": float(final["mill_power_W"]),
            "energy_kWh": float(np.trapezoid(frame["electrical_power_W"], frame["time_s"]) / 3.6e6),
            "integration_wall_s": wall, "total_wall_s": _time.perf_counter() - t0,
            "real_time_factor": T / wall if wall > 0 else float("inf")}
    # settling: last time the speed was outside 2 % of the final setpoint
    tol = 0.02 * max(abs(w_sets[-1]), 1e-9)
    after = frame[frame["time_s"] >= starts[-1]]
    outside = after[np.abs(after["mill_speed_rad_s"] - w_sets[-1]) > tol]
    kpis["settling_time_s"] = float(outside["time_s"].iloc[-1] - starts[-1]) if len(outside) else 0.0
    return frame, kpis, parts
