"""``ariel-finetune``'s configuration, parsed by draccus like LeRobot's own CLIs, or built in code
with ``FinetuneConfig.build`` (what the benchmarks and experiments use)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.robots.config import RobotConfig

from ..envs.configuration_ariel_widowx import ArielWidowXEnvConfig
from ..errors import ArielError
from .cem import CEMSettings


class FinetuneError(ArielError):
    """A configuration or input that fine-tuning cannot use; the message says what to change."""


@dataclass
class DatasetSpec:
    repo_id: str | None = None  # a LeRobotDataset repo id (local/<name> for local data)
    root: Path | None = None  # a local LeRobotDataset; without it, $HF_LEROBOT_HOME/<repo_id>

    @property
    def given(self) -> bool:
        return self.repo_id is not None or self.root is not None


REWARD_SOURCES = ("auto", "label", "classifier", "sim", "person_in_sim")
# How the loop chooses z and who runs the backward trials; every baseline of the paper is one of these plus
# data and reset settings (README "Baselines"): "ariel" CEM over z for both directions; "fixed_task" one
# task vector per direction, never searched (Multi-task RL on reserved --policy.extra_tasks, the oracle
# and target-data-only on the target's own data, AWAC from scratch); "r3l" a fixed forward task vector
# and, every other trial, a perturbation controller rewarded by RND novelty (online/r3l.py).
METHODS = ("ariel", "fixed_task", "r3l")
# The online phase's settings that are not the paper's, each measured (README "What the updates add"): the
# stabilisers (RESULTS.md "update stability", "actor anchor"), training trials with the actor's mean action
# (sampled actions flung objects out of reach: 8-13 unscheduled resets per 100 trials; with the sim's joint
# ramp, CEM alone 1.1-2.1 sampled, the default 0.0-0.4 with the mean) and the actor's one-step
# TD advantage (policy.advantage, "td"). --preset=paper is the paper's algorithm as written. An explicit flag
# (--actor_anchor, --explore, --policy.advantage) wins over the preset.
PRESETS = {
    "default": {"actor_anchor": 1.0, "actor_ema": 0.005, "explore": False, "policy.advantage": "td"},
    "paper": {"actor_anchor": 0.0, "actor_ema": 0.0, "explore": True, "policy.advantage": "q"},
}
# with --from_scratch=true, where the preset's value would mean nothing: an anchor toward random initial weights
# holds nothing, and a random actor's mean action explores nothing
FROM_SCRATCH = {"actor_anchor": 0.0, "explore": True}
ROBOT_TYPES = ("widowx", "widowx_sim")
# ariel policy fields that shape the networks: fixed by the offline checkpoint's weights
ARCHITECTURE = ("encoder", "num_critics", "critic_layer_norm", "mlp_hidden_dims", "hidden_dims", "conv_channels",
                "pool_sizes", "image_size", "use_robot_state")  # fmt: skip


@dataclass
class RewardSpec:
    # On a robot: "label" (a person answers y/n at the end of each trial, the paper's reward query),
    # "classifier" (a LeRobot reward classifier: --reward.classifier_path), "sim" (widowx_sim's success
    # test); "auto" is sim on widowx_sim, label on widowx. In the gym env the reward is the sim's at every step.
    # "person_in_sim" (the gym env or widowx_sim): what a person at the arm gives, answered by the simulator:
    # one success label at each trial's end, no per-step reward, a reset only when the loop asks for one.
    source: str = "auto"
    classifier_path: Path | None = None
    threshold: float = 0.5


@dataclass
class FinetuneConfig:
    # --env.type=ariel_widowx --env.task=<the forward target task>; its paired reverse is the reset task
    env: EnvConfig = field(default_factory=ArielWidowXEnvConfig)
    # --robot.type=widowx|widowx_sim: practise on a LeRobot robot instead of the gym env; the target is --task
    # (or --env.task; on widowx_sim the robot's scene is built for it), the other --env.* fields are unused
    robot: RobotConfig | None = None
    reward: RewardSpec = field(default_factory=RewardSpec)
    # --task=<the forward target task>: the same as --env.task, shorter where no env is involved (on a robot)
    task: str | None = None
    # --policy.path=<an offline ariel checkpoint's pretrained_model directory>; --policy.* override its config
    policy: PreTrainedConfig | None = None
    # the prior data replayed during fine-tuning, whose task vectors initialise q_f and q_b
    prior: DatasetSpec = field(default_factory=DatasetSpec)
    # demos of the target task, part of the offline training data: q_f starts at their task vector
    demos: DatasetSpec = field(default_factory=DatasetSpec)
    output_dir: Path | None = None  # online data, checkpoints, metrics, plots, final policy
    resume: bool = False  # go on with the run in output_dir (starts it if it never began)

    method: str = "ariel"  # "ariel", "fixed_task" or "r3l" (METHODS above)
    # the offline checkpoint gives only the architecture, task list and normalisation: weights start afresh,
    # no prior data is replayed (the "AWAC from scratch" baseline)
    from_scratch: bool = False
    preset: str = "default"  # "default" (with the stabilisers) or "paper" (PRESETS above)

    trajectory_length: int = 40  # M, steps per trial
    external_reset_every: int = 80  # N, trials between a person's resets of the scene
    total_trials: int = 600
    cem: CEMSettings = field(default_factory=CEMSettings)
    cem_init: str = "prior"  # q_f, q_b start on every prior task vector ("prior") or their direction's ("direction")
    prior_fraction: float = 0.3  # of each update batch drawn from the prior data
    prior_only_for_known_target: bool = False  # replay prior data only if it holds the target (the original code)
    batch_size: int = 256
    updates_per_trajectory: int = 25  # the original: 1000 gradient steps per 40 trajectories
    warmup_trajectories: int = 100  # trials before the first gradient step
    # training trials sample from the Gaussian actor (True) or act with its mean (False); unset: the preset's
    # (from scratch: sampled, a random actor's mean explores nothing)
    explore: bool | None = None
    # the warm-up's trials (before the first gradient step) sample from the actor even with --explore=false:
    # CEM's search, the only learning then, chooses among the prior skills from sampled trials' outcomes
    explore_warmup: bool = False
    # a trial samples from the actor once this many trials in a row have failed since the scene last changed by a
    # success or a person's reset, even with --explore=false; 0: never. With the mean action a retry from the same
    # scene repeats the same motion: 1-9 % of such retries succeeded on two held-out targets (RESULTS.md, "Issue 24,
    # twelfth session")
    explore_after_failures: int = 0
    # trust region toward the offline actor, 0 off (RESULTS.md: "actor anchor"); unset: the preset's
    actor_anchor: float | None = None
    # act and deploy the Polyak-averaged actor, 0 off (RESULTS.md: "update stability"); unset: the preset's
    actor_ema: float | None = None
    eval_every: int = 40  # trials between episodic evaluations and checkpoints
    save_at: list[int] = field(default_factory=list)  # further trials with an evaluation and a kept checkpoint
    eval_episodes: int = 10  # per direction
    dataset_flush_every: int = 10  # trials per append to online_data/ (each reopens it: ~1 s)
    seed: int = 0
    device: str = "cpu"
    tensorboard: bool = False
    wandb: bool = False

    def __post_init__(self):
        if self.task is not None:
            self.env.task = self.task
        if self.preset not in PRESETS:
            raise FinetuneError(f"--preset must be one of {tuple(PRESETS)}, got {self.preset!r}")
        for key, value in PRESETS[self.preset].items():
            if key.startswith("policy.") or getattr(self, key) is not None:
                continue  # the policy's keys join it in load_policy
            if self.from_scratch and key in FROM_SCRATCH:
                value = FROM_SCRATCH[key]
            setattr(self, key, value)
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
            (self.explore_after_failures >= 0, "explore_after_failures cannot be negative (0 turns it off)"),
            (self.actor_anchor >= 0, "actor_anchor must be >= 0 (0 turns it off)"),
            (0 <= self.actor_ema < 1, "actor_ema must be in [0, 1) (0 turns it off; e.g. 0.005)"),
            (self.eval_every >= 1, "eval_every must be at least 1"),
            (self.dataset_flush_every >= 1, "dataset_flush_every must be at least 1"),
            (self.eval_episodes >= 0, "eval_episodes cannot be negative"),
            (self.cem_init in ("prior", "direction"), "cem_init must be 'prior' or 'direction'"),
            (self.method in METHODS, f"--method must be one of {METHODS}, got {self.method!r}"),
            (not (self.from_scratch and self.prior.given),
             "--from_scratch=true learns without prior data: drop --prior.*"),
            (not (self.from_scratch and self.actor_anchor),
             "--from_scratch=true has no offline actor to anchor to: drop --actor_anchor"),
            (all(t >= 1 for t in self.save_at), "save_at lists trial counts of at least 1"),
            (self.reward.source in REWARD_SOURCES, f"--reward.source must be one of {REWARD_SOURCES}"),
            (self.robot is None or self.robot.type in ROBOT_TYPES,
             f"--robot.type must be one of {ROBOT_TYPES} (robots with ARIEL's end-effector action)"),
            (self.reward.source != "classifier" or self.reward.classifier_path is not None,
             "--reward.source=classifier needs --reward.classifier_path=<a reward classifier checkpoint>"),
            (self.reward.source != "sim" or self.robot is None or self.robot.type == "widowx_sim",
             "--reward.source=sim needs --robot.type=widowx_sim (a real arm has no simulator to ask)"),
            (self.reward.source != "person_in_sim" or self.robot is None or self.robot.type == "widowx_sim",
             "--reward.source=person_in_sim stands in for the person in sim: on a real arm use "
             "--reward.source=label (you answer)"),
        ]  # fmt: skip
        for ok, msg in checks:
            if not ok:
                raise FinetuneError(msg)

    def load_policy(self, path: str | Path, overrides: list[str] | None = None) -> None:
        """The offline policy's config from ``path``, with ``--policy.x=y`` style ``overrides``; an override of
        the networks' shape (which the checkpoint's weights fix) is refused in one line."""
        self.policy = PreTrainedConfig.from_pretrained(path, cli_overrides=overrides or [])
        self.policy.pretrained_path = Path(path)
        for key, value in PRESETS[self.preset].items():
            field_name = key.removeprefix("policy.")
            given = any(o.split("=", 1)[0].lstrip("-") == field_name for o in overrides or [])
            if key.startswith("policy.") and not given and hasattr(self.policy, field_name):
                setattr(self.policy, field_name, value)
        if overrides:
            trained = PreTrainedConfig.from_pretrained(path)
            for key in ARCHITECTURE:
                if getattr(trained, key, None) != getattr(self.policy, key, None):
                    raise FinetuneError(
                        f"--policy.{key}={getattr(self.policy, key)} changes the networks {path} was trained with "
                        f"({key}={getattr(trained, key)}): train the offline policy with it (lerobot-train "
                        f"--policy.{key}=...), then fine-tune that checkpoint"
                    )

    @classmethod
    def build(
        cls,
        policy_path: str | Path,
        task: str,
        output_dir: str | Path,
        prior_root: str | Path | None = None,
        policy: dict | None = None,
        env: dict | None = None,
        **fields,
    ) -> FinetuneConfig:
        """A run without a command line: ``FinetuneConfig.build(ckpt, "duck_in_box", "outputs/ft",
        prior_root="data/prior", policy={"actor_lr": 3e-4}, total_trials=100)``."""
        cfg = cls(
            env=ArielWidowXEnvConfig(task=task, **(env or {})),
            prior=DatasetSpec(root=Path(prior_root)) if prior_root is not None else DatasetSpec(),
            output_dir=Path(output_dir),
            **fields,
        )
        cfg.load_policy(policy_path, [f"--{k}={v}" for k, v in (policy or {}).items()])
        return cfg

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]
