"""One test per class of bad input: each must exit 2 with one line naming the field, before any work starts
(the DEM, the sweep, the twin's models and the drive simulation are replaced by a stand-in that records
"would run"; see tests/test_fuzz_inputs.py). A run that stops for numerical reasons is exit 3 and is not
tested here."""
from __future__ import annotations

import shutil
import socket
import threading
import time
import zipfile

import pytest

from test_fuzz_inputs import SC, _lab_case_dict, _lab_sweep_dict, _scenario_dict, no_work, result_files, run_cli, to_toml


def refused(argv, field, *, out=None):
    """Run argv under the no-work stand-ins; assert exit 2, one stderr line naming ``field``, nothing written."""
    with no_work():
        outcome, lines, _ = run_cli(argv)
    assert outcome == 2, (outcome, lines)
    assert len(lines) == 1, lines
    assert f"{field} = " in lines[0], lines[0]
    if out is not None:
        assert not result_files(out)
    return lines[0]


def write(tmp_path, name, data):
    p = tmp_path / name
    p.write_text(to_toml(data)) if isinstance(data, dict) else p.write_bytes(data)
    return p


def dem_run(tmp_path, case: dict):
    return ["dem", "run", write(tmp_path, "case.toml", case), "--out", tmp_path / "out", "--quiet"]


def sweep_build(tmp_path, sweep: dict):
    return ["surrogate", "build", write(tmp_path, "sweep.toml", sweep), "--out", tmp_path / "t.npz", "--quiet"]


def twin_run(tmp_path, sc: dict):
    return ["run", write(tmp_path, "scenario.toml", sc), "--out", tmp_path / "out"]


# ------------------------------------------------------------------------------------ were tracebacks
@pytest.mark.parametrize("kind", ["case", "scenario", "sweep"])
@pytest.mark.parametrize("encoding", ["latin-1", "binary"])
def test_toml_that_is_not_utf8_names_the_file(tmp_path, kind, encoding):
    """A Latin-1 or binary TOML file raised UnicodeDecodeError; it names its field and the byte."""
    src = {"case": SC / "cases/lab_ball_mill_305.toml", "scenario": SC / "lab_ball_mill_305_advisory.toml",
           "sweep": SC / "tables/lab_ball_mill_305.sweep.toml"}[kind]
    text = src.read_text()
    blob = ("# r\u00e9sum\u00e9\n" + text).encode("latin-1", "replace") if encoding == "latin-1" else \
        text.encode()[:200] + b"\xff\xfe\x00\x81" + text.encode()[200:]
    f = write(tmp_path, "in.toml", blob)
    argv = {"case": ["dem", "run", f, "--out", tmp_path / "o"], "scenario": ["run", f, "--out", tmp_path / "o"],
            "sweep": ["surrogate", "build", f, "--out", tmp_path / "o.npz"]}[kind]
    line = refused(argv, kind, out=tmp_path / "o")
    assert "not UTF-8" in line


