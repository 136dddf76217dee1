"""``ariel-dataset``: inspect, check, convert, label, merge and push ARIEL datasets.

    ariel-dataset info --dataset.root=DIR                          per-task episodes, directions, success rates
    ariel-dataset validate --dataset.root=DIR                      check the dataset is usable by the ARIEL policy
    ariel-dataset export-video --dataset.root=DIR --episode=N --output=ep.mp4

The command comes first, its flags (LeRobot's draccus style, ``--flag=value``) after it;
``ariel-dataset COMMAND --help`` lists them.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cli_common import DatasetArgs, DatasetListArgs, UsageError, run
from .inspect import DatasetError

PROG = "ariel-dataset"


@dataclass
class InfoConfig:
    """Per-task episodes, directions and success rates of a dataset."""

    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the dataset to describe

    def validate(self) -> None:
        self.dataset.check()


@dataclass
class ValidateConfig:
    """Check that the ARIEL policy can use a dataset (rewards, done flags, task table, no NaN)."""

    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the dataset to check (only read)

    def validate(self) -> None:
        self.dataset.check()


@dataclass
class ExportVideoConfig:
    """One episode's camera frames as an .mp4 or .gif."""

    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the dataset to read
    episode: int = 0  # the episode index
    camera: str | None = None  # the camera feature, e.g. observation.images.top (none: the first one)
    output: Path | None = None  # the video to write: .mp4 or .gif

    def validate(self) -> None:
        self.dataset.check()
        if self.output is None or self.output.suffix not in (".mp4", ".gif"):
            raise UsageError(f"--output must end in .mp4 or .gif, got {self.output}")


@dataclass
class ConvertRoboverseConfig:
    """The paper's original .npy trajectory files to a LeRobotDataset."""

    input: Path | None = None  # the .npy trajectory file
    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the dataset to write (must not exist)
    task_map: str | None = None  # TASK_IDX=task,... (a registry task, or 'task string:forward|backward')
    fps: int = 24  # frames per second of the trajectories
    # your own tasks: a YAML file in the format of configs/tasks.yaml, extending the bundled registry
    registry: Path | None = None

    def validate(self) -> None:
        if self.input is None:
            raise UsageError("--input is required (the .npy trajectory file)")
        self.dataset.check()
        if not self.task_map:
            raise UsageError("--task_map is required: TASK_IDX=task,...")


@dataclass
class ConvertMinariConfig:
    """A (local) Minari dataset to a LeRobotDataset."""

    minari_id: str | None = None  # the Minari dataset id, e.g. ariel/duck-v0
    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the dataset to write (must not exist)
    task: str | None = None  # a registry task, or 'task string:forward|backward'
    fps: int = 24  # frames per second of the episodes
    # your own tasks: a YAML file in the format of configs/tasks.yaml, extending the bundled registry
    registry: Path | None = None

    def validate(self) -> None:
        if not self.minari_id:
            raise UsageError("--minari_id is required (a Minari dataset id, e.g. ariel/duck-v0)")
        self.dataset.check()
        if not self.task:
            raise UsageError("--task is required: a registry task, or 'task string:forward|backward'")


@dataclass
class LabelRewardsConfig:
    """next.reward/next.done from one success label per episode, into a new dataset."""

    # --dataset.root: the recorded demos without rewards (only read)
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    output: DatasetArgs = field(default_factory=DatasetArgs)  # --output.root: the labelled dataset (must not exist)
    labels: Path | None = None  # JSON {episode: 0/1} or lines 'EPISODE LABEL'
    interactive: bool = False  # true: ask for each episode instead of reading --labels
    # the direction of each task that is not a registry task: '{"put the cup on the saucer": forward}'
    directions: dict[str, str] = field(default_factory=dict)
    # your own tasks: a YAML file in the format of configs/tasks.yaml, extending the bundled registry
    registry: Path | None = None
    # true: also write s' columns (observation.next_*, images too) for lerobot-train --policy.next_observations=columns
    next_observations: bool = False

    def validate(self) -> None:
        self.dataset.check()
        self.output.check("output")
        if (self.labels is None) == (not self.interactive):
            raise UsageError("give one of --labels=FILE and --interactive=true")
        for task, direction in self.directions.items():
            if direction not in ("forward", "backward"):
                raise UsageError(f"--directions: {task!r} must be forward or backward, not {direction!r}")


@dataclass
class MergeConfig:
    """Prior data plus demos into one dataset (fps and robot type checked, task tables merged)."""

    dataset: DatasetListArgs = field(default_factory=DatasetListArgs)  # --dataset.roots='[a,b]': the datasets to merge
    output: DatasetArgs = field(default_factory=DatasetArgs)  # --output.root: the merged dataset (must not exist)
    drop_unshared: bool = False  # true: drop the features that not every dataset has

    def validate(self) -> None:
        if not self.dataset.roots:
            raise UsageError("--dataset.roots is required: the datasets to merge, e.g. '[data/prior,data/demos]'")
        self.output.check("output")


@dataclass
class PushConfig:
    """To the Hugging Face Hub, with a dataset card listing tasks and directions."""

    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root and --dataset.repo_id=user_or_org/name
    private: bool = False  # true: a private Hub dataset
    license: str = "apache-2.0"  # the dataset card's license
    branch: str | None = None  # a Hub branch (none: main)

    def validate(self) -> None:
        self.dataset.check()


