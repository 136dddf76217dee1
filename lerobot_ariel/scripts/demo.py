"""``ariel-demo``: the scripted policy practising a task reset-free in the sim, saved as a GIF or MP4.

The robot alternates between the forward task and its reverse (backward) task with only arm
resets in between, switching direction on success, as ARIEL's online phase does; an external
reset comes every ``--reset-every`` trials or when the scene needs one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
from tqdm import tqdm

from ..envs.widowx_env import WidowXPickPlaceEnv
from ..scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..tasks import TaskError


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
        env = WidowXPickPlaceEnv(task=args.task, obs_type="state", render_size=args.size)
    except (TaskError, ValueError) as e:
        print(f"ariel-demo: error: {e}", file=sys.stderr)
        return 2
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=args.noise), seed=args.seed)
    frames: list[np.ndarray] = []
    env.reset(seed=args.seed)
    outcomes = []
    for trial in tqdm(range(args.trials), desc="trials", unit="trial"):
        reason = env.needs_external_reset()
        if trial > 0 and (trial % args.reset_every == 0 or reason):
            tqdm.write(f"external reset before trial {trial}: {reason or f'every {args.reset_every} trials'}")
            env.external_reset()
        env.reset_arm()
        policy.reset()
        success = False
        frames.append(env.render())
        for _ in range(args.steps):
            _, reward, _, _, _ = env.step(policy())
            frames.append(env.render())
            success = success or reward > 0
        outcomes.append((env.task, success))
        if success:
            env.switch_direction()
    env.close()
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
