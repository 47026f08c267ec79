"""The classical policy's previous releases, as ``ClassicalPolicyConfig`` values, for paired
comparisons with the current default (``ClassicalPolicyConfig()``, v2.4). See README.md for what
each release differs in and where the comparison numbers are."""

from __future__ import annotations

from dataclasses import replace

from policies.config import ClassicalPolicyConfig


def v2_3() -> ClassicalPolicyConfig:
    """The default of policy v2.3, for paired comparisons with v2.4: the probes' early stop at a
    fixed ``probe_force`` (50 N) whatever the env's force limit (``probe_force_fraction`` None)."""
    base = ClassicalPolicyConfig()
    return replace(base, recovery=replace(base.recovery, probe_force_fraction=None))


def v2_2() -> ClassicalPolicyConfig:
    """The default of policy v2.2, for paired comparisons with v2.3: v2.3's preset (:func:`v2_3`)
    without the Nyquist notch and the rotation ratio, piqp for c2's LCQP and for the joint QP,
    clarabel for c4's SOCP."""
    base = v2_3()
    return replace(base, force=replace(base.force, nyquist_notch=False),
                   mechanism_type=replace(base.mechanism_type, rotation_ratio=None),
                   joint_qp=replace(base.joint_qp, solver="piqp"),
                   splitter=replace(base.splitter, lcqp_backend="piqp", socp_backend="clarabel"))
