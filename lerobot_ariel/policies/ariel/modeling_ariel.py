"""The ``ariel`` policy: a task-conditioned AWAC actor-critic as a LeRobot ``PreTrainedPolicy``.

``forward(batch)`` returns the sum of the critic loss and the AWAC policy loss. Actor and critics share no
parameters and each loss only reaches its own networks (targets, advantages and weights are computed
without gradients), so one backward pass and one optimizer step over two parameter groups is the same
update as separate optimizers. ``update()``, which lerobot-train calls after each optimizer step, moves the
target critics by Polyak averaging.

Batches come from lerobot-train with ``observation_delta_indices = [0, 1]``: every observation key holds
(s, s'). Transitions whose s' is padding (the last frame of an episode: the next frame belongs to another
trajectory) are left out of the critic loss; the policy loss uses every frame.

Under data-parallel training (``accelerate launch --num_processes N lerobot-train ...``: DDP, one shard of
the batch per process, gradients averaged over the processes) the losses are still the whole batch's: the
AWAC softmax's normaliser and the critic loss's count of transitions with an s' are summed over the
processes, so N processes of batch B make the same update as one process of batch N x B.

Data with NaN or inf is refused, not trained on: the dataset's statistics when the policy is made for it,
and every batch in ``forward`` (one non-finite value would make every weight NaN within a step).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, DONE, REWARD
from torch import Tensor, nn

from ...dataset_schema import next_key
from ...errors import ArielError
from ...task_table import TaskTableError, read_task_table
from . import awac_losses as L
from .configuration_ariel import TASK_EMBEDDING, ARIELConfig, ARIELConfigError
from .networks import ConvEncoder, GaussianActor, ObservationNet


class UnknownTaskError(ArielError):
    """A task string that is not in the policy's task list."""


