"""merge: prior data plus demos into one dataset, features aligned, tasks preserved."""

import json
from pathlib import Path

import numpy as np
import pytest
from _cli import collect_tiny, run_cli, run_cli_warm


def _run(name, *args):
    return run_cli(name, *args, timeout=600)


def _demos(root: Path, fps: int = 24, robot_type: str = "widowx_sim"):
    """Teleoperated-style demos of a new task: camera, state, action, labelled rewards; no env state."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.task_table import write_task_table
    from lerobot_ariel.tasks import default_registry

    feats = {
        "observation.images.top": {"dtype": "image", "shape": (48, 48, 3), "names": ["height", "width", "channels"]},
        "observation.state": {"dtype": "float32", "shape": (16,), "names": None},
        "action": {"dtype": "float32", "shape": (7,), "names": None},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
    }
    ds = LeRobotDataset.create(repo_id="local/demos", fps=fps, features=feats, root=root, robot_type=robot_type,
                               use_videos=False)  # fmt: skip
    rng = np.random.default_rng(0)
    for _ in range(2):
        for t in range(5):
            ds.add_frame(
                {
                    "observation.images.top": rng.integers(0, 255, (48, 48, 3), dtype=np.uint8),
                    "observation.state": rng.normal(size=16).astype(np.float32),
                    "action": rng.uniform(-1, 1, 7).astype(np.float32),
                    "next.reward": np.array([float(t == 4)], np.float32),
                    "next.done": np.array([t == 4]),
                    "task": "put the mug in the bowl",
                }
            )
        ds.save_episode()
    ds.finalize()
    write_task_table(root, default_registry(), ["mug_in_bowl"])
    return root


@pytest.fixture(scope="module")
def prior(tmp_path_factory):
    root = tmp_path_factory.mktemp("merge") / "prior"
    collect_tiny(root, "duck_in_bowl", trajectories=1, steps=6)
    return root


def test_merge_prior_and_demos(prior, tmp_path):
    demos = _demos(tmp_path / "demos")
    out = tmp_path / "merged"
    roots = f"--dataset.roots=[{prior},{demos}]"
    res = _run("ariel-dataset", "merge", roots, f"--output.root={out}")
    assert res.returncode == 2 and "['observation.environment_state'] are not in every dataset" in res.stderr
    assert not out.exists()
    res = _run("ariel-dataset", "merge", roots, f"--output.root={out}", "--drop_unshared=true",
               "--output.repo_id=local/merged")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/merged", root=out)
    assert ds.num_episodes == 4 and ds.num_frames == 22
    assert "observation.environment_state" not in ds.meta.features
    assert set(ds.meta.tasks.index) == {
        "put the duck in the bowl",
        "take the duck out of the bowl",
        "put the mug in the bowl",
    }
    table = json.loads((out / "meta" / "ariel_tasks.json").read_text())
    assert table["put the mug in the bowl"]["split"] == "test"
    assert _run("ariel-dataset", "validate", f"--dataset.root={out}").returncode == 0


def test_merge_refuses_mismatches(prior, tmp_path):
    other_fps = _demos(tmp_path / "fps10", fps=10)
    out = f"--output.root={tmp_path / 'o'}"
    res = _run("ariel-dataset", "merge", f"--dataset.roots=[{prior},{other_fps}]", out, "--drop_unshared=true")
    assert res.returncode == 2 and "different fps [10, 24]" in res.stderr
    real = _demos(tmp_path / "real", robot_type="widowx")
    res = run_cli_warm("ariel-dataset", "merge", f"--dataset.roots=[{prior},{real}]", out, "--drop_unshared=true")
    assert res.returncode == 2 and "different robot types" in res.stderr
    res = run_cli_warm("ariel-dataset", "merge", out)
    assert res.returncode == 2 and "--dataset.roots is required" in res.stderr
    res = run_cli_warm("ariel-dataset", "merge", f"--dataset.roots={prior}", out)  # not a list
    line = res.stderr.strip().splitlines()[-1]
    assert res.returncode == 2 and line.startswith("ariel-dataset: error: --dataset.roots"), line
    assert not (tmp_path / "o").exists()
