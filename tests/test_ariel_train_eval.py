"""The `ariel` policy through LeRobot's own CLIs, for real on tiny data, offline: lerobot-train trains,
checkpoints and resumes; lerobot-eval loads the checkpoint, reports pc_success and writes videos; bad
datasets and configs stop lerobot-train with one clear error (no traceback) before training starts, and
change nothing on disk."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from _cli import assert_one_line_error, collect_tiny, run_cli, run_cli_warm, tree_state, without_torchcodec_noise

TASK = "put the duck in the bowl"
TRAIN_FLAGS = [
    "--policy.type=ariel",
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--num_workers=0",
    "--wandb.enable=false",
    "--log_freq=1",
]


@pytest.fixture(scope="module")
def state_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "state"
    collect_tiny(root, "duck_in_bowl", 3, 8, "local/tiny_state", 1, "--with_images=false")
    return root


@pytest.fixture(scope="module")
def state_next_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "state_next"
    collect_tiny(root, "duck_in_bowl", 3, 8, "local/tiny_state_next", 1, "--with_images=false",
                 "--next_observations=true")  # fmt: skip
    return root


@pytest.fixture(scope="module")
def image_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "images"
    collect_tiny(root, "duck_in_bowl", 2, 6, "local/tiny_images")
    return root


@pytest.fixture(scope="module")
def image_next_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "images_next"
    collect_tiny(root, "duck_in_bowl", 2, 6, "local/tiny_images_next", 1, "--next_observations=true")
    return root


def _train(data: Path, out: Path, *flags, env: dict | None = None, warm: bool = False, cold: bool = False):
    args = ("lerobot-train", *TRAIN_FLAGS, f"--dataset.repo_id=local/{data.name}", f"--dataset.root={data}",
            f"--output_dir={out}", *flags)  # fmt: skip
    return run_cli_warm(*args) if warm else run_cli(*args, env=env, cold=cold)


def _eval(policy_dir: Path, out: Path, *flags):
    return run_cli(
        "lerobot-eval", f"--policy.path={policy_dir}", "--policy.device=cpu", "--env.type=ariel_widowx",
        "--env.episode_length=6", "--eval.n_episodes=2", "--eval.batch_size=2", f"--output_dir={out}", *flags,
    )  # fmt: skip


def test_train_checkpoint_resume_and_eval_state_policy(state_data, tmp_path):
    out = tmp_path / "train"
    res = _train(state_data, out, "--policy.encoder=mlp", "--batch_size=16", "--steps=4", "--save_freq=2")
    assert res.returncode == 0, res.stderr[-3000:]
    ckpts = out / "checkpoints"
    assert sorted(p.name for p in ckpts.iterdir()) == ["000002", "000004", "last"]
    model = ckpts / "last" / "pretrained_model"
    config = json.loads((model / "config.json").read_text())
    assert config["type"] == "ariel" and config["tasks"] == [TASK, "take the duck out of the bowl"]
    assert config["task_directions"] == ["forward", "backward"]
    assert "critic_loss" in res.stderr + res.stdout and "weight_ess" in res.stderr + res.stdout

    res = run_cli(
        "lerobot-train", f"--config_path={model / 'train_config.json'}", "--resume=true", "--steps=6", "--save_freq=2"
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert (ckpts / "000006").is_dir()
    step = json.loads((ckpts / "last" / "training_state" / "training_step.json").read_text())
    assert step["step"] == 6
    assert "Resum" in res.stderr + res.stdout or "resum" in res.stderr + res.stdout

    ev = tmp_path / "eval"
    res = _eval(model, ev, f"--env.task={TASK}", "--env.obs_type=state")
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((ev / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2 and 0.0 <= info["overall"]["pc_success"] <= 100.0
    assert len(list((ev / "videos").rglob("*.mp4"))) == 2

    # several tasks in one lerobot-eval call: one group per task
    ev = tmp_path / "eval_multi"
    res = _eval(model, ev, "--env.task=duck_in_bowl,duck_out_of_bowl", "--env.obs_type=state")
    assert res.returncode == 0, res.stderr[-3000:]
    groups = json.loads((ev / "eval_info.json").read_text())["per_group"]
    assert set(groups) == {"duck_in_bowl", "duck_out_of_bowl"} and all(g["n_episodes"] == 2 for g in groups.values())

    # a state policy on image observations: one clear line
    res = _eval(model, tmp_path / "eval_bad", f"--env.task={TASK}", "--env.obs_type=pixels_agent_pos")
    line = assert_one_line_error(res, "lerobot-eval", "needs observation.environment_state")
    assert "--env.obs_type=state" in line


def test_next_observation_columns_train_and_eval(state_next_data, state_data, tmp_path):
    from safetensors.torch import load_file

    out = tmp_path / "train"
    res = _train(state_next_data, out, "--policy.encoder=mlp", "--policy.next_observations=columns", "--batch_size=16",
                 "--steps=4", "--save_freq=4")  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "critic_loss" in res.stderr + res.stdout
    model = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((model / "config.json").read_text())
    assert config["next_observations"] == "columns"
    # s' is normalised with exactly the statistics of s
    stats = load_file(next(model.glob("policy_preprocessor_step_*_normalizer_processor.safetensors")))
    for key in ("observation.state", "observation.environment_state"):
        nkey = key.replace("observation.", "observation.next_")
        assert np.allclose(stats[f"{nkey}.mean"].numpy(), stats[f"{key}.mean"].numpy())
        assert np.allclose(stats[f"{nkey}.std"].numpy(), stats[f"{key}.std"].numpy())
    ev = tmp_path / "eval"
    res = _eval(model, ev, f"--env.task={TASK}", "--env.obs_type=state")  # the env has no s' columns: not needed
    assert res.returncode == 0, res.stderr[-3000:]
    # columns asked for on data without them: one line, before training
    res = _train(state_data, tmp_path / "bad", "--policy.encoder=mlp", "--policy.next_observations=columns",
                 "--batch_size=4", "--steps=2")  # fmt: skip
    assert_one_line_error(res, "lerobot-train", "ariel-collect --next_observations=true")
    assert not (tmp_path / "bad" / "checkpoints").exists()


def test_an_image_policy_trains_on_next_observation_columns(image_next_data, tmp_path):
    """ariel-collect --next_observations=true keeps s' of the camera too, so an image policy trains with
    --policy.next_observations=columns: no delta-index query, and the last action of each episode, whose s'
    exists nowhere else, is a transition the critic sees."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/tiny_images_next", root=image_next_data)
    for t in (0, 3, 7):  # s' of a frame is the next frame of its episode (episodes of 6 frames)
        assert bool((ds[t]["observation.next_images.top"] == ds[t + 1]["observation.images.top"]).all())
        assert bool((ds[t]["observation.next_state"] == ds[t + 1]["observation.state"]).all())
    assert not bool((ds[5]["observation.next_images.top"] == ds[6]["observation.images.top"]).all())  # its own
    out = tmp_path / "train"
    res = _train(image_next_data, out, "--policy.next_observations=columns", "--batch_size=8", "--steps=2",
                 "--save_freq=2")  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    config = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert config["next_observations"] == "columns" and config["encoder"] == "cnn"


