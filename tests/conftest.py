import atexit
import os
import shutil
import signal
import tempfile

import pytest

# Tests run offline with a throwaway LeRobot home, whatever the caller's environment says.
os.environ["HF_HUB_OFFLINE"] = "1"
for _var, _prefix in [("HF_LEROBOT_HOME", "ariel-lerobot-home-"), ("HF_LEROBOT_CALIBRATION", "ariel-calibration-")]:
    if _var not in os.environ:
        os.environ[_var] = tempfile.mkdtemp(prefix=_prefix)
        atexit.register(shutil.rmtree, os.environ[_var], ignore_errors=True)  # not one more leftover per run


# A suite started in the background (`bash .ci/run &`, nohup, some CI runners) has SIGINT ignored, and every
# command a test starts inherits that: the sweep under test_ariel_experiment.py's Ctrl-C then ran to its end.
# Here the workers take Ctrl-C as a terminal's process does, however the suite was started.
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


# The test files that take longest in `bash .ci/run` (junit, 2026-12-21, 2 workers), the longest first: xdist
# hands files out in this order (`--no-loadscope-reorder` in .ci/test; by default it starts with the files of
# most tests), so the one-test end-to-end files no longer run last with the other worker idle.
_LONGEST_FIRST = ["test_ariel_experiment.py", "test_kill_harness.py", "test_robot_finetune.py",
                  "test_ariel_train_eval.py", "test_benchmarks.py", "test_cli.py", "test_widowx_robot.py",
                  "test_quickstart.py",
                  "test_submitit_engine.py", "test_finetune_loop.py", "test_fault_harness.py", "test_experiments.py",
                  "test_accelerate.py", "test_collect.py", "test_lerobot_edit_dataset.py", "test_errors.py",
                  "test_clean_output.py"]  # fmt: skip


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file's tests keep their order


@pytest.fixture(autouse=True)
def _signal_handlers_as_found():
    """A test that runs a robot loop in this process leaves GracefulStop's "exit at once" behind (what a run's
    last moments want, not the next test's): each test finds SIGINT and SIGTERM as the session has them."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        if signal.getsignal(sig) is not handler:
            signal.signal(sig, handler)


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


@pytest.fixture(scope="session")
def offline(tmp_path_factory):
    """A tiny state-based prior dataset and an ariel policy trained on it for 2 steps: (data, pretrained_model)."""
    from _cli import collect_tiny, run_cli

    base = tmp_path_factory.mktemp("finetune")
    data = base / "prior"
    collect_tiny(data, "duck_in_bowl", 3, 8, "local/ft_prior", 1, "--with_images=false")
    out = base / "train"
    res = run_cli(
        "lerobot-train", "--policy.type=ariel", "--policy.device=cpu", "--policy.push_to_hub=false",
        "--policy.encoder=mlp", "--policy.mlp_hidden_dims=[32,32]", "--num_workers=0", "--wandb.enable=false",
        "--batch_size=8", "--steps=2", "--save_freq=2", "--dataset.repo_id=local/ft_prior", f"--dataset.root={data}",
        f"--output_dir={out}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return data, out / "checkpoints" / "last" / "pretrained_model"


@pytest.fixture(scope="session")
def offline_images(tmp_path_factory):
    """A tiny prior dataset with 48x48 camera images and an image+state ariel policy (the CNN) trained on it
    for 2 steps, what a robot can run: (data, pretrained_model)."""
    from _cli import collect_tiny, run_cli

    base = tmp_path_factory.mktemp("images")
    data = base / "prior"
    collect_tiny(data, "duck_in_bowl", 2, 8, "local/img_prior", 1)
    out = base / "train"
    res = run_cli(
        "lerobot-train", "--policy.type=ariel", "--policy.device=cpu", "--policy.push_to_hub=false",
        "--num_workers=0", "--wandb.enable=false", "--batch_size=8", "--steps=2", "--save_freq=2",
        "--dataset.repo_id=local/img_prior", f"--dataset.root={data}", f"--output_dir={out}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return data, out / "checkpoints" / "last" / "pretrained_model"


@pytest.fixture(scope="session")
def offline_reserved(offline, tmp_path_factory):
    """The ``offline`` prior data and an ariel policy trained on it (2 steps) with the held-out duck_in_box pair's
    two task strings reserved as unused indices (--policy.extra_tasks), as the Multi-task RL and R3L baselines
    need: (data, pretrained_model)."""
    from _cli import run_cli

    data, _ = offline
    out = tmp_path_factory.mktemp("reserved") / "train"
    res = run_cli(
        "lerobot-train", "--policy.type=ariel", "--policy.device=cpu", "--policy.push_to_hub=false",
        "--policy.encoder=mlp", "--policy.mlp_hidden_dims=[32,32]", "--num_workers=0", "--wandb.enable=false",
        '--policy.extra_tasks=["put the duck in the box","take the duck out of the box"]',
        "--batch_size=8", "--steps=2", "--save_freq=2", "--dataset.repo_id=local/ft_prior", f"--dataset.root={data}",
        f"--output_dir={out}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return data, out / "checkpoints" / "last" / "pretrained_model"
