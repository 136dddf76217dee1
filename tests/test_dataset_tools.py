"""ariel-dataset info / validate / export-video, on data made here, and their errors."""

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _cli import collect_tiny, run_cli, run_cli_warm, tree_state

from lerobot_ariel.task_table import TASK_TABLE_FILE


def _tool(*args):
    return run_cli("ariel-dataset", *args, timeout=600)


def _tool_warm(*args):
    return run_cli_warm("ariel-dataset", *args)


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "prior"
    collect_tiny(root, "cube_in_box", trajectories=2, steps=8)
    return root


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_info_and_validate(collected):
    res = _tool("info", f"--dataset.root={collected}")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "4 episodes, 32 frames" in res.stdout
    assert "| put the cube in the box | forward | 2 | 16 |" in res.stdout
    assert "| take the cube out of the box | backward | 2 | 16 |" in res.stdout
    res = _tool("validate", f"--dataset.root={collected}")
    assert res.returncode == 0 and res.stdout.startswith("ok:")


def test_export_video(collected, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "ep.gif"
    res = _tool("export-video", f"--dataset.root={collected}", "--episode=1", f"--output={out}")
    assert res.returncode == 0, res.stderr[-2000:]
    frames = iio.imread(out)
    assert frames.shape[0] == 8 and frames.shape[1] >= 240 and frames.std() > 5
    res = _tool("export-video", f"--dataset.root={collected}", "--episode=99", f"--output={out}")
    assert res.returncode == 2 and "episode 99 does not exist" in res.stderr


def test_help_lists_commands_and_flags():
    res = _tool("--help")
    assert res.returncode == 0
    for command in ("info", "validate", "export-video", "convert-roboverse", "convert-minari", "label-rewards",
                    "merge", "push"):  # fmt: skip
        assert f"  {command} " in res.stdout, command
    for command, flags in [
        ("info", ["--dataset.root", "--dataset.repo_id"]),
        ("export-video", ["--dataset.root", "--episode", "--camera", "--output"]),
        ("convert-roboverse", ["--input", "--dataset.root", "--dataset.repo_id", "--task_map", "--fps"]),
        ("convert-minari", ["--minari_id", "--dataset.root", "--task", "--fps"]),
        ("label-rewards", ["--dataset.root", "--output.root", "--output.repo_id", "--labels", "--interactive",
                           "--directions"]),
        ("merge", ["--dataset.roots", "--output.root", "--output.repo_id", "--drop_unshared"]),
        ("push", ["--dataset.root", "--dataset.repo_id", "--private", "--license", "--branch"]),
    ]:  # fmt: skip
        res = _tool_warm(command, "--help")
        assert res.returncode == 0 and res.stdout.startswith(f"usage: ariel-dataset {command} "), res.stdout[:200]
        for flag in flags:
            assert flag in res.stdout, (command, flag)


def test_bad_commands_and_flags_are_one_line(collected):
    for args, message in [
        ([], "no command given; choose one of info, validate"),
        (["inspect"], "unknown command 'inspect'"),
        (["info"], "--dataset.root is required"),
        (["info", f"--dataset.path={collected}"], f"unrecognized arguments: --dataset.path={collected}"),
        (["export-video", f"--dataset.root={collected}", "--output=ep.avi"], "--output must end in .mp4 or .gif"),
        (["export-video", f"--dataset.root={collected}", "--episode=one", "--output=e.gif"],
         "--episode: Couldn't parse 'one' into an int"),
    ]:  # fmt: skip
        res = _tool_warm(*args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1, res.stderr
        assert lines[0].startswith("ariel-dataset: error: ") and message in lines[0], lines[0]


def _last_line(res):
    return res.stderr.strip().splitlines()[-1]


def test_validate_errors_are_one_clear_line(collected, tmp_path):
    res = _tool_warm("validate", f"--dataset.root={tmp_path / 'nothing'}")
    assert res.returncode == 2 and "is not a LeRobotDataset" in _last_line(res)

    # registry tasks need no side file (lerobot-edit-dataset drops it): their rows come from the registry
    no_table = _copy(collected, tmp_path / "no_table")
    (no_table / TASK_TABLE_FILE).unlink()
    assert _tool_warm("validate", f"--dataset.root={no_table}").returncode == 0
    assert not (no_table / TASK_TABLE_FILE).exists()  # validation reads only

    # a task in neither the side file nor the registry: one line naming it and the file to restore
    partial = _copy(collected, tmp_path / "partial")
    table = json.loads((partial / TASK_TABLE_FILE).read_text())
    table.pop("take the cube out of the box")
    (partial / TASK_TABLE_FILE).write_text(json.dumps(table))
    tasks = pd.read_parquet(partial / "meta" / "tasks.parquet")
    tasks.index = ["wipe the table" if t == "take the cube out of the box" else t for t in tasks.index]
    tasks.to_parquet(partial / "meta" / "tasks.parquet")
    res = _tool_warm("validate", f"--dataset.root={partial}")
    assert res.returncode == 2 and "wipe the table" in _last_line(res) and "ariel_tasks.json" in _last_line(res)
    # validation reads only: the files it was given are as they were
    assert json.loads((partial / TASK_TABLE_FILE).read_text()) == table

    # a dataset copied without its frames: the missing folder is named (LeRobot would ask the Hub for it)
    no_data = _copy(collected, tmp_path / "no_data")
    shutil.rmtree(no_data / "data")
    before = tree_state(no_data)
    res = _tool_warm("validate", f"--dataset.root={no_data}")
    assert res.returncode == 2 and "has no data/ folder (its frames)" in _last_line(res)
    assert "Cannot reach" not in res.stderr and "huggingface.co" not in res.stderr
    assert tree_state(no_data) == before


def _write_dataset(root: Path, with_reward: bool, reward_value: float = 1.0, action_value: float = 0.0):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    feats = {
        "observation.environment_state": {"dtype": "float32", "shape": (4,), "names": None},
        "action": {"dtype": "float32", "shape": (7,), "names": None},
    }
    if with_reward:
        feats["next.reward"] = {"dtype": "float32", "shape": (1,), "names": None}
        feats["next.done"] = {"dtype": "bool", "shape": (1,), "names": None}
    ds = LeRobotDataset.create(repo_id="local/made", fps=10, features=feats, root=root, use_videos=False)
    for t in range(3):
        frame = {
            "observation.environment_state": np.zeros(4, np.float32),
            "action": np.full(7, action_value if t == 1 else 0.0, np.float32),
            "task": "put the duck in the bowl",
        }
        if with_reward:
            frame["next.reward"] = np.array([reward_value if t == 2 else 0.0], np.float32)
            frame["next.done"] = np.array([t == 2])
        ds.add_frame(frame)
    ds.save_episode()
    ds.finalize()
    from lerobot_ariel.task_table import write_task_table
    from lerobot_ariel.tasks import default_registry

    write_task_table(root, default_registry(), ["duck_in_bowl"])


def test_dataset_without_rewards_is_refused(tmp_path):
    root = tmp_path / "demos"
    _write_dataset(root, with_reward=False)
    res = _tool("validate", f"--dataset.root={root}")
    assert res.returncode == 2
    assert "no 'next.reward' feature; label rewards first" in _last_line(res)


def test_dense_rewards_are_refused(tmp_path):
    root = tmp_path / "dense"
    _write_dataset(root, with_reward=True, reward_value=0.5)
    res = _tool("validate", f"--dataset.root={root}")
    assert res.returncode == 2 and "must be sparse 0/1, found [0.5]" in _last_line(res)
    good = tmp_path / "good"
    _write_dataset(good, with_reward=True)
    assert _tool("validate", f"--dataset.root={good}").returncode == 0


def test_nan_actions_are_refused(tmp_path):
    root = tmp_path / "nan"
    _write_dataset(root, with_reward=True, action_value=np.nan)
    res = _tool("validate", f"--dataset.root={root}")
    assert res.returncode == 2 and "'action' contains NaN or inf" in _last_line(res)
