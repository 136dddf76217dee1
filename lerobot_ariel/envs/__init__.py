"""Registers the WidowX env with gymnasium and its config with LeRobot."""

from gymnasium.envs.registration import register, registry

from .configuration_ariel_widowx import GYM_ID, ArielWidowXEnvConfig
from .widowx_env import WidowXPickPlaceEnv

if GYM_ID not in registry:
    register(id=GYM_ID, entry_point="lerobot_ariel.envs.widowx_env:WidowXPickPlaceEnv", max_episode_steps=40)

__all__ = ["GYM_ID", "ArielWidowXEnvConfig", "WidowXPickPlaceEnv"]
