"""The cross-entropy method over continuous task embeddings z (ARIEL section 4.2).

One ``TaskEmbeddingCEM`` per direction (q_f, q_b): a scikit-learn ``GaussianMixture`` first fitted on
the task vectors of the prior data (one component per prior task), then refitted on the J most recent
z's whose trajectories succeeded. The original code refits after every 10 trajectories of the direction
once there are at least 2 successes, with ``n_components = min(num_tasks, successes)``.

Sampling uses the caller's ``numpy.random.Generator`` on the mixture's parameters (not sklearn's own
RandomState), so a checkpointed run resumes with the same random stream.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class CEMSettings:
    refit_every: int = 10  # trajectories of this direction between refits
    window: int = 25  # J: the most recent successful z's a refit uses
    min_successes: int = 2  # no refit on fewer successful z's
    covariance_type: str = "full"
    reg_covar: float = 1e-6

    def __post_init__(self):
        if self.refit_every < 1 or self.window < 1 or self.min_successes < 1:
            raise ValueError("CEM refit_every, window and min_successes must be at least 1")
        if self.min_successes > self.window:
            raise ValueError(f"CEM min_successes ({self.min_successes}) cannot exceed the window ({self.window})")


class TaskEmbeddingCEM:
    """A sampling distribution q(z) over task embeddings, refitted on successful z's only."""

    def __init__(self, name: str, dim: int, settings: CEMSettings | None = None, seed: int = 0):
        self.name = name
        self.dim = dim
        self.settings = settings or CEMSettings()
        self.seed = seed
        self.successes: deque[np.ndarray] = deque(maxlen=self.settings.window)
        self.trajectories = 0  # of this direction, since the start
        self.refits = 0
        self.weights = np.ones(1)
        self.means = np.zeros((1, dim))
        self.covariances = np.eye(dim)[None]

    # ---- fitting -------------------------------------------------------------------------------
    def fit(self, z: np.ndarray, n_components: int) -> None:
        z = np.asarray(z, dtype=np.float64)
        if z.ndim != 2 or z.shape[1] != self.dim:
            raise ValueError(f"CEM {self.name}: expected z of shape (N, {self.dim}), got {z.shape}")
        from sklearn.mixture import GaussianMixture  # here: its import costs a resumed run ~1 s before acting

        n_components = max(1, min(n_components, len(np.unique(z, axis=0))))
        gmm = GaussianMixture(
            n_components=n_components,
            covariance_type=self.settings.covariance_type,
            reg_covar=self.settings.reg_covar,
            random_state=self.seed + self.refits,
        ).fit(z)
        self.weights = gmm.weights_.copy()
        self.means = gmm.means_.copy()
        self.covariances = _full_covariances(gmm)

    def fit_prior(self, task_vectors: np.ndarray) -> None:
        """Algorithm 1, line 2: fit on the prior data's task vectors, one component per prior task."""
        self.fit(task_vectors, n_components=self.dim)

    def fit_point(self, z: np.ndarray) -> None:
        """A mixture concentrated on one z (transfer with demonstrations: the demos' task vector)."""
        self.weights = np.ones(1)
        self.means = np.asarray(z, dtype=np.float64).reshape(1, self.dim)
        self.covariances = (np.eye(self.dim) * self.settings.reg_covar)[None]

    # ---- the CEM loop --------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator) -> np.ndarray:
        k = rng.choice(len(self.weights), p=self.weights / self.weights.sum())
        return rng.multivariate_normal(self.means[k], self.covariances[k], method="cholesky").astype(np.float32)

    def record(self, z: np.ndarray, success: bool) -> bool:
        """Count one trajectory of this direction; returns True when it triggered a refit."""
        self.trajectories += 1
        if success:
            self.successes.append(np.asarray(z, dtype=np.float64).reshape(self.dim))
        if self.trajectories % self.settings.refit_every or len(self.successes) < self.settings.min_successes:
            return False
        window = np.stack(self.successes)
        self.fit(window, n_components=min(self.dim, len(window)))
        self.refits += 1
        return True

    # ---- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "name": self.name,
            "dim": self.dim,
            "trajectories": self.trajectories,
            "refits": self.refits,
            "successes": [z.tolist() for z in self.successes],
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
        }

    def load_state_dict(self, state: dict) -> None:
        if state["dim"] != self.dim:
            raise ValueError(f"CEM {self.name}: checkpoint has {state['dim']}-D embeddings, this run {self.dim}-D")
        self.trajectories = int(state["trajectories"])
        self.refits = int(state["refits"])
        self.successes = deque((np.asarray(z) for z in state["successes"]), maxlen=self.settings.window)
        self.weights = np.asarray(state["weights"])
        self.means = np.asarray(state["means"])
        self.covariances = np.asarray(state["covariances"])

    def deployed(self) -> np.ndarray:
        """The z a deployed controller uses: the mean of the heaviest component."""
        return self.means[int(np.argmax(self.weights))].astype(np.float32)


def _full_covariances(gmm) -> np.ndarray:
    k, d = gmm.means_.shape
    cov = gmm.covariances_
    if gmm.covariance_type == "full":
        return cov.copy()
    if gmm.covariance_type == "tied":
        return np.repeat(cov[None], k, axis=0)
    if gmm.covariance_type == "diag":
        return np.stack([np.diag(c) for c in cov])
    return np.stack([np.eye(d) * c for c in cov])  # spherical


class FixedTaskEmbedding:
    """One task vector, never refitted: the Multi-task RL baseline (and the oracle and from-scratch runs),
    which fine-tune a fixed task index instead of searching over z. The same interface as the CEM."""

    def __init__(self, name: str, z: np.ndarray):
        self.name = name
        self.z = np.asarray(z, dtype=np.float32).reshape(-1)
        self.dim = len(self.z)
        self.trajectories = 0
        self.refits = 0

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.z.copy()

    def record(self, z: np.ndarray, success: bool) -> bool:
        self.trajectories += 1
        return False

    def deployed(self) -> np.ndarray:
        return self.z.copy()

    def state_dict(self) -> dict:
        return {"name": self.name, "dim": self.dim, "fixed": self.z.tolist(), "trajectories": self.trajectories}

    def load_state_dict(self, state: dict) -> None:
        if "fixed" not in state:
            raise ValueError(f"{self.name}: the run was written with a CEM over z, not a fixed task vector")
        self.z = np.asarray(state["fixed"], np.float32)
        self.trajectories = int(state["trajectories"])
