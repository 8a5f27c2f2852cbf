"""Results appear whole or not at all: `--out` is checked before any work, an existing result is refused
without --overwrite and replaced whole with it, and a failed run leaves the previous result intact."""
import json
import os
from pathlib import Path

import pytest

from milltwin import dem
from milltwin.millbase.errors import SimulationError
from milltwin.twin.cli import main

CASE = (Path(__file__).parent / "data" / "small_mill.toml").read_text().replace(
    "settle_s = 0.2", "settle_s = 0.05").replace("spin_up_revolutions = 1", "spin_up_revolutions = 0.1").replace(
    "measure_revolutions = 1", "measure_revolutions = 0.1")


@pytest.fixture
def case(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(CASE)
    return p


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if the DEM starts: the refusal must come before any work."""
    def refuse(*a, **k):
        raise AssertionError("the run started")

    monkeypatch.setattr(dem, "simulate", refuse)


def _one_line(err):
    return err.count("\n") == 1 and "Traceback" not in err


def _read_only_folder(tmp_path):
    if os.geteuid() == 0:            # root writes through file modes: /proc refuses new files to anyone
        return Path("/proc")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    return d


def test_out_an_existing_file_is_refused_before_the_run(tmp_path, case, capsys, no_simulation):
    f = tmp_path / "result.txt"
    f.write_text("keep me")
    assert main(["dem", "run", str(case), "--out", str(f), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert _one_line(err) and "--out" in err and "existing file" in err
    assert f.read_text() == "keep me"


def test_out_in_a_read_only_folder_is_refused_before_the_run(tmp_path, case, capsys, no_simulation):
    target = _read_only_folder(tmp_path) / "out"
    assert main(["dem", "run", str(case), "--out", str(target), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert _one_line(err) and "--out" in err and "cannot be written" in err


def test_an_existing_result_is_refused_without_overwrite(tmp_path, case, capsys, no_simulation):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("{}")
    assert main(["dem", "run", str(case), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert _one_line(err) and "--overwrite" in err
    assert (out / "result.json").read_text() == "{}"


def test_overwrite_replaces_the_result_whole(tmp_path, case):
    """An old spectra.csv (this case records no spectra) must not stay beside the new result.json."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("{}")
    (out / "spectra.csv").write_text("old")
    assert main(["dem", "run", str(case), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert not (out / "spectra.csv").exists()
    assert json.loads((out / "result.json").read_text())["n_particles"] > 0
    assert not list(tmp_path.glob(".out.*"))           # no work folder left beside it


def test_a_failed_run_leaves_the_previous_result_intact(tmp_path, case, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text('{"old": true}')

    def unstable(*a, snapshot_dir=None, **k):     # a run that had written part of its output, then stopped
        if snapshot_dir is not None:
            snapshot_dir.mkdir(parents=True)
            (snapshot_dir / "particles_0000.vtk").write_text("partial")
        raise SimulationError("a contact force became non-finite at t = 0.01 s (injected)")

    monkeypatch.setattr(dem, "simulate", unstable)
    assert main(["dem", "run", str(case), "--out", str(out), "--quiet", "--overwrite", "--vtk"]) == 3
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert (out / "result.json").read_text() == '{"old": true}'
    assert not list(tmp_path.glob(".out.*"))


def test_outdir_replace_keeps_the_old_result_when_the_new_one_is_not_complete(tmp_path):
    """The library layer the commands share: an exception inside the block removes the work folder."""
    from milltwin.dem.outdir import staged_dir

    out = tmp_path / "r"
    with staged_dir(out) as w:
        (w / "a.txt").write_text("1")
    with pytest.raises(RuntimeError):
        with staged_dir(out, overwrite=True) as w:
            (w / "b.txt").write_text("2")
            raise RuntimeError("stop")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["r"]
