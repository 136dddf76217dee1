"""convert-roboverse: a file in the original code's format -> LeRobotDataset, and its bad inputs."""


import numpy as np
import pytest
from _cli import run_cli, run_cli_warm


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
    return run_cli("ariel-dataset", *args, timeout=600)


def _tool_warm(*args):
    return run_cli_warm("ariel-dataset", *args)


def test_round_trip_keeps_images_actions_rewards(tmp_path):
    rng = np.random.default_rng(0)
    trajs = [_traj(rng, task_idx=0), _traj(rng, task_idx=1), _traj(rng, n=4, task_idx=0)]
    src = _save(tmp_path / "data.npy", trajs)
    root = tmp_path / "converted"
    res = _tool(
        "convert-roboverse", f"--input={src}", f"--dataset.root={root}", "--dataset.repo_id=local/rv",
        "--task_map=0=duck_in_bowl,1=put the cup on the saucer:forward",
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
    assert _tool("validate", f"--dataset.root={root}").returncode == 0


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda t: t.pop("rewards"), "lacks ['rewards']"),
        (lambda t: t.__setitem__("env_infos", [{"task_idx": 7}] * 5), "task_idx 7, not in --task_map [0]"),
        (lambda t: t["observations"][0].__setitem__("image", np.zeros((48, 40, 3), np.uint8)), "expected HxWx3"),
        (lambda t: t.__setitem__("rewards", np.zeros(3)), "has 3 rewards for 5 actions"),
    ],
)
def test_bad_files_give_one_line_and_write_nothing(tmp_path, mutate, message):
    t = _traj(np.random.default_rng(1))
    mutate(t)
    src = _save(tmp_path / "bad.npy", [t])
    root = tmp_path / "out"
    res = _tool_warm("convert-roboverse", f"--input={src}", f"--dataset.root={root}", "--task_map=0=duck_in_bowl")
    assert res.returncode == 2
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("ariel-dataset: error:") and message in last, last
    assert not root.exists()


def test_empty_file_and_existing_output(tmp_path):
    src = _save(tmp_path / "empty.npy", [])
    res = _tool("convert-roboverse", f"--input={src}", f"--dataset.root={tmp_path / 'o'}", "--task_map=0=duck_in_bowl")
    assert res.returncode == 2 and "holds no trajectories" in res.stderr
    good = _save(tmp_path / "good.npy", [_traj(np.random.default_rng(2))])
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "mine.txt").write_text("keep")
    res = _tool_warm("convert-roboverse", f"--input={good}", f"--dataset.root={existing}", "--task_map=0=duck_in_bowl")
    assert res.returncode == 2 and "already exists" in res.stderr
    assert (existing / "mine.txt").read_text() == "keep"
    res = _tool_warm("convert-roboverse", f"--input={good}", f"--dataset.root={tmp_path / 'o2'}", "--task_map=0=a cup")
    assert res.returncode == 2 and "append ':forward' or ':backward'" in res.stderr


# ---- safe loading and malformed structures: in process, through the CLI's main -------------------------------
def _convert(capsys, src, root, task_map="0=duck_in_bowl"):
    from lerobot_ariel.dataset_tools.cli import main

    code = main(["convert-roboverse", f"--input={src}", f"--dataset.root={root}", f"--task_map={task_map}"])
    return code, capsys.readouterr()


def _refused(capsys, src, root, message):
    code, out = _convert(capsys, src, root)
    lines = out.err.strip().splitlines()
    assert code == 2 and len(lines) == 1, out.err
    assert lines[0].startswith("ariel-dataset: error:") and message in lines[0], lines[0]
    assert not root.exists()


class _RunsCode:
    """Unpickles as os.system(command): what a stranger's file could do under np.load(allow_pickle=True)."""

    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        import os

        return os.system, (self.command,)


def test_a_pickle_that_would_run_code_is_refused_and_nothing_runs(tmp_path, capsys):
    import pickle

    marker = tmp_path / "ran"
    t = _traj(np.random.default_rng(3))
    t["agent_infos"][0] = {"payload": _RunsCode(f"touch {marker}")}
    src = _save(tmp_path / "evil.npy", [t])
    _refused(capsys, src, tmp_path / "out", "would run posix.system when unpickled")
    assert not marker.exists()
    # the same payload as a plain pickle (np.load reads those too)
    plain = tmp_path / "evil.pkl"
    plain.write_bytes(pickle.dumps([t]))
    _refused(capsys, plain, tmp_path / "out", "would run posix.system when unpickled")
    assert not marker.exists()
    # the file is really dangerous: numpy's own pickle loading runs it
    np.load(src, allow_pickle=True)
    assert marker.exists()


