"""DEM sweeps that build surrogate tables: points, checkpoints, process pool or Dask, hold-out error,
adaptive refinement.

A sweep (:class:`SweepSpec`, from a TOML file, see ``docs/surrogate.md``) takes a base case and runs it at
every node of a grid of mill speed (fraction of critical), filling (fraction of the mill volume) and liner
state w (fraction of the wearable liner volume lost; the worn profiles come from a wear campaign,
:mod:`dem.campaign`). Each point settles, spins up and then measures ``blocks`` blocks of
``block_revolutions`` drum revolutions; an output's value is the mean over the blocks and its error the
standard error of that mean (block averaging, Flyvbjerg & Petersen, J. Chem. Phys. 91, 1989).

Every finished point is written atomically to the checkpoint directory (one JSON per point, named by the
point's own case hash), so a sweep killed at any moment and started again finishes the remaining points
only, and — the DEM being deterministic on one thread — with a table identical to an uninterrupted one.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from milltwin.millbase.constants import BULK_POROSITY
from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError
from milltwin.millbase.mill import MillDescription

from .case import MillCase, class_count
from .liner import REGION_NAMES, LinerProfile
from .surrogate import STANDARD_AXES, SurrogateTable, mill_table

NUMERICS_KEYS = ("time_step_s", "safety_factor", "neighbour_skin_m", "settle_s", "spin_up_revolutions",
                 "spin_up_ramp_revolutions", "sample_every_steps", "seed", "overlap_limit", "max_steps")


def _engine_version() -> str:
    try:
        from importlib.metadata import version

        return version("milltwin")
    except Exception:                       # not installed as a distribution (running from a checkout)
        return "unknown"


def read_campaign_stress(campaign_dir) -> list:
    """A stress campaign's peak liner stress by liner state (``campaign.csv``'s ``peak_von_mises_Pa`` and,
    when the case gives an S-N curve, ``fatigue_damage_per_revolution``; :func:`dem.campaign.wear_campaign`
    with a ``[stress]`` table), as :data:`CAMPAIGN_STRESS` rows; [] for a campaign without stresses."""
    from milltwin.millbase.inputs import read_csv

    f = Path(campaign_dir) / "campaign.csv"
    if not f.is_file():
        return []
    table = read_csv(f, "liner.campaign")
    if "peak_von_mises_Pa" not in table.columns:
        return []
    rows = []
    for _, r in table.sort_values("worn_fraction").iterrows():
        row = {"liner_state": round(float(r["worn_fraction"]), 4), "peak_von_mises_Pa": float(r["peak_von_mises_Pa"])}
        for key in ("peak_position_deg", "fatigue_damage_per_revolution"):
            if key in table.columns and np.isfinite(float(r[key])):
                row[key] = float(r[key])
        rows.append(row)
    return rows


def read_campaign_profiles(campaign_dir) -> dict:
    """Liner profiles of a wear campaign directory (``campaign.csv`` + ``profiles/profile_KK.csv``),
    keyed by their worn-volume fraction w (rounded to 1e-4)."""
    from .case import _read_profile_csv
    from milltwin.millbase.inputs import read_csv

    d = Path(campaign_dir)
    if not (d / "campaign.csv").is_file():
        raise InputError("liner.campaign", str(d), "has no campaign.csv (run `milltwin dem wear-campaign` first)")
    table = read_csv(d / "campaign.csv", "liner.campaign", numeric=("step", "worn_fraction"))
    for col in ("step", "worn_fraction"):
        if col not in table.columns:
            raise InputError("liner.campaign", str(d / "campaign.csv"), f"needs a {col} column (a wear campaign's table)")
    if len(table) == 0:
        raise InputError("liner.campaign", str(d / "campaign.csv"), "has no rows")
    steps = table["step"].to_numpy()
    if (steps != steps.round()).any() or (steps < 0).any() or (steps > 99).any():
        raise InputError("liner.campaign", str(d / "campaign.csv"), "step must be integers in [0, 99]")
    if not ((table["worn_fraction"] >= 0) & (table["worn_fraction"] < 1)).all():
        raise InputError("liner.campaign", str(d / "campaign.csv"), "worn_fraction must be in [0, 1)")
    out = {}
    for _, row in table.iterrows():
        k = int(row["step"])
        path = d / "profiles" / f"profile_{k:02d}.csv"
        prof = _read_profile_csv(path, "liner.campaign", radius_m=np.inf)
        out[round(float(row["worn_fraction"]), 4)] = prof
    return out


def _base_case(case_path: Path, overrides: dict) -> MillCase:
    """The base case with the sweep's ``[case_overrides]`` merged in (tables merged key by key; a
    ``charge`` table maps class names to the keys to change), validated as any case."""
    from milltwin.millbase.inputs import read_toml

    if not overrides:
        return MillCase.from_toml(case_path)
    data = read_toml(case_path, "case")

    def merge(dst, src, where):
        for k, v in src.items():
            if k == "charge" and where == "case_overrides":
                if not isinstance(v, dict):
                    raise InputError("case_overrides.charge", v, "must map charge class names to tables of keys")
                classes = {c.get("name"): c for c in dst.get("charge", [])}
                for name, keys in v.items():
                    if not isinstance(keys, dict):
                        raise InputError(f"case_overrides.charge.{name}", keys, "must be a table of keys to change")
                    if name not in classes:
                        raise InputError(f"case_overrides.charge.{name}", name,
                                         f"is not a charge class of the case ({', '.join(map(str, classes))})")
                    classes[name].update(keys)
            elif isinstance(v, dict) and isinstance(dst.get(k), dict):
                merge(dst[k], v, f"{where}.{k}")
            else:
                dst[k] = v

    merge(data, overrides, "case_overrides")
    return MillCase.from_dict(data, base_dir=Path(case_path).parent, case_path=str(case_path))


def _check_holdout_in_axes(p, axes: dict) -> None:
    """A hold-out point must lie inside the grid: the table is compared with the DEM there."""
    for v, (k, x) in zip(p, axes.items()):
        x = np.asarray(x, float)
        if not x[0] <= v <= x[-1]:
            raise InputError("holdout.points", list(p), f"{k} = {v:g} is outside the grid's axis [{x[0]:g}, {x[-1]:g}]")


def grid_points(axes: dict) -> list[tuple]:
    """Every node of the tensor grid ``axes`` as a tuple of floats, in C (last axis fastest) order."""
    mesh = np.meshgrid(*axes.values(), indexing="ij")
    return [tuple(float(v) for v in p) for p in np.array(mesh).reshape(len(axes), -1).T]


def mill_meta(case: MillCase, profile: LinerProfile | None = None, backing_radius_m: float | None = None) -> dict:
    """The mill description of a case as table meta (:class:`millbase.mill.MillDescription`, full mill
    length, SI): the liner's wearable mass from the wearable area of ``profile`` (default the case's own)
    against ``backing_radius_m`` (default :func:`dem.campaign.default_backing_radius_m`); the new liner is
    counted as all wearable. Also the charge's bulk density and class shares and the liner facts the twin
    follows (backing radius, lifters)."""
    from .campaign import default_backing_radius_m
    from .profile_evolution import wearable_area_m2

    profile = case.profile if profile is None else profile
    backing = backing_radius_m or default_backing_radius_m(case)
    rho_l = case.materials[case.liner_material].density_kg_m3
    fills = case.charge_fillings()
    wear_mass = rho_l * wearable_area_m2(profile, backing) * case.full_length_m
    mill = MillDescription(case.inside_diameter_m, case.full_length_m, case.critical_speed_rad_s, wear_mass,
                           wear_mass, rho_l, case.name, case.charge_bulk_density_kg_m3())
    return {**mill.meta(), "case_hash": case.hash(), "bulk_porosity": BULK_POROSITY,
            "charge_class_shares": {c.name: f / sum(fills) for c, f in zip(case.charge, fills)},
            "backing_radius_m": backing,
            "lifter_count": case.lifters.count if case.lifters else 0,
            "lifter_height_new_m": case.lifters.height_m if case.lifters else 0.0}


# defaults of [warm_start] (benchmarks/surrogate_cost.md, the MSHTS mill): revolutions from a neighbour's charge
# to the first block, the first of them changing the speed linearly; longer from a charge thinned to a lower filling
WARM_SPIN_UP_REVOLUTIONS = 0.4
WARM_RAMP_REVOLUTIONS = 0.1
WARM_THINNED_SPIN_UP_REVOLUTIONS = 0.5
WARM_START_DEFAULTS = {"spin_up_revolutions": WARM_SPIN_UP_REVOLUTIONS, "ramp_revolutions": WARM_RAMP_REVOLUTIONS,
                       "thinned_spin_up_revolutions": WARM_THINNED_SPIN_UP_REVOLUTIONS}


def check_run_length(base: MillCase, blocks: int, max_blocks, targets: dict) -> None:
    """``[measure]``'s targets: outputs of the sweep, with ``max_blocks`` >= ``blocks`` to reach them."""
    names = expected_outputs(base)
    for k, v in targets.items():
        if k not in names:
            raise InputError(f"measure.target_relative_se.{k}", v, f"is not an output of this sweep ({', '.join(names)})")
    if targets and max_blocks is None:
        raise InputError("measure.max_blocks", None, "is required with measure.target_relative_se (the most blocks a point may take)")
    if max_blocks is not None and max_blocks < blocks:
        raise InputError("measure.max_blocks", max_blocks, f"must be >= measure.blocks ({blocks})")


