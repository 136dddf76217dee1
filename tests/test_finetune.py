"""ariel-finetune, ARIEL's Algorithm 1: CEM bookkeeping, direction switching, external resets, the replay
buffer, crash safety (a real SIGKILL and --resume), and a short end-to-end run whose final policy
lerobot-eval can load."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from _cli import collect_tiny, run_cli

from lerobot_ariel.online.cem import CEMSettings, TaskEmbeddingCEM


# ---- CEM -----------------------------------------------------------------------------------------
def test_cem_refits_on_successes_only_every_10_trajectories():
    q = TaskEmbeddingCEM("forward", 4, CEMSettings(refit_every=10, window=25, min_successes=2), seed=0)
    q.fit_prior(np.eye(4)[np.repeat(np.arange(4), 50)])
    assert len(q.weights) == 4  # one component per prior task
    good = np.array([0.0, 0.7, 0.3, 0.0])
    refits = []
    for i in range(30):
        success = i in (3, 5, 21)  # two successes by the 10th trajectory, one more later
        refits.append(q.record(good + [0, 0.01 * i, -0.01 * i, 0] if success else np.array([1.0, 0, 0, 0]), success))
    assert [i for i, r in enumerate(refits) if r] == [9, 19, 29]  # after trajectories 10, 20, 30 only
    assert len(q.successes) == 3  # failures never enter the window
    assert np.allclose(q.weights @ q.means, good + np.array([0, 1, -1, 0]) * 0.01 * np.mean([3, 5, 21]), atol=0.02)
    rng = np.random.default_rng(0)
    samples = np.stack([q.sample(rng) for _ in range(50)])
    assert np.abs(samples[:, 0]).max() < 0.1  # the failing z (task 0) is gone from q


def test_cem_no_refit_below_min_successes_and_state_round_trip():
    q = TaskEmbeddingCEM("backward", 3, CEMSettings(refit_every=10, min_successes=2))
    q.fit_prior(np.eye(3))
    before = q.means.copy()
    for i in range(10):
        assert not q.record(np.array([0.0, 0.0, 1.0]), success=i == 4)  # one success only
    assert np.array_equal(q.means, before)
    q2 = TaskEmbeddingCEM("backward", 3, CEMSettings(refit_every=10, min_successes=2))
    q2.load_state_dict(json.loads(json.dumps(q.state_dict())))
    assert q2.trajectories == 10 and len(q2.successes) == 1 and np.allclose(q2.means, q.means)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    assert np.allclose(q.sample(r1), q2.sample(r2))


def test_cem_settings_reject_bad_values():
    with pytest.raises(ValueError, match="cannot exceed the window"):
        CEMSettings(window=3, min_successes=5)


# ---- the offline policy the online phase starts from ----------------------------------------------
class ScheduledEnv:
    """A TrialEnv whose trials succeed on a fixed schedule (no physics): for Algorithm 1's bookkeeping."""

    def __init__(self, succeed):
        from lerobot_ariel.dataset_schema import ENV_STATE_DIM
        from lerobot_ariel.online.trial_env import FORWARD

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


def _config(policy_dir: Path, out: Path, **kw):
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
    from lerobot_ariel.online.config import FinetuneConfig

    cfg = FinetuneConfig(env=ArielWidowXEnvConfig(task="duck_in_box"), output_dir=out, **kw)
    cfg.policy = PreTrainedConfig.from_pretrained(policy_dir)
    cfg.policy.pretrained_path = policy_dir
    return cfg


