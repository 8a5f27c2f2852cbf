"""``milltwin drive`` commands (registered by :func:`add_cli` into the ``milltwin`` parser).

    milltwin drive export-fmu --out drive.fmu [--scenario S | --motor NAME | --nameplate TOML] [--source-only]
                              [--fmi-version 2|3] [--python]
    milltwin drive simulate [--fidelity dq|reduced] [--from-rpm R0] [--to-rpm R1] [--duration S] [--out CSV]

Bad input raises :class:`millbase.errors.InputError`; the ``milltwin`` main turns it into one line, status 2.
"""
from __future__ import annotations

import argparse

import math


def _export(args) -> int:
    from milltwin.millbase.errors import InputError

    from .fmu import export_fmu

    system, what = None, "seed-003 mill drive"
    given = [n for n in ("scenario", "motor", "nameplate") if getattr(args, n)]
    if len(given) > 1:
        raise InputError(f"--{given[1]}", getattr(args, given[1]), f"give one of --scenario, --motor, --nameplate "
                                                                   f"(--{given[0]} is given too)")
    if args.liner_wear_state != 0.0 and given:
        raise InputError("--liner-wear-state", args.liner_wear_state, "applies to the seed-003 drive only (a "
                                                                      "scenario's drive has its own liner state)")
    if args.python and args.source_only:
        raise InputError("--source-only", True, "applies to the native FMU, not with --python")
    if args.scenario:
        if _SCENARIO_DRIVE is None:
            raise InputError("--scenario", args.scenario, "needs the twin (run it as `milltwin drive export-fmu`)")
        system, name = _SCENARIO_DRIVE(args.scenario)
        what = f"the drive of {name}"
    elif args.motor or args.nameplate:
        from .drive import vf_drive
        from .drivetrain import seed003_drivetrain, seed003_load
        from .motor import fit_nameplate, motor
        from .vfd import converter_for, vf_control_for

        if args.motor:
            m = motor(args.motor)
            what = f"motor {args.motor} on the seed-003 mill"
        else:
            m = fit_nameplate(_read_nameplate(args.nameplate))
            what = f"the motor of nameplate {args.nameplate} on the seed-003 mill"
        system = vf_drive(m, seed003_drivetrain(), seed003_load(), control=vf_control_for(m),
                          converter=converter_for(m), fidelity="dq")
    path = export_fmu(args.out, system=system, native=not args.python, liner_wear_state=args.liner_wear_state,
                      source_only=args.source_only, fmi_version=args.fmi_version)
    kind = ("Python slave (pythonfmu)" if args.python else
            "native C, sources only" if args.source_only else "native C, sources included")
    print(f"wrote {path} (FMI {args.fmi_version}.0 co-simulation, {kind}; {what})")
    return 0