def check_warm_start(warm: dict, base: MillCase, engine: dict) -> None:
    """``[warm_start]`` needs this engine and a liner without mesh walls (whose poses a start state lacks)."""
    if engine.get("name", "builtin") != "builtin":
        raise InputError("warm_start", engine.get("name"), 'needs [engine] name = "builtin" (LIGGGHTS starts every point from rest)')
    if base.wall_meshes():
        raise InputError("warm_start", base.name, "needs a case without mesh walls")
    for k in ("spin_up_revolutions", "thinned_spin_up_revolutions"):
        if k in warm and warm["ramp_revolutions"] > warm[k]:
            raise InputError("warm_start.ramp_revolutions", warm["ramp_revolutions"], f"must be <= warm_start.{k} ({warm[k]})")


FAST_MEASURE = {"blocks": 3, "block_revolutions": 0.2, "max_blocks": 8}
"""``--fast``: blocks of 0.2 rev (about five passages of the MSHTS mill's 24 lifter waves), at least 3 for a
standard error, at most 8 (benchmarks/surrogate_cost.md)."""
FAST_TARGET_RELATIVE_SE = {"net_power_W": 0.015, "wear_volume_rate_m3_s": 0.05}
"""``--fast``: the DEM's noise at a node, half the tables' hold-out goals (net power 3 %, wear rate 10 %
median), so that the interpolation keeps the other half."""
FAST_TIME_STEP_FACTOR = 2.0
"""``--fast``: the time step twice the case's (the run-time-against-error table's cheapest setting; on the
MSHTS sweep net power -0.06 % and wear rate +1.6 % on average over its 27 nodes)."""


def check_fast(base: MillCase, engine: dict) -> None:
    """``--fast`` starts points warm: what :func:`check_warm_start` asks, named as ``--fast``."""
    try:
        check_warm_start(WARM_START_DEFAULTS, base, engine)
    except InputError as e:
        raise InputError("--fast", e.value, f"{e.allowed} (its points start warm from their neighbours)") from None


def fast_spec(spec: "SweepSpec") -> "SweepSpec":
    """The sweep with the settings that built the MSHTS table in 8.1 min instead of 22.8 on two workers, its
    hold-out errors within their goals (``milltwin surrogate build --fast``; benchmarks/surrogate_cost.md,
    docs/surrogate.md "A table in minutes"): warm starts with the default spin-ups, blocks until the power's
    and the wear rate's targets (:data:`FAST_MEASURE`, :data:`FAST_TARGET_RELATIVE_SE`, for the outputs the
    sweep has), and the time step :data:`FAST_TIME_STEP_FACTOR` times the case's (a given ``time_step_s``,
    else the safety factor). Check the time step on a new mill family against a build without it."""
    import copy

    check_fast(spec.base_case, spec.engine)
    out = copy.copy(spec)
    out.warm_start = dict(WARM_START_DEFAULTS)
    have = set(expected_outputs(spec.base_case))
    out.target_relative_se = {k: v for k, v in FAST_TARGET_RELATIVE_SE.items() if k in have}
    out.blocks = FAST_MEASURE["blocks"]
    out.block_revolutions = FAST_MEASURE["block_revolutions"]
    out.max_blocks = FAST_MEASURE["max_blocks"]
    num = dict(spec.numerics)
    base = spec.base_case.numerics
    dt = num.get("time_step_s", base.time_step_s)          # None: automatic (a sweep's "auto" is read as None)
    if dt is not None:
        num["time_step_s"] = FAST_TIME_STEP_FACTOR * float(dt)
    else:
        sf = FAST_TIME_STEP_FACTOR * float(num.get("safety_factor", base.safety_factor))
        if sf > 1.0:
            raise InputError("--fast", sf / FAST_TIME_STEP_FACTOR, "needs a safety factor <= 0.5 to double the time step")
        num["safety_factor"] = sf
    out.numerics = num
    return out


