"""Pure geometry of the mechanism families: boxes in the closed mechanism's root frame, one layout
function per family (``FamilySpec.layout``), and the clearances they use (conventions: the package
doc of :mod:`door_gym.model.mechanisms`). No MuJoCo here."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

KNOB_DEPTH = 0.035       # grip depth of a round knob along the face normal [m]
GAP = 0.002            # clearance between moving and static parts [m]
CABINET_WALL = 0.03    # drawer cabinet plate thickness [m]
LID_TRAVEL_MARGIN = 0.03  # the lid's travel stops this short of its width [m]
FLOOR_CLEARANCE = 0.01  # door panels float this high above the floor [m]


class MechanismFields(Protocol):
    """The fields of a :class:`~door_gym.model.mechanisms.params.MechanismParams` that the geometry
    reads (a protocol, so that the geometry does not import the parameters that validate against it)."""

    family: str
    panel_size: tuple[float, float, float]
    body_size: tuple[float, float, float]
    support_height: float
    joint_range: tuple[float, float]
    handle_length: float
    handle_radius: float
    handle_standoff: float
    handle_position: tuple[float, float]
    hinge_side: str
    mount: str
    handle_vertical: bool
    handle_type: str


@dataclass
class Box:
    """An axis-aligned box between corners ``lo`` and ``hi`` (root frame of the closed mechanism) [m]."""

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
class MechanismLayout:
    """A mechanism's geometry in its root frame (closed): static and moving boxes, joint, handle frame."""

    fixed: list = field(default_factory=list)       # Box in root coordinates
    moving: list = field(default_factory=list)      # Box in root coordinates (closed)
    joint_type: str = "slide"
    joint_axis: tuple = (1.0, 0.0, 0.0)             # root frame, opening direction positive
    body_pos: tuple = (0.0, 0.0, 0.0)               # moving body origin (on the hinge axis) in root
    face_point: tuple = (0.0, 0.0, 0.0)             # where the handle meets the face (root)
    normal: tuple = (1.0, 0.0, 0.0)
    bar_axis: tuple = (0.0, 1.0, 0.0)


def require(cond: bool, name: str, msg: str) -> None:
    """``ValueError`` naming the field ``name`` unless ``cond`` holds."""
    if not cond:
        raise ValueError(f"{name}: {msg}")


def _hollow(prefix: str, x0, x1, y0, y1, z0, z1, wall, bottom=None) -> list:
    """Open-front box (front at x1) made of back, sides, top and bottom plates."""
    bottom = wall if bottom is None else bottom
    return [
        Box(prefix + "back", (x0, y0, z0), (x0 + wall, y1, z1)),
        Box(prefix + "side_l", (x0 + wall, y0, z0), (x1, y0 + wall, z1)),
        Box(prefix + "side_r", (x0 + wall, y1 - wall, z0), (x1, y1, z1)),
        Box(prefix + "top", (x0 + wall, y0 + wall, z1 - wall), (x1, y1 - wall, z1)),
        Box(prefix + "bottom", (x0 + wall, y0 + wall, z0), (x1, y1 - wall, z0 + bottom)),
    ]


