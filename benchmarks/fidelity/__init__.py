"""The physics fidelity battery: does a coarser timestep keep what the 2 ms env does?

``python -m benchmarks.fidelity [--candidates ref,scaled-4.17,...] [--episodes 50] [--out DIR] [--report FILE]``
(``benchmarks.fidelity.cli``; the parts in ``battery``, the report in ``report``)

Every candidate is a set of ``gym.make`` overrides of the v2 ids (:data:`CANDIDATES`): ``ref`` is v2
itself (2 ms); ``clamped-H`` only sets the timestep to H ms (MuJoCo then clamps every contact time
constant below 2 H, so the pads and end stops get softer); ``scaled-1`` is v2's contacts at 1 ms (a
finer step, no clamp: the control that shows how far chaos alone moves each statistic, since two
different integrations of the same physics diverge episode by episode); ``scaled-H`` also applies
:func:`door_gym.model.timestep_scaling.contact_settings` (the pads, the friction and the stops
rescaled to keep v2's stiffness, creep and penetration). For each candidate, on the same seeds:

* **policy**: the classical default (c2) on the ``standard``, ``variants`` and ``hard`` suites' test
  seeds (``door_gym_lab.bench.suites``, the v2 ids); per id the success (Wilson 95 %), the medians of
  the peak wrist force, the time to open and the peak handle speed. Pass: success within 2 points of
  ``ref`` and every median within 10 % on every id. The episodes are paired (same seed), so the
  episodes that flip outcome are counted too.
* **grasp** (``grasp_ramp``, ``grasp_hold``): a force pulling the handle out of the fingers along the
  bar and across it (along the approach axis), applied as equal and opposite forces on the handle
  and the hand at the TCP (the wrist and the arm carry nothing), ramped at 20 N/s with the
  mechanism held: the force at which the handle has moved 2 mm in the grasp (pass: within 5 % of
  ``ref``); then held at the force limit (100 N) for 5 s: the slip (pass: under 10 % of the env's
  ``max_slip``).
* **end stops** (``stop_penetration``): every family's joint pushed into its closed and open stop
  with the force limit at the handle (ramped over 0.5 s, held 1 s): the penetration at the handle
  (pass: under 1 mm, and within 25 % or 0.02 mm of ``ref``).
* **learning**: uniform random actions in both action modes (episode lengths and outcomes, 20
  episodes per family and mode), the reward order (classical > idle > slam, ``door_gym_lab.reward_order``),
  and the ``Drawer-v2`` PPO agent of ``experiments/learnability/`` on its 50 test seeds.
* **robustness** (``--fuzz-steps``): uniform random actions on random ids of the six families, both
  modes, resets with random seeds: MuJoCo warnings, non-finite values, observations outside the
  space; and determinism (two runs of the same seeds give the same bytes).

Results are written per candidate and part (``DIR/<candidate>/<part>.json``); a part that exists is
read, not run again (``--force`` reruns), so a stopped battery resumes. The report
(``docs/fidelity.md``) and its figure are generated from those files.
"""
