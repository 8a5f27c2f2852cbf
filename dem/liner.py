"""Liner geometry: the mill cross-section as a closed counter-clockwise polyline in the drum frame.

The shell with its lifters is a 2D polyline extruded along the drum axis (z). Each segment carries a
region tag (shell, lifter leading face, lifter top, lifter trailing face) and the index of its lifter,
so that wear and forces can be summed per region. The drum turns counter-clockwise, so the leading face
of a lifter is the one at its larger polar angle.

Lifters (trapezoids): base width ``b`` is the chord at the shell, height ``h`` the radial height on the
lifter's centre line, top width ``t`` either given or from the face angle alpha measured from the
lifter's centre line: t = b - 2 (h - s) tan(alpha), with s = R - sqrt(R^2 - b^2/4) the sagitta of the
base chord: the faces run from the base corners (at R - s along the centre line) to the top (at R - h).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from milltwin.millbase.table_schema import LINER_REGIONS

REGION_SHELL = 0
REGION_LEADING = 1
REGION_TOP = 2
REGION_TRAILING = 3
REGION_NAMES = LINER_REGIONS              # the names of codes 0..3 (millbase.table_schema)


@dataclass(frozen=True)
class LinerProfile:
    """Closed CCW polyline; vertex k is the start of segment k.

    Attributes
    ----------
    nodes_m : (M, 2) float64   Vertices in the drum frame [m].
    region : (M,) int8         Region of segment k (REGION_*).
    lifter : (M,) int32        Lifter index of segment k, -1 on the shell.
    """

    nodes_m: np.ndarray
    region: np.ndarray
    lifter: np.ndarray

    @property
    def n_segments(self) -> int:
        return self.nodes_m.shape[0]

    def segments(self):
        """Start points, end points, unit inward normals, lengths [m] of the segments."""
        a = self.nodes_m
        b = np.roll(a, -1, axis=0)
        e = b - a
        length = np.hypot(e[:, 0], e[:, 1])
        # inward (free-space side) normal of a CCW polygon: the left normal of the edge
        n = np.column_stack((-e[:, 1], e[:, 0])) / length[:, None]
        return a, b, n, length

    def vertex_convex(self) -> np.ndarray:
        """True where vertex k protrudes into the free space (a right turn of the CCW polygon)."""
        a, b, _, _ = self.segments()
        e = b - a
        e_prev = np.roll(e, 1, axis=0)
        cross = e_prev[:, 0] * e[:, 1] - e_prev[:, 1] * e[:, 0]
        return cross < 0.0

    def min_radius_m(self) -> float:
        """Smallest distance from the drum axis to any point of the polyline [m]."""
        a, b, _, length = self.segments()
        e = b - a
        t = np.clip(-(a * e).sum(axis=1) / length ** 2, 0.0, 1.0)
        p = a + t[:, None] * e
        return float(np.hypot(p[:, 0], p[:, 1]).min())

    def max_radius_m(self) -> float:
        return float(np.hypot(self.nodes_m[:, 0], self.nodes_m[:, 1]).max())

    def area_m2(self) -> float:
        """Area enclosed by the polyline [m^2] (shoelace)."""
        x, y = self.nodes_m[:, 0], self.nodes_m[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))

    def to_csv(self, path) -> None:
        import pandas as pd

        pd.DataFrame({"x_m": self.nodes_m[:, 0], "y_m": self.nodes_m[:, 1],
                      "region": self.region, "lifter": self.lifter}).to_csv(path, index=False)


def lifter_top_width_m(radius_m, base_width_m, height_m, face_angle_deg):
    """Top width [m] of a trapezoidal lifter from its face angle (see module docstring)."""
    sag = radius_m - math.sqrt(radius_m ** 2 - 0.25 * base_width_m ** 2)
    return base_width_m - 2.0 * (height_m - sag) * math.tan(math.radians(face_angle_deg))


def lifter_profile(radius_m, count, height_m, base_width_m, top_width_m, first_angle_deg,
                   shell_segments) -> LinerProfile:
    """Shell of radius R with ``count`` trapezoidal lifters (see module docstring).

    The shell arcs between lifters are split into chords of at most 2 pi R / shell_segments; lifter faces
    and tops are split into pieces no longer than that, so that wear resolves them too.
    """
    R = float(radius_m)
    dmax = 2.0 * math.pi * R / shell_segments
    if count == 0 or height_m == 0.0:
        ang = np.linspace(0.0, 2.0 * math.pi, shell_segments, endpoint=False)
        nodes = np.column_stack((R * np.cos(ang), R * np.sin(ang)))
        return LinerProfile(nodes, np.zeros(shell_segments, np.int8), np.full(shell_segments, -1, np.int32))
    half_base = math.asin(0.5 * base_width_m / R)
    rb = math.sqrt(R * R - 0.25 * base_width_m ** 2)
    pitch = 2.0 * math.pi / count
    nodes, region, lifter = [], [], []

    def line(p, q, reg, lif):
        # points from p (included) towards q (excluded), pieces <= dmax
        m = max(1, int(math.ceil(math.dist(p, q) / dmax)))
        for k in range(m):
            s = k / m
            nodes.append((p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])))
            region.append(reg)
            lifter.append(lif)

    for k in range(count):
        th = math.radians(first_angle_deg) + k * pitch
        er = (math.cos(th), math.sin(th))
        et = (-math.sin(th), math.cos(th))

        def p(a, b):
            return (a * er[0] + b * et[0], a * er[1] + b * et[1])

        trail_base = p(rb, -0.5 * base_width_m)
        trail_top = p(R - height_m, -0.5 * top_width_m)
        lead_top = p(R - height_m, 0.5 * top_width_m)
        lead_base = p(rb, 0.5 * base_width_m)
        line(trail_base, trail_top, REGION_TRAILING, k)
        line(trail_top, lead_top, REGION_TOP, k)
        line(lead_top, lead_base, REGION_LEADING, k)
        a0 = th + half_base
        a1 = th + pitch - half_base
        m = max(1, int(math.ceil((a1 - a0) * R / dmax)))
        for i in range(m):
            a = a0 + (a1 - a0) * i / m
            nodes.append((R * math.cos(a), R * math.sin(a)))
            region.append(REGION_SHELL)
            lifter.append(-1)
    return LinerProfile(np.asarray(nodes, np.float64), np.asarray(region, np.int8),
                        np.asarray(lifter, np.int32))


def classify_regions(nodes_m: np.ndarray):
    """Region and lifter tags of a polyline without them (e.g. a CSV profile).

    A segment whose inward normal points within 45 degrees of the axis is shell when its midpoint lies in
    the outer half of the radial span of the profile and lifter top otherwise; any other segment is a
    lifter face: leading when its normal points in the direction of rotation, trailing otherwise. Lifters are
    numbered by runs of consecutive non-shell segments.
    """
    a = nodes_m
    b = np.roll(a, -1, axis=0)
    e = b - a
    length = np.hypot(e[:, 0], e[:, 1])
    n = np.column_stack((-e[:, 1], e[:, 0])) / length[:, None]
    mid = 0.5 * (a + b)
    r = np.hypot(mid[:, 0], mid[:, 1])
    rmax = np.hypot(a[:, 0], a[:, 1]).max()
    rmin = r.min()
    er = mid / r[:, None]
    et = np.column_stack((-er[:, 1], er[:, 0]))
    radial_in = -(n * er).sum(axis=1)
    along = (n * et).sum(axis=1)
    faces_axis = radial_in >= math.cos(math.radians(45.0))
    inner = r < rmax - 0.5 * (rmax - rmin) if rmax - rmin > 1e-9 * rmax else np.zeros(len(a), bool)
    region = np.full(len(a), REGION_SHELL, np.int8)
    region[faces_axis & inner] = REGION_TOP
    region[~faces_axis & (along > 0)] = REGION_LEADING
    region[~faces_axis & (along <= 0)] = REGION_TRAILING
    on_lifter = region != REGION_SHELL
    lifter = np.full(len(a), -1, np.int32)
    if on_lifter.any() and not on_lifter.all():
        start = int(np.argmin(on_lifter))      # a shell segment: runs do not wrap around index 0
        k = -1
        prev = False
        for off in range(len(a)):
            s = (start + off) % len(a)
            if on_lifter[s] and not prev:
                k += 1
            if on_lifter[s]:
                lifter[s] = k
            prev = on_lifter[s]
    return region, lifter


def polyline_problems(nodes_m: np.ndarray) -> str | None:
    """Why a polyline is not a valid liner (None when it is): too few nodes, not counter-clockwise,
    zero-length segments, or self-intersection."""
    m = len(nodes_m)
    if m < 8:
        return f"has {m} nodes, needs at least 8"
    a = nodes_m
    b = np.roll(a, -1, axis=0)
    if np.any(np.hypot(*(b - a).T) <= 0.0):
        return "has repeated consecutive nodes"
    x, y = a[:, 0], a[:, 1]
    area = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    if area <= 0.0:
        return "is not counter-clockwise (its signed area is not positive)"
    # self-intersection: every pair of non-adjacent segments (O(M^2), M is a few thousand at most)
    d = b - a
    for i in range(m):
        j = np.arange(i + 2, m)
        if i == 0:
            j = j[j != m - 1]
        if j.size == 0:
            continue
        p, r = a[i], d[i]
        q, s = a[j], d[j]
        rxs = r[0] * s[:, 1] - r[1] * s[:, 0]
        qp = q - p
        ok = np.abs(rxs) > 0
        t = np.where(ok, (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / np.where(ok, rxs, 1), -1)
        u = np.where(ok, (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / np.where(ok, rxs, 1), -1)
        hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        if hit.any():
            return f"crosses itself (segments {i} and {int(j[hit][0])})"
    return None
