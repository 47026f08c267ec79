"""The training configuration: three frozen sections with one set of defaults.

:class:`TrainConfig` is ``env`` (:class:`EnvSection`: the task and how the agent sees it, i.e. the
wrappers), ``algorithm`` (:class:`AlgorithmSection`: SAC/TD3/PPO and the residual tricks) and
``run`` (:class:`RunSection`: budget, seeds, evaluation, checkpoints, devices). A field is named
``section.name`` (``algorithm.batch_size``); every bare name is unique, so ``batch_size`` names the
same field. On disk (``config.json``, ``--config FILE``) a configuration is the JSON of
:meth:`TrainConfig.to_dict`: ``{"env": {...}, "algorithm": {...}, "run": {...}}``, any field left
out keeps its default. The flat layout of a ``config.json`` written before the sections
(``{"env_id": ..., "batch_size": ..., ...}``) loads too (:meth:`TrainConfig.from_dict`), so saved
agents keep loading. Unknown names and bad values raise ``ValueError`` naming the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from door_gym.wrappers import RESIDUAL_MODES, check_decision_steps, check_speed_range

#: The algorithms (``algorithm.algo``); :data:`door_gym_lab.train_residual.algorithms.ALGOS` maps them to classes.
ALGO_NAMES: tuple[str, ...] = ("sac", "td3", "ppo")


def _f(default: Any, doc: str = "", factory: Any = None):
    """A field with its documentation in ``metadata["doc"]`` (``--help`` lists it)."""
    if factory is not None:
        return field(default_factory=factory, metadata={"doc": doc})
    return field(default=default, metadata={"doc": doc})


def _check_int(prefix: str, obj: Any, name: str, minimum: int) -> None:
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ValueError(f"{prefix}.{name} must be an int >= {minimum}, got {v!r}")


def _check_number(prefix: str, obj: Any, name: str, positive: bool) -> None:
    v = getattr(obj, name)
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if positive else v >= 0)
    if not ok:
        raise ValueError(f"{prefix}.{name} must be a finite number {'> 0' if positive else '>= 0'}, got {v!r}")


def _floats_as_float(obj: Any) -> None:
    """JSON gives ``1`` for ``1.0``: store the ints of float fields as floats (as the old CLI's
    ``type=float`` flags did)."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if str(f.type).startswith("float") and isinstance(v, int) and not isinstance(v, bool):
            object.__setattr__(obj, f.name, float(v))


