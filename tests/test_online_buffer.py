"""The online replay buffer: uint8 images, s' from the next frame, policy batches like lerobot-train's."""

import numpy as np


def test_online_buffer_keeps_uint8_images_without_duplicate_next_observations():
    from lerobot_ariel.online.buffer import OnlineBuffer, to_policy_batch

    shapes = {"observation.images.top": (48, 48, 3), "observation.state": (16,), "action": (7,)}
    buf = OnlineBuffer(shapes, z_dim=4, capacity=8)
    T = 40
    frames = {
        "observation.images.top": np.broadcast_to(np.arange(T, dtype=np.uint8)[:, None, None, None], (T, 48, 48, 3)),
        "observation.state": np.arange(T, dtype=np.float32)[:, None].repeat(16, 1),
        "action": np.zeros((T, 7), np.float32),
        "next.reward": np.zeros(T, np.float32),
        "next.done": np.r_[np.zeros(T - 1, bool), True],
    }  # fmt: skip
    buf.add_trajectory(frames, np.ones(4), backward=False)
    buf.add_trajectory(frames, np.zeros(4), backward=True)
    assert buf._arrays["observation.images.top"].dtype == np.uint8
    assert len(buf) == 2 * T and buf.num_transitions == 2 * (T - 1)  # last frames have no successor
    per_transition = buf.nbytes / len(buf)
    assert per_transition < 48 * 48 * 3 + 200  # one image per frame, not two
    sample = buf.sample(256, np.random.default_rng(0))
    s, s2 = sample["observation.state"][:, 0], sample["next.observation.state"][:, 0]
    assert np.array_equal(s2, s + 1)  # s' is the next frame of the same trajectory
    assert np.array_equal(sample["next.observation.images.top"][:, 0, 0, 0], s2.astype(np.uint8))
    batch = to_policy_batch([sample], ["observation.images.top", "observation.state"])
    assert batch["observation.images.top"].shape == (256, 2, 3, 48, 48)
    assert float(batch["observation.images.top"].max()) <= 1.0
