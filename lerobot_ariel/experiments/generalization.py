"""Zero-shot generalization of a fine-tuned forward controller: its checkpoints after given numbers of trials, on
the target's container with objects it never saw (paper section 5.1, "Generalization").

Each checkpoint acts with the z it deployed for the target task (its ``task_embeddings``, or the target's own
task index for a fixed-task run); only the object changes. Pairs that the registry lacks (the duck of the
target swapped for the mug, say) are added to it for the evaluation, the way a user's registry file adds them.

    python -m lerobot_ariel.experiments.generalization --run=<ariel-finetune output_dir> --out=DIR \\
        --trials=100,200,300 --objects=mug,cyan_stone --episodes=20
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def swapped_registry(target: str, objects: list[str], registry_file: str | None = None):
    """The registry plus (object, the target's container) pairs it lacks; the swapped tasks' names."""
    from ..tasks import TaskRegistry, load_registry

    base = load_registry(registry_file)
    task = base.get(target)
    have = {(t.object, t.container) for t in base.tasks.values()}
    pairs = [
        {"object": o, "container": task.container, "split": "test"}
        for o in objects
        if o != task.object and (o, task.container) not in have
    ]
    reg = TaskRegistry({"pairs": pairs}, source="<generalization pairs>", base=base) if pairs else base
    names = [
        t.name
        for t in reg.tasks.values()
        if t.container == task.container
        and t.object in objects
        and t.direction == "forward"
        and t.object != task.object
    ]
    return reg, task, sorted(names)


def checkpoint_dir(run: Path, trial: int) -> Path:
    return run / "checkpoints" / f"{trial:06d}" / "pretrained_model"


def evaluate_checkpoint(
    policy_dir: Path, target_description: str, tasks: list[str], registry, episodes: int, steps: int, seed: int
) -> dict[str, float]:
    import torch
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies.factory import make_pre_post_processors

    from ..dataset_schema import FORWARD, TASK_EMBEDDING
    from ..policies.ariel.modeling_ariel import ARIELPolicy
    from ..practice import evaluate, evaluation_layouts
    from ..trial_envs import SimTrialEnv

    policy = ARIELPolicy.from_pretrained(policy_dir).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(policy_dir))
    cfg = policy.config
    if target_description in cfg.task_embeddings:
        z = np.asarray(cfg.task_embeddings[target_description], np.float32)
    else:
        z = np.eye(cfg.num_tasks, dtype=np.float32)[list(cfg.tasks).index(target_description)]
    obs_type = "state" if not policy.camera_key else "pixels_agent_pos"

    def act(obs):
        batch = preprocess_observation({k: np.asarray(v)[None] for k, v in obs.items()})
        batch[TASK_EMBEDDING] = torch.from_numpy(z)[None]
        with torch.no_grad():
            return post(policy.select_action(pre(batch)))[0].cpu().numpy()

    out = {}
    for name in tasks:
        world = SimTrialEnv(name, obs_type=obs_type, image_size=cfg.image_size or 48, seed=seed, registry=registry)
        try:
            out[name] = evaluate(world, lambda d: act, episodes, steps, (FORWARD,),
                                 evaluation_layouts(seed))["forward_success"]  # fmt: skip
        finally:
            world.close()
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--trials", required=True, help="comma-separated trial counts with checkpoints")
    p.add_argument("--objects", required=True, help="comma-separated registry objects to swap in")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--registry", default=None, help="the user's task registry file the run used")
    args = p.parse_args(argv)
    import logging

    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)  # the decoder note: no video here
    cfg = json.loads((args.run / "finetune_config.json").read_text())
    target = cfg["env"]["task"]
    steps = int(cfg.get("trajectory_length", 40))
    registry, task, names = swapped_registry(target, args.objects.split(","), args.registry)
    rows = []
    for trial in [int(t) for t in args.trials.split(",") if t]:
        ckpt = checkpoint_dir(args.run, trial)
        if not ckpt.exists():
            raise SystemExit(f"generalization: {args.run} has no checkpoint at trial {trial} (run it with save_at)")
        per_task = evaluate_checkpoint(ckpt, task.description, names, registry, args.episodes, steps, args.seed)
        rows.append({"trial": trial, "per_task": per_task, "mean": float(np.mean(list(per_task.values())))})
        print(f"trial {trial}: " + " ".join(f"{k}={v:.2f}" for k, v in per_task.items()), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "generalization.json").write_text(
        json.dumps({"target": target, "tasks": names, "rows": rows}, indent=2)
    )


if __name__ == "__main__":
    main()
