"""Procedural articulated mechanisms (drawer, doors, lid, dishwasher, cabinet door) built with MjSpec.

Every mechanism is added under one static body ``<prefix>root`` whose origin lies on the floor.
Root frame conventions (all families):

* +x points out of the mechanism's face toward the robot (the robot stands at +x), z is up.
* The closed front face of the moving part (panel / drawer front) lies in the plane x = 0;
  the sliding lid's face is its top surface (normal +z), its front edge toward the robot.
* "left"/"right" are as seen by the robot standing at +x and looking at the mechanism (-x):
  the robot's left is root -y.  For hinged panels ``hinge_side`` is the side of the hinge;
  for sideways sliders (sliding door, sliding lid) it is the side toward which the part slides
  when opening; the drawer ignores it except as the edge from which the handle's lateral
  offset is measured.
* The handle is a bar (box, cylinder or capsule) on two standoff posts rigidly attached to the
  moving body.  The handle site sits at the centre of the grip bar, on its axis, with
  x = outward face normal (toward the robot; world +z for the lid), y = the bar's long axis,
  z = x cross y (up for vertical faces with horizontal bars).

Hinged panels: the hinge axis is placed in the plane of the grip bar axis (an offset pivot
``handle_standoff + handle_radius`` in front of the face), so the grasp point moves exactly along the
panel's outward normal, which is the thesis's ground-truth "unconstrained direction".  With this
pivot every point of the panel sweeps only toward the robot, never into the frame behind it.
Door frames and cabinet carcasses sit behind the panel plane (overlay construction) with a 2 mm gap.

Dishwasher: the door's centre of mass lies behind the offset hinge axis, so at q = 0 gravity presses
the door against its closed stop; once opened beyond ~10 deg gravity pulls it open and is resisted by
the joint friction loss (nominal 4 N m as in the thesis; sampled >= 2 N m) and, with some
probability, a counterbalance return spring (real dishwashers have springs).

Static-vs-moving contacts inside one mechanism are excluded (``add_exclude``); all geoms have
contype = conaffinity = 1 and so collide with the world and the robot.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF

# FAMILIES, SLIDE_FAMILIES and HINGE_FAMILIES are derived from FAMILY_SPECS (end of the layout
# section): one FamilySpec per family holds its nominal values, ranges, sizing and layout.
HANDLE_SHAPES = ("box", "cylinder", "capsule")
HANDLE_TYPES = ("bar", "lever", "knob")
TURN_HANDLE_FAMILIES = ("room_door", "cabinet_door")   # hinged panels with a vertical face
KNOB_DEPTH = 0.035       # grip depth of a round knob along the face normal [m]
TURN_LIMIT_MARGIN = 1.25  # a lever/knob turns this many latch angles before its stop

GAP = 0.002            # clearance between moving and static parts [m]
CABINET_WALL = 0.03    # drawer cabinet plate thickness [m]
LID_TRAVEL_MARGIN = 0.03  # the lid's travel stops this short of its width [m]
FLOOR_CLEARANCE = 0.01  # door panels float this high above the floor [m]
HANDLE_FRICTION = (1.0, 0.005, 0.0001)


# --------------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MechanismParams:
    """One mechanism instance.  Validated (including geometric consistency) on construction.

    family:           one of FAMILIES.
    panel_size:       moving face plate (thickness along the face normal, width, height) [m].
                      drawer: front plate (its 5 plates all have this thickness);
                      sliding_lid: (thickness, width along the slide axis y, depth along x).
    panel_mass:       mass of the moving structure without the handle [kg].
    body_size:        fixed structure (depth along x, width along y, height) [m]:
                      drawer cabinet, dishwasher tub, cabinet-door carcass, lid box;
                      room/sliding door: (post depth, post width, frame height).
    support_height:   height of the fixed structure's bottom above the floor [m]:
                      lid: table top height; wall cabinet: carcass bottom; otherwise 0.
    joint_range:      (0, max) [m] or [rad]; opening is positive.
    damping:          joint damping [N s/m] or [N m s/rad].
    frictionloss:     joint dry friction [N] or [N m].
    spring_stiffness: return spring toward closed (springref 0), 0 = none [N/m] or [N m/rad].
    handle_length:    grip bar length [m].
    handle_radius:    bar radius (cylinder/capsule) or half thickness (box) [m].
    handle_standoff:  clear gap between the face and the bar's near surface [m].
    handle_mass:      bar + posts [kg].
    handle_position:  (lateral, vertical) [m].  lateral: distance of the bar centre from the panel edge
                      on ``hinge_side`` (the hinge edge for hinged panels, the leading edge for
                      sideways sliders, the robot-left (-y) or right edge for the drawer), along the face.
                      vertical: height of the bar axis above the floor for vertical faces;
                      for the sliding lid: distance of the bar centre from the lid's front edge.
    hinge_side:       "left" | "right" (see module doc).
    success_fraction: fraction of joint_range[1] counted as success.
    mount:            cabinet_door only: "floor" | "wall".
    handle_shape:     "box" | "cylinder" | "capsule".
    handle_vertical:  bar axis vertical (vertical faces) / along y (lid) instead of horizontal / along x.
    handle_type:      "bar" (fixed grip bar, default) | "lever" | "knob" (hinged families, vertical
                      faces; see :func:`sample_turn_handle`).  lever: ``handle_position`` is the
                      pivot, the lever (length ``handle_length``, radius ``handle_radius``) points
                      toward the hinge and turns down about the face normal; knob: a round knob of
                      radius ``handle_radius`` on a neck of length ``handle_standoff``, turns either
                      way about the face normal.  Both carry a return spring and drive a latch bolt
                      that holds the panel closed until the handle is turned past ``latch_angle``.
    latch_angle:      turn [rad] of the lever/knob at which the latch bolt clears its strike.
    handle_spring:    return spring of the lever/knob [N m/rad].
    latch_throw:      how far the latch bolt reaches past the panel's free edge [m].
    """

    family: str
    panel_size: tuple[float, float, float]
    panel_mass: float
    body_size: tuple[float, float, float]
    support_height: float
    joint_range: tuple[float, float]
    damping: float
    frictionloss: float
    spring_stiffness: float
    handle_length: float
    handle_radius: float
    handle_standoff: float
    handle_mass: float
    handle_position: tuple[float, float]
    hinge_side: str
    success_fraction: float
    mount: str = "floor"
    handle_shape: str = "box"
    handle_vertical: bool = False
    handle_type: str = "bar"
    latch_angle: float = 0.6
    handle_spring: float = 1.0
    latch_throw: float = 0.012

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"family: unknown mechanism family {self.family!r}; expected one of {FAMILIES}")
        for name, n in (("panel_size", 3), ("body_size", 3), ("joint_range", 2), ("handle_position", 2)):
            val = getattr(self, name)
            try:
                tup = tuple(float(v) for v in val)
            except (TypeError, ValueError):
                raise ValueError(f"{name}: must be a sequence of {n} numbers, got {val!r}") from None
            if len(tup) != n or not all(math.isfinite(v) for v in tup):
                raise ValueError(f"{name}: must be {n} finite numbers, got {val!r}")
            object.__setattr__(self, name, tup)
        for name in ("panel_mass", "support_height", "damping", "frictionloss", "spring_stiffness",
                     "handle_length", "handle_radius", "handle_standoff", "handle_mass", "success_fraction"):
            val = getattr(self, name)
            try:
                val = float(val)
            except (TypeError, ValueError):
                raise ValueError(f"{name}: must be a number, got {val!r}") from None
            if not math.isfinite(val):
                raise ValueError(f"{name}: must be finite, got {val!r}")
            object.__setattr__(self, name, val)
        object.__setattr__(self, "handle_vertical", bool(self.handle_vertical))
        if any(v <= 0 for v in self.panel_size):
            raise ValueError(f"panel_size: all entries must be > 0, got {self.panel_size}")
        if any(v <= 0 for v in self.body_size):
            raise ValueError(f"body_size: all entries must be > 0, got {self.body_size}")
        if self.panel_mass <= 0:
            raise ValueError(f"panel_mass: must be > 0, got {self.panel_mass}")
        if self.support_height < 0:
            raise ValueError(f"support_height: must be >= 0, got {self.support_height}")
        lo, hi = self.joint_range
        if lo != 0.0:
            raise ValueError(f"joint_range: lower limit must be 0 (closed), got {self.joint_range}")
        if hi <= 0:
            raise ValueError(f"joint_range: upper limit must be > 0, got {self.joint_range}")
        if self.family in HINGE_FAMILIES and hi > math.radians(150):
            raise ValueError(f"joint_range: hinge upper limit must be <= 150 deg, got {hi} rad")
        for name in ("damping", "frictionloss", "spring_stiffness"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        for name in ("handle_length", "handle_radius", "handle_standoff", "handle_mass"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        if self.handle_radius > 0.03:
            raise ValueError(f"handle_radius: must be <= 0.03 m to be graspable, got {self.handle_radius}")
        if self.hinge_side not in ("left", "right"):
            raise ValueError(f"hinge_side: must be 'left' or 'right', got {self.hinge_side!r}")
        if not 0.0 < self.success_fraction <= 1.0:
            raise ValueError(f"success_fraction: must be in (0, 1], got {self.success_fraction}")
        if self.mount not in ("floor", "wall"):
            raise ValueError(f"mount: must be 'floor' or 'wall', got {self.mount!r}")
        if self.mount not in FAMILY_SPECS[self.family].mounts:
            raise ValueError(f"mount: {self.mount!r} is not supported for {self.family} "
                             f"(supported: {FAMILY_SPECS[self.family].mounts})")
        if self.handle_shape not in HANDLE_SHAPES:
            raise ValueError(f"handle_shape: must be one of {HANDLE_SHAPES}, got {self.handle_shape!r}")
        if self.handle_type not in HANDLE_TYPES:
            raise ValueError(f"handle_type: must be one of {HANDLE_TYPES}, got {self.handle_type!r}")
        if self.handle_type != "bar":
            if self.family not in TURN_HANDLE_FAMILIES:
                raise ValueError(f"handle_type: {self.handle_type!r} needs a hinged panel with a vertical face "
                                 f"({TURN_HANDLE_FAMILIES}), got family {self.family!r}")
            for name, lo, hi in (("latch_angle", 0.1, 1.5), ("handle_spring", 0.0, 20.0), ("latch_throw", 0.003, 0.03)):
                val = float(getattr(self, name))
                if not lo <= val <= hi:
                    raise ValueError(f"{name}: must be in [{lo}, {hi}], got {val}")
                object.__setattr__(self, name, val)
        _layout(self)  # geometric consistency; raises ValueError naming the field

    def replace(self, **changes) -> "MechanismParams":
        return dataclasses.replace(self, **changes)


_WALL_CABINET = dict(body_size=(0.35, 0.404, 0.64), support_height=1.0, handle_position=(0.3, 1.11))


def nominal_params(family: str, mount: str | None = None) -> MechanismParams:
    """Nominal (thesis) parameters of a family; ``mount`` ("floor"/"wall") where the family has both."""
    if family not in FAMILIES:
        raise ValueError(f"family: unknown mechanism family {family!r}; expected one of {FAMILIES}")
    spec = FAMILY_SPECS[family]
    kw = dict(spec.nominal)
    if mount == "wall":
        if "wall" not in spec.mounts:
            raise ValueError(f"mount: 'wall' is not supported for {family} (supported: {spec.mounts})")
        kw.update(spec.wall_nominal, mount="wall")
    elif mount not in (None, "floor"):
        raise ValueError(f"mount: must be 'floor' or 'wall', got {mount!r}")
    return MechanismParams(family=family, **kw)


# --------------------------------------------------------------------------------------------------
# Randomization
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RandomizationRanges:
    """Sampling ranges of one family.  Every (lo, hi) range contains the nominal value; a
    randomization scale s in [0, 1] maps it to [nom + s (lo - nom), nom + s (hi - nom)].

    size_scale:         multiplier on the nominal panel / fixed-structure dimensions (width, height,
                        depth sampled independently; dependent sizes are derived).
    range_max:          joint upper limit [m] or [rad].
    panel_mass:         [kg].
    damping, frictionloss: joint [N s/m | N m s/rad], [N | N m].
    spring_probability: probability (x s) of a return spring; spring_stiffness: its range.
    handle_length, handle_radius, handle_standoff [m]; handle_mass_scale: multiplier on nominal.
    handle_lateral_frac: bar centre's lateral offset as a fraction of the panel width.
    handle_height_frac:  bar height as a fraction of the panel height from its bottom edge
                         (lid: of its depth from the front edge); cabinet: floor mount; wall mount
                         uses 1 - this.
    flip_probability:   probability (x s) that hinge/slide side is mirrored to "right" (0: not applicable).
    support_height:     lid table height / wall cabinet bottom [m] (unused otherwise).
    wall_probability:   cabinet_door: probability (x s) of a wall mount.
    """

    size_scale: tuple[float, float] = (0.9, 1.1)
    range_max: tuple[float, float] = (0.0, 0.0)
    panel_mass: tuple[float, float] = (1.0, 1.0)
    damping: tuple[float, float] = (1.0, 1.0)
    frictionloss: tuple[float, float] = (0.0, 0.0)
    spring_probability: float = 0.3
    spring_stiffness: tuple[float, float] = (0.0, 0.0)
    handle_length: tuple[float, float] = (0.2, 0.2)
    handle_radius: tuple[float, float] = (0.0075, 0.0125)
    handle_standoff: tuple[float, float] = (0.05, 0.07)
    handle_mass_scale: tuple[float, float] = (0.5, 1.5)
    handle_lateral_frac: tuple[float, float] = (0.5, 0.5)
    handle_height_frac: tuple[float, float] = (0.5, 0.5)
    flip_probability: float = 0.5
    support_height: tuple[float, float] = (0.0, 0.0)
    wall_probability: float = 0.0




def randomization_ranges(family: str) -> RandomizationRanges:
    if family not in FAMILIES:
        raise ValueError(f"family: unknown mechanism family {family!r}; expected one of {FAMILIES}")
    return RANDOMIZATION[family]


def sample_params(family: str, rng: np.random.Generator, randomization: float = 1.0,
                  ranges: RandomizationRanges | None = None, mount: str | None = None) -> MechanismParams:
    """Sample one instance.  Deterministic given ``rng``; the same number of draws for every
    ``randomization`` (so seeds line up across scales).  randomization = 0 gives nominal values
    (except that ``mount`` may still be forced)."""
    if family not in FAMILIES:
        raise ValueError(f"family: unknown mechanism family {family!r}; expected one of {FAMILIES}")
    s = float(randomization)
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"randomization: must be in [0, 1], got {randomization}")
    spec = FAMILY_SPECS[family]
    r = ranges if ranges is not None else spec.ranges
    u = rng.uniform(size=16)
    coin = rng.uniform(size=4)

    def pick(i, rng_lohi, nom):
        lo, hi = rng_lohi
        lo, hi = nom + s * (lo - nom), nom + s * (hi - nom)
        return float(lo + u[i] * (hi - lo))

    if mount is None:
        mount = "wall" if coin[3] < r.wall_probability * s else "floor"
    walls = "wall" in spec.mounts
    nom = nominal_params(family, mount=mount if walls else None)
    sx = pick(0, r.size_scale, 1.0)   # depth / thickness scale
    sy = pick(1, r.size_scale, 1.0)   # width scale
    sz = pick(2, r.size_scale, 1.0)   # height scale
    panel, body, picks_support = spec.sizes(nom, sx, sy, sz, mount)
    support = pick(9, r.support_height, nom.support_height) if picks_support else nom.support_height
    rmax = pick(3, r.range_max, nom.joint_range[1])
    if spec.max_travel is not None:
        rmax = min(rmax, spec.max_travel(panel, body))
    mass = pick(4, r.panel_mass, nom.panel_mass)
    damping = pick(5, r.damping, nom.damping)
    friction = pick(6, r.frictionloss, nom.frictionloss)
    spring = 0.0
    if coin[0] < r.spring_probability * s:
        spring = float(r.spring_stiffness[0] + u[7] * (r.spring_stiffness[1] - r.spring_stiffness[0]))
    hlen = pick(8, r.handle_length, nom.handle_length)
    hrad = pick(10, r.handle_radius, nom.handle_radius)
    hoff = pick(11, r.handle_standoff, nom.handle_standoff)
    hmass = nom.handle_mass * pick(12, r.handle_mass_scale, 1.0)
    side = nom.hinge_side
    if coin[1] < r.flip_probability * s:
        side = "right"

    # handle position from fractions of the (sampled) panel
    lat_frac_nom = nom.handle_position[0] / nom.panel_size[1]
    lat = pick(13, r.handle_lateral_frac, lat_frac_nom) * panel[1]
    bottom0 = _panel_bottom(nom)
    hfrac_nom = (nom.handle_position[1] - bottom0) / nom.panel_size[2]
    hrange = r.handle_height_frac
    if mount == "wall":
        hrange = (1.0 - hrange[1], 1.0 - hrange[0])
    if spec.top_face:
        hfrac_nom = nom.handle_position[1] / nom.panel_size[2]
    hfrac = pick(14, hrange, hfrac_nom)

    kw = dict(
        family=family, panel_size=panel, panel_mass=mass, body_size=body, support_height=support,
        joint_range=(0.0, rmax), damping=damping, frictionloss=friction, spring_stiffness=spring,
        handle_length=hlen, handle_radius=hrad, handle_standoff=hoff, handle_mass=hmass,
        handle_position=(lat, 0.0), hinge_side=side, success_fraction=nom.success_fraction,
        mount=mount if walls else "floor", handle_shape=nom.handle_shape,
        handle_vertical=nom.handle_vertical)
    # vertical position needs the panel bottom, which depends on the layout of the sampled sizes
    bottom = _panel_bottom_kw(kw)
    vert = hfrac * panel[2] + (0.0 if spec.top_face else bottom)
    # clamp the bar onto the panel face (10 mm margin)
    half_w = hrad + 0.01
    half_l = hlen / 2 + 0.01
    lat_half, vert_half = (half_w, half_l) if nom.handle_vertical else (half_l, half_w)
    if spec.top_face:  # bar along x: lateral extent is the bar's thickness
        lat_half, vert_half = (half_w, half_l) if not nom.handle_vertical else (half_l, half_w)
    lat = float(np.clip(lat, lat_half, panel[1] - lat_half))
    # The lid's bar may sit right over its front edge (a lip handle), so the hand clears the box.
    lo_v = 0.0 if spec.top_face else bottom + vert_half
    hi_v = (0.0 if spec.top_face else bottom) + panel[2] - vert_half
    vert = float(np.clip(vert, lo_v, hi_v))
    kw["handle_position"] = (lat, vert)
    return MechanismParams(**kw)


#: Sampling ranges of the turned handles (``sample_turn_handle``): field -> (lo, hi).
TURN_HANDLE_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    # levers: 10-14 cm, turned 20-34 deg down to unlatch (a door lever's latch), 0.8-2 N m/rad spring
    "lever": dict(handle_length=(0.10, 0.14), handle_radius=(0.008, 0.011), handle_standoff=(0.05, 0.065),
                  latch_angle=(0.35, 0.6), handle_spring=(0.8, 2.0), latch_throw=(0.008, 0.015),
                  edge_offset=(0.05, 0.08)),
    # knobs: 44-56 mm across, turned 29-52 deg either way, 0.3-0.8 N m/rad spring
    "knob": dict(handle_radius=(0.022, 0.028), handle_standoff=(0.045, 0.06), latch_angle=(0.5, 0.9),
                 handle_spring=(0.3, 0.8), latch_throw=(0.008, 0.015), edge_offset=(0.05, 0.07)),
}


def sample_turn_handle(params: MechanismParams, handle_type: str, rng: np.random.Generator,
                       randomization: float = 1.0) -> MechanismParams:
    """``params`` with its bar replaced by a lever or a knob (dimensions, spring, latch angle and
    throw drawn from :data:`TURN_HANDLE_RANGES`, scaled about their middles by ``randomization``).
    The handle moves next to the panel's free edge (``edge_offset`` from it), at the sampled height.
    Draws after the mechanism's own parameters, so the bar variants' random streams are unchanged."""
    if handle_type not in TURN_HANDLE_RANGES:
        raise ValueError(f"handle_type: must be one of {tuple(TURN_HANDLE_RANGES)}, got {handle_type!r}")
    if params.family not in TURN_HANDLE_FAMILIES:
        raise ValueError(f"handle_type: {handle_type!r} needs a family in {TURN_HANDLE_FAMILIES}, got {params.family!r}")
    ranges = TURN_HANDLE_RANGES[handle_type]
    u = rng.uniform(size=len(ranges))
    vals = {k: 0.5 * (lo + hi) + float(randomization) * (lo + (hi - lo) * ui - 0.5 * (lo + hi))
            for ui, (k, (lo, hi)) in zip(u, ranges.items())}
    edge = vals.pop("edge_offset")
    lat = params.panel_size[1] - edge
    _, z_hi = _face_z_extent(params)
    reach = vals.get("handle_length", 0.0) if handle_type == "lever" else vals["handle_radius"]
    vert = min(params.handle_position[1], z_hi - vals["handle_radius"] - 0.03)
    vert = max(vert, _panel_bottom(params) + reach + 0.03)
    return params.replace(handle_type=handle_type, handle_position=(lat, vert), **vals)


def _face_z_extent(p: MechanismParams) -> tuple[float, float]:
    L = _Layout()
    face_z = FAMILY_SPECS[p.family].layout(p, L)
    return face_z


def turn_handle_indices(model: mujoco.MjModel, desc: "MechanismDescription") -> tuple[int, int, int, int] | None:
    """(handle joint id, its qpos address, the bolt's qpos address, the panel's qpos address) of a
    lever/knob mechanism, looked up once per compiled model; None for a fixed bar."""
    if desc.handle_joint_name is None:
        return None
    jid = model.joint(desc.handle_joint_name).id
    return (jid, int(model.jnt_qposadr[jid]), int(model.jnt_qposadr[model.joint(desc.bolt_joint_name).id]),
            int(model.jnt_qposadr[model.joint(desc.joint_name).id]))


def handle_axis(model: mujoco.MjModel, data: mujoco.MjData, desc: "MechanismDescription",
                ids: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(axis, pivot) of a lever/knob's hinge in the world (positive turn = unlatching); zeros for a
    bar. ``ids``: :func:`turn_handle_indices` (looked up here when not given)."""
    ids = ids if ids is not None else turn_handle_indices(model, desc)
    if ids is None:
        return np.zeros(3), np.zeros(3)
    return np.array(data.xaxis[ids[0]], dtype=float), np.array(data.xanchor[ids[0]], dtype=float)


