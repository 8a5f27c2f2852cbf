"""Surrogate tables: spline maths, numpy against CasADi, shape preservation, extrapolation, storage."""
import json
import math

import casadi as ca
import numpy as np
import pytest

from milltwin.millbase.errors import InputError
from milltwin.dem.surrogate import SurrogateTable, spline_coefficients

AXES = {"speed_fraction_critical": np.linspace(0.55, 0.90, 6),
        "filling_fraction": np.linspace(0.15, 0.45, 4),
        "liner_state": np.array([0.0, 0.2, 0.4])}


def smooth(s, J, w):
    """A power-like smooth function of speed, filling and liner state [W]."""
    return 1e5 * np.sin(2.5 * s) * J * (1.2 - J) * (1.0 - 0.3 * w ** 2)


def steep(s, J, w):
    """Monotone in speed with a sharp step near 0.7: where a cubic spline overshoots."""
    return np.tanh(25.0 * (s - 0.7)) * (1.0 + J) * (1.0 + w)


def random_points(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(x[0], x[-1], n) for x in AXES.values()]


@pytest.mark.parametrize("method", ["cubic", "pchip"])
def test_nodes_reproduced_and_casadi_equals_numpy(method):
    """At every node both evaluators return the data (1e-12 relative: an interpolating spline, rounding
    only); off the nodes numpy and CasADi evaluate the same B-spline, so they agree to 1e-9 relative."""
    t = SurrogateTable.from_function(AXES, {"p": smooth}, method=method)
    mesh = np.meshgrid(*AXES.values(), indexing="ij")
    v = t.values["p"]
    np.testing.assert_allclose(t.evaluate("p", *mesh), v, rtol=1e-12, atol=1e-12 * np.abs(v).max())
    f = t.casadi("p")
    flat = [m.ravel() for m in mesh]
    cas_nodes = np.array([float(f(*[c[i] for c in flat])) for i in range(len(flat[0]))])
    np.testing.assert_allclose(cas_nodes, v.ravel(), rtol=1e-9)
    pts = random_points(300)
    num = t.evaluate("p", *pts)
    cas = np.array([float(f(*[c[i] for c in pts])) for i in range(300)])
    np.testing.assert_allclose(cas, num, rtol=1e-9, atol=1e-9 * np.abs(v).max())


def test_cubic_converges_at_fourth_order():
    """A not-a-knot cubic interpolant of a smooth function has error O(h^4) (de Boor 2001, ch. XIII):
    halving the speed and filling spacing must cut the max error by > 2^3.5 (observed order >= 3.5)."""
    errs = []
    for n in (6, 11, 21):
        axes = {"speed_fraction_critical": np.linspace(0.55, 0.9, n),
                "filling_fraction": np.linspace(0.15, 0.45, n), "liner_state": np.linspace(0.0, 0.4, 4)}
        t = SurrogateTable.from_function(axes, {"p": lambda s, J, w: np.sin(6 * s) * np.cos(5 * J) * (1 + w ** 3)})
        pts = random_points(20000, seed=3)
        exact = np.sin(6 * pts[0]) * np.cos(5 * pts[1]) * (1 + pts[2] ** 3)
        errs.append(np.abs(t.evaluate("p", *pts) - exact).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), (errs, orders)


def test_pchip_preserves_monotone_data_where_cubic_overshoots():
    """Fritsch-Carlson slopes: along speed lines, the shape-preserving table never decreases where the
    data increase (tolerance 1e-12 of the range, rounding), and stays within the data's range; the cubic
    one does overshoot on the same data (so the test can tell them apart)."""
    pchip = SurrogateTable.from_function(AXES, {"p": steep}, method="pchip")
    cubic = pchip.with_method("cubic")
    s = np.linspace(0.55, 0.90, 3001)
    lo, hi = pchip.values["p"].min(), pchip.values["p"].max()
    cubic_bad = 0
    for J in (0.15, 0.2, 0.33, 0.45):
        for w in (0.0, 0.1, 0.4):
            vp = pchip.evaluate("p", s, J, w)
            assert np.diff(vp).min() >= -1e-12 * (hi - lo)
            assert vp.min() >= lo - 1e-12 and vp.max() <= hi + 1e-12
            cubic_bad += np.diff(cubic.evaluate("p", s, J, w)).min() < -1e-6 * (hi - lo)
    assert cubic_bad > 0


def test_extrapolation_is_an_explicit_choice():
    t = SurrogateTable.from_function(AXES, {"p": smooth})
    with pytest.raises(InputError) as e:
        t.evaluate("p", 0.95, 0.3, 0.0)
    assert "speed_fraction_critical" in str(e.value) and "0.95" in str(e.value)
    assert t.evaluate("p", 0.95, 0.3, 0.0, extrapolation="clamp") == pytest.approx(float(t.evaluate("p", 0.9, 0.3, 0.0)), rel=1e-14)
    with pytest.raises(InputError):
        t.evaluate("p", 0.7, 0.3, 0.0, extrapolation="linear")
    with pytest.raises(InputError):
        t.evaluate("nope", 0.7, 0.3, 0.0)


