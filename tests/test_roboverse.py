"""convert-roboverse: a file in the original code's format -> LeRobotDataset, and its bad inputs."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def _traj(rng, n=5, task_idx=0, size=48):
    imgs = rng.integers(0, 256, (n + 1, size, size, 3), dtype=np.uint8)
    states = rng.normal(size=(n + 1, 10)).astype(np.float32)
    rewards = np.zeros(n)
    rewards[-2:] = 1.0
    return {
        "observations": [{"image": imgs[i], "state": states[i]} for i in range(n)],
        "next_observations": [{"image": imgs[i + 1], "state": states[i + 1]} for i in range(n)],
        "actions": rng.uniform(-1, 1, (n, 7)).astype(np.float32),
        "rewards": rewards,
        "terminals": np.zeros(n, dtype=bool),
        "agent_infos": [{} for _ in range(n)],
        "env_infos": [{"task_idx": task_idx} for _ in range(n)],
    }


def _save(path, trajs):
    arr = np.empty(len(trajs), dtype=object)
    arr[:] = trajs
    np.save(path, arr, allow_pickle=True)
    return path


def _tool(*args):
    exe = str(Path(sys.executable).with_name("ariel-dataset"))
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=600)


def test_round_trip_keeps_images_actions_rewards(tmp_path):
    rng = np.random.default_rng(0)
    trajs = [_traj(rng, task_idx=0), _traj(rng, task_idx=1), _traj(rng, n=4, task_idx=0)]
    src = _save(tmp_path / "data.npy", trajs)
    root = tmp_path / "converted"
    res = _tool(
        "convert-roboverse", "--input", str(src), "--root", str(root), "--repo-id", "local/rv",
        "--task-map", "0=duck_in_bowl,1=put the cup on the saucer:forward",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/rv", root=root)
    assert ds.num_episodes == 3 and ds.num_frames == 14
    i = 0
    for t in trajs:
        for s in range(len(t["actions"])):
            item = ds[i]
            img = (item["observation.images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            np.testing.assert_array_equal(img, t["observations"][s]["image"])
            np.testing.assert_allclose(item["action"].numpy(), t["actions"][s])
            np.testing.assert_allclose(item["observation.state"].numpy(), t["observations"][s]["state"])
            assert float(item["next.reward"]) == t["rewards"][s]
            assert bool(item["next.done"]) == (s == len(t["actions"]) - 1)
            i += 1
    assert ds[5]["task"] == "put the cup on the saucer"
    assert _tool("validate", "--root", str(root)).returncode == 0


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda t: t.pop("rewards"), "lacks ['rewards']"),
        (lambda t: t.__setitem__("env_infos", [{"task_idx": 7}] * 5), "task_idx 7, not in --task-map [0]"),
        (lambda t: t["observations"][0].__setitem__("image", np.zeros((48, 40, 3), np.uint8)), "expected HxWx3"),
        (lambda t: t.__setitem__("rewards", np.zeros(3)), "has 3 rewards for 5 actions"),
    ],
)
def test_bad_files_give_one_line_and_write_nothing(tmp_path, mutate, message):
    t = _traj(np.random.default_rng(1))
    mutate(t)
    src = _save(tmp_path / "bad.npy", [t])
    root = tmp_path / "out"
    res = _tool("convert-roboverse", "--input", str(src), "--root", str(root), "--task-map", "0=duck_in_bowl")
    assert res.returncode == 2
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("ariel-dataset: error:") and message in last, last
    assert not root.exists()


def test_empty_file_and_existing_output(tmp_path):
    src = _save(tmp_path / "empty.npy", [])
    res = _tool("convert-roboverse", "--input", str(src), "--root", str(tmp_path / "o"), "--task-map", "0=duck_in_bowl")
    assert res.returncode == 2 and "holds no trajectories" in res.stderr
    good = _save(tmp_path / "good.npy", [_traj(np.random.default_rng(2))])
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "mine.txt").write_text("keep")
    res = _tool("convert-roboverse", "--input", str(good), "--root", str(existing), "--task-map", "0=duck_in_bowl")
    assert res.returncode == 2 and "already exists" in res.stderr
    assert (existing / "mine.txt").read_text() == "keep"
    res = _tool("convert-roboverse", "--input", str(good), "--root", str(tmp_path / "o2"), "--task-map", "0=a cup")
    assert res.returncode == 2 and "append ':forward' or ':backward'" in res.stderr
