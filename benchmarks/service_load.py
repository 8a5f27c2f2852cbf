"""How much of a core the live advisory service takes, and how many mills one process tracks at 1 s.

    python benchmarks/service_load.py                 # 1, 10, 25, 50 mills, 40 s measured each
    python benchmarks/service_load.py --quick         # 1 and 5 mills, 15 s each

A plant server in its own process (twin.opcua_replay.plant_server) publishes every second, for each mill,
speed, motor power, feed and weight near the MSHTS operating point (seed 003) with noise, stamped with the
wall clock. One service process (twin.service.serve) tracks them all: the shipped plant_tracking scenario
with a 1 s tracker interval and advice every 60 s, one state store. Measured: the service process's CPU
time over the window (time.process_time) as a share of one core, and whether it kept up (intervals
processed against the seconds elapsed). Writes benchmarks/service_load.md.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))
SIGNALS = ["speed", "power", "feed", "load"]

PLANT = r'''
import asyncio, sys, math, random, datetime
sys.path.insert(0, sys.argv[3])
from milltwin.twin.opcua_replay import plant_server, write_sample
async def main(n, port):
    from asyncua import Server
    servers = []
    srv, nodes, _ = await plant_server(f"opc.tcp://127.0.0.1:{port}/plant/", [f"M{i}_{s}" for i in range(n) for s in ("speed", "power", "feed", "load")])
    rng = random.Random(1)
    print("ready", flush=True)
    t0 = asyncio.get_running_loop().time()
    k = 0
    while True:
        now = datetime.datetime.now(datetime.timezone.utc)
        for i in range(n):
            await write_sample(nodes[f"M{i}_speed"], now, 13.68 + rng.gauss(0, 0.02))
            await write_sample(nodes[f"M{i}_power"], now, 4030 + rng.gauss(0, 15))
            await write_sample(nodes[f"M{i}_feed"], now, 300 + rng.gauss(0, 3))
            await write_sample(nodes[f"M{i}_load"], now, 384.8 + rng.gauss(0, 0.4))
        k += 1
        await asyncio.sleep(max(0.0, t0 + k - asyncio.get_running_loop().time()))
asyncio.run(main(int(sys.argv[1]), int(sys.argv[2])))
'''


def scenarios(n, port, pub, store):
    from milltwin.twin.scenario import Scenario

    out = []
    for i in range(n):
        ov = {"name": f"mill{i}", "tracker.interval_s": 1.0, "tracker.advisory_interval_s": 60.0,
              "service.endpoint": f"opc.tcp://127.0.0.1:{port}/plant/", "service.state_store": str(store),
              "service.publish_endpoint": f"opc.tcp://127.0.0.1:{pub}/milltwin/", "service.publishing_interval_ms": 500.0}
        for s in SIGNALS:
            ov[f"service.nodes.{s}"] = f"ns=2;s=Plant.M{i}_{s}"
        out.append(Scenario.from_toml(ROOT / "scenarios" / "mshts_5500x6500_plant_tracking.toml", overrides=ov))
    return out


async def measure(n, window_s, port, pub, store):
    from milltwin.twin import service

    scs = scenarios(n, port, pub, store)
    mills = []
    stop = asyncio.Event()
    task = asyncio.create_task(service.serve(scs, ready=mills.extend, stop=stop))
    while not mills or any(m.health != "ok" for m in mills):
        await asyncio.sleep(0.2)
    await asyncio.sleep(max(20.0, 0.3 * window_s))          # warm-up: windows fill, first advice, JIT caches
    i0 = sum(m.intervals for m in mills)
    c0, w0 = time.process_time(), time.perf_counter()
    await asyncio.sleep(window_s)
    c1, w1 = time.process_time(), time.perf_counter()
    i1 = sum(m.intervals for m in mills)
    stop.set()
    await task
    return {"mills": n, "window_s": w1 - w0, "cpu_share_of_one_core": (c1 - c0) / (w1 - w0),
            "intervals_per_mill_per_s": (i1 - i0) / n / (w1 - w0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    from datetime import datetime, timezone

    from _machine import description, load_average

    counts, window = ((1, 5), 15.0) if args.quick else ((1, 10, 25, 50), 40.0)
    rows = []
    for n in counts:
        port, pub = 48700 + n, 48800 + n
        with tempfile.TemporaryDirectory() as tmp:
            plant = subprocess.Popen([sys.executable, "-c", PLANT, str(n), str(port), str(ROOT)], stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True)
            try:
                assert plant.stdout.readline().strip() == "ready"
                r = asyncio.run(measure(n, window, port, pub, Path(tmp) / "state.sqlite"))
            finally:
                plant.kill()
                plant.wait()
        print(json.dumps(r), flush=True)
        rows.append(r)
    lines = ["# Live advisory service: CPU against the number of mills", "",
             f"`python benchmarks/service_load.py{' --quick' if args.quick else ''}` "
             f"({datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; {description()}, load average {load_average()} at the "
             "end). One service "
             "process, 1 s tracker interval, advice every 60 s, four tags per mill published every second by a plant "
             "server in its own process on the same machine (its CPU not counted). Kept up: intervals processed "
             "per mill per second (1.0 = real time).", "",
             "| mills | CPU, share of one core | per mill | intervals per mill per s | window |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mills']} | {100 * r['cpu_share_of_one_core']:.1f} % | "
                     f"{100 * r['cpu_share_of_one_core'] / r['mills']:.2f} % | {r['intervals_per_mill_per_s']:.3f} | "
                     f"{r['window_s']:.0f} s |")
    (HERE / "service_load.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
