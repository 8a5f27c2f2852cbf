"""A scenario's output folder is replaced whole or refused: no file of an older result stays beside a
new summary.json, and a run that fails leaves the older result as it was."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
ADVISORY = REPO / "scenarios" / "mshts_5500x6500_advisory.toml"
PLAN = REPO / "scenarios" / "mshts_5500x6500_maintenance.toml"
SHORT = ["--set", "horizon.duration_h=500.0", "--set", "horizon.liner_time_step_h=168.0",
         "--set", "horizon.profile_steps=3"]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "milltwin.twin.cli", *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, env={**__import__("os").environ, "PYTHONPATH": str(REPO)})


def test_a_plan_over_an_advisory_folder_is_refused_then_replaces_it_whole(tmp_path):
    out = tmp_path / "out"
    r = _cli("run", ADVISORY, "--out", out)
    assert r.returncode == 0, r.stderr
    assert (out / "candidates.csv").exists()
    before = (out / "summary.json").read_bytes()
    r = _cli("run", PLAN, "--out", out, *SHORT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--overwrite" in r.stderr, r.stderr
    assert (out / "summary.json").read_bytes() == before
    # a failing run with --overwrite (a relining threshold beyond the table): the advisory stays
    r = _cli("run", PLAN, "--out", out, *SHORT, "--overwrite", "--set", "liner.relining.worn_mass_fraction=0.99")
    assert r.returncode == 2, r.stderr
    assert (out / "summary.json").read_bytes() == before and (out / "candidates.csv").exists()
    r = _cli("run", PLAN, "--out", out, *SHORT, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert not (out / "candidates.csv").exists()          # the advisory's file went with it
    assert (out / "liner_life.csv").exists() and '"maintenance_planning"' in (out / "summary.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