def _info(cfg: InfoConfig) -> int:
    from .inspect import load, summary_table, validate

    ds = load(cfg.dataset.root, cfg.dataset.repo_id)
    summaries = validate(ds)
    print(f"{cfg.dataset.root}: {ds.num_episodes} episodes, {ds.num_frames} frames, {ds.fps} fps")
    print(summary_table(summaries))
    return 0


def _validate(cfg: ValidateConfig) -> int:
    from .inspect import load, validate

    ds = load(cfg.dataset.root, cfg.dataset.repo_id)
    summaries = validate(ds)
    print(f"ok: {cfg.dataset.root} is usable by ARIEL ({ds.num_episodes} episodes, {len(summaries)} tasks)")
    return 0


def _export_video(cfg: ExportVideoConfig) -> int:
    from .export import export_episode
    from .inspect import load

    ds = load(cfg.dataset.root, cfg.dataset.repo_id)
    n = export_episode(ds, cfg.episode, cfg.output, cfg.camera)
    print(f"wrote {n} frames of episode {cfg.episode} to {cfg.output}")
    return 0


def _convert_roboverse(cfg: ConvertRoboverseConfig) -> int:
    from .roboverse import convert_roboverse, parse_task_map

    root = cfg.dataset.root
    n = convert_roboverse(cfg.input, root, parse_task_map(cfg.task_map, cfg.registry), cfg.dataset.repo_id,
                           cfg.fps)  # fmt: skip
    print(f"converted {n} trajectories from {cfg.input} into {root}")
    return 0


def _convert_minari(cfg: ConvertMinariConfig) -> int:
    from .minari_convert import convert_minari

    n = convert_minari(cfg.minari_id, cfg.dataset.root, cfg.task, cfg.dataset.repo_id, cfg.fps, cfg.registry)
    print(f"converted {n} Minari episodes of {cfg.minari_id} into {cfg.dataset.root}")
    return 0


def _label_rewards(cfg: LabelRewardsConfig) -> int:
    from .inspect import load
    from .label_rewards import ask_labels, label_rewards, read_labels

    ds = load(cfg.dataset.root, cfg.dataset.repo_id)
    if cfg.interactive:
        hf = ds.hf_dataset.with_format("numpy")
        ep, ti = np.asarray(hf["episode_index"]), np.asarray(hf["task_index"])
        tasks = list(ds.meta.tasks.index)
        eps = [(int(e), tasks[int(ti[ep == e][0])], int(np.sum(ep == e))) for e in np.unique(ep)]
        labels = ask_labels(eps)
    else:
        labels = read_labels(cfg.labels)
    label_rewards(ds, cfg.output.root, labels, cfg.directions, cfg.output.repo_id, cfg.registry, cfg.next_observations)
    n = sum(labels.values())
    print(f"labelled {len(labels)} episodes ({n} successes) into {cfg.output.root}")
    return 0


def _merge(cfg: MergeConfig) -> int:
    from .merge import merge

    n = merge(cfg.dataset.roots, cfg.output.root, cfg.output.repo_id, cfg.drop_unshared)
    print(f"merged {len(cfg.dataset.roots)} datasets into {cfg.output.root}: {n} episodes")
    return 0


def _push(cfg: PushConfig) -> int:
    from .push import push

    push(cfg.dataset.root, cfg.dataset.repo_id, cfg.private, cfg.license, cfg.branch)
    print(f"pushed {cfg.dataset.root} to https://huggingface.co/datasets/{cfg.dataset.repo_id}")
    return 0


COMMANDS: dict[str, tuple[type, Callable[..., int]]] = {
    "info": (InfoConfig, _info),
    "validate": (ValidateConfig, _validate),
    "export-video": (ExportVideoConfig, _export_video),
    "convert-roboverse": (ConvertRoboverseConfig, _convert_roboverse),
    "convert-minari": (ConvertMinariConfig, _convert_minari),
    "label-rewards": (LabelRewardsConfig, _label_rewards),
    "merge": (MergeConfig, _merge),
    "push": (PushConfig, _push),
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    title = __doc__.splitlines()[0].replace("``", "")
    lines = [f"usage: {PROG} COMMAND [--flag=value ...]", "", title, "", "commands:"]
    lines += [f"  {name:{width}}  {cls.__doc__.strip()}" for name, (cls, _) in COMMANDS.items()]
    lines += ["", f"`{PROG} COMMAND --help` lists the command's flags."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if not argv or argv[0] not in COMMANDS:
        given = f"unknown command {argv[0]!r}" if argv else "no command given"
        print(f"{PROG}: error: {given}; choose one of {', '.join(COMMANDS)} ({PROG} --help)", file=sys.stderr)
        return 2
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    config_class, command = COMMANDS[argv[0]]
    description = f"{PROG} {argv[0]}: {config_class.__doc__.strip()}"
    return run(
        PROG, config_class, command, argv[1:], description, errors=(DatasetError,), usage_prog=f"{PROG} {argv[0]}"
    )


if __name__ == "__main__":
    sys.exit(main())