@dataclass
class SweepSpec:
    """A sweep: base case, grid, liner profiles per liner state, per-point numerics and measurement.

    axes : the three standard axes' nodes; ``liner_state`` nodes must be keys of ``profiles``.
    profiles : w -> LinerProfile (from a wear campaign; w = 0 is the base case's own profile).
    slice_length_m : axial slice of every point (None: the base case's).
    numerics : overrides of the base case's [numerics] (time step, settle, spin-up, ...).
    blocks, block_revolutions : measured blocks per point and their length [revolutions].
    holdout : off-grid points (s, J, w) for the interpolation error.
    charge_meta : how the table's filling axis reads the ore, written into its meta (``[charge]`` of the
        sweep file: ``ore_in_bed_voids_kg_m3``, :mod:`millbase.charge`); not part of the hash (no DEM run
        depends on it).
    """
    name: str
    base_case: MillCase
    axes: dict
    profiles: dict
    slice_length_m: float | None = None
    numerics: dict = field(default_factory=dict)
    blocks: int = 4
    block_revolutions: float = 0.5
    holdout: list = field(default_factory=list)
    method: str = "cubic"
    backing_radius_m: float | None = None
    source_path: str | None = None
    coarse_grain_ratio: float = 1.0
    charge_meta: dict = field(default_factory=dict)
    campaign_stress: list = field(default_factory=list)   # the campaign's peak stress by state (not hashed)
    engine: dict = field(default_factory=lambda: dict(BUILTIN_ENGINE))   # which code runs the points
    warm_start: dict | None = None       # {"spin_up_revolutions", "ramp_revolutions", "thinned_spin_up_revolutions"}
    target_relative_se: dict = field(default_factory=dict)   # output -> block SE / |mean| that ends a point
    max_blocks: int | None = None        # most blocks a point measures for its targets (None: ``blocks``)

    def __post_init__(self):
        if tuple(self.axes) != STANDARD_AXES:
            raise InputError("axes", list(self.axes), f"must be exactly {', '.join(STANDARD_AXES)} in this order")
        for k, x in self.axes.items():
            x = np.asarray(x, float)
            if len(x) < 2 or not np.all(np.diff(x) > 0):
                raise InputError(f"axes.{k}", x.tolist(), "must be at least two strictly increasing values")
            self.axes[k] = x
        def snap(w):                             # to the nearest campaign state, when there is one
            k = self._profile_key(w)
            return float(w) if k is None else k

        self.axes["liner_state"] = np.array([snap(v) for v in self.axes["liner_state"]])
        self.holdout = [(float(p[0]), float(p[1]), snap(p[2])) for p in self.holdout]
        if not np.all(np.diff(self.axes["liner_state"]) > 0):
            raise InputError("axes.liner_state", self.axes["liner_state"].tolist(),
                             "two nodes map to the same campaign state")
        s, J, w = self.axes.values()
        if s[0] <= 0 or s[-1] > 1.5:
            raise InputError("axes.speed_fraction_critical", s.tolist(), "must be in (0, 1.5]")
        if J[0] <= 0 or J[-1] > 0.7:
            raise InputError("axes.filling_fraction", J.tolist(), "must be in (0, 0.7]")
        for v in w:
            if self._profile_key(v) is None:
                raise InputError("axes.liner_state", float(v),
                                 f"has no liner profile (campaign states: {sorted(self.profiles)})")
        if self.blocks < 2:
            raise InputError("measure.blocks", self.blocks, "must be an integer >= 2 (the error needs two blocks)")
        if not self.block_revolutions > 0:
            raise InputError("measure.block_revolutions", self.block_revolutions, "must be > 0")
        for p in self.holdout:
            if self._profile_key(p[2]) is None:
                raise InputError("holdout.points", list(p), f"liner state has no profile (campaign states: {sorted(self.profiles)})")
            _check_holdout_in_axes(p, self.axes)
        check_run_length(self.base_case, self.blocks, self.max_blocks, self.target_relative_se)
        if self.warm_start is not None:
            check_warm_start(self.warm_start, self.base_case, self.engine)

    def _profile_key(self, w):
        """The campaign state nearest to w, if within 0.02 (campaign steps fall short of their target
        share when the profile meets the backing radius)."""
        if not self.profiles:
            return None
        k = min(self.profiles, key=lambda v: abs(v - float(w)))
        return k if abs(k - float(w)) <= 0.02 else None

    # ------------------------------------------------------------------ the case at a point
    def point_case(self, s: float, J: float, w: float) -> MillCase:
        """The base case at speed s (fraction of critical), filling J and liner state w."""
        base = self.base_case
        case = base
        if self.slice_length_m is not None:
            case = replace(case, slice_length_m=float(self.slice_length_m))
        key = self._profile_key(w)
        if key is None:
            raise InputError("liner_state", w, f"has no liner profile (campaign states: {sorted(self.profiles)})")
        fills = base.charge_fillings()
        total = sum(fills)
        R, Ls = case.radius_m, case.slice_length_m
        charge = []
        for c, f in zip(base.charge, fills):
            fill = f * J / total
            count = class_count(fill, R, Ls, c.mean_volume_m3())
            charge.append(replace(c, count=count, filling_fraction=fill))
        case = replace(case, charge=charge, initial_positions=None, profile=self.profiles[key],
                       name=f"{self.name}@s{s:.4f}_J{J:.4f}_w{w:.4f}")
        if self.numerics:
            case = case.with_numerics(**self.numerics)
        case = case.with_numerics(measure_revolutions=self.block_revolutions)
        if self.coarse_grain_ratio > 1.0:
            from .coarse_grain import coarse_grain

            case = coarse_grain(case, self.coarse_grain_ratio)
        return case.with_speed(fraction_critical=float(s))

    def grid_points(self) -> list[tuple]:
        return grid_points(self.axes)

    @property
    def most_blocks(self) -> int:
        """The most blocks a point may measure: ``max_blocks`` with targets, else ``blocks``."""
        return self.max_blocks if self.target_relative_se and self.max_blocks else self.blocks

    def hash(self) -> str:
        d = {"name": self.name, "base": self.base_case.hash(), "slice": self.slice_length_m,
             "numerics": self.numerics, "blocks": self.blocks, "block_rev": self.block_revolutions,
             **({"coarse_grain_ratio": self.coarse_grain_ratio} if self.coarse_grain_ratio != 1.0 else {}),
             **({"engine": self.engine["name"]} if self.engine["name"] != "builtin" else {}),
             **({"warm_start": self.warm_start} if self.warm_start is not None else {}),
             **({"target_relative_se": self.target_relative_se, "max_blocks": self.max_blocks}
                if self.target_relative_se else {}),
             "profiles": {str(k): np.round(p.nodes_m, 12).tolist() for k, p in sorted(self.profiles.items())}}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def meta(self) -> dict:
        """Mill facts for the table (:func:`mill_meta` of the base case on the campaign's new profile),
        with the slice and wear model of the sweep."""
        base = self.base_case
        new = self.profiles[self._profile_key(0.0)] if self._profile_key(0.0) is not None else base.profile
        return {**mill_meta(base, new, self.backing_radius_m),
                "dem_slice_length_m": self.slice_length_m or base.slice_length_m,
                "wear_model": base.wear.models[0] if base.wear.models else None,
                "archard_k_m3_per_J": base.wear.archard_k_m3_per_J, **self.charge_meta}

    # ------------------------------------------------------------------ reading
    @classmethod
    def from_toml(cls, path) -> "SweepSpec":
        """Read and check a sweep file whose wear campaign exists (reading never runs a simulation; a sweep
        whose campaign is still to be made is read with :meth:`SweepFile.read`, which can make it)."""
        return SweepFile.read(path).spec()

    def check_points(self, points=None, field: str | None = None) -> None:
        """Check the case of every grid and hold-out point (or of ``points``) before any DEM runs: the
        case's own checks and the run's step budget and samples (:func:`dem.simulation.plan_run`)."""
        from .simulation import choose_time_step, plan_run

        pts = self.grid_points() + list(self.holdout) if points is None else points
        for p in pts:
            try:
                case = self.point_case(*p).check()
                step = choose_time_step(case)
                n_block = self.block_revolutions * 2 * math.pi / case.speed_rad_s / step.dt_s
                plan_run(case, extra_measure_steps=int((self.most_blocks - 1) * n_block), time_step=step)
            except InputError as exc:
                where = field or ("holdout.points" if tuple(p) in self.holdout else "axes")
                raise InputError(exc.field, exc.value,
                                 f"{exc.allowed} (at the sweep's point {[round(v, 4) for v in p]}, {where})") from None




