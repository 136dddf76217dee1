"""Every online trajectory is on disk the moment it ends, and in a LeRobotDataset soon after.

LeRobot keeps a data file's parquet writer open until ``finalize()``, and a parquet file without its
footer is unreadable, so a crash while a dataset is open loses everything since it was opened; and
reopening with ``LeRobotDataset.resume`` costs ~1 s on 2 cores, growing with the number of episodes.
So a finished trajectory is first written atomically to ``<root>_pending/<trial>.npz`` (milliseconds),
and every ``flush_every`` trajectories the pending ones are appended to the dataset in one transaction
(``DatasetTransaction`` in ``dataset_txn.py``): the new dataset is built beside the committed one and
swapped in, so a SIGKILL at any instant leaves the committed dataset or the new one, never a mix.
Episode ``i`` of the online dataset is trial ``i``, which is how a pending file that a commit already
holds is recognised (and dropped) after a kill between the commit and its clean-up.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from ..dataset_schema import DONE, FPS, REWARD, SIM_ROBOT_TYPE, TASK_EMBEDDING, features, is_next_key, next_key
from ..dataset_txn import PARTIAL, DatasetTransaction, atomic_write_npz
from ..task_table import TASK_TABLE_FILE

DIRECTION = "direction"  # 0 forward, 1 backward
EXTERNAL_RESET = "external_reset"  # the trajectory started right after an external reset


def online_features(obs_keys: list[str], image_size: int, z_dim: int) -> dict:
    """The online dataset's features: the policy's observations, each also as it was after the action
    (``observation.next_*``, images too), so the last action of every trial is a whole transition."""
    feats = {k: v for k, v in features(image_size).items() if k in obs_keys or not k.startswith("observation.")}
    for k in obs_keys:
        feats[next_key(k)] = dict(feats[k])
    feats[TASK_EMBEDDING] = {"dtype": "float32", "shape": (z_dim,), "names": None}
    feats[DIRECTION] = {"dtype": "int64", "shape": (1,), "names": None}
    feats[EXTERNAL_RESET] = {"dtype": "bool", "shape": (1,), "names": None}
    return feats


class TrajectoryRecorder:
    def __init__(
        self, root: Path, repo_id: str, feats: dict, task_table: dict, flush_every: int = 10,
        robot_type: str = SIM_ROBOT_TYPE,
    ):  # fmt: skip
        self.root, self.repo_id, self.feats = Path(root), repo_id, feats
        self.robot_type = robot_type
        self.task_table = task_table
        self.flush_every = flush_every
        self.pending_dir = self.root.parent / (self.root.name + "_pending")
        self.pending_dir.mkdir(parents=True, exist_ok=True)
        self.txn = DatasetTransaction(self.root)
        self._recover()

    # ---- state on disk -------------------------------------------------------------------------
    @property
    def _meta(self) -> Path:
        return self.root / "meta"

    def _exists(self) -> bool:
        return (self._meta / "info.json").exists()

    def _recover(self) -> None:
        """Finish or undo an append cut short, and drop what a kill left half-written or already committed."""
        _recover_legacy_backup(self.root)
        self.txn.recover()
        for partial in self.pending_dir.glob("*" + PARTIAL):  # killed mid-write: that trajectory was in flight
            partial.unlink()
        committed = self.num_episodes
        for path in self.pending():  # killed after a commit, before its pending files were removed
            if int(path.stem) < committed:
                path.unlink()

    def pending(self) -> list[Path]:
        return sorted(self.pending_dir.glob("*.npz"))  # a partial write ends in PARTIAL, never in .npz

    @property
    def num_episodes(self) -> int:
        if not self._exists():
            return 0
        return int(json.loads((self._meta / "info.json").read_text())["total_episodes"])

    # ---- writing -------------------------------------------------------------------------------
    def write(self, trial: int, frames: dict[str, np.ndarray], task: str, z: np.ndarray, backward: bool,
              external: bool) -> None:  # fmt: skip
        """Persist one finished trajectory now; append to the dataset every ``flush_every``."""
        lacking = [k for k in self.feats if is_next_key(k) and k not in frames]
        if lacking:  # before anything is written: the dataset would refuse it at the next append
            raise ValueError(f"the trajectory lacks {', '.join(lacking)}: record it with practice.rollout(..., "
                             "next_keys=<the observation keys>)")  # fmt: skip
        atomic_write_npz(self.pending_dir / f"{trial:08d}.npz", task=np.asarray(task), z=np.asarray(z, np.float32),
                         backward=np.asarray(backward), external=np.asarray(external),
                         **{f"f:{k}": v for k, v in frames.items()})  # fmt: skip
        if len(self.pending()) >= self.flush_every:
            self.flush()

    def flush(self) -> int:
        """Append every pending trajectory to the LeRobotDataset (one transaction); returns how many."""
        from datasets.utils.logging import disable_progress_bar
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        paths = self.pending()
        if not paths:
            return 0
        first = self.num_episodes
        trials = [int(p.stem) for p in paths]
        if trials != list(range(first, first + len(paths))):
            raise RuntimeError(f"{self.pending_dir}: pending trials {trials[0]}..{trials[-1]} do not follow the "
                               f"dataset's {first} episodes one by one")  # fmt: skip
        with self.txn.new_version() as staging:
            if self._exists():
                ds = LeRobotDataset.resume(self.repo_id, root=staging)
            else:
                ds = LeRobotDataset.create(
                    repo_id=self.repo_id, fps=FPS, features=self.feats, root=staging, robot_type=self.robot_type,
                    use_videos=False,
                )  # fmt: skip
            disable_progress_bar()  # LeRobot's loaders switch the bars back on
            for path in paths:
                _append_episode(ds, *load_pending(path))
            ds.finalize()
            (staging / TASK_TABLE_FILE).write_text(json.dumps(self.task_table, indent=2, sort_keys=True))
        for path in paths:  # committed: the dataset holds them now
            path.unlink()
        return len(paths)

    # ---- reading back (--resume) ---------------------------------------------------------------
    def trajectories(self, obs_keys: list[str]):
        """Yield (frames, z, backward, external, success) for every trajectory: dataset, then pending."""
        if self._exists():
            yield from read_dataset_trajectories(self.root, self.repo_id, obs_keys)
        for path in self.pending():
            _, z, backward, external, frames = load_pending(path)
            yield frames, z, backward, external, bool(frames[REWARD].max() > 0)


def _append_episode(ds, task: str, z: np.ndarray, backward: bool, external: bool, frames: dict) -> None:
    keys = [k for k in ds.meta.features if k in frames]
    for t in range(len(frames[REWARD])):
        frame = {k: frames[k][t] for k in keys}
        frame[REWARD] = np.asarray(frames[REWARD][t], np.float32).reshape(1)
        frame[DONE] = np.asarray(frames[DONE][t], bool).reshape(1)
        frame[TASK_EMBEDDING] = z
        frame[DIRECTION] = np.asarray([int(backward)], np.int64)
        frame[EXTERNAL_RESET] = np.asarray([external], bool)
        frame["task"] = task
        ds.add_frame(frame)
    ds.save_episode()


def _recover_legacy_backup(root: Path) -> None:
    """Runs written before the transactions kept ``meta.bak`` during an append: restore it and drop the data
    files its episodes do not name (the torn file of the append that was killed)."""
    backup = root / "meta.bak"
    if not backup.exists():
        return
    import pyarrow.parquet as pq

    if not (backup / "info.json").exists():  # killed while the old code removed a committed append's backup
        shutil.rmtree(backup)
        return
    named = set()  # the torn file goes first: once meta/ is swapped back, nothing would tell it apart
    for f in (backup / "episodes").rglob("*.parquet"):
        t = pq.read_table(f, columns=["data/chunk_index", "data/file_index"]).to_pydict()
        named.update(zip(t["data/chunk_index"], t["data/file_index"], strict=True))
    for f in (root / "data").rglob("*.parquet"):
        chunk, file = int(f.parent.name.split("-")[1]), int(f.stem.split("-")[1])
        if (chunk, file) not in named:
            f.unlink()
    shutil.rmtree(root / "meta", ignore_errors=True)
    os.replace(backup, root / "meta")


def load_pending(path: Path):
    with np.load(path) as f:
        frames = {k[2:]: f[k] for k in f.files if k.startswith("f:")}
        return str(f["task"]), f["z"], bool(f["backward"]), bool(f["external"]), frames


def read_dataset_trajectories(root: Path, repo_id: str, obs_keys: list[str]):
    from ..replay import column_array, read_local_dataset

    table, _, _ = read_local_dataset(root)
    episode = np.asarray(table.column("episode_index"))
    # a run started before the online data kept s' has no next columns: its last frames stay unsampled
    nexts = [next_key(k) for k in obs_keys if next_key(k) in table.column_names]
    cols = {
        k: column_array(table, k)
        for k in [*obs_keys, *nexts, "action", REWARD, DONE, TASK_EMBEDDING, DIRECTION, EXTERNAL_RESET]
    }
    for ep in np.unique(episode):
        sl = np.flatnonzero(episode == ep)
        frames = {k: cols[k][sl] for k in [*obs_keys, *nexts, "action"]}
        frames[REWARD] = cols[REWARD][sl].reshape(-1).astype(np.float32)
        frames[DONE] = cols[DONE][sl].reshape(-1).astype(bool)
        yield (
            frames,
            cols[TASK_EMBEDDING][sl[0]].astype(np.float32),
            bool(cols[DIRECTION][sl[0]][0]),
            bool(cols[EXTERNAL_RESET][sl[0]][0]),
            bool(frames[REWARD].max() > 0),
        )
