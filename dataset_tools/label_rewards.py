"""Sparse rewards for recorded demos (e.g. from ``lerobot-record``, which writes none).

The paper's "reward query": one success label per episode, asked at the end of each trajectory.
A successful episode gets ``next.reward = 1`` on its last two frames; every episode gets
``next.done = True`` on its last frame. Two, because a recording holds no observation after its last
action: the last frame's s' is padding, which the critic leaves out, so the transition that shows the critic
the success is the one into the last recorded observation, the frame before (the label says the scene at
the end is a success, and the last action keeps its reward for readers of the reward column).
With ``next_observations`` every observation also gets its ``observation.next_*`` column (state and camera
images), so ``lerobot-train --policy.next_observations=columns`` reads s' without delta-index queries and the
prior data's s' columns survive a merge. s' is the next frame of the same episode; the last frame, which a
recording has nothing after, repeats its own observation: an absorbing end, so its labelled transition reaches
the critic too.
The result is a new dataset (the source is only read),
with stats recomputed and the task table written. A recording of a ``widowx``/``widowx_sim`` robot
(``lerobot-record``) names its state and action values like robot features (``ee_x.pos``, ``ee_x.vel``);
the result carries the schema's names (``ee.x``, ``delta_x``), so it merges with the prior data.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lerobot_ariel.dataset_schema import (
    ACTION,
    ACTION_NAMES,
    DONE,
    REWARD,
    ROBOT_ACTION_NAMES,
    ROBOT_STATE_NAMES,
    STATE,
    STATE_NAMES,
    is_next_key,
    next_key,
)
from lerobot_ariel.task_table import TASK_TABLE_FILE

from .inspect import DatasetError
from .task_rows import resolve_registry, task_row


def read_labels(path: Path) -> dict[int, bool]:
    """``{"0": 1, "3": 0}`` JSON, or text lines ``EPISODE LABEL`` with LABEL in 1/0/yes/no/success/failure."""
    if not path.exists():
        raise DatasetError(f"labels file {path} does not exist")
    text = path.read_text()
    truth = {"1": True, "0": False, "yes": True, "no": False, "y": True, "n": False, "success": True,
             "failure": False, "true": True, "false": False}  # fmt: skip
    try:
        raw = json.loads(text)
        items = list(raw.items())
    except json.JSONDecodeError:
        items = [line.split() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    out = {}
    for item in items:
        if len(item) != 2:
            raise DatasetError(f"labels file {path}: cannot read {' '.join(map(str, item))!r}; use 'EPISODE LABEL'")
        ep, label = item
        key = str(label).strip().lower()
        if key not in truth:
            raise DatasetError(f"labels file {path}: label {label!r} of episode {ep} is not one of 1/0/yes/no")
        try:
            out[int(ep)] = truth[key]
        except ValueError as e:
            raise DatasetError(f"labels file {path}: {ep!r} is not an episode index") from e
    return out


def ask_labels(episodes: list[tuple[int, str, int]], ask: Callable[[str], str] = input) -> dict[int, bool]:
    """Ask a person, episode by episode (the reward query)."""
    out = {}
    for ep, task, n in episodes:
        while True:
            answer = ask(f"episode {ep} ({task!r}, {n} frames): success? [y/n] ").strip().lower()
            if answer in ("y", "yes", "1", "n", "no", "0"):
                out[ep] = answer in ("y", "yes", "1")
                break
    return out


def task_table(tasks: list[str], directions: dict[str, str], registry=None) -> dict[str, dict]:
    table, unknown = {}, []
    registry = resolve_registry(registry)  # a bad --registry file is its own error, not "unknown tasks"
    for task in tasks:
        try:
            table[task] = task_row(task, directions.get(task), registry)[1]
        except DatasetError:
            unknown.append(task)
    if unknown:
        raise DatasetError(
            f"tasks {unknown} are not registry tasks; give their direction: --directions='{{TASK: forward}}'"
        )
    return table


def label_rewards(ds, output: Path, labels: dict[int, bool], directions: dict[str, str], repo_id: str, registry=None,
                  next_observations: bool = False):  # fmt: skip
    from lerobot.datasets.dataset_tools import add_features, recompute_stats

    if REWARD in ds.meta.features or DONE in ds.meta.features:
        raise DatasetError(f"{ds.root} already has {REWARD}/{DONE}; nothing to label")
    if output.exists():
        raise DatasetError(f"{output} already exists; choose another --output.root or remove it")
    missing = sorted(set(range(ds.num_episodes)) - set(labels))
    if missing:
        raise DatasetError(f"no label for episode(s) {missing[:10]}{' ...' if len(missing) > 10 else ''}")
    extra = sorted(set(labels) - set(range(ds.num_episodes)))
    if extra:
        raise DatasetError(
            f"labels for episode(s) {extra[:10]} that the dataset does not have (0..{ds.num_episodes - 1})"
        )
    table = task_table(list(ds.meta.tasks.index), directions, registry)
    episode = np.asarray(ds.hf_dataset.with_format("numpy")["episode_index"]).reshape(-1)
    last = np.r_[episode[1:] != episode[:-1], True]
    before_last = np.r_[last[1:], False] & ~last  # the next frame ends the same episode
    reward = np.zeros((len(episode), 1), dtype=np.float32)
    for frames in (last, before_last):  # the transition into the last recorded observation, and the last one
        reward[frames, 0] = [float(labels[int(e)]) for e in episode[frames]]
    done = last.reshape(-1, 1)
    added = {
        REWARD: (reward, {"dtype": "float32", "shape": (1,), "names": None}),
        DONE: (done, {"dtype": "bool", "shape": (1,), "names": None}),
    }
    if next_observations:
        added.update(next_observation_columns(ds, last))
    new = add_features(ds, added, output_dir=output, repo_id=repo_id)
    recompute_stats(new)
    _schema_names(output)
    (output / TASK_TABLE_FILE).write_text(json.dumps(table, indent=2, sort_keys=True))
    return new


def next_observation_columns(ds, last: np.ndarray) -> dict[str, tuple[np.ndarray, dict]]:
    """``observation.next_*`` of every observation feature: the next frame's value, the frame's own on the last."""
    keys = [k for k in ds.meta.features if k.startswith("observation.") and not is_next_key(k)]
    present = [next_key(k) for k in keys if next_key(k) in ds.meta.features]
    if present:
        raise DatasetError(f"{ds.root} already has {present}; leave out --next_observations=true")
    videos = [k for k in keys if ds.meta.features[k]["dtype"] == "video"]
    if videos:
        raise DatasetError(
            f"{ds.root} stores {videos} as video, which a column of s' cannot hold: record with "
            "--dataset.video=false, or leave out --next_observations=true and train with "
            "--policy.next_observations=delta"
        )
    following = np.arange(len(last)) + ~last  # the next frame, or the frame itself where its episode ends
    raw = ds.hf_dataset.with_format("arrow")  # images as their stored PNG bytes: copied, not decoded
    columns = {}
    for key in keys:
        ft = ds.meta.features[key]
        if ft["dtype"] == "image":
            values = np.empty(len(last), dtype=object)
            values[:] = raw[key].to_pylist()
        else:
            values = np.asarray(ds.hf_dataset.with_format("numpy")[key]).reshape(len(last), *ft["shape"])
        columns[next_key(key)] = (values[following], dict(ft))
    return columns


ROBOT_TO_SCHEMA = {
    STATE: (list(ROBOT_STATE_NAMES), list(STATE_NAMES)),
    next_key(STATE): (list(ROBOT_STATE_NAMES), list(STATE_NAMES)),
    ACTION: (list(ROBOT_ACTION_NAMES), list(ACTION_NAMES)),
}


def _schema_names(root: Path) -> None:
    """Robot feature names to the schema's, in ``meta/info.json`` (the values are the same, in the same order)."""
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    changed = False
    for key, (robot_names, schema_names) in ROBOT_TO_SCHEMA.items():
        ft = info["features"].get(key)
        if ft is not None and ft.get("names") == robot_names:
            ft["names"] = schema_names
            changed = True
    if changed:
        tmp = info_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(info, indent=4))
        tmp.replace(info_path)
