"""Drive FMU speed: the native FMU (compiled C) against the pythonfmu FMU, on the same 1 h closed loop.

    python benchmarks/fmu_speed.py [--quick] [--repeats N] [--out benchmarks/fmu_speed.md]

1. The closed loop: ``scenarios/mshts_5500x6500_closed_loop_fmu.toml`` (economic NMPC, EKF, the seed-003
   drive at the reduced motor, 1 h in 30 s samples, the drive stepped in 10 s communication steps with
   0.05 s RK4 substeps), run once with each FMU given as ``[drive] fmu``. Reported: the loop's wall time,
   the time spent inside the FMU (its reset and steps, timed around :class:`mpc.FmuDrive`), and the largest
   difference of the two runs' time series, relative to each signal's range.
2. The drive alone, dq motor: a 60 s speed-step profile in 0.1 s communication steps at 1 ms RK4 substeps
   (``drive_models.fmu.simulate_fmu``), and the largest output difference.

Times are medians of ``--repeats`` runs (the first, with its compile and import cost, is dropped for the
drive alone). ``--quick`` runs 0.1 h of the loop and 6 s of the drive (for CI).
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

RPM = 2 * math.pi / 60
SCENARIO = ROOT / "scenarios" / "mshts_5500x6500_closed_loop_fmu.toml"


class _FmuTimer:
    """Wall time spent inside :class:`mpc.FmuDrive` (reset and advance)."""

    def __init__(self):
        from milltwin import mpc

        self.cls, self.total = mpc.FmuDrive, 0.0
        self.saved = {n: getattr(self.cls, n) for n in ("reset", "advance")}

    def __enter__(self):
        for n, f in self.saved.items():
            def timed(*a, _f=f, **k):
                t0 = time.perf_counter()
                try:
                    return _f(*a, **k)
                finally:
                    self.total += time.perf_counter() - t0
            setattr(self.cls, n, timed)
        return self

    def __exit__(self, *exc):
        for n, f in self.saved.items():
            setattr(self.cls, n, f)


def closed_loop(fmu, duration_h, work):
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    over = {"drive.fmu": str(fmu), "horizon.duration_h": duration_h}
    if duration_h < 1.0:   # the hardness step at 0.3 x the hour
        over["disturbances.hardness_steps"] = [[0.3 * duration_h, 1.15]]
    sc = Scenario.from_toml(SCENARIO, over)
    out = Path(tempfile.mkdtemp(dir=work))
    with _FmuTimer() as timer:
        t0 = time.perf_counter()
        run(sc, out / "run", overwrite=True)
        wall = time.perf_counter() - t0
    import pandas as pd

    return wall, timer.total, pd.read_csv(out / "run" / "timeseries.csv")


def drive_alone(fmu, t_end):
    from milltwin.drive_models.fmu import simulate_fmu

    t = np.round(np.arange(0.0, t_end + 1e-9, 0.1), 10)
    sp = np.where(t < 0.5, 12.74, 13.69) * RPM
    t0 = time.perf_counter()
    r = simulate_fmu(fmu, t, sp, fidelity=1, substep_s=1e-3, initial_mill_speed_rad_s=12.74 * RPM)
    return time.perf_counter() - t0, r


def rel_diff(a, b, names):
    worst, where = 0.0, ""
    for n in names:
        x, y = np.asarray(a[n], float), np.asarray(b[n], float)
        ok = ~np.isnan(y)
        if not ok.any():
            continue
        d = float(np.max(np.abs(x[ok] - y[ok])) / max(np.max(np.abs(y[ok])), 1e-30))
        if d > worst:
            worst, where = d, n
    return worst, where


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="0.1 h of loop, 6 s of drive (CI size)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each (median; default 3)")
    ap.add_argument("--out", default=None, help="Markdown report (default benchmarks/fmu_speed.md; none with --quick)")
    a = ap.parse_args(argv)
    from milltwin.drive_models.fmu import export_fmu

    hours, t_drive = (0.1, 6.0) if a.quick else (1.0, 60.0)
    load0 = machine.load_average()
    work = Path(tempfile.mkdtemp(prefix="fmu_speed_"))
    t0 = time.perf_counter()
    native = export_fmu(work / "native.fmu", liner_wear_state=0.15)
    t_export_native = time.perf_counter() - t0
    t0 = time.perf_counter()
    python = export_fmu(work / "python.fmu", native=False)
    t_export_python = time.perf_counter() - t0
    fmus = {"native (C)": native, "pythonfmu": python}
    # the drive alone at the pythonfmu FMU's default liner state (0): the native FMU fixes it at export
    alone_fmus = {"native (C)": export_fmu(work / "native_w0.fmu"), "pythonfmu": python}

    loop = {k: [] for k in fmus}
    frames = {}
    for _ in range(a.repeats):
        for k, f in fmus.items():
            wall, in_fmu, fr = closed_loop(f, hours, work)
            loop[k].append((wall, in_fmu))
            frames[k] = fr
            print(f"closed loop {hours:g} h, {k}: {wall:.2f} s wall, {in_fmu:.3f} s in the FMU", flush=True)
    # the physical signals (not the controller's own wall time per solve)
    cols = [c for c in frames["pythonfmu"].columns
            if c != "time_s" and "solve_time" not in c and frames["pythonfmu"][c].dtype.kind == "f"]
    d_loop, d_loop_col = rel_diff(frames["native (C)"], frames["pythonfmu"], cols)

    alone = {k: [] for k in fmus}
    res = {}
    for i in range(a.repeats + 1):
        for k, f in alone_fmus.items():
            w, r = drive_alone(f, t_drive)
            if i:
                alone[k].append(w)
            res[k] = r
    names = [n for n in res["pythonfmu"].dtype.names if n != "time"]
    d_alone, d_alone_col = rel_diff(res["native (C)"], res["pythonfmu"], names)

    med = lambda xs: statistics.median(xs)
    lw = {k: med([w for w, _ in v]) for k, v in loop.items()}
    lf = {k: med([f for _, f in v]) for k, v in loop.items()}
    al = {k: med(v) for k, v in alone.items()}
    lines = [
        f"# Drive FMU speed: native (compiled C) against pythonfmu, {date.today().isoformat()}",
        "",
        f"Machine: {machine.description()}; load average {load0} at the start, {machine.load_average()} at the end.",
        f"`python benchmarks/fmu_speed.py{' --quick' if a.quick else ''} --repeats {a.repeats}`; medians of "
        f"{a.repeats} runs.",
        "",
        f"Export: native {t_export_native:.1f} s (CasADi code generation and the C compile), pythonfmu "
        f"{t_export_python:.1f} s.",
        "",
        f"## The closed loop ({SCENARIO.name}, {hours:g} h: NMPC, EKF, reduced motor, 10 s communication steps, "
        f"0.05 s substeps)",
        "",
        "| FMU | loop wall [s] | inside the FMU [s] | FMU speed-up |",
        "|---|---:|---:|---:|",
    ]
    for k in fmus:
        lines.append(f"| {k} | {lw[k]:.2f} | {lf[k]:.3f} | {lf['pythonfmu'] / lf[k]:.1f} x |")
    lines += [
        "",
        f"Largest difference of the two loops' time series: {d_loop:.2g} of the signal's range ({d_loop_col}).",
        f"The loop's wall time falls {lw['pythonfmu'] / lw['native (C)']:.2f} x: the rest is the NMPC, the EKF and "
        f"the charge model, the same in both.",
        "",
        f"## The drive alone (dq motor, {t_drive:g} s speed step, 0.1 s communication steps, 1 ms RK4 substeps)",
        "",
        "| FMU | wall [s] | real-time factor | speed-up |",
        "|---|---:|---:|---:|",
    ]
    for k in fmus:
        lines.append(f"| {k} | {al[k]:.3f} | {t_drive / al[k]:.3g} | {al['pythonfmu'] / al[k]:.1f} x |")
    lines += ["", f"Largest output difference: {d_alone:.2g} of the signal's range ({d_alone_col}).", ""]
    text = "\n".join(lines)
    print(text)
    out = a.out or (None if a.quick else str(ROOT / "benchmarks" / "fmu_speed.md"))
    if out:
        Path(out).write_text(text)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
