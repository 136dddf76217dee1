"""``meta/ariel_tasks.json``: every task string of a dataset with its direction, object, container and reverse.

Stored beside LeRobot's own metadata so that any consumer can tell forward from backward tasks
without this package.
"""

from __future__ import annotations

import json
from pathlib import Path

from .tasks import TaskRegistry

TASK_TABLE_FILE = "meta/ariel_tasks.json"


def write_task_table(root: str | Path, registry: TaskRegistry, tasks: list[str]) -> Path:
    """Write the task table for ``tasks`` (names) and their reverses into the dataset at ``root``."""
    table = registry.to_dict()
    keep = set()
    for name in tasks:
        t = registry.tasks[name]
        keep.update({t.description, registry.tasks[t.reverse].description})
    path = Path(root) / TASK_TABLE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({k: v for k, v in table.items() if k in keep}, indent=2, sort_keys=True))
    return path


def read_task_table(root: str | Path) -> dict[str, dict]:
    path = Path(root) / TASK_TABLE_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: this is not an ARIEL dataset (or it predates the task table)")
    return json.loads(path.read_text())
