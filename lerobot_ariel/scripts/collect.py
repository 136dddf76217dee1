"""``ariel-collect``: reset-free scripted collection of multi-task prior data into a LeRobotDataset.

Each forward task and its backward task are practised by the noisy scripted policy in one scene,
switching direction on success, with an external reset every ``--external-reset-every``
trajectories; failed trajectories are kept. Tasks are split over ``--workers`` processes whose
shards are merged into one dataset. Per-task success rates are printed at the end and stored in
``meta/ariel_collection.json``; the task table (direction, object, container, reverse task of each
task string) in ``meta/ariel_tasks.json``.

Killed or interrupted, the same command resumes: every finished trajectory is kept (in
``.<root>.partial/`` beside ``--root``) and the final dataset is the uninterrupted run's, frame for frame.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from ..tasks import TaskError, default_registry


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ariel-collect", description=__doc__.splitlines()[0])
    ap.add_argument("--repo-id", default="local/ariel_widowx_prior", help="dataset repo id (for the Hub later)")
    ap.add_argument("--root", type=Path, required=True, help="where to write the dataset (must not exist; "
                    "an interrupted run of the same command resumes)")
    ap.add_argument("--tasks", default="train", help="'train' or comma-separated forward task names/descriptions")
    ap.add_argument("--trajectories-per-task", type=int, default=512, help="per forward and per backward task")
    ap.add_argument("--steps", type=int, default=30, help="steps per trajectory (paper: 30)")
    ap.add_argument("--image-size", type=int, default=48, choices=(48, 64, 128))
    ap.add_argument("--noise", type=float, default=0.1, help="std of the scripted policy's Gaussian action noise")
    ap.add_argument("--external-reset-every", type=int, default=10, help="external reset every K trajectories")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="collection processes")
    ap.add_argument("--video", action="store_true", help="store camera frames as video instead of images")
    ap.add_argument(
        "--no-images", action="store_true", help="state-only data (no camera frames): for state-based training, faster"
    )
    ap.add_argument(
        "--no-align-yaw",
        action="store_true",
        help="the paper's scripted policy: never turn the gripper to the object's narrow side (fewer grasps)",
    )
    ap.add_argument(
        "--wrong-place-prob",
        type=float,
        default=0.0,
        help="fraction of trajectories that carry the object to the wrong place (sub-optimal data that "
        "offline RL should improve on)",
    )
    ap.add_argument(
        "--next-observations",
        action="store_true",
        help="also store the state after each action (observation.next_*): state-based lerobot-train then "
        "reads (s, s') from one row, ~8x faster (--policy.next_observations=columns)",
    )
    ap.add_argument("--seed", type=int, default=0)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from ..collect import CollectionConfig, collect

    for name in ("trajectories_per_task", "steps", "external_reset_every", "workers"):
        if getattr(args, name) < 1:
            print(f"ariel-collect: error: --{name.replace('_', '-')} must be at least 1", file=sys.stderr)
            return 2
    if not 0.0 <= args.wrong_place_prob <= 1.0:
        print("ariel-collect: error: --wrong-place-prob must be in [0, 1]", file=sys.stderr)
        return 2
    registry = default_registry()
    tasks = registry.names(split="train", direction="forward") if args.tasks == "train" else args.tasks.split(",")
    import datasets

    datasets.disable_progress_bars()
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    cfg = CollectionConfig(
        repo_id=args.repo_id,
        root=args.root,
        tasks=[t.strip() for t in tasks],
        trajectories_per_task=args.trajectories_per_task,
        steps=args.steps,
        image_size=args.image_size,
        noise=args.noise,
        external_reset_every=args.external_reset_every,
        workers=args.workers,
        seed=args.seed,
        use_videos=args.video,
        with_images=not args.no_images,
        align_yaw=not args.no_align_yaw,
        next_observations=args.next_observations,
        wrong_place_prob=args.wrong_place_prob,
    )
    try:
        report = collect(cfg)
    except (TaskError, FileExistsError) as e:
        print(f"ariel-collect: error: {e}", file=sys.stderr)
        return 2
    print("\n| task | direction | trajectories | success rate |\n|---|---|---:|---:|")
    for name, stats in report.per_task.items():
        t = registry.tasks[name]
        print(f"| {t.description} | {t.direction} | {stats.trajectories} | {stats.success_rate:.2f} |")
    total = sum(s.trajectories for s in report.per_task.values())
    mean = sum(s.successes for s in report.per_task.values()) / max(total, 1)
    print(f"| mean | | {total} | {mean:.2f} |")
    print(
        f"\n{report.frames} frames in {report.seconds:.0f} s ({report.frames / report.seconds:.0f} frames/s), "
        f"{report.external_resets} external resets; dataset at {args.root}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
