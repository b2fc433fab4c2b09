"""The task's Physics: :class:`ShipPhysics` plus what an episode needs to set up and judge.

Lidar is computed once per control step, not every physics step: the rangefinders are
switched off (``mjDSBL_SENSOR``) for the substeps, and after the last one the position stage
and the position sensors run once for the *current* state (the agent's observation reads
that state). ``python -m smasv_mj.bench lidar`` measures the saving. Contacts, in contrast, are
read at every physics step (``in_contact``): a hull can hit a cylinder and bounce clear
within one control step. The hydrodynamics callback records them (a flag per hull, set inside
each physics step from the contacts of the state it started from, the contacts ``mj_step``
leaves behind), so the check costs no Python call per physics step.
"""

from __future__ import annotations

import math

import mujoco

from smasv_mj.colregs import ShipState
from smasv_mj.sim import ShipPhysics

_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class NavigationPhysics(ShipPhysics):
    """ShipPhysics with episode set-up helpers, collision checks and per-control-step lidar."""

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        m = self.model.ptr
        self._hull_body = {name: int(m.body(f"{name}/hull").id) for name in self.ship_names()}
        self._sensors_per_control_step = True
        # Unknown obstacles are static geoms moved every episode (place_cylinder). MuJoCo's
        # static-geometry midphase tree is built at compile time and would never pair a hull
        # with a moved cylinder; with a handful of colliding geoms (islands never collide)
        # the all-pairs broadphase costs nothing measurable (~2 %). Rays are not affected.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
        self._opt = m.opt

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps; the lidar is evaluated once, for the final state.

        Contacts are read after every physics step: a hull that touches a cylinder inside a
        control step and bounces clear by its end has still collided (``in_contact``).
        """
        self._hydro.clear_contacts()  # it records the hulls in contact at each physics step
        if not self._sensors_per_control_step:
            super().step(nstep)
            return
        opt = self._opt
        opt.disableflags |= _SENSOR_OFF
        try:
            super().step(nstep)
        finally:
            opt.disableflags &= ~_SENSOR_OFF
        m, d = self._raw
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_sensorPos(m, d)

    def set_sensors_every_substep(self, flag: bool) -> None:
        """Evaluate the rangefinders inside every physics step (benchmarks compare the two)."""
        self._sensors_per_control_step = not flag

    def ship_state(self, name: str) -> ShipState:
        """COLREGs state of ship ``name``: (north m, east m, heading rad, speed over ground m/s)."""
        north, east, psi = self.eta(name)
        return ShipState(north=north, east=east, heading=psi, speed=self.speed(name))

    def set_ship_state(
        self, name: str, x_m: float, y_m: float, heading_rad: float, speed_ms: float
    ) -> None:
        """Place ship ``name`` at world (x east, y north) metres, NED heading, surge speed."""
        self.set_pose(name, x_m, y_m, heading_rad, speed_ms)
        self._hydro.forget_contact(name)

    def reset(self, keyframe_id=None) -> None:
        super().reset(keyframe_id)
        self._hydro.clear_contacts()

    def place_cylinder(self, geom_name: str, x_m: float, y_m: float, radius_m: float) -> None:
        """Move a static cylinder geom and set its radius (unknown obstacles, per episode)."""
        m = self.model.ptr
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom_name)
        if gid < 0:
            raise KeyError(f"no geom named {geom_name!r} in the scene")
        half_height = float(m.geom_size[gid, 1])
        m.geom_pos[gid, 0] = x_m
        m.geom_pos[gid, 1] = y_m
        m.geom_size[gid, 0] = radius_m
        # Keep the bounding volumes the collision and ray midphases use in step with the size.
        m.geom_rbound[gid] = math.hypot(radius_m, half_height)
        m.geom_aabb[gid, 3:6] = (radius_m, radius_m, half_height)

    def _hulls_in(self, d) -> set[str]:
        """Names of the ships whose hull is in one of ``d``'s current contacts."""
        bodies = self.model.ptr.geom_bodyid
        touching = set(bodies[d.contact.geom1[: d.ncon]]) | set(bodies[d.contact.geom2[: d.ncon]])
        return {name for name, body in self._hull_body.items() if body in touching}

    def in_contact(self, name: str) -> bool:
        """Whether ship ``name``'s hull touches anything (another hull, a cylinder) now, or
        touched it at any physics step of the last ``step`` call."""
        if self._hydro.touched(name):
            return True
        d = self._raw[1]
        return bool(d.ncon) and name in self._hulls_in(d)
