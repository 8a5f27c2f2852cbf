"""Liner profiles along the liner state, and the lifter height h(w) measured on them.

A DEM-built table carries its wear campaign's own profiles (provenance ``campaign_profiles``,
:func:`dem.sweep.campaign_profiles_record`): the profiles the DEM wore at the table's liner states. The
twin follows those, and continues from the last one with the scheme below only beyond the campaign's
last state. A table without them (an analytic table) is worn from the case's new profile by the scheme.

Scheme (documented choice). The table gives the whole-liner wear rate split by region
(:data:`millbase.table_schema.REGION_WEAR`: ``wear_shell_m3_s``, ``wear_lifter_leading_face_m3_s``,
``wear_lifter_top_m3_s``, ``wear_lifter_trailing_face_m3_s``) but not per segment. Each step of Delta w
removes ``Delta w x wearable area x slice length`` of steel, shared between the regions in the ratio of
the table's regional rates at (mean speed, mean filling, w), and within a region with uniform depth
(volume per segment proportional to its length). The
profile then moves by :func:`dem.profile_evolution.evolve_profile` (seed 001 eq. 1 / seed 000 eq. 9,
with its node scheme and remeshing). Without regional outputs the whole liner wears to uniform depth.
The table's w and the profile's worn area fraction (:func:`dem.profile_evolution.worn_fraction`,
against the backing radius of :func:`dem.campaign.default_backing_radius_m`) are the same quantity.

Lifter height of every profile by :func:`dem.profile_evolution.lifter_geometry` (mean over lifters);
h(w) is made non-increasing (running minimum) so it can be inverted for lifter-height thresholds and
measurements.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError

# the regional wear output of each region code of a profile (codes 0..3 in the order of LINER_REGIONS)
_REGION_OUTPUTS = {schema.region_wear(name): (code,) for code, name in enumerate(schema.LINER_REGIONS)}


@dataclass
class ProfileSeries:
    """Profiles at liner states ``w`` with their mean lifter heights [m]."""
    w: np.ndarray
    profiles: list
    lifter_height_m: np.ndarray
    backing_radius_m: float
    new_profile: object
    scheme: str

    def height_at(self, w) -> np.ndarray:
        """Lifter height at liner state(s) w [m] (linear between the profiles)."""
        return np.interp(w, self.w, self.lifter_height_m)

    def state_at_height(self, h_m, field: str = "lifter_height_m") -> np.ndarray:
        """Liner state at which the mean lifter height falls to ``h_m`` [-] (inverse of height_at)."""
        h = np.asarray(h_m, float)
        H = self.lifter_height_m
        if np.any(h > H[0] + 1e-9) or np.any(h < H[-1] - 1e-9):
            bad = h[(h > H[0] + 1e-9) | (h < H[-1] - 1e-9)].ravel()[0]
            raise InputError(field, float(bad),
                             f"lies outside the lifter heights the profiles reach [{H[-1]:.4g}, {H[0]:.4g}] m "
                             f"(liner states 0..{self.w[-1]:.3g})")
        # H non-increasing; np.interp needs increasing x: flip, and take the first w where h is reached
        return np.interp(-h, -H, self.w)


def _lengths(nodes):
    e = np.roll(nodes, -1, axis=0) - nodes
    return np.hypot(e[:, 0], e[:, 1])


def profile_series(case, table, speed_fraction_critical: float, filling_fraction: float, w_max: float,
                   steps: int = 10) -> ProfileSeries:
    """Profiles from w = 0 to ``w_max``: the table's campaign profiles up to the campaign's last state (at
    their own states), then the last of them (or the case's new profile) worn on in equal steps of at
    most ``w_max / steps`` (see the module)."""
    from milltwin.dem.campaign import default_backing_radius_m
    from milltwin.dem.profile_evolution import lifter_geometry
    from milltwin.dem.sweep import CAMPAIGN_PROFILES, profiles_from_record

    if case.lifters is None:
        raise InputError("mill.case", case.name, "has no lifters: lifter heights cannot be followed")
    new = case.profile
    backing = float(table.meta.get("backing_radius_m") or default_backing_radius_m(case))
    camp = table.provenance.get(CAMPAIGN_PROFILES)
    ws, profiles = [0.0], [new]
    scheme = ""
    if camp:
        by_w = profiles_from_record(camp)
        for w in sorted(by_w):
            if 0.0 < w <= w_max + 1e-12:
                ws.append(w)
                profiles.append(by_w[w])
        scheme = f"the DEM wear campaign's profiles at w = {', '.join(f'{w:.4g}' for w in ws[1:])}"
    heights = [lifter_geometry(p, case.lifters.count).mean_height_m for p in profiles]
    if ws[-1] < w_max - 1e-12:
        n = max(1, int(np.ceil((w_max - ws[-1]) / (w_max / steps) - 1e-9)))
        more, more_h, how = _wear_on(case, table, profiles[-1], ws[-1], w_max, n, backing,
                                     speed_fraction_critical, filling_fraction)
        ws += list(np.linspace(ws[-1], w_max, n + 1)[1:])
        profiles += more
        heights += more_h
        scheme = (scheme + f"; beyond w = {ws[-n - 1]:.4g}: " if scheme else "") + how
    H = np.minimum.accumulate(np.asarray(heights))
    return ProfileSeries(np.asarray(ws), profiles, H, backing, new, scheme)


def _wear_on(case, table, start, w0, w1, steps, backing, speed_fraction_critical, filling_fraction):
    """Wear ``start`` (at liner state w0) on to w1 in ``steps`` equal steps by the table's regional split."""
    from milltwin.dem.profile_evolution import evolve_profile, lifter_geometry, wearable_area_m2

    new = case.profile
    area = wearable_area_m2(new, backing)
    med = float(np.median(_lengths(new.nodes_m)))
    regional = [o for o in _REGION_OUTPUTS if o in table.outputs]
    scheme = "regional split (" + ", ".join(regional) + ")" if regional else "uniform depth"
    ws = np.linspace(w0, w1, steps + 1)
    prof = start
    profiles, heights = [], []
    w_axis = table.axes["liner_state"]
    for a, b in zip(ws[:-1], ws[1:]):
        L = _lengths(prof.nodes_m)
        vol = (b - a) * area * case.slice_length_m
        if regional:
            wm = float(np.clip(0.5 * (a + b), w_axis[0], w_axis[-1]))
            share = np.zeros(len(L))
            for out in regional:
                r = float(table.evaluate(out, speed_fraction_critical, filling_fraction, wm, extrapolation="clamp"))
                on = np.isin(prof.region, _REGION_OUTPUTS[out])
                if on.any() and r > 0:
                    share[on] += r * L[on] / L[on].sum()
            if share.sum() <= 0:
                share = L.copy()
        else:
            share = L.copy()
        v = vol * share / share.sum()
        step = evolve_profile(prof, v, case.slice_length_m, backing_radius_m=backing,
                              min_segment_m=0.3 * med, max_segment_m=1.5 * med)
        prof = step.profile
        profiles.append(prof)
        heights.append(lifter_geometry(prof, case.lifters.count).mean_height_m)
    return profiles, heights, scheme