@dataclass
class SweepFile:
    """A sweep file as read and checked, with nothing run: the base case, axes, per-point settings and the
    wear campaign its liner axis needs. :meth:`spec` gives the :class:`SweepSpec` once the campaign exists;
    :meth:`make_campaign` runs it (the one DEM work a sweep does before its points)."""

    path: Path
    name: str
    base: MillCase
    axes: dict
    profiles: dict | None          # by liner state; None while the campaign is still to be made
    campaign_dir: Path
    campaign_plan: dict
    slice_length_m: float | None
    numerics: dict
    blocks: int
    block_revolutions: float
    holdout: list
    method: str
    backing_radius_m: float | None
    coarse_grain_ratio: float
    charge_meta: dict = field(default_factory=dict)
    engine: dict = field(default_factory=lambda: dict(BUILTIN_ENGINE))
    warm_start: dict | None = None
    target_relative_se: dict = field(default_factory=dict)
    max_blocks: int | None = None

    @property
    def campaign_needed(self) -> bool:
        return self.profiles is None

    def make_campaign(self, progress: bool = False) -> None:
        """Run the wear campaign of ``[liner]`` into its directory (minutes to hours) and take its profiles."""
        if self.profiles is not None:
            return
        self.profiles = run_campaign(self.name, self.base, self.campaign_dir, self.campaign_plan, self.slice_length_m,
                                     self.numerics, self.blocks * self.block_revolutions, self.backing_radius_m,
                                     progress=progress, coarse_grain_ratio=self.coarse_grain_ratio)

    def spec(self) -> "SweepSpec":
        """The sweep, its liner axis from the campaign's states; every point's case checked."""
        if self.profiles is None:
            raise InputError("liner.campaign", str(self.campaign_dir),
                             "has no campaign.csv yet: `milltwin surrogate build` runs the campaign first")
        axes = dict(self.axes)
        if axes["liner_state"] == "campaign":
            axes["liner_state"] = sorted(self.profiles)
        spec = SweepSpec(self.name, self.base, axes, self.profiles, self.slice_length_m, self.numerics, self.blocks,
                         self.block_revolutions, self.holdout, self.method, self.backing_radius_m, str(self.path),
                         self.coarse_grain_ratio, dict(self.charge_meta), read_campaign_stress(self.campaign_dir),
                         dict(self.engine), self.warm_start and dict(self.warm_start), dict(self.target_relative_se),
                         self.max_blocks)
        spec.check_points()
        return spec

    @classmethod
    def read(cls, path) -> "SweepFile":
        """Read and check a sweep file, and every point's case, before any DEM runs; nothing is run."""
        from milltwin.millbase.toml_reader import TomlTable

        from .case import Numerics
        from milltwin.millbase.inputs import read_toml

        path = Path(path)
        data = read_toml(path, "sweep")
        top = TomlTable(data, "")
        name = top.get("name", "str", allowed="a non-empty string", check=lambda v: v.strip() != "")
        case_file = top.get("case", "str", allowed="path of the base case TOML, relative to the sweep file")
        overrides = top.get("case_overrides", "table", {})
        base = _base_case(path.parent / case_file, overrides)
        at = top.sub("axes")
        axes = {}
        for k in STANDARD_AXES:
            if k == "liner_state" and at.data.get(k) == "campaign":
                axes[k] = "campaign"
                at.used.add(k)
                continue
            axes[k] = at.get(k, "list", allowed="a list of at least two increasing numbers"
                                                + (' or "campaign"' if k == "liner_state" else ""))
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axes[k]):
                raise InputError(at.name(k), axes[k], "must be numbers")
        at.finish()
        lt = top.sub("liner")
        camp = lt.get("campaign", "str", allowed="a wear-campaign directory, relative to the sweep file")
        backing = lt.get("backing_radius_m", "float", None, check=lambda v: v > 0, allowed="must be > 0 [m]")
        campaign_plan = {
            "speed_fraction_critical": lt.get("campaign_speed_fraction_critical", "float", None,
                                              check=lambda v: 0 < v < 1.5, allowed="must be in (0, 1.5)"),
            "filling_fraction": lt.get("campaign_filling_fraction", "float", None,
                                       check=lambda v: 0 < v <= 0.7, allowed="must be in (0, 0.7]"),
            "to_fraction": lt.get("campaign_to_fraction", "float", None, check=lambda v: 0 < v < 1,
                                  allowed="must be in (0, 1)"),
            "snapshots": lt.get("campaign_snapshots", "int", None, check=lambda v: v >= 1, allowed="an integer >= 1"),
        }
        lt.finish()
        camp_dir = path.parent / camp
        if (camp_dir / "campaign.csv").exists():
            profiles = read_campaign_profiles(camp_dir)
        elif all(v is not None for v in campaign_plan.values()):
            profiles = None                      # made by run_campaign() before the sweep
        else:
            raise InputError("liner.campaign", str(camp_dir),
                             "has no campaign.csv; give liner.campaign_speed_fraction_critical, "
                             "campaign_filling_fraction, campaign_to_fraction and campaign_snapshots to make it")
        slice_len = top.get("slice_length_m", "float", None, check=lambda v: v > 0, allowed="must be > 0 [m]")
        method = top.get("method", "str", "cubic", check=lambda v: v in ("cubic", "pchip"), allowed='"cubic" or "pchip"')
        cg = top.get("coarse_grain_ratio", "float", 1.0, check=lambda v: v >= 1.0, allowed="must be >= 1 (seed 004)")
        nt = top.sub("numerics", {})
        Numerics.from_table(nt, base.numerics, NUMERICS_KEYS)      # every value checked as in a case file
        numerics = {k: None if v == "auto" else v for k, v in nt.data.items()}
        mt = top.sub("measure", {})
        blocks = mt.get("blocks", "int", 4, check=lambda v: 2 <= v <= 1000, allowed="must be an integer in [2, 1000]")
        block_rev = mt.get("block_revolutions", "float", 0.5, check=lambda v: 0 < v <= 100,
                           allowed="must be in (0, 100] revolutions")
        max_blocks = mt.get("max_blocks", "int", None, check=lambda v: 2 <= v <= 1000,
                            allowed="must be an integer in [2, 1000]")
        tt = mt.sub("target_relative_se", {})
        targets = {k: tt.get(k, "float", check=lambda v: 0 < v < 1, allowed="a relative standard error in (0, 1)")
                   for k in list(tt.data)}
        tt.finish()
        mt.finish()
        check_run_length(base, blocks, max_blocks, targets)
        wt = top.sub("warm_start", None)
        warm = None
        if wt is not None:
            warm = {"spin_up_revolutions": wt.get("spin_up_revolutions", "float", WARM_SPIN_UP_REVOLUTIONS,
                                                  check=lambda v: 0 < v <= 100, allowed="must be in (0, 100] revolutions"),
                    "ramp_revolutions": wt.get("ramp_revolutions", "float", WARM_RAMP_REVOLUTIONS,
                                               check=lambda v: 0 <= v <= 100, allowed="must be in [0, 100] revolutions"),
                    "thinned_spin_up_revolutions": wt.get("thinned_spin_up_revolutions", "float",
                                                          WARM_THINNED_SPIN_UP_REVOLUTIONS, check=lambda v: 0 < v <= 100,
                                                          allowed="must be in (0, 100] revolutions")}
            wt.finish()
        ht = top.sub("holdout", {})
        holdout = ht.get("points", "list", [], allowed="list of [s, J, w]")
        for p in holdout:
            if not (isinstance(p, list) and len(p) == 3
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p)):
                raise InputError("holdout.points", p, "each point is [speed_fraction_critical, filling_fraction, liner_state]")
        holdout = [tuple(map(float, p)) for p in holdout]
        ht.finish()
        engine = parse_engine(top.sub("engine", {}), base)
        if warm is not None:
            check_warm_start(warm, base, engine)
        ct = top.sub("charge", {})
        charge_meta = {}
        q = ct.get("ore_in_bed_voids_kg_m3", "float", None, check=lambda v: 0 <= v <= 1e4,
                   allowed="ore mass per m^3 of ball bed that the case's balls carry, in [0, 1e4] kg/m^3")
        if q is not None:
            charge_meta["ore_in_bed_voids_kg_m3"] = q
        ct.finish()
        top.finish()
        # every point's case (slice, numerics, particle count, step budget) checked before any DEM runs;
        # liner states not made yet are checked on the new profile
        w_axis = None if axes["liner_state"] == "campaign" else axes["liner_state"]
        for p in holdout:
            _check_holdout_in_axes(p, {"speed_fraction_critical": axes["speed_fraction_critical"],
                                       "filling_fraction": axes["filling_fraction"],
                                       **({"liner_state": w_axis} if w_axis is not None else {})})
        provisional = SweepSpec(name, base, {"speed_fraction_critical": axes["speed_fraction_critical"],
                                             "filling_fraction": axes["filling_fraction"], "liner_state": [0.0, 1e-3]},
                                {0.0: base.profile, 1e-3: base.profile}, slice_len, numerics, blocks, block_rev,
                                [(p[0], p[1], 0.0) for p in holdout], method, backing, str(path), cg,
                                target_relative_se=targets, max_blocks=max_blocks)
        provisional.check_points()
        if profiles is None and campaign_plan["speed_fraction_critical"] is not None:
            provisional.check_points([(campaign_plan["speed_fraction_critical"], campaign_plan["filling_fraction"], 0.0)],
                                     field="liner.campaign_speed_fraction_critical")
        return cls(path, name, base, axes, profiles, camp_dir, campaign_plan, slice_len, numerics, blocks,
                   block_rev, holdout, method, backing, cg, charge_meta, engine, warm, targets, max_blocks)


def run_campaign(name, base: MillCase, out_dir, plan: dict, slice_length_m, numerics: dict, measure_revolutions,
                 backing_radius_m=None, progress=False, coarse_grain_ratio: float = 1.0) -> dict:
    """The wear campaign that gives a sweep its liner states: the base case at the campaign's speed and
    filling, worn from new to ``to_fraction`` in ``snapshots`` equal steps (:func:`dem.campaign.wear_campaign`)."""
    from .campaign import wear_campaign

    tmp = SweepSpec(name, base, {"speed_fraction_critical": [0.5, 0.6], "filling_fraction": [0.2, 0.3],
                                 "liner_state": [0.0, 1e-3]}, {0.0: base.profile, 1e-3: base.profile},
                    slice_length_m, numerics, 2, measure_revolutions / 2, coarse_grain_ratio=coarse_grain_ratio)
    case = tmp.point_case(plan["speed_fraction_critical"], plan["filling_fraction"], 0.0)
    case = case.with_numerics(measure_revolutions=measure_revolutions)
    if backing_radius_m is not None:
        case = replace(case, backing_radius_m=backing_radius_m)
    wear_campaign(case, plan["to_fraction"], plan["snapshots"], out_dir, progress=progress, resume=True)
    return read_campaign_profiles(out_dir)


# ---------------------------------------------------------------------------------------- one point
def outputs_of(result, case: MillCase) -> dict:
    """Full-length outputs of one DEM measurement (a :class:`dem.DemResult`)."""
    scale = case.full_length_m / case.slice_length_m
    out = {schema.NET_POWER: result.net_power_full_length_W, schema.TORQUE: result.torque_N_m * scale,
           schema.TOE_ANGLE: result.toe_angle_deg, schema.SHOULDER_ANGLE: result.shoulder_angle_deg}
    if result.wear_volume_rate_m3_s is not None:
        out[schema.WEAR_RATE] = result.wear_volume_rate_m3_s * scale
        for r, v in result.wear_rate_by_region_m3_s.items():
            out[schema.region_wear(r)] = v * scale
    if result.useful_power_W:
        out[schema.USEFUL_POWER] = float(sum(result.useful_power_W.values())) * scale
    if result.spectra:
        pairs = _pair_types(case)
        for pt, comps in result.spectra.items():
            if pt in pairs:
                for comp, d in comps.items():
                    out[schema.collision_power(pt, comp)] = d["power_W"] * scale
    return out


def _pair_types(case: MillCase) -> tuple:
    """The spectra's pair types a point of ``case`` reports: the mesh pairs only where it has mesh walls."""
    return schema.PAIR_TYPES if case.wall_meshes() else tuple(p for p in schema.PAIR_TYPES
                                                                 if p not in schema.MESH_PAIR_TYPES)


def expected_outputs(case: MillCase) -> list[str]:
    """The outputs every point of a sweep of ``case`` gives (:func:`outputs_of`), known before any run."""
    names = ["net_power_W", "torque_N_m", "toe_angle_deg", "shoulder_angle_deg"]
    if case.wear.models:
        names += ["wear_volume_rate_m3_s"] + [f"wear_{r}_m3_s" for r in REGION_NAMES]
    if case.spectra.record:
        if any(c.breakage_energy_J_kg is not None for c in case.charge):
            names.append("useful_power_W")
        names += [schema.collision_power(pt, comp) for pt in _pair_types(case) for comp in schema.SPECTRUM_COMPONENTS]
    return names


