"""Scene assembly: floor + light + the mobile Panda + one mechanism (+ optional walls), compiled into an ``MjModel``.

Ids used at every step are looked up here once (:class:`SceneIndices`).
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np

from door_gym.model.compile_into import compile_into
from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.model.mechanisms import MechanismDescription, MechanismParams, add_mechanism
from door_gym.model.robot import COLLIDE_ARM, COLLIDE_BASE, COLLIDE_ENV, RobotConfig, RobotIndices, add_robot, configure_options
from door_gym.model.spec_update import RecordingSpec, StructureChanged
from door_gym.model.walls import WALL_BODY, WallLayout, add_walls

WELD_NAME = "grasp_weld"


@dataclass(frozen=True)
class SceneIndices:
    """Robot ids plus the mechanism's, for one compiled scene."""

    robot: RobotIndices
    mech_joint: int
    mech_qpos: int
    mech_dof: int
    handle_site: int
    handle_body: int
    weld_eq: int
    geom_is_mech: np.ndarray  # (ngeom,) bool
    geom_is_base: np.ndarray  # (ngeom,) bool
    geom_is_robot: np.ndarray  # (ngeom,) bool
    geom_is_pad: np.ndarray  # (ngeom,) bool
    geom_is_handle: np.ndarray  # (ngeom,) bool: geoms of the body that carries the handle
    geom_is_wall: np.ndarray  # (ngeom,) bool: wall geoms (body ``walls``; none without walls)
    geom_blocks_base: np.ndarray  # (ngeom,) bool: mechanism or wall: the base touching one fails
    wall_geoms: np.ndarray  # ids of the colliding wall geoms
    geom_contact_roles: bytes  # (ngeom,) bit flags of CONTACT_ROLES per geom, for the env's contact check

    @classmethod
    def from_model(cls, model: mujoco.MjModel, mech: MechanismDescription) -> "SceneIndices":
        robot = RobotIndices.from_model(model)
        jid = model.joint(mech.joint_name).id
        handle_body = model.body(mech.handle_body_name).id
        mech_root = model.body(mech.root_body_name).id if hasattr(mech, "root_body_name") else None
        body_parent = model.body_parentid
        robot_root = robot.base_body

        def under(body: int, root: int) -> bool:
            while body != 0:
                if body == root:
                    return True
                body = body_parent[body]
            return False

        gb = model.geom_bodyid
        is_robot = np.array([under(int(b), robot_root) for b in gb])
        fixed_ids = {model.body(n).id for n in mech.fixed_body_names}
        if mech_root is not None:
            is_mech = np.array([under(int(b), mech_root) for b in gb])
        else:
            is_mech = np.array([(int(b) in fixed_ids) or under(int(b), handle_body) for b in gb])
        is_base = np.zeros(model.ngeom, dtype=bool)
        is_base[robot.base_geoms] = True
        is_pad = np.zeros(model.ngeom, dtype=bool)
        is_pad[robot.pad_geoms] = True
        is_handle = np.array([under(int(b), handle_body) for b in gb])
        wall_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, WALL_BODY)
        is_wall = (gb == wall_body) & (model.geom_contype != 0) if wall_body >= 0 else np.zeros(model.ngeom, dtype=bool)
        return cls(
            robot=robot, mech_joint=jid, mech_qpos=int(model.jnt_qposadr[jid]), mech_dof=int(model.jnt_dofadr[jid]),
            handle_site=model.site(mech.handle_site_name).id, handle_body=handle_body,
            weld_eq=model.equality(WELD_NAME).id,
            geom_is_mech=is_mech, geom_is_base=is_base, geom_is_robot=is_robot, geom_is_pad=is_pad,
            geom_is_handle=is_handle, geom_is_wall=is_wall, geom_blocks_base=is_mech | is_wall,
            wall_geoms=np.flatnonzero(is_wall),
            geom_contact_roles=_contact_roles(model.ngeom, robot.pad_geoms, is_handle, is_base, is_mech | is_wall, is_robot),
        )


