"""MP4 videos of a run, rendered offscreen by MuJoCo from the trajectory's poses.

:func:`render_video` replays a :class:`pe_mujoco.spec.trajectory.Trajectory` in the scene model:
at each frame time it sets both robots' free-joint qpos from the interpolated (x, y, theta)
(with roll and pitch, and wheel angles integrated from the wheel speeds, when ``extra`` holds
them), calls ``mj_forward`` and renders. The simulation never renders, so a video costs the
simulation nothing; any trajectory of the scenario (kinematic or MuJoCo) can be replayed.

Cameras (``camera=``):
    "top"    top-down, centred on the robots' midpoint, its height set from their
             separation so both stay in view (x to the right, y up).
    "chase"  behind the pursuer along the line of sight to the evader (its bearing smoothed
             with a 1 s time constant), 30 degrees down, both robots in view.
    any other name: a camera of the model (e.g. the arena's fixed "top" is shadowed by the
             tracking one above, so use "overview"), rendered as is.

Each robot's path so far is drawn on the floor (a trail) and a robot drawn only a few pixels
long is ringed in its colour; both are painted onto the image in numpy after rendering (as
MuJoCo line geoms, hundreds of segments would slow llvmpipe ~2x).

Rendering settings (:class:`RenderSettings`), chosen for CPU rendering: shadows off
(``mjRND_SHADOW``), multisampling off (``model.vis.quality.offsamples = 0``), floor
reflection off (``mjRND_REFLECTION``), skybox only where visible (not top-down). On this
machine's CPU OpenGL (Mesa llvmpipe through EGL) a 640x480 frame then renders at ~100-120
frames/s, against ~11-13 frames/s with the model's own shadows and 4x multisampling
(:data:`HIGH_QUALITY`); a whole video, with the scene build and H.264 encoding in ffmpeg
alongside, comes out at ~55-70 frames/s depending on the load. ``experiments/overhead.py``
measures these.

The OpenGL backend is ``MUJOCO_GL`` (default ``egl``, set here before mujoco is imported when
unset). This module creates its own offscreen context of that backend, so it works even when
mujoco was imported earlier with another default. Videos are written by mediapy with the
ffmpeg binary of imageio-ffmpeg (H.264, yuv420p: width and height must be even). That
binary is FFmpeg 9, which dropped the ``-vsync`` option mediapy 1.2.7 passes when reading
(google/mediapy#88): :func:`configure_mediapy` points mediapy at a two-line wrapper that
passes ``-fps_mode`` instead, so ``mediapy.read_video`` works too.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"].lower() == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pe_mujoco.spec import constants as C  # noqa: E402
from pe_mujoco.spec.errors import UserError  # noqa: E402
from pe_mujoco.spec.robots import RobotSpec  # noqa: E402
from pe_mujoco.spec.robots import robot as default_robot  # noqa: E402
from pe_mujoco.spec.trajectory import Trajectory  # noqa: E402

CAMERAS = ("top", "chase")
#: libx264 preset and default constant rate factor. Encoding alone at 640x480 on this
#: machine: "medium" (x264's default) ~75 frames/s, "veryfast" ~140, "superfast" ~200,
#: "ultrafast" ~330 (files 5x larger). With rendering alongside on 2 cores, "superfast" at
#: crf 23 is ~15 % faster end to end than "veryfast" at crf 20, at ~1.5x the file size
#: (~0.08 MB per second of video) and no visible difference on this scene.
X264_PRESET = "superfast"
X264_CRF = 23.0
#: JPEG quality of a video's poster frame (:func:`poster_path`).
POSTER_JPEG_QUALITY = 90
#: Clearance (m) kept around the robots' centres in the tracking views (robot half length
#: 0.21 m plus margin).
VIEW_PAD_M = 1.2
#: Margin of the tracking views: the robots' half separation is scaled by this.
VIEW_MARGIN = 1.15
#: Smallest camera distance (m) of the tracking views.
MIN_DISTANCE_M = 3.0
#: Chase view: elevation (deg, negative looks down) and bearing smoothing time constant (s).
CHASE_ELEVATION_DEG = -30.0
CHASE_SMOOTHING_S = 1.0
#: Trail drawn behind each robot (path so far, on the floor): at most this many points,
#: line width in pixels, and the length (m) left out just behind the robot (under its body).
TRAIL_POINTS = 2000
TRAIL_WIDTH_PX = 2
TRAIL_GAP_M = 0.3
TRAIL_HEIGHT_M = 0.01
#: A robot drawn smaller than MARKER_MIN_PX pixels gets a ring of MARKER_RADIUS_PX around it.
MARKER_MIN_PX = 12.0
MARKER_RADIUS_PX = 9.0
#: Default playback: real time up to this many seconds of video, else sped up by the
#: smallest of 2, 5, 10, 20, ... that keeps the video this short (a 150 s run: 10x, 15 s).
MAX_PLAYBACK_S = 20.0
#: The last frame (the end state and its status) is held this long (s of video).
END_HOLD_S = 1.0
#: Plain floor colour of the videos (RGBA 0-1) when the grid replaces the texture.
FLOOR_RGBA = (0.30, 0.36, 0.43, 1.0)


#: Video option ranges, checked before anything is simulated (:func:`check_video_options`).
VIDEO_SUFFIXES = (".mp4",)
MAX_FPS = 240.0
MIN_SIDE_PX, MAX_SIDE_PX = 16, 4096


def model_cameras() -> tuple[str, ...]:
    """The camera names ``camera=`` accepts: the tracking views, then the arena's own
    (read from models/arena.xml; its fixed "top" is shadowed by the tracking one)."""
    import xml.etree.ElementTree as ET

    try:
        names = [c.get("name") for c in ET.parse(C.ARENA_XML).iter("camera")]
    except (OSError, ET.ParseError):
        names = []
    return CAMERAS + tuple(n for n in names if n and n not in CAMERAS)


def check_video_options(
    path, fps: float = 30.0, width: int = 640, height: int = 480, camera: str = "top",
    speed: float | None = None,
) -> None:  # fmt: skip
    """One-line :class:`UserError` for a video request that would fail after the run: the
    file (an ``.mp4``, not a folder), fps in (0, MAX_FPS], even sides in [MIN_SIDE_PX,
    MAX_SIDE_PX] pixels, a known camera, a speed > 0."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise UserError(f"--video {str(p)!r} is a directory: allowed an .mp4 file")
    if p.suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(f"--video {str(p)!r}: allowed a file ending in .mp4")
    if not (isinstance(fps, int | float) and 0 < fps <= MAX_FPS):
        raise UserError(f"--fps={fps!r}: allowed 0 < fps <= {MAX_FPS:g} (frames per second)")
    for name, v in (("width", width), ("height", height)):
        if not (MIN_SIDE_PX <= v <= MAX_SIDE_PX) or v % 2:
            raise UserError(
                f"--size={width}x{height}: {name} {v} px: allowed even sizes from "
                f"{MIN_SIDE_PX} to {MAX_SIDE_PX} pixels"
            )
    if camera not in model_cameras():
        raise UserError(f"--camera={camera!r}: allowed {', '.join(model_cameras())}")
    if speed is not None and not speed > 0:
        raise UserError(f"--speed={speed}: allowed > 0 (1 = real time, 10 = 10x faster)")


