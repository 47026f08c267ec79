"""door_gym as a benchmark (issue 24): task suites with fixed test seeds (:mod:`.suites`), one command
for any policy (:mod:`.policy_specs`, :mod:`.run`: ``door-gym-bench``) and a versioned score card
(:mod:`.scorecard`)."""
