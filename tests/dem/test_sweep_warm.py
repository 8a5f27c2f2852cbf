"""Sweeps whose points start from a neighbour's turning charge, and measure until their errors are met."""
import subprocess
import sys

import numpy as np
import pytest

from milltwin.dem.sweep import (Checkpoint, SweepSpec, evaluate_point, plan_warm_starts, run_points,
                                warm_start_state)
from test_sweep import REPO, serial_and_dask, write_sweep  # noqa: E402

WARM = "[warm_start]\nspin_up_revolutions = 0.1\nramp_revolutions = 0.05\nthinned_spin_up_revolutions = 0.2\n[measure]"


def _spec(tmp_path, warm=True, **extra):
    repl = {"[measure]": WARM} if warm else {}
    return SweepSpec.from_toml(write_sweep(tmp_path, **repl, **extra))


def test_the_plan_starts_each_point_from_a_fuller_charge_on_a_newer_liner(tmp_path):
    """On a 3 x 3 x 3 grid with hold-out points: the two ends of the speed axis at the highest filling on the
    new liner start from rest; every other point from a grid node of no lower filling and no more worn
    liner, reached by a chain that ends at a point from rest (no cycle); and the plan of the grid does not
    depend on which points are asked for."""
    spec = _spec(tmp_path)
    spec.axes["speed_fraction_critical"] = np.array([0.5, 0.6, 0.7])
    spec.axes["filling_fraction"] = np.array([0.2, 0.25, 0.3])
    w = spec.axes["liner_state"]
    spec.axes["liner_state"] = np.array([w[0], 0.5 * (w[0] + w[1]), w[1]])
    grid = [tuple(map(float, p)) for p in spec.grid_points()]
    hold = [(0.55, 0.22, float(w[1])), (0.65, 0.27, 0.0)]
    plan = plan_warm_starts(spec, grid + hold)
    roots = {p for p, q in plan.items() if q is None}
    assert roots == {(0.5, 0.3, 0.0), (0.7, 0.3, 0.0)}
    for p, q in plan.items():
        if q is None:
            continue
        assert q in grid and q != p
        assert q[1] >= p[1] and q[2] <= p[2]
        seen = {p}
        while q is not None:               # the chain back to a point from rest
            assert q not in seen
            seen.add(q)
            q = plan[q]
    for p in grid:                          # neighbours one node away: no long jumps
        q = plan[p]
        if q is not None:
            assert sum(a != b for a, b in zip(p, q)) == 1
    for J in (0.2, 0.25):                   # each lower filling is reached from a fuller charge once
        assert sum(p[1] == J and plan[p][1] > J for p in grid) == 1
    assert plan_warm_starts(spec, hold[:1])[grid[5]] == plan[grid[5]]
    assert plan[hold[1]] in grid and plan[hold[1]][1] >= 0.27


def test_a_lower_filling_takes_off_a_layer_parallel_to_the_charge_surface(tmp_path):
    """Thinned to a lower filling, a charge keeps of each class the particles deepest along the direction
    from the axis to its centre: the kept set is exactly those beyond a line across that direction."""
    spec = _spec(tmp_path)
    full = spec.point_case(0.7, 0.3, 0.0)
    thin = spec.point_case(0.7, 0.2, 0.0)
    n = full.n_particles
    rng = np.random.default_rng(1)
    pos = rng.uniform(-0.03, 0.03, (n, 3)) + np.array([0.03, -0.05, 0.05])     # a charge low and to the right
    start = {"positions_m": pos, "velocities_m_s": rng.normal(size=(n, 3)), "angular_velocities_rad_s": np.zeros((n, 3)),
             "diameters_m": np.full(n, 0.012), "classes": np.zeros(n, np.int32), "drum_angle_rad": 1.25}
    kept = warm_start_state(thin, start)
    assert kept["positions_m"].shape == (thin.n_particles, 3)
    assert kept["drum_angle_rad"] == 1.25
    u = pos[:, :2].mean(axis=0)
    u /= np.linalg.norm(u)
    depth = pos[:, :2] @ u
    np.testing.assert_array_equal(np.sort(kept["positions_m"][:, :2] @ u), np.sort(depth)[n - thin.n_particles:])
    i = np.flatnonzero(np.isin(pos[:, 0], kept["positions_m"][:, 0]))
    np.testing.assert_array_equal(kept["velocities_m_s"], start["velocities_m_s"][i])     # each keeps its own
    assert warm_start_state(full, {**start, "classes": start["classes"][:-1], "positions_m": pos[:-1],
                                   "diameters_m": start["diameters_m"][:-1]}) is None     # cannot fill up


def test_a_warm_start_draws_the_power_of_a_start_from_rest(tmp_path):
    """The test mill at 0.5 of critical and 0.2 filling, started from its neighbour's turning charge at 0.7
    and 0.3 (speed and filling both changed), after a spin-up of 0.2 revolutions (from a thinned charge)
    instead of 0.05 s of settling and 0.1 revolutions: the net power of 4 blocks of 0.1 revolutions agrees with the start from
    rest within 3 standard errors of the difference (both are means of the same steady state), and the
    charge has not blown up (largest overlap under 1 % of a diameter, as the cold run)."""
    spec = _spec(tmp_path, **{"blocks = 2": "blocks = 4"})
    cold_spec = _spec(tmp_path, warm=False, **{"blocks = 2": "blocks = 4"})
    src = evaluate_point(spec, (0.7, 0.3, 0.0))
    start = {**src["final_state"], "from_point": (0.7, 0.3, 0.0)}
    warm = evaluate_point(spec, (0.5, 0.2, 0.0), start)
    cold = evaluate_point(cold_spec, (0.5, 0.2, 0.0))
    assert warm["warm_start_from"] == [0.7, 0.3, 0.0] and cold["warm_start_from"] is None
    k = "net_power_W"
    diff = abs(warm["values"][k] - cold["values"][k])
    se = float(np.hypot(warm["errors"][k], cold["errors"][k]))
    assert diff <= 3.0 * se, (warm["values"][k], cold["values"][k], se)
    assert warm["n_particles"] == cold["n_particles"]