@pytest.mark.parametrize("damage", ["truncated", "bit flip in the data"])
def test_damaged_table_in_eval_and_in_a_scenario(tmp_path, damage):
    """A truncated or bit-flipped .npz raised BadZipFile / zlib.error in `surrogate eval` and in a scenario."""
    blob = bytearray((SC / "tables/lab_ball_mill_305.npz").read_bytes())
    if damage == "truncated":
        blob = blob[: len(blob) // 2]
    else:
        with zipfile.ZipFile(SC / "tables/lab_ball_mill_305.npz") as z:
            info = z.infolist()[1]             # a compressed array: flip a byte in its deflate stream
        i = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
        blob[i] ^= 0x10
    t = write(tmp_path, "t.npz", bytes(blob))
    refused(["surrogate", "eval", t, "--speed", "0.6", "--filling", "0.3"], "table")
    sc = _scenario_dict("lab_ball_mill_305_advisory")
    sc["mill"]["table"] = str(t)
    refused(twin_run(tmp_path, sc), "mill.table", out=tmp_path / "out")


def test_non_numeric_cells_name_column_and_row(tmp_path):
    """A non-numeric cell in a polyline, positions or measurements CSV raised ValueError."""
    prof = (SC / "tables/lab_ball_mill_305_campaign/profiles/profile_00.csv").read_text().splitlines()
    prof[5] = "abc," + prof[5].split(",", 1)[1]
    (tmp_path / "p.csv").write_text("\n".join(prof) + "\n")
    case = _lab_case_dict()
    del case["liner"]["lifters"]
    case["liner"]["profile_csv"] = str(tmp_path / "p.csv")
    line = refused(dem_run(tmp_path, case), "liner.profile_csv[x_m]")
    assert "row 5" in line

    pos = (SC / "cases/data/balls_init_d10_h20.csv").read_text().splitlines()
    pos[3] = ",".join(pos[3].split(",")[:4] + ["ten mm"])
    (tmp_path / "x.csv").write_text("\n".join(pos) + "\n")
    case = _lab_case_dict()
    case["initial"]["positions_csv"] = str(tmp_path / "x.csv")
    refused(dem_run(tmp_path, case), "initial.positions_csv[d]")

    (tmp_path / "m.csv").write_text("operating_h,liner_mass_kg\n0,76000\n1000,n/a\n2000,74000\n")
    sc = _scenario_dict("mshts_5500x6500_maintenance")
    sc["liner"]["measurements_csv"] = str(tmp_path / "m.csv")
    refused(twin_run(tmp_path, sc), "liner.measurements_csv[liner_mass_kg]", out=tmp_path / "out")


@pytest.mark.parametrize("path, value, field", [
    (("charge", 0, "count"), 100_000_000_000, "charge[0].count"),
    (("liner", "shell_segments"), 1_000_000_000, "liner.shell_segments"),
    (("mill", "inside_diameter_m"), 1e300, "mill.inside_diameter_m"),
    (("charge", 0, "diameter_m"), 1e300, "charge[0].diameter_m"),
])
def test_sizes_that_cannot_be_allocated_are_refused_first(tmp_path, path, value, field):
    """count = 1e11, shell_segments = 1e9 or diameter = 1e300 ran out of memory or overflowed before a check."""
    case = _lab_case_dict()
    del case["initial"]                        # the positions CSV would fix the count
    d = case
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    t0 = time.perf_counter()
    refused(dem_run(tmp_path, case), field)
    assert time.perf_counter() - t0 < 30       # refused on reading, not after an allocation (reason: memory)


def test_particles_from_a_filling_are_limited_too(tmp_path):
    """A filling of 1 mm balls in a 20 m drum would be ~1e13 particles: refused naming the filling."""
    case = _lab_case_dict()
    del case["initial"]
    case["mill"].update(inside_diameter_m=20.0, slice_length_m=1.0, full_length_m=10.0)
    del case["speed"]["rpm"]
    case["speed"]["fraction_critical"] = 0.7
    del case["liner"]["lifters"]["count"], case["charge"][0]["count"]
    case["liner"]["lifters"]["count"] = 0
    case["charge"][0].update(diameter_m=0.001, filling_fraction=0.3)
    refused(dem_run(tmp_path, case), "charge[0].filling_fraction")


def test_truncated_checkpoint_point_is_named(tmp_path):
    """A truncated checkpoint JSON raised JSONDecodeError in `surrogate build`."""
    ck = tmp_path / "ck"
    shutil.copytree(SC / "tables/lab_ball_mill_305.checkpoint", ck)
    victim = sorted((ck / "points").glob("*.json"))[3]
    victim.write_text(victim.read_text()[:40])
    import milltwin.dem.simulation  # noqa: F401  (the submodule patched below)
    from milltwin import dem
    with pytest.MonkeyPatch.context() as mp:   # the real sweep runner reads the checkpoint; no DEM may start
        from test_fuzz_inputs import _stop

        mp.setattr(dem.simulation.Simulation, "__init__", _stop)
        outcome, lines, _ = run_cli(["surrogate", "build", write(tmp_path, "s.toml", _lab_sweep_dict()), "--out",
                                     tmp_path / "t.npz", "--checkpoint", ck, "--quiet"])
    assert outcome == 2 and len(lines) == 1 and "--checkpoint = " in lines[0] and victim.name in lines[0], lines
    assert not (tmp_path / "t.npz").exists()


@pytest.mark.parametrize("rows, field", [
    ("0,70000\n1000,72000\n2000,74000\n3000,76000\n", "liner.measurements_csv.liner_mass_kg"),   # rising mass
    ("0,1e12\n1000,0.99e12\n2000,0.98e12\n", "liner.measurements_csv.liner_mass_kg"),           # 1e12 kg
    ("0,76000\n1000,-75000\n2000,74000\n", "liner.measurements_csv.liner_mass_kg"),             # negative mass
    ("0,76000\n1000,75000\n1e9,74000\n", "liner.measurements_csv.operating_h"),                  # 1e9 h (hung)
])
def test_measurements_that_no_liner_can_give(tmp_path, rows, field):
    """Rising mass (ZeroDivisionError / a nonsense fit), 1e12 kg (OverflowError), a negative mass (accepted)
    and a row at 1e9 h (hung for minutes) are refused on reading, before any output is written."""
    (tmp_path / "m.csv").write_text("operating_h,liner_mass_kg\n" + rows)
    sc = _scenario_dict("mshts_5500x6500_maintenance")
    sc["liner"]["measurements_csv"] = str(tmp_path / "m.csv")
    t0 = time.perf_counter()
    refused(twin_run(tmp_path, sc), field, out=tmp_path / "out")
    assert time.perf_counter() - t0 < 30       # reason: the 1e9 h row used to hang the calibration


# ------------------------------------------------------------------------------------ were accepted
@pytest.mark.parametrize("key, value, field", [
    ("safety_factor", -1.0, "numerics.safety_factor"),
    ("overlap_limit", 5.0, "numerics.overlap_limit"),
    ("neighbour_skin_m", 10.0, "numerics.neighbour_skin_m"),
    ("sample_every_steps", 10 ** 7, "numerics.sample_every_steps"),
    ("time_step_s", "fast", "numerics.time_step_s"),
    ("seed", -1, "numerics.seed"),
])
def test_numerics_are_checked_alike_in_cases_and_sweeps(tmp_path, key, value, field):
    """A sweep's [numerics] bypassed every check (safety_factor = -1 ran the DEM backwards, overlap_limit = 5,
    a skin of 10 m, a sampling interval longer than the window gave NaN angles): the same Numerics type now
    checks the case file and the sweep, naming the field, before any point runs."""
    case = _lab_case_dict()
    case["numerics"][key] = value
    refused(dem_run(tmp_path, case), field)
    sweep = _lab_sweep_dict()
    sweep["numerics"][key] = value
    refused(sweep_build(tmp_path, sweep), field)


def test_sweep_slice_shorter_than_the_balls(tmp_path):
    """A 1 mm slice of 10 mm balls wrote a plausible table; it is refused as in a case file."""
    sweep = _lab_sweep_dict()
    sweep["slice_length_m"] = 0.001
    refused(sweep_build(tmp_path, sweep), "mill.slice_length_m")


def test_speed_that_needs_millions_of_steps_is_refused_with_the_count(tmp_path):
    """0.001 x critical needs 11 million steps a revolution: refused above numerics.max_steps (default
    20 million, docs/case_format.md) with the count; raising max_steps lets the run start."""
    case = _lab_case_dict()
    del case["speed"]["rpm"]
    case["speed"]["fraction_critical"] = 0.001
    line = refused(dem_run(tmp_path, case), "numerics.max_steps")
    assert "time steps" in line
    case["numerics"]["max_steps"] = 10 ** 9
    with no_work():
        outcome, lines, _ = run_cli(dem_run(tmp_path, case))
    assert outcome == "would run" and not lines


def test_drive_simulate_filling(tmp_path):
    """--filling 5 simulated a mill 500 % full; --filling nan exited 3 (a stopped run) instead of 2."""
    refused(["drive", "simulate", "--filling", "5"], "--filling")
    refused(["drive", "simulate", "--filling", "nan"], "--filling")
    refused(["surrogate", "eval", SC / "tables/lab_ball_mill_305.npz", "--speed", "0.6", "--filling", "nan"], "--filling")


def test_wear_scale_factor_that_wears_the_liner_out_at_once(tmp_path):
    """wear_scale_factor = 1e300 gave a cost of 1e306 USD/t; 1e5 (inside the field's range) wears the lab
    liner out in a fraction of a second at the table's wear rates and is refused against the table."""
    for k, field in ((1e300, "liner.wear_scale_factor"), (1e5, "liner.wear_scale_factor")):
        sc = _scenario_dict("lab_ball_mill_305_advisory")
        sc["liner"]["wear_scale_factor"] = k
        refused(twin_run(tmp_path, sc), field, out=tmp_path / "out")


# ------------------------------------------------------------------------------------ were wrong or late
def test_bad_holdout_point_is_refused_before_the_sweep(tmp_path):
    """A hold-out point outside the grid failed only after every grid point had run."""
    sweep = _lab_sweep_dict()
    sweep["holdout"]["points"] = [[0.6, 0.2, 0.0], [0.95, 0.3, 0.1]]
    line = refused(sweep_build(tmp_path, sweep), "holdout.points")
    assert "speed_fraction_critical" in line


def test_refine_output_is_checked_before_the_sweep(tmp_path):
    """--refine with an output the sweep does not give failed after the refinement had run."""
    line = refused(sweep_build(tmp_path, _lab_sweep_dict()) + ["--refine", "power", "--tolerance", "0.05"], "--refine")
    assert "net_power_W" in line


def test_nominal_feed_beyond_the_mills_capacity(tmp_path):
    """nominal_feed_t_h = 1e9 printed CasADi NaN warnings and then an internal variable name."""
    for feed in (1e9, 50.0):                   # 50 t/h: inside the field's range, 7000 x the lab mill's capacity
        sc = _scenario_dict("lab_ball_mill_305_closed_loop")
        sc["ore"]["nominal_feed_t_h"] = feed
        refused(twin_run(tmp_path, sc), "ore.nominal_feed_t_h", out=tmp_path / "out")


def test_scheduler_that_answers_nothing_gives_one_line_quickly(tmp_path):
    """A dask scheduler address that accepts and never answers gave a traceback after 30 s."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(4)], daemon=True).start()
    try:
        t0 = time.perf_counter()
        line = refused(sweep_build(tmp_path, _lab_sweep_dict()) + ["--scheduler", f"tcp://127.0.0.1:{srv.getsockname()[1]}"],
                       "--scheduler")
        assert time.perf_counter() - t0 < 15   # the 5 s connect timeout, with room for a loaded machine
        assert "no dask scheduler answered" in line
    finally:
        srv.close()


def test_valid_inputs_still_reach_the_run(tmp_path):
    """Anti-test: the shipped case, sweep and scenarios pass every check and reach the stand-in."""
    for argv in (dem_run(tmp_path, _lab_case_dict()), sweep_build(tmp_path, _lab_sweep_dict()),
                 twin_run(tmp_path, _scenario_dict("lab_ball_mill_305_advisory")),
                 twin_run(tmp_path, _scenario_dict("mshts_5500x6500_maintenance")),
                 twin_run(tmp_path, _scenario_dict("lab_ball_mill_305_closed_loop"))):
        with no_work():
            outcome, lines, _ = run_cli(argv)
        assert outcome == "would run" and not lines, (argv, outcome, lines)


def test_checkpoint_that_is_a_file(tmp_path):
    """--checkpoint naming a file raised NotADirectoryError; it is refused before the sweep is read."""
    (tmp_path / "ck").write_text("")
    refused(sweep_build(tmp_path, _lab_sweep_dict()) + ["--checkpoint", tmp_path / "ck"], "--checkpoint")


def test_version_flag_and_examples_in_help(capsys):
    """`milltwin --version` names the installed version; every subcommand's help ends with an example."""
    from importlib.metadata import version

    from milltwin.twin.cli import main

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"milltwin {version('milltwin')}"
    for cmd in (["run"], ["dem", "run"], ["dem", "wear-campaign"], ["surrogate", "build"], ["surrogate", "eval"],
                ["drive", "export-fmu"], ["drive", "simulate"]):
        with pytest.raises(SystemExit):
            main(cmd + ["--help"])
        assert "example" in capsys.readouterr().out, cmd
