"""Typed, validated configuration of a navigation task (SI units and radians inside)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

from smasv_mj.hydro.parameters import LENGTH_M
from smasv_mj.tasks.reward import RewardWeights
from smasv_mj.traffic.encounters import BEHAVIOURS, ENCOUNTER_KINDS
from smasv_mj.units import kn_to_ms, nm_to_m

OBSERVATION_VARIANTS = ("relative", "paper")
"""``paper``: exactly the paper's state [x_p, y_p, x_g, y_g, zeta_1..24] (eq. 20), positions
scaled by ``position_scale_m``. ``relative``: translation- and rotation-invariant, what a
navigator on the bridge sees: the virtual target in the body frame (distance over
``position_scale_m``, saturated at ``navigation.TARGET_DISTANCE_CAP``), the lidar (range over the
radar radius), the hull's proximity along each beam (``exp(-gap / L)``, gap = range less the
hull's extent along the beam: the lidar's near field, where 0-100 m is 0-0.015 of the radar
radius, spread over 1-0.42), the body-frame velocity, the rudder angle and the heading
error. The default is chosen by measurement (README).
"""


_NUMBERS = {"int": ("integers", "an integer"), "float": ("numbers", "a number")}


def _is_number(x, kind: str) -> bool:
    if isinstance(x, (bool, np.bool_)):
        return False
    return isinstance(x, numbers.Integral if kind == "int" else numbers.Real)


def _check_type(name: str, annotation: str, value) -> None:
    """ValueError naming ``TaskConfig.name`` unless ``value`` has the field's type: a bool for
    a bool (a string such as ``"no"`` would switch a flag on), a number (not a bool) for a
    number, a list or tuple of the right length and element type for a tuple."""
    ok = True
    if annotation == "bool":
        ok, want = isinstance(value, (bool, np.bool_)), "true or false"
    elif annotation in ("int", "float"):
        ok, want = _is_number(value, annotation), _NUMBERS[annotation][1]
    elif annotation == "str":
        ok, want = isinstance(value, str), "a string"
    elif annotation == "RewardWeights":
        ok, want = isinstance(value, RewardWeights), "a table of RewardWeights fields"
    elif annotation.startswith("tuple["):
        parts = [p.strip() for p in annotation[len("tuple[") : -1].split(",")]
        kind = parts[0]
        n = None if parts[-1] == "..." else len(parts)
        count = f"{n} " if n is not None else ""
        want = f"a list of {count}{'strings' if kind == 'str' else _NUMBERS[kind][0]}"
        ok = isinstance(value, (list, tuple)) and (n is None or len(value) == n)
        ok = ok and all(isinstance(x, str) if kind == "str" else _is_number(x, kind) for x in value)
    if not ok:
        raise ValueError(f"TaskConfig.{name} must be {want}, got {type(value).__name__} {value!r}")


@dataclass(frozen=True)
class TaskConfig:
    """Everything that shapes a navigation episode. Distances in metres, angles in radians."""

    observation: str = "relative"  # one of OBSERVATION_VARIANTS
    control_timestep_s: float = 2.0  # agent decision interval; whole number of physics steps
    waypoint_acceptance_m: float = 2.0 * LENGTH_M  # circle of acceptance, ~2 L (Fossen 2021, 12.3)
    goal_radius_m: float = nm_to_m(0.1)  # final goal reached inside this radius
    time_limit_factor: float = 2.5  # time limit = factor x (route length / service speed) ...
    time_limit_min_s: float = 600.0  # ... but at least this
    unknown_obstacles: tuple[int, int] = (0, 0)  # (min, max) random cylinders per episode
    unknown_obstacle_radius_m: tuple[float, float] = (60.0, 150.0)
    unknown_obstacle_offset_m: float = 300.0  # max lateral offset from the planned route
    random_start_heading_rad: float = 0.0  # +- uniform perturbation of the initial heading
    position_scale_m: float = nm_to_m(3.5)  # scale of positions in the observation
    # Random traffic (smasv_mj.traffic.encounters): target ships drawn every episode.
    traffic: tuple[int, int] = (0, 0)  # (min, max) target ships per episode
    traffic_kinds: tuple[str, ...] = ENCOUNTER_KINDS  # encounter kinds drawn from
    traffic_speed_range_ms: tuple[float, float] = (kn_to_ms(5.0), kn_to_ms(20.0))
    traffic_behaviours: tuple[float, ...] = (0.45, 0.4, 0.15)  # weights of BEHAVIOURS
    traffic_contacts: bool = True  # False: target ships pass through each other
    speed_action: bool = False  # a second action: the own ship's speed command (Rule 8(e))
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        for f in fields(self):  # before any value is compared: a string is never a number
            _check_type(f.name, f.type, getattr(self, f.name))
        if self.observation not in OBSERVATION_VARIANTS:
            raise ValueError(
                f"TaskConfig.observation must be one of {OBSERVATION_VARIANTS}, "
                f"got {self.observation!r}"
            )
        for name in (
            "unknown_obstacles",
            "unknown_obstacle_radius_m",
            "traffic",
            "traffic_kinds",
            "traffic_speed_range_ms",
            "traffic_behaviours",
        ):
            value = getattr(self, name)
            if isinstance(value, (list, tuple)):
                object.__setattr__(self, name, tuple(value))
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"TaskConfig.{f.name} must be finite, got {value!r}")
        positive = (
            "control_timestep_s",
            "waypoint_acceptance_m",
            "goal_radius_m",
            "time_limit_factor",
            "time_limit_min_s",
            "position_scale_m",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"TaskConfig.{name} must be > 0, got {getattr(self, name)!r}")
        lo, hi = self.unknown_obstacles
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi <= 32):
            raise ValueError(
                f"TaskConfig.unknown_obstacles must be ints 0 <= min <= max <= 32, got "
                f"{self.unknown_obstacles!r}"
            )
        rmin, rmax = self.unknown_obstacle_radius_m
        if not 0 < rmin <= rmax:
            raise ValueError(
                f"TaskConfig.unknown_obstacle_radius_m must satisfy 0 < min <= max, got "
                f"{self.unknown_obstacle_radius_m!r}"
            )
        lo, hi = self.traffic
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi <= 8):
            raise ValueError(
                f"TaskConfig.traffic must be ints 0 <= min <= max <= 8, got {self.traffic!r}"
            )
        bad = [k for k in self.traffic_kinds if k not in ENCOUNTER_KINDS]
        if bad or not self.traffic_kinds:
            raise ValueError(
                f"TaskConfig.traffic_kinds must be a non-empty subset of {ENCOUNTER_KINDS}, "
                f"got {self.traffic_kinds!r}"
            )
        vlo, vhi = self.traffic_speed_range_ms
        if not (math.isfinite(vlo) and math.isfinite(vhi) and 0.0 < vlo <= vhi <= kn_to_ms(22.0)):
            raise ValueError(
                "TaskConfig.traffic_speed_range_ms must satisfy 0 < min <= max <= 22 kn, got "
                f"{self.traffic_speed_range_ms!r}"
            )
        wts = self.traffic_behaviours
        if (
            len(wts) != len(BEHAVIOURS)
            or not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in wts)
            or sum(wts) <= 0
        ):
            raise ValueError(
                f"TaskConfig.traffic_behaviours must be {len(BEHAVIOURS)} weights >= 0 (for "
                f"{BEHAVIOURS}) with a positive sum, got {wts!r}"
            )
        if self.unknown_obstacle_offset_m < 0 or self.random_start_heading_rad < 0:
            raise ValueError("TaskConfig offsets and perturbations must be >= 0")
