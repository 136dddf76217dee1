"""Online fine-tuning costs: replay memory per transition, env + policy step latency, update time.

Builds an untrained ``ariel`` policy from a tiny collected dataset (images and/or state), then times
``ariel-finetune``'s own pieces in-process on the sim: a ``Finetuner`` made with ``FinetuneConfig.build``,
its ``act`` and the sim step, ``practice.rollout`` into its replay buffer, and its ``train``:

    python benchmarks/online_benchmark.py                   # both the 48x48 CNN policy and the state MLP
    python benchmarks/online_benchmark.py --kinds state --steps 400

The state MLP is the state recipe's (``configs/recipes/offline_state_cpu.json``) unless
``--mlp_hidden_dims`` says otherwise. Prints one markdown row per policy kind.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("HF_HUB_OFFLINE", "1")

STATE_RECIPE = Path(__file__).resolve().parents[1] / "configs" / "recipes" / "offline_state_cpu.json"


def make_policy_dir(kind: str, work: Path, tasks: list[str], mlp_hidden_dims: list[int]) -> tuple[Path, Path]:
    """An untrained ariel policy (with its processors) built from a tiny dataset of ``tasks``; (policy, data)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_ariel.collect import CollectionConfig, collect
    from lerobot_ariel.policies.ariel import ARIELConfig

    data = work / f"data_{kind}"
    repo_id = f"local/bench_{kind}"
    collect(CollectionConfig(repo_id=repo_id, root=data, tasks=tasks, trajectories_per_task=2, steps=5,
                             with_images=kind != "state"), show_progress=False)  # fmt: skip
    meta = LeRobotDatasetMetadata(repo_id, root=data)
    cfg = ARIELConfig(encoder="mlp" if kind == "state" else "cnn", device="cpu", push_to_hub=False,
                      mlp_hidden_dims=mlp_hidden_dims)  # fmt: skip
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    out = work / f"policy_{kind}"
    for part in (policy, pre, post):
        part.save_pretrained(out)
    return out, data


def bench(kind: str, args: argparse.Namespace, work: Path, tasks: list[str]) -> dict:
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.practice import rollout

    dims = [int(d) for d in args.mlp_hidden_dims.split(",")]
    policy_dir, data = make_policy_dir(kind, work, tasks, dims)
    cfg = FinetuneConfig.build(policy_dir, args.task, work / f"run_{kind}", prior_root=data, eval_episodes=0,
                               batch_size=args.batch_size, preset=args.preset)  # fmt: skip
    ft = Finetuner(cfg)
    env, rng = ft.env, np.random.default_rng(0)
    obs = env.external_reset()
    z = ft.cem["forward"].sample(rng)
    ft.act(obs, z, explore=True)  # warm-up
    t_policy = t_env = 0.0
    for i in range(args.steps):
        t0 = time.perf_counter()
        a = ft.act(obs, z, explore=True)
        t1 = time.perf_counter()
        obs, _ = env.step(a)
        t2 = time.perf_counter()
        t_policy += t1 - t0
        t_env += t2 - t1
        if (i + 1) % cfg.trajectory_length == 0:
            obs = env.arm_reset()
    # fill the buffer with trajectories of the real shape, then time updates
    frames, _, _ = rollout(env, lambda o: ft.act(o, z, explore=True), env.arm_reset(), cfg.trajectory_length,
                           ft.obs_keys)  # fmt: skip
    for _ in range(max(1, args.buffer_frames // cfg.trajectory_length)):
        ft.buffer.add_trajectory(frames, z, backward=False)
    ft.train(2)
    t0 = time.perf_counter()
    ft.train(args.updates)
    t_update = (time.perf_counter() - t0) / args.updates
    t0 = time.perf_counter()  # the part of an update that is not the networks: sampling the buffers, preprocessing
    for _ in range(args.updates):
        ft.next_batch(ft.cfg.batch_size - ft.prior_batch)
    t_batch = (time.perf_counter() - t0) / args.updates
    ft.env.close()
    return {
        "kind": kind,
        "name": "CNN 48x48 + state" if kind == "image" else "state MLP " + "-".join(map(str, dims)),
        "policy_ms": 1000 * t_policy / args.steps,
        "env_ms": 1000 * t_env / args.steps,
        "bytes_per_transition": ft.buffer.nbytes / len(ft.buffer),
        "update_ms": 1000 * t_update,
        "batch_ms": 1000 * t_batch,
    }


def main():
    recipe_mlp = ",".join(map(str, json.loads(STATE_RECIPE.read_text())["policy"]["mlp_hidden_dims"]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="image,state", help="image (the 48x48 CNN), state (the MLP) or both")
    ap.add_argument("--steps", type=int, default=200, help="env steps timed per kind")
    ap.add_argument("--updates", type=int, default=20, help="gradient steps timed per kind")
    ap.add_argument("--batch_size", type=int, default=256, help="of each update (ariel-finetune's default)")
    ap.add_argument("--buffer_frames", type=int, default=2000, help="online frames in the buffer the updates draw on")
    ap.add_argument("--mlp_hidden_dims", default=recipe_mlp, help="the state MLP (default: the state recipe's)")
    ap.add_argument("--tasks", default="train", help="prior tasks of the tiny dataset the policy is built from")
    ap.add_argument("--task", default="duck_in_box", help="the fine-tuning target")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--preset", default="default", help="ariel-finetune's --preset: default (TD advantage, the anchor) "
                    "or paper (AWAC's update as offline, the loss train_throughput.py times)")  # fmt: skip
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import datasets

    import lerobot_ariel  # noqa: F401
    from lerobot_ariel.cli_common import task_names
    from lerobot_ariel.collect import check_tasks
    from lerobot_ariel.tasks import default_registry

    datasets.disable_progress_bars()
    tasks = check_tasks(task_names(args.tasks, default_registry(), forward_only=True))
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if not kinds or set(kinds) - {"image", "state"}:
        ap.error(f"--kinds takes image, state or image,state, not {args.kinds!r}")
    work = Path(tempfile.mkdtemp(prefix="ariel-online-bench-"))
    try:
        rows = [bench(k, args, work, tasks) for k in kinds]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"torch threads: {args.threads}; {args.steps} env steps, {args.updates} updates at batch "
          f"{args.batch_size} per kind; --preset={args.preset}")  # fmt: skip
    print("| policy | policy step (ms) | env step (ms) | env + policy (ms) | replay bytes / transition | update (ms) |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['name']} | {r['policy_ms']:.2f} | {r['env_ms']:.2f} | {r['policy_ms'] + r['env_ms']:.2f} | "
              f"{r['bytes_per_transition']:.0f} | {r['update_ms']:.1f} |")  # fmt: skip
    for r in rows:
        if r["kind"] == "image":  # the bar of issue 25, item 3: the whole update against the bare one
            bare = update_only_ms(args)
            print(f"\nariel-finetune's CNN update, sampling its buffers included: {r['update_ms']:.1f} ms at batch "
                  f"{args.batch_size}, of which {r['batch_ms']:.1f} ms sampling and preprocessing the batch "
                  f"({100 * r['batch_ms'] / r['update_ms']:.0f} %); train_throughput.py's CNN update alone on ready "
                  f"tensors: {bare:.1f} ms ({100 * bare / r['update_ms']:.0f} % of the update-only rate)")  # fmt: skip


def update_only_ms(args) -> float:
    """train_throughput.py's CNN update at this batch, ms (``train_loader.py``'s timing of it)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from train_loader import update_only_rate

    return 1000 * args.batch_size / update_only_rate(args)


if __name__ == "__main__":
    main()
