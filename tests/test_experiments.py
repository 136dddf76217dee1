"""Every learning study in benchmarks/learning/ run for real at toy scale (a process of its own, offline, temporary
folders, the session's tiny prior data and 2-step policy), checking that its tables print. The figures
themselves mean nothing at this size; the full-size runs are in benchmarks/RESULTS.md."""

import json
import re
from pathlib import Path

from _cli import run_cli, run_script_warm

EXPERIMENTS = Path(__file__).resolve().parents[1] / "benchmarks" / "learning"
RATE = r"(\d\.\d\d|nan)"


def _script(name: str, *args, timeout: int = 300) -> str:
    res = run_script_warm(EXPERIMENTS / name, *args, timeout=timeout)  # the script forked warm; what it starts, cold
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


def test_offline_learning_collects_trains_evaluates_and_compares(tmp_path):
    data, out = tmp_path / "prior", tmp_path / "offline"
    text = _script(
        "offline_learning.py", "--data", data, "--out", out, "--episodes", 1,
        "--collect", "--tasks=duck_in_bowl --trajectories_per_task=2 --steps=5 --with_images=false "
                     "--next_observations=true --workers=1",
        "--train_args", "--steps=2 --batch_size=8 --num_workers=0 --save_freq=2 --policy.mlp_hidden_dims=[32,32]",
    )  # fmt: skip
    for task in ("put the duck in the bowl | forward", "take the duck out of the bowl | backward"):
        assert re.search(rf"\| {task} \| {RATE} \| {RATE} \|", text), text
    assert "policy above the data on" in text and re.search(r"wall time: collect [\d.]+ min, train", text)
    assert (out / "train" / "checkpoints" / "last" / "pretrained_model").is_dir()


