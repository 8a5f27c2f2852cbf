"""Memory per particle of a DEM simulation, including contact history, at about 1e5 particles.

Counts the bytes of every NumPy array the Simulation holds (particle state, neighbour lists with their
tangential/energy history in both buffers, liner contact slots, per-thread buffers, cell lists) after the
charge has settled, and divides by the number of particles.

    python benchmarks/dem_memory.py [--particles 100000] [--threads 1]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from milltwin.dem import MillCase, Simulation  # noqa: E402


def case_with(n_target):
    # a polydisperse ball slice of the lab-mill geometry scaled up: 8-12 mm balls, 35 % filling
    import math

    d = {
        "name": "memory", "mill": {"inside_diameter_m": 1.0, "slice_length_m": 0.3, "full_length_m": 0.3},
        "speed": {"fraction_critical": 0.7},
        "liner": {"material": "steel", "lifters": {"count": 12, "height_m": 0.03, "base_width_m": 0.03, "top_width_m": 0.03}},
        "charge": [{"name": "b", "kind": "ball", "material": "steel", "diameter_min_m": 0.008,
                    "diameter_max_m": 0.012, "count": n_target}],
        "materials": {"steel": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": 1e8, "poisson_ratio": 0.28}},
        "contact": {"pair": [{"materials": ["steel", "steel"], "restitution": 0.5, "sliding_friction": 0.3}]},
    }
    # slice long enough to hold the balls at 35 % filling
    v = math.pi / 6 * 0.01 ** 3
    area = math.pi * 0.5 ** 2
    d["mill"]["slice_length_m"] = d["mill"]["full_length_m"] = round(n_target * v / 0.6 / 0.35 / area, 3)
    return MillCase.from_dict(d)


def array_bytes(obj):
    return {k: v.nbytes for k, v in vars(obj).items() if isinstance(v, np.ndarray)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--settle-steps", type=int, default=3000)
    a = ap.parse_args(argv)
    case = case_with(a.particles)
    sim = Simulation(case, threads=a.threads)
    sim.run(a.settle_steps, 0.0)
    sim.run(1000, case.speed_rad_s)
    b = array_bytes(sim)
    n = sim.n
    total = sum(b.values())
    pairs = int(sim.nb_start[-1])
    top = sorted(b.items(), key=lambda kv: -kv[1])[:8]
    print(f"{n} particles, {pairs} list pairs ({pairs / n:.1f} per particle), list capacity {sim.nb_j.size}")
    print(f"total {total / 1e6:.1f} MB = {total / n:.0f} bytes per particle (threads {a.threads})")
    for k, v in top:
        print(f"  {k:16s} {v / n:7.0f} B/particle")


if __name__ == "__main__":
    main()
