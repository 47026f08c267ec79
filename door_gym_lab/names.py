"""Names and orders of the evaluation's tables: families (m1..m6), controllers, policy phases, metrics,
timing fields. Shared by the runner, the aggregation, the study and the plots."""

from __future__ import annotations

from door_gym.model.mechanisms import FAMILY_SPECS, REPORT_ORDER, THESIS_FAMILIES  # noqa: F401  (re-exported)

#: Family order of the tables: ``FamilySpec.symbol`` (m1..m5 the thesis's, sec. 7.1, in its order
#: (``THESIS_FAMILIES``), then m6 the cabinet door), i.e. ``door_gym.model.mechanisms.REPORT_ORDER``.
FAMILY_ORDER: tuple[str, ...] = REPORT_ORDER
FAMILY_SYMBOL = {fam: FAMILY_SPECS[fam].symbol for fam in FAMILY_ORDER}
CONTROLLERS: tuple[str, ...] = ("c1", "c2", "c3", "c4")
CONTROLLER_NAMES = {"c1": "fixed base", "c2": "LCQP", "c3": "QCCO", "c4": "SOCP", "oracle": "privileged oracle"}
PHASE_CODES = {"probing": 0, "startup": 1, "regular": 2, "done": 3, "recovery": 4, "safe_stop": 5, "unlatch": 6}
"""Per-iteration ``phase`` series codes; -1 = unknown (policies without diagnostics)."""
ONLINE_PHASES = (1, 2, -1)
"""Iterations that enter the metrics: the online loop (startup + regular), or all of them for
policies that report no phase. Probing (Algorithm 1), v2 recovery probing, safe stops and "done"
iterations are excluded."""

#: Per-run metric keys (record fields) and their labels in the tables.
METRICS: tuple[tuple[str, str], ...] = (
    ("rmse_init", "RMSE_init"),
    ("dot_avr", "<n_true, n_est>^avr"),
    ("mu_avr", "mu^avr"),
    ("mu_end", "mu^end"),
    ("t_total", "T_total^avr [s]"),
    ("dt_avr", "Delta t^avr [s]"),
)
METRIC_FORMAT = {"rmse_init": "{:.4f}", "dot_avr": "{:.4f}", "mu_avr": "{:.4f}", "mu_end": "{:.4f}",
                 "t_total": "{:.4f}", "dt_avr": "{:.6f}", "success_rate": "{:.2f}", "mean_opening": "{:.3f}",
                 "expected_n_fail": "{:.4f}"}
#: Record fields that hold wall-clock measurements (differ between otherwise identical runs).
TIMING_FIELDS: tuple[str, ...] = ("t_total", "dt_avr", "wall_s", "reset_wall_s")
TIMING_SERIES: tuple[str, ...] = ("dt_plan", "dt_wall")
