"""Surrogate tables: DEM outputs on a grid of (speed, filling, liner state), evaluated smoothly.

A :class:`SurrogateTable` holds, for each output (net power, torque, wear rate per region, useful grinding
power, toe and shoulder angles, ...), its values and 1-sigma errors on a tensor grid, the axes with
units, and the provenance of the DEM runs that made it. It evaluates through a tensor-product B-spline,
the *same* spline in numpy (a numba kernel, vectorised) and in CasADi (``casadi.Function.bspline``), so the
two agree to rounding everywhere, not only at the nodes, and IPOPT sees continuous first and second
derivatives.

Two spline constructions (``method``):

* ``"cubic"`` (default): per axis the not-a-knot interpolating spline of degree min(3, n - 1)
  (de Boor, *A Practical Guide to Splines*, 2001, ch. XIII); C2, exact at the nodes, may overshoot
  where the data bend sharply.
* ``"pchip"`` (shape-preserving): per axis the monotone piecewise-cubic Hermite interpolant of Fritsch &
  Carlson (SIAM J. Numer. Anal. 17, 1980) with slopes from :class:`scipy.interpolate.PchipInterpolator`,
  combined as a tensor Hermite interpolant with zero cross derivatives and written exactly as a B-spline
  with double interior knots; C1, exact at the nodes, no new extrema along grid lines where the data are
  monotone.

A :class:`SurrogateTable` itself is a generic container; a *mill* table, the one the controller and the
twin read, is written by :func:`mill_table` (or :func:`mill_table_from_function`), which accepts only the
axes, outputs and mill facts declared in :mod:`millbase.table_schema`, takes their units from there and
checks the mill facts. Axes (:data:`STANDARD_AXES`): ``speed_fraction_critical`` [-] = mill speed /
sqrt(g / R); ``filling_fraction`` [-] = charge bed volume (voids included) / mill internal volume;
``liner_state`` w [-] = fraction of the wearable liner volume lost (0 new). Outputs are for the *full mill
length*, SI.

Queries outside the axes raise :class:`millbase.errors.InputError` unless ``extrapolation="clamp"`` is asked
for explicitly; the CasADi functions clamp (an NLP needs a function defined everywhere; the controller
bounds its decision variables inside the axes).

The file format (``.npz``, no pickles) carries a JSON header with format version, units, meta and
provenance, and a SHA-256 checksum over header and arrays verified on load; it is written atomically.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError
from milltwin.millbase.table_schema import STANDARD_AXES  # noqa: F401  (the axes of a mill table)

FORMAT = "milltwin-surrogate/1"
AXIS_UNITS = {k: q.unit for k, q in schema.AXES.items()}
METHODS = ("cubic", "pchip")
EXTRAPOLATION = ("raise", "clamp")

# numba's threading layer is chosen once per process, by the first parallel kernel that runs: this
# module's evaluation kernel can run before the engine's kernels load, so it asks for the engine's order
# (OpenMP first; the reasons are in dem._kernels). A layer the user chose (NUMBA_THREADING_LAYER) is kept.
if "NUMBA_THREADING_LAYER" not in os.environ:
    nb.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


# ----------------------------------------------------------------------------------------- spline maths
def _cubic_axis(x, c, axis):
    """Not-a-knot interpolating spline along ``axis`` of ``c``: (knots, coefficients, degree)."""
    from scipy.interpolate import make_interp_spline

    k = min(3, len(x) - 1)
    sp = make_interp_spline(x, np.moveaxis(c, axis, 0), k=k, axis=0)
    return sp.t, np.moveaxis(sp.c, 0, axis), k


def _hermite_maps(x):
    """Knots and the maps (values -> coefficients, slopes -> coefficients) of the C1 cubic Hermite
    interpolant on nodes ``x`` as a B-spline with double interior knots.

    On [x_i, x_i+1] of width h_i the Bezier points are y_i, y_i + h_i d_i / 3, y_i+1 - h_i d_i+1 / 3,
    y_i+1; with interior knots of multiplicity two the B-spline coefficients are the two inner Bezier
    points of every interval plus the two end values (2 n coefficients for n nodes).
    """
    n = len(x)
    h = np.diff(x)
    t = np.concatenate(([x[0]] * 4, np.repeat(x[1:-1], 2), [x[-1]] * 4))
    mv = np.zeros((2 * n, n))
    ms = np.zeros((2 * n, n))
    mv[0, 0] = 1.0
    mv[-1, -1] = 1.0
    for i in range(n - 1):
        mv[1 + 2 * i, i] = 1.0
        ms[1 + 2 * i, i] = h[i] / 3.0
        mv[2 + 2 * i, i + 1] = 1.0
        ms[2 + 2 * i, i + 1] = -h[i] / 3.0
    return t, mv, ms


def _mode(T, M, axis):
    """Mode-``axis`` product: contract axis ``axis`` of T with the columns of M."""
    return np.moveaxis(np.tensordot(M, T, axes=(1, axis)), 0, axis)


def spline_coefficients(axes: list[np.ndarray], values: np.ndarray, method: str = "cubic"):
    """Knots (one array per axis), coefficient tensor and degrees of the tensor B-spline through
    ``values`` (shape = grid) on the nodes ``axes``."""
    if method not in METHODS:
        raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
    values = np.asarray(values, np.float64)
    if method == "cubic":
        c = values
        knots, degrees = [], []
        for a, x in enumerate(axes):
            t, c, k = _cubic_axis(x, c, a)
            knots.append(t)
            degrees.append(k)
        return knots, c, degrees
    from scipy.interpolate import PchipInterpolator

    knots, degrees, maps, slopes = [], [], [], []
    for a, x in enumerate(axes):
        if len(x) == 2:                       # two nodes: linear, the B-spline coefficients are the values
            knots.append(np.array([x[0], x[0], x[1], x[1]]))
            degrees.append(1)
            maps.append((np.eye(2), np.zeros((2, 2))))
            slopes.append(np.zeros_like(values))
            continue
        t, mv, ms = _hermite_maps(x)
        knots.append(t)
        degrees.append(3)
        maps.append((mv, ms))
        d = PchipInterpolator(x, np.moveaxis(values, a, 0), axis=0).derivative()(x)
        slopes.append(np.moveaxis(d, 0, a))
    c = values
    for a in range(len(axes)):
        c = _mode(c, maps[a][0], a)
    for a in range(len(axes)):               # zero cross derivatives: one slope term per axis
        term = slopes[a]
        for b in range(len(axes)):
            term = _mode(term, maps[b][1] if b == a else maps[b][0], b)
        c = c + term
    return knots, c, degrees


@nb.njit(cache=True)
def _eval_bspline_range(knots, nknots, degrees, coef, terms_idx, terms_off, pts, out, p0, p1):
    """Tensor B-spline at points ``pts[p0:p1]`` (rows of (m, d)) into ``out[p0:p1]``. ``knots`` (d, max
    knots) padded, ``nknots`` per axis; ``coef`` flat; the product over axes of the k_a + 1 non-zero basis
    functions is summed over the precomputed multi-index table ``terms_idx`` (n_terms, d) with flat offsets
    ``terms_off`` (n_terms). Basis values by the Cox-de Boor recursion (de Boor 2001, ch. X)."""
    d = pts.shape[1]
    kmax = 0
    for a in range(d):
        kmax = max(kmax, degrees[a])
    n_terms = terms_idx.shape[0]
    bas = np.zeros((d, kmax + 1))
    left = np.empty(kmax + 1)
    right = np.empty(kmax + 1)
    for p in range(p0, p1):
        base = 0
        for a in range(d):
            k = degrees[a]
            ncoef = nknots[a] - k - 1
            x = pts[p, a]
            # knot span: t[span] <= x < t[span + 1], the last span closed at the right end
            if x >= knots[a, ncoef]:
                span = ncoef - 1
            else:
                lo = k
                hi = ncoef
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if knots[a, mid] <= x:
                        lo = mid
                    else:
                        hi = mid
                span = lo
            bas[a, 0] = 1.0
            for j in range(1, k + 1):
                left[j] = x - knots[a, span + 1 - j]
                right[j] = knots[a, span + j] - x
                saved = 0.0
                for r in range(j):
                    den = right[r + 1] + left[j - r]
                    temp = bas[a, r] / den if den != 0.0 else 0.0
                    bas[a, r] = saved + right[r + 1] * temp
                    saved = left[j - r] * temp
                bas[a, j] = saved
            base += (span - k) * terms_off[n_terms + a]
        total = 0.0
        if d == 3:                        # the standard (speed, filling, liner) table: nested sums
            s0 = terms_off[n_terms]
            s1 = terms_off[n_terms + 1]
            s2 = terms_off[n_terms + 2]
            for i in range(degrees[0] + 1):
                acc1 = 0.0
                for j in range(degrees[1] + 1):
                    acc2 = 0.0
                    off = base + i * s0 + j * s1
                    for k in range(degrees[2] + 1):
                        acc2 += bas[2, k] * coef[off + k * s2]
                    acc1 += bas[1, j] * acc2
                total += bas[0, i] * acc1
        else:
            for q in range(n_terms):
                w = 1.0
                for a in range(d):
                    w *= bas[a, terms_idx[q, a]]
                total += w * coef[base + terms_off[q]]
        out[p] = total


_CHUNK = 4096


@nb.njit(cache=True, parallel=True)
def _eval_bspline(knots, nknots, degrees, coef, terms_idx, terms_off, pts, out):
    """:func:`_eval_bspline_range` over all points, in chunks of ``_CHUNK`` across threads."""
    m = pts.shape[0]
    n_chunks = (m + _CHUNK - 1) // _CHUNK
    for ch in nb.prange(n_chunks):
        _eval_bspline_range(knots, nknots, degrees, coef, terms_idx, terms_off, pts, out, ch * _CHUNK,
                            min(m, (ch + 1) * _CHUNK))


@dataclass
class _Spline:
    knots: list
    coef: np.ndarray
    degrees: list

    def __post_init__(self):
        d = len(self.knots)
        self._nknots = np.array([len(t) for t in self.knots], np.int64)
        self._knots = np.zeros((d, self._nknots.max()))
        for a, t in enumerate(self.knots):
            self._knots[a, :len(t)] = t
        self._deg = np.array(self.degrees, np.int64)
        c = np.ascontiguousarray(self.coef, np.float64)
        self._flat_coef = c.ravel()
        strides = np.array([s // 8 for s in c.strides], np.int64)
        idx = np.array(list(np.ndindex(*[k + 1 for k in self.degrees])), np.int64).reshape(-1, d)
        # flat offsets of every term, then the strides themselves (for the first index of each point)
        self._terms_idx = idx
        self._terms_off = np.concatenate((idx @ strides, strides)).astype(np.int64)

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        pts = np.ascontiguousarray(pts, np.float64)
        out = np.empty(pts.shape[0])
        args = (self._knots, self._nknots, self._deg, self._flat_coef, self._terms_idx, self._terms_off, pts, out)
        if pts.shape[0] <= _CHUNK:        # one chunk: no threads (waking the pool costs ms on a busy machine)
            _eval_bspline_range(*args, 0, pts.shape[0])
        else:
            _eval_bspline(*args)
        return out

    def casadi(self, name):
        import casadi as ca

        return ca.Function.bspline(name, [list(map(float, t)) for t in self.knots],
                                   list(map(float, self.coef.ravel(order="F"))), list(self.degrees), 1)


# ----------------------------------------------------------------------------------------- the table
@dataclass
class SurrogateTable:
    """Outputs of a DEM sweep on a tensor grid, with errors, units, meta and provenance.

    axes : name -> strictly increasing nodes (at least two per axis), in grid order.
    values, errors : output name -> array of the grid's shape (errors: 1-sigma, same units; may be 0).
    units : output and axis name -> unit string.
    meta : mill facts the controller and twin need (diameter, length, critical speed, liner masses, ...).
    provenance : how the table was made (case hash, engine version, numerics, seeds, date, points).
    method : "cubic" or "pchip" (see the module docstring).
    """
    axes: dict
    values: dict
    errors: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    method: str = "cubic"

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError("method", self.method, f"must be one of {', '.join(METHODS)}")
        self.axes = {str(k): np.asarray(v, np.float64) for k, v in self.axes.items()}
        if not self.axes:
            raise InputError("axes", {}, "a table needs at least one axis")
        for name, x in self.axes.items():
            if x.ndim != 1 or len(x) < 2 or not np.all(np.isfinite(x)) or not np.all(np.diff(x) > 0):
                raise InputError(f"axes.{name}", x.tolist(), "must be at least two finite, strictly increasing nodes")
        shape = self.shape
        self.values = {str(k): np.asarray(v, np.float64) for k, v in self.values.items()}
        self.errors = {str(k): np.asarray(v, np.float64) for k, v in self.errors.items()}
        for kind, d in (("values", self.values), ("errors", self.errors)):
            for name, v in d.items():
                if v.shape != shape:
                    raise InputError(f"{kind}.{name}", list(v.shape), f"must have the grid's shape {list(shape)}")
                if not np.all(np.isfinite(v)):
                    raise InputError(f"{kind}.{name}", "non-finite entries", "every table entry must be finite")
        for name in self.errors:
            if name not in self.values:
                raise InputError(f"errors.{name}", name, "has no values")
        self._splines: dict = {}
        self._casadi: dict = {}

    # ---------------------------------------------------------------------- shape and lookup
    @property
    def axis_names(self) -> tuple:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(len(x) for x in self.axes.values())

    @property
    def outputs(self) -> tuple:
        return tuple(self.values)

    def spline(self, name, kind="values"):
        """The tensor B-spline of output ``name`` (``kind`` "values" or "errors"), built once and cached."""
        key = (name, kind)
        if key not in self._splines:
            data = self.values if kind == "values" else self.errors
            if name not in data:
                raise InputError("output", name, f"is not in the table ({', '.join(self.outputs)})")
            self._splines[key] = _Spline(*spline_coefficients(list(self.axes.values()), data[name], self.method))
        return self._splines[key]

    def _points(self, coords, extrapolation):
        if extrapolation not in EXTRAPOLATION:
            raise InputError("extrapolation", extrapolation, "must be 'raise' or 'clamp'")
        if len(coords) != len(self.axes):
            raise InputError("coordinates", len(coords), f"give one per axis: {', '.join(self.axis_names)}")
        arrs = np.broadcast_arrays(*[np.asarray(c, np.float64) for c in coords])
        shape = arrs[0].shape
        cols = []
        for (name, x), a in zip(self.axes.items(), arrs):
            a = a.ravel()
            lo, hi = x[0], x[-1]
            tol = 1e-12 * (hi - lo)
            if not np.all(np.isfinite(a)):
                raise InputError(name, "non-finite", "coordinates must be finite")
            outside = (a < lo - tol) | (a > hi + tol)
            if np.any(outside) and extrapolation == "raise":
                bad = float(a[outside][0])
                raise InputError(name, bad, f"is outside the table's axis [{lo:g}, {hi:g}]"
                                            " (pass extrapolation='clamp' to clamp explicitly)")
            cols.append(np.clip(a, lo, hi))
        return np.column_stack(cols), shape

    def evaluate(self, name, *coords, extrapolation: str = "raise") -> np.ndarray:
        """Output ``name`` at the points (one coordinate per axis, broadcast; numpy, vectorised)."""
        pts, shape = self._points(coords, extrapolation)
        return self.spline(name)(pts).reshape(shape)

    def error(self, name, *coords, extrapolation: str = "raise") -> np.ndarray:
        """The table's own 1-sigma error of ``name`` at the points (multilinear between the nodes, >= 0)."""
        from scipy.interpolate import RegularGridInterpolator

        pts, shape = self._points(coords, extrapolation)
        if name not in self.values:
            raise InputError("output", name, f"is not in the table ({', '.join(self.outputs)})")
        key = (name, "error")
        if key not in self._splines:
            err = self.errors.get(name, np.zeros(self.shape))
            self._splines[key] = RegularGridInterpolator(tuple(self.axes.values()), err, method="linear")
        return self._splines[key](pts).reshape(shape)

    def casadi(self, name, method: str | None = None):
        """casadi.Function ``name(axis_1, ..., axis_d) -> value``: the same B-spline as :meth:`evaluate`,
        inputs clamped into the axis box (explicit: an NLP needs a function defined everywhere)."""
        import casadi as ca

        if method not in (None, "bspline"):
            raise InputError("method", method, "CasADi evaluation is 'bspline' (the table's own spline)")
        if name not in self._casadi:
            f = self.spline(name).casadi(f"{name}_bspline")
            args = [ca.MX.sym(a) for a in self.axis_names]
            clamped = ca.vertcat(*[ca.fmin(ca.fmax(s, float(x[0])), float(x[-1]))
                                   for s, x in zip(args, self.axes.values())])
            self._casadi[name] = ca.Function(name, args, [f(clamped)], list(self.axis_names), [name])
        return self._casadi[name]

    # ---------------------------------------------------------------------- building
    @classmethod
    def from_function(cls, axes: dict, functions: dict, units: dict | None = None, meta: dict | None = None,
                      errors: dict | None = None, method: str = "cubic", provenance: dict | None = None):
        """A table of analytic functions ``f(*axis_values) -> array`` (vectorised numpy) on the grid."""
        axes = {k: np.asarray(v, np.float64) for k, v in axes.items()}
        mesh = np.meshgrid(*axes.values(), indexing="ij")
        values = {name: np.broadcast_to(np.asarray(f(*mesh), np.float64), mesh[0].shape).copy()
                  for name, f in functions.items()}
        errs = {}
        for name, e in (errors or {}).items():
            errs[name] = np.broadcast_to(np.asarray(e(*mesh) if callable(e) else e, np.float64), mesh[0].shape).copy()
        prov = {"source": "analytic functions", **(provenance or {})}
        return cls(axes, values, errs, dict(units or {}), dict(meta or {}), prov, method)

    def with_method(self, method: str) -> "SurrogateTable":
        return SurrogateTable(self.axes, self.values, self.errors, self.units, self.meta, self.provenance, method)

    # ---------------------------------------------------------------------- storage
    def _header(self) -> dict:
        return {"format": FORMAT, "axes": list(self.axis_names), "outputs": list(self.outputs),
                "errors": list(self.errors), "units": self.units, "meta": self.meta,
                "provenance": self.provenance, "method": self.method}

    def _arrays(self) -> dict:
        arrs = {f"axis/{k}": v for k, v in self.axes.items()}
        arrs.update({f"value/{k}": v for k, v in self.values.items()})
        arrs.update({f"error/{k}": v for k, v in self.errors.items()})
        return arrs

    @staticmethod
    def _checksum(header: dict, arrays: dict) -> str:
        h = hashlib.sha256(json.dumps(header, sort_keys=True, default=str).encode())
        for k in sorted(arrays):
            h.update(k.encode())
            h.update(np.ascontiguousarray(arrays[k], np.float64).tobytes())
        return h.hexdigest()

    def save(self, path) -> Path:
        """Write the table atomically (temporary file, then rename) with its checksum."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = self._header()
        arrays = self._arrays()
        header["sha256"] = self._checksum(header, arrays)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, header=np.array(json.dumps(header, default=str)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path, expect_case_hash: str | None = None) -> "SurrogateTable":
        """Read a table; refuses a damaged file, another format or (if given) another case."""
        path = Path(path)
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                arrays = {k: z[k] for k in z.files if k != "header"}
        except FileNotFoundError:
            raise InputError("table", str(path), "does not exist") from None
        except IsADirectoryError:
            raise InputError("table", str(path), "is a folder, not a table file") from None
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error, RecursionError) as exc:
            # a truncated or bit-flipped file fails here (zip directory, deflate stream or header JSON)
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError("table", str(path), f"is not a milltwin surrogate table (damaged or truncated: {why})") from None
        if not isinstance(header, dict):
            raise InputError("table", str(path), "is not a milltwin surrogate table (its header is not a JSON object)")
        fmt = header.get("format")
        if fmt != FORMAT:
            raise InputError("table", str(path), f"has format {fmt!r}; this milltwin reads {FORMAT!r} (rebuild it)")
        stored = header.pop("sha256", None)
        if stored != cls._checksum(header, arrays):
            raise InputError("table", str(path), "fails its checksum (damaged or edited); rebuild it")
        case_hash = header.get("provenance", {}).get("case_hash")
        if expect_case_hash is not None and case_hash != expect_case_hash:
            raise InputError("table", str(path), f"was built for case hash {case_hash}, not {expect_case_hash}")
        axes = {k: arrays[f"axis/{k}"] for k in header["axes"]}
        values = {k: arrays[f"value/{k}"] for k in header["outputs"]}
        errors = {k: arrays[f"error/{k}"] for k in header["errors"]}
        return cls(axes, values, errors, header["units"], header["meta"], header["provenance"], header["method"])

    def summary(self) -> str:
        lines = [f"surrogate table {self.meta.get('case_name', '?')} ({self.method}), "
                 f"{math.prod(self.shape)} points"]
        for k, x in self.axes.items():
            lines.append(f"  axis {k} [{AXIS_UNITS.get(k, self.units.get(k, '?'))}]: "
                         + ", ".join(f"{v:g}" for v in x))
        for k in self.outputs:
            v = self.values[k]
            lines.append(f"  {k} [{self.units.get(k, '?')}]: {v.min():.4g} .. {v.max():.4g}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------------------- mill tables
def mill_table(axes: dict, values: dict, errors: dict | None = None, meta: dict | None = None,
               provenance: dict | None = None, method: str = "cubic") -> SurrogateTable:
    """A mill table: every axis, output and meta name declared in :mod:`millbase.table_schema`, units
    from the schema, the standard axes and the required mill facts checked (:func:`schema.check_table`).

    Parameters
    ----------
    axes : name -> nodes, the standard axes in grid order.
    values, errors : output name -> array of the grid's shape (errors: 1-sigma, same units).
    meta : mill facts (at least :data:`millbase.table_schema.REQUIRED_META`).
    provenance : how the table was made.
    method : "cubic" or "pchip".
    """
    meta = dict(meta or {})
    errors = dict(errors or {})
    schema.check_names(axes, values, meta)
    t = SurrogateTable(axes, values, errors, schema.table_units(axes, values), meta, dict(provenance or {}), method)
    schema.check_table(t, outputs=(), field="table", label=str(meta.get("case_name", "table")))
    return t


def mill_table_from_function(axes: dict, functions: dict, meta: dict, errors: dict | None = None,
                             method: str = "cubic", provenance: dict | None = None) -> SurrogateTable:
    """A mill table of analytic functions ``f(s, J, w) -> array`` on the grid (see :func:`mill_table`;
    values as :meth:`SurrogateTable.from_function`)."""
    schema.check_names(axes, functions, meta)
    t = SurrogateTable.from_function(axes, functions, meta=meta, errors=errors, method=method, provenance=provenance)
    return mill_table(t.axes, t.values, t.errors, t.meta, t.provenance, t.method)
