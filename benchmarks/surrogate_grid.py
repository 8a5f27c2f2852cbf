"""Surrogate layer: build time against grid size against interpolation error.

Reads a finished sweep (its sweep file and checkpoint directory: no new DEM runs), builds tables on
sub-grids of the full grid, and measures each one's error at the DEM points it did not use: the
sweep's hold-out points plus every full-grid node left out of the sub-grid. Build time is the sum of
the one-core wall times of the sub-grid's points. Also reports, for the full table, the hold-out error
per output against the DEM's own standard error at those points (the goal: no worse than the DEM).

    python benchmarks/surrogate_grid.py scenarios/tables/lab_ball_mill_305.sweep.toml \
        --checkpoint scenarios/tables/lab_ball_mill_305.checkpoint --out benchmarks/surrogate_grid_lab.md
"""
from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

OUTPUTS = ("net_power_W", "wear_volume_rate_m3_s", "wear_lifter_top_m3_s", "toe_angle_deg", "shoulder_angle_deg")


def subsets(x):
    """Sub-grids of one axis that keep both ends: all nodes, every other node, the two ends."""
    n = len(x)
    out = [tuple(range(n))]
    if n >= 4:
        out.append(tuple(sorted(set(range(0, n, 2)) | {n - 1})))
    if n >= 3:
        out.append((0, n - 1))
    return out


def main(argv=None):
    import pandas as pd

    from milltwin.dem.sweep import Checkpoint, SweepSpec, holdout_errors, table_from_records

    ap = argparse.ArgumentParser()
    ap.add_argument("sweep")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--method", default=None, help="cubic or pchip (default: the sweep's)")
    a = ap.parse_args(argv)
    spec = SweepSpec.from_toml(a.sweep)
    if a.method:
        spec.method = a.method
    ck = Checkpoint(a.checkpoint, spec.hash())
    grid = spec.grid_points()
    recs = {p: ck.get(p) for p in grid}
    missing = [p for p, r in recs.items() if r is None]
    if missing:
        raise SystemExit(f"{len(missing)} grid points not finished in {a.checkpoint}")
    hold = [ck.get(tuple(map(float, p))) for p in spec.holdout]
    hold = [r for r in hold if r is not None]
    names = list(spec.axes)
    rows = []
    for combo in itertools.product(*[subsets(x) for x in spec.axes.values()]):
        axes = {k: spec.axes[k][list(ix)] for k, ix in zip(names, combo)}
        sub = set(itertools.product(*[tuple(map(float, v)) for v in axes.values()]))
        if any(len(v) < 2 for v in axes.values()):
            continue
        table = table_from_records(spec, recs, axes)
        left_out = [recs[p] for p in grid if p not in sub]
        frame = holdout_errors(table, hold + left_out)
        wall = sum(recs[p]["wall_s"] for p in sub)
        row = {"grid": " x ".join(str(len(v)) for v in axes.values()), "points": len(sub),
               "build_core_h": wall / 3600.0, "test_points": len(hold) + len(left_out)}
        for k in OUTPUTS:
            g = frame[frame.output == k]
            if len(g):
                if k.endswith("_deg"):
                    row[f"{k} median"] = float(g["absolute_error"].median())
                    row[f"{k} max"] = float(g["absolute_error"].max())
                else:
                    row[f"{k} median"] = float(g["relative_error"].median())
                    row[f"{k} max"] = float(g["relative_error"].max())
        rows.append(row)
    df = pd.DataFrame(rows).sort_values("points", ascending=False)
    full = table_from_records(spec, recs)
    hf = holdout_errors(full, hold) if hold else None
    lines = [f"# Surrogate grid against error: {spec.name}", "",
             f"Measured {time.strftime('%Y-%m-%d')} from the sweep's checkpoint (no new DEM runs), spline "
             f"`{spec.method}`. Error at DEM points not in the sub-grid (the {len(hold)} hold-out points plus the "
             "full grid's left-out nodes): relative for power and wear, degrees for the angles. Build time: sum of "
             "the points' one-core wall times.", ""]
    cols = ["grid", "points", "build_core_h", "test_points"] + [c for c in df.columns if c.endswith(("median", "max"))]
    lines.append("| " + " | ".join(c.replace("_", " ") for c in cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if c in ("grid",):
                cells.append(str(v))
            elif c in ("points", "test_points"):
                cells.append(str(int(v)))
            elif c == "build_core_h":
                cells.append(f"{v:.2f}")
            elif c.startswith(("toe", "shoulder")):
                cells.append(f"{v:.1f}°")
            else:
                cells.append(f"{v:.1%}")
        lines.append("| " + " | ".join(cells) + " |")
    if hf is not None and len(hf):
        lines += ["", "## Full table against the hold-out DEM points", "",
                  "| output | median error | max error | DEM's own median relative SE | median error / DEM SE |",
                  "|---|---|---|---|---|"]
        for k, g in hf.groupby("output"):
            ang = k.endswith("_deg")
            med = g["absolute_error"].median() if ang else g["relative_error"].median()
            mx = g["absolute_error"].max() if ang else g["relative_error"].max()
            se = (g["dem_se"]).median() if ang else (g["dem_se"] / g["dem"].abs()).median()
            fmt = (lambda v: f"{v:.2f}°") if ang else (lambda v: f"{v:.2%}")
            lines.append(f"| {k} | {fmt(med)} | {fmt(mx)} | {fmt(se)} | {g['error_over_se'].median():.2f} |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
