"""Convert a Minari dataset (the Farama offline-RL format) into a LeRobotDataset.

Minari episodes hold N+1 observations and N actions, rewards, terminations and truncations. Each
episode becomes one LeRobot episode of N frames (the observation before each action); rewards are
kept as ``next.reward``, terminations as ``next.terminated``, and ``next.done`` marks the end of
each episode (terminated or truncated), as in the rest of ARIEL's data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_ariel.dataset_schema import DONE, ENV_TO_FEATURE, REWARD

from .inspect import DatasetError
from .task_rows import task_row
from .writing import new_dataset

TERMINATED = "next.terminated"
KNOWN = ENV_TO_FEATURE  # gym-hil/LeRobot observation names, as our env uses them


def _flatten(obs, prefix: str = "") -> dict[str, np.ndarray]:
    if isinstance(obs, dict):
        out = {}
        for k, v in obs.items():
            out.update(_flatten(v, f"{prefix}{k}/"))
        return out
    return {prefix.rstrip("/") or "observation": np.asarray(obs)}


def _feature_key(path: str, arr: np.ndarray) -> str:
    """LeRobot key of one (flattened) observation entry, by name and shape."""
    parts = path.split("/")
    is_image = arr.ndim == 4 and arr.shape[-1] == 3 and arr.dtype == np.uint8
    if is_image:
        camera = parts[-1] if parts[0] in ("pixels", "image", "images") and len(parts) > 1 else "top"
        return f"observation.images.{camera}"
    if path in KNOWN:
        return KNOWN[path]
    if path == "observation":
        return "observation.state"
    return "observation." + ".".join(parts)


def convert_minari(dataset_id: str, root: Path, task: str, repo_id: str, fps: int = 24, registry=None) -> int:
    try:
        import minari
    except ImportError as e:
        raise DatasetError("Minari is not installed: pip install minari") from e
    if root.exists():
        raise DatasetError(f"{root} already exists; choose another --dataset.root or remove it")
    description, row = task_row(task, registry=registry)
    try:
        src = minari.load_dataset(dataset_id)
    except Exception as e:
        local = sorted(minari.list_local_datasets())
        raise DatasetError(f"Minari dataset {dataset_id!r} not found locally ({e}); local datasets: {local}") from e
    episodes = list(src.iterate_episodes())
    if not episodes:
        raise DatasetError(f"Minari dataset {dataset_id!r} has no episodes")
    first = _flatten(episodes[0].observations)
    keys = {path: _feature_key(path, arr) for path, arr in first.items()}
    if len(set(keys.values())) != len(keys):
        raise DatasetError(f"observation entries {sorted(keys)} map to clashing LeRobot keys {sorted(keys.values())}")
    actions0 = np.asarray(episodes[0].actions)
    if actions0.dtype.kind not in "fi":
        raise DatasetError(f"actions of dtype {actions0.dtype} are not supported; only numeric (Box) actions")
    feats = {}
    for path, key in keys.items():
        arr = first[path]
        if key.startswith("observation.images."):
            feats[key] = {"dtype": "image", "shape": arr.shape[1:], "names": ["height", "width", "channels"]}
        else:
            feats[key] = {"dtype": "float32", "shape": (int(np.prod(arr.shape[1:])),), "names": None}
    feats["action"] = {"dtype": "float32", "shape": (int(np.prod(actions0.shape[1:])) or 1,), "names": None}
    for k in (REWARD,):
        feats[k] = {"dtype": "float32", "shape": (1,), "names": None}
    for k in (DONE, TERMINATED):
        feats[k] = {"dtype": "bool", "shape": (1,), "names": None}
    with new_dataset(root, repo_id, fps, feats, {description: row}) as ds:
        for ep in episodes:
            obs = _flatten(ep.observations)
            n = len(ep.actions)
            actions = np.asarray(ep.actions, dtype=np.float32).reshape(n, -1)
            for path in keys:
                if len(obs.get(path, [])) != n + 1:
                    raise DatasetError(
                        f"episode {ep.id}: '{path}' has {len(obs.get(path, []))} observations for {n} steps"
                    )
            for t in range(n):
                frame = {}
                for path, key in keys.items():
                    v = obs[path][t]
                    frame[key] = v if key.startswith("observation.images.") else np.asarray(v, np.float32).reshape(-1)
                frame.update(
                    {
                        "action": actions[t],
                        REWARD: np.array([float(ep.rewards[t])], dtype=np.float32),
                        DONE: np.array([t == n - 1]),
                        TERMINATED: np.array([bool(ep.terminations[t])]),
                        "task": description,
                    }
                )
                ds.add_frame(frame)
            ds.save_episode()
    return len(episodes)
