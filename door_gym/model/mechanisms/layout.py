"""The checked layout of one mechanism: its family's geometry (``FamilySpec.layout``) and the checks
that the handle lies on its face."""
from __future__ import annotations

from door_gym.model.mechanisms.families import FAMILY_SPECS
from door_gym.model.mechanisms.geometry import KNOB_DEPTH, MechanismFields, MechanismLayout, dims, require


def mechanism_layout(p: MechanismFields) -> MechanismLayout:
    """The family's geometry (``FamilySpec.layout``), then the checks that the bar lies on its face."""
    L = MechanismLayout()
    t, w, h, D, W, H, lat, vert, sgn, clear = dims(p)
    face_z = FAMILY_SPECS[p.family].layout(p, L)

    if face_z is not None and p.handle_type != "bar":
        L.normal = (1.0, 0.0, 0.0)
        L.bar_axis = (0.0, 1.0, 0.0)
        lat_needed = (p.handle_length + p.handle_radius) if p.handle_type == "lever" else p.handle_radius
        require(lat_needed - 1e-9 <= lat <= w - 0.03 + 1e-9, "handle_position",
                f"lateral {lat:.3f} puts the {p.handle_type} off the panel (width {w:.3f})")
        reach = p.handle_length if p.handle_type == "lever" else p.handle_radius
        require(face_z[0] + reach + 0.02 <= vert <= face_z[1] - p.handle_radius - 0.02, "handle_position",
                f"height {vert:.3f} puts the {p.handle_type} off the panel (z {face_z[0]:.3f}..{face_z[1]:.3f})")
        if p.handle_type == "knob":
            require(p.handle_standoff + p.handle_radius > KNOB_DEPTH / 2 + 0.01, "handle_standoff",
                    "the knob's neck is too short")
    elif face_z is not None:
        L.normal = (1.0, 0.0, 0.0)
        L.bar_axis = (0.0, 0.0, 1.0) if p.handle_vertical else (0.0, 1.0, 0.0)
        # the bar (with its thickness) must lie on the face
        along_y = not p.handle_vertical
        ext_lat = p.handle_length / 2 if along_y else p.handle_radius
        ext_v = p.handle_radius if along_y else p.handle_length / 2
        require(ext_lat - 1e-9 <= lat <= w - ext_lat + 1e-9, "handle_position",
                f"lateral {lat:.3f} puts the bar off the panel (width {w:.3f})")
        require(face_z[0] + ext_v - 1e-9 <= vert <= face_z[1] - ext_v + 1e-9, "handle_position",
                f"height {vert:.3f} puts the bar off the panel (z {face_z[0]:.3f}..{face_z[1]:.3f})")
    else:
        along_x = not p.handle_vertical
        ext_lat = p.handle_radius if along_x else p.handle_length / 2
        ext_d = p.handle_length / 2 if along_x else p.handle_radius
        require(ext_lat - 1e-9 <= lat <= w - ext_lat + 1e-9, "handle_position",
                f"lateral {lat:.3f} puts the bar off the lid (width {w:.3f})")
        # The bar may sit over the lid's front edge (vert >= 0, a lip handle), not beyond it.
        require(-1e-9 <= vert <= h - ext_d + 1e-9, "handle_position",
                f"depth {vert:.3f} puts the bar off the lid (depth {h:.3f})")
    return L


def face_z_extent(p: MechanismFields) -> tuple[float, float] | None:
    """(bottom, top) height of the face that carries the handle; None for a top face (the lid)."""
    L = MechanismLayout()
    face_z = FAMILY_SPECS[p.family].layout(p, L)
    return face_z
