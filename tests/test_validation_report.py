"""The validation report (benchmarks/validation.py): its peak finder against an analytic parabola, the MSHTS
charge reading against the paper's masses, and the report pipeline on the rows that need no DEM run."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import validation  # noqa: E402
from milltwin.dem import MillCase  # noqa: E402


def test_parabola_peak_is_exact_for_a_parabola():
    # three points of y = 7 - 40 (x - 0.413)^2 determine it: the vertex comes back to rounding error
    x = np.array(validation.GRID_FILLINGS)
    peak, inside = validation.parabola_peak(x, 7.0 - 40.0 * (x - 0.413) ** 2)
    assert inside
    assert peak == pytest.approx(0.413, abs=1e-9)


def test_parabola_peak_flags_a_maximum_at_the_end_of_the_range():
    x = np.array(validation.GRID_FILLINGS)
    peak, inside = validation.parabola_peak(x, x)          # rising throughout: the peak is beyond the grid
    assert not inside and peak == x[-1]


def test_mshts_case_carries_the_plant_charge():
    """Seed 003 Sec. 3.2: ball loading 42 % (275-285 t in the 140 m3 mill) with the ore holdup of Table 1
    (4 t per 0.4 m section) in the bed's voids. The case's balls at bulk filling 0.42 must carry the balls'
    and the ore's mass: 0.42 x 0.6 x 7700 kg/m3 of steel plus 4000 kg / (0.4 m section volume) of ore,
    to the 0.5 % that rounding the particle count to an integer allows (4836 balls)."""
    case = MillCase.from_toml(ROOT / "scenarios" / "cases" / "mshts_5500x6500_slice.toml")
    section_m3 = math.pi * case.radius_m ** 2 * 0.4
    slice_m3 = math.pi * case.radius_m ** 2 * case.slice_length_m
    mass = sum(c.count * c.mean_volume_m3() * case.materials[c.material].density_kg_m3 for c in case.charge)
    expected = (0.42 * 0.6 * 7700.0 + 4000.0 / section_m3) * slice_m3
    assert mass == pytest.approx(expected, rel=5e-3)
    # the ore fits: its solid volume (3200 kg/m3, Table 1) is less than the bed's voids (porosity 0.4)
    assert 4000.0 / 3200.0 < 0.4 * 0.42 * section_m3
    # the plant's ball mass: 42 % of the 140 m3 working volume at 0.6 x 7700 kg/m3 lies in the stated 275-285 t
    # within the 3 % by which the paper's own 42 % and 275-285 t disagree
    assert 0.42 * 140.0 * 0.6 * 7700.0 == pytest.approx(280e3, rel=0.03)


def test_report_rows_from_stored_measurements(tmp_path):
    """The rows that need no DEM run come from the committed benchmark files; every row has a verdict."""
    assert validation.main(["--quick", "--groups", "tables", "--out", str(tmp_path), "--quiet"]) == 0
    text = (tmp_path / "validation.md").read_text()
    assert "CI-sized runs" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and not ln.startswith("| figure")]
    assert len(rows) >= 8
    for ln in rows:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        assert cells[6].strip("*") in {"pass", "fail", "differs", "not run"}, ln


def test_two_means_are_separated_only_beyond_two_standard_errors_of_their_difference():
    # the difference of two independent means has SE hypot(sa, sb): 3-4-5, so SE = 5 and the bar is 10
    assert validation._separated(10.1, 0.0, 3.0, 4.0)
    assert not validation._separated(9.9, 0.0, 3.0, 4.0)
    assert not validation._separated(0.0, 9.9, 3.0, 4.0)


@pytest.mark.slow
def test_quick_power_rows_run_end_to_end(tmp_path):
    """CI-sized MSHTS runs (thin slice, short window) produce the power rows; a second call reads them back."""
    assert validation.main(["--quick", "--groups", "seed003_power", "--out", str(tmp_path), "--quiet"]) == 0
    runs = sorted((tmp_path / "results").glob("*.json"))
    assert [p.stem for p in runs] == ["mshts_plant_point_paper_stiffness", "mshts_plant_point_soft"]
    stamp = [p.stat().st_mtime_ns for p in runs]
    assert validation.main(["--quick", "--groups", "seed003_power", "--out", str(tmp_path), "--quiet"]) == 0
    assert [p.stat().st_mtime_ns for p in runs] == stamp        # not run again: same case hash
    assert "MSHTS 5500 x 6500 net power" in (tmp_path / "validation.md").read_text()


def test_drive_input_power_is_the_net_power_over_the_drive_trains_efficiency():
    """The seed-003 drive at the plant's 13.69 rpm and 3.7 MW: input = net / (gear x motor efficiency), with
    the gear's 0.98 and a 4 MW induction motor's efficiency near full load between 0.93 and 0.99."""
    w = 13.69 * 2 * math.pi / 60
    P_in = validation.drive_input_power_W(3.7e6, w)
    eta = 3.7e6 / P_in
    assert 0.98 * 0.93 < eta < 0.98 * 0.99
    # and the input grows with the load (the motor's losses are positive and rise with current)
    assert validation.drive_input_power_W(3.0e6, w) < P_in - 0.7e6 / 0.98
