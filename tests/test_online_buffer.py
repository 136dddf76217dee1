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


def _labelled_trajectory(T=10, seed=0):
    """A trial whose only reward is a label on its last step (a person's answer, a classifier at the end), with
    the observation after each action as practice.rollout records it."""
    rng = np.random.default_rng(seed)
    states = rng.normal(size=(T + 1, 16)).astype(np.float32)
    env = rng.normal(size=(T + 1, 28)).astype(np.float32)
    return {
        "observation.state": states[:-1], "observation.next_state": states[1:],
        "observation.environment_state": env[:-1], "observation.next_environment_state": env[1:],
        "action": rng.uniform(-1, 1, size=(T, 7)).astype(np.float32),
        "next.reward": np.r_[np.zeros(T - 1), 1.0].astype(np.float32),
        "next.done": np.r_[np.zeros(T - 1, bool), True],
    }  # fmt: skip


def test_a_label_at_the_trials_end_is_a_sampled_transition_with_its_real_next_observation():
    from lerobot_ariel.online.buffer import OnlineBuffer

    shapes = {"observation.state": (16,), "observation.environment_state": (28,), "action": (7,)}
    buf = OnlineBuffer(shapes, z_dim=3, capacity=4)
    frames = _labelled_trajectory()
    buf.add_trajectory(frames, np.eye(3)[0], backward=False)
    buf.add_trajectory(_labelled_trajectory(seed=1), np.eye(3)[1], backward=True)
    assert len(buf) == 20 and buf.num_transitions == 20  # every action is a transition, the last ones too
    sample = buf.sample(512, np.random.default_rng(0), where="forward")
    got = sample["next.reward"] > 0
    assert 0 < got.sum() < 512  # the label is sampled, about 1 in 10
    np.testing.assert_array_equal(sample["observation.state"][got][0], frames["observation.state"][-1])
    np.testing.assert_array_equal(sample["next.observation.state"][got][0], frames["observation.next_state"][-1])
    np.testing.assert_array_equal(sample["action"][got][0], frames["action"][-1])
    assert not (sample["action"] == 0).all(1).any()  # the successor row (no action of its own) is never sampled


def test_a_label_at_the_trials_end_raises_the_critics_q_of_the_states_before_it():
    """On one labelled successful trial, AWAC's critic learns that its last action earns the reward: Q of the last
    state and action rises to about 1, and the step before it follows through the bootstrapped target."""
    import torch
    from lerobot.configs.types import FeatureType, PolicyFeature

    from lerobot_ariel.online.buffer import OnlineBuffer, to_policy_batch
    from lerobot_ariel.policies.ariel import ARIELConfig, ARIELPolicy

    torch.manual_seed(0)
    feats = {"observation.state": PolicyFeature(FeatureType.STATE, (16,)),
             "observation.environment_state": PolicyFeature(FeatureType.ENV, (28,))}  # fmt: skip
    action = {"action": PolicyFeature(FeatureType.ACTION, (7,))}
    cfg = ARIELConfig(encoder="mlp", input_features=feats, output_features=action, tasks=["a", "b", "c"],
                      device="cpu", push_to_hub=False, mlp_hidden_dims=[64, 64])  # fmt: skip
    policy = ARIELPolicy(cfg)
    keys = ["observation.state", "observation.environment_state"]
    buf = OnlineBuffer({k: (s,) for k, s in (("observation.state", 16), ("observation.environment_state", 28))}
                       | {"action": (7,)}, z_dim=3)  # fmt: skip
    frames = _labelled_trajectory()
    buf.add_trajectory(frames, np.eye(3)[0], backward=False)
    last = to_policy_batch([buf.gather(np.array([8, 9]))], keys)  # the two last transitions of the trial

    def q_last():
        with torch.no_grad():
            return policy.critic_estimates(last)["q"].reshape(len(policy.critics), -1).min(0).values

    before = q_last()
    opt = torch.optim.Adam([p for q in policy.critics for p in q.parameters()], lr=1e-3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        loss, _ = policy.forward(to_policy_batch([buf.sample(32, rng)], keys))
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()
    after = q_last()
    assert after[1] > 0.7 and after[1] - before[1] > 0.5, (before, after)  # Q(s_T-1, a_T-1) -> r = 1
    assert after[0] > 0.2, (before, after)  # the step before: bootstrapped from it through the slow target critics
