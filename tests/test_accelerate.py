"""The `ariel` policy trained by LeRobot's stock lerobot-train on several processes (accelerate launch, DDP over
gloo on CPU): the same update as one process on the whole batch, the processes' parameters and target critics
identical, one Polyak update per optimizer step, and a loss that falls as a single process's does.

`accelerate launch --cpu --num_processes 2` starts one process, not two: without `--mpirun_hostfile` accelerate's
simple launcher runs the script once (accelerate/utils/launch.py, prepare_simple_launcher_cmd_env). Its
`--multi_gpu` launcher is torchrun, which starts N processes whatever the device; lerobot-train makes its
Accelerator with `cpu=True` when `--policy.device=cpu`, and accelerate then joins them as MULTI_CPU over gloo.
"""

import os
import re
from importlib.metadata import entry_points
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp
from _cli import collect_tiny, free_port, run_cli, run_cli_group
from _ddp import STATE, grad_worker, mean_action, shard, tiny_batch, tiny_policy
from safetensors.torch import load_file

from lerobot_ariel import quiet
from lerobot_ariel.policies.ariel import awac_losses as L
from lerobot_ariel.policies.ariel.networks import GaussianActor

STEPS, SAVE = 40, 39  # checkpoints after steps 39 and 40: the last step's Polyak update, seen from outside
TESTS = Path(__file__).parent
RECIPE = TESTS.parent / "configs" / "recipes" / "offline_state_cpu.json"
# The rendezvous port is chosen here (free_port), not left to torchrun (port 0). A rank hung at exit, after its
# last checkpoint, in suite runs on 2026-12-21 (issue 27) and three times on 2026-12-24: a GIL deadlock in torch's
# gloo teardown, which tests/_ddp.py steps around (its end_training says how); run_cli_group kills every rank
# if one ever hangs again.
ACCELERATE = ["--multi_gpu", "--num_processes=2", "--num_machines=1", "--mixed_precision=no", "--dynamo_backend=no"]
# torch's DDP reducer says this once per process (C++, not a Python warning) because lerobot-train asks for
# find_unused_parameters=True for every policy: noise we cannot turn off, and torch's word that it found no
# parameter of ours without a gradient.
NO_UNUSED = "find_unused_parameters=True was specified in DDP constructor, but did not find any unused parameters"
_NOISE = re.compile(r"traceback|warn|leaked|deprecat|error", re.I)
_LOSS = re.compile(r"\bstep:(\d+) .*? loss:(-?[\d.]+) ")


def test_two_processes_make_the_one_process_update_on_the_whole_batch(tmp_path, monkeypatch):
    """Two DDP processes on half a batch each get the gradients one process gets on the whole batch, for the
    actor and both critics: the AWAC softmax and the critic loss's count of transitions with an s' span both
    shards (the policy reduces them over the processes)."""
    mp.spawn(grad_worker, args=(2, str(tmp_path / "store"), str(tmp_path)), nprocs=2, join=True)
    ranks = [torch.load(tmp_path / f"rank{r}.pt") for r in range(2)]

    monkeypatch.setattr(GaussianActor, "sample", mean_action)
    policy = tiny_policy()
    batch = tiny_batch()
    loss, info = policy.forward(batch)
    loss.backward()
    ref = {n: p.grad for n, p in policy.named_parameters() if p.grad is not None}
    assert {n.split(".")[0] for n in ref} == {"actor", "q1", "q2"}
    for r in ranks:
        assert r["grads"].keys() == ref.keys()
        for name, g in ref.items():
            assert torch.allclose(r["grads"][name], g, rtol=1e-4, atol=1e-6), name
    # lerobot-train logs the processes' mean of each value: the whole batch's losses
    for key in ("critic_loss", "policy_loss", "weight_max", "weight_ess"):
        assert sum(r["info"][key] for r in ranks) / 2 == pytest.approx(info[key], rel=1e-4), key

    # The check can fail: the whole batch's weights are far from half per shard, and the shards hold 13 and
    # 16 transitions with an s', so per-shard softmaxes and critic means give other gradients (measured: off
    # by 140 % of the largest for the actor, 10 % for the critics).
    with torch.no_grad():
        image, flat = policy._inputs(batch, 0)
        mean, _ = policy.actor(image, flat)
        q_data = [q(image, torch.cat([flat, batch["action"]], -1)).squeeze(-1) for q in (policy.q1, policy.q2)]
        q_mean = [q(image, torch.cat([flat, mean], -1)).squeeze(-1) for q in (policy.q1, policy.q2)]
        w = L.awac_weights(L.advantage(*q_data, *q_mean), policy.config.beta, policy.config.clip_score)
    assert abs(w[:16].sum().item() - 0.5) > 0.1, w[:16].sum()
    assert [(~shard(batch, r, 2)[f"{STATE}_is_pad"][:, 1]).sum().item() for r in range(2)] == [13, 16]


@pytest.fixture(scope="module")
def prior(tmp_path_factory) -> Path:
    """96 frames (2 tasks x 4 trajectories x 12 steps), s' in its own columns as the state recipe reads it."""
    root = tmp_path_factory.mktemp("accelerate") / "prior"
    collect_tiny(root, "duck_in_bowl", 4, 12, "local/accelerate_prior", 1, "--with_images=false",
                 "--next_observations=true")  # fmt: skip
    return root