@dataclass(frozen=True)
class EnvSection:
    """The task and how the agent sees it: env id and ``gym.make`` overrides, residual or from
    scratch, the residual's mode and scale, observation entries and scaling, reward shaping."""

    env_id: str = _f("door_gym/HardAnyMechanism-v1", "gymnasium id")
    env_kwargs: dict = _f(None, "gym.make overrides, e.g. {\"max_force\": 60}", factory=dict)
    residual: bool = _f(True, "True: learn a correction on the base policy; False: RL from scratch")
    scale: float = _f(0.05, "residual scale: env action = clip(base + scale * agent) (residual_mode additive), "
                            "or the fraction of speed_range the agent reaches (speed, in (0, 1])")
    residual_mode: str = _f("additive", "additive (a correction of the 10 action entries) or speed (one value: a "
                                        "speed factor on the whole base action, door_gym.wrappers.speed_factor)")
    speed_range: tuple = _f((0.0, 1.25), "(slowest, fastest) speed factor of the speed mode")
    include_prev_wrench: bool = _f(False, "observe the previous step's wrench too (the force's rate of change)")
    decision_steps: int = _f(1, "residual runs: control steps per agent decision (the agent's action is held over "
                                "them, the base policy runs every step); with d > 1 every step count of the config "
                                "(run.steps, algorithm.learning_starts, run.eval_freq, run.checkpoint_freq, "
                                "env.scale_ramp) counts agent decisions")
    base_brake: tuple = _f((), "(f_stop [N], width [N], lead[, k_min]) of a hand-written force brake around the base "
                               "policy (door_gym_lab.train_residual.speed_rules.ForceBrake): the residual's zero "
                               "action is then the braked pipeline; () off")
    base_speed: float = _f(1.0, "a constant speed factor k >= 0 on the base policy (door_gym_lab.train_residual."
                                "speed_rules.ConstantSpeed): the residual's zero action is then the base policy x k "
                                "(e.g. the best constant rule of a grid search); with base_brake, k times the braked "
                                "base policy; 1: the base policy itself")
    residual_penalty: float = _f(0.0, "reward - residual_penalty * mean(agent_action^2) (residual runs only)")
    peak_force_penalty: float = _f(0.0, "reward shaping (both agents): - w per new peak force above half the env's "
                                        "limit, w in total at the limit (door_gym.wrappers.PeakForcePenalty; 0: off)")
    timeout_penalty: float = _f(0.0, "reward shaping (both agents): - this on a step where the episode times out "
                                     "without success (door_gym.wrappers.TimeoutPenalty; 0: off)")
    include_base_action: bool = _f(True, "observe the base action")
    include_direction: bool = _f(True, "observe the base policy's direction estimate")
    obs_scale: Any = _f("default", "\"default\" (fixed per-key scales), null (raw) or a mapping key -> scale")
    base_controller: str = _f("c2", "ClassicalPolicy controller of the base policy")
    scale_ramp: int = _f(0, "residual-scale curriculum [env steps]: the scale grows linearly from 0 to scale over "
                            "this many env steps from the end of the critic warm-up (0: the full scale from the "
                            "start); only evaluations at the full scale can become best_model.zip")

    def __post_init__(self) -> None:
        p = "TrainConfig.env"
        _floats_as_float(self)
        if not isinstance(self.env_kwargs, Mapping):
            raise ValueError(f"{p}.env_kwargs must be a dict, got {type(self.env_kwargs).__name__}")
        _check_int(p, self, "scale_ramp", 0)
        if self.scale_ramp and not self.residual:
            raise ValueError(f"{p}.scale_ramp needs residual=True (a from-scratch agent has no residual scale)")
        _check_number(p, self, "timeout_penalty", positive=False)
        _check_number(p, self, "scale", positive=True)
        if self.residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"{p}.residual_mode must be one of {RESIDUAL_MODES}, got {self.residual_mode!r}")
        if self.residual_mode == "speed" and self.scale > 1.0:
            raise ValueError(f"{p}.scale must be in (0, 1] with residual_mode 'speed', got {self.scale!r}")
        try:
            object.__setattr__(self, "speed_range", check_speed_range(self.speed_range))
            object.__setattr__(self, "decision_steps", check_decision_steps(self.decision_steps))
        except ValueError as exc:
            raise ValueError(f"{p}.{exc}") from None
        if self.decision_steps > 1 and not self.residual:
            raise ValueError(f"{p}.decision_steps needs residual=True (it holds the residual's action)")
        object.__setattr__(self, "base_brake", self._checked_brake())
        _check_number(p, self, "base_speed", positive=False)
        if self.base_speed != 1.0 and not self.residual:
            raise ValueError(f"{p}.base_speed needs residual=True (it scales the residual's base policy)")

    def _checked_brake(self) -> tuple:
        if not self.base_brake:
            return ()
        from door_gym_lab.train_residual.speed_rules import ForceBrake

        if not self.residual:
            raise ValueError("TrainConfig.env.base_brake needs residual=True (it wraps the residual's base policy)")
        try:
            return ForceBrake.parse_rule(self.base_brake)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"TrainConfig.env.base_brake: {exc}") from None