@dataclass(frozen=True)
class RenderSettings:
    """OpenGL quality switches, traded against speed on CPU rendering.

    Attributes:
        shadows: shadow mapping (``mjRND_SHADOW``); ~5x slower on llvmpipe.
        multisamples: MSAA samples of the offscreen buffer (``model.vis.quality.offsamples``);
            4 costs ~3x on llvmpipe.
        reflection: floor reflection (``mjRND_REFLECTION``), a second scene pass (~1.5x).
        skybox: draw the skybox (``mjRND_SKYBOX``; ~1.15x); None: only where it can be seen
            (not in the top-down view).
        trails: draw each robot's path so far as a line.
        markers: ring each robot in its colour where it is drawn only a few pixels long.
        overlay: text (scenario, model, time, playback speed, rho, status, which robot is
            which) and a scale bar (:mod:`pe_mujoco.outputs.overlay`).
        floor_grid: replace the floor's 1 m checker texture (moire when zoomed out) by a
            plain floor with grid lines at a spacing that follows the zoom.
    """

    shadows: bool = False
    multisamples: int = 0
    reflection: bool = False
    skybox: bool | None = None
    trails: bool = True
    markers: bool = True
    overlay: bool = True
    floor_grid: bool = True


#: The model's own look: shadows and 4x multisampling (slow on CPU; for comparison).
HIGH_QUALITY = RenderSettings(shadows=True, multisamples=4, reflection=True)


def _gl_context_class():
    """The GLContext class of the MUJOCO_GL backend (egl, osmesa or glfw)."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower().strip()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


_VSYNC_WRAPPER = """#!/bin/sh
# Written by pe_mujoco.outputs.video: mediapy <= 1.2.7 passes -vsync, which FFmpeg 9 removed
# (google/mediapy#88); pass its replacement -fps_mode (same values, FFmpeg >= 5.1) instead.
for a do
  shift
  if [ "$a" = "-vsync" ]; then set -- "$@" -fps_mode; else set -- "$@" "$a"; fi
