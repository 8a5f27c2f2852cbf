"""milltwin against the peer DEM codes on ``lab_ball_mill_305``, measured in one go on this machine.

Runs, one after the other and each in its own process: milltwin with one thread and with two threads,
LIGGGHTS (serial), LAMMPS (serial, GRANULAR package) and milldem, on the lab mill with the same contact
law (Hertz–Mindlin with tangential history, E = 1e8 Pa, nu = 0.28, e = 0.5, mu = 0.3), the same time
step (2.4e-5 s) and the same start positions (the shared nested 3D packing; LIGGGHTS regenerates the same
packing with its own ``gen_balls.py``, LAMMPS reads the shared CSV) and the same recipe (settle at rest,
drum at full speed, spin up, measure). milldem cannot take this case (its own soft-sphere model with
background damping, its own packing, a smooth drum and its own time step): it runs the same mill and
filling at its defaults and only its particle-steps per second are compared.

Modes:
  --mode speed (default): settle 0.3 s, spin up 0.25 and measure 0.25 revolutions (41,500 steps):
                          particle-steps per second, and the mean power over the short window.
  --mode full:            the peers' recipe (settle 0.3 s, spin up 2, measure 1 revolution): the power.

Writes ``benchmarks/dem_peers.md`` (or ``--out``) with absolute figures and ratios, and a JSON beside it.
The peer input decks and run scripts live in ``benchmarks/peers`` (see its README; ``MILLTWIN_PEERS``
points elsewhere). The report records the load average before and after the run.

    python benchmarks/dem_peers.py [--mode speed|full] [--only milltwin liggghts lammps milldem]
                                   [--repeats N] [--peer-repeats N] [--cpu] [--append]

With ``--repeats`` (milltwin) and ``--peer-repeats`` (LIGGGHTS) each code runs that many times, milltwin
(both thread counts) and LIGGGHTS taking turns round by round, and the run with the median loop time is
reported (the faster of the middle two for an even count), with the others' times beside it: on the
2-core VM one run of the same code varies by up to 20 % from run to run.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402
PEERS = Path(os.environ.get("MILLTWIN_PEERS", ROOT / "benchmarks" / "peers"))
DT = 2.4e-5
RPM = 42.99
MODES = {"speed": (0.3, 0.25, 0.25), "full": (0.3, 2.0, 1.0)}   # settle [s], spin-up, measured [rev]
CODES = ("milltwin", "liggghts", "lammps", "milldem")


# ------------------------------------------------------------------ milltwin (worker process)
def milltwin_worker(mode, threads, walls="polyline"):
    sys.path.insert(0, str(ROOT))
    import dataclasses

    import numba

    from milltwin.dem import MillCase, Simulation, simulate

    settle, spin, meas = MODES[mode]
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "lab_ball_mill_305.toml")
    num = dataclasses.replace(case.numerics, time_step_s=DT, settle_s=settle, spin_up_revolutions=spin,
                              spin_up_ramp_revolutions=0.0, measure_revolutions=meas)
    case = dataclasses.replace(case, numerics=num, wear=dataclasses.replace(case.wear, models=()), liner_walls=walls)
    numba.set_num_threads(threads)
    Simulation(case, threads=threads).run(20, case.speed_rad_s)     # load the compiled kernels
    c0 = time.process_time()
    r = simulate(case, threads=threads)
    cpu = time.process_time() - c0
    return {"cpu_s": cpu, "particle_steps_per_cpu_s": r.n_particles * r.steps / cpu,
            "code": f"milltwin ({threads} thread{'s' if threads > 1 else ''}"
                    f"{', the drum as a triangle mesh' if walls == 'mesh' else ''})", "particles": r.n_particles,
            "dt_s": r.dt_s, "steps": r.steps, "wall_s": r.wall_s, "particle_steps_per_s": r.particle_steps_per_s,
            "power_W": r.net_power_W, "power_se_W": r.net_power_se_W, "gravity_check_W": r.gravity_torque_power_W,
            "threads": threads}


def run_milltwin(mode, threads, walls="polyline"):
    out = subprocess.run([sys.executable, __file__, "--worker", "milltwin", "--mode", mode,
                          "--threads", str(threads), "--walls", walls], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ peers
def child_cpu_s():
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_liggghts_direct(mode, workdir):
    """LIGGGHTS alone, with the inputs run.sh makes (its generators, same arguments): the CPU time of the
    liggghts process itself is measured (getrusage of the child), so load on the machine costs it
    wall time but not CPU time; the power comes from the peers' postprocess.py."""
    settle, spin, meas = MODES[mode]
    here = PEERS / "liggghts"
    run = workdir / "liggghts_direct"
    (run / "post").mkdir(parents=True, exist_ok=True)
    subprocess.run(["python3", str(here / "gen_drum_stl.py"), "--h", "0.02", "--nz", "1", "-o", "drum.stl"], cwd=run,
                   check=True, capture_output=True)
    subprocess.run(["python3", str(here / "gen_balls.py"), "--d", "0.010", "--n", "4408", "--h", "0.02", "--periodic",
                    "1", "-o", "balls.data", "--csv", "balls_init.csv"], cwd=run, check=True, capture_output=True)
    args = ["liggghts", "-in", str(here / "in.ballmill"), "-log", "log.liggghts", "-echo", "log", "-var", "datafile",
            "balls.data", "-var", "stl", "drum.stl", "-var", "periodic", "1", "-var", "E", "1.0e8", "-var", "dt", str(DT),
            "-var", "skin", "0.002", "-var", "rpm", str(RPM), "-var", "t_settle", str(settle), "-var", "rev_spin",
            str(spin), "-var", "rev_meas", str(meas), "-var", "outdir", "post"]
    c0 = child_cpu_s()
    t0 = time.perf_counter()
    subprocess.run(args, cwd=run, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    cpu = child_cpu_s() - c0
    out = subprocess.run(["python3", str(here / "postprocess.py"), str(run), "drum.stl", f"{wall:.2f}", str(RPM), "1"],
                         capture_output=True, text=True, check=True, cwd=run).stdout
    n = int(re.search(r"particles: (\d+)", out).group(1))
    steps = int(re.search(r"steps: (\d+)", out).group(1))
    loop = float(re.search(r"LIGGGHTS loop time ([\d.]+)", out).group(1))
    m = re.search(r"mean power \(W\): ([-\d.]+) \+- ([\d.]+)", out)
    return {"code": "LIGGGHTS 3.8.0 (serial)", "particles": n, "dt_s": DT, "steps": steps, "wall_s": loop,
            "cpu_s": cpu, "particle_steps_per_s": n * steps / loop, "particle_steps_per_cpu_s": n * steps / cpu,
            "power_W": float(m.group(1)), "power_se_W": float(m.group(2))}


def run_liggghts(mode, workdir):
    settle, spin, meas = MODES[mode]
    env = dict(os.environ, RUNROOT=str(workdir / "liggghts"), KEEPROOT=str(workdir / "liggghts_keep"),
               REV_SPIN=str(spin), REV_MEAS=str(meas), T_SETTLE=str(settle), DT=str(DT), NP="1")
    out = subprocess.run(["bash", str(PEERS / "liggghts" / "run.sh")], capture_output=True, text=True, env=env,
                         check=True).stdout
    n = int(re.search(r"particles: (\d+)", out).group(1))
    steps = int(re.search(r"steps: (\d+)", out).group(1))
    wall = float(re.search(r"LIGGGHTS loop time ([\d.]+)", out).group(1))
    m = re.search(r"mean power \(W\): ([-\d.]+) \+- ([\d.]+)", out)
    load = re.search(r"load average during the run \(1 min[^)]*\): ([\d.-]+)", out)
    return {"code": "LIGGGHTS 3.8.0 (serial)", "particles": n, "dt_s": DT, "steps": steps, "wall_s": wall,
            "particle_steps_per_s": n * steps / wall, "power_W": float(m.group(1)), "power_se_W": float(m.group(2)),
            "note": f"load average {load.group(1)} during the run" if load else ""}


def run_lammps(mode, workdir):
    settle, spin, meas = MODES[mode]
    env = dict(os.environ, RUNDIR=str(workdir / "lammps"), DT=str(DT), NSPIN=str(spin), NMEAS=str(meas),
               TSETTLE=str(settle), MODEL="cal", LIFTERS="1", NP="1")
    out = subprocess.run(["bash", str(PEERS / "lammps" / "run.sh")], capture_output=True, text=True, env=env,
                         check=True).stdout
    kv = dict(line.split(None, 1) for line in out.splitlines() if line and not line.startswith("#") and " " in line)
    n = int(kv["particles"])
    steps = int(kv["steps"])
    loop = float(re.search(r"loop time ([\d.]+) s", out).group(1))
    return {"code": "LAMMPS 29Sep2021 (serial)", "particles": n, "dt_s": float(kv["timestep"]), "steps": steps,
            "wall_s": loop, "particle_steps_per_s": n * steps / loop, "power_W": float(kv["mean_power_W"]),
            "power_se_W": math.nan}


def milldem_worker(mode):
    import milldem

    settle, spin, meas = MODES[mode]
    cfg = milldem.MillConfig(diameter_m=0.305, phi_c=0.56, fill=0.35, ball_diameter_m=0.010, n_lifters=6,
                             lifter_height_m=0.020, length_m=0.150)
    sim = milldem.MillDEM3D(cfg)
    sim.settle(0.1)                           # its own settling routine (compiles the kernel on the way)
    nsteps = int(round((settle + (spin + meas) * 60.0 / RPM) / DT))   # as many steps as the others
    t = time.perf_counter()
    for _ in range(nsteps):
        sim.step()
    wall = time.perf_counter() - t
    return {"code": f"milldem {getattr(milldem, '__version__', '?')} (MillDEM3D)", "particles": sim.n,
            "dt_s": sim.dt, "steps": nsteps, "wall_s": wall, "particle_steps_per_s": sim.n * nsteps / wall,
            "power_W": math.nan, "power_se_W": math.nan,
            "note": "own contact model, packing, smooth drum and time step; settled 0.1 s, then rotating steps timed; speed only"}


def run_milldem(mode):
    out = subprocess.run([sys.executable, __file__, "--worker", "milldem", "--mode", mode], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def median_run(runs):
    """The run with the median loop time (the lower middle of an even count), with all loop times noted."""
    runs = sorted(runs, key=lambda r: r["wall_s"])
    r = dict(runs[(len(runs) - 1) // 2])
    if len(runs) > 1:
        r["runs_wall_s"] = [x["wall_s"] for x in runs]
        times = " / ".join(f"{x['wall_s']:.1f}" for x in runs)
        r["note"] = "; ".join(x for x in (r.get("note", ""), f"median of {len(runs)} runs: {times} s") if x)
    return r


# ------------------------------------------------------------------ report
def write_report(rows, mode, path, started, load0, load1):
    peers = [r for r in rows if r["code"].startswith(("LIGGGHTS", "LAMMPS"))]
    fastest = max(peers, key=lambda r: r["particle_steps_per_s"]) if peers else None
    one = next((r for r in rows if r["code"] == "milltwin (1 thread)"), None)
    two = next((r for r in rows if r["code"] == "milltwin (2 threads)"), None)
    md = next((r for r in rows if r["code"].startswith("milldem")), None)
    settle, spin, meas = MODES[mode]
    lines = [f"# milltwin against the peer codes — `benchmarks/dem_peers.py --mode {mode}`", "",
             f"Measured {started} UTC on {machine.description()}, one code at a time, each in its own process; "
             f"load average before {load0}, after {load1}. `lab_ball_mill_305` (4408 balls), Hertz–Mindlin with "
             f"tangential history, dt = {DT:g} s, shared 3D start; settle {settle} s at rest, then the drum at full "
             f"speed for {spin} revolutions of spin-up and {meas} measured. Particle-steps per second over the "
             "whole run (settle included), each code's own loop time (set-up and compilation excluded).", "",
             "| code | particles | dt [s] | steps | loop wall [s] | particle-steps/s (wall) | CPU [s] | "
             "particle-steps per CPU second | mean net power [W] | ratio milltwin 1 thread / this (wall) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = "—" if not math.isfinite(r["power_W"]) else (
            f"{r['power_W']:.2f}" + (f" ± {r['power_se_W']:.2f}" if math.isfinite(r.get("power_se_W", math.nan)) else ""))
        ratio = one["particle_steps_per_s"] / r["particle_steps_per_s"] if one else math.nan
        note = f" ({r['note']})" if r.get("note") else ""
        cpu = (f"{r['cpu_s']:.1f} | {r['particle_steps_per_cpu_s']:.3g}" if r.get("cpu_s") else "— | —")
        lines.append(f"| {r['code']}{note} | {r['particles']} | {r['dt_s']:.3g} | {r['steps']} | {r['wall_s']:.1f} | "
                     f"{r['particle_steps_per_s']:.3g} | {cpu} | {p} | {ratio:.2f} |")
    lines.append("")
    goals = []
    if one and fastest:
        goals.append(f"- one core: milltwin {one['particle_steps_per_s']:.3g} particle-steps/s = "
                     f"**{one['particle_steps_per_s'] / fastest['particle_steps_per_s']:.2f} ×** the faster peer "
                     f"({fastest['code']}, {fastest['particle_steps_per_s']:.3g}); goal ≥ 2.5 ×.")
    lig = next((r for r in rows if r["code"].startswith("LIGGGHTS") and r.get("cpu_s")), None)
    if one and one.get("cpu_s") and lig:
        goals.append(f"- one core, CPU time (insensitive to the machine's load): milltwin "
                     f"{one['particle_steps_per_cpu_s']:.3g} against LIGGGHTS {lig['particle_steps_per_cpu_s']:.3g} "
                     f"particle-steps per CPU second = **{one['particle_steps_per_cpu_s'] / lig['particle_steps_per_cpu_s']:.2f} ×**.")
    if one and md:
        goals.append(f"- against milldem: **{one['particle_steps_per_s'] / md['particle_steps_per_s']:.1f} ×** "
                     "(goal ≥ 20 ×).")
    if one and two:
        goals.append(f"- two threads: **{two['particle_steps_per_s'] / one['particle_steps_per_s']:.2f} ×** one "
                     "thread (goal ≥ 1.8 ×).")
    if one and peers:
        for r in peers:
            if math.isfinite(r["power_W"]):
                goals.append(f"- power: milltwin {one['power_W']:.2f} W against {r['code']} {r['power_W']:.2f} W "
                             f"({100 * (one['power_W'] / r['power_W'] - 1):+.1f} %; goal within 3 %).")
    lines += goals
    path.write_text("\n".join(lines) + "\n")
    path.with_suffix(".json").write_text(json.dumps({"mode": mode, "started_utc": started, "load_before": load0,
                                                     "load_after": load1, "rows": rows}, indent=1))
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=sorted(MODES), default="speed")
    ap.add_argument("--only", nargs="+", choices=CODES, default=list(CODES))
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=1, help="runs of milltwin per thread count (median reported)")
    ap.add_argument("--peer-repeats", type=int, default=1, help="runs of LIGGGHTS (median reported)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--workdir", type=Path, default=ROOT / "out" / "dem_peers")
    ap.add_argument("--cpu", action="store_true",
                    help="also measure CPU time of LIGGGHTS alone (run without run.sh) and of milltwin")
    ap.add_argument("--append", action="store_true",
                    help="keep the rows of the last run's JSON for the codes not run now (one table, two runs)")
    ap.add_argument("--walls", choices=("polyline", "mesh", "both"), default="polyline",
                    help="milltwin's drum: the 2D liner (polyline), the same drum as a triangle mesh (as "
                         "LIGGGHTS reads its STL), or both")
    ap.add_argument("--worker", choices=("milltwin", "milldem"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker == "milltwin":
        print(json.dumps(milltwin_worker(a.mode, a.threads[0], a.walls)))
        return
    if a.worker == "milldem":
        print(json.dumps(milldem_worker(a.mode)))
        return
    out = a.out or ROOT / "benchmarks" / ("dem_peers.md" if a.mode == "speed" else "dem_peers_full.md")
    a.workdir.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    load0 = machine.load_average()
    rows = []
    # milltwin and LIGGGHTS (the faster peer) take turns, round by round, so that a slow spell of the
    # machine falls on both; LAMMPS runs once (it is the slower peer by far)
    walls = ["polyline", "mesh"] if a.walls == "both" else [a.walls]
    mt = {(t, w): [] for t in a.threads for w in walls}
    lig = []
    for rnd in range(max(a.repeats if "milltwin" in a.only else 0, a.peer_repeats if "liggghts" in a.only else 0)):
        if "milltwin" in a.only and rnd < a.repeats:
            for t, w in mt:
                mt[t, w].append(run_milltwin(a.mode, t, w))
                print(mt[t, w][-1], flush=True)
        if "liggghts" in a.only and rnd < a.peer_repeats:
            lig.append(run_liggghts_direct(a.mode, a.workdir) if a.cpu else run_liggghts(a.mode, a.workdir))
            print(lig[-1], flush=True)
    if "milltwin" in a.only:
        rows += [median_run(v) for v in mt.values()]
    if "liggghts" in a.only:
        rows.append(median_run(lig))
    # the slower peers run once, and only where they are installed: a missing one is named, not fatal, so the
    # rounds above are not lost
    for code, run in (("lammps", lambda: run_lammps(a.mode, a.workdir)), ("milldem", lambda: run_milldem(a.mode))):
        if code in a.only:
            try:
                rows.append(run())
                print(rows[-1], flush=True)
            except (subprocess.CalledProcessError, FileNotFoundError) as e:
                print(f"{code} not run ({e}); its row is left out", file=sys.stderr, flush=True)
    if a.append and out.with_suffix(".json").exists():
        prev = json.loads(out.with_suffix(".json").read_text())
        now = {r["code"] for r in rows}
        rows = [r for r in prev["rows"] if r["code"] not in now] + rows
        started = f"{prev['started_utc']} and {started}"
        load0 = f"{prev['load_before']} / {load0}"
    order = lambda r: (not r["code"].startswith("milltwin"), r["code"])
    write_report(sorted(rows, key=order), a.mode, out, started, load0, machine.load_average())


if __name__ == "__main__":
    main()
