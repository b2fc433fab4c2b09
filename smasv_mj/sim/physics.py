"""``ShipPhysics``: dm_control Physics with the Fossen hulls and named accessors.

Tasks use only these accessors, never raw ``qpos``/``sensordata``. All per-hull state lives
in mjData: the actual rudder angle is ``act[{name}/rudder]`` (part of dm_control's physics
state, so ``get_state``/``set_state`` round-trip it; ``mj_resetData`` zeroes it), the rudder
command is ``ctrl[{name}/rudder_cmd]`` (an input: reset zeroes it too). Propulsion the same
way: the commanded speed through the water is ``ctrl[{name}/speed_cmd]`` and the effective
propeller thrust ``act[{name}/thrust]``; :meth:`ShipPhysics.set_pose` sets both for the speed
it gives the ship, so a posed ship holds that speed until told otherwise.

The hydrodynamics callback is installed only around :meth:`ShipPhysics.step` and uses
``mj_step`` directly (dm_control's ``legacy_step`` would run the callback at the end of the
previous step, so the first substep after a new command or a reset would see stale forces).
The callback is the compiled kernel when it builds (``physics.hydro.backend`` says which;
``hydro_backend="python"`` or ``SMASV_HYDRO_PURE=1`` selects the Python one, same numbers):
then a control step of ``n`` physics steps is one ``mj_step(m, d, n)`` call with no Python
inside it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from absl import logging
from dm_control.mujoco import engine, wrapper
from dm_control.rl import control as _control

from smasv_mj.hydro import HullParameters
from smasv_mj.scene.hull import N_BEAMS
from smasv_mj.sim.forces import HydroForces
from smasv_mj.units import yaw_to_heading


def nu_from_free_joint(qpos_quat, qvel6) -> tuple[float, float, float]:
    """Fossen's body-frame ``(u, v, r)`` from a free joint's quaternion and velocity.

    MuJoCo's free-joint linear velocity is in the world frame, its angular velocity in the
    body frame (x fwd, y port, z up); Fossen's v is to starboard and r starboard-positive.
    """
    w, x, y, z = map(float, qpos_quat)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy = float(qvel6[0]), float(qvel6[1])
    return c * vx + s * vy, s * vx - c * vy, -float(qvel6[5])


class ShipPhysics(engine.Physics):
    """MuJoCo physics of one or more Fossen hulls (``{name}/hull`` bodies).

    Build it with ``ShipPhysics.from_xml_string(xml, assets, hull_params=...)``; without
    ``hull_params`` every hull uses :func:`smasv_mj.hydro.paper_hull`. The MJCF's mass,
    inertia and CoG must agree with the parameters (checked).
    """

    _hull_params = None
    _hydro_backend = "auto"

    @classmethod
    def from_model(cls, model, hull_params=None, hydro_backend="auto"):
        """A named constructor from a ``wrapper.MjModel`` (and optional hull parameters;
        ``hydro_backend``: ``"auto"``, ``"c"`` or ``"python"``, see :class:`HydroForces`)."""
        obj = cls.__new__(cls)
        obj._hull_params = hull_params
        obj._hydro_backend = hydro_backend
        obj.__init__(wrapper.MjData(model))
        return obj

    @classmethod
    def from_xml_string(cls, xml_string, assets=None, hull_params=None, hydro_backend="auto"):
        """A named constructor from an MJCF string (and optional hull parameters)."""
        model = wrapper.MjModel.from_xml_string(xml_string, assets=assets)
        return cls.from_model(model, hull_params=hull_params, hydro_backend=hydro_backend)

    def copy(self, share_model=False):
        """A copy of this Physics (same hull parameters and hydrodynamics backend)."""
        new_data = self.data._make_copy(share_model=share_model)
        new_obj = self.__class__.__new__(self.__class__)
        new_obj._warnings_cause_exception = True
        new_obj._hull_params = self._hull_params
        new_obj._hydro_backend = self._hydro_backend
        new_obj._reload_from_data(new_data)
        return new_obj

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        params = self._hull_params
        self._hydro = HydroForces(self.model.ptr, params, self._hydro_backend)
        self._index = {}
        for name in self._hydro.hulls:
            body = self.model.ptr.body(f"{name}/hull")
            jnt = int(self.model.ptr.body_jntadr[body.id])
            sensor_adr = -1
            rf0 = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_SENSOR, f"{name}/rf_00")
            cutoff = float("nan")
            if rf0 >= 0:
                sensor_adr = int(self.model.ptr.sensor_adr[rf0])
                cutoff = float(self.model.ptr.sensor_cutoff[rf0])
                for k in range(N_BEAMS):
                    sid = mujoco.mj_name2id(
                        self.model.ptr, mujoco.mjtObj.mjOBJ_SENSOR, f"{name}/rf_{k:02d}"
                    )
                    if sid < 0 or int(self.model.ptr.sensor_adr[sid]) != sensor_adr + k:
                        raise ValueError(f"{name}: rangefinders rf_00..rf_23 must be contiguous")
            self._index[name] = (
                int(self.model.ptr.jnt_qposadr[jnt]),
                int(self.model.ptr.jnt_dofadr[jnt]),
                int(self.model.ptr.actuator_actadr[self.model.ptr.actuator(f"{name}/rudder").id]),
                int(self.model.ptr.actuator(f"{name}/rudder_cmd").id),
                sensor_adr,
                cutoff,
                int(self.model.ptr.actuator(f"{name}/speed_cmd").id),
                int(self.model.ptr.actuator_actadr[self.model.ptr.actuator(f"{name}/thrust").id]),
            )
        # The accessors run several times per control step: they read numpy views of the raw
        # mjData arrays taken once here (MuJoCo never reallocates them for a given mjData).
        d = self.data.ptr
        self._raw = (self.model.ptr, d)
        self._qpos, self._qvel, self._act, self._ctrl = d.qpos, d.qvel, d.act, d.ctrl
        self._sensordata = d.sensordata
        self._set_hydro(self._hydro)

    def _set_hydro(self, hydro: HydroForces) -> None:
        self._hydro = hydro
        self._rudder_limit = {n: hydro.params(n).max_rudder_rad for n in hydro.hulls}

    def set_hull_parameters(self, params: HullParameters | dict[str, HullParameters]) -> None:
        """Use other hull parameters (one for all ships, or per ship name)."""
        hydro = HydroForces(self.model.ptr, params, self._hydro_backend)
        self._hull_params = params
        self._set_hydro(hydro)

    def set_hydro_backend(self, backend: str) -> None:
        """Run the hydrodynamics on ``"auto"``, ``"c"`` (the C kernel or an error) or
        ``"python"`` (benchmarks and tests compare them)."""
        hydro = HydroForces(self.model.ptr, self._hull_params, backend)
        self._hydro_backend = backend
        self._set_hydro(hydro)

    @property
    def hydro(self) -> HydroForces:
        """The callback object (for benchmarks and tests)."""
        return self._hydro

    def step(self, nstep: int = 1, after_each=None) -> None:
        """Advance ``nstep`` physics steps with the hydrodynamics callback installed.

        ``after_each(data)``, if given, runs after every physics step (one ``mj_step`` call
        each then, instead of one call for all ``nstep``); ``data`` is the raw ``MjData``.
        A new MuJoCo warning raises ``PhysicsError`` (dm_control's ``check_invalid_state``,
        written out here: it runs once per control step).
        """
        m, d = self._raw
        hydro = self._hydro
        warnings = self._warnings
        before = warnings.tolist()  # the counters only grow: a change is a new warning
        token = hydro.enter()
        try:
            if after_each is None:
                mujoco.mj_step(m, d, nstep)
            else:
                for _ in range(nstep):
                    mujoco.mj_step(m, d)
                    after_each(d)
        finally:
            hydro.exit(token)
        if warnings.tolist() != before:
            self._raise_new_warnings(before)

    def _raise_new_warnings(self, before) -> None:
        self._warnings_before[:] = before
        if not np.greater(self._warnings, self._warnings_before, out=self._new_warnings).any():
            return
        names = np.compress(self._new_warnings, list(mujoco.mjtWarning.__members__))
        message = engine._INVALID_PHYSICS_STATE.format(warning_names=", ".join(names))
        if self._warnings_cause_exception:
            raise _control.PhysicsError(message)
        logging.warning(message)

    # Named accessors --------------------------------------------------------------------
    def time(self) -> float:
        """Episode time in seconds (dm_control's accessor, read from the raw mjData)."""
        return self._raw[1].time

    def ship_names(self) -> tuple[str, ...]:
        """Names of the hulls in the scene (``own``, ``ts01``, ...)."""
        return self._hydro.hulls

    def hull_parameters(self, name: str) -> HullParameters:
        """The hull parameters the callback uses for ship ``name``."""
        return self._hydro.params(name)

    def position_xy(self, name: str) -> tuple[float, float]:
        """World (ENU) position of the hull origin (midships, waterline): (x east, y north) m."""
        i = self._index[name][0]
        x, y = self._qpos[i : i + 2].tolist()
        return x, y

    def heading(self, name: str) -> float:
        """NED heading psi, clockwise from north, rad in [0, 2 pi)."""
        i = self._index[name][0]
        w, x, y, z = self._qpos[i + 3 : i + 7].tolist()
        return float(yaw_to_heading(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))))

    def eta(self, name: str) -> tuple[float, float, float]:
        """Fossen's eta: (north m, east m, psi rad) in NED."""
        x, y = self.position_xy(name)
        return y, x, self.heading(name)

    def nu(self, name: str) -> tuple[float, float, float]:
        """Fossen's body-frame nu: (u fwd m/s, v stbd m/s, r stbd-positive rad/s)."""
        i, j = self._index[name][0], self._index[name][1]
        return nu_from_free_joint(
            self._qpos[i + 3 : i + 7].tolist(), self._qvel[j : j + 6].tolist()
        )

    def speed(self, name: str) -> float:
        """Speed over ground, m/s."""
        u, v, _ = self.nu(name)
        return math.hypot(u, v)

    def rudder_angle(self, name: str) -> float:
        """Actual rudder angle, rad (positive turns the ship to starboard)."""
        return float(self._act[self._index[name][2]])

    def rudder_command(self, name: str) -> float:
        """Commanded rudder angle, rad (positive to starboard), as last set."""
        return float(self._ctrl[self._index[name][3]])

    def set_rudder_command(self, name: str, delta_rad: float) -> None:
        """Command the rudder (rad, + to starboard); the steering gear saturates and rate-limits."""
        if not math.isfinite(delta_rad):
            raise ValueError(f"rudder command must be finite, got {delta_rad!r}")
        lim = self._rudder_limit[name]
        self._ctrl[self._index[name][3]] = min(lim, max(-lim, float(delta_rad)))

    def speed_command(self, name: str) -> float:
        """Commanded speed through the water, m/s, as last set."""
        return float(self._ctrl[self._index[name][6]])

    def set_speed_command(self, name: str, speed_ms: float) -> None:
        """Command a speed through the water (m/s, >= 0); the speed controller and the engine
        follow it (``HullParameters`` speed-control fields)."""
        if not math.isfinite(speed_ms) or speed_ms < 0.0:
            raise ValueError(f"speed command must be finite and >= 0, got {speed_ms!r}")
        self._ctrl[self._index[name][6]] = float(speed_ms)

    def thrust(self, name: str) -> float:
        """Effective propeller thrust, N."""
        return float(self._act[self._index[name][7]])

    def lidar_range_m(self, name: str) -> float:
        """Range limit of the ship's rangefinders (radar radius), m."""
        return self._index[name][5]

    def lidar_ranges(self, name: str) -> np.ndarray:
        """(24,) ranges in m, beam k at 15k deg clockwise from the bow; no hit = range limit."""
        adr, cutoff = self._index[name][4], self._index[name][5]
        if adr < 0:
            raise ValueError(f"ship {name!r} was built without lidar")
        raw = self._sensordata[adr : adr + N_BEAMS]
        return np.where(raw < 0.0, cutoff, raw)  # a new array: no-hit (-1) reads the cutoff

    def set_pose(
        self, name: str, x_m: float, y_m: float, heading_rad: float, speed_ms: float = 0.0
    ) -> None:
        """Place ship ``name`` (world ENU metres, NED heading) at surge speed, yaw rate 0,
        commanded to hold that speed with the engine at its steady thrust for it."""
        i, j = self._index[name][0], self._index[name][1]
        self.set_speed_command(name, speed_ms)
        self.data.act[self._index[name][7]] = self._hydro.steady_thrust(name, speed_ms)
        theta = math.pi / 2 - heading_rad
        q = self.data.qpos
        q[i], q[i + 1] = x_m, y_m
        q[i + 3 : i + 7] = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
        self.data.qvel[j : j + 6] = (
            speed_ms * math.cos(theta),
            speed_ms * math.sin(theta),
            0,
            0,
            0,
            0,
        )
