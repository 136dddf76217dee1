"""The online replay buffer, and the policy batches built from it and from the prior data.

Frames are stored once, in trajectory order: the next observation of frame ``i`` is frame ``i + 1`` of
the same trajectory, so images (uint8) and states are never duplicated. A trajectory that carries the
observation after each action (``observation.next_*``, as ``practice.rollout`` records with ``next_keys``)
also stores the one after its last action, in a successor row of its own that is never sampled as a
transition: the last action is then a transition like any other. That is where a reward given at the end
of a trial lands (a person's label, a classifier that fires at the end), so without it such a reward would
never reach the critic. The online dataset holds the same columns, so the buffer rebuilt from it on
``--resume`` is identical to the lost one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..dataset_schema import ACTION, BACKWARD, DONE, REWARD, TASK_EMBEDDING, next_key
from ..replay import TransitionStore, load_transition_store
from .config import FinetuneError

META_BATCH_TASKS = 8  # prior batches: 8 tasks per batch, as the original code samples


class OnlineBuffer:
    """Growable per-frame arrays: observations, action, reward, done, z and the direction."""

    def __init__(self, shapes: dict[str, tuple[int, ...]], z_dim: int, capacity: int = 4096,
                 returns: tuple[float, int] | None = None):  # fmt: skip
        # shapes: observation keys (state, env state, camera keys) and "action" -> per-frame shape;
        # returns: (discount, horizon) to keep each frame's Monte-Carlo return within its trajectory (Cal-QL)
        self.shapes = dict(shapes)
        self.z_dim = z_dim
        self.returns = returns
        self.size = 0  # rows: frames, plus one successor row per trajectory that has its last s'
        self.num_frames = 0
        self._arrays: dict[str, np.ndarray] = {}
        self._alloc(capacity)

    def _alloc(self, capacity: int) -> None:
        def dtype(key):
            return np.uint8 if key.startswith("observation.images.") else np.float32

        new = {k: np.zeros((capacity, *s), dtype=dtype(k)) for k, s in self.shapes.items()}
        new[TASK_EMBEDDING] = np.zeros((capacity, self.z_dim), np.float32)
        new[REWARD] = np.zeros(capacity, np.float32)
        new["mc_return"] = np.zeros(capacity, np.float32)
        new[DONE] = np.zeros(capacity, bool)
        new["has_next"] = np.zeros(capacity, bool)
        new["backward"] = np.zeros(capacity, bool)
        for k, v in self._arrays.items():
            new[k][: self.size] = v[: self.size]
        self._arrays = new

    @property
    def capacity(self) -> int:
        return len(self._arrays[REWARD])

    def __len__(self) -> int:
        return self.num_frames

    @property
    def num_transitions(self) -> int:
        return int(self._arrays["has_next"][: self.size].sum())

    @property
    def nbytes(self) -> int:
        return int(sum(v[: self.size].nbytes for v in self._arrays.values()))

    def add_trajectory(self, frames: dict[str, np.ndarray], z: np.ndarray, backward: bool) -> None:
        """``frames``: every shape key -> (T, ...), plus ``next.reward`` (T,) and ``next.done`` (T,); with
        ``observation.next_<key>`` (T, ...) for every observation key, the last frame is a transition too."""
        n = len(frames[REWARD])
        if n == 0:
            return
        missing = [k for k in self.shapes if k not in frames]
        if missing:
            raise KeyError(f"trajectory lacks {missing}")
        obs_keys = [k for k in self.shapes if k != ACTION]
        last = all(next_key(k) in frames for k in obs_keys)  # the observation after the last action
        rows = n + int(last)
        while self.size + rows > self.capacity:
            self._alloc(2 * self.capacity)
        sl = slice(self.size, self.size + n)
        for k in self.shapes:
            self._arrays[k][sl] = frames[k]
        self._arrays[REWARD][sl] = np.asarray(frames[REWARD]).reshape(n)
        self._arrays[DONE][sl] = np.asarray(frames[DONE]).reshape(n)
        self._arrays[TASK_EMBEDDING][sl] = np.asarray(z, np.float32).reshape(1, self.z_dim)
        self._arrays["has_next"][sl] = np.r_[np.ones(n - 1, bool), last]
        if self.returns is not None:
            from ..replay import returns_to_go

            self._arrays["mc_return"][sl] = returns_to_go(self._arrays[REWARD][sl], self._arrays["has_next"][sl],
                                                          *self.returns)  # fmt: skip
        self._arrays["backward"][sl] = backward
        if last:  # the successor row: s' of the last frame, no action of its own, never sampled
            end = self.size + n
            for k in obs_keys:
                self._arrays[k][end] = frames[next_key(k)][-1]
            for k in (ACTION, REWARD, "mc_return", DONE, "has_next"):
                self._arrays[k][end] = 0
            self._arrays[TASK_EMBEDDING][end] = self._arrays[TASK_EMBEDDING][end - 1]
            self._arrays["backward"][end] = backward
        self.size += rows
        self.num_frames += n

    def transition_indices(self, where: str | None = None) -> np.ndarray:
        """Frames that have a successor in their trajectory, in insertion order; ``where``: only those of
        "forward" or "backward" trials."""
        ok = self._arrays["has_next"][: self.size]
        if where is not None:
            backward = self._arrays["backward"][: self.size]
            ok = ok & (backward if where == BACKWARD else ~backward)
        return np.flatnonzero(ok)

    def sample(self, batch_size: int, rng: np.random.Generator, where: str | None = None) -> dict[str, np.ndarray]:
        pool = self.transition_indices(where)
        if len(pool) == 0:
            raise ValueError(f"the online buffer holds no {where + ' ' if where else ''}transitions yet")
        return self.gather(pool[rng.integers(0, len(pool), batch_size)])

    def gather(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """The transitions starting at frames ``idx`` (from ``transition_indices``), with s'."""
        nxt = idx + 1
        out = {}
        for k in self.shapes:
            out[k] = self._arrays[k][idx]
            if k != ACTION:
                out[f"next.{k}"] = self._arrays[k][nxt]
        out[TASK_EMBEDDING] = self._arrays[TASK_EMBEDDING][idx]
        out[REWARD] = self._arrays[REWARD][idx]
        out[DONE] = self._arrays[DONE][idx]
        if self.returns is not None:
            out["mc_return"] = self._arrays["mc_return"][idx]
        return out


