"""Seed 000's liner stress through a revolution (Sec. 4.4, Fig. 14): characteristic points A (~120°, impact)
and B (~150°, grinding zone, the larger), and the stress against the wear distribution.

The seed 000 SAG slice of ``benchmarks/seed000_wear_peaks.py`` (its checkpoint: the same charge, turning),
with the liner's loads recorded (``Simulation(record_loads=True)``) for one revolution every 2° after a
quarter revolution on the reset liner contacts; lifter 0's pitch meshed and solved in plane strain
(``dem.stress``, the liner steel's E = 2e11 Pa, nu = 0.3: the DEM's softened 3e8 Pa does not enter the
stresses of a section whose back face is fixed, which depend on nu only), its von Mises stresses averaged over
a disc of a tenth of the lifter height (25 mm) with triangles of a quarter of it (benchmarks/stress_convergence.md:
within 1 % of the converged averaged peak). The loads are kept in ``seed000_stress/loads.npz``. The seed's angle is read as in
the wear-peak benchmark: its 113° (point B of the charge, the toe) on our toe. Also: the correlation over
the revolution between the section's largest von Mises stress and its wear rate (the seed: "the stress
distribution matched the wear distribution"). Cost: the FEM's time against the DEM's for the revolution.

    python benchmarks/seed000_stress.py              # the DEM from the wear-peak benchmark's checkpoint
    python benchmarks/seed000_stress.py --stored     # the FEM only, on the loads kept in seed000_stress/loads.npz

The FE section spans three lifter pitches (``[stress] pitches``, the default): the pitch read and one
neighbour either side, so that its radial cuts are restrained by the neighbouring steel. With ``--stored``
(or without the checkpoint) the neighbours' loads come from the recorded pitch by the liner's rotational
periodicity (``dem.stress.neighbour_loads``: one pitch ahead carries what the recorded pitch carried a pitch
of rotation later), so the DEM need not run again.
"""
from __future__ import annotations

import json
import math
import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

CHECKPOINT = ROOT / "benchmarks" / "seed000_wear_peaks.partial" / "checkpoint.pkl"
PEAKS = ROOT / "benchmarks" / "seed000_wear_peaks" / "result.json"
OUT = ROOT / "benchmarks" / "seed000_stress"
SEED_B_DEG = 113.0


