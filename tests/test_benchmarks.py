"""Every speed benchmark in benchmarks/ run for real at toy scale (a process of its own, offline, temporary folders),
checking that its figures print. The crash-safety harness (benchmarks/kill_harness.py) has its own toy-scale
runs in tests/test_kill_harness.py. Peers that need other environments (panda-gym, d3rlpy) are skipped by the
scripts themselves when they are not installed; these tests check that they say so and go on."""

import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np

from _cli import run_script_warm

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _script(name: str, *args, timeout: int = 300) -> str:
    res = run_script_warm(BENCHMARKS / name, *args, timeout=timeout)  # the script forked warm; what it starts, cold
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


def _installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def test_env_benchmark_prints_steps_per_second_and_reset_times(tmp_path):
    out = _script("env_benchmark.py", "--steps", 40, "--resets", 3, "--json", tmp_path / "env.json")
    for figure in ("steps/s, 48x48 image + state, scripted actions", "steps/s, state only, random actions",
                   "arm-only reset, ms", "full reset, ms"):  # fmt: skip
        assert re.search(re.escape(figure) + r"\s+\d+\.\d", out), out
    rows = json.loads((tmp_path / "env.json").read_text())
    assert rows["ariel_widowx"]["full reset, ms"] > 0
    if _installed("panda_gym"):
        assert "PandaPickAndPlace-v3" in rows
    else:
        assert "panda-gym not installed" in out and "PandaPickAndPlace-v3" not in rows


def test_collect_benchmark_prints_both_writers_rates():
    out = _script("collect_benchmark.py", "--tasks", "duck_in_bowl", "--trajectories_per_task", 2, "--steps", 5,
                  "--workers", 1, "--bare_episodes", 2)  # fmt: skip
    assert re.search(r"ariel-collect end to end: 20 frames in \d+ s = \d+ frames/s \(1 workers\)", out), out
    assert re.search(r"LeRobot bare add_frame \+ save_episode, same frames, 1 process: 10 frames at \d+ frames/s", out)


def test_replay_benchmark_prints_memory_per_transition(offline):
    prior, _ = offline
    out = _script("replay_benchmark.py", "--root", prior)
    assert re.search(r"48 frames loaded in [\d.]+ s", out), out
    assert re.search(r"\d+ bytes per transition -> 1M transitions", out) and "meta batch 8 x 64" in out


def test_train_throughput_times_the_cnn_and_the_state_recipes_mlp():
    # the d3rlpy helper runs in this venv, which has no d3rlpy: the comparison is skipped, the rest timed
    out = _script("train_throughput.py", "--batch_size", 8, "--updates", 1, "--warmup", 0, "--rounds", 1,
                  "--d3rlpy_python", sys.executable)  # fmt: skip
    assert re.search(r"\| lerobot-ariel, paper CNN \| 9,179,568 \| [\d.]+ \| \d+ \|", out), out
    # the state recipe's MLP (configs/recipes/offline_state_cpu.json: 512x3) on robot + environment state
    assert re.search(r"\| lerobot-ariel, state MLP 512-512-512 \| 1,681,424 \| [\d.]+ \| \d+ \|", out), out
    if _installed("d3rlpy"):
        assert "d3rlpy" in out and "lerobot-ariel / d3rlpy (CNN)" in out
    else:
        assert "d3rlpy comparison skipped: d3rlpy is not installed" in out


def test_d3rlpy_helper_runs_or_says_d3rlpy_is_missing():
    out = _script("_d3rlpy_awac.py", "--image_size", 48, "--batch_size", 8, "--updates", 1, "--warmup", 0)
    result = json.loads(out.strip().splitlines()[-1])
    if _installed("d3rlpy"):
        assert result["samples_per_s"] > 0 and result["trainable_params"] == 9_179_568
    else:
        assert "d3rlpy is not installed" in result["skipped"]


