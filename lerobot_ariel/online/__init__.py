"""ARIEL's online phase: autonomous, reset-free fine-tuning (Algorithm 1) and what it runs on."""

from ..practice import SimTrialEnv, TrialEnv
from .cem import CEMSettings, TaskEmbeddingCEM
from .config import DatasetSpec, FinetuneConfig
from .trial_env import RewardSource, RobotTrialEnv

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
