"""Fixed speed rules as runner policies (``PolicySpec(kind="factory")``), bound to the scored env.

A rule is the residual's base policy of a training configuration with ``env.base_speed`` (and
``env.base_brake``) set, built by the same ``door_gym_lab.train_residual.make_base_policy``: so
the rule scored here is exactly the zero action of an agent trained on it.
"""

from __future__ import annotations

#: Factory of the constant rules for ``door_gym_lab.specs.PolicySpec`` (``factory_kwargs={"factor": k}``).
CONSTANT_SPEED_FACTORY = "experiments.residual_timed.rules:constant_speed"
#: Factory of the braked rules (``factory_kwargs={"factor": k, "f_stop": N, "width": N, "lead": x}``).
BRAKED_SPEED_FACTORY = "experiments.residual_timed.rules:braked_speed"


class SpeedRuleClassical:
    """The classical default (controller c2) times a constant speed factor
    (``speed_rules.ConstantSpeed``), inside the hand-written force brake (``speed_rules.ForceBrake``:
    k_b = clip((f_stop - F_pred) / width, 0, 1) of the measured wrist force) when ``brake`` is given:
    the env gets clip(factor x k_b x action). Its base policy is bound to each episode's env (``wrap_env``)."""

    def __init__(self, factor: float, brake: tuple = (), controller: str = "c2") -> None:
        from door_gym_lab.train_residual.config import TrainConfig

        # the values checked by the training configuration's own rules (ValueError naming the field)
        self.config = TrainConfig().updated({"env.base_speed": factor, "env.base_brake": tuple(brake),
                                             "env.base_controller": controller})
        self.factor, self.brake = self.config.env.base_speed, self.config.env.base_brake
        self.rule = None

    def wrap_env(self, env):
        from door_gym_lab.train_residual.envs import make_base_policy
        from door_gym_lab.train_residual.speed_rules import ConstantSpeed

        rule = make_base_policy(self.config, env)
        # k = 1 without a brake is the classical policy itself: keep the ConstantSpeed layer (clip(1 x a)) for one code path
        self.rule = rule if isinstance(rule, ConstantSpeed) else ConstantSpeed(rule, self.factor)
        return env

    def reset(self) -> None:
        self.rule.reset()

    def set_wall_map(self, wall_map, env_index: int = 0) -> None:
        self.rule.set_wall_map(wall_map, env_index)

    @property
    def diagnostics(self):
        return None if self.rule is None else self.rule.diagnostics

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.rule.predict(obs, state, episode_start, deterministic)


def constant_speed(factor: float = 1.0, controller: str = "c2") -> SpeedRuleClassical:
    return SpeedRuleClassical(factor, (), controller)


def braked_speed(factor: float, f_stop: float, width: float, lead: float = 0.0) -> SpeedRuleClassical:
    return SpeedRuleClassical(factor, (f_stop, width, lead))