done
exec {exe} "$@"
"""


def _accepts_vsync(exe: str) -> bool:
    """Whether this ffmpeg still takes the -vsync option (removed in FFmpeg 9)."""
    import subprocess

    cmd = [exe, "-hide_banner", "-loglevel", "error", "-f", "lavfi", "-i",
           "color=size=16x16:duration=0.04", "-vsync", "0", "-f", "null", "-"]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    return "Unrecognized option 'vsync'" not in res.stderr


@functools.cache
def mediapy_ffmpeg() -> str:
    """Path of an ffmpeg that mediapy can drive: imageio-ffmpeg's binary, or, when that
    binary rejects mediapy's ``-vsync`` (FFmpeg >= 9), a small shell wrapper around it that
    passes ``-fps_mode`` instead (written once to the temporary folder)."""
    import hashlib
    import shlex
    import tempfile

    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    if os.name != "posix" or _accepts_vsync(exe):
        return exe
    text = _VSYNC_WRAPPER.format(exe=shlex.quote(exe))
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / f"pe_mujoco-{os.getuid()}"
    folder.mkdir(mode=0o700, exist_ok=True)
    wrapper = folder / f"ffmpeg-{digest}"
    if not wrapper.is_file() or wrapper.read_text() != text:
        tmp = wrapper.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.chmod(0o755)
        tmp.replace(wrapper)
    return str(wrapper)


def configure_mediapy() -> None:
    """Point mediapy at :func:`mediapy_ffmpeg` (for writing and for ``read_video``)."""
    import mediapy

    mediapy.set_ffmpeg(mediapy_ffmpeg())


def auto_speed(duration_s: float, max_playback_s: float = MAX_PLAYBACK_S) -> float:
    """Default playback speed-up: 1 for runs up to ``max_playback_s``, else the smallest of
    2, 5, 10, 20, 50, ... that plays the run in at most ``max_playback_s`` seconds."""
    from pe_mujoco.outputs.overlay import nice_at_least

    if duration_s <= max_playback_s:
        return 1.0
    return nice_at_least(duration_s / max_playback_s)


def frame_times(traj: Trajectory, fps: float, speed: float = 1.0) -> np.ndarray:
    """Frame times (s of the run): 0, speed/fps, 2 speed/fps, ... up to the trajectory's
    last sample, which is always the last frame (the end state: capture, breach)."""
    if not fps > 0:
        raise ValueError(f"fps={fps!r}: must be > 0 (frames/s)")
    if not speed > 0:
        raise ValueError(f"speed={speed!r}: must be > 0 (1 = real time, 10 = ten times faster)")
    t0, t1 = float(traj.t[0]), float(traj.t[-1])
    step = float(speed) / float(fps)
    n = int(math.floor((t1 - t0) / step + 1e-9)) + 1
    times = t0 + np.arange(n) * step
    if t1 - times[-1] > 1e-9 * max(1.0, t1):
        times = np.append(times, t1)
    return times


def _quat_wxyz(yaw: np.ndarray, roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions (N, 4) of ZYX Euler angles (rad)."""
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=1,
    )


