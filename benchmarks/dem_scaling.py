"""Throughput as the problem grows, and memory per particle at 1e5.

The polydisperse SAG-type slice of ``benchmarks/dem_coarse_grain.py`` (1.0 m drum, 12 lifters, 30 mm
balls and 20-40 mm ore, linear law) at about 1e3, 1e4 and 1e5 particles, with the same charge per metre
of slice. The smallest slice settles for ``--settle-s`` with the drum at rest and turns for ``--spin-s``;
each size is then that charge repeated along the (periodic) axis, so every size starts from the same
settled, turning charge and has the same contacts per particle: the cost per particle-step then
measures the engine, not a charge still falling (a 1e5 charge settled for a quarter of a second, as
this script did before 2026-12-17, had a fifth of its contacts and rebuilt its list every 10 steps).
Each size turns for ``--warm-steps`` more steps (the copies drift apart, the list and the liner
contacts refill), then ``--steps`` steps are timed (one thread). Memory: every NumPy array the
Simulation holds after the timed steps (state, neighbour lists with their history in both buffers,
liner-contact slots, per-thread buffers, cell lists), divided by the number of particles.

    python benchmarks/dem_scaling.py [--sizes 1000 10000 100000] [--settle-s 1.0] [--spin-s 1.0]
                                     [--warm-steps 200] [--steps 500] [--repeats 3]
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
import _machine as machine  # noqa: E402

from milltwin.dem import _kernels as K  # noqa: E402
from milltwin.dem import Simulation  # noqa: E402
from dem_coarse_grain import sag_slice  # noqa: E402


def sized(n_target):
    base = sag_slice()
    f = n_target / base.n_particles
    charge = [replace(c, count=max(1, int(round(c.count * f)))) for c in base.charge]
    L = base.slice_length_m * f
    return replace(base, name=f"{base.name}_{n_target}", slice_length_m=L, full_length_m=L, charge=charge)


def repeated(sim, copies, threads=1):
    """A Simulation of ``copies`` end-to-end copies of ``sim``'s slice, in its state (positions,
    velocities, spins, drum angle); the contact history starts empty."""
    case = sim.case
    L = case.slice_length_m
    big = replace(case, name=f"{case.name}_x{copies}", slice_length_m=L * copies, full_length_m=L * copies,
                  charge=[replace(c, count=c.count * copies) for c in case.charge])
    shift = np.repeat(np.arange(copies) * L, sim.n)
    pos = np.tile(sim.pos, (copies, 1))
    pos[:, 2] += shift
    out = Simulation(big, positions_m=pos, diameters_m=np.tile(2.0 * sim.radius, copies),
                     classes=np.tile(sim.classes, copies), velocities_m_s=np.tile(sim.vel, (copies, 1)),
                     threads=threads)
    out.omg[:] = np.tile(sim.omg, (copies, 1))
    out.state[K.S_ANGLE] = sim.state[K.S_ANGLE]
    out.initial_forces(case.speed_rad_s)
    return out


def array_bytes(sim):
    return {k: v.nbytes for k, v in vars(sim).items() if isinstance(v, np.ndarray)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--settle-s", type=float, default=1.0)
    ap.add_argument("--spin-s", type=float, default=1.0)
    ap.add_argument("--warm-steps", type=int, default=200)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of --steps each; the median is reported")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "dem_scaling.md")
    a = ap.parse_args(argv)
    load0 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    rows = []
    n0 = min(a.sizes)
    base = Simulation(sized(n0), threads=1)
    base.run(int(round(a.settle_s / base.dt)), 0.0)
    base.run(int(round(a.spin_s / base.dt)), base.case.speed_rad_s)
    for n in a.sizes:
        sim = repeated(base, max(1, int(round(n / base.n))))
        case = sim.case
        sim.run(a.warm_steps, case.speed_rad_s)
        builds0 = sim.state[K.S_REBUILDS]
        walls, cpus, smps = [], [], []
        for _r in range(a.repeats):
            t = time.perf_counter()
            c0 = time.process_time()
            smps.append(sim.run(a.steps, case.speed_rad_s, case.numerics.sample_every_steps))
            walls.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c0)
        wall, cpu = float(np.median(walls)), float(np.median(cpus))
        smp = np.concatenate(smps)
        b = array_bytes(sim)
        pairs = int(sim.nb_start[-1])
        rows.append({"target": n, "particles": sim.n, "slice_m": case.slice_length_m, "dt_s": sim.dt,
                     "steps": a.steps, "wall_s": wall, "cpu_s": cpu, "particle_steps_per_s": sim.n * a.steps / cpu,
                     "ns_per_particle_step": 1e9 * cpu / (sim.n * a.steps), "pairs_per_particle": pairs / sim.n,
                     "contacts_per_particle": float(np.mean(smp[:, 5] + smp[:, 6])) / sim.n,
                     "steps_per_list_build": a.steps * a.repeats / max(1.0, sim.state[K.S_REBUILDS] - builds0),
                     "cpu_s_runs": cpus,
                     "list_capacity_per_particle": sim.nb_j.size / sim.n, "bytes_per_particle": sum(b.values()) / sim.n,
                     "largest": sorted(((k, v / sim.n) for k, v in b.items()), key=lambda kv: -kv[1])[:6]})
        print(rows[-1], flush=True)
    load1 = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    ref = rows[0]["ns_per_particle_step"]
    lines = ["# Throughput against size, memory per particle — `benchmarks/dem_scaling.py`", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, {machine.description()}, one thread, load average "
             f"{load0} before, {load1} after. Polydisperse SAG-type slice (30 mm balls + 20-40 mm ore, 1.0 m drum), "
             f"the {base.n}-particle slice settled {a.settle_s} s at rest and turned {a.spin_s} s, then repeated along the axis; "
             f"each size turned {a.warm_steps} steps more, then {a.repeats} timed runs of {a.steps} steps (median); cost from the "
             "process's CPU time (one thread: independent of the machine's load).", "",
             "| particles | slice [m] | ns per particle-step (CPU) | cost / smallest | particle-steps per CPU second "
             "| contacts per particle | list pairs per particle | steps per list build "
             "| list capacity per particle | bytes per particle |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['particles']} | {r['slice_m']:.3g} | {r['ns_per_particle_step']:.0f} | "
                     f"{r['ns_per_particle_step'] / ref:.2f} | {r['particle_steps_per_s']:.3g} | {r['contacts_per_particle']:.2f} | "
                     f"{r['pairs_per_particle']:.2f} | {r['steps_per_list_build']:.0f} | "
                     f"{r['list_capacity_per_particle']:.2f} | {r['bytes_per_particle']:.0f} |")
    big = rows[-1]
    lines += ["", f"Largest arrays at {big['particles']} particles (bytes per particle): " +
              ", ".join(f"`{k}` {v:.0f}" for k, v in big["largest"]) + "."]
    a.out.write_text("\n".join(lines) + "\n")
    a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
