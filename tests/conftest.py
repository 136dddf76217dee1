import atexit
import os
import shutil
import tempfile

import pytest

# Tests run offline with a throwaway LeRobot home, whatever the caller's environment says.
os.environ["HF_HUB_OFFLINE"] = "1"
for _var, _prefix in [("HF_LEROBOT_HOME", "ariel-lerobot-home-"), ("HF_LEROBOT_CALIBRATION", "ariel-calibration-")]:
    if _var not in os.environ:
        os.environ[_var] = tempfile.mkdtemp(prefix=_prefix)
        atexit.register(shutil.rmtree, os.environ[_var], ignore_errors=True)  # not one more leftover per run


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
