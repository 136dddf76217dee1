"""Reset-free scripted collection of ARIEL prior data into a LeRobotDataset.

For each forward task and its backward task, the noisy scripted policy practises in one scene
without resets: the direction switches on success (put in, then take out), the arm alone is reset
between trajectories, and the scene is reset externally every ``external_reset_every``
trajectories or when it needs one. Failed trajectories are kept, as in the paper.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import os
import shutil
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .dataset_schema import (
    BACKWARD,
    CAMERA,
    ENV_STATE,
    FORWARD,
    FPS,
    NEXT_STATE_KEYS,
    SIM_ROBOT_TYPE,
    STATE,
    features,
    image_key,
    other_direction,
)
from .dataset_txn import PARTIAL, atomic_write_npz, atomic_write_text, fsync_dir, fsync_tree
from .practice import ResetFreeRule, rollout
from .scripted import ScriptedPickPlacePolicy, ScriptedSettings
from .task_table import write_task_table
from .tasks import TaskError, TaskRegistry, load_registry
from .trial_envs import SimTrialEnv


@dataclass
class CollectionConfig:
    repo_id: str
    root: Path
    tasks: list[str]  # forward task names; each brings its backward task
    trajectories_per_task: int = 512
    steps: int = 30
    image_size: int = 48
    noise: float = 0.1
    external_reset_every: int = 10
    workers: int = 1
    seed: int = 0
    use_videos: bool = False
    with_images: bool = True  # False: state-only data (no camera), for state-based training
    align_yaw: bool = True  # False: the paper's scripted policy, which never turns the gripper
    next_observations: bool = False  # also store s' of every observation (observation.next_*, camera images too)
    wrong_place_prob: float = 0.0  # fraction of trajectories that carry the object to the wrong place
    registry: str | None = None  # a user's task registry file, extending the bundled one (tasks.load_registry)

    @property
    def cameras(self) -> tuple[str, ...]:
        return (CAMERA,) if self.with_images else ()


@dataclass
class TaskStats:
    trajectories: int = 0
    successes: int = 0

    @property
    def success_rate(self) -> float:
        return self.successes / self.trajectories if self.trajectories else 0.0


@dataclass
class CollectionReport:
    per_task: dict[str, TaskStats] = field(default_factory=dict)
    frames: int = 0
    external_resets: int = 0
    seconds: float = 0.0

    @property
    def trajectories(self) -> int:
        return sum(s.trajectories for s in self.per_task.values())

    @classmethod
    def from_dict(cls, saved: dict) -> CollectionReport:
        """Back from ``asdict`` (done.json) or the dataset's ariel_collection.json."""
        per_task = {k: TaskStats(v["trajectories"], v["successes"]) for k, v in saved["per_task"].items()}
        return cls(per_task, saved["frames"], saved["external_resets"], saved["seconds"])

    def merge(self, other: CollectionReport) -> None:
        for name, stats in other.per_task.items():
            mine = self.per_task.setdefault(name, TaskStats())
            mine.trajectories += stats.trajectories
            mine.successes += stats.successes
        self.frames += other.frames
        self.external_resets += other.external_resets


def check_tasks(tasks: list[str], registry: TaskRegistry | str | None = None) -> list[str]:
    """Resolve task names or descriptions to forward task names, failing clearly."""
    if not isinstance(registry, TaskRegistry):
        registry = load_registry(registry)
    out = []
    for key in tasks:
        task = registry.get(key)
        if task.direction != FORWARD:
            task = registry.tasks[task.reverse]
        if task.name not in out:
            out.append(task.name)
    if not out:
        raise TaskError("no tasks to collect")
    return out


