"""The same right-hand side as :mod:`smasv_mj.hydro.fossen`, in plain-float arithmetic.

numpy's per-call overhead dominates 3x3 algebra: one step of the numpy model costs ~2x a
MuJoCo step (measured: ~17k steps/s with numpy 3x3 algebra, ~40k with plain floats). The
Python callback uses this form (the C kernel transcribes it); a test holds it equal to the
numpy reference to round-off.
"""

from __future__ import annotations

import math

from smasv_mj.hydro.fossen import M_RB, mass_matrix_inverse
from smasv_mj.hydro.parameters import HullParameters


class ScalarHull:
    """Precomputed coefficients of one hull; methods take and return plain floats."""

    def __init__(self, p: HullParameters):
        self.params = p
        self.m = p.mass_kg
        self.xg = p.x_g_m
        self.Xud, self.Yvd, self.Yrd = p.X_udot, p.Y_vdot, p.Y_rdot
        self.Xu, self.Yv, self.Yr, self.Nv, self.Nr = p.X_u, p.Y_v, p.Y_r, p.N_v, p.N_r
        self.Xuu, self.Yvv, self.Yrv, self.Yvr, self.Yrr = p.X_uu, p.Y_vv, p.Y_rv, p.Y_vr, p.Y_rr
        self.Nvv, self.Nrv, self.Nvr, self.Nrr = p.N_vv, p.N_rv, p.N_vr, p.N_rr
        self.thrust = p.thrust_N
        self.one_minus_w = 1.0 - p.wake_fraction
        self.slip_per_thrust = (
            8.0 / (1.0 - p.thrust_deduction) / (math.pi * p.rho * p.propeller_diameter_m**2)
        )
        # Propulsion: resistance R(U) = a U + b U^2 (D_L, D_NL surge), steady thrust R(U) scaled
        # so that R(U0) gives thrust_N exactly; a P speed controller and a first-order engine.
        self.res_a, self.res_b = -p.X_u, -p.X_uu
        self._res_u0 = p.service_speed_ms * (self.res_a + self.res_b * p.service_speed_ms)
        self.thrust_max = self.steady_thrust(p.max_speed_ms)
        self.speed_gain = p.speed_gain_per_s * (p.mass_kg - p.X_udot)
        self.thrust_tau = p.thrust_time_constant_s
        self.kappa, self.eps, self.eta = p.kappa, p.epsilon, p.eta
        self.gamma, self.lR = p.gamma_R, p.l_R_m
        self.fn0 = 0.5 * p.rho * p.rudder_area_m2 * p.rudder_lift_slope
        self.kx = -(1.0 - p.t_R)
        self.ky = -(1.0 + p.a_H)
        self.kn = -(p.x_rudder_m + p.a_H * p.x_H_m)
        mi = mass_matrix_inverse(p)
        self.Mi = tuple(tuple(float(x) for x in row) for row in mi)
        # K = M_RB M^-1: the rigid-body share of the total force (see smasv_mj.sim).
        k = M_RB(p) @ mi
        self.K = tuple(tuple(float(x) for x in row) for row in k)

    def steady_thrust(self, speed_ms: float) -> float:
        """Effective thrust that holds ``speed_ms`` on a straight course (N); 0 at rest."""
        if speed_ms <= 0.0:
            return 0.0
        return self.thrust * (speed_ms * (self.res_a + self.res_b * speed_ms)) / self._res_u0

    def thrust_rate(self, u: float, thrust: float, speed_cmd: float) -> float:
        """d(thrust)/dt (N/s): the engine follows the speed controller's demand, which is the
        steady thrust of the commanded speed plus a proportional correction, within
        ``[0, thrust_max]``."""
        demand = self.steady_thrust(speed_cmd)
        if self.speed_gain != 0.0:
            demand += self.speed_gain * (speed_cmd - u)
        if demand > self.thrust_max:
            demand = self.thrust_max
        elif demand < 0.0:
            demand = 0.0
        return (demand - thrust) / self.thrust_tau

    def net_force(
        self, u: float, v: float, r: float, delta: float, thrust: float | None = None
    ) -> tuple[float, float, float]:
        """``tau - C(nu) nu - D(nu) nu`` in the body frame (N, N, N m) at effective propeller
        thrust ``thrust`` (N; default the service thrust ``thrust_N``)."""
        m, xg = self.m, self.xg
        if thrust is None:
            thrust = self.thrust
        # tau: propeller thrust + MMG rudder (the slipstream follows the thrust).
        up = self.one_minus_w * u
        if up < 0.0:
            up = 0.0
        slip = self.slip_per_thrust * thrust
        wash = up + self.kappa * (math.sqrt(up * up + slip) - up)
        ur = self.eps * math.sqrt(self.eta * wash * wash + (1.0 - self.eta) * up * up)
        vr = -self.gamma * (v + self.lR * r)
        fn = self.fn0 * (ur * ur + vr * vr) * math.sin(delta - math.atan2(vr, ur))
        cd, sd = math.cos(delta), math.sin(delta)
        X = thrust + self.kx * fn * sd
        Y = self.ky * fn * cd
        N = self.kn * fn * cd
        # - (C_RB + C_A) nu
        a = self.Yvd * v + self.Yrd * r
        b = self.Xud * u
        X -= -m * (xg * r + v) * r + a * r
        Y -= m * u * r - b * r
        N -= m * (xg * r + v) * u - m * u * v - a * u + b * v
        # - (D_L + D_NL) nu
        au, av, ar = abs(u), abs(v), abs(r)
        X += (self.Xu + self.Xuu * au) * u
        Y += (self.Yv + self.Yvv * av + self.Yrv * ar) * v + (
            self.Yr + self.Yvr * av + self.Yrr * ar
        ) * r
        N += (self.Nv + self.Nvv * av + self.Nrv * ar) * v + (
            self.Nr + self.Nvr * av + self.Nrr * ar
        ) * r
        return X, Y, N

    def nu_dot(
        self, u: float, v: float, r: float, delta: float, thrust: float | None = None
    ) -> tuple[float, float, float]:
        """Fossen's ``nu_dot = M^-1 (tau - C nu - D nu)`` (m/s^2, m/s^2, rad/s^2)."""
        X, Y, N = self.net_force(u, v, r, delta, thrust)
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self.Mi
        return a0 * X + a1 * Y + a2 * N, b0 * X + b1 * Y + b2 * N, c0 * X + c1 * Y + c2 * N
