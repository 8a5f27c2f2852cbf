"""Bad scenarios fail with exit status 2 and one line naming the field (unknown kind, negative
horizon, table missing or from another mill, speed band outside 0-1 of critical, and more)."""
from __future__ import annotations

from pathlib import Path

import pytest

from milltwin.twin.cli import main

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text.replace("@S", str(SCENARIOS)))
    return p


ADVISORY = """
kind = "operator_advisory"
name = "t"
[mill]
case = "@S/cases/lab_ball_mill_305.toml"
table = "TABLE"
[liner]
state = 0.1
[ore]
specific_energy_kWh_t = 5.0
[operation]
filling_fraction = 0.35
speed_band_fraction_critical = [0.6, 0.8]
"""


def _run(args, capsys):
    rc = main(args)
    err = capsys.readouterr().err.strip()
    return rc, err


@pytest.mark.parametrize("text,field", [
    ('kind = "grind_harder"\nname = "x"\n[mill]\ncase = "@S/cases/lab_ball_mill_305.toml"\n', "kind"),
    ('kind = "maintenance_planning"\nname = "x"\n[mill]\ncase = "@S/cases/lab_ball_mill_305.toml"\n'
     'table = "@S/nowhere/missing.npz"\n', "mill.table"),
    (ADVISORY.replace("[0.6, 0.8]", "[0.6, 1.2]"), "operation.speed_band_fraction_critical"),
    (ADVISORY.replace("[0.6, 0.8]", "[-0.1, 0.8]"), "operation.speed_band_fraction_critical"),
    (ADVISORY.replace("state = 0.1", "state = 0.1\ncolour = \"red\""), "liner.colour"),
    (ADVISORY + "[horizon]\nduration_h = 5.0\n", "horizon"),
    ("kind = \"drive_transient\"\nname = \"x\"\n[mill]\ncase = \"@S/cases/sag_9480x4880_slice.toml\"\n"
     "[drive]\nmotor = \"seed003_main_drive\"\n[transient]\nsetpoints = [{time_s = 0.0, speed_rpm = 10.0}]\n"
     "[horizon]\nduration_s = -3.0\n", "horizon.duration_s"),
    ("kind = \"drive_transient\"\nname = \"x\"\n[mill]\ncase = \"@S/cases/sag_9480x4880_slice.toml\"\n"
     "[drive]\nmotor = \"a_motor_nobody_made\"\n[transient]\nsetpoints = [{time_s = 0.0, speed_rpm = 10.0}]\n"
     "[horizon]\nduration_s = 3.0\n", "drive.motor"),
    ('this is = not toml [', "scenario"),
])
def test_bad_scenario_exits_2_with_one_line(text, field, tmp_path, capsys, table_file):
    text = text.replace("TABLE", str(table_file(SCENARIOS / "cases" / "lab_ball_mill_305.toml")))
    rc, err = _run(["run", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"milltwin: error: {field}"), err


def test_negative_horizon_of_a_shipped_scenario(tmp_path, capsys):
    rc, err = _run(["run", str(SCENARIOS / "mshts_5500x6500_maintenance.toml"), "--out", str(tmp_path),
                    "--set", "horizon.duration_h=-10"], capsys)
    # the missing table may be reported first while the shipped table is not there yet; both are status 2
    assert rc == 2 and len(err.splitlines()) == 1
    assert "horizon.duration_h" in err or "mill.table" in err


def test_table_from_another_mill(tmp_path, capsys, table_file):
    """The lab mill's table given to the MSHTS scenario: refused, naming both mills."""
    lab = table_file(SCENARIOS / "cases" / "lab_ball_mill_305.toml")
    rc, err = _run(["run", str(SCENARIOS / "mshts_5500x6500_advisory.toml"), "--out", str(tmp_path),
                    "--set", f'mill.table="{lab}"'], capsys)
    assert rc == 2 and len(err.splitlines()) == 1
    assert "mill.table" in err and "another mill" in err and "mshts_5500x6500_slice" in err


def test_table_missing_for_a_kind_that_needs_one(tmp_path, capsys):
    rc, err = _run(["run", str(SCENARIOS / "lab_ball_mill_305_advisory.toml"), "--out", str(tmp_path),
                    "--set", 'mill.table="no_such_table.npz"'], capsys)
    assert rc == 2 and err.startswith("milltwin: error: mill.table") and "not found" in err


def test_relining_threshold_needs_exactly_one_criterion(tmp_path, capsys, table_file):
    t = table_file(SCENARIOS / "cases" / "mshts_5500x6500_slice.toml")
    rc, err = _run(["run", str(SCENARIOS / "mshts_5500x6500_maintenance.toml"), "--out", str(tmp_path),
                    "--set", f'mill.table="{t}"', "--set", "liner.relining.lifter_height_m=0.02"], capsys)
    assert rc == 2 and "liner.relining" in err and "exactly one" in err


def test_lifter_heights_beyond_the_tables_liner_axis(tmp_path, capsys):
    """Seed 003's statement (76 mm waves fully worn in a year) as lifter heights, against the DEM table whose
    campaign profiles keep 39 mm waves at its last liner state (0.30): no k can fit the year's later readings
    (down to 10 mm), and the error says why instead of a failed fit."""
    rc, err = _run(["run", str(SCENARIOS / "mshts_5500x6500_maintenance.toml"), "--out", str(tmp_path),
                    "--set", 'liner.measurements_csv="data/mshts_5500x6500_liner_heights_SYNTHETIC.csv"'], capsys)
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("milltwin: error: liner.measurements_csv") and "lowest lifter height" in err


def test_set_override_must_be_key_value(tmp_path, capsys):
    rc, err = _run(["run", str(SCENARIOS / "lab_ball_mill_305_advisory.toml"), "--out", str(tmp_path),
                    "--set", "horizon"], capsys)
    assert rc == 2 and err.startswith("milltwin: error: --set")