def test_online_benchmark_prints_step_update_and_memory_figures():
    out = _script("online_benchmark.py", "--kinds", "image,state", "--steps", 20, "--updates", 2, "--batch_size", 16,
                  "--buffer_frames", 80, "--tasks", "duck_in_bowl")  # fmt: skip
    for name in ("CNN 48x48 + state", "state MLP 512-512-512"):
        assert re.search(rf"\| {re.escape(name)} \| [\d.]+ \| [\d.]+ \| [\d.]+ \| \d+ \| [\d.]+ \|", out), out
    assert re.search(r"of which [\d.]+ ms sampling and preprocessing the batch \(\d+ %\); train_throughput.py's CNN "
                     r"update alone on ready tensors: [\d.]+ ms \(\d+ % of the update-only rate\)", out), out


def test_resume_startup_prints_resume_and_import_times(offline):
    prior, policy_dir = offline
    out = _script("resume_startup.py", "--policy", policy_dir, "--prior", prior, "--trials_before", 2,
                  "--repeats", 1, "--eval_episodes", 1)  # fmt: skip
    assert re.search(r"process start -> first new trial of a resume \| median [\d.]+ s .*1 resumes at trial >= 2", out)
    assert re.search(r"process start -> imports done \(the floor\) \| median [\d.]+ s", out), out


def test_robot_control_benchmark_prints_latency_rates_and_the_ik_round_trip():
    out = _script("robot_control_benchmark.py", "--commands", 10, "--steps", 10, "--poses", 10)
    for figure in ("controller ms per command, random actions (median / p95)", "widowx_sim send_action",
                   "IK round trip, poses within 1 mm and 1 deg of 10"):  # fmt: skip
        assert re.search(re.escape(figure) + r".*\|\s+\d+\.\d", out), out


def test_train_loader_times_lerobot_train_with_both_ways_of_reading_s_prime():
    out = _script("train_loader.py", "--trajectories", 1, "--steps", 6, "--log_freq", 2, "--batch_size", 8,
                  "--threads", 1, "--warm_start", timeout=600)  # fmt: skip
    for mode in ("delta", "columns"):
        assert re.search(rf"\| {mode} \| [\d.]+ \| [\d.]+ \| \d+ \| \d+ \| \d+% \|", out), out
    assert re.search(r"train_throughput.py's CNN update alone at batch 8: \d+ samples/s", out), out


def test_grasp_throws_counts_lifts_and_throws_per_variant_and_names_unknown_variants():
    out = _script("grasp_throws.py", "--episodes", 3, "--tasks", "duck_in_bowl", "--variants", "default,carry",
                  "--steps", 3)  # fmt: skip
    for variant in ("default", "carry"):
        row = re.search(rf"^\| {variant} \| (\d+) \| (\d+) \(\d+%\) \| (\d+) \(\d+%\) \| \d+ \|$", out, re.M)
        assert row, out
        lifted, thrown, out_of_reach = map(int, row.groups())
        assert lifted >= 1 and thrown <= lifted and out_of_reach <= lifted, out  # the noise-free grasp works
    # the off-centre grasp lifts the cube on both layouts (whether it is thrown is tests/test_env.py's question)
    out = _script("grasp_throws.py", "--episodes", 2, "--tasks", "cube_on_plate", "--variants", "noramp",
                  "--grasp_offset", 0.015)  # fmt: skip
    assert "grasps 1.5 cm off-centre" in out and re.search(r"^\| noramp \| 2 \| [0-2] \(\d+%\)", out, re.M), out
    res = run_script_warm(BENCHMARKS / "grasp_throws.py", "--grasp_offset", "0.2", timeout=120)
    assert res.returncode != 0 and "--grasp_offset must be in [0, 0.05) metres, got 0.2" in res.stderr
    res = run_script_warm(BENCHMARKS / "grasp_throws.py", "--variants", "default,nope", timeout=120)
    assert res.returncode != 0 and "unknown --variants ['nope']; choose from" in res.stderr.strip().splitlines()[-1]


