"""Prior-data collection throughput: ``ariel-collect`` end to end beside LeRobot's bare writer.

    python benchmarks/collect_benchmark.py --trajectories_per_task 64 [--workers 2]

Runs ``ariel-collect``'s collection (``lerobot_ariel.collect.collect``: simulation, scripted policy and
writing, the training tasks by default, in parallel) and then,
in the same run, writes the same frames again with nothing but LeRobot's
``add_frame`` + ``save_episode`` (one process) as the reference rate of the dataset writer itself.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def bare_writer_rate(src_root: Path, repo_id: str, max_episodes: int) -> tuple[int, float]:
    import datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.dataset_schema import FPS
    from lerobot_ariel.dataset_schema import SIM_ROBOT_TYPE as ROBOT_TYPE

    datasets.disable_progress_bars()
    src = LeRobotDataset(repo_id, root=src_root)
    feats = {
        k: v
        for k, v in src.meta.features.items()
        if k not in ("timestamp", "frame_index", "episode_index", "index", "task_index")
    }
    episodes = []
    hf = src.hf_dataset.with_format("numpy")
    ep_index = np.asarray(hf["episode_index"])
    for ep in range(min(max_episodes, src.num_episodes)):
        rows = np.nonzero(ep_index == ep)[0]
        frames = []
        for i in rows:
            item = src[int(i)]
            frame = {k: item[k].numpy() for k in feats if k != "observation.images.top"}
            frame["observation.images.top"] = (
                (item["observation.images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            )
            frame["next.done"] = frame["next.done"].reshape(1).astype(bool)
            frame["next.reward"] = frame["next.reward"].reshape(1).astype(np.float32)
            frame["task"] = item["task"]
            frames.append(frame)
        episodes.append(frames)
    out = Path(tempfile.mkdtemp()) / "bare"
    dst = LeRobotDataset.create(
        repo_id=repo_id + "-bare",
        fps=FPS,
        features=feats,
        root=out,
        robot_type=ROBOT_TYPE,
        use_videos=False,
        image_writer_threads=4,
    )
    n = 0
    t = time.perf_counter()
    for frames in episodes:
        for f in frames:
            dst.add_frame(f)
        dst.save_episode()
        n += len(frames)
    dst.finalize()
    dt = time.perf_counter() - t
    shutil.rmtree(out.parent)
    return n, n / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="train", help="forward tasks: a split (train, test, all) or task names")
    ap.add_argument("--trajectories_per_task", type=int, default=64)
    ap.add_argument("--steps", type=int, default=30, help="steps per trajectory (paper: 30)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--bare_episodes", type=int, default=400, help="episodes re-written by the bare writer")
    ap.add_argument("--root", type=Path, default=None, help="measure an existing ariel-collect dataset instead")
    args = ap.parse_args()
    import json

    tmp = None
    root = args.root
    if root is None:
        from lerobot_ariel.cli_common import task_names
        from lerobot_ariel.collect import CollectionConfig, check_tasks, collect
        from lerobot_ariel.tasks import default_registry

        tmp = Path(tempfile.mkdtemp())
        root = tmp / "prior"
        tasks = check_tasks(task_names(args.tasks, default_registry(), forward_only=True))
        collect(CollectionConfig(repo_id="local/bench", root=root, tasks=tasks, steps=args.steps,
                                 trajectories_per_task=args.trajectories_per_task, workers=args.workers))  # fmt: skip
    report = json.loads((root / "meta" / "ariel_collection.json").read_text())
    repo_id = report["config"]["repo_id"]
    n, rate = bare_writer_rate(root, repo_id, args.bare_episodes)
    print(
        f"\nariel-collect end to end: {report['frames']} frames in {report['seconds']:.0f} s = "
        f"{report['frames'] / report['seconds']:.0f} frames/s ({report['config']['workers']} workers)"
    )
    print(f"LeRobot bare add_frame + save_episode, same frames, 1 process: {n} frames at {rate:.0f} frames/s")
    if tmp is not None:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