def handle_state(model: mujoco.MjModel, data: mujoco.MjData, desc: "MechanismDescription",
                 ids: tuple[int, int, int, int] | None = None) -> tuple[float, bool]:
    """(handle angle [rad], latched) of a lever/knob mechanism; (0.0, False) for a fixed bar.
    Latched: the bolt still reaches past the panel's edge (retracted by less than the throw) and the
    panel is closed enough for it to meet the strike. ``ids`` as for :func:`handle_axis`."""
    ids = ids if ids is not None else turn_handle_indices(model, desc)
    if ids is None:
        return 0.0, False
    _, handle_adr, bolt_adr, door_adr = ids
    angle, bolt, door = float(data.qpos[handle_adr]), float(data.qpos[bolt_adr]), float(data.qpos[door_adr])
    latched = bolt > -desc.params.latch_throw + 1e-4 and door < desc.latch_catch_opening
    return angle, bool(latched)


def _panel_bottom_kw(kw: dict) -> float:
    """Height of the moving panel's bottom edge (lid: its top surface is irrelevant here)."""
    return FAMILY_SPECS[kw["family"]].panel_bottom(kw)


def _panel_bottom(p: MechanismParams) -> float:
    return _panel_bottom_kw({f.name: getattr(p, f.name) for f in dataclasses.fields(p)})  # shallow: asdict deep-copies