def _fake_run(root, episodes: list[list[tuple]], broke_after: int):
    """An ariel-finetune run folder with just what unscheduled_resets.py reads: ``episodes`` of frames (tool xyz,
    object xyz, gripper open), the tool pointing down, and an unscheduled reset after trial ``broke_after``."""
    import json

    import pandas as pd

    from lerobot_ariel.sim.robot import DOWN_ORIENTATION

    rows = []
    for e, frames in enumerate(episodes):
        for f, (tool, obj, is_open) in enumerate(frames):
            state = np.zeros(16, dtype=np.float32)
            state[6:9], state[9:13], state[15] = tool, DOWN_ORIENTATION, is_open
            env = np.zeros(28, dtype=np.float32)
            env[:3] = obj
            rows.append({"episode_index": e, "frame_index": f, "observation.state": state,
                         "observation.environment_state": env})  # fmt: skip
    (root / "online_data" / "data" / "chunk-000").mkdir(parents=True)
    pd.DataFrame(rows).to_parquet(root / "online_data" / "data" / "chunk-000" / "file-000.parquet")
    history = [{"kind": "train", "trial": t, "direction": "forward", "z_task": "put the cube on the plate",
                "external_reset": "unscheduled" if t == broke_after + 1 else "",
                "reset_cause": "the object is out of the arm's reach" if t == broke_after + 1 else ""}
               for t in range(len(episodes) + 1)]  # fmt: skip
    (root / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in history))
    return root


def test_unscheduled_resets_tells_how_the_object_left_the_hand_and_tabulates_grasp_offsets(tmp_path):
    """A centred grasp that holds, and one 15 mm off-centre across the fingers (world y at the down pose) that
    loses the object out of the closed gripper, which ends the trial out of reach: the breaking trial is
    counted as left out of a closed gripper, and the grasp table puts one grasp in each offset bin."""
    rest = -0.35
    centred = [((0.6, 0.25, -0.30), (0.6, 0.25, rest), 1), ((0.6, 0.25, rest), (0.6, 0.25, rest), 1),
               ((0.6, 0.25, rest), (0.6, 0.25, rest), 0), ((0.6, 0.25, -0.30), (0.6, 0.25, -0.30), 0),
               ((0.6, 0.25, -0.26), (0.6, 0.25, -0.26), 0)]  # fmt: skip
    thrown = [((0.6, 0.235, -0.30), (0.6, 0.25, rest), 1), ((0.6, 0.235, rest), (0.6, 0.25, rest), 1),
              ((0.6, 0.235, rest), (0.6, 0.25, rest), 0), ((0.6, 0.235, -0.30), (0.6, 0.25, -0.30), 0),
              ((0.62, 0.235, -0.29), (0.95, 0.25, -0.36), 0), ((0.62, 0.235, -0.29), (0.97, 0.25, -0.36), 0)]  # fmt: skip
    run = _fake_run(tmp_path / "run", [centred, thrown], broke_after=1)
    out = _script("unscheduled_resets.py", run)
    assert "1 runs, 3 trials, 1 unscheduled resets" in out, out
    assert "by left_hand: out of a closed gripper: 1" in out and "by direction: forward: 1" in out, out
    assert "2 grasps lifted the object, 1 of them left the closed gripper" in out, out
    assert "0-5 mm: 0 of 1 left the gripper (0%)" in out and "10-20 mm: 1 of 1 left the gripper (100%)" in out, out
    res = run_script_warm(BENCHMARKS / "unscheduled_resets.py", tmp_path, timeout=120)  # not a run folder
    last = res.stderr.strip().splitlines()[-1]
    assert res.returncode != 0 and last == f"{tmp_path}: no metrics.jsonl (not an ariel-finetune run folder?)", last


def test_unscheduled_resets_grasp_offsets_are_real_and_non_negative_along_the_fingers():
    """An object exactly along the closing axis is 0 across: sqrt(|o|^2 - along^2) went complex on the ramp
    sweep's 3 seeds (rounding below 0) and stopped the grasp table (RESULTS, "Issue 24, tenth session")."""
    spec = importlib.util.spec_from_file_location("unscheduled_resets", BENCHMARKS / "unscheduled_resets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rng = np.random.default_rng(0)
    for _ in range(500):
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        length = rng.uniform(0.001, 0.03)
        across, along = module.offset_across_along(axis * length, axis)
        assert isinstance(across, float) and 0.0 <= across < 1e-12 and abs(along - length) < 1e-12
    across, along = module.offset_across_along(np.array([0.0, 0.015]), np.array([1.0, 0.0]))
    assert (across, along) == (0.015, 0.0)
