"""Throughput as the problem grows, and memory per particle at 1e5 (issue 4).

The polydisperse SAG-type slice of ``benchmarks/dem_coarse_grain.py`` (1.0 m drum, 12 lifters, 30 mm
balls and 20-40 mm ore, linear law) with its slice length scaled so that it holds about 1e3, 1e4 and
1e5 particles (the same charge per metre of slice). Each size settles for ``--settle-s`` with the drum at
rest and then turns at speed; timed: ``--steps`` steps with the drum turning (one thread). Cost per
particle-step is reported against the smallest case. Memory: every NumPy array the Simulation holds
after the timed steps (state, neighbour lists with their history in both buffers, liner-contact slots,
per-thread buffers, cell lists), divided by the number of particles.

    python benchmarks/dem_scaling.py [--sizes 1000 10000 100000] [--settle-s 0.25] [--steps 300]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from dem import Simulation  # noqa: E402
from dem_coarse_grain import sag_slice  # noqa: E402


def sized(n_target):
    base = sag_slice()
    f = n_target / base.n_particles
    charge = [replace(c, count=max(1, int(round(c.count * f)))) for c in base.charge]
    L = base.slice_length_m * f
    return replace(base, name=f"{base.name}_{n_target}", slice_length_m=L, full_length_m=L, charge=charge)


def array_bytes(sim):
    return {k: v.nbytes for k, v in vars(sim).items() if isinstance(v, np.ndarray)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--settle-s", type=float, default=0.25)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "dem_scaling.md")
    a = ap.parse_args(argv)
    load0 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    rows = []
    for n in a.sizes:
        case = sized(n)
        sim = Simulation(case, threads=1)
        sim.run(int(round(a.settle_s / sim.dt)), 0.0)
        sim.run(50, case.speed_rad_s)
        t = time.perf_counter()
        c0 = time.process_time()
        sim.run(a.steps, case.speed_rad_s, case.numerics.sample_every_steps)
        wall = time.perf_counter() - t
        cpu = time.process_time() - c0
        b = array_bytes(sim)
        pairs = int(sim.nb_start[-1])
        rows.append({"target": n, "particles": sim.n, "slice_m": case.slice_length_m, "dt_s": sim.dt,
                     "steps": a.steps, "wall_s": wall, "cpu_s": cpu, "particle_steps_per_s": sim.n * a.steps / cpu,
                     "ns_per_particle_step": 1e9 * cpu / (sim.n * a.steps), "pairs_per_particle": pairs / sim.n,
                     "list_capacity_per_particle": sim.nb_j.size / sim.n, "bytes_per_particle": sum(b.values()) / sim.n,
                     "largest": sorted(((k, v / sim.n) for k, v in b.items()), key=lambda kv: -kv[1])[:6]})
        print(rows[-1], flush=True)
    load1 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    ref = rows[0]["ns_per_particle_step"]
    lines = ["# Throughput against size, memory per particle — `benchmarks/dem_scaling.py`", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, 2-core VM, one thread, load average "
             f"{load0} before, {load1} after. Polydisperse SAG-type slice (30 mm balls + 20-40 mm ore, 1.0 m drum), "
             f"settled {a.settle_s} s at rest, then {a.steps} timed steps with the drum turning; cost from the "
             "process's CPU time (one thread: independent of other work on the machine).", "",
             "| particles | slice [m] | ns per particle-step (CPU) | cost / smallest | particle-steps per CPU second | list pairs per particle "
             "| list capacity per particle | bytes per particle |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['particles']} | {r['slice_m']:.3g} | {r['ns_per_particle_step']:.0f} | "
                     f"{r['ns_per_particle_step'] / ref:.2f} | {r['particle_steps_per_s']:.3g} | {r['pairs_per_particle']:.2f} | "
                     f"{r['list_capacity_per_particle']:.2f} | {r['bytes_per_particle']:.0f} |")
    big = rows[-1]
    lines += ["", f"Largest arrays at {big['particles']} particles (bytes per particle): " +
              ", ".join(f"`{k}` {v:.0f}" for k, v in big["largest"]) + "."]
    a.out.write_text("\n".join(lines) + "\n")
    a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
