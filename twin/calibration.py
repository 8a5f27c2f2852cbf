"""Calibration of the wear scale factor k from liner measurements, with its uncertainty.

k maps the table's (DEM, possibly accelerated) wear rate onto the plant's: seed 001 fits a scale-up
factor between simulated seconds and operating hours to liner volumes measured at 0-3000 h; seed 003
fixes K so that the simulated wear equals a one-year liner life. Here k is fitted by least squares to
a CSV of measurements against operating hours, predicting them with the liner-life integration
(:mod:`twin.liner_life`, eq. 1) over the operating history, w = 0 at 0 h (a liner from new).

Measurement CSV: ``operating_h`` and exactly one of

* ``lifter_height_m`` — mean lifter height, predicted as h(w) from the worn profiles (:mod:`twin.profiles`);
* ``liner_volume_m3`` — liner volume, predicted as ``V_new - w V_wearable``;
* ``liner_mass_kg`` — liner mass, predicted as ``m_new - w m_wearable`` (seed 003: loss by weight).

Fit: minimise the sum of squared residuals (measured - predicted, in the measured unit) over
``theta = ln k`` by Gauss-Newton with step halving (one parameter; the predictions at theta and
theta +/- 0.02 are integrated together as three lanes, giving the central-difference Jacobian); the standard error of theta is
``sqrt(s^2 / (J^T J))`` with ``s^2 = RSS / (n - 1)`` and J the Jacobian d(pred)/d(theta) at the optimum
(Gauss-Newton linearisation); the relative 1-sigma of k is that standard error, and the 95 % interval is
``k exp(+/- t_{0.975, n-1} se)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.errors import InputError

QUANTITIES = {"lifter_height_m": "m", "liner_volume_m3": "m^3", "liner_mass_kg": "kg"}


@dataclass(frozen=True)
class Measurements:
    operating_h: np.ndarray
    quantity: str
    values: np.ndarray
    source: str = ""

    @property
    def unit(self) -> str:
        return QUANTITIES[self.quantity]


MAX_OPERATING_H = 2e5       # 23 years of operation: the longest horizon a plan may have (horizon.duration_h)


def read_measurements(path, field: str = "liner.measurements_csv") -> Measurements:
    """Liner readings of one quantity against operating hours, checked: at least 3 rows, hours in
    [0, MAX_OPERATING_H] strictly increasing, readings > 0 (heights >= 0) that fall over time (a least-
    squares trend < 0: single readings may rise by survey noise, the liner may not grow)."""
    from milltwin.millbase.inputs import read_csv

    df = read_csv(path, field, numeric=("operating_h", *QUANTITIES), comment="#")
    if "operating_h" not in df:
        raise InputError(field, list(df.columns), "needs an operating_h column")
    q = [c for c in QUANTITIES if c in df]
    if len(q) != 1:
        raise InputError(field, list(df.columns), f"needs exactly one of {list(QUANTITIES)}")
    h = df["operating_h"].to_numpy(float)
    v = df[q[0]].to_numpy(float)
    if len(h) < 3:
        raise InputError(field, len(h), "needs at least 3 measurements to fit a scale factor with its uncertainty")
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(v))):
        raise InputError(field, "empty or non-numeric entries", "every row needs numbers")
    if np.any(h < 0) or np.any(np.diff(h) <= 0):
        raise InputError(f"{field}.operating_h", h.tolist(), "must be >= 0 and strictly increasing")
    if h[-1] > MAX_OPERATING_H:
        raise InputError(f"{field}.operating_h", float(h[-1]), f"must be <= {MAX_OPERATING_H:g} h")
    low = 0.0 if q[0] == "lifter_height_m" else np.nextafter(0.0, 1.0)
    if np.any(v < low):
        raise InputError(f"{field}.{q[0]}", float(v[v < low][0]),
                         "must be >= 0" if q[0] == "lifter_height_m" else "must be > 0")
    slope = float(np.polyfit(h - h.mean(), v / max(float(np.max(np.abs(v))), 1e-300), 1)[0])
    if not slope < 0:
        raise InputError(f"{field}.{q[0]}", v.tolist()[:4] + (["..."] if len(v) > 4 else []),
                         "must fall with operating hours (a wearing liner); these readings rise or stay level")
    return Measurements(h, q[0], v, str(path))


@dataclass
class CalibrationResult:
    """Fitted scale factor and the fit's data for the report."""
    scale_factor: float
    sigma_rel: float
    ci95: tuple
    quantity: str
    unit: str
    operating_h: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray
    rmse: float
    n: int
    curve_h: np.ndarray
    curve: np.ndarray
    method: str = "least squares in ln k, Gauss-Newton standard error"

    @property
    def residuals(self) -> np.ndarray:
        return self.measured - self.fitted

    def as_dict(self) -> dict:
        return {"scale_factor": self.scale_factor, "sigma_rel": self.sigma_rel, "ci95": list(self.ci95),
                "quantity": self.quantity, "unit": self.unit, "n": self.n, "rmse": self.rmse, "method": self.method}


