"""Stability stress matrix: every run completes with bounded energy and small overlaps, or stops early
with a SimulationError that names the cause; never a NaN in any output.

Axes (one at a time around a base case, plus the hard corners): speed 30-130 % of critical, filling
10-50 %, Young's modulus over three decades (1e7-1e10 Pa, Hertz-Mindlin, automatic time step), size ratio
d_max / d_min up to 10 (20 mm balls with fines making 2 % of the charge volume; 4 in the quick
matrix). Full matrix: settle 0.2 s, spin up 0.5 and measure 0.25 revolutions (stability, not steady-state
figures); quick: 0.1 s, 0.15 and 0.1. Base: a 0.3 m drum with 6 lifters 15 mm high, steel balls,
35 % filling, 70 % of critical, E = 1e8 Pa, e = 0.5, mu = 0.3, a seeded random packing.

Checks per run that completes:
- overlap: the largest overlap stays under the case's ``numerics.overlap_limit`` (0.5 of the smaller
  radius; the engine stops a run beyond it, so this holds by construction; the table gives the value);
- energy: the largest kinetic energy over the measured window is below ``ENERGY_FACTOR`` x the energy
  the drum can give the charge in a cycle, M (g D + (omega R)^2 / 2) (a blow-up exceeds it by orders of
  magnitude);
- no NaN: every number of the result (scalars and the sample series) is finite.
A run that stops must raise SimulationError with a message naming the cause (overlap, non-finite force
or a particle through the liner). Anything else fails the matrix (exit status 1).

    python benchmarks/dem_stress.py [--quick]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

from milltwin.dem import MillCase, simulate  # noqa: E402
from milltwin.millbase.errors import SimulationError  # noqa: E402

ENERGY_FACTOR = 10.0
CAUSES = ("overlap", "non-finite", "left the drum")


def case(speed=0.70, filling=0.35, E=1e8, ratio=1.0, quick=False):
    d_big = 0.020
    length = 0.063 if quick else 0.105      # whole lattice layers of the start packing (1.05 d)
    charge = [{"name": "big", "kind": "ball", "material": "steel", "diameter_m": d_big,
               "filling_fraction": filling if ratio == 1.0 else filling * 0.9}]
    if ratio != 1.0:
        charge.append({"name": "small", "kind": "ball", "material": "steel", "diameter_m": d_big / ratio,
                       "filling_fraction": filling * 0.02})
    d = {"name": f"stress_s{speed:g}_f{filling:g}_E{E:g}_r{ratio:g}",
         "mill": {"inside_diameter_m": 0.30, "slice_length_m": length, "full_length_m": length},
         "speed": {"fraction_critical": speed},
         "liner": {"material": "steel", "shell_segments": 180,
                   "lifters": {"count": 6, "height_m": 0.015, "base_width_m": 0.015, "top_width_m": 0.01}},
         "charge": charge, "initial": {"packing": "random"},
         "materials": {"steel": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": E, "poisson_ratio": 0.28}},
         "contact": {"pair": [{"materials": ["steel", "steel"], "restitution": 0.5, "sliding_friction": 0.3}]},
         "numerics": {"time_step_s": "auto", "settle_s": 0.1 if quick else 0.2,
                      "spin_up_revolutions": 0.15 if quick else 0.5, "spin_up_ramp_revolutions": 0.0,
                      "measure_revolutions": 0.1 if quick else 0.25, "seed": 7}}
    return MillCase.from_dict(d)


def matrix(quick=False):
    runs = [dict(speed=s) for s in (0.30, 0.70, 1.00, 1.30)]
    runs += [dict(filling=f) for f in (0.10, 0.50)]
    runs += [dict(E=e) for e in ((1e7, 1e9) if quick else (1e7, 1e9, 1e10))]
    runs += [dict(ratio=r) for r in ((4.0,) if quick else (3.0, 10.0))]
    # corners: the softest contacts at the highest speed and filling, the stiffest at the lowest
    runs += [dict(speed=1.30, filling=0.50, E=1e7), dict(speed=0.30, filling=0.10, E=1e9 if quick else 1e10)]
    return runs


def finite_everywhere(r) -> list[str]:
    bad = []
    for f in dataclasses.fields(r):
        v = getattr(r, f.name)
        if isinstance(v, float) and not math.isfinite(v):
            bad.append(f.name)
    if not np.all(np.isfinite(r.samples)):
        bad.append("samples")
    return bad


def one(kw, quick):
    c = case(quick=quick, **kw)
    t = time.perf_counter()
    row = {"settings": kw, "case": c.name}
    try:
        r = simulate(c)
    except SimulationError as e:
        msg = str(e)
        row.update(outcome="stopped", message=msg, named_cause=any(k in msg for k in CAUSES),
                   ok=any(k in msg for k in CAUSES))
    else:
        mass = r.charge_mass_kg
        bound = ENERGY_FACTOR * mass * (9.81 * c.inside_diameter_m + 0.5 * (c.speed_rad_s * c.radius_m) ** 2)
        ke_max = float(np.max(r.samples[:, 9])) if len(r.samples) else 0.0
        nan = finite_everywhere(r)
        ok = (r.max_overlap_fraction < c.numerics.overlap_limit and ke_max < bound and not nan)
        row.update(outcome="completed", particles=r.n_particles, dt_s=r.dt_s, max_overlap=r.max_overlap_fraction,
                   ke_max_J=ke_max, ke_bound_J=bound, non_finite=nan, power_W=r.net_power_W,
                   toe=r.toe_angle_deg, shoulder=r.shoulder_angle_deg, ok=bool(ok))
    row["wall_s"] = time.perf_counter() - t
    return row


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "dem_stress.md")
    a = ap.parse_args(argv)
    rows = []
    for kw in matrix(a.quick):
        rows.append(one(kw, a.quick))
        print(rows[-1], flush=True)
    lines = ["# Stability stress matrix — `benchmarks/dem_stress.py`" + (" --quick" if a.quick else ""), "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, {machine.description()}, one thread, load "
             f"average {machine.load_average()} at the end. Base: 0.3 m "
             "drum, 6 lifters, 20 mm steel balls, 35 % filling, 70 % critical, E = 1e8 Pa, automatic time step "
             "(safety 0.2). Pass: completed with max overlap < 0.5 r, kinetic energy < "
             f"{ENERGY_FACTOR:g} M (g D + (ωR)²/2) and every output finite, or stopped with a SimulationError "
             "naming its cause.", "",
             "| speed [crit] | filling | E [Pa] | d_max/d_min | particles | dt [s] | outcome | max overlap / r | "
             "KE max / bound | power [W] | toe / shoulder [deg] | wall [s] | pass |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = {"speed": 0.70, "filling": 0.35, "E": 1e8, "ratio": 1.0, **r["settings"]}
        if r["outcome"] == "completed":
            body = (f"{r['particles']} | {r['dt_s']:.2g} | completed | {r['max_overlap']:.3f} | "
                    f"{r['ke_max_J'] / r['ke_bound_J']:.3f} | {r['power_W']:.2f} | {r['toe']:.0f} / {r['shoulder']:.0f}")
        else:
            body = f"— | — | stopped: {r['message'][:90]} | — | — | — | —"
        lines.append(f"| {s['speed']:g} | {s['filling']:g} | {s['E']:g} | {s['ratio']:g} | {body} | "
                     f"{r['wall_s']:.1f} | {'yes' if r['ok'] else '**no**'} |")
    npass = sum(r["ok"] for r in rows)
    lines += ["", f"{npass} of {len(rows)} runs pass."]
    if not a.quick:
        a.out.write_text("\n".join(lines) + "\n")
        a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    return 0 if npass == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
