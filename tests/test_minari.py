"""convert-minari: a Minari dataset built here with Minari's own API -> LeRobotDataset."""

import os

import gymnasium as gym
import numpy as np
import pytest
from _cli import run_cli

import lerobot_ariel  # noqa: F401

minari = pytest.importorskip("minari", reason="Minari is part of the dev extra")  # installed by .ci/setup.sh


def _tool(*args, env=None):
    return run_cli("ariel-dataset", *args, env=env, timeout=600)


@pytest.fixture
def minari_home(tmp_path, monkeypatch):
    home = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(home))
    return {**os.environ, "MINARI_DATASETS_PATH": str(home)}


def _make_minari(dataset_id: str, steps=(5, 3)):
    from minari.data_collector import EpisodeBuffer

    env = gym.make("gym_ariel_widowx/PickPlace-v0", task="duck_in_bowl", obs_type="pixels_state", max_episode_steps=50)
    episodes = []
    for ep, n in enumerate(steps):
        o, _ = env.reset(seed=ep)
        obs, acts, rews, terms, truncs = [o], [], [], [], []
        for t in range(n):
            a = env.action_space.sample()
            o, r, te, tr, _ = env.step(a)
            (
                obs.append(o),
                acts.append(a),
                rews.append(float(t == n - 1)),
                terms.append(t == n - 1),
                truncs.append(False),
            )

        def stack(xs):
            return {k: stack([x[k] for x in xs]) for k in xs[0]} if isinstance(xs[0], dict) else np.stack(xs)

        episodes.append(
            EpisodeBuffer(
                id=ep,
                observations=stack(obs),
                actions=np.stack(acts),
                rewards=rews,
                terminations=terms,
                truncations=truncs,
                infos={},
            )  # fmt: skip
        )
    minari.create_dataset_from_buffers(
        dataset_id=dataset_id, buffer=episodes, env=env, algorithm_name="random", author="tests",
        author_email="tests@example.com", code_permalink="none", data_format="arrow",
    )  # fmt: skip
    env.close()
    return episodes


def test_round_trip(minari_home, tmp_path):
    _make_minari("ariel/duck-v0")
    # the reference is what Minari itself reads back (its arrow storage does not return images bit-exactly
    # as they were given, so the buffers are not the reference)
    episodes = list(minari.load_dataset("ariel/duck-v0").iterate_episodes())
    root = tmp_path / "converted"
    res = _tool("convert-minari", "--minari_id=ariel/duck-v0", f"--dataset.root={root}", "--dataset.repo_id=local/mi",
                "--task=duck_in_bowl", env=minari_home)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/mi", root=root)
    assert ds.num_episodes == 2 and ds.num_frames == 8
    i = 0
    for ep in episodes:
        for t in range(len(ep.actions)):
            item = ds[i]
            img = (item["observation.images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            np.testing.assert_array_equal(img, ep.observations["pixels"]["top"][t])
            np.testing.assert_allclose(item["observation.state"].numpy(), ep.observations["agent_pos"][t])
            np.testing.assert_allclose(
                item["observation.environment_state"].numpy(), ep.observations["environment_state"][t]
            )
            np.testing.assert_allclose(item["action"].numpy(), ep.actions[t])
            assert float(item["next.reward"]) == ep.rewards[t]
            assert bool(item["next.terminated"]) == ep.terminations[t]
            assert bool(item["next.done"]) == (t == len(ep.actions) - 1)
            i += 1
    assert _tool("validate", f"--dataset.root={root}").returncode == 0


def test_missing_dataset_and_bad_task(minari_home, tmp_path):
    out = f"--dataset.root={tmp_path / 'o'}"
    res = _tool("convert-minari", "--minari_id=ariel/none-v0", out, "--task=duck_in_bowl", env=minari_home)
    assert res.returncode == 2 and "not found locally" in res.stderr.strip().splitlines()[-1]
    res = _tool("convert-minari", "--minari_id=ariel/none-v0", out, "--task=stack the cups", env=minari_home)
    assert res.returncode == 2 and "append ':forward' or ':backward'" in res.stderr
    assert not (tmp_path / "o").exists()
