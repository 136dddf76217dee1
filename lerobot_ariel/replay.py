"""An in-memory, per-task transition store loaded from a LeRobotDataset.

Images stay uint8 (HxWx3) and the next observation of frame ``i`` is frame ``i + 1`` of the same
episode, so nothing is duplicated: a 48x48 transition takes ~7.1 kB (1M transitions: ~6.6 GiB).
The last frame of an episode has no stored successor (LeRobot keeps observations before each
action), so it is not sampled as a transition.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .dataset_schema import DONE, REWARD, is_image_key, next_key

NUMERIC = ("observation.state", "observation.environment_state", "action")


@dataclass
class TransitionStore:
    images: dict[str, np.ndarray]  # camera key -> (N, H, W, 3) uint8
    numeric: dict[str, np.ndarray]  # observation.state, observation.environment_state, action -> (N, D) float32
    reward: np.ndarray  # (N,) float32
    done: np.ndarray  # (N,) bool
    task_index: np.ndarray  # (N,) int16
    has_next: np.ndarray  # (N,) bool: frame i + 1 is the same episode's next observation
    tasks: list[str]
    _per_task: list[np.ndarray] = field(init=False, repr=False)

    mc_return: np.ndarray | None = None  # (N,) float32 once ``with_returns`` is called (Cal-QL's floor)
    # The observation after each episode's last action, from the dataset's observation.next_* columns: the last
    # frames are then transitions too (has_next True), their s' read here. Key -> (episodes, ...), and per frame
    # the row of its episode's here, or -1 for frames whose successor is the next frame.
    last_next: dict[str, np.ndarray] | None = None
    last_row: np.ndarray | None = None

    def __post_init__(self):
        self._per_task = [np.flatnonzero((self.task_index == i) & self.has_next) for i in range(len(self.tasks))]

    def with_returns(self, gamma: float, horizon: int) -> TransitionStore:
        """Compute each frame's Monte-Carlo return (``returns_to_go``); ``gather`` then includes it."""
        continues = self.has_next if self.last_row is None else self.last_row < 0  # within the frame's episode
        self.mc_return = returns_to_go(self.reward, continues, gamma, horizon)
        return self

    def __len__(self) -> int:
        return len(self.reward)

    @property
    def nbytes(self) -> int:
        arrays = [*self.images.values(), *self.numeric.values(), self.reward, self.done, self.task_index, self.has_next]
        arrays += [*(self.last_next or {}).values(), *([self.last_row] if self.last_row is not None else [])]
        return int(sum(a.nbytes for a in arrays))

    def task_indices(self, task: str | int) -> np.ndarray:
        """Indices of the sampleable transitions of one task (by string or index)."""
        t = self.tasks.index(task) if isinstance(task, str) else int(task)
        return self._per_task[t]

    def gather(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """(s, a, r, s', done) for transition indices ``idx``; observations keep their dataset keys."""
        nxt = np.minimum(idx + 1, len(self) - 1)
        ends = np.flatnonzero(self.last_row[idx] >= 0) if self.last_row is not None else np.zeros(0, int)

        def after(k, v):  # s': the next frame's observation, or the episode's kept last one
            out = v[nxt]
            if len(ends):
                out[ends] = self.last_next[k][self.last_row[idx[ends]]]
            return out

        batch = {k: v[idx] for k, v in self.images.items()}
        batch.update({f"next.{k}": after(k, v) for k, v in self.images.items()})
        for k, v in self.numeric.items():
            batch[k] = v[idx]
            if k != "action":
                batch[f"next.{k}"] = after(k, v)
        batch[REWARD] = self.reward[idx]
        batch[DONE] = self.done[idx]
        batch["task_index"] = self.task_index[idx]
        if self.mc_return is not None:
            batch["mc_return"] = self.mc_return[idx]
        return batch

    def sample(self, batch_size: int, rng: np.random.Generator, tasks: list[str] | None = None) -> dict:
        """Uniform over the transitions of ``tasks`` (all tasks when None)."""
        pools = [self.task_indices(t) for t in (tasks or self.tasks)]
        pool = np.concatenate(pools)
        if len(pool) == 0:
            raise ValueError(f"no transitions for tasks {tasks}")
        return self.gather(pool[rng.integers(0, len(pool), batch_size)])

    def sample_meta_batch(self, num_tasks: int, per_task: int, rng: np.random.Generator) -> dict:
        """The original's meta batch: ``num_tasks`` task ids with replacement, ``per_task`` samples each."""
        chosen = rng.integers(0, len(self.tasks), num_tasks)
        idx = []
        for t in chosen:
            pool = self.task_indices(int(t))
            idx.append(pool[rng.integers(0, len(pool), per_task)])
        return self.gather(np.concatenate(idx))


def returns_to_go(reward: np.ndarray, has_next: np.ndarray, gamma: float, horizon: int) -> np.ndarray:
    """Each frame's discounted sum of its own and the next ``horizon - 1`` rewards, stopped at the end of its
    episode (``has_next[i]``: frame i + 1 is the same episode's): one function for the online buffer, the
    prior store and the table the ariel policy reads under lerobot-train (``dataset_returns``)."""
    reward = np.asarray(reward, np.float64).reshape(-1)
    has_next = np.asarray(has_next, bool).reshape(-1)
    n = len(reward)
    out = np.zeros(n)
    alive = np.ones(n, bool)  # frame t + k still belongs to t's episode
    for k in range(horizon):
        idx = np.arange(n) + k
        ok = alive & (idx < n)
        out[ok] += gamma**k * reward[idx[ok]]
        alive = ok & has_next[np.minimum(idx, n - 1)]
    return out.astype(np.float32)


def dataset_returns(root: str | Path, gamma: float, horizon: int) -> np.ndarray:
    """``returns_to_go`` of every frame of a local LeRobotDataset, as an array indexed by the frames' global
    ``index`` (what lerobot-train's batches carry): read from its reward and episode columns alone."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(Path(root, "data").glob("*/*.parquet"))
    if not files:
        raise ValueError(f"{root}: no data files under data/")
    table = _in_index_order(pa.concat_tables([pq.read_table(f, columns=["index", "episode_index", REWARD])
                                              for f in files]))  # fmt: skip
    episode = np.asarray(table.column("episode_index"))
    index = np.asarray(table.column("index"))
    rtg = returns_to_go(column_array(table, REWARD).reshape(-1), np.r_[episode[1:] == episode[:-1], False], gamma,
                        horizon)  # fmt: skip
    out = np.zeros(int(index.max()) + 1, np.float32)
    out[index] = rtg
    return out


def _decode(column) -> np.ndarray:
    """PNG/JPEG bytes (an arrow struct column of {bytes, path}) -> (N, H, W, 3) uint8 RGB."""
    blobs = column.combine_chunks().field("bytes").to_pylist()
    first = cv2.imdecode(np.frombuffer(blobs[0], np.uint8), cv2.IMREAD_COLOR)
    out = np.empty((len(blobs), *first.shape), dtype=np.uint8)
    for i, b in enumerate(blobs):
        cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB, dst=out[i])
    return out


def _in_index_order(table):
    order = np.argsort(np.asarray(table.column("index")))
    if not np.array_equal(order, np.arange(len(order))):
        table = table.take(order)
    return table


def read_local_dataset(root: str | Path):
    """(frames table in index order, features, task strings by task_index) of a local LeRobotDataset, read
    with pyarrow alone: LeRobot's loader builds a datasets.Dataset first, ~1 s more on 2 cores, which a
    resumed run waits for before it can act."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    files = sorted((root / "data").glob("*/*.parquet"))
    if not files:
        raise ValueError(f"{root}: no data files under data/")
    table = _in_index_order(pa.concat_tables([pq.read_table(f) for f in files]))
    tasks_table = pq.read_table(root / "meta" / "tasks.parquet").to_pydict()
    by_index = dict(zip(tasks_table["task_index"], tasks_table["task"], strict=True))
    return table, info["features"], [by_index[i] for i in range(len(by_index))]


def column_array(table, key: str) -> np.ndarray:
    """One column as (N, ...) numpy: images decoded to uint8 HxWx3, vectors and scalars as (N, D)."""
    import pyarrow as pa

    if is_image_key(key):
        return _decode(table.column(key))
    arr = table.column(key).combine_chunks()
    if pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()
    return np.asarray(arr).reshape(len(table), -1)


def load_transition_store(root: str | Path, repo_id: str = "local/dataset") -> TransitionStore:
    """Bring a local LeRobotDataset's columns into memory in bulk (``repo_id`` names it in messages only)."""
    table, feats, tasks = read_local_dataset(root)
    for key in (REWARD, DONE):
        if key not in feats:
            raise ValueError(f"{root}: no '{key}' feature; the transition store needs rewards and done flags")
    cams = [k for k, v in feats.items() if k.startswith("observation.images.")]
    if any(feats[k]["dtype"] == "video" for k in cams):
        raise ValueError(f"{root}: video features are not supported by the in-memory store yet; collect with images")
    episode = np.asarray(table.column("episode_index"))
    numeric = {k: column_array(table, k).astype(np.float32) for k in NUMERIC if k in feats}
    has_next = np.r_[episode[1:] == episode[:-1], False]
    last_next = last_row = None
    obs = [*cams, *(k for k in numeric if k != "action")]
    if all(next_key(k) in feats for k in obs):  # s' kept for every frame: the last ones are transitions too
        ends = np.flatnonzero(~has_next)
        tail = table.take(ends)  # only these rows of the s' columns: s' of other frames is the next frame
        last_next = {k: column_array(tail, next_key(k)) for k in obs}
        last_next = {k: v.astype(np.float32) if k in numeric else v for k, v in last_next.items()}
        last_row = np.full(len(episode), -1, np.int64)
        last_row[ends] = np.arange(len(ends))
        has_next = np.ones(len(episode), bool)
    store = TransitionStore(
        images={k: column_array(table, k) for k in cams},
        numeric=numeric,
        reward=np.asarray(table.column(REWARD), dtype=np.float32).reshape(-1),
        done=np.asarray(table.column(DONE)).reshape(-1).astype(bool),
        task_index=np.asarray(table.column("task_index")).astype(np.int16),
        has_next=has_next,
        tasks=tasks,
        last_next=last_next,
        last_row=last_row,
    )
    return store