# --------------------------------------------------------------------------------------------------
# Layout (pure geometry, root frame of the closed mechanism)
# --------------------------------------------------------------------------------------------------
@dataclass
class _Box:
    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    @property
    def center(self):
        return [(a + b) / 2 for a, b in zip(self.lo, self.hi)]

    @property
    def half(self):
        return [(b - a) / 2 for a, b in zip(self.lo, self.hi)]

    @property
    def volume(self):
        h = self.half
        return 8 * h[0] * h[1] * h[2]


@dataclass
class _Layout:
    fixed: list = field(default_factory=list)       # _Box in root coordinates
    moving: list = field(default_factory=list)      # _Box in root coordinates (closed)
    joint_type: str = "slide"
    joint_axis: tuple = (1.0, 0.0, 0.0)             # root frame, opening direction positive
    body_pos: tuple = (0.0, 0.0, 0.0)               # moving body origin (on the hinge axis) in root
    face_point: tuple = (0.0, 0.0, 0.0)             # where the handle meets the face (root)
    normal: tuple = (1.0, 0.0, 0.0)
    bar_axis: tuple = (0.0, 1.0, 0.0)


def _check(cond: bool, name: str, msg: str):
    if not cond:
        raise ValueError(f"{name}: {msg}")


def _hollow(prefix: str, x0, x1, y0, y1, z0, z1, wall, bottom=None) -> list:
    """Open-front box (front at x1) made of back, sides, top and bottom plates."""
    bottom = wall if bottom is None else bottom
    return [
        _Box(prefix + "back", (x0, y0, z0), (x0 + wall, y1, z1)),
        _Box(prefix + "side_l", (x0 + wall, y0, z0), (x1, y0 + wall, z1)),
        _Box(prefix + "side_r", (x0 + wall, y1 - wall, z0), (x1, y1, z1)),
        _Box(prefix + "top", (x0 + wall, y0 + wall, z1 - wall), (x1, y1 - wall, z1)),
        _Box(prefix + "bottom", (x0 + wall, y0 + wall, z0), (x1, y1 - wall, z0 + bottom)),
    ]


