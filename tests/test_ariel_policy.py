"""The `ariel` policy in process: config defaults, the paper's CNN, the AWAC update, task conditioning,
action selection, saving and loading, and clear errors for what it cannot take."""

import math
from types import SimpleNamespace

import pandas as pd
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_ariel.policies.ariel import ARIELConfig, ARIELConfigError, ARIELPolicy, UnknownTaskError
from lerobot_ariel.policies.ariel.modeling_ariel import adopt_dataset
from lerobot_ariel.policies.ariel.networks import ConvEncoder, random_crop

TASKS = ["put the duck in the bowl", "take the duck out of the bowl", "put the cube in the box"]
STATE, ENV, IMAGE = "observation.state", "observation.environment_state", "observation.images.top"


def _features(image_size: int | None = 48) -> dict:
    feats = {STATE: PolicyFeature(FeatureType.STATE, (16,)), ENV: PolicyFeature(FeatureType.ENV, (28,))}
    if image_size:
        feats[IMAGE] = PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size))
    return feats


def _config(encoder="mlp", image_size=48, **kw) -> ARIELConfig:
    return ARIELConfig(
        encoder=encoder,
        input_features=_features(image_size),
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
        tasks=list(TASKS),
        device="cpu",
        push_to_hub=False,
        **kw,
    )


def _batch(b=8, image_size=48, with_next=True, tasks=None) -> dict:
    t = (b, 2) if with_next else (b,)
    batch = {
        STATE: torch.randn(*t, 16),
        ENV: torch.randn(*t, 28),
        IMAGE: torch.rand(*t, 3, image_size, image_size),
        "action": torch.rand(b, 7) * 2 - 1,
        "next.reward": (torch.rand(b) > 0.5).float(),
        "next.done": torch.zeros(b, dtype=torch.bool),
        "task": tasks or [TASKS[i % len(TASKS)] for i in range(b)],
    }
    if with_next:
        pad = torch.zeros(b, 2, dtype=torch.bool)
        pad[-1, 1] = True  # the last frame of an episode: no s'
        for k in (STATE, ENV, IMAGE):
            batch[f"{k}_is_pad"] = pad
    return batch


def test_defaults_are_the_papers():
    cfg = ARIELConfig(device="cpu")
    assert (cfg.discount, cfg.beta, cfg.clip_score, cfg.tau) == (0.9666, 0.01, 0.5, 5e-3)
    assert (cfg.actor_lr, cfg.critic_lr, cfg.actor_weight_decay, cfg.alpha) == (3e-4, 3e-4, 1e-4, 0.0)
    assert not hasattr(cfg, "batch_size_per_task")  # the online sampler's meta batch is buffer.META_BATCH_TASKS
    assert cfg.encoder == "cnn" and cfg.conv_channels == [16, 16, 16] and cfg.pool_sizes == [2, 2, 1]
    assert cfg.hidden_dims == [1024, 512, 256] and cfg.crop_pad == 4
    assert cfg.target_reduce == "mean" and cfg.use_robot_state and not cfg.mask_terminals
    assert cfg.observation_delta_indices == [0, 1]


@pytest.mark.parametrize("size, flat", [(48, 2304), (64, 4096), (128, 16384)])
def test_cnn_is_the_papers_at_each_image_size(size, flat):
    enc = ConvEncoder(size, [16, 16, 16], 3, [2, 2, 1], crop_pad=4)
    convs = [m for m in enc.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size, c.stride, c.padding) for c in convs] == [
        (3, 16, (3, 3), (1, 1), (1, 1)),
        (16, 16, (3, 3), (1, 1), (1, 1)),
        (16, 16, (3, 3), (1, 1), (1, 1)),
    ]
    assert enc.out_dim == flat
    enc.eval()
    assert enc(torch.rand(2, 3, size, size)).shape == (2, flat)
    policy = ARIELPolicy(_config("cnn", image_size=size))
    first_fc = policy.q1.trunk.body[0]
    # conv features + robot state (16) + task one-hot (3) + action (7) meet at the first FC layer
    assert (first_fc.in_features, first_fc.out_features) == (flat + 16 + 3 + 7, 1024)
    assert [m.out_features for m in policy.actor.net.trunk.modules() if isinstance(m, torch.nn.Linear)] == [
        1024,
        512,
        256,
        7,
    ]
    assert policy.q1.trunk.head.weight.abs().max() <= 1e-4 and policy.actor.net.trunk.head.weight.abs().max() <= 1e-3