def test_plain_arrays_load_without_pickle_and_are_refused_as_not_trajectories(tmp_path, capsys):
    src = tmp_path / "floats.npy"
    np.save(src, np.zeros((3, 4)))
    _refused(capsys, src, tmp_path / "out", "holds a float64 array of shape (3, 4), not a list of trajectory dicts")
    garbage = tmp_path / "garbage.npy"
    garbage.write_bytes(b"\x93NUMPY\x01\x00garbage")
    _refused(capsys, garbage, tmp_path / "out", "is not a .npy file numpy can read")
    truncated = tmp_path / "truncated.npy"
    truncated.write_bytes(_save(tmp_path / "whole.npy", [_traj(np.random.default_rng(4))]).read_bytes()[:400])
    _refused(capsys, truncated, tmp_path / "out", "is not a .npy file numpy can read")


def _set_obs(s, value):
    return lambda t: t["observations"].__setitem__(s, value)


def _set_image(s, image):
    return lambda t: t["observations"][s].__setitem__("image", image)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (_set_obs(2, np.zeros(3)), "trajectory 0 step 2: the observation is a ndarray, expected a dict"),
        (lambda t: t["observations"][1].pop("image"), "trajectory 0 step 1: observation has no 'image'"),
        (lambda t: t["observations"][3].pop("state"), "trajectory 0 step 3: has no 'state', unlike step 0"),
        (lambda t: t["observations"][1].__setitem__("state", np.zeros(4)), "state vectors of different lengths"),
        (lambda t: t.__setitem__("actions", "left"), "trajectory 0: actions is a str, expected a list or an array"),
        (lambda t: t.__setitem__("actions", [[0.0] * 7] * 4 + [[0.0] * 6]), "actions is not a numeric array"),
        (lambda t: t["actions"].__setitem__((1, 2), np.nan), "trajectory 0: actions holds NaN or inf"),
        (lambda t: t.__setitem__("rewards", ["a"] * 5), "rewards has dtype <U1, expected numbers"),
        (lambda t: t["env_infos"].__setitem__(4, 0), "step 4: env_infos entry is a int, expected a dict"),
        (lambda t: t["env_infos"].__setitem__(0, {"task_idx": "0"}), "step 0: has task_idx '0', not in --task_map"),
        (lambda t: t["observations"][2].__setitem__("state", np.full(10, np.inf)), "step 2: state holds NaN or inf"),
        (_set_image(1, np.full((48, 48, 3), 300.0)), "step 1: image values span [300, 300]; expected 0..255"),
        (_set_image(2, np.full((48, 48, 3), np.nan)), "trajectory 0 step 2: image holds NaN or inf"),
        (_set_image(0, np.full((48, 48, 3), 256, np.int16)), "step 0: image values span [256, 256]"),
        (_set_image(3, np.full((48, 48, 3), -1, np.int64)), "step 3: image values span [-1, -1]"),
        (_set_image(0, np.full((48, 48, 3), -0.5)), "step 0: image values span [-0.5, -0.5]"),
        (_set_image(0, np.ones((48, 48, 3), bool)), "image has dtype bool, expected numbers"),
    ],
)
def test_each_malformed_structure_is_one_line_and_writes_nothing(tmp_path, capsys, mutate, message):
    t = _traj(np.random.default_rng(5))
    mutate(t)
    _refused(capsys, _save(tmp_path / "bad.npy", [t]), tmp_path / "out", message)


def test_float_images_are_scaled_or_rounded_never_wrapped(tmp_path, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rng = np.random.default_rng(6)
    expected = rng.integers(0, 256, (2, 5, 48, 48, 3)).astype(np.uint8)
    unit, byte = _traj(rng), _traj(rng)
    for s in range(5):
        unit["observations"][s]["image"] = expected[0, s].astype(np.float32) / 255  # 0..1 floats
        noisy = expected[1, s] + rng.uniform(-0.4, 0.4, (48, 48, 3))  # 0..255 floats, off the integers
        byte["observations"][s]["image"] = noisy.clip(0, 255)
    for i, t in enumerate((unit, byte)):
        root = tmp_path / f"out{i}"
        code, out = _convert(capsys, _save(tmp_path / f"f{i}.npy", [t]), root)
        assert code == 0, out.err
        ds = LeRobotDataset(f"local/f{i}", root=root)
        for s in range(5):
            img = (ds[s]["observation.images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            np.testing.assert_array_equal(img, expected[i, s])
