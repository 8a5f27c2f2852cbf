"""Wear campaign: evolve a liner from new to worn with the DEM in the loop (seed 000 sec. 2.3, seed 003).

Each step measures the wear rate per liner segment with the current profile, advances operating time
by the amount that removes the next equal share of the wearable liner area (its ratio to the measured
simulated time is seed 003's acceleration factor C, reported per step) (between the new profile and
the backing radius), moves the profile's nodes by the worn depth (``dem.profile_evolution``) and
re-equilibrates the charge on the worn liner. The DEM wear rate is the real rate of the case's wear model;
the operating time it implies is the "acceleration" of seed 003: a measured second stands for the hours
that remove the step's share.
"""
from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError, SimulationError

from .case import MillCase
from .profile_evolution import (evolve_profile, lifter_geometry, plot_profiles_png, save_profile_csv,
                                wearable_area_m2)
from .simulation import Simulation, measure, simulate


def default_backing_radius_m(case: MillCase) -> float:
    """The case's backing radius, else R + h / 2 (a shell plate half as thick as the lifters are high)."""
    if case.backing_radius_m is not None:
        return case.backing_radius_m
    h = case.lifters.height_m if case.lifters is not None else 0.0
    return case.profile.max_radius_m() + max(0.5 * h, 0.05 * case.radius_m)


RESUME_FILE = "resume.pkl"        # the simulation after the last finished step (only in DIR.partial)
STATE_FILE = "resume.json"        # the campaign's settings and its last finished step (only in DIR.partial)


def work_dir_of(out_dir) -> Path:
    """Where a campaign runs until it is complete: ``DIR.partial`` beside ``DIR``."""
    out = Path(out_dir)
    return out.with_name(out.name + ".partial")


def _plan(case: MillCase, to_fraction: float, snapshots: int, respin_revolutions: float) -> dict:
    return {"case_hash": case.hash(), "to_fraction": float(to_fraction), "snapshots": int(snapshots),
            "respin_revolutions": float(respin_revolutions)}


def _save_resume_point(work: Path, plan: dict, step: int, sim, res, hours: float, accel: float, profiles) -> None:
    """The state after a finished step, written atomically: a stop at any moment leaves the previous
    step's state or this one."""
    import pickle

    tmp = work / (RESUME_FILE + ".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump({"step": step, "sim": sim, "res": res, "hours": hours, "accel": accel, "profiles": profiles}, fh,
                    protocol=pickle.HIGHEST_PROTOCOL)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, work / RESUME_FILE)
    tmp = work / (STATE_FILE + ".tmp")
    tmp.write_text(json.dumps({**plan, "last_finished_step": step}, indent=2))
    os.replace(tmp, work / STATE_FILE)


def load_resume_pickle(data: bytes):
    """A resume point's pickle, also one written before the packages moved under ``milltwin`` (its classes
    named ``dem.simulation.Simulation`` and the like are found under ``milltwin.dem...``)."""
    import io
    import pickle

    class _Renamed(pickle.Unpickler):
        def find_class(self, module, name):
            if module.split(".")[0] in ("millbase", "dem", "drive_models", "mpc", "twin"):
                module = "milltwin." + module
            return super().find_class(module, name)

    return _Renamed(io.BytesIO(data)).load()


def _load_resume_point(work: Path, plan: dict):
    import pickle

    try:
        have = json.loads((work / STATE_FILE).read_text())
        point = load_resume_pickle((work / RESUME_FILE).read_bytes())
    except (OSError, ValueError, EOFError, pickle.UnpicklingError) as exc:
        raise InputError("--resume", str(work), f"holds no usable resume point ({exc}); start again with --overwrite") from None
    diff = [k for k in plan if have.get(k) != plan[k]]
    if diff:
        raise InputError("--resume", str(work), "was started with other settings (" + ", ".join(
            f"{k} {have.get(k)!r} then, {plan[k]!r} now" for k in diff) + "); give the same case and options, "
            "or --overwrite to start again")
    if point["step"] != have["last_finished_step"]:
        raise InputError("--resume", str(work), "has a resume point that does not match its resume.json")
    return point


def _append_row(work: Path, row: dict) -> None:
    """Add one step's row to campaign.csv (header with the first row), flushed to disk."""
    import pandas as pd

    path = work / "campaign.csv"
    first = not path.exists()
    with open(path, "a", newline="") as fh:
        pd.DataFrame([row]).to_csv(fh, index=False, header=first)
        fh.flush()
        os.fsync(fh.fileno())


