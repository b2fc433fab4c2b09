"""The episode renderer: lean offscreen MuJoCo rendering of a navigation scene, with overlays.

Speed on a CPU (Mesa llvmpipe) is decided by a few settings, measured by
``python -m smasv_mj.bench render``: the water plane's rendering grid (its third size, 1 m
in the compiled scene: tens of thousands of quads), shadow maps and multisampling, then
reflections, then trilinear texture filtering of the chart on the water plane.
:func:`lean_model_visuals` coarsens the grid and turns shadows, multisampling and
reflections off in the model *before* the GL context is made (the grid, ``offsamples`` and
``shadowsize`` are read when the context is created),
:data:`LEAN_RENDER_FLAGS` turns the matching scene flags off for every frame, and the chart
texture is sampled nearest-neighbour (it is a two-colour raster).

Scenes are kilometres wide, so one relative ``<map znear>`` cannot suit every camera: the near
plane is set per camera, from the camera's distance to the water (``top``: half its height;
``chase``: 20 m; ``follow``: half its height), keeping the depth buffer's precision where the
ships are. MuJoCo reads ``vis.map.znear`` at every scene update, so this is a per-frame
setting, not a model change.

Overlays (the planned route, the sailed track, the waypoints, the lidar beams) are user geoms
appended to the ``mjvScene`` after ``mjv_updateScene``: nothing is added to the model, so the
physics and the lidar never see them.

Cameras: ``top`` (the scene's fixed camera over the whole chart), ``chase`` (the scene's camera
behind the own ship), ``follow`` (straight down on the own ship, ``follow_width_m`` across: the
radar picture, useful on charts hundreds of kilometres wide where ``top`` shows the ship as
less than a pixel).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from smasv_mj.hydro import paper_hull

HULL_LENGTH_M = paper_hull().length_m
"""The ship markers' smallest length: the hull's own."""

CAMERAS = ("top", "chase", "follow")
"""Cameras the renderer knows; ``both`` on the command line means top and chase side by side."""

LEAN_RENDER_FLAGS = {
    mujoco.mjtRndFlag.mjRND_SHADOW: 0,
    mujoco.mjtRndFlag.mjRND_REFLECTION: 0,
    mujoco.mjtRndFlag.mjRND_SKYBOX: 0,
    mujoco.mjtRndFlag.mjRND_FOG: 0,
    mujoco.mjtRndFlag.mjRND_HAZE: 0,
}
"""Scene flags switched off for speed (shadows and reflections are the costly ones)."""

ROUTE_RGBA = (0.9, 0.1, 0.1, 1.0)
TRACK_RGBA = (0.1, 0.35, 1.0, 1.0)
WAYPOINT_RGBA = (1.0, 0.85, 0.1, 1.0)
BEAM_RGBA = (0.2, 1.0, 0.3, 0.7)
BEAM_HIT_RGBA = (1.0, 0.3, 0.1, 0.9)
PLAIN_WATER_RGBA = (0.12, 0.32, 0.52, 1.0)
"""Colour of textured materials (the chart on the water plane) with ``chart_texture=False``."""
OWN_RGBA = (1.0, 1.0, 1.0, 1.0)
TARGET_RGBA = (1.0, 0.2, 0.9, 1.0)
OVERLAY_Z_M = 3.0
"""Height of route and track overlays above the water, m (above the water plane, below decks)."""


def lean_model_visuals(model, width: int, height: int) -> None:
    """Set the model's offscreen size and turn off shadows, multisampling and reflections.

    Call before the rendering context is created. ``model`` is a ``mujoco.MjModel``.
    """
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), int(width))
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), int(height))
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0.0
    # A plane's third size is only its rendering grid spacing. The scene's water plane has
    # 1 m over tens of kilometres, which MuJoCo caps at its maximum grid: tens of thousands
    # of quads every frame, 80-90 % of a frame's cost on llvmpipe (bench render: 37 -> 200
    # frames/s on Djibouti's top view). A 10 x 10 grid draws the same picture. The grid is
    # baked when the GL context is made, hence here.
    planes = np.flatnonzero(
        (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & (model.geom_size[:, 0] > 0)
    )
    for g in planes:
        model.geom_size[g, 2] = max(model.geom_size[g, 2], 0.1 * model.geom_size[g, :2].max())
    # Looking straight down the headlight's specular washes the chart out: dim it.
    model.vis.headlight.specular[:] = 0.1


@dataclass
class Overlays:
    """What to draw over the scene. Polylines are (n, 2) world metres (x east, y north)."""

    route: np.ndarray | None = None
    track: np.ndarray | None = None
    waypoints: np.ndarray | None = None
    beams: bool = False
    ships: bool = False  # a heading marker at least 14 px long on every ship (top view)


def _mj_model(physics_or_model):
    m = getattr(physics_or_model, "model", physics_or_model)
    return getattr(m, "ptr", m)


def _mj_data(physics):
    d = physics.data
    return getattr(d, "ptr", d)


class EpisodeRenderer:
    """Renders RGB frames of a :class:`~smasv_mj.tasks.NavigationPhysics` from one camera.

    Args:
        physics: the task's physics (``env.physics``).
        camera: ``top``, ``chase`` or ``follow``.
        width, height: frame size in pixels.
        follow_width_m: ground width of the ``follow`` view, m (default twice the lidar
            range of ``ship``, the radar radius, so the whole radar circle is in view).
        ship: the ship the ``follow`` camera and the beams belong to.
        lean: apply :func:`lean_model_visuals` and :data:`LEAN_RENDER_FLAGS`. The model's
            visual settings are changed in place (rendering only; physics is unaffected).
        chart_texture: draw the chart raster on the water plane (land beyond the island
            tiles shows). Off, the plane is plain water blue and frames are ~40 % faster on
            llvmpipe (texture sampling); the island tiles near navigable water still show.
    """

    def __init__(
        self,
        physics,
        camera: str = "top",
        width: int = 640,
        height: int = 480,
        *,
        follow_width_m: float | None = None,
        ship: str = "own",
        lean: bool = True,
        chart_texture: bool = True,
    ):
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        if width < 16 or height < 16:
            raise ValueError(f"frame size must be at least 16 x 16, got {width} x {height}")
        self.physics = physics
        self.camera = camera
        self.width, self.height = int(width), int(height)
        self.ship = ship
        if follow_width_m is None:  # the radar picture: the lidar's range on either side
            follow_width_m = 2.0 * physics.lidar_range_m(ship)
        self.follow_width_m = float(follow_width_m)
        model = _mj_model(physics)
        self._model = model
        if lean:
            lean_model_visuals(model, width, height)
        else:
            model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
            model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self._renderer = mujoco.Renderer(model, self.height, self.width, max_geom=20000)
        self._option = mujoco.MjvOption()
        # MuJoCo draws every rangefinder ray by default (24 per ship, yellow): our beam overlay
        # replaces them, only when asked for, coloured by hit / no hit.
        self._option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        if lean:
            for flag, value in LEAN_RENDER_FLAGS.items():
                self._renderer.scene.flags[flag] = value
            self._nearest_texture_filters()
        self._extent = float(model.stat.extent)
        self._plain_mats: list[int] = []
        if not chart_texture:
            self._option.flags[mujoco.mjtVisFlag.mjVIS_TEXTURE] = 0
            rgb_role = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
            self._plain_mats = [
                i for i in range(model.nmat) if int(model.mat_texid[i, rgb_role]) >= 0
            ]
        self._cam = mujoco.MjvCamera()
        if camera == "follow":
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._cam.elevation = -90.0
            self._cam.azimuth = 90.0  # screen up = north
            fovy = float(model.vis.global_.fovy)
            aspect = self.width / self.height
            half_w = 0.5 * self.follow_width_m
            self._cam.distance = half_w / (aspect * math.tan(math.radians(fovy) / 2))
            self._height_m = self._cam.distance
            self._metres_per_px = self.follow_width_m / self.width
            self._znear_m = 0.5 * self._height_m
        else:
            cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                raise ValueError(f"the scene has no camera named {camera!r}")
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._cam.fixedcamid = cam_id
            fovy = math.radians(float(model.cam_fovy[cam_id]))
            if camera == "top":
                z = float(model.cam_pos0[cam_id][2])
                self._height_m = z
                self._metres_per_px = 2.0 * z * math.tan(fovy / 2) / self.height
                self._znear_m = 0.5 * z
            else:
                self._height_m = 150.0
                self._metres_per_px = 1.0
                self._znear_m = 20.0
        self._znear_rel = self._znear_m / self._extent
        self._zfar_rel = float(model.vis.map.zfar)

    def _nearest_texture_filters(self) -> None:
        """Sample 2-D textures (the chart on the water plane) nearest-neighbour.

        MuJoCo uploads them with trilinear mipmapping, which costs llvmpipe about 40 % of a
        top-view frame (measured by ``bench render``: 23 vs 39 frames/s); the chart is a
        two-colour raster, so nearest sampling looks the same.
        """
        from OpenGL import GL

        ctx = self._renderer._mjr_context
        self._renderer._gl_context.make_current()
        for i in range(int(ctx.ntexture)):
            if int(ctx.textureType[i]) == int(mujoco.mjtTexture.mjTEXTURE_2D):
                GL.glBindTexture(GL.GL_TEXTURE_2D, int(ctx.texture[i]))
                GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_NEAREST)
                GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_NEAREST)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

    @property
    def metres_per_pixel(self) -> float:
        """Ground size of one pixel at the centre of the view, m (for overlay widths)."""
        return self._metres_per_px

    def close(self) -> None:
        """Free the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render(self, overlays: Overlays | None = None) -> np.ndarray:
        """One RGB frame, (height, width, 3) uint8."""
        model, data = self._model, _mj_data(self.physics)
        if self.camera == "follow":
            x, y = self.physics.position_xy(self.ship)
            self._cam.lookat[:] = (x, y, 0.0)
        znear_saved = float(model.vis.map.znear)
        model.vis.map.znear = self._znear_rel
        # Per frame, not in the model: another renderer of the same model may show textures.
        rgba_saved = model.mat_rgba[self._plain_mats].copy() if self._plain_mats else None
        if rgba_saved is not None:
            model.mat_rgba[self._plain_mats] = PLAIN_WATER_RGBA
        try:
            self._renderer.update_scene(data, self._cam, self._option)
        finally:
            model.vis.map.znear = znear_saved
            if rgba_saved is not None:
                model.mat_rgba[self._plain_mats] = rgba_saved
        if overlays is not None:
            self._add_overlays(overlays)
        return self._renderer.render()

    # ------------------------------------------------------------------ overlays
    def _add_overlays(self, ov: Overlays) -> None:
        scn = self._renderer.scene
        px = self._metres_per_px
        width = max(2.0 * px, 1.0)  # overlay lines about two pixels wide
        if ov.route is not None:
            self._polyline(scn, ov.route, ROUTE_RGBA, width)
        if ov.track is not None and len(ov.track) > 1:
            self._polyline(scn, ov.track, TRACK_RGBA, width, z=OVERLAY_Z_M + 0.5)
        if ov.waypoints is not None:
            r = 8.0 if self.camera == "chase" else max(4.0 * px, 20.0)
            for x, y in np.asarray(ov.waypoints, float).reshape(-1, 2):
                self._geom(
                    scn,
                    mujoco.mjtGeom.mjGEOM_SPHERE,
                    (r, r, r),
                    (x, y, OVERLAY_Z_M),
                    np.eye(3),
                    WAYPOINT_RGBA,
                )
        if ov.beams:
            self._beams(scn, max(1.0 * px, 0.5))
        if ov.ships:
            self._ship_markers(scn)

    def _geom(self, scn, gtype, size, pos, mat, rgba):
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(
            g,
            gtype,
            np.asarray(size, np.float64),
            np.asarray(pos, np.float64),
            np.asarray(mat, np.float64).reshape(9),
            np.asarray(rgba, np.float32),
        )
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.emission = 0.5  # flat, bright colours whatever the light
        g.specular = 0.0  # no white glare from the headlight in the top view
        g.shininess = 0.0
        scn.ngeom += 1
        return g

    def _segment(self, scn, a, b, rgba, width, z=OVERLAY_Z_M):
        # A flat box from a to b (a GL line is one pixel wide at any zoom; a box is as wide
        # as asked, so the route stays visible from the 100 km top view and the chase view).
        dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
        length = math.hypot(dx, dy)
        if length < 1e-6:
            return
        c, s = dx / length, dy / length
        mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), z)
        self._geom(scn, mujoco.mjtGeom.mjGEOM_BOX, (0.5 * length, 0.5 * width, 0.2), mid, mat, rgba)

    def _polyline(self, scn, pts, rgba, width, z=OVERLAY_Z_M):
        pts = np.asarray(pts, float).reshape(-1, 2)
        if len(pts) < 2:
            return
        # Thin out long tracks to about one segment per 3 pixels (they are drawn every frame).
        step_m = 3.0 * self._metres_per_px
        keep = [0]
        for i in range(1, len(pts) - 1):
            if np.hypot(*(pts[i] - pts[keep[-1]])) >= step_m:
                keep.append(i)
        keep.append(len(pts) - 1)
        pts = pts[keep]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            self._segment(scn, a, b, rgba, width, z)

    def _beams(self, scn, width):
        from smasv_mj.scene.hull import BEAM_SPACING_RAD, N_BEAMS

        ph = self.physics
        x, y = ph.position_xy(self.ship)
        psi = ph.heading(self.ship)
        ranges = ph.lidar_ranges(self.ship)
        limit = ph.lidar_range_m(self.ship)
        for k in range(N_BEAMS):
            bearing = psi + k * BEAM_SPACING_RAD  # NED, clockwise from north
            r = float(ranges[k])
            end = (x + r * math.sin(bearing), y + r * math.cos(bearing))
            hit = r < limit - 1e-6
            self._segment(scn, (x, y), end, BEAM_HIT_RGBA if hit else BEAM_RGBA, width, z=4.0)

    def _ship_markers(self, scn):
        ph = self.physics
        length = max(14.0 * self._metres_per_px, HULL_LENGTH_M)
        for name in ph.ship_names():
            x, y = ph.position_xy(name)
            if abs(x) > 1e5 * self._extent:  # parked (arrived or failed target)
                continue
            psi = ph.heading(name)
            f = np.array([math.sin(psi), math.cos(psi)])
            a, b = np.array([x, y]) - 0.5 * length * f, np.array([x, y]) + 0.5 * length * f
            rgba = OWN_RGBA if name == self.ship else TARGET_RGBA
            self._segment(scn, a, b, rgba, 0.35 * length, z=6.0)
            tip = b + 0.25 * length * f
            self._segment(scn, b, tip, rgba, 0.15 * length, z=6.0)


def side_by_side(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Frames of equal height next to each other (``--camera both``)."""
    return np.concatenate(list(frames), axis=1)
