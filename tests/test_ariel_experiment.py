"""``ariel-experiment``: every experiment of configs/experiments at toy scale end to end (its commands run for
real, offline, on tiny data), resumed after kills, on the local engine and through submitit; one-line errors."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest
from _cli import run_cli, run_cli_warm

from lerobot_ariel.experiments.plan import available

# the module's sweep (about 30 short jobs) runs in the first test's set-up: on a shared 2-core machine that
# can pass pytest-timeout's 600 s default
pytestmark = pytest.mark.timeout(1800)

TOY = ["--scale=toy", "--seeds=[0]", "--targets=[duck_in_box]"]
EXPERIMENTS = ["backward_controller", "generalization", "limited_resets", "online_updates", "robot_configuration",
               "sample_efficiency", "transfer_with_demos"]


def _loop_trials(run: Path) -> int:
    return json.loads((run / "loop_state.json").read_text())["trial"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep") / "out"
    res = run_cli("ariel-experiment", "--experiment=all", *TOY, f"--output_dir={root}", "--workers=2", timeout=1500)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return root, res


def test_every_experiment_is_a_config():
    assert available() == EXPERIMENTS


def test_all_experiments_run_at_toy_scale_and_report_every_method(sweep):
    root, res = sweep
    assert "Traceback" not in res.stderr and "Warning" not in res.stderr, res.stderr[-2000:]
    expect = {
        "limited_resets": ["ARIEL", "R3L", "Multi-task RL", "ARIEL + resets"],
        "sample_efficiency": [
            "ARIEL (+ resets)",
            "Oracle (target data)",
            "Oracle (512 target trajectories per task)",
            "AWAC from scratch",
        ],
        "backward_controller": ["ARIEL"],
        "transfer_with_demos": ["ARIEL (prior + demos)", "Demos only"],
        "online_updates": [
            "CEM alone, sampled actions", "ARIEL, --preset=paper", "RLPD critics, UTD 4",
            "ARIEL: Q advantage, sampled actions (the default until 2026-12-20)", "RLPD critics, 10 updates per trial",
            "Cal-QL critics", "ARIEL: TD advantage, sampled actions", "CEM alone, mean actions",
            "ARIEL: TD advantage, mean actions (the default since 2026-12-20)",
            "ARIEL: Q advantage, mean actions (the quickstart until 2026-12-20)",
            "ARIEL: TD advantage, sampled warm-up, then mean actions", "CEM alone, sampled warm-up, then mean actions",
            "ARIEL: TD advantage, mean actions, sampled retries", "CEM alone, mean actions, sampled retries",
            "CEM alone, mean actions, RLPD's offline critics", "CEM alone, mean actions, Cal-QL's offline critic",
        ],
        "robot_configuration": [
            "camera + arm state, end-of-trial labels, widowx_sim (ARIEL)",
            "camera + arm state, end-of-trial labels, widowx_sim: CEM alone",
            "arm state + object poses, a reward every step, gym env (ARIEL)", "arm state + object poses: CEM alone",
        ],
    }
    for name, labels in expect.items():
        text = (root / "reports" / f"{name}.md").read_text()
        for label in labels:
            assert f"| {label} | duck_in_box | 1/1 |" in text, (name, label, text)
        assert "scheduled + unscheduled" in text
        for plot in ("trials", "interventions"):
            assert (root / "reports" / f"{name}_{plot}.png").stat().st_size > 5000
    # the best prior skill in hindsight ran as jobs of its own, and the report compares with it and CEM alone
    updates = (root / "reports" / "online_updates.md").read_text()
    assert "| best prior skill in hindsight | duck_in_box | 1/1 |" in updates, updates
    assert "| ARIEL: TD advantage, sampled actions | " in updates.split("paired by seed")[1]
    gen = (root / "reports" / "generalization.md").read_text()
    assert "| ARIEL | " in gen and "| Target data only (512 trajectories per task) | " in gen
    assert "after 2 trials | after 4 trials" in gen
    assert "mug_in_box" in gen  # the duck swapped for an unseen object, in the target's box
    # the baselines ran as the loop's configurations: R3L's perturbation agent, fixed indices, a fresh policy
    files = root.glob("runs/*/finetune_config.json")
    configs = {p.parent.name.rsplit("-", 1)[0]: json.loads(p.read_text()) for p in files}
    assert configs["r3l_duck_in_box_seed0"]["method"] == "r3l"
    assert configs["multitask_rl_duck_in_box_seed0"]["method"] == "fixed_task"
    assert configs["awac_scratch_duck_in_box_seed0"]["from_scratch"] is True
    assert configs["ariel_resets_duck_in_box_seed0"]["external_reset_every"] == 1
    assert configs["ariel_demos_duck_in_box_seed0"]["demos"]["root"]
    # oracle_512's data is the scale's oracle_data section over target_data: 3 trajectories per task, not 2
    (big,) = root.glob("data/target_duck_in_box_oracle_data-*")
    (small,) = root.glob("data/target_duck_in_box-*")
    episodes = {d: json.loads((d / "meta" / "info.json").read_text())["total_episodes"] for d in (big, small)}
    assert episodes == {big: 6, small: 4}, episodes
    # online_updates: each new configuration trains an offline policy of its own (a method's train flags) and
    # fine-tunes it with its own online flags; the others share one prior policy
    assert configs["td_retry_duck_in_box_seed0"]["explore_after_failures"] == 1
    assert configs["cem_alone_retry_duck_in_box_seed0"]["updates_per_trajectory"] == 0
    assert configs["td_warm_duck_in_box_seed0"]["explore_warmup"] is True
    assert configs["rlpd_duck_in_box_seed0"]["prior_fraction"] == 0.5
    assert configs["rlpd_duck_in_box_seed0"]["updates_per_trajectory"] == 160
    assert configs["cem_alone_duck_in_box_seed0"]["updates_per_trajectory"] == 0
    assert configs["paper_duck_in_box_seed0"]["preset"] == "paper"
    # online flags over the shared policy; each method names its advantage and actions, whatever the default
    for method, advantage, explore in (("td_sampled", "td", True), ("td_mean", "td", False), ("q_mean", "q", False),
                                       ("q_sampled", "q", True), ("paper", "q", True), ("cem_alone", "td", True)):
        config = configs[f"{method}_duck_in_box_seed0"]
        assert (config["policy"]["advantage"], config["explore"]) == (advantage, explore), method
    assert (configs["rlpd_duck_in_box_seed0"]["policy"]["advantage"], configs["rlpd_duck_in_box_seed0"]["explore"]) \
        == ("td", False)  # the default's, under the RLPD critics
    # rlpd_cpu's training is rlpd's (the same flags), trained once, and so is their CEM alone's; Cal-QL's the same
    start = lambda m: configs[f"{m}_duck_in_box_seed0"]["policy"]["pretrained_path"]  # noqa: E731
    assert start("rlpd_cpu") == start("rlpd") == start("cem_alone_rlpd") and start("cem_alone_calql") == start("calql")
    assert configs["cem_alone_rlpd_duck_in_box_seed0"]["updates_per_trajectory"] == 0
    assert not list(root.glob("offline/prior_rlpd_cpu-*")) and not list(root.glob("offline/prior_cem_alone_*"))
    # and the report sets each beside its own CEM alone
    pairs = updates.split("paired by seed")[1]
    assert "| RLPD critics, 10 updates per trial | CEM alone, mean actions, RLPD's offline critics | " in pairs
    assert "| Cal-QL critics | CEM alone, mean actions, Cal-QL's offline critic | " in pairs
    for name, field, value in (("rlpd", "num_critics", 10), ("calql", "calql_alpha", 1.0)):
        policy = Path(configs[f"{name}_duck_in_box_seed0"]["policy"]["pretrained_path"])
        assert f"offline/prior_{name}-" in str(policy)
        assert json.loads((policy / "config.json").read_text())[field] == value
    shared = {Path(configs[f"{m}_duck_in_box_seed0"]["policy"]["pretrained_path"])
              for m in ("cem_alone", "q_sampled", "td_sampled")}
    assert len(shared) == 1
    # robot_configuration: the arm's inputs (a CNN on the camera and the arm's state, trained on image data, a
    # training of its own from a scale section) and the arm's loop (widowx_sim, the person's stand-in)
    robot = configs["robot_images_duck_in_box_seed0"]
    assert (robot["robot"]["type"], robot["reward"]["source"], robot["batch_size"]) == ("widowx_sim", "person_in_sim", 64)
    assert configs["robot_images_cem_alone_duck_in_box_seed0"]["updates_per_trajectory"] == 0
    image_policy = Path(robot["policy"]["pretrained_path"])
    assert image_policy == Path(configs["robot_images_cem_alone_duck_in_box_seed0"]["policy"]["pretrained_path"])
    from lerobot.configs.policies import PreTrainedConfig

    trained = PreTrainedConfig.from_pretrained(image_policy)
    assert (trained.encoder, trained.next_observations) == ("cnn", "columns")
    assert (trained.camera_key, trained.state_keys()) == ("observation.images.top", ["observation.state"])
    assert "/data/prior_image_prior-" in robot["prior"]["root"]
    assert configs["state_poses_duck_in_box_seed0"]["robot"] is None
    # experiments share jobs: the backward-controller report reads the limited-resets ARIEL run
    assert len(list(root.glob("runs/ariel_duck_in_box_seed0-*"))) == 1


def test_a_finished_sweep_runs_nothing_again(sweep):
    root, _ = sweep
    t = time.time()
    res = run_cli("ariel-experiment", "--experiment=all", *TOY, f"--output_dir={root}")
    assert res.returncode == 0, res.stderr[-2000:]
    total, done = map(int, re.search(r"(\d+) jobs, (\d+) done", res.stdout).groups())
    assert total == done and time.time() - t < 120, res.stdout


def test_submitit_engine_goes_on_from_the_local_engines_folder(sweep, tmp_path):
    pytest.importorskip("submitit")
    root, _ = sweep
    # a new seed: its runs are new jobs, its data and offline policy are the local engine's, done
    res = run_cli("ariel-experiment", "--experiment=limited_resets", "--scale=toy", "--seeds=[1]",
                  "--targets=[duck_in_box]", "--methods=[ariel]", f"--output_dir={root}", "--engine=submitit",
                  "--submitit.cluster=local", timeout=900)  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    [run] = root.glob("runs/ariel_duck_in_box_seed1-*")
    assert _loop_trials(run) == 4 and (run / "summary.json").exists()


def _seed(root: Path, sweep_root: Path, *stages: str) -> None:
    """``root`` given the module sweep's prior data (``data``) and prior policy (``offline``) with their done
    markers, so a test's own sweep starts at the stage it is about (the same flags plan the same keys)."""
    import shutil

    for stage in stages:
        for src in sweep_root.glob(f"{stage}/prior-*"):
            shutil.copytree(src, root / stage / src.name)
            marker = sweep_root / "jobs" / f"{stage}__{src.name}.json"
            (root / "jobs").mkdir(parents=True, exist_ok=True)
            shutil.copy2(marker, root / "jobs" / marker.name)


