"""``MillCase``: one DEM run of a mill slice, read and validated from a TOML case file.

The format is documented in ``docs/case_format.md``. Every value is checked here, before any kernel runs;
a problem raises :class:`millbase.errors.InputError` naming the field, the value and what is allowed.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from milltwin.millbase.constants import BULK_POROSITY, GRAVITY_M_S2
from milltwin.millbase.errors import InputError
from milltwin.millbase.toml_reader import REQUIRED as _REQUIRED
from milltwin.millbase.toml_reader import TomlTable
from milltwin.millbase.toml_reader import exactly_one as _exactly_one

from .liner import (REGION_NAMES, LinerProfile, classify_regions, lifter_profile, lifter_top_width_m,
                    polyline_problems)


def particles_for_filling(filling_fraction: float, radius_m: float, slice_length_m: float,
                          mean_volume_m3: float) -> float:
    """How many particles of one size class (mean volume ``mean_volume_m3``) fill ``filling_fraction`` of a
    slice of radius ``radius_m`` and length ``slice_length_m`` in bulk, at porosity BULK_POROSITY (unrounded)."""
    R, Ls = radius_m, slice_length_m
    return filling_fraction * math.pi * R * R * Ls * (1 - BULK_POROSITY) / mean_volume_m3


def class_count(filling_fraction: float, radius_m: float, slice_length_m: float, mean_volume_m3: float) -> int:
    """:func:`particles_for_filling` rounded to whole particles, at least one."""
    return max(1, int(round(particles_for_filling(filling_fraction, radius_m, slice_length_m, mean_volume_m3))))


# ----------------------------------------------------------------------------- data classes
@dataclass(frozen=True)
class Material:
    """Elastic material. density [kg/m^3], Young's modulus [Pa], Poisson ratio [-]."""
    name: str
    density_kg_m3: float
    youngs_modulus_Pa: float
    poisson_ratio: float


@dataclass(frozen=True)
class PairContact:
    """Contact parameters of a material pair (restitution, sliding and rolling friction) [-]."""
    materials: tuple[str, str]
    restitution: float
    sliding_friction: float
    rolling_friction: float


@dataclass(frozen=True)
class SizeClass:
    """A class of balls or rocks: diameters [m] between min and max (equal mass per size interval)."""
    name: str
    kind: str
    material: str
    diameter_min_m: float
    diameter_max_m: float
    count: int
    filling_fraction: float | None = None
    breakage_energy_J_kg: float | None = None     # nominal specific breakage energy E_m (seed 003 eq. 6)

    def mean_volume_m3(self) -> float:
        a, b = self.diameter_min_m, self.diameter_max_m
        if b - a <= 1e-12 * b:
            return math.pi / 6.0 * a ** 3
        # number density ~ d^-3 between a and b (equal mass per size interval)
        return math.pi / 6.0 * (b - a) * 2.0 / (a ** -2 - b ** -2)

    def sample_diameters_m(self, rng: np.random.Generator, n: int) -> np.ndarray:
        a, b = self.diameter_min_m, self.diameter_max_m
        if b - a <= 1e-12 * b:
            return np.full(n, a)
        u = rng.random(n)
        return (a ** -2 - u * (a ** -2 - b ** -2)) ** -0.5


@dataclass(frozen=True)
class Lifters:
    """Evenly spaced trapezoidal lifters [m, deg] (see dem.liner)."""
    count: int
    height_m: float
    base_width_m: float
    top_width_m: float
    first_angle_deg: float


# Limits of a run that the engine refuses before allocating anything (docs/case_format.md, "Limits").
MAX_PARTICLES = 5_000_000          # ~2 kB of state and neighbour list each: ~10 GB
MAX_SHELL_SEGMENTS = 100_000       # liner segments of a generated profile
MAX_CELLS = 50_000_000             # neighbour-search cells (int32 counts: 200 MB each array)
END_WALLS = ("periodic", "flat", "mesh")
MILL_TYPES = ("tumbling", "vertical")
MAX_INSIDE_DIAMETER_M = 20.0       # the largest tumbling mills are about 13 m inside the liner
MIN_SAMPLES = 2                    # samples in the measuring window: the standard error needs two (none gave NaN angles)
DEFAULT_MAX_STEPS = 20_000_000     # time steps of one run (settle + spin-up + measure); numerics.max_steps


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Numerics:
    """Time step [s] (None: automatic), safety factor [-], neighbour skin [m] (None: automatic),
    settle time [s], spin-up revolutions (the first ``spin_up_ramp_revolutions`` of them at a speed
    rising linearly from rest), measured revolutions, sampling interval [steps], random seed, largest
    overlap / radius before a run stops, and the most time steps a run may take (``max_steps``: a run
    that would need more is refused before it starts).

    Every value is checked when the object is made (also by ``dataclasses.replace`` and
    :meth:`MillCase.with_numerics`), so a case file, a sweep's ``[numerics]`` and code that builds a case
    are held to the same limits; an error names the field as ``numerics.<name>``."""
    time_step_s: float | None = None
    safety_factor: float = 0.2
    neighbour_skin_m: float | None = None
    settle_s: float = 0.3
    spin_up_revolutions: float = 2.0
    spin_up_ramp_revolutions: float = 0.25
    measure_revolutions: float = 1.0
    sample_every_steps: int = 50
    seed: int = 1
    overlap_limit: float = 0.5
    max_steps: int = DEFAULT_MAX_STEPS

    # name -> (kind, test, allowed); kind "float?" accepts None (automatic)
    _RULES = {
        "time_step_s": ("float?", lambda v: v > 0, 'must be "auto" or a number of seconds > 0'),
        "safety_factor": ("float", lambda v: 0 < v <= 1, "must be in (0, 1]"),
        "neighbour_skin_m": ("float?", lambda v: v > 0, 'must be "auto" or metres > 0'),
        "settle_s": ("float", lambda v: 0 <= v <= 3600, "must be in [0, 3600] s"),
        "spin_up_revolutions": ("float", lambda v: 0 <= v <= 1000, "must be in [0, 1000]"),
        "spin_up_ramp_revolutions": ("float", lambda v: 0 <= v <= 1000,
                                     "must be in [0, 1000] (0: the drum starts at full speed)"),
        "measure_revolutions": ("float", lambda v: 0 < v <= 1000, "must be in (0, 1000]"),
        "sample_every_steps": ("int", lambda v: v >= 1, "must be an integer >= 1"),
        "seed": ("int", lambda v: 0 <= v < 2 ** 63, "must be an integer in [0, 2^63)"),
        "overlap_limit": ("float", lambda v: 0 < v < 1, "must be in (0, 1)"),
        "max_steps": ("int", lambda v: 1 <= v <= 10 ** 12, "must be an integer in [1, 1e12]"),
    }

    def __post_init__(self):
        for name, (kind, test, allowed) in self._RULES.items():
            v = getattr(self, name)
            if kind == "float?" and v is None:
                continue
            if kind == "int":
                ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool)
            else:
                ok = _is_number(v) or isinstance(v, (np.floating, np.integer))
            if not ok:
                raise InputError(f"numerics.{name}", v, f"must be {'an integer' if kind == 'int' else 'a number'}"
                                 f" ({allowed})")
            if kind != "int" and not math.isfinite(v):
                raise InputError(f"numerics.{name}", v, f"must be finite ({allowed})")
            if not test(v):
                raise InputError(f"numerics.{name}", v, allowed)

    @classmethod
    def from_table(cls, t: "TomlTable", base: "Numerics | None" = None, keys=None) -> "Numerics":
        """Numerics from a ``[numerics]`` table over ``base`` (default: the schema defaults); ``keys``
        limits the keys the table may hold. "auto" is accepted for the time step and the skin."""
        base = base or cls()
        names = [f.name for f in fields(cls)] if keys is None else list(keys)
        kw = {}
        for k in t.data:
            if k not in names:
                raise InputError(t.name(k), t.data[k], f"unknown key; allowed: {', '.join(names)}")
            v = t.data[k]
            if k in ("time_step_s", "neighbour_skin_m") and v == "auto":
                v = None
            elif isinstance(v, str):
                raise InputError(t.name(k), v, f"must be a number ({cls._RULES[k][2]})")
            elif cls._RULES[k][0] != "int" and _is_number(v) and math.isfinite(v):
                v = float(v)
            kw[k] = v
        t.used.update(t.data)
        return replace(base, **kw)

    def physics_dict(self) -> dict:
        """The values that change a run's physics (``max_steps`` only limits it)."""
        return {k: v for k, v in self.__dict__.items() if k != "max_steps"}


