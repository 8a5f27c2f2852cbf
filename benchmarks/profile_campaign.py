"""Wear campaign of the seed 004 SAG mill, coarse grained at l = 3: lifter height and leading-face angle
against worn fraction, for the comparison with the Sarcheshmeh field measurements (profile_shape.md).

The case is ``scenarios/cases/sag_9480x4880_slice.toml`` with, as seed 004 Case 2 (Table 1, l = 3): the
calibrated restitution 0.05 / 0.083 / 0.133 (ore-ore, ore-steel, steel-steel and ball-wall) and sliding
friction 0.10; shear-impact-energy wear with the liner's 370 HV (Table 3, p = 1.5 HV, eq. 7); the slice
lengthened to 1.35 m (2.5 of the 525 mm coarse top size, the engine's minimum) and the automatic time step
(seed 004 Cases 10-13: the step does not change the wear). Coarse graining uses the default stiffness rule
(kn x l). Settle 1 s, spin-up 1 revolution, each step measured over 1 revolution after half a revolution on
the worn liner. Output: ``benchmarks/profile_campaign/`` (campaign.csv, profiles/, campaign.json); with
``--ratio`` another coarse-grain ratio, in ``benchmarks/profile_campaign_l<l>/``; with ``--previous-scheme``
the profile moved by the node scheme before its corner fix (``..._previous_scheme/``), the same DEM otherwise.

    python benchmarks/profile_campaign.py [--to-fraction 0.5] [--snapshots 8] [--ratio 3]
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from milltwin import dem  # noqa: E402
from milltwin.dem.campaign import wear_campaign  # noqa: E402
from milltwin.dem.case import MillCase, WearSettings  # noqa: E402
from milltwin.dem.coarse_grain import coarse_grain  # noqa: E402

CASE = ROOT / "scenarios" / "cases" / "sag_9480x4880_slice.toml"
OUT = ROOT / "benchmarks" / "profile_campaign"          # l = 3; other ratios in profile_campaign_l<l>
# seed 004 Table 1 Case 2 (l = 3): ore-ore 0.05, ore-steel 0.083 (balls and liner), steel-steel 0.133
CASE2_RESTITUTION = {("ore", "ore"): 0.05, ("ore", "steel_ball"): 0.083, ("liner_steel", "ore"): 0.083,
                     ("steel_ball", "steel_ball"): 0.133, ("liner_steel", "steel_ball"): 0.133}


def campaign_case(ratio=3.0, slice_length_m=1.35) -> MillCase:
    text = re.sub(r"slice_length_m = 0\.45 ", f"slice_length_m = {slice_length_m} ", CASE.read_text())
    path = Path(tempfile.mkdtemp()) / "sag_9480x4880_cg.toml"
    path.write_text(text)
    base = MillCase.from_toml(path)
    base = replace(base, wear=WearSettings(models=("shear_impact",), liner_hardness_HV=370.0))
    pairs = {k: replace(p, restitution=CASE2_RESTITUTION[tuple(sorted(k))], sliding_friction=0.10) for k, p in base.pairs.items()}
    base = replace(base, pairs=pairs)
    base = base.with_numerics(time_step_s=None, settle_s=1.0, spin_up_revolutions=1.0, measure_revolutions=1.0)
    return coarse_grain(base, ratio)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--to-fraction", type=float, default=0.5)
    ap.add_argument("--snapshots", type=int, default=8)
    ap.add_argument("--ratio", type=float, default=3.0, help="coarse-grain ratio l (default 3, seed 004)")
    ap.add_argument("--previous-scheme", action="store_true",
                    help="evolve the profile with the node scheme of benchmarks/profile_shape.py's PREVIOUS commit "
                         "(into profile_campaign_previous_scheme/)")
    ap.add_argument("--slice", type=float, default=1.35,
                    help="slice length [m], at least 2.5 coarse top sizes, 0.4375 l m (default 1.35 for l = 3)")
    a = ap.parse_args()
    assert dem.__file__.startswith(str(ROOT)), dem.__file__
    case = campaign_case(a.ratio, a.slice)
    out = OUT if a.ratio == 3.0 else OUT.with_name(f"profile_campaign_l{a.ratio:g}")
    if a.previous_scheme:
        import milltwin.dem.campaign as campaign_module

        sys.path.insert(0, str(ROOT / "benchmarks"))
        from profile_shape import previous_evolve

        campaign_module.evolve_profile = previous_evolve()
        out = out.with_name(out.name + "_previous_scheme")
    t = time.time()
    table = wear_campaign(case, a.to_fraction, a.snapshots, out, progress=False)
    print(table[["worn_fraction", "operating_h", "lifter_height_m", "lifter_leading_face_angle_deg",
                 "lifter_trailing_face_angle_deg", "net_power_W"]].to_string(index=False))
    print(f"wall {time.time() - t:.0f} s")


if __name__ == "__main__":
    main()