def _read_nameplate(path):
    """A motor nameplate from a TOML file: the fields of :class:`drive_models.motor.Nameplate`, at the top
    level or under ``[nameplate]`` or ``[drive.nameplate]`` as in a scenario."""
    import tomllib

    from milltwin.millbase.errors import InputError
    from milltwin.millbase.toml_reader import TomlTable
    from .motor import Nameplate, read_nameplate

    try:
        with open(path, "rb") as fh:
            d = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("--nameplate", path, "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("--nameplate", path, f"is not valid TOML ({exc})") from None
    where = "nameplate"
    if isinstance(d.get("drive"), dict):
        d, where = d["drive"], "drive.nameplate"
    if isinstance(d.get("nameplate"), dict):
        d = d["nameplate"]
    return Nameplate(**read_nameplate(TomlTable(d, where)))


def _simulate(args) -> int:
    import numpy as np

    from milltwin.millbase.errors import InputError
    from .drive import equilibrium, seed003_vf_drive
    from .system import simulate

    if not 0 < args.duration <= 3600:
        raise InputError("--duration", args.duration, "must be in (0, 3600] s")
    for name, v in (("--from-rpm", args.from_rpm), ("--to-rpm", args.to_rpm)):
        if not 0 < v < 25:
            raise InputError(name, v, "mill speed must be in (0, 25) rpm")
    if not 0 < args.filling < 1:
        raise InputError("--filling", args.filling, "charge filling fraction must be in (0, 1)")
    rpm = 2 * math.pi / 60
    sys_ = seed003_vf_drive(args.fidelity)
    x0 = equilibrium(sys_, [args.from_rpm * rpm, args.filling])
    u = lambda t: np.array([(args.from_rpm if t < 0.5 else args.to_rpm) * rpm, args.filling])
    res = simulate(sys_, (0.0, args.duration), x0, u, t_eval=np.linspace(0, args.duration, 201))
    print(f"{sys_.name}: {args.duration:g} s simulated in {res.wall_s:.3f} s wall (real-time factor "
          f"{res.real_time_factor:.3g}); mill speed {res['mill_speed_rad_s'][0] / rpm:.3f} -> "
          f"{res['mill_speed_rad_s'][-1] / rpm:.3f} rpm, peak current {res['stator_current_A'].max():.1f} A")
    if args.out:
        import pandas as pd

        df = pd.DataFrame({"time_s": res.t, **{n: res[n] for n in sys_.outputs}})
        df.to_csv(args.out, index=False)
        print(f"wrote {args.out}")
    return 0


_SCENARIO_DRIVE = None
"""``f(scenario_path) -> (IOSystem, name)``: the drive a scenario describes, given by the layer that reads
scenarios (:mod:`twin.cli` registers it; this package does not import the twin)."""


def add_cli(subparsers, scenario_drive=None) -> None:
    """Register ``drive export-fmu`` and ``drive simulate`` on an argparse subparsers object;
    ``scenario_drive`` builds the drive of ``export-fmu --scenario`` (see :data:`_SCENARIO_DRIVE`)."""
    global _SCENARIO_DRIVE
    if scenario_drive is not None:
        _SCENARIO_DRIVE = scenario_drive
    parser_class = getattr(subparsers, "_parser_class", None)
    kw = {"parser_class": parser_class} if parser_class is not None else {}
    drive = subparsers.add_parser("drive", help="VFD, induction motor and drive train")
    dsub = drive.add_subparsers(dest="drive_command", required=True, **kw)
    ex = dsub.add_parser("export-fmu", help="build the drive as an FMI 2.0 (or 3.0) co-simulation FMU",
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         epilog="examples:\n  milltwin drive export-fmu --out drive.fmu\n"
                                "  milltwin drive export-fmu --scenario scenarios/sag_9480x4880_speed_ramp.toml --out sag.fmu\n"
                                "  milltwin drive export-fmu --nameplate motor.toml --source-only --out drive_src.fmu\n"
                                "  milltwin drive export-fmu --fmi-version 3 --out drive3.fmu")
    ex.add_argument("--out", default="drive.fmu", help="FMU file to write (default drive.fmu)")
    ex.add_argument("--scenario", default=None, help="export the drive a scenario describes ([drive]: motor or "
                                                      "nameplate, gear, mill inertia; the mill's Morrell load)")
    ex.add_argument("--motor", default=None, help="export a named motor (drive_models.motor) on the seed-003 mill")
    ex.add_argument("--nameplate", default=None, help="export the motor fitted to a nameplate (TOML with the fields "
                                                       "of drive_models.motor.Nameplate) on the seed-003 mill")
    ex.add_argument("--liner-wear-state", type=float, default=0.0,
                    help="the seed-003 mill's liner state w in [0, 1], fixed in the native FMU (default 0)")
    ex.add_argument("--source-only", action="store_true",
                    help="ship the C sources without a binary: the importer compiles them (FMPy can)")
    ex.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                    help="FMI 2.0 (default) or 3.0; the same drive and numbers")
    ex.add_argument("--python", action="store_true",
                    help="the pythonfmu FMU instead (needs Python with numpy and scipy where it runs)")
    ex.set_defaults(func=_export)
    sim = dsub.add_parser("simulate", help="a speed step of the seed-003 drive",
                          formatter_class=argparse.RawDescriptionHelpFormatter,
                          epilog="example:\n  milltwin drive simulate --from-rpm 12.74 --to-rpm 13.69 --duration 20")
    sim.add_argument("--fidelity", choices=("dq", "reduced"), default="dq", help="motor model (default dq)")
    sim.add_argument("--from-rpm", type=float, default=12.74, help="initial mill speed [rpm] (default 12.74)")
    sim.add_argument("--to-rpm", type=float, default=13.69, help="mill speed setpoint after 0.5 s [rpm] (default 13.69)")
    sim.add_argument("--filling", type=float, default=0.42, help="charge filling fraction (default 0.42)")
    sim.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5)")
    sim.add_argument("--out", default=None, help="CSV of the outputs (optional)")
    sim.set_defaults(func=_simulate)
