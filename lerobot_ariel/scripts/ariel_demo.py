"""``ariel-demo``: the scripted policy practising a task reset-free in the sim, saved as a GIF or MP4.

The robot alternates between the forward task and its reverse (backward) task with only arm
resets in between, by the reset-free rule that collection and fine-tuning follow (``practice.py``).

    ariel-demo --task=duck_in_bowl --trials=6 --external_reset_every=80 --output=outputs/demo/duck.gif
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import numpy as np
from tqdm import tqdm

from ..cli_common import UsageError, at_least, run
from ..dataset_schema import FORWARD
from ..practice import ResetFreeRule
from ..scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..tasks import TaskError, load_registry
from ..trial_envs import SimTrialEnv

PROG = "ariel-demo"


@dataclass
class DemoConfig:
    """What to practise and where to save it."""

    task: str = "duck_in_bowl"  # forward or backward task, by name or description
    # your own objects, containers and pairs: a YAML file in the format of configs/tasks.yaml, extending the bundled
    # registry (as --env.registry of lerobot-eval), so --task may be one of yours
    registry: Path | None = None
    trials: int = 6  # trials (trajectories) to run
    steps: int = 30  # steps per trial
    external_reset_every: int = 80  # an external reset of the scene every N trials
    noise: float = 0.1  # std of the scripted policy's Gaussian action noise
    render_size: int = 256  # video frame size in pixels
    seed: int = 0  # random seed
    output: Path = Path("outputs/demo/scripted_reset_free.gif")  # the video: .gif or .mp4

    def validate(self) -> None:
        if self.output.suffix not in (".gif", ".mp4"):
            raise UsageError(f"--output must end in .gif or .mp4, got {self.output}")
        at_least(1, trials=self.trials, steps=self.steps, external_reset_every=self.external_reset_every,
                 render_size=self.render_size)  # fmt: skip


def demo(args: DemoConfig) -> int:
    try:
        registry = load_registry(args.registry)
        task = registry.get(args.task)
        forward = task.name if task.direction == FORWARD else task.reverse
        world = SimTrialEnv(forward, obs_type="state", seed=None, render_size=args.render_size, registry=registry)
    except (TaskError, ValueError) as e:
        raise UsageError(str(e)) from None
    env = world.env
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=args.noise), seed=args.seed)
    rule = ResetFreeRule(args.external_reset_every)
    frames: list[np.ndarray] = []
    outcomes = []
    direction = task.direction
    for trial in tqdm(range(args.trials), desc="trials", unit="trial"):
        _, reason, _ = rule.start_trial(world, trial, direction, seed=args.seed if trial == 0 else None)
        if reason and trial > 0:
            tqdm.write(f"external reset before trial {trial}: {reason}")
        policy.reset()
        frames.append(env.render())

        success = False
        for _ in range(args.steps):
            _, reward = world.step(policy())
            frames.append(env.render())
            success = success or reward > 0
        outcomes.append((world.task, success))
        direction = rule.next_direction(direction, success)
    world.close()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fps = env.metadata["render_fps"]
    if args.output.suffix == ".gif":
        iio.imwrite(args.output, np.stack(frames), duration=1000 / fps, loop=0)
    else:
        iio.imwrite(args.output, np.stack(frames), fps=fps, codec="libx264", plugin="pyav")
    for i, (task, ok) in enumerate(outcomes):
        print(f"trial {i:3d}  {task:28s} {'success' if ok else 'failure'}")
    print(f"{sum(ok for _, ok in outcomes)}/{len(outcomes)} trials succeeded, external resets: {env.external_resets}")
    print(f"wrote {len(frames)} frames to {args.output}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, DemoConfig, demo, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())
