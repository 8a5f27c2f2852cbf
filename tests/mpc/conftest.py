"""Shared, module-built fixtures for the mpc tests (building a plant fits its polynomial model: ~1 s).

The plant is the analytic seed-003 plant with the standard soft band of the ore holdup: the holdup at
charge fillings 0.34-0.46 of the default charge, 10.1-40.2 t, penalised by 79.5 currency/h per tonne
outside it (200 currency/h per 0.01 of filling; :mod:`mpc_cases`).
"""
import pytest

from milltwin.mpc import analytic_mill_table, seed003_plant
from mpc_cases import band_economics


@pytest.fixture(scope="session")
def table():
    return analytic_mill_table()


@pytest.fixture(scope="session")
def plant(table):
    return seed003_plant(table, economics=band_economics(table))
