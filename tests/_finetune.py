"""Shared set-up of the fine-tuning tests: a physics-free TrialEnv, a config, the CLI's arguments, a SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


class ScheduledEnv:
    """A TrialEnv whose trials succeed on a fixed schedule (no physics): for Algorithm 1's bookkeeping."""

    def __init__(self, succeed):
        from lerobot_ariel.dataset_schema import ENV_STATE_DIM, FORWARD

        self.forward_task, self.backward_task = "duck_in_box", "duck_out_of_box"
        self.direction = FORWARD
        self.succeed = succeed  # (trial, direction) -> bool
        self.trial = -1
        self.external = 0
        self.env_dim = ENV_STATE_DIM
        self.steps = 0

    @property
    def task(self):
        return self.forward_task if self.direction == "forward" else self.backward_task

    def task_description(self, direction=None):
        d = direction or self.direction
        return "put the duck in the box" if d == "forward" else "take the duck out of the box"

    def set_direction(self, d):
        self.direction = d

    def _obs(self):
        return {"agent_pos": np.zeros(16, np.float32), "environment_state": np.zeros(self.env_dim, np.float32)}

    def external_reset(self, seed=None):
        self.external += 1
        self.trial += 1
        return self._obs()

    def arm_reset(self):
        self.trial += 1
        return self._obs()

    def step(self, action):
        assert action.shape == (7,) and np.all(np.isfinite(action))
        self.steps += 1
        return self._obs(), 0.0

    def needs_external_reset(self):
        return None

    def end_trial(self, rewards):
        return self.succeed(self.trial, self.direction)

    def close(self):
        """Nothing to release: no simulator behind this fake."""


def finetune_config(policy_dir: Path, out: Path, **kw):
    """A run on the held-out duck_in_box with the offline test policy; ``kw`` are FinetuneConfig fields."""
    from lerobot_ariel.online.config import FinetuneConfig

    prior = kw.pop("prior", None)  # the programmatic builder the benchmarks use
    return FinetuneConfig.build(policy_dir, "duck_in_box", out, prior_root=prior.root if prior else None, **kw)


def ft_args(policy_dir, prior, out, *extra):
    return [
        f"--policy.path={policy_dir}", "--env.type=ariel_widowx", "--env.task=duck_in_box", f"--prior.root={prior}",
        f"--output_dir={out}", "--trajectory_length=10", "--warmup_trajectories=2", "--updates_per_trajectory=2",
        "--batch_size=16", *extra,
    ]  # fmt: skip


def sigkill_at_trial(args: list[str], out: Path, trial: int, timeout_s: float = 300,
                     signals: tuple[int, ...] = (signal.SIGKILL,)) -> tuple[int, str]:  # fmt: skip
    """Run ``ariel-finetune *args`` and send it ``signals`` (SIGKILL) once its loop state (in ``out``) reaches
    ``trial``; (its exit status, its stderr)."""
    exe = str(Path(sys.executable).with_name("ariel-finetune"))
    proc = subprocess.Popen([exe, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    state_file, deadline = out / "loop_state.json", time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        try:
            if json.loads(state_file.read_text())["trial"] >= trial:
                break
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            pass  # not written yet, or caught mid-replace
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()[-3000:]
    for sig in signals:
        os.kill(proc.pid, sig)
        time.sleep(0.02)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err.decode()
