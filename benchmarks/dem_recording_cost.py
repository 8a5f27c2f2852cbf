"""Cost of recording wear (Archard + Finnie + shear-impact) and collision spectra, as a ratio to the same
run without them: lab mill geometry, interleaved repeats, median wall times.

    python benchmarks/dem_recording_cost.py [--repeats 3] [--revolutions 0.5]

Writes benchmarks/dem_recording_cost.md.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase, Simulation  # noqa: E402
from milltwin.dem.case import SpectraSettings, WearSettings  # noqa: E402


def timed(case, n_steps):
    sim = Simulation(case)
    sim.run(200, 0.0)                                  # compile / warm
    sim.spec_par[3] = 1.0 if case.spectra.record else 0.0
    t = time.perf_counter()
    sim.run(n_steps, case.speed_rad_s, case.numerics.sample_every_steps)
    return time.perf_counter() - t, sim.n * n_steps


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--revolutions", type=float, default=0.5)
    a = ap.parse_args(argv)
    base = MillCase.from_toml(ROOT / "scenarios" / "cases" / "lab_ball_mill_305.toml")
    base = replace(base, wear=WearSettings())
    full = replace(base, wear=WearSettings(models=("archard", "finnie", "shear_impact"), archard_k_m3_per_J=3e-6,
                                           liner_hardness_HV=500.0), spectra=SpectraSettings(record=True))
    n = int(a.revolutions * 60.0 / base.speed_rpm / 2.4e-5)
    t_off, t_on = [], []
    load0 = machine.load_average()
    for _ in range(a.repeats):
        t_off.append(timed(base, n)[0])
        t_on.append(timed(full, n)[0])
    off, on = statistics.median(t_off), statistics.median(t_on)
    ps = base.n_particles * n
    text = (f"# Cost of recording wear and spectra\n\nMeasured {time.strftime('%Y-%m-%d')}, lab_ball_mill_305 "
            f"from the shared start (not settled), {n} steps, {a.repeats} interleaved repeats, medians; one core of "
            f"{machine.description()}, load average {load0} before, {machine.load_average()} after.\n\n| recording | wall [s] | particle-steps/s | ratio |\n|---|---|---|---|\n"
            f"| none | {off:.2f} | {ps / off:.3g} | 1.00 |\n| wear (3 models) + spectra | {on:.2f} | {ps / on:.3g} | "
            f"{on / off:.3f} |\n")
    (ROOT / "benchmarks" / "dem_recording_cost.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
