"""How often a held object leaves the closed gripper when the arm moves fast: the simulator's throws.

The held-out sweep's unscheduled resets (RESULTS, "Issue 24, seventh session") are objects that leave the hand
while the gripper is still closed: the arm makes a full-scale step and the object flies on ahead of the fingers at
about twice their speed. This measures that event alone, without a learned policy: the scripted policy (no noise)
grasps and lifts the object, then the arm makes ``--steps`` full-scale steps in a random horizontal direction with
the gripper held closed, then holds still. The object counts as thrown if it ends more than 5 cm from the tool,
and as out of reach if the scene then needs a person. Each variant changes one simulator setting.

With ``--grasp_offset`` the grasp is not the scripted one: the gripper stays at its neutral yaw (the fingers
closing along world x) and closes that many metres off the object's centre across the fingers (along y, either
side), as the learned policy's grasps that ended in an unscheduled reset did (RESULTS, "Issue 24, ninth session").

    python benchmarks/grasp_throws.py --episodes 40 --variants default,substeps,grip
    python benchmarks/grasp_throws.py --episodes 10 --variants default,noramp,soft --grasp_offset 0.015
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from lerobot_ariel.sim.bullet import PhysicsSettings
from lerobot_ariel.sim.robot import RobotSettings
from lerobot_ariel.sim.scene import SceneSettings
from scene_breaks import VARIANTS as SCENE_VARIANTS  # benchmarks/ is the script's own folder on sys.path

_R = RobotSettings()
# scene_breaks.py's variants (soft, grip, carry, ...) and two of the solver's own settings
VARIANTS = {
    **SCENE_VARIANTS,
    # half the physics time step, the same time per action (twice the substeps)
    "substeps": SceneSettings(
        physics=replace(PhysicsSettings(), timestep=1 / 480, substeps_per_action=20),
        robot=replace(_R, gripper_toggle_substeps=2 * _R.gripper_toggle_substeps),
    ),
    "solver300": SceneSettings(physics=replace(PhysicsSettings(), solver_iterations=300)),
}
TASKS = ["duck_in_bowl", "teddy_in_bowl", "lego_in_pot", "cube_in_basket"]  # training pairs' objects


def run(variant: str, task: str, episodes: int, steps: int, seed: int, align_yaw: bool = True,
        grasp_offset: float = 0.0) -> dict:  # fmt: skip
    from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv
    from lerobot_ariel.scripted import MOVE, ScriptedPickPlacePolicy, ScriptedSettings, grasp_off_centre

    env = WidowXPickPlaceEnv(task=task, obs_type="state", scene_settings=VARIANTS[variant])
    policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.0, align_yaw=align_yaw), seed=seed)
    rng = np.random.default_rng(seed)
    out = {"lifted": 0, "thrown": 0, "out_of_reach": 0}
    try:
        for ep in range(episodes):
            env.reset(seed=seed + ep)
            if grasp_offset:
                if not grasp_off_centre(env, grasp_offset * rng.choice([-1.0, 1.0])):
                    continue
            else:
                policy.reset()
                for _ in range(40):
                    env.step(policy())
                    if policy.phase == MOVE:
                        break
                if policy.phase != MOVE:
                    continue  # no grasp: not a throw either way
            out["lifted"] += 1
            angle = rng.uniform(0, 2 * np.pi)
            for _ in range(steps):
                env.step(np.array([np.cos(angle), np.sin(angle), 0, 0, 0, 0, 0], dtype=np.float32))
            for _ in range(3):
                env.step(np.zeros(7, dtype=np.float32))
            scene = env.scene
            obj, _ = scene.sim.pose(scene.target.uid)
            tool, _ = scene.robot.tcp_pose()
            out["thrown"] += bool(np.linalg.norm(obj - tool) > 0.05)
            out["out_of_reach"] += scene.needs_external_reset() is not None
    finally:
        env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40, help="per task and variant")
    ap.add_argument("--steps", type=int, default=2, help="full-scale steps with the object held")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default="default,substeps,solver300,grip,soft,carry")
    ap.add_argument("--tasks", default=",".join(TASKS))
    # a learned policy seldom turns the gripper: grasps along whatever side faces the fingers
    ap.add_argument("--align_yaw", type=int, default=1, help="1: the scripted grasp across the narrow side; 0: as the gripper stands")
    ap.add_argument("--grasp_offset", type=float, default=0.0,
                    help="metres off the object's centre across the fingers (0: the scripted grasp)")  # fmt: skip
    args = ap.parse_args(argv)
    if not 0.0 <= args.grasp_offset < 0.05:
        raise SystemExit(f"--grasp_offset must be in [0, 0.05) metres, got {args.grasp_offset}")
    names = args.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown --variants {unknown}; choose from {sorted(VARIANTS)}")
    grasp = f"grasps {args.grasp_offset * 100:.1f} cm off-centre" if args.grasp_offset else "the scripted grasp"
    print(f"{args.steps} full-scale steps after the lift, {args.episodes} episodes per task, seed {args.seed}, {grasp}")
    print("| variant | lifted | thrown (> 5 cm from the tool) | needs a person | seconds |")
    print("|---|---:|---:|---:|---:|")
    for name in names:
        start = time.time()
        total = {"lifted": 0, "thrown": 0, "out_of_reach": 0}
        for task in args.tasks.split(","):
            for k, v in run(name, task, args.episodes, args.steps, args.seed, bool(args.align_yaw), args.grasp_offset).items():
                total[k] += v
        n = max(total["lifted"], 1)
        print(f"| {name} | {total['lifted']} | {total['thrown']} ({total['thrown'] / n:.0%}) | "
              f"{total['out_of_reach']} ({total['out_of_reach'] / n:.0%}) | {time.time() - start:.0f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
