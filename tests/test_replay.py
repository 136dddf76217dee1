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
