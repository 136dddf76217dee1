"""Training throughput of the ariel policy: samples/s per AWAC update, next to d3rlpy's AWAC in the same run.

One update = critic loss + AWAC policy loss, backward, optimizer step(s), Polyak target update. Both sides
use the paper's CNN at 48x48 (3 conv 3x3/16, pools 2/2/1, FC 1024-512-256, pad-4 random crop) with the
task one-hot (16) and robot state (16) joining at the first FC layer, twin critics, batch 512, on the
same threads; d3rlpy runs in its own venv (it pins gymnasium 1.0.0) through ``--d3rlpy_python`` (skipped,
with a line saying so, when it is not given or d3rlpy is not installed there). Rounds alternate between the
two so machine noise hits both; medians are reported. Also the state-based MLP (robot + environment state),
by default the state recipe's (``configs/recipes/offline_state_cpu.json``: 512-512-512).

    python benchmarks/train_throughput.py --d3rlpy_python /tmp/d3venv/bin/python
    python benchmarks/train_throughput.py --encoders mlp          # the state MLP only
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
STATE_RECIPE = Path(__file__).resolve().parents[1] / "configs" / "recipes" / "offline_state_cpu.json"


def state_recipe_mlp() -> str:
    """The state recipe's MLP hidden sizes, "512,512,512"."""
    return ",".join(map(str, json.loads(STATE_RECIPE.read_text())["policy"]["mlp_hidden_dims"]))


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
    name = "paper CNN" if encoder == "cnn" else "state MLP " + "-".join(map(str, policy.config.mlp_hidden_dims))
    return {"impl": f"lerobot-ariel, {name}", "seconds_per_update": sec, "samples_per_s": batch_size / sec,
            "trainable_params": params}  # fmt: skip


def time_d3rlpy(python: str, batch_size: int, size: int, updates: int, warmup: int, threads: int) -> dict:
    """d3rlpy's figures, or {"skipped": why} when d3rlpy is not installed in ``python``'s environment."""
    script = Path(__file__).with_name("_d3rlpy_awac.py")
    cmd = [python, str(script), "--image_size", str(size), "--extra_dim", str(16 + NUM_TASKS),
           "--batch_size", str(batch_size), "--updates", str(updates), "--warmup", str(warmup),
           "--threads", str(threads)]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SystemExit(f"d3rlpy run failed: {(res.stderr.strip().splitlines() or ['no output'])[-1]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch_size", type=int, default=512)
    ap.add_argument("--image_size", type=int, default=48)
    ap.add_argument("--updates", type=int, default=10, help="timed updates per round (the MLP: 10x as many)")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--encoders", default="cnn,mlp", help="which ariel networks to time: cnn, mlp or both")
    ap.add_argument("--mlp_hidden_dims", default=state_recipe_mlp(),
                    help="the state MLP's hidden sizes (default: the state recipe's, %(default)s)")  # fmt: skip
    ap.add_argument("--d3rlpy_python", help="python of a venv with d3rlpy (omit to time lerobot-ariel only)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    encoders = {e.strip() for e in args.encoders.split(",") if e.strip()}
    if not encoders or encoders - {"cnn", "mlp"}:
        ap.error(f"--encoders takes cnn, mlp or cnn,mlp, not {args.encoders!r}")
    d3rlpy = args.d3rlpy_python if "cnn" in encoders else None
    if "cnn" in encoders and not d3rlpy:
        print("(no --d3rlpy_python: the d3rlpy comparison is skipped)")

    runs: dict[str, list[dict]] = {}
    for r in range(args.rounds):
        for name, fn in (
            ("ariel_cnn", (lambda: time_ariel("cnn", args.batch_size, args.image_size, args.updates, args.warmup))
             if "cnn" in encoders else None),
            ("d3rlpy_cnn", (lambda: time_d3rlpy(d3rlpy, args.batch_size, args.image_size, args.updates,
                                                args.warmup, args.threads)) if d3rlpy else None),
            ("ariel_mlp", (lambda: time_ariel("mlp", args.batch_size, args.image_size, args.updates * 10, args.warmup,
                                              [int(d) for d in args.mlp_hidden_dims.split(",")]))
             if "mlp" in encoders else None),
        ):  # fmt: skip
            if fn is None:
                continue
            out = fn()
            if "skipped" in out:  # d3rlpy is not installed there: say so once, time the rest
                print(f"(d3rlpy comparison skipped: {out['skipped']})")
                d3rlpy = None
                continue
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
