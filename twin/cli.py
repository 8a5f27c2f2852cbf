"""``milltwin`` command line.

    milltwin run SCENARIO.toml --out DIR [--set KEY=VALUE ...] [--overwrite]
    milltwin dem run CASE.toml --out DIR [--vtk] [--snapshots N] [--quiet] [--tolerance T] [--overwrite]
    milltwin dem wear-campaign CASE.toml --to-fraction F --snapshots N --out DIR [--resume] [--overwrite]
    milltwin surrogate build SWEEP.toml --out TABLE.npz [--workers N | --scheduler ADDRESS] [--overwrite]
    milltwin surrogate show|eval TABLE.npz
    milltwin store show|correct|withdraw|set-state DB ...
    milltwin drive export-fmu --out drive.fmu
    milltwin drive simulate [--fidelity dq|reduced] [--from-rpm R0] [--to-rpm R1] [--duration S]

Bad input exits with status 2 and one line naming the field, the value and what is allowed; a run that
had to stop early (unstable numerics) exits with status 3 and its cause; Ctrl-C exits with 130.

Results appear whole or not at all (``dem.outdir``): ``--out`` is checked before the run, the result is
written beside it and renamed into place when complete, and an existing result is refused unless
``--overwrite`` is given, which replaces it whole.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


LONG_RUN_STEPS = 2_000_000          # `dem run` states the step count of a run longer than this (about 10x the lab mill's)


class _Parser(argparse.ArgumentParser):
    def error(self, message):          # one line, status 2
        sys.stderr.write(f"milltwin: error: {message}\n")
        raise SystemExit(2)


def _dem_run(args) -> int:
    from milltwin.dem import MillCase, simulate
    from milltwin.millbase.errors import InputError

    from milltwin.dem.outdir import check_out, staged_dir

    from milltwin.dem.simulation import plan_run

    if not 1 <= args.snapshots <= 1000:
        raise InputError("--snapshots", args.snapshots, "must be an integer in [1, 1000]")
    import numba

    if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
        raise InputError("--threads", args.threads, f"must be in [1, {numba.config.NUMBA_NUM_THREADS}]")
    case = MillCase.from_toml(args.case)
    out = check_out(args.out, overwrite=args.overwrite)
    if args.tolerance is not None:
        from milltwin.dem.tolerance import for_tolerance

        case, choice = for_tolerance(case, args.tolerance)
        case.check()
        print(f"settings for {choice.describe()}")
    plan = plan_run(case)               # step budget and samples, before anything is allocated
    if plan.total_steps > LONG_RUN_STEPS:
        print(f"note: this run takes {plan.total_steps} time steps of {plan.dt_s:.3g} s (settle {plan.settle_steps}, "
              f"spin-up {plan.spin_up_steps}, measure {plan.measure_steps}); numerics.max_steps = "
              f"{case.numerics.max_steps}", flush=True)
    with staged_dir(out, overwrite=args.overwrite) as work:
        res = simulate(case, progress=not args.quiet, snapshots=args.snapshots if args.vtk else 0,
                       snapshot_dir=work / "vtk" if args.vtk else None, threads=args.threads)
        res.save(work)
    path = out / "result.json"
    ref = res.reference_power_W
    lines = [
        f"case {res.case_name}: {res.n_particles} particles, dt {res.dt_s:.3e} s, {res.steps} steps, "
        f"{res.wall_s:.1f} s wall, {res.particle_steps_per_s:.3g} particle-steps/s",
        f"net power (slice)        {res.net_power_W:10.4g} W +- {res.net_power_se_W:.2g} W"
        f"   (gravity-torque check {res.gravity_torque_power_W:.4g} W)",
        f"net power (full length)  {res.net_power_full_length_W:10.4g} W",
        f"  Morrell (1996)         {ref.get('morrell_full_length_W', float('nan')):10.4g} W",
        f"  Hogg-Fuerstenau (1972) {ref.get('hogg_fuerstenau_full_length_W', float('nan')):10.4g} W",
        f"toe {res.toe_angle_deg:.1f} deg, shoulder {res.shoulder_angle_deg:.1f} deg (from the downward vertical, rising side +)",
    ]
    if res.wear_volume_rate_m3_s is not None:
        lines.append(f"liner wear rate (Archard) {res.wear_volume_rate_m3_s:.4g} m^3/s")
    lines.append(f"wrote {path}")
    print("\n".join(lines))
    return 0


def _dem_stress(args) -> int:
    from milltwin.dem import MillCase
    from milltwin.dem.outdir import check_out, staged_dir
    from milltwin.dem.stress import run_stress
    from milltwin.millbase.errors import InputError

    if not 0 < args.revolutions <= 100:
        raise InputError("--revolutions", args.revolutions, "must be in (0, 100]")
    if not 0.1 <= args.every_deg <= 90:
        raise InputError("--every-deg", args.every_deg, "must be in [0.1, 90] degrees")
    case = MillCase.from_toml(args.case)
    n = case.lifters.count if case.lifters is not None else 0
    if not 0 <= args.lifter < max(n, 1):
        raise InputError("--lifter", args.lifter, f"must be in [0, {n - 1}] (the case's lifters)")
    out = check_out(args.out, overwrite=args.overwrite)
    with staged_dir(out, overwrite=args.overwrite) as work:
        s = run_stress(case, work, args.revolutions, args.every_deg, args.lifter, progress=not args.quiet)
    for k, p in enumerate(s["peaks"]):
        print(f"peak {k + 1}: {p['von_mises_Pa'] / 1e6:.1f} MPa von Mises at {p['position_deg']:.0f} deg")
    if s["damage_per_revolution"] is not None:
        print(f"fatigue damage per revolution {s['damage_per_revolution']:.3g}")
    print(f"FEM {s['fem_s']:.1f} s against the DEM's {s['dem_s']:.1f} s; wrote {out}/stress.json")
    return 0


def _dem_export(args) -> int:
    from milltwin.dem import MillCase
    from milltwin.dem.liggghts import export_case
    from milltwin.dem.outdir import check_out, staged_dir

    case = MillCase.from_toml(args.case)
    out = check_out(args.out, overwrite=args.overwrite)
    with staged_dir(out, overwrite=args.overwrite) as work:
        export_case(case, work)
    print(f"wrote the LIGGGHTS deck of {case.name} to {out} (run: cd {out} && liggghts -in in.milltwin; "
          f"then milltwin dem import liggghts {out})")
    return 0


def _dem_import(args) -> int:
    import json
    from pathlib import Path

    from milltwin.dem.liggghts import import_results

    res = import_results(args.run_dir)
    path = Path(args.run_dir) / "result.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(res, indent=1))
    tmp.replace(path)
    print(f"case {res['case_name']} (LIGGGHTS): net power {res['net_power_W']:.4g} W +- {res['net_power_se_W']:.2g} W")
    print(f"wrote {path}")
    return 0


def _dem_mesh_campaign(args) -> int:
    from milltwin.dem import MillCase
    from milltwin.dem.mesh_campaign import mesh_wear_campaign

    case = MillCase.from_toml(args.case)
    table = mesh_wear_campaign(case, args.mesh, args.to_fraction, args.snapshots, args.out,
                               progress=not args.quiet, resume=args.resume, overwrite=args.overwrite)
    last = table.iloc[-1]
    print(f"worn {100 * last['worn_fraction']:.1f} % of {', '.join(args.mesh)} after {last['operating_h']:.4g} h "
          f"({len(table) - 1} steps); wrote {args.out}/campaign.csv and {args.out}/meshes")
    return 0


def _dem_wear_campaign(args) -> int:
    import math

    from milltwin.dem import MillCase
    from milltwin.millbase.errors import InputError
    from milltwin.dem.campaign import wear_campaign
    from milltwin.dem.simulation import choose_time_step, plan_run

    if not 0.0 < args.to_fraction < 1.0:
        raise InputError("--to-fraction", args.to_fraction, "must be in (0, 1)")
    if not 1 <= args.snapshots <= 100:
        raise InputError("--snapshots", args.snapshots, "must be an integer in [1, 100]")
    if args.mesh:
        return _dem_mesh_campaign(args)
    case = MillCase.from_toml(args.case)
    if not case.wear.models:
        raise InputError("wear", None, "a wear campaign needs a [wear] table with at least one model")
    # the whole campaign: one run, then per step a half-revolution re-spin and a measured window
    step = choose_time_step(case)
    per_step = (0.5 + case.numerics.measure_revolutions) * 2 * math.pi / case.speed_rad_s / step.dt_s
    plan_run(case, extra_measure_steps=int(args.snapshots * per_step), time_step=step)
    table = wear_campaign(case, args.to_fraction, args.snapshots, args.out, progress=not args.quiet,
                          resume=args.resume, overwrite=args.overwrite)
    cols = ["worn_fraction", "operating_h", "lifter_height_m", "net_power_W", "wear_volume_rate_m3_s",
            "toe_angle_deg", "shoulder_angle_deg"]
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"wrote {Path(args.out) / 'campaign.csv'} and profiles/")
    return 0


def _parse_set(items):
    """--set KEY=VALUE pairs; VALUE is read as a TOML value (number, string in quotes, array, bool)."""
    import tomllib

    from milltwin.millbase.errors import InputError

    out = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise InputError("--set", item, "must be KEY=VALUE, e.g. horizon.duration_h=0.5")
        try:
            out[key.strip()] = tomllib.loads(f"v = {val}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = val          # a bare word: a string
    return out


def _run(args) -> int:
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    from milltwin.dem.outdir import check_out

    if not args.quiet:                       # stages on stdout: an input error stays one line on stderr
        print(f"reading {args.scenario} and checking its inputs", flush=True)
    sc = Scenario.from_toml(args.scenario, overrides=_parse_set(args.set))
    check_out(args.out, overwrite=args.overwrite)
    res = run(sc, args.out, overwrite=args.overwrite, progress=not args.quiet)
    s = res.summary
    print(f"{sc.kind} {sc.name}: {s['wall_s']:.2f} s; models built {', '.join(s['models']['built'])}; "
          f"skipped {', '.join(s['models']['skipped'])}")
    r = s["results"]
    if sc.kind == "operator_advisory":
        from milltwin.millbase.table_schema import SPEED_REFERENCE

        axis = sc.operation.speed_axis
        print(f"recommended speed {100 * r[f'recommended_{axis}']:.1f} % of {SPEED_REFERENCE[axis][1]} "
              f"({r['recommended_speed_rpm']:.3f} rpm): {r['reason']}")
    elif sc.kind == "maintenance_planning":
        f = r["first_relining_h"]
        print("relining: " + ("not within the horizon" if f is None else
                              f"after {f / 24:.0f} days (95 % band {r['first_relining_band_h'][0] / 24:.0f}-"
                              + ("beyond the horizon" if r['first_relining_band_h'][1] is None else
                                 f"{r['first_relining_band_h'][1] / 24:.0f}") + " days)")
              + f"; wear scale factor {r['wear_scale_factor']:.4g} (1-sigma {100 * r['wear_scale_factor_sigma_rel']:.2g} %)")
    elif "kpis" in r:
        print("kpis: " + ", ".join(f"{k} {v:.4g}" for k, v in r["kpis"].items() if isinstance(v, (int, float))))
    print(f"wrote {Path(args.out) / 'summary.json'}, {Path(args.out) / 'report.html'} and {len(s['files']) - 2} more files")
    return 0


def _opcua_play(args) -> int:
    import asyncio

    import pandas as pd

    from milltwin.millbase.errors import InputError
    from milltwin.twin.historian import parse_times, read_export
    from milltwin.twin.opcua_replay import play, plant_server
    from milltwin.twin.scenario import Scenario

    sc = Scenario.from_toml(args.scenario)
    if sc.kind != "plant_tracking" or sc.service is None:
        raise InputError("scenario", args.scenario, "needs a plant_tracking scenario with a [service] table")
    if not 0 <= args.pace <= 3600:
        raise InputError("--pace", args.pace, "must be in [0, 3600] s")
    df = read_export(sc.historian)
    t, _ = parse_times(df[sc.historian.time_column])
    ok = ~t.isna()
    df = df[ok].assign(_t=t[ok]).sort_values("_t", kind="stable").drop_duplicates("_t")
    sigs = list(sc.service.nodes)
    cols = {s: pd.to_numeric(df[sc.historian.tags[s].column], errors="coerce").to_numpy(float) for s in sigs}
    times = [x.to_pydatetime() for x in df["_t"]]

    async def main():
        server, nodes, ids = await plant_server(sc.service.endpoint, sigs, initial=(times[0], {s: c[0] for s, c in cols.items()}))
        print(f"plant server at {sc.service.endpoint}: {', '.join(f'{s} {i}' for s, i in ids.items())}; "
              f"{len(times)} rows, one every {args.pace:g} s", flush=True)
        try:
            await play(nodes, times[1:], {s: c[1:] for s, c in cols.items()}, pace_s=args.pace)
        finally:
            await server.stop()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    return 0


def _serve(args) -> int:
    from milltwin.twin.service import main as serve_main

    return serve_main(args.scenario, _parse_set(args.set))


_OVERWRITE_HELP = ("replace an existing result whole (default: refuse it); the new result is written beside it "
                   "and renamed into place only when complete, so a failed run leaves the old one intact")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="milltwin", description="Digital twin and control toolkit for tumbling grinding mills.",
                epilog="Results appear whole or not at all: --out is checked before the run, the result is "
                       "written beside it and renamed into place when complete; an existing result is "
                       "refused unless --overwrite is given, which replaces it whole.")
    p.add_argument("--version", action="version", version=f"milltwin {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    ex = argparse.RawDescriptionHelpFormatter
    rs = sub.add_parser("run", help="run a scenario (advisory, closed loop, drive transient, maintenance plan)",
                        formatter_class=ex, epilog="example:\n  milltwin run scenarios/mshts_5500x6500_advisory.toml "
                                                   "--out runs/advisory --set liner.state=0.2")
    rs.add_argument("scenario", help="scenario file (TOML), see docs/scenario_format.md")
    rs.add_argument("--out", required=True, help="output directory (summary.json, report.html, time series)")
    rs.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a scenario value, e.g. --set horizon.duration_h=0.5 (repeatable)")
    rs.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    rs.add_argument("--quiet", action="store_true", help="no progress (stages on stdout, the closed loop's bar on stderr)")
    rs.set_defaults(func=_run)
    sv = sub.add_parser("serve", help="the live advisory service over OPC UA (plant_tracking scenarios with [service])",
                        formatter_class=ex, epilog="example:\n  milltwin serve site/mill1_tracking.toml\n  (SIGTERM or Ctrl-C "
                                                   "stops it; its state is saved every interval and resumed on restart)")
    sv.add_argument("scenario", nargs="+", help="plant_tracking scenario file(s) with a [service] table; one process "
                                                "tracks them all")
    sv.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario value (repeatable)")
    sv.set_defaults(func=_serve)
    op = sub.add_parser("opcua-play", help="play a plant_tracking scenario's historian export through a local OPC UA "
                                           "server (the plant side, to try milltwin serve)", formatter_class=ex,
                        epilog="example:\n  milltwin opcua-play scenarios/mshts_5500x6500_plant_tracking.toml --pace 0.05")
    op.add_argument("scenario", help="plant_tracking scenario whose [historian] and [service] name the export and endpoint")
    op.add_argument("--pace", type=float, default=1.0, help="seconds of wall time between rows (default 1)")
    op.set_defaults(func=_opcua_play)
    dem = sub.add_parser("dem", help="the DEM wear engine")
    dsub = dem.add_subparsers(dest="dem_command", required=True, parser_class=_Parser)
    run = dsub.add_parser("run", help="run one DEM case and write DIR/result.json", formatter_class=ex,
                          epilog="example:\n  milltwin dem run scenarios/cases/lab_ball_mill_305.toml --out runs/lab "
                                 "--vtk --snapshots 5")
    run.add_argument("case", help="case file (TOML), see docs/case_format.md")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument("--vtk", action="store_true", help="write particle and liner snapshots (XML VTK .vtu with .pvd time series, for ParaView) under DIR/vtk")
    run.add_argument("--snapshots", type=int, default=10, help="VTK snapshots evenly over the measuring window, its start to its end (default 10)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--threads", type=int, default=1, help="threads for the force kernel (default 1)")
    run.add_argument("--tolerance", type=float, default=None,
                     help="relative error allowed in power, wear and charge angles (0.02-0.10): run with the "
                          "fastest settings that met it in the run-time-against-error table (docs/dem_engine.md, "
                          "dem.tolerance). That table was measured on the lab ball mill; on other mills it is a "
                          "starting point, not a guarantee")
    run.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    run.set_defaults(func=_dem_run)
    wc = dsub.add_parser("wear-campaign", help="evolve the liner from new to worn with the DEM in the loop",
                         formatter_class=ex, epilog="example:\n  milltwin dem wear-campaign scenarios/cases/"
                                                    "lab_ball_mill_305.toml --to-fraction 0.3 --snapshots 4 --out runs/camp")
    wc.add_argument("case", help="case file (TOML) with a [wear] table")
    wc.add_argument("--to-fraction", type=float, required=True, help="worn fraction of the wearable liner area to reach")
    wc.add_argument("--snapshots", type=int, default=4, help="equal wear steps, each a saved profile (default 4)")
    wc.add_argument("--out", required=True, help="output directory")
    wc.add_argument("--quiet", action="store_true", help="no progress bar")
    wc.add_argument("--resume", action="store_true",
                    help="continue a stopped campaign from its last finished step (kept in DIR.partial)")
    wc.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    wc.add_argument("--mesh", action="append", default=None,
                    help="wear this closed mesh wall of the case (a [[mesh]], e.g. screw_flight) instead of the 2D "
                         "liner; repeatable. Each step's worn mesh is written as STL and VTK under DIR/meshes")
    wc.set_defaults(func=_dem_wear_campaign)
    stp = dsub.add_parser("stress", help="liner stress through a revolution: DEM loads on one liner section, "
                                         "plane-strain FEM (docs/case_format.md [stress])", formatter_class=ex,
                          epilog="example:\n  milltwin dem stress scenarios/cases/lab_ball_mill_305.toml --out runs/stress")
    stp.add_argument("case", help="case file (TOML) with lifters; an optional [stress] table")
    stp.add_argument("--out", required=True, help="output directory")
    stp.add_argument("--revolutions", type=float, default=1.0, help="revolutions recorded (default 1)")
    stp.add_argument("--every-deg", type=float, default=2.0, help="drum rotation between load instants (default 2)")
    stp.add_argument("--lifter", type=int, default=0, help="the lifter whose pitch is modelled (default 0)")
    stp.add_argument("--quiet", action="store_true", help="no progress bar")
    stp.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    stp.set_defaults(func=_dem_stress)
    ex_ = dsub.add_parser("export", help="write a case as an input deck of another DEM code", formatter_class=ex,
                          epilog="example:\n  milltwin dem export liggghts scenarios/cases/lab_ball_mill_305.toml "
                                 "--out runs/lab_liggghts\n  (then: cd runs/lab_liggghts && liggghts -in in.milltwin)")
    ex_.add_argument("engine", choices=["liggghts"], help="the code to write for")
    ex_.add_argument("case", help="case file (TOML)")
    ex_.add_argument("--out", required=True, help="output directory for the deck")
    ex_.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    ex_.set_defaults(func=_dem_export)
    im_ = dsub.add_parser("import", help="read another DEM code's run of an exported case into result.json",
                          formatter_class=ex, epilog="example:\n  milltwin dem import liggghts runs/lab_liggghts")
    im_.add_argument("engine", choices=["liggghts"], help="the code that ran the deck")
    im_.add_argument("run_dir", help="the folder the deck ran in")
    im_.set_defaults(func=_dem_import)
    from milltwin.drive_models.cli import add_cli

    add_cli(sub, scenario_drive=_scenario_drive)
    from milltwin.dem.surrogate_cli import add_cli as add_surrogate_cli

    add_surrogate_cli(sub)
    from .store_cli import add_cli as add_store_cli

    add_store_cli(sub)
    return p


def _scenario_drive(path):
    """The drive a scenario's [drive] describes (dq motor), for ``milltwin drive export-fmu --scenario``."""
    from milltwin.dem import MillCase
    from milltwin.millbase.errors import InputError
    from milltwin.twin.drive_transient import build_drive
    from milltwin.twin.scenario import Scenario

    sc = Scenario.from_toml(path)
    if sc.drive is None:
        raise InputError("--scenario", str(path), "has no [drive] (a closed-loop or drive-transient scenario has one)")
    system, _ = build_drive(sc, MillCase.from_toml(sc.mill.case_path), "dq")
    return system, sc.name


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("milltwin")
    except PackageNotFoundError:
        return "(not installed)"


def _undecodable(exc) -> str | None:
    """The one line for an error that can only come from decoding a user file (the last line of defence:
    each reader names its field itself); None for any other error."""
    import json
    import tomllib
    import zipfile
    import zlib

    kinds = (UnicodeError, tomllib.TOMLDecodeError, json.JSONDecodeError, zipfile.BadZipFile, zlib.error)
    try:
        import pandas as pd

        kinds += (pd.errors.ParserError, pd.errors.EmptyDataError)
    except ImportError:
        pass
    if isinstance(exc, kinds):
        return f"an input file cannot be decoded ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
    return None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv=None) -> int:
    from milltwin.millbase.errors import InputError, SimulationError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        sys.stderr.write(f"milltwin: error: {_one_line(exc)}\n")
        return 2
    except SimulationError as exc:
        sys.stderr.write(f"milltwin: run stopped: {_one_line(exc)}\n")
        return 3
    except KeyboardInterrupt as exc:
        sys.stderr.write("milltwin: interrupted" + (f": {exc}" if str(exc) else "") + "\n")
        return 130
    except Exception as exc:
        why = _undecodable(exc)
        if why is None:
            raise
        sys.stderr.write(f"milltwin: error: {_one_line(why)}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
