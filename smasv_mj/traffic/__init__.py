"""Target ships: behaviours (rudder commands) and scenario files.

See :mod:`smasv_mj.traffic.behaviours` for the behaviours and
:mod:`smasv_mj.traffic.scenario` (and ``scenarios/README.md``) for the scenario schema.
"""

from smasv_mj.traffic.autopilot import HeadingAutopilot, LineOfSight, pd_gains
from smasv_mj.traffic.behaviours import (
    Behaviour,
    ConstantCourse,
    LateTurn,
    NonCompliant,
    PolicyDriven,
    RuleFollowing,
    WaypointRoute,
)
from smasv_mj.traffic.placement import PlacementError
from smasv_mj.traffic.scenario import (
    OPEN_SEA,
    SCENARIO_DIR,
    Obstacle,
    OwnShip,
    Scenario,
    ScenarioError,
    TargetShip,
    known_charts,
    list_scenarios,
    load_scenario,
    make_behaviour,
    parse_scenario,
    scenario_chart,
)

__all__ = [
    "known_charts",
    "OPEN_SEA",
    "SCENARIO_DIR",
    "Behaviour",
    "ConstantCourse",
    "HeadingAutopilot",
    "LateTurn",
    "LineOfSight",
    "NonCompliant",
    "Obstacle",
    "OwnShip",
    "PlacementError",
    "PolicyDriven",
    "RuleFollowing",
    "Scenario",
    "ScenarioError",
    "TargetShip",
    "WaypointRoute",
    "list_scenarios",
    "load_scenario",
    "make_behaviour",
    "parse_scenario",
    "pd_gains",
    "scenario_chart",
]
