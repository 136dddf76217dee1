"""LeRobot builds and drives our env from the same flags lerobot-eval takes."""

import subprocess
import sys
from dataclasses import dataclass

import draccus
import numpy as np
import pytest
import torch
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env
from lerobot.envs.utils import env_to_policy_features, preprocess_observation

import lerobot_ariel  # noqa: F401


@dataclass
class _Cli:
    """The ``--env.*`` part of lerobot-eval's config."""

    env: EnvConfig


def _parse(*args):
    return draccus.parse(config_class=_Cli, args=[a.replace("--", "--env.", 1) for a in args]).env


def test_plugin_discovery_registers_the_env_and_policy_types():
    """A bare LeRobot process finds the distribution by name and registers ``ariel_widowx`` and ``ariel``;
    LeRobot's factory then finds the policy class and processors by its naming convention."""
    code = (
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.envs.configs import EnvConfig\n"
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "assert 'ariel_widowx' not in EnvConfig.get_known_choices()\n"
        "assert 'ariel' not in PreTrainedConfig.get_known_choices()\n"
        "register_third_party_plugins()\n"
        "from lerobot.policies.factory import get_policy_class\n"
        "print(EnvConfig.get_choice_class('ariel_widowx').__name__, get_policy_class('ariel').__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "ArielWidowXEnvConfig ARIELPolicy"


def test_env_task_lists_and_splits():
    cfg = _parse("--type=ariel_widowx", "--task=duck_in_bowl, take the duck out of the bowl")
    assert cfg.task_names == ["duck_in_bowl", "duck_out_of_bowl"] and cfg.gym_kwargs["task"] == "duck_in_bowl"
    assert len(_parse("--type=ariel_widowx", "--task=train").task_names) == 16
    assert len(_parse("--type=ariel_widowx", "--task=all").task_names) == 34
    with pytest.raises(Exception) as err:
        _parse("--type=ariel_widowx", "--task=duck_in_bowl,nope")
    assert "unknown task 'nope'" in str(err.value.__cause__)


def test_cli_flags_build_the_config():
    cfg = _parse("--type=ariel_widowx", "--task=put the cube in the box", "--image_size=64")
    assert cfg.type == "ariel_widowx" and cfg.task == "cube_in_box"
    feats = env_to_policy_features(cfg)
    assert feats["observation.images.top"].shape == (3, 64, 64)
    assert feats["observation.state"].shape == (16,)
    assert feats["action"].shape == (7,)


def test_state_obs_type_features():
    cfg = _parse("--type=ariel_widowx", "--task=duck_in_bowl", "--obs_type=state")
    feats = env_to_policy_features(cfg)
    assert set(feats) == {"action", "observation.state", "observation.environment_state"}
    assert feats["observation.environment_state"].shape == (28,)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--task=put the duck in the sink"], "unknown task 'put the duck in the sink'"),
        (["--image_size=32"], "unsupported image size 32"),
        (["--obs_type=depth"], "unknown obs_type 'depth'"),
        (["--episode_length=0"], "episode_length must be at least 1"),
        (["--solver_iterations=0"], "solver_iterations must be at least 1"),
    ],
)
def test_bad_config_values_fail_clearly(args, message):
    with pytest.raises(Exception) as err:
        _parse("--type=ariel_widowx", *args)
    assert message in str(err.value) or message in str(err.value.__cause__)


def test_make_env_and_vectorized_rollout_through_preprocess_observation():
    cfg = _parse("--type=ariel_widowx", "--task=put the duck in the bowl", "--episode_length=6")
    envs = make_env(cfg, n_envs=2)
    vec = envs["ariel_widowx"][0]
    try:
        assert list(vec.call("task_description")) == ["put the duck in the bowl"] * 2
        assert vec.call("_max_episode_steps")[0] == 6
        obs, _ = vec.reset(seed=[0, 1])
        expected = env_to_policy_features(cfg)
        for _ in range(6):
            batch = preprocess_observation(obs)
            img = batch["observation.images.top"]
            assert img.shape == (2, *expected["observation.images.top"].shape) and img.dtype == torch.float32
            assert 0.0 <= img.min() and img.max() <= 1.0
            assert batch["observation.state"].shape == (2, 16)
            obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 7), dtype=np.float32))
            assert reward.shape == (2,)
        assert truncated.all()
        assert "is_success" in info
        frames = vec.call("render")
        assert frames[0].shape == (256, 256, 3)
    finally:
        vec.close()
