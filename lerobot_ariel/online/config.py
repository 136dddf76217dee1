"""``ariel-finetune``'s configuration, parsed by draccus like LeRobot's own CLIs."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig

from ..envs.configuration_ariel_widowx import ArielWidowXEnvConfig
from .cem import CEMSettings


@dataclass
class DatasetSpec:
    repo_id: str | None = None
    root: Path | None = None  # a local LeRobotDataset; without it, $HF_LEROBOT_HOME/<repo_id>

    @property
    def given(self) -> bool:
        return self.repo_id is not None or self.root is not None


@dataclass
class FinetuneConfig:
    # --env.type=ariel_widowx --env.task=<the forward target task>; its paired reverse is the reset task.
    env: EnvConfig = field(default_factory=ArielWidowXEnvConfig)
    # --policy.path=<an offline ariel checkpoint's pretrained_model directory, or a Hub repo>
    policy: PreTrainedConfig | None = None
    # The prior data replayed during fine-tuning (and whose task vectors initialise q_f, q_b).
    prior: DatasetSpec = field(default_factory=DatasetSpec)
    # Transfer with demonstrations: a dataset of the target task (its task string must be one of the
    # policy's tasks: the demos were part of the offline training data); q_f starts at its task vector.
    demos: DatasetSpec = field(default_factory=DatasetSpec)
    output_dir: Path | None = None
    resume: bool = False

    trajectory_length: int = 40  # M
    external_reset_every: int = 80  # N, in trials
    total_trials: int = 600
    cem: CEMSettings = field(default_factory=CEMSettings)
    # "prior": q_f and q_b both start on every prior task vector (the paper, the original code);
    # "direction": q_f on the forward tasks' vectors, q_b on the backward ones'.
    cem_init: str = "prior"
    # Fraction of each update batch drawn from the prior data. The paper keeps replaying prior data; the
    # original code did so only when the target's tasks are in the prior data (prior_only_for_known_target).
    prior_fraction: float = 0.3
    prior_only_for_known_target: bool = False
    batch_size: int = 256
    updates_per_trajectory: int = 25  # the original: 1000 gradient steps per 40 trajectories
    warmup_trajectories: int = 100  # collected before the first gradient step
    explore: bool = True  # sample actions from the Gaussian actor (False: its mean)
    # Training trials sample with the actor's std times this (not in the paper: >1 makes actions differ enough
    # for the critic to tell them apart).
    explore_std_scale: float = 1.0
    # Parameter-space exploration (Plappert et al. 2018; not in the paper): each training trial acts with the
    # mean of a copy of the actor whose every weight tensor got Gaussian noise of this times the tensor's std
    # (0: off). Its trials differ from the offline behaviour coherently over the whole trial, not step by step.
    explore_param_noise: float = 0.0
    # Trust region toward the offline actor (not in the paper): the actor loss gains this times the negative
    # log-likelihood of the offline actor's mean action under the current actor, on the batch's states, so
    # the updates cannot drift far from what the offline phase learned (0: off).
    actor_anchor: float = 0.0
    # Polyak-averaged actor (not in the paper): after every update the acting actor moves this fraction of the
    # way toward the trained one, and it is the one that acts, is evaluated and is deployed (0: off, act with
    # the trained actor). Measured (benchmarks/update_stability.py): on the unchanged prior data, single AWAC
    # iterates put the held-out task's success anywhere in 0.33-0.60 within 1,500 updates; their average 0.42-0.57.
    actor_ema: float = 0.0
    eval_every: int = 40  # trials between episodic evaluations (and checkpoints)
    eval_episodes: int = 10  # per direction
    # Trajectories are on disk (pending/*.npz) as soon as they end; they go into the online LeRobotDataset
    # in appends of this many (each reopens the dataset: ~1 s), and at every checkpoint and the end.
    dataset_flush_every: int = 10
    seed: int = 0
    device: str = "cpu"
    tensorboard: bool = False
    wandb: bool = False

    def __post_init__(self):
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            cli_overrides = parser.get_cli_overrides("policy") or []
            self.policy = PreTrainedConfig.from_pretrained(policy_path, cli_overrides=cli_overrides)
            self.policy.pretrained_path = Path(policy_path)
        self.validate()

    def validate(self) -> None:
        if not isinstance(self.env, ArielWidowXEnvConfig):
            raise ValueError(f"ariel-finetune runs on --env.type=ariel_widowx, not {self.env.type!r}")
        checks = [
            (self.trajectory_length >= 1, "trajectory_length must be at least 1"),
            (self.external_reset_every >= 1, "external_reset_every must be at least 1"),
            (self.total_trials >= 1, "total_trials must be at least 1"),
            (0.0 <= self.prior_fraction <= 1.0, "prior_fraction must be in [0, 1]"),
            (self.batch_size >= 2, "batch_size must be at least 2"),
            (self.updates_per_trajectory >= 0, "updates_per_trajectory cannot be negative"),
            (self.warmup_trajectories >= 0, "warmup_trajectories cannot be negative"),
            (self.explore_std_scale > 0, "explore_std_scale must be positive"),
            (self.explore_param_noise >= 0, "explore_param_noise must be >= 0 (0 turns it off)"),
            (self.actor_anchor >= 0, "actor_anchor must be >= 0 (0 turns it off)"),
            (0 <= self.actor_ema < 1, "actor_ema must be in [0, 1) (0 turns it off; e.g. 0.005)"),
            (self.eval_every >= 1, "eval_every must be at least 1"),
            (self.dataset_flush_every >= 1, "dataset_flush_every must be at least 1"),
            (self.eval_episodes >= 0, "eval_episodes cannot be negative"),
            (self.cem_init in ("prior", "direction"), "cem_init must be 'prior' or 'direction'"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"ariel-finetune: {msg}")

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]
