"""Exteroception: base lidars, a wrist depth camera and RGB cameras (optional observation keys).

``EnvConfig.perception`` selects any subset of :data:`PERCEPTION` (default none: the observation is
the proprioceptive one of ``door_gym.layout``). Each sensor is a frozen config section of
``EnvConfig`` (``lidar``, ``wrist_depth``, ``rgb``; field names unique, so ``gym.make(id,
perception=("lidar",), lidar_resolution=0.01)`` works) whose ``build(env)`` returns the sensor,
like the action terms of ``door_gym.actions``:

| key | shape, dtype | sensor | unit |
|---|---|---|---|
| ``lidar`` | (n_front + n_rear,) float32 | planar scans from the base, front scanner then rear, each counter-clockwise | m (range; ``lidar_range[1]`` = no return) |
| ``wrist_depth`` | (height, width) float32 | depth image of the hand camera, row 0 at the top | m (z-depth along the optical axis; 0 = no return) |
| ``head_rgb``, ``wrist_rgb`` | (height, width, 3) uint8 | RGB images of the mast and hand cameras | - |

**Ray casting** (``lidar``, ``wrist_depth``): ``mujoco.mj_multiRay`` from the sensor's origin, no
GL. MuJoCo's ray test sees *visible* geoms (rgba alpha > 0) of the enabled geom groups; door_gym
puts every geom of the robot in group :data:`door_gym.model.robot.ROBOT_GEOM_GROUP` (2, drawn by
default) and casts with that group off: the robot never sees itself. That is what a real mounting
achieves: the Ridgeback's scanners sit in the chassis' front and rear bumpers at 0.2 m, below the
arm, and the chassis' own sectors are masked in the driver; a wrist camera's fixed view of the
finger tips is masked by its pixels (here the fingers are simply absent from the depth image; the
RGB image shows them).

**Noise** (off by default; all draws from ``env.np_random``, so a seed fixes the scans):

* lidar: each ray is dropped with probability ``lidar_dropout`` (reads ``lidar_range[1]``, no
  return), a return gets Gaussian range noise of ``lidar_noise_std`` [m] (a Hokuyo UST-10LX
  states +-40 mm accuracy: ``lidar_noise_std=0.02`` is about that), then clipped to ``lidar_range``.
* depth: a pixel is dropped with probability ``depth_dropout`` (reads 0), a return gets Gaussian
  noise of standard deviation ``depth_noise * z**2`` [m] (stereo depth error grows with the
  square of the distance; a RealSense D405 is about 0.002 / m at its working range).

RGB rendering needs OpenGL (``MUJOCO_GL=egl`` or ``osmesa`` headless; software GL costs tens of
milliseconds a frame, a GPU well under one) and is done once per step for every camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from door_gym.validation import check_reals

#: The sensor names ``EnvConfig.perception`` accepts (a tuple of any of them).
PERCEPTION: tuple[str, ...] = ("lidar", "wrist_depth", "rgb")
#: The RGB cameras of the robot (``door_gym.model.robot``: ``head_camera`` on a mast, ``wrist_camera`` on the hand).
RGB_CAMERAS: tuple[str, ...] = ("head", "wrist")
#: Geom groups the depth camera sees: every group but the robot's (``ROBOT_GEOM_GROUP`` = 2).
_RAY_GROUPS = np.array([1, 1, 0, 1, 1, 1], dtype=np.uint8)
#: ... and the planar lidar: also without group 1, the geoms that are never in a horizontal scan
#: plane above the floor (the floor itself, the sliding door's rail above the panel): fewer tests per ray.
_SCAN_GROUPS = np.array([1, 0, 0, 1, 1, 1], dtype=np.uint8)


def _check_range(obj: Any, name: str, low: float = 0.0) -> None:
    lo, hi = getattr(obj, name)
    if not (low <= lo < hi and math.isfinite(hi)):
        raise ValueError(f"{type(obj).__name__}.{name} must be a (near, far) range with {low} <= near < far < inf [m], got {(lo, hi)}")


def _check_size(obj: Any, name: str, most: int) -> None:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= most:
        raise ValueError(f"{type(obj).__name__}.{name} must be an int in [1, {most}] (pixels), got {value!r}")


def _check_probability(obj: Any, name: str) -> None:
    if not 0.0 <= getattr(obj, name) < 1.0:
        raise ValueError(f"{type(obj).__name__}.{name} must be a probability in [0, 1), got {getattr(obj, name)!r}")


@dataclass(frozen=True)
class LidarConfig:
    """Planar laser scanners on the base (``perception`` key ``lidar``), like the Ridgeback's two
    Hokuyo UST-10LX: one in the front bumper looking forward, one in the rear looking back, each
    with a 270 deg field of view, at 0.2 m above the floor (below the arm; the chassis is 0.3 m)."""

    lidar_mounts: tuple[tuple[float, float, float], ...] | None = None
    """Scanners as (x [m], y [m], yaw [rad]) in the base frame; None: the centres of the base's front
    and rear faces (``RobotConfig.base_size``), looking forward and back."""
    lidar_height: float = 0.2
    """Scan plane above the floor [m]."""
    lidar_fov: float = float(np.deg2rad(270.0))
    """Field of view of each scanner [rad], centred on its yaw."""
    lidar_resolution: float = float(np.deg2rad(1.0))
    """Angle between two rays [rad] (the UST-10LX: 0.25 deg; 1 deg keeps the observation small)."""
    lidar_range: tuple[float, float] = (0.06, 10.0)
    """(min, max) range [m]: a return nearer than min or beyond max reads max (no return)."""
    lidar_noise_std: float = 0.0
    """Gaussian range noise [m] on every return (off by default)."""
    lidar_dropout: float = 0.0
    """Probability that a ray gives no return (reads max) (off by default)."""

    def __post_init__(self) -> None:
        check_reals(self)
        if self.lidar_mounts is not None:
            mounts = tuple(tuple(float(v) for v in m) for m in self.lidar_mounts)
            if not mounts or any(len(m) != 3 or not all(math.isfinite(v) for v in m) for m in mounts):
                raise ValueError(f"LidarConfig.lidar_mounts must be None or a non-empty tuple of (x, y, yaw), got {self.lidar_mounts!r}")
            object.__setattr__(self, "lidar_mounts", mounts)
        if not 0.0 < self.lidar_height < 2.0:
            raise ValueError(f"LidarConfig.lidar_height must be in (0, 2) m, got {self.lidar_height!r}")
        if not 0.0 < self.lidar_fov <= 2 * math.pi:
            raise ValueError(f"LidarConfig.lidar_fov must be in (0, 2 pi] rad, got {self.lidar_fov!r}")
        if not 0.0 < self.lidar_resolution <= self.lidar_fov or self.lidar_fov / self.lidar_resolution > 4096:
            raise ValueError(f"LidarConfig.lidar_resolution must be in (0, lidar_fov] rad with at most 4096 rays, got {self.lidar_resolution!r}")
        _check_range(self, "lidar_range")
        if self.lidar_noise_std < 0:
            raise ValueError(f"LidarConfig.lidar_noise_std must be >= 0 m, got {self.lidar_noise_std!r}")
        _check_probability(self, "lidar_dropout")

    @property
    def rays_per_scanner(self) -> int:
        """Rays of one scanner: the field of view at ``lidar_resolution``, both ends included (271 by default)."""
        n = int(math.floor(self.lidar_fov / self.lidar_resolution + 1e-9)) + 1
        return n - 1 if self.lidar_fov >= 2 * math.pi - 1e-9 else n  # a full circle: the ends coincide

    def mounts(self, base_size: tuple[float, float, float]) -> np.ndarray:
        """(n_scanners, 3) mounts (x, y, yaw) in the base frame (see ``lidar_mounts``)."""
        if self.lidar_mounts is not None:
            return np.asarray(self.lidar_mounts, dtype=float)
        hx = 0.5 * float(base_size[0])
        return np.array([[hx, 0.0, 0.0], [-hx, 0.0, math.pi]])

    def ray_angles(self) -> np.ndarray:
        """Ray angles of one scanner relative to its yaw [rad], counter-clockwise."""
        n = self.rays_per_scanner
        return -0.5 * self.lidar_fov + self.lidar_resolution * np.arange(n)

    def build(self, env: Any) -> "Lidar":
        return Lidar(self, env.config.robot.base_size)


def lidar_points(ranges: Any, config: LidarConfig, base_size: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A ``lidar`` observation as points in the base frame: ((n, 2) [m], (n,) bool: a return).

    The inverse of the sensor's geometry, for a policy that has the robot's description (the
    mounts and the ray angles are the robot's, not the world's)."""
    ranges = np.asarray(ranges, dtype=float)
    mounts = config.mounts(base_size)
    n = config.rays_per_scanner
    if ranges.shape != (n * len(mounts),):
        raise ValueError(f"lidar ranges must have shape ({n * len(mounts)},) for this LidarConfig, got {ranges.shape}")
    near, far = config.lidar_range
    angles = np.concatenate([m[2] + config.ray_angles() for m in mounts])
    origin = np.repeat(mounts[:, :2], n, axis=0)
    points = origin + ranges[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    return points, (ranges >= near) & (ranges < far * (1 - 1e-6))


class _RaySensor:
    """A ray-cast sensor with one observation key: ``spaces`` ({key: Box}), ``read(env)`` ({key:
    ``observe(env)``}) and ``close()`` (nothing to release), the interface every sensor has."""

    key: str

    def read(self, env: Any) -> dict[str, np.ndarray]:
        return {self.key: self.observe(env)}

    def close(self) -> None:
        pass


class Lidar(_RaySensor):
    """The scanners of a :class:`LidarConfig` (``observe`` casts every ray once per call)."""

    key = "lidar"

    def __init__(self, config: LidarConfig, base_size: tuple[float, float, float]) -> None:
        self.config = config
        self._mounts = config.mounts(base_size)
        self._angles = config.ray_angles()
        self.size = len(self._mounts) * len(self._angles)
        n = len(self._angles)
        a = self._mounts[:, 2:3] + self._angles[None, :]  # (scanners, n): ray angles in the base frame
        self._cos, self._sin = np.cos(a), np.sin(a)
        self._vec = np.zeros((n, 3))
        self._vec_flat = self._vec.reshape(-1)  # a view: mj_multiRay reads the (n, 3) rows
        self._out = np.empty(self.size)
        self._views = [self._out[k * n:(k + 1) * n] for k in range(len(self._mounts))]
        self._pnt = np.empty(3)
        self._tmp = np.empty(n)
        self._mounts_list = self._mounts.tolist()
        self._geomid = np.empty(n, dtype=np.int32)
        self.space = spaces.Box(0.0, float(config.lidar_range[1]), (self.size,), np.float32)
        self.spaces = {self.key: self.space}

    def observe(self, env: Any) -> np.ndarray:
        m, d = env.model, env.data
        base = env._idx.robot.base_body
        bx, by = d.xpos[base][:2].tolist()
        xm = d.xmat[base]
        c, s = float(xm[0]), float(xm[3])  # cos and sin of the base's yaw (a yaw-only rotation)
        cfg, n = self.config, len(self._angles)
        near, far = cfg.lidar_range
        out, vec, pnt, tmp = self._out, self._vec, self._pnt, self._tmp
        pnt[2] = cfg.lidar_height
        for k, (mx, my, _) in enumerate(self._mounts_list):
            pnt[0], pnt[1] = bx + c * mx - s * my, by + s * mx + c * my
            ca, sa = self._cos[k], self._sin[k]
            np.multiply(ca, c, out=vec[:, 0])  # cos(yaw + angle) = c cos(angle) - s sin(angle)
            np.multiply(sa, s, out=tmp)
            vec[:, 0] -= tmp
            np.multiply(ca, s, out=vec[:, 1])  # sin(yaw + angle) = s cos(angle) + c sin(angle)
            np.multiply(sa, c, out=tmp)
            vec[:, 1] += tmp
            mujoco.mj_multiRay(m, d, pnt, self._vec_flat, _SCAN_GROUPS, 1, -1, self._geomid, self._views[k], None, n, far)
        if cfg.lidar_noise_std == 0 and cfg.lidar_dropout == 0:
            # a miss reads -1; the cutoff skips far geoms only by their bounding spheres
            return np.where((out >= near) & (out <= far), out, far).astype(np.float32)
        rng = env.np_random
        hit = (out >= near) & (out <= far)
        noisy = out
        if cfg.lidar_noise_std > 0:
            noisy = out + np.where(hit, rng.normal(0.0, cfg.lidar_noise_std, self.size), 0.0)
        if cfg.lidar_dropout > 0:
            hit &= rng.random(self.size) >= cfg.lidar_dropout
        return np.where(hit, np.clip(noisy, near, far), far).astype(np.float32)


@dataclass(frozen=True)
class DepthCameraConfig:
    """A depth camera on the hand (``perception`` key ``wrist_depth``), the model's ``wrist_camera``
    (5 cm off the approach axis, looking along it, the fingers at the bottom of the image; a
    RealSense D405-like vertical field of view), by ray casting: no GL needed."""

    depth_width: int = 64
    """Image width [pixels]."""
    depth_height: int = 48
    """Image height [pixels]."""
    depth_fovy: float = float(np.deg2rad(58.0))
    """Vertical field of view [rad] (the horizontal one follows from the aspect ratio, square pixels)."""
    depth_range: tuple[float, float] = (0.07, 2.0)
    """(near, far) [m] along the optical axis: outside it a pixel reads 0 (no return)."""
    depth_noise: float = 0.0
    """Depth noise coefficient [1/m]: Gaussian with standard deviation ``depth_noise * z**2`` (off by default)."""
    depth_dropout: float = 0.0
    """Probability that a pixel gives no return (reads 0) (off by default)."""

    def __post_init__(self) -> None:
        check_reals(self)
        _check_size(self, "depth_width", 1024)
        _check_size(self, "depth_height", 1024)
        if not 0.0 < self.depth_fovy < math.pi:
            raise ValueError(f"DepthCameraConfig.depth_fovy must be in (0, pi) rad, got {self.depth_fovy!r}")
        _check_range(self, "depth_range")
        if self.depth_noise < 0:
            raise ValueError(f"DepthCameraConfig.depth_noise must be >= 0 1/m, got {self.depth_noise!r}")
        _check_probability(self, "depth_dropout")

    def pixel_rays(self) -> np.ndarray:
        """(height * width, 3) unit rays of the pixel centres in the camera frame (MuJoCo's: x right,
        y up, looking along -z), row 0 at the top; ``[..., 2]`` is minus the cosine to the axis."""
        w, h = self.depth_width, self.depth_height
        f = 0.5 * h / math.tan(0.5 * self.depth_fovy)  # focal length [pixels]
        u = (np.arange(w) + 0.5 - 0.5 * w) / f
        v = (0.5 * h - (np.arange(h) + 0.5)) / f
        uu, vv = np.meshgrid(u, v)
        rays = np.stack([uu, vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def build(self, env: Any) -> "WristDepth":
        return WristDepth(self)


class WristDepth(_RaySensor):
    """The wrist camera's depth image (``observe`` casts one ray per pixel)."""

    key = "wrist_depth"

    def __init__(self, config: DepthCameraConfig) -> None:
        self.config = config
        self._rays_cam = config.pixel_rays()
        self._cos = -self._rays_cam[:, 2]  # z-depth = range x cos(angle to the optical axis)
        n = len(self._rays_cam)
        self._dist = np.empty(n)
        self._geomid = np.empty(n, dtype=np.int32)
        self.space = spaces.Box(0.0, float(config.depth_range[1]), (config.depth_height, config.depth_width), np.float32)
        self.spaces = {self.key: self.space}

    def observe(self, env: Any) -> np.ndarray:
        m, d = env.model, env.data
        cam = env._idx.robot.wrist_camera
        r = d.cam_xmat[cam].reshape(3, 3)
        vec = self._rays_cam @ r.T
        cfg, n = self.config, len(self._dist)
        near, far = cfg.depth_range
        mujoco.mj_multiRay(m, d, d.cam_xpos[cam].copy(), vec.reshape(-1), _RAY_GROUPS, 1, -1, self._geomid,
                           self._dist, None, n, far / float(self._cos.min()))
        z = self._dist * self._cos  # a miss (-1) gives z < 0
        rng = env.np_random
        if cfg.depth_noise > 0:
            z = z + rng.normal(0.0, 1.0, n) * cfg.depth_noise * z * z
        hit = (z >= near) & (z <= far)
        if cfg.depth_dropout > 0:
            hit &= rng.random(n) >= cfg.depth_dropout
        return np.where(hit, z, 0.0).astype(np.float32).reshape(cfg.depth_height, cfg.depth_width)


@dataclass(frozen=True)
class RGBCameraConfig:
    """RGB cameras of the robot (``perception`` key ``rgb``: one observation key ``<camera>_rgb``
    each), rendered by MuJoCo's OpenGL renderer: ``head`` on a mast at the base's rear (1.4 m high,
    pitched 25 deg down, looking over the arm at the mechanism) and ``wrist`` (the depth camera's
    pose). At most 640 x 480 (the model's offscreen buffer)."""

    rgb_cameras: tuple[str, ...] = RGB_CAMERAS
    """Which cameras, any of ``RGB_CAMERAS``."""
    rgb_width: int = 128
    """Image width [pixels]."""
    rgb_height: int = 96
    """Image height [pixels]."""
    rgb_fovy: float = float(np.deg2rad(58.0))
    """Vertical field of view of every camera [rad]."""

    def __post_init__(self) -> None:
        check_reals(self)
        cams = tuple(self.rgb_cameras) if isinstance(self.rgb_cameras, (tuple, list)) else None
        if not cams or any(c not in RGB_CAMERAS for c in cams) or len(set(cams)) != len(cams):
            raise ValueError(f"RGBCameraConfig.rgb_cameras must be a non-empty tuple of distinct names from {RGB_CAMERAS}, "
                             f"got {self.rgb_cameras!r}")
        object.__setattr__(self, "rgb_cameras", cams)
        _check_size(self, "rgb_width", 640)
        _check_size(self, "rgb_height", 480)
        if not 0.0 < self.rgb_fovy < math.pi:
            raise ValueError(f"RGBCameraConfig.rgb_fovy must be in (0, pi) rad, got {self.rgb_fovy!r}")

    def build(self, env: Any) -> "RGBCameras":
        return RGBCameras(self)


class RGBCameras:
    """The RGB cameras (``read``/``observe`` render each one; the renderer is rebuilt for every new model)."""

    def __init__(self, config: RGBCameraConfig) -> None:
        self.config = config
        self.keys = tuple(f"{c}_rgb" for c in config.rgb_cameras)
        self.space = spaces.Box(0, 255, (config.rgb_height, config.rgb_width, 3), np.uint8)
        self.spaces = {key: self.space for key in self.keys}
        self._renderer = None
        self._model = None

    def read(self, env: Any) -> dict[str, np.ndarray]:
        """Every camera's image, by observation key."""
        return self.observe(env)

    def observe(self, env: Any) -> dict[str, np.ndarray]:
        m, d = env.model, env.data
        if self._model is not m:
            self.close()
            try:
                self._renderer = mujoco.Renderer(m, self.config.rgb_height, self.config.rgb_width)
            except Exception as err:  # noqa: BLE001 - no GL context: say how to get one
                raise RuntimeError("perception 'rgb' needs OpenGL: set MUJOCO_GL=egl (or osmesa) before mujoco is "
                                   "first imported (door_gym sets egl when the variable is unset and door_gym is "
                                   f"imported first); {type(err).__name__}: {err}") from err
            self._model = m
            for cam in (env._idx.robot.head_camera, env._idx.robot.wrist_camera):
                m.cam_fovy[cam] = math.degrees(self.config.rgb_fovy)
        out = {}
        for name, key in zip(self.config.rgb_cameras, self.keys):
            self._renderer.update_scene(d, camera=f"{name}_camera")
            out[key] = self._renderer.render().copy()
        return out

    def __getstate__(self):  # a renderer holds a GL context: rebuilt after unpickling
        return {**self.__dict__, "_renderer": None, "_model": None}

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._model = None


def perception_sensors(env: Any) -> list[Any]:
    """The sensors of ``env.config.perception``, in ``PERCEPTION`` order."""
    cfg = env.config
    return [getattr(cfg, name).build(env) for name in PERCEPTION if name in cfg.perception]


def perception_space(sensors: list[Any]) -> dict[str, spaces.Box]:
    """The observation keys and spaces the sensors add (in order)."""
    return {key: space for s in sensors for key, space in s.spaces.items()}
