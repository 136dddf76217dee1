"""ariel-collect: reset-free scripted collection into a LeRobotDataset, run for real on small data."""

import json
import os

import numpy as np
import pytest
from _cli import collect_tiny, run_cli, run_cli_warm

from lerobot_ariel.collect import CollectionConfig, PairLog, collect_pair
from lerobot_ariel.task_table import read_task_table


def _cli(*args, cwd=None):
    return run_cli("ariel-collect", *args, cwd=cwd)


class _RecordingDataset:
    """What collection wrote, read back from its per-trajectory files as the dataset's frames."""

    def __init__(self, directory):
        self.log = PairLog(directory)

    @property
    def episodes(self):
        return [
            [{**{k: v[t] for k, v in frames.items()}, "task": task} for t in range(len(frames["action"]))]
            for task, frames in self.log.episodes()
        ]


def test_collect_pair_alternates_reset_free_and_counts(tmp_path):
    cfg = CollectionConfig(
        repo_id="x/y", root=tmp_path, tasks=["cube_in_box"], trajectories_per_task=6, steps=30, external_reset_every=4
    )
    ds = _RecordingDataset(tmp_path / "log1")
    report = collect_pair("cube_in_box", cfg, ds.log, seed=3)
    assert report.per_task["cube_in_box"].trajectories == 6
    assert report.per_task["cube_out_of_box"].trajectories == 6
    assert len(ds.episodes) == 12 and all(len(ep) == 30 for ep in ds.episodes)
    for ep in ds.episodes:
        assert [bool(f["next.done"][0]) for f in ep] == [False] * 29 + [True]
        assert len({f["task"] for f in ep}) == 1
        assert set(np.concatenate([f["next.reward"] for f in ep])) <= {0.0, 1.0}
    # the direction switches only after a successful trajectory, or once its quota is full
    tasks = [ep[0]["task"] for ep in ds.episodes]
    done = dict.fromkeys(tasks, 0)
    for i in range(len(tasks) - 1):
        done[tasks[i]] += 1
        if tasks[i + 1] != tasks[i]:
            succeeded = any(f["next.reward"][0] > 0 for f in ds.episodes[i])
            assert succeeded or done[tasks[i]] == 6
    assert report.external_resets >= 12 // 4


def test_state_only_collection_with_the_papers_scripted_policy(tmp_path):
    """--with_images=false writes no camera; --align_yaw=false is the paper's scripted policy (it never turns the
    gripper)."""
    kw = dict(repo_id="x/y", root=tmp_path, tasks=["lego_on_plate"], trajectories_per_task=2, steps=20, noise=0.0)
    ds = _RecordingDataset(tmp_path / "log2")
    collect_pair("lego_on_plate", CollectionConfig(**kw, with_images=False, align_yaw=False), ds.log, seed=1)
    frames = [f for ep in ds.episodes for f in ep]
    assert not any(k.startswith("observation.images") for k in frames[0])
    assert frames[0]["observation.environment_state"].shape == (28,)
    no_turn = np.abs([f["action"][5] for f in frames]).max()
    ds = _RecordingDataset(tmp_path / "log3")
    collect_pair("lego_on_plate", CollectionConfig(**kw, with_images=False), ds.log, seed=1)
    turn = np.abs([f["action"][5] for ep in ds.episodes for f in ep]).max()
    assert no_turn < 0.1 < turn


def test_next_observation_columns_hold_the_following_frame(tmp_path):
    kw = dict(repo_id="x/y", root=tmp_path, tasks=["cube_in_box"], trajectories_per_task=2, steps=6)
    ds = _RecordingDataset(tmp_path / "log4")
    collect_pair("cube_in_box", CollectionConfig(**kw, with_images=False, next_observations=True), ds.log, seed=2)
    for ep in ds.episodes:
        for f, g in zip(ep, ep[1:], strict=False):
            for key in ("observation.state", "observation.environment_state"):
                assert np.array_equal(f[key.replace("observation.", "observation.next_")], g[key])
        assert "observation.next_state" in ep[-1]  # the last frame keeps its real s' too


