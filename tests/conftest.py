import os
import tempfile

import pytest

# Tests run offline with a throwaway LeRobot home, whatever the caller's environment says.
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("HF_LEROBOT_HOME", tempfile.mkdtemp(prefix="ariel-lerobot-home-"))
os.environ.setdefault("HF_LEROBOT_CALIBRATION", tempfile.mkdtemp(prefix="ariel-calibration-"))


@pytest.fixture
def make_env():
    from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv

    envs = []

    def _make(**kwargs):
        env = WidowXPickPlaceEnv(**kwargs)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
