"""Convert the paper's original data files (roboverse ``.npy``) into a LeRobotDataset.

Input: ``np.save`` of a list of trajectory dicts with ``observations`` and ``next_observations``
(lists of dicts holding a uint8 HxWx3 ``image`` and a ``state`` vector), ``actions``, ``rewards``,
``terminals``, ``agent_infos`` and ``env_infos`` (dicts holding ``task_idx``). Each trajectory
becomes one episode; ``--task-map`` names the task of each ``task_idx``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_ariel.dataset_schema import DONE, REWARD

from .inspect import DatasetError
from .task_rows import task_row
from .writing import new_dataset

REQUIRED = ("observations", "actions", "rewards", "terminals", "env_infos")


def parse_task_map(text: str) -> dict[int, dict]:
    """``"0=duck_in_bowl,1=take the duck out of the bowl"`` or ``"2=put the cup on the saucer:forward"``."""
    out: dict[int, dict] = {}
    for item in filter(None, (p.strip() for p in text.split(","))):
        if "=" not in item:
            raise DatasetError(f"--task-map entry {item!r} must look like 'TASK_IDX=task'")
        idx, name = item.split("=", 1)
        try:
            key = int(idx)
        except ValueError as e:
            raise DatasetError(f"--task-map entry {item!r}: {idx!r} is not an integer task_idx") from e
        description, row = task_row(name)
        out[key] = {"description": description, **row}
    if not out:
        raise DatasetError("--task-map is empty")
    return out


def _load(path: Path) -> list[dict]:
    if not path.exists():
        raise DatasetError(f"{path} does not exist")
    try:
        data = np.load(path, allow_pickle=True)
    except Exception as e:
        raise DatasetError(f"{path} is not a .npy file numpy can read: {e}") from e
    trajs = list(data) if data.ndim else [data.item()]
    if not trajs:
        raise DatasetError(f"{path} holds no trajectories")
    for i, t in enumerate(trajs):
        if not isinstance(t, dict):
            raise DatasetError(f"{path}: trajectory {i} is a {type(t).__name__}, expected a dict")
        missing = [k for k in REQUIRED if k not in t]
        if missing:
            raise DatasetError(f"{path}: trajectory {i} lacks {missing}")
    return trajs


def _image(obs: dict, where: str) -> np.ndarray:
    if "image" not in obs:
        raise DatasetError(f"{where}: observation has no 'image'")
    img = np.asarray(obs["image"])
    if img.ndim == 3 and img.shape[0] == 3 and img.shape[-1] != 3:
        img = img.transpose(1, 2, 0)
    if img.ndim != 3 or img.shape[-1] != 3 or img.shape[0] != img.shape[1]:
        raise DatasetError(f"{where}: image has shape {img.shape}, expected HxWx3 (or 3xHxW) square")
    if img.dtype != np.uint8:
        if img.max() <= 1.0:
            img = np.round(img * 255)
        img = img.astype(np.uint8)
    return img


def convert_roboverse(path: Path, root: Path, task_map: dict[int, dict], repo_id: str, fps: int = 24) -> int:
    """Write the dataset at ``root`` (must not exist); returns the number of episodes."""
    if root.exists():
        raise DatasetError(f"{root} already exists; choose another --root or remove it")
    trajs = _load(path)
    first = trajs[0]
    img0 = _image(first["observations"][0], f"{path}: trajectory 0 step 0")
    state_dim = len(np.asarray(first["observations"][0].get("state", [])).reshape(-1))
    act_dim = np.asarray(first["actions"]).reshape(len(first["actions"]), -1).shape[1]
    # check everything before writing anything
    for i, t in enumerate(trajs):
        n = len(t["actions"])
        for key in ("observations", "rewards", "terminals", "env_infos"):
            if len(t[key]) != n:
                raise DatasetError(f"{path}: trajectory {i} has {len(t[key])} {key} for {n} actions")
        if np.asarray(t["actions"]).reshape(n, -1).shape[1] != act_dim:
            raise DatasetError(f"{path}: trajectory {i} has actions of another dimension than trajectory 0 ({act_dim})")
        if not np.all(np.isfinite(np.asarray(t["rewards"], dtype=np.float64))):
            raise DatasetError(f"{path}: trajectory {i} has NaN or inf rewards")
        for info in t["env_infos"]:
            if info.get("task_idx") not in task_map:
                raise DatasetError(
                    f"{path}: trajectory {i} has task_idx {info.get('task_idx')!r}, "
                    f"not in --task-map {sorted(task_map)}"
                )
    feats = {
        "observation.images.top": {"dtype": "image", "shape": img0.shape, "names": ["height", "width", "channels"]},
        "action": {"dtype": "float32", "shape": (act_dim,), "names": None},
        REWARD: {"dtype": "float32", "shape": (1,), "names": None},
        DONE: {"dtype": "bool", "shape": (1,), "names": None},
    }
    if state_dim:
        feats["observation.state"] = {"dtype": "float32", "shape": (state_dim,), "names": None}
    table = {row["description"]: {k: v for k, v in row.items() if k != "description"} for row in task_map.values()}
    with new_dataset(root, repo_id, fps, feats, table) as ds:
        for i, t in enumerate(trajs):
            n = len(t["actions"])
            actions = np.asarray(t["actions"], dtype=np.float32).reshape(n, -1)
            for s in range(n):
                obs = t["observations"][s]
                img = _image(obs, f"{path}: trajectory {i} step {s}")
                if img.shape != img0.shape:
                    raise DatasetError(f"{path}: trajectory {i} step {s}: image {img.shape} differs from {img0.shape}")
                frame = {
                    "observation.images.top": img,
                    "action": actions[s],
                    REWARD: np.array([float(t["rewards"][s])], dtype=np.float32),
                    DONE: np.array([bool(t["terminals"][s]) or s == n - 1]),
                    "task": task_map[t["env_infos"][s]["task_idx"]]["description"],
                }
                if state_dim:
                    frame["observation.state"] = np.asarray(obs["state"], dtype=np.float32).reshape(-1)
                ds.add_frame(frame)
            ds.save_episode()
    return len(trajs)
