"""Walls around a framed mechanism (room door, sliding door) and a hallway in front of it, built with MjSpec.

Geometry in the mechanism's root frame (see :mod:`door_gym.model.mechanisms`: +x out of the face
toward the robot, z up, the closed panel's front face at x = 0):

* **Door wall** (``WallConfig``): a wall plane around the door frame, its front face flush with the
  frame's front face (x = -t - GAP, the 2 mm gap behind the overlay panel), ``wall_thickness`` deep
  behind it, from the floor to ``wall_height``: one box to each side of the frame (``wall_extent`` long each,
  drawn per side) and one above the lintel. The opening inside the frame is left clear; hinged
  panels only sweep toward +x (the offset hinge) and the sliding panel runs in front of the wall,
  so the panel never touches it.
* **Track** (sliding door): a rail above the panel's travel, in front of the wall (visual only).
* **Hallway** (``HallwayConfig``, room door): two side walls parallel to the door's normal, their
  inner faces ``hallway_width`` apart, ``hallway_length`` long from the door wall toward the robot; the door wall
  then spans the hallway's end. The hallway's axis is offset from the door's centre line by a
  draw that keeps the door frame inside the hallway and leaves room beside the handle for the
  robot's base (:func:`sample_walls`).

Every wall is a static box of body ``walls`` (geoms ``wall/<name>``) posed like the mechanism's
root, with the collision bits of the floor (``COLLIDE_ENV``; the arm and the base collide with
it). The robot's map (``WallLayout.segments``): the wall faces a 2-D laser scan at base height
sees, as segments with the unit normal toward the free side (root frame here; the env turns them
into the odometry frame for ``info["wall_map"]``). The door frame belongs to the mechanism, not to
the map.

The walls' configuration (``WallConfig``, ``HallwayConfig``) is defined here, next to the code that
reads it; ``door_gym.config`` imports it as ``EnvConfig``'s sections (this module imports no config).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# WALL_FAMILIES, HALLWAY_FAMILIES: derived from FAMILY_SPECS (FamilySpec.in_wall, in_hallway)
from door_gym.model.mechanisms import HALLWAY_FAMILIES, WALL_FAMILIES, MechanismParams, mechanism_layout
from door_gym.model.robot import COLLIDE_ARM, COLLIDE_BASE, COLLIDE_ENV
from door_gym.validation import check_range, check_reals

#: The door frame stays at least this far inside the hallway's side walls [m].
FRAME_CLEARANCE = 0.02
#: The hallway draw leaves the base this much more room beside the handle than the placement margin [m].
HALLWAY_PLACEMENT_SLACK = 0.1
WALL_BODY = "walls"
WALL_PREFIX = "wall/"
WALL_RGBA = (0.86, 0.84, 0.80, 1.0)
RAIL_RGBA = (0.35, 0.35, 0.38, 1.0)


@dataclass(frozen=True)
class WallConfig:
    """The wall a framed mechanism stands in (room door, sliding door; ``door_gym.model.walls``).

    The wall plane is flush with the door frame's front face, from the floor to ``wall_height``, with
    the door opening left clear; every size is drawn per episode from ``env.np_random``. The
    arm and the base collide with walls like with the floor; the base touching a wall is the
    failure ``base_collision`` (as touching the mechanism). Off for the standard ids, on for
    ``door_gym/RoomDoorWall-v1``, ``SlidingDoorWall-v1`` and ``RoomDoorHallway-v1``.
    ``walls=True`` (a bool) is short for ``WallConfig(enabled=True)``.
    """

    enabled: bool = False
    """Build the wall (families ``door_gym.model.walls.WALL_FAMILIES`` only)."""
    wall_extent: tuple[float, float] = (1.5, 2.0)
    """Length of the wall beside the door frame [m], drawn for each side (without a hallway)."""
    wall_height: tuple[float, float] = (2.2, 2.6)
    """Wall height above the floor [m] (at least the frame's height + 0.05 m)."""
    wall_thickness: tuple[float, float] = (0.1, 0.2)
    """Wall thickness behind its front face [m]."""
    placement_margin: float = 0.05
    """At reset the base's footprint starts at least this far from every wall [m]."""

    def __post_init__(self) -> None:
        check_reals(self)
        if not isinstance(self.enabled, bool):
            raise ValueError(f"WallConfig.enabled must be a bool, got {self.enabled!r}")
        for name in ("wall_extent", "wall_height", "wall_thickness"):
            check_range(self, name)
        if not 0.0 <= self.placement_margin <= 0.5:
            raise ValueError(f"WallConfig.placement_margin must be in [0, 0.5] m, got {self.placement_margin}")


@dataclass(frozen=True)
class HallwayConfig:
    """A hallway in front of a room door in a wall: two side walls parallel to the door's normal.

    The robot stands in the hallway facing the door; the hallway's axis is offset from the door's
    centre line by a draw that keeps the door frame inside it and leaves the base room beside the
    handle (``door_gym.model.walls.sample_walls``). Default width 1.4-2.0 m (the issue's range):
    the widest door frame takes 1.09 m (below 1.2 m is rejected), and the base (0.79 m wide)
    follows the handle toward the hinge as the door opens (0.15-0.3 m in our runs), so the base,
    its travel and the policy's 0.05 m margin on both sides take 1.05-1.2 m; docs/environment.md
    has the measured success at 1.4-1.5 m.
    Field names are unique across all sections (``gym.make(..., hallway_width=(1.4, 1.6))``).
    ``hallway=True`` is short for ``HallwayConfig(enabled=True)``; the hallway implies the door
    wall (``WallConfig``).
    """

    enabled: bool = False
    """Build the hallway (families ``door_gym.model.walls.HALLWAY_FAMILIES``: the room door)."""
    hallway_width: tuple[float, float] = (1.4, 2.0)
    """Clear width between the side walls [m], drawn per episode; at least 1.2 m (the widest door frame)."""
    hallway_length: tuple[float, float] = (3.0, 4.0)
    """Length of the side walls from the door wall toward the robot [m], drawn per episode."""
    side_wall_thickness: tuple[float, float] = (0.1, 0.15)
    """Side wall thickness [m], drawn per episode."""

    def __post_init__(self) -> None:
        check_reals(self)
        if not isinstance(self.enabled, bool):
            raise ValueError(f"HallwayConfig.enabled must be a bool, got {self.enabled!r}")
        check_range(self, "hallway_width", 1.2, strict=False)
        check_range(self, "hallway_length", 2.0, strict=False)
        check_range(self, "side_wall_thickness")


@dataclass(frozen=True)
class WallBox:
    """An axis-aligned box in the mechanism's root frame [m]."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.lo) + np.asarray(self.hi))

    @property
    def half(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.hi) - np.asarray(self.lo))


@dataclass(frozen=True)
class WallLayout:
    """Walls of one episode, in the mechanism's root frame."""

    boxes: tuple[WallBox, ...]
    """Collision boxes (floor to height)."""
    segments: np.ndarray
    """(N, 2, 2) [m]: the faces toward the free space, each as two (x, y) end points."""
    free_normals: np.ndarray
    """(N, 2): unit normal of each segment, pointing into the free space."""
    visual: tuple[WallBox, ...] = ()
    """Boxes without collisions (the sliding door's track)."""
    hallway_width: float | None = None
    """Clear width between the side walls [m] (None: no hallway)."""
    hallway_offset: float | None = None
    """y of the hallway's axis in the root frame [m] (the door's centre line is y = 0)."""


def _frame_extent(params: MechanismParams) -> tuple[float, float, float, float, float]:
    """(x_front, x_back, y_lo, y_hi, z_top) of the door frame (the mechanism's fixed boxes)."""
    fixed = mechanism_layout(params).fixed
    lo = np.min([b.lo for b in fixed], axis=0)
    hi = np.max([b.hi for b in fixed], axis=0)
    return float(hi[0]), float(lo[0]), float(lo[1]), float(hi[1]), float(hi[2])


def _uniform(u: float, lohi: tuple[float, float]) -> float:
    lo, hi = lohi
    return float(lo + u * (hi - lo))


def sample_walls(params: MechanismParams, walls: WallConfig, hallway: HallwayConfig, rng: np.random.Generator,
                 base_half_width: float) -> WallLayout:
    """Draw the walls of one episode from ``rng`` (always 4 draws for the door wall, 4 more with a
    hallway, so that seeds line up). ``base_half_width`` [m]: half the robot base's width, for the
    hallway's offset draw."""
    family = params.family
    if family not in WALL_FAMILIES:
        raise ValueError(f"walls: {family} does not stand in a wall (walls exist for {WALL_FAMILIES})")
    if hallway.enabled and family not in HALLWAY_FAMILIES:
        raise ValueError(f"hallway: {family} cannot stand at the end of a hallway (supported: {HALLWAY_FAMILIES})")
    x_front, _, y_lo, y_hi, z_top = _frame_extent(params)
    u = rng.uniform(size=4)
    ext_l, ext_r = _uniform(u[0], walls.wall_extent), _uniform(u[1], walls.wall_extent)
    height = max(_uniform(u[2], walls.wall_height), z_top + 0.05)
    thick = _uniform(u[3], walls.wall_thickness)
    x_back = x_front - thick
    boxes: list[WallBox] = []
    segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    normals: list[tuple[float, float]] = []
    width = offset = None
    if hallway.enabled:
        v = rng.uniform(size=4)
        width = _uniform(v[0], hallway.hallway_width)
        length = _uniform(v[1], hallway.hallway_length)
        side_t = _uniform(v[2], hallway.side_wall_thickness)
        offset = _hallway_offset(v[3], width, y_lo, y_hi, mechanism_layout(params).face_point[1],
                                 base_half_width + walls.placement_margin + HALLWAY_PLACEMENT_SLACK)
        left, right = offset - width / 2, offset + width / 2  # inner faces
        if y_lo - left > 1e-3:
            boxes.append(WallBox("door_wall_l", (x_back, left, 0.0), (x_front, y_lo, height)))
            segments.append(((x_front, left), (x_front, y_lo)))
            normals.append((1.0, 0.0))
        if right - y_hi > 1e-3:
            boxes.append(WallBox("door_wall_r", (x_back, y_hi, 0.0), (x_front, right, height)))
            segments.append(((x_front, y_hi), (x_front, right)))
            normals.append((1.0, 0.0))
        boxes.append(WallBox("hallway_l", (x_back, left - side_t, 0.0), (x_front + length, left, height)))
        segments.append(((x_front, left), (x_front + length, left)))
        normals.append((0.0, 1.0))
        boxes.append(WallBox("hallway_r", (x_back, right, 0.0), (x_front + length, right + side_t, height)))
        segments.append(((x_front, right), (x_front + length, right)))
        normals.append((0.0, -1.0))
    else:
        boxes.append(WallBox("door_wall_l", (x_back, y_lo - ext_l, 0.0), (x_front, y_lo, height)))
        boxes.append(WallBox("door_wall_r", (x_back, y_hi, 0.0), (x_front, y_hi + ext_r, height)))
        segments += [((x_front, y_lo - ext_l), (x_front, y_lo)), ((x_front, y_hi), (x_front, y_hi + ext_r))]
        normals += [(1.0, 0.0), (1.0, 0.0)]
    boxes.append(WallBox("door_wall_top", (x_back, y_lo, z_top), (x_front, y_hi, height)))
    visual = (_track(params, x_front),) if family == "sliding_door" else ()
    return WallLayout(boxes=tuple(boxes), segments=np.array(segments, dtype=float).reshape(-1, 2, 2),
                      free_normals=np.array(normals, dtype=float).reshape(-1, 2), visual=visual,
                      hallway_width=width, hallway_offset=offset)


def _hallway_offset(u: float, width: float, y_lo: float, y_hi: float, handle_y: float, room: float) -> float:
    """y of the hallway's axis: uniform over the offsets that keep the frame ``FRAME_CLEARANCE``
    inside both side walls and leave ``room`` [m] from the handle's line to each side wall (the
    base's half width + the placement margin + slack); where both cannot hold, the frame's
    interval end nearest to the robot's."""
    half = width / 2
    f_lo, f_hi = y_hi + FRAME_CLEARANCE - half, y_lo - FRAME_CLEARANCE + half  # frame inside
    if f_lo > f_hi:
        raise ValueError(f"hallway: width {width:.3f} m is narrower than the door frame "
                         f"({y_hi - y_lo:.3f} m + 2 x {FRAME_CLEARANCE} m clearance)")
    r_lo, r_hi = handle_y + room - half, handle_y - room + half  # robot beside the handle inside
    lo, hi = max(f_lo, r_lo), min(f_hi, r_hi)
    if lo > hi:  # no offset satisfies both: the frame's interval end closest to the robot's interval
        return f_lo if r_hi < f_lo else (f_hi if r_lo > f_hi else float(np.clip(0.5 * (r_lo + r_hi), f_lo, f_hi)))
    return float(lo + u * (hi - lo))


def _track(params: MechanismParams, x_front: float) -> WallBox:
    """The sliding door's rail: above the panel, in front of the wall, over the closed panel and its travel."""
    t, w, h = params.panel_size
    z = mechanism_layout(params).moving[0].hi[2]  # the panel's top edge
    sgn = -1.0 if params.hinge_side == "left" else 1.0
    travel = params.joint_range[1]
    y0, y1 = min(-w / 2, -w / 2 + sgn * travel), max(w / 2, w / 2 + sgn * travel)
    return WallBox("track", (x_front, y0, z + 0.005), (0.01, y1, z + 0.04))


def add_walls(spec: mujoco.MjSpec, layout: WallLayout, pos, yaw: float) -> None:
    """Add body ``walls`` posed like the mechanism's root (world ``pos``, ``yaw`` about z) with one box per wall."""
    body = spec.worldbody.add_body(name=WALL_BODY, pos=np.asarray(pos, dtype=float).tolist(),
                                   quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    # the scene's sun shines straight down, which leaves vertical walls dark: light them from the robot's side
    # (two lights turned to either side, so that a hallway's side walls are lit too)
    for k, side in enumerate((1.0, -1.0)):
        body.add_light(name=f"wall_light_{k}", pos=[3.0, 0.0, 3.0], dir=[-0.35, 0.85 * side, -0.4],
                       type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.5, 0.5, 0.5], castshadow=False)
    for box in layout.boxes:
        body.add_geom(name=WALL_PREFIX + box.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=box.center.tolist(),
                      size=box.half.tolist(), rgba=list(WALL_RGBA),
                      contype=COLLIDE_ENV, conaffinity=COLLIDE_ENV | COLLIDE_ARM | COLLIDE_BASE)
    for box in layout.visual:
        body.add_geom(name=WALL_PREFIX + box.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=box.center.tolist(),
                      size=box.half.tolist(), rgba=list(RAIL_RGBA), contype=0, conaffinity=0, group=1)


def segments_to_frame(layout: WallLayout, root_pos, root_yaw: float, frame_pose) -> dict[str, np.ndarray]:
    """The map in a planar frame: root frame (mechanism pose ``root_pos``, ``root_yaw`` in the
    world) -> world -> the frame at world pose ``frame_pose`` = (x, y, yaw) (the odometry frame:
    the base pose at reset). Returns ``{"segments": (N, 2, 2), "free_normals": (N, 2)}``."""
    cr, sr = math.cos(root_yaw), math.sin(root_yaw)
    rot_root = np.array([[cr, -sr], [sr, cr]])
    x0, y0, yaw0 = (float(v) for v in frame_pose)
    c0, s0 = math.cos(yaw0), math.sin(yaw0)
    rot_frame_t = np.array([[c0, s0], [-s0, c0]])
    p_world = layout.segments @ rot_root.T + np.asarray(root_pos, dtype=float)[:2]
    segments = (p_world - np.array([x0, y0])) @ rot_frame_t.T
    normals = layout.free_normals @ rot_root.T @ rot_frame_t.T
    return {"segments": segments, "free_normals": normals}
