"""The surrogate table contract (millbase.table_schema): every name a consumer reads is declared, the
writer refuses undeclared names, and the lifter faces wear in a maintenance plan on a table with face
wear."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("dem", "mpc", "twin", "drive_models", "benchmarks")
TABLE_CALLS = {"evaluate", "error", "casadi"}          # table methods whose first argument is an output name
OUTPUT_FUNCTIONS = {"sx_interpolant", "poly_surrogate"}  # functions whose second argument is an output name


def _string(node):
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _attr(node):
    return node.attr if isinstance(node, ast.Attribute) else None


def _names_read(tree):
    """(kind, name, line) of every literal table name the module reads: outputs passed to a table's
    evaluate / error / casadi or to sx_interpolant / poly_surrogate, outputs tested with ``in t.outputs``,
    and keys of ``t.meta[...]``, ``t.meta.get(...)``, ``t.axes[...]``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if _attr(f) in TABLE_CALLS and node.args and _string(node.args[0]):
                # only calls on a table: the object's name says so (t, table, plant.table, self.table)
                owner = f.value
                label = owner.id if isinstance(owner, ast.Name) else _attr(owner)
                if label in ("t", "table", "tab", "tbl"):
                    yield "output", _string(node.args[0]), node.lineno
            if isinstance(f, ast.Name) and f.id in OUTPUT_FUNCTIONS and len(node.args) > 1 and _string(node.args[1]):
                yield "output", _string(node.args[1]), node.lineno
            if _attr(f) == "get" and _attr(f.value) == "meta" and node.args and _string(node.args[0]):
                yield "meta", _string(node.args[0]), node.lineno
        elif isinstance(node, ast.Compare) and len(node.ops) == 1 and isinstance(node.ops[0], (ast.In, ast.NotIn)):
            if _attr(node.comparators[0]) == "outputs" and _string(node.left):
                yield "output", _string(node.left), node.lineno
        elif isinstance(node, ast.Subscript) and _string(node.slice):
            if _attr(node.value) == "meta":
                yield "meta", _string(node.slice), node.lineno
            elif _attr(node.value) == "axes":
                yield "axis", _string(node.slice), node.lineno


def test_every_name_a_consumer_reads_is_declared():
    declared = {"output": schema.OUTPUTS, "meta": schema.META, "axis": schema.AXES}
    seen, bad = 0, []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            for kind, name, line in _names_read(ast.parse(path.read_text(), str(path))):
                seen += 1
                if name not in declared[kind]:
                    bad.append(f"{path.relative_to(REPO)}:{line}: {kind} {name!r}")
    assert seen > 10                       # the scan finds the readers (it is not vacuous)
    assert not bad, "names not in millbase.table_schema:\n" + "\n".join(bad)


def test_the_scan_sees_an_undeclared_name():
    """The scan above would have caught the old lifter-face name in the profile reader."""
    src = 'r = table.evaluate("wear_lifter_face_m3_s", s, J, w)\nok = "wear_lifter_face_m3_s" in t.outputs\n'
    found = [(k, n) for k, n, _ in _names_read(ast.parse(src))]
    assert found == [("output", "wear_lifter_face_m3_s")] * 2
    assert "wear_lifter_face_m3_s" not in schema.OUTPUTS


def test_profile_regions_are_the_schema_regions():
    from milltwin.dem.liner import REGION_LEADING, REGION_NAMES, REGION_SHELL, REGION_TOP, REGION_TRAILING
    from milltwin.twin.profiles import _REGION_OUTPUTS

    assert set(_REGION_OUTPUTS) == set(schema.REGION_WEAR.values())
    assert REGION_NAMES == schema.LINER_REGIONS
    codes = {REGION_SHELL: "shell", REGION_LEADING: "lifter_leading_face", REGION_TOP: "lifter_top",
             REGION_TRAILING: "lifter_trailing_face"}
    for code, name in codes.items():
        assert _REGION_OUTPUTS[schema.region_wear(name)] == (code,)


def test_engine_pair_types_are_the_schema_pair_types():
    from milltwin.dem._kernels import PAIR_TYPES, SPEC_COMPONENTS

    assert PAIR_TYPES is schema.PAIR_TYPES and SPEC_COMPONENTS is schema.SPECTRUM_COMPONENTS   # one definition


def test_writer_refuses_undeclared_names_and_sets_units():
    from milltwin.mpc.tables import seed003_mill_facts
    from milltwin.dem.surrogate import mill_table_from_function

    axes = {k: np.linspace(0.3, 0.8, 4) for k in schema.STANDARD_AXES}
    meta = seed003_mill_facts()
    f = lambda s, J, w: s + J + w
    with pytest.raises(InputError, match="not declared"):
        mill_table_from_function(axes, {"wear_lifter_face_m3_s": f}, meta)
    with pytest.raises(InputError, match="not declared"):
        mill_table_from_function({"liner_wear_state": axes["liner_state"], **axes}, {schema.NET_POWER: f}, meta)
    with pytest.raises(InputError, match="lacks mill facts"):
        mill_table_from_function(axes, {schema.NET_POWER: f}, {"case_name": "x"})
    t = mill_table_from_function(axes, {schema.NET_POWER: f, schema.region_wear("lifter_top"): f}, meta)
    assert t.units == {schema.NET_POWER: "W", "wear_lifter_top_m3_s": "m^3/s", **{k: "1" for k in schema.STANDARD_AXES}}


