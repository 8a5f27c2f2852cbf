"""Run time against error: the choice of settings for a tolerance, and applying settings to a case."""
import subprocess
import sys

import pytest

from milltwin import dem
from milltwin.dem import tolerance as T
from milltwin.dem.simulation import choose_time_step


def row(p, v, speedup, power, wear=0.0, toe=0.0, shoulder=0.0):
    return {"parameter": p, "value": v, "speedup": speedup,
            "errors": {"power": power, "wear": wear, "toe": toe, "shoulder": shoulder}}


# a constructed table (not measured data): it fixes what the selection must do
TABLE = {"tiers": [0.02, 0.05, 0.10], "rows": [
    row("time_step_factor", 2.0, 1.9, 0.01), row("time_step_factor", 4.0, 3.5, 0.04),
    row("measure_revolutions", 0.5, 1.3, 0.015, wear=0.03), row("skin_factor", 0.4, 1.1, 0.0),
    row("coarse_grain_ratio", 2.0, 6.0, 0.09)]}


def test_fastest_combination_within_the_summed_error():
    c = T.choose(0.02, table=TABLE)
    # 2 %: dt x2 (1 %) and the exact skin change (0 %); adding 0.5 rev would sum 2.5 % in power
    assert c.settings == {"time_step_factor": 2.0, "skin_factor": 0.4}
    assert c.speedup == pytest.approx(1.9 * 1.1) and c.error_bound["power"] == pytest.approx(0.01)
    c = T.choose(0.05, table=TABLE)
    # 5 %: dt x4 (4 %) + skin beats dt x2 + 0.5 rev (1.9 x 1.3 x 1.1 = 2.7 < 3.5 x 1.1 = 3.85)
    assert c.settings == {"time_step_factor": 4.0, "skin_factor": 0.4}
    c = T.choose(0.10, table=TABLE)
    # 10 %: coarse grain (9 %) + skin; dt x2 on top would sum 10 % + ... -> 9 + 1 = 10 % is allowed
    assert c.settings == {"coarse_grain_ratio": 2.0, "time_step_factor": 2.0, "skin_factor": 0.4}
    assert max(c.error_bound.values()) <= 0.10 + 1e-12


@pytest.mark.parametrize("tol", [0.01, 0.2, -0.05])
def test_refuses_tolerances_without_data(tol):
    with pytest.raises(dem.InputError, match="measured range"):
        T.choose(tol, table=TABLE)


def test_settings_not_applicable_are_skipped():
    lab = dem.MillCase.from_toml("scenarios/cases/lab_ball_mill_305.toml")   # shared start positions
    table = {**TABLE, "reference": {"dt_over_limit": 0.084}}
    c = T.choose(0.10, lab, table)
    assert "coarse_grain_ratio" not in c.settings
    # a slice that cannot hold 2.5 coarse diameters at l = 2: coarse graining is left out as well
    phi20 = dem.MillCase.from_toml("scenarios/cases/lab_ball_mill_305_phi20.toml")
    assert T.applicable(phi20, "coarse_grain_ratio", 2.0) and not T.applicable(phi20, "coarse_grain_ratio", 4.0)
    assert not T.applicable(phi20, "slice_length_factor", 0.3)


def test_apply_scales_stiffness_time_step_slice_and_skin():
    case = dem.MillCase.from_toml("scenarios/cases/lab_ball_mill_305_phi20.toml")
    lim = choose_time_step(case).stability_limit_s
    table = {"reference": {"dt_over_limit": case.numerics.time_step_s / lim}}
    s = T.apply(case, {"stiffness_factor": 0.1, "slice_length_factor": 0.5, "skin_factor": 0.1,
                       "time_step_factor": 2.0, "measure_revolutions": 0.5}, table)
    E0 = case.materials["steel_ball"].youngs_modulus_Pa
    assert s.materials["steel_ball"].youngs_modulus_Pa == pytest.approx(0.1 * E0)
    # the step: 2 x the reference's fraction of the (softened) case's stability limit; the Hertz contact
    # frequency goes as E^0.4 (at the same impact speed), so the limit and the step grow by 0.1^-0.4
    assert s.numerics.time_step_s == pytest.approx(case.numerics.time_step_s * 0.1 ** -0.4 * 2.0, rel=1e-6)
    assert s.slice_length_m == pytest.approx(0.075) and s.charge[0].count == round(0.5 * case.charge[0].count)
    assert s.numerics.neighbour_skin_m == pytest.approx(0.002) and s.numerics.measure_revolutions == 0.5
    choose_time_step(s)                                     # still below the stability limit
    with pytest.raises(dem.InputError):
        T.apply(case, {"time_step_factor": 1e3}, table)     # above the stability limit: refused
    with pytest.raises(dem.InputError):
        T.apply(case, {"no_such_setting": 1.0}, table)


def test_cli_refuses_a_tolerance_without_data(tmp_path):
    p = subprocess.run([sys.executable, "-m", "milltwin.twin.cli", "dem", "run", "scenarios/cases/lab_ball_mill_305_phi20.toml",
                        "--out", str(tmp_path), "--quiet", "--tolerance", "0.5"], capture_output=True, text=True)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "tolerance" in p.stderr
