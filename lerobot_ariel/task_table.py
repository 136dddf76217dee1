"""``meta/ariel_tasks.json``: every task string of a dataset with its direction, object, container and reverse.

Stored beside LeRobot's own metadata so that any consumer can tell forward from backward tasks
without this package.

LeRobot's own tools do not carry the file: every ``lerobot-edit-dataset`` operation that writes a new
dataset directory (``delete_episodes``, ``split``, ``merge``, ``remove_feature``,
``convert_image_to_video``) starts it with a fresh ``meta/`` and copies only LeRobot's files. Nor is there a
place in LeRobot's metadata that they all carry: ``meta/info.json`` is read into a fixed dataclass that drops
unknown keys, and ``meta/tasks.parquet`` is rebuilt with its ``task_index`` column only by delete, split and
merge. What every one of them keeps is the task strings. :func:`read_task_table` therefore takes the file
where it is and rebuilds what it lacks from the task strings and the task registry; only a task that is in
neither (a recorded task labelled with ``--directions``, or one renamed by ``modify_tasks``) is an error.
"""

from __future__ import annotations

import json
from pathlib import Path

from .dataset_schema import BACKWARD, FORWARD
from .errors import ArielError
from .tasks import TaskRegistry, default_registry

TASK_TABLE_FILE = "meta/ariel_tasks.json"
TASKS_FILE = "meta/tasks.parquet"  # LeRobot's task strings (index "task") and their task_index


class TaskTableError(ArielError):
    """A dataset whose tasks' directions cannot be told; the message says which tasks and what to do."""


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


def stored_task_table(root: str | Path) -> dict[str, dict] | None:
    """The dataset's ``meta/ariel_tasks.json`` as it is, or None when there is none."""
    path = Path(root) / TASK_TABLE_FILE
    try:
        table = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise TaskTableError(f"{path} is not readable JSON ({e}); remove it or copy it again") from e
    if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
        raise TaskTableError(f"{path} is not a task table (task string -> {{direction, ...}}); remove or replace it")
    bad = [t for t, row in table.items() if row.get("direction") not in (FORWARD, BACKWARD)]
    if bad:
        raise TaskTableError(f"{path}: task(s) {bad} have no direction '{FORWARD}' or '{BACKWARD}'; fix their rows")
    return table


def dataset_tasks(root: str | Path) -> list[str]:
    """The dataset's task strings in task_index order, read from ``meta/tasks.parquet`` (no LeRobot needed)."""
    import pandas as pd

    path = Path(root) / TASKS_FILE
    try:
        df = pd.read_parquet(path)
    except FileNotFoundError as e:
        raise TaskTableError(f"{Path(root)} has no {TASKS_FILE}: it is not a LeRobotDataset") from e
    if "task_index" in df.columns:
        df = df.sort_values("task_index")
    return [str(t) for t in df.index]


def read_task_table(
    root: str | Path, tasks: list[str] | None = None, registry: TaskRegistry | None = None
) -> dict[str, dict]:
    """The task table of the dataset at ``root``: task string -> direction, object, container, reverse, ...

    Rows come from ``meta/ariel_tasks.json`` where it has them (all of its rows are kept), else from the task
    registry for registry tasks (each with its reverse task's row, as :func:`write_task_table` writes them),
    so a dataset edited by LeRobot's tools, which drop the file, still has its directions. ``tasks``: the
    dataset's task strings, read from ``meta/tasks.parquet`` when not given. Raises :class:`TaskTableError`
    naming every task string that is in neither.
    """
    root = Path(root)
    stored = stored_task_table(root)
    table = dict(stored or {})
    tasks = dataset_tasks(root) if tasks is None else list(tasks)
    missing = [t for t in tasks if t not in table]
    if not missing:
        return table
    known = (registry or default_registry()).to_dict()
    unknown = [t for t in missing if t not in known]
    if unknown:
        where = f"not in its {TASK_TABLE_FILE}" if stored is not None else f"it has no {TASK_TABLE_FILE}"
        raise TaskTableError(
            f"{root}: the direction (forward/backward) of task(s) {unknown} is unknown: they are not registry tasks "
            f"and {where} (LeRobot's lerobot-edit-dataset does not copy it); copy {TASK_TABLE_FILE} from the "
            "dataset this one was made from, or, for recorded demos, give each its direction when labelling them "
            "with `ariel-dataset label-rewards`"
        )
    for t in missing:
        table[t] = known[t]
        table.setdefault(known[t]["reverse"], known[known[t]["reverse"]])
    return table


__all__ = ["TASK_TABLE_FILE", "TaskTableError", "dataset_tasks", "read_task_table", "stored_task_table",
           "write_task_table"]  # fmt: skip
