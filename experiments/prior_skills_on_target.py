"""How well each prior skill of an offline ariel policy does a new target task, before any online phase.

ariel-finetune starts q_f and q_b on the prior data's task vectors, so its first successes come from
whichever prior skills already transfer. This runs the offline policy with each task vector held fixed
(the mean action, the run's evaluation protocol: episodic trials of M steps from fresh layouts, the same
layouts for every vector) and with the initial mixtures, so an online run's final success can be compared
with the best prior skill chosen in hindsight, not only with the mixture it starts from.

    python benchmarks/prior_skills_on_target.py --policy outputs/ariel_state/checkpoints/last/pretrained_model \
        --prior data/prior_state --task lego_in_pot --episodes 40
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    ap.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    ap.add_argument("--task", default="lego_in_pot", help="the target (forward) task; its reset is the backward one")
    ap.add_argument("--episodes", type=int, default=40, help="per task vector and direction")
    ap.add_argument("--directions", default="forward,backward", help="which controllers to run")
    ap.add_argument(
        "--vectors",
        choices=["all", "forward", "backward"],
        default="all",
        help="which prior task vectors to run (by the direction of their prior task)",
    )
    ap.add_argument("--seed", type=int, default=123, help="the mixture rows' z draws")
    args = ap.parse_args()
    import datasets
    import numpy as np
    from lerobot.configs.policies import PreTrainedConfig

    import lerobot_ariel  # noqa: F401
    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
    from lerobot_ariel.online.config import DatasetSpec, FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner

    datasets.disable_progress_bars()
    directions = [d.strip() for d in args.directions.split(",") if d.strip()]
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = FinetuneConfig(
            env=ArielWidowXEnvConfig(task=args.task),
            output_dir=Path(tmp) / "eval",
            prior=DatasetSpec(root=args.prior),
            eval_episodes=args.episodes,
            seed=args.seed,
        )
        cfg.policy = PreTrainedConfig.from_pretrained(args.policy)
        cfg.policy.pretrained_path = args.policy
        ft = Finetuner(cfg)
        initial = {d: q.state_dict() for d, q in ft.cem.items()}

        def run(z: np.ndarray | None) -> dict:
            for d, q in ft.cem.items():
                if z is None:
                    q.load_state_dict(initial[d])
                else:
                    q.fit_point(z)
            result = ft.evaluate(tuple(directions))
            return {d: result[f"{d}_success"] for d in directions}

        rows = [("the initial mixtures (ariel-finetune's start)", run(None))]
        eye = np.eye(ft.z_dim, dtype=np.float32)
        kinds = list(ft.policy.config.task_directions) or [None] * len(ft.tasks)
        for i, task in enumerate(ft.tasks):
            if args.vectors != "all" and kinds[i] not in (None, args.vectors):
                continue
            rows.append((task, run(eye[i])))
            print(f"  {task}: " + ", ".join(f"{d} {s:.2f}" for d, s in rows[-1][1].items()), flush=True)
    minutes = (time.perf_counter() - start) / 60
    print(
        f"\n{platform.machine()}, {os.cpu_count()} CPUs; {args.policy}; target {args.task}; "
        f"{args.episodes} episodes per row and direction (+-{0.5 / args.episodes**0.5:.2f}); {minutes:.1f} min\n"
    )
    print("| task vector | " + " | ".join(directions) + " |")
    print("|---|" + "---:|" * len(directions))
    for name, res in rows:
        print(f"| {name} | " + " | ".join(f"{res[d]:.2f}" for d in directions) + " |")
    for d in directions:
        best = max(rows[1:], key=lambda r: r[1][d])
        print(f"best prior task vector, {d}: {best[0]} ({best[1][d]:.2f})")


if __name__ == "__main__":
    main()
