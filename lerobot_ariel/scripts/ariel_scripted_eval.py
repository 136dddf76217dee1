"""``ariel-scripted-eval``: success rate of the scripted policy per task, with and without noise.

Prints a markdown table (the README's task table comes from it) and optionally writes JSON.

    ariel-scripted-eval --tasks=all --episodes=50 --noise=0,0.1 [--output=outputs/scripted.json]
    ariel-scripted-eval --list=true
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..cli_common import UsageError, at_least, run, task_names
from ..envs.widowx_env import WidowXPickPlaceEnv
from ..scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..tasks import TaskError, TaskRegistry, load_registry

PROG = "ariel-scripted-eval"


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


@dataclass
class ScriptedEvalConfig:
    """Which tasks, how many episodes, which noise levels."""

    tasks: str = "train"  # a split (train, test, all) or comma-separated task names/descriptions
    episodes: int = 50  # episodes per task and noise level
    steps: int = 30  # steps per episode (the paper's prior data: 30)
    noise: str = "0,0.1"  # comma-separated noise levels (std of the Gaussian action noise)
    seed: int = 0  # random seed: episode i starts from layout seed + i
    # your own objects, containers and pairs: a YAML file in the format of configs/tasks.yaml that EXTENDS the
    # bundled registry (none: the bundled one alone); --tasks=train/test/all then include its pairs
    registry: Path | None = None
    output: Path | None = None  # also write the figures to this JSON file
    list: bool = False  # true: list the tasks and exit

    def validate(self) -> None:
        at_least(1, episodes=self.episodes, steps=self.steps)


def scripted_eval(args: ScriptedEvalConfig) -> int:
    try:
        registry = load_registry(args.registry)
        if args.list:
            for t in registry.tasks.values():
                print(f"{t.name:28s} {t.direction:8s} {t.split:5s} {t.description}")
            return 0
        tasks = task_names(args.tasks, registry)
    except (TaskError, ValueError) as e:
        raise UsageError(str(e)) from None
    try:
        noises = [float(x) for x in str(args.noise).split(",")]
    except ValueError:
        raise UsageError(f"--noise must be comma-separated numbers, got {args.noise!r}") from None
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
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        figures = {"episodes": args.episodes, "steps": args.steps, "results": results}
        args.output.write_text(json.dumps(figures, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, ScriptedEvalConfig, scripted_eval, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())
