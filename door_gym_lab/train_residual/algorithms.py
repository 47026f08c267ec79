"""The SB3 algorithms with the residual tricks (critic warm-up, policy warm-up, TD3's pull toward the
zero residual), the LayerNorm critic, the zero-initialised actor and :func:`build_model`."""

from __future__ import annotations

import numpy as np

try:
    import torch as th
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.policies import ContinuousCritic
    from stable_baselines3.common.preprocessing import get_action_dim
    from stable_baselines3.common.torch_layers import create_mlp
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy
except ImportError as err:  # pragma: no cover
    raise ImportError("door_gym_lab.train_residual needs stable-baselines3 and torch") from err

from door_gym_lab.train_residual.config import ALGO_NAMES, TrainConfig


class _OffPolicyWarmupMixin:
    """Critic warm-up and policy warm-up for SB3's off-policy algorithms.

    ``critic_warmup``: while ``_n_updates < critic_warmup`` the actor's optimizer (and SAC's
    entropy-coefficient optimizer) run with learning rate 0, so only the critic learns; Adam with
    lr 0 leaves the parameters bit-for-bit unchanged. ``policy_warmup``: before ``learning_starts``
    act with the policy (not uniformly at random).
    """

    critic_warmup: int = 0
    policy_warmup: bool = False

    @property
    def actor_frozen(self) -> bool:
        return self._n_updates < self.critic_warmup

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self.actor_frozen:
            frozen = [self.actor.optimizer]
            if getattr(self, "ent_coef_optimizer", None) is not None:
                frozen.append(self.ent_coef_optimizer)
            for opt in frozen:
                for group in opt.param_groups:
                    group["lr"] = 0.0
        self.logger.record("train/actor_frozen", float(self.actor_frozen))

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        if self.policy_warmup:
            learning_starts = 0
        return super()._sample_action(learning_starts, action_noise, n_envs)


class ResidualSAC(_OffPolicyWarmupMixin, SAC):
    def __init__(self, *args, critic_warmup: int = 0, policy_warmup: bool = False, **kwargs):
        self.critic_warmup, self.policy_warmup = int(critic_warmup), bool(policy_warmup)
        super().__init__(*args, **kwargs)


class ResidualTD3(_OffPolicyWarmupMixin, TD3):
    """TD3 with the residual tricks and, with ``zero_reg`` alpha > 0, the actor regularised toward
    the zero residual (the base policy) in its own loss, TD3+BC-style (Fujimoto & Gu 2021, with
    the base policy's zero action in place of the dataset action):
    ``actor_loss = -alpha * Q(s, pi(s)) / mean|Q| + mean(pi(s)^2)``. The residual moves away from
    zero only as far as the critic's normalised gain pays for it, instead of following the critic
    wherever it extrapolates. ``zero_reg = 0``: SB3's TD3 actor loss, unchanged."""

    def __init__(self, *args, critic_warmup: int = 0, policy_warmup: bool = False, zero_reg: float = 0.0, **kwargs):
        self.critic_warmup, self.policy_warmup = int(critic_warmup), bool(policy_warmup)
        self.zero_reg = float(zero_reg)
        super().__init__(*args, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.zero_reg <= 0.0:
            return super().train(gradient_steps, batch_size)
        # SB3 2.9's TD3.train with the regularised actor loss (the critic update is SB3's)
        from stable_baselines3.common.utils import polyak_update
        from torch.nn import functional as F

        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses, magnitudes = [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            with th.no_grad():
                noise = data.actions.clone().data.normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                pi = self.actor(data.observations)
                q = self.critic.q1_forward(data.observations, pi)
                scale = self.zero_reg / q.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -scale * q.mean() + (pi ** 2).mean()
                actor_losses.append(actor_loss.item())
                magnitudes.append(float(pi.abs().mean().item()))
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/residual_magnitude", np.mean(magnitudes))
        self.logger.record("train/critic_loss", np.mean(critic_losses))


class ResidualPPO(PPO):
    """PPO whose first ``critic_warmup`` epochs (``_n_updates``) train only the value function:
    the actor's parameters get no gradient (``requires_grad=False``), so Adam skips them."""

    def __init__(self, *args, critic_warmup: int = 0, **kwargs):
        self.critic_warmup = int(critic_warmup)
        super().__init__(*args, **kwargs)

    @property
    def actor_frozen(self) -> bool:
        return self._n_updates < self.critic_warmup

    def _actor_parameters(self) -> list:
        p = self.policy
        params = list(p.mlp_extractor.policy_net.parameters()) + list(p.action_net.parameters())
        if isinstance(getattr(p, "log_std", None), th.nn.Parameter):
            params.append(p.log_std)
        if not p.share_features_extractor:
            params += list(p.pi_features_extractor.parameters())
        return params

    def train(self) -> None:
        frozen = self.actor_frozen
        params = self._actor_parameters() if frozen else []
        for q in params:
            q.requires_grad_(False)
        try:
            self.logger.record("train/actor_frozen", float(frozen))
            super().train()
        finally:
            for q in params:
                q.requires_grad_(True)


ALGOS: dict[str, type] = {"sac": ResidualSAC, "td3": ResidualTD3, "ppo": ResidualPPO}
assert tuple(ALGOS) == ALGO_NAMES


class LayerNormCritic(ContinuousCritic):
    """SB3's twin Q critic with a LayerNorm after every hidden linear layer (before the
    activation): the normalisation that residual-RL and high-update-ratio off-policy work uses to
    keep the critic's values from blowing up on the few, large-reward transitions."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        features_dim = kwargs.get("features_dim", args[4] if len(args) > 4 else None)
        net_arch = kwargs.get("net_arch", args[2] if len(args) > 2 else None)
        activation_fn = kwargs.get("activation_fn", th.nn.ReLU)
        action_dim = get_action_dim(self.action_space)
        self.q_networks = []
        for idx in range(self.n_critics):
            q_net = th.nn.Sequential(*create_mlp(features_dim + action_dim, 1, list(net_arch), activation_fn,
                                                 post_linear_modules=[th.nn.LayerNorm]))
            self.add_module(f"qf{idx}", q_net)  # replaces the plain MLP registered under the same name
            self.q_networks.append(q_net)


class LayerNormSACPolicy(SACPolicy):
    """SAC's MlpPolicy with :class:`LayerNormCritic` (``TrainConfig.algorithm.critic_layer_norm``)."""

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**critic_kwargs).to(self.device)


class LayerNormTD3Policy(TD3Policy):
    """TD3's MlpPolicy with :class:`LayerNormCritic` (``TrainConfig.algorithm.critic_layer_norm``)."""

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**critic_kwargs).to(self.device)