def _layout_drawer(p: MechanismParams, L: _Layout) -> tuple | None:
    """A drawer in an open-front cabinet with a divider and a lower front; slides out along +x. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    wall = CABINET_WALL
    _check(w <= W - 2 * wall - 2 * GAP + 1e-9, "panel_size", "drawer wider than the cabinet opening")
    zt = H - wall - GAP
    zb = zt - h
    zdiv = zb - GAP - wall
    _check(zdiv >= wall + 0.05, "panel_size", "drawer too high for the cabinet")
    _check(D > 0.2, "body_size", "cabinet too shallow")
    Dd = D - wall - GAP
    _check(p.joint_range[1] <= Dd - 0.05, "joint_range", f"drawer travel must be <= depth - 0.05 = {Dd - 0.05:.3f}")
    _check(t < 0.05, "panel_size", "drawer plate thickness must be < 0.05")
    L.fixed = _hollow("cab_", -D, 0.0, -W / 2, W / 2, 0.0, H, wall)
    L.fixed.append(_Box("cab_divider", (-D + wall, -W / 2 + wall, zdiv), (0.0, W / 2 - wall, zdiv + wall)))
    L.fixed.append(_Box("cab_lower_front", (-t, -W / 2 + wall, wall), (0.0, W / 2 - wall, zdiv)))
    y0, y1 = -w / 2, w / 2
    L.moving = [
        _Box("front", (-t, y0, zb), (0.0, y1, zt)),
        _Box("side_l", (-Dd, y0, zb), (-t, y0 + t, zt - 0.02)),
        _Box("side_r", (-Dd, y1 - t, zb), (-t, y1, zt - 0.02)),
        _Box("back", (-Dd, y0 + t, zb), (-Dd + t, y1 - t, zt - 0.02)),
        _Box("bottom", (-Dd + t, y0 + t, zb), (-t, y1 - t, zb + t)),
    ]
    L.joint_type, L.joint_axis = "slide", (1.0, 0.0, 0.0)
    L.body_pos = (0.0, 0.0, (zb + zt) / 2)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, zt)
    return face_z


def _layout_frame(p: MechanismParams, L: _Layout, hinged: bool = False) -> tuple | None:
    """A panel in a post-and-lintel frame: slides sideways (sliding door) or turns on an offset vertical hinge (room door). Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    fd, pw, Hf = D, W, H
    zb, zt = FLOOR_CLEARANCE, FLOOR_CLEARANCE + h
    _check(Hf >= zt + GAP, "body_size", "frame lower than the panel")
    _check(pw < w / 2, "body_size", "frame posts too wide for the panel")
    xb0, xb1 = -t - GAP - fd, -t - GAP
    L.fixed = [
        _Box("frame_post_l", (xb0, -w / 2 - pw / 2, 0.0), (xb1, -w / 2 + pw / 2, Hf - pw)),
        _Box("frame_post_r", (xb0, w / 2 - pw / 2, 0.0), (xb1, w / 2 + pw / 2, Hf - pw)),
        _Box("frame_lintel", (xb0, -w / 2 - pw / 2, Hf - pw), (xb1, w / 2 + pw / 2, Hf)),
    ]
    L.moving = [_Box("panel", (-t, -w / 2, zb), (0.0, w / 2, zt))]
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, zt)
    if not hinged:
        L.joint_type, L.joint_axis = "slide", (0.0, sgn, 0.0)
        L.body_pos = (0.0, 0.0, (zb + zt) / 2)
    else:
        L.joint_type = "hinge"
        # left hinge (-y edge): free edge at +y moves to +x for rotation about -z
        L.joint_axis = (0.0, 0.0, -1.0 if p.hinge_side == "left" else 1.0)
        L.body_pos = (clear, sgn * w / 2, (zb + zt) / 2)
    return face_z


def _layout_lid(p: MechanismParams, L: _Layout) -> tuple | None:
    """A lid on a box on a table; slides sideways; the handle is on its top face (a lip handle over the front edge). Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    _check(t < 0.05, "panel_size", "lid thickness must be < 0.05")
    _check(w >= W and h >= D, "panel_size", "lid must cover the box")
    _check(p.joint_range[1] <= w - 0.02, "joint_range", "lid travel must be <= lid width - 0.02")
    sh = p.support_height
    _check(sh >= 0.3, "support_height", "table must be >= 0.3 m high")
    tab_d, tab_w, tab_t, leg = max(0.5, D + 0.1), max(0.7, W + 0.2), 0.03, 0.04
    bx1 = -0.05
    bx0 = bx1 - D
    L.fixed = [
        _Box("table_top", (-tab_d, -tab_w / 2, sh - tab_t), (0.0, tab_w / 2, sh)),
        _Box("table_leg_fl", (-leg, -tab_w / 2, 0.0), (0.0, -tab_w / 2 + leg, sh - tab_t)),
        _Box("table_leg_fr", (-leg, tab_w / 2 - leg, 0.0), (0.0, tab_w / 2, sh - tab_t)),
        _Box("table_leg_bl", (-tab_d, -tab_w / 2, 0.0), (-tab_d + leg, -tab_w / 2 + leg, sh - tab_t)),
        _Box("table_leg_br", (-tab_d, tab_w / 2 - leg, 0.0), (-tab_d + leg, tab_w / 2, sh - tab_t)),
        _Box("box", (bx0, -W / 2, sh), (bx1, W / 2, sh + H)),
    ]
    cx = (bx0 + bx1) / 2
    z0 = sh + H + GAP
    lx1 = cx + h / 2
    L.moving = [_Box("lid", (cx - h / 2, -w / 2, z0), (lx1, w / 2, z0 + t))]
    L.joint_type, L.joint_axis = "slide", (0.0, sgn, 0.0)
    L.body_pos = (cx, 0.0, z0 + t / 2)
    L.face_point = (lx1 - vert, sgn * (w / 2 - lat), z0 + t)
    L.normal = (0.0, 0.0, 1.0)
    L.bar_axis = (0.0, 1.0, 0.0) if p.handle_vertical else (1.0, 0.0, 0.0)
    face_z = None
    return face_z


def _layout_dishwasher(p: MechanismParams, L: _Layout) -> tuple | None:
    """A door on a horizontal hinge at the bottom of a tub; its top moves toward +x. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    wall = 0.02
    zb = H - h
    _check(zb >= 0.02, "panel_size", "door taller than the tub minus a 0.02 plinth")
    _check(w <= W + 1e-9, "panel_size", "door wider than the tub")
    _check(D > 0.2, "body_size", "tub too shallow")
    L.fixed = _hollow("tub_", -D, -t - GAP, -W / 2, W / 2, 0.0, H, wall, bottom=zb - GAP)
    L.moving = [_Box("panel", (-t, -w / 2, zb), (0.0, w / 2, H))]
    L.joint_type, L.joint_axis = "hinge", (0.0, 1.0, 0.0)   # top moves toward +x
    L.body_pos = (clear, 0.0, zb)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, H)
    return face_z