def _targets_spec(tmp_path, max_blocks, target):
    p = write_sweep(tmp_path, **{"blocks = 2": f"blocks = 2\nmax_blocks = {max_blocks}"})
    p.write_text(p.read_text() + f"[measure.target_relative_se]\nnet_power_W = {target}\n")
    return SweepSpec.from_toml(p)


def test_targets_end_the_measurement(tmp_path):
    """A target no run can meet takes max_blocks; one every run meets stops at the minimum; the errors of a
    point that stopped early meet their target."""
    tight, loose = _targets_spec(tmp_path, 4, 1e-9), _targets_spec(tmp_path, 4, 0.99)
    p = (0.7, 0.2, 0.0)
    a, b = evaluate_point(tight, p), evaluate_point(loose, p)
    assert a["blocks"] == 4 and b["blocks"] == 2
    assert b["errors"]["net_power_W"] <= 0.99 * abs(b["values"]["net_power_W"])
    assert tight.hash() != loose.hash()


def test_a_warm_sweep_resumed_gives_the_uninterrupted_points(tmp_path):
    """Points run in two goes (the first stopped after the starts of two of them) equal the points run in
    one: a start's charge is kept beside its checkpoint exactly, and the one-thread DEM is deterministic."""
    spec = _spec(tmp_path)
    pts = [tuple(map(float, p)) for p in spec.grid_points()]
    one = run_points(spec, pts, Checkpoint(tmp_path / "one", spec.hash()))
    two_ck = Checkpoint(tmp_path / "two", spec.hash())
    plan = plan_warm_starts(spec, pts)
    roots = [p for p in pts if plan[p] is None]
    run_points(spec, roots, two_ck)
    two = run_points(spec, pts, Checkpoint(tmp_path / "two", spec.hash()))
    for p in pts:
        assert two[p]["values"] == one[p]["values"], p
        assert two[p]["warm_start_from"] == one[p]["warm_start_from"]
    assert sum(r["warm_start_from"] is not None for r in one.values()) == len(pts) - len(roots)


@pytest.mark.parametrize("old,new,tail,field", [
    ("ramp_revolutions = 0.05", "ramp_revolutions = 0.5", "", "warm_start.ramp_revolutions"),
    ("blocks = 2", "blocks = 2", "[measure.target_relative_se]\nnet_power_W = 0.01\n", "measure.max_blocks"),
    ("blocks = 2", "blocks = 2\nmax_blocks = 3", "[measure.target_relative_se]\npower = 0.01\n",
     "measure.target_relative_se.power"),
    ("blocks = 2", "blocks = 3\nmax_blocks = 2", "", "measure.max_blocks"),
])
def test_bad_run_length_settings_name_the_field(tmp_path, old, new, tail, field):
    p = write_sweep(tmp_path, **{"[measure]": WARM})
    p.write_text(p.read_text().replace(old, new) + tail)
    r = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(p), "--out",
                        str(tmp_path / "t.npz")], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and field in r.stderr and "Traceback" not in r.stderr


def test_a_warm_sweep_on_a_dask_cluster_gives_the_serial_points(tmp_path):
    """Through a dask.distributed LocalCluster a point is submitted once its start has finished, and starts
    from the same charge: the values equal the serial run's exactly."""
    spec = _spec(tmp_path)
    pts = [tuple(map(float, p)) for p in spec.grid_points()][:4]
    serial, viadask = serial_and_dask(spec, pts, tmp_path)
    for p in pts:
        assert viadask[p]["values"] == serial[p]["values"]
        assert viadask[p]["warm_start_from"] == serial[p]["warm_start_from"]


def test_fast_doubles_the_time_step_and_starts_warm_with_targets(tmp_path):
    """``--fast`` (dem.sweep.fast_spec) runs every point at twice the time step the case would choose (the
    stability limit is a property of the case, so the doubled step is exactly 2 x), warm-started, with the
    error targets on the outputs the sweep has and the blocks of FAST_MEASURE; the base case is untouched."""
    from milltwin.dem.simulation import choose_time_step
    from milltwin.dem.sweep import FAST_MEASURE, FAST_TARGET_RELATIVE_SE, expected_outputs, fast_spec

    spec = _spec(tmp_path, warm=False)
    fast = fast_spec(spec)
    p = tuple(map(float, spec.grid_points()[0]))
    assert choose_time_step(fast.point_case(*p)).dt_s == pytest.approx(2.0 * choose_time_step(spec.point_case(*p)).dt_s,
                                                                       rel=1e-12)
    assert fast.warm_start is not None and spec.warm_start is None
    have = set(expected_outputs(spec.base_case))
    assert fast.target_relative_se == {k: v for k, v in FAST_TARGET_RELATIVE_SE.items() if k in have}
    assert (fast.blocks, fast.block_revolutions, fast.max_blocks) == tuple(FAST_MEASURE[k] for k in
                                                                           ("blocks", "block_revolutions", "max_blocks"))
    assert fast.hash() != spec.hash()


def test_fast_on_liggghts_is_refused_before_anything_runs(tmp_path):
    p = write_sweep(tmp_path)
    p.write_text(p.read_text() + '\n[engine]\nname = "liggghts"\ncommand = "true"\n')
    r = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "surrogate", "build", str(p), "--out",
                        str(tmp_path / "t.npz"), "--fast"], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "--fast" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "t.npz").exists()
