"""benchmarks/kill_harness.py at toy scale: ariel-finetune and ariel-collect SIGKILLed at random instants
(start-up, resume, appends and writes included), resumed by the same command each time, nothing lost."""

import json
from pathlib import Path

import pytest
from _cli import run_script_warm

HARNESS = Path(__file__).resolve().parents[1] / "benchmarks" / "kill_harness.py"


def _harness(*args, timeout=900):
    # the harness forked warm, and its attempts from a warm server of its own: a kill lands anywhere in the
    # command's start-up but in Python's imports (each 5-8 s of this machine; kill_harness.py without
    # --warm_start covers them, as RESULTS' figures do)
    res = run_script_warm(HARNESS, *args, "--warm_start", timeout=timeout)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads(res.stdout[: res.stdout.index("\n}\n") + 2])


def test_random_sigkills_of_ariel_finetune_lose_nothing(offline, tmp_path):
    prior, policy_dir = offline
    result = _harness("finetune", "--policy", policy_dir, "--prior", prior, "--task", "duck_in_box", "--kills", 3,
                      "--trials", 16, "--eval_every", 8, "--eval_episodes", 1, "--flush_every", 2,
                      "--external_reset_every", 5, "--warmup", 4, "--seed", 1, "--work", tmp_path,
                      "--finetune_args=--explore_after_failures=1")  # fmt: skip
    assert result["kills"] == 3 and result["resumes_ok"] == 3 and result["lost_events"] == 0
    assert result["problems"] == []
    # the runs decided from their resumed history whether a retry samples: the flag reached every attempt
    for run in [tmp_path / "reference", *tmp_path.glob("killed*/")]:
        assert json.loads((run / "finetune_config.json").read_text())["explore_after_failures"] == 1, run


def test_random_sigkills_of_ariel_collect_give_the_uninterrupted_dataset(tmp_path):
    result = _harness("collect", "--tasks", "cube_in_box,duck_in_bowl", "--trajectories", 3, "--steps", 6,
                      "--external_reset_every", 2, "--workers", 2, "--kills", 3, "--seed", 2, "--work", tmp_path)  # fmt: skip
    assert result["kills"] == 3 and result["lost_events"] == 0 and result["problems"] == []


@pytest.mark.slow  # 6 min on 2 cores; the default run stops one run with SIGTERM (test_robot_finetune.py)
def test_random_ctrl_c_and_sigterm_of_ariel_finetune_on_widowx_sim_lose_nothing(offline_images, tmp_path):
    """A person's Ctrl-C and a supervisor's SIGTERM at random instants (start-up included) on the robot path: each
    attempt stops on its own (the arm parks), the same command resumes it, and nothing finished is lost."""
    prior, policy_dir = offline_images
    for sig, seed in (("SIGINT", 3), ("SIGTERM", 4)):
        result = _harness("finetune", "--robot", "widowx_sim", "--signal", sig, "--policy", policy_dir, "--prior",
                          prior, "--task", "duck_in_box", "--kills", 2, "--trials", 8, "--eval_every", 4,
                          "--eval_episodes", 1, "--flush_every", 2, "--external_reset_every", 3, "--warmup", 2,
                          "--seed", seed, "--work", tmp_path / sig)  # fmt: skip
        assert result["kills"] == 2 and result["resumes_ok"] == 2 and result["lost_events"] == 0, result
        assert result["problems"] == []
