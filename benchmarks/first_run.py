"""The wait before a first result: the small DEM case run right after ``pip install .``, with empty numba
caches (every kernel compiled), and once compiled; where the compile time goes (results: first_run.md).

Each run is a fresh interpreter: ``milltwin dem run tests/dem/data/small_mill.toml`` (375 balls), timed from
the start of the process to its end, from a scratch folder (so that an installed package is the one run).
"as installed": numba's own cache beside the package's sources, which for a package installed by
``pip install .`` holds the kernels compiled into the wheel (setup.py); the first such run is the one a user
waits for. "empty cache": a fresh ``NUMBA_CACHE_DIR`` (every kernel compiled), then "warm": the same
``NUMBA_CACHE_DIR`` again. One more empty-cache run records numba's compile events (``numba.core.event``,
"numba:compile") and sums them per function: a function's time includes the functions it compiled inside
it, so the rows overlap.

    python benchmarks/first_run.py [--python VENV/bin/python] [--repeats 2] [--threads 1] [--case CASE.toml]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

CASE = ROOT / "tests" / "dem" / "data" / "small_mill.toml"

PROFILE = r"""
import collections, json, sys
from numba.core import event
from milltwin.dem import MillCase
from milltwin.dem.simulation import simulate
with event.install_recorder("numba:compile") as rec:
    simulate(MillCase.from_toml(sys.argv[1]))
starts, tot = {}, collections.Counter()
for ts, ev in rec.buffer:
    d = ev.data or {}
    disp = d.get("dispatcher")
    key = (id(disp), str(d.get("args")))
    if ev.is_start:
        starts[key] = ts
    elif disp is not None:
        tot[disp.py_func.__module__.rsplit(".", 1)[-1] + "." + disp.py_func.__qualname__] += ts - starts.pop(key, ts)
print(json.dumps(tot.most_common(12)))
"""


def _run(cmd, cache_dir, threads, cwd):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    t = time.perf_counter()
    out = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, check=True)
    return time.perf_counter() - t, out.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", default=sys.executable, help="the interpreter of the installation to time")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "first_run.md"))
    ap.add_argument("--case", default=str(CASE), help="the DEM case to run (default the small mill)")
    a = ap.parse_args(argv)
    a.case = str(Path(a.case).resolve())          # the runs start in a scratch folder
    load0 = machine.load_average()
    installed, first, warm = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        where = subprocess.run([a.python, "-c", "import milltwin.dem._kernels as K; print(K.__file__)"], cwd=tmp,
                               capture_output=True, text=True, check=True).stdout.strip()
        cli = [a.python, "-m", "milltwin.twin.cli", "dem", "run", a.case, "--quiet"]
        for r in range(a.repeats):
            t, _ = _run(cli + ["--out", f"{tmp}/inst{r}"], None, a.threads, tmp)
            installed.append(t)
            cache = Path(tmp) / f"cache{r}"
            t, _ = _run(cli + ["--out", f"{tmp}/cold{r}"], cache, a.threads, tmp)
            first.append(t)
            t, _ = _run(cli + ["--out", f"{tmp}/warm{r}"], cache, a.threads, tmp)
            warm.append(t)
            print(f"round {r}: as installed {installed[-1]:.1f} s, empty cache {first[-1]:.1f} s, "
                  f"warm {warm[-1]:.1f} s", flush=True)
        t, text = _run([a.python, "-c", PROFILE, a.case], Path(tmp) / "profile", a.threads, tmp)
        compile_rows = json.loads(text.strip().splitlines()[-1])
    f, w = statistics.median(first), statistics.median(warm)
    # no path of this machine in the report: the interpreter as VENV/bin/python, the kernels by their
    # package folder
    where = ("site-packages/" + where.split("site-packages/", 1)[1] + "` (VENV: a fresh venv with `pip install .`)"
             if "site-packages/" in where else "the checkout`")
    shown_python = " --python VENV/bin/python" if a.python != sys.executable else ""
    case = Path(a.case).resolve()
    shown = case.relative_to(ROOT) if case.is_relative_to(ROOT) else case.name
    lines = [f"# First run against warm: `{shown}` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())})", "",
             f"Machine: {machine.description()}; load average {load0} at the start, {machine.load_average()} at the "
             f"end; numba threads {a.threads}. `python benchmarks/first_run.py --repeats {a.repeats} --threads "
             f"{a.threads}{shown_python}"
             f"{' --case ' + str(shown) if case != CASE else ''}`: `milltwin dem run {shown}` in a fresh "
             f"interpreter, wall time of the whole process; the kernels from `{where}.", "",
             "| run | median [s] | runs [s] | against warm |", "|---|---:|---|---:|",
             f"| the first run as installed (round 0) | {installed[0]:.1f} | | {installed[0] / w:.2f} x |",
             f"| as installed, every round | {statistics.median(installed):.1f} | "
             f"{', '.join(f'{x:.1f}' for x in installed)} | {statistics.median(installed) / w:.2f} x |",
             f"| empty numba cache (every kernel compiled) | {f:.1f} | {', '.join(f'{x:.1f}' for x in first)} | "
             f"{f / w:.1f} x |",
             f"| warm (that cache filled) | {w:.1f} | {', '.join(f'{x:.1f}' for x in warm)} | 1 |", "",
             "Target (issue 21): the first run after `pip install .` at most 3 x the warm run.", "",
             f"Compile time by function in one more empty-cache run ({t:.1f} s; inclusive: a function's time contains "
             "the functions compiled inside it):", "", "| function | compile [s] |", "|---|---:|"]
    lines += [f"| `{name}` | {sec:.1f} |" for name, sec in compile_rows]
    text = "\n".join(lines) + "\n"
    Path(a.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
