"""ariel-finetune on a LeRobot Robot: the loop through RobotTrialEnv with a person's labels (a fake arm at the
Robot interface), and on widowx_sim through the command line, killed with SIGKILL and resumed."""

import json
import os

import numpy as np
import pytest
from _cli import assert_one_line_error, run_cli, run_cli_warm
from _finetune import sigkill_at_trial

from lerobot_ariel.dataset_schema import CAMERA, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES


class FakeArm:
    """A real arm as ariel-finetune sees it: LeRobot Robot methods, no simulator behind it."""

    name = "widowx"

    def __init__(self, image_size=48):
        self.image_size = image_size
        self.is_connected = True
        self.sent: list[dict] = []
        self.neutral_moves = 0

    def get_observation(self):
        obs = {k: 0.0 for k in ROBOT_STATE_NAMES}
        obs[CAMERA] = np.full((self.image_size, self.image_size, 3), len(self.sent) % 255, np.uint8)
        return obs

    def send_action(self, action):
        self.sent.append(dict(action))
        return action

    def move_to_neutral(self):
        self.neutral_moves += 1

    def disconnect(self):
        self.is_connected = False


def _labelled_env(answers):
    from lerobot_ariel.trial_envs import HumanSuccessLabel, RobotTrialEnv

    arm = FakeArm()
    prompts = []
    it = iter(answers)
    env = RobotTrialEnv(
        arm, "duck_in_box", "duck_out_of_box",
        {"duck_in_box": "put the duck in the box", "duck_out_of_box": "take the duck out of the box"},
        HumanSuccessLabel(ask=lambda q: next(it)), prompt=lambda q: prompts.append(q) or "",
    )  # fmt: skip
    return arm, env, prompts


def test_a_persons_label_becomes_the_last_steps_reward_and_resets_are_asked_for():
    from lerobot_ariel.practice import ResetFreeRule, rollout

    arm, env, prompts = _labelled_env(["maybe", "y", "n"])  # an unclear answer is asked again
    rule = ResetFreeRule(external_reset_every=2)
    obs, reason, cause = rule.start_trial(env, 0, "forward")
    assert reason == "scheduled" and cause is None and len(prompts) == 1 and "put the duck in the box" in prompts[0]
    frames, _, success = rollout(env, lambda o: np.full(7, 0.3), obs, 5, ["observation.state"])
    assert success and frames["next.reward"][:, 0].tolist() == [0, 0, 0, 0, 1]
    assert all(set(a) == set(ROBOT_ACTION_NAMES) for a in arm.sent) and len(arm.sent) == 5
    obs, reason, cause = rule.start_trial(env, 1, "backward")
    assert reason is None and cause is None  # arm only: no person needed
    assert arm.neutral_moves == 2 and len(prompts) == 1
    frames, _, success = rollout(env, lambda o: np.zeros(7), obs, 3, ["observation.state"])
    assert not success and not frames["next.reward"].any()
    env.close()
    assert not arm.is_connected