class PairLog:
    """The finished trajectories of one task pair, one file each, as they end: ``<dir>/<index>.npz``.

    A file is written under a ``.partial`` name and renamed when complete, so a kill leaves either the
    whole trajectory or nothing; an unreadable file (a power cut) ends the log there. ``done.json`` marks
    the pair complete, ``dataset/`` is its LeRobotDataset once built."""

    def __init__(self, directory: Path):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        for partial in self.dir.glob("*" + PARTIAL):
            partial.unlink()
        self.records: list[dict] = []  # task, segment, success of each trajectory on disk, in order
        for i, path in enumerate(sorted(self.dir.glob("*.npz"))):
            try:
                if int(path.stem) != i:
                    raise ValueError("out of sequence")
                with np.load(path) as f:
                    frames = {k[2:]: f[k] for k in f.files if k.startswith("f:")}
                    self.records.append({"task": str(f["task"]), "segment": int(f["segment"]),
                                         "success": bool(f["success"]), "digest": _digest(frames)})  # fmt: skip
            except Exception:  # noqa: BLE001 - torn or stray: drop it and what follows, collect them again
                for later in sorted(self.dir.glob("*.npz"))[i:]:
                    later.unlink()
                break

    def __len__(self) -> int:
        return len(self.records)

    def write(self, frames: dict[str, np.ndarray], task: str, description: str, segment: int, success: bool) -> None:
        path = self.dir / f"{len(self.records):07d}.npz"
        # on disk before done.json can vouch for it
        atomic_write_npz(path, task=np.asarray(task), description=np.asarray(description),
                         segment=np.asarray(segment), success=np.asarray(success),
                         **{f"f:{k}": v for k, v in frames.items()})  # fmt: skip
        self.records.append({"task": task, "segment": segment, "success": success, "digest": _digest(frames)})

    def truncate(self, n: int) -> None:
        for path in sorted(self.dir.glob("*.npz"))[n:]:
            path.unlink()
        del self.records[n:]

    def episodes(self):
        """Yield (description, frames) of every trajectory, in order."""
        for path in sorted(self.dir.glob("*.npz")):
            with np.load(path) as f:
                yield str(f["description"]), {k[2:]: f[k] for k in f.files if k.startswith("f:")}

    @property
    def complete(self) -> bool:
        """done.json is there, and either the pair's dataset or every trajectory it counts."""
        done = self.dir / "done.json"
        if not done.exists():
            return False
        if (self.dir / "dataset" / "meta" / "info.json").exists() or len(self.records) == self.report().trajectories:
            return True
        done.unlink()  # it outlived the files it counts (a power cut): collect them again
        return False

    def mark_complete(self, steps: int) -> None:
        """Write the pair's report: once its dataset is built, its trajectory files go."""
        report = CollectionReport()
        for r in self.records:
            stats = report.per_task.setdefault(r["task"], TaskStats())
            stats.trajectories += 1
            stats.successes += int(r["success"])
        report.frames = steps * len(self.records)
        report.external_resets = self.records[-1]["segment"] + 1 if self.records else 0
        atomic_write_text(self.dir / "done.json", json.dumps(asdict(report)))

    def report(self) -> CollectionReport:
        return CollectionReport.from_dict(json.loads((self.dir / "done.json").read_text()))

    def drop_trajectory_files(self) -> None:
        for path in self.dir.glob("*.npz"):
            path.unlink()


def _digest(frames: dict[str, np.ndarray]) -> str:
    """Every stored array of a trajectory, in one hash: a replay must repeat all of it, distractors included."""
    h = hashlib.sha1()
    for k in sorted(frames):
        h.update(k.encode())
        h.update(np.ascontiguousarray(frames[k]).tobytes())
    return h.hexdigest()


def _segment_seeds(pair_seed: int, segment: int) -> tuple[int, int]:
    """Each external reset starts the scene and the scripted policy from seeds of their own, so a segment
    (the trajectories between two external resets) can be re-run alone: that is how a killed run resumes."""
    env_seed, policy_seed = np.random.SeedSequence([pair_seed, segment]).generate_state(2)
    return int(env_seed), int(policy_seed)


