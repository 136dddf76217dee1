"""How often a fixed policy breaks the reset-free scene (an unscheduled reset) under different simulator
settings: the counterfactual behind ``unscheduled_resets.py``'s finding that most breaks are objects
flung out of the closing gripper during fast arm moves.

Each variant runs the same offline (or fine-tuned) policy reset-free with CEM over z and, by default, no
gradient updates (``ariel-finetune --updates_per_trajectory=0``; ``--updates_per_trajectory=10`` adds the
cpu scale's updates, which move the policy away from the one the scene was measured with), the same seed,
``--trials`` trials, and counts the unscheduled resets and the successes per direction. Only the scene
differs, so the difference is the simulator's, not the policy's (the policy was trained on the default
scene: a changed scene also changes its success rate, printed beside).

    python benchmarks/scene_breaks.py --policy <pretrained_model> --prior <prior dataset> --task teddy_in_bowl \
        --trials 200 --variants default,grip,guard
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

from lerobot_ariel.sim.robot import RobotSettings
from lerobot_ariel.sim.scene import SceneSettings

VARIANTS = {
    "default": SceneSettings(),
    # three times the finger force: a grasped object stays between the fingers when the arm accelerates
    "grip": SceneSettings(robot=replace(RobotSettings(), finger_force=90.0)),
    # a third of the finger force: a convex object squeezed by closing fingers is pushed out less hard
    "gentle": SceneSettings(robot=replace(RobotSettings(), finger_force=10.0)),
    # the end effector moves at most 4 cm per action instead of 7 (about 1 m/s instead of 1.7)
    "slow": SceneSettings(robot=replace(RobotSettings(), xyz_action_scale=0.04)),
    # a workspace guard: the gripper stays 4 cm further inside the reach box in x and y, so an object it
    # carries to the edge and drops is still in reach
    "guard": SceneSettings(
        robot=replace(RobotSettings(), workspace_low=(0.42, 0.10, -0.362), workspace_high=(0.78, 0.38, -0.08))
    ),  # fmt: skip
    # a closed gripper moves at most 4 cm per action (RobotSettings.carry_xyz_step), an open one as fast as
    # before (7 cm per axis and action, up to 2.9 m/s on a diagonal)
    "carry": SceneSettings(robot=replace(RobotSettings(), carry_xyz_step=0.04)),
    "carry3": SceneSettings(robot=replace(RobotSettings(), carry_xyz_step=0.03)),
    # the carrying box: a closed gripper's tool kept over the spawn area (RobotSettings.carry_xy_low/high)
    "box": SceneSettings(robot=replace(RobotSettings(), carry_xy_low=(0.43, 0.12), carry_xy_high=(0.77, 0.38))),
    # softer arm motors: the same targets, reached with less acceleration
    "soft": SceneSettings(robot=replace(RobotSettings(), arm_forces=(20.0, 30.0, 20.0, 8.0, 8.0, 4.0))),
    # each arm target set at once (RobotSettings.joint_ramp_substeps=None), as before issue 24's ninth session:
    # within each step the tool rushes to 2.5x its mean speed and brakes hard
    "noramp": SceneSettings(robot=replace(RobotSettings(), joint_ramp_substeps=None)),
}


def run_variant(name: str, args) -> dict:
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.trial_envs import SimTrialEnv

    with tempfile.TemporaryDirectory() as tmp:
        cfg = FinetuneConfig.build(
            args.policy, args.task, Path(tmp) / "run", prior_root=args.prior, total_trials=args.trials,
            external_reset_every=args.external_reset_every, updates_per_trajectory=args.updates_per_trajectory,
            warmup_trajectories=args.warmup_trajectories, eval_episodes=0,
            seed=args.seed, explore=args.explore,
        )  # fmt: skip
        ft = Finetuner(cfg, env=SimTrialEnv(args.task, obs_type="state", seed=args.seed, scene_settings=VARIANTS[name]))
        start = time.time()
        try:
            st = ft.run(progress=False)
        finally:
            ft.close()
        hist = st.history
    causes = Counter(h["reset_cause"].split(" ", 2)[-1] for h in hist if h["external_reset"] == "unscheduled")
    tries = Counter(h["direction"] for h in hist)
    wins = Counter(h["direction"] for h in hist if h["success"])
    return {
        "variant": name, "unscheduled": st.unscheduled_resets, "scheduled": st.scheduled_resets, "causes": causes,
        "forward": f"{wins['forward']}/{tries['forward']}", "backward": f"{wins['backward']}/{tries['backward']}",
        "seconds": time.time() - start,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True, help="an ariel pretrained_model folder")
    ap.add_argument("--prior", required=True, help="the prior dataset's root (CEM's first mixtures)")
    ap.add_argument("--task", default="teddy_in_bowl")
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--external_reset_every", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--explore", type=int, default=1,
                    help="1: sample actions (--preset=paper), 0: the mean (ariel-finetune's default)")
    ap.add_argument("--updates_per_trajectory", type=int, default=0,
                    help="0: CEM alone, the scene's own effect; the default's 10 also counts what the updates do")
    ap.add_argument("--warmup_trajectories", type=int, default=50,
                    help="trials before the first update (the cpu scale's)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma list of {', '.join(VARIANTS)}")
    args = ap.parse_args(argv)
    names = args.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}: choose from {', '.join(VARIANTS)}")
    acting = "sampled actions" if args.explore else "mean actions"
    print(f"| scene ({args.task}, {args.trials} trials, {acting}, {args.updates_per_trajectory} updates per trial, "
          f"seed {args.seed}) | unscheduled resets | causes | "
          "forward successes | backward successes | seconds |")  # fmt: skip
    print("|---|---:|---|---|---|---:|")
    for name in names:
        r = run_variant(name, args)
        causes = ", ".join(f"{k}: {v}" for k, v in r["causes"].most_common()) or "-"
        print(f"| {name} | {r['unscheduled']} | {causes} | {r['forward']} | {r['backward']} | {r['seconds']:.0f} |",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