@dataclass(frozen=True)
class AlgorithmSection:
    """The algorithm (SAC, TD3 or PPO), its hyper-parameters and the residual tricks (zero-initialised
    actor, critic warm-up, policy warm-up). ``None`` fields take defaults that depend on
    ``env.residual`` (:meth:`TrainConfig.resolved`)."""

    algo: str = _f("sac", "sac, td3 or ppo")
    net_arch: tuple = _f((256, 256), "hidden layer sizes (actor and critic)")
    learning_rate: float = _f(3e-4, "learning rate (actor and critic)")
    gamma: float = _f(0.99, "discount per agent step")
    batch_size: int = _f(256, "SAC/TD3 batch size")
    buffer_size: int = _f(300_000, "SAC/TD3 replay buffer size")
    learning_starts: int | None = _f(None, "SAC/TD3: env steps before learning; null: 1000")
    train_freq: int = _f(1, "SAC/TD3: train every N env steps (per env)")
    gradient_steps: int = _f(1, "SAC/TD3: gradient steps per training")
    tau: float = _f(0.005, "SAC/TD3 target network update rate")
    ent_coef: Any = _f("auto_0.1", "SAC entropy coefficient ('auto_<init>' or a number)")
    target_entropy: Any = _f("auto", "SAC target entropy ('auto' or a number)")
    zero_init: bool | None = _f(None, "zero residual head at start (SAC/TD3 actor.mu, PPO action_net); "
                                      "null: on for residual runs, off from scratch")
    init_std: float | None = _f(0.1, "initial policy std with zero_init (SAC, PPO)")
    critic_warmup: int | None = _f(None, "critic-only gradient steps (PPO: epochs) first; null: 5000 residual, "
                                         "0 from scratch")
    policy_warmup: bool | None = _f(None, "SAC/TD3: collect with the policy (not uniform noise) before "
                                          "learning_starts; null: on for residual runs")
    n_steps: int = _f(1024, "PPO rollout length per env")
    n_epochs: int = _f(10, "PPO epochs per rollout")
    ppo_batch_size: int = _f(64, "PPO minibatch size")
    action_noise: float = _f(0.1, "TD3 Gaussian exploration noise std")
    critic_layer_norm: bool = _f(False, "SAC/TD3: a LayerNorm after every hidden layer of the critic "
                                        "(LayerNormCritic)")
    zero_reg: float = _f(0.0, "TD3: alpha of the actor's regularisation toward the zero residual, actor loss "
                              "-alpha Q / mean|Q| + mean(pi^2) (ResidualTD3; 0: SB3's actor loss)")
    n_step: int = _f(1, "SAC/TD3: n-step returns (SB3's NStepReplayBuffer; 1: one-step)")

    def __post_init__(self) -> None:
        p = "TrainConfig.algorithm"
        _floats_as_float(self)
        if self.algo not in ALGO_NAMES:
            raise ValueError(f"{p}.algo must be one of {sorted(ALGO_NAMES)}, got {self.algo!r}")
        for name in ("batch_size", "buffer_size", "train_freq", "gradient_steps", "n_steps", "n_epochs",
                     "ppo_batch_size", "n_step"):
            _check_int(p, self, name, 1)
        _check_number(p, self, "zero_reg", positive=False)
        if self.zero_reg and self.algo != "td3":
            raise ValueError(f"{p}.zero_reg is implemented for TD3 (algo='td3')")
        if self.n_step > 1 and self.algo == "ppo":
            raise ValueError(f"{p}.n_step is for SAC/TD3 (PPO uses GAE)")
        if self.critic_layer_norm and self.algo == "ppo":
            raise ValueError(f"{p}.critic_layer_norm is for SAC/TD3 (PPO has no Q critic)")
        _check_number(p, self, "learning_rate", positive=True)
        if isinstance(self.gamma, bool) or not isinstance(self.gamma, (int, float)) or not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"{p}.gamma must lie in (0, 1], got {self.gamma!r}")
        try:
            object.__setattr__(self, "net_arch", tuple(int(x) for x in self.net_arch))
        except (TypeError, ValueError):
            raise ValueError(f"{p}.net_arch must be a sequence of layer sizes, got {self.net_arch!r}") from None


@dataclass(frozen=True)
class RunSection:
    """The run: step budget, envs, seed, periodic evaluation, checkpoints, device and output."""

    steps: int = _f(100_000, "total env steps over all envs")
    n_envs: int = _f(1, "parallel envs (SubprocVecEnv if > 1)")
    seed: int = _f(0, "training seed (env i is seeded seed + 1000 i)")
    eval_freq: int = _f(10_000, "env steps between evaluations (0: only at start and end)")
    eval_episodes: int = _f(10, "episodes of each periodic evaluation")
    eval_seed: int = _f(100_000, "first seed of the fixed evaluation episodes")
    checkpoint_freq: int = _f(25_000, "env steps between checkpoints (0: only at the end)")
    device: str = _f("cpu", "torch device")
    threads: int = _f(1, "torch CPU threads")
    progress: bool = _f(True, "a tqdm progress bar")
    verbose: int = _f(0, "SB3 verbosity")

    def __post_init__(self) -> None:
        p = "TrainConfig.run"
        for name in ("steps", "n_envs", "eval_episodes", "threads"):
            _check_int(p, self, name, 1)


