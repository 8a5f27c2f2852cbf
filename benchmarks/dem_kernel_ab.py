"""A/B of the DEM kernels of two revisions in one process, in turns: is a kernel change faster, and by how much.

On a shared 2-core VM one run of the same code varies by up to 20 % from run to run, and the noise comes in
stretches of seconds to minutes, so two runs one after the other disagree by more than most kernel changes
gain. Here both revisions step the same case in the same process, taking turns of ``--turn-steps`` steps
(A B, B A, A B, ...), each turn timed in CPU seconds: a slow stretch of the machine slows both sides of a pair
alike, and the median of the per-pair ratios is the speed-up. The best turn of each side (the quietest
moment) gives a second estimate. The positions at the end are hashed: a change that should not alter the
trajectory must give the same hash.

``dem/`` of each revision is copied into a temporary package (``milltwin_ab_a``, ``milltwin_ab_b``) with its
own numba cache, so the first call compiles both (a minute or two each); everything outside ``dem/`` comes
from the installed milltwin.

    python benchmarks/dem_kernel_ab.py --base HEAD~1 [--new WORKTREE|REV] [--case PATH] [--turns 30]
                                       [--turn-steps 1000] [--warm-steps 12000] [--threads 1] [--json PATH]
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import io
import json
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402
from dem_peers import DT  # noqa: E402  (the peer comparison's time step)

DEFAULT_CASE = ROOT / "scenarios" / "cases" / "lab_ball_mill_305.toml"


def export_dem(rev: str, dest: Path, name: str) -> Path:
    """``dem/`` of git revision ``rev`` (or of the working tree for ``WORKTREE``) as package ``name``."""
    pkg = dest / name
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    if rev == "WORKTREE":
        shutil.copytree(ROOT / "dem", pkg / "dem", ignore=shutil.ignore_patterns("__pycache__"))
    else:
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "dem"], capture_output=True, check=True).stdout
        with tarfile.open(fileobj=io.BytesIO(tar)) as t:
            t.extractall(pkg, filter="data")
    return pkg


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision A")
    ap.add_argument("--new", default="WORKTREE", help="git revision B (default: the working tree)")
    ap.add_argument("--case", type=Path, default=DEFAULT_CASE)
    ap.add_argument("--turns", type=int, default=30)
    ap.add_argument("--turn-steps", type=int, default=1000)
    ap.add_argument("--warm-steps", type=int, default=12000, help="steps before timing (the charge turning)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)

    import numba
    import numpy as np

    numba.set_num_threads(a.threads)
    tmp = Path(tempfile.mkdtemp(prefix="dem_ab_"))
    sys.path.insert(0, str(tmp))
    sides = {}
    load0 = machine.load_average()
    # both sides are exported before either compiles, so the working tree may change once this has started
    for key, rev in (("a", a.base), ("b", a.new)):
        export_dem(rev, tmp, f"milltwin_ab_{key}")
    for key, rev in (("a", a.base), ("b", a.new)):
        name = f"milltwin_ab_{key}"
        sim_mod = importlib.import_module(f"{name}.dem.simulation")
        case_mod = importlib.import_module(f"{name}.dem.case")
        assert Path(sim_mod.K.__file__).is_relative_to(tmp), sim_mod.K.__file__
        case = case_mod.MillCase.from_toml(a.case)
        case = dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, time_step_s=DT),
                                   wear=dataclasses.replace(case.wear, models=()))
        t0 = time.perf_counter()
        sim = sim_mod.Simulation(case, threads=a.threads)
        sim.run(a.warm_steps, case.speed_rad_s)
        print(f"{key} = {rev}: compiled and warmed in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        sides[key] = (sim, case.speed_rad_s)
    cpu = {"a": [], "b": []}
    for k in range(a.turns):
        for key in (("a", "b") if k % 2 == 0 else ("b", "a")):
            sim, w = sides[key]
            c0 = time.process_time()
            sim.run(a.turn_steps, w)
            cpu[key].append(time.process_time() - c0)
    n = sides["a"][0].n
    ratios = [ta / tb for ta, tb in zip(cpu["a"], cpu["b"])]
    rate = {k: n * a.turn_steps / statistics.median(v) for k, v in cpu.items()}
    best = {k: n * a.turn_steps / min(v) for k, v in cpu.items()}
    digest = {k: hashlib.sha1(np.ascontiguousarray(s.pos).tobytes()).hexdigest()[:16] for k, (s, _) in sides.items()}
    out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine.description(),
           "load_before": load0, "load_after": machine.load_average(), "case": a.case.name, "particles": n,
           "threads": a.threads, "base": a.base, "new": a.new, "turns": a.turns, "turn_steps": a.turn_steps,
           "cpu_s": cpu, "speedup_median_pair_ratio": statistics.median(ratios),
           "speedup_best_turns": min(cpu["a"]) / min(cpu["b"]),
           "particle_steps_per_cpu_s": {"a_median": rate["a"], "b_median": rate["b"], "a_best": best["a"],
                                        "b_best": best["b"]},
           "positions_hash": digest, "same_trajectory": digest["a"] == digest["b"]}
    print(f"{a.case.name}, {n} particles, {a.threads} thread(s), {a.turns} turns of {a.turn_steps} steps; "
          f"{machine.description()}, load {load0} -> {out['load_after']}")
    print(f"  A {a.base}: {rate['a']:.3g} particle-steps per CPU second (median turn), best {best['a']:.3g}")
    print(f"  B {a.new}: {rate['b']:.3g}, best {best['b']:.3g}")
    print(f"  speed-up B / A: median of the pair ratios {out['speedup_median_pair_ratio']:.3f}, "
          f"of the best turns {out['speedup_best_turns']:.3f}; same trajectory: {out['same_trajectory']}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
