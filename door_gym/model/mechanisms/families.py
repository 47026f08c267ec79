"""The mechanism families as data: one :class:`FamilySpec` per family in :data:`FAMILY_SPECS`
(nominal values, randomization ranges, sizing rules, travel limit, layout), and every family list
derived from it (``FAMILIES``, ``SLIDE_FAMILIES``, ``HINGE_FAMILIES``, ``TURN_HANDLE_FAMILIES``, ...)."""
from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from door_gym.model.mechanisms.geometry import (
    CABINET_WALL, FLOOR_CLEARANCE, GAP, LID_TRAVEL_MARGIN, _layout_cabinet, _layout_dishwasher, _layout_drawer,
    _layout_frame, _layout_lid,
)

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


_WALL_CABINET = dict(body_size=(0.35, 0.404, 0.64), support_height=1.0, handle_position=(0.3, 1.11))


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
    """(params, MechanismLayout) -> the face's z extent, or None for a top face: fills the geometry."""
    sizes: Callable
    """(nominal params, sx, sy, sz, mount) -> (panel_size, body_size, samples support_height)."""
    max_travel: Callable | None
    """(panel, body) -> the largest joint travel the geometry allows, or None (no limit)."""
    panel_bottom: Callable
    """(params as a dict) -> height of the moving panel's bottom edge."""
    id_stem: str
    """Stem of the family's registered ids (``door_gym/<stem>-v2``, ``Hard<stem>``; ``door_gym.registration``)."""
    episode_time: float
    """Episode length of those ids [s]."""
    symbol: str
    """The family's symbol in the thesis's tables and in the evaluation's reports (m1, m2, ...; their order)."""
    in_thesis: bool
    """The thesis evaluated this family (its nominal values are the thesis's)."""
    turn_handles: bool
    """Can carry a lever or a knob (``handle_type``): a hinged panel with a vertical face."""
    in_wall: bool
    """Can stand in a wall (a post-and-lintel frame; ``door_gym.model.walls``)."""
    in_hallway: bool
    """Can stand at the end of a hallway (a sliding panel would run into a side wall)."""
    top_face: bool = False
    """The handle sits on the part's top face (the lid), not on a vertical face."""
    mounts: tuple = ("floor",)
    wall_nominal: dict = field(default_factory=dict)
    """Nominal fields replaced for the wall mount."""


FAMILY_SPECS: dict[str, FamilySpec] = {
    # Thesis values (facts.md); handles get standoff posts (the originals float in front of the face).
    "drawer": FamilySpec(
        id_stem="Drawer", episode_time=15.0, symbol="m2", in_thesis=True, turn_handles=False, in_wall=False, in_hallway=False,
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
        id_stem="SlidingDoor", episode_time=15.0, symbol="m4", in_thesis=True, turn_handles=False, in_wall=True, in_hallway=False,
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
        id_stem="SlidingLid", episode_time=10.0, symbol="m5", in_thesis=True, turn_handles=False, in_wall=False, in_hallway=False,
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
        id_stem="RoomDoor", episode_time=20.0, symbol="m3", in_thesis=True, turn_handles=True, in_wall=True, in_hallway=True,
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
        id_stem="Dishwasher", episode_time=15.0, symbol="m1", in_thesis=True, turn_handles=False, in_wall=False, in_hallway=False,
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
        id_stem="CabinetDoor", episode_time=15.0, symbol="m6", in_thesis=False, turn_handles=True, in_wall=False, in_hallway=False,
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
#: Families that can carry a lever or a knob (``FamilySpec.turn_handles``).
TURN_HANDLE_FAMILIES: tuple[str, ...] = tuple(f for f, spec in FAMILY_SPECS.items() if spec.turn_handles)
#: Families whose mechanism can stand in a wall (``FamilySpec.in_wall``: a post-and-lintel frame).
WALL_FAMILIES: tuple[str, ...] = tuple(f for f, spec in FAMILY_SPECS.items() if spec.in_wall)
#: Families that can stand at the end of a hallway (``FamilySpec.in_hallway``).
HALLWAY_FAMILIES: tuple[str, ...] = tuple(f for f, spec in FAMILY_SPECS.items() if spec.in_hallway)
#: The families in the order of the thesis's tables and the evaluation's reports (``FamilySpec.symbol``).
REPORT_ORDER: tuple[str, ...] = tuple(sorted(FAMILY_SPECS, key=lambda f: int(FAMILY_SPECS[f].symbol[1:])))
#: The families the thesis evaluated, in ``REPORT_ORDER``.
THESIS_FAMILIES: tuple[str, ...] = tuple(f for f in REPORT_ORDER if FAMILY_SPECS[f].in_thesis)