def test_direction_switches_only_on_success_and_external_resets_every_n(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    wins = {2, 3, 4, 9, 10, 17, 18, 19, 20, 21, 22, 23, 24, 25}
    env = ScheduledEnv(lambda trial, d: trial in wins)
    cfg = _config(policy_dir, tmp_path / "run", total_trials=31, external_reset_every=7, trajectory_length=3,
                  warmup_trajectories=5, updates_per_trajectory=1, batch_size=8, eval_episodes=0, eval_every=10,
                  dataset_flush_every=4, cem=CEMSettings(refit_every=10, window=25, min_successes=2))  # fmt: skip
    ft = Finetuner(cfg, env=env)
    st = ft.run(progress=False)
    hist = st.history
    assert [h["trial"] for h in hist] == list(range(31))
    for a, b in zip(hist, hist[1:], strict=False):
        switched = a["direction"] != b["direction"]
        assert switched == a["success"], (a, b)
    assert st.scheduled_resets == env.external == math.ceil(31 / 7) == 5
    assert [h["trial"] for h in hist if h["external_reset"]] == [0, 7, 14, 21, 28]
    # CEM refits happen only after every 10th trajectory of a direction, and only with >= 2 successes in its window
    for d in ("forward", "backward"):
        rows = [h for h in hist if h["direction"] == d]
        for k, h in enumerate(rows, start=1):
            n_succ = sum(r["success"] for r in rows[:k])
            assert h["refit"] == (k % 10 == 0 and n_succ >= 2), (d, k, h)
    assert st.updates == sum(cfg.updates_per_trajectory for t in range(31) if t >= cfg.warmup_trajectories)
    # every trajectory, with its z and direction, is in the online LeRobotDataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/x", root=tmp_path / "run" / "online_data")
    assert ds.meta.total_episodes == 31 and ds.meta.total_frames == 31 * 3
    assert "observation.task_embedding" in ds.meta.features and "direction" in ds.meta.features
    directions = np.asarray(ds.hf_dataset.data.column("direction")).reshape(-1)[::3]
    assert list(directions) == [int(h["direction"] == "backward") for h in hist]
    assert not list((tmp_path / "run" / "online_data_pending").glob("*.npz"))


def test_online_buffer_keeps_uint8_images_without_duplicate_next_observations():
    from lerobot_ariel.online.buffer import OnlineBuffer, to_policy_batch

    shapes = {"observation.images.top": (48, 48, 3), "observation.state": (16,), "action": (7,)}
    buf = OnlineBuffer(shapes, z_dim=4, capacity=8)
    T = 40
    frames = {
        "observation.images.top": np.broadcast_to(np.arange(T, dtype=np.uint8)[:, None, None, None], (T, 48, 48, 3)),
        "observation.state": np.arange(T, dtype=np.float32)[:, None].repeat(16, 1),
        "action": np.zeros((T, 7), np.float32),
        "next.reward": np.zeros(T, np.float32),
        "next.done": np.r_[np.zeros(T - 1, bool), True],
    }  # fmt: skip
    buf.add_trajectory(frames, np.ones(4), backward=False)
    buf.add_trajectory(frames, np.zeros(4), backward=True)
    assert buf._arrays["observation.images.top"].dtype == np.uint8
    assert len(buf) == 2 * T and buf.num_transitions == 2 * (T - 1)  # last frames have no successor
    per_transition = buf.nbytes / len(buf)
    assert per_transition < 48 * 48 * 3 + 200  # one image per frame, not two
    sample = buf.sample(256, np.random.default_rng(0))
    s, s2 = sample["observation.state"][:, 0], sample["next.observation.state"][:, 0]
    assert np.array_equal(s2, s + 1)  # s' is the next frame of the same trajectory
    assert np.array_equal(sample["next.observation.images.top"][:, 0, 0, 0], s2.astype(np.uint8))
    batch = to_policy_batch([sample], ["observation.images.top", "observation.state"])
    assert batch["observation.images.top"].shape == (256, 2, 3, 48, 48)
    assert float(batch["observation.images.top"].max()) <= 1.0


def test_a_trajectory_killed_mid_write_is_neither_read_nor_kept(tmp_path):
    from lerobot_ariel.online.recorder import TrajectoryRecorder, online_features

    keys = ["observation.state", "observation.environment_state"]
    feats = online_features(keys, 48, z_dim=4)
    T = 5
    frames = {k: np.zeros((T, *feats[k]["shape"]), np.float32) for k in [*keys, "action"]}
    frames |= {"next.reward": np.r_[np.zeros(T - 1), 1.0].astype(np.float32), "next.done": np.zeros(T, bool)}
    rec = TrajectoryRecorder(tmp_path / "data", "local/x", feats, {}, flush_every=100)
    rec.write(0, frames, "t", np.ones(4), backward=False, external=True)
    assert [p.name for p in rec.pending_dir.iterdir()] == ["00000000.npz"]  # no temporary left behind
    partial = rec.pending_dir / "00000001.npz.partial"
    partial.write_bytes(b"PK\x03\x04 half a zip")  # what a SIGKILL inside np.savez leaves
    assert rec.pending() == [rec.pending_dir / "00000000.npz"]
    rec = TrajectoryRecorder(tmp_path / "data", "local/x", feats, {}, flush_every=100)  # the resumed run
    assert not partial.exists()
    (got,) = list(rec.trajectories(keys))
    assert np.allclose(got[1], 1.0) and got[4] is True
    assert rec.flush() == 1 and rec.num_episodes == 1


def test_online_buffer_monte_carlo_returns_to_the_end_of_each_trajectory():
    from lerobot_ariel.online.buffer import OnlineBuffer, discounted_returns, mc_returns

    r = np.array([0.0, 0.0, 1.0, 1.0], np.float32)
    # G_3 = 1 ; G_2 = 1 + 0.5 ; G_1 = 0 + 0.5 * 1.5 ; G_0 = 0.5 * 0.75
    np.testing.assert_allclose(discounted_returns(r, 0.5), [0.375, 0.75, 1.5, 1.0])
    buf = OnlineBuffer({"observation.state": (1,), "action": (1,)}, z_dim=2, capacity=2, discount=0.5)
    frames = {"observation.state": np.arange(4, dtype=np.float32)[:, None], "action": np.zeros((4, 1), np.float32),
              "next.reward": r, "next.done": np.r_[False, False, False, True]}  # fmt: skip
    buf.add_trajectory(frames, np.ones(2), backward=False)
    failed = {**frames, "observation.state": frames["observation.state"] + 10, "next.reward": np.zeros(4, np.float32)}
    buf.add_trajectory(failed, np.ones(2), backward=False)
    sample = buf.sample(64, np.random.default_rng(0))
    state = sample["observation.state"][:, 0]  # frames 0..2 (frame 3 has no successor); +10 for the failed one
    expected = np.where(state >= 10, 0.0, np.asarray([0.375, 0.75, 1.5])[np.minimum(state, 2).astype(int)])
    np.testing.assert_allclose(sample["mc_return"], expected)
    assert (state >= 10).any() and (state < 10).any()
    # prior parts carry no return: 0 there, which never raises a target (targets are clamped to >= 0)
    both = mc_returns([sample, {"next.reward": np.zeros(3, np.float32)}])
    assert both.shape == (67,) and float(both[-3:].abs().sum()) == 0.0


def test_mc_options_floor_the_critic_target_or_value_the_data_action_at_its_return(offline, tmp_path):
    from lerobot_ariel.online.buffer import mc_returns, to_policy_batch
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    env = ScheduledEnv(lambda trial, d: False)
    cfg = _config(policy_dir, tmp_path / "run", total_trials=2, trajectory_length=5, warmup_trajectories=10,
                  eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=env)
    ft.run(progress=False)
    part = ft.buffer.sample(32, np.random.default_rng(0))
    part["mc_return"] = np.full(32, 7.0, np.float32)  # above any one-step target of this untrained critic
    columns = ft.policy.config.next_observations == "columns"
    batch = ft.pre(to_policy_batch([part], ft.obs_keys, next_columns=columns))
    batch["mc_return"] = mc_returns([part])
    ft.policy.config.mc_return_bound = False
    _, off = ft.policy.forward(dict(batch))
    ft.policy.config.mc_return_bound = True
    _, on = ft.policy.forward(dict(batch))
    assert off["q_target"] < 7.0 and on["q_target"] == pytest.approx(7.0)
    ft.policy.config.mc_return_bound, ft.policy.config.mc_advantage = False, True
    _, adv = ft.policy.forward(dict(batch))
    assert adv["q_target"] == pytest.approx(off["q_target"], abs=1e-3)  # the critic's target is left alone
    # the data action is valued at its return: A = 7 - V(s) where the untrained critic's Q is below 7
    assert adv["advantage"] > off["advantage"] + 5.0 and adv["advantage"] == pytest.approx(
        7.0 - off["q1"] + off["advantage"], abs=0.5
    )
    del batch["mc_return"]  # batches without returns (offline training, prior data) are unaffected
    _, without = ft.policy.forward(dict(batch))
    assert without["q_target"] < 7.0 and without["advantage"] == pytest.approx(off["advantage"], abs=1e-5)


def test_explore_std_scale_widens_training_samples_only(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    env = ScheduledEnv(lambda trial, d: False)
    ft = Finetuner(_config(policy_dir, tmp_path / "run", explore_std_scale=3.0, eval_episodes=0), env=env)
    obs, z = env._obs(), np.eye(ft.z_dim)[0]

    def spread():
        return np.stack([ft.act(obs, z, explore=True) for _ in range(400)]).std(0)

    wide, wide_mean = spread(), ft.act(obs, z, explore=False)
    ft.cfg.explore_std_scale = 1.0
    ratio = wide / spread()
    assert np.all((ratio > 2.5) & (ratio < 3.5)), ratio
    np.testing.assert_array_equal(wide_mean, ft.act(obs, z, explore=False))  # evaluation's mean action is unchanged


def test_explore_param_noise_acts_with_one_perturbed_actor_per_trial(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    env = ScheduledEnv(lambda trial, d: False)
    cfg = _config(policy_dir, tmp_path / "run", explore_param_noise=0.1, total_trials=3, trajectory_length=4,
                  warmup_trajectories=10, eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=env)
    before = {k: v.clone() for k, v in ft.policy.actor.state_dict().items()}
    obs, z = env._obs(), ft.cem["forward"].sample(np.random.default_rng(0))
    mean = ft.act(obs, z, explore=False)
    ft.run(progress=False)
    for k, v in ft.policy.actor.state_dict().items():
        assert torch.equal(v, before[k]), k  # the noise never stays in the actor
    np.testing.assert_array_equal(ft.act(obs, z, explore=False), mean)
    actions = ft.buffer._arrays["action"][: ft.buffer.size].reshape(3, 4, -1)
    # the fake env's observation never changes: one perturbed actor per trial gives one action per trial,
    # the same at every step (coherent), and a different one in each trial
    assert np.allclose(actions, actions[:, :1], atol=1e-6)
    assert not np.allclose(actions[0, 0], actions[1, 0]) and not np.allclose(actions[1, 0], actions[2, 0])


def test_actor_anchor_holds_the_actor_near_the_offline_one(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    _, policy_dir = offline
    drift, first_trial = {}, {}
    for weight in (0.0, 100.0):
        env = ScheduledEnv(lambda trial, d: trial % 2 == 0)
        cfg = _config(policy_dir, tmp_path / f"run{weight}", actor_anchor=weight, total_trials=4, trajectory_length=5,
                      warmup_trajectories=1, updates_per_trajectory=40, batch_size=32, eval_episodes=0)  # fmt: skip
        cfg.policy.actor_lr = 3e-3  # fast enough for the drift to show in a few updates
        ft = Finetuner(cfg, env=env)
        obs, z = env._obs(), ft.cem["forward"].sample(np.random.default_rng(0))
        before = ft.act(obs, z, explore=False)
        ft.run(progress=False)
        assert ft.state.updates == 3 * 40
        drift[weight] = float(np.abs(ft.act(obs, z, explore=False) - before).max())
        assert (ft.anchor_actor is None) == (weight == 0)
        first_trial[weight] = ft.buffer._arrays["action"][:5].copy()
    assert drift[100.0] < 0.3 * drift[0.0], drift
    # building the anchor leaves the run's random stream alone: the same exploratory first trial
    np.testing.assert_array_equal(first_trial[0.0], first_trial[100.0])
    # a resumed run anchors to the offline actor, not to the checkpoint's fine-tuned one
    cfg.resume = True
    resumed = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))
    offline_actor = ARIELPolicy.from_pretrained(policy_dir).actor.state_dict()
    for k, v in resumed.anchor_actor.state_dict().items():
        assert torch.equal(v, offline_actor[k]), k
    assert any(not torch.equal(v, offline_actor[k]) for k, v in resumed.policy.actor.state_dict().items())


def test_actor_ema_acts_evaluates_and_deploys_the_polyak_average(offline, tmp_path):
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner
    from lerobot_ariel.policies.ariel.configuration_ariel import TASK_EMBEDDING
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    _, policy_dir = offline
    tau = 0.1
    cfg = _config(policy_dir, tmp_path / "run", actor_ema=tau, total_trials=3, trajectory_length=4,
                  warmup_trajectories=0, updates_per_trajectory=5, batch_size=16, eval_every=3,
                  eval_episodes=0)  # fmt: skip
    cfg.policy.actor_lr = 3e-3
    ft = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: trial % 2 == 0))
    ft.run_trial()  # some online data; its updates move the trained actor ahead of the average
    trained0 = {k: v.clone() for k, v in ft.policy.actor.state_dict().items()}
    average0 = {k: v.clone() for k, v in ft.ema_actor.state_dict().items()}
    assert any(not torch.equal(v, average0[k]) for k, v in trained0.items())
    ft.train(1)
    for k, avg in ft.ema_actor.state_dict().items():  # one update: the average moves tau of the way
        torch.testing.assert_close(avg, average0[k] + tau * (ft.policy.actor.state_dict()[k] - average0[k]))
    ft.train(20)
    obs, z = ScheduledEnv(None)._obs(), ft.cem["forward"].sample(np.random.default_rng(0))
    acted = ft.act(obs, z, explore=False)  # act() outside a trial: the trained actor
    with ft.acting_actor() as actor:
        assert actor is ft.ema_actor
        deployed = ft.act(obs, z, explore=False)
    assert ft.policy.actor is not ft.ema_actor  # swapped back
    assert not np.allclose(acted, deployed)
    # a training trial acts with the average (mean actions and no updates here, to compare exactly)
    ft.cfg.explore, ft.cfg.updates_per_trajectory = False, 0
    start = ft.buffer.size
    ft.run_trial()
    z_trial = ft.buffer._arrays[TASK_EMBEDDING][start]
    with ft.acting_actor():
        expected = ft.act(obs, z_trial, explore=False)
    trial_actions = ft.buffer._arrays["action"][start : ft.buffer.size]
    np.testing.assert_allclose(trial_actions, np.tile(expected, (4, 1)), atol=1e-6)
    assert not np.allclose(ft.act(obs, z_trial, explore=False), expected)
    ft.cfg.explore, ft.cfg.updates_per_trajectory = True, 5
    ft.run(progress=False)
    trained = {k: v.clone() for k, v in ft.policy.actor.state_dict().items()}
    average = {k: v.clone() for k, v in ft.ema_actor.state_dict().items()}
    # the deployed policy (final and checkpoint pretrained_model) is the average, for lerobot-eval
    for path in (tmp_path / "run" / "final", tmp_path / "run" / "checkpoints" / "000003"):
        path = path / "pretrained_model"
        saved = ARIELPolicy.from_pretrained(path).actor.state_dict()
        for k, v in saved.items():
            assert torch.equal(v, average[k]), (path, k)
    # --resume brings back both: the trained actor from training_state.pt, the average from pretrained_model
    cfg.resume = True
    resumed = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))
    for k, v in resumed.policy.actor.state_dict().items():
        assert torch.equal(v, trained[k]), k
    for k, v in resumed.ema_actor.state_dict().items():
        assert torch.equal(v, average[k]), k
    cfg.actor_ema = 0.0
    with pytest.raises(FinetuneError, match="written with --actor_ema"):
        Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))


