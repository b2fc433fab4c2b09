"""Hull parameters of the SMASV and how they are derived (pure Python, no MuJoCo).

Every number is explained in ``assets/mjcf/smasv/README.md``. In short:

* Particulars (Cui et al. 2023): L 116 m, B 18 m, T 5.4 m, rudder 11.8 m^2, 35 deg, 12 kn.
* Mass ``m = rho Cb L B T`` with block coefficient ``Cb = 0.6``; ``I_z = m (0.25 L)^2``.
* Paper Table 2 read as MMG-style non-dimensional derivatives (mass by ``1/2 rho L^2 T``,
  inertia by ``1/2 rho L^4 T``, forces by ``1/2 rho L T U^2``, moments by ``1/2 rho L^2 T U^2``,
  ``v' = v/U``, ``r' = r L/U``), signs from Fossen's conventions with KVLCC2 (Yasukawa &
  Yoshimura 2015) as the sign reference. Linear derivatives are dimensionalised at the
  service speed (Fossen's constant ``D_L``).
* Surge resistance from ITTC-1957 (the paper's X_u, X_uu cannot be made physical).
* Rudder: MMG rudder model (Yasukawa & Yoshimura 2015) with KVLCC2 interaction factors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from smasv_mj.units import KNOT_MS, RHO_SEA_WATER, deg_to_rad, kn_to_ms

LENGTH_M = 116.0
"""The SMASV's length between perpendiculars L (Cui et al. 2023), m: the one place it is
written; everything else reads it (or ``paper_hull().length_m``)."""
KINEMATIC_VISCOSITY_SEA = 1.188e-6
"""Kinematic viscosity of sea water at 15 C (ITTC 2011), m^2/s."""


@dataclass(frozen=True)
class HullParameters:
    """Dimensional (SI) parameters of a 3-DOF Fossen ship with an MMG rudder.

    Hydrodynamic derivatives follow Fossen's names and signs (body frame: u fwd, v stbd,
    r stbd; forces in N, moments in N m). ``X_uu`` is ``X_|u|u``, ``Y_vr`` is ``Y_|v|r``,
    ``Y_rv`` is ``Y_|r|v`` and so on (the first index is the one inside the modulus).
    """

    # Particulars.
    length_m: float
    """Length between perpendiculars L, m."""
    beam_m: float
    """Beam B, m."""
    draft_m: float
    """Draft T, m."""
    rho: float
    """Water density, kg/m^3."""
    service_speed_ms: float
    """Service speed U0 (held on a straight course), m/s."""
    # Rigid body.
    mass_kg: float
    """Mass m, kg."""
    inertia_z_kgm2: float
    """Yaw moment of inertia about the body origin (CO) I_z, kg m^2."""
    x_g_m: float
    """Longitudinal position of the centre of gravity ahead of CO, m."""
    # Added mass (Fossen: negative numbers).
    X_udot: float
    """Surge added mass derivative, kg."""
    Y_vdot: float
    """Sway added mass derivative, kg."""
    Y_rdot: float
    """Sway-yaw added mass derivative (= N_vdot), kg m."""
    N_vdot: float
    """Yaw-sway added mass derivative (= Y_rdot), kg m."""
    N_rdot: float
    """Yaw added inertia derivative, kg m^2."""
    # Linear damping at the service speed.
    X_u: float
    """Linear surge damping, N s/m."""
    Y_v: float
    """Linear sway damping, N s/m."""
    Y_r: float
    """Sway force per yaw rate, N s."""
    N_v: float
    """Yaw moment per sway velocity (viscous part; the Munk moment is in C_A), N s."""
    N_r: float
    """Linear yaw damping, N m s."""
    # Second-order modulus damping.
    X_uu: float
    """X_|u|u, N s^2/m^2."""
    Y_vv: float
    """Y_|v|v, N s^2/m^2."""
    Y_rv: float
    """Y_|r|v, N s^2/m."""
    Y_vr: float
    """Y_|v|r, N s^2/m."""
    Y_rr: float
    """Y_|r|r, N s^2."""
    N_vv: float
    """N_|v|v, N s^2/m."""
    N_rv: float
    """N_|r|v, N s^2."""
    N_vr: float
    """N_|v|r, N s^2."""
    N_rr: float
    """N_|r|r, N m s^2."""
    # Propulsion.
    thrust_N: float
    """Effective propeller thrust (1 - t_P) T at the service speed on a straight course (it
    balances the surge resistance there), N. Other commanded speeds scale it by the resistance
    curve (``ScalarHull.steady_thrust``)."""
    thrust_deduction: float
    """Thrust deduction t_P (to recover the propeller thrust T for the slipstream)."""
    propeller_diameter_m: float
    """Propeller diameter D_P, m."""
    wake_fraction: float
    """Effective wake fraction at the propeller w_P."""
    # Rudder (MMG).
    rudder_area_m2: float
    """Rudder area A_R, m^2."""
    rudder_lift_slope: float
    """Normal-force lift slope f_alpha (per rad)."""
    x_rudder_m: float
    """Rudder position x_R (negative: aft of CO), m."""
    a_H: float
    """Rudder-hull interaction factor on the sway force."""
    x_H_m: float
    """Position of the hull force induced by the rudder, m."""
    t_R: float
    """Steering resistance deduction factor."""
    gamma_R: float
    """Flow straightening coefficient (one value for both sides: mirror symmetry)."""
    l_R_m: float
    """Effective longitudinal coordinate of the rudder for the inflow angle, m."""
    epsilon: float
    """Ratio of wake fraction at rudder and propeller, (1 - w_R)/(1 - w_P)."""
    kappa: float
    """Propeller slipstream factor."""
    eta: float
    """Propeller diameter over rudder span D_P/H_R."""
    # Steering gear.
    max_rudder_rad: float
    """Rudder saturation, rad."""
    rudder_rate_rad_s: float
    """Steering-gear rate limit, rad/s."""
    rudder_time_constant_s: float
    """Time constant of the steering-gear follow-up loop inside the rate limit, s."""
    # Hydrostatics (used by the MuJoCo adapter to hold heave, roll and pitch).
    waterplane_area_m2: float
    """Waterplane area A_wp, m^2."""
    gm_t_m: float
    """Transverse metacentric height GM_T, m."""
    gm_l_m: float
    """Longitudinal metacentric height GM_L, m."""
    # Speed control (propulsion). Defaults: see assets/mjcf/smasv/README.md, "Propulsion".
    max_speed_ms: float = 22.0 * KNOT_MS
    """Speed the engine is rated for: the thrust limit is the steady thrust at this speed, m/s.
    Every target ship uses this hull, so it must cover scenario speeds up to 20 kn."""
    thrust_time_constant_s: float = 20.0
    """Time constant of the engine/propeller response to a thrust demand, s."""
    speed_gain_per_s: float = 1.0 / 60.0
    """Proportional gain of the speed controller: thrust demand above the steady thrust per
    m/s of speed error, in units of the surge mass (m - X_udot), 1/s. 0 = a fixed engine
    setting (the IMO trials)."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"HullParameters.{f.name} must be a finite number, got {value!r}")
        positive = (
            "length_m",
            "beam_m",
            "draft_m",
            "rho",
            "service_speed_ms",
            "mass_kg",
            "inertia_z_kgm2",
            "propeller_diameter_m",
            "rudder_area_m2",
            "rudder_lift_slope",
            "max_rudder_rad",
            "rudder_rate_rad_s",
            "rudder_time_constant_s",
            "waterplane_area_m2",
            "gm_t_m",
            "gm_l_m",
            "max_speed_ms",
            "thrust_time_constant_s",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(
                    f"HullParameters.{name} must be positive, got {getattr(self, name)!r}"
                )
        if self.Y_rdot != self.N_vdot:
            raise ValueError(
                f"HullParameters.Y_rdot ({self.Y_rdot}) must equal N_vdot ({self.N_vdot}): "
                "the added-mass matrix M_A of an ideal fluid is symmetric"
            )
        if self.speed_gain_per_s < 0.0:
            raise ValueError(
                f"HullParameters.speed_gain_per_s must be >= 0, got {self.speed_gain_per_s!r}"
            )
        if self.max_speed_ms < self.service_speed_ms:
            raise ValueError(
                f"HullParameters.max_speed_ms ({self.max_speed_ms}) must be >= the service "
                f"speed ({self.service_speed_ms})"
            )
        if not 0.0 <= self.thrust_deduction < 1.0 or not 0.0 <= self.wake_fraction < 1.0:
            raise ValueError("HullParameters.thrust_deduction and wake_fraction must be in [0, 1)")
        m = self.mass_matrix()
        eig = np.linalg.eigvalsh(m)
        if eig.min() <= 0.0:
            raise ValueError(
                "HullParameters: the mass matrix M = M_RB + M_A is not positive definite "
                f"(eigenvalues {eig}); check mass_kg, inertia_z_kgm2, x_g_m and the added masses"
            )

    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A (3x3, SI)."""
        m, xg = self.mass_kg, self.x_g_m
        return np.array(
            [
                [m - self.X_udot, 0.0, 0.0],
                [0.0, m - self.Y_vdot, m * xg - self.Y_rdot],
                [0.0, m * xg - self.N_vdot, self.inertia_z_kgm2 - self.N_rdot],
            ]
        )

    def replace(self, **changes) -> HullParameters:
        """A validated copy with some fields changed."""
        return replace(self, **changes)


# Paper Table 2 as read here (MMG-normalised; Fossen's signs: every damping derivative
# negative except the hull lift Y_r, positive as for KVLCC2; see the README).
PAPER_TABLE2 = {
    "X_udot": -0.0075,
    "Y_vdot": -0.1553,
    "Y_rdot_printed": 0.1553,  # printed as "Y_u-dot"; as Y_rdot it makes M indefinite
    "N_vdot": -0.0007927,  # used for Y_rdot too (M_A symmetric)
    "N_rdot": -0.0074,
    "X_u_printed": 3.5655,  # not physical (surge time constant ~1 s): ITTC-1957 used
    "X_uu_printed": 0.0697,  # ~8x the ITTC-1957 resistance at 12 kn: ITTC-1957 used
    "Y_v": -0.3032,
    "Y_vv": -0.7834,
    "Y_vr": -0.2099,
    "Y_rr": -0.0543,
    "N_v": -0.0999,
    "N_vv": -0.1822,
    "N_rv": -0.1561,
    "N_vr": -0.0561,
    "N_rr_printed": 0.3390,  # 14x the cross-flow value; TD 10.6 L: replaced, see N_rr
    "N_rr": -0.7834 / 32.0,  # cross-flow strip theory with the table's own Y_|v|v as C_D
    "I_z": 0.0120,
    "Y_r": 0.0832,
    "N_r": -0.0455,
}
"""Table 2 of Cui et al. (2023) with the signs and labels chosen here."""


def ittc_resistance_N(speed_ms: float, length_m: float, wetted_area_m2: float, rho: float) -> float:
    """Calm-water resistance by ITTC-1957 friction, form factor 1.2 and C_A 0.0004, N."""
    if speed_ms <= 0.0:
        return 0.0
    reynolds = speed_ms * length_m / KINEMATIC_VISCOSITY_SEA
    c_f = 0.075 / (math.log10(reynolds) - 2.0) ** 2
    c_t = 1.2 * c_f + 0.0004
    return 0.5 * rho * wetted_area_m2 * speed_ms**2 * c_t


def paper_hull(
    *,
    block_coefficient: float = 0.6,
    gyration_radius_ratio: float = 0.25,
    rudder_time_constant_s: float = 0.5,
) -> HullParameters:
    """The SMASV of Cui et al. (2023) as used by this project (derivations in the README).

    Args:
        block_coefficient: C_b, sets the mass ``rho C_b L B T``.
        gyration_radius_ratio: yaw radius of gyration over L, sets ``I_z``.
        rudder_time_constant_s: steering-gear follow-up time constant inside the rate limit.
    """
    L, B, T, rho = LENGTH_M, 18.0, 5.4, RHO_SEA_WATER
    U0 = kn_to_ms(12.0)
    mass = rho * block_coefficient * L * B * T
    inertia = mass * (gyration_radius_ratio * L) ** 2
    t2 = PAPER_TABLE2
    q2 = 0.5 * rho * L**2 * T  # mass scale (MMG)
    q4 = 0.5 * rho * L**4 * T  # inertia scale (MMG)
    f1 = 0.5 * rho * L * T  # force per (m/s)^2
    m_x = -t2["X_udot"] * q2
    m_y = -t2["Y_vdot"] * q2
    # Surge: two-point fit of a u + b u^2 to ITTC-1957 at U0 and U0/2 (exact at both).
    volume = block_coefficient * L * B * T
    wetted = 1.7 * L * T + volume / T  # Mumford
    r1 = ittc_resistance_N(U0, L, wetted, rho)
    r2 = ittc_resistance_N(0.5 * U0, L, wetted, rho)
    # a U + b U^2 = r1, a U/2 + b U^2/4 = r2  ->  b = (r1 - 2 r2) / (U^2/2), a = (r1 - b U^2)/U
    b = (r1 - 2.0 * r2) / (0.5 * U0**2)
    a = (r1 - b * U0**2) / U0
    # Sway-yaw: MMG linear derivatives include the Munk moment; Fossen's C_A adds it again
    # as (m_y - m_x) u v, so the viscous N_v in D_L is the MMG value plus (m_y - m_x) U0.
    n_v_mmg = t2["N_v"] * f1 * L * U0
    munk = (m_y - m_x) * U0
    span = 0.8 * T
    aspect = span**2 / 11.8
    prop_d = 0.65 * T
    return HullParameters(
        length_m=L,
        beam_m=B,
        draft_m=T,
        rho=rho,
        service_speed_ms=U0,
        mass_kg=mass,
        inertia_z_kgm2=inertia,
        x_g_m=0.0,
        X_udot=t2["X_udot"] * q2,
        Y_vdot=t2["Y_vdot"] * q2,
        Y_rdot=t2["N_vdot"] * q2 * L,
        N_vdot=t2["N_vdot"] * q2 * L,
        N_rdot=t2["N_rdot"] * q4,
        X_u=-a,
        Y_v=t2["Y_v"] * f1 * U0,
        Y_r=t2["Y_r"] * f1 * L * U0,
        N_v=n_v_mmg + munk,
        N_r=t2["N_r"] * f1 * L**2 * U0,
        X_uu=-b,
        Y_vv=t2["Y_vv"] * f1,
        Y_rv=0.0,
        Y_vr=t2["Y_vr"] * f1 * L,
        Y_rr=t2["Y_rr"] * f1 * L**2,
        N_vv=t2["N_vv"] * f1 * L,
        N_rv=t2["N_rv"] * f1 * L**2,
        N_vr=t2["N_vr"] * f1 * L**2,
        N_rr=t2["N_rr"] * f1 * L**3,
        thrust_N=r1,
        thrust_deduction=0.22,
        propeller_diameter_m=prop_d,
        wake_fraction=0.35,
        rudder_area_m2=11.8,
        rudder_lift_slope=6.13 * aspect / (aspect + 2.25),
        x_rudder_m=-0.5 * L,
        a_H=0.312,
        x_H_m=-0.464 * L,
        t_R=0.387,
        gamma_R=0.5175,
        l_R_m=-0.710 * L,
        epsilon=1.09,
        kappa=0.50,
        eta=prop_d / span,
        max_rudder_rad=deg_to_rad(35.0),
        rudder_rate_rad_s=deg_to_rad(2.5),
        rudder_time_constant_s=rudder_time_constant_s,
        waterplane_area_m2=0.75 * L * B,
        gm_t_m=1.0,
        gm_l_m=0.04 * L**3 * B / volume,  # BM_L from I_L ~ 0.04 L^3 B (C_wp 0.75)
    )
