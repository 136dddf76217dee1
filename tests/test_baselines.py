"""The paper's baselines as configurations of the one online loop (``--method``, ``--from_scratch``), the
reserved task indices they fine-tune (``--policy.extra_tasks``), and the presets (``--preset``)."""

import json

import numpy as np
import pytest
import torch
from _cli import run_cli
from _finetune import ScheduledEnv, finetune_config, ft_args

from lerobot_ariel.online.config import FinetuneError

FWD, BWD = "put the duck in the box", "take the duck out of the box"


def _small(**kw):
    base = dict(trajectory_length=3, warmup_trajectories=1, updates_per_trajectory=2, batch_size=8, eval_episodes=0,
                eval_every=4, dataset_flush_every=2)  # fmt: skip
    return {**base, **kw}


def test_extra_tasks_are_reserved_indices_with_their_directions(offline_reserved):
    cfg = json.loads((offline_reserved[1] / "config.json").read_text())
    assert cfg["tasks"] == ["put the duck in the bowl", "take the duck out of the bowl", FWD, BWD]
    assert cfg["task_directions"] == ["forward", "backward", "forward", "backward"]


def test_fixed_task_fine_tunes_the_reserved_index_and_never_searches(offline_reserved, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    prior, policy_dir = offline_reserved
    env = ScheduledEnv(lambda trial, d: trial % 3 == 1)
    cfg = finetune_config(policy_dir, tmp_path / "run", prior=type("P", (), {"root": prior}), method="fixed_task",
                          total_trials=8, **_small())  # fmt: skip
    ft = Finetuner(cfg, env=env)
    before = [p.detach().clone() for p in ft.policy.actor.parameters()]
    st = ft.run(progress=False)
    assert [h["z_task"] for h in st.history] == [FWD if h["direction"] == "forward" else BWD for h in st.history]
    assert not any(h["refit"] for h in st.history)
    assert {h["direction"] for h in st.history} == {"forward", "backward"}  # it switches on success, as ARIEL
    assert st.updates == 2 * 7
    assert any(not torch.equal(a, b) for a, b in zip(before, ft.policy.actor.parameters(), strict=True))
    final = json.loads((tmp_path / "run" / "final" / "pretrained_model" / "config.json").read_text())
    assert FWD not in final["task_embeddings"]  # the fixed index is its own one-hot
    saved = json.loads((tmp_path / "run" / "loop_state.json").read_text())["cem"]["forward"]
    assert saved["fixed"] == [0.0, 0.0, 1.0, 0.0]


def test_fixed_task_without_a_reserved_index_says_how_to_train_one(offline, tmp_path):
    prior, policy_dir = offline
    res = run_cli("ariel-finetune", *ft_args(policy_dir, prior, tmp_path / "r"), "--method=fixed_task")
    assert res.returncode != 0 and "Traceback" not in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("ariel-finetune: error:") and "--policy.extra_tasks" in last and FWD in last


def test_r3l_alternates_every_trial_and_trains_a_perturbation_agent_on_novelty(offline_reserved, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    prior, policy_dir = offline_reserved
    env = ScheduledEnv(lambda trial, d: trial == 2)  # one success: R3L's order does not depend on it
    cfg = finetune_config(policy_dir, tmp_path / "run", prior=type("P", (), {"root": prior}), method="r3l",
                          total_trials=8, **_small())  # fmt: skip
    ft = Finetuner(cfg, env=env)
    assert ft.method.name == "r3l" and ft._controller("backward") is ft.method.perturbation.policy
    assert ft._controller("forward") is ft.policy
    pert_before = [p.detach().clone() for p in ft.method.perturbation.policy.actor.parameters()]
    st = ft.run(progress=False)
    assert [h["direction"] for h in st.history] == ["forward", "backward"] * 4
    assert all(h["z_task"] == FWD for h in st.history if h["direction"] == "forward")
    after = ft.method.perturbation.policy.actor.parameters()
    assert any(not torch.equal(a, b) for a, b in zip(pert_before, after, strict=True))
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    novelty = [r["perturbation_novelty"] for r in rows if "perturbation_novelty" in r]
    assert novelty and all(0.0 <= v <= 1.0 for v in novelty)
    # the checkpoint holds the second agent; a resumed run gets it back exactly
    cfg2 = finetune_config(policy_dir, tmp_path / "run", prior=type("P", (), {"root": prior}), method="r3l",
                           total_trials=8, resume=True, **_small())  # fmt: skip
    ft2 = Finetuner(cfg2, env=ScheduledEnv(lambda trial, d: False))
    saved, loaded = ft.method.perturbation.policy.state_dict(), ft2.method.perturbation.policy.state_dict()
    pairs = zip(saved.values(), loaded.values(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    # resuming it as another method is refused in one line
    cfg3 = finetune_config(policy_dir, tmp_path / "run", prior=type("P", (), {"root": prior}), method="ariel",
                           total_trials=8, resume=True, **_small())  # fmt: skip
    with pytest.raises(FinetuneError, match="own --method"):
        Finetuner(cfg3, env=ScheduledEnv(lambda trial, d: False))


def test_rnd_novelty_falls_where_the_predictor_has_been_trained(offline_reserved):
    from lerobot_ariel.online.r3l import RNDNovelty
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    torch.manual_seed(0)
    policy = ARIELPolicy.from_pretrained(offline_reserved[1])
    rnd = RNDNovelty(policy, lr=1e-3)
    flat_dim = rnd.predictor.trunk.layers[0].in_features if hasattr(rnd.predictor.trunk, "layers") else None
    dim = flat_dim or next(m for m in rnd.predictor.modules() if isinstance(m, torch.nn.Linear)).in_features
    seen, unseen = torch.zeros(64, dim), torch.full((64, dim), 3.0)
    start = rnd.errors(None, seen).mean().item()
    for _ in range(300):
        rnd.update(None, seen)
    assert rnd.errors(None, seen).mean().item() < 0.1 * start
    assert rnd.errors(None, unseen).mean().item() > 10 * rnd.errors(None, seen).mean().item()
    r = rnd.reward(None, torch.cat([seen, unseen]))
    assert r.min() >= 0 and r.max() <= 1 and r[64:].mean() > r[:64].mean()


def test_from_scratch_starts_from_fresh_weights_without_prior_data(offline_reserved, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    prior, policy_dir = offline_reserved
    cfg = finetune_config(policy_dir, tmp_path / "run", method="fixed_task", from_scratch=True, total_trials=2,
                          **_small())  # fmt: skip
    assert cfg.actor_anchor == 0.0  # nothing offline to anchor to
    assert cfg.explore is True  # a random actor's mean explores nothing
    ft = Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False))
    offline_policy = ARIELPolicy.from_pretrained(policy_dir)
    assert ft.prior is None and ft.prior_batch == 0
    assert not torch.equal(next(ft.policy.actor.parameters()), next(offline_policy.actor.parameters()))
    with pytest.raises(FinetuneError, match="without prior data"):
        finetune_config(policy_dir, tmp_path / "r2", prior=type("P", (), {"root": prior}), from_scratch=True)


def test_presets_fill_the_stabilisers_and_explicit_flags_win(offline, tmp_path):
    _, policy_dir = offline
    default = finetune_config(policy_dir, tmp_path / "a")
    # the default: the stabilisers, mean actions in the training trials, the TD advantage (README "What the
    # updates add"), over a checkpoint trained with the paper's Q advantage
    assert json.loads((policy_dir / "config.json").read_text())["advantage"] == "q"
    got = (default.actor_anchor, default.actor_ema, default.explore, default.policy.advantage)
    assert got == (1.0, 0.005, False, "td")
    paper = finetune_config(policy_dir, tmp_path / "b", preset="paper")
    assert (paper.actor_anchor, paper.actor_ema, paper.explore, paper.policy.advantage) == (0.0, 0.0, True, "q")
    mixed = finetune_config(policy_dir, tmp_path / "c", preset="paper", actor_ema=0.01, explore=False,
                            policy={"advantage": "td"})  # fmt: skip
    assert (mixed.actor_anchor, mixed.actor_ema, mixed.explore, mixed.policy.advantage) == (0.0, 0.01, False, "td")
    explicit = finetune_config(policy_dir, tmp_path / "f", explore=True, policy={"advantage": "q"})
    assert (explicit.explore, explicit.policy.advantage) == (True, "q")
    with pytest.raises(FinetuneError, match="--preset must be one of"):
        finetune_config(policy_dir, tmp_path / "d", preset="fast")
    res = run_cli("ariel-finetune", *ft_args(policy_dir, offline[0], tmp_path / "e"), "--method=sac")
    assert res.returncode != 0 and res.stderr.strip().splitlines()[-1].startswith("ariel-finetune: error: --method")


def test_save_at_keeps_checkpoints_between_evaluations(offline, tmp_path):
    from lerobot_ariel.online.finetune import Finetuner

    _, policy_dir = offline
    cfg = finetune_config(policy_dir, tmp_path / "run", total_trials=6, save_at=[3], **_small())
    Finetuner(cfg, env=ScheduledEnv(lambda trial, d: False)).run(progress=False)
    kept = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir() if p.is_dir())
    assert kept == ["000003", "000004", "000006"]
    assert np.isfinite(json.loads((tmp_path / "run" / "summary.json").read_text())["wall_s"])


def test_a_policy_flag_that_reshapes_the_networks_is_refused_in_one_line(offline, tmp_path):
    """The critic ensemble and Cal-QL are the offline policy's: ariel-finetune cannot add critics to a checkpoint."""
    from lerobot_ariel.online.config import FinetuneConfig, FinetuneError

    prior, policy_dir = offline
    cfg = FinetuneConfig.build(policy_dir, "duck_in_box", tmp_path / "a", prior_root=prior, policy={"calql_alpha": 1.0,
                               "target_subset": 2, "num_critics": 2})  # fmt: skip
    assert cfg.policy.calql_alpha == 1.0 and cfg.policy.target_subset == 2  # losses, not shapes: allowed
    for key, value in (("num_critics", 10), ("critic_layer_norm", "true"), ("mlp_hidden_dims", "[64,64]")):
        with pytest.raises(FinetuneError, match=rf"^--policy\.{key}=.* changes the networks .* train the offline"):
            FinetuneConfig.build(policy_dir, "duck_in_box", tmp_path / "b", policy={key: value})