def _truncate_rows(work: Path, n_rows: int) -> None:
    """Keep the first ``n_rows`` rows of campaign.csv (a row written after the last resume point is
    written again on resume)."""
    path = work / "campaign.csv"
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:1 + n_rows]))


def _numerical_stop(exc, k: int, snapshots: int, work: Path):
    """A stop in step ``k``: which step, what was kept, what to change."""
    kept = (f"steps 0-{k - 1} are kept in {work}" if k > 0 else f"no step finished (work folder {work})")
    msg = str(exc)
    if "cross itself" in msg:
        advice = "use more --snapshots (less wear per step) or a finer liner mesh, then start again with --overwrite"
    elif "measured no wear" in msg:
        advice = "check the [wear] table (a wear model and its coefficient) and start again with --overwrite"
    else:
        advice = ("change the case's [numerics] as the cause says and start again with --overwrite; "
                  "--resume continues only a campaign stopped from outside (same case)")
    return SimulationError(f"wear campaign step {k} of {snapshots}: {msg}; {kept}; {advice}")


def check_campaign_args(case: MillCase, to_fraction: float, snapshots: int) -> None:
    """The checks every wear campaign (2D liner or mesh) makes of its target and steps."""
    if not 0.0 < to_fraction < 1.0:
        raise InputError("--to-fraction", to_fraction, "must be in (0, 1)")
    if snapshots < 1:
        raise InputError("--snapshots", snapshots, "must be an integer >= 1")
    if not case.wear.models:
        raise InputError("wear", None, "a wear campaign needs a [wear] table with at least one model")


def _stress_columns(case: MillCase, sim) -> dict:
    """Seed 000's coupling (Sec. 2.3): the liner section of lifter 0 re-meshed on the current (worn) profile,
    its loads recorded over one more revolution, its peak stress and fatigue damage per revolution."""
    from .stress import section_history

    h = section_history(case, sim)[3]
    out = {"peak_von_mises_Pa": float(h["max_von_mises_Pa"].max()),
           "peak_position_deg": float(h["peaks"][0]["position_deg"]) if h["peaks"] else math.nan}
    if "damage_per_revolution" in h:
        out["fatigue_damage_per_revolution"] = h["damage_per_revolution"]
    return out


