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

Backends. :meth:`HydroForces.apply` below is the reference, a Python callback that costs a
Python call per physics step. ``smasv_mj/sim/hydro_kernel.c`` is the same arithmetic in C,
installed as a native ``mjcb_control`` (no Python per physics step) and bit-identical to it
(``tests/test_hydro_kernel.py``). The C kernel is used whenever it builds
(:mod:`smasv_mj.sim.kernel`); otherwise, with ``SMASV_HYDRO_PURE=1``, or with
``backend="python"``, the Python callback runs. :attr:`HydroForces.backend` says which and why.

Both backends also record, per hull, whether the hull was in a contact at any physics step
(:meth:`HydroForces.touched`): the contacts the callback sees are those of the state the
physics step started from, the ones ``mj_step`` leaves in ``mjData`` when it returns.
"""

from __future__ import annotations

import ctypes
import math
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from smasv_mj.hydro import HullParameters, ScalarHull, paper_hull
from smasv_mj.sim import kernel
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


BACKENDS = ("auto", "c", "python")
"""``auto``: the C kernel when it builds, else Python; ``c``: the C kernel or an error."""

_BOUND: dict[int, int] = {}
"""Model address -> address of the hull table the C kernel has registered for it."""

_KERNEL_PREVIOUS: list[int | None] = [None]
"""Address of the C callback the kernel hands unknown models to (it starts with none); only
this module sets it, so the mirror saves a ctypes call per step."""

_NESTED = object()


def _unbind(lib, model_addr: int, table_addr: int) -> None:
    lib.smasv_hydro_unbind(model_addr, table_addr)
    if _BOUND.get(model_addr) == table_addr:
        del _BOUND[model_addr]


class HydroForces:
    """Fossen forces for every hull of one model; a callable for ``mujoco.set_mjcb_control``.

    It acts only on the model it was built for (identity check); on any other model it hands
    over to whatever callback was installed before it. :meth:`installed` installs the C
    kernel when this object runs on it (``backend`` starts with ``"C kernel"``): the kernel
    registers this model's hulls (a table of models, so several physics objects in one
    process each keep theirs) and hands any other model to the C callback installed before
    it. C cannot call a Python callback: when one is installed already, :meth:`installed`
    runs this object's Python callback instead (identical numbers) and chains to it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        params: dict[str, HullParameters] | HullParameters | None = None,
        backend: str = "auto",
    ):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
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
        self._previous_is_c = False
        self.g_z = float(model.opt.gravity[2])
        self._touched = np.zeros(len(self._hulls), np.int32)
        self._hull_index = {h.name: k for k, h in enumerate(self._hulls)}
        self._lib = None
        if backend == "python":
            self._backend = "Python (backend='python' asked for)"
        else:
            lib = kernel.load()
            if lib is None:
                if backend == "c":
                    raise RuntimeError(f"backend='c': {kernel.unavailable_reason()}")
                self._backend = f"Python ({kernel.unavailable_reason()})"
            else:
                self._lib = lib
                self._cb = kernel.callback()
                self._backend = "C kernel"
                self._table = self._c_table()
                self._model_addr = int(model._address)
                self._table_addr = ctypes.addressof(self._table)
                weakref.finalize(self, _unbind, lib, self._model_addr, self._table_addr)
        self.last_backend = None
        """The backend the last :meth:`installed` block ran (the C kernel may give way)."""

    def _c_table(self):
        table = (kernel.HullRecord * len(self._hulls))()
        for rec, h in zip(table, self._hulls, strict=True):
            hm = h.model
            p = hm.params
            for name in kernel.COEFFICIENTS:
                setattr(rec, name, float(getattr(hm, name)))
            rec.K[:] = [float(x) for row in hm.K for x in row]
            rec.thrust, rec.res_a, rec.res_b = hm.thrust, hm.res_a, hm.res_b
            rec.res_u0, rec.thrust_max = hm._res_u0, hm.thrust_max
            rec.speed_gain, rec.thrust_tau = hm.speed_gain, hm.thrust_tau
            rec.max_rudder = p.max_rudder_rad
            rec.rudder_tau = p.rudder_time_constant_s
            rec.rudder_rate = p.rudder_rate_rad_s
            for name in ("z0", "k_z", "c_z", "k_roll", "c_roll", "k_pitch", "c_pitch"):
                setattr(rec, name, getattr(h, name))
            rec.qpos, rec.dof, rec.act, rec.body = h.qpos, h.dof, h.act, h.body
            rec.ctrl_cmd, rec.ctrl_rate = h.ctrl_cmd, h.ctrl_rate
            rec.act_thrust, rec.ctrl_speed = h.act_thrust, h.ctrl_speed
            rec.ctrl_thrust = h.ctrl_thrust
            rec.pad = 0
        return table

    @property
    def backend(self) -> str:
        """``"C kernel"``, or ``"Python (<why>)"``."""
        return self._backend

    def _bind(self) -> None:
        if _BOUND.get(self._model_addr) != self._table_addr:
            slot = self._lib.smasv_hydro_bind(
                self._model_addr,
                self._table_addr,
                len(self._hulls),
                self.g_z,
                self._touched.ctypes.data,
            )
            if slot < 0:
                raise RuntimeError("the C hydrodynamics kernel's model table is full")
            _BOUND[self._model_addr] = self._table_addr

    # Contacts ------------------------------------------------------------------------------
    def clear_contacts(self) -> None:
        """Forget the recorded contacts (see :meth:`touched`)."""
        self._touched.fill(0)

    def touched(self, name: str) -> bool:
        """Whether hull ``name`` was in a contact at a physics step since :meth:`clear_contacts`."""
        return bool(self._touched[self._hull_index[name]])

    def forget_contact(self, name: str) -> None:
        """Forget the recorded contacts of hull ``name`` only."""
        self._touched[self._hull_index[name]] = 0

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
                if self._previous_is_c:
                    self._previous(m._address, d._address)
                else:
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
        ncon = d.ncon
        if ncon:
            geoms = d.contact.geom[:ncon].ravel()
            touching = set(self.model.geom_bodyid[geoms[geoms >= 0]].tolist())
            for k, h in enumerate(self._hulls):
                if h.body in touching:
                    self._touched[k] = 1

    def enter(self):
        """Install the callback as ``mjcb_control``; returns the token for :meth:`exit`.

        The C kernel when this object runs on it and the callback installed now is none, a
        C function or the kernel itself; the Python callback otherwise.
        """
        previous = mujoco.get_mjcb_control()
        lib = self._lib
        if lib is not None:
            cb = self._cb
            if previous is cb:  # already installed (another physics object's block)
                self._bind()
                self.last_backend = self._backend
                return _NESTED
            addr = None if previous is None else kernel.c_address(previous)
            if previous is None or addr is not None:
                self._bind()
                before = _KERNEL_PREVIOUS[0]
                if addr != before:
                    lib.smasv_hydro_set_previous(addr)
                    _KERNEL_PREVIOUS[0] = addr
                mujoco.set_mjcb_control(cb)
                self.last_backend = self._backend
                return previous, True, before
        if previous is self:
            return _NESTED
        self._previous = previous
        self._previous_is_c = kernel.c_address(previous) is not None
        self.last_backend = (
            "Python (a Python mjcb_control was installed: C cannot call it)"
            if lib is not None
            else self._backend
        )
        mujoco.set_mjcb_control(self)
        return previous, False, None

    def exit(self, token) -> None:
        """Restore the callback :meth:`enter` found."""
        if token is _NESTED:
            return
        previous, used_c, before = token
        mujoco.set_mjcb_control(previous)
        if used_c:
            if _KERNEL_PREVIOUS[0] != before:
                self._lib.smasv_hydro_set_previous(before)
                _KERNEL_PREVIOUS[0] = before
        else:
            self._previous = None
            self._previous_is_c = False

    def installed(self):
        """Install as ``mjcb_control`` for the duration of the block; always restore."""
        return _Installed(self)


class _Installed:
    __slots__ = ("_hydro", "_token")

    def __init__(self, hydro: HydroForces):
        self._hydro = hydro

    def __enter__(self) -> HydroForces:
        self._token = self._hydro.enter()
        return self._hydro

    def __exit__(self, *exc) -> None:
        self._hydro.exit(self._token)
