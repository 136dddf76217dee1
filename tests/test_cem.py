"""CEM over task embeddings (Algorithm 1, lines 2 and 8): one Gaussian mixture per direction, refitted
on the recent successful z's."""

import json

import numpy as np
import pytest

from lerobot_ariel.online.cem import CEMSettings, TaskEmbeddingCEM


def test_cem_refits_on_successes_only_every_10_trajectories():
    q = TaskEmbeddingCEM("forward", 4, CEMSettings(refit_every=10, window=25, min_successes=2), seed=0)
    q.fit_prior(np.eye(4)[np.repeat(np.arange(4), 50)])
    assert len(q.weights) == 4  # one component per prior task
    good = np.array([0.0, 0.7, 0.3, 0.0])
    refits = []
    for i in range(30):
        success = i in (3, 5, 21)  # two successes by the 10th trajectory, one more later
        refits.append(q.record(good + [0, 0.01 * i, -0.01 * i, 0] if success else np.array([1.0, 0, 0, 0]), success))
    assert [i for i, r in enumerate(refits) if r] == [9, 19, 29]  # after trajectories 10, 20, 30 only
    assert len(q.successes) == 3  # failures never enter the window
    assert np.allclose(q.weights @ q.means, good + np.array([0, 1, -1, 0]) * 0.01 * np.mean([3, 5, 21]), atol=0.02)
    rng = np.random.default_rng(0)
    samples = np.stack([q.sample(rng) for _ in range(50)])
    assert np.abs(samples[:, 0]).max() < 0.1  # the failing z (task 0) is gone from q


def test_cem_no_refit_below_min_successes_and_state_round_trip():
    q = TaskEmbeddingCEM("backward", 3, CEMSettings(refit_every=10, min_successes=2))
    q.fit_prior(np.eye(3))
    before = q.means.copy()
    for i in range(10):
        assert not q.record(np.array([0.0, 0.0, 1.0]), success=i == 4)  # one success only
    assert np.array_equal(q.means, before)
    q2 = TaskEmbeddingCEM("backward", 3, CEMSettings(refit_every=10, min_successes=2))
    q2.load_state_dict(json.loads(json.dumps(q.state_dict())))
    assert q2.trajectories == 10 and len(q2.successes) == 1 and np.allclose(q2.means, q.means)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    assert np.allclose(q.sample(r1), q2.sample(r2))


def test_cem_settings_reject_bad_values():
    with pytest.raises(ValueError, match="cannot exceed the window"):
        CEMSettings(window=3, min_successes=5)