# ---- the CLI, for real ---------------------------------------------------------------------------
def _ft_args(policy_dir, prior, out, *extra):
    return [
        f"--policy.path={policy_dir}", "--env.type=ariel_widowx", "--env.task=duck_in_box", f"--prior.root={prior}",
        f"--output_dir={out}", "--trajectory_length=10", "--warmup_trajectories=2", "--updates_per_trajectory=2",
        "--batch_size=16", *extra,
    ]  # fmt: skip


def test_end_to_end_cli_then_lerobot_eval_on_the_final_policy(offline, tmp_path):
    prior, policy_dir = offline
    out = tmp_path / "ft"
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, out, "--total_trials=8", "--eval_every=4",
                                              "--eval_episodes=1", "--external_reset_every=3",
                                              "--policy.beta=0.7"))  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "| before |" in res.stdout and "| after |" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 8 and summary["scheduled_resets"] == 3
    assert summary["target_task"] == "put the duck in the box"
    for name in ("success.png", "interventions.png", "metrics.jsonl", "loop_state.json"):
        assert (out / name).stat().st_size > 0, name
    evals = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [e["trial"] for e in evals if e["kind"] == "eval"] == [0, 4, 8]
    final = out / "final" / "pretrained_model"
    config = json.loads((final / "config.json").read_text())
    assert set(config["task_embeddings"]) == {"put the duck in the box", "take the duck out of the box"}
    assert config["beta"] == 0.7  # --policy.* overrides reach the fine-tuned networks, not just the saved CLI copy
    res = run_cli(
        "lerobot-eval", f"--policy.path={final}", "--policy.device=cpu", "--env.type=ariel_widowx",
        "--env.task=duck_in_box", "--env.obs_type=state", "--env.episode_length=5", "--eval.n_episodes=1",
        "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert "pc_success" in json.dumps(info)


def test_sigkill_mid_training_then_resume_keeps_every_trajectory(offline, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.recorder import TrajectoryRecorder

    prior, policy_dir = offline
    out = tmp_path / "ft"
    args = _ft_args(policy_dir, prior, out, "--total_trials=24", "--eval_every=8", "--eval_episodes=0",
                    "--external_reset_every=5", "--dataset_flush_every=3")  # fmt: skip
    exe = str(Path(sys.executable).with_name("ariel-finetune"))
    proc = subprocess.Popen([exe, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state_file = out / "loop_state.json"
    deadline = time.time() + 300
    trial = 0
    while time.time() < deadline and proc.poll() is None:
        if state_file.exists():
            try:
                trial = json.loads(state_file.read_text())["trial"]
            except (json.JSONDecodeError, KeyError):
                trial = 0
            if trial >= 11:  # past the checkpoint at 8, with trajectories pending
                break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()

    rec = TrajectoryRecorder(out / "online_data", "local/x", {}, {})  # read what is on disk, as the resumed run will
    before = [z for _, z, *_ in rec.trajectories(["observation.state", "observation.environment_state"])]
    assert len(before) >= 11

    res = run_cli("ariel-finetune", *args, "--resume=true")
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"resumed at trial {len(before)}" in res.stdout
    state = json.loads(state_file.read_text())
    assert state["trial"] == 24 and [h["trial"] for h in state["history"]] == list(range(24))
    assert state["scheduled_resets"] == math.ceil(24 / 5)
    if len(before) % 5:  # the scene was set up again after the crash (not when a scheduled reset came next)
        assert state["unscheduled_resets"] >= 1
    ds = LeRobotDataset("local/x", root=out / "online_data")
    assert ds.meta.total_episodes == 24
    z = np.asarray(ds.hf_dataset.data.column("observation.task_embedding").combine_chunks().flatten())
    z = z.reshape(24, 10, -1)[:, 0]
    assert np.allclose(z[: len(before)], np.stack(before))  # nothing completed before the kill was lost
    assert not list((out / "online_data_pending").glob("*.npz"))


def test_bad_inputs_give_one_clear_error(offline, tmp_path):
    prior, policy_dir = offline
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "a")[1:], "--total_trials=1")
    assert res.returncode != 0 and "--policy.path" in res.stderr
    bad_task = [a if not a.startswith("--env.task") else "--env.task=duck_out_of_box" for a in
                _ft_args(policy_dir, prior, tmp_path / "b")]  # fmt: skip
    res = run_cli("ariel-finetune", *bad_task, "--total_trials=1")
    assert res.returncode != 0 and "backward task" in res.stderr and "duck_in_box" in res.stderr
    (tmp_path / "c" / "online_data_pending").mkdir(parents=True)
    (tmp_path / "c" / "online_data_pending" / "00000000.npz").write_bytes(b"someone's")
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "c"), "--resume=true")
    assert res.returncode != 0 and "not a run this can resume" in res.stderr
    assert (tmp_path / "c" / "online_data_pending" / "00000000.npz").read_bytes() == b"someone's"
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "d"), "--prior_fraction=2")
    assert res.returncode != 0 and "prior_fraction must be in [0, 1]" in res.stderr
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "e"), "--explore_std_scale=0")
    assert res.returncode != 0 and "explore_std_scale must be positive" in res.stderr
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "f"), "--explore_param_noise=-1")
    assert res.returncode != 0 and "explore_param_noise must be >= 0" in res.stderr
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "g"), "--actor_anchor=-0.5")
    assert res.returncode != 0 and "actor_anchor must be >= 0" in res.stderr
    res = run_cli("ariel-finetune", *_ft_args(policy_dir, prior, tmp_path / "h"), "--actor_ema=1")
    assert res.returncode != 0 and "actor_ema must be in [0, 1)" in res.stderr


