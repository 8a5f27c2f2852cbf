"""Wiring: `milltwin dem run` writes result.json with its documented keys (KEYS), CSVs and VTK snapshots."""
import json
from pathlib import Path

import numpy as np

from milltwin.twin.cli import main

CASE = (Path(__file__).parent / "data" / "small_mill.toml").read_text()

KEYS = ["n_particles", "dt_s", "steps", "wall_s", "particle_steps_per_s", "net_power_W",
        "net_power_full_length_W", "toe_angle_deg", "shoulder_angle_deg", "wear_volume_rate_m3_s",
        "wear_profile", "net_power_se_W", "reference_power_W"]


def test_dem_run_writes_result_and_vtk(tmp_path, capsys):
    text = CASE.replace("settle_s = 0.2", "settle_s = 0.05").replace(
        "spin_up_revolutions = 1", "spin_up_revolutions = 0.2").replace(
        "measure_revolutions = 1", "measure_revolutions = 0.3").replace(
        "full_length_m = 0.06", "full_length_m = 0.6")
    case = tmp_path / "c.toml"
    case.write_text(text)
    out = tmp_path / "out"
    assert main(["dem", "run", str(case), "--out", str(out), "--vtk", "--snapshots", "2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "Morrell" in printed and "net power" in printed
    r = json.loads((out / "result.json").read_text())
    for k in KEYS:
        assert k in r, k
    assert r["n_particles"] == 375
    # full-length power is the slice power scaled by length (0.6 m / 0.06 m)
    assert r["net_power_full_length_W"] == np.float64(r["net_power_W"]) * 10.0
    wp = r["wear_profile"]
    assert len(wp["wear_volume_rate_m3_s"]) == len(wp["segment"]) and r["wear_volume_rate_m3_s"] > 0
    assert abs(sum(wp["wear_volume_rate_m3_s"]) - r["wear_volume_rate_m3_s"]) < 1e-9 * r["wear_volume_rate_m3_s"]
    assert (out / "samples.csv").exists() and (out / "segments.csv").exists()
    # XML VTK read back by meshio: --snapshots 2 is the start and the end of the measuring window
    import meshio
    import pandas as pd

    parts = sorted((out / "vtk").glob("particles_*.vtu"))
    liners = sorted((out / "vtk").glob("liner_*.vtu"))
    assert len(parts) == 2 and len(liners) == 2
    p = meshio.read(parts[-1])
    assert p.points.shape == (375, 3)
    assert {"id", "class", "radius", "velocity", "angular_velocity", "force"} <= set(p.point_data)
    assert p.point_data["id"].tolist() == list(range(375)) and p.point_data["force"].shape == (375, 3)
    # the last liner snapshot, at the window's end, carries the run's per-segment values (segments.csv)
    seg = pd.read_csv(out / "segments.csv")
    lin = meshio.read(liners[-1])
    for col in ("shear_power_W", "wear_archard_m3_s", "region"):
        np.testing.assert_allclose(lin.cell_data[col][0], seg[col].to_numpy(), rtol=1e-12, atol=0.0)
    assert np.all(meshio.read(liners[0]).cell_data["shear_power_W"][0] == 0.0)      # nothing yet at the start
    pvd = (out / "vtk" / "liner.pvd").read_text()
    assert pvd.count("<DataSet") == 2 and 'file="liner_0001.vtu"' in pvd
