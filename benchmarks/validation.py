"""Validation against the seeds' published figures: runs the DEM runs each row needs (or reuses them) and
writes ``docs/validation.md``, one row per published figure: the figure, the seed and its section, the paper's
value, milltwin's value with its standard error, the difference, the tolerance with its reason, and the verdict.

    python benchmarks/validation.py                 # full size -> docs/validation.md (resumable)
    python benchmarks/validation.py --quick --out out/validation_quick   # CI-sized runs; figures not meaningful

Finished runs are kept as JSON summaries under ``benchmarks/validation/results`` (``--out``/results with
``--quick``), named by the run and keyed by the case's content hash: a run whose case has not changed is
read back, a changed case runs again. The runs are serial, one thread each (``--threads`` for more).

Rows whose measurements come from another benchmark name its file; rows not measured yet say so (verdict
"not run") with what they need.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from milltwin.dem import MillCase  # noqa: E402
from milltwin.millbase import empirical  # noqa: E402
import _machine  # noqa: E402

CASES = ROOT / "scenarios" / "cases"
BENCH = ROOT / "benchmarks"

# Seed 003 Sec. 4.2.1: "average power consumption of 3.25 MW" for the 6 m drum (net, at the mill shell);
# 3.928 MW at the drive after bearing, gear and gearbox losses, against 4 MW measured.
MSHTS_NET_POWER_W = 3.25e6
MSHTS_POWER_TOLERANCE = 0.10
# grid of the DEM / Morrell cross-check (filling of the mill volume, fraction of critical speed)
GRID_FILLINGS = (0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60)   # to 0.60: the DEM's power still rises at 0.50
GRID_SPEEDS = (0.65, 0.70, 0.75, 0.80, 0.85)
GRID_ORDER = (0.75, 0.65, 0.85, 0.70, 0.80)     # the plant's speed line first, then the corners
# grid runs: the case's 1 s settle, one revolution of spin-up (seed 003 Sec. 4.2.1: steady after ~1.1 rev
# from rest, the first 0.25 rev a ramp) and one measured
GRID_NUMERICS = {"spin_up_revolutions": 1.0, "measure_revolutions": 1.0}
MAX_POWER_FILLING_TOLERANCE = 0.05


# ------------------------------------------------------------------------------------------------ runs
@dataclass
class Runner:
    """Runs a case once and keeps its summary (``store/<label>.json``), keyed by the case's hash."""
    store: Path
    threads: int = 1
    progress: bool = True
    stored_only: bool = False          # report from stored runs only: a missing grid run is a blank cell

    def __call__(self, label: str, case: MillCase, optional: bool = False, blocks: int = 1) -> dict | None:
        """The run's summary; with ``blocks`` > 1 the measuring window is repeated that many times back to
        back (each ``measure_revolutions`` long) and ``rec["blocks"]`` holds each block's power and wear, so
        that the wear gets a standard error from the spread of the block means."""
        from milltwin.dem import simulate
        from milltwin.dem.simulation import Simulation, measure

        path = self.store / f"{label}.json"
        h = case.hash()
        if path.exists():
            try:
                rec = json.loads(path.read_text())
                if rec.get("case_hash") == h and rec.get("block_count", 1) == blocks:
                    return rec
            except (OSError, json.JSONDecodeError):
                pass                                   # unreadable: run again
        if self.stored_only:
            if optional:
                return None
            raise SystemExit(f"validation: run {label} is not stored under {self.store} (run without --stored-only)")
        t0 = time.perf_counter()
        sim = Simulation(case, threads=self.threads)
        res = simulate(case, progress=self.progress, simulation=sim)
        rec = res.summary_dict()
        rec.pop("wear_profile", None)
        if blocks > 1:
            n = max(1, int(round(case.numerics.measure_revolutions * 2 * math.pi / case.speed_rad_s / sim.dt)))
            parts = [res] + [measure(sim, n) for _ in range(blocks - 1)]
            rec["block_count"] = blocks
            rec["blocks"] = [{"net_power_W": r.net_power_W, "wear_volume_rate_m3_s": r.wear_volume_rate_m3_s,
                              "wear_by_model": {m: {"total_m3_s": d["total_m3_s"], "by_region_m3_s": d["by_region_m3_s"]}
                                                for m, d in (r.wear_by_model or {}).items()}} for r in parts]
        rec.update(label=label, wall_clock_s=time.perf_counter() - t0,
                   finished_utc=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"), machine=machine())
        self.store.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(rec, indent=1, default=float))
        tmp.replace(path)
        return rec


def machine() -> str:
    return f"{_machine.description()}, load average {_machine.load_average()}"


def quick_numerics(case: MillCase) -> MillCase:
    """CI-sized settings: a short settle, spin-up and measuring window (figures not meaningful)."""
    return case.with_numerics(settle_s=0.3, spin_up_revolutions=0.25, spin_up_ramp_revolutions=0.1,
                              measure_revolutions=0.25)


# ----------------------------------------------------------------------------------------------- rows
@dataclass
class Row:
    figure: str
    source: str
    paper: str
    ours: str
    difference: str
    tolerance: str
    verdict: str              # pass / fail / not run / differs (a documented difference, no tolerance)
    note: str = ""


def pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def verdict(ok: bool) -> str:
    return "pass" if ok else "fail"


def parabola_peak(x, y) -> tuple[float, bool]:
    """Abscissa of the largest of ``y`` refined by the parabola through it and its two neighbours; the flag
    is False when the largest value is at an end of ``x`` (the peak lies outside the sampled range)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    k = int(np.argmax(y))
    if k == 0 or k == len(x) - 1:
        return float(x[k]), False
    a, b, c = np.polyfit(x[k - 1:k + 2], y[k - 1:k + 2], 2)
    return (float(-b / (2 * a)) if a < 0 else float(x[k])), True


def morrell_full_length_W(case: MillCase, filling: float, fraction_critical: float, bulk_density: float) -> float:
    return float(empirical.morrell_net_power_W(case.inside_diameter_m, case.full_length_m, filling,
                                               fraction_critical, bulk_density))


# the engine against the peer codes on the lab mill, and the same DEM against Morrell there
LIGGGHTS_LAB_POWER_W = (42.06, 0.69)      # benchmarks/peers/README.md: LIGGGHTS, same start positions and recipe


def engine_rows(run: Runner, quick: bool) -> tuple[list[Row], dict]:
    case = MillCase.from_toml(CASES / "lab_ball_mill_305.toml")
    if quick:
        case = quick_numerics(case)
    r = run("lab_ball_mill_305" + ("_quick" if quick else ""), case)
    P, se = r["net_power_W"], r["net_power_se_W"]
    ref, ref_se = LIGGGHTS_LAB_POWER_W
    morrell = r["reference_power_W"].get("morrell_W", float("nan"))
    return [
        Row("Lab mill Φ305 × 150 mm net power against LIGGGHTS (same start positions, law and recipe)",
            "seed 002 mill; peer run (benchmarks/peers)", f"{ref:.2f} ± {ref_se:.2f} W", f"{P:.2f} ± {se:.2f} W",
            pct(P / ref - 1), "3 %: the engine's agreement goal with its peers (2.3 standard errors of either)",
            verdict(abs(P / ref - 1) <= 0.03), f"{r['n_particles']} balls, {r['wall_clock_s']:.0f} s wall"),
        Row("Lab mill: the same DEM against Morrell's C-model", "Morrell (1996)", f"{morrell:.2f} W (Morrell)",
            f"{P:.2f} W", pct(P / morrell - 1), "none: a measured ratio, the scale of DEM against plant-fitted "
            "power models on a mill where the DEM agrees with its peers", "differs",
            "read with the MSHTS power rows"),
    ], {"lab_dem_over_morrell": P / morrell}


MSHTS_DRIVE_MEASURED_W = 4.0e6     # seed 003 Sec. 4.2.1: "the actual power consumption of the mill drive, 4 MW"


def drive_input_power_W(net_power_W: float, speed_rad_s: float) -> float:
    """Electrical input of the seed-003 main drive (drive_models: the fitted 4 MW motor under V/f, the
    0.98 gear) in steady state at mill speed ``speed_rad_s`` with a charge drawing ``net_power_W`` there
    (constant torque about that speed): the figure a plant's drive meter reads."""
    from milltwin.drive_models.drive import equilibrium, seed003_vf_drive, vf_drive
    from milltwin.drive_models.drivetrain import MillLoad

    P = seed003_vf_drive("reduced").params
    load = MillLoad(lambda w, J: net_power_W * w / speed_rad_s)
    system = vf_drive(P.motor, P.drivetrain, load, control=P.control, converter=P.converter, fidelity="reduced")
    u = [speed_rad_s, 0.42]
    y = dict(zip(system.outputs, system.output(0.0, equilibrium(system, u), u)))
    return float(y["electrical_power_W"])


