"""Joint end stops as stiff as real ones: one ``solref``/``solimp`` pair for every joint limit.

MuJoCo's default limit softness (solref (0.02, 1), solimp (0.9, 0.95, 0.001)) makes a stop yield in
proportion to the force divided by the moving mass: the nominal sliding lid (30 g) sank 67 mm into
its closed stop under a 100 N push, the sliding door 1.7 mm. Real stops (a metal or hard-plastic
end stop, a door frame) yield well under a millimetre. A steady push F into a soft limit settles at
a penetration r = (1 - d)/d * (F/m) * (d_width tau)^2 (MuJoCo's constraint model at zero velocity,
d the impedance, tau the solref time constant), so the stop is made stiff by the shortest time
constant MuJoCo allows at a 2 ms timestep (tau = 2 dt, critical damping) and an impedance of
0.99-0.999 (the v2 values below, the defaults of ``SimConfig.end_stop_solref``/``end_stop_solimp``;
at a coarser timestep ``door_gym.model.timestep_scaling`` rescales them to the same penetration). Measured with a 100 N push along the motion at the handle (``tests/door_gym/test_mechanisms.py``):
lid 0.39 mm, every other family <= 0.03 mm.
"""

#: solref of every joint limit at 2 ms: (time constant [s] = 2 x the 2 ms timestep, damping ratio).
END_STOP_SOLREF: tuple[float, float] = (0.004, 1.0)
#: solimp of every joint limit: (d0, d_width, width [m], midpoint, power).
END_STOP_SOLIMP: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2.0)