#: Section name -> its class, in the order of :class:`TrainConfig`.
SECTIONS: dict[str, type] = {"env": EnvSection, "algorithm": AlgorithmSection, "run": RunSection}
#: Every field's bare name -> its section (the names are unique across sections).
FIELD_SECTION: dict[str, str] = {f.name: s for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)}
assert len(FIELD_SECTION) == sum(len(dataclasses.fields(c)) for c in SECTIONS.values()), "field names must be unique"


def field_path(name: str) -> tuple[str, str]:
    """``"algorithm.batch_size"`` or ``"batch_size"`` -> ``("algorithm", "batch_size")``; an
    unknown name raises ``ValueError`` naming it."""
    section, dot, bare = str(name).rpartition(".")
    if dot and section in SECTIONS and FIELD_SECTION.get(bare) == section:
        return section, bare
    if not dot and bare in FIELD_SECTION:
        return FIELD_SECTION[bare], bare
    hint = f" ({bare} is {FIELD_SECTION[bare]}.{bare})" if bare in FIELD_SECTION else ""
    raise ValueError(f"unknown TrainConfig field {name!r}{hint}; known: {', '.join(field_names())}")


def field_names() -> list[str]:
    """Every field as ``section.name``."""
    return [f"{s}.{f.name}" for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)]


