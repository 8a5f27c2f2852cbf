"""DEM sweeps: the case at a point, checkpoint/resume after SIGKILL, Dask, hold-out error, refinement."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from milltwin.millbase.constants import BULK_POROSITY
from milltwin.millbase.errors import InputError
from milltwin.dem.sweep import (Checkpoint, SweepSpec, holdout_errors, read_campaign_profiles, refine, run_points,
                       run_sweep, table_from_records)

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[2]

SWEEP_TOML = (DATA / "small.sweep.toml.in").read_text()
"""The test mill's small sweep ({case}, {campaign} to fill in), shared with benchmarks/sweep_threads.py."""


def write_sweep(tmp_path, **extra) -> Path:
    text = SWEEP_TOML.format(case=DATA / "small_mill.toml", campaign=DATA / "small_campaign")
    for k, v in extra.items():
        text = text.replace(k, v)
    p = tmp_path / "small.sweep.toml"
    p.write_text(text)
    return p


def test_point_case_sets_speed_filling_and_liner(tmp_path):
    spec = SweepSpec.from_toml(write_sweep(tmp_path))
    w1 = spec.axes["liner_state"][1]
    case = spec.point_case(0.65, 0.27, w1)
    assert case.fraction_critical == pytest.approx(0.65, rel=1e-12)
    R, L = case.radius_m, case.slice_length_m
    n_expected = 0.27 * math.pi * R * R * L * (1 - BULK_POROSITY) / (math.pi / 6 * 0.012 ** 3)
    assert abs(case.n_particles - n_expected) <= 0.5          # rounded to whole balls
    assert case.profile is spec.profiles[w1]
    assert case.initial_positions is None
    assert case.numerics.measure_revolutions == pytest.approx(0.1)


def test_campaign_states_are_the_liner_axis():
    profiles = read_campaign_profiles(DATA / "small_campaign")
    assert sorted(profiles)[0] == 0.0 and 0.2 < sorted(profiles)[1] < 0.35


def test_bad_sweep_files_name_the_field(tmp_path):
    cases = {"blocks = 2": "blocks = 1", "[0.2, 0.3]": "[0.3, 0.2]", 'liner_state = "campaign"': "liner_state = [0.0, 0.5]"}
    fields = ["measure.blocks", "axes.filling_fraction", "axes.liner_state"]
    for (old, new), field in zip(cases.items(), fields):
        p = write_sweep(tmp_path, **{old: new})
        r = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(p), "--out",
                            str(tmp_path / "t.npz")], capture_output=True, text=True, cwd=REPO)
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and field in r.stderr and "Traceback" not in r.stderr


# For the tests that stop a sweep part-way: points five times as long (blocks of 0.5 revolutions; about 1 s a
# point on this 2-core machine). With the test mill's own 0.1 the kernel runs the last six points of
# `--workers 2` within 1 s of the second, a window that a loaded machine could miss between the test seeing
# its n-th point and its signal.
LONGER_POINTS = {"block_revolutions = 0.1": "block_revolutions = 0.5"}


def _sigint_as_at_a_terminal():
    """(Popen's preexec_fn) The default action for SIGINT, as a terminal's foreground process has it. A
    process started in the background by a non-interactive shell (``nohup ... &``) inherits SIGINT ignored,
    and Python then installs no KeyboardInterrupt handler: Ctrl-C would do nothing, rightly, and the test
    would see the sweep run to its end."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_points(proc, directory: Path, n: int) -> bool:
    """Wait until ``n`` points are checkpointed (True) or the sweep has ended (False). No time limit of
    its own: on a loaded machine compiling and running the points takes what it takes."""
    while True:
        if directory.exists() and len(list(directory.glob("*.json"))) >= n:
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)


def _kill_when(proc, directory: Path, n: int):
    ok = _wait_for_points(proc, directory, n)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return ok


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _running(pid: int) -> bool:
    """The process exists and has not exited (a zombie waiting for its new parent to reap it has)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _gone_within(pids, budget_s: float) -> list[int]:
    end = time.monotonic() + budget_s
    while time.monotonic() < end and any(_running(p) for p in pids):
        time.sleep(0.1)
    return [p for p in pids if _running(p)]


