"""ARIEL's online phase: autonomous, reset-free fine-tuning (Algorithm 1) and what it runs on."""

from ..trial_envs import RewardSource, RobotTrialEnv, SimTrialEnv, TrialEnv
from .cem import CEMSettings, TaskEmbeddingCEM
from .config import DatasetSpec, FinetuneConfig

__all__ = [
    "CEMSettings",
    "DatasetSpec",
    "FinetuneConfig",
    "RewardSource",
    "RobotTrialEnv",
    "SimTrialEnv",
    "TaskEmbeddingCEM",
    "TrialEnv",
]