def _to_measured(m: Measurements, facts, series, w):
    if m.quantity == "lifter_height_m":
        if series is None:
            raise InputError("liner.measurements_csv", m.quantity, "lifter heights need the liner profiles (case with lifters)")
        return series.height_at(w)
    if m.quantity == "liner_volume_m3":
        return facts.liner_mass_new_kg / facts.liner_density_kg_m3 - w * facts.wearable_volume_m3
    return facts.liner_mass_new_kg - w * facts.liner_wearable_mass_kg


def state_of_reading(quantity: str, values, facts, series=None):
    """The liner state w a reading of ``quantity`` gives (the inverse of the prediction the fit uses):
    mass and volume lose ``w`` times the wearable part; a lifter height is read on the worn profiles
    (``series``: :class:`twin.profiles.ProfileSeries`)."""
    v = np.asarray(values, float)
    if quantity == "liner_mass_kg":
        return (facts.liner_mass_new_kg - v) / facts.liner_wearable_mass_kg
    if quantity == "liner_volume_m3":
        return (facts.liner_mass_new_kg / facts.liner_density_kg_m3 - v) / facts.wearable_volume_m3
    if series is None:
        raise InputError("liner.measurements_csv", quantity, "lifter heights need the liner profiles (case with lifters)")
    return series.state_at_height(v)


def check_against_table(m: Measurements, facts, series=None, field: str = "liner.measurements_csv") -> None:
    """Readings must lie between the worn-out and 1.2 x the new liner of the table's mill (survey noise
    of a few per cent allowed above new)."""
    if m.quantity == "liner_mass_kg":
        new = facts.liner_mass_new_kg
    elif m.quantity == "liner_volume_m3":
        new = facts.liner_mass_new_kg / facts.liner_density_kg_m3
    else:
        new = float(series.lifter_height_m[0]) if series is not None else math.inf
    bad = m.values > 1.2 * new
    if np.any(bad):
        raise InputError(f"{field}.{m.quantity}", float(m.values[bad][0]),
                         f"must be <= 1.2 x the new liner's {new:.6g} {m.unit} (the table's mill)")


def predict_state(t, facts, econ, history, k, operating_h, dt_s, scheme="heun"):
    """Liner state at the given operating hours for scale factor(s) k, from w = 0 (no relining)."""
    from .liner_life import integrate

    k = np.atleast_1d(np.asarray(k, float))
    # calendar horizon that reaches the last operating hour: availability may be < 1
    ts = np.linspace(0.0, history.length_s, 257)
    a_mean = float(np.mean(history.at(ts)[2])) if history.length_s > 0 else 1.0
    if a_mean <= 0:
        raise InputError("operating_history", "availability 0", "the mill never runs: nothing to calibrate")
    t_end = max(operating_h[-1] * 3600.0 / a_mean * 1.05, dt_s)
    w_max = None                        # no relining inside a calibration (one liner from new)
    w0 = max(0.0, float(t.axes["liner_state"][0]))
    while True:
        r = integrate(t, facts, econ, history, w0=w0, t_end_s=t_end, dt_s=dt_s, scale_factors=k, w_reline=w_max,
                      scheme=scheme, record=False)
        if r.operating_h[-1] >= operating_h[-1]:
            break
        t_end *= 1.5
    return np.array([np.interp(operating_h, r.operating_h, lane) for lane in r.liner_state])


