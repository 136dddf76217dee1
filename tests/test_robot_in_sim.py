"""examples/robot_in_sim.sh, the real-robot configuration end to end on widowx_sim, run for real at a tiny size
(slow: about 4 minutes on 2 idle cores; each of its commands has its own tests in the default run)."""

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_robot_in_sim_runs_images_labelled_demos_and_the_arms_loop(tmp_path):
    if not (ROOT / ".venv" / "bin" / "ariel-finetune").exists():
        pytest.skip("the example runs the checkout's .venv, which bash .ci/test creates")
    out = tmp_path / "ris"
    env = dict(os.environ, ROBOT_OUT=str(out), ROBOT_PRIOR_TASKS="duck_in_bowl", ROBOT_TRAJECTORIES="2",
               ROBOT_DEMOS="2", ROBOT_DEMO_S="2", ROBOT_TRAIN_STEPS="2", ROBOT_BATCH="8", ROBOT_TRIALS="4",
               ROBOT_RESET_EVERY="3", ROBOT_EVAL_EPISODES="1")  # fmt: skip
    res = subprocess.run(["bash", str(ROOT / "examples" / "robot_in_sim.sh")], capture_output=True, text=True,
                         env=env, timeout=1500)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    # one label per demo, written by the scripted teleoperator at each episode's end
    labels = [ln.split() for ln in (out / "labels.txt").read_text().splitlines() if not ln.startswith("#")]
    assert [int(e) for e, _ in labels] == [0, 1]
    # the policy sees what a robot gives: the camera and the arm's state, no object poses
    inputs = json.loads((out / "offline" / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert set(inputs["input_features"]) == {"observation.images.top", "observation.state",
                                             "observation.next_images.top", "observation.next_state"}  # fmt: skip
    # s' from columns: the demos' too (label-rewards --next_observations=true), so the merge kept them
    assert inputs["next_observations"] == "columns"
    # the online phase ran the arm's loop: a person's reset every 3 trials and none in between, rewards only at
    # a trial's end
    state = json.loads((out / "finetune" / "loop_state.json").read_text())
    assert state["trial"] == 4 and state["scheduled_resets"] == 2 and state["unscheduled_resets"] == 0
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    online = LeRobotDataset("local/x", root=out / "finetune" / "online_data").hf_dataset.with_format("numpy")
    rewards, episodes = (np.asarray(online[k]).reshape(-1) for k in ("next.reward", "episode_index"))
    for e in np.unique(episodes):
        assert not rewards[episodes == e][:-1].any()  # no reward during a trial: only the label at its end
    assert re.search(r"\| before \| \d\.\d\d ± \d\.\d\d \| \d\.\d\d ± \d\.\d\d \|", res.stdout), res.stdout[-2000:]