# seed 003: power at the plant's operating point, the softening correction, the DEM / Morrell grid
def seed003_power(run: Runner, quick: bool, lab_ratio: float | None = None) -> tuple[list[Row], dict]:
    stiff = MillCase.from_toml(CASES / "mshts_5500x6500_slice.toml")
    soft = MillCase.from_toml(CASES / "mshts_5500x6500_slice_soft.toml")
    if quick:       # a thinner slice, a short window, and a 10 x softer "paper" case: checks the pipeline only
        stiff = quick_numerics(replace(stiff, slice_length_m=0.25).with_filling(0.42))
        stiff = replace(stiff, materials={k: replace(m, youngs_modulus_Pa=m.youngs_modulus_Pa / 100)
                                          for k, m in stiff.materials.items()})
        soft = quick_numerics(replace(soft, slice_length_m=0.25).with_filling(0.42))
    rs = run("mshts_plant_point_paper_stiffness", stiff)
    rf = run("mshts_plant_point_soft", soft)
    P, se = rs["net_power_full_length_W"], rs["net_power_full_length_se_W"]
    morrell = rs["reference_power_W"].get("morrell_full_length_W", float("nan"))
    hf = rs["reference_power_W"].get("hogg_fuerstenau_full_length_W", float("nan"))
    ok = abs(P / MSHTS_NET_POWER_W - 1) <= MSHTS_POWER_TOLERANCE
    P_drive = drive_input_power_W(P, stiff.speed_rad_s)
    morrell_nl = float(empirical.morrell_no_load_power_W(stiff.inside_diameter_m, stiff.full_length_m,
                                                         stiff.speed_rad_s / stiff.critical_speed_rad_s))
    morrell_gross = float(empirical.morrell_gross_power_W(morrell, morrell_nl))
    why = "" if ok else (
        f". Why it differs: 3.25 MW is not a plant measurement but the paper's own DEM section power scaled to 6 m "
        f"(Sec. 4.2.1); against the one measured figure, the drive's 4 MW, this DEM through the drive model gives "
        f"{P_drive / 1e6:.3f} MW ({pct(P_drive / MSHTS_DRIVE_MEASURED_W - 1)}) and Morrell's gross power "
        f"{morrell_gross / 1e6:.3f} MW (rows below). Further: the softening is not the cause ({pct(rf['net_power_full_length_W'] / P - 1)}, row below); "
        f"the charge reading is not, by itself (Morrell on the same charge {pct(morrell / MSHTS_NET_POWER_W - 1)}, "
        f"Hogg-Fuerstenau {pct(hf / MSHTS_NET_POWER_W - 1)} of the plant); the DEM draws {P / morrell:.2f} x Morrell "
        "here" + (f" and {lab_ratio:.2f} x on the lab mill, where it agrees with LIGGGHTS (row above) and LAMMPS (42.08 W, benchmarks/peers)"
                  if lab_ratio else "") + ": the gap is the DEM's against the plant-fitted models, on both mills; "
        "its likeliest cause, not measured here, is the dry-sphere contact model (no slurry, the ore's mass carried "
        "on steel spheres) against the wet plant charges those models were fitted to")
    rows = [
        Row("MSHTS 5500 x 6500 net power at 13.69 rpm, ball loading 0.42, ore in the bed's voids, 6 m drum "
            "(DEM at the paper's E = 2e11 Pa)", "seed 003 Sec. 4.2.1", "3.25 MW",
            f"{P / 1e6:.3f} ± {se / 1e6:.3f} MW", pct(P / MSHTS_NET_POWER_W - 1),
            "10 %: the plant's net power is itself derived (3.928 MW computed at the drive against 4 MW "
            "measured, 2 %), the charge's ore is carried as mass on spheres, and the slice has no end walls",
            verdict(ok),
            f"{rs['n_particles']} balls in a {rs['slice_length_m']:.2f} m slice, {rs['charge_mass_kg'] / 1e3:.1f} t "
            f"(balls + ore), bulk filling {rs['filling_fraction']:.3f}, toe {rs['toe_angle_deg']:.0f}°, shoulder "
            f"{rs['shoulder_angle_deg']:.0f}°; {rs['wall_clock_s'] / 60:.0f} min wall ({rs['machine']})" + why),
        Row("MSHTS 5500 x 6500 drive input power at 13.69 rpm: the DEM's net power (paper stiffness) through the "
            "seed-003 drive model (4 MW motor under V/f, 0.98 gear)", "seed 003 Sec. 4.2.1 (measured)", "4.0 MW",
            f"{P_drive / 1e6:.3f} MW", pct(P_drive / MSHTS_DRIVE_MEASURED_W - 1),
            "10 %: a single plant reading, the drive model's efficiency fitted to the motor's nameplate",
            verdict(abs(P_drive / MSHTS_DRIVE_MEASURED_W - 1) <= MSHTS_POWER_TOLERANCE),
            "the one measured power figure of seed 003. Its 3.25 MW (row above) is not a measurement: the paper "
            "scales its own DEM section power to the 6 m drum and adds losses to reach 3.928 MW at the drive "
            "(Sec. 4.2.1), i.e. a drive-train efficiency of 0.83, where the drive model has "
            f"{P / P_drive:.3f} at this load"),
        Row("Morrell's C-model gross (motor) power at the same charge: no-load power + 1.26 x net",
            "seed 003 Sec. 4.2.1 (measured); Morrell (1996)", "4.0 MW", f"{morrell_gross / 1e6:.3f} MW",
            pct(morrell_gross / MSHTS_DRIVE_MEASURED_W - 1), "10 %, as the drive row",
            verdict(abs(morrell_gross / MSHTS_DRIVE_MEASURED_W - 1) <= MSHTS_POWER_TOLERANCE),
            f"no-load power {morrell_nl / 1e3:.0f} kW (Morrell's 1.68 D^2.05 (phi L)^0.82 kW, D = "
            f"{stiff.inside_diameter_m:.3f} m, L = {stiff.full_length_m:g} m); k = 1.26, Morrell's lumped calibration "
            "of industrial motor power"),
        Row("Morrell's C-model net power at the same charge (mass and bulk filling of the DEM case)",
            "seed 003 Sec. 4.2.1; Morrell (1996)", "3.25 MW", f"{morrell / 1e6:.3f} MW",
            pct(morrell / MSHTS_NET_POWER_W - 1), "10 %, as the DEM row",
            verdict(abs(morrell / MSHTS_NET_POWER_W - 1) <= MSHTS_POWER_TOLERANCE),
            "empirical check of the charge reading: the cylindrical part only, no slurry pool"),
        Row("Hogg-Fuerstenau net power at the same charge (dynamic angle of repose 35°)",
            "seed 003 Sec. 4.2.1; Hogg & Fuerstenau (1972)", "3.25 MW", f"{hf / 1e6:.3f} MW",
            pct(hf / MSHTS_NET_POWER_W - 1), "10 %, as the DEM row",
            verdict(abs(hf / MSHTS_NET_POWER_W - 1) <= MSHTS_POWER_TOLERANCE), "empirical check, as above"),
        Row("Softening: net power with steel E = 1e9 Pa (the table's case) against the paper's 2e11 Pa",
            "seed 003 Table 1 (E)", f"{P / 1e6:.3f} MW (paper stiffness, row above)",
            f"{rf['net_power_full_length_W'] / 1e6:.3f} ± {rf['net_power_full_length_se_W'] / 1e6:.3f} MW",
            pct(rf["net_power_full_length_W"] / P - 1),
            "5 %: the surrogate table's net-power target (hold-out median 3 %) must not be spent on the softening",
            verdict(abs(rf["net_power_full_length_W"] / P - 1) <= 0.05),
            f"time step {rf['dt_s']:.2e} s against {rs['dt_s']:.2e} s: {rs['dt_s'] and rf['dt_s'] / rs['dt_s']:.1f} x fewer steps"),
    ]
    return rows, {"stiff": rs, "soft": rf}