BUILTIN_ENGINE = {"name": "builtin"}
ENGINES = ("builtin", "liggghts")


def parse_engine(t, base: MillCase) -> dict:
    """``[engine]`` of a sweep file: ``name`` ("builtin", this engine; "liggghts": every point exported and run
    by LIGGGHTS, :mod:`dem.liggghts`), ``command`` (the LIGGGHTS binary, default "liggghts") and ``mpirun_np``
    (run under ``mpirun -np N``; ``mpirun`` names the launcher). Checked before any point runs."""
    import shutil

    name = t.get("name", "str", "builtin", check=lambda v: v in ENGINES, allowed=f"must be one of {list(ENGINES)}")
    out = {"name": name}
    if name == "liggghts":
        cmd = t.get("command", "str", "liggghts")
        if shutil.which(cmd) is None:
            raise InputError("engine.command", cmd, "is not an executable on PATH (install LIGGGHTS, e.g. Debian's "
                                                    "liggghts package, or give its path)")
        out["command"] = cmd
        np_ = t.get("mpirun_np", "int", None, check=lambda v: 1 <= v <= 100000, allowed="must be an integer >= 1")
        if np_ is not None:
            launcher = t.get("mpirun", "str", "mpirun")
            if shutil.which(launcher) is None:
                raise InputError("engine.mpirun", launcher, "is not an executable on PATH")
            out["mpirun_np"], out["mpirun"] = int(np_), launcher
        if base.contact_law != "hertz_mindlin":
            raise InputError("engine.name", name, f'LIGGGHTS runs the "hertz_mindlin" law only; the case has '
                                                  f'"{base.contact_law}"')
    t.finish()
    return out


def evaluate_point_liggghts(spec: SweepSpec, point: tuple) -> dict:
    """One point exported as a LIGGGHTS deck (:func:`dem.liggghts.export_case`), run by LIGGGHTS (serial, or
    under ``mpirun -np N``) and read back: its net power and torque over ``blocks x block_revolutions`` of
    measurement, with LIGGGHTS' own block standard error. The engine's wear models are not LIGGGHTS' (it
    gives Finnie wear in its own units), so such a table carries power and torque only."""
    import subprocess
    import tempfile

    from .liggghts import export_case, import_results

    t0 = time.perf_counter()
    case = spec.point_case(*point)
    case = case.with_numerics(measure_revolutions=spec.blocks * spec.block_revolutions)
    eng = spec.engine
    with tempfile.TemporaryDirectory(prefix="milltwin_liggghts_") as tmp:
        export_case(case, tmp)
        cmd = [eng.get("command", "liggghts"), "-in", "in.milltwin", "-log", "log.liggghts", "-echo", "none"]
        if "mpirun_np" in eng:
            cmd = [eng["mpirun"], "-np", str(eng["mpirun_np"]), *cmd]
        p = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if p.returncode != 0:
            from milltwin.millbase.errors import SimulationError

            tail = (p.stdout + p.stderr).strip().splitlines()[-3:]
            raise SimulationError(f"LIGGGHTS failed at point {point} (exit {p.returncode}): {' | '.join(tail)}")
        r = import_results(tmp)
    scale = case.full_length_m / case.slice_length_m
    P, se = r["net_power_W"] * scale, r["net_power_se_W"] * scale
    w = case.speed_rad_s
    values = {schema.NET_POWER: P, schema.TORQUE: P / w}
    errors = {schema.NET_POWER: se, schema.TORQUE: se / w}
    return {"point": list(point), "case_hash": case.hash(), "n_particles": r["n_particles"], "dt_s": r["dt_s"],
            "wall_s": time.perf_counter() - t0, "values": values, "errors": errors, "engine": "liggghts"}


def evaluate_point(spec: SweepSpec, point: tuple, start: dict | None = None) -> dict:
    """Run the DEM at one point: settle, spin up, then ``blocks`` measured blocks (one thread), or hand the
    point to LIGGGHTS (``[engine] name = "liggghts"``, :func:`evaluate_point_liggghts`).

    ``start``: a neighbour's turning charge (:meth:`dem.simulation.Simulation.turning_state`, with its point
    as ``from_point``), for a sweep with ``[warm_start]``: the point starts from it (:func:`warm_start_state`)
    instead of from rest. With ``target_relative_se`` the point measures more blocks, up to ``max_blocks``,
    until every target output's block standard error over its mean is within its target.
    Returns {"point", "case_hash", "n_particles", "dt_s", "wall_s", "values", "errors", "engine", "blocks",
    "steps", "warm_start_from"}, and with ``[warm_start]`` also "final_state" (kept beside the checkpoint, not in it)."""
    if spec.engine.get("name", "builtin") == "liggghts":
        return evaluate_point_liggghts(spec, point)
    from .simulation import Simulation, measure, simulate

    t0 = time.perf_counter()
    case = spec.point_case(*point)
    kept = warm_start_state(case, start) if start is not None else None
    if kept is not None:
        sim = Simulation(case, threads=1, **kept)
        n_block = max(1, int(round(spec.block_revolutions * 2 * math.pi / case.speed_rad_s / sim.dt)))
        thinned = len(kept["classes"]) < len(start["classes"])
        warm_spin_up(sim, case, spec.warm_start or {}, start["omega_drum_rad_s"], thinned)
        blocks = [outputs_of(measure(sim, n_block), case)]
    else:
        sim = Simulation(case, threads=1)
        n_block = max(1, int(round(spec.block_revolutions * 2 * math.pi / case.speed_rad_s / sim.dt)))
        blocks = [outputs_of(simulate(case, simulation=sim), case)]

    def stats():
        arr = {k: np.array([b[k] for b in blocks], float) for k in blocks[0]}
        return ({k: float(np.mean(v)) for k, v in arr.items()},
                {k: float(np.std(v, ddof=1) / math.sqrt(len(v))) for k, v in arr.items()})

    while True:
        if len(blocks) >= spec.blocks:
            values, errors = stats()
            met = all(k in values and errors[k] <= t * abs(values[k]) for k, t in spec.target_relative_se.items())
            if met or len(blocks) >= spec.most_blocks:
                break
        blocks.append(outputs_of(measure(sim, n_block), case))
    rec = {"point": list(point), "case_hash": case.hash(), "n_particles": sim.n, "dt_s": sim.dt,
           "wall_s": time.perf_counter() - t0, "values": values, "errors": errors, "engine": "builtin",
           "blocks": len(blocks), "steps": int(sim.steps_done),
           "warm_start_from": None if kept is None else list(start["from_point"])}
    if spec.warm_start is not None:
        rec["final_state"] = sim.turning_state(case.speed_rad_s)
    return rec


def warm_start_state(case: MillCase, start: dict) -> dict | None:
    """A neighbour's turning charge made this case's (keyword arguments of :class:`dem.Simulation`): of
    each charge class the case's count of particles is kept, the deepest in the charge, depth measured
    from the axis along the direction of the charge's centre (the mean position across the axis), so
    that a lower filling takes off a layer parallel to the charge's free surface and what flies above
    it; the shell keeps the neighbour's angle. None when the neighbour has fewer particles of a class, or
    particles outside the class's sizes (the point then starts from rest).

    A layer parallel to the surface, not the particles nearest the axis: those lie at the middle of the
    surface, and taking them leaves a crater that the charge fills by avalanching, which the MSHTS mill
    took half a revolution to forget (benchmarks/surrogate_cost.md)."""
    cls = np.asarray(start["classes"])
    pos = np.asarray(start["positions_m"], float)
    diam = np.asarray(start["diameters_m"], float)
    if cls.size == 0 or cls.min() < 0 or cls.max() >= len(case.charge):
        return None
    centre = pos[:, :2].mean(axis=0)
    norm = float(np.hypot(*centre))
    u = centre / norm if norm > 0 else np.array([0.0, -1.0])        # a charge centred on the axis: gravity's
    r = pos[:, 0] * u[0] + pos[:, 1] * u[1]
    keep = np.zeros(len(cls), bool)
    for k, c in enumerate(case.charge):
        idx = np.flatnonzero(cls == k)
        if c.count > len(idx):
            return None
        d = diam[idx]
        if np.any(d < c.diameter_min_m * (1 - 1e-6)) or np.any(d > c.diameter_max_m * (1 + 1e-6)):
            return None
        keep[idx[np.argsort(-r[idx], kind="stable")[:c.count]]] = True
    return {"positions_m": pos[keep], "velocities_m_s": np.asarray(start["velocities_m_s"], float)[keep],
            "angular_velocities_rad_s": np.asarray(start["angular_velocities_rad_s"], float)[keep],
            "diameters_m": diam[keep], "classes": cls[keep].astype(np.int32),
            "drum_angle_rad": float(start["drum_angle_rad"])}


