"""ariel-finetune's loop (Algorithm 1): direction switching, external resets, CEM bookkeeping, the acting-actor
variants, evaluation, demos, and a short end-to-end CLI run whose final policy lerobot-eval can load."""

import json
import math

import numpy as np
import pytest
import torch
from _cli import collect_tiny, run_cli, run_cli_warm
from _finetune import ScheduledEnv, finetune_config, ft_args

from lerobot_ariel.online.cem import CEMSettings


def _one_trial(ft, obs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run one training trial: (the actions it took, the acting actor's mean action at ``obs`` for its z, its z)."""
    from lerobot_ariel.dataset_schema import TASK_EMBEDDING

    start = ft.buffer.size
    ft.run_trial()
    z = ft.buffer._arrays[TASK_EMBEDDING][start]
    with ft.actors.acting():
        mean = ft.act(obs, z, explore=False)
    return ft.buffer._arrays["action"][start : ft.buffer.size - 1], mean, z  # the last row: the final s'


def test_direction_switches_only_on_success_and_external_resets_every_n(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    wins = {2, 3, 4, 9, 10, 17, 18, 19, 20, 21, 22, 23, 24, 25}
    env = ScheduledEnv(lambda trial, d: trial in wins)
    cfg = finetune_config(policy_dir, tmp_path / "run", total_trials=31, external_reset_every=7, trajectory_length=3,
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


def test_actor_anchor_holds_the_actor_near_the_offline_one(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    _, policy_dir = offline
    drift, first_trial = {}, {}
    for weight in (0.0, 100.0):
        env = ScheduledEnv(lambda trial, d: trial % 2 == 0)
        cfg = finetune_config(policy_dir, tmp_path / f"run{weight}", actor_anchor=weight, total_trials=4, trajectory_length=5,
                      warmup_trajectories=1, updates_per_trajectory=40, batch_size=32, eval_episodes=0)  # fmt: skip
        cfg.policy.actor_lr = 3e-3  # fast enough for the drift to show in a few updates
        ft = Finetuner(cfg, env=env)
        obs, z = env._obs(), ft.cem["forward"].sample(np.random.default_rng(0))
        before = ft.act(obs, z, explore=False)
        ft.run(progress=False)
        assert ft.state.updates == 3 * 40
        drift[weight] = float(np.abs(ft.act(obs, z, explore=False) - before).max())
        assert (ft.actors.anchor is None) == (weight == 0)
        first_trial[weight] = ft.buffer._arrays["action"][:5].copy()
    assert drift[100.0] < 0.3 * drift[0.0], drift
    # building the anchor leaves the run's random stream alone: the same exploratory first trial
    np.testing.assert_array_equal(first_trial[0.0], first_trial[100.0])
    # a resumed run anchors to the offline actor, not to the checkpoint's fine-tuned one
    cfg.resume = True
    resumed = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))
    offline_actor = ARIELPolicy.from_pretrained(policy_dir).actor.state_dict()
    for k, v in resumed.actors.anchor.state_dict().items():
        assert torch.equal(v, offline_actor[k]), k
    assert any(not torch.equal(v, offline_actor[k]) for k, v in resumed.policy.actor.state_dict().items())
    # the replay buffer comes back from the online data as it was, each trial's last transition included
    assert resumed.buffer.num_transitions == len(resumed.buffer) == 4 * 5
    n = ft.buffer.size
    assert resumed.buffer.size == n == 4 * 6  # one successor row per trial: the observation after its last action
    for k, v in ft.buffer._arrays.items():
        np.testing.assert_allclose(resumed.buffer._arrays[k][:n], v[:n], atol=1e-6, err_msg=k)


def test_actor_ema_acts_evaluates_and_deploys_the_polyak_average(offline, tmp_path):
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    _, policy_dir = offline
    tau = 0.1
    cfg = finetune_config(policy_dir, tmp_path / "run", actor_ema=tau, total_trials=3, trajectory_length=4,
                  warmup_trajectories=0, updates_per_trajectory=5, batch_size=16, eval_every=3,
                  eval_episodes=0)  # fmt: skip
    cfg.policy.actor_lr = 3e-3
    ft = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: trial % 2 == 0))
    ft.run_trial()  # some online data; its updates move the trained actor ahead of the average
    trained0 = {k: v.clone() for k, v in ft.policy.actor.state_dict().items()}
    average0 = {k: v.clone() for k, v in ft.actors.average.state_dict().items()}
    assert any(not torch.equal(v, average0[k]) for k, v in trained0.items())
    ft.train(1)
    for k, avg in ft.actors.average.state_dict().items():  # one update: the average moves tau of the way
        torch.testing.assert_close(avg, average0[k] + tau * (ft.policy.actor.state_dict()[k] - average0[k]))
    ft.train(20)
    obs, z = ScheduledEnv(None)._obs(), ft.cem["forward"].sample(np.random.default_rng(0))
    acted = ft.act(obs, z, explore=False)  # act() outside a trial: the trained actor
    with ft.actors.acting() as policy:
        assert policy.actor is ft.actors.average
        deployed = ft.act(obs, z, explore=False)
    assert ft.policy.actor is not ft.actors.average  # swapped back
    assert not np.allclose(acted, deployed)
    # a training trial acts with the average (mean actions and no updates here, to compare exactly)
    ft.cfg.explore, ft.cfg.updates_per_trajectory = False, 0
    trial_actions, expected, z_trial = _one_trial(ft, obs)
    np.testing.assert_allclose(trial_actions, np.tile(expected, (4, 1)), atol=1e-6)
    assert not np.allclose(ft.act(obs, z_trial, explore=False), expected)
    ft.cfg.explore, ft.cfg.updates_per_trajectory = True, 5
    ft.run(progress=False)
    trained = {k: v.clone() for k, v in ft.policy.actor.state_dict().items()}
    average = {k: v.clone() for k, v in ft.actors.average.state_dict().items()}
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
    for k, v in resumed.actors.average.state_dict().items():
        assert torch.equal(v, average[k]), k
    cfg.actor_ema = 0.0
    with pytest.raises(FinetuneError, match="written with --actor_ema"):
        Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))


