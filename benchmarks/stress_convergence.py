"""Mesh convergence of the liner-stress model (dem.stress) on seed 000's liner section.

Lifter 0's pitch of ``scenarios/cases/sag_10370x5190_slice.toml`` (steel, back face fixed), loaded as the
charge loads it in the grinding zone: a uniform normal pressure on the lifter's leading face and on the shell
ahead of it, and a tangential traction of 0.3 of it (sliding friction) on the same faces. The largest von
Mises stress (at the lifter's root, the characteristic point of this load) is computed with triangles of
40, 20, 10, 5 and 2.5 mm, per element and averaged over a 20 mm disc; the error of each is taken against a
Richardson extrapolation of the three finest.

    python benchmarks/stress_convergence.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

SIZES_M = (0.04, 0.02, 0.01, 0.005, 0.0025)
AVERAGE_RADIUS_M = 0.02
PRESSURE_PA = 1.0e6


def main() -> int:
    from milltwin.dem import MillCase
    from milltwin.dem.liner import REGION_LEADING, REGION_SHELL
    from milltwin.dem.stress import disc_average_matrix, liner_section, von_mises

    # the section takes the liner steel's own E = 2e11 Pa and nu = 0.3 ([stress] defaults)
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "sag_10370x5190_slice.toml")
    rows = []
    for h in SIZES_M:
        t0 = time.perf_counter()
        sec, segs = liner_section(case, lifter=0, h_m=h, pitches=1)     # the one-pitch section it was measured on
        region = case.profile.region[segs]
        # the grinding zone's load: pressure on the leading face and on the shell ahead of the lifter (the shell
        # segments after the leading face, counter-clockwise), friction along them
        lead = np.where(region == REGION_LEADING)[0]
        ahead = [k for k in range(len(segs)) if region[k] == REGION_SHELL and k > lead.max()]
        f = np.zeros(len(sec.load_names))
        for k in list(lead) + ahead:
            f[sec.load_names.index(f"N{segs[k]}")] = PRESSURE_PA
            f[sec.load_names.index(f"T{segs[k]}")] = -0.3 * PRESSURE_PA
        vm = von_mises(sec.stress(f))
        i = int(np.argmax(vm))
        # the same stress averaged over a 20 mm disc (dem.stress.disc_average_matrix): finite at the corner
        avg = disc_average_matrix(sec, AVERAGE_RADIUS_M) @ vm
        j = int(np.argmax(avg))
        rows.append({"h_m": h, "elements": int(len(sec.triangles)), "max_von_mises_Pa": float(vm[i]),
                     "at_m": sec.centroids[i].tolist(), "avg_max_Pa": float(avg[j]), "avg_at_m": sec.centroids[j].tolist(),
                     "s": time.perf_counter() - t0})
        print(rows[-1], flush=True)
    def extrapolate(key):
        """Richardson on the three finest sizes (halving): the order and the extrapolated value."""
        x0, x1, x2 = (r[key] for r in rows[-3:])
        if (x1 - x2) == 0 or (x0 - x1) / (x1 - x2) <= 0:
            return float("nan"), x2
        p = float(np.log((x0 - x1) / (x1 - x2)) / np.log(2.0))
        return p, x2 + (x2 - x1) / (2 ** p - 1)

    p_raw, _ = extrapolate("max_von_mises_Pa")
    p_avg, ext = extrapolate("avg_max_Pa")
    lines = ["# Mesh convergence of the liner-stress model", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {machine.description()} (load average "
             f"{machine.load_average()}). `benchmarks/stress_convergence.py`: seed 000's liner section (lifter 0's pitch, "
             "steel, back face fixed) under 1 MPa on the lifter's leading face and the shell ahead of it, 0.3 of it "
             "along them. The largest element stress sits at the lifter's root, a sharp re-entrant corner of the "
             f"model (no fillet), where the elastic stress is singular: it grows with refinement (observed order "
             f"{p_raw:.2f}, no limit). Averaged over a {1e3 * AVERAGE_RADIUS_M:.0f} mm disc it converges (order "
             f"{p_avg:.2f}); the extrapolated averaged peak is {ext / 1e6:.3f} MPa, against which the errors are given.", "",
             "| triangle size [mm] | elements | largest element von Mises [MPa] | averaged over 20 mm [MPa] | "
             "error of the average | where (x, y) [m] | time [s] |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {1e3 * r['h_m']:.1f} | {r['elements']} | {r['max_von_mises_Pa'] / 1e6:.3f} | "
                     f"{r['avg_max_Pa'] / 1e6:.3f} | {100 * (r['avg_max_Pa'] / ext - 1):+.1f} % | "
                     f"({r['avg_at_m'][0]:.3f}, {r['avg_at_m'][1]:.3f}) | {r['s']:.1f} |")
    md = "\n".join(lines) + "\n"
    (ROOT / "benchmarks" / "stress_convergence.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
