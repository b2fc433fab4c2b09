"""Fossen's 3-DOF manoeuvring model, the MMG rudder and the steering gear (pure numpy).

Equations (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed.,
ch. 6; Cui et al. 2023 eq. 1-6)::

    eta_dot = R(psi) nu
    (M_RB + M_A) nu_dot + (C_RB(nu) + C_A(nu)) nu + (D_L + D_NL(nu)) nu = tau

``eta = [north, east, psi]`` (NED, psi clockwise from north), ``nu = [u, v, r]`` (body frame:
u forward, v starboard, r starboard-positive). ``tau = [X, Y, N]`` holds the propeller and the
rudder. The rudder is the MMG model of Yasukawa & Yoshimura (2015, J. Mar. Sci. Technol.
20:37-52, eq. 13-14, 35-41). A positive rudder angle turns the ship to starboard.

The right-hand side :func:`ship_rhs` is pure; integrators live elsewhere (``smasv_mj.sim`` for
MuJoCo, :func:`reference_rhs` for scipy's ``solve_ivp``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from smasv_mj.hydro.parameters import HullParameters


def rotation(psi: float) -> np.ndarray:
    """R(psi): body (u, v) to NED (north, east), yaw passed through (Fossen eq. 2.26)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def M_RB(p: HullParameters) -> np.ndarray:
    """Rigid-body mass matrix about CO (Fossen eq. 6.7, 3 DOF), SI."""
    m, xg = p.mass_kg, p.x_g_m
    return np.array([[m, 0.0, 0.0], [0.0, m, m * xg], [0.0, m * xg, p.inertia_z_kgm2]])


def M_A(p: HullParameters) -> np.ndarray:
    """Added-mass matrix (Fossen eq. 6.51, 3 DOF), SI."""
    return -np.array([[p.X_udot, 0.0, 0.0], [0.0, p.Y_vdot, p.Y_rdot], [0.0, p.N_vdot, p.N_rdot]])


def C_RB(nu, p: HullParameters) -> np.ndarray:
    """Rigid-body Coriolis-centripetal matrix (Fossen eq. 6.99, skew-symmetric), SI."""
    u, v, r = nu
    m, xg = p.mass_kg, p.x_g_m
    return np.array(
        [[0.0, 0.0, -m * (xg * r + v)], [0.0, 0.0, m * u], [m * (xg * r + v), -m * u, 0.0]]
    )


def C_A(nu, p: HullParameters) -> np.ndarray:
    """Added-mass Coriolis-centripetal matrix (Fossen eq. 6.100, skew-symmetric), SI."""
    u, v, r = nu
    a = p.Y_vdot * v + p.Y_rdot * r
    b = p.X_udot * u
    return np.array([[0.0, 0.0, a], [0.0, 0.0, -b], [-a, b, 0.0]])


def D_L(p: HullParameters) -> np.ndarray:
    """Linear damping matrix at the service speed (Fossen eq. 6.119), SI."""
    return -np.array([[p.X_u, 0.0, 0.0], [0.0, p.Y_v, p.Y_r], [0.0, p.N_v, p.N_r]])


def D_NL(nu, p: HullParameters) -> np.ndarray:
    """Second-order modulus damping matrix (Fossen eq. 6.120, 3 DOF), SI."""
    u, v, r = nu
    au, av, ar = abs(u), abs(v), abs(r)
    return -np.array(
        [
            [p.X_uu * au, 0.0, 0.0],
            [0.0, p.Y_vv * av + p.Y_rv * ar, p.Y_vr * av + p.Y_rr * ar],
            [0.0, p.N_vv * av + p.N_rv * ar, p.N_vr * av + p.N_rr * ar],
        ]
    )


@lru_cache(maxsize=64)
def mass_matrix_inverse(p: HullParameters) -> np.ndarray:
    """(M_RB + M_A)^-1, computed once per parameter set (read-only)."""
    inv = np.linalg.inv(M_RB(p) + M_A(p))
    inv.setflags(write=False)
    return inv


def rudder_inflow(nu, p: HullParameters, thrust_N: float | None = None) -> tuple[float, float]:
    """MMG effective inflow at the rudder ``(u_R, v_R)`` in m/s (Yasukawa eq. 35-39).

    The longitudinal inflow includes the propeller slipstream at the constant thrust; the
    lateral inflow is flow-straightened: ``v_R = -gamma_R (v + l_R r)``. ``thrust_N`` is the
    effective thrust (default: the service thrust).
    """
    u, v, r = float(nu[0]), float(nu[1]), float(nu[2])
    u_p = max(0.0, (1.0 - p.wake_fraction) * u)
    thrust = (p.thrust_N if thrust_N is None else thrust_N) / (1.0 - p.thrust_deduction)
    # u_P sqrt(1 + 8 K_T / (pi J^2)) written without dividing by u_P (finite at u = 0).
    slip = math.sqrt(u_p * u_p + 8.0 * thrust / (math.pi * p.rho * p.propeller_diameter_m**2))
    wash = u_p + p.kappa * (slip - u_p)
    u_r = p.epsilon * math.sqrt(p.eta * wash * wash + (1.0 - p.eta) * u_p * u_p)
    v_r = -p.gamma_R * (v + p.l_R_m * r)
    return u_r, v_r


