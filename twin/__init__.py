"""milltwin.twin — the user-facing toolkit: scenarios, composition, liner life, reports and the CLI.

``twin.Scenario`` (a validated scenario, :mod:`twin.scenario`) and ``twin.run`` (run one into a folder,
:mod:`twin.runner`) are loaded on first use, so that importing the package stays light.
"""
__all__ = ["Scenario", "run"]


def __getattr__(name):
    if name == "Scenario":
        from .scenario import Scenario

        return Scenario
    if name == "run":
        from .runner import run

        return run
    raise AttributeError(f"module 'milltwin.twin' has no attribute {name!r}")
