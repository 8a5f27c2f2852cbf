"""A case exported as a LIGGGHTS deck (dem.liggghts), run by LIGGGHTS and read back, against the engine.

Needs Debian's LIGGGHTS (``.ci/run`` installs it); skipped where the binary is missing."""
import shutil
import subprocess

import pytest

from milltwin.dem import MillCase, simulate
from milltwin.dem.liggghts import export_case, import_results

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed")


def test_an_exported_mill_run_by_liggghts_draws_the_engines_power(builders, tmp_path):
    # the small test mill (375 balls of 12 mm, 6 lifters), the same start positions, law and schedule: the two
    # codes' powers agree within 3 % (the issue's goal; measured -0.4 %, each with a standard error of ~0.9 %)
    d = builders.case_dict(**{"numerics.settle_s": 0.2, "numerics.spin_up_revolutions": 1.0,
                              "numerics.measure_revolutions": 2.0, "numerics.spin_up_ramp_revolutions": 0.0})
    case = MillCase.from_dict(d)
    ours = simulate(case)
    deck = tmp_path / "deck"
    export_case(case, deck)
    for name in ("in.milltwin", "particles.data", "liner.stl"):
        assert (deck / name).exists()
    p = subprocess.run(["liggghts", "-in", "in.milltwin", "-log", "log.liggghts", "-echo", "none"], cwd=deck,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:]
    theirs = import_results(deck)
    assert theirs["n_particles"] == ours.n_particles
    assert theirs["net_power_W"] == pytest.approx(ours.net_power_W, rel=0.03)
    # the liner's Finnie wear per region comes back, the leading faces ahead of the trailing ones (seed 002)
    w = theirs["wear_by_region"]
    assert w["lifter_leading_face"] > w["lifter_trailing_face"] > 0.0


def test_the_cli_exports_a_deck_and_refuses_the_linear_law(builders, tmp_path):
    from milltwin.twin.cli import main

    assert main(["dem", "export", "liggghts", "scenarios/cases/lab_ball_mill_305.toml", "--out",
                 str(tmp_path / "lab")]) == 0
    text = (tmp_path / "lab" / "in.milltwin").read_text()
    assert "boundary f f p" in text and "move/mesh mesh liner rotate" in text
    d = builders.case_dict(**{"contact.law": "linear"})
    d["contact"]["normal_stiffness_N_m"] = 1e5
    from milltwin.millbase.errors import InputError

    with pytest.raises(InputError, match="hertz_mindlin"):
        export_case(MillCase.from_dict(d), tmp_path / "x")
