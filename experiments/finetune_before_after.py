"""Before/after of an ariel-finetune run with more evaluation episodes than the run's own evaluations.

Both sides use the run's protocol (episodic trials of M steps from fresh layouts, z drawn from the
direction's mixture for each episode): "before" is the offline policy with q_f, q_b fitted on the prior
data (the run's start), "after" the run's final policy with its final mixtures. A third row runs the final
policy as it is deployed: every episode with the one z that final/pretrained_model maps the target's task
string to (the heaviest mixture component's mean), which is what lerobot-eval runs.

    python benchmarks/finetune_before_after.py --run /tmp/ft_lego --episodes 50
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def evaluate(
    run: Path, policy_dir: Path, cem_state: dict | None, episodes: int, seed: int, deployed: bool = False
) -> dict:
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
    from lerobot_ariel.online.config import DatasetSpec, FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner

    saved = json.loads((run / "finetune_config.json").read_text())
    prior = saved.get("prior", {}).get("root")
    with tempfile.TemporaryDirectory() as tmp:
        cfg = FinetuneConfig(env=ArielWidowXEnvConfig(task=saved["env"]["task"]), output_dir=Path(tmp) / "eval",
                             prior=DatasetSpec(root=Path(prior) if prior else None), eval_episodes=episodes,
                             trajectory_length=saved["trajectory_length"], seed=seed)  # fmt: skip
        cfg.policy = PreTrainedConfig.from_pretrained(policy_dir)
        cfg.policy.pretrained_path = policy_dir
        ft = Finetuner(cfg)
        if cem_state is not None:
            for d, q in ft.cem.items():
                q.load_state_dict(cem_state[d])
        if deployed:
            for d, q in ft.cem.items():
                q.fit_point(ft.deployed_z(d))
        return ft.evaluate()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="an ariel-finetune --output_dir")
    ap.add_argument("--episodes", type=int, default=50, help="per direction and side")
    ap.add_argument("--seed", type=int, default=123, help="evaluation layouts and z draws")
    args = ap.parse_args()
    import datasets

    import lerobot_ariel  # noqa: F401

    datasets.disable_progress_bars()
    saved = json.loads((args.run / "finetune_config.json").read_text())
    state = json.loads((args.run / "loop_state.json").read_text())
    before = evaluate(args.run, Path(saved["policy"]["pretrained_path"]), None, args.episodes, args.seed)
    final = args.run / "final" / "pretrained_model"
    after = evaluate(args.run, final, state["cem"], args.episodes, args.seed)
    deployed = evaluate(args.run, final, state["cem"], args.episodes, args.seed, deployed=True)
    print(f"{saved['env']['task']}: {args.episodes} episodes per direction, {saved['trajectory_length']} steps each")
    print("| | forward (target) | backward (reset) |\n|---|---:|---:|")
    rows = (
        ("offline policy, prior mixtures", before),
        (f"after {state['trial']} trials, final mixtures", after),
        (f"after {state['trial']} trials, deployed z", deployed),
    )
    for name, r in rows:
        print(f"| {name} | {r['forward_success']:.2f} | {r['backward_success']:.2f} |")
    print(f"interventions during training: {state['scheduled_resets']} scheduled + {state['unscheduled_resets']} "
          f"unscheduled; wall time {state['wall_s'] / 60:.1f} min")  # fmt: skip


if __name__ == "__main__":
    main()