class Replay:
    """Poses of both robots of a trajectory at arbitrary times, as scene qpos.

    Positions and yaw are linearly interpolated (yaw is continuous in the trajectory);
    roll/pitch come from ``extra[<role>_roll_pitch_rad]`` when present (else 0); wheel
    angles (rad) are the trapezoidal integrals of ``extra[<role>_wheel_speed_rad_s]`` when
    present, else from the commanded (v, omega) through the ideal unicycle's wheel speeds.
    """

    def __init__(self, traj: Trajectory, robot: RobotSpec | None = None) -> None:
        self.traj = traj
        rs = robot or default_robot()
        t = np.asarray(traj.t, dtype=float)
        self.t = t
        #: every robot's attachment name (pe_mujoco.spec.constants.scene_robots): a team's
        #: further pursuers after the pursuer and the evader
        self.names = C.scene_robots(traj.n_pursuers)
        self.poses = {
            C.PURSUER: np.asarray(traj.pursuer_pose, dtype=float),
            C.EVADER: np.asarray(traj.evader_pose, dtype=float),
        }
        cmds = {C.PURSUER: traj.cmd_pursuer, C.EVADER: traj.cmd_evader}
        for i in range(1, traj.n_pursuers):  # a team (pe_mujoco.spec.trajectory)
            name = C.pursuer_name(i)
            self.poses[name] = np.asarray(traj.extra["team_pursuer_pose"][:, i], dtype=float)
            cmds[name] = traj.extra["team_cmd_pursuer"][:, i]
        self.tilt: dict[str, np.ndarray | None] = {}
        self.wheel_angle: dict[str, np.ndarray] = {}
        n = len(t)
        for role in self.names:
            rp = traj.extra.get(f"{role}_roll_pitch_rad")
            self.tilt[role] = (
                np.asarray(rp, float) if rp is not None and np.shape(rp) == (n, 2) else None
            )
            ws = traj.extra.get(f"{role}_wheel_speed_rad_s")
            if ws is None or np.shape(ws) != (n, 2):
                cmd = np.asarray(cmds[role], dtype=float)
                half = 0.5 * rs.track_m * cmd[:, 1]
                ws = np.column_stack([cmd[:, 0] - half, cmd[:, 0] + half]) / rs.wheel_radius_m
            ws = np.asarray(ws, dtype=float)
            dt = np.diff(t)[:, None]
            ang = np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * dt * (ws[1:] + ws[:-1]), 0)])
            self.wheel_angle[role] = ang

    def at(self, times: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Per robot: ``pose`` (N, 3) (m, m, rad), ``quat`` (N, 4) wxyz, ``wheels`` (N, 2) rad."""
        times = np.asarray(times, dtype=float)
        out = {}
        for role in self.names:
            pose = np.stack(
                [np.interp(times, self.t, self.poses[role][:, j]) for j in range(3)], axis=1
            )
            tilt = self.tilt[role]
            if tilt is None:
                roll = pitch = np.zeros_like(times)
            else:
                roll = np.interp(times, self.t, tilt[:, 0])
                pitch = np.interp(times, self.t, tilt[:, 1])
            ang = self.wheel_angle[role]
            wheels = np.stack([np.interp(times, self.t, ang[:, j]) for j in range(2)], axis=1)
            out[role] = {
                "pose": pose,
                "quat": _quat_wxyz(pose[:, 2], roll, pitch),
                "wheels": wheels,
            }
        return out


def _tracking_cameras(
    states: dict[str, dict[str, np.ndarray]],
    times: np.ndarray,
    camera: str,
    fovy_deg: float,
    aspect: float,
) -> np.ndarray:
    """Per frame (lookat x, y, z m, distance m, azimuth deg, elevation deg) of a tracking view."""
    p = states[C.PURSUER]["pose"][:, :2]
    e = states[C.EVADER]["pose"][:, :2]
    mid = 0.5 * (p + e)
    half_sep = 0.5 * np.hypot(*(e - p).T)
    if len(states) > 2 and camera == "top":
        # a team: the centre and half-diagonal of the box around every robot
        xy = np.stack([st["pose"][:, :2] for st in states.values()], axis=1)  # (T, R, 2)
        lo, hi = xy.min(axis=1), xy.max(axis=1)
        mid = 0.5 * (lo + hi)
        half_sep = 0.5 * np.hypot(*(hi - lo).T)
    tan_half = math.tan(math.radians(0.5 * fovy_deg))
    n = len(times)
    cams = np.zeros((n, 6))
    cams[:, 0:2] = mid
    if camera == "top":
        # both centres within the smaller half extent of the image, plus the pad
        dist = (VIEW_MARGIN * half_sep + VIEW_PAD_M) / (tan_half * min(1.0, aspect))
        cams[:, 3] = np.maximum(dist, MIN_DISTANCE_M)
        cams[:, 4] = 90.0
        cams[:, 5] = -90.0
        return cams
    # chase: behind the pursuer on the line of sight, looking at the midpoint
    bearing = np.unwrap(np.arctan2(e[:, 1] - p[:, 1], e[:, 0] - p[:, 0]))
    smooth = np.empty_like(bearing)
    smooth[0] = bearing[0]
    for i in range(1, n):
        a = 1.0 - math.exp(-(times[i] - times[i - 1]) / CHASE_SMOOTHING_S)
        smooth[i] = smooth[i - 1] + a * (bearing[i] - smooth[i - 1])
    el = math.radians(-CHASE_ELEVATION_DEG)
    beta = 0.85 * math.radians(0.5 * fovy_deg)
    # horizontal distance a from the camera to the midpoint such that the pursuer (near,
    # at a - s) stays above the image's bottom edge: a >= s tan(el+beta)/(tan(el+beta)-tan el)
    k = math.tan(el + beta) / (math.tan(el + beta) - math.tan(el))
    horizontal = k * (VIEW_MARGIN * half_sep + VIEW_PAD_M)
    cams[:, 3] = np.maximum(horizontal / math.cos(el), MIN_DISTANCE_M)
    cams[:, 4] = np.degrees(smooth)
    cams[:, 5] = CHASE_ELEVATION_DEG
    return cams


class OffscreenRenderer:
    """One offscreen OpenGL context, MjrContext and MjvScene for a compiled scene.

    Args:
        model, data: the scene (e.g. ``ScenePhysics.model`` / ``.data``); ``model``'s
            offscreen buffer size and ``offsamples`` are set from width, height, settings.
        width, height: image size (pixels).
        settings: :class:`RenderSettings`.
        camera: the camera that will be used ("top" switches the automatic skybox off).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        width: int,
        height: int,
        settings: RenderSettings = RenderSettings(),
        camera: str = "top",
    ) -> None:
        self.model, self.data = model, data
        self.width, self.height = int(width), int(height)
        self.settings = settings
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        model.vis.quality.offsamples = int(settings.multisamples)
        self._gl = _gl_context_class()(self.width, self.height)
        self._gl.make_current()
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.context)
        self.scene = mujoco.MjvScene(model, maxgeom=2000)
        self.option = mujoco.MjvOption()
        flags = self.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = settings.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = settings.reflection
        skybox = settings.skybox if settings.skybox is not None else camera != "top"
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = skybox
        self.rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self.camera = mujoco.MjvCamera()

    def set_free_camera(self, lookat, distance: float, azimuth: float, elevation: float) -> None:
        """Free camera at ``distance`` (m) from ``lookat`` (m), angles in degrees."""
        cam = self.camera
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat
        cam.distance = distance
        cam.azimuth = azimuth
        cam.elevation = elevation

    def set_model_camera(self, name: str) -> None:
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if cam_id < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            allowed = CAMERAS + tuple(n for n in names if n not in CAMERAS)
            raise UserError(f"camera={name!r}: allowed {allowed}")
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = cam_id

    def render(
        self,
        trails: list[tuple[np.ndarray, tuple[int, ...]]] = (),
        markers: list[tuple[np.ndarray, tuple[int, ...]]] = (),
        under: Callable[[np.ndarray], None] | None = None,
        marker_length: float = 0.42,
    ) -> np.ndarray:
        """The current data as an RGB image (height, width, 3) uint8 (a reused buffer).

        ``trails``: polylines (k, 3) in world coordinates (m) with an RGB colour, drawn over
        the image after rendering (projected with the scene's camera; no occlusion test,
        so keep them on the floor). ``markers``: robot centres (3,) (m) with a colour, ringed
        where the robot (``marker_length`` m long) is drawn smaller than MARKER_MIN_PX.
        ``under(img)`` paints on the image before the trails and markers (the floor grid).
        """
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model, self.data, self.option, None, self.camera,
            mujoco.mjtCatBit.mjCAT_ALL.value, self.scene,
        )  # fmt: skip
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.rect, self.context)
        self._view = self._view_of_scene()
        img = self._rgb[::-1]
        if under is not None:
            under(img)
        for pts, rgb in trails:
            if len(pts) >= 2:
                _draw_polyline(img, self.project(pts), rgb, TRAIL_WIDTH_PX)
        ring = MARKER_RADIUS_PX * np.stack(
            [np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))], 1
        )
        length = marker_length
        for center, rgb in markers:
            c = np.asarray(center, dtype=float)
            uv = self.project(np.stack([c, c + (length, 0, 0), c + (0, length, 0)]))
            if not np.isfinite(uv[0]).all():
                continue
            size = np.nanmax(np.hypot(*(uv[1:] - uv[0]).T))
            if not size >= MARKER_MIN_PX:
                _draw_polyline(img, uv[0] + ring, rgb, 2)
        return img

    def _view_of_scene(self) -> tuple:
        """The last rendered view's camera, read once per frame for :meth:`project`: eye
        position (mean of the two eyes), forward, right and up axes, near plane, frustum."""
        c0, c1 = self.scene.camera[0], self.scene.camera[1]
        pos = 0.5 * (np.asarray(c0.pos) + np.asarray(c1.pos))  # mono: mean of the two eyes
        fwd, up = np.asarray(c0.forward, float), np.asarray(c0.up, float)
        near, top, bottom = float(c0.frustum_near), float(c0.frustum_top), float(c0.frustum_bottom)
        half_w = 0.5 * (top - bottom) * self.width / self.height
        left = float(c0.frustum_center) - half_w
        return pos, fwd, np.cross(fwd, up), up, near, top, bottom, half_w, left

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (k, 2) (column, row from the top-left) of world points (k, 3)
        (m) in the last rendered view; NaN behind the near plane."""
        view = getattr(self, "_view", None)
        pos, fwd, right, up, near, top, bottom, half_w, left = view or self._view_of_scene()
        d = np.asarray(points, dtype=float) - pos
        z = d @ fwd
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = (d @ right) * near / z
            yn = (d @ up) * near / z
        uv = np.stack(
            [(xn - left) / (2.0 * half_w) * self.width, (top - yn) / (top - bottom) * self.height],
            axis=1,
        )
        uv[z <= near] = np.nan
        return uv

    def close(self) -> None:
        if getattr(self, "context", None) is not None:
            self.context.free()
            self.context = None
        if getattr(self, "_gl", None) is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _scene_physics(scenario):
    """A compiled scene of the scenario's MuJoCo options (patches, pass-through)."""
    from pe_mujoco.engines.mujoco.serial import build_physics, mujoco_config

    return build_physics(mujoco_config(scenario), scenario.n_pursuers)