def test_explore_warmup_samples_the_warm_up_trials_then_acts_with_the_mean(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    cfg = finetune_config(policy_dir, tmp_path / "run", explore=False, explore_warmup=True, warmup_trajectories=3,
                          updates_per_trajectory=0, total_trials=5, trajectory_length=4, eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda t, d: False))
    assert [ft.explores(t) for t in range(5)] == [True, True, True, False, False]
    obs = ScheduledEnv(None)._obs()
    for trial in range(5):
        acted, mean, _ = _one_trial(ft, obs)
        # the observation never changes here, so a mean-action trial repeats one action
        assert np.allclose(acted, np.tile(mean, (4, 1)), atol=1e-6) == (trial >= 3), trial
    # --explore=true samples every trial, whatever explore_warmup says
    ft.cfg.explore = True
    assert all(ft.explores(t) for t in range(5))


def test_explore_after_failures_samples_the_retries_until_a_success_or_a_reset(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.practice import failures_in_a_row

    _, policy_dir = offline
    wins = {3, 8}  # trial 0 and trial 6 start with a person's reset (every 6)
    cfg = finetune_config(policy_dir, tmp_path / "run", explore=False, explore_after_failures=2,
                          warmup_trajectories=100, updates_per_trajectory=0, total_trials=11, external_reset_every=6,
                          trajectory_length=4, eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda t, d: t in wins))
    obs = ScheduledEnv(None)._obs()
    sampled = []
    for _ in range(11):
        acted, mean, _ = _one_trial(ft, obs)
        # the observation never changes here, so a mean-action trial repeats one action
        sampled.append(not np.allclose(acted, np.tile(mean, (4, 1)), atol=1e-6))
    # trials 0-1 fail (0 in a row, then 1): mean; 2-3 follow 2 and 3 failures: sampled; 3 succeeds, so 4-5 act
    # with the mean (0, 1 failures); 6 starts with a reset: mean; 7 follows 1 failure: mean; 8 follows 2: sampled
    # and succeeds; 9-10 follow 0 and 1: mean
    assert sampled == [False, False, True, True, False, False, False, False, True, False, False]
    assert [h["success"] for h in ft.state.history] == [t in wins for t in range(11)]
    assert failures_in_a_row(ft.state.history) == 2
    # --explore=true samples every trial, whatever explore_after_failures says
    ft.cfg.explore = True
    assert ft.explores(11, fresh_scene=True)
    with pytest.raises(ValueError, match="explore_after_failures cannot be negative"):
        finetune_config(policy_dir, tmp_path / "bad", explore_after_failures=-1)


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

    ft = Finetuner(finetune_config(policy_dir, tmp_path / "run", eval_episodes=4), env=ScheduledEnv(lambda t, d: False),
                   eval_env=EvalEnv(lambda t, d: False))  # fmt: skip
    both = ft.evaluate()
    assert (both["forward_success"], both["backward_success"]) == (0.75, 0.25)
    forward_only = ft.evaluate(("forward",))
    assert forward_only["forward_success"] == 0.75 and "backward_success" not in forward_only
    assert ft.eval_env.steps == 3 * 4 * ft.cfg.trajectory_length  # 4 episodes per direction run, no more