def _layout_cabinet(p: MechanismParams, L: _Layout) -> tuple | None:
    """A door on an offset vertical hinge in front of a carcass, on the floor or on a wall. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    wall = 0.018
    sh = p.support_height
    zt = sh + H - 0.01
    zb = zt - h
    _check(zb >= sh + 0.005, "panel_size", "door taller than the carcass")
    _check(w <= W + 1e-9, "panel_size", "door wider than the carcass")
    _check(D > 0.1, "body_size", "carcass too shallow")
    if p.mount == "floor":
        _check(sh == 0.0, "support_height", "a floor cabinet stands on the floor (support_height 0)")
    else:
        _check(sh >= 0.5, "support_height", "a wall cabinet's bottom must be >= 0.5 m high")
    L.fixed = _hollow("carcass_", -D, -t - GAP, -W / 2, W / 2, sh, sh + H, wall,
                      bottom=(zb - GAP - sh) if p.mount == "floor" else wall)
    if p.mount == "wall":
        L.fixed.append(_Box("wall", (-D - 0.05, -W / 2 - 0.3, 0.0), (-D, W / 2 + 0.3, sh + H + 0.1)))
    L.moving = [_Box("panel", (-t, -w / 2, zb), (0.0, w / 2, zt))]
    L.joint_type = "hinge"
    L.joint_axis = (0.0, 0.0, -1.0 if p.hinge_side == "left" else 1.0)
    L.body_pos = (clear, sgn * w / 2, (zb + zt) / 2)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, zt)
    return face_z


def _dims(p: MechanismParams):
    """(t, w, h, D, W, H, lat, vert, sgn, clear) of a mechanism: panel and body sizes, handle
    position, the y sign of the hinge / leading edge and the face-to-bar-axis clearance."""
    t, w, h = p.panel_size
    D, W, H = p.body_size
    lat, vert = p.handle_position
    sgn = -1.0 if p.hinge_side == "left" else 1.0   # y sign of the hinge / leading edge
    clear = p.handle_standoff + p.handle_radius       # face -> bar axis
    return t, w, h, D, W, H, lat, vert, sgn, clear


def _layout(p: MechanismParams) -> _Layout:
    """The family's geometry (``FamilySpec.layout``), then the checks that the bar lies on its face."""
    L = _Layout()
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(p)
    face_z = FAMILY_SPECS[p.family].layout(p, L)

    if face_z is not None and p.handle_type != "bar":
        L.normal = (1.0, 0.0, 0.0)
        L.bar_axis = (0.0, 1.0, 0.0)
        lat_needed = (p.handle_length + p.handle_radius) if p.handle_type == "lever" else p.handle_radius
        _check(lat_needed - 1e-9 <= lat <= w - 0.03 + 1e-9, "handle_position",
               f"lateral {lat:.3f} puts the {p.handle_type} off the panel (width {w:.3f})")
        reach = p.handle_length if p.handle_type == "lever" else p.handle_radius
        _check(face_z[0] + reach + 0.02 <= vert <= face_z[1] - p.handle_radius - 0.02, "handle_position",
               f"height {vert:.3f} puts the {p.handle_type} off the panel (z {face_z[0]:.3f}..{face_z[1]:.3f})")
        if p.handle_type == "knob":
            _check(p.handle_standoff + p.handle_radius > KNOB_DEPTH / 2 + 0.01, "handle_standoff",
                   "the knob's neck is too short")
    elif face_z is not None:
        L.normal = (1.0, 0.0, 0.0)
        L.bar_axis = (0.0, 0.0, 1.0) if p.handle_vertical else (0.0, 1.0, 0.0)
        # the bar (with its thickness) must lie on the face
        along_y = not p.handle_vertical
        ext_lat = p.handle_length / 2 if along_y else p.handle_radius
        ext_v = p.handle_radius if along_y else p.handle_length / 2
        _check(ext_lat - 1e-9 <= lat <= w - ext_lat + 1e-9, "handle_position",
               f"lateral {lat:.3f} puts the bar off the panel (width {w:.3f})")
        _check(face_z[0] + ext_v - 1e-9 <= vert <= face_z[1] - ext_v + 1e-9, "handle_position",
               f"height {vert:.3f} puts the bar off the panel (z {face_z[0]:.3f}..{face_z[1]:.3f})")
    else:
        along_x = not p.handle_vertical
        ext_lat = p.handle_radius if along_x else p.handle_length / 2
        ext_d = p.handle_length / 2 if along_x else p.handle_radius
        _check(ext_lat - 1e-9 <= lat <= w - ext_lat + 1e-9, "handle_position",
               f"lateral {lat:.3f} puts the bar off the lid (width {w:.3f})")
        # The bar may sit over the lid's front edge (vert >= 0, a lip handle), not beyond it.
        _check(-1e-9 <= vert <= h - ext_d + 1e-9, "handle_position",
               f"depth {vert:.3f} puts the bar off the lid (depth {h:.3f})")
    return L


# --------------------------------------------------------------------------------------------------
# Families as data: sizing rules (sampled scales -> panel and body sizes), travel limits, panel bottom
# --------------------------------------------------------------------------------------------------
def _sizes_drawer(nom, sx, sy, sz, mount):
    (t0, _, h0), (d0, bw0, bh0) = nom.panel_size, nom.body_size
    D, W, H = d0 * sx, bw0 * sy, bh0 * sz
    return (t0, W - 2 * CABINET_WALL - 2 * GAP, h0 * sz), (D, W, H), False


def _sizes_frame(nom, sx, sy, sz, mount):
    (t0, w0, h0), (d0, bw0, bh0) = nom.panel_size, nom.body_size
    panel = (t0, w0 * sy, h0 * sz)
    return panel, (d0, bw0, FLOOR_CLEARANCE + panel[2] + (bh0 - FLOOR_CLEARANCE - h0)), False


def _sizes_lid(nom, sx, sy, sz, mount):
    (t0, w0, h0), (d0, bw0, bh0) = nom.panel_size, nom.body_size
    body = (d0 * sx, bw0 * sy, bh0 * sz)
    return (t0, body[1] + (w0 - bw0), body[0] + (h0 - d0)), body, True


def _sizes_dishwasher(nom, sx, sy, sz, mount):
    (t0, _, h0), (d0, bw0, bh0) = nom.panel_size, nom.body_size
    body = (d0 * sx, bw0 * sy, bh0 * sz)
    return (t0, body[1], body[2] - (bh0 - h0)), body, False


def _sizes_cabinet(nom, sx, sy, sz, mount):
    (t0, w0, h0), (d0, bw0, bh0) = nom.panel_size, nom.body_size
    panel = (t0, w0 * sy, h0 * sz)
    return panel, (d0 * sx, panel[1] + (bw0 - w0), panel[2] + (bh0 - h0)), mount == "wall"


def _travel_drawer(panel, body):
    return body[0] - CABINET_WALL - GAP - 0.06


def _travel_lid(panel, body):
    return panel[1] - LID_TRAVEL_MARGIN


def _bottom_drawer(kw):
    return kw["body_size"][2] - CABINET_WALL - GAP - kw["panel_size"][2]


def _bottom_floor_clearance(kw):
    return FLOOR_CLEARANCE


def _bottom_zero(kw):
    return 0.0


def _bottom_dishwasher(kw):
    return kw["body_size"][2] - kw["panel_size"][2]


def _bottom_cabinet(kw):
    return kw["support_height"] + kw["body_size"][2] - 0.01 - kw["panel_size"][2]