def _as_a_terminal_starts_it() -> None:
    """SIGINT at its default and unblocked, as a shell's foreground command has it: a test process may have
    inherited it ignored or blocked (the sweep then ran to its end past the test's Ctrl-C, status 0)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args):
    exe = str(Path(sys.executable).with_name("ariel-experiment"))
    return subprocess.Popen([exe, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=_as_a_terminal_starts_it)  # fmt: skip


@pytest.mark.parametrize("when", ["collect", "train", "finetune", "sigterm"])
def test_a_killed_sweep_resumes_and_finishes_every_job_once(sweep, tmp_path, when):
    """Killed while ariel-collect writes, while lerobot-train runs (from its output folder's first file to
    its checkpoint), or Ctrl-C / SIGTERM while ariel-finetune writes trials (a SIGKILL there is kill_harness.py's):
    the same command finishes every job once. The stages before the one killed are the module sweep's."""
    root = tmp_path / "out"
    in_finetune = when in ("finetune", "sigterm")
    _seed(root, sweep[0], *(("data", "offline") if in_finetune else {"collect": (), "train": ("data",)}[when]))
    args = ["--experiment=limited_resets", *TOY, "--methods=[ariel]", f"--output_dir={root}"]
    proc, deadline = _start(args), time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if when == "collect" and list(root.glob("data/.prior-*.partial")):
            break
        if when == "train" and any(p.is_dir() and any(p.iterdir()) for p in root.glob("offline/*")):
            break
        if in_finetune and any((p / "online_data").exists() for p in root.glob("runs/*")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    # the sweep itself; with SIGKILL its running job dies with it, Ctrl-C stops that job as its own Ctrl-C does,
    # and so does SIGTERM (a scheduler's time limit), which Python's default would end without a word
    os.kill(proc.pid, {"finetune": signal.SIGINT, "sigterm": signal.SIGTERM}.get(when, signal.SIGKILL))
    rc, err = proc.wait(), proc.stderr.read().decode()
    proc.stderr.close()
    if in_finetune:
        said = "interrupted" if when == "finetune" else "stopped by SIGTERM"
        assert rc == (130 if when == "finetune" else 143), err[-2000:]
        assert "Traceback" not in err and said in err.splitlines()[-1], err[-2000:]
    if when == "train":  # the kill landed inside the training, not after it
        assert not list(root.glob("jobs/offline__*.json")), list(root.glob("jobs/*"))
    res = run_cli("ariel-experiment", *args, timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    [run] = root.glob("runs/ariel_duck_in_box_seed0-*")
    assert _loop_trials(run) == 4
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    assert LeRobotDatasetMetadata("local/x", root=run / "online_data").total_episodes == 4  # none twice, none lost


def test_time_budget_stops_and_the_same_command_goes_on(sweep, tmp_path):
    root = tmp_path / "out"
    _seed(root, sweep[0], "data", "offline")  # one job left: the run
    # each job an interpreter of its own here (the engine's cold path; the other sweeps fork theirs warm)
    args = ["--experiment=backward_controller", *TOY, f"--output_dir={root}", "--warm_start=false"]
    res = run_cli("ariel-experiment", *args, "--max_hours=0.001", timeout=600)  # 3.6 s: inside the run's start-up
    assert res.returncode == 3 and "run the same command again to go on" in res.stdout, res.stdout + res.stderr
    res = run_cli("ariel-experiment", *args, timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "| ARIEL | duck_in_box | 1/1 |" in (root / "reports" / "backward_controller.md").read_text()


def test_bad_input_is_one_line(tmp_path):
    cases = [
        (["--experiment=fastest"], "no experiment 'fastest'"),
        (["--scale=huge"], "no scale 'huge'"),
        (["--experiment=limited_resets", "--methods=[sac]"], "has no method 'sac'"),
        (["--engine=ray"], "--engine must be one of"),
        (["--engine=submitit", "--warm_start=true"], "--warm_start is the local engine's"),
    ]
    head = "name: x\nseeds: [0]\n"
    bad_files = [  # (the rest of an experiment file, the message)
        ("targets: [duck_in_box]\nmethods: {m: {policy: nowhere}}", "method 'm' needs policy"),
        ("targets: [duck_in_nowhere]\nmethods: {m: {policy: prior}}", "target 'duck_in_nowhere'"),
        ("targets: [duck_in_box]\nmethods: {m: {policy: target, data: bigger}}",
         "method 'm': data: 'bigger' is no section of scale 'cpu'"),
        ("targets: [duck_in_box]\nmethods: {m: {policy: target, data: {a: 1}}}",
         "method 'm': data names a section of the scale"),
        ("targets: [duck_in_box]\nprotocol: longest\nmethods: {m: {policy: prior}}",
         "experiment 'x': protocol: 'longest' is no section of scale 'cpu'"),
        ("targets: [duck_in_box]\nmethods: {m: {policy: prior, train: [1]}}",
         "method 'm': train must be a mapping of lerobot-train flags"),
        ("targets: [duck_in_box]\nmethods: {m: {policy: prior, train: biggest}}",
         "method 'm': train: 'biggest' is no section of scale 'cpu'"),
        ("targets: [duck_in_box]\nmethods: {m: {policy: prior, baseline: cem}}",
         "method 'm': baseline 'cem' is not a method of it"),
        ("targets: [duck_in_box]\nmethods: {c: {policy: prior}, m: {policy: prior, baseline: c, train: {x: 1}}}",
         "method 'm': baseline 'c' starts from another offline policy; give it the same policy, data and train"),
        ("targets: [duck_in_box]\nbest_prior_skill: maybe\nmethods: {m: {policy: prior}}",
         "best_prior_skill is true or false"),
    ]  # fmt: skip
    for i, (body, msg) in enumerate(bad_files):
        path = tmp_path / f"bad{i}.yaml"
        path.write_text(head + body + "\n")
        cases.append(([f"--experiment={path}"], msg))
    for i, (args, msg) in enumerate(cases):
        run = run_cli_warm if i else partial(run_cli, cold=True)  # the first as a user runs it, the others warm
        res = run("ariel-experiment", *args, f"--output_dir={tmp_path / 'o'}", "--dry_run=true")
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and msg in lines[0], (args, res.stderr)


def test_each_stage_goes_on_from_what_a_killed_job_left(tmp_path):
    """What a killed job's folder holds decides its next command: a training with a checkpoint resumes from it
    (`--resume=true`), one without starts again on an emptied folder; a collection with its dataset written
    and no partial folder is done; a merge is redone whole."""
    from lerobot_ariel.experiments.engines import command_for
    from lerobot_ariel.experiments.plan import Job

    out = tmp_path / "offline" / "p-1"
    resume = [
        "lerobot-train",
        f"--config_path={out}/checkpoints/last/pretrained_model/train_config.json",
        "--resume=true",
    ]
    train = Job("offline/p-1", "train", ["lerobot-train", f"--output_dir={out}"], resume_argv=resume)
    (out / "logs").mkdir(parents=True)  # started, killed before its first checkpoint
    assert command_for(tmp_path, train) == train.argv and not out.exists()
    (out / "checkpoints" / "000002" / "pretrained_model").mkdir(parents=True)
    (out / "checkpoints" / "000002" / "pretrained_model" / "train_config.json").write_text("{}")
    (out / "checkpoints" / "last").symlink_to("000002")
    assert command_for(tmp_path, train) == resume and out.exists()

    data = tmp_path / "data" / "prior-1"
    collect = Job("data/prior-1", "collect", ["ariel-collect", f"--dataset.root={data}"])
    partial = data.with_name(".prior-1.partial")
    partial.mkdir(parents=True)
    assert command_for(tmp_path, collect) == collect.argv
    (data / "meta").mkdir(parents=True)
    (data / "meta" / "info.json").write_text("{}")
    assert command_for(tmp_path, collect) == collect.argv  # the partial folder: killed while finishing
    partial.rmdir()
    assert command_for(tmp_path, collect) is None

    merged = tmp_path / "data" / "merged-1"
    (merged / "meta").mkdir(parents=True)
    merge = Job("data/merged-1", "merge", ["ariel-dataset", "merge"])
    assert command_for(tmp_path, merge) == merge.argv and not merged.exists()


def test_a_partial_sweeps_plots_say_what_is_missing_without_a_warning(tmp_path):
    """A report written mid-sweep: one target evaluated, the other's run started but not yet evaluated."""
    import warnings

    from lerobot_ariel.experiments.plan import load_experiment
    from lerobot_ariel.experiments.report import plot_experiment

    exp = load_experiment("limited_resets")
    evals = [{"trial": t, "interventions": t // 40, "forward_success": 0.3 + t / 1000} for t in (0, 50, 100)]
    runs = {("ariel", exp.targets[0]): {0: {"evals": evals}}, ("ariel", exp.targets[1]): {0: {"evals": []}}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paths = plot_experiment(exp, runs, tmp_path)
    assert [p.name for p in paths] == ["limited_resets_trials.png", "limited_resets_interventions.png"]
    assert all(p.stat().st_size > 5000 for p in paths)


def test_the_plots_give_each_method_one_colour_and_one_label_and_the_tables_runs():
    """One legend entry per method with its run count per target (it had one per count, so a method with 3 runs on
    one target and 1 on another was listed twice), one colour whatever targets lack its runs, and the finished runs
    the table counts (an unfinished run drew its partial curve beside them)."""
    from lerobot_ariel.experiments.plan import load_experiment
    from lerobot_ariel.experiments.report import plot_series

    exp = load_experiment("online_updates")
    exp.targets = ["cube_on_plate", "duck_in_pot"]
    exp.methods = {k: exp.methods[k] for k in ("cem_alone", "td_mean", "td_retry")}
    evals = [{"trial": 0, "forward_success": 0.3}, {"trial": 600, "forward_success": 0.8}]
    run = lambda done, n=2: {"done": done, "evals": evals[:n]}  # noqa: E731
    runs = {("td_mean", "duck_in_pot"): {0: run(True)},
            ("td_retry", "cube_on_plate"): {0: run(True), 1: run(True), 2: run(False, 1)},
            ("td_retry", "duck_in_pot"): {0: run(False, 1)}}  # fmt: skip
    curves, colours, labels = plot_series(exp, runs)
    assert [len(curves["td_retry", t]) for t in exp.targets] == [2, 1]  # finished only; unfinished while no other
    assert all(r["done"] for r in curves["td_retry", "cube_on_plate"])
    assert curves["cem_alone", "cube_on_plate"] == [] and curves["td_mean", "cube_on_plate"] == []
    assert labels["td_retry"] == f"{exp.methods['td_retry'].label} (n = 2 / 1)"
    assert labels["td_mean"].endswith("(n = 0 / 1)")
    assert colours == {"cem_alone": "C0", "td_mean": "C1", "td_retry": "C2"}  # by the method, not by the target


def test_the_online_report_computes_its_comparisons(tmp_path):
    """online_updates' report from hand-made run folders: the warm-up column, the binomial standard error beside
    the one over seeds, the best prior skill row and the differences paired by seed, all against hand-computed
    values."""
    from lerobot_ariel.experiments.engines import mark_done
    from lerobot_ariel.experiments.plan import Planner, load_experiment, load_scale
    from lerobot_ariel.experiments.report import write_report

    exp = load_experiment("online_updates")
    exp.targets, exp.seeds = ["cube_on_plate"], [0, 1]
    assert {i["with"] for i in exp.ingredients} <= set(exp.methods)  # the file's ingredients name its methods
    exp.methods = {k: exp.methods[k] for k in ("cem_alone", "td_sampled")}
    exp.ingredients = [{"adds": "the updates", "with": "td_sampled", "without": "cem_alone"}]
    planner = Planner(tmp_path, load_scale("cpu"), "cpu")
    jobs = planner.plan(exp)
    final = {("cem_alone", 0): 0.5, ("cem_alone", 1): 0.6, ("td_sampled", 0): 0.7, ("td_sampled", 1): 0.9}
    # td_sampled's training trials: a first try after a person's reset, two retries (seed 0's last one succeeds), a
    # first backward try after that success (seed 1: after a person's reset) and one after an unscheduled reset
    rows = {seed: [("forward", False, "scheduled"), ("forward", False, ""), ("forward", seed == 0, ""),
                   ("backward", False, "" if seed == 0 else "scheduled"), ("backward", False, "unscheduled")]
            for seed in (0, 1)}  # fmt: skip
    histories = {seed: [{"trial": i, "direction": d, "success": ok, "external_reset": reset}
                        for i, (d, ok, reset) in enumerate(r)] for seed, r in rows.items()}  # fmt: skip
    for job in jobs:
        if job.stage == "finetune":
            run = Path(job.info["run"])
            run.mkdir(parents=True)
            m, seed = job.info["method"], job.info["seed"]
            evals = [{"trial": t, "forward_success": f, "backward_success": 0.5} for t, f in
                     ((0, 0.3), (50, 0.4 + 0.1 * seed), (100, 0.95), (600, final[m, seed]))]  # fmt: skip
            (run / "loop_state.json").write_text(json.dumps(
                {"trial": 600, "evals": evals, "history": histories[seed] if m == "td_sampled" else [],
                 "scheduled_resets": 7, "unscheduled_resets": 3 * seed}))
            (run / "finetune_config.json").write_text(json.dumps({"eval_episodes": 50, "warmup_trajectories": 50}))
            mark_done(tmp_path, job, 60.0, job.argv)
        elif job.stage == "prior_skills":
            best = 0.55 if job.info["seed"] == 0 else 0.65
            Path(job.info["result"]).parent.mkdir(parents=True)
            Path(job.info["result"]).write_text(json.dumps({"episodes": 50, "best": {
                "forward": {"vector": "v", "success": best}, "backward": {"vector": "w", "success": 0.8}}}))
            mark_done(tmp_path, job, 60.0, job.argv)
    assert sum(j.stage == "prior_skills" for j in jobs) == 2
    text = write_report(exp, jobs, tmp_path, "cpu").read_text()
    # CEM alone's end: 0.55 ± 0.05 over seeds, binomial sqrt(0.5*0.5/50 + 0.6*0.4/50) / 2 = 0.0495
    # the warm-up's end is trial 50 (0.4, 0.5); the max over evaluations is trial 100's 0.95; 1.5 unscheduled per 100
    assert ("| CEM alone, sampled actions | cube_on_plate | 2/2 | 0.30 ± 0.00 (± 0.05) | "
            "0.45 ± 0.05 (± 0.05) (trial 50) | **0.55 ± 0.05 (± 0.05)** (trial 600) | 0.95 ± 0.00 | "
            "0.50 ± 0.00 (± 0.05) | 7.0 ± 0.0 + 1.5 ± 1.5 | 0.2 ± 0.2 |") in text, text
    # the best vector per seed, 0.55 and 0.65: binomial sqrt(.2475/50 + .2275/50) / 2 = 0.0487
    assert "| best prior skill in hindsight | cube_on_plate | 2/2 | | | **0.60 ± 0.05 (± 0.05)** |" in text
    # TD minus CEM alone: 0.2 and 0.3 -> 0.25 ± 0.05; binomial sqrt(.21/50 + .25/50 + .09/50 + .24/50) / 2 = 0.0628
    # TD minus the best prior skill: 0.15 and 0.25 -> 0.20 ± 0.05; sqrt(.21+.2475+.09+.2275)/50 / 2 = 0.0626
    td, cem = "ARIEL: TD advantage, sampled actions", "CEM alone, sampled actions"
    # the ingredient table pairs the two methods the same way
    assert (f"| the updates | {td} | {cem} | 0.25 ± 0.05 (± 0.06), n=2 | 0.25 ± 0.05 (± 0.06), n=2 |") in text
    row = next(line for line in text.splitlines() if line.startswith(f"| {td} | {cem} |"))
    assert row == (f"| {td} | {cem} | 0.25 ± 0.05 (± 0.06), n=2 | 0.25 ± 0.05 (± 0.06), "
                   "n=2 | 0.20 ± 0.05 (± 0.06), n=2 | 0.20 ± 0.05 (± 0.06), n=2 |"), row
    # where the trials went: forward 3 trials, the first try failed, the retries 1/2 (seed 0) and 0/2 successful;
    # backward 2 first tries, both failed, no retry; retries 2 of 5 trials
    assert (f"| {td} | cube_on_plate | 2 | 3 ± 0 | 0.00 ± 0.00 | 0.25 ± 0.25 | 2 ± 0 | 0.00 ± 0.00 | - | "
            "0.40 ± 0.00 |" in text), text
    assert f"| {cem} | cube_on_plate | 2 |" not in text  # no history, no row
    # the causes: a counter above the flagged rows is the scene set up again on a resume (seed 1: 3 against 1)
    assert f"- {cem}: 3 x the scene set up again when a stopped run resumed" in text, text
    assert (f"- {td}: 2 x the object unknown (a replayed trial) after a backward trial; 2 x the scene set up again "
            "when a stopped run resumed") in text, text


def test_unscheduled_causes_count_the_resumes_reset():
    """A resumed run's counter holds the scene a person set up again, which no trial's row records: the causes add
    up to the counter, and the rows' causes keep the direction of the trial that broke the scene."""
    from lerobot_ariel.experiments.report import RESUMED, unscheduled_causes

    fell, away = "the duck fell off the table", "the duck is out of reach"
    rows = [("forward", "scheduled", ""), ("backward", "", ""),
            ("forward", "unscheduled", fell), ("forward", "unscheduled", away)]
    history = [{"direction": d, "external_reset": reset, "reset_cause": cause} for d, reset, cause in rows]
    assert unscheduled_causes(history) == {("fell off the table", "backward"): 1, ("is out of reach", "forward"): 1}
    assert unscheduled_causes(history, 3) == {("fell off the table", "backward"): 1,
                                              ("is out of reach", "forward"): 1, RESUMED: 1}  # fmt: skip
    assert RESUMED not in unscheduled_causes(history, 2) and RESUMED not in unscheduled_causes(history, 0)