def calibrate(t, facts, econ, history, m: Measurements, series, *, k0: float = 1.0, dt_s: float = 86400.0,
              scheme: str = "heun") -> CalibrationResult:
    """Fit k to the measurements (see the module docstring)."""
    from scipy.stats import t as student_t

    check_against_table(m, facts, series)
    h = 0.02                                 # step in ln k of the central-difference Jacobian
    if m.quantity == "lifter_height_m" and series is not None:
        # a height below the most-worn profile's cannot be predicted by any k (h(w) ends at the table's last
        # liner state); readings within a gauge allowance of 5 % of the new height are still fitted
        h_end = float(np.min(series.lifter_height_m))
        i = int(np.argmin(m.values))
        if m.values[i] < h_end - 0.05 * float(series.lifter_height_m[0]):
            raise InputError("liner.measurements_csv", f"{1e3 * m.values[i]:.1f} mm at {m.operating_h[i]:g} h",
                             f"is below the lowest lifter height the table's liner profiles reach "
                             f"({1e3 * h_end:.1f} mm, liner states up to {float(series.w[-1]):.3g}); fitting it needs a "
                             "table whose liner axis goes further (a longer DEM wear campaign)")

    def pred(theta):
        """Predicted measurements at ln k = theta - h, theta, theta + h (three lanes, one integration)."""
        ks = np.exp(theta + np.array([-h, 0.0, h]))
        w = predict_state(t, facts, econ, history, ks, m.operating_h, dt_s, scheme)
        return np.array([_to_measured(m, facts, series, lane) for lane in w])

    # Gauss-Newton on theta = ln k (one parameter), step halving if the residual grows
    theta = math.log(k0)
    y = m.values
    P = pred(theta)
    rss = float((y - P[1]) @ (y - P[1]))
    for _ in range(30):
        J = (P[2] - P[0]) / (2 * h)
        jtj = float(J @ J)
        if jtj <= 0:
            raise InputError("liner.measurements_csv", m.source,
                             "the measurements do not depend on the wear scale factor (all at 0 h, or the liner never wears)")
        d = float(J @ (y - P[1])) / jtj
        d = max(-2.0, min(2.0, d))           # at most a factor e^2 per iteration
        while True:
            P_new = pred(theta + d)
            rss_new = float((y - P_new[1]) @ (y - P_new[1]))
            if rss_new <= rss or abs(d) < 1e-6:
                break
            d *= 0.5
        # |d ln k| < 1e-4: a hundredth of a per cent in k, far inside any fitted uncertainty
        theta, P, converged = theta + d, P_new, abs(d) < 1e-4 or abs(rss - rss_new) <= 1e-12 * max(rss, 1e-300)
        rss = rss_new
        if converged:
            break
    fitted = P[1]
    n = len(y)
    J = (P[2] - P[0]) / (2 * h)
    jtj = float(J @ J)
    se = math.sqrt(rss / max(n - 1, 1) / jtj)
    k = math.exp(theta)
    tq = float(student_t.ppf(0.975, max(n - 1, 1)))
    # dense fitted curve for the plot
    ch = np.linspace(0.0, float(m.operating_h[-1]) * 1.1, 120)
    curve = _to_measured(m, facts, series, predict_state(t, facts, econ, history, k, ch, dt_s, scheme)[0])
    return CalibrationResult(k, se, (k * math.exp(-tq * se), k * math.exp(tq * se)), m.quantity, m.unit,
                             m.operating_h, m.values, fitted, math.sqrt(rss / n), n, ch, curve)