def seed003_grid(run: Runner, quick: bool) -> tuple[list[Row], dict]:
    soft = MillCase.from_toml(CASES / "mshts_5500x6500_slice_soft.toml").with_numerics(**GRID_NUMERICS)
    fills, speeds = GRID_FILLINGS, GRID_SPEEDS
    if quick:
        soft = quick_numerics(replace(soft, slice_length_m=0.25))
        fills, speeds = (0.30, 0.40, 0.50), (0.75,)
    dem_W = np.full((len(speeds), len(fills)), np.nan)
    mor_W = np.full_like(dem_W, np.nan)
    se_W = np.full_like(dem_W, np.nan)
    order = [s for s in GRID_ORDER if s in speeds] + [s for s in speeds if s not in GRID_ORDER]
    for s in order:
        i = speeds.index(s)
        for j, J in enumerate(fills):
            case = soft.with_filling(J).with_speed(fraction_critical=s)
            r = run(f"mshts_soft_s{s:.2f}_J{J:.2f}", case, optional=True)
            if r is None:
                continue
            dem_W[i, j] = r["net_power_full_length_W"]
            se_W[i, j] = r["net_power_full_length_se_W"]
            mor_W[i, j] = r["reference_power_W"]["morrell_full_length_W"]   # the run's own charge (mass, filling)
    rows = []
    fine = np.linspace(min(fills), max(fills), 501)
    rho = soft.charge_bulk_density_kg_m3()      # the same at every filling: the ore stays in the voids
    for i, s in enumerate(speeds):
        have = np.isfinite(dem_W[i])
        if have.sum() < 3:
            rows.append(Row(f"Filling of maximum net power at {s:.2f} of critical (DEM against Morrell's C-model)",
                            "seed 003 mill; Morrell (1996)", "-", "-", "-", "0.05 of the mill volume", "not run",
                            f"{int(have.sum())} of {len(fills)} grid runs stored"))
            continue
        Jd, inside = parabola_peak(np.asarray(fills)[have], dem_W[i][have])
        inside = inside and bool(have.all())
        pm = np.array([morrell_full_length_W(soft, J, s, rho) for J in fine])
        fin = np.isfinite(pm)                   # the C-model's charge geometry has no solution at high J and low speed
        k = int(np.argmax(np.where(fin, pm, -np.inf)))
        Jm = float(fine[k])
        m_inside = 0 < k < len(fine) - 1 and fin[k + 1]
        ok = inside and m_inside and abs(Jd - Jm) <= MAX_POWER_FILLING_TOLERANCE
        rows.append(Row(f"Filling of maximum net power at {s:.2f} of critical (DEM against Morrell's C-model)",
                        "seed 003 mill; Morrell (1996)",
                        f"{Jm:.3f} (Morrell)" + ("" if m_inside else " (at the end of its range)"),
                        f"{Jd:.3f}" + ("" if inside else " (at the end of the stored DEM runs)"),
                        f"{Jd - Jm:+.3f}", "0.05 of the mill volume: the grid spacing", verdict(ok),
                        "DEM peak refined by a parabola through the largest grid value and its neighbours"))
    ratio = dem_W / mor_W
    return rows, {"fillings": list(fills), "speeds": list(speeds), "dem_W": dem_W.tolist(), "dem_se_W": se_W.tolist(),
                  "morrell_W": mor_W.tolist(), "ratio": ratio.tolist()}


# seed 004: coarse grain l = 3 with the calibrated friction against l = 1
def seed004_coarse_grain(run: Runner, quick: bool) -> tuple[list[Row], dict]:
    sys.path.insert(0, str(BENCH))
    from dem_coarse_grain import sag_slice  # the benchmark's SAG-type slice
    from milltwin.dem.coarse_grain import coarse_grain

    base = sag_slice(quick)
    # l = 3 is cheap (129 particles): measured over 10 revolutions instead of one, so that its window's noise
    # does not decide the row; the run-time ratio is taken per measured revolution
    revs = 10.0
    cg_same = coarse_grain(base, 3.0, stiffness="kept")      # seed 004's recipe (kt_cg = kt_o); the l = 1 recipe: the run-time ratio
    cg = cg_same.with_numerics(measure_revolutions=revs * base.numerics.measure_revolutions)
    cg_fs = replace(cg, pairs={k: replace(p, sliding_friction=0.10) for k, p in cg.pairs.items()})
    r1 = run("sag_type_l1_fs0.5" + ("_quick" if quick else ""), base)
    r3 = run("sag_type_l3_fs0.10" + ("_quick" if quick else ""), cg_fs)
    r3o = run("sag_type_l3_fs0.5" + ("_quick" if quick else ""), cg)
    r3t = run("sag_type_l3_fs0.5_timing" + ("_quick" if quick else ""), cg_same)
    w = lambda r: r["wear_by_model"]["shear_impact"]["total_m3_s"]
    t1, t3 = r1["wall_s"], r3t["wall_s"]
    ratio, ratio_o = w(r3) / w(r1), w(r3o) / w(r1)
    why = ""
    if abs(ratio - 1) > 0.2 and abs(ratio_o - 1) <= 0.2:
        why = (f"; at the original fs = 0.5 the l = 3 wear is {ratio_o:.2f} of l = 1: this engine's coarse-grain "
               "wear (W = E_shear / (4 l p), kt_cg = kt_o) needs no friction correction, and lowering fs removes "
               "shear work it does not over-predict (seed 004's own l = 3 over-predicted the liner's energy "
               "dissipation by more than 1.67 x, Fig. 5a, which its fs = 0.10 offsets)")
    rows = [
        Row("Coarse grain l = 3 with the calibrated sliding friction fs = 0.10: total liner wear rate against l = 1",
            "seed 004 Sec. 3.1, Fig. 2 (Case 2)", "1.0 (normalised; Case 2 the most accurate)",
            f"{ratio:.3f}", pct(ratio - 1), "20 %: Fig. 2's spread between its best cases",
            verdict(abs(ratio - 1) <= 0.2),
            "SAG-type 1 m slice of benchmarks/dem_coarse_grain.py (linear springs, shear-impact wear, 500 HV), "
            "fs = 0.10 on every pair at l = 3, restitution as at l = 1; l = 3 measured over 10 revolutions, "
            "l = 1 over one" + why),
        Row("Coarse grain l = 3 at the original friction fs = 0.5: total liner wear rate against l = 1",
            "seed 004 Sec. 3.1 (the uncalibrated set)", "over-predicted in the paper", f"{ratio_o:.3f}",
            pct(ratio_o - 1), "20 %, as above", verdict(abs(ratio_o - 1) <= 0.2), "the same slice and recipe"),
        Row("Coarse grain l = 3: run time against l = 1", "seed 004 Sec. 4 (Case 2)", "0.0196",
            f"{t3 / t1:.4f}", f"{t3 / t1 / 0.0196:.2f} x the paper's ratio",
            "at most the paper's ratio", verdict(t3 / t1 <= 0.0196),
            f"{r1['n_particles']} -> {r3['n_particles']} particles, dt {r1['dt_s']:.2e} -> {r3['dt_s']:.2e} s; "
            f"DEM wall times {t1:.1f} s and {t3:.2f} s, the same recipe, one thread ({r1['machine']}; "
            "indicative on a loaded machine)"),
    ]
    return rows, {"l1": {"wear_m3_s": w(r1), "wall_s": t1}, "l3_fs010": {"wear_m3_s": w(r3), "wall_s": r3["wall_s"]},
                  "l3_fs05": {"wear_m3_s": w(r3o), "wall_s": r3o["wall_s"]}}