def zero_init_actor(model, init_std: float | None = None) -> None:
    """Zero the actor's mean output layer (SAC/TD3 ``actor.mu``, PPO ``action_net``) so that the
    untrained agent outputs a zero residual; for SAC also set the initial std to ``init_std``."""
    with th.no_grad():
        if isinstance(model, PPO):
            layer = model.policy.action_net
            layer.weight.zero_()
            layer.bias.zero_()
            if init_std is not None:
                model.policy.log_std.fill_(float(np.log(init_std)))
            return
        mu = model.actor.mu
        layer = mu if isinstance(mu, th.nn.Linear) else [m for m in mu.modules() if isinstance(m, th.nn.Linear)][-1]
        layer.weight.zero_()
        layer.bias.zero_()
        if isinstance(model, SAC) and init_std is not None and isinstance(model.actor.log_std, th.nn.Linear):
            model.actor.log_std.weight.zero_()
            model.actor.log_std.bias.fill_(float(np.log(init_std)))
        if isinstance(model, TD3):
            model.actor_target.load_state_dict(model.actor.state_dict())


def _tensorboard_dir(tb_dir: str | None) -> str | None:
    """TensorBoard logging needs the ``tensorboard`` package (the ``rl`` extra); without it, warn
    and train without TensorBoard logs instead of failing."""
    if tb_dir is None:
        return None
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        print("tensorboard is not installed (pip install -e '.[rl]'): training without TensorBoard logs")
        return None
    return tb_dir



def build_model(cfg: TrainConfig, env, tb_dir: str | None):
    """A new model of ``cfg.algorithm`` (a resolved config) on ``env``, logging to ``tb_dir``."""
    tb_dir = _tensorboard_dir(tb_dir)
    a = cfg.algorithm
    cls = ALGOS[a.algo]
    common = dict(learning_rate=a.learning_rate, gamma=a.gamma, seed=cfg.run.seed, device=cfg.run.device,
                  tensorboard_log=tb_dir, verbose=cfg.run.verbose, policy_kwargs=dict(net_arch=list(a.net_arch)))
    if a.algo in ("sac", "td3"):
        off = dict(buffer_size=a.buffer_size, learning_starts=a.learning_starts, batch_size=a.batch_size,
                   tau=a.tau, train_freq=a.train_freq, gradient_steps=a.gradient_steps,
                   critic_warmup=a.critic_warmup, policy_warmup=a.policy_warmup)
        if a.n_step > 1:  # n-step returns (SB3's NStepReplayBuffer)
            from stable_baselines3.common.buffers import NStepReplayBuffer

            off.update(replay_buffer_class=NStepReplayBuffer,
                       replay_buffer_kwargs=dict(n_steps=a.n_step, gamma=a.gamma))
        if a.algo == "sac":
            te = a.target_entropy
            return cls(LayerNormSACPolicy if a.critic_layer_norm else "MlpPolicy", env, ent_coef=a.ent_coef,
                       target_entropy=te if te == "auto" else float(te), **off, **common)
        n_act = int(np.prod(env.action_space.shape))
        noise = NormalActionNoise(np.zeros(n_act), a.action_noise * np.ones(n_act)) if a.action_noise > 0 else None
        return cls(LayerNormTD3Policy if a.critic_layer_norm else "MlpPolicy", env, action_noise=noise,
                   zero_reg=a.zero_reg, **off, **common)
    pk = common.pop("policy_kwargs")
    pk["net_arch"] = dict(pi=list(a.net_arch), vf=list(a.net_arch))
    if a.zero_init and a.init_std is not None:
        pk["log_std_init"] = float(np.log(a.init_std))
    return cls("MlpPolicy", env, n_steps=a.n_steps, n_epochs=a.n_epochs, batch_size=a.ppo_batch_size,
               critic_warmup=a.critic_warmup, policy_kwargs=pk, **common)
