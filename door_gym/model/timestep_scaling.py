"""Contact settings that behave at a coarser physics timestep as v2's do at 2 ms.

MuJoCo's soft constraints take a time constant ``tc`` (``solref[0]``) and clamp it to at least twice
the timestep (``refsafe``). v2's pads and end stops sit exactly at that bound at 2 ms (``tc`` = 4 ms),
so at a timestep ``h`` > 2 ms MuJoCo would use ``tc`` = 2 ``h`` and every contact would be softer:
a stop yields (tc / 4 ms)^2 as far, a pad squeezes as far, a grasp creeps as fast in proportion to
``tc``. :func:`contact_settings` keeps what the contacts do by scaling the parameters that MuJoCo
lets us keep, each rule from MuJoCo's constraint model (``b = 2 / (d_max tc)`` and
``k = d / (d_max tc dampratio)^2``, the steady penetration of a push ``(1 - d) / d * a / k``):

| contact | v2 at 2 ms | at ``h`` (``tc`` = max(4 ms, 2 ``h``), s = tc / 4 ms) | kept |
|---|---|---|---|
| finger pads (``RobotConfig.pad_solref``) | (4 ms, 3) | (tc, 3 / s) | the pads' stiffness k (the grip's squeeze) |
| friction (``SimConfig.impratio``) | 10 | 10 s | the creep of a loaded grasp, ``(1 - d) / (d b impratio)`` |
| end stops (``SimConfig.end_stop_solref``) | (4 ms, 1) | (tc, 1) | critical damping |
| end stops (``SimConfig.end_stop_solimp``) | (0.99, 0.999, 1 mm, 0.5, 2) | 1 - d0 and 1 - d_width divided by s^2 | the stop's steady penetration under a push |

At ``h`` <= 2 ms every value is v2's. ``benchmarks.fidelity`` measures what the rules keep (the
classical policy's outcomes and forces, the grasp's slip force and hold, the stops' penetration).
"""

from __future__ import annotations

from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF

#: The timestep [s] the contact parameters were tuned at (v2).
REFERENCE_TIMESTEP = 0.002
#: v2's pad solref (time constant [s], damping ratio) and impratio (``RobotConfig``, ``SimConfig``).
REFERENCE_PAD_SOLREF = (0.004, 3.0)
REFERENCE_IMPRATIO = 10.0


def contact_settings(timestep: float) -> dict[str, object]:
    """The ``gym.make`` overrides (``timestep``, ``impratio``, ``pad_solref``, ``end_stop_solref``,
    ``end_stop_solimp``) that keep v2's contact behaviour at ``timestep`` [s] (see the module docstring)."""
    h = float(timestep)
    if not 0 < h <= 0.005:
        raise ValueError(f"timestep must be in (0, 0.005] s, got {timestep!r}")
    tc = max(REFERENCE_PAD_SOLREF[0], 2.0 * h)
    s = tc / REFERENCE_PAD_SOLREF[0]
    d0, dwidth, width, mid, power = END_STOP_SOLIMP
    return {
        "timestep": h,
        "impratio": REFERENCE_IMPRATIO * s,
        "pad_solref": (tc, REFERENCE_PAD_SOLREF[1] / s),
        "end_stop_solref": (max(END_STOP_SOLREF[0], 2.0 * h), END_STOP_SOLREF[1]),
        "end_stop_solimp": (1.0 - (1.0 - d0) / s ** 2, 1.0 - (1.0 - dwidth) / s ** 2, width, mid, power),
    }