def collect_pair(forward: str, cfg: CollectionConfig, log: PairLog, seed: int, progress=None) -> CollectionReport:
    """Collect ``trajectories_per_task`` trajectories of ``forward`` and of its backward task into ``log``.

    The scripted policy practises by the reset-free rule (``practice.ResetFreeRule``); once a direction has
    all its trajectories, the scene is set up for the other one. Trajectories already in ``log`` are kept:
    the last segment on disk is simulated again from its external reset to bring the scene back (its
    stored trajectories are checked, not written again), and collection goes on from there."""
    if log.complete:
        if progress is not None:
            progress(2 * cfg.trajectories_per_task)
        return log.report()
    obs_type = "pixels_state" if cfg.with_images else "state"
    world = SimTrialEnv(forward, obs_type=obs_type, image_size=cfg.image_size, seed=None, registry=cfg.registry)
    policy = ScriptedPickPlacePolicy(
        world.env, ScriptedSettings(noise=cfg.noise, align_yaw=cfg.align_yaw, wrong_place_prob=cfg.wrong_place_prob)
    )
    rule = ResetFreeRule(cfg.external_reset_every)
    counts = {FORWARD: 0, BACKWARD: 0}
    segment, direction, first = 0, FORWARD, 0
    if log.records:  # resume at the start of the last segment on disk
        segment = log.records[-1]["segment"]
        first = next(i for i, r in enumerate(log.records) if r["segment"] == segment)
        direction = _direction_of(world, log.records[first]["task"])
        for r in log.records[:first]:
            counts[_direction_of(world, r["task"])] += 1
        if progress is not None:
            progress(first)
    keys = [*map(image_key, cfg.cameras), STATE, ENV_STATE]
    next_keys = (*NEXT_STATE_KEYS, *map(image_key, cfg.cameras)) if cfg.next_observations else ()
    try:
        for index in range(first, 2 * cfg.trajectories_per_task):
            # the segment's own seeds: an external reset here reseeds the scene and the scripted policy
            env_seed, policy_seed = _segment_seeds(seed, segment if index == first else segment + 1)
            done = "direction done" if counts[direction] >= cfg.trajectories_per_task else None
            obs, reason, _ = rule.start_trial(world, index, other_direction(direction) if done else direction,
                                           seed=env_seed, reason="resume" if index == first else done)  # fmt: skip
            if reason:
                segment += index != first
                policy.rng = np.random.default_rng(policy_seed)
            direction = world.direction
            policy.reset()
            frames, obs, success = rollout(world, lambda _obs: policy(), obs, cfg.steps, keys, next_keys)
            if index < len(log):  # re-simulated to bring the scene back
                if _digest(frames) != log.records[index]["digest"]:
                    # the simulation did not repeat itself: keep what matches, go on from here
                    logging.getLogger(__name__).warning(
                        "%s: trajectory %d replayed differently; it and the %d stored after it are collected again",
                        forward, index, len(log) - index - 1,
                    )
                    log.truncate(index)
            if index >= len(log):
                log.write(frames, world.task, world.task_description(), segment, success)
            if progress is not None:
                progress(1)
            counts[direction] += 1
            direction = rule.next_direction(direction, success)
    finally:
        world.close()
    log.mark_complete(cfg.steps)
    return log.report()


def _direction_of(world: SimTrialEnv, task: str) -> str:
    return FORWARD if task == world.forward_task else BACKWARD


def _create_dataset(repo_id: str, root: Path, cfg: CollectionConfig):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset.create(
        repo_id=repo_id,
        fps=FPS,
        features=features(cfg.image_size, cfg.cameras, cfg.use_videos, cfg.next_observations),
        root=root,
        robot_type=SIM_ROBOT_TYPE,
        use_videos=cfg.use_videos,
        image_writer_threads=4 if cfg.with_images and not cfg.use_videos else 0,
    )


def _build_pair_dataset(log: PairLog, cfg: CollectionConfig, repo_id: str) -> Path:
    """The pair's LeRobotDataset, built from its trajectory files once (in a temporary folder, then renamed)."""
    root = log.dir / "dataset"
    if (root / "meta" / "info.json").exists():
        return root
    tmp = log.dir / "dataset.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    ds = _create_dataset(repo_id, tmp, cfg)
    try:
        for description, frames in log.episodes():
            for t in range(len(frames["action"])):
                ds.add_frame({**{k: v[t] for k, v in frames.items()}, "task": description})
            ds.save_episode()
    finally:
        ds.finalize()  # without it the parquet footers are missing and nothing written is readable
    fsync_tree(tmp)  # on disk before its trajectory files are deleted
    os.replace(tmp, root)
    fsync_dir(log.dir)
    return root


def _pair_seed(cfg: CollectionConfig, forward: str) -> int:
    """The same task gets the same data whatever the number of workers."""
    return cfg.seed + 1000 * cfg.tasks.index(forward)


def _collect_pairs(cfg: CollectionConfig, work: Path, pairs: list[str], progress) -> CollectionReport:
    report = CollectionReport()
    for forward in pairs:
        log = PairLog(work / forward)
        report.merge(collect_pair(forward, cfg, log, _pair_seed(cfg, forward), progress=progress))
        _build_pair_dataset(log, cfg, f"{cfg.repo_id}-{forward}")
        log.drop_trajectory_files()  # the pair's dataset holds them now (a paper-scale run's would be 1.7 GB)
    return report


