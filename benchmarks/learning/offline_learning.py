"""Does the ariel policy learn offline? Collect mediocre scripted data, train with lerobot-train, evaluate
every task of the data with lerobot-eval, and compare per task with the data's own success rate.

    python benchmarks/learning/offline_learning.py --data /tmp/prior_wp --out /tmp/offline_wp --episodes 20 \\
        --collect "--with_images=false --align_yaw=false --next_observations=true --wrong_place_prob=0.5 \\
                   --trajectories_per_task=150"

All three stages are the stock CLIs (ariel-collect with ``--collect``'s flags when ``--data`` does not exist
yet, lerobot-train with a recipe from configs/recipes, lerobot-eval on the data's tasks); their wall times are
printed with the table. Evaluation episodes are as long as the collected trajectories, so the two success
rates are over the same horizon. The state recipe reads s' from ``observation.next_*`` columns: collect with
``--next_observations=true`` (or pass ``--train_args=--policy.next_observations=delta``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

RECIPES = Path(__file__).resolve().parents[2] / "configs" / "recipes"


def _run(name: str, *args: str, log: Path) -> float:
    exe = str(Path(sys.executable).with_name(name))
    t = time.perf_counter()
    with open(log, "w") as f:
        res = subprocess.run(
            [exe, *args], stdout=f, stderr=subprocess.STDOUT, env={**os.environ, "HF_HUB_OFFLINE": "1"}
        )
    if res.returncode != 0:
        tail = log.read_text().strip().splitlines()[-5:]
        raise SystemExit(f"{name} failed (log: {log}):\n" + "\n".join(tail))
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, required=True, help="prior dataset root (collected first with --collect)")
    ap.add_argument("--collect", help="ariel-collect flags; collect into --data when it does not exist")
    ap.add_argument("--out", type=Path, required=True, help="training output dir (must not exist)")
    ap.add_argument("--recipe", type=Path, default=RECIPES / "offline_state_cpu.json")
    ap.add_argument("--train_args", default="", help="extra lerobot-train flags, e.g. '--steps=3000'")
    ap.add_argument("--episodes", type=int, default=20, help="evaluation episodes per task")
    ap.add_argument("--obs_type", default="state", help="--env.obs_type for lerobot-eval")
    args = ap.parse_args()
    args.out.mkdir(parents=True)
    times = {}

    if not args.data.exists():
        if not args.collect:
            raise SystemExit(f"{args.data} does not exist: pass --collect '<ariel-collect flags>'")
        times["collect"] = _run(
            "ariel-collect", f"--dataset.root={args.data}", "--dataset.repo_id=local/prior",
            *shlex.split(args.collect), log=args.out / "collect.log",
        )  # fmt: skip
    collection = json.loads((args.data / "meta" / "ariel_collection.json").read_text())
    steps, repo_id = collection["config"]["steps"], collection["config"]["repo_id"]
    tasks = list(collection["per_task"])  # every task of the data (a full collection: --env.task=train)

    train_dir = args.out / "train"
    times["train"] = _run(
        "lerobot-train", f"--config_path={args.recipe}", f"--dataset.repo_id={repo_id}",
        f"--dataset.root={args.data}", f"--output_dir={train_dir}", *shlex.split(args.train_args),
        log=args.out / "train.log",
    )  # fmt: skip
    model = train_dir / "checkpoints" / "last" / "pretrained_model"
    eval_dir = args.out / "eval"
    times["eval"] = _run(
        "lerobot-eval", f"--policy.path={model}", "--env.type=ariel_widowx", f"--env.task={','.join(tasks)}",
        f"--env.obs_type={args.obs_type}", f"--env.episode_length={steps}", f"--eval.n_episodes={args.episodes}",
        f"--eval.batch_size={min(args.episodes, 10)}", f"--output_dir={eval_dir}", "--seed=1000",
        log=args.out / "eval.log",
    )  # fmt: skip
    groups = json.loads((eval_dir / "eval_info.json").read_text())["per_group"]

    from lerobot_ariel.tasks import default_registry

    registry = default_registry()
    print(f"\n{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; recipe {args.recipe.name} "
          f"{args.train_args}; {args.episodes} episodes of {steps} steps per task\n")  # fmt: skip
    print("| task | direction | data success | offline policy success |\n|---|---|---:|---:|")
    data_sr, pol_sr = [], []
    for name, stats in collection["per_task"].items():
        sr = groups[name]["pc_success"] / 100.0
        data_sr.append(stats["success_rate"])
        pol_sr.append(sr)
        t = registry.tasks[name]
        print(f"| {t.description} | {t.direction} | {stats['success_rate']:.2f} | {sr:.2f} |")
    print(f"| **mean** | | **{sum(data_sr) / len(data_sr):.2f}** | **{sum(pol_sr) / len(pol_sr):.2f}** |")
    better = sum(p > d for p, d in zip(pol_sr, data_sr, strict=True))
    print(f"\npolicy above the data on {better}/{len(pol_sr)} tasks")
    print("wall time: " + ", ".join(f"{k} {v / 60:.1f} min" for k, v in times.items()))


if __name__ == "__main__":
    main()
