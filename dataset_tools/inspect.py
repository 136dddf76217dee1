"""Checks that a LeRobotDataset is usable by ARIEL, and a per-task summary of it."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_ariel.dataset_schema import DONE, REWARD
from lerobot_ariel.errors import ArielError
from lerobot_ariel.task_table import TaskTableError, read_task_table


class DatasetError(ArielError):
    """A dataset ARIEL cannot use; the message says what to fix."""


@dataclass
class TaskSummary:
    task: str
    direction: str
    episodes: int
    frames: int
    success_rate: float


def load(root: str | Path, repo_id: str = "local/dataset"):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    if not (root / "meta" / "info.json").exists():
        raise DatasetError(f"{root} is not a LeRobotDataset (no meta/info.json)")
    check_local_files(root)
    try:
        return LeRobotDataset(repo_id, root=root)
    except Exception as e:  # LeRobot raises many kinds for broken datasets
        if type(e).__module__.split(".")[0] in ("huggingface_hub", "requests", "httpx"):
            raise DatasetError(
                f"{root} is incomplete: LeRobot did not find all of its files there and tried the Hub "
                f"({type(e).__name__}); copy the whole dataset directory"
            ) from e
        raise DatasetError(f"{root} could not be loaded as a LeRobotDataset: {type(e).__name__}: {e}") from e


def check_local_files(root: Path) -> None:
    """Name the first missing part of a local dataset. LeRobot, missing one, asks the Hub for it instead,
    which offline or for a local-only dataset ends in a network error about some repository."""
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(f"{root}/meta/info.json is not readable JSON: {e}") from e
    parts = [("meta/tasks.parquet file", "its task strings"), ("meta/episodes/ folder", "its episode index"),
             ("data/ folder", "its frames")]  # fmt: skip
    feats = info.get("features") or {}
    videos = sorted(k for k, f in feats.items() if isinstance(f, dict) and f.get("dtype") == "video")
    if videos:
        parts.append(("videos/ folder", f"the frames of {', '.join(videos)}"))
    for part, what in parts:
        if not (root / part.split()[0]).exists():
            raise DatasetError(f"{root} has no {part} ({what}): copy the whole dataset directory, not only part of it")
    if not any((root / "data").rglob("*.parquet")):
        raise DatasetError(f"{root}/data holds no .parquet files: the dataset's frames are missing")


def validate(ds) -> list[TaskSummary]:
    """Raise DatasetError on the first problem; return the per-task summary when all is well."""
    feats = ds.meta.features
    root = Path(ds.root)
    for key in (REWARD, DONE):
        if key not in feats:
            raise DatasetError(
                f"{root}: no '{key}' feature; label rewards first (0/1 next.reward and next.done per frame) "
                "or collect with ariel-collect"
            )
    if "action" not in feats:
        raise DatasetError(f"{root}: no 'action' feature")
    if not any(k.startswith("observation.images.") or k == "observation.environment_state" for k in feats):
        raise DatasetError(f"{root}: needs camera images (observation.images.*) or observation.environment_state")
    tasks = list(ds.meta.tasks.index)
    try:  # meta/ariel_tasks.json, or the registry for registry tasks (LeRobot's edit tools drop the file)
        table = read_task_table(root, tasks)
    except TaskTableError as e:
        raise DatasetError(str(e)) from e
    hf = ds.hf_dataset.with_format("numpy")
    reward = np.asarray(hf[REWARD], dtype=np.float64).reshape(-1)
    done = np.asarray(hf[DONE]).reshape(-1).astype(bool)
    episode = np.asarray(hf["episode_index"]).reshape(-1)
    task_index = np.asarray(hf["task_index"]).reshape(-1)
    if not np.all(np.isfinite(reward)):
        raise DatasetError(f"{root}: '{REWARD}' contains NaN or inf")
    if not np.all(np.isin(reward, (0.0, 1.0))):
        bad = np.unique(reward[~np.isin(reward, (0.0, 1.0))])[:5]
        raise DatasetError(f"{root}: '{REWARD}' must be sparse 0/1, found {bad.tolist()}")
    for key in ("action", "observation.state", "observation.environment_state"):
        if key in feats and not np.all(np.isfinite(np.asarray(hf[key], dtype=np.float64))):
            raise DatasetError(f"{root}: '{key}' contains NaN or inf")
    last = np.r_[episode[1:] != episode[:-1], True]
    if not np.all(done[last]):
        raise DatasetError(f"{root}: '{DONE}' is not True on the last frame of every episode")
    summaries = []
    for t_idx, task in enumerate(tasks):
        eps = np.unique(episode[task_index == t_idx])
        succ = [reward[episode == e].max() > 0 for e in eps]
        summaries.append(
            TaskSummary(
                task=task,
                direction=table[task]["direction"],
                episodes=len(eps),
                frames=int(np.sum(task_index == t_idx)),
                success_rate=float(np.mean(succ)) if succ else 0.0,
            )
        )
    return summaries


def summary_table(summaries: list[TaskSummary]) -> str:
    lines = ["| task | direction | episodes | frames | success rate |", "|---|---|---:|---:|---:|"]
    for s in summaries:
        lines.append(f"| {s.task} | {s.direction} | {s.episodes} | {s.frames} | {s.success_rate:.2f} |")
    return "\n".join(lines)