def test_sigkill_and_resume_gives_the_uninterrupted_table(tmp_path):
    """A sweep killed with SIGKILL after 3 of 8 points and restarted computes only the remaining points
    and ends with a table equal (bit for bit: one-thread DEM is deterministic) to an uninterrupted run."""
    sweep = write_sweep(tmp_path, **LONGER_POINTS)
    ck = tmp_path / "ck"
    cmd = [sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(sweep), "--out", str(tmp_path / "t.npz"),
           "--checkpoint", str(ck), "--quiet"]
    proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert _kill_when(proc, ck / "points", 3), "the sweep finished or failed before it could be killed"
    done_before = {p.name: p.stat().st_mtime_ns for p in (ck / "points").glob("*.json")}
    assert 3 <= len(done_before) < 8
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (ck / "points").glob("*.json")}
    assert len(after) == 8
    assert all(after[k] == v for k, v in done_before.items())       # no finished point recomputed
    from milltwin.dem.surrogate import SurrogateTable

    resumed = SurrogateTable.load(tmp_path / "t.npz")
    spec = SweepSpec.from_toml(sweep)
    fresh = run_sweep(spec, tmp_path / "ck_fresh")
    assert resumed.outputs == fresh.outputs
    for k in fresh.outputs:
        np.testing.assert_array_equal(resumed.values[k], fresh.values[k])
        np.testing.assert_array_equal(resumed.errors[k], fresh.errors[k])