def _layout_drawer(p: MechanismFields, L: MechanismLayout) -> tuple | None:
    """A drawer in an open-front cabinet with a divider and a lower front; slides out along +x. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    wall = CABINET_WALL
    require(w <= W - 2 * wall - 2 * GAP + 1e-9, "panel_size", "drawer wider than the cabinet opening")
    zt = H - wall - GAP
    zb = zt - h
    zdiv = zb - GAP - wall
    require(zdiv >= wall + 0.05, "panel_size", "drawer too high for the cabinet")
    require(D > 0.2, "body_size", "cabinet too shallow")
    Dd = D - wall - GAP
    require(p.joint_range[1] <= Dd - 0.05, "joint_range", f"drawer travel must be <= depth - 0.05 = {Dd - 0.05:.3f}")
    require(t < 0.05, "panel_size", "drawer plate thickness must be < 0.05")
    L.fixed = _hollow("cab_", -D, 0.0, -W / 2, W / 2, 0.0, H, wall)
    L.fixed.append(Box("cab_divider", (-D + wall, -W / 2 + wall, zdiv), (0.0, W / 2 - wall, zdiv + wall)))
    L.fixed.append(Box("cab_lower_front", (-t, -W / 2 + wall, wall), (0.0, W / 2 - wall, zdiv)))
    y0, y1 = -w / 2, w / 2
    L.moving = [
        Box("front", (-t, y0, zb), (0.0, y1, zt)),
        Box("side_l", (-Dd, y0, zb), (-t, y0 + t, zt - 0.02)),
        Box("side_r", (-Dd, y1 - t, zb), (-t, y1, zt - 0.02)),
        Box("back", (-Dd, y0 + t, zb), (-Dd + t, y1 - t, zt - 0.02)),
        Box("bottom", (-Dd + t, y0 + t, zb), (-t, y1 - t, zb + t)),
    ]
    L.joint_type, L.joint_axis = "slide", (1.0, 0.0, 0.0)
    L.body_pos = (0.0, 0.0, (zb + zt) / 2)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, zt)
    return face_z


def _layout_frame(p: MechanismFields, L: MechanismLayout, hinged: bool = False) -> tuple | None:
    """A panel in a post-and-lintel frame: slides sideways (sliding door) or turns on an offset vertical hinge (room door). Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    fd, pw, Hf = D, W, H
    zb, zt = FLOOR_CLEARANCE, FLOOR_CLEARANCE + h
    require(Hf >= zt + GAP, "body_size", "frame lower than the panel")
    require(pw < w / 2, "body_size", "frame posts too wide for the panel")
    xb0, xb1 = -t - GAP - fd, -t - GAP
    L.fixed = [
        Box("frame_post_l", (xb0, -w / 2 - pw / 2, 0.0), (xb1, -w / 2 + pw / 2, Hf - pw)),
        Box("frame_post_r", (xb0, w / 2 - pw / 2, 0.0), (xb1, w / 2 + pw / 2, Hf - pw)),
        Box("frame_lintel", (xb0, -w / 2 - pw / 2, Hf - pw), (xb1, w / 2 + pw / 2, Hf)),
    ]
    L.moving = [Box("panel", (-t, -w / 2, zb), (0.0, w / 2, zt))]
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