def test_finetuner_runs_on_a_robot_with_labels(offline_images, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner

    prior, policy_dir = offline_images
    arm, env, prompts = _labelled_env(["y", "n"] * 10)
    cfg = FinetuneConfig.build(
        policy_dir, "duck_in_box", tmp_path / "run", prior_root=prior, total_trials=6, trajectory_length=4,
        warmup_trajectories=2, updates_per_trajectory=1, batch_size=8, external_reset_every=3, eval_episodes=0,
        eval_every=3, dataset_flush_every=2,
    )  # fmt: skip
    ft = Finetuner(cfg, env=env)
    st = ft.run(progress=False)
    ft.close()
    assert st.trial == 6 and st.updates > 0 and len(prompts) == 2  # trials 0 and 3 began with a person's reset
    assert len(arm.sent) == 6 * 4 and not arm.is_connected
    ds = LeRobotDataset("local/x", root=tmp_path / "run" / "online_data")
    rewards = np.asarray(ds.hf_dataset.with_format("numpy")["next.reward"]).reshape(6, 4)
    assert rewards[:, :3].sum() == 0 and rewards[:, 3].sum() == sum(st.successes.values()) > 0


def test_a_state_only_policy_is_refused_on_a_robot_in_one_line(offline, tmp_path):
    prior, policy_dir = offline
    res = run_cli("ariel-finetune", f"--policy.path={policy_dir}", "--task=duck_in_box", "--robot.type=widowx_sim",
                  f"--prior.root={prior}", f"--output_dir={tmp_path / 'ft'}")  # fmt: skip
    assert_one_line_error(res, "ariel-finetune", "a robot gives the camera image and the arm's state only")


def test_bad_robot_and_reward_options_are_one_line_errors(offline_images, tmp_path):
    prior, policy_dir = offline_images
    base = [f"--policy.path={policy_dir}", "--task=duck_in_box", f"--prior.root={prior}",
            f"--output_dir={tmp_path / 'ft'}"]  # fmt: skip
    res = run_cli("ariel-finetune", *base, "--robot.type=widowx_sim", "--robot.image_size=64")
    assert_one_line_error(res, "ariel-finetune", "--robot.image_size=48")
    res = run_cli_warm("ariel-finetune", *base, "--robot.type=widowx", "--robot.port=/dev/null", "--reward.source=sim")
    assert_one_line_error(res, "ariel-finetune", "--reward.source=sim needs --robot.type=widowx_sim")
    res = run_cli_warm("ariel-finetune", *base, "--robot.type=widowx", "--robot.port=/dev/null",
                       "--reward.source=person_in_sim")  # fmt: skip
    assert_one_line_error(res, "ariel-finetune", "on a real arm use --reward.source=label")
    assert not (tmp_path / "ft").exists()


def _robot_args(policy_dir, prior, out, *extra):
    return [f"--policy.path={policy_dir}", "--task=duck_in_box", "--robot.type=widowx_sim", f"--prior.root={prior}",
            f"--output_dir={out}", "--trajectory_length=6", "--warmup_trajectories=2", "--updates_per_trajectory=1",
            "--batch_size=8", *extra]  # fmt: skip


def test_ariel_finetune_on_widowx_sim_is_killed_and_resumes_with_nothing_lost(offline_images, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.recorder import TrajectoryRecorder

    prior, policy_dir = offline_images
    out = tmp_path / "ft"
    args = _robot_args(policy_dir, prior, out, "--total_trials=14", "--eval_every=5", "--eval_episodes=1",
                       "--external_reset_every=4", "--dataset_flush_every=2")  # fmt: skip
    sigkill_at_trial(args, out, 7)  # past the checkpoint at 5, with trajectories pending
    state_file = out / "loop_state.json"

    rec = TrajectoryRecorder(out / "online_data", "local/x", {}, {})  # what the resumed run will read
    before = [z for _, z, *_ in rec.trajectories(["observation.state"])]
    assert len(before) >= 7

    res = run_cli("ariel-finetune", *args, "--resume=true")
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"resumed at trial {len(before)}" in res.stdout
    assert "Traceback" not in res.stderr
    state = json.loads(state_file.read_text())
    assert state["trial"] == 14 and [h["trial"] for h in state["history"]] == list(range(14))
    ds = LeRobotDataset("local/x", root=out / "online_data")
    assert ds.meta.total_episodes == 14 and ds.meta.robot_type == "widowx_sim"
    assert ds.meta.features["observation.images.top"]["shape"] == (48, 48, 3)
    z = np.asarray(ds.hf_dataset.data.column("observation.task_embedding").combine_chunks().flatten())
    z = z.reshape(14, 6, -1)[:, 0]
    assert np.allclose(z[: len(before)], np.stack(before))  # nothing completed before the kill was lost
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert any(m.get("kind") == "eval" or "forward_success" in m for m in metrics)


@pytest.mark.parametrize("signals", [("SIGTERM",)])
def test_ctrl_c_or_sigterm_on_widowx_sim_parks_and_the_run_resumes(offline_images, tmp_path, signals):
    """The signal waits for the step's end, the arm parks, the run says so in one line (exit 130) and goes on
    with --resume=true, nothing finished lost. SIGTERM here (a supervisor's); SIGINT takes the same path
    (GracefulStop handles both), in process in test_widowx_robot.py with the emergency stop, and at random
    instants in kill_harness.py --signal."""
    import signal

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.recorder import TrajectoryRecorder

    prior, policy_dir = offline_images
    out = tmp_path / "ft"
    args = _robot_args(policy_dir, prior, out, "--total_trials=8", "--eval_every=4", "--eval_episodes=1",
                       "--dataset_flush_every=2")  # fmt: skip
    rc, err = sigkill_at_trial(args, out, 3, signals=tuple(getattr(signal, s) for s in signals))
    assert rc == 130 and "Traceback" not in err, err[-3000:]
    assert err.strip().splitlines()[-1] == (
        "ariel-finetune: stopped (the arm is parked, torque off; go on with --resume=true)"
    )
    rec = TrajectoryRecorder(out / "online_data", "local/x", {}, {})
    before = [z for _, z, *_ in rec.trajectories(["observation.state"])]
    assert len(before) >= 3
    res = run_cli("ariel-finetune", *args, "--resume=true")
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads((out / "loop_state.json").read_text())["trial"] == 8
    ds = LeRobotDataset("local/x", root=out / "online_data")
    z = np.asarray(ds.hf_dataset.data.column("observation.task_embedding").combine_chunks().flatten())
    assert ds.meta.total_episodes == 8 and np.allclose(z.reshape(8, 6, -1)[: len(before), 0], np.stack(before))


def test_a_second_ariel_finetune_on_one_run_folder_is_refused(offline_images, tmp_path):
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.ownership import OwnedElsewhereError, port_lock

    prior, policy_dir = offline_images
    first = Finetuner(FinetuneConfig.build(policy_dir, "duck_in_box", tmp_path / "ft", prior_root=prior,
                                           eval_episodes=0, total_trials=2))  # fmt: skip
    try:  # another process is refused (code in this one may open the folder again, e.g. to read it back)
        res = run_cli_warm("ariel-finetune", *_robot_args(policy_dir, prior, tmp_path / "ft", "--resume=true"))
        assert_one_line_error(res, "ariel-finetune", f"another process (pid {os.getpid()}) owns the run folder")
    finally:
        first.close()
    with pytest.raises(OwnedElsewhereError, match="owns the arm"), port_lock("/dev/null-owned"):
        port_lock("/dev/null-owned").acquire()  # a serial port: not even shared within one process
    res = run_cli_warm("ariel-finetune", *_robot_args(policy_dir, prior, tmp_path / "ft", "--resume=true",
                                                      "--total_trials=1", "--eval_episodes=0"))  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]  # once closed, the folder is free


@pytest.mark.parametrize(
    "bad, message",
    [(["--reward.source=psychic"], "--reward.source must be one of"),
     (["--robot.type=so100_follower", "--robot.port=/dev/null"], "--robot.type must be one of")],
)  # fmt: skip
def test_unknown_robot_options_fail_in_one_line_before_anything_is_written(offline_images, tmp_path, bad, message):
    prior, policy_dir = offline_images
    res = run_cli_warm("ariel-finetune", *_robot_args(policy_dir, prior, tmp_path / "ft"), *bad)
    assert_one_line_error(res, "ariel-finetune", message)
    assert not (tmp_path / "ft").exists()


def test_a_classifier_rewards_each_step_above_its_threshold():
    from lerobot_ariel.practice import rollout
    from lerobot_ariel.trial_envs import ClassifierReward, RobotTrialEnv

    arm = FakeArm()
    # the fake camera's brightness counts the actions sent: "success" once 3 have gone out
    probability = lambda obs, task: float(obs["pixels"][CAMERA].mean() >= 3)  # noqa: E731
    env = RobotTrialEnv(arm, "duck_in_box", "duck_out_of_box", {}, ClassifierReward(probability, threshold=0.5),
                        prompt=lambda q: "")  # fmt: skip
    frames, _, success = rollout(env, lambda o: np.zeros(7), env.arm_reset(), 5, ["observation.state"])
    assert success and frames["next.reward"][:, 0].tolist() == [0, 0, 1, 1, 1]


def test_a_classifier_reward_needs_its_checkpoint_in_one_line(offline_images, tmp_path):
    prior, policy_dir = offline_images
    res = run_cli_warm("ariel-finetune", *_robot_args(policy_dir, prior, tmp_path / "ft"), "--reward.source=classifier")
    assert_one_line_error(res, "ariel-finetune", "--reward.source=classifier needs --reward.classifier_path")


def test_widowx_sim_runs_the_same_loop_as_the_gym_env(offline_images, tmp_path):
    """One seed, the fixed offline policy (no updates yet): trials on --robot.type=widowx_sim and on
    --env.type=ariel_widowx see the same states, to the millimetre, and make the same resets and switches."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.robots.widowx_sim import WidowXSimConfig

    prior, policy_dir = offline_images
    runs = {}
    for name, robot in [("env", None), ("widowx_sim", WidowXSimConfig())]:
        cfg = FinetuneConfig.build(
            policy_dir, "duck_in_box", tmp_path / name, prior_root=prior, robot=robot, total_trials=4,
            trajectory_length=8, warmup_trajectories=100, external_reset_every=2, eval_episodes=0, eval_every=4,
            seed=3,
        )  # fmt: skip
        ft = Finetuner(cfg)
        st = ft.run(progress=False)
        ft.close()
        data = LeRobotDataset("local/x", root=tmp_path / name / "online_data").hf_dataset.with_format("numpy")
        runs[name] = (st, np.asarray(data["observation.state"]), np.asarray(data["action"]))
    (st_env, s_env, a_env), (st_sim, s_sim, a_sim) = runs["env"], runs["widowx_sim"]
    assert [h["direction"] for h in st_env.history] == [h["direction"] for h in st_sim.history]
    assert st_env.scheduled_resets == st_sim.scheduled_resets == 2
    assert s_env.shape == s_sim.shape == (32, 16)
    tool = np.linalg.norm(s_env[:, 6:9] - s_sim[:, 6:9], axis=1)
    print(f"\nwidowx_sim vs gym env over 4 trials: tool position max {tool.max() * 1e3:.2f} mm, "
          f"actions max {np.abs(a_env - a_sim).max():.4f}")  # fmt: skip
    assert tool.max() < 2e-3


def test_a_simulated_person_labels_only_the_trials_end_and_resets_only_when_asked():
    """--reward.source=person_in_sim: no reward during the trial, the scene's success at its end as the label
    (reaching the critic as the last action's reward, with its real s'), and no reset the loop did not ask for,
    on the gym env's scene and on widowx_sim alike."""
    from lerobot_ariel.dataset_schema import REWARD
    from lerobot_ariel.online.buffer import OnlineBuffer
    from lerobot_ariel.practice import rollout
    from lerobot_ariel.robots.widowx_sim import WidowXSim, WidowXSimConfig
    from lerobot_ariel.scripted import ScriptedPickPlacePolicy, ScriptedSettings
    from lerobot_ariel.trial_envs import RobotTrialEnv, SimSuccess, SimTrialEnv, SimulatedPerson

    world = SimTrialEnv("duck_in_box", obs_type="state", seed=0)
    robot = WidowXSim(WidowXSimConfig(task="duck_in_box", seed=0, reset_after_success_s=0.0))
    robot.connect()
    names = {"duck_in_box": "put the duck in the box", "duck_out_of_box": "take the duck out of the box"}
    on_robot = RobotTrialEnv(robot, "duck_in_box", "duck_out_of_box", names, SimSuccess(robot))
    keys = ["observation.state", "observation.environment_state"]
    for inner, success_now, scene in ((world, lambda: world.env.scene.success(), world.env),
                                      (on_robot, robot.success, robot._env())):  # fmt: skip
        person = SimulatedPerson(inner, success_now)
        obs = person.external_reset(seed=0)
        script = ScriptedPickPlacePolicy(scene, ScriptedSettings(noise=0.0), seed=0)
        obs_keys = keys if inner is world else keys[:1]
        frames, _, success = rollout(person, lambda o: script(), obs, 40, obs_keys, obs_keys)
        assert success and person.labels == 1
        assert frames[REWARD][:-1].sum() == 0 and frames[REWARD][-1] == 1  # one label, on the last step
        buf = OnlineBuffer({k: frames[k].shape[1:] for k in [*obs_keys, "action"]}, z_dim=2)
        buf.add_trajectory(frames, np.eye(2)[0], backward=False)
        sample = buf.sample(400, np.random.default_rng(0))
        assert (sample[REWARD] > 0).any()  # the label is a transition the critic samples
        scene.scene.sim.set_pose(scene.scene.target.uid, [2.0, 2.0, 0.02], [0, 0, 0, 1])  # knocked off the table
        assert inner.needs_external_reset() and person.needs_external_reset() is None  # nobody watches the scene
    robot.disconnect()


def test_ariel_finetune_with_a_simulated_person_gets_labels_only(offline, tmp_path):
    """The whole loop with --reward.source=person_in_sim on the gym env: rewards only on trials' last steps, as
    many labels as trials, every external reset a scheduled one."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.config import FinetuneConfig, RewardSpec
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.trial_envs import SimulatedPerson

    prior, policy_dir = offline
    cfg = FinetuneConfig.build(
        policy_dir, "duck_in_box", tmp_path / "run", prior_root=prior, total_trials=6, trajectory_length=6,
        warmup_trajectories=2, updates_per_trajectory=1, batch_size=8, external_reset_every=3, eval_episodes=0,
        eval_every=6, reward=RewardSpec(source="person_in_sim"),
    )  # fmt: skip
    ft = Finetuner(cfg)
    assert isinstance(ft.env, SimulatedPerson)
    st = ft.run(progress=False)
    ft.close()
    assert ft.env.labels == 6 and st.unscheduled_resets == 0 and st.scheduled_resets == 2
    ds = LeRobotDataset("local/x", root=tmp_path / "run" / "online_data")
    rewards = np.asarray(ds.hf_dataset.with_format("numpy")["next.reward"]).reshape(6, 6)
    assert rewards[:, :5].sum() == 0 and rewards[:, 5].sum() == sum(st.successes.values())
