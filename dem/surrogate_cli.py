"""``milltwin surrogate`` commands: build a table from a sweep file, show it, evaluate it.

    milltwin surrogate build SWEEP.toml --out TABLE.npz [--workers N | --scheduler ADDRESS]
                             [--checkpoint DIR] [--refine OUTPUT [OUTPUT ...] --tolerance T [T ...] [--max-points N]] [--quiet]
                             [--fast]
                             [--overwrite]
    milltwin surrogate show TABLE.npz
    milltwin surrogate eval TABLE.npz --speed S --filling J --liner W [--clamp]
"""
from __future__ import annotations

import argparse

import json
from pathlib import Path


def _build(args) -> int:
    from milltwin.millbase.errors import InputError
    from .surrogate import SurrogateTable
    from .sweep import (Checkpoint, SweepFile, check_fast, fast_spec, holdout_errors, refine, refine_targets,
                        run_points, run_sweep)

    import os

    if not 1 <= args.workers <= max(64, 4 * (os.cpu_count() or 1)):
        raise InputError("--workers", args.workers, f"must be an integer in [1, {max(64, 4 * (os.cpu_count() or 1))}]")
    if args.scheduler is not None and args.workers != 1:
        raise InputError("--workers", args.workers, "give either --workers or --scheduler")
    if not 1 <= args.max_points <= 100000:
        raise InputError("--max-points", args.max_points, "must be an integer in [1, 100000]")
    if (args.refine is None) != (args.tolerance is None):
        raise InputError("--refine", args.refine, "give --refine OUTPUT together with --tolerance T")
    targets = refine_targets(args.refine, args.tolerance) if args.refine is not None else None
    from .outdir import check_out, partial_file, publish_files

    out = check_out(args.out, kind="file", overwrite=args.overwrite)
    ck_dir = Path(args.checkpoint) if args.checkpoint else out.with_name(out.stem + ".checkpoint")
    if ck_dir.exists() and not ck_dir.is_dir():
        raise InputError("--checkpoint", str(ck_dir), "is a file; give a folder of finished points")
    if args.scheduler is not None:
        from .sweep import connect_scheduler

        connect_scheduler(args.scheduler).close()      # before any work: an address that answers nothing
    sweep = SweepFile.read(args.sweep)          # read and checked; nothing run yet
    if args.fast:
        check_fast(sweep.base, sweep.engine)
    if args.refine is not None:
        from .sweep import expected_outputs

        names = expected_outputs(sweep.base)
        for k in targets:
            if k not in names:
                raise InputError("--refine", k, f"is not an output of this sweep ({', '.join(names)})")
    sweep.make_campaign(progress=not args.quiet)   # the liner states, when the campaign is still to be made
    spec = sweep.spec()
    if args.fast:
        spec = fast_spec(spec)
    if args.refine is None:
        if spec.holdout:        # grid and hold-out points in one pool: no worker idles between the two
            run_points(spec, spec.grid_points() + list(spec.holdout), Checkpoint(ck_dir, spec.hash()),
                       workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
        table = run_sweep(spec, ck_dir, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
        history = None
    else:
        table, history = refine(spec, ck_dir, targets, max_points=args.max_points,
                                workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
        for k in targets:
            if k not in table.outputs:
                raise InputError("--refine", k, f"is not an output of this sweep ({', '.join(table.outputs)})")
    lines = [table.summary()]
    # files beside the table: written under temporary names, renamed with the table (the table last)
    sidecars = {"holdout": out.with_name(out.stem + ".holdout.csv"), "refine": out.with_name(out.stem + ".refine.csv")}
    written = []
    if spec.holdout:
        recs = run_points(spec, spec.holdout, Checkpoint(ck_dir, spec.hash()), workers=args.workers,
                          scheduler=args.scheduler, progress=not args.quiet)
        frame = holdout_errors(table, [recs[tuple(map(float, p))] for p in spec.holdout])
        frame.to_csv(partial_file(sidecars["holdout"]), index=False)
        written.append("holdout")
        summ = {}
        for k, g in frame.groupby("output"):
            summ[k] = {"median_relative_error": float(g["relative_error"].median()),
                       "max_relative_error": float(g["relative_error"].max()),
                       "median_dem_relative_se": float((g["dem_se"] / g["dem"].abs()).median())}
        table.provenance["holdout"] = {"points": [list(p) for p in spec.holdout], "errors": summ}
        lines.append("hold-out error (median / max relative; the DEM's own median relative SE):")
        for k, v in summ.items():
            lines.append(f"  {k:34s} {v['median_relative_error']:.3%} / {v['max_relative_error']:.3%}"
                         f"   (DEM SE {v['median_dem_relative_se']:.3%})")
    if history is not None:
        history.to_csv(partial_file(sidecars["refine"]), index=False)
        written.append("refine")
        table.provenance["refinement"] = history.to_dict(orient="list")
    tmp = table.save(partial_file(out))
    SurrogateTable.load(tmp)            # the checksum round trip, before the table takes its place
    publish_files([(partial_file(sidecars[k]), sidecars[k]) for k in written] + [(tmp, out)],
                  overwrite=args.overwrite, stale=[sidecars[k] for k in sidecars if k not in written])
    lines.append(f"wrote {out}")
    print("\n".join(lines))
    return 0


def _show(args) -> int:
    from .surrogate import SurrogateTable

    t = SurrogateTable.load(args.table)
    print(t.summary())
    print("meta: " + json.dumps(t.meta, default=str))
    print("provenance: " + json.dumps({k: v for k, v in t.provenance.items() if k != "n_particles"}, default=str))
    return 0


def _eval(args) -> int:
    import math

    from milltwin.millbase.errors import InputError
    from .surrogate import SurrogateTable

    for name, v in (("--speed", args.speed), ("--filling", args.filling), ("--liner", args.liner)):
        if not math.isfinite(v):
            raise InputError(name, v, "must be a finite number")
    t = SurrogateTable.load(args.table)
    mode = "clamp" if args.clamp else "raise"
    for k in t.outputs:
        v = float(t.evaluate(k, args.speed, args.filling, args.liner, extrapolation=mode))
        e = float(t.error(k, args.speed, args.filling, args.liner, extrapolation=mode))
        print(f"{k:34s} {v:12.5g} +- {e:.2g} {t.units.get(k, '')}")
    return 0


def add_cli(subparsers) -> None:
    p = subparsers.add_parser("surrogate", help="surrogate tables from DEM sweeps")
    sub = p.add_subparsers(dest="surrogate_command", required=True, parser_class=type(p))
    b = sub.add_parser("build", help="run (or resume) a DEM sweep and write its table",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  milltwin surrogate build scenarios/tables/lab_ball_mill_305.sweep.toml --out T.npz "
                              "--workers 2\n  milltwin surrogate build SWEEP.toml --out T.npz --scheduler tcp://HOST:8786   "
                              "(workers: dask worker tcp://HOST:8786 --nthreads 1 --nworkers N)")
    b.add_argument("sweep", help="sweep file (TOML), see docs/surrogate.md")
    b.add_argument("--out", required=True, help="table file to write (.npz)")
    b.add_argument("--checkpoint", help="directory of finished points (default: next to --out)")
    b.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    b.add_argument("--scheduler", help="address of a dask.distributed scheduler (instead of local workers)")
    b.add_argument("--refine", metavar="OUTPUT", nargs="+",
                   help="refine the speed and filling axes for these outputs (table names, e.g. net_power_W)")
    b.add_argument("--tolerance", type=float, nargs="+",
                   help="relative error the refinement aims for: one for every output, or one per output")
    b.add_argument("--max-points", type=int, default=200, help="largest grid the refinement may make")
    b.add_argument("--fast", action="store_true",
                   help="warm starts, blocks until the error targets and twice the time step (dem.sweep.fast_spec; "
                        "the MSHTS table in 8 min instead of 23 on two workers)")
    b.add_argument("--quiet", action="store_true", help="no progress bars")
    b.add_argument("--overwrite", action="store_true",
                   help="replace an existing table (and its .holdout.csv / .refine.csv) whole; default: refuse it. "
                        "The table is written under a temporary name and renamed into place when complete")
    b.set_defaults(func=_build)
    s = sub.add_parser("show", help="print a table's axes, outputs, meta and provenance",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  milltwin surrogate show scenarios/tables/mshts_5500x6500.npz")
    s.add_argument("table")
    s.set_defaults(func=_show)
    e = sub.add_parser("eval", help="evaluate every output of a table at one point",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  milltwin surrogate eval scenarios/tables/mshts_5500x6500.npz --speed 0.75 "
                              "--filling 0.42 --liner 0.1")
    e.add_argument("table")
    e.add_argument("--speed", type=float, required=True, help="fraction of critical speed [-]")
    e.add_argument("--filling", type=float, required=True, help="filling fraction [-]")
    e.add_argument("--liner", type=float, default=0.0, help="liner state w (worn fraction) [-]")
    e.add_argument("--clamp", action="store_true", help="clamp a point outside the axes instead of refusing it")
    e.set_defaults(func=_eval)