@dataclass(frozen=True)
class OverlayInfo:
    """What the overlay writes besides time and range: a title (scenario, model), the
    playback speed-up, and how the run ended (``status``, ``event_time`` s)."""

    title: str = ""
    speed: float = 1.0
    status: str = "time_limit"
    event_time: float | None = None
    role: str = "pursuit"


def overlay_info(scenario, traj: Trajectory, model: str = "", speed: float = 1.0) -> OverlayInfo:
    """The :class:`OverlayInfo` of a run of ``scenario``."""
    status = traj.status
    event = traj.capture_time if traj.capture_time is not None else traj.breach_time
    if event is None and status != "time_limit":
        event = float(traj.t[-1])
    name = getattr(scenario, "name", "")
    title = f"{name} \u00b7 {model}" if model else name
    return OverlayInfo(title=title, speed=float(speed), status=status, event_time=event,
                       role=traj.role)  # fmt: skip


def _status_line(info: OverlayInfo, t: float, t_end: float) -> str:
    if t < t_end - 1e-9:
        return f"{info.role}: running"
    at = f" at {info.event_time:.3f} s" if info.event_time is not None else ""
    return {
        "captured": f"captured{at}",
        "contact": f"chassis contact{at}",
        "safety_breach": f"SAFETY BREACH{at} (\u03c1 \u2264 \u03c1_min)",
        "time_limit": f"time limit ({t_end:g} s)",
    }.get(info.status, f"{info.status}{at}")