def test_random_crop_shifts_each_sample_within_the_pad():
    torch.manual_seed(0)
    img = torch.arange(48 * 48, dtype=torch.float32).reshape(1, 1, 48, 48).repeat(64, 3, 1, 1)
    out = random_crop(img, pad=4)
    assert out.shape == img.shape
    # the centre pixel moves by at most 4 in each direction, differently across samples
    centre = out[:, 0, 24, 24]
    dy, dx = (centre // 48) - 24, (centre % 48) - 24
    assert dy.abs().max() <= 4 and dx.abs().max() <= 4
    assert len({(int(a), int(b)) for a, b in zip(dy, dx, strict=True)}) > 10
    assert torch.equal(random_crop(img, pad=0), img)


@pytest.mark.parametrize("encoder", ["mlp", "cnn"])
def test_forward_gives_finite_losses_and_logs(encoder):
    torch.manual_seed(0)
    policy = ARIELPolicy(_config(encoder))
    loss, info = policy.forward(_batch())
    assert torch.isfinite(loss)
    for key in ("critic_loss", "policy_loss", "q1", "q2", "q_target", "advantage", "weight_max", "weight_ess"):
        assert math.isfinite(info[key]), key
    assert info["valid_next"] == pytest.approx(7 / 8)
    assert info["action_std"] == pytest.approx(math.exp(-3.0), rel=1e-5)  # -6 + 6 * sigmoid(0)


def test_one_summed_loss_gives_each_network_its_own_gradient():
    """Actor gradients come only from the policy loss, critic gradients only from the critic loss: so
    lerobot-train's single backward and optimizer step is the same update as AWAC's separate ones."""
    torch.manual_seed(0)
    policy = ARIELPolicy(_config("mlp"))
    batch = _batch()
    torch.manual_seed(1)
    loss, info = policy.forward(batch)
    loss.backward()
    grads = {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}
    assert not any(n.startswith(("q1_target", "q2_target")) for n in grads)

    policy.zero_grad()
    torch.manual_seed(1)
    from lerobot_ariel.policies.ariel import awac_losses as L

    image, flat = policy._inputs(batch, 0)
    mean, log_std = policy.actor(image, flat)
    q_in = torch.cat([flat, batch["action"]], -1)
    with torch.no_grad():
        q1, q2 = policy.q1(image, q_in).squeeze(-1), policy.q2(image, q_in).squeeze(-1)
        m_in = torch.cat([flat, mean], -1)
        adv = L.advantage(q1, q2, policy.q1(image, m_in).squeeze(-1), policy.q2(image, m_in).squeeze(-1))
        w = L.awac_weights(adv, 0.01, 0.5)
    L.policy_loss(L.gaussian_log_prob(batch["action"], mean, log_std), w).backward()
    for name, p in policy.actor.named_parameters():
        assert torch.allclose(grads[f"actor.{name}"], p.grad, atol=1e-6), name
    assert info["policy_loss"] == pytest.approx(
        L.policy_loss(L.gaussian_log_prob(batch["action"], mean, log_std), w).item(), rel=1e-5
    )


def test_update_moves_targets_by_tau():
    policy = ARIELPolicy(_config("mlp", tau=0.25))
    with torch.no_grad():
        for p in policy.q1.parameters():
            p.add_(1.0)
    before = [p.clone() for p in policy.q1_target.parameters()]
    policy.update()
    for b, p, t in zip(before, policy.q1.parameters(), policy.q1_target.parameters(), strict=True):
        assert torch.allclose(t, b + 0.25 * (p - b))
    assert all(not p.requires_grad for p in policy.q1_target.parameters())


def test_optimizer_groups_carry_the_papers_rates_and_decay():
    policy = ARIELPolicy(_config("mlp"))
    actor, critic = policy.get_optim_params()
    assert (actor["lr"], actor["weight_decay"], critic["lr"], critic["weight_decay"]) == (3e-4, 1e-4, 3e-4, 0.0)
    n_actor = sum(p.numel() for p in actor["params"])
    assert n_actor == sum(p.numel() for p in policy.actor.parameters())
    assert sum(p.numel() for p in critic["params"]) == sum(p.numel() for p in policy.q1.parameters()) * 2


def test_task_conditioning_one_hot_and_embedding():
    policy = ARIELPolicy(_config("mlp"))
    z = policy.task_vectors({"task": [TASKS[2], TASKS[0]], STATE: torch.zeros(2, 16)}, None)
    assert torch.equal(z, torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    z = policy.task_vectors({"task": TASKS[1], STATE: torch.zeros(3, 16)}, None)  # rollout: one string
    assert z.shape == (3, 3) and torch.equal(z[:, 1], torch.ones(3))
    emb = torch.tensor([[0.2, 0.5, 0.3]])
    obs = {STATE: torch.zeros(1, 16), ENV: torch.zeros(1, 28), "observation.task_embedding": emb, "task": "anything"}
    assert torch.equal(policy.task_vectors(obs, None), emb)
    a_emb = policy.select_action(obs)
    a_onehot = policy.select_action({STATE: torch.zeros(1, 16), ENV: torch.zeros(1, 28), "task": TASKS[0]})
    assert a_emb.shape == a_onehot.shape == (1, 7)


def test_unknown_task_names_the_known_ones():
    policy = ARIELPolicy(_config("mlp"))
    with pytest.raises(UnknownTaskError, match="put the duck in the bowl; take the duck out of the bowl"):
        policy.select_action({STATE: torch.zeros(1, 16), ENV: torch.zeros(1, 28), "task": ["put the pot on fire"]})
    with pytest.raises(ARIELConfigError, match="3 \\(one per prior task\\)"):
        policy.select_action(
            {STATE: torch.zeros(1, 16), ENV: torch.zeros(1, 28), "observation.task_embedding": torch.zeros(1, 5)}
        )


def test_select_action_mean_by_default_sampling_when_asked():
    torch.manual_seed(0)
    policy = ARIELPolicy(_config("cnn"))
    obs = {k: v for k, v in _batch(4, with_next=False).items() if k.startswith("observation") or k == "task"}
    a1, a2 = policy.select_action(obs), policy.select_action(obs)
    assert torch.equal(a1, a2) and a1.abs().max() <= 1.0
    s1, s2 = policy.select_action(obs, sample=True), policy.select_action(obs, sample=True)
    assert not torch.equal(s1, s2)
    assert (s1 - a1).abs().max() < 0.05 * 6  # std ~0.05 at init
    policy.config.sample_actions = True
    assert not torch.equal(policy.select_action(obs), a1)


def test_wrong_image_size_at_inference_says_what_to_do():
    policy = ARIELPolicy(_config("cnn", image_size=48))
    obs = {k: v for k, v in _batch(2, image_size=64, with_next=False).items() if k != "action"}
    with pytest.raises(ARIELConfigError, match="built for \\(3, 48, 48\\).*--env.image_size=48"):
        policy.select_action(obs)


def test_missing_input_says_which_obs_type():
    policy = ARIELPolicy(_config("mlp"))
    with pytest.raises(ARIELConfigError, match="observation.environment_state.*--env.obs_type=state"):
        policy.select_action({STATE: torch.zeros(1, 16), "task": TASKS[0]})


def test_save_and_load_round_trip(tmp_path):
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.processor import PolicyProcessorPipeline

    torch.manual_seed(0)
    cfg = _config("mlp")
    policy = ARIELPolicy(cfg)
    for p in policy.parameters():
        p.data.normal_()
    stats = {
        STATE: {"mean": torch.randn(16), "std": torch.rand(16) + 0.5},
        ENV: {"mean": torch.randn(28), "std": torch.rand(28) + 0.5},
        "action": {"mean": torch.zeros(7), "std": torch.ones(7)},
    }
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)

    loaded = ARIELPolicy.from_pretrained(tmp_path)
    assert loaded.config.tasks == TASKS
    pre2 = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    raw = {STATE: torch.randn(16), ENV: torch.randn(28), "task": TASKS[1]}
    out1 = policy.select_action(pre(dict(raw)))
    out2 = loaded.select_action(pre2(dict(raw)))
    assert torch.allclose(out1, out2)
    for (n1, p1), (_, p2) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(p1, p2), n1


def _meta(features: dict, tasks: list[str], root="/nonexistent"):
    return SimpleNamespace(
        repo_id="local/x",
        root=root,
        features=features,
        tasks=pd.DataFrame({"task_index": range(len(tasks))}, index=pd.Index(tasks, name="task")),
    )


def test_dataset_checks():
    full = {"next.reward": {}, "next.done": {}, STATE: {}}
    cfg = ARIELConfig(device="cpu")
    adopt_dataset(cfg, _meta(full, TASKS))
    assert cfg.tasks == TASKS
    with pytest.raises(ARIELConfigError, match="has no next.reward.*label-rewards"):
        adopt_dataset(ARIELConfig(device="cpu"), _meta({"next.done": {}}, TASKS))
    with pytest.raises(ARIELConfigError, match="tasks the policy does not know: put the teddy bear in the tray"):
        adopt_dataset(ARIELConfig(device="cpu", tasks=TASKS), _meta(full, [*TASKS, "put the teddy bear in the tray"]))


def test_config_errors():
    with pytest.raises(ARIELConfigError, match="built for 64x64 images but observation.images.top is 48x48"):
        ARIELPolicy(_config_with_size(64))
    with pytest.raises(ARIELConfigError, match="encoder must be one of"):
        ARIELConfig(encoder="resnet", device="cpu")
    with pytest.raises(ARIELConfigError, match="target_reduce"):
        ARIELConfig(target_reduce="max", device="cpu")
    with pytest.raises(ARIELConfigError, match="--policy.encoder=mlp"):
        ARIELPolicy(_config("cnn", image_size=None))


def _config_with_size(size: int) -> ARIELConfig:
    cfg = _config("cnn", image_size=48)
    cfg.image_size = size
    return cfg


def test_rollout_embedding_and_mode_are_handled():
    policy = ARIELPolicy(_config("cnn"))
    policy.train()
    obs = {k: v for k, v in _batch(3, with_next=False).items() if k.startswith("observation")}
    obs["observation.task_embedding"] = torch.tensor([0.1, 0.8, 0.1])  # one z, unbatched
    assert policy.select_action(obs).shape == (3, 7)
    assert policy.training  # select_action does not leave the policy in eval mode
    with pytest.raises(ARIELConfigError, match="2 task strings for 3 samples"):
        policy.select_action({k: v for k, v in obs.items() if k != "observation.task_embedding"} | {"task": TASKS[:2]})


def test_loading_a_checkpoint_with_missing_weights_fails(tmp_path):
    from safetensors.torch import load_file, save_file

    policy = ARIELPolicy(_config("mlp"))
    policy.save_pretrained(tmp_path)
    weights = load_file(tmp_path / "model.safetensors")
    save_file({k: v for k, v in weights.items() if not k.startswith("q1_target")}, tmp_path / "model.safetensors")
    with pytest.raises(RuntimeError, match="q1_target"):
        ARIELPolicy.from_pretrained(tmp_path)


def test_actions_outside_the_unit_box_are_refused():
    meta = _meta({"next.reward": {}, "next.done": {}}, TASKS)
    meta.stats = {"action": {"min": [-1.0] * 6 + [0.0], "max": [1.0] * 6 + [255.0]}}
    with pytest.raises(ARIELConfigError, match="actions in \\[-1, 255\\].*rescale"):
        adopt_dataset(ARIELConfig(device="cpu"), meta)


@pytest.mark.parametrize(
    "key, bad",
    [("action", math.nan), ("next.reward", math.inf), (STATE, math.nan), (ENV, -math.inf)],
)
def test_a_non_finite_batch_is_refused_naming_the_feature(key, bad):
    policy = ARIELPolicy(_config("mlp"))
    batch = _batch()
    batch[key] = batch[key].clone()
    batch[key].view(-1)[3] = bad
    with pytest.raises(ARIELConfigError, match=f"training batch's '{key}' holds NaN or inf.*ariel-dataset validate"):
        policy.forward(batch)


def test_non_finite_dataset_statistics_are_refused_naming_the_feature():
    from lerobot_ariel.policies.ariel import make_ariel_pre_post_processors

    meta = _meta({"next.reward": {}, "next.done": {}, STATE: {}}, TASKS, root="/data/prior")
    meta.stats = {"action": {"min": [-1.0] * 7, "max": [1.0] * 7, "mean": [0.0] * 6 + [math.nan]}}
    expected = r"action holds NaN or inf \(its 'mean'.*validate --dataset.root=/data/prior`"
    with pytest.raises(ARIELConfigError, match=expected):
        adopt_dataset(ARIELConfig(device="cpu"), meta)
    # a feature the policy does not use (the CNN's robot state, when use_robot_state=False) does not matter
    meta.stats = {STATE: {"mean": torch.full((16,), math.nan)}}
    adopt_dataset(ARIELConfig(device="cpu", use_robot_state=False, input_features=_features()), meta)
    # the processor factory, given statistics without the dataset, checks them too
    stats = {STATE: {"mean": torch.zeros(16), "std": torch.full((16,), math.inf)}}
    with pytest.raises(ARIELConfigError, match=r"observation.state holds NaN or inf \(its 'std'"):
        make_ariel_pre_post_processors(_config("mlp"), dataset_stats=stats)


# ---- RLPD-style critic ensembles and Cal-QL ---------------------------------------------------------------
def test_a_critic_ensemble_with_layer_norm_and_a_random_target_subset(tmp_path):
    torch.manual_seed(0)
    policy = ARIELPolicy(_config("mlp", num_critics=10, critic_layer_norm=True, target_subset=2, tau=0.5))
    assert policy.critic_names == [f"q{i}" for i in range(1, 11)]
    assert len(policy.critics) == len(policy.target_critics) == 10
    norms = [m for m in policy.q7.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert [n.normalized_shape for n in norms] == [(256,), (256,), (256,)]  # one per hidden layer
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in policy.actor.modules())
    _, critic = policy.get_optim_params()
    assert sum(p.numel() for p in critic["params"]) == 10 * sum(p.numel() for p in policy.q1.parameters())
    # the paper's two critics keep the names (and so the checkpoints) they always had
    assert ARIELPolicy(_config("mlp")).critic_names == ["q1", "q2"]

    loss, info = policy.forward(_batch())
    loss.backward()
    assert torch.isfinite(loss) and info["q_ensemble_std"] > 0
    assert all(p.grad is not None for q in policy.critics for p in q.parameters())
    assert not any(p.grad is not None for q in policy.target_critics for p in q.parameters())
    # each update's target uses 2 of the 10 target critics: make them differ, then the target depends on which
    with torch.no_grad():
        for i, q in enumerate(policy.target_critics):
            q.trunk.head.bias.fill_(float(i))
    targets = set()
    for seed in range(6):
        torch.manual_seed(seed)
        targets.add(round(policy.forward(_batch(b=4))[1]["q_target"], 4))
    assert len(targets) > 1
    before = [p.clone() for p in policy.q10_target.parameters()]
    policy.update()
    for b, p, t in zip(before, policy.q10.parameters(), policy.q10_target.parameters(), strict=True):
        assert torch.allclose(t, b + 0.5 * (p - b))

    policy.save_pretrained(tmp_path / "m")
    loaded = ARIELPolicy.from_pretrained(tmp_path / "m")
    assert loaded.config.num_critics == 10 and loaded.config.critic_layer_norm
    for a, b in zip(policy.state_dict().values(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_calql_takes_each_frames_monte_carlo_return_from_the_batch_or_the_datasets_table():
    policy = ARIELPolicy(_config("mlp", calql_alpha=1.0, calql_horizon=5))
    assert policy.mc_return_table is None  # made without a dataset: online batches bring their own returns
    b = _batch(b=4)
    b["mc_return"] = torch.tensor([1.0, 2.0, 3.0, 4.0])
    reward, mc = policy._rewards(b)
    torch.testing.assert_close(mc, b["mc_return"])
    torch.testing.assert_close(reward, b["next.reward"])
    loss, info = policy.forward(b)
    assert torch.isfinite(loss) and info["calql_penalty"] != 0.0
    # under lerobot-train: the table read from the dataset, at the batch's global frame index
    policy.mc_return_table = torch.tensor([0.0, 0.5, 1.5, 2.5, 9.0])
    b2 = _batch(b=3)
    b2["index"] = torch.tensor([4, 0, 2])
    torch.testing.assert_close(policy._rewards(b2)[1], torch.tensor([9.0, 0.0, 1.5]))
    assert "mc_return_table" not in policy.state_dict()  # data, not weights: checkpoints stay as they were
    policy.mc_return_table = None
    with pytest.raises(ARIELConfigError, match="Monte-Carlo return"):
        policy.forward(_batch(b=4))


def test_calql_keeps_q_of_untaken_actions_below_the_data_actions():
    """On a toy dataset (one action per state, reward 0, a Monte-Carlo return of 0), Q of actions the data never
    took drifts with plain AWAC critics but Cal-QL pushes it below Q of the data's actions."""
    gaps = {}
    for alpha in (0.0, 5.0):
        torch.manual_seed(0)
        policy = ARIELPolicy(_config("mlp", calql_alpha=alpha, mlp_hidden_dims=[64, 64], critic_lr=1e-3))
        opt = torch.optim.Adam([p for q in policy.critics for p in q.parameters()], lr=1e-3)
        batch = _batch(b=64)
        batch["action"] = torch.full((64, 7), 0.5)
        batch["next.reward"] = torch.zeros(64)
        batch["mc_return"] = torch.zeros(64)
        for _ in range(150):
            loss, _ = policy.forward(batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
            policy.update()
        untaken = dict(batch, action=torch.rand(64, 7) * 2 - 1)
        q_data = policy.critic_estimates(batch)["q"].mean().item()
        q_other = policy.critic_estimates(untaken)["q"].mean().item()
        gaps[alpha] = q_data - q_other
    assert gaps[5.0] > gaps[0.0] + 0.1, gaps


def test_the_td_advantage_weights_actions_by_the_value_they_lead_to(monkeypatch):
    """--policy.advantage=td: the actor's weights follow r + gamma V(s') - V(s), not Q(s, a) - V(s)."""
    from lerobot_ariel.policies.ariel import awac_losses as L

    torch.manual_seed(0)
    policy = ARIELPolicy(_config("mlp", advantage="td", beta=1.0, clip_score=None))
    batch = _batch(b=8)
    image, flat = policy._inputs(batch, 0)
    next_image, next_flat = policy._inputs(batch, 1)
    with torch.no_grad():
        mean, _ = policy.actor(None, flat)
        next_mean, _ = policy.actor(None, next_flat)
        v = torch.minimum(*[q(None, torch.cat([flat, mean], -1)).squeeze(-1) for q in policy.critics])
        v2 = torch.minimum(*[q(None, torch.cat([next_flat, next_mean], -1)).squeeze(-1) for q in policy.critics])
        q_data = [q(None, torch.cat([flat, batch["action"]], -1)).squeeze(-1) for q in policy.critics]
        q_adv = torch.minimum(*q_data) - v
        expect = torch.where(policy._has_next(batch), batch["next.reward"] + 0.9666 * v2 - v, q_adv)
    captured, real = {}, L.awac_weights

    def spy(adv, beta, clip):
        captured["adv"] = adv
        return real(adv, beta, clip)

    monkeypatch.setattr(L, "awac_weights", spy)
    policy.forward(batch)
    torch.testing.assert_close(captured["adv"], expect)
    with pytest.raises(ARIELConfigError, match="policy.advantage must be one of"):
        _config("mlp", advantage="gae")
