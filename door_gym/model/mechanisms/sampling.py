"""Sampling mechanism instances: a family's parameters from its randomization ranges
(:func:`sample_params`) and the turned handles (:func:`sample_turn_handle`)."""
from __future__ import annotations

import dataclasses

import numpy as np

from door_gym.model.mechanisms.families import FAMILIES, FAMILY_SPECS, RANDOMIZATION, TURN_HANDLE_FAMILIES, RandomizationRanges
from door_gym.model.mechanisms.layout import face_z_extent
from door_gym.model.mechanisms.params import MechanismParams, nominal_params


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
    bottom0 = panel_bottom(nom)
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
    kw["handle_position"] = _handle_on_face(kw, spec.top_face, lat, hfrac)
    return MechanismParams(**kw)


def _handle_on_face(kw: dict, top_face: bool, lat: float, hfrac: float) -> tuple[float, float]:
    """The handle position (lateral, vertical) [m] of the sampled fields ``kw``: the lateral offset
    ``lat`` and the height ``hfrac`` (a fraction of the panel's height; the lid: of its depth),
    clamped so that the bar lies on the face with a 10 mm margin."""
    panel, hrad, hlen = kw["panel_size"], kw["handle_radius"], kw["handle_length"]
    # vertical position needs the panel bottom, which depends on the layout of the sampled sizes
    bottom = panel_bottom_of(kw)
    vert = hfrac * panel[2] + (0.0 if top_face else bottom)
    # clamp the bar onto the panel face (10 mm margin)
    half_w = hrad + 0.01
    half_l = hlen / 2 + 0.01
    lat_half, vert_half = (half_w, half_l) if kw["handle_vertical"] else (half_l, half_w)
    if top_face:  # bar along x: lateral extent is the bar's thickness
        lat_half, vert_half = (half_w, half_l) if not kw["handle_vertical"] else (half_l, half_w)
    lat = float(np.clip(lat, lat_half, panel[1] - lat_half))
    # The lid's bar may sit right over its front edge (a lip handle), so the hand clears the box.
    lo_v = 0.0 if top_face else bottom + vert_half
    hi_v = (0.0 if top_face else bottom) + panel[2] - vert_half
    vert = float(np.clip(vert, lo_v, hi_v))
    return lat, vert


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
    _, z_hi = face_z_extent(params)
    reach = vals.get("handle_length", 0.0) if handle_type == "lever" else vals["handle_radius"]
    vert = min(params.handle_position[1], z_hi - vals["handle_radius"] - 0.03)
    vert = max(vert, panel_bottom(params) + reach + 0.03)
    return params.replace(handle_type=handle_type, handle_position=(lat, vert), **vals)


def panel_bottom_of(kw: dict) -> float:
    """Height of the moving panel's bottom edge (lid: its top surface is irrelevant here)."""
    return FAMILY_SPECS[kw["family"]].panel_bottom(kw)


def panel_bottom(p: MechanismParams) -> float:
    return panel_bottom_of({f.name: getattr(p, f.name) for f in dataclasses.fields(p)})  # shallow: asdict deep-copies