def _px_per_m(r: OffscreenRenderer, center: np.ndarray) -> float:
    """Pixels per metre on the floor at ``center`` (x, y) in the last rendered view."""
    c = np.array([center[0], center[1], 0.0])
    uv = r.project(np.stack([c, c + (1.0, 0, 0), c + (0, 1.0, 0)]))
    if not np.isfinite(uv).all():
        return float("nan")
    return float(np.max(np.hypot(*(uv[1:] - uv[0]).T)))


def _plain_floor(model: mujoco.MjModel) -> None:
    """Give the floor a plain, matte material (before the MjrContext copies textures)."""
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.FLOOR_GEOM)
    if gid < 0:
        return
    mat = int(model.geom_matid[gid])
    if mat < 0:
        model.geom_rgba[gid] = FLOOR_RGBA
        return
    model.mat_texid[mat] = -1
    model.mat_rgba[mat] = FLOOR_RGBA
    model.mat_specular[mat] = 0.0
    model.mat_reflectance[mat] = 0.0


def _decorate(
    img: np.ndarray,
    r: OffscreenRenderer,
    info: OverlayInfo,
    t: float,
    t_end: float,
    rho: float,
    centers: dict[str, np.ndarray],
    settings: RenderSettings,
    camera_distance: float,
) -> None:
    """Floor grid, robot labels, text box and scale bar on a rendered frame (in place)."""
    from pe_mujoco.outputs import overlay as ov

    mid = 0.5 * (centers[C.PURSUER][:2] + centers[C.EVADER][:2])
    ppm = _px_per_m(r, mid)
    grid = ov.grid_spacing(ppm) if settings.floor_grid and ppm > 0 else None
    if not settings.overlay:
        return
    font = ov.font_for_height(img.shape[0])
    labels = _labels(centers)
    for role, letter in labels.items():
        uv = r.project(np.array([[centers[role][0], centers[role][1], 0.1]]))[0]
        if np.isfinite(uv).all():
            glyph = font.render(letter)
            ov._blend(img, int(uv[1]) + 9, int(uv[0]) + 9, glyph, (0, 0, 0))  # shadow
            ov._blend(img, int(uv[1]) + 8, int(uv[0]) + 8, glyph, _label_rgb(role))
    speed = "real time" if info.speed == 1 else f"{info.speed:g}\u00d7 speed"
    rho_name = "min \u03c1_i" if len(centers) > 2 else "\u03c1"  # a team: the nearest pursuer
    white = (255, 255, 255)
    lines = [
        (info.title, white),
        (f"t = {t:7.2f} s  ({speed})", white),
        (f"{rho_name} = {rho:8.3f} m", white),
        (_status_line(info, t, t_end), (255, 120, 110) if info.status == "safety_breach"
         and t >= t_end - 1e-9 else white),
        *_legend(labels),
    ]  # fmt: skip
    ov.draw_text_box(img, [ln for ln in lines if ln[0]], "top-left")
    length = ov.draw_scale_bar(img, ppm)
    if length is not None and grid is not None:
        ov.draw_text_box(img, [(f"grid {ov.format_length(grid)}", white)], "bottom-right")


def _grid_painter(r: OffscreenRenderer, centers: dict[str, np.ndarray], camera_distance: float):
    """``under`` callback of :meth:`OffscreenRenderer.render`: the zoom-following floor grid."""
    from pe_mujoco.outputs import overlay as ov

    def paint(img: np.ndarray) -> None:
        mid = 0.5 * (centers[C.PURSUER][:2] + centers[C.EVADER][:2])
        ppm = _px_per_m(r, mid)
        if not ppm > 0:
            return
        top_down = r.camera.type == mujoco.mjtCamera.mjCAMERA_FREE and r.camera.elevation <= -89
        top_down = top_down and abs(r.camera.azimuth - 90.0) < 1e-6  # x along the columns
        half = 0.8 * max(img.shape[:2]) / ppm if top_down else 3.0 * camera_distance
        floor = tuple(int(255 * c) for c in FLOOR_RGBA[:3])
        ov.draw_floor_grid(img, r.project, mid, min(half, 400.0), ov.grid_spacing(ppm), floor,
                           top_down=top_down)  # fmt: skip

    return paint


def _labels(centers: dict[str, np.ndarray]) -> dict[str, str]:
    """The letters drawn at each robot: P and E one-on-one; P1..PN and E for a team."""
    team = len(centers) > 2
    return {name: ("E" if name == C.EVADER else
                   "P" + (name[len(C.PURSUER):] or "1") if team else "P")
            for name in centers}  # fmt: skip


