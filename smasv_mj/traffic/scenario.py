"""Scenario files (``scenarios/*.toml``): schema, validation and loading.

The schema is written out in ``scenarios/README.md``. Every quantity with a unit carries it in
its key (``_m`` / ``_nm`` for lengths, ``_kn`` / ``_ms`` for speeds, ``_s`` / ``_min`` for times,
``_deg`` for angles) and is converted once here: a :class:`Scenario` holds SI units and radians
only, with every ship's initial state resolved to an absolute
:class:`~smasv_mj.colregs.ShipState` in (north, east) metres. Any unknown key, wrong type or
out-of-range value raises :class:`ScenarioError` naming the file, the key and the problem.

Relative placements (``bearing_deg`` / ``aspect_deg`` with ``range_*`` or ``tcpa_*``) are
resolved against own ship's *initial* state holding course and speed (the maths is in
:mod:`smasv_mj.traffic.placement`). The *encounter angle* of a target is its relative bearing
from own ship at the start (``TargetShip.encounter_angle``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from smasv_mj.colregs import SAFE_DISTANCE_M, Encounter, ShipState, cpa, relative_bearing
from smasv_mj.hydro.parameters import paper_hull
from smasv_mj.inputs import InputError, read_toml
from smasv_mj.resources import data_dir
from smasv_mj.traffic import placement
from smasv_mj.traffic.autopilot import HULL_LENGTH_M, HeadingAutopilot
from smasv_mj.traffic.behaviours import (
    Behaviour,
    ConstantCourse,
    NonCompliant,
    PolicyDriven,
    RuleFollowing,
    WaypointRoute,
)
from smasv_mj.units import KNOT_MS, NAUTICAL_MILE_M, deg_to_rad, kn_to_ms, wrap_to_2pi

SCENARIO_DIR = data_dir("scenarios")
"""The shipped scenario files (repository root ``scenarios/``; package data when installed)."""

OPEN_SEA = "open_sea"
"""Chart name for open water: no chart, no land; the scenario gives a bounding box."""


CHARTS_DIR = data_dir("charts")
"""The named areas (``smasv_mj.chart`` reads the same folder)."""


def known_charts() -> tuple[str, ...]:
    """Chart names a scenario may use: every area file in ``charts/`` (the paper's ENV1-ENV8
    are malacca ... mozambique; users' own areas count too) plus ``open_sea``. Globbed here so
    that loading a scenario does not import the chart stack; a test holds it equal to
    :func:`smasv_mj.chart.list_charts`."""
    return (*sorted(p.stem for p in CHARTS_DIR.glob("*.toml")), OPEN_SEA)


BEHAVIOURS = ("constant_course", "route", "rule_following", "non_compliant", "policy")
DEFAULT_SPEED_MS = kn_to_ms(12.0)
"""The paper's service speed, 12 kn."""
MAX_SPEED_MS = kn_to_ms(40.0)
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_LENGTH = {"_m": 1.0, "_nm": NAUTICAL_MILE_M}
_SPEED = {"_ms": 1.0, "_kn": KNOT_MS}
_TIME = {"_s": 1.0, "_min": 60.0}


MAX_LENGTH_M = 2.0e7
"""Largest |length| a scenario may give (half the Earth's circumference), m."""
MAX_TIME_S = 30 * 86400.0
"""Longest time a scenario may give (30 days), s."""
MIN_TIME_LIMIT_S = 60.0
"""Shortest time limit, s: under a minute (30 decisions) nothing can happen."""
MIN_START_GOAL_M = NAUTICAL_MILE_M * 0.1
"""Closest own ship's start may be to its goal: the tasks' goal radius (0.1 nm), inside which
the goal counts as reached before the first step."""
_MIN_LEG_M = 1.0
"""Shortest leg between consecutive route points, m (a repeated point is a typo)."""
START_CLEARANCE_M = 10.0
"""Least gap between two ships' hull footprints at their start, m. Where the footprints (the
hull's length by its beam, at the start heading) overlap or nearly touch, the episode is a
collision at its first step; a close-quarters start with the hulls apart is allowed."""


HULL_BEAM_M = paper_hull().beam_m
"""Beam of every hull in a scenario, m: the paper hull's."""


def hull_gap_m(pa, psi_a: float, pb, psi_b: float) -> float:
    """Least distance between two hull footprints (``HULL_LENGTH_M`` by ``HULL_BEAM_M``
    rectangles centred at (north, east) ``pa`` / ``pb``, headed ``psi_a`` / ``psi_b``), m;
    0 where they overlap."""

    def corners(p, psi):
        c, s = math.cos(psi), math.sin(psi)
        hl, hb = 0.5 * HULL_LENGTH_M, 0.5 * HULL_BEAM_M
        return [
            (p[0] + c * x - s * y, p[1] + s * x + c * y)
            for x, y in ((hl, hb), (hl, -hb), (-hl, -hb), (-hl, hb))
        ]

    ca, cb = corners(pa, psi_a), corners(pb, psi_b)
    # Separating axes: an overlap has none; apart, the gap is the least point-segment distance.
    for box, other in ((ca, cb), (cb, ca)):
        for k in range(2):
            (x0, y0), (x1, y1) = box[k], box[k + 1]
            ax = (x1 - x0, y1 - y0)
            lo_b, hi_b = sorted(ax[0] * q[0] + ax[1] * q[1] for q in box[:4:2])
            proj = [ax[0] * q[0] + ax[1] * q[1] for q in other]
            if max(proj) < lo_b or min(proj) > hi_b:
                break
        else:
            continue
        break
    else:
        return 0.0

    def seg_dist(q, u, v):
        dx, dy = v[0] - u[0], v[1] - u[1]
        t = ((q[0] - u[0]) * dx + (q[1] - u[1]) * dy) / (dx * dx + dy * dy)
        t = min(1.0, max(0.0, t))
        return math.hypot(q[0] - u[0] - t * dx, q[1] - u[1] - t * dy)

    return min(
        seg_dist(q, box[k], box[(k + 1) % 4])
        for box, other in ((ca, cb), (cb, ca))
        for q in other
        for k in range(4)
    )


class ScenarioError(InputError):
    """A scenario file is invalid; the message names the file, the key and the problem."""


@dataclass(frozen=True)
class Obstacle:
    """An unknown obstacle: a vertical cylinder not on the chart (metres)."""

    name: str
    north: float
    east: float
    radius: float


@dataclass(frozen=True)
class OwnShip:
    """Own ship: initial state and where it goes (``route`` ends at ``goal``)."""

    initial: ShipState
    goal: tuple[float, float]
    route: tuple[tuple[float, float], ...]
    """Waypoints (north, east) after the start, the last one the goal."""
    start_from_chart: bool
    """Whether start and goal were taken from the chart's defaults."""


@dataclass(frozen=True)
class TargetShip:
    """One target ship with its behaviour."""

    name: str
    initial: ShipState
    behaviour: str
    label: Encounter | None
    """Expected encounter seen from own ship at the start (checked by the tests)."""
    encounter_angle: float
    """Relative bearing of the target from own ship at the start, rad in [0, 2 pi)."""
    route: tuple[tuple[float, float], ...] | None = None
    goal: tuple[float, float] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units and radians."""

    name: str
    path: Path | None
    description: str
    chart: str
    bounds: tuple[float, float, float, float] | None
    """(north_min, north_max, east_min, east_max) in metres, for ``open_sea``; else None."""
    safe_distance_m: float
    time_limit_s: float | None
    own: OwnShip
    targets: tuple[TargetShip, ...]
    obstacles: tuple[Obstacle, ...]

    def target(self, name: str) -> TargetShip:
        """The target ship called ``name``."""
        for t in self.targets:
            if t.name == name:
                return t
        raise KeyError(name)


class _Table:
    """A TOML table being validated: tracks which keys were consumed."""

    def __init__(self, data, where: str, file: str):
        if not isinstance(data, dict):
            raise ScenarioError(f"{file}: {where}: expected a table, got {type(data).__name__}")
        self.data = data
        self.where = where
        self.file = file
        self.used: set[str] = set()

    def err(self, key: str | None, problem: str) -> ScenarioError:
        loc = self.where if key is None else (f"{self.where}.{key}" if self.where else key)
        return ScenarioError(f"{self.file}: {loc}: {problem}" if loc else f"{self.file}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, kind, default=None, *, required: bool = False):
        if key not in self.data:
            if required:
                raise self.err(key, "required key is missing")
            return default
        self.used.add(key)
        value = self.data[key]
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.err(key, f"expected a number, got {type(value).__name__} {value!r}")
            try:
                value = float(value)
            except OverflowError:
                raise self.err(key, f"number too large: {value}") from None
            if not math.isfinite(value):
                raise self.err(key, f"must be finite, got {value}")
            return value
        if not isinstance(value, kind):
            raise self.err(key, f"expected {kind.__name__}, got {type(value).__name__} {value!r}")
        return value

    def quantity(
        self,
        base: str,
        units: dict[str, float],
        *,
        required=False,
        positive=False,
        lo=None,
        hi=None,
    ):
        """A number given under exactly one of ``base + suffix``; returned in SI."""
        keys = [base + s for s in units if base + s in self.data]
        if len(keys) > 1:
            raise self.err(None, f"give only one of {', '.join(keys)}")
        if not keys:
            if required:
                raise self.err(None, f"missing {' or '.join(base + s for s in units)}")
            return None
        key = keys[0]
        unit = key[len(base) :]
        factor = units[unit]
        value = self.get(key, float) * factor
        if hi is None:
            hi = MAX_TIME_S if units is _TIME else (MAX_LENGTH_M if units is _LENGTH else None)
        if positive and value <= 0.0:
            raise self.err(key, f"must be positive, got {self.data[key]}")
        lo_u = -hi if lo is None and hi is not None and not positive else lo
        if lo_u is not None and value < lo_u or hi is not None and value > hi:
            lo_s = f"{lo_u / factor:g}" if lo_u is not None else ""
            lo_s = "0 (excluded)" if positive else lo_s
            hi_s = f"{hi / factor:g}" if hi is not None else ""
            raise self.err(
                key, f"out of range: {self.data[key]}; allowed {lo_s} to {hi_s} {unit.lstrip('_')}"
            )
        return value

    def angle(self, key: str, *, required=False):
        if key not in self.data:
            if required:
                raise self.err(key, "required key is missing")
            return None
        v = self.get(key, float)
        if not -360.0 <= v <= 360.0:
            raise self.err(key, f"angle out of range [-360, 360] deg: {v}")
        return deg_to_rad(v)

    def table(self, key: str) -> _Table:
        self.used.add(key)
        sub = f"{self.where}.{key}" if self.where else key
        return _Table(self.data[key], sub, self.file)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.err(
                unknown[0],
                "unknown key" + (f" (also {', '.join(unknown[1:])})" if len(unknown) > 1 else ""),
            )


def _point(t: _Table) -> tuple[float, float]:
    north = t.quantity("north", _LENGTH, required=True)
    east = t.quantity("east", _LENGTH, required=True)
    t.finish()
    return north, east


def _points(parent: _Table, key: str) -> tuple[tuple[float, float], ...]:
    value = parent.get(key, list, required=True)
    if len(value) == 0:
        raise parent.err(key, "needs at least one point")
    return tuple(
        _point(_Table(p, f"{parent.where}.{key}[{i}]", parent.file)) for i, p in enumerate(value)
    )


def _default_chart_defaults(chart: str):
    """(start, goal) as (north, east) from the chart module's named area."""
    from smasv_mj.chart import load  # lazy: charts are big, most scenarios never need this

    c = load(chart)
    if c.default_start is None or c.default_goal is None:
        raise ValueError(f"chart {chart!r} has no default start/goal")
    (xs, ys), (xg, yg) = c.default_start, c.default_goal
    return (float(ys), float(xs)), (float(yg), float(xg))


def _bearing_to(a: tuple[float, float], b: tuple[float, float]) -> float:
    return wrap_to_2pi(math.atan2(b[1] - a[1], b[0] - a[0]))


def list_scenarios() -> list[str]:
    """Names of the shipped scenario files (stem of ``scenarios/*.toml``)."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def scenario_path(name_or_path) -> Path:
    """Path of a shipped scenario name or of a file path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return SCENARIO_DIR / f"{name_or_path}.toml"


def load_scenario(
    name_or_path,
    *,
    chart_defaults: Callable[[str], tuple[tuple[float, float], tuple[float, float]]] | None = None,
) -> Scenario:
    """Load and validate a scenario file (a shipped name or a path).

    Args:
        name_or_path: ``"env3_colregs"`` or a path to a ``.toml`` file.
        chart_defaults: ``chart_name -> ((start_n, start_e), (goal_n, goal_e))`` used when the
            file leaves own ship's start out; default: the chart module's named area.
    """
    path = scenario_path(name_or_path)
    if not path.exists() and not path.is_symlink():
        raise ScenarioError(f"{path}: no such scenario file")
    data = read_toml(path, "scenario file", ScenarioError)
    return parse_scenario(data, name=path.stem, path=path, chart_defaults=chart_defaults)


def parse_scenario(
    data: dict,
    *,
    name: str = "scenario",
    path: Path | None = None,
    chart_defaults=None,
) -> Scenario:
    """Validate an already-parsed TOML document (see :func:`load_scenario`)."""
    file = str(path) if path is not None else f"<{name}>"
    top = _Table(data, "", file)
    name = top.get("name", str, name)
    if not _NAME.match(name):
        raise top.err("name", f"must be snake_case ([a-z][a-z0-9_]*), got {name!r}")
    description = top.get("description", str, "")
    chart = top.get("chart", str, required=True)
    known = known_charts()
    if chart not in known:
        raise top.err("chart", f"unknown chart {chart!r}; known: {', '.join(known)}")
    safe = top.quantity("safe_distance", _LENGTH, positive=True)
    safe = SAFE_DISTANCE_M if safe is None else safe
    time_limit = top.quantity("time_limit", _TIME, positive=True)
    # The no-target twin evaluation writes (smasv_mj.evaluation.scenario_files.without_targets)
    # names the scenario it came from: its time limit was checked there, against the targets'
    # CPAs, and it must stay the same for the twin to be the same episode.
    twin_of = top.get("counterfactual_of", str, "")

    bounds = None
    if chart == OPEN_SEA:
        if not top.has("bounds"):
            raise top.err("bounds", 'required for chart = "open_sea" (the sea area\'s box)')
        b = top.table("bounds")
        n0 = b.quantity("north_min", _LENGTH, required=True)
        n1 = b.quantity("north_max", _LENGTH, required=True)
        e0 = b.quantity("east_min", _LENGTH, required=True)
        e1 = b.quantity("east_max", _LENGTH, required=True)
        b.finish()
        if not (n0 < n1 and e0 < e1):
            raise b.err(None, "needs north_min < north_max and east_min < east_max")
        bounds = (n0, n1, e0, e1)
    elif top.has("bounds"):
        raise top.err("bounds", f'only for chart = "open_sea"; {chart!r} has its own extent')

    def inside(pt, t: _Table, key: str) -> None:
        if bounds is not None and not (
            bounds[0] <= pt[0] <= bounds[1] and bounds[2] <= pt[1] <= bounds[3]
        ):
            raise t.err(
                key,
                f"(north, east) = ({pt[0]:.0f}, {pt[1]:.0f}) m is outside the bounds: allowed "
                f"north {bounds[0]:.0f}..{bounds[1]:.0f} m, "
                f"east {bounds[2]:.0f}..{bounds[3]:.0f} m",
            )

    # Own ship.
    own_t = top.table("own") if top.has("own") else _Table({}, "own", file)
    if not top.has("own"):
        top.used.add("own")
    start_from_chart = not own_t.has("start")
    if start_from_chart:
        if chart == OPEN_SEA:
            raise own_t.err("start", "required on open_sea (no chart defaults)")
        if own_t.has("goal") or own_t.has("route"):
            raise own_t.err("start", "give start too when giving goal or route")
        lookup = chart_defaults or _default_chart_defaults
        try:
            start, goal = lookup(chart)
        except Exception as exc:  # noqa: BLE001 - report any chart failure with the file name
            raise own_t.err(
                "start", f"not given and chart {chart!r} defaults unavailable: {exc}"
            ) from exc
        route = (tuple(goal),)
    else:
        start = _point(own_t.table("start"))
        inside(start, own_t, "start")
        if own_t.has("goal") == own_t.has("route"):
            raise own_t.err(None, "give exactly one of goal or route")
        route = (_point(own_t.table("goal")),) if own_t.has("goal") else _points(own_t, "route")
        for i, pt in enumerate(route):
            inside(pt, own_t, "goal" if own_t.has("goal") else f"route[{i}]")
    heading = own_t.angle("heading_deg")
    heading = _bearing_to(start, route[0]) if heading is None else wrap_to_2pi(heading)
    own_speed = own_t.quantity("speed", _SPEED, positive=True, hi=MAX_SPEED_MS)
    own_speed = DEFAULT_SPEED_MS if own_speed is None else own_speed
    own_t.finish()
    own_state = ShipState(start[0], start[1], heading, own_speed)
    own = OwnShip(own_state, route[-1], route, start_from_chart)

    # Targets.
    targets = []
    raw_targets = top.get("targets", list, [])
    for i, raw in enumerate(raw_targets):
        t = _Table(raw, f"targets[{i}]", file)
        targets.append(_target(t, own_state, inside))
    names = [t.name for t in targets]
    for n in names:
        if names.count(n) > 1 or n == "own":
            raise top.err("targets", f"target name {n!r} is used twice or is reserved")

    obstacles = []
    for i, raw in enumerate(top.get("obstacles", list, [])):
        o = _Table(raw, f"obstacles[{i}]", file)
        oname = o.get("name", str, f"ob{i + 1:02d}")
        if not _NAME.match(oname):
            raise o.err("name", f"must be snake_case, got {oname!r}")
        pt = (
            o.quantity("north", _LENGTH, required=True),
            o.quantity("east", _LENGTH, required=True),
        )
        inside(pt, o, "north")
        radius = o.quantity("radius", _LENGTH, required=True, positive=True)
        o.finish()
        obstacles.append(Obstacle(oname, pt[0], pt[1], radius))
    top.finish()
    if twin_of and targets:
        raise top.err(
            "counterfactual_of",
            "marks a no-target twin (written by evaluation); this file has targets",
        )
    _check_placements(top, own_t, own, targets, obstacles, time_limit, twin=bool(twin_of))
    return Scenario(
        name,
        path,
        description,
        chart,
        bounds,
        safe,
        time_limit,
        own,
        tuple(targets),
        tuple(obstacles),
    )


def _check_placements(
    top, own_t, own: OwnShip, targets, obstacles, time_limit, twin: bool = False
) -> None:
    """Refuse set-ups that cannot run: a start on its goal, a repeated route point, a ship or
    a goal on or inside an obstacle, a time limit in which neither the goal nor any encounter
    can be reached."""
    start = (own.initial.north, own.initial.east)
    if not own.start_from_chart:
        pts = (start, *own.route)
        for i in range(1, len(pts)):
            if math.dist(pts[i - 1], pts[i]) < _MIN_LEG_M:
                key = "goal" if own_t.has("goal") else f"route[{i - 1}]"
                raise own_t.err(key, f"repeats the point before it; legs must be >= {_MIN_LEG_M} m")
        d = math.dist(start, own.goal)
        if d < MIN_START_GOAL_M:
            key = "goal" if own_t.has("goal") else f"route[{len(own.route) - 1}]"
            raise own_t.err(
                key,
                f"{d:.0f} m from the start; allowed at least {MIN_START_GOAL_M:.0f} m "
                "(the goal radius, 0.1 nm)",
            )
    ships = [("own ship", start, own.initial.heading)]
    ships += [
        (f"target {t.name!r}", (t.initial.north, t.initial.east), t.initial.heading)
        for t in targets
    ]
    for i, (a, pa, psi_a) in enumerate(ships):
        for j, (b, pb, psi_b) in enumerate(ships[i + 1 :], start=i + 1):
            gap = hull_gap_m(pa, psi_a, pb, psi_b)
            if gap < START_CLEARANCE_M:
                raise top.err(
                    f"targets[{j - 1}]",
                    f"{b} starts {math.dist(pa, pb):.0f} m from {a} (centre to centre), its "
                    f"hull {max(gap, 0.0):.0f} m from the other's; allowed at least "
                    f"{START_CLEARANCE_M:.0f} m between the hulls ({HULL_LENGTH_M:.0f} m by "
                    f"{HULL_BEAM_M:.0f} m at the start headings): closer, they collide at the "
                    "first step",
                )
    for i, t in enumerate(targets):
        where = _Table({}, f"targets[{i}]", top.file)
        onward = t.route or ((t.goal,) if t.goal is not None else ())
        pts = ((t.initial.north, t.initial.east), *onward)
        for j in range(1, len(pts)):
            if math.dist(pts[j - 1], pts[j]) < _MIN_LEG_M:
                key = f"route[{j - 1}]" if t.route else "goal"
                raise where.err(
                    key,
                    f"({pts[j][0]:.0f}, {pts[j][1]:.0f}) m repeats the point before it "
                    f"(the target's start for the first); legs must be >= {_MIN_LEG_M} m",
                )
    for i, o in enumerate(obstacles):
        where = _Table({}, f"obstacles[{i}]", top.file)
        ships = [("own ship's start", start), ("own ship's goal", own.goal)]
        ships += [(f"target {t.name!r}", (t.initial.north, t.initial.east)) for t in targets]
        for what, pt in ships:
            if math.dist(pt, (o.north, o.east)) <= o.radius:
                raise where.err(
                    None,
                    f"{o.name} (radius {o.radius:.0f} m) covers {what} at (north, east) = "
                    f"({pt[0]:.0f}, {pt[1]:.0f}) m; it must lie outside the cylinder",
                )
    if time_limit is None:
        return
    tl_key = next((k for k in ("time_limit_s", "time_limit_min") if top.has(k)), "time_limit")
    if time_limit < MIN_TIME_LIMIT_S:
        raise top.err(tl_key, f"{time_limit:g} s; allowed at least {MIN_TIME_LIMIT_S:g} s")
    if twin:  # checked against its original's targets (parse_scenario)
        return
    pts = (start, *own.route)
    to_goal = sum(math.dist(pts[i - 1], pts[i]) for i in range(1, len(pts))) / own.initial.speed
    tcpas = [cpa(own.initial, t.initial)[1] for t in targets]
    last_cpa = max((tc for tc in tcpas if tc > 0), default=None)
    first = to_goal if last_cpa is None else min(to_goal, last_cpa)
    if time_limit < first:
        raise top.err(
            tl_key,
            f"{time_limit:g} s is too short: own ship needs {to_goal:.0f} s to the goal at "
            f"{own.initial.speed:.2f} m/s"
            + (f" and the last encounter's CPA is at {first:.0f} s" if first < to_goal else "")
            + f"; allowed at least {first:.0f} s",
        )


def _target(t: _Table, own: ShipState, inside) -> TargetShip:
    name = t.get("name", str, required=True)
    if not _NAME.match(name):
        raise t.err("name", f"must be snake_case ([a-z][a-z0-9_]*), got {name!r}")
    behaviour = t.get("behaviour", str, required=True)
    if behaviour not in BEHAVIOURS:
        raise t.err("behaviour", f"unknown behaviour {behaviour!r}; known: {', '.join(BEHAVIOURS)}")
    label = t.get("label", str)
    if label is not None:
        try:
            label = Encounter(label)
        except ValueError:
            known = ", ".join(e.value for e in Encounter)
            raise t.err("label", f"unknown encounter {label!r}; known: {known}") from None
    speed = t.quantity("speed", _SPEED, required=True, positive=True, hi=MAX_SPEED_MS)
    course = t.angle("course_deg")
    route = _points(t, "route") if t.has("route") else None
    goal = _point(t.table("goal")) if t.has("goal") else None

    forms = [k for k in ("position", "bearing_deg", "aspect_deg") if t.has(k)]
    if len(forms) != 1:
        raise t.err(
            None,
            "give exactly one of position, bearing_deg or aspect_deg"
            + (f" (got {', '.join(forms)})" if forms else ""),
        )
    rng = t.quantity("range", _LENGTH, positive=True)
    tcpa = t.quantity("tcpa", _TIME, positive=True)
    dcpa = t.quantity("dcpa", _LENGTH)
    closing = t.get("closing", str)
    form = forms[0]
    try:
        if form == "position":
            for k, v in (("range", rng), ("tcpa", tcpa), ("dcpa", dcpa), ("closing", closing)):
                if v is not None:
                    raise t.err(k, "only with bearing_deg or aspect_deg")
            pn, pe = _point(t.table("position"))
            if course is None:
                if route is None:
                    raise t.err("course_deg", "required with position (unless a route is given)")
                course = _bearing_to((pn, pe), route[0])
            initial = ShipState(pn, pe, wrap_to_2pi(course), speed)
        else:
            angle = t.angle(form, required=True)
            if (rng is None) == (tcpa is None):
                raise t.err(form, "give exactly one of range_m/range_nm or tcpa_s/tcpa_min with it")
            solved = course is None
            if not solved and (dcpa is not None or closing is not None):
                raise t.err(
                    "dcpa" if dcpa is not None else "closing",
                    "only when course_deg is left out (collision course solved)",
                )
            if closing is not None and form != "bearing_deg":
                raise t.err("closing", "only with bearing_deg")
            if rng is not None:
                if solved:
                    raise t.err("course_deg", "required with range_m/range_nm")
                fn = (
                    placement.place_bearing_range
                    if form == "bearing_deg"
                    else placement.place_aspect_range
                )
                initial = fn(own, angle, rng, course, speed)
            elif not solved:
                fn = (
                    placement.place_bearing_tcpa
                    if form == "bearing_deg"
                    else placement.place_aspect_tcpa
                )
                initial = fn(own, angle, tcpa, course, speed)
            elif form == "bearing_deg":
                initial = placement.place_collision_bearing(
                    own, angle, tcpa, speed, dcpa_m=dcpa or 0.0, closing=closing or "fast"
                )
            else:
                initial = placement.place_collision_aspect(
                    own, angle, tcpa, speed, dcpa_m=dcpa or 0.0
                )
    except placement.PlacementError as exc:
        raise t.err(form, str(exc)) from None
    inside((initial.north, initial.east), t, form)
    if behaviour == "route" and route is None:
        raise t.err("route", 'required for behaviour = "route"')
    if behaviour == "policy" and goal is None and route is None:
        raise t.err("goal", 'behaviour = "policy" needs a goal or a route')
    if behaviour == "constant_course" and route is not None:
        raise t.err("route", 'not used by behaviour = "constant_course" (use "route")')
    t.finish()
    return TargetShip(
        name=name,
        initial=initial,
        behaviour=behaviour,
        label=label,
        encounter_angle=relative_bearing(own, initial),
        route=route,
        goal=goal if goal is not None else (route[-1] if route else None),
    )


def make_behaviour(
    target: TargetShip,
    *,
    policy: Callable | None = None,
    observation_fn: Callable[[float, ShipState, Sequence[ShipState]], object] | None = None,
    autopilot: HeadingAutopilot | None = None,
) -> Behaviour:
    """The behaviour object for a scenario's target ship.

    ``policy`` and ``observation_fn`` are required for ``behaviour = "policy"``.
    """
    autopilot = autopilot if autopilot is not None else HeadingAutopilot()
    if target.behaviour == "policy":
        if policy is None or observation_fn is None:
            raise ValueError(
                f"target {target.name!r} is policy-driven: give policy, observation_fn"
            )
        return PolicyDriven(policy, observation_fn)
    if target.route is not None:
        start = (target.initial.north, target.initial.east)
        base = WaypointRoute((start, *target.route), autopilot)
    else:
        base = ConstantCourse(target.initial.heading, autopilot)
    if target.behaviour in ("constant_course", "route"):
        return base
    if target.behaviour == "rule_following":
        return RuleFollowing(base)
    return NonCompliant(base)


def scenario_chart(scenario: Scenario, *, cell_m: float | None = None):
    """The :class:`smasv_mj.chart.Chart` a scenario runs on, with every placement checked on it.

    A named area is loaded by :func:`smasv_mj.chart.load`; ``open_sea`` becomes a chart with no
    land over the scenario's bounds (world x = east, y = north), 100 m cells by default. Own
    ship's start, goal and route, every target ship's start, goal and route must lie on the
    chart on navigable water, and every obstacle's centre on the chart
    (:class:`ScenarioError` naming the file and the key otherwise).
    """
    import shapely  # lazy: the chart stack is not needed to read a scenario

    from smasv_mj.chart import Chart, ChartError, load

    file = str(scenario.path) if scenario.path is not None else f"<{scenario.name}>"
    try:
        if scenario.chart != OPEN_SEA:
            chart = load(scenario.chart) if cell_m is None else load(scenario.chart, cell_m=cell_m)
        else:
            n0, n1, e0, e1 = scenario.bounds
            empty = shapely.Polygon()
            chart = Chart.from_geometry(
                scenario.name,
                bounds_xy=(e0, n0, e1, n1),
                cell_m=100.0 if cell_m is None else cell_m,
                land=empty,
                forbidden=empty,
                provenance={"source": "open_sea scenario bounds; no land"},
                title="Open sea",
            )
    except ChartError as exc:
        key = "chart" if scenario.chart != OPEN_SEA else "bounds"
        raise ScenarioError(f"{file}: {key}: {exc}") from None
    check_on_chart(scenario, chart)
    return chart


def check_on_chart(scenario: Scenario, chart) -> None:
    """ScenarioError unless every ship position, goal and route point is on the chart on
    navigable water (not on land, in shallows or a charted hazard) and every obstacle's centre
    is on the chart."""
    file = str(scenario.path) if scenario.path is not None else f"<{scenario.name}>"
    x0, y0, x1, y1 = chart.bounds_xy
    extent = f"north {y0:.0f}..{y1:.0f} m, east {x0:.0f}..{x1:.0f} m"

    def where(key: str, pt, *, water: bool = True) -> None:
        n, e = pt
        if not (x0 <= e <= x1 and y0 <= n <= y1):
            raise ScenarioError(
                f"{file}: {key}: (north, east) = ({n:.0f}, {e:.0f}) m is off the chart "
                f"{scenario.chart!r}: allowed {extent}"
            )
        if water and not chart.navigable_xy(e, n):
            raise ScenarioError(
                f"{file}: {key}: (north, east) = ({n:.0f}, {e:.0f}) m is not on navigable water "
                f"of {scenario.chart!r} (land, shallows or a charted hazard)"
            )

    own = scenario.own
    start_key = "own.start (the chart's default)" if own.start_from_chart else "own.start"
    where(start_key, (own.initial.north, own.initial.east))
    for i, pt in enumerate(own.route):
        key = "own.goal" if len(own.route) == 1 else f"own.route[{i}]"
        where(key, pt)
    for i, t in enumerate(scenario.targets):
        where(f"targets[{i}] ({t.name}) start", (t.initial.north, t.initial.east))
        for j, pt in enumerate(t.route or ()):
            where(f"targets[{i}].route[{j}]", pt)
        if t.goal is not None:
            where(f"targets[{i}].goal", t.goal)
    for i, o in enumerate(scenario.obstacles):
        where(f"obstacles[{i}]", (o.north, o.east), water=False)
    # Own ship and route-following targets sail straight legs between their points: a leg over
    # land would run the ship aground however well it is steered.
    import numpy as np

    from smasv_mj.planning.route import line_of_sight

    blocked = np.asarray(chart.grid, dtype=bool)

    def legs(key: str, start, route) -> None:
        pts = (start, *route)
        for j in range(1, len(pts)):
            (n0, e0), (n1, e1) = pts[j - 1], pts[j]
            if not line_of_sight(blocked, (e0, n0), (e1, n1), chart.origin_xy_m, chart.cell_m):
                raise ScenarioError(
                    f"{file}: {key(j - 1)}: the straight leg from (north, east) = ({n0:.0f}, "
                    f"{e0:.0f}) m to ({n1:.0f}, {e1:.0f}) m crosses land or forbidden water of "
                    f"{scenario.chart!r}; add route points that go round it"
                )

    if not own.start_from_chart:
        legs(
            lambda j: "own.goal" if len(own.route) == 1 else f"own.route[{j}]",
            (own.initial.north, own.initial.east),
            own.route,
        )
    for i, t in enumerate(scenario.targets):
        if t.route:
            legs(
                lambda j, i=i: f"targets[{i}].route[{j}]",
                (t.initial.north, t.initial.east),
                t.route,
            )
