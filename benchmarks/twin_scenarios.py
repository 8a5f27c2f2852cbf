"""Wall time of every shipped scenario, and for maintenance planning the run time against the error of the
liner-life time step. Writes benchmarks/twin_scenarios.md.

    python benchmarks/twin_scenarios.py [--repeats 3]

Scenarios whose surrogate table is not shipped yet run on an ANALYTIC stand-in table of the same mill
(tests/twin/conftest.py: Morrell power, wear calibrated to a liner life, on the sweep file's grid); the
table column says which. Timings: median of ``--repeats`` runs of ``twin.runner.run`` (imports and numba
caches warm), on this machine, with the load average written beside them.

Step-size study: the MSHTS maintenance plan's liner-life integration (calibrated k, its weekly schedule,
15 months) for Heun (order 2), forward Euler (order 1) and RK4 (order 4) at steps of 168 h down to 3 h;
error of the first relining date and of w at the end against RK4 at 3 h; run time of the integration
alone (one run each).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import _machine as machine  # noqa: E402

SC = REPO / "scenarios"


def _stand_in(raw, tmp):
    spec = importlib.util.spec_from_file_location("_twin_conftest", REPO / "tests" / "twin" / "conftest.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from milltwin.dem import MillCase

    case = MillCase.from_toml(SC / raw["mill"]["case"])
    sweep = SC / raw["mill"]["table"].replace(".npz", ".sweep.toml")
    kw = {}
    if sweep.is_file():
        ax = tomllib.loads(sweep.read_text())["axes"]
        kw = dict(speeds=np.array(ax["speed_fraction_critical"]), fillings=np.array(ax["filling_fraction"]),
                  liner_states=np.array(ax["liner_state"]))
    p = Path(tmp) / f"{case.name}_stand_in.npz"
    if not p.is_file():
        mod.analytic_twin_table(case, **kw).save(p)
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    tmp = tempfile.mkdtemp(prefix="twin_bench_")
    rows = []
    fmu = None
    maint = None
    for path in sorted(SC.glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        ov, table = {}, "none needed"
        t = raw.get("mill", {}).get("table")
        if t is not None:
            if (SC / t).is_file():
                table = f"shipped {t}"
            else:
                ov["mill.table"] = str(_stand_in(raw, tmp))
                table = f"ANALYTIC stand-in ({t} not shipped)"
        if raw.get("drive", {}).get("model") == "fmu":
            if fmu is None:
                from milltwin.drive_models.fmu import export_fmu

                t0 = time.perf_counter()
                fmu = export_fmu(Path(tmp) / "drive.fmu")
                fmu_s = time.perf_counter() - t0
            ov["drive.fmu"] = str(fmu)
        walls = []
        for i in range(args.repeats):
            sc = Scenario.from_toml(path, overrides=ov)
            t0 = time.perf_counter()
            res = run(sc, Path(tmp) / f"{path.stem}_{i}")
            walls.append(time.perf_counter() - t0)
        if raw["kind"] == "maintenance_planning":
            maint = (sc, res)
        rows.append((path.name, raw["kind"], table, statistics.median(walls), min(walls), max(walls)))
        print(rows[-1], flush=True)
    load = os.getloadavg()
    lines = ["# Twin scenarios: wall time and the liner-life time step", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC. Machine: {machine.description()}; load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
             f"(1 / 5 / 15 min) at the end of the run. `python benchmarks/twin_scenarios.py --repeats {args.repeats}`.",
             "", "## Wall time of each shipped scenario", "",
             "Median (min-max) of the repeats of `twin.runner.run` in one process (imports and numba caches warm); a "
             "fresh `milltwin run` adds about 2-3 s of imports.", "",
             "| scenario | kind | table | wall [s] median | min-max [s] |", "|---|---|---|---|---|"]
    for name, kind, table, med, lo, hi in rows:
        lines.append(f"| {name} | {kind} | {table} | {med:.2f} | {lo:.2f}-{hi:.2f} |")
    if fmu is not None:
        lines += ["", f"Exporting the drive FMU (pythonfmu) once took {fmu_s:.1f} s (not in the closed-loop FMU time: "
                      "the scenario was given the exported FMU; without `drive.fmu` the run exports it itself)."]
    if maint is not None:
        lines += ["", *step_study(*maint)]
    out = REPO / "benchmarks" / "twin_scenarios.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


def step_study(sc, res):
    from milltwin.dem import MillCase

    from milltwin.twin import operating_history as oh
    from milltwin.twin.liner_life import integrate
    from milltwin.twin.runner import _economics
    from milltwin.twin.tables import load_table, mill_facts

    r = res.summary["results"]
    case = MillCase.from_toml(sc.mill.case_path)
    t = load_table(sc.mill.table_path, case)
    facts = mill_facts(t)
    w_rel = r["relining"]["liner_state"]
    econ = _economics(sc, facts, w_rel)
    hist = oh.from_schedule(sc.operating_history.schedule, sc.operating_history.repeat)
    T = sc.horizon.duration_s
    k = r["wear_scale_factor"]
    ref = integrate(t, facts, econ, hist, w0=0.0, t_end_s=T, dt_s=3.0 * 3600, scale_factors=[k], w_reline=w_rel,
                    scheme="rk4", record=False)
    ref_date = ref.first_relining_h(0)
    ref_w = ref.liner_state[0, -1]
    lines = ["## Maintenance planning: run time against the liner-life time step", "",
             f"`{sc.name}`: calibrated k = {k:.4g}, relining at w = {w_rel:.4g}, {T / 3600:.0f} h horizon, weekly schedule "
             "(156 h running, 12 h stop; steps are cut at its changes, so a step never exceeds 156 h). Reference: RK4 "
             f"at 3 h (first relining {ref_date:.3f} h, w at the end {ref_w:.6f}). Integration wall time only "
             "(one run each; the plan's calibration and profiles are not included).", "",
             "| scheme | step [h] | steps | wall [ms] | relining date error [h] | w error at end |",
             "|---|---|---|---|---|---|"]
    for scheme in ("euler", "heun", "rk4"):
        for dt_h in (168, 96, 48, 24, 12, 6):
            walls = []
            for _ in range(1):
                a = integrate(t, facts, econ, hist, w0=0.0, t_end_s=T, dt_s=dt_h * 3600, scale_factors=[k],
                              w_reline=w_rel, scheme=scheme, record=False)
                walls.append(a.wall_s)
            d = a.first_relining_h(0)
            de = abs(d - ref_date) if (d is not None and ref_date is not None) else float("nan")
            lines.append(f"| {scheme} | {dt_h} | {a.steps} | {1e3 * statistics.median(walls):.1f} | {de:.3g} | "
                         f"{abs(a.liner_state[0, -1] - ref_w):.3g} |")
    lines += ["", "The relining date is located by linear interpolation inside the step that crosses the threshold "
                  "(second order in the step), and the new liner is advanced over the rest of that step by one step of "
                  "the scheme; so around a relining even RK4 is second order. Steps longer than the schedule's 156 h "
                  "segments are cut there, which is why 168 h and 96 h give nearly the same error. Timings at a high load "
                  "average (above) are several times those on an unloaded machine; compare rows with each other."]
    return lines


if __name__ == "__main__":
    sys.exit(main())
