"""Configuration of the ``ariel`` policy: task-conditioned AWAC (paper section 4.1 and appendix tables).

Defaults follow the paper. Where the authors' code differs, the code's choice is an option:
``target_reduce="min"`` (upstream rlkit), ``beta=0.1`` (the scripts' default), ``use_robot_state=False``
(the code's default input is the image and the task vector only).

Batch: the paper samples 8 tasks x 64 transitions per update. ``lerobot-train`` samples frames uniformly,
which matches that in expectation on task-balanced prior data; use ``--batch_size=512``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamConfig
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

from ...dataset_schema import TASK_EMBEDDING  # noqa: F401  (the policy reads z from this key)
from ...errors import ArielError

NEXT_OBSERVATIONS = ("delta", "columns")
ENCODERS = ("cnn", "mlp")
TARGET_REDUCTIONS = ("mean", "min")
ADVANTAGES = ("q", "td")


class ARIELConfigError(ArielError):
    """A configuration or a dataset the policy cannot be built for."""


@PreTrainedConfig.register_subclass("ariel")
@dataclass
class ARIELConfig(PreTrainedConfig):
    # Images reach the CNN in [0, 1] as in the original; state vectors are standardised; actions are
    # already in [-1, 1] (the actor's mean goes through tanh).
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    # Task conditioning: one-hot over ``tasks`` (filled from the training dataset when empty, in its
    # task_index order). ``task_directions`` holds "forward"/"backward" per task when the dataset's
    # ARIEL task table tells them. A continuous ``observation.task_embedding`` in the batch (the online
    # phase's z) replaces the one-hot.
    tasks: list[str] = field(default_factory=list)
    task_directions: list[str] = field(default_factory=list)
    # Continuous task vectors for tasks outside ``tasks`` (written by ariel-finetune: the forward and backward
    # embeddings it found for a new task), so lerobot-eval can run the fine-tuned policy on them by name.
    task_embeddings: dict[str, list[float]] = field(default_factory=dict)
    # Task strings appended to the dataset's tasks with no data of their own: one-hot indices left unused
    # offline, which the Multi-task RL and R3L baselines fine-tune online (the paper's appendix: "two
    # additional one-hot task indices"). Their directions come from the task registry.
    extra_tasks: list[str] = field(default_factory=list)

    # Encoder. "cnn": the paper's CNN on one camera (+ robot state when use_robot_state); "mlp": robot
    # state + environment state (object poses), for state-only training.
    encoder: str = "cnn"
    image_key: str | None = None  # camera to use; default the first image feature
    image_size: int | None = None  # the square size the CNN is built for; default the dataset's
    use_robot_state: bool = True  # paper: joints are observed; original code: False
    conv_channels: list[int] = field(default_factory=lambda: [16, 16, 16])
    conv_kernel_size: int = 3
    pool_sizes: list[int] = field(default_factory=lambda: [2, 2, 1])
    hidden_dims: list[int] = field(default_factory=lambda: [1024, 512, 256])  # CNN's fully connected part
    mlp_hidden_dims: list[int] = field(default_factory=lambda: [256, 256, 256])
    crop_pad: int = 4  # random-crop augmentation in training passes; 0 turns it off
    state_clip: float = 10.0  # normalised state inputs clipped to +-this: an unseen value cannot blow up the nets

    # AWAC (paper's hyperparameter table)
    discount: float = 0.9666
    beta: float = 0.01
    clip_score: float | None = 0.5
    tau: float = 5e-3
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    actor_weight_decay: float = 1e-4
    critic_weight_decay: float = 0.0
    alpha: float = 0.0  # entropy bonus in the target; the paper uses none
    target_reduce: str = "mean"  # "mean" of both target critics (paper/original) or "min" (rlkit)
    # Critic ensembles (RLPD; not in the paper, README "A stronger online phase"): num_critics critics, each
    # trunk with LayerNorm after every hidden layer (critic_layer_norm), the target reduced (target_reduce) over
    # target_subset target critics drawn at random per update (0: all of them), the advantage over the ensemble's
    # advantage_reduce. The paper: 2 critics, no LayerNorm, the mean of both targets, the min in the advantage.
    num_critics: int = 2
    critic_layer_norm: bool = False
    # The actor's advantage: "q", the paper's Q(s, a) - Q(s, mu(s)); "td", the one-step r + gamma V(s') - V(s) with
    # V(s) = Q(s, mu(s)) (not in the paper; README "What the updates add": on our online data the critics' Q barely
    # depends on the action, so the paper's advantage tells successful trials' actions from failed ones' no better
    # than chance, while the change in V along a transition does)
    advantage: str = "q"
    target_subset: int = 0
    advantage_reduce: str = "min"
    # Cal-QL (not in the paper): calql_alpha times the conservative penalty (each critic's logsumexp over
    # calql_actions uniform and calql_actions actor-sampled actions minus its Q of the data action), the
    # actor-sampled actions' values floored by the data's Monte-Carlo return over calql_horizon steps (under
    # lerobot-train read once from the dataset's rewards when the policy is made); 0 turns it off.
    calql_alpha: float = 0.0
    calql_actions: int = 4
    calql_horizon: int = 40
    calql_temperature: float = 1.0
    mask_terminals: bool = False  # the original never masks: its env does not end episodes
    clip_target: bool = True  # Bellman target clamped to reward_range / (1 - discount); not in the paper (RESULTS.md)
    reward_range: list[float] = field(default_factory=lambda: [0.0, 1.0])
    init_log_std_param: float = 0.0  # log_std = -6 + 6 sigmoid(theta): std ~ 0.05 at 0
    grad_clip_norm: float = 0.0  # the original does not clip; lerobot-train's joint norm couples actor and critics

    # s' from LeRobot's delta indices ("delta") or from observation.next_* columns ("columns": data written with
    # them, ariel-collect --next_observations=true, images included; one row per sample, no second decode,
    # README "The ariel policy", benchmarks/train_loader.py)
    next_observations: str = "delta"

    # Action selection: the mean by default (evaluation); sampling for exploration.
    sample_actions: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.encoder not in ENCODERS:
            raise ARIELConfigError(f"policy.encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if self.target_reduce not in TARGET_REDUCTIONS:
            raise ARIELConfigError(
                f"policy.target_reduce must be one of {TARGET_REDUCTIONS}, got {self.target_reduce!r}"
            )
        if self.advantage_reduce not in TARGET_REDUCTIONS:
            raise ARIELConfigError(
                f"policy.advantage_reduce must be one of {TARGET_REDUCTIONS}, got {self.advantage_reduce!r}"
            )
        if self.advantage not in ADVANTAGES:
            raise ARIELConfigError(f"policy.advantage must be one of {ADVANTAGES}, got {self.advantage!r}")
        if self.num_critics < 1:
            raise ARIELConfigError(f"policy.num_critics must be at least 1, got {self.num_critics}")
        if not 0 <= self.target_subset <= self.num_critics:
            raise ARIELConfigError(
                f"policy.target_subset must be in [0, num_critics={self.num_critics}] (0: all critics), "
                f"got {self.target_subset}"
            )
        if self.calql_alpha < 0:
            raise ARIELConfigError(f"policy.calql_alpha must be >= 0 (0 turns Cal-QL off), got {self.calql_alpha}")
        if self.calql_actions < 1 or self.calql_horizon < 1 or self.calql_temperature <= 0:
            raise ARIELConfigError("policy.calql_actions and calql_horizon must be >= 1, calql_temperature > 0")
        if self.next_observations not in NEXT_OBSERVATIONS:
            raise ARIELConfigError(
                f"policy.next_observations must be one of {NEXT_OBSERVATIONS}, got {self.next_observations!r}"
            )
        if len(self.reward_range) != 2 or self.reward_range[0] > self.reward_range[1]:
            raise ARIELConfigError(f"policy.reward_range must be [low, high], got {self.reward_range}")
        if not 0.0 <= self.discount < 1.0:
            raise ARIELConfigError(f"policy.discount must be in [0, 1), got {self.discount}")
        if self.beta <= 0:
            raise ARIELConfigError(f"policy.beta must be positive, got {self.beta}")
        if not 0.0 < self.tau <= 1.0:
            raise ARIELConfigError(f"policy.tau must be in (0, 1], got {self.tau}")
        if self.crop_pad < 0:
            raise ARIELConfigError(f"policy.crop_pad must be >= 0, got {self.crop_pad}")
        if len(self.pool_sizes) != len(self.conv_channels):
            raise ARIELConfigError("policy.pool_sizes needs one entry per conv layer (policy.conv_channels)")
        if self.task_directions and len(self.task_directions) != len(self.tasks):
            raise ARIELConfigError("policy.task_directions needs one entry per task in policy.tasks")
        if len(set(self.extra_tasks)) != len(self.extra_tasks):
            raise ARIELConfigError("policy.extra_tasks has duplicates")
        if len(set(self.tasks)) != len(self.tasks):
            raise ARIELConfigError("policy.tasks has duplicates")
        bad = [t for t, z in self.task_embeddings.items() if self.tasks and len(z) != len(self.tasks)]
        if bad:
            raise ARIELConfigError(f"policy.task_embeddings for {bad} need {len(self.tasks)} values (one per task)")

    # s and s' for every observation key; r and done are per frame.
    @property
    def observation_delta_indices(self) -> list[int] | None:
        return [0, 1] if self.next_observations == "delta" else None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        # One Adam over two parameter groups (see ARIELPolicy.get_optim_params): lerobot-train steps a
        # single optimizer, and actor and critics share no parameters, so one summed loss is exact.
        # The groups carry policy.actor_lr/critic_lr and the weight decays: --optimizer.lr and
        # --optimizer.weight_decay do not apply to them.
        return AdamConfig(lr=self.critic_lr, weight_decay=0.0, grad_clip_norm=self.grad_clip_norm)

    def get_scheduler_preset(self) -> None:
        return None

    def value_range(self) -> tuple[float, float] | None:
        if not self.clip_target:
            return None
        lo, hi = self.reward_range
        return lo / (1.0 - self.discount), hi / (1.0 - self.discount)

    @property
    def num_tasks(self) -> int:
        return len(self.tasks)

    @property
    def camera_key(self) -> str | None:
        if self.encoder != "cnn":
            return None
        if self.image_key is not None:
            return self.image_key
        keys = sorted(k for k in self.image_features if not k.startswith("observation.next_"))  # s' is no input
        return keys[0] if keys else None

    def state_keys(self) -> list[str]:
        """The vector observations the networks take, in concatenation order."""
        feats = self.input_features or {}
        if self.encoder == "mlp":  # (observation.next_* columns are s', not inputs)
            return [k for k in (OBS_STATE, OBS_ENV_STATE) if k in feats]
        return [OBS_STATE] if self.use_robot_state and OBS_STATE in feats else []

    def validate_features(self) -> None:
        feats = self.input_features or {}
        if self.action_feature is None:
            raise ARIELConfigError("the ariel policy needs an 'action' feature")
        if self.encoder == "cnn":
            key = self.camera_key
            if key is None or key not in feats:
                known = sorted(self.image_features)
                raise ARIELConfigError(
                    f"policy.encoder=cnn needs a camera image (found {known or 'none'}"
                    f"{'' if self.image_key is None else f', asked for {self.image_key}'}); "
                    "for state-only data use --policy.encoder=mlp"
                )
            c, h, w = feats[key].shape
            if c != 3 or h != w:
                raise ARIELConfigError(f"{key} is {c}x{h}x{w}: the CNN takes square RGB images")
            if self.image_size is None:
                self.image_size = h
            elif self.image_size != h:
                raise ARIELConfigError(
                    f"the CNN is built for {self.image_size}x{self.image_size} images but {key} is {h}x{w}: "
                    f"use data at {self.image_size}x{self.image_size} or set --policy.image_size={h}"
                )
            size = self.image_size
            for pool in self.pool_sizes:
                if size % pool:
                    raise ARIELConfigError(
                        f"image size {self.image_size} is not divisible by the pools {self.pool_sizes}"
                    )
                size //= pool
        else:
            missing = [k for k in (OBS_STATE, OBS_ENV_STATE) if k not in feats]
            if len(missing) == 2:
                raise ARIELConfigError(
                    f"policy.encoder=mlp needs {OBS_STATE} and/or {OBS_ENV_STATE}; the data has {sorted(feats)}"
                )
        for key in self.state_keys():
            if feats[key].type not in (FeatureType.STATE, FeatureType.ENV) or len(feats[key].shape) != 1:
                raise ARIELConfigError(f"{key} must be a flat state vector, got shape {feats[key].shape}")
