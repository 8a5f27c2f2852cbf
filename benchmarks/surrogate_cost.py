"""Surrogate layer: what a table of a new mill costs, and how wrong it is, lever by lever.

The seed 003 MSHTS grid (27 nodes, 3 hold-out points: `scenarios/tables/mshts_5500x6500.sweep.toml`), built
from an empty checkpoint on this machine with two local workers, once per variant:

- ``baseline``: the sweep as it is built today (`milltwin surrogate build --workers 2`): every point
  settles from rest and spins up; fixed blocks; the grid, then the hold-out points.
- ``warm``: each point starts from the turning charge of its nearest finished neighbour
  (`[warm_start]`), grid and hold-out points in one pool, the longest ready point first.
- ``warm_error``: warm, and the measurement ends when the power's and the wear rate's block standard
  errors reach their targets (`[measure] target_relative_se`).
- ``warm_error_dt2``: warm_error with the time step twice the case's (the fidelity lever: the cheapest
  setting of the run-time-against-error table, its error measured on this mill family).

Each variant writes ``benchmarks/surrogate_cost/<variant>.json``: the wall time, the load average, the
points' own wall times and the hold-out errors against the DEM (its own hold-out records, and the
baseline's). ``--spin-up-study`` measures the power against the time since a warm start's change, and
``--report`` writes ``benchmarks/surrogate_cost.md``.

    python benchmarks/surrogate_cost.py --variant baseline
    python benchmarks/surrogate_cost.py --report
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import _machine as machine  # noqa: E402
import numpy as np  # noqa: E402

SWEEP = ROOT / "scenarios" / "tables" / "mshts_5500x6500.sweep.toml"
OUT = ROOT / "benchmarks" / "surrogate_cost"
WORK = ROOT / "out" / "surrogate_cost"          # checkpoints (not committed)
OUTPUTS = ("net_power_W", "wear_volume_rate_m3_s", "wear_shell_m3_s", "wear_lifter_top_m3_s", "toe_angle_deg",
           "shoulder_angle_deg")


def _spec(variant: str):
    from milltwin.dem.sweep import SweepFile

    spec = SweepFile.read(SWEEP).spec()
    if variant in ("warm", "warm_error"):
        spec.warm_start = dict(WARM)
    if variant == "warm_error":
        spec.target_relative_se = dict(TARGETS)
        spec.max_blocks = MAX_BLOCKS
        spec.blocks = MIN_BLOCKS
        spec.block_revolutions = ERROR_BLOCK_REVOLUTIONS
    if variant == "warm_error_dt2":            # `milltwin surrogate build --fast`
        from milltwin.dem.sweep import fast_spec

        spec = fast_spec(_spec("baseline"))
    if variant.endswith("_adaptive"):          # the first and last node of each speed and filling axis only
        spec = _spec(variant[:-len("_adaptive")])
        for k in ("speed_fraction_critical", "filling_fraction"):
            spec.axes[k] = spec.axes[k][[0, -1]]
    return spec


# The settings of each lever are the library's (dem.sweep, one place): the warm start's spin-ups (from the spin-up
# study, --spin-up-study: after a new speed the power is steady from the first 0.1 rev block after the ramp, the
# wear rate from 0.4 rev; a thinned charge from 0.4 rev, and one block more), the error targets and blocks of
# ``--fast`` (FAST_TARGET_RELATIVE_SE, FAST_MEASURE), and its time step (warm_error_dt2 is dem.sweep.fast_spec).
from milltwin.dem.sweep import FAST_MEASURE, FAST_TARGET_RELATIVE_SE, WARM_START_DEFAULTS  # noqa: E402

WARM = dict(WARM_START_DEFAULTS)
TARGETS = dict(FAST_TARGET_RELATIVE_SE)
MIN_BLOCKS, MAX_BLOCKS, ERROR_BLOCK_REVOLUTIONS = (FAST_MEASURE[k] for k in ("blocks", "max_blocks", "block_revolutions"))

# Adaptive placement (*_adaptive): from the axes' end nodes, speed and filling lines are added where a probe's
# interpolation error is largest over its tolerance (dem.sweep.refine), until every probe is within: the other
# half of each hold-out goal (the DEM's noise has the first half: the error targets).
REFINE_TARGETS = dict(FAST_TARGET_RELATIVE_SE)


def _errors(table, records) -> dict:
    from milltwin.dem.sweep import holdout_errors

    frame = holdout_errors(table, records)
    out = {}
    for k in OUTPUTS:
        g = frame[frame.output == k]
        if len(g):
            col = "absolute_error" if k.endswith("_deg") else "relative_error"
            out[k] = {"median": float(g[col].median()), "max": float(g[col].max()),
                      "unit": "deg" if k.endswith("_deg") else "relative"}
    return out


def compare_with_baseline(variant: str, rec: dict, base: dict) -> dict:
    """The variant's table at the baseline's hold-out DEM points, and its DEM at the nodes against the
    baseline's (median / max), from the two variants' JSON records."""
    from milltwin.dem.sweep import grid_points, table_from_records

    spec = _spec(variant)
    axes = {k: np.asarray(v, float) for k, v in rec["axes"].items()} if "axes" in rec else spec.axes
    mine = {tuple(p): {"point": p, "values": v, "errors": e} for p, v, e in zip(rec["points"], rec["values"], rec["errors"])}
    theirs = {tuple(p): {"point": p, "values": v, "errors": e} for p, v, e in zip(base["points"], base["values"], base["errors"])}
    table = table_from_records(spec, {p: mine[tuple(map(float, p))] for p in grid_points(axes)}, axes)
    hold = {tuple(map(float, p)) for p in spec.holdout}
    grid = [p for p in map(lambda q: tuple(map(float, q)), rec["points"]) if p in theirs and p not in hold]
    out = {"holdout_errors_baseline_dem": _errors(table, [theirs[tuple(map(float, p))] for p in spec.holdout])}
    diffs = {}
    for k in OUTPUTS:
        d = [abs(mine[p]["values"][k] - theirs[p]["values"][k]) / (1.0 if k.endswith("_deg") else abs(theirs[p]["values"][k]))
             for p in grid if k in mine[p]["values"] and k in theirs[p]["values"]]
        if d:
            diffs[k] = {"median": float(np.median(d)), "max": float(np.max(d))}
    out["node_difference_from_baseline"] = diffs
    out["nodes_shared_with_baseline"] = len(grid)
    return out


def run_variant(variant: str, workers: int) -> dict:
    """Build the variant's table from an empty checkpoint and write its JSON record."""
    from milltwin.dem.sweep import Checkpoint, grid_points, refine, run_points, run_sweep, table_from_records

    spec = _spec(variant)
    ck_dir = WORK / f"{variant}.checkpoint"
    if ck_dir.exists():
        shutil.rmtree(ck_dir)                  # from empty: the cost of the whole table
    loads = [machine.load_average()]
    t0 = time.perf_counter()
    history = None
    if variant == "baseline":                  # as `milltwin surrogate build` ran until 2026-12-22
        table = run_sweep(spec, ck_dir, workers=workers, progress=True)
        run_points(spec, spec.holdout, Checkpoint(ck_dir, spec.hash()), workers=workers, progress=True)
    elif variant.endswith("_adaptive"):        # as `milltwin surrogate build --refine A B --tolerance TA TB`
        table, history = refine(spec, ck_dir, dict(REFINE_TARGETS), workers=workers, progress=True)
        run_points(spec, spec.holdout, Checkpoint(ck_dir, spec.hash()), workers=workers, progress=True)
    else:
        recs = run_points(spec, spec.grid_points() + list(spec.holdout), Checkpoint(ck_dir, spec.hash()),
                          workers=workers, progress=True)
        table = table_from_records(spec, recs)
    wall = time.perf_counter() - t0
    loads.append(machine.load_average())
    ck = Checkpoint(ck_dir, spec.hash())
    axes = {k: np.asarray(v, float) for k, v in table.axes.items()}
    grid = grid_points(axes)
    points = [ck.get(p) for p in grid + list(spec.holdout)]
    if history is not None:                    # and the probes: every point the build ran
        known = {Checkpoint.key(p) for p in grid + list(spec.holdout)}
        points += [json.loads(f.read_text()) for f in sorted((ck_dir / "points").glob("*.json"))
                   if f.stem not in known]
    hold = [ck.get(tuple(map(float, p))) for p in spec.holdout]
    rec = {"variant": variant, "workers": workers, "machine": machine.description(), "load_average": loads,
           "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "wall_s": wall,
           "point_wall_s": [r["wall_s"] for r in points], "points": [r["point"] for r in points],
           "n_particles": [r["n_particles"] for r in points],
           "steps": [int(r["steps"]) for r in points],
           "blocks": [r.get("blocks", spec.blocks) for r in points],
           "warm_start_from": [r.get("warm_start_from") for r in points],
           "holdout_errors_own": _errors(table, hold),
           "values": [r["values"] for r in points], "errors": [r["errors"] for r in points],
           "axes": {k: v.tolist() for k, v in axes.items()}}
    if history is not None:
        rec["refinement"] = json.loads(history.to_json(orient="records"))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{variant}.json").write_text(json.dumps(rec, indent=1))
    return rec