WEAR_MODELS = ("archard", "finnie", "shear_impact")


@dataclass(frozen=True)
class WearSettings:
    """Which liner wear models are recorded and their parameters.

    archard_k_m3_per_J : Archard wear factor K [m^3/J] (worn volume = K x shear work; seeds 001-003).
    liner_hardness_HV : Vickers hardness of the liner steel [HV]; plastic flow pressure p = 1.5 HV (seeds 000, 004).
    finnie_c, finnie_phi, finnie_force_ratio : Finnie's c, phi and K [-] (seed 000 eqs. 5-8: 0.5, 2, 2).
    coarse_grain_ratio : l of the shear-impact-energy model W = E_shear / (4 l p) [-] (seed 004 eq. 7).
    """
    models: tuple[str, ...] = ()
    archard_k_m3_per_J: float | None = None
    liner_hardness_HV: float | None = None
    finnie_c: float = 0.5
    finnie_phi: float = 2.0
    finnie_force_ratio: float = 2.0
    coarse_grain_ratio: float = 1.0


@dataclass(frozen=True)
class SpectraSettings:
    """Collision energy spectra: recorded or not, lowest bin edges [J], [J/kg], bins per decade, decades."""
    record: bool = False
    energy_min_J: float = 1e-8
    specific_energy_min_J_kg: float = 1e-5
    bins_per_decade: int = 10
    decades: int = 10

    @property
    def bins(self) -> int:
        return self.bins_per_decade * self.decades


@dataclass(frozen=True)
class StressSettings:
    """The liner-stress model of ``[stress]`` (dem.stress): the liner steel's own elastic constants (the
    DEM's may be softened), a Basquin S-N curve S = S_f (2 N)^b for fatigue damage, the FE mesh size."""
    youngs_modulus_Pa: float = 2.0e11
    poisson_ratio: float = 0.3
    fatigue_strength_Pa: float | None = None
    basquin_exponent: float | None = None
    mesh_size_m: float | None = None
    average_radius_m: float | None = None      # peak stresses averaged over this disc (default lifter height / 10)
    pitches: int = 3                           # lifter pitches in the FE section; stresses read on the middle one
    support: str = "back_face"                 # "back_face": the plate's back fixed (seated) | "bolts": held at its bolts only
    bolt_offsets_deg: tuple = (-2.0, 2.0)      # bolts: angles of the bolts from each lifter's centre [deg]
    bolt_width_m: float = 0.03                 # bolts: width of the back face each bolt holds [m]