def _legend(labels: dict[str, str]) -> list[tuple[str, tuple[int, ...]]]:
    """The legend lines of the text box: one per robot, in its colour."""
    if len(labels) == 2:
        return [("\u25a0 P pursuer (blue)", _label_rgb(C.PURSUER)),
                ("\u25a0 E evader (red)", _label_rgb(C.EVADER))]  # fmt: skip
    pursuers = [n for n in labels if n != C.EVADER]
    return [(f"\u25a0 {labels[n]} pursuer", _label_rgb(n)) for n in pursuers] + [
        ("\u25a0 E evader", _label_rgb(C.EVADER))]  # fmt: skip


def _label_rgb(role: str) -> tuple[int, ...]:
    """The role's colour lightened for text on a dark box."""
    rgb = np.asarray(_role_rgb(role), dtype=float)
    return tuple(int(v) for v in (rgb + 0.45 * (255 - rgb)).round())


def render_frames(
    scenario,
    traj: Trajectory,
    times: np.ndarray,
    width: int = 640,
    height: int = 480,
    camera: str = "top",
    settings: RenderSettings = RenderSettings(),
    info: OverlayInfo | None = None,
) -> Iterator[np.ndarray]:
    """Frames (height, width, 3) uint8 of ``traj`` replayed at ``times`` (s).

    ``info``: what the overlay says (default :func:`overlay_info` of the run, real time).
    Each yielded frame is a view of a reused buffer: copy it to keep it.
    """
    dm_physics, sp = _scene_physics(scenario)
    model, data = sp.model, sp.data
    if settings.floor_grid:
        _plain_floor(model)
    info = overlay_info(scenario, traj) if info is None else info
    rs = sp.robot_spec
    replay = Replay(traj, rs)
    states = replay.at(times)
    # a team: the range of the nearest pursuer
    ranges = traj.extra["team_rho"].min(axis=1) if traj.n_pursuers > 1 else traj.rho
    rho = np.interp(times, replay.t, np.asarray(ranges, dtype=float))
    t_end = float(traj.t[-1])
    tracking = camera in CAMERAS
    cams = None
    if tracking:
        fovy = float(model.vis.global_.fovy)
        cams = _tracking_cameras(states, times, camera, fovy, width / height)
    robots = sp.robots
    mujoco.mj_resetData(model, data)
    with OffscreenRenderer(model, data, width, height, settings, camera) as r:
        if not tracking:
            r.set_model_camera(camera)
        path_xy = {role: np.asarray(replay.poses[role][:, :2]) for role in replay.names}
        for i, t in enumerate(times):
            for role in replay.names:
                idx = robots[role]
                st = states[role]
                a = idx.qpos
                data.qpos[a] = st["pose"][i, 0]
                data.qpos[a + 1] = st["pose"][i, 1]
                data.qpos[a + 2] = rs.settled_axle_height_m
                data.qpos[a + 3 : a + 7] = st["quat"][i]
                data.qpos[idx.wheel_qpos] = st["wheels"][i]
            mujoco.mj_forward(model, data)
            distance = float(model.stat.extent)
            if cams is not None:
                c = cams[i]
                r.set_free_camera(c[0:3], c[3], c[4], c[5])
                distance = float(c[3])
            trails, markers = [], []
            k = int(np.searchsorted(replay.t, t, side="right"))
            centers = {}
            for role in replay.names:
                now = states[role]["pose"][i]
                centers[role] = now
                if settings.trails:
                    trails.append(_trail(path_xy[role][:k], now, role))
                if settings.markers:
                    markers.append((np.array([now[0], now[1], 0.1]), _role_rgb(role)))
            under = _grid_painter(r, centers, distance) if settings.floor_grid else None
            img = r.render(trails, markers, under, marker_length=2.0 * rs.chassis_half_extents_m[0])
            if settings.overlay or settings.floor_grid:
                _decorate(img, r, info, float(t), t_end, float(rho[i]), centers, settings,
                          distance)  # fmt: skip
            yield img
    del dm_physics


def _trail(xy: np.ndarray, now: np.ndarray, role: str) -> tuple[np.ndarray, tuple[int, ...]]:
    """The path so far (k, 3) (m), at most TRAIL_POINTS points, ending TRAIL_GAP_M behind
    the robot's current position ``now`` (x, y, ...), in the role's colour (RGB 0-255)."""
    xy = np.vstack([xy, now[None, :2]]) if len(xy) else now[None, :2]
    far = np.hypot(*(xy - now[None, :2]).T) >= TRAIL_GAP_M
    last = int(np.flatnonzero(far)[-1]) + 1 if far.any() else 0
    xy = xy[:last]
    if len(xy) > TRAIL_POINTS:
        xy = xy[np.linspace(0, len(xy) - 1, TRAIL_POINTS).round().astype(int)]
    pts = np.column_stack([xy, np.full(len(xy), TRAIL_HEIGHT_M)])
    return pts, _role_rgb(role)