def main() -> int:
    from tqdm import tqdm

    from milltwin.dem.stress import (default_average_radius_m, liner_section, neighbour_loads, pitch_segments,
                            record_section_loads, stress_history, write_section_vtu)

    stored = "--stored" in sys.argv or not CHECKPOINT.exists()
    toe = json.loads(PEAKS.read_text())["meta"]["toe_deg"]
    if stored:
        from seed000_wear_peaks import build_case

        case, sim = build_case(False), None
        prev = json.loads((OUT / "result.json").read_text())
        n_particles, t_dem = prev["particles"], prev["dem_s"]
    else:
        state = pickle.loads(CHECKPOINT.read_bytes())
        sim = state["sim"]
        case = sim.case
        n_particles = sim.n
    rho = default_average_radius_m(case)          # a tenth of the lifter height: 25 mm
    t0 = time.perf_counter()
    # the section in the liner steel's own E and nu ([stress] defaults), triangles of a quarter of rho
    sec, segs = liner_section(case, lifter=0)
    segs1 = pitch_segments(case, lifter=0, pitches=1)         # the recorded pitch
    t_fem_build = time.perf_counter() - t0
    if stored:
        with np.load(OUT / "loads.npz") as z:
            rec = {k: z[k] for k in z.files}
        assert np.array_equal(rec["segments"], segs1), "the stored loads are not this case's pitch"
    else:
        sim.record_loads = True
        sim.set_profile(sim.profile)                     # four accumulator rows; liner contacts restart
        w = case.speed_rad_s
        steps_rev = int(round(2 * math.pi / w / sim.dt))
        t1 = time.perf_counter()
        with tqdm(total=int(1.25 * steps_rev), unit="step", desc="seed 000 loads", mininterval=2.0) as bar:
            sim.run(int(0.25 * steps_rev), w, progress=bar)
            rec = record_section_loads(sim, segs1, revolutions=1.0, every_deg=2.0, progress=bar)
        t_dem = time.perf_counter() - t1
        OUT.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(OUT / "loads.npz", segments=segs1, **{k: v for k, v in rec.items()})
    nl = case.lifters.count
    per = case.profile.n_segments // nl
    loads = neighbour_loads(rec, segs1, segs, per, case.profile.n_segments, 2 * math.pi / nl,
                            direction=math.copysign(1.0, case.speed_rad_s))
    mid = np.isin(segs, segs1)                    # the recorded pitch's segments, for its load and wear curves
    t2 = time.perf_counter()
    h = stress_history(sec, loads, case.slice_length_m, sec.centre_angle_rad, fatigue_strength_Pa=1.0e9,
                       basquin_exponent=-0.09, average_radius_m=rho)
    t_fem = time.perf_counter() - t2 + t_fem_build
    OUT.mkdir(parents=True, exist_ok=True)
    for k, p in enumerate(h["peaks"]):
        write_section_vtu(OUT / f"peak_{k + 1}.vtu", sec, h["stress"][p["instant"]])
    # our position from the bottom (rotation direction) -> the seed's angle (113° on the toe)
    shift = SEED_B_DEG - toe
    seed_pos = (h["position_deg"] + shift) % 360.0
    # the section's wear rate (Archard: K x shear power) and its normal load per instant, against the stress
    normal = loads["normal_N"][:, mid].sum(axis=1)
    shear = loads["shear_power_W"][:, mid].sum(axis=1)
    vmax = h["max_von_mises_Pa"]
    corr = float(np.corrcoef(vmax, normal)[0, 1])
    corr_wear = float(np.corrcoef(vmax, shear)[0, 1])
    peaks = [{"seed_angle_deg": float(seed_pos[p["instant"]]), "von_mises_MPa": p["von_mises_Pa"] / 1e6,
              "centroid_m": p["centroid_m"]} for p in h["peaks"]]
    res = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine.description(),
           "load": machine.load_average(), "particles": n_particles, "elements": int(len(sec.triangles)),
           "pitches": sec.pitches, "loads": "stored, neighbours by periodicity" if stored else "DEM, this run",
           "mesh_size_m": sec.h_m, "average_radius_m": rho, "segments": len(segs), "peaks": peaks,
           "corr_stress_normal_load": corr, "corr_stress_wear": corr_wear, "shear_power_W": shear.tolist(), "damage_per_revolution": h.get("damage_per_revolution"),
           "dem_s": t_dem, "fem_s": t_fem, "seed_angle_deg": seed_pos.tolist(), "max_von_mises_Pa": vmax.tolist(),
           "normal_load_N": normal.tolist(), "toe_deg": toe}
    (OUT / "result.json").write_text(json.dumps(res, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    o = np.argsort(seed_pos)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(seed_pos[o], vmax[o] / 1e6, label="largest von Mises stress of the section")
    ax2 = ax.twinx()
    ax2.plot(seed_pos[o], normal[o] / 1e3, "C1--", label="normal load on the section")
    ax.set_xlabel("liner position, seed 000's angle [deg]")
    ax.set_ylabel("von Mises [MPa]")
    ax2.set_ylabel("normal load [kN]")
    ax.set_xlim(0, 360)
    for p in peaks:
        ax.axvline(p["seed_angle_deg"], color="0.7", lw=0.8)
    ax.set_title("Seed 000 SAG slice: stress of one liner section through a revolution")
    fig.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(OUT / "stress_history.png", dpi=110)
    plt.close(fig)
    lines = ["# Seed 000: liner stress through a revolution", "",
             f"Measured {res['date']} on {res['machine']} (one thread; load average {res['load']} at the end). "
             f"The seed 000 SAG slice ({n_particles} particles, E softened to 3e8 Pa in the DEM), loads of lifter 0's pitch "
             f"({len(segs1)} liner segments) every 2° for one revolution ({res['loads']}); FEM: {sec.pitches} lifter "
             f"pitches (the middle one read, its neighbours loaded by their own segments: {len(segs)} in all), "
             f"{len(sec.triangles)} quadratic triangles of {1e3 * sec.h_m:.0f} mm, steel E = 2e11 Pa, nu = 0.3, back "
             f"face fixed, outer cuts free; von Mises stresses averaged "
             f"over a {1e3 * rho:.0f} mm disc (the lifter root is a sharp corner of the model). Seed angle = ours "
             f"{shift:+.0f}° (113° on our toe, {toe:.0f}° from the bottom).", "",
             "| peak | seed's angle | von Mises [MPa] | where (x, y) [m] |", "|---|---|---|---|"]
    for k, p in enumerate(peaks):
        lines.append(f"| {k + 1} | {p['seed_angle_deg']:.0f}° | {p['von_mises_MPa']:.1f} | "
                     f"({p['centroid_m'][0]:.3f}, {p['centroid_m'][1]:.3f}) |")
    lines += ["", f"Correlation through the revolution of the section's largest stress with its wear rate (Archard, "
              f"shear power): {corr_wear:.3f}; with its normal load: {corr:.3f}. Damage per revolution (Basquin S_f = 1 GPa, b = -0.09, assumed): "
              f"{res['damage_per_revolution']:.3g}. Cost: FEM {t_fem:.1f} s (mesh, factorisation, {2 * len(segs)} "
              f"unit solutions, 180 instants) against the DEM's {t_dem:.0f} s for the revolution "
              f"({100 * t_fem / t_dem:.1f} %).", "", "![stress history](seed000_stress/stress_history.png)", ""]
    (ROOT / "benchmarks" / "seed000_stress.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