@dataclass
class MillCase:
    """One DEM run of a mill slice, all quantities SI."""
    name: str
    inside_diameter_m: float
    slice_length_m: float
    full_length_m: float
    speed_rad_s: float
    profile: LinerProfile
    liner_material: str
    charge: list[SizeClass]
    materials: dict[str, Material]
    pairs: dict[tuple[str, str], PairContact]
    contact_law: str = "hertz_mindlin"
    normal_stiffness_N_m: float | None = None
    tangential_stiffness_ratio: float = 2.0 / 7.0
    numerics: Numerics = field(default_factory=Numerics)
    initial_positions: np.ndarray | None = None     # (N, 4): x, y, z, d [m]
    wear: WearSettings = field(default_factory=WearSettings)
    spectra: SpectraSettings = field(default_factory=SpectraSettings)
    stress: StressSettings | None = None
    lifters: Lifters | None = None
    backing_radius_m: float | None = None      # outer limit of liner wear (shell plate back face) [m]
    end_walls: str = "periodic"                # periodic slice | flat (built-in ends) | mesh (the meshes close it)
    end_wall_material: str | None = None       # the built-in flat ends' material (default: the liner's)
    liner_walls: str = "polyline"              # polyline (the 2D liner kernel) | mesh (the same liner as a mesh)
    mill_type: str = "tumbling"                # tumbling (gravity -y, the shell turns) | vertical (gravity -z, the
                                               # chamber stands, the drum meshes turn: a stirred mill's screw)
    meshes: tuple = ()                         # dem.mesh.WallMesh walls, in the lab frame at angle 0
    rated_speed_rad_s: float | None = None     # a vertical mill's rated agitator speed (its table's speed axis' 1)
    description: str = ""
    source: str = ""
    case_path: str | None = None

    # ---------------------------------------------------------------- derived quantities
    @property
    def periodic(self) -> bool:
        """True for a periodic slice; False when end walls close the drum at z = 0 and z = slice_length_m."""
        return self.end_walls == "periodic"

    def wall_meshes(self) -> list:
        """The case's meshes, with the built-in flat ends of ``end_walls = "flat"`` (turning with the drum,
        reaching 2 % beyond the shell's largest radius so that no particle passes at the corner; a vertical
        mill's standing floor only)."""
        from .mesh import flat_end

        out = list(self.meshes)
        if self.liner_walls == "mesh":
            from .mesh import extruded_profile

            # periodic: beyond both ends of the slice by a particle diameter, so that a particle near an end
            # meets the wall its periodic image would
            reach = 0.0 if not self.periodic else max(c.diameter_max_m for c in self.charge)
            out.append(extruded_profile("liner", self.profile, -reach, self.slice_length_m + reach,
                                        self.liner_material, motion="fixed" if self.mill_type == "vertical" else "drum"))
        if self.end_walls == "flat":
            r = 1.02 * float(np.hypot(self.profile.nodes_m[:, 0], self.profile.nodes_m[:, 1]).max())
            mat = self.end_wall_material or self.liner_material
            if self.mill_type == "vertical":
                # a standing chamber: its floor, fixed; open at the top, where the media are poured in
                out.append(flat_end("bottom", r, 0.0, +1, mat, motion="fixed"))
            else:
                out += [flat_end("feed_end", r, 0.0, +1, mat), flat_end("discharge_end", r, self.slice_length_m, -1, mat)]
        return out

    def wall_materials(self) -> set:
        """The materials of every wall the charge can touch (the liner, the meshes, the built-in ends), known
        without building the walls' meshes."""
        out = {self.liner_material} | {m.material for m in self.meshes}
        if self.end_walls == "flat" and self.end_wall_material:
            out.add(self.end_wall_material)
        return out

    @property
    def pour_height_m(self) -> float:
        """Height [m] over which a vertical mill's media are placed at the start, loose, to fall onto its
        floor while settling: twice the chamber (a loose start lattice holds about 0.45 of solids, the bed
        0.6). A tumbling drum's start packing fills its slice."""
        return 2.0 * self.slice_length_m if self.mill_type == "vertical" else self.slice_length_m

    @property
    def archard_k_m3_per_J(self) -> float | None:
        return self.wear.archard_k_m3_per_J if "archard" in self.wear.models else None

    @property
    def radius_m(self) -> float:
        return 0.5 * self.inside_diameter_m

    @property
    def critical_speed_rad_s(self) -> float:
        """sqrt(g / R) [rad/s] with R the inside-liner radius (42.3 / sqrt(D) rpm)."""
        return math.sqrt(GRAVITY_M_S2 / self.radius_m)

    @property
    def fraction_critical(self) -> float:
        return self.speed_rad_s / self.critical_speed_rad_s

    @property
    def speed_rpm(self) -> float:
        return self.speed_rad_s * 60.0 / (2.0 * math.pi)

    @property
    def n_particles(self) -> int:
        if self.initial_positions is not None:
            return int(self.initial_positions.shape[0])
        return int(sum(c.count for c in self.charge))

    def pair(self, a: str, b: str) -> PairContact:
        return self.pairs[tuple(sorted((a, b)))]

    def charge_fillings(self) -> list[float]:
        """Bulk filling fraction of each charge class [-] (given, or from its count at the bed porosity)."""
        R, Ls = self.radius_m, self.slice_length_m
        vol = math.pi * R * R * Ls * (1.0 - BULK_POROSITY)
        return [c.filling_fraction if c.filling_fraction is not None else c.count * c.mean_volume_m3() / vol
                for c in self.charge]

    def charge_bulk_density_kg_m3(self) -> float:
        """Filling-weighted bulk density of the charge [kg/m^3], voids at the bed porosity."""
        fills = self.charge_fillings()
        return sum(f * self.materials[c.material].density_kg_m3 * (1 - BULK_POROSITY)
                   for c, f in zip(self.charge, fills)) / sum(fills)

    def with_speed(self, *, fraction_critical=None, rpm=None) -> "MillCase":
        """A copy at another speed (exactly one argument)."""
        if (fraction_critical is None) == (rpm is None):
            raise InputError("speed", (fraction_critical, rpm), "give exactly one of fraction_critical / rpm")
        w = (fraction_critical * self.critical_speed_rad_s if rpm is None else rpm * 2 * math.pi / 60)
        if not w >= 0:
            raise InputError("speed", w, "must be >= 0")
        return replace(self, speed_rad_s=float(w))

    def with_filling(self, filling_fraction: float) -> "MillCase":
        """A copy whose charge fills ``filling_fraction`` of the mill volume in bulk, each class keeping its
        share of the present filling (counts re-derived, start positions dropped)."""
        J = float(filling_fraction)
        if not 0.0 < J < 1.0:
            raise InputError("filling_fraction", filling_fraction, "must be in (0, 1)")
        fills = self.charge_fillings()
        total = sum(fills)
        charge = [replace(c, count=class_count(f * J / total, self.radius_m, self.slice_length_m, c.mean_volume_m3()),
                          filling_fraction=f * J / total) for c, f in zip(self.charge, fills)]
        return replace(self, charge=charge, initial_positions=None)

    def with_numerics(self, **kw) -> "MillCase":
        return replace(self, numerics=replace(self.numerics, **kw))

    def hash(self) -> str:
        """Content hash of everything that changes the physics (not the name or paths)."""
        d = {
            "D": self.inside_diameter_m, "Ls": self.slice_length_m, "w": self.speed_rad_s,
            "profile": np.round(self.profile.nodes_m, 12).tolist(), "liner": self.liner_material,
            "charge": [c.__dict__ for c in self.charge],
            "materials": {k: v.__dict__ for k, v in sorted(self.materials.items())},
            "pairs": [[list(k), v.restitution, v.sliding_friction, v.rolling_friction]
                      for k, v in sorted(self.pairs.items())],
            "law": self.contact_law, "kn": self.normal_stiffness_N_m, "ktr": self.tangential_stiffness_ratio,
            "numerics": self.numerics.physics_dict(), "wear": self.wear.__dict__, "spectra": self.spectra.__dict__,
            **({"ends": self.end_walls, "end_mat": self.end_wall_material, "type": self.mill_type, "meshes": [m.hash_dict() for m in self.meshes],
                "liner_walls": self.liner_walls}
               if (self.end_walls != "periodic" or self.meshes or self.mill_type != "tumbling"
                   or self.liner_walls != "polyline") else {}),
            "init": None if self.initial_positions is None else
            hashlib.sha256(np.ascontiguousarray(self.initial_positions).tobytes()).hexdigest(),
        }
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    # ---------------------------------------------------------------- reading
    @classmethod
    def from_toml(cls, path) -> "MillCase":
        from milltwin.millbase.inputs import read_toml

        path = Path(path)
        data = read_toml(path, "case")
        return cls.from_dict(data, base_dir=path.parent, case_path=str(path))

    @classmethod
    def from_dict(cls, data, base_dir=".", case_path=None) -> "MillCase":
        base_dir = Path(base_dir)
        top = TomlTable(data, "")
        pos = lambda v: v > 0
        name = top.get("name", "str", allowed="a non-empty string", check=lambda s: s.strip() != "")
        description = top.get("description", "str", "")
        source = top.get("source", "str", "")

        mill = top.sub("mill")
        D = mill.get("inside_diameter_m", "float", check=lambda v: 0 < v <= MAX_INSIDE_DIAMETER_M,
                     allowed=f"must be in (0, {MAX_INSIDE_DIAMETER_M:g}] m")
        Ls = mill.get("slice_length_m", "float", check=lambda v: 0 < v <= 5 * MAX_INSIDE_DIAMETER_M,
                      allowed=f"must be in (0, {5 * MAX_INSIDE_DIAMETER_M:g}] m")
        Lf = mill.get("full_length_m", "float", check=lambda v: Ls <= v <= 5 * MAX_INSIDE_DIAMETER_M,
                      allowed=f"must be in [slice_length_m = {Ls:g}, {5 * MAX_INSIDE_DIAMETER_M:g}] m")
        mill_type = mill.get("type", "str", "tumbling", check=lambda v: v in MILL_TYPES,
                             allowed=f"must be one of {list(MILL_TYPES)} (a tumbling drum about a horizontal axis, or "
                                     "a vertical stirred mill: a standing chamber, gravity along the axis, its screw a "
                                     "[[mesh]] with motion = \"drum\")")
        end_mat = mill.get("end_wall_material", "str", None)
        end_walls = mill.get("end_walls", "str", "periodic", check=lambda v: v in END_WALLS,
                             allowed=f"must be one of {list(END_WALLS)} (periodic slice, built-in flat ends "
                                     "turning with the drum, or ends given as [[mesh]] walls)")
        mill.finish()
        R = 0.5 * D
        if mill_type == "vertical" and end_walls == "periodic":
            raise InputError("mill.end_walls", end_walls,
                             'a vertical mill stands on its bottom: "flat" or "mesh" (its chamber is closed)')

        speed = top.sub("speed")
        _exactly_one(speed, "fraction_critical", "rpm")
        if mill_type == "vertical" and speed.has("fraction_critical"):
            raise InputError("speed.fraction_critical", speed.data["fraction_critical"],
                             "a vertical mill has no critical speed: give the screw's rpm")
        wc = math.sqrt(GRAVITY_M_S2 / R)
        if speed.has("fraction_critical"):
            w = wc * speed.get("fraction_critical", "float", check=lambda v: 0 < v <= 2.0,
                               allowed="must be in (0, 2]")
        else:
            w = speed.get("rpm", "float", check=pos, allowed="must be > 0") * 2 * math.pi / 60
            if w > 2.0 * wc and mill_type == "tumbling":
                raise InputError("speed.rpm", w * 60 / (2 * math.pi),
                                 f"must be <= 2 x critical ({2 * wc * 60 / (2 * math.pi):.3f} rpm)")
        rated = None
        if speed.has("rated_rpm"):
            if mill_type != "vertical":
                raise InputError("speed.rated_rpm", speed.data["rated_rpm"],
                                 "is a vertical mill's (its agitator's rated speed); a tumbling mill's speeds are "
                                 "fractions of its critical speed")
            rated = speed.get("rated_rpm", "float", check=pos, allowed="must be > 0") * 2 * math.pi / 60
        speed.finish()

        # materials first: other tables refer to them by name
        mats_t = top.sub("materials")
        materials = {}
        for mname in mats_t.data:
            mt = mats_t.sub(mname)
            materials[mname] = Material(
                mname,
                mt.get("density_kg_m3", "float", check=lambda v: 1 <= v <= 1e5, allowed="must be in [1, 1e5] kg/m^3"),
                mt.get("youngs_modulus_Pa", "float", check=lambda v: 1e3 <= v <= 1e13, allowed="must be in [1e3, 1e13] Pa"),
                mt.get("poisson_ratio", "float", check=lambda v: -1 < v < 0.5, allowed="must be in (-1, 0.5)"),
            )
            mt.finish()
        mats_t.used.update(mats_t.data)
        mats_t.finish()
        if not materials:
            raise InputError("materials", {}, "needs at least one material")
        is_mat = lambda v: v in materials
        mat_allowed = f"must be one of {sorted(materials)}"

        liner = top.sub("liner")
        liner_mat = liner.get("material", "str", check=is_mat, allowed=mat_allowed)
        nshell = liner.get("shell_segments", "int", 360, check=lambda v: 24 <= v <= MAX_SHELL_SEGMENTS,
                           allowed=f"must be an integer in [24, {MAX_SHELL_SEGMENTS}]")
        liner_walls = liner.get("walls", "str", "polyline", check=lambda v: v in ("polyline", "mesh"),
                                allowed='must be "polyline" (the 2D liner contact) or "mesh" (the same liner as a '
                                        'triangle mesh, for comparison and export)')
        backing = liner.get("backing_radius_m", "float", None, check=lambda v: R < v <= 2 * R,
                            allowed=f"must be in (R, 2 R] with R the inside radius {R:g} m (the back of the worn liner plate)")
        lifters = None
        if liner.has("lifters") == liner.has("profile_csv"):
            raise InputError("liner", "both" if liner.has("lifters") else "neither",
                             "give exactly one of [liner.lifters] / liner.profile_csv")
        if liner.has("lifters"):
            lt = liner.sub("lifters")
            count = lt.get("count", "int", check=lambda v: 0 <= v <= 1000, allowed="must be an integer in [0, 1000]")
            h = lt.get("height_m", "float", check=lambda v: 0 <= v < 0.5 * R,
                       allowed=f"must be in [0, {0.5 * R:g}) m (half the drum radius)")
            b = lt.get("base_width_m", "float", 0.0 if count == 0 else _REQUIRED,
                       check=lambda v: 0 <= v < R, allowed=f"must be in [0, {R:g}) m")
            if count > 0 and b <= 0:
                raise InputError("liner.lifters.base_width_m", b, "must be > 0 when count > 0")
            if count > 0:
                _exactly_one(lt, "top_width_m", "face_angle_deg")
            if lt.has("face_angle_deg"):
                fa = lt.get("face_angle_deg", "float", check=lambda v: 0 <= v < 60, allowed="must be in [0, 60) deg")
                top_w = lifter_top_width_m(R, b, h, fa)
                if top_w <= 0:
                    raise InputError("liner.lifters.face_angle_deg", fa,
                                     f"makes the lifter top width {top_w:.4g} m; must leave a top width > 0")
            else:
                top_w = lt.get("top_width_m", "float", b, check=lambda v: 0 < v <= b if count else v >= 0,
                               allowed=f"must be in (0, base_width_m = {b:g}] m")
            first = lt.get("first_angle_deg", "float", 0.0, check=lambda v: -360 <= v <= 360,
                           allowed="must be in [-360, 360] deg")
            lt.finish()
            if count > 0 and count * 2 * math.asin(min(1.0, 0.5 * b / R)) >= 2 * math.pi * 0.95:
                raise InputError("liner.lifters.count", count, "lifter bases overlap around the shell")
            lifters = Lifters(count, h, b, top_w, first)
            profile = lifter_profile(R, count, h, b, top_w, first, nshell)
        else:
            csv = liner.get("profile_csv", "str")
            profile = _read_profile_csv(base_dir / csv, "liner.profile_csv", R)
        liner.finish()

        contact = top.sub("contact")
        law = contact.get("law", "str", "hertz_mindlin", check=lambda v: v in ("hertz_mindlin", "linear"),
                          allowed='must be "hertz_mindlin" or "linear"')
        kn = kt_ratio = None
        if law == "linear":
            kn = contact.get("normal_stiffness_N_m", "float", check=lambda v: 0 < v <= 1e12,
                             allowed="must be in (0, 1e12] N/m")
            kt_ratio = contact.get("tangential_stiffness_ratio", "float", 2.0 / 7.0,
                                   check=lambda v: 0 <= v <= 1, allowed="must be in [0, 1]")
        pairs = {}
        for k, pt_raw in enumerate(contact.get("pair", "list", [])):
            pt = TomlTable(pt_raw, f"contact.pair[{k}]")
            ms = pt.get("materials", "list", check=lambda v: len(v) == 2 and all(isinstance(x, str) and x in materials for x in v),
                        allowed=f"must be two names from {sorted(materials)}")
            key = tuple(sorted(ms))
            if key in pairs:
                raise InputError(pt.name("materials"), ms, "this pair is given twice")
            pairs[key] = PairContact(
                key,
                pt.get("restitution", "float", check=lambda v: 0 < v <= 1, allowed="must be in (0, 1]"),
                pt.get("sliding_friction", "float", check=lambda v: v >= 0, allowed="must be >= 0"),
                pt.get("rolling_friction", "float", 0.0, check=lambda v: v >= 0, allowed="must be >= 0"),
            )
            pt.finish()
        contact.finish()

        charge = []
        ch_list = top.get("charge", "list", allowed="at least one [[charge]] table")
        if not ch_list:
            raise InputError("charge", [], "needs at least one [[charge]] table")
        names = set()
        for k, ct_raw in enumerate(ch_list):
            ct = TomlTable(ct_raw, f"charge[{k}]")
            cname = ct.get("name", "str", check=lambda v: v not in names, allowed="must be unique")
            names.add(cname)
            kind = ct.get("kind", "str", check=lambda v: v in ("ball", "rock"), allowed='must be "ball" or "rock"')
            cmat = ct.get("material", "str", check=is_mat, allowed=mat_allowed)
            if ct.has("diameter_m"):
                if ct.has("diameter_min_m") or ct.has("diameter_max_m"):
                    raise InputError(ct.name("diameter_m"), ct.data["diameter_m"],
                                     "give either diameter_m or diameter_min_m and diameter_max_m")
                dmin = dmax = ct.get("diameter_m", "float", check=pos, allowed="must be > 0")
            else:
                dmin = ct.get("diameter_min_m", "float", check=pos, allowed="must be > 0 (or give diameter_m)")
                dmax = ct.get("diameter_max_m", "float", check=lambda v: v >= dmin,
                              allowed=f"must be >= diameter_min_m ({dmin:g})")
            if dmax >= 0.5 * (R - (lifters.height_m if lifters else 0.0)):
                raise InputError(ct.name("diameter_m" if dmin == dmax else "diameter_max_m"), dmax,
                                 "must be smaller than half the free radius of the drum")
            _exactly_one(ct, "count", "filling_fraction")
            fill = None
            brk = ct.get("breakage_energy_J_kg", "float", None, check=pos, allowed="must be > 0 [J/kg]")
            sc = SizeClass(cname, kind, cmat, dmin, dmax, 0, breakage_energy_J_kg=brk)
            if ct.has("count"):
                count = ct.get("count", "int", check=lambda v: 1 <= v <= MAX_PARTICLES,
                               allowed=f"must be an integer in [1, {MAX_PARTICLES}]")
            else:
                fill = ct.get("filling_fraction", "float", check=lambda v: 0 < v < 1, allowed="must be in (0, 1)")
                n = particles_for_filling(fill, R, Ls, sc.mean_volume_m3())
                if not n <= MAX_PARTICLES:
                    raise InputError(ct.name("filling_fraction"), fill,
                                     f"makes {n:.3g} particles of this class; at most {MAX_PARTICLES} are run "
                                     "(larger particles, a shorter slice or coarse graining)")
                count = max(1, int(round(n)))
            ct.finish()
            charge.append(replace(sc, count=count, filling_fraction=fill))
        # every pair of materials that can meet needs contact parameters
        used_mats = sorted({c.material for c in charge})
        for i, a in enumerate(used_mats):
            for b in used_mats[i:] + [liner_mat]:
                if tuple(sorted((a, b))) not in pairs:
                    raise InputError("contact.pair", [a, b], "is missing: every pair of materials that can meet needs one")

        meshes = _read_meshes(top, base_dir, materials, mat_allowed)
        for m in meshes:
            for a in used_mats:
                if tuple(sorted((a, m.material))) not in pairs:
                    raise InputError("contact.pair", [a, m.material],
                                     f"is missing: mesh {m.name!r} is of {m.material!r}, which the charge meets")
        if end_mat is not None:
            if end_mat not in materials:
                raise InputError("mill.end_wall_material", end_mat, mat_allowed)
            if end_walls != "flat":
                raise InputError("mill.end_wall_material", end_mat, 'only built-in ends (end_walls = "flat") take it')
            for a in used_mats:
                if tuple(sorted((a, end_mat))) not in pairs:
                    raise InputError("contact.pair", [a, end_mat], "is missing: the end walls meet the charge")
        if end_walls == "mesh" and not meshes:
            raise InputError("mill.end_walls", end_walls, "needs at least one [[mesh]] wall that closes the drum")

        nt = top.sub("numerics", None)
        numerics = Numerics() if nt is None else Numerics.from_table(nt)

        wear = WearSettings()
        wt = top.sub("wear", None)
        if wt is not None:
            default_models = ["archard"] if wt.has("archard_k_m3_per_J") else []
            models = wt.get("models", "list", default_models,
                            check=lambda v: all(m in WEAR_MODELS for m in v) and len(set(v)) == len(v),
                            allowed=f"must be a list of distinct names from {list(WEAR_MODELS)}")
            need_p = "finnie" in models or "shear_impact" in models
            if wt.has("archard_steel"):
                from .wear import LINER_STEELS, wear_factor_m3_per_J

                steel = wt.get("archard_steel", "str", check=lambda v: v in LINER_STEELS or any(
                    s.table5_name == v for s in LINER_STEELS.values()), allowed=f"must be one of {sorted(LINER_STEELS)}")
                if wt.has("archard_k_m3_per_J"):
                    raise InputError("wear.archard_steel", steel, "give either archard_steel or archard_k_m3_per_J")
                try:
                    k_default = wear_factor_m3_per_J(steel)
                except InputError as exc:
                    raise InputError("wear.archard_steel", steel, exc.allowed) from None
                models = models or ["archard"]
            else:
                k_default = _REQUIRED if "archard" in models else None
            wear = WearSettings(
                models=tuple(models),
                archard_k_m3_per_J=wt.get("archard_k_m3_per_J", "float", k_default,
                                          check=pos, allowed="must be > 0 [m^3/J] (the archard model needs it)"),
                liner_hardness_HV=wt.get("liner_hardness_HV", "float", _REQUIRED if need_p else None, check=pos,
                                         allowed="must be > 0 [HV] (finnie and shear_impact need it)"),
                finnie_c=wt.get("finnie_c", "float", 0.5, check=lambda v: 0 < v <= 1, allowed="must be in (0, 1]"),
                finnie_phi=wt.get("finnie_phi", "float", 2.0, check=pos, allowed="must be > 0"),
                finnie_force_ratio=wt.get("finnie_force_ratio", "float", 2.0, check=pos, allowed="must be > 0"),
                coarse_grain_ratio=wt.get("coarse_grain_ratio", "float", 1.0, check=lambda v: v >= 1,
                                          allowed="must be >= 1"),
            )
            wt.finish()
        stress = None
        sst = top.sub("stress", None)
        if sst is not None:
            stress = StressSettings(
                youngs_modulus_Pa=sst.get("youngs_modulus_Pa", "float", 2.0e11, check=lambda v: 1e6 <= v <= 1e13,
                                          allowed="must be in [1e6, 1e13] Pa (the liner steel's own, unsoftened)"),
                poisson_ratio=sst.get("poisson_ratio", "float", 0.3, check=lambda v: -1 < v < 0.5,
                                      allowed="must be in (-1, 0.5)"),
                fatigue_strength_Pa=sst.get("fatigue_strength_Pa", "float", None, check=lambda v: v > 0,
                                            allowed="must be > 0 [Pa] (Basquin's S_f)"),
                basquin_exponent=sst.get("basquin_exponent", "float", None, check=lambda v: -1 < v < 0,
                                         allowed="must be in (-1, 0) (Basquin's b)"),
                mesh_size_m=sst.get("mesh_size_m", "float", None, check=lambda v: v > 0, allowed="must be > 0 [m]"),
                average_radius_m=sst.get("average_radius_m", "float", None, check=lambda v: v > 0,
                                         allowed="must be > 0 [m]"),
                pitches=sst.get("pitches", "int", 3, check=lambda v: v in (1, 3, 5),
                                allowed="must be 1, 3 or 5 (the pitch read and its neighbours either side)"),
                support=sst.get("support", "str", "back_face", check=lambda v: v in ("back_face", "bolts"),
                                allowed='must be "back_face" (the plate seated on the shell) or "bolts" (held at its bolts)'),
                bolt_offsets_deg=tuple(float(v) for v in sst.get(
                    "bolt_offsets_deg", "list", [-2.0, 2.0],
                    check=lambda v: len(v) >= 1 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and -90 < x < 90 for x in v),
                    allowed="a list of angles in (-90, 90) deg from the lifter's centre")),
                bolt_width_m=sst.get("bolt_width_m", "float", 0.03, check=lambda v: v > 0, allowed="must be > 0 [m]"))
            if (stress.fatigue_strength_Pa is None) != (stress.basquin_exponent is None):
                raise InputError("stress.basquin_exponent", stress.basquin_exponent,
                                 "give both fatigue_strength_Pa and basquin_exponent, or neither")
            sst.finish()
        spectra = SpectraSettings()
        st = top.sub("spectra", None)
        if st is not None:
            spectra = SpectraSettings(
                record=st.get("record", "bool", True),
                energy_min_J=st.get("energy_min_J", "float", 1e-8, check=pos, allowed="must be > 0 [J]"),
                specific_energy_min_J_kg=st.get("specific_energy_min_J_kg", "float", 1e-5, check=pos,
                                                allowed="must be > 0 [J/kg]"),
                bins_per_decade=st.get("bins_per_decade", "int", 10, check=lambda v: 1 <= v <= 100,
                                       allowed="must be an integer in [1, 100]"),
                decades=st.get("decades", "int", 10, check=lambda v: 1 <= v <= 30, allowed="must be an integer in [1, 30]"),
            )
            st.finish()

        init = None
        it = top.sub("initial", None)
        if it is not None:
            csv = it.get("positions_csv", "str", None)
            it.get("packing", "str", "random", check=lambda v: v == "random", allowed='must be "random"')
            it.finish()
            if csv is not None:
                init = _read_positions_csv(base_dir / csv, "initial.positions_csv", profile, Ls)
                counts = {c.name: 0 for c in charge}
                for d in np.unique(init[:, 3]):
                    match = [c for c in charge if c.diameter_min_m * (1 - 1e-6) <= d <= c.diameter_max_m * (1 + 1e-6)]
                    if not match:
                        raise InputError("initial.positions_csv", f"d = {d:g} m",
                                         "every diameter in the file must fall in a [[charge]] class")
                    counts[match[0].name] += int(np.sum(init[:, 3] == d))
                charge = [replace(c, count=counts[c.name]) for c in charge]
        top.finish()


        case = cls(name=name, inside_diameter_m=D, slice_length_m=Ls, full_length_m=Lf, speed_rad_s=w,
                   profile=profile, liner_material=liner_mat, charge=charge, materials=materials, pairs=pairs,
                   contact_law=law, normal_stiffness_N_m=kn,
                   tangential_stiffness_ratio=kt_ratio if kt_ratio is not None else 2.0 / 7.0,
                   numerics=numerics, initial_positions=init, wear=wear, spectra=spectra, lifters=lifters, stress=stress,
                   backing_radius_m=backing, end_walls=end_walls, mill_type=mill_type, meshes=tuple(meshes),
                   liner_walls=liner_walls, end_wall_material=end_mat, rated_speed_rad_s=rated,
                   description=description,
                   source=source, case_path=case_path)
        case.check()
        return case

    def check(self) -> "MillCase":
        """Checks across fields that every run of this case must pass, before anything is allocated:
        the periodic slice against the particles, the particle count, the neighbour skin and the number
        of neighbour-search cells (limits: ``MAX_PARTICLES``, ``MAX_CELLS``). Raises InputError."""
        Ls = self.slice_length_m
        if not (math.isfinite(Ls) and 0 < Ls <= self.full_length_m):
            raise InputError("mill.slice_length_m", Ls, f"must be in (0, full_length_m = {self.full_length_m:g}] m")
        span = max(c.diameter_max_m for c in self.charge)
        dmin = min(c.diameter_min_m for c in self.charge)
        if self.periodic and Ls < 2.5 * span:
            raise InputError("mill.slice_length_m", Ls,
                             f"must be at least 2.5 x the largest particle diameter ({2.5 * span:g} m) for the periodic slice")
        n = self.n_particles
        if n > MAX_PARTICLES:
            raise InputError("charge", f"{n} particles",
                             f"at most {MAX_PARTICLES} particles are run (larger particles, a shorter slice or coarse graining)")
        skin = self.numerics.neighbour_skin_m
        if skin is not None and skin > 2.0 * span:
            raise InputError("numerics.neighbour_skin_m", skin,
                             f"must be <= 2 x the largest particle diameter ({2.0 * span:g} m), or \"auto\" "
                             f"(0.2 x the smallest, {0.2 * dmin:g} m)")
        cell = span + (skin if skin is not None else 0.2 * dmin)
        rmax = float(np.hypot(self.profile.nodes_m[:, 0], self.profile.nodes_m[:, 1]).max())
        ncell = max(1, int(2.0 * (rmax + span) / cell)) ** 2 * max(1, int(Ls / cell))
        if ncell > MAX_CELLS:
            raise InputError("charge", f"smallest diameter {dmin:g} m",
                             f"makes {ncell:.3g} neighbour-search cells in a {2 * rmax:g} m drum; at most {MAX_CELLS:.3g} "
                             "(particles of at least ~1/300 of the drum diameter)")
        return self