# rows from other benchmarks' committed measurements, and the steel table
# seed 002: the lab mill's four charges and three lifter heights, each measured in blocks for the wear's SE
SEED002_RUNS = (("Φ10", "lab_ball_mill_305"), ("Φ20", "lab_ball_mill_305_phi20"), ("EQM", "lab_ball_mill_305_eqm"),
                ("OEM", "lab_ball_mill_305_oem"), ("Φ10, 25 mm", "lab_ball_mill_305_h25"),
                ("Φ10, 30 mm", "lab_ball_mill_305_h30"))
SEED002_BLOCKS = 8          # one revolution each, back to back after the case's spin-up


def _separated(a, b, sa, sb) -> bool:
    """Two means differ by more than twice the standard error of their difference (about 95 %)."""
    return abs(a - b) > 2.0 * math.hypot(sa, sb)


def seed002(run: Runner, quick: bool) -> tuple[list[Row], dict]:
    """Seed 002's wear figures on the lab mill: Archard with the paper's K = 3e-6 m^3/J (Sec. 2.2) and
    Finnie (500 HV, assumed), each case measured over ``SEED002_BLOCKS`` one-revolution blocks, so that the
    wear rate has a standard error (block means)."""
    from milltwin.dem.case import WearSettings

    wear = WearSettings(models=("archard", "finnie"), archard_k_m3_per_J=3e-6, liner_hardness_HV=500.0)
    res = {}
    for label, name in SEED002_RUNS:
        c = replace(MillCase.from_toml(CASES / f"{name}.toml"), wear=wear)
        c = quick_numerics(c) if quick else c.with_numerics(measure_revolutions=1.0)
        blocks = 2 if quick else SEED002_BLOCKS
        r = run(f"seed002_{name}" + ("_quick" if quick else ""), c, blocks=blocks)
        per = np.array([b["wear_by_model"]["archard"]["total_m3_s"] for b in r["blocks"]])
        lead = np.array([b["wear_by_model"]["archard"]["by_region_m3_s"]["lifter_leading_face"] for b in r["blocks"]])
        trail = np.array([b["wear_by_model"]["archard"]["by_region_m3_s"]["lifter_trailing_face"] for b in r["blocks"]])
        res[label] = {"mean": float(per.mean()), "se": float(per.std(ddof=1) / math.sqrt(per.size)),
                      "blocks": per.size, "lead_over_trail": float(lead.sum() / trail.sum()),
                      "wall_s": r["wall_clock_s"], "particles": r["n_particles"]}
    f = 3.6e12      # m^3/s -> mm^3/h
    charges = ("EQM", "Φ20", "OEM", "Φ10")
    ours = sorted(charges, key=lambda c: -res[c]["mean"])
    order = " > ".join(ours)
    pairs = list(zip(ours[:-1], ours[1:]))
    sep = [_separated(res[a]["mean"], res[b]["mean"], res[a]["se"], res[b]["se"]) for a, b in pairs]
    sep_txt = "; ".join(f"{a}/{b} {'separated' if ok else 'not separated'} "
                        f"({(res[a]['mean'] - res[b]['mean']) / math.hypot(res[a]['se'], res[b]['se']):.1f} SE)"
                        for (a, b), ok in zip(pairs, sep))
    paper = "EQM > Φ20 > OEM > Φ10"
    h = [res[k] for k in ("Φ10", "Φ10, 25 mm", "Φ10, 30 mm")]
    trend = ("decreases" if h[0]["mean"] > h[1]["mean"] > h[2]["mean"] else
             "increases" if h[0]["mean"] < h[1]["mean"] < h[2]["mean"] else "is not monotonic")
    h_sep = all(_separated(x["mean"], y["mean"], x["se"], y["se"]) for x, y in zip(h[:-1], h[1:]))
    lt = [res[c]["lead_over_trail"] for c in charges]
    n = res["Φ10"]["blocks"]
    rows = [
        Row("Liner wear ranking of the four charges (20 mm lifters)", "seed 002 Sec. 5.2-5.3, Figs. 4-5; Sec. 6 (2)",
            paper, order, "same" if order == paper else "order differs",
            "the same order, each neighbouring pair separated by 2 standard errors", 
            verdict(order == paper and all(sep)),
            "Archard wear rates " + ", ".join(f"{c} {res[c]['mean'] * f:.4g} ± {res[c]['se'] * f:.2g}" for c in charges)
            + f" mm³/h (K = 3e-6 m³/J; {n} one-revolution blocks each, SE of the block means); " + sep_txt
            + (". The seed's own EQM is 'slightly higher' than its Φ20, which it calls 'inconsistent with the theory' "
               "that larger balls wear the liner more (Sec. 5.2); here the Φ20 charge wears most, as that theory has "
               "it, and the other ranks agree. The seed's wear is the volume its Rocky geometry lost over 90 s with "
               "the liner moving as it wore (Sec. 4, 5.2); milltwin's the rate on the new liner"
               if order != paper else "")),
        Row("Wear against lifter height 20/25/30 mm, Φ10 charge", "seed 002 Sec. 5.2, Fig. 4",
            "decreases with height", trend + ("" if h_sep else " (steps within 2 SE)"),
            "same" if trend == "decreases" else "trend differs", "the same trend, steps separated by 2 SE",
            verdict(trend == "decreases" and h_sep),
            "Archard " + " / ".join(f"{x['mean'] * f:.4g} ± {x['se'] * f:.2g}" for x in h) + " mm³/h"
            + ("" if trend == "decreases" else
               f" ({100 * (h[1]['mean'] / h[0]['mean'] - 1):+.1f} % and {100 * (h[2]['mean'] / h[1]['mean'] - 1):+.1f} % "
               "per 5 mm). Not explained here: the seed's trend depends on the charge (its Φ20 charge's wear falls then "
               "rises with height, Sec. 5.2), its wear is the volume its geometry lost over 90 s with the liner moving "
               "as it wore, milltwin's the rate on the new liner; the two were not run side by side")),
        Row("Facing (leading) side of the lifter wears more than its back", "seed 002 Sec. 5.3, Fig. 5",
            "leading > trailing", "leading / trailing " + ", ".join(f"{x:.2f}" for x in lt),
            "same" if min(lt) > 1 else "differs", "ratio > 1 for every charge", verdict(min(lt) > 1),
            "Archard, all blocks together"),
    ]
    return rows, res


