"""How well each prior skill of an offline ariel policy does a new target task, before any online phase.

ariel-finetune starts q_f and q_b on the prior data's task vectors, so its first successes come from
whichever prior skills already transfer. This runs the offline policy with each task vector held fixed
(the mean action, the run's evaluation protocol: episodic trials of M steps from fresh layouts, the same
layouts for every vector) and with the initial mixtures, so an online run's final success can be compared
with the best prior skill chosen in hindsight, not only with the mixture it starts from.

It lives in the package (not only as ``benchmarks/learning/prior_skills_on_target.py``, which calls it)
because a sweep's jobs run it wherever the package is installed (``best_prior_skill: true`` in an experiment file).

    python -m lerobot_ariel.experiments.prior_skills --policy outputs/ariel_state/checkpoints/last/pretrained_model \
        --prior data/prior_state --task lego_in_pot --episodes 40
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    ap.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    ap.add_argument("--task", default="lego_in_pot", help="the target (forward) task; its reset is the backward one")
    ap.add_argument("--episodes", type=int, default=40, help="per task vector and direction")
    ap.add_argument("--directions", default="forward,backward", help="which controllers to run")
    ap.add_argument(
        "--vectors",
        choices=["all", "forward", "backward", "own"],
        default="all",
        help="which prior task vectors to run (by the direction of their prior task); own: every vector, each in "
        "its own direction only (forward vectors on the target, backward ones on the reset task)",
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the run's --seed: its evaluation layouts are used; also the mixture rows' z draws",
    )
    ap.add_argument("--trajectory_length", type=int, default=40, help="steps per episode (ariel-finetune's M)")
    ap.add_argument(
        "--registry",
        type=Path,
        default=None,
        help="a task registry file with the user's own tasks beside the bundled ones (as --env.registry)",
    )
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here (task vector -> success)")
    args = ap.parse_args(argv)
    import datasets
    import numpy as np

    from ..online.config import FinetuneConfig
    from ..online.finetune import Finetuner
    from ..practice import evaluate, evaluation_layouts

    datasets.disable_progress_bars()
    directions = tuple(d.strip() for d in args.directions.split(",") if d.strip())
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = FinetuneConfig.build(args.policy, args.task, Path(tmp) / "eval", prior_root=args.prior,
                                   eval_episodes=args.episodes, trajectory_length=args.trajectory_length,
                                   seed=args.seed, env={"registry": args.registry and str(args.registry)})  # fmt: skip
        ft = Finetuner(cfg)
        ft.policy.eval()

        def fixed(z: np.ndarray, dirs: tuple[str, ...]) -> dict:
            """Every episode of ``dirs`` with the task vector ``z``, mean action (the same layouts)."""
            with ft.actors.acting():
                result = evaluate(ft.eval_env, lambda d: (lambda obs: ft.act(obs, z, explore=False)), args.episodes,
                                  cfg.trajectory_length, dirs, evaluation_layouts(args.seed))  # fmt: skip
            return {d: result[f"{d}_success"] for d in dirs}

        initial = ft.evaluate(directions)  # z drawn per episode from the initial mixtures, as the run evaluates
        rows = [("the initial mixtures (ariel-finetune's start)", {d: initial[f"{d}_success"] for d in directions})]
        eye = np.eye(ft.z_dim, dtype=np.float32)
        kinds = list(ft.policy.config.task_directions) or [None] * len(ft.tasks)
        for i, task in enumerate(ft.tasks):
            if args.vectors not in ("all", "own") and kinds[i] not in (None, args.vectors):
                continue
            dirs = directions if args.vectors != "own" else tuple(d for d in directions if d == kinds[i])
            if not dirs:
                continue
            rows.append((task, fixed(eye[i], dirs)))
            print(f"  {task}: " + ", ".join(f"{d} {s:.2f}" for d, s in rows[-1][1].items()), flush=True)
        ft.env.close()
        ft.eval_env.close()
    minutes = (time.perf_counter() - start) / 60
    print(
        f"\n{platform.machine()}, {os.cpu_count()} CPUs; {args.policy}; target {args.task}; "
        f"{args.episodes} episodes per row and direction (+-{0.5 / args.episodes**0.5:.2f}); {minutes:.1f} min\n"
    )
    print("| task vector | " + " | ".join(directions) + " |")
    print("|---|" + "---:|" * len(directions))
    for name, res in rows:
        print(f"| {name} | " + " | ".join(f"{res[d]:.2f}" if d in res else "-" for d in directions) + " |")
    best = {}
    for d in directions:
        ran = [r for r in rows[1:] if d in r[1]]
        if ran:
            best[d] = max(ran, key=lambda r: r[1][d])
            print(f"best prior task vector, {d}: {best[d][0]} ({best[d][1][d]:.2f})")
    if args.json is not None:
        import json

        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "task": args.task, "episodes": args.episodes, "rows": [{"vector": n, **r} for n, r in rows],
            "best": {d: {"vector": b[0], "success": b[1][d]} for d, b in best.items()},
        }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