def test_finetune_before_after_evaluates_a_finished_run(offline, tmp_path):
    prior, policy_dir = offline
    run = tmp_path / "ft"
    res = run_cli(
        "ariel-finetune", f"--policy.path={policy_dir}", "--env.type=ariel_widowx", "--env.task=duck_in_box",
        f"--prior.root={prior}", f"--output_dir={run}", "--trajectory_length=5", "--total_trials=3",
        "--warmup_trajectories=1", "--updates_per_trajectory=1", "--batch_size=8", "--eval_every=3",
        "--eval_episodes=1",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    text = _script("finetune_before_after.py", "--run", run, "--episodes", 1)
    assert "duck_in_box: 1 episodes per direction, 5 steps each" in text, text
    for row in ("offline policy, prior mixtures", "after 3 trials, final mixtures", "after 3 trials, deployed z"):
        assert re.search(rf"\| {row} \| {RATE} \| {RATE} \|", text), text
    assert json.loads((run / "loop_state.json").read_text())["trial"] == 3  # the run itself is left as it was


def test_prior_skills_on_target_runs_every_task_vector(offline):
    prior, policy_dir = offline
    text = _script("prior_skills_on_target.py", "--policy", policy_dir, "--prior", prior, "--task", "duck_in_box",
                   "--episodes", 1, "--trajectory_length", 10)  # fmt: skip
    for row in ("the initial mixtures \\(ariel-finetune's start\\)", "put the duck in the bowl",
                "take the duck out of the bowl"):  # fmt: skip
        assert re.search(rf"\| {row} \| {RATE} \| {RATE} \|", text), text
    assert "best prior task vector, forward:" in text and "best prior task vector, backward:" in text


def test_update_stability_evaluates_the_average_between_updates(offline):
    prior, policy_dir = offline
    text = _script("update_stability.py", "--policy", policy_dir, "--prior", prior, "--target", "duck_in_box",
                   "--z_task", "put the duck in the bowl", "--train_tasks", "duck_in_bowl", "--at", "0,2",
                   "--episodes", 1, "--batch_size", 16, "--trajectory_length", 10, "--ema", 0.005)  # fmt: skip
    assert "Polyak average 0.005" in text
    assert "| updates | duck_in_box (z: put the duck in the bowl) | duck_in_bowl |" in text, text
    for at in (0, 2):
        assert re.search(rf"\| {at} \| {RATE} \| {RATE} \|", text), text


def test_imitation_probe_explores_and_imitates(offline):
    prior, policy_dir = offline
    text = _script("imitation_probe.py", "--policy", policy_dir, "--prior", prior, "--task", "duck_in_box",
                   "--z_task", "put the duck in the bowl", "--train_states", 2, "--test_states", 2, "--samples", 2,
                   "--steps", 3, "--batch_size", 8, "--trajectory_length", 10, "--bc_control")  # fmt: skip
    assert re.search(r"\| white \| \d+/4 \| \d+/\d+ \|", text) and re.search(r"\| param \| \d+/4 \| \d+/\d+ \|", text)
    for row in ("white-noise successes", "parameter-noise successes"):
        assert re.search(rf"\| {row} \| \d+ \| {RATE} \| {RATE} \|", text), text
    # the control imitates every trial, successful or not: the imitation itself always runs
    assert re.search(rf"\| every white-noise trial \(control\) \| 4 \| {RATE} \| {RATE} \|", text), text


def test_update_diagnosis_compares_with_cem_alone_and_reads_every_checkpoint(offline, tmp_path):
    prior, policy_dir = offline
    runs = {}
    for name, updates in (("cem", 0), ("updates", 2)):
        runs[name] = tmp_path / name
        res = run_cli(
            "ariel-finetune", f"--policy.path={policy_dir}", "--env.type=ariel_widowx", "--env.task=duck_in_box",
            f"--prior.root={prior}", f"--output_dir={runs[name]}", "--trajectory_length=5", "--total_trials=4",
            "--warmup_trajectories=1", f"--updates_per_trajectory={updates}", "--batch_size=8", "--eval_every=2",
            "--eval_episodes=1", "--dataset_flush_every=3",
        )  # fmt: skip
        assert res.returncode == 0, res.stderr[-3000:]
    out = tmp_path / "diag"
    text = _script("update_diagnosis.py", "--run", runs["updates"], "--cem_run", runs["cem"], "--out", out)
    assert "| trial | CEM alone fwd | CEM alone bwd | updates fwd | updates bwd |" in text, text
    assert "CEM alone: 0 updates" in text and "updates: 6 updates" in text, text
    assert re.search(r"\| CEM alone \| forward \| \d+, \d+, (\d\.\d\d|-) \| \d+, \d+, (\d\.\d\d|-) \| \d\.\d\d \|", text), text
    header = next(line for line in text.splitlines() if line.startswith("| policy | direction | Q |"))
    row = next(line for line in text.splitlines() if line.startswith("| offline | forward |"))
    assert header.count("|") == row.count("|"), (header, row)  # every figure under its own column
    for policy in ("offline", "trial 2", "trial 4"):
        assert re.search(rf"\| {policy} \| forward \| -?\d+\.\d\d \| \d+\.\d\d \|", text), text
    assert (out / "update_diagnosis.png").stat().st_size > 5000
    rows = json.loads((out / "update_diagnosis.json").read_text())["rows"]
    # the offline policy's actor is where the drift is measured from; the run's Q's are its checkpoints' own
    offline_rows = [r for r in rows if r["policy"] == "offline"]
    assert offline_rows and all(r["actor_drift"] == 0.0 for r in offline_rows)
    assert {r["policy"] for r in rows} == {"offline", "trial 2", "trial 4"}
    # 20 frames of 4 trials, the last trial still pending (flushed every 3): all read; MC returns per trial
    assert sum(r["frames"] for r in rows if r["policy"] == "offline") == 20


def test_first_tries_and_retries_split_trials_by_what_they_start_from():
    from lerobot_ariel.practice import first_tries_and_retries

    f, b = "forward", "backward"
    rows = [(f, False, "scheduled"), (f, False, ""), (f, True, ""), (b, False, ""), (b, False, "unscheduled"),
            (b, True, ""), (f, True, ""), (b, False, "scheduled"), (b, False, "")]  # fmt: skip
    history = [{"trial": i, "direction": d, "success": s, "external_reset": r} for i, (d, s, r) in enumerate(rows)]
    got = first_tries_and_retries(history)
    # forward: trial 0 (a reset) and 6 (after a success) are first tries, 1 and 2 retries (2 succeeds);
    # backward: 3 (after a success), 4 (a reset) and 7 (a reset) first, 5 (succeeds) and 8 retries
    assert got == {"forward": {"first": {"trials": 2, "successes": 1}, "retry": {"trials": 2, "successes": 1}},
                   "backward": {"first": {"trials": 3, "successes": 0}, "retry": {"trials": 2, "successes": 1}}}
    after_warmup = first_tries_and_retries(history, start=5)
    assert after_warmup["forward"] == {"first": {"trials": 1, "successes": 1}, "retry": {"trials": 0, "successes": 0}}
    assert after_warmup["backward"] == {"first": {"trials": 1, "successes": 0}, "retry": {"trials": 2, "successes": 1}}


def test_image_probe_scores_the_camera_beside_the_arm_state_and_a_trained_policy(offline_images, tmp_path):
    data, policy_dir = offline_images
    out = tmp_path / "probe"
    text = _script("image_probe.py", "--dataset", data, "--policy", policy_dir, "--steps", 4, "--eval_every", 2,
                   "--batch_size", 8, "--policy_frames", 8, "--out", out)  # fmt: skip
    r2 = r"-?\d+\.\d\d"
    for row in ("arm state", "camera \\+ arm state", "arm state \\+ object poses", "the policy, as deployed",
                "the policy, images shuffled", "the policy, arm states shuffled"):  # fmt: skip
        assert re.search(rf"\| {row} \|( {r2} \|){{7}}$", text, re.M), text
    assert re.search(rf"\| R\^2 \|( {r2} \|){{4}}$", text, re.M), text  # the camera's localisation of the poses
    result = json.loads((out / "image_probe.json").read_text())
    # a learning curve per probe, evaluated at steps 2 and 4 on held-out episodes
    assert sorted({(c["row"], c["step"]) for c in result["curves"]})[:2] == [("arm state", 2), ("arm state", 4)]
    assert len(result["curves"]) == 8
    assert (out / "image_probe.png").stat().st_size > 5000
    res = run_script_warm(EXPERIMENTS / "image_probe.py", "--dataset", tmp_path, "--out", out)
    assert res.returncode != 0 and "has no data/*/*.parquet" in res.stderr