def test_wrong_place_trajectories_fail_on_purpose():
    from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv
    from lerobot_ariel.scripted import ScriptedPickPlacePolicy, ScriptedSettings

    env = WidowXPickPlaceEnv(task="lego_on_plate", obs_type="state")
    try:
        results = {}
        for prob in (0.0, 1.0):
            policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.0, wrong_place_prob=prob), seed=0)
            wins = 0
            for ep in range(6):
                env.reset(seed=ep)
                policy.reset()
                assert policy.wrong_place == (prob == 1.0)
                wins += any(env.step(policy())[1] > 0 for _ in range(30))
            results[prob] = wins / 6
        assert results[0.0] >= 0.8 and results[1.0] == 0.0
    finally:
        env.close()


def test_ariel_collect_writes_a_lerobot_dataset(tmp_path):
    root = tmp_path / "prior"
    res = collect_tiny(root, "duck_in_bowl", trajectories=2, steps=6)
    assert "| put the duck in the bowl | forward | 2 |" in res.stdout
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/tiny", root=root)
    assert ds.num_episodes == 4 and ds.num_frames == 24
    frame = ds[5]
    assert frame["observation.images.top"].shape == (3, 48, 48)
    assert frame["observation.state"].shape == (16,)
    assert frame["observation.environment_state"].shape == (28,)
    assert frame["action"].shape == (7,)
    assert bool(frame["next.done"]) and frame["task"] in ("put the duck in the bowl", "take the duck out of the bowl")
    assert "next.reward" in ds.meta.stats
    table = read_task_table(root)
    assert table["take the duck out of the bowl"]["direction"] == "backward"
    assert table["put the duck in the bowl"]["reverse"] == "take the duck out of the bowl"
    report = json.loads((root / "meta" / "ariel_collection.json").read_text())
    assert report["per_task"]["duck_in_bowl"]["trajectories"] == 2
    before = {p: p.stat().st_mtime_ns for p in root.rglob("*")}
    again = collect_tiny(root, "duck_in_bowl", trajectories=2, steps=6)  # the same command: a finished job
    assert "| put the duck in the bowl | forward | 2 |" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in root.rglob("*")} == before


def test_ariel_collect_in_parallel_merges_one_dataset(tmp_path):
    root = tmp_path / "prior"
    collect_tiny(root, "duck_in_bowl,cube_in_box", trajectories=1, steps=5, repo_id="local/par", workers=2)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/par", root=root)
    assert ds.num_episodes == 4 and ds.num_frames == 20
    assert set(ds.meta.tasks.index) == {
        "put the duck in the bowl",
        "take the duck out of the bowl",
        "put the cube in the box",
        "take the cube out of the box",
    }
    assert [p.name for p in tmp_path.iterdir()] == ["prior"]  # the work dir is gone