def _read_meshes(top, base_dir: Path, materials: dict, mat_allowed: str) -> list:
    """The ``[[mesh]]`` walls: a file (STL or OBJ, relative to the case: units, closed (checked watertight),
    offset_m) or a built-in shape (``shape = "screw"``, :func:`dem.mesh.screw`, with its ``[mesh.screw]``
    sizes); each with a material and a motion (fixed, drum, rotating with axis, centre_m and rpm)."""
    from .mesh import MOTIONS, UNITS_M, load_mesh, screw

    out = []
    names = set()
    for k, raw in enumerate(top.get("mesh", "list", [])):
        t = TomlTable(raw, f"mesh[{k}]")
        mname = t.get("name", "str", check=lambda v: v.strip() != "" and v not in names,
                      allowed="a non-empty name, unique among the meshes")
        names.add(mname)
        shape = t.get("shape", "str", "file", check=lambda v: v in ("file", "screw"),
                      allowed='must be "file" (an STL or OBJ file) or "screw" (a built-in vertical-mill agitator)')
        mat = t.get("material", "str", check=lambda v: v in materials, allowed=mat_allowed)
        motion = t.get("motion", "str", "fixed", check=lambda v: v in MOTIONS, allowed=f"must be one of {list(MOTIONS)}")
        vec3 = lambda v: (isinstance(v, list) and len(v) == 3 and all(_is_number(x) and math.isfinite(x) for x in v))
        axis = t.get("axis", "list", [0.0, 0.0, 1.0], check=lambda v: vec3(v) and any(x != 0 for x in v),
                     allowed="three numbers, not all zero")
        centre = t.get("centre_m", "list", [0.0, 0.0, 0.0], check=vec3, allowed="three numbers [m]")
        rpm = t.get("rpm", "float", 0.0 if motion != "rotating" else _REQUIRED,
                    check=lambda v: math.isfinite(v) and abs(v) <= 1e4, allowed="must be in [-1e4, 1e4] rev/min")
        if motion != "rotating" and t.has("rpm"):
            raise InputError(t.name("rpm"), rpm, 'only a mesh with motion = "rotating" has its own speed')
        if shape == "screw":
            st = t.sub("screw")
            num = lambda key, default=_REQUIRED: st.get(key, "float", default, check=lambda v: v > 0, allowed="must be > 0")
            parts = screw(mname, mat, outer_diameter_m=num("outer_diameter_m"), shaft_diameter_m=num("shaft_diameter_m"),
                          pitch_m=num("pitch_m"), turns=num("turns"), flight_thickness_m=num("flight_thickness_m"),
                          bottom_m=st.get("bottom_m", "float", check=lambda v: v >= 0, allowed="must be >= 0 [m]"),
                          motion=motion)
            st.finish()
            t.finish()
            out += parts
            continue
        f = t.get("file", "str", allowed="an STL or OBJ file, relative to the case file")
        units = t.get("units", "str", check=lambda v: v in UNITS_M, allowed=f"must be one of {list(UNITS_M)}")
        closed = t.get("closed", "bool", False)
        offset = t.get("offset_m", "list", [0.0, 0.0, 0.0], check=vec3, allowed="three numbers [m]")
        t.finish()
        out.append(load_mesh(base_dir / f, name=mname, material=mat, units=units, motion=motion,
                             axis=tuple(map(float, axis)), centre_m=tuple(map(float, centre)), rpm=rpm,
                             closed=closed, offset_m=tuple(map(float, offset)), field_name=t.name("file")))
    return out


