"""Bad case files are refused with exit status 2 and one line naming the field, value and what is allowed."""
import subprocess
import sys
from pathlib import Path

import pytest

from milltwin.dem.case import MillCase
from milltwin.millbase.errors import InputError
from milltwin.twin.cli import main

GOOD = (Path(__file__).parent / "data" / "small_mill.toml").read_text()


def _variant(tmp_path, old, new):
    assert old in GOOD, old
    p = tmp_path / "case.toml"
    p.write_text(GOOD.replace(old, new, 1))
    return p


BAD = [
    # (what is changed, replaced by, field named in the message)
    ("filling_fraction = 0.3", "filling_fraction = -0.1", "charge[0].filling_fraction"),
    ("filling_fraction = 0.3", "filling_fraction = 1.0", "charge[0].filling_fraction"),
    ("height_m = 0.015", "height_m = 0.2", "liner.lifters.height_m"),
    ("fraction_critical = 0.6", "fraction_critical = 0.6\nrpm = 40.0", "speed"),
    ("[mill]", "[mill]\nlenght_m = 1.0", "mill.lenght_m"),
    ("inside_diameter_m = 0.2", 'inside_diameter_m = "0.2"', "mill.inside_diameter_m"),
    ("count = 6", "count = 6.5", "liner.lifters.count"),
    ("restitution = 0.5", "restitution = 1.5", "contact.pair[0].restitution"),
    ('material = "steel"\nshell_segments', 'material = "unobtainium"\nshell_segments', "liner.material"),
    ("[numerics]", "[numerics]\ntime_step_s = 0.01", "numerics.time_step_s"),
]


@pytest.mark.parametrize("old,new,field", BAD)
def test_bad_case_exits_2_with_one_line(tmp_path, capsys, old, new, field):
    path = _variant(tmp_path, old, new)
    code = main(["dem", "run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert field in err and "Traceback" not in err
    assert not (tmp_path / "out" / "result.json").exists()


def test_time_step_above_the_limit_names_the_limit(tmp_path):
    path = _variant(tmp_path, "[numerics]", "[numerics]\ntime_step_s = 0.01")
    from milltwin.dem.simulation import choose_time_step

    with pytest.raises(InputError, match="stability limit") as exc:
        choose_time_step(MillCase.from_toml(path))
    assert exc.value.field == "numerics.time_step_s"


def test_time_step_below_the_limit_is_kept(tmp_path):
    path = _variant(tmp_path, "[numerics]", "[numerics]\ntime_step_s = 2e-5")
    from milltwin.dem.simulation import choose_time_step

    ts = choose_time_step(MillCase.from_toml(path))
    assert ts.dt_s == 2e-5 and not ts.automatic and ts.stability_limit_s > 2e-5


def test_auto_time_step_is_the_safety_fraction_of_the_limit():
    from milltwin.dem.simulation import choose_time_step

    ts = choose_time_step(MillCase.from_toml(Path(__file__).parent / "data" / "small_mill.toml"))
    assert ts.automatic and ts.dt_s == pytest.approx(0.2 * ts.stability_limit_s, rel=1e-12)


def test_real_cli_process_exit_status(tmp_path):
    path = _variant(tmp_path, "filling_fraction = 0.3", "filling_fraction = 1.2")
    p = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "dem", "run", str(path), "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "charge[0].filling_fraction" in p.stderr


def test_missing_file_and_bad_toml(tmp_path, capsys):
    assert main(["dem", "run", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    assert main(["dem", "run", str(bad), "--out", str(tmp_path)]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_all_shipped_cases_load():
    cases = sorted((Path(__file__).parents[2] / "scenarios" / "cases").glob("*.toml"))
    assert len(cases) >= 10
    for c in cases:
        case = MillCase.from_toml(c)
        assert case.n_particles > 0 and case.profile.n_segments >= 24


def test_archard_factor_from_the_steel_table(tmp_path):
    path = _variant(tmp_path, "archard_k_m3_per_J = 3e-6", 'archard_steel = "110G13L"')
    case = MillCase.from_toml(path)
    # seed 003 Table 5: 110G13L, K = 2.5e-6 (as printed)
    assert case.wear.models == ("archard",) and case.archard_k_m3_per_J == 2.5e-6
    bad = _variant(tmp_path, "archard_k_m3_per_J = 3e-6", 'archard_steel = "cheese"')
    with pytest.raises(InputError) as e:
        MillCase.from_toml(bad)
    assert e.value.field == "wear.archard_steel"
