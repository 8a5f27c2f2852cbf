"""NMPC solve time with real-time iterations against the converged SQP, on the same closed loop.

    python benchmarks/mpc_rti.py [--horizons 10 20 40] [--repeats 3] [--codegen] [--out benchmarks/mpc_rti.md]

The loop of ``benchmarks/mpc_solve_time.py`` (the analytic seed-003 plant, 40 steps of 30 s from 80 % of
critical, a hardness step after 10 steps and a feed step after 25; the controller's own model as plant): SQP +
qpOASES iterated to convergence, and the same with ``real_time_iteration`` (one SQP iteration per step from
the shifted previous solution; the first step converges). Reported per horizon: median, p95 and max of the
``make_step`` wall time (the first step excluded from median and p95), and the largest setpoint difference
between the two, as a fraction of critical speed. Repeats are interleaved; the times are medians over them.
``--codegen``: the NLP's functions compiled by gcc (NMPCSettings.codegen, with the stage-wise Hessian).
``--compare-qp``: each solver also with qpOASES on dense matrices (``NMPCSettings.qp_sparse = False``),
interleaved with the sparse default in the same repeats.
"""
from __future__ import annotations

import argparse
import statistics
import sys
from datetime import date
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
import _machine as machine  # noqa: E402

from milltwin.mpc import NMPCSettings, analytic_mill_table  # noqa: E402
from mpc_8h import standard_plant  # noqa: E402
from mpc_solve_time import DT, run_ours  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--out", default=None, help="Markdown report (default: print only)")
    ap.add_argument("--codegen", action="store_true", help="compile the NLP's functions with gcc")
    ap.add_argument("--compare-qp", action="store_true", help="also qpOASES on dense matrices, interleaved")
    a = ap.parse_args(argv)
    plant = standard_plant(analytic_mill_table())
    wc = plant.critical_speed_rad_s
    load0 = machine.load_average()
    rows = []
    for N in a.horizons:
        sparse_modes = (True, False) if a.compare_qp else (True,)
        res = {(sp, rti): [] for sp in sparse_modes for rti in (False, True)}
        us = {}
        for _ in range(a.repeats):
            for sp in sparse_modes:
                for rti in (False, True):
                    S = NMPCSettings(horizon=N, sample_time_s=DT, solver="sqp", real_time_iteration=rti,
                                     codegen=a.codegen, qp_sparse=sp)
                    t, its, u, (fails, primary), _build = run_ours(plant, S, a.steps)
                    res[(sp, rti)].append((np.median(t[1:]), np.percentile(t[1:], 95), t.max(), fails, primary,
                                           float(np.median(its[1:]))))
                    us[(sp, rti)] = u
        for sp, rti in res:
            r = res[(sp, rti)]
            d = float(np.max(np.abs(us[(sp, rti)] - us[(True, False)]))) / wc
            name = "SQP + qpOASES" + ("" if sp else " (dense)") + (" + gcc" if a.codegen else "")
            rows.append((N, f"{name}, real-time iteration" if rti else f"{name}, converged",
                         1e3 * statistics.median(x[0] for x in r), 1e3 * statistics.median(x[1] for x in r),
                         1e3 * max(x[2] for x in r), statistics.median(x[5] for x in r),
                         max(x[3] for x in r), max(x[4] for x in r), d if (rti or not sp) else None))
            print(rows[-1], flush=True)
    lines = [f"# NMPC: real-time iterations against the converged SQP, {date.today().isoformat()}", "",
             f"Machine: {machine.description()}; load average {load0} at the start, {machine.load_average()} at the end.",
             f"`python benchmarks/mpc_rti.py --horizons {' '.join(map(str, a.horizons))} --repeats {a.repeats}{' --codegen' if a.codegen else ''}{' --compare-qp' if a.compare_qp else ''}`: {a.steps} closed-loop steps of {DT:g} s per run "
             "(the loop of mpc_solve_time.py), medians over the interleaved repeats; the first step is excluded from "
             "median and p95.", "",
             "| horizon | solver | median ms | p95 ms | max ms | median iterations | failures (after rescue / primary) "
             "| max setpoint difference to converged (sparse QP) [fraction of critical] |",
             "|---:|---|---:|---:|---:|---:|---|---:|"]
    for N, name, med, p95, mx, it, f, pf, d in rows:
        lines.append(f"| {N} | {name} | {med:.1f} | {p95:.1f} | {mx:.1f} | {it:g} | {f} / {pf} | "
                     f"{'' if d is None else f'{d:.1e}'} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