_progress_queue = None  # a worker's channel to the parent's progress bar (given at the worker's creation)
_parent = None


def _init_worker(queue, parent: int) -> None:
    global _progress_queue, _parent
    _progress_queue, _parent = queue, parent
    _die_with_parent(parent)
    from .quiet import mute_decoder_fallback

    mute_decoder_fallback()  # the parent's line is enough: not one more per worker


def _worker(args) -> CollectionReport:
    cfg, work, pairs = args
    import datasets

    lock = _lock(work, exclusive=False)  # a resumed run waits until this worker is gone
    if os.getppid() != _parent:  # the parent died while this worker was starting: write nothing
        os._exit(1)
    datasets.disable_progress_bars()  # one progress bar, the parent's
    try:
        return _collect_pairs(cfg, work, pairs, _progress_queue.put)
    finally:
        os.close(lock)


def _die_with_parent(parent: int) -> None:
    """A worker whose parent was killed stops at once: it must not write beside the run that resumes."""

    def watch():
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _lock(work: Path, exclusive: bool, wait_s: float = 0.0) -> int:
    """An flock on ``work/lock``: the run holds it shared (as do its workers); a new run needs it alone."""
    import fcntl

    fd = os.open(work / "lock", os.O_RDWR | os.O_CREAT, 0o644)
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            if time.monotonic() >= deadline:
                os.close(fd)
                raise FileExistsError(
                    f"another ariel-collect is writing {work.parent}/{work.name[1:-len('.partial')]}: wait for it "
                    "to end, or stop it first"
                ) from None
            time.sleep(0.1)


def _collect_parallel(cfg: CollectionConfig, workers: int, work: Path, bar) -> CollectionReport:
    """Task pairs split over spawned workers; each pair is collected and written on its own."""
    ctx = mp.get_context("spawn")
    # A plain queue handed over at creation, not a Manager: a Manager is one more process, and one that
    # outlives a killed parent.
    queue = ctx.Queue()
    jobs = [(cfg, work, cfg.tasks[w::workers]) for w in range(workers)]
    report = CollectionReport()
    with ctx.Pool(workers, initializer=_init_worker, initargs=(queue, os.getpid())) as pool:
        result = pool.map_async(_worker, jobs)
        while not result.ready():
            result.wait(0.2)
            _drain(queue, bar)
        for part in result.get():
            report.merge(part)
        # Let the workers exit on their own: leaving the block terminates them (SIGTERM), and a worker killed so
        # never unregisters the named semaphores it made (tqdm's lock), which the resource tracker then reports
        # as leaked at shutdown. On an error the block still terminates them.
        pool.close()
        pool.join()
    _drain(queue, bar)
    queue.close()
    queue.join_thread()
    return report


def _drain(queue, bar) -> None:
    import queue as queue_mod

    while True:
        try:
            bar.update(queue.get_nowait())
        except queue_mod.Empty:
            return


def work_dir(root: Path) -> Path:
    """Where a collection keeps its trajectories until the dataset is complete (beside ``root``)."""
    return root.parent / f".{root.name}.partial"


def _settings(cfg: CollectionConfig) -> dict:
    """What decides the data: a resumed run must use the same (the number of workers does not matter)."""
    out = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()}
    out.pop("workers")
    out.pop("root")
    if out["registry"] is None:
        out.pop("registry")  # as collections before --registry existed wrote it: they still resume
    else:  # the file's tasks decide the data, not only its name: an edited file is other settings
        out["registry_sha1"] = hashlib.sha1(Path(out["registry"]).read_bytes()).hexdigest()
    return out


def _check_resume(work: Path, cfg: CollectionConfig) -> bool:
    """Start a collection's work dir, or check that the one there was started with the same settings."""
    path = work / "collection.json"
    want = _settings(cfg)
    if not path.exists():  # new, or killed before it had written anything of use
        for stale in work.iterdir():
            if stale.name != "lock":
                shutil.rmtree(stale) if stale.is_dir() else stale.unlink()
        atomic_write_text(path, json.dumps(want, indent=2))
        return False
    have = json.loads(path.read_text())
    diff = [k for k in sorted(set(want) | set(have)) if want.get(k) != have.get(k)]
    if diff:
        k = diff[0]
        raise FileExistsError(
            f"{work} holds an interrupted collection with other settings ({k}: {have.get(k)!r}, now "
            f"{want.get(k)!r}); rerun it with the same flags to resume, or remove {work} to start over"
        )
    return True


