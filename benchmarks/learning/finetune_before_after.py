"""Before/after of an ariel-finetune run with more evaluation episodes than the run's own evaluations.

Both sides use the run's protocol (episodic trials of M steps from fresh layouts, z drawn from the
direction's mixture for each episode): "before" is the offline policy with q_f, q_b fitted on the prior
data (the run's start), "after" the run's final policy with its final mixtures. A third row runs the final
policy as it is deployed: every episode with the one z that final/pretrained_model maps the target's task
string to (the heaviest mixture component's mean), which is what lerobot-eval runs.

    python benchmarks/learning/finetune_before_after.py --run /tmp/ft_lego --episodes 50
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
    """The run's own episodic evaluation (``Finetuner.evaluate``) of ``policy_dir`` with the run's settings:
    mixtures fitted on the prior data (``cem_state`` None) or loaded, optionally collapsed on the deployed z."""
    from dataclasses import fields

    from lerobot_ariel.online.cem import CEMSettings
    from lerobot_ariel.online.config import DatasetSpec, FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner

    saved = json.loads((run / "finetune_config.json").read_text())
    prior, demos = saved.get("prior") or {}, saved.get("demos") or {}
    known = {f.name for f in fields(CEMSettings)}  # a run's saved settings, less any this version lacks
    cem = CEMSettings(**{k: v for k, v in (saved.get("cem") or {}).items() if k in known})
    with tempfile.TemporaryDirectory() as tmp:
        cfg = FinetuneConfig.build(
            policy_dir, saved["env"]["task"], Path(tmp) / "eval", prior_root=prior.get("root"),
            demos=DatasetSpec(repo_id=demos.get("repo_id"), root=Path(demos["root"]) if demos.get("root") else None),
            cem=cem, cem_init=saved.get("cem_init", "prior"), trajectory_length=saved["trajectory_length"],
            eval_episodes=episodes, seed=seed,
        )  # fmt: skip
        cfg.prior.repo_id = prior.get("repo_id")
        ft = Finetuner(cfg)
        if cem_state is not None:
            for d, q in ft.cem.items():
                q.load_state_dict(cem_state[d])
        if deployed:
            for d, q in ft.cem.items():
                q.fit_point(ft.deployed_z(d))
        result = ft.evaluate()
        ft.env.close()
        if ft.eval_env is not None:
            ft.eval_env.close()
        return result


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