def wear_campaign(case: MillCase, to_fraction: float, snapshots: int, out_dir, progress: bool = False,
                  respin_revolutions: float = 0.5, resume: bool = False, overwrite: bool = False):
    """Run a campaign to worn-area fraction ``to_fraction`` in ``snapshots`` equal steps.

    Writes ``campaign.csv`` (one row per step: worn fraction, operating time, lifter height, face angle
    (mean of both faces) and the leading and trailing face angles apart, net power, wear rate per region, toe and shoulder angles;
    with a ``[stress]`` table also the liner section's peak von Mises stress, where, and its fatigue damage
    per revolution, from one more revolution on the step's profile), ``profiles/profile_KK.csv`` for
    the new profile and every snapshot, ``profiles.png`` and ``campaign.json``. Returns the table.

    The campaign runs in ``DIR.partial`` (:func:`work_dir_of`): each step's row and profile are written
    there as soon as the step is done, with a resume point (the simulation's whole state), and the
    folder is renamed to ``DIR`` when the last step is done. ``resume``: continue a stopped campaign
    from its last finished step; the result is bit-identical to an uninterrupted campaign (the resume
    point restores every array of the simulation). A step stopped for numerical reasons raises
    SimulationError naming the step and what to change. An existing ``DIR`` is refused unless
    ``overwrite`` (replaced whole at the end).
    """
    import pandas as pd

    from .outdir import check_out, staged_dir

    check_campaign_args(case, to_fraction, snapshots)
    out = check_out(out_dir, overwrite=overwrite)
    work = work_dir_of(out)
    plan = _plan(case, to_fraction, snapshots, respin_revolutions)
    point = None
    if work.exists():
        if resume and (work / STATE_FILE).exists():
            point = _load_resume_point(work, plan)
        elif resume or overwrite or not any(work.iterdir()):
            shutil.rmtree(work)              # nothing to resume from: start again
        else:
            raise InputError("--out", str(out), f"has a stopped campaign in {work}: give --resume to continue it "
                             "or --overwrite to start again")
    (work / "profiles").mkdir(parents=True, exist_ok=True)
    backing = default_backing_radius_m(case)
    new = case.profile
    a_wear = wearable_area_m2(new, backing)
    L = case.slice_length_m
    n_lift = case.lifters.count if case.lifters is not None else None
    period = 2.0 * math.pi / case.speed_rad_s
    with staged_dir(out, overwrite=overwrite, work_dir=work):
        if point is None:
            k0 = 0
            sim = Simulation(case, record_loads=case.stress is not None)
            profiles = [new]
            save_profile_csv(new, work / "profiles" / "profile_00.csv")
            hours = 0.0
            accel = math.nan     # seed 003's C: operating time the next step stands for / simulated time measured
            try:
                res = simulate(case, progress=progress, simulation=sim)
            except SimulationError as exc:
                raise _numerical_stop(exc, 0, snapshots, work) from None
            _save_resume_point(work, plan, 0, sim, res, hours, accel, profiles)
        else:
            k0, sim, res, hours, accel, profiles = (point["step"], point["sim"], point["res"], point["hours"],
                                                    point["accel"], point["profiles"])
            _truncate_rows(work, k0)
        for k in range(k0, snapshots + 1):
            prof = sim.profile
            geo = lifter_geometry(prof, n_lift) if n_lift else None
            worn = 1.0 - wearable_area_m2(prof, backing) / a_wear
            rate = np.asarray(res.segments["wear_volume_rate_m3_s"])
            row = {"step": k, "worn_fraction": worn, "operating_h": hours, "acceleration_factor": accel,
                   "lifter_height_m": geo.mean_height_m if geo else math.nan,
                   "lifter_face_angle_deg": geo.mean_face_angle_deg if geo else math.nan,
                   "lifter_leading_face_angle_deg": float(np.nanmean(geo.leading_face_angle_deg)) if geo else math.nan,
                   "lifter_trailing_face_angle_deg": float(np.nanmean(geo.trailing_face_angle_deg)) if geo else math.nan,
                   "net_power_W": res.net_power_W, "net_power_se_W": res.net_power_se_W,
                   "net_power_full_length_W": res.net_power_full_length_W,
                   "wear_volume_rate_m3_s": res.wear_volume_rate_m3_s,
                   "toe_angle_deg": res.toe_angle_deg, "shoulder_angle_deg": res.shoulder_angle_deg}
            row.update({f"wear_{r}_m3_s": v for r, v in res.wear_rate_by_region_m3_s.items()})
            if case.stress is not None:
                row.update(_stress_columns(case, sim))
            if k == snapshots:
                _append_row(work, row)
                break
            # operating time that wears the next equal share of the wearable area at the measured rates
            share = (to_fraction * (k + 1) / snapshots - worn) * a_wear * L
            if rate.sum() <= 0:
                raise _numerical_stop(SimulationError("the DEM measured no wear: the campaign cannot advance"),
                                      k + 1, snapshots, work)
            dt_op = share / rate.sum()
            accel = dt_op / (res.measured_steps * sim.dt)
            row["acceleration_factor"] = accel
            _append_row(work, row)
            try:
                step = evolve_profile(prof, rate * dt_op, L, backing_radius_m=backing)
                hours += dt_op / 3600.0
                sim.set_profile(step.profile)
                profiles.append(step.profile)
                save_profile_csv(step.profile, work / "profiles" / f"profile_{k + 1:02d}.csv")
                sim.run(int(round(respin_revolutions * period / sim.dt)), case.speed_rad_s)
                res = measure(sim, max(1, int(round(case.numerics.measure_revolutions * period / sim.dt))))
            except SimulationError as exc:
                raise _numerical_stop(exc, k + 1, snapshots, work) from None
            _save_resume_point(work, plan, k + 1, sim, res, hours, accel, profiles)
        table = pd.read_csv(work / "campaign.csv")
        plot_profiles_png(work / "profiles.png", new, profiles[1:],
                          labels=[f"worn {f:.0%}" for f in table["worn_fraction"][1:]], backing_radius_m=backing)
        from .vtk import write_profile_series

        write_profile_series(work / "profiles", profiles, table["operating_h"].to_numpy(float) * 3600.0, L)
        (work / "campaign.json").write_text(json.dumps({"case": case.name, "case_hash": case.hash(),
                                                        "backing_radius_m": backing, "wearable_area_m2": a_wear,
                                                        "wear_model": case.wear.models[0],
                                                        "rows": table.to_dict(orient="records")}, indent=2, default=float))
        for f in (RESUME_FILE, STATE_FILE):
            (work / f).unlink(missing_ok=True)
    return table