def rudder_force(nu, delta: float, p: HullParameters, thrust_N: float | None = None) -> np.ndarray:
    """Rudder forces ``[X_R, Y_R, N_R]`` (N, N, N m) at rudder angle ``delta`` (rad, +stbd)."""
    u_r, v_r = rudder_inflow(nu, p, thrust_N)
    alpha = delta - math.atan2(v_r, u_r)
    f_n = 0.5 * p.rho * p.rudder_area_m2 * p.rudder_lift_slope * (u_r * u_r + v_r * v_r)
    f_n *= math.sin(alpha)
    return np.array(
        [
            -(1.0 - p.t_R) * f_n * math.sin(delta),
            -(1.0 + p.a_H) * f_n * math.cos(delta),
            -(p.x_rudder_m + p.a_H * p.x_H_m) * f_n * math.cos(delta),
        ]
    )


def propulsion_force(nu, p: HullParameters, thrust_N: float | None = None) -> np.ndarray:
    """Propeller ``[X_P, 0, 0]``: the effective thrust (default the service thrust), N."""
    return np.array([p.thrust_N if thrust_N is None else thrust_N, 0.0, 0.0])


def tau(nu, delta: float, p: HullParameters, thrust_N: float | None = None) -> np.ndarray:
    """Control forces ``[X, Y, N]``: propeller plus rudder (N, N, N m)."""
    return propulsion_force(nu, p, thrust_N) + rudder_force(nu, delta, p, thrust_N)


def nu_dot(nu, delta: float, p: HullParameters, thrust_N: float | None = None) -> np.ndarray:
    """Body-frame acceleration ``M^-1 (tau - C(nu) nu - D(nu) nu)``, (m/s^2, m/s^2, rad/s^2)."""
    nu = np.asarray(nu, dtype=float)
    c = C_RB(nu, p) + C_A(nu, p)
    d = D_L(p) + D_NL(nu, p)
    return mass_matrix_inverse(p) @ (tau(nu, delta, p, thrust_N) - c @ nu - d @ nu)


def ship_rhs(eta, nu, delta: float, params: HullParameters) -> tuple[np.ndarray, np.ndarray]:
    """Pure right-hand side ``(eta_dot, nu_dot)``; does not modify its inputs.

    Args:
        eta: ``[north_m, east_m, psi_rad]`` (NED).
        nu: ``[u, v, r]`` body frame (m/s, m/s, rad/s).
        delta: actual rudder angle, rad (positive turns to starboard).
        params: the hull.
    """
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    return rotation(float(eta[2])) @ nu, nu_dot(nu, delta, params)


class SteeringGear:
    """Rate-limited steering gear with saturation (SOLAS II-1/29: 35 deg to 30 deg in 28 s).

    ``delta_dot = clip((clip(cmd, +-max) - delta) / T_delta, +-rate)``: a follow-up loop with
    time constant ``T_delta`` inside the rate limit.
    """

    def __init__(self, params: HullParameters):
        self.max_rad = params.max_rudder_rad
        self.rate_rad_s = params.rudder_rate_rad_s
        self.time_constant_s = params.rudder_time_constant_s

    def saturate(self, command_rad: float) -> float:
        """The command clipped to the rudder limits, rad."""
        return min(self.max_rad, max(-self.max_rad, command_rad))

    def rate(self, delta_rad: float, command_rad: float) -> float:
        """Rudder rate for the actual angle and the command, rad/s."""
        want = (self.saturate(command_rad) - delta_rad) / self.time_constant_s
        return min(self.rate_rad_s, max(-self.rate_rad_s, want))

    def step(self, delta_rad: float, command_rad: float, dt_s: float) -> float:
        """Explicit Euler step of the rudder angle (as MuJoCo integrates ``act``), rad."""
        return min(
            self.max_rad, max(-self.max_rad, delta_rad + dt_s * self.rate(delta_rad, command_rad))
        )


def reference_rhs(params: HullParameters, command_rad: float):
    """``f(t, y)`` for scipy's ``solve_ivp`` with ``y = [north, east, psi, u, v, r, delta]``."""
    gear = SteeringGear(params)

    def f(t, y):
        eta_dot, nud = ship_rhs(y[0:3], y[3:6], float(y[6]), params)
        return np.concatenate([eta_dot, nud, [gear.rate(float(y[6]), command_rad)]])

    return f