def _read_profile_csv(path, fieldname, radius_m):
    from milltwin.millbase.inputs import read_csv

    df = read_csv(path, fieldname, numeric=("x_m", "y_m", "region", "lifter"))
    if not {"x_m", "y_m"} <= set(df.columns):
        raise InputError(fieldname, str(path), "needs columns x_m, y_m")
    nodes = df[["x_m", "y_m"]].to_numpy(np.float64)
    if not np.all(np.isfinite(nodes)):
        raise InputError(fieldname, str(path), "has non-finite coordinates")
    if len(nodes) > 1 and np.allclose(nodes[0], nodes[-1]):
        nodes = nodes[:-1]
        df = df.iloc[:-1]
    why = polyline_problems(nodes)
    if why:
        raise InputError(fieldname, str(path), f"is not a valid liner polyline: it {why}")
    rmax = np.hypot(nodes[:, 0], nodes[:, 1]).max()
    if rmax > radius_m * (1 + 1e-6):
        raise InputError(fieldname, str(path),
                         f"reaches radius {rmax:g} m, beyond the inside radius {radius_m:g} m of mill.inside_diameter_m")
    if {"region", "lifter"} <= set(df.columns):
        for col, lo, hi in (("region", 0, len(REGION_NAMES) - 1), ("lifter", -1, 100000)):
            v = df[col].to_numpy(float)
            if np.any((v != np.round(v)) | (v < lo) | (v > hi)):
                raise InputError(f"{fieldname}[{col}]", float(v[(v != np.round(v)) | (v < lo) | (v > hi)][0]),
                                 f"must be integers in [{lo}, {hi}]")
        region = df["region"].to_numpy(np.int8)
        lifter = df["lifter"].to_numpy(np.int32)
    else:
        region, lifter = classify_regions(nodes)
    return LinerProfile(np.ascontiguousarray(nodes), region, lifter)


