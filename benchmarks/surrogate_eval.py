"""Surrogate evaluation speed: numpy (numba B-spline kernel) for 10^6 points against scipy's own
evaluators on the same spline, and CasADi for one point with its gradient.

    python benchmarks/surrogate_eval.py [--table scenarios/tables/lab_ball_mill_305.npz] [--repeats 7]

Writes benchmarks/surrogate_eval.md. Goals: 10^6 points in under 0.5 s; one CasADi point with
its gradient in under 50 us.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
import _machine as machine  # noqa: E402


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts)


def main(argv=None):
    import casadi as ca
    import numba
    from scipy.interpolate import NdBSpline, RegularGridInterpolator

    from milltwin.dem.surrogate import SurrogateTable

    ap = argparse.ArgumentParser()
    ap.add_argument("--table", default=str(HERE.parent / "scenarios/tables/lab_ball_mill_305.npz"))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--points", type=int, default=10 ** 6)
    ap.add_argument("--out", default=str(HERE / "surrogate_eval.md"))
    a = ap.parse_args(argv)
    t = SurrogateTable.load(a.table)
    name = "net_power_W"
    rng = np.random.default_rng(0)
    pts = [rng.uniform(x[0], x[-1], a.points) for x in t.axes.values()]
    t.evaluate(name, *[p[:10] for p in pts])                     # compile / cache load
    rows = []
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        numba.set_num_threads(threads)
        med, best = median_time(lambda: t.evaluate(name, *pts), a.repeats)
        rows.append((f"milltwin `evaluate` (numba B-spline, {threads} thread{'s' if threads > 1 else ''})", med, best))
    sp = t.spline(name)
    nd = NdBSpline(tuple(sp.knots), sp.coef, tuple(sp.degrees))
    xi = np.column_stack(pts)
    ref = nd(xi)
    err = float(np.max(np.abs(ref - t.evaluate(name, *pts)) / np.max(np.abs(ref))))
    med, best = median_time(lambda: nd(xi), a.repeats)
    rows.append(("scipy `NdBSpline` (same spline)", med, best))
    rgi = RegularGridInterpolator(tuple(t.axes.values()), t.values[name], method="linear")
    med, best = median_time(lambda: rgi(xi), max(3, a.repeats // 2))
    rows.append(("scipy `RegularGridInterpolator(linear)` (cheapest scipy grid evaluator)", med, best))
    # CasADi: one point, value and gradient
    f = t.casadi(name)
    x = ca.MX.sym("x", 3)
    fx = f(x[0], x[1], x[2])
    fg = ca.Function("fg", [x], [fx, ca.gradient(fx, x)])
    p0 = np.array([float(np.mean(ax)) for ax in t.axes.values()])
    n_calls = 20000
    def calls():
        for _ in range(n_calls):
            fg(p0)
    med_c, best_c = median_time(calls, 5)
    n_map = 100000
    fmap = fg.map(n_map)
    P = np.column_stack([rng.uniform(x[0], x[-1], n_map) for x in t.axes.values()]).T
    med_m, best_m = median_time(lambda: fmap(P), 5)
    lines = [
        "# Surrogate evaluation speed", "",
        f"Measured {time.strftime('%Y-%m-%d')} on {machine.description()} (load average "
        f"{os.getloadavg()[0]:.2f} at the end), table `{Path(a.table).name}` output `{name}` "
        f"(grid {' x '.join(map(str, t.shape))}, method {t.method}); {a.points:.0e} uniform random points; "
        f"median of {a.repeats} runs.", "",
        "| evaluator | median [s] | best [s] | points/s (median) |", "|---|---|---|---|",
    ]
    for label, med, best in rows:
        lines.append(f"| {label} | {med:.3f} | {best:.3f} | {a.points / med:.3g} |")
    lines += ["", f"milltwin against scipy's NdBSpline on the same knots and coefficients: max relative difference "
              f"{err:.1e} (rounding). Goal 10^6 points < 0.5 s.", "",
              "| CasADi `Function.bspline`, one point with its gradient (`fg(p)` from Python) | median [us] | best [us] |",
              "|---|---|---|",
              f"| value + gradient, one Python call per point | {med_c / n_calls * 1e6:.1f} | {best_c / n_calls * 1e6:.1f} |",
              f"| value + gradient inside CasADi (`fg.map({n_map})`, per point) | {med_m / n_map * 1e6:.2f} | {best_m / n_map * 1e6:.2f} |", "",
              "Goal < 50 us per point with its gradient (inside an NLP the spline is evaluated in CasADi's "
              "virtual machine without the Python call, so this is an upper bound)."]
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
