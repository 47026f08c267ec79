"""Fixed speed rules as runner policies (``PolicySpec(kind="factory")``), bound to the scored env."""

from __future__ import annotations

from door_gym_lab.train_residual.speed_rules import ConstantSpeed

#: Factory of the constant rules for ``door_gym_lab.specs.PolicySpec`` (``factory_kwargs={"factor": k}``).
CONSTANT_SPEED_FACTORY = "experiments.residual_timed.rules:constant_speed"


class ConstantSpeedClassical:
    """The classical default (controller c2) x a constant speed factor, its base policy bound to
    each episode's env (``wrap_env``): ``door_gym_lab.train_residual.speed_rules.ConstantSpeed``."""

    def __init__(self, factor: float, controller: str = "c2") -> None:
        ConstantSpeed(None, factor)  # the value check
        self.factor, self.controller = float(factor), controller
        self.rule = None

    def wrap_env(self, env):
        from policies.classical import ClassicalPolicy

        self.rule = ConstantSpeed(ClassicalPolicy.for_env(env, controller=self.controller), self.factor)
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


def constant_speed(factor: float = 1.0, controller: str = "c2") -> ConstantSpeedClassical:
    return ConstantSpeedClassical(factor, controller)


#: Factory of the braked rules (``factory_kwargs={"factor": k, "f_stop": N, "width": N, "lead": x}``).
BRAKED_SPEED_FACTORY = "experiments.residual_timed.rules:braked_speed"


class BrakedSpeedClassical(ConstantSpeedClassical):
    """The classical default (c2) inside the hand-written force brake
    (``door_gym_lab.train_residual.speed_rules.ForceBrake``: k_b = clip((f_stop - F_pred) / width, 0, 1)
    from the measured wrist force), times a constant factor: the env gets clip(factor x k_b x action)."""

    def __init__(self, factor: float, f_stop: float, width: float, lead: float = 0.0, controller: str = "c2") -> None:
        from door_gym_lab.train_residual.speed_rules import ForceBrake

        super().__init__(factor, controller)
        ForceBrake.parse_rule((f_stop, width, lead))  # the value checks
        self.brake = (float(f_stop), float(width), float(lead))

    def wrap_env(self, env):
        from door_gym_lab.train_residual.speed_rules import ForceBrake
        from policies.classical import ClassicalPolicy

        self.rule = ConstantSpeed(ForceBrake(ClassicalPolicy.for_env(env, controller=self.controller), *self.brake), self.factor)
        return env


def braked_speed(factor: float, f_stop: float, width: float, lead: float = 0.0) -> BrakedSpeedClassical:
    return BrakedSpeedClassical(factor, f_stop, width, lead)
