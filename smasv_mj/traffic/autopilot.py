"""Heading autopilot and line-of-sight guidance for target ships (pure).

Every target ship is a full-dynamics hull (the same hull as own ship) steered by a rudder
command; these are the controllers that produce that command.

PD heading autopilot, ``delta = clip(Kp e - Kd r, +-delta_max)`` with ``e = wrap(psi_d - psi)``
and ``r`` the yaw rate (positive to starboard; a positive rudder turns to starboard, as in
:mod:`smasv_mj.hydro`). Gains by pole placement on Nomoto's first-order model
``T r_dot + r = K delta`` (Fossen 2021, ch. 15.3): the closed loop is
``T psi'' + (1 + K Kd) psi' + K Kp psi = K Kp psi_d``, so

    Kp = omega_n^2 T / K,    Kd = (2 zeta omega_n T - 1) / K.

With K = 0.1 1/s and T = 30 s (a 116 m ship at 12 kn: K' = K L/U ~ 1.9, T' = T U/L ~ 1.6,
typical single-screw values) and omega_n = 0.05 rad/s, zeta = 0.9: Kp = 0.75, Kd = 17 s. A 10 deg
heading error asks for 7.5 deg of rudder. The yaw rate is estimated by differencing the heading
between calls, because the behaviour interface passes headings, not rates.

LOS guidance (Fossen 2021, ch. 12.4, lookahead-based): for the segment from ``p_k`` to
``p_k+1`` with path angle ``alpha`` (clockwise from north) and cross-track error
``e = -(n - n_k) sin(alpha) + (e - e_k) cos(alpha)`` (positive to starboard of the path),
``psi_d = alpha - atan(e / Delta)``; the waypoint switches when the ship is within the
acceptance radius of ``p_k+1`` or past it along the track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasv_mj.hydro.parameters import LENGTH_M as HULL_LENGTH_M
from smasv_mj.units import deg_to_rad, wrap_to_pi

NOMOTO_K = 0.1
"""Design value of Nomoto's gain K, 1/s (see module docstring)."""
NOMOTO_T = 30.0
"""Design value of Nomoto's time constant T, s."""


def pd_gains(
    omega_n: float = 0.05, zeta: float = 0.9, K: float = NOMOTO_K, T: float = NOMOTO_T
) -> tuple[float, float]:
    """(Kp, Kd) placing the Nomoto closed loop at ``omega_n`` (rad/s) with damping ``zeta``."""
    return omega_n**2 * T / K, (2.0 * zeta * omega_n * T - 1.0) / K


_KP, _KD = pd_gains()


@dataclass
class HeadingAutopilot:
    """PD heading autopilot with saturation. Keeps the previous heading for the rate estimate."""

    kp: float = _KP
    kd: float = _KD
    max_rudder_rad: float = deg_to_rad(35.0)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the rate estimate."""
        self._last: tuple[float, float] | None = None
        self._rate = 0.0

    def yaw_rate(self, t_s: float, heading: float) -> float:
        """Yaw-rate estimate from the heading at successive calls, rad/s."""
        if self._last is not None:
            dt = t_s - self._last[0]
            if dt > 0.0:
                self._rate = wrap_to_pi(heading - self._last[1]) / dt
        self._last = (t_s, heading)
        return self._rate

    def command(self, t_s: float, heading: float, heading_desired: float) -> float:
        """Rudder command, rad (positive to starboard)."""
        r = self.yaw_rate(t_s, heading)
        e = wrap_to_pi(heading_desired - heading)
        delta = self.kp * e - self.kd * r
        return float(min(self.max_rudder_rad, max(-self.max_rudder_rad, delta)))


class LineOfSight:
    """Lookahead LOS guidance along a polyline of (north, east) waypoints in metres."""

    def __init__(
        self,
        waypoints,
        *,
        lookahead_m: float = 4.0 * HULL_LENGTH_M,
        acceptance_radius_m: float = 2.0 * HULL_LENGTH_M,
    ) -> None:
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2:
            raise ValueError("waypoints must be an (n >= 2, 2) array of north, east in metres")
        if lookahead_m <= 0.0 or acceptance_radius_m <= 0.0:
            raise ValueError("lookahead_m and acceptance_radius_m must be positive")
        self.waypoints = wp
        self.lookahead_m = lookahead_m
        self.acceptance_radius_m = acceptance_radius_m
        self.reset()

    def reset(self) -> None:
        """Start again at the first segment."""
        self.segment = 0

    @property
    def finished(self) -> bool:
        """Whether the last waypoint has been reached."""
        return self.segment >= len(self.waypoints) - 1

    def desired_heading(self, north: float, east: float) -> float:
        """Desired heading at the given position, rad; advances the segment when due."""
        while not self.finished:
            a, b = self.waypoints[self.segment], self.waypoints[self.segment + 1]
            alpha = math.atan2(b[1] - a[1], b[0] - a[0])
            seg_len = math.hypot(b[0] - a[0], b[1] - a[1])
            along = (north - a[0]) * math.cos(alpha) + (east - a[1]) * math.sin(alpha)
            if math.hypot(b[0] - north, b[1] - east) < self.acceptance_radius_m or along > seg_len:
                self.segment += 1
                continue
            cross = -(north - a[0]) * math.sin(alpha) + (east - a[1]) * math.cos(alpha)
            return alpha - math.atan(cross / self.lookahead_m)
        a, b = self.waypoints[-2], self.waypoints[-1]
        return math.atan2(b[1] - a[1], b[0] - a[0])
