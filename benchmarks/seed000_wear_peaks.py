"""Seed 000's two circumferential wear-rate peaks (Maxa > Maxb) and the lifter bars' two (Ma > Mb).

Seed 000 (Sec. 4.3, Figs. 11-12) follows one shell liner (a lifter bar and its flat liner) through a
revolution and plots its instantaneous wear rate against its angular position: the rate rises sharply at
113° where the liner enters the crushing zone at the falling-back point B (the toe), peaks (Maxa) in
[113°, 170°], falls, and rises again to a sub-maximum (Maxb) in [243°, 302°], before the charge leaves the
liner at the detachment point (the shoulder). The flat liner's second peak "is not obvious" (Fig. 12); the
lifter bars show both (Ma > Mb).

This benchmark measures exactly that quantity: every 2° of drum rotation it reads the wear work done on
every liner segment since the last read and files it under the segment's position in the mill at that
moment, separately for the lifter bars and the flat liner (shell). By the symmetry of the 33 identical
pairs, this is the wear-rate curve of one liner through a revolution, averaged over the 33 pairs and the
measured revolutions. Standard errors are those of the per-revolution curves.

The seed's angle is read as ours shifted so that its 113° (point B) falls on our toe: both angles grow in
the direction of rotation. The peaks are the largest 5° bins inside the seed's two windows so shifted;
the two-peak verdict asks that Maxb be a local maximum (above both neighbouring bins, not the tail of the
first peak entering the window) and that the trough between them lie below it by more than 2 standard
errors.

Case ``scenarios/cases/sag_10370x5190_slice.toml`` (its liner and charge are assumed where seed 000's
Tables 2-4 are missing from the text), softened to E = 3e8 Pa for all materials as in
``benchmarks/dem_wear_sag.md`` (the case's 2e11 / 5e10 Pa need a 5.6e-6 s step), settle 0.5 s, one
revolution of spin-up (the seed: four), then ``--revolutions`` measured, one thread. The run checkpoints
the simulation after the spin-up and after every measured revolution and resumes from the last one
(``benchmarks/seed000_wear_peaks.partial/``); the results are rewritten after every revolution.

    python benchmarks/seed000_wear_peaks.py [--revolutions 4] [--threads 1] [--quick]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import _machine as machine  # noqa: E402

from milltwin.dem import _kernels as K  # noqa: E402
from milltwin.dem import MillCase  # noqa: E402
from milltwin.dem.case import WearSettings  # noqa: E402
from milltwin.dem.liner import REGION_NAMES  # noqa: E402
from milltwin.dem.simulation import Simulation, plan_run, settle_and_spin_up, wear_rates_m3_s  # noqa: E402

CASE = ROOT / "scenarios" / "cases" / "sag_10370x5190_slice.toml"
OUT = ROOT / "benchmarks" / "seed000_wear_peaks"
WEAR = WearSettings(models=("archard", "finnie"), archard_k_m3_per_J=3e-6, liner_hardness_HV=500.0)
SOFT_E_PA = 3e8
READ_EVERY_DEG = 2.0          # drum rotation between reads of the segment wear
BIN_DEG = 5.0                 # width of the angular bins of the wear-rate curve
SEED_B_DEG = 113.0            # seed 000 Sec. 4.3: the liner enters the crushing zone at point B, 113°
SEED_WINDOW_A = (113.0, 170.0)
SEED_WINDOW_B = (243.0, 302.0)


def build_case(quick: bool) -> MillCase:
    c = MillCase.from_toml(CASE)
    mats = {k: replace(v, youngs_modulus_Pa=min(v.youngs_modulus_Pa, SOFT_E_PA)) for k, v in c.materials.items()}
    c = replace(c, materials=mats, wear=WEAR)
    if quick:
        return c.with_numerics(settle_s=0.05, spin_up_revolutions=0.02, measure_revolutions=0.02)
    return c.with_numerics(settle_s=0.5, spin_up_revolutions=1.0, measure_revolutions=1.0)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def measure_revolution(sim: Simulation, case: MillCase, fraction: float, bar) -> dict:
    """One revolution (or ``fraction`` of one): wear work [J] and Finnie integral by the segments' lab angle
    at the moment of wear, for the lifter segments and the shell segments; the revolution's net power."""
    w, dt = case.speed_rad_s, sim.dt
    steps_per_read = max(1, int(round(math.radians(READ_EVERY_DEG) / (w * dt))))
    n_reads = max(1, int(round(fraction * 360.0 / READ_EVERY_DEG)))
    prof = sim.profile
    a, b, _, _ = prof.segments()
    mid = 0.5 * (a + b)
    lifter = prof.region != REGION_NAMES.index("shell")
    nbins = int(round(360.0 / BIN_DEG))
    acc = np.zeros((2, 2, nbins))                 # (lifter 0 | shell 1, shear | finnie, bin)
    sim.reset_accumulators()
    sim.state[K.S_TORQUE_SUM] = 0.0
    prev = sim.seg_t.sum(axis=0).copy()
    steps = 0
    for _ in range(n_reads):
        th0 = sim.drum_angle_rad
        sim.run(steps_per_read, w, case.numerics.sample_every_steps, progress=bar)
        steps += steps_per_read
        th = 0.5 * (th0 + sim.drum_angle_rad)   # the segments' mean position over the read
        cur = sim.seg_t.sum(axis=0)
        delta = cur - prev
        prev = cur.copy()
        x = math.cos(th) * mid[:, 0] - math.sin(th) * mid[:, 1]
        y = math.sin(th) * mid[:, 0] + math.cos(th) * mid[:, 1]
        ang = np.degrees(np.arctan2(x, -y))       # from the bottom, growing with the rotation
        k = np.floor((ang + 180.0) / BIN_DEG).astype(int) % nbins
        for g, sel in ((0, lifter), (1, ~lifter)):
            for q in (0, 1):
                acc[g, q] += np.bincount(k[sel], weights=delta[q, sel], minlength=nbins)
    t = steps * dt
    # per-bin time: each bin is swept once per revolution for BIN_DEG / (360 deg) of it
    t_bin = t * BIN_DEG / 360.0
    rates = {}
    for g, name in ((0, "lifter"), (1, "shell")):
        for model, r in wear_rates_m3_s(case, acc[g, 0] / t_bin, acc[g, 1] / t_bin).items():
            # wear rate of the slice's whole liner while it sits at that angle [m^3/s]
            rates[f"{name}_{model}_m3_s"] = r.tolist()
    return {"rates": rates, "net_power_W": float(sim.state[K.S_TORQUE_SUM] / steps * w), "time_s": t}


