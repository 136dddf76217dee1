"""Writing a new dataset all or nothing: a failed conversion leaves no half-written directory."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from lerobot_ariel.task_table import TASK_TABLE_FILE

from .inspect import DatasetError


@contextmanager
def new_dataset(root: Path, repo_id: str, fps: int, features: dict, task_table: dict) -> Iterator:
    """A LeRobotDataset being written at ``root`` (which must not exist); finalized, with its task table,
    on success; removed again on any error (only what this call created)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if root.exists():
        raise DatasetError(f"{root} already exists; choose another --dataset.root or remove it")
    ds = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=features, root=root, use_videos=False,
                               image_writer_threads=4)  # fmt: skip
    try:
        yield ds
    except BaseException:
        ds.finalize()
        shutil.rmtree(root, ignore_errors=True)
        raise
    ds.finalize()
    (root / TASK_TABLE_FILE).write_text(json.dumps(task_table, indent=2, sort_keys=True))