@dataclass(frozen=True)
class FamilySpec:
    """Everything that makes a mechanism family: adding a family means adding one entry to
    :data:`FAMILY_SPECS` (nominal values, randomization ranges, sizing rules, layout)."""

    joint: str
    """"slide" or "hinge"."""
    moving_body: str
    """Name of the moving body (under the mechanism's prefix)."""
    nominal: dict
    """Nominal ``MechanismParams`` fields (the thesis's values where it has the family)."""
    ranges: "RandomizationRanges"
    layout: Callable
    """(params, _Layout) -> the face's z extent, or None for a top face: fills the geometry."""
    sizes: Callable
    """(nominal params, sx, sy, sz, mount) -> (panel_size, body_size, samples support_height)."""
    max_travel: Callable | None
    """(panel, body) -> the largest joint travel the geometry allows, or None (no limit)."""
    panel_bottom: Callable
    """(params as a dict) -> height of the moving panel's bottom edge."""
    top_face: bool = False
    """The handle sits on the part's top face (the lid), not on a vertical face."""
    mounts: tuple = ("floor",)
    wall_nominal: dict = field(default_factory=dict)
    """Nominal fields replaced for the wall mount."""


FAMILY_SPECS: dict[str, FamilySpec] = {
    # Thesis values (facts.md); handles get standoff posts (the originals float in front of the face).
    "drawer": FamilySpec(
        joint="slide", moving_body="drawer", layout=_layout_drawer, sizes=_sizes_drawer, max_travel=_travel_drawer,
        panel_bottom=_bottom_drawer, top_face=False, mounts=("floor",), wall_nominal={},
        nominal=dict(
            panel_size=(0.015, 0.9 - 2 * CABINET_WALL - 2 * GAP, 0.2), panel_mass=1.0,
            body_size=(0.6, 0.9, 0.7), support_height=0.0, joint_range=(0.0, 0.48),
            damping=8.0, frictionloss=0.0, spring_stiffness=0.0,
            handle_length=0.36, handle_radius=0.0075, handle_standoff=0.05, handle_mass=0.2,
            handle_position=(0.418, 0.596), hinge_side="left", success_fraction=0.6),
        ranges=RandomizationRanges(
            size_scale=(0.85, 1.15), range_max=(0.35, 0.48), panel_mass=(0.5, 5.0), damping=(2.0, 15.0),
            frictionloss=(0.0, 5.0), spring_stiffness=(5.0, 20.0), handle_length=(0.12, 0.36),
            handle_lateral_frac=(0.4, 0.6), handle_height_frac=(0.45, 0.75), flip_probability=0.0)),
    "sliding_door": FamilySpec(
        joint="slide", moving_body="panel", layout=_layout_frame, sizes=_sizes_frame, max_travel=None,
        panel_bottom=_bottom_floor_clearance, top_face=False, mounts=("floor",), wall_nominal={},
        nominal=dict(
            panel_size=(0.05, 0.9, 1.9), panel_mass=1.0,
            body_size=(0.1, 0.1, 2.0), support_height=0.0, joint_range=(0.0, 2.0),
            damping=1.0, frictionloss=0.0001, spring_stiffness=0.0,
            handle_length=0.2, handle_radius=0.0075, handle_standoff=0.05, handle_mass=0.2,
            handle_position=(0.7, 0.85), hinge_side="left", success_fraction=0.25),
        ranges=RandomizationRanges(
            size_scale=(0.9, 1.1), range_max=(1.2, 2.0), panel_mass=(1.0, 15.0), damping=(0.5, 10.0),
            frictionloss=(0.0, 5.0), spring_stiffness=(1.0, 5.0), handle_length=(0.15, 0.3),
            handle_lateral_frac=(0.72, 0.85), handle_height_frac=(0.38, 0.52))),
    "sliding_lid": FamilySpec(
        joint="slide", moving_body="lid", layout=_layout_lid, sizes=_sizes_lid, max_travel=_travel_lid,
        panel_bottom=_bottom_zero, top_face=True, mounts=("floor",), wall_nominal={},
        nominal=dict(
            panel_size=(0.01, 0.315, 0.21), panel_mass=0.02,
            body_size=(0.2, 0.3, 0.1), support_height=0.625, joint_range=(0.0, 0.27),
            damping=8.0, frictionloss=0.0, spring_stiffness=0.0,
            handle_length=0.16, handle_radius=0.01, handle_standoff=0.05, handle_mass=0.01,
            handle_position=(0.1575, 0.0), hinge_side="left", success_fraction=0.6,
            # Bar along the slide axis, so that the robot grasps it from its side like a drawer handle
            # (hand horizontal, fingers closing vertically) and pulls along e0 = -z_EE as in the thesis.
            handle_shape="cylinder", handle_vertical=True),
        ranges=RandomizationRanges(
            size_scale=(0.9, 1.15), range_max=(0.2, 0.27), panel_mass=(0.02, 0.3), damping=(1.0, 10.0),
            frictionloss=(0.0, 0.5), spring_stiffness=(0.5, 3.0), handle_length=(0.1, 0.16),
            handle_radius=(0.0075, 0.0125), handle_lateral_frac=(0.35, 0.65),
            handle_height_frac=(0.0, 0.05), handle_mass_scale=(0.5, 2.0), support_height=(0.55, 0.8))),
    "room_door": FamilySpec(
        joint="hinge", moving_body="panel", layout=functools.partial(_layout_frame, hinged=True), sizes=_sizes_frame, max_travel=None,
        panel_bottom=_bottom_floor_clearance, top_face=False, mounts=("floor",), wall_nominal={},
        nominal=dict(
            panel_size=(0.05, 0.9, 1.9), panel_mass=1.0,
            body_size=(0.1, 0.1, 2.0), support_height=0.0, joint_range=(0.0, math.pi / 2),
            damping=4.0, frictionloss=0.001, spring_stiffness=0.0,
            handle_length=0.2, handle_radius=0.0075, handle_standoff=0.05, handle_mass=0.2,
            handle_position=(0.7, 0.85), hinge_side="left", success_fraction=0.5),
        ranges=RandomizationRanges(
            size_scale=(0.9, 1.1), range_max=(math.radians(80), math.radians(110)), panel_mass=(1.0, 15.0),
            damping=(1.0, 8.0), frictionloss=(0.0, 2.0), spring_stiffness=(1.0, 5.0),
            handle_length=(0.12, 0.25), handle_lateral_frac=(0.72, 0.85), handle_height_frac=(0.38, 0.52))),
    "dishwasher": FamilySpec(
        joint="hinge", moving_body="panel", layout=_layout_dishwasher, sizes=_sizes_dishwasher, max_travel=None,
        panel_bottom=_bottom_dishwasher, top_face=False, mounts=("floor",), wall_nominal={},
        nominal=dict(
            panel_size=(0.02, 0.6, 0.8), panel_mass=1.0,
            body_size=(0.6, 0.6, 0.85), support_height=0.0, joint_range=(0.0, math.pi / 2),
            damping=1.0, frictionloss=4.0, spring_stiffness=0.0,
            handle_length=0.2, handle_radius=0.0075, handle_standoff=0.05, handle_mass=0.2,
            handle_position=(0.3, 0.05 + 0.77), hinge_side="left", success_fraction=0.5),
        ranges=RandomizationRanges(
            size_scale=(0.9, 1.1), range_max=(math.radians(80), math.radians(90)), panel_mass=(1.0, 5.0),
            damping=(0.5, 3.0), frictionloss=(2.0, 6.0), spring_stiffness=(1.0, 4.0),
            handle_length=(0.15, 0.4), handle_lateral_frac=(0.4, 0.6), handle_height_frac=(0.85, 0.9625),
            flip_probability=0.0)),
    # Not in the thesis: a 0.4 x 0.6 x 0.018 kitchen cabinet door (values chosen, see module doc).
    "cabinet_door": FamilySpec(
        joint="hinge", moving_body="panel", layout=_layout_cabinet, sizes=_sizes_cabinet, max_travel=None,
        panel_bottom=_bottom_cabinet, top_face=False, mounts=("floor", "wall"), wall_nominal=dict(_WALL_CABINET),
        nominal=dict(
            panel_size=(0.018, 0.4, 0.6), panel_mass=1.5,
            body_size=(0.35, 0.404, 0.7), support_height=0.0, joint_range=(0.0, math.pi / 2),
            damping=1.0, frictionloss=0.2, spring_stiffness=0.0,
            handle_length=0.12, handle_radius=0.0075, handle_standoff=0.05, handle_mass=0.1,
            handle_position=(0.3, 0.61), hinge_side="left", success_fraction=0.5),
        ranges=RandomizationRanges(
            size_scale=(0.85, 1.2), range_max=(math.radians(90), math.radians(120)), panel_mass=(0.8, 3.0),
            damping=(0.3, 2.0), frictionloss=(0.0, 0.5), spring_stiffness=(0.2, 1.5),
            handle_length=(0.08, 0.16), handle_lateral_frac=(0.7, 0.82), handle_height_frac=(0.8, 0.9),
            support_height=(0.95, 1.15), wall_probability=0.5)),
}
FAMILIES: tuple[str, ...] = tuple(FAMILY_SPECS)
SLIDE_FAMILIES: tuple[str, ...] = tuple(f for f, spec in FAMILY_SPECS.items() if spec.joint == "slide")
HINGE_FAMILIES: tuple[str, ...] = tuple(f for f, spec in FAMILY_SPECS.items() if spec.joint == "hinge")
#: The families' randomization ranges (derived; ``randomization_ranges(family)``).
RANDOMIZATION: dict[str, RandomizationRanges] = {f: spec.ranges for f, spec in FAMILY_SPECS.items()}