class ARIELPolicy(PreTrainedPolicy):
    config_class = ARIELConfig
    name = "ariel"

    def __init__(self, config: ARIELConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        # z is the policy's own input: never normalised, so it is not a normalised input feature.
        if config.input_features:
            config.input_features.pop(TASK_EMBEDDING, None)
        if dataset_meta is not None:
            adopt_dataset(config, dataset_meta)
        config.validate_features()
        if not config.tasks:
            raise ARIELConfigError(
                "the ariel policy needs its task list: train from a dataset with task strings, or set --policy.tasks"
            )
        self.config = config
        self._task_index = {t: i for i, t in enumerate(config.tasks)}
        self._one_hot = torch.eye(config.num_tasks)
        self.action_dim = config.action_feature.shape[0]
        self.camera_key = config.camera_key
        self.state_keys = config.state_keys()
        flat_dim = sum(config.input_features[k].shape[0] for k in self.state_keys) + config.num_tasks

        self.actor = GaussianActor(
            self._observation_net(flat_dim, self.action_dim, 1e-3), self.action_dim, config.init_log_std_param
        )
        # The critics are attributes q1, q2, ... (and q1_target, ...): the paper's two keep the names, and so the
        # checkpoints, they always had.
        self.critic_names = [f"q{i + 1}" for i in range(config.num_critics)]
        for name in self.critic_names:
            setattr(self, name, self._observation_net(flat_dim + self.action_dim, 1, 1e-4, config.critic_layer_norm))
        for name in self.critic_names:
            setattr(self, f"{name}_target", copy.deepcopy(getattr(self, name)).requires_grad_(False))
        # Cal-QL under lerobot-train: every frame's Monte-Carlo return, looked up by the batch's frame index (one
        # read of the dataset's rewards; a delta-index query of the rewards ahead costs ~8 ms per sample on 2 cores)
        self.register_buffer("mc_return_table", self._dataset_returns(dataset_meta), persistent=False)

    def _observation_net(self, flat_dim: int, out_dim: int, init_scale: float, layer_norm: bool = False):
        cfg = self.config
        if cfg.encoder == "cnn":
            enc = ConvEncoder(cfg.image_size, cfg.conv_channels, cfg.conv_kernel_size, cfg.pool_sizes, cfg.crop_pad)
            return ObservationNet(enc, flat_dim, cfg.hidden_dims, out_dim, init_scale, layer_norm)
        return ObservationNet(None, flat_dim, cfg.mlp_hidden_dims, out_dim, init_scale, layer_norm)

    @property
    def critics(self) -> list[ObservationNet]:
        return [getattr(self, n) for n in self.critic_names]

    @property
    def target_critics(self) -> list[ObservationNet]:
        return [getattr(self, f"{n}_target") for n in self.critic_names]

    # ---- LeRobot API -------------------------------------------------------------------------------
    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        # LeRobot loads non-strictly; a checkpoint missing, say, the target critics would silently keep
        # random ones, so every key must be there.
        return super()._load_as_safetensor(model, model_file, map_location, strict=True)

    def get_optim_params(self) -> list[dict]:
        cfg = self.config
        return [
            {"params": list(self.actor.parameters()), "lr": cfg.actor_lr, "weight_decay": cfg.actor_weight_decay},
            {
                "params": [p for q in self.critics for p in q.parameters()],
                "lr": cfg.critic_lr,
                "weight_decay": cfg.critic_weight_decay,
            },
        ]

    def reset(self) -> None:
        pass  # no action queue, no recurrent state

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], sample: bool | None = None) -> Tensor:
        """The actor's mean action (or a sample when ``sample`` / ``config.sample_actions``), (B, action_dim).

        No augmentation whatever the module's mode, which is left as the caller set it."""
        was_training = self.training
        self.eval()
        try:
            image, flat = self._inputs(batch, step=None)
            mean, log_std = self.actor(image, flat)
        finally:
            self.train(was_training)
        if self.config.sample_actions if sample is None else sample:
            return self.actor.sample(mean, log_std)
        return mean

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.select_action(batch, **kwargs)[:, None]

    def action_distribution(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """The actor's (mean, log_std) on a training batch's s, with gradients: for losses of a caller's own
        (``benchmarks/learning/imitation_probe.py`` fits the actor to chosen trajectories)."""
        return self.actor(*self._inputs(batch, step=0))

    def forward(
        self, batch: dict[str, Tensor], reduction: str = "mean", anchor: nn.Module | None = None,
        anchor_weight: float = 0.0,
    ) -> tuple[Tensor, dict]:  # fmt: skip
        """AWAC's critic and actor losses. ``anchor`` (online fine-tuning): a frozen actor whose mean action
        the actor is also fitted to, with ``anchor_weight``, on the same inputs (a trust region)."""
        cfg = self.config
        if reduction != "mean":
            raise ARIELConfigError(
                "the ariel policy weights its samples itself (AWAC): per-sample weighting is not supported"
            )
        if REWARD not in batch:
            raise ARIELConfigError(f"the batch has no {REWARD!r}: ARIEL learns from rewards")
        image, flat = self._inputs(batch, step=0)
        next_image, next_flat = self._inputs(batch, step=1)
        action = batch[ACTION]
        reward, mc_return = self._rewards(batch)
        done = batch[DONE].reshape(-1).float() if DONE in batch else torch.zeros_like(reward)
        valid = self._has_next(batch)

        with torch.no_grad():
            next_mean, next_log_std = self.actor(next_image, next_flat)
            next_action = self.actor.sample(next_mean, next_log_std)
            chosen = L.target_subset(cfg.num_critics, cfg.target_subset).tolist()  # RLPD: 2 of 10 at random
            targets = self.target_critics
            q_next = torch.stack([targets[i](next_image, torch.cat([next_flat, next_action], -1)).squeeze(-1)
                                  for i in chosen])  # fmt: skip
            if cfg.alpha:
                q_next = q_next - cfg.alpha * L.gaussian_log_prob(next_action, next_mean, next_log_std)
            target = L.ensemble_target(reward, q_next, cfg.discount, done, reduce=cfg.target_reduce,
                                       mask_terminals=cfg.mask_terminals, value_range=cfg.value_range())  # fmt: skip

        # Each critic encodes s once (one random crop) for Q(s, a_data), V(s) = Q(s, mu(s)) and Cal-QL's actions.
        feats = [q.encode(image) for q in self.critics]
        q_in = torch.cat([flat, action], -1)
        q_data = torch.stack([q.head(f, q_in).squeeze(-1) for q, f in zip(self.critics, feats, strict=True)])
        critic_loss = L.ensemble_critic_loss(q_data, target, mask=valid)
        mean, log_std = self.actor(image, flat)
        calql = None
        if cfg.calql_alpha:
            calql = self._calql_penalty(feats, flat, q_data, mc_return, mean.detach(), log_std.detach())
            critic_loss = critic_loss + cfg.calql_alpha * calql.sum()
        with torch.no_grad():
            mean_in = torch.cat([flat, mean.detach()], -1)
            q_mean = torch.stack([q.head(None if f is None else f.detach(), mean_in).squeeze(-1)
                                  for q, f in zip(self.critics, feats, strict=True)])  # fmt: skip
            adv = L.ensemble_advantage(q_data.detach(), q_mean, cfg.advantage_reduce)
            if cfg.advantage == "td":
                next_in = torch.cat([next_flat, next_mean], -1)
                v_next = torch.stack([q(next_image, next_in).squeeze(-1) for q in self.critics])
                v_now, v_next = (L.reduce_critics(v, cfg.advantage_reduce) for v in (q_mean, v_next))
                adv = L.td_advantage(reward, v_now, v_next, cfg.discount, valid, adv)
            weights, weight_max, weights_sq_sum, n, valid_share, world = self._whole_batch(adv, valid)
        # This shard's part of the whole batch's losses, times the process count as DDP averages the gradients
        # (one process: world = valid_share = 1, the losses as they are).
        critic_loss = critic_loss * (world * valid_share)
        log_prob = L.gaussian_log_prob(action, mean, log_std)
        policy_loss = world * L.policy_loss(log_prob, weights)  # sum over the shard of w * -log pi
        if anchor is not None and anchor_weight:
            with torch.no_grad():
                anchor_mean, _ = anchor(image, flat)
            policy_loss = policy_loss - anchor_weight * L.gaussian_log_prob(anchor_mean, mean, log_std).mean()

        q1 = q_data[0].detach()
        q2 = q_data[1].detach() if len(q_data) > 1 else q1
        finite_keys, finite = self._finite_inputs(batch)
        names = ["critic_loss", "policy_loss", "q1", "q2", "q_target", "advantage", "advantage_std", "weight_max",
                 "weight_ess", "log_prob", "action_std", "reward", "valid_next", "q_ensemble_std",
                 "calql_penalty"]  # fmt: skip
        values = torch.stack(
            [
                critic_loss.detach(),
                policy_loss.detach(),
                q1.mean(),
                q2.mean(),
                target.mean(),
                adv.mean(),
                adv.std() if adv.numel() > 1 else torch.zeros((), device=adv.device),
                weight_max * n,  # relative to the uniform weight 1/N (N: the whole batch)
                1.0 / weights_sq_sum / n,  # effective sample size / N
                log_prob.detach().mean(),
                log_std.detach().exp().mean(),
                reward.mean(),
                valid.float().mean(),
                q_data.detach().std(0).mean() if len(q_data) > 1 else torch.zeros((), device=adv.device),
                calql.detach().mean() if calql is not None else torch.zeros((), device=adv.device),
            ]
        )
        values = values.tolist() + finite.tolist()  # one device sync per step, the input check included
        for key, ok in zip(finite_keys, values[len(names) :], strict=True):
            if not ok:  # before the caller's backward pass and optimizer step: no update from it
                raise ARIELConfigError(
                    f"the training batch's {key!r} holds NaN or inf; fix the data it came from "
                    "(a dataset: `ariel-dataset validate --dataset.root=DATASET` finds it)"
                )
        info = dict(zip(names, values[: len(names)], strict=True))
        return critic_loss + policy_loss, info

    def _whole_batch(self, adv: Tensor, valid: Tensor):
        """AWAC's weights for this process's samples, a softmax over the whole batch, and what the losses need
        of the whole batch: (weights, the whole batch's largest weight and sum of squared weights, whole batch
        size, this shard's share of the transitions with an s', process count).

        In training under an initialised process group of several processes (lerobot-train through
        ``accelerate launch``: every process runs this forward at every step, on its own shard of the batch)
        the softmax's max and the sums are reduced over the processes: two collectives of a few scalars, no
        device sync. Otherwise (one process, or evaluation) the batch at hand is the whole batch."""
        cfg = self.config
        dist = torch.distributed
        world = dist.get_world_size() if self.training and dist.is_available() and dist.is_initialized() else 1
        if world == 1:
            weights = L.awac_weights(adv, cfg.beta, cfg.clip_score)
            return weights, weights.max(), (weights**2).sum(), weights.numel(), 1.0, 1
        score = adv if cfg.clip_score is None else torch.clamp(adv, max=cfg.clip_score)
        score = score.reshape(-1) / cfg.beta
        top = score.max()
        dist.all_reduce(top, op=dist.ReduceOp.MAX)
        e = torch.exp(score - top)
        n_valid = valid.float().sum()
        total = torch.stack([e.sum(), (e**2).sum(), torch.ones_like(top) * e.numel(), n_valid])
        dist.all_reduce(total)
        weights = (e / total[0]).reshape(adv.shape)
        # L.critic_loss divides by max(count, 1): its shard mean times this is the shard's part of the whole mean
        valid_share = n_valid.clamp(min=1.0) / total[3].clamp(min=1.0)
        # the largest score is the reduced max, exp(0) = 1: the largest weight is 1 / the normaliser
        return weights, 1.0 / total[0], total[1] / total[0] ** 2, total[2], valid_share, world

    def _finite_inputs(self, batch: dict) -> tuple[list[str], Tensor]:
        """The batch's numeric inputs and, as one tensor (no device sync), whether each is finite (1.0).

        Images are left out: they come from uint8 frames and are the largest tensors by far."""
        keys = [k for k in trained_features(self.config) if isinstance(batch.get(k), Tensor)]
        keys += [k for k in (TASK_EMBEDDING,) if isinstance(batch.get(k), Tensor)]
        flags = [torch.isfinite(batch[k]).all() for k in keys]
        return keys, torch.stack(flags).float() if flags else torch.ones(0)

    def _dataset_returns(self, meta) -> Tensor | None:
        cfg = self.config
        root = getattr(meta, "root", None)
        if not cfg.calql_alpha or root is None:
            return None
        from ...replay import dataset_returns

        return torch.from_numpy(dataset_returns(root, cfg.discount, cfg.calql_horizon))

    def _rewards(self, batch: dict) -> tuple[Tensor, Tensor | None]:
        """(r of each transition (B,), its Monte-Carlo return (B,) or None when the batch has no way to it): the
        batch's ``mc_return`` (the online buffer's and the prior store's) or, under lerobot-train, the table
        read from the training dataset, at the batch's frame ``index``."""
        reward = batch[REWARD].reshape(-1).float()
        if "mc_return" in batch:
            return reward, batch["mc_return"].reshape(-1).float()
        if self.mc_return_table is not None and "index" in batch:
            return reward, self.mc_return_table[batch["index"].reshape(-1).long()]
        return reward, None

    def _calql_penalty(self, feats: list, flat: Tensor, q_data: Tensor, mc_return: Tensor | None, mean: Tensor,
                       log_std: Tensor) -> Tensor:  # fmt: skip
        """Cal-QL's penalty per critic (N,) on calql_actions uniform and as many actor-sampled actions per state
        (the critics' gradients only: the actions are drawn without gradients)."""
        cfg = self.config
        if mc_return is None:
            raise ARIELConfigError(
                "policy.calql_alpha > 0 needs each frame's Monte-Carlo return: train with lerobot-train on a local "
                "dataset (the policy reads it from the rewards), or give the batch 'mc_return' (ariel-finetune does)"
            )
        b, k, a = flat.shape[0], cfg.calql_actions, self.action_dim
        with torch.no_grad():
            uniform = torch.rand(b, k, a, device=flat.device) * 2.0 - 1.0
            sampled = self.actor.sample(mean[:, None].expand(b, k, a), log_std[:, None].expand(b, k, a))
            log_prob = L.gaussian_log_prob(sampled, mean[:, None], log_std[:, None])  # (B, K)
        actions = torch.cat([uniform, sampled], 1)  # (B, 2K, A)
        flat_k = flat[:, None].expand(b, 2 * k, flat.shape[-1])
        values = []
        for q, f in zip(self.critics, feats, strict=True):
            f_k = None if f is None else f[:, None].expand(b, 2 * k, f.shape[-1]).reshape(b * 2 * k, -1)
            values.append(q.head(f_k, torch.cat([flat_k, actions], -1).reshape(b * 2 * k, -1)).reshape(b, 2 * k))
        values = torch.stack(values)  # (N, B, 2K)
        return L.calql_penalty(q_data, values[..., :k], values[..., k:], log_prob, mc_return, a,
                               cfg.calql_temperature)  # fmt: skip

    def update(self) -> None:
        """Polyak averaging of the target critics, after every optimizer step."""
        tau = self.config.tau
        with torch.no_grad():
            for net, target in zip(self.critics, self.target_critics, strict=True):
                for p, tp in zip(net.parameters(), target.parameters(), strict=True):
                    tp.lerp_(p, tau)

    @torch.no_grad()
    def critic_estimates(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Without augmentation or gradients: each critic's Q of the batch's actions and V = Q at the actor's
        mean, (N, B), and the actor's mean (B, A), on the batch's s (for diagnostics)."""
        was_training = self.training
        self.eval()
        try:
            image, flat = self._inputs(batch, step=0)
            mean, _ = self.actor(image, flat)
            out = {"q": [], "v": [], "mean": mean}
            for q in self.critics:
                f = q.encode(image)
                out["q"].append(q.head(f, torch.cat([flat, batch[ACTION].float()], -1)).squeeze(-1))
                out["v"].append(q.head(f, torch.cat([flat, mean], -1)).squeeze(-1))
        finally:
            self.train(was_training)
        out["q"], out["v"] = torch.stack(out["q"]), torch.stack(out["v"])
        return out

    # ---- inputs ------------------------------------------------------------------------------------
    def task_vectors(self, batch: dict, step: int | None) -> Tensor:
        """z for each sample: the batch's continuous task embedding, else the one-hot of its task string."""
        if TASK_EMBEDDING in batch:
            z = batch[TASK_EMBEDDING].float()
            if z.dim() == 3:
                z = z[:, 0 if step is None else step]
            elif z.dim() == 1:  # one z for the whole batch (a rollout's observation)
                z = z[None].expand(self._batch_size(batch), -1)
            if z.shape[-1] != self.config.num_tasks:
                raise ARIELConfigError(
                    f"{TASK_EMBEDDING} has {z.shape[-1]} dimensions; this policy's task vectors have "
                    f"{self.config.num_tasks} (one per prior task)"
                )
            return z
        tasks = batch.get("task")
        if tasks is None:
            raise ARIELConfigError(f"the batch has neither 'task' strings nor {TASK_EMBEDDING}")
        if isinstance(tasks, str):
            tasks = [tasks]
        rows = []
        for t in tasks:  # a fine-tuned embedding wins over the one-hot of an index reserved offline (extra_tasks)
            if t in self.config.task_embeddings:
                rows.append(torch.tensor(self.config.task_embeddings[t], dtype=torch.float32))
            elif t in self._task_index:
                rows.append(self._one_hot[self._task_index[t]])
            else:
                known = "; ".join([*self.config.tasks, *self.config.task_embeddings])
                raise UnknownTaskError(f"unknown task {t!r}: this policy knows {known}")
        z = torch.stack(rows).to(self._device())
        batch_size = self._batch_size(batch)
        if z.shape[0] == 1 and batch_size > 1:
            z = z.expand(batch_size, -1)
        elif z.shape[0] != batch_size:
            raise ARIELConfigError(f"the batch has {len(rows)} task strings for {batch_size} samples")
        return z

    def _inputs(self, batch: dict, step: int | None) -> tuple[Tensor | None, Tensor]:
        """(image, flat inputs) at time ``step`` of (s, s') batches, or of a plain batch when None."""
        parts = []
        columns = step == 1 and self.config.next_observations == "columns"
        for key in self.state_keys:
            if columns:  # s' from its own column, normalised by the preprocessor with s's statistics
                nkey = next_key(key)
                if nkey not in batch:
                    raise ARIELConfigError(self._columns_msg(nkey))
                x = batch[nkey]
            else:
                if key not in batch:
                    raise ARIELConfigError(self._needs_msg(key))
                x = self._at(batch[key], step, 1)
            parts.append(x.float().clamp(-self.config.state_clip, self.config.state_clip))
        parts.append(self.task_vectors(batch, step))
        image = None
        if self.camera_key is not None:
            key = next_key(self.camera_key) if columns else self.camera_key
            if key not in batch:
                raise ARIELConfigError(self._columns_msg(key) if columns else self._needs_msg(key))
            image = self._at(batch[key], None if columns else step, 3).float()
            size = self.config.image_size
            if tuple(image.shape[-3:]) != (3, size, size):
                raise ARIELConfigError(
                    f"{self.camera_key} is {tuple(image.shape[-3:])}, but this policy's CNN is built for "
                    f"(3, {size}, {size}): use --env.image_size={size} (or retrain at this size)"
                )
        return image, torch.cat(parts, dim=-1)

    @staticmethod
    def _at(x: Tensor, step: int | None, feature_dims: int) -> Tensor:
        if x.dim() == feature_dims + 2:  # (B, T, ...)
            return x[:, 0 if step is None else step]
        if step == 1:
            raise ARIELConfigError(
                "the batch holds no next observations: train with the policy's delta indices (lerobot-train "
                "does this) so every observation key is (s, s')"
            )
        return x

    @staticmethod
    def _columns_msg(key: str) -> str:
        return (f"the batch has no {key!r}: policy.next_observations=columns needs data collected with "
                "ariel-collect --next_observations=true (or use --policy.next_observations=delta)")  # fmt: skip

    def _has_next(self, batch: dict) -> Tensor:
        if self.config.next_observations == "columns":  # every row holds its real s'
            return torch.ones(self._batch_size(batch), dtype=torch.bool, device=self._device())
        keys = [k for k in [*self.state_keys, self.camera_key] if k is not None and f"{k}_is_pad" in batch]
        if not keys:
            return torch.ones(self._batch_size(batch), dtype=torch.bool, device=self._device())
        return ~batch[f"{keys[0]}_is_pad"][:, 1].bool()

    def _batch_size(self, batch: dict) -> int:
        for key in [*self.state_keys, self.camera_key, ACTION]:
            if key is not None and isinstance(batch.get(key), Tensor):
                return batch[key].shape[0]
        return 1

    def _device(self) -> torch.device:
        return self.actor.log_std_param.device

    def _needs_msg(self, key: str) -> str:
        hint = ""
        if key.startswith("observation.environment_state") or key == "observation.state":
            hint = " (for lerobot-eval on the sim: --env.obs_type=state)"
        elif key.startswith("observation.image"):
            hint = " (for lerobot-eval on the sim: --env.obs_type=pixels_agent_pos)"
        return f"this ariel policy needs {key} in its input{hint}"


def trained_features(config: ARIELConfig) -> list[str]:
    """The dataset's non-image features the policy learns from."""
    keys = [ACTION, REWARD, DONE, *config.state_keys()]
    if config.next_observations == "columns":
        keys += [next_key(k) for k in config.state_keys()]
    return keys


def check_finite_stats(stats: dict | None, keys: list[str], where: str, root=None) -> None:
    """Refuse statistics with NaN or inf for any of ``keys``: the data under them is not finite, and
    training on it (or normalising with them) would turn every weight into NaN."""
    for key in keys:
        for name, value in ((stats or {}).get(key) or {}).items():
            arr = np.asarray(value.detach().float().cpu() if isinstance(value, Tensor) else value)
            if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
                raise ARIELConfigError(
                    f"{where}: {key} holds NaN or inf (its {name!r} statistic is not finite); run "
                    f"`ariel-dataset validate --dataset.root={root or 'DATASET'}` and fix the data before training"
                )


def adopt_dataset(config: ARIELConfig, meta) -> None:
    """Check a training dataset against the config and take its task list when the config has none."""
    missing = [k for k in (REWARD, DONE) if k not in meta.features]
    if missing:
        raise ARIELConfigError(
            f"dataset {meta.repo_id} has no {' or '.join(missing)}: ARIEL learns from rewards "
            "(label them with `ariel-dataset label-rewards`)"
        )
    check_finite_stats(getattr(meta, "stats", None), trained_features(config), f"dataset {meta.repo_id}",
                       getattr(meta, "root", None))  # fmt: skip
    stats = (getattr(meta, "stats", None) or {}).get(ACTION)
    if stats is not None and "min" in stats and "max" in stats:
        lo, hi = float(min(stats["min"])), float(max(stats["max"]))
        if lo < -1.001 or hi > 1.001:
            raise ARIELConfigError(
                f"dataset {meta.repo_id} has actions in [{lo:.3g}, {hi:.3g}]: the ariel actor's mean is tanh-bounded "
                "to [-1, 1]; rescale the actions to [-1, 1]"
            )
    if config.next_observations == "columns":
        observed = [*config.state_keys(), *([config.camera_key] if config.camera_key else [])]
        missing = [next_key(k) for k in observed if next_key(k) not in meta.features]
        if missing:
            raise ARIELConfigError(
                f"dataset {meta.repo_id} has no {' or '.join(missing)}: policy.next_observations=columns needs "
                "data collected with ariel-collect --next_observations=true (or use --policy.next_observations=delta)"
            )
    tasks = [t for t, _ in sorted(meta.tasks["task_index"].items(), key=lambda kv: kv[1])]
    if not config.tasks:
        config.tasks = [*tasks, *[t for t in config.extra_tasks if t not in tasks]]
        try:  # meta/ariel_tasks.json, or the registry for registry tasks (LeRobot's edit tools drop the file)
            table = read_task_table(meta.root, tasks)
        except TaskTableError:  # some task neither in a table nor in the registry: directions unknown
            table = {}
        table = {**table, **_registry_directions(config.tasks)}
        if all(t in table for t in config.tasks):
            config.task_directions = [table[t]["direction"] for t in config.tasks]
        return
    unknown = [t for t in tasks if t not in config.tasks]
    if unknown:
        raise ARIELConfigError(
            f"dataset {meta.repo_id} has tasks the policy does not know: {'; '.join(unknown)} "
            f"(policy.tasks: {'; '.join(config.tasks)})"
        )


def _registry_directions(tasks: list[str]) -> dict:
    """{description: {"direction": ...}} for the tasks the default registry knows (extra tasks have no table)."""
    from ...tasks import TaskError, default_registry

    reg, out = default_registry(), {}
    for t in tasks:
        try:
            out[t] = {"direction": reg.get(t).direction}
        except TaskError:
            pass
    return out
