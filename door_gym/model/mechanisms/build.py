"""Building a mechanism into an ``mujoco.MjSpec``: its static and moving boxes, joint, handle (a bar
on two posts, or a lever/knob with its latch) and the names the env needs (:class:`MechanismDescription`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from door_gym.model.fastpath import cross3
from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.model.mechanisms.families import FAMILY_SPECS
from door_gym.model.mechanisms.geometry import GAP, KNOB_DEPTH, Box, MechanismLayout, dims
from door_gym.model.mechanisms.layout import mechanism_layout
from door_gym.model.mechanisms.params import MechanismParams

TURN_LIMIT_MARGIN = 1.25  # a lever/knob turns this many latch angles before its stop
HANDLE_FRICTION = (1.0, 0.005, 0.0001)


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


def _box_geom(body, name, box: Box, body_pos, mass, rgba, group=0):
    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                      pos=np.subtract(box.center, body_pos), size=box.half)
    if mass is not None:
        g.mass = mass
    g.rgba = rgba
    g.contype = 1
    g.conaffinity = 1
    g.group = group
    return g


FIXED_RGBA = [0.72, 0.66, 0.58, 1.0]
MOVING_RGBA = [0.85, 0.85, 0.88, 1.0]
HANDLE_RGBA = [0.2, 0.2, 0.22, 1.0]


def add_mechanism(spec: mujoco.MjSpec, params: MechanismParams, pos, yaw: float,
                  prefix: str = "mech/") -> MechanismDescription:
    """Add the mechanism under body ``<prefix>root`` at world ``pos`` (origin on the floor), rotated
    by ``yaw`` about world z.  Returns the names the env needs."""
    if not isinstance(params, MechanismParams):
        raise ValueError(f"params: expected MechanismParams, got {type(params).__name__}")
    pos = np.asarray(pos, dtype=float).reshape(3)
    L = mechanism_layout(params)
    root = spec.worldbody.add_body(name=prefix + "root", pos=pos,
                                   quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    fixed_names = []
    for b in L.fixed:
        nm = prefix + b.name
        _box_geom(root, nm, b, (0.0, 0.0, 0.0), None, FIXED_RGBA)
        fixed_names.append(nm)
    moving_name = prefix + FAMILY_SPECS[params.family].moving_body
    body, moving_names = _add_moving_body(root, moving_name, params, L, prefix)
    joint_name = _add_joint(spec, body, params, L, prefix)
    bp = np.array(L.body_pos)
    extra: dict = {}
    if params.handle_type == "bar":
        bar_name, site_name, c = _add_bar_handle(body, params, L, bp, prefix, moving_names)
    else:
        bar_name, site_name, c, extra = _add_turn_handle(spec, root, body, params, L, bp, prefix, HANDLE_RGBA,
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


def _add_moving_body(root, name: str, params: MechanismParams, L: MechanismLayout, prefix: str):
    """The moving body at ``L.body_pos`` (on the hinge axis) with its plates, the panel mass shared by
    volume. Returns (body, its geom names)."""
    body = root.add_body(name=name, pos=list(L.body_pos))
    bp = np.array(L.body_pos)
    total_vol = sum(b.volume for b in L.moving)
    moving_names = []
    for b in L.moving:
        nm = prefix + params.family + "_" + b.name if b.name != "panel" else prefix + "panel_plate"
        _box_geom(body, nm, b, bp, params.panel_mass * b.volume / total_vol, MOVING_RGBA)
        moving_names.append(nm)
    return body, moving_names


def _add_joint(spec: mujoco.MjSpec, body, params: MechanismParams, L: MechanismLayout, prefix: str) -> str:
    """The mechanism's slide or hinge (range, damping, friction, return spring, end stops); returns its name."""
    jt = mujoco.mjtJoint.mjJNT_SLIDE if L.joint_type == "slide" else mujoco.mjtJoint.mjJNT_HINGE
    joint_name = prefix + "joint"
    jrange = list(params.joint_range)
    if L.joint_type == "hinge" and spec.compiler.degree:   # the spec's angle unit (MJCF default: degrees)
        jrange = [math.degrees(v) for v in jrange]
    body.add_joint(name=joint_name, type=jt, axis=list(L.joint_axis), pos=[0.0, 0.0, 0.0],
                   range=jrange, limited=True, damping=params.damping,
                   frictionloss=params.frictionloss, stiffness=params.spring_stiffness,
                   springref=0.0, ref=0.0, solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP))
    return joint_name