def profile_shape_rows() -> list[Row]:
    """The worn lifter shape of the seed 004 mill against the field (benchmarks/profile_shape.py's campaigns)."""
    d = json.loads((BENCH / "profile_shape.json").read_text())
    f = d["field"]
    rows = []
    for label in ("l = 3", "l = 2", "l = 1"):
        c = d["campaign"].get(label)
        if c is None:
            continue
        a = c["geometry_leading_deg_at_field_height"]
        ok = math.isfinite(a) and abs(a - f["face_deg"]) <= 5.0
        rows.append(Row(
            f"Leading-face angle of the worn lifter at the measured end height {1e3 * f['height_m']:.0f} mm "
            f"(new {1e3 * f['height_new_m']:.0f} mm, {f['face_new_deg']:.0f}°), DEM wear campaign at coarse grain {label}",
            "seed 004 mill; field: " + f["source"], f"{f['face_deg']:.1f}° after {f['hours']:.0f} h",
            f"{a:.1f}°" if math.isfinite(a) else "not reached", f"{a - f['face_deg']:+.1f}°" if math.isfinite(a) else "-",
            "5°: the goal for the profile shape", verdict(ok) if math.isfinite(a) else "fail",
            "benchmarks/profile_shape.md (" + d["date_utc"] + "): the exact-offset node scheme and the face read from "
            "the shape; the DEM wear rounds both top corners. Coarse graining is not the cause: the face steepens "
            "as fast or faster at l = 2 and l = 1 (the case's own particles). No second field record of height and "
            "face angle against hours was found in the sources available here (Banisi & Hadizadeh 2007, "
            "Rezaeizadeh et al. 2010 and Toor et al. 2013 are named in profile_shape.md, their data not)"))
    return rows


def seed000_rows() -> list[Row]:
    rows = []
    f = BENCH / "seed000_wear_peaks" / "result.json"
    if f.exists():
        d = json.loads(f.read_text())
        m = d["meta"]
        for part, label, names in (("total", "circumferential wear-rate peaks of the shell liner", "Maxa > Maxb"),
                                   ("lifter", "wear-rate peaks of the lifter bars", "Ma > Mb")):
            desc = {}
            for model in ("finnie", "archard"):
                c = d["curves"][f"{part}_{model}"]
                a, b = c["peaks"]["a"], c["peaks"]["b"]
                desc[model] = (f"{model}: {a['seed_angle_deg']:.0f}° and {b['seed_angle_deg']:.0f}°, a / b = "
                               f"{c['a_over_b']:.0f}, the second {c['b_over_trough_se']:.1f} SE above the trough",
                               bool(c["two_peaks"]))
            ok = desc["finnie"][1]
            rows.append(Row(
                f"Two {label} ({names}): a first peak in [113°, 170°] after the toe and a second in [243°, 302°] "
                "before the charge leaves the liner (seed's angles), with the seed's Finnie wear", "seed 000 Sec. 4.3, Figs. 11-12",
                f"two peaks, {names.split(' > ')[0]} dominant", desc["finnie"][0] + "; " + desc["archard"][0],
                "two peaks" if ok else "one peak resolved",
                "the second a local maximum above the trough by 2 standard errors of the revolutions", verdict(ok),
                f"benchmarks/seed000_wear_peaks.md ({m['date']}): each liner segment's wear filed under its position "
                f"every 2° of rotation, {m['revolutions']} revolutions measured after one of spin-up, E softened to "
                f"3e8 Pa, {m['particles']} particles; the seed's angle placed with its 113° (point B) on our toe "
                f"({m['toe_deg']:.0f}° from the bottom); the case's liner and charge are assumed where seed 000's "
                "Tables 2-4 are missing from the text. The verdict is on Finnie's model, the seed's (Archard's beside "
                "it); the second peak is one to two orders of magnitude below the first here (the seed's Fig. 11 "
                "gives no ratio) and shows best on the flat liner, where the seed found it \"not obvious\""))
    else:
        text = (BENCH / "dem_wear_sag.md").read_text()
        peaks = [ln for ln in text.splitlines() if ln.startswith("archard peaks")]
        rows.append(Row("Two circumferential wear-rate peaks (Maxa > Maxb) and two lifter wear-rate peaks (Ma > Mb)",
                        "seed 000 Sec. 4, Figs. 8-10", "two peaks", peaks[0].split(":", 1)[1].strip() if peaks else "?",
                        "one peak", "two peaks resolved", "fail",
                        "benchmarks/dem_wear_sag.md: one revolution measured; run benchmarks/seed000_wear_peaks.py"))
    f = BENCH / "seed000_stress" / "result.json"
    if f.exists():
        d = json.loads(f.read_text())
        pk = sorted(d["peaks"], key=lambda p: p["seed_angle_deg"])
        a_ok = len(pk) == 2 and abs(pk[0]["seed_angle_deg"] - 120) <= 15 and abs(pk[1]["seed_angle_deg"] - 150) <= 15
        ok = a_ok and pk[1]["von_mises_MPa"] > pk[0]["von_mises_MPa"]
        rows.append(Row("Liner stress through a revolution: peaks at A near 120° (impact) and B near 150° (grinding "
                        "zone), B the larger", "seed 000 Sec. 4.4, Fig. 14", "A ~120°, B ~150°, B > A",
                        "; ".join(f"{p['seed_angle_deg']:.0f}°: {p['von_mises_MPa']:.2f} MPa" for p in pk),
                        "as the seed" if ok else "differs", "each peak within 15° (the seed reads \"near\"; our angle "
                        "placed by the toe, 2° steps), B above A", verdict(ok),
                        f"benchmarks/seed000_stress.md ({d['date']}): the DEM's loads on lifter 0's pitch every 2° for one "
                        f"revolution, plane-strain FEM of {d.get('pitches', 1)} lifter pitch(es), the middle one read"
                        + (" (its neighbours loaded by the same loads a pitch of rotation apart, so its cuts are "
                           "restrained: with one pitch the free cut put peak A at the section's edge, 0.52 against "
                           "0.44 MPa)" if d.get("pitches", 1) > 1 else "")
                        + f" ({d['elements']} quadratic triangles, {1e3 * d['mesh_size_m']:.0f} mm on the middle pitch, "
                        "steel, back face fixed"
                        + (f", von Mises averaged over a {1e3 * d['average_radius_m']:.0f} mm disc" if d.get("average_radius_m")
                           else "") + "); the two largest von Mises peaks at least 15° apart; the case's liner "
                        "is assumed (seed 000's Tables 2-4 are not in the text). The stresses are means over 2° of "
                        "rotation (0.03 s) of one revolution, not the instantaneous impacts the seed's Fig. 14 shows"))
        c = d["corr_stress_wear"]
        rows.append(Row("The liner's stress follows its wear through the revolution", "seed 000 Sec. 4.4",
                        "\"the stress distribution matched the wear distribution\"",
                        f"correlation {c:.2f} (largest von Mises against Archard shear power of the section, 180 instants)",
                        "-", "a correlation above 0.7 (a match read as a strong linear relation)", verdict(c > 0.7),
                        f"the same run; against the normal load {d['corr_stress_normal_load']:.2f}. Cost: FEM "
                        f"{d['fem_s']:.1f} s against the DEM's {d['dem_s']:.0f} s ({100 * d['fem_s'] / d['dem_s']:.1f} %; "
                        "goal at most 10 %)"))
    rows.append(Row("Flat-liner shapes YS, GJ1, GJ2: volume loss GJ2 > YS > GJ1 and M_GJ2 > M_YS > M_GJ1",
                    "seed 000 Sec. 5, Fig. 15, Tables 5-6", "GJ2 > YS > GJ1", "-", "-", "the same order", "not run",
                    "the three shapes are drawn only in Fig. 15 and the text gives none of their dimensions (\"the total "
                    "width and height unchanged\"; Tables 2-6 carry no values in the text), nor the mill's speed and "
                    "filling; the text gives the orderings only (GJ1 -10.6 %, GJ2 +9.5 % total wear against YS)"))
    return rows