def warm_spin_up(sim, case: MillCase, warm: dict, omega_from_rad_s: float, thinned: bool = False) -> None:
    """From a neighbour's speed ``omega_from_rad_s`` to this case's: the speed changes linearly in 20 stages
    over ``ramp_revolutions`` and holds for the rest of ``spin_up_revolutions`` (revolutions of this case),
    or of ``thinned_spin_up_revolutions`` when the charge was thinned to a lower filling."""
    w = case.speed_rad_s
    period = 2.0 * math.pi / w
    key, default = (("thinned_spin_up_revolutions", WARM_THINNED_SPIN_UP_REVOLUTIONS) if thinned
                    else ("spin_up_revolutions", WARM_SPIN_UP_REVOLUTIONS))
    n_spin = int(round(warm.get(key, default) * period / sim.dt))
    n_ramp = min(n_spin, int(round(warm.get("ramp_revolutions", WARM_RAMP_REVOLUTIONS) * period / sim.dt)))
    if n_ramp > 0:
        stages = np.round(np.linspace(0, n_ramp, 21)).astype(int)
        for k in range(20):
            sim.run(stages[k + 1] - stages[k], omega_from_rad_s + (w - omega_from_rad_s) * (k + 0.5) / 20)
    sim.run(n_spin - n_ramp, w)


FILLING_STEP_WEIGHT = 2.0
"""A change of filling counts twice a change of speed or liner state in :func:`plan_warm_starts`' distance:
the charge takes longer to settle from a thinning than from a new speed or a receded liner
(benchmarks/surrogate_cost.md), so each filling level is reached once and spread along speed and liner."""


def plan_warm_starts(spec: SweepSpec, points) -> dict:
    """Which finished neighbour each point starts from (None: from rest), fixed by the grid alone, so that a
    resumed sweep, or one on another number of workers, starts every point from the same charge.

    A neighbour may have no lower filling (its charge is thinned, never filled up) and no more worn liner
    (a worn liner only recedes, so a charge that fitted the less worn one fits). The two ends of the speed
    axis at the highest filling on the newest liner start from rest; every other grid node starts from the
    nearest node before it in the order (filling down, liner state up, speed up), with distances in units
    of each axis's span (a filling step weighted by FILLING_STEP_WEIGHT). Points off the grid (hold-out points, refinement lines) start from the nearest
    grid node and are never a start themselves."""
    axes = spec.axes
    span = {k: float(x[-1] - x[0]) or 1.0 for k, x in axes.items()}
    s_ax, J_ax, w_ax = (np.asarray(x, float) for x in axes.values())
    grid = [tuple(map(float, p)) for p in spec.grid_points()]
    roots = [p for p in grid if p[1] == J_ax[-1] and p[2] == w_ax[0] and p[0] in (s_ax[0], s_ax[-1])]
    rest = sorted((p for p in grid if p not in roots), key=lambda p: (-p[1], p[2], p[0]))
    order = roots + rest

    def dist(p, q):                          # rounded: ties are broken by the order, not by round-off
        return round(sum(abs(a - b) / span[k] * (FILLING_STEP_WEIGHT if k == "filling_fraction" else 1.0)
                         for a, b, k in zip(p, q, axes)), 9)

    def allowed(p, q):
        return q != p and q[1] >= p[1] - 1e-12 and q[2] <= p[2] + 1e-12

    plan = {p: None for p in roots}
    for i, p in enumerate(rest, start=len(roots)):
        cands = [q for q in order[:i] if allowed(p, q)]
        plan[p] = min(cands, key=lambda q: (dist(p, q), order.index(q)))
    for p in points:
        p = tuple(map(float, p))
        if p not in plan:
            cands = [q for q in order if allowed(p, q)]
            plan[p] = min(cands, key=lambda q: (dist(p, q), order.index(q))) if cands else None
    return plan


def point_cost(spec: SweepSpec, point) -> float:
    """Relative cost of a point for the scheduler: particles (in proportion to the filling) times steps per
    revolution (in inverse proportion to the speed)."""
    return float(point[1]) / max(float(point[0]), 1e-6)


# ---------------------------------------------------------------------------------------- checkpoints
class Checkpoint:
    """A directory of finished points (one JSON each, written atomically) of one sweep."""

    def __init__(self, directory, spec_hash: str):
        self.dir = Path(directory)
        (self.dir / "points").mkdir(parents=True, exist_ok=True)
        tag = self.dir / "sweep.json"
        if tag.exists():
            from milltwin.millbase.inputs import read_json

            have = read_json(tag, "--checkpoint", "checkpoint JSON")
            have = have.get("spec_hash") if isinstance(have, dict) else None
            if have != spec_hash:
                raise InputError("--checkpoint", str(self.dir),
                                 f"holds points of another sweep (spec hash {have}, this sweep {spec_hash})")
        else:
            _atomic_write(tag, json.dumps({"spec_hash": spec_hash}))

    @staticmethod
    def key(point) -> str:
        return hashlib.sha256(json.dumps([round(float(v), 10) for v in point]).encode()).hexdigest()[:16]

    def path(self, point) -> Path:
        return self.dir / "points" / f"{self.key(point)}.json"

    def get(self, point):
        from milltwin.millbase.inputs import read_json

        p = self.path(point)
        if not p.exists():
            return None
        rec = read_json(p, "--checkpoint", "checkpoint JSON")
        ok = (isinstance(rec, dict) and isinstance(rec.get("values"), dict) and isinstance(rec.get("errors"), dict)
              and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      for d in (rec["values"], rec["errors"]) for v in d.values()))
        if not ok:
            raise InputError("--checkpoint", str(p), "is not a finished sweep point (damaged or edited); "
                             "delete it to run that point again")
        return rec

    def put(self, point, record) -> None:
        """Write a finished point; its ``final_state`` (a warm start's turning charge), if any, goes to
        a file of its own beside it, written first."""
        state = record.get("final_state")
        if state is not None:
            record = {k: v for k, v in record.items() if k != "final_state"}
            path = self.state_path(point)
            tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
            np.savez(tmp, **{k: np.asarray(v) for k, v in state.items()})
            os.replace(tmp, path)
        _atomic_write(self.path(point), json.dumps(record))

    def state_path(self, point) -> Path:
        return self.dir / "points" / f"{self.key(point)}.state.npz"

    def state(self, point) -> dict | None:
        """The turning charge a finished point ended with (None: not kept, e.g. a sweep without warm starts)."""
        p = self.state_path(point)
        if not p.exists():
            return None
        try:
            with np.load(p) as z:
                d = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise InputError("--checkpoint", str(p), f"is not a saved charge ({type(exc).__name__}); delete it") from None
        for k in ("drum_angle_rad", "omega_drum_rad_s"):
            d[k] = float(d[k])
        return d


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


INTERRUPT_GRACE_S = 2.0      # after Ctrl-C: how long points in flight may take to finish and be kept
PARENT_POLL_S = 1.0          # a worker's check that the process that started it is still there


def _die_with_parent(parent_pid: int) -> None:
    """Make this worker exit when the sweep's process dies, however it dies (SIGKILL included).

    On Linux the kernel sends SIGKILL to the worker when its parent exits (prctl PR_SET_PDEATHSIG): it
    works while a numba kernel holds the interpreter. Everywhere, a daemon thread also polls the parent's
    process id (a fallback that runs between kernel calls)."""
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)          # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:           # the parent died before the watch was set
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _worker_main(parent_pid: int, tasks, results) -> None:
    """A sweep worker: evaluates the points it is given until told to stop (None). Ctrl-C is the
    parent's to handle (ignored here, also inherited at start); the worker dies with the parent."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    while True:
        item = tasks.get()
        if item is None:
            return
        spec, point, evaluator, start = item
        try:
            results.put((point, call_evaluator(evaluator, spec, point, start), None))
        except Exception as exc:             # sent to the parent, which stops the sweep with it
            results.put((point, None, exc))


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the message says how many points were kept and how to go on."""


def call_evaluator(evaluator, spec, point, start):
    """``evaluator(spec, point)``, or with a warm start ``evaluator(spec, point, start)``."""
    return evaluator(spec, point) if start is None else evaluator(spec, point, start)


