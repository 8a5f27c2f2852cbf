"""Threads against one core: particle-steps per second of the lab mill (shared start, drum turning),
interleaved repeats, medians.

    python benchmarks/dem_threads.py [--threads 1 2] [--steps 6000] [--repeats 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from milltwin.dem import MillCase, Simulation  # noqa: E402


def rate(case, threads, steps):
    import numba

    numba.set_num_threads(threads)
    sim = Simulation(case, threads=threads)
    sim.run(2000, case.speed_rad_s)                    # compile, and let the start pack a little
    t = time.perf_counter()
    sim.run(steps, case.speed_rad_s, case.numerics.sample_every_steps)
    return sim.n * steps / (time.perf_counter() - t)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--case", default="lab_ball_mill_305")
    a = ap.parse_args(argv)
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / f"{a.case}.toml")
    res = {t: [] for t in a.threads}
    for _ in range(a.repeats):
        for t in a.threads:
            res[t].append(rate(case, t, a.steps))
    base = statistics.median(res[a.threads[0]])
    for t in a.threads:
        m = statistics.median(res[t])
        print(f"threads {t}: {m:.3g} particle-steps/s (median of {a.repeats}), {m / base:.2f} x threads {a.threads[0]}")


if __name__ == "__main__":
    main()