def _env(tmp_path: Path) -> dict:
    """A user's environment: offline, no accelerate config of theirs (HF_HOME holds it), one thread per
    process (torchrun's default for several processes; on 2 shared cores, faster for the single run too)."""
    env = {k: v for k, v in os.environ.items() if k not in ("ARIEL_TRACEBACK", "PYTHONWARNINGS", "TORCH_CPP_LOG_LEVEL")}
    env.update(HF_HUB_OFFLINE="1", HF_HOME=str(tmp_path / "hf_home"), OMP_NUM_THREADS="1")
    return env


def _flags(data: Path, out: Path, batch_size: int) -> list[str]:
    return [
        f"--config_path={RECIPE}", "--dataset.repo_id=local/accelerate_prior", f"--dataset.root={data}",
        f"--output_dir={out}", "--policy.mlp_hidden_dims=[32,32]", f"--batch_size={batch_size}", "--num_workers=0",
        f"--steps={STEPS}", "--log_freq=5", f"--save_freq={SAVE}", "--seed=1", "--policy.device=cpu",
    ]  # fmt: skip


def _losses(res) -> dict[int, float]:
    return {int(s): float(v) for s, v in _LOSS.findall(res.stderr)}


def _noise(res) -> list[str]:
    """Lines (tqdm redraws split) that look like a traceback, a warning or an error, but for LeRobot's
    one-line decoder fallback and torch's DDP line."""
    lines = re.split(r"[\r\n]+", res.stdout + res.stderr)
    return [ln for ln in lines if _NOISE.search(ln) and quiet.DECODER_FALLBACK_LINE not in ln and NO_UNUSED not in ln]


def _checkpoint(out: Path, step: int) -> dict:
    return load_file(out / "checkpoints" / f"{step:06d}" / "pretrained_model" / "model.safetensors")


def _assert_one_polyak_update(out: Path, tau: float) -> None:
    """From the checkpoints after steps 39 and 40, for each target critic: target_40 = target_39 + tau
    (online_40 - target_39), to float rounding, which neither no update (target_39) nor two (a second lerp)
    come close to."""
    before, after = _checkpoint(out, SAVE), _checkpoint(out, STEPS)
    for net in ("q1", "q2"):
        keys = [k for k in after if k.startswith(f"{net}_target.")]
        assert len(keys) >= 6, keys
        old = torch.cat([before[k].flatten() for k in keys])
        new = torch.cat([after[k].flatten() for k in keys])
        online = torch.cat([after[k.replace("_target", "", 1)].flatten() for k in keys])
        once = old + tau * (online - old)
        twice = once + tau * (online - once)
        err, gap = (new - once).abs().max().item(), (twice - once).abs().max().item()
        assert gap > 1e-6 and err < gap / 100, (net, err, gap)


def test_accelerate_launch_two_processes_trains_like_one(prior, tmp_path):
    """lerobot-train on two CPU processes (batch 16 each) against one process with the same whole batch (32):
    both exit 0 with nothing but LeRobot's own lines, the loss falls alike, each process applies exactly one
    Polyak update per step, and both processes end with identical online and target critics and actor."""
    # tests/_ddp.py runs the function the lerobot-train console script runs, watching it from each process
    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "lerobot-train"]
    assert script.value == "lerobot.scripts.lerobot_train:main"
    env = _env(tmp_path)
    single = run_cli("lerobot-train", *_flags(prior, tmp_path / "single", 32), env=env, timeout=300)
    probe = tmp_path / "probe"
    probe.mkdir()
    ddp = run_cli_group("accelerate", "launch", *ACCELERATE, f"--main_process_port={free_port()}", TESTS / "_ddp.py",
                        *_flags(prior, tmp_path / "ddp", 16), env={**env, "ARIEL_DDP_PROBE": str(probe)},
                        timeout=300)  # fmt: skip
    for res in (single, ddp):
        assert res.returncode == 0, res.stderr[-3000:]
        assert _noise(res) == [], _noise(res)[:10]
    assert "Effective batch size: 32 x 1 = 32" in single.stderr and "Effective batch size: 16 x 2 = 32" in ddp.stderr
    assert ddp.stderr.count(quiet.DECODER_FALLBACK_LINE) <= 2

    # the loss: falls by a quarter in both, and the two curves agree step for step
    one, two = _losses(single), _losses(ddp)
    assert sorted(one) == sorted(two) == list(range(5, STEPS + 1, 5)), (one, two)
    for curve in (one, two):
        assert curve[STEPS] < 0.75 * curve[5], curve
    for step in one:
        assert two[step] == pytest.approx(one[step], rel=0.01), (step, one, two)

    # each process: one update() per step, its own shard, and the same parameters, targets included
    ranks = [torch.load(probe / f"rank{r}.pt") for r in range(2)]
    for r in ranks:
        assert r["updates"] == r["forwards"] == STEPS
    first = [set(r["first_index"].tolist()) for r in ranks]
    assert len(first[0]) == len(first[1]) == 16 and not first[0] & first[1]
    final = ranks[0]["final"]
    assert {k.split(".")[0] for k in final} == {"actor", "q1", "q2", "q1_target", "q2_target"}
    for key, value in final.items():
        assert torch.equal(ranks[1]["final"][key], value), key
        if not key.startswith(("q1_target", "q2_target")):  # every trained parameter had gradients
            assert not torch.equal(ranks[0]["initial"][key], value), key
    saved = _checkpoint(tmp_path / "ddp", STEPS)
    assert saved.keys() == final.keys() and all(torch.equal(saved[k], v) for k, v in final.items())

    for out in (tmp_path / "single", tmp_path / "ddp"):
        _assert_one_polyak_update(out, ranks[0]["tau"])