def _run_local_pool(spec, todo, workers, evaluator, finish, grace_s=INTERRUPT_GRACE_S, order=None):
    """Evaluate ``todo`` on ``workers`` spawned processes, handing out one point per idle worker, so
    that a Ctrl-C stops the sweep at once: no new point starts, points in flight that finish within
    ``grace_s`` are kept, the rest are stopped. Worker errors stop the sweep with the worker's error.
    ``order``: a :class:`_Order` (which points are ready, which first, and their starts); default all
    ready, in the given order, from rest."""
    import multiprocessing as mp
    import queue
    import signal

    ctx = mp.get_context("spawn")            # fresh interpreters: no inherited numba threads
    tasks, results = ctx.Queue(), ctx.Queue()
    n = min(workers, len(todo))
    procs = [ctx.Process(target=_worker_main, args=(os.getpid(), tasks, results), daemon=True,
                         name=f"sweep-worker-{i}") for i in range(n)]
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)      # children start with Ctrl-C ignored
    try:
        for p in procs:
            p.start()
    finally:
        signal.signal(signal.SIGINT, old)
    queue_ = list(todo)
    in_flight = set()

    def hand_out():
        while queue_ and len(in_flight) < n:
            p = queue_.pop(0) if order is None else order.take(queue_)
            if p is None:
                break                       # the rest wait for their starts
            in_flight.add(p)
            tasks.put((spec, p, evaluator, None if order is None else order.start_of(p)))
        if queue_ and not in_flight:
            raise RuntimeError(f"no sweep point can start: {len(queue_)} wait for starts that are not planned")

    def collect(timeout):
        point, rec, err = results.get(timeout=timeout)
        in_flight.discard(point)
        if err is not None:
            raise err
        finish(point, rec)

    try:
        hand_out()
        while in_flight:
            try:
                collect(0.5)
            except queue.Empty:
                dead = [p for p in procs if p.exitcode is not None]
                if dead:
                    from milltwin.millbase.errors import SimulationError

                    raise SimulationError(f"sweep worker {dead[0].name} died (exit code {dead[0].exitcode}) "
                                          "with points in flight; the finished points are kept: run again to go on")
                continue
            hand_out()
    except KeyboardInterrupt:
        queue_.clear()
        end = time.monotonic() + grace_s
        while in_flight and time.monotonic() < end:
            try:
                collect(max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            except Exception:
                break
        raise
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(5.0)
            if p.is_alive():
                p.kill()
                p.join()
        tasks.close()
        results.close()
        tasks.cancel_join_thread()
        results.cancel_join_thread()


SCHEDULER_CONNECT_TIMEOUT_S = 5.0    # a scheduler on the network answers in milliseconds


def connect_scheduler(address: str, timeout_s: float = SCHEDULER_CONNECT_TIMEOUT_S):
    """A dask.distributed Client of the scheduler at ``address``; one that does not answer within
    ``timeout_s`` raises InputError naming ``--scheduler``."""
    import re

    if not isinstance(address, str) or not re.fullmatch(r"inproc://\S+|(tcp|tls|ws|wss|ucx)://[^\s/]+(:\d{1,5})?/?|[^\s/:]+:\d{1,5}",
                                                           address):
        raise InputError("--scheduler", address, "must be a scheduler address such as tcp://host:8786")
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler", address, "needs dask.distributed: pip install 'milltwin[cluster]'") from None
    _probe_scheduler(address, timeout_s)
    import logging

    quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.comm")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", address, f"no dask scheduler answered within {timeout_s:g} s "
                         f"({type(exc).__name__})") from None
    finally:
        for lg, lv in zip(quiet, levels):
            lg.setLevel(lv)


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """Connect to the scheduler's port and, for tcp://, wait for the first bytes of its handshake (a dask
    server writes its handshake as soon as it accepts): dask's own connect does not time out on a port that
    accepts and then says nothing."""
    import socket

    scheme, _, rest = address.rpartition("://")
    if scheme == "inproc":
        return
    host, _, port = rest.rstrip("/").rpartition(":")
    if not port.isdigit():
        return                                  # the default port of the scheme: left to dask
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s) as sock:
            if scheme in ("", "tcp"):
                sock.settimeout(timeout_s)
                if not sock.recv(1):
                    raise ConnectionResetError("closed")
    except (OSError, ValueError) as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else (getattr(exc, "strerror", None) or type(exc).__name__)
        raise InputError("--scheduler", address, f"no dask scheduler answered within {timeout_s:g} s ({why})") from None




class _Order:
    """The order of a sweep's points: a point is ready when the neighbour it starts from has finished
    (:func:`plan_warm_starts`; all are ready without warm starts), and of the ready points the one with the
    longest chain of work still behind it goes first (critical path; costs of :func:`point_cost`), so that
    no worker waits at the end for a long chain started late."""

    def __init__(self, spec, todo, plan, done, checkpoint):
        self.plan, self.done, self.checkpoint = plan, done, checkpoint
        self.states = {}
        children = {p: [] for p in todo}
        for p in todo:
            q = plan.get(p)
            if q in children:
                children[q].append(p)
        self.priority = {}

        def chain(p):
            if p not in self.priority:
                self.priority[p] = point_cost(spec, p) + max((chain(c) for c in children[p]), default=0.0)
            return self.priority[p]

        for p in todo:
            chain(p)

    def ready(self, p) -> bool:
        q = self.plan.get(p)
        return q is None or self.done.get(q) is not None

    def take(self, queue_: list):
        """Remove and return the first ready point of ``queue_`` (None: none is ready)."""
        ready = [p for p in queue_ if self.ready(p)]
        if not ready:
            return None
        p = max(ready, key=lambda p: (self.priority[p], -queue_.index(p)))
        queue_.remove(p)
        return p

    def start_of(self, p):
        """The charge ``p`` starts from (its neighbour's final state, with ``from_point``), or None."""
        q = self.plan.get(p)
        if q is None:
            return None
        st = self.states.get(q)
        if st is None:
            st = self.checkpoint.state(q)
        return None if st is None else {**st, "from_point": q}


def run_points(spec: SweepSpec, points, checkpoint: Checkpoint, *, workers: int = 1, scheduler: str | None = None,
               evaluator=evaluate_point, progress: bool = False) -> dict:
    """Evaluate every point not yet in the checkpoint; returns point -> record for all points.

    Each finished point is checkpointed at once. Ctrl-C raises :class:`SweepInterrupted` within a few
    seconds (local workers: :func:`_run_local_pool`), keeping every finished point; workers exit when
    the sweep's process dies. With ``[warm_start]`` a point waits for the neighbour it starts from
    (:func:`plan_warm_starts`; a neighbour not among ``points`` runs too), and the ready point with the
    most work behind it runs first (:class:`_Order`)."""
    points = [tuple(float(v) for v in p) for p in points]
    plan = plan_warm_starts(spec, points) if spec.warm_start is not None else {}
    want = list(points)
    for p in points:
        q = plan.get(p)
        while q is not None and q not in want:
            want.append(q)
            q = plan.get(q)
    done = {p: checkpoint.get(p) for p in want}
    todo = [p for p in want if done[p] is None]
    order = _Order(spec, todo, plan, done, checkpoint)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(want), initial=len(want) - len(todo), unit="point", desc=spec.name)

    def finish(p, rec):
        state = rec.get("final_state")
        checkpoint.put(p, rec)
        if state is not None:
            order.states[p] = state
            rec = {k: v for k, v in rec.items() if k != "final_state"}
        done[p] = rec
        if bar is not None:
            bar.update(1)

    try:
        if not todo:
            pass
        elif scheduler is not None:
            from distributed import as_completed

            with connect_scheduler(scheduler) as client:
                pending = list(todo)
                index = {}
                running = as_completed()

                def submit_ready():
                    while (p := order.take(pending)) is not None:
                        fut = client.submit(call_evaluator, evaluator, spec, p, order.start_of(p), pure=False)
                        index[fut.key] = p
                        running.add(fut)

                submit_ready()
                for fut in running:
                    finish(index[fut.key], fut.result())
                    submit_ready()
        elif workers <= 1:
            pending = list(todo)
            while (p := order.take(pending)) is not None:
                finish(p, call_evaluator(evaluator, spec, p, order.start_of(p)))
        else:
            _run_local_pool(spec, todo, workers, evaluator, finish, order=order)
    except KeyboardInterrupt:
        kept = sum(v is not None for v in done.values())
        raise SweepInterrupted(f"{kept} of {len(want)} points are kept in {checkpoint.dir}; "
                               "run the same command again to finish the rest") from None
    finally:
        if bar is not None:
            bar.close()
    return done


