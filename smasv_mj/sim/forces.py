"""The MuJoCo adapter of the hull hydrodynamics: an ``mjcb_control`` callback.

How the forces are applied (derivation, tested in ``tests/test_sim_adapter.py``):

MuJoCo's free body already carries the rigid-body part of Fossen's model, ``M_RB nu_dot +
C_RB(nu) nu = tau_RB``, where ``tau_RB`` is the generalised force on the body at CO in the
body frame. Fossen's full model is ``M nu_dot = tau - C(nu) nu - D(nu) nu =: f(nu, delta)``
with ``M = M_RB + M_A`` and ``C = C_RB + C_A``. Applying

    tau_RB = M_RB M^-1 f(nu, delta) + C_RB(nu) nu

therefore makes MuJoCo's rigid-body dynamics produce exactly Fossen's ``nu_dot = M^-1 f``
(added mass, added-mass Coriolis, damping, rudder and propeller included).

It is written to ``qfrc_applied`` rather than ``xfrc_applied``: a free joint's first three
generalised forces are the world-frame force at the body origin (= Fossen's CO) and the
last three the torque in the body frame, which is exactly what the model gives, with no
``mj_applyFT`` or centre-of-mass shift (``xfrc_applied`` acts at the CoM in world axes).

Heave, roll and pitch: the callback cancels gravity (buoyancy ``m g``) and adds hydrostatic
restoring (``rho g A_wp``, ``rho g V GM_T``, ``rho g V GM_L``) with half-critical damping. Without
contacts these degrees of freedom stay exactly at zero (planar forces, principal inertia);
after a contact they return to rest within seconds.

Frames: MuJoCo's hull body has x forward, y port, z up; Fossen's v is to starboard and r is
starboard-positive, so ``v = -v_y(mj)`` and ``r = -omega_z(mj)`` (``smasv_mj.units``).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import mujoco

from smasv_mj.hydro import HullParameters, ScalarHull, paper_hull
from smasv_mj.units import GRAVITY

HEAVE_ROLL_PITCH_DAMPING_RATIO = 0.5
"""Damping ratio of the hydrostatic heave/roll/pitch springs (half critical)."""


@dataclass
class _Hull:
    name: str
    qpos: int
    dof: int
    act: int
    ctrl_cmd: int
    ctrl_rate: int
    act_thrust: int
    ctrl_speed: int
    ctrl_thrust: int
    body: int
    model: ScalarHull
    z0: float
    k_z: float
    c_z: float
    k_roll: float
    c_roll: float
    k_pitch: float
    c_pitch: float


def ship_names_in(model: mujoco.MjModel) -> list[str]:
    """Names of the hulls in a model: bodies ``{name}/hull`` with a free joint, model order."""
    names = []
    for b in range(model.nbody):
        full = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
        if full.endswith("/hull") and model.body_jntnum[b] == 1:
            j = model.body_jntadr[b]
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                names.append(full[: -len("/hull")])
    return names


def _id(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"model has no {kind.name[6:].lower()} named {name!r}")
    return i


class HydroForces:
    """Fossen forces for every hull of one model; a callable for ``mujoco.set_mjcb_control``.

    It acts only on the model it was built for (identity check); on any other model it hands
    over to whatever callback was installed before it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        params: dict[str, HullParameters] | HullParameters | None = None,
    ):
        self.model = model
        names = ship_names_in(model)
        if not names:
            raise ValueError("model has no hull (a body '<name>/hull' with a free joint)")
        if params is None:
            params = paper_hull()
        self._hulls = [
            self._make(model, n, params[n] if isinstance(params, dict) else params) for n in names
        ]
        self._previous = None
        self.g_z = float(model.opt.gravity[2])

    @staticmethod
    def _make(model, name: str, p: HullParameters) -> _Hull:
        body = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}/hull")
        mass = float(model.body_mass[body])
        izz = float(model.body_inertia[body][2])
        x_g = float(model.body_ipos[body][0])
        # The MJCF carries M_RB: it must agree with the parameters the callback uses.
        if abs(mass - p.mass_kg) > 1e-9 * p.mass_kg:
            raise ValueError(f"{name}: MJCF mass {mass} kg != HullParameters.mass_kg {p.mass_kg}")
        iz_co = izz + mass * x_g * x_g
        if abs(iz_co - p.inertia_z_kgm2) > 1e-9 * p.inertia_z_kgm2:
            raise ValueError(
                f"{name}: MJCF I_z about CO {iz_co} != "
                f"HullParameters.inertia_z_kgm2 {p.inertia_z_kgm2}"
            )
        if abs(x_g - p.x_g_m) > 1e-9 * p.length_m:
            raise ValueError(f"{name}: MJCF CoG x {x_g} m != HullParameters.x_g_m {p.x_g_m}")
        jnt = model.body_jntadr[body]
        act_id = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}/rudder")
        cmd_id = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}/rudder_cmd")
        if model.actuator_actadr[act_id] < 0:
            raise ValueError(f"{name}/rudder must be an actuator with a state (dyntype integrator)")
        thrust_id = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}/thrust")
        speed_id = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}/speed_cmd")
        if model.actuator_actadr[thrust_id] < 0:
            raise ValueError(f"{name}/thrust must be an actuator with a state (dyntype integrator)")
        ixx, iyy = float(model.body_inertia[body][0]), float(model.body_inertia[body][1])
        rho_g = p.rho * GRAVITY
        volume = mass / p.rho
        k_z = rho_g * p.waterplane_area_m2
        k_roll = rho_g * volume * p.gm_t_m
        k_pitch = rho_g * volume * p.gm_l_m
        zeta = HEAVE_ROLL_PITCH_DAMPING_RATIO
        return _Hull(
            name=name,
            qpos=int(model.jnt_qposadr[jnt]),
            dof=int(model.jnt_dofadr[jnt]),
            act=int(model.actuator_actadr[act_id]),
            ctrl_cmd=int(cmd_id),
            ctrl_rate=int(act_id),
            act_thrust=int(model.actuator_actadr[thrust_id]),
            ctrl_speed=int(speed_id),
            ctrl_thrust=int(thrust_id),
            body=int(body),
            model=ScalarHull(p),
            z0=float(model.qpos0[model.jnt_qposadr[jnt] + 2]),
            k_z=k_z,
            c_z=2.0 * zeta * math.sqrt(k_z * mass),
            k_roll=k_roll,
            c_roll=2.0 * zeta * math.sqrt(k_roll * ixx),
            k_pitch=k_pitch,
            c_pitch=2.0 * zeta * math.sqrt(k_pitch * iyy),
        )

    @property
    def hulls(self) -> tuple[str, ...]:
        """Ship names this callback drives."""
        return tuple(h.name for h in self._hulls)

    def params(self, name: str) -> HullParameters:
        """The parameters of ship ``name``."""
        for h in self._hulls:
            if h.name == name:
                return h.model.params
        raise KeyError(name)

    def steady_thrust(self, name: str, speed_ms: float) -> float:
        """Effective thrust that holds ``speed_ms`` straight ahead for ship ``name``, N."""
        for h in self._hulls:
            if h.name == name:
                return h.model.steady_thrust(speed_ms)
        raise KeyError(name)

    def __call__(self, m, d) -> None:
        if m is not self.model:
            if self._previous is not None:
                self._previous(m, d)
            return
        self.apply(d)

    def apply(self, d: mujoco.MjData) -> None:
        """Write the rudder rate to ``ctrl`` and the hull forces to ``qfrc_applied``."""
        qpos, qvel, act, ctrl, qfrc = d.qpos, d.qvel, d.act, d.ctrl, d.qfrc_applied
        g_z = self.g_z
        for h in self._hulls:
            i, j = h.qpos, h.dof
            w, x, y, z = qpos[i + 3], qpos[i + 4], qpos[i + 5], qpos[i + 6]
            yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            c, s = math.cos(yaw), math.sin(yaw)
            vx, vy = qvel[j], qvel[j + 1]
            u = c * vx + s * vy
            v = s * vx - c * vy  # starboard = -y(mj)
            r = -qvel[j + 5]
            # Steering gear: rate-limited follow-up; MuJoCo integrates act and clamps it.
            hm = h.model
            delta = act[h.act]
            p = hm.params
            cmd = ctrl[h.ctrl_cmd]
            lim = p.max_rudder_rad
            cmd = lim if cmd > lim else (-lim if cmd < -lim else cmd)
            rate = (cmd - delta) / p.rudder_time_constant_s
            rmax = p.rudder_rate_rad_s
            ctrl[h.ctrl_rate] = rmax if rate > rmax else (-rmax if rate < -rmax else rate)
            # Propulsion: speed controller + engine; MuJoCo integrates the thrust in act.
            thrust = act[h.act_thrust]
            ctrl[h.ctrl_thrust] = hm.thrust_rate(u, thrust, ctrl[h.ctrl_speed])
            # Fossen: tau_RB = M_RB M^-1 f + C_RB nu (module docstring).
            fx, fy, fn = hm.net_force(u, v, r, delta, thrust)
            (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = hm.K
            m, xg = hm.m, hm.xg
            X = k00 * fx + k01 * fy + k02 * fn - m * (xg * r + v) * r
            Y = k10 * fx + k11 * fy + k12 * fn + m * u * r
            N = k20 * fx + k21 * fy + k22 * fn + m * xg * u * r
            # Body (Fossen) -> MuJoCo body (y port, z up) -> world for the linear part.
            qfrc[j] = c * X + s * Y
            qfrc[j + 1] = s * X - c * Y
            # Heave, roll, pitch: buoyancy cancels gravity, hydrostatic springs + damping.
            qfrc[j + 2] = -m * g_z - h.k_z * (qpos[i + 2] - h.z0) - h.c_z * qvel[j + 2]
            nrm = math.sqrt(w * w + z * z)
            cw, sz = (w / nrm, z / nrm) if nrm > 0.0 else (1.0, 0.0)
            roll = 2.0 * (cw * x + sz * y)
            pitch = 2.0 * (cw * y - sz * x)
            qfrc[j + 3] = -h.k_roll * roll - h.c_roll * qvel[j + 3]
            qfrc[j + 4] = -h.k_pitch * pitch - h.c_pitch * qvel[j + 4]
            qfrc[j + 5] = -N

    @contextlib.contextmanager
    def installed(self):
        """Install as ``mjcb_control`` for the duration of the block; always restore."""
        previous = mujoco.get_mjcb_control()
        if previous is self:
            yield self
            return
        self._previous = previous
        mujoco.set_mjcb_control(self)
        try:
            yield self
        finally:
            mujoco.set_mjcb_control(previous)
            self._previous = None