def closed_mill_rows() -> list[Row]:
    """The lab mill closed by flat ends against LIGGGHTS (benchmarks/dem_closed_mill.py)."""
    f = BENCH / "dem_closed_mill.json"
    if not f.exists():
        return [Row("Closed lab mill (flat end walls) net power against LIGGGHTS", "seed 002 mill; peer run", "-", "-",
                    "-", "3 %", "not run", "run benchmarks/dem_closed_mill.py")]
    rows_ = json.loads(f.read_text())["rows"]
    lig = next(r for r in rows_ if r["code"].startswith("LIGGGHTS"))
    out = []
    for r in rows_:
        if r is lig:
            continue
        rel = r["power_W"] / lig["power_W"] - 1.0
        out.append(Row(f"Closed lab mill (frictionless flat end walls, no periodic axis) net power against LIGGGHTS, "
                       f"{'the drum as a triangle mesh' if 'mesh' in r['code'] else 'the drum as the 2D liner'}",
                       "seed 002 mill; peer run (benchmarks/dem_closed_mill.py)",
                       f"{lig['power_W']:.2f} ± {lig['power_se_W']:.2f} W", f"{r['power_W']:.2f} ± {r['power_se_W']:.2f} W",
                       pct(rel), "3 %: the engine's agreement goal with its peers", verdict(abs(rel) <= 0.03),
                       "the same start positions, law and recipe; Finnie wear shares shell / leading / top / trailing "
                       + " / ".join(f"{100 * r['shares'][k]:.0f}" for k in ("shell", "lifter_leading_face", "lifter_top",
                                                                             "lifter_trailing_face"))
                       + " % against LIGGGHTS' " + " / ".join(f"{100 * lig['shares'][k]:.0f}" for k in (
                           "shell", "lifter_leading_face", "lifter_top", "lifter_trailing_face")) + " %"))
    return out


MESH_CONTACT_FIXES_UTC = "2026-12-25 10:12"   # the last of the mesh-contact fixes (BENCHMARKS.md, 2026-12-25)