def test_demos_start_the_forward_mixture_at_their_task_vector(offline, tmp_path):
    from lerobot_ariel.online.config import DatasetSpec
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner

    prior, policy_dir = offline
    cfg = finetune_config(policy_dir, tmp_path / "run", prior=DatasetSpec(root=prior), demos=DatasetSpec(root=prior),
                  eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda t, d: False))
    q_f, q_b = ft.cem["forward"], ft.cem["backward"]
    demo_task = ft.tasks.index("put the duck in the bowl")
    assert len(q_f.weights) == 1 and np.argmax(q_f.means[0]) == demo_task and q_f.means[0].max() == 1.0
    assert len(q_b.weights) == len(ft.tasks)  # the reset skill still starts from every prior task
    assert ft.prior_batch == round(0.3 * cfg.batch_size)
    other = tmp_path / "other_demos"
    collect_tiny(other, "lego_on_plate", 1, 3, "local/other_demos", 1, "--with_images=false")
    cfg = finetune_config(policy_dir, tmp_path / "run2", demos=DatasetSpec(root=other), eval_episodes=0)
    with pytest.raises(FinetuneError, match="not among the policy's tasks"):
        Finetuner(cfg, env=ScheduledEnv(lambda t, d: False))


def test_end_to_end_cli_then_lerobot_eval_on_the_final_policy(offline, tmp_path):
    prior, policy_dir = offline
    out = tmp_path / "ft"
    res = run_cli("ariel-finetune", *ft_args(policy_dir, prior, out, "--total_trials=8", "--eval_every=4",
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


def test_a_set_up_step_that_fails_releases_the_worlds_and_the_run_folder(offline, tmp_path):
    """Set-up is a sequence of steps (folder, policy, worlds, data, task vectors); one failing after the worlds are
    open closes them (a robot parks there) and frees the run folder, removed when nothing else was written."""
    from lerobot_ariel.online.config import FinetuneError
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    closed = []

    class Tracked(ScheduledEnv):
        def close(self):
            closed.append(self)

    env, eval_env = Tracked(lambda t, d: False), Tracked(lambda t, d: False)
    bad_prior = tmp_path / "not_a_dataset"
    bad_prior.mkdir()
    cfg = finetune_config(policy_dir, tmp_path / "run", total_trials=2, eval_episodes=0,
                          prior=type("P", (), {"root": bad_prior})())  # fmt: skip
    with pytest.raises(FinetuneError, match="is not a LeRobotDataset"):
        Finetuner(cfg, env=env, eval_env=eval_env)
    assert closed == [env, eval_env]
    assert not (tmp_path / "run").exists()  # only its lock had been written
    cfg = finetune_config(policy_dir, tmp_path / "run", total_trials=2, eval_episodes=0)
    assert Finetuner(cfg, env=Tracked(lambda t, d: False)).state.trial == 0  # the folder is free for the next run


def test_bad_inputs_give_one_clear_error(offline, tmp_path):
    prior, policy_dir = offline
    res = run_cli("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "a")[1:], "--total_trials=1")
    assert res.returncode != 0 and "--policy.path" in res.stderr
    bad_task = [a if not a.startswith("--env.task") else "--env.task=duck_out_of_box" for a in
                ft_args(policy_dir, prior, tmp_path / "b")]  # fmt: skip
    res = run_cli_warm("ariel-finetune", *bad_task, "--total_trials=1")
    assert res.returncode != 0 and "backward task" in res.stderr and "duck_in_box" in res.stderr
    (tmp_path / "c" / "online_data_pending").mkdir(parents=True)
    (tmp_path / "c" / "online_data_pending" / "00000000.npz").write_bytes(b"someone's")
    res = run_cli_warm("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "c"), "--resume=true")
    assert res.returncode != 0 and "not a run this can resume" in res.stderr
    assert (tmp_path / "c" / "online_data_pending" / "00000000.npz").read_bytes() == b"someone's"
    res = run_cli_warm("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "d"), "--prior_fraction=2")
    assert res.returncode != 0 and "prior_fraction must be in [0, 1]" in res.stderr
    res = run_cli_warm("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "e"), "--explore_std_scale=1.5")
    assert res.returncode != 0 and "explore_std_scale" in res.stderr  # removed: it did not help (RESULTS.md)
    res = run_cli_warm("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "g"), "--actor_anchor=-0.5")
    assert res.returncode != 0 and "actor_anchor must be >= 0" in res.stderr
    res = run_cli_warm("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "h"), "--actor_ema=1")
    assert res.returncode != 0 and "actor_ema must be in [0, 1)" in res.stderr
