"""Wiring of the wear campaign: worn fraction reaches its targets, lifters get lower, files are written."""
from pathlib import Path

import numpy as np
import pandas as pd

from milltwin.twin.cli import main

SMALL_MILL = (Path(__file__).parent / "data" / "small_mill.toml").read_text()


def test_wear_campaign_cli(tmp_path, capsys):
    text = SMALL_MILL.replace("settle_s = 0.2", "settle_s = 0.1").replace(
        "spin_up_revolutions = 1", "spin_up_revolutions = 0.5").replace(
        "measure_revolutions = 1", "measure_revolutions = 0.5")
    case = tmp_path / "c.toml"
    case.write_text(text)
    out = tmp_path / "camp"
    assert main(["dem", "wear-campaign", str(case), "--to-fraction", "0.1", "--snapshots", "2",
                 "--out", str(out), "--quiet"]) == 0
    t = pd.read_csv(out / "campaign.csv")
    assert len(t) == 3
    # the steps remove equal shares of the wearable area: 0, 5 %, 10 % (exact up to the 0.5 % volume
    # tolerance of the profile evolution)
    assert np.allclose(t["worn_fraction"], [0.0, 0.05, 0.10], atol=0.1 * 0.005 + 1e-9)
    assert np.all(np.diff(t["operating_h"]) > 0)
    # seed 003's C = operating time a step stands for / simulated time measured (half a revolution of the
    # 0.2 m drum at 60 % of critical); the step counts round the window to 1e-4
    import math

    window_s = 0.5 * 2 * math.pi / (0.6 * math.sqrt(9.81 / 0.1))
    c = t["acceleration_factor"].to_numpy()[:-1]
    assert np.all(c > 1.0)          # with seed 002's already accelerated K = 3e-6 m^3/J, C is ~30 here
    assert np.allclose(np.diff(t["operating_h"]) * 3600.0, c * window_s, rtol=1e-3)
    assert t["lifter_height_m"].iloc[-1] < t["lifter_height_m"].iloc[0]
    # the two faces apart, and their mean is the face-angle column
    both = 0.5 * (t["lifter_leading_face_angle_deg"] + t["lifter_trailing_face_angle_deg"])
    assert np.allclose(both, t["lifter_face_angle_deg"], atol=1e-9)
    assert (out / "profiles.png").stat().st_size > 1000
    assert len(list((out / "profiles").glob("profile_*.csv"))) == 3
    # the profiles as one ParaView time series, each at its operating time, the same nodes as the CSVs
    import meshio

    pvd = (out / "profiles" / "profiles.pvd").read_text()
    for k, h in enumerate(t["operating_h"]):
        assert f'timestep="{h * 3600.0:.9g}"' in pvd and f'file="profile_{k:02d}.vtu"' in pvd
    m = meshio.read(out / "profiles" / "profile_02.vtu")
    xy = pd.read_csv(out / "profiles" / "profile_02.csv")[["x_m", "y_m"]].to_numpy()
    np.testing.assert_allclose(m.points[: len(xy), :2], xy, rtol=0, atol=1e-12)
    assert "worn_fraction" in capsys.readouterr().out


def test_campaign_needs_a_wear_model(tmp_path, capsys):
    case = tmp_path / "c.toml"
    case.write_text(SMALL_MILL.replace("[wear]\narchard_k_m3_per_J = 3e-6\n", ""))
    assert main(["dem", "wear-campaign", str(case), "--to-fraction", "0.1", "--out", str(tmp_path / "o")]) == 2
    assert "wear" in capsys.readouterr().err


# ------------------------------------------------------------------------------ stop and resume
def _quick_case(tmp_path):
    text = SMALL_MILL.replace("settle_s = 0.2", "settle_s = 0.05").replace(
        "spin_up_revolutions = 1", "spin_up_revolutions = 0.1").replace(
        "measure_revolutions = 1", "measure_revolutions = 0.1")
    case = tmp_path / "quick.toml"
    case.write_text(text)
    return case


def _stop_in_step(monkeypatch, n_measures_before):
    """Make the campaign's ``measure`` fail on its (n+1)-th call: the campaign stops inside step n + 1,
    after steps 0..n have finished (step 0 is measured by ``simulate``)."""
    import milltwin.dem.campaign as camp
    from milltwin.millbase.errors import SimulationError

    real = camp.measure
    calls = {"n": 0}

    def failing(sim, steps):
        calls["n"] += 1
        if calls["n"] > n_measures_before:
            raise SimulationError("a contact force became non-finite at t = 0.1 s (injected)")
        return real(sim, steps)

    monkeypatch.setattr(camp, "measure", failing)


def test_a_stopped_campaign_keeps_its_steps_and_resumes_bit_identical(tmp_path, monkeypatch, capsys):
    """A campaign stopped inside step 3 of 4 keeps steps 0-2 (rows and profiles, written as each step
    finished), leaves no campaign folder that looks complete, says which step stopped and what to change,
    and resumed with --resume ends with a campaign.csv and profiles byte for byte equal to an
    uninterrupted campaign's: the resume point restores the whole simulation state, so the arithmetic
    after it is the same operations on the same numbers."""
    case = _quick_case(tmp_path)
    args = ["dem", "wear-campaign", str(case), "--to-fraction", "0.12", "--snapshots", "4", "--quiet"]
    ref = tmp_path / "ref"
    assert main(args + ["--out", str(ref)]) == 0
    out = tmp_path / "camp"
    with monkeypatch.context() as m:
        _stop_in_step(m, 2)
        assert main(args + ["--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "step 3 of 4" in err and "steps 0-2 are kept" in err and "numerics" in err
    assert not out.exists()                                # nothing that looks like a finished campaign
    part = out.with_name("camp.partial")
    rows = pd.read_csv(part / "campaign.csv")
    assert list(rows["step"]) == [0, 1, 2]
    assert sorted(p.name for p in (part / "profiles").glob("*.csv")) == [f"profile_0{i}.csv" for i in range(4)]
    # without --resume the stopped campaign is neither lost nor silently restarted
    assert main(args + ["--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(args + ["--out", str(out), "--resume"]) == 0
    assert not part.exists()
    assert (out / "campaign.csv").read_bytes() == (ref / "campaign.csv").read_bytes()
    for p in (ref / "profiles").glob("*.csv"):
        assert (out / "profiles" / p.name).read_bytes() == p.read_bytes(), p.name
    assert not (out / "resume.pkl").exists() and (out / "campaign.json").exists()
    # a finished campaign is refused without --overwrite; with it, replaced whole
    assert main(args + ["--out", str(out)]) == 2
    (out / "stale.txt").write_text("from an older run")
    assert main(args + ["--out", str(out), "--overwrite"]) == 0
    assert not (out / "stale.txt").exists()
    assert (out / "campaign.csv").read_bytes() == (ref / "campaign.csv").read_bytes()


def test_resume_points_pickled_under_the_old_package_names_still_load():
    """A resume point written before the packages moved under milltwin names its classes dem.liner... ;
    it loads as the milltwin classes (the same values)."""
    import pickle

    from milltwin.dem.campaign import load_resume_pickle
    from milltwin.dem.liner import LinerProfile

    prof = LinerProfile(np.array([[0.1, 0.0], [0.0, 0.1]]), np.array([0, 1], np.int8), np.array([0, 0], np.int32))
    new = pickle.dumps({"profile": prof}, protocol=0)
    old = new.replace(b"milltwin.dem.liner", b"dem.liner")
    assert b"milltwin" not in old
    got = load_resume_pickle(old)["profile"]
    assert type(got) is LinerProfile and np.array_equal(got.nodes_m, prof.nodes_m)
