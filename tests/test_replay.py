"""The in-memory transition store against LeRobot's own reading of the same dataset."""

import numpy as np
import pytest
from _cli import collect_tiny

from lerobot_ariel.replay import load_transition_store


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("replay") / "prior"
    collect_tiny(root, "duck_in_bowl", trajectories=2, steps=7, repo_id="local/replay")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return root, LeRobotDataset("local/replay", root=root)


def test_store_matches_lerobot_and_does_not_duplicate_next_observations(dataset):
    root, ds = dataset
    store = load_transition_store(root, "local/replay")
    assert len(store) == ds.num_frames == 28
    assert store.nbytes / len(store) < 7200  # uint8 image + float32 vectors, no copy of s'
    for i in (0, 6, 7, 20):
        item = ds[i]
        img = (item["observation.images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        np.testing.assert_array_equal(store.images["observation.images.top"][i], img)
        np.testing.assert_allclose(store.numeric["action"][i], item["action"].numpy())
        assert store.reward[i] == float(item["next.reward"])
        assert store.tasks[store.task_index[i]] == item["task"]
    # last frame of each 7-step episode has no successor
    assert [i for i in range(len(store)) if not store.has_next[i]] == [6, 13, 20, 27]
    batch = store.gather(np.array([3]))
    np.testing.assert_array_equal(batch["next.observation.images.top"][0], store.images["observation.images.top"][4])
    np.testing.assert_array_equal(batch["next.observation.state"][0], store.numeric["observation.state"][4])


def test_per_task_and_meta_batch_sampling(dataset):
    root, _ = dataset
    store = load_transition_store(root, "local/replay")
    rng = np.random.default_rng(0)
    b = store.sample(64, rng, tasks=["take the duck out of the bowl"])
    assert {store.tasks[t] for t in b["task_index"]} == {"take the duck out of the bowl"}
    mb = store.sample_meta_batch(8, 16, rng)
    assert mb["observation.images.top"].shape == (128, 48, 48, 3) and mb["action"].shape == (128, 7)
    assert not np.any(np.isin(store.task_indices(0), [6, 13, 20, 27]))


def test_monte_carlo_returns_of_the_store_and_of_the_dataset_table_agree(dataset):
    """Cal-QL's floor: the store's per-frame returns (ariel-finetune's prior batches) and the table the policy
    reads from the dataset under lerobot-train are the same numbers, each computed within its episode."""
    from lerobot_ariel.replay import dataset_returns, returns_to_go

    root, ds = dataset
    store = load_transition_store(root, "local/replay").with_returns(0.9, 5)
    table = dataset_returns(root, 0.9, 5)
    np.testing.assert_allclose(store.mc_return, table[np.arange(len(store))], rtol=1e-6)
    ep = store.reward[:7].astype(float)
    by_hand = [sum(0.9**k * ep[t + k] for k in range(min(5, 7 - t))) for t in range(7)]
    np.testing.assert_allclose(table[:7], by_hand, rtol=1e-6)
    np.testing.assert_allclose(returns_to_go(store.reward, store.has_next, 0.9, 5), store.mc_return)
    batch = store.gather(np.array([2, 9]))
    np.testing.assert_allclose(batch["mc_return"], store.mc_return[[2, 9]])
    assert int(ds[9]["index"]) == 9  # lerobot-train's batches carry the frame's global index


def test_with_next_observation_columns_the_last_frames_are_transitions_too(tmp_path):
    """A dataset with s' columns (ariel-collect --next_observations=true): the store samples every frame, and the
    s' of an episode's last frame comes from its column (it exists nowhere else); returns stay within episodes."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "prior"
    collect_tiny(root, "duck_in_bowl", 2, 5, "local/replay_next", 1, "--next_observations=true")
    ds = LeRobotDataset("local/replay_next", root=root)
    store = load_transition_store(root, "local/replay_next").with_returns(0.9, 5)
    assert store.has_next.all() and len(np.concatenate([store.task_indices(i) for i in range(2)])) == 20
    batch = store.gather(np.array([4, 3]))  # the first episode's last frame, and the one before
    last = ds[4]
    img = (last["observation.next_images.top"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    np.testing.assert_array_equal(batch["next.observation.images.top"][0], img)
    np.testing.assert_allclose(batch["next.observation.state"][0], last["observation.next_state"].numpy())
    np.testing.assert_array_equal(batch["next.observation.images.top"][1], store.images["observation.images.top"][4])
    ep = store.reward[:5].astype(float)
    np.testing.assert_allclose(store.mc_return[:5], [sum(0.9**k * ep[t + k] for k in range(5 - t)) for t in range(5)],
                               rtol=1e-6)  # fmt: skip
