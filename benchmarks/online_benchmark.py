"""Online fine-tuning costs: replay memory per transition, env + policy step latency, update time.

Builds an untrained ``ariel`` policy from a tiny ariel-collect dataset (images and/or state), then runs
``ariel-finetune``'s loop pieces in-process on the sim:

    python benchmarks/online_benchmark.py                   # both the 48x48 CNN policy and the state MLP
    python benchmarks/online_benchmark.py --kinds state --steps 400

Prints one markdown row per policy kind.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def make_policy_dir(kind: str, work: Path) -> tuple[Path, Path]:
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_ariel.policies.ariel import ARIELConfig

    data = work / f"data_{kind}"
    extra = ["--no-images"] if kind == "state" else []
    exe = str(Path(sys.executable).with_name("ariel-collect"))
    subprocess.run([exe, "--root", str(data), "--tasks", "train", "--trajectories-per-task", "2", "--steps", "5",
                    "--workers", "1", "--repo-id", f"local/bench_{kind}", *extra], check=True,
                   capture_output=True)  # fmt: skip
    meta = LeRobotDatasetMetadata(f"local/bench_{kind}", root=data)
    cfg = ARIELConfig(encoder="mlp" if kind == "state" else "cnn", device="cpu", push_to_hub=False,
                      mlp_hidden_dims=[1024, 512, 256])  # fmt: skip
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    out = work / f"policy_{kind}"
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out, data


def bench(kind: str, steps: int, updates: int, work: Path) -> dict:
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
    from lerobot_ariel.online.config import DatasetSpec, FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner

    policy_dir, data = make_policy_dir(kind, work)
    cfg = FinetuneConfig(env=ArielWidowXEnvConfig(task="duck_in_box"), output_dir=work / f"run_{kind}",
                         prior=DatasetSpec(root=data),
                         eval_episodes=0, batch_size=256)  # fmt: skip
    cfg.policy = PreTrainedConfig.from_pretrained(policy_dir)
    cfg.policy.pretrained_path = policy_dir
    ft = Finetuner(cfg)
    env = ft.env
    obs = env.external_reset()
    z = ft.cem["forward"].sample(ft.rng)
    ft.act(obs, z, explore=True)  # warm-up
    t_policy = t_env = 0.0
    for i in range(steps):
        t0 = time.perf_counter()
        a = ft.act(obs, z, explore=True)
        t1 = time.perf_counter()
        obs, _ = env.step(a)
        t2 = time.perf_counter()
        t_policy += t1 - t0
        t_env += t2 - t1
        if (i + 1) % 40 == 0:
            obs = env.arm_reset()
    # fill the buffer with trajectories of the real shape, then time updates
    rollout, _ = ft.rollout(env, env.arm_reset(), z, explore=True)
    for _ in range(max(1, 2000 // len(rollout["next.reward"]))):
        ft.buffer.add_trajectory(rollout, z, backward=False)
    ft.train(2)
    t0 = time.perf_counter()
    ft.train(updates)
    t_update = (time.perf_counter() - t0) / updates
    return {
        "kind": kind,
        "policy_ms": 1000 * t_policy / steps,
        "env_ms": 1000 * t_env / steps,
        "bytes_per_transition": ft.buffer.nbytes / len(ft.buffer),
        "update_ms": 1000 * t_update,
        "prior_batch": ft.prior_batch,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="image,state")
    ap.add_argument("--steps", type=int, default=200, help="env steps timed per kind")
    ap.add_argument("--updates", type=int, default=20, help="gradient steps timed per kind (batch 256)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import datasets

    import lerobot_ariel  # noqa: F401

    datasets.disable_progress_bars()
    work = Path(tempfile.mkdtemp(prefix="ariel-online-bench-"))
    try:
        rows = [bench(k, args.steps, args.updates, work) for k in args.kinds.split(",")]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"torch threads: {args.threads}; {args.steps} env steps, {args.updates} updates at batch 256 per kind")
    print("| policy | policy step (ms) | env step (ms) | env + policy (ms) | replay bytes / transition | update (ms) |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        name = "CNN 48x48 + state" if r["kind"] == "image" else "state MLP 1024-512-256"
        print(f"| {name} | {r['policy_ms']:.2f} | {r['env_ms']:.2f} | {r['policy_ms'] + r['env_ms']:.2f} | "
              f"{r['bytes_per_transition']:.0f} | {r['update_ms']:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
