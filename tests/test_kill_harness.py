"""benchmarks/kill_harness.py at toy scale: ariel-finetune and ariel-collect SIGKILLed at random instants
(start-up, resume, appends and writes included), resumed by the same command each time, nothing lost."""

import json
import subprocess
import sys
from pathlib import Path

HARNESS = Path(__file__).resolve().parents[1] / "benchmarks" / "kill_harness.py"


def _harness(*args, timeout=900):
    res = subprocess.run([sys.executable, str(HARNESS), *map(str, args)], capture_output=True, text=True,
                         timeout=timeout)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads(res.stdout[: res.stdout.index("\n}\n") + 2])


def test_random_sigkills_of_ariel_finetune_lose_nothing(offline, tmp_path):
    prior, policy_dir = offline
    result = _harness("finetune", "--policy", policy_dir, "--prior", prior, "--task", "duck_in_box", "--kills", 3,
                      "--trials", 16, "--eval_every", 8, "--eval_episodes", 1, "--flush_every", 2,
                      "--external_reset_every", 5, "--warmup", 4, "--seed", 1, "--work", tmp_path)  # fmt: skip
    assert result["kills"] == 3 and result["resumes_ok"] == 3 and result["lost_events"] == 0
    assert result["problems"] == []


def test_random_sigkills_of_ariel_collect_give_the_uninterrupted_dataset(tmp_path):
    result = _harness("collect", "--tasks", "cube_in_box,duck_in_bowl", "--trajectories", 3, "--steps", 6,
                      "--external_reset_every", 2, "--workers", 2, "--kills", 3, "--seed", 2, "--work", tmp_path)  # fmt: skip
    assert result["kills"] == 3 and result["lost_events"] == 0 and result["problems"] == []