def seed001_rows() -> list[Row]:
    """The 1:10 Vertimill (benchmarks/vertimill.py, benchmarks/vertimill_campaign.py)."""
    rows = []
    f = BENCH / "vertimill.json"
    case_note = ("scenarios/cases/vertimill_vtm1500_1to10.toml: screw 330 mm, 80 % filling, Table 2's contact values; "
                 "the chamber, pitch, turns and the 15 mm balls assumed (not in the text), E softened to 1e9 Pa")
    if f.exists():
        d = json.loads(f.read_text())
        r = sorted(d["rows"], key=lambda x: x["rpm"])
        P = [x["net_power_W"] for x in r]
        se = [x["net_power_se_W"] for x in r]
        ok = all(_separated(P[k + 1], P[k], se[k + 1], se[k]) and P[k + 1] > P[k] for k in range(len(P) - 1))
        rows.append(Row("Power rises with the agitator speed (87, 130, 190 rpm)", "seed 001 Sec. 4.1.2, Fig. 12",
                        "rises", " / ".join(f"{p:.0f} ± {s:.0f} W" for p, s in zip(P, se)), "rises" if ok else "does not",
                        "each step up by 2 standard errors", verdict(ok), "benchmarks/vertimill.md; " + case_note
                        + (". Measured before the mesh-contact fixes of 2026-12-25 (flat features of the shaft's cap, "
                           "faces at a shallow kink counted once, room for 10 contacts: BENCHMARKS.md)"
                           if d.get("measured_utc", "2026-12-20") < MESH_CONTACT_FIXES_UTC else "")))
        v = [x["mean_speed_m_s"] for x in r]
        ok = all(v[k + 1] > v[k] for k in range(len(v) - 1))
        rows.append(Row("The media's mean speed rises with the agitator speed", "seed 001 Sec. 4.1.2, Fig. 12",
                        "rises", " / ".join(f"{x:.3f}" for x in v) + " m/s", "rises" if ok else "does not",
                        "the same order", verdict(ok), "the mean over the charge at the end of the window"))
        ratio = [x["parts"]["base"]["depth_rate_m_s"] / x["parts"]["intermediate"]["depth_rate_m_s"] for x in r]
        ok = all(q > 1.0 for q in ratio)
        # the same ratio (of the parts' wear rates) against the media filling, at 87 rpm on the new screw
        fg = BENCH / "vertimill_grid.json"
        # (per unit area, as the row: the new screw's part areas of benchmarks/vertimill.py)
        area = r[0]["parts"]["intermediate"]["area_m2"] / r[0]["parts"]["base"]["area_m2"]
        by_fill = sorted([(x["filling_fraction"], area * x["base_wear_m3_s"] / x["intermediate_wear_m3_s"])
                          for x in (json.loads(fg.read_text())["rows"] if fg.exists() else [])
                          if x.get("rpm") == 87.0 and x.get("step") == 0 and "base_wear_m3_s" in x])
        if by_fill and all(abs(J - 0.8) > 1e-9 for J, _ in by_fill):
            by_fill = sorted(by_fill + [(0.8, ratio[0])])           # (the case's own filling: this row's)
        fill_note = ("; against the filling at 87 rpm it is " + " / ".join(
            f"{q:.2f} at {100 * J:.0f} %" for J, q in by_fill) + " (benchmarks/vertimill_grid.md): the intermediate "
            "turn's share grows as the bed covers more of it, so the assumed chamber height, pitch and turns set "
            "this ratio" if by_fill else "")
        rows.append(Row("The base liner (the screw's first turn) wears faster than the intermediate (second turn)",
                        "seed 001 Sec. 4.2.4, Figs. 18-19", f"faster (plant: 64.5 % against 33 % worn at 3000 h, "
                        f"{d['plant_ratio']:.2f} x)", " / ".join(f"{q:.2f} x" for q in ratio) + " at 87 / 130 / 190 rpm",
                        "faster" if ok else "slower", "ratio > 1 at every speed", verdict(ok),
                        "worn depth per hour (Archard) over each turn's surface, new screw. "
                        + ("" if ok else "The ratio falls as the speed rises, as the seed's DEM found the speed to "
                           "raise the intermediate part's wear most (Sec. 4.2.4), but here the intermediate turn wears "
                           "faster at every speed. Why is not established: the case's chamber, pitch and turns are "
                           "assumed (the text gives the screw diameter and the 80 % filling only), and with them "
                           "the bed's surface stands just above the screw's top, where media lifted in the centre "
                           "turn outwards over the upper flight; the base turn sits in the slow zone above the "
                           "floor (the seed's \"dead zone\", Sec. 4.1.1). Dry media, no slurry, as the seed" + fill_note)))
    else:
        rows.append(Row("Power rises with the agitator speed; the base liner wears faster than the intermediate",
                        "seed 001 Sec. 4.1.2, 4.2.4", "rises; faster", "-", "-", "-", "not run",
                        "run benchmarks/vertimill.py; " + case_note))
    f = BENCH / "vertimill_campaign" / "meshes" / "mesh_wear_00.csv"
    if f.exists():
        import pandas as pd
        import tomllib

        spec = next(m for m in tomllib.loads((CASES / "vertimill_vtm1500_1to10.toml").read_text())["mesh"]
                    if m.get("shape") == "screw")["screw"]
        t = pd.read_csv(f)
        t = t[t["mesh"] == "screw_flight"]
        r = np.hypot(t["x_m"], t["y_m"]).to_numpy()
        w, a, z = t["wear_archard_m3_s"].to_numpy(), t["area_m2"].to_numpy(), t["z_m"].to_numpy()
        r_in, r_out = 0.5 * spec["shaft_diameter_m"], 0.5 * spec["outer_diameter_m"]
        outer = r > r_in + 2.0 / 3.0 * (r_out - r_in)
        top = z.max()
        low = z < z.min() + 0.25 * (top - z.min())
        hot = int(np.argmax(w / a))
        ok = w[outer].sum() / w.sum() > a[outer].sum() / a.sum()
        rows.append(Row("Wear concentrates at the outer edge and the bottom of the screw", "seed 001 Sec. 2, Figs. 4, 20",
                        "outer edge and bottom", f"outer third of the flight's radius: {100 * w[outer].sum() / w.sum():.0f} % "
                        f"of the wear on {100 * a[outer].sum() / a.sum():.0f} % of its surface; lowest quarter of its height: "
                        f"{100 * w[low].sum() / w.sum():.0f} % on {100 * a[low].sum() / a.sum():.0f} %; the largest worn depth "
                        f"rate at r = {r[hot]:.3f} m, z = {z[hot]:.3f} m (the flight's leading end above the floor)",
                        "outer edge: yes; bottom: at the flight's leading end only" if ok else "not at the outer edge",
                        "more wear than surface share in the outer third", verdict(ok),
                        "new screw at 87 rpm (benchmarks/vertimill_campaign, step 0's mesh_wear_00.csv): the wear per "
                        "triangle of the flight. The base turn as a whole wears less per area than the intermediate "
                        "(row above); its leading end plows the slow zone above the floor and wears deepest: a 10 % "
                        "campaign step wears through the 12 mm plate there, and the campaign re-meshes the flight "
                        "(dem.remesh; BENCHMARKS.md, the Vertimill campaign past the fold)"))
    f = BENCH / "vertimill_campaign.json"
    if f.exists():
        d = json.loads(f.read_text())
        fi = d["intermediate_at_fit"]
        cj = BENCH / "vertimill_campaign" / "campaign.json"
        remeshed = d.get("remeshed_steps")
        if remeshed is None:
            remeshed = json.loads(cj.read_text()).get("remeshed_steps", {}).get("screw_flight", []) if cj.exists() else []
        if d.get("stopped_after_step") is not None:
            remeshed_stop = (f"; the campaign stopped after step {d['stopped_after_step']} of {d['steps_planned']}, "
                             "resumable: the next step's re-meshing of the re-meshed flight (22 k triangles) did not "
                             "finish in the time at hand, its level set's cost growing with triangles x band³ "
                             "(BENCHMARKS.md)")
        else:
            remeshed_stop = ""
        remesh_note = (f"the flight re-meshed where it wore through at step(s) {', '.join(map(str, remeshed))} "
                       "(dem.remesh)" if remeshed else "no step wore through the flight") + remeshed_stop
        ok = abs(fi - d["plant"]["intermediate"]) <= 0.10
        rows.append(Row("Intermediate screw liner's remaining volume when the base has 35.5 % left (3000 h), with one "
                        "time scale fitted on the base", "seed 001 Sec. 4.3, Figs. 19, 21", "about 67 %",
                        f"{100 * fi:.1f} %", f"{100 * (fi - d['plant']['intermediate']):+.1f} points",
                        "10 points: the plant added media late in the liner's life to hold power, which the seed names as "
                        "the cause of its own intermediate-part misfit (Sec. 4.3)", verdict(ok),
                        f"benchmarks/vertimill_campaign.md: the flight worn in steps at 87 rpm to "
                        f"{100 * d['rows'][-1]['worn_fraction']:.0f} % of its volume ({remesh_note}), the base's 35.5 % "
                        f"{d['fit_how']}. The miss follows the row above: here the intermediate turn wears faster"))
        rows_ = d["rows"]
        p0, p1 = rows_[0]["net_power_W"], rows_[-1]["net_power_W"]
        s0, s1 = rows_[0]["net_power_se_W"], rows_[-1]["net_power_se_W"]
        ok = p1 < p0 and _separated(p0, p1, s0, s1)
        rows.append(Row("Power falls as the screw wears", "seed 001 Sec. 4.2.2, Fig. 16", "falls",
                        f"{p0:.0f} ± {s0:.0f} W new, {p1:.0f} ± {s1:.0f} W at {100 * rows_[-1]['worn_fraction']:.0f} % "
                        "of the flight worn", f"{100 * (p1 / p0 - 1):+.1f} %", "a fall by 2 standard errors", verdict(ok),
                        "87 rpm, the same charge (seed 001: the plant adds media to hold the power instead); on the "
                        "way " + " / ".join(f"{100 * (r['net_power_W'] / p0 - 1):+.1f} %" for r in rows_[1:-1])
                        + " at " + " / ".join(f"{100 * r['worn_fraction']:.0f}" for r in rows_[1:-1])
                        + " % worn: not monotonic, a rise of a few per cent before the fall"
                        + (f"; the trim of parts thinner than the DEM resolves is in the worn fraction "
                           f"({sum(r.get('screw_flight_trimmed_m3', 0.0) for r in rows_) * 1e6:.0f} cm³ in all, "
                           "BENCHMARKS.md)" if any(r.get("screw_flight_trimmed_m3", 0.0) > 0 for r in rows_) else "")))
        fw = BENCH / "vertimill_grid.json"
        wp = json.loads(fw.read_text())["fall"] if fw.exists() else {}
        if not wp:
            rows.append(Row("The power's fall with the screw's wear is larger at higher speeds", "seed 001 Sec. 4.2.2, Fig. 16",
                            "larger at higher speeds", "-", "-", "-", "not run",
                            "benchmarks/vertimill_grid.py has no worn screw at every speed on record (it runs the "
                            "campaign's worn flights at 130 and 190 rpm)"))
        else:
            speeds = sorted(wp, key=float)
            rel = [wp[v]["relative"] for v in speeds]
            rse = [wp[v]["relative_se"] for v in speeds]
            # more at higher speeds: each speed's fall larger than the slower one's by 2 combined errors
            ok = len(speeds) > 1 and all(rel[k + 1] < rel[k] and rel[k] - rel[k + 1] > 2 * math.hypot(rse[k], rse[k + 1])
                                         for k in range(len(speeds) - 1))
            rows.append(Row("The power's fall with the screw's wear is larger at higher speeds", "seed 001 Sec. 4.2.2, Fig. 16",
                            "larger at higher speeds", " / ".join(f"{100 * r:+.1f} ± {100 * e:.1f} %" for r, e in zip(rel, rse))
                            + " at " + " / ".join(speeds) + " rpm", "larger" if ok else "not larger",
                            "each faster speed's fall larger by 2 combined standard errors", verdict(ok),
                            "benchmarks/vertimill_grid.md: the 87 rpm campaign's worn flights run at each speed "
                            f"(at {100 * wp[speeds[-1]]['worn_fraction']:.0f} % of the flight worn), each against the new screw run "
                            "the same way; at 22 % worn every speed drew more (+6 to +8 %): the rise of the campaign's "
                            "first steps"))
        hi = d.get("high_energy")
        if hi:
            r0, r1 = hi["rows"][0], hi["rows"][-1]
            ratio = r1["rate_per_s"] / r0["rate_per_s"]
            # (counting errors of the two rates, independent: the ratio's relative SE adds in quadrature)
            rse = ratio * math.hypot(r1["se_per_s"] / r1["rate_per_s"], r0["se_per_s"] / r0["rate_per_s"])
            ok = ratio < 1.0 and (1.0 - ratio) > 2.0 * rse
            rows.append(Row("Normal collisions above 0.1 J/kg fall as the screw wears", "seed 001 Sec. 4.2.3, Fig. 17",
                            "fall", f"{r0['rate_per_s']:.1f} ± {r0['se_per_s']:.1f} /s new, {r1['rate_per_s']:.1f} ± "
                            f"{r1['se_per_s']:.1f} /s at {100 * rows_[-1]['worn_fraction']:.0f} % of the flight worn",
                            f"{100 * (ratio - 1):+.1f} % ± {100 * rse:.1f} %", "a fall by 2 standard errors (counting)",
                            verdict(ok), "the media's normal contacts of specific energy at or above the seed's 0.1 J/kg, "
                            "all pair types (benchmarks/vertimill_campaign.md); 87 rpm, the same charge; on the way "
                            + " / ".join(f"{100 * (x['rate_per_s'] / r0['rate_per_s'] - 1):+.0f} %" for x in hi["rows"][1:-1])
                            + ": they follow the power, up and back"))
        else:
            rows.append(Row("Normal collisions above 0.1 J/kg fall as the screw wears", "seed 001 Sec. 4.2.3, Fig. 17",
                            "fall", "-", "-", "-", "not run", "the campaign on record has no spectra: run "
                            "benchmarks/vertimill_campaign.py"))
    else:
        rows.append(Row("Screw-liner volume against hours (base to 35.5 % at 3000 h, intermediate about 67 %); power "
                        "falls as the screw wears", "seed 001 Sec. 4.2-4.3", "67 % when the base has 35.5 %", "-", "-",
                        "-", "not run", "run benchmarks/vertimill_campaign.py"))
    return rows