STUDY_SOURCE = (0.75, 0.52, 0.0)
STUDY_TARGETS = {"speed 0.75 -> 0.65": (0.65, 0.52, 0.0), "filling 0.52 -> 0.42": (0.75, 0.42, 0.0),
                 "liner state 0 -> 0.15": (0.75, 0.52, 0.15), "all three (hold-out point)": (0.70, 0.47, 0.15)}
STUDY_RAMP, STUDY_BLOCK, STUDY_REVOLUTIONS = 0.1, 0.1, 1.0


def spin_up_study(quick: bool = False, only=None) -> dict:
    """Power and wear rate against the revolutions since a warm start's change: the charge of a point at
    STUDY_SOURCE, started from rest as the sweep does, is given to its neighbours (speed, filling and liner
    state changed one at a time, then all three); after a ramp of STUDY_RAMP revolutions each is measured in
    blocks of STUDY_BLOCK revolutions and compared with the start from rest at the same point (the
    baseline variant's record: 1.05 revolutions after settling and 0.75 revolutions of spin-up)."""
    import math

    from milltwin.dem.simulation import Simulation, measure, simulate
    from milltwin.dem.sweep import Checkpoint, outputs_of, warm_spin_up, warm_start_state

    spec = _spec("baseline")
    block, total = (0.02, 0.06) if quick else (STUDY_BLOCK, STUDY_REVOLUTIONS)
    t0 = time.perf_counter()
    src_case = spec.point_case(*STUDY_SOURCE)
    if quick:
        src_case = src_case.with_numerics(settle_s=0.05, spin_up_revolutions=0.02, measure_revolutions=0.02)
    sim = Simulation(src_case, threads=1)
    simulate(src_case, simulation=sim)
    state = sim.turning_state(src_case.speed_rad_s)
    source_wall = time.perf_counter() - t0
    ck = Checkpoint(WORK / "baseline.checkpoint", spec.hash()) if (WORK / "baseline.checkpoint").exists() else None
    rows = {}
    for name, p in STUDY_TARGETS.items():
        if only and name not in only:
            continue
        t1 = time.perf_counter()
        case = spec.point_case(*p)
        sim = Simulation(case, threads=1, **warm_start_state(case, state))
        warm_spin_up(sim, case, {"spin_up_revolutions": STUDY_RAMP, "ramp_revolutions": STUDY_RAMP},
                     state["omega_drum_rad_s"])
        n = max(1, int(round(block * 2 * math.pi / case.speed_rad_s / sim.dt)))
        series = [outputs_of(measure(sim, n), case) for _ in range(int(round(total / block)))]
        ref = ck.get(p) if ck is not None else None
        rows[name] = {"point": list(p), "n_particles": sim.n, "wall_s": time.perf_counter() - t1,
                      "revolutions_since_change": [STUDY_RAMP + block * (k + 1) for k in range(len(series))],
                      "net_power_W": [b["net_power_W"] for b in series],
                      "wear_volume_rate_m3_s": [b["wear_volume_rate_m3_s"] for b in series],
                      "cold": None if ref is None else {k: [ref["values"][k], ref["errors"][k]]
                                                        for k in ("net_power_W", "wear_volume_rate_m3_s")}}
    return {"source": list(STUDY_SOURCE), "source_wall_s": source_wall, "ramp_revolutions": STUDY_RAMP,
            "block_revolutions": block, "targets": rows, "machine": machine.description(),
            "load_average_end": machine.load_average(), "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


VARIANT_TEXT = {"baseline": "today's build: from rest, 3 blocks of 0.35 rev, grid then hold-out points",
                "warm": "warm starts, one pool, longest chain first",
                "warm_error": "warm starts + blocks until the error targets are met",
                "warm_error_dt2": "warm_error + the time step x 2 (safety factor 0.4)",
                "warm_error_adaptive": "warm_error from the axes' end nodes, lines added where the probes' error is largest",
                "warm_error_dt2_adaptive": "warm_error_dt2 from the axes' end nodes, lines added where the probes' error is largest"}


def _fmt_err(e: dict | None, k: str) -> str:
    if not e or k not in e:
        return "-"
    v = e[k]
    if v["unit"] == "deg":
        return f"{v['median']:.2f}° / {v['max']:.2f}°"
    return f"{100 * v['median']:.2f} % / {100 * v['max']:.2f} %"


def write_report() -> str:
    recs = {v: json.loads((OUT / f"{v}.json").read_text()) for v in VARIANT_TEXT if (OUT / f"{v}.json").exists()}
    for v, r in recs.items():                  # particle-steps: the work, whatever the machine's load
        r["work"] = float(sum(n * k for n, k in zip(r["n_particles"], r["steps"])))
        if v != "baseline" and "baseline" in recs:
            r.update(compare_with_baseline(v, r, recs["baseline"]))
    lines = ["# What a surrogate table costs: the MSHTS grid, lever by lever", "",
             "`python benchmarks/surrogate_cost.py --variant V` for each variant, then `--report`. The seed 003 MSHTS",
             "sweep (`scenarios/tables/mshts_5500x6500.sweep.toml`: 3 speeds x 3 ball loadings x 3 liner states and",
             "3 hold-out points, 3685-5987 balls in a 0.45 m slice) built from an empty checkpoint with two local",
             "workers; the wear campaign that gives the liner states is reused (it is not part of the grid's cost).",
             "Wall: the whole build. Core time: the sum of the points' own wall times. Idle: the share of the two",
             "workers' time with no point running. Errors are median / max over the hold-out points, relative for",
             "power and wear, in degrees for the angles: against the variant's own hold-out DEM points, and against",
             "the baseline's (from rest, the longer run) at the same points.", ""]
    if recs:
        lines += ["| variant | what | finished | load average (start; end) | wall min | core min | idle | work, 1e9 particle-steps | "
                  "particle-steps/s per worker | points from rest | "
                  "median blocks | net power, own | wear rate, own | net power vs baseline DEM | wear rate vs baseline DEM | "
                  "toe, own | shoulder, own |", "|" + "---|" * 17]
        for v, r in recs.items():
            core = sum(r["point_wall_s"])
            idle = 1.0 - core / (r["workers"] * r["wall_s"])
            cold = sum(f is None for f in r["warm_start_from"]) if v != "baseline" else len(r["points"])
            own, vsb = r["holdout_errors_own"], r.get("holdout_errors_baseline_dem")
            lines.append(f"| {v} | {VARIANT_TEXT[v]} | {r['finished_utc']} | {r['load_average'][0]}; {r['load_average'][1]} | "
                         f"{r['wall_s'] / 60:.1f} | {core / 60:.1f} | {100 * idle:.0f} % | {r['work'] / 1e9:.2f} | "
                         f"{r['work'] / core / 1e6:.2f} M | {cold} of {len(r['points'])} | "
                         f"{np.median(r['blocks']):.0f} | {_fmt_err(own, 'net_power_W')} | {_fmt_err(own, 'wear_volume_rate_m3_s')} | "
                         f"{_fmt_err(vsb, 'net_power_W') if v != 'baseline' else '-'} | "
                         f"{_fmt_err(vsb, 'wear_volume_rate_m3_s') if v != 'baseline' else '-'} | "
                         f"{_fmt_err(own, 'toe_angle_deg')} | {_fmt_err(own, 'shoulder_angle_deg')} |")
        lines.append("")
        if "baseline" in recs:
            b = recs["baseline"]
            for v, r in recs.items():
                if v == "baseline":
                    continue
                lines.append(f"- `{v}`: {b['work'] / r['work']:.2f} x less work than the baseline (particle-steps), "
                             f"{b['wall_s'] / r['wall_s']:.2f} x less wall time, {sum(b['point_wall_s']) / sum(r['point_wall_s']):.2f} x "
                             f"less core time (wall and core time depend on the machine's load, the load averages above; the work does not).")
                if "refinement" in r:
                    h = r["refinement"]
                    n_grid = int(np.prod([len(x) for x in r["axes"].values()]))
                    lines.append(f"  Refined from {h[0]['points']} to {n_grid} nodes in {len(h)} rounds "
                                 f"(axes {', '.join(f'{k} {v}' for k, v in r['axes'].items())}); "
                                 f"{len(r['points']) - n_grid - len(_spec(v).holdout)} probes; the last round's "
                                 "largest probe errors " + ", ".join(f"{k.split(':')[1]} {100 * x:.1f} %" for k, x in h[-1].items()
                                                               if k.startswith("max_probe_relative_error:")) + ".")
                d = r.get("node_difference_from_baseline", {})
                if d:
                    parts = [f"{k} {100 * v2['median']:.2f} % / {100 * v2['max']:.2f} %" if not k.endswith("_deg") else
                             f"{k} {v2['median']:.2f}° / {v2['max']:.2f}°" for k, v2 in d.items()]
                    lines.append(f"  Its DEM at the {r.get('nodes_shared_with_baseline', 27)} nodes it shares with the baseline, "
                                 f"against the baseline's (median / max): {'; '.join(parts)}.")
            lines.append("")
    sp = OUT / "spin_up.json"
    if sp.exists():
        st = json.loads(sp.read_text())
        base = recs.get("baseline")
        lines += ["## How long a warm start takes to forget its neighbour", "",
                  f"The charge of the point {tuple(st['source'])} (speed, ball loading, liner state), started from rest as the "
                  f"sweep does, given to its neighbours; the speed ramps over {st['ramp_revolutions']} rev, then blocks of "
                  f"{st['block_revolutions']} rev. Each block's net power and wear rate against the start from rest at the "
                  "same point (the baseline's record: mean of 3 blocks of 0.35 rev after settling and 0.75 rev of spin-up), in "
                  "standard deviations of one block (the warm blocks' own, from 0.5 rev on) combined with the start from rest's "
                  f"standard error. {st['finished_utc']}, {st['machine']}, load average at the end {st['load_average_end']}.", ""]
        lines += ["| change | particles | output | start from rest | " +
                  " | ".join(f"{x:.1f} rev" for x in st["targets"][next(iter(st["targets"]))]["revolutions_since_change"]) +
                  " | settled after |", "|" + "---|" * (5 + len(st["targets"][next(iter(st["targets"]))]["revolutions_since_change"]))]
        for name, t in st["targets"].items():
            ref = t.get("cold")
            if ref is None and base is not None:
                i = [tuple(p) for p in base["points"]].index(tuple(t["point"]))
                ref = {k: [base["values"][i][k], base["errors"][i][k]] for k in ("net_power_W", "wear_volume_rate_m3_s")}
            if ref is None:
                continue
            revs = np.array(t["revolutions_since_change"])
            for k, unit, scale in (("net_power_W", "MW", 1e-6), ("wear_volume_rate_m3_s", "m3/s", 1.0)):
                x = np.array(t[k])
                sd = float(np.std(x[revs >= 0.5 + st["ramp_revolutions"] - 1e-9], ddof=1))
                z = (x - ref[k][0]) / math.hypot(sd, ref[k][1])
                ok = np.abs(z) < 2.0
                after = next((float(revs[i] - st["block_revolutions"]) for i in range(len(z)) if ok[i:].all()), None)
                lines.append(f"| {name} | {t['n_particles']} | {k} | {ref[k][0] * scale:.4g} ± {ref[k][1] * scale:.2g} {unit} | " +
                             " | ".join(f"{v:+.1f}" for v in z) + f" | {'-' if after is None else f'{after:.1f} rev'} |")
        lines.append("")
    text = "\n".join(lines) + "\n"
    (ROOT / "benchmarks" / "surrogate_cost.md").write_text(text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=tuple(VARIANT_TEXT))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--spin-up-study", action="store_true", help="power against the time since a warm start's change")
    ap.add_argument("--quick", action="store_true", help="with --spin-up-study: a few hundredths of a revolution")
    ap.add_argument("--only", nargs="+", help="with --spin-up-study: these changes only (by the start of their name)")
    ap.add_argument("--report", action="store_true", help="write surrogate_cost.md from the JSON files")
    a = ap.parse_args(argv)
    if a.report:
        print(write_report())
        return 0
    if a.spin_up_study:
        only = [n for n in STUDY_TARGETS if any(n.startswith(o) for o in a.only)] if a.only else None
        rec = spin_up_study(a.quick, only)
        OUT.mkdir(parents=True, exist_ok=True)
        path = OUT / ("spin_up_quick.json" if a.quick else "spin_up.json")
        if only and path.exists():          # the other changes' rows kept from the earlier run
            old = json.loads(path.read_text())
            rec["targets"] = {**old["targets"], **rec["targets"]}
            rec["source_wall_s"] = old["source_wall_s"]
        path.write_text(json.dumps(rec, indent=1))
        print(json.dumps({k: v["wall_s"] for k, v in rec["targets"].items()}, indent=1))
    if a.variant:
        rec = run_variant(a.variant, a.workers)
        print(json.dumps({k: rec[k] for k in ("variant", "wall_s", "load_average", "holdout_errors_own")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