def _add_bar_handle(body, params: MechanismParams, L: MechanismLayout, bp, prefix: str,
                    moving_names: list) -> tuple[str, str, np.ndarray]:
    """The fixed grip bar on two standoff posts (frame: n = face normal, a = bar axis) and the handle
    site at the bar's centre. Returns (bar geom, site, site position in the body frame)."""
    n = np.array(L.normal)
    a = np.array(L.bar_axis)
    zax = cross3(n, a)
    f = np.array(L.face_point) - bp
    r = params.handle_radius
    so = params.handle_standoff
    c = f + n * (so + r)
    q_site = _quat_from_mat([n, a, zax])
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
    g.rgba = HANDLE_RGBA
    g.contype, g.conaffinity = 1, 1
    moving_names.append(bar_name)
    for k, sgn in (("a", -1.0), ("b", 1.0)):
        pc = f + a * (sgn * post_off) + n * ((so + r) / 2)
        nm = prefix + f"handle_post_{k}"
        gp = body.add_geom(name=nm, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pc, quat=q_site,
                           size=[(so + r) / 2, rp, rp])
        gp.mass = params.handle_mass * vol_post / vol_tot
        gp.rgba = HANDLE_RGBA
        gp.friction = list(HANDLE_FRICTION)
        gp.contype, gp.conaffinity = 1, 1
        moving_names.append(nm)
    site_name = prefix + "handle"
    body.add_site(name=site_name, pos=c, quat=q_site, size=[0.01, 0.01, 0.01], rgba=[1, 0, 0, 1])
    return bar_name, site_name, c


def _geom(body, name, gtype, pos, quat, size, mass, rgba, names: list, friction=HANDLE_FRICTION):
    g = body.add_geom(name=name, type=gtype, pos=list(pos), quat=list(quat), size=list(size))
    g.mass = mass
    g.rgba = rgba
    g.friction = list(friction)
    g.contype, g.conaffinity = 1, 1
    names.append(name)
    return g


def _add_turn_handle(spec, root, panel, params: MechanismParams, L: MechanismLayout, bp, prefix: str, rgba,
                     moving_names: list, fixed_names: list) -> tuple[str, str, np.ndarray, dict]:
    """A lever or knob on its own spring-returned hinge about the face normal, driving a latch bolt.

    The bolt (a slide joint in the panel, at the free edge, at the handle's height) reaches
    ``latch_throw`` past the panel's free edge, just behind a strike plate on the fixed structure:
    while it is out, the panel can open only by the 2 mm play before bolt and strike touch (a real
    contact). A joint equality couples it to the handle: bolt = -throw * theta / latch_angle (lever,
    turns one way) or -throw * (theta / latch_angle)^2 (knob, either way), so the bolt clears the
    strike once the handle is turned past ``latch_angle``. Returns (grip geom, site, site position,
    description fields), with the site's position in the panel body's frame (closed)."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(params)
    n = np.array(L.normal)
    f = np.array(L.face_point) - bp
    r, so, kind = params.handle_radius, params.handle_standoff, params.handle_type
    cyl, capsule = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE
    q_n = _quat_from_mat([np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), n])  # local z along n
    centre = f + n * clear                      # the grip sits in the hinge plane, as a bar's axis
    hb = panel.add_body(name=prefix + "handle_" + kind, pos=list(centre))
    turn_max = TURN_LIMIT_MARGIN * params.latch_angle
    grip = prefix + "handle_bar"
    if kind == "lever":
        g = np.array([0.0, sgn, 0.0])           # from the pivot toward the hinge edge
        axis = cross3(g, (0.0, 0.0, -1.0))    # positive turn moves the grip down
        lever_len = params.handle_length
        _geom(hb, prefix + "handle_spindle", cyl, -n * clear / 2, q_n, [1.3 * r, clear / 2, 0.0],
              0.3 * params.handle_mass, rgba, moving_names)
        q_g = _quat_from_mat([n, cross3(g, n), g])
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
    hb.add_site(name=site_name, pos=list(site_pos), quat=list(_quat_from_mat([n, bar_axis, cross3(n, bar_axis)])),
                size=[0.01, 0.01, 0.01], rgba=[1, 0, 0, 1])

    catch = _add_latch(spec, root, panel, params, bp, prefix, handle_joint, poly, moving_names, fixed_names)
    return grip, site_name, centre + site_pos, dict(handle_joint_name=handle_joint, bolt_joint_name=prefix + "latch_joint",
                                                    latch_catch_opening=float(catch))


def _add_latch(spec, root, panel, params: MechanismParams, bp, prefix: str, handle_joint: str, poly: list,
               moving_names: list, fixed_names: list) -> float:
    """The latch bolt (a slide in the panel at its free edge, at the handle's height), its coupling to
    the handle's hinge (``poly``: the joint equality's polynomial) and the strike plate on the fixed
    structure. Returns the panel angle [rad] below which an extended bolt still meets the strike."""
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(params)
    box = mujoco.mjtGeom.mjGEOM_BOX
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
    strike = Box("latch_strike", (x0, min(s_l * (w / 2 + GAP), s_l * (w / 2 + throw + 0.01)), vert - 0.02),
                 (x0 + 0.008, max(s_l * (w / 2 + GAP), s_l * (w / 2 + throw + 0.01)), vert + 0.02))
    _box_geom(root, prefix + strike.name, strike, (0.0, 0.0, 0.0), None, [0.75, 0.7, 0.3, 1.0])
    fixed_names.append(prefix + strike.name)
    return (GAP + 0.008 + 0.25 * t) / max(w, 1e-6)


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
