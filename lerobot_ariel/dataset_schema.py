"""The LeRobotDataset schema of ARIEL data, and the task table stored beside it.

Frame features: ``observation.images.<camera>`` (HxWx3, image or video), ``observation.state``
(16-D robot state), ``observation.environment_state`` (object and container poses), ``action``
(7-D), ``next.reward`` (0/1 after the action), ``next.done`` (True on the last frame of a
trajectory), and the task string. One trajectory is one episode. Optionally (``ariel-collect
--next-observations``) ``observation.next_state`` and ``observation.next_environment_state``, the
state after the action, so that state-based training reads (s, s') from one row.

``meta/ariel_tasks.json`` maps every task string of the dataset to its direction, object,
container and paired reverse task, so that any consumer can tell forward from backward tasks
without this package.
"""

from __future__ import annotations

import json
from pathlib import Path

from .envs.configuration_ariel_widowx import ENV_STATE_DIM
from .envs.widowx_env import ACTION_NAMES
from .sim.robot import STATE_NAMES
from .tasks import TaskRegistry

TASK_TABLE_FILE = "meta/ariel_tasks.json"
REWARD = "next.reward"
DONE = "next.done"


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


NEXT_STATE_KEYS = ("observation.state", "observation.environment_state")


def next_key(key: str) -> str:
    """The column holding the observation after the action: ``observation.next_state`` etc.

    An ``observation.`` key, so LeRobot's processors keep and normalise it like any state input."""
    return key.replace("observation.", "observation.next_", 1)


def is_next_key(key: str) -> bool:
    return key.startswith("observation.next_")


def features(
    image_size: int, cameras: tuple[str, ...] = ("top",), use_videos: bool = False, next_observations: bool = False
) -> dict:
    feats = {
        image_key(cam): {
            "dtype": "video" if use_videos else "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        }
        for cam in cameras
    }
    feats.update(
        {
            "observation.state": {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": list(STATE_NAMES)},
            "observation.environment_state": {"dtype": "float32", "shape": (ENV_STATE_DIM,), "names": None},
            "action": {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
            REWARD: {"dtype": "float32", "shape": (1,), "names": None},
            DONE: {"dtype": "bool", "shape": (1,), "names": None},
        }
    )
    if next_observations:  # s' stored beside s: state-based training then needs no delta-index queries
        for key in NEXT_STATE_KEYS:
            feats[next_key(key)] = dict(feats[key])
    return feats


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
