"""The paper's transfer with demonstrations, on widowx_sim from start to end: demos recorded with the stock
lerobot-record, labelled, merged with the prior data, lerobot-train on both, ariel-finetune --demos.root."""

import json

import numpy as np
import pytest
from _cli import run_cli

from lerobot_ariel.dataset_schema import ACTION_NAMES, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES, STATE_NAMES

TARGET = "put the duck in the box"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec") / "demos_raw"
    res = run_cli(
        "lerobot-record", "--robot.type=widowx_sim", "--robot.task=duck_in_box", "--teleop.type=ariel_scripted",
        "--dataset.repo_id=local/demos_raw", f"--dataset.root={root}", f"--dataset.single_task={TARGET}",
        "--dataset.num_episodes=2", "--dataset.episode_time_s=3", "--dataset.reset_time_s=0", "--dataset.fps=24",
        "--dataset.video=false", "--dataset.push_to_hub=false", "--play_sounds=false", "--display_data=false",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    return root


def test_recorded_demos_become_ariel_data_and_train_and_finetune(recorded, offline_images, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    prior, _ = offline_images
    raw = LeRobotDataset("local/demos_raw", root=recorded)
    assert raw.meta.total_episodes == 2 and raw.meta.robot_type == "widowx_sim"
    assert raw.meta.features["observation.state"]["names"] == list(ROBOT_STATE_NAMES)
    assert raw.meta.features["action"]["names"] == list(ROBOT_ACTION_NAMES)

    labels = tmp_path / "labels.txt"
    labels.write_text("0 1\n1 0\n")  # what the teleoperators' success/failure buttons write
    demos = tmp_path / "demos"
    res = run_cli("ariel-dataset", "label-rewards", f"--dataset.root={recorded}", f"--labels={labels}",
                  f"--output.root={demos}")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    info = json.loads((demos / "meta" / "info.json").read_text())
    assert info["features"]["observation.state"]["names"] == list(STATE_NAMES)  # the schema's, to merge
    assert info["features"]["action"]["names"] == list(ACTION_NAMES)
    d = LeRobotDataset("local/demos", root=demos)
    rewards = np.asarray(d.hf_dataset.with_format("numpy")["next.reward"]).reshape(-1)
    episode = np.asarray(d.hf_dataset.with_format("numpy")["episode_index"]).reshape(-1)
    # the success on the last two frames: the last one's s' is padding, the one before it reaches the critic
    assert rewards.sum() == 2 and list(rewards[episode == 0][-2:]) == [1, 1]

    merged = tmp_path / "merged"
    res = run_cli("ariel-dataset", "merge", f"--dataset.roots=[{prior},{demos}]", f"--output.root={merged}",
                  "--drop_unshared=true")  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    res = run_cli("ariel-dataset", "validate", f"--dataset.root={merged}")
    assert res.returncode == 0, res.stderr[-2000:]

    train = tmp_path / "train"
    res = run_cli(
        "lerobot-train", "--policy.type=ariel", "--policy.device=cpu", "--policy.push_to_hub=false",
        "--num_workers=0", "--wandb.enable=false", "--batch_size=8", "--steps=2", "--save_freq=2",
        "--dataset.repo_id=local/merged", f"--dataset.root={merged}", f"--output_dir={train}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    policy = train / "checkpoints" / "last" / "pretrained_model"
    assert TARGET in json.loads((policy / "config.json").read_text())["tasks"]

    out = tmp_path / "ft"
    res = run_cli(
        "ariel-finetune", f"--policy.path={policy}", "--task=duck_in_box", f"--prior.root={prior}",
        f"--demos.root={demos}", f"--output_dir={out}", "--total_trials=3", "--trajectory_length=5",
        "--warmup_trajectories=1", "--updates_per_trajectory=1", "--batch_size=8", "--eval_episodes=0",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    state = json.loads((out / "loop_state.json").read_text())
    assert state["trial"] == 3 and state["updates"] > 0