#: Bit flags of ``SceneIndices.geom_contact_roles``: the left / right finger pad, the body that carries
#: the handle, the base, what the base must not touch (mechanism, walls), the robot.
CONTACT_ROLES = {"pad_left": 1, "pad_right": 2, "handle": 4, "base": 8, "blocks_base": 16, "robot": 32}


def _contact_roles(ngeom: int, pad_geoms, is_handle: np.ndarray, is_base: np.ndarray, blocks: np.ndarray,
                   is_robot: np.ndarray) -> bytes:
    roles = np.zeros(ngeom, dtype=np.uint8)
    roles[is_robot] |= CONTACT_ROLES["robot"]
    roles[pad_geoms[0]] |= CONTACT_ROLES["pad_left"]
    roles[pad_geoms[1]] |= CONTACT_ROLES["pad_right"]
    roles[is_handle] |= CONTACT_ROLES["handle"]
    roles[is_base] |= CONTACT_ROLES["base"]
    roles[blocks] |= CONTACT_ROLES["blocks_base"]
    return roles.tobytes()


@functools.lru_cache(maxsize=8)
def _robot_scene_spec(robot_config: RobotConfig, timestep: float, impratio: float) -> mujoco.MjSpec:
    """Options, floor, light and the robot: the part of every scene that no mechanism changes
    (copied by :func:`build_scene`, never compiled itself)."""
    spec = mujoco.MjSpec()
    configure_options(spec, timestep, impratio)
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.55, 0.6, 0.65, 1],
        contype=COLLIDE_ENV, conaffinity=COLLIDE_ENV | COLLIDE_ARM | COLLIDE_BASE,
        group=1,  # drawn by default; the planar lidar leaves group 1 out (its rays never meet the floor)
    )
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.7, 0.7, 0.7])
    add_robot(spec, robot_config)
    return spec


def _add_scene_parts(spec, mech_params: MechanismParams, mech_pos: np.ndarray, mech_yaw: float,
                     walls: WallLayout | None) -> MechanismDescription:
    """The mechanism, the walls and the (inactive) grasp weld, into ``spec`` (an ``MjSpec`` or a
    :class:`~door_gym.model.spec_update.RecordingSpec` over one)."""
    mech = add_mechanism(spec, mech_params, mech_pos, mech_yaw)
    if walls is not None:
        add_walls(spec, walls, mech_pos, mech_yaw)
    spec.add_equality(
        name=WELD_NAME, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1="hand", name2=mech.handle_body_name, active=False,
    )
    return mech


def build_scene(
    robot_config: RobotConfig,
    mech_params: MechanismParams,
    mech_pos: np.ndarray,
    mech_yaw: float,
    timestep: float = 0.002,
    impratio: float = 10.0,
    walls: WallLayout | None = None,
    cache: "SceneCache | None" = None,
    end_stops: tuple[tuple[float, float], tuple[float, ...]] | None = None,
) -> tuple[mujoco.MjModel, MechanismDescription]:
    """Compile the scene. The robot's base starts at the world origin; the env places it.
    ``walls`` (root frame of the mechanism) are posed like the mechanism. The floor, light and
    robot part of the spec is built once per (robot config, timestep, impratio) and copied
    (:func:`_robot_scene_spec`); the compiled model is the same as building it all anew.

    With ``cache`` (:class:`SceneCache`) a scene of a structure built before updates that
    structure's spec and compiles it into that structure's model object, which is returned again
    (the same values as a new model, bit for bit; its earlier values are gone).

    ``end_stops`` (solref, solimp) replaces :data:`~door_gym.model.end_stops.END_STOP_SOLREF` /
    ``END_STOP_SOLIMP`` on every limited joint of the compiled model (None: those)."""
    mech_pos = np.asarray(mech_pos, dtype=float)
    end_stops = _end_stops_key(end_stops)
    if cache is not None:
        return cache.build(robot_config, mech_params, mech_pos, float(mech_yaw), float(timestep), float(impratio), walls,
                           end_stops)
    spec = _robot_scene_spec(robot_config, float(timestep), float(impratio)).copy()
    spec.modelname = f"door_gym_{mech_params.family}"
    mech = _add_scene_parts(spec, mech_params, mech_pos, float(mech_yaw), walls)
    return _with_end_stops(spec.compile(), end_stops), mech


