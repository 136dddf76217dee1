"""label-rewards: recorded demos without rewards get sparse rewards from per-episode labels."""

import json

import numpy as np
import pytest
import torch
from _cli import run_cli, run_cli_warm


def _tool(*args, stdin=None):
    return run_cli("ariel-dataset", *args, stdin=stdin, timeout=600)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """A dataset shaped like lerobot-record's output: observations and actions, no rewards."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("demos") / "demos"
    feats = {
        "observation.images.top": {"dtype": "image", "shape": (48, 48, 3), "names": ["height", "width", "channels"]},
        "observation.state": {"dtype": "float32", "shape": (16,), "names": None},
        "action": {"dtype": "float32", "shape": (7,), "names": None},
    }
    ds = LeRobotDataset.create(repo_id="local/demos", fps=24, features=feats, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for ep, task in enumerate(["put the duck in the bowl", "put the duck in the bowl", "put the cup on the saucer"]):
        for _ in range(4 + ep):
            ds.add_frame(
                {
                    "observation.images.top": rng.integers(0, 255, (48, 48, 3), dtype=np.uint8),
                    "observation.state": rng.normal(size=16).astype(np.float32),
                    "action": rng.uniform(-1, 1, 7).astype(np.float32),
                    "task": task,
                }
            )
        ds.save_episode()
    ds.finalize()
    return root


def test_labels_from_a_file(demos, tmp_path):
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"0": 1, "1": 0, "2": 1}))
    out = tmp_path / "labelled"
    before = sorted(p.relative_to(demos) for p in demos.rglob("*"))
    res = _tool("label-rewards", f"--dataset.root={demos}", f"--output.root={out}", f"--labels={labels}",
                "--directions={put the cup on the saucer: forward}", "--output.repo_id=local/demos")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert "labelled 3 episodes (2 successes)" in res.stdout
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/demos", root=out)
    hf = ds.hf_dataset.with_format("numpy")
    reward = np.asarray(hf["next.reward"]).reshape(-1)
    done = np.asarray(hf["next.done"]).reshape(-1)
    # episodes of 4, 5, 6 frames: success 1, 0, 1 on the last two frames
    np.testing.assert_array_equal(np.nonzero(done)[0], [3, 8, 14])
    np.testing.assert_array_equal(np.nonzero(reward)[0], [2, 3, 13, 14])
    # what the critic trains on: (s, s') through the ariel policy's delta indices; a padded s' is left out
    # (the last frame of each episode), so a success reaches the critic only through the frame before it
    labelled = LeRobotDataset("local/demos", root=out, delta_timestamps={
        k: [0.0, 1 / ds.fps] for k in ("observation.state", "observation.images.top")})  # fmt: skip
    rows = [labelled[i] for i in range(len(labelled))]
    critic = [i for i, r in enumerate(rows) if r["next.reward"] > 0 and not r["observation.state_is_pad"][1]]
    assert critic == [2, 13], critic
    torch.testing.assert_close(rows[2]["observation.state"][1], rows[3]["observation.state"][0])
    assert "next.reward" in ds.meta.stats and "next.done" in ds.meta.stats
    assert _tool("validate", f"--dataset.root={out}").returncode == 0
    table = json.loads((out / "meta" / "ariel_tasks.json").read_text())
    assert table["put the cup on the saucer"]["direction"] == "forward"
    assert table["put the duck in the bowl"]["reverse"] == "take the duck out of the bowl"
    assert sorted(p.relative_to(demos) for p in demos.rglob("*")) == before  # the source is only read


def test_next_observation_columns(demos, tmp_path):
    """--next_observations=true: s' columns for the state and the camera, the last frame absorbing."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    labels = tmp_path / "labels.txt"
    labels.write_text("0 1\n1 0\n2 1\n")
    out = tmp_path / "labelled"
    res = _tool("label-rewards", f"--dataset.root={demos}", f"--output.root={out}", f"--labels={labels}",
                "--directions={put the cup on the saucer: forward}", "--next_observations=true")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    ds = LeRobotDataset("local/demos", root=out)
    assert {"observation.next_state", "observation.next_images.top"} <= set(ds.meta.features)
    assert ds.meta.features["observation.next_images.top"]["dtype"] == "image"
    rows = [ds[i] for i in range(len(ds))]
    last = {3, 8, 14}
    for i, row in enumerate(rows):
        after = rows[i] if i in last else rows[i + 1]  # the next frame of the episode, or the last one again
        for key in ("state", "images.top"):
            torch.testing.assert_close(row[f"observation.next_{key}"], after[f"observation.{key}"])
    # every labelled success is a transition with its own s' (columns: no padding to leave out)
    assert [i for i, r in enumerate(rows) if r["next.reward"] > 0] == [2, 3, 13, 14]
    # and the critic trains on all of them, the episodes' last frames included: a policy reading s' from the
    # columns keeps every frame of a batch of the whole dataset in its critic loss
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_ariel.policies.ariel import ARIELConfig

    cfg = ARIELConfig(device="cpu", next_observations="columns", hidden_dims=[16], push_to_hub=False)
    policy = make_policy(cfg, ds_meta=ds.meta)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    keys = ["observation.images.top", "observation.state", "observation.next_images.top", "observation.next_state",
            "action", "next.reward", "next.done"]  # fmt: skip
    batch = {k: torch.stack([torch.as_tensor(r[k]) for r in rows]) for k in keys}
    batch["task"] = [r["task"] for r in rows]
    _, info = policy.forward(pre(batch))
    assert info["valid_next"] == 1.0 and info["reward"] == pytest.approx(4 / len(rows))
    assert "observation.next_state" in ds.meta.stats
    assert _tool("validate", f"--dataset.root={out}").returncode == 0
    res = run_cli_warm("ariel-dataset", "label-rewards", f"--dataset.root={out}", f"--output.root={tmp_path / 'again'}",
                       f"--labels={labels}", "--next_observations=true")  # fmt: skip
    assert res.returncode == 2 and "already has next.reward" in res.stderr


