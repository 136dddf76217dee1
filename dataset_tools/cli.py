"""``ariel-dataset``: inspect ARIEL datasets.

ariel-dataset info --root DIR               per-task episodes, directions, success rates
ariel-dataset validate --root DIR           check the dataset is usable by the ARIEL policy
ariel-dataset export-video --root DIR --episode N --output ep.mp4
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from .inspect import DatasetError


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ariel-dataset", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for name, text in (("info", "per-task summary"), ("validate", "check usability by ARIEL")):
        p = sub.add_parser(name, help=text)
        p.add_argument("--root", type=Path, required=True)
        p.add_argument("--repo-id", default="local/dataset")
    p = sub.add_parser("export-video", help="one episode's camera as .mp4 or .gif")
    p.add_argument("--root", type=Path, required=True)
    p.add_argument("--repo-id", default="local/dataset")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--camera", default=None)
    p.add_argument("--output", type=Path, required=True)
    p = sub.add_parser("convert-roboverse", help="the paper's original .npy trajectories to a LeRobotDataset")
    p.add_argument("--input", type=Path, required=True)
    p.add_argument("--root", type=Path, required=True, help="output dataset directory (must not exist)")
    p.add_argument("--repo-id", default="local/roboverse")
    p.add_argument("--task-map", required=True, help="TASK_IDX=task,... (registry task, or 'string:forward')")
    p.add_argument("--fps", type=int, default=24)
    p = sub.add_parser("label-rewards", help="next.reward/next.done from one success label per episode")
    p.add_argument("--root", type=Path, required=True, help="recorded dataset without rewards (only read)")
    p.add_argument("--repo-id", default="local/dataset")
    p.add_argument("--output", type=Path, required=True, help="labelled dataset directory (must not exist)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--labels", type=Path, help="JSON {episode: 0/1} or lines 'EPISODE LABEL'")
    src.add_argument("--interactive", action="store_true", help="ask for each episode")
    p.add_argument("--direction", action="append", default=[], help="'TASK=forward|backward' for non-registry tasks")
    p = sub.add_parser("convert-minari", help="a (local) Minari dataset to a LeRobotDataset")
    p.add_argument("--dataset-id", required=True, help="Minari dataset id, e.g. ariel/duck-v0")
    p.add_argument("--root", type=Path, required=True, help="output dataset directory (must not exist)")
    p.add_argument("--repo-id", default="local/minari")
    p.add_argument("--task", required=True, help="registry task, or 'task string:forward|backward'")
    p.add_argument("--fps", type=int, default=24)
    p = sub.add_parser("push", help="to the Hugging Face Hub, with a dataset card listing tasks and directions")
    p.add_argument("--root", type=Path, required=True)
    p.add_argument("--repo-id", required=True, help="Hub dataset id, user_or_org/name")
    p.add_argument("--private", action="store_true")
    p.add_argument("--license", default="apache-2.0")
    p.add_argument("--branch", default=None)
    p = sub.add_parser("merge", help="prior data plus demos into one dataset")
    p.add_argument("--root", type=Path, action="append", required=True, help="a dataset to merge (repeat)")
    p.add_argument("--output", type=Path, required=True, help="merged dataset directory (must not exist)")
    p.add_argument("--repo-id", default="local/merged")
    p.add_argument("--drop-unshared", action="store_true", help="drop features that not every dataset has")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    from .export import export_episode
    from .inspect import load, summary_table, validate

    try:
        if args.command == "convert-roboverse":
            from .roboverse import convert_roboverse, parse_task_map

            n = convert_roboverse(args.input, args.root, parse_task_map(args.task_map), args.repo_id, args.fps)
            print(f"converted {n} trajectories from {args.input} into {args.root}")
            return 0
        if args.command == "convert-minari":
            from .minari_convert import convert_minari

            n = convert_minari(args.dataset_id, args.root, args.task, args.repo_id, args.fps)
            print(f"converted {n} Minari episodes of {args.dataset_id} into {args.root}")
            return 0
        if args.command == "push":
            from .push import push

            push(args.root, args.repo_id, args.private, args.license, args.branch)
            print(f"pushed {args.root} to https://huggingface.co/datasets/{args.repo_id}")
            return 0
        if args.command == "merge":
            from .merge import merge

            n = merge(args.root, args.output, args.repo_id, args.drop_unshared)
            print(f"merged {len(args.root)} datasets into {args.output}: {n} episodes")
            return 0
        ds = load(args.root, args.repo_id)
        if args.command == "label-rewards":
            from .label_rewards import ask_labels, label_rewards, read_labels

            directions = {}
            for item in args.direction:
                task, _, direction = item.rpartition("=")
                if direction not in ("forward", "backward") or not task:
                    raise DatasetError(f"--direction {item!r} must look like 'TASK=forward' or 'TASK=backward'")
                directions[task] = direction
            if args.interactive:
                hf = ds.hf_dataset.with_format("numpy")
                ep, ti = np.asarray(hf["episode_index"]), np.asarray(hf["task_index"])
                tasks = list(ds.meta.tasks.index)
                eps = [(int(e), tasks[int(ti[ep == e][0])], int(np.sum(ep == e))) for e in np.unique(ep)]
                labels = ask_labels(eps)
            else:
                labels = read_labels(args.labels)
            label_rewards(ds, args.output, labels, directions, args.repo_id)
            n = sum(labels.values())
            print(f"labelled {len(labels)} episodes ({n} successes) into {args.output}")
            return 0
        if args.command == "export-video":
            if args.output.suffix not in (".mp4", ".gif"):
                raise DatasetError(f"--output must end in .mp4 or .gif, got {args.output}")
            n = export_episode(ds, args.episode, args.output, args.camera)
            print(f"wrote {n} frames of episode {args.episode} to {args.output}")
            return 0
        summaries = validate(ds)
    except DatasetError as e:
        print(f"ariel-dataset: error: {e}", file=sys.stderr)
        return 2
    if args.command == "info":
        print(f"{args.root}: {ds.num_episodes} episodes, {ds.num_frames} frames, {ds.fps} fps")
        print(summary_table(summaries))
    else:
        print(f"ok: {args.root} is usable by ARIEL ({ds.num_episodes} episodes, {len(summaries)} tasks)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