def seed003_steel_rows() -> list[Row]:
    from milltwin.dem.wear import LINER_STEELS

    t5 = [s for s in LINER_STEELS.values() if s.table5_name]
    paper = " > ".join(s.table5_name for s in sorted(t5, key=lambda s: -s.simulated_wear_rate_g_per_min))
    ours = " > ".join(s.table5_name for s in sorted(t5, key=lambda s: s.relative_wear_resistance))
    lab = " > ".join(s.table5_name for s in sorted(t5, key=lambda s: -s.wear_rate_g_per_min))
    return [Row("Wear ordering of the Table 5 steels (simulated V_m, g/min)", "seed 003 Sec. 4.2.2, Table 5",
                paper, ours, "same" if ours == paper else "order differs",
                "the same order", "differs" if ours != paper else "pass",
                f"milltwin scales the wear factor by the laboratory wear resistance of Table 3, whose order ({lab}) "
                "is the measured one; the paper's V_m follows hardness instead, and the paper notes that Rocky cannot "
                "represent 110G13L's work hardening, so the laboratory order is kept")]


def not_run_rows() -> list[Row]:
    return [
        Row("Liner life of wave linings 1/2/3: 14,049 / 10,440 / 9,811 h", "seed 003 Sec. 4.2.2, Table 4",
            "1 > 2 > 3", "-", "-", "the same order; ratios within 20 %", "not run",
            "the shapes of linings 2 and 3 are drawn only in Fig. 5, which the text does not carry: it gives h = 160 mm "
            "and l = 76 mm for all three (Sec. 3.2), 24 half-cylinder waves for lining 1 only, and the volumes "
            "0.085 / 0.087 / 0.092 m³ per 0.4 m (Table 4). A shape chosen to give the published ratios would be "
            "tuned to them; lining 1 is the shipped MSHTS case"),
        Row("Tangential collision power of linings 2 and 3 against 1: 1.66 x and 2.5 x", "seed 003 Sec. 4.2.2, Fig. 13",
            "1.66, 2.5", "-", "-", "20 %", "not run", "as above: the lining shapes of Fig. 5 are not in the text"),
    ]


# --------------------------------------------------------------------------------------------- report
def render(rows: list[Row], grid: dict, quick: bool, started: str, finished: str, mach: str) -> str:
    out = ["# Validation against the seeds' published figures", "",
           f"Generated by `python benchmarks/validation.py{' --quick' if quick else ''}` ({started} to {finished} "
           f"UTC; {mach}). One row per published figure; a row that differs says why.", ""]
    if quick:
        out += ["**CI-sized runs (`--quick`): the figures below check the pipeline, not the physics.**", ""]
    counts = {v: sum(r.verdict == v for r in rows) for v in ("pass", "fail", "differs", "not run")}
    out += [", ".join(f"{n} {v}" for v, n in counts.items()), "",
            "| figure | seed, section | paper | milltwin | difference | tolerance (reason) | verdict | notes |",
            "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.figure} | {r.source} | {r.paper} | {r.ours} | {r.difference} | {r.tolerance} | "
                   f"**{r.verdict}** | {r.note} |")
    if grid:
        out += ["", "## MSHTS 5500 x 6500: DEM against Morrell over filling and speed", "",
                "Net power of the 6 m drum [MW] from the softened slice (`mshts_5500x6500_slice_soft`), the ore in "
                "the bed's voids at every filling (the same charge density); Morrell's C-model at the same charge. "
                "Ratio DEM / Morrell in brackets.", "",
                "| speed / filling | " + " | ".join(f"{J:.2f}" for J in grid["fillings"]) + " |",
                "|---" * (len(grid["fillings"]) + 1) + "|"]
        for i, s in enumerate(grid["speeds"]):
            cells = [f"{grid['dem_W'][i][j] / 1e6:.2f} ({grid['ratio'][i][j]:.2f})"
                     if math.isfinite(grid["dem_W"][i][j]) else "–" for j in range(len(grid["fillings"]))]
            out.append(f"| {s:.2f} | " + " | ".join(cells) + " |")
        rat = np.asarray(grid["ratio"], float)
        out += [""] + (["– : not run yet."] if not np.isfinite(np.asarray(grid["dem_W"], float)).all() else []) + [
                f"DEM / Morrell over the grid: median {np.nanmedian(rat):.3f}, range {np.nanmin(rat):.3f} to "
                f"{np.nanmax(rat):.3f}."]
    return "\n".join(out) + "\n"


GROUPS = ("engine", "seed003_power", "seed003_grid", "seed004", "seed002", "tables")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="CI-sized runs (checks the pipeline, not the physics)")
    ap.add_argument("--out", type=Path, help="report file or, with --quick, a folder (default docs/validation.md)")
    ap.add_argument("--groups", nargs="+", choices=GROUPS, default=list(GROUPS), help="row groups to run")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    ap.add_argument("--stored-only", action="store_true",
                    help="write the report from the stored runs; runs not stored yet stay blank (grid) or stop")
    a = ap.parse_args(argv)
    if a.quick:
        folder = a.out or ROOT / "out" / "validation_quick"
        report, store = folder / "validation.md", folder / "results"
    else:
        report = a.out or ROOT / "docs" / "validation.md"
        store = BENCH / "validation" / "results"
    run = Runner(store, threads=a.threads, progress=not a.quiet, stored_only=a.stored_only)
    started = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    mach = machine()
    rows, grid, data = [], {}, {}
    lab_ratio = None
    if "engine" in a.groups:
        r, data["engine"] = engine_rows(run, a.quick)
        lab_ratio = data["engine"]["lab_dem_over_morrell"]
        rows += r
    if "seed003_power" in a.groups:
        r, data["seed003_power"] = seed003_power(run, a.quick, lab_ratio)
        rows += r
    if "seed003_grid" in a.groups:
        r, grid = seed003_grid(run, a.quick)
        rows += r
    if "tables" in a.groups:
        rows += seed003_steel_rows()
    if "seed004" in a.groups:
        r, data["seed004"] = seed004_coarse_grain(run, a.quick)
        rows += r
    if "seed002" in a.groups:
        r, data["seed002"] = seed002(run, a.quick)
        rows += r
    if "tables" in a.groups:
        rows += closed_mill_rows() + profile_shape_rows() + seed000_rows() + seed001_rows() + not_run_rows()
    finished = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    report.parent.mkdir(parents=True, exist_ok=True)
    tmp = report.with_suffix(".md.tmp")
    tmp.write_text(render(rows, grid, a.quick, started, finished, mach))
    tmp.replace(report)
    (report.with_suffix(".json")).write_text(json.dumps(
        {"rows": [r.__dict__ for r in rows], "grid": grid, "data": data}, indent=1, default=float))
    print(f"wrote {report}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
