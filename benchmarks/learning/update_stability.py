"""How much do single AWAC iterates swing the policy's success, and does their Polyak average?

Continues the offline phase's AWAC updates on the prior data alone (no online data, so nothing about the
data changes), as ariel-finetune runs them (``Finetuner.train`` with ``--prior_fraction=1``: batch
``--batch_size``, a fresh Adam at ``--actor_lr``, or the offline run's Adam state with ``--offline_adam``), and
evaluates the mean policy every few hundred updates (``practice.evaluate``) on the held-out target (with a
fixed task vector) and on two training tasks. With ``--ema TAU`` the evaluated actor is the Polyak average of
the iterates (``ariel-finetune --actor_ema=TAU``).

If success swings by much more than the evaluation's own noise while the data stay the same, the
online phase's evaluations measure which iterate they happened to catch: averaging the iterates is then
the cheapest fix.

    python benchmarks/learning/update_stability.py --policy /tmp/offline_wp/train/checkpoints/last/pretrained_model \
        --prior /tmp/prior_wp --ema 0.005
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    p.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    p.add_argument("--target", default="lego_in_pot", help="held-out forward task to evaluate")
    p.add_argument("--z_task", default="put the pink rock in the box", help="task vector used on the target")
    p.add_argument("--train_tasks", default="pink_rock_in_box,teddy_in_tray", help="training tasks to evaluate")
    p.add_argument("--actor_lr", type=float, default=1e-3)
    p.add_argument("--batch_size", type=int, default=256)
    p.add_argument("--offline_adam", action="store_true", help="continue the offline run's Adam state")
    p.add_argument("--ema", type=float, default=0.0, help="evaluate the Polyak average with this rate (0: off)")
    p.add_argument("--at", default="0,250,500,1000,1500", help="evaluate after these many updates")
    p.add_argument("--episodes", type=int, default=40, help="per task and evaluation")
    p.add_argument("--trajectory_length", type=int, default=40, help="steps per episode (ariel-finetune's M)")
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


def main() -> None:
    args = parse_args()
    import datasets
    from lerobot.optim.optimizers import load_optimizer_state

    import lerobot_ariel  # noqa: F401
    from lerobot_ariel.dataset_schema import FORWARD
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.practice import evaluate
    from lerobot_ariel.trial_envs import SimTrialEnv

    datasets.disable_progress_bars()
    torch.set_num_threads(max(1, int(os.environ.get("OMP_NUM_THREADS", "2"))))
    work = tempfile.mkdtemp()
    cfg = FinetuneConfig.build(args.policy, args.target, Path(work) / "run", prior_root=args.prior,
                               policy={"actor_lr": args.actor_lr}, eval_episodes=args.episodes, seed=args.seed,
                               prior_fraction=1.0, batch_size=args.batch_size, actor_ema=args.ema,
                               trajectory_length=args.trajectory_length)  # fmt: skip
    ft = Finetuner(cfg)
    if args.offline_adam:
        load_optimizer_state(ft.optimizer, args.policy.parent / "training_state")
        for group, lr in zip(ft.optimizer.param_groups, (args.actor_lr, cfg.policy.critic_lr), strict=True):
            group["lr"] = lr
    if args.z_task not in ft.tasks:
        raise SystemExit(f"--z_task {args.z_task!r} is not one of the policy's tasks: {ft.tasks}")
    sim = ft.eval_env.env  # the other worlds observe as the target's evaluation world does
    worlds = {f"{args.target} (z: {args.z_task})": (ft.eval_env, args.z_task)}
    for i, name in enumerate(n for n in args.train_tasks.split(",") if n):
        env = SimTrialEnv(name, obs_type=sim.obs_type, image_size=sim.image_size, seed=args.seed + 100 + i)
        worlds[name] = (env, env.task_description(FORWARD))
    eye = np.eye(ft.z_dim, dtype=np.float32)

    def success() -> dict:
        """Forward success of the mean policy per world, each with its fixed task vector."""
        ft.policy.eval()
        out = {}
        with ft.actors.acting():  # the Polyak average with --ema, else the iterate
            for name, (env, z_task) in worlds.items():
                z = eye[ft.tasks.index(z_task)]
                result = evaluate(env, lambda d, z=z: (lambda obs: ft.act(obs, z, explore=False)), args.episodes,
                                  cfg.trajectory_length, (FORWARD,))  # fmt: skip
                out[name] = result[f"{FORWARD}_success"]
        return out

    label = (f"actor lr {args.actor_lr:g}, batch {args.batch_size}, {'offline' if args.offline_adam else 'fresh'} "
             f"Adam, {'Polyak average ' + format(args.ema, 'g') if args.ema else 'the iterate itself'}")  # fmt: skip
    print(f"{label}; {args.episodes} episodes per task, mean action")
    print("| updates | " + " | ".join(worlds) + " |")
    print("|---:|" + "---:|" * len(worlds))
    done, start = 0, time.perf_counter()
    for at in (int(x) for x in args.at.split(",")):
        if at > done:
            ft.train(at - done)  # ariel-finetune's own updates, all from the prior data
        done = at
        row = success()
        cells = " | ".join(f"{v:.2f}" for v in row.values())
        print(f"| {at} | {cells} |  ({time.perf_counter() - start:.0f} s)", flush=True)
    for env, _ in worlds.values():
        env.close()
    ft.env.close()
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