def _read_positions_csv(path, fieldname, profile: LinerProfile, slice_length_m):
    from milltwin.millbase.inputs import read_csv

    df = read_csv(path, fieldname, numeric=("x", "y", "z", "d"))
    if len(df) == 0:
        raise InputError(fieldname, str(path), "has no rows: one row per particle (x, y, z, d)")
    if len(df) > MAX_PARTICLES:
        raise InputError(fieldname, f"{len(df)} rows", f"at most {MAX_PARTICLES} particles are run")
    if not {"x", "y", "z", "d"} <= set(df.columns):
        raise InputError(fieldname, str(path), "needs columns x, y, z, d (metres)")
    a = df[["x", "y", "z", "d"]].to_numpy(np.float64)
    if not np.all(np.isfinite(a)) or np.any(a[:, 3] <= 0):
        raise InputError(fieldname, str(path), "has non-finite coordinates or diameters <= 0")
    if np.any(a[:, 2] < 0) or np.any(a[:, 2] >= slice_length_m):
        raise InputError(fieldname, str(path), f"has z outside [0, slice_length_m = {slice_length_m:g})")
    r = np.hypot(a[:, 0], a[:, 1]) + 0.5 * a[:, 3]
    if np.any(r > profile.max_radius_m() * (1 + 1e-9)):
        raise InputError(fieldname, str(path), "has particles outside the drum")
    # overlapping start positions would make the first step explode (periodic along z)
    from scipy.spatial import cKDTree

    R = float(profile.max_radius_m())
    box = 4.0 * R + 4.0
    pts = np.column_stack((a[:, 0] + 2 * R + 2, a[:, 1] + 2 * R + 2, np.mod(a[:, 2], slice_length_m)))
    pairs = cKDTree(pts, boxsize=[box, box, slice_length_m]).query_pairs(float(a[:, 3].max()), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        d = pts[i] - pts[j]
        d[:, 2] -= slice_length_m * np.round(d[:, 2] / slice_length_m)
        gap = np.linalg.norm(d, axis=1) - 0.5 * (a[i, 3] + a[j, 3])
        bad = gap < -0.01 * np.minimum(a[i, 3], a[j, 3])
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(fieldname, str(path),
                             f"rows {int(i[k]) + 1} and {int(j[k]) + 1} overlap by {-gap[k]:.3g} m; start positions may "
                             "overlap by at most 1 % of the smaller diameter")
    return np.ascontiguousarray(a)
