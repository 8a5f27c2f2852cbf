"""Largest overlap of the seed 004 mill coarse grained at l = 3: the kept stiffness (seed 004's recipe) against
the default kn x l, on the case of benchmarks/profile_campaign.py (1.35 m slice, Case 2 contacts, automatic
time step), settle 1 s, one revolution of spin-up and one measured.

    python benchmarks/coarse_grain_overlap.py          # writes benchmarks/coarse_grain_overlap.md
"""
from __future__ import annotations

import datetime
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from milltwin import dem  # noqa: E402
from milltwin.dem import simulate  # noqa: E402
from milltwin.millbase.errors import SimulationError  # noqa: E402
from profile_campaign import campaign_case  # noqa: E402
from profile_shape import machine  # noqa: E402


def main():
    assert dem.__file__.startswith(str(ROOT)), dem.__file__
    scaled = campaign_case(3.0, 1.35)
    kept = replace(scaled, normal_stiffness_N_m=scaled.normal_stiffness_N_m / 3.0)   # seed 004: kn_cg = kn_o
    rows = []
    for label, case in (("kept kn = 2.8e6 N/m (seed 004)", kept), ("scaled kn = 8.4e6 N/m (default)", scaled)):
        t = time.time()
        try:
            r = simulate(case)
            rows.append((label, f"{r.max_overlap_fraction:.3f}", f"{r.dt_s:.3g}", f"{r.net_power_W / 1e6:.3f}",
                         f"{time.time() - t:.0f}"))
        except SimulationError as exc:
            rows.append((label, f"stopped: {exc}"[:120], "", "", f"{time.time() - t:.0f}"))
        print(rows[-1], flush=True)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")
    lines = ["# Overlap of the coarse-grained (l = 3) seed 004 mill against the stiffness rule", "",
             f"Measured {now} UTC on {machine()}. Script: `benchmarks/coarse_grain_overlap.py`. "
             "Both runs use the automatic time step of their own stiffness.", "",
             "| stiffness | largest overlap / radius | time step [s] | net power of the slice [MW] | wall [s] |",
             "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "An impact's overlap fraction grows as sqrt(l) on a kept spring (27 x the mass at l = 3, sqrt(3) = 1.73 x); "
              "the engine stops a run at 0.5 of a radius (numerics.overlap_limit); two revolutions on the new liner "
              "already reach the overlap in the first row, a wear campaign of this mill on the kept stiffness "
              "stopped at that limit at a later, worn step."]
    (ROOT / "benchmarks" / "coarse_grain_overlap.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