def collect(cfg: CollectionConfig, show_progress: bool = True) -> CollectionReport:
    """Collect the dataset at ``cfg.root``; refuses to touch an existing dataset.

    Interrupted (killed, power cut), the same call resumes: every finished trajectory is kept in
    ``work_dir(root)`` and the final dataset is the same as an uninterrupted run's."""
    import fcntl

    if cfg.registry is not None:
        cfg.registry = str(cfg.registry)
    cfg.tasks = check_tasks(cfg.tasks, cfg.registry)
    work = work_dir(cfg.root)
    if cfg.root.exists():
        if _collected_here(cfg):  # this very collection, complete (perhaps killed after its final rename)
            shutil.rmtree(work, ignore_errors=True)
            return _saved_report(cfg.root)
        raise FileExistsError(f"{cfg.root} already exists; choose another --dataset.root or remove it yourself")
    work.mkdir(parents=True, exist_ok=True)
    lock = _lock(work, exclusive=True, wait_s=5.0)  # 5 s: the workers of a killed run take up to 0.2 s to stop
    fcntl.flock(lock, fcntl.LOCK_SH)  # ours now; shared with our workers
    try:
        return _collect_locked(cfg, work, show_progress)
    finally:
        os.close(lock)


def _collect_locked(cfg: CollectionConfig, work: Path, show_progress: bool) -> CollectionReport:
    from tqdm import tqdm

    resumed = _check_resume(work, cfg)
    start = time.perf_counter()
    workers = max(1, min(cfg.workers, len(cfg.tasks)))
    total = 2 * cfg.trajectories_per_task * len(cfg.tasks)
    bar = tqdm(total=total, desc="trajectories", unit="traj", disable=not show_progress)
    if resumed and show_progress:
        bar.write(f"resuming the interrupted collection in {work}")
    if workers == 1:
        report = _collect_pairs(cfg, work, cfg.tasks, bar.update)
    else:
        report = _collect_parallel(cfg, workers, work, bar)
    bar.close()
    _assemble(cfg, work, report, start)
    return report


COLLECTION_FILE = "ariel_collection.json"


def _collected_here(cfg: CollectionConfig) -> bool:
    """``cfg.root`` is a finished collection with these settings: running the command again is a no-op."""
    try:
        saved = json.loads((cfg.root / "meta" / COLLECTION_FILE).read_text())["config"]
    except (OSError, ValueError, KeyError):
        return False
    saved.pop("workers", None)
    return saved == json.loads(json.dumps(_settings(cfg)))


def _saved_report(root: Path) -> CollectionReport:
    return CollectionReport.from_dict(json.loads((root / "meta" / COLLECTION_FILE).read_text()))


def _assemble(cfg: CollectionConfig, work: Path, report: CollectionReport, start: float) -> None:
    """The pairs' datasets merged into one, with the task table and the report, renamed to ``cfg.root``."""
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = work / "assembled"
    shutil.rmtree(out, ignore_errors=True)
    roots = [work / forward / "dataset" for forward in cfg.tasks]
    if len(roots) == 1:
        shutil.copytree(roots[0], out)
    else:
        parts = [LeRobotDataset(f"{cfg.repo_id}-{f}", root=r) for f, r in zip(cfg.tasks, roots, strict=True)]
        # one data file per pair: packing them into shared files rewrites the growing file once per pair
        merge_datasets(parts, output_repo_id=cfg.repo_id, output_dir=out, concatenate_data=False)
    write_task_table(out, load_registry(cfg.registry), cfg.tasks)  # the user's tasks' rows too
    report.seconds = time.perf_counter() - start  # this run's: collection, writing and merging
    (out / "meta" / COLLECTION_FILE).write_text(
        json.dumps(
            {
                "config": _settings(cfg) | {"workers": cfg.workers},
                "per_task": {k: asdict(v) | {"success_rate": v.success_rate} for k, v in report.per_task.items()},
                "frames": report.frames,
                "external_resets": report.external_resets,
                "seconds": report.seconds,
            },
            indent=2,
        )
    )
    fsync_tree(out)
    os.replace(out, cfg.root)  # the dataset appears whole or not at all
    fsync_dir(cfg.root.parent)
    shutil.rmtree(work)


