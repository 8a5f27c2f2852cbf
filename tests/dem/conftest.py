"""Fixtures of the DEM tests; the case and simulation builders live in dem_builders.py (importable by
that unique name, since tests/mpc and tests/twin have conftest modules of their own)."""
import pytest

from dem_builders import case_dict, make_sim, one_body_case, polygon_profile  # noqa: F401


@pytest.fixture
def builders():
    class B:
        pass

    b = B()
    b.case_dict = case_dict
    b.polygon_profile = polygon_profile
    b.one_body_case = one_body_case
    b.make_sim = make_sim
    return b
