"""The stronger online phase's critics end to end: trained offline by the stock lerobot-train (RLPD's ensemble with
LayerNorm, Cal-QL's penalty with its Monte-Carlo floor), then fine-tuned by ariel-finetune's one loop."""

import re

import numpy as np
import pytest
import torch
from _cli import run_cli
from _finetune import ScheduledEnv, finetune_config

FLAGS = {
    "rlpd": ["--policy.num_critics=10", "--policy.critic_layer_norm=true", "--policy.target_subset=2",
             "--policy.advantage_reduce=mean"],
    "calql": ["--policy.calql_alpha=1.0", "--policy.calql_horizon=5"],
}  # fmt: skip


@pytest.fixture(scope="module")
def policies(offline, tmp_path_factory):
    prior, _ = offline
    base = tmp_path_factory.mktemp("critics")
    out = {}
    for name, flags in FLAGS.items():
        res = run_cli(
            "lerobot-train", "--policy.type=ariel", "--policy.device=cpu", "--policy.push_to_hub=false",
            "--policy.encoder=mlp", "--policy.mlp_hidden_dims=[32,32]", "--num_workers=0", "--wandb.enable=false",
            "--batch_size=8", "--steps=3", "--save_freq=3", "--log_freq=1", "--dataset.repo_id=local/ft_prior",
            f"--dataset.root={prior}", f"--output_dir={base / name}", *flags,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr[-3000:]
        out[name] = (base / name / "checkpoints" / "last" / "pretrained_model", res.stdout + res.stderr)
    return out


def test_calql_trains_under_lerobot_train_with_the_datasets_returns(policies):
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    path, log = policies["calql"]
    penalties = [float(v) for v in re.findall(r"calql_penalty:(-?[\d.]+)", log)]
    assert len(penalties) == 3 and all(p != 0.0 for p in penalties), log[-2000:]  # the penalty was on every step
    policy = ARIELPolicy.from_pretrained(path)
    assert policy.config.calql_alpha == 1.0 and policy.mc_return_table is None  # the table is the dataset's


def test_calql_fine_tunes_with_each_online_frames_return(policies, offline, tmp_path):
    from lerobot_ariel.online.config import DatasetSpec
    from lerobot_ariel.online.finetune import Finetuner

    prior, _ = offline
    path, _ = policies["calql"]
    cfg = finetune_config(path, tmp_path / "run", prior=DatasetSpec(root=prior), total_trials=4, trajectory_length=5,
                          warmup_trajectories=1, updates_per_trajectory=2, batch_size=16, eval_episodes=0)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: trial % 2 == 0))
    rows = [ft.run_trial() for _ in range(4)]
    trained = [r for r in rows if "calql_penalty" in r]
    assert len(trained) == 3 and all(r["calql_penalty"] != 0.0 for r in trained), rows  # trials 1-3 update
    # the successful trials' labels reach the buffer's returns: the last frame's reward, discounted back
    b = ft.buffer.sample(64, np.random.default_rng(0))
    assert b["mc_return"].max() > 0 and np.all(b["mc_return"] >= b["next.reward"] - 1e-6)


def test_an_rlpd_ensemble_fine_tunes_every_critic(policies, offline, tmp_path):
    from lerobot_ariel.online.config import DatasetSpec
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    prior, _ = offline
    path, _ = policies["rlpd"]
    offline_policy = ARIELPolicy.from_pretrained(path)
    assert len(offline_policy.critics) == 10
    cfg = finetune_config(path, tmp_path / "run", prior=DatasetSpec(root=prior), total_trials=3, trajectory_length=5,
                          warmup_trajectories=1, updates_per_trajectory=4, batch_size=16, eval_episodes=0,
                          prior_fraction=0.5)  # fmt: skip
    ft = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: True))
    for _ in range(3):
        ft.run_trial()
    assert ft.state.updates == 8 and ft.prior_batch == 8  # symmetric batches: half prior, half online
    for name in ft.policy.critic_names:
        before, after = getattr(offline_policy, name).state_dict(), getattr(ft.policy, name).state_dict()
        assert any(not torch.equal(before[k], after[k]) for k in before), name
