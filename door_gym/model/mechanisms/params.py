"""The parameters of one mechanism instance (:class:`MechanismParams`, validated on construction,
geometry included) and each family's nominal instance."""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

from door_gym.model.mechanisms.families import FAMILIES, FAMILY_SPECS, HINGE_FAMILIES, TURN_HANDLE_FAMILIES
from door_gym.model.mechanisms.layout import mechanism_layout

HANDLE_SHAPES = ("box", "cylinder", "capsule")
HANDLE_TYPES = ("bar", "lever", "knob")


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
        mechanism_layout(self)  # geometric consistency; raises ValueError naming the field

    def replace(self, **changes) -> "MechanismParams":
        return dataclasses.replace(self, **changes)


@functools.lru_cache(maxsize=None)
def nominal_params(family: str, mount: str | None = None) -> MechanismParams:
    """Nominal (thesis) parameters of a family; ``mount`` ("floor"/"wall") where the family has both.
    Cached: every reset samples around them, and a ``MechanismParams`` is immutable."""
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
