"""``ariel-scripted-eval``: success rate of the scripted policy per task, with and without noise.

Prints a markdown table (the README's task table comes from it) and optionally writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..envs.widowx_env import WidowXPickPlaceEnv
from ..scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..tasks import TaskError, TaskRegistry, default_registry


def scripted_success_rate(
    task: str, episodes: int, steps: int, noise: float, seed: int, registry: TaskRegistry | None = None
) -> float:
    """Fraction of episodes (external reset each) in which the scripted policy succeeds at any step."""
    env = WidowXPickPlaceEnv(task=task, obs_type="state", registry=registry)
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=noise), seed=seed)
    successes = 0
    try:
        for ep in range(episodes):
            env.reset(seed=seed + ep)
            policy.reset()
            for _ in range(steps):
                _, reward, _, _, _ = env.step(policy())
                if reward > 0:
                    successes += 1
                    break
    finally:
        env.close()
    return successes / episodes


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ariel-scripted-eval", description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="train", help="'train', 'test', 'all' or comma-separated task names")
    ap.add_argument("--episodes", type=int, default=50, help="episodes per task and noise level")
    ap.add_argument("--steps", type=int, default=30, help="steps per episode (the paper's prior data: 30)")
    ap.add_argument("--noise", default="0,0.1", help="comma-separated noise levels (std of the Gaussian)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--registry", type=Path, default=None, help="a task registry YAML (default: the bundled one)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    ap.add_argument("--list", action="store_true", help="list the tasks and exit")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        registry = TaskRegistry.from_file(args.registry) if args.registry else default_registry()
        if args.list:
            for t in registry.tasks.values():
                print(f"{t.name:28s} {t.direction:8s} {t.split:5s} {t.description}")
            return 0
        if args.tasks in ("train", "test"):
            tasks = registry.names(split=args.tasks)
        elif args.tasks == "all":
            tasks = registry.names()
        else:
            tasks = [registry.get(t.strip()).name for t in args.tasks.split(",")]
        noises = [float(x) for x in args.noise.split(",")]
    except (TaskError, ValueError) as e:
        print(f"ariel-scripted-eval: error: {e}", file=sys.stderr)
        return 2
    if args.episodes < 1 or args.steps < 1:
        print("ariel-scripted-eval: error: --episodes and --steps must be at least 1", file=sys.stderr)
        return 2
    results: dict[str, dict[str, float]] = {}
    with tqdm(total=len(tasks) * len(noises), desc="scripted policy", unit="task") as bar:
        for name in tasks:
            results[name] = {}
            for noise in noises:
                results[name][str(noise)] = scripted_success_rate(
                    name, args.episodes, args.steps, noise, args.seed, registry
                )
                bar.update()
    header = "| task | description | direction | split | " + " | ".join(f"success, noise {n}" for n in noises) + " |"
    print(header)
    print("|" + "---|" * (4 + len(noises)))
    for name in tasks:
        t = registry.tasks[name]
        cells = " | ".join(f"{results[name][str(n)]:.2f}" for n in noises)
        print(f"| `{name}` | {t.description} | {t.direction} | {t.split} | {cells} |")
    means = " | ".join(f"**{np.mean([results[t][str(n)] for t in tasks]):.2f}**" for n in noises)
    print(f"| mean | | | | {means} |")
    print(f"\n{args.episodes} episodes per cell, {args.steps} steps each, seed {args.seed}.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"episodes": args.episodes, "steps": args.steps, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