def test_ariel_collect_bad_input_leaves_data_alone(tmp_path):
    root = tmp_path / "existing"
    root.mkdir()
    (root / "keep.txt").write_text("mine")
    res = _cli(f"--dataset.root={root}", "--tasks=duck_in_bowl", "--trajectories_per_task=1")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith("ariel-collect: error:")
    assert "already exists" in res.stderr and (root / "keep.txt").read_text() == "mine"
    new = f"--dataset.root={tmp_path / 'new'}"
    res = _cli(new, "--tasks=put the duck in the sink")
    assert res.returncode == 2 and "unknown task 'put the duck in the sink'" in res.stderr
    # bad flags and values: one line each, exit status 2
    for args, message in [
        ([new, "--steps=0"], "--steps must be at least 1"),
        ([new, "--wrong_place_prob=1.5"], "--wrong_place_prob must be in [0, 1]"),
        ([new, "--image_size=32"], "--image_size must be 48, 64 or 128, not 32"),
        ([new, "--workers=two"], "--workers: Couldn't parse 'two' into an int"),
        ([new, "--with_images=maybe"], "--with_images: Couldn't parse 'maybe' into a bool"),
        ([new, "--with_images"], "booleans take a value: --with_images=true or --with_images=false"),
        ([new, "--no_images=true"], "unrecognized arguments: --no_images=true"),
        (["--tasks=duck_in_bowl"], "--dataset.root is required"),
        ([f"--dataset={tmp_path / 'new'}"], "--dataset is a group of flags"),
    ]:
        res = run_cli_warm("ariel-collect", *args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1, res.stderr
        assert lines[0].startswith("ariel-collect: error: ") and message in lines[0], lines[0]
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("key", ["take the cube out of the box", "cube_out_of_box"])
def test_backward_names_resolve_to_their_pair(key):
    from lerobot_ariel.collect import check_tasks

    assert check_tasks([key, "cube_in_box"]) == ["cube_in_box"]


def _log_contents(directory):
    return [(task, {k: v.copy() for k, v in frames.items()}) for task, frames in PairLog(directory).episodes()]


@pytest.mark.parametrize("cut", [1, 4, 6, 9])
def test_a_pair_cut_short_resumes_into_the_same_trajectories(tmp_path, cut):
    """Killed after ``cut`` trajectories (mid-segment or on a segment's edge), the resumed pair is bit-identical."""
    cfg = CollectionConfig(repo_id="x/y", root=tmp_path, tasks=["cube_in_box"], trajectories_per_task=5, steps=12,
                           external_reset_every=3, with_images=False)  # fmt: skip
    collect_pair("cube_in_box", cfg, PairLog(tmp_path / "whole"), seed=5)
    whole = _log_contents(tmp_path / "whole")
    cut_log = PairLog(tmp_path / "cut")
    collect_pair("cube_in_box", cfg, cut_log, seed=5)
    cut_log.truncate(cut)
    (tmp_path / "cut" / "done.json").unlink()
    (tmp_path / "cut" / f"{cut:07d}.npz.partial").write_bytes(b"PK\x03\x04 half a zip")  # the one in flight
    ticks = []
    report = collect_pair("cube_in_box", cfg, PairLog(tmp_path / "cut"), seed=5, progress=ticks.append)
    assert sum(ticks) == len(whole) == 10
    resumed = _log_contents(tmp_path / "cut")
    assert [t for t, _ in resumed] == [t for t, _ in whole]
    for (_, a), (_, b) in zip(resumed, whole, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert report.per_task["cube_in_box"].trajectories == 5 and not list((tmp_path / "cut").glob("*.partial"))


def test_a_torn_trajectory_file_is_dropped_with_what_follows(tmp_path):
    cfg = CollectionConfig(repo_id="x/y", root=tmp_path, tasks=["cube_in_box"], trajectories_per_task=2, steps=5,
                           with_images=False)  # fmt: skip
    collect_pair("cube_in_box", cfg, PairLog(tmp_path / "p"), seed=1)
    (tmp_path / "p" / "0000001.npz").write_bytes(b"not a zip")  # a power cut after the rename
    assert len(PairLog(tmp_path / "p")) == 1


def test_ariel_collect_resumes_only_with_the_same_settings(tmp_path):
    root = tmp_path / "prior"
    work = tmp_path / ".prior.partial"
    work.mkdir()
    (work / "collection.json").write_text(json.dumps({"steps": 99}))
    (work / "cube_in_box").mkdir()
    res = _cli(f"--dataset.root={root}", "--tasks=cube_in_box", "--trajectories_per_task=1", "--with_images=false")
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert line.startswith("ariel-collect: error:") and "other settings" in line and "same flags" in line
    assert (work / "cube_in_box").exists() and not root.exists()  # nothing touched


def test_ariel_collect_waits_for_no_one_but_refuses_a_second_writer(tmp_path):
    import fcntl

    from lerobot_ariel.collect import collect, work_dir

    root = tmp_path / "prior"
    work = work_dir(root)
    work.mkdir()
    fd = os.open(work / "lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_SH)  # a live run (or one of its workers) holds it
    try:
        cfg = CollectionConfig(repo_id="x/y", root=root, tasks=["cube_in_box"], trajectories_per_task=1, steps=3,
                               with_images=False)  # fmt: skip
        with pytest.raises(FileExistsError, match="another ariel-collect is writing"):
            collect(cfg, show_progress=False)
    finally:
        os.close(fd)
    assert not root.exists()