def load_prior(spec, prior_fraction: float, tasks: list[str], obs_keys: list[str]):
    """The prior data as a ``TransitionStore`` and, per its task, the policy's task column; ``(None, [])`` when
    no prior data is given or none is sampled."""
    if not spec.given or prior_fraction == 0:
        return None, []
    root = spec.root
    if root is None:
        from lerobot.utils.constants import HF_LEROBOT_HOME

        root = HF_LEROBOT_HOME / spec.repo_id
    if not (Path(root) / "meta" / "info.json").exists():
        raise FinetuneError(f"--prior.root={root} is not a LeRobotDataset (no meta/info.json)")
    store = load_transition_store(root, spec.repo_id or "local/prior")
    unknown = [t for t in store.tasks if t not in tasks]
    if unknown:
        raise FinetuneError(f"the prior data has tasks the policy does not know: {'; '.join(unknown)}")
    missing_keys = [k for k in obs_keys if k not in store.numeric and k not in store.images]
    if missing_keys:
        raise FinetuneError(f"the prior data lacks {missing_keys}, which this policy takes as input")
    return store, [tasks.index(t) for t in store.tasks]


def prior_sample(store: TransitionStore, batch_size: int, rng: np.random.Generator, z_dim: int,
                 task_columns: list[int]) -> dict[str, np.ndarray]:  # fmt: skip
    """Prior transitions with their one-hot task vector as z (the store's task i -> policy column)."""
    tasks = min(META_BATCH_TASKS, batch_size)
    out = store.sample_meta_batch(tasks, max(1, batch_size // tasks), rng)
    idx = rng.permutation(len(out[REWARD]))[:batch_size]
    out = {k: v[idx] for k, v in out.items()}
    z = np.zeros((len(idx), z_dim), np.float32)
    z[np.arange(len(idx)), np.asarray(task_columns)[out.pop("task_index").astype(int)]] = 1.0
    out[TASK_EMBEDDING] = z
    return out


def to_policy_batch(
    parts: list[dict[str, np.ndarray]], obs_keys: list[str], next_columns: bool = False
) -> dict[str, torch.Tensor]:
    """Concatenate sampled parts into the batch layout lerobot-train gives the ariel policy: (s, s') on every
    observation key, or (``next_columns``) s on the key and s' on ``observation.next_*``."""
    batch: dict[str, torch.Tensor] = {}
    n = sum(len(p[REWARD]) for p in parts)
    for key in obs_keys:
        s = np.concatenate([p[key] for p in parts])
        s2 = np.concatenate([p[f"next.{key}"] for p in parts])
        image = key.startswith("observation.images.")
        if next_columns:
            if image:  # (B, 3, H, W) in [0, 1], as LeRobot loads an image column
                s, s2 = (torch.from_numpy(x).permute(0, 3, 1, 2).float().div_(255.0) for x in (s, s2))
            else:
                s, s2 = torch.from_numpy(s), torch.from_numpy(s2)
            batch[key], batch[next_key(key)] = s, s2
            continue
        x = torch.from_numpy(np.stack([s, s2], 1))
        if image:
            x = x.permute(0, 1, 4, 2, 3).float().div_(255.0)  # (B, 2, 3, H, W) in [0, 1], as LeRobot loads
        batch[key] = x
        batch[f"{key}_is_pad"] = torch.zeros(n, 2, dtype=torch.bool)
    z = torch.from_numpy(np.concatenate([p[TASK_EMBEDDING] for p in parts]))
    batch[TASK_EMBEDDING] = z if next_columns else torch.stack([z, z], 1)
    batch[ACTION] = torch.from_numpy(np.concatenate([p[ACTION] for p in parts]))
    batch[REWARD] = torch.from_numpy(np.concatenate([p[REWARD] for p in parts]).astype(np.float32))
    batch[DONE] = torch.from_numpy(np.concatenate([p[DONE] for p in parts]))
    if all("mc_return" in p for p in parts):
        batch["mc_return"] = torch.from_numpy(np.concatenate([p["mc_return"] for p in parts]).astype(np.float32))
    return batch
