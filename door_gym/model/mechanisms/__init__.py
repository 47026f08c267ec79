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

The package by role (this module re-exports the names other code uses):

* :mod:`~door_gym.model.mechanisms.geometry`: the per-family geometry (boxes, clearances), pure;
* :mod:`~door_gym.model.mechanisms.families`: ``FAMILY_SPECS`` (one ``FamilySpec`` per family) and
  the family lists derived from it;
* :mod:`~door_gym.model.mechanisms.layout`: the checked layout of one instance;
* :mod:`~door_gym.model.mechanisms.params`: ``MechanismParams`` (validation) and nominal values;
* :mod:`~door_gym.model.mechanisms.sampling`: random instances and turned handles;
* :mod:`~door_gym.model.mechanisms.build`: the MjSpec build (``add_mechanism``);
* :mod:`~door_gym.model.mechanisms.ground_truth`: queries on the built model.
"""
from door_gym.model.mechanisms.build import (
    HANDLE_FRICTION, TURN_LIMIT_MARGIN, MechanismDescription, add_mechanism, build_mechanism_only_model,
)
from door_gym.model.mechanisms.families import (
    FAMILIES, FAMILY_SPECS, HALLWAY_FAMILIES, HINGE_FAMILIES, RANDOMIZATION, REPORT_ORDER, SLIDE_FAMILIES,
    THESIS_FAMILIES, TURN_HANDLE_FAMILIES, WALL_FAMILIES, FamilySpec, RandomizationRanges,
)
from door_gym.model.mechanisms.geometry import (
    CABINET_WALL, FLOOR_CLEARANCE, GAP, KNOB_DEPTH, LID_TRAVEL_MARGIN, Box, MechanismLayout,
)
from door_gym.model.mechanisms.ground_truth import (
    handle_axis, handle_state, is_success, opening_fraction, true_direction_world, turn_handle_indices,
)
from door_gym.model.mechanisms.layout import mechanism_layout
from door_gym.model.mechanisms.params import HANDLE_SHAPES, HANDLE_TYPES, MechanismParams, nominal_params
from door_gym.model.mechanisms.sampling import (
    TURN_HANDLE_RANGES, randomization_ranges, sample_params, sample_turn_handle,
)

#: The layout's name before the split (``mechanism_layout``), kept for code that imports it.
_layout = mechanism_layout

__all__ = [
    "CABINET_WALL", "FAMILIES", "FAMILY_SPECS", "FLOOR_CLEARANCE", "GAP", "HALLWAY_FAMILIES", "HANDLE_FRICTION",
    "HANDLE_SHAPES", "HANDLE_TYPES", "HINGE_FAMILIES", "KNOB_DEPTH", "LID_TRAVEL_MARGIN", "RANDOMIZATION",
    "REPORT_ORDER", "SLIDE_FAMILIES", "THESIS_FAMILIES", "TURN_HANDLE_FAMILIES", "WALL_FAMILIES", "TURN_HANDLE_RANGES", "TURN_LIMIT_MARGIN", "Box", "FamilySpec", "MechanismDescription",
    "MechanismLayout", "MechanismParams", "RandomizationRanges", "add_mechanism", "build_mechanism_only_model",
    "handle_axis", "handle_state", "is_success", "mechanism_layout", "nominal_params", "opening_fraction",
    "randomization_ranges", "sample_params", "sample_turn_handle", "true_direction_world", "turn_handle_indices",
]