# --------------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MechanismDescription:
    family: str
    prefix: str
    root_body_name: str
    joint_name: str
    joint_type: str                      # "slide" | "hinge"
    handle_body_name: str                # the moving body (carries the handle)
    handle_site_name: str                # centre of the grip bar, on its axis
    handle_geom_name: str                # the grip bar geom (ends in "handle_bar")
    fixed_body_names: tuple[str, ...]    # static bodies
    fixed_geom_names: tuple[str, ...]
    moving_geom_names: tuple[str, ...]   # panel/drawer plates, handle posts and bar
    joint_range: tuple[float, float]
    success_position: float              # joint_range[1] * success_fraction
    handle_pos_root: tuple[float, float, float]   # closed handle site position in the root frame
    params: MechanismParams
    handle_joint_name: str | None = None  # lever/knob: its own hinge (None: a fixed bar)
    bolt_joint_name: str | None = None    # lever/knob: the latch bolt's slide (0 extended, < 0 retracted)
    latch_catch_opening: float = 0.0      # panel angle [rad] below which an extended bolt still meets its strike


def _quat_from_mat(cols) -> np.ndarray:
    mat = np.array(cols, dtype=float).T.reshape(9)   # cols are the frame's x, y, z axes
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, mat)
    return q


def _box_geom(body, name, box: _Box, body_pos, mass, rgba, group=0):
    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                      pos=np.subtract(box.center, body_pos), size=box.half)
    if mass is not None:
        g.mass = mass
    g.rgba = rgba
    g.contype = 1
    g.conaffinity = 1
    g.group = group
    return g


def add_mechanism(spec: mujoco.MjSpec, params: MechanismParams, pos, yaw: float,
                  prefix: str = "mech/") -> MechanismDescription:
    """Add the mechanism under body ``<prefix>root`` at world ``pos`` (origin on the floor), rotated
    by ``yaw`` about world z.  Returns the names the env needs."""
    if not isinstance(params, MechanismParams):
        raise ValueError(f"params: expected MechanismParams, got {type(params).__name__}")
    pos = np.asarray(pos, dtype=float).reshape(3)
    L = _layout(params)
    root = spec.worldbody.add_body(name=prefix + "root", pos=pos,
                                   quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    fixed_rgba = [0.72, 0.66, 0.58, 1.0]
    moving_rgba = [0.85, 0.85, 0.88, 1.0]
    handle_rgba = [0.2, 0.2, 0.22, 1.0]
    fixed_names = []
    for b in L.fixed:
        nm = prefix + b.name
        _box_geom(root, nm, b, (0.0, 0.0, 0.0), None, fixed_rgba)
        fixed_names.append(nm)

    moving_name = prefix + FAMILY_SPECS[params.family].moving_body
    body = root.add_body(name=moving_name, pos=list(L.body_pos))
    bp = np.array(L.body_pos)
    total_vol = sum(b.volume for b in L.moving)
    moving_names = []
    for b in L.moving:
        nm = prefix + params.family + "_" + b.name if b.name != "panel" else prefix + "panel_plate"
        _box_geom(body, nm, b, bp, params.panel_mass * b.volume / total_vol, moving_rgba)
        moving_names.append(nm)

    # joint
    jt = mujoco.mjtJoint.mjJNT_SLIDE if L.joint_type == "slide" else mujoco.mjtJoint.mjJNT_HINGE
    joint_name = prefix + "joint"
    jrange = list(params.joint_range)
    if L.joint_type == "hinge" and spec.compiler.degree:   # the spec's angle unit (MJCF default: degrees)
        jrange = [math.degrees(v) for v in jrange]
    body.add_joint(name=joint_name, type=jt, axis=list(L.joint_axis), pos=[0.0, 0.0, 0.0],
                   range=jrange, limited=True, damping=params.damping,
                   frictionloss=params.frictionloss, stiffness=params.spring_stiffness,
                   springref=0.0, ref=0.0, solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP))

    # handle: bar + two posts, frame (n, a, z)
    n = np.array(L.normal)
    a = np.array(L.bar_axis)
    zax = np.cross(n, a)
    f = np.array(L.face_point) - bp
    r = params.handle_radius
    so = params.handle_standoff
    c = f + n * (so + r)
    q_site = _quat_from_mat([n, a, zax])
    extra: dict = {}
    if params.handle_type == "bar":
        rp = 0.8 * r                                      # post half thickness
        post_off = 0.4 * params.handle_length
        vol_bar = (params.handle_length * (2 * r) ** 2) if params.handle_shape == "box" else \
            params.handle_length * math.pi * r * r
        vol_post = (so + r) * (2 * rp) ** 2
        vol_tot = vol_bar + 2 * vol_post
        bar_name = prefix + "handle_bar"
        if params.handle_shape == "box":
            g = body.add_geom(name=bar_name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=c, quat=q_site,
                              size=[r, params.handle_length / 2, r])
        else:
            gtype = mujoco.mjtGeom.mjGEOM_CYLINDER if params.handle_shape == "cylinder" else mujoco.mjtGeom.mjGEOM_CAPSULE
            half = params.handle_length / 2 if params.handle_shape == "cylinder" else params.handle_length / 2 - r
            g = body.add_geom(name=bar_name, type=gtype, pos=c, quat=_quat_from_mat([zax, n, a]),
                              size=[r, half, 0.0])
        g.mass = params.handle_mass * vol_bar / vol_tot
        g.friction = list(HANDLE_FRICTION)
        g.rgba = handle_rgba
        g.contype, g.conaffinity = 1, 1
        moving_names.append(bar_name)
        for k, sgn in (("a", -1.0), ("b", 1.0)):
            pc = f + a * (sgn * post_off) + n * ((so + r) / 2)
            nm = prefix + f"handle_post_{k}"
            gp = body.add_geom(name=nm, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pc, quat=q_site,
                               size=[(so + r) / 2, rp, rp])
            gp.mass = params.handle_mass * vol_post / vol_tot
            gp.rgba = handle_rgba
            gp.friction = list(HANDLE_FRICTION)
            gp.contype, gp.conaffinity = 1, 1
            moving_names.append(nm)
        site_name = prefix + "handle"
        body.add_site(name=site_name, pos=c, quat=q_site, size=[0.01, 0.01, 0.01], rgba=[1, 0, 0, 1])
    else:
        bar_name, site_name, c, extra = _add_turn_handle(spec, root, body, params, L, bp, prefix, handle_rgba,
                                                         moving_names, fixed_names)

    # the joint defines the motion: no contacts between the moving part and its own static structure
    spec.add_exclude(name=prefix + "exclude", bodyname1=prefix + "root", bodyname2=moving_name)

    return MechanismDescription(
        family=params.family, prefix=prefix, root_body_name=prefix + "root", joint_name=joint_name,
        joint_type=L.joint_type, handle_body_name=moving_name, handle_site_name=site_name,
        handle_geom_name=bar_name, fixed_body_names=(prefix + "root",), fixed_geom_names=tuple(fixed_names),
        moving_geom_names=tuple(moving_names), joint_range=tuple(params.joint_range),
        success_position=params.joint_range[1] * params.success_fraction,
        handle_pos_root=tuple(float(v) for v in (c + bp)), params=params, **extra)


