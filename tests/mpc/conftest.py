"""Shared, module-built fixtures for the mpc tests (building a plant fits its polynomial model: ~1 s)."""
import pytest

from mpc import analytic_mill_table, seed003_plant


@pytest.fixture(scope="session")
def table():
    return analytic_mill_table()


@pytest.fixture(scope="session")
def plant(table):
    return seed003_plant(table)