def test_tables_of_the_writers_pass_the_readers_check(analytic_table):
    from milltwin.dem import MillCase
    from milltwin.mpc.tables import analytic_mill_table
    from milltwin.twin.tables import check_table

    case = MillCase.from_toml(REPO / "scenarios" / "cases" / "mshts_5500x6500_slice.toml")
    for t in (analytic_mill_table(), analytic_table(case)):
        schema.check_table(t)
        assert set(t.outputs) <= set(schema.OUTPUTS) and set(t.meta) <= set(schema.META)
    check_table(analytic_table(case), case)


def test_lifter_faces_wear_in_a_maintenance_plan(analytic_table, monkeypatch):
    """On a table with face wear the profile series gives the lifter faces their share of each step's
    worn volume: the faces' regional rates over the rates of the regions the profile still has (fixed shares
    in tests/twin/conftest.py), to rounding (1e-12 relative: the split is a ratio of sums of a few hundred
    positive terms). With the face output unread (the old bug) the faces got no share of a regional split."""
    import milltwin.dem.profile_evolution as pe
    from milltwin.dem import MillCase
    from milltwin.dem.liner import REGION_LEADING, REGION_NAMES, REGION_TRAILING
    from milltwin.twin.profiles import profile_series

    case = MillCase.from_toml(REPO / "scenarios" / "cases" / "mshts_5500x6500_slice.toml")
    t = analytic_table(case)
    assert schema.region_wear("lifter_leading_face") in t.outputs
    # the fixture's regional rates are fixed shares of the whole-liner rate: read them off one node
    REGION_SHARES = {r: float(t.values[schema.region_wear(r)].flat[0] / t.values[schema.WEAR_RATE].flat[0])
                     for r in schema.LINER_REGIONS}
    shares = []
    real = pe.evolve_profile

    expected = []

    def spy(profile, volumes, *a, **kw):
        faces = np.isin(profile.region, (REGION_LEADING, REGION_TRAILING))
        shares.append(float(np.sum(volumes[faces]) / np.sum(volumes)))
        present = {REGION_NAMES[c] for c in np.unique(profile.region)}
        expected.append(sum(REGION_SHARES[r] for r in present & set(schema.LIFTER_FACE_REGIONS))
                        / sum(REGION_SHARES[r] for r in present))
        return real(profile, volumes, *a, **kw)

    monkeypatch.setattr(pe, "evolve_profile", spy)
    series = profile_series(case, t, 0.75, 0.35, 0.3, steps=3)
    assert "wear_lifter_leading_face_m3_s" in series.scheme and "wear_lifter_trailing_face_m3_s" in series.scheme
    assert len(shares) == 3
    # the faces take a large share at every step that still has face segments (the exact-offset scheme
    # merges the last short face segments of a lifter worn this far, and its wear then goes to the rest)
    assert expected[0] > 0.4 and all(e > 0.4 for e in expected if e > 0)
    np.testing.assert_allclose(shares, expected, rtol=1e-12)


def test_profile_series_follows_the_tables_campaign_profiles(analytic_table):
    """A DEM table carries its wear campaign's profiles (dem.sweep.campaign_profiles_record): the twin's
    profile series takes them at their own liner states, unchanged (the same nodes, so the same lifter
    height to rounding), and wears on from the last of them only beyond the campaign's last state."""
    import dataclasses

    from milltwin.dem import MillCase
    from milltwin.dem.profile_evolution import evolve_profile, lifter_geometry
    from milltwin.dem.sweep import CAMPAIGN_PROFILES, campaign_profiles_record
    from milltwin.twin.profiles import profile_series

    case = MillCase.from_toml(REPO / "scenarios" / "cases" / "mshts_5500x6500_slice.toml")
    t = analytic_table(case)
    new = case.profile
    seg = np.hypot(*(np.roll(new.nodes_m, -1, axis=0) - new.nodes_m).T)
    on_lifters = np.where(new.lifter >= 0, seg, 0.0)           # a campaign that wore the lifters only
    worn = evolve_profile(new, 2e-3 * on_lifters / on_lifters.sum(), case.slice_length_m,
                          backing_radius_m=t.meta["backing_radius_m"]).profile
    t = dataclasses.replace(t, provenance={**t.provenance, CAMPAIGN_PROFILES: campaign_profiles_record({0.0: new,
                                                                                                      0.12: worn})})
    series = profile_series(case, t, 0.75, 0.35, 0.3, steps=3)
    assert series.w[:2].tolist() == [0.0, 0.12]
    np.testing.assert_array_equal(series.profiles[1].nodes_m, worn.nodes_m)
    assert series.lifter_height_m[1] == pytest.approx(lifter_geometry(worn, case.lifters.count).mean_height_m,
                                                      rel=1e-12)
    # beyond 0.12 the series goes on in steps of at most 0.3 / 3, from the campaign's profile
    assert series.w[-1] == pytest.approx(0.3) and np.all(np.diff(series.w[1:]) <= 0.1 + 1e-12)
    assert "campaign" in series.scheme and "regional split" in series.scheme
    assert series.lifter_height_m[-1] < series.lifter_height_m[1]
