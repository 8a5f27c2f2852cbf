"""Sweep points on the threads of one dask worker: do they run in parallel?

    python benchmarks/sweep_threads.py [--points 4] [--block-revolutions 0.5] [--out benchmarks/sweep_threads.md]

The DEM kernels release the GIL (``nogil``), so a dask worker with several threads runs several sweep
points at once (each point on one numba thread). This runs the same points of a small sweep (the test mill
of ``tests/dem/data``: 2 speeds x 2 fillings x its 2 campaign liner states) through an in-process
``dask.distributed.LocalCluster`` with one worker of 1 thread and of 2 threads, after one point has compiled
the kernels, and reports the wall time of each, the speed-up and whether the points' values are identical.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

DATA = ROOT / "tests" / "dem" / "data"
SWEEP = (DATA / "small.sweep.toml.in").read_text()      # the test sweep's file (2 x 2 x campaign states)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4, help="points per run (default 4)")
    ap.add_argument("--block-revolutions", type=float, default=0.5, help="measured revolutions per block (default 0.5)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="worker threads to compare (default 1 2)")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved runs of each thread count (median; default 2)")
    ap.add_argument("--out", default=None, help="Markdown report (default: print only)")
    a = ap.parse_args(argv)
    import distributed

    from milltwin.dem.sweep import Checkpoint, SweepSpec, evaluate_point, run_points

    work = Path(tempfile.mkdtemp(prefix="sweep_threads_"))
    f = work / "threads.sweep.toml"
    text = SWEEP.format(case=DATA / "small_mill.toml", campaign=DATA / "small_campaign")
    assert "block_revolutions = 0.1" in text
    f.write_text(text.replace("block_revolutions = 0.1", f"block_revolutions = {a.block_revolutions!r}"))
    spec = SweepSpec.from_toml(f)
    pts = spec.grid_points()[:a.points]
    load0 = machine.load_average()
    t0 = time.perf_counter()
    evaluate_point(spec, pts[0])                      # compiles (or loads) the kernels
    t_first = time.perf_counter() - t0
    walls, values = {nt: [] for nt in a.threads}, {}
    for r in range(a.repeats):
        for nt in a.threads:
            with distributed.LocalCluster(n_workers=1, threads_per_worker=nt, processes=False,
                                          dashboard_address=None) as cluster:
                t0 = time.perf_counter()
                recs = run_points(spec, pts, Checkpoint(work / f"ck{nt}_{r}", spec.hash()),
                                  scheduler=cluster.scheduler_address)
                walls[nt].append(time.perf_counter() - t0)
            values[nt] = [recs[p]["values"] for p in pts]
            print(f"1 worker x {nt} thread(s): {len(pts)} points in {walls[nt][-1]:.1f} s", flush=True)
    import statistics

    walls = {nt: statistics.median(w) for nt, w in walls.items()}
    base = a.threads[0]
    same = all(values[nt] == values[base] for nt in a.threads)
    lines = [f"# Sweep points on the threads of one dask worker, {date.today().isoformat()}", "",
             f"Machine: {machine.description()}; load average {load0} at the start, {machine.load_average()} at the end.",
             f"`python benchmarks/sweep_threads.py --points {a.points} --block-revolutions {a.block_revolutions:g} "
             f"--repeats {a.repeats}` (medians of interleaved runs): "
             f"{len(pts)} points of the test mill (tests/dem/data/small_mill.toml, {spec.base_case.n_particles} balls at "
             f"its own filling), 2 blocks of {a.block_revolutions:g} revolutions each; the first point ({t_first:.1f} s, "
             f"kernels compiled or loaded) not counted.", "",
             "| worker threads | wall [s] | speed-up |", "|---:|---:|---:|"]
    for nt in a.threads:
        lines.append(f"| {nt} | {walls[nt]:.1f} | {walls[base] / walls[nt]:.2f} x |")
    lines += ["", f"Values of every point identical across thread counts: {'yes' if same else 'NO'}.", ""]
    text = "\n".join(lines)
    print(text)
    if a.out:
        Path(a.out).write_text(text)
        print(f"wrote {a.out}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
