"""``ariel-demo``: the scripted policy practising a task reset-free in the sim, saved as a GIF or MP4.

The robot alternates between the forward task and its reverse (backward) task with only arm
resets in between, by the reset-free rule that collection and fine-tuning follow (``practice.py``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
from tqdm import tqdm

from ..dataset_schema import FORWARD
from ..practice import ResetFreeRule, SimTrialEnv
from ..scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..tasks import TaskError, default_registry


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ariel-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="duck_in_bowl", help="forward or backward task name or description")
    ap.add_argument("--trials", type=int, default=6, help="trials (trajectories) to run")
    ap.add_argument("--steps", type=int, default=30, help="steps per trial")
    ap.add_argument("--reset-every", type=int, default=80, help="external reset every N trials")
    ap.add_argument("--noise", type=float, default=0.1, help="std of the scripted policy's action noise")
    ap.add_argument("--size", type=int, default=256, help="video frame size in pixels")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--output", type=Path, default=Path("outputs/demo/scripted_reset_free.gif"), help=".gif or .mp4")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.output.suffix not in (".gif", ".mp4"):
        print(f"ariel-demo: error: --output must end in .gif or .mp4, got {args.output}", file=sys.stderr)
        return 2
    if args.trials < 1 or args.steps < 1 or args.reset_every < 1:
        print("ariel-demo: error: --trials, --steps and --reset-every must be at least 1", file=sys.stderr)
        return 2
    try:
        task = default_registry().get(args.task)
        forward = task.name if task.direction == FORWARD else task.reverse
        world = SimTrialEnv(forward, obs_type="state", seed=None, render_size=args.size)
    except (TaskError, ValueError) as e:
        print(f"ariel-demo: error: {e}", file=sys.stderr)
        return 2
    env = world.env
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=args.noise), seed=args.seed)
    rule = ResetFreeRule(args.reset_every)
    frames: list[np.ndarray] = []
    outcomes = []
    direction = task.direction
    for trial in tqdm(range(args.trials), desc="trials", unit="trial"):
        _, reason = rule.start_trial(world, trial, direction, seed=args.seed if trial == 0 else None)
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


if __name__ == "__main__":
    sys.exit(main())