SIGNAL_BUDGET_S = 60.0   # what a signal's effect may take here: the code's grace is 2 s and its watch 1 s; the
                         # budget is far beyond both, so load cannot reach it, and far below a whole sweep


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the worker processes through /proc")
def test_ctrl_c_with_two_workers_stops_at_once_and_keeps_the_finished_points(tmp_path):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) during `--workers 2`: the command
    exits with 130 and one line saying how many points were kept, no new point starts, the workers are
    gone, and the same command then finishes only the remaining points. Before, the pool ran on through
    its queue for tens of seconds and threw away the points in flight."""
    sweep = write_sweep(tmp_path, **LONGER_POINTS)
    ck = tmp_path / "ck"
    cmd = [sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(sweep), "--out", str(tmp_path / "t.npz"),
           "--checkpoint", str(ck), "--quiet", "--workers", "2"]
    proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_sigint_as_at_a_terminal)
    try:
        assert _wait_for_points(proc, ck / "points", 2), "the sweep finished or failed before Ctrl-C"
        workers = _children(proc.pid)
        assert len(workers) >= 2
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=SIGNAL_BUDGET_S)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "points are kept" in err and "Traceback" not in err, err
    assert took < SIGNAL_BUDGET_S
    assert _gone_within(workers, 5.0) == []
    kept = {p.name: p.stat().st_mtime_ns for p in (ck / "points").glob("*.json")}
    assert 2 <= len(kept) < 8                       # it stopped: the queue was not run to its end
    assert f"{len(kept)} of 8 points" in err
    assert not list(tmp_path.glob("t.npz")) and not list(tmp_path.glob(".t.npz*"))
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (ck / "points").glob("*.json")}
    assert len(after) == 8 and all(after[k] == v for k, v in kept.items())


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the worker processes through /proc")
def test_workers_exit_when_the_sweep_process_is_killed(tmp_path):
    """SIGKILL of the sweep's own process only (not its group, so nothing else tells the workers):
    the workers exit by themselves (parent-death signal, parent watch) and no orphan keeps running."""
    sweep = write_sweep(tmp_path, **LONGER_POINTS)
    ck = tmp_path / "ck"
    cmd = [sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(sweep), "--out", str(tmp_path / "t.npz"),
           "--checkpoint", str(ck), "--quiet", "--workers", "2"]
    proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = []
    try:
        assert _wait_for_points(proc, ck / "points", 1), "the sweep finished or failed before the kill"
        workers = _children(proc.pid)
        assert len(workers) >= 2 and all(_running(p) for p in workers)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _gone_within(workers, SIGNAL_BUDGET_S) == [], "orphaned sweep workers"
    finally:
        for p in workers:
            if _running(p):
                os.kill(p, signal.SIGKILL)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def test_an_existing_table_is_refused_and_overwrite_removes_stale_files(tmp_path):
    """`surrogate build --out` is checked before the sweep (an existing table: exit 2 without
    --overwrite); with --overwrite, a .holdout.csv of the old table that the new build does not make
    is removed with the old table, so nothing stale sits beside the new one."""
    sweep = write_sweep(tmp_path)
    out = tmp_path / "t.npz"
    out.write_bytes(b"old table")
    (tmp_path / "t.holdout.csv").write_text("old")
    cmd = [sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(sweep), "--out", str(out),
           "--checkpoint", str(tmp_path / "ck"), "--quiet"]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--overwrite" in r.stderr, r.stderr
    assert not (tmp_path / "ck").exists()            # refused before any point ran
    r = subprocess.run(cmd + ["--overwrite"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from milltwin.dem.surrogate import SurrogateTable

    assert SurrogateTable.load(out).outputs
    assert not (tmp_path / "t.holdout.csv").exists()
    assert sorted(p.name for p in tmp_path.glob("*t.npz*")) == ["t.npz"]


def test_dask_cluster_gives_the_same_points(tmp_path):
    """The same points through a dask.distributed LocalCluster (one in-process worker with two threads, so
    two points run at once in one process, the kernels without the GIL) equal the serial ones exactly: no
    state is shared between simulations."""
    spec = SweepSpec.from_toml(write_sweep(tmp_path))
    pts = spec.grid_points()[:2]
    serial, viadask = serial_and_dask(spec, pts, tmp_path)
    for p in pts:
        assert viadask[p]["values"] == serial[p]["values"]


def serial_and_dask(spec, pts, tmp_path):
    """The points run serially, and through a dask.distributed LocalCluster of one in-process worker with two
    threads (skips the test without dask): (serial records, dask records)."""
    distributed = pytest.importorskip("distributed")
    serial = run_points(spec, pts, Checkpoint(tmp_path / "a", spec.hash()))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        viadask = run_points(spec, pts, Checkpoint(tmp_path / "b", spec.hash()), scheduler=cluster.scheduler_address)
    return serial, viadask


def test_checkpoint_of_another_sweep_is_refused(tmp_path):
    Checkpoint(tmp_path / "ck", "aaaa")
    with pytest.raises(InputError, match="another sweep"):
        Checkpoint(tmp_path / "ck", "bbbb")


# --------------------------------------------------------------------------- analytic evaluator
OUT = "net_power_W"


def bump(spec, point):
    """A stand-in for the DEM with a known answer: a sharp bump in speed near 0.78 plus a smooth part,
    with zero noise (so refinement is driven by interpolation error alone). It reports the value as
    ``net_power_W`` [W] because the sweep writes mill tables, whose outputs are those of
    millbase.table_schema."""
    s, J, w = point
    v = 1.0 + s + J + 0.5 * math.exp(-((s - 0.78) / 0.03) ** 2) - 0.2 * w
    return {"point": list(point), "values": {OUT: v}, "errors": {OUT: 0.0}, "wall_s": 0.0}


def test_refinement_meets_its_tolerance_where_the_function_is_sharp(tmp_path):
    """Adaptive refinement adds speed lines around the bump until every probe midpoint is within 1 %,
    and leaves the filling axis (linear data) alone; the refined table's error at dense off-grid points
    is then below 3 % (probes sample only interval midpoints, so the bound is looser than the target)."""
    spec = SweepSpec.from_toml(write_sweep(tmp_path))
    spec.axes["speed_fraction_critical"] = np.array([0.5, 0.6, 0.7, 0.8, 0.9])
    table, hist = refine(spec, tmp_path / "ck", OUT, 0.01, evaluator=bump, max_points=400)
    s = table.axes["speed_fraction_critical"]
    assert hist["max_probe_relative_error"].iloc[-1] <= 0.01
    assert len(table.axes["filling_fraction"]) == 2
    assert np.sum((s > 0.7) & (s < 0.86)) > 2                        # lines went to the bump
    rng = np.random.default_rng(0)
    ss, jj = rng.uniform(0.5, 0.9, 2000), rng.uniform(0.2, 0.3, 2000)
    w = table.axes["liner_state"][0]
    exact = np.array([bump(None, (a, b, w))["values"][OUT] for a, b in zip(ss, jj)])
    assert np.max(np.abs(table.evaluate(OUT, ss, jj, w) - exact) / exact) < 0.03


WEAR = "wear_volume_rate_m3_s"


def two_bumps(spec, point):
    """Two outputs with known answers and no noise: the power as in :func:`bump` (sharp in speed, linear
    in filling), the wear rate smooth in speed and sharp in filling near 0.26 (its values in m3/s)."""
    s, J, w = point
    rec = bump(spec, point)
    rec["values"][WEAR] = 1e-8 * (1.0 + s + 0.8 * math.exp(-((J - 0.26) / 0.01) ** 2) + 0.3 * w)
    rec["errors"][WEAR] = 0.0
    return rec


def test_refinement_for_two_outputs_refines_each_where_it_is_sharp(tmp_path):
    """Refining for the power and the wear rate, each with its own tolerance, puts speed lines at the
    power's bump and filling lines at the wear rate's, and stops with every probe of each output within its
    tolerance; refining for the power alone leaves the filling axis as it was (the wear rate's bump is not
    its business)."""
    spec = SweepSpec.from_toml(write_sweep(tmp_path))
    spec.axes["speed_fraction_critical"] = np.array([0.5, 0.6, 0.7, 0.8, 0.9])
    spec.axes["filling_fraction"] = np.array([0.2, 0.25, 0.3])
    tols = {OUT: 0.01, WEAR: 0.03}
    table, hist = refine(spec, tmp_path / "ck2", tols, evaluator=two_bumps, max_points=2000)
    last = hist.iloc[-1]
    assert last[f"max_probe_relative_error:{OUT}"] <= tols[OUT]
    assert last[f"max_probe_relative_error:{WEAR}"] <= tols[WEAR]
    assert last["max_probe_relative_error"] == max(last[f"max_probe_relative_error:{k}"] for k in tols)
    s, J = table.axes["speed_fraction_critical"], table.axes["filling_fraction"]
    assert np.sum((s > 0.7) & (s < 0.86)) > 2                  # lines went to the power's bump
    assert np.sum((J > 0.24) & (J < 0.28)) > 2                 # and to the wear rate's
    alone, _ = refine(spec, tmp_path / "ck3", OUT, 0.01, evaluator=two_bumps, max_points=2000)
    assert len(alone.axes["filling_fraction"]) == 3


@pytest.mark.parametrize("output, tolerance, field", [
    (["net_power_W", WEAR], [0.01, 0.02, 0.03], "--tolerance"),   # three tolerances for two outputs
    ("net_power_W", 1.5, "--tolerance"),                           # not a relative error
    ({"net_power_W": 0.0}, None, "--tolerance"),
    ([], [0.01], "--refine"),
])
def test_refinement_targets_refuse_bad_tolerances(output, tolerance, field):
    from milltwin.dem.sweep import refine_targets

    with pytest.raises(InputError) as e:
        refine_targets(output, tolerance)
    assert e.value.field == field


def test_holdout_errors_frame(tmp_path):
    spec = SweepSpec.from_toml(write_sweep(tmp_path))
    ck = Checkpoint(tmp_path / "ck", spec.hash())
    recs = run_points(spec, spec.grid_points(), ck, evaluator=bump)
    table = table_from_records(spec, recs)
    w = spec.axes["liner_state"][1]
    frame = holdout_errors(table, [bump(spec, (0.6, 0.25, w))])
    row = frame.iloc[0]
    assert row["output"] == OUT and row["dem"] == pytest.approx(bump(spec, (0.6, 0.25, w))["values"][OUT])
    assert row["relative_error"] == pytest.approx(abs(row["table"] - row["dem"]) / row["dem"])


def test_reading_a_sweep_runs_no_campaign(tmp_path, monkeypatch):
    """Reading a sweep file never runs a simulation: a sweep whose campaign is still to be made is read and
    checked, ``SweepSpec.from_toml`` refuses it naming liner.campaign, and only ``make_campaign`` runs it."""
    import milltwin.dem.sweep as sweep_mod
    from milltwin.dem.sweep import SweepFile

    calls = []

    def fake_campaign(*args, **kwargs):
        calls.append(args)
        return read_campaign_profiles(DATA / "small_campaign")

    monkeypatch.setattr(sweep_mod, "run_campaign", fake_campaign)
    p = write_sweep(tmp_path, **{f'campaign = "{DATA / "small_campaign"}"':
                                 f'campaign = "{tmp_path / "new_campaign"}"\ncampaign_speed_fraction_critical = 0.6\n'
                                 'campaign_filling_fraction = 0.3\ncampaign_to_fraction = 0.2\ncampaign_snapshots = 2'})
    sf = SweepFile.read(p)
    assert sf.campaign_needed and calls == []
    with pytest.raises(InputError, match="liner.campaign"):
        SweepSpec.from_toml(p)
    assert calls == []
    sf.make_campaign()
    assert len(calls) == 1 and not sf.campaign_needed
    spec = sf.spec()
    assert [float(w) for w in spec.axes["liner_state"]] == sorted(read_campaign_profiles(DATA / "small_campaign"))


@pytest.mark.skipif(__import__("shutil").which("liggghts") is None, reason="LIGGGHTS is not installed")
def test_a_sweep_through_liggghts_records_its_engine(tmp_path):
    """``[engine] name = "liggghts"``: every point exported, run by LIGGGHTS and read back; the table records
    the engine of each point, carries power and torque (not the engine's wear), and its power grows with the
    filling as the charge's mass does. The engine is part of the sweep's hash (a checkpoint of the built-in
    engine's points is not reused)."""
    from milltwin.dem.sweep import evaluate_point

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    built = SweepSpec.from_toml(write_sweep(tmp_path / "a"))
    spec = SweepSpec.from_toml(write_sweep(tmp_path / "b", **{"[measure]": '[engine]\nname = "liggghts"\n\n[measure]'}))
    assert spec.engine["name"] == "liggghts" and spec.hash() != built.hash()
    table = run_sweep(spec, tmp_path / "ck")
    assert set(table.provenance["engines"]) == {"liggghts"} and len(table.provenance["engines"]) == 8
    assert "net_power_W" in table.outputs and "wear_volume_rate_m3_s" not in table.outputs
    P = table.values["net_power_W"]
    assert np.all(P[:, 1, :] > P[:, 0, :]) and np.all(P > 0)
    omega = table.axes["speed_fraction_critical"][:, None, None] * spec.base_case.critical_speed_rad_s
    assert np.allclose(table.values["torque_N_m"] * omega, P, rtol=1e-9)          # P = T omega at each speed
    assert evaluate_point(built, built.grid_points()[0])["engine"] == "builtin"


def test_a_liggghts_engine_that_is_not_installed_is_refused(tmp_path):
    p = write_sweep(tmp_path, **{"[measure]": '[engine]\nname = "liggghts"\ncommand = "no-such-liggghts"\n\n[measure]'})
    with pytest.raises(InputError, match="engine.command"):
        SweepSpec.from_toml(p)