def _role_rgb(role: str) -> tuple[int, ...]:
    """The robot's body paint (a team's pursuers each their own, pe_mujoco.spec.constants)."""
    return tuple(int(round(255 * c)) for c in C.robot_rgba(role)[:3])


def _draw_polyline(img: np.ndarray, uv: np.ndarray, rgb, width: int) -> None:
    """Draw the polyline through pixel points ``uv`` (k, 2) on ``img`` in place: each
    segment sampled every half pixel, each sample a ``width`` x ``width`` square."""
    a, b = uv[:-1], uv[1:]
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    a, b = a[ok], b[ok]
    if not len(a):
        return
    n = np.ceil(2.0 * np.hypot(*(b - a).T)).astype(int) + 1
    n = np.minimum(n, 4 * (img.shape[0] + img.shape[1]))  # clip absurdly long segments
    seg = np.repeat(np.arange(len(a)), n)
    start = np.repeat(np.cumsum(n) - n, n)
    frac = (np.arange(int(n.sum())) - start) / np.maximum(np.repeat(n, n) - 1, 1)
    pts = a[seg] + frac[:, None] * (b - a)[seg]
    h, w = img.shape[:2]
    # the square's pixels as integer offsets of its corner (floor(x + k) = floor(x) + k),
    # all painted by one indexed assignment
    u0 = np.floor(pts[:, 0] - 0.5 * (width - 1)).astype(int)
    v0 = np.floor(pts[:, 1] - 0.5 * (width - 1)).astype(int)
    k = np.arange(width)
    u = (u0[:, None, None] + k[:, None]).repeat(width, axis=2).ravel()
    v = (v0[:, None, None] + k[None, :]).repeat(width, axis=1).ravel()
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    img[v[inside], u[inside]] = np.asarray(rgb, dtype=np.uint8)


def render_video(
    scenario,
    traj: Trajectory,
    path: str | Path,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str = "top",
    settings: RenderSettings | None = None,
    progress: bool = False,
    crf: float = X264_CRF,
    speed: float | None = None,
    model_name: str = "",
    poster: bool = False,
) -> Path:
    """Render ``traj`` of ``scenario`` to an H.264 MP4 at ``path``; returns the path.

    The MP4's index (moov atom) is written before its frames (``-movflags +faststart``), so
    a browser shows the first frame and the length as soon as the file's head has loaded.

    Args:
        scenario: the scenario (its MuJoCo options build the scene: patches, colours).
        traj: the run to replay (normally the MuJoCo one; a kinematic one works too).
        path: output .mp4; its folder is created.
        fps: frames per second of the video (frames at t = k speed / fps s of the run, up
            to the trajectory's end, whose frame is held END_HOLD_S seconds).
        speed: playback speed-up (1 = real time); None: :func:`auto_speed` (real time up to
            MAX_PLAYBACK_S seconds, a 150 s run 10x).
        model_name: the model named in the overlay ("MuJoCo", "kinematic").
        width, height: pixels, both even (yuv420p).
        camera: "top" (tracking top-down), "chase" or a model camera name (module docstring).
        settings: :class:`RenderSettings` (default: the fast one).
        progress: show a tqdm progress bar.
        crf: H.264 constant rate factor (lower is better quality and larger, 18-28 typical).
        poster: also write the last frame (the end state) as a JPEG at
            :func:`poster_path` (a web page's ``<video poster=...>``: no black box before
            the video loads).
    """
    import mediapy

    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ValueError(f"width={width!r}, height={height!r}: must be even and > 0 (pixels)")
    settings = RenderSettings() if settings is None else settings
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    configure_mediapy()
    speed = auto_speed(float(traj.t[-1] - traj.t[0])) if speed is None else float(speed)
    times = frame_times(traj, fps, speed)
    hold = int(round(END_HOLD_S * fps))
    info = overlay_info(scenario, traj, model_name, speed)
    frames = render_frames(scenario, traj, times, width, height, camera, settings, info)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, total=len(times), desc=f"video {path.name}", unit="frame")
    writer = mediapy.VideoWriter(
        path, shape=(height, width), fps=fps, crf=crf,
        ffmpeg_args=["-preset", X264_PRESET, "-movflags", "+faststart"],
    )  # fmt: skip
    try:
        with writer:
            frame = None
            for frame in frames:
                writer.add_image(frame)
            for _ in range(hold if frame is not None else 0):  # hold the end state
                writer.add_image(frame)
        if poster and frame is not None:
            from PIL import Image

            Image.fromarray(frame).save(poster_path(path), quality=POSTER_JPEG_QUALITY)
    except BaseException:
        path.unlink(missing_ok=True)  # no partial video
        poster_path(path).unlink(missing_ok=True)
        raise
    return path


def poster_path(video: str | Path) -> Path:
    """Where :func:`render_video` writes a video's poster frame: ``NAME.jpg`` beside
    ``NAME.mp4``."""
    return Path(video).with_suffix(".jpg")
