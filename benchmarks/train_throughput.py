"""Training throughput of the ariel policy: samples/s per AWAC update, next to d3rlpy's AWAC in the same run.

One update = critic loss + AWAC policy loss, backward, optimizer step(s), Polyak target update. Both sides
use the paper's CNN at 48x48 (3 conv 3x3/16, pools 2/2/1, FC 1024-512-256, pad-4 random crop) with the
task one-hot (16) and robot state (16) joining at the first FC layer, twin critics, batch 512, on the
same threads; d3rlpy runs in its own venv (it pins gymnasium 1.0.0) through ``--d3rlpy-python``. Rounds
alternate between the two so machine noise hits both; medians are reported. Also the state-based MLP.

    python benchmarks/train_throughput.py --d3rlpy-python /tmp/d3venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_ariel.policies.ariel import ARIELConfig, ARIELPolicy

NUM_TASKS = 16
TASKS = [f"task {i}" for i in range(NUM_TASKS)]


def _policy(encoder: str, size: int, mlp_hidden: list[int] | None = None) -> ARIELPolicy:
    feats = {
        "observation.state": PolicyFeature(FeatureType.STATE, (16,)),
        "observation.environment_state": PolicyFeature(FeatureType.ENV, (28,)),
    }
    if encoder == "cnn":
        feats = {
            "observation.state": feats["observation.state"],
            "observation.images.top": PolicyFeature(FeatureType.VISUAL, (3, size, size)),
        }
    cfg = ARIELConfig(
        encoder=encoder,
        input_features=feats,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
        tasks=TASKS,
        device="cpu",
        push_to_hub=False,
        **({"mlp_hidden_dims": mlp_hidden} if mlp_hidden else {}),
    )
    return ARIELPolicy(cfg)


def _batch(policy: ARIELPolicy, batch_size: int, size: int) -> dict:
    b = {
        "action": torch.rand(batch_size, 7) * 2 - 1,
        "next.reward": (torch.rand(batch_size) > 0.7).float(),
        "next.done": torch.zeros(batch_size, dtype=torch.bool),
        "task": [TASKS[i % NUM_TASKS] for i in range(batch_size)],
    }
    for key, ft in policy.config.input_features.items():
        b[key] = torch.rand(batch_size, 2, *ft.shape)
        b[f"{key}_is_pad"] = torch.zeros(batch_size, 2, dtype=torch.bool)
    return b


def time_ariel(encoder: str, batch_size: int, size: int, updates: int, warmup: int, mlp_hidden=None) -> dict:
    torch.manual_seed(0)
    policy = _policy(encoder, size, mlp_hidden)
    policy.train()
    opt = torch.optim.Adam(policy.get_optim_params())
    batch = _batch(policy, batch_size, size)
    times = []
    for i in range(warmup + updates):
        t = time.perf_counter()
        loss, _ = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()
        if i >= warmup:
            times.append(time.perf_counter() - t)
    sec = statistics.median(times)
    params = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    return {"impl": f"lerobot-ariel ({encoder})", "seconds_per_update": sec, "samples_per_s": batch_size / sec,
            "trainable_params": params}  # fmt: skip


def time_d3rlpy(python: str, batch_size: int, size: int, updates: int, warmup: int, threads: int) -> dict:
    script = Path(__file__).with_name("_d3rlpy_awac.py")
    cmd = [python, str(script), "--image-size", str(size), "--extra-dim", str(16 + NUM_TASKS),
           "--batch-size", str(batch_size), "--updates", str(updates), "--warmup", str(warmup),
           "--threads", str(threads)]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SystemExit(f"d3rlpy run failed: {res.stderr.strip().splitlines()[-1]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch-size", type=int, default=512)
    ap.add_argument("--image-size", type=int, default=48)
    ap.add_argument("--updates", type=int, default=10, help="timed updates per round")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--mlp-hidden-dims", default="1024,512,256", help="the state recipe's MLP")
    ap.add_argument("--d3rlpy-python", help="python of a venv with d3rlpy (omit to time lerobot-ariel only)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    runs: dict[str, list[dict]] = {}
    for r in range(args.rounds):
        for name, fn in (
            ("ariel_cnn", lambda: time_ariel("cnn", args.batch_size, args.image_size, args.updates, args.warmup)),
            ("d3rlpy_cnn", (lambda: time_d3rlpy(args.d3rlpy_python, args.batch_size, args.image_size, args.updates,
                                                args.warmup, args.threads)) if args.d3rlpy_python else None),
            ("ariel_mlp", lambda: time_ariel("mlp", args.batch_size, args.image_size, args.updates * 10, args.warmup,
                                             [int(d) for d in args.mlp_hidden_dims.split(",")])),
        ):  # fmt: skip
            if fn is None:
                continue
            out = fn()
            runs.setdefault(name, []).append(out)
            print(f"round {r + 1}: {out['impl']}: {out['samples_per_s']:.0f} samples/s", file=sys.stderr)

    machine = platform.processor() or platform.machine()
    size = f"{args.image_size}x{args.image_size}"
    print(f"\n{machine}, {args.threads} threads, torch {torch.__version__}, batch {args.batch_size}, {size}, "
          f"median of {args.rounds} rounds\n")  # fmt: skip
    print("| implementation | trainable params | s / update | samples/s |\n|---|---:|---:|---:|")
    for runs_ in runs.values():
        sps = statistics.median(r["samples_per_s"] for r in runs_)
        print(f"| {runs_[0]['impl']} | {runs_[0]['trainable_params']:,} | {args.batch_size / sps:.3f} | {sps:.0f} |")
    if "d3rlpy_cnn" in runs:
        ratio = statistics.median(r["samples_per_s"] for r in runs["ariel_cnn"]) / statistics.median(
            r["samples_per_s"] for r in runs["d3rlpy_cnn"]
        )
        same = runs["ariel_cnn"][0]["trainable_params"] == runs["d3rlpy_cnn"][0]["trainable_params"]
        print(f"\nlerobot-ariel / d3rlpy (CNN): {ratio:.2f}x; identical parameter count: {same}")


if __name__ == "__main__":
    main()