def test_interactive_reward_query(demos, tmp_path):
    out = tmp_path / "asked"
    res = _tool("label-rewards", f"--dataset.root={demos}", f"--output.root={out}", "--interactive=true",
                '--directions={"put the cup on the saucer": forward}', stdin="y\nmaybe\nn\nyes\n")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.count("success? [y/n]") == 4  # 'maybe' is asked again
    assert "labelled 3 episodes (2 successes)" in res.stdout


def test_label_errors(demos, tmp_path):
    labels = tmp_path / "labels.txt"
    labels.write_text("0 yes\n1 no\n")
    paths = (f"--dataset.root={demos}", f"--output.root={tmp_path / 'o'}")
    res = _tool("label-rewards", *paths, f"--labels={labels}", "--directions={put the cup on the saucer: forward}")
    assert res.returncode == 2 and "no label for episode(s) [2]" in res.stderr
    labels.write_text("0 yes\n1 no\n2 yes\n")
    res = run_cli_warm("ariel-dataset", "label-rewards", *paths, f"--labels={labels}")
    assert res.returncode == 2 and "give their direction" in res.stderr
    labels.write_text("0 perhaps\n")
    res = run_cli_warm("ariel-dataset", "label-rewards", *paths, f"--labels={labels}")
    assert res.returncode == 2 and "is not one of 1/0/yes/no" in res.stderr
    for flags, message in [
        ((), "give one of --labels=FILE and --interactive=true"),
        ((f"--labels={labels}", "--interactive=true"), "give one of --labels=FILE and --interactive=true"),
        ((f"--labels={labels}", "--directions={put the cup on the saucer: sideways}"),
         "--directions: 'put the cup on the saucer' must be forward or backward, not 'sideways'"),
    ]:  # fmt: skip
        res = run_cli_warm("ariel-dataset", "label-rewards", *paths, *flags)
        assert res.returncode == 2 and res.stderr.strip().splitlines() == [f"ariel-dataset: error: {message}"]
    assert not (tmp_path / "o").exists()


def test_next_observations_refuse_video_and_existing_columns(tmp_path):
    """A video camera has no column to hold s', and a dataset that has s' already is not given a second one."""
    from types import SimpleNamespace

    from dataset_tools.inspect import DatasetError
    from dataset_tools.label_rewards import next_observation_columns

    video = {"dtype": "video", "shape": (48, 48, 3), "names": ["height", "width", "channels"]}
    state = {"dtype": "float32", "shape": (16,), "names": None}
    last = np.array([False, True])
    ds = SimpleNamespace(root=tmp_path, meta=SimpleNamespace(features={"observation.images.top": video,
                                                                       "observation.state": state}))  # fmt: skip
    with pytest.raises(DatasetError, match=r"stores \['observation.images.top'\] as video.*--dataset.video=false"):
        next_observation_columns(ds, last)
    ds.meta.features = {"observation.state": state, "observation.next_state": state}
    with pytest.raises(DatasetError, match=r"already has \['observation.next_state'\]"):
        next_observation_columns(ds, last)