def table_from_records(spec: SweepSpec, records: dict, axes: dict | None = None, wall_s: float | None = None) -> SurrogateTable:
    """Assemble the grid's records into a mill table (outputs common to every point; names and units
    of :mod:`millbase.table_schema`)."""
    axes = axes or spec.axes
    grid = grid_points(axes)
    shape = tuple(len(x) for x in axes.values())
    recs = [records[p] for p in grid]
    names = [k for k in recs[0]["values"] if all(k in r["values"] for r in recs)]
    values = {k: np.array([r["values"][k] for r in recs]).reshape(shape) for k in names}
    errors = {k: np.array([r["errors"][k] for r in recs]).reshape(shape) for k in names}
    prov = {"case_name": spec.base_case.name, "case_hash": spec.base_case.hash(), "sweep_hash": spec.hash(),
            "sweep_file": spec.source_path, "engine_version": _engine_version(),
            "numerics": {k: v for k, v in spec.numerics.items()}, "slice_length_m": spec.slice_length_m,
            "blocks": spec.blocks, "block_revolutions": spec.block_revolutions,
            "coarse_grain_ratio": spec.coarse_grain_ratio,
            "seed": spec.base_case.numerics.seed if "seed" not in spec.numerics else spec.numerics["seed"],
            "points": len(grid), "point_wall_s_total": float(sum(r.get("wall_s", 0.0) for r in recs)),
            "n_particles": [int(r.get("n_particles", 0)) for r in recs],
            "engines": [r.get("engine", "builtin") for r in recs],
            "date": time.strftime("%Y-%m-%d", time.gmtime())}
    if wall_s is not None:
        prov["build_wall_s"] = wall_s
    if len(spec.profiles) > 1 or any(w > 0 for w in spec.profiles):
        prov[CAMPAIGN_PROFILES] = campaign_profiles_record(spec.profiles)
    if spec.campaign_stress:
        prov[CAMPAIGN_STRESS] = list(spec.campaign_stress)
    return mill_table(axes, values, errors, spec.meta(), prov, spec.method)


CAMPAIGN_PROFILES = "campaign_profiles"
"""Provenance key of a table's wear-campaign profiles (:func:`campaign_profiles_record`), which the twin
follows instead of wearing the new profile again (``twin.profiles.profile_series``)."""

CAMPAIGN_STRESS = "campaign_stress"
"""Provenance key of a table's campaign liner stresses: rows ``{"liner_state", "peak_von_mises_Pa"[,
"peak_position_deg", "fatigue_damage_per_revolution"]}`` (:func:`read_campaign_stress`), which the
maintenance report plots against the liner state."""


def campaign_profiles_record(profiles: dict) -> list[dict]:
    """The campaign's liner profiles by liner state, as JSON-able rows ``{"liner_state", "nodes_m", "region",
    "lifter"}`` in increasing state (every state the campaign made, held-out ones included)."""
    return [{"liner_state": float(w), "nodes_m": np.asarray(p.nodes_m, float).tolist(),
             "region": np.asarray(p.region, int).tolist(), "lifter": np.asarray(p.lifter, int).tolist()}
            for w, p in sorted(profiles.items())]


def profiles_from_record(rows: list[dict]) -> dict:
    """Liner profiles by state from :func:`campaign_profiles_record`'s rows."""
    out = {}
    for r in rows:
        out[float(r["liner_state"])] = LinerProfile(np.asarray(r["nodes_m"], float), np.asarray(r["region"], np.int8),
                                                    np.asarray(r["lifter"], np.int32))
    return out


def run_sweep(spec: SweepSpec, checkpoint_dir, *, workers: int = 1, scheduler: str | None = None,
              evaluator=evaluate_point, progress: bool = False) -> SurrogateTable:
    """Run (or resume) a sweep and return its table."""
    t0 = time.perf_counter()
    ck = Checkpoint(checkpoint_dir, spec.hash())
    recs = run_points(spec, spec.grid_points(), ck, workers=workers, scheduler=scheduler, evaluator=evaluator,
                      progress=progress)
    return table_from_records(spec, recs, wall_s=time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------- error
def holdout_errors(table: SurrogateTable, records: list) -> "pandas.DataFrame":
    """Interpolation error at held-out DEM points: one row per point and output with the table's value,
    the DEM's value and its standard error, the absolute and relative error (angles: absolute / 360 deg)
    and the error over the DEM's standard error."""
    import pandas as pd

    rows = []
    for rec in records:
        p = rec["point"]
        for k in table.outputs:
            if k not in rec["values"]:
                continue
            v = float(table.evaluate(k, *p, extrapolation="raise"))
            d = rec["values"][k]
            se = rec["errors"][k]
            rel = abs(v - d) / abs(d) if d != 0 else math.nan
            if table.units.get(k) == "deg":          # angles: the error in degrees over a full turn
                rel = abs(v - d) / 360.0
            rows.append({"absolute_error": abs(v - d), "speed_fraction_critical": p[0], "filling_fraction": p[1], "liner_state": p[2],
                         "output": k, "table": v, "dem": d, "dem_se": se, "relative_error": rel,
                         "error_over_se": abs(v - d) / se if se > 0 else math.inf})
    return pd.DataFrame(rows)


def refine_targets(output, tolerance=None) -> dict:
    """``{output: relative tolerance}`` from one output name and its tolerance, a list of names with one
    tolerance for all or one each, or a mapping already. Raises InputError for a tolerance outside (0, 1)."""
    names = list(output) if not isinstance(output, str) else [output]
    if not names:
        raise InputError("--refine", [], "name at least one output")
    if isinstance(output, dict):
        targets = {str(k): float(v) for k, v in output.items()}
    else:
        tols = list(tolerance) if isinstance(tolerance, (list, tuple)) else [tolerance]
        if len(tols) == 1:                          # one tolerance for every output
            tols = tols * len(names)
        if len(tols) != len(names):
            raise InputError("--tolerance", tols, f"give one tolerance, or one per output ({len(names)})")
        targets = dict(zip(names, (float(t) if t is not None else math.nan for t in tols)))
    for k, t in targets.items():
        if not 0 < t < 1:
            raise InputError("--tolerance", t, f"must be a relative error in (0, 1) (for {k})")
    return targets


def refine(spec: SweepSpec, checkpoint_dir, output, tolerance=None, *, max_points: int = 200,
           workers: int = 1, scheduler: str | None = None, evaluator=evaluate_point, progress: bool = False):
    """Adaptive refinement of the speed and filling axes for one output or several.

    ``output``: an output name with its relative ``tolerance``, or a mapping {output: tolerance} (names
    and tolerances as :func:`refine_targets` reads them). Each round probes the midpoint of every speed and
    filling interval (other coordinates at the centre node of their axes; liner states stay the
    campaign's), compares the table with the DEM there, and inserts the midpoint of the interval whose
    relative error over its output's tolerance is largest, among those beyond the tolerance (and, for a
    noisy DEM, beyond twice the probe's standard error), as a new grid line; the new line's points are run
    and the table rebuilt. Stops when every probe is within tolerance or the grid would exceed
    ``max_points``. Returns (table, history DataFrame: per round the grid's size, the largest probe error of
    each output ``max_probe_relative_error:<output>`` and over all of them ``max_probe_relative_error``, the
    axis refined and the value inserted).
    """
    import pandas as pd

    targets = refine_targets(output, tolerance)
    ck = Checkpoint(checkpoint_dir, spec.hash())
    axes = {k: np.asarray(v, float).copy() for k, v in spec.axes.items()}
    history = []
    round_ = 0
    while True:
        grid = grid_points(axes)
        recs = run_points(spec, grid, ck, workers=workers, scheduler=scheduler, evaluator=evaluator, progress=progress)
        table = table_from_records(spec, recs, axes)
        probes = []
        for a in (0, 1):
            x = axes[STANDARD_AXES[a]]
            for i in range(len(x) - 1):
                p = [float(v[len(v) // 2]) for v in axes.values()]
                p[a] = 0.5 * (x[i] + x[i + 1])
                probes.append((a, i, tuple(p)))
        prec = run_points(spec, [p for _, _, p in probes], ck, workers=workers, scheduler=scheduler,
                          evaluator=evaluator, progress=False)
        worst = None
        max_err = {k: 0.0 for k in targets}
        for a, i, p in probes:
            r = prec[p]
            for k, tol in targets.items():
                d, se = r["values"][k], r["errors"][k]
                v = float(table.evaluate(k, *p))
                err = abs(v - d) / max(abs(d), 1e-300)
                max_err[k] = max(max_err[k], err)
                score = err / tol
                if err > tol and abs(v - d) > 2.0 * se and (worst is None or score > worst[0]):
                    worst = (score, a, p[a])
        history.append({"round": round_, "points": math.prod(len(x) for x in axes.values()),
                        "max_probe_relative_error": max(max_err.values()),
                        **{f"max_probe_relative_error:{k}": e for k, e in max_err.items()},
                        "refined_axis": None if worst is None else STANDARD_AXES[worst[1]],
                        "inserted": None if worst is None else worst[2]})
        if worst is None:
            break
        name = STANDARD_AXES[worst[1]]
        n_new = math.prod(len(x) for x in axes.values()) // len(axes[name]) * (len(axes[name]) + 1)
        if n_new > max_points:
            break
        axes[name] = np.sort(np.append(axes[name], worst[2]))
        round_ += 1
    return table, pd.DataFrame(history)