def test_demos_start_the_forward_mixture_at_their_task_vector(offline, tmp_path):
    from lerobot_ariel.online.config import DatasetSpec
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner

    prior, policy_dir = offline
    cfg = _config(policy_dir, tmp_path / "run", prior=DatasetSpec(root=prior), demos=DatasetSpec(root=prior),
                  eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda t, d: False))
    q_f, q_b = ft.cem["forward"], ft.cem["backward"]
    demo_task = ft.tasks.index("put the duck in the bowl")
    assert len(q_f.weights) == 1 and np.argmax(q_f.means[0]) == demo_task and q_f.means[0].max() == 1.0
    assert len(q_b.weights) == len(ft.tasks)  # the reset skill still starts from every prior task
    assert ft.prior_batch == round(0.3 * cfg.batch_size)
    other = tmp_path / "other_demos"
    collect_tiny(other, "lego_on_plate", 1, 3, "local/other_demos", 1, "--no-images")
    cfg = _config(policy_dir, tmp_path / "run2", demos=DatasetSpec(root=other), eval_episodes=0)
    with pytest.raises(FinetuneError, match="not among the policy's tasks"):
        Finetuner(cfg, env=ScheduledEnv(lambda t, d: False))


def test_evaluate_runs_only_the_directions_asked_and_leaves_the_others_results_unchanged(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    wins = {"forward": {0, 2, 3}, "backward": {1}}  # episode indices that succeed, per direction

    class EvalEnv(ScheduledEnv):
        def external_reset(self, seed=None):
            self.episode = seed - 10_000
            return super().external_reset(seed)

        def end_trial(self, rewards):
            return self.episode in wins[self.direction]

    ft = Finetuner(_config(policy_dir, tmp_path / "run", eval_episodes=4), env=ScheduledEnv(lambda t, d: False),
                   eval_env=EvalEnv(lambda t, d: False))  # fmt: skip
    both = ft.evaluate()
    assert (both["forward_success"], both["backward_success"]) == (0.75, 0.25)
    forward_only = ft.evaluate(("forward",))
    assert forward_only["forward_success"] == 0.75 and "backward_success" not in forward_only
    assert ft.eval_env.steps == 3 * 4 * ft.cfg.trajectory_length  # 4 episodes per direction run, no more


def test_a_checkpoint_that_would_run_code_is_refused_in_one_line(offline, tmp_path):
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner

    _, policy_dir = offline
    kw = dict(total_trials=2, trajectory_length=3, warmup_trajectories=5, batch_size=8, eval_episodes=0,
              eval_every=1, dataset_flush_every=1)  # fmt: skip
    Finetuner(_config(policy_dir, tmp_path / "run", **kw), env=ScheduledEnv(lambda t, d: False)).run(progress=False)
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    ckpt = tmp_path / "run" / "checkpoints" / (tmp_path / "run" / "checkpoints" / "last.txt").read_text().strip()
    torch.save({"optimizer": Payload()}, ckpt / "training_state.pt")
    with pytest.raises(FinetuneError, match="not a checkpoint this can load") as err:
        Finetuner(_config(policy_dir, tmp_path / "run", resume=True, **kw), env=ScheduledEnv(lambda t, d: False))
    assert "\n" not in str(err.value) and not marker.exists()
    torch.load(ckpt / "training_state.pt", weights_only=False)  # the payload is live: a full unpickle runs it
    assert marker.exists()