def _end_stops_key(end_stops) -> tuple | None:
    """None for the builders' own stops (END_STOP_SOLREF / END_STOP_SOLIMP), else (solref, solimp) as float tuples."""
    if end_stops is None:
        return None
    solref, solimp = (tuple(float(v) for v in end_stops[0]), tuple(float(v) for v in end_stops[1]))
    return None if (solref, solimp) == (tuple(END_STOP_SOLREF), tuple(END_STOP_SOLIMP)) else (solref, solimp)


def _with_end_stops(model: mujoco.MjModel, end_stops: tuple | None) -> mujoco.MjModel:
    """``model`` with ``end_stops`` (solref, solimp) on every limited joint (unchanged for None)."""
    if end_stops is not None:
        limited = np.flatnonzero(model.jnt_limited)
        model.jnt_solref[limited] = end_stops[0]
        model.jnt_solimp[limited] = end_stops[1]
    return model


class SceneCache:
    """Scenes by structure (family, handle, mount and walls): each one's spec, the elements the
    builders made in it (:mod:`door_gym.model.spec_update`) and its compiled model, at most
    ``max_structures`` (the oldest dropped).

    :meth:`build` of a structure seen before sets the new values on that spec's elements and
    compiles it into that structure's model (:func:`door_gym.model.compile_into.compile_into`);
    anything else (a new structure, the builders asking for other elements, MuJoCo's library not
    loaded) builds and compiles anew, exactly as :func:`build_scene` without a cache. Either way the
    model's values are what ``build_scene`` gives (tested byte for byte)."""

    def __init__(self, max_structures: int = 16) -> None:
        if max_structures < 1:
            raise ValueError(f"max_structures: must be >= 1, got {max_structures}")
        self.max_structures = int(max_structures)
        self._entries: OrderedDict = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def build(self, robot_config: RobotConfig, mech_params: MechanismParams, mech_pos: np.ndarray, mech_yaw: float,
              timestep: float, impratio: float, walls: WallLayout | None,
              end_stops: tuple | None = None) -> tuple[mujoco.MjModel, MechanismDescription]:
        p = mech_params
        end_stops = _end_stops_key(end_stops)
        key = (robot_config, timestep, impratio, end_stops, p.family, p.handle_type, p.handle_shape, p.mount,
               None if walls is None else (tuple(b.name for b in walls.boxes), tuple(b.name for b in walls.visual)))
        entry = self._entries.get(key)
        if entry is not None:
            spec, elements, model = entry
            try:
                recording = RecordingSpec.updating(spec, elements)
                mech = _add_scene_parts(recording, p, mech_pos, mech_yaw, walls)
                recording.finish()
                if compile_into(spec, model):
                    self._entries.move_to_end(key)
                    return _with_end_stops(model, end_stops), mech
            except StructureChanged:
                pass
        spec = _robot_scene_spec(robot_config, timestep, impratio).copy()
        spec.modelname = f"door_gym_{p.family}"
        recording = RecordingSpec.creating(spec)
        mech = _add_scene_parts(recording, p, mech_pos, mech_yaw, walls)
        model = _with_end_stops(spec.compile(), end_stops)
        self._entries[key] = (spec, recording.elements, model)
        self._entries.move_to_end(key)
        while len(self._entries) > self.max_structures:
            self._entries.popitem(last=False)
        return model, mech

    def __getstate__(self) -> dict:
        return {"max_structures": self.max_structures, "_entries": OrderedDict()}  # specs do not pickle: rebuilt on demand