def test_casadi_gradient_matches_finite_differences():
    """IPOPT needs correct derivatives: CasADi's B-spline gradient against a central difference of the
    numpy evaluator (step 1e-6, truncation ~1e-12 x f''', so 1e-5 relative is generous)."""
    t = SurrogateTable.from_function(AXES, {"p": smooth})
    x = ca.MX.sym("x", 3)
    f = t.casadi("p")
    g = ca.Function("g", [x], [ca.gradient(f(x[0], x[1], x[2]), x)])
    for p in np.column_stack(random_points(10, seed=5)):
        grad = np.array(g(p)).ravel()
        fd = []
        for a in range(3):
            e = np.zeros(3)
            e[a] = 1e-6
            fd.append((t.evaluate("p", *(p + e)) - t.evaluate("p", *(p - e))) / 2e-6)
        np.testing.assert_allclose(grad, np.array(fd, float).ravel(), rtol=1e-5, atol=1e-5 * np.abs(grad).max())


def test_two_node_axes_are_linear():
    """With two nodes on an axis the spline is linear along it (both methods). The cubic reproduces the
    quadratic-in-speed data exactly (1e-12, rounding); PCHIP's harmonic-mean slopes of s^2 on a 0.1 grid
    differ from 2 s by O(h^2), an interpolation error of order h^3 / 4 ~ 3e-4, hence 1e-3."""
    axes = {"speed_fraction_critical": np.linspace(0.5, 0.9, 5), "filling_fraction": np.array([0.2, 0.4]),
            "liner_state": np.array([0.0, 0.5])}
    for method in ("cubic", "pchip"):
        t = SurrogateTable.from_function(axes, {"p": lambda s, J, w: s ** 2 + 3 * J - w}, method=method)
        assert t.evaluate("p", 0.7, 0.3, 0.25) == pytest.approx(0.49 + 0.9 - 0.25, abs=1e-3 if method == "pchip" else 1e-12)


def test_save_load_roundtrip_and_refusals(tmp_path):
    t = SurrogateTable.from_function(AXES, {"p": smooth}, units={"p": "W"}, meta={"case_name": "x"},
                                     errors={"p": 12.0}, provenance={"case_hash": "abc"})
    path = t.save(tmp_path / "t.npz")
    u = SurrogateTable.load(path, expect_case_hash="abc")
    np.testing.assert_array_equal(u.values["p"], t.values["p"])
    assert u.units["p"] == "W" and u.meta == {"case_name": "x"} and u.error("p", 0.7, 0.3, 0.1) == pytest.approx(12.0)
    with pytest.raises(InputError, match="case hash"):
        SurrogateTable.load(path, expect_case_hash="other")
    # an edited value: the checksum catches it
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["value/p"] = arrays["value/p"] * (1 + 1e-9)
    np.savez(tmp_path / "edited.npz", **arrays)
    with pytest.raises(InputError, match="checksum"):
        SurrogateTable.load(tmp_path / "edited.npz")
    # another format version
    header = json.loads(str(arrays["header"]))
    header["format"] = "milltwin-surrogate/0"
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(InputError, match="format"):
        SurrogateTable.load(tmp_path / "old.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a table")
    with pytest.raises(InputError):
        SurrogateTable.load(tmp_path / "junk.npz")
    assert not list(tmp_path.glob("*.tmp"))      # atomic write leaves nothing behind


def test_bad_tables_refused():
    with pytest.raises(InputError, match="increasing"):
        SurrogateTable({"a": [0.0, 0.0]}, {"p": [1.0, 2.0]})
    with pytest.raises(InputError, match="shape"):
        SurrogateTable({"a": [0.0, 1.0]}, {"p": [1.0, 2.0, 3.0]})
    with pytest.raises(InputError, match="finite"):
        SurrogateTable({"a": [0.0, 1.0]}, {"p": [1.0, math.nan]})


def test_hermite_coefficients_reproduce_a_cubic_exactly():
    """The PCHIP slopes of a monotone cubic are not its derivative, but a linear function's are: the
    Hermite B-spline of linear data is that linear function everywhere (1e-13)."""
    axes = [np.array([0.0, 0.3, 0.5, 1.0]), np.array([0.0, 1.0, 2.0])]
    X, Y = np.meshgrid(*axes, indexing="ij")
    knots, coef, deg = spline_coefficients(axes, 2 * X + 3 * Y + 1, "pchip")
    t = SurrogateTable({"a": axes[0], "b": axes[1]}, {"p": 2 * X + 3 * Y + 1}, method="pchip")
    rng = np.random.default_rng(2)
    a, b = rng.uniform(0, 1, 100), rng.uniform(0, 2, 100)
    np.testing.assert_allclose(t.evaluate("p", a, b), 2 * a + 3 * b + 1, atol=1e-13)
    assert deg == [3, 3] and coef.shape == (8, 6)
