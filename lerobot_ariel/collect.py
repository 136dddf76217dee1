"""Reset-free scripted collection of ARIEL prior data into a LeRobotDataset.

For each forward task and its backward task, the noisy scripted policy practises in one scene
without resets: the direction switches on success (put in, then take out), the arm alone is reset
between trajectories, and the scene is reset externally every ``external_reset_every``
trajectories or when it needs one. Failed trajectories are kept, as in the paper.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .dataset_schema import DONE, REWARD, features, image_key, next_key, write_task_table
from .envs.widowx_env import CAMERA, WidowXPickPlaceEnv
from .scripted import ScriptedPickPlacePolicy, ScriptedSettings
from .tasks import TaskError, default_registry

FPS = 24
ROBOT_TYPE = "widowx_sim"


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
    next_observations: bool = False  # also store s' of the state keys (observation.next_*)
    wrong_place_prob: float = 0.0  # fraction of trajectories that carry the object to the wrong place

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

    def merge(self, other: CollectionReport) -> None:
        for name, stats in other.per_task.items():
            mine = self.per_task.setdefault(name, TaskStats())
            mine.trajectories += stats.trajectories
            mine.successes += stats.successes
        self.frames += other.frames
        self.external_resets += other.external_resets


def check_tasks(tasks: list[str]) -> list[str]:
    """Resolve task names or descriptions to forward task names, failing clearly."""
    registry = default_registry()
    out = []
    for key in tasks:
        task = registry.get(key)
        if task.direction != "forward":
            task = registry.tasks[task.reverse]
        if task.name not in out:
            out.append(task.name)
    if not out:
        raise TaskError("no tasks to collect")
    return out


def collect_pair(forward: str, cfg: CollectionConfig, dataset, seed: int, progress=None) -> CollectionReport:
    """Collect ``trajectories_per_task`` trajectories of ``forward`` and of its backward task."""
    obs_type = "pixels_state" if cfg.with_images else "state"
    env = WidowXPickPlaceEnv(task=forward, obs_type=obs_type, image_size=cfg.image_size, reset_free=True)
    policy = ScriptedPickPlacePolicy(
        env,
        ScriptedSettings(noise=cfg.noise, align_yaw=cfg.align_yaw, wrong_place_prob=cfg.wrong_place_prob),
        seed=seed,
    )
    report = CollectionReport()
    backward = env.registry.tasks[forward].reverse
    counts = {forward: 0, backward: 0}
    obs, _ = env.reset(seed=seed)
    since_reset = 0
    try:
        while min(counts.values()) < cfg.trajectories_per_task:
            if counts[env.task] >= cfg.trajectories_per_task:
                # this direction is done: set the scene up for the other one
                env.set_task(env.registry.tasks[env.task].reverse)
                obs, _ = env.reset(options={"external_reset": True})
                since_reset = 0
            elif since_reset >= cfg.external_reset_every or env.needs_external_reset():
                obs, _ = env.reset(options={"external_reset": True})
                since_reset = 0
            elif counts[env.task] + counts[env.registry.tasks[env.task].reverse] > 0:
                obs, _ = env.reset()  # arm only
            policy.reset()
            task = env.task
            success = False
            for t in range(cfg.steps):
                action = policy()
                next_obs, reward, _, _, _ = env.step(action)
                frame = {image_key(cam): obs["pixels"][cam] for cam in cfg.cameras}
                dataset.add_frame(
                    frame
                    | {
                        "observation.state": obs["agent_pos"],
                        "observation.environment_state": obs["environment_state"],
                        "action": action,
                        REWARD: np.array([reward], dtype=np.float32),
                        DONE: np.array([t == cfg.steps - 1]),
                        **(
                            {
                                next_key("observation.state"): next_obs["agent_pos"],
                                next_key("observation.environment_state"): next_obs["environment_state"],
                            }
                            if cfg.next_observations
                            else {}
                        ),
                        "task": env.task_description,
                    }
                )
                obs = next_obs
                success = success or reward > 0
            dataset.save_episode()
            stats = report.per_task.setdefault(task, TaskStats())
            stats.trajectories += 1
            stats.successes += int(success)
            report.frames += cfg.steps
            counts[task] += 1
            since_reset += 1
            if progress is not None:
                progress(1)
            if success:
                env.switch_direction()
        report.external_resets = env.external_resets
    finally:
        env.close()
    return report


def _create_dataset(repo_id: str, root: Path, cfg: CollectionConfig):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset.create(
        repo_id=repo_id,
        fps=FPS,
        features=features(cfg.image_size, cfg.cameras, cfg.use_videos, cfg.next_observations),
        root=root,
        robot_type=ROBOT_TYPE,
        use_videos=cfg.use_videos,
        image_writer_threads=4 if cfg.with_images and not cfg.use_videos else 0,
    )


def _pair_seed(cfg: CollectionConfig, forward: str) -> int:
    """The same task gets the same data whatever the number of workers."""
    return cfg.seed + 1000 * cfg.tasks.index(forward)


def _collect_into(dataset, cfg: CollectionConfig, pairs: list[str], progress) -> CollectionReport:
    report = CollectionReport()
    try:
        for forward in pairs:
            report.merge(collect_pair(forward, cfg, dataset, _pair_seed(cfg, forward), progress=progress))
    finally:
        dataset.finalize()  # without it the parquet footers are missing and nothing written is readable
    return report


def _worker(args) -> CollectionReport:
    cfg, pairs, shard_root, worker_id, queue = args
    import datasets

    datasets.disable_progress_bars()  # one progress bar, the parent's
    dataset = _create_dataset(f"{cfg.repo_id}-shard{worker_id}", shard_root, cfg)
    return _collect_into(dataset, cfg, pairs, queue.put)


def _collect_parallel(cfg: CollectionConfig, workers: int, shards_dir: Path, bar) -> CollectionReport:
    """Tasks split over spawned workers, one shard dataset each, merged into ``cfg.root``."""
    ctx = mp.get_context("spawn")
    queue = ctx.Manager().Queue()
    shard_roots = [shards_dir / f"worker{w}" for w in range(workers)]
    jobs = [(cfg, cfg.tasks[w::workers], shard_roots[w], w, queue) for w in range(workers)]
    report = CollectionReport()
    with ctx.Pool(workers) as pool:
        result = pool.map_async(_worker, jobs)
        while not result.ready():
            result.wait(0.2)
            while not queue.empty():
                bar.update(queue.get())
        for part in result.get():
            report.merge(part)
    while not queue.empty():
        bar.update(queue.get())
    _merge_shards(cfg, shard_roots)
    shutil.rmtree(shards_dir)
    return report


def collect(cfg: CollectionConfig, show_progress: bool = True) -> CollectionReport:
    """Collect the dataset at ``cfg.root``; refuses to touch an existing directory."""
    from tqdm import tqdm

    cfg.tasks = check_tasks(cfg.tasks)
    if cfg.root.exists():
        raise FileExistsError(f"{cfg.root} already exists; choose another --root or remove it yourself")
    start = time.perf_counter()
    workers = max(1, min(cfg.workers, len(cfg.tasks)))
    shards_dir = cfg.root.parent / f".{cfg.root.name}.shards"
    if shards_dir.exists():
        raise FileExistsError(f"{shards_dir} is left from an interrupted run; remove it first")
    total = 2 * cfg.trajectories_per_task * len(cfg.tasks)
    bar = tqdm(total=total, desc="trajectories", unit="traj", disable=not show_progress)
    if workers == 1:
        report = _collect_into(_create_dataset(cfg.repo_id, cfg.root, cfg), cfg, cfg.tasks, bar.update)
    else:
        report = _collect_parallel(cfg, workers, shards_dir, bar)
    bar.close()
    write_task_table(cfg.root, default_registry(), cfg.tasks)
    report.seconds = time.perf_counter() - start
    (cfg.root / "meta" / "ariel_collection.json").write_text(
        json.dumps(
            {
                "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
                "per_task": {k: asdict(v) | {"success_rate": v.success_rate} for k, v in report.per_task.items()},
                "frames": report.frames,
                "external_resets": report.external_resets,
                "seconds": report.seconds,
            },
            indent=2,
        )
    )
    return report


def _merge_shards(cfg: CollectionConfig, shard_roots: list[Path]) -> None:
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    shards = [LeRobotDataset(f"{cfg.repo_id}-shard{w}", root=r) for w, r in enumerate(shard_roots)]
    merge_datasets(shards, output_repo_id=cfg.repo_id, output_dir=cfg.root)
