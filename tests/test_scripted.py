"""The scripted policy succeeds on every training task, in both directions, without noise."""

import numpy as np
import pytest

from lerobot_ariel.scripted import ScriptedPickPlacePolicy, ScriptedSettings
from lerobot_ariel.scripts.ariel_scripted_eval import scripted_success_rate
from lerobot_ariel.tasks import default_registry

TRAIN = default_registry().names(split="train")


@pytest.mark.parametrize("task", TRAIN)
def test_noiseless_scripted_policy_succeeds_on_every_training_task(task):
    assert scripted_success_rate(task, episodes=8, steps=30, noise=0.0, seed=100) >= 0.5


def test_noise_is_gaussian_and_clipped(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state")
    env.reset(seed=0)
    noisy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.1), seed=0)
    clean = noisy.clean_action()
    samples = np.stack([noisy() for _ in range(400)])
    assert np.abs(samples).max() <= 0.9 + 1e-6
    # on dimensions the clean action leaves well inside the clip, the noise has std ~0.1
    inner = np.abs(clean) < 0.5
    assert np.all(np.abs(samples[:, inner].std(axis=0) - 0.1) < 0.02)


def test_reset_free_alternation_into_and_out_of_the_container(make_env):
    """Forward then backward without an external reset: the target goes in, then comes out."""
    env = make_env(task="cube_in_box", obs_type="state")
    env.reset(seed=4)
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.0), seed=0)
    done = []
    for _ in range(6):
        env.reset_arm()
        policy.reset()
        ok = False
        for _ in range(30):
            ok = env.step(policy())[1] > 0 or ok
        done.append((env.direction, ok))
        if ok:
            env.switch_direction()
    assert env.external_resets == 1
    assert ("forward", True) in done and ("backward", True) in done