def test_train_and_eval_image_policy(image_data, tmp_path):
    out = tmp_path / "train"
    res = _train(image_data, out, "--batch_size=8", "--steps=2", "--save_freq=2")
    assert res.returncode == 0, res.stderr[-3000:]
    model = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((model / "config.json").read_text())
    assert config["encoder"] == "cnn" and config["image_size"] == 48
    ev = tmp_path / "eval"
    res = _eval(model, ev, f"--env.task={TASK}", "--env.obs_type=pixels_agent_pos")
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads((ev / "eval_info.json").read_text())["overall"]["n_episodes"] == 2
    # the CNN was built for 48x48: a 64x64 env is refused with what to do
    res = _eval(model, tmp_path / "eval64", f"--env.task={TASK}", "--env.image_size=64")
    assert_one_line_error(res, "lerobot-eval", "--env.image_size=48")


_STATE_FEATURES = {  # a state-only dataset's inputs and action, as ariel-collect --with_images=false writes them
    "observation.state": {"dtype": "float32", "shape": (16,), "names": None},
    "observation.environment_state": {"dtype": "float32", "shape": (28,), "names": None},
    "action": {"dtype": "float32", "shape": (7,), "names": None},
}


def _no_reward_dataset(root: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create(
        repo_id="local/no_reward",
        fps=24,
        root=root,
        use_videos=False,
        features=dict(_STATE_FEATURES),
    )
    for _ in range(4):
        ds.add_frame(
            {
                "observation.state": np.zeros(16, np.float32),
                "observation.environment_state": np.zeros(28, np.float32),
                "action": np.zeros(7, np.float32),
                "task": TASK,
            }
        )
    ds.save_episode()
    ds.finalize()


def _nan_action_dataset(root: Path, finite_stats: bool = False) -> None:
    """Two episodes of four frames, one action NaN. ``finite_stats``: meta/stats.json then claims finite
    action statistics (as statistics from elsewhere might), so only the batches show the NaN."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create(
        repo_id=f"local/{root.name}",
        fps=24,
        root=root,
        use_videos=False,
        features={
            **_STATE_FEATURES,
            "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
            "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        },
    )
    rng = np.random.default_rng(0)
    for episode in range(2):
        for t in range(4):
            action = rng.uniform(-1, 1, 7).astype(np.float32)
            if episode == 0 and t == 2:
                action[3] = np.nan
            ds.add_frame(
                {
                    "observation.state": rng.normal(size=16).astype(np.float32),
                    "observation.environment_state": rng.normal(size=28).astype(np.float32),
                    "action": action,
                    "next.reward": np.array([float(t == 3)], np.float32),
                    "next.done": np.array([t == 3]),
                    "task": TASK,
                }
            )
        ds.save_episode()
    ds.finalize()
    if finite_stats:
        path = root / "meta" / "stats.json"
        stats = json.loads(path.read_text())
        for name, value in stats["action"].items():
            stats["action"][name] = np.nan_to_num(np.asarray(value, dtype=float)).tolist()
        path.write_text(json.dumps(stats))


def test_bad_inputs_stop_before_training(state_data, image_data, tmp_path):
    cases = []
    no_reward = tmp_path / "no_reward"
    _no_reward_dataset(no_reward)
    cases.append((no_reward, ["--policy.encoder=mlp"], "has no next.reward or next.done"))
    nan_action = tmp_path / "nan_action"
    _nan_action_dataset(nan_action)
    validate = f"run `ariel-dataset validate --dataset.root={nan_action}`"
    cases.append((nan_action, ["--policy.encoder=mlp"], ("action holds NaN or inf", validate)))
    cases.append((image_data, ["--policy.image_size=64"], "built for 64x64 images but observation.images.top is 48x48"))
    cases.append((state_data, ['--policy.tasks=["put the duck in the bowl"]', "--policy.encoder=mlp"],
                  "tasks the policy does not know: take the duck out of the bowl"))  # fmt: skip
    cases.append((state_data, [], "needs a camera image"))
    for i, (data, flags, message) in enumerate(cases):
        out = tmp_path / f"out{i}"
        before = tree_state(data)
        # the first as a user runs it, the others forked warm
        res = _train(data, out, "--batch_size=4", "--steps=2", *flags, warm=i > 0, cold=i == 0)
        parts = (message,) if isinstance(message, str) else message
        line = assert_one_line_error(res, "lerobot-train", parts[0])
        assert all(part in line for part in parts), (parts, line)
        assert "Start offline training" not in res.stderr + res.stdout
        assert not (out / "checkpoints").exists() and tree_state(data) == before


def test_a_non_finite_batch_stops_training_before_any_update(tmp_path):
    data = tmp_path / "nan_batch"
    _nan_action_dataset(data, finite_stats=True)
    before = tree_state(data)
    out = tmp_path / "out"
    # one batch holds all 8 frames, the NaN one included
    res = _train(data, out, "--policy.encoder=mlp", "--batch_size=8", "--steps=2", "--save_freq=1")
    assert_one_line_error(res, "lerobot-train", "the training batch's 'action' holds NaN or inf")
    assert not (out / "checkpoints").exists() and tree_state(data) == before
    # ARIEL_TRACEBACK=1: the full traceback, for a bug report
    res = _train(data, tmp_path / "out_tb", "--policy.encoder=mlp", "--batch_size=8", "--steps=2",
                 env={**os.environ, "ARIEL_TRACEBACK": "1"})  # fmt: skip
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode != 0 and "Traceback (most recent call last)" in err
    assert "ARIELConfigError: the training batch's 'action' holds NaN or inf" in err


@pytest.mark.parametrize("recipe, data", [("offline_state_cpu.json", "state"), ("offline_image_gpu.json", "images")])
def test_shipped_recipes_run_with_lerobot_train(recipe, data, state_next_data, image_data, tmp_path):
    import lerobot_ariel.configs

    path = Path(lerobot_ariel.configs.__file__).parent / "recipes" / recipe
    root = state_next_data if data == "state" else image_data
    out = tmp_path / "out"
    res = run_cli(
        "lerobot-train", f"--config_path={path}", f"--dataset.root={root}", f"--output_dir={out}",
        "--steps=2", "--batch_size=8", "--num_workers=0", "--policy.device=cpu", "--save_freq=2",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    config = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert config["encoder"] == ("mlp" if data == "state" else "cnn")