def analyse(revs: list[dict], toe_deg: float) -> dict:
    nbins = int(round(360.0 / BIN_DEG))
    centres = -180.0 + (np.arange(nbins) + 0.5) * BIN_DEG
    shift = SEED_B_DEG - toe_deg                  # seed angle = ours + shift
    seed_angle = (centres + shift) % 360.0
    out = {"angle_deg": centres.tolist(), "seed_angle_deg": seed_angle.tolist(), "shift_deg": shift, "curves": {}}
    for model in ("archard", "finnie"):
        for part in ("total", "lifter", "shell"):
            if part == "total":
                per = np.array([np.add(r["rates"][f"lifter_{model}_m3_s"], r["rates"][f"shell_{model}_m3_s"])
                                for r in revs])
            else:
                per = np.array([r["rates"][f"{part}_{model}_m3_s"] for r in revs])
            mean = per.mean(axis=0)
            se = per.std(axis=0, ddof=1) / math.sqrt(len(per)) if len(per) > 1 else np.full(nbins, np.nan)
            pk = {}
            for tag, (lo, hi) in (("a", SEED_WINDOW_A), ("b", SEED_WINDOW_B)):
                sel = np.where((seed_angle >= lo) & (seed_angle < hi))[0]
                j = sel[np.argmax(mean[sel])]
                pk[tag] = {"bin": int(j), "angle_deg": float(centres[j]), "seed_angle_deg": float(seed_angle[j]),
                           "rate_m3_s": float(mean[j]), "se_m3_s": float(se[j])}
            ja, jb = pk["a"]["bin"], pk["b"]["bin"]
            between = [(ja + s) % nbins for s in range(1, (jb - ja) % nbins)]
            jt = between[int(np.argmin(mean[between]))] if between else jb
            depth_se = (mean[jb] - mean[jt]) / math.hypot(se[jb], se[jt]) if len(per) > 1 else float("nan")
            # a peak, not the tail of the first one entering the window: higher than both neighbours
            interior = bool(mean[jb] > mean[(jb - 1) % nbins] and mean[jb] > mean[(jb + 1) % nbins])
            out["curves"][f"{part}_{model}"] = {
                "mean_m3_s": mean.tolist(), "se_m3_s": se.tolist(), "peaks": pk,
                "trough": {"angle_deg": float(centres[jt]), "seed_angle_deg": float(seed_angle[jt]),
                           "rate_m3_s": float(mean[jt]), "se_m3_s": float(se[jt])},
                "b_over_trough_se": float(depth_se), "b_is_local_maximum": interior,
                "two_peaks": bool(depth_se > 2.0 and interior and mean[ja] > mean[jb]),
                "a_over_b": float(mean[ja] / mean[jb]) if mean[jb] > 0 else float("inf")}
    return out


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ang = np.asarray(result["seed_angle_deg"])
    order = np.argsort(ang)
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    f = 3.6e12                                      # m^3/s -> mm^3/h
    for ax, log in zip(axes, (False, True)):
        for part, style in (("total", "-"), ("lifter", "--"), ("shell", ":")):
            c = result["curves"][f"{part}_archard"]
            m, s = np.asarray(c["mean_m3_s"])[order] * f, np.asarray(c["se_m3_s"])[order] * f
            ax.plot(ang[order], m, style, label={"total": "liner", "lifter": "lifter bars", "shell": "flat liner"}[part])
            if np.all(np.isfinite(s)):
                ax.fill_between(ang[order], np.maximum(m - 2 * s, m * 1e-3 if log else -np.inf), m + 2 * s, alpha=0.2)
        for lo, hi in (SEED_WINDOW_A, SEED_WINDOW_B):
            ax.axvspan(lo, hi, color="0.9", zorder=0)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel("Archard wear rate [mm³/h]" + (" (log)" if log else ""))
    axes[0].legend()
    axes[1].set_xlabel("liner position, seed 000's angle [deg] (113° = point B, the toe)")
    axes[1].set_xlim(0, 360)
    axes[0].set_title("Seed 000 SAG slice: wear rate of the liner through a revolution\n(bands: 2 SE; grey: the seed's "
                      "windows of Maxa and Maxb)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(result: dict, meta: dict) -> str:
    f = 3.6e12
    lines = ["# Seed 000: the wear-rate peaks through a revolution", "",
             f"Measured {meta['date']} on {meta['machine']} ({meta['threads']} thread(s); load average "
             f"{meta['load']} at the end){', QUICK sizes, not for quoting' if meta['quick'] else ''}. "
             f"{meta['particles']} particles, E softened to {SOFT_E_PA:.0e} Pa, time step {meta['dt_s']:.3g} s, "
             f"{meta['revolutions']} measured revolution(s) after one of spin-up; net power "
             f"{meta['net_power_W'] / 1e3:.1f} ± {meta['net_power_se_W'] / 1e3:.1f} kW per slice; toe "
             f"{meta['toe_deg']:.0f}°, shoulder {meta['shoulder_deg']:.0f}° from the bottom. DEM wall time "
             f"{meta['wall_s']:.0f} s. Produced by `python benchmarks/seed000_wear_peaks.py`.", "",
             f"Seed angle = ours {result['shift_deg']:+.0f}° (113°, point B, on our toe). Peaks: the largest 5° "
             "bins in the seed's windows [113°, 170°] (a) and [243°, 302°] (b); SE over the revolutions.", "",
             "| curve | model | Maxa at (seed) | Maxa [mm³/h] | Maxb at (seed) | Maxb [mm³/h] | trough at (seed) | "
             "trough [mm³/h] | Maxb above trough [SE] | Maxb a local maximum | a / b | two peaks |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for part in ("total", "lifter", "shell"):
        for model in ("archard", "finnie"):
            c = result["curves"][f"{part}_{model}"]
            a, b, t = c["peaks"]["a"], c["peaks"]["b"], c["trough"]
            lines.append(f"| {part} | {model} | {a['seed_angle_deg']:.0f}° | {a['rate_m3_s'] * f:.4g} ± "
                         f"{a['se_m3_s'] * f:.2g} | {b['seed_angle_deg']:.0f}° | {b['rate_m3_s'] * f:.4g} ± "
                         f"{b['se_m3_s'] * f:.2g} | {t['seed_angle_deg']:.0f}° | {t['rate_m3_s'] * f:.4g} | "
                         f"{c['b_over_trough_se']:.1f} | {'yes' if c.get('b_is_local_maximum') else 'no'} | "
                         f"{c['a_over_b']:.1f} | {'yes' if c['two_peaks'] else 'no'} |")
    lines += ["", "![wear rate through a revolution](seed000_wear_peaks/wear_peaks.png)", ""]
    return "\n".join(lines)


def write_results(state: dict, sim: Simulation, a, out: Path) -> None:
    """Rewrite the report, its JSON and its plot from the revolutions measured so far."""
    from milltwin.dem.measure import toe_shoulder_deg

    toe, shoulder = toe_shoulder_deg(state["angle_hist"])
    revs = state["revs"]
    power = np.array([r["net_power_W"] for r in revs])
    result = analyse(revs, toe)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine.description(),
            "load": machine.load_average(), "threads": a.threads, "quick": a.quick, "particles": sim.n,
            "dt_s": sim.dt, "revolutions": len(revs), "net_power_W": float(power.mean()),
            "net_power_se_W": float(power.std(ddof=1) / math.sqrt(len(power))) if len(power) > 1 else float("nan"),
            "toe_deg": toe, "shoulder_deg": shoulder, "wall_s": state["wall_s"]}
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "result.json", json.dumps({"meta": meta, **result}, indent=1).encode())
    plot(result, out / "wear_peaks.png")
    md = report(result, meta)
    _atomic_write(out.with_suffix(".md"), md.replace("seed000_wear_peaks/", f"{out.name}/").encode())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--revolutions", type=int, default=4)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="CI-sized run (numbers not for quoting)")
    a = ap.parse_args(argv)
    if a.revolutions < 1:
        print(f"error: --revolutions = {a.revolutions}: must be at least 1", file=sys.stderr)
        return 2
    from tqdm import tqdm

    case = build_case(a.quick)
    out = OUT.with_name(OUT.name + "_quick") if a.quick else OUT
    part = out.with_name(out.name + ".partial")
    part.mkdir(parents=True, exist_ok=True)
    ck = part / "checkpoint.pkl"
    state = None
    if ck.exists():
        state = pickle.loads(ck.read_bytes())
        if state["case_hash"] != case.hash():
            state = None                               # another case: start again
    plan = plan_run(case)
    fraction = case.numerics.measure_revolutions
    steps_rev = int(round(fraction * 2 * math.pi / (case.speed_rad_s * plan.dt_s)))
    if state is None:
        sim = Simulation(case, threads=a.threads)
        state = {"case_hash": case.hash(), "sim": sim, "revs": [], "wall_s": 0.0, "spun_up": False}
    sim = state["sim"]
    total = (0 if state["spun_up"] else plan.settle_steps + plan.spin_up_steps) + steps_rev * (
        a.revolutions - len(state["revs"]))
    bar = tqdm(total=max(total, 0), unit="step", desc="seed 000 SAG slice", mininterval=2.0)
    t0 = time.perf_counter()

    def checkpoint():
        state["wall_s"] += time.perf_counter() - t0_box[0]
        t0_box[0] = time.perf_counter()
        _atomic_write(ck, pickle.dumps(state))

    t0_box = [t0]
    if not state["spun_up"]:
        settle_and_spin_up(sim, plan_run(case, time_step=sim.timestep), bar, case=case)
        state["spun_up"] = True
        checkpoint()
    sim.angle_hist[:] = 0.0
    while len(state["revs"]) < a.revolutions:
        state["revs"].append(measure_revolution(sim, case, fraction, bar))
        state["angle_hist"] = state.get("angle_hist", 0.0) + sim.angle_hist
        sim.angle_hist[:] = 0.0
        checkpoint()
        write_results(state, sim, a, out)
    bar.close()
    write_results(state, sim, a, out)            # also when the checkpoint already held every revolution
    print((out.with_suffix(".md")).read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