def _layout_lid(p: MechanismFields, L: MechanismLayout) -> tuple | None:
    """A lid on a box on a table; slides sideways; the handle is on its top face (a lip handle over the front edge). Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    require(t < 0.05, "panel_size", "lid thickness must be < 0.05")
    require(w >= W and h >= D, "panel_size", "lid must cover the box")
    require(p.joint_range[1] <= w - 0.02, "joint_range", "lid travel must be <= lid width - 0.02")
    sh = p.support_height
    require(sh >= 0.3, "support_height", "table must be >= 0.3 m high")
    tab_d, tab_w, tab_t, leg = max(0.5, D + 0.1), max(0.7, W + 0.2), 0.03, 0.04
    bx1 = -0.05
    bx0 = bx1 - D
    L.fixed = [
        Box("table_top", (-tab_d, -tab_w / 2, sh - tab_t), (0.0, tab_w / 2, sh)),
        Box("table_leg_fl", (-leg, -tab_w / 2, 0.0), (0.0, -tab_w / 2 + leg, sh - tab_t)),
        Box("table_leg_fr", (-leg, tab_w / 2 - leg, 0.0), (0.0, tab_w / 2, sh - tab_t)),
        Box("table_leg_bl", (-tab_d, -tab_w / 2, 0.0), (-tab_d + leg, -tab_w / 2 + leg, sh - tab_t)),
        Box("table_leg_br", (-tab_d, tab_w / 2 - leg, 0.0), (-tab_d + leg, tab_w / 2, sh - tab_t)),
        Box("box", (bx0, -W / 2, sh), (bx1, W / 2, sh + H)),
    ]
    cx = (bx0 + bx1) / 2
    z0 = sh + H + GAP
    lx1 = cx + h / 2
    L.moving = [Box("lid", (cx - h / 2, -w / 2, z0), (lx1, w / 2, z0 + t))]
    L.joint_type, L.joint_axis = "slide", (0.0, sgn, 0.0)
    L.body_pos = (cx, 0.0, z0 + t / 2)
    L.face_point = (lx1 - vert, sgn * (w / 2 - lat), z0 + t)
    L.normal = (0.0, 0.0, 1.0)
    L.bar_axis = (0.0, 1.0, 0.0) if p.handle_vertical else (1.0, 0.0, 0.0)
    face_z = None
    return face_z


def _layout_dishwasher(p: MechanismFields, L: MechanismLayout) -> tuple | None:
    """A door on a horizontal hinge at the bottom of a tub; its top moves toward +x. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    wall = 0.02
    zb = H - h
    require(zb >= 0.02, "panel_size", "door taller than the tub minus a 0.02 plinth")
    require(w <= W + 1e-9, "panel_size", "door wider than the tub")
    require(D > 0.2, "body_size", "tub too shallow")
    L.fixed = _hollow("tub_", -D, -t - GAP, -W / 2, W / 2, 0.0, H, wall, bottom=zb - GAP)
    L.moving = [Box("panel", (-t, -w / 2, zb), (0.0, w / 2, H))]
    L.joint_type, L.joint_axis = "hinge", (0.0, 1.0, 0.0)   # top moves toward +x
    L.body_pos = (clear, 0.0, zb)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, H)
    return face_z


def _layout_cabinet(p: MechanismFields, L: MechanismLayout) -> tuple | None:
    """A door on an offset vertical hinge in front of a carcass, on the floor or on a wall. Returns the face's z extent (None: a top face)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    wall = 0.018
    sh = p.support_height
    zt = sh + H - 0.01
    zb = zt - h
    require(zb >= sh + 0.005, "panel_size", "door taller than the carcass")
    require(w <= W + 1e-9, "panel_size", "door wider than the carcass")
    require(D > 0.1, "body_size", "carcass too shallow")
    if p.mount == "floor":
        require(sh == 0.0, "support_height", "a floor cabinet stands on the floor (support_height 0)")
    else:
        require(sh >= 0.5, "support_height", "a wall cabinet's bottom must be >= 0.5 m high")
    L.fixed = _hollow("carcass_", -D, -t - GAP, -W / 2, W / 2, sh, sh + H, wall,
                      bottom=(zb - GAP - sh) if p.mount == "floor" else wall)
    if p.mount == "wall":
        L.fixed.append(Box("wall", (-D - 0.05, -W / 2 - 0.3, 0.0), (-D, W / 2 + 0.3, sh + H + 0.1)))
    L.moving = [Box("panel", (-t, -w / 2, zb), (0.0, w / 2, zt))]
    L.joint_type = "hinge"
    L.joint_axis = (0.0, 0.0, -1.0 if p.hinge_side == "left" else 1.0)
    L.body_pos = (clear, sgn * w / 2, (zb + zt) / 2)
    L.face_point = (0.0, sgn * (w / 2 - lat), vert)
    face_z = (zb, zt)
    return face_z


def dims(p: MechanismFields):
    """(t, w, h, D, W, H, lat, vert, sgn, clear) of a mechanism: panel and body sizes, handle
    position, the y sign of the hinge / leading edge and the face-to-bar-axis clearance."""
    t, w, h = p.panel_size
    D, W, H = p.body_size
    lat, vert = p.handle_position
    sgn = -1.0 if p.hinge_side == "left" else 1.0   # y sign of the hinge / leading edge
    clear = p.handle_standoff + p.handle_radius       # face -> bar axis
    return t, w, h, D, W, H, lat, vert, sgn, clear
