"""Scenario generators by name: ``random``, ``circle_swap``, ``corridor``, ``doorway``."""

from __future__ import annotations

from swarmpqa.scenarios.base import Placement, Scenario
from swarmpqa.scenarios.structured import CircleSwapScenario, CorridorScenario, DoorwayScenario

SCENARIO_TYPES: dict[str, type[Scenario]] = {
    "random": Scenario,
    "circle_swap": CircleSwapScenario,
    "corridor": CorridorScenario,
    "doorway": DoorwayScenario,
}


def make_scenario(name: str) -> Scenario:
    """The scenario generator registered under ``name``."""
    if name not in SCENARIO_TYPES:
        raise ValueError(f"scenario.name must be one of {sorted(SCENARIO_TYPES)}, got {name!r}")
    return SCENARIO_TYPES[name]()


__all__ = ["Placement", "Scenario", "SCENARIO_TYPES", "make_scenario"]