def _geom(body, name, gtype, pos, quat, size, mass, rgba, names: list, friction=HANDLE_FRICTION):
    g = body.add_geom(name=name, type=gtype, pos=list(pos), quat=list(quat), size=list(size))
    g.mass = mass
    g.rgba = rgba
    g.friction = list(friction)
    g.contype, g.conaffinity = 1, 1
    names.append(name)
    return g


def _add_turn_handle(spec, root, panel, params: MechanismParams, L: _Layout, bp, prefix: str, rgba,
                     moving_names: list, fixed_names: list) -> tuple[str, str, dict]:
    """A lever or knob on its own spring-returned hinge about the face normal, driving a latch bolt.

    The bolt (a slide joint in the panel, at the free edge, at the handle's height) reaches
    ``latch_throw`` past the panel's free edge, just behind a strike plate on the fixed structure:
    while it is out, the panel can open only by the 2 mm play before bolt and strike touch (a real
    contact). A joint equality couples it to the handle: bolt = -throw * theta / latch_angle (lever,
    turns one way) or -throw * (theta / latch_angle)^2 (knob, either way), so the bolt clears the
    strike once the handle is turned past ``latch_angle``. Returns (grip geom, site, site position,
    description fields), with the site's position in the panel body's frame (closed)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = _dims(params)
    n = np.array(L.normal)
    f = np.array(L.face_point) - bp
    r, so, kind = params.handle_radius, params.handle_standoff, params.handle_type
    cyl, box, capsule = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE
    q_n = _quat_from_mat([np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), n])  # local z along n
    centre = f + n * clear                      # the grip sits in the hinge plane, as a bar's axis
    hb = panel.add_body(name=prefix + "handle_" + kind, pos=list(centre))
    turn_max = TURN_LIMIT_MARGIN * params.latch_angle
    grip = prefix + "handle_bar"
    if kind == "lever":
        g = np.array([0.0, sgn, 0.0])           # from the pivot toward the hinge edge
        axis = np.cross(g, [0.0, 0.0, -1.0])    # positive turn moves the grip down
        lever_len = params.handle_length
        _geom(hb, prefix + "handle_spindle", cyl, -n * clear / 2, q_n, [1.3 * r, clear / 2, 0.0],
              0.3 * params.handle_mass, rgba, moving_names)
        q_g = _quat_from_mat([n, np.cross(g, n), g])
        _geom(hb, grip, capsule, g * lever_len / 2, q_g, [r, lever_len / 2, 0.0], 0.7 * params.handle_mass,
              rgba, moving_names)
        site_pos, bar_axis = g * (0.6 * lever_len), np.array([0.0, 1.0, 0.0])
        jrange = [0.0, turn_max]
        poly = [0.0, -params.latch_throw / params.latch_angle, 0.0, 0.0, 0.0]
    else:
        axis = n.copy()
        neck = clear - KNOB_DEPTH / 2
        _geom(hb, prefix + "handle_neck", cyl, -n * (KNOB_DEPTH / 2 + neck / 2), q_n, [0.4 * r, neck / 2, 0.0],
              0.2 * params.handle_mass, rgba, moving_names)
        _geom(hb, grip, cyl, np.zeros(3), q_n, [r, KNOB_DEPTH / 2, 0.0], 0.8 * params.handle_mass, rgba, moving_names)
        site_pos, bar_axis = np.zeros(3), np.array([0.0, 0.0, 1.0])
        jrange = [-turn_max, turn_max]
        poly = [0.0, 0.0, -params.latch_throw / params.latch_angle ** 2, 0.0, 0.0]
    if spec.compiler.degree:
        jrange = [math.degrees(v) for v in jrange]
    handle_joint = prefix + "handle_joint"
    hb.add_joint(name=handle_joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis), pos=[0.0, 0.0, 0.0],
                 range=jrange, limited=True, stiffness=params.handle_spring, springref=0.0, damping=0.02,
                 armature=0.001, solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP))
    site_name = prefix + "handle"
    hb.add_site(name=site_name, pos=list(site_pos), quat=list(_quat_from_mat([n, bar_axis, np.cross(n, bar_axis)])),
                size=[0.01, 0.01, 0.01], rgba=[1, 0, 0, 1])

    # latch bolt in the panel at the free edge (y sign -sgn), at the handle's height
    s_l = -sgn
    throw = params.latch_throw
    edge = np.array([-t / 2, s_l * w / 2, vert]) - bp
    bolt_len = throw + 0.02
    bolt = panel.add_body(name=prefix + "latch_bolt", pos=list(edge))
    bolt.add_joint(name=prefix + "latch_joint", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, s_l, 0.0],
                   range=[-1.6 * throw, 0.0], limited=True, damping=0.5, armature=0.001,
                   solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP))
    _geom(bolt, prefix + "latch_bolt_geom", box, [0.0, s_l * (throw - bolt_len / 2), 0.0], [1, 0, 0, 0],
          [0.25 * t, bolt_len / 2, 0.008], 0.05, [0.75, 0.7, 0.3, 1.0], moving_names, friction=(0.3, 0.005, 0.0001))
    eq = spec.add_equality(name=prefix + "latch_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                           name1=prefix + "latch_joint", name2=handle_joint)
    eq.data[:5] = poly
    eq.solref = [0.005, 1.0]
    # strike plate on the fixed structure, in front of the bolt's end (2 mm play)
    x0 = -0.25 * t + GAP
    strike = _Box("latch_strike", (x0, min(s_l * (w / 2 + GAP), s_l * (w / 2 + throw + 0.01)), vert - 0.02),
                  (x0 + 0.008, max(s_l * (w / 2 + GAP), s_l * (w / 2 + throw + 0.01)), vert + 0.02))
    _box_geom(root, prefix + strike.name, strike, (0.0, 0.0, 0.0), None, [0.75, 0.7, 0.3, 1.0])
    fixed_names.append(prefix + strike.name)
    catch = (GAP + 0.008 + 0.25 * t) / max(w, 1e-6)
    return grip, site_name, centre + site_pos, dict(handle_joint_name=handle_joint, bolt_joint_name=prefix + "latch_joint",
                                 latch_catch_opening=float(catch))


def build_mechanism_only_model(params: MechanismParams, pos=(0.0, 0.0, 0.0), yaw: float = 0.0,
                               prefix: str = "mech/"):
    """Floor plane + one mechanism; timestep 2 ms, implicitfast.  Returns (MjModel, description)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    spec.worldbody.add_light(name="light", pos=[0, 0, 4], dir=[0, 0, -1])
    desc = add_mechanism(spec, params, np.asarray(pos, dtype=float), yaw, prefix)
    return spec.compile(), desc


# --------------------------------------------------------------------------------------------------
# Ground truth
# --------------------------------------------------------------------------------------------------
def true_direction_world(model: mujoco.MjModel, data: mujoco.MjData, desc: MechanismDescription) -> np.ndarray:
    """Unit vector along which the handle moves when opening (needs kinematics of ``data``):
    the slide axis for prismatic mechanisms, the panel's outward normal (= handle site x axis,
    rotating with the panel) for hinged ones."""
    if desc.joint_type == "slide":
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, desc.joint_name)
        v = np.array(data.xaxis[jid], dtype=float)
    else:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, desc.handle_site_name)
        v = np.array(data.site_xmat[sid].reshape(3, 3)[:, 0], dtype=float)
    return v / np.linalg.norm(v)


def opening_fraction(qpos_joint: float, desc: MechanismDescription) -> float:
    """(q - lo) / (hi - lo), clipped to [0, 1]."""
    lo, hi = desc.joint_range
    return min(1.0, max(0.0, (float(qpos_joint) - lo) / (hi - lo)))


def is_success(qpos_joint: float, desc: MechanismDescription) -> bool:
    return float(qpos_joint) >= desc.success_position
