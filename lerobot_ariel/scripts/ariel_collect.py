"""``ariel-collect``: reset-free scripted collection of multi-task prior data into a LeRobotDataset.

    ariel-collect --dataset.root=data/prior [--tasks=train] [--trajectories_per_task=512] [--workers=2]
    ariel-collect --dataset.root=data/mine --registry=my_tasks.yaml --tasks=crate_in_bowl   # your own tasks

Each forward task and its backward task are practised by the noisy scripted policy in one scene,
switching direction on success, with an external reset every ``--external_reset_every``
trajectories; failed trajectories are kept. Tasks are split over ``--workers`` processes whose
shards are merged into one dataset. Per-task success rates are printed at the end and stored in
``meta/ariel_collection.json``; the task table (direction, object, container, reverse task of each
task string) in ``meta/ariel_tasks.json``.

Killed or interrupted, the same command resumes: every finished trajectory is kept (in
``.<root>.partial/`` beside ``--dataset.root``) and the final dataset is the uninterrupted run's, frame for frame.
"""

from __future__ import annotations

import logging
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..cli_common import DatasetArgs, UsageError, at_least, run, task_names
from ..tasks import TaskError, load_registry

PROG = "ariel-collect"


@dataclass
class CollectConfig:
    """What to collect, and how (the fields of lerobot_ariel.collect.CollectionConfig)."""

    # --dataset.root: where to write the dataset (must not exist; an interrupted run of the same command resumes)
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    tasks: str = "train"  # forward tasks: a split (train, test, all) or comma-separated task names/descriptions
    # your own objects, containers and pairs: a YAML file in the format of configs/tasks.yaml that EXTENDS the
    # bundled registry (as --env.registry of lerobot-eval and ariel-finetune); its tasks go into the task table
    registry: Path | None = None
    trajectories_per_task: int = 512  # per forward and per backward task
    steps: int = 30  # steps per trajectory (paper: 30)
    image_size: int = 48  # camera frame size in pixels: 48, 64 or 128
    noise: float = 0.1  # std of the scripted policy's Gaussian action noise
    external_reset_every: int = 10  # an external reset of the scene every K trajectories of a task pair
    workers: int = os.cpu_count() or 1  # collection processes
    seed: int = 0  # random seed (the same seed and flags give the same dataset)
    use_videos: bool = False  # store camera frames as video instead of images
    with_images: bool = True  # false: state-only data (no camera frames), for state-based training, faster
    align_yaw: bool = True  # false: the paper's scripted policy, which never turns the gripper (fewer grasps)
    # also store the state after each action (observation.next_*): state-based lerobot-train then reads (s, s')
    # from one row, ~8x faster (--policy.next_observations=columns)
    next_observations: bool = False
    # fraction of trajectories that carry the object to the wrong place (sub-optimal data offline RL should beat)
    wrong_place_prob: float = 0.0

    def validate(self) -> None:
        self.dataset.check()
        at_least(1, trajectories_per_task=self.trajectories_per_task, steps=self.steps,
                 external_reset_every=self.external_reset_every, workers=self.workers)  # fmt: skip
        if self.image_size not in (48, 64, 128):
            raise UsageError(f"--image_size must be 48, 64 or 128, not {self.image_size}")
        if not 0.0 <= self.wrong_place_prob <= 1.0:
            raise UsageError("--wrong_place_prob must be in [0, 1]")


def collect_command(args: CollectConfig) -> int:
    from ..collect import CollectionConfig, collect

    registry = load_registry(args.registry)
    tasks = task_names(args.tasks, registry, forward_only=True)
    import datasets

    datasets.disable_progress_bars()
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    cfg = CollectionConfig(
        repo_id=args.dataset.repo_id,
        root=args.dataset.root,
        tasks=tasks,
        trajectories_per_task=args.trajectories_per_task,
        steps=args.steps,
        image_size=args.image_size,
        noise=args.noise,
        external_reset_every=args.external_reset_every,
        workers=args.workers,
        seed=args.seed,
        use_videos=args.use_videos,
        with_images=args.with_images,
        align_yaw=args.align_yaw,
        next_observations=args.next_observations,
        wrong_place_prob=args.wrong_place_prob,
        registry=None if args.registry is None else str(args.registry),
    )
    report = collect(cfg)
    print("\n| task | direction | trajectories | success rate |\n|---|---|---:|---:|")
    for name, stats in report.per_task.items():
        t = registry.tasks[name]
        print(f"| {t.description} | {t.direction} | {stats.trajectories} | {stats.success_rate:.2f} |")
    total = sum(s.trajectories for s in report.per_task.values())
    mean = sum(s.successes for s in report.per_task.values()) / max(total, 1)
    print(f"| mean | | {total} | {mean:.2f} |")
    print(
        f"\n{report.frames} frames in {report.seconds:.0f} s ({report.frames / report.seconds:.0f} frames/s), "
        f"{report.external_resets} external resets; dataset at {args.dataset.root}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, CollectConfig, collect_command, argv, __doc__, errors=(TaskError, FileExistsError))


if __name__ == "__main__":
    sys.exit(main())