def _section_values(d: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """A configuration dict (sectioned, or the flat layout of an older ``config.json``) as
    {section: {field: value}}."""
    if not isinstance(d, Mapping):
        raise ValueError(f"a training configuration must be a JSON object, got {type(d).__name__}")
    out: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
    if any(k in SECTIONS for k in d):  # sectioned
        unknown = sorted(set(d) - set(SECTIONS))
        if unknown:
            raise ValueError(f"unknown training configuration section(s) {unknown}; known: {list(SECTIONS)}")
        for s, values in d.items():
            if not isinstance(values, Mapping):
                raise ValueError(f"training configuration section {s!r} must be a JSON object, got {values!r}")
            for name, v in values.items():
                if FIELD_SECTION.get(name) != s:
                    field_path(f"{s}.{name}")  # raises, naming the field (and its section if elsewhere)
                out[s][name] = v
        return out
    unknown = sorted(set(d) - set(FIELD_SECTION))  # the flat layout written before the sections
    if unknown:
        raise ValueError(f"unknown training configuration field(s) {unknown}")
    for name, v in d.items():
        out[FIELD_SECTION[name]][name] = v
    return out


@dataclass(frozen=True)
class TrainConfig:
    """One residual-RL (or from-scratch) training run: ``env``, ``algorithm`` and ``run`` sections
    (see the module doc); the defaults of the three are the default run."""

    env: EnvSection = field(default_factory=EnvSection)
    algorithm: AlgorithmSection = field(default_factory=AlgorithmSection)
    run: RunSection = field(default_factory=RunSection)

    def __post_init__(self) -> None:
        for s, cls in SECTIONS.items():
            if not isinstance(getattr(self, s), cls):
                raise ValueError(f"TrainConfig.{s} must be a {cls.__name__}, got {type(getattr(self, s)).__name__}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TrainConfig":
        """From :meth:`to_dict`'s layout (missing sections and fields: defaults), or from the flat
        layout of a ``config.json`` written before the sections (``{"env_id": ..., "steps": ...}``)."""
        return cls().updated({f"{s}.{k}": v for s, values in _section_values(d).items() for k, v in values.items()})

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        """A configuration from a JSON file (:meth:`from_dict`'s layouts)."""
        with open(path) as fh:
            try:
                return cls.from_dict(json.load(fh))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: not JSON ({exc})") from None

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """``{"env": {...}, "algorithm": {...}, "run": {...}}`` (JSON-ready; :meth:`from_dict` inverts it)."""
        out = {s: dataclasses.asdict(getattr(self, s)) for s in SECTIONS}
        for s, name in (("algorithm", "net_arch"), ("env", "speed_range"), ("env", "base_brake")):
            out[s][name] = list(out[s][name])
        return out

    def updated(self, values: Mapping[str, Any]) -> "TrainConfig":
        """A copy with ``values`` (``{"algorithm.batch_size": 128, "seed": 3, ...}``: dotted or bare
        names) replaced; unknown names and bad values raise ``ValueError`` naming the field."""
        per: dict[str, dict[str, Any]] = {}
        for name, v in values.items():
            s, bare = field_path(name)
            per.setdefault(s, {})[bare] = v
        return dataclasses.replace(self, **{s: dataclasses.replace(getattr(self, s), **kv) for s, kv in per.items()})

    def resolved(self) -> "TrainConfig":
        """The ``None`` fields of ``algorithm`` filled with their ``env.residual``-dependent defaults."""
        a, res = self.algorithm, self.env.residual
        return dataclasses.replace(self, algorithm=dataclasses.replace(
            a,
            learning_starts=1000 if a.learning_starts is None else a.learning_starts,
            critic_warmup=(5000 if res else 0) if a.critic_warmup is None else a.critic_warmup,
            policy_warmup=bool(res) if a.policy_warmup is None else a.policy_warmup,
            zero_init=bool(res) if a.zero_init is None else a.zero_init))


def as_train_config(cfg: "TrainConfig | Mapping[str, Any]") -> TrainConfig:
    return cfg if isinstance(cfg, TrainConfig) else TrainConfig.from_dict(cfg)


def resolve_config(cfg: "TrainConfig | Mapping[str, Any]") -> TrainConfig:
    """``TrainConfig`` (from a config or a dict in :meth:`TrainConfig.from_dict`'s layouts) with the defaults resolved."""
    return as_train_config(cfg).resolved()


# --------------------------------------------------------------------------------------------------
# Field values from text (``--set FIELD=VALUE``, ``tune_residual --grid FIELD=V1,V2``)
# --------------------------------------------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """``"a,b,[1,2],c"`` -> ["a", "b", "[1,2]", "c"]: commas inside brackets do not split."""
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def _field(name: str) -> dataclasses.Field:
    s, bare = field_path(name)
    return next(f for f in dataclasses.fields(SECTIONS[s]) if f.name == bare)


def parse_value(name: str, text: str) -> Any:
    """``text`` as a value of the field ``name`` (dotted or bare), by the field's type (bool:
    on/off/true/false/1/0; optional fields: also none/null; other types: JSON, else the text)."""
    kind = str(_field(name).type).replace(" ", "")
    t = text.strip()
    if kind.endswith("|None") and t.lower() in ("none", "null"):
        return None
    base = kind.removesuffix("|None")
    try:
        if base == "bool":
            low = t.lower()
            if low in ("on", "true", "1", "yes"):
                return True
            if low in ("off", "false", "0", "no"):
                return False
            raise ValueError(f"expected on/off, true/false or 1/0, got {t!r}")
        if base == "int":
            return int(t)
        if base == "float":
            return float(t)
        if base == "str":
            return t
    except ValueError as err:
        raise ValueError(f"TrainConfig.{'.'.join(field_path(name))}: cannot read {t!r} as {base}: {err}") from None
    try:
        return json.loads(t)
    except json.JSONDecodeError:
        return t


def parse_assignment(text: str, many: bool) -> tuple[str, Any]:
    """``"FIELD=V"`` -> (FIELD, value); with ``many``, ``"FIELD=V1,V2"`` -> (FIELD, (v1, v2)).
    FIELD is kept as written (dotted or bare)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise ValueError(f"expected FIELD=VALUE{'S' if many else ''}, got {text!r}")
    if not many:
        return name, parse_value(name, values)
    return name, tuple(parse_value(name, v) for v in split_values(values))


def fields_help() -> str:
    """Every field with its default and meaning, by section (``--help``'s epilog)."""
    lines = []
    for s, cls in SECTIONS.items():
        lines += ["", f"{s} ({cls.__name__}): {' '.join(cls.__doc__.split())}"]
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default is dataclasses.MISSING else f.default
            lines.append(f"  {s}.{f.name} = {json.dumps(default, default=str)}  {f.metadata.get('doc', '')}")
    return "\n".join(lines).lstrip("\n")


def configure(files: Iterable[str | Path] = (), assignments: Iterable[str] = (),
              base: TrainConfig | None = None) -> TrainConfig:
    """``base`` (default: the defaults), then every JSON file of ``files`` in order (each sets the
    fields it names), then every ``FIELD=VALUE`` of ``assignments``."""
    cfg = base if base is not None else TrainConfig()
    for path in files:
        with open(path) as fh:
            d = json.load(fh)
        cfg = cfg.updated({f"{s}.{k}": v for s, values in _section_values(d).items() for k, v in values.items()})
    return cfg.updated(dict(parse_assignment(a, many=False) for a in assignments))
