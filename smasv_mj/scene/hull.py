"""The SMASV hull as an MJCF fragment for multi-ship scenes.

The single source of truth is ``assets/mjcf/smasv/smasv.xml`` (numbers and their sources in
the README beside it). :func:`hull_xml` parses it, prefixes every name with ``{name}/`` and
places the hull at a world position and NED heading, so a scene compiler can put the own
ship and any number of target ships (each a full-dynamics hull) into one ``<mujoco>``.

Collision bits (document of record, also in the model README): hull geom ``contype=2``,
``conaffinity=3``; so hulls touch other hulls, and any obstacle with ``contype=1`` (e.g. the
scene's cylinders, ``conaffinity=0``). Water and islands should use ``contype=0``,
``conaffinity=0``: grounding comes from the chart raster, not MuJoCo contacts.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from smasv_mj.resources import data_file
from smasv_mj.units import heading_to_yaw, nm_to_m

HULL_MJCF_PATH = data_file("mjcf", "smasv", "smasv.xml")
"""Path of the hull MJCF (the single source of truth)."""

N_BEAMS = 24
"""Number of lidar beams (rangefinders) per hull."""
BEAM_SPACING_RAD = math.radians(15.0)
"""Angle between neighbouring beams, clockwise seen from above, rf_00 straight ahead."""


def beam_hull_extent_m() -> np.ndarray:
    """(24,) distance from the beams' origin to the edge of the collision box along each beam,
    metres (58 m ahead and astern, 9 m abeam): subtracted from a range it gives the gap
    between the hull and what the beam hit, along the beam (a broad obstacle off the beam's
    axis can come nearer elsewhere: the smallest gap over the 24 beams is an estimate).

    Read from the MJCF (the ``hull`` box geom and the ``rf_`` sites), not restated; the
    sites must sit on the hull's centre line, inside the box, for the gap to mean that.
    """
    root = _load_root()
    body = root.find("worldbody/body")
    geom = next(g for g in body.iter("geom") if g.get("name") == "hull")
    half = [float(v) for v in geom.get("size").split()]
    gx, gy, _ = (float(v) for v in geom.get("pos", "0 0 0").split())
    site = next(s for s in body.iter("site") if s.get("name") == "rf_00")
    sx, sy, _ = (float(v) for v in site.get("pos").split())
    # from the beam origin, the box spans [x0 - a, x0 + a] forward and [y0 - b, y0 + b] to port
    x0, y0 = gx - sx, gy - sy
    a, b = half[0], half[1]
    if not (abs(x0) < a and abs(y0) < b):
        raise ValueError("the lidar sites must lie inside the hull's collision box")
    theta = np.arange(N_BEAMS) * BEAM_SPACING_RAD  # clockwise from the bow: body (cos, -sin)
    dx, dy = np.cos(theta), -np.sin(theta)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 0, (x0 + a) / dx, np.where(dx < 0, (x0 - a) / dx, np.inf))
        ty = np.where(dy > 0, (y0 + b) / dy, np.where(dy < 0, (y0 - b) / dy, np.inf))
    return np.minimum(tx, ty)


# Attributes whose value names another element (and therefore needs the prefix too).
_REFERENCE_ATTRS = ("site", "joint", "body", "geom", "tendon", "objname", "childclass", "class")


@dataclass(frozen=True)
class HullMjcf:
    """One hull as MJCF text fragments, every name prefixed with ``{name}/``.

    Attributes:
        body: a ``<body>`` element string for ``<worldbody>``.
        sensor: the ``<sensor>`` children (24 rangefinders), empty without lidar.
        extra: other top-level sections it needs (``<actuator>`` with the rudder).
    """

    body: str
    sensor: str
    extra: str


def _load_root() -> ET.Element:
    return ET.parse(HULL_MJCF_PATH).getroot()


def _prefix_names(elem: ET.Element, prefix: str) -> None:
    for e in elem.iter():
        if "name" in e.attrib:
            e.set("name", prefix + e.get("name"))
        for attr in _REFERENCE_ATTRS:
            if attr in e.attrib:
                e.set(attr, prefix + e.get(attr))


def _fmt(x: float) -> str:
    return repr(float(x))


def hull_xml(
    name: str,
    x_m: float,
    y_m: float,
    heading_rad: float,
    *,
    lidar: bool = True,
    lidar_range_m: float = nm_to_m(3.5),
) -> HullMjcf:
    """The hull named ``name`` at world ``(x_m, y_m)`` (ENU metres) and NED heading (rad).

    Args:
        name: ship name, the prefix of every element (``own``, ``ts01``, ...); no ``/``.
        x_m: world east position of the hull origin (midships, waterline), metres.
        y_m: world north position, metres.
        heading_rad: NED heading, clockwise from north, radians.
        lidar: include the 24 rangefinders (sites stay either way).
        lidar_range_m: rangefinder cutoff (the radar radius), metres; a hit beyond reads it.

    Returns:
        HullMjcf with the body, sensor and extra fragments.
    """
    if not name or "/" in name or any(c.isspace() for c in name):
        raise ValueError(f"ship name must be non-empty without '/' or spaces, got {name!r}")
    for label, value in (("x_m", x_m), ("y_m", y_m), ("heading_rad", heading_rad)):
        if not math.isfinite(value):
            raise ValueError(f"{label} must be finite, got {value!r}")
    if not (math.isfinite(lidar_range_m) and lidar_range_m > 0.0):
        raise ValueError(f"lidar_range_m must be positive and finite, got {lidar_range_m!r}")

    root = _load_root()
    prefix = f"{name}/"
    body = copy.deepcopy(root.find("worldbody/body"))
    _prefix_names(body, prefix)
    z_m = float(body.get("pos", "0 0 0").split()[2])
    body.set("pos", f"{_fmt(x_m)} {_fmt(y_m)} {_fmt(z_m)}")
    half_yaw = 0.5 * heading_to_yaw(heading_rad)
    body.set("quat", f"{_fmt(math.cos(half_yaw))} 0 0 {_fmt(math.sin(half_yaw))}")

    extra_parts = []
    actuator = root.find("actuator")
    if actuator is not None:
        actuator = copy.deepcopy(actuator)
        _prefix_names(actuator, prefix)
        extra_parts.append(ET.tostring(actuator, encoding="unicode"))

    sensor_parts = []
    if lidar:
        sensor = copy.deepcopy(root.find("sensor"))
        _prefix_names(sensor, prefix)
        for rf in sensor.iter("rangefinder"):
            rf.set("cutoff", _fmt(lidar_range_m))
            rf.tail = None
            sensor_parts.append(ET.tostring(rf, encoding="unicode"))
    return HullMjcf(
        body=ET.tostring(body, encoding="unicode"),
        sensor="".join(sensor_parts),
        extra="".join(extra_parts),
    )


def single_hull_scene_xml(
    name: str = "own",
    *,
    lidar: bool = True,
    lidar_range_m: float = nm_to_m(3.5),
    timestep_s: float = 0.05,
    extra_worldbody: str = "",
    ships: tuple[tuple[str, float, float, float], ...] | None = None,
) -> str:
    """A minimal open-water scene (no chart) with one or more hulls, for trials and tests.

    Args:
        name: ship name when ``ships`` is None (one hull at the origin heading north).
        lidar: include rangefinders.
        lidar_range_m: rangefinder cutoff, metres.
        timestep_s: physics timestep, seconds.
        extra_worldbody: extra MJCF inserted in ``<worldbody>`` (e.g. cylinders).
        ships: ``(name, x_m, y_m, heading_rad)`` tuples; overrides ``name``.

    Returns:
        A complete MJCF string.
    """
    specs = ships if ships is not None else ((name, 0.0, 0.0, 0.0),)
    parts = [hull_xml(n, x, y, h, lidar=lidar, lidar_range_m=lidar_range_m) for n, x, y, h in specs]
    bodies = "".join(p.body for p in parts)
    sensors = "".join(p.sensor for p in parts)
    extras = "".join(p.extra for p in parts)
    sensor_block = f"<sensor>{sensors}</sensor>" if sensors else ""
    return (
        '<mujoco model="smasv_open_water">'
        f'<option timestep="{_fmt(timestep_s)}" integrator="Euler"/>'
        f"<worldbody>{bodies}{extra_worldbody}</worldbody>"
        f"{extras}{sensor_block}</mujoco>"
    )
